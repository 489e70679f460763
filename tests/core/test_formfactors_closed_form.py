"""Closed-form form factors through rc.solve (docs/references.md 1).

A receiver of reflectance rho facing a one-sided emitter of radiance Le (the emitter black, so there
is no interreflection) has face radiance rho * Le * F_{r->e}, F taken from the receiver. Where the
catalogue gives the factor from the other surface, reciprocity converts it: F_{r->e} = A_e F_{e->r} / A_r.

Each configuration runs on the default path (a convex arrangement: analytic factors, no rays) and
with Settings(force={'occlusion'}) (hemi-cube rows, exact emitter rows with shadow rays).
Measured on the draft preset (2026-12-13, e4ca427): parallel <= 0.27 %, perpendicular <= 0.20 %,
discs as 16/24-gons <= 0.16 %, medium parallel <= 0.05 % (earlier commits: up to 0.42 %). Tolerances: 1 % (parallel), 2 % (perpendicular, discs),
0.3 % for the medium-preset parallel case."""
import math

import numpy as np
import pytest

import radiosity_core as rc
from closed_form import (f_corner, f_discs, f_parallel, f_perpendicular, ngon_z, normal_of, rect_z)

RHO, LE = 0.5, 1.0
PATHS = [pytest.param(frozenset(), id="default"), pytest.param(frozenset({"occlusion"}), id="occlusion")]


def receiver_factor(receiver, emitter, preset="draft", force=frozenset(), rho=RHO, le=LE):
    """F_{receiver -> emitter} measured through a solve: face radiance / (rho Le)."""
    s = rc.Scene()
    r = s.add_material(reflectance=(rho,) * 3)
    e = s.add_material(emission=(le,) * 3)
    fr = s.add_mesh(receiver, [list(range(len(receiver)))], material=r)
    fe = s.add_mesh(emitter, [list(range(len(emitter)))], material=e)
    res = rc.solve(s, rc.Settings.preset(preset, force=force))
    assert res.face_radiance[fe[0], 0] == pytest.approx(le, rel=1e-9)   # a black emitter shows only Le
    return res.face_radiance[fr[0]] / (rho * le), res


def test_reference_formulas_reproduce_the_published_table():
    # docs/references.md 1, "Values the tests assert" (10 digits): guards the test's own closed forms
    assert f_parallel(1, 1, 1) == pytest.approx(0.1998248957, abs=1e-10)
    assert f_parallel(1, 1, 0.5) == pytest.approx(0.4152532836, abs=1e-10)
    assert f_parallel(1, 1, 2) == pytest.approx(0.0685895888, abs=1e-10)
    assert f_parallel(1, 2, 1) == pytest.approx(0.2858753849, abs=1e-10)
    assert f_perpendicular(1, 1, 1) == pytest.approx(0.2000437761, abs=1e-10)
    assert f_perpendicular(1, 0.5, 1) == pytest.approx(0.2923733582, abs=1e-10)
    assert f_perpendicular(1, 2, 1) == pytest.approx(0.1164263014, abs=1e-10)
    assert f_perpendicular(2, 1, 1) == pytest.approx(0.2406360062, abs=1e-10)
    assert f_discs(1, 1, 1) == pytest.approx(0.3819660113, abs=1e-10)
    assert f_discs(1, 2, 1) == pytest.approx(0.7639320225, abs=1e-10)
    assert f_discs(2, 1, 1) == pytest.approx(0.1909830056, abs=1e-10)
    assert f_corner(1, 1, 1) == pytest.approx(0.1385316060, abs=1e-10)
    assert 4 * f_perpendicular(1, 1, 1) + f_parallel(1, 1, 1) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("force", PATHS)
@pytest.mark.parametrize("a,b,c", [(1, 1, 0.5), (1, 1, 1), (1, 1, 2), (1, 2, 1)])
def test_parallel_rectangles(a, b, c, force):
    F, res = receiver_factor(rect_z(0, a, 0, b, 0), rect_z(0, a, 0, b, c, up=False), force=force)
    assert np.all(F == F[0])                      # grey scene: every band the same
    assert F[0] == pytest.approx(f_parallel(a, b, c), rel=0.01)


@pytest.mark.parametrize("force", PATHS)
def test_parallel_squares_medium_preset_is_tighter(force):
    # medium refines the elements: measured 0.08 % (default) and 0.05 % (occlusion) at c = 0.5
    F, _ = receiver_factor(rect_z(0, 1, 0, 1, 0), rect_z(0, 1, 0, 1, 0.5, up=False), preset="medium", force=force)
    assert F[0] == pytest.approx(f_parallel(1, 1, 0.5), rel=0.003)


def _perpendicular_pair(l, w, h):
    """A1: floor w x l facing +z; A2: wall h x l in the plane x = 0 facing +x; common edge along y."""
    floor = np.array([(0, 0, 0), (w, 0, 0), (w, l, 0), (0, l, 0)], float)
    wall = np.array([(0, 0, 0), (0, 0, h), (0, l, h), (0, l, 0)], float)
    if normal_of(wall)[0] < 0:
        wall = wall[::-1].copy()
    assert normal_of(wall)[0] == pytest.approx(1) and normal_of(floor)[2] == pytest.approx(1)
    return floor, wall


@pytest.mark.parametrize("force", PATHS)
@pytest.mark.parametrize("l,w,h", [(1, 1, 1), (1, 0.5, 1), (1, 2, 1), (2, 1, 1)])
def test_perpendicular_rectangles_sharing_an_edge(l, w, h, force):
    floor, wall = _perpendicular_pair(l, w, h)
    F12 = f_perpendicular(l, w, h)
    # floor receives from the wall: F_{1->2} straight from C-14
    F, _ = receiver_factor(floor, wall, force=force)
    assert F[0] == pytest.approx(F12, rel=0.02)
    # wall receives from the floor: reciprocity, F_{2->1} = A1 F_{1->2} / A2 = (w / h) F_{1->2}
    F, _ = receiver_factor(wall, floor, force=force)
    assert F[0] == pytest.approx(w / h * F12, rel=0.02)


@pytest.mark.parametrize("force", PATHS)
@pytest.mark.parametrize("r1,r2,h,n", [(1, 1, 1, 24), (0.5, 0.5, 1, 12), (1, 2, 1, 16), (2, 1, 1, 16)])
def test_coaxial_discs_as_polygons(r1, r2, h, n, force):
    # n-gons with the disc's area (circumradius r sqrt(2 pi / (n sin(2 pi / n)))): receiver r1 at z=0
    # facing up, emitter r2 at z=h facing down; F_{r1 -> r2} straight from the disc formula
    recv, emit = ngon_z(r1, 0, n), ngon_z(r2, h, n, up=False)
    area = 0.5 * n * (np.linalg.norm(recv[0, :2]) ** 2) * math.sin(2 * math.pi / n)
    assert area == pytest.approx(math.pi * r1 * r1, rel=1e-12)
    F, _ = receiver_factor(recv, emit, force=force)
    assert F[0] == pytest.approx(f_discs(r1, r2, h), rel=0.02)


def test_factor_scales_with_reflectance_and_emission():
    # radiance = rho Le F: linear in Le, proportional to rho (no interreflection with a black emitter)
    recv, emit = rect_z(0, 1, 0, 1, 0), rect_z(0, 1, 0, 1, 1, up=False)
    F1, r1 = receiver_factor(recv, emit, rho=0.5, le=1.0)
    F2, r2 = receiver_factor(recv, emit, rho=0.8, le=7.0)
    np.testing.assert_allclose(r2.face_radiance[0], 0.8 * 7.0 * F1, rtol=1e-6)
    np.testing.assert_allclose(F1, F2, rtol=1e-6)

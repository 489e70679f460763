"""Catalog item 4: tiny intense emitters. A 4 x 4 x 3 room; a square emitter at the ceiling's centre
(1 mm below it, facing down) of 1e-2, 1e-4 and 1e-6 of the ceiling's area, all with the same flux.
* Black room, grey floor (only the floor reflects, and a plane cannot see itself): the floor's
  radiance is exactly rho/pi x the direct irradiance, which Lambert's formula gives in closed form
  (docs/references.md 1(c)). Solved elements (radiance at their centroids) and radiance_at must match it
  within 2 % at every method.
* White room (rho 0.5): the floor's radiance away from the source (radial distance > 0.5 m) is the
  same for the three sizes within 2 %, at every method (a receiver-side method is where a small
  source gets missed); at 'medium' only the extreme 1e-6 against 1e-2 (cost)."""
import math

import numpy as np
import pytest

import radiosity_core as rc
from conftest import PRESETS, add_quads, box_quads, ff_point_rect, grid_points, params, rect, solve

X, Y, Z = 4.0, 4.0, 3.0
FLUX = 50.0
FRACTIONS = (1e-2, 1e-4, 1e-6)
METHODS = ("hemicube", "raytrace", "montecarlo")
BOUND = 0.02
H = Z - 1e-3


def room(fraction, wall_rho, floor_rho=0.5):
    s = rc.Scene()
    wall = s.add_material(reflectance=(wall_rho,) * 3)
    floor = s.add_material(reflectance=(floor_rho,) * 3)
    a = fraction * X * Y
    half = math.sqrt(a) / 2
    lamp = s.add_material(emission=(FLUX / (math.pi * a),) * 3)
    q = box_quads((0, 0, 0), (X, Y, Z))
    faces = add_quads(s, {"z0": q.pop("z0")}, floor)
    faces.update(add_quads(s, q, wall))
    add_quads(s, {"lamp": rect((X / 2, Y / 2, H), (half, 0, 0), (0, -half, 0))}, lamp)
    return s, faces, half


def direct_radiance(points, half, rho=0.5):
    L = FLUX / (math.pi * (2 * half) ** 2)
    F = np.array([ff_point_rect(p[0], p[1], X / 2 - half, X / 2 + half, Y / 2 - half, Y / 2 + half, H - p[2])
                  for p in points])
    return rho * L * F          # radiance = rho E / pi, E = pi L F


CASES = [(p, m, f) for p in PRESETS for m in METHODS for f in FRACTIONS]
DIRECT_KNOWN = {}


@pytest.mark.parametrize("preset,method,fraction", params(CASES, DIRECT_KNOWN))
def test_direct_light_of_tiny_emitter_is_analytic(preset, method, fraction, record):
    s, faces, half = room(fraction, wall_rho=0.0)
    r = solve(s, preset, method=method)
    d = r._model.disc
    sel = (d.e_face == faces["z0"]) & (d.e_side > 0)
    # element centroids back in scene units
    c = d.e_centroid[sel] / r._model.scale + r._model.centre
    err_elem = np.max(np.abs(r.element_radiance[sel, 0] / direct_radiance(c, half) - 1))
    pts = grid_points(np.linspace(0.03, X - 0.03, 15), np.linspace(0.03, Y - 0.03, 15), 0.0)
    err_pts = np.max(np.abs(r.radiance_at(pts, faces["z0"])[:, 0] / direct_radiance(pts, half) - 1))
    record("floor elements vs analytic direct", BOUND, err_elem, r)
    record("floor radiance_at vs analytic direct", BOUND, err_pts, r)
    assert np.all(np.isfinite(r.element_radiance))
    assert err_elem < BOUND and err_pts < BOUND


_white = {}


def white(preset, method, fraction):
    key = (preset, method, fraction)
    if key not in _white:
        s, faces, half = room(fraction, wall_rho=0.5, floor_rho=0.5)
        _white[key] = (solve(s, preset, method=method), faces)
    return _white[key]


SAME_KNOWN = {}


@pytest.mark.parametrize("preset,method,fraction", params([c for c in CASES if c[2] == 1e-6 or (c[0] == "draft" and c[2] != 1e-2)], SAME_KNOWN))
def test_floor_light_does_not_depend_on_emitter_size(preset, method, fraction, record):
    ref, faces = white(preset, method, 1e-2)
    r, _ = white(preset, method, fraction)
    pts = grid_points(np.linspace(0.03, X - 0.03, 15), np.linspace(0.03, Y - 0.03, 15), 0.0)
    pts = pts[np.hypot(pts[:, 0] - X / 2, pts[:, 1] - Y / 2) > 0.5]
    a = r.radiance_at(pts, faces["z0"])[:, 0]
    b = ref.radiance_at(pts, faces["z0"])[:, 0]
    err = float(np.max(np.abs(a / b - 1)))
    d = r._model.disc
    sel = (d.e_face == faces["z0"]) & (d.e_side > 0)
    err_face = float(abs(r.face_radiance[faces["z0"], 0] / ref.face_radiance[faces["z0"], 0] - 1))
    record(f"white room floor radiance_at, size {fraction:g} vs 1e-2", BOUND, err, r)
    record(f"white room floor average, size {fraction:g} vs 1e-2", BOUND, err_face, r)
    assert np.all(np.isfinite(r.element_radiance[sel]))
    assert err < BOUND and err_face < BOUND

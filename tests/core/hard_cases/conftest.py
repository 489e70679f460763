"""Shared scene builders, closed-form references and the measurement log of the hard-case catalog
(issue 5, the radiosity_core half). One module per catalog item; item 10 (200k elements) is a
benchmark and lives elsewhere.

Every test measures first, records (item, invariant, tolerance, measured error, seconds, shots),
then asserts. Set HARD_CASES_REPORT=<path> to have the records written as a JSON list at the end
of the session (the table of the closing note is made from it)."""
import json
import math
import os
import sys
import time

import numpy as np
import pytest

import radiosity_core as rc

PRESETS = ["draft", "medium"]            # every item runs at these
PRESETS_CHEAP = ["draft", "medium", "high"]   # cheap scenes also at 'high'

_RECORDS = []


@pytest.fixture
def record(request):
    """record(invariant, tolerance, measured, result=None, seconds=None, **extra)"""
    item = request.node.module.__name__.rsplit(".", 1)[-1]

    def _rec(invariant, tolerance, measured, result=None, seconds=None, **extra):
        row = dict(item=item, test=request.node.name, invariant=invariant, tolerance=tolerance,
                   measured=None if measured is None else float(measured))
        if result is not None:
            row["seconds"] = round(float(result.stats["seconds"]), 3)
            row["shots"] = int(result.stats["shots"])
            row["elements"] = int(result.stats["elements"])
        if seconds is not None:
            row["seconds"] = round(float(seconds), 3)
        row.update(extra)
        _RECORDS.append(row)
        request.node.user_properties.append(("measured", row))
        return row

    return _rec


def pytest_sessionfinish(session, exitstatus):
    path = os.environ.get("HARD_CASES_REPORT")
    if path and _RECORDS:
        with open(path, "w") as f:
            json.dump(_RECORDS, f, indent=1, default=str)


# -- solving ------------------------------------------------------------------------------------------
def solve(scene, preset, **overrides):
    settings = rc.Settings.preset(preset, **overrides)
    t0 = time.perf_counter()
    r = rc.solve(scene, settings)
    r.wall_seconds = time.perf_counter() - t0
    return r


def assert_sane(result):
    """Finite and non-negative everywhere, and the flux balance holds."""
    for a in (result.face_radiance, result.face_radiance_back, result.element_radiance):
        assert np.all(np.isfinite(a)), "non-finite radiance"
        assert a.min() >= 0, f"negative radiance {a.min()}"
    assert balance_error(result) < 1e-9


def balance_error(result):
    st = result.stats
    e = np.asarray(st["emitted"], float)
    lhs = np.asarray(st["absorbed"]) + np.asarray(st["escaped"]) + np.asarray(st["unsent"])
    return float(np.max(np.abs(lhs - e) / np.maximum(np.abs(e), 1e-300)))


# -- geometry -----------------------------------------------------------------------------------------
def box_quads(lo, hi, inward=True, skip=()):
    """Axis-aligned box as quads in the order floor(z0), ceiling(z1), x0, x1, y0, y1, normals inward
    (a room) or outward (an object); names in `skip` ('z0', 'z1', 'x0', 'x1', 'y0', 'y1') are left out."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    quads = {
        "z0": [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)],
        "z1": [(x0, y0, z1), (x0, y1, z1), (x1, y1, z1), (x1, y0, z1)],
        "x0": [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)],
        "x1": [(x1, y0, z0), (x1, y0, z1), (x1, y1, z1), (x1, y1, z0)],
        "y0": [(x0, y0, z0), (x0, y0, z1), (x1, y0, z1), (x1, y0, z0)],
        "y1": [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)],
    }
    out = {}
    for k, q in quads.items():
        if k in skip:
            continue
        q = np.array(q, float)
        out[k] = q if inward else q[::-1].copy()
    return out


def add_quads(scene, quads, material, two_sided=False):
    """Add quads (dict name -> (4,3) or list) as one mesh; returns {name: face index} (or a list)."""
    names = list(quads) if isinstance(quads, dict) else list(range(len(quads)))
    qs = [np.asarray(quads[k], float) for k in names]
    verts = np.concatenate(qs)
    faces = np.arange(len(verts)).reshape(-1, 4)
    r = scene.add_mesh(verts, faces, material=material, two_sided=two_sided)
    return dict(zip(names, r))


def rect(centre, u, v, normal_sign=1):
    """Quad centred at `centre` with half-edge vectors u, v; normal along sign * (u x v)."""
    c, u, v = (np.asarray(a, float) for a in (centre, u, v))
    q = np.array([c - u - v, c + u - v, c + u + v, c - u + v])
    return q if normal_sign > 0 else q[::-1].copy()


def grid_points(x, y, z):
    X, Y, Z = np.meshgrid(np.atleast_1d(x), np.atleast_1d(y), np.atleast_1d(z), indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), Z.ravel()], axis=1)


def element_size(length, mesh_extent, preset, **overrides):
    """The solver's element edge along a quad edge of `length` in a mesh of extent `mesh_extent`."""
    s = rc.Settings.preset(preset, **overrides)
    s_patch = s.patch_fraction * mesh_extent
    n = max(1, math.ceil(length / s_patch - 1e-9)) * s.elements_per_patch
    return length / n


# -- closed forms (docs/references.md section 1): tests/core/closed_form.py, under the catalog's names ----------
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from closed_form import f_corner as ff_point_rect_corner  # noqa: E402
from closed_form import f_parallel as ff_parallel  # noqa: E402
from closed_form import f_perpendicular as ff_perpendicular  # noqa: E402
from closed_form import f_point_rect as ff_point_rect  # noqa: E402


def params(cases, known_failures, ids=None):
    """pytest.param for each case; cases listed in known_failures (case -> reason with the measured
    number) are strict xfails, so the suite stays green and a fix in the solver turns them red."""
    out = []
    for c in cases:
        key = c if isinstance(c, tuple) else (c,)
        reason = known_failures.get(key if len(key) > 1 else key[0]) or known_failures.get(key)
        marks = [pytest.mark.xfail(strict=True, reason=reason)] if reason else []
        out.append(pytest.param(*key, marks=marks, id="-".join(str(k) for k in key)))
    return out


def dark_side_leak(r, room, dark_faces, x_wall, x_max, size, e, lit_pts, lit_face):
    """(far, strip, lit): the brightest radiance_at over the dark side x > x_wall of `room`'s floor,
    ceiling, side walls and end wall (and any (face, points) in dark_faces), divided by the mean
    radiance over lit_pts on lit_face; `strip` is within one element e of the wall, `far` beyond."""
    X, Y, Z = size
    ys = np.linspace(0.02, Y - 0.02, 11)
    zs = np.linspace(0.02, Z - 0.02, 11)
    lit = r.radiance_at(lit_pts, lit_face)[:, 0].mean()
    xb = np.linspace(x_wall + 1e-3, x_max - 1e-3, 120)
    xs, Ls = [], []
    for face, pts in [(room["z0"], grid_points(xb, ys, 0.0)), (room["z1"], grid_points(xb, ys, Z)),
                      (room["y0"], grid_points(xb, 0.0, zs)), (room["y1"], grid_points(xb, Y, zs)),
                      (room["x1"], grid_points(X, ys, zs))] + list(dark_faces):
        Ls.append(r.radiance_at(pts, face).max(axis=1))
        xs.append(pts[:, 0])
    x, L = np.concatenate(xs), np.concatenate(Ls)
    strip = x <= x_wall + e
    return float(L[~strip].max() / lit), float(L[strip].max() / lit), float(lit)

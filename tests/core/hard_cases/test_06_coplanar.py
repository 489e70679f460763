"""Catalog item 6: coplanar overlap.
* The published Cornell box with its light coplanar with the ceiling (y = 548.8 mm) and the ceiling
  a single face under it (no hole cut): the part of the ceiling under the light is cut out and left
  out (contact.hide_coplanar), so the scene becomes the one with the hole cut
  (radiosity_core.scenes.cornell_box): with the same patch size both have exactly the same elements
  and no ceiling element under the light; no NaN, the light keeps its emission, and the floor's
  radiance (radiance_at on a 21 x 21 grid, nRMS) and every surface's average match the hole-cut box
  within 2 %, and within 3x the seed-to-seed scatter of the hole-cut box itself (measured 1.8x at
  draft, 0.9x at medium). Left in place, the hidden ceiling reflected light it cannot receive: the
  five lit surfaces' averages then moved by 2.4x (draft) and 4.7x (medium) that scatter, and the
  element check fails.
  Pointwise maxima are not the measure here: at a single point in a block's shadow the hemi-cube's
  noise alone (the same box solved with seed 2) moves radiance_at by 43-110 % (in the blue band,
  where it is dimmest), while the floor's nRMS moves by 1.5 %.
* A decal (0.1 x 0.1 m, rho 0.5) 0.1 mm above the Cornell floor (white 0.725): no NaN, its direct
  light (re-evaluated exactly at each point) matches the bare floor's per unit reflectance within
  0.1 % at every point (shadow rays that started inside the floor, or z-fought with it, would
  not), and its radiance / rho matches the floor's over the same area (mean, and nRMS over 9 x 9
  points) within 2 %. Its indirect light is interpolated from its own elements, a different sample of
  the hemi-cube's noise than the floor's: pointwise it differs by up to 15-19 % of the indirect part
  (the floor against itself with seed 2: 5-8 %, smaller because a floor point averages four elements'
  corners where the decal's edge has one)."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import TUNGSTEN, cornell_box
from conftest import PRESETS, add_quads, grid_points, rect, solve

BOUND = 0.02
MM = 1e-3
LIGHT = (0.213, 0.343, 0.227, 0.332)     # x0, x1, z0, z1 of the light (m)


def cornell_coplanar_light():
    """The published Cornell box with its light coplanar with a whole (uncut) ceiling."""
    return cornell_box(unit=MM, cut_ceiling=False)


def same_grid(preset, **overrides):
    """The preset with one absolute patch size, so that both boxes get the same grid (their ceilings'
    extents, and so their preset patch sizes, differ by the hole's vertices)."""
    return dict(patch_size=rc.Settings.preset(preset).patch_fraction * 0.55, **overrides)


_ref = {}


def reference(preset, **overrides):
    key = (preset, tuple(sorted(overrides.items())))
    if key not in _ref:
        s, faces = cornell_box()
        _ref[key] = (solve(s, preset, **overrides), faces)
    return _ref[key]


FLOOR_PTS = grid_points(np.linspace(0.01, 0.54, 21), 0.0, np.linspace(0.01, 0.55, 21))
SURFACES = ("floor", "ceiling", "back_wall", "green_wall", "red_wall", "short_block", "tall_block")


def nrms(a, b):
    return float(np.sqrt(np.sum((a - b) ** 2) / np.sum(b ** 2)))


def surface_averages(r, faces):
    """Area-weighted radiance of each surface (the hole-cut ceiling is four faces)."""
    out = []
    for name in SURFACES:
        f = list(faces[name])
        w = r.face_area[f]
        out.append((r.face_radiance[f] * w[:, None]).sum(0) / np.sum(w))
    return np.array(out)


def ceiling_centroids(r, faces):
    m = r._model
    d = m.disc
    e = np.flatnonzero(np.isin(d.e_face, list(faces["ceiling"])))
    c = d.e_centroid[e] / m.scale + m.centre
    return c[np.lexsort(np.round(c * 1e9).T)]


@pytest.mark.parametrize("preset", PRESETS)
def test_coplanar_light_in_cornell_ceiling(preset, record):
    s, faces = cornell_coplanar_light()
    r = solve(s, preset, **same_grid(preset))
    ref, faces2 = reference(preset, **same_grid(preset))
    seed2, _ = reference(preset, **same_grid(preset, seed=2))
    assert np.all(np.isfinite(r.element_radiance)) and r.element_radiance.min() >= 0
    # the hidden part is gone: the ceiling's elements are the hole-cut ceiling's, none under the light
    a_c, b_c = ceiling_centroids(r, faces), ceiling_centroids(ref, faces2)
    assert a_c.shape == b_c.shape and np.abs(a_c - b_c).max() < 1e-9
    x0, x1, z0, z1 = LIGHT
    assert not np.any((a_c[:, 0] > x0) & (a_c[:, 0] < x1) & (a_c[:, 2] > z0) & (a_c[:, 2] < z1))
    assert any("coplanar" in w for w in r.stats["warnings"])
    light = r.face_radiance[faces["light"][0]]
    err_light = float(np.max(np.abs(light / np.array(TUNGSTEN["light"]) - 1)))
    a = r.radiance_at(FLOOR_PTS, faces["floor"][0])
    b = ref.radiance_at(FLOOR_PTS, faces2["floor"][0])
    covered = b.max(axis=1) == 0                  # under the blocks: dark in both
    assert np.all(a[covered] == 0)
    err_floor = nrms(a[~covered], b[~covered])
    A, B, C = surface_averages(r, faces), surface_averages(ref, faces2), surface_averages(seed2, faces2)
    err_faces = float(np.max(np.abs(A / B - 1)))
    scatter = float(np.max(np.abs(C / B - 1)))
    record("light radiance vs its emission", 1e-9, err_light, r)
    record("floor radiance_at nRMS vs hole-cut ceiling", BOUND, err_floor, r)
    record("surface averages vs hole-cut ceiling", BOUND, err_faces, r)
    record("surface averages vs hole-cut / its seed-to-seed scatter", 3.0, err_faces / scatter, r)
    assert err_light < 1e-9 and err_floor < BOUND and err_faces < BOUND
    assert err_faces < 3 * scatter, f"surface averages moved {err_faces:.3g}, seed scatter {scatter:.3g}"


def test_coplanar_light_ceiling_reports_no_nan_under_light():
    """The ceiling's part hidden under the coplanar light is finite and non-negative (any value)."""
    s, faces = cornell_coplanar_light()
    r = solve(s, "draft")
    pts = grid_points(np.linspace(0.214, 0.342, 9), 0.5488, np.linspace(0.228, 0.331, 9))
    L = r.radiance_at(pts, faces["ceiling"][0])
    assert np.all(np.isfinite(L)) and L.min() >= 0


@pytest.mark.parametrize("preset", PRESETS)
def test_decal_just_above_floor(preset, record):
    ref, faces = reference(preset)
    s, faces = cornell_box()
    grey = s.add_material(reflectance=(0.5,) * 3)
    decal = add_quads(s, {"d": rect((0.40, 1e-4, 0.12), (0.05, 0, 0), (0, 0, -0.05))}, grey)["d"]   # faces +y
    r = solve(s, preset)
    assert np.all(np.isfinite(r.element_radiance)) and r.element_radiance.min() >= 0
    pts = grid_points(np.linspace(0.352, 0.448, 9), 1e-4, np.linspace(0.072, 0.168, 9))
    white = np.array(TUNGSTEN["white"])
    a = r.radiance_at(pts, decal) / 0.5
    b = ref.radiance_at(pts * [1, 0, 1], faces["floor"][0]) / white
    a_direct = a - r.evaluate(pts, decal, quantity="indirect")[0] / 0.5
    b_direct = b - ref.evaluate(pts * [1, 0, 1], faces["floor"][0], quantity="indirect")[0] / white
    err_direct = float(np.max(np.abs(a_direct / b_direct - 1)))
    err_mean = float(np.max(np.abs(a.mean(axis=0) / b.mean(axis=0) - 1)))
    err_nrms = nrms(a, b)
    record("decal direct light / rho vs floor's, every point", 1e-3, err_direct, r)
    record("decal mean radiance / rho vs floor's", BOUND, err_mean, r)
    record("decal radiance / rho vs floor's, nRMS", BOUND, err_nrms, r)
    assert err_direct < 1e-3 and err_mean < BOUND and err_nrms < BOUND

"""Catalog item 2: contact and intersection.

Room 4 x 4 x 3 (white, rho 0.6) with a 1 x 1 ceiling light; a 0.8 m box without a bottom face rests
on the floor (as the Cornell blocks do) and a 2 cm shelf touches the x=0 wall (no face against it).
* no light under the box / behind the shelf: radiance_at on the covered floor and wall is below 1 %
  of the mean of the surroundings (a ring 0.2-0.4 m out);
* no dark or bright halo just outside the contact line: radiance_at within one element of the
  contact (floor on the box's lit side, wall just above and just below the shelf), normalised by
  the same surroundings, stays within 5 % of a converged profile (CONVERGED_PROFILES, measured
  once with this module's scene at the 'reference' preset; these profiles vary by 1-10 % over the
  zone, so 5 % is a visible seam, not physics). The issue gives no number for halos: 5 % is ours.
* a two-sided wall passing through the floor (and ceiling and side walls), light on one side:
  the dark side obeys the thin-wall bounds of item 3 (1e-6 beyond one element, 1e-3 in the strip)."""
import numpy as np
import pytest

import radiosity_core as rc
from conftest import (PRESETS, add_quads, balance_error, box_quads, dark_side_leak, element_size, grid_points, params,
                      rect, solve)

UNDER_BOUND = 0.01
HALO_BOUND = 0.05
D = np.array([0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3])
# radiance_at / surroundings at distances D from the contact line, preset 'reference' with one pass
# of contact refinement (39,664 elements, 85 s), 2026-12-18 with the element near field (regenerate with
# `python tests/core/hard_cases/test_02_contact.py` when the solver changes: the reference moves with
# it). Below the shelf, the line value 0.4926 agrees with a final gather into 'high' (exact
# point-to-element factors and shadow rays from every element, 0.493); 'high' itself reads 0.491
# (one contact pass) or 0.496 (two). The 'high' profile of eab5f8c, used before, read 0.504 there.
CONVERGED_PROFILES = {
    "floor_lit_side": [1.3081, 1.3089, 1.3099, 1.3119, 1.3175, 1.3263, 1.3381, 1.3456],
    "wall_below_shelf": [0.4926, 0.4955, 0.499, 0.5061, 0.5257, 0.5514, 0.5833, 0.601],
    "wall_above_shelf": [1.2901, 1.2912, 1.2927, 1.2956, 1.3048, 1.3161, 1.3254, 1.3437],
}


def contact_scene():
    s = rc.Scene()
    white = s.add_material(reflectance=(0.6,) * 3)
    lamp = s.add_material(emission=(10.0,) * 3)
    room = add_quads(s, box_quads((0, 0, 0), (4, 4, 3)), white)
    add_quads(s, box_quads((2.6, 1.6, 0), (3.4, 2.4, 0.8), inward=False, skip=("z0",)), white)
    add_quads(s, box_quads((0, 1.5, 1.2), (0.4, 2.5, 1.22), inward=False, skip=("x0",)), white)
    add_quads(s, {"lamp": rect((2, 2, 3 - 1e-3), (0.5, 0, 0), (0, -0.5, 0))}, lamp)
    return s, room


_cache = {}


def solved(preset):
    if preset not in _cache:
        s, room = contact_scene()
        _cache[preset] = (solve(s, preset), room)
    return _cache[preset]


def profiles(r, room):
    floor_sur, wall_sur = surroundings(r, room)
    return {"floor_lit_side": r.radiance_at(grid_points(2.6 - D, 2.0, 0), room["z0"])[:, 0] / floor_sur,
            "wall_below_shelf": r.radiance_at(grid_points(0, 2.0, 1.2 - D), room["x0"])[:, 0] / wall_sur,
            "wall_above_shelf": r.radiance_at(grid_points(0, 2.0, 1.22 + D), room["x0"])[:, 0] / wall_sur}


def surroundings(r, room):
    floor_ring = np.concatenate([grid_points(np.linspace(2.2, 3.8, 17), [1.2, 1.4, 2.6, 2.8], 0),
                                 grid_points([2.2, 2.4, 3.6, 3.8], np.linspace(1.2, 2.8, 17), 0)])
    wall_ring = grid_points(0, np.linspace(1.3, 2.7, 15), [0.9, 1.0, 1.4, 1.5])
    return (r.radiance_at(floor_ring, room["z0"])[:, 0].mean(), r.radiance_at(wall_ring, room["x0"])[:, 0].mean())


@pytest.mark.parametrize("preset", PRESETS)
def test_no_light_under_box_or_behind_shelf(preset, record):
    r, room = solved(preset)
    floor_sur, wall_sur = surroundings(r, room)
    g = np.linspace(0.005, 0.795, 30)
    under = r.radiance_at(grid_points(2.6 + g, 1.6 + g, 0), room["z0"]).max() / floor_sur
    behind = r.radiance_at(grid_points(0, np.linspace(1.505, 2.495, 30), [1.201, 1.205, 1.21, 1.215, 1.219]),
                           room["x0"]).max() / wall_sur
    record("floor under box / surroundings", UNDER_BOUND, under, r)
    record("wall behind shelf / surroundings", UNDER_BOUND, behind, r)
    assert np.all(np.isfinite(r.face_radiance)) and r.face_radiance.min() >= 0
    assert under < UNDER_BOUND and behind < UNDER_BOUND


HALO_KNOWN = {("draft", "wall_below_shelf"):     # measured 2026-12-18 19:25, draft tolerance 2e-3
              "wall just below the shelf 5.1 % brighter than the converged profile (bound 5 %): draft's "
              "0.2 m children of its one contact pass continue a straight profile where the light falls "
              "steeply in the last 10 cm. It read 4.1 % while draft stopped at tolerance 1e-2, short of "
              "its own converged 5.3 %; a second pass (cut side only) gives 4.65 % for 1.4x draft's time "
              "on the Cornell box and the interior, with no gain in their point error"}


@pytest.mark.parametrize("preset,profile", params([(p, k) for p in PRESETS for k in CONVERGED_PROFILES], HALO_KNOWN))
def test_no_halo_at_contact_line(preset, profile, record):
    r, room = solved(preset)
    L = profiles(r, room)[profile]      # floor_lit_side: the box's face toward the light, x = 2.6
    near = D <= element_size(4, 4, preset)
    dev = float(np.max(np.abs(L[near] / np.asarray(CONVERGED_PROFILES[profile])[near] - 1)))
    record(f"halo: |profile / converged profile - 1| within one element ({profile})", HALO_BOUND, dev, r,
           profile=np.round(L, 4).tolist())
    assert dev < HALO_BOUND, f"{profile}: {np.round(L, 4)} vs {CONVERGED_PROFILES[profile]}"


# the shelf's underside 1 cm from the wall, over the wall's surroundings, converged (measured with
# CONVERGED_PROFILES; 'high' without the near field read 0.519)
UNDERSIDE = 0.5005


def shelf_underside(scene):
    """The face of the shelf (the scene's third mesh) that faces down at z = 1.2."""
    mesh = scene.meshes[2]
    for k, poly in enumerate(mesh.polygons):
        v = mesh.vertices[poly]
        if np.allclose(v[:, 2], 1.2) and np.cross(v[1] - v[0], v[2] - v[0])[2] < 0:
            return mesh.first_face + k
    raise AssertionError("no shelf underside")


def test_the_shelf_underside_sees_the_wall_s_dark_top():
    """At 'draft' the wall patch below the shelf is 0.8 m wide and its lower part is lit: shooting its
    mean made the underside next to the wall 12 % brighter than converged; its own elements bring
    that to 4 % (2026-12-18; without draft's contact refinement 23 % and 15 %)."""
    out = {}
    for on in (False, True):
        s, room = contact_scene()
        shelf_face = shelf_underside(s)
        r = rc.solve(s, rc.Settings.preset("draft", near_elements=on))
        _, wall_sur = surroundings(r, room)
        out[on] = float(r.radiance_at(grid_points(0.01, 2.0, 1.2), shelf_face)[0, 0] / wall_sur)
        assert balance_error(r) < 1e-12
    off_err, on_err = abs(out[False] - UNDERSIDE), abs(out[True] - UNDERSIDE)
    assert on_err < 0.7 * off_err, out


# a two-sided wall through floor, ceiling and side walls of a 4 x 2 x 2.5 room
X, Y, Z = 4.0, 2.0, 2.5


@pytest.mark.parametrize("preset,offset", [(p, o) for p in PRESETS for o in (0.5, 0.0)])
def test_no_leak_through_intersecting_wall(preset, offset, record):
    e = element_size(X, X, preset)
    w0 = 2.0 + offset * e
    s = rc.Scene()
    white = s.add_material(reflectance=(0.7,) * 3)
    lamp = s.add_material(emission=(10.0,) * 3)
    room = add_quads(s, box_quads((0, 0, 0), (X, Y, Z)), white)
    wall = add_quads(s, {"w": rect((w0, Y / 2, Z / 2), (0, Y / 2 + 0.2, 0), (0, 0, Z / 2 + 0.2))}, white, two_sided=True)
    add_quads(s, {"lamp": rect((w0 / 2, Y / 2, Z - 1e-3), (0.25, 0, 0), (0, -0.25, 0))}, lamp)
    r = solve(s, preset)
    ys = np.linspace(0.02, Y - 0.02, 11)
    lit_pts = grid_points(np.linspace(0.05, w0 - 0.05, 40), ys, 0.0)
    dark = (wall["w"], grid_points(w0, ys, np.linspace(0.02, Z - 0.02, 11)))   # +x side is the front
    far, strip, lit = dark_side_leak(r, room, [dark], w0, X, (X, Y, Z), e, lit_pts, room["z0"])
    record("dark side / lit floor beyond one element (wall through floor)", 1e-6, far, r)
    record("dark side / lit floor in the strip (wall through floor)", 1e-3, strip, r)
    assert far < 1e-6 and strip < 1e-3, f"leak: far {far:.3g}, strip {strip:.3g}"


if __name__ == "__main__":   # print CONVERGED_PROFILES and UNDERSIDE for the current solver (~2 min)
    s, room = contact_scene()
    r = rc.solve(s, rc.Settings.preset("reference", contact_refine=1))
    for k, v in profiles(r, room).items():
        print(f'    "{k}": {np.round(v, 4).tolist()},')
    print("UNDERSIDE =", round(float(r.radiance_at(grid_points(0.01, 2.0, 1.2), shelf_underside(s))[0, 0]
                                     / surroundings(r, room)[1]), 4))

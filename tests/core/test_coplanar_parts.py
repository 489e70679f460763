"""Coplanar overlap (contact.hide_coplanar) and loose parts (parts.py), on small scenes.

A 0.5 m decal lying exactly on a 4 m floor (same plane, same facing), a light above: the decal is on
top, the floor beneath it is cut out and left out (no element of the floor under the decal, a
warning naming both faces), the decal receives the light the floor would have (its direct light
per unit reflectance is the bare floor's at the same points, within 0.1 %). Two equal coplanar
faces are left as they are (neither is on top). A mesh holding two loose parts (a floor and a box
standing on it, joined) is discretised exactly as the two meshes are: same elements, same cuts."""
import numpy as np

import radiosity_core as rc
from closed_form import add_box, rect_z
from radiosity_core.scenes import box_inward


def floor_scene(decal=None):
    s = rc.Scene()
    white = s.add_material(reflectance=(0.6,) * 3)
    grey = s.add_material(reflectance=(0.3,) * 3)
    lamp = s.add_material(emission=(10.0,) * 3)
    floor = s.add_mesh(rect_z(-2, 2, -2, 2, 0), [[0, 1, 2, 3]], material=white)[0]
    d = None
    if decal is not None:
        x0, x1, y0, y1 = decal
        d = s.add_mesh(rect_z(x0, x1, y0, y1, 0), [[0, 1, 2, 3]], material=grey)[0]
    s.add_mesh(rect_z(-0.5, 0.5, -0.5, 0.5, 2, up=False), [[0, 1, 2, 3]], material=lamp)
    return s, floor, d


def centroids(r, face):
    m = r._model
    d = m.disc
    return d.e_centroid[d.e_face == face] / m.scale + m.centre


def test_decal_on_the_floor_hides_the_floor_beneath():
    s, floor, decal = floor_scene((0.2, 0.7, -0.3, 0.2))
    r = rc.solve(s, rc.Settings.preset("draft"))
    c = centroids(r, floor)
    under = (c[:, 0] > 0.2) & (c[:, 0] < 0.7) & (c[:, 1] > -0.3) & (c[:, 1] < 0.2)
    assert len(c) and not under.any()
    assert any(f"face {floor}: hidden under coplanar face {decal} (the part beneath" in w for w in r.stats["warnings"])
    # the floor's area is what is left of it
    assert abs(r.face_area[floor] - (16 - 0.25)) < 1e-9
    bare, f0, _ = floor_scene()
    r0 = rc.solve(bare, rc.Settings.preset("draft"))
    xs = np.linspace(0.25, 0.65, 5)
    pts = np.array([(x, y, 0.0) for x in xs for y in np.linspace(-0.25, 0.15, 5)])
    a = r.radiance_at(pts, decal) - r.evaluate(pts, decal, quantity="indirect")[0]
    b = r0.radiance_at(pts, f0) - r0.evaluate(pts, f0, quantity="indirect")[0]
    assert np.all(np.isfinite(a)) and np.max(np.abs((a / 0.3) / (b / 0.6) - 1)) < 1e-3
    # a look-up on the floor's hidden part (a lightmap texel under the decal) finds the nearest
    # floor piece: finite, never NaN
    assert np.all(np.isfinite(r.radiance_at(pts, floor)))


def test_equal_coplanar_faces_are_both_kept():
    s, floor, decal = floor_scene((-2, 2, -2, 2))
    r = rc.solve(s, rc.Settings.preset("draft"))
    assert not any("coplanar" in w for w in r.stats["warnings"])
    assert len(centroids(r, floor)) == len(centroids(r, decal)) > 0


def _box_on_floor(joined):
    s = rc.Scene()
    white = s.add_material(reflectance=(0.5,) * 3)
    lamp = s.add_material(emission=(10.0,) * 3)
    fl = rect_z(-2, 2, -2, 2, 0)
    if joined:   # the floor and the box's six faces (outward, as add_box makes them) in one mesh
        box = np.concatenate([q[::-1] for q in box_inward(-0.5, 0.5, -0.5, 0.5, 0, 1)])
        faces = [[0, 1, 2, 3]] + [list(range(4 + 4 * k, 8 + 4 * k)) for k in range(6)]
        s.add_mesh(np.concatenate([fl, box]), faces, material=white)
    else:
        s.add_mesh(fl, [[0, 1, 2, 3]], material=white)
        add_box(s, (-0.5, 0.5, -0.5, 0.5, 0, 1), white, outward=True)
    s.add_mesh(rect_z(-1, 1, -1, 1, 3, up=False), [[0, 1, 2, 3]], material=lamp)
    return s


def test_joined_loose_parts_discretise_as_separate_meshes():
    a = rc.solve(_box_on_floor(False), rc.Settings.preset("draft"))
    b = rc.solve(_box_on_floor(True), rc.Settings.preset("draft"))
    ca = np.sort(a._model.disc.e_centroid.round(12), axis=0)
    cb = np.sort(b._model.disc.e_centroid.round(12), axis=0)
    assert ca.shape == cb.shape and np.abs(ca - cb).max() < 1e-12
    assert a.stats["contact_cuts"] == b.stats["contact_cuts"] > 0      # the box still cuts the floor
    assert a.stats["buried_elements"] == b.stats["buried_elements"] > 0


def test_a_face_wholly_under_an_emitter_is_left_out():
    """A lamp quad exactly over a ceiling quad (an emitter on top): the ceiling is left out whole, as
    a skipped face (0, not visible), with a warning; the floor still gets the lamp's light."""
    s = rc.Scene()
    white = s.add_material(reflectance=(0.5,) * 3)
    lamp = s.add_material(emission=(5.0,) * 3)
    floor = s.add_mesh(rect_z(0, 2, 0, 2, 0), [[0, 1, 2, 3]], material=white)[0]
    ceiling = s.add_mesh(rect_z(0, 2, 0, 2, 2, up=False), [[0, 1, 2, 3]], material=white)[0]
    light = s.add_mesh(rect_z(0, 2, 0, 2, 2, up=False), [[0, 1, 2, 3]], material=lamp)[0]
    r = rc.solve(s, rc.Settings.preset("draft"))
    assert any(f"face {ceiling}: hidden under coplanar face {light} (all of it" in w for w in r.stats["warnings"])
    L, vis = r.evaluate(np.array([[1.0, 1.0, 2.0]]), ceiling)
    assert not vis.any() and np.all(L == 0)
    assert np.all(r.face_radiance[floor] > 0) and np.allclose(r.face_radiance[light], 5.0)

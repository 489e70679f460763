"""A mesh read as two-sided (an OBJ, a game level: every face receives on both sides) whose loose
parts are closed solids, passing through each other: the parts of faces inside another solid, and a
solid's own inside, see only the insides of closed surfaces. They are buried, as under a one-sided
face, and give no light to the points beside them (the real scene of issue 15 has thousands of such
parts: read as live receivers, they darkened every point near an intersection)."""
import numpy as np

import radiosity_core as rc
from radiosity_core.scenes import box_inward


def _scene(two_sided_box=True):
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    # a floor 4 m square, two-sided, and a closed 1 m cube standing half into it, two-sided
    s.add_mesh(np.array([(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], float), [[0, 1, 2, 3]],
               material=grey, two_sided=True)
    cube = [q[::-1].copy() for q in box_inward(-0.5, 0.5, -0.5, 0.5, -0.5, 0.5)]   # outward
    s.add_mesh(np.concatenate(cube), np.arange(24).reshape(6, 4), material=grey, two_sided=two_sided_box)
    s.add_sun_light((0.3, 0.2, -1.0), strength=(3.0,) * 3)
    s.set_sky((0.25,) * 3)
    return s


def test_floor_inside_a_two_sided_closed_cube_is_buried():
    s = _scene()
    r = rc.solve(s, rc.Settings.preset("draft"))
    m, d = r._model, r._model.disc
    c = d.e_centroid / m.scale + m.centre
    floor_in = (d.e_face == 0) & (np.abs(c[:, 0]) < 0.45) & (np.abs(c[:, 1]) < 0.45)
    assert floor_in.any()
    assert np.all(m.free[floor_in] == 0), m.free[floor_in]
    # the cube's own inside above the floor (its back sides) is buried too, but for a few elements of
    # its top that look down on the floor's buried piece (a face of no closed part; measured 2 of 56);
    # its outside is not buried
    cube = d.e_face >= 1
    inside = m.free[cube & (d.e_side < 0) & (c[:, 2] > 0.05)]
    assert np.mean(inside == 0) > 0.9, inside
    assert np.all(m.free[cube & (d.e_side > 0) & (c[:, 2] > 0.05)] > 0)
    # the floor just outside the cube gets its light, as when the cube is one-sided (black inside)
    pts = np.array([(0.6, 0.0, 0.0), (0.0, -0.6, 0.0), (-0.6, 0.3, 0.0), (1.5, 1.5, 0.0)])
    faces = np.zeros(len(pts), int)
    got = r.radiance_at(pts, faces)
    ref = rc.solve(_scene(two_sided_box=False), rc.Settings.preset("draft")).radiance_at(pts, faces)
    np.testing.assert_allclose(got, ref, rtol=0.03)


def test_closed_parts_are_found_by_position():
    from radiosity_core import parts
    cube = [q[::-1].copy() for q in box_inward(0, 1, 0, 1, 0, 1)]
    V = np.concatenate(cube)                      # each face its own copies of the corners
    polys = list(np.arange(24).reshape(6, 4))
    assert parts.closed_parts(V, polys, np.zeros(6, int)).tolist() == [True]
    assert parts.closed_parts(V, polys[:5], np.zeros(5, int)).tolist() == [False]     # open box
    flipped = polys[:5] + [polys[5][::-1]]                                            # one face wound the other way
    assert parts.closed_parts(V, flipped, np.zeros(6, int)).tolist() == [False]


def test_points_all_buried_read_zero_where_the_plan_gathers():
    """A batch of output points that are all buried (texels inside a closed part) gathers nothing
    and reads 0 (it raised on the empty gather)."""
    r = rc.solve(_scene(), rc.Settings.preset("draft", force=frozenset({"occlusion", "final_gather"})))
    assert r.plan.needs["final_gather"]
    pts = np.array([(0.1, 0.1, 0.0), (-0.2, 0.3, 0.0)])
    np.testing.assert_array_equal(r.radiance_at(pts, np.zeros(2, int)), 0.0)

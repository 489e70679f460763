"""Issue 15's first demand, on a small scene: the solver's cost and answer follow the surfaces, not
how finely the modeller tessellated them. A 4 x 4 x 3 m room with a 0.8 m box on its floor and a
point lamp, each quad given as one face and again as a grid of k x k quads split into triangles:
the tessellated scene's faces are far smaller than a draft patch, so they share patches
(mesh._clusters) and are one element each where they are smaller than an element."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import box_inward


def _quads():
    room = box_inward(0, 4, 0, 4, 0, 3)
    box = [q[::-1] for q in box_inward(1.6, 2.4, 1.6, 2.4, 0, 0.8)]   # outward: a solid box
    return room, box[1:]                                              # the box's floor face rests on the floor


def _grid(q, k):
    """Quad q (4,3) as k x k quads, each split into two triangles."""
    u = np.linspace(0, 1, k + 1)
    P = ((1 - u)[:, None, None] * ((1 - u)[None, :, None] * q[0] + u[None, :, None] * q[1])
         + u[:, None, None] * ((1 - u)[None, :, None] * q[3] + u[None, :, None] * q[2]))   # (v, u, 3)
    verts = P.reshape(-1, 3)
    idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return verts, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def scene(k):
    s = rc.Scene()
    white = s.add_material(reflectance=(0.6,) * 3)
    for group in _quads():
        for q in group:
            if k == 1:
                s.add_mesh(q, [[0, 1, 2, 3]], material=white)
            else:
                s.add_mesh(*_grid(q, k), material=white)
    s.add_point_light((1.0, 3.0, 2.5), power=(300.0,) * 3)
    return s


def floor_points():
    x, y = np.meshgrid(np.linspace(0.1, 3.9, 12), np.linspace(0.1, 3.9, 12))
    p = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
    keep = ~((np.abs(p[:, 0] - 2) < 0.45) & (np.abs(p[:, 1] - 2) < 0.45))   # not under the box
    return p[keep]


def _faces_at(s, pts):
    """The face of `s` that holds each floor point (z = 0, facing up)."""
    out = np.full(len(pts), -1)
    for mesh in s.meshes:
        V = mesh.vertices
        for fi, poly in enumerate(mesh.polygons):
            T = V[poly]
            if not np.allclose(T[:, 2], 0) or np.cross(T[1] - T[0], T[2] - T[0])[2] <= 0:
                continue
            lo, hi = T.min(axis=0) - 1e-9, T.max(axis=0) + 1e-9
            cand = np.flatnonzero((out < 0) & np.all((pts[:, :2] >= lo[:2]) & (pts[:, :2] <= hi[:2]), axis=1))
            for i in cand:   # inside the triangle (or quad) by barycentric signs in the plane
                q = pts[i, :2]
                inside = all(np.cross(T[(j + 1) % len(T), :2] - T[j, :2], q - T[j, :2]) >= -1e-12 for j in range(len(T)))
                if inside:
                    out[i] = mesh.first_face + fi
    assert np.all(out >= 0)
    return out


def _converged(s, **overrides):
    """A draft solver of scene `s`, stepped to the end (its model and caster stay at hand)."""
    solver = rc.Solver(s, rc.Settings.preset("draft", **overrides))
    while not solver.step(1.0):
        pass
    return solver


@pytest.fixture(scope="module")
def solves():
    pts = floor_points()
    out = {}
    for k in (1, 8):
        s = scene(k)
        r = rc.solve(s, rc.Settings.preset("draft"))
        out[k] = (r, r.radiance_at(pts, _faces_at(s, pts)))
    return out


def test_tessellated_scene_costs_about_the_same(solves):
    (r1, _), (r8, _) = solves[1], solves[8]
    faces1 = sum(len(m.polygons) for m in scene(1).meshes)
    faces8 = sum(len(m.polygons) for m in scene(8).meshes)
    assert faces8 == 128 * faces1
    # measured: 215 -> 239 patches, 1494 -> 1198 shots (the 0.5 m triangles share 0.8 m patches);
    # sized per face, each triangle was a patch: 1424 patches, 9098 shots
    assert r8.stats["patches"] <= 1.5 * r1.stats["patches"], (r1.stats["patches"], r8.stats["patches"])
    assert r8.stats["shots"] <= 2.0 * r1.stats["shots"], (r1.stats["shots"], r8.stats["shots"])


def test_tessellated_scene_gives_the_same_light(solves):
    (_, v1), (_, v8) = solves[1], solves[8]
    nrms = np.sqrt(np.mean((v8.sum(1) - v1.sum(1)) ** 2)) / v1.sum(1).mean()
    # measured 2.4 % (mean 1.0003): the direct light is exact at each point in both, the indirect
    # light differs by the two meshes' discretisation (draft's own error on the Cornell box is 1.7 %)
    assert nrms < 0.03, nrms
    assert abs(v8.sum() / v1.sum() - 1) < 0.01


def test_final_gather_takes_the_tessellated_scene_to_the_quads_light(solves):
    """The tessellated room's patches are clusters of triangles, so the plan gathers each element's
    indirect light again after convergence (gather.py); without it each one-element triangle keeps
    the few hemi-cube pixels it was shot, and the floor departs further from the quads' light."""
    (_, v1), (r8, v8) = solves[1], solves[8]
    assert r8.plan.needs["final_gather"] and not solves[1][0].plan.needs["final_gather"]
    s = scene(8)
    pts = floor_points()
    shot = rc.solve(s, rc.Settings.preset("draft", gather_resolution=0))
    assert not shot.plan.needs["final_gather"]
    v_shot = shot.radiance_at(pts, _faces_at(s, pts))

    def nrms(v):
        return np.sqrt(np.mean((v.sum(1) - v1.sum(1)) ** 2)) / v1.sum(1).mean()
    assert nrms(v8) < 0.8 * nrms(v_shot), (nrms(v8), nrms(v_shot))


def test_a_preview_interpolates_where_the_result_gathers():
    """A live preview (Solver.result(preview=True)) costs no gather rays: it is the interpolated
    light, bit for bit what the same solve gives with the gather off."""
    s, pts = scene(8), floor_points()
    faces = _faces_at(s, pts)
    solver = _converged(s)
    gathered = solver.result().radiance_at(pts, faces)
    rays = solver.model.caster.rays
    preview = solver.result(preview=True).radiance_at(pts, faces)
    assert solver.model.caster.rays - rays < 10 * len(pts)   # shadow and burial probes only: no gather
    plain = _converged(s, gather_resolution=0)
    np.testing.assert_array_equal(preview, plain.result().radiance_at(pts, faces))
    assert np.abs(gathered - preview).max() > 1e-3 * preview.max()


@pytest.mark.parametrize("k", [1, 8])
def test_a_gathering_ray_reads_the_interpolated_radiance_where_it_hits(k):
    """gather.SeenRadiance's per-element affine map gives the same corner blend as the exact point
    location (interpolation.element_weights) on the room's grid quads (k = 1) and its triangles
    (k = 8), at points inside each element; a hit just outside its element's corner reads the
    corner's value, not an extrapolation."""
    from radiosity_core.gather import SeenRadiance
    from radiosity_core.interpolation import CornerValues, element_weights
    solver = rc.Solver(scene(k), rc.Settings.preset("draft"))
    d = solver.model.disc
    values = np.random.default_rng(3).random((len(d.e_area), 3))
    corners = CornerValues(d, d.e_area, values)
    seen = SeenRadiance(d, corners.cv)
    rng = np.random.default_rng(4)
    e = rng.integers(0, len(d.e_area), 2000)
    Q = d.e_verts[e]
    a, b = rng.random((2, len(e)))
    quad = d.e_nv[e] == 4
    fold = ~quad & (a + b > 1)
    a[fold], b[fold] = 1 - a[fold], 1 - b[fold]
    far = np.where(quad[:, None], Q[:, 3], Q[:, 2])
    p = Q[:, 0] + a[:, None] * (Q[:, 1] - Q[:, 0]) + b[:, None] * (far - Q[:, 0])
    parallel = quad & (np.linalg.norm(Q[:, 0] + Q[:, 2] - Q[:, 1] - Q[:, 3], axis=1) < 1e-9)
    ok = ~quad | parallel
    assert ok.sum() > 1000
    exact = corners.interpolate(e, element_weights(d, e, p))
    np.testing.assert_allclose(seen.at(e[ok], p[ok]), exact[ok], rtol=1e-9, atol=1e-12)
    outside = Q[:, 0] - 0.2 * (Q[:, 1] - Q[:, 0]) - 0.2 * (far - Q[:, 0])   # beyond corner 0
    np.testing.assert_allclose(seen.at(e, outside), corners.cv[e, 0], rtol=1e-9, atol=1e-12)


def test_corners_at_one_point_of_a_flat_surface_share_one_gather():
    """The corners of the triangles around a vertex of the tessellated floor lie at one point with
    one normal: the final gather is cast once for them (its rays are counted once), and they read the
    same light whichever triangle each belongs to."""
    s = scene(8)
    solver = _converged(s)
    result = solver.result()
    assert result.plan.needs["final_gather"]
    mesh = s.meshes[0]                                     # the room's floor, as 8 x 8 x 2 triangles
    V, polys = mesh.vertices, np.asarray(mesh.polygons)
    inner = np.flatnonzero((np.abs(V[:, 0] - 2) < 1.2) & (np.abs(V[:, 1] - 2) > 0.6) & (np.abs(V[:, 1] - 2) < 1.9))
    v = int(inner[0])
    around = np.flatnonzero((polys == v).any(axis=1))
    assert len(around) >= 3
    pts = np.repeat(V[v][None], len(around), axis=0)
    result.radiance_at(pts[:1], mesh.first_face + around[:1])   # the gather's view of the elements, built once
    rays = solver.model.caster.rays
    L = result.radiance_at(pts, mesh.first_face + around)
    shared = solver.model.caster.rays - rays
    one = solver.model.caster.rays
    result.radiance_at(pts[:1], mesh.first_face + around[:1])
    assert shared == solver.model.caster.rays - one        # as many rays as for one corner
    np.testing.assert_array_equal(L, np.repeat(L[:1], len(L), axis=0))


def test_corners_of_a_faceted_surface_share_a_gather_and_keep_their_own_light():
    """On a gently curved floor (its triangles' normals a few degrees apart), the corners around a
    vertex share one gather (rays cast once), each weighing the rays by its own cosine: within
    1.5 % of what each corner reads when gathered alone, and not all equal (each keeps its own
    tilt toward the lamp and the walls)."""
    s = rc.Scene()
    white = s.add_material(reflectance=(0.6,) * 3)
    room, box = _quads()
    for q in room[1:] + box:
        s.add_mesh(*_grid(q, 8), material=white)
    V, T = _grid(room[0], 8)
    V = V.copy()
    V[:, 2] += 0.15 * np.cos(np.pi * (V[:, 0] - 2) / 4) * np.cos(np.pi * (V[:, 1] - 2) / 4)
    floor = s.meshes[-1].first_face + len(s.meshes[-1].polygons) if s.meshes else 0
    s.add_mesh(V, T, material=white)
    s.add_point_light((1.0, 3.0, 2.5), power=(300.0,) * 3)
    solver = _converged(s)
    result = solver.result()
    assert result.plan.needs["final_gather"]
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    v = int(np.argmin(np.linalg.norm(V[:, :2] - [1.0, 3.0], axis=1)))
    around = np.flatnonzero((T == v).any(axis=1))
    angle = np.degrees(np.arccos(np.clip(n[around] @ n[around].mean(0) / np.linalg.norm(n[around].mean(0)), -1, 1)))
    assert len(around) >= 4 and 0.5 < angle.max() < 12, angle
    pts = np.repeat(V[v][None], len(around), axis=0)
    result.radiance_at(pts[:1], floor + around[:1])   # the gather's view of the elements, built once
    rays = solver.model.caster.rays
    shared = result.radiance_at(pts, floor + around)
    cast = solver.model.caster.rays - rays
    alone = np.array([result.radiance_at(pts[i:i + 1], floor + around[i:i + 1])[0] for i in range(len(around))])
    assert cast < 1.5 * (solver.model.caster.rays - rays - cast) / len(around)
    np.testing.assert_allclose(shared, alone, rtol=0.015)
    assert np.ptp(shared[:, 0]) > 1e-4 * shared[:, 0].mean()


def test_outputs_are_evaluated_in_steps_that_give_the_same_light(monkeypatch):
    """Result.iter_evaluate yields between bounded steps (the corner values the gather reads are
    built in steps too), its fractions never go back and end at 1, and it returns what one
    evaluate() call does."""
    s, pts = scene(8), floor_points()
    faces = _faces_at(s, pts)
    solver = _converged(s)
    whole = solver.result().evaluate(pts, faces)
    monkeypatch.setattr(rc.Result, "RAYS_PER_STEP", 3000)
    steps = solver.result().iter_evaluate(pts, faces)
    fractions = []
    while True:
        try:
            fractions.append(next(steps))
        except StopIteration as stop:
            stepped = stop.value
            break
    assert len(fractions) >= 7 and fractions[-1] == pytest.approx(1.0)   # the corner values in 6 steps
    assert all(b >= a for a, b in zip(fractions, fractions[1:]))
    np.testing.assert_array_equal(stepped[0], whole[0])
    np.testing.assert_array_equal(stepped[1], whole[1])

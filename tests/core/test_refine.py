"""Adaptive refinement: only where the interpolated light changes fast (here the soft edge of the
skylight a low table keeps off the floor), never on a flat field; there it gets closer to a fine
reference than a uniform mesh with more elements, and the flux balance holds."""
import numpy as np

import cornell_reference
from closed_form import add_box, energy_residual, rect_z
import radiosity_core as rc
from radiosity_core import refine
from radiosity_core.scenes import box_inward, cornell_box

TABLE = (1.3, 2.7)      # the table top covers x, y in this range, 0.25 above a 4 x 4 floor


def table_under_sky():
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    s.add_mesh(np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0]], float), np.array([[0, 1, 2, 3]]), material=grey)
    a, b = TABLE
    s.add_mesh(np.array([[a, a, .25], [a, b, .25], [b, b, .25], [b, a, .25]], float), np.array([[0, 1, 2, 3]]),
               material=grey, two_sided=True)
    s.sky = np.ones(3)
    return s


def floor_points():
    g = np.linspace(0.02, 3.98, 60)
    X, Y = np.meshgrid(g, g)
    return np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)


def nrms(r, ref, pts):
    a = r.radiance_at(pts, np.zeros(len(pts), int)).sum(1)
    b = ref.radiance_at(pts, np.zeros(len(pts), int)).sum(1)
    return np.sqrt(np.mean((a - b) ** 2)) / b.mean()


def edge_distance(p):
    """Distance in the floor plane from the outline of the table's footprint."""
    a, b = TABLE
    c, h = (a + b) / 2, (b - a) / 2
    q = np.abs(p[:, :2] - c) - h
    outside = np.linalg.norm(np.maximum(q, 0), axis=1)
    inside = np.minimum(np.max(q, axis=1), 0)
    return np.abs(outside + inside)


def test_flat_field_is_not_refined():
    # a furnace has no gradient at all: every element keeps its size
    s2 = rc.Scene()
    m = s2.add_material(reflectance=(0.5,) * 3, emission=(1.0,) * 3)
    s2.add_mesh(np.concatenate(box_inward(0, 1, 0, 1, 0, 1)), np.arange(24).reshape(6, 4), material=m)
    r = rc.solve(s2, rc.Settings.preset("draft", refine=0.01))
    assert r.stats["refined_patches"] == 0
    assert r.plan.needs["refinement"]


def test_refined_elements_gather_at_the_shadow_edge():
    s = table_under_sky()
    base = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=1))
    r = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=1, refine=0.05))
    assert r.stats["patches"] == base.stats["patches"]
    assert r.stats["elements"] > 3 * base.stats["elements"]
    d = r._model.disc
    floor = (d.e_face == 0) & (d.e_side > 0)
    size = d.e_size[floor]
    dist = edge_distance(d.e_centroid[floor] / r._model.scale + r._model.centre)
    coarse = size.max()
    fine = size < 0.3 * coarse                       # refined twice: a quarter of the base size
    assert fine.sum() > 100
    # the finest elements lie along the soft shadow edge (the open fraction of the floor's sky falls
    # from 0.99 to 0.1 between about 0.7 outside the footprint's outline and 0.3 inside it, three table
    # heights), none far from it on the open floor
    assert np.mean(dist[fine] < 0.8) > 0.9
    assert not np.any(fine & (dist > 1.2))
    # and most of the open floor far from the table keeps the base size
    far = dist > 1.0
    assert np.mean(size[far] > 0.9 * coarse) > 0.8


def test_refined_beats_a_uniform_mesh_with_more_elements():
    s = table_under_sky()
    pts = floor_points()
    # the reference's elements (9 x 9 per patch) share no centres with the refined ones (1 -> 2 -> 4 per
    # side): the skylight is sampled per element by a coarse hemi-cube whose staircase would otherwise
    # reward a mesh that samples at the reference's own points (7 x 7 and 9 x 9 differ by 1 %)
    ref = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=9))
    refined = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=1, refine=0.05))
    coarser = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=2))
    uniform = rc.solve(s, rc.Settings.preset("medium", elements_per_patch=3))
    assert refined.stats["elements"] < uniform.stats["elements"]
    e_ref = nrms(refined, ref, pts)
    e_coarser, e_uni = nrms(coarser, ref, pts), nrms(uniform, ref, pts)
    # measured: refined 1.3 % with 1134 elements, uniform 1.6 % with 1728 and 2.6 % with 768
    assert e_ref < 0.9 * e_uni, (e_ref, e_uni)
    assert e_ref < 0.6 * e_coarser, (e_ref, e_coarser)
    # the skylight re-evaluated at the children: the flux balance holds, and the light gained beyond
    # the parents' single samples is a small correction
    assert energy_residual(refined.stats) < 1e-12
    assert abs(refined._solver.refine_gain) < 0.02 * float(np.sum(refined._solver.emitted))


def test_cornell_refinement_keeps_balance_and_averages():
    s, faces = cornell_box()
    base = rc.solve(s, rc.Settings.preset("draft"))
    ref = rc.solve(s, rc.Settings.preset("draft", refine=0.03))
    assert ref.stats["refined_patches"] > 0
    assert ref.stats["elements"] > base.stats["elements"]
    assert ref.stats["patches"] == base.stats["patches"]
    assert energy_residual(ref.stats) < 1e-12
    # redistribution within parents (the extrapolated tail of the accelerated solve included): face
    # averages move only by the better direct integration
    big = base.face_area > 0.01
    np.testing.assert_allclose(ref.face_radiance[big], base.face_radiance[big], rtol=0.03)
    pts = np.array([[0.2, 0.0, 0.3], [0.45, 0.0, 0.1]])
    L = ref.radiance_at(pts, [0, 0])
    assert np.all(np.isfinite(L)) and np.all(L >= 0) and L.sum() > 0
    assert not np.any(ref.element_radiance < 0)


def test_cornell_refined_beats_a_uniform_mesh_of_as_many_elements():
    """Against the converged Cornell box (benchmarks/references/cornell_reference.npz, point nRMS at its
    lightmap texels): patches 1/12 with one element each, refined once where the light bends, against
    uniform patches 1/16 with one element each (as many elements). The children gather their
    reflected light with exact factors; the hemi-cube's pixel counts they used to inherit from their
    parents left the refined mesh behind the uniform one. Measured: refined 0.63 % with 3,231
    elements (0.75 % before the gather), uniform 0.71 % with 3,125."""
    z = cornell_reference.load()
    pts, fids, L_ref = z["points"], z["faces"], z["point"]
    seen = L_ref.max(axis=1) > 0
    s, _ = cornell_box()

    def err(r):
        L = r.radiance_at(pts[seen], fids[seen])
        return float(np.sqrt(np.sum((L - L_ref[seen]) ** 2) / np.sum(L_ref[seen] ** 2)))
    refined = rc.solve(s, rc.Settings.preset("medium", patch_fraction=1 / 12, elements_per_patch=1, refine=0.02,
                                             refine_levels=1))
    uniform = rc.solve(s, rc.Settings.preset("medium", patch_fraction=1 / 16, elements_per_patch=1))
    assert refined.stats["elements"] < 1.1 * uniform.stats["elements"]
    assert err(refined) < 0.95 * err(uniform), (err(refined), err(uniform))
    assert energy_residual(refined.stats) < 1e-12


def box_on_floor():
    """A 0.8 m box on a 4 x 4 floor, under a 2 x 2 light: the floor is cut along the box's four
    sides (contact.py)."""
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    floor = s.add_mesh(rect_z(0, 4, 0, 4, 0), [[0, 1, 2, 3]], material=grey)[0]
    box = add_box(s, (1.6, 2.4, 1.6, 2.4, 0, 0.8), grey, outward=True)
    lamp = s.add_material(emission=(5,) * 3)
    s.add_mesh(rect_z(1, 3, 1, 3, 3, up=False), [[0, 1, 2, 3]], material=lamp)
    return s, floor, box


def test_contact_lines_are_refined_and_nothing_else():
    s, floor, box = box_on_floor()
    base = rc.solve(s, rc.Settings.preset("draft", contact_refine=0))
    r = rc.solve(s, rc.Settings.preset("draft"))
    d0, d1 = base._model.disc, r._model.disc
    on_line = refine.on_contact_line(d0, base.element_area)
    touching = np.unique(d0.e_patch[on_line])
    # both sides of each line: the floor it cuts, the box's sides and bottom that cut it (not its top)
    assert set(np.unique(d0.e_face[on_line]).tolist()) == {floor, *box[:1], *box[2:]}
    assert r.stats["refined_patches"] == touching.size
    # the patches along the lines have 2 x 2 times the elements; every other patch keeps its own
    n0, n1 = (np.bincount(d.e_patch, minlength=len(d.p_area)) for d in (d0, d1))
    assert np.array_equal(n1[touching], 4 * n0[touching])
    others = np.setdiff1d(np.arange(len(n0)), touching)
    assert np.array_equal(n1[others], n0[others])
    assert energy_residual(r.stats) < 1e-12
    assert r.plan.needs["refinement"] and "4 contact line(s)" in r.plan.reasons["refinement"]
    assert not base.plan.needs["refinement"] and "stay coarse" in base.plan.reasons["refinement"]
    # the time estimate knows before the solve how many children the pass will make (one pass: each
    # flagged element becomes four, so the mesh grows by three quarters of them), and charges for them
    children = refine.contact_children(d0, base.element_area, 1)
    assert children == 4 * n0[touching].sum() and len(d1.e_area) - len(d0.e_area) == 3 * children // 4
    assert refine.contact_children(d0, base.element_area, 2) == 5 * children
    assert r.stats["estimated_seconds"] > base.stats["estimated_seconds"]


def test_a_scene_without_contact_lines_is_not_refined():
    r = rc.solve(table_under_sky(), rc.Settings.preset("draft"))
    assert r.stats["contact_cuts"] == 0 and r.stats["refined_patches"] == 0
    assert not r.plan.needs["refinement"] and "no contact lines" in r.plan.reasons["refinement"]


def test_a_refined_patch_meets_its_neighbours_without_a_seam():
    """Where a refined patch (6 x 6 elements) meets an unrefined one (3 x 3), every other fine corner
    lies inside a coarse element's edge; it takes the coarse edge's value there, so the indirect
    light is continuous across the seam (it jumped by up to 11 % here before). Not beside the box's
    corners: there a coarse edge of the next piece runs past a contact line's end, while the fine
    side's corner at the end bends with the line (measured: up to 39 % of the local indirect light,
    at one fine edge beside each of three corners)."""
    from radiosity_core.interpolation import locate
    s, floor, _ = box_on_floor()
    r = rc.solve(s, rc.Settings.preset("medium", contact_refine=1))
    m, d = r._model, r._model.disc
    fl = np.flatnonzero((d.e_face == floor) & (r.element_area > 0))
    v = d.e_verts[fl] / m.scale + m.centre
    mid = ((v + np.roll(v, -1, axis=1)) / 2).reshape(-1, 3)
    inward = np.repeat(d.e_centroid[fl] / m.scale + m.centre, 4, axis=0) - mid
    a_pts, b_pts = mid + 1e-6 * inward, mid - 1e-6 * inward
    ea, _ = locate(d, (a_pts - m.centre) * m.scale, np.full(len(mid), floor), 1, m.face_count)
    eb, _ = locate(d, (b_pts - m.centre) * m.scale, np.full(len(mid), floor), 1, m.face_count)
    a, _ = r.evaluate(a_pts, floor, quantity="indirect")
    b, _ = r.evaluate(b_pts, floor, quantity="indirect")
    ok = (eb >= 0) & (a[:, 0] > 0) & (b[:, 0] > 0)
    seam = ok & (d.e_size[np.maximum(eb, 0)] > 1.5 * d.e_size[ea])       # fine side a, coarse side b
    ends = np.array([[x, y, 0.0] for x in (1.6, 2.4) for y in (1.6, 2.4)])
    seam &= np.linalg.norm(mid[:, None, :] - ends[None], axis=2).min(axis=1) > 0.35
    assert seam.sum() > 20
    assert np.max(np.abs(a[seam, 0] / b[seam, 0] - 1)) < 1e-4


def test_the_floor_is_one_surface_around_a_box_corner():
    """The floor's cuts run on from the box's sides (contact.py); at a contact line's end, the
    elements beyond it lie on neither side of the line and share its end corner with both, so the
    indirect light is continuous across the run-on right up to the box's corner (draft, where the
    pieces' grids conform: it jumped by 3.3 % of the floor's radiance within 10 cm of a corner)."""
    s, floor, _ = box_on_floor()
    r = rc.solve(s, rc.Settings.preset("draft"))
    mean = r.face_radiance[floor].sum()
    t = np.linspace(0.002, 0.3, 150)
    worst = 0.0
    for corner, away in (((1.6, 1.6), (-1, -1)), ((2.4, 2.4), (1, 1)), ((2.4, 1.6), (1, -1)), ((1.6, 2.4), (-1, 1))):
        for axis in (0, 1):           # the run-on of each of the two sides meeting at the corner
            p = np.zeros((len(t), 3))
            p[:, axis] = corner[axis]
            p[:, 1 - axis] = corner[1 - axis] + away[1 - axis] * t
            one, other = p.copy(), p.copy()
            one[:, axis] += 1e-4
            other[:, axis] -= 1e-4
            jump = r.evaluate(one, floor, quantity="indirect")[0] - r.evaluate(other, floor, quantity="indirect")[0]
            worst = max(worst, float(np.max(np.abs(jump.sum(1))) / mean))
    assert worst < 1e-3, worst


def test_beyond_the_pair_budget_the_gather_takes_the_near_shooters_and_keeps_the_far_light(monkeypatch):
    """Past EXACT_GATHER_PAIRS (shooters x children), the children gather only their near shooters
    exactly and take the far light from their parent: far fewer receiver evaluations, the balance
    exact, and the refined elements' light close to gathering from every shooter. Boxes spread over
    a 16 m floor under the sky, so most shooters are far from most contact lines."""
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    s.add_mesh(rect_z(0, 16, 0, 16, 0), [[0, 1, 2, 3]], material=grey)
    for x, y in ((2, 2), (12, 3), (7, 8), (3, 13), (13, 13)):
        add_box(s, (x, x + 1, y, y + 1, 0, 1), grey, outward=True)
    s.sky = np.ones(3)
    evaluated = []
    seen_from = refine._seen_from

    def counted(ff1, j, shot_j, shot, pts, *rest):
        evaluated.append(len(pts))
        return seen_from(ff1, j, shot_j, shot, pts, *rest)

    monkeypatch.setattr(refine, "_seen_from", counted)
    every = rc.solve(s, rc.Settings.preset("draft"))
    n_every, evaluated[:] = sum(evaluated), []
    monkeypatch.setattr(refine, "EXACT_GATHER_PAIRS", 0)
    near = rc.solve(s, rc.Settings.preset("draft"))
    n_near = sum(evaluated)
    assert 0 < n_near < 0.25 * n_every, (n_near, n_every)
    assert energy_residual(near.stats) < 1e-12
    d = near._model.disc
    assert len(d.e_area) == len(every._model.disc.e_area)
    refined = np.isin(d.e_patch, np.unique(d.e_patch[refine.on_contact_line(every._model.disc, every.element_area)]))
    a, b = near.element_radiance[refined].sum(1), every.element_radiance[refined].sum(1)
    w = near.element_area[refined]
    assert abs(np.average(a, weights=w) / np.average(b, weights=w) - 1) < 0.01
    assert np.sqrt(np.average((a - b) ** 2, weights=w)) / np.average(b, weights=w) < 0.03


def test_a_pass_that_cannot_fit_max_elements_is_refused_before_the_finer_model(monkeypatch):
    from radiosity_core import model
    s, _, _ = box_on_floor()
    base = rc.solve(s, rc.Settings.preset("draft", contact_refine=0))
    E0 = base.stats["elements"]
    built = []
    init = model.Model.__init__

    def counted(self, *args, **kwargs):
        built.append(kwargs.get("patch_m") is not None)
        init(self, *args, **kwargs)

    monkeypatch.setattr(model.Model, "__init__", counted)
    r = rc.solve(s, rc.Settings.preset("draft", max_elements=E0 + 10))
    assert r.stats["refined_patches"] == 0 and r.stats["elements"] == E0
    assert any(w.startswith("refinement stopped") and "max_elements" in w for w in r.stats["warnings"])
    assert built == [False]   # the solver's own model only, no finer one
    assert energy_residual(r.stats) < 1e-12

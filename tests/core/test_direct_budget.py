"""Direct light in scenes too big to re-evaluate it at every point (Settings.direct_pair_budget):
emitters still shoot exact factors to every element, and the direct light is interpolated from the
elements like the indirect light. Only beyond element_direct_budget too do they shoot with the
hemi-cube, whose pixel counts are a coin toss for elements smaller than a pixel's footprint."""
import numpy as np
import pytest

from closed_form import add_box, energy_residual, rect_z
import radiosity_core as rc

BOX = (1.6, 2.4)        # a 0.8 m box on a 4 x 4 floor, lit from one side by a 1 x 1 lamp 3 m up


def box_beside_lamp():
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    s.add_mesh(rect_z(0, 4, 0, 4, 0), [[0, 1, 2, 3]], material=grey)
    a, b = BOX
    add_box(s, (a, b, a, b, 0, 0.8), grey, outward=True)
    lamp = s.add_material(emission=(5,) * 3)
    s.add_mesh(rect_z(1.5, 2.5, 0.5, 1.5, 3, up=False), [[0, 1, 2, 3]], material=lamp)
    return s


def floor_points():
    g = np.linspace(0.05, 3.95, 50)
    X, Y = np.meshgrid(g, g)
    p = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    return p[~np.all(np.abs(p[:, :2] - 2) < 0.42, axis=1)]   # not under the box


@pytest.fixture(scope="module")
def solves():
    s, pts = box_beside_lamp(), floor_points()
    out = {}
    for name, kw in {"points": {}, "elements": dict(direct_pair_budget=0),
                     "hemicube": dict(direct_pair_budget=0, element_direct_budget=0)}.items():
        r = rc.solve(s, rc.Settings.preset("medium", **kw))
        out[name] = (r, r.radiance_at(pts, np.zeros(len(pts), int)).sum(1))
    return s, pts, out


def nrms(v, ref):
    return float(np.sqrt(np.mean((v - ref) ** 2)) / ref.mean())


def test_over_the_budget_elements_receive_exact_direct_light(solves):
    _, _, out = solves
    ref = out["points"][1]
    for name, (r, _) in out.items():
        assert r.stats["direct_light"] == name
        assert energy_residual(r.stats) < 1e-12
    said = " ".join(out["elements"][0].stats["warnings"])
    assert "direct-light budget" in said and "exact factors" in said and "interpolated" in said
    assert "hemi-cube" in " ".join(out["hemicube"][0].stats["warnings"])
    # the floor against the solve that re-evaluates the direct light at every point (measured:
    # elements 2.2 %, hemi-cube 6.8 %: its elements get about one pixel of the lamp each)
    e_elements, e_hemicube = nrms(out["elements"][1], ref), nrms(out["hemicube"][1], ref)
    assert e_elements < 0.035 and e_elements < 0.5 * e_hemicube, (e_elements, e_hemicube)
    # both put the same light on the floor: the difference is where, not how much
    faces = [r.face_radiance[0].sum() for r, _ in out.values()]
    assert np.ptp(faces) < 0.01 * faces[0], faces


def test_the_shadow_in_elements_is_what_refinement_refines(solves):
    """With the direct light in the elements, its shadows and the dark line at the box's foot are
    theirs to draw: refinement flags where it changes fast (Cohen et al. 1986) and gets closer to the
    per-point solve (measured at draft: 10.4 % -> 2.6 % with 19 of 179 patches refined)."""
    s, pts, out = solves
    ref = out["points"][1]
    coarse = rc.solve(s, rc.Settings.preset("draft", direct_pair_budget=0, contact_refine=0))
    fine = rc.solve(s, rc.Settings.preset("draft", direct_pair_budget=0, contact_refine=0, refine=0.02))
    assert fine.stats["refined_patches"] > 0 and energy_residual(fine.stats) < 1e-12
    e0, e1 = (nrms(r.radiance_at(pts, np.zeros(len(pts), int)).sum(1), ref) for r in (coarse, fine))
    assert e1 < 0.5 * e0, (e0, e1)
    # the warning about the budget survives refinement's new mesh
    assert any("direct-light budget" in w for w in fine.stats["warnings"])

"""The counts plan_estimate plans before anything is built (the add-on's pre-bake estimate) against
what the mesher and the solver make: equal where contact lines are not cut, near where they are,
and the time estimate from them near the solver's own."""

import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core import plan_estimate
from radiosity_core.scenes import box_inward, cornell_box


def _small_faces_room(boxes=60):
    """A 4 x 4 x 3 m room whose floor is 3,200 triangles of 10 cm, with `boxes` small boxes (detail
    parts smaller than a patch) standing on it, a lamp and a window's sky."""
    s = rc.Scene()
    wall = s.add_material(reflectance=(0.6, 0.5, 0.4))
    box = s.add_material(reflectance=(0.3, 0.5, 0.7))
    n = 40
    xs = np.linspace(0, 4, n + 1)
    V = np.array([(x, y, 0.0) for y in xs for x in xs])
    q = np.array([(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
                  for j in range(n) for i in range(n)])
    s.add_mesh(V, np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]), material=wall)
    walls = box_inward(0, 4, 0, 4, 0, 3)[1:]     # the room without its floor
    s.add_mesh(np.concatenate(walls), np.arange(4 * len(walls)).reshape(-1, 4), material=wall)
    rng = np.random.default_rng(3)
    for _ in range(boxes):
        x, y = rng.uniform(0.5, 3.5, 2)
        h = rng.uniform(0.03, 0.08)
        cube = [f[::-1].copy() for f in box_inward(x - h, x + h, y - h, y + h, 0.0, 2 * h)]   # outward
        s.add_mesh(np.concatenate(cube), np.arange(24).reshape(6, 4), material=box)
    s.add_point_light((2.0, 2.0, 2.5), power=(300.0,) * 3)
    s.set_sky((0.1,) * 3)
    return s


def _counts(scene, settings):
    solver = rc.Solver(scene, settings)
    d = solver.model.disc
    return solver, len(d.p_area), len(d.e_area)


@pytest.mark.parametrize("preset", ["draft", "medium"])
def test_without_contact_cuts_the_plan_is_the_meshers(preset):
    """Contact lines not cut (more faces than contact_max_faces, as on any real scene): the plan
    follows the mesher's sizing, budget and clustering, so its counts are the mesher's."""
    scene = _small_faces_room()
    settings = rc.Settings.preset(preset, contact_max_faces=0)
    plan = plan_estimate.plan_counts(scene, settings)
    solver, patches, elements = _counts(scene, settings)
    assert plan.patches == patches and plan.elements == elements
    assert plan.emitter_patches == len(solver.emitter_patches)
    assert plan.gathers == solver.plan.needs["final_gather"] and plan.occluded == solver.occlusion
    assert plan.near == pytest.approx(solver.ff.mean_near_receivers(), rel=0.5)
    assert plan.solve_seconds(settings) == pytest.approx(solver.estimated_seconds, rel=0.25)


@pytest.mark.parametrize("scene_of", [lambda: cornell_box()[0], _small_faces_room], ids=["cornell", "small faces"])
def test_with_contact_cuts_the_plan_is_near_the_meshers(scene_of):
    """Contact lines cut (the boxes on the floor): the plan counts the pairs that cut each other and
    what their cuts add instead of cutting, so its counts are near the mesher's, not equal; its
    contact refinement is a guess along the lines."""
    scene = scene_of()
    settings = rc.Settings.preset("draft")
    plan = plan_estimate.plan_counts(scene, settings)
    solver, patches, elements = _counts(scene, settings)
    assert 0.75 < plan.patches / patches < 1.33 and 0.75 < plan.elements / elements < 1.33
    assert plan.contact_pairs > 0
    assert 0.6 < plan.solve_seconds(settings) / solver.estimated_seconds < 1.5


def test_the_plan_builds_nothing(monkeypatch):
    """The panel runs it on demand, so it must stay cheap: it cuts no contact line and builds no
    model (its cost beside the setup's is a benchmark's to show, not a timed test's)."""
    from radiosity_core import contact, model

    def refused(*args, **kwargs):
        raise AssertionError("the plan built what the solver builds")

    monkeypatch.setattr(contact, "cut_faces", refused)
    monkeypatch.setattr(model.Model, "__init__", refused)
    plan = plan_estimate.plan_counts(_small_faces_room(boxes=300), rc.Settings.preset("draft"))
    assert plan.patches > 0

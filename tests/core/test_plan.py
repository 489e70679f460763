"""The plan: each effect is switched off only where the scene does not need it, the planned solve
agrees with the forced everything-on solve, and it does measurably less work (asserted on counts)."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import box_inward, cornell_box, unit_cube

ALL = {"occlusion", "color", "interreflection"}


def grey_room(rho=0.5):
    s, faces = unit_cube(rho)
    return s


def test_convex_room_needs_no_visibility_and_casts_no_ray():
    s = grey_room()
    plan = rc.analyze(s)
    assert plan.needs["occlusion"] is False and "convex" in plan.reasons["occlusion"]
    planned = rc.solve(s, rc.Settings.preset("draft"))
    forced = rc.solve(s, rc.Settings.preset("draft", force={"occlusion"}))
    assert planned.stats["rays"] == 0
    assert forced.stats["rays"] > 100_000
    assert "forced" in forced.plan.reasons["occlusion"]
    # same answer within the hemi-cube's discretisation error (measured 0.2%)
    assert np.allclose(planned.face_radiance, forced.face_radiance, rtol=0.01)


def test_an_object_inside_the_room_turns_occlusion_on():
    s = grey_room()
    m = s.add_material(reflectance=(0.5,) * 3)
    q = [x[::-1] for x in box_inward(0.4, 0.6, 0.4, 0.6, 0.0, 0.2)]   # a box on the floor, outward
    s.add_mesh(np.concatenate(q), np.arange(24).reshape(6, 4), material=m)
    plan = rc.analyze(s)
    assert plan.needs["occlusion"] is True


# 3 x 3 elements: symmetric patches tie for the brightest, and which one shot first hung on the
# rounding of a one-band against a three-band sum (5.5e-6 apart before Solver._pick compared on a grid)
@pytest.mark.parametrize("elements_per_patch", [2, 3])
def test_grey_scene_is_solved_in_one_band(elements_per_patch):
    s = grey_room()
    planned = rc.solve(s, rc.Settings.preset("draft", elements_per_patch=elements_per_patch))
    forced = rc.solve(s, rc.Settings.preset("draft", elements_per_patch=elements_per_patch, force={"color"}))
    assert planned.plan.needs["color"] is False and planned.stats["bands"] == 1
    assert forced.stats["bands"] == 3
    np.testing.assert_allclose(planned.face_radiance, forced.face_radiance, rtol=1e-9)
    assert np.all(planned.face_radiance[:, 0] == planned.face_radiance[:, 2])


def test_coloured_scene_keeps_three_bands():
    s, _ = cornell_box()
    assert rc.analyze(s).needs["color"] is True


def test_no_reflection_means_one_direct_pass():
    s = rc.Scene()
    black = s.add_material(reflectance=(0.0,) * 3)
    lamp = s.add_material(emission=(1.0,) * 3)
    quads = box_inward(0, 1, 0, 1, 0, 1)
    s.add_mesh(np.concatenate(quads), np.arange(24).reshape(6, 4), material=[black, lamp, black, black, black, black])
    planned = rc.solve(s, rc.Settings.preset("draft"))
    assert planned.plan.needs["interreflection"] is False
    # only the emitting patches shoot: nothing reflects, so there is no shooting loop
    emitting = planned.stats["shots"]
    forced = rc.solve(s, rc.Settings.preset("draft", force={"interreflection"}))
    assert forced.plan.needs["interreflection"] is True
    np.testing.assert_allclose(planned.face_radiance, forced.face_radiance, rtol=1e-12)
    assert emitting == forced.stats["shots"]   # forcing it on finds nothing more to shoot
    assert planned.stats["residual"] == 0.0


def test_light_stages_run_only_when_present():
    s = grey_room()
    r = rc.solve(s, rc.Settings.preset("draft"))
    assert not r.plan.needs["point_lights"] and not r.plan.needs["sun"] and not r.plan.needs["sky"]
    s.add_point_light((0.5, 0.5, 0.5), power=(1.0,) * 3)
    r2 = rc.solve(s, rc.Settings.preset("draft"))
    assert r2.plan.needs["point_lights"]
    assert r2.stats["emitted"].sum() > r.stats["emitted"].sum()
    # a lamp inside a convex room: nothing can block it, so its light needs no shadow ray either
    # (it cast one per element and per evaluated point before), and forcing occlusion changes nothing
    assert not r2.plan.needs["occlusion"] and r2.stats["rays"] == 0
    pts = np.array([[0.5, 0.5, 0.0], [0.2, 0.7, 0.0], [0.9, 0.1, 0.0]])
    faces = [f for f in range(s.face_count) if np.allclose(r2._model.disc.e_normal[r2._model.disc.e_face == f][0],
                                                              [0, 0, 1], atol=1e-9)]
    forced = rc.solve(s, rc.Settings.preset("draft", force={"occlusion"}))
    assert forced.stats["rays"] > 0
    assert np.allclose(r2.radiance_at(pts, faces[0]), forced.radiance_at(pts, faces[0]), rtol=0.01)
    assert r2._model.caster.rays == 0


def test_plan_lines_read_like_the_panel():
    lines = rc.analyze(grey_room()).lines()
    assert any(line.startswith("occlusion: off - ") for line in lines)
    assert any(line.startswith("color: off - ") for line in lines)
    assert all(" - " in line for line in lines)


@pytest.mark.parametrize("effect", ["occlusion", "color", "interreflection"])
def test_forcing_never_changes_the_answer_beyond_discretisation(effect):
    s, _ = cornell_box()
    a = rc.solve(s, rc.Settings.preset("draft"))
    b = rc.solve(s, rc.Settings.preset("draft", force={effect}))
    np.testing.assert_allclose(a.face_radiance, b.face_radiance, rtol=1e-9)

"""Bake end to end through the real bpy: the attribute equals the core's solution; every light type
follows Cycles' conventions; cancel keeps a partial result; bakes and Clear touch only our data."""
import math
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, extract, rc  # noqa: E402


def _lit_room(build):
    wall = build.material("Wall", base=(0.6, 0.5, 0.4))
    lamp = build.material("Lamp", base=(0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0), strength=5.0)
    room = build.box_room("Room", size=(4.0, 4.0, 3.0), material=wall)
    patch = build.mesh("Patch", [(1.5, 1.5, 2.99), (1.5, 2.5, 2.99), (2.5, 2.5, 2.99), (2.5, 1.5, 2.99)],
                       [(0, 1, 2, 3)], [lamp])
    build.light("Bulb", "POINT", location=(1.0, 3.0, 1.5), energy=150.0)
    return room, patch


def test_attribute_equals_core_solution_of_extracted_scene(build):
    room, patch = _lit_room(build)
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert report.ok and not report.cancelled

    # The same extraction solved by the core directly, evaluated at each corner of each mesh.
    ex = extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    result = rc.solve(ex.scene, rc.Settings.preset("draft"))
    by_name = {c.object_name: c for c in ex.chunks if c.writable}
    for ob in (room, patch):
        chunk = by_name[ob.name]
        for attr, side in (("Radiosity", +1), ("RadiosityBack", -1)):
            expected = build.core_at_corners(ob, chunk, result, side)
            got = build.corner_colors(ob, attr)
            np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-7, err_msg=f"{ob.name} {attr}")
    front = build.corner_colors(room)
    assert front.min() >= 0 and front.max() > 0.1  # a lit room, not an all-black attribute
    # The room's walls are two-sided (it is not a solid), and the outside sees no light at all.
    assert np.abs(build.corner_colors(room, "RadiosityBack")).max() < 1e-6
    assert room.data.color_attributes.active_color_name == "Radiosity"
    attr = room.data.color_attributes["Radiosity"]
    assert (attr.data_type, attr.domain) == ("FLOAT_COLOR", "CORNER")
    assert any(line.startswith("Energy") for line in report.lines)
    assert "Done" in bpy.context.scene.radiosity.last_report


def test_the_plan_is_shown_before_and_after_the_bake(build):
    """Issue 6: one line per effect with its reason, before the first shot (the panel shows it while
    the bake runs, the batch command prints it first) and after, with what each decision cost."""
    _lit_room(build)
    scene = bpy.context.scene
    job = bake.BakeJob(scene, quality="draft")
    before = scene.radiosity.last_report.splitlines()
    assert before[0] == "Plan before the bake:" and len(before) == 1 + len(job.solver.plan.needs)
    assert "  occlusion: on - " in before[1] and "  color: on - " in before[2]  # a coloured wall, a patch lamp
    assert any(line.startswith("  point lights: on - ") for line in before)
    while not job.step(0.1):
        pass
    report = job.finish()
    after = report.lines[report.lines.index("Plan (what each decision cost or saved):") + 1:]
    occlusion = next(line for line in after if line.startswith("  occlusion: on - "))
    rays = report.stats["rays"]
    assert rays > 0 and f"[{rays:,} rays, " in occlusion
    assert any(line.startswith("  interreflection: on - ") and f"[{report.stats['shots']:,} shots" in line
               for line in after)
    # a convex room with nothing inside: no visibility, and the report says what that saved
    for ob in list(bpy.data.objects):
        if ob.name in ("Patch", "Bulb"):
            bpy.data.objects.remove(ob)
    build.light("Bulb", "POINT", location=(2.0, 2.0, 1.5), energy=150.0)
    printed = []
    report = bake.run_bake(scene, quality="draft", on_plan=printed.extend)
    assert printed[0] == "Plan before the bake:" and printed[1].startswith("  occlusion: off - convex")
    assert report.stats["rays"] == 0
    assert any(line.startswith("  occlusion: off - ") and "[no ray cast" in line for line in report.lines)


def _floor_value(build, ob, point, attr="Radiosity"):
    pos = build.corner_positions(ob)
    i = int(np.argmin(np.linalg.norm(pos - np.asarray(point), axis=1)))
    assert np.linalg.norm(pos[i] - point) < 1e-6
    return build.corner_colors(ob, attr)[i]


RHO = (0.5, 0.4, 0.3)


def test_point_light_gives_cycles_irradiance(build):
    floor = build.grid("Floor", 8.0, 16, material=build.material("Grey", base=RHO))
    power, d = 1000.0, 2.0
    build.light("Point", "POINT", location=(0, 0, d), energy=power, shadow_soft_size=0.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    for x in (0.0, 2.0):
        r2 = x * x + d * d
        irradiance = power / (4 * math.pi * r2) * (d / math.sqrt(r2))
        expected = np.array(RHO) * irradiance / math.pi
        np.testing.assert_allclose(_floor_value(build, floor, (x, 0, 0)), expected, rtol=0.03)


def test_spot_light_is_a_point_light_cut_to_its_cone(build):
    floor = build.grid("Floor", 8.0, 16, material=build.material("Grey", base=RHO))
    power, d = 500.0, 2.0
    build.light("Spot", "SPOT", location=(0, 0, d), energy=power, spot_size=math.radians(40), spot_blend=0.0,
                shadow_soft_size=0.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    expected = np.array(RHO) * power / (4 * math.pi * d * d) / math.pi
    np.testing.assert_allclose(_floor_value(build, floor, (0, 0, 0)), expected, rtol=0.03)
    # 3 m off axis is 56 degrees from the axis: far outside the 20 degree half-angle.
    assert np.abs(_floor_value(build, floor, (3.0, 0, 0))).max() < 1e-3 * expected.max()


def test_sun_gives_irradiance_strength_times_cosine(build):
    floor = build.grid("Floor", 4.0, 4, material=build.material("Grey", base=RHO))
    strength, tilt = 3.0, math.radians(30)
    build.light("Sun", "SUN", energy=strength, rotation=(tilt, 0, 0), angle=0.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    expected = np.array(RHO) * strength * math.cos(tilt) / math.pi
    np.testing.assert_allclose(build.corner_colors(floor), np.tile(expected, (len(floor.data.loops), 1)), rtol=0.02)
    # An open plane is two-sided; its underside faces away from the sun.
    assert np.abs(build.corner_colors(floor, "RadiosityBack")).max() < 1e-3 * expected.max()


def test_mirrored_object_keeps_its_front(build):
    floor = build.grid("Floor", 4.0, 4, material=build.material("Grey", base=RHO))
    floor.scale = (-1.0, 1.0, 1.0)  # a mirroring transform flips the vertex order, not the front
    build.light("Sun", "SUN", energy=2.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    np.testing.assert_allclose(build.corner_colors(floor)[:, 0], RHO[0] * 2.0 / math.pi, rtol=0.02)


def test_area_light_emits_power_over_pi_area(build):
    floor = build.grid("Floor", 6.0, 12, material=build.material("Grey", base=RHO))
    power, a, d = 100.0, 1.0, 1.0
    build.light("Panel", "AREA", location=(0, 0, d), energy=power, shape="SQUARE", size=a)
    report = bake.run_bake(bpy.context.scene, quality="draft")
    radiance = power / (math.pi * a * a)
    # Irradiance under the centre: pi L times the point-to-rectangle form factor (four corner pieces).
    irradiance = math.pi * radiance * 4 * build.rect_form_factor(a / 2, a / 2, d)
    expected = np.array(RHO) * irradiance / math.pi
    np.testing.assert_allclose(_floor_value(build, floor, (0, 0, 0)), expected, rtol=0.03)
    assert any("Area lights" in line for line in report.lines)


def test_cancel_keeps_a_valid_partial_result(build):
    room, _patch = _lit_room(build)
    calls = []

    def stop_at_once(fraction, message):
        calls.append((fraction, message))
        return False

    report = bake.run_bake(bpy.context.scene, quality="draft", progress=stop_at_once)
    # the setup reports its stages first (nothing to keep there, so they do not cancel), then the
    # first step's call cancels
    setup = [c for c in calls if c[1].startswith("Radiosity setup:")]
    assert setup and setup[0][1] == "Radiosity setup: reading 14 faces" and calls[:len(setup)] == setup
    assert len(calls) == len(setup) + 1 and 0.0 <= calls[-1][0] < 1.0
    assert report.ok and report.cancelled and report.stats["cancelled"]
    assert np.mean(report.stats["residual"]) > rc.Settings.preset("draft").tolerance  # really unfinished
    values = build.corner_colors(room)
    assert np.isfinite(values).all() and values.min() >= 0
    assert any(line.startswith("Cancelled") for line in report.lines)


def test_bake_again_and_clear_touch_only_our_data(build):
    room, _patch = _lit_room(build)
    me = room.data
    paint = me.color_attributes.new("Paint", "BYTE_COLOR", "CORNER")
    paint.data.foreach_set("color", np.tile([0.2, 0.4, 0.6, 1.0], len(me.loops)))
    weight = me.attributes.new("weight", "FLOAT", "POINT")
    weight.data.foreach_set("value", np.arange(len(me.vertices), dtype=np.float32))
    uv = me.uv_layers.new(name="UVMap")
    me.color_attributes.active_color_name = "Paint"
    me.color_attributes.default_color_name = "Paint"
    names_before = sorted(a.name for a in me.attributes)
    paint_before = build.corner_colors(room, "Paint").copy()
    uv_before = np.empty(len(me.loops) * 2)
    uv.data.foreach_get("uv", uv_before)

    bpy.context.scene.radiosity.quality = "draft"
    assert bpy.ops.radiosity.bake() == {"FINISHED"}
    first = build.corner_colors(room).copy()
    assert bpy.ops.radiosity.bake() == {"FINISHED"}
    names_baked = sorted(a.name for a in me.attributes)
    assert names_baked == sorted(names_before + ["Radiosity", "RadiosityBack"])  # replaced, not duplicated
    np.testing.assert_array_equal(build.corner_colors(room), first)
    assert me.color_attributes.default_color_name == "Paint"

    assert bpy.ops.radiosity.clear() == {"FINISHED"}
    assert sorted(a.name for a in me.attributes) == names_before
    assert me.color_attributes.active_color_name == "Paint"
    assert me.color_attributes.default_color_name == "Paint"
    np.testing.assert_array_equal(build.corner_colors(room, "Paint"), paint_before)
    w = np.empty(len(me.vertices), np.float32)
    me.attributes["weight"].data.foreach_get("value", w)
    np.testing.assert_array_equal(w, np.arange(len(me.vertices)))
    uv_after = np.empty(len(me.loops) * 2)
    me.uv_layers["UVMap"].data.foreach_get("uv", uv_after)
    np.testing.assert_array_equal(uv_after, uv_before)
    assert "radiosity_baker" not in me
    assert bpy.ops.radiosity.clear() == {"FINISHED"}  # nothing left: still fine


def test_user_attribute_named_radiosity_is_not_overwritten(build):
    room, patch = _lit_room(build)
    mine = room.data.color_attributes.new("Radiosity", "FLOAT_COLOR", "CORNER")
    mine.data.foreach_set("color", np.full(len(room.data.loops) * 4, 0.25, np.float32))
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert any("own attribute 'Radiosity'" in line and "Room" in line for line in report.lines)
    np.testing.assert_array_equal(build.corner_colors(room), 0.25)
    assert "Radiosity" in patch.data.color_attributes
    bake.clear(bpy.context.scene)
    assert "Radiosity" in room.data.color_attributes  # Clear removes only what the bake wrote


def test_nan_vertex_is_a_bake_error_naming_the_object(build):
    _lit_room(build)
    bad = build.grid("Broken", 1.0, 1)
    bad.data.vertices[0].co = (float("nan"), 0.0, 0.0)
    with pytest.raises(bake.BakeError, match="'Broken'.*NaN"):
        bake.run_bake(bpy.context.scene, quality="draft")
    with pytest.raises(RuntimeError, match="Broken"):  # the operator reports it; no traceback inside
        bpy.ops.radiosity.bake()


def test_nothing_emitting_is_a_bake_error(build):
    build.grid("Floor", 2.0, 2, material=build.material("Grey"))
    with pytest.raises(bake.BakeError, match="emits light"):
        bake.run_bake(bpy.context.scene, quality="draft")


def test_zero_area_faces_are_reported_by_object(build):
    build.light("Sun", "SUN", energy=1.0)
    ob = build.mesh("Sliver", [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0)],
                    [(0, 1, 2, 3), (1, 2, 4)])
    ob.data.vertices[4].co = (1.0, 0.5, 0.0)  # on the edge 1-2: the triangle 1,2,4 has no area
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert any("'Sliver'" in line and "zero-area" in line for line in report.lines)
    assert np.isfinite(build.corner_colors(ob)).all()


def test_lightmap_target_of_an_unsaved_file_needs_a_folder(build):
    """Lightmaps go to '//lightmaps' beside the .blend by default: refused clearly, before solving,
    when there is no saved file (tests/addon/test_lightmap_target.py bakes them)."""
    room, _patch = _lit_room(build)
    for target in ("LIGHTMAP", "BOTH"):
        with pytest.raises(bake.BakeError, match=r"Save the \.blend file first"):
            bake.run_bake(bpy.context.scene, quality="draft", target=target)
    assert "Radiosity" not in room.data.color_attributes


def test_bake_job_steps_previews_and_finishes(build):
    """What the modal operator does on its timer: small steps, a preview now and then, finish."""
    room, _patch = _lit_room(build)
    job = bake.BakeJob(bpy.context.scene, quality="draft")
    # Slices well short of the whole draft solve (about 0.5 s on a quiet machine). The test steps
    # until the solver has shot more, not a fixed number of slices: on a loaded machine a slice
    # may not get past a stage, and on a fast one a fixed count finished the solve.
    assert job.step(0.01) is False
    job.preview()
    early = build.corner_colors(room).copy()
    assert np.isfinite(early).all() and room.data.color_attributes.active_color_name == "Radiosity"
    f0, shots0 = job.fraction, job.solver.progress.shots
    for _ in range(10000):
        if job.step(0.005) or job.solver.progress.shots > shots0:
            break
    assert not job.done, "one more shot needs more than a 5 ms slice: the job finished first"
    assert f0 <= job.fraction < 1.0 and "shots" in job.message
    job.preview()
    assert not np.allclose(build.corner_colors(room), early)  # the preview follows the solution
    job.cancel()
    assert job.step(0.03) is True  # a cancelled job is done
    report = job.finish()
    assert report.cancelled and report.ok
    assert sorted(a.name for a in room.data.color_attributes) == ["Radiosity", "RadiosityBack"]


def test_background_setup_keeps_the_ui_live_and_gives_the_same_bake(build):
    """The panel's bake (issue 15): the solver is set up in a thread, step() returns at once meanwhile
    with the stage in its message, and the bake ends as the synchronous one does."""
    room, _patch = _lit_room(build)
    scene = bpy.context.scene
    job = bake.BakeJob(scene, quality="draft", background=True)
    messages = []
    t0 = time.perf_counter()
    while not job.step(0.05):
        messages.append(job.message)
        assert time.perf_counter() - t0 < 120
    assert job.plan_before and job.plan_before[0] == "Plan before the bake:"
    assert scene.radiosity.last_report.splitlines()[0] == "Plan before the bake:"
    report = job.finish()
    ours = build.corner_colors(room).copy()
    assert all(m.startswith("Radiosity") for m in messages)
    sync = bake.run_bake(scene, quality="draft")
    assert sync.stats["shots"] == report.stats["shots"]
    np.testing.assert_allclose(build.corner_colors(room), ours, rtol=1e-6, atol=1e-9)


def test_cancel_during_background_setup_writes_nothing(build):
    room, _patch = _lit_room(build)
    job = bake.BakeJob(bpy.context.scene, quality="draft", background=True)
    job.cancel()
    try:
        done = job.step(0.01)
    except bake.BakeError as e:   # the thread was still setting up: nothing to keep
        assert "cancelled before the first shot" in str(e)
        assert "Radiosity" not in room.data.color_attributes
    else:                          # it had finished already: a cancelled job is done
        assert done is True

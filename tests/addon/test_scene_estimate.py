"""The panel's estimate is this scene's (issue 16): the Estimate operator reads the scene as a bake
would and the core's fitted model prices it; the panel shows it until the scene or the settings
change; the report says estimated against taken."""
import time

import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, scene_estimate  # noqa: E402


def _room(build, boxes=1):
    build.box_room("Room", size=(4.0, 4.0, 3.0), material=build.material("Wall", base=(0.6, 0.5, 0.4)))
    for i in range(boxes):
        build.cube(f"Box{i}", (0.6 + 0.7 * (i % 5), 0.6 + 0.7 * (i // 5), 0.3), 0.25,
                   material=build.material("Box", base=(0.3, 0.5, 0.7)))
    build.light("Bulb", "POINT", location=(2.0, 2.0, 2.5), energy=300.0)


def _estimate(scene):
    assert bpy.ops.radiosity.estimate() == {"FINISHED"}
    est = scene_estimate.cached(scene)
    assert est is not None and est.text.startswith("This scene: ")
    return est


def test_the_estimate_is_this_scenes_and_follows_it(build):
    _room(build, boxes=1)
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    small = _estimate(scene)
    assert small.seconds > 0 and small.patches > 0
    # the scene changes: the panel forgets the estimate (it would show the button again)
    for ob in list(bpy.data.objects):
        if ob.name.startswith("Box"):
            bpy.data.objects.remove(ob)
    for i in range(12):
        build.cube(f"Box{i}", (0.6 + 0.7 * (i % 5), 0.6 + 0.7 * (i // 5), 0.3), 0.25)
    assert scene_estimate.cached(scene) is None
    big = _estimate(scene)
    assert big.patches > small.patches and big.seconds > small.seconds
    scene.radiosity.quality = "medium"                      # the settings count as much as the scene
    assert scene_estimate.cached(scene) is None
    medium = _estimate(scene)
    assert medium.seconds > big.seconds and medium.error < big.error


def test_lightmaps_add_their_time_to_the_estimate(build, tmp_path):
    _room(build)
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    vertex = _estimate(scene)
    scene.radiosity.target, scene.radiosity.lightmap_dir = "BOTH", str(tmp_path)
    both = _estimate(scene)
    assert both.lightmap_seconds > 0 and vertex.lightmap_seconds == 0
    assert both.seconds > vertex.seconds and "lightmaps" in both.text


def test_the_report_says_estimated_against_taken(build):
    _room(build)
    report = bake.run_bake(bpy.context.scene, quality="draft")
    line = next(line for line in report.lines if line.startswith("Time: estimated "))
    est = report.stats["estimate_before"]
    assert est > 0 and f"estimated {est:.1f} s before the bake, took {report.seconds:.1f} s" in line


def _small_faces(build):
    """A room with a finely tessellated rug (1600 quads of 5 cm), a sphere of 2,048 faces and a box:
    the mesher clusters the small faces into patches."""
    _room(build)
    build.grid("Rug", 2.0, 40, z=0.01, material=build.material("Rug", base=(0.7, 0.3, 0.3)))
    bpy.data.objects["Rug"].location = (2.0, 2.0, 0.0)
    bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=0.4, location=(3.0, 1.2, 1.2))
    bpy.context.scene.world = bpy.data.worlds.new("Sky")
    bpy.context.scene.world.color = (0.05, 0.05, 0.05)


def test_the_estimate_counts_the_patches_the_core_makes(build):
    """Issue 16: the panel's estimate prices the patches and elements the core will make (small
    faces clustered into patches), not one per two triangles, and lands near the bake's own
    estimate once the solver is built (the setup spent, the solve, the colour attributes' final
    gather at every corner)."""
    _small_faces(build)
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    est = _estimate(scene)
    job = bake.BakeJob(scene, quality="draft")
    try:
        d = job.solver.model.disc
        assert 0.5 < est.patches / len(d.p_area) < 2
        assert 0.5 < est.elements / len(d.e_area) < 2
        assert est.gathers == job._gathers
        # measured 0.96 here (and 0.97 and 1.02 at draft and medium on the real scene of issue 15)
        assert 0.67 < est.seconds / job.estimate_before < 1.5
        assert "colours" in est.text      # the final gather at every corner is part of it
    finally:
        job.cancel()
        job.abandon()


# -- the Estimate button in steps (its modal operator steps an EstimateJob from a timer) ------------
STEP = 0.03          # operators.STEP_SECONDS
LONGEST = 0.5        # a step's wall time on a loaded 2-core machine (as in test_never_frozen)


def _spheres(build, n):
    """A room of n spheres of 4,032 triangles each: the core's plan takes a good part of a second."""
    _room(build, boxes=0)
    for i in range(n):
        bpy.ops.mesh.primitive_uv_sphere_add(segments=64, ring_count=32, radius=0.3,
                                             location=(0.6 + 0.7 * (i % 5), 0.6 + 0.9 * (i // 5), 1.0))
    font = bpy.data.curves.new("Sign", "FONT")   # a text: the extraction makes a mesh for its baked copy
    font.body = "Radiosity"
    sign = bpy.data.objects.new("Sign", font)
    sign.location = (1.0, 3.5, 0.5)
    bpy.context.scene.collection.objects.link(sign)


def _meshes():
    return sorted(m.name for m in bpy.data.meshes)


def test_the_estimate_button_runs_in_short_steps_and_shows_its_progress(build):
    """Issue 16, never frozen: the Estimate button's work is stepped (reading the scene, then the
    core's plan on a thread of its own while the steps only look at it), each step short, the
    progress rising, and its result the one-go estimate's; the panel shows it when done."""
    from addon import operators
    assert operators.STEP_SECONDS == STEP
    _spheres(build, 10)
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    before = _meshes()
    job = scene_estimate.EstimateJob(scene)
    assert not job.step(0.0) and job.stage == "reading the scene"   # one step at a time with 0 s
    longest, stages, fractions, planning = 0.0, [job.stage], [job.fraction], 0
    while True:
        t0 = time.perf_counter()
        done = job.step(STEP)
        longest = max(longest, time.perf_counter() - t0)
        fractions.append(job.fraction)
        if job.stage not in stages:
            stages.append(job.stage)
        planning += not done and job.stage.startswith("planning")
        if done:
            break
        assert job.message.startswith("Radiosity estimate: ")
    assert stages[:2] == ["reading the scene", "planning patches and elements"]
    assert planning >= 3, "the plan ran within one or two steps: nothing showed the steps between"
    assert longest < LONGEST, f"an estimate step took {longest:.2f} s"
    assert all(b >= a for a, b in zip(fractions, fractions[1:])) and fractions[-1] == 1.0
    assert scene_estimate.cached(scene) is job.result
    once = scene_estimate.estimate_scene(scene)
    assert (once.patches, once.elements, once.seconds, once.text) == \
        (job.result.patches, job.result.elements, job.result.seconds, job.result.text)
    assert _meshes() == before   # the baked copy's mesh the extraction made is gone


def test_esc_during_the_estimate_leaves_the_panel_and_the_file_as_they_were(build):
    _spheres(build, 10)
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    before, shown = _meshes(), scene_estimate.cached(scene)
    job = scene_estimate.EstimateJob(scene)
    while not job.stage.startswith("planning"):
        assert not job.step(0.0)
    assert not job.step(0.0)             # the plan's thread is under way
    job.cancel()                          # what Esc does
    assert job.done and job.cancelled and job.result is None and job.step(STEP)
    assert scene_estimate.cached(scene) is shown and scene_estimate.running(scene) is None
    assert _meshes() == before

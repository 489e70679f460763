"""The panel's estimate is this scene's (issue 16): the Estimate operator reads the scene as a bake
would and the core's fitted model prices it; the panel shows it until the scene or the settings
change; the report says estimated against taken."""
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

"""The panel's Estimate reads the scene as a bake would, baked copies included, but leaves nothing
behind: the meshes the extraction makes for text, curves and modified meshes are freed."""
import pytest

bpy = pytest.importorskip("bpy")

from addon import scene_estimate  # noqa: E402


def test_estimate_leaves_the_blend_files_meshes_as_they_were(build):
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Floor", 4.0, 2, material=build.material("Floor"))
    sign = bpy.data.objects.new("Sign", bpy.data.curves.new("Sign", "FONT"))   # a baked copy's mesh
    sign.location = (0.0, 0.0, 0.5)
    bpy.context.scene.collection.objects.link(sign)
    shelf = build.cube("Shelf", (1.0, 1.0, 0.5), 0.2)
    shelf.modifiers.new("Array", "ARRAY").count = 3                            # and another
    scene = bpy.context.scene
    scene.radiosity.quality = "draft"
    before = sorted(m.name_full for m in bpy.data.meshes)
    for _ in range(2):      # the panel may ask again
        assert bpy.ops.radiosity.estimate() == {"FINISHED"}
        assert scene_estimate.cached(scene) is not None
        assert sorted(m.name_full for m in bpy.data.meshes) == before

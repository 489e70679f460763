"""Errors before work (issue 16): a bake that cannot finish fails before the solve, with nothing
written (an unwritable lightmap folder, a texel budget past what a bake can hold, a mesh without room
for the lightmap's UV map); linked duplicates keep their shared mesh through a refused bake and get it
back on Clear."""
import os
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, lightmap_bake as lmb, preflight, writeback  # noqa: E402


def _floor(build, size=2.0):
    floor = build.grid("Floor", size, 2, material=build.material("Grey"))
    build.light("Sun", "SUN", energy=1.0)
    return floor


def _nothing_written(*objects):
    for ob in objects:
        assert "Radiosity" not in ob.data.color_attributes, ob.name
        assert lmb.UV_NAME not in ob.data.uv_layers, ob.name
        assert writeback.MARK not in ob.data, ob.name
    assert not [im for im in bpy.data.images if im.get(lmb.IMAGE_TAG)]


def _refused(match, **kwargs):
    t0 = time.perf_counter()
    with pytest.raises(bake.BakeError, match=match) as e:
        bake.run_bake(bpy.context.scene, quality="draft", target="BOTH", **kwargs)
    return str(e.value), time.perf_counter() - t0


def test_a_lightmap_folder_below_a_file_fails_before_the_solve(build, tmp_path):
    floor = _floor(build)
    blocker = tmp_path / "notes.txt"
    blocker.write_text("x")
    folder = blocker / "lightmaps"
    message, _ = _refused("Lightmap folder", lightmap_dir=str(folder))
    assert str(folder) in message and "is a file" in message
    _nothing_written(floor)


def _unwritable_folder(tmp_path):
    if os.geteuid() != 0:
        locked = tmp_path / "locked"
        locked.mkdir()
        locked.chmod(0o555)
        return locked
    # root writes into read-only folders, but not into a read-only file system
    if os.path.isdir("/sys") and _cannot_write("/sys"):
        return "/sys"
    pytest.skip("no folder this user cannot write to")


def _cannot_write(folder):
    try:
        preflight.check_folder(folder)
    except bake.BakeError:
        return True
    return False


def test_an_unwritable_lightmap_folder_fails_before_the_solve_naming_it(build, tmp_path):
    floor = _floor(build)
    locked = _unwritable_folder(tmp_path)
    folder = os.path.join(str(locked), "lightmaps")
    try:
        message, seconds = _refused("cannot be written", lightmap_dir=folder)
    finally:
        if not str(locked).startswith("/sys"):
            os.chmod(locked, 0o755)
    assert folder in message
    assert not os.path.exists(folder)           # not even the folder was made
    _nothing_written(floor)


def test_an_absurd_texel_density_is_refused_with_a_density_that_fits(build, tmp_path):
    """Density 100000 on a 2 m floor: refused before any unwrap (xatlas is never asked), naming the
    object, its texels and a density that fits."""
    floor = _floor(build)
    message, seconds = _refused("Lightmaps would need", lightmap_dir=str(tmp_path), texel_density=100000.0)
    assert "'Floor'" in message and " M texels" in message and "Lower Texel Density to" in message
    assert seconds < 10
    assert not list(tmp_path.iterdir())
    _nothing_written(floor)
    suggested = float(message.split("Lower Texel Density to ")[1].split()[0])
    # the suggested density passes the same check on the same object
    from addon import extract
    ex = extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    chunk = next(c for c in ex.chunks if c.object_name == "Floor")
    preflight.texel_budget([(chunk, floor)], lambda ob: suggested, 4096)
    with pytest.raises(bake.BakeError):
        preflight.texel_budget([(chunk, floor)], lambda ob: suggested * 1.5, 4096)


def test_a_dense_lightmap_is_warned_about_before_the_solve(build, tmp_path):
    _floor(build)
    # 2 m x 2 m at 600 texels per unit: about 2 M texels, under the hard limit, over the soft one
    job = bake.BakeJob(bpy.context.scene, quality="draft", target="BOTH", lightmap_dir=str(tmp_path),
                       texel_density=600.0, background=True)
    job.cancel()
    with pytest.raises(bake.BakeError):   # cancelled during the setup: nothing written
        while not job.step(0.01):
            pass
    assert any("M texels" in w and "'Floor'" in w for w in job.preflight_warnings), job.preflight_warnings


def test_the_density_is_lowered_to_fit_the_image_before_the_unwrap(build, tmp_path):
    floor = _floor(build)
    scene = bpy.context.scene
    scene.radiosity.lightmap_max_size = 64
    report = bake.run_bake(scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path), texel_density=5000.0)
    rec = report.stats["lightmaps"][0]
    assert max(rec["size"]) <= 64
    assert rec["texel_density"] < 40         # the unwrap was asked for what fits, not 5000
    assert any("lowered to fit 64 px" in line and "'Floor'" in line for line in report.warnings)


def test_a_mesh_without_room_for_the_lightmap_uv_fails_before_the_solve(build, tmp_path):
    floor = _floor(build)
    for i in range(8):
        floor.data.uv_layers.new(name=f"UV{i}")
    message, _ = _refused("UV maps", lightmap_dir=str(tmp_path))
    assert "'Floor'" in message
    _nothing_written(floor)


def _duplicates(build):
    build.light("Sun", "SUN", energy=1.0, rotation=(0.3, 0.2, 0.0))
    a = build.cube("Crate", (0.0, 0.0, 0.5), 0.5, material=build.material("Wood"))
    b = bpy.data.objects.new("Crate.001", a.data)       # Alt+D: a second object, the same mesh
    b.location = (3.0, 0.0, 0.0)
    bpy.context.scene.collection.objects.link(b)
    build.grid("Floor", 8.0, 4, material=build.material("Grey"))
    return a, b


def test_linked_duplicates_share_their_mesh_again_after_clear(build, tmp_path):
    a, b = _duplicates(build)
    shared = a.data
    n_meshes = len(bpy.data.meshes)
    report = bake.run_bake(bpy.context.scene, quality="draft", target="BOTH", lightmap_dir=str(tmp_path),
                           texel_density=8.0)
    # each is lit where it stands: its own mesh, attribute and lightmap while baked, and the report says so
    assert a.data == shared and b.data != shared
    assert any("single-user" in line and "'Crate.001'" in line for line in report.lines)
    assert {r["object"] for r in report.stats["lightmaps"]} >= {"Crate", "Crate.001"}
    assert "Radiosity" in a.data.color_attributes and "Radiosity" in b.data.color_attributes
    lines = bake.clear(bpy.context.scene)
    assert b.data == shared and a.data == shared
    assert len(bpy.data.meshes) == n_meshes                   # the copy is gone, nothing else
    assert any("share their mesh again" in line and "'Crate.001'" in line for line in lines)
    assert "Radiosity" not in shared.color_attributes and lmb.UV_NAME not in shared.uv_layers


def test_a_refused_bake_leaves_linked_duplicates_shared(build, tmp_path):
    a, b = _duplicates(build)
    _refused("Lightmaps would need", lightmap_dir=str(tmp_path), texel_density=100000.0)
    assert a.data == b.data and a.data.users == 2


def test_an_edited_copy_is_kept_on_clear(build, tmp_path):
    a, b = _duplicates(build)
    shared = a.data
    bake.run_bake(bpy.context.scene, quality="draft")
    own = b.data
    own.vertices[0].co.z += 0.2                               # the user's work on the copy
    lines = bake.clear(bpy.context.scene)
    assert b.data == own and own.vertices[0].co.z == pytest.approx(shared.vertices[0].co.z + 0.2)
    assert any("Kept the own mesh" in line and "'Crate.001'" in line for line in lines)
    assert np.isfinite(own.vertices[0].co.z)

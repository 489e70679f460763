"""Lightmaps as a bake target, end to end: run_bake with target BOTH / LIGHTMAP (what the Bake
button and the batch command call), the files in the lightmap folder read back with OpenImageIO,
Clear, re-baking, the preview toggle, and `radiosity-bake --target lightmap`. Draft quality and
low texel densities: these tests are about the wiring, test_lightmap_bake.py about the texels."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, lightmap_bake as lmb  # noqa: E402

SCRIPT = Path(sys.executable).with_name("radiosity-bake")


def oiio():
    expose = getattr(bpy.utils, "expose_bundled_modules", None)
    if expose is not None:
        expose()
    import OpenImageIO
    return OpenImageIO


def read_exr(path):
    """(H, W, C) float32 pixels of an EXR, through OpenImageIO."""
    inp = oiio().ImageInput.open(str(path))
    assert inp is not None, f"cannot open {path}"
    try:
        spec = inp.spec()
        pixels = np.asarray(inp.read_image(0, 0, 0, spec.nchannels, "float"), np.float32)
    finally:
        inp.close()
    return pixels.reshape(spec.height, spec.width, spec.nchannels)


def room_scene(build):
    """A 2 m room lit by a point light, a box resting on its floor, and a user's mesh detail:
    the box has the user's own UV map, and there is a user's image."""
    white = build.material("White", base=(0.7, 0.7, 0.7))
    red = build.material("Red", base=(0.7, 0.1, 0.1))
    room = build.box_room("Room", size=(2.0, 2.0, 2.0), material=white)
    box = build.cube("Box", centre=(1.0, 1.0, 0.3), half=0.3, material=red)
    lamp = build.light("Lamp", "POINT", location=(0.6, 0.7, 1.6), energy=300.0)
    uv = box.data.uv_layers.new(name="UVMap")
    uv.uv.foreach_set("vector", np.linspace(0, 1, len(box.data.loops) * 2).astype(np.float32))
    user_image = bpy.data.images.new("UserTexture", 8, 8)
    user_image.use_fake_user = True
    props = bpy.context.scene.radiosity
    props.quality, props.target, props.texel_density = "draft", "BOTH", 6.0
    return room, box, lamp, user_image


def exr_files(folder):
    return sorted(p.name for p in Path(folder).glob("*.exr"))


def check_lightmaps(report, objects, folder, pages=("Scene_lightmap_0",)):
    """The objects share the pages (by default one: the scene's first) in `folder`."""
    recs = {r["object"]: r for r in report.stats["lightmaps"]}
    assert sorted(recs) == sorted(ob.name for ob in objects), report.lines
    assert exr_files(folder) == sorted(f"{p}.exr" for p in pages)
    for ob in objects:
        assert lmb.UV_NAME in ob.data.uv_layers
        rec = recs[ob.name]
        assert Path(rec["path"]) == Path(folder) / f"{rec['page']}.exr" and rec["page"] in pages
        px = read_exr(rec["path"])
        assert px.shape[:2] == (rec["size"][1], rec["size"][0]) and px.shape[2] >= 3
        assert np.isfinite(px).all() and (px >= 0).all()
        assert px[..., :3].max() > 0, f"{ob.name}: a black lightmap"
    return recs


def test_both_target_writes_attributes_and_lightmaps(build, tmp_path):
    room, box, lamp, user_image = room_scene(build)
    blend = tmp_path / "room.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    box.radiosity.texel_density = 12.0                       # a per-object override
    folder = tmp_path / "lightmaps"                          # the default '//lightmaps'
    (folder).mkdir()
    (folder / "notes.txt").write_text("the user's")          # not the add-on's: never touched
    report = bake.run_bake(bpy.context.scene)                # the scene's settings: BOTH, draft, 6 texels/m

    recs = check_lightmaps(report, [room, box], folder)
    for ob in (room, box):
        assert "Radiosity" in ob.data.color_attributes       # BOTH still writes the colour attribute
        image = bpy.data.images[recs[ob.name]["image"]]
        assert image.get(lmb.IMAGE_TAG) == "Scene_lightmap_0"
        assert image.filepath == "//lightmaps/Scene_lightmap_0.exr"   # relative to the .blend
    assert recs["Box"]["texel_density"] == pytest.approx(12.0, rel=0.2)
    assert recs["Room"]["texel_density"] == pytest.approx(6.0, rel=0.2)
    assert any("Wrote 1 lightmap image" in line and "for 2 objects" in line for line in report.lines), report.lines
    assert [l.name for l in box.data.uv_layers] == ["UVMap", lmb.UV_NAME]      # the second map: glTF's TEXCOORD_1
    assert box.data.uv_layers.active.name == "UVMap"
    user_uv = lmb.read_uv(box.data, "UVMap").copy()

    # a second bake (twice the light) replaces the add-on's files and images, nothing else
    n_images = len(bpy.data.images)
    first = read_exr(recs["Room"]["path"])
    lamp.data.energy *= 2
    report2 = bake.run_bake(bpy.context.scene)
    recs2 = check_lightmaps(report2, [room, box], folder)
    second = read_exr(recs2["Room"]["path"])
    assert first.shape == second.shape                       # RadiosityUV reused: same layout
    lit = first[..., :3] > 1e-3 * first.max()
    assert np.median(second[..., :3][lit] / first[..., :3][lit]) == pytest.approx(2.0, rel=0.1)
    assert len(bpy.data.images) == n_images
    assert (folder / "notes.txt").read_text() == "the user's"
    assert sorted(p.name for p in folder.iterdir()) == ["Scene_lightmap_0.exr", "notes.txt"]

    # Clear: the attributes, RadiosityUV and the add-on's images go; the user's map and image stay
    lines = bake.clear(bpy.context.scene)
    assert any("lightmaps of 2 objects" in line for line in lines), lines
    for ob in (room, box):
        assert lmb.UV_NAME not in ob.data.uv_layers and "Radiosity" not in ob.data.color_attributes
    assert not [im for im in bpy.data.images if im.get(lmb.IMAGE_TAG)]
    assert "UserTexture" in bpy.data.images
    assert [l.name for l in box.data.uv_layers] == ["UVMap"] and np.array_equal(lmb.read_uv(box.data, "UVMap"), user_uv)
    assert (folder / "notes.txt").exists()


def test_lightmap_target_alone_writes_no_attribute(build, tmp_path):
    room, box, _lamp, _img = room_scene(build)
    report = bake.run_bake(bpy.context.scene, target="LIGHTMAP", lightmap_dir=str(tmp_path / "out"),
                           texel_density=4.0, lightmap_content="irradiance")
    check_lightmaps(report, [room, box], tmp_path / "out")
    for ob in (room, box):
        assert "Radiosity" not in ob.data.color_attributes and "RadiosityBack" not in ob.data.color_attributes
    assert not any(line.startswith("Wrote 'Radiosity'") for line in report.lines)
    assert any("(irradiance)" in line for line in report.lines)


def test_unsaved_file_without_a_folder_is_a_clear_error(build):
    room_scene(build)
    assert not bpy.data.filepath
    with pytest.raises(bake.BakeError, match=r"Save the \.blend file first"):
        bake.run_bake(bpy.context.scene, target="LIGHTMAP")
    assert "Radiosity" not in bpy.data.objects["Room"].data.color_attributes   # refused before solving
    with pytest.raises(bake.BakeError, match="lightmap content"):
        bake.run_bake(bpy.context.scene, target="BOTH", lightmap_dir="/tmp", lightmap_content="albedo")


def test_preview_toggle_and_rebake_under_preview(build, tmp_path):
    room, box, _lamp, _img = room_scene(build)
    red = bpy.data.materials["Red"]
    out = str(tmp_path / "lm")
    assert bpy.ops.radiosity.preview_enable() == {"CANCELLED"}        # nothing baked yet
    first = bake.run_bake(bpy.context.scene, lightmap_dir=out)
    before = read_exr(first.stats["lightmaps"][0]["path"])
    assert bpy.ops.radiosity.preview_enable() == {"FINISHED"}
    for ob in (room, box):
        assert ob.get(lmb.PREVIEW_STATE) is not None and ob.material_slots[0].material.get(lmb.PREVIEW_TAG)
    # re-baking while previewing: the solver sees the user's materials (not the emissive preview),
    # and the preview is back afterwards
    again = bake.run_bake(bpy.context.scene, lightmap_dir=out)
    after = read_exr(again.stats["lightmaps"][0]["path"])
    assert np.allclose(after, before, rtol=0.05, atol=1e-4 * before.max())
    assert box.get(lmb.PREVIEW_STATE) is not None and box.material_slots[0].material.get(lmb.PREVIEW_TAG)
    assert bpy.ops.radiosity.preview_disable() == {"FINISHED"}
    assert box.get(lmb.PREVIEW_STATE) is None and box.material_slots[0].material is red
    assert not [m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]


def test_cli_lightmap_target(build, tmp_path):
    room_scene(build)
    src = tmp_path / "room.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src), copy=True)
    out = tmp_path / "out"
    proc = subprocess.run([str(SCRIPT), str(src), "--quality", "draft", "--target", "lightmap",
                           "--texel-density", "16", "--output", str(out)], capture_output=True, timeout=300)
    stderr = proc.stderr.decode("utf-8", "replace")
    assert proc.returncode == 0, stderr[-3000:]
    assert "Traceback" not in stderr
    assert exr_files(out) == ["Scene_lightmap_0.exr"]
    for name in exr_files(out):
        px = read_exr(out / name)
        assert np.isfinite(px).all() and (px >= 0).all() and px.max() > 0
    assert "texel density: 16" in (out / "room_report.txt").read_text()

    bpy.ops.wm.open_mainfile(filepath=str(out / "room.blend"), load_ui=False, use_scripts=False)
    try:
        for name in ("Room", "Box"):
            me = bpy.data.objects[name].data
            assert lmb.UV_NAME in me.uv_layers and "Radiosity" not in me.color_attributes
            image = lmb.lightmap_image(name)
            assert image.filepath.startswith("//"), image.filepath     # the folder moves with the file
            assert os.path.samefile(bpy.path.abspath(image.filepath), out / "Scene_lightmap_0.exr")
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)


def test_cli_rejects_bad_density(tmp_path):
    proc = subprocess.run([str(SCRIPT), "x.blend", "--texel-density", "0"], capture_output=True, timeout=60,
                          cwd=tmp_path)
    assert proc.returncode == 2 and b"--texel-density" in proc.stderr


class _Layout:
    """Enough of bpy.types.UILayout to run a panel's draw() headless: prop() checks that the
    property exists, operator() that the operator is registered."""
    def __init__(self, calls):
        self.calls, self.use_property_split, self.active, self.scale_y = calls, False, True, 1.0

    def _sub(self, *args, **kwargs):
        return _Layout(self.calls)
    row = column = box = split = _sub

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties, name
        self.calls.append(("prop", name))

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name) and getattr(getattr(bpy.ops, module), name).idname(), idname
        self.calls.append(("operator", idname))

    def label(self, **kwargs):
        self.calls.append(("label", kwargs.get("text", "")))

    def progress(self, **kwargs):
        pass


def test_lightmap_panels_draw(build):
    room, box, _lamp, _img = room_scene(build)
    calls = []
    ctx = type("Ctx", (), {"scene": bpy.context.scene, "object": box})()
    for name in ("RENDER_PT_radiosity", "RENDER_PT_radiosity_lightmap", "OBJECT_PT_radiosity"):
        panel = getattr(bpy.types, name)
        stub = type("P", (), {"layout": _Layout(calls)})()
        panel.draw(stub, ctx)
    names = [n for kind, n in calls if kind == "prop"]
    for prop in ("lightmap_dir", "texel_density", "lightmap_padding", "lightmap_max_size", "lightmap_content",
                 "lightmap_float", "lightmap_rgbm", "lightmap_unwrap_again"):
        assert prop in names
    assert ("operator", "radiosity.preview_enable") in calls
    assert any("Save the .blend first" in n for kind, n in calls if kind == "label")   # unsaved, '//lightmaps'

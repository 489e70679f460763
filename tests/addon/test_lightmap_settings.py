"""The lightmap layout's settings reach the bake from the panel and from the batch command: the
scene's Atlas (shared pages or one image per object), each object's Back Texels, `--lightmap-atlas`
and `--back-texels`; the UV-map check and the texel budget count a back map only where back texels
are asked for."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, cli, defaults, extract, lightmap_bake as lmb, preflight, writeback  # noqa: E402
from test_cli import run, save  # noqa: E402  (the console script, run as a user runs it)


def _room(build):
    """A closed room and a free-standing card (two-sided, lit on both sides: the lamp on one, the
    room on the other)."""
    white = build.material("White", base=(0.7, 0.7, 0.7))
    build.box_room("Room", size=(3.0, 3.0, 2.5), material=white)
    card = build.mesh("Card", [(2.0, 0.5, 0.5), (2.0, 1.5, 0.5), (2.0, 1.5, 1.8), (2.0, 0.5, 1.8)], [(0, 1, 2, 3)],
                      [white])
    build.light("Lamp", "POINT", location=(1.0, 1.0, 1.5), energy=300.0)
    return card


def _files(folder):
    return sorted(p for p in os.listdir(folder) if p.endswith(".exr"))


def _bake(folder, **kw):
    return bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(folder),
                         texel_density=12, **kw)


def test_settings_and_flags_share_their_defaults(clean):
    props = clean.radiosity
    args = cli.build_parser().parse_args(["x.blend"])
    assert props.lightmap_atlas == defaults.LIGHTMAP_ATLAS.upper() == "SHARED"
    assert args.lightmap_atlas == defaults.LIGHTMAP_ATLAS == "shared"
    assert {i.identifier.lower() for i in props.bl_rna.properties["lightmap_atlas"].enum_items} == set(defaults.ATLAS_MODES)
    ob = bpy.data.objects.new("Empty", None)
    assert ob.radiosity.lightmap_back is False and args.back_texels is False
    # the folder's tooltip names the files a bake writes now
    tip = props.bl_rna.properties["lightmap_dir"].description
    assert "_lightmap_<n>.exr" in tip and "<object>_radiosity.exr" in tip


def test_the_scene_atlas_names_the_images(build, tmp_path):
    _room(build)
    scene = bpy.context.scene
    _bake(tmp_path / "shared")
    assert _files(tmp_path / "shared") == [f"{scene.name}_lightmap_0.exr"]
    scene.radiosity.lightmap_atlas = "OBJECT"
    _bake(tmp_path / "object")
    assert _files(tmp_path / "object") == ["Card_radiosity.exr", "Room_radiosity.exr"]
    assert {ob.data.get(lmb.ATLAS_PROP) for ob in scene.objects if ob.type == "MESH"} == {"object"}
    _bake(tmp_path / "given", lightmap_atlas="shared")           # an argument overrides the scene's
    assert _files(tmp_path / "given") == [f"{scene.name}_lightmap_0.exr"]
    with pytest.raises(bake.BakeError, match="atlas 'pages'"):
        _bake(tmp_path / "bad", lightmap_atlas="pages")


def test_back_texels_per_object_or_for_every_two_sided_mesh(build, tmp_path):
    card = _room(build)
    room = bpy.data.objects["Room"]
    rec = {r["object"]: r for r in _bake(tmp_path / "a").stats["lightmaps"]}
    assert lmb.UV_BACK_NAME not in card.data.uv_layers                 # off by default
    front = rec["Card"]["texels"]
    card.radiosity.lightmap_back = True
    rec = {r["object"]: r for r in _bake(tmp_path / "b").stats["lightmaps"]}
    assert lmb.UV_BACK_NAME in card.data.uv_layers
    assert rec["Card"]["texels"] == pytest.approx(2 * front, rel=0.15)
    card.radiosity.lightmap_back = False
    _bake(tmp_path / "c")
    assert lmb.UV_BACK_NAME not in card.data.uv_layers                 # the option off again: the map goes
    _bake(tmp_path / "d", back_texels=True)                            # --back-texels: every two-sided mesh
    assert lmb.UV_BACK_NAME in card.data.uv_layers
    assert lmb.UV_BACK_NAME not in room.data.uv_layers                 # a closed room is one-sided


def _seven_maps(ob):
    for i in range(7):
        ob.data.uv_layers.new(name=f"UV{i}")


def test_uv_room_counts_the_back_map_only_with_back_texels(build, tmp_path):
    """A two-sided mesh with 7 UV maps has room for RadiosityUV (the 8th) unless it asks for back texels."""
    card = _room(build)
    _seven_maps(card)
    _bake(tmp_path / "front")
    assert [l.name for l in card.data.uv_layers][-1] == lmb.UV_NAME and len(card.data.uv_layers) == 8
    bake.clear(bpy.context.scene)
    card.radiosity.lightmap_back = True
    with pytest.raises(bake.BakeError, match="UV maps") as e:
        _bake(tmp_path / "back")
    assert "'Card'" in str(e.value)
    assert lmb.UV_NAME not in card.data.uv_layers          # refused before any work


def test_the_texel_budget_counts_back_texels_where_asked(build):
    card = _room(build)
    ext = extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    targets = [t for t in writeback.Writer(ext).targets if t[1] is card]
    front = preflight.texel_budget(targets, lambda ob: 20.0, 4096)[2]
    both = preflight.texel_budget(targets, lambda ob: 20.0, 4096, back_texels=lambda ob: ob is card)[2]
    assert both == pytest.approx(2 * front)
    extract.discard_copy_meshes(ext.chunks)


def test_the_batch_command_takes_the_atlas_and_back_texels(build, tmp_path):
    _room(build)
    src = save(tmp_path / "room.blend")
    out = tmp_path / "out"
    proc = run(src, "--quality", "draft", "--target", "lightmap", "--texel-density", "12",
               "--lightmap-atlas", "object", "--back-texels", "--output", out)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert _files(out) == ["Card_radiosity.exr", "Room_radiosity.exr"]
    report = (out / "room_report.txt").read_text()
    assert "lightmap atlas: object" in report and "back texels: every two-sided mesh" in report
    bpy.ops.wm.open_mainfile(filepath=str(out / "room.blend"), load_ui=False, use_scripts=False)
    try:
        assert lmb.UV_BACK_NAME in bpy.data.objects["Card"].data.uv_layers
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)
    proc = run("x.blend", "--lightmap-atlas", "pages", cwd=tmp_path)
    assert proc.returncode == 2 and "--lightmap-atlas" in proc.stderr

"""The panel and the batch command share their defaults (addon/defaults.py), and the retired role
'Receive Only' (it did nothing) is gone without breaking the files that stored it."""
import pytest

bpy = pytest.importorskip("bpy")

import inspect  # noqa: E402

from addon import bake, cli, defaults, lightmap_bake, properties  # noqa: E402


def test_panel_and_batch_command_share_their_defaults(clean):
    props = clean.radiosity
    args = cli.build_parser().parse_args(["x.blend"])
    assert args.target.upper() == props.target == defaults.TARGET
    assert args.quality == props.quality == defaults.QUALITY
    assert args.texel_density == pytest.approx(props.texel_density) and props.texel_density == defaults.TEXEL_DENSITY
    assert args.lightmap_content == props.lightmap_content == defaults.LIGHTMAP_CONTENT
    assert props.lightmap_dir == defaults.LIGHTMAP_DIR
    # and a bake of a scene without settings (a script's) takes the same
    assert bake.BakeJob.__init__.__defaults__ is None   # nothing hard-coded in the signature
    assert f"default: {defaults.TARGET.lower()}" in cli.build_parser().format_help()


def test_a_bake_without_scene_settings_takes_the_panels_lightmap_defaults(clean, tmp_path):
    """A script's bake of a scene whose settings were never made (props None) packs its lightmaps
    as the panel's defaults do: both read addon/defaults.py."""
    props = clean.radiosity
    panel = bake.lightmap_options(props, lightmap_dir=str(tmp_path))
    bare = bake.lightmap_options(None, lightmap_dir=str(tmp_path))
    assert props.lightmap_padding == defaults.LIGHTMAP_PADDING == panel["padding"] == bare["padding"]
    assert props.lightmap_max_size == defaults.LIGHTMAP_MAX_SIZE == panel["max_size"] == bare["max_size"]
    assert panel == bare


def test_the_lightmap_code_takes_its_defaults_from_the_same_place(clean):
    """One source of truth: the panel's property defaults (as Blender registered them), the batch
    command's, a script's bake without scene settings and lightmap_bake's own signatures all read
    addon/defaults.py, so changing a value there changes every one of them."""
    rna = clean.radiosity.bl_rna.properties
    args = cli.build_parser().parse_args(["x.blend"])
    bare = bake.lightmap_options(None, lightmap_dir="/tmp")
    expect = {"padding": defaults.LIGHTMAP_PADDING, "max_size": defaults.LIGHTMAP_MAX_SIZE,
              "texel_density": defaults.TEXEL_DENSITY, "content": defaults.LIGHTMAP_CONTENT,
              "atlas": defaults.LIGHTMAP_ATLAS}
    panel = {"padding": rna["lightmap_padding"].default, "max_size": rna["lightmap_max_size"].default,
             "texel_density": rna["texel_density"].default, "content": rna["lightmap_content"].default,
             "atlas": rna["lightmap_atlas"].default.lower()}
    assert panel["padding"] == expect["padding"] and panel["max_size"] == expect["max_size"]
    assert panel["content"] == expect["content"]
    assert panel["texel_density"] == pytest.approx(expect["texel_density"]) and panel["atlas"] == expect["atlas"]
    assert args.texel_density == pytest.approx(expect["texel_density"])
    assert args.lightmap_content == expect["content"] and args.lightmap_atlas == expect["atlas"]
    assert {k: bare[k] for k in expect} == expect
    for fn in (lightmap_bake.iter_bake_objects, lightmap_bake.unwrap_chunk, lightmap_bake.iter_unwrap_chunk):
        params = inspect.signature(fn).parameters
        for name, value in expect.items():
            if name in params:
                assert params[name].default in (value, inspect.Parameter.empty), (fn.__name__, name)
    params = inspect.signature(lightmap_bake.iter_bake_objects).parameters
    assert {n for n in expect if n in params} == set(expect)   # every one of them has its default there
    assert lightmap_bake.ATLAS_MODES == defaults.ATLAS_MODES and lightmap_bake.CONTENTS == defaults.CONTENTS


def test_receive_only_is_no_longer_offered(clean):
    ob = bpy.data.objects.new("Empty", None)
    items = {i.identifier for i in ob.radiosity.bl_rna.properties["role"].enum_items}
    assert items == {"NORMAL", "SHADOW_ONLY"}
    with pytest.raises(TypeError):
        ob.radiosity.role = "RECEIVE_ONLY"


class _OldObjectSettings(bpy.types.PropertyGroup):
    """object.radiosity as the add-on defined it before the role was retired."""
    role: bpy.props.EnumProperty(
        name="Role", default="NORMAL",
        items=[("NORMAL", "Normal", ""), ("RECEIVE_ONLY", "Receive Only", ""), ("SHADOW_ONLY", "Shadow Only", "")])


def _old_file(build, path):
    """A .blend written with the old role property: a floor 'Receive Only', a blocker 'Shadow Only'."""
    import addon
    floor = build.grid("Floor", 4.0, 2, material=build.material("Grey"))
    blocker = build.cube("Blocker", (0.0, 0.0, 1.0), 0.3)
    build.light("Sun", "SUN", energy=1.0)
    names = (floor.name, blocker.name)
    addon.unregister()
    try:
        bpy.utils.register_class(_OldObjectSettings)
        bpy.types.Object.radiosity = bpy.props.PointerProperty(type=_OldObjectSettings)
        bpy.data.objects[names[0]].radiosity.role = "RECEIVE_ONLY"
        bpy.data.objects[names[1]].radiosity.role = "SHADOW_ONLY"
        bpy.ops.wm.save_as_mainfile(filepath=str(path))
        del bpy.types.Object.radiosity
        bpy.utils.unregister_class(_OldObjectSettings)
    finally:
        addon.register()
    bpy.ops.wm.open_mainfile(filepath=str(path), load_ui=False)
    return [bpy.data.objects[n] for n in names]


def test_an_old_files_receive_only_loads_and_bakes_as_normal_with_a_report_line(build, tmp_path):
    floor, blocker = _old_file(build, tmp_path / "old.blend")
    assert floor.radiosity.role not in properties.ROLES      # the stored value names no item now
    assert blocker.radiosity.role == "SHADOW_ONLY"           # the numbers kept the other roles
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert floor.radiosity.role == "NORMAL"
    line = next(line for line in report.lines if "Receive Only" in line)
    assert "'Floor'" in line and "Normal" in line and "'Blocker'" not in line
    assert "Radiosity" in floor.data.color_attributes
    assert "Radiosity" not in blocker.data.color_attributes   # still Shadow Only: no result

"""The add-on as Blender sees it: registration, settings, operators run from scripts and in
background mode (where the modal Bake runs to completion)."""
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, rc  # noqa: E402


def test_register_defines_settings_operators_and_panels(addon):
    assert hasattr(bpy.types.Scene, "radiosity") and hasattr(bpy.types.Object, "radiosity")
    for op in (bpy.types.RADIOSITY_OT_bake, bpy.types.RADIOSITY_OT_clear, bpy.types.RADIOSITY_OT_advanced_from_preset):
        assert {"REGISTER", "UNDO"} <= set(op.bl_options)  # undoable with Ctrl+Z
    assert hasattr(bpy.types, "RENDER_PT_radiosity") and hasattr(bpy.types, "RENDER_PT_radiosity_advanced")
    where = {name: (p.bl_space_type, p.bl_context) for name in dir(bpy.types) if "PT_radiosity" in name
             for p in [getattr(bpy.types, name)]}
    assert where == {"RENDER_PT_radiosity": ("PROPERTIES", "render"), "RENDER_PT_radiosity_advanced": ("PROPERTIES", "render"),
                     "RENDER_PT_radiosity_lightmap": ("PROPERTIES", "render"), "RENDER_PT_radiosity_report": ("PROPERTIES", "render"),
                     "OBJECT_PT_radiosity": ("PROPERTIES", "object")}
    addon.unregister()
    try:
        assert not hasattr(bpy.types.Scene, "radiosity")
        assert not hasattr(bpy.types, "RADIOSITY_OT_bake")
    finally:
        addon.register()
    assert hasattr(bpy.types, "RADIOSITY_OT_bake")


def test_defaults(clean):
    props = clean.radiosity
    assert (props.quality, props.target, props.selection, props.use_advanced) == ("medium", "VERTEX", "ALL", False)
    ob = bpy.data.objects.new("Empty", None)
    assert ob.radiosity.include and ob.radiosity.role == "NORMAL"


def test_copy_from_preset_and_override_reaches_the_solver(clean):
    props = clean.radiosity
    props.quality = "high"
    assert bpy.ops.radiosity.advanced_from_preset() == {"FINISHED"}
    high = rc.Settings.preset("high")
    assert props.hemicube_resolution == high.hemicube_resolution
    assert props.tolerance == pytest.approx(high.tolerance)
    assert bake.settings_for(props, "draft") == rc.Settings.preset("draft")  # override off: the preset
    props.use_advanced = True
    assert props.near_elements == high.near_elements and props.contact_refine == high.contact_refine
    props.method, props.hemicube_resolution, props.time_budget, props.patch_size = "raytrace", 20, 2.5, 0.0
    props.near_elements, props.contact_refine = False, 2
    s = bake.settings_for(props, "draft")
    assert (s.method, s.hemicube_resolution, s.time_budget, s.patch_size) == ("raytrace", 20, 2.5, None)
    assert s.near_elements is False and s.contact_refine == 2
    props.hemicube_resolution = 21  # the core wants an even resolution: a clear message, no traceback
    with pytest.raises(bake.BakeError, match="Advanced settings"):
        bake.settings_for(props, "draft")


def test_invoke_in_background_runs_to_completion(build):
    floor = build.grid("Floor", 2.0, 2, material=build.material("Grey"))
    build.light("Sun", "SUN", energy=1.0)
    bpy.context.scene.radiosity.quality = "draft"
    assert bpy.app.background
    assert bpy.ops.radiosity.bake("INVOKE_DEFAULT") == {"FINISHED"}
    assert "Radiosity" in floor.data.color_attributes
    assert not bpy.context.scene.radiosity.is_baking
    assert bpy.context.scene.radiosity.last_report.startswith("Scene:")


def test_bake_leaves_edit_mode_so_the_result_is_kept(build):
    floor = build.grid("Floor", 2.0, 2, material=build.material("Grey"))
    build.light("Sun", "SUN", energy=1.0)
    bpy.context.scene.radiosity.quality = "draft"
    bpy.context.view_layer.objects.active = floor
    bpy.ops.object.mode_set(mode="EDIT")
    assert bpy.ops.radiosity.bake() == {"FINISHED"}
    assert floor.mode == "OBJECT" and "Radiosity" in floor.data.color_attributes


def test_operator_error_is_a_report_not_a_traceback(build):
    build.grid("Floor", 2.0, 2)
    with pytest.raises(RuntimeError, match="Nothing in the scene emits light"):
        bpy.ops.radiosity.bake()
    assert bpy.context.scene.radiosity.last_report.startswith("Error: Nothing")

"""The bake sees what a Cycles render of the view layer shows: viewport-hidden but render-enabled
objects are baked, render-disabled and excluded ones are not, holdout and indirect-only ones light
the scene without a result; every decision is one line of the plan, and no flag stays changed."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, extract  # noqa: E402


def _extract():
    return extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())


def _in_collection(build, ob, name, parent=None):
    col = bpy.data.collections.get(name)
    if col is None:
        col = bpy.data.collections.new(name)
        (parent or bpy.context.scene.collection).children.link(col)
    for c in list(ob.users_collection):
        c.objects.unlink(ob)
    col.objects.link(ob)
    return col


def _layer(name):
    stack = [bpy.context.view_layer.layer_collection]
    while stack:
        lc = stack.pop()
        if lc.collection.name == name:
            return lc
        stack.extend(lc.children)
    raise KeyError(name)


def _line(ex, start):
    found = [line for line in ex.lines if line.startswith(start)]
    assert len(found) == 1, ex.lines
    return found[0]


def _flags():
    """Every visibility flag of the scene's objects, collections and layer collections."""
    vl = bpy.context.view_layer
    vl.update()
    obs = {o.name: (o.hide_get(view_layer=vl), o.hide_viewport, o.hide_render) for o in bpy.data.objects
           if o.name in vl.objects}
    cols = {c.name: (c.hide_viewport, c.hide_render) for c in bpy.data.collections}
    lcs, stack = {}, [vl.layer_collection]
    while stack:
        lc = stack.pop()
        lcs[lc.name] = (lc.hide_viewport, lc.exclude, lc.holdout, lc.indirect_only)
        stack.extend(lc.children)
    return obs, cols, lcs


def test_viewport_hidden_but_rendered_objects_are_baked_and_flags_restored(build):
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Visible", 1.0, 1)
    build.grid("Eye", 1.0, 1, z=1.0).hide_set(True)
    build.grid("Monitor", 1.0, 1, z=2.0).hide_viewport = True
    _in_collection(build, build.grid("InEyeHidden", 1.0, 1, z=3.0), "EyeHidden")
    _layer("EyeHidden").hide_viewport = True
    _in_collection(build, build.grid("InMonitorHidden", 1.0, 1, z=4.0), "MonitorHidden")
    bpy.data.collections["MonitorHidden"].hide_viewport = True
    before = _flags()
    dg = bpy.context.evaluated_depsgraph_get()
    held = {i.object.name for i in dg.object_instances}
    assert not held & {"Eye", "Monitor", "InMonitorHidden"}  # the viewport leaves them out

    ex = _extract()
    baked = sorted(c.name for c in ex.chunks if c.writable)
    assert baked == ["Eye", "InEyeHidden", "InMonitorHidden", "Monitor", "Visible"]
    line = _line(ex, "Hidden in the viewport but shown in renders, so baked:")
    for name in ("Eye", "Monitor", "InEyeHidden", "InMonitorHidden"):
        assert f"'{name}'" in line
    assert "'Visible'" not in line
    # every flag is as the user left it, and the viewport holds what it held
    assert _flags() == before
    assert {i.object.name for i in bpy.context.evaluated_depsgraph_get().object_instances} == held


def test_a_bake_writes_the_eye_hidden_object(build):
    build.light("Sun", "SUN", energy=2.0)
    grey = build.material("Grey", base=(0.5, 0.5, 0.5))
    ob = build.grid("Hidden", 2.0, 2, material=grey)
    ob.hide_set(True)
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    values = build.corner_colors(ob)
    np.testing.assert_allclose(values[:, 0], 0.5 * 2.0 / np.pi, rtol=0.02)
    assert ob.hide_get()


def test_render_disabled_and_excluded_are_left_out_each_said_once(build):
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Visible", 1.0, 1)
    build.grid("NoRender", 1.0, 1).hide_render = True
    both = build.grid("NoRenderHidden", 1.0, 1)
    both.hide_render, both.hide_viewport = True, True
    _in_collection(build, build.grid("InExcluded", 1.0, 1), "Excluded")
    _layer("Excluded").exclude = True
    outer = bpy.data.collections.new("NotRendered")
    bpy.context.scene.collection.children.link(outer)
    _in_collection(build, build.grid("InNotRendered", 1.0, 1), "Nested", parent=outer)
    outer.hide_render = True
    before = _flags()
    ex = _extract()
    assert [c.name for c in ex.chunks] == ["Visible"]
    assert _line(ex, "Left out (disabled in renders):") == "Left out (disabled in renders): 'NoRender', 'NoRenderHidden'"
    assert _line(ex, "Left out (in collections disabled in renders):").endswith("'InNotRendered'")
    assert _line(ex, "Left out (in collections excluded from the view layer):").endswith("'InExcluded'")
    assert not any(line.startswith("Hidden in the viewport") for line in ex.lines)
    assert _flags() == before


def test_an_object_in_an_excluded_and_a_rendered_collection_is_baked(build):
    build.light("Sun", "SUN", energy=2.0)
    ob = build.grid("Shared", 1.0, 1)
    col = bpy.data.collections.new("Excluded")
    bpy.context.scene.collection.children.link(col)
    col.objects.link(ob)                 # also still in the scene collection
    _layer("Excluded").exclude = True
    ex = _extract()
    assert [c.name for c in ex.chunks if c.writable] == ["Shared"]
    assert not any(line.startswith("Left out") for line in ex.lines)


@pytest.mark.parametrize("flag", ["holdout", "indirect_only"])
def test_holdout_and_indirect_only_light_the_scene_but_get_no_result(build, flag):
    # a Cycles render hides them from the camera, but they cast shadows and reflect light
    build.light("Sun", "SUN", energy=2.0)
    floor = build.grid("Floor", 4.0, 4, material=build.material("Grey", base=(0.5, 0.5, 0.5)))
    roof = build.grid("Roof", 1.0, 1, z=1.0)
    _in_collection(build, roof, "Masked")
    setattr(_layer("Masked"), flag, True)
    ex = _extract()
    chunk = next(c for c in ex.chunks if c.name == "Roof")
    assert len(chunk.tris) == 2 and not chunk.writable and not chunk.copy
    why = "holdout" if flag == "holdout" else "indirect only"
    assert _line(ex, f"Not seen by the camera ({why}):").startswith(f"Not seen by the camera ({why}): 'Roof' cast")
    report = bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert "Radiosity" not in roof.data.color_attributes
    values = build.corner_colors(floor)
    pos = build.corner_positions(floor)
    under = np.all(np.abs(pos[:, :2]) < 0.3, axis=1)
    open_ = np.all(np.abs(pos[:, :2]) > 1.5, axis=1)
    assert values[under, 0].max() < 0.5 * values[open_, 0].min()  # the roof's shadow
    assert report.ok


def test_camera_ray_visibility_off_gets_no_result(build):
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Floor", 4.0, 2)
    ghost = build.grid("Ghost", 1.0, 1, z=1.0)
    ghost.visible_camera = False
    ex = _extract()
    assert not next(c for c in ex.chunks if c.name == "Ghost").writable
    assert any(line.startswith("Not seen by the camera (camera ray visibility off): 'Ghost'") for line in ex.lines)

"""Baked copies: text, curves, instances and meshes whose modifiers change the topology get a mesh
object of their evaluated geometry that carries the result and takes their place until Clear."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, baked_copies, lightmap_bake  # noqa: E402

SUN = 2.0                       # W/m^2 straight down: a surface facing up gets radiance rho * SUN / pi


def _text(name="Sign", z=0.5):
    ob = bpy.data.objects.new(name, bpy.data.curves.new(name, "FONT"))
    ob.location = (0.0, 0.0, z)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def _copy(name):
    ob = bpy.data.objects[name]
    assert ob.get(baked_copies.COPY_TAG) is not None
    return ob


def _copies():
    return sorted(ob.name for ob in baked_copies.copies(bpy.context.scene))


def _visibility(ob):
    return ob.hide_render, ob.hide_viewport, ob.hide_get()


def test_text_gets_a_baked_copy_that_takes_its_place_until_clear(build):
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 6.0, 2, material=build.material("Grey", base=(0.5, 0.5, 0.5)))
    sign = _text()
    report = bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert _copies() == ["Sign (baked)"]
    copy = _copy("Sign (baked)")
    assert [c.name for c in copy.users_collection] == [baked_copies.COLLECTION_NAME]
    assert any(line.startswith("Baked copies in 'Radiosity Baked'") and "'Sign' as 'Sign (baked)'" in line
               for line in report.lines)
    # the flat text faces the sun: radiance 0.8 (no material) x E / pi on its letters
    values = build.corner_colors(copy)
    assert len(values) == len(copy.data.loops) > 100
    assert np.median(values[:, 0]) == pytest.approx(0.8 * SUN / math.pi, rel=0.03)
    # the copy stands where the text is, and the text is hidden for renders and the viewport
    assert np.allclose(np.array(copy.matrix_world), np.array(sign.matrix_world))
    assert sign.hide_render and sign.hide_viewport
    mesh_name = copy.data.name

    lines = bake.clear(bpy.context.scene)
    assert any("Removed 1 baked copies" in line for line in lines)
    assert _copies() == [] and "Sign (baked)" not in bpy.data.objects
    assert mesh_name not in bpy.data.meshes
    assert baked_copies.COLLECTION_NAME not in bpy.data.collections
    assert _visibility(sign) == (False, False, False)
    assert baked_copies.HIDDEN_BY_BAKE not in sign


def test_clear_restores_the_originals_visibility_exactly(build):
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 6.0, 2)
    hidden = _text("Hidden", z=0.5)
    hidden.hide_viewport = True          # the monitor: hidden in the viewport, still rendered
    eye = _text("Eye", z=1.0)
    eye.hide_set(True)
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert _copies() == ["Eye (baked)", "Hidden (baked)"]
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")   # a second bake replaces them
    assert _copies() == ["Eye (baked)", "Hidden (baked)"]
    assert len([o for o in bpy.data.objects if o.get(baked_copies.COPY_TAG) is not None]) == 2
    bake.clear(bpy.context.scene)
    assert _visibility(hidden) == (False, True, False)
    assert _visibility(eye) == (False, False, True)


def test_a_copy_never_takes_a_users_name(build):
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 6.0, 2)
    _text()
    mine = bpy.data.objects.new("Sign (baked)", bpy.data.meshes.new("Mine"))   # the user's, in no scene
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert _copies() == ["Sign (baked).001"]
    assert mine.name == "Sign (baked)" and mine.data.name == "Mine" and mine.get(baked_copies.COPY_TAG) is None
    bake.clear(bpy.context.scene)
    assert bpy.data.objects.get("Sign (baked)") == mine


def test_a_bake_that_stops_before_any_result_leaves_no_copies(build):
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 6.0, 2)
    sign = _text()
    with pytest.raises(bake.BakeError, match="cancelled before the first shot"):
        bake.BakeJob(bpy.context.scene, quality="draft", target="VERTEX", on_stage=lambda p: False)
    assert _copies() == []
    assert _visibility(sign) == (False, False, False) and baked_copies.HIDDEN_BY_BAKE not in sign


def test_subdivided_mesh_gets_a_copy_of_its_evaluated_mesh(build):
    build.light("Sun", "SUN", energy=SUN)
    floor = build.grid("Floor", 2.0, 2, material=build.material("Grey", base=(0.5, 0.5, 0.5)))
    floor.modifiers.new("Sub", "SUBSURF").levels = 2
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    copy = _copy("Floor (baked)")
    assert len(copy.data.polygons) == 4 * 16 and not copy.modifiers
    assert "Radiosity" not in floor.data.color_attributes      # the original's mesh is left alone
    np.testing.assert_allclose(build.corner_colors(copy)[:, 0], 0.5 * SUN / math.pi, rtol=0.02)
    assert floor.hide_render and floor.hide_viewport
    assert len(floor.modifiers) == 1                            # nothing applied on the user's object


def _uv_triangles(mesh, name):
    mesh.calc_loop_triangles()
    loops = np.empty(len(mesh.loop_triangles) * 3, np.int64)
    mesh.loop_triangles.foreach_get("loops", loops)
    uv = lightmap_bake.read_uv(mesh, name)
    return uv[loops.reshape(-1, 3)]


def _coverage(tris, size):
    """How many UV triangles cover a point of each texel of a size image (a point off the texel
    centre, so that no shared triangle edge passes through it)."""
    w, h = size
    ys, xs = np.mgrid[0:h, 0:w]
    p = np.stack([(xs + 0.5137) / w, (ys + 0.4731) / h], axis=-1).reshape(-1, 2)
    count = np.zeros(len(p), int)
    for a, b, c in tris:
        def side(u, v):
            return (v[0] - u[0]) * (p[:, 1] - u[1]) - (v[1] - u[1]) * (p[:, 0] - u[0])
        s1, s2, s3 = side(a, b), side(b, c), side(c, a)
        count += ((s1 >= 0) & (s2 >= 0) & (s3 >= 0)) | ((s1 <= 0) & (s2 <= 0) & (s3 <= 0))
    return count.reshape(h, w)


def test_array_copies_get_their_own_texels_and_a_lightmap(build, tmp_path):
    build.light("Sun", "SUN", energy=SUN)
    tile = build.grid("Tile", 1.0, 1, material=build.material("Grey", base=(0.5, 0.5, 0.5)))
    tile.data.uv_layers.new(name="UVMap")        # every tile of the array shares these UVs
    arr = tile.modifiers.new("Array", "ARRAY")
    arr.count = 3
    bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path),
                  texel_density=16.0)
    copy = _copy("Tile (baked)")
    user_uv = _uv_triangles(copy.data, "UVMap")
    assert _coverage(user_uv, (32, 32)).max() == 3                # the user's UVs: the tiles overlap
    image = lightmap_bake.lightmap_image(copy.name)
    assert image is not None
    w, h = image.size
    covered = _coverage(_uv_triangles(copy.data, lightmap_bake.UV_NAME), (w, h))
    assert covered.max() == 1                                      # RadiosityUV: no texel shared
    assert covered.sum() > 0.5 * 3 * 16 * 16
    px = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(px)
    red = px.reshape(h, w, -1)[..., 0][covered == 1]
    assert np.median(red) == pytest.approx(0.5 * SUN / math.pi, rel=0.03)
    assert lightmap_bake.lightmap_image("Tile") is None and lightmap_bake.UV_NAME not in tile.data.uv_layers


def test_collection_instances_get_one_copy_each_and_their_lights_stand_ins(build):
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 20.0, 2)
    col = bpy.data.collections.new("ChairSet")
    bpy.context.scene.collection.children.link(col)
    chair = build.cube("Chair", (0, 0, 0.5), 0.5)
    bulb = build.light("Bulb", "POINT", location=(0, 0, 2.0), energy=10.0)
    for ob in (chair, bulb):
        bpy.context.scene.collection.objects.unlink(ob)
        col.objects.link(ob)
    bpy.context.view_layer.layer_collection.children["ChairSet"].exclude = True
    empties = []
    for i in range(2):
        e = bpy.data.objects.new(f"Place{i}", None)
        e.instance_type, e.instance_collection = "COLLECTION", col
        e.location = (4.0 * (i + 1), 0, 0)
        bpy.context.scene.collection.objects.link(e)
        empties.append(e)
    report = bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert _copies() == ["Bulb.0 (baked)", "Bulb.1 (baked)", "Chair.0 (baked)", "Chair.1 (baked)"]
    centres = sorted(tuple(np.round(build.corner_positions(_copy(f"Chair.{k} (baked)")).mean(axis=0), 6))
                     for k in range(2))
    assert centres == [(4, 0, 0.5), (8, 0, 0.5)]
    bulbs = sorted(tuple(np.round(_copy(f"Bulb.{k} (baked)").matrix_world.translation, 6)) for k in range(2))
    assert bulbs == [(4, 0, 2), (8, 0, 2)]
    assert _copy("Bulb.0 (baked)").data == bulb.data
    for k in range(2):
        assert build.corner_colors(_copy(f"Chair.{k} (baked)")).max() > 0
    assert all(e.hide_render and e.hide_viewport for e in empties)
    assert not any("Left out" in line for line in report.lines)
    bake.clear(bpy.context.scene)
    assert _copies() == [] and bulb.data.name in bpy.data.lights
    assert all(not e.hide_render and not e.hide_viewport for e in empties)


def test_the_panel_says_when_a_baked_copy_no_longer_matches_its_original(build):
    """A copy does not follow edits of what it stands for: the panel names the originals edited
    since the bake (their text, modifiers, transform, or what an instancer instances), and the next
    bake's copies match again."""
    from addon import panels
    build.light("Sun", "SUN", energy=SUN)
    build.grid("Floor", 20.0, 2)
    sign = _text()
    sign.data.body = "Open"
    tile = build.cube("Tile", (3.0, 0.0, 0.5), 0.5)
    tile.modifiers.new("Array", "ARRAY").count = 2
    chair = build.cube("Chair", (0, 0, 0.5), 0.5)
    place = build.instanced("ChairSet", chair, "Place", (-4.0, 0, 0))
    scene = bpy.context.scene
    bake.run_bake(scene, quality="draft", target="VERTEX")
    assert _copies() == ["Chair.0 (baked)", "Sign (baked)", "Tile (baked)"]
    assert baked_copies.stale(scene) == [] and panels.stale_line(scene) == ""
    sign.hide_viewport = False            # looking at the original changes nothing
    sign.hide_viewport = True
    assert baked_copies.stale(scene) == []

    sign.data.body = "Closed"
    assert baked_copies.stale(scene) == ["Sign"]
    tile.modifiers["Array"].count = 3
    place.location.x = -5.0
    assert sorted(baked_copies.stale(scene)) == ["Place", "Sign", "Tile"]
    line = panels.stale_line(scene)
    assert line.startswith("Baked copies out of date: ") and all(f"'{n}'" in line for n in ("Place", "Sign", "Tile"))
    place.location.x = -4.0                # back as baked
    assert sorted(baked_copies.stale(scene)) == ["Sign", "Tile"]
    chair.data.vertices[0].co.z += 0.1     # what the instancer instances
    assert sorted(baked_copies.stale(scene)) == ["Place", "Sign", "Tile"]

    bake.run_bake(scene, quality="draft", target="VERTEX")
    assert baked_copies.stale(scene) == []
    bpy.data.objects.remove(tile)
    assert baked_copies.stale(scene) == ["Tile"]
    bake.clear(scene)
    assert _copies() == [] and baked_copies.stale(scene) == []

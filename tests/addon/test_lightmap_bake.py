"""addon/lightmap_bake.py with the real bpy: RadiosityUV next to the user's UV maps (active and
render maps untouched), the EXR loaded as linear Rec.709, texels that match the core at the surface
they map to, re-baking that replaces only the add-on's data, and a reversible emission preview."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import extract, lightmap_bake as lmb, rc, writeback  # noqa: E402


def uv_data(mesh, name):
    return lmb.read_uv(mesh, name)


def tree_signature(mat):
    nt = mat.node_tree
    nodes = sorted((n.name, n.bl_idname, getattr(n, "is_active_output", None)) for n in nt.nodes)
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier) for l in nt.links)
    return nodes, links


@pytest.fixture
def scene(build):
    white = build.material("White", base=(0.7, 0.7, 0.7))
    red = build.material("Red", base=(0.7, 0.1, 0.1))
    room = build.box_room("Room", size=(4.0, 4.0, 3.0), material=white)
    box = build.cube("Box/1", centre=(2.0, 2.0, 0.5), half=0.5, material=red)   # rests on the floor
    build.light("Lamp", "POINT", location=(1.2, 1.5, 2.5), energy=800.0)
    # a free-standing card: two-sided, lit on both sides (the lamp on one, the room on the other)
    build.mesh("Card", [(3.0, 0.5, 0.5), (3.0, 1.5, 0.5), (3.0, 1.5, 2.0), (3.0, 0.5, 2.0)], [(0, 1, 2, 3)], [white])
    # the user's own UV maps on the box: one active for editing, another used for rendering
    me = box.data
    a = me.uv_layers.new(name="UVMap")
    b = me.uv_layers.new(name="Detail")
    rng = np.random.default_rng(0)
    for layer in (a, b):
        layer.uv.foreach_set("vector", rng.random(len(me.loops) * 2).astype(np.float32))
    me.uv_layers.active = a
    b.active_render = True
    return bpy.context.scene, room, box


def solve(scene):
    dg = bpy.context.evaluated_depsgraph_get()
    ext = extract.extract(scene, dg)
    result = rc.solve(ext.scene, rc.Settings.preset("draft"))
    writer = writeback.Writer(ext)
    return ext, result, writer.targets


def test_lightmaps_uv_maps_and_images(scene, tmp_path):
    sc, room, box = scene
    before = {n: uv_data(box.data, n).copy() for n in ("UVMap", "Detail")}
    ext, result, targets = solve(sc)
    assert {ob.name for _, ob in targets} == {"Room", "Box/1", "Card"}
    records, lines = lmb.bake_objects(result, targets, str(tmp_path), texel_density=24, padding=3, back_texels=True)
    assert len(records) == 3, lines
    by = {r["object"]: r for r in records}

    # UV maps: ours added after the user's two, the user's untouched, active / render maps as they were
    me = box.data
    assert [l.name for l in me.uv_layers] == ["UVMap", "Detail", lmb.UV_NAME]
    assert me.uv_layers.active.name == "UVMap"
    assert [l.name for l in me.uv_layers if l.active_render] == ["Detail"]
    for n, v in before.items():
        assert np.array_equal(uv_data(me, n), v)
    uv = uv_data(me, lmb.UV_NAME)
    assert np.all((uv >= 0) & (uv <= 1)) and np.ptp(uv) > 0.5
    # the box is a closed solid: one-sided, no back map; the card is two-sided and lit on both
    # sides: a back map too; the room is two-sided but nothing lights its outside: no back charts
    chunks = {c.object_name: c for c, _ in targets}
    assert not chunks["Box/1"].two_sided and chunks["Room"].two_sided and chunks["Card"].two_sided
    assert lmb.UV_BACK_NAME not in me.uv_layers
    card = bpy.data.objects["Card"]
    # meshes without UV maps of their own: RadiosityUV second, after a copy of it (TEXCOORD_1 in glTF)
    assert [l.name for l in card.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME, lmb.UV_BACK_NAME]
    assert [l.name for l in room.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME] and room.data[lmb.DARK_BACK_PROP] == 1
    assert np.array_equal(uv_data(room.data, lmb.UV_BASE_NAME), uv_data(room.data, lmb.UV_NAME))
    assert room.data.uv_layers.active.name == lmb.UV_BASE_NAME
    # the card's back charts hold its back side's light, not its front's
    cimg, _ = rc_imageio().read_image(by["Card"]["path"])
    cuv, cbuv = uv_data(card.data, lmb.UV_NAME), uv_data(card.data, lmb.UV_BACK_NAME)
    cw, ch = by["Card"]["size"]
    lightmap = rc_lightmap()
    front_v = lightmap.sample(cimg, (cuv.mean(axis=0) * [cw, ch])[None])[0]
    back_v = lightmap.sample(cimg, (cbuv.mean(axis=0) * [cw, ch])[None])[0]
    cc = chunks["Card"]
    centre = np.array([[3.0, 1.0, 1.25]])
    for side, got in ((1, front_v), (-1, back_v)):
        want = result.radiance_at(centre, [cc.faces.start], side=side)[0]
        assert np.allclose(got, want, rtol=0.03), (side, got, want)
    lo, hi = sorted([front_v.max(), back_v.max()])
    assert hi > 2 * lo > 0      # the lamp's side and the room's side differ: two charts, not one

    # files: one shared power-of-two page for the three objects; images linear Rec.709 colour, float, tagged
    assert sorted(os.listdir(tmp_path)) == ["Scene_lightmap_0.exr"]
    assert len({r["path"] for r in records}) == 1 and len({r["image"] for r in records}) == 1
    img = bpy.data.images[by["Box/1"]["image"]]
    assert img.colorspace_settings.name == "Linear Rec.709"
    assert img.is_float and img[lmb.IMAGE_TAG] == "Scene_lightmap_0" == by["Box/1"]["page"]
    assert all(n & (n - 1) == 0 for n in img.size)
    assert lmb.lightmap_image("Room") == img
    W, H = img.size
    assert (W, H) == by["Box/1"]["size"]
    px = np.empty(W * H * 4, np.float32)
    img.pixels.foreach_get(px)
    px = px.reshape(H, W, 4)[..., :3]     # Blender's rows run bottom-up, as the core's arrays
    ref, meta = rc_imageio().read_image(by["Box/1"]["path"])
    assert meta["oiio:ColorSpace"] == rc_imageio().LINEAR
    assert np.allclose(px, ref, rtol=1e-6, atol=1e-7)
    assert np.all(np.isfinite(px)) and px.min() >= 0

    # texels hold the core's radiance at the surface point they map to: sample the image at the
    # RadiosityUV of each side's centre (a bilinear lookup, as a renderer does)
    lightmap = rc_lightmap()
    m = np.array(box.matrix_world)
    co = np.array([v.co for v in me.vertices]) @ m[:3, :3].T + m[:3, 3]
    c = chunks["Box/1"]
    for p in me.polygons:
        loops = list(p.loop_indices)
        centre = co[[me.loops[l].vertex_index for l in loops]].mean(axis=0)
        u = uv[loops].mean(axis=0)
        got = lightmap.sample(px, (u * [W, H])[None])[0]
        tri = int(np.flatnonzero(c.tri_poly == p.index)[0])
        want = result.radiance_at(centre[None], [c.faces.start + tri])[0]
        if centre[2] < 1e-6:
            continue        # the bottom rests on the floor: buried, dark
        # (the solution itself changes by up to 4 % within half a texel of these centres)
        assert np.allclose(got, want, rtol=0.05, atol=1e-4 * want.max()), (p.index, got, want)
    bottom = [p for p in me.polygons if co[[me.loops[l].vertex_index for l in p.loop_indices]][:, 2].max() < 1e-6][0]
    u = uv[list(bottom.loop_indices)].mean(axis=0)
    assert lightmap.sample(px, (u * [W, H])[None])[0].max() == 0.0

    # re-baking keeps RadiosityUV (a user may have edited it) and gives the same texels
    ours = uv_data(me, lmb.UV_NAME).copy()
    room_uv, card_uv = uv_data(room.data, lmb.UV_NAME).copy(), uv_data(card.data, lmb.UV_BACK_NAME).copy()
    records1, _ = lmb.bake_objects(result, targets, str(tmp_path), texel_density=12, padding=2, back_texels=True)
    assert np.array_equal(uv_data(room.data, lmb.UV_NAME), room_uv)
    assert np.array_equal(uv_data(card.data, lmb.UV_BACK_NAME), card_uv)
    rec1 = next(r for r in records1 if r["object"] == "Box/1")
    assert np.array_equal(uv_data(me, lmb.UV_NAME), ours) and rec1["size"] == (W, H)
    again, _ = rc_imageio().read_image(rec1["path"])
    assert np.allclose(again, ref, rtol=1e-3, atol=1e-5)
    # unwrapping again replaces only our data: same maps, same images (reloaded), user's maps unchanged
    n_images = len(bpy.data.images)
    records2, _ = lmb.bake_objects(result, targets, str(tmp_path), texel_density=12, padding=2, unwrap_again=True,
                                   back_texels=True)
    assert len(bpy.data.images) == n_images
    assert [l.name for l in me.uv_layers] == ["UVMap", "Detail", lmb.UV_NAME]
    assert me.uv_layers.active.name == "UVMap"
    for n, v in before.items():
        assert np.array_equal(uv_data(me, n), v)
    rec2 = next(r for r in records2 if r["object"] == "Box/1")
    assert rec2["texels"] < 0.5 * by["Box/1"]["texels"] and not np.array_equal(uv_data(me, lmb.UV_NAME), ours)

    # clearing removes exactly what the add-on made
    cleared = lmb.clear_lightmaps([room, box, card])
    assert sorted(cleared) == ["Box/1", "Card", "Room"]
    assert [l.name for l in me.uv_layers] == ["UVMap", "Detail"] and me.uv_layers.active.name == "UVMap"
    assert len(room.data.uv_layers) == 0 and len(card.data.uv_layers) == 0
    assert not [im for im in bpy.data.images if im.get(lmb.IMAGE_TAG)]


def rc_imageio():
    return lmb._core("imageio")


def rc_lightmap():
    return lmb._core("lightmap")


def test_preview_is_reversible_and_leaves_user_materials_alone(scene, tmp_path):
    sc, room, box = scene
    ext, result, targets = solve(sc)
    records, _ = lmb.bake_objects(result, targets, str(tmp_path), texel_density=12, back_texels=True)
    img = {r["object"]: bpy.data.images[r["image"]] for r in records}
    red = bpy.data.materials["Red"]
    sig = tree_signature(red)
    n_mat = len(bpy.data.materials)

    assert lmb.enable_preview(box, img["Box/1"]) == 1
    slot = box.material_slots[0]
    assert slot.link == "OBJECT" and slot.material is not red and slot.material.get(lmb.PREVIEW_TAG)
    assert box.data.materials[0] is red                    # the mesh still holds the user's material
    assert tree_signature(red) == sig                       # and its node tree is as it was
    nt = slot.material.node_tree
    out = next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output)
    em = out.inputs["Surface"].links[0].from_node
    assert em.type == "EMISSION" and em.inputs["Strength"].default_value == 1.0
    tex = em.inputs["Color"].links[0].from_node
    assert tex.type == "TEX_IMAGE" and tex.image == img["Box/1"]
    assert tex.inputs["Vector"].links[0].from_node.uv_map == lmb.UV_NAME
    # the two-sided card picks its back map on back faces; the room's unlit outside is black
    card = bpy.data.objects["Card"]
    lmb.enable_preview(card, img["Card"])
    cnt = card.material_slots[0].material.node_tree
    maps = sorted(n.uv_map for n in cnt.nodes if n.type == "UVMAP")
    assert maps == [lmb.UV_NAME, lmb.UV_BACK_NAME]
    assert any(n.type == "NEW_GEOMETRY" and n.outputs["Backfacing"].is_linked for n in cnt.nodes)
    lmb.enable_preview(room, img["Room"])
    rnt = room.material_slots[0].material.node_tree
    assert [n.uv_map for n in rnt.nodes if n.type == "UVMAP"] == [lmb.UV_NAME]
    assert any(n.type == "NEW_GEOMETRY" and n.outputs["Backfacing"].is_linked for n in rnt.nodes)
    assert any(n.type == "RGB" and tuple(n.outputs[0].default_value)[:3] == (0, 0, 0) for n in rnt.nodes)

    # enabling twice does not stack copies
    lmb.enable_preview(box, img["Box/1"])
    assert len(bpy.data.materials) == n_mat + 3

    assert lmb.disable_preview(box) and lmb.disable_preview(room) and lmb.disable_preview(card)
    assert box.material_slots[0].link == "DATA" and box.material_slots[0].material is red
    assert room.material_slots[0].material.name == "White" and card.material_slots[0].material.name == "White"
    assert len(bpy.data.materials) == n_mat and tree_signature(red) == sig
    assert not lmb.disable_preview(box)       # nothing left to undo


def test_per_object_density_and_rgbm(scene, tmp_path):
    sc, room, box = scene
    ext, result, targets = solve(sc)
    recs, _ = lmb.bake_objects(result, targets, str(tmp_path), texel_density=lambda ob: 40.0 if ob.name == "Box/1" else 4.0,
                               rgbm_range=8.0)
    by = {r["object"]: r for r in recs}
    # one shared image: the box's charts at 10 x the room's density (the whole may drop by up to
    # POWER_SLACK to save a doubling of the image)
    slack = lmb._core("unwrap").POWER_SLACK
    assert 40.0 * (1 - slack) <= by["Box/1"]["texel_density"] <= 40.0
    assert by["Box/1"]["texel_density"] / by["Room"]["texel_density"] == pytest.approx(10.0)
    assert by["Box/1"]["page"] == by["Room"]["page"]
    raw, _ = rc_imageio().read_image(by["Box/1"]["rgbm"])
    exr, _ = rc_imageio().read_image(by["Box/1"]["path"])
    back = rc_imageio().rgbm_decode(np.round(raw * 255.0), 8.0)
    big = (exr.max(axis=2) > 0.1) & (exr.max(axis=2) < 7.9)   # RGBM clips at its range
    assert big.sum() > 100
    assert np.allclose(back[big], exr[big], rtol=0.05, atol=0.01)


def test_preview_on_an_object_without_materials(build, tmp_path):
    ob = build.grid("Floor", 4.0, 2)
    build.light("Sun", "SUN", energy=3.0)
    ext, result, targets = solve(bpy.context.scene)
    records, _ = lmb.bake_objects(result, targets, str(tmp_path), texel_density=8, preview=True)
    assert len(ob.material_slots) == 1 and ob.material_slots[0].material.get(lmb.PREVIEW_TAG)
    lmb.disable_preview(ob)
    assert len(ob.material_slots) == 0 and len(ob.data.materials) == 0


def test_iter_bake_objects_steps_are_short_and_give_bake_objects_results(scene, tmp_path):
    """The generator behind bake_objects yields between short steps (measured as the main thread's
    CPU time, which other processes on the machine do not inflate; xatlas works in its child
    meanwhile), names each phase, and ends with the same files as bake_objects."""
    import time
    sc, room, box = scene
    ext, result, targets = solve(sc)
    steps = lmb.iter_bake_objects(result, targets, str(tmp_path / "a"), texel_density=40, padding=3)
    phases, fractions, gaps = [], [], []
    t = time.thread_time()
    for p in steps:
        gaps.append(time.thread_time() - t)
        phases.append(p.phase)
        fractions.append(p.fraction)
        t = time.thread_time()
    assert len(phases) > 10
    assert max(gaps) < 0.3, sorted(gaps)[-5:]
    assert all(b >= a - 1e-12 for a, b in zip(fractions, fractions[1:])) and fractions[-1] == 1.0
    for kind in ("unwrapping", "texels", "writing"):
        assert any(ph.startswith(kind) for ph in phases), (kind, sorted(set(phases)))
    records = p.records
    again, _ = lmb.bake_objects(result, targets, str(tmp_path / "b"), texel_density=40, padding=3, unwrap_again=True)
    assert [r["object"] for r in records] == [r["object"] for r in again]
    for a, b in zip(records, again):
        assert a["size"] == b["size"]
        ia, _ = rc_imageio().read_image(a["path"])
        ib, _ = rc_imageio().read_image(b["path"])
        assert np.array_equal(ia, ib)


def test_iter_bake_objects_stopped_early_writes_nothing_half(scene, tmp_path):
    """Closing the generator during the texels leaves no file and no RadiosityUV behind."""
    sc, room, box = scene
    ext, result, targets = solve(sc)
    steps = lmb.iter_bake_objects(result, targets, str(tmp_path), texel_density=20)
    for p in steps:
        if p.phase.startswith("texels"):
            steps.close()
            break
    assert p.records == [] and not os.path.exists(tmp_path / "x") and os.listdir(tmp_path) == []
    assert all(lmb.UV_NAME not in ob.data.uv_layers for _, ob in targets)


def test_lightmap_uv_is_the_second_map_and_back_texels_are_opt_in(build, tmp_path):
    """RadiosityUV is UV map 1 on a mesh with one map of its own and on one without (after a copy),
    stays there when the user adds a map later, and Clear leaves exactly the user's maps. A two-sided
    rug's underside gets no texels unless asked for (per object)."""
    white = build.material("White", base=(0.7, 0.7, 0.7))
    room = build.box_room("Room", size=(3.0, 3.0, 2.5), material=white)
    rug = build.mesh("Rug", [(1, 1, 0.02), (2, 1, 0.02), (2, 2, 0.02), (1, 2, 0.02)], [(0, 1, 2, 3)], [white])
    box = build.cube("Box", centre=(0.6, 0.6, 0.3), half=0.3, material=white)
    own = box.data.uv_layers.new(name="UVMap")
    own.uv.foreach_set("vector", np.linspace(0, 1, len(box.data.loops) * 2).astype(np.float32))
    build.light("Lamp", "POINT", location=(1.5, 1.5, 2.0), energy=300.0)
    ext, result, targets = solve(bpy.context.scene)
    chunks = {c.object_name: c for c, _ in targets}
    assert chunks["Rug"].two_sided

    recs, _ = lmb.bake_objects(result, targets, str(tmp_path / "a"), texel_density=20)
    by = {r["object"]: r for r in recs}
    assert [l.name for l in box.data.uv_layers] == ["UVMap", lmb.UV_NAME]
    for ob in (room, rug):
        assert [l.name for l in ob.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME]
    front_only = by["Rug"]["texels"]
    assert front_only == pytest.approx(20 * 20, rel=0.35)            # 1 m2 at 20 texels per unit, one side

    recs, _ = lmb.bake_objects(result, targets, str(tmp_path / "b"), texel_density=20, skip_dark_backs=False,
                               back_texels=lambda ob: ob.name == "Rug")
    by = {r["object"]: r for r in recs}
    assert [l.name for l in rug.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME, lmb.UV_BACK_NAME]
    assert [l.name for l in room.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME]    # not asked: front only
    assert by["Rug"]["texels"] == pytest.approx(2 * front_only, rel=0.1)

    # the user adds a map to the room after the bake: ours move behind it, the copy goes
    later = room.data.uv_layers.new(name="Later")
    mine = np.random.default_rng(3).random(len(room.data.loops) * 2).astype(np.float32)
    later.uv.foreach_set("vector", mine)
    room.data.uv_layers.active = later
    lmb.bake_objects(result, targets, str(tmp_path / "b"), texel_density=20)
    assert [l.name for l in room.data.uv_layers] == ["Later", lmb.UV_NAME]
    assert [l.name for l in rug.data.uv_layers] == [lmb.UV_BASE_NAME, lmb.UV_NAME]      # back map gone with the option
    assert room.data.uv_layers.active.name == "Later"
    assert np.array_equal(lmb.read_uv(room.data, "Later").reshape(-1), mine)

    lmb.clear_lightmaps([room, rug, box])
    assert [l.name for l in room.data.uv_layers] == ["Later"] and np.array_equal(lmb.read_uv(room.data, "Later").reshape(-1), mine)
    assert [l.name for l in box.data.uv_layers] == ["UVMap"] and len(rug.data.uv_layers) == 0

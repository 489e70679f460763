"""addon/export.py with the real bpy glTF exporter and OpenImageIO: a baked scene exported as .gltf
(RGBM PNG) and .glb (linear EXR) and read back: TEXCOORD_1 on every mesh holds RadiosityUV, each
material's extras name the lightmap, its decoded texels match the baked EXR within RGBM's
quantisation, and lightmap previews never reach a glTF file (ours or File > Export)."""
import json
import os
import struct

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import export, extract, lightmap_bake as lmb, rc, writeback  # noqa: E402

RANGE = 8.0


def imageio():
    lmb._ensure_oiio()
    return lmb._core("imageio")


def solve(scene):
    ext = extract.extract(scene, bpy.context.evaluated_depsgraph_get())
    return rc.solve(ext.scene, rc.Settings.preset("draft")), writeback.Writer(ext).targets


@pytest.fixture
def baked(build, tmp_path):
    """A room (no UV map of its own), a box (one of its own), a card and a floor tile sharing the
    room's material; two pages (a small max size), so one material spans two lightmap images."""
    white = build.material("White", base=(0.7, 0.7, 0.7))
    red = build.material("Red", base=(0.7, 0.1, 0.1))
    room = build.box_room("Room", size=(3.0, 3.0, 2.5), material=white)
    box = build.cube("Box", centre=(1.5, 1.5, 0.4), half=0.4, material=red)
    uv = box.data.uv_layers.new(name="UVMap")
    uv.uv.foreach_set("vector", np.linspace(0, 1, len(box.data.loops) * 2).astype(np.float32))
    build.mesh("Card", [(2.5, 0.5, 0.5), (2.5, 1.2, 0.5), (2.5, 1.2, 1.5), (2.5, 0.5, 1.5)], [(0, 1, 2, 3)], [white])
    build.light("Lamp", "POINT", location=(1.0, 1.2, 2.0), energy=400.0)
    result, targets = solve(bpy.context.scene)
    records, _ = lmb.bake_objects(result, targets, str(tmp_path / "maps"), texel_density=10, max_size=64)
    assert len({r["page"] for r in records}) >= 2
    assert records[0]["object"] == "Room" and records[0]["page"] != next(r["page"] for r in records if r["object"] == "Card")
    return {r["object"]: r for r in records}


def accessor(g, buf, i, width=2):
    a = g["accessors"][i]
    bv = g["bufferViews"][a["bufferView"]]
    off = bv.get("byteOffset", 0) + a.get("byteOffset", 0)
    return np.frombuffer(buf, np.float32, a["count"] * width, off).reshape(-1, width)


def png_chunks(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    out, at = {}, 8
    while at < len(data):
        n, kind = struct.unpack(">I4s", data[at:at + 8])
        out[kind.decode()] = data[at + 8:at + 8 + n]
        at += 12 + n
    return out


def test_gltf_rgbm_round_trip(baked, tmp_path):
    path = tmp_path / "out" / "scene.gltf"
    out = export.export_gltf(bpy.context.scene, str(path), encoding="rgbm", rgbm_range=RANGE)
    assert out["without_lightmap"] == []
    g = json.load(open(path))
    buf = open(path.parent / g["buffers"][0]["uri"], "rb").read()
    nodes = {n["name"]: n for n in g["nodes"] if "mesh" in n}
    assert sorted(nodes) == ["Box", "Card", "Room"]
    seen_pages = {}
    for name, node in nodes.items():
        ob = bpy.data.objects[name]
        rec = baked[name]
        for prim in g["meshes"][node["mesh"]]["primitives"]:
            assert "TEXCOORD_1" in prim["attributes"], name          # the lightmap UV on every mesh
            mat = g["materials"][prim["material"]]
            note = mat["extras"]["radiosity_lightmap"]
            assert note["texCoord"] == 1 and note["encoding"] == "rgbm" and note["range"] == RANGE
            assert note["content"] == "radiance" and "(c.rgb * c.a)^2 * 8" in note["decode"]
            assert "emissiveTexture" not in mat
            image = g["images"][g["textures"][note["texture"]]["source"]]
            assert image["uri"] == note["uri"] == f"{rec['page']}_rgbm.png"
            seen_pages.setdefault(prim["material"], set()).add(rec["page"])
            # glTF's TEXCOORD_1 is RadiosityUV (v flipped): every exported uv is one of its corners
            uv = accessor(g, buf, prim["attributes"]["TEXCOORD_1"])
            ours = lmb.read_uv(ob.data, lmb.UV_NAME)
            ours = np.c_[ours[:, 0], 1 - ours[:, 1]]
            assert np.abs(uv[:, None, :] - ours[None]).max(axis=2).min(axis=1).max() < 1e-5
    # one material per (material, page): White on the room and the card, on different pages, is two
    assert all(len(p) == 1 for p in seen_pages.values())
    whites = [m for m in g["materials"] if m["name"].startswith("White")]
    assert len(whites) == 2 and {w["extras"]["radiosity_lightmap"]["uri"] for w in whites} == \
        {f"{baked[n]['page']}_rgbm.png" for n in ("Room", "Card")}

    # the PNG: 8-bit RGBA without a colour profile, decoding to the baked EXR within RGBM's steps
    io = imageio()
    for page in {r["page"] for r in baked.values()}:
        png = path.parent / f"{page}_rgbm.png"
        chunks = png_chunks(png)
        assert not {"sRGB", "gAMA", "iCCP", "cHRM"} & set(chunks), sorted(chunks)
        assert chunks["IHDR"][8:10] == bytes([8, 6])                  # 8 bits, RGBA
        raw, _ = io.read_image(png)
        rgbm = np.round(raw * 255.0)
        exr, _ = io.read_image(next(r["path"] for r in baked.values() if r["page"] == page))
        exr = exr[..., :3]
        assert rgbm.shape[:2] == exr.shape[:2]
        decoded = io.rgbm_decode(rgbm, RANGE)
        # exactly RGBM's encoding of the EXR ...
        assert np.abs(rgbm - io.rgbm_encode(exr, RANGE).astype(np.float64)).max() <= 1
        # ... which is within its quantisation: half a step of the 8-bit rgb*a, squared back
        x = np.sqrt(np.clip(exr / RANGE, 0, 1))
        step = 1.0 / 255.0
        bound = RANGE * (2 * x * step + step ** 2) + 1e-6
        inside = exr < RANGE
        assert (np.abs(decoded - exr)[inside] <= bound[inside]).all()
        assert exr.max() > 0.05 and (decoded[inside] > 0).mean() > 0.5


def test_glb_with_linear_exr(baked, tmp_path):
    path = tmp_path / "scene.glb"
    export.export_gltf([bpy.data.objects["Box"], bpy.data.objects["Room"]], str(path), encoding="exr")
    data = open(path, "rb").read()
    magic, version, length = struct.unpack_from("<4sII", data)
    assert magic == b"glTF" and version == 2 and length == len(data)
    n, kind = struct.unpack_from("<I4s", data, 12)
    assert kind == b"JSON"
    g = json.loads(data[20:20 + n])
    assert sorted(n["name"] for n in g["nodes"] if "mesh" in n) == ["Box", "Room"]
    io = imageio()
    for node in (n for n in g["nodes"] if "mesh" in n):
        for prim in g["meshes"][node["mesh"]]["primitives"]:
            assert "TEXCOORD_1" in prim["attributes"]
            note = g["materials"][prim["material"]]["extras"]["radiosity_lightmap"]
            assert note["encoding"] == "exr" and note["texCoord"] == 1 and "texture" not in note
            copy, meta = io.read_image(tmp_path / note["uri"])
            assert meta["oiio:ColorSpace"] == io.LINEAR
            orig, _ = io.read_image(baked[node["name"]]["path"])
            assert np.array_equal(copy, orig)
    # glTF images are PNG or JPEG: no EXR among them
    assert not any(im.get("mimeType") not in ("image/png", "image/jpeg") for im in g.get("images", []))


def _exported_images(folder):
    return [f for f in os.listdir(folder) if f.lower().endswith(".png")]


def test_previews_never_reach_a_gltf_file(baked, tmp_path):
    """With the preview on, the exported materials are the user's (the preview's emission would be
    a 16-bit PNG of linear values read as sRGB); File > Export > glTF takes them off through the
    add-on's exporter hooks too; the previews are back afterwards."""
    import addon
    import addon_utils
    addon_utils.enable("io_scene_gltf2")
    objects = [bpy.data.objects[n] for n in ("Room", "Box", "Card")]
    for ob in objects:
        lmb.enable_preview(ob, lmb.lightmap_image(ob.name))

    def check(path):
        g = json.load(open(path))
        for m in g["materials"]:
            assert "emissiveTexture" not in m and "radiosity_preview" not in m["name"], m
        for f in _exported_images(os.path.dirname(path)):
            assert png_chunks(os.path.join(os.path.dirname(path), f))["IHDR"][8] == 8, f    # no 16-bit PNG
        for ob in objects:
            assert ob.get(lmb.PREVIEW_STATE) is not None and ob.material_slots[0].material.get(lmb.PREVIEW_TAG)

    (tmp_path / "ours").mkdir()
    export.export_gltf(objects, str(tmp_path / "ours" / "a.gltf"))
    check(tmp_path / "ours" / "a.gltf")

    # Blender's own exporter, the add-on enabled as Blender enables it (its module in the preferences)
    prefs = bpy.context.preferences
    entry = prefs.addons.new()
    entry.module = addon.__name__
    try:
        (tmp_path / "file_export").mkdir()
        path = tmp_path / "file_export" / "b.gltf"
        bpy.ops.export_scene.gltf(filepath=str(path), export_format="GLTF_SEPARATE")
        check(path)
    finally:
        prefs.addons.remove(entry)
    # without the hooks the preview would be exported (what the hooks prevent)
    (tmp_path / "plain").mkdir()
    bpy.ops.export_scene.gltf(filepath=str(tmp_path / "plain" / "c.gltf"), export_format="GLTF_SEPARATE")
    g = json.load(open(tmp_path / "plain" / "c.gltf"))
    assert any("emissiveTexture" in m for m in g["materials"])


def test_export_errors_are_clear(baked, tmp_path):
    with pytest.raises(rc.RadiosityError, match="encoding"):
        export.export_gltf(bpy.context.scene, str(tmp_path / "x.gltf"), encoding="png")
    with pytest.raises(rc.RadiosityError, match=r"\.gltf or \.glb"):
        export.export_gltf(bpy.context.scene, str(tmp_path / "x.fbx"))
    os.remove(baked["Box"]["path"])
    with pytest.raises(rc.RadiosityError, match="'Box'.*missing"):
        export.export_gltf(bpy.context.scene, str(tmp_path / "x.gltf"))
    assert not (tmp_path / "x.gltf").exists()


def test_export_operator(baked, tmp_path):
    """File > Export > glTF with Radiosity Lightmaps: the operator writes the file and its images."""
    path = tmp_path / "op.glb"
    assert bpy.ops.radiosity.export_gltf(filepath=str(path), encoding="rgbm", rgbm_range=16.0) == {"FINISHED"}
    data = open(path, "rb").read()
    n = struct.unpack_from("<I", data, 12)[0]
    g = json.loads(data[20:20 + n])
    notes = [m["extras"]["radiosity_lightmap"] for m in g["materials"] if "radiosity_lightmap" in m.get("extras", {})]
    assert notes and all(x["range"] == 16.0 and "texture" in x for x in notes)
    # the PNGs are inside the .glb (buffer views), not beside it
    assert all("bufferView" in g["images"][g["textures"][x["texture"]]["source"]] for x in notes)
    with pytest.raises(RuntimeError, match=r"glTF export failed: .*bad\.txt: a glTF file ends in \.gltf or \.glb"):
        bpy.ops.radiosity.export_gltf(filepath=str(tmp_path / "bad.txt"))     # reported as an error, no traceback


def test_export_after_a_second_bake_with_baked_copies(build, tmp_path):
    """A second bake removes the first one's baked copies, which leaves the view layer a stale base
    until Blender next updates it: a script that bakes again and exports must still get its file."""
    from addon import bake
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Floor", 4.0, 2, material=build.material("Grey"))
    font = bpy.data.curves.new("Sign", "FONT")
    font.body = "Hi"
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Sign", font))
    for i in range(2):
        bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path / f"maps{i}"),
                      texel_density=8.0)
    path = tmp_path / "scene.gltf"
    out = export.export_gltf(bpy.context.scene, str(path))
    assert out["without_lightmap"] == []
    g = json.load(open(path))
    assert sorted(n["name"] for n in g["nodes"] if "mesh" in n) == ["Floor", "Sign (baked)"]


def test_the_scene_exports_what_a_render_shows(build, tmp_path):
    """Exporting the scene takes what its render shows: the baked copies, not the originals they
    stand for, nor an instanced collection's source kept out of the view layer (Blender cannot
    select it for the exporter)."""
    from addon import bake
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Floor", 6.0, 2, material=build.material("Grey"))
    sofa = build.cube("Sofa", (2.0, 0.0, 0.3), 0.3)
    sofa.modifiers.new("Sub", "SUBSURF").levels = 1
    build.instanced("ChairSet", build.cube("Chair", (0, 0, 0.25), 0.25), "Place", (-2.0, 0.0, 0.0))
    bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path / "maps"),
                  texel_density=8.0)
    want = ["Chair.0 (baked)", "Floor", "Sofa (baked)"]
    out = export.export_gltf(bpy.context.scene, str(tmp_path / "a.gltf"))
    assert out["without_lightmap"] == []
    assert sorted(n["name"] for n in json.load(open(tmp_path / "a.gltf"))["nodes"] if "mesh" in n) == want
    assert bpy.ops.radiosity.export_gltf(filepath=str(tmp_path / "b.gltf")) == {"FINISHED"}
    assert sorted(n["name"] for n in json.load(open(tmp_path / "b.gltf"))["nodes"] if "mesh" in n) == want


def test_objects_hidden_in_the_viewport_but_rendered_are_exported(build, tmp_path):
    """An object hidden in the viewport (eye or monitor icon) but enabled for renders is baked, so
    the export carries it with its lightmap; it is hidden again afterwards."""
    from addon import bake
    build.light("Sun", "SUN", energy=2.0)
    build.grid("Floor", 6.0, 2, material=build.material("Grey"))
    eye = build.cube("Eye", (1.5, 0.0, 0.3), 0.3)
    monitor = build.cube("Monitor", (-1.5, 0.0, 0.3), 0.3)
    eye.hide_set(True)
    monitor.hide_viewport = True
    bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path / "maps"),
                  texel_density=8.0)
    out = export.export_gltf(bpy.context.scene, str(tmp_path / "a.gltf"))
    assert out["without_lightmap"] == []
    g = json.load(open(tmp_path / "a.gltf"))
    nodes = {n["name"]: n for n in g["nodes"] if "mesh" in n}
    assert sorted(nodes) == ["Eye", "Floor", "Monitor"]
    for name in ("Eye", "Monitor"):     # each with the lightmap's UV on TEXCOORD_1
        prims = g["meshes"][nodes[name]["mesh"]]["primitives"]
        assert all("TEXCOORD_1" in p["attributes"] for p in prims), name
    assert eye.hide_get() and monitor.hide_viewport
    assert not eye.select_get() and not monitor.select_get()

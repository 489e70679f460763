"""Baked lightmaps out to game engines: glTF with the lightmap beside each material.

glTF 2.0 has no lightmap slot, so Blender's own glTF exporter writes the scene (the user's
materials, every UV map: RadiosityUV is the second, TEXCOORD_1) and this module then adds, for each
mesh's lightmap page, a texture and a note in the material's `extras`:

    "extras": {"radiosity_lightmap": {"texture": 3, "texCoord": 1, "encoding": "rgbm", "range": 8.0,
               "decode": "rgb = (c.rgb * c.a)^2 * 8", "content": "radiance", "uri": "Scene_lightmap_0_rgbm.png"}}

encoding "rgbm": an 8-bit PNG, no colour profile (neither sRGB nor gamma: a loader must read it as
data); linear radiance = (rgb * a)^2 * range, channels in 0..1. encoding "exr": the page's linear
half-float OpenEXR beside the .gltf/.glb, named by "uri" only (glTF images are PNG or JPEG), no
"texture". Objects on different pages that share a material get one copy of it per page. See
docs/export.md for Unity, Unreal and Godot.

Preview materials (the lightmap shown as emission) are never exported: export_gltf takes them off
for the export, and so do the glTF exporter hooks below for File > Export > glTF, which the add-on
exposes from its package (Blender's exporter calls glTF2_pre_export_callback and
glTF2_post_export_callback of every enabled add-on).
"""
import copy
import json
import os
import shutil
import struct

import bpy

from . import lightmap_bake as lmb, rc, visibility

ENCODINGS = ("rgbm", "exr")
EXTRAS_KEY = "radiosity_lightmap"
DEFAULT_RANGE = 8.0


def _objects(scene_or_objects):
    if isinstance(scene_or_objects, bpy.types.Scene):
        # what a render of the view layer shows: not an instanced collection's source outside the view
        # layer (it cannot be selected for the exporter), nor an original a baked copy stands in for
        bpy.context.view_layer.update()   # objects a bake just made or removed are known to it after this
        layer = bpy.context.view_layer.objects
        return [ob for ob in scene_or_objects.objects
                if ob.type == "MESH" and not ob.hide_render and ob.name in layer]
    return [ob for ob in scene_or_objects if ob.type == "MESH"]


def _page_file(page):
    image = lmb.page_image(page)
    if image is None:
        return None
    path = bpy.path.abspath(image.filepath)
    return path if os.path.isfile(path) else None


# -- previews off while exporting ---------------------------------------------------------------------
_hidden_previews = []
_hidden_sources = {}   # object name -> what its hidden preview showed (lmb.preview_source)


def hide_previews(objects=None):
    """Take the lightmap previews off (all objects, or these); returns their names for show_previews."""
    names = []
    for ob in (bpy.data.objects if objects is None else objects):
        source = lmb.preview_source(ob)
        if source is not None and lmb.disable_preview(ob):
            _hidden_sources[ob.name] = source
            names.append(ob.name)
    if names and bpy.context.view_layer is not None:
        bpy.context.view_layer.update()   # the exporter reads the evaluated objects
    return names


def show_previews(names):
    for name in names:
        ob = bpy.data.objects.get(name)
        source = _hidden_sources.pop(name, "LIGHTMAP")
        if ob is not None:
            lmb.restore_preview(ob, source)


def gltf_pre_export(export_settings):
    """Blender's glTF exporter calls this before gathering the scene: the previews go."""
    _hidden_previews[:] = hide_previews()


def gltf_post_export(export_settings):
    """... and this after gathering (before writing the file): the previews come back."""
    names, _hidden_previews[:] = list(_hidden_previews), []
    show_previews(names)


# -- the export ---------------------------------------------------------------------------------------
def export_gltf(scene_or_objects, path, encoding="rgbm", rgbm_range=DEFAULT_RANGE, **gltf_options):
    """Export `scene_or_objects` (a Scene, or mesh objects) with Blender's glTF exporter to `path`
    (.gltf: JSON, .bin and images beside it; .glb: one file, an EXR lightmap beside it) and attach
    each object's lightmap page (see the module docstring). Returns a dict with path, images
    written, and the objects exported without a lightmap. Raises RadiosityError for an unknown
    encoding, an object whose lightmap file is missing, or a failed export; the scene is left as it
    was (selection, previews)."""
    if encoding not in ENCODINGS:
        raise rc.RadiosityError(f"lightmap encoding {encoding!r} is not one of {', '.join(ENCODINGS)}")
    if encoding == "rgbm" and not (float(rgbm_range) > 0):
        raise rc.RadiosityError(f"RGBM range must be positive, not {rgbm_range}")
    path = os.path.abspath(bpy.path.abspath(path))
    glb = path.lower().endswith(".glb")
    if not glb and not path.lower().endswith(".gltf"):
        raise rc.RadiosityError(f"{path}: a glTF file ends in .gltf or .glb")
    objects = _objects(scene_or_objects)
    if not objects:
        raise rc.RadiosityError("nothing to export: no mesh objects")
    pages, bare = {}, []
    for ob in objects:
        page = lmb.page_of(ob)
        if not page or ob.data.uv_layers.get(lmb.UV_NAME) is None:
            bare.append(ob.name)
            continue
        source = _page_file(page)
        if source is None:
            raise rc.RadiosityError(f"'{ob.name}': its lightmap file for '{page}' is missing; bake the lightmaps again")
        pages.setdefault(page, source)
    folder = os.path.dirname(path)
    os.makedirs(folder, exist_ok=True)

    # Blender's exporter, on exactly these objects, without the previews
    view_layer = bpy.context.view_layer
    # a base of an object removed since the last update (a re-bake's old baked copies) reads as None
    selected = [ob for ob in view_layer.objects if ob is not None and ob.select_get()]
    active = view_layer.objects.active
    hidden = hide_previews(objects)
    try:
        # objects hidden in the viewport but rendered were baked: shown for the exporter (which
        # exports only what it can select), as the bake shows them, and hidden again after
        with visibility.render_view(bpy.context.scene, view_layer, bpy.context.evaluated_depsgraph_get()):
            for ob in selected:
                ob.select_set(False)
            for ob in objects:
                ob.select_set(True)
            options = dict(export_format="GLB" if glb else "GLTF_SEPARATE", use_selection=True,
                           export_texcoords=True, export_normals=True)
            options.update(gltf_options)
            try:
                done = bpy.ops.export_scene.gltf(filepath=path, **options)
            except RuntimeError as e:
                raise rc.RadiosityError(f"the glTF exporter failed: {e}") from None
            finally:
                for ob in objects:
                    ob.select_set(False)
            if "FINISHED" not in done:
                raise rc.RadiosityError("the glTF exporter did not finish")
    finally:
        for ob in selected:
            if ob.name in view_layer.objects:
                ob.select_set(True)
        view_layer.objects.active = active
        show_previews(hidden)

    # the lightmap images beside the file
    lmb._ensure_oiio()
    imageio = lmb._core("imageio")
    files, contents = {}, {}
    for page, source in pages.items():
        pixels, meta = imageio.read_image(source)
        contents[page] = str(meta.get("radiosity:content", "radiance"))
        if encoding == "rgbm":
            name = f"{page}_rgbm.png"
            imageio.write_rgbm_png(os.path.join(folder, name), pixels[..., :3], float(rgbm_range))
        else:
            name = f"{page}.exr"
            if os.path.abspath(source) != os.path.join(folder, name):
                shutil.copyfile(source, os.path.join(folder, name))
        files[page] = name

    gltf, binary = _read(path, glb)
    _attach(gltf, binary, objects, files, contents, folder, encoding, float(rgbm_range), glb)
    _write(path, gltf, binary, glb)
    return {"path": path, "images": [os.path.join(folder, f) for f in files.values()], "without_lightmap": bare}


def _note(encoding, rgbm_range, name, uv_index, content):
    note = {"texCoord": uv_index, "encoding": encoding, "content": content, "uri": name}
    if encoding == "rgbm":
        note.update(range=rgbm_range, decode=f"rgb = (c.rgb * c.a)^2 * {rgbm_range:g}")
    else:
        note.update(decode="rgb = c.rgb (linear, half float)")
    return note


def _attach(gltf, binary, objects, files, contents, folder, encoding, rgbm_range, glb):
    """Give every primitive of an object with a lightmap a material (a copy per page where pages
    differ) whose extras name its lightmap and UV set."""
    by_name = {ob.name: ob for ob in objects}
    materials = gltf.setdefault("materials", [])
    textures, images = {}, {}
    variants = {}          # (material index or None, page) -> material index
    claimed = {}           # material index -> the page its extras hold
    for node in gltf.get("nodes", []):
        ob = by_name.get(node.get("name"))
        if ob is None or "mesh" not in node or lmb.page_of(ob) not in files:
            continue
        page = lmb.page_of(ob)
        uv_index = [l.name for l in ob.data.uv_layers].index(lmb.UV_NAME)
        content = contents[page]
        for prim in gltf["meshes"][node["mesh"]]["primitives"]:
            if f"TEXCOORD_{uv_index}" not in prim.get("attributes", {}):
                raise rc.RadiosityError(f"'{ob.name}': the glTF exporter wrote no TEXCOORD_{uv_index} for RadiosityUV")
            key = (prim.get("material"), page)
            if key not in variants:
                m = prim.get("material")
                if m is None:
                    materials.append({"name": f"{ob.name} lightmap"})
                    index = len(materials) - 1
                elif claimed.get(m, page) == page:
                    index = m
                else:
                    materials.append(copy.deepcopy(materials[m]))
                    index = len(materials) - 1
                    materials[index]["name"] = f"{materials[m].get('name', 'material')} ({page})"
                claimed[index] = page
                note = _note(encoding, rgbm_range, files[page], uv_index, content)
                if encoding == "rgbm":
                    if page not in textures:
                        textures[page] = _add_texture(gltf, binary, images, os.path.join(folder, files[page]),
                                                      files[page], glb)
                    note["texture"] = textures[page]
                materials[index].setdefault("extras", {})[EXTRAS_KEY] = note
                variants[key] = index
            prim["material"] = variants[key]


def _add_texture(gltf, binary, images, path, name, glb):
    """A texture (with a nearest-mip, linear sampler clamped to the edge) for the PNG at `path`:
    by uri in a .gltf, in the binary chunk of a .glb."""
    image = {"name": os.path.splitext(name)[0], "mimeType": "image/png"}
    if glb:
        data = open(path, "rb").read()
        while len(binary) % 4:
            binary.append(0)
        views = gltf.setdefault("bufferViews", [])
        views.append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(data)})
        binary.extend(data)
        image["bufferView"] = len(views) - 1
        buffers = gltf.setdefault("buffers", [{}])
        buffers[0]["byteLength"] = len(binary)
    else:
        image["uri"] = name
    gltf.setdefault("images", []).append(image)
    samplers = gltf.setdefault("samplers", [])
    samplers.append({"magFilter": 9729, "minFilter": 9729, "wrapS": 33071, "wrapT": 33071})   # linear, clamp
    gltf.setdefault("textures", []).append({"source": len(gltf["images"]) - 1, "sampler": len(samplers) - 1,
                                            "name": image["name"]})
    return len(gltf["textures"]) - 1


# -- .gltf / .glb files -----------------------------------------------------------------------------
def _read(path, glb):
    if not glb:
        with open(path, encoding="utf-8") as f:
            return json.load(f), bytearray()
    data = open(path, "rb").read()
    magic, _version, _length = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF":
        raise rc.RadiosityError(f"{path} is not a binary glTF")
    offset, gltf, binary = 12, None, bytearray()
    while offset < len(data):
        size, kind = struct.unpack_from("<I4s", data, offset)
        chunk = data[offset + 8:offset + 8 + size]
        if kind == b"JSON":
            gltf = json.loads(chunk.decode("utf-8"))
        elif kind == b"BIN\0":
            binary = bytearray(chunk)
        offset += 8 + size
    return gltf, binary


def _write(path, gltf, binary, glb):
    text = json.dumps(gltf, indent=None if glb else 2, separators=(",", ":") if glb else None)
    if not glb:
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        return
    js = text.encode("utf-8")
    js += b" " * (-len(js) % 4)
    while len(binary) % 4:
        binary.append(0)
    if gltf.get("buffers"):
        gltf["buffers"][0]["byteLength"] = len(binary)
        js = json.dumps(gltf, separators=(",", ":")).encode("utf-8")
        js += b" " * (-len(js) % 4)
    chunks = struct.pack("<I4s", len(js), b"JSON") + js
    if binary:
        chunks += struct.pack("<I4s", len(binary), b"BIN\0") + bytes(binary)
    with open(path, "wb") as f:
        f.write(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


# -- the operator -------------------------------------------------------------------------------------
class RADIOSITY_OT_export_gltf(bpy.types.Operator):
    """Export the scene as glTF with its baked lightmaps (RGBM PNG or linear EXR on TEXCOORD_1, named in each material's extras)"""
    bl_idname = "radiosity.export_gltf"
    bl_label = "Export glTF with Lightmaps"
    bl_options = {"REGISTER"}

    filepath: bpy.props.StringProperty(subtype="FILE_PATH")
    filter_glob: bpy.props.StringProperty(default="*.gltf;*.glb", options={"HIDDEN"})
    encoding: bpy.props.EnumProperty(
        name="Lightmap Encoding",
        items=(("rgbm", "RGBM PNG", "8-bit PNG any engine can load; decode (rgb * a)^2 * range"),
               ("exr", "Linear EXR", "Half-float OpenEXR beside the file: exact, for engines that read HDR textures")),
        default="rgbm")
    rgbm_range: bpy.props.FloatProperty(
        name="RGBM Range", default=DEFAULT_RANGE, min=1.0, max=64.0,
        description="Brightest value an RGBM texel holds (brighter is clipped); larger ranges cost precision in the darks")
    selected_only: bpy.props.BoolProperty(name="Selected Only", default=False,
                                          description="Export only the selected objects")

    def invoke(self, context, event):
        if not self.filepath:
            stem = os.path.splitext(bpy.data.filepath)[0] if bpy.data.filepath else "untitled"
            self.filepath = stem + ".gltf"
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        objects = list(context.selected_objects) if self.selected_only else context.scene
        try:
            out = export_gltf(objects, self.filepath, encoding=self.encoding, rgbm_range=self.rgbm_range)
        except (rc.RadiosityError, OSError) as e:
            self.report({"ERROR"}, f"glTF export failed: {e}")
            return {"CANCELLED"}
        n = len(out["images"])
        msg = f"Exported {os.path.basename(out['path'])} with {n} lightmap image{'s' if n != 1 else ''}"
        if out["without_lightmap"]:
            msg += f" ({len(out['without_lightmap'])} objects without a lightmap)"
        self.report({"INFO"}, msg)
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(RADIOSITY_OT_export_gltf.bl_idname, text="glTF with Radiosity Lightmaps (.gltf/.glb)")


def register():
    bpy.utils.register_class(RADIOSITY_OT_export_gltf)
    bpy.types.TOPBAR_MT_file_export.append(_menu)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(_menu)
    bpy.utils.unregister_class(RADIOSITY_OT_export_gltf)

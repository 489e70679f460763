"""Lightmaps on the Blender side: the `RadiosityUV` map, the EXR loaded as a linear image, and an
optional, reversible preview material that shows the lightmap (or the colour attribute) as emission.

The unwrap, texel evaluation and files are radiosity_core's (unwrap, lightmap, imageio); this module
only reads meshes and writes UV maps, images and preview materials. Objects share a few
power-of-two images ("pages", `<scene>_lightmap_<n>.exr`) at one texel density by default, or get
one image each (atlas="object", `<object>_radiosity.exr`). What it creates is tagged with custom
properties so that re-baking replaces only its own data:
  - UV maps `RadiosityUV` (front: always the mesh's second UV map when the mesh has at most one of
    its own, so that glTF exports it as TEXCOORD_1 and engines find it on UV1), `RadiosityUV.base`
    (a copy of it in the first slot of a mesh that has no UV map of its own) and `RadiosityUV.back`
    (back sides of two-sided meshes, only when back texels are asked for); the mesh's own UV maps,
    the active one and the one used for rendering are left as they were;
  - images tagged image["radiosity_lightmap"] = page name (mesh["radiosity_lightmap_page"] says
    which page a mesh's RadiosityUV points into);
  - preview materials tagged material["radiosity_preview"] = 1, assigned to the object's slots with
    object-level links; what the slots held before is stored on the object and restored by
    disable_preview. The user's materials and node trees are never edited. The preview shows the
    lightmap or, on request, the `Radiosity` colour attribute (enable_preview's source).

Typical use after a solve (see bake_objects):
    layout = unwrap_chunk(chunk, ob.data, texel_density=64)
    lm = bake_chunk(result, layout, quantity="radiance")
    path = write_lightmap(lm, directory, ob.name)
    set_uv_maps(ob.data, layout)
    image = load_lightmap(path, ob.name)
    enable_preview(ob, image)        # optional; disable_preview(ob) undoes it
"""
import os
from dataclasses import dataclass

import bpy
import numpy as np

from . import albedo, defaults, rc
from .extract import foreach, sharp_edges

UV_NAME = "RadiosityUV"
UV_BACK_NAME = "RadiosityUV.back"
UV_BASE_NAME = "RadiosityUV.base"   # first map of a mesh without UV maps, so RadiosityUV is the second
OUR_UV_MAPS = (UV_NAME, UV_BACK_NAME, UV_BASE_NAME)
PAGE_PROP = "radiosity_lightmap_page"      # on the mesh: the page (image) its RadiosityUV maps into
ATLAS_PROP = "radiosity_lightmap_atlas"    # on the mesh: "shared" or "object", how its page was made
ATLAS_MODES = defaults.ATLAS_MODES
IMAGE_TAG = "radiosity_lightmap"
PREVIEW_TAG = "radiosity_preview"
PREVIEW_STATE = "radiosity_preview_state"
SIZE_PROP = "radiosity_lightmap_size"   # on the mesh: (width, height, padding) RadiosityUV was packed for
DARK_BACK_PROP = "radiosity_lightmap_dark_back"   # on the mesh: two-sided, back without texels (black)
CONTENTS = defaults.CONTENTS
# Blender's names for linear Rec.709 (sRGB primaries): 4.0+ (4.2, 5.0) and older
LINEAR_NAMES = ("Linear Rec.709", "Linear", "scene_linear")

def _core(name):
    """A radiosity_core submodule, from the bundled copy when the extension ships one."""
    import importlib
    return importlib.import_module(rc.__name__ + "." + name)


@dataclass
class Layout:
    """One object's lightmap layout: the unwrap of its polygons (and their back sides)."""
    object_name: str
    unwrap: object            # radiosity_core.unwrap.Unwrap
    sides: object             # radiosity_core.unwrap.Sides
    vertices: np.ndarray      # (L,3) world position of each corner (the unwrap's "vertices")
    n_corners: int            # L: corners of the mesh (front corners come first)
    tri_faces: np.ndarray     # (T2,) core face of each unwrap triangle
    tri_sides: np.ndarray     # (T2,) +1 / -1
    two_sided: bool           # back sides have charts (RadiosityUV.back)
    dark_back: bool = False   # two-sided, but its back has no charts (not asked for, or unlit): black
    page: str = ""            # the image its charts are packed into


def _mesh_topology(mesh):
    seam = foreach(mesh.edges, "use_seam", bool)
    return (foreach(mesh.polygons, "loop_start"), foreach(mesh.polygons, "loop_total"),
            foreach(mesh.loops, "vertex_index"), foreach(mesh.polygons, "material_index"),
            foreach(mesh.edges, "vertices", width=2), sharp_edges(mesh) | seam)


def unwrap_chunk(chunk, mesh, texel_density, padding=defaults.LIGHTMAP_PADDING, max_size=defaults.LIGHTMAP_MAX_SIZE,
                 back=None):
    """Unwrap one extracted object (an extract.Chunk of a writable mesh with the base mesh's
    topology) into a Layout with an image of its own. Charts never cross sharp edges, UV seams or
    material boundaries; the back sides of a two-sided mesh get charts of their own in the same
    atlas when `back` is True (None: whenever the mesh is two-sided)."""
    return _core("unwrap").run(iter_unwrap_chunk(chunk, mesh, texel_density, padding, max_size, back))


def iter_unwrap_chunk(chunk, mesh, texel_density, padding=defaults.LIGHTMAP_PADDING,
                      max_size=defaults.LIGHTMAP_MAX_SIZE, back=None):
    """unwrap_chunk as a generator: yields None while xatlas works, returns the Layout."""
    unwrap = _core("unwrap")
    prepared = _prepare(chunk, mesh, back)
    part = unwrap.Part(prepared.vertices, prepared.sides.polygons, prepared.sides.region,
                       prepared.sides.triangles, prepared.sides.tri_polygon)
    uw, = yield from unwrap.iter_unwrap_parts([part], texel_density, padding, max_size, power_of_two=False)
    prepared.unwrap = uw
    return prepared


def _prepare(chunk, mesh, back):
    """A Layout without its unwrap yet: the mesh's polygons and (if asked) their back sides, split
    into regions that charts must not cross."""
    two = bool(chunk.two_sided) if back is None else bool(back and chunk.two_sided)
    unwrap = _core("unwrap")
    loop_start, loop_total, corner_vert, mat, edges, cut = _mesh_topology(mesh)
    L = len(corner_vert)
    if len(chunk.world) != L:
        raise rc.RadiosityError(f"'{chunk.object_name}': the evaluated mesh has other corners than the base mesh")
    order = np.argsort(loop_start)
    if not np.array_equal(loop_start[order], np.concatenate([[0], np.cumsum(loop_total[order])[:-1]])) or \
            not np.array_equal(order, np.arange(len(order))):
        raise rc.RadiosityError(f"'{chunk.object_name}': polygons' corners are not in order")
    polys_v = [corner_vert[s:s + n] for s, n in zip(loop_start, loop_total)]
    region = unwrap.regions(polys_v, material=mat, sharp_edges=edges[cut])
    polys_c = [np.arange(s, s + n) for s, n in zip(loop_start, loop_total)]
    sides = unwrap.add_back_sides(polys_c, region, two, triangles=chunk.tris, tri_polygon=chunk.tri_poly)
    # the unwrap's vertices are the mesh's corners (a back corner is its input corner: same place)
    T = len(chunk.tris)
    return Layout(object_name=chunk.object_name, unwrap=None, sides=sides,
                  vertices=np.asarray(chunk.world, np.float64), n_corners=L,
                  tri_faces=np.asarray(chunk.faces.start + sides.tri_source, np.int64),
                  tri_sides=np.where(np.arange(len(sides.tri_source)) < T, 1, -1),
                  two_sided=two, dark_back=bool(chunk.two_sided and not two))


def layout_from_uv(chunk, mesh, back=None):
    """The Layout of an earlier bake, from the mesh's RadiosityUV (and .back) maps and the image size
    they were packed for, or None when they are missing or no longer fit the mesh (re-bake without
    a new unwrap: the user's edits to RadiosityUV are kept). With `back` given (True / False), a
    two-sided mesh's layout must have (or not have) back charts to be kept."""
    unwrap = _core("unwrap")
    size = mesh.get(SIZE_PROP)
    front = read_uv(mesh, UV_NAME)
    back_uv = read_uv(mesh, UV_BACK_NAME) if chunk.two_sided else None
    L = len(mesh.loops)
    if size is None or front is None or len(chunk.world) != L:
        return None
    two = back_uv is not None
    if chunk.two_sided and not two and not mesh.get(DARK_BACK_PROP):
        return None
    if back is not None and chunk.two_sided and two != bool(back):
        return None
    W, H, padding = (int(x) for x in size)
    loop_start, loop_total, corner_vert, *_ = _mesh_topology(mesh)
    polys_c = [np.arange(s, s + n) for s, n in zip(loop_start, loop_total)]
    sides = unwrap.add_back_sides(polys_c, None, two, triangles=chunk.tris, tri_polygon=chunk.tri_poly)
    src = sides.corner_source
    uv = front[src].astype(np.float64)
    if two:
        uv[L:] = back_uv[src[L:]]
    # charts: polygons joined where they share a vertex at the same uv (and the same side)
    side_of_corner = np.repeat(sides.side, [len(p) for p in sides.polygons])
    q = np.round(uv * [W, H] * 64).astype(np.int64)
    key = np.stack([corner_vert[src], q[:, 0], q[:, 1], side_of_corner], axis=1)
    _, ident = np.unique(key, axis=0, return_inverse=True)
    ident = ident.reshape(-1)
    start = np.concatenate([[0], np.cumsum([len(p) for p in sides.polygons])])
    chart = unwrap.regions([ident[start[k]:start[k + 1]] for k in range(len(sides.polygons))])
    uw = unwrap.Unwrap(uv=np.clip(uv, 0, 1), corner_start=start, size=(W, H), chart=chart,
                       chart_count=int(chart.max()) + 1 if len(chart) else 0, texel_density=float("nan"),
                       padding=padding, triangles=sides.triangles, tri_polygon=sides.tri_polygon,
                       corner_vertex=np.concatenate(sides.polygons), region=chart)
    T = len(chunk.tris)
    return Layout(object_name=chunk.object_name, unwrap=uw, sides=sides, vertices=np.asarray(chunk.world, np.float64),
                  n_corners=L, tri_faces=np.asarray(chunk.faces.start + sides.tri_source, np.int64),
                  tri_sides=np.where(np.arange(len(sides.tri_source)) < T, 1, -1), two_sided=two,
                  dark_back=bool(chunk.two_sided and not two), page=str(mesh.get(PAGE_PROP, "")))


def bake_chunk(result, layout, quantity="radiance", **options):
    """The lightmap (radiosity_core.lightmap.Lightmap) of one Layout from a core Result."""
    return _core("lightmap").run(iter_bake_chunk(result, layout, quantity, **options))


def iter_bake_chunk(result, layout, quantity="radiance", **options):
    """bake_chunk as a generator: yields the fraction done, returns the Lightmap."""
    if quantity not in CONTENTS:
        raise rc.RadiosityError(f"lightmap content {quantity!r} is not one of {', '.join(CONTENTS)}")
    lightmap = _core("lightmap")
    return (yield from lightmap.iter_bake(result, layout.unwrap, layout.vertices, quantity=quantity,
                                          tri_faces=layout.tri_faces, tri_sides=layout.tri_sides, **options))


def _ensure_oiio():
    """Blender 5.0+ ships OpenImageIO's Python module but makes it importable only on request;
    Blender 4.2-4.5 get it from the wheel in the extension (and the pip bpy from the venv)."""
    try:
        import OpenImageIO  # noqa: F401
    except ImportError:
        expose = getattr(bpy.utils, "expose_bundled_modules", None)
        if expose is None:
            raise
        expose()


def write_lightmap(lm, directory, object_name, half=True, filename=None, objects=None):
    """Write `<object>_radiosity.exr` (a safe name), or `filename`, into `directory`; returns the
    path. `objects` names the objects whose charts the image holds (metadata)."""
    return _core("lightmap").run(iter_write_lightmap(lm, directory, object_name, half, filename, objects))


def iter_write_lightmap(lm, directory, object_name, half=True, filename=None, objects=None, rgbm_range=None):
    """write_lightmap as a generator: yields between bands of rows (a 4096 x 4096 image takes
    seconds in one call) and returns the path, or with rgbm_range (path, path of the RGBM PNG
    beside it). The files appear together once both are whole; closed half way, it leaves the
    folder as it was."""
    _ensure_oiio()
    imageio = _core("imageio")
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, filename or imageio.lightmap_filename(object_name))
    png = os.path.splitext(path)[0] + ".png" if rgbm_range else None
    stem = os.path.splitext(path)[0]
    writing = {path: f"{stem}.writing.exr", png: f"{stem}.writing.png"} if png else {path: f"{stem}.writing.exr"}
    done = False
    try:
        yield from imageio.iter_write_exr(writing[path], lm.image, half=half,
                                          metadata={"radiosity:object": object_name,
                                                    "radiosity:objects": ", ".join(objects or [object_name]),
                                                    "radiosity:content": lm.quantity})
        if png:
            yield from imageio.iter_write_rgbm_png(writing[png], lm.image, float(rgbm_range))
        for final, tmp in writing.items():
            os.replace(tmp, final)
        done = True
    finally:
        if not done:
            for tmp in writing.values():
                if os.path.exists(tmp):
                    os.remove(tmp)
    return (path, png) if rgbm_range else path


# -- UV maps --------------------------------------------------------------------------------------
def _uv_state(mesh):
    layers = mesh.uv_layers
    active = layers.active.name if layers.active is not None else None
    render = next((l.name for l in layers if l.active_render), None)
    return active, render


def _restore_uv_state(mesh, state):
    active, render = state
    layers = mesh.uv_layers
    if active is not None and active in layers:
        layers.active = layers[active]
    if render is not None and render in layers:
        layers[render].active_render = True


def _write_uv(mesh, name, uv):
    layers = mesh.uv_layers
    layer = layers.get(name)
    if layer is None:
        layer = layers.new(name=name, do_init=False)
        if layer is None:
            raise rc.RadiosityError(f"mesh '{mesh.name}' cannot take another UV map (Blender allows 8)")
    layer.uv.foreach_set("vector", np.ascontiguousarray(uv, np.float32).reshape(-1))
    return layer


def user_uv_maps(mesh):
    """The names of the mesh's own UV maps (every one this add-on did not make), in order."""
    return [l.name for l in mesh.uv_layers if l.name not in OUR_UV_MAPS]


def _arrange_uv_maps(mesh, front, back):
    """Write our UV maps after the user's: [user maps..., RadiosityUV.base if there is none,
    RadiosityUV, RadiosityUV.back if given]. Blender cannot reorder UV maps, so when ours are out of
    place (the user added a map after a bake) only ours are removed and made again; the user's
    maps are never touched."""
    layers = mesh.uv_layers
    users = user_uv_maps(mesh)
    want = users + ([UV_BASE_NAME] if not users else []) + [UV_NAME] + ([UV_BACK_NAME] if back is not None else [])
    data = {UV_BASE_NAME: front, UV_NAME: front, UV_BACK_NAME: back}
    if len(want) > 8:
        raise rc.RadiosityError(f"mesh '{mesh.name}' has {len(users)} UV maps: Blender allows 8, and the "
                                f"lightmap needs {len(want) - len(users)} more (remove one of its UV maps)")
    if [l.name for l in layers] != want:
        for name in OUR_UV_MAPS:
            if layers.get(name) is not None:
                layers.remove(layers[name])
    for name in want[len(users):]:
        _write_uv(mesh, name, data[name])


def set_uv_maps(mesh, layout):
    """Create or replace `RadiosityUV` (and `RadiosityUV.back` for two-sided meshes with back
    texels) from a Layout, as the mesh's second UV map when it has one of its own (after all of them
    when it has several; a mesh without any gets `RadiosityUV.base`, a copy, as its first), leaving
    the user's UV maps, the active one and the render one as they were."""
    uw, sides, L = layout.unwrap, layout.sides, layout.n_corners
    if len(mesh.loops) != L:
        raise rc.RadiosityError(f"mesh '{mesh.name}' has {len(mesh.loops)} corners, the layout {L}")
    state = _uv_state(mesh)
    back = None
    if layout.two_sided:
        back = np.zeros((L, 2))
        back[sides.corner_source[L:]] = uw.uv[L:]
    _arrange_uv_maps(mesh, uw.uv[:L], back)
    _restore_uv_state(mesh, state)
    if not user_uv_maps(mesh):
        # no map of the user's: the copy in the first slot is the active and the render map
        mesh.uv_layers.active = mesh.uv_layers[UV_BASE_NAME]
        mesh.uv_layers[UV_BASE_NAME].active_render = True
    mesh[SIZE_PROP] = [int(uw.size[0]), int(uw.size[1]), int(uw.padding)]
    mesh[DARK_BACK_PROP] = int(layout.dark_back)
    mesh[PAGE_PROP] = layout.page
    mesh.update()


def read_uv(mesh, name=UV_NAME):
    layer = mesh.uv_layers.get(name)
    if layer is None:
        return None
    out = np.empty(len(mesh.loops) * 2, np.float32)
    layer.uv.foreach_get("vector", out)
    return out.reshape(-1, 2)


# -- images ---------------------------------------------------------------------------------------
def set_linear(image):
    """Tag an image as linear Rec.709 colour (not sRGB, and not non-colour data: it is colour)."""
    items = {i.identifier for i in image.colorspace_settings.bl_rna.properties["name"].enum_items}
    for name in LINEAR_NAMES:
        if name in items:
            image.colorspace_settings.name = name
            return name
    raise rc.RadiosityError("this Blender has no linear Rec.709 colour space")


def page_of(ob):
    """The page (image name tag) an object's RadiosityUV maps into, or ''."""
    mesh = getattr(ob, "data", None)
    return str(mesh.get(PAGE_PROP, "")) if mesh is not None and hasattr(mesh, "get") else ""


def page_image(page):
    """The image this add-on loaded for a page, or None."""
    return next((im for im in bpy.data.images if page and im.get(IMAGE_TAG) == page), None) if page else None


def lightmap_image(object_name):
    """The image this add-on loaded as `object_name`'s lightmap (the page its RadiosityUV maps
    into), or None."""
    ob = bpy.data.objects.get(object_name)
    return page_image(page_of(ob)) if ob is not None else None


def load_lightmap(path, page):
    """Load (or reload) the EXR at `path` as a Blender image named after its file, tagged with the
    page it holds. Reuses only an image this add-on loaded before for the same page."""
    path = os.path.abspath(path)
    stem = os.path.splitext(os.path.basename(path))[0]
    image = page_image(page)
    if image is not None:
        image.filepath = path
        image.reload()
    else:
        image = bpy.data.images.load(path, check_existing=False)
        image.name = stem
        image[IMAGE_TAG] = page
    set_linear(image)
    image.alpha_mode = "NONE"
    image.use_fake_user = True   # no material uses it (unless previewed): kept when the .blend is saved
    return image


# -- preview --------------------------------------------------------------------------------------
# Either result shown as emission on object-linked copies of the materials: the lightmap through
# RadiosityUV, or the colour attribute through Color Attribute nodes that name it (so the preview
# does not depend on which colour attribute is active, which stays the user's).
PREVIEW_SOURCES = ("LIGHTMAP", "ATTRIBUTE")
ATTR_FRONT, ATTR_BACK = "Radiosity", "RadiosityBack"   # writeback.FRONT / BACK (no import: one concept each)


def _by_side(nt, front, back):
    """`front` on front faces, `back` on back faces (a Backfacing mix)."""
    geo = nt.nodes.new("ShaderNodeNewGeometry")
    geo.location = (-450, 650)
    mix = nt.nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.location = (-200, 400)
    nt.links.new(geo.outputs["Backfacing"], mix.inputs["Factor"])
    a, b = [i for i in mix.inputs if i.type == "RGBA"][:2]
    nt.links.new(front, a)
    nt.links.new(back, b)
    return next(o for o in mix.outputs if o.type == "RGBA")


def _lightmap_colour(image, two_sided, dark_back):
    def build(nt):
        def lookup(uv_name, y):
            uv = nt.nodes.new("ShaderNodeUVMap")
            uv.uv_map = uv_name
            uv.location = (-700, y)
            tex = nt.nodes.new("ShaderNodeTexImage")
            tex.image = image
            tex.interpolation = "Linear"
            tex.extension = "EXTEND"
            tex.location = (-450, y)
            nt.links.new(uv.outputs["UV"], tex.inputs["Vector"])
            return tex.outputs["Color"]

        colour = lookup(UV_NAME, 400)
        if two_sided:
            return _by_side(nt, colour, lookup(UV_BACK_NAME, 100))
        if dark_back:
            black = nt.nodes.new("ShaderNodeRGB")
            black.outputs[0].default_value = (0.0, 0.0, 0.0, 1.0)
            black.location = (-450, 100)
            return _by_side(nt, colour, black.outputs[0])
        return colour
    return build


def _attribute_colour(two_sided):
    def build(nt):
        def attribute(name, y):
            node = nt.nodes.new("ShaderNodeVertexColor")
            node.layer_name = name
            node.location = (-450, y)
            return node.outputs["Color"]

        colour = attribute(ATTR_FRONT, 400)
        return _by_side(nt, colour, attribute(ATTR_BACK, 100)) if two_sided else colour
    return build


def _preview_material(base, object_name, colour):
    """A copy of `base` (or a new material) whose active output is emission of colour(node_tree)."""
    mat = base.copy() if base is not None else bpy.data.materials.new("Radiosity preview")
    mat.name = f"{base.name if base is not None else object_name}.radiosity_preview"
    mat[PREVIEW_TAG] = 1
    if mat.node_tree is None:
        mat.use_nodes = True  # bpy < 5.0
    nt = mat.node_tree
    for n in nt.nodes:
        if n.type == "OUTPUT_MATERIAL":
            n.is_active_output = False
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.name = out.label = "Radiosity preview output"
    out.target = "ALL"
    em = nt.nodes.new("ShaderNodeEmission")
    em.location = (0, 400)
    em.inputs["Strength"].default_value = 1.0
    nt.links.new(colour(nt), em.inputs["Color"])
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    out.location = (250, 400)
    out.is_active_output = True
    return mat


def enable_preview(ob, image=None, source="LIGHTMAP"):
    """Show a baked result on `ob` as emission (viewport and renders): each material slot gets a
    copy of its material whose output is the lightmap `image` on RadiosityUV (source "LIGHTMAP") or
    the `Radiosity` colour attribute (source "ATTRIBUTE"; RadiosityBack on back faces where the
    mesh has it), linked to the object (so other objects sharing the mesh are not affected). The
    user's materials are untouched; what the slots held is stored on the object for
    disable_preview. Calling it again refreshes the preview (or swaps its source)."""
    if source not in PREVIEW_SOURCES:
        raise ValueError(f"Unknown preview source {source!r}")
    if ob.get(PREVIEW_STATE) is not None:
        disable_preview(ob)
    mesh = ob.data
    if source == "LIGHTMAP":
        colour = _lightmap_colour(image, mesh.uv_layers.get(UV_BACK_NAME) is not None, bool(mesh.get(DARK_BACK_PROP)))
    else:
        colour = _attribute_colour(mesh.color_attributes.get(ATTR_BACK) is not None)
    added = len(ob.material_slots) == 0
    if added:
        mesh.materials.append(None)
    state = []
    for slot in ob.material_slots:
        state.append({"link": slot.link,
                      "object_material": slot.material.name if slot.link == "OBJECT" and slot.material else ""})
        mat = _preview_material(slot.material, ob.name, colour)
        slot.link = "OBJECT"
        slot.material = mat
    ob[PREVIEW_STATE] = {"slots": state, "added_slot": int(added), "source": source}
    return len(state)


def preview_source(ob):
    """The source `ob` is previewing ("LIGHTMAP" / "ATTRIBUTE"), or None when it is not previewed."""
    st = ob.get(PREVIEW_STATE)
    return None if st is None else str(st.get("source", "LIGHTMAP"))


def restore_preview(ob, source="LIGHTMAP"):
    """Preview `source` on `ob` again (after a bake or an export took it off), if `ob` still has
    that result baked. True if it does."""
    mesh = ob.data
    if ob.type != "MESH" or mesh is None:
        return False
    if source == "ATTRIBUTE":
        if mesh.color_attributes.get(ATTR_FRONT) is None:
            return False
        image = None
    else:
        image = lightmap_image(ob.name) if mesh.uv_layers.get(UV_NAME) is not None else None
        if image is None:
            return False
    enable_preview(ob, image, source)
    return True


def preview_scene(scene, source):
    """Preview `source` on every mesh of `scene` that has it baked; an object previewing the other
    source swaps. A baked object without this source (e.g. no `Radiosity` attribute after a
    lightmap-only bake) is skipped, its preview of the other source ended. Returns (names of the
    objects previewed, report lines about those skipped)."""
    done, skipped = [], []
    for ob in scene.objects:
        if ob.type != "MESH" or ob.data is None or ob.data.library is not None:
            continue
        image = lightmap_image(ob.name) if ob.data.uv_layers.get(UV_NAME) is not None else None
        has = {"LIGHTMAP": image is not None, "ATTRIBUTE": ob.data.color_attributes.get(ATTR_FRONT) is not None}
        if has[source]:
            enable_preview(ob, image, source)
            done.append(ob.name)
        elif any(has.values()) or ob.get(PREVIEW_STATE) is not None:
            disable_preview(ob)
            skipped.append(ob.name)
    lines = []
    if skipped:
        what = "lightmap" if source == "LIGHTMAP" else "'Radiosity' colour attribute"
        more = f" and {len(skipped) - 6} more" if len(skipped) > 6 else ""
        lines.append(f"Not previewed, no baked {what}: {', '.join(repr(n) for n in skipped[:6])}{more}")
    return done, lines


def disable_preview(ob):
    """Undo enable_preview: the slots get back their links and materials, the preview copies go."""
    st = ob.get(PREVIEW_STATE)
    if st is None:
        return False
    slots = list(st["slots"])
    made = []
    for slot, s in zip(ob.material_slots, slots):
        if slot.link == "OBJECT" and slot.material is not None and slot.material.get(PREVIEW_TAG):
            made.append(slot.material)
        if s["link"] == "OBJECT":
            slot.link = "OBJECT"
            slot.material = bpy.data.materials.get(s["object_material"]) if s["object_material"] else None
        else:
            slot.link = "OBJECT"
            slot.material = None
            slot.link = "DATA"
    if st.get("added_slot") and len(ob.data.materials) == 1 and ob.data.materials[0] is None:
        ob.data.materials.clear()   # (pop() leaves the object's slot behind)
    del ob[PREVIEW_STATE]
    for m in made:
        if m.users == 0:
            bpy.data.materials.remove(m)
    return True


# -- the whole step, for bake.py / cli.py ---------------------------------------------------------
def _back_is_lit(result, chunk, content):
    """Does any light reach the back sides of this two-sided chunk (per the solution's face means)?"""
    if not chunk.two_sided:
        return False
    faces = np.asarray(chunk.faces)
    back = np.asarray(result.face_radiance_back)[faces]
    front = np.asarray(result.face_radiance)[faces]
    if content == "irradiance":      # a black back reflects nothing but may still receive light
        return True
    return bool(back.max(initial=0.0) > 1e-6 * max(front.max(initial=0.0), 1e-30))


@dataclass
class Progress:
    """What iter_bake_objects yields between steps: `phase` says what it is doing ('unwrapping
    Floor', 'texels Floor', 'seams', 'writing Floor_radiosity.exr'), `fraction` how much of the
    whole lightmap phase is done (0..1). `records` and `lines` are the lists being filled (the
    same objects in every Progress and in the return value), so a caller that stops early knows
    what was written."""
    phase: str
    fraction: float
    records: list
    lines: list


def bake_objects(result, targets, directory, **options):
    """Every step of iter_bake_objects at once: returns (records, report lines)."""
    return _core("lightmap").run(iter_bake_objects(result, targets, directory, **options))


def _pick(value, ob, cast):
    """A setting given as one value or as a function of the object (per-object overrides)."""
    return cast(value(ob) if callable(value) else value)


def _page_names(prefix, count, taken):
    """`count` page names '<prefix>_lightmap_<n>' (a safe file stem) whose n no other page uses."""
    imageio = _core("imageio")
    out, n = [], 0
    while len(out) < count:
        name = imageio.safe_name(prefix, suffix=f"_lightmap_{n}")
        if name not in taken:
            out.append(name)
        n += 1
    return out


def iter_bake_objects(result, targets, directory, *, texel_density=defaults.TEXEL_DENSITY,
                      padding=defaults.LIGHTMAP_PADDING, max_size=defaults.LIGHTMAP_MAX_SIZE,
                      content=defaults.LIGHTMAP_CONTENT, half=True, preview=False, samples=3, stitch_across=True,
                      unwrap_again=False, rgbm_range=None, skip_dark_backs=True, back_texels=False,
                      atlas=defaults.LIGHTMAP_ATLAS, page_prefix=None, face_emission=None):
    """Lightmaps for writeback.Writer.targets [(chunk, object)] after a solve, as a generator that
    yields a Progress between steps of at most a few tenths of a second (xatlas runs in a child
    process meanwhile; texels are evaluated in chunks) and returns (records, report lines):

        steps = iter_bake_objects(result, targets, directory, texel_density=32)
        for p in steps:              # p.phase, p.fraction; stop early with steps.close()
            ...
        records, lines = p.records, p.lines

    atlas="shared" (default) packs the objects' charts into as few power-of-two images of at most
    max_size as they need at one texel density (`<page_prefix>_lightmap_<n>.exr`, the prefix
    defaulting to the first object's scene name); atlas="object" gives each object its own image
    (`<object>_radiosity.exr`, power-of-two too). `texel_density` is one number, or a function
    object -> density (per-object overrides: such an object's charts are scaled within the
    shared image). Two-sided meshes get back-side texels (RadiosityUV.back) only where
    `back_texels` (a bool, or a function object -> bool) asks for them and some light reaches the
    back (skip_dark_backs); otherwise their back faces are black in the preview and engines show
    the front's texels on both sides. A mesh that already has RadiosityUV from an earlier bake
    keeps it (and its page keeps its layout when every object on it is baked again) unless
    unwrap_again. Nothing is written before every page's texels are known; then pages are written
    one by one (a caller that stops during writing keeps the objects in `records`). Edges where
    objects on different pages meet are stitched across their images (stitch_across; objects on one
    page are stitched with the page). With rgbm_range, an 8-bit RGBM PNG (decode (rgb * a)^2 *
    range) is written next to each EXR. With face_emission (the extraction's (F,3) emission per core
    face), a textured object's radiance texels show its texture: albedo at the texel x irradiance /
    pi + emission (albedo.TexturedRadiance); other objects' texels are the Result's. A record (one
    per object) is a dict with object, page,
    path, rgbm, image, size (of its page), charts, texel_density, texels, seconds per stage and
    seam_jump."""
    import time
    unwrap = _core("unwrap")
    imageio = _core("imageio")
    if atlas not in ATLAS_MODES:
        raise rc.RadiosityError(f"lightmap atlas {atlas!r} is not one of {', '.join(ATLAS_MODES)}")
    if content not in CONTENTS:
        raise rc.RadiosityError(f"lightmap content {content!r} is not one of {', '.join(CONTENTS)}")
    records, lines = [], []
    U, E, S = 0.3, 0.6, 0.05         # unwrap, texels, seams; writing is the rest

    def progress(phase, f):
        return Progress(phase, float(min(max(f, 0.0), 1.0)), records, lines)

    # -- what each object asks for, and which earlier layouts are kept
    todo = []      # (chunk, ob, density, back, kept Layout or None)
    for chunk, ob in targets:
        if not chunk.same_topology or len(chunk.faces) == 0:
            lines.append(f"'{ob.name}': modifiers change its topology, no lightmap (apply them to bake one)")
            continue
        wants_back = _pick(back_texels, ob, bool)
        back = bool(wants_back and (not skip_dark_backs or _back_is_lit(result, chunk, content)))
        kept = None
        if not unwrap_again and ob.data.get(ATLAS_PROP) == atlas:
            kept = layout_from_uv(chunk, ob.data, back=back)
        todo.append((chunk, ob, _pick(texel_density, ob, float), back, kept))
    if not todo:
        yield progress("done", 1.0)
        return records, lines
    holders = {}   # page -> the objects whose mesh points into it (all of Blender's, not only ours)
    for other in bpy.data.objects:
        if other.type == "MESH" and page_of(other):
            holders.setdefault(page_of(other), set()).add(other.name)
    pages = {}     # page name -> [index into todo]
    for k, (chunk, ob, density, back, kept) in enumerate(todo):
        if kept is not None and kept.page:
            pages.setdefault(kept.page, []).append(k)
    # a page keeps its layout only when every object on it is baked again with a layout that still fits
    for page, ks in list(pages.items()):
        sizes = {tuple(todo[k][4].unwrap.size) for k in ks}
        if not holders.get(page, set()) <= {todo[k][1].name for k in ks} or len(sizes) != 1:
            del pages[page]
    kept_pages = set(pages)
    fresh = [k for k in range(len(todo)) if not any(k in ks for ks in pages.values())]

    # -- unwrap the rest: one xatlas run per page
    weight = np.array([max(len(todo[k][0].tris), 1) for k in range(len(todo))], np.float64)
    share = weight / weight.sum()
    layouts = {}
    t0 = time.perf_counter()
    for page, ks in pages.items():
        for k in ks:
            layouts[k] = todo[k][4]
    if fresh:
        yield progress(f"unwrapping {todo[fresh[0]][1].name}", 0.0)
        prepared, parts = {}, []
        base_density = max(todo[k][2] for k in fresh) if atlas == "shared" else None
        for n, k in enumerate(fresh):
            chunk, ob, density, back, _ = todo[k]
            prepared[k] = _prepare(chunk, ob.data, back)
            d0 = base_density if base_density else density
            lay = prepared[k]
            parts.append(unwrap.Part(lay.vertices, lay.sides.polygons, lay.sides.region, lay.sides.triangles,
                                     lay.sides.tri_polygon, scale=density / d0))
            yield progress(f"unwrapping {ob.name}", U * 0.1 * (n + 1) / len(fresh))
        if atlas == "shared":
            steps = unwrap.iter_pack(parts, base_density, padding, max_size, shared=True)
            packed = yield from _forward(steps, lambda _: progress(
                f"unwrapping {len(fresh)} objects into a shared atlas", U * 0.1))
        else:
            packed = []
            for n, k in enumerate(fresh):
                group = yield from _forward(
                    unwrap.iter_pack([parts[n]], todo[k][2], padding, max_size, shared=False),
                    lambda _: progress(f"unwrapping {todo[k][1].name}", U * (0.1 + 0.9 * n / len(fresh))))
                packed.append(([n], group[0][1]))
        if atlas == "shared":
            prefix = page_prefix or _scene_name(todo[fresh[0]][1])
            # pages that objects not unwrapped now still use stay as they are: new pages take other names
            moving = {todo[k][1].name for k in fresh}
            taken = kept_pages | {p for p, who in holders.items() if who - moving}
            new_names = _page_names(prefix, len(packed), taken)
        else:
            new_names = [imageio.safe_name(todo[fresh[group[0]]][1].name) for group, _ in packed]
        for name, (group, uws) in zip(new_names, packed):
            pages[name] = []
            for n, uw in zip(group, uws):
                k = fresh[n]
                # the texels are evaluated for the uvs the mesh will hold (float32), as a re-bake reads them
                uw.uv = uw.uv.astype(np.float32).astype(np.float64)
                prepared[k].unwrap, prepared[k].page = uw, name
                layouts[k] = prepared[k]
                pages[name].append(k)
    t_unwrap = time.perf_counter() - t0

    # -- texels, one page at a time
    baked, done = [], 0.0
    page_list = list(pages.items())
    for name, ks in page_list:
        ks = sorted(ks)
        page_share = share[ks].sum()
        uws = [layouts[k].unwrap for k in ks]
        whole, voff = unwrap.concatenate(uws)
        verts = np.concatenate([layouts[k].vertices for k in ks])
        tri_faces = np.concatenate([layouts[k].tri_faces for k in ks])
        tri_sides = np.concatenate([layouts[k].tri_sides for k in ks])
        t1 = time.perf_counter()
        label = todo[ks[0]][1].name if len(ks) == 1 else f"{name} ({len(ks)} objects)"
        steps = _core("lightmap").iter_bake(_page_result(result, [todo[k][0] for k in ks], content, face_emission),
                                            whole, verts, quantity=content, samples=samples,
                                            tri_faces=tri_faces, tri_sides=tri_sides)
        lm = yield from _forward(steps, lambda f: progress(f"texels {label}", U + E * (done + page_share * f)))
        done += page_share
        baked.append((name, ks, whole, verts, tri_faces, tri_sides, lm, time.perf_counter() - t1))
    # pages whose objects meet edge to edge (modular walls, floor tiles) get matching texels there
    across = (0, 0.0, 0.0)
    if stitch_across and len(baked) > 1:
        yield progress("seams", U + E)
        across = _core("lightmap").stitch_objects(
            [(lm, whole, verts, ts, tf) for _, _, whole, verts, tf, ts, lm, _ in baked])

    # -- write: the image, then each object's UV maps, image and preview
    for n, (name, ks, whole, verts, tri_faces, tri_sides, lm, t_eval) in enumerate(baked):
        filename = name + ".exr"
        at = U + E + S + (1 - U - E - S) * n / len(baked)
        yield progress(f"writing {filename}", at)
        t2 = time.perf_counter()
        obs = [todo[k][1] for k in ks]
        written = yield from _forward(
            iter_write_lightmap(lm, directory, obs[0].name, half=half, filename=filename,
                                objects=[ob.name for ob in obs], rgbm_range=rgbm_range),
            lambda _: progress(f"writing {filename}", at))
        path, png = written if rgbm_range else (written, None)
        for k, ob in zip(ks, obs):
            set_uv_maps(ob.data, layouts[k])
            ob.data[ATLAS_PROP] = atlas
        image = load_lightmap(path, name)
        for k, ob in zip(ks, obs):
            if preview:
                enable_preview(ob, image)
        texels_of = _texels_per_part(lm, whole, [len(layouts[k].unwrap.corner_start) - 1 for k in ks])
        for i, (k, ob) in enumerate(zip(ks, obs)):
            uw = layouts[k].unwrap
            records.append({"object": ob.name, "page": name, "path": path, "rgbm": png, "image": image.name,
                            "size": tuple(int(x) for x in uw.size), "charts": uw.chart_count,
                            "texel_density": uw.texel_density, "texels": int(texels_of[i]),
                            "unwrap_seconds": t_unwrap * share[k] if k in fresh else 0.0,
                            "eval_seconds": t_eval * share[k] / share[ks].sum(),
                            "write_seconds": time.perf_counter() - t2, "seam_jump": lm.stats.get("seam_jump_after")})
            lines.extend(f"'{ob.name}': {w}" for w in uw.warnings)
    order = {ob.name: n for n, (_, ob, *_r) in enumerate(todo)}
    records.sort(key=lambda r: order[r["object"]])       # the targets' order (in place: Progress holds it)
    # images of pages no object points into any more (a bake that needs fewer pages than the last)
    held = {page_of(ob) for ob in bpy.data.objects if ob.type == "MESH"}
    for page in set(holders) - held:
        im = page_image(page)
        if im is not None:
            bpy.data.images.remove(im)
    if across[0]:
        lines.append(f"Lightmap seams between images: {across[0]} samples, largest jump {across[1]:.3g} -> {across[2]:.3g}")
    if records:
        sizes = ", ".join(f"{W} x {H}" for W, H in (lm.image.shape[1::-1] for *_, lm, _ in baked))
        lines.append(f"Wrote {len(baked)} lightmap image{'s' if len(baked) != 1 else ''} ({content}) "
                     f"for {len(records)} objects to {directory}: {sizes}")
    yield progress("done", 1.0)
    return records, lines


def _page_result(result, chunks, content, face_emission):
    """What a page's texels are evaluated from: the Result, or where the page holds textured objects
    and the texels hold radiance, the Result that shows their textures."""
    textured = [c for c in chunks if c.albedo is not None]
    if content != "radiance" or face_emission is None or not textured:
        return result
    return albedo.TexturedRadiance(result, textured, face_emission)


def _texels_per_part(lm, whole, polygon_counts):
    """Covered texels of each object on a page (its charts are those of its polygons)."""
    part_of_poly = np.repeat(np.arange(len(polygon_counts)), polygon_counts)
    part_of_chart = np.full(max(int(whole.chart.max(initial=-1)) + 1, 1), -1, np.int64)
    ok = whole.chart >= 0
    part_of_chart[whole.chart[ok]] = part_of_poly[ok]
    c = lm.chart[lm.covered]
    c = part_of_chart[c[c >= 0]]
    return np.bincount(c[c >= 0], minlength=len(polygon_counts))


def _forward(steps, make):
    """Generator: pass a sub-generator's yields on as make(value) and return its value."""
    while True:
        try:
            value = next(steps)
        except StopIteration as stop:
            return stop.value
        yield make(value)


def _scene_name(ob):
    scenes = getattr(ob, "users_scene", ())
    return scenes[0].name if scenes else "Scene"


def clear_lightmaps(objects):
    """Remove what this add-on made for lightmaps on `objects`: previews, its UV maps and the
    tagged images (a page shared with objects not cleared stays). Returns the names of the objects
    cleared."""
    done, pages = [], set()
    objects = [ob for ob in objects if ob.type == "MESH"]
    for ob in objects:
        hit = disable_preview(ob)
        mesh = ob.data
        state = _uv_state(mesh)
        if page_of(ob):
            pages.add(page_of(ob))
        # only UV maps this add-on wrote (set_uv_maps marks the mesh): a user's own map of that name stays
        for name in (OUR_UV_MAPS if SIZE_PROP in mesh else ()):
            layer = mesh.uv_layers.get(name)
            if layer is not None:
                mesh.uv_layers.remove(layer)
                hit = True
        _restore_uv_state(mesh, state)
        for prop in (SIZE_PROP, DARK_BACK_PROP, PAGE_PROP, ATLAS_PROP):
            if prop in mesh:
                del mesh[prop]
        for im in [im for im in bpy.data.images if im.get(IMAGE_TAG) == ob.name]:   # before pages
            bpy.data.images.remove(im)
            hit = True
        if hit:
            done.append(ob.name)
    still = {page_of(ob) for ob in bpy.data.objects if ob.type == "MESH"}
    for page in pages - still:
        im = page_image(page)
        if im is not None:
            bpy.data.images.remove(im)
    return done

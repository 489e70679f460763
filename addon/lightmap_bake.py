"""Lightmaps on the Blender side: the `RadiosityUV` map, the EXR loaded as a linear image, and an
optional, reversible preview material that shows the lightmap as emission.

The unwrap, texel evaluation and files are radiosity_core's (unwrap, lightmap, imageio); this module
only reads meshes and writes UV maps, images and preview materials. What it creates is tagged with
custom properties so that re-baking replaces only its own data:
  - UV maps `RadiosityUV` (front) and `RadiosityUV.back` (back sides of two-sided meshes); the mesh's
    other UV maps, the active one and the one used for rendering are left as they were;
  - images tagged image["radiosity_lightmap"] = object name;
  - preview materials tagged material["radiosity_preview"] = 1, assigned to the object's slots with
    object-level links; what the slots held before is stored on the object and restored by
    disable_preview. The user's materials and node trees are never edited.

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

from . import rc
from .extract import foreach, sharp_edges

UV_NAME = "RadiosityUV"
UV_BACK_NAME = "RadiosityUV.back"
IMAGE_TAG = "radiosity_lightmap"
PREVIEW_TAG = "radiosity_preview"
PREVIEW_STATE = "radiosity_preview_state"
SIZE_PROP = "radiosity_lightmap_size"   # on the mesh: (width, height, padding) RadiosityUV was packed for
DARK_BACK_PROP = "radiosity_lightmap_dark_back"   # on the mesh: two-sided, back left out (no light)
CONTENTS = ("radiance", "irradiance", "indirect")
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
    dark_back: bool = False   # two-sided, but its back receives no light: no back charts, black


def _mesh_topology(mesh):
    seam = foreach(mesh.edges, "use_seam", bool)
    return (foreach(mesh.polygons, "loop_start"), foreach(mesh.polygons, "loop_total"),
            foreach(mesh.loops, "vertex_index"), foreach(mesh.polygons, "material_index"),
            foreach(mesh.edges, "vertices", width=2), sharp_edges(mesh) | seam)


def unwrap_chunk(chunk, mesh, texel_density, padding=4, max_size=4096, back=None):
    """Unwrap one extracted object (an extract.Chunk of a writable mesh with the base mesh's
    topology) into a Layout. Charts never cross sharp edges, UV seams or material boundaries; the
    back sides of a two-sided mesh get charts of their own in the same atlas (back=False leaves
    them out: a back that no light reaches needs no texels)."""
    return _core("lightmap").run(iter_unwrap_chunk(chunk, mesh, texel_density, padding, max_size, back))


def iter_unwrap_chunk(chunk, mesh, texel_density, padding=4, max_size=4096, back=None):
    """unwrap_chunk as a generator: yields None while xatlas works, returns the Layout."""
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
    verts = np.asarray(chunk.world, np.float64)
    uw = yield from unwrap.iter_unwrap(verts, sides.polygons, sides.region, texel_density=texel_density, padding=padding,
                                       max_size=max_size, triangles=sides.triangles, tri_polygon=sides.tri_polygon)
    T = len(chunk.tris)
    tri_faces = chunk.faces.start + sides.tri_source
    tri_sides = np.where(np.arange(len(sides.tri_source)) < T, 1, -1)
    return Layout(object_name=chunk.object_name, unwrap=uw, sides=sides, vertices=verts,
                  n_corners=L, tri_faces=np.asarray(tri_faces, np.int64), tri_sides=tri_sides,
                  two_sided=two, dark_back=bool(chunk.two_sided and not two))


def layout_from_uv(chunk, mesh):
    """The Layout of an earlier bake, from the mesh's RadiosityUV (and .back) maps and the image size
    they were packed for, or None when they are missing or no longer fit the mesh (re-bake without
    a new unwrap: the user's edits to RadiosityUV are kept)."""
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
                  dark_back=bool(chunk.two_sided and not two))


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


def write_lightmap(lm, directory, object_name, half=True):
    """Write `<object>_radiosity.exr` (a safe name) into `directory`; returns the path."""
    _ensure_oiio()
    imageio = _core("imageio")
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, imageio.lightmap_filename(object_name))
    imageio.write_exr(path, lm.image, half=half, metadata={"radiosity:object": object_name,
                                                          "radiosity:content": lm.quantity})
    return path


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


def set_uv_maps(mesh, layout):
    """Create or replace `RadiosityUV` (and `RadiosityUV.back` for two-sided meshes) from a Layout,
    leaving the other UV maps, the active one and the render one as they were. A mesh without UV
    maps gets RadiosityUV as its only (hence active) map."""
    uw, sides, L = layout.unwrap, layout.sides, layout.n_corners
    if len(mesh.loops) != L:
        raise rc.RadiosityError(f"mesh '{mesh.name}' has {len(mesh.loops)} corners, the layout {L}")
    state = _uv_state(mesh)
    _write_uv(mesh, UV_NAME, uw.uv[:L])
    if layout.two_sided:
        back = np.zeros((L, 2))
        back[sides.corner_source[L:]] = uw.uv[L:]
        _write_uv(mesh, UV_BACK_NAME, back)
    elif mesh.uv_layers.get(UV_BACK_NAME) is not None:
        mesh.uv_layers.remove(mesh.uv_layers[UV_BACK_NAME])
    _restore_uv_state(mesh, state)
    mesh[SIZE_PROP] = [int(uw.size[0]), int(uw.size[1]), int(uw.padding)]
    mesh[DARK_BACK_PROP] = int(layout.dark_back)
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


def lightmap_image(object_name):
    """The image this add-on loaded as `object_name`'s lightmap, or None."""
    return next((im for im in bpy.data.images if im.get(IMAGE_TAG) == object_name), None)


def load_lightmap(path, object_name):
    """Load (or reload) the EXR at `path` as a Blender image named after its file, tagged with the
    object it belongs to. Reuses only an image this add-on loaded before for the same object."""
    path = os.path.abspath(path)
    stem = os.path.splitext(os.path.basename(path))[0]
    image = lightmap_image(object_name)
    if image is not None:
        image.filepath = path
        image.reload()
    else:
        image = bpy.data.images.load(path, check_existing=False)
        image.name = stem
        image[IMAGE_TAG] = object_name
    set_linear(image)
    image.alpha_mode = "NONE"
    image.use_fake_user = True   # no material uses it (unless previewed): kept when the .blend is saved
    return image


# -- preview --------------------------------------------------------------------------------------
def _preview_material(base, image, two_sided, object_name, dark_back=False):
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
    if two_sided or dark_back:
        if two_sided:
            back = lookup(UV_BACK_NAME, 100)
        else:
            black = nt.nodes.new("ShaderNodeRGB")
            black.outputs[0].default_value = (0.0, 0.0, 0.0, 1.0)
            black.location = (-450, 100)
            back = black.outputs[0]
        geo = nt.nodes.new("ShaderNodeNewGeometry")
        geo.location = (-450, 650)
        mix = nt.nodes.new("ShaderNodeMix")
        mix.data_type = "RGBA"
        mix.location = (-200, 400)
        nt.links.new(geo.outputs["Backfacing"], mix.inputs["Factor"])
        a, b = [i for i in mix.inputs if i.type == "RGBA"][:2]
        nt.links.new(colour, a)
        nt.links.new(back, b)
        colour = next(o for o in mix.outputs if o.type == "RGBA")
    em = nt.nodes.new("ShaderNodeEmission")
    em.location = (0, 400)
    em.inputs["Strength"].default_value = 1.0
    nt.links.new(colour, em.inputs["Color"])
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])
    out.location = (250, 400)
    out.is_active_output = True
    return mat


def enable_preview(ob, image):
    """Show the lightmap on `ob` as emission (viewport and renders): each material slot gets a copy
    of its material whose output is the lightmap on RadiosityUV, linked to the object (so other
    objects sharing the mesh are not affected). The user's materials are untouched; what the slots
    held is stored on the object for disable_preview. Calling it again refreshes the preview."""
    if ob.get(PREVIEW_STATE) is not None:
        disable_preview(ob)
    mesh = ob.data
    two_sided = mesh.uv_layers.get(UV_BACK_NAME) is not None
    dark_back = bool(mesh.get(DARK_BACK_PROP))
    added = len(ob.material_slots) == 0
    if added:
        mesh.materials.append(None)
    state = []
    for slot in ob.material_slots:
        state.append({"link": slot.link,
                      "object_material": slot.material.name if slot.link == "OBJECT" and slot.material else ""})
        base = slot.material
        mat = _preview_material(base, image, two_sided, ob.name, dark_back)
        slot.link = "OBJECT"
        slot.material = mat
    ob[PREVIEW_STATE] = {"slots": state, "added_slot": int(added)}
    return len(state)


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


def iter_bake_objects(result, targets, directory, *, texel_density=32.0, padding=4, max_size=4096,
                      content="radiance", half=True, preview=False, samples=3, stitch_across=True,
                      unwrap_again=False, rgbm_range=None, skip_dark_backs=True):
    """Lightmaps for writeback.Writer.targets [(chunk, object)] after a solve, as a generator that
    yields a Progress between steps of at most a few tenths of a second (xatlas runs in a child
    process meanwhile; texels are evaluated in chunks) and returns (records, report lines):

        steps = iter_bake_objects(result, targets, directory, texel_density=32)
        for p in steps:              # p.phase, p.fraction; stop early with steps.close()
            ...
        records, lines = p.records, p.lines

    Each object is unwrapped, its texels evaluated, `<object>_radiosity.exr` written into
    `directory`, `RadiosityUV` set and the image loaded (and the preview shown if asked). Nothing
    is written before every object's texels are known (then objects are written one by one: a
    caller that stops during writing keeps the objects in `records`). Edges where two objects meet
    are stitched across their images (stitch_across). A mesh that already has RadiosityUV from an
    earlier bake keeps it (the density then comes from that layout) unless unwrap_again.
    `texel_density` is one number for all objects or a function object -> density (per-object
    overrides). With rgbm_range, an 8-bit RGBM PNG (<object>_radiosity.png, decode
    (rgb * a)^2 * range) is written next to each EXR. Two-sided meshes whose back no light reaches
    (the outside of a closed room) get no back charts (skip_dark_backs): their back faces are black
    in the preview. A record is a dict with object, path, image, size, charts, texel_density,
    texels, seconds per stage and seam_jump."""
    import time
    records, lines, baked = [], [], []
    todo = [(chunk, ob) for chunk, ob in targets]
    # the phase's share of the whole: unwrapping, texels, seams and writing, by triangles
    weight = np.array([max(len(chunk.tris), 1) for chunk, _ in todo], np.float64)
    share = weight / max(weight.sum(), 1.0)
    U, E, S = 0.3, 0.6, 0.05         # unwrap, evaluate, seams; writing is the rest
    done = 0.0

    def progress(phase, f):
        return Progress(phase, float(min(max(f, 0.0), 1.0)), records, lines)

    for k, (chunk, ob) in enumerate(todo):
        if not chunk.same_topology or len(chunk.faces) == 0:
            lines.append(f"'{ob.name}': modifiers change its topology, no lightmap (apply them to bake one)")
            continue
        base = (U + E) * done
        yield progress(f"unwrapping {ob.name}", base)
        t0 = time.perf_counter()
        layout = None if unwrap_again else layout_from_uv(chunk, ob.data)
        density = float(texel_density(ob) if callable(texel_density) else texel_density)
        if layout is None:
            steps = iter_unwrap_chunk(chunk, ob.data, density, padding=padding, max_size=max_size,
                                      back=_back_is_lit(result, chunk, content) if skip_dark_backs else None)
            while True:
                try:
                    next(steps)
                except StopIteration as stop:
                    layout = stop.value
                    break
                yield progress(f"unwrapping {ob.name}", base)
        done += share[k]
        t1 = time.perf_counter()
        steps = iter_bake_chunk(result, layout, content, samples=samples)
        while True:
            try:
                f = next(steps)
            except StopIteration as stop:
                lm = stop.value
                break
            yield progress(f"texels {ob.name}", base + (U + E * f) * share[k])
        baked.append((ob, layout, lm, t1 - t0, time.perf_counter() - t1, density))
    # objects that meet edge to edge (modular walls, floor tiles) get matching texels along the edge
    across = (0, 0.0, 0.0)
    if stitch_across and len(baked) > 1:
        yield progress("seams", U + E)
        across = _core("lightmap").stitch_objects(
            [(lm, layout.unwrap, layout.vertices, layout.tri_sides, layout.tri_faces) for _, layout, lm, *_ in baked])
    for n, (ob, layout, lm, t_unwrap, t_eval, layout_density) in enumerate(baked):
        yield progress(f"writing {_core('imageio').lightmap_filename(ob.name)}", U + E + S + (1 - U - E - S) * n / len(baked))
        t2 = time.perf_counter()
        path = write_lightmap(lm, directory, ob.name, half=half)
        png = None
        if rgbm_range:                       # (write_lightmap made OpenImageIO importable)
            png = os.path.splitext(path)[0] + ".png"
            _core("imageio").write_rgbm_png(png, lm.image, float(rgbm_range))
        set_uv_maps(ob.data, layout)
        image = load_lightmap(path, ob.name)
        if preview:
            enable_preview(ob, image)
        uw = layout.unwrap
        rec = {"object": ob.name, "path": path, "rgbm": png, "image": image.name, "size": tuple(uw.size),
               "charts": uw.chart_count, "texel_density": uw.texel_density, "texels": lm.stats["texels"],
               "unwrap_seconds": t_unwrap, "eval_seconds": t_eval, "write_seconds": time.perf_counter() - t2,
               "seam_jump": lm.stats.get("seam_jump_after")}
        records.append(rec)
        if uw.texel_density == uw.texel_density and uw.texel_density < layout_density * 0.999:
            lines.append(f"'{ob.name}': lightmap capped at {max_size} px, {uw.texel_density:.3g} texels per unit")
        lines.extend(f"'{ob.name}': {w}" for w in uw.warnings)
    if across[0]:
        lines.append(f"Lightmap seams between objects: {across[0]} samples, largest jump {across[1]:.3g} -> {across[2]:.3g}")
    if records:
        lines.append(f"Wrote {len(records)} lightmaps ({content}) to {directory}")
    yield progress("done", 1.0)
    return records, lines


def clear_lightmaps(objects):
    """Remove what this add-on made for lightmaps on `objects`: previews, RadiosityUV maps and the
    tagged images. Returns the names of the objects cleared."""
    done = []
    for ob in objects:
        if ob.type != "MESH":
            continue
        hit = disable_preview(ob)
        mesh = ob.data
        state = _uv_state(mesh)
        # only UV maps this add-on wrote (set_uv_maps marks the mesh): a user's own map of that name stays
        for name in ((UV_NAME, UV_BACK_NAME) if SIZE_PROP in mesh else ()):
            layer = mesh.uv_layers.get(name)
            if layer is not None:
                mesh.uv_layers.remove(layer)
                hit = True
        _restore_uv_state(mesh, state)
        for prop in (SIZE_PROP, DARK_BACK_PROP):
            if prop in mesh:
                del mesh[prop]
        for im in [im for im in bpy.data.images if im.get(IMAGE_TAG) == ob.name]:
            bpy.data.images.remove(im)
            hit = True
        if hit:
            done.append(ob.name)
    return done

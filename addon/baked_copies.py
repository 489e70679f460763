"""Baked copies: mesh objects that stand in for objects whose own data cannot hold a result.

Text, curves, surfaces, metaballs, collection and geometry-node instances, and meshes whose
modifiers change the topology (Array, Mirror, Subdivision) render an evaluated geometry that no
mesh of theirs holds. A bake gives each of them a copy: a plain mesh object made from that
geometry, named after what it stands for ('Sign (baked)', 'Chair.0 (baked)' for the first instance
of 'Chair'), in the collection 'Radiosity Baked'. The copy carries the results (the `Radiosity`
attribute, its own `RadiosityUV` unwrap and lightmap: overlapping copies of an Array do not share
texels) and takes the original's place: the bake hides the original in renders and the viewport and
stores what it had on it (HIDDEN_BY_BAKE), an instancer for all its instances at once. Clear (and
the next bake) removes the copies and gives the originals their visibility back exactly.

Copies are tagged (COPY_TAG on the object and its mesh); only tagged data is ever removed, and a
copy's name never replaces a user's object (Blender numbers a taken name).

A copy does not follow later edits of its original. The tag holds a signature of what the
original's geometry is made from (its data, modifiers, transform and, for an instancer, what it
instances: signature()); stale() names the originals whose signature has changed since, and the
panel says so. It reads the inputs, not the evaluated geometry, because the bake hides the
original from the viewport and Blender no longer evaluates it.
"""
import hashlib

import bpy
import numpy as np
from mathutils import Matrix

from .visibility import HIDDEN_BY_BAKE

COPY_TAG = "radiosity_baked_copy"          # on a copy and its mesh: {"source", "instancer"}
COLLECTION_TAG = "radiosity_baked_collection"
COLLECTION_NAME = "Radiosity Baked"
# the add-on's own data a copied mesh may carry from an earlier bake of its original
_OWN_UV = ("RadiosityUV", "RadiosityUV.back")
_OWN_ATTRIBUTES = ("Radiosity", "RadiosityBack")
# what a render does with the original that the copy must do too
_RENDER_FLAGS = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
                 "visible_volume_scatter", "visible_shadow", "is_shadow_catcher", "display_type")


def copies(scene):
    """The baked copies in `scene`."""
    return [ob for ob in scene.objects if ob.get(COPY_TAG) is not None]


def create(scene, extraction):
    """Make the copies `extraction` asks for (chunks with copy set), hide what they stand for, and
    point the chunks at them (so the write-back and the lightmaps treat them as any mesh). An
    earlier bake's copies are removed first. Adds one line to the extraction's plan; returns the
    names of the copies made."""
    remove(scene)
    chunks = [c for c in extraction.chunks if c.copy and c.copy_mesh is not None]
    if not chunks:
        return []
    collection = _collection(scene)
    made, stands_for = [], []
    for c in chunks:
        mesh, c.copy_mesh = c.copy_mesh, None
        _strip_own_data(mesh)
        mesh[COPY_TAG] = {"source": c.source, "instancer": c.instancer}
        ob = bpy.data.objects.new(c.copy_name, mesh)
        collection.objects.link(ob)
        ob.matrix_world = Matrix(c.matrix.tolist())
        original = bpy.data.objects.get(c.instancer or c.source)
        ob[COPY_TAG] = {"source": c.source, "instancer": c.instancer,
                        "signature": signature(original) if original is not None else ""}
        _copy_settings(bpy.data.objects.get(c.source), ob)
        if original is not None:
            _hide(original)
        c.object_name, c.same_topology, c.instance = ob.name, True, False
        made.append(ob.name)
        stands_for.append(f"'{c.source}'" + (f" (in '{c.instancer}')" if c.instancer else "") + f" as '{ob.name}'")
    index = {}
    for instancer, light, matrix in extraction.stand_in_lights:
        src = bpy.data.objects.get(light)
        if src is None:
            continue
        k = index[light] = index.get(light, -1) + 1
        ob = bpy.data.objects.new(f"{light}.{k} (baked)", src.data)   # the user's light data, shared
        collection.objects.link(ob)
        ob.matrix_world = Matrix(matrix.tolist())
        ob[COPY_TAG] = {"source": light, "instancer": instancer}
        made.append(ob.name)
    for name in extraction.replaced:
        original = bpy.data.objects.get(name)
        if original is not None:
            _hide(original)
    shown = ", ".join(stands_for[:6]) + (f" and {len(stands_for) - 6} more" if len(stands_for) > 6 else "")
    extraction.lines.append(f"Baked copies in '{collection.name}' stand in for what cannot hold a result of its "
                            f"own (text, curves, instances, modifiers that change the topology): {shown}; "
                            "Clear removes them and shows the originals again")
    return made


def stale(scene):
    """The originals (their names, in order) whose baked copies no longer match them: edited (or
    deleted) since the bake. A copy made before signatures were stored is not judged."""
    out, now = [], {}     # an instancer's signature once, however many copies it has
    for ob in copies(scene):
        tag = ob.get(COPY_TAG)
        if not isinstance(ob.data, bpy.types.Mesh) or not tag.get("signature"):
            continue
        name = tag.get("instancer") or tag.get("source")
        if name not in now:
            original = bpy.data.objects.get(name)
            now[name] = signature(original) if original is not None else None
        if name not in out and now[name] != tag["signature"]:
            out.append(name)
    return out


# what an object's geometry is made from: its data, modifiers, transform, and what it instances.
# Properties of every ID (users, tags...) and of a modifier's panel say nothing about the geometry.
_ID_PROPS = None
_UI_PROPS = {"rna_type", "name", "is_active", "show_expanded", "show_in_editmode", "show_on_cage",
             "is_override_data", "execution_time", "persistent_uid", "use_pin_to_last", "show_viewport"}


def signature(ob):
    """A hex digest of what `ob`'s evaluated geometry is made from (see the module's docstring)."""
    h = hashlib.sha1()
    _add_object(ob, h, depth=0)
    return h.hexdigest()


def _add_object(ob, h, depth):
    h.update(repr((ob.name, ob.type, _matrix(ob.matrix_basis), ob.parent.name if ob.parent else "",
                   _matrix(ob.matrix_parent_inverse))).encode())
    if ob.parent is not None and depth < 4:
        _add_object(ob.parent, h, depth + 1)
    for m in getattr(ob, "modifiers", ()):
        h.update(repr((m.type, _rna(m, _UI_PROPS), _inputs(m))).encode())
    if ob.data is not None:
        _add_data(ob.data, h)
    collection = ob.instance_collection if ob.instance_type == "COLLECTION" else None
    if collection is not None and depth < 4:
        h.update(repr((collection.name, tuple(collection.instance_offset))).encode())
        for child in sorted(collection.all_objects, key=lambda o: o.name):
            _add_object(child, h, depth + 1)


def _add_data(data, h):
    global _ID_PROPS
    if _ID_PROPS is None:
        _ID_PROPS = set(bpy.types.ID.bl_rna.properties.keys())
    h.update(repr((type(data).__name__, data.name)).encode())
    if isinstance(data, bpy.types.Mesh):
        for items, prop, width, dtype in ((data.vertices, "co", 3, np.float32),
                                          (data.polygons, "loop_total", 1, np.int32),
                                          (data.loops, "vertex_index", 1, np.int32)):
            a = np.empty(len(items) * width, dtype)
            items.foreach_get(prop, a)
            h.update(a.tobytes())
        return
    h.update(repr(_rna(data, _ID_PROPS)).encode())
    if isinstance(data, bpy.types.TextCurve):
        h.update(repr((data.body, data.font.name if data.font else "")).encode())
    for spline in getattr(data, "splines", ()):
        h.update(repr(_rna(spline, {"rna_type", "select", "hide"})).encode())
        for points in (spline.points, spline.bezier_points):
            for p in points:
                h.update(repr(_rna(p, {"rna_type", "select", "select_control_point", "select_left_handle",
                                       "select_right_handle", "hide"})).encode())
    for element in getattr(data, "elements", ()):   # metaballs
        h.update(repr(_rna(element, {"rna_type", "select", "hide"})).encode())


def _inputs(modifier):
    """A geometry-nodes modifier's input values (ID properties; other modifiers have none)."""
    try:
        keys = modifier.keys()
    except TypeError:
        return {}
    return {k: _plain(modifier[k]) for k in keys}


def _rna(struct, skip):
    """(identifier, value) of a struct's plain properties, pointers by the name they point to."""
    out = []
    for prop in struct.bl_rna.properties:
        if prop.identifier in skip or prop.type == "COLLECTION":
            continue
        try:
            value = getattr(struct, prop.identifier)
        except (AttributeError, RuntimeError):
            continue
        if prop.type == "POINTER":
            value = getattr(value, "name", None) if isinstance(value, bpy.types.ID) else None
        out.append((prop.identifier, _plain(value)))
    return out


def _plain(value):
    if isinstance(value, (bool, int, float, str)) or value is None:
        return value
    if isinstance(value, (set, frozenset)):        # enum flags: in a stable order
        return tuple(sorted(value))
    try:
        return tuple(_plain(v) for v in value)
    except TypeError:
        return repr(type(value))


def _matrix(m):
    return tuple(tuple(round(x, 6) for x in row) for row in m)


def remove(scene):
    """Remove the baked copies of `scene` (their meshes and lightmap images) and give every object a
    bake hid its visibility back. Returns the names of the copies removed."""
    from . import lightmap_bake
    gone = []
    for ob in copies(scene):
        lightmap_bake.clear_lightmaps([ob])
        data, name = ob.data, ob.name
        bpy.data.objects.remove(ob)
        if isinstance(data, bpy.types.Mesh) and data.get(COPY_TAG) is not None and data.users == 0:
            bpy.data.meshes.remove(data)
        gone.append(name)
    for ob in scene.objects:
        _show(ob)
    for c in [c for c in scene.collection.children if c.get(COLLECTION_TAG) is not None]:
        if not c.all_objects and not c.children:
            bpy.data.collections.remove(c)
    return gone


def _collection(scene):
    for c in scene.collection.children:
        if c.get(COLLECTION_TAG) is not None:
            return c
    c = bpy.data.collections.new(COLLECTION_NAME)   # a user's collection of that name keeps it
    c[COLLECTION_TAG] = 1
    scene.collection.children.link(c)
    return c


def _hide(ob):
    if ob.get(HIDDEN_BY_BAKE) is None:
        ob[HIDDEN_BY_BAKE] = {"hide_render": bool(ob.hide_render), "hide_viewport": bool(ob.hide_viewport)}
    ob.hide_render = True
    ob.hide_viewport = True


def _show(ob):
    state = ob.get(HIDDEN_BY_BAKE)
    if state is None:
        return
    ob.hide_render = bool(state["hide_render"])
    ob.hide_viewport = bool(state["hide_viewport"])
    del ob[HIDDEN_BY_BAKE]


def _strip_own_data(mesh):
    """A copy gets its own results: none of an earlier bake's on its original comes along."""
    for name in _OWN_UV:
        layer = mesh.uv_layers.get(name)
        if layer is not None:
            mesh.uv_layers.remove(layer)
    for name in _OWN_ATTRIBUTES:
        attr = mesh.attributes.get(name)
        if attr is not None:
            mesh.attributes.remove(attr)
    for key in [k for k in mesh.keys() if k.startswith("radiosity")]:
        del mesh[key]


def _copy_settings(src, ob):
    """The original's render flags and Object > Radiosity settings (texel density, role...)."""
    if src is None:
        return
    for flag in _RENDER_FLAGS:
        if hasattr(src, flag):
            setattr(ob, flag, getattr(src, flag))
    mine, theirs = getattr(ob, "radiosity", None), getattr(src, "radiosity", None)
    if mine is None or theirs is None:
        return
    for prop in theirs.bl_rna.properties:
        if prop.identifier != "rna_type" and not prop.is_readonly:
            setattr(mine, prop.identifier, getattr(theirs, prop.identifier))

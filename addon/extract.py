"""The evaluated Blender scene -> a radiosity_core Scene, plus the map from core faces back to objects.

Reads the evaluated depsgraph (modifiers applied, world transforms, collection and geometry-node
instances) with what a render shows (visibility.render_view: also objects hidden only in the
viewport), converts materials, lights and the world to the core's radiometric units
(docs/conventions.md) and decides per mesh whether it is one- or two-sided.

An object whose own data cannot hold the result (text, curves, instances, meshes whose modifiers
change the topology) gets a baked copy (baked_copies): the extraction makes the copy's mesh from the
evaluated geometry (Chunk.copy_mesh, a new datablock no object uses yet); otherwise nothing here
writes to Blender data (the visibility it changes while reading is set back).
"""
from dataclasses import dataclass, field

import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from . import albedo, rc, visibility

MAX_REFLECTANCE = 0.999  # the core needs rho < 1 (convergence); Cycles happily renders 1
DEFAULT_REFLECTANCE = (0.8, 0.8, 0.8)  # Cycles' surface without a material
DISC_SEGMENTS = 32
GEOMETRY_TYPES = {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES"}


class BakeError(Exception):
    """A bake cannot run; the message is one line a user can act on."""


@dataclass
class Chunk:
    """One add_mesh call: the evaluated geometry of one object (or one instance, or one area light)."""
    name: str                      # object (or light) name, for reports
    world: np.ndarray              # (L,3) world position of each evaluated corner
    tris: np.ndarray               # (T,3) evaluated corner indices of the kept triangles (CCW front)
    tri_poly: np.ndarray           # (T,) evaluated polygon of each kept triangle
    tri_material: np.ndarray       # (T,) core material id
    corner_group: np.ndarray       # (L,) smoothing group of each corner (equal = same core vertex)
    loop_tri: np.ndarray           # (L,) a kept triangle holding each corner, -1 if none
    writable: bool = False         # gets the Radiosity attribute
    object_name: str = ""          # original object whose mesh data is written
    same_topology: bool = True     # evaluated corners are the base mesh's corners
    matrix: np.ndarray = None      # (4,4) world matrix, for sampling base corners
    closed: bool = False
    outward: bool = False
    two_sided: bool = True
    instance: bool = False
    role: str = "NORMAL"           # object.radiosity.role
    is_light: bool = False         # an area light's emitting surface
    see_through: bool = False      # every material lets light through (glass, cut-outs)
    faces: range = range(0)        # core face ids, after add_mesh
    # a baked copy stands in for the object (its own data cannot hold the result); baked_copies
    # makes it from copy_mesh and then points object_name at it
    copy: bool = False
    copy_mesh: object = None       # bpy Mesh of the evaluated geometry, corners in this chunk's order
    copy_name: str = ""            # 'Sign (baked)', 'Chair.0 (baked)'
    source: str = ""               # the object it stands for
    instancer: str = ""            # the object whose instance it is ('' for the object itself)
    wants_result: bool = False     # rendered, seen by the camera, not shadow-only, selected (if asked)
    own_data: bool = False         # its own mesh can hold the result (a mesh, corners as evaluated)
    albedo: object = None          # albedo.Albedo of its textured triangles (reflectance at any point)


@dataclass
class Extraction:
    scene: object                  # rc.Scene
    chunks: list
    face_reflectance: np.ndarray   # (F,3) per core face, as given to the core
    face_emission: np.ndarray      # (F,3)
    lines: list = field(default_factory=list)     # the plan, for the report
    warnings: list = field(default_factory=list)
    counts: dict = field(default_factory=dict)
    replaced: list = field(default_factory=list)          # instancers whose instances all get baked copies
    stand_in_lights: list = field(default_factory=list)   # (instancer, light object, (4,4) matrix) they show

    def face_source(self, face):
        """(object name, evaluated polygon index) of core face `face`; area lights give polygon -1."""
        for c in self.chunks:
            if face in c.faces:
                return c.object_name, (-1 if c.is_light else int(c.tri_poly[face - c.faces.start]))
        raise IndexError(f"core face {face} does not exist")


# --------------------------------------------------------------------------------------- materials

def see_through(base, transmission, alpha):
    """A Principled BSDF as a thin filter: (diffuse reflectance, transmittance) per band. Alpha
    below 1 is a cut-out (Cycles mixes in a transparent BSDF: 1 - alpha passes untinted); of the
    rest, the transmission weight passes tinted by the base colour (glass), the remainder reflects
    diffusely. Reflectance + transmittance never exceeds 1."""
    # the reflected part is not clipped above 1 here: the caller clamps it with a warning
    base = np.maximum(np.asarray(base, float), 0.0)
    w, a = min(max(transmission, 0.0), 1.0), min(max(alpha, 0.0), 1.0)
    return a * (1 - w) * base, (1 - a) + a * w * np.minimum(base, 1.0)


_srgb_to_linear = albedo.srgb_to_linear


class _Materials:
    """Blender materials -> core materials, cached per (material, role)."""

    def __init__(self, core_scene, warn):
        self.core = core_scene
        self.warn = warn
        self.cache = {}
        self.params = {}           # core id -> (reflectance, emission)
        self.image_cache = {}
        self.ignored_lobes = set()  # materials whose metallic lobe we ignored
        self.see_through = {}       # core id -> transmittance, for materials that let light through
        self.principled = False
        self.clamped = set()
        self.textures = {}          # core id -> albedo expression of a textured reflectance
        self.trans = {}             # core id -> transmittance (a textured reflectance stays below 1 - it)
        self.texture_names = {}     # core id -> (material name, image names), for the report

    def get(self, mat, shadow_only):
        key = (mat.original.name_full if mat is not None else None, shadow_only)
        if key not in self.cache:
            refl, emis, trans = self._read(mat)
            name = mat.name if mat is not None else "(no material)"
            texture = refl if albedo.textured(refl) and not shadow_only else None
            refl = albedo.mean(refl)
            trans = np.clip(np.nan_to_num(np.asarray(trans, float)[:3], nan=0.0), 0.0, 1.0)
            refl = np.nan_to_num(np.asarray(refl, float)[:3], nan=0.0)
            if trans.max() > 0:    # what passes cannot also reflect
                refl = np.minimum(refl, 1.0 - trans)
            emis = np.maximum(np.nan_to_num(np.asarray(emis, float)[:3], nan=0.0, posinf=0.0), 0.0)
            if refl.max() > MAX_REFLECTANCE and name not in self.clamped:
                self.clamped.add(name)
                self.warn(f"Material '{name}': reflectance {refl.max():.3f} clamped to {MAX_REFLECTANCE} "
                          "(radiosity needs it below 1)")
            refl = np.clip(refl, 0.0, MAX_REFLECTANCE)
            if shadow_only:
                refl = np.zeros(3)  # casts shadows, reflects (and so receives) nothing
            mid = self.core.add_material(reflectance=tuple(refl), emission=tuple(emis), transmittance=tuple(trans))
            self.cache[key] = mid
            self.params[mid] = (refl, emis)
            if trans.max() > 0:
                self.see_through[mid] = (name, trans)
            if texture is not None:
                self.textures[mid] = texture
                self.trans[mid] = trans
                self.texture_names[mid] = (name, sorted({im.name for im in texture.images()}))
        return self.cache[key]

    def finish(self, mid, rgb):
        """A textured material's reflectance at points, held to what the core accepts (as get())."""
        rgb = np.nan_to_num(np.asarray(rgb, float), nan=0.0, posinf=0.0, neginf=0.0)
        rgb = np.minimum(rgb, 1.0 - self.trans[mid])
        return np.clip(rgb, 0.0, MAX_REFLECTANCE)

    def _read(self, mat):
        """(reflectance, emission, transmittance) of a material."""
        if mat is None:
            return DEFAULT_REFLECTANCE, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        out = self._output(mat.node_tree)
        if out is None or not out.inputs["Surface"].is_linked:
            return tuple(mat.diffuse_color[:3]), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
        return self._shader(mat, out.inputs["Surface"].links[0].from_node, 0)

    @staticmethod
    def _output(tree):
        if tree is None:
            return None
        outs = [n for n in tree.nodes if n.type == "OUTPUT_MATERIAL" and n.target in {"ALL", "CYCLES"}]
        active = [n for n in outs if n.is_active_output]
        return (active or outs or [None])[0]

    def _shader(self, mat, node, depth):
        black = np.zeros(3)
        if node is None or depth > 16:
            return black, black, black
        t = node.type
        if t == "REROUTE":
            return self._linked_shader(mat, node.inputs[0], depth)
        if t == "BSDF_PRINCIPLED":
            self.principled = True
            if self._value(mat, node.inputs["Metallic"], quiet=True) > 0:
                self.ignored_lobes.add(mat.name)
            alpha = self._value(mat, node.inputs["Alpha"])
            base = self._color_expr(mat, node.inputs["Base Color"])
            weight = self._value(mat, node.inputs["Transmission Weight"])
            refl, trans = see_through(albedo.mean(base), weight, alpha)
            if albedo.textured(base):   # the reflected share of the base colour, where it lands
                refl = albedo.scaled(base, min(max(alpha, 0.0), 1.0) * (1 - min(max(weight, 0.0), 1.0)))
            emis = self._color(mat, node.inputs["Emission Color"]) * self._value(mat, node.inputs["Emission Strength"])
            return refl, emis * min(max(alpha, 0.0), 1.0), trans
        if t == "BSDF_DIFFUSE":
            return self._color_expr(mat, node.inputs["Color"]), black, black
        if t in {"BSDF_TRANSPARENT", "BSDF_GLASS"}:   # a cut-out's hole, clear glass: light passes, tinted
            return black, black, np.clip(self._color(mat, node.inputs["Color"]), 0.0, 1.0)
        if t == "EMISSION":
            return black, self._color(mat, node.inputs["Color"]) * self._value(mat, node.inputs["Strength"]), black
        if t == "MIX_SHADER":
            f = min(max(self._value(mat, node.inputs[0]), 0.0), 1.0)
            a = self._linked_shader(mat, node.inputs[1], depth)
            b = self._linked_shader(mat, node.inputs[2], depth)
            return (albedo.summed(albedo.scaled(a[0], 1 - f), albedo.scaled(b[0], f)),
                    *((1 - f) * x + f * y for x, y in zip(a[1:], b[1:])))
        if t == "ADD_SHADER":
            a = self._linked_shader(mat, node.inputs[0], depth)
            b = self._linked_shader(mat, node.inputs[1], depth)
            return (albedo.summed(a[0], b[0]), *(x + y for x, y in zip(a[1:], b[1:])))
        self.warn(f"Material '{mat.name}': shader '{node.name}' is not understood by radiosity; "
                  "using the material's viewport colour")
        return np.asarray(mat.diffuse_color[:3], float), black, black

    def _linked_shader(self, mat, socket, depth):
        if not socket.is_linked:
            return np.zeros(3), np.zeros(3), np.zeros(3)
        return self._shader(mat, socket.links[0].from_node, depth + 1)

    def _value(self, mat, socket, quiet=False):
        # A linked scalar (a texture driving strength) cannot be read: its default is the best guess.
        v = socket.default_value
        if socket.is_linked and not quiet:
            self.warn(f"Material '{mat.name}': '{socket.name}' is driven by a node radiosity cannot evaluate; "
                      "using the socket's own value")
        return float(v) if not hasattr(v, "__len__") else float(v[0])

    def _color(self, mat, socket):
        """A colour socket as one colour: a texture's average (emission, glass tint)."""
        e = self._color_expr(mat, socket)
        if albedo.textured(e):
            self.warn(f"Material '{mat.name}': the image on '{socket.name}' is averaged to one colour "
                      "(textures are sampled per face on the base colour only)")
        return np.asarray(albedo.mean(e), float)

    def _color_expr(self, mat, socket, depth=0):
        """A colour socket as an albedo expression (or a constant array): image textures, Mix nodes."""
        default = np.asarray(socket.default_value[:3], float)
        if not socket.is_linked or depth > 16:
            return default
        node = socket.links[0].from_node
        while node.type == "REROUTE" and node.inputs[0].is_linked:
            node = node.inputs[0].links[0].from_node
        t = node.type
        if t == "RGB":
            return np.asarray(node.outputs[0].default_value[:3], float)
        if t == "TEX_IMAGE":
            e = self._image_expr(mat, node)
            if e is not None:
                return e
            return default
        if t in {"MIX", "MIX_RGB"} and (t == "MIX_RGB" or node.data_type == "RGBA"):
            colours = [s for s in node.inputs if s.type == "RGBA" and s.enabled]
            fac = next(s for s in node.inputs if s.enabled and s.type == "VALUE")
            a, b = (self._color_expr(mat, c, depth + 1) for c in colours[:2])
            if node.blend_type not in albedo.Mix.BLENDS:
                self.warn(f"Material '{mat.name}': Mix node '{node.name}' blends by {node.blend_type.lower()}, which "
                          "radiosity does not evaluate; using its colour A")
                return a
            clamp = bool(getattr(node, "clamp_result", False) or getattr(node, "use_clamp", False))
            mix = albedo.Mix(node.blend_type, self._value(mat, fac), _expr(a), _expr(b), clamp)
            return mix if albedo.textured(mix) else mix.mean()
        if t == "TEX_CHECKER":
            avg = 0.5 * (self._color(mat, node.inputs["Color1"]) + self._color(mat, node.inputs["Color2"]))
            self.warn(f"Material '{mat.name}': procedural texture '{node.name}' is averaged "
                      "(radiosity reads image textures only)")
            return avg
        if t.startswith("TEX_"):
            self.warn(f"Material '{mat.name}': procedural texture '{node.name}' cannot be read; using "
                      f"'{socket.name}' as one average colour {_rgb(default)} (bake it to an image to see it)")
            return default
        self.warn(f"Material '{mat.name}': '{socket.name}' comes from node '{node.name}', which radiosity "
                  "cannot evaluate; using the socket's own colour")
        return default

    def _image_expr(self, mat, node):
        """An Image Texture node as an albedo expression, or None (warned) when it cannot be read."""
        image = node.image
        if image is None:
            return None
        pixels = self._image_pixels(image)
        if pixels is None:
            return None
        uv_map, mapping, placed = albedo.RENDER_UV, None, True
        vec = node.inputs["Vector"]
        link = vec.links[0] if vec.is_linked else None      # unlinked: the render UV map
        what = None
        if link is not None and link.from_node.type == "MAPPING":
            mapping = self._mapping(mat, link.from_node)
            inner = link.from_node.inputs["Vector"]
            what = link.from_node.name
            placed = mapping is not None and inner.is_linked
            link = inner.links[0] if inner.is_linked else None
        if placed and link is not None:
            src = link.from_node
            what = src.name
            if src.type == "UVMAP":
                uv_map = src.uv_map or albedo.RENDER_UV
            elif not (src.type == "TEX_COORD" and link.from_socket.name == "UV"):
                placed = False
        expr = albedo.Image(pixels, uv_map, node.interpolation, node.extension, mapping, name=image.name)
        if not placed:
            self.warn(f"Material '{mat.name}': image '{image.name}' is placed by '{what}', not by a UV map: "
                      "averaged to one colour")
            return albedo.Const(expr.mean())
        if node.projection != "FLAT":
            self.warn(f"Material '{mat.name}': image '{image.name}' uses {node.projection.lower()} projection: "
                      "averaged to one colour")
            return albedo.Const(expr.mean())
        return expr

    def _mapping(self, mat, node):
        """A Mapping node (Point or Texture) as a (3,3) affine map of (u, v, 1), or None (warned)."""
        from mathutils import Euler
        socks = {n: node.inputs[n] for n in ("Location", "Rotation", "Scale") if n in node.inputs}
        if node.vector_type not in {"POINT", "TEXTURE"} or any(s.is_linked for s in socks.values()):
            self.warn(f"Material '{mat.name}': Mapping node '{node.name}' is not a plain Point or Texture "
                      "mapping radiosity can follow")
            return None
        loc = np.array(socks["Location"].default_value[:3], float)
        rot = np.array(Euler(socks["Rotation"].default_value[:3], "XYZ").to_matrix(), float)
        a = rot @ np.diag(np.array(socks["Scale"].default_value[:3], float))
        m = np.eye(3)
        if node.vector_type == "POINT":         # out = R S v + L
            m[:2, :2], m[:2, 2] = a[:2, :2], loc[:2]
        else:                                   # the inverse: out = (R S)^-1 (v - L)
            inv = np.linalg.pinv(a)
            m[:2, :2], m[:2, 2] = inv[:2, :2], -(inv @ loc)[:2]
        return m

    def _image_pixels(self, image):
        """(H, W, 3) linear pixels of an image, cached; None (warned) when it cannot be read."""
        key = image.name_full
        if key not in self.image_cache:
            px = None
            try:
                w, h = image.size
                if w * h > 0:
                    flat = np.empty(w * h * image.channels, np.float32)
                    image.pixels.foreach_get(flat)
                    px = flat.reshape(h, w, image.channels)[..., :3].astype(float)
                    if image.channels < 3:
                        px = np.repeat(flat.reshape(h, w, image.channels)[..., :1], 3, axis=2).astype(float)
                    # Byte images hold display-encoded values; float images are already linear.
                    if not image.is_float and image.colorspace_settings.name.lower().startswith("srgb"):
                        px = _srgb_to_linear(px)
            except Exception:  # noqa: BLE001  (a missing file must degrade to the socket colour)
                px = None
            if px is None:
                self.warn(f"Image '{image.name}' could not be read; using the socket's colour")
            self.image_cache[key] = px
        return self.image_cache[key]


def _expr(e):
    return e if albedo.is_expression(e) else albedo.Const(e)


# --------------------------------------------------------------------------------------- geometry

def sharp_edges(mesh):
    """Per edge: marked sharp (the `sharp_edge` attribute, in both 4.2 and 5.0)."""
    sharp = np.zeros(len(mesh.edges), bool)
    attr = mesh.attributes.get("sharp_edge")
    if attr is not None and attr.domain == "EDGE" and attr.data_type == "BOOLEAN" and len(sharp):
        attr.data.foreach_get("value", sharp)
    return sharp


def foreach(collection, prop, dtype=np.int64, width=1):
    """`collection.foreach_get(prop)` as an (n,) or (n, width) numpy array."""
    out = np.empty(len(collection) * width, dtype)
    if len(out):
        collection.foreach_get(prop, out)
    return out.reshape(-1, width) if width > 1 else out


def _mesh_arrays(mesh):
    mesh.calc_loop_triangles()
    return dict(co=foreach(mesh.vertices, "co", np.float64, 3),
                corner_vert=foreach(mesh.loops, "vertex_index"), corner_edge=foreach(mesh.loops, "edge_index"),
                loop_start=foreach(mesh.polygons, "loop_start"), loop_total=foreach(mesh.polygons, "loop_total"),
                mat_index=foreach(mesh.polygons, "material_index"), edges=foreach(mesh.edges, "vertices", width=2),
                sharp=sharp_edges(mesh), tri_loops=foreach(mesh.loop_triangles, "loops", width=3),
                tri_poly=foreach(mesh.loop_triangles, "polygon_index"), uv=_uv_maps(mesh))


def _uv_maps(mesh):
    """{name: (L,2) UVs per corner} of the mesh's UV maps, and the render map under albedo.RENDER_UV."""
    out = {}
    for layer in mesh.uv_layers:
        out[layer.name] = foreach(layer.uv, "vector", np.float64, 2)
        if layer.active_render:
            out[albedo.RENDER_UV] = out[layer.name]
    if albedo.RENDER_UV not in out and len(mesh.uv_layers):
        out[albedo.RENDER_UV] = out[mesh.uv_layers[0].name]
    return out


def _next_corner(loop_start, loop_total, n_loops):
    poly_of = np.repeat(np.arange(len(loop_start)), loop_total)
    idx = np.arange(n_loops)
    nxt = idx + 1
    last = loop_start[poly_of] + loop_total[poly_of] - 1
    nxt[idx == last] = loop_start[poly_of][idx == last]
    return nxt


def _corner_groups(a, nxt):
    """Corners around a vertex joined across non-sharp edges share a group: one smooth core vertex."""
    cv, ce, edges = a["corner_vert"], a["corner_edge"], a["edges"]
    n = len(cv)
    loops = np.concatenate([np.arange(n), nxt])          # corner at each end of each corner's edge
    e = np.concatenate([ce, ce])
    end = (cv[loops] != edges[e, 0]).astype(np.int64)
    keep = ~a["sharp"][e]
    loops, key = loops[keep], (e * 2 + end)[keep]
    labels = np.arange(n)
    big = np.iinfo(np.int64).max
    for _ in range(1000):  # converges in about the valence of the largest fan
        gmin = np.full(2 * len(edges) + 1, big)
        np.minimum.at(gmin, key, labels[loops])
        new = labels.copy()
        np.minimum.at(new, loops, gmin[key])
        new = new[new]  # pointer jumping speeds up long fans
        if np.array_equal(new, labels):
            break
        labels = new
    return labels


def _closed_consistent(a, nxt):
    """Every edge used by exactly two faces, traversed once each way: a closed, consistently wound solid."""
    cv, ce, edges = a["corner_vert"], a["corner_edge"], a["edges"]
    if len(ce) == 0:
        return False
    count = np.bincount(ce, minlength=len(edges))
    direction = np.where(cv == edges[ce, 0], 1, -1)
    balance = np.bincount(ce, weights=direction, minlength=len(edges))
    used = count > 0
    return bool(np.all(count[used] == 2) and np.all(balance[used] == 0) and used.all())


def _tri_areas(p):
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def _signed_volume(p):
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum() / 6.0)


def _role(ob):
    s = getattr(ob, "radiosity", None)
    return (s.include, s.role) if s is not None else (True, "NORMAL")


# --------------------------------------------------------------------------------------- the scene

def extract(scene, depsgraph, *, selected_only=False, view_layer=None):
    """Translate the evaluated `depsgraph` of `scene` into an Extraction. Raises BakeError."""
    warnings = []

    def warn(msg):
        if msg not in warnings:
            warnings.append(msg)

    core = rc.Scene()
    materials = _Materials(core, warn)
    chunks = []
    view_layer = view_layer or depsgraph.view_layer
    try:
        with visibility.render_view(scene, view_layer, depsgraph) as revealed:
            lights, stand_in_lights, read = _read_depsgraph(core, depsgraph, view_layer, materials, chunks, warn,
                                                            selected_only)
        return _finish(scene, view_layer, core, materials, chunks, lights, stand_in_lights, read, revealed,
                       warnings, warn, selected_only)
    except BaseException:
        discard_copy_meshes(chunks)
        raise


def discard_copy_meshes(chunks):
    """Free the meshes made for baked copies that no object uses (a bake that did not get that far)."""
    for c in chunks:
        mesh, c.copy_mesh = c.copy_mesh, None
        if mesh is not None and mesh.users == 0 and mesh.name_full in bpy.data.meshes:
            bpy.data.meshes.remove(mesh)


MAX_INSTANCE_COPIES = 500   # an instancer with more instances than this gets no baked copies


def _read_depsgraph(core, depsgraph, view_layer, materials, chunks, warn, selected_only):
    """Every rendered object instance -> lights and chunks (appended to `chunks`). Returns the
    lights, the lights that instancers show ((instancer, light object, matrix), for stand-ins) and
    what was read for the report."""
    from . import baked_copies
    rendered = visibility.render_collections(view_layer)
    # Text and curves come twice: the object, and its evaluated mesh as an instance of itself.
    # The instance is read (it is what renders); the object is skipped.
    own_geometry, per_instancer = set(), {}
    for inst in depsgraph.object_instances:
        if inst.is_instance and inst.parent is not None:
            if inst.parent.original == inst.object.original:
                own_geometry.add(inst.object.original.name_full)
            else:
                key = inst.parent.original.name_full
                per_instancer[key] = per_instancer.get(key, 0) + 1
    lights, stand_in_lights = [], []
    read = dict(instances=0, unseen={}, too_many=set(), sources=set(), rendered=set())
    mesh_cache = {}      # instances of one mesh share its local arrays
    index = {}           # instances so far per object: 'Chair.0', 'Chair.1'
    for inst in depsgraph.object_instances:
        ob = inst.object
        orig = ob.original
        if orig.get(baked_copies.COPY_TAG) is not None:
            continue     # an earlier bake's stand-in: its original is baked instead
        own = inst.is_instance and inst.parent is not None and inst.parent.original == orig and orig.type != "MESH"
        if not inst.is_instance and orig.type != "MESH" and orig.name_full in own_geometry:
            continue
        instanced = inst.is_instance and not own
        parent = inst.parent.original if instanced and inst.parent is not None else None
        include, role = _role(orig)
        if parent is not None:
            p_include, p_role = _role(parent)
            include = include and p_include
            role = p_role if p_role != "NORMAL" else role
        if not include:
            continue
        top = parent if parent is not None else orig
        if visibility.own_hide_render(orig) or visibility.own_hide_render(top) \
                or not any(c.name_full in rendered for c in top.users_collection):
            continue     # in the viewport but not in a render (visibility.left_out names them)
        matrix = np.array(inst.matrix_world, float)
        read["rendered"].add(orig.name)
        if ob.type == "LIGHT":
            lights.append((orig.name, matrix, ob.data))
            _add_light(core, lights[-1], chunks, materials, warn)
            if parent is not None:
                stand_in_lights.append((parent.name, orig.name, matrix))
            continue
        if ob.type not in GEOMETRY_TYPES:
            continue
        unseen = _unseen(orig, top, view_layer)
        if unseen:
            read["unseen"].setdefault(unseen, set()).add(top.name)
        name = orig.name
        if instanced:
            read["instances"] += 1
            k = index.get(orig.name_full, 0)
            index[orig.name_full] = k + 1
            name = f"{orig.name}.{k}"
        many = parent is not None and per_instancer.get(parent.name_full, 0) > MAX_INSTANCE_COPIES
        if many:
            read["too_many"].add(parent.name)
        selected = not selected_only or top.select_get(view_layer=view_layer)
        chunk = _geometry_chunk(ob, orig, name, parent, matrix, role, unseen, materials, warn, selected,
                                mesh_cache, copy_mesh=not many,
                                instancer_itself=parent is None and orig.name_full in per_instancer)
        if chunk is not None:
            chunks.append(chunk)
            read["sources"].add(top.name)
    return lights, stand_in_lights, read


def _unseen(ob, top, view_layer):
    """Why a render's camera does not see the object ('' if it does): it still casts shadows and
    reflects light in Cycles, so it takes part in the solve, but it gets no result."""
    if top.holdout_get(view_layer=view_layer) or getattr(top, "is_holdout", False) or getattr(ob, "is_holdout", False):
        return "holdout"
    if top.indirect_only_get(view_layer=view_layer):
        return "indirect only"
    if not (getattr(top, "visible_camera", True) and getattr(ob, "visible_camera", True)):
        return "camera ray visibility off"
    return ""


def _decide_copies(chunks, read, warn):
    """Which chunks get a result, and where: on the object's own mesh, or on a baked copy. An
    instancer is replaced whole (it is hidden, so everything it shows gets a stand-in) when any of
    its instances wants a result."""
    replaced = {c.instancer for c in chunks if c.instancer and c.wants_result and c.instancer not in read["too_many"]}
    for c in chunks:
        if c.is_light:
            continue
        if c.instancer:
            c.copy = c.instancer in replaced
        elif c.source in replaced:       # the instancer's own geometry disappears with it
            c.copy = True
        else:
            c.copy = c.wants_result and not c.own_data
        c.writable = c.wants_result and (c.copy or c.own_data)
        if c.copy and c.copy_mesh is None:
            c.copy = c.writable = False
    if read["too_many"]:
        warn(f"Too many instances for baked copies (more than {MAX_INSTANCE_COPIES}) in "
             f"{_names(sorted(read['too_many']))}: they cast and reflect light but get no result")
    discard_copy_meshes([c for c in chunks if not c.copy])
    return replaced


def _finish(scene, view_layer, core, materials, chunks, lights, stand_in_lights, read, revealed,
            warnings, warn, selected_only):
    replaced = _decide_copies(chunks, read, warn)
    if not any(c.writable or len(c.tris) for c in chunks):
        raise BakeError("Nothing to bake: the scene has no visible, included mesh objects")

    sky = _world_radiance(scene.world, warn)
    if sky is not None and sky.max() > 0:
        core.set_sky(radiance=tuple(sky))

    enclosing = _decide_sides(chunks, lights)

    # Add geometry to the core, now that the sides are known.
    refl, emis, textured = [], [], []
    for c in chunks:
        if len(c.tris) == 0:
            continue
        uniq, inv = np.unique(c.corner_group, return_inverse=True)
        verts = c.world[uniq]
        faces = inv[c.tris]
        try:
            c.faces = core.add_mesh(verts, faces, material=c.tri_material, two_sided=c.two_sided)
        except rc.RadiosityError as e:
            raise BakeError(f"Object '{c.name}': {e}") from None
        face_refl = np.array([materials.params[m][0] for m in c.tri_material]).reshape(-1, 3)
        if c.albedo is not None:      # textured faces: the texture averaged over each face
            per_face = c.albedo.face_average()
            sampled = ~np.isnan(per_face[:, 0])
            face_refl[sampled] = per_face[sampled]
            textured.append(c)
        refl.append(face_refl)
        emis.append(np.array([materials.params[m][1] for m in c.tri_material]).reshape(-1, 3))
    face_reflectance = np.concatenate(refl) if refl else np.zeros((0, 3))
    face_emission = np.concatenate(emis) if emis else np.zeros((0, 3))
    if textured:
        try:
            core.set_face_reflectance(face_reflectance)
        except rc.RadiosityError as e:
            raise BakeError(f"Textured reflectance: {e}") from None

    has_light = any(_light_power(data).max() > 0 for _, _, data in lights)
    if not (has_light or face_emission.max(initial=0.0) > 0 or (sky is not None and sky.max() > 0)):
        raise BakeError("Nothing in the scene emits light: add a light, an emissive material or a world colour")
    writable = [c for c in chunks if c.writable]
    if not writable:
        what = "selected " if selected_only else ""
        raise BakeError(f"No {what}object to write results to (shadow-only, holdout and excluded objects "
                        "get none)")

    # The plan, in the words the report uses.
    lines = []
    n_faces = len(face_reflectance)
    lines.append(f"Scene: {len(chunks)} surfaces ({n_faces} triangles), {len(lights)} lights, "
                 + (f"sky radiance {_rgb(sky)}" if sky is not None and sky.max() > 0 else "no sky"))
    one = [c.name for c in chunks if not c.two_sided and c.writable]
    two = [c.name for c in chunks if c.two_sided and c.writable]
    lines.append(f"Sides: one-sided (closed solids, outside only): {_names(one)}; two-sided: {_names(two)}")
    # Notes say how the bake reads the scene, as it always does; warnings (warn) are only for what
    # the user may want to change: the status bar counts those.
    if enclosing:
        lines.append(f"Closed solids with a light or a surface inside are baked on both sides: {_names(enclosing)}")
    lines += _visibility_lines(scene, view_layer, chunks, read, revealed)
    if textured:
        used = sorted({materials.texture_names[int(m)][0] for c in textured for m in c.albedo.exprs})
        images = sorted({im for c in textured for m in c.albedo.exprs for im in materials.texture_names[int(m)][1]})
        lines.append(f"Image textures sampled per face (each face gets the average of the texels under it; "
                     "the colour attribute shows the texture at each corner): "
                     f"{_names(sorted({c.name for c in textured}))} (materials {_names(used)}; images {_names(images)})")
    if materials.principled:
        lines.append("Radiosity is diffuse only: metallic and specular are ignored")
    if materials.ignored_lobes:    # these bake differently from how they render
        warn(f"Metallic is set in {_names(sorted(materials.ignored_lobes))}: radiosity is diffuse only, so "
             "they reflect their base colour diffusely")
    if materials.see_through:
        glass = sorted({c.source for c in chunks if c.see_through and not c.writable and not c.instancer})
        lines.append(f"Glass and cut-outs let light through, tinted (transmission x base colour, and 1 - alpha): "
                     f"{_names(sorted({n for n, _ in materials.see_through.values()}))}"
                     + (f"; {_names(glass)} get no result of their own (Object > Radiosity > Bake Glass)" if glass else ""))
    two_sided_emitters = [c.name for c in chunks if c.two_sided and len(c.tris)
                          and face_emission[c.faces.start:c.faces.stop].max(initial=0.0) > 0]
    if two_sided_emitters:
        lines.append(f"Emissive open surfaces emit from both sides, as in Cycles: {_names(two_sided_emitters)}")
    if any(c.is_light for c in chunks):
        lines.append("Area lights emit from their front and let other light through, as in Cycles")
    counts = dict(surfaces=len(chunks), triangles=n_faces, lights=len(lights), instances=read["instances"],
                  writable=len(writable), one_sided=len(one), two_sided=len(two),
                  baked_copies=sum(1 for c in chunks if c.copy))
    return Extraction(core, chunks, face_reflectance, face_emission, lines, warnings, counts,
                      replaced=sorted(replaced), stand_in_lights=[x for x in stand_in_lights if x[0] in replaced])


def _visibility_lines(scene, view_layer, chunks, read, revealed):
    """One line per visibility decision, as a render of the view layer makes it."""
    lines = []
    shown = [n for n in revealed if n in read["sources"]]
    if shown:
        lines.append(f"Hidden in the viewport but shown in renders, so baked: {_names(shown)}")
    for why, names in visibility.left_out(scene, view_layer).items():
        names = [n for n in names if n not in read["rendered"]]   # left out itself, rendered as instances
        if names:
            lines.append(f"Left out ({why}): {_names(names)}")
    for why, names in sorted(read["unseen"].items()):
        lines.append(f"Not seen by the camera ({why}): {_names(sorted(names))} cast shadows and reflect light, "
                     "as in Cycles, but get no result")
    return lines


def _names(names, limit=6):
    if not names:
        return "none"
    quoted = ", ".join(f"'{n}'" for n in names[:limit])
    return quoted + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _rgb(c):
    return "(" + ", ".join(f"{v:.4g}" for v in c) + ")"


def _geometry_chunk(ob, orig, name, parent, matrix, role, unseen, materials, warn, selected, mesh_cache, copy_mesh=True, instancer_itself=False):
    """The chunk of one evaluated object or instance (None when it has no faces). `ob` is the
    evaluated object, `orig` its original, `parent` the instancer of an instance (else None). A
    mesh for a baked copy is made when its own data cannot hold the result, or when it is an
    instancer (instancer_itself: replaced whole if its instances get copies)."""
    temp = ob.type != "MESH"
    key = ob.data.as_pointer() if parent is not None and not temp else None
    if parent is not None and ob.original == parent and ob.type == "MESH" and len(ob.data.materials):
        slots = list(ob.data.materials)    # a geometry-node instance: its geometry carries its materials
    else:
        slots = [s.material for s in ob.material_slots]
    made = None
    if key is not None and key in mesh_cache:
        a, nxt, groups, closed, first = mesh_cache[key]
        made = first.copy() if copy_mesh and first is not None else None
    else:
        mesh = ob.to_mesh() if temp else ob.data  # an evaluated MESH object's data is the evaluated mesh
        try:
            if mesh is None or len(mesh.polygons) == 0:
                if orig.type == "MESH":
                    emptied = bool(orig.modifiers) and len(orig.data.polygons) > 0
                    why = "its modifiers leave no faces" if emptied else "it has no faces"
                    warn(f"Object '{orig.name}': {why}; left out (nothing to bake on it)")
                return None
            a = _mesh_arrays(mesh)
            own_mesh = orig.type == "MESH" and parent is None and _same_topology(orig.data, a)
            # the copy's mesh: the evaluated geometry, corners in the order read here
            if copy_mesh and (not own_mesh or instancer_itself):
                made = mesh.copy()
        finally:
            if temp:
                ob.to_mesh_clear()
        nxt = _next_corner(a["loop_start"], a["loop_total"], len(a["corner_vert"]))
        groups, closed = _corner_groups(a, nxt), _closed_consistent(a, nxt)
        if key is not None:
            mesh_cache[key] = (a, nxt, groups, closed, made)
    if made is not None:
        made.name = f"{name} (baked)"
        made.materials.clear()
        for m in slots:
            made.materials.append(m.original if m is not None else None)

    world_v = a["co"] @ matrix[:3, :3].T + matrix[:3, 3]
    bad = ~np.isfinite(world_v).all(axis=1)
    if bad.any():
        if made is not None:
            bpy.data.meshes.remove(made)
        raise BakeError(f"Object '{orig.name}' has {int(bad.sum())} vertices with NaN or infinite coordinates: "
                        "fix them or exclude the object")
    nl = len(a["corner_vert"])
    world = world_v[a["corner_vert"]]
    tris = a["tri_loops"]
    if np.linalg.det(matrix[:3, :3]) < 0:
        tris = tris[:, ::-1]  # a mirroring transform flips the winding; Blender keeps the normals outward
    p = world[tris]
    diag = float(np.linalg.norm(world_v.max(axis=0) - world_v.min(axis=0))) or 1.0
    keep = _tri_areas(p) > 1e-12 * diag * diag
    poly_area = np.bincount(a["tri_poly"], weights=_tri_areas(p), minlength=len(a["loop_start"]))
    n_zero = int((poly_area <= 1e-12 * diag * diag).sum())
    if n_zero:
        warn(f"Object '{orig.name}': {n_zero} zero-area faces left out of the solve")

    # Materials per triangle.
    shadow_only = role == "SHADOW_ONLY"
    mat_of_slot = [materials.get(m, shadow_only) for m in slots] or [materials.get(None, shadow_only)]
    mi = np.clip(a["mat_index"][a["tri_poly"]], 0, len(mat_of_slot) - 1)
    tri_material = np.asarray(mat_of_slot, np.int64)[mi]

    kept = np.flatnonzero(keep)
    # Each corner is sampled on the first kept triangle holding it (a fixed rule: a point on a diagonal
    # lies on two triangles whose element grids interpolate slightly differently).
    big = np.iinfo(np.int64).max
    loop_tri = np.full(nl, big, np.int64)
    for k in range(3):
        np.minimum.at(loop_tri, tris[kept, k], np.arange(len(kept)))
    loop_tri[loop_tri == big] = -1
    # Corners of zero-area faces borrow a triangle of another corner at the same vertex.
    orphan = loop_tri < 0
    if orphan.any():
        by_vert = np.full(len(world_v), -1, np.int64)
        ok = ~orphan
        by_vert[a["corner_vert"][ok]] = loop_tri[ok]
        loop_tri[orphan] = by_vert[a["corner_vert"][orphan]]

    chunk_albedo = _albedo(orig, a, tris[kept], tri_material[kept], materials, warn)

    # glass and cut-outs filter the light but get no result of their own unless the object asks
    glass = len(kept) > 0 and all(int(m) in materials.see_through for m in np.unique(tri_material[kept]))
    asks = getattr(getattr(orig, "radiosity", None), "bake_see_through", False)
    wants_result = role != "SHADOW_ONLY" and not unseen and (not glass or asks) and selected
    own_data = orig.type == "MESH" and parent is None and _same_topology(orig.data, a)

    chunk = Chunk(name=name, world=world, tris=tris[kept], tri_poly=a["tri_poly"][kept],
                  tri_material=tri_material[kept], corner_group=groups, loop_tri=loop_tri,
                  writable=wants_result and own_data, object_name=orig.name,
                  same_topology=own_data or orig.type != "MESH" or parent is not None, matrix=matrix,
                  closed=closed, instance=parent is not None, role=role, see_through=glass,
                  copy_mesh=made, copy_name=f"{name} (baked)", source=orig.name,
                  instancer=parent.name if parent is not None else "", wants_result=wants_result,
                  own_data=own_data, albedo=chunk_albedo)
    if orig.type == "MESH" and parent is None and not own_data:
        chunk.same_topology = False
    if len(kept):
        chunk.outward = _signed_volume(world[chunk.tris]) > 0
    return chunk


def _albedo(orig, a, tris, tri_material, materials, warn):
    """The Albedo of a chunk's textured triangles, or None when none of its materials has a texture."""
    exprs = {int(m): materials.textures[int(m)] for m in np.unique(tri_material) if int(m) in materials.textures}
    if not exprs:
        return None
    uv = a["uv"]
    for m, e in list(exprs.items()):
        missing = [name for name in albedo.uv_maps_of(e) if name not in uv]
        if missing:
            mat = materials.texture_names[m][0]
            which = "UV map" if missing == [albedo.RENDER_UV] else f"UV map '{[n for n in missing if n][0]}'"
            warn(f"Object '{orig.name}': material '{mat}' has image textures but the mesh has no {which}; "
                 "the texture is averaged there")
            del exprs[m]
    if not exprs:
        return None
    names = {name for e in exprs.values() for name in albedo.uv_maps_of(e)}
    tri_uv = {name: uv[name][tris] for name in names}
    return albedo.Albedo(tri_uv, exprs, tri_material, materials.finish)


def _same_topology(base, a):
    """The base mesh has the evaluated mesh's corners (modifiers kept the topology)."""
    return (len(base.vertices) == len(a["co"]) and len(base.loops) == len(a["corner_vert"])
            and len(base.polygons) == len(a["loop_start"])
            and bool(np.array_equal(foreach(base.loops, "vertex_index"), a["corner_vert"])))


def _decide_sides(chunks, lights):
    """Two-sided (as Cycles renders) unless a closed outward solid with no other geometry or light inside.
    Returns the names of the closed outward solids kept two-sided because something is inside."""
    lamps = np.array([m[:3, 3] for _, m, data in lights if data.type != "SUN"], float).reshape(-1, 3)  # suns: no place
    # A sample of each surface's corners is enough to find containment; boxes skip far-apart pairs.
    samples = [c.world[::max(1, len(c.world) // 64)] if len(c.tris) else np.zeros((0, 3)) for c in chunks]
    lo = np.array([c.world.min(axis=0) if len(c.world) else np.full(3, np.inf) for c in chunks]).reshape(-1, 3)
    hi = np.array([c.world.max(axis=0) if len(c.world) else np.full(3, -np.inf) for c in chunks]).reshape(-1, 3)
    enclosing = []
    for i, c in enumerate(chunks):
        if c.is_light:
            c.two_sided = False
            continue
        c.two_sided = True
        if not (c.closed and c.outward and len(c.tris)):
            continue
        eps = 1e-9 * float(np.linalg.norm(hi[i] - lo[i]))
        near = np.flatnonzero(np.all((lo <= hi[i]) & (hi >= lo[i]), axis=1))
        probes = np.concatenate([lamps] + [samples[j] for j in near if j != i])
        inside_box = np.all((probes > lo[i] + eps) & (probes < hi[i] - eps), axis=1)
        candidates = probes[inside_box]
        if len(candidates) == 0 or not _any_inside(c, candidates):
            c.two_sided = False
        else:
            enclosing.append(c.name)
    return enclosing


def _any_inside(chunk, points):
    """Ray parity against the closed mesh: is any point strictly inside it?"""
    tree = BVHTree.FromPolygons([tuple(v) for v in chunk.world], [tuple(t) for t in chunk.tris])
    d = np.array([0.5773, 0.5774, 0.5775])  # a direction unlikely to graze edges of axis-aligned models
    scale = float(np.linalg.norm(chunk.world.max(axis=0) - chunk.world.min(axis=0)))
    for p in points:
        origin, hits = p.copy(), 0
        for _ in range(10000):
            loc, _n, _i, dist = tree.ray_cast(tuple(origin), tuple(d))
            if loc is None:
                break
            hits += 1
            origin = np.array(loc) + d * 1e-7 * scale
        if hits > 0 and hits % 2 == 1:
            return True
    return False


# --------------------------------------------------------------------------------------- lights, world

def _light_power(light):
    """Colour x power (W, or W/m^2 for a sun) per band, with exposure and blackbody temperature."""
    c = np.asarray(light.color[:3], float) * float(light.energy) * 2.0 ** float(getattr(light, "exposure", 0.0))
    if getattr(light, "use_temperature", False) and hasattr(light, "temperature_color"):
        c = c * np.asarray(light.temperature_color[:3], float)
    return np.maximum(np.nan_to_num(c, nan=0.0), 0.0)


def _add_light(core, entry, chunks, materials, warn):
    name, m, light = entry
    power = _light_power(light)
    if not light.use_shadow:
        warn(f"Light '{name}': shadows are off in Blender, but radiosity always casts them")
    pos = m[:3, 3]
    down = -m[:3, 2] / (np.linalg.norm(m[:3, 2]) or 1.0)  # a Blender light points along its local -Z
    try:
        if light.type == "POINT":
            core.add_point_light(tuple(pos), power=tuple(power), radius=float(light.shadow_soft_size))
        elif light.type == "SPOT":
            core.add_spot_light(tuple(pos), tuple(down), power=tuple(power), spot_size=float(light.spot_size),
                                spot_blend=float(light.spot_blend), radius=float(light.shadow_soft_size))
        elif light.type == "SUN":
            core.add_sun_light(tuple(down), strength=tuple(power), angle=float(light.angle))
        elif light.type == "AREA":
            chunks.append(_area_light_chunk(name, m, light, power, core, materials, warn))
        else:
            warn(f"Light '{name}': type {light.type} is not supported; left out")
    except rc.RadiosityError as e:
        raise BakeError(f"Light '{name}': {e}") from None


def _area_light_chunk(name, m, light, power, core, materials, warn):
    """An area light is a one-sided emitting rectangle or disc, front = its -Z, radiance P/(pi A)."""
    sx = float(light.size)
    sy = float(light.size_y) if light.shape in {"RECTANGLE", "ELLIPSE"} else sx
    if light.shape in {"DISK", "ELLIPSE"}:
        ang = -np.arange(DISC_SEGMENTS) * 2 * np.pi / DISC_SEGMENTS  # clockwise seen from +Z = CCW from -Z
        ring = np.stack([0.5 * sx * np.cos(ang), 0.5 * sy * np.sin(ang), np.zeros_like(ang)], axis=1)
        local = np.vstack([[0.0, 0.0, 0.0], ring])
        tris = np.array([[0, 1 + i, 1 + (i + 1) % DISC_SEGMENTS] for i in range(DISC_SEGMENTS)])
    else:
        local = np.array([[-sx / 2, -sy / 2, 0], [-sx / 2, sy / 2, 0], [sx / 2, sy / 2, 0], [sx / 2, -sy / 2, 0]])
        tris = np.array([[0, 1, 2], [0, 2, 3]])
    world_v = local @ m[:3, :3].T + m[:3, 3]
    if np.linalg.det(m[:3, :3]) < 0:
        tris = tris[:, ::-1]
    area = float(_tri_areas(world_v[tris]).sum())
    if not area > 0 or not np.isfinite(area):
        raise BakeError(f"Area light '{name}' has zero size")
    # Cycles divides the power by the area only when 'normalize' is on (the default).
    radiance = power / (np.pi * (area if getattr(light, "normalize", True) else 1.0))
    if getattr(light, "spread", np.pi) < np.pi - 1e-6:
        warn(f"Area light '{name}': spread below 180 degrees is not modelled (it emits diffusely)")
    key = ("__area_light__", name)
    # a Cycles light is no surface: light from the room passes it and reaches the ceiling behind it,
    # so the emitting rectangle lets everything through (a thin filter of transmittance 1)
    mid = core.add_material(reflectance=(0.0, 0.0, 0.0), emission=tuple(radiance), transmittance=(1.0, 1.0, 1.0))
    materials.params[mid] = (np.zeros(3), radiance)
    materials.cache[key] = mid
    nl = len(world_v)
    return Chunk(name=f"area light {name}", world=world_v, tris=tris, tri_poly=np.zeros(len(tris), np.int64),
                 tri_material=np.full(len(tris), mid), corner_group=np.arange(nl), loop_tri=np.zeros(nl, np.int64),
                 writable=False, object_name=name, matrix=m, two_sided=False, is_light=True)


def _world_radiance(world, warn):
    if world is None:
        return None
    tree = world.node_tree
    outs = [n for n in tree.nodes if n.type == "OUTPUT_WORLD"] if tree is not None else []
    out = ([n for n in outs if n.is_active_output] or outs or [None])[0]
    if out is None or not out.inputs["Surface"].is_linked:
        return np.asarray(world.color[:3], float)
    node = out.inputs["Surface"].links[0].from_node
    if node.type != "BACKGROUND":
        warn(f"World '{world.name}': surface '{node.name}' is not a Background shader; the sky is left black")
        return None
    col = node.inputs["Color"]
    c = np.asarray(col.default_value[:3], float)
    if col.is_linked:
        src = col.links[0].from_node
        if src.type == "RGB":
            c = np.asarray(src.outputs[0].default_value[:3], float)
        else:
            warn(f"World '{world.name}': the sky colour comes from '{src.name}' (a texture?); radiosity uses a "
                 "uniform sky of the Background's own colour")
    s = node.inputs["Strength"].default_value
    return np.maximum(np.nan_to_num(c * float(s), nan=0.0), 0.0)

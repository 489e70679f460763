"""A core Result -> the `Radiosity` / `RadiosityBack` colour attributes on the original meshes.

Only ever creates, rewrites and removes attributes it made itself, and leaves the active and default
colour attributes as they were (a mesh without colour attributes gets Radiosity as both: Blender
makes its first colour attribute active). What it made is recorded on the mesh (a custom property),
together with the active and default colour attribute it found, so that Clear removes exactly that
and restores the rest.
"""
import bpy
import numpy as np
from mathutils.bvhtree import BVHTree

from . import albedo, rc
from .extract import foreach

FRONT = "Radiosity"
BACK = "RadiosityBack"
MARK = "radiosity_baker"  # custom property on the mesh: what this add-on wrote and what it replaced
SHARED_FROM = "radiosity_shared_from"  # on a linked duplicate's own copy: the name of the mesh it shared


class Writer:
    """Writes results of one extraction. Finds the meshes it may write (conflicts, linked duplicates),
    then write(result) may be called any number of times (previews, final)."""

    def __init__(self, extraction):
        self.notes = []      # what the writer did that the user should know (report lines)
        self.warnings = []   # meshes it could not write, and why
        self.targets = []    # (chunk, object)
        self._samples = {}   # id(chunk) -> (points, core faces, valid) per corner of the attribute
        self._texture = {}   # id(chunk) -> (textured corners, their albedo, their emission), textured chunks
        self._face_emission = np.asarray(extraction.face_emission, np.float64)
        chunks = [c for c in extraction.chunks if c.writable and len(c.faces)]
        by_mesh = {}
        for c in chunks:
            ob = bpy.data.objects.get(c.object_name)
            if ob is None or ob.type != "MESH":
                continue
            mesh = ob.data
            if mesh.library is not None or getattr(mesh, "override_library", None) is not None:
                self.warnings.append(f"Mesh '{mesh.name}' of '{ob.name}' is linked from a library: not written")
                continue
            clash = [n for n in (FRONT, BACK) if mesh.attributes.get(n) is not None and n not in _written(mesh)]
            if clash:
                self.warnings.append(f"Mesh '{mesh.name}' already has its own attribute '{clash[0]}': not "
                                     f"overwritten (rename it to bake '{ob.name}')")
                continue
            by_mesh.setdefault(mesh.name_full, []).append((c, ob))
        # Linked duplicates are lit differently, and one mesh holds one light: each object gets its
        # own copy while baked (prepare(), at the first write: a bake refused before then changes
        # nothing), tagged so that Clear gives it the shared mesh back.
        self._to_copy = [ob for users in by_mesh.values() for _c, ob in users[1:]]
        for users in by_mesh.values():
            self.targets.extend(users)
        if self._to_copy:
            self.notes.append("Linked duplicates made single-user while baked, each lit where it stands "
                              f"(Clear shares their mesh again): {_names([ob.name for ob in self._to_copy])}")
        remapped = [ob.name for c, ob in self.targets if not c.same_topology]
        if remapped:
            self.notes.append("Modifiers change the topology of " + _names(remapped)
                              + ": the result is sampled at the base mesh's corners")
        for c, ob in self.targets:
            self._samples[id(c)] = _corner_samples(c, ob.data)
            if c.albedo is not None:
                self._texture[id(c)] = self._corner_albedo(c, *self._samples[id(c)])

    def _corner_albedo(self, chunk, points, faces, valid):
        """The texture's colour at each corner of a textured chunk (where a textured material lies):
        (mask over the corners, albedo (K,3), emission (K,3))."""
        mask = np.zeros(len(points), bool)
        rho = np.zeros((0, 3))
        if valid.any():
            textured, rho = albedo.at_points(chunk, points[valid], faces[valid])
            mask[np.flatnonzero(valid)[textured]] = True
        return mask, rho, self._face_emission[faces[mask]]

    @property
    def lines(self):
        return self.notes + self.warnings

    def prepare(self):
        """Give linked duplicates their own mesh; before anything is written to them (once)."""
        for ob in self._to_copy:
            ob.data = _own_copy(ob.data, ob)
        self._to_copy = []

    def write(self, result):
        """Write (or rewrite) the attributes from `result`; returns the number of meshes written."""
        return self.store(self.values(result))

    def values(self, result):
        """The corners' colours from `result`, for store(). No bpy data: a solve's own thread may
        evaluate them while Blender's main thread stays live."""
        return rc.stages.run(self.iter_values(result))

    def iter_values(self, result):
        """values() in steps: a generator that yields the fraction of the corners' evaluations done
        (front, back and textured corners, by their point counts) after each of the core's bounded
        steps (Result.iter_evaluate: a final gather at 10^5-10^6 corners takes minutes, and a caller
        reports progress and may stop between steps), and returns what values() returns."""
        total, done = max(self.evaluations, 1), 0

        def share(steps, n):   # a core generator's fractions as the fraction of all evaluations
            nonlocal done
            while True:
                try:
                    f = next(steps)
                except StopIteration as stop:
                    done += n
                    return stop.value
                yield (done + float(f) * n) / total

        front = yield from self._evaluate(result, +1, self._sides(+1), share)
        back = yield from self._evaluate(result, -1, self._sides(-1), share)
        return front, back

    def _sides(self, side):
        return list(self.targets) if side > 0 else [t for t in self.targets if t[0].two_sided]

    @property
    def corners(self):
        """The corners values() colours: every target's front, and the back of two-sided ones."""
        return sum(len(self._samples[id(c)][0]) for side in (1, -1) for c, _ob in self._sides(side))

    @property
    def evaluations(self):
        """The points values() evaluates: the corners on a face, and the textured ones once more
        (their irradiance)."""
        n = 0
        for side in (1, -1):
            for c, _ob in self._sides(side):
                n += int(np.count_nonzero(self._samples[id(c)][2]))
                if id(c) in self._texture:
                    n += int(np.count_nonzero(self._texture[id(c)][0]))
        return n

    def store(self, values):
        """Write (or rewrite) the attributes from values(); returns the number of meshes written."""
        self.prepare()
        front, back = values
        for c, ob in self.targets:
            mesh = ob.data
            _record(mesh)
            _write_attr(mesh, FRONT, front[id(c)])
            if c.two_sided:
                _write_attr(mesh, BACK, back[id(c)])
            elif mesh.attributes.get(BACK) is not None and BACK in _written(mesh):
                mesh.attributes.remove(mesh.attributes[BACK])  # ours, from an earlier two-sided bake
            mark = mesh[MARK]
            mark["written"] = ",".join(n for n in (FRONT, BACK) if mesh.attributes.get(n) is not None)
            # The active colour attribute stays the user's (Blender makes Radiosity active only on a
            # mesh that had none); Preview Baked Lighting shows Radiosity by name.
            mesh.update()
        return len(self.targets)

    def _evaluate(self, result, side, targets, share):
        # Generator (its steps forwarded by share): one evaluation for all meshes, a single
        # vectorised point location.
        if not targets:
            return {}
        samples = [self._samples[id(c)] for c, _ob in targets]
        points = np.concatenate([s[0] for s in samples])
        faces = np.concatenate([s[1] for s in samples])
        valid = np.concatenate([s[2] for s in samples])
        rgba = yield from _sample(result, points, faces, valid, side, share)
        out, start = {}, 0
        for (c, _ob), s in zip(targets, samples):
            out[id(c)] = rgba[start:start + len(s[0])]
            start += len(s[0])
        yield from self._texture_corners(result, side, targets, out, share)
        return out

    def _texture_corners(self, result, side, targets, out, share):
        # A face's element reflects its texture's average; a corner shows the texture where it
        # lies: its albedo x the irradiance there / pi, plus what the face emits (one core call).
        textured = [(c, self._samples[id(c)], self._texture[id(c)]) for c, _ob in targets if id(c) in self._texture]
        textured = [t for t in textured if t[2][0].any()]
        if not textured:
            return
        points = np.concatenate([s[0][t[0]] for _c, s, t in textured])
        faces = np.concatenate([s[1][t[0]] for _c, s, t in textured])
        irradiance, visible = yield from share(result.iter_evaluate(points, faces, side, quantity="irradiance"),
                                               len(points))
        start = 0
        for c, _s, (mask, rho, emission) in textured:
            k = len(rho)
            out[id(c)][mask, :3] = albedo.shade(rho, irradiance[start:start + k], visible[start:start + k], emission)
            start += k

    @property
    def n_back(self):
        return sum(1 for c, _ob in self.targets if c.two_sided)


def _names(names, limit=6):
    s = ", ".join(f"'{n}'" for n in names[:limit])
    return s + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _corner_samples(chunk, mesh):
    """Where to evaluate the solution for each corner of the base mesh: a world point and a core face."""
    n = len(mesh.loops)
    if chunk.same_topology:
        valid = chunk.loop_tri >= 0
        faces = np.where(valid, chunk.loop_tri, 0) + chunk.faces.start
        return chunk.world, faces, valid
    # Topology changed: project each base corner, pulled slightly into its own face so that the
    # nearest evaluated triangle belongs to that face's side of a sharp edge, onto the evaluated surface.
    m = chunk.matrix
    world_v = foreach(mesh.vertices, "co", np.float64, 3) @ m[:3, :3].T + m[:3, 3]
    cv = foreach(mesh.loops, "vertex_index")
    start, total = foreach(mesh.polygons, "loop_start"), foreach(mesh.polygons, "loop_total")
    poly_of = np.repeat(np.arange(len(start)), total)
    pos = world_v[cv]
    centre = np.zeros((len(start), 3))
    np.add.at(centre, poly_of, pos)
    centre /= np.maximum(total, 1)[:, None]
    probe = pos + 0.02 * (centre[poly_of] - pos)
    tri_world = chunk.world[chunk.tris]
    verts = tri_world.reshape(-1, 3)
    tree = BVHTree.FromPolygons([tuple(v) for v in verts], [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(len(tri_world))])
    points = np.zeros((n, 3))
    faces = np.zeros(n, np.int64)
    valid = np.zeros(n, bool)
    for i, p in enumerate(probe):
        loc, _normal, index, _d = tree.find_nearest(tuple(p))
        if loc is not None:
            points[i], faces[i], valid[i] = loc, index, True
    return points, faces + chunk.faces.start, valid


def _sample(result, points, faces, valid, side, share):
    # generator: radiance_at's values (evaluate()'s first), in the core's steps
    out = np.zeros((len(points), 4), np.float32)
    out[:, 3] = 1.0
    if valid.any():
        rad, _visible = yield from share(result.iter_evaluate(points[valid], faces[valid], side=side),
                                         int(np.count_nonzero(valid)))
        out[valid, :3] = np.nan_to_num(np.asarray(rad, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return out


def _write_attr(mesh, name, rgba):
    attr = mesh.color_attributes.get(name)
    if attr is not None and (attr.data_type != "FLOAT_COLOR" or attr.domain != "CORNER"):
        mesh.color_attributes.remove(attr)  # ours (the mark says so), but changed by hand: recreate
        attr = None
    if attr is None:
        attr = mesh.color_attributes.new(name, "FLOAT_COLOR", "CORNER")
    attr.data.foreach_set("color", rgba.ravel())


def _record(mesh):
    # First write on this mesh: remember what the user had active, to restore it on Clear.
    if MARK not in mesh:
        ca = mesh.color_attributes
        mesh[MARK] = {"written": "", "active": ca.active_color_name or "", "default": ca.default_color_name or ""}


def _written(mesh):
    mark = mesh.get(MARK)
    return set(filter(None, str(mark.get("written", "")).split(","))) if mark is not None else set()


def clear_mesh(mesh):
    """Remove what this add-on wrote on `mesh` and restore the colour attributes it replaced. True if any."""
    if MARK not in mesh:
        return False
    mark = mesh[MARK]
    for name in _written(mesh):
        a = mesh.attributes.get(name)
        if a is not None:
            mesh.attributes.remove(a)
    ca = mesh.color_attributes
    active, default = str(mark.get("active", "")), str(mark.get("default", ""))
    if active and ca.get(active) is not None:
        ca.active_color_name = active
    if default and ca.get(default) is not None:
        ca.default_color_name = default
    del mesh[MARK]
    mesh.update()
    return True


def clear(scene):
    """Clear every mesh of `scene`'s objects; returns the names of the meshes cleared."""
    cleared = []
    seen = set()
    for ob in scene.objects:
        if ob.type != "MESH" or ob.data is None or ob.data.name_full in seen:
            continue
        seen.add(ob.data.name_full)
        if ob.data.library is None and clear_mesh(ob.data):
            cleared.append(ob.data.name)
    return cleared


# -- linked duplicates ------------------------------------------------------------------------------
def _own_copy(mesh, ob):
    copy = mesh.copy()
    copy.name = f"{mesh.name} ({ob.name})"
    copy[SHARED_FROM] = mesh.name
    return copy


def _geometry(mesh):
    return (foreach(mesh.vertices, "co", np.float64, 3), foreach(mesh.loops, "vertex_index"),
            foreach(mesh.polygons, "loop_total"), [m.name if m is not None else "" for m in mesh.materials])


def _same_geometry(a, b):
    ga, gb = _geometry(a), _geometry(b)
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(ga[:3], gb[:3])) and ga[3] == gb[3]


def share_again(scene):
    """Give each linked duplicate the mesh it shared before the bake (call after clearing our data
    from its copy), and remove the copy once nothing uses it. A copy edited since (its geometry or
    materials differ from the shared mesh's) is kept: the user's work is not thrown away.
    Returns (names of the objects that share again, names of those that keep their copy)."""
    shared, kept = [], []
    for ob in scene.objects:
        mesh = ob.data if ob.type == "MESH" else None
        if mesh is None or mesh.library is not None or SHARED_FROM not in mesh:
            continue
        original = bpy.data.meshes.get(str(mesh[SHARED_FROM]))
        if original is None:   # the shared mesh is gone: the copy is all there is
            del mesh[SHARED_FROM]
            continue
        if MARK in mesh or not _same_geometry(mesh, original):
            kept.append(ob.name)
            continue
        ob.data = original
        shared.append(ob.name)
        if mesh.users == 0:
            bpy.data.meshes.remove(mesh)
    return shared, kept

"""The prepared problem: the scene normalised (centred, extent 1, in float64), discretised into
patches and elements, its ray caster, and where every element may receive light at all.

Normalising first makes the answer independent of units and of the scene's distance from the origin
(float32 ray casting at 1e5 units from the origin would otherwise have a spacing of about 0.008)."""
import numpy as np

from . import mesh, sampling
from .errors import RadiosityError
from .stages import QUIET
from .visibility import RayCaster


class Model:
    def __init__(self, scene, settings, backend="auto", patch_m=None, stages=QUIET):
        if scene.face_count == 0:
            raise RadiosityError("the scene is empty: add at least one mesh with faces")
        # the frame comes from the vertices faces use: a loose vertex far away must not rescale it
        used = [m.vertices[np.unique(np.concatenate(m.polygons))] for m in scene.meshes if m.polygons]
        if not used:
            raise RadiosityError("the scene is empty: add at least one mesh with faces")
        allv = np.concatenate(used)
        # scaled by the vertices' diameter about their mean: unlike a bounding box's, it turns with
        # the scene, so a rotated scene is discretised the same way. Centred on the bounding box
        # (only float32 rounding sees the centre; round coordinates stay round)
        mean = allv.mean(axis=0)
        diameter = 2 * float(np.sqrt(np.max(np.sum((allv - mean) ** 2, axis=1))))
        self.centre = (allv.min(axis=0) + allv.max(axis=0)) / 2
        if not diameter > 0:
            raise RadiosityError("the scene has no extent: every vertex is at the same position")
        self.scale = 1.0 / diameter      # normalised length = scene length x scale
        self.settings = settings
        disc, warnings, skipped = mesh.discretise(scene, settings, self.centre, self.scale, patch_m, stages)
        if disc is None:
            raise RadiosityError(f"the scene has no usable faces: all {scene.face_count} faces are degenerate")
        self.disc = disc
        self.warnings = list(warnings)
        self.occlusion = True            # the solver sets its plan's: False, nothing can shadow anything
        self.face_count = scene.face_count
        rho = np.array([m.reflectance for m in scene.materials])
        emit = np.array([m.emission for m in scene.materials])
        tau = np.array([m.transmittance for m in scene.materials])
        self.rho = rho[disc.e_material]
        if getattr(scene, "face_reflectance", None) is not None:    # per face (textures), not per material
            self.rho = np.asarray(scene.face_reflectance, float)[disc.e_face]
        self.emit = emit[disc.e_material]
        self.tau = tau[disc.e_material]      # thin filters: light per band passing straight through
        # each ray-caster triangle lets through what its element's material does (both sides alike)
        tri_tau = self.tau[disc.geom_front[disc.tri_geom]] if np.any(self.tau > 0) else None
        stages(f"ray caster: {len(disc.tri_verts):,} triangles")
        self.caster = RayCaster(disc.tri_verts, backend, transmittance=tri_tau)
        E = len(disc.e_area)
        # ray origins leave the surface by a distance relative to the local element, never the scene
        self.eps = 1e-4 * disc.e_size + 2e-6
        self.p_eps = 1e-4 * disc.p_size + 2e-6
        self.free = np.ones(E)                 # fraction of each element not buried in other geometry
        self.rep = disc.e_centroid.copy()      # representative point: centroid of its free part
        self.lights = self._lights(scene)
        self.sky = np.asarray(scene.sky, float)
        has_emitter = np.any(self.emit > 0)
        if not (has_emitter or self.lights["point"] or self.lights["sun"] or np.any(self.sky > 0)):
            raise RadiosityError("nothing in the scene emits light: no emissive material, light or sky")

    def _lights(self, scene):
        pts = []
        for L in scene.point_lights:
            # intensity per steradian, scaled with area so irradiance is unit-free (flux ~ length^2)
            I = L.power / (4 * np.pi) * self.scale ** 2
            pts.append(dict(position=(L.position - self.centre) * self.scale, intensity=I,
                            radius=L.radius * self.scale, direction=L.direction,
                            cos_half=np.cos(L.spot_size / 2), blend=L.spot_blend))
        suns = [dict(direction=S.direction, strength=S.strength, angle=S.angle) for S in scene.sun_lights]
        return {"point": pts, "sun": suns}

    # -- contact: parts of elements buried under or inside other geometry ---------------------------
    def buried_points(self, p, n, tangents=None):
        """True where points (already off their surface) are buried: most of five probe rays (the
        normal, four at 60 degrees about it) hit the black back of a one-sided face, or the inside of
        a closed two-sided solid (a beam passing through a wall of a mesh read as two-sided). The probes
        turn about `tangents` (per point) when given, so they turn with the scene."""
        if tangents is None:
            tangents = np.where(np.abs(n[:, :1]) < 0.9, [[0, 1.0, 0]], [[0, 0, 1.0]])
        t1 = tangents - np.sum(tangents * n, axis=1, keepdims=True) * n
        t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
        t2 = np.cross(n, t1)
        c, s = 0.5, np.sqrt(0.75)
        dirs = np.stack([n, c * n + s * t1, c * n - s * t1, c * n + s * t2, c * n - s * t2], axis=1)
        # three probes first: all three on a black back (or none) decide the majority of five, and
        # only the points they leave open cast the other two
        count = self._backs(np.repeat(p, 3, axis=0), dirs[:, :3].reshape(-1, 3)).reshape(-1, 3).sum(axis=1)
        open_ = np.flatnonzero((count == 1) | (count == 2))
        if open_.size:
            more = self._backs(np.repeat(p[open_], 2, axis=0), dirs[open_, 3:].reshape(-1, 3))
            count[open_] += more.reshape(-1, 2).sum(axis=1)
        return count >= 3

    def _backs(self, o, dirs):
        """True where a probe ray hits the black back of a one-sided face or the inside of a closed
        two-sided solid (a beam passing through a wall of a mesh read as two-sided)."""
        tri, _ = self.caster.intersect(o, dirs)
        d = self.disc
        g = d.tri_geom[np.maximum(tri, 0)]
        solid = d.geom_back[g] < 0
        if d.geom_closed is not None:
            solid |= d.geom_closed[g]
        back = (tri >= 0) & (np.einsum("ij,ij->i", dirs, d.geom_normal[g]) > 0) & solid
        if self.caster.transmissive:   # behind a window pane or a see-through emitter is not inside
            back &= self.caster._opaque[np.maximum(tri, 0)]
        return back

    def classify_buried(self, samples_per_side=3, stages=QUIET):
        """A sample point is buried when most rays leaving it hit the black back of one-sided faces
        (under a box resting on the floor, inside a wall that passes through it). Elements keep the
        free part: its area fraction and its centroid as the point where they receive."""
        d = self.disc
        k = samples_per_side
        # probe points a little off the regular lattice, so that on regular geometry they do not
        # fall exactly on another object's edge (where a hit or a miss is decided by rounding)
        pts = sampling.polygon_points(d.e_verts, d.e_nv, k, shift=0.0731)    # (E,k*k,3)
        E, S = pts.shape[:2]
        buried = np.zeros((E, S), bool)
        for a in range(0, E, 4096):     # in slices: 5 probe rays per point would be ~6 KB per element
            stages(f"buried points: {E:,} elements", a / E)
            b = min(a + 4096, E)
            n = np.repeat(d.e_normal[a:b], S, axis=0)
            o = pts[a:b].reshape(-1, 3) + np.repeat(self.eps[a:b], S)[:, None] * n
            edge = np.repeat(d.e_verts[a:b, 1] - d.e_verts[a:b, 0], S, axis=0)   # each element's own tangent
            buried[a:b] = self.buried_points(o, n, edge).reshape(b - a, S)
        free = ~buried
        self.free = free.mean(axis=1)
        part = (self.free > 0) & (self.free < 1)
        if part.any():
            w = free[part][..., None]
            self.rep[part] = (pts[part] * w).sum(axis=1) / w.sum(axis=1)
        return int((self.free == 0).sum()), int(part.sum())

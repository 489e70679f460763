"""The input model: materials, polygon meshes, lights and sky, validated as they are added.

Units: lengths in scene units; emission is emitted radiance (W sr^-1 m^-2) per band, as Cycles reads
an Emission shader's colour x strength. Lights follow Cycles' conventions (docs/conventions.md)."""
from dataclasses import dataclass, field

import numpy as np

from .errors import RadiosityError


def _rgb(value, what):
    a = np.asarray(value, dtype=np.float64).reshape(-1)
    if a.size == 1:
        a = np.repeat(a, 3)
    if a.size != 3:
        raise RadiosityError(f"{what} must be 3 values (r, g, b), got {a.size}")
    if not np.all(np.isfinite(a)):
        raise RadiosityError(f"{what} {tuple(a)} is not finite")
    return a


@dataclass
class Material:
    reflectance: np.ndarray
    emission: np.ndarray
    # a thin filter (a window pane, a cut-out): the fraction of light per band that passes straight
    # through it, both ways; reflectance + transmittance <= 1, the rest is absorbed
    transmittance: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class Mesh:
    vertices: np.ndarray      # (V,3) float64
    polygons: list            # list of int arrays
    material: np.ndarray      # (F,) int
    two_sided: bool
    first_face: int           # global index of its first face


@dataclass
class PointLight:
    position: np.ndarray
    power: np.ndarray         # W per band; irradiance P/(4 pi d^2) at normal incidence
    radius: float
    direction: np.ndarray | None = None   # spot axis (unit), None for a point light
    spot_size: float = np.pi              # full cone angle (rad)
    spot_blend: float = 0.0


@dataclass
class SunLight:
    direction: np.ndarray     # unit, the way the light travels
    strength: np.ndarray      # irradiance (W/m^2) on a surface facing the sun
    angle: float


class Scene:
    """A scene for radiosity_core.solve. Invalid input raises RadiosityError naming the item."""

    def __init__(self):
        self.materials: list[Material] = []
        self.meshes: list[Mesh] = []
        self.point_lights: list[PointLight] = []
        self.sun_lights: list[SunLight] = []
        self.sky = np.zeros(3)
        self.face_count = 0
        # optional (F,3): each face's own reflectance in place of its material's (textures sampled
        # per face); None: every face reflects as its material
        self.face_reflectance = None

    # -- materials --------------------------------------------------------------------------------
    def add_material(self, reflectance=(0.0, 0.0, 0.0), emission=(0.0, 0.0, 0.0),
                     transmittance=(0.0, 0.0, 0.0)) -> int:
        i = len(self.materials)
        rho = _rgb(reflectance, f"material {i}: reflectance")
        emit = _rgb(emission, f"material {i}: emission")
        tau = _rgb(transmittance, f"material {i}: transmittance")
        if np.any(rho < 0) or np.any(rho >= 1):
            raise RadiosityError(f"material {i}: reflectance {tuple(rho)} must lie in [0, 1) "
                                 "(a surface cannot reflect all the light it receives)")
        if np.any(emit < 0):
            raise RadiosityError(f"material {i}: emission {tuple(emit)} must not be negative")
        if np.any(tau < 0) or np.any(tau > 1):
            raise RadiosityError(f"material {i}: transmittance {tuple(tau)} must lie in [0, 1]")
        if np.any(rho + tau > 1 + 1e-12):
            raise RadiosityError(f"material {i}: reflectance {tuple(rho)} + transmittance {tuple(tau)} exceeds 1 "
                                 "in some band (a surface cannot send on more light than it receives)")
        self.materials.append(Material(rho, emit, tau))
        return i

    # -- geometry ---------------------------------------------------------------------------------
    def add_mesh(self, vertices, faces, material=0, two_sided=False) -> range:
        verts = np.asarray(vertices, dtype=np.float64)
        if verts.ndim != 2 or verts.shape[1] != 3:
            raise RadiosityError(f"vertices must be an array of shape (V, 3), got {verts.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(verts), axis=1))
        if bad.size:
            raise RadiosityError(f"vertex {bad[0]} has a non-finite coordinate {tuple(verts[bad[0]])}"
                                 + (f" ({bad.size} such vertices)" if bad.size > 1 else ""))
        polygons = self._polygons(faces, len(verts))
        mats = np.asarray(material)
        if mats.ndim == 0:
            mats = np.full(len(polygons), int(mats))
        mats = mats.astype(np.int64).reshape(-1)
        if len(mats) != len(polygons):
            raise RadiosityError(f"material has {len(mats)} entries for {len(polygons)} faces")
        badm = np.flatnonzero((mats < 0) | (mats >= len(self.materials)))
        if badm.size:
            raise RadiosityError(f"face {badm[0]}: material {mats[badm[0]]} does not exist "
                                 f"({len(self.materials)} materials added)")
        first = self.face_count
        self.meshes.append(Mesh(verts, polygons, mats, bool(two_sided), first))
        self.face_count += len(polygons)
        return range(first, self.face_count)

    @staticmethod
    def _polygons(faces, nverts):
        if isinstance(faces, np.ndarray) and faces.ndim == 2 and faces.shape[1] >= 3:
            # the common case, checked as one array: (F,3) triangles or (F,4) quads
            a = faces
            if not np.issubdtype(a.dtype, np.integer):
                bad = np.flatnonzero(np.any(np.mod(a, 1) != 0, axis=1))
                if bad.size:
                    raise RadiosityError(f"face {bad[0]} has non-integer vertex indices {a[bad[0]].tolist()}")
            a = a.astype(np.int64)
            bad = np.flatnonzero(np.any((a < 0) | (a >= nverts), axis=1))
            if bad.size:
                p = a[bad[0]]
                raise RadiosityError(f"face {bad[0]} refers to vertex {int(p.max() if p.max() >= nverts else p.min())}"
                                     f" but the mesh has {nverts} vertices")
            return list(a)
        polys = [np.asarray(f) for f in faces]
        out = []
        for i, p in enumerate(polys):
            if p.ndim != 1 or p.size < 3:
                raise RadiosityError(f"face {i} has {p.size} vertex indices; a polygon needs at least 3")
            if not np.issubdtype(p.dtype, np.integer):
                if not np.all(np.equal(np.mod(p, 1), 0)):
                    raise RadiosityError(f"face {i} has non-integer vertex indices {p.tolist()}")
            p = p.astype(np.int64)
            if p.min() < 0 or p.max() >= nverts:
                raise RadiosityError(f"face {i} refers to vertex {int(p.max() if p.max() >= nverts else p.min())}"
                                     f" but the mesh has {nverts} vertices")
            out.append(p)
        return out

    def set_face_reflectance(self, reflectance):
        """Give every face its own diffuse reflectance (F,3), in place of its material's: an image
        texture averaged over each face. Call after the last add_mesh; same rules as a material's."""
        rho = np.asarray(reflectance, dtype=np.float64)
        if rho.shape != (self.face_count, 3):
            raise RadiosityError(f"face reflectance must have shape ({self.face_count}, 3), got {rho.shape}")
        bad = np.flatnonzero(~np.all(np.isfinite(rho) & (rho >= 0) & (rho < 1), axis=1))
        if bad.size:
            raise RadiosityError(f"face {bad[0]}: reflectance {tuple(rho[bad[0]])} must lie in [0, 1)")
        if self.meshes:
            tau = np.array([m.transmittance for m in self.materials])[np.concatenate([m.material for m in self.meshes])]
            over = np.flatnonzero(np.any(rho + tau > 1 + 1e-12, axis=1))
            if over.size:
                raise RadiosityError(f"face {over[0]}: reflectance {tuple(rho[over[0]])} + its material's "
                                     f"transmittance exceeds 1")
        self.face_reflectance = rho

    # -- lights -----------------------------------------------------------------------------------
    def add_point_light(self, position, power=(1.0, 1.0, 1.0), radius=0.0):
        pos = _rgb(position, f"point light {len(self.point_lights)}: position")
        p = _rgb(power, f"point light {len(self.point_lights)}: power")
        if np.any(p < 0) or not radius >= 0:
            raise RadiosityError(f"point light {len(self.point_lights)}: power and radius must not be negative")
        self.point_lights.append(PointLight(pos, p, float(radius)))
        return len(self.point_lights) - 1

    def add_spot_light(self, position, direction, power=(1.0, 1.0, 1.0), spot_size=np.pi / 4,
                       spot_blend=0.15, radius=0.0):
        i = self.add_point_light(position, power, radius)
        d = _rgb(direction, f"spot light {i}: direction")
        n = np.linalg.norm(d)
        if n == 0:
            raise RadiosityError(f"spot light {i}: direction is zero")
        if not (0 < spot_size <= np.pi) or not (0 <= spot_blend <= 1):
            raise RadiosityError(f"spot light {i}: spot_size must lie in (0, pi] and spot_blend in [0, 1]")
        light = self.point_lights[i]
        light.direction, light.spot_size, light.spot_blend = d / n, float(spot_size), float(spot_blend)
        return i

    def add_sun_light(self, direction, strength=(1.0, 1.0, 1.0), angle=0.0):
        i = len(self.sun_lights)
        d = _rgb(direction, f"sun light {i}: direction")
        s = _rgb(strength, f"sun light {i}: strength")
        n = np.linalg.norm(d)
        if n == 0 or np.any(s < 0):
            raise RadiosityError(f"sun light {i}: direction must be non-zero and strength not negative")
        self.sun_lights.append(SunLight(d / n, s, float(angle)))
        return i

    def set_sky(self, radiance=(0.0, 0.0, 0.0)):
        s = _rgb(radiance, "sky radiance")
        if np.any(s < 0):
            raise RadiosityError(f"sky radiance {tuple(s)} must not be negative")
        self.sky = s

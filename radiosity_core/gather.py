"""Final gather: once shooting has converged, each element's indirect light is gathered anew over a
coarse hemi-cube from the radiances of the surfaces it sees, and replaces what it received while
patches shot at it.

Shot light reaches an element as the few hemi-cube pixels or shadow samples of each shooter that
fell on it: right on average over many elements, but each element's own value carries its own
count (a sliver, a cut piece beside a contact line, a small detail read 2x too bright or dark on
the real scene), and interpolation puts that error on every point near the element. A gather
averages the values of everything the element sees, which are right on average (one Jacobi step of
the radiosity equation from the converged solution: Reichert 1992, Lischinski et al. 1993's final
gather, here at the elements so that the outputs stay smoothly interpolated). The hits read the
seen surface's interpolated radiance, so neighbouring elements' gathers differ smoothly. The sky is
left to the lights stage (finer hemi-cubes per element); a ray that passes a window pane goes on,
weighted by the pane's transmittance."""
import time

import numpy as np

from . import hemicube
from .interpolation import CornerValues, element_weights

# turned off the table's axes and diagonals, as the sky's hemi-cubes are: no ray runs along a seam
# where two faces' element grids meet without shared vertices
TURN = 0.3819660112501051
BATCH_RAYS = 2_000_000
STEP_RAYS = 400_000          # rays per solver step (a step stays about a tenth of a second)


def _directions(resolution):
    d, w, _ = hemicube.table(resolution)
    c, s = np.cos(TURN), np.sin(TURN)
    d = np.stack([c * d[:, 0] - s * d[:, 1], s * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    return d, w


def _frames(N):
    """Tangents (t1, t2) about each unit normal, from a world axis: coplanar points share a frame, so
    neighbouring texels see along the same directions and their values vary smoothly."""
    a = np.where(np.abs(N[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = np.cross(N, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(N, t1)


def incident_radiance(model, seen, points, normals, offsets, resolution, sky=True):
    """Cosine-weighted mean radiance (N,3) arriving at each point from the surfaces it sees (`seen`:
    CornerValues of the radiance each element shows, interpolated at the hit, so that the gathered
    light moves smoothly with the point) and from the sky (model.sky where a ray escapes): the
    point's irradiance over pi. Surfaces and sky only (sky=False: surfaces only); the caller adds
    what is evaluated exactly."""
    d, w = _directions(resolution)
    K = len(d)
    disc, caster = model.disc, model.caster
    out = np.zeros((len(points), 3))
    step = max(1, BATCH_RAYS // K)
    for s in range(0, len(points), step):
        P = points[s:s + step] + offsets[s:s + step]
        N = normals[s:s + step]
        t1, t2 = _frames(N)
        dirs = (d[None, :, 0:1] * t1[:, None] + d[None, :, 1:2] * t2[:, None] + d[None, :, 2:3] * N[:, None]).reshape(-1, 3)
        o = np.repeat(P, K, axis=0)
        tri, dist = caster.intersect(o, dirs)
        L = _seen_at(disc, seen, tri, o + dist[:, None] * dirs, dirs)
        later, escape = caster.follow(o, dirs, tri, dist)
        ray, t_later, through = later
        if len(ray):   # what lies behind the panes a ray passed, dimmed by them
            h = _hit_points(caster, o[ray], dirs[ray], t_later)
            np.add.at(L, ray, through * _seen_at(disc, seen, t_later, h, dirs[ray]))
        if sky:
            L += escape * model.sky[None, :]
        out[s:s + step] = np.einsum("nkc,k->nc", L.reshape(len(P), K, 3), w)
    return out


def _seen_at(disc, seen, tri, hits, dirs):
    """The radiance (n,3) each ray sees where it hit (0 for a miss or a black back)."""
    hit = tri >= 0
    g = disc.tri_geom[np.maximum(tri, 0)]
    front = np.einsum("ij,ij->i", dirs, disc.geom_normal[g]) < 0
    e = np.where(front, disc.geom_front[g], disc.geom_back[g])
    ok = np.flatnonzero(hit & (e >= 0))
    out = np.zeros((len(tri), 3))
    if ok.size:
        out[ok] = seen.interpolate(e[ok], element_weights(disc, e[ok], hits[ok]))
    return out


def _hit_points(caster, o, d, tri):
    """Where rays from o along d meet the planes of their triangles tri."""
    T = caster.tri_verts[tri]
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    t = np.einsum("ij,ij->i", T[:, 0] - o, n) / np.where(np.abs(np.einsum("ij,ij->i", d, n)) > 1e-300, np.einsum("ij,ij->i", d, n), 1e-300)
    return o + t[:, None] * d


def seen_radiance(solver):
    """What each element shows a gathering element (E,3): its outgoing radiance, less the emission
    of emitters whose direct light is evaluated exactly at every point (Result._direct_at)."""
    m, d = solver.model, solver.model.disc
    area = solver.area
    with np.errstate(invalid="ignore", divide="ignore"):
        L = np.where(area[:, None] > 0, solver.total / (np.pi * np.maximum(area, 1e-300))[:, None], 0.0)
    L = np.repeat(L, 3, axis=1) if L.shape[1] == 1 else L
    if solver.exact_emitters:
        exact = np.isin(d.e_patch, np.fromiter(solver.exact_emitters, np.int64))
        L[exact] -= m.emit[exact]
    return np.maximum(L, 0.0)


class ElementGather:
    """The final gather over a converged solver's receiving elements, a slice per step()."""

    def __init__(self, solver):
        self.solver = solver
        d = solver.model.disc
        self.resolution = solver.settings.gather_resolution or 8   # 8 when forced on at 0
        self.ids = solver.ff.alive
        self.value = np.zeros((len(d.e_area), 3))
        self.seen = CornerValues(d, solver.area, seen_radiance(solver))
        self.slice = max(64, STEP_RAYS // (3 * self.resolution ** 2))
        self.at = 0
        self.t0 = time.perf_counter()

    def step(self):
        """Gather the next slice; True once every element has its value."""
        m, ff = self.solver.model, self.solver.ff
        ids = self.ids[self.at:self.at + self.slice]
        if ids.size:
            self.value[ids] = incident_radiance(m, self.seen, m.rep[ids], m.disc.e_normal[ids], ff.recv_offset[ids],
                                                self.resolution, sky=False)
        self.at += self.slice
        return self.at >= len(self.ids)

    def eta(self):
        done = min(self.at, len(self.ids))
        if not done:
            return None
        return (time.perf_counter() - self.t0) / done * (len(self.ids) - done)

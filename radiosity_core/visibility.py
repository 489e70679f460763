"""Ray casting: Intel Embree through embreex, or a pure-numpy path that gives the same answers.

Geometry arrives in the solver's normalised frame (centred, extent 1), re-centred in float64 before
it becomes float32, so float32's spacing is about 6e-8 of the scene whatever its position or units."""
import os
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

try:  # Embree is optional: where it has no wheel, the numpy path is used (slower, same answer)
    from embreex import rtcore_scene as _rtcs
    from embreex.mesh_construction import TriangleMesh as _TriangleMesh
    HAVE_EMBREE = True
except Exception:  # noqa: BLE001 - any import failure means "no Embree here"
    HAVE_EMBREE = False

BATCH = 1 << 20
MAX_PANES = 8          # transmissive layers a ray may cross; a ray that meets more is taken as blocked
# Embree releases the GIL while it traces: a batch split between threads runs on every core
# (RADIOSITY_THREADS=1 keeps ray casting on the calling thread)
THREADS = max(1, int(os.environ.get("RADIOSITY_THREADS", 0)) or min(os.cpu_count() or 1, 8))
MIN_SPLIT = 1 << 14     # rays per thread below which splitting costs more than it saves
_POOL = None


def _pool():
    global _POOL
    if _POOL is None:
        _POOL = ThreadPoolExecutor(THREADS, thread_name_prefix="radiosity-rays")
    return _POOL


class RayCaster:
    """Nearest-hit ray casting; with `transmittance` (T,3) per triangle, rays can also be followed
    through thin filters (window panes, cut-outs): see through() and follow()."""

    def __init__(self, tri_verts, backend="auto", transmittance=None):
        self.tri_verts = np.ascontiguousarray(tri_verts, dtype=np.float64)
        self._set_transmittance(transmittance)
        if backend == "auto":
            backend = "embree" if HAVE_EMBREE else "numpy"
        self.backend = backend
        self.rays = 0
        self.seconds = 0.0
        if backend == "embree":
            self._scene = _rtcs.EmbreeScene()
            _TriangleMesh(self._scene, np.ascontiguousarray(self.tri_verts, dtype=np.float32))
        elif backend == "numpy":
            v = self.tri_verts
            self._v0 = v[:, 0]
            self._e1 = v[:, 1] - v[:, 0]
            self._e2 = v[:, 2] - v[:, 0]
        else:
            raise ValueError(f"unknown ray-casting backend {backend!r}")

    def intersect(self, origins, dirs, tmax=None, any_hit=False):
        """Nearest hit per ray: (triangle index or -1, distance). dirs need not be unit.
        any_hit: only whether something is hit (triangle 0 for any hit, distance inf): Embree's
        occlusion query, which stops at the first hit it meets (several times the rays per second:
        docs/accuracy.md)."""
        n = len(origins)
        tri = np.empty(n, np.int64)
        dist = np.empty(n, np.float64)
        t0 = time.perf_counter()
        for s in range(0, n, BATCH):
            sl = slice(s, min(n, s + BATCH))
            tm = None if tmax is None else tmax[sl]
            tri[sl], dist[sl] = self._cast(origins[sl], dirs[sl], tm, any_hit)
        self.seconds += time.perf_counter() - t0
        self.rays += n
        return tri, dist

    def occluded(self, origins, dirs, tmax):
        """True where something lies along the ray before tmax (in units of |dir|)."""
        tri, _ = self.intersect(origins, dirs, tmax, any_hit=True)
        return tri >= 0

    # -- thin filters: rays that continue through transmissive faces ------------------------------
    def _set_transmittance(self, transmittance):
        self.tri_tau = None
        if transmittance is None:
            return
        tau = np.asarray(transmittance, dtype=np.float64).reshape(len(self.tri_verts), 3)
        if not np.any(tau > 0):
            return   # every face opaque: the multi-hit path never runs
        self.tri_tau = tau
        self._opaque = ~np.any(tau > 0, axis=1)
        v = self.tri_verts
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        a = np.linalg.norm(n, axis=1)
        self._tri_normal = n / np.maximum(a, 1e-300)[:, None]
        # how far past a pane's plane a ray restarts: relative to the triangle itself, never to the
        # scene (as the solver's own ray offsets), so any units and any distance from the origin work
        self._tri_step = 1e-4 * np.sqrt(a / 2) + 2e-6

    @property
    def transmissive(self):
        """True when some face lets light through (the scene's plan calls it 'transmission')."""
        return self.tri_tau is not None

    def through_parts(self, origins, dirs, tmax):
        """(clear (N,), throughput (N,3)): clear where nothing at all lies along the ray before tmax;
        throughput the fraction per band that gets there (1 clear, 0 behind an opaque face, the
        product of the transmittances of the panes it crosses otherwise)."""
        if self.tri_tau is None:
            clear = ~self.occluded(origins, dirs, tmax)
            return clear, np.repeat(clear[:, None].astype(np.float64), 3, axis=1)
        tri, dist = self.intersect(origins, dirs, tmax)
        clear = tri < 0
        _, T = self.follow(origins, dirs, tri, dist, tmax)
        return clear, T

    def through(self, origins, dirs, tmax):
        """Fraction (N,3) of light per band that travels from the origins to tmax along the rays:
        a shadow ray's answer, 1 - occluded in an opaque scene (the same single cast)."""
        return self.through_parts(origins, dirs, tmax)[1]

    def follow(self, origins, dirs, tri, dist, tmax=None):
        """Follow rays past the transmissive faces they hit first (tri, dist from intersect).
        Embree reports only the nearest hit, so each ray that hit a pane is cast again from just
        past it, along the same line, at most MAX_PANES times. Returns (later hits: (ray index,
        triangle, throughput arriving (k,3)) for every hit after the first, throughput (N,3) left
        at the end of each ray: 0 where an opaque face stopped it, else the panes' product)."""
        N = len(origins)
        T = np.ones((N, 3))
        later = ([], [], [])
        if self.tri_tau is None or N == 0:
            T[tri >= 0] = 0.0
            return tuple(np.zeros((0, 3)) if k == 2 else np.zeros(0, np.int64) for k in range(3)), T
        idx = np.arange(N)
        o = np.asarray(origins, np.float64)
        d = np.asarray(dirs, np.float64)
        tm = None if tmax is None else np.broadcast_to(np.asarray(tmax, np.float64), (N,))
        cur, cur_d = tri, dist
        for layer in range(MAX_PANES + 1):
            hit = cur >= 0
            t = np.maximum(cur, 0)
            pane = hit & ~self._opaque[t]
            T[idx[hit & self._opaque[t]]] = 0.0
            if layer == MAX_PANES:
                T[idx[pane]] = 0.0
            if layer == MAX_PANES or not pane.any():
                break
            sel = np.flatnonzero(pane)
            k, t = idx[sel], cur[sel]
            T[k] *= self.tri_tau[t]
            # restart on the far side of the pane's plane, whatever the angle of incidence
            ds = d[sel]
            n = self._tri_normal[t]
            side = np.where(np.einsum("ij,ij->i", ds, n) < 0, -1.0, 1.0)
            p = o[sel] + cur_d[sel, None] * ds + (side * self._tri_step[t])[:, None] * n
            rest = None
            if tm is not None:
                rest = tm[sel] - np.einsum("ij,ij->i", p - o[sel], ds) / np.maximum(np.einsum("ij,ij->i", ds, ds), 1e-300)
                go = rest > 0
                k, p, ds, rest = k[go], p[go], ds[go], rest[go]
            nxt, nd = self.intersect(p, ds, rest)
            got = nxt >= 0
            later[0].append(k[got])
            later[1].append(nxt[got])
            later[2].append(T[k[got]].copy())
            idx, o, d, tm, cur, cur_d = k, p, ds, rest, nxt, nd
        hits = tuple(np.concatenate(x) if x else (np.zeros((0, 3)) if i == 2 else np.zeros(0, np.int64))
                     for i, x in enumerate(later))
        return hits, T

    def _cast(self, o, d, tmax, any_hit=False):
        if self.backend != "embree":
            return self._numpy_cast(o, d, tmax)
        o32 = np.ascontiguousarray(o, dtype=np.float32)
        d32 = np.ascontiguousarray(d, dtype=np.float32)
        t32 = None if tmax is None else np.ascontiguousarray(tmax, dtype=np.float32)
        n = len(o32)
        parts = min(THREADS, n // MIN_SPLIT)
        if parts < 2:
            return self._embree(o32, d32, t32, any_hit)
        cut = np.linspace(0, n, parts + 1).astype(int)
        jobs = [(o32[a:b], d32[a:b], None if t32 is None else t32[a:b], any_hit) for a, b in zip(cut[:-1], cut[1:])]
        done = list(_pool().map(lambda j: self._embree(*j), jobs))
        return np.concatenate([p for p, _ in done]), np.concatenate([t for _, t in done])

    def _embree(self, o32, d32, t32, any_hit=False):
        if any_hit:
            kw = {} if t32 is None else {"dists": t32}
            hit = self._scene.run(o32, d32, query="OCCLUDED", **kw) >= 0
            return np.where(hit, 0, -1).astype(np.int64), np.full(len(hit), np.inf)
        if t32 is None:
            r = self._scene.run(o32, d32, output=1)
        else:
            r = self._scene.run(o32, d32, dists=t32, output=1)
        prim = r["primID"].astype(np.int64)
        return prim, np.where(prim >= 0, r["tfar"].astype(np.float64), np.inf)

    def _numpy_cast(self, o, d, tmax):
        """Moller-Trumbore against every triangle, in chunks (the fallback where Embree is missing)."""
        n = len(o)
        best_t = np.full(n, np.inf) if tmax is None else np.asarray(tmax, float).copy()
        best = np.full(n, -1, np.int64)
        T = len(self._v0)
        chunk = max(1, 4_000_000 // max(T, 1))
        for s in range(0, n, chunk):
            oo, dd = o[s:s + chunk, None, :], d[s:s + chunk, None, :]
            p = np.cross(dd, self._e2[None])
            det = np.einsum("ntk,tk->nt", p, self._e1)
            ok = np.abs(det) > 1e-20
            inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
            tv = oo - self._v0[None]
            u = np.einsum("ntk,ntk->nt", tv, p) * inv
            q = np.cross(tv, self._e1[None])
            v = np.einsum("ntk,nk->nt", q, dd[:, 0]) * inv
            t = np.einsum("ntk,tk->nt", q, self._e2) * inv
            # a hair of tolerance on the edges: a ray through a shared edge must hit one of the two
            # triangles (watertight, as Embree is), never slip between them
            e = 1e-9
            hit = ok & (u >= -e) & (v >= -e) & (u + v <= 1 + e) & (t > 0) & (t < best_t[s:s + chunk, None])
            t = np.where(hit, t, np.inf)
            k = np.argmin(t, axis=1)
            tk = t[np.arange(len(k)), k]
            got = np.isfinite(tk)
            best[s:s + chunk][got] = k[got]
            best_t[s:s + chunk][got] = tk[got]
        return best, np.where(best >= 0, best_t, np.inf)

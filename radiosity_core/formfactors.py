"""Form-factor rows: for a shooting patch j, the fraction F_j->i of its flux that lands on each element.

Methods (one interface):
- hemicube (Cohen & Greenberg 1985): pixel-centre rays from the patch centre, delta form factors.
  Receivers nearer than `near_field` patch sizes, where the point-at-the-centre assumption fails
  (docs/references.md 5.1, 5.4), get Lambert's exact receiver-to-patch factor with shadow rays instead, and
  the row is rescaled to the hemi-cube's own hit fraction (exactly 1 in a closed room), so closure
  survives the correction.
- raytrace (Wallace et al. 1989): exact receiver-to-patch factors with shadow rays for every receiver.
- montecarlo (Shirley 1991, the seed's RAY_RAD): cosine-distributed rays from random points on the
  patch, each carrying an equal share of flux.
Emitting patches shoot their emission with exact factors for every receiver whatever the method
(direct light is then free of hemi-cube aliasing however small the source, and radiance_at can
re-evaluate it at any point); in scenes too big for that (Settings.direct_pair_budget) still with
exact factors, but fewer shadow rays, and the direct light stays in the elements. Without occlusion
(a convex arrangement) every factor is analytic, rescaled to the patch's exact view of all faces,
and no ray is cast."""
from dataclasses import dataclass

import numpy as np

from . import hemicube, lambert, near_field, sampling
from .grid import PointGrid
from .near_field import member

SHADOW_TURN = 0.2     # turn of the shadow-sample lattice on a patch (radians x lattice side)
EXACT_MEMBERS = 16   # patches of up to this many elements get exact factors summed over them
NEAR_MAX = 2048      # receivers of one row that get exact near-field factors (the nearest)
SHADOW_RAYS_PER_SLICE = 1 << 18   # shadow rays cast at once by one row (bounds its transient memory)


def per_band(F):
    """Factors as (n, bands): (n,) factors (opaque scenes) become one column for all bands."""
    return F[:, None] if F.ndim == 1 else F


def band_sum(a):
    """Column sums of a (n, bands) array: numpy's sum(axis=0) over a few columns runs several times
    slower than summing each column (docs/accuracy.md), and the solver sums every element's flux."""
    return np.array([a[:, c].sum() for c in range(a.shape[1])])


def _rng(seed):
    """np.random.default_rng(seed): the same generator and stream, built directly (default_rng's
    argument handling costs more than the generator, once per row)."""
    return np.random.Generator(np.random.PCG64(seed))


def tally(e, w, size):
    """(sorted unique e, the sum of w over each), summed in the order of e as np.unique's inverse
    and np.bincount would (so the same values); by a dense count where e is not sparse in size."""
    if len(e) * 8 >= size:
        total = np.bincount(e, weights=w, minlength=size)
        ids = np.flatnonzero(np.bincount(e, minlength=size))
        return ids, total[ids]
    ids, inv = np.unique(e, return_inverse=True)
    return ids, np.bincount(inv, weights=w, minlength=len(ids))


def dense_rank(values):
    """np.unique(values, return_inverse=True) for small non-negative integers (patch indices):
    by counting, O(n + max), not by sorting."""
    if not len(values):
        return values[:0].astype(np.int64), np.zeros(0, np.int64)
    seen = np.bincount(values) > 0
    return np.flatnonzero(seen), (np.cumsum(seen) - 1)[values]


@dataclass
class Row:
    ids: np.ndarray        # receiving elements
    F: np.ndarray          # fraction of the patch's flux each receives: (n,), or (n,3) per band
                           # when some of it arrives through window panes (tinted)
    black: float           # fraction absorbed by black back faces (per band with panes)
    rays: int
    scale: float = 1.0     # closure factor applied to exact factors (radiance_at reuses it)
    near: near_field.NearField | None = None   # near receivers see the patch's own elements

    def prepare(self, rho, e_patch, tau=None):
        """Precompute what a shot needs: reflected fractions per receiver and per receiving patch,
        and the absorbed fraction, so that reshooting is a few vector operations. tau: receivers'
        transmittance, the part of what they receive that they pass on (not absorbed, not
        escaped: the row already delivered it to what lies behind them)."""
        # the factors are stored in float32 (half the cache); sums are float64 and everything below
        # derives from the stored values, so the flux balance stays exact
        nb = rho.shape[1]
        self.F = self.F.astype(np.float32)
        if self.F.ndim == 2:
            self.F = np.ascontiguousarray(self.F[:, :nb])
            self.black = np.broadcast_to(np.asarray(self.black, np.float64), (3,))[:nb].copy()
        if self.near is not None:
            # the near field's receivers first (its near ones, then its far ones), so a shot books
            # its correction on a leading slice of the row
            order = self.near.lead(self.ids)
            self.ids, self.F = self.ids[order], self.F[order]
        F = per_band(self.F.astype(np.float64))
        # band-major (bands, n): numpy's (n, 1) x (n, 3) broadcasting is several times slower
        FT = F.T if F.shape[1] > 1 else F[:, 0][None, :]
        band_major = lambda a: np.ascontiguousarray(np.take(a, self.ids, axis=0).T)
        FRT = FT * band_major(rho)
        passed = (FT * band_major(tau)).sum(axis=1) if tau is not None else 0.0
        F_sum = FT.sum(axis=1)
        self.absorb = F_sum - FRT.sum(axis=1) - passed
        self.pids, inv = dense_rank(e_patch[self.ids])
        # per receiving patch and band (bands, patches): the reflected fraction a shot adds there
        k = len(self.pids)
        at = (inv[None, :] + (np.arange(nb) * k)[:, None]).ravel()
        self.GT = np.bincount(at, weights=FRT.ravel(), minlength=nb * k).reshape(nb, k)
        # exactly what is neither received (and kept) nor absorbed by black backs
        esc = 1.0 - self.black - F_sum + passed
        self.escaped = float(esc[0]) if np.size(esc) == 1 else esc
        if self.near is not None:
            self.near.patch_of = inv[:self.near.count]

    def incident(self, flux):
        """Flux (n, bands) arriving at the receivers when the patch sends `flux` (bands,)."""
        return per_band(self.F.astype(np.float64)) * flux[None, :]

    def nbytes(self):
        extra = self.near.nbytes() if self.near is not None else 0
        return self.ids.nbytes + self.F.nbytes + self.GT.nbytes + self.pids.nbytes + extra


class FormFactors:
    def __init__(self, model):
        self.m = model
        self.d = model.disc
        self.s = model.settings
        d = self.d
        self._samples = {}
        self._grid = None
        self._tri_normal = None
        self.any_panes = bool(np.any(model.tau > 0))   # some element passes light on (window panes)
        alive = model.free > 0
        self.alive = np.flatnonzero(alive)
        self.area = d.e_area * model.free                  # area that can receive
        P = len(d.p_area)
        self.p_area = np.bincount(d.e_patch, weights=self.area, minlength=P)
        # shooting point: the centroid of the patch's free part
        w = self.area[:, None] * model.rep
        num = np.stack([np.bincount(d.e_patch, weights=w[:, c], minlength=P) for c in range(3)], 1)
        self.p_origin = np.where(self.p_area[:, None] > 0, num / np.maximum(self.p_area, 1e-300)[:, None], d.p_centroid)
        self.recv_offset = model.eps[:, None] * d.e_normal   # ray origins leave the surface by this
        self.rng_seed = self.s.seed
        order = np.argsort(d.e_patch, kind="stable")
        bounds = np.searchsorted(d.e_patch[order], np.arange(P + 1))
        self.members = [order[bounds[k]:bounds[k + 1]] for k in range(P)]   # each patch's elements
        self.senders = [e[self.area[e] > 0] for e in self.members]          # ... that are not buried
        # a patch of several pieces (a tessellated surface, mesh._clusters) may be curved: its
        # centroid can lie off it, inside the object, so it shoots from its free element nearest there
        self.multi = d.p_multi if d.p_multi is not None else np.zeros(P, bool)
        for j in np.flatnonzero(self.multi):
            e = self.senders[j]
            if e.size:
                k = e[np.argmin(np.sum((model.rep[e] - self.p_origin[j]) ** 2, axis=1))]
                self.p_origin[j] = model.rep[k]

    def on_patch(self, j, pts):
        """Points of patch j's polygon, moved onto the patch itself where it is several pieces: each
        to the nearest free element's point (its polygon is then a rectangle in its mean plane)."""
        if not self.multi[j]:
            return pts
        e = self.senders[j]
        if not e.size:
            return pts
        rep = self.m.rep[e]
        near = np.argmin(((pts[:, None, :] - rep[None, :, :]) ** 2).sum(axis=2), axis=1)
        return rep[near]

    @property
    def occlusion(self):
        """The plan's: can anything shadow anything (model.occlusion, set by the solver)?"""
        return self.m.occlusion

    # -- exact receiver-side factors ---------------------------------------------------------------
    def samples(self, j, direct, n=None):
        """Stratified shadow-ray targets on patch j, just off its surface: many for an emitter's
        direct light (they draw its penumbrae), few for near-field corrections; or n."""
        if n is None:
            n = self.s.direct_shadow_samples if direct else self.s.shadow_samples
        k = sampling.shadow_grid(n)
        key = (j, k)
        S = self._samples.get(key)
        if S is None:
            d = self.d
            # the lattice turned a little: on regular geometry, a ray from an element's centre to a
            # cell centre of the patch would run in a grid plane and through another object's
            # element edges, where a hit or a miss is decided by rounding (so by units and position)
            S = self.on_patch(j, sampling.polygon_points(d.p_verts[j:j + 1], d.p_nv[j:j + 1], k, turn=SHADOW_TURN)[0])
            S = S + self.m.p_eps[j] * d.p_normal[j]
            self._samples[key] = S
        return S

    def exact(self, j, ids, points=None, normals=None, offsets=None, direct=False, samples=None):
        """Lambert's factor from receivers (elements `ids`, or given points) to patch j, times the
        fraction of shadow rays from the receiver to the patch's sample points that get through:
        (N,), or (N,3) per band in a scene with window panes (what comes through them is tinted)."""
        F, F_through, rays = self.exact_parts(j, ids, points, normals, offsets, direct, samples)
        return (F if F_through is None else F[:, None] + F_through), rays

    def exact_parts(self, j, ids, points=None, normals=None, offsets=None, direct=False, samples=None,
                    through=True):
        """exact() in two parts: (the factor over clear shadow rays (N,), the factor over rays that
        came through window panes (N,3) or None in an opaque scene, rays). through=False treats
        panes as opaque (the part a hemi-cube row's near field replaces; the rest comes through)."""
        d, m = self.d, self.m
        F_through = None
        if points is None:
            # np.take: a 2-D fancy index of (n, 3) rows is several times slower
            points, normals, offsets = (np.take(a, ids, axis=0) for a in (m.rep, d.e_normal, self.recv_offset))
        F = self._unoccluded(j, points, normals)
        rays = 0
        if self.occlusion and len(points):
            vis_idx = np.flatnonzero(F > 0)
            if vis_idx.size:
                S = self.samples(j, direct, samples)
                panes = through and m.caster.transmissive
                if panes:
                    F_through = np.zeros((len(points), 3))
                # receivers in slices: an emitter's row shoots every visible receiver x its shadow
                # samples, which at once would take ~2.5 KB per element
                step = max(1, SHADOW_RAYS_PER_SLICE // len(S))
                for a in range(0, vis_idx.size, step):
                    rays += self._shadow_visibility(F, F_through, vis_idx[a:a + step], S, points, normals, offsets)
        return F, F_through, rays

    def _unoccluded(self, j, points, normals):
        """Lambert's factor from receiver points to patch j: to its polygon, or, for a patch of up to
        EXACT_MEMBERS elements (a quad split into triangles, a few faces of a tessellated surface),
        the sum over its elements' own polygons."""
        d = self.d
        members = self.members[j]
        if self.multi[j] and len(members) <= EXACT_MEMBERS:
            F = np.zeros(len(points))
            for e in members:
                F += lambert.point_polygon(points, normals, np.broadcast_to(d.e_verts[e], (len(points), 4, 3)))
            return F
        # many elements: the cluster's rectangle (mesh._shape_clusters)
        return lambert.point_polygon(points, normals, np.broadcast_to(d.p_verts[j], (len(points), 4, 3)))

    def _shadow_visibility(self, F, F_through, vis_idx, S, points, normals, offsets):
        """Scale F[vis_idx] by the fraction of clear shadow rays from each receiver to the patch's
        sample points S; with panes, add what comes through them to F_through. Returns rays cast."""
        m = self.m
        o = np.repeat(np.take(points, vis_idx, axis=0) + np.take(offsets, vis_idx, axis=0), len(S), axis=0)
        t = np.tile(S, (vis_idx.size, 1))
        dirv = t - o
        # only samples in front of the receiver's tangent plane: Lambert's clipped polygon
        # already left out the part behind it
        front = np.einsum("ij,ij->i", dirv, np.repeat(np.take(normals, vis_idx, axis=0), len(S), axis=0)) > 0
        clear = np.zeros(len(o), bool)
        tmax = np.full(int(front.sum()), 1 - 1e-5)
        if F_through is not None:
            passed = np.zeros((len(o), 3))
            clear[front], passed[front] = m.caster.through_parts(o[front], dirv[front], tmax)
        else:
            clear[front] = ~m.caster.occluded(o[front], dirv[front], tmax)
        nfront = front.reshape(vis_idx.size, len(S)).sum(axis=1)
        n_clear = clear.reshape(vis_idx.size, len(S)).sum(axis=1)
        vis = np.where(nfront > 0, n_clear / np.maximum(nfront, 1), 1.0)
        if F_through is not None:
            via = (passed - clear[:, None]).reshape(vis_idx.size, len(S), 3).sum(axis=1)
            F_through[vis_idx] = F[vis_idx, None] * via / np.maximum(nfront, 1)[:, None]
        F[vis_idx] *= vis
        return int(front.sum())

    def _eyes(self, j, k):
        """Hemi-cube positions on patch j (just off it): the centres of its k x k sub-cells that
        are not buried, or (k = 1) its free centroid."""
        d, m = self.d, self.m
        off = m.p_eps[j] * d.p_normal[j]
        if k <= 1:
            return (self.p_origin[j] + off)[None, :]
        pts = self.on_patch(j, sampling.polygon_points(d.p_verts[j:j + 1], d.p_nv[j:j + 1], k)[0]) + off
        if self.occlusion:
            pts = pts[~m.buried_points(pts, np.broadcast_to(d.p_normal[j], pts.shape))]
        return pts if len(pts) else (self.p_origin[j] + off)[None, :]

    def _key(self, j):
        """A seed for patch j from where it is, not from its index: the random turn of its
        hemi-cube must not depend on the order in which faces were added."""
        c = np.round((self.d.p_centroid[j] + 1.0) * 1e6).astype(np.int64)
        n = np.round((self.d.p_normal[j] + 1.0) * 1e3).astype(np.int64)
        return [int(x) for x in (*c, *n)]

    def _edge(self, j):
        """The patch's first edge: a tangent that turns with the scene."""
        return self.d.p_verts[j, 1] - self.d.p_verts[j, 0]

    def _in_front(self, j, ids):
        d = self.d
        rel = np.take(self.m.rep, ids, axis=0) - d.p_centroid[j]
        front = rel @ d.p_normal[j] > 1e-9
        return ids[front & (self.d.e_patch[ids] != j)]

    # -- rows ----------------------------------------------------------------------------------------
    def row(self, j, all_exact=False, coarse=False, penumbra=False):
        """Patch j's row. all_exact: every receiver gets its exact factor, with the direct light's
        shadow rays (direct_shadow_samples) when `penumbra`, else shadow_samples."""
        if self.p_area[j] <= 0:
            return Row(np.zeros(0, np.int32), np.zeros(0, np.float32), 0.0, 0)
        method = self.s.method
        if not self.occlusion:
            return self._analytic_row(j)
        if method == "raytrace" or all_exact:
            # every receiver gets its exact factor: no hemi-cube, so no aliasing of small sources
            return self._exact_row(j, self._in_front(j, self.alive), direct=penumbra)
        if method == "montecarlo":
            return self._montecarlo_row(j)
        return self._hemicube_row(j, coarse)

    def _scaled(self, j, ids, Fij):
        """Receiver-to-patch factors -> fractions of the patch's flux (reciprocity, free areas)."""
        w = self.area[ids] / self.p_area[j]
        return Fij * (w if Fij.ndim == 1 else w[:, None])

    def _exact_row(self, j, ids, direct=False):
        Fij, Fij_through, rays = self.exact_parts(j, ids, direct=direct)
        F = self._scaled(j, ids, Fij)
        keep = F > 0
        if Fij_through is not None:
            F_through = self._scaled(j, ids, Fij_through)
            keep |= np.any(F_through > 0, axis=1)
            F_through = F_through[keep]
        ids, F = ids[keep], F[keep]
        # closure is decided on the clear part: panes count as the walls they are for the hemi-cube
        total = F.sum()
        scale = 1.0
        # Lambert at each receiver's centre integrates the receiver by the midpoint rule, which is
        # off beside the patch. Where a coarse hemi-cube finds the patch enclosed (every ray hits),
        # the row must sum to 1 exactly (docs/references.md 5.6: closure errors grow as 1/(1-rho)).
        enclosed, black, black_absorbed, r = self._enclosure(j)
        rays += r
        if enclosed and total > 0:
            scale = (1.0 - black) / total
        elif total > 1:   # a last-resort guard: a patch cannot deliver more than it sends
            scale = 1.0 / total
        if Fij_through is not None:
            F = F[:, None] + F_through
        return Row(ids.astype(np.int32), (F * scale).astype(np.float32), black_absorbed if enclosed else 0.0, rays, scale)

    def _enclosure(self, j, resolution=16):
        """(patch j is enclosed, fraction hitting black backs, the part of it they absorb, rays).
        Enclosed: its centre's rays all hit something, but for a few that slip through cracks
        between faces in float32 (a single such ray must not decide, or results would hang on
        rounding). The black back of a window pane absorbs only 1 - its transmittance (per band):
        the rest goes on, and the row's exact factors deliver it beyond."""
        d, m = self.d, self.m
        dirs, w = hemicube.world_directions(resolution, d.p_normal[j], 0.0, self._edge(j))
        o = np.broadcast_to(self.p_origin[j] + m.p_eps[j] * d.p_normal[j], dirs.shape)
        tri, _ = m.caster.intersect(np.ascontiguousarray(o), dirs)
        _, recv, black, ignore = self._classify_hits(j, dirs, tri)
        keep = max(1e-300, 1 - w[ignore].sum())
        missed = float(w[tri < 0].sum()) / keep
        blk = float(w[black].sum()) / keep
        absorbed = blk
        if m.caster.transmissive:
            absorbed = (w[black, None] * (1 - m.caster.tri_tau[tri[black]])).sum(axis=0) / keep
        return missed < 0.005, blk, absorbed, len(dirs)

    def _analytic_row(self, j):
        """No occlusion possible: exact factors to every receiver, no rays. The row is rescaled to
        the patch centre's exact view of all faces (exactly 1 in a closed room)."""
        d = self.d
        ids = self._in_front(j, self.alive)
        Fij, _ = self.exact(j, ids)
        F = self._scaled(j, ids, Fij)
        hit = self.view_of_everything(j)
        total = F.sum()
        scale = hit / total if total > 0 else 1.0
        keep = F > 0
        return Row(ids[keep].astype(np.int32), (F[keep] * scale).astype(np.float32), 0.0, 0, scale)

    def view_of_everything(self, j, k=3):
        """Fraction of patch j's emission that lands on any surface, averaged over k x k points of
        the patch (Lambert to every face piece; exact without occlusion, 1 in a closed room).
        Averaging over the patch, not taking its centre, avoids the proximity bias of docs/references.md 5.1."""
        d = self.d
        if not hasattr(self, "_piece_polys"):
            self._piece_polys = np.array([pc.corners if len(pc.corners) == 4
                                          else np.concatenate([pc.corners, pc.corners[2:3]]) for pc in d.pieces])
        pts = sampling.polygon_points(d.p_verts[j:j + 1], d.p_nv[j:j + 1], k)[0]
        P = self._piece_polys
        n = len(P)
        F = lambert.point_polygon(np.repeat(pts, n, axis=0), np.broadcast_to(d.p_normal[j], (len(pts) * n, 3)),
                                  np.tile(P, (len(pts), 1, 1)))
        return min(1.0, float(F.reshape(len(pts), n).sum(axis=1).mean()))

    def _classify_hits(self, j, dirs, tri):
        """Map ray hits to receiving elements: the front or the back element of the hit geometry."""
        d = self.d
        if self._tri_normal is None:   # per ray triangle, not per geometric element: one gather less
            self._tri_normal = np.ascontiguousarray(d.geom_normal[d.tri_geom])
            self._tri_sides = np.stack([d.geom_front[d.tri_geom], d.geom_back[d.tri_geom]], 1).ravel()
            self._dead = self.area <= 0
        t = np.maximum(tri, 0)
        back = ~(np.einsum("ij,ij->i", dirs, np.take(self._tri_normal, t, axis=0)) < 0)
        elem = np.take(self._tri_sides, 2 * t + back)
        hit = tri >= 0
        black = hit & (elem < 0)
        recv = hit & (elem >= 0)
        ignore = np.zeros_like(hit)
        er = elem[recv]
        ignore[recv] = (d.e_patch[er] == j) | self._dead[er]
        return elem, recv & ~ignore, black, ignore

    def _cast_hemicubes(self, j, R, eyes, rng):
        """Hemi-cubes of resolution R from each eye (just off patch j), weights shared among them:
        (receiving elements, their factors, hit fraction, black fraction, rays, the rays themselves
        for _beyond)."""
        d, m = self.d, self.m
        parts = [hemicube.world_directions(R, d.p_normal[j], rng.uniform(0, 2 * np.pi), self._edge(j)) for _ in eyes]
        if len(eyes) == 1:   # the common case: no copies (the caster makes its own float32 arrays)
            (dirs, w), = parts
            o = np.broadcast_to(eyes[0], dirs.shape)
        else:
            dirs = np.concatenate([p[0] for p in parts])
            w = np.concatenate([p[1] for p in parts]) / len(eyes)
            o = np.repeat(eyes, [len(p[0]) for p in parts], axis=0)
        tri, dist = m.caster.intersect(o, dirs)
        elem, recv, black, ignore = self._classify_hits(j, dirs, tri)
        keep = 1.0 - w[ignore].sum()
        w = w / keep if keep > 0 else w
        ids, F = tally(elem[recv], w[recv], len(self.d.e_area))
        cast = (o, dirs, w, tri, dist, elem, ignore)
        return ids, F, float(w[recv].sum() + w[black].sum()), float(w[black].sum()), len(dirs), cast

    def _beyond(self, j, cast, ids=None, F=None, near=None, F_near=None):
        """What rays that hit window panes first deliver past them, for a row built from those
        rays (hemi-cube, Monte Carlo): each continues with its weight times the transmittance of the
        panes it crosses, per band. A pane passes on in proportion to what the finished row gives
        it (ids, F: near panes get exact factors), so it sends on exactly tau x its own share.
        Near receivers (near, F_near (n,3): exact factors through the panes) replace what these
        rays deliver to them, as they do for rays that hit them first.
        Returns (ids, F (n,3), black (3,)) to add to the row, or None with nothing through a pane."""
        o, dirs, w, tri, dist, elem, ignore = cast
        caster, E = self.m.caster, len(self.d.e_area)
        if not caster.transmissive:
            return None
        r = np.flatnonzero((tri >= 0) & ~ignore & ~caster._opaque[np.maximum(tri, 0)])
        if not r.size and F_near is None:
            return None
        wr = w[r]
        if F is not None:
            e = elem[r]
            seen = e >= 0
            hc = np.bincount(e[seen], weights=wr[seen], minlength=E)
            final = np.zeros(E)
            final[ids] = F
            ratio = np.where(hc > 0, final / np.maximum(hc, 1e-300), 0.0)
            wr = np.where(seen, wr * ratio[np.maximum(e, 0)], wr)
        tau = caster.tri_tau
        # a pane's black back (a one-sided glass solid) absorbs only 1 - tau of what the row counted
        back = elem[r] < 0
        black = -(wr[back, None] * tau[tri[r][back]]).sum(axis=0)
        (k, t, T), _ = caster.follow(o[r], dirs[r], tri[r], dist[r])
        e2, recv2, black2, _ = self._classify_hits(j, dirs[r][k], t)
        W = wr[k, None] * T
        black = black + (W[black2] * (1 - tau[t[black2]])).sum(axis=0)
        if near is not None:
            recv2 &= ~member(e2, near)
        e2, W = np.concatenate([e2[recv2], near if near is not None else []]).astype(np.int64), \
            np.concatenate([W[recv2]] + ([F_near] if F_near is not None else []))
        ids2, inv = np.unique(e2, return_inverse=True)
        F2 = np.stack([np.bincount(inv, weights=W[:, c], minlength=len(ids2)) for c in range(3)], 1)
        return ids2, F2, black

    @staticmethod
    def _with_beyond(row, extra):
        """Add _beyond's delivery to a row: its factors become per band."""
        if extra is None:
            return row
        ids2, F2, black2 = extra
        ids = np.union1d(row.ids, ids2)
        F = np.zeros((len(ids), 3))
        F[np.searchsorted(ids, row.ids)] += per_band(row.F.astype(np.float64))
        F[np.searchsorted(ids, ids2)] += F2
        keep = np.any(F > 0, axis=1)
        row.ids, row.F = ids[keep].astype(np.int32), F[keep].astype(np.float32)
        row.black = row.black + black2
        return row

    def _hemicube_row(self, j, coarse=False):
        d, m, s = self.d, self.m, self.s
        rng = _rng([self.rng_seed, *self._key(j)])
        # a patch that carries little flux gets half the resolution: its error weighs little
        R = max(8, (s.hemicube_resolution // 2) // 2 * 2) if coarse else s.hemicube_resolution
        eyes = self._eyes(j, max(s.hemicube_eyes, s.cluster_eyes) if self.multi[j] else s.hemicube_eyes)
        # several eyes share the pixels (same rays in all): the row averages over the patch
        Re = max(8, int(round(R / np.sqrt(len(eyes)))) // 2 * 2)
        ids_hc, F_hc, hit_frac, black_frac, rays, cast = self._cast_hemicubes(j, Re, eyes, rng)
        # near receivers: exact factors
        near = self._near(j)
        if near.size > NEAR_MAX:
            # a finely tessellated neighbourhood: the nearest receivers get exact factors, the rest
            # the hemi-cube's (the proximity error falls off with distance; the cost must not grow
            # with the modeller's triangles)
            dist = np.linalg.norm(np.take(self.m.rep, near, axis=0) - self.p_origin[j], axis=1)
            near = np.sort(near[np.argsort(dist, kind="stable")[:NEAR_MAX]])
        if not near.size:
            scale = (hit_frac - black_frac) / F_hc.sum() if F_hc.sum() > 0 else 1.0
            keep = F_hc > 0
            ids, F = ids_hc[keep], F_hc[keep] * scale
            return self._with_beyond(Row(ids.astype(np.int32), F.astype(np.float32), black_frac, rays, scale),
                                     self._beyond(j, cast, ids, F))
        Fij, Fij_through, r = self.exact_parts(j, near)
        rays += r
        F_near = self._scaled(j, near, Fij)
        far = ~member(ids_hc, near)
        far_scale = self._far_scale(ids_hc, F_hc, near, F_near, hit_frac - black_frac, far)
        if len(eyes) == 1 and not (0.8 < far_scale < 1.25):
            # strong proximity (a floor under a low table): the centre's view is a poor estimate
            # of what the patch as a whole sees, so look again from four points of the patch
            eyes4 = self._eyes(j, 2)
            if len(eyes4) > 1:
                ids_hc, F_hc, hit_frac, black_frac, r, cast = self._cast_hemicubes(j, R, eyes4, rng)
                rays += r
                far = ~member(ids_hc, near)
                far_scale = self._far_scale(ids_hc, F_hc, near, F_near, hit_frac - black_frac, far)
        target = hit_frac - black_frac
        if 0.5 < far_scale < 2:
            near_scale = 1.0
        else:   # too poor an estimate to carry the correction alone: the whole row shares it
            far_scale = near_scale = target / max(F_near.sum() + F_hc[far].sum(), 1e-300)
        ids = np.concatenate([ids_hc[far], near])
        F = np.concatenate([F_hc[far] * far_scale, F_near * near_scale])
        keep = F > 0
        ids, F = ids[keep], F[keep]
        if Fij_through is not None:   # near receivers behind panes: exact factors through them
            beyond = self._beyond(j, cast, ids, F, near, self._scaled(j, near, Fij_through) * near_scale)
        else:   # no near receiver is lit (none in front, or an opaque scene): far ones still are
            beyond = self._beyond(j, cast, ids, F)
        row = Row(ids.astype(np.int32), F.astype(np.float32), black_frac, rays, far_scale)
        if self.s.near_elements:
            row.near = near_field.resolve(self, j, row.ids, row.F, near)
        return self._with_beyond(row, beyond)

    def _near(self, j):
        """The receivers within near_field patch sizes of patch j, in front of it."""
        d, s = self.d, self.s
        if self._grid is None:
            self._grid = PointGrid(self.m.rep[self.alive], max(float(np.median(s.near_field * d.p_size)), 1e-9))
        return self._in_front(j, self.alive[self._grid.within(self.p_origin[j], s.near_field * d.p_size[j])])

    def mean_near_receivers(self, sample=64):
        """The mean number of near receivers per row (up to NEAR_MAX) over `sample` patches spread
        through the patch list: what a row's exact near field costs, known before any row is built."""
        P = len(self.d.p_area)
        if not P:
            return 0.0
        js = np.unique(np.linspace(0, P - 1, min(sample, P)).astype(int))
        return float(np.mean([min(NEAR_MAX, len(self._near(int(j)))) for j in js]))

    @staticmethod
    def _far_scale(ids_hc, F_hc, near, F_near, target, far=None):
        """The near receivers keep their exact factors; the far ones, seen from the hemi-cube, were
        biased by just what the near ones were (they share the hemisphere), so they absorb the
        difference and the row still sums to the hit fraction. Returns that factor (inf if none).
        far: ~member(ids_hc, near), where the caller has it."""
        far_sum = F_hc[~member(ids_hc, near) if far is None else far].sum()
        rest = target - F_near.sum()
        return rest / far_sum if far_sum > 0 and rest > 0 else np.inf

    def _montecarlo_row(self, j):
        d, m, s = self.d, self.m, self.s
        rng = _rng([self.rng_seed, *self._key(j), 7])
        n = 3 * s.hemicube_resolution ** 2
        # random points on the patch (free elements, by area), cosine-distributed directions
        elems = self.senders[j]
        pick = rng.choice(elems, size=n, p=self.area[elems] / self.area[elems].sum())
        o = _random_points(d.e_verts[pick], d.e_nv[pick], rng) + (m.eps[pick, None] * d.e_normal[pick])
        u1, u2 = rng.random(n), rng.random(n)
        r, phi = np.sqrt(u1), 2 * np.pi * u2
        t1, t2, nn = hemicube.frame(d.p_normal[j], 0.0, self._edge(j))
        dirs = (r * np.cos(phi))[:, None] * t1 + (r * np.sin(phi))[:, None] * t2 + np.sqrt(1 - u1)[:, None] * nn
        tri, dist = m.caster.intersect(o, dirs)
        elem, recv, black, ignore = self._classify_hits(j, dirs, tri)
        w = np.full(n, 1.0 / max(1, n - ignore.sum()))
        ids, F = tally(elem[recv], w[recv], len(self.d.e_area))
        row = Row(ids.astype(np.int32), F.astype(np.float32), float(w[black].sum()), n)
        return self._with_beyond(row, self._beyond(j, (o, dirs, w, tri, dist, elem, ignore)))


def _random_points(verts, nv, rng):
    n = len(verts)
    u, v = rng.random(n), rng.random(n)
    quad = nv == 4
    # bilinear for quads; folded uniform triangle sampling for triangles
    pq = ((1 - u) * (1 - v))[:, None] * verts[:, 0] + (u * (1 - v))[:, None] * verts[:, 1] \
        + (u * v)[:, None] * verts[:, 2] + ((1 - u) * v)[:, None] * verts[:, 3]
    fold = u + v > 1
    a, b = np.where(fold, 1 - u, u), np.where(fold, 1 - v, v)
    pt = verts[:, 0] + a[:, None] * (verts[:, 1] - verts[:, 0]) + b[:, None] * (verts[:, 2] - verts[:, 0])
    return np.where(quad[:, None], pq, pt)

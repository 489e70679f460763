"""Lightmaps: the solution evaluated per texel on unwrapped UVs, dilated and stitched at seams.

    uw = unwrap.unwrap(vertices, polygons, regions, texel_density=64)
    lm = lightmap.bake(result, uw, vertices, faces, side=+1, quantity="radiance")
    lm.image (H,W,3) float32, row 0 at v = 0 (Blender's bottom row); lm.covered, lm.filled ...

Each texel whose centre lies in a UV triangle is evaluated at its own world position (Result.evaluate:
direct light exact at the point, indirect interpolated smoothly). Where visibility or the value
changes within a texel's neighbourhood (a resting box's outline, a shadow edge) the texel is
supersampled over its footprint (k x k points clipped to its triangle) and averages only the visible
samples, so a texel half under a box takes its value from its visible half and nothing leaks.
Texels just outside a chart (the ring that bilinear lookups at a chart's edge fetch) are evaluated at
the nearest point of the chart; the rest of the padding is dilated from the chart's own texels, and
whatever is left (space between charts) is filled by pull-push so mip-maps never fetch black.
Seams: matching world-space edges of different charts are sampled and the texels under them are
adjusted by a small least-squares solve so that bilinear lookups on both sides agree."""
import time
from dataclasses import dataclass, field

import numpy as np

from .errors import RadiosityError
from .stages import row_bands, run

_NEIGHBOURS = [(-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)]
STEP_SECONDS = 0.08   # the work between two yields of iter_bake (a UI redraws in between)
# The steps over the whole image (supersampling flags, the ring, dilation, pull-push, the final
# clamp) run in bands of rows of at most this many texels, yielding between two bands: a 4096 x
# 4096 image is 16 M texels, and one pass over all of it takes seconds (benchmarks/lightmap_steps.py)
BAND_TEXELS = 1 << 16


@dataclass
class Lightmap:
    image: np.ndarray         # (H,W,3) float32, linear, row 0 = v 0
    covered: np.ndarray       # (H,W) bool: texel centre inside a UV triangle (evaluated)
    visible: np.ndarray       # (H,W) float: visible share of the texel's samples (0 where buried)
    ring: np.ndarray          # (H,W) bool: evaluated at the nearest point of its chart
    filled: np.ndarray        # (H,W) bool: holds a value (all True after dilation)
    chart: np.ndarray         # (H,W) int: chart of each texel (-1 in the space between charts)
    quantity: str
    seams: "Seams | None" = None
    stats: dict = field(default_factory=dict)

    @property
    def valid(self):
        """Validity mask: texels that carry the solution itself (covered and at least partly visible)."""
        return self.covered & (self.visible > 0)


@dataclass
class Seams:
    """Sample points along world-space edges shared by two charts (or two sides of one chart's
    cut): pixel coordinates on each side, their world points, faces and sides."""
    xa: np.ndarray   # (S,2) pixel coordinates (u*W, v*H) on side a
    xb: np.ndarray   # (S,2) on side b
    world: np.ndarray  # (S,3)
    normal_a: np.ndarray  # (S,3) unit normal of side a's triangle
    tri_a: np.ndarray
    tri_b: np.ndarray
    edge: np.ndarray  # (S,) which seam edge each sample belongs to
    part_a: np.ndarray = None  # (S,) which unwrap (object, image) side a lies in (0 for one unwrap)
    part_b: np.ndarray = None


# -- rasterisation --------------------------------------------------------------------------------
def _tri_pixels(uw):
    W, H = uw.size
    return uw.uv[uw.triangles] * np.array([W, H], np.float64)   # (T,3,2)


def _bary(p, a, b, c):
    """Barycentric coordinates of 2-D points p (N,2) in triangles (N,3 corners)."""
    v0, v1, v2 = b - a, c - a, p - a
    d = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / d
        l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / d
    return np.stack([1 - l1 - l2, l1, l2], axis=1)


def rasterize(uw, chunk=2_000_000, skip=None):
    """All (texel, triangle) pairs whose texel centre lies in the UV triangle (edges inclusive),
    leaving out triangles marked in `skip`. Returns texel flat indices (j*W + i), triangle ids and
    barycentric coordinates."""
    out = list(_raster_chunks(uw, chunk, skip))
    if not out:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
    return tuple(np.concatenate(a) for a in zip(*out))


def _raster_chunks(uw, chunk, skip):
    """Generator of rasterize's (texels, triangles, barycentrics), a chunk of box texels at a time."""
    W, H = uw.size
    P = _tri_pixels(uw)
    if skip is not None:
        P = np.where(np.asarray(skip, bool)[:, None, None], np.inf, P)
    lo = np.clip(np.ceil(P.min(axis=1) - 0.5), 0, [W - 1, H - 1]).astype(np.int64)
    hi = np.clip(np.floor(P.max(axis=1) - 0.5), -1, [W - 1, H - 1]).astype(np.int64)
    nx = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0)
    ny = np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    n = nx * ny
    cum = np.cumsum(n)
    total = int(cum[-1]) if len(cum) else 0
    start = cum - n
    chunk = max(int(chunk), 1)
    for g0 in range(0, total, chunk):
        # box texels g0.. in triangle order, each triangle's in row order (k)
        g = np.arange(g0, min(g0 + chunk, total), dtype=np.int64)
        tri = np.searchsorted(cum, g, side="right")
        k = g - start[tri]
        i = lo[tri, 0] + k % nx[tri]
        j = lo[tri, 1] + k // nx[tri]
        c = np.stack([i + 0.5, j + 0.5], axis=1)
        b = _bary(c, P[tri, 0], P[tri, 1], P[tri, 2])
        inside = np.all(b >= -1e-9, axis=1)
        yield (j * W + i)[inside], tri[inside], b[inside]


def _iter_texels(uw, skip=None, chunk=1 << 17):
    """Generator (yields between bounded steps), returns (texels, triangles, barycentrics): each
    covered texel once, in texel order, with the first of rasterize's pairs that covers it, as
    np.unique(rasterize's texels, return_index=True) picks, without a pass over all the pairs at once
    (tens of millions on a full 4096 x 4096 page)."""
    W, H = uw.size
    claimed = np.zeros(H * W, bool)
    tri_at = np.empty(H * W, np.int64)       # read only where claimed
    bary_at = np.empty((H * W, 3))
    for t, tri, b in _raster_chunks(uw, chunk, skip):
        u, first = np.unique(t, return_index=True)
        keep = first[~claimed[u]]           # the chunk's first pair of a texel no earlier chunk had
        claimed[t[keep]] = True
        tri_at[t[keep]], bary_at[t[keep]] = tri[keep], b[keep]
        yield None
    n = int(np.count_nonzero(claimed))
    texel, tri, bary = np.empty(n, np.int64), np.empty(n, np.int64), np.empty((n, 3))
    k = 0
    for r0, r1 in _bands(H, W):
        idx = np.flatnonzero(claimed[r0 * W:r1 * W]) + r0 * W
        texel[k:k + len(idx)], tri[k:k + len(idx)], bary[k:k + len(idx)] = idx, tri_at[idx], bary_at[idx]
        k += len(idx)
        yield None
    return texel, tri, bary


def texel_points(uw, vertices, skip=None):
    """World positions of the texel centres that lie in UV triangles: (texel flat index (j*W + i),
    triangle, polygon, world point (N,3)), one row per covered texel."""
    texel, tri, bary = rasterize(uw, skip=skip)
    texel, first = np.unique(texel, return_index=True)
    tri, bary = tri[first], bary[first]
    world = np.asarray(vertices, np.float64)[uw.corner_vertex][uw.triangles]
    return texel, tri, uw.tri_polygon[tri], np.einsum("nk,nkd->nd", bary, world[tri])


def _closest_on_triangles(p, a, b, c):
    """Closest point (2-D) of p on triangles abc, as barycentric coordinates."""
    bary = _bary(p, a, b, c)
    inside = np.all(bary >= 0, axis=1)
    best = np.full(len(p), np.inf)
    out = bary.copy()
    corners = (a, b, c)
    for k in range(3):
        s, e = corners[k], corners[(k + 1) % 3]
        d = e - s
        L = np.maximum((d * d).sum(1), 1e-30)
        t = np.clip(((p - s) * d).sum(1) / L, 0, 1)
        q = s + t[:, None] * d
        dist = ((p - q) ** 2).sum(1)
        better = (dist < best) & ~inside
        best = np.where(better, dist, best)
        w = np.zeros((len(p), 3))
        w[:, k] = 1 - t
        w[:, (k + 1) % 3] = t
        out[better] = w[better]
    best[inside] = 0.0
    return out, best


# -- evaluation -----------------------------------------------------------------------------------
def _per_triangle(uw, faces, side, tri_faces, tri_sides):
    """Core face and side of each triangle of the unwrap, from per-polygon or per-triangle values."""
    P, T = len(uw.corner_start) - 1, len(uw.triangles)
    if tri_faces is not None:
        tf = np.asarray(tri_faces, np.int64).reshape(-1)
        if tf.size != T:
            raise RadiosityError(f"lightmap: {tf.size} triangle faces for {T} triangles")
    else:
        pf = np.asarray(faces, np.int64).reshape(-1)
        if pf.size != P:
            raise RadiosityError(f"lightmap: {pf.size} face ids for {P} polygons")
        tf = pf[uw.tri_polygon]
    if tri_sides is not None:
        ts = np.asarray(tri_sides, np.int64).reshape(-1)
    else:
        ps = np.asarray(side, np.int64).reshape(-1)
        if ps.size == 1:
            ps = np.repeat(ps, P)
        if ps.size != P:
            raise RadiosityError(f"lightmap: {ps.size} sides for {P} polygons")
        ts = ps[uw.tri_polygon]
    if ts.size != T or not np.all(np.abs(ts) == 1):
        raise RadiosityError("lightmap: side must be +1 or -1 (one value, one per polygon or per triangle)")
    return tf, ts


def _next_size(size, took, floor=1):
    """The next chunk's size, aiming at half of STEP_SECONDS (growing or shrinking at most 4x)."""
    return max(int(np.clip(size * 0.5 * STEP_SECONDS / max(took, 1e-4), size / 4, size * 4)), floor)


class _Evaluator:
    def __init__(self, result, uw, vertices, tri_face, tri_side, quantity):
        self.result, self.quantity = result, quantity
        self.world = np.asarray(vertices, np.float64)[uw.corner_vertex][uw.triangles]   # (T,3,3)
        self.tri_face, self.tri_side = tri_face, tri_side
        self.points = 0
        self._since = time.perf_counter()

    def due(self):
        """True once STEP_SECONDS have passed since the last True (time for the caller to yield)."""
        now = time.perf_counter()
        if now - self._since >= STEP_SECONDS:
            self._since = now
            return True
        return False

    def chunks(self, tri, bary, progress=(0.0, 1.0), gather=True):
        """Generator: evaluate in chunks sized to take about STEP_SECONDS each, yielding the
        fraction done mapped into `progress` (lo, hi) between chunks; returns (values, visible)."""
        lo, hi = progress
        n = len(tri)
        vals, vis = np.zeros((n, 3)), np.zeros(n, bool)
        s, size = 0, 256
        while s < n:
            e = min(n, s + size)
            t = time.perf_counter()
            vals[s:e], vis[s:e] = self(tri[s:e], bary[s:e], gather)
            size = _next_size(size, time.perf_counter() - t, floor=64)
            s = e
            yield lo + (hi - lo) * s / n
        return vals, vis

    def __call__(self, tri, bary, gather=True):
        pts = np.einsum("nk,nkd->nd", bary, self.world[tri])
        vals = np.zeros((len(tri), 3))
        vis = np.zeros(len(tri), bool)
        for s in (1, -1):
            sel = np.flatnonzero(self.tri_side[tri] == s)
            if sel.size:
                v, ok = self.result.evaluate(pts[sel], self.tri_face[tri[sel]], side=s, quantity=self.quantity,
                                             gather=gather)
                vals[sel], vis[sel] = v, ok
        self.points += len(tri)
        return vals, vis


def _shift(a, dx, dy, fill):
    """a shifted so that out[j, i] = a[j + dy, i + dx] (fill outside)."""
    H, W = a.shape[:2]
    out = np.full_like(a, fill)
    ys, yd = (slice(dy, H), slice(0, H - dy)) if dy >= 0 else (slice(0, H + dy), slice(-dy, H))
    xs, xd = (slice(dx, W), slice(0, W - dx)) if dx >= 0 else (slice(0, W + dx), slice(-dx, W))
    out[yd, xd] = a[ys, xs]
    return out


def _luminance(v):
    return v @ np.array([0.2126, 0.7152, 0.0722])


def bake(result, uw, vertices, faces=None, side=+1, quantity="radiance", samples=3, adaptive=True,
         contrast=0.1, dilate=True, stitch=True, seam_angle=30.0, stitch_weight=0.05,
         tri_faces=None, tri_sides=None, carry=True):
    """Evaluate a lightmap for one unwrap. `vertices` are the world-space positions given to the
    scene (scene units), `faces` the global face id of each polygon (from Scene.add_mesh), `side`
    +1/-1 per polygon (back sides of two-sided faces are polygons of their own); or `tri_faces` and
    `tri_sides` per triangle of the unwrap (when the scene's faces are the caller's triangles;
    triangles with face -1, left out of the solve, are not rasterised). `samples` k gives k x k
    footprint samples where supersampling is needed (everywhere if adaptive=False). carry: where
    the result gathers, footprint samples take the gather's difference from their texel's centre
    instead of gathering themselves (False: a gather at each sample).
    The whole of iter_bake at once."""
    return run(iter_bake(result, uw, vertices, faces=faces, side=side, quantity=quantity, samples=samples,
                         adaptive=adaptive, contrast=contrast, dilate=dilate, stitch=stitch,
                         seam_angle=seam_angle, stitch_weight=stitch_weight, tri_faces=tri_faces,
                         tri_sides=tri_sides, carry=carry))


def iter_bake(result, uw, vertices, faces=None, side=+1, quantity="radiance", samples=3, adaptive=True,
              contrast=0.1, dilate=True, stitch=True, seam_angle=30.0, stitch_weight=0.05,
              tri_faces=None, tri_sides=None, carry=True):
    """bake() as a generator, for a UI that must stay live: it yields the fraction done (0..1)
    between steps of about STEP_SECONDS of work (texels are evaluated in chunks) and returns the
    Lightmap (StopIteration.value; run() does that)."""
    if quantity not in ("radiance", "irradiance", "indirect"):
        raise RadiosityError(f"lightmap: quantity {quantity!r} is not radiance, irradiance or indirect")
    t0 = time.perf_counter()
    W, H = uw.size
    tri_face, tri_side = _per_triangle(uw, faces, side, tri_faces, tri_sides)
    ev = _Evaluator(result, uw, vertices, tri_face, tri_side, quantity)
    texel, tri, bary = yield from _forward(_iter_texels(uw, skip=tri_face < 0), 0.0)
    tri_chart = uw.chart[uw.tri_polygon]
    t_raster = time.perf_counter() - t0
    yield 0.05

    img = np.zeros((H * W, 3))
    vis = np.zeros(H * W)
    covered = np.zeros(H * W, bool)
    chart = np.full(H * W, -1, np.int64)
    owner = np.full(H * W, -1, np.int64)
    for k0 in range(0, len(texel), 4 * BAND_TEXELS):     # scattered a slice at a time
        t, tr = texel[k0:k0 + 4 * BAND_TEXELS], tri[k0:k0 + 4 * BAND_TEXELS]
        covered[t], chart[t], owner[t] = True, tri_chart[tr], tr
        yield 0.05
    P = _tri_pixels(uw)

    # pass 1: texel centres (one point first: the solution builds its interpolation on first use)
    if len(tri):
        ev(tri[:1], bary[:1])
        yield 0.05
    v, ok = yield from ev.chunks(tri, bary, (0.05, 0.5))
    for k0 in range(0, len(texel), 4 * BAND_TEXELS):
        t = texel[k0:k0 + 4 * BAND_TEXELS]
        img[t], vis[t] = v[k0:k0 + 4 * BAND_TEXELS], ok[k0:k0 + 4 * BAND_TEXELS]
        yield 0.5
    # pass 2: supersample the footprint where visibility or value changes nearby
    k = max(int(samples), 1)
    if k > 1:
        if adaptive:
            flag = yield from _forward(_iter_flags(covered.reshape(H, W), vis.reshape(H, W),
                                                   img.reshape(H, W, 3), contrast), 0.5)
            redo = np.flatnonzero(flag.reshape(-1)[texel])
            yield 0.5
        else:
            redo = np.arange(len(texel))
        off = (np.arange(k) + 0.5) / k - 0.5
        ox, oy = np.meshgrid(off, off)
        ox, oy = ox.reshape(-1), oy.reshape(-1)
        if k % 2:
            keep = ~((ox == 0) & (oy == 0))   # the centre is already evaluated
            ox, oy = ox[keep], oy[keep]
        # Where the result gathers the indirect light at each point, the footprint samples interpolate
        # it between elements and take on the difference the gather made at their texel's centre:
        # the direct light (exact at every sample) is what they are for, and a gather at each of a
        # texel's samples would cost 8 times its centre's rays. (The ring texels around a chart gather
        # themselves: on a chart's border a room's corner bends the indirect light within a texel,
        # where the next centre's difference does not carry over: docs/scale.md, 'The final gather'.)
        carry = carry and bool(getattr(result, "gathers", False)) and redo.size > 0
        if carry:
            vi, _ = yield from ev.chunks(tri[redo], bary[redo], (0.5, 0.55), gather=False)
            delta = np.zeros((H * W, 3))
            R = texel[redo]
            delta[R] = np.where(vis[R, None] > 0, img[R] - vi, 0.0)
        if redo.size:
            # slices of texels: their sample points are made, evaluated and summed one slice at a time
            num = np.zeros((H * W, 3))
            cnt = np.zeros(H * W)
            tot = np.zeros(H * W)
            per, s0 = max(1, 256 // len(ox)), 0
            while s0 < redo.size:
                part = redo[s0:s0 + per]
                t_slice = time.perf_counter()
                t_r = np.repeat(texel[part], len(ox))
                tr = np.repeat(tri[part], len(ox))
                c = np.stack([t_r % W + 0.5 + np.tile(ox, part.size), t_r // W + 0.5 + np.tile(oy, part.size)], axis=1)
                b = _bary(c, P[tr, 0], P[tr, 1], P[tr, 2])
                inside = np.all(b >= -1e-9, axis=1)
                t_in = t_r[inside]
                sv, sok = ev(tr[inside], b[inside], gather=not carry)
                if carry:
                    sv = sv + delta[t_in]
                w = sok.astype(np.float64)
                np.add.at(num, t_in, sv * w[:, None])
                np.add.at(cnt, t_in, w)
                np.add.at(tot, t_in, 1.0)
                s0 += part.size
                per = _next_size(per, time.perf_counter() - t_slice)
                if ev.due():
                    yield 0.55 + 0.25 * s0 / redo.size
            R = texel[redo]
            centre_ok = vis[R]
            num[R] += img[R] * centre_ok[:, None]
            cnt[R] += centre_ok
            tot[R] += 1
            img[R] = np.where(cnt[R, None] > 0, num[R] / np.maximum(cnt[R], 1)[:, None], 0.0)
            vis[R] = cnt[R] / tot[R]
    supersampled = int(redo.size) if k > 1 else 0
    t_eval = time.perf_counter() - t0 - t_raster

    # ring: texels next to a chart, evaluated at the nearest point of the triangles next to them
    cand = yield from _forward(_iter_ring(covered.reshape(H, W), owner.reshape(H, W)), 0.8)
    ring_done = np.zeros(H * W, bool)
    yield 0.8
    if cand:
        # the (texel, triangle) pairs once each, in the order of (texel, triangle)
        n_tri = max(len(uw.triangles), 1)
        cand = np.concatenate(cand)
        key = np.unique(cand[:, 0] * n_tri + cand[:, 1])
        if len(key):
            rt, rtri = key // n_tri, key % n_tri
            pc = np.stack([rt % W + 0.5, rt // W + 0.5], axis=1)
            rb, dist = _closest_on_triangles(pc, P[rtri, 0], P[rtri, 1], P[rtri, 2])
            order = np.lexsort((dist, rt))
            rt, rtri, rb = rt[order], rtri[order], rb[order]
            u, first = np.unique(rt, return_index=True)
            rtri, rb = rtri[first], rb[first]
            rv, rok = yield from ev.chunks(rtri, np.clip(rb, 0, 1), (0.8, 0.9))
            img[u[rok]] = rv[rok]
            chart[u] = tri_chart[rtri]
            ring_done[u[rok]] = True
    filled = (covered & (vis > 0)) | ring_done
    buried = covered & (vis == 0)
    t_ring = time.perf_counter() - t0 - t_raster - t_eval

    img = img.reshape(H, W, 3)
    filled = filled.reshape(H, W)
    chart = chart.reshape(H, W)
    if dilate:
        fixed = filled | buried.reshape(H, W)     # buried texels stay dark (they are under something)
        yield from _forward(_iter_dilate(img, fixed, chart, passes=max(uw.padding, 1) + 1), 0.91)
        yield 0.93
    seams = find_seams(uw, vertices, tri_side, seam_angle, skip=tri_face < 0)
    yield 0.95
    seam_before = None
    if stitch and seams is not None and len(seams.xa):
        seam_before = float(seam_jumps([img], seams).max())
        _stitch_images([img], seams, weight=stitch_weight, blocked=[buried.reshape(H, W)])
        yield 0.96
    if dilate:
        # redo the outer padding from the stitched texels, then fill the space between charts
        keep = filled | buried.reshape(H, W)
        inner = _footprint_mask(seams, W, H) if seams is not None else np.zeros((H, W), bool)
        keep |= inner & (chart >= 0)
        fixed = keep.copy()
        for r0, r1 in _bands(H, W):
            img[r0:r1][~fixed[r0:r1]] = 0.0
            yield 0.96
        yield from _forward(_iter_dilate(img, fixed, chart, passes=max(uw.padding, 1) + 1), 0.97)
        yield 0.98
        yield from _forward(_iter_pull_push(img, fixed), 0.98)
        filled_all = np.ones((H, W), bool)
    else:
        filled_all = filled | buried.reshape(H, W)
    img = yield from _forward(_iter_finite(img), 0.99)
    el = time.perf_counter() - t0
    stats = {"texels": int(covered.sum()), "ring_texels": int(ring_done.sum()), "supersampled": supersampled,
             "buried_texels": int(buried.sum()), "points": ev.points, "seconds": el,
             "raster_seconds": t_raster, "eval_seconds": t_eval + t_ring,
             "texels_per_second": (covered.sum() + ring_done.sum()) / max(t_eval + t_ring, 1e-9),
             "seam_samples": 0 if seams is None else len(seams.xa), "seam_jump_before": seam_before}
    if seams is not None and len(seams.xa):
        stats["seam_jump_after"] = float(seam_jumps([img], seams).max())
    return Lightmap(image=img, covered=covered.reshape(H, W), visible=vis.reshape(H, W), ring=ring_done.reshape(H, W),
                    filled=filled_all, chart=chart, quantity=quantity, seams=seams, stats=stats)


# -- dilation -------------------------------------------------------------------------------------
def _dilate_charts(img, filled, chart, passes):
    """Fill unfilled texels from filled 8-neighbours of one chart (the first found), `passes` rings."""
    run(_iter_dilate(img, filled, chart, passes))


def _iter_dilate(img, filled, chart, passes, rows=None):
    """_dilate_charts as a generator: each ring in bands of rows (yielding (r0, r1) after each),
    every band read from the ring before and the ring's new texels set at its end, as one pass
    over the whole image would. Only the texels of the ring (unfilled, next to a filled one) are
    visited: a page of 16 M texels has a few hundred thousand of them."""
    H, W = filled.shape
    for _ in range(passes):
        if filled.all():
            break
        updates = []
        for r0, r1 in _bands(H, W, rows):
            a, b, inner = _halo(r0, r1, H)
            fb = filled[a:b]
            near = np.zeros((r1 - r0, W), bool)
            for dx, dy in _NEIGHBOURS:
                near |= _shift(fb, dx, dy, False)[inner]
            jj, ii = np.nonzero(near & ~filled[r0:r1])
            if len(jj):
                jj = jj + r0
                pick = np.full(len(jj), -1, np.int64)
                seen = []
                for dx, dy in _NEIGHBOURS:      # out[j, i] reads a[j + dy, i + dx], as _shift
                    y, x = jj + dy, ii + dx
                    inside = (y >= 0) & (y < H) & (x >= 0) & (x < W)
                    y, x = np.where(inside, y, 0), np.where(inside, x, 0)
                    f = inside & filled[y, x]
                    c = np.where(inside, chart[y, x], -1)
                    pick = np.where((pick < 0) & f & (c >= 0), c, pick)
                    seen.append((y, x, f, c))
                num = np.zeros((len(jj), 3))
                cnt = np.zeros(len(jj))
                for y, x, f, c in seen:
                    m = f & (c == pick) & (pick >= 0)
                    num[m] += img[y[m], x[m]]
                    cnt += m
                new = cnt > 0
                updates.append((jj[new], ii[new], num[new] / cnt[new][:, None], pick[new]))
            yield r0, r1
        for jj, ii, values, pick in updates:
            img[jj, ii] = values
            chart[jj, ii] = np.where(chart[jj, ii] < 0, pick, chart[jj, ii])
            filled[jj, ii] = True


def _pull_push(img, filled):
    """Fill every unfilled texel smoothly from the filled ones (a mip pyramid down and up)."""
    run(_iter_pull_push(img, filled))


def _iter_pull_push(img, filled, rows=None):
    """_pull_push as a generator: each level of the pyramid made, and each filled in, in bands of
    rows (yielding (r0, r1, width) of the level after each)."""
    H, W = filled.shape
    if filled.all() or not filled.any():
        return
    rows = rows and rows + rows % 2        # even: a band's rows pair up into the level below

    def half(h, w, take):
        """The next level (h2, w2): sums of 2 x 2 texels of the level whose rows take(a, b) gives."""
        h2, w2 = (h + 1) // 2, (w + 1) // 2
        vs, ws = np.zeros((h2, w2, 3)), np.zeros((h2, w2))
        for r0, r1 in _bands(h, w, rows, even=True):
            v, wt = take(r0, r1)
            n = r1 - r0
            vp, wp = np.zeros(((n + 1) // 2 * 2, w2 * 2, 3)), np.zeros(((n + 1) // 2 * 2, w2 * 2))
            vp[:n, :w], wp[:n, :w] = v, wt
            vs[r0 // 2:(r1 + 1) // 2] = vp.reshape(-1, 2, w2, 2, 3).sum(axis=(1, 3))
            ws[r0 // 2:(r1 + 1) // 2] = wp.reshape(-1, 2, w2, 2).sum(axis=(1, 3))
            yield r0, r1, w
        return vs, ws

    def base(r0, r1):
        f = filled[r0:r1]
        return img[r0:r1] * f[..., None], f.astype(np.float64)

    levels = [(yield from half(H, W, base))]
    while max(levels[-1][1].shape) > 1:
        v, w = levels[-1]
        levels.append((yield from half(*w.shape, lambda r0, r1, v=v, w=w: (v[r0:r1], w[r0:r1]))))
    # push: each level's empty texels take the coarser level's average
    colour = None
    for v, w in reversed(levels):
        c = np.zeros(v.shape)
        for r0, r1 in _bands(*w.shape, rows, even=True):
            wb = w[r0:r1]
            with np.errstate(invalid="ignore", divide="ignore"):
                cb = np.where(wb[..., None] > 0, v[r0:r1] / np.maximum(wb, 1e-300)[..., None], 0.0)
            if colour is not None:
                up = np.repeat(np.repeat(colour[r0 // 2:(r1 + 1) // 2], 2, axis=0), 2, axis=1)[:r1 - r0, :cb.shape[1]]
                cb = np.where(wb[..., None] > 0, cb, up)
            c[r0:r1] = cb
            yield r0, r1, cb.shape[1]
        colour = c
    # the image's own level: its filled texels stay, the others take the first level's average
    for r0, r1 in _bands(H, W, rows, even=True):
        up = np.repeat(np.repeat(colour[r0 // 2:(r1 + 1) // 2], 2, axis=0), 2, axis=1)[:r1 - r0, :W]
        empty = ~filled[r0:r1]
        img[r0:r1][empty] = up[empty]
        yield r0, r1, W


def _iter_flags(cov2, vis2, img, contrast, rows=None):
    """Generator (yields (r0, r1) after each band of rows), returns the (H,W) mask of covered
    texels to supersample: at a chart's border (the footprint is clipped) and where the visibility
    or the value changes from a covered neighbour."""
    H, W = cov2.shape
    flag = np.zeros((H, W), bool)
    for r0, r1 in _bands(H, W, rows):
        a, b, inner = _halo(r0, r1, H)
        cb, vb, lum = cov2[a:b], vis2[a:b], _luminance(img[a:b])
        f = np.zeros(cb.shape, bool)
        for dx, dy in _NEIGHBOURS:
            c = _shift(cb, dx, dy, False)
            f |= cb & ~c                                  # chart border: footprint clipped
            nv = _shift(vb, dx, dy, 0.0)
            f |= cb & c & (nv != vb)
            nl = _shift(lum, dx, dy, 0.0)
            f |= cb & c & (np.abs(nl - lum) > contrast * np.maximum(np.maximum(nl, lum), 1e-12))
        flag[r0:r1] = f[inner]
        yield r0, r1
    return flag


def _iter_ring(cov2, owner2, rows=None):
    """Generator (yields (r0, r1) after each band), returns the (texel, triangle) candidates of the
    ring: an uncovered texel and the triangle of each covered 8-neighbour, as (n,2) arrays."""
    H, W = cov2.shape
    cand = []
    for r0, r1 in _bands(H, W, rows):
        a, b, inner = _halo(r0, r1, H)
        free = ~cov2[r0:r1]
        index = np.arange(r0 * W, r1 * W, dtype=np.int64).reshape(r1 - r0, W)
        for dx, dy in _NEIGHBOURS:
            nb_owner = _shift(owner2[a:b], dx, dy, -1)[inner]
            sel = free & (nb_owner >= 0)
            if sel.any():
                cand.append(np.stack([index[sel], nb_owner[sel]], axis=1))
        yield r0, r1
    return cand


def _iter_finite(img, rows=None):
    """Generator (yields (r0, r1) after each band), returns img as float32, negative and
    non-finite values set to 0."""
    H, W = img.shape[:2]
    out = np.empty(img.shape, np.float32)
    for r0, r1 in _bands(H, W, rows):
        out[r0:r1] = np.nan_to_num(np.maximum(img[r0:r1], 0.0), nan=0.0, posinf=0.0, neginf=0.0)
        yield r0, r1
    return out


def _bands(H, W, rows=None, even=False):
    """stages.row_bands at this module's BAND_TEXELS."""
    return row_bands(H, W, BAND_TEXELS, rows, even)


def _halo(r0, r1, H):
    """The rows a band reads (one more on each side, within the image) and, within them, the
    band's own: (a, b, slice)."""
    a, b = max(r0 - 1, 0), min(r1 + 1, H)
    return a, b, slice(r0 - a, r1 - a)


def _forward(steps, value):
    """Generator: yield `value` for each step of a sub-generator; return its value."""
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value
        yield value


# -- seams ----------------------------------------------------------------------------------------
def _no_seams():
    z2, z3, zi = np.zeros((0, 2)), np.zeros((0, 3)), np.zeros(0, np.int64)
    return Seams(xa=z2, xb=z2.copy(), world=z3, normal_a=z3.copy(), tri_a=zi, tri_b=zi.copy(), edge=zi.copy(),
                 part_a=zi.copy(), part_b=zi.copy())


def find_seams(uw, vertices, tri_side=+1, seam_angle=30.0, spacing=0.5, skip=None):
    """Seam edges of one unwrap: triangle edges that meet in world space (same endpoints, same side,
    normals within `seam_angle` degrees) but lie apart in UV space. Sampled every `spacing` texels.
    `tri_side` is +1/-1 per triangle (or one value)."""
    return find_seams_between([(uw, vertices, tri_side, skip)], seam_angle, spacing)


def find_seams_between(parts, seam_angle=30.0, spacing=0.5, only_across=False):
    """Seams within and between several unwraps (one per object, each its own image): `parts` is a
    list of (unwrap, vertices, tri_side, skip). Edges of different parts that meet in world space are
    seams (they always lie in different images); with only_across, seams inside one part are left out."""
    worlds, pix, sides, part, tri_local = [], [], [], [], []
    for k, (uw, vertices, tri_side, skip) in enumerate(parts):
        V = np.asarray(vertices, np.float64)
        T = uw.triangles
        w = V[uw.corner_vertex][T]
        ts = np.asarray(tri_side, np.int64).reshape(-1)
        if ts.size == 1:
            ts = np.repeat(ts, len(T))
        keep = np.ones(len(T), bool) if skip is None else ~np.asarray(skip, bool)
        worlds.append(w[keep])
        pix.append((uw.uv[T] * np.array(uw.size, np.float64))[keep])
        sides.append(ts[keep])
        part.append(np.full(int(keep.sum()), k))
        tri_local.append(np.flatnonzero(keep))
    world = np.concatenate(worlds) if worlds else np.zeros((0, 3, 3))
    if not len(world):
        return _no_seams()
    pix, tside, part, tri_local = (np.concatenate(a) for a in (pix, sides, part, tri_local))
    n = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0])
    ln = np.linalg.norm(n, axis=1)
    nrm = n / np.maximum(ln, 1e-300)[:, None]
    flat = world.reshape(-1, 3)
    ext = max(np.ptp(flat, axis=0).max(), 1e-12)
    q = np.round(flat / (ext * 1e-7)).astype(np.int64)
    _, vid = np.unique(q, axis=0, return_inverse=True)    # corners welded by position
    vid = vid.reshape(-1)
    T = len(world)
    E = np.concatenate([np.stack([np.arange(T), np.full(T, a), np.full(T, b)], axis=1)
                        for a, b in ((0, 1), (1, 2), (2, 0))])
    va, vb = vid[E[:, 0] * 3 + E[:, 1]], vid[E[:, 0] * 3 + E[:, 2]]
    lo, hi = np.minimum(va, vb), np.maximum(va, vb)
    good = (ln[E[:, 0]] > 0) & (lo != hi)
    E, lo, hi = E[good], lo[good], hi[good]
    key = np.stack([lo, hi, tside[E[:, 0]]], axis=1)
    order = np.lexsort((key[:, 2], key[:, 1], key[:, 0]))
    E, key = E[order], key[order]
    pairs = np.flatnonzero(np.all(key[1:] == key[:-1], axis=1))
    if not pairs.size:
        return _no_seams()
    ea, eb = E[pairs], E[pairs + 1]
    ta, tb = ea[:, 0], eb[:, 0]
    flip = vid[tb * 3 + eb[:, 1]] != vid[ta * 3 + ea[:, 1]]     # orient b's ends like a's
    b0 = np.where(flip, eb[:, 2], eb[:, 1])
    b1 = np.where(flip, eb[:, 1], eb[:, 2])
    ua0, ua1 = pix[ta, ea[:, 1]], pix[ta, ea[:, 2]]
    ub0, ub1 = pix[tb, b0], pix[tb, b1]
    across = part[ta] != part[tb]
    apart = across | (np.abs(ua0 - ub0).max(1) > 1e-3) | (np.abs(ua1 - ub1).max(1) > 1e-3)
    if only_across:
        apart &= across
    cosang = (nrm[ta] * nrm[tb]).sum(1)
    sel = apart & (cosang >= np.cos(np.radians(seam_angle)))
    if not sel.any():
        return _no_seams()
    ea, ta, tb = ea[sel], ta[sel], tb[sel]
    ua0, ua1, ub0, ub1 = ua0[sel], ua1[sel], ub0[sel], ub1[sel]
    length = np.maximum(np.linalg.norm(ua1 - ua0, axis=1), np.linalg.norm(ub1 - ub0, axis=1))
    ns = np.maximum(np.ceil(length / spacing).astype(np.int64), 1)
    edge = np.repeat(np.arange(len(ns)), ns)
    k = np.arange(edge.size) - np.repeat(np.concatenate([[0], np.cumsum(ns)[:-1]]), ns)
    t = ((k + 0.5) / ns[edge])[:, None]
    wa0, wa1 = world[ta, ea[:, 1]], world[ta, ea[:, 2]]
    return Seams(xa=ua0[edge] * (1 - t) + ua1[edge] * t, xb=ub0[edge] * (1 - t) + ub1[edge] * t,
                 world=wa0[edge] * (1 - t) + wa1[edge] * t, normal_a=nrm[ta[edge]],
                 tri_a=tri_local[ta[edge]], tri_b=tri_local[tb[edge]], edge=edge,
                 part_a=part[ta[edge]], part_b=part[tb[edge]])


def _bilinear(x, W, H):
    """Texel indices (S,4) and weights (S,4) of bilinear lookups at pixel coordinates x (clamp to
    edge). W and H may be arrays (one image size per lookup)."""
    fx, fy = x[:, 0] - 0.5, x[:, 1] - 0.5
    i0, j0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    ax, ay = fx - i0, fy - j0
    idx, wts = [], []
    for di, wx in ((0, 1 - ax), (1, ax)):
        for dj, wy in ((0, 1 - ay), (1, ay)):
            i = np.clip(i0 + di, 0, np.asarray(W) - 1)
            j = np.clip(j0 + dj, 0, np.asarray(H) - 1)
            idx.append(j * W + i)
            wts.append(wx * wy)
    return np.stack(idx, 1), np.stack(wts, 1)


def sample(img, x):
    """Bilinear lookups (as a GPU does, clamp to edge) of img (H,W,C) at pixel coordinates x (S,2)."""
    H, W = img.shape[:2]
    idx, w = _bilinear(np.asarray(x, np.float64), W, H)
    flat = img.reshape(H * W, -1).astype(np.float64)
    return (flat[idx] * w[..., None]).sum(1)


def _lookups(images, seams, which):
    """Flat texel indices into the concatenated images, and weights, of side a or b of each sample."""
    sizes = np.array([im.shape[1::-1] for im in images], np.int64).reshape(-1, 2)   # (W, H)
    offset = np.concatenate([[0], np.cumsum(sizes[:, 0] * sizes[:, 1])])
    x, p = (seams.xa, seams.part_a) if which == "a" else (seams.xb, seams.part_b)
    idx, w = _bilinear(x, sizes[p, 0], sizes[p, 1])
    return idx + offset[p][:, None], w, offset


def seam_jumps(images, seams):
    """|bilinear lookup on side a - on side b| (max over channels) at each seam sample."""
    if seams is None or not len(seams.xa):
        return np.zeros(0)
    flat = np.concatenate([im.reshape(-1, im.shape[2]) for im in images]).astype(np.float64)
    ia, wa, _ = _lookups(images, seams, "a")
    ib, wb, _ = _lookups(images, seams, "b")
    return np.abs((flat[ia] * wa[..., None]).sum(1) - (flat[ib] * wb[..., None]).sum(1)).max(axis=1)


def _footprint_mask(seams, W, H, part=0):
    m = np.zeros(H * W, bool)
    if seams is not None and len(seams.xa):
        for x, p in ((seams.xa, seams.part_a), (seams.xb, seams.part_b)):
            idx, _ = _bilinear(x[p == part], W, H)
            m[idx.reshape(-1)] = True
    return m.reshape(H, W)


def _stitch_images(images, seams, weight=0.05, iterations=60, blocked=None, max_ratio=2.0, guard=True):
    """Least squares over the texels under seam lookups (in one or several images): they move as
    little as possible (weight x |dx|^2) while bilinear lookups on both sides of each sample agree
    (|fa - fb|^2). Conjugate gradients on the normal equations; images are changed in place.
    Samples across a real discontinuity are left alone, so that stitching never carries light
    under a wall that stands on the seam: where a lookup touches a texel in `blocked` (buried, per
    image) or one side is more than max_ratio times brighter than the other (guard=False stitches
    every sample: for tests). Returns the number of samples stitched."""
    ia, wa, offset = _lookups(images, seams, "a")
    ib, wb, _ = _lookups(images, seams, "b")
    flat = np.concatenate([im.reshape(-1, 3) for im in images]).astype(np.float64)
    fa = _luminance((flat[ia] * wa[..., None]).sum(1))
    fb = _luminance((flat[ib] * wb[..., None]).sum(1))
    floor = 1e-3 * max(float(np.abs(flat).max(initial=0.0)), 1e-300)
    ok = np.maximum(fa, fb) <= max_ratio * np.minimum(fa, fb) + floor
    if not guard:
        ok[:] = True
    elif blocked is not None:
        bl = np.concatenate([np.asarray(b, bool).reshape(-1) for b in blocked])
        ok &= ~bl[ia].any(axis=1) & ~bl[ib].any(axis=1)
    if not ok.any():
        return 0
    ia, wa, ib, wb = ia[ok], wa[ok], ib[ok], wb[ok]
    cols = np.concatenate([ia, ib], axis=1)               # (S,8)
    vals = np.concatenate([wa, -wb], axis=1)
    used, local = np.unique(cols, return_inverse=True)
    local = local.reshape(cols.shape)
    n = len(used)
    x0 = flat[used]
    lam = float(weight)

    def A(x):        # (n,3) -> (S,3)
        return (x[local] * vals[..., None]).sum(1)

    def At(r):       # (S,3) -> (n,3)
        out = np.zeros((n, 3))
        for c in range(3):
            out[:, c] = np.bincount(local.reshape(-1), weights=(vals * r[:, c:c + 1]).reshape(-1), minlength=n)
        return out

    def M(x):
        return At(A(x)) + lam * x

    # solve (A^T A + lam I) x = lam x0, starting from x0
    x = x0.copy()
    r = lam * x0 - M(x)
    p = r.copy()
    rr = (r * r).sum(0)
    for _ in range(iterations):
        if np.all(rr < 1e-30):
            break
        Mp = M(p)
        alpha = rr / np.maximum((p * Mp).sum(0), 1e-300)
        x += alpha * p
        r -= alpha * Mp
        rr_new = (r * r).sum(0)
        p = r + (rr_new / np.maximum(rr, 1e-300)) * p
        rr = rr_new
    flat[used] = np.maximum(x, 0.0)
    for k, im in enumerate(images):
        im.reshape(-1, 3)[:] = flat[offset[k]:offset[k + 1]]
    return int(ok.sum())


def stitch_objects(parts, seam_angle=30.0, weight=0.05):
    """Make seams between objects agree: `parts` is a list of (Lightmap, Unwrap, vertices, tri_sides,
    tri_faces) for objects baked separately (each its own image). Texels under lookups along edges
    where two objects meet in world space (same side, normals within seam_angle) are adjusted
    together, then each image's padding is dilated again. Returns (samples, largest jump before,
    after)."""
    seams = find_seams_between([(uw, v, ts, None if tf is None else np.asarray(tf) < 0)
                                for lm, uw, v, ts, tf in parts], seam_angle, only_across=True)
    if not len(seams.xa):
        return 0, 0.0, 0.0
    images = [np.asarray(lm.image, np.float64) for lm, *_ in parts]
    before = float(seam_jumps(images, seams).max())
    _stitch_images(images, seams, weight, blocked=[lm.covered & (lm.visible == 0) for lm, *_ in parts])
    after = float(seam_jumps(images, seams).max())
    for k, (lm, uw, *_rest) in enumerate(parts):
        H, W = lm.image.shape[:2]
        img = images[k]
        fixed = lm.covered | lm.ring | (_footprint_mask(seams, W, H, part=k) & (lm.chart >= 0))
        img[~fixed] = 0.0
        chart, filled = lm.chart.copy(), fixed.copy()
        _dilate_charts(img, filled, chart, passes=max(uw.padding, 1) + 1)
        _pull_push(img, filled)
        lm.image[:] = np.maximum(np.nan_to_num(img), 0.0).astype(np.float32)
    return len(seams.xa), before, after

"""A uniform grid over points for radius queries (the near-field receivers of each patch), so that
finding them costs O(neighbours), not O(elements), per patch."""
import numpy as np


class PointGrid:
    def __init__(self, points, cell):
        self.points = points
        self.cell = float(cell)
        keys = np.floor(points / self.cell).astype(np.int64)
        order = np.lexsort(keys.T[::-1])
        k = keys[order]
        change = np.flatnonzero(np.any(np.diff(k, axis=0) != 0, axis=1)) + 1
        starts = np.concatenate([[0], change])
        ends = np.concatenate([change, [len(k)]])
        self.cells = {tuple(k[s]): order[s:e] for s, e in zip(starts, ends)}
        self._keys = k[starts]                     # occupied cells, and their point ranges
        self._ranges = (starts, ends, order)

    def within(self, centre, radius):
        """Indices of points within `radius` of `centre`."""
        lo = np.floor((centre - radius) / self.cell).astype(np.int64)
        hi = np.floor((centre + radius) / self.cell).astype(np.int64)
        if np.prod(hi - lo + 1) > len(self._keys):
            # a radius much larger than the cells: test the occupied cells, not every cell in range
            inside = np.flatnonzero(np.all((self._keys >= lo) & (self._keys <= hi), axis=1))
            starts, ends, order = self._ranges
            found = [order[starts[i]:ends[i]] for i in inside]
        else:
            found = [self.cells[(x, y, z)] for x in range(lo[0], hi[0] + 1) for y in range(lo[1], hi[1] + 1)
                     for z in range(lo[2], hi[2] + 1) if (x, y, z) in self.cells]
        if not found:
            return np.zeros(0, np.int64)
        idx = np.concatenate(found)
        d = self.points[idx] - centre
        return idx[np.einsum("ij,ij->i", d, d) < radius * radius]


def overlapping_boxes(lo, hi, budget=1 << 24):
    """All ordered pairs (i, j), i != j, of axis-aligned boxes that overlap (touching counts), sorted
    by i then j: a uniform grid hashes each box into the cells it covers, and only boxes that share
    a cell are compared, so the cost follows the pairs found, not the square of the boxes."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    n = len(lo)
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    size = np.max(hi - lo, axis=1)
    span = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
    cell = max(2 * float(np.median(size)), span / (1 << 16), 1e-300)
    origin = lo.min(axis=0)
    while True:   # coarser cells until the boxes cover a bounded number of them
        a = np.floor((lo - origin) / cell).astype(np.int64)
        b = np.floor((hi - origin) / cell).astype(np.int64)
        counts = np.prod(b - a + 1, axis=1)
        if counts.sum() <= max(16 * n, budget // 16) or cell >= span:
            break
        cell *= 2
    dims = b.max(axis=0) + 1
    box = np.repeat(np.arange(n), counts)
    local = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    ext = (b - a + 1)[box]
    ix = a[box, 0] + local // (ext[:, 1] * ext[:, 2])
    iy = a[box, 1] + (local // ext[:, 2]) % ext[:, 1]
    iz = a[box, 2] + local % ext[:, 2]
    key = (ix * dims[1] + iy) * dims[2] + iz
    order = np.argsort(key, kind="stable")
    key, box = key[order], box[order]
    starts = np.flatnonzero(np.concatenate([[True], key[1:] != key[:-1]]))
    sizes = np.diff(np.concatenate([starts, [len(key)]]))
    keep = sizes > 1
    starts, sizes = starts[keep], sizes[keep]
    rows, cols = [], []
    # cells in batches whose pair count stays within the budget
    sq = sizes.astype(np.int64) ** 2
    cum = np.cumsum(sq)
    first = 0
    while first < len(starts):
        last = int(np.searchsorted(cum, (cum[first - 1] if first else 0) + budget, side="right"))
        last = max(last, first + 1)
        st, sz = starts[first:last], sizes[first:last]
        ent = np.repeat(st, sz) + (np.arange(int(sz.sum())) - np.repeat(np.cumsum(sz) - sz, sz))
        g = np.repeat(sz, sz)
        i = np.repeat(ent, g)
        gs = np.repeat(np.repeat(st, sz), g)
        j = gs + (np.arange(len(i)) - np.repeat(np.cumsum(g) - g, g))
        bi, bj = box[i], box[j]
        ok = bi != bj
        pair = np.unique(bi[ok] * n + bj[ok])
        rows.append(pair // n)
        cols.append(pair % n)
        first = last
    if not rows:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    pair = np.unique(np.concatenate(rows) * n + np.concatenate(cols))
    r, c = pair // n, pair % n
    ok = np.all((lo[r] <= hi[c]) & (hi[r] >= lo[c]), axis=1)
    return r[ok], c[ok]


def points_on_segments(points, a, b, tol, chunk=1 << 16):
    """All pairs (segment s, point i) with points[i] within `tol` of the segment a[s]b[s], found
    through a uniform grid: each segment is sampled at half a cell's spacing, each sample looks in
    the cells within a quarter cell (plus tol) of it, so the cost follows the points near the
    segments, not segments x points. Returns (segment indices, point indices), sorted by segment."""
    points, a, b = (np.asarray(x, np.float64) for x in (points, a, b))
    if not len(points) or not len(a):
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    # shared points (the corners of neighbouring elements) are tested once
    o = np.lexsort(points.T[::-1])
    first = np.concatenate([[True], np.any(points[o][1:] != points[o][:-1], axis=1)])
    s_u, p_u = _points_on_segments(points[o][first], a, b, tol, chunk)
    # every copy of each point found
    start = np.flatnonzero(first)
    size = np.diff(np.concatenate([start, [len(points)]]))
    n = size[p_u]
    seg = np.repeat(s_u, n)
    pos = np.repeat(start[p_u], n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
    k = np.lexsort((o[pos], seg))
    return seg[k], o[pos][k]


def _points_on_segments(points, a, b, tol, chunk):
    length = np.linalg.norm(b - a, axis=1)
    lo = np.minimum(points.min(axis=0), np.minimum(a.min(axis=0), b.min(axis=0))) - 2 * tol
    span = float(np.max(np.maximum(points.max(axis=0), np.maximum(a.max(axis=0), b.max(axis=0))) - lo))
    cell = max(float(np.median(length)), 8 * tol, span / (1 << 20), 1e-300)
    key_of = lambda c: (c[..., 0] * (1 << 21) + c[..., 1]) * (1 << 21) + c[..., 2]   # noqa: E731
    pkey = key_of(np.floor((points - lo) / cell).astype(np.int64))
    order = np.argsort(pkey, kind="stable")
    pkey = pkey[order]
    reach = cell / 4 + tol
    corners = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    seg_out, pt_out = [], []
    for c0 in range(0, len(a), chunk):
        s_idx = np.arange(c0, min(c0 + chunk, len(a)))
        n = np.ceil(length[s_idx] / (cell / 2)).astype(np.int64) + 1
        seg = np.repeat(s_idx, n)
        t = (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)) / np.maximum(np.repeat(n, n) - 1, 1)
        sample = a[seg] + t[:, None] * (b[seg] - a[seg])
        c_lo = np.floor((sample - reach - lo) / cell).astype(np.int64)
        c_hi = np.floor((sample + reach - lo) / cell).astype(np.int64)
        cells = np.where(corners[None, :, :] == 0, c_lo[:, None, :], c_hi[:, None, :])     # (n, 8, 3)
        ps, pc = np.repeat(seg, 8), key_of(cells).ravel()
        o = np.lexsort((pc, ps))
        ps, pc = ps[o], pc[o]
        new = np.concatenate([[True], (ps[1:] != ps[:-1]) | (pc[1:] != pc[:-1])])
        ps, pc = ps[new], pc[new]
        first = np.searchsorted(pkey, pc)
        count = np.searchsorted(pkey, pc, side="right") - first
        s_c = np.repeat(ps, count)
        p_c = order[np.repeat(first, count) + (np.arange(int(count.sum())) - np.repeat(np.cumsum(count) - count, count))]
        ab = b[s_c] - a[s_c]
        u = np.clip(np.einsum("ij,ij->i", points[p_c] - a[s_c], ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        near = np.linalg.norm(points[p_c] - (a[s_c] + u[:, None] * ab), axis=1) <= tol
        found = np.unique(s_c[near] * len(points) + p_c[near])
        seg_out.append(found // len(points))
        pt_out.append(found % len(points))
    return np.concatenate(seg_out), np.concatenate(pt_out)

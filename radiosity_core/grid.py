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

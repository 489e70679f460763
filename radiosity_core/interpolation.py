"""Smooth reconstruction over elements: shared corner values and point location on input faces.

A corner's value is the area-weighted mean of the elements that meet there on the same surface:
same mesh, side and material, normals within 30 degrees (so creases and material boundaries
stay sharp, as in Blender's auto smooth) and not on opposite sides of a contact line through the
corner (a wall standing on the floor keeps the floor's two sides apart; beyond the wall's end the
floor is one surface again). A corner hanging inside a coarser
element's edge (where a refined patch meets an unrefined one) takes the value along that edge, so
the reconstruction has no seam there.

Where the light bends, the mean would flatten it: at a contact line, and at the border of a surface
(a ceiling meeting a wall, the edge of a light's hole), a corner takes instead the value that
continues its element's linear profile (benchmarks/results/error_map.md: that strip holds half the
point error). At a surface's border only in patches of at most BORDER_MAX_M x BORDER_MAX_M
elements: smaller elements get less than a hemi-cube pixel per shot, and extrapolating doubles that
noise at the border, more than the flattening it removes (benchmarks/results/error_map.md)."""
import numpy as np

from .contact import on_segment
from . import parts
from .stages import run
from .mesh import patch_sizes

COS_SMOOTH = np.cos(np.radians(30.0))
BORDER_MAX_M = 2


class CornerValues:
    def __init__(self, d, area, values):
        run(self._iter_build(d, area, values))

    @classmethod
    def iter_new(cls, d, area, values):
        """CornerValues built in a few steps (seconds each on 10^5 elements): a generator that
        yields between them and returns the instance."""
        self = cls.__new__(cls)
        yield from self._iter_build(d, area, values)
        return self

    def _iter_build(self, d, area, values):
        E = len(d.e_area)
        ncorner = np.where(d.e_nv == 4, 4, 3)
        ce, ck = np.nonzero(np.arange(4)[None, :] < ncorner[:, None])
        pos = np.round(d.e_verts[ce, ck] * 1e9).astype(np.int64)
        sides, on_line = _contact_sides(d, ce, d.e_verts[ce, ck])
        keys = np.column_stack([d.e_mesh[ce], d.e_side[ce], d.e_material[ce], pos])
        group = parts.row_ids(*keys.T)
        yield
        self._groups(d, area, ce, group, sides)
        yield
        mean = self._mean(values[ce])
        nxt = np.where(ck + 1 < ncorner[ce], ck + 1, 0)
        prv = np.where(ck > 0, ck - 1, ncorner[ce] - 1)
        # corners where the angles of the elements meeting there do not close around them: on a
        # surface's border, or hanging inside a coarser element's edge
        opened = self._angle_sum(d, ce, ck, nxt, prv) < 2 * np.pi - 1e-3
        yield
        edges = _Edges(d, ce, ck, nxt) if opened.any() else None
        yield
        # a shelf hides half the sky from the wall under it; a ceiling darkens toward the wall it meets
        bends = on_line | self._on_border(ce, ck, prv, opened & (patch_sizes(d)[d.e_patch[ce]] <= BORDER_MAX_M), edges)
        if bends.any():
            # there a corner takes the value that keeps its element's linear profile through the
            # element's mean and its inner corners, not the mean itself (a halo an element wide)
            mean[bends] = self._mean(_extrapolated(values, mean, ce, ncorner, bends))[bends]
        yield
        hanging = opened & ~bends & (area[ce] > 0)
        if hanging.any():
            mean = self._conforming(edges, mean, ce, ck, prv, hanging, area)
        cv = np.zeros((E, 4, values.shape[1]))
        cv[ce, ck] = mean
        cv[d.e_nv == 3, 3] = cv[d.e_nv == 3, 2]
        self.cv = cv

    def _groups(self, d, area, ce, group, sides):
        """For every element corner, its partners (the corners at the same point of the same surface,
        not on opposite sides of a contact line) and their weights: flat pair arrays (corner, partner,
        weight), one pair per corner and member of its group (the sum of the groups' squared sizes,
        not every corner times the largest group), ordered by the partner's rank in its group."""
        order = np.argsort(group, kind="stable")
        size = np.bincount(group)
        start = np.concatenate([[0], np.cumsum(size)[:-1]])
        k = size[group]                                    # each corner pairs with its group's k corners
        corner = np.repeat(np.arange(len(group)), k)
        rank = np.arange(len(corner)) - np.repeat(np.cumsum(k) - k, k)
        by_rank = np.argsort(rank, kind="stable")
        corner, rank = corner[by_rank], rank[by_rank]
        partner = order[start[group[corner]] + rank]
        n = d.e_normal
        compat = (np.einsum("ij,ij->i", n[ce[corner]], n[ce[partner]]) > COS_SMOOTH) \
            & ~_separated(sides[corner], sides[partner])
        self._pairs = (corner, partner, np.where(compat, area[ce[partner]], 0.0))
        self._ncorner = len(group)

    def _angle_sum(self, d, ce, ck, nxt, prv):
        """Per element corner: the sum of the angles at that point of the elements of its surface."""
        v = d.e_verts[ce, ck]
        u, w = d.e_verts[ce, nxt] - v, d.e_verts[ce, prv] - v
        cos = np.einsum("ij,ij->i", u, w) / np.maximum(np.linalg.norm(u, axis=1) * np.linalg.norm(w, axis=1), 1e-300)
        angle = np.arccos(np.clip(cos, -1, 1))
        corner, partner, w = self._pairs
        return np.bincount(corner, weights=np.where(w > 0, angle[partner], 0.0), minlength=self._ncorner)

    @staticmethod
    def _on_border(ce, ck, prv, candidates, edges):
        """Which of the element corners `candidates` (the angles meeting there do not close around
        them) lie on the border of their surface: one of the element's two edges there has no edge
        across its line through that edge's midpoint. (A corner where finer elements meet a coarser
        one, along a cut or a refined patch, is no border: the coarse edge runs on.)"""
        out = candidates.copy()
        cand = np.flatnonzero(candidates)
        if cand.size:
            out[cand] = edges.open(ce[cand], ck[cand]) | edges.open(ce[cand], prv[cand])
        return out

    def _conforming(self, edges, mean, ce, ck, prv, hanging, area, passes=8):
        """Where a refined patch meets a coarser one, every other fine corner hangs inside a coarse
        element's edge (a T-vertex): it takes the value that edge interpolates there, and so do the
        other corners at that point, so that the reconstruction has no seam there (docs/method.md,
        'Between element centres'). Only across edges at least 4/3 as long (refinement halves): two
        grids of similar size meeting along a cut hang on each other, without a coarse side to
        follow, and keep their means. A coarse corner can hang itself on a coarser edge: passes
        repeat until nothing changes (each follows a strictly coarser edge, so it ends)."""
        idx = np.flatnonzero(hanging)
        for _ in range(passes):
            new, moved = mean.copy(), np.zeros(len(mean), bool)
            for j, at in ((edges.index[ce[idx], ck[idx]], edges.s0), (edges.index[ce[idx], prv[idx]], edges.s1)):
                q = edges.across(j, at[j])
                qq = np.maximum(q, 0)
                ok = (q >= 0) & (area[ce[qq]] > 0) & (edges.hi[j] - edges.lo[j] < 0.75 * (edges.hi[qq] - edges.lo[qq]))
                q, rows, jj = q[ok], idx[ok], j[ok]
                u = ((at[jj] - edges.s0[q]) / (edges.s1[q] - edges.s0[q]))[:, None]
                new[rows] = (1 - u) * mean[q] + u * mean[edges.end[q]]
                moved[rows] = True
            corner, partner, w = self._pairs      # the corner's partners at that point follow it
            follow = ~moved[corner] & moved[partner] & (w > 0)
            new[corner[follow]] = new[partner[follow]]
            if np.array_equal(new, mean):
                break
            mean = new
        return mean

    def _mean(self, corner_values):
        """Weighted mean over each corner's partners of a value given per element corner."""
        corner, partner, w = self._pairs
        n = len(corner_values)
        den = np.bincount(corner, weights=w, minlength=n)
        num = np.stack([np.bincount(corner, weights=w * corner_values[partner, c], minlength=n)
                        for c in range(corner_values.shape[1])], axis=1)
        return np.where(den[:, None] > 0, num / np.maximum(den, 1e-300)[:, None], 0.0)

    def interpolate(self, elem, weights):
        return np.einsum("nk,nkc->nc", weights, self.cv[elem])


class _Edges:
    """Element edges (k: from corner k to corner nxt), grouped by the line they lie on within their
    surface (mesh, side, material, plane), each with the side of the line its element lies on and
    the interval of the line it covers."""

    def __init__(self, d, ce, ck, nxt):
        a = d.e_verts[ce, ck]
        b = d.e_verts[ce, nxt]
        self.index = np.full((len(d.e_area), 4), -1)
        self.index[ce, ck] = np.arange(len(ce))
        t = b - a
        t /= np.maximum(np.linalg.norm(t, axis=1, keepdims=True), 1e-300)
        x0, y0 = np.abs(t[:, 0]) <= 1e-12, np.abs(t[:, 1]) <= 1e-12
        flip = (t[:, 0] < -1e-12) | (x0 & ((t[:, 1] < -1e-12) | (y0 & (t[:, 2] < 0))))
        t[flip] *= -1                                     # one direction per line
        n = d.e_normal[ce]
        offset = a - np.einsum("ij,ij->i", a, t)[:, None] * t    # the line's point nearest the origin
        keys = np.column_stack([d.e_mesh[ce], d.e_side[ce], d.e_material[ce], np.round(n * 1e6),
                                np.round(t * 1e9), np.round(offset * 1e9)])
        line = parts.row_ids(*keys.T)
        side = np.einsum("ij,ij->i", d.e_centroid[ce] - a, np.cross(n, t)) > 0
        s0, s1 = np.einsum("ij,ij->i", a, t), np.einsum("ij,ij->i", b, t)
        self.s0, self.s1 = s0, s1
        self.lo, self.hi = np.minimum(s0, s1), np.maximum(s0, s1)
        self.mid = (s0 + s1) / 2
        self.end = self.index[ce, nxt]                    # the corner row where each edge ends
        self.key = line.reshape(-1) * 2 + side
        # one sorted array: line and side first, then where the edge starts along the line (the
        # normalised scene lies within [-1, 1], so lo + 4 stays inside (0, 8))
        at = self.key * 8.0 + (self.lo + 4.0)
        self.order = np.argsort(at, kind="stable")
        self.sorted_at = at[self.order]
        self.tol = 1e-7

    def open(self, elems, ks):
        """True where edge ks of element elems has no edge on the other side of its line, within its
        surface, through its midpoint: the last edge there starting at or before the midpoint (edges
        on one side of a line do not overlap) must end before it."""
        j = self.index[elems, ks]
        want = self.key[j] ^ 1
        pos = np.searchsorted(self.sorted_at, want * 8.0 + (self.mid[j] + 4.0) + self.tol, side="right") - 1
        q = self.order[np.maximum(pos, 0)]
        covered = (pos >= 0) & (self.key[q] == want) & (self.hi[q] >= self.mid[j] - self.tol)
        return ~covered

    def across(self, j, at):
        """The edge across the line of edges j that strictly contains the line position `at`
        (beyond the tolerance at both ends), or -1."""
        want = self.key[j] ^ 1
        pos = np.searchsorted(self.sorted_at, want * 8.0 + (at + 4.0) - self.tol, side="right") - 1
        q = self.order[np.maximum(pos, 0)]
        inside = (pos >= 0) & (self.key[q] == want) & (self.lo[q] < at - self.tol) & (self.hi[q] > at + self.tol)
        return np.where(inside, q, -1)


def _extrapolated(values, mean, ce, ncorner, bends):
    """Per element corner: the element's value, or at its corners where the light bends (on a
    contact line or a surface's border) the value v that makes the mean of its corner values its
    own value, its other corners keeping their shared means: (n x value - sum over inner corners) /
    (corners where it bends), at least 0."""
    E = len(values)
    inner = np.zeros(values.shape)
    np.add.at(inner, ce[~bends], mean[~bends])
    n_line = np.bincount(ce[bends], minlength=E)
    n_inner = ncorner - n_line
    v = (ncorner[:, None] * values - inner) / np.maximum(n_line, 1)[:, None]
    out = values[ce].copy()
    ok = bends & (n_inner[ce] > 0)
    out[ok] = np.maximum(v[ce[ok]], 0.0)
    return out


LINE_SLOTS = 4     # contact lines a corner can lie alongside (more meet at a point only in odd scenes)


def _contact_sides(d, ce, corner):
    """Per element corner: the contact lines it lies alongside, as signed line numbers (+-(l + 1)
    for the side of line l its element lies on, 0 for an empty slot; (n, LINE_SLOTS)), and whether
    it lies on a line at all. Alongside: the element's centroid projects inside the segment. At a
    line's end the elements beyond it (around a box's corner on the floor) are on neither side, so
    they share the corner with both: the floor is one surface around the corner, with no step along
    the cut's run-on (docs/method.md, 'Between element centres')."""
    slots = np.zeros((len(ce), LINE_SLOTS), np.int64)
    on_line = np.zeros(len(ce), bool)
    lines = getattr(d, "contact_lines", None)
    if not lines:
        return slots, on_line
    used = np.zeros(len(ce), int)
    face = d.e_face[ce]
    order = np.argsort(face, kind="stable")
    fs = face[order]
    for l, (f, a, b, n) in enumerate(lines):
        idx = order[np.searchsorted(fs, f):np.searchsorted(fs, f, side="right")]
        if not idx.size:
            continue
        idx = idx[on_segment(corner[idx], a, b)]
        on_line[idx] = True
        c = d.e_centroid[ce[idx]]
        t = (c - a) @ (b - a) / max((b - a) @ (b - a), 1e-300)
        keep = (t > 0) & (t < 1) & (used[idx] < LINE_SLOTS)
        idx, c = idx[keep], c[keep]
        slots[idx, used[idx]] = np.where((c - a) @ n > 0, l + 1, -(l + 1))
        used[idx] += 1
    return slots, on_line


def _separated(a, b):
    """Rows of contact-line slots (_contact_sides): do they lie on opposite sides of a line?"""
    out = np.zeros(len(a), bool)
    for i in range(a.shape[1]):
        for j in range(b.shape[1]):
            out |= (a[:, i] != 0) & (a[:, i] == -b[:, j])
    return out




class _PieceTable:
    """Flat arrays over the discretisation's pieces and their patch cells, for vectorised point
    location: piece -> patch cell -> element within the cell."""

    def __init__(self, d, nfaces):
        pcs = d.pieces
        n = len(pcs)
        self.corners = np.zeros((n, 4, 3))
        self.quad = np.zeros(n, bool)
        self.nu = np.zeros(n, int)
        self.nv = np.zeros(n, int)
        self.cell_off = np.zeros(n, int)      # offset of the piece's cells in the flat cell arrays
        self.look_off = np.zeros(n, int)      # offset of a triangle piece's cell lookup table
        cm, cf, cb, looks = [], [], [], []
        off = loff = 0
        for i, p in enumerate(pcs):
            c = p.corners
            self.corners[i, :len(c)] = c
            if len(c) == 3:
                self.corners[i, 3] = c[2]
            self.quad[i] = p.kind == "quad"
            self.nu[i], self.nv[i] = p.nu, p.nv
            self.cell_off[i] = off
            cm.append(p.cell_m); cf.append(p.cell_front)
            cb.append(p.cell_back if p.cell_back is not None else np.full(len(p.cell_m), -1))
            off += len(p.cell_m)
            if p.lookup is not None:
                self.look_off[i] = loff
                looks.append(p.lookup.ravel())
                loff += p.lookup.size
        self.cell_m = np.concatenate(cm) if cm else np.zeros(0, int)
        self.cell_front = np.concatenate(cf) if cf else np.zeros(0, int)
        self.cell_back = np.concatenate(cb) if cb else np.zeros(0, int)
        self.lookup = np.concatenate(looks) if looks else np.zeros(0, int)
        self.tri_tables = {}
        face = np.array([p.face for p in pcs], int)
        self.start = np.searchsorted(face, np.arange(nfaces))
        self.count = np.searchsorted(face, np.arange(nfaces), side="right") - self.start
        self.max_count = int(self.count.max()) if n else 0

    def tri_index(self, m, i, j, kind):
        """Local element index of sub-triangle (i, j, kind) in an m-subdivided patch triangle."""
        out = np.empty(len(m), int)
        for mm in np.unique(m):
            t = self.tri_tables.get(mm)
            if t is None:
                from .mesh import tri_table
                t = self.tri_tables[mm] = tri_table(int(mm))
            sel = m == mm
            out[sel] = t[i[sel], j[sel], kind[sel]]
        return out


def _tables(d, nfaces):
    t = getattr(d, "_piece_table", None)
    if t is None:
        t = d._piece_table = _PieceTable(d, nfaces)
    return t


def _inverse_bilinear(Q, p):
    u = np.full(len(p), 0.5)
    v = np.full(len(p), 0.5)
    for _ in range(8):
        P = ((1 - u) * (1 - v))[:, None] * Q[:, 0] + (u * (1 - v))[:, None] * Q[:, 1] \
            + (u * v)[:, None] * Q[:, 2] + ((1 - u) * v)[:, None] * Q[:, 3]
        du = (1 - v)[:, None] * (Q[:, 1] - Q[:, 0]) + v[:, None] * (Q[:, 2] - Q[:, 3])
        dv = (1 - u)[:, None] * (Q[:, 3] - Q[:, 0]) + u[:, None] * (Q[:, 2] - Q[:, 1])
        r = p - P
        a, b, c = (du * du).sum(1), (du * dv).sum(1), (dv * dv).sum(1)
        e, f = (du * r).sum(1), (dv * r).sum(1)
        det = a * c - b * b
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)
        # clipped: a point far off this piece must not send Newton to infinity
        u = np.clip(u + (c * e - b * f) / det, -4.0, 5.0)
        v = np.clip(v + (a * f - b * e) / det, -4.0, 5.0)
    return u, v


def _barycentric(T, p):
    e1, e2, r = T[:, 1] - T[:, 0], T[:, 2] - T[:, 0], p - T[:, 0]
    a, b, c = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    e, f = (e1 * r).sum(1), (e2 * r).sum(1)
    det = np.where(np.abs(a * c - b * b) > 1e-300, a * c - b * b, 1e-300)
    return (c * e - b * f) / det, (a * f - b * e) / det


def element_weights(d, e, p):
    """Corner weights (n,4), in each element's own corner order, of points p lying on elements e:
    what CornerValues.interpolate takes, for points known to lie on their element (a ray's hit),
    without locate's search over the face's pieces."""
    Q = d.e_verts[e]
    quad = d.e_nv[e] == 4
    w = np.zeros((len(e), 4))
    if quad.any():
        u, v = _inverse_bilinear(Q[quad], p[quad])
        u, v = np.clip(u, 0, 1), np.clip(v, 0, 1)
        w[quad] = np.stack([(1 - u) * (1 - v), u * (1 - v), u * v, (1 - u) * v], axis=1)
    tri = ~quad
    if tri.any():
        b1, b2 = _barycentric(Q[tri], p[tri])
        ww = np.stack([1 - b1 - b2, b1, b2, np.zeros_like(b1)], axis=1).clip(0, 1)
        w[tri] = ww / np.maximum(ww.sum(axis=1, keepdims=True), 1e-300)
    return w


BACK_PERM = {4: np.array([0, 3, 2, 1]), 3: np.array([0, 2, 1, 1])}


def _sub_triangle(x, y, n):
    """For a point at (x, y) in the (i, j) lattice of an n-subdivided triangle: its sub-triangle
    (i, j, up=0/down=1) and its barycentric coordinates (l1, l2) relative to that sub-triangle's
    own corner order (up: (i,j),(i+1,j),(i,j+1); down: (i+1,j),(i+1,j+1),(i,j+1))."""
    i = np.clip(np.floor(x).astype(int), 0, n - 1)
    j = np.clip(np.floor(y).astype(int), 0, n - 1 - i)
    fx, fy = x - i, y - j
    up = (fx + fy <= 1) | (i + j >= n - 1)
    l1 = np.where(up, fx, fx + fy - 1)
    l2 = np.where(up, fy, 1 - fx)
    return np.clip(l1, 0, 1), np.clip(l2, 0, 1), i, j, np.where(up, 0, 1)


def locate(d, q, faces, side, nfaces):
    """Element and corner weights (aligned with the element's own corner order) for points q
    (normalised frame) on input faces. Element -1 where the face was skipped as degenerate."""
    t = _tables(d, nfaces)
    n = len(q)
    best_score = np.full(n, -np.inf)
    best_piece = np.full(n, -1)
    best_uv = np.zeros((n, 2))
    cnt = t.count[faces] if len(t.count) else np.zeros(n, int)
    for k in range(t.max_count):
        sel = np.flatnonzero(k < cnt)
        if not sel.size:
            break
        pc = t.start[faces[sel]] + k
        Q = t.corners[pc]
        u = np.empty(sel.size)
        v = np.empty(sel.size)
        quad = t.quad[pc]
        if quad.any():
            u[quad], v[quad] = _inverse_bilinear(Q[quad], q[sel[quad]])
        tri = ~quad
        if tri.any():
            u[tri], v[tri] = _barycentric(Q[tri], q[sel[tri]])
        score = np.where(quad, np.minimum.reduce([u, 1 - u, v, 1 - v]), np.minimum.reduce([u, v, 1 - u - v]))
        # a point off the piece (Newton found the nearest parameters, not a solution) scores by
        # its distance, so the piece that really holds it wins
        P = np.where(quad[:, None], ((1 - u) * (1 - v))[:, None] * Q[:, 0] + (u * (1 - v))[:, None] * Q[:, 1]
                     + (u * v)[:, None] * Q[:, 2] + ((1 - u) * v)[:, None] * Q[:, 3],
                     Q[:, 0] + u[:, None] * (Q[:, 1] - Q[:, 0]) + v[:, None] * (Q[:, 2] - Q[:, 0]))
        miss = np.linalg.norm(P - q[sel], axis=1)
        size = np.linalg.norm(Q[:, 2] - Q[:, 0], axis=1) + 1e-300
        score = np.where(miss > 1e-6 * size, -1.0 - miss / size, score)
        better = score > best_score[sel]
        s2 = sel[better]
        best_score[s2], best_piece[s2] = score[better], pc[better]
        best_uv[s2, 0], best_uv[s2, 1] = u[better], v[better]
    elem = np.full(n, -1)
    weights = np.zeros((n, 4))
    ok = best_piece >= 0
    pc = best_piece[ok]
    u, v = best_uv[ok, 0], best_uv[ok, 1]
    firsts = t.cell_front if side > 0 else t.cell_back
    nu, nv = t.nu[pc], t.nv[pc]
    quad = t.quad[pc]
    w = np.zeros((ok.sum(), 4))
    e = np.full(ok.sum(), -1)
    if quad.any():
        # the patch cell, then the element inside it
        uu, vv = np.clip(u[quad], 0, 1) * nu[quad], np.clip(v[quad], 0, 1) * nv[quad]
        a = np.minimum(np.floor(uu).astype(int), nu[quad] - 1)
        b = np.minimum(np.floor(vv).astype(int), nv[quad] - 1)
        cell = t.cell_off[pc[quad]] + a * nv[quad] + b
        m = t.cell_m[cell]
        su, sv = (uu - a) * m, (vv - b) * m
        sa, sb = np.minimum(np.floor(su).astype(int), m - 1), np.minimum(np.floor(sv).astype(int), m - 1)
        s_, tt = su - sa, sv - sb
        e[quad] = firsts[cell] + sa * m + sb
        w[quad] = np.stack([(1 - s_) * (1 - tt), s_ * (1 - tt), s_ * tt, (1 - s_) * tt], axis=1)
    tri = ~quad
    if tri.any():
        nn = nu[tri]
        b1, b2 = np.clip(u[tri], 0, 1), np.clip(v[tri], 0, 1)
        over = b1 + b2 > 1
        tot = np.where(over, b1 + b2, 1.0)
        b1, b2 = b1 / tot, b2 / tot
        # patch-level sub-triangle, and the point's barycentric coordinates inside it
        l1, l2, i, j, kind = _sub_triangle(b1 * nn, b2 * nn, nn)
        cell = t.cell_off[pc[tri]] + t.lookup[t.look_off[pc[tri]] + (i * nn + j) * 2 + kind]
        m = t.cell_m[cell]
        l1, l2, i2, j2, kind2 = _sub_triangle(l1 * m, l2 * m, m)
        e[tri] = firsts[cell] + t.tri_index(m, i2, j2, kind2)
        ww = np.stack([np.clip(1 - l1 - l2, 0, 1), l1, l2, np.zeros_like(l1)], axis=1)
        w[tri] = ww / np.maximum(ww.sum(axis=1, keepdims=True), 1e-300)
    if side < 0:
        # back elements list their corners in reverse: move the weights to match
        for nvk, perm in BACK_PERM.items():
            sel = (d.e_nv[np.maximum(e, 0)] == nvk) & (e >= 0)
            if sel.any():
                w2 = np.zeros_like(w[sel])
                for c in range(4 if nvk == 4 else 3):
                    w2[:, perm[c]] += w[sel][:, c]
                w[sel] = w2
    elem[ok] = e
    weights[ok] = w
    return elem, weights

"""Element-resolved near field: receivers near a shooting patch see its elements, each with its own
unsent flux, instead of the patch's mean spread over it.

Patches shoot and elements receive (Cohen et al. 1986), so a patch's light leaves it uniformly. Far
away that is what one sees; close by it is not: a shelf's underside beside a wall sees the wall's top,
darkened by the shelf's shadow, not the mean of a wall patch whose lower part is lit (docs/method.md,
'Near receivers see a patch's elements'). For the receivers a row already gives exact
factors (those within `near_field` patch sizes), each factor is split over the patch's elements in
proportion to the receiver's view of each (the point-to-point kernel, or Lambert's exact factor for an
element within two of its sizes), with the patch's visibility. When the elements send phi_e:

    near receiver i gets  sum_e N_ie phi_e          (not F_i sum_e phi_e)
    the rest of the row   F_i (Phi - delta / far_sum),  delta = sum_e (s_e - s) phi_e

where s_e = sum_i N_ie is element e's near share and s the patch's. Each element's light still lands
on the row's hit fraction (closure is kept shot by shot), and for a patch of uniform radiosity the
row is unchanged. Receivers that pass light on (window panes) are left out: the row's delivery
through them is fixed.

Settings.near_elements (on by default) switches it. Refinement gathers its children's reflected light
from what each element shot (Solver.shot_elements), so it keeps the same near field."""
from dataclasses import dataclass

import numpy as np

from . import lambert

LAMBERT_WITHIN = 2.0   # element sizes: nearer than this the point-to-point kernel is not good enough
MAX_PAIRS = 1 << 15    # receiver x element pairs one patch resolves: bounds a row's near part (128 KB,
                       # and 384 KB in the sweeps' SweepCorrection). The presets use at most ~4,000 per
                       # row (medium: a few hundred receivers x 9); a patch of 12 x 12 elements keeps
                       # its nearest 227 receivers


def member(a, b):
    """np.isin(a, b) by binary search in sorted b: rows test a few hundred near receivers
    against thousands of hits, where sorting both (as isin does) would be a good part of building a
    row."""
    if not len(a) or not len(b):
        return np.zeros(len(a), bool)
    b = np.sort(b)
    return b[np.minimum(np.searchsorted(b, a), len(b) - 1)] == a


def nearest(points, origin, k):
    """Indices of the receivers (points) a patch of k elements resolves: all, or the nearest
    MAX_PAIRS // k to its origin."""
    n_max = max(1, MAX_PAIRS // max(k, 1))
    if len(points) <= n_max:
        return np.arange(len(points))
    return np.sort(np.argsort(np.linalg.norm(points - origin, axis=1), kind="stable")[:n_max])


@dataclass
class NearField:
    ids: np.ndarray        # (n,) near receivers
    F: np.ndarray          # (n,) their factors in the row (fraction of the patch's flux)
    src: np.ndarray        # (k,) the shooting patch's unburied elements (FormFactors.senders)
    N: np.ndarray          # (n, k) fraction of element e's flux that receiver i gets
    sdev: np.ndarray       # (k,) s_e - s
    far_ids: np.ndarray    # (m,) the row's other receivers
    far_w: np.ndarray      # (m,) their share of the row's other part
    patch_of: np.ndarray | None = None  # (n + m,) each one's patch among its row's (Row.prepare)
    hint: tuple | None = None    # (where they sit in the row resolve() saw, its length), for lead()

    @property
    def count(self):
        """Receivers the correction changes: the near ones, then the far ones (correction_bands)."""
        return len(self.ids) + len(self.far_ids)

    def nbytes(self):
        extra = 0 if self.patch_of is None else self.patch_of.nbytes
        return extra + sum(a.nbytes for a in (self.ids, self.F, self.src, self.N, self.sdev, self.far_ids, self.far_w))

    def lead(self, row_ids):
        """The order of row_ids (the row's receivers) that puts this one's near receivers first, in
        their order, then its far ones, then the rest (receivers behind window panes)."""
        mine = np.concatenate([self.ids, self.far_ids])
        (pos, length), self.hint = self.hint or (None, -1), None
        if pos is None or len(row_ids) != length or not np.array_equal(row_ids[pos], mine):
            # the row changed since (receivers behind panes added): find them again
            order = np.argsort(row_ids, kind="stable")
            pos = order[np.searchsorted(row_ids, mine, sorter=order)]
            if not np.array_equal(row_ids[pos], mine):
                raise AssertionError("near-field receivers missing from their row")
        rest = np.ones(len(row_ids), bool)
        rest[pos] = False
        return np.concatenate([pos, np.flatnonzero(rest)])

    def correction(self, phi):
        """What the receivers get beyond the uniform shot when the elements send phi (k, bands):
        (near delta (n, bands), far delta (m, bands)); the two sum to zero."""
        Phi = phi.sum(axis=0)
        near = self.N.astype(np.float64) @ phi - self.F[:, None] * Phi[None, :]
        far = -self.far_w[:, None] * (self.sdev @ phi)[None, :]
        return near, far

    def correction_bands(self, phi):
        """correction(phi) band-major, the near receivers then the far ones: (bands, n + m)."""
        Phi = phi.sum(axis=0)
        near = phi.T @ self.N.T.astype(np.float64) - Phi[:, None] * self.F[None, :]
        far = -(self.sdev @ phi)[:, None] * self.far_w[None, :]
        return np.concatenate([near, far], axis=1)


def element_shares(ff, src, pts, nrm):
    """(n, k): each element's share of the view that receivers (points, normals) have of the patch
    made of elements src: the point-to-point kernel, or Lambert's exact factor where the element is
    within LAMBERT_WITHIN of its sizes (visibility is the whole patch's)."""
    d = ff.d
    r = d.e_centroid[src][None, :, :] - pts[:, None, :]
    r2 = np.maximum(np.einsum("nkc,nkc->nk", r, r), 1e-24)    # (1e-12 of the scene)^2: r2^2 stays finite
    cos_r = np.maximum(np.einsum("nkc,nc->nk", r, nrm), 0.0)
    cos_e = np.maximum(-np.einsum("nkc,kc->nk", r, d.e_normal[src]), 0.0)
    view = cos_r * cos_e / r2 ** 2 * (d.e_area[src] / np.pi)[None, :]
    ni, ke = np.nonzero(r2 < (LAMBERT_WITHIN * d.e_size[src][None, :]) ** 2)
    if ni.size:
        view[ni, ke] = lambert.point_polygon(pts[ni], nrm[ni], d.e_verts[src][ke])
    tot = view.sum(axis=1)
    return np.where(tot[:, None] > 0, view / np.maximum(tot, 1e-300)[:, None],
                    (d.e_area[src] / d.e_area[src].sum())[None, :])


def resolve(ff, j, ids, F, near):
    """NearField for patch j's row (ids, F: its opaque factors (n,)) and its exact receivers `near`,
    or None (a patch of one element, nothing near, or nothing else in the row to balance against)."""
    d, m = ff.d, ff.m
    src = ff.senders[j]
    if len(src) < 2:
        return None
    passing = np.any(m.tau[ids] > 0, axis=1) if ff.any_panes else np.zeros(len(ids), bool)
    cand = np.flatnonzero(member(ids, near) & ~passing)
    is_near = np.zeros(len(ids), bool)
    is_near[cand[nearest(np.take(m.rep, ids[cand], axis=0), ff.p_origin[j], len(src))]] = True
    is_far = ~is_near & ~passing & (F > 0)
    if not is_near.any() or not is_far.any():
        return None
    at = np.concatenate([np.flatnonzero(is_near), np.flatnonzero(is_far)])
    rid, Fn = ids[is_near], F[is_near].astype(np.float64)
    far_ids, Ff = ids[is_far], F[is_far].astype(np.float64)
    share = element_shares(ff, src, np.take(m.rep, rid, axis=0), np.take(d.e_normal, rid, axis=0))
    # element e's flux is spread over its whole polygon; the patch's over its free area
    N = Fn[:, None] * share * (ff.p_area[j] / d.e_area[src])[None, :]
    s, far_sum = Fn.sum(), Ff.sum()
    # an element cannot send more to the near receivers than the row lands in all; where the kernel
    # says one would (a big receiver right beside it), blend toward the patch's even split, which
    # keeps a uniform patch's shot unchanged
    even = Fn[:, None] * (ff.p_area[j] / d.e_area[src].sum())
    s_e, s_even = N.sum(axis=0), even.sum()
    over = s_e > s + far_sum
    if over.any():
        t = float(np.max((s_e[over] - (s + far_sum)) / np.maximum(s_e[over] - s_even, 1e-300)))
        N = (1 - min(t, 1.0)) * N + min(t, 1.0) * even
    N = N.astype(np.float32)
    return NearField(rid.astype(np.int32), Fn, src, N, N.astype(np.float64).sum(axis=0) - s,
                     far_ids.astype(np.int32), Ff / far_sum, hint=(at, len(ids)))


class SweepCorrection:
    """The near-field corrections of all cached rows at once, for group shooting (Solver._sweep)."""

    def __init__(self, rows, P):
        res = [(j, r.near) for j, r in rows if r.near is not None]
        self.P = P
        self.empty = not res
        if self.empty:
            return
        js = np.array([j for j, _ in res], np.int64)
        n_ids = np.array([len(q.ids) for _, q in res])
        n_src = np.array([len(q.src) for _, q in res])
        n_far = np.array([len(q.far_ids) for _, q in res])
        cat = lambda f, dt: np.concatenate([f(q) for _, q in res]).astype(dt, copy=False)
        # the element-to-element part is the big one: stored as compactly as the rows are
        self.u_recv = cat(lambda q: q.ids, np.int64)
        self.n_recv = np.repeat(self.u_recv, np.repeat(n_src, n_ids)).astype(np.int32)
        self.n_src = cat(lambda q: np.tile(q.src, len(q.ids)), np.int32)
        self.n_val = cat(lambda q: q.N.ravel(), np.float32)
        self.u_owner = np.repeat(js, n_ids)
        self.u_val = cat(lambda q: q.F, np.float64)
        self.d_src = cat(lambda q: q.src, np.int64)
        self.d_owner = np.repeat(js, n_src)
        self.d_val = cat(lambda q: q.sdev, np.float64)
        self.f_recv = cat(lambda q: q.far_ids, np.int64)
        self.f_owner = np.repeat(js, n_far)
        self.f_val = cat(lambda q: q.far_w, np.float64)

    def delta(self, unsent, phi):
        """(E, bands) to add to a sweep's incident flux when the elements send unsent (E, bands)
        and the patches phi (P, bands), their sums."""
        E, nb = unsent.shape
        out = np.zeros((E, nb))
        uT, phiT = np.ascontiguousarray(unsent.T), np.ascontiguousarray(phi.T)   # contiguous gathers
        for c in range(nb):
            u = uT[c]
            spread = np.bincount(self.d_owner, weights=self.d_val * np.take(u, self.d_src), minlength=self.P)
            out[:, c] = np.bincount(self.n_recv, weights=self.n_val * np.take(u, self.n_src), minlength=E) \
                - np.bincount(self.u_recv, weights=self.u_val * np.take(phiT[c], self.u_owner), minlength=E) \
                - np.bincount(self.f_recv, weights=self.f_val * np.take(spread, self.f_owner), minlength=E)
        return out

"""Substructuring (Cohen et al. 1986): input polygons -> patches that shoot and elements that receive.

Quads (convex, possibly slightly non-planar) become bilinear grids; triangles become barycentric
grids; other polygons are triangulated first. Each patch holds m x m elements, so elements nest in
patches. Two-sided faces get a second, mirrored set of patches and elements for their back.
All positions here are in the solver's normalised frame (scene centred at 0, extent 1)."""
from dataclasses import dataclass, field

import numpy as np

from . import contact, parts, polygon
from .stages import QUIET


@dataclass
class Piece:
    """A quad or triangle of an input face, with its patch grid and each patch's element grid
    (for point look-ups). Patches may hold different numbers of elements (adaptive refinement)."""
    face: int
    kind: str                 # 'quad' or 'tri'
    corners: np.ndarray       # (4,3) or (3,3)
    nu: int                   # patch grid: quad nu x nv; tri n = nu subdivisions
    nv: int
    cell_m: np.ndarray        # elements per side in each patch cell
    cell_front: np.ndarray    # first element id of each cell (a cell's elements are contiguous)
    cell_back: np.ndarray | None
    cell_patch: np.ndarray    # front patch id of each cell
    lookup: np.ndarray | None = None   # tri: (n, n, 2) -> cell index


@dataclass
class Discretisation:
    # elements (front and back sides are separate elements sharing geometry)
    e_verts: np.ndarray       # (E,4,3) corners (triangles repeat the last)
    e_nv: np.ndarray          # (E,) 3 or 4
    e_centroid: np.ndarray
    e_normal: np.ndarray
    e_area: np.ndarray
    e_patch: np.ndarray
    e_face: np.ndarray
    e_side: np.ndarray        # +1 front, -1 back
    e_material: np.ndarray
    e_mesh: np.ndarray
    e_geom: np.ndarray        # geometric element shared by both sides (ray-caster primitive group)
    e_size: np.ndarray        # characteristic length (sqrt area)
    # patches
    p_verts: np.ndarray
    p_nv: np.ndarray
    p_centroid: np.ndarray
    p_normal: np.ndarray
    p_area: np.ndarray
    p_size: np.ndarray
    # ray caster triangles
    tri_verts: np.ndarray     # (T,3,3)
    tri_geom: np.ndarray      # (T,) geometric element
    geom_front: np.ndarray    # (G,) element on the front side
    geom_back: np.ndarray     # (G,) element on the back side or -1
    geom_normal: np.ndarray   # (G,3) front normal
    pieces: list = field(default_factory=list)
    face_pieces: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    skipped_faces: int = 0
    contact_cuts: int = 0
    contact_lines: list = field(default_factory=list)   # (face, a, b, cutter normal): see contact.py
    p_multi: np.ndarray | None = None   # patches made of several pieces (mesh._clusters)
    geom_closed: np.ndarray | None = None   # (G,) on a closed, consistently wound two-sided part


def _sizes(settings, extent_mesh, scale):
    s_patch = settings.patch_size * scale if settings.patch_size else settings.patch_fraction * extent_mesh
    if settings.element_size:
        m = max(1, int(round(s_patch / (settings.element_size * scale))))
    else:
        m = settings.elements_per_patch
    return s_patch, m


class _Builder:
    def __init__(self):
        self.cols = {k: [] for k in ("verts", "nv", "patch", "face", "side", "material", "mesh", "geom")}
        self.n_elem = 0
        self.n_geom = 0
        self.geom_front = []
        self.geom_back = []

    def _side(self, verts, nv, patch, face, side, material, mesh, geom):
        c = self.cols
        k = len(verts)
        c["verts"].append(verts); c["nv"].append(nv); c["patch"].append(patch)
        c["face"].append(np.broadcast_to(face, (k,))); c["side"].append(np.full(k, side))
        c["material"].append(np.broadcast_to(material, (k,))); c["mesh"].append(np.broadcast_to(mesh, (k,)))
        c["geom"].append(geom)
        ids = self.n_elem + np.arange(k)
        self.n_elem += k
        return ids

    def add_with(self, ev, env, patch_front, patch_back, face, material, mesh):
        """Add one piece's elements (ev (k,4,3)) on its front, and mirrored on its back when
        patch_back (the back elements' patches) is given. Returns their ids (front, back or None)."""
        k = len(ev)
        geom = self.n_geom + np.arange(k)
        self.n_geom += k
        front = self._side(ev, env, patch_front, face, 1, material, mesh, geom)
        back = None
        if patch_back is not None:   # mirrored: reverse the winding so the normal flips
            back = self._side(_reverse(ev, env), env, patch_back, face, -1, material, mesh, geom)
        self.geom_front.append(front)
        self.geom_back.append(back if back is not None else np.full(k, -1))
        return front, back

    def add_bulk(self, ev, env, patch_front, patch_back, face, material, mesh):
        """Add many one-element pieces at once; patch_back -1 where a piece is one-sided. Returns
        (front ids, back ids with -1 for one-sided pieces)."""
        k = len(ev)
        geom = self.n_geom + np.arange(k)
        self.n_geom += k
        front = self._side(ev, env, patch_front, face, 1, material, mesh, geom)
        two = np.flatnonzero(patch_back >= 0)
        back = np.full(k, -1)
        if two.size:
            back[two] = self._side(_reverse(ev[two], env[two]), env[two], patch_back[two], face[two], -1,
                                   material[two], mesh[two], geom[two])
        self.geom_front.append(front)
        self.geom_back.append(back)
        return front, back


def _reverse(v, nv):
    out = v.copy()
    q = nv == 4
    out[q] = v[q][:, [0, 3, 2, 1]]
    t = ~q
    out[t] = v[t][:, [0, 2, 1, 1]]
    return out


def _bilinear(Q, u, v):
    return ((1 - u) * (1 - v))[..., None] * Q[0] + (u * (1 - v))[..., None] * Q[1] \
        + (u * v)[..., None] * Q[2] + ((1 - u) * v)[..., None] * Q[3]


def _quad_grid(Q, nu_p, nv_p, cell_m):
    """Bilinear patch grid on quad Q (4,3); patch cell c = a*nv_p + b holds cell_m[c]^2 elements."""
    ev, epatch, starts = [], [], []
    k = 0
    for a in range(nu_p):
        for b in range(nv_p):
            c = a * nv_p + b
            m = int(cell_m[c])
            u = (a + np.arange(m + 1) / m) / nu_p
            v = (b + np.arange(m + 1) / m) / nv_p
            P = _bilinear(Q, u[:, None], v[None, :])
            ev.append(np.stack([P[:-1, :-1], P[1:, :-1], P[1:, 1:], P[:-1, 1:]], axis=2).reshape(-1, 4, 3))
            epatch.append(np.full(m * m, c))
            starts.append(k)
            k += m * m
    uu, vv = np.arange(nu_p + 1) / nu_p, np.arange(nv_p + 1) / nv_p
    Pp = _bilinear(Q, uu[:, None], vv[None, :])
    pv = np.stack([Pp[:-1, :-1], Pp[1:, :-1], Pp[1:, 1:], Pp[:-1, 1:]], axis=2).reshape(-1, 4, 3)
    ev = np.concatenate(ev)
    return ev, np.full(len(ev), 4), np.concatenate(epatch), pv, np.full(len(pv), 4), np.array(starts)


def _tri_cells(n):
    """Sub-triangles of an n-subdivided triangle as barycentric (i,j) corner triples, and their kind."""
    cells, kinds, ij = [], [], []
    for i in range(n):
        for j in range(n - i):
            cells.append(((i, j), (i + 1, j), (i, j + 1))); kinds.append(0); ij.append((i, j))
            if i + j <= n - 2:
                cells.append(((i + 1, j), (i + 1, j + 1), (i, j + 1))); kinds.append(1); ij.append((i, j))
    return np.array(cells, float) / n, np.array(kinds), np.array(ij)


def tri_table(n):
    """Local index of sub-triangle (i, j, up=0/down=1) in _tri_cells(n) order, -1 where absent."""
    _, kinds, ij = _tri_cells(n)
    table = -np.ones((n, n, 2), int)
    table[ij[:, 0], ij[:, 1], kinds] = np.arange(len(kinds))
    return table


def _tri_grid(T, n_p, cell_m):
    """Barycentric patch grid on triangle T (3,3); patch cell c holds cell_m[c]^2 sub-triangles."""
    pcells, pkinds, pij = _tri_cells(n_p)
    pv3 = T[0] + pcells[..., 0:1] * (T[1] - T[0]) + pcells[..., 1:2] * (T[2] - T[0])     # (C,3,3)
    ev, epatch, starts = [], [], []
    k = 0
    for c, P in enumerate(pv3):
        m = int(cell_m[c])
        cells, _, _ = _tri_cells(m)
        e3 = P[0] + cells[..., 0:1] * (P[1] - P[0]) + cells[..., 1:2] * (P[2] - P[0])
        ev.append(np.concatenate([e3, e3[:, 2:3]], axis=1))
        epatch.append(np.full(len(e3), c))
        starts.append(k)
        k += len(e3)
    pv = np.concatenate([pv3, pv3[:, 2:3]], axis=1)
    lookup = -np.ones((n_p, n_p, 2), int)
    lookup[pij[:, 0], pij[:, 1], pkinds] = np.arange(len(pcells))
    ev = np.concatenate(ev)
    return ev, np.full(len(ev), 3), np.concatenate(epatch), pv, np.full(len(pv), 3), np.array(starts), lookup


def extent(points):
    """A mesh's size, independent of its orientation: its diameter about its centroid over sqrt 2
    (the side of a square mesh). None: the normalised scene's (diameter 1)."""
    if points is None:
        return 1 / np.sqrt(2)
    r = np.sqrt(np.max(np.sum((points - points.mean(axis=0)) ** 2, axis=1)))
    return float(2 * r / np.sqrt(2))


def _quad_cells(pts, s_patch):
    la = max(np.linalg.norm(pts[1] - pts[0]), np.linalg.norm(pts[2] - pts[3]))
    lb = max(np.linalg.norm(pts[3] - pts[0]), np.linalg.norm(pts[2] - pts[1]))
    return max(1, int(np.ceil(la / s_patch - 1e-9))), max(1, int(np.ceil(lb / s_patch - 1e-9)))


def _tri_cells_count(T, s_patch):
    """Subdivisions of a triangle's patch grid: sub-triangles of about half a square patch's area,
    not too elongated either."""
    tarea = 0.5 * np.linalg.norm(np.cross(T[1] - T[0], T[2] - T[0]))
    lmax = max(np.linalg.norm(T[1] - T[0]), np.linalg.norm(T[2] - T[1]), np.linalg.norm(T[0] - T[2]))
    return max(1, int(np.ceil(np.sqrt(2 * tarea) / s_patch - 1e-9)), int(np.ceil(lmax / (2 * s_patch) - 1e-9)))


def _pieces_of(r):
    """A record's convex pieces: its quads, and the triangles of a fan over each other polygon."""
    for pts in r["polys"]:
        if len(pts) <= 4:      # a quad, or a triangle whose area the record has checked
            yield pts
            continue
        for k in range(1, len(pts) - 1):
            T = pts[[0, k, k + 1]]
            if 0.5 * np.linalg.norm(np.cross(T[1] - T[0], T[2] - T[0])) > 1e-14:
                yield T


class _PieceDims:
    """Per convex piece of every record (quads, and the triangles of a fan), the sizes that decide
    its patch grid, as arrays: counting elements at any scale is then one vector expression."""

    def __init__(self, records):
        rec, corners, quad = [], [], []
        for i, r in enumerate(records):
            for pts in _pieces_of(r):
                rec.append(i)
                quad.append(len(pts) == 4)
                corners.append(pts if len(pts) == 4 else np.concatenate([pts, pts[2:3]]))
        self.rec = np.array(rec, int)
        C = np.array(corners, float).reshape(-1, 4, 3)
        self.corners = C
        self.quad = np.array(quad, bool)
        length = np.linalg.norm(np.roll(C, -1, axis=1) - C, axis=2)     # edges 01 12 23 30
        tri_area2 = np.linalg.norm(np.cross(C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]), axis=1)
        # quads: the longer of each pair of opposite edges; triangles: sqrt(2 area) and half the longest edge
        self.la = np.where(self.quad, np.maximum(length[:, 0], length[:, 2]), np.sqrt(tri_area2))
        self.lb = np.where(self.quad, np.maximum(length[:, 3], length[:, 1]), np.maximum(np.maximum(length[:, 0], length[:, 1]), length[:, 3]) / 2)
        self.s_patch = np.array([r["s_patch"] for r in records], float)[self.rec] if rec else np.zeros(0)
        self.m = np.array([r["m"] for r in records], int)[self.rec] if rec else np.zeros(0, int)
        self.sides = np.array([2 if r["two_sided"] else 1 for r in records], int)[self.rec] if rec else np.zeros(0, int)

    def cells(self, scale=1.0):
        """Patch cells per piece (quad nu x nv, triangle n x n) and each piece's one-cell flag."""
        s = self.s_patch * scale
        a = np.maximum(1, np.ceil(self.la / s - 1e-9)).astype(int)
        b = np.maximum(1, np.ceil(self.lb / s - 1e-9)).astype(int)
        n_tri = np.maximum(a, b)
        count = np.where(self.quad, a * b, n_tri * n_tri)
        return count, count == 1

    def small_m(self, scale=1.0):
        """Elements per side of a piece that fits in one patch cell: one where it fits in one
        element (patch size / m), m as any patch otherwise."""
        s_e = self.s_patch * scale / self.m
        one = np.maximum(self.la, self.lb) <= s_e * (1 + 1e-9)
        return np.where(one, 1, self.m).astype(int)

    def count(self, scale=1.0):
        cells, one = self.cells(scale)
        per = np.where(one, self.small_m(scale) ** 2, cells * self.m ** 2)
        return int((per * self.sides).sum())


MIN_BUDGET_M = 2   # elements per patch side the budget keeps before it grows patches


def _within_budget(records, max_elements, warnings):
    """Fewer elements if the scene would exceed max_elements: first fewer per patch, down to
    MIN_BUDGET_M x MIN_BUDGET_M (the patches, which cost the shooting, are max_patches' to bound),
    then larger patches. Not down to one per patch: where tiny pieces set the count, one element per
    patch leaves the patches barely larger and the count barely lower, at a worse answer
    (docs/scale.md)."""
    dims = _PieceDims(records)
    n = dims.count()
    # a piece is at least one element whatever the size: the budget can only take what lies above that
    least = int(dims.sides.sum())
    target = max(max_elements, int(1.1 * least))
    if n <= target:
        return
    m0 = dims.m
    for m in range(int(m0.max()) - 1, MIN_BUDGET_M - 1, -1):
        dims.m = np.minimum(m0, m)
        if dims.count() <= target:
            for r in records:
                r["m"] = min(r["m"], m)
            warnings.append(f"{n:,} elements would exceed max_elements ({max_elements:,}): at most {m} x {m} "
                            f"elements per patch")
            return
    m = min(int(m0.max()), MIN_BUDGET_M)
    dims.m = np.minimum(m0, m)
    f = float(np.sqrt(dims.count() / target))
    for _ in range(8):   # the counts round up per polygon: grow until the grids fit
        if dims.count(f) <= target:
            break
        f *= 1.25
    for r in records:
        r["m"] = min(r["m"], m)
        r["s_patch"] *= f
    warnings.append(f"{n:,} elements would exceed max_elements ({max_elements:,}): at most {m} x {m} elements "
                    f"per patch, patches made {f:.2f}x larger")


def _patch_floor(records, max_patches):
    """No patch smaller than the scene's area shared among max_patches: per-part sizing makes small
    objects' patches small, and a scene of many small parts would otherwise multiply the patches
    of every large face beside them (the preset's budget, not the modeller's parts, sets the cost)."""
    if not records or not max_patches:
        return
    area = sum(r["area"] for r in records)
    floor = np.sqrt(area / max_patches)
    for r in records:
        r["s_patch"] = max(r["s_patch"], floor)


def _patch_m(patch_m, front, back, m):
    """Elements per side for patch cells with these front (and back: None, or -1 for a one-sided
    cell) patch ids: the preset's m, or the refined count (front and back share geometry, so a
    two-sided cell takes the larger of its two sides')."""
    out = np.broadcast_to(np.asarray(m), np.shape(front)).copy()
    if patch_m is not None:
        out = np.maximum(out, patch_m[front])
        if back is not None:
            out = np.where(back >= 0, np.maximum(out, patch_m[np.maximum(back, 0)]), out)
    return out


_BINS = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], float)
_BINS /= np.linalg.norm(_BINS, axis=1, keepdims=True)


def _face_records(mesh, mi, V, face_part, part_sizes, ext):
    """One record per usable face of a mesh: its convex polygons (a concave face's triangles), normal,
    sizes. Triangles and convex quads, the bulk of any real mesh, are checked as arrays; other
    polygons one by one. Returns (records in face order, degenerate faces)."""
    tol_area = 1e-14 * max(ext, 1e-9) ** 2

    def record(f, normal, polys, quad, area):
        s_patch, m, p_ext = part_sizes[face_part[f]]
        return dict(face=mesh.first_face + f, mesh=mi, part=(mi, int(face_part[f])), part_ext=p_ext,
                    material=int(mesh.material[f]), two_sided=mesh.two_sided, s_patch=s_patch, m=m,
                    normal=normal, polys=polys, quad=quad, area=float(area))

    F = len(mesh.polygons)
    out = [None] * F
    sizes = np.fromiter((len(p) for p in mesh.polygons), int, F)
    slow = []
    degenerate = 0
    for k in (3, 4):
        fi = np.flatnonzero(sizes == k)
        if not fi.size:
            continue
        idx = np.array([mesh.polygons[f] for f in fi], np.int64).reshape(-1, k)
        pts = V[idx]
        gap = np.linalg.norm(np.roll(pts, -1, axis=1) - pts, axis=2)
        nrm = polygon.newell_normal(pts)
        area = 0.5 * np.linalg.norm(nrm, axis=1)
        unit = nrm / np.maximum(2 * area, 1e-300)[:, None]
        ok = np.all(gap > 1e-12 * max(ext, 1e-9), axis=1) & (area > tol_area)
        if k == 4:
            e = np.roll(pts, -1, axis=1) - pts
            c = np.cross(e, np.roll(e, -1, axis=1))
            ok &= np.all(np.einsum("fkc,fc->fk", c, unit) > 0, axis=1)
        slow.extend(fi[~ok].tolist())
        for j in np.flatnonzero(ok):
            f = int(fi[j])
            out[f] = record(f, unit[j], [pts[j]], k == 4, area[j])
    slow.extend(np.flatnonzero((sizes != 3) & (sizes != 4)).tolist())
    for f in slow:
        poly = mesh.polygons[f]
        pts, _ = polygon.drop_repeats(V[poly], poly, 1e-12 * max(ext, 1e-9))
        if len(pts) < 3:
            degenerate += 1
            continue
        nrm = polygon.newell_normal(pts)
        area = 0.5 * np.linalg.norm(nrm)
        if area <= tol_area:
            degenerate += 1
            continue
        nrm = nrm / np.linalg.norm(nrm)
        if polygon.is_convex(pts, nrm):
            polys = [pts]
        else:   # concave: triangles, each convex
            polys = [pts[t] for t in polygon.triangulate(pts, nrm)]
        polys = [q for q in polys if np.linalg.norm(polygon.newell_normal(q)) > 2e-14 * ext ** 2]
        out[f] = record(f, nrm, polys, len(pts) == 4, area)
    return [r for r in out if r is not None], degenerate


def _clusters(pieces, records, emissive, max_patches, gridded):
    """Patches for the pieces that fit in one patch cell: pieces of one surface (same loose part,
    material and side, normals in one of 26 direction bins, centroids in one patch-size cell of the
    part's grid, connected through shared corners, never through a corner on a contact line) shoot
    as one patch, so a finely tessellated surface has as many patches as a coarse one. Loose parts
    smaller than their patch (beams, tiles, bolts: thousands of them in a real scene) join the other
    small parts' pieces of their cell and direction bin, connected or not: their reflected light is
    shot from one point of the cluster (Rushmeier et al. 1993 simplify such detail for the indirect
    light; its direct light is still evaluated at every output point). Where the clusters and the
    `gridded` cells of larger faces still exceed max_patches, the cells grow. Emitters keep a patch
    per piece (their light is exact). Returns the cluster of each piece (-1 for pieces that are not
    small)."""
    small = np.flatnonzero(pieces["one"])
    cluster = np.full(len(pieces["rec"]), -1)
    if not small.size:
        return cluster
    rec = pieces["rec"][small]
    alone = emissive[np.array([r["material"] for r in records])][rec]
    corners = pieces["corners"][small]
    nv = pieces["nv"][small]
    cen = np.where((nv == 4)[:, None], corners.mean(axis=1), corners[:, :3].mean(axis=1))
    nrm = np.array([records[i]["normal"] for i in rec])
    s_patch = np.array([records[i]["s_patch"] for i in rec])
    detail = np.array([r["part_ext"] < r["s_patch"] for r in records])[rec]
    part = np.array([(-1, -1, r["material"]) if d else (r["part"][0], r["part"][1], r["material"])
                     for r, d in zip((records[i] for i in rec), detail)])
    direction = np.argmax(nrm @ _BINS.T, axis=1)
    # connected within a bucket: pieces sharing a corner position, but not through a corner on a
    # contact line (the floor on the two sides of a wall through it), only around the line's end;
    # a detail part's pieces are all linked to their bucket
    k = np.repeat(np.arange(len(rec)), 4)
    flat = corners.reshape(-1, 3)
    pos = np.round(flat / parts.WELD).astype(np.int64)
    pos[np.repeat(detail, 4)] = -7
    on_line = np.zeros(len(k), bool)
    for i in np.unique(rec):           # rec is in piece order, so each record's pieces are a run
        lines = records[i].get("contact_lines")
        if lines:
            lo, hi = np.searchsorted(rec, i), np.searchsorted(rec, i, side="right")
            sel = np.arange(4 * lo, 4 * hi)
            for a, b, _ in lines:
                on_line[sel] |= contact.on_segment(flat[sel], a, b)
    unlinked = np.where(on_line & ~np.repeat(detail, 4), np.arange(len(k)), -1)
    grow, before = 1.0, None
    for _ in range(5):
        cell = np.floor(cen / (grow * s_patch[:, None])).astype(np.int64)
        bucket = parts.row_ids(*part.T, direction, *cell.T, np.where(alone, np.arange(len(rec)), -1))
        key = parts.row_ids(bucket[k], *pos.T, unlinked)
        label = parts._components(k, key, len(rec))
        _, first, lab = np.unique(label, return_index=True, return_inverse=True)
        if not max_patches or len(first) + gridded <= max_patches or (before and len(first) > 0.95 * before):
            break
        before = len(first)
        grow *= 1.5
    order = np.argsort(first)              # clusters numbered by their first piece
    rank = np.empty(len(order), int)
    rank[order] = np.arange(len(order))
    cluster[small] = rank[lab.reshape(-1)]
    return cluster


def discretise(scene, settings, centre, scale, patch_m=None, stages=QUIET):
    """Split every face of `scene` into patches and elements (normalised frame). Each loose part of
    a mesh (parts.py) is sized by its own extent; an emitting part by the scene's (its direct light
    is evaluated exactly at the receivers, so its patches only stratify the shadow rays and need not
    be fine). Faces larger than a patch get a grid of patches of m x m elements; smaller ones get
    the elements their size needs (one, for a face smaller than an element) and share a patch with
    their neighbours on the same surface (_clusters)."""
    stages(f"reading {scene.face_count:,} faces")
    emissive = np.array([np.any(m.emission > 0) for m in scene.materials]) if scene.materials else np.zeros(0, bool)
    warnings = []
    # each loose part is an object of its own (a room and the box in it are sized the same whether
    # they come as two meshes or joined into one); a small one is sized as if it were half the
    # typical part: many small objects must not each cost as many patches as a wall (the typical
    # part, not the scene, so one huge ground plane does not coarsen everything else)
    loose = [parts.loose_parts((m.vertices - centre) * scale, m.polygons) for m in scene.meshes]
    # two-sided meshes: which loose parts are closed, consistently wound solids (a point inside one
    # is buried, as under a one-sided face)
    closed = [parts.closed_parts((m.vertices - centre) * scale, m.polygons, fp) if m.two_sided and len(fp)
              else np.zeros(len(used), bool) for m, (fp, used) in zip(scene.meshes, loose)]
    lamps = np.array([(L.position - centre) * scale for L in scene.point_lights]).reshape(-1, 3)
    for c, m, (fp, used) in zip(closed, scene.meshes, loose):
        for k in np.flatnonzero(c):   # a lamp inside a closed part lights its inside
            P = (m.vertices[used[k]] - centre) * scale
            if np.any(np.all((lamps >= P.min(axis=0)) & (lamps <= P.max(axis=0)), axis=1)):
                c[k] = False
    extents = [extent((m.vertices[u] - centre) * scale) for m, (_, used) in zip(scene.meshes, loose) for u in used]
    typical = float(np.median(extents)) if extents else 1.0
    skipped = 0
    records = []
    stages(f"checking {scene.face_count:,} faces")
    for mi, mesh in enumerate(scene.meshes):
        V = (mesh.vertices - centre) * scale
        used = np.unique(np.concatenate(mesh.polygons)) if mesh.polygons else np.zeros(0, int)
        ext = extent(V[used]) if used.size else 0.0
        face_part, part_used = loose[mi]
        all_emit = np.ones(len(part_used), bool)
        if len(face_part):
            np.logical_and.at(all_emit, face_part, emissive[mesh.material])
        part_sizes = []
        for k, u in enumerate(part_used):
            p_ext = extent(V[u])
            size_ext = max(p_ext, 0.5 * typical)
            if all_emit[k]:
                size_ext = max(p_ext, extent(None))   # the normalised scene's own extent
            part_sizes.append(_sizes(settings, max(size_ext, 1e-9), scale) + (p_ext,))
        recs, degenerate = _face_records(mesh, mi, V, face_part, part_sizes, ext)
        for r in recs:
            r["closed"] = bool(closed[mi][r["part"][1]])
        records.extend(recs)
        if degenerate:
            skipped += degenerate
            warnings.append(f"mesh {mi}: skipped {degenerate} degenerate face(s) (zero area or fewer than 3 distinct vertices)")
    stages(f"sizing patches: {len(records):,} faces")
    _patch_floor(records, settings.max_patches)
    _within_budget(records, settings.max_elements, warnings)
    contact_ok = len(records) <= settings.contact_max_faces
    if contact_ok:
        stages(f"contact lines: {len(records):,} faces")
        hidden = contact.hide_coplanar(records, [emissive[r["material"]] for r in records])
        gone = {r["face"] for r in records if not r["polys"]}
        for face, top in hidden:
            what = "all of it" if face in gone else "the part beneath"
            warnings.append(f"face {face}: hidden under coplanar face {top} ({what}, left out)")
        records = [r for r in records if r["polys"]]   # wholly covered: no pieces, as a skipped face
    cuts = contact.cut_faces(records) if contact_ok else 0
    if not contact_ok:
        warnings.append(f"{len(records)} faces: more than contact_max_faces ({settings.contact_max_faces}), "
                        "contact lines are not cut (light may leak along intersections)")
    disc = _build(records, emissive, patch_m, warnings, skipped, settings.max_patches, stages)
    if disc is None:
        return None, warnings, skipped
    disc.contact_cuts = cuts
    disc.contact_lines = [(r["face"], a, b, n) for r in records for a, b, n in r.get("contact_lines", ())]
    return disc, warnings, skipped


def _build(records, emissive, patch_m, warnings, skipped, max_patches=0, stages=QUIET):
    dims = _PieceDims(records)
    if not len(dims.rec):
        return None
    cells, one = dims.cells()
    m_small = dims.small_m()
    corners = dims.corners
    nv = np.where(dims.quad, 4, 3)
    pieces = dict(rec=dims.rec, one=one, corners=corners, nv=nv)
    stages(f"clustering {len(dims.rec):,} pieces into patches")
    cluster = _clusters(pieces, records, emissive, max_patches, int(cells[~one].sum()))
    two = np.array([r["two_sided"] for r in records], bool)[dims.rec]
    # patch ids in piece order: a gridded piece's cells (front, then back), a cluster's pair at
    # its first piece
    count = np.where(one, 1, cells)
    first_of_cluster = np.zeros(len(cluster), bool)
    if (cluster >= 0).any():
        _, fc = np.unique(cluster[cluster >= 0], return_index=True)
        first_of_cluster[np.flatnonzero(cluster >= 0)[fc]] = True
    takes = np.where(cluster >= 0, first_of_cluster, True) * count * np.where(two, 2, 1)
    base = np.cumsum(takes) - takes
    C = int(cluster.max()) + 1 if (cluster >= 0).any() else 0
    c_front = np.zeros(max(C, 1), int)
    c_front[cluster[first_of_cluster]] = base[first_of_cluster]
    piece_front = np.where(cluster >= 0, c_front[np.maximum(cluster, 0)], base)
    P = int(takes.sum())
    b = _Builder()
    p_verts = np.zeros((P, 4, 3))
    p_nv = np.zeros(P, int)
    piece_list = [None] * len(dims.rec)
    # elements per side: a one-cell piece's own (one below an element), the preset's for a grid,
    # or the refined count (front and back share geometry: the larger of the two sides')
    m_piece = np.where(one, _patch_m(patch_m, piece_front, np.where(two, piece_front + 1, -1), m_small), dims.m)
    bulk = np.flatnonzero(one & (m_piece == 1))
    # patch polygons: a piece's own cells (a cluster of several pieces gets its own in _shape_clusters)
    if bulk.size:
        p_verts[piece_front[bulk]], p_nv[piece_front[bulk]] = corners[bulk], nv[bulk]
        tb = bulk[two[bulk]]
        p_verts[piece_front[tb] + 1], p_nv[piece_front[tb] + 1] = _reverse(corners[tb], nv[tb]), nv[tb]
    for i in np.flatnonzero(~(one & (m_piece == 1))):
        if not i % 4096:
            stages(f"patches and elements: {len(dims.rec):,} pieces", i / len(dims.rec))
        r = records[dims.rec[i]]
        q = int(cells[i])
        fr = int(piece_front[i]) + np.arange(q)
        back = fr + q if two[i] else None
        cm = _patch_m(patch_m, fr, back, m_small[i] if one[i] else r["m"])
        if dims.quad[i]:
            pts = corners[i]
            nu_p, nv_p = _quad_cells(pts, r["s_patch"])
            ev, env, ep, pv, pnv, starts = _quad_grid(pts, nu_p, nv_p, cm)
            lookup = None
        else:
            pts = corners[i, :3]
            nu_p = nv_p = _tri_cells_count(pts, r["s_patch"])
            ev, env, ep, pv, pnv, starts, lookup = _tri_grid(pts, nu_p, cm)
        if one[i]:   # the piece itself, not its 1 x 1 grid's rounded copy
            pv, pnv = corners[i:i + 1], nv[i:i + 1]
        p_verts[fr], p_nv[fr] = pv, pnv
        if back is not None:
            p_verts[back], p_nv[back] = _reverse(pv, pnv), pnv
        f, bk = b.add_with(ev, env, fr[0] + ep, None if back is None else back[0] + ep, r["face"], r["material"], r["mesh"])
        piece_list[i] = Piece(r["face"], "quad" if dims.quad[i] else "tri", pts, nu_p, nv_p, cm, f[starts],
                              None if bk is None else bk[starts], fr, lookup)
    if bulk.size:   # pieces that are one element: their corners are the element, added as arrays
        rr = [records[j] for j in dims.rec[bulk]]
        pf = piece_front[bulk]
        pb = np.where(two[bulk], pf + 1, -1)
        f, bk = b.add_bulk(corners[bulk], nv[bulk], pf, pb, np.array([r["face"] for r in rr]),
                           np.array([r["material"] for r in rr]), np.array([r["mesh"] for r in rr]))
        for n, i in enumerate(bulk):
            quad = bool(dims.quad[i])
            lookup = None if quad else _ONE_TRI_LOOKUP
            piece_list[i] = Piece(int(rr[n]["face"]), "quad" if quad else "tri", corners[i] if quad else corners[i, :3],
                                  1, 1, _ONE, f[n:n + 1], None if bk[n] < 0 else bk[n:n + 1], pf[n:n + 1], lookup)
    face_pieces = {}
    for pc in piece_list:
        face_pieces.setdefault(pc.face, []).append(pc)
    disc = _finish(b, p_verts, p_nv, piece_list, face_pieces, warnings, skipped)
    closed_face = np.zeros(max(r["face"] for r in records) + 1, bool)
    closed_face[[r["face"] for r in records if r.get("closed")]] = True
    disc.geom_closed = closed_face[disc.e_face[disc.geom_front]]
    _shape_clusters(disc, cluster, piece_front, two)
    return disc


_ONE = np.array([1])
_ONE_TRI_LOOKUP = np.array([[[0, -1]]])


def _shape_clusters(d, cluster, piece_front, two):
    """A patch of several pieces gets its centroid and mean normal from its elements, and as its
    polygon (for sample points, and exact factors where it has many elements) a rectangle in its
    mean plane, along its longest element edge, of its own area."""
    multi = np.zeros(len(d.p_area), bool)
    if (cluster >= 0).any():
        n_members = np.bincount(cluster[cluster >= 0])
        fronts = np.unique(piece_front[(cluster >= 0)][n_members[cluster[cluster >= 0]] > 1])
        multi[fronts] = True
        backs = np.unique(piece_front[(cluster >= 0) & two][n_members[cluster[(cluster >= 0) & two]] > 1]) + 1
        multi[backs] = True
    d.p_multi = multi
    ids = np.flatnonzero(multi)
    if not ids.size:
        return
    P = len(d.p_area)
    a = d.e_area
    sel = np.flatnonzero(multi[d.e_patch])
    ep = d.e_patch[sel]
    w = a[sel]
    A = np.bincount(ep, weights=w, minlength=P)[ids]
    cen = np.stack([np.bincount(ep, weights=w * d.e_centroid[sel, c], minlength=P)[ids] for c in range(3)], 1) / A[:, None]
    nrm = np.stack([np.bincount(ep, weights=w * d.e_normal[sel, c], minlength=P)[ids] for c in range(3)], 1)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    slot = np.full(P, -1)
    slot[ids] = np.arange(ids.size)
    s = slot[ep]
    rel = d.e_verts[sel] - cen[s][:, None, :]                       # (n,4,3)
    rel = rel - np.einsum("nkc,nc->nk", rel, nrm[s])[..., None] * nrm[s][:, None, :]
    # the rectangle's first axis along the cluster's longest element edge: a grid of quads or a
    # quad split into triangles is then covered exactly (principal axes are arbitrary for a square)
    ev = d.e_verts[sel]
    edge = np.roll(ev, -1, axis=1) - ev
    length = np.linalg.norm(edge, axis=2)
    k = np.argmax(length, axis=1)
    longest = edge[np.arange(len(sel)), k]
    best = np.full(ids.size, -1.0)
    np.maximum.at(best, s, length[np.arange(len(sel)), k])
    pick = np.flatnonzero(length[np.arange(len(sel)), k] >= best[s])
    t1 = np.zeros((ids.size, 3))
    t1[s[pick]] = longest[pick]
    t1 -= np.einsum("ij,ij->i", t1, nrm)[:, None] * nrm
    t1 /= np.maximum(np.linalg.norm(t1, axis=1, keepdims=True), 1e-300)
    t2 = np.cross(nrm, t1)
    h1 = np.zeros(ids.size)
    h2 = np.zeros(ids.size)
    np.maximum.at(h1, s, np.abs(np.einsum("nkc,nc->nk", rel, t1[s])).max(axis=1))
    np.maximum.at(h2, s, np.abs(np.einsum("nkc,nc->nk", rel, t2[s])).max(axis=1))
    h1, h2 = np.maximum(h1, 1e-12), np.maximum(h2, 1e-12)
    f = np.sqrt(A / (4 * h1 * h2))
    h1, h2 = h1 * f, h2 * f
    u, v = (h1[:, None] * t1), (h2[:, None] * t2)
    d.p_verts[ids] = np.stack([cen - u - v, cen + u - v, cen + u + v, cen - u + v], axis=1)
    d.p_nv[ids] = 4
    d.p_centroid[ids] = cen
    d.p_normal[ids] = nrm


def patch_sizes(d):
    """Elements per side of each patch, from the pieces' cell tables."""
    m = np.ones(len(d.p_area), int)
    for p in d.pieces:
        m[p.cell_patch] = p.cell_m
        if p.cell_back is not None:
            m[p.cell_patch + len(p.cell_m)] = p.cell_m
    return m


def _poly_props(verts, nv):
    tri = nv == 3
    v = verts.copy()
    v[tri, 3] = v[tri, 2]
    nrm = polygon.newell_normal(v)
    area = 0.5 * np.linalg.norm(nrm, axis=1)
    n = nrm / np.maximum(2 * area, 1e-300)[:, None]
    cen = np.where(tri[:, None], verts[:, :3].mean(axis=1), _quad_centroid(verts))
    return cen, n, area


def _quad_centroid(v):
    # area centroid of the two triangles (exact for planar quads)
    a1 = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1)
    a2 = 0.5 * np.linalg.norm(np.cross(v[:, 2] - v[:, 0], v[:, 3] - v[:, 0]), axis=1)
    c1 = (v[:, 0] + v[:, 1] + v[:, 2]) / 3
    c2 = (v[:, 0] + v[:, 2] + v[:, 3]) / 3
    w = np.maximum(a1 + a2, 1e-300)
    return (c1 * a1[:, None] + c2 * a2[:, None]) / w[:, None]


def _finish(b, pverts, pnv, pieces, face_pieces, warnings, skipped):
    cat = {k: np.concatenate(v) for k, v in b.cols.items()}
    e_c, e_n, e_a = _poly_props(cat["verts"], cat["nv"])
    P = len(pverts)
    p_area = np.bincount(cat["patch"], weights=e_a, minlength=P)
    p_c, p_n, _ = _poly_props(pverts, pnv)
    geom_front = np.concatenate(b.geom_front)
    geom_back = np.concatenate(b.geom_back)
    # ray-caster triangles from the front elements' geometry
    fv = cat["verts"][geom_front]
    fnv = cat["nv"][geom_front]
    t1 = fv[:, [0, 1, 2]]
    quads = np.flatnonzero(fnv == 4)
    t2 = fv[quads][:, [0, 2, 3]]
    tri_verts = np.concatenate([t1, t2])
    tri_geom = np.concatenate([np.arange(len(fv)), quads])
    return Discretisation(
        e_verts=cat["verts"], e_nv=cat["nv"], e_centroid=e_c, e_normal=e_n, e_area=e_a,
        e_patch=cat["patch"], e_face=cat["face"], e_side=cat["side"], e_material=cat["material"],
        e_mesh=cat["mesh"], e_geom=cat["geom"], e_size=np.sqrt(e_a),
        p_verts=pverts, p_nv=pnv, p_centroid=p_c, p_normal=p_n, p_area=p_area, p_size=np.sqrt(p_area),
        tri_verts=tri_verts, tri_geom=tri_geom, geom_front=geom_front, geom_back=geom_back,
        geom_normal=e_n[geom_front], pieces=pieces, face_pieces=face_pieces, warnings=warnings,
        skipped_faces=skipped)

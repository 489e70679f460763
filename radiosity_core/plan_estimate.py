"""What the solver will make of a scene, counted before it is built: its patches, elements, emitting
patches, near receivers and sky rays, and from them the time of the whole solve and of the outputs'
evaluation (estimate.seconds, estimate.evaluation_seconds), in about a second on 10^5 faces.

It follows mesh.discretise's sizing as arrays and builds nothing: each loose part sized by its own
extent (emitters by the scene's), the patch floor of max_patches, the element budget, and the small
pieces grouped into patches by surface (same part, material, normal bin and patch-size cell,
connected through shared corners), grown until they fit max_patches. Where contact lines are cut
(up to contact_max_faces faces) it counts the pairs of faces that cut each other and prices what
the cuts add and the refinement along the lines from them, without cutting; buried elements are
counted as receiving. So it is a guide to the cost, not the mesher:
tests/core/test_plan_estimate.py bounds how far its counts may lie from the mesher's."""
from dataclasses import dataclass

import numpy as np

from . import estimate, parts
from .formfactors import NEAR_MAX
from .lights import SKY_RAY_BUDGET, SKY_RAY_BUDGET_GATHERED
from .mesh import MIN_BUDGET_M
from .analysis import GATHER_SHARE

_BINS = np.array([(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)], float)
_BINS /= np.linalg.norm(_BINS, axis=1, keepdims=True)

# Solver.__init__ besides what the counts above price: reading and checking faces, clustering, the ray
# caster, buried points, the rows' set-up; measured on the real scene (benchmarks/results/scale_real.md:
# 124,789 faces, 267k elements, 15-24 s) and the add-on's test rooms
SETUP_SECONDS_PER_FACE = 5.0e-5
SETUP_SECONDS_PER_ELEMENT = 5.0e-5
SETUP_SECONDS_PER_CUT = 1.5e-3      # contact cutting, a Python loop per pair (contact.cut_faces)
SETUP_SECONDS = 0.05


@dataclass
class Counts:
    faces: int
    pieces: int
    patches: int
    elements: int
    emitter_patches: int
    clustered_share: float     # share of the area in patches of several pieces (the final gather's test)
    gathers: bool              # the plan will gather the indirect light at every output point
    occluded: bool
    near: float                # mean near receivers per row
    sky_rays: int
    children: int = 0          # elements contact refinement will make (refine.contact_children)
    contact_pairs: int = 0     # pieces crossed by another part's plane (each a contact cut)

    def setup_seconds(self):
        return SETUP_SECONDS + SETUP_SECONDS_PER_FACE * self.faces + SETUP_SECONDS_PER_ELEMENT * self.elements \
            + SETUP_SECONDS_PER_CUT * self.contact_pairs

    def solve_seconds(self, settings):
        """The solve's estimate from these counts (as Solver.estimated_seconds, without refinement)."""
        return estimate.seconds(self.patches, settings, elements=self.elements,
                                emitter_patches=max(self.emitter_patches, 1), occluded=self.occluded,
                                near=self.near, sky_rays=self.sky_rays, children=self.children)

    def evaluation_seconds(self, points, settings):
        return estimate.evaluation_seconds(points, settings, self.gathers)


def _hash(*columns):
    """One id per row of integer columns (equal rows, equal ids): a 64-bit mix, then one unique.
    Two different rows sharing a hash is possible and harmless here (a count a little low)."""
    h = np.full(len(columns[0]), 0xcbf29ce484222325, np.uint64)
    with np.errstate(over="ignore"):
        for c in columns:
            h = (h ^ np.asarray(c, np.int64).astype(np.uint64)) * np.uint64(0x100000001b3)
            h ^= h >> np.uint64(29)
    return np.unique(h, return_inverse=True)[1].reshape(-1)


def _frame(scene):
    used = [m.vertices[np.unique(np.concatenate(m.polygons))] for m in scene.meshes if m.polygons]
    allv = np.concatenate(used)
    mean = allv.mean(axis=0)
    diameter = 2 * float(np.sqrt(np.max(np.sum((allv - mean) ** 2, axis=1))))
    return (allv.min(axis=0) + allv.max(axis=0)) / 2, 1.0 / max(diameter, 1e-300)


def _part_extents(V, face, vid, part, n):
    """Each part's extent (mesh.extent: diameter about the centroid of its vertices over sqrt 2)."""
    pv = np.unique(part[face].astype(np.int64) * (len(V) + 1) + vid)
    p, v = pv // (len(V) + 1), pv % (len(V) + 1)
    count = np.bincount(p, minlength=n)
    mean = np.stack([np.bincount(p, weights=V[v, c], minlength=n) for c in range(3)], 1) / np.maximum(count, 1)[:, None]
    r2 = np.zeros(n)
    np.maximum.at(r2, p, np.sum((V[v] - mean[p]) ** 2, axis=1))
    return 2 * np.sqrt(r2) / np.sqrt(2)


def _twice_area_normal(C):
    """(n,4,3) corners (a triangle repeats its last) -> their normal times twice their area."""
    return np.cross(C[:, 1] - C[:, 0], C[:, 2] - C[:, 0]) + np.cross(C[:, 2] - C[:, 0], C[:, 3] - C[:, 0])


def _mesh_pieces(mesh, V, emissive):
    """The convex pieces of one mesh's usable faces (quads, triangles, fans of larger polygons) as
    arrays, with their corners' welded position ids and the loose part of each."""
    polys = mesh.polygons
    F = len(polys)
    _sizes, face, vid, key = parts._corners(V, polys)
    label = parts._components(face, key, F)
    _, part = np.unique(label, return_inverse=True)
    part = part.reshape(-1)
    n_parts = int(part.max()) + 1
    p_ext = _part_extents(V, face, vid, part, n_parts)
    all_emit = np.ones(n_parts, bool)
    np.logical_and.at(all_emit, part, emissive[mesh.material])
    used = np.unique(vid)
    ext = float(2 * np.sqrt(np.max(np.sum((V[used] - V[used].mean(axis=0)) ** 2, axis=1))) / np.sqrt(2))
    start = np.cumsum(_sizes) - _sizes
    # pieces: quads as they are, every other face fanned from its first corner
    out_face, out_idx = [], []
    for k in np.unique(_sizes):
        fi = np.flatnonzero(_sizes == k)
        idx = start[fi][:, None] + np.arange(k)[None, :]       # corner slots of these faces
        if k == 4:
            out_face.append(fi); out_idx.append(idx)
        else:
            for j in range(1, k - 1):
                out_face.append(fi); out_idx.append(np.stack([idx[:, 0], idx[:, j], idx[:, j + 1], idx[:, j + 1]], 1))
    pf = np.concatenate(out_face)
    slots = np.concatenate(out_idx)
    C = V[vid[slots]]
    quad = slots[:, 3] != slots[:, 2]
    # a concave or folded quad is two triangles, as the mesher triangulates it
    e = np.roll(C, -1, axis=1) - C
    nrm = _twice_area_normal(C)
    convex = np.all(np.einsum("fkc,fc->fk", np.cross(e, np.roll(e, -1, axis=1)), nrm) > 0, axis=1)
    bad = np.flatnonzero(quad & ~convex)
    if bad.size:
        s2 = slots[bad][:, [0, 2, 3, 3]]
        slots[bad] = slots[bad][:, [0, 1, 2, 2]]
        slots = np.concatenate([slots, s2])
        pf = np.concatenate([pf, pf[bad]])
        quad[bad] = False
        quad = np.concatenate([quad, np.zeros(len(bad), bool)])
        C = V[vid[slots]]
    area2 = np.linalg.norm(_twice_area_normal(C), axis=1)
    gap = np.linalg.norm(np.roll(C, -1, axis=1) - C, axis=2)
    gap[~quad, 2] = np.inf                                     # a triangle's repeated last corner
    ok = (area2 > 2e-14 * max(ext, 1e-9) ** 2) & np.all(gap > 1e-12 * max(ext, 1e-9), axis=1)
    slots, pf, quad, C, area2 = slots[ok], pf[ok], quad[ok], C[ok], area2[ok]
    normal = _twice_area_normal(C)
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
    return dict(corners=C, quad=quad, area=area2 / 2, normal=normal, weld=key[slots], part=part[pf],
                material=np.asarray(mesh.material)[pf], face=pf), p_ext, all_emit


def plan_counts(scene, settings):
    """The Counts the solver will have for `scene` under `settings` (see the module's docstring)."""
    s = settings
    centre, scale = _frame(scene)
    emissive = np.array([np.any(m.emission > 0) for m in scene.materials]) if scene.materials else np.zeros(0, bool)
    meshes, exts, emits = [], [], []
    for m in scene.meshes:
        if not len(m.polygons):
            continue
        pc, p_ext, all_emit = _mesh_pieces(m, (m.vertices - centre) * scale, emissive)
        pc["two"] = m.two_sided
        meshes.append(pc); exts.append(p_ext); emits.append(all_emit)
    typical = float(np.median(np.concatenate(exts)))
    cols = {k: [] for k in ("corners", "quad", "area", "normal", "weld", "material", "s_patch", "m", "sides", "part",
                            "part_ext", "mesh")}
    n_parts = 0
    for mi, (pc, p_ext, all_emit) in enumerate(zip(meshes, exts, emits)):
        size_ext = np.where(all_emit, np.maximum(p_ext, 1 / np.sqrt(2)), np.maximum(p_ext, 0.5 * typical))
        size_ext = np.maximum(size_ext, 1e-9)
        s_patch = s.patch_size * scale if s.patch_size else s.patch_fraction * size_ext
        if s.element_size:
            m = np.maximum(1, np.round(s_patch / (s.element_size * scale))).astype(int)
        else:
            m = np.full(len(p_ext), s.elements_per_patch)
        for k in ("corners", "quad", "area", "normal", "weld", "material"):
            cols[k].append(pc[k])
        cols["s_patch"].append(s_patch[pc["part"]]); cols["m"].append(m[pc["part"]])
        cols["sides"].append(np.full(len(pc["area"]), 2 if pc["two"] else 1))
        cols["part"].append(pc["part"] + n_parts); cols["part_ext"].append(p_ext[pc["part"]])
        cols["mesh"].append(np.full(len(pc["area"]), mi))
        n_parts += len(p_ext)
    p = {k: np.concatenate(v) for k, v in cols.items()}
    # faces' areas (a fanned face's pieces sum to it) set the patch floor, as mesh._patch_floor
    if s.max_patches:
        p["s_patch"] = np.maximum(p["s_patch"], np.sqrt(p["area"].sum() / s.max_patches))
    C, quad = p["corners"], p["quad"]
    length = np.linalg.norm(np.roll(C, -1, axis=1) - C, axis=2)
    la = np.where(quad, np.maximum(length[:, 0], length[:, 2]), np.sqrt(2 * p["area"]))
    longest = np.maximum(np.maximum(length[:, 0], length[:, 1]), length[:, 3])
    lb = np.where(quad, np.maximum(length[:, 3], length[:, 1]), longest / 2)
    sides = p["sides"]

    def cells(s_patch):
        a = np.maximum(1, np.ceil(la / s_patch - 1e-9)).astype(np.int64)
        b = np.maximum(1, np.ceil(lb / s_patch - 1e-9)).astype(np.int64)
        n = np.where(quad, a * b, np.maximum(a, b) ** 2)
        return n, n == 1

    def small_m(s_patch, m):
        return np.where(np.maximum(la, lb) <= s_patch / m * (1 + 1e-9), 1, m)

    def count(s_patch, m):
        n, one = cells(s_patch)
        return int((np.where(one, small_m(s_patch, m) ** 2, n * m ** 2) * sides).sum())

    # the element budget (mesh._within_budget): fewer elements per patch, then larger patches
    n0 = count(p["s_patch"], p["m"])
    target = max(s.max_elements, int(1.1 * int(sides.sum())))
    if n0 > target:
        m0, done = p["m"], False
        for mm in range(int(m0.max()) - 1, MIN_BUDGET_M - 1, -1):
            if count(p["s_patch"], np.minimum(m0, mm)) <= target:
                p["m"], done = np.minimum(m0, mm), True
                break
        if not done:
            p["m"] = np.minimum(m0, min(int(m0.max()), MIN_BUDGET_M))
            f = float(np.sqrt(count(p["s_patch"], p["m"]) / target))
            for _ in range(8):
                if count(p["s_patch"] * f, p["m"]) <= target:
                    break
                f *= 1.25
            p["s_patch"] = p["s_patch"] * f
    n_cells, one = cells(p["s_patch"])
    m_small = small_m(p["s_patch"], p["m"])
    elements = int((np.where(one, m_small ** 2, n_cells * p["m"] ** 2) * sides).sum())
    emit_piece = emissive[p["material"]] if emissive.size else np.zeros(len(quad), bool)
    cluster = _clusters(p, one, emit_piece, s.max_patches, int(n_cells[~one].sum()))
    # patches: a cluster's pair (front and back), a gridded piece's cells on each side
    small = np.flatnonzero(one)
    n_clusters = int(cluster.max()) + 1 if small.size else 0
    c_sides = np.zeros(n_clusters, int)
    c_sides[cluster] = sides[small]
    members = np.bincount(cluster, minlength=n_clusters)
    patches = int(c_sides.sum() + (n_cells[~one] * sides[~one]).sum())
    c_emit = np.zeros(n_clusters, bool)
    c_emit[cluster[emit_piece[small]]] = True
    emitter_patches = int(c_sides[c_emit].sum() + (n_cells[~one & emit_piece] * sides[~one & emit_piece]).sum())
    multi_area = p["area"][small][members[cluster] > 1] * sides[small][members[cluster] > 1]
    share = float(multi_area.sum() / max((p["area"] * sides).sum(), 1e-300))
    rho = np.array([mt.reflectance for mt in scene.materials]) if scene.materials else np.zeros((0, 3))
    reflects = bool(np.any(rho > 0))
    gathers = bool(s.gather_resolution and ("final_gather" in s.force or (share >= GATHER_SHARE and reflects)))
    occluded = "occlusion" in s.force or _occluded(scene, p, centre, scale)
    near = _near(p, one, cluster, n_clusters, n_cells, m_small, s) if occluded else 0.0
    pairs, children = 0, 0
    if scene.face_count <= s.contact_max_faces:
        pairs, children, more_patches, more_elements = _contact(p, one, cluster, n_clusters, n_cells, m_small,
                                                                s.contact_refine if occluded else 0)
        patches, elements = patches + more_patches, elements + more_elements
    sky = np.any(np.asarray(scene.sky, float) > 0)
    budget = SKY_RAY_BUDGET_GATHERED if gathers else SKY_RAY_BUDGET
    sky_rays = min(elements * 3 * s.sky_resolution ** 2, budget) if sky else 0
    return Counts(faces=scene.face_count, pieces=len(quad), patches=patches, elements=elements,
                  emitter_patches=emitter_patches, clustered_share=share, gathers=gathers, occluded=bool(occluded),
                  near=near, sky_rays=int(sky_rays), children=children,
                  contact_pairs=pairs)


def _clusters(p, one, alone, max_patches, gridded):
    """mesh._clusters' grouping of the pieces that fit in one patch cell, without its contact lines:
    the cluster of each such piece (in the order of the pieces)."""
    small = np.flatnonzero(one)
    if not small.size:
        return np.zeros(0, int)
    C = p["corners"][small]
    quad = p["quad"][small]
    cen = np.where(quad[:, None], C.mean(axis=1), C[:, :3].mean(axis=1))
    s_patch = p["s_patch"][small]
    detail = p["part_ext"][small] < s_patch
    part = np.where(detail, -1, p["part"][small])
    direction = np.argmax(p["normal"][small] @ _BINS.T, axis=1)
    solo = np.where(alone[small], np.arange(small.size), -1)
    k = np.repeat(np.arange(small.size), 4)
    weld = np.where(np.repeat(detail, 4), -7, (p["weld"][small] + (p["mesh"][small] << 40)[:, None]).reshape(-1))
    grow, before = 1.0, None
    for _ in range(5):
        cell = np.floor(cen / (grow * s_patch[:, None])).astype(np.int64)
        bucket = _hash(part, p["material"][small], direction, *cell.T, solo)
        label = parts._components(k, _hash(bucket[k], weld), small.size)
        _, first, lab = np.unique(label, return_index=True, return_inverse=True)
        if not max_patches or len(first) + gridded <= max_patches or (before and len(first) > 0.95 * before):
            break
        before = len(first)
        grow *= 1.5
    return lab.reshape(-1)


def _occluded(scene, p, centre, scale):
    """analysis._occlusion on the pieces: can a surface hide another (not when every vertex lies on
    or in front of every face's plane and there is no sun or sky)?"""
    if scene.sun_lights or np.any(np.asarray(scene.sky, float) > 0):
        return True
    N = p["normal"]
    offset = np.einsum("ij,ij->i", p["corners"][:, 0], N)
    _, plane = np.unique(np.round(np.column_stack([N, offset]) * 1e7).astype(np.int64), axis=0, return_index=True)
    pts = np.unique(p["corners"].reshape(-1, 3).round(12), axis=0)
    lamps = [(L.position - centre) * scale for L in scene.point_lights]
    if lamps:
        pts = np.vstack([pts, np.array(lamps)])
    step = max(1, (1 << 22) // max(len(pts), 1))
    for a in range(0, len(plane), step):
        kk = plane[a:a + step]
        if np.any(pts @ N[kk].T - offset[kk][None, :] < -1e-7):
            return True
    return False


def _near(p, one, cluster, n_clusters, n_cells, m_small, s, sample=64):
    """FormFactors.mean_near_receivers on the counts: the receivers (elements, both sides) within
    near_field patch sizes in front of 64 patches spread through the patch list."""
    sides, area = p["sides"], p["area"]
    C, quad = p["corners"], p["quad"]
    cen = np.where(quad[:, None], C.mean(axis=1), C[:, :3].mean(axis=1))
    small = np.flatnonzero(one)
    # receivers: a one-cell piece's elements at its centroid, a gridded piece's spread over it
    grid = np.flatnonzero(~one)
    rng = np.random.default_rng(1)
    reps = np.minimum(n_cells[grid], 64)
    gi = np.repeat(grid, reps)
    u, v = rng.random(len(gi)), rng.random(len(gi))
    tri = ~quad[gi]
    fold = tri & (u + v > 1)
    u, v = np.where(fold, 1 - u, u), np.where(fold, 1 - v, v)
    Q = C[gi]
    bil = ((1 - u) * (1 - v))[:, None] * Q[:, 0] + (u * (1 - v))[:, None] * Q[:, 1] + (u * v)[:, None] * Q[:, 2] \
        + ((1 - u) * v)[:, None] * Q[:, 3]
    bary = Q[:, 0] + u[:, None] * (Q[:, 1] - Q[:, 0]) + v[:, None] * (Q[:, 2] - Q[:, 0])
    pts = np.concatenate([cen[small], np.where(tri[:, None], bary, bil)])
    w = np.concatenate([m_small[small] ** 2 * sides[small],
                        (n_cells[gi] * p["m"][gi] ** 2 * sides[gi]) / reps[np.repeat(np.arange(grid.size), reps)]])
    # the patch list in the mesher's order (pieces in order; a cluster at its first piece), front then back
    firsts = np.zeros(n_clusters, int) - 1
    order = np.argsort(cluster, kind="stable")
    fc = np.unique(cluster[order], return_index=True)[1]
    firsts[cluster[order][fc]] = small[order][fc]
    c_area = np.bincount(cluster, weights=area[small], minlength=n_clusters).astype(float)
    c_cen = np.stack([np.bincount(cluster, weights=area[small] * cen[small, c], minlength=n_clusters) for c in range(3)],
                     1).astype(float).reshape(-1, 3)
    c_cen /= np.maximum(c_area, 1e-300)[:, None]
    head = np.zeros(len(one), bool)
    head[firsts[firsts >= 0]] = True
    idx = np.flatnonzero(head | ~one)
    slot = np.zeros(len(one), int)
    slot[small] = cluster
    take = np.where(one[idx], 1, n_cells[idx]) * sides[idx]
    P = int(take.sum())
    if not P:
        return 0.0
    js = np.unique(np.linspace(0, P - 1, min(sample, P)).astype(int))
    ends = np.cumsum(take)
    at = np.searchsorted(ends, js, side="right")
    total = 0.0
    for j, a in zip(js, at):
        i = idx[a]
        back = sides[i] == 2 and (j - (ends[a] - take[a])) >= take[a] // 2
        n = p["normal"][i] * (-1 if back else 1)
        if one[i]:
            o, size = c_cen[slot[i]], np.sqrt(c_area[slot[i]])
        else:
            o, size = cen[i], np.sqrt(area[i] / n_cells[i])
        rel = pts - o
        near = (np.einsum("ij,ij->i", rel, rel) <= (s.near_field * size) ** 2) & (rel @ n > 1e-9)
        total += min(NEAR_MAX, float(w[near].sum()))
    return total / len(js)


# what a contact cut adds to a piece in one patch cell: pieces (their own elements) and, for about
# a third of them, a patch (a cluster split along the line); measured on the boxes standing on the
# tessellated floor of tests/core/test_plan_estimate.py
CUT_PATCHES, CUT_ELEMENTS = 0.3, 1.0


def _contact(p, one, cluster, n_clusters, n_cells, m_small, passes):
    """(the contact cuts, refine.contact_children, the patches and elements the cuts add) without
    cutting. The cuts are the pairs where a piece of one part crosses the plane of another's and
    reaches it, each adding a piece (to a gridded piece, a row of cells). The children are the
    elements of the patches along the lines: where a line crosses a gridded piece, the cells it
    crosses; on the cutter, the cells along its edge; a piece in one cell, its whole patch; each
    quartered in every pass."""
    from .grid import overlapping_boxes
    C = p["corners"]
    lo, hi = C.min(axis=1) - 1e-6, C.max(axis=1) + 1e-6
    rows, cols = overlapping_boxes(lo, hi)
    if not rows.size:
        return 0, 0, 0, 0
    N = p["normal"]
    ok = (p["part"][rows] != p["part"][cols]) & (np.abs(np.einsum("ij,ij->i", N[rows], N[cols])) < 1 - 1e-6)
    rows, cols = rows[ok], cols[ok]
    tol = 1e-7
    plane = np.einsum("ij,ij->i", C[:, 0], N)
    d_t = np.einsum("pkc,pc->pk", C[rows], N[cols]) - plane[cols][:, None]     # target's corners, cutter's plane
    d_c = np.einsum("pkc,pc->pk", C[cols], N[rows]) - plane[rows][:, None]     # cutter's corners, target's plane
    ok = (d_t.min(axis=1) < -tol) & (d_t.max(axis=1) > tol) & (d_c.min(axis=1) <= tol) & (d_c.max(axis=1) >= -tol)
    rows, cols = rows[ok], cols[ok]
    if not rows.size:
        return 0, 0, 0, 0
    # a gridded piece gains a row of cells per cut, at most its own cells (cut many times, it falls
    # into small pieces that cluster)
    t, cut = np.unique(rows, return_counts=True)
    sides, m = p["sides"][t], p["m"][t]
    row_cells = np.minimum(cut * np.ceil(np.sqrt(n_cells[t])), n_cells[t])
    more_patches = int(np.where(one[t], CUT_PATCHES * cut, row_cells) @ sides)
    more_elements = int(np.where(one[t], CUT_ELEMENTS * cut * m_small[t] ** 2, row_cells * m ** 2) @ sides)
    if passes <= 0:
        return int(rows.size), 0, more_patches, more_elements
    size = np.linalg.norm(hi - lo, axis=1)
    length = np.minimum(size[rows], size[cols])
    per_cell = np.sqrt(p["area"] / np.maximum(n_cells, 1))
    m = p["m"]
    c_elem = np.zeros(n_clusters)
    small = np.flatnonzero(one)
    np.add.at(c_elem, cluster, m_small[small] ** 2 * p["sides"][small])
    slot = np.zeros(len(one), int)
    slot[small] = cluster

    def flagged(i, cells_along):
        grid = np.minimum(n_cells[i], cells_along) * m[i] ** 2 * p["sides"][i]
        return np.where(one[i], c_elem[slot[i]], grid)

    n = flagged(rows, np.ceil(length / per_cell[rows])) + flagged(cols, np.ceil(length / per_cell[cols]))
    n = min(float(n.sum()), float((np.where(one, m_small ** 2, n_cells * m ** 2) * p["sides"]).sum()))
    return int(rows.size), int(sum(n * 4 ** k for k in range(1, passes + 1))), more_patches, more_elements

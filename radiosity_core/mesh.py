"""Substructuring (Cohen et al. 1986): input polygons -> patches that shoot and elements that receive.

Quads (convex, possibly slightly non-planar) become bilinear grids; triangles become barycentric
grids; other polygons are triangulated first. Each patch holds m x m elements, so elements nest in
patches. Two-sided faces get a second, mirrored set of patches and elements for their back.
All positions here are in the solver's normalised frame (scene centred at 0, extent 1)."""
from dataclasses import dataclass, field

import numpy as np

from . import contact, parts, polygon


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
        self.pcols = {k: [] for k in ("verts", "nv")}
        self.n_elem = 0
        self.n_patch = 0
        self.n_geom = 0
        self.geom_front = []
        self.geom_back = []
        self.pieces = []

    def add(self, ev, env, epatch_local, pv, pnv, face, material, mesh, two_sided):
        """Add one piece's elements (ev (k,4,3)) and patches (pv (q,4,3)) for the front and maybe back."""
        k, q = len(ev), len(pv)
        geom = self.n_geom + np.arange(k)
        self.n_geom += k
        ids = {}
        for side in ((1, -1) if two_sided else (1,)):
            if side == 1:
                verts, pverts = ev, pv
            else:  # mirrored: reverse the winding so the normal flips
                verts = _reverse(ev, env)
                pverts = _reverse(pv, pnv)
            base = self.n_elem
            c = self.cols
            c["verts"].append(verts); c["nv"].append(env)
            c["patch"].append(self.n_patch + epatch_local)
            c["face"].append(np.full(k, face)); c["side"].append(np.full(k, side))
            c["material"].append(np.full(k, material)); c["mesh"].append(np.full(k, mesh))
            c["geom"].append(geom)
            self.pcols["verts"].append(pverts); self.pcols["nv"].append(pnv)
            self.n_elem += k
            self.n_patch += q
            ids[side] = base + np.arange(k)
        self.geom_front.append(ids[1])
        self.geom_back.append(ids[-1] if two_sided else np.full(k, -1))
        return ids[1], ids.get(-1)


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


def _count(records, scale=1.0):
    n = 0
    for r in records:
        s = r["s_patch"] * scale
        per = 0
        for pts in r["polys"]:
            if len(pts) == 4:
                a, b = _quad_cells(pts, s)
                per += a * b
            else:
                per += sum(_tri_cells_count(pts[[0, k, k + 1]], s) ** 2 for k in range(1, len(pts) - 1))
        n += per * r["m"] ** 2 * (2 if r["two_sided"] else 1)
    return n


def _within_budget(records, max_elements, warnings):
    """Coarsen every patch by one factor if the scene would exceed max_elements elements."""
    n = _count(records)
    if n <= max_elements:
        return
    f = float(np.sqrt(n / max_elements))
    for _ in range(8):   # the counts round up per polygon: grow until the grids fit
        if _count(records, f) <= max_elements:
            break
        f *= 1.25
    for r in records:
        r["s_patch"] *= f
    warnings.append(f"{n:,} elements would exceed max_elements ({max_elements:,}): patches and elements "
                    f"made {f:.2f}x larger")


def _cell_m(patch_m, first_patch, count, m, two_sided):
    """Elements per side for the next `count` patch cells: the preset's m, or the refined count
    (front and back share geometry, so a two-sided cell takes the larger of its two sides')."""
    out = np.full(count, m)
    if patch_m is not None:
        out = np.maximum(out, patch_m[first_patch:first_patch + count])
        if two_sided:
            out = np.maximum(out, patch_m[first_patch + count:first_patch + 2 * count])
    return out


def discretise(scene, settings, centre, scale, patch_m=None):
    """Split every face of `scene` into patches and elements (normalised frame). Each loose part of
    a mesh (parts.py) is sized by its own extent; an emitting part by the scene's (its direct light
    is evaluated exactly at the receivers, so its patches only stratify the shadow rays and need not
    be fine)."""
    emissive = np.array([np.any(m.emission > 0) for m in scene.materials]) if scene.materials else np.zeros(0, bool)
    b = _Builder()
    warnings = []
    # each loose part is an object of its own (a room and the box in it are sized the same whether
    # they come as two meshes or joined into one); a small one is sized as if it were half the
    # typical part: many small objects must not each cost as many patches as a wall (the typical
    # part, not the scene, so one huge ground plane does not coarsen everything else)
    loose = [parts.loose_parts((m.vertices - centre) * scale, m.polygons) for m in scene.meshes]
    extents = [extent((m.vertices[u] - centre) * scale) for m, (_, used) in zip(scene.meshes, loose) for u in used]
    typical = float(np.median(extents)) if extents else 1.0
    skipped = 0
    face_pieces = {}
    total_area_tol = 1e-14
    records = []
    for mi, mesh in enumerate(scene.meshes):
        V = (mesh.vertices - centre) * scale
        used = np.unique(np.concatenate(mesh.polygons)) if mesh.polygons else np.zeros(0, int)
        ext = extent(V[used]) if used.size else 0.0
        face_part, part_used = loose[mi]
        part_sizes = []
        for k, u in enumerate(part_used):
            p_ext = extent(V[u])
            size_ext = max(p_ext, 0.5 * typical)
            if emissive[mesh.material[face_part == k]].all():
                size_ext = max(p_ext, extent(None))   # the normalised scene's own extent
            part_sizes.append(_sizes(settings, max(size_ext, 1e-9), scale))
        degenerate = 0
        for fi, poly in enumerate(mesh.polygons):
            s_patch, m = part_sizes[face_part[fi]]
            pts, idx = polygon.drop_repeats(V[poly], poly, 1e-12 * max(ext, 1e-9))
            if len(pts) < 3:
                degenerate += 1
                continue
            nrm = polygon.newell_normal(pts)
            area = 0.5 * np.linalg.norm(nrm)
            if area <= total_area_tol * max(ext, 1e-9) ** 2:
                degenerate += 1
                continue
            nrm = nrm / np.linalg.norm(nrm)
            if polygon.is_convex(pts, nrm):
                polys = [pts]
            else:   # concave: triangles, each convex
                polys = [pts[t] for t in polygon.triangulate(pts, nrm)]
            polys = [q for q in polys if np.linalg.norm(polygon.newell_normal(q)) > 2 * total_area_tol * ext ** 2]
            records.append(dict(face=mesh.first_face + fi, mesh=mi, part=(mi, int(face_part[fi])), material=int(mesh.material[fi]),
                                two_sided=mesh.two_sided, s_patch=s_patch, m=m, normal=nrm, polys=polys,
                                quad=len(pts) == 4))
        if degenerate:
            skipped += degenerate
            warnings.append(f"mesh {mi}: skipped {degenerate} degenerate face(s) (zero area or fewer than 3 distinct vertices)")
    _within_budget(records, settings.max_elements, warnings)
    if len(records) <= settings.contact_max_faces:
        hidden = contact.hide_coplanar(records, [emissive[r["material"]] for r in records])
        gone = {r["face"] for r in records if not r["polys"]}
        for face, top in hidden:
            what = "all of it" if face in gone else "the part beneath"
            warnings.append(f"face {face}: hidden under coplanar face {top} ({what}, left out)")
        records = [r for r in records if r["polys"]]   # wholly covered: no pieces, as a skipped face
    cuts = contact.cut_faces(records) if len(records) <= settings.contact_max_faces else 0
    if len(records) > settings.contact_max_faces:
        warnings.append(f"{len(records)} faces: more than contact_max_faces ({settings.contact_max_faces}), "
                        "contact lines are not cut (light may leak along intersections)")
    for r in records:
        gface, mi, mat, s_patch, m = r["face"], r["mesh"], r["material"], r["s_patch"], r["m"]
        two_sided = r["two_sided"]
        pieces = []
        for pts in r["polys"]:
            if len(pts) == 4:
                nu_p, nv_p = _quad_cells(pts, s_patch)
                cm = _cell_m(patch_m, b.n_patch, nu_p * nv_p, m, two_sided)
                ev, env, ep, pv, pnv, starts = _quad_grid(pts, nu_p, nv_p, cm)
                pbase = b.n_patch
                f, bk = b.add(ev, env, ep, pv, pnv, gface, mat, mi, two_sided)
                pieces.append(Piece(gface, "quad", pts, nu_p, nv_p, cm, f[starts],
                                    None if bk is None else bk[starts], pbase + np.arange(nu_p * nv_p)))
                continue
            for k in range(1, len(pts) - 1):   # convex: a fan of triangles
                T = pts[[0, k, k + 1]]
                if 0.5 * np.linalg.norm(np.cross(T[1] - T[0], T[2] - T[0])) <= total_area_tol:
                    continue
                n_p = _tri_cells_count(T, s_patch)
                cm = _cell_m(patch_m, b.n_patch, n_p * n_p, m, two_sided)
                ev, env, ep, pv, pnv, starts, lookup = _tri_grid(T, n_p, cm)
                pbase = b.n_patch
                f, bk = b.add(ev, env, ep, pv, pnv, gface, mat, mi, two_sided)
                pieces.append(Piece(gface, "tri", T, n_p, n_p, cm, f[starts],
                                    None if bk is None else bk[starts], pbase + np.arange(n_p * n_p), lookup))
        face_pieces[gface] = pieces
        b.pieces.extend(pieces)
    if b.n_elem == 0:
        return None, warnings, skipped
    disc = _finish(b, face_pieces, warnings, skipped)
    disc.contact_cuts = cuts
    disc.contact_lines = [(r["face"], a, b, n) for r in records for a, b, n in r.get("contact_lines", ())]
    return disc, warnings, skipped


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


def _finish(b, face_pieces, warnings, skipped):
    cat = {k: np.concatenate(v) for k, v in b.cols.items()}
    pverts = np.concatenate(b.pcols["verts"])
    pnv = np.concatenate(b.pcols["nv"])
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
        geom_normal=e_n[geom_front], pieces=b.pieces, face_pieces=face_pieces, warnings=warnings,
        skipped_faces=skipped)

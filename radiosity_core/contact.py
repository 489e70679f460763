"""Conforming contact lines (Baum et al. 1991): faces are cut where other objects touch or pass
through them, so that no element straddles a contact line.

A box resting on a floor cuts the floor along its sides; a wall through a floor cuts it along both
of its faces. The cut-off part under the box or inside the wall is then a region of its own that the
buried-point test marks dead, and the elements beside it see the full light: no leak under the
object, no dark or bright halo just outside it, no light bleeding through a thin wall."""
import numpy as np

from .grid import overlapping_boxes

TOL = 1e-7   # in the normalised frame (scene extent 1)
LINE_TOL = TOL


def on_segment(points, a, b):
    """Which points lie on the segment ab (a contact line), within LINE_TOL."""
    ab = b - a
    t = np.clip((points - a) @ ab / max(ab @ ab, 1e-300), 0, 1)
    return np.linalg.norm(points - (a + t[:, None] * ab), axis=1) <= LINE_TOL


def split(poly, n, p0):
    """Split a convex polygon by the plane (x - p0).n = 0 into its parts on each side."""
    d = (poly - p0) @ n
    if np.all(d >= -TOL) or np.all(d <= TOL):
        return [poly]
    parts = []
    for sign in (1, -1):
        out = []
        k = len(poly)
        for i in range(k):
            a, b = poly[i], poly[(i + 1) % k]
            da, db = sign * d[i], sign * d[(i + 1) % k]
            if da >= 0:
                out.append(a)
            if (da > 0 and db < 0) or (da < 0 and db > 0):
                out.append(a + (da / (da - db)) * (b - a))
        if len(out) >= 3 and _area(np.array(out)) > TOL ** 2:
            parts.append(np.array(out))
    return parts


def _cross(n, v):
    """n x v for one vector n and an array of vectors v (np.cross's axis handling costs more than
    the product on these small arrays)."""
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([n[1] * z - n[2] * y, n[2] * x - n[0] * z, n[0] * y - n[1] * x], axis=-1)


def _area(p):
    q = np.roll(p, -1, axis=0)
    c = np.stack([p[:, 1] * q[:, 2] - p[:, 2] * q[:, 1], p[:, 2] * q[:, 0] - p[:, 0] * q[:, 2],
                  p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]], axis=1)
    return 0.5 * np.linalg.norm(c.sum(axis=0))


def _trace(cutter, n_t, p_t):
    """The segment where a cutter polygon meets the target plane, or None."""
    d = (cutter - p_t) @ n_t
    pts = list(cutter[np.abs(d) <= TOL])
    k = len(cutter)
    for i in range(k):
        da, db = d[i], d[(i + 1) % k]
        if (da > TOL and db < -TOL) or (da < -TOL and db > TOL):
            pts.append(cutter[i] + (da / (da - db)) * (cutter[(i + 1) % k] - cutter[i]))
    if len(pts) < 2:
        return None
    pts = np.array(pts)
    axis = pts[-1] - pts[0] if np.linalg.norm(pts[-1] - pts[0]) > 0 else pts[1] - pts[0]
    t = (pts - pts[0]) @ axis
    return pts[np.argmin(t)], pts[np.argmax(t)]


def _segment_meets(poly, n, a, b):
    """Does segment ab (in the polygon's plane) pass through the interior of convex poly?"""
    return bool(_meets(_edges([poly], n), a, b)[0])


def _edges(polys, n):
    """What _meets needs of convex polygons in one plane: their vertices padded to one count by
    repeating the last (an edge of length zero constrains nothing), inward edge normals
    (counter-clockwise) and their tolerances."""
    k = max(len(p) for p in polys)
    P = np.stack([p if len(p) == k else np.vstack([p, np.repeat(p[-1:], k - len(p), axis=0)]) for p in polys])
    m = _cross(n, np.roll(P, -1, axis=1) - P)
    return P, m, TOL * np.sqrt(np.einsum("pkj,pkj->pk", m, m))


def _meets(edges, a, b):
    """Liang-Barsky of segment ab against each polygon of _edges(...), all at once."""
    P, m, tol = edges
    fa, fb = np.einsum("pkj,pkj->pk", a - P, m), np.einsum("pkj,pkj->pk", b - P, m)
    out_a, out_b = fa < tol, fb < tol
    t = (tol - fa) / np.where(out_a != out_b, fb - fa, 1.0)
    lo = np.max(np.where(out_a & ~out_b, t, 0.0), axis=1, initial=0.0)
    hi = np.min(np.where(out_b & ~out_a, t, 1.0), axis=1, initial=1.0)
    return ~np.any(out_a & out_b, axis=1) & (hi - lo > 1e-9)


def _inside(point, poly, n):
    """Is a point (in the polygon's plane) strictly inside convex poly?"""
    m = np.cross(n, np.roll(poly, -1, axis=0) - poly)
    return bool(np.all(np.einsum("ij,ij->i", point - poly, m) > TOL * np.linalg.norm(m, axis=1)))


def _objects(faces):
    """An object number per face: its loose part (or its mesh)."""
    ids = {}
    return np.array([ids.setdefault(f.get("part", f["mesh"]), len(ids)) for f in faces])


def hide_coplanar(faces, emits):
    """Coplanar overlap (a lamp drawn on the ceiling, a decal lying on a wall): where a face of
    another object lies in the same plane, facing the same way, the covered part of the face below
    is cut out and dropped, so the two never z-fight in the ray caster and the hidden part neither
    receives nor reflects (the scene is then the one with a hole cut for the lamp). Which face is on
    top: an emitter over a non-emitter, else the smaller over the larger (equal faces are left as
    they are). emits: per face. Returns the faces changed, as (face, covering face) pairs."""
    if len(faces) < 2:
        return []
    area = np.array([sum(_area(p) for p in f["polys"]) for f in faces])
    lo = np.array([np.min(np.vstack(f["polys"]), axis=0) for f in faces]) - 1e-6
    hi = np.array([np.max(np.vstack(f["polys"]), axis=0) for f in faces]) + 1e-6
    obj = _objects(faces)
    nrm = np.array([f["normal"] for f in faces])
    p0 = np.array([f["polys"][0][0] for f in faces])
    emits = np.asarray(emits, bool)
    hidden = []
    rows, cols = overlapping_boxes(lo, hi)
    if rows.size:
        ok = obj[rows] != obj[cols]
        ok &= np.einsum("ij,ij->i", nrm[rows], nrm[cols]) > 1 - 1e-6          # same plane orientation
        ok &= np.abs(np.einsum("ij,ij->i", p0[cols], nrm[rows]) - np.einsum("ij,ij->i", p0[rows], nrm[rows])) <= TOL
        ok &= (emits[cols] & ~emits[rows]) | ((emits[cols] == emits[rows]) & (area[cols] < area[rows] * (1 - 1e-9)))
        rows, cols = rows[ok], cols[ok]
    for ti, ci in zip(rows, cols):
        t, c = faces[ti], faces[ci]
        n = t["normal"]
        changed = False
        for cpoly in c["polys"]:
            # cut along each edge of the covering polygon, longest first (an order of their
            # geometry, not of the vertex list, and one that turns with the scene), then drop
            # the pieces inside it
            k = len(cpoly)
            length = np.round(np.linalg.norm(np.roll(cpoly, -1, axis=0) - cpoly, axis=1) * 1e9)
            for i in np.lexsort((np.arange(k), -length)):
                a, b = cpoly[i], cpoly[(i + 1) % k]
                m = np.cross(n, b - a)
                m = m / max(np.linalg.norm(m), 1e-300)
                new = []
                for poly in t["polys"]:
                    new.extend(split(poly, m, a) if _segment_meets(poly, n, a, b) else [poly])
                t["polys"] = new
            keep = [p for p in t["polys"] if not _inside(p.mean(axis=0), cpoly, n)]
            changed |= len(keep) < len(t["polys"])
            t["polys"] = keep
        if changed:
            hidden.append((t["face"], c["face"]))
    return hidden


def _straddle(faces, rows, cols, nrm, plane):
    """The pairs (target, cutter) where the cutter's vertices are not all strictly on one side of
    the target's plane and the target's not all strictly on one side of the cutter's."""
    verts = [np.vstack(f["polys"]) for f in faces]
    count = np.array([len(v) for v in verts])
    allv = np.vstack(verts)
    start = np.cumsum(count) - count

    def one_side(a, b):
        # per pair: do all vertices of faces b lie strictly on one side of the planes of faces a?
        n = count[b]
        pair = np.repeat(np.arange(len(a)), n)
        v = allv[np.repeat(start[b], n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))]
        dist = np.einsum("ij,ij->i", v, nrm[a][pair]) - plane[a][pair]
        above = np.zeros(len(a), bool)
        below = np.zeros(len(a), bool)
        np.logical_or.at(above, pair, dist >= -TOL)
        np.logical_or.at(below, pair, dist <= TOL)
        return ~(above & below)

    keep = np.ones(len(rows), bool)
    for s in range(0, len(rows), 1 << 20):
        sl = slice(s, s + (1 << 20))
        keep[sl] = ~one_side(rows[sl], cols[sl]) & ~one_side(cols[sl], rows[sl])
    return rows[keep], cols[keep]


def cut_faces(faces):
    """faces: list of dicts with 'polys' (convex (k,3) arrays), 'normal', 'mesh'. Cuts each face's
    polygons along the traces of faces of other meshes that touch or cross it, and lists each trace
    that crosses the face's interior in its 'contact_lines' as (a, b, cutter normal): smooth
    interpolation must not carry light across them (a zero-thickness wall buries nothing, so only
    the line keeps its two sides apart). Returns the number of cuts made."""
    if len(faces) < 2:
        return 0
    lo = np.array([np.min(np.vstack(f["polys"]), axis=0) for f in faces]) - 1e-6
    hi = np.array([np.max(np.vstack(f["polys"]), axis=0) for f in faces]) + 1e-6
    mesh = _objects(faces)   # cutters are other objects: other meshes, or other loose parts of one
    nrm = np.array([f["normal"] for f in faces])
    cuts = 0
    original = [list(f["polys"]) for f in faces]
    for f in faces:
        f["contact_lines"] = []
    rows, cols = overlapping_boxes(lo, hi)
    if rows.size:
        ok = (mesh[rows] != mesh[cols]) & (np.abs(np.einsum("ij,ij->i", nrm[rows], nrm[cols])) < 1 - 1e-6)
        rows, cols = rows[ok], cols[ok]
    if rows.size:
        # a cutter can trace a line through a face only if it reaches the face's plane, and the face
        # reaches the cutter's: both tested at once on every pair's vertices (bounded per face)
        plane = np.array([f["normal"] @ f["polys"][0][0] for f in faces])
        rows, cols = _straddle(faces, rows, cols, nrm, plane)
    if rows.size:
        # cutters in an order of their own geometry, not of their index: the pieces of a face
        # must not depend on the order in which faces were added
        mean = np.array([np.vstack(f["polys"]).mean(axis=0) for f in faces])
        key = np.round(mean[cols] * 1e9)
        order = np.lexsort((key[:, 2], key[:, 1], key[:, 0], rows))
        rows, cols = rows[order], cols[order]
    first_edges, piece_edges = {}, {}   # per target: of its polygons as they came, of its pieces now
    for ti, ci in zip(rows, cols):
        t, c = faces[ti], faces[ci]
        n_t, p_t = t["normal"], t["polys"][0][0]
        n_c = c["normal"]
        # the cutter's polygons as they came: its pieces (cut where it was a target) lie in its
        # plane and trace the same line in pieces
        for cpoly in original[ci]:
            seg = _trace(cpoly, n_t, p_t)
            if seg is None:
                continue
            # on the face's own interior (not on its border), even where an earlier cut already
            # runs along it
            if ti not in first_edges:
                first_edges[ti] = _edges(original[ti], n_t)
            if not _meets(first_edges[ti], *seg).any():
                continue   # nor then any piece of it
            t["contact_lines"].append((seg[0], seg[1], n_c))
            if ti not in piece_edges:
                piece_edges[ti] = _edges(t["polys"], n_t)
            meets = _meets(piece_edges[ti], *seg)
            if not meets.any():
                continue
            new = []
            for poly, hit in zip(t["polys"], meets):
                if hit:
                    parts = split(poly, n_c, cpoly[0])
                    cuts += len(parts) - 1
                    new.extend(parts)
                else:
                    new.append(poly)
            t["polys"] = new
            del piece_edges[ti]
    return cuts

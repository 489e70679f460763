"""Conforming contact lines (Baum et al. 1991): faces are cut where other objects touch or pass
through them, so that no element straddles a contact line.

A box resting on a floor cuts the floor along its sides; a wall through a floor cuts it along both
of its faces. The cut-off part under the box or inside the wall is then a region of its own that the
buried-point test marks dead, and the elements beside it see the full light: no leak under the
object, no dark or bright halo just outside it, no light bleeding through a thin wall."""
import numpy as np

from .grid import overlapping_boxes

TOL = 1e-7   # in the normalised frame (scene extent 1)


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


def _area(p):
    return 0.5 * np.linalg.norm(np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0))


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
    lo, hi = 0.0, 1.0
    k = len(poly)
    for i in range(k):
        e0, e1 = poly[i], poly[(i + 1) % k]
        m = np.cross(n, e1 - e0)                 # inward for a counter-clockwise polygon
        fa, fb = (a - e0) @ m, (b - e0) @ m
        scale = np.linalg.norm(m)
        if fa < TOL * scale and fb < TOL * scale:
            return False
        if fa < TOL * scale:
            lo = max(lo, (TOL * scale - fa) / (fb - fa))
        elif fb < TOL * scale:
            hi = min(hi, (TOL * scale - fa) / (fb - fa))
    return hi - lo > 1e-9


def _inside(point, poly, n):
    """Is a point (in the polygon's plane) strictly inside convex poly?"""
    k = len(poly)
    for i in range(k):
        e0, e1 = poly[i], poly[(i + 1) % k]
        m = np.cross(n, e1 - e0)
        if (point - e0) @ m <= TOL * np.linalg.norm(m):
            return False
    return True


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
        # cutters in an order of their own geometry, not of their index: the pieces of a face
        # must not depend on the order in which faces were added
        mean = np.array([np.vstack(f["polys"]).mean(axis=0) for f in faces])
        key = np.round(mean[cols] * 1e9)
        order = np.lexsort((key[:, 2], key[:, 1], key[:, 0], rows))
        rows, cols = rows[order], cols[order]
    for ti, ci in zip(rows, cols):
        t, c = faces[ti], faces[ci]
        n_t, p_t = t["normal"], t["polys"][0][0]
        n_c, p_c = c["normal"], c["polys"][0][0]
        for cpoly in c["polys"]:
            seg = _trace(cpoly, n_t, p_t)
            if seg is None:
                continue
            # on the face's own interior (not on its border), even where an earlier cut already
            # runs along it
            if any(_segment_meets(poly, n_t, *seg) for poly in original[ti]):
                t["contact_lines"].append((seg[0], seg[1], n_c))
            new = []
            for poly in t["polys"]:
                if _segment_meets(poly, n_t, *seg):
                    parts = split(poly, n_c, cpoly[0])
                    cuts += len(parts) - 1
                    new.extend(parts)
                else:
                    new.append(poly)
            t["polys"] = new
    return cuts

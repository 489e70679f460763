"""Final gather: the indirect light at an output point (a corner, a texel) gathered along a fixed
set of directions from the radiances of the elements it sees, instead of interpolated between
elements.

Where patches are clusters of small faces (a tessellated or detailed scene), shot light reaches an
element as the few hemi-cube pixels of each shooter that fell on it: right on average over many
elements, but each element's own value carries its own count (on the real scene single elements
read 2x too bright or dark), and interpolation puts that error on every point near the element.
A gather averages the values of everything the point sees, which are right on average, and it
sees from the point itself: the wall beside it, the opening above it (Reichert 1992, Lischinski
et al. 1993: the final gather of two-pass radiosity). Each hit reads the seen element's radiance
interpolated at the hit (CornerValues), so the gathered light moves smoothly with the point except
where a ray crosses a silhouette. A ray that passes a window pane goes on, weighted by the pane's
transmittance; an escaping ray sees the sky."""
import numpy as np

from . import lights

# the directions turned about the normal by this angle: no ray runs along a frame axis, where two
# faces' element grids meet without shared vertices
TURN = 0.3819660112501051
BATCH_RAYS = 2_000_000
# receivers at one point share its gather when their normals lie within this of the point's normal:
# what their hemispheres see beyond the point's horizon (a sliver of cosine weight near their own
# horizon, under 2 % at this angle) is taken as the rest of their hemisphere sees
SHARE_ANGLE = np.radians(12.0)


def _directions(resolution):
    """About 2 R^2 directions over the hemisphere about +z (R = resolution) and their cosine-weighted
    shares (summing to 1): rings of equal elevation steps (1.25 R of them), each with azimuths in
    proportion to its share, so that every ray carries about the same weight. A hemi-cube's 3 R^2
    pixels carry unequal weights (those near its horizon little), worth about 2 R^2 equal ones;
    equal elevation steps keep the grazing directions resolved, where an equal-area grid on the disc
    (a concentric map) puts 4/k of the weight at one elevation and reads a floor's edge as floor."""
    n_r = max(2, int(round(1.25 * resolution)))
    edges = np.sin(np.linspace(0.0, np.pi / 2, n_r + 1)) ** 2     # sin^2 of the rings' edges
    share = np.diff(edges)
    n = np.maximum(1, np.round(2 * resolution ** 2 * share).astype(int))
    d, w = [], []
    for i in range(n_r):
        sin_t = np.sqrt((edges[i] + edges[i + 1]) / 2)              # the ring's cosine-weighted middle
        # alternate rings offset by half an azimuth step
        phi = 2 * np.pi * (np.arange(n[i]) + 0.5 * (i % 2)) / n[i] + TURN
        d.append(np.stack([sin_t * np.cos(phi), sin_t * np.sin(phi), np.full(n[i], np.sqrt(1 - sin_t ** 2))], axis=1))
        w.append(np.full(n[i], share[i] / n[i]))
    return np.concatenate(d), np.concatenate(w)


def _frames(N):
    """Tangents (t1, t2) about each unit normal, from a world axis: coplanar points share a frame, so
    neighbouring texels see along the same directions."""
    a = np.where(np.abs(N[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = np.cross(N, a)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(N, t1)


def incident_radiance(model, seen, points, normals, offsets, resolution, receivers=None):
    """Cosine-weighted mean radiance (N,3) arriving at each point from the elements it sees (`seen`:
    a SeenRadiance) and from the sky where a ray escapes: the point's irradiance over pi, without
    what the caller evaluates exactly (lamps, sun, exact emitters).

    receivers: (point index (M,), unit normals (M,3)) for receivers at those points that face
    their own way, each within SHARE_ANGLE of its point's normal (the corners of a faceted surface
    around one vertex). The point's rays are cast once and each receiver weighs them by its own
    cosine (what lies below its own horizon counts nothing); returns (M,3) for the receivers."""
    d, w = _directions(resolution)
    K = len(d)
    # each ray's solid angle (its cosine-weighted share over its cosine about the point's normal)
    omega = w / d[:, 2]
    disc, caster = model.disc, model.caster
    out = np.zeros((len(points) if receivers is None else len(receivers[0]), 3))
    if receivers is not None:
        at, rn = receivers
        order = np.argsort(at, kind="stable")
        bounds = np.searchsorted(at[order], np.arange(0, len(points) + 1))
    step = max(1, BATCH_RAYS // K)
    for s in range(0, len(points), step):
        P = points[s:s + step] + offsets[s:s + step]
        N = normals[s:s + step]
        t1, t2 = _frames(N)
        dirs = (d[None, :, 0:1] * t1[:, None] + d[None, :, 1:2] * t2[:, None] + d[None, :, 2:3] * N[:, None]).reshape(-1, 3)
        o = np.repeat(P, K, axis=0)
        tri, dist = caster.intersect(o, dirs)
        L = _seen_at(disc, seen, tri, o + dist[:, None] * dirs, dirs)
        later, escape = caster.follow(o, dirs, tri, dist)
        ray, t_later, through = later
        if len(ray):   # what lies behind the panes a ray passed, dimmed by them
            h = _on_plane(caster.tri_verts[t_later], o[ray], dirs[ray])
            np.add.at(L, ray, through * _seen_at(disc, seen, t_later, h, dirs[ray]))
        L += escape * model.sky[None, :]
        L = L.reshape(len(P), K, 3)
        if receivers is None:
            out[s:s + step] = np.einsum("nkc,k->nc", L, w)
            continue
        r = order[bounds[s]:bounds[min(s + step, len(points))]]
        local = at[r] - s
        # each receiver's normal in its point's frame; its cosine-weighted share of each ray
        n_loc = np.stack([np.einsum("ij,ij->i", rn[r], t1[local]), np.einsum("ij,ij->i", rn[r], t2[local]),
                          np.einsum("ij,ij->i", rn[r], N[local])], axis=1)
        W = np.maximum(n_loc @ d.T, 0.0) * omega[None, :]
        W /= np.maximum(W.sum(axis=1, keepdims=True), 1e-300)
        out[r] = np.einsum("rk,rkc->rc", W, L[local])
    return out


class SeenRadiance:
    """What a gathering ray reads where it hits: the radiance the element there shows, interpolated
    from its corner values (CornerValues.cv, (E,4,3)) at the hit. The hit's place in its element
    comes from an affine map per element, set up once (exact on the triangles and the
    parallelograms of the element grids; on another quad a close blend that still sums to one),
    instead of an inverse bilinear solve per ray.

    lamps: the model, where the light of point, spot and sun lights is left out of the corner values
    and evaluated at each hit instead (a shadow ray per light): an element's one sample of a sharp
    shadow, interpolated across elements metres wide, misplaces the sunlit ground a gather sees
    (measured: docs/scale.md)."""

    def __init__(self, disc, corner_values, lamps=None):
        Q = disc.e_verts
        quad = disc.e_nv == 4
        a = Q[:, 1] - Q[:, 0]
        b = np.where(quad[:, None], Q[:, 3] - Q[:, 0], Q[:, 2] - Q[:, 0])
        aa, ab, bb = (a * a).sum(1), (a * b).sum(1), (b * b).sum(1)
        det = aa * bb - ab * ab
        det = np.where(np.abs(det) > 1e-300, det, 1e-300)[:, None]
        # the dual basis of (a, b) in the element's plane: (u, v) = (du . r, dv . r), and its offset
        # (du . origin, dv . origin), so a hit's (u, v) is one dot product each
        self.du = (bb[:, None] * a - ab[:, None] * b) / det
        self.dv = (aa[:, None] * b - ab[:, None] * a) / det
        self.u0 = np.einsum("ij,ij->i", self.du, Q[:, 0])
        self.v0 = np.einsum("ij,ij->i", self.dv, Q[:, 0])
        self.triangle = ~quad
        cv = corner_values
        # grey scenes carry one band (the three are equal): a third of the lookups
        if cv.shape[2] == 3 and np.array_equal(cv[..., 0], cv[..., 1]) and np.array_equal(cv[..., 0], cv[..., 2]):
            cv = cv[..., :1]
        # the corner values as a bilinear form in (u, v): c0 + u c_u + v c_v + u v c_uv (c_uv = 0
        # on a triangle, whose third corner is c0 + c_v)
        c0, c1, c2, c3 = cv[:, 0], cv[:, 1], cv[:, 2], cv[:, 3]
        tri = self.triangle[:, None]
        self.coef = np.stack([c0, c1 - c0, np.where(tri, c2, c3) - c0, np.where(tri, 0.0, c0 - c1 + c2 - c3)], axis=1)
        self.lamps = lamps
        # what a hit on each ray-casting triangle reads: the element on the side the ray comes from
        g = disc.tri_geom
        self.tri_normal = disc.geom_normal[g]
        self.tri_front = disc.geom_front[g]
        self.tri_back = disc.geom_back[g]

    def at(self, e, hits):
        """The radiance (n, bands) of elements e at points `hits` on them (bands 1 on a grey scene)."""
        u = np.clip(np.einsum("ij,ij->i", hits, self.du[e]) - self.u0[e], 0.0, 1.0)
        v = np.clip(np.einsum("ij,ij->i", hits, self.dv[e]) - self.v0[e], 0.0, 1.0)
        # a triangle's barycentrics (1 - u - v, u, v) kept inside it
        over = self.triangle[e] & (u + v > 1)
        if over.any():
            s = u[over] + v[over]
            u[over] /= s
            v[over] /= s
        c = self.coef[e]
        return c[:, 0] + u[:, None] * c[:, 1] + v[:, None] * c[:, 2] + (u * v)[:, None] * c[:, 3]


def _seen_at(disc, seen, tri, hits, dirs):
    """The radiance (n,3) each ray sees at its hit point (0 for a miss or a black back)."""
    t = np.maximum(tri, 0)
    front = np.einsum("ij,ij->i", dirs, seen.tri_normal[t]) < 0
    e = np.where(front, seen.tri_front[t], seen.tri_back[t])
    ok = np.flatnonzero((tri >= 0) & (e >= 0))
    out = np.zeros((len(tri), 3))
    if ok.size:
        eo, h = e[ok], hits[ok]
        out[ok] = seen.at(eo, h)
        if seen.lamps is not None:
            m = seen.lamps
            n = disc.e_normal[eo]
            out[ok] += m.rho[eo] * lights.lamp_irradiance(m, h, n, m.eps[eo, None] * n) / np.pi
    return out


def _on_plane(T, o, d):
    """Where rays o + t d meet the planes of triangles T (n,3,3)."""
    n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    dn = np.einsum("ij,ij->i", d, n)
    t = np.einsum("ij,ij->i", T[:, 0] - o, n) / np.where(np.abs(dn) > 1e-300, dn, 1e-300)
    return o + t[:, None] * d

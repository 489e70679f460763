"""Albedo where textures land: a material's diffuse reflectance as a small expression of image
textures, evaluated at points of a mesh's UV maps.

The expression is what the extraction understands of a node tree: constant colours, Image Texture
nodes (flat projection, on a UV map, optionally through a Mapping node; closest or linear
interpolation; repeat, extend, clip or mirror), Mix nodes (Mix, Multiply, Add, Subtract, Screen,
Darken, Lighten, Difference) and the linear weights of shaders (a Principled BSDF's share of base
colour, Mix and Add Shader). Each face's reflectance is the expression averaged over the face (a
lattice of points in proportion to the texels it covers); `Albedo.at` gives it at any point of a
face (per texel, per corner) for the outputs that want the texture itself.

The outputs (the colour attribute's corners, the radiance lightmap's texels) show the texture the
same way, through `at_points` and `shade`: a diffuse surface's outgoing radiance is its albedo
where the point lies x the irradiance there / pi, plus what it emits; `TexturedRadiance` is a core
Result whose radiance does that on textured chunks.
"""
import numpy as np

MAX_SAMPLES_PER_SIDE = 8      # a face covering many texels is averaged on up to 8 x 8 sub-triangles
RENDER_UV = None              # the UV map an Image Texture reads when nothing says which
INTO_FACE = 1e-3              # barycentric weight toward the centre at which a point reads its face's texture


def srgb_to_linear(c):
    c = np.asarray(c, float)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


class Const:
    def __init__(self, rgb):
        self.rgb = np.asarray(rgb, float)[:3]

    def mean(self):
        return self.rgb

    def at(self, uvs, n):
        return np.broadcast_to(self.rgb, (n, 3))

    def images(self):
        return []


class Image:
    """An Image Texture node's colour at UV points (linear, as Cycles shades with it)."""

    def __init__(self, pixels, uv_map, interpolation="Linear", extension="REPEAT", mapping=None, name=""):
        self.name = name
        self.pixels = pixels          # (H, W, 3) linear
        self.uv_map = uv_map          # a UV map's name, or RENDER_UV
        self.interpolation = interpolation
        self.extension = extension
        self.mapping = mapping        # (3,3) affine matrix on (u, v, 1), or None
        self._mean = pixels.reshape(-1, 3).mean(axis=0)

    def mean(self):
        return self._mean

    def images(self):
        return [self]

    def at(self, uvs, n):
        uv = uvs[self.uv_map]
        if self.mapping is not None:
            uv = uv @ self.mapping[:2, :2].T + self.mapping[:2, 2]
        h, w = self.pixels.shape[:2]
        outside = np.zeros(len(uv), bool)
        if self.extension == "CLIP":
            outside = np.any((uv < 0) | (uv > 1), axis=1)
        if self.interpolation == "Closest":
            x = self._wrap(np.floor(uv[:, 0] * w).astype(np.int64), w)
            y = self._wrap(np.floor(uv[:, 1] * h).astype(np.int64), h)
            out = self.pixels[y, x]
        else:                          # Linear, Cubic, Smart: bilinear between texel centres
            fx, fy = uv[:, 0] * w - 0.5, uv[:, 1] * h - 0.5
            x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
            tx, ty = (fx - x0)[:, None], (fy - y0)[:, None]
            xa, xb = self._wrap(x0, w), self._wrap(x0 + 1, w)
            ya, yb = self._wrap(y0, h), self._wrap(y0 + 1, h)
            p = self.pixels
            out = ((1 - ty) * ((1 - tx) * p[ya, xa] + tx * p[ya, xb]) + ty * ((1 - tx) * p[yb, xa] + tx * p[yb, xb]))
        return np.where(outside[:, None], 0.0, out)

    def _wrap(self, i, n):
        if self.extension == "REPEAT":
            return np.mod(i, n)
        if self.extension == "MIRROR":
            period = np.mod(i, 2 * n)
            return np.where(period < n, period, 2 * n - 1 - period)
        return np.clip(i, 0, n - 1)    # EXTEND, CLIP (outside is black, masked by the caller)


class Mix:
    """A Mix (colour) node: blend(a, b) weighted by the factor."""
    BLENDS = {
        "MIX": lambda a, b: b,
        "MULTIPLY": lambda a, b: a * b,
        "ADD": lambda a, b: a + b,
        "SUBTRACT": lambda a, b: a - b,
        "SCREEN": lambda a, b: 1 - (1 - a) * (1 - b),
        "DARKEN": np.minimum,
        "LIGHTEN": np.maximum,
        "DIFFERENCE": lambda a, b: np.abs(a - b),
    }

    def __init__(self, blend, factor, a, b, clamp=False):
        self.blend, self.factor, self.a, self.b, self.clamp = blend, float(factor), a, b, clamp

    def _combine(self, a, b):
        f = min(max(self.factor, 0.0), 1.0)
        out = (1 - f) * a + f * self.BLENDS[self.blend](a, b)
        return np.clip(out, 0.0, 1.0) if self.clamp else out

    def mean(self):
        return self._combine(self.a.mean(), self.b.mean())

    def at(self, uvs, n):
        return self._combine(self.a.at(uvs, n), self.b.at(uvs, n))

    def images(self):
        return self.a.images() + self.b.images()


class Linear:
    """sum of weight (3,) x term: the shaders' linear mixing of their colours."""

    def __init__(self, terms):
        self.terms = terms            # [(weight (3,), expression)]

    def mean(self):
        return sum((w * e.mean() for w, e in self.terms), np.zeros(3))

    def at(self, uvs, n):
        return sum((w * e.at(uvs, n) for w, e in self.terms), np.zeros((n, 3)))

    def images(self):
        return [im for _w, e in self.terms for im in e.images()]


def is_expression(e):
    return isinstance(e, (Const, Image, Mix, Linear))


def textured(e):
    """Does `e` (an expression, or a constant colour of any sequence type) read an image?"""
    return is_expression(e) and bool(e.images())


def scaled(e, k):
    """k x e, for a constant colour or an expression."""
    k = np.broadcast_to(np.asarray(k, float), (3,)).copy()
    if not is_expression(e):
        return k * np.asarray(e, float)
    return Linear([(k, e)])


def summed(a, b):
    if not is_expression(a) and not is_expression(b):
        return np.asarray(a, float) + np.asarray(b, float)
    return Linear([(np.ones(3), e if is_expression(e) else Const(e)) for e in (a, b)])


def mean(e):
    """The expression's colour averaged over its images (a constant stays itself)."""
    return e.mean() if is_expression(e) else np.asarray(e, float)


def uv_maps_of(e):
    return {im.uv_map for im in e.images()}


def lattice(k):
    """Barycentric centroids of the k x k sub-triangles of a triangle: (k*k, 3), uniform in area."""
    pts = []
    for i in range(k):
        for j in range(k - i):
            pts.append(((i + 1 / 3) / k, (j + 1 / 3) / k))
            if i + j < k - 1:
                pts.append(((i + 2 / 3) / k, (j + 2 / 3) / k))
    ab = np.array(pts)
    return np.column_stack([1 - ab.sum(axis=1), ab])


class Albedo:
    """Reflectance of one chunk's textured triangles: a function of where on a face.

    tri_uv: {uv map: (T,3,2)} the UVs of each kept triangle's corners; exprs: {core material:
    expression}; tri_material: (T,); finish: (material, (N,3)) -> (N,3), the material's clamps."""

    def __init__(self, tri_uv, exprs, tri_material, finish):
        self.tri_uv, self.exprs, self.tri_material, self.finish = tri_uv, exprs, tri_material, finish

    def at(self, tri, bary):
        """Reflectance at barycentric points `bary` (N,3) of triangles `tri` (N,), indices into the
        chunk's kept triangles (Chunk.tris); NaN rows where a triangle's material has no texture
        (it reflects its material's constant there)."""
        tri, bary = np.asarray(tri, np.int64), np.asarray(bary, float)
        out = np.full((len(tri), 3), np.nan)
        mats = self.tri_material[tri]
        for m, e in self.exprs.items():
            sel = np.flatnonzero(mats == m)
            if len(sel):
                uvs = {name: np.einsum("nk,nkd->nd", bary[sel], self.tri_uv[name][tri[sel]]) for name in uv_maps_of(e)}
                out[sel] = self.finish(m, e.at(uvs, len(sel)))
        return out

    def face_average(self):
        """(T,3): each triangle's reflectance averaged over its area, NaN for untextured ones.
        Small faces (a texel or less) take their centroid; larger ones a lattice of sub-triangles."""
        T = len(self.tri_material)
        out = np.full((T, 3), np.nan)
        for m, e in self.exprs.items():
            sel = np.flatnonzero(self.tri_material == m)
            if not len(sel):
                continue
            texels = np.zeros(len(sel))
            for im in e.images():
                uv = self.tri_uv[im.uv_map][sel]
                if im.mapping is not None:
                    uv = uv @ im.mapping[:2, :2].T + im.mapping[:2, 2]
                d1, d2 = uv[:, 1] - uv[:, 0], uv[:, 2] - uv[:, 0]
                h, w = im.pixels.shape[:2]
                texels = np.maximum(texels, 0.5 * np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) * w * h)
            k = np.clip(np.ceil(np.sqrt(texels)), 1, MAX_SAMPLES_PER_SIDE).astype(np.int64)
            for kk in np.unique(k):
                rows = sel[k == kk]
                lat = lattice(int(kk))
                S = len(lat)
                tri = np.repeat(rows, S)
                bary = np.tile(lat, (len(rows), 1))
                out[rows] = self.at(tri, bary).reshape(len(rows), S, 3).mean(axis=1)
        return out


# -- the outputs: radiance that shows the texture ---------------------------------------------------
def barycentric(chunk, points, tri):
    """Where points read the texture: barycentric coordinates (N,3) of `points` in an extract.Chunk's
    kept triangles `tri` (N,). A corner of its own triangle is its vertex; other points (a texel's
    sample, a base corner projected onto an evaluated surface, a corner lent a neighbour's
    triangle) are projected into the triangle."""
    corners = chunk.world[chunk.tris[tri]]                        # (N,3,3)
    a, e1, e2 = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    d = points - a
    d11, d12, d22 = (e1 * e1).sum(1), (e1 * e2).sum(1), (e2 * e2).sum(1)
    d1, d2 = (d * e1).sum(1), (d * e2).sum(1)
    den = d11 * d22 - d12 * d12
    den = np.where(np.abs(den) > 1e-300, den, 1.0)
    v, w = (d22 * d1 - d12 * d2) / den, (d11 * d2 - d12 * d1) / den
    bary = np.clip(np.column_stack([1 - v - w, v, w]), 0.0, None)
    bary /= np.maximum(bary.sum(1, keepdims=True), 1e-300)
    # the exact vertex where the point is one of the triangle's own corners (no rounding at texel edges)
    hit = np.all(np.isclose(corners, points[:, None, :], rtol=0.0, atol=1e-9), axis=2)
    own = hit.any(1)
    bary[own] = np.eye(3)[np.argmax(hit[own], axis=1)]
    # a hair into the triangle: a corner on a texel edge (a face edge along it, the image's border)
    # shows the texel of its own face, not the one across the edge or the wrapped-around one
    return (1.0 - INTO_FACE) * bary + INTO_FACE / 3.0


def at_points(chunk, points, faces):
    """The texture's albedo at `points` (N,3) lying on core `faces` (N,) of a textured chunk
    (chunk.albedo set): (mask (N,) where a textured material lies, albedo (K,3) there)."""
    tri = np.asarray(faces, np.int64) - chunk.faces.start
    rho = chunk.albedo.at(tri, barycentric(chunk, np.asarray(points, np.float64), tri))
    mask = ~np.isnan(rho[:, 0])
    return mask, rho[mask]


def shade(rho, irradiance, visible, emission):
    """Outgoing radiance (K,3) of diffuse points of albedo `rho` (K,3) receiving `irradiance` (K,3):
    rho x E / pi, plus `emission` (K,3) where the point is `visible` (not buried)."""
    E = np.nan_to_num(np.asarray(irradiance, np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    return rho * E / np.pi + np.where(np.asarray(visible, bool)[:, None], emission, 0.0)


class TexturedRadiance:
    """A core Result whose 'radiance' shows the textures of `chunks` (extract.Chunk with albedo):
    on their textured faces evaluate() gives shade(albedo at the point, irradiance, ...), elsewhere
    and for the other quantities exactly the Result's own values. face_emission (F,3): each core
    face's emitted radiance (Extraction.face_emission). Everything else is the Result's."""

    def __init__(self, result, chunks, face_emission):
        self._result = result
        self._emission = np.asarray(face_emission, np.float64)
        self._chunks = [c for c in chunks if c.albedo is not None]
        self._chunk_of = np.full(len(self._emission), -1, np.int64)   # core face -> index into _chunks
        for k, c in enumerate(self._chunks):
            self._chunk_of[c.faces.start:c.faces.stop] = k

    def __getattr__(self, name):
        return getattr(self._result, name)

    def radiance_at(self, points, faces, side=+1):
        return self.evaluate(points, faces, side, "radiance")[0]

    def evaluate(self, points, faces, side=+1, quantity="radiance", shadow_samples=None, gather=True):
        result = self._result
        pts = np.asarray(points, np.float64).reshape(-1, 3)
        faces = np.asarray(faces, np.int64).reshape(-1)
        if quantity != "radiance" or len(faces) != len(pts) or not len(pts) \
                or faces.min() < 0 or faces.max() >= len(self._chunk_of):
            return result.evaluate(points, faces, side, quantity, shadow_samples, gather)   # (its errors too)
        owner = self._chunk_of[faces]
        textured = np.zeros(len(pts), bool)
        rho = np.zeros((len(pts), 3))
        for k in np.unique(owner[owner >= 0]):
            sel = np.flatnonzero(owner == k)
            mask, r = at_points(self._chunks[k], pts[sel], faces[sel])
            textured[sel[mask]] = True
            rho[sel[mask]] = r
        if not textured.any():
            return result.evaluate(pts, faces, side, quantity, shadow_samples, gather)
        # (a point's value does not depend on the others evaluated with it: untextured points get
        # exactly what the Result alone gives them)
        out, visible = np.zeros((len(pts), 3)), np.zeros(len(pts), bool)
        plain = ~textured
        if plain.any():
            out[plain], visible[plain] = result.evaluate(pts[plain], faces[plain], side, "radiance", shadow_samples, gather)
        E, seen = result.evaluate(pts[textured], faces[textured], side, "irradiance", shadow_samples, gather)
        out[textured] = shade(rho[textured], E, seen, self._emission[faces[textured]])
        visible[textured] = seen
        return out, visible

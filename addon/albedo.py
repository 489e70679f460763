"""Albedo where textures land: a material's diffuse reflectance as a small expression of image
textures, evaluated at points of a mesh's UV maps.

The expression is what the extraction understands of a node tree: constant colours, Image Texture
nodes (flat projection, on a UV map, optionally through a Mapping node; closest or linear
interpolation; repeat, extend, clip or mirror), Mix nodes (Mix, Multiply, Add, Subtract, Screen,
Darken, Lighten, Difference) and the linear weights of shaders (a Principled BSDF's share of base
colour, Mix and Add Shader). Each face's reflectance is the expression averaged over the face (a
lattice of points in proportion to the texels it covers); `Albedo.at` gives it at any point of a
face (per texel, per corner) for the outputs that want the texture itself.
"""
import numpy as np

MAX_SAMPLES_PER_SIDE = 8      # a face covering many texels is averaged on up to 8 x 8 sub-triangles
RENDER_UV = None              # the UV map an Image Texture reads when nothing says which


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

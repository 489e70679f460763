"""Lightmap UVs: xatlas charts and packing, with charts that never cross a region boundary.

xatlas (0.0.11, run in a child process: see atlas_process) takes triangles only and welds vertices
at equal positions, so on its own a chart runs straight across a sharp edge or a material boundary
wherever the two sides share positions. Every region (material, sharp-edge island, back side of a two-sided face) is therefore given to
xatlas as a mesh of its own: charts never span meshes, and all meshes share one packed atlas.

    regions = unwrap.regions(polygons, material=mat, sharp_edges=sharp)
    uv = unwrap.unwrap(vertices, polygons, regions, texel_density=64, padding=4, max_size=2048)
    uv.uv (C,2) per polygon corner in [0,1], uv.size (width, height), uv.chart_count

Texel convention (xatlas', OpenGL's): texel (i, j) covers u in [i/W, (i+1)/W], v in [j/H, (j+1)/H],
its centre at ((i+0.5)/W, (j+0.5)/H); row j = 0 is v = 0 (the bottom of the image in Blender)."""
import threading
from dataclasses import dataclass, field

import numpy as np

from . import atlas_process
from .errors import RadiosityError
from .stages import run
from .polygon import is_convex, newell_normal, triangulate


@dataclass
class Unwrap:
    uv: np.ndarray            # (C,2) float64 per polygon corner, polygons' corners concatenated, in [0,1]
    corner_start: np.ndarray  # (P+1,) polygon p owns corners corner_start[p]:corner_start[p+1]
    size: tuple               # (width, height) in texels
    chart: np.ndarray         # (P,) chart of each polygon (global over regions), -1 if it has none
    chart_count: int
    texel_density: float      # texels per scene unit actually used (lower than asked if capped)
    padding: int
    triangles: np.ndarray     # (T,3) corner indices (into uv) of the triangulation used
    tri_polygon: np.ndarray   # (T,) polygon of each triangle
    corner_vertex: np.ndarray  # (C,) vertex index of each corner
    region: np.ndarray        # (P,) region ids used (as given, plus own ids for polygons xatlas split)
    warnings: list = field(default_factory=list)

    @property
    def width(self):
        return self.size[0]

    @property
    def height(self):
        return self.size[1]


def _polygons(polygons):
    polys = [np.asarray(p, dtype=np.int64).reshape(-1) for p in polygons]
    for i, p in enumerate(polys):
        if p.size < 3:
            raise RadiosityError(f"polygon {i} has {p.size} corners; a polygon needs at least 3")
    return polys


def triangulate_polygons(vertices, polygons):
    """Triangles (T,3) as corner indices into the concatenated corners, and each one's polygon.
    Convex polygons are fanned; concave ones are ear-clipped in their own plane."""
    polys = _polygons(polygons)
    counts = np.array([len(p) for p in polys], dtype=np.int64)
    start = np.concatenate([[0], np.cumsum(counts)])
    tris, owner = [], []
    for n in np.unique(counts):
        sel = np.flatnonzero(counts == n)
        if n == 3:
            tris.append(start[sel, None] + np.arange(3)[None, :])
            owner.append(sel)
            continue
        fan = np.stack([np.zeros(n - 2, np.int64), np.arange(1, n - 1), np.arange(2, n)], axis=1)
        for p in sel:
            pts = vertices[polys[p]]
            nrm = newell_normal(pts)
            if n == 4 or not np.any(nrm):
                local = fan
                if n == 4 and np.any(nrm) and not is_convex(pts, nrm):
                    local = triangulate(pts, nrm)
            else:
                local = fan if is_convex(pts, nrm) else triangulate(pts, nrm)
            tris.append(start[p] + local)
            owner.append(np.full(len(local), p))
    if not tris:
        return np.zeros((0, 3), np.int64), np.zeros(0, np.int64), start
    T = np.concatenate(tris).astype(np.int64)
    O = np.concatenate(owner).astype(np.int64)
    order = np.argsort(O, kind="stable")
    return T[order], O[order], start


def regions(polygons, material=None, sharp_edges=None, back=None):
    """Region id per polygon: connected islands of polygons that share a non-sharp edge and a
    material. `sharp_edges` is an (E,2) array of vertex index pairs (either order). `back`, a (P,)
    bool array, marks polygons that are back sides (of two-sided faces): they never share a region
    with a front side."""
    polys = _polygons(polygons)
    P = len(polys)
    mat = np.zeros(P, np.int64) if material is None else np.asarray(material, np.int64).reshape(-1)
    if mat.size == 1 and P > 1:
        mat = np.repeat(mat, P)
    bk = np.zeros(P, bool) if back is None else np.asarray(back, bool).reshape(-1)
    parent = np.arange(P)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    sharp = set()
    if sharp_edges is not None:
        for a, b in np.asarray(sharp_edges, np.int64).reshape(-1, 2):
            sharp.add((min(a, b), max(a, b)))
    seen = {}
    for p, poly in enumerate(polys):
        for a, b in zip(poly, np.roll(poly, -1)):
            key = (min(a, b), max(a, b))
            if key in sharp:
                continue
            key = key + (int(mat[p]), bool(bk[p]))
            q = seen.setdefault(key, p)
            if q != p:
                ra, rb = find(p), find(q)
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
    roots = np.array([find(p) for p in range(P)], np.int64)
    _, ids = np.unique(roots, return_inverse=True)
    return ids.astype(np.int64)


POLL_SECONDS = 0.05   # how often iter_unwrap yields while xatlas works in its child process


def _in_thread(fn, *args):
    """Generator: run fn(*args) in a thread, yielding None every POLL_SECONDS until it is done;
    returns its value (or raises its error). xatlas works in a child process, so the thread only
    waits on a pipe and the caller (a UI) stays live meanwhile."""
    box = {}

    def work():
        try:
            box["value"] = fn(*args)
        except BaseException as e:   # handed to the caller
            box["error"] = e

    worker = threading.Thread(target=work, daemon=True)
    worker.start()
    while True:
        worker.join(POLL_SECONDS)
        if not worker.is_alive():
            break
        yield None
    if "error" in box:
        raise box["error"]
    return box["value"]


def _generate(meshes, density, padding):
    return (yield from _in_thread(atlas_process.generate, meshes, {
        "texels_per_unit": float(density),
        "resolution": 0,          # one atlas, its size set by the density
        "padding": int(padding),
        "bilinear": True,         # room around charts for bilinear lookups
        "blockAlign": False,
        "bruteForce": False,
        "rotate_charts": True,
    }))


# A chart's padding keeps mip levels from mixing it with its neighbours; a chart n texels across its
# narrow side is below a texel from level log2(n) on, so padding it more than n/2 buys nothing. Charts
# thinner than 2 x padding are packed apart from xatlas (rectangles on shelves, their padding n/2);
# on meshes of many tiny parts they are most charts, and xatlas's full padding would make the atlas
# several times their area.
MIN_SMALL_PADDING = 1     # keeps a chart's bilinear ring off its neighbour's (gap of 2 between charts)
BROKEN_STRETCH = 2.0      # a chart longer than this x its edges' total length (in texels) is collapsed


@dataclass
class _Charts:
    """An atlas's charts, their faces numbered over all meshes (mesh m's face f is offset[m] + f)."""
    offset: np.ndarray    # (M+1,) first global face of each mesh
    pix: np.ndarray       # (F,3,2) each face's corners in texels
    faces: list           # per chart: its global faces
    mesh: np.ndarray      # (C,) mesh of each chart
    lo: np.ndarray        # (C,2) texel bounds of each chart
    hi: np.ndarray
    edges: np.ndarray     # (C,) total length of its faces' edges (scene units)


def _chart_table(meshes, atlas):
    w, h = atlas["width"], atlas["height"]
    offset = np.concatenate([[0], np.cumsum([len(idx) for _, idx in meshes])]).astype(np.int64)
    pix, edge, faces, mesh = [], [], [], []
    for m, ((pos, idx_in), (vmap, idx, uvs, charts)) in enumerate(zip(meshes, atlas["meshes"])):
        pix.append(np.asarray(uvs, np.float64)[np.asarray(idx, np.int64)] * [w, h])
        P = np.asarray(pos, np.float64)[np.asarray(idx_in, np.int64)]
        edge.append(np.linalg.norm(P - P[:, [1, 2, 0]], axis=2).sum(1))
        faces.extend(offset[m] + np.asarray(f, np.int64) for f in charts)
        mesh.append(np.full(len(charts), m, np.int64))
    pix = np.concatenate(pix) if pix else np.zeros((0, 3, 2))
    edge = np.concatenate(edge) if edge else np.zeros(0)
    C = len(faces)
    if C == 0:
        z = np.zeros((0, 2))
        return _Charts(offset, pix, faces, np.zeros(0, np.int64), z, z, np.zeros(0))
    flat = np.concatenate(faces)
    starts = np.concatenate([[0], np.cumsum([len(f) for f in faces])[:-1]]).astype(np.int64)
    nonempty = np.array([len(f) > 0 for f in faces])
    lo = np.minimum.reduceat(pix[flat].min(1), starts, axis=0)
    hi = np.maximum.reduceat(pix[flat].max(1), starts, axis=0)
    edges = np.add.reduceat(edge[flat], starts)
    lo[~nonempty], hi[~nonempty], edges[~nonempty] = 0.0, 0.0, 0.0
    return _Charts(offset, pix, faces, np.concatenate(mesh), lo, hi, edges)


def _shelves(sizes, W, x0, strip_top, y0):
    """Bottom-left positions of rectangles `sizes` (S,2 ints, in order of falling height) on shelves:
    first in the strip x in [x0, W), y in [0, strip_top) (beside what is already there), then in rows
    x in [0, W) from y0 up. Returns positions (S,2) and the top of the highest row."""
    pos = np.zeros((len(sizes), 2), np.int64)
    deferred = []
    sx = sy = sh = 0
    strip = x0 < W and strip_top > 0
    for k, (w, h) in enumerate(sizes):
        if strip and x0 + w <= W:
            if sh and sx + w <= W:
                pos[k] = sx, sy
                sx += w
                continue
            if sy + sh + h <= strip_top:
                sy, sh, sx = sy + sh, h, x0 + w
                pos[k] = x0, sy
                continue
            strip = False
        deferred.append(k)
    top, sx, sh = y0, 0, 0
    for k in deferred:
        w, h = sizes[k]
        if not sh or sx + w > W:
            top, sh, sx = top + sh, h, 0
        pos[k] = sx, top
        sx += w
    return pos, (top + sh if deferred else 0)


def _pack(meshes, density, padding, max_size, pow2=False, check=True):
    """Generator: an atlas in atlas_process.generate's form, its thin charts (see MIN_SMALL_PADDING)
    on shelves with their own padding beside xatlas's packing of the others, whichever is smaller; or
    {"broken": [(mesh, faces)]} when xatlas collapsed a chart (a sliver can make one a line thousands
    of texels long): the caller gives those faces regions of their own (with check False, the atlas
    as it is)."""
    first = yield from _generate(meshes, density, padding)
    ch = _chart_table(meshes, first)
    ext = ch.hi - ch.lo
    bad = np.flatnonzero(ext.max(1, initial=0) > BROKEN_STRETCH * density * ch.edges + 4)
    if bad.size and check:
        return {"broken": [(int(ch.mesh[c]), ch.faces[c] - ch.offset[ch.mesh[c]]) for c in bad]}
    if padding < 1 or len(ch.faces) == 0:
        return first
    pad = np.minimum(padding, np.maximum(MIN_SMALL_PADDING, np.floor(ext.min(1) / 2 + 1e-6))).astype(np.int64)
    small = np.flatnonzero(pad < padding)
    if small.size == 0:
        return first
    big = np.flatnonzero(pad >= padding)
    second = None
    if big.size:
        big_meshes = []
        for c in big:
            m = ch.mesh[c]
            used, local = np.unique(np.asarray(meshes[m][1], np.int64)[ch.faces[c] - ch.offset[m]], return_inverse=True)
            big_meshes.append((meshes[m][0][used], local.reshape(-1, 3).astype(np.uint32)))
        second = yield from _generate(big_meshes, density, padding)
    Wb, Hb = (second["width"], second["height"]) if second else (0, 0)
    # rectangles, long side along x; a rotation (swap of u and v) is a mirror, as xatlas's own
    e = np.ceil(ext[small] - 1e-6).astype(np.int64)
    rot = e[:, 1] > e[:, 0]
    e = np.where(rot[:, None], e[:, ::-1], e)
    p = pad[small]
    sizes = e + 1 + 2 * p[:, None]
    order = np.lexsort((-sizes[:, 0], -sizes[:, 1]))
    area = Wb * Hb + int((sizes[:, 0] * sizes[:, 1]).sum())
    least = max(Wb, int(sizes[:, 0].max()))
    widths = {max(least, int(np.ceil(np.sqrt(area))))}
    if pow2:
        widths |= {w for w in (_pow2(np.sqrt(area)), 2 * _pow2(np.sqrt(area))) if w >= least}
    best = None
    for W in sorted(widths):
        pos, top = _shelves(sizes[order].tolist(), W, Wb + padding if Wb else 0, Hb, Hb + padding if Hb else 0)
        H = max(Hb, top)
        Wu = max(Wb, int((pos[:, 0] + sizes[order, 0]).max()))
        cost = (_pow2(Wu) * _pow2(H)) if pow2 else Wu * H
        if best is None or cost < best[0]:
            best = (cost, Wu, H, pos)
    _, W, H, pos = best
    w1, h1 = first["width"], first["height"]
    key = lambda w, h: (max(w, h) > max_size, (_pow2(w) * _pow2(h)) if pow2 else w * h)
    if key(W, H) >= key(w1, h1):
        return first
    at = np.zeros((len(small), 2), np.int64)
    at[order] = pos
    tri_pix = np.zeros_like(ch.pix)
    chart_of = np.full(len(ch.pix), -1, np.int64)       # global chart id in the new atlas
    n = np.array([len(ch.faces[c]) for c in small], np.int64)
    f = np.concatenate([ch.faces[c] for c in small])
    k = np.repeat(np.arange(small.size), n)
    local = ch.pix[f] - ch.lo[small][k][:, None, :]
    local = np.where(rot[k][:, None, None], local[..., ::-1], local)
    tri_pix[f] = local + (at[k] + p[k][:, None] + 0.5)[:, None, :]
    chart_of[f] = k
    count = small.size
    if second:
        for c, (vmap, idx, uvs, cl) in zip(big, second["meshes"]):
            faces = ch.faces[c]
            tri_pix[faces] = np.asarray(uvs, np.float64)[np.asarray(idx, np.int64)] * [Wb, Hb]
            for fl in cl:
                chart_of[faces[np.asarray(fl, np.int64)]] = count
                count += 1
    out = []
    for m, (pos_m, idx_in) in enumerate(meshes):
        a, b = ch.offset[m], ch.offset[m + 1]
        T = int(b - a)
        c = chart_of[a:b]
        fs = np.flatnonzero(c >= 0)
        fs = fs[np.argsort(c[fs], kind="stable")]
        charts = np.split(fs, np.flatnonzero(np.diff(c[fs])) + 1) if fs.size else []
        out.append((np.asarray(idx_in).reshape(-1), np.arange(3 * T).reshape(T, 3),
                    (tri_pix[a:b] / [W, H]).reshape(-1, 2), charts))
    return {"width": int(W), "height": int(H), "atlas_count": 1, "chart_count": int(count), "meshes": out}


POWER_SLACK = 0.15    # power_of_two: the density may drop this much to save a doubling of the image


def _pow2(n):
    """The smallest power of two >= n (and >= 4)."""
    return max(4, 1 << max(int(np.ceil(np.log2(max(float(n), 1.0)))), 0))


def unwrap(vertices, polygons, region=None, texel_density=32.0, padding=4, max_size=4096,
           triangles=None, tri_polygon=None, power_of_two=False):
    """iter_unwrap at once: the Unwrap."""
    return run(iter_unwrap(vertices, polygons, region, texel_density=texel_density, padding=padding,
                           max_size=max_size, triangles=triangles, tri_polygon=tri_polygon,
                           power_of_two=power_of_two))


def iter_unwrap(vertices, polygons, region=None, texel_density=32.0, padding=4, max_size=4096,
                triangles=None, tri_polygon=None, power_of_two=False):
    """Generator (yields None while xatlas works, returns the Unwrap): unwrap and pack polygons into one atlas at `texel_density` texels per scene unit, charts
    `padding` texels apart. If the atlas would exceed `max_size` texels on a side, the density is
    lowered until it fits (Unwrap.texel_density says what was used). `triangles` (T,3 corner indices
    into the concatenated corners) and `tri_polygon` (T,) give the caller's own triangulation (the
    one its solver faces use, e.g. Blender's loop triangles); by default polygons are triangulated
    here (triangulate_polygons). With power_of_two the image's width and height are powers of two
    (max_size is rounded down to one): the charts keep the density and sit in the image's lower
    left, unless lowering the density by at most POWER_SLACK halves the image."""
    V = np.asarray(vertices, dtype=np.float64)
    if V.ndim != 2 or V.shape[1] != 3 or not np.all(np.isfinite(V)):
        raise RadiosityError("unwrap: vertices must be a finite (V,3) array")
    if not texel_density > 0:
        raise RadiosityError(f"unwrap: texel_density {texel_density} must be positive")
    if padding < 0 or max_size < 4:
        raise RadiosityError("unwrap: padding must be >= 0 and max_size >= 4")
    polys = _polygons(polygons)
    P = len(polys)
    reg = np.zeros(P, np.int64) if region is None else np.asarray(region, np.int64).reshape(-1)
    if len(reg) != P:
        raise RadiosityError(f"unwrap: {len(reg)} region ids for {P} polygons")
    corner_vertex = np.concatenate(polys) if P else np.zeros(0, np.int64)
    if triangles is None:
        tris, tri_poly, start = triangulate_polygons(V, polys)
    else:
        tris = np.asarray(triangles, np.int64).reshape(-1, 3)
        tri_poly = np.asarray(tri_polygon, np.int64).reshape(-1)
        start = np.concatenate([[0], np.cumsum([len(p) for p in polys])]).astype(np.int64)
        if len(tri_poly) != len(tris) or (len(tris) and (tris.min() < 0 or tris.max() >= len(corner_vertex)
                                                         or tri_poly.min() < 0 or tri_poly.max() >= P)):
            raise RadiosityError("unwrap: triangles must index the polygons' corners, tri_polygon the polygons")
        poly_of_corner = np.repeat(np.arange(P), np.diff(start))
        if np.any(poly_of_corner[tris] != tri_poly[:, None]):
            raise RadiosityError("unwrap: a triangle uses corners of another polygon")
    warnings = []
    reg = reg.copy()
    density, capped = float(texel_density), False
    if power_of_two:
        max_size = 1 << int(np.floor(np.log2(max_size)))
    for attempt in range(3):
        # one xatlas mesh per region; positions by (region, vertex) so regions never weld
        meshes, tri_sets = [], []
        by_region = np.argsort(reg[tri_poly], kind="stable")
        bounds = np.flatnonzero(np.diff(reg[tri_poly][by_region])) + 1
        for t in np.split(by_region, bounds) if len(by_region) else []:
            cv = corner_vertex[tris[t]]
            used, local = np.unique(cv, return_inverse=True)
            meshes.append((V[used].astype(np.float32), local.reshape(-1, 3).astype(np.uint32)))
            tri_sets.append(t)
        for _ in range(8):
            atlas = yield from _pack(meshes, density, padding, max_size, power_of_two, check=attempt < 2)
            if "broken" in atlas:
                break
            w, h = atlas["width"], atlas["height"]
            if max(w, h) <= max_size:
                break
            density *= 0.97 * (max_size - 2 * padding) / max(w, h)
            capped = True
        else:
            raise RadiosityError(f"unwrap: could not fit the atlas into {max_size} texels")
        if "broken" in atlas:
            # a collapsed chart: each of its polygons gets a region (hence charts) of its own
            bad = np.unique(np.concatenate([tri_poly[tri_sets[m][f]] for m, f in atlas["broken"]]))
            reg[bad] = reg.max() + 1 + np.arange(bad.size)
            continue
        if power_of_two:
            # just over a power of two: a slightly lower density saves half or three quarters of the image
            side = max(w, h)
            half = _pow2(side) // 2
            if half >= 4 and side > half and side <= (1 + POWER_SLACK) * half:
                lower = density * 0.98 * max(half - 2 * padding, 1) / max(side - 2 * padding, 1)
                if lower >= density * (1 - POWER_SLACK):
                    smaller = yield from _pack(meshes, lower, padding, max_size, power_of_two, check=False)
                    if "broken" not in smaller and max(smaller["width"], smaller["height"]) <= half \
                            and smaller["atlas_count"] == 1:
                        atlas, density = smaller, lower
                        w, h = atlas["width"], atlas["height"]
        if atlas["atlas_count"] != 1:
            raise RadiosityError(f"unwrap: xatlas made {atlas['atlas_count']} atlases, expected 1")
        tri_uv = np.zeros((len(tris), 3, 2))
        tri_chart = np.full(len(tris), -1, np.int64)
        chart_base = 0
        for t, (vmap, idx, uvs, charts) in zip(tri_sets, atlas["meshes"]):
            tri_uv[t] = np.asarray(uvs, np.float64)[np.asarray(idx, np.int64)]
            for c, faces in enumerate(charts):
                tri_chart[t[faces]] = chart_base + c
            chart_base += len(charts)
        # every corner of a polygon needs one uv: the polygon's triangles must agree
        uv = np.full((len(corner_vertex), 2), np.nan)
        flat_c = tris.reshape(-1)
        flat_uv = tri_uv.reshape(-1, 2)
        valid_t = tri_chart >= 0
        vmask = np.repeat(valid_t, 3)
        uv[flat_c[vmask]] = flat_uv[vmask]
        diff = np.abs(uv[flat_c] - flat_uv).max(axis=1)
        split_poly = np.unique(tri_poly[(diff.reshape(-1, 3).max(axis=1) > 1e-6) & valid_t])
        poly_chart = np.full(P, -1, np.int64)
        poly_chart[tri_poly[valid_t]] = tri_chart[valid_t]
        chart_disagree = np.unique(tri_poly[valid_t & (tri_chart != poly_chart[tri_poly])])
        split_poly = np.union1d(split_poly, chart_disagree)
        if split_poly.size == 0 or attempt == 2:
            break
        # polygons xatlas cut across charts get a region (hence a chart) of their own
        reg[split_poly] = reg.max() + 1 + np.arange(split_poly.size)
    if split_poly.size:
        warnings.append(f"{split_poly.size} polygons are split across charts (non-planar n-gons?)")
    # corners only in degenerate triangles: take their polygon's first valid corner
    missing = np.flatnonzero(np.isnan(uv[:, 0]))
    if missing.size:
        poly_of_corner = np.repeat(np.arange(P), np.diff(start))
        for c in missing:
            p = poly_of_corner[c]
            ok = np.flatnonzero(~np.isnan(uv[start[p]:start[p + 1], 0]))
            uv[c] = uv[start[p] + ok[0]] if ok.size else 0.0
        warnings.append(f"{missing.size} corners lie only on degenerate triangles")
    np.clip(uv, 0.0, 1.0, out=uv)
    size = (atlas["width"], atlas["height"])
    if power_of_two:
        # the same texels in a larger image: uv scales by the atlas's share of each side
        size = (_pow2(size[0]), _pow2(size[1]))
        uv *= [atlas["width"] / size[0], atlas["height"] / size[1]]
    if capped:
        warnings.append(f"lightmap capped at {max_size} px: {density:.3g} texels per unit instead of {float(texel_density):.3g}")
    return Unwrap(uv=uv, corner_start=start, size=size, chart=poly_chart,
                  chart_count=atlas["chart_count"], texel_density=density, padding=int(padding),
                  triangles=tris, tri_polygon=tri_poly, corner_vertex=corner_vertex, region=reg, warnings=warnings)


@dataclass
class Sides:
    """Polygons for both sides of two-sided faces (see add_back_sides)."""
    polygons: list              # input polygons, then a reversed copy of each two-sided one
    region: np.ndarray          # (P2,) back copies offset so they never share a region with a front
    side: np.ndarray            # (P2,) +1 front, -1 back
    source: np.ndarray          # (P2,) input polygon each comes from
    corner_source: np.ndarray   # (C2,) input corner each corner comes from
    triangles: np.ndarray = None    # (T2,3) corner indices, if triangles were given
    tri_polygon: np.ndarray = None  # (T2,)
    tri_source: np.ndarray = None   # (T2,) input triangle each comes from


def add_back_sides(polygons, region, two_sided, triangles=None, tri_polygon=None):
    """The input polygons (front, side +1) followed by a reversed copy of each polygon marked in
    `two_sided` (back, side -1), whose region ids are offset so that a back side never shares a chart
    with any front side. Given triangles (corner indices) are copied onto the back corners too,
    reversed. Returns a Sides."""
    polys = _polygons(polygons)
    P = len(polys)
    reg = np.zeros(P, np.int64) if region is None else np.asarray(region, np.int64).reshape(-1)
    mask = np.asarray(two_sided, bool).reshape(-1)
    if mask.size == 1:
        mask = np.repeat(mask, P)
    back = np.flatnonzero(mask)
    offset = (reg.max() + 1) if P else 0
    counts = np.array([len(p) for p in polys], np.int64)
    start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    C = int(start[-1])
    # back corner k of copy of polygon p is input corner start[p] + n - 1 - k
    back_start = C + np.concatenate([[0], np.cumsum(counts[back])]).astype(np.int64)
    corner_source = [np.arange(C)] + [start[p] + counts[p] - 1 - np.arange(counts[p]) for p in back]
    corner_source = np.concatenate(corner_source).astype(np.int64)
    out = Sides(polygons=polys + [polys[p][::-1].copy() for p in back],
                region=np.concatenate([reg, reg[back] + offset]),
                side=np.concatenate([np.ones(P, np.int64), -np.ones(back.size, np.int64)]),
                source=np.concatenate([np.arange(P), back]).astype(np.int64), corner_source=corner_source)
    if triangles is not None:
        T = np.asarray(triangles, np.int64).reshape(-1, 3)
        tp = np.asarray(tri_polygon, np.int64).reshape(-1)
        slot = np.full(P, -1, np.int64)
        slot[back] = np.arange(back.size)
        bt = np.flatnonzero(slot[tp] >= 0)
        p = tp[bt]
        local = T[bt] - start[p][:, None]                          # input corner k of polygon p
        mapped = back_start[slot[p]][:, None] + counts[p][:, None] - 1 - local
        out.triangles = np.concatenate([T, mapped[:, ::-1]])
        out.tri_polygon = np.concatenate([tp, P + slot[p]])
        out.tri_source = np.concatenate([np.arange(len(T)), bt]).astype(np.int64)
    return out


# -- several objects in one atlas -----------------------------------------------------------------
@dataclass
class Part:
    """One object's share of a shared atlas: its vertices (world positions), polygons, regions and
    triangles as unwrap() takes them, and its own density as a multiple of the atlas's (`scale`)."""
    vertices: np.ndarray
    polygons: list
    region: np.ndarray
    triangles: np.ndarray
    tri_polygon: np.ndarray
    scale: float = 1.0

    def texels(self, density):
        """An estimate of the texels its charts take at `density` (their area, padding left out)."""
        V = np.asarray(self.vertices, np.float64)[np.concatenate(self.polygons)][self.triangles]
        area = 0.5 * np.linalg.norm(np.cross(V[:, 1] - V[:, 0], V[:, 2] - V[:, 0]), axis=1).sum()
        return float(area) * (density * self.scale) ** 2


def concatenate(unwraps):
    """One Unwrap of several (each with its own vertices, corners and polygons, all in one image):
    indices are offset so that part k's vertex v is vertex offsets[k] + v of the vertices stacked
    in order. Returns (Unwrap, vertex offsets)."""
    if not unwraps:
        raise RadiosityError("concatenate: no unwraps")
    nv = [int(u.corner_vertex.max()) + 1 if len(u.corner_vertex) else 0 for u in unwraps]
    voff = np.concatenate([[0], np.cumsum(nv)]).astype(np.int64)
    coff = np.concatenate([[0], np.cumsum([len(u.uv) for u in unwraps])]).astype(np.int64)
    poff = np.concatenate([[0], np.cumsum([len(u.corner_start) - 1 for u in unwraps])]).astype(np.int64)
    charts, chart_base = [], 0
    for u in unwraps:
        c = np.asarray(u.chart, np.int64)
        charts.append(np.where(c >= 0, c - (c[c >= 0].min() if (c >= 0).any() else 0) + chart_base, -1))
        chart_base = int(charts[-1].max()) + 1 if (charts[-1] >= 0).any() else chart_base
    first = unwraps[0]
    return Unwrap(uv=np.concatenate([u.uv for u in unwraps]),
                  corner_start=np.concatenate([u.corner_start[:-1] + coff[k] for k, u in enumerate(unwraps)] + [[coff[-1]]]),
                  size=tuple(first.size), chart=np.concatenate(charts), chart_count=chart_base,
                  texel_density=first.texel_density, padding=first.padding,
                  triangles=np.concatenate([u.triangles + coff[k] for k, u in enumerate(unwraps)]),
                  tri_polygon=np.concatenate([u.tri_polygon + poff[k] for k, u in enumerate(unwraps)]),
                  corner_vertex=np.concatenate([u.corner_vertex + voff[k] for k, u in enumerate(unwraps)]),
                  region=np.concatenate([u.region for u in unwraps]),
                  warnings=[w for u in unwraps for w in u.warnings]), voff


def iter_unwrap_parts(parts, texel_density=32.0, padding=4, max_size=4096, power_of_two=True):
    """Generator (returns a list of Unwraps, one per Part, all in one image): several objects'
    charts packed into one atlas by one xatlas run; each part's density is texel_density x its
    scale. Regions of different parts never share a chart."""
    if not parts:
        return []
    verts, polys, regs, tris, tri_polys = [], [], [], [], []
    nv = nc = npoly = nreg = 0
    bounds = []
    for part in parts:
        V = np.asarray(part.vertices, np.float64)
        P = _polygons(part.polygons)
        C = sum(len(p) for p in P)
        r = np.asarray(part.region, np.int64).reshape(-1)
        verts.append(V * float(part.scale))          # xatlas sees the part at its own density
        polys.extend(p + nv for p in P)
        regs.append(r + nreg)
        tris.append(np.asarray(part.triangles, np.int64).reshape(-1, 3) + nc)
        tri_polys.append(np.asarray(part.tri_polygon, np.int64).reshape(-1) + npoly)
        bounds.append((nv, nc, npoly, len(tris[-1])))
        nv, nc, npoly = nv + len(V), nc + C, npoly + len(P)
        nreg += int(r.max()) + 1 if r.size else 0
    whole = yield from iter_unwrap(np.concatenate(verts), polys, np.concatenate(regs), texel_density=texel_density,
                                   padding=padding, max_size=max_size, triangles=np.concatenate(tris),
                                   tri_polygon=np.concatenate(tri_polys), power_of_two=power_of_two)
    out, t0 = [], 0
    for k, part in enumerate(parts):
        v0, c0, p0, T = bounds[k]
        P = len(part.polygons)
        C = int(whole.corner_start[p0 + P] - c0)
        chart = whole.chart[p0:p0 + P]
        out.append(Unwrap(uv=whole.uv[c0:c0 + C], corner_start=whole.corner_start[p0:p0 + P + 1] - c0,
                          size=whole.size, chart=chart, chart_count=int(np.unique(chart[chart >= 0]).size),
                          texel_density=whole.texel_density * float(part.scale), padding=whole.padding,
                          triangles=whole.triangles[t0:t0 + T] - c0, tri_polygon=whole.tri_polygon[t0:t0 + T] - p0,
                          corner_vertex=whole.corner_vertex[c0:c0 + C] - v0, region=whole.region[p0:p0 + P],
                          warnings=list(whole.warnings) if k == 0 else []))
        t0 += T
    return out


def plan_pages(texels, capacity):
    """Groups of part indices for images of `capacity` texels each (first fit, largest parts
    first): each part goes into the first group it fits in, a new group only when none has room
    (a part larger than one image gets a group of its own)."""
    texels = np.asarray(texels, np.float64)
    groups, load = [], []
    for i in np.argsort(-texels, kind="stable"):
        g = next((k for k, used in enumerate(load) if used + texels[i] <= capacity), None)
        if g is None:
            groups.append([])
            load.append(0.0)
            g = len(groups) - 1
        groups[g].append(int(i))
        load[g] += texels[i]
    return [sorted(g) for g in groups]


PAGE_FILL = 0.5   # share of an image the charts of a shared atlas fill, padding and gaps left over


def iter_pack(parts, texel_density=32.0, padding=4, max_size=4096, shared=True):
    """Generator (returns [(part indices, [Unwrap])]): the parts in as few power-of-two images of at
    most max_size as their texels need at one density (shared), or one image each. A group whose
    atlas would need a lower density to fit is split in two and packed again; only a single part
    too large for one image has its density lowered (its Unwrap's warnings say so)."""
    if not shared:
        queue = [[i] for i in range(len(parts))]
    else:
        est = [p.texels(texel_density) for p in parts]
        queue = plan_pages(est, PAGE_FILL * max_size * max_size)
    pages = []
    while queue:
        group = queue.pop(0)
        uws = yield from iter_unwrap_parts([parts[i] for i in group], texel_density, padding, max_size)
        if len(group) > 1 and any(w.startswith("lightmap capped") for w in uws[0].warnings):
            est = np.array([parts[i].texels(texel_density) for i in group])
            halves = plan_pages(est, est.sum() / 2 + 1e-9)
            if len(halves) < 2:     # one part holds (nearly) all: keep it alone
                big = int(np.argmax(est))
                halves = [[big], [k for k in range(len(group)) if k != big]]
            queue[:0] = [[group[k] for k in h] for h in halves if h]
            continue
        pages.append((group, uws))
    return pages

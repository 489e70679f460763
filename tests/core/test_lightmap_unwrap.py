"""Lightmap UVs (radiosity_core.unwrap): regions never share a chart, UVs lie in [0,1], charts do
not overlap and keep their padding, the density is what was asked (or capped to the image size)."""
import numpy as np
import pytest

from radiosity_core import scenes
from radiosity_core.errors import RadiosityError
from radiosity_core.lightmap import rasterize
from radiosity_core.unwrap import add_back_sides, regions, triangulate_polygons, unwrap


def strip():
    """Two coplanar unit quads sharing the edge x = 1 (welded vertices 1 and 4)."""
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]], float)
    return v, [[0, 1, 4, 3], [1, 2, 5, 4]]


def corner_uv(uw, p, k):
    return uw.uv[uw.corner_start[p] + k]


def test_flat_strip_is_one_chart_without_boundaries():
    v, f = strip()
    r = regions(f)
    assert r.tolist() == [0, 0]
    uw = unwrap(v, f, r, texel_density=16, padding=2)
    assert uw.chart[0] == uw.chart[1] and uw.chart_count == 1
    # the shared edge has the same uvs on both polygons (one chart, no seam)
    assert np.allclose(corner_uv(uw, 0, 1), corner_uv(uw, 1, 0))
    assert np.allclose(corner_uv(uw, 0, 2), corner_uv(uw, 1, 3))


def test_xatlas_welds_duplicated_vertices_so_regions_are_needed():
    # the two quads with their own (duplicated) vertices: xatlas welds equal positions into one chart
    v, f = strip()
    vv = np.concatenate([v[f[0]], v[f[1]]])
    ff = [[0, 1, 2, 3], [4, 5, 6, 7]]
    assert unwrap(vv, ff, None, texel_density=16).chart_count == 1
    # ... and keeps them apart once they are regions of their own
    uw = unwrap(vv, ff, [0, 1], texel_density=16)
    assert uw.chart_count == 2 and uw.chart[0] != uw.chart[1]


def test_sharp_edge_splits_charts():
    v, f = strip()
    r = regions(f, sharp_edges=[[4, 1]])
    assert r[0] != r[1]
    uw = unwrap(v, f, r, texel_density=16, padding=2)
    assert uw.chart[0] != uw.chart[1]
    # the edge is a seam now: its two sides lie apart in UV space by at least the padding
    gap = np.abs(corner_uv(uw, 0, 1) - corner_uv(uw, 1, 0)) * uw.size
    assert gap.max() >= 2


def test_material_boundary_splits_charts():
    v, f = strip()
    r = regions(f, material=[0, 1])
    assert r[0] != r[1]
    uw = unwrap(v, f, r, texel_density=16)
    assert uw.chart[0] != uw.chart[1]
    assert not np.allclose(corner_uv(uw, 0, 1), corner_uv(uw, 1, 0))


def test_back_sides_get_charts_of_their_own():
    v, f = strip()
    sd = add_back_sides(f, regions(f), [True, False])
    polys, reg = sd.polygons, sd.region
    assert len(polys) == 3 and sd.side.tolist() == [1, 1, -1] and sd.source.tolist() == [0, 1, 0]
    assert polys[2].tolist() == f[0][::-1]
    # back corner k of the copy comes from input corner 3 - k of polygon 0
    assert sd.corner_source[8:].tolist() == [3, 2, 1, 0]
    uw = unwrap(v, polys, reg, texel_density=16)
    assert uw.chart[2] not in (uw.chart[0], uw.chart[1])
    assert uw.chart[0] == uw.chart[1]


def test_given_triangles_and_back_sides_follow_the_corners():
    """The caller's triangulation (Blender's loop triangles: here the other diagonal of each quad)
    is used as given, and copied onto the back sides with the corners reversed."""
    v, f = strip()
    tris = np.array([[0, 1, 3], [1, 2, 3], [4, 5, 7], [5, 6, 7]])   # corners 0..3 quad 0, 4..7 quad 1
    sd = add_back_sides(f, None, True, triangles=tris, tri_polygon=[0, 0, 1, 1])
    assert sd.triangles.shape == (8, 3) and sd.tri_source.tolist() == [0, 1, 2, 3, 0, 1, 2, 3]
    # a back triangle uses the back copies of the same input corners, in reverse order
    assert np.array_equal(sd.corner_source[sd.triangles[4:]], tris[:, ::-1])
    uw = unwrap(v, sd.polygons, sd.region, texel_density=16, triangles=sd.triangles, tri_polygon=sd.tri_polygon)
    assert np.array_equal(uw.triangles, sd.triangles)
    assert uw.chart[2] not in (uw.chart[0], uw.chart[1])
    # each triangle's uv area matches its world area at the density (no folded corner mapping)
    W, H = uw.size
    t = uw.uv[uw.triangles] * [W, H]
    a2 = 0.5 * np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
    assert np.allclose(a2, 0.5 * 16 ** 2, rtol=0.1)
    with pytest.raises(RadiosityError):
        unwrap(v, f, None, triangles=[[0, 1, 4]], tri_polygon=[0])


def test_concave_ngon_is_triangulated_inside_itself():
    # an L-shaped hexagon (area 3): ear clipping, not a fan that would leave the polygon
    v = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float)
    tris, owner, start = triangulate_polygons(v, [[0, 1, 2, 3, 4, 5]])
    p = v[tris]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    assert len(tris) == 4 and np.isclose(area.sum(), 3.0)
    uw = unwrap(v, [[0, 1, 2, 3, 4, 5]], None, texel_density=32)
    assert uw.uv.shape == (6, 2) and uw.chart_count == 1


def cornell_meshes():
    s, faces = scenes.cornell_box()
    return s, faces, s.meshes


def test_uvs_in_unit_square_and_density_matches():
    s, faces, meshes = cornell_meshes()
    for m in meshes:
        uw = unwrap(m.vertices, m.polygons, regions(m.polygons, m.material), texel_density=200, padding=3)
        assert np.all((uw.uv >= 0) & (uw.uv <= 1))
        W, H = uw.size
        # texel area / world area = density^2 for every triangle (xatlas' charts are near isometric)
        w = m.vertices[uw.corner_vertex][uw.triangles]
        a3 = 0.5 * np.linalg.norm(np.cross(w[:, 1] - w[:, 0], w[:, 2] - w[:, 0]), axis=1)
        t = uw.uv[uw.triangles] * [W, H]
        a2 = 0.5 * np.abs(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]))
        ok = a3 > 1e-6
        ratio = a2[ok].sum() / a3[ok].sum()
        assert ratio == pytest.approx(200.0 ** 2, rel=0.1)


def test_max_size_caps_the_density():
    s, faces, meshes = cornell_meshes()
    floor = meshes[0]
    uw = unwrap(floor.vertices, floor.polygons, None, texel_density=5000, padding=2, max_size=128)
    assert max(uw.size) <= 128
    assert uw.texel_density < 5000
    assert np.all((uw.uv >= 0) & (uw.uv <= 1))


def test_charts_do_not_overlap_and_keep_apart():
    """Rasterise every chart of every Cornell box mesh (walls, blocks, ceiling with its hole, the
    split red wall): no texel centre lies in triangles of two charts, and no covered texel has a
    covered 8-neighbour of another chart (bilinear lookups never mix charts)."""
    s, faces, meshes = cornell_meshes()
    # and one atlas holding several meshes at once (blocks + floor, as a shared atlas would)
    blocks = [meshes[i] for i in (0, 5, 6)]
    off = np.cumsum([0] + [len(m.vertices) for m in blocks])
    V = np.concatenate([m.vertices for m in blocks])
    F = [p + off[i] for i, m in enumerate(blocks) for p in m.polygons]
    cases = [(m.vertices, m.polygons) for m in meshes] + [(V, F)]
    for verts, polys in cases:
        uw = unwrap(verts, polys, regions(polys), texel_density=300, padding=2)
        _charts_apart(uw)
        if len(polys) > 1:
            assert uw.chart_count >= 1


def test_bad_input_is_refused():
    v, f = strip()
    with pytest.raises(RadiosityError):
        unwrap(v, f, [0], texel_density=16)
    with pytest.raises(RadiosityError):
        unwrap(v, f, None, texel_density=0)
    with pytest.raises(RadiosityError):
        unwrap(v, [[0, 1]], None, texel_density=16)


def _quad_parts(n, seed=1, scale=None):
    """n separate rectangles (objects), 0.2-1.5 units a side, one polygon each."""
    from radiosity_core.unwrap import Part
    rng = np.random.default_rng(seed)
    parts = []
    for k in range(n):
        sx, sy = rng.uniform(0.2, 1.5, 2)
        v = np.array([[0, 0, k], [sx, 0, k], [sx, sy, k], [0, sy, k]], float)
        parts.append(Part(v, [np.arange(4)], np.array([0]), np.array([[0, 1, 2], [0, 2, 3]]), np.array([0, 0]),
                          scale=1.0 if scale is None else scale(k)))
    return parts


def _measured_density(uw, part):
    a = uw.uv[uw.triangles] * np.array(uw.size, float)
    uv_area = 0.5 * np.abs(np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])).sum()
    w = np.asarray(part.vertices)[uw.corner_vertex][uw.triangles]
    area = 0.5 * np.linalg.norm(np.cross(w[:, 1] - w[:, 0], w[:, 2] - w[:, 0]), axis=1).sum()
    return np.sqrt(uv_area / area)


def _overlaps(uws):
    """Texels covered by charts of two different parts of one image."""
    from radiosity_core.unwrap import concatenate
    whole, _ = concatenate(uws)
    texel, tri, _ = rasterize(whole)
    part = np.repeat(np.arange(len(uws)), [len(u.triangles) for u in uws])[tri]
    pairs = np.unique(np.stack([texel, part], 1), axis=0)
    return len(pairs) - len(np.unique(pairs[:, 0]))


def test_parts_share_one_power_of_two_atlas_at_their_densities():
    from radiosity_core.unwrap import iter_pack, run
    parts = _quad_parts(12, scale=lambda k: 2.0 if k == 0 else 1.0)   # part 0 asks for twice the density
    (group, uws), = run(iter_pack(parts, texel_density=40, padding=2, max_size=1024))
    assert group == list(range(12))
    W, H = uws[0].size
    assert all(u.size == (W, H) for u in uws)
    assert W & (W - 1) == 0 and H & (H - 1) == 0 and W % 4 == 0 and H % 4 == 0
    for k, (u, p) in enumerate(zip(uws, parts)):
        want = u.texel_density
        assert want == pytest.approx(40.0 * p.scale, rel=0.15)       # at most POWER_SLACK below
        assert _measured_density(u, p) == pytest.approx(want, rel=0.08)
        assert np.all((u.uv >= 0) & (u.uv <= 1))
    assert _overlaps(uws) == 0


def test_parts_too_large_for_one_image_get_pages_of_their_own():
    from radiosity_core.unwrap import iter_pack, run
    parts = _quad_parts(12)
    pages = run(iter_pack(parts, texel_density=40, padding=2, max_size=64))
    assert len(pages) > 2
    assert sorted(i for g, _ in pages for i in g) == list(range(12))        # every part in exactly one page
    for group, uws in pages:
        assert max(uws[0].size) <= 64 and _overlaps(uws) == 0
        for i, u in zip(group, uws):
            assert u.texel_density == pytest.approx(40.0, rel=0.15)          # split, not shrunk
            assert not u.warnings


def test_one_image_per_part_when_not_shared():
    from radiosity_core.unwrap import iter_pack, run
    pages = run(iter_pack(_quad_parts(3), texel_density=20, padding=2, max_size=1024, shared=False))
    assert [g for g, _ in pages] == [[0], [1], [2]]
    for _, (u,) in pages:
        assert all(n & (n - 1) == 0 for n in u.size)


def test_power_of_two_keeps_the_texels_where_xatlas_put_them():
    v, f = strip()
    plain = unwrap(v, f, None, texel_density=13, padding=2)
    p2 = unwrap(v, f, None, texel_density=13, padding=2, power_of_two=True)
    assert all(n & (n - 1) == 0 for n in p2.size) and not all(n & (n - 1) == 0 for n in plain.size)
    assert p2.texel_density == plain.texel_density      # the same pixels in a larger image
    assert np.allclose(p2.uv * p2.size, plain.uv * plain.size)
    # just over a power of two: a slightly lower density gives the smaller image
    over = unwrap(v, f, None, texel_density=17, padding=2)
    assert max(over.size) == 35
    fit = unwrap(v, f, None, texel_density=17, padding=2, power_of_two=True)
    assert max(fit.size) == 32 and 17 * 0.85 <= fit.texel_density < 17 and not fit.warnings


def _charts_apart(uw):
    """No texel centre lies in triangles of two charts, and no covered texel has a covered
    8-neighbour of another chart (bilinear lookups never mix charts)."""
    texel, tri, _ = rasterize(uw)
    chart = uw.chart[uw.tri_polygon[tri]]
    order = np.lexsort((chart, texel))
    t, c = texel[order], chart[order]
    dup = (t[1:] == t[:-1]) & (c[1:] != c[:-1])
    assert not dup.any(), f"{dup.sum()} texels in two charts"
    W, H = uw.size
    img = np.full((H, W), -1)
    img.reshape(-1)[t] = c
    for dx, dy in [(1, 0), (0, 1), (1, 1), (1, -1)]:
        a = img[max(dy, 0):H + min(dy, 0), dx:]
        b = img[max(-dy, 0):H - max(dy, 0), :W - dx]
        assert not ((a >= 0) & (b >= 0) & (a != b)).any(), "charts touch"


def _boxes(n, size, spacing=1.0, seed=0):
    """n disconnected boxes (edges size x 0.5..1.5) on a grid, quads."""
    rng = np.random.default_rng(seed)
    c = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    quads = np.array([[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]])
    k = int(np.ceil(np.sqrt(n)))
    V = np.concatenate([c * size * rng.uniform(0.5, 1.5, 3) + [(i % k) * spacing, (i // k) * spacing, 0]
                        for i in range(n)])
    return V, [q + 8 * i for i in range(n) for q in quads]


def test_tiny_parts_reach_the_density_in_few_texels():
    """Hundreds of boxes whose faces are smaller than a texel: every face its own chart, each chart
    padded by half its width (not by the full padding, which would make the atlas about 9x its
    charts' footprint and cap the density), so the atlas holds the density asked in about the
    charts' own texels (each one at least 2 x 2 with its bilinear ring)."""
    V, P = _boxes(600, 0.2)
    area = sum(np.linalg.norm(np.cross(V[p[1]] - V[p[0]], V[p[3]] - V[p[0]])) for p in P)
    uw = unwrap(V, P, regions(P), texel_density=4, padding=4, max_size=512)
    assert not [w for w in uw.warnings if "capped" in w], uw.warnings
    assert uw.texel_density == 4
    W, H = uw.size
    assert W * H <= 1.5 * (area * 4 ** 2 + 16 * uw.chart_count), (uw.size, uw.chart_count)
    assert np.all((uw.uv >= 0) & (uw.uv <= 1))
    _charts_apart(uw)
    # each face keeps its size at the density (xatlas rounds a chart's extent up to whole texels)
    pix = uw.uv * [W, H]
    for p in range(0, len(P), 97):
        c = pix[uw.corner_start[p]:uw.corner_start[p + 1]]
        ext = c.max(0) - c.min(0)
        q = V[P[p]]
        side = np.sort([np.linalg.norm(q[1] - q[0]), np.linalg.norm(q[3] - q[0])]) * 4
        assert np.all(np.sort(ext) <= np.maximum(np.ceil(side), 1) + 1e-4), (ext, side)


def test_a_sliver_does_not_collapse_its_chart():
    """Five triangles of a real roof edge (one a sliver of 1e-5 m2 along a 5 m edge) that xatlas
    flattens into one chart 61,000 texels long at 4 texels per metre, which capped the density of the
    whole atlas 16x: a collapsed chart is unwrapped again with its polygons apart."""
    V = np.array([[-34.340137, -50.404999, 13.970865], [-34.340076, -50.223103, 13.970865],
                  [-34.338371, -45.433861, 13.970866], [-34.338287, -45.204464, 13.970866],
                  [-33.492432, -50.957767, 13.533195], [-32.603683, -50.416302, 13.030422],
                  [-32.598377, -45.202053, 13.028584], [-32.523136, -51.102745, 13.064224]])
    F = [[5, 6, 2], [5, 2, 0], [6, 3, 2], [4, 7, 5], [2, 1, 0]]
    uw = unwrap(V, F, None, texel_density=4, padding=4, max_size=4096)
    assert uw.texel_density == 4 and not uw.warnings
    assert max(uw.size) <= 64, uw.size
    pix = uw.uv * uw.size
    for p, f in enumerate(F):
        c = pix[uw.corner_start[p]:uw.corner_start[p + 1]]
        world = max(np.linalg.norm(V[a] - V[b]) for a in f for b in f)
        assert (c.max(0) - c.min(0)).max() <= 4 * world * 1.5 + 2

"""The radiance lightmap shows the texture: a textured surface's texel holds the texture's albedo
there x the irradiance / pi (plus what it emits), as its colour attribute's corners do; untextured
objects' lightmaps are what they were."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from checker_texture import checker, image_material  # noqa: E402
from addon import bake, lightmap_bake as lmb  # noqa: E402

DARK, LIGHT = np.array([0.1, 0.1, 0.1]), np.array([0.8, 0.6, 0.4])
N_TEXELS = 8            # the checker: 8 x 8 squares over the rug (25 cm each)
SIZE = 2.0              # the rug: one 2 m quad
DENSITY = 32.0          # lightmap texels per metre: 8 a checker square
SUN = 2.0               # W m^-2: the rug sees the sun and a black sky, so E = 2 everywhere


def _checker():
    return checker(N_TEXELS, DARK, LIGHT)


def _image_material(build, name, image):
    return image_material(build, name, image)[0]


def _rug(build, material):
    """One quad over [-1, 1]^2 with a UV map laying it onto [0, 1]^2."""
    rug = build.grid("Rug", SIZE, 1, material=material)
    layer = rug.data.uv_layers.new(name="UVMap")
    xy = build.corner_positions(rug)[:, :2]
    layer.uv.foreach_set("vector", (xy / SIZE + 0.5).astype(np.float32).ravel())
    return rug


def _pixels(image):
    W, H = image.size
    px = np.empty(W * H * 4, np.float32)
    image.pixels.foreach_get(px)
    return px.reshape(H, W, 4)[..., :3]


def _points_on(ob, n, seed=0):
    """n random points on the mesh's loop triangles: (UV on 'UVMap', UV on RadiosityUV)."""
    me = ob.data
    me.calc_loop_triangles()
    loops = np.empty(len(me.loop_triangles) * 3, np.int64)
    me.loop_triangles.foreach_get("loops", loops)
    loops = loops.reshape(-1, 3)
    rng = np.random.default_rng(seed)
    tri = rng.integers(0, len(loops), n)
    a, b = rng.random(n), rng.random(n)
    flip = a + b > 1
    a[flip], b[flip] = 1 - a[flip], 1 - b[flip]
    bary = np.column_stack([1 - a - b, a, b])
    out = []
    for name in ("UVMap", lmb.UV_NAME):
        uv = lmb.read_uv(me, name).astype(np.float64)[loops[tri]]      # (n,3,2)
        out.append(np.einsum("nk,nkd->nd", bary, uv))
    return out


def _bake(tmp_path, name, **kw):
    report = bake.run_bake(bpy.context.scene, quality="draft", target="LIGHTMAP", lightmap_dir=str(tmp_path / name),
                           texel_density=DENSITY, **kw)
    return {r["object"]: r for r in report.stats["lightmaps"]}


def test_the_radiance_lightmap_shows_the_texture_under_a_sun(build, tmp_path):
    build.light("Sun", "SUN", energy=SUN)
    image, rgb = _checker()
    rug = _rug(build, _image_material(build, "Rug", image))
    rec = _bake(tmp_path, "lm")["Rug"]
    lm = _pixels(bpy.data.images[rec["image"]])
    H, W = lm.shape[:2]

    uv, luv = _points_on(rug, 4000)
    texel = lm[np.clip((luv[:, 1] * H).astype(int), 0, H - 1), np.clip((luv[:, 0] * W).astype(int), 0, W - 1)]
    albedo = rgb[np.clip((uv[:, 1] * N_TEXELS).astype(int), 0, N_TEXELS - 1),
                 np.clip((uv[:, 0] * N_TEXELS).astype(int), 0, N_TEXELS - 1)]
    # away from the checker's edges (a texel there averages both squares)
    f = uv * N_TEXELS
    inside = np.all(np.abs(f - np.round(f)) > 1.5 * N_TEXELS / (SIZE * DENSITY), axis=1)
    assert inside.sum() > 1000
    r = np.corrcoef(texel[inside].mean(axis=1), albedo[inside].mean(axis=1))[0, 1]
    assert r > 0.9, f"lightmap texels correlate {r:.3f} with the texture"
    r_all = np.corrcoef(texel.mean(axis=1), albedo.mean(axis=1))[0, 1]
    assert r_all > 0.8, f"lightmap texels correlate {r_all:.3f} with the texture (edges included)"
    # and the values: albedo x E / pi, where the sun is all the rug sees
    np.testing.assert_allclose(texel[inside], albedo[inside] * SUN / math.pi, rtol=0.02, atol=1e-4)


def test_irradiance_lightmaps_stay_free_of_the_texture(build, tmp_path):
    build.light("Sun", "SUN", energy=SUN)
    image, _rgb = _checker()
    _rug(build, _image_material(build, "Rug", image))
    rec = _bake(tmp_path, "irr", lightmap_content="irradiance")["Rug"]
    lm = _pixels(bpy.data.images[rec["image"]])
    covered = lm[lm.sum(axis=2) > 0]
    np.testing.assert_allclose(covered, SUN, rtol=0.02)      # the light arriving: the same everywhere


def test_a_white_texture_bakes_as_a_white_material(build, tmp_path):
    """A white image is the constant white: the rug's texels equal the untextured bake's, and the
    untextured wall's lightmap is untouched (bit for bit)."""
    build.light("Sun", "SUN", energy=3.0, rotation=(0.6, 0.3, 0.0))
    rug = _rug(build, build.material("Plain", base=(1.0, 1.0, 1.0)))
    build.mesh("Wall", [(-1, 1.5, 0), (1, 1.5, 0), (1, 1.5, 1.5), (-1, 1.5, 1.5)], [(0, 1, 2, 3)],
               [build.material("Wall", base=(0.7, 0.7, 0.7))])
    scene = bpy.context.scene
    scene.radiosity.lightmap_atlas = "OBJECT"      # an image each: the wall's holds nothing of the rug's
    plain = {n: _pixels(bpy.data.images[r["image"]]).copy() for n, r in _bake(tmp_path, "plain").items()}
    assert plain["Rug"].max() > 0 and plain["Wall"].max() > 0

    white = bpy.data.images.new("White", 4, 4, float_buffer=True)
    white.pixels.foreach_set(np.ones(4 * 4 * 4, np.float32))
    rug.data.materials[0] = _image_material(build, "WhiteImage", white)
    recs = _bake(tmp_path, "white")
    textured = {n: _pixels(bpy.data.images[r["image"]]) for n, r in recs.items()}
    np.testing.assert_allclose(textured["Rug"], plain["Rug"], rtol=1e-4, atol=1e-6)
    np.testing.assert_array_equal(textured["Wall"], plain["Wall"])


def _texels_at(ob, rec, n=4000):
    """(UV on 'UVMap', the lightmap texel under each of n random points of the mesh)."""
    lm = _pixels(bpy.data.images[rec["image"]])
    H, W = lm.shape[:2]
    uv, luv = _points_on(ob, n)
    return uv, lm[np.clip((luv[:, 1] * H).astype(int), 0, H - 1), np.clip((luv[:, 0] * W).astype(int), 0, W - 1)]


def test_radiance_over_irradiance_is_the_texture_in_uneven_light(build, tmp_path):
    """Under a lamp near one corner and beside a wall the light arriving varies several times over
    the rug; the radiance lightmap over the irradiance lightmap is the texture's albedo / pi."""
    build.light("Bulb", "POINT", location=(0.8, 0.8, 0.6), energy=40.0)
    build.mesh("Wall", [(-1, 1.2, 0), (1, 1.2, 0), (1, 1.2, 1.5), (-1, 1.2, 1.5)], [(0, 1, 2, 3)],
               [build.material("Wall", base=(0.7, 0.7, 0.7))])
    image, rgb = _checker()
    rug = _rug(build, _image_material(build, "Rug", image))
    uv, radiance = _texels_at(rug, _bake(tmp_path, "rad")["Rug"])
    uv2, irradiance = _texels_at(rug, _bake(tmp_path, "irr", lightmap_content="irradiance")["Rug"])
    assert np.array_equal(uv, uv2)
    albedo = rgb[np.clip((uv[:, 1] * N_TEXELS).astype(int), 0, N_TEXELS - 1),
                 np.clip((uv[:, 0] * N_TEXELS).astype(int), 0, N_TEXELS - 1)]
    f = uv * N_TEXELS
    inside = np.all(np.abs(f - np.round(f)) > 1.5 * N_TEXELS / (SIZE * DENSITY), axis=1)
    E = irradiance[inside].mean(axis=1)
    assert inside.sum() > 1000 and E.min() > 0
    assert np.percentile(E, 95) > 3 * np.percentile(E, 5), "the light is not uneven over the rug"
    ratio = np.pi * radiance[inside] / irradiance[inside]
    r = np.corrcoef(ratio.mean(axis=1), albedo[inside].mean(axis=1))[0, 1]
    assert r > 0.9, f"radiance / irradiance correlates {r:.3f} with the texture"
    np.testing.assert_allclose(ratio, albedo[inside], rtol=0.05)

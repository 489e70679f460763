"""The outputs show the texture: a textured surface's `Radiosity` colour attribute holds, at each
corner, the texture's albedo there x the irradiance / pi (plus what it emits), not one colour per face."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from checker_texture import checker, image_material  # noqa: E402
from addon import bake, extract  # noqa: E402

DARK, LIGHT = np.array([0.1, 0.1, 0.1]), np.array([0.8, 0.6, 0.4])
N_TEXELS = 20           # the checker: 20 x 20 texels over the rug
N_FACES = 12            # the rug: 12 x 12 quads, so a face covers 1.67 texels a side (its average is grey)
UV_SHIFT = 0.013        # keeps every corner off a texel edge


def _checker():
    return checker(N_TEXELS, DARK, LIGHT)


def _image_material(build, name, image):
    return image_material(build, name, image)


def _uv(build, ob, size=2.0):
    """UVs laying the rug's x, y onto [0, 1]^2 (shifted a little); returns the UV of each corner."""
    layer = ob.data.uv_layers.new(name="UVMap")
    uv = (build.corner_positions(ob)[:, :2] / size + 0.5) + UV_SHIFT
    layer.uv.foreach_set("vector", uv.ravel())
    return uv


def _texture_at(rgb, uv):
    # the Closest lookup Cycles makes (the image repeats), written out independently of the add-on
    x = np.mod(np.floor(uv[:, 0] * N_TEXELS).astype(int), N_TEXELS)
    y = np.mod(np.floor(uv[:, 1] * N_TEXELS).astype(int), N_TEXELS)
    return rgb[y, x]


def test_corner_colours_show_the_texture_under_a_sun(build):
    build.light("Sun", "SUN", energy=2.0)
    image, rgb = _checker()
    mat, _bsdf = _image_material(build, "Rug", image)
    rug = build.grid("Rug", 2.0, N_FACES, material=mat)
    uv = _uv(build, rug)
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    colours = build.corner_colors(rug)
    albedo = _texture_at(rgb, uv)
    r = np.corrcoef(colours.mean(axis=1), albedo.mean(axis=1))[0, 1]
    assert r > 0.9, f"corner colours correlate {r:.3f} with the texture"
    # and the values themselves: the rug sees only the black sky, so albedo x E / pi everywhere
    np.testing.assert_allclose(colours, albedo * 2.0 / math.pi, rtol=0.02, atol=1e-4)


def test_a_textured_emitter_adds_its_emission(build):
    build.light("Sun", "SUN", energy=2.0)
    image, rgb = _checker()
    mat, bsdf = _image_material(build, "Glow", image)
    bsdf.inputs["Emission Color"].default_value = (0.3, 0.2, 0.1, 1.0)
    bsdf.inputs["Emission Strength"].default_value = 1.0
    rug = build.grid("Rug", 2.0, N_FACES, material=mat)
    uv = _uv(build, rug)
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    expected = _texture_at(rgb, uv) * 2.0 / math.pi + np.array([0.3, 0.2, 0.1])
    np.testing.assert_allclose(build.corner_colors(rug), expected, rtol=0.02, atol=1e-4)


def test_a_white_texture_bakes_as_a_white_material(build):
    """A white image is the constant white: the textured corners equal the untextured bake, and the
    untextured wall beside them is untouched (bit for bit)."""
    build.light("Sun", "SUN", energy=3.0, rotation=(0.6, 0.3, 0.0))
    plain = build.material("Plain", base=(1.0, 1.0, 1.0))
    rug = build.grid("Rug", 2.0, 6, material=plain)
    _uv(build, rug)
    wall = build.mesh("Wall", [(-1, 1, 0), (1, 1, 0), (1, 1, 1.5), (-1, 1, 1.5)], [(0, 1, 2, 3)],   # facing the rug and the sun
                      [build.material("Wall", base=(0.7, 0.7, 0.7))])
    scene = bpy.context.scene
    bake.run_bake(scene, quality="draft", target="VERTEX")
    rug_plain, wall_plain = build.corner_colors(rug).copy(), build.corner_colors(wall).copy()
    assert rug_plain.max() > 0 and wall_plain.max() > 0

    white = bpy.data.images.new("White", 4, 4, float_buffer=True)
    white.pixels.foreach_set(np.ones(4 * 4 * 4, np.float32))
    textured, _bsdf = _image_material(build, "WhiteImage", white)
    rug.data.materials[0] = textured
    ex = extract.extract(scene, bpy.context.evaluated_depsgraph_get())
    assert next(c for c in ex.chunks if c.name == "Rug").albedo is not None   # the textured path is taken
    extract.discard_copy_meshes(ex.chunks)
    bake.run_bake(scene, quality="draft", target="VERTEX")
    np.testing.assert_allclose(build.corner_colors(rug), rug_plain, rtol=1e-5, atol=1e-7)
    np.testing.assert_array_equal(build.corner_colors(wall), wall_plain)

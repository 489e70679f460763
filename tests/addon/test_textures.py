"""Albedo per face: image textures (and the base colour through Mix nodes and a Mapping node) are
sampled where they land on each face, for the solver; procedural textures are averaged with a
warning naming the material and the node."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import albedo, bake, extract, rc  # noqa: E402

RED, GREEN, BLUE, WHITE = (0.8, 0.1, 0.1), (0.1, 0.7, 0.1), (0.1, 0.1, 0.6), (0.9, 0.9, 0.9)


def _extract():
    return extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())


def _image(name, rows, float_buffer=True):
    """An image from rows of RGB (bottom row first, as Blender stores pixels)."""
    rows = np.asarray(rows, np.float32)
    h, w = rows.shape[:2]
    img = bpy.data.images.new(name, w, h, float_buffer=float_buffer)
    rgba = np.concatenate([rows, np.ones((h, w, 1), np.float32)], axis=2)
    img.pixels.foreach_set(rgba.ravel())
    return img


def _textured(build, name, image, interpolation="Closest", through=None):
    """A Principled material whose base colour is `image` on the UV map (through(tree, tex, bsdf)
    may put nodes between)."""
    mat = build.material(name)
    tree = mat.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, interpolation
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    if through is None:
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        through(tree, tex, bsdf)
    return mat, tex


def _uv_from_xy(ob, name="UVMap", size=2.0, scale=1.0):
    """A UV map that lays the object's x, y (centred square of `size`) onto [0, scale]^2."""
    me = ob.data
    layer = me.uv_layers.new(name=name)
    co = np.empty(len(me.vertices) * 3)
    me.vertices.foreach_get("co", co)
    cv = np.empty(len(me.loops), np.int64)
    me.loops.foreach_get("vertex_index", cv)
    uv = (co.reshape(-1, 3)[cv, :2] / size + 0.5) * scale
    layer.uv.foreach_set("vector", uv.ravel())
    return layer


def _per_poly(ex, name):
    c = next(c for c in ex.chunks if c.name == name)
    refl = ex.face_reflectance[c.faces.start:c.faces.stop]
    out = {}
    for i, p in enumerate(c.tri_poly):
        out.setdefault(int(p), []).append(refl[i])
    return {p: np.mean(v, axis=0) for p, v in out.items()}, c


def test_image_texture_gives_each_face_the_texels_under_it(build):
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Quads", [[RED, GREEN], [BLUE, WHITE]])
    mat, _tex = _textured(build, "Rug", image)
    rug = build.grid("Rug", 2.0, 2, material=mat)     # 2 x 2 quads, one texel each
    _uv_from_xy(rug)
    ex = _extract()
    per, c = _per_poly(ex, "Rug")
    # quad 0 is at -x -y (texel 0, 0), quad 1 at +x -y, quad 2 at -x +y, quad 3 at +x +y
    np.testing.assert_allclose(per[0], RED, atol=1e-6)
    np.testing.assert_allclose(per[1], GREEN, atol=1e-6)
    np.testing.assert_allclose(per[2], BLUE, atol=1e-6)
    np.testing.assert_allclose(per[3], WHITE, atol=1e-6)
    np.testing.assert_allclose(ex.scene.face_reflectance, ex.face_reflectance)   # what the core gets
    assert any(line.startswith("Image textures sampled per face") and "'Rug'" in line and "'Quads'" in line
               for line in ex.lines)
    # the material itself holds the texture's average (what a material-level reader would see)
    mid = int(c.tri_material[0])
    np.testing.assert_allclose(ex.scene.materials[mid].reflectance, np.mean([RED, GREEN, BLUE, WHITE], axis=0),
                               atol=1e-6)


def test_the_solver_lights_each_face_with_its_own_albedo(build):
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Halves", [[RED, BLUE]])
    mat, _tex = _textured(build, "Halves", image)
    floor = build.grid("Floor", 2.0, 2, material=mat)
    _uv_from_xy(floor)
    bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    values = build.corner_colors(floor)
    x = build.corner_positions(floor)[:, 0]
    # away from the middle, each half shows its own albedo x E / pi (it sees only the black sky)
    np.testing.assert_allclose(values[x < -0.5], np.broadcast_to(np.array(RED) * 2.0 / math.pi, (int((x < -0.5).sum()), 3)),
                               rtol=0.02)
    np.testing.assert_allclose(values[x > 0.5], np.broadcast_to(np.array(BLUE) * 2.0 / math.pi, (int((x > 0.5).sum()), 3)),
                               rtol=0.02)


def test_base_colour_through_a_multiply_node(build):
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Quads", [[RED, GREEN], [BLUE, WHITE]])
    tint = (0.5, 1.0, 0.25)

    def multiply(tree, tex, bsdf):
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type, mix.blend_type = "RGBA", "MULTIPLY"
        mix.inputs[0].default_value = 1.0
        tree.links.new(tex.outputs["Color"], mix.inputs[6])
        mix.inputs[7].default_value = (*tint, 1.0)
        tree.links.new(mix.outputs[2], bsdf.inputs["Base Color"])

    mat, _tex = _textured(build, "Tinted", image, through=multiply)
    ob = build.grid("Rug", 2.0, 2, material=mat)
    _uv_from_xy(ob)
    per, _c = _per_poly(_extract(), "Rug")
    for p, colour in enumerate((RED, GREEN, BLUE, WHITE)):
        np.testing.assert_allclose(per[p], np.array(colour) * tint, atol=1e-6)


def test_a_mix_of_two_images_and_a_mapping_node(build):
    build.light("Sun", "SUN", energy=2.0)
    a = _image("A", [[RED, GREEN], [BLUE, WHITE]])
    b = _image("B", [[WHITE]])

    def mix_half(tree, tex, bsdf):
        coords = tree.nodes.new("ShaderNodeTexCoord")
        mapping = tree.nodes.new("ShaderNodeMapping")
        mapping.inputs["Scale"].default_value = (2.0, 2.0, 1.0)      # the image repeats twice
        tree.links.new(coords.outputs["UV"], mapping.inputs["Vector"])
        tree.links.new(mapping.outputs["Vector"], tex.inputs["Vector"])
        other = tree.nodes.new("ShaderNodeTexImage")
        other.image = b
        mix = tree.nodes.new("ShaderNodeMix")
        mix.data_type, mix.blend_type = "RGBA", "MIX"
        mix.inputs[0].default_value = 0.25
        tree.links.new(tex.outputs["Color"], mix.inputs[6])
        tree.links.new(other.outputs["Color"], mix.inputs[7])
        tree.links.new(mix.outputs[2], bsdf.inputs["Base Color"])

    mat, _tex = _textured(build, "Mixed", a, through=mix_half)
    ob = build.grid("Tiles", 2.0, 4, material=mat)     # 4 x 4 quads: the 2 x 2 image twice each way
    _uv_from_xy(ob)
    per, _c = _per_poly(_extract(), "Tiles")
    pattern = [[RED, GREEN], [BLUE, WHITE]]
    for p in range(16):
        i, j = p % 4, p // 4
        expected = 0.75 * np.array(pattern[j % 2][i % 2]) + 0.25 * np.array(WHITE)
        np.testing.assert_allclose(per[p], expected, atol=1e-6)


def test_a_face_over_many_texels_gets_their_average(build):
    build.light("Sun", "SUN", energy=2.0)
    rng = np.random.default_rng(7)
    rows = rng.uniform(0.05, 0.95, (16, 16, 3))
    mat, _tex = _textured(build, "Noise", _image("Random", rows), interpolation="Linear")
    ob = build.grid("Plate", 2.0, 1, material=mat)
    _uv_from_xy(ob)
    per, _c = _per_poly(_extract(), "Plate")
    np.testing.assert_allclose(per[0], rows.reshape(-1, 3).mean(axis=0), atol=0.03)
    assert not np.allclose(per[0], mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value[:3])


def test_a_named_uv_map_is_followed(build):
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Halves", [[RED, BLUE]])

    def by_name(tree, tex, bsdf):
        uvmap = tree.nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = "Flipped"
        tree.links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])

    mat, _tex = _textured(build, "Named", image, through=by_name)
    ob = build.grid("Floor", 2.0, 2, material=mat)
    _uv_from_xy(ob)                                    # the render map: red left, blue right
    flipped = ob.data.uv_layers.new(name="Flipped")
    uv = np.empty(len(ob.data.loops) * 2)
    ob.data.uv_layers["UVMap"].uv.foreach_get("vector", uv)
    uv = uv.reshape(-1, 2)
    uv[:, 0] = 1.0 - uv[:, 0]
    flipped.uv.foreach_set("vector", uv.ravel())
    per, _c = _per_poly(_extract(), "Floor")
    np.testing.assert_allclose(per[0], BLUE, atol=1e-6)           # the left quad, on the flipped map
    np.testing.assert_allclose(per[1], RED, atol=1e-6)


def test_byte_images_are_decoded_from_srgb(build):
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Byte", [[(0.5, 0.5, 0.5)]], float_buffer=False)
    mat, _tex = _textured(build, "Byte", image)
    ob = build.grid("Floor", 2.0, 1, material=mat)
    _uv_from_xy(ob)
    per, _c = _per_poly(_extract(), "Floor")
    np.testing.assert_allclose(per[0], albedo.srgb_to_linear(np.full(3, 128 / 255)), atol=2e-3)


def test_a_procedural_texture_is_averaged_with_a_warning_naming_it(build):
    build.light("Sun", "SUN", energy=2.0)
    mat = build.material("Marble", base=(0.3, 0.4, 0.5))
    tree = mat.node_tree
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.name = "Veins"
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    tree.links.new(noise.outputs["Color"], bsdf.inputs["Base Color"])
    build.grid("Floor", 2.0, 1, material=mat)
    ex = _extract()
    per, _c = _per_poly(ex, "Floor")
    np.testing.assert_allclose(per[0], (0.3, 0.4, 0.5), atol=1e-6)
    assert any("'Marble'" in w and "'Veins'" in w and "procedural" in w for w in ex.warnings)
    assert ex.scene.face_reflectance is None


def test_a_mesh_without_uv_map_averages_with_a_warning(build):
    build.light("Sun", "SUN", energy=2.0)
    mat, _tex = _textured(build, "Rug", _image("Halves", [[RED, BLUE]]))
    build.grid("Floor", 2.0, 2, material=mat)       # no UV map
    ex = _extract()
    per, _c = _per_poly(ex, "Floor")
    for p in range(4):
        np.testing.assert_allclose(per[p], 0.5 * (np.array(RED) + np.array(BLUE)), atol=1e-6)
    assert any("'Floor'" in w and "'Rug'" in w and "no UV map" in w for w in ex.warnings)


def test_albedo_at_points_for_the_outputs(build):
    # the outputs (per texel, per corner) can read the texture itself, not only each face's average
    build.light("Sun", "SUN", energy=2.0)
    image = _image("Halves", [[RED, BLUE]])
    mat, _tex = _textured(build, "Halves", image)
    ob = build.grid("Plate", 2.0, 1, material=mat)     # one quad over both texels
    _uv_from_xy(ob)
    _per, c = _per_poly(_extract(), "Plate")
    uv = c.albedo.tri_uv[albedo.RENDER_UV]
    # a point at u = 0.25 and one at u = 0.75 on the first triangle
    tri = np.array([0, 0])
    targets = np.array([[0.25, 0.5], [0.75, 0.5]])
    t = uv[0]
    m = np.array([[t[1, 0] - t[0, 0], t[2, 0] - t[0, 0]], [t[1, 1] - t[0, 1], t[2, 1] - t[0, 1]]])
    ab = np.linalg.solve(m, (targets - t[0]).T).T
    bary = np.column_stack([1 - ab.sum(axis=1), ab])
    inside = np.all(bary >= 0, axis=1)
    got = c.albedo.at(tri[inside], bary[inside])
    expected = np.array([RED, BLUE])[inside]
    np.testing.assert_allclose(got, expected, atol=1e-6)


def test_core_face_reflectance_is_checked():
    s = rc.Scene()
    m = s.add_material(reflectance=(0.5, 0.5, 0.5))
    glass = s.add_material(reflectance=(0.1, 0.1, 0.1), transmittance=(0.8, 0.8, 0.8))
    s.add_mesh([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1, 2), (0, 2, 3)], material=[m, glass])
    with pytest.raises(rc.RadiosityError, match=r"shape \(2, 3\)"):
        s.set_face_reflectance(np.zeros((3, 3)))
    with pytest.raises(rc.RadiosityError, match="face 1: reflectance"):
        s.set_face_reflectance([(0.5, 0.5, 0.5), (1.0, 0.2, 0.2)])
    with pytest.raises(rc.RadiosityError, match="face 1: .*transmittance exceeds 1"):
        s.set_face_reflectance([(0.5, 0.5, 0.5), (0.3, 0.1, 0.1)])
    s.set_face_reflectance([(0.9, 0.1, 0.1), (0.1, 0.1, 0.1)])
    assert s.face_reflectance.shape == (2, 3)


def test_a_missing_named_uv_map_is_said(build):
    build.light("Sun", "SUN", energy=2.0)

    def by_name(tree, tex, bsdf):
        uvmap = tree.nodes.new("ShaderNodeUVMap")
        uvmap.uv_map = "Detail"
        tree.links.new(uvmap.outputs["UV"], tex.inputs["Vector"])
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])

    mat, _tex = _textured(build, "Rug", _image("Halves", [[RED, BLUE]]), through=by_name)
    ob = build.grid("Floor", 2.0, 2, material=mat)
    _uv_from_xy(ob)                                    # 'UVMap' only
    ex = _extract()
    assert any("'Floor'" in w and "'Rug'" in w and "no UV map 'Detail'" in w for w in ex.warnings)


def test_an_emission_texture_is_averaged_and_said(build):
    build.light("Sun", "SUN", energy=2.0)

    def on_emission(tree, tex, bsdf):
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Emission Color"])
        bsdf.inputs["Emission Strength"].default_value = 2.0

    mat, _tex = _textured(build, "Screen", _image("Halves", [[RED, BLUE]]), through=on_emission)
    ob = build.grid("Panel", 2.0, 2, material=mat)
    _uv_from_xy(ob)
    ex = _extract()
    c = next(c for c in ex.chunks if c.name == "Panel")
    np.testing.assert_allclose(ex.face_emission[c.faces.start], (np.array(RED) + np.array(BLUE)), atol=1e-6)
    assert any("'Screen'" in w and "'Emission Color'" in w and "averaged" in w for w in ex.warnings)

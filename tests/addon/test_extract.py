"""Blender scene -> core scene: what is in it, with which materials and sides, and what is reported."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, extract  # noqa: E402


def _extract(**kw):
    return extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get(), **kw)


def _chunk(ex, name):
    return next(c for c in ex.chunks if c.name == name)


def _sun():
    data = bpy.data.lights.new("Sun", "SUN")
    ob = bpy.data.objects.new("Sun", data)
    bpy.context.scene.collection.objects.link(ob)
    return ob


def test_modifiers_and_world_transform_are_applied(build):
    _sun()
    ob = build.grid("Floor", 2.0, 1)
    ob.location = (0.0, 0.0, 5.0)
    arr = ob.modifiers.new("Array", "ARRAY")
    arr.count = 3
    ex = _extract()
    c = _chunk(ex, "Floor")
    assert len(c.tris) == 3 * 2  # three quads after the array, two triangles each
    assert np.allclose(c.world[:, 2], 5.0)
    assert c.world[:, 0].max() == pytest.approx(5.0)  # 3 copies of a 2 m plane starting at -1
    assert not c.same_topology


def test_instances_are_placed_and_each_gets_a_baked_copy(build):
    _sun()
    col = bpy.data.collections.new("Props")
    bpy.context.scene.collection.children.link(col)
    cube = build.cube("Crate", (0, 0, 0.5), 0.5)
    bpy.context.scene.collection.objects.unlink(cube)
    col.objects.link(cube)
    for i in range(2):
        e = bpy.data.objects.new(f"Inst{i}", None)
        e.instance_type = "COLLECTION"
        e.instance_collection = col
        e.location = (3.0 * (i + 1), 0, 0)
        bpy.context.scene.collection.objects.link(e)
    build.grid("Floor", 20.0, 2)
    ex = _extract()
    crates = [c for c in ex.chunks if c.object_name == "Crate"]
    assert len(crates) == 3  # the original and two instances, each in its own place
    assert sorted(c.world[:, 0].min() for c in crates) == pytest.approx([-0.5, 2.5, 5.5])
    assert all(c.writable for c in crates)
    assert sorted(c.copy_name for c in crates if c.copy) == ["Crate.0 (baked)", "Crate.1 (baked)"]
    assert sorted(c.instancer for c in crates if c.copy) == ["Inst0", "Inst1"]
    assert ex.counts["instances"] == 2


def test_hidden_and_excluded_objects_are_left_out(build):
    _sun()
    build.grid("Visible", 1.0, 1)
    build.grid("NoRender", 1.0, 1).hide_render = True
    build.grid("Hidden", 1.0, 1).hide_set(True)
    off = build.grid("Unincluded", 1.0, 1)
    off.radiosity.include = False
    col = bpy.data.collections.new("Excluded")
    bpy.context.scene.collection.children.link(col)
    ex_ob = build.grid("InExcluded", 1.0, 1)
    bpy.context.scene.collection.objects.unlink(ex_ob)
    col.objects.link(ex_ob)
    bpy.context.view_layer.layer_collection.children["Excluded"].exclude = True
    outer = bpy.data.collections.new("NotRendered")
    bpy.context.scene.collection.children.link(outer)
    inner = bpy.data.collections.new("Nested")
    outer.children.link(inner)
    outer.hide_render = True
    nested = build.grid("InNotRendered", 1.0, 1)
    bpy.context.scene.collection.objects.unlink(nested)
    inner.objects.link(nested)
    ex = _extract()
    # a render shows the eye-hidden object (tests/addon/test_visibility.py has the other cases)
    assert sorted(c.name for c in ex.chunks) == ["Hidden", "Visible"]
    assert any(line.startswith("Left out (disabled in renders): 'NoRender'") for line in ex.lines)
    assert any(line.startswith("Left out (in collections disabled in renders): 'InNotRendered'") for line in ex.lines)


def test_materials_per_face(build):
    _sun()
    red = build.material("Red", base=(0.8, 0.1, 0.1), Metallic=1.0)
    glow = build.material("Glow", base=(0.2, 0.2, 0.2), emission=(1.0, 0.5, 0.25), strength=4.0)
    white = build.material("TooWhite", base=(1.0, 1.0, 1.0))
    emit = bpy.data.materials.new("EmissionShader")
    if emit.node_tree is None:
        emit.use_nodes = True
    nodes = emit.node_tree.nodes
    out = next(n for n in nodes if n.type == "OUTPUT_MATERIAL")
    for n in [n for n in nodes if n.type != "OUTPUT_MATERIAL"]:
        nodes.remove(n)
    em = nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (0.0, 1.0, 0.0, 1.0)
    em.inputs["Strength"].default_value = 3.0
    emit.node_tree.links.new(em.outputs[0], out.inputs["Surface"])

    verts = [(x, y, 0) for y in (0, 1) for x in range(5)]
    faces = [(i, i + 1, i + 6, i + 5) for i in range(4)]
    build.mesh("Strip", verts, faces, [red, glow, white, emit], material_index=[0, 1, 2, 3])
    ex = _extract()
    c = _chunk(ex, "Strip")
    refl = ex.face_reflectance[c.faces.start:c.faces.stop]
    emis = ex.face_emission[c.faces.start:c.faces.stop]
    per_poly = {int(p): (refl[i], emis[i]) for i, p in enumerate(c.tri_poly)}
    assert [ex.face_source(f) for f in c.faces] == [("Strip", int(p)) for p in c.tri_poly]
    assert sorted(set(int(p) for p in c.tri_poly)) == [0, 1, 2, 3]
    assert np.allclose(per_poly[0][0], (0.8, 0.1, 0.1)) and np.allclose(per_poly[0][1], 0)
    assert np.allclose(per_poly[1][0], 0.2) and np.allclose(per_poly[1][1], (4.0, 2.0, 1.0))
    assert np.allclose(per_poly[2][0], extract.MAX_REFLECTANCE)
    assert np.allclose(per_poly[3][0], 0) and np.allclose(per_poly[3][1], (0.0, 3.0, 0.0))
    assert any("'TooWhite'" in w and "clamped" in w for w in ex.warnings)
    assert "Radiosity is diffuse only: metallic and specular are ignored" in ex.lines   # a note, always
    metallic = [w for w in ex.warnings if w.startswith("Metallic is set in")]         # a warning: it renders so
    assert len(metallic) == 1 and "'Red'" in metallic[0]


def test_image_texture_is_averaged(build):
    _sun()
    img = bpy.data.images.new("Checker", 2, 2, float_buffer=True)
    img.pixels.foreach_set(np.array([1, 0, 0, 1, 0, 0, 1, 1, 1, 0, 0, 1, 0, 0, 1, 1], np.float32))
    mat = build.material("Textured")
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
    mat.node_tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    build.grid("Floor", 1.0, 1, material=mat)
    ex = _extract()
    assert np.allclose(ex.face_reflectance[0], (0.5, 0.0, 0.5), atol=1e-6)


def test_sides_closed_solids_are_one_sided_unless_something_is_inside(build):
    _sun()
    build.cube("Solid", (0, 0, 0), 1.0)
    build.cube("Shell", (5, 0, 0), 1.0)
    build.cube("Inner", (5, 0, 0), 0.2)  # inside Shell: Shell's inside is seen, so it stays two-sided
    build.grid("Plane", 1.0, 1).location = (0, 5, 0)
    build.box_room("Room").location = (20, 0, 0)  # closed, but facing inward: a room, two-sided
    ex = _extract()
    sides = {c.name: c.two_sided for c in ex.chunks}
    assert sides == {"Solid": False, "Shell": True, "Inner": False, "Plane": True, "Room": True}
    assert any(line.startswith("Sides:") and "'Solid'" in line for line in ex.lines)


def test_light_inside_a_closed_solid_keeps_it_two_sided(build):
    build.cube("Lantern", (0, 0, 0), 1.0)
    build.light("Bulb", "POINT", location=(0, 0, 0), energy=10.0)
    assert _chunk(_extract(), "Lantern").two_sided


def test_area_light_becomes_one_sided_emitter(build):
    build.grid("Floor", 4.0, 2)
    build.light("Panel", "AREA", location=(0, 0, 2), energy=60.0, shape="RECTANGLE", size=2.0, size_y=0.5)
    ex = _extract()
    c = _chunk(ex, "area light Panel")
    assert not c.two_sided and not c.writable
    emis = ex.face_emission[c.faces.start:c.faces.stop]
    assert np.allclose(emis, 60.0 / (math.pi * 1.0))
    p = c.world[c.tris]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (n[:, 2] < 0).all()  # front = the light's -Z, towards the floor


def test_area_light_lets_room_light_through_as_in_cycles(build):
    """A Cycles light is no surface: light from the room passes it. So the ceiling 1 cm above a 1 m
    area light receives the room's reflected light as the ceiling beside it does (an opaque
    emitter would shadow it and swallow what falls on it: with it, the interior's area light came
    out 2.4 % darker than Cycles, 1.4 % now; benchmarks/results/lightmap_cycles_interior_by_light.txt)."""
    import radiosity_core as rc
    build.box_room("Room")
    build.light("Panel", "AREA", location=(2.0, 2.0, 2.99), energy=200.0, size=1.0)
    ex = _extract()
    r = rc.solve(ex.scene, rc.Settings.preset("draft"))
    m = r._model
    d = m.disc
    c = d.e_centroid / m.scale + m.centre
    room = _chunk(ex, "Room")
    ceiling = np.isin(d.e_face, np.arange(room.faces.start, room.faces.stop)) & (np.abs(c[:, 2] - 3.0) < 1e-6) \
        & (d.e_side > 0)
    off = np.max(np.abs(c[:, :2] - 2.0), axis=1)
    L = r.element_radiance[:, 0]
    above, beside = L[ceiling & (off < 0.45)], L[ceiling & (off > 0.55) & (off < 1.0)]
    assert above.size and beside.size and above.min() > 0
    assert abs(above.mean() / beside.mean() - 1) < 0.15


def test_world_colour_is_the_sky(build):
    build.grid("Floor", 1.0, 1)
    build.world((0.2, 0.4, 0.8), 2.0)
    ex = _extract()
    assert "sky radiance (0.4, 0.8, 1.6)" in ex.lines[0]


def test_shadow_only_casts_but_receives_nothing(build):
    _sun()
    floor = build.grid("Floor", 4.0, 2, material=build.material("Grey"))
    blocker = build.grid("Blocker", 1.0, 1, material=build.material("Grey"))
    blocker.location = (0, 0, 1)
    blocker.radiosity.role = "SHADOW_ONLY"
    ex = _extract()
    c = _chunk(ex, "Blocker")
    assert not c.writable and np.allclose(ex.face_reflectance[c.faces.start:c.faces.stop], 0)
    bake.run_bake(bpy.context.scene, quality="draft")
    assert "Radiosity" not in blocker.data.color_attributes
    assert "Radiosity" in floor.data.color_attributes


def test_selected_only_writes_selected_but_lights_with_all(build):
    _sun()
    a = build.grid("A", 1.0, 1)
    b = build.grid("B", 1.0, 1)
    b.location = (3, 0, 0)
    a.select_set(True)
    b.select_set(False)
    ex = _extract(selected_only=True)
    assert [c.name for c in ex.chunks if c.writable] == ["A"] and len(ex.chunks) == 2


def test_shared_mesh_is_made_single_user(build):
    _sun()
    a = build.grid("A", 1.0, 1)
    b = build.grid("B", 1.0, 1)
    b.data = a.data
    b.location = (3, 0, 0)
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert a.data != b.data
    assert "Radiosity" in a.data.color_attributes and "Radiosity" in b.data.color_attributes
    assert any("single-user" in line and "'B'" in line for line in report.lines)


def test_topology_changing_modifier_asks_for_a_baked_copy_of_the_evaluated_mesh(build):
    _sun()
    ob = build.grid("Floor", 2.0, 2)
    ob.modifiers.new("Sub", "SUBSURF").levels = 1
    c = _chunk(_extract(), "Floor")
    assert c.copy and c.writable and not c.own_data and c.copy_name == "Floor (baked)"
    assert len(c.copy_mesh.loops) == len(c.world) == 4 * 4 * 4   # 16 quads after one subdivision
    assert len(ob.data.loops) == 16


def test_geometry_node_instances_are_placed(build):
    _sun()
    piece = build.cube("Piece", (0, 0, 10), 0.25)
    scatter = build.grid("Scatter", 4.0, 1)
    ng = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gi, go = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    points, inst, info = (ng.nodes.new(t) for t in
                          ("GeometryNodeMeshToPoints", "GeometryNodeInstanceOnPoints", "GeometryNodeObjectInfo"))
    info.inputs["Object"].default_value = piece
    ng.links.new(gi.outputs[0], points.inputs["Mesh"])
    ng.links.new(points.outputs["Points"], inst.inputs["Points"])
    ng.links.new(info.outputs["Geometry"], inst.inputs["Instance"])
    ng.links.new(inst.outputs["Instances"], go.inputs[0])
    scatter.modifiers.new("GN", "NODES").node_group = ng
    ex = _extract()
    placed = sorted(tuple(np.round(c.world.mean(axis=0), 6)) for c in ex.chunks if c.instance)
    # One cube on each corner of the plane (the cube mesh itself sits 10 m up).
    assert placed == [(-2, -2, 10), (-2, 2, 10), (2, -2, 10), (2, 2, 10)]
    assert [c.name for c in ex.chunks if c.writable and not c.copy] == ["Piece"]
    assert sorted(c.copy_name for c in ex.chunks if c.copy) == [f"Scatter.{k} (baked)" for k in range(4)]
    assert ex.replaced == ["Scatter"]


def test_text_and_curves_are_extracted_once_for_a_baked_copy(build):
    _sun()
    build.grid("Floor", 4.0, 2)
    text = bpy.data.objects.new("Sign", bpy.data.curves.new("Sign", "FONT"))
    bpy.context.scene.collection.objects.link(text)
    curve = bpy.data.curves.new("Rail", "CURVE")
    curve.dimensions, curve.bevel_depth = "3D", 0.05
    spline = curve.splines.new("POLY")
    spline.points.add(1)
    spline.points[1].co = (2.0, 0.0, 0.0, 1.0)
    bpy.context.scene.collection.objects.link(bpy.data.objects.new("Rail", curve))
    ex = _extract()
    assert sorted(c.source for c in ex.chunks) == ["Floor", "Rail", "Sign"]   # not 'Sign (instance)' too
    for name in ("Sign", "Rail"):
        c = _chunk(ex, name)
        assert len(c.tris) > 0 and c.writable and c.copy and c.copy_name == f"{name} (baked)"
        assert len(c.copy_mesh.loops) == len(c.world)


def _two_quads(build, materials=(), material_index=None):
    verts = [(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0), (1, 1, 0), (2, 1, 0)]
    return build.mesh("Pair", verts, [(0, 1, 4, 3), (1, 2, 5, 4)], materials, material_index)


def test_sharp_edges_split_the_smooth_vertices(build):
    _sun()
    ob = _two_quads(build)
    c = _chunk(_extract(), "Pair")
    assert len(np.unique(c.corner_group)) == 6  # smooth: one core vertex per mesh vertex
    sharp = ob.data.attributes.new("sharp_edge", "BOOLEAN", "EDGE")
    values = np.zeros(len(ob.data.edges), bool)
    for e in ob.data.edges:
        values[e.index] = set(e.vertices) == {1, 4}  # the shared edge
    sharp.data.foreach_set("value", values)
    ob.data.update()
    c = _chunk(_extract(), "Pair")
    assert len(np.unique(c.corner_group)) == 8  # the two vertices of the sharp edge are split


def test_material_boundary_stays_sharp_in_the_attribute(build):
    build.light("Sun", "SUN", energy=2.0)
    dark, light = build.material("Dark", base=(0.2, 0.2, 0.2)), build.material("Light", base=(0.8, 0.8, 0.8))
    ob = _two_quads(build, [dark, light], [0, 1])
    bake.run_bake(bpy.context.scene, quality="draft")
    values = build.corner_colors(ob)[:, 0]
    poly_of_corner = np.repeat([0, 1], 4)
    np.testing.assert_allclose(values[poly_of_corner == 0], 0.2 * 2.0 / math.pi, rtol=0.02)
    np.testing.assert_allclose(values[poly_of_corner == 1], 0.8 * 2.0 / math.pi, rtol=0.02)


@pytest.mark.parametrize("scale", [0.01, 100.0])
def test_result_does_not_depend_on_scene_scale(build, scale):
    floor = build.grid("Floor", 4.0 * scale, 8, material=build.material("Grey", base=(0.5, 0.5, 0.5)))
    d = 2.0 * scale
    build.light("Point", "POINT", location=(0, 0, d), energy=100.0 * scale * scale, shadow_soft_size=0.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    pos = build.corner_positions(floor)
    centre = np.argmin(np.linalg.norm(pos, axis=1))
    # Power scaled with area keeps the irradiance under the lamp at 100 / (4 pi 2^2).
    assert build.corner_colors(floor)[centre, 0] == pytest.approx(0.5 * 100.0 / (16 * math.pi) / math.pi, rel=0.03)

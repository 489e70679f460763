"""The shipped scenes in blend_scenes/: opened with the real bpy module, checked against the
published Cornell box data and the scene descriptions in blend_scenes/README.md, and rebuilt
from blend_scenes/build.py to show the committed files are what the script makes."""

import json
import os
import subprocess
import sys

import bpy
import numpy as np
import pytest
import zstandard
from mathutils import Vector

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SCENES_DIR = os.path.join(REPO, "blend_scenes")
BUILD = os.path.join(SCENES_DIR, "build.py")
CORNELL_JSON = os.path.join(SCENES_DIR, "data", "cornell_box.json")  # blend_scenes/data/README.md
NAMES = ("cornell_box", "ray_rad_room", "interior")
MM = 1e-4  # 0.1 mm in metres


def open_blend(path):
    bpy.ops.wm.open_mainfile(filepath=path, use_scripts=False)
    return bpy.context.scene


def shipped(name):
    return open_blend(os.path.join(SCENES_DIR, name + ".blend"))


@pytest.fixture(scope="module")
def cornell_ref():
    assert os.path.isfile(CORNELL_JSON), "the published Cornell data is missing: " + CORNELL_JSON
    with open(CORNELL_JSON, encoding="utf-8") as f:
        return json.load(f)


def polygons(obj):
    """World-space polygons of a mesh object: list of lists of Vector."""
    m = obj.matrix_world
    verts = obj.data.vertices
    return [[m @ verts[i].co for i in p.vertices] for p in obj.data.polygons]


def normal(poly):
    """Newell normal, normalised."""
    n = Vector((0.0, 0.0, 0.0))
    for i, p in enumerate(poly):
        q = poly[(i + 1) % len(poly)]
        n.x += (p.y - q.y) * (p.z + q.z)
        n.y += (p.z - q.z) * (p.x + q.x)
        n.z += (p.x - q.x) * (p.y + q.y)
    return n.normalized()


def area(poly):
    s = Vector((0.0, 0.0, 0.0))
    for i in range(1, len(poly) - 1):
        s += (poly[i] - poly[0]).cross(poly[i + 1] - poly[0])
    return s.length / 2.0


def centroid(poly):
    return sum(poly, Vector((0.0, 0.0, 0.0))) / len(poly)


def max_offplane(poly):
    n, c = normal(poly), centroid(poly)
    return max(abs((p - c).dot(n)) for p in poly)


def principled_node(mat):
    """The Principled BSDF that feeds the material output's Surface."""
    assert mat.node_tree is not None, mat.name + " is not node-based"
    out = [n for n in mat.node_tree.nodes if n.type == "OUTPUT_MATERIAL"]
    assert len(out) == 1, mat.name
    links = out[0].inputs["Surface"].links
    assert len(links) == 1 and links[0].from_node.type == "BSDF_PRINCIPLED", mat.name
    return links[0].from_node


def base_color(mat):
    return tuple(principled_node(mat).inputs["Base Color"].default_value)[:3]


def radiance(mat):
    node = principled_node(mat)
    col = node.inputs["Emission Color"].default_value
    s = node.inputs["Emission Strength"].default_value
    return (col[0] * s, col[1] * s, col[2] * s)


def world_background(scene):
    nodes = scene.world.node_tree.nodes
    out = [n for n in nodes if n.type == "OUTPUT_WORLD"][0]
    bg = out.inputs["Surface"].links[0].from_node
    assert bg.type == "BACKGROUND"
    return tuple(bg.inputs["Color"].default_value)[:3], bg.inputs["Strength"].default_value


def mm_to_blender(p):
    """Our mapping of the published data (mm, y up) to Blender (m, Z up): +90 deg about X."""
    return Vector((p[0] / 1000.0, -p[2] / 1000.0, p[1] / 1000.0))


def same_points(got, want, tol=MM):
    """Every point of `want` is within tol of one of `got`, and vice versa."""
    return (all(min((g - w).length for g in got) <= tol for w in want)
            and all(min((g - w).length for w in want) <= tol for g in got))


def box_centre(objs):
    pts = [p for o in objs for poly in polygons(o) for p in poly]
    lo = Vector([min(p[i] for p in pts) for i in range(3)])
    hi = Vector([max(p[i] for p in pts) for i in range(3)])
    return (lo + hi) / 2.0


def closed_manifold(obj):
    """Every edge of the mesh is shared by exactly two faces (a closed solid)."""
    count = {}
    for p in obj.data.polygons:
        for e in p.edge_keys:
            count[e] = count.get(e, 0) + 1
    return bool(count) and all(v == 2 for v in count.values())


# ---------------------------------------------------------------------------------------------
# all scenes

@pytest.mark.parametrize("name", NAMES)
def test_file_is_in_a_format_blender_4_2_reads(name):
    # Blender 5.x writes a new file header that 4.2 to 4.4 cannot read at all, so the shipped
    # files are saved by 4.2 LTS (README.md says how). The header tells which wrote a file.
    with open(os.path.join(SCENES_DIR, name + ".blend"), "rb") as f:
        raw = f.read()
    if raw[:4] == b"\x28\xb5\x2f\xfd":  # zstd-compressed .blend
        raw = zstandard.ZstdDecompressor().stream_reader(raw).read(64)
    assert raw[:7] == b"BLENDER"
    assert raw[:12] == b"BLENDER-v402", "saved by %r, not Blender 4.2: rebuild with bpy 4.2 LTS" % raw[:17]


@pytest.mark.parametrize("name", NAMES)
def test_scene_settings_and_materials(name):
    scene = shipped(name)
    assert scene.render.engine == "CYCLES" and scene.cycles.device == "CPU"
    assert scene.unit_settings.system == "METRIC" and scene.unit_settings.scale_length == 1.0
    assert scene.camera is not None and scene.camera.type == "CAMERA"
    meshes = [o for o in scene.objects if o.type == "MESH"]
    assert meshes
    for o in meshes:
        assert len(o.material_slots) >= 1 and all(s.material for s in o.material_slots), o.name
        for s in o.material_slots:
            node = principled_node(s.material)
            assert node.inputs["Specular IOR Level"].default_value == 0.0  # ideal diffuse
            rho = base_color(s.material)
            assert all(0.0 <= r < 1.0 for r in rho), (s.material.name, rho)
        for poly in polygons(o):  # all faces planar and non-degenerate
            assert area(poly) > 1e-6
            assert max_offplane(poly) < 1e-6, o.name


# ---------------------------------------------------------------------------------------------
# Cornell box

CORNELL_OBJECTS = {
    "floor": "white", "ceiling": "white", "back_wall": "white", "left_wall_red": "red",
    "right_wall_green": "green", "short_block": "white", "tall_block": "white", "light": "light",
}
ROOM = ("floor", "ceiling", "back_wall", "left_wall_red", "right_wall_green")


def test_cornell_objects_and_materials(cornell_ref):
    scene = shipped("cornell_box")
    meshes = {o.name: o for o in scene.objects if o.type == "MESH"}
    assert set(meshes) == set(CORNELL_OBJECTS)
    assert [o.type for o in scene.objects if o.type not in ("MESH", "CAMERA")] == []  # no lamps
    tungsten = cornell_ref["rgb_sets"]["tungsten"]
    for name, mat_name in CORNELL_OBJECTS.items():
        mats = [s.material.name for s in meshes[name].material_slots]
        assert mats == [mat_name], name
    for mat_name in ("white", "red", "green"):
        assert np.allclose(base_color(bpy.data.materials[mat_name]), tungsten[mat_name], atol=1e-6)
    colour, _ = world_background(scene)
    assert colour == (0.0, 0.0, 0.0)


def test_cornell_geometry_matches_published_data(cornell_ref):
    geo = cornell_ref["geometry"]
    scene = shipped("cornell_box")
    obj = scene.objects
    for name in ("floor", "back_wall", "right_wall_green", "light"):
        polys = polygons(obj[name])
        assert len(polys) == 1 and len(polys[0]) == 4, name
        assert same_points(polys[0], [mm_to_blender(p) for p in geo[name]]), name
    # the red wall: 3.2 mm off a plane, so two exactly planar triangles spanning the quad
    red = polygons(obj["left_wall_red"])
    assert [len(p) for p in red] == [3, 3]
    assert same_points([v for p in red for v in p], [mm_to_blender(p) for p in geo["left_wall_red"]])
    # the ceiling: the published corners, with a hole exactly where the (coplanar) light is
    ceil = polygons(obj["ceiling"])
    corners = [mm_to_blender(p) for p in geo["ceiling"]]
    lamp = [mm_to_blender(p) for p in geo["light"]]
    pts = [v for p in ceil for v in p]
    for c in corners + lamp:
        assert min((v - c).length for v in pts) <= MM
    assert all(abs(v.z - corners[0].z) <= MM for v in pts)
    ceiling_area = area(corners)
    assert sum(area(p) for p in ceil) == pytest.approx(ceiling_area - area(lamp), abs=1e-7)
    for p in ceil:  # no ceiling face overlaps the light
        c = centroid(p)
        assert not (min(v.x for v in lamp) < c.x < max(v.x for v in lamp)
                    and min(v.y for v in lamp) < c.y < max(v.y for v in lamp))
    # the blocks: five faces each (no bottom), as published
    for name in ("short_block", "tall_block"):
        polys = polygons(obj[name])
        want = [[mm_to_blender(p) for p in quad] for quad in geo[name]]
        assert len(polys) == len(want) == 5
        for w in want:
            assert sum(same_points(p, w) for p in polys) == 1, name
    # overall size: 556 x 559.2 x 548.8 mm
    pts = [v for n in ROOM for p in polygons(obj[n]) for v in p]
    size = [max(v[i] for v in pts) - min(v[i] for v in pts) for i in range(3)]
    assert size == pytest.approx([0.556, 0.5592, 0.5488], abs=MM)
    assert min(v.z for v in pts) == pytest.approx(0.0, abs=1e-9)  # the floor is at z = 0


def test_cornell_normals_point_into_the_box():
    scene = shipped("cornell_box")
    obj = scene.objects
    centre = box_centre([obj[n] for n in ROOM])
    for name in ROOM:
        for p in polygons(obj[name]):
            assert normal(p).dot((centre - centroid(p)).normalized()) > 0.5, name
    assert normal(polygons(obj["floor"])[0]).z == pytest.approx(1.0)
    assert all(normal(p).z == pytest.approx(-1.0) for p in polygons(obj["ceiling"]))
    # the light faces down, into the box
    assert normal(polygons(obj["light"])[0]).z == pytest.approx(-1.0)
    # block faces point outwards: away from the block's vertical axis, the top one up
    for name in ("short_block", "tall_block"):
        polys = polygons(obj[name])
        axis = centroid([v for p in polys for v in p])
        for p in polys:
            d = centroid(p) - axis
            if abs(normal(p).z) > 0.9:
                assert normal(p).z > 0.9, name  # the top
            else:
                d.z = 0.0
                assert normal(p).dot(d.normalized()) > 0.5, name


def test_cornell_emitter_radiance_and_camera(cornell_ref):
    scene = shipped("cornell_box")
    want = cornell_ref["rgb_sets"]["tungsten"]["light_radiance"]
    emitting = {m.name for m in bpy.data.materials if max(radiance(m)) > 0.0}
    assert emitting == {"light"}
    node = principled_node(bpy.data.materials["light"])
    assert max(node.inputs["Emission Color"].default_value[:3]) == pytest.approx(1.0)
    assert radiance(bpy.data.materials["light"]) == pytest.approx(want, rel=1e-6)
    assert base_color(bpy.data.materials["light"]) == (0.0, 0.0, 0.0)  # Tungsten's null BSDF
    cam = scene.camera
    cg = cornell_ref["geometry"]["camera"]
    assert (cam.matrix_world.translation - mm_to_blender(cg["position"])).length <= MM
    rot = cam.matrix_world.to_3x3()
    view = rot @ Vector((0.0, 0.0, -1.0))
    up = rot @ Vector((0.0, 1.0, 0.0))
    assert (view - mm_to_blender(cg["direction"]) * 1000.0).length < 1e-6
    assert (up - mm_to_blender(cg["up"]) * 1000.0).length < 1e-6
    assert cam.data.lens == pytest.approx(cg["focal_length_m"] * 1000.0)
    assert cam.data.sensor_width == pytest.approx(cg["film_m"][0] * 1000.0)
    assert scene.render.resolution_x == scene.render.resolution_y  # square film
    # handedness: seen from the camera the red wall is on the left, the green one on the right
    to_cam = cam.matrix_world.inverted()
    red_x = (to_cam @ centroid(polygons(scene.objects["left_wall_red"])[0])).x
    green_x = (to_cam @ centroid(polygons(scene.objects["right_wall_green"])[0])).x
    assert red_x < 0.0 < green_x


# ---------------------------------------------------------------------------------------------
# RAY_RAD room

def test_ray_rad_room():
    scene = shipped("ray_rad_room")
    meshes = {o.name: o for o in scene.objects if o.type == "MESH"}
    assert set(meshes) == {"floor", "ceiling", "wall_north", "wall_south", "wall_east", "wall_west", "light"}
    assert [o for o in scene.objects if o.type == "LIGHT"] == []
    objs = list(meshes.values())
    centre = box_centre(objs)
    pts = [v for o in objs for p in polygons(o) for v in p]
    size = [max(v[i] for v in pts) - min(v[i] for v in pts) for i in range(3)]
    assert size == pytest.approx([4.0, 6.0, 3.0], abs=1e-6)
    total = 0.0
    for o in objs:
        for p in polygons(o):
            assert normal(p).dot((centre - centroid(p)).normalized()) > 0.5, o.name
            total += area(p)
    # closed: the faces (ceiling + light flush in its hole) cover the box exactly once
    assert total == pytest.approx(2 * (4 * 6 + 6 * 3 + 4 * 3), abs=1e-6)
    lamp = polygons(meshes["light"])
    assert len(lamp) == 1 and area(lamp[0]) == pytest.approx(1.0)
    assert all(v.z == pytest.approx(3.0) for v in lamp[0]) and normal(lamp[0]).z == pytest.approx(-1.0)
    assert radiance(meshes["light"].material_slots[0].material) == pytest.approx((10.0, 10.0, 10.0))
    for name in ("floor", "ceiling", "wall_north", "wall_south", "wall_east", "wall_west"):
        mat = meshes[name].material_slots[0].material
        assert max(radiance(mat)) == 0.0
        r, g, b = base_color(mat)
        assert r == g == b and 0.5 <= r <= 0.8 + 1e-6, name
    assert world_background(scene)[0] == (0.0, 0.0, 0.0)
    cam = scene.camera.matrix_world.translation
    assert all(0.0 < cam[i] < size[i] for i in range(3))


# ---------------------------------------------------------------------------------------------
# interior

def ray_hit(scene, origin, target):
    """The first object hit on the segment from origin to target, or None."""
    d = Vector(target) - Vector(origin)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    hit, _loc, _n, _i, obj, _m = scene.ray_cast(depsgraph, Vector(origin), d.normalized(), distance=d.length)
    return obj.name if hit else None


def test_interior_contents():
    scene = shipped("interior")
    names = {o.name for o in scene.objects}
    assert {"room", "table_top", "table_leg_1", "table_leg_2", "table_leg_3", "table_leg_4", "couch",
            "ceiling_light", "lamp", "camera"} == names
    lights = {o.name: o.data for o in scene.objects if o.type == "LIGHT"}
    assert lights["ceiling_light"].type == "AREA" and lights["ceiling_light"].energy > 0.0
    assert lights["lamp"].type == "POINT" and lights["lamp"].energy > 0.0
    # the area light hangs just below the ceiling, facing down
    area_light = scene.objects["ceiling_light"]
    assert (area_light.matrix_world.to_3x3() @ Vector((0, 0, -1))).z == pytest.approx(-1.0)
    assert 2.6 < area_light.matrix_world.translation.z < 2.7
    # the sky: a light blue world of strength about 1
    (r, g, b), strength = world_background(scene)
    assert b > g > r > 0.3 and 0.5 <= strength <= 2.0
    # modest: fewer than 200 faces, no modifiers
    meshes = [o for o in scene.objects if o.type == "MESH"]
    assert sum(len(o.data.polygons) for o in meshes) < 200
    assert all(len(o.modifiers) == 0 for o in meshes)
    # the legs are linked duplicates: one mesh shared by four objects
    assert len({scene.objects["table_leg_%d" % i].data.name for i in range(1, 5)}) == 1
    # a coloured wall that bleeds colour, among the room's materials
    room_mats = [s.material for s in scene.objects["room"].material_slots]
    assert any(max(base_color(m)) - min(base_color(m)) > 0.4 for m in room_mats)
    # the furniture: closed solids, faces outwards
    for name in ("table_top", "table_leg_1", "couch"):
        o = scene.objects[name]
        assert closed_manifold(o), name
        vol = sum(centroid(p).dot(normal(p)) * area(p) for p in polygons(o)) / 3.0
        assert vol > 0.0, name  # positive signed volume: normals point out


def test_interior_room_window_and_shadow():
    scene = shipped("interior")
    room = scene.objects["room"]
    polys = polygons(room)
    centre = box_centre([room])
    for p in polys:
        assert normal(p).dot((centre - centroid(p)).normalized()) > 0.5
    # one opening: the room's faces cover the 5 x 4 x 2.7 m box except a 2 x 1.2 m window
    assert sum(area(p) for p in polys) == pytest.approx(2 * (5 * 4 + 4 * 2.7 + 5 * 2.7) - 2.0 * 1.2, abs=1e-6)
    # conforming mesh: every edge is shared by two faces except the window's four edges
    count = {}
    for p in room.data.polygons:
        for e in p.edge_keys:
            count[e] = count.get(e, 0) + 1
    assert sorted(count.values()).count(1) == 4 and set(count.values()) == {1, 2}
    # a ray out through the window's middle escapes to the sky; one beside it hits the wall
    inside = (2.5, 3.0, 1.5)
    assert ray_hit(scene, inside, (2.5, 6.0, 1.5)) is None
    assert ray_hit(scene, inside, (-1.0, 4.5, 1.5)) == "room"
    # the table casts a shadow: the floor under it does not see the ceiling light's centre
    light_pos = scene.objects["ceiling_light"].matrix_world.translation
    top = scene.objects["table_top"]
    under = centroid([v for p in polygons(top) for v in p])
    under.z = 0.001
    assert ray_hit(scene, light_pos - Vector((0, 0, 0.002)), under) == "table_top"
    # ... while the lamp and the light both reach the open floor
    assert ray_hit(scene, light_pos - Vector((0, 0, 0.002)), (4.0, 3.5, 0.001)) is None
    lamp = scene.objects["lamp"].matrix_world.translation
    assert ray_hit(scene, lamp, (4.0, 3.5, 0.001)) is None


# ---------------------------------------------------------------------------------------------
# rebuilding gives the committed content

def signature():
    """Everything build.py decides, read from the open file: geometry, materials, lights,
    camera, world. Bytes of the file differ between runs (Blender writes memory addresses)."""
    scene = bpy.context.scene
    sig = {"world": world_background(scene), "engine": scene.render.engine,
           "resolution": (scene.render.resolution_x, scene.render.resolution_y)}
    for o in sorted(scene.objects, key=lambda o: o.name):
        entry = {"type": o.type, "matrix": np.array(o.matrix_world, dtype=np.float64)}
        if o.type == "MESH":
            me = o.data
            co = np.empty(len(me.vertices) * 3, dtype=np.float32)
            me.vertices.foreach_get("co", co)
            entry["mesh"] = me.name
            entry["co"] = co
            entry["faces"] = [tuple(p.vertices) for p in me.polygons]
            entry["material_index"] = [p.material_index for p in me.polygons]
            entry["materials"] = [(s.material.name, base_color(s.material), radiance(s.material))
                                  for s in o.material_slots]
        elif o.type == "LIGHT":
            entry["light"] = (o.data.type, o.data.energy, tuple(o.data.color))
        elif o.type == "CAMERA":
            entry["camera"] = (o.data.lens, o.data.sensor_width, o.data.sensor_height)
        sig[o.name] = entry
    return sig


def assert_same(a, b, path=""):
    assert type(a) is type(b) or (isinstance(a, (tuple, list)) and isinstance(b, (tuple, list))), path
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for k in a:
            assert_same(a[k], b[k], path + "/" + str(k))
    elif isinstance(a, np.ndarray):
        assert a.shape == b.shape and np.array_equal(a, b), path
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, "%s[%d]" % (path, i))
    elif isinstance(a, float):
        assert a == pytest.approx(b, rel=1e-7, abs=1e-12), path
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory):
    out = tmp_path_factory.mktemp("blend_scenes")
    proc = subprocess.run([sys.executable, BUILD, "--output", str(out), "--cornell-json", CORNELL_JSON],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    return out


@pytest.mark.parametrize("name", NAMES)
def test_rebuild_gives_the_committed_content(rebuilt, name):
    open_blend(os.path.join(SCENES_DIR, name + ".blend"))
    committed = signature()
    open_blend(os.path.join(str(rebuilt), name + ".blend"))
    fresh = signature()
    assert_same(committed, fresh)

"""Build the shipped scenes: cornell_box.blend, ray_rad_room.blend, interior.blend.

Run with the bpy module (or a real Blender):

    .venv-bpy42/bin/python blend_scenes/build.py [--output DIR] [--cornell-json PATH] [NAME ...]
    blender --background --factory-startup --python blend_scenes/build.py -- [same arguments]

NAME is any of cornell_box, ray_rad_room, interior (default: all three). The committed files
are written with bpy 4.2 LTS so that Blender 4.2 and later open them (a file saved by 5.x is
readable only from 4.5 on): writing into blend_scenes/ with another version is refused unless
--any-version is given; any version may write elsewhere (--output). See README.md. The build is deterministic: every number below is a
constant, nothing depends on the clock, random numbers or the order of a dictionary.

Conventions: metres, Z up, faces counter-clockwise seen from their front; room surfaces face
into the room, solids face outwards. Materials are a Principled BSDF with its specular layer
switched off (Specular IOR Level 0, so the surfaces are the ideal diffuse reflectors that
radiosity assumes); emitters are Emission Color x Emission Strength = radiance (W sr^-1 m^-2),
with the colour normalised to a maximum of 1.
"""

import argparse
import json
import math
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_CORNELL_JSON = os.path.join(HERE, "data", "cornell_box.json")  # the published data: data/README.md
SCENES = ("cornell_box", "ray_rad_room", "interior")


# ---------------------------------------------------------------------------------------------
# small vector helpers (plain tuples: no mathutils needed for the geometry itself)

def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _mean(points):
    n = len(points)
    return (sum(p[0] for p in points) / n, sum(p[1] for p in points) / n, sum(p[2] for p in points) / n)


def polygon_normal(points):
    """Newell's normal (not normalised) of a polygon given as a list of 3-tuples."""
    nx = ny = nz = 0.0
    for i, p in enumerate(points):
        q = points[(i + 1) % len(points)]
        nx += (p[1] - q[1]) * (p[2] + q[2])
        ny += (p[2] - q[2]) * (p[0] + q[0])
        nz += (p[0] - q[0]) * (p[1] + q[1])
    return (nx, ny, nz)


def orient(points, towards=None, away_from=None):
    """Return the polygon wound so that its normal points towards `towards` (or away from
    `away_from`), reversing the published order only where it disagrees."""
    n = polygon_normal(points)
    c = _mean(points)
    d = _sub(towards, c) if towards is not None else _sub(c, away_from)
    return list(points) if _dot(n, d) > 0.0 else list(reversed(points))


# ---------------------------------------------------------------------------------------------
# scene plumbing

def new_scene():
    """An empty file: no objects, no startup-file leftovers; Cycles on the CPU, metres."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.name = "Scene"
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0
    scene.unit_settings.length_unit = "METERS"
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 128
    scene.render.resolution_percentage = 100
    scene.frame_start = scene.frame_end = scene.frame_current = 1
    return scene


def _tree(idblock):
    """The node tree of a material or world, created the way both 4.2 and 5.x accept."""
    if idblock.node_tree is None:  # 4.2: a new material has no tree until use_nodes is set
        idblock.use_nodes = True
    tree = idblock.node_tree
    tree.nodes.clear()
    return tree


def principled(name, base_color, emission=(0.0, 0.0, 0.0)):
    """A node-based Principled BSDF material: Base Color = reflectance, Emission Color x
    Emission Strength = radiance (colour normalised to max 1). Specular off: ideal diffuse."""
    mat = bpy.data.materials.new(name)
    tree = _tree(mat)
    bsdf = tree.nodes.new("ShaderNodeBsdfPrincipled")
    bsdf.name = bsdf.label = "Principled BSDF"
    bsdf.location = (0.0, 0.0)
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.name = "Material Output"
    out.location = (300.0, 0.0)
    tree.links.new(bsdf.outputs["BSDF"], out.inputs["Surface"])
    bsdf.inputs["Base Color"].default_value = (*base_color, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    peak = max(emission)
    if peak > 0.0:
        bsdf.inputs["Emission Color"].default_value = (*(e / peak for e in emission), 1.0)
        bsdf.inputs["Emission Strength"].default_value = peak
    else:
        bsdf.inputs["Emission Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        bsdf.inputs["Emission Strength"].default_value = 0.0
    mat.diffuse_color = (*base_color, 1.0)  # viewport solid-mode colour
    return mat


def world(scene, color, strength):
    w = bpy.data.worlds.new("World")
    tree = _tree(w)
    bg = tree.nodes.new("ShaderNodeBackground")
    bg.name = "Background"
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = strength
    out = tree.nodes.new("ShaderNodeOutputWorld")
    out.name = "World Output"
    out.location = (300.0, 0.0)
    tree.links.new(bg.outputs["Background"], out.inputs["Surface"])
    w.color = color
    scene.world = w
    return w


def mesh_object(scene, name, polygons, materials, face_materials=None, mesh=None):
    """An object whose mesh has the given polygons (lists of 3-tuples, in world coordinates:
    the object stays at the origin with an identity transform). Vertices shared between
    polygons are merged exactly (same coordinates). Pass `mesh` to link existing mesh data."""
    if mesh is None:
        verts, index, faces = [], {}, []
        for poly in polygons:
            face = []
            for p in poly:
                key = tuple(float(c) for c in p)
                if key not in index:
                    index[key] = len(verts)
                    verts.append(key)
                face.append(index[key])
            faces.append(face)
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(verts, [], faces)
        for mat in materials:
            mesh.materials.append(mat)
        if face_materials is not None:
            mesh.polygons.foreach_set("material_index", face_materials)
        mesh.validate(verbose=False)
        mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    scene.collection.objects.link(obj)
    return obj


def camera(scene, name, location, rotation_euler, lens_mm, sensor_mm, resolution):
    cam = bpy.data.cameras.new(name)
    cam.lens = lens_mm
    cam.sensor_fit = "AUTO"
    cam.sensor_width = sensor_mm[0]
    cam.sensor_height = sensor_mm[1]
    cam.clip_start = 0.01
    cam.clip_end = 100.0
    obj = bpy.data.objects.new(name, cam)
    obj.location = location
    obj.rotation_mode = "XYZ"
    obj.rotation_euler = rotation_euler
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.render.resolution_x, scene.render.resolution_y = resolution
    return obj


def look_at_euler(location, target):
    """XYZ Euler angles for a camera at `location` looking at `target` with world Z up."""
    d = _sub(target, location)
    yaw = math.atan2(d[1], d[0]) - math.pi / 2.0
    pitch = math.atan2(d[2], math.hypot(d[0], d[1]))
    return (math.pi / 2.0 + pitch, 0.0, yaw)


def light(scene, name, kind, location, power, rotation_euler=(0.0, 0.0, 0.0), color=(1.0, 1.0, 1.0),
          size=None, radius=None):
    data = bpy.data.lights.new(name, kind)
    data.energy = power
    data.color = color
    if size is not None:
        data.shape = "RECTANGLE"
        data.size, data.size_y = size
    if radius is not None:
        data.shadow_soft_size = radius
    obj = bpy.data.objects.new(name, data)
    obj.location = location
    obj.rotation_euler = rotation_euler
    scene.collection.objects.link(obj)
    return obj


def box(x0, x1, y0, y1, z0, z1, bottom=True):
    """The faces of an axis-aligned box, each facing outwards."""
    c = ((x0 + x1) / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0)
    faces = [
        [(x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)],  # top
        [(x0, y0, z0), (x1, y0, z0), (x1, y0, z1), (x0, y0, z1)],  # -y
        [(x1, y0, z0), (x1, y1, z0), (x1, y1, z1), (x1, y0, z1)],  # +x
        [(x1, y1, z0), (x0, y1, z0), (x0, y1, z1), (x1, y1, z1)],  # +y
        [(x0, y1, z0), (x0, y0, z0), (x0, y0, z1), (x0, y1, z1)],  # -x
    ]
    if bottom:
        faces.append([(x0, y0, z0), (x0, y1, z0), (x1, y1, z0), (x1, y0, z0)])
    return [orient(f, away_from=c) for f in faces]


def facing(points, direction):
    """The polygon wound so that its normal has a positive component along `direction`."""
    c = _mean(points)
    return orient(points, towards=(c[0] + direction[0], c[1] + direction[1], c[2] + direction[2]))


def couch(x, y, seat, back_depth, back_top):
    """A couch as one closed solid: an L-shaped profile (seat in front, back rest against the
    wall at y = y0) extruded along x, cut into quads so that faces share whole edges."""
    (x0, x1), (y0, y1) = x, y
    yb = y0 + back_depth
    faces = [
        facing([(x0, y0, 0), (x1, y0, 0), (x1, yb, 0), (x0, yb, 0)], (0, 0, -1)),                   # bottom
        facing([(x0, yb, 0), (x1, yb, 0), (x1, y1, 0), (x0, y1, 0)], (0, 0, -1)),
        facing([(x0, y0, 0), (x1, y0, 0), (x1, y0, seat), (x0, y0, seat)], (0, -1, 0)),             # back
        facing([(x0, y0, seat), (x1, y0, seat), (x1, y0, back_top), (x0, y0, back_top)], (0, -1, 0)),
        facing([(x0, y1, 0), (x1, y1, 0), (x1, y1, seat), (x0, y1, seat)], (0, 1, 0)),              # front
        facing([(x0, yb, seat), (x1, yb, seat), (x1, y1, seat), (x0, y1, seat)], (0, 0, 1)),        # seat
        facing([(x0, yb, seat), (x1, yb, seat), (x1, yb, back_top), (x0, yb, back_top)], (0, 1, 0)),  # rest
        facing([(x0, y0, back_top), (x1, y0, back_top), (x1, yb, back_top), (x0, yb, back_top)], (0, 0, 1)),
    ]
    for sx, side in ((x0, -1), (x1, 1)):                                                          # ends
        for (ya, yz), (za, zz) in (((y0, yb), (0, seat)), ((yb, y1), (0, seat)), ((y0, yb), (seat, back_top))):
            faces.append(facing([(sx, ya, za), (sx, yz, za), (sx, yz, zz), (sx, ya, zz)], (side, 0, 0)))
    return faces


def plane_with_hole(axis_values, fixed, hole, towards):
    """A rectangle split by the grid lines of a rectangular hole into 8 quads (a 3x3 grid
    without its centre). `axis_values` = ((u0, u1), (v0, v1)), `hole` = ((hu0, hu1), (hv0, hv1)),
    `fixed` maps (u, v) to a 3D point. Faces wound to face `towards`."""
    (u0, u1), (v0, v1) = axis_values
    (hu0, hu1), (hv0, hv1) = hole
    us, vs = (u0, hu0, hu1, u1), (v0, hv0, hv1, v1)
    faces = []
    for j in range(3):
        for i in range(3):
            if i == 1 and j == 1:
                continue
            quad = [fixed(us[i], vs[j]), fixed(us[i + 1], vs[j]), fixed(us[i + 1], vs[j + 1]),
                    fixed(us[i], vs[j + 1])]
            faces.append(orient(quad, towards=towards))
    return faces


def save(path):
    path = os.path.abspath(path)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    if os.path.exists(path):
        os.remove(path)  # a fresh file, and no .blend1 backup beside it
    bpy.ops.wm.save_as_mainfile(filepath=path, compress=True, relative_remap=False)
    print("wrote", path)


# ---------------------------------------------------------------------------------------------
# 1. Cornell box

def mm_to_blender(p):
    """Published Cornell data (mm, y up, camera on -z looking +z) to Blender (m, Z up).

    x_b = x, y_b = -z, z_b = y: a +90 degree rotation about X (the mapping Blender's own
    Y-up importers use), so handedness and winding are kept; the open front is the plane
    y_b = 0, the box lies at y_b in [-0.5592, 0] and the camera at y_b = +0.8 looks along -Y."""
    x, y, z = p
    return (x / 1000.0, -z / 1000.0, y / 1000.0)


def build_cornell_box(json_path):
    with open(json_path, encoding="utf-8") as f:
        ref = json.load(f)
    geo, rgb = ref["geometry"], ref["rgb_sets"]["tungsten"]
    scene = new_scene()
    world(scene, (0.0, 0.0, 0.0), 1.0)

    white = principled("white", tuple(rgb["white"]))
    red = principled("red", tuple(rgb["red"]))
    green = principled("green", tuple(rgb["green"]))
    # Tungsten's light has a "null" BSDF: it reflects nothing.
    light_mat = principled("light", (0.0, 0.0, 0.0), emission=tuple(float(v) for v in rgb["light_radiance"]))

    def conv(quad):
        return [mm_to_blender(p) for p in quad]

    all_room = [p for k in ("floor", "ceiling", "back_wall", "left_wall_red", "right_wall_green")
                for p in conv(geo[k])]
    lo = [min(p[i] for p in all_room) for i in range(3)]
    hi = [max(p[i] for p in all_room) for i in range(3)]
    centre = tuple((a + b) / 2.0 for a, b in zip(lo, hi))

    mesh_object(scene, "floor", [orient(conv(geo["floor"]), towards=centre)], [white])
    mesh_object(scene, "back_wall", [orient(conv(geo["back_wall"]), towards=centre)], [white])
    mesh_object(scene, "right_wall_green", [orient(conv(geo["right_wall_green"]), towards=centre)], [green])
    # The red wall's four corners are 3.2 mm off a plane: two triangles, each exactly planar.
    r = conv(geo["left_wall_red"])
    mesh_object(scene, "left_wall_red",
                [orient([r[0], r[1], r[2]], towards=centre), orient([r[0], r[2], r[3]], towards=centre)], [red])

    # The light is coplanar with the ceiling; the ceiling gets a hole of exactly its size, so
    # the two never overlap (no z-fighting, no double surface).
    ceil = conv(geo["ceiling"])
    lamp = conv(geo["light"])
    cz = ceil[0][2]
    assert all(abs(p[2] - cz) < 1e-12 for p in ceil + lamp), "light must be coplanar with the ceiling"
    xs = sorted({p[0] for p in ceil})
    ys = sorted({p[1] for p in ceil})
    hx = sorted({p[0] for p in lamp})
    hy = sorted({p[1] for p in lamp})
    assert len(xs) == len(ys) == len(hx) == len(hy) == 2, "ceiling and light must be axis-aligned rectangles"
    mesh_object(scene, "ceiling",
                plane_with_hole((xs, ys), lambda u, v: (u, v, cz), (hx, hy), towards=centre), [white])
    below = (centre[0], centre[1], centre[2] - 1.0)
    mesh_object(scene, "light", [orient(lamp, towards=below)], [light_mat])

    for name in ("short_block", "tall_block"):
        faces = [conv(q) for q in geo[name]]
        # The block's axis through its top face: faces point away from it, horizontally.
        top = max(faces, key=lambda f: min(p[2] for p in f))
        c = _mean(top)
        c = (c[0], c[1], c[2] / 2.0)
        mesh_object(scene, name, [orient(f, away_from=c) for f in faces], [white])

    cg = geo["camera"]
    assert cg["direction"] == [0, 0, 1] and cg["up"] == [0, 1, 0]
    # Blender cameras look along local -Z with local +Y up: (90, 0, 180) degrees turns that
    # into looking along -Y (the published +z) with Z (the published +y) up.
    camera(scene, "camera", mm_to_blender(cg["position"]), (math.pi / 2.0, 0.0, math.pi),
           cg["focal_length_m"] * 1000.0, (cg["film_m"][0] * 1000.0, cg["film_m"][1] * 1000.0), (512, 512))
    return scene


# ---------------------------------------------------------------------------------------------
# 2. The seed article's RAY_RAD room: an empty room with one ceiling light

RAY_RAD = {
    "size": (4.0, 6.0, 3.0),                 # x, y, z in metres; floor corner at the origin
    "light": ((1.5, 2.5), (2.5, 3.5)),       # 1 x 1 m in the middle of the ceiling, flush with it
    "light_radiance": (10.0, 10.0, 10.0),    # W sr^-1 m^-2
    "floor": (0.5, 0.5, 0.5),
    "wall": (0.7, 0.7, 0.7),
    "ceiling": (0.8, 0.8, 0.8),
}


def build_ray_rad_room():
    sx, sy, sz = RAY_RAD["size"]
    scene = new_scene()
    world(scene, (0.0, 0.0, 0.0), 1.0)
    floor_m = principled("floor", RAY_RAD["floor"])
    wall_m = principled("wall", RAY_RAD["wall"])
    ceiling_m = principled("ceiling", RAY_RAD["ceiling"])
    light_m = principled("light", (0.0, 0.0, 0.0), emission=RAY_RAD["light_radiance"])
    c = (sx / 2.0, sy / 2.0, sz / 2.0)

    def quad(pts):
        return [orient(pts, towards=c)]

    mesh_object(scene, "floor", quad([(0, 0, 0), (sx, 0, 0), (sx, sy, 0), (0, sy, 0)]), [floor_m])
    mesh_object(scene, "wall_south", quad([(0, 0, 0), (sx, 0, 0), (sx, 0, sz), (0, 0, sz)]), [wall_m])
    mesh_object(scene, "wall_east", quad([(sx, 0, 0), (sx, sy, 0), (sx, sy, sz), (sx, 0, sz)]), [wall_m])
    mesh_object(scene, "wall_north", quad([(sx, sy, 0), (0, sy, 0), (0, sy, sz), (sx, sy, sz)]), [wall_m])
    mesh_object(scene, "wall_west", quad([(0, sy, 0), (0, 0, 0), (0, 0, sz), (0, sy, sz)]), [wall_m])
    (lx0, lx1), (ly0, ly1) = RAY_RAD["light"]
    mesh_object(scene, "ceiling",
                plane_with_hole(((0.0, sx), (0.0, sy)), lambda u, v: (u, v, sz), ((lx0, lx1), (ly0, ly1)),
                                towards=c), [ceiling_m])
    mesh_object(scene, "light",
                [orient([(lx0, ly0, sz), (lx1, ly0, sz), (lx1, ly1, sz), (lx0, ly1, sz)], towards=c)], [light_m])
    eye = (sx / 2.0, 0.35, 1.6)
    camera(scene, "camera", eye, look_at_euler(eye, (sx / 2.0, sy, 1.2)), 16.0, (36.0, 24.0), (960, 640))
    return scene


# ---------------------------------------------------------------------------------------------
# 3. A furnished interior: sky through a window, a ceiling area light, a point lamp

INTERIOR = {
    "size": (5.0, 4.0, 2.7),                  # x, y, z; floor corner at the origin
    "window": ((1.5, 3.5), (0.9, 2.1)),       # opening in the north wall (y = 4): x and z ranges
    "sky": ((0.55, 0.7, 1.0), 1.0),           # world colour and strength
    "area_light": {"location": (3.4, 1.3, 2.69), "size": (1.0, 1.0), "power": 30.0},
    "point_light": {"location": (4.4, 0.6, 1.7), "power": 25.0, "radius": 0.02},
    "table": {"x": (1.8, 3.2), "y": (1.8, 2.6), "height": 0.75, "top": 0.05, "leg": 0.06, "inset": 0.05},
    "couch": {"x": (0.3, 2.3), "y": (0.15, 1.0), "seat": 0.45, "back_depth": 0.2, "back_top": 0.85},
}


def build_interior():
    sx, sy, sz = INTERIOR["size"]
    scene = new_scene()
    sky_color, sky_strength = INTERIOR["sky"]
    world(scene, sky_color, sky_strength)
    floor_m = principled("floor_wood", (0.45, 0.3, 0.18))
    wall_m = principled("wall_white", (0.8, 0.8, 0.78))
    red_m = principled("wall_red", (0.7, 0.12, 0.08))
    ceiling_m = principled("ceiling", (0.85, 0.85, 0.85))
    table_m = principled("table_wood", (0.5, 0.32, 0.18))
    couch_m = principled("couch_blue", (0.2, 0.3, 0.6))
    c = (sx / 2.0, sy / 2.0, sz / 2.0)

    # The room: one mesh with a material per face (floor, white walls, red west wall, ceiling).
    # Every surface is cut along the lines of the window (x = 1.5, 3.5; z = 0.9, 2.1) so that
    # the mesh is conforming: neighbouring faces share whole edges, no T-junctions.
    (wx0, wx1), (wz0, wz1) = INTERIOR["window"]
    xs, ys, zs = (0.0, wx0, wx1, sx), (0.0, sy), (0.0, wz0, wz1, sz)
    faces, mats = [], []

    def grid(us, vs, point, m, skip=None):
        for j in range(len(vs) - 1):
            for i in range(len(us) - 1):
                if (i, j) == skip:
                    continue
                quad = [point(us[i], vs[j]), point(us[i + 1], vs[j]), point(us[i + 1], vs[j + 1]),
                        point(us[i], vs[j + 1])]
                faces.append(orient(quad, towards=c))
                mats.append(m)

    grid(xs, ys, lambda u, v: (u, v, 0.0), 0)                 # floor
    grid(xs, ys, lambda u, v: (u, v, sz), 3)                  # ceiling
    grid(xs, zs, lambda u, v: (u, 0.0, v), 1)                 # south wall
    grid(ys, zs, lambda u, v: (sx, u, v), 1)                  # east wall
    grid(ys, zs, lambda u, v: (0.0, u, v), 2)                 # west wall: red
    grid(xs, zs, lambda u, v: (u, sy, v), 1, skip=(1, 1))     # north wall with the window opening
    mesh_object(scene, "room", faces, [floor_m, wall_m, red_m, ceiling_m], face_materials=mats)

    t = INTERIOR["table"]
    (tx0, tx1), (ty0, ty1), h = t["x"], t["y"], t["height"]
    mesh_object(scene, "table_top", box(tx0, tx1, ty0, ty1, h - t["top"], h), [table_m])
    # Four legs as linked duplicates: one mesh, four objects (Alt+D in the UI), each moved.
    leg_h = h - t["top"]
    leg_mesh = None
    corners = [(tx0 + t["inset"], ty0 + t["inset"]), (tx1 - t["inset"] - t["leg"], ty0 + t["inset"]),
               (tx1 - t["inset"] - t["leg"], ty1 - t["inset"] - t["leg"]), (tx0 + t["inset"], ty1 - t["inset"] - t["leg"])]
    for i, (lx, ly) in enumerate(corners):
        obj = mesh_object(scene, "table_leg_%d" % (i + 1), box(0.0, t["leg"], 0.0, t["leg"], 0.0, leg_h),
                          [table_m], mesh=leg_mesh)
        if leg_mesh is None:
            leg_mesh = obj.data
            leg_mesh.name = "table_leg"
        obj.location = (lx, ly, 0.0)

    mesh_object(scene, "couch", couch(**INTERIOR["couch"]), [couch_m])

    a = INTERIOR["area_light"]
    light(scene, "ceiling_light", "AREA", a["location"], a["power"], size=a["size"])   # faces down (-Z)
    p = INTERIOR["point_light"]
    light(scene, "lamp", "POINT", p["location"], p["power"], color=(1.0, 0.85, 0.65), radius=p["radius"])

    eye = (4.7, 0.3, 1.6)
    camera(scene, "camera", eye, look_at_euler(eye, (1.6, 3.0, 0.9)), 18.0, (36.0, 24.0), (960, 640))
    return scene


# ---------------------------------------------------------------------------------------------

def main(argv):
    parser = argparse.ArgumentParser(prog="build.py", description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", metavar="NAME",
                        help="scenes to build (default: all): " + ", ".join(SCENES))
    parser.add_argument("--output", default=HERE, help="folder for the .blend files (default: blend_scenes/)")
    parser.add_argument("--cornell-json", default=DEFAULT_CORNELL_JSON,
                        help="the published Cornell box data (default: blend_scenes/data/cornell_box.json)")
    parser.add_argument("--any-version", action="store_true",
                        help="allow writing into blend_scenes/ with a bpy other than 4.2 LTS")
    args = parser.parse_args(argv)
    shipped = os.path.abspath(args.output) == os.path.abspath(HERE)
    if shipped and tuple(bpy.app.version[:2]) != (4, 2) and not args.any_version:
        parser.error("the shipped files are written by bpy 4.2 LTS so that Blender 4.2 opens them; this is "
                     "bpy %s: run .venv-bpy42/bin/python (make setup-bpy42), or pass --output DIR "
                     "(or --any-version)" % bpy.app.version_string)
    names = args.scenes or list(SCENES)
    for name in names:
        if name not in SCENES:
            parser.error("unknown scene %r (choose from %s)" % (name, ", ".join(SCENES)))
    for name in names:
        if name == "cornell_box":
            build_cornell_box(args.cornell_json)
        elif name == "ray_rad_room":
            build_ray_rad_room()
        else:
            build_interior()
        save(os.path.join(args.output, name + ".blend"))
    if bpy.app.version >= (4, 5, 0):
        print("note: saved by bpy %s: these files open in Blender 4.5 and later only"
              % bpy.app.version_string)


if __name__ == "__main__":
    main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:])

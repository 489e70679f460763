"""Reference scenes built with the public API: the published Cornell box, the seed article's RAY_RAD
room and the closed unit cube of docs/references.md 2.3. Used by the demo, tests and benchmarks."""
import numpy as np

from .scene import Scene

# Cornell University Program of Computer Graphics, Cornell box data page (mm, y up, open at z = 0).
CORNELL = {
    "floor": [[552.8, 0, 0], [0, 0, 0], [0, 0, 559.2], [549.6, 0, 559.2]],
    "ceiling": [[556.0, 548.8, 0], [556.0, 548.8, 559.2], [0, 548.8, 559.2], [0, 548.8, 0]],
    "back_wall": [[549.6, 0, 559.2], [0, 0, 559.2], [0, 548.8, 559.2], [556.0, 548.8, 559.2]],
    "green_wall": [[0, 0, 559.2], [0, 0, 0], [0, 548.8, 0], [0, 548.8, 559.2]],
    "red_wall": [[552.8, 0, 0], [549.6, 0, 559.2], [556.0, 548.8, 559.2], [556.0, 548.8, 0]],
    "light": [[343.0, 548.8, 227.0], [343.0, 548.8, 332.0], [213.0, 548.8, 332.0], [213.0, 548.8, 227.0]],
    "short_block": [
        [[130.0, 165.0, 65.0], [82.0, 165.0, 225.0], [240.0, 165.0, 272.0], [290.0, 165.0, 114.0]],
        [[290.0, 0, 114.0], [290.0, 165.0, 114.0], [240.0, 165.0, 272.0], [240.0, 0, 272.0]],
        [[130.0, 0, 65.0], [130.0, 165.0, 65.0], [290.0, 165.0, 114.0], [290.0, 0, 114.0]],
        [[82.0, 0, 225.0], [82.0, 165.0, 225.0], [130.0, 165.0, 65.0], [130.0, 0, 65.0]],
        [[240.0, 0, 272.0], [240.0, 165.0, 272.0], [82.0, 165.0, 225.0], [82.0, 0, 225.0]]],
    "tall_block": [
        [[423.0, 330.0, 247.0], [265.0, 330.0, 296.0], [314.0, 330.0, 456.0], [472.0, 330.0, 406.0]],
        [[423.0, 0, 247.0], [423.0, 330.0, 247.0], [472.0, 330.0, 406.0], [472.0, 0, 406.0]],
        [[472.0, 0, 406.0], [472.0, 330.0, 406.0], [314.0, 330.0, 456.0], [314.0, 0, 456.0]],
        [[314.0, 0, 456.0], [314.0, 330.0, 456.0], [265.0, 330.0, 296.0], [265.0, 0, 296.0]],
        [[265.0, 0, 296.0], [265.0, 330.0, 296.0], [423.0, 330.0, 247.0], [423.0, 0, 247.0]]],
}
TUNGSTEN = {"white": (0.725, 0.71, 0.68), "red": (0.63, 0.065, 0.05), "green": (0.14, 0.45, 0.091),
            "light": (17.0, 12.0, 4.0)}


def _orient(quad, toward):
    """Reorder a polygon so its counter-clockwise front faces `toward` (a point)."""
    q = np.asarray(quad, float)
    n = np.cross(q[1] - q[0], q[2] - q[0]) + np.cross(q[2] - q[0], q[3] - q[0]) if len(q) == 4 else \
        np.cross(q[1] - q[0], q[2] - q[0])
    return q if np.dot(n, np.asarray(toward) - q.mean(axis=0)) > 0 else q[::-1]


def cornell_box(unit=1e-3, cut_ceiling=True):
    """The published Cornell box (Tungsten RGB reflectances, light radiance 17 12 4), in metres by
    default. The red wall (3.2 mm non-planar) is split into two triangles; a hole is cut in the
    ceiling for the coplanar light (as in Radiance's cornell.rad) unless cut_ceiling is False (the
    light then overlaps the whole ceiling, as published). Returns (scene, {surface: faces})."""
    s = Scene()
    white = s.add_material(reflectance=TUNGSTEN["white"])
    red = s.add_material(reflectance=TUNGSTEN["red"])
    green = s.add_material(reflectance=TUNGSTEN["green"])
    lamp = s.add_material(emission=TUNGSTEN["light"])
    centre = np.array([278.0, 274.4, 279.6])
    faces = {}

    def add(name, polys, mat):
        verts, idx = [], []
        for p in polys:
            idx.append(list(range(len(verts), len(verts) + len(p))))
            verts.extend(p)
        faces[name] = s.add_mesh(np.array(verts) * unit, idx, material=mat)

    add("floor", [_orient(CORNELL["floor"], centre)], white)
    # ceiling with a hole for the light: four rectangles around it, facing down
    x0, x1, z0, z1, y = 213.0, 343.0, 227.0, 332.0, 548.8
    ring = [[[556.0, y, 0], [556.0, y, z0], [0, y, z0], [0, y, 0]],
            [[556.0, y, z1], [556.0, y, 559.2], [0, y, 559.2], [0, y, z1]],
            [[556.0, y, z0], [556.0, y, z1], [x1, y, z1], [x1, y, z0]],
            [[x0, y, z0], [x0, y, z1], [0, y, z1], [0, y, z0]]]
    add("ceiling", [_orient(q, centre) for q in ring] if cut_ceiling
        else [_orient(CORNELL["ceiling"], centre)], white)
    add("back_wall", [_orient(CORNELL["back_wall"], centre)], white)
    add("green_wall", [_orient(CORNELL["green_wall"], centre)], green)
    r = CORNELL["red_wall"]
    add("red_wall", [_orient([r[0], r[1], r[2]], centre), _orient([r[0], r[2], r[3]], centre)], red)
    for name in ("short_block", "tall_block"):
        quads = np.array(CORNELL[name], float)
        c = quads.reshape(-1, 3).mean(axis=0)
        add(name, [_orient(q, 2 * q.mean(axis=0) - c) for q in quads], white)
    add("light", [_orient(CORNELL["light"], centre)], lamp)
    return s, faces


def unit_cube(rho, emit_ceiling=1.0):
    """Closed unit cube, faces inward, one patch-group per face; the ceiling (z=1) emits exitance
    emit_ceiling (radiance emit/pi). Returns (scene, faces in order floor, ceiling, x0, x1, y0, y1)."""
    s = Scene()
    wall = s.add_material(reflectance=(rho,) * 3)
    lamp = s.add_material(reflectance=(rho,) * 3, emission=(emit_ceiling / np.pi,) * 3)
    quads = box_inward(0, 1, 0, 1, 0, 1)
    verts = np.concatenate(quads)
    faces = np.arange(24).reshape(6, 4)
    mats = [wall, lamp, wall, wall, wall, wall]
    return s, s.add_mesh(verts, faces, material=mats)


def box_inward(x0, x1, y0, y1, z0, z1):
    """Six quads of an axis-aligned box, normals inward: floor, ceiling, x0, x1, y0, y1."""
    return [np.array(q, float) for q in (
        [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0)],
        [(x0, y0, z1), (x0, y1, z1), (x1, y1, z1), (x1, y0, z1)],
        [(x0, y0, z0), (x0, y1, z0), (x0, y1, z1), (x0, y0, z1)],
        [(x1, y0, z0), (x1, y0, z1), (x1, y1, z1), (x1, y1, z0)],
        [(x0, y0, z0), (x0, y0, z1), (x1, y0, z1), (x1, y0, z0)],
        [(x0, y1, z0), (x1, y1, z0), (x1, y1, z1), (x0, y1, z1)])]


def ray_rad_room(rho=0.7, size=(4.0, 6.0, 3.0), light=(1.0, 1.0), radiance=10.0):
    """The seed article's RAY_RAD room: empty, one ceiling light just below the ceiling."""
    s = Scene()
    wall = s.add_material(reflectance=(rho,) * 3)
    lamp = s.add_material(emission=(radiance,) * 3)
    X, Y, Z = size
    quads = box_inward(0, X, 0, Y, 0, Z)
    room = s.add_mesh(np.concatenate(quads), np.arange(24).reshape(6, 4), material=wall)
    lx, ly = light
    z = Z * (1 - 1e-3)
    cx, cy = X / 2, Y / 2
    q = np.array([(cx - lx / 2, cy - ly / 2, z), (cx - lx / 2, cy + ly / 2, z),
                  (cx + lx / 2, cy + ly / 2, z), (cx + lx / 2, cy - ly / 2, z)])
    lamp_faces = s.add_mesh(q, [[0, 1, 2, 3]], material=lamp)
    return s, room, lamp_faces

"""Scenes for the scale benchmark (issue 15: real scenes at scale), each a radiosity_core.Scene.

    from scale_scenes import real_scene, real_subset, tessellate, child_faces, building, write_blend

(a) real_scene(): a scene nobody here made: pybullet_data's samurai_monastry.obj, shipped inside the
    pybullet 3.2.7 wheel (benchmarks/requirements-bench.txt): one mesh of 124,789 triangles (the OBJ's
    201 two-vertex "faces", edges, are left out; 83 triangles have zero area and stay, the solver skips
    them), 81 materials used, about 124 x 121 x 30 m. The OBJ is y-up; it is turned to z-up as its
    samurai.urdf does (a +90 degree turn about x: (x, y, z) -> (x, -z, y)). Lengths in metres (the
    URDF's scale is 1).
    Materials: grey, reflectance = the Rec. 709 luminance of the MTL's Kd (0.2126 R + 0.7152 G +
    0.0722 B), clamped to [0.05, 0.9]. Every Kd in this MTL is 0.64 grey, so every material reads 0.64
    (the per-material path is kept for another OBJ). The MTL's specular terms (Ks 0.5, Ns 96) are left
    out: the scene is Lambertian. Two-sided (the OBJ is an open game mesh, as the add-on would read it).
    Lights: a sun of strength SUN_STRENGTH = 3 W/m^2 (the irradiance on a surface facing it), angle 0
    (hard shadows), travelling along SUN_DIRECTION = normalize(-0.3, -0.4, -0.866) (elevation 60 deg, so
    open level ground gets 3 x 0.866 = 2.6 W/m^2 from it), and a uniform sky of radiance SKY_RADIANCE =
    0.25 W sr^-1 m^-2 on the whole sphere (open level ground: pi x 0.25 = 0.785 W/m^2 from above).
real_subset(n): the n triangles of (a) whose centroids lie nearest SUBSET_CENTRE (a ball whose radius
    gives n triangles), the same materials and lights: the growth rungs (1k, 4k, 16k, 64k).
(b) tessellate(scene, k): every triangle split at its edge midpoints k times (4^k children, shared
    midpoints so the mesh stays connected); child_faces(...) maps points on the parent faces to the
    child face that holds each.
(c) building(triangles=1_000_000): a generated furnished building: storeys of rooms (inward walls,
    floors, ceilings; doors between rooms and windows to the outside, each opening lined with its
    reveals so no light leaks into the wall cavities), an outer shell, a roof and a ground, furniture
    (tables on legs, cabinets, beds, shelves) standing on the floors, every surface gridded into
    squares of one size chosen to reach the triangle count; lit by emissive ceiling quads (area lights)
    and point lights, no sun, no sky.
write_blend(scene, path): any of these as a .blend (bpy), for `radiosity-bake` and Cycles.

Run as a script it prints each scene's size: .venv/bin/python benchmarks/scale_scenes.py"""
import os
import sys
from dataclasses import dataclass

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
try:                       # the installed (editable) radiosity_core, or one put first on PYTHONPATH
    import radiosity_core  # noqa: F401
except ImportError:
    sys.path.insert(0, ROOT)

import radiosity_core as rc  # noqa: E402

OBJ_NAME = "samurai_monastry.obj"
SUN_DIRECTION = np.array([-0.3, -0.4, -0.866]) / np.linalg.norm([-0.3, -0.4, -0.866])
SUN_STRENGTH = 3.0
SKY_RADIANCE = 0.25
RHO_RANGE = (0.05, 0.9)
SUBSET_CENTRE = np.array([0.0, 0.0, 0.0])   # m, z-up: near the middle of the monastery's footprint, on the ground


@dataclass
class TriMesh:
    vertices: np.ndarray     # (V,3) float64, z-up metres
    tris: np.ndarray         # (T,3) int64
    mat: np.ndarray          # (T,) index into rho
    rho: np.ndarray          # (M,) grey reflectance per material
    names: list              # (M,) material names


def obj_path():
    import pybullet_data
    return os.path.join(pybullet_data.getDataPath(), OBJ_NAME)


def _mtl_kd(path):
    kd, name = {}, None
    with open(path) as fh:
        for line in fh:
            p = line.split()
            if not p:
                continue
            if p[0] == "newmtl":
                name = " ".join(p[1:])
            elif p[0] == "Kd" and name is not None:
                kd[name] = np.array([float(x) for x in p[1:4]])
    return kd


def load_obj(path=None):
    """The OBJ's triangles, z-up, with a grey reflectance per material (see the module's docstring)."""
    path = path or obj_path()
    verts, tris, mats, names, mtl = [], [], [], [], None
    cur = -1
    index = {}
    with open(path) as fh:
        for line in fh:
            if line.startswith("v "):
                verts.append(line.split()[1:4])
            elif line.startswith("f "):
                idx = [int(x.split("/")[0]) for x in line.split()[1:]]
                for k in range(1, len(idx) - 1):          # polygons fanned; 2-vertex "faces" (edges) dropped
                    tris.append((idx[0], idx[k], idx[k + 1]))
                    mats.append(cur)
            elif line.startswith("usemtl"):
                name = line.split(None, 1)[1].strip()
                cur = index.setdefault(name, len(names))
                if cur == len(names):
                    names.append(name)
            elif line.startswith("mtllib"):
                mtl = os.path.join(os.path.dirname(path), line.split(None, 1)[1].strip())
    v = np.array(verts, float)
    v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], 1)          # y-up -> z-up (+90 deg about x, samurai.urdf)
    t = np.array(tris, np.int64)
    t = np.where(t > 0, t - 1, t + len(v))                  # OBJ indices: 1-based, negative = from the end
    m = np.array(mats, np.int64)
    if (m < 0).any():                                       # faces before any usemtl: a default material
        names.append("(none)")
        m[m < 0] = len(names) - 1
    kd = _mtl_kd(mtl) if mtl and os.path.exists(mtl) else {}
    lum = np.array([float(kd[n] @ [0.2126, 0.7152, 0.0722]) if n in kd else 0.5 for n in names])
    return TriMesh(v, t, m, np.clip(lum, *RHO_RANGE), names)


def add_sun_and_sky(scene):
    scene.add_sun_light(SUN_DIRECTION, strength=SUN_STRENGTH, angle=0.0)
    scene.set_sky(SKY_RADIANCE)


def mesh_scene(mesh, two_sided=True, lights=add_sun_and_sky):
    """A TriMesh as a Scene: one material per distinct reflectance, one mesh."""
    scene = rc.Scene()
    uniq, inv = np.unique(mesh.rho, return_inverse=True)
    ids = np.array([scene.add_material(reflectance=float(r)) for r in uniq])
    scene.add_mesh(mesh.vertices, mesh.tris, material=ids[inv[mesh.mat]], two_sided=two_sided)
    if lights is not None:
        lights(scene)
    return scene


_CACHE = {}


def monastery():
    if "mesh" not in _CACHE:
        _CACHE["mesh"] = load_obj()
    return _CACHE["mesh"]


def real_scene():
    """(a): the monastery under the sun and the sky, two-sided."""
    return mesh_scene(monastery())


def subset_mesh(n, centre=SUBSET_CENTRE):
    """The n triangles of the monastery whose centroids lie nearest `centre` (their own vertices only)."""
    m = monastery()
    c = m.vertices[m.tris].mean(axis=1)
    d = np.linalg.norm(c - centre, axis=1)
    keep = np.sort(np.argsort(d, kind="stable")[:n])
    tris = m.tris[keep]
    used, inv = np.unique(tris, return_inverse=True)
    return TriMesh(m.vertices[used], inv.reshape(-1, 3), m.mat[keep], m.rho, m.names), float(d[keep].max())


def real_subset(n):
    """The growth rungs: the n triangles nearest SUBSET_CENTRE, same materials and lights, two-sided."""
    return mesh_scene(subset_mesh(n)[0])


# --------------------------------------------------------------------------------------- (b) tessellation

def _split(vertices, tris):
    """One level: each triangle (a, b, c) -> (a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca), the
    four children of triangle i at 4i..4i+3; midpoints shared by the triangles along an edge."""
    T = len(tris)
    e = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])        # ab, bc, ca
    key = np.sort(e, axis=1)
    uniq, inv = np.unique(key[:, 0] * (len(vertices) + 1) + key[:, 1], return_inverse=True)
    first = np.zeros(len(uniq), np.int64)
    first[inv[::-1]] = np.arange(len(inv))[::-1]
    mids = 0.5 * (vertices[key[first, 0]] + vertices[key[first, 1]])
    mid = len(vertices) + inv.reshape(3, T)                                         # (3, T): ab, bc, ca
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    ab, bc, ca = mid
    kids = np.stack([np.stack([a, ab, ca], 1), np.stack([ab, b, bc], 1), np.stack([ca, bc, c], 1),
                     np.stack([ab, bc, ca], 1)], 1).reshape(-1, 3)
    return np.concatenate([vertices, mids]), kids


def tessellate(scene, k):
    """(b): a copy of `scene` with every triangle split at its edge midpoints k times (4^k children,
    those of input face f at f*4^k .. (f+1)*4^k - 1, so face indices map by child_faces). Materials,
    two-sidedness, lights and sky are kept. Every polygon must be a triangle."""
    out = rc.Scene()
    for mat in scene.materials:
        out.add_material(mat.reflectance, mat.emission, mat.transmittance)
    for mesh in scene.meshes:
        tris = np.array(mesh.polygons, dtype=np.int64).reshape(len(mesh.polygons), -1)
        if tris.shape[1] != 3:
            raise ValueError("tessellate: every polygon must be a triangle")
        v = mesh.vertices
        for _ in range(k):
            v, tris = _split(v, tris)
        out.add_mesh(v, tris, material=np.repeat(mesh.material, 4 ** k), two_sided=mesh.two_sided)
    out.point_lights = list(scene.point_lights)
    out.sun_lights = list(scene.sun_lights)
    out.sky = scene.sky.copy()
    return out


def face_triangles(scene):
    """(F,3,3) corner positions of every face of a scene made of triangles."""
    return np.concatenate([m.vertices[np.array(m.polygons, np.int64).reshape(-1, 3)] for m in scene.meshes])


def barycentric(tri, p):
    """Barycentric coordinates (N,3) of points p (N,3) in triangles tri (N,3,3)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1, v2 = b - a, c - a, p - a
    d00, d01, d11 = (v0 * v0).sum(1), (v0 * v1).sum(1), (v1 * v1).sum(1)
    d20, d21 = (v2 * v0).sum(1), (v2 * v1).sum(1)
    den = d00 * d11 - d01 * d01
    v = (d11 * d20 - d01 * d21) / den
    w = (d00 * d21 - d01 * d20) / den
    return np.stack([1 - v - w, v, w], 1)


def child_faces(tri, points, faces, k):
    """The face of tessellate(scene, k) holding each point (N,3) that lies on input face faces (N,);
    tri: the input faces' corners (face_triangles of the input scene, or just those faces' rows)."""
    lam = barycentric(tri[faces] if len(tri) != len(points) else tri, points)
    local = np.zeros(len(points), np.int64)
    for _ in range(k):
        u, v, w = lam.T
        c = np.where(u >= 0.5, 0, np.where(v >= 0.5, 1, np.where(w >= 0.5, 2, 3)))
        new = np.stack([np.where(c == 0, 2 * u - 1, np.where(c == 3, 1 - 2 * w, 2 * u)),
                        np.where(c == 1, 2 * v - 1, np.where(c == 3, 1 - 2 * u, 2 * v)),
                        np.where(c == 2, 2 * w - 1, np.where(c == 3, 1 - 2 * v, 2 * w))], 1)
        lam = new
        local = local * 4 + c
    return np.asarray(faces, np.int64) * 4 ** k + local


# --------------------------------------------------------------------------------------- (c) the building

class _Builder:
    """Rectangles gridded into squares of side h (two triangles each), per material and sidedness."""

    def __init__(self, h):
        self.h = h
        self.parts = {}       # (material name, two_sided) -> [vertex arrays, triangle arrays, count]
        self.lights = []      # point lights: (position, power)

    def rect(self, o, u, v, mat, two_sided=False, cells=None):
        """The rectangle o + s u + t v (s, t in [0, 1]); its front faces u x v."""
        o, u, v = (np.asarray(x, float) for x in (o, u, v))
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        if lu <= 1e-9 or lv <= 1e-9:
            return
        nu, nv = cells or (max(1, int(np.ceil(lu / self.h - 1e-9))), max(1, int(np.ceil(lv / self.h - 1e-9))))
        s, t = np.meshgrid(np.linspace(0, 1, nu + 1), np.linspace(0, 1, nv + 1), indexing="ij")
        V = o + s.reshape(-1, 1) * u + t.reshape(-1, 1) * v
        i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
        q = (i * (nv + 1) + j).ravel()
        a, b, c, d = q, q + (nv + 1), q + (nv + 1) + 1, q + 1          # (s,t) (s+1,t) (s+1,t+1) (s,t+1)
        T = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
        part = self.parts.setdefault((mat, two_sided), [[], [], 0])
        part[0].append(V)
        part[1].append(T + part[2])
        part[2] += len(V)

    def box(self, lo, hi, mat, bottom=True):
        """A closed box [lo, hi], faces outward (the bottom left out where it stands on a floor)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        dx, dy, dz = hi - lo
        X, Y, Z = np.array([dx, 0, 0]), np.array([0, dy, 0]), np.array([0, 0, dz])
        self.rect(lo + Z, X, Y, mat)                       # top (+z)
        if bottom:
            self.rect(lo, Y, X, mat)                       # bottom (-z)
        self.rect(lo, X, Z, mat)                           # -y
        self.rect(lo + Y, Z, X, mat)                       # +y
        self.rect(lo, Z, Y, mat)                           # -x
        self.rect(lo + X, Y, Z, mat)                       # +x

    def wall(self, o, u, v, holes, mat, two_sided=False):
        """Rectangle o + s u + t v minus rectangular holes given as (s0, s1, t0, t1) in metres along u, v
        (holes side by side along u, none overlapping): cut into strips around them."""
        u, v = np.asarray(u, float), np.asarray(v, float)
        lu, lv = np.linalg.norm(u), np.linalg.norm(v)
        eu, ev = u / lu, v / lv
        o = np.asarray(o, float)
        s = 0.0
        for s0, s1, t0, t1 in sorted(holes):
            self.rect(o + s * eu, (s0 - s) * eu, v, mat, two_sided)                   # left of the hole
            self.rect(o + s0 * eu, (s1 - s0) * eu, t0 * ev, mat, two_sided)           # below
            self.rect(o + s0 * eu + t1 * ev, (s1 - s0) * eu, (lv - t1) * ev, mat, two_sided)   # above
            s = s1
        self.rect(o + s * eu, (lu - s) * eu, v, mat, two_sided)

    def reveal(self, o, u, v, depth_dir, hole, mat, sill=True):
        """The four faces lining a hole (s0, s1, t0, t1) of the wall o + s u + t v through a wall of
        depth |depth_dir| (the hole's inside faces, facing its axis)."""
        eu, ev = (np.asarray(x, float) / np.linalg.norm(x) for x in (u, v))
        D = np.asarray(depth_dir, float)
        o = np.asarray(o, float)
        s0, s1, t0, t1 = hole
        c00, c10, c01 = o + s0 * eu + t0 * ev, o + s1 * eu + t0 * ev, o + s0 * eu + t1 * ev
        w, h = (s1 - s0) * eu, (t1 - t0) * ev

        def face(p, a, b, inward):
            if np.dot(np.cross(a, b), inward) < 0:
                a, b = b, a
            self.rect(p, a, b, mat)
        if sill:
            face(c00, w, D, ev)                  # the sill (bottom), facing up into the hole
        face(c01, w, D, -ev)                     # the head, facing down
        face(c00, h, D, eu)                      # left jamb, facing +u
        face(c10, h, D, -eu)                     # right jamb

    def scene(self, reflectance, emission):
        s = rc.Scene()
        ids = {}
        for (mat, two), (V, T, _) in sorted(self.parts.items()):
            if mat not in ids:
                ids[mat] = s.add_material(reflectance=reflectance.get(mat, 0.0), emission=emission.get(mat, 0.0))
            s.add_mesh(np.concatenate(V), np.concatenate(T), material=ids[mat], two_sided=two)
        for pos, power in self.lights:
            s.add_point_light(pos, power=power, radius=0.0)
        return s

    def triangles(self):
        return sum(sum(len(t) for t in T) for _, T, _ in self.parts.values())


BUILDING_RHO = {"floor": 0.35, "ceiling": 0.8, "wall": 0.7, "facade": 0.5, "roof": 0.3, "ground": 0.25,
                "reveal": 0.6, "wood": 0.45, "cabinet": 0.6, "bed": 0.55, "shelf": 0.5, "lamp": 0.0}
LAMP_RADIANCE = 40.0       # W sr^-1 m^-2 of each emissive ceiling quad (0.8 x 0.8 m: pi x 40 x 0.64 = 80 W)
POINT_POWER = 80.0         # W of each point light (Cycles' convention: irradiance P / (4 pi d^2))


def _furnish(b, x0, y0, z0, W, D, H, rng):
    """Furniture on the floor of the room [x0, x0+W] x [y0, y0+D] at height z0: a table on legs with
    a box lamp-stand on it, a cabinet and shelves against walls, a bed; all standing on the floor."""
    tx, ty = x0 + W * rng.uniform(0.35, 0.5), y0 + D * rng.uniform(0.35, 0.5)
    tw, td, th, leg = 1.4, 0.8, 0.75, 0.06
    b.box((tx, ty, z0 + th - 0.04), (tx + tw, ty + td, z0 + th), "wood")                  # table top
    for lx, ly in ((tx, ty), (tx + tw - leg, ty), (tx, ty + td - leg), (tx + tw - leg, ty + td - leg)):
        b.box((lx, ly, z0), (lx + leg, ly + leg, z0 + th - 0.04), "wood", bottom=False)   # legs on the floor
    b.box((tx + 0.3, ty + 0.2, z0 + th), (tx + 0.6, ty + 0.5, z0 + th + 0.3), "cabinet", bottom=False)  # on the table
    b.box((x0 + 0.05, y0 + D - 0.6, z0), (x0 + 1.05, y0 + D - 0.05, z0 + 1.9), "cabinet", bottom=False)   # wardrobe
    b.box((x0 + W - 2.1, y0 + 0.05, z0), (x0 + W - 0.05, y0 + 1.45, z0 + 0.5), "bed", bottom=False)      # bed
    sx = x0 + W - 1.6
    for k in range(4):                                                                       # shelves
        b.box((sx + 0.03, y0 + D - 0.35, z0 + 0.1 + 0.45 * k), (sx + 1.17, y0 + D - 0.05, z0 + 0.13 + 0.45 * k),
              "shelf")
    for px in (sx, sx + 1.17):
        b.box((px, y0 + D - 0.35, z0), (px + 0.03, y0 + D - 0.05, z0 + 1.5), "shelf", bottom=False)


def _plan(storeys, nx, ny, h, seed=3):
    W, D, H, t, slab = 5.0, 4.0, 2.8, 0.2, 0.3
    b = _Builder(h)
    rng = np.random.default_rng(seed)
    X, Y = nx * (W + t) + t, ny * (D + t) + t
    Zs = storeys * (H + slab)
    win = (1.4, 1.2, 0.9)           # width, height, sill
    door = (0.9, 2.1)
    for s in range(storeys):
        z0 = s * (H + slab)
        for i in range(nx):
            for j in range(ny):
                x0, y0 = t + i * (W + t), t + j * (D + t)
                ex, ey = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
                ez = np.array([0, 0, 1.0])
                b.rect((x0, y0, z0), W * ex, D * ey, "floor")                     # floor, up
                b.rect((x0, y0, z0 + H), D * ey, W * ex, "ceiling")               # ceiling, down
                # walls facing into the room: (origin, u, v) with u x v pointing in
                walls = {"-y": ((x0 + W, y0, z0), -W * ex, H * ez), "+y": ((x0, y0 + D, z0), W * ex, H * ez),
                         "-x": ((x0, y0, z0), D * ey, H * ez), "+x": ((x0 + W, y0 + D, z0), -D * ey, H * ez)}
                outside = {"-y": j == 0, "+y": j == ny - 1, "-x": i == 0, "+x": i == nx - 1}
                depth = {"-y": -t * ey, "+y": t * ey, "-x": -t * ex, "+x": t * ex}
                for side, (o, u, v) in walls.items():
                    L = np.linalg.norm(u)
                    holes = []
                    if outside[side]:
                        s0 = 0.5 * (L - win[0])
                        holes.append((s0, s0 + win[0], win[2], win[2] + win[1]))
                    elif side in ("+x", "+y"):       # a door to the next room (its reveal once, from this side)
                        s0 = 0.3 * L
                        holes.append((s0, s0 + door[0], 0.0, door[1]))
                    elif side in ("-x", "-y"):       # the same door seen from the other room
                        s0 = L - 0.3 * L - door[0]
                        holes.append((s0, s0 + door[0], 0.0, door[1]))
                    b.wall(o, u, v, holes, "wall")
                    for hole in holes:
                        if outside[side] or side in ("+x", "+y"):
                            b.reveal(o, u, v, depth[side], hole, "reveal", sill=outside[side])
                            if not outside[side]:       # the floor strip under the door, through the wall
                                eu = u / np.linalg.norm(u)
                                p = np.asarray(o) + hole[0] * eu
                                a, c = (hole[1] - hole[0]) * eu, depth[side]
                                if np.cross(a, c)[2] < 0:
                                    a, c = c, a
                                b.rect(p, a, c, "floor")
                # the light: an emissive quad 1 cm under the ceiling facing down, or a point light
                if (i + j + s) % 2 == 0:
                    cx, cy = x0 + 0.5 * W - 0.4, y0 + 0.5 * D - 0.4
                    b.rect((cx, cy, z0 + H - 0.01), 0.8 * ey, 0.8 * ex, "lamp", cells=(1, 1))
                else:
                    b.lights.append(((x0 + 0.5 * W, y0 + 0.5 * D, z0 + H - 0.5), POINT_POWER))
                _furnish(b, x0, y0, z0, W, D, H, rng)
    # the outer shell (facing out) with the windows' holes, storey by storey; the roof; the ground
    shell = {"-y": ((0, 0, 0), np.array([X, 0, 0]), "x"), "+y": ((X, Y, 0), np.array([-X, 0, 0]), "x"),
             "-x": ((0, Y, 0), np.array([0, -Y, 0]), "y"), "+x": ((X, 0, 0), np.array([0, Y, 0]), "y")}
    for side, (o, u, axis) in shell.items():
        n_rooms, size = (nx, W) if axis == "x" else (ny, D)
        holes = []
        L = np.linalg.norm(u)
        for s in range(storeys):
            z0 = s * (H + slab)
            for r in range(n_rooms):
                # room r's window centre along u (the rooms run against u on the +y and -x sides)
                c = t + r * (size + t) + 0.5 * size
                c = c if side in ("-y", "+x") else L - c
                holes.append((c - 0.5 * win[0], c + 0.5 * win[0], z0 + win[2], z0 + win[2] + win[1]))
        # the wall() helper cuts holes side by side along u: cut the facade storey by storey instead
        for s in range(storeys):
            z0, z1 = s * (H + slab), (s + 1) * (H + slab) if s < storeys - 1 else Zs
            hs = [(a, c, lo - z0, hi - z0) for a, c, lo, hi in holes if z0 <= lo < z1]
            b.wall(np.asarray(o, float) + np.array([0, 0, z0]), u, np.array([0, 0, z1 - z0]), hs, "facade")
    b.rect((0, 0, Zs), np.array([X, 0, 0]), np.array([0, Y, 0]), "roof")
    g = 8.0
    for o, u, v in (((-g, -g, 0), (X + 2 * g, 0, 0), (0, g, 0)), ((-g, Y, 0), (X + 2 * g, 0, 0), (0, g, 0)),
                    ((-g, 0, 0), (g, 0, 0), (0, Y, 0)), ((X, 0, 0), (g, 0, 0), (0, Y, 0))):
        b.rect(o, u, v, "ground")                       # the ground around the building (none under it)
    return b


def building(triangles=1_000_000, storeys=3, nx=4, ny=3):
    """(c): the furnished building, its grid size chosen so the scene has about `triangles` triangles.
    Returns (scene, info) with info: grid size h (m), triangles, rooms, lamps, point lights."""
    h = 0.5
    for _ in range(6):              # the count scales about as 1/h^2; small parts keep at least one cell
        n = _plan(storeys, nx, ny, h).triangles()
        if abs(n - triangles) < 0.03 * triangles:
            break
        h *= np.sqrt(n / triangles)
    b = _plan(storeys, nx, ny, h)
    rooms = storeys * nx * ny
    scene = b.scene(BUILDING_RHO, {"lamp": LAMP_RADIANCE})
    return scene, dict(h=h, triangles=b.triangles(), rooms=rooms, point_lights=len(b.lights),
                       lamps=rooms - len(b.lights))


# --------------------------------------------------------------------------------------- .blend

def write_blend(scene, path, name="scene"):
    """Write a Scene as a .blend (bpy): see to_bpy. The add-on reads it back as the same scene (it
    leaves out zero-area faces and decides two-sidedness itself: open meshes two-sided)."""
    import bpy
    to_bpy(scene, name)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(path))


def to_bpy(scene, name="scene", single_object=False, one_sided_emitters=False):
    """The Scene in a fresh bpy session: one object per mesh (or one for all, single_object), a Diffuse
    BSDF per material (Emission for emitters), the sun as a Sun light (angle 0), point lights as Point
    lights, the sky as the world's Background colour (strength 1). one_sided_emitters: the back of an
    emitter black (for Cycles, whose emissive meshes emit from both sides; the add-on cannot read the
    mix this takes, so the .blend for radiosity-bake keeps the plain Emission). Returns the mesh objects."""
    import bpy
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bs = bpy.context.scene
    mats = []
    for i, m in enumerate(scene.materials):
        mat = bpy.data.materials.new(f"m{i}")
        mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        if np.any(m.emission > 0):
            sh = nt.nodes.new("ShaderNodeEmission")
            sh.inputs["Color"].default_value = (*m.emission, 1.0)
            sh.inputs["Strength"].default_value = 1.0
            if one_sided_emitters:     # Cycles' emissive meshes emit from both sides; radiosity_core's, one
                geo = nt.nodes.new("ShaderNodeNewGeometry")
                black = nt.nodes.new("ShaderNodeBsdfDiffuse")
                black.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
                mix = nt.nodes.new("ShaderNodeMixShader")
                nt.links.new(geo.outputs["Backfacing"], mix.inputs[0])
                nt.links.new(sh.outputs["Emission"], mix.inputs[1])
                nt.links.new(black.outputs["BSDF"], mix.inputs[2])
                nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])
            else:
                nt.links.new(sh.outputs["Emission"], out.inputs["Surface"])
        else:
            sh = nt.nodes.new("ShaderNodeBsdfDiffuse")
            sh.inputs["Color"].default_value = (*m.reflectance, 1.0)
            sh.inputs["Roughness"].default_value = 0.0
            nt.links.new(sh.outputs["BSDF"], out.inputs["Surface"])
        mats.append(mat)
    meshes = scene.meshes
    if single_object and len(meshes) > 1:
        from radiosity_core.scene import Mesh
        off = np.cumsum([0] + [len(m.vertices) for m in meshes])
        meshes = [Mesh(np.concatenate([m.vertices for m in meshes]),
                       np.concatenate([np.array(m.polygons, np.int64).reshape(len(m.polygons), -1) + o
                                       for m, o in zip(meshes, off)]),
                       np.concatenate([m.material for m in meshes]), True, 0)]
    objects = []
    for k, mesh in enumerate(meshes):
        tris = np.array(mesh.polygons, np.int64).reshape(len(mesh.polygons), -1)
        me = bpy.data.meshes.new(f"{name}_{k}")
        me.vertices.add(len(mesh.vertices))
        me.vertices.foreach_set("co", mesh.vertices.astype(np.float32).ravel())
        me.loops.add(tris.size)
        me.loops.foreach_set("vertex_index", tris.astype(np.int32).ravel())
        me.polygons.add(len(tris))
        me.polygons.foreach_set("loop_start", np.arange(0, tris.size, tris.shape[1], dtype=np.int32))
        used = np.unique(mesh.material)
        for u in used:
            me.materials.append(mats[int(u)])
        slot = np.searchsorted(used, mesh.material).astype(np.int32)
        me.polygons.foreach_set("material_index", slot)
        me.update(calc_edges=True)
        me.shade_flat()         # flat faces, as the Scene means them (a mesh made like this is smooth by default)
        ob = bpy.data.objects.new(f"{name}_{k}", me)
        bs.collection.objects.link(ob)
        objects.append(ob)
    def light(name, kind, power):
        """A light of `kind` whose energy x colour is `power` per band."""
        ld = bpy.data.lights.new(name, kind)
        ld.energy = float(power.mean())
        ld.color = tuple(power / max(power.mean(), 1e-300))
        return ld

    for i, sun in enumerate(scene.sun_lights):
        ld = light(f"sun{i}", "SUN", sun.strength)
        ld.angle = float(sun.angle)
        ob = bpy.data.objects.new(f"sun{i}", ld)
        z = -sun.direction                                          # a light points along its local -Z
        x = np.cross([0, 0, 1.0], z) if abs(z[2]) < 0.999 else np.array([1.0, 0, 0])
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        M = np.eye(4)
        M[:3, 0], M[:3, 1], M[:3, 2] = x, y, z
        import mathutils
        ob.matrix_world = mathutils.Matrix(M.tolist())
        bs.collection.objects.link(ob)
    for i, pl in enumerate(scene.point_lights):
        ld = light(f"point{i}", "POINT", pl.power)
        ld.shadow_soft_size = float(pl.radius)
        ob = bpy.data.objects.new(f"point{i}", ld)
        ob.location = tuple(pl.position)
        bs.collection.objects.link(ob)
    world = bpy.data.worlds.new("sky")
    world.use_nodes = True
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (*scene.sky, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    bs.world = world
    return objects


def describe(scene):
    tris = sum(len(m.polygons) for m in scene.meshes)
    area = 0.0
    for m in scene.meshes:
        p = m.vertices[np.array(m.polygons, np.int64).reshape(-1, 3)]
        area += 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    lo = np.min([m.vertices.min(0) for m in scene.meshes], 0)
    hi = np.max([m.vertices.max(0) for m in scene.meshes], 0)
    return (f"{tris:,} triangles, {len(scene.meshes)} meshes, {len(scene.materials)} materials, area {area:,.0f} m^2, "
            f"extent {' x '.join(f'{x:.1f}' for x in hi - lo)} m, {len(scene.point_lights)} point lights, "
            f"{len(scene.sun_lights)} suns, sky {scene.sky[0]:g}")


if __name__ == "__main__":
    import argparse
    import time
    ap = argparse.ArgumentParser(description="print the scale benchmark's scenes")
    ap.add_argument("--building", type=int, default=1_000_000, help="the building's triangle target")
    ap.add_argument("--blend", help="write the real scene as this .blend")
    a = ap.parse_args()
    t = time.perf_counter()
    s = real_scene()
    print(f"real: {describe(s)} ({time.perf_counter() - t:.1f} s)")
    for n in (1000, 4000, 16000, 64000):
        m, r = subset_mesh(n)
        print(f"subset {n}: radius {r:.2f} m, {describe(mesh_scene(m))}")
    t = time.perf_counter()
    s4 = tessellate(s, 1)
    print(f"4x: {describe(s4)} ({time.perf_counter() - t:.1f} s)")
    t = time.perf_counter()
    sb, info = building(a.building)
    print(f"building: {describe(sb)}, {info} ({time.perf_counter() - t:.1f} s)")
    if a.blend:
        write_blend(s, a.blend)
        print("wrote", a.blend)

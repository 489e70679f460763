"""Closed-form references (docs/references.md section 1) and small scene builders for tests/core.

Written here from the formulas, independently of radiosity_core (the solver's own lambert.py is
not used as a reference). Checked against the reference table of docs/references.md 1 in
test_formfactors_closed_form.py::test_reference_formulas_reproduce_the_published_table."""
import math

import numpy as np

import radiosity_core as rc


# -- form factors ---------------------------------------------------------------------------------
def f_parallel(a, b, c):
    """Howell C-11: identical, parallel, directly opposed rectangles a x b at separation c."""
    X, Y = a / c, b / c
    return 2 / (math.pi * X * Y) * (
        math.log(math.sqrt((1 + X * X) * (1 + Y * Y) / (1 + X * X + Y * Y)))
        + X * math.sqrt(1 + Y * Y) * math.atan(X / math.sqrt(1 + Y * Y))
        + Y * math.sqrt(1 + X * X) * math.atan(Y / math.sqrt(1 + X * X))
        - X * math.atan(X) - Y * math.atan(Y))


def f_perpendicular(l, w, h):
    """Howell C-14: from A1 = w x l to A2 = h x l, perpendicular, sharing the edge of length l."""
    H, W = h / l, w / l
    s = H * H + W * W
    log = (math.log((1 + W * W) * (1 + H * H) / (1 + s))
           + W * W * math.log(W * W * (1 + s) / ((1 + W * W) * s))
           + H * H * math.log(H * H * (1 + s) / ((1 + H * H) * s)))
    return 1 / (math.pi * W) * (W * math.atan(1 / W) + H * math.atan(1 / H)
                                - math.sqrt(s) * math.atan(1 / math.sqrt(s)) + log / 4)


def f_discs(r1, r2, h):
    """Coaxial parallel discs: from disc r1 to disc r2 at separation h."""
    R1, R2 = r1 / h, r2 / h
    X = 1 + (1 + R2 * R2) / (R1 * R1)
    return 0.5 * (X - math.sqrt(X * X - 4 * (R2 / R1) ** 2))


def f_corner(a, b, c):
    """Differential element to a parallel a x b rectangle at height c, normal through a corner."""
    A, B = a / c, b / c
    return 1 / (2 * math.pi) * (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A))
                                + B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B)))


def f_point_rect(x, y, x0, x1, y0, y1, c):
    """Upward differential element at (x, y, 0) to the parallel rectangle [x0,x1]x[y0,y1] at height
    c: the four signed corner pieces of configuration-factor algebra."""
    def piece(u, v):   # signed: rectangle from the foot point to the corner (u, v)
        if u == 0 or v == 0:
            return 0.0
        return math.copysign(1, u) * math.copysign(1, v) * f_corner(abs(u), abs(v), c)
    return (piece(x1 - x, y1 - y) - piece(x0 - x, y1 - y) - piece(x1 - x, y0 - y) + piece(x0 - x, y0 - y))


def ngon_circumradius(r, n):
    """Circumradius of the regular n-gon whose area is that of the disc of radius r."""
    return r * math.sqrt(2 * math.pi / (n * math.sin(2 * math.pi / n)))


# -- geometry -------------------------------------------------------------------------------------
def rect_z(x0, x1, y0, y1, z, up=True):
    """Axis-aligned rectangle in the plane z, front facing +z (up) or -z."""
    v = np.array([(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)], float)
    return v if up else v[::-1].copy()


def ngon_z(r, z, n, up=True):
    R = ngon_circumradius(r, n)
    a = 2 * np.pi * np.arange(n) / n
    v = np.stack([R * np.cos(a), R * np.sin(a), np.full(n, float(z))], 1)
    return v if up else v[::-1].copy()


def normal_of(poly):
    p = np.asarray(poly, float)
    n = np.zeros(3)
    for i in range(len(p)):
        n += np.cross(p[i], p[(i + 1) % len(p)])
    return n / np.linalg.norm(n)


def add_box(scene, bounds, material, outward=False):
    """Closed axis-aligned box (six quads) with normals inward (a room) or outward (a solid)."""
    from radiosity_core.scenes import box_inward
    quads = box_inward(*bounds)
    if outward:
        quads = [q[::-1].copy() for q in quads]
    return scene.add_mesh(np.concatenate(quads), np.arange(24).reshape(6, 4), material=material)


def closed_room(rhos, emissions, bounds=(0, 1, 0, 1.5, 0, 0.8)):
    """A closed box room, one material per face (floor, ceiling, x0, x1, y0, y1)."""
    s = rc.Scene()
    mats = [s.add_material(reflectance=(r,) * 3, emission=(e,) * 3) for r, e in zip(rhos, emissions)]
    faces = add_box(s, bounds, mats)
    return s, faces


def energy_residual(stats):
    """max over bands of |emitted - absorbed - escaped - unsent| / emitted."""
    e = np.asarray(stats["emitted"], float)
    bal = e - np.asarray(stats["absorbed"]) - np.asarray(stats["escaped"]) - np.asarray(stats["unsent"])
    return float(np.max(np.abs(bal) / np.maximum(e, 1e-300)))

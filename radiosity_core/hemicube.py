"""Hemi-cube delta form factors (Cohen & Greenberg 1985), precomputed per resolution.

Pixel-centre rays through the hemi-cube's top and four half side faces fill exactly the item buffer
a point-sampled z-buffer would; Embree is the rasteriser. The table is normalised to sum to 1
(docs/references.md 5.6: an unnormalised sum 1+delta becomes a rho*delta/(1-rho) error in closed rooms)."""
from functools import lru_cache

import numpy as np


@lru_cache(maxsize=8)
def table(resolution):
    """Unit directions (K,3) in the local frame (z = normal) and their delta form factors (K,)."""
    R = int(resolution)
    c = -1 + (np.arange(R) + 0.5) * 2 / R           # top-face pixel centres
    h = (np.arange(R // 2) + 0.5) * 2 / R           # side-face heights (0, 1)
    dA = (2 / R) ** 2
    x, y = np.meshgrid(c, c, indexing="ij")
    top = np.stack([x.ravel(), y.ravel(), np.ones(R * R)], axis=1)
    w_top = dA / (np.pi * (x.ravel() ** 2 + y.ravel() ** 2 + 1) ** 2)
    s, z = np.meshgrid(c, h, indexing="ij")
    s, z = s.ravel(), z.ravel()
    w_side = z * dA / (np.pi * (s ** 2 + z ** 2 + 1) ** 2)
    one = np.ones_like(s)
    sides = [np.stack([one, s, z], 1), np.stack([-one, s, z], 1), np.stack([s, one, z], 1), np.stack([s, -one, z], 1)]
    dirs = np.concatenate([top] + sides)
    w = np.concatenate([w_top] + [w_side] * 4)
    raw_sum = float(w.sum())
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    w = w / raw_sum
    dirs.setflags(write=False)
    w.setflags(write=False)
    return dirs, w, raw_sum


def frame(normal, angle, tangent=None):
    """Orthonormal tangents (t1, t2) about `normal`, rotated by `angle` (the per-patch random turn
    that breaks the beat between the pixel grid and regular meshes). Measured from `tangent` (a
    direction of the patch itself, so the frame turns with the scene) or from a world axis."""
    n = normal / np.linalg.norm(normal)
    t1 = None
    if tangent is not None:
        t1 = tangent - np.dot(tangent, n) * n
        t1 = t1 / np.linalg.norm(t1) if np.linalg.norm(t1) > 1e-12 else None
    if t1 is None:
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        t1 = np.cross(n, a)
        t1 /= np.linalg.norm(t1)
    t2 = np.cross(n, t1)
    c, s = np.cos(angle), np.sin(angle)
    return c * t1 + s * t2, -s * t1 + c * t2, n


def world_directions(resolution, normal, angle, tangent=None):
    d, w, _ = table(resolution)
    return d @ np.array(frame(normal, angle, tangent)), w

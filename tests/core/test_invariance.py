"""Invariance of the face radiance under scale, translation, rotation and face order, and
determinism for a seed. Scene: a closed 2 x 2 x 1.5 room, a coloured box floating 0.1 above its
floor (so occlusion is on and the hemi-cube path runs), a 0.6 x 0.6 light 0.01 below the ceiling.

Rotation and face order may move the answer by as much as another seed does (the hemi-cube's random
turns are then other draws): the bound is 1.5 x the largest change that seeds 2-4 make, measured in
the test. Measured on draft (2026-12-18, each loose part of the one mesh sized by its own extent, so
the box has 3x the elements it had when sized by the room: 1056 elements): seeds 0.2-1.15 %, random
rotations (seeds 3, 7, 11) 0.4-1.5 %, an axis cycle 1.57 % (the turns are keyed by position),
permuting the faces below that. (At e4ca427, 348 elements: seeds 0.2-0.4 %, rotations 0.14 %.)
Scale and translation are held to 0.1 %; measured since the shadow-sample lattice is turned (the
near-field and direct shadow rays no longer run in grid planes through the box's element edges,
where rounding decided): 1e-15 at scales 1e-3, 10, 1e3, 1e4 and 1.5e-11 for a 1e5 translation,
with every method (before: 0.104 % at 1e-3 on draft, 1.66 % at scale 10 with method='raytrace')."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import box_inward
from closed_form import rect_z

N_FACES = 13


def build(transform=lambda v: v, order=None, z0=0.1):
    quads = list(box_inward(0, 2, 0, 2, 0, 1.5))
    quads += [q[::-1].copy() for q in box_inward(0.6, 1.2, 0.5, 1.1, z0, 0.6)]
    quads += [rect_z(0.8, 1.4, 0.7, 1.3, 1.49, up=False)]
    mats = [0] * 6 + [1] * 6 + [2]
    order = np.arange(N_FACES) if order is None else np.asarray(order)
    s = rc.Scene()
    s.add_material(reflectance=(0.6, 0.5, 0.4))
    s.add_material(reflectance=(0.3, 0.7, 0.5))
    s.add_material(emission=(5.0, 5.0, 5.0))
    V = np.concatenate([transform(quads[i]) for i in order])
    s.add_mesh(V, np.arange(4 * N_FACES).reshape(N_FACES, 4), material=[mats[i] for i in order])
    return s


def solve(scene, **kw):
    return rc.solve(scene, rc.Settings.preset("draft", **kw))


@pytest.fixture(scope="module")
def base():
    res = solve(build())
    assert res.stats["occlusion"]
    assert np.all(res.face_radiance > 0)
    return res


@pytest.fixture(scope="module")
def seed_bound(base):
    """1.5 x the largest change of a face's radiance that another seed makes (the solver's own scatter)."""
    change = max(max_rel(solve(build(), seed=k).face_radiance, base.face_radiance) for k in (2, 3, 4))
    assert change > 0
    return 1.5 * change


def rotation(seed):
    Q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    if np.linalg.det(Q) < 0:      # a proper rotation: a reflection would turn every face inside out
        Q[:, 0] *= -1
    return Q


def max_rel(a, b):
    return float(np.max(np.abs(a / b - 1)))


@pytest.mark.parametrize("k", [1e-3, 1e3])
def test_scale(base, k):
    res = solve(build(lambda v: v * k))
    assert max_rel(res.face_radiance, base.face_radiance) < 1e-3


def test_translation_far_from_the_origin(base):
    res = solve(build(lambda v: v + np.array([1e5, -1e5, 1e5])))
    assert max_rel(res.face_radiance, base.face_radiance) < 1e-3


def test_raytrace_scale():
    a = solve(build(), method="raytrace")
    b = solve(build(lambda v: v * 10), method="raytrace")
    assert max_rel(b.face_radiance, a.face_radiance) < 1e-3


def test_exact_quarter_turn(base, seed_bound):
    cycle = np.array([[0, 0, 1], [1, 0, 0], [0, 1, 0]], float)     # x->y->z->x, det +1
    res = solve(build(lambda v: v @ cycle.T))
    assert max_rel(res.face_radiance, base.face_radiance) < seed_bound


@pytest.mark.parametrize("seed", [3, 7])
def test_random_rotation(base, seed_bound, seed):
    Q = rotation(seed)
    res = solve(build(lambda v: v @ Q.T))
    assert res.stats["elements"] == base.stats["elements"]          # the same discretisation
    assert max_rel(res.face_radiance, base.face_radiance) < seed_bound


def test_face_order(base, seed_bound):
    perm = np.random.default_rng(5).permutation(N_FACES)
    res = solve(build(order=perm))
    L = np.empty_like(res.face_radiance)
    L[perm] = res.face_radiance        # face k of the permuted scene is original face perm[k]
    assert max_rel(L, base.face_radiance) < seed_bound


def test_determinism(base):
    again = solve(build())
    assert np.array_equal(again.face_radiance, base.face_radiance)
    assert np.array_equal(again.element_radiance, base.element_radiance)
    for k in ("shots", "rays", "elements", "patches"):
        assert again.stats[k] == base.stats[k]
    for k in ("emitted", "absorbed", "escaped", "unsent"):
        assert np.array_equal(again.stats[k], base.stats[k])
    # and the seed matters (so determinism is not a constant answer): measured 0.2 %
    other = solve(build(), seed=2)
    assert not np.array_equal(other.face_radiance, base.face_radiance)
    assert max_rel(other.face_radiance, base.face_radiance) < 0.01

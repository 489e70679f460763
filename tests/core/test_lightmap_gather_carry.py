"""Lightmaps where the result gathers the indirect light at each point (the tessellated room: its
patches are clusters of small triangles). A supersampled texel's footprint samples interpolate the
indirect light between elements and take on the difference the gather made at the texel's centre
(lightmap.bake(carry=True), the default) instead of gathering themselves: the lightmap reads about
what a gather at every sample gives, for a fraction of the rays."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core import lightmap
from radiosity_core.unwrap import unwrap
from test_tessellation import scene


@pytest.fixture(scope="module")
def room():
    s = scene(8)
    solver = rc.Solver(s, rc.Settings.preset("draft"))
    while not solver.step(1.0):
        pass
    r = solver.result()
    assert r.gathers
    # the whole room in one atlas: its walls, floor and box are charts of their own, each with a ring
    V, F, faces = [], [], []
    for m in s.meshes:
        F += [np.asarray(p) + sum(len(v) for v in V) for p in m.polygons]
        V.append(m.vertices)
        faces += list(m.first_face + np.arange(len(m.polygons)))
    V = np.concatenate(V)
    uw = unwrap(V, F, None, texel_density=8, padding=3)
    return solver, r, uw, V, np.array(faces)


def _bake(room, carry):
    solver, r, uw, V, faces = room
    rays = solver.model.caster.rays
    lm = lightmap.bake(r, uw, V, faces, carry=carry)
    return lm, solver.model.caster.rays - rays


@pytest.fixture(scope="module")
def both(room):
    return _bake(room, True), _bake(room, False)


def test_carried_lightmap_reads_what_gathering_at_every_sample_gives(both):
    (carried, rays_carried), (gathered, rays_gathered) = both
    assert carried.stats["supersampled"] > 0 and carried.stats["ring_texels"] > 0
    keep = carried.filled & gathered.filled
    a, b = carried.image[keep].sum(1), gathered.image[keep].sum(1)
    # measured: 0.5 % RMS; 17 of 5,392 texels more than 5 % of the mean off, at most 14 % (beside
    # the box, where the gather's difference from the interpolated light changes within a texel);
    # draft's own error is 1.7 % on the Cornell box
    off = np.abs(a - b) / b.mean()
    assert np.sqrt(np.mean(off ** 2)) < 0.01, np.sqrt(np.mean(off ** 2))
    assert np.mean(off > 0.05) < 0.01 and off.max() < 0.2, (np.mean(off > 0.05), off.max())
    # measured 2.7x fewer: the centres and the ring are gathered either way, the samples not
    assert rays_carried < 0.5 * rays_gathered, (rays_carried, rays_gathered)


def test_the_carry_leaves_each_texel_centre_as_gathered(both):
    """A covered texel that is not supersampled holds the gathered value at its centre, carried or
    not: only the supersampled ones differ."""
    (carried, _), (gathered, _) = both
    solid = carried.covered & ~carried.ring
    differ = ~np.isclose(carried.image[solid], gathered.image[solid], rtol=1e-12, atol=1e-12).all(axis=1)
    assert 0 < differ.sum() <= carried.stats["supersampled"], (differ.sum(), carried.stats["supersampled"])

"""Lights of the core API against their closed forms (docs/conventions.md, Cycles' conventions), on open
scenes (a single floor quad of reflectance rho: nothing to interreflect, so the result is pure
direct light):

* point light of power P at height d: irradiance P cos / (4 pi r^2), radiance_at = rho E / pi;
* spot light: the same inside its cone, 0 well outside;
* sun of strength S: irradiance S cos; sky of radiance Ls over an open floor: irradiance pi Ls.

Measured on draft (2026-12-13): point light <= 6e-5 relative (radiance_at evaluates the light at
the point itself), spot identical inside, exactly 0 outside; sun and sky exact to 1e-15. Face
averages of a point light on a 20 x 20 floor at d = 1: draft -13.7 % (2-unit elements under a
1-unit-high light: midpoint rule), medium -0.22 % (asserted at medium, 1 %)."""
import math

import numpy as np
import pytest

import radiosity_core as rc
from closed_form import add_box, rect_z

RHO = 0.5


def floor(half=10.0, rho=RHO):
    s = rc.Scene()
    m = s.add_material(reflectance=(rho,) * 3)
    f = s.add_mesh(rect_z(-half, half, -half, half, 0), [[0, 1, 2, 3]], material=m)
    return s, f[0]


def point_expected(P, light, pts, rho=RHO):
    v = np.asarray(light) - pts
    r2 = (v * v).sum(axis=1)
    cos = v[:, 2] / np.sqrt(r2)
    return rho * P * cos / (4 * np.pi * r2) / np.pi


PTS = np.array([[0, 0, 0], [0.5, 0, 0], [1.0, 0.3, 0], [-2.0, 1.5, 0], [4.0, -3.0, 0]], float)


@pytest.mark.parametrize("d", [0.5, 1.0, 3.0])
def test_point_light(d):
    P = 100.0
    s, f = floor()
    s.add_point_light((0, 0, d), power=(P, 2 * P, 3 * P))
    res = rc.solve(s, rc.Settings.preset("draft"))
    L = res.radiance_at(PTS, [f] * len(PTS))
    exp = point_expected(P, (0, 0, d), PTS)
    np.testing.assert_allclose(L[:, 0], exp, rtol=1e-3)
    np.testing.assert_allclose(L[:, 1:], exp[:, None] * [2, 3], rtol=1e-3)     # power per band
    assert res.stats["escaped"][0] > 0        # an open floor


def test_point_light_face_average_conserves_its_flux():
    # the floor intercepts P Omega / (4 pi), Omega the solid angle of the floor from the light
    P, d, a = 100.0, 1.0, 10.0
    s, f = floor(a)
    s.add_point_light((0, 0, d), power=(P,) * 3)
    res = rc.solve(s, rc.Settings.preset("medium"))
    omega = 4 * math.asin(a * a / math.sqrt((a * a + d * d) ** 2))
    expect = RHO * P * omega / (4 * np.pi) / (np.pi * (2 * a) ** 2)
    assert res.face_radiance[f, 0] == pytest.approx(expect, rel=0.01)


def test_point_light_below_the_floor_gives_nothing():
    s, f = floor()
    s.add_point_light((0, 0, -1.0), power=(100.0,) * 3)     # behind the one-sided floor
    res = rc.solve(s, rc.Settings.preset("draft"))
    assert np.all(res.radiance_at(PTS, [f] * len(PTS)) == 0)


def test_spot_light_inside_and_outside_its_cone():
    P, d = 100.0, 1.0
    size = np.pi / 3                                     # 60 degrees full angle: edge at r = tan 30 = 0.577
    s, f = floor()
    s.add_spot_light((0, 0, d), (0, 0, -1), power=(P,) * 3, spot_size=size, spot_blend=0.1)
    res = rc.solve(s, rc.Settings.preset("draft"))
    inside = np.array([[0, 0, 0], [0.2, 0.1, 0], [0.0, -0.4, 0]], float)       # <= 21.8 degrees off axis
    outside = np.array([[1.0, 0, 0], [0, 2.0, 0], [-3, -3, 0]], float)          # >= 45 degrees
    np.testing.assert_allclose(res.radiance_at(inside, [f] * 3)[:, 0], point_expected(P, (0, 0, d), inside), rtol=1e-3)
    assert np.all(res.radiance_at(outside, [f] * 3) == 0)
    # the blend falls off monotonically across the edge
    edge = np.array([[x, 0, 0] for x in np.linspace(0.45, 0.7, 11)])
    ratio = res.radiance_at(edge, [f] * 11)[:, 0] / point_expected(P, (0, 0, d), edge)
    assert np.all(np.diff(ratio) <= 1e-5) and ratio[0] == pytest.approx(1, rel=1e-3) and ratio[-1] == 0


def test_tilted_spot_lights_where_it_points():
    P = 100.0
    s, f = floor()
    s.add_spot_light((0, 0, 1.0), (1.0, 0, -1.0), power=(P,) * 3, spot_size=np.pi / 6, spot_blend=0.0)
    res = rc.solve(s, rc.Settings.preset("draft"))
    hit, miss = np.array([[1.0, 0, 0]]), np.array([[0.0, 0, 0], [-1.0, 0, 0]])
    assert res.radiance_at(hit, [f])[0, 0] == pytest.approx(point_expected(P, (0, 0, 1), hit)[0], rel=1e-3)
    assert np.all(res.radiance_at(miss, [f] * 2) == 0)


@pytest.mark.parametrize("direction", [(0, 0, -1), (0.6, 0, -0.8), (-1, -1, -0.5)])
def test_sun(direction):
    S = 3.0
    s, f = floor()
    s.add_sun_light(direction, strength=(S, S, S))
    res = rc.solve(s, rc.Settings.preset("draft"))
    dvec = np.asarray(direction, float)
    cos = -dvec[2] / np.linalg.norm(dvec)
    exp = RHO * S * cos / np.pi
    np.testing.assert_allclose(res.radiance_at(PTS, [f] * len(PTS)), np.full((len(PTS), 3), exp), rtol=1e-6)
    np.testing.assert_allclose(res.face_radiance[f], np.full(3, exp), rtol=1e-6)


def test_sun_casts_a_shadow():
    S = 3.0
    s, f = floor()
    m = s.add_material(reflectance=(0.5,) * 3)
    add_box(s, (-0.5, 0.5, -0.5, 0.5, 1.0, 2.0), m, outward=True)   # a floating box
    s.add_sun_light((0, 0, -1), strength=(S,) * 3)
    res = rc.solve(s, rc.Settings.preset("draft"))
    lit = res.radiance_at([[3.0, 3.0, 0]], [f])[0, 0]
    shade = res.radiance_at([[0.0, 0.0, 0]], [f])[0, 0]
    assert lit == pytest.approx(RHO * S / np.pi, rel=0.02)              # plus a little from the box
    assert shade < 0.1 * lit                                            # only light reflected by the box


def test_sky_over_an_open_floor():
    Ls = 2.0
    s, f = floor()
    s.set_sky(radiance=(Ls, 2 * Ls, 3 * Ls))
    res = rc.solve(s, rc.Settings.preset("draft"))
    np.testing.assert_allclose(res.radiance_at(PTS, [f] * len(PTS)), np.broadcast_to(RHO * Ls * np.array([1.0, 2, 3]), (len(PTS), 3)),
                               rtol=1e-6)
    np.testing.assert_allclose(res.face_radiance[f], RHO * Ls * np.array([1, 2, 3]), rtol=1e-6)


@pytest.mark.parametrize("position", [(0.5, 0.75, 0.4), (0.2, 0.3, 0.6)])
def test_point_light_in_a_closed_room_delivers_its_whole_power(position):
    # every watt of a point light inside a closed room lands on a wall: stats['emitted'] = P (W),
    # nothing escapes, and with uniform rho the walls' outgoing flux is rho P / (1 - rho), so
    # (1 - rho) sum A pi L = rho P. Measured on draft: emitted 1.003-1.006 P (irradiance sampled at
    # element centres), outgoing balance 0.5005-0.5016 P (rho = 0.5).
    from closed_form import closed_room
    P, rho = 100.0, 0.5
    s, faces = closed_room([rho] * 6, [0.0] * 6)          # 1 x 1.5 x 0.8: floor, ceiling, x0, x1, y0, y1
    s.add_point_light(position, power=(P,) * 3)
    res = rc.solve(s, rc.Settings.preset("draft"))
    st = res.stats
    assert st["emitted"][0] == pytest.approx(P, rel=0.01)
    assert abs(st["escaped"][0]) < 1e-6 * P
    areas = np.array([1.5, 1.5, 1.2, 1.2, 0.8, 0.8])
    out = (areas * np.pi * res.face_radiance[np.asarray(faces), 0]).sum()
    assert (1 - rho) * out == pytest.approx(rho * P, rel=0.01)

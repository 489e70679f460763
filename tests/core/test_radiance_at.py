"""radiance_at on a floor under a square one-sided emitter (open scene).

With a black emitter there is no interreflection, so the floor's radiance is exactly
rho Le F(point -> square), F from the corner formula of docs/references.md 1(c) (four signed corner pieces).
With a reflecting emitter the floor also gets indirect light, interpolated over elements, which
must be smooth: no jump between neighbouring points larger than the field's own slope.

Measured (2026-12-13), 281 points along y = 0.3 crossing the floor's element borders: direct,
max error 0.17 % (draft) / 0.01 % (medium); the indirect part's largest step between neighbours
4.2e-5 for a field rising from 1.1e-3 to 5.2e-3 over 1 unit (spacing 0.01), i.e. its slope."""
import numpy as np
import pytest

import radiosity_core as rc
from closed_form import f_point_rect, rect_z

RHO, LE, C = 0.5, 2.0, 1.0
XS = np.linspace(-0.9, 1.9, 281)


def scene(rho_emitter=0.0):
    s = rc.Scene()
    m = s.add_material(reflectance=(RHO,) * 3)
    e = s.add_material(reflectance=(rho_emitter,) * 3, emission=(LE,) * 3)
    f = s.add_mesh(rect_z(-1, 2, -1, 2, 0), [[0, 1, 2, 3]], material=m)[0]
    s.add_mesh(rect_z(0, 1, 0, 1, C, up=False), [[0, 1, 2, 3]], material=e)
    return s, f


def line(y=0.3):
    return np.stack([XS, np.full_like(XS, y), np.zeros_like(XS)], 1)


def expected(pts):
    return np.array([RHO * LE * f_point_rect(x, y, 0, 1, 0, 1, C) for x, y, _ in pts])


def assert_smooth(values, window=10):
    """No step between neighbours larger than twice the field's slope over `window` steps."""
    step = np.abs(np.diff(values))
    coarse = np.abs(values[window:] - values[:-window]) / window
    slope = np.max(coarse)
    assert step.max() <= 2 * slope + 1e-12, f"jump {step.max():.3e} against a slope of {slope:.3e} per step"


@pytest.mark.parametrize("preset,tol", [("draft", 0.01), ("medium", 0.002)])
def test_floor_under_a_square_emitter_matches_the_corner_formula(preset, tol):
    s, f = scene()
    res = rc.solve(s, rc.Settings.preset(preset))
    for y in (0.3, 0.5, -0.5, 1.7):        # under the emitter, on its axis, and beside it
        pts = line(y)
        L = res.radiance_at(pts, [f] * len(pts))
        exp = expected(pts)
        assert np.all(L[:, 0] == L[:, 1]) and np.all(L[:, 0] == L[:, 2])
        np.testing.assert_allclose(L[:, 0], exp, rtol=tol)
        assert_smooth(L[:, 0])


def test_indirect_light_is_smooth_across_element_borders():
    s, f = scene(rho_emitter=0.6)
    res = rc.solve(s, rc.Settings.preset("draft"))
    pts = line()
    L = res.radiance_at(pts, [f] * len(pts))[:, 0]
    ind = res.evaluate(pts, [f] * len(pts), quantity="indirect")[0][:, 0]
    # the emitter now reflects the floor's light back: indirect light is there and positive,
    # and radiance exceeds the direct closed form by about that much
    assert np.all(ind > 0) and ind.max() > 3 * ind.min()
    exp = expected(pts)
    assert np.all(L > exp)
    np.testing.assert_allclose(L - exp, ind, rtol=0.05, atol=1e-3 * exp.max())
    assert_smooth(ind)
    assert_smooth(L)
    # the elements are really crossed: the line spans several of them
    assert res.stats["elements"] >= 50


def test_points_on_edges_and_corners_are_finite():
    s, f = scene()
    res = rc.solve(s, rc.Settings.preset("draft"))
    pts = np.array([[-1, -1, 0], [2, 2, 0], [-1, 0.5, 0], [0.5, 2, 0], [0, 0, 0], [1, 1, 0]], float)
    L = res.radiance_at(pts, [f] * len(pts))
    assert np.all(np.isfinite(L)) and np.all(L > 0)
    np.testing.assert_allclose(L[:, 0], expected(pts), rtol=0.01)


def test_bad_queries_raise():
    s, f = scene()
    res = rc.solve(s, rc.Settings.preset("draft"))
    with pytest.raises(rc.RadiosityError):
        res.radiance_at([[0, 0, 0], [1, 1, 0]], [f, f, f])
    with pytest.raises(rc.RadiosityError):
        res.radiance_at([[0, 0, 0]], [99])
    with pytest.raises(rc.RadiosityError):
        res.radiance_at([[np.nan, 0, 0]], [f])

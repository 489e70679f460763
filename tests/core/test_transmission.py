"""Glass and cut-outs (issue 3): a face of transmittance t (per band) is a thin filter. Rays that
hit it continue straight through with their light multiplied by t: sky rays, shadow rays of point,
spot and sun lights and emitters, and the rays of form-factor rows (reflected light crosses a
window tinted). It still reflects its reflectance; it absorbs 1 - rho - t.

Scenes (all with pane reflectance 0, so the answers are exactly linear in t):
* a room under a sky, lit through a window pane in its ceiling, with a lamp inside;
* two rooms side by side: an emitter on room A's floor, a window pane in the shared wall, room B
  black: B's floor receives only light reflected by A's ceiling and walls, through the pane;
* a point light, a spot and a sun above a floor, a pane between.

Measured on draft (2026-12-13): ceiling window t = 1 against an open hole 0.04 %; t = 0.5 and a
tinted pane are the linear mixes to 1.5e-4 (converged to 1e-6); two rooms, t = 1 against an open window: raytrace
0.03 %, hemi-cube 2.8 % (the hemi-cube's own scatter on a small window: the open window is 3 %
above raytrace, the pane 0.5 %), Monte Carlo 2.4 %; the closed two rooms lose 0.1 % of the
emitted flux as 'escaped' through the pane (the exact factors behind it and to it are integrated
at different points); lights behind a pane: 1e-3 (the point lights' own accuracy), sun exact."""
import numpy as np
import pytest

import radiosity_core as rc
from closed_form import add_box, energy_residual, rect_z

DRAFT = rc.Settings.preset("draft")
# for exact linearity in t: converged, and every row at full resolution (which rows get half of it
# depends on how bright their first shot is, so on t)
LINEAR = rc.Settings.preset("draft", tolerance=1e-6, coarse_below=0.0)
A, B = 0.35, 0.65          # ceiling window [A, B]^2


# -- scenes ---------------------------------------------------------------------------------------
def ceiling_window_room(pane=None, opening="hole", lamp=True):
    """A unit room whose ceiling has a window [A, B]^2 under a white sky: open (opening='hole'),
    closed by an opaque black board ('board'), or by a pane of transmittance `pane`. A weak point
    lamp inside keeps the room lit when the window lets nothing through."""
    s = rc.Scene()
    white = s.add_material(reflectance=0.5)
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    s.add_mesh(V, np.array([[0, 1, 2, 3], [0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3], [3, 7, 4, 0]]), material=white)
    C = np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1], [A, A, 1], [B, A, 1], [B, B, 1], [A, B, 1]], float)
    s.add_mesh(C, np.array([[0, 4, 5, 1], [1, 5, 6, 2], [2, 6, 7, 3], [3, 7, 4, 0]]), material=white)
    if pane is not None:
        glass = s.add_material(reflectance=0.0, transmittance=pane)
        s.add_mesh(C[4:], np.array([[0, 3, 2, 1]]), material=glass, two_sided=True)
    elif opening == "board":
        s.add_mesh(C[4:], np.array([[0, 3, 2, 1]]), material=s.add_material(reflectance=0.0), two_sided=True)
    if lamp:
        s.add_point_light((0.5, 0.5, 0.5), power=(0.1, 0.1, 0.1))
    s.set_sky((1.0, 1.0, 1.0))
    return s


FLOOR_PTS = np.array([[x, y, 0.0] for x in np.linspace(0.1, 0.9, 5) for y in np.linspace(0.1, 0.9, 5)])


def floor_irradiance(scene, settings=LINEAR, face=0, pts=FLOOR_PTS):
    res = rc.solve(scene, settings)
    E = res.evaluate(pts, np.full(len(pts), face), quantity="irradiance")[0]
    return E.mean(axis=0), res


def _box_sides(s, x0, x1, material):
    V = np.array([[x0, 0, 0], [x1, 0, 0], [x1, 1, 0], [x0, 1, 0], [x0, 0, 1], [x1, 0, 1], [x1, 1, 1], [x0, 1, 1]], float)
    s.add_mesh(V, np.array([[0, 1, 2, 3], [4, 7, 6, 5], [0, 4, 5, 1], [2, 6, 7, 3]]), material=material)


def two_rooms(pane=None):
    """Rooms A = [0,1] and B = [1,2] (x) of a unit box, a window [0.3,0.7]^2 in the wall x = 1,
    open or closed by a pane. The emitter lies on A's floor: B's floor cannot see it, only what
    A's ceiling and walls reflect through the window. B is black: no light comes back."""
    s = rc.Scene()
    wall, black = s.add_material(reflectance=0.6), s.add_material(reflectance=0.0)
    lamp = s.add_material(emission=(5.0, 5.0, 5.0))
    _box_sides(s, 0, 1, wall)            # faces 0-3: A's floor, ceiling, y = 0, y = 1
    _box_sides(s, 1, 2, black)           # faces 4-7: B's
    s.add_mesh(np.array([[0, 0, 0], [0, 0, 1], [0, 1, 1], [0, 1, 0]], float), [[0, 3, 2, 1]], material=wall)
    s.add_mesh(np.array([[2, 0, 0], [2, 1, 0], [2, 1, 1], [2, 0, 1]], float), [[0, 3, 2, 1]], material=black)
    a, b = 0.3, 0.7
    P = np.array([[1, 0, 0], [1, 1, 0], [1, 1, 1], [1, 0, 1], [1, a, a], [1, b, a], [1, b, b], [1, a, b]], float)
    s.add_mesh(P, np.array([[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]), material=wall)
    if pane is not None:
        glass = s.add_material(reflectance=0.0, transmittance=pane)
        s.add_mesh(P[4:], [[0, 1, 2, 3]], material=glass, two_sided=True)
    s.add_mesh(rect_z(0.1, 0.4, 0.3, 0.7, 1e-3), [[0, 1, 2, 3]], material=lamp)
    return s


B_FLOOR_PTS = np.array([[x, y, 0.0] for x in np.linspace(1.1, 1.9, 5) for y in np.linspace(0.1, 0.9, 5)])


# -- the material -----------------------------------------------------------------------------------
def test_transmittance_defaults_to_opaque_and_is_validated():
    s = rc.Scene()
    s.add_material(reflectance=0.5)
    assert np.all(s.materials[0].transmittance == 0)
    s.add_material(reflectance=0.2, transmittance=(0.8, 0.5, 0.0))
    for bad, why in [((1.2, 0, 0), "must lie in"), (-0.1, "must lie in"), (np.nan, "not finite"),
                     ((0.5, 0.6, 0.0), "exceeds 1")]:
        rho = (0.5, 0.5, 0.5) if why == "exceeds 1" else 0.0
        with pytest.raises(rc.RadiosityError, match=rf"material 2: .*{why}"):
            s.add_material(reflectance=rho, transmittance=bad)
    s.add_material(reflectance=0.0, transmittance=1.0)     # a clear opening: rho + t = 1 is allowed


# -- sky through a ceiling window -----------------------------------------------------------------
def test_sky_through_a_pane_scales_with_its_transmittance():
    open_hole, r_open = floor_irradiance(ceiling_window_room(opening="hole"))
    board, _ = floor_irradiance(ceiling_window_room(opening="board"))
    clear, r_clear = floor_irradiance(ceiling_window_room(pane=1.0))
    dark, r_dark = floor_irradiance(ceiling_window_room(pane=0.0))
    half, _ = floor_irradiance(ceiling_window_room(pane=0.5))
    tint, r_tint = floor_irradiance(ceiling_window_room(pane=(0.8, 0.5, 0.2)))
    assert open_hole[0] > 3 * board[0] > 0                # the sky is most of the light
    np.testing.assert_allclose(clear, open_hole, rtol=5e-3)   # measured 4e-4
    np.testing.assert_allclose(dark, board, rtol=1e-9)         # t = 0: an opaque black board
    # the opaque board (t = 0) takes the opaque code path, the others the see-through one: 1.5e-4
    np.testing.assert_allclose(half, (clear + dark) / 2, rtol=3e-4)
    np.testing.assert_allclose(tint, dark + np.array([0.8, 0.5, 0.2]) * (clear - dark), rtol=3e-4)
    assert r_clear.plan.needs["transmission"] and r_tint.plan.needs["color"]
    assert not r_dark.plan.needs["transmission"]            # t = 0 everywhere: opaque
    for r in (r_open, r_clear, r_tint):
        assert energy_residual(r.stats) < 1e-12


def test_a_reflecting_pane_keeps_the_flux_balance():
    s = ceiling_window_room(pane=None, opening="hole")
    glass = s.add_material(reflectance=0.3, transmittance=(0.6, 0.5, 0.4))
    s.add_mesh(np.array([[A, A, 1], [A, B, 1], [B, B, 1], [B, A, 1]]), [[0, 1, 2, 3]], material=glass, two_sided=True)
    E, res = floor_irradiance(s)
    E_clear, _ = floor_irradiance(ceiling_window_room(pane=1.0))
    assert energy_residual(res.stats) < 1e-12
    assert np.all(E < E_clear) and E[0] > E[1] > E[2]      # dimmer, and tinted as its transmittance
    # the pane reflects: its inner side is lit by the room, its outer side by the sky
    pane = s.face_count - 1
    assert np.all(res.face_radiance[pane] > 0) and np.all(res.face_radiance_back[pane] > 0)


# -- reflected light through a window --------------------------------------------------------------
@pytest.mark.parametrize("method, preset, tol", [
    ("raytrace", "draft", 5e-3),
    # the hemi-cube at medium: clear pane -2.4 % against the open window, because the open window is
    # itself +4.1 % above the raytrace answer (patches touching the window wall see it from their
    # centre) while the pane, in their near field, gets exact factors (+1.6 %). It was -6.3 % while a
    # row whose near receivers were all unlit dropped everything behind the pane
    ("hemicube", "medium", 0.03),
    ("montecarlo", "draft", 0.05)])
def test_reflected_light_crosses_a_pane(method, preset, tol):
    # against an open window: raytrace 0.2 % at draft; the hemi-cube -6 % at draft, -2.4 % at
    # medium, Monte Carlo -3 % at draft. At draft the pane's row shares into B are the closer ones
    # (A's ceiling to the window: exactly 0.03071; open 0.03264, pane 0.03059): the hemi-cube's
    # own scatter on a small window, not the pane
    settings = rc.Settings.preset(preset, method=method, tolerance=1e-6, coarse_below=0.0)
    opened, _ = floor_irradiance(two_rooms(), settings, face=4, pts=B_FLOOR_PTS)
    clear, r_clear = floor_irradiance(two_rooms(pane=1.0), settings, face=4, pts=B_FLOOR_PTS)
    tint, r_tint = floor_irradiance(two_rooms(pane=(0.8, 0.5, 0.2)), settings, face=4, pts=B_FLOOR_PTS)
    assert opened[0] > 0
    np.testing.assert_allclose(clear, opened, rtol=tol)
    # B is black and the pane does not reflect: B's light is exactly t x what crosses the window
    np.testing.assert_allclose(tint, np.array([0.8, 0.5, 0.2]) * clear, rtol=1e-6)
    for r in (r_clear, r_tint):
        st = r.stats
        assert energy_residual(st) < 1e-12
        assert np.all(np.abs(st["escaped"]) < 3e-3 * st["emitted"])   # a closed scene (measured 1e-3)


# -- lights behind a pane -------------------------------------------------------------------------
LIGHT_PTS = np.array([[0, 0, 0], [0.3, 0.1, 0], [-0.5, 0.4, 0], [0.8, -0.6, 0]], float)


def floor_under_pane(tau, one_sided_slab=False):
    s = rc.Scene()
    floor = s.add_mesh(rect_z(-2, 2, -2, 2, 0), [[0, 1, 2, 3]], material=s.add_material(reflectance=0.0))
    glass = s.add_material(reflectance=0.0, transmittance=tau)
    if one_sided_slab:   # a closed glass solid: light crosses its top and its (one-sided) bottom
        add_box(s, (-3, 3, -3, 3, 0.4, 0.6), glass, outward=True)
    else:
        s.add_mesh(rect_z(-3, 3, -3, 3, 0.5), [[0, 1, 2, 3]], material=glass, two_sided=True)
    return s, floor[0]


@pytest.mark.parametrize("tau", [0.5, (0.8, 0.5, 0.2)])
def test_point_spot_and_sun_behind_a_pane(tau):
    t = np.broadcast_to(np.asarray(tau, float), (3,))
    P, h = 100.0, 1.0
    v = np.array([0, 0, h]) - LIGHT_PTS
    r2 = (v * v).sum(axis=1)
    point = P * (v[:, 2] / np.sqrt(r2)) / (4 * np.pi * r2)
    for kind in ("point", "spot", "sun"):
        s, f = floor_under_pane(tau)
        if kind == "point":
            s.add_point_light((0, 0, h), power=(P,) * 3)
        elif kind == "spot":
            s.add_spot_light((0, 0, h), (0, 0, -1), power=(P,) * 3, spot_size=np.radians(170), spot_blend=0.0)
        else:
            s.add_sun_light((0, 0, -1), strength=(3.0,) * 3)
        res = rc.solve(s, DRAFT)
        E = res.evaluate(LIGHT_PTS, [f] * len(LIGHT_PTS), quantity="irradiance")[0]
        expected = (point if kind != "sun" else np.full(len(LIGHT_PTS), 3.0))[:, None] * t[None, :]
        np.testing.assert_allclose(E, expected, rtol=1e-3)
        assert energy_residual(res.stats) < 1e-12


def test_a_one_sided_glass_solid_filters_twice():
    # entering through the top face and leaving through the black back of the bottom one: t^2
    s, f = floor_under_pane(0.5, one_sided_slab=True)
    s.add_sun_light((0, 0, -1), strength=(2.0,) * 3)
    res = rc.solve(s, DRAFT)
    E = res.evaluate(LIGHT_PTS, [f] * len(LIGHT_PTS), quantity="irradiance")[0]
    np.testing.assert_allclose(E, 2.0 * 0.25, rtol=1e-6)
    assert energy_residual(res.stats) < 1e-12


# -- opaque scenes pay nothing ---------------------------------------------------------------------
def test_opaque_scene_plans_no_transmission_and_casts_no_extra_ray():
    plain = rc.solve(two_rooms(), DRAFT)
    assert plain.plan.needs["transmission"] is False
    assert "opaque" in plain.plan.reasons["transmission"]
    assert not plain._model.caster.transmissive
    # transmittance 0 said explicitly: the same scene, the same rays
    s = two_rooms()
    s.add_mesh(np.array([[1, 0.3, 0.3], [1, 0.7, 0.3], [1, 0.7, 0.7], [1, 0.3, 0.7]], float), [[0, 1, 2, 3]],
               material=s.add_material(reflectance=0.0, transmittance=0.0), two_sided=True)
    boarded = rc.solve(s, DRAFT)
    assert boarded.plan.needs["transmission"] is False
    # a pane that lets anything through: rays followed past it, so more rays, and the plan says why
    glazed = rc.solve(two_rooms(pane=1e-3), DRAFT)
    assert glazed.plan.needs["transmission"] and "1 face(s) let light through" in glazed.plan.reasons["transmission"]
    assert glazed.stats["rays"] > boarded.stats["rays"]
    E_board = boarded.evaluate(B_FLOOR_PTS, [4] * len(B_FLOOR_PTS), quantity="irradiance")[0]
    E_glazed = glazed.evaluate(B_FLOOR_PTS, [4] * len(B_FLOOR_PTS), quantity="irradiance")[0]
    assert np.all(E_board == 0) and np.all(E_glazed > 0)


@pytest.mark.parametrize("tau", [0.0, 1.0])
def test_only_an_opaque_back_buries_what_lies_behind_it(tau):
    """A ceiling 1 cm above a one-sided face whose black back turns to it: an opaque face buries the
    ceiling there (it is inside something), a see-through one (a Blender area light, which Cycles
    treats as no surface, or a pane) does not: the ceiling above it receives what the ceiling beside
    it does."""
    s = rc.Scene()
    wall = s.add_material(reflectance=(0.6,) * 3)
    add_box(s, (0, 4, 0, 4, 0, 3), wall)
    lamp = s.add_material(emission=(5.0,) * 3, transmittance=(tau,) * 3)
    s.add_mesh(rect_z(1.5, 2.5, 1.5, 2.5, 2.99, up=False), [[0, 1, 2, 3]], material=lamp)
    r = rc.solve(s, rc.Settings.preset("draft"))
    m = r._model
    c = m.disc.e_centroid / m.scale + m.centre
    ceiling = np.abs(c[:, 2] - 3.0) < 1e-9
    off = np.max(np.abs(c[:, :2] - 2.0), axis=1)
    above, beside = ceiling & (off < 0.45), ceiling & (off > 0.55) & (off < 1.0)
    assert above.any() and beside.any()
    L = r.element_radiance[:, 0]
    if tau == 0:
        assert np.all(m.free[above] == 0) and np.all(L[above] == 0)
    else:
        assert np.all(m.free[above] == 1)
        assert abs(L[above].mean() / L[beside].mean() - 1) < 0.15

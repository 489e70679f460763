"""Glass and cut-outs through the real bpy (issue 3): a window pane whose Principled BSDF has
Transmission Weight 1 (glass, tinted by its Base Color) or Alpha below 1 (a cut-out: 1 - alpha
passes untinted) lets the sky into a closed room instead of blocking it; the pane gets no
Radiosity attribute of its own unless its object asks (Object > Radiosity > Bake Glass); the
report says so once.

The room: 4 x 4 x 3, its ceiling with a 2 x 2 window, a white sky, no other light. Measured on
bpy 5.0.1 and 4.2.23, medium: clear glass against an open hole +1.3 %, alpha 0.5 (black
base, so the pane reflects nothing) and tinted glass: the pane's share is t x clear glass's."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, extract  # noqa: E402

W0, W1 = -1.0, 1.0    # the window's x and y range in the ceiling (z = 3) of the room [-2, 2]^2


def _room_with_window(build, pane=None):
    """A floor, walls and a ceiling with a hole (fronts inside); `pane`: the material of a quad
    that fills the hole (None: the hole stays open)."""
    wall = build.material("Wall", base=(0.5, 0.5, 0.5))
    floor = build.grid("Floor", 4.0, 4, material=wall)
    v = [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0), (-2, -2, 3), (2, -2, 3), (2, 2, 3), (-2, 2, 3),
         (W0, W0, 3), (W1, W0, 3), (W1, W1, 3), (W0, W1, 3)]
    f = [(0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0),
         (4, 8, 9, 5), (5, 9, 10, 6), (6, 10, 11, 7), (7, 11, 8, 4)]
    build.mesh("Room", v, f, [wall])
    window = None
    if pane is not None:
        window = build.mesh("Window", [(W0, W0, 3), (W0, W1, 3), (W1, W1, 3), (W1, W0, 3)], [(0, 1, 2, 3)], [pane])
    build.world(name="Sky")
    return floor, window


def _floor_centre(build, floor):
    centre = np.flatnonzero(np.linalg.norm(build.corner_positions(floor), axis=1) < 1e-9)
    assert centre.size == 4                    # the four corners at the floor's centre vertex
    return build.corner_colors(floor)[centre].mean(axis=0)


def _bake_floor(build, pane=None, **object_settings):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    floor, window = _room_with_window(build, pane(build) if pane else None)
    for k, v in object_settings.items():
        setattr(window.radiosity, k, v)
    # medium: the sky lights the room's outside too, and draft's tolerance (1 % of all the light
    # that enters the scene) would leave the dim inside unconverged (alpha 0.5 came out 42 %)
    report = bake.run_bake(bpy.context.scene, quality="medium")
    assert report.ok
    return _floor_centre(build, floor), window, report


def _glass(tint=(1.0, 1.0, 1.0)):
    return lambda build: build.material("Glass", base=tint, **{"Transmission Weight": 1.0})


def _cut_out(alpha):
    return lambda build: build.material("Leaves", base=(0.0, 0.0, 0.0), Alpha=alpha)


def test_glass_and_cut_outs_let_the_sky_in(build):
    open_hole, _, _ = _bake_floor(build)
    opaque, _, _ = _bake_floor(build, lambda b: b.material("Board", base=(0.0, 0.0, 0.0)))
    clear, window, report = _bake_floor(build, _glass())
    # the pane filters the light but gets no result of its own, and the report says why, once
    assert "Radiosity" not in window.data.color_attributes
    notes = [line for line in report.lines if "let light through" in line and not line.startswith("  ")]  # not the plan
    assert len(notes) == 1 and "'Glass'" in notes[0] and "'Window'" in notes[0] and "Bake Glass" in notes[0]
    half, _, _ = _bake_floor(build, _cut_out(0.5))
    tinted, _, _ = _bake_floor(build, _glass((0.8, 0.5, 0.2)))
    # only the sky lights the room: behind an opaque board nothing at all (sky rays once slipped
    # through the cracks where the ceiling's element grids meet along the hole's diagonals: 3.6 %)
    assert open_hole.min() > 0.01 and np.all(opaque == 0.0)
    np.testing.assert_allclose(half, 0.5 * clear, rtol=0.02)
    np.testing.assert_allclose(tinted, np.array([0.8, 0.5, 0.2]) * clear, rtol=0.02)


def test_clear_glass_passes_what_an_open_hole_does(build):
    open_hole, _, _ = _bake_floor(build)
    clear, _, _ = _bake_floor(build, _glass())
    # measured +1.3 % (the core's own ceiling-window test: 4e-4); it was +5.8 % while sky rays ran
    # along the seams of the ceiling's trapezoids, and the open room itself 30 % dark with 8 x 8 sky
    # pixels per element
    np.testing.assert_allclose(clear, open_hole, rtol=0.03)


def test_bake_glass_gives_the_pane_a_result(build):
    _, window, report = _bake_floor(build, _glass((0.8, 0.5, 0.2)), bake_see_through=True)
    assert "Radiosity" in window.data.color_attributes
    # clear glass reflects nothing diffusely: its result is black, as Cycles' diffuse pass would be
    assert np.abs(build.corner_colors(window)).max() < 1e-6
    assert not any("get no result of their own" in line for line in report.lines)


def test_principled_inputs_become_transmittance(build):
    build.world(name="Sky")
    build.grid("Ground", 4.0, 1, z=-1.0, material=build.material("Grass", base=(0.2, 0.5, 0.1)))
    build.grid("Floor", 2.0, 1, material=build.material("Frosted", base=(0.6, 0.4, 0.2), Alpha=0.75,
                                                         **{"Transmission Weight": 0.5}))
    ex = extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    mat = next(m for m in ex.scene.materials if m.transmittance.max() > 0)
    base = np.array([0.6, 0.4, 0.2])
    np.testing.assert_allclose(mat.transmittance, 0.25 + 0.75 * 0.5 * base)
    np.testing.assert_allclose(mat.reflectance, 0.75 * 0.5 * base)
    chunk = next(c for c in ex.chunks if c.object_name == "Floor")
    assert chunk.see_through and not chunk.writable

"""Our bake against Cycles' own diffuse bake of the same scene, inside the same bpy: every light type
and an emissive mesh give the same outgoing radiance on a floor (docs/conventions.md: a baked result matches a
Cycles render). Cycles' bake of direct light on an open plane needs few samples to be nearly exact."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake  # noqa: E402

RHO = (0.5, 0.35, 0.2)

LIGHTS = {
    "point": dict(kind="POINT", location=(0, 0, 2), energy=1000.0, shadow_soft_size=0.0),
    "spot_blend": dict(kind="SPOT", location=(0, 0, 2), energy=1000.0, shadow_soft_size=0.0,
                       spot_size=math.radians(70), spot_blend=0.6),
    "sun_tilted": dict(kind="SUN", energy=3.0, rotation=(math.radians(30), math.radians(10), 0), angle=0.0),
    "area_square": dict(kind="AREA", location=(0.3, -0.2, 1.0), energy=100.0, size=1.0),
    "area_rectangle_tilted": dict(kind="AREA", location=(0, 0, 1.5), energy=200.0, shape="RECTANGLE",
                                  size=2.0, size_y=0.5, rotation=(math.radians(20), 0, 0)),
    "area_disk": dict(kind="AREA", location=(0, 0, 1.0), energy=100.0, shape="DISK", size=1.2),
}


def _cycles_diffuse(build, ob, samples):
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    me = ob.data
    attr = me.color_attributes.new("Cycles", "FLOAT_COLOR", "CORNER")
    me.color_attributes.active_color = attr
    bpy.context.view_layer.objects.active = ob
    ob.select_set(True)
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "INDIRECT", "COLOR"}, target="VERTEX_COLORS")
    return build.corner_colors(ob, "Cycles")


def _floor(build):
    grey = build.material("Grey", base=RHO, **{"Specular IOR Level": 0.0, "Roughness": 1.0})
    return build.grid("Floor", 6.0, 12, material=grey)


@pytest.mark.parametrize("name", sorted(LIGHTS))
def test_light_matches_cycles(build, name):
    floor = _floor(build)
    setup = dict(LIGHTS[name])
    build.light("Light", setup.pop("kind"), **setup)
    bake.run_bake(bpy.context.scene, quality="draft")
    ours = build.corner_colors(floor).copy()
    cycles = _cycles_diffuse(build, floor, samples=256)
    lit = cycles.max(axis=1) > 0.05 * cycles.max()
    assert lit.sum() > 20
    np.testing.assert_allclose(ours[lit], cycles[lit], rtol=0.03)
    assert np.abs(ours[~lit]).max(initial=0.0) <= 0.06 * cycles.max()  # dark where Cycles is dark


def test_emissive_mesh_matches_cycles(build):
    floor = _floor(build)
    glow = build.material("Glow", base=(0, 0, 0), emission=(1.0, 0.8, 0.6), strength=4.0)
    build.mesh("Panel", [(-0.5, -0.5, 1.0), (-0.5, 0.5, 1.0), (0.5, 0.5, 1.0), (0.5, -0.5, 1.0)], [(0, 1, 2, 3)],
               [glow])
    bake.run_bake(bpy.context.scene, quality="draft")
    ours = build.corner_colors(floor).copy()
    cycles = _cycles_diffuse(build, floor, samples=1024)
    centre = np.linalg.norm(build.corner_positions(floor)[:, :2], axis=1) < 2.0
    np.testing.assert_allclose(ours[centre], cycles[centre], rtol=0.04)


def test_world_colour_matches_cycles(build):
    floor = _floor(build)
    build.world((0.2, 0.3, 0.5), 1.5, name="Sky")
    bake.run_bake(bpy.context.scene, quality="draft")
    ours = build.corner_colors(floor).copy()
    cycles = _cycles_diffuse(build, floor, samples=256)
    np.testing.assert_allclose(ours, cycles, rtol=0.03)
    np.testing.assert_allclose(ours, np.tile(np.array(RHO) * 1.5 * np.array([0.2, 0.3, 0.5]), (len(ours), 1)),
                               rtol=0.01)  # a plane under a uniform sky: E = pi L_sky


def _subdivided_room(build, size=(4.0, 4.0, 3.0), n=4, material=None):
    """A closed room facing inside, each wall an n x n grid (so corners lie inside walls, on edges, at corners)."""
    size = np.asarray(size, float)
    verts, faces = [], []

    def wall(origin, u, v):
        base = len(verts)
        for j in range(n + 1):
            for i in range(n + 1):
                verts.append(np.asarray(origin, float) + np.asarray(u) * i / n + np.asarray(v) * j / n)
        for j in range(n):
            for i in range(n):
                a = base + j * (n + 1) + i
                faces.append((a, a + 1, a + n + 2, a + n + 1))

    x, y, z = size
    wall((0, 0, 0), (x, 0, 0), (0, y, 0))
    wall((0, 0, z), (0, y, 0), (x, 0, 0))
    wall((0, 0, 0), (0, 0, z), (x, 0, 0))
    wall((0, y, 0), (x, 0, 0), (0, 0, z))
    wall((0, 0, 0), (0, y, 0), (0, 0, z))
    wall((x, 0, 0), (0, 0, z), (0, y, 0))
    return build.mesh("Room", verts, faces, [material] if material else ())


def test_closed_room_interreflection_matches_cycles(build):
    """Many bounces in a closed room: inside the walls within 1% on average (2% median, 12% at worst);
    along the seams, where the draft element mesh resolves the dip at a concave edge only coarsely
    (measured +5% on edges, +14% to +21% in corners, half that at high quality: the solver's, not the
    add-on's), brighter by at most 10% and 30%, darker by at most 5%. Points
    exactly on a seam once came out a third too dark (their shadow rays started in the neighbouring
    wall's plane): this test caught it."""
    grey = build.material("Grey", base=(0.5, 0.5, 0.5), **{"Specular IOR Level": 0.0, "Roughness": 1.0})
    room = _subdivided_room(build, material=grey)
    build.light("Bulb", "POINT", location=(2.0, 2.0, 1.5), energy=100.0, shadow_soft_size=0.0)
    bake.run_bake(bpy.context.scene, quality="draft")
    ours = build.corner_colors(room)[:, 0].copy()
    scene = bpy.context.scene
    scene.cycles.max_bounces = scene.cycles.diffuse_bounces = 64  # rho^64: nothing left unsent
    cycles = _cycles_diffuse(build, room, samples=1024)[:, 0]
    pos = build.corner_positions(room)
    on_walls = (np.isclose(pos, 0) | np.isclose(pos, (4.0, 4.0, 3.0))).sum(axis=1)
    rel = ours / cycles - 1
    inside = rel[on_walls == 1]
    assert abs(inside.mean()) < 0.01 and np.median(np.abs(inside)) < 0.02 and np.abs(inside).max() < 0.12
    assert -0.05 < np.median(rel[on_walls == 2]) < 0.10
    assert -0.05 < np.median(rel[on_walls == 3]) < 0.30
    # Energy: the mean over all corners agrees too.
    assert ours.mean() == pytest.approx(cycles.mean(), rel=0.04)

"""Messages for artists (issue 16): the solver's findings reach the user naming objects and
materials, never solver face or mesh numbers; repeated findings are one line; the status bar gets one
summary line and the full list stays in Last Bake."""
import re

import pytest

bpy = pytest.importorskip("bpy")

from addon import bake  # noqa: E402
from operator_reports import bake_with_operator, warning_headers  # noqa: E402

SOLVER_NUMBERS = re.compile(r"\b(faces?|mesh) \d")


def _rug_on_floor(build):
    """A rug lying on the floor (coplanar, smaller: the solver cuts the floor's covered parts out)."""
    floor = build.grid("Floor", 4.0, 2, material=build.material("Wood"))
    rug = build.grid("Rug", 1.0, 2, z=0.0, material=build.material("Wool"))
    build.light("Sun", "SUN", energy=1.0)
    return floor, rug


def test_coplanar_faces_are_reported_by_object_and_material_in_one_line(build):
    _rug_on_floor(build)
    report = bake.run_bake(bpy.context.scene, quality="draft")
    # the core found them (one finding per solver face pair) ...
    core = [w for w in report.stats["warnings"] if "hidden under coplanar face" in w]
    assert len(core) >= 4
    # ... and the user reads one line that names what to look at in Blender
    hidden = [line for line in report.lines if "hidden under" in line]
    assert len(hidden) == 1, hidden
    assert hidden[0].startswith("'Floor' (material 'Wood'): 4 faces partly hidden under coplanar faces of 'Rug'")
    assert hidden[0] in report.warnings
    assert not [line for line in report.lines if SOLVER_NUMBERS.search(line)]


def test_an_emitter_facing_away_is_named_with_its_material(build):
    """The core lists the emitting solver faces whose light escapes; the report names the object."""
    build.grid("Floor", 4.0, 2, material=build.material("Wood"))
    build.cube("Beacon", (0.0, 0.0, 200.0), 0.5,
               material=build.material("Glow", base=(0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0), strength=5.0))
    report = bake.run_bake(bpy.context.scene, quality="draft")
    assert any("emitting face" in w for w in report.stats["warnings"])   # the core's finding, with numbers
    line = next(line for line in report.lines if "send less than 1%" in line)
    assert "'Beacon' (material 'Glow')" in line
    assert not [line for line in report.lines if SOLVER_NUMBERS.search(line)]


def test_the_status_bar_gets_one_summary_line(build, capfd):
    _rug_on_floor(build)
    # background Blender prints the operator's reports: exactly one, the summary
    reported, out, report_lines = bake_with_operator(bpy.context.scene, capfd)
    assert len(reported) == 1, out
    header = warning_headers(report_lines)[0]
    n = int(header.split()[0])
    assert n >= 1
    assert reported[0] == f"Warning: Radiosity bake done in {reported[0].split(' in ')[1].split(' s;')[0]} s; " \
                          f"{n} warning{'s' if n > 1 else ''}: see Last Bake"
    # the full list stays in Last Bake: the n lines after the header
    start = report_lines.index(header) + 1
    assert any("hidden under" in line for line in report_lines[start:start + n])


def test_the_expected_error_is_not_the_cornell_boxs_on_a_scene_of_small_faces():
    """A tessellated scene (the final gather on) is told the Cornell box's figure does not apply to
    it; a scene of large faces keeps the preset's measured error."""
    import numpy as np
    import radiosity_core as rc
    from addon import report

    def room(k):
        s = rc.Scene()
        white = s.add_material(reflectance=(0.6,) * 3)
        u = np.linspace(0, 4, k + 1)
        x, y = np.meshgrid(u, u, indexing="ij")
        floor = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
        idx = np.arange((k + 1) ** 2).reshape(k + 1, k + 1)
        a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        s.add_mesh(floor, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]), material=white)
        s.add_mesh(floor + [0, 0, 3], np.concatenate([np.stack([a, c, b], 1), np.stack([a, d, c], 1)]), material=white)
        s.add_point_light((2.0, 2.0, 1.5), power=(100.0,) * 3)
        return s

    def line(k):
        res = rc.solve(room(k), rc.Settings.preset("draft"))
        return res.plan.needs["final_gather"], [x for x in report.stat_lines(res.stats, "draft", 1.0)
                                                if x.startswith("Expected error")]
    fine, lines = line(24)
    assert fine and len(lines) == 1 and "many small faces" in lines[0], lines
    coarse, lines = line(1)
    assert not coarse and len(lines) == 1 and "Cornell box: a preset's measured error" in lines[0], lines

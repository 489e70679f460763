"""Notes are not warnings: what the bake always does (diffuse only, area lights emit from their front,
emissive open surfaces emit from both sides, closed solids with a light inside are baked on both
sides, glass lets light through) is said among the notes of Last Bake; the status bar's "N warnings"
counts only what the user may want to change."""
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake  # noqa: E402
from operator_reports import bake_with_operator, warning_headers  # noqa: E402

NOTES = ("Radiosity is diffuse only", "Area lights emit from their front",
         "Emissive open surfaces emit from both sides", "Glass and cut-outs let light through")


def _plain_room(build):
    build.box_room("Room", material=build.material("Plaster", base=(0.7, 0.7, 0.7)))
    build.cube("Box", (1.0, 1.0, 0.4), 0.4, material=build.material("Painted", base=(0.3, 0.5, 0.7)))
    build.mesh("Panel", [(3.0, 1.0, 0.5), (3.5, 1.0, 0.5), (3.5, 1.0, 1.0), (3.0, 1.0, 1.0)], [(0, 1, 2, 3)],
               [build.material("Glow", base=(0.0, 0.0, 0.0), emission=(1.0, 0.9, 0.8), strength=2.0)])
    build.mesh("Pane", [(1.0, 3.0, 0.5), (2.0, 3.0, 0.5), (2.0, 3.0, 1.5), (1.0, 3.0, 1.5)], [(0, 1, 2, 3)],
               [build.material("Glass", **{"Transmission Weight": 1.0})])
    build.light("Ceiling", "AREA", location=(2.0, 2.0, 2.9), energy=200.0, rotation=(0.0, 0.0, 0.0))
    build.light("Bulb", "POINT", location=(3.0, 3.0, 2.0), energy=100.0)


def test_a_plain_scene_bakes_with_no_warnings_and_says_its_notes(build, capfd):
    _plain_room(build)
    reported, out, lines = bake_with_operator(bpy.context.scene, capfd)
    assert len(reported) == 1 and reported[0].startswith("Info: Radiosity bake done in "), out
    assert "warning" not in reported[0]
    assert not warning_headers(lines), lines
    for note in NOTES:      # still said, once, among the notes
        assert len([line for line in lines if line.startswith(note)]) == 1, note


def test_a_real_problem_is_still_counted(build):
    """Metallic changes how a material renders and the bake ignores it: that one is a warning."""
    _plain_room(build)
    build.cube("Kettle", (2.5, 2.5, 0.3), 0.2, material=build.material("Steel", base=(0.6, 0.6, 0.6), Metallic=1.0))
    report = bake.run_bake(bpy.context.scene, quality="draft", target="VERTEX")
    assert len(report.warnings) == 1 and report.warnings[0].startswith("Metallic is set in 'Steel'"), report.warnings
    assert report.status_line.endswith("; 1 warning: see Last Bake")
    assert not [w for w in report.warnings if w.startswith(NOTES)]

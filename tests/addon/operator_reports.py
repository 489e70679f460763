"""The Bake operator run as the panel's button runs it, and what it tells the user: the reports
background Blender prints (the status bar's lines) and the Last Bake panel's lines."""
import re

import bpy

WARNINGS_HEADER = re.compile(r"\d+ warnings?:")   # Last Bake's line above the warnings


def bake_with_operator(scene, capfd, quality="draft"):
    """Run bpy.ops.radiosity.bake at `quality`; returns (reported, out, last_report): the operator's
    'Info:'/'Warning:' lines, all it printed, and the Last Bake lines."""
    scene.radiosity.quality = quality
    capfd.readouterr()
    assert bpy.ops.radiosity.bake() == {"FINISHED"}
    out = capfd.readouterr().out
    reported = [line for line in out.splitlines() if line.startswith(("Info:", "Warning:"))]
    return reported, out, scene.radiosity.last_report.splitlines()


def warning_headers(lines):
    return [line for line in lines if WARNINGS_HEADER.fullmatch(line)]

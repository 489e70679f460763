"""The batch command `radiosity-bake`, run as a user runs it: the console script that this
environment's `make setup` installed, in a subprocess. Exit codes, the one-line errors (never a
traceback), the safe opening of .blend files, and a real bake read back from the saved file."""
import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = Path(sys.executable).with_name("radiosity-bake")
PREFIX = "radiosity-bake: error: "


def run(*args, cwd=None, timeout=300, command=None):
    proc = subprocess.run([*(command or [str(SCRIPT)]), *map(str, args)], cwd=cwd, capture_output=True,
                          timeout=timeout, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    # Decoded by hand: text=True would turn the progress line's carriage returns into newlines.
    proc.stdout, proc.stderr = (b.decode("utf-8", "replace") for b in (proc.stdout, proc.stderr))
    assert "Traceback" not in proc.stderr + proc.stdout, proc.stderr
    return proc


def error_line(proc):
    """The failure's one error line; asserts there is exactly one and it closes stderr."""
    assert proc.returncode == 1, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    lines = [ln for ln in proc.stderr.splitlines() if ln.startswith(PREFIX) or "error:" in ln]
    assert len(lines) == 1, proc.stderr
    assert proc.stderr.rstrip("\n").splitlines()[-1] == lines[0]
    return lines[0]


def save(path):
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    return Path(path)


def lit_box(build, path):
    """A closed 1 m box seen from inside, its ceiling emissive."""
    grey = build.material("Grey", base=(0.5, 0.5, 0.5))
    lamp = build.material("Lamp", base=(0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0), strength=3.0)
    v = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
    f = [(0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
    build.mesh("Box", v, f, [grey, lamp], material_index=[0, 1, 0, 0, 0, 0])
    return save(path)


def dark_box(build, path):
    """A grey box and nothing that emits light (no lights, no world)."""
    build.cube("Cube", (0, 0, 0), 1.0, build.material("Grey"))
    bpy.context.scene.world = None
    return save(path)


def test_console_script_is_installed():
    assert SCRIPT.is_file() and os.access(SCRIPT, os.X_OK), f"{SCRIPT} missing: run `make setup`"


def test_missing_file(tmp_path):
    missing = tmp_path / "nowhere.blend"
    assert error_line(run(missing)) == f"{PREFIX}no such file: {missing}"


def test_not_a_blend_file(tmp_path):
    text = tmp_path / "notes.blend"
    text.write_text("this is not a blend file\n")
    assert error_line(run(text)) == f"{PREFIX}not a .blend file: {text}"


def test_damaged_blend_file(build, tmp_path):
    good = dark_box(build, tmp_path / "good.blend")
    damaged = tmp_path / "damaged.blend"
    damaged.write_bytes(good.read_bytes()[:1500])  # the header survives, the rest is cut off
    line = error_line(run(damaged, "--output", tmp_path / "out"))
    assert re.fullmatch(re.escape(f"{PREFIX}cannot read {damaged}: ") + r"\S.*", line), line


def test_nothing_emits_light(build, tmp_path):
    dark = dark_box(build, tmp_path / "dark.blend")
    line = error_line(run(dark, "--quality", "draft"))
    assert re.fullmatch(re.escape(PREFIX) + r"Nothing in the scene emits light\b.*", line), line
    assert not (tmp_path / "dark_radiosity").exists(), "a failed bake leaves no output folder behind"


def test_output_folder_is_a_file(build, tmp_path):
    dark = dark_box(build, tmp_path / "dark.blend")
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    assert error_line(run(dark, "--output", blocker)) == \
        f"{PREFIX}cannot write to output folder {blocker}: it is a file"
    below = blocker / "out"
    assert error_line(run(dark, "--output", below)) == \
        f"{PREFIX}cannot write to output folder {below}: Not a directory"


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0,
                    reason="root writes into read-only folders; the two cases above still run")
def test_output_folder_without_write_permission(build, tmp_path):
    dark = dark_box(build, tmp_path / "dark.blend")
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    try:
        assert error_line(run(dark, "--output", locked)) == \
            f"{PREFIX}cannot write to output folder {locked}: Permission denied"
    finally:
        locked.chmod(0o755)


def test_save_blend_into_missing_folder(build, tmp_path):
    dark = dark_box(build, tmp_path / "dark.blend")
    target = tmp_path / "missing" / "baked.blend"
    assert error_line(run(dark, "--save-blend", target)) == \
        f"{PREFIX}cannot write {target}: no folder {target.parent}"


@pytest.mark.parametrize("args", [
    [],                                                  # no input
    ["x.blend", "--quality", "ultra"],                   # not a preset
    ["x.blend", "--target", "texture"],                  # not a target
    ["x.blend", "--save-blend", "baked.txt"],            # not a .blend name
    ["x.blend", "--frobnicate"],                         # unknown option
])
def test_bad_arguments_exit_2(args, tmp_path):
    proc = run(*args, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.rstrip().splitlines()[-1].startswith(PREFIX)
    assert "usage: radiosity-bake" in proc.stderr


def test_help_exits_0():
    proc = run("--help")
    assert proc.returncode == 0 and "--enable-scripts" in proc.stdout


def scripted_dark_box(build, path, marker):
    """A .blend whose registered text block writes `marker` when the file's scripts are allowed to run."""
    dark_box(build, path)
    text = bpy.data.texts.new("autorun.py")
    text.write(f"open({str(marker)!r}, 'w').write('ran')\n")
    text.use_module = True  # Blender runs it on load when auto-run of scripts is allowed
    return save(path)


def test_embedded_scripts_do_not_run_unless_enabled(build, tmp_path):
    marker = tmp_path / "script_ran"
    blend = scripted_dark_box(build, tmp_path / "scripted.blend", marker)
    error_line(run(blend, "--quality", "draft"))  # nothing emits light, but the file was opened
    assert not marker.exists(), "opening a .blend ran its embedded script without --enable-scripts"
    error_line(run(blend, "--quality", "draft", "--enable-scripts"))
    assert marker.exists(), "--enable-scripts did not let the file's script run (the test above proves nothing)"


def test_bakes_and_saves(build, tmp_path):
    src = lit_box(build, tmp_path / "lit box.blend")  # a space in the name, as users have
    saved = tmp_path / "baked" / "result.blend"
    saved.parent.mkdir()
    proc = run(src, "--quality", "draft", "--save-blend", saved)
    assert proc.returncode == 0, proc.stderr[-3000:]
    # Progress is one line rewritten in place, closed by one newline.
    assert proc.stderr.count("\n") == 1 and proc.stderr.endswith("\n"), proc.stderr
    assert "\r" in proc.stderr and "100.0%" in proc.stderr
    assert f"{saved}" in proc.stdout and "Done" in proc.stdout
    # the plan first (before the solve), then after it with what each decision cost
    out = proc.stdout.splitlines()
    assert out[0] == "Plan before the bake:" and out[1].startswith("  occlusion: ")
    assert "Plan (what each decision cost or saved):" in out
    out_dir = tmp_path / "lit box_radiosity"
    assert (out_dir / "lit box_report.txt").read_text().startswith(f"input: {src}")
    assert not (out_dir / "lit box.blend").exists(), "--save-blend replaces the default location"
    assert src.stat().st_size > 0

    bpy.ops.wm.open_mainfile(filepath=str(saved), load_ui=False, use_scripts=False)
    try:
        me = bpy.data.objects["Box"].data
        attr = me.color_attributes.get("Radiosity")
        assert attr is not None, list(me.color_attributes.keys())
        assert attr.data_type == "FLOAT_COLOR" and attr.domain == "CORNER"
        rgba = np.empty(len(me.loops) * 4, np.float32)
        attr.data.foreach_get("color", rgba)
        rgb = rgba.reshape(-1, 4)[:, :3]
        face_of_loop = np.repeat(np.arange(len(me.polygons)), [p.loop_total for p in me.polygons])
        emitter = face_of_loop == 1
        # The ceiling shows its own radiance (emission 3 W/sr/m^2 per band) plus what it gets back,
        # the grey walls and floor are lit by it: every corner is non-zero, none exceeds the light.
        assert np.all(np.isfinite(rgb)) and np.all(rgb[~emitter] > 0)
        assert np.all(rgb[emitter] >= 3.0 - 1e-4) and np.all(rgb[~emitter] < rgb[emitter].min())
    finally:
        bpy.ops.wm.read_factory_settings(use_empty=True)


def lit_floor(build, path):
    """The cheapest lit scene: a floor under an emissive quad."""
    build.grid("Floor", 1.0, 1, material=build.material("Grey"))
    lamp = build.material("Lamp", base=(0.0, 0.0, 0.0), emission=(1.0, 1.0, 1.0), strength=3.0)
    build.mesh("Lamp", [(-.2, -.2, 1), (-.2, .2, 1), (.2, .2, 1), (.2, -.2, 1)], [(0, 1, 2, 3)], [lamp])
    return save(path)


def test_default_output_beside_the_input(build, tmp_path):
    src = lit_floor(build, tmp_path / "box.blend")
    proc = run(src, "--quality", "draft")
    assert proc.returncode == 0, proc.stderr[-3000:]
    out_dir = tmp_path / "box_radiosity"
    # the default target is the panel's (addon/defaults.py), the colour attribute: no lightmaps
    assert sorted(p.name for p in out_dir.iterdir()) == ["box.blend", "box_report.txt"]


def test_runs_as_a_blender_script(build, tmp_path):
    """`blender ... --python addon/cli.py -- args`, as the README documents for a real Blender:
    here the bpy module plays Blender (same sys.argv, the script run as __main__)."""
    dark = dark_box(build, tmp_path / "dark.blend")
    code = textwrap.dedent(f"""
        import os, runpy, sys
        import bpy
        sys.argv = ['blender', '--background', '--python', 'cli.py', '--', {str(dark)!r}, '--quality', 'draft']
        try:
            runpy.run_path({str(ROOT / 'addon' / 'cli.py')!r}, run_name='__main__')
        except SystemExit as ex:  # as Blender does with --python-exit-code; no teardown (bpy 4.2 crashes there)
            sys.stderr.flush()
            os._exit(ex.code)
    """)
    work = tmp_path / "elsewhere"
    work.mkdir()
    proc = run(command=[sys.executable, "-c", code], cwd=work)
    assert re.fullmatch(re.escape(PREFIX) + r"Nothing in the scene emits light\b.*", error_line(proc))

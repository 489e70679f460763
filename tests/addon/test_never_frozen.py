"""Never frozen (issue 16): the modal operator's steps (BakeJob.step) stay short through the whole
bake, the lightmap phase included, with a progress fraction, the phase's name and an ETA; Esc during
the lightmaps keeps what was written and the report names what was not."""
import time
from pathlib import Path

import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, lightmap_bake as lmb  # noqa: E402

STEP = 0.03          # operators.STEP_SECONDS
LONGEST = 0.5        # a step's wall time on a loaded 2-core machine; about 0.1 s when quiet


def _room(build):
    wall = build.material("Wall", base=(0.6, 0.5, 0.4))
    build.box_room("Room", size=(4.0, 4.0, 3.0), material=wall)
    build.cube("Box", (1.0, 1.0, 0.4), 0.4, material=build.material("Box", base=(0.3, 0.5, 0.7)))
    build.cube("Crate", (3.0, 2.5, 0.3), 0.3, material=build.material("Crate", base=(0.7, 0.6, 0.2)))
    build.light("Bulb", "POINT", location=(2.0, 2.0, 2.5), energy=300.0)


def _job(tmp_path, density=24.0):
    return bake.BakeJob(bpy.context.scene, quality="draft", target="BOTH", lightmap_dir=str(tmp_path),
                        texel_density=density, background=True)


def test_every_step_is_short_and_the_lightmap_phase_is_followed(build, tmp_path):
    _room(build)
    job = _job(tmp_path)
    longest, phases, messages, fractions, etas = {}, [], [], [], []
    t_start = time.perf_counter()
    while True:
        phase = job.phase
        t0 = time.perf_counter()
        done = job.step(STEP)
        longest[phase] = max(longest.get(phase, 0.0), time.perf_counter() - t0)
        if job.phase not in phases:
            phases.append(job.phase)
        messages.append(job.message)
        fractions.append(job.fraction)
        if job.phase == "lightmaps":
            etas.append(job.eta)
        if done:
            break
        assert time.perf_counter() - t_start < 300
    report = job.finish()
    assert phases[-2:] == ["lightmaps", "done"] and "solve" in phases
    # the lightmap phase (and the step that starts it, writing the attributes) stays short; the
    # solver's own steps are the core's (radiosity_core.Solver.step)
    assert longest["lightmaps"] < LONGEST, f"a lightmap step took {longest['lightmaps']:.2f} s"
    lm = [m for m in messages if m.startswith("Radiosity lightmaps:")]
    # the phase's name follows it (a quick phase may start and end within one step)
    assert len(set(lm)) >= 3 and any("texels" in m or "writing" in m for m in lm)
    assert all(b >= a - 1e-9 for a, b in zip(fractions, fractions[1:])), "the progress bar went back"
    assert etas and all(e is not None and e >= 0 for e in etas)
    assert sorted(r["object"] for r in report.stats["lightmaps"]) == ["Box", "Crate", "Room"]
    assert not report.cancelled


def _step_until(job, predicate):
    t0 = time.perf_counter()
    while not predicate():
        assert not job.step(STEP), "the bake ended before the moment the test waits for"
        assert time.perf_counter() - t0 < 300


def _files(folder):
    return sorted(str(p) for p in Path(folder).iterdir())


def _record_files(report):
    return sorted({p for r in report.stats["lightmaps"] for p in (r["path"], r.get("rgbm")) if p})


def test_esc_while_writing_keeps_what_was_written_and_names_the_rest(build, tmp_path):
    _room(build)
    job = _job(tmp_path)
    _step_until(job, lambda: job.phase == "lightmaps" and "writing" in job.message)
    job.cancel()
    assert job.step(STEP) is True
    report = job.finish()
    assert report.cancelled and report.ok
    # what the report says was written is exactly what is on disk, nothing half written beside it
    assert _files(tmp_path) == sorted(str(Path(p).resolve()) for p in _record_files(report)) or \
        _files(tmp_path) == _record_files(report)
    written = {r["object"] for r in report.stats["lightmaps"]}
    missing = {"Box", "Crate", "Room"} - written
    for name in written:
        assert lmb.UV_NAME in bpy.data.objects[name].data.uv_layers
    if missing:
        line = next(line for line in report.lines if line.startswith("Lightmaps not written"))
        assert all(f"'{n}'" in line for n in missing) and not any(f"'{n}'" in line for n in written)
    assert "Radiosity" in bpy.data.objects["Room"].data.color_attributes   # the solve's result is kept


def test_esc_during_the_texels_writes_no_lightmap(build, tmp_path):
    _room(build)
    job = _job(tmp_path)
    _step_until(job, lambda: job.phase == "lightmaps" and "texels" in job.message)
    job.cancel()
    report = job.finish()
    assert report.stats["lightmaps"] == [] and not list(Path(tmp_path).iterdir())
    line = next(line for line in report.lines if line.startswith("Lightmaps not written"))
    assert all(f"'{n}'" in line for n in ("Box", "Crate", "Room"))
    assert not [im for im in bpy.data.images if im.get(lmb.IMAGE_TAG)]
    assert "Radiosity" in bpy.data.objects["Room"].data.color_attributes

"""Never frozen (issue 16): the modal operator's steps (BakeJob.step) stay short through the whole
bake, the lightmap phase included, with a progress fraction, the phase's name and an ETA; the solve
runs in a thread of its own while the main thread polls, even through a solver step of seconds; Esc
during the solve ends it within the step under way (the contact refinement too, whose steps are
short), and Esc during the lightmaps keeps what was written and the report names what was not."""
import functools
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, lightmap_bake as lmb, operators, rc  # noqa: E402
from addon.solve_worker import SolveWorker  # noqa: E402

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
    # one lightmap step at a time (seconds=0): a sub-phase as short as writing a shared page is
    # seen whatever the machine's speed
    t0 = time.perf_counter()
    while not predicate():
        seconds = 0.0 if job.phase == "lightmaps" else STEP
        assert not job.step(seconds), "the bake ended before the moment the test waits for"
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


# -- the solve in its own thread, through solver steps of seconds and a contact refinement of seconds

POLL_CPU = 0.2       # the main thread's CPU time per poll (the budget)
LONG_STEP = 0.3      # a solver step at least this long: the worker is "mid-step" for the test


def _long_worker_steps(monkeypatch, seconds):
    # the worker asks each solver step for `seconds`, as one sweep over a large scene's patches takes
    monkeypatch.setattr(bake, "SolveWorker", functools.partial(SolveWorker, seconds=seconds))


def _contact_room(build):
    """A room with eight boxes standing on its floor: at draft the contact refinement along their
    feet takes seconds; a loose tolerance keeps the shooting before it short."""
    build.box_room("Room", size=(4.0, 4.0, 3.0), material=build.material("Wall", base=(0.6, 0.5, 0.4)))
    for i in range(8):
        build.cube(f"Box{i}", (0.6 + 0.7 * (i % 4), 0.8 + 2.0 * (i // 4), 0.25), 0.25,
                   material=build.material(f"Box{i}", base=(0.3, 0.5, 0.7)))
    build.light("Bulb", "POINT", location=(2.0, 2.0, 2.5), energy=300.0)
    return rc.Settings.preset("draft", tolerance=0.05)


def _poll(tick, job):
    """One timer event of the modal Bake, as its main thread sees it: (done, CPU s, wall s)."""
    c0, w0 = time.thread_time(), time.perf_counter()
    done = tick()
    job.fraction, job.message, job.eta   # what the modal reads for the progress bar and status text
    return done, time.thread_time() - c0, time.perf_counter() - w0


def test_the_solve_runs_beside_the_ui_and_gives_the_plain_solve(build, monkeypatch):
    settings = _contact_room(build)
    _long_worker_steps(monkeypatch, 1.0)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    tick = operators.BakeTicker(job)
    cpu, wall, mid_step, previews, t0 = [], [], 0, 0, time.perf_counter()
    room = bpy.data.objects["Room"].data
    while True:
        done, c, w = _poll(tick, job)
        cpu.append(c)
        wall.append(w)
        worker = job.solve_thread
        mid_step += worker is not None and worker.in_step_for > LONG_STEP
        previews += room.color_attributes.get("Radiosity") is not None and job.phase == "solve"
        if done:
            break
        assert time.perf_counter() - t0 < 120
        time.sleep(operators.STEP_SECONDS)   # Blender's timer: the UI's own time between events
    report = job.finish()
    assert not report.cancelled
    # the contact refinement ran, as steps longer than LONG_STEP (how long in all depends on the machine)
    assert job.solver.stage_seconds["refinement"] > LONG_STEP, job.solver.stage_seconds
    assert mid_step >= 5, "the main thread was not polled while the worker was inside a long step"
    assert max(cpu) < POLL_CPU, f"a poll took {max(cpu):.3f} s of the main thread's CPU"
    assert max(wall) < LONGEST, f"a poll took {max(wall):.3f} s"
    assert previews > 0   # the live preview reached the mesh while solving
    # the same solve as stepping the core on one thread, to the bit
    plain = rc.Solver(job.extraction.scene, settings)
    while not plain.step(0.03):
        pass
    expected = plain.result()
    assert report.stats["shots"] == plain.shots
    assert np.array_equal(job.result.face_radiance, expected.face_radiance)
    assert np.array_equal(job.result.face_radiance_back, expected.face_radiance_back)


def test_esc_inside_a_long_solver_step_ends_it_early(build, monkeypatch):
    settings = _contact_room(build)
    _long_worker_steps(monkeypatch, 5.0)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    tick = operators.BakeTicker(job)
    t0 = time.perf_counter()

    while job.solve_thread is None or job.solve_thread.in_step_for < LONG_STEP:
        assert not tick(), "the solve ended before its long step"
        assert time.perf_counter() - t0 < 120
        time.sleep(0.01)
    worker, t_cancel = job.solve_thread, time.perf_counter()
    job.cancel()   # what Esc does
    steps = worker.steps
    cpu, stopping_polls, done = [], 0, False
    while not done:
        if job.stopping:
            assert "cancelling" in job.message
            stopping_polls += 1
        done, c, _w = _poll(tick, job)
        cpu.append(c)
        assert time.perf_counter() - t0 < 120
        time.sleep(operators.STEP_SECONDS)
    waited = time.perf_counter() - t_cancel
    assert worker.steps <= steps + 1, "the worker went on stepping after Esc"
    assert not job.stopping and max(cpu) < POLL_CPU
    # the solver sees the cancel within its step: the piece of work under way, not the rest of the 5 s
    assert waited < 2.5, f"Esc waited {waited:.1f} s"
    if waited > 0.3:
        assert stopping_polls > 0, "the UI was not polled while the worker finished its step"
    report = job.finish()
    assert report.cancelled and report.ok
    assert report.stats["shots"] > 0
    assert "Radiosity" in bpy.data.objects["Room"].data.color_attributes   # the partial result is kept


def _assert_cancelled_with_a_balanced_solution(report):
    """A cancelled bake that kept its last whole solution: written to the room, its energy balanced."""
    assert report.cancelled and report.ok and "Radiosity" in bpy.data.objects["Room"].data.color_attributes
    st = report.stats
    emitted = np.asarray(st["emitted"], float)
    balance = emitted - np.asarray(st["absorbed"]) - np.asarray(st["escaped"]) - np.asarray(st["unsent"])
    assert np.max(np.abs(balance) / emitted) < 1e-9


def test_the_refinement_runs_in_short_steps_and_esc_there_keeps_a_whole_solution(build):
    """The contact refinement (seconds here) runs in solver steps of about the worker's 0.1 s, its
    stage in the status text; Esc inside it ends the solve at the next step, keeping the solution
    before the refinement pass under way, balanced."""
    settings = _contact_room(build)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    tick = operators.BakeTicker(job)
    t0 = time.perf_counter()
    longest, polls = 0.0, 0
    while "(refinement)" not in job.message or polls < 10:
        assert not tick(), "the solve ended before the refinement had run ten polls"
        if "(refinement)" in job.message:
            polls += 1
            longest = max(longest, job.solve_thread.in_step_for)
        assert time.perf_counter() - t0 < 120
        time.sleep(operators.STEP_SECONDS)
    assert longest < LONGEST, f"a solver step inside the refinement ran {longest:.2f} s"
    worker, t_cancel = job.solve_thread, time.perf_counter()
    job.cancel()
    while not tick():
        assert time.perf_counter() - t0 < 120
        time.sleep(operators.STEP_SECONDS)
    assert time.perf_counter() - t_cancel < 2.0 and not worker.running
    _assert_cancelled_with_a_balanced_solution(job.finish())


def _finer_model_threads():
    return [t for t in threading.enumerate() if t.name == "radiosity-refine-setup" and t.is_alive()]


def test_esc_while_the_finer_model_is_built_ends_its_thread_with_the_solve(build):
    """A contact refinement pass builds its finer model on a thread of its own (seconds on a large
    scene): Esc while it runs ends the solve at its next step (the solve's thread only polls that
    one) and that thread by its next stage; the pass is dropped and the solution before it kept,
    balanced. (Here the build takes about half a second: the bound is the solve's, generous.)"""
    build.box_room("Room", size=(4.0, 4.0, 3.0), material=build.material("Wall", base=(0.6, 0.5, 0.4)))
    for i in range(24):
        build.cube(f"Box{i}", (0.4 + 0.45 * (i % 8), 0.5 + 0.6 * (i // 8), 0.15), 0.15,
                   material=build.material(f"Box{i}", base=(0.3, 0.5, 0.7)))
    build.light("Bulb", "POINT", location=(2.0, 2.0, 2.5), energy=300.0)
    settings = rc.Settings.preset("draft", tolerance=0.05)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    tick = operators.BakeTicker(job)
    t0 = time.perf_counter()
    while not _finer_model_threads():
        assert not tick(), "the solve ended before a refinement pass built its finer model"
        assert time.perf_counter() - t0 < 120
        time.sleep(0.005)
    building, t_cancel = _finer_model_threads()[0], time.perf_counter()
    job.cancel()
    while not tick():
        assert time.perf_counter() - t0 < 120
        time.sleep(operators.STEP_SECONDS)
    building.join(2.5 - (time.perf_counter() - t_cancel))
    assert not building.is_alive(), "the finer model's thread went on after Esc"
    assert time.perf_counter() - t_cancel < 2.5
    _assert_cancelled_with_a_balanced_solution(job.finish())


def test_an_error_in_the_solve_thread_is_raised_on_the_main_thread(build):
    settings = _contact_room(build)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings)   # its solver, not stepped

    def failing_preview(solver):   # a real error of the core, between two steps
        return solver.result().radiance_at([[np.nan, 0.0, 0.0]], [0])

    worker = SolveWorker(job.solver, preview=failing_preview, final=lambda solver: "the final result")
    worker.request_preview()
    assert worker.join(60.0), "the worker went on after its preview failed"
    with pytest.raises(rc.RadiosityError, match="finite"):
        worker.poll()
    assert worker.steps >= 1 and worker.final_value is None and not job.solver.done


def test_nothing_reads_the_solver_before_step_has_seen_its_setup_end(build):
    # the setup thread sets job.solver before it ends: a preview, progress or message then must
    # not evaluate the solution on the main thread (step() starts the solve's thread first)
    settings = _contact_room(build)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    t0 = time.perf_counter()
    while job.solver is None:
        assert time.perf_counter() - t0 < 60
        time.sleep(0.001)
    job.preview()
    assert job.phase == "setup" and job.fraction == 0.0 and job.solve_thread is None
    assert "Radiosity" not in bpy.data.objects["Room"].data.color_attributes
    job.cancel()
    while not job.step(STEP):
        assert time.perf_counter() - t0 < 120
    assert job.finish().cancelled


def test_ctrl_c_stops_the_batch_command_at_a_step(build, tmp_path):
    """The batch command steps the solver on its own thread (no UI): Ctrl+C there asks it to stop,
    seen between two steps, and the command ends with one error line and nothing saved."""
    _contact_room(build)
    src = tmp_path / "room.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(src), copy=True)
    script = Path(sys.executable).with_name("radiosity-bake")
    proc = subprocess.Popen([str(script), str(src), "--quality", "draft", "--target", "vertex"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    err = []
    reader = threading.Thread(target=lambda: err.extend(iter(lambda: proc.stderr.read(1), b"")), daemon=True)
    reader.start()
    t0 = time.perf_counter()
    try:
        while b"shots" not in b"".join(err):   # the solve has begun
            assert proc.poll() is None, b"".join(err).decode()[-2000:]
            assert time.perf_counter() - t0 < 120
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        t_int = time.perf_counter()
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    reader.join(10)
    stderr = b"".join(err).decode("utf-8", "replace")
    assert proc.returncode == 1 and "Traceback" not in stderr, stderr[-2000:]
    assert stderr.rstrip().splitlines()[-1].endswith("radiosity-bake: error: cancelled: nothing saved"), repr(stderr[-600:])
    assert time.perf_counter() - t_int < 30    # at the next step, not the whole bake
    assert not (tmp_path / "room_radiosity" / "room.blend").exists()

"""The colour attributes' evaluation after the solve (where the plan gathers: rays at every corner,
minutes on a large scene) runs in the core's bounded steps: the panel and the batch command show
its progress ('colour attributes (final gather): N of M corners', an ETA), its values are those of
one evaluation of all the corners, and Esc or Ctrl+C during it stops it at once, writing the
attributes interpolated between elements and saying so in the report."""
import io
import re
import time

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, cli, operators, properties, rc, writeback  # noqa: E402
from checker_texture import checker, image_material  # noqa: E402

COUNT = re.compile(r"colour attributes \(final gather\): ([\d,]+) of ([\d,]+) corners")


@pytest.fixture
def small_steps(monkeypatch):
    # a few hundred corners a step: the small scene's evaluation takes many steps, as a large one does
    monkeypatch.setattr(rc.Result, "RAYS_PER_STEP", 20_000)


def _rug_room(build):
    """A room with a rug of many small faces (the plan gathers: its patches are clusters of faces)
    and a textured box (its corners are evaluated once more, for the texture); nothing rests on
    anything, so there is no contact refinement. Returns settings with a loose tolerance."""
    build.box_room("Room", size=(4.0, 4.0, 3.0), material=build.material("Wall", base=(0.6, 0.5, 0.4)))
    rug = build.grid("Rug", 2.0, 80, z=0.02, material=build.material("Rug", base=(0.3, 0.5, 0.7)))
    rug.location = (2.0, 2.0, 0.0)
    image, _rgb = checker(4, (0.1, 0.1, 0.1), (0.8, 0.8, 0.8))
    box = build.cube("Box", (1.0, 1.0, 1.2), 0.3, material=image_material(build, "Checker", image)[0])
    uv = box.data.uv_layers.new(name="UVMap")
    uv.uv.foreach_set("vector", (build.corner_positions(box)[:, :2] * 2.0).ravel())
    build.light("Bulb", "POINT", location=(2.0, 2.0, 2.5), energy=300.0)
    return rc.Settings.preset("draft", tolerance=0.05)


def _counts(messages):
    return [int(m.group(1).replace(",", "")) for m in map(COUNT.search, messages) if m]


def _written(build, job):
    """(front, back) corner colours on the meshes, by object name."""
    front = {ob.name: build.corner_colors(ob) for _c, ob in job.writer.targets}
    back = {ob.name: build.corner_colors(ob, writeback.BACK) for c, ob in job.writer.targets if c.two_sided}
    return front, back


def _as_written(job, values):
    front, back = values
    return ({ob.name: front[id(c)][:, :3] for c, ob in job.writer.targets},
            {ob.name: back[id(c)][:, :3] for c, ob in job.writer.targets if c.two_sided})


def _assert_same(a, b):
    for side_a, side_b in zip(a, b):
        assert side_a.keys() == side_b.keys()
        for name in side_a:
            assert np.array_equal(side_a[name], side_b[name]), name


def _bake_in_background(job, until=None):
    """Poll the job as the modal Bake does; returns what the panel showed at each poll: (phase,
    message, fraction, eta). until(job) True: stop polling there (the job goes on)."""
    tick, seen, t0 = operators.BakeTicker(job), [], time.perf_counter()
    while True:
        done = tick()
        seen.append((job.phase, job.message, job.fraction, job.eta))
        if done or (until is not None and until(job)):
            return seen
        assert time.perf_counter() - t0 < 300
        time.sleep(operators.STEP_SECONDS)


def test_final_gather_progress_in_the_panel_and_its_values_are_one_evaluations(build, small_steps, monkeypatch):
    settings = _rug_room(build)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    seen = _bake_in_background(job)
    report = job.finish()
    assert not report.cancelled and report.stats["final_gather_done"] == 1.0
    shown = [s for s in seen if s[0] == "attributes"]
    counts = _counts(m for _p, m, _f, _e in shown)
    total = job.writer.corners
    assert len(set(counts)) >= 3, [m for _p, m, _f, _e in shown]    # the phase moved, poll by poll
    assert counts == sorted(counts) and 0 < counts[-1] <= total
    assert all(f"of {total:,} corners" in m for _p, m, _f, _e in shown if COUNT.search(m))
    assert all(e is not None and e >= 0 for _p, _m, _f, e in shown)
    fractions = [f for _p, _m, f, _e in seen]
    assert all(b >= a - 1e-12 for a, b in zip(fractions, fractions[1:])), "the progress bar went back"
    last_solve = max(f for p, _m, f, _e in seen if p == "solve")
    assert shown[-1][2] > last_solve   # the bar moves on through the evaluation
    written = _written(build, job)
    # the same values as one evaluation per side and quantity (the core's steps at their own size) ...
    monkeypatch.setattr(rc.Result, "RAYS_PER_STEP", 10 ** 12)
    _assert_same(written, _as_written(job, job.writer.values(job.result)))
    # ... and, on the untextured meshes, the core's radiance at all the corners in one call
    result, targets = job.result, job.writer.targets
    for side in (+1, -1):
        samples = [(ob.name, job.writer._samples[id(c)]) for c, ob in targets if side > 0 or c.two_sided]
        points, faces, valid = (np.concatenate([s[k] for _n, s in samples]) for k in range(3))
        radiance = np.zeros((len(points), 3), np.float32)
        radiance[valid] = result.radiance_at(points[valid], faces[valid], side=side)
        start = 0
        for name, s in samples:
            if name != "Box":
                assert np.array_equal(written[0 if side > 0 else 1][name], radiance[start:start + len(s[0])]), name
            start += len(s[0])


def test_esc_during_the_final_gather_stops_it_and_interpolates_the_attributes(build, small_steps):
    settings = _rug_room(build)
    job = bake.BakeJob(bpy.context.scene, target="VERTEX", settings=settings, background=True)
    corners = job.writer.corners
    _bake_in_background(job, until=lambda j: j.phase == "attributes" and any(_counts([j.message])))
    worker, t_esc = job.solve_thread, time.perf_counter()
    job.cancel()   # what Esc does
    seen = _bake_in_background(job)
    waited = time.perf_counter() - t_esc
    assert waited < 2.0, f"the bake went on for {waited:.1f} s after Esc"
    assert worker.stopped and not worker.running
    report = job.finish()
    assert report.cancelled and report.ok
    done = report.stats["final_gather_done"]
    assert 0 < done < 1
    line = next(w for w in report.warnings if w.startswith("Final gather stopped at"))
    assert f"{done:.0%}" in line and "interpolated between elements" in line
    assert any("Wrote 'Radiosity' to 3 meshes" in x for x in report.lines)
    assert all(c < corners for c in _counts(m for _p, m, _f, _e in seen))
    # what is written: the solved result interpolated between elements, no gather rays
    _assert_same(_written(build, job), _as_written(job, job.writer.values(job.solver.result(preview=True))))


def test_the_batch_command_prints_the_final_gather_then_the_lightmap_texels(build, small_steps, tmp_path):
    _batch_settings(build)
    stream = io.StringIO()
    progress = cli.Progress(stream)
    progress.interval = 0.0   # every step's line (a terminal gets one each 0.1 s, a log each second)
    report = bake.run_bake(bpy.context.scene, target="BOTH", progress=progress, lightmap_dir=str(tmp_path),
                           texel_density=8.0)
    assert not report.cancelled and report.stats["final_gather_done"] == 1.0
    lines = [line.strip() for line in stream.getvalue().split("\r") if line.strip()]
    gather = [line for line in lines if COUNT.search(line)]
    assert len(set(_counts(gather))) >= 3, lines
    assert all(line.endswith(" left") for line in gather)
    texels = [line for line in lines if "Radiosity lightmaps: texels" in line]
    assert texels and lines.index(texels[0]) > lines.index(gather[-1])    # the texels come after
    assert all(line.endswith(" left") for line in texels)
    percent = [float(line.split("%")[0].split()[-1]) for line in lines]
    assert all(b >= a for a, b in zip(percent, percent[1:]))


def _cancel_in_the_final_gather(asked):
    def progress(_fraction, message):
        if not asked and any(_counts([message])):
            asked.append(time.perf_counter())
        return not asked
    return progress


def _batch_settings(build):
    _rug_room(build)
    props = bpy.context.scene.radiosity
    props.quality, props.use_advanced = "draft", True
    properties.fill_advanced_from_preset(props)
    props.tolerance = 0.05


def test_a_cancel_of_run_bake_during_the_final_gather_stops_at_once(build, small_steps):
    """run_bake steps the evaluation on its caller's thread: a progress that returns False (a
    script's cancel) ends it within a step, and the bake ends cancelled with the attributes
    interpolated."""
    _batch_settings(build)
    asked = []
    report = bake.run_bake(bpy.context.scene, target="VERTEX", progress=_cancel_in_the_final_gather(asked))
    assert asked and time.perf_counter() - asked[0] < 2.0
    assert report.cancelled and 0 < report.stats["final_gather_done"] < 1
    assert any(w.startswith("Final gather stopped at") for w in report.warnings)
    assert "Radiosity" in bpy.data.objects["Rug"].data.color_attributes


def test_ctrl_c_of_the_batch_command_during_the_final_gather_writes_nothing(build, small_steps):
    """The batch command saves nothing after Ctrl+C (keep_partial=False): the bake then ends at the
    step under way, without evaluating the attributes it would throw away."""
    _batch_settings(build)
    asked = []
    report = bake.run_bake(bpy.context.scene, target="VERTEX", progress=_cancel_in_the_final_gather(asked),
                           keep_partial=False)
    assert asked and time.perf_counter() - asked[0] < 1.0
    assert report.cancelled and not report.ok
    assert not any(writeback.FRONT in ob.data.color_attributes for ob in bpy.data.objects if ob.type == "MESH")


def test_the_time_estimate_before_the_bake_counts_the_final_gather(build):
    """The report's 'estimated before the bake' is the whole bake's: the setup already spent, the
    solve, and where the plan gathers, the evaluation of every corner (the core's
    estimate.evaluation_seconds), so that on a scene of many small faces it no longer leaves out
    half the time; the same evaluation without the gather is estimated at a few rays a corner."""
    _batch_settings(build)
    report = bake.run_bake(bpy.context.scene, target="VERTEX")
    assert report.ok and report.stats["plan"]["final_gather"]
    settings = rc.Settings.preset("draft")
    # every written mesh's corners, front sides only: a lower bound of what was evaluated
    corners = sum(len(ob.data.loops) for ob in bpy.data.objects
                  if ob.type == "MESH" and writeback.FRONT in ob.data.color_attributes)
    assert corners > 3000
    assert rc.estimate.evaluation_seconds(1000, settings, True) > 20 * rc.estimate.evaluation_seconds(1000, settings, False)
    assert report.stats["estimate_before"] >= report.stats["stage_seconds"]["setup"] + report.stats["estimated_seconds"] \
        + rc.estimate.evaluation_seconds(corners, settings, True)

"""Refinement in steps: once the solve converges, Solver.step runs the refinement passes a bounded
piece at a time (refine.iter_refine), so a caller polling for Esc or Ctrl+C waits a short step, not
the whole refinement; the answer is the one-call refinement's, bit for bit, and a cancel between
steps leaves a consistent solution (the one before the pass under way)."""
import time

import numpy as np
import pytest

import radiosity_core as rc
from closed_form import energy_residual
from test_refine import box_on_floor

LONGEST = 0.5     # a step's wall time on a loaded 2-core machine (step(0.1) asks for 0.1)


def settings(preset="medium", passes=2):
    return rc.Settings.preset(preset, contact_refine=passes)


def to_refinement(solver):
    """Step one unit at a time until the refinement has begun (nothing of it done yet)."""
    while solver.stage != "refinement":
        assert not solver.step(0.0), "the solve ended without refining"
    return solver


@pytest.fixture(scope="module")
def one_pass():
    return rc.solve(box_on_floor()[0], settings(passes=1))


def test_tiny_steps_give_the_answer_of_one_big_step():
    s = box_on_floor()[0]
    big = rc.Solver(s, settings("draft"))
    assert big.step(1e9)
    tiny = rc.Solver(s, settings("draft"))
    steps = 0
    while not tiny.step(0.0):
        steps += 1
    a, b = big.result(), tiny.result()
    assert a.stats["refined_patches"] > 0 and a.stats["refined_patches"] == b.stats["refined_patches"]
    assert a.stats["elements"] == b.stats["elements"] > 0
    assert np.array_equal(a.element_radiance, b.element_radiance)
    assert np.array_equal(a.stats["emitted"], b.stats["emitted"])
    assert np.array_equal(a.stats["absorbed"], b.stats["absorbed"])
    assert steps > 100


def test_a_step_during_refinement_is_short_and_says_so():
    solver = to_refinement(rc.Solver(box_on_floor()[0], settings()))
    durations, stages, etas = [], [], []
    while solver.stage == "refinement" and not solver.done:
        t0 = time.perf_counter()
        solver.step(0.1)
        durations.append(time.perf_counter() - t0)
        p = solver.progress
        stages.append(p.stage)
        etas.append(p.eta)
    assert solver.step(1e9)
    r = solver.result()
    assert r.stats["refined_patches"] > 0
    # the refinement took several steps (it is seconds of work here), none of them long
    assert len(durations) >= 5 and sum(durations) > 1.0
    assert max(durations) < LONGEST, f"a refinement step took {max(durations):.2f} s"
    assert "refinement" in stages[:-1]
    assert any(e is not None and e > 0 for e in etas)
    # the stage's time is the whole refinement's, not its last step's
    assert r.stats["stage_seconds"]["refinement"] == pytest.approx(sum(durations), rel=0.1)
    assert energy_residual(r.stats) < 1e-12


def test_cancel_in_the_first_pass_keeps_the_converged_unrefined_solution():
    solver = to_refinement(rc.Solver(box_on_floor()[0], settings()))
    before = solver.result()
    for _ in range(5):
        solver.step(0.0)
    assert solver.stage == "refinement" and not solver.refined_patches
    solver.cancel()
    assert solver.step(0.1)
    r = solver.result()
    assert r.stats["cancelled"] and r.stats["refined_patches"] == 0
    assert r.stats["elements"] == before.stats["elements"]
    assert np.array_equal(r.element_radiance, before.element_radiance)
    assert np.array_equal(r.face_radiance, before.face_radiance)
    assert energy_residual(r.stats) < 1e-12


def test_cancel_in_the_second_pass_keeps_the_first(one_pass):
    solver = to_refinement(rc.Solver(box_on_floor()[0], settings(passes=2)))
    while not solver.refined_patches:
        assert not solver.step(0.1) and solver.stage == "refinement"
    solver.cancel()
    r = solver.result()
    assert r.stats["cancelled"]
    # the state after the first pass, whole: the arrays of one refinement pass, nothing of the second
    assert r.stats["elements"] == one_pass.stats["elements"] > 0
    assert r.stats["refined_patches"] == one_pass.stats["refined_patches"]
    assert np.array_equal(r.element_radiance, one_pass.element_radiance)
    assert energy_residual(r.stats) < 1e-12
    assert np.all(np.isfinite(r.element_radiance)) and np.all(r.element_radiance >= 0)
    # and it is usable like a full result
    L = r.radiance_at([[1.0, 1.0, 0.0]], [0])
    assert np.all(np.isfinite(L)) and np.all(L > 0)


def test_a_cancel_from_another_thread_ends_a_long_step_early():
    # the add-on's Esc: the main thread cancels while the solve's thread is inside step(seconds)
    import threading
    solver = rc.Solver(box_on_floor()[0], settings())
    timer = threading.Timer(0.3, solver.cancel)
    timer.start()
    t0 = time.perf_counter()
    try:
        assert solver.step(30.0)
    finally:
        timer.cancel()
    # within the piece of work under way (here an emitter's row, 0.1 s), not the rest of the solve (3 s)
    assert time.perf_counter() - t0 < 1.3
    r = solver.result()
    assert r.stats["cancelled"] and energy_residual(r.stats) < 1e-12

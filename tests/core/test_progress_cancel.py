"""Progress reporting, cancellation and the incremental Solver API.

solve(progress=cb) calls cb(p) after each step with p.shots, p.residual, p.elapsed (and p.stage);
returning False (not None) cancels, and the result holds the partial solution. Progressive
shooting only ever adds non-negative flux, so a partial solution lies at or below the converged one
everywhere, and its residual (unsent / emitted) is higher."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import ray_rad_room
from closed_form import energy_residual


@pytest.fixture(scope="module")
def room():
    s, walls, lamp = ray_rad_room(rho=0.8)
    full = rc.solve(s, rc.Settings.preset("draft"))
    return s, list(walls), full


def test_progress_is_called_and_cancel_returns_a_valid_partial_result(room):
    s, walls, full = room
    calls = []

    def cb(p):
        calls.append((p.shots, p.residual, p.elapsed, p.stage))
        if p.stage == "shooting" and p.shots >= 1:
            return False
        return None              # None must not cancel

    part = rc.solve(s, rc.Settings.preset("draft"), progress=cb)
    assert calls, "progress was never called"
    assert all(isinstance(c[0], int) and np.isfinite(c[1]) and c[2] >= 0 for c in calls)
    assert [c[2] for c in calls] == sorted(c[2] for c in calls)          # elapsed does not go back
    st = part.stats
    assert st["cancelled"] is True and st["converged"] is False
    assert full.stats["cancelled"] is False and full.stats["converged"] is True
    for a in (part.face_radiance, part.element_radiance):
        assert np.all(np.isfinite(a)) and np.all(a >= 0)
    assert energy_residual(st) < 1e-9
    # less converged than the full solve
    assert st["residual"] > full.stats["residual"]
    assert st["shots"] < full.stats["shots"]
    # progressive shooting only adds light: partial <= converged, and visibly lower somewhere
    assert np.all(part.face_radiance[walls] <= full.face_radiance[walls] * (1 + 1e-9))
    assert np.any(part.face_radiance[walls] < 0.99 * full.face_radiance[walls])
    # the partial result can be queried like a full one
    L = part.radiance_at([[2.0, 3.0, 0.0]], [walls[0]])
    assert L.shape == (1, 3) and np.all(np.isfinite(L)) and np.all(L > 0)


def test_cancel_at_the_first_call_is_balanced_whatever_the_stage():
    # cancelled as early as possible: whether the first call comes in the lights, emitters or
    # shooting stage, the partial result is valid and its residual counts what is left
    from test_energy import occluded_closed_room
    stages = []

    def cb(p):
        stages.append(p.stage)
        return False

    res = rc.solve(occluded_closed_room(), rc.Settings.preset("draft"), progress=cb)
    assert len(stages) == 1 and res.stats["cancelled"]
    assert energy_residual(res.stats) < 1e-9
    assert np.all(np.isfinite(res.face_radiance)) and np.all(res.face_radiance >= 0)
    assert res.stats["residual"] > rc.Settings.preset("draft").tolerance


def test_progress_without_cancel_changes_nothing(room):
    s, walls, full = room
    seen = []
    res = rc.solve(s, rc.Settings.preset("draft"), progress=lambda p: seen.append(p.residual))
    assert seen and res.stats["cancelled"] is False
    assert seen[-1] == pytest.approx(res.stats["residual"], abs=1e-12)   # the last call is the final state
    assert np.array_equal(res.face_radiance, full.face_radiance)


def test_incremental_solver_steps_converge_and_are_usable_mid_solve(room):
    s, walls, full = room
    solver = rc.Solver(s, rc.Settings.preset("draft"))
    residuals, floor_means = [], []
    for _ in range(100_000):
        done = solver.step(0.01)
        r = solver.result()
        assert np.all(np.isfinite(r.face_radiance)) and np.all(r.face_radiance >= 0)
        if solver.stage == "shooting":
            residuals.append(r.stats["residual"])
            floor_means.append(r.face_radiance[walls[0], 0])
        if done:
            break
    assert done and len(residuals) >= 3
    # in the shooting stage unsent flux only shrinks (each shot reflects rho < 1 of what it sends)
    assert all(b <= a + 1e-12 for a, b in zip(residuals, residuals[1:]))
    # and light only accumulates
    assert all(b >= a - 1e-12 for a, b in zip(floor_means, floor_means[1:]))
    final = solver.result()
    assert final.stats["converged"] and final.stats["cancelled"] is False
    np.testing.assert_allclose(final.face_radiance, full.face_radiance, rtol=1e-2)


def test_step_zero_still_makes_progress():
    s, walls, lamp = ray_rad_room()
    solver = rc.Solver(s, rc.Settings.preset("draft"))
    before = (solver.stage, solver.shots)
    for _ in range(5):
        solver.step(0.0)
    assert (solver.stage, solver.shots) != before


def test_setup_reports_its_stages_and_can_be_cancelled(room):
    """Issue 15: the stages before the first shot report too (a scene of 10^5 faces spends seconds
    there), in order, and a callback returning False there cancels the setup."""
    s, _, _ = room
    seen = []
    rc.Solver(s, rc.Settings.preset("draft"), on_stage=lambda p: seen.append((p.stage, p.shots, p.elapsed)))
    stages = [x[0] for x in seen]
    assert stages[0] == f"reading {s.face_count} faces"
    for start in ("sizing patches", "patches and elements", "ray caster", "planning", "form factors"):
        assert any(x.startswith(start) for x in stages), (start, stages)
    assert [x[2] for x in seen] == sorted(x[2] for x in seen) and all(x[1] == 0 for x in seen)
    with pytest.raises(rc.Cancelled, match="cancelled while reading"):
        rc.Solver(s, rc.Settings.preset("draft"), on_stage=lambda p: False)


def test_lights_stage_runs_in_slices(room, monkeypatch):
    """The direct light from lamps and sky is computed a slice of elements per step, so one step of a
    big scene does not freeze its caller; the sliced solve equals the unsliced one."""
    from radiosity_core import solver as solver_module
    s, walls, full = room
    monkeypatch.setattr(solver_module, "LIGHTS_SLICE", 64)
    sv = rc.Solver(s, rc.Settings.preset("draft"))
    n_alive = len(sv.ff.alive)
    steps = 0
    while sv.stage == "lights":
        sv.step(0.0)
        steps += 1
    assert steps == -(-n_alive // 64)
    while not sv.step(1.0):
        pass
    np.testing.assert_allclose(sv.result().face_radiance, full.face_radiance, rtol=1e-9, atol=1e-12)

"""Catalog item 1: reflectance near 1. A closed unit cube, faces inward, as
* a uniform furnace: every face emits radiance 1 and reflects rho, so every element's radiance is
  exactly 1/(1-rho) (docs/references.md 2.1);
* a white furnace: face i reflects rho_i (from 0.3 to rho) and emits 1-rho_i, so every element's
  radiance is exactly 1, whatever the geometry (it needs only closure).
rho = 0.9, 0.95, 0.99. Every element within 1 % of the exact value, finite and non-negative. Two
paths: 'analytic' (the lone cube is convex: exact factors, no rays) and 'occlusion' (ray casting
forced, the path every furnished room takes).
Cost: shots are recorded against ln(tol)/ln(rho), the sweeps a Jacobi or shooting solve needs
(docs/references.md 2.3), and must stay within patches x ln(tol)/ln(rho) (bounded time). The solver's
acceleration for rho near 1 (Settings.accelerate: extrapolating the geometric tail; 'overshoot' in
earlier versions) must not change the converged answer (within 1 %)."""
import dataclasses
import math

import numpy as np
import pytest

import radiosity_core as rc
from conftest import PRESETS, add_quads, box_quads, params, solve

BOUND = 0.01
RHOS = (0.9, 0.95, 0.99)


def furnace(kind, rho):
    s = rc.Scene()
    if kind == "uniform":
        m = s.add_material(reflectance=(rho,) * 3, emission=(1.0,) * 3)
        mats = [m] * 6
        exact = 1 / (1 - rho)
    else:
        rhos = [rho, 0.3, 0.5 * (rho + 0.3), rho, 0.6, 0.9 * rho]
        mats = [s.add_material(reflectance=(r,) * 3, emission=(1 - r,) * 3) for r in rhos]
        exact = 1.0
    add_quads(s, box_quads((0, 0, 0), (1, 1, 1)), mats)
    return s, exact


PATHS = {"analytic": {}, "occlusion": dict(force={"occlusion"})}
CASES = ([(p, k, rho, "analytic") for p in PRESETS for k in ("uniform", "white") for rho in RHOS]
         + [("high", "white", rho, "analytic") for rho in RHOS]
         + [("draft", k, rho, "occlusion") for k in ("uniform", "white") for rho in RHOS]
         + [("medium", k, rho, "occlusion") for k in ("uniform", "white") for rho in (0.9, 0.99)])
# The occlusion path failed here up to commit bd57f49 (closed cube: error 0.0228/0.0461/0.198 at
# draft rho 0.9/0.95/0.99, 0.0901 at medium 0.99; the emitters' exact rows summed to 0.9975 and were
# reused for reflected shots); fixed by 9fdb3b6, now 0.0028-0.0040.
KNOWN = {}


def errors(r, exact):
    L = r.element_radiance
    assert np.all(np.isfinite(L)) and L.min() >= 0
    return float(np.max(np.abs(L / exact - 1)))


@pytest.mark.parametrize("preset,kind,rho,path", params(CASES, KNOWN))
def test_furnace_converges_to_exact(preset, kind, rho, path, record):
    s, exact = furnace(kind, rho)
    r = solve(s, preset, **PATHS[path])
    err = errors(r, exact)
    st = r.stats
    tol = rc.Settings.preset(preset).tolerance
    sweeps = math.log(tol) / math.log(rho)
    record(f"{kind} furnace rho={rho}: max element |L/exact - 1|", BOUND, err, r, patches=st["patches"],
           sweeps_ln=round(sweeps, 1), shots_per_patch=round(st["shots"] / st["patches"], 1),
           escaped_fraction=float(st["escaped"].sum() / st["emitted"].sum()))
    assert st["shots"] <= st["patches"] * sweeps, "more shots than ln(tol)/ln(rho) sweeps"
    assert err < BOUND, f"max error {err:.4f}, escaped {st['escaped'].sum() / st['emitted'].sum():.3g} of the emission"


ACCEL = next((f.name for f in dataclasses.fields(rc.Settings) if f.name in ("accelerate", "overshoot")), None)
OVERSHOOT = [("draft", "white", 0.95), ("draft", "white", 0.99), ("medium", "white", 0.99), ("medium", "uniform", 0.9)]
OVERSHOOT_KNOWN = {}


@pytest.mark.parametrize("preset,kind,rho", params(OVERSHOOT, OVERSHOOT_KNOWN))
def test_acceleration_does_not_change_converged_answer(preset, kind, rho, record):
    assert ACCEL is not None, "Settings has no acceleration switch"
    # the *converged* answer must not depend on the acceleration: both are solved to a tolerance
    # well below the preset's (at draft's 1e-2 the unaccelerated solve itself is still ~1 % short)
    tol = min(rc.Settings.preset(preset).tolerance, 1e-4)
    s, exact = furnace(kind, rho)
    on = solve(s, preset, **{ACCEL: True}, tolerance=tol)
    s, exact = furnace(kind, rho)
    off = solve(s, preset, **{ACCEL: False}, tolerance=tol)
    d = float(np.max(np.abs(on.element_radiance - off.element_radiance)) / exact)
    err_on, err_off = errors(on, exact), errors(off, exact)
    record(f"{kind} rho={rho}: {ACCEL} on vs off, max |dL|/exact", BOUND, d, on,
           shots_on=on.stats["shots"], shots_off=off.stats["shots"], error_on=err_on, error_off=err_off)
    assert err_on < BOUND
    assert d < BOUND

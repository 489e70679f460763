"""The stopping rule: unsent flux against the light still in the scene (emitted minus escaped).

A skylight room (tests/core/test_sky_windows.py's, two-sided walls) under a uniform sky: about half
of the sky's light falls on the room's outside and goes straight back up. Measured against all the
light that entered, the solve stopped while the inside was still filling: the inside floor's mean
was 15.0 % below the converged answer (tolerance 1e-6) at draft and 1.4 % at medium. Against the
light still in the scene: 7.3 % and 0.66 % (measured 2026-12-18); with draft's tolerance 2e-3 (was
1e-2), 0.93 % at draft, in the same 1.3 s. The bounds sit between."""
import os
import sys

import numpy as np
import pytest

import radiosity_core as rc

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from test_sky_windows import skylight_room  # noqa: E402

BOUND = {"draft": 0.02, "medium": 0.01}


def inside_floor_mean(r, floor):
    d = r._model.disc
    sel = (d.e_side > 0) & np.isin(d.e_face, np.arange(floor.start, floor.stop))
    return float(np.average(r.element_radiance[sel, 0], weights=d.e_area[sel]))


@pytest.mark.parametrize("preset", list(BOUND))
def test_a_sky_lit_inside_is_converged_to_its_preset(preset):
    s, floor = skylight_room()
    r = rc.solve(s, rc.Settings.preset(preset))
    st = r.stats
    kept = st["emitted"].sum() - st["escaped"].sum()
    assert st["escaped"].sum() > 0.3 * st["emitted"].sum()          # the case: much light leaves
    assert st["residual"] == pytest.approx(st["unsent"].sum() / kept, rel=1e-12)
    assert st["residual"] < rc.Settings.preset(preset).tolerance
    converged = inside_floor_mean(rc.solve(s, rc.Settings.preset(preset, tolerance=1e-6)), floor)
    err = abs(inside_floor_mean(r, floor) / converged - 1)
    assert err < BOUND[preset], f"inside floor {err:.3%} from converged"

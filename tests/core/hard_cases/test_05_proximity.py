"""Catalog item 5: proximity. Two unit squares close together: parallel and directly opposed with a
gap of 1 % of their size (C-11), perpendicular sharing an edge (a corner, C-14), and perpendicular
with a 1 % gap at the corner (C-14 configuration algebra). The first square emits (rho 0), the
second reflects (rho 0.5), nothing else: the receiver's radiance gives the solver's form factor
F12 = A2 L2 / (rho2 Le A1), which must be within 2 % of the closed form (docs/references.md 1(a), 1(b)).

Modes: 'analytic' (the solver sees a convex arrangement: no rays), 'exact' (occlusion forced:
receiver-side Lambert factors with shadow rays, the emitters' default), and the shooting rows of
reflected light, forced onto the emitter by direct_pair_budget=0 and element_direct_budget=0:
'hemicube' (with its near-field correction) and 'montecarlo'."""
import math

import numpy as np
import pytest

from conftest import PRESETS_CHEAP, add_quads, ff_parallel, ff_perpendicular, params, rect, solve
import radiosity_core as rc

G = 0.01
BOUND = 0.02
CONFIGS = {
    "parallel_gap_1pc": ff_parallel(1, 1, G),
    "corner_shared_edge": ff_perpendicular(1, 1, 1),
    "corner_gap_1pc": ff_perpendicular(1, 1, 1 + G) - ff_perpendicular(1, 1, G),
}
MODES = {
    "analytic": {},
    "exact": dict(force={"occlusion"}),
    "hemicube": dict(force={"occlusion"}, direct_pair_budget=0, element_direct_budget=0, method="hemicube"),
    "montecarlo": dict(force={"occlusion"}, direct_pair_budget=0, element_direct_budget=0, method="montecarlo"),
}


def plates(config):
    s = rc.Scene()
    Le = 1.0
    lamp = s.add_material(emission=(Le,) * 3)
    grey = s.add_material(reflectance=(0.5,) * 3)
    # emitter: the unit square z=0, facing +z
    e = add_quads(s, {"e": rect((0.5, 0.5, 0), (0.5, 0, 0), (0, 0.5, 0))}, lamp)["e"]
    if config == "parallel_gap_1pc":
        q = rect((0.5, 0.5, G), (0, 0.5, 0), (0.5, 0, 0))          # facing -z
    elif config == "corner_shared_edge":
        q = rect((0, 0.5, 0.5), (0, 0.5, 0), (0, 0, 0.5))          # x = 0, facing +x
    else:
        q = rect((0, 0.5, G + 0.5), (0, 0.5, 0), (0, 0, 0.5))
    rcv = add_quads(s, {"r": q}, grey)["r"]
    return s, e, rcv, Le


def test_closed_forms_match_references():
    """The closed forms of conftest against docs/references.md's table (every test here rests on them)."""
    from conftest import ff_point_rect, ff_point_rect_corner
    assert abs(ff_parallel(1, 1, 1) - 0.1998248957) < 1e-9
    assert abs(ff_parallel(1, 1, 0.1) - 0.8269945224) < 1e-9
    assert abs(ff_perpendicular(1, 1, 1) - 0.2000437761) < 1e-9
    assert abs(ff_perpendicular(1, 0.5, 1) - 0.2923733582) < 1e-9
    assert abs(ff_perpendicular(2, 1, 1) - 0.2406360062) < 1e-9
    assert abs(ff_point_rect_corner(1, 1, 1) - 0.1385316060) < 1e-9
    assert abs(ff_point_rect(0.5, 0.5, 0, 1, 0, 1, 1) - 0.2394564705) < 1e-9


CASES = [(p, c, m) for p in PRESETS_CHEAP for c in CONFIGS for m in MODES
         if p != "high" or (c != "parallel_gap_1pc" and m in ("analytic", "exact", "hemicube"))]   # high: cheap ones
# measured at commit bd57f49: the hemi-cube row is rescaled to the hit fraction seen from the patch
# centre, which carries the centre-point proximity bias (docs/references.md 5.1) at a 1 % gap
# fixed by the far-only closure correction (f the far receivers absorb the near-field correction):
# was +2.13 % (medium) / +2.07 % (high) on the hemi-cube row
KNOWN = {}


@pytest.mark.parametrize("preset,config,mode", params(CASES, KNOWN))
def test_near_surfaces_match_closed_form(preset, config, mode, record):
    s, e, rcv, Le = plates(config)
    r = solve(s, preset, **MODES[mode])
    L2 = r.face_radiance[rcv, 0]
    F = L2 / (0.5 * Le)                           # equal areas
    exact = CONFIGS[config]
    err = abs(F / exact - 1)
    record(f"F12 vs closed form {exact:.6f}", BOUND, err, r, F=F)
    assert np.all(np.isfinite(r.face_radiance)) and r.face_radiance.min() >= 0
    assert err < BOUND, f"F12 {F:.6f} vs {exact:.6f}"

"""Closed unit cube, ceiling emitting exitance 1, uniform rho on all six faces, against the
mesh-converged face averages of docs/references.md 2.3 (exitance B; radiance = B / pi). Not the 6x6
one-patch-per-face numbers, which differ from the continuous solution by up to 5.8 %.

Tolerance 1 %: the draft mesh is 10 x 10 elements per face, and exact meshes of
docs/references.md 2.3 are still 0.06-0.36 % (n = 4) and 0.02-0.09 % (n = 8) from converged; a
row-sum error delta = 1e-3 adds up to rho delta / (1 - rho) = 0.9 % at rho 0.9. Measured on draft
(2026-12-13): default path <= 0.25 %, forced occlusion <= 0.57 % (rho 0.9). The 6x6 answers must be rejected (checked below)."""
import numpy as np
import pytest

import radiosity_core as rc
from radiosity_core.scenes import unit_cube

# rho: (emitter, opposite, side) exitance, extrapolated 16/32/64 (docs/references.md 2.3)
CONVERGED = {0.5: (1.1043620, 0.1712160, 0.1811055), 0.9: (2.4193721, 1.4878854, 1.5231854)}
SIX_BY_SIX = {0.5: (1.0909090981, 0.1817458261, 0.1818362689), 0.9: (2.3728813748, 1.5253105511, 1.5254520185)}
TOL = 0.01


@pytest.mark.parametrize("force", [pytest.param(frozenset(), id="default"),
                                   pytest.param(frozenset({"occlusion"}), id="occlusion")])
@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_cube_face_averages(rho, force):
    s, faces = unit_cube(rho)            # faces: floor, ceiling (emitter), x0, x1, y0, y1
    res = rc.solve(s, rc.Settings.preset("draft", force=force))
    B = np.pi * res.face_radiance[np.asarray(faces)]
    e, o, side = CONVERGED[rho]
    assert B[1] == pytest.approx(np.full(3, e), rel=TOL)
    assert B[0] == pytest.approx(np.full(3, o), rel=TOL)
    for k in range(2, 6):
        assert B[k] == pytest.approx(np.full(3, side), rel=TOL)
    # the four sides are symmetric images of each other (measured spread 2e-4 relative)
    sides = B[2:, 0]
    assert sides.max() - sides.min() < 2e-3 * side
    # exitance balance of the closed cube: (1 - rho) sum A B = emitted exitance x area = 1
    assert (1 - rho) * B[:, 0].sum() == pytest.approx(1.0, rel=TOL)


def test_cube_distinguishes_the_continuous_solution_from_the_6x6_one():
    # at rho 0.5 the opposite face of the 6x6 solution is 6 % above the continuous one: a solver
    # with a refined mesh must land near the continuous value, well away from the 6x6 one
    s, faces = unit_cube(0.5)
    res = rc.solve(s, rc.Settings.preset("draft"))
    Bo = np.pi * res.face_radiance[faces[0], 0]
    assert abs(Bo / CONVERGED[0.5][1] - 1) < 0.5 * abs(SIX_BY_SIX[0.5][1] / CONVERGED[0.5][1] - 1)

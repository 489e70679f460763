"""The furnace identities in a closed room (docs/references.md 2.1), on the default path (a convex room:
analytic factors) and on the hemi-cube path forced with Settings(force={'occlusion'}).

* Uniform rho and emission everywhere: every face (and element) has radiance Le / (1 - rho).
* White furnace: non-uniform rho_i with emission (1 - rho_i) gives radiance 1 on every face. It only
  needs closure (form-factor rows summing to 1).

Tolerance: a row-sum error delta becomes a relative furnace error of rho delta / (1 - rho)
(docs/references.md 2.1). The hemi-cube's delta factors are normalised to sum exactly 1 and rows are rescaled
to closure, so delta should be float32-small; we allow delta = 1e-3 (0.1 % at rho 0.5, 0.9 % at rho 0.9).
Measured on draft (2026-12-13, e4ca427): face errors <= 0.08 % (rho 0.5), <= 0.13 % (rho 0.9), the
same on both paths; elements <= 0.34 % / 0.64 %.
Before formfactors._exact_row closed the emitter rows of enclosed patches, the forced-occlusion path
booked 0.6 % / 3.0 % of the emitted flux as 'escaped' from this closed room and came out -0.31 % /
-2.7 % (rho 0.5 / 0.9): this test caught it."""
import numpy as np
import pytest

import radiosity_core as rc
from closed_form import closed_room

DELTA = 1e-3



def tol(rho):
    return rho * DELTA / (1 - rho) + 1e-4


@pytest.mark.parametrize("force", [
    pytest.param(frozenset(), id="default"),
    pytest.param(frozenset({"occlusion"}), id="occlusion"),
    pytest.param(frozenset({"occlusion", "final_gather"}), id="gather")])
@pytest.mark.parametrize("rho", [0.5, 0.9])
def test_uniform_furnace(rho, force):
    le = 1.0
    s, faces = closed_room([rho] * 6, [le] * 6)
    res = rc.solve(s, rc.Settings.preset("draft", force=force))
    assert res.stats["occlusion"] == ("occlusion" in force)
    assert res.plan.needs["final_gather"] == ("final_gather" in force)
    expect = le / (1 - rho)
    np.testing.assert_allclose(res.face_radiance, expect, rtol=tol(rho))
    # elements too, a little looser: each element's own received factor is not area-averaged
    # (measured <= 0.34 % at rho 0.5 and <= 0.73 % at rho 0.9)
    np.testing.assert_allclose(res.element_radiance, expect, rtol=2 * tol(rho) + 2e-3)
    # and at points, which the final gather evaluates from the elements they see (the hemi-cube's
    # weights sum to 1, so a uniform room gathers its own radiance)
    pts, fc = _points_on_faces(s)
    np.testing.assert_allclose(res.radiance_at(pts, fc), expect, rtol=2 * tol(rho) + 2e-3)


def _points_on_faces(s):
    """Nine points inside every face of the room, each with its face."""
    pts, fc = [], []
    for mesh in s.meshes:
        for i, poly in enumerate(mesh.polygons):
            Q = mesh.vertices[poly]
            for u in (0.2, 0.5, 0.8):
                for v in (0.2, 0.5, 0.8):
                    pts.append((1 - u) * (1 - v) * Q[0] + u * (1 - v) * Q[1] + u * v * Q[2] + (1 - u) * v * Q[3])
                    fc.append(mesh.first_face + i)
    return np.array(pts), np.array(fc)


@pytest.mark.parametrize("force", [pytest.param(frozenset(), id="default"),
                                   pytest.param(frozenset({"occlusion"}), id="occlusion"),
                                   pytest.param(frozenset({"occlusion", "final_gather"}), id="gather")])
def test_white_furnace_with_nonuniform_reflectance(force):
    rhos = [0.1, 0.3, 0.5, 0.7, 0.8, 0.9]
    s, faces = closed_room(rhos, [1 - r for r in rhos])
    res = rc.solve(s, rc.Settings.preset("draft", force=force))
    # measured <= 0.10 % on both paths (0.07 % at e4ca427) (0.47 % on the occlusion path while its emitter rows leaked)
    np.testing.assert_allclose(res.face_radiance, 1.0, rtol=tol(max(rhos)))
    # and not trivially: the faces' emissions differ by 9x, their radiances must not
    assert res.face_radiance[:, 0].max() - res.face_radiance[:, 0].min() < 2 * tol(max(rhos))


def test_furnace_scales_with_emission_not_with_reflectance_pattern():
    # Le/(1-rho) for two different Le: the solution is linear in the emission
    s1, _ = closed_room([0.7] * 6, [1.0] * 6)
    s2, _ = closed_room([0.7] * 6, [3.0] * 6)
    r1 = rc.solve(s1, rc.Settings.preset("draft"))
    r2 = rc.solve(s2, rc.Settings.preset("draft"))
    # not bit-linear: Southwell's argmax breaks ties between equally bright symmetric patches
    # differently once the flux is scaled, which swaps the (0.17 %) errors of mirror-image faces
    # (measured 2026-12-13); so linear within the convergence error only
    np.testing.assert_allclose(r2.face_radiance, 3 * r1.face_radiance, rtol=2 * tol(0.7))
    np.testing.assert_allclose(r1.face_radiance, 1 / 0.3, rtol=tol(0.7))

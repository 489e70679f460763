"""Element-resolved near field (Settings.near_elements, radiosity_core/near_field.py): receivers near
a shooting patch see its elements, each with its own unsent flux, instead of the patch's mean.

Measured (2026-12-18): Cornell box point nRMS against the converged reference (remade with it),
off -> on: draft 2.47 -> 2.15 %, medium 0.914 -> 0.670 % (about 1.5x the time), high 0.438 -> 0.353 %.
Against the reference made without it: 2.40 -> 2.10, 0.828 -> 0.638, 0.368 -> 0.367 %.
The catalog's shelf: hard_cases/test_02_contact.py."""
import numpy as np

import radiosity_core as rc
from radiosity_core import near_field
from radiosity_core.scenes import cornell_box
from radiosity_core.solver import Solver

import cornell_reference
from closed_form import energy_residual


def resolved_rows(settings):
    s, _ = cornell_box()
    sv = Solver(s, settings)
    rows = [(j, sv.ff.row(j)) for j in range(len(sv.model.disc.p_area))]
    return sv, [(j, r) for j, r in rows if r.near is not None]


def test_a_uniform_patch_shoots_as_before_and_every_shot_keeps_closure():
    sv, rows = resolved_rows(rc.Settings.preset("draft"))
    full = [(j, r) for j, r in rows if np.all(sv.ff.area[r.near.src] == sv.model.disc.e_area[r.near.src])]
    assert len(full) > 20
    rng = np.random.default_rng(1)
    for j, r in full:   # patches with nothing buried: their radiosity can be uniform
        q = r.near
        uniform = sv.ff.area[q.src][:, None] / sv.ff.p_area[j] * np.array([[1.0, 2.0, 3.0]])
        near, far = q.correction(uniform)
        assert np.abs(near).max() < 1e-5 * q.F.max() and np.abs(far).max() < 1e-5 * q.F.max()
        # any split among the elements: what the near receivers gain the others lose
        some = rng.random((len(q.src), 1)) < 0.5
        some[rng.integers(len(q.src))] = True
        phi = rng.random((len(q.src), 3)) * some
        near, far = q.correction(phi)
        assert abs(near.sum() + far.sum()) < 1e-6 * phi.sum()
        # and no receiver is sent less than nothing
        base = np.zeros(len(sv.ff.area))
        base[r.ids] = r.F
        assert np.all(base[q.ids][:, None] * phi.sum(0) + near >= -1e-7 * phi.sum())
        assert np.all(base[q.far_ids][:, None] * phi.sum(0) + far >= -1e-7 * phi.sum())


def test_on_by_default_and_switched_off_no_row_resolves():
    assert rc.Settings.preset("draft").near_elements
    _, rows = resolved_rows(rc.Settings.preset("draft", near_elements=False))
    assert rows == []


def test_cornell_medium_point_error_falls_and_sweeps_carry_it():
    z = cornell_reference.load()
    s, _ = cornell_box()
    err = {}
    for on in (False, True):
        sv = Solver(s, rc.Settings.preset("medium", near_elements=on))
        while not sv.step(1.0):
            pass
        r = sv.result()
        assert energy_residual(r.stats) < 1e-12
        assert np.all(r.element_radiance >= 0)
        err[on] = cornell_reference.point_nrms(r.radiance_at(z["points"], z["faces"]), z["point"])
        if on:   # the later bounces went out in sweeps, which resolve the near field too
            assert sv._sweeps and not sv._sweep_near.empty
    assert err[True] < 0.85 * err[False], err


def test_a_patch_of_many_elements_resolves_only_its_nearest_receivers():
    """A row's element-to-element part is bounded (near_field.MAX_PAIRS): with 12 x 12 elements per
    patch a Cornell floor patch has ~7,000 near receivers; 227 x 144 elements are kept (128 KB)."""
    s, _ = cornell_box()
    sv = Solver(s, rc.Settings.preset("draft", elements_per_patch=12))
    d = sv.model.disc
    j = int(np.argmax(d.p_area * (d.p_normal[:, 1] > 0.9)))     # a floor patch (y up)
    q = sv.ff.row(j).near
    assert q is not None and len(q.src) == 144
    assert q.N.size <= near_field.MAX_PAIRS and len(q.ids) == near_field.MAX_PAIRS // 144
    # the ones left to the uniform shot are no nearer than any resolved one
    origin = sv.ff.p_origin[j]
    resolved = np.linalg.norm(sv.model.rep[q.ids] - origin, axis=1)
    left = np.setdiff1d(q.far_ids, q.ids)
    dist_left = np.linalg.norm(sv.model.rep[left] - origin, axis=1)
    assert resolved.max() <= dist_left.min()

"""At the border of a surface (a ceiling meeting a wall, the edge of a light's hole) a corner
continues its element's linear profile instead of taking the element's flat mean, in patches of at
most interpolation.BORDER_MAX_M elements per side (finer elements are too noisy to carry a slope)."""
import numpy as np
import pytest

import radiosity_core as rc
from cornell_reference import load as cornell_reference, point_nrms
from radiosity_core import interpolation
from radiosity_core.scenes import box_inward, cornell_box


def flat_and_extrapolated(r, points, faces, monkeypatch):
    """radiance_at with the border corners flat (BORDER_MAX_M = 0) and as the solver gives them."""
    ours = r.radiance_at(points, faces)
    with monkeypatch.context() as mp:
        mp.setattr(interpolation, "BORDER_MAX_M", 0)
        r._corners = {}
        flat = r.radiance_at(points, faces)
    r._corners = {}
    return flat, ours


def test_cornell_box_border_strip_follows_the_converged_answer(monkeypatch):
    """Patch 1/12 with one element per patch, against the converged reference (the 'reference'
    preset) at the 5647 lightmap texel centres: measured 1.26 % flat, 1.06 % extrapolated."""
    d = cornell_reference()
    scene, _ = cornell_box()
    r = rc.solve(scene, rc.Settings.preset("medium", patch_fraction=1 / 12, elements_per_patch=1))
    flat, ours = flat_and_extrapolated(r, d["points"], d["faces"], monkeypatch)
    e_flat, e_ours = point_nrms(flat, d["point"]), point_nrms(ours, d["point"])
    assert e_ours < 0.9 * e_flat, (e_flat, e_ours)
    assert np.all(np.isfinite(ours)) and ours.min() >= 0


def room():
    s = rc.Scene()
    white = s.add_material(reflectance=(0.6,) * 3)
    lamp = s.add_material(emission=(5.0,) * 3)
    quads = box_inward(0, 4, 0, 4, 0, 3)
    s.add_mesh(np.concatenate(quads), np.arange(24).reshape(6, 4), material=white)
    s.add_mesh(np.array([[1.5, 1.5, 2.999], [1.5, 2.5, 2.999], [2.5, 2.5, 2.999], [2.5, 1.5, 2.999]]),
               np.arange(4).reshape(1, 4), material=lamp)
    return s


@pytest.mark.parametrize("elements_per_patch,changes", [(2, True), (3, False)])
def test_border_extrapolation_only_in_coarse_patches(elements_per_patch, changes, monkeypatch):
    """Floor points 1 cm from the walls: with 2 x 2 elements the border corners carry the slope
    (the values differ from the flat ones), with 3 x 3 they are the flat means, exactly."""
    r = rc.solve(room(), rc.Settings.preset("draft", elements_per_patch=elements_per_patch))
    t = np.linspace(0.2, 3.8, 10)
    pts = np.concatenate([np.stack([np.full_like(t, 0.01), t, np.zeros_like(t)], 1),
                          np.stack([t, np.full_like(t, 3.99), np.zeros_like(t)], 1)])
    floor = 0   # box_inward's first quad is the floor
    flat, ours = flat_and_extrapolated(r, pts, np.full(len(pts), floor), monkeypatch)
    if changes:
        assert np.max(np.abs(ours / flat - 1)) > 1e-3
    else:
        np.testing.assert_array_equal(ours, flat)


def test_corners_where_grids_meet_are_not_borders():
    """A box on the floor cuts the floor along its sides' planes, and the pieces get grids of their
    own: where a finer grid meets a coarser one (0.375 against 0.4 m here) the corners are not on the
    floor's border and keep their flat means; only the box's outline (its contact line) and the
    walls are borders."""
    s = room()
    white = s.add_material(reflectance=(0.6,) * 3)
    box = box_inward(2.5, 3.3, 1.5, 2.3, 0, 1.0)
    s.add_mesh(np.concatenate([q[::-1] for q in box[1:]]), np.arange(20).reshape(5, 4), material=white)
    r = rc.solve(s, rc.Settings.preset("draft"))
    m = r._model
    d = m.disc
    cv = interpolation.CornerValues(d, r.element_area, r._indirect)
    nc = np.where(d.e_nv == 4, 4, 3)
    ce, ck = np.nonzero(np.arange(4)[None, :] < nc[:, None])
    nxt, prv = np.where(ck + 1 < nc[ce], ck + 1, 0), np.where(ck > 0, ck - 1, nc[ce] - 1)
    opened = cv._angle_sum(d, ce, ck, nxt, prv) < 2 * np.pi - 1e-3
    border = cv._on_border(ce, ck, prv, opened, interpolation._Edges(d, ce, ck, nxt))
    P = d.e_verts[ce, ck] / m.scale + m.centre
    floor = (np.abs(d.e_normal[ce, 2] - 1) < 1e-9) & (np.abs(P[:, 2]) < 1e-9)
    inside = floor & border & np.all((P[:, :2] > 1e-6) & (P[:, :2] < 4 - 1e-6), axis=1)
    x, y = P[inside, 0], P[inside, 1]
    on_outline = (((np.abs(x - 2.5) < 1e-6) | (np.abs(x - 3.3) < 1e-6)) & (y > 1.5 - 1e-6) & (y < 2.3 + 1e-6)) \
        | (((np.abs(y - 1.5) < 1e-6) | (np.abs(y - 2.3) < 1e-6)) & (x > 2.5 - 1e-6) & (x < 3.3 + 1e-6))
    assert on_outline.all(), np.unique(np.round(P[inside][~on_outline, :2], 3), axis=0)
    # the cut lines run on across the floor: there are corners on them away from the box
    on_cuts = floor & ~border & ((np.abs(P[:, 0] - 2.5) < 1e-6) & ((P[:, 1] < 1.4) | (P[:, 1] > 2.4)))
    assert on_cuts.any()

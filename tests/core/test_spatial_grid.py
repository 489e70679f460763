"""The uniform grids of radiosity_core.grid against brute force: the near receivers' radius query,
overlapping boxes (contact candidates) and points on contact segments."""
import numpy as np

from radiosity_core.grid import PointGrid, overlapping_boxes, points_on_segments


def test_points_on_segments_are_exactly_the_brute_force_pairs():
    rng = np.random.default_rng(3)
    a = rng.uniform(0, 1, (300, 3))
    b = a + rng.normal(0, 0.05, (300, 3)) * rng.choice([0.1, 1, 10], (300, 1))
    # points on the segments (ends included, shared copies), near them and anywhere
    t = rng.uniform(0, 1, 2000)
    s = rng.integers(0, 300, 2000)
    on = a[s] + t[:, None] * (b[s] - a[s])
    off = on + rng.normal(0, 1, on.shape) * 1e-5
    pts = np.concatenate([on, on[:500], a[:50], b[:50], off, rng.uniform(0, 1, (3000, 3))])
    tol = 1e-7
    ab = b - a
    u = np.clip(np.einsum("pli,li->pl", pts[:, None, :] - a[None], ab) / np.einsum("li,li->l", ab, ab), 0, 1)
    dist = np.linalg.norm(pts[:, None, :] - (a[None] + u[..., None] * ab[None]), axis=2)
    want_p, want_s = np.nonzero(dist <= tol)
    got_s, got_p = points_on_segments(pts, a, b, tol)
    assert len(want_p) >= 2600
    assert sorted(zip(got_s.tolist(), got_p.tolist())) == sorted(zip(want_s.tolist(), want_p.tolist()))
    assert np.all(np.diff(got_s) >= 0)


def test_no_segments_or_no_points_find_nothing():
    s, p = points_on_segments(np.zeros((0, 3)), np.zeros((2, 3)), np.ones((2, 3)), 1e-7)
    assert s.size == p.size == 0
    s, p = points_on_segments(np.ones((4, 3)), np.zeros((0, 3)), np.zeros((0, 3)), 1e-7)
    assert s.size == p.size == 0


def test_radius_query_and_overlapping_boxes_match_brute_force():
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 1, (4000, 3))
    g = PointGrid(pts, 0.05)
    for c, r in ((np.array([0.5, 0.5, 0.5]), 0.1), (np.array([0.0, 1.0, 0.2]), 0.3), (np.array([0.5, 0.5, 0.5]), 2.0)):
        want = np.flatnonzero(np.linalg.norm(pts - c, axis=1) < r)
        assert np.array_equal(np.sort(g.within(c, r)), want)
    lo = rng.uniform(0, 1, (500, 3))
    hi = lo + rng.uniform(0, 0.08, (500, 3))
    r, c = overlapping_boxes(lo, hi)
    ov = np.all((lo[:, None] <= hi[None]) & (hi[:, None] >= lo[None]), axis=2)
    np.fill_diagonal(ov, False)
    assert sorted(zip(r.tolist(), c.tolist())) == sorted(zip(*[x.tolist() for x in np.nonzero(ov)]))

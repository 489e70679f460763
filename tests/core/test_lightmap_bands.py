"""The lightmap's steps over a whole image run in bands of rows (a 4096 x 4096 page is 16 M texels:
one call over all of it takes seconds, benchmarks/lightmap_steps.py), each band bounded and the
result the same as one call over the whole image; files are written in bands too, and appear only
once whole."""
import os

import numpy as np
import pytest

from radiosity_core import imageio, lightmap
from radiosity_core.stages import run


def _page(H, W, seed):
    rng = np.random.default_rng(seed)
    covered = rng.random((H, W)) < 0.5
    chart = np.where(covered, rng.integers(0, 5, (H, W)), np.where(rng.random((H, W)) < 0.2, rng.integers(0, 5, (H, W)), -1))
    owner = np.where(covered, rng.integers(0, 50, (H, W)), -1)
    vis = np.where(covered, (rng.random((H, W)) < 0.8).astype(float), 0.0)
    img = np.where(covered[..., None], rng.random((H, W, 3)), 0.0)
    img[0, 0, 1] = np.nan
    return covered, chart, owner, vis, img


def _bands_of(steps):
    """Run a band generator to its end: (the (r0, r1) it yielded, its value)."""
    bands = []
    while True:
        try:
            bands.append(next(steps))
        except StopIteration as stop:
            return bands, stop.value


@pytest.mark.parametrize("seed", range(4))
def test_banded_steps_give_what_one_call_over_the_image_gives(seed):
    H, W = 23 + seed, 17 + 3 * seed
    covered, chart, owner, vis, img = _page(H, W, seed)
    for rows in (1, 2, 5):
        a = [img.copy(), covered.copy(), chart.copy()]
        b = [img.copy(), covered.copy(), chart.copy()]
        run(lightmap._iter_dilate(*a, passes=4, rows=H))
        run(lightmap._iter_dilate(*b, passes=4, rows=rows))
        assert all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))
        assert b[1].sum() > covered.sum()                  # the rings did fill something
        a, b = img.copy(), img.copy()
        run(lightmap._iter_pull_push(a, covered, rows=H))
        run(lightmap._iter_pull_push(b, covered, rows=rows))
        assert np.array_equal(a, b, equal_nan=True)
        assert np.array_equal(run(lightmap._iter_flags(covered, vis, img, 0.1, rows=H)),
                              run(lightmap._iter_flags(covered, vis, img, 0.1, rows=rows)))
        whole = np.unique(np.concatenate(run(lightmap._iter_ring(covered, owner, rows=H))), axis=0)
        banded = np.unique(np.concatenate(run(lightmap._iter_ring(covered, owner, rows=rows))), axis=0)
        assert np.array_equal(whole, banded)
        out = run(lightmap._iter_finite(img, rows=rows))
        assert out.dtype == np.float32 and np.isfinite(out).all() and out[0, 0, 1] == 0.0
        assert np.array_equal(out, np.nan_to_num(np.maximum(img, 0.0), nan=0.0).astype(np.float32))


def test_pull_push_fills_every_texel_smoothly_from_the_filled_ones():
    covered, _chart, _owner, _vis, img = _page(32, 32, 7)
    img[0, 0, 1] = 0.5
    out = img.copy()
    run(lightmap._iter_pull_push(out, covered, rows=3))
    assert np.array_equal(out[covered], img[covered])     # the filled texels stay
    assert np.all(out[~covered] > 0) and out.max() <= img.max()


def test_each_band_of_a_4096_wide_page_is_bounded():
    """The work between two yields is at most BAND_TEXELS texels: at 4096 texels a row, 16 rows."""
    H, W = 40, 4096
    covered, chart, owner, vis, img = _page(H, W, 1)
    most = max(1, lightmap.BAND_TEXELS // W)
    assert most * W <= lightmap.BAND_TEXELS and most == 16
    runs = {
        "flags": lightmap._iter_flags(covered, vis, img, 0.1),
        "ring": lightmap._iter_ring(covered, owner),
        "dilate": lightmap._iter_dilate(img.copy(), covered.copy(), chart.copy(), passes=2),
        "finite": lightmap._iter_finite(img),
    }
    for name, steps in runs.items():
        bands, _ = _bands_of(steps)
        assert bands and all(0 < r1 - r0 <= most for r0, r1 in bands), name
        assert sorted({r for band in bands for r in range(*band)}) == list(range(H)), name
    bands, _ = _bands_of(lightmap._iter_pull_push(img.copy(), covered))
    widths = {w for _r0, _r1, w in bands}
    assert {4096, 2048, 1024, 1} <= widths                 # every level of the pyramid, in bands
    assert all(0 < (r1 - r0) * w <= lightmap.BAND_TEXELS for r0, r1, w in bands)


def test_an_exr_written_in_bands_reads_back_as_written_whole(tmp_path):
    _c, _ch, _o, _v, img = _page(37, 4096 // 64, 2)
    img = np.nan_to_num(img).astype(np.float32)
    whole, banded = tmp_path / "whole.exr", tmp_path / "banded.exr"
    imageio.write_exr(whole, img, half=False)
    bands, kind = _bands_of(imageio.iter_write_exr(banded, img, half=False, rows=4))
    assert kind == "float" and len(bands) >= 2 * (37 // 4)          # checked, then written, in bands
    a, _ = imageio.read_image(whole)
    b, _ = imageio.read_image(banded)
    assert np.array_equal(a, b) and np.array_equal(b[..., :3], img)
    png = tmp_path / "page.png"
    bands, _ = _bands_of(imageio.iter_write_rgbm_png(png, img, 8.0, rows=5))
    assert len(bands) == 8
    rgbm, _ = imageio.read_image(png)                                  # floats of the 8-bit values
    assert np.array_equal(np.round(rgbm * 255).astype(np.uint8), imageio.rgbm_encode(img, 8.0))


def test_an_exr_closed_half_way_leaves_the_folder_as_it_was(tmp_path):
    img = np.ones((40, 64, 3), np.float32)
    path = tmp_path / "page.exr"
    path.write_bytes(b"an earlier bake's file")
    steps = imageio.iter_write_exr(path, img * 2, rows=4)
    for _ in range(10 + 3):            # the check's 10 bands, then 3 of the writing
        next(steps)
    assert (tmp_path / "page.partial.exr").exists()
    steps.close()                       # Esc
    assert sorted(os.listdir(tmp_path)) == ["page.exr"] and path.read_bytes() == b"an earlier bake's file"
    run(imageio.iter_write_exr(path, img * 2, rows=4))
    assert sorted(os.listdir(tmp_path)) == ["page.exr"]
    assert np.array_equal(imageio.read_image(path)[0][..., :3], img * 2)


@pytest.mark.parametrize("seed", range(6))
def test_covered_texels_found_in_bounded_steps_are_rasterizes_first_pairs(seed, monkeypatch):
    """The texels each covered once, with the first triangle that covers it, as np.unique of
    rasterize's pairs gives, found a chunk of box texels at a time (a triangle larger than a
    chunk in several) and listed a band at a time."""
    from types import SimpleNamespace
    import warnings
    rng = np.random.default_rng(seed)
    T = int(rng.integers(2, 40))
    uw = SimpleNamespace(size=(int(rng.integers(8, 90)), int(rng.integers(8, 90))), uv=rng.random((3 * T, 2)),
                         triangles=np.arange(3 * T).reshape(T, 3))
    skip = rng.random(T) < 0.2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # the skipped triangles' corners are at infinity
        texel, tri, bary = lightmap.rasterize(uw, chunk=1 << 40, skip=skip)
        assert all(np.array_equal(a, b) for a, b in zip((texel, tri, bary), lightmap.rasterize(uw, chunk=7, skip=skip)))
        want, first = np.unique(texel, return_index=True)
        monkeypatch.setattr(lightmap, "BAND_TEXELS", 50)
        steps = lightmap._iter_texels(uw, skip=skip, chunk=64)
        n, got = 0, None
        while got is None:
            try:
                next(steps)
                n += 1
            except StopIteration as stop:
                got = stop.value
    assert np.array_equal(got[0], want) and np.array_equal(got[1], tri[first]) and np.array_equal(got[2], bary[first])
    boxes = int(np.ceil(len(texel) / 64))
    assert n >= boxes          # at least one step per chunk of 64 box texels

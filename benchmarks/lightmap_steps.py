"""The lightmap phase's steps over a whole image, at 4096 x 4096: each step's time in one call (one
band of all the rows, as the phase ran before) against its longest band (the phase as it runs now,
yielding between bands of at most lightmap.BAND_TEXELS / imageio.BAND_TEXELS texels, so the modal
Bake redraws and sees Esc between two).

    .venv/bin/python benchmarks/lightmap_steps.py [--size 4096] [--repeat 1]

The page is synthetic: square charts covering about half of it, each texel's value random, the
charts' ids and owners as the texel evaluation leaves them (the steps' cost depends on the image's
size, not on the solution). Prints a table: step, seconds in one call, bands, longest band, total
over the bands."""
import argparse
import os
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from radiosity_core import imageio, lightmap  # noqa: E402


def page(size, chart_px=96, gap=8, seed=1):
    """(covered, filled, chart, owner, img (H,W,3) float64, vis): square charts of chart_px texels
    with gap texels between them; a few texels of each chart buried (vis 0)."""
    rng = np.random.default_rng(seed)
    H = W = size
    covered = np.zeros((H, W), bool)
    chart = np.full((H, W), -1, np.int64)
    step = chart_px + gap
    k = 0
    for y in range(gap, H - chart_px, step):
        for x in range(gap, W - chart_px, step):
            covered[y:y + chart_px, x:x + chart_px] = True
            chart[y:y + chart_px, x:x + chart_px] = k
            k += 1
    owner = np.where(covered, 2 * chart, -1)
    img = np.where(covered[..., None], rng.random((H, W, 3)), 0.0)
    vis = covered.astype(np.float64)
    vis[::37, ::41] = 0.0
    return covered, covered & (vis > 0), chart, owner, img, vis


def page_unwrap(size, chart_px=96, gap=8):
    """The same page's charts as an unwrap rasterize() reads: two UV triangles per chart."""
    from types import SimpleNamespace
    uv, tris = [], []
    step = chart_px + gap
    for y in range(gap, size - chart_px, step):
        for x in range(gap, size - chart_px, step):
            k = len(uv)
            uv += [(x, y), (x + chart_px, y), (x + chart_px, y + chart_px), (x, y + chart_px)]
            tris += [(k, k + 1, k + 2), (k, k + 2, k + 3)]
    return SimpleNamespace(size=(size, size), uv=np.array(uv, float) / size, triangles=np.array(tris))


def one_call_texels(uw):
    """The covered texels as the phase found them before: every pair at once, then np.unique."""
    texel, tri, bary = lightmap.rasterize(uw, chunk=1 << 40)
    texel, first = np.unique(texel, return_index=True)
    yield None
    return texel, tri[first], bary[first]


def timed(make, rows):
    """Run the generator make(rows) to its end: (total s, bands, longest band s)."""
    steps = make(rows)
    t_all = time.perf_counter()
    longest, n, t = 0.0, 0, time.perf_counter()
    while True:
        try:
            next(steps)
        except StopIteration:
            break
        now = time.perf_counter()
        longest, n, t = max(longest, now - t), n + 1, now
    longest = max(longest, time.perf_counter() - t)
    return time.perf_counter() - t_all, n, longest


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each; the fastest is shown")
    args = ap.parse_args()
    S = args.size
    covered, filled, chart, owner, img, vis = page(S)
    folder = tempfile.mkdtemp(prefix="lightmap_steps_")
    final = img.astype(np.float32)

    def dilate(rows):
        return lightmap._iter_dilate(img.copy(), filled.copy(), chart.copy(), passes=5, rows=rows)

    uw = page_unwrap(S)
    steps = [
        ("texels (rasterise)", lambda rows: one_call_texels(uw) if rows else lightmap._iter_texels(uw)),
        ("supersampling flags", lambda rows: lightmap._iter_flags(covered, vis, img, 0.1, rows)),
        ("ring candidates", lambda rows: lightmap._iter_ring(covered, owner, rows)),
        ("dilation (5 rings)", dilate),
        ("pull-push", lambda rows: lightmap._iter_pull_push(img.copy(), filled.copy(), rows)),
        ("clamp to float32", lambda rows: lightmap._iter_finite(img, rows)),
        ("write EXR (half)", lambda rows: imageio.iter_write_exr(os.path.join(folder, "page.exr"), final,
                                                                 rows=rows)),
        ("write RGBM PNG", lambda rows: imageio.iter_write_rgbm_png(os.path.join(folder, "page.png"), final,
                                                                    rows=rows)),
    ]
    print(f"{S} x {S} page ({covered.mean():.0%} covered), lightmap.BAND_TEXELS {lightmap.BAND_TEXELS:,}, "
          f"imageio.BAND_TEXELS {imageio.BAND_TEXELS:,}")
    head = f"{'step':<22} {'one call s':>10} {'bands':>6} {'longest band s':>14} {'bands total s':>13}"
    print(head)
    print("-" * len(head))
    for name, make in steps:
        whole = min(timed(make, S)[0] for _ in range(args.repeat))
        runs = [timed(make, None) for _ in range(args.repeat)]
        total, n, longest = min(runs, key=lambda r: r[2])
        print(f"{name:<22} {whole:10.3f} {n:6d} {longest:14.3f} {total:13.3f}")


if __name__ == "__main__":
    main()

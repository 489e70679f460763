"""The converged Cornell box the benchmarks measure against (benchmarks/references/cornell_reference.npz:
the 'reference' preset at the 5647 lightmap texel centres) and their point error, for tests."""
import os

import numpy as np

PATH = os.path.join(os.path.dirname(__file__), "..", "..", "benchmarks", "references", "cornell_reference.npz")


def load():
    """npz with 'points', 'faces' and the converged radiance 'point' (N,3)."""
    return np.load(PATH)


def point_nrms(values, ref_point):
    """The study's metric (benchmarks/tables.point_nrms): RMS(ours - ref) / mean(ref) of the RGB sum
    over the points the reference sees (points buried under the blocks, 0 there, left out)."""
    p, g = np.asarray(values).sum(1), np.asarray(ref_point).sum(1)
    seen = g > 0
    return float(np.sqrt(np.mean((p[seen] - g[seen]) ** 2)) / g[seen].mean())

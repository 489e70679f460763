"""Writing the benchmarks' result tables, and the point error they share."""
import csv

import numpy as np


def write_csv(path, rows, cols):
    """rows (dicts) as CSV with the columns `cols`: floats to 6 significant digits, missing keys empty."""
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, cols, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.6g}" if isinstance(r.get(k), float) else r.get(k, "")) for k in cols})


def point_nrms(values, ref):
    """Point nRMS: RMS(ours - ref) / mean(ref) of the RGB sum over the points the reference sees
    (points buried under furniture, 0 in the reference, are left out)."""
    p, g = np.asarray(values).sum(1), np.asarray(ref).sum(1)
    seen = g > 0
    return float(np.sqrt(np.mean((p[seen] - g[seen]) ** 2)) / g[seen].mean())

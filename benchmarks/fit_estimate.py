"""Fit radiosity_core/estimate.py's error and time models to the accuracy/time study (issue 7).

    .venv/bin/python benchmarks/fit_estimate.py     # reads benchmarks/results/accuracy_vs_time.csv (~1 min)

Error (Cornell point nRMS against the reference), hemicube rows without refinement; independent
sources added in quadrature, each with the power of its setting that its physics suggests:

    err^2 = (a h)^2 + (b p / R)^2 + (c tol)^2 + d / n_direct

  h = patch_fraction / elements_per_patch  the element size (piecewise-linear reconstruction)
  p / R                                    a hemi-cube pixel's share of the patch: aliasing of the shot,
                                           averaged over more patches when they are smaller
  tol                                      the unsent flux left when the solve stops
  n_direct = direct_shadow_samples         penumbra noise of the direct light

Time (solve seconds), from counts the solver knows before it starts:

    t = P (t_patch + t_pixel R^2 [occluded]) + t_direct E L n_direct [occluded] + t_pair E P [convex]
        + refinement (estimate.refinement_seconds: measured constants, subtracted before the fit)

  P patches, E elements, L emitting patches, R hemi-cube resolution; [occluded] only when the plan
  casts rays, [convex] only when it does not (a convex room gets exact factors for every element and
  patch, and no rays). Contact refinement's gather (K children, each from every patch) has its own
  constants measured on two scenes (estimate.py): every study row with contact refinement has one
  scene's counts, where a fit cannot tell its two terms apart.

Both are least squares on relative residuals with non-negative coefficients. Writes
benchmarks/results/estimate_fit.md; the coefficients printed go into radiosity_core/estimate.py."""
import csv
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)

import radiosity_core as rc  # noqa: E402
from radiosity_core import estimate  # noqa: E402

STUDY = os.path.join(HERE, "results", "accuracy_vs_time.csv")
OUT = os.path.join(HERE, "results", "estimate_fit.md")


def nnls(A, b, iters=200_000):
    """Non-negative least squares by projected gradient (a handful of unknowns; no scipy here)."""
    scale = np.abs(A).max(axis=0)
    scale[scale == 0] = 1
    A = A / scale
    x = np.zeros(A.shape[1])
    step = 1 / np.linalg.norm(A, 2) ** 2
    for _ in range(iters):
        x = np.maximum(0.0, x - step * (A.T @ (A @ x - b)))
    return x / scale


def settings_of(row):
    if row.get("settings"):
        return rc.Settings(**json.loads(row["settings"]))
    return rc.Settings.preset(row["preset"], **json.loads(row["overrides"] or "{}"))


def counts(scene_name, settings):
    """(patches, elements, emitting patches, occluded, contact children) as the solver sees them
    before it starts."""
    from accuracy_vs_time import build
    from radiosity_core.refine import contact_children
    scene, _ = build(scene_name)
    s = rc.Solver(scene, settings)
    d = s.model.disc
    K = contact_children(d, s.area, settings.contact_refine) if s.plan.needs["refinement"] else 0
    return len(d.p_area), len(d.e_area), len(s.emitter_patches), bool(s.occlusion), K


def main():
    rows = [r for r in csv.DictReader(open(STUDY)) if r["solver"] == "radiosity"]
    use = [(r, settings_of(r)) for r in rows]
    use = [(r, s) for r, s in use if s.method == "hemicube" and not s.refine]
    # error
    er = [(r, s) for r, s in use if r["scene"] == "cornell"]
    X = np.array([estimate.error_terms(s) for _, s in er])
    y = np.array([float(r["pt_nrms"]) for r, _ in er])
    c = nnls(X / y[:, None] ** 2, np.ones_like(y))
    pe = np.sqrt(X @ c)
    # time
    T, t, t_refine = [], [], []
    # 'ff' (a black room: only the emitter's patches ever shoot) is left out of the time fit: the model
    # assumes every patch shoots, as in any room that reflects
    use = [(r, s) for r, s in use if r["scene"] != "ff"]
    for r, s in use:
        P, E, L, occ, K = counts(r["scene"], s)
        T.append(estimate.time_terms(P, E, L, occ, s))
        t_refine.append(estimate.refinement_seconds(P, s, K))
        t.append(float(r["solve_s"]) - t_refine[-1])
    T, t, t_refine = np.array(T), np.array(t), np.array(t_refine)
    k = nnls(T / t[:, None], np.ones_like(t))
    # compared as solve times: the refinement part added back on both sides
    t, pt = t + t_refine, T @ k + t_refine
    fe, ft = np.maximum(pe / y, y / pe), np.maximum(pt / t, t / pt)
    L = ["# Fit of radiosity_core/estimate.py to the accuracy/time study", "",
         "`benchmarks/fit_estimate.py` on `benchmarks/results/accuracy_vs_time.csv` (its hemicube rows without "
         "refinement). Models: see the script's docstring.", "",
         f"Error: sqrt of the coefficients (a, b, c, sqrt d) = {', '.join(f'{v:.4g}' for v in np.sqrt(c))}; "
         f"{len(y)} rows, worst factor {fe.max():.2f}, RMS of log(pred / measured) {np.sqrt(np.mean(np.log(pe / y) ** 2)):.3f}.",
         "", f"Time: (t_patch, t_pixel, t_direct, t_pair) = {', '.join(f'{v:.4g}' for v in k)} s; {len(t)} rows, "
         f"worst factor {ft.max():.2f}, RMS of log(pred / measured) {np.sqrt(np.mean(np.log(pt / t) ** 2)):.3f}.", "",
         "| scene | settings | measured nRMS | predicted | measured solve s | predicted |", "|---|---|---|---|---|---|"]
    ei = {id(r): (yy, p) for (r, _), yy, p in zip(er, y, pe)}
    for (r, _), tt, p in zip(use, t, pt):
        yy, q = ei.get(id(r), (None, None))
        L.append(f"| {r['scene']} | {r['label']} | {'' if yy is None else f'{yy:.2%}'} | "
                 f"{'' if q is None else f'{q:.2%}'} | {tt:.2f} | {p:.2f} |")
    with open(OUT, "w") as fh:
        fh.write("\n".join(L) + "\n")
    print("\n".join(L))
    print(f"\nERROR_COEFFICIENTS = ({', '.join(f'{v:.4g}' for v in c)})")
    print(f"TIME_COEFFICIENTS = ({', '.join(f'{v:.4g}' for v in k)})")


if __name__ == "__main__":
    main()

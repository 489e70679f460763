"""Does adaptive refinement pay off (issue 6)? Uniform element sizes against refinement settings, on the
Cornell box and the furnished interior, each measured against a converged solution, in one command.

    .venv/bin/python benchmarks/refinement.py                        # the study (~25 min on 2 cores)
    .venv/bin/python benchmarks/refinement.py --scenes cornell       # one scene
    .venv/bin/python benchmarks/refinement.py --rebuild-references   # remake the interior reference (5-15 min)
    .venv/bin/python benchmarks/refinement.py --scenes interior --tolerance 2e-5 --keep benchmarks/results/refinement.csv
                                 # the interior sweep at another stopping tolerance, the Cornell rows kept
    .venv/bin/python benchmarks/refinement.py --rebuild-references --ref-tolerance 1e-5 --scenes interior
                                 # the reference converged tighter than REF_SETTINGS' 1e-4
    .venv/bin/python benchmarks/refinement.py --tolerance-study 2e-4,2e-5,5e-6
                                 # how much the stopping tolerance moves one uniform interior solve

Scenes and their converged answers (benchmarks/references/README.md):
  cornell   radiosity_core.scenes.cornell_box(), against cornell_reference.npz (the 'reference' preset) at
            its 5647 lightmap texel centres, exactly as benchmarks/accuracy_vs_time.py measures it.
  cornell_elements  the same box and reference, every run with direct_pair_budget=0: the direct light is
            received by elements and interpolated between them (as in scenes over the direct-light
            budget, and in classic radiosity), not re-evaluated at every point, so its shadows and the
            dark lines at the blocks' feet are the elements' to draw: the case refinement was made for.
  interior  blend_scenes/interior.blend extracted by the add-on (addon.extract through the bpy module: sky
            through the window, a ceiling area light, a point lamp, table and couch), against
            interior_reference.npz, a converged fine uniform solve (REF_SETTINGS), at points on a regular
            lattice over every non-emitting face (front side, inset from the face's edges).

Sweep: at each scene's preset (SWEEP_PRESET: Cornell 'medium', interior 'high'), uniform meshes (patch
fraction x elements per patch) against refinement from one element per patch at thresholds 0.05-0.01.

Error: point nRMS = RMS(ours - ref) / mean(ref) of the RGB sum over the points the reference sees (points
buried under furniture are left out), as accuracy_vs_time.py's pt_nrms. Time: solve + evaluation at the
points, each configuration in its own process.

For each error level (5 %, 2 %, 1 %) and approach (uniform / refined) the table gives the elements and the
seconds the approach needs: along its front (the lowest error reached at or below each element count,
resp. time), interpolated between the two sweep points that bracket the level on a log-log scale;
'not reached' when no point of the sweep gets there.

Tolerance: the stopping tolerance is relative to all flux entering the scene; in the sky-lit interior most
of it lands on the room's outside and escapes, so the inside converges more slowly than the tolerance
suggests. `--tolerance T` sets the tolerance of every interior sweep run (default: the preset's, 2e-4 at
'high'); `--ref-tolerance T` that of a rebuilt interior reference (default REF_SETTINGS' 1e-4). Both are
recorded: the reference's in its meta, the sweep's and the reference's in the results' header and the
csv's `tolerance` column.

Writes benchmarks/results/refinement.{md,csv} (--tolerance-study: benchmarks/results/refinement_tolerance.md)."""
import argparse
import csv
import json
import os
import pickle
import subprocess
import sys
import tempfile
import time

import numpy as np

from tables import point_nrms as nrms, write_csv

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
REF_DIR = os.path.join(HERE, "references")
RES_DIR = os.path.join(HERE, "results")
CORNELL_REF = os.path.join(REF_DIR, "cornell_reference.npz")
INTERIOR_REF = os.path.join(REF_DIR, "interior_reference.npz")
INTERIOR_BLEND = os.path.join(ROOT, "blend_scenes", "interior.blend")
LEVELS = (0.05, 0.02, 0.01)
SPACING = 0.08        # m between interior sample points
INSET = 0.02          # m: points keep this far from their face's edges (as the Cornell set skips border texels)
# the interior's converged answer: finer than anything swept, hemi-cube 96, converged to 1e-4
REF_SETTINGS = dict(preset="high", patch_fraction=1 / 12, elements_per_patch=4, tolerance=1e-4,
                    hemicube_resolution=96, direct_shadow_samples=144)

sys.path.insert(0, ROOT)


# --------------------------------------------------------------------------------------------------
# scenes
def extract_interior(out_file):
    """(bpy) the add-on's extraction of interior.blend, pickled: the core Scene it hands to the solver."""
    import bpy
    import addon
    from addon import extract
    addon.register()
    bpy.ops.wm.open_mainfile(filepath=INTERIOR_BLEND, use_scripts=False)
    ext = extract.extract(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    with open(out_file, "wb") as fh:
        pickle.dump(ext.scene, fh)


def interior_scene(cache):
    if not os.path.exists(cache):
        subprocess.run([sys.executable, __file__, "--extract", cache], check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with open(cache, "rb") as fh:
        return pickle.load(fh)


def face_points(scene, spacing=SPACING, inset=INSET):
    """A regular lattice of points on every non-emitting face (in its plane, `inset` inside its edges):
    (points (N,3), faces (N,))."""
    emits = np.array([np.any(m.emission > 0) for m in scene.materials])
    pts, fids = [], []
    for mesh in scene.meshes:
        for k, poly in enumerate(mesh.polygons):
            if emits[mesh.material[k]]:
                continue
            V = mesh.vertices[poly]
            n = np.cross(V[1] - V[0], V[2] - V[0])
            for i in range(2, len(V) - 1):      # Newell-safe: the largest corner cross product
                c = np.cross(V[i] - V[0], V[i + 1] - V[0])
                n = n if np.linalg.norm(n) >= np.linalg.norm(c) else c
            n /= np.linalg.norm(n)
            u = (V[1] - V[0]) / np.linalg.norm(V[1] - V[0])
            v = np.cross(n, u)
            q = np.stack([(V - V[0]) @ u, (V - V[0]) @ v], 1)
            lo, hi = q.min(0), q.max(0)
            gu = np.arange(lo[0] + spacing / 2, hi[0], spacing)
            gv = np.arange(lo[1] + spacing / 2, hi[1], spacing)
            if not gu.size or not gv.size:
                continue
            G = np.stack(np.meshgrid(gu, gv, indexing="ij"), -1).reshape(-1, 2)
            keep = _inside(G, q, inset)
            if keep.any():
                pts.append(V[0] + G[keep, :1] * u + G[keep, 1:] * v)
                fids.append(np.full(int(keep.sum()), mesh.first_face + k))
    return np.concatenate(pts), np.concatenate(fids)


def _inside(G, q, inset):
    """Points G (N,2) inside polygon q (K,2) (even-odd) and at least `inset` from every edge."""
    inside = np.zeros(len(G), bool)
    dist = np.full(len(G), np.inf)
    for a, b in zip(q, np.roll(q, -1, axis=0)):
        crosses = (a[1] > G[:, 1]) != (b[1] > G[:, 1])
        x = a[0] + (G[:, 1] - a[1]) * (b[0] - a[0]) / np.where(b[1] != a[1], b[1] - a[1], 1e-300)
        inside ^= crosses & (G[:, 0] < x)
        e = b - a
        t = np.clip(((G - a) @ e) / max(e @ e, 1e-300), 0, 1)
        dist = np.minimum(dist, np.linalg.norm(G - (a + t[:, None] * e), axis=1))
    return inside & (dist >= inset)


def build(name, tmp):
    """(scene, points, faces, reference radiance (N,3) or None)."""
    from radiosity_core.scenes import cornell_box
    if name in ("cornell", "cornell_elements"):
        d = np.load(CORNELL_REF)
        return cornell_box()[0], d["points"], d["faces"], d["point"]
    if name == "interior":
        scene = interior_scene(os.path.join(tmp, "interior.pkl"))
        pts, fids = face_points(scene)
        ref = None
        if os.path.exists(INTERIOR_REF):
            d = np.load(INTERIOR_REF)
            if d["points"].shape != pts.shape or not np.allclose(d["points"], pts, atol=1e-9):
                raise SystemExit("interior point set differs from the reference's: run with --rebuild-references")
            ref = d["point"]
        return scene, pts, fids, ref
    raise SystemExit(f"unknown scene {name}")


# --------------------------------------------------------------------------------------------------
# one configuration, in its own process
def worker(spec, tmp, out_file):
    import radiosity_core as rc
    scene, pts, fids, _ = build(spec["scene"], tmp)
    kw = dict(spec["settings"])
    settings = rc.Settings.preset(kw.pop("preset", "medium"), **kw)
    t0 = time.perf_counter()
    r = rc.solve(scene, settings)
    t_solve = time.perf_counter() - t0
    t1 = time.perf_counter()
    values = r.radiance_at(pts, fids)
    t_eval = time.perf_counter() - t1
    st = r.stats
    e, a, x, u = (np.asarray(st[k], float) for k in ("emitted", "absorbed", "escaped", "unsent"))
    np.save(out_file, values)
    return dict(patches=st["patches"], elements=st["elements"], refined=int(st["refined_patches"]),
                tolerance=float(settings.tolerance),
                solve_s=t_solve, eval_s=t_eval, seconds=t_solve + t_eval, residual=float(st["residual"]),
                refine_s=float(st["stage_seconds"].get("refinement", 0.0)),
                balance=float(np.max(np.abs(e - a - x - u) / e)))


def spawn(spec, tmp, timeout):
    out = os.path.join(tmp, "values.npy")
    p = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec), "--tmp", tmp, "--out", out],
                       capture_output=True, text=True, timeout=timeout)
    if p.returncode:
        raise RuntimeError(p.stderr[-2000:])
    return json.loads(p.stdout.strip().splitlines()[-1]), np.load(out)


def rebuild_interior_reference(tmp, timeout, tolerance=None):
    settings = dict(REF_SETTINGS) if tolerance is None else dict(REF_SETTINGS, tolerance=tolerance)
    spec = dict(scene="interior", settings=settings)
    print(f"interior reference: {settings} ...", flush=True)
    row, values = spawn(spec, tmp, timeout)
    pts, fids = face_points(interior_scene(os.path.join(tmp, "interior.pkl")))
    os.makedirs(REF_DIR, exist_ok=True)
    np.savez_compressed(INTERIOR_REF, points=pts, faces=fids, point=values,
                        meta=json.dumps(dict(row, settings=settings, spacing=SPACING, inset=INSET,
                                             made=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()))))
    print(f"interior reference: {row['seconds']:.0f} s, {row['patches']} patches, {row['elements']} elements, "
          f"residual {row['residual']:.1e}, tolerance {settings['tolerance']:g}, {len(pts)} points", flush=True)


def reference_tolerance():
    """The stopping tolerance the interior reference was solved at (its meta), or None."""
    if not os.path.exists(INTERIOR_REF):
        return None
    meta = json.loads(str(np.load(INTERIOR_REF)["meta"]))
    return float(meta["settings"]["tolerance"])


def tolerance_study(tolerances, pf, epp, tmp, timeout):
    """One uniform interior configuration at preset 'high' solved at each tolerance: point nRMS between
    every pair, on the face_points lattice (points the tightest solve sees). Writes refinement_tolerance.md."""
    runs = []
    for tol in tolerances:
        spec = dict(scene="interior", settings=dict(preset="high", patch_fraction=1 / pf,
                                                     elements_per_patch=epp, tolerance=tol))
        row, values = spawn(spec, tmp, timeout)
        runs.append((tol, row, values))
        print(f"  tolerance {tol:g}: {row['elements']:,} el {row['seconds']:.1f} s residual {row['residual']:.1e}",
              flush=True)
    tight = runs[int(np.argmin([t for t, _, _ in runs]))][2]
    L = ["# Interior: how much the stopping tolerance moves a solve", "",
         f"`benchmarks/refinement.py --tolerance-study {','.join(f'{t:g}' for t in tolerances)}`, "
         f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: the interior (blend_scenes/interior.blend) "
         f"at preset 'high', uniform patch_fraction 1/{pf}, {epp} x {epp} elements per patch, each tolerance "
         f"in its own process; point nRMS (RGB sum, RMS of the difference / mean of the second) between the "
         f"solves at the {len(tight)} face_points of the study. 'mean ratio': the solve's mean "
         f"over the tightest one's.", "",
         "| tolerance | residual | seconds | elements | nRMS vs tightest | mean ratio vs tightest |",
         "|---|---|---|---|---|---|"]
    for tol, row, v in runs:
        seen = np.asarray(tight).sum(1) > 0
        ratio = np.asarray(v).sum(1)[seen].mean() / np.asarray(tight).sum(1)[seen].mean()
        L.append(f"| {tol:g} | {row['residual']:.1e} | {row['seconds']:.1f} | {row['elements']:,} "
                 f"| {nrms(v, tight):.3%} | {ratio:.5f} |")
    L += ["", "Pairwise point nRMS (row against column as reference):", "",
          "| | " + " | ".join(f"{t:g}" for t, _, _ in runs) + " |", "|---|" + "---|" * len(runs)]
    for ta, _, va in runs:
        L.append(f"| {ta:g} | " + " | ".join(f"{nrms(va, vb):.3%}" for _, _, vb in runs) + " |")
    os.makedirs(RES_DIR, exist_ok=True)
    with open(os.path.join(RES_DIR, "refinement_tolerance.md"), "w") as fh:
        fh.write("\n".join(L) + "\n")
    print("\n".join(L))



# --------------------------------------------------------------------------------------------------
# the sweep: uniform element sizes against refinement thresholds, at each scene's preset. The interior
# runs at 'high' (the reference's hemi-cube and shadow rays): at 'medium' those alone leave 1.4 % on the
# reference's own mesh (pf 1/12, 4 x 4 elements), so no mesh could show the 1 % level there.
SWEEP_PRESET = {"cornell": "medium", "cornell_elements": "medium", "interior": "high"}
SCENE_SETTINGS = {"cornell_elements": dict(direct_pair_budget=0)}   # added to every run of the scene


def sweep(scene):
    C = []
    uni = lambda pf, e: C.append(("uniform", f"patch_fraction=1/{pf} elements_per_patch={e}",
                                  dict(patch_fraction=1 / pf, elements_per_patch=e)))
    ref = lambda pf, e, t: C.append(("refined", f"patch_fraction=1/{pf} elements_per_patch={e} refine={t:g}",
                                     dict(patch_fraction=1 / pf, elements_per_patch=e, refine=t)))
    ref1 = lambda pf, e, t: C.append(("refined", f"patch_fraction=1/{pf} elements_per_patch={e} refine={t:g} "
                                      "refine_levels=1",
                                      dict(patch_fraction=1 / pf, elements_per_patch=e, refine=t, refine_levels=1)))
    if scene == "cornell_elements":
        for pf in (8, 12):
            for e in (1, 2, 3, 4):
                uni(pf, e)
        uni(16, 2)
        for pf, e, t in ((8, 1, 0.05), (8, 1, 0.02), (8, 1, 0.01), (12, 1, 0.05), (12, 1, 0.02), (8, 2, 0.02),
                         (8, 2, 0.01)):
            ref(pf, e, t)
        for pf, e, t in ((12, 1, 0.02), (8, 2, 0.02)):
            ref1(pf, e, t)
    elif scene == "cornell":
        for pf in (5, 8, 12):
            for e in (1, 2, 3):
                uni(pf, e)
        uni(16, 1)                      # the refined sweep's finest patches, unrefined
        uni(16, 2)
        for pf, e, t in ((5, 1, 0.05), (5, 1, 0.02), (8, 1, 0.05), (8, 1, 0.02), (8, 1, 0.01), (12, 1, 0.05),
                         (12, 1, 0.02), (12, 1, 0.01), (16, 1, 0.05), (8, 2, 0.02)):
            ref(pf, e, t)
        for pf, e, t in ((12, 1, 0.02), (12, 1, 0.01), (16, 1, 0.02), (8, 2, 0.02)):
            ref1(pf, e, t)
    else:
        for pf in (4, 6, 8, 12):
            for e in (1, 2):
                uni(pf, e)
        uni(8, 3)
        for pf, e, t in ((4, 1, 0.05), (4, 1, 0.02), (6, 1, 0.05), (6, 1, 0.02), (8, 1, 0.05), (8, 1, 0.02),
                         (12, 1, 0.05)):
            ref(pf, e, t)
        for pf, e, t in ((8, 1, 0.02), (12, 1, 0.02)):
            ref1(pf, e, t)
    return C


def needed(rows, key, level):
    """(value, note) of `key` the approach needs for `level` along its front (lowest error so far at
    or below each value), interpolated log-log between the two bracketing points."""
    pts = sorted((r[key], r["error"]) for r in rows)
    front, best = [], np.inf
    for x, e in pts:
        if e < best:
            front.append((x, e))
            best = e
    for i, (x, e) in enumerate(front):
        if e <= level:
            if i == 0:
                return x, "<="                          # already the cheapest point of the sweep
            (x0, e0) = front[i - 1]
            f = (np.log(level) - np.log(e0)) / (np.log(e) - np.log(e0))
            return float(np.exp(np.log(x0) + f * (np.log(x) - np.log(x0)))), ""
    return None, f"not reached (best {front[-1][1]:.2%})" if front else "no runs"


def write_outputs(rows, elapsed, scenes, sweep_tolerance=None, note=""):
    os.makedirs(RES_DIR, exist_ok=True)
    cols = ["scene", "approach", "label", "patches", "elements", "refined", "solve_s", "refine_s", "eval_s",
            "seconds", "residual", "balance", "error", "tolerance"]
    write_csv(os.path.join(RES_DIR, "refinement.csv"), rows, cols)
    L = ["# Adaptive refinement against uniform meshes", "",
         f"`benchmarks/refinement.py`, {time.strftime('%Y-%m-%d', time.gmtime())}, {elapsed / 60:.1f} min on this "
         "machine (2 shared cores: seconds scatter, elements do not). Error: point nRMS against the converged "
         "reference (benchmarks/references/README.md, interior_reference.md); every run at the scene's preset "
         f"({', '.join(f'{k}: {v}' for k, v in SWEEP_PRESET.items() if k in scenes)}) with the patch size, "
         "elements per patch and refinement threshold shown (2 passes unless refine_levels=1). "
         + (f"Stopping tolerance: interior sweep {sweep_tolerance:g} (--tolerance)" if sweep_tolerance else
            "Stopping tolerance: each run its preset's")
         + (f", interior reference {reference_tolerance():g} (its meta). "
            if "interior" in scenes and reference_tolerance() else ". ")
         + (note + " " if note else "")
         + "Elements / seconds needed: interpolated log-log "
         "along each approach's front between the sweep points that bracket the level ('<=' : the cheapest "
         "run already reaches it).", "",
         "| scene | error | uniform elements | refined elements | uniform / refined | uniform s | refined s |",
         "|---|---|---|---|---|---|---|"]
    fmt = lambda v, note, f: (note or "") if v is None else f"{note}{f(v)}"
    for sc in scenes:
        rs = [r for r in rows if r["scene"] == sc]
        for lev in LEVELS:
            cell = {}
            for ap in ("uniform", "refined"):
                sub = [r for r in rs if r["approach"] == ap]
                cell[ap] = (needed(sub, "elements", lev), needed(sub, "seconds", lev))
            (ue, un), (us, usn) = cell["uniform"]
            (re_, rn), (rs_, rsn) = cell["refined"]
            ratio = f"{ue / re_:.1f}x" if ue and re_ else ""
            L.append(f"| {sc} | {lev:.0%} | {fmt(ue, un, lambda v: f'{v:,.0f}')} | {fmt(re_, rn, lambda v: f'{v:,.0f}')} "
                     f"| {ratio} | {fmt(us, usn, lambda v: f'{v:.1f}')} | {fmt(rs_, rsn, lambda v: f'{v:.1f}')} |")
    L += ["", "## Every run", "",
          "| scene | approach | settings | tolerance | patches | elements | refined patches | solve s "
          "| of it refinement s | eval s | point nRMS | balance |", "|" + "---|" * 12]
    for r in sorted(rows, key=lambda r: (r["scene"], r["approach"], r["elements"])):
        tol = f"{r['tolerance']:g}" if r.get("tolerance") else ""
        L.append(f"| {r['scene']} | {r['approach']} | {r['label']} | {tol} | {r['patches']} | {r['elements']:,} "
                 f"| {r['refined']} | {r['solve_s']:.1f} | {r['refine_s']:.1f} | {r['eval_s']:.1f} "
                 f"| {r['error']:.2%} | {r['balance']:.0e} |")
    with open(os.path.join(RES_DIR, "refinement.md"), "w") as fh:
        fh.write("\n".join(L) + "\n")
    print("\n".join(L))

def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="cornell,interior")
    ap.add_argument("--rebuild-references", action="store_true", help="remake the interior reference")
    ap.add_argument("--timeout", type=float, default=1800, help="seconds per configuration")
    ap.add_argument("--keep", help="a previous refinement.csv: its rows of the scenes not run now go into the tables")
    ap.add_argument("--tolerance", type=float, help="stopping tolerance of every interior sweep run "
                    "(default: the preset's)")
    ap.add_argument("--ref-tolerance", type=float, help="stopping tolerance of a rebuilt interior reference "
                    f"(default: REF_SETTINGS' {REF_SETTINGS['tolerance']:g})")
    ap.add_argument("--tolerance-study", help="comma-separated tolerances: solve one uniform interior "
                    "configuration (--study-config) at each, report the point nRMS between them, and stop")
    ap.add_argument("--study-config", default="8,2", help="patch fraction denominator, elements per patch "
                    "of --tolerance-study (default 8,2: patch_fraction 1/8, 2 x 2 elements)")
    ap.add_argument("--note", default="", help="text added to the results' header")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--extract", help=argparse.SUPPRESS)
    ap.add_argument("--tmp", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.extract:
        extract_interior(a.extract)
        return
    if a.worker:
        print(json.dumps(worker(json.loads(a.worker), a.tmp, a.out)))
        return
    for name in ("tolerance", "ref_tolerance"):
        v = getattr(a, name)
        if v is not None and not 0 < v < 1:
            raise SystemExit(f"--{name.replace('_', '-')} {v:g} must lie in (0, 1)")
    with tempfile.TemporaryDirectory() as tmp:
        if a.tolerance_study:
            pf, epp = (int(x) for x in a.study_config.split(","))
            tolerance_study([float(t) for t in a.tolerance_study.split(",")], pf, epp, tmp, a.timeout)
            return
        scenes = a.scenes.split(",")
        if "interior" in scenes and (a.rebuild_references or not os.path.exists(INTERIOR_REF)):
            rebuild_interior_reference(tmp, a.timeout * 2, a.ref_tolerance)
        elif a.ref_tolerance is not None:
            raise SystemExit("--ref-tolerance only applies with --rebuild-references (and the interior scene)")
        t0 = time.perf_counter()
        rows = []
        for sc in scenes:
            _, _, _, ref = build(sc, tmp)
            for approach, label, ov in sweep(sc):
                try:
                    st = dict(ov, preset=SWEEP_PRESET[sc], **SCENE_SETTINGS.get(sc, {}))
                    if sc == "interior" and a.tolerance is not None:
                        st["tolerance"] = a.tolerance
                    row, values = spawn(dict(scene=sc, settings=st), tmp, a.timeout)
                except Exception as e:  # noqa: BLE001 - one failed configuration must not lose the study
                    print(f"  {sc:9s} {label}: FAILED {str(e).strip().splitlines()[-1:]}", flush=True)
                    continue
                row.update(scene=sc, approach=approach, label=label, error=nrms(values, ref))
                rows.append(row)
                print(f"  {sc:9s} {approach:8s} {label:52s} {row['elements']:7,d} el {row['seconds']:7.1f} s "
                      f"nRMS {row['error']:.2%}", flush=True)
        if a.keep:
            kept = _read_rows(a.keep, exclude=scenes)
            rows = kept + rows
            scenes = list(dict.fromkeys([r["scene"] for r in kept])) + scenes
        write_outputs(rows, time.perf_counter() - t0, scenes,
                      a.tolerance if "interior" in scenes else None, a.note)


def _read_rows(path, exclude):
    ints = ("patches", "elements", "refined")
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["scene"] in exclude:
                continue
            out.append({k: (int(v) if k in ints else v if k in ("scene", "approach", "label")
                            else None if v in ("", None) else float(v))
                        for k, v in r.items()})
    return out


if __name__ == "__main__":
    main()

"""Real scenes at scale (issue 15): a ladder of scenes, each solved per preset in its own process, with
its sizes, seconds per stage, peak memory, shots, rays, point error against a Radiance reference, and
Cycles at the same points at equal error, measured side by side in the same run.

    .venv/bin/python benchmarks/scale.py                     # the ladder below, draft and medium
    .venv/bin/python benchmarks/scale.py --quick             # subsets of 1k and 4k triangles, draft, 120 s each
    .venv/bin/python benchmarks/scale.py --rungs subset-1000,real --presets draft --max-seconds 900
    .venv/bin/python benchmarks/scale.py --bake-cli          # also `radiosity-bake` on the real scene's .blend
    .venv/bin/python benchmarks/scale.py --bake-cli-lightmap # and its lightmaps at --texel-density 4

Rungs (benchmarks/scale_scenes.py): subset-N, the N triangles of the real scene nearest its centre
(1k, 4k, 16k, 64k: growth); real, pybullet_data's samurai_monastry.obj (124,789 triangles, sun + sky);
real-4x and real-16x, the same tessellated once and twice (every triangle split at its edge midpoints);
building, the generated furnished building (about 1M triangles, area and point lights).

Per rung and preset: Solver(scene, Settings.preset(p)) is built and stepped until it is done or
--max-seconds have passed since the Solver was started (checked between steps of about a second; the
row is then flagged 'limit' and scored as it stands); a hard limit of 2 x --max-seconds + 60 s ends a
process whose single step runs on (its row says so, with no result). Columns: triangles, patches and
elements (stats), seconds to build the Solver, every key of stats['stage_seconds'] (whatever the core
names its stages), seconds of Result.radiance_at at the reference points, total seconds, peak RSS
(VmHWM of the rung's own process, the import baseline included), shots, rays, point nRMS against the
reference (benchmarks/tables.point_nrms: RMS(ours - ref) / mean(ref) of the RGB sum), and Cycles'
samples and seconds at that nRMS (benchmarks/scale_cycles.py: Cycles' diffuse bake at the same points,
at --cycles-samples, run for each scene once in the same run, interpolated log-log; 'extrapolated'
past the largest count as nRMS ~ samples^-1/2). Cycles there bakes only the reference points; its
seconds for every vertex of the scene (what a vertex-colour bake at that quality costs) are estimated
from them (scale.per_vertex: the fixed sync/BVH part plus the per-sample part scaled by vertices/points).

References: benchmarks/references/scale_<scene>.npz (benchmarks/scale_reference.py); the tessellated
rungs use the real scene's (the same surfaces: each point is mapped to the child face that holds it).
A rung without a reference gets no error column (make it with scale_reference.py).

Writes benchmarks/results/scale.md (or --out) and prints it."""
import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)

LADDER = "subset-1000,subset-4000,subset-16000,subset-64000,real,real-4x,real-16x,building"
QUICK = "subset-1000,subset-4000"


def vm_hwm_mb():
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def rung_scene(rung):
    """(scene, reference name, tessellation level)."""
    import scale_scenes as ss
    from scale_reference import scene_by_name
    if rung.startswith("real-"):
        k = {"4x": 1, "16x": 2, "64x": 3}[rung.split("-")[1]]
        return ss.tessellate(ss.real_scene(), k), "real", k
    return scene_by_name(rung), rung, 0


class HardLimit(Exception):
    pass


def _alarm(signum, frame):
    raise HardLimit()


def run_one(rung, preset, max_seconds):
    import radiosity_core as rc
    import scale_scenes as ss
    from tables import point_nrms
    row = dict(rung=rung, preset=preset)
    t = time.perf_counter()
    scene, ref_name, k = rung_scene(rung)
    row["scene_seconds"] = time.perf_counter() - t
    row["triangles"] = sum(len(m.polygons) for m in scene.meshes)
    row["vertices"] = sum(len(m.vertices) for m in scene.meshes)
    ref_path = os.path.join(HERE, "references", f"scale_{ref_name}.npz")
    ref = np.load(ref_path) if os.path.exists(ref_path) else None
    if ref is not None:
        faces, pts = ref["faces"], ref["points"]
        if k:
            base = ss.face_triangles(rung_scene(ref_name)[0]) if ref_name != "real" else ss.face_triangles(ss.real_scene())
            faces = ss.child_faces(base, pts, faces, k)
    row["baseline_mb"] = vm_hwm_mb()
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, 2 * max_seconds + 60)
    solver = None
    t0 = time.perf_counter()
    try:
        solver = rc.Solver(scene, rc.Settings.preset(preset))
        row["build_seconds"] = time.perf_counter() - t0
        done = False
        while not done and time.perf_counter() - t0 < max_seconds:
            done = solver.step(1.0)
        row["limit"] = not done
        row["solve_seconds"] = time.perf_counter() - t0
        r = solver.result()
        st = r.stats
        for key in ("patches", "elements", "shots", "rays", "residual", "converged", "sweeps", "refined_patches",
                    "direct_light", "ray_seconds"):
            v = st.get(key)
            row[key] = v.item() if hasattr(v, "item") else v
        row["stage_seconds"] = {key: float(v) for key, v in st.get("stage_seconds", {}).items()}
        row["warnings"] = list(st.get("warnings", []))
        if ref is not None:
            t1 = time.perf_counter()
            vals = r.radiance_at(pts, faces)
            row["eval_seconds"] = time.perf_counter() - t1
            ok = ref["clear"] if "clear" in ref.files else np.ones(len(pts), bool)
            row["points"] = int(ok.sum())
            row["nrms"] = point_nrms(vals[ok], ref["point"][ok])
            row["mean_ratio"] = float(vals[ok].sum() / ref["point"][ok].sum())
            row["reference_noise"] = json.loads(str(ref["meta"])).get("noise_nrms")
    except HardLimit:
        row["hard_limit"] = True
        row["limit"] = True
        row["solve_seconds"] = time.perf_counter() - t0
        if solver is not None:
            d = solver.model.disc
            row.update(patches=len(d.p_area), elements=len(d.e_area), shots=solver.shots,
                       rays=solver.model.caster.rays, stage_seconds=dict(solver.stage_seconds),
                       stage=solver.stage)
        else:
            row["stage"] = "building the Solver"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
    row["total_seconds"] = time.perf_counter() - t0
    row["peak_mb"] = vm_hwm_mb()
    return row


def spawn(args, timeout):
    try:
        out = subprocess.run([sys.executable] + args, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None, "timed out"
    if out.returncode:
        return None, out.stderr.strip().splitlines()[-1] if out.stderr.strip() else f"exit {out.returncode}"
    return json.loads(out.stdout.strip().splitlines()[-1]), None


def cycles_for(scene_name, samples, timeout, tessellate=0):
    args = [os.path.join(HERE, "scale_cycles.py"), "--scene", scene_name, "--samples", samples,
            "--tessellate", str(tessellate), "--json", f"/tmp/scale_cycles_{os.getpid()}_{scene_name}.json"]
    try:
        out = subprocess.run([sys.executable] + args, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    if out.returncode:
        print(f"cycles {scene_name}: {out.stderr.strip()[-500:]}", flush=True)
        return None
    with open(args[-1]) as fh:
        data = json.load(fh)
    os.remove(args[-1])
    return data


def bake_cli(max_seconds, quality="draft", target="vertex", extra=()):
    """`radiosity-bake scene.blend --quality Q --target T [extra]` on the real scene, end to end."""
    import tempfile
    tmp = tempfile.mkdtemp(prefix="scale_cli_")
    blend = os.path.join(tmp, "monastery.blend")
    code = f"import sys; sys.path.insert(0, {HERE!r}); import scale_scenes as ss; ss.write_blend(ss.real_scene(), {blend!r})"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    exe = os.path.join(os.path.dirname(sys.executable), "radiosity-bake")
    args = ["--quality", quality, "--target", target, *extra]
    base = dict(quality=quality, target=target, args=" ".join(args))
    t0 = time.perf_counter()
    try:
        out = subprocess.run(["/usr/bin/time", "-f", "MAXRSS %M", exe, blend, *args,
                              "--output", os.path.join(tmp, "out")], capture_output=True, text=True,
                             timeout=max_seconds)
        dt = time.perf_counter() - t0
        rss = [l for l in out.stderr.splitlines() if l.startswith("MAXRSS")]
        lines = out.stdout.strip().splitlines()
        took = [l for l in lines if l.startswith("Time:")]
        return dict(base, seconds=dt, exit=out.returncode, peak_mb=int(rss[-1].split()[1]) / 1024 if rss else None,
                    tail=(lines or [""])[-1][:200], estimate=(took[-1][:200] if took else ""),
                    stderr=out.stderr.strip().splitlines()[-1][:300] if out.returncode and out.stderr.strip() else "")
    except subprocess.TimeoutExpired:
        return dict(base, seconds=time.perf_counter() - t0, exit="timeout", peak_mb=None, tail="", estimate="")
    except FileNotFoundError:
        return dict(base, seconds=0.0, exit="no /usr/bin/time or radiosity-bake", peak_mb=None, tail="", estimate="")


def fmt(v, spec=".1f"):
    if v is None:
        return "-"
    if isinstance(v, float) and not np.isfinite(v):
        return "-"
    return format(v, spec)


def per_vertex(cyc, samples, vertices):
    """Cycles' seconds to bake every vertex of the scene at `samples`, estimated from its bakes at the
    points: seconds = a + b x samples fitted over the ladder (a: sync and BVH build, b: sampling the
    points), the sampling part scaled by vertices / points (a vertex-colour bake samples each vertex)."""
    n = np.array([r["samples"] for r in cyc["rows"]], float)
    t = np.array([r["seconds"] for r in cyc["rows"]])
    b, a = np.polyfit(n, t, 1)
    return max(a, 0.0) + max(b, 0.0) * samples * vertices / cyc["points"]


def table(rows, cycles, args):
    from scale_cycles import equal_error
    stages = list(dict.fromkeys(k for r in rows for k in (r.get("stage_seconds") or {})))
    head = (["rung", "preset", "triangles", "patches", "elements", "Solver() s"] + [f"{s} s" for s in stages]
            + ["radiance_at s", "total s", "peak MB", "shots", "rays", "point nRMS", "ours/ref mean",
               "Cycles samples at equal nRMS", "Cycles s at equal nRMS (the 300 points)",
               "Cycles s at equal nRMS (every vertex, est.)"])
    L = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        flag = ""
        if r.get("hard_limit"):
            flag = f" (cut: {r.get('stage')}, no result)"
        elif r.get("limit"):
            flag = " (limit)"
        elif r.get("error"):
            flag = f" (failed: {r['error']})"
        st = r.get("stage_seconds") or {}
        cyc = cycles.get(r["rung"])
        eq = equal_error(cyc["rows"], r["nrms"]) if cyc and r.get("nrms") is not None else None
        cells = [r["rung"] + flag, r["preset"], f"{r.get('triangles', 0):,}", fmt(r.get("patches"), ","),
                 fmt(r.get("elements"), ","), fmt(r.get("build_seconds"))]
        cells += [fmt(st.get(s)) for s in stages]
        cells += [fmt(r.get("eval_seconds"), ".2f"), fmt(r.get("total_seconds")), fmt(r.get("peak_mb"), ".0f"),
                  fmt(r.get("shots"), ","), fmt(r.get("rays"), ","),
                  f"{r['nrms']:.2%}" if r.get("nrms") is not None else "-",
                  fmt(r.get("mean_ratio"), ".4f"),
                  (f"{eq['note']} {eq['samples']:.0f}".strip() if eq else "-"),
                  (f"{eq['note']} {eq['seconds']:.3g}".strip() if eq else "-"),
                  (f"{per_vertex(cyc, eq['samples'], r.get('vertices')):.3g}" if eq and r.get("vertices") else "-")]
        L.append("| " + " | ".join(cells) + " |")
    return L


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rungs", default=None, help=f"comma-separated (default {LADDER})")
    ap.add_argument("--presets", default=None, help="default draft,medium (--quick: draft)")
    ap.add_argument("--max-seconds", type=float, default=None, help="per solve (default 900; --quick 120)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--cycles-samples", default=None, help="default 1,4,16,64,256,1024,4096 (--quick 4,16,64)")
    ap.add_argument("--no-cycles", action="store_true")
    ap.add_argument("--bake-cli", action="store_true", help="also time radiosity-bake --quality draft --target vertex "
                    "on the real scene's .blend")
    ap.add_argument("--bake-cli-lightmap", action="store_true", help="also time radiosity-bake --quality draft "
                    "--target lightmap --texel-density 4 on the real scene's .blend")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "scale.md"))
    ap.add_argument("--one", nargs=3, metavar=("RUNG", "PRESET", "SECONDS"))
    a = ap.parse_args()
    if a.one:
        print(json.dumps(run_one(a.one[0], a.one[1], float(a.one[2]))))
        return
    rungs = (a.rungs or (QUICK if a.quick else LADDER)).split(",")
    presets = (a.presets or ("draft" if a.quick else "draft,medium")).split(",")
    max_s = a.max_seconds or (120.0 if a.quick else 900.0)
    samples = a.cycles_samples or ("4,16,64" if a.quick else "1,4,16,64,256,1024,4096")
    t_start = time.perf_counter()
    rows, cycles = [], {}
    for rung in rungs:
        # Cycles first (seconds), then the solves: the report is rewritten after each, so a run that is
        # stopped keeps what it measured
        name = "real" if rung.startswith("real-") else rung
        if not a.no_cycles and os.path.exists(os.path.join(HERE, "references", f"scale_{name}.npz")):
            cycles[rung] = cycles_for(name, samples, timeout=3600, tessellate={"real-4x": 1, "real-16x": 2}.get(rung, 0))
            print(f"cycles {rung}: {json.dumps(cycles[rung])}", flush=True)
        for p in presets:
            row, err = spawn([__file__, "--one", rung, p, str(max_s)], timeout=2 * max_s + 900)
            if row is None:
                row = dict(rung=rung, preset=p, error=err)
            rows.append(row)
            print(json.dumps({k: v for k, v in row.items() if k != "warnings"}), flush=True)
            report(a, rows, cycles, None, rungs, presets, max_s, t_start)
    cli = []
    if a.bake_cli:
        cli.append(bake_cli(2 * max_s + 300))
    if a.bake_cli_lightmap:
        cli.append(bake_cli(2 * max_s + 300, target="lightmap", extra=("--texel-density", "4")))
    report(a, rows, cycles, cli, rungs, presets, max_s, t_start, final=True)


def report(a, rows, cycles, cli, rungs, presets, max_s, t_start, final=False):
    commit = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = subprocess.run(["git", "-C", ROOT, "status", "--porcelain", "radiosity_core"], capture_output=True,
                           text=True).stdout.strip()
    md = ["# Real scenes at scale (issue 15)" + (" (--quick)" if a.quick else ""), "",
          f"`benchmarks/scale.py{' --quick' if a.quick else ''} --rungs {','.join(rungs)} --presets {','.join(presets)} "
          f"--max-seconds {max_s:g}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit {commit}"
          + (" with uncommitted changes in radiosity_core/" if dirty else "")
          + f", {(time.perf_counter() - t_start) / 60:.0f} min in all{'' if final else ' so far (still running)'} on a shared 2-core machine. One process per row "
          "(peak RSS is the row's own, its import baseline included). '(limit)': stopped at --max-seconds "
          "and scored as it stood; '(cut ...)': a single step ran past the hard limit, no result. Point nRMS "
          "against the rung's Radiance reference (benchmarks/references/scale_reference.md); Cycles at equal nRMS: "
          "its diffuse bake at the same points (benchmarks/scale_cycles.py, one thread), interpolated between its sample "
          "counts ('<= N': already below our error at its fewest samples); its seconds for every vertex are an estimate "
          "(scale.per_vertex).",
          ""]
    md += table(rows, cycles, a)
    if cycles:
        md += ["", "Cycles at the reference points (bake seconds include its scene sync and BVH build):", "",
               "| scene | triangles | samples | seconds | point nRMS | Cycles/ref mean |", "|---|---|---|---|---|---|"]
        for rung, c in cycles.items():
            if not c:
                md.append(f"| {rung} | - | failed | | | |")
                continue
            for r in c["rows"]:
                md.append(f"| {rung} | {c['triangles']:,} | {r['samples']} | {r['seconds']:.3g} | {r['nrms']:.2%} | "
                          f"{r['mean_ratio']:.4f} |")
    refs = {}
    for r in rows:
        if r.get("reference_noise") is not None:
            refs[r["rung"]] = r["reference_noise"]
    if refs:
        md += ["", "Radiance's own noise on the reference points (nRMS of its standard error): "
               + ", ".join(f"{k} {v:.2%}" for k, v in refs.items()) + "."]
    for c in cli or []:
        md += ["", f"`radiosity-bake monastery.blend {c['args']}` (the real scene written by scale_scenes.write_blend), "
               f"end to end: {c['seconds']:.1f} s, exit {c['exit']}, peak {fmt(c['peak_mb'], '.0f')} MB. "
               f"Its report: `{c['estimate']}`. Last line: `{c['tail']}`" + (f" stderr: `{c['stderr']}`" if c.get('stderr') else "")]
    warn = {}
    for r in rows:
        for w in r.get("warnings", []) or []:
            warn.setdefault(w[:160], []).append(f"{r['rung']}/{r['preset']}")
    if warn:
        md += ["", "Solver warnings:", ""] + [f"- {w} ({', '.join(v)})" for w, v in warn.items()]
    text = "\n".join(md) + "\n"
    os.makedirs(os.path.dirname(a.out), exist_ok=True)
    with open(a.out, "w") as fh:
        fh.write(text)
    if final:
        print(text)


if __name__ == "__main__":
    main()

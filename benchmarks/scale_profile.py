"""Where the solver's time goes as the real scene grows (issue 15): the subsets of the monastery
(benchmarks/scale_scenes.py: the n triangles nearest its centre) solved under cProfile, one process
per rung, and the functions whose cumulative time grows faster than linearly in triangles.

    .venv/bin/python benchmarks/scale_profile.py [--sizes 1000,4000,16000] [--preset draft]
        [--max-seconds 280] [--out /tmp/scale_profile.md]

Each rung: Solver(scene, preset) built and stepped to the end or to --max-seconds (then flagged: its
cumulative times are cut short, its growth exponents are lower bounds). The growth exponent between
two rungs is log(t2 / t1) / log(n2 / n1): 1 is linear in triangles, 2 quadratic. Listed: every
function with at least 2 % of the largest rung's time whose exponent on the last step is above 1.15,
then the fixed list of stages the lead asked about, whatever they grow by."""
import argparse
import cProfile
import json
import os
import pstats
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

WATCH = ("analysis.py:.*occlusion", "contact.py:.*cut_faces", "mesh.py:.*discretise", "classify_buried",
         "_stage_lights", "lamp_and_sky_irradiance", "sky_open_fraction", "_stage_emitter", "_shoot_unsent",
         "_sweep", "formfactors.py:.*row", "refine.py:.*refine", "Model.__init__", "analyze_model",
         "FormFactors.__init__", "intersect", "radiance_at")


class TimeLimit(Exception):
    pass


def _alarm(signum, frame):
    raise TimeLimit()


def run_one(n, preset, max_seconds, prof_path):
    """One rung under cProfile. The limit is a SIGALRM that interrupts whatever runs (a single step,
    such as refinement, can outlast any check between steps); the profile then holds the time up to it."""
    import signal
    import radiosity_core as rc
    import scale_scenes as ss
    scene = ss.real_subset(n)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    pr = cProfile.Profile()
    solver, t_build, done, cut = None, None, False, None
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, max_seconds)
    t0 = time.perf_counter()
    pr.enable()
    try:
        solver = rc.Solver(scene, rc.Settings.preset(preset))
        t_build = time.perf_counter() - t0
        while not done:
            done = solver.step(0.5)
    except TimeLimit:
        cut = "building the Solver" if solver is None else f"stage {solver.stage}"
    signal.setitimer(signal.ITIMER_REAL, 0)
    pr.disable()
    wall = time.perf_counter() - t0
    pr.dump_stats(prof_path)
    row = dict(n=n, done=bool(done), cut=cut, seconds=wall, build=t_build,
               peak_mb=(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - base) / 1024)
    if solver is not None:
        d = solver.model.disc
        row.update(patches=len(d.p_area), elements=len(d.e_area), shots=solver.shots,
                   rays=solver.model.caster.rays, stage_seconds=dict(solver.stage_seconds),
                   residual=solver.residual(), warnings=list(solver.model.warnings), plan=dict(solver.plan.needs))
    return row


def func_times(prof_path):
    s = pstats.Stats(prof_path)
    out = {}
    for (fn, line, name), (cc, nc, tt, ct, callers) in s.stats.items():
        key = f"{os.path.basename(fn)}:{line}({name})"
        out[key] = (ct, tt, nc)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000,4000,16000")
    ap.add_argument("--preset", default="draft")
    ap.add_argument("--max-seconds", type=float, default=280.0)
    ap.add_argument("--out", default="/tmp/scale_profile.md")
    ap.add_argument("--core", help="what to call the radiosity_core profiled (e.g. 'a snapshot of commit X'); "
                    "put it first on PYTHONPATH to profile another copy than the installed one")
    ap.add_argument("--rows", help="re-write the report from this JSON of rows and the saved profiles (no solve)")
    ap.add_argument("--one", type=int)
    ap.add_argument("--prof")
    a = ap.parse_args()
    if a.one:
        print(json.dumps(run_one(a.one, a.preset, a.max_seconds, a.prof)))
        return
    sizes = [int(x) for x in a.sizes.split(",")]
    rows, profs = [], []
    if a.rows:
        with open(a.rows) as fh:
            rows = json.load(fh)
        profs = [func_times(os.path.join("/tmp", f"scale_profile_{r['n']}.prof")) for r in rows]
        sizes = []
    for n in sizes:
        prof = os.path.join("/tmp", f"scale_profile_{n}.prof")
        try:
            out = subprocess.run([sys.executable, __file__, "--one", str(n), "--preset", a.preset, "--max-seconds",
                                  str(a.max_seconds), "--prof", prof], capture_output=True, text=True,
                                 timeout=a.max_seconds + 600)
        except subprocess.TimeoutExpired:
            print(f"{n}: no answer within {a.max_seconds + 600:.0f} s (a single step ran long); left out", flush=True)
            continue
        if out.returncode:
            print(out.stderr[-2000:])
            continue
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        profs.append(func_times(prof))
        print(f"{n}: {row['seconds']:.1f} s{'' if row['done'] else ' (cut at the limit: ' + str(row['cut']) + ')'}, "
              f"patches {row.get('patches')}, elements {row.get('elements')}, shots {row.get('shots')}", flush=True)
    with open("/tmp/scale_profile_rows.json", "w") as fh:
        json.dump(rows, fh)
    md = write(rows, profs, a)
    with open(a.out, "w") as fh:
        fh.write(md)
    print(md)


def write(rows, profs, a):
    import re
    import radiosity_core
    ns = [r["n"] for r in rows]
    stages = list(dict.fromkeys(k for r in rows for k in r.get("stage_seconds", {})))
    L = [f"# Profile of the current solver on subsets of the real scene ({a.preset})", "",
         f"`benchmarks/scale_profile.py --sizes {a.sizes} --preset {a.preset} --max-seconds {a.max_seconds:g}`, "
         f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, commit "
         f"{subprocess.run(['git', '-C', HERE, 'rev-parse', '--short', 'HEAD'], capture_output=True, text=True).stdout.strip()}"
         f" checked out; radiosity_core imported from {a.core or os.path.dirname(radiosity_core.__file__)}. Scenes: the n triangles of samurai_monastry.obj "
         f"nearest its centre (benchmarks/scale_scenes.py), sun + sky, two-sided, grey 0.64. cProfile on (it "
         f"slows Python-heavy code by ~1.3-2x; the ratios between rungs are what matter).", "",
         "| triangles | finished | seconds (profiled) | Solver() s | patches | elements | shots | shots/s (shooting) "
         "| rays | peak MB | " + " | ".join(f"{k} s" for k in stages) + " |",
         "|---" * (10 + len(stages)) + "|"]
    for r in rows:
        if "patches" not in r:
            L.append(f"| {r['n']:,} | NO (limit, {r['cut']}) | {r['seconds']:.1f} | - |" + " - |" * (6 + len(stages)))
            continue
        st = r["stage_seconds"]
        sh = st.get("shooting", 0.0)
        L.append(f"| {r['n']:,} | {'yes' if r['done'] else 'NO (limit, ' + r['cut'] + ')'} | {r['seconds']:.1f} | "
                 f"{r['build']:.1f} | {r['patches']:,} | {r['elements']:,} | {r['shots']:,} | "
                 f"{r['shots'] / sh if sh > 0 else float('nan'):.0f} | {r['rays']:,} | {r['peak_mb']:.0f} | "
                 + " | ".join(f"{st[k]:.1f}" if k in st else "-" for k in stages) + " |")
    L.append("")
    if len(rows) < 2:
        return "\n".join(L) + "\n"
    # every function seen at any rung, with its numbers at the largest rung that called it (a rung cut
    # in an early stage never calls the later stages' functions)
    last = {}
    for p in profs:
        last.update(p)
    total = max(v[0] for p in profs for v in p.values())

    def expo(key):
        ex = []
        for k in range(1, len(rows)):
            t1, t2 = profs[k - 1].get(key, (0,))[0], profs[k].get(key, (0,))[0]
            ex.append(np.log(t2 / t1) / np.log(ns[k] / ns[k - 1]) if t1 > 1e-3 and t2 > 0 else float("nan"))
        return ex

    head = ("| function | " + " | ".join(f"cum s @ {n:,}" for n in ns) + " | "
            + " | ".join(f"exponent {ns[k - 1] // 1000}k->{ns[k] // 1000}k" for k in range(1, len(ns)))
            + " | calls @ largest |")
    sep = "|---" * (2 + 2 * len(ns) - 1) + "|"
    fast = []
    for key, (ct, tt, nc) in last.items():
        big = max(p.get(key, (0,))[0] for p in profs)
        if big < 0.02 * total or key.startswith("~"):
            continue
        ex = expo(key)
        if np.nanmax(np.r_[ex, -1]) > 1.15:
            fast.append((big, key, ex))
    fast.sort(reverse=True)
    cut = [r["n"] for r in rows if not r["done"]]
    L += ["## Functions whose cumulative time grows faster than linearly (>= 2 % of the profiled time at some rung, "
          "exponent > 1.15 on some step), largest first", "",
          (f"Rungs cut at the limit ({', '.join(f'{n:,}' for n in cut)}): their times are lower bounds, so "
           "the exponents into them are lower bounds too (a function that had not finished, or not started, "
           "reads low).") if cut else "", "", head, sep]
    for ct, key, ex in fast[:40]:
        L.append(f"| {key} | " + " | ".join(f"{p.get(key, (0,))[0]:.2f}" for p in profs) + " | "
                 + " | ".join(f"{e:.2f}" for e in ex) + f" | {last[key][2]:,} |")
    L += ["", "## The watched stages (whatever they grow by)", "", head, sep]
    for pat in WATCH:
        keys = [k for k in last if re.search(pat, k)]
        for key in sorted(keys, key=lambda k: -last[k][0])[:2]:
            ex = expo(key)
            L.append(f"| {key} | " + " | ".join(f"{p.get(key, (0,))[0]:.2f}" for p in profs) + " | "
                     + " | ".join(f"{e:.2f}" for e in ex) + f" | {last[key][2]:,} |")
    L += ["", "## Per call (ms per call) of the hot per-patch functions, by rung", "",
          "| function | " + " | ".join(f"ms/call @ {n:,} (calls)" for n in ns) + " |", "|---" * (1 + len(ns)) + "|"]
    for pat in ("formfactors.py:.*\\(row\\)", "_hemicube_row", "formfactors.py:.*\\(exact\\)", "_shadow_visibility",
                "visibility.py:.*\\(intersect\\)", "solver.py:.*\\(_shoot\\)", "solver.py:.*\\(_shoot_unsent\\)",
                "grid.py:.*within", "near_field.py:.*element_shares"):
        keys = [k for k in last if re.search(pat, k)]
        for key in keys[:1]:
            cells = []
            for p in profs:
                ct, tt, nc = p.get(key, (0.0, 0.0, 0))
                cells.append(f"{1000 * ct / nc:.2f} ({nc:,})" if nc else "-")
            L.append(f"| {key} | " + " | ".join(cells) + " |")
    for r, p in zip(rows, profs):
        L += ["", f"## Top 20 by own time at {r['n']:,} triangles", "", "| function | own s | cum s | calls |",
              "|---|---|---|---|"]
        for key, (ct, tt, nc) in sorted(p.items(), key=lambda kv: -kv[1][1])[:20]:
            L.append(f"| {key} | {tt:.2f} | {ct:.2f} | {nc:,} |")
    L += ["", "Warnings at the largest rung: " + ("; ".join(rows[-1].get("warnings", [])) or "none"),
          "", "Plan at the largest rung: " + json.dumps(rows[-1].get("plan"))]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    main()

"""Speed and memory of radiosity_core on the published Cornell box, per preset (a table, not a test).

Each configuration runs in its own process so that its peak memory (max RSS above the import
baseline) is its own. Accuracy is measured against a converged solve of the same scene (the
'reference' preset, or --reference-preset), on 26 x 26 floor points and per face:
  floor nRMS = RMS(ours - ref) / mean(ref)      (what a viewer sees)
  floor relRMS = RMS of relative error over points brighter than 10% of the brightest
Usage: python benchmarks/solve_speed.py [--presets draft,medium,high] [--reference-preset reference]"""
import argparse
import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def floor_points():
    xs = np.linspace(0.02, 0.53, 26)
    zs = np.linspace(0.02, 0.54, 26)
    X, Z = np.meshgrid(xs, zs)
    return np.stack([X.ravel(), np.zeros(X.size), Z.ravel()], 1)


def run_one(preset, overrides):
    import radiosity_core as rc
    from radiosity_core.scenes import cornell_box
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    scene, faces = cornell_box()
    c0, t0 = time.process_time(), time.perf_counter()
    r = rc.solve(scene, rc.Settings.preset(preset, **overrides))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    pts = floor_points()
    floor = r.radiance_at(pts, np.full(len(pts), list(faces["floor"])[0]))
    st = r.stats
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return dict(preset=preset, overrides=overrides, patches=st["patches"], elements=st["elements"],
                shots=st["shots"], rays=st["rays"], seconds=wall, cpu=cpu, ray_seconds=st["ray_seconds"],
                peak_mb=(peak - base) / 1024, residual=st["residual"],
                face=r.face_radiance.tolist(), floor=floor.tolist())


def profile_one(preset):
    """The solve under cProfile: the share of its time inside RayCaster.intersect and the main
    thread's CPU seconds. Less sensitive to a shared machine than wall seconds (cProfile's own
    cost falls on the Python side, so the ray share it gives is, if anything, low)."""
    import cProfile
    import pstats
    import radiosity_core as rc
    from radiosity_core.scenes import cornell_box
    scene, _faces = cornell_box()
    rc.solve(scene, rc.Settings.preset("draft"))   # imports, Embree and numpy warm
    pr = cProfile.Profile()
    c0, t0 = time.thread_time(), time.perf_counter()
    pr.enable()
    r = rc.solve(scene, rc.Settings.preset(preset))
    pr.disable()
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    stats = pstats.Stats(pr).stats
    ray = sum(v[3] for k, v in stats.items() if k[0].endswith("visibility.py") and k[2] == "intersect")
    total = sum(v[2] for v in stats.values())
    return dict(preset=preset, ray_fraction=ray / total, profiled_seconds=wall, main_cpu=cpu,
                shots=r.stats["shots"])


def spawn(preset, overrides):
    out = subprocess.run([sys.executable, __file__, "--one", preset, "--overrides", json.dumps(overrides)],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def errors(row, ref):
    f, g = np.asarray(row["floor"]).sum(1), np.asarray(ref["floor"]).sum(1)
    nrms = np.sqrt(np.mean((f - g) ** 2)) / g.mean()
    bright = g > 0.1 * g.max()
    rel = np.sqrt(np.mean(((f[bright] - g[bright]) / g[bright]) ** 2))
    a, b = np.asarray(row["face"]).sum(1), np.asarray(ref["face"]).sum(1)
    face = np.max(np.abs(a - b) / np.maximum(b, 1e-12))
    return nrms, rel, face


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--one")
    ap.add_argument("--overrides", default="{}")
    ap.add_argument("--presets", default="draft,medium,high")
    ap.add_argument("--reference-preset", default="reference")
    ap.add_argument("--memory-scaling", action="store_true", help="also run medium at 2x finer patches (4x elements)")
    ap.add_argument("--profile", default="medium", help="presets to solve once more under cProfile ('' for none)")
    ap.add_argument("--profile-one")
    a = ap.parse_args()
    if a.one:
        print(json.dumps(run_one(a.one, json.loads(a.overrides))))
        return
    if a.profile_one:
        print(json.dumps(profile_one(a.profile_one)))
        return
    load0 = os.getloadavg()
    ref = spawn(a.reference_preset, {})
    rows = [spawn(p, {}) for p in a.presets.split(",")]
    if a.memory_scaling:
        rows.append(spawn("medium", {"patch_fraction": 1 / 16}))
    profiles = [json.loads(subprocess.run([sys.executable, __file__, "--profile-one", p], capture_output=True, text=True,
                                          check=True).stdout.strip().splitlines()[-1])
                for p in a.profile.split(",") if p]
    load1 = os.getloadavg()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE).stdout.strip()
    dirty = subprocess.run(["git", "status", "--porcelain", "--", "radiosity_core"], capture_output=True, text=True,
                           cwd=HERE).stdout.strip()
    lines = [f"Run at {commit or '?'}{' (radiosity_core modified)' if dirty else ''} on "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {os.cpu_count()} cores, load average "
             f"{load0[0]:.1f} at the start and {load1[0]:.1f} at the end (above {os.cpu_count()}: a shared machine, "
             f"wall seconds inflated).", "",
             f"Cornell box, reference = '{a.reference_preset}' preset: {ref['elements']} elements, "
             f"{ref['seconds']:.1f} s"]
    head = ("| preset | patches | elements | shots | rays | seconds | cpu s | Embree s | outside rays | Mrays/s "
            "| peak MB | floor nRMS | floor relRMS | face max |")
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        nrms, rel, face = errors(r, ref)
        name = r["preset"] + ("" if not r["overrides"] else " " + json.dumps(r["overrides"]))
        lines.append(f"| {name} | {r['patches']} | {r['elements']} | {r['shots']} | {r['rays']:,} | {r['seconds']:.2f} "
              f"| {r['cpu']:.2f} | {r['ray_seconds']:.2f} | {1 - r['ray_seconds'] / r['seconds']:.0%} "
              f"| {r['rays'] / max(r['ray_seconds'], 1e-9) / 1e6:.1f} | {r['peak_mb']:.0f} | {nrms:.2%} | {rel:.2%} "
              f"| {face:.2%} |")
    for p in profiles:
        lines.append(f"\n{p['preset']} under cProfile: ray casting {p['ray_fraction']:.0%} of the profiled time "
                     f"(outside it {1 - p['ray_fraction']:.0%}); {p['profiled_seconds']:.2f} s profiled, main thread "
                     f"{p['main_cpu']:.2f} CPU s, {p['shots']} shots")
    print("\n".join(lines))
    os.makedirs(os.path.join(HERE, "results"), exist_ok=True)
    with open(os.path.join(HERE, "results", "solve_speed.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    with open(os.path.join(HERE, "results", "solve_speed.json"), "w") as fh:
        json.dump(dict(reference=ref, rows=rows), fh)


if __name__ == "__main__":
    main()

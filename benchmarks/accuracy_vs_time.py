"""What accuracy costs in time (issue 7): radiosity_core swept over its settings and Cycles' diffuse bake
at 16..4096 samples, both measured against trusted answers, in one command.

    .venv/bin/python benchmarks/accuracy_vs_time.py            # the study (~20-30 min on 2 cores)
    .venv/bin/python benchmarks/accuracy_vs_time.py --quick    # smoke run (~3 min)
    .venv/bin/python benchmarks/accuracy_vs_time.py --rebuild-references   # recompute the cached reference
    .venv/bin/python benchmarks/accuracy_vs_time.py --presets  # is each preset on the front? (~25 min)

Scenes and their trusted answers:
  cornell    the published Cornell box (radiosity_core.scenes.cornell_box), against a converged solve at
             the 'reference' preset cached in benchmarks/references/cornell_reference.npz (see the README
             there; --rebuild-references recomputes it, ~5 min here).
  cube05/09  the closed unit cube of docs/references.md 2.3 (ceiling exitance 1, rho 0.5 / 0.9) against its
             mesh-converged face averages (radiance = B/pi).
  furnace09  the same cube with every face emitting exitance 1, rho 0.9: B = E/(1-rho) = 10 everywhere.
  rayrad     the seed article's RAY_RAD room (radiosity_core.scenes.ray_rad_room: 4 x 6 x 3, rho 0.7, a 1 x 1
             light under the ceiling) against a 'reference' preset solve of its face averages, cached in
             benchmarks/references/ray_rad_reference.npz (no closed form exists).
  ff         the cube with rho = 0: irradiance at the floor centre = F(dA -> parallel 1x1 square at 1),
             docs/references.md 1(c) centred value 0.2394564705 (point metric only).

Errors (on the sum of the RGB channels, as benchmarks/solve_speed.py):
  face_rms / face_max   RMS / max over faces of |ours - ref| / ref of the face averages (emitters excluded)
  pt_nrms               RMS(ours - ref) / mean(ref) over the point samples: the texel centres of the Cornell
                        box's floor, back, red, green walls and ceiling lightmaps (RadiosityUV at 64 texels/m
                        in blend_scenes/cornell_box.blend, chart-interior texels only). THE metric of the plot
                        and of the time-to-error table, the same for radiosity and for Cycles.
  pt_relrms / pt_max    RMS / max of the relative error over the points brighter than 10% of the brightest
  floor_nrms            pt_nrms on the floor points alone
Radiosity's time is the solve plus the evaluation at the points (what a lightmap bake of those texels
costs); each configuration runs in its own process, so its peak memory (max RSS above the baseline
after imports and scene construction) is its own. Cycles' time is the sum of its bake calls for the
five surfaces (scene sync included), in one bpy process.

Writes benchmarks/results/accuracy_vs_time.{csv,md,png}."""
import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

from cycles_reference import cycles_bake
from tables import point_nrms, write_csv

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
REF_DIR = os.path.join(HERE, "references")
REF_FILE = os.path.join(REF_DIR, "cornell_reference.npz")
RAYRAD_FILE = os.path.join(REF_DIR, "ray_rad_reference.npz")
RES_DIR = os.path.join(HERE, "results")
DENSITY = 64.0                          # texels per metre of the Cornell lightmaps (the point set)
SURFACES = {"floor": "floor", "back_wall": "back_wall", "left_wall_red": "red_wall",
            "right_wall_green": "green_wall", "ceiling": "ceiling"}   # blend object -> scenes.cornell_box name
LEVELS = (0.05, 0.02, 0.01, 0.005)

# docs/references.md 2.3, mesh-converged face averages (extrapolated), exitance B; radiance = B / pi
CUBE_REF = {0.5: (1.1043620, 0.1712160, 0.1811055), 0.9: (2.4193721, 1.4878854, 1.5231854)}
FF_CENTRED = 0.2394564705               # docs/references.md 1(c): floor centre -> 1x1 ceiling at 1


# --------------------------------------------------------------------------------------------------
# scenes
def build(scene_name):
    """(scene, emitting face mask or None, point set (P, F) or None, reference dict)."""
    import radiosity_core as rc
    from radiosity_core import scenes
    if scene_name == "cornell":
        s, faces = scenes.cornell_box()
        return s, faces
    if scene_name in ("cube05", "cube09", "ff"):
        rho = {"cube05": 0.5, "cube09": 0.9, "ff": 0.0}[scene_name]
        s, f = scenes.unit_cube(rho)
        return s, f
    if scene_name == "rayrad":
        s, room, _ = scenes.ray_rad_room()
        return s, room
    if scene_name == "furnace09":
        s = rc.Scene()
        m = s.add_material(reflectance=(0.9,) * 3, emission=(1 / np.pi,) * 3)
        quads = scenes.box_inward(0, 1, 0, 1, 0, 1)
        f = s.add_mesh(np.concatenate(quads), np.arange(24).reshape(6, 4), material=m)
        return s, f
    raise SystemExit(f"unknown scene {scene_name}")


def cornell_face_of(points, surf, faces):
    """Face index of scenes.cornell_box for each point (scenes coordinates, m) on surface `surf`."""
    out = np.empty(len(points), np.int64)
    x, y, z = points[:, 0] * 1e3, points[:, 1] * 1e3, points[:, 2] * 1e3
    for name in set(surf):
        sel = np.asarray(surf) == name
        fl = list(faces[name])
        if name == "red_wall":
            # triangles (r0, r1, r2) and (r0, r2, r3): r1 is at y = 0, z = 559.2; the diagonal r0 -> r2
            k = np.where(z[sel] / 559.2 > y[sel] / 548.8, 0, 1)
        elif name == "ceiling":
            x0, x1, z0, z1 = 213.0, 343.0, 227.0, 332.0
            zz, xx = z[sel], x[sel]
            k = np.where(zz < z0, 0, np.where(zz > z1, 1, np.where(xx > x1, 2, 3)))
        else:
            k = np.zeros(sel.sum(), np.int64)
        out[sel] = np.asarray(fl)[k]
    return out


# --------------------------------------------------------------------------------------------------
# radiosity worker (one configuration, its own process)
def radiosity_worker(spec, points_file, out_file):
    import radiosity_core as rc
    scene, faces = build(spec["scene"])
    settings = rc.Settings.preset(spec.get("preset", "medium"), **spec.get("settings", {}))
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    cpu = lambda: sum(resource.getrusage(resource.RUSAGE_SELF)[:2])   # user + system, all threads
    c0 = cpu()
    t0 = time.perf_counter()
    r = rc.solve(scene, settings)
    t_solve = time.perf_counter() - t0
    t1 = time.perf_counter()
    if spec["scene"] == "cornell":
        d = np.load(points_file)
        pts = r.radiance_at(d["points"], d["faces"])
    elif spec["scene"] == "ff":
        pts, _ = r.evaluate(np.array([[0.5, 0.5, 0.0]]), np.array([list(faces)[0]]), quantity="irradiance")
    else:
        pts = np.zeros((0, 3))
    t_eval = time.perf_counter() - t1
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    st = r.stats
    np.savez(out_file, face=r.face_radiance, points=pts)
    return dict(patches=st["patches"], elements=st["elements"], shots=st["shots"], rays=st["rays"],
                solve_s=t_solve, eval_s=t_eval, seconds=t_solve + t_eval, cpu_s=cpu() - c0,
                peak_mb=(peak - base) / 1024,
                residual=float(st["residual"]), converged=bool(st["converged"]),
                refined=int(st.get("refined_patches", 0)))


def spawn_radiosity(spec, points_file, timeout):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "out.npz")
        p = subprocess.run([sys.executable, __file__, "--worker", json.dumps(spec), "--points", points_file or "",
                            "--out", out], capture_output=True, text=True, timeout=timeout)
        if p.returncode:
            raise RuntimeError(p.stderr[-2000:])
        row = json.loads(p.stdout.strip().splitlines()[-1])
        d = np.load(out)
        return row, d["face"], d["points"]


# --------------------------------------------------------------------------------------------------
# Cycles worker (bpy): the texel point set of the Cornell lightmaps and Cycles' bakes of them
def cycles_worker(samples, out_file, seed=1):
    sys.path.insert(0, ROOT)
    import bpy
    import addon
    from addon import extract, lightmap_bake as lmb, rc, writeback
    addon.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", "cornell_box.blend"))
    dg = bpy.context.evaluated_depsgraph_get()
    ext = extract.extract(bpy.context.scene, dg)
    # a draft solve only to let the add-on lay out RadiosityUV (the layout does not depend on the light)
    result = rc.solve(ext.scene, rc.Settings.preset("draft"))
    targets = writeback.Writer(ext).targets
    for chunk, ob in targets:
        chunk.two_sided = False
    out = tempfile.mkdtemp(prefix="accuracy_vs_time_")
    lmb.bake_objects(result, targets, out, texel_density=DENSITY, padding=2)
    lightmap = lmb._core("lightmap")
    sets = []
    for chunk, ob in targets:
        if ob.name not in SURFACES:
            continue
        layout = lmb.layout_from_uv(chunk, ob.data)
        texel, tri, _, world = lightmap.texel_points(layout.unwrap, layout.vertices)
        W, H = (int(v) for v in ob.data[lmb.SIZE_PROP][:2])
        inner = np.zeros(H * W, bool)
        inner[texel] = True
        inner = inner.reshape(H, W)
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            inner &= np.roll(np.roll(inner, dy, 0), dx, 1)
        keep = inner.ravel()[texel]
        sets.append((ob, (W, H), texel[keep], world[keep]))
    sets.sort(key=lambda s: list(SURFACES).index(s[0].name))
    pts_b = np.concatenate([s[3] for s in sets])
    # blend (x_b, y_b, z_b) = (x, -z, y) [m] -> scenes.cornell_box (x, y, z)
    pts = np.stack([pts_b[:, 0], pts_b[:, 2], -pts_b[:, 1]], 1)
    surf = np.concatenate([[SURFACES[s[0].name]] * len(s[2]) for s in sets])
    values, seconds = {}, {}
    for n in samples:
        vals, tot = [], 0.0
        for ob, size, tex, _ in sets:
            v, dt = cycles_bake(ob, size, n, seed, lmb.UV_NAME)
            vals.append(v[tex])
            tot += dt
        values[f"v{n}"] = np.concatenate(vals)
        seconds[n] = tot
        print(f"  cycles {n:5d} samples: {tot:7.1f} s", file=sys.stderr, flush=True)
    np.savez(out_file, points=pts, surf=surf, samples=np.array(samples, np.int64),
             seconds=np.array([seconds[n] for n in samples]), **values)


def spawn_cycles(samples, timeout):
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "cycles.npz")
        p = subprocess.run([sys.executable, __file__, "--cycles-worker", ",".join(map(str, samples)),
                            "--out", out], stderr=None, stdout=subprocess.DEVNULL, timeout=timeout)
        if p.returncode:
            raise RuntimeError("cycles worker failed")
        d = np.load(out)
        return {k: d[k] for k in d.files}


# --------------------------------------------------------------------------------------------------
# the reference
def rebuild_reference(timeout):
    from radiosity_core.scenes import cornell_box
    print("reference: texel points (bpy) ...", flush=True)
    pts = spawn_cycles([], timeout)
    _, faces = cornell_box()
    fids = cornell_face_of(pts["points"], pts["surf"], faces)
    os.makedirs(REF_DIR, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        pf = os.path.join(tmp, "points.npz")
        np.savez(pf, points=pts["points"], faces=fids)
        print(f"reference: 'reference' preset solve at {len(fids)} points ...", flush=True)
        row, face, point = spawn_radiosity(dict(scene="cornell", preset="reference"), pf, timeout)
    np.savez_compressed(REF_FILE, points=pts["points"], surf=pts["surf"], faces=fids, point=point, face=face,
                        meta=json.dumps(dict(row, preset="reference", made=time.strftime("%Y-%m-%d %H:%M UTC",
                                                                                          time.gmtime()))))
    print(f"reference: {row['seconds']:.0f} s, {row['elements']} elements, residual {row['residual']:.1e}")


def rebuild_rayrad_reference(timeout):
    """The seed's RAY_RAD room has no closed form: its trusted face averages are a 'reference' preset solve."""
    print("reference: RAY_RAD room, 'reference' preset ...", flush=True)
    row, face, _ = spawn_radiosity(dict(scene="rayrad", preset="reference"), None, timeout)
    np.savez_compressed(RAYRAD_FILE, face=face, meta=json.dumps(dict(row, preset="reference", made=time.strftime(
        "%Y-%m-%d %H:%M UTC", time.gmtime()))))
    print(f"reference: RAY_RAD {row['seconds']:.0f} s, {row['elements']} elements")


def load_reference():
    if not os.path.exists(REF_FILE):
        raise SystemExit(f"{REF_FILE} missing: run with --rebuild-references")
    d = np.load(REF_FILE)
    return {k: d[k] for k in d.files}


# --------------------------------------------------------------------------------------------------
# errors
def face_errors(scene_name, face, ref):
    s = face.sum(1)
    if scene_name == "cornell":
        g = ref["face"].sum(1)
        keep = np.arange(len(g)) != len(g) - 1      # the light (last face) is exact
        a, b = s[keep], g[keep]
    elif scene_name in ("cube05", "cube09"):
        be, bo, bs = CUBE_REF[0.5 if scene_name == "cube05" else 0.9]
        b = 3 * np.array([bo, be, bs, bs, bs, bs]) / np.pi
        # the ceiling emits: compare its total (emission + reflected), as docs/references.md gives B
        a = s
    elif scene_name == "furnace09":
        a, b = s, np.full(6, 3 * 10 / np.pi)
    elif scene_name == "rayrad":
        a, b = s[:6], np.load(RAYRAD_FILE)["face"].sum(1)[:6]    # the six walls; the lamp (face 6) is exact
    else:
        return np.nan, np.nan
    rel = np.abs(a - b) / b
    return float(np.sqrt(np.mean(rel ** 2))), float(rel.max())


def point_errors(values, ref, surf=None):
    out = dict(pt_nrms=point_nrms(values, ref))
    p, g = np.asarray(values).sum(1), np.asarray(ref).sum(1)
    seen = g > 0                        # points buried under the blocks (reference 0) are left out
    p, g = p[seen], g[seen]
    bright = g > 0.1 * g.max()
    rel = np.abs(p[bright] - g[bright]) / g[bright]
    out.update(pt_relrms=float(np.sqrt(np.mean(rel ** 2))), pt_max=float(rel.max()))
    if surf is not None:
        f = np.asarray(surf) == "floor"
        out["floor_nrms"] = point_nrms(np.asarray(values)[f], np.asarray(ref)[f])
    return out


# --------------------------------------------------------------------------------------------------
# the sweep
def sweep(quick):
    """[(scene, label, preset, overrides)] — one factor at a time around 'medium', plus the presets."""
    C = []
    add = lambda label, preset="medium", scenes=("cornell",), **kw: C.extend(
        (s, label, preset, kw) for s in scenes)
    small = ("cube05", "cube09", "furnace09", "ff", "rayrad")
    if quick:
        for p in ("draft", "medium"):
            add(p, p, scenes=("cornell",) + small)
        add("hemicube_resolution=16", hemicube_resolution=16)
        add("tolerance=1e-2", tolerance=1e-2)
        add("method=raytrace", method="raytrace")
        add("method=montecarlo", method="montecarlo")
        add("refine=0.2", refine=0.2)
        add("draft patch_fraction=1/4", "draft", patch_fraction=1 / 4)
        return C
    for p in ("draft", "medium", "high"):
        add(p, p, scenes=("cornell",) + small)
    for m in ("raytrace", "montecarlo"):
        add(f"method={m}", method=m, scenes=("cornell",) + small)
        add(f"draft method={m}", "draft", method=m)
    for h in (16, 24, 32, 64, 96):
        add(f"hemicube_resolution={h}", hemicube_resolution=h)
    for pf, e in ((1 / 4, 2), (1 / 5, 2), (1 / 8, 2), (1 / 8, 4), (1 / 12, 3)):
        add(f"patch_fraction=1/{round(1 / pf)} elements_per_patch={e}", patch_fraction=pf, elements_per_patch=e)
    for pf, e in ((1 / 4, 2), (1 / 4, 1), (1 / 3, 2)):
        add(f"draft patch_fraction=1/{round(1 / pf)} elements_per_patch={e}", "draft",
            patch_fraction=pf, elements_per_patch=e)
    for t in (3e-2, 1e-2, 3e-3, 1e-4):
        add(f"tolerance={t:g}", tolerance=t)
    for ds in (16, 144):
        add(f"direct_shadow_samples={ds}", direct_shadow_samples=ds)
    add("draft direct_shadow_samples=64", "draft", direct_shadow_samples=64)
    for rf in (0.1, 0.3):
        add(f"refine={rf}", refine=rf)
        add(f"draft refine={rf}", "draft", refine=rf)
    # toward the low-error end
    add("patch_fraction=1/16", patch_fraction=1 / 16)
    add("high hemicube_resolution=64", "high", hemicube_resolution=64)
    add("high tolerance=1e-3", "high", tolerance=1e-3)
    add("high direct_shadow_samples=64", "high", direct_shadow_samples=64)
    add("high refine=0.1", "high", refine=0.1)
    add("high method=raytrace", "high", method="raytrace")
    add("patch_fraction=1/12 hemicube_resolution=64", patch_fraction=1 / 12, hemicube_resolution=64)
    add("patch_fraction=1/12 hemicube_resolution=96", patch_fraction=1 / 12, hemicube_resolution=96)
    add("patch_fraction=1/16 hemicube_resolution=64", patch_fraction=1 / 16, hemicube_resolution=64)
    add("high hemicube_resolution=48", "high", hemicube_resolution=48)
    return C


def preset_candidates():
    """{preset: [(label, base preset, overrides)]}: each preset and its neighbours on the study's front
    (one setting changed), to check whether the preset is on the front of error against time."""
    one = lambda p, **kw: (f"{p} " + " ".join(f"{k}={v:g}" for k, v in kw.items()) if kw else p, p, kw)
    return {
        "draft": [one("draft"), one("draft", direct_shadow_samples=32), one("draft", direct_shadow_samples=64),
                  one("draft", hemicube_resolution=24), one("draft", patch_fraction=1 / 4)],
        "medium": [one("medium"), one("medium", direct_shadow_samples=16), one("medium", direct_shadow_samples=32),
                   one("medium", hemicube_resolution=32), one("medium", hemicube_resolution=40),
                   one("medium", tolerance=3e-3)],
        "high": [one("high"), one("high", direct_shadow_samples=64), one("high", tolerance=1e-3),
                 one("high", hemicube_resolution=64)],
    }


SIMILAR_ERROR = 1.10     # a neighbour's error within 10 % of the preset's (or lower) counts as similar
LESS_TIME = 0.85         # and it must take at most 85 % of the preset's CPU time


def preset_front(ref, repeat, timeout):
    """Run every preset candidate `repeat` times, interleaved (the machine's load drifts; each round
    meets the same drift), keep each one's fastest run, and say which presets are dominated."""
    fams = preset_candidates()
    cfgs = [(fam, label, base, ov) for fam, rows in fams.items() for label, base, ov in rows]
    best = {}
    t_start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        pf = os.path.join(tmp, "points.npz")
        np.savez(pf, points=ref["points"], faces=ref["faces"])
        for k in range(repeat):
            for fam, label, base, ov in cfgs:
                row, face, pts = spawn_radiosity(dict(scene="cornell", preset=base, settings=ov), pf, timeout)
                row.update(point_errors(pts, ref["point"], ref["surf"]))
                old = best.get(label)
                if old is None:
                    row["runs"], row["all_s"], row["all_cpu"] = 0, [], []
                else:
                    row["runs"], row["all_s"], row["all_cpu"] = old["runs"], old["all_s"], old["all_cpu"]
                row["runs"] += 1
                row["all_s"].append(row["seconds"])
                row["all_cpu"].append(row["cpu_s"])
                if old is None or row["seconds"] < old["seconds"]:
                    best[label] = dict(row, family=fam, preset=base, overrides=json.dumps(ov), label=label)
                else:
                    old.update(runs=row["runs"], all_s=row["all_s"], all_cpu=row["all_cpu"])
                print(f"  round {k + 1}/{repeat} {label:55s} {row['seconds']:7.2f} s (cpu {row['cpu_s']:6.2f}) "
                      f"pt nRMS {row['pt_nrms']:6.2%}", flush=True)
            write_front(fams, best, k + 1, t_start)      # after every round: a long run keeps what it has


def code_state():
    """Which radiosity_core was measured: the commit and whether radiosity_core/ had uncommitted changes
    (other work in the same tree changes the numbers)."""
    git = lambda *a: subprocess.run(["git", "-C", ROOT, *a], capture_output=True, text=True).stdout
    head = git("rev-parse", "--short", "HEAD").strip() or "unknown"
    # porcelain lines are "XY path": no strip, or the first line's leading blank goes and a letter with it
    dirty = [ln[3:] for ln in git("status", "--porcelain", "--", "radiosity_core").splitlines() if ln.strip()]
    return f"radiosity_core at commit {head}, " + (f"with uncommitted changes to {', '.join(dirty)}" if dirty
                                                    else "no uncommitted changes")


def write_front(fams, best, rounds, t_start):
    cols = ["family", "label", "preset", "overrides", "patches", "elements", "shots", "rays", "seconds", "cpu_s",
            "runs", "pt_nrms", "pt_relrms", "pt_max", "floor_nrms", "peak_mb"]
    rows = list(best.values())
    for r in rows:
        r["cpu_s"] = min(r["all_cpu"])
    write_csv(os.path.join(RES_DIR, "preset_front.csv"), rows, cols)
    L = ["# Are the presets on the front of error against time? (Cornell box)", "",
         f"`benchmarks/accuracy_vs_time.py --presets`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
         f"{(time.perf_counter() - t_start) / 60:.1f} min. Each preset and its neighbours, {rounds} rounds run "
         "interleaved (one configuration per process), the fastest wall time and the least CPU time (user + "
         "system) of the rounds kept; error: point nRMS against the cached reference (as the study). A preset is "
         f"dominated when a neighbour has an error at most {SIMILAR_ERROR:.2f}x the preset's and takes at most "
         f"{LESS_TIME:.2f}x its CPU time (the machine is shared: wall times of one configuration scatter by 2x "
         "when other jobs run, CPU time much less).", "", f"Code measured: {code_state()}.", ""]
    for fam in fams:
        fr = [r for r in rows if r["family"] == fam]
        p = next(r for r in fr if r["label"] == fam)
        L += [f"## {fam}", "", "| settings | elements | seconds (fastest) | all rounds s | CPU s (least) | point nRMS "
              "| floor nRMS | verdict |", "|---|---|---|---|---|---|---|---|"]
        for r in sorted(fr, key=lambda r: r["cpu_s"]):
            dom = (r is not p and r["pt_nrms"] <= SIMILAR_ERROR * p["pt_nrms"]
                   and r["cpu_s"] <= LESS_TIME * p["cpu_s"])
            verdict = "the preset" if r is p else ("**dominates the preset**" if dom else "")
            L.append(f"| {r['label']} | {r['elements']} | {r['seconds']:.2f} | "
                     f"{', '.join(f'{x:.1f}' for x in r['all_s'])} | {r['cpu_s']:.2f} | {r['pt_nrms']:.2%} "
                     f"| {r['floor_nrms']:.2%} | {verdict} |")
        L.append("")
    with open(os.path.join(RES_DIR, "preset_front.md"), "w") as fh:
        fh.write("\n".join(L))
    print("\n".join(L))


def method_of(preset, ov):
    return ov.get("method", "hemicube")


def pareto(rows):
    """Rows on the lower-left front of (seconds, pt_nrms)."""
    best, front = np.inf, []
    for r in sorted(rows, key=lambda r: (r["seconds"], r["pt_nrms"])):
        if r["pt_nrms"] < best:
            front.append(r)
            best = r["pt_nrms"]
    return front


# --------------------------------------------------------------------------------------------------
# the plot (numpy + OpenImageIO: no matplotlib)
COLOURS = {"hemicube": (0.12, 0.35, 0.85), "raytrace": (0.1, 0.6, 0.2), "montecarlo": (0.85, 0.45, 0.05),
           "cycles": (0.8, 0.1, 0.1)}


def plot(path, groups, title):
    """groups: {name: [(t, err), ...]} (all points) and fronts {name: [...]}; log-log."""
    import OpenImageIO as oiio
    W, H, L, R, T, B = 1000, 700, 90, 190, 50, 70
    img = np.ones((H, W, 3), np.float32)
    allp = np.array([p for g in groups.values() for p in g["all"]])
    x0, x1 = np.floor(np.log10(allp[:, 0].min())), np.ceil(np.log10(allp[:, 0].max()))
    y0, y1 = np.floor(np.log10(allp[:, 1].min())), np.ceil(np.log10(allp[:, 1].max()))
    X = lambda t: L + (np.log10(t) - x0) / (x1 - x0) * (W - L - R)
    Y = lambda e: H - B - (np.log10(e) - y0) / (y1 - y0) * (H - T - B)

    def line(xa, ya, xb, yb, c, w=1):
        n = int(max(abs(xb - xa), abs(yb - ya))) + 1
        xs, ys = np.linspace(xa, xb, n), np.linspace(ya, yb, n)
        for dx in range(-(w // 2), w - w // 2):
            for dy in range(-(w // 2), w - w // 2):
                xi, yi = np.clip((xs + dx).astype(int), 0, W - 1), np.clip((ys + dy).astype(int), 0, H - 1)
                img[yi, xi] = c

    def dot(x, y, c, r=4):
        yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
        m = xx ** 2 + yy ** 2 <= r * r
        xi, yi = np.clip(int(x) + xx[m], 0, W - 1), np.clip(int(y) + yy[m], 0, H - 1)
        img[yi, xi] = c

    grey = (0.85, 0.85, 0.85)
    for k in range(int(x0), int(x1) + 1):
        for m in range(1, 10):
            v = m * 10.0 ** k
            if x0 <= np.log10(v) <= x1:
                line(X(v), T, X(v), H - B, grey if m > 1 else (0.6, 0.6, 0.6))
    for k in range(int(y0), int(y1) + 1):
        for m in range(1, 10):
            v = m * 10.0 ** k
            if y0 <= np.log10(v) <= y1:
                line(L, Y(v), W - R, Y(v), grey if m > 1 else (0.6, 0.6, 0.6))
    line(L, H - B, W - R, H - B, (0, 0, 0), 2)
    line(L, T, L, H - B, (0, 0, 0), 2)
    for name, g in groups.items():
        c = COLOURS[name]
        fr = sorted(g["front"])
        for (ta, ea), (tb, eb) in zip(fr, fr[1:]):
            line(X(ta), Y(ea), X(tb), Y(eb), c, 3)
        for t, e in g["all"]:
            dot(X(t), Y(e), c, 4 if name != "cycles" else 5)
    buf = oiio.ImageBuf(oiio.ImageSpec(W, H, 3, "float"))
    buf.set_pixels(oiio.ROI(0, W, 0, H), img)
    txt = lambda x, y, s, c=(0, 0, 0), size=16: oiio.ImageBufAlgo.render_text(buf, int(x), int(y), s, size, "", c)
    txt(L, 30, title, size=18)
    for k in range(int(x0), int(x1) + 1):
        txt(X(10.0 ** k) - 14, H - B + 22, f"{10.0 ** k:g} s")
    for k in range(int(y0), int(y1) + 1):
        txt(8, Y(10.0 ** k) + 5, f"{100 * 10.0 ** k:g}%")
    txt((W - R + L) / 2 - 150, H - 20, "wall time (s): solve + texel evaluation / Cycles bake")
    for i, name in enumerate(groups):
        txt(W - R + 15, T + 30 + 26 * i, ("o " if True else "") + name, COLOURS[name])
    txt(W - R + 15, T + 30 + 26 * len(groups) + 10, "lines: Pareto", size=14)
    txt(W - R + 15, T + 30 + 26 * len(groups) + 28, "fronts", size=14)
    txt(W - R + 15, T + 30 + 26 * len(groups) + 56, "y: point nRMS", size=14)
    buf.write(path)


# --------------------------------------------------------------------------------------------------
def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run (~3 min): fewer settings, Cycles 16..256")
    ap.add_argument("--rebuild-references", action="store_true", help="recompute the cached Cornell reference")
    ap.add_argument("--samples", help="Cycles samples, comma-separated (default 16,64,256,1024,4096; quick 16,64,256)")
    ap.add_argument("--timeout", type=float, default=1200, help="seconds per subprocess")
    ap.add_argument("--repeat", type=int, help="runs per radiosity configuration, the fastest kept "
                    "(default 2; quick 1): the machine is shared and single timings scatter by +-50%%")
    ap.add_argument("--presets", action="store_true", help="only check whether each preset is on the front: "
                    "its neighbours on the Cornell box, 3 interleaved rounds (~25 min); writes preset_front.{csv,md}")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    ap.add_argument("--cycles-worker", help=argparse.SUPPRESS)
    ap.add_argument("--points", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(radiosity_worker(json.loads(a.worker), a.points, a.out)))
        return
    if a.cycles_worker is not None:
        cycles_worker([int(s) for s in a.cycles_worker.split(",") if s], a.out)
        return

    if a.presets:
        os.makedirs(RES_DIR, exist_ok=True)
        preset_front(load_reference(), a.repeat or 3, a.timeout)
        return
    t_start = time.perf_counter()
    if a.rebuild_references or not os.path.exists(REF_FILE):
        rebuild_reference(a.timeout * 2)
    if a.rebuild_references or not os.path.exists(RAYRAD_FILE):
        rebuild_rayrad_reference(a.timeout * 2)
    ref = load_reference()
    os.makedirs(RES_DIR, exist_ok=True)
    samples = [int(s) for s in a.samples.split(",")] if a.samples else \
        ([16, 64, 256] if a.quick else [16, 64, 256, 1024, 4096])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        pf = os.path.join(tmp, "points.npz")
        np.savez(pf, points=ref["points"], faces=ref["faces"])
        repeat = a.repeat or (1 if a.quick else 2)
        for scene_name, label, preset, ov in sweep(a.quick):
            spec = dict(scene=scene_name, preset=preset, settings=ov)
            try:
                runs = [spawn_radiosity(spec, pf if scene_name == "cornell" else None, a.timeout)
                        for _ in range(repeat)]
            except Exception as e:  # noqa: BLE001 - one failed configuration must not lose the study
                print(f"  {scene_name:9s} {label}: FAILED {str(e).strip().splitlines()[-1:]}", flush=True)
                continue
            r, face, pts = min(runs, key=lambda x: x[0]["seconds"])
            r["runs"] = repeat
            r["slowest_s"] = max(x[0]["seconds"] for x in runs)
            fr, fm = face_errors(scene_name, face, ref)
            row = dict(scene=scene_name, solver="radiosity", method=method_of(preset, ov), label=label,
                       preset=preset, overrides=json.dumps(ov), samples="", **r, face_rms=fr, face_max=fm)
            if scene_name == "cornell":
                row.update(point_errors(pts, ref["point"], ref["surf"]))
            elif scene_name == "ff":
                e = abs(pts[0].mean() - FF_CENTRED) / FF_CENTRED
                row.update(pt_nrms=e, pt_relrms=e, pt_max=e)
            rows.append(row)
            print(f"  {scene_name:9s} {label:45s} {r['seconds']:7.2f} s  face rms {fr:7.2%}  "
                  f"pt nRMS {row.get('pt_nrms', np.nan):7.2%}", flush=True)
    print(f"Cycles at {samples} samples ...", flush=True)
    cyc = spawn_cycles(samples, a.timeout * 3)
    if cyc["points"].shape != ref["points"].shape or not np.allclose(cyc["points"], ref["points"], atol=1e-6):
        raise SystemExit("the Cycles texel points differ from the reference's: run with --rebuild-references")
    top = cyc[f"v{cyc['samples'].max()}"]
    seen = ref["point"].sum(1) > 0
    for n, sec in zip(cyc["samples"], cyc["seconds"]):
        v = cyc[f"v{n}"]
        row = dict(scene="cornell", solver="cycles", method="cycles", label=f"cycles {n} samples", preset="",
                   overrides="", samples=int(n), seconds=float(sec), solve_s=float(sec), eval_s=0.0,
                   face_rms=np.nan, face_max=np.nan, **point_errors(v, ref["point"], ref["surf"]))
        # against Cycles' own bake at the most samples (free of the reference's error; noise of both)
        row["self_nrms"] = point_errors(v, top)["pt_nrms"] if n != cyc["samples"].max() else np.nan
        # per surface: mean of Cycles over mean of the reference (a bias shows here, noise averages out)
        row["ratios"] = {k: float(v[seen & (ref["surf"] == k)].sum() / ref["point"][seen & (ref["surf"] == k)].sum())
                         for k in SURFACES.values()}
        rows.append(row)
        print(f"  cycles {n:5d} samples {sec:7.1f} s  pt nRMS {row['pt_nrms']:.2%}", flush=True)
    elapsed = time.perf_counter() - t_start
    write_outputs(rows, ref, elapsed, a.quick)


def fit_cycles(cy):
    """err^2 = a/N + b^2 (noise + a floor: the reference's own error and texel-footprint averaging)."""
    N = np.array([r["samples"] for r in cy], float)
    e = np.array([r["pt_nrms"] for r in cy])
    A = np.stack([1 / N, np.ones_like(N)], 1)
    # relative residuals (weights 1/e^2): otherwise the 16-sample point decides the fit alone
    (a_, b2), *_ = np.linalg.lstsq(A / e[:, None] ** 2, np.ones_like(e), rcond=None)
    slope = np.polyfit(np.log(N), np.log(e), 1)[0]
    return max(a_, 0.0), max(b2, 0.0), slope


def write_outputs(rows, ref, elapsed, quick):
    cols = ["scene", "solver", "method", "label", "preset", "overrides", "samples", "patches", "elements", "shots",
            "rays", "solve_s", "eval_s", "seconds", "cpu_s", "runs", "slowest_s", "peak_mb", "residual", "converged", "refined", "face_rms",
            "face_max", "pt_nrms", "pt_relrms", "pt_max", "floor_nrms"]
    write_csv(os.path.join(RES_DIR, "accuracy_vs_time.csv"), rows, cols)
    meta = json.loads(str(ref["meta"]))
    corn = [r for r in rows if r["scene"] == "cornell"]
    rad = [r for r in corn if r["solver"] == "radiosity"]
    cy = sorted([r for r in corn if r["solver"] == "cycles"], key=lambda r: r["samples"])
    pct = lambda v: "" if v is None or (isinstance(v, float) and np.isnan(v)) else f"{v:.2%}"
    L = [f"# Accuracy against time{' (--quick smoke run)' if quick else ''}", "",
         f"`benchmarks/accuracy_vs_time.py{' --quick' if quick else ''}`, {time.strftime('%Y-%m-%d', time.gmtime())}, "
         f"{elapsed / 60:.1f} min on this machine (2 shared cores). Cornell reference: the 'reference' preset "
         f"({meta['elements']} elements, {meta['seconds']:.0f} s, made {meta['made']}; "
         f"benchmarks/references/README.md). Point metric: nRMS = RMS(ours - ref) / mean(ref) over "
         f"{len(ref['point'])} texel centres of the floor, back, red, green and ceiling lightmaps (64 texels/m). "
         "Time: radiosity solve + evaluation at those texels (the fastest of "
         f"{max([r.get('runs', 1) for r in rad] or [1])} runs, each in its own process); Cycles: its bake calls for "
         "those five objects (one run, CPU, 256 bounces, no clamping, light threshold 0, no denoising). "
         f"Code measured: {code_state()}.", ""]
    # time-to-error table
    a_, b2, slope = fit_cycles(cy) if len(cy) >= 2 else (np.nan, np.nan, np.nan)
    t_per_sample = np.mean([r["seconds"] / r["samples"] for r in cy[-2:]]) if cy else np.nan
    L += ["## Time to reach an error (Cornell box, point nRMS)", "",
          "| error | fastest radiosity settings | radiosity s | Cycles samples | Cycles s | Cycles / radiosity |",
          "|---|---|---|---|---|---|"]
    for lev in LEVELS:
        ok = [r for r in rad if r["pt_nrms"] <= lev]
        rb = min(ok, key=lambda r: r["seconds"]) if ok else None
        okc = [r for r in cy if r["pt_nrms"] <= lev]
        if okc:
            cb = okc[0]
            cs, ct = f"{cb['samples']} (measured {cb['pt_nrms']:.2%})", cb["seconds"]
        elif lev ** 2 > b2 and a_ > 0:
            n = a_ / (lev ** 2 - b2)
            cs, ct = f"~{n:,.0f} (extrapolated)", n * t_per_sample
        else:
            cs, ct = f"not reached (floor {np.sqrt(b2):.2%})", None
        rs = f"{rb['label']} ({rb['pt_nrms']:.2%})" if rb else "none measured"
        rt = rb["seconds"] if rb else None
        ratio = f"{ct / rt:.1f}x" if (rt and ct) else ""
        L.append(f"| {lev:.1%} | {rs} | {'' if rt is None else f'{rt:.1f}'} | {cs} | "
                 f"{'' if ct is None else f'{ct:.1f}'} | {ratio} |")
    L += ["", "## Cycles: does the error fall as 1/sqrt(samples)?", "",
          "| samples | seconds | point nRMS | nRMS x sqrt(samples) | bright relRMS | floor nRMS "
          f"| nRMS against Cycles {cy[-1]['samples'] if cy else ''} | that x sqrt(samples) |",
          "|---|---|---|---|---|---|---|---|"]
    for r in cy:
        sn = r.get("self_nrms", np.nan)
        sq = "" if np.isnan(sn) else f"{sn * np.sqrt(r['samples']):.3f}"
        L.append(f"| {r['samples']} | {r['seconds']:.1f} | {pct(r['pt_nrms'])} | {r['pt_nrms'] * np.sqrt(r['samples']):.3f} "
                 f"| {pct(r['pt_relrms'])} | {pct(r['floor_nrms'])} | {pct(sn)} | {sq} |")
    if cy:
        L += ["", f"Log-log slope of nRMS against samples: {slope:.2f} (1/sqrt: -0.50). Fit nRMS^2 = a/N + b^2: "
              f"noise a^0.5 = {np.sqrt(a_):.3f}, floor b = {np.sqrt(b2):.2%} (the reference's own error, "
              "Cycles' texel-footprint averaging against point values, and the blend vs the published geometry). "
              "The last column pair compares each bake with Cycles' own at the most samples: free of the "
              "reference, it shows the noise alone (expected x sqrt(N) constant while N << the top count).", "",
              "Per surface, mean of Cycles over mean of the reference (noise averages out; a bias stays):", "",
              "| samples | " + " | ".join(SURFACES.values()) + " |", "|---|" + "---|" * len(SURFACES)]
        for r in cy:
            L.append(f"| {r['samples']} | " + " | ".join(f"{r['ratios'][k]:.4f}" for k in SURFACES.values()) + " |")
    L += ["", "## Radiosity, Cornell box", "",
          "| settings | method | patches | elements | shots | rays | solve s | eval s | peak MB | face rms | face max "
          "| point nRMS | bright relRMS | bright max | floor nRMS |", "|" + "---|" * 15]
    front = {id(r) for m in ("hemicube", "raytrace", "montecarlo") for r in pareto([q for q in rad if q["method"] == m])}
    for r in sorted(rad, key=lambda r: r["seconds"]):
        L.append(f"| {r['label']}{' **(front)**' if id(r) in front else ''} | {r['method']} | {r['patches']} "
                 f"| {r['elements']} | {r['shots']} | {r['rays']:,} | {r['solve_s']:.2f} | {r['eval_s']:.2f} "
                 f"| {r['peak_mb']:.0f} | {pct(r['face_rms'])} | {pct(r['face_max'])} | {pct(r['pt_nrms'])} "
                 f"| {pct(r['pt_relrms'])} | {pct(r['pt_max'])} | {pct(r['floor_nrms'])} |")
    L += ["", "## Radiosity, scenes with closed-form answers", "",
          "cube05/cube09: docs/references.md 2.3 mesh-converged face averages; furnace09: B = E/(1-rho) = 10; "
          "rayrad: the seed's RAY_RAD room against a 'reference' preset solve (no closed form); "
          "ff: irradiance at the floor centre of the black cube = 0.2394564705 (docs/references.md 1(c)).", "",
          "| scene | settings | elements | shots | seconds | peak MB | face rms | face max | point error |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in [r for r in rows if r["scene"] != "cornell"]:
        L.append(f"| {r['scene']} | {r['label']} | {r['elements']} | {r['shots']} | {r['seconds']:.2f} "
                 f"| {r['peak_mb']:.0f} | {pct(r['face_rms'])} | {pct(r['face_max'])} | {pct(r.get('pt_nrms'))} |")
    L += ["", "![error against time](accuracy_vs_time.png)", ""]
    with open(os.path.join(RES_DIR, "accuracy_vs_time.md"), "w") as fh:
        fh.write("\n".join(L))
    groups = {}
    for m in ("hemicube", "raytrace", "montecarlo", "cycles"):
        rs = [r for r in corn if r["method"] == m]
        if rs:
            groups[m] = dict(all=[(r["seconds"], r["pt_nrms"]) for r in rs],
                             front=[(r["seconds"], r["pt_nrms"]) for r in pareto(rs)])
    try:
        plot(os.path.join(RES_DIR, "accuracy_vs_time.png"), groups,
             "Cornell box: point nRMS against wall time (log-log)")
    except Exception as e:  # noqa: BLE001
        print(f"plot skipped: {e}")
    print("\n".join(L))


if __name__ == "__main__":
    main()

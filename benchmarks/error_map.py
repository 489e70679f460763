"""Where does a solution's error lie (issue 6)? For uniform and refined meshes, the share of the squared
point error held by the worst 5 / 10 / 20 % of points, by each face's border strip, and by face.

Refinement can only pay several times if the error is concentrated and the indicator finds it there;
this table says how concentrated it is and whether refinement moved it.

    .venv/bin/python benchmarks/error_map.py                      # Cornell box (~2 min)
    .venv/bin/python benchmarks/error_map.py --scenes cornell,interior

Points, reference and error as benchmarks/refinement.py (point nRMS against the converged answer).
Border strip: points within BORDER of their face's edges in its plane (the Cornell set already skips
the outermost texels, the interior set keeps 2 cm off every edge).
Writes benchmarks/results/error_map.md."""
import argparse
import os
import tempfile
import time

import numpy as np

import refinement as rf
from tables import point_nrms

HERE = os.path.dirname(os.path.abspath(__file__))
BORDER = {"cornell": 0.05, "interior": 0.15}     # about one medium element (Cornell) / patch (interior)
CONFIGS = {
    "cornell": [dict(preset="draft"), dict(preset="medium"),
                dict(patch_fraction=1 / 12, elements_per_patch=1),
                dict(patch_fraction=1 / 12, elements_per_patch=2),
                dict(patch_fraction=1 / 12, elements_per_patch=1, refine=0.02, refine_levels=1),
                dict(patch_fraction=1 / 12, elements_per_patch=1, method="raytrace")],
    "interior": [dict(preset="draft"), dict(preset="medium"),
                 dict(patch_fraction=1 / 8, elements_per_patch=1),
                 dict(patch_fraction=1 / 8, elements_per_patch=1, refine=0.02, refine_levels=1)],
}


def border_distance(scene, pts, fids):
    """Distance from each point to the nearest edge of its own face (the face's polygon)."""
    out = np.full(len(pts), np.inf)
    for mesh in scene.meshes:
        for k, poly in enumerate(mesh.polygons):
            m = fids == mesh.first_face + k
            if not m.any():
                continue
            V = mesh.vertices[poly]
            for a, b in zip(V, np.roll(V, -1, axis=0)):
                e = b - a
                t = np.clip(((pts[m] - a) @ e) / max(e @ e, 1e-300), 0, 1)
                out[m] = np.minimum(out[m], np.linalg.norm(pts[m] - (a + t[:, None] * e), axis=1))
    return out


def face_names(name, scene):
    if name == "cornell":
        from radiosity_core.scenes import cornell_box
        return {f: k for k, v in cornell_box()[1].items() for f in v}
    return {}


def measure(name, tmp):
    import radiosity_core as rc
    scene, pts, fids, ref = rf.build(name, tmp)
    if ref is None:
        raise SystemExit(f"{name}: no reference (benchmarks/refinement.py --rebuild-references)")
    g = ref.sum(1)
    seen = g > 0
    near_border = border_distance(scene, pts, fids) < BORDER[name]
    names = face_names(name, scene)
    rows = []
    for cfg in CONFIGS[name]:
        kw = dict(cfg)
        t0 = time.perf_counter()
        r = rc.solve(scene, rc.Settings.preset(kw.pop("preset", "medium"), **kw))
        seconds = time.perf_counter() - t0
        v = r.radiance_at(pts, fids)
        e2 = ((v.sum(1) - g) ** 2)[seen]
        worst = np.cumsum(np.sort(e2)[::-1]) / e2.sum()
        n = len(e2)
        by_face = {}
        for f, q in zip(fids[seen], e2):
            key = names.get(int(f), "other")
            by_face[key] = by_face.get(key, 0.0) + q
        top = sorted(by_face.items(), key=lambda kv: -kv[1])[:3]
        rows.append(dict(
            config=", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in cfg.items()),
            elements=r.stats["elements"], seconds=seconds, nrms=point_nrms(v, ref),
            worst=[worst[max(0, int(n * p) - 1)] for p in (0.05, 0.10, 0.20)],
            border_points=near_border[seen].mean(), border_error=e2[near_border[seen]].sum() / e2.sum(),
            faces=", ".join(f"{k} {q / e2.sum():.0%}" for k, q in top) if names else ""))
        print(f"{name} {rows[-1]['config']}: nRMS {100 * rows[-1]['nrms']:.2f}%", flush=True)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="cornell")
    a = ap.parse_args()
    t0 = time.time()
    lines = ["# Where the error lies", "",
             f"`benchmarks/error_map.py --scenes {a.scenes}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. "
             "Share of the squared point error (RGB sum, against the converged reference) held by the worst "
             "5 / 10 / 20 % of points, by the points within the border strip of their face, and by the three "
             "faces holding most of it. Seconds: solve only.", ""]
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.scenes.split(","):
            rows = measure(name, tmp)
            lines += [f"## {name} (border strip {BORDER[name]} m)", "",
                      "| settings | elements | solve s | point nRMS | worst 5 % | worst 10 % | worst 20 % | border points | border error | faces |",
                      "|---|---|---|---|---|---|---|---|---|---|"]
            for r in rows:
                w = r["worst"]
                lines.append(f"| {r['config']} | {r['elements']:,} | {r['seconds']:.1f} | {100 * r['nrms']:.2f}% | "
                             f"{w[0]:.0%} | {w[1]:.0%} | {w[2]:.0%} | {r['border_points']:.0%} | {r['border_error']:.0%} | {r['faces']} |")
            lines.append("")
    lines.append(f"Run time {(time.time() - t0) / 60:.1f} min.")
    out = os.path.join(HERE, "results", "error_map.md")
    with open(out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()

"""Cycles at the scale benchmark's reference points (issue 15): the peer that radiosity is timed against.

    .venv/bin/python benchmarks/scale_cycles.py --scene real [--samples 16,64,256,1024] [--tessellate K]

The scene (benchmarks/scale_scenes.py) is put in bpy as one object (scale_scenes.to_bpy), and Cycles'
own diffuse bake (benchmarks/cycles_reference.py: direct + indirect + colour, 256 bounces, no clamping,
no denoising, no adaptive sampling) is evaluated AT the reference points of
benchmarks/references/scale_<scene>.npz: a probe object of one 4 mm triangle per point, 0.2 mm above
the point's surface and facing along its normal, invisible to every kind of ray (camera, diffuse,
glossy, transmission, volume, shadow: nothing else in the scene sees it), is baked on a UV map
'ScalePoints' in which probe k fills most of its own texel (every other texel in each direction).
Cycles jitters each sample uniformly over its texel's footprint whatever the pixel filter, so a texel
averages its probe's 4 mm (a UV map on the scene's own faces would average the whole face: tried
first, it read shadowed points 2-5x too bright). The baked value is outgoing radiance (albedo x diffuse light), what
Result.radiance_at returns.

Emitting faces emit from their front only (their back black, as radiosity_core's and the Radiance
reference's). Prints, per sample count, the seconds of the bake (Cycles' own scene sync and BVH build included,
measured around bpy.ops.object.bake) and the point nRMS against the Radiance reference
(benchmarks/tables.point_nrms), on --threads render threads (default 1: radiosity_core's solve runs
on one core too), and writes them as JSON (--json) for benchmarks/scale.py."""
import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
sys.path.insert(0, ROOT)

UV_NAME = "ScalePoints"


PROBE_SIZE = 0.004      # m: side of each probe triangle
PROBE_LIFT = 2e-4       # m: its height above the point's surface


def add_probes(points, normals, rho):
    """One small triangle per point (PROBE_SIZE across, PROBE_LIFT above the surface, facing along the
    normal), invisible to every ray (so it changes nothing in the scene), with a UV map in which
    probe k fills most of texel (2 (k % S), 2 (k // S)) of a 2S x 2S image. Returns (object, size, texel index)."""
    import bpy
    n = len(points)
    S = int(np.ceil(np.sqrt(n)))
    size = 2 * S
    t1 = np.cross(normals, np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(normals, t1)
    c = points + PROBE_LIFT * normals
    r = PROBE_SIZE / np.sqrt(3)
    ang = np.radians([90.0, 210.0, 330.0])
    V = np.stack([c + r * (np.cos(a) * t1 + np.sin(a) * t2) for a in ang], 1)     # (n,3,3), counter-clockwise
    me = bpy.data.meshes.new("probes")
    me.vertices.add(3 * n)
    me.vertices.foreach_set("co", V.astype(np.float32).ravel())
    me.loops.add(3 * n)
    me.loops.foreach_set("vertex_index", np.arange(3 * n, dtype=np.int32))
    me.polygons.add(n)
    me.polygons.foreach_set("loop_start", np.arange(0, 3 * n, 3, dtype=np.int32))
    uniq, inv = np.unique(np.round(rho, 6), return_inverse=True)
    for i, g in enumerate(uniq):
        mat = bpy.data.materials.new(f"probe{i}")
        mat.use_nodes = True
        nt = mat.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        sh = nt.nodes.new("ShaderNodeBsdfDiffuse")
        sh.inputs["Color"].default_value = (g, g, g, 1.0)
        nt.links.new(sh.outputs["BSDF"], out.inputs["Surface"])
        me.materials.append(mat)
    me.polygons.foreach_set("material_index", inv.astype(np.int32))
    me.update(calc_edges=True)
    me.shade_flat()
    k = np.arange(n)
    centre = (np.stack([2 * (k % S), 2 * (k // S)], 1) + 0.5) / size
    tri = np.array([[0.5, 0.9], [0.1, 0.1], [0.9, 0.1]]) / size - np.array([0.5, 0.35]) / size
    uv = centre[:, None, :] + tri[None]
    layer = me.uv_layers.new(name=UV_NAME)
    layer.data.foreach_set("uv", uv.astype(np.float32).ravel())
    ob = bpy.data.objects.new("probes", me)
    bpy.context.scene.collection.objects.link(ob)
    for flag in ("visible_diffuse", "visible_glossy", "visible_transmission",
                 "visible_volume_scatter", "visible_shadow"):
        setattr(ob, flag, False)
    used = (2 * (k // S)) * size + 2 * (k % S)
    return ob, size, used


def run(scene_name, samples, tessellate=0, seeds=(1,), threads=1):
    import bpy
    import addon  # noqa: F401  (lightmap_bake.set_linear for cycles_reference)
    import scale_scenes as ss
    from scale_reference import scene_by_name
    from cycles_reference import cycles_bake
    from tables import point_nrms
    ref = np.load(os.path.join(HERE, "references", f"scale_{scene_name}.npz"))
    scene = scene_by_name(scene_name)
    tri = ss.face_triangles(scene)
    faces, pts = ref["faces"], ref["points"]
    if tessellate:
        faces = ss.child_faces(tri, pts, faces, tessellate)
        scene = ss.tessellate(scene, tessellate)
        tri = ss.face_triangles(scene)
    t0 = time.perf_counter()
    ss.to_bpy(scene, "scale", single_object=True, one_sided_emitters=True)
    t_build = time.perf_counter() - t0
    ob, size, used = add_probes(pts, ref["normals"], ref["rho"])
    bs = bpy.context.scene
    bs.render.threads_mode = "FIXED"          # one core, as radiosity_core's solve (the machine is shared)
    bs.render.threads = threads
    ok = ref["clear"] if "clear" in ref.files else np.ones(len(pts), bool)   # scale_reference.clearance
    rows = []
    for n in samples:
        vals, secs = [], []
        for seed in seeds:
            px, dt = cycles_bake(ob, (size, size), n, seed, UV_NAME)
            vals.append(px[used])
            secs.append(dt)
        v = np.mean(vals, axis=0)[ok]
        g = ref["point"][ok]
        rows.append(dict(samples=n, seconds=float(np.mean(secs)), nrms=point_nrms(v, g),
                         nrms_each=[point_nrms(x[ok], g) for x in vals], mean_ratio=float(v.sum() / g.sum())))
        print(json.dumps(rows[-1]), flush=True)
    return dict(scene=scene_name, tessellate=tessellate, triangles=len(tri), points=int(ok.sum()),
                to_bpy_seconds=t_build, rows=rows, seeds=list(seeds))


def equal_error(rows, target):
    """Samples and seconds at which Cycles' point nRMS equals `target`: log-log interpolation between
    the bracketing sample counts, extrapolated past the last as nRMS ~ 1/sqrt(samples) (marked '>')."""
    n = np.array([r["samples"] for r in rows], float)
    e = np.array([r["nrms"] for r in rows])
    s = np.array([r["seconds"] for r in rows])
    if not np.isfinite(target):
        return None
    if target >= e[0]:
        return dict(samples=float(n[0]), seconds=float(s[0]), note="<=")
    for k in range(1, len(n)):
        if e[k] <= target <= e[k - 1]:
            f = np.log(target / e[k - 1]) / np.log(e[k] / e[k - 1])
            return dict(samples=float(np.exp(np.log(n[k - 1]) + f * np.log(n[k] / n[k - 1]))),
                        seconds=float(np.exp(np.log(s[k - 1]) + f * np.log(s[k] / s[k - 1]))), note="")
    N = n[-1] * (e[-1] / target) ** 2
    return dict(samples=float(N), seconds=float(s[-1] * N / n[-1]), note="extrapolated")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="real")
    ap.add_argument("--samples", default="16,64,256,1024")
    ap.add_argument("--tessellate", type=int, default=0)
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--threads", type=int, default=1, help="Cycles' render threads (default 1, as our solver)")
    ap.add_argument("--json", help="write the rows here")
    a = ap.parse_args()
    out = run(a.scene, [int(x) for x in a.samples.split(",")], a.tessellate, [int(x) for x in a.seeds.split(",")],
              a.threads)
    if a.json:
        with open(a.json, "w") as fh:
            json.dump(out, fh)


if __name__ == "__main__":
    main()

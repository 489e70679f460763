"""Radiance references at fixed points for the scale benchmark's scenes (issue 15).

    .venv/bin/python benchmarks/scale_reference.py --scene real            # the monastery (~? min)
    .venv/bin/python benchmarks/scale_reference.py --scene subset-16000    # a growth rung
    .venv/bin/python benchmarks/scale_reference.py --scene building        # the 1M-triangle building
    .venv/bin/python benchmarks/scale_reference.py --scene real --check    # the hand checks only

Points: N (default 300) points, area-weighted over the scene's faces with numpy's default_rng(SEED),
uniform in each triangle, at most one per face, on the front side (the side the face's normal points
to; every face of the real scene is two-sided, so its front is as good as its back). Points whose
front Radiance finds unlit (irradiance 0: buried in or under other geometry) are dropped and replaced
from the same stream until N are lit; a point closer than 1 cm to an edge of its triangle is
redrawn (an edge is where a neighbour's shadow or a contact line begins), and so is one with other
geometry within 1 cm along any of 512 front-hemisphere rays (clearance(): a face cutting through its
face there). References made before that test carry a `clear` mask instead (--mark-clearance).

Radiance (pyradiance 1.3.1): each face a polygon, a `plastic` of the face's grey reflectance with no
specular part (Lambertian; Radiance's surfaces are two-sided); radiosity_core's conventions in
Radiance's units:
- the sun of strength S (irradiance S on a surface facing it): a `light` of radiance S / Omega on a
  distant `source` of angle 0.5 deg toward -SUN_DIRECTION, Omega = 2 pi (1 - cos 0.25 deg) its solid
  angle, sampled at its centre (-dj 0: a point sun, as radiosity_core's angle 0);
- the uniform sky of radiance L: a `glow` L L L 0 on a `source` of 360 deg (the whole sphere, as
  radiosity_core's sky: a ray that escapes in any direction sees L), reached by the ambient rays only
  (a glow of radius 0 is no light source), as `gensky`'s skies are;
- emitting faces (the building's lamps): a `light` of their radiance with a black polygon 1e-6 m
  behind each (radiosity_core's emitters are one-sided); point lights of power P: a `light` sphere of
  radius 1 cm and radiance P / (4 pi^2 r^2) (irradiance P / (4 pi d^2) at normal incidence).
rtrace -I at each point (origin OFFSET = 1e-6 x the scene's extent above the surface along the
normal), as benchmarks/radiance_check.py drives it: a path tracer (-aa 0, -ad first-bounce samples,
one per deeper bounce, -ab bounces, no Russian roulette), R independent replicates (-u+), so the noise
is measured: the standard error of the replicate mean. Outgoing radiance = rho E / pi.

Writes benchmarks/references/scale_<scene>.npz (points, faces, normals, rho, point (N,3) outgoing
radiance, stderr, direct (-ab 0 outgoing radiance), irradiance (N,R,3), meta) and appends the scene's
section to benchmarks/references/scale_reference.md."""
import argparse
import json
import os
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import scale_scenes as ss  # noqa: E402

REFS = os.path.join(HERE, "references")
SEED = 15
EDGE_MARGIN = 0.01          # m
SUN_ANGLE = 0.5             # deg, Radiance's sun disc (sampled at its centre: -dj 0)


def scene_by_name(name):
    """(rc.Scene, corners (F,3,3), rho (F,), emitting (F,) bool) of a named scene."""
    if name == "real":
        scene = ss.real_scene()
    elif name.startswith("subset-"):
        scene = ss.real_subset(int(name.split("-")[1]))
    elif name.startswith("building"):
        n = int(name.split("-")[1]) if "-" in name else 1_000_000
        scene = ss.building(n)[0]
    else:
        raise SystemExit(f"unknown scene {name!r}")
    return scene


def face_arrays(scene):
    tri = ss.face_triangles(scene)
    mat = np.concatenate([m.material for m in scene.meshes])
    rho = np.array([scene.materials[i].reflectance[0] for i in range(len(scene.materials))])[mat]
    emit = np.array([scene.materials[i].emission[0] for i in range(len(scene.materials))])[mat]
    two = np.concatenate([np.full(len(m.polygons), m.two_sided) for m in scene.meshes])
    return tri, rho, emit, two


def normals_areas(tri):
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    a = np.linalg.norm(n, axis=1)
    return n / np.maximum(a, 1e-300)[:, None], 0.5 * a


def candidate_points(tri, weight, rng, k):
    """k faces drawn by weight, one uniform point in each; points within EDGE_MARGIN of an edge redrawn."""
    p = weight / weight.sum()
    faces = rng.choice(len(tri), size=k, p=p)
    out = np.empty((k, 3))
    for i, f in enumerate(faces):
        a, b, c = tri[f]
        for _ in range(50):
            r1, r2 = rng.random(2)
            s = np.sqrt(r1)
            lam = np.array([1 - s, s * (1 - r2), s * r2])
            x = lam @ tri[f]
            # distance to each edge: 2 area x barycentric / edge length
            A = 0.5 * np.linalg.norm(np.cross(b - a, c - a))
            L = np.array([np.linalg.norm(c - b), np.linalg.norm(a - c), np.linalg.norm(b - a)])
            if np.all(2 * A * lam / L > EDGE_MARGIN):
                break
        out[i] = x
    return faces, out


CLEAR_RAYS = 512


def clearance(tri, points, normals, offset, seed=0):
    """Distance (N,) from each point to the nearest geometry along CLEAR_RAYS random directions of its
    front hemisphere (Embree): a point on the line where another face cuts through its face reads ~0,
    and Radiance (an origin just off the surface) and a probe of finite size then see different halves
    of the hemisphere. Points with clearance under EDGE_MARGIN are not used."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    es = rtcs.EmbreeScene()
    TriangleMesh(es, tri.astype(np.float32))
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(CLEAR_RAYS, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    out = np.empty(len(points))
    for k, (p, n) in enumerate(zip(points, normals)):
        dk = np.where((d @ n)[:, None] < 0, -d, d)
        res = es.run(np.tile(p + offset * n, (len(dk), 1)).astype(np.float32), dk.astype(np.float32), output=1)
        t = np.where(res["primID"] >= 0, res["tfar"], np.inf)
        out[k] = float(t.min())
    return out


def mark_clearance(name):
    """Add `clear` (clearance >= EDGE_MARGIN) and `clearance` to an existing scale_<name>.npz."""
    path = os.path.join(REFS, f"scale_{name}.npz")
    ref = dict(np.load(path))
    scene = scene_by_name(name)
    tri = face_arrays(scene)[0]
    meta = json.loads(str(ref["meta"]))
    c = clearance(tri, ref["points"], ref["normals"], meta["offset_m"])
    ref["clearance"], ref["clear"] = c, c >= EDGE_MARGIN
    np.savez_compressed(path, **ref)
    bad = np.flatnonzero(c < EDGE_MARGIN)
    print(f"{name}: {len(bad)} of {len(c)} points within {EDGE_MARGIN} m of other geometry: "
          + ", ".join(f"{int(k)} ({c[k]:.1e} m)" for k in bad))
    return bad, c


def radiance_text(scene, tri, rho, emit, black_backs=True):
    """The scene as Radiance text, one polygon per face, grouped by material."""
    L = ["# benchmarks/scale_reference.py"]
    mats = {}
    n, area = normals_areas(tri)
    keep = area > 1e-12
    key = np.where(emit > 0, -emit, rho)
    for i, k in enumerate(np.unique(key[keep])):
        name = f"m{i}"
        mats[k] = name
        if k < 0:
            L.append(f"void light {name}\n0\n0\n3 {-k:.9g} {-k:.9g} {-k:.9g}")
        else:
            L.append(f"void plastic {name}\n0\n0\n5 {k:.9g} {k:.9g} {k:.9g} 0 0")
    L.append("void plastic black\n0\n0\n5 0 0 0 0 0")
    for k, name in mats.items():
        sel = np.flatnonzero(keep & (key == k))
        coords = tri[sel].reshape(len(sel), 9)
        body = "\n".join(f"{name} polygon f{f}\n0\n0\n9 " + " ".join(f"{c:.9g}" for c in row)
                         for f, row in zip(sel, coords))
        L.append(body)
        if k < 0 and black_backs:
            back = (tri[sel][:, ::-1] - 1e-6 * n[sel][:, None, :]).reshape(len(sel), 9)
            L.append("\n".join(f"black polygon b{f}\n0\n0\n9 " + " ".join(f"{c:.9g}" for c in row)
                               for f, row in zip(sel, back)))
    for s in scene.sun_lights:
        omega = 2 * np.pi * (1 - np.cos(np.radians(SUN_ANGLE / 2)))
        Ls = s.strength / omega
        d = -s.direction
        L.append(f"void light solar\n0\n0\n3 {Ls[0]:.9g} {Ls[1]:.9g} {Ls[2]:.9g}\n"
                 f"solar source sun\n0\n0\n4 {d[0]:.9g} {d[1]:.9g} {d[2]:.9g} {SUN_ANGLE}")
    if np.any(scene.sky > 0):
        k = scene.sky
        L.append(f"void glow skyglow\n0\n0\n4 {k[0]:.9g} {k[1]:.9g} {k[2]:.9g} 0\nskyglow source sky\n0\n0\n4 0 0 1 360")
    r = 0.01
    for i, pl in enumerate(scene.point_lights):
        Lp = pl.power / (4 * np.pi ** 2 * r * r)
        L.append(f"void light pl{i}\n0\n0\n3 {Lp[0]:.9g} {Lp[1]:.9g} {Lp[2]:.9g}\n"
                 f"pl{i} sphere ps{i}\n0\n0\n4 {pl.position[0]:.9g} {pl.position[1]:.9g} {pl.position[2]:.9g} {r}")
    return "\n".join(L) + "\n"


def params(ad, ab, dj):
    return ["-aa", "0", "-ad", str(ad), "-as", "0", "-ab", str(ab), "-av", "0", "0", "0", "-aw", "0",
            "-lr", str(ab + 8), "-lw", "1e-12", "-ds", "0.05", "-dj", str(dj), "-dc", "1", "-dt", "0", "-dr", "0",
            "-dp", "0", "-st", "1", "-ss", "0", "-u+"]


def rtrace(octree, points, normals, offset, ad, ab, replicates, nproc, dj):
    import pyradiance as pr
    org = points + offset * normals
    rays = np.repeat(np.concatenate([org, normals], 1), replicates, 0)
    text = "\n".join(" ".join(f"{c:.9g}" for c in r) for r in rays).encode() + b"\n"
    t0 = time.perf_counter()
    out = pr.rtrace(text, octree, header=False, irradiance=True, outform="a", nproc=nproc, params=params(ad, ab, dj))
    return np.array(out.split(), float).reshape(len(points), replicates, 3), time.perf_counter() - t0


def build_octree(scene, tri, rho, emit, tmp):
    import pyradiance as pr
    rad = os.path.join(tmp, "scene.rad")
    with open(rad, "w") as fh:
        fh.write(radiance_text(scene, tri, rho, emit))
    octree = os.path.join(tmp, "scene.oct")
    with open(octree, "wb") as fh:
        fh.write(pr.oconv(rad, warning=False))
    return octree


def hand_check(scene, tri, rho, emit, n, rng, tmp, nproc):
    """A few open, up-facing, sunlit points: Radiance with every surface black at -ab 1 (direct sun + the
    sky through the ambient rays) against S cos(theta) x (sun visible) + pi L x (cosine-weighted sky
    fraction), the visibility and fraction cast here with Embree (4096 stratified cosine rays)."""
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
    octree = build_octree(scene, tri, np.zeros_like(rho), emit, tmp)
    nrm, area = normals_areas(tri)
    up = np.flatnonzero((nrm[:, 2] > 0.99) & (area > 1.0))
    faces = rng.choice(up, size=min(40, len(up)), replace=False)
    pts = tri[faces].mean(axis=1)
    es = rtcs.EmbreeScene()
    TriangleMesh(es, tri.astype(np.float32))
    ext = float(np.linalg.norm(tri.reshape(-1, 3).max(0) - tri.reshape(-1, 3).min(0)))
    off = 1e-6 * ext
    sun = scene.sun_lights[0]
    to_sun = -sun.direction
    vis = es.run((pts + 10 * off * nrm[faces]).astype(np.float32), np.tile(to_sun, (len(pts), 1)).astype(np.float32)) < 0
    m = 64
    i, j = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    u1, u2 = ((i.ravel() + 0.5) / m), ((j.ravel() + 0.5) / m)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    local = np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(1 - u1)], 1)     # cosine-weighted, z up
    frac = np.empty(len(pts))
    for k, p in enumerate(pts):
        nk = nrm[faces[k]]
        t1 = np.cross(nk, [1.0, 0, 0] if abs(nk[0]) < 0.9 else [0, 1.0, 0])
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(nk, t1)
        d = local[:, :1] * t1 + local[:, 1:2] * t2 + local[:, 2:3] * nk
        o = np.tile(p + 10 * off * nk, (len(d), 1))
        frac[k] = float(np.mean(es.run(o.astype(np.float32), d.astype(np.float32)) < 0))
    cos = nrm[faces] @ to_sun
    hand = sun.strength[0] * cos * vis + np.pi * scene.sky[0] * frac
    E, _ = rtrace(octree, pts, nrm[faces], off, 4096, 1, 1, nproc, 0)
    E0, _ = rtrace(octree, pts, nrm[faces], off, 1, 0, 1, nproc, 0)
    order = np.argsort(-frac)[:n]
    rows = []
    for k in order:
        rows.append(dict(point=pts[k].round(3).tolist(), cos=float(cos[k]), sun_visible=bool(vis[k]), sky_fraction=float(frac[k]),
                         hand=float(hand[k]), radiance_ab1=float(E[k, 0].mean()),
                         hand_sun=float(sun.strength[0] * cos[k] * vis[k]), radiance_ab0=float(E0[k, 0].mean())))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="real")
    ap.add_argument("--points", type=int, default=300)
    ap.add_argument("--ad", type=int, default=4096)
    ap.add_argument("--ab", type=int, default=12)
    ap.add_argument("--replicates", type=int, default=4)
    ap.add_argument("--nproc", type=int, default=1)
    ap.add_argument("--check", action="store_true", help="the hand checks only")
    ap.add_argument("--mark-clearance", action="store_true", help="add the clearance mask to an existing npz")
    ap.add_argument("--quick", action="store_true", help="30 points, -ad 128: a smoke run, nothing written")
    a = ap.parse_args()
    if a.quick:
        a.points, a.ad = 30, 128
    if a.mark_clearance:
        bad, c = mark_clearance(a.scene)
        with open(os.path.join(REFS, "scale_reference.md"), "a") as fh:
            fh.write(f"`--mark-clearance` on scale_{a.scene}.npz ({time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}): "
                     f"{len(bad)} of {len(c)} points lie within {EDGE_MARGIN} m of other geometry along some of "
                     f"{CLEAR_RAYS} front-hemisphere rays (on a line where another face cuts through theirs: Radiance "
                     f"and a finite probe see different halves there); `clear` marks the others, which the scorers "
                     f"use. Points: {', '.join(str(int(k)) for k in bad) or 'none'}.\n\n")
        return
    scene = scene_by_name(a.scene)
    tri, rho, emit, two = face_arrays(scene)
    nrm, area = normals_areas(tri)
    ext = float(np.linalg.norm(tri.reshape(-1, 3).max(0) - tri.reshape(-1, 3).min(0)))
    offset = 1e-6 * ext
    rng = np.random.default_rng(SEED)
    made = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with tempfile.TemporaryDirectory() as tmp:
        if a.check:
            rows = hand_check(scene, tri, rho, emit, 3, np.random.default_rng(SEED), tmp, a.nproc)
            for r in rows:
                print(json.dumps(r))
            return rows
        t0 = time.perf_counter()
        octree = build_octree(scene, tri, rho, emit, tmp)
        t_oct = time.perf_counter() - t0
        weight = np.where(emit > 0, 0.0, area)
        faces, pts = np.zeros(0, np.int64), np.zeros((0, 3))
        Es, E0s, seconds, tried = [], [], 0.0, 0
        while len(faces) < a.points and tried < 20 * a.points:
            k = 2 * (a.points - len(faces)) + 8
            f, p = candidate_points(tri, weight, rng, k)
            tried += k
            _, first = np.unique(f, return_index=True)
            fresh = np.sort(first)
            fresh = fresh[~np.isin(f[fresh], faces)]
            f, p = f[fresh], p[fresh]
            ok = clearance(tri, p, nrm[f], offset) >= EDGE_MARGIN       # not on a line where another face cuts
            f, p = f[ok], p[ok]
            # lit at all? (-ab 1 with few samples: a buried point reads 0)
            probe, _ = rtrace(octree, p, nrm[f], offset, 16, 1, 1, a.nproc, 0)
            lit = probe[:, 0].sum(1) > 0
            f, p = f[lit][:a.points - len(faces)], p[lit][:a.points - len(faces)]
            E, dt = rtrace(octree, p, nrm[f], offset, a.ad, a.ab, a.replicates, a.nproc, 0 if scene.sun_lights else 0.9)
            E0, dt0 = rtrace(octree, p, nrm[f], offset, 1, 0, a.replicates, a.nproc, 0 if scene.sun_lights else 0.9)
            seconds += dt + dt0
            faces, pts = np.concatenate([faces, f]), np.concatenate([pts, p])
            Es.append(E)
            E0s.append(E0)
            print(f"{len(faces)} points, {seconds:.0f} s of rtrace", flush=True)
        check = hand_check(scene, tri, rho, emit, 3, np.random.default_rng(SEED), tmp, a.nproc) if scene.sun_lights else []
    E, E0 = np.concatenate(Es), np.concatenate(E0s)
    r = rho[faces][:, None, None]
    L = r * E / np.pi
    point = L.mean(1)
    stderr = L.sum(2).std(1, ddof=1) / np.sqrt(a.replicates) if a.replicates > 1 else np.full(len(point), np.nan)
    direct = (r * E0 / np.pi).mean(1)
    nrms_noise = float(np.sqrt(np.mean(stderr ** 2)) / point.sum(1).mean())
    meta = dict(scene=a.scene, triangles=len(tri), points=len(faces), ad=a.ad, ab=a.ab, replicates=a.replicates,
                params=" ".join(params(a.ad, a.ab, 0 if scene.sun_lights else 0.9)), seconds=seconds, octree_seconds=t_oct, offset_m=offset,
                seed=SEED, made=made, noise_nrms=nrms_noise, direct_share=float(direct.sum() / point.sum()),
                hand_check=check)
    print(json.dumps({k: v for k, v in meta.items() if k != "hand_check"}))
    for c in check:
        print(json.dumps(c))
    if a.quick:
        return
    np.savez_compressed(os.path.join(REFS, f"scale_{a.scene}.npz"), points=pts, faces=faces, normals=nrm[faces],
                        rho=rho[faces], point=point, stderr=stderr, direct=direct, irradiance=E, meta=json.dumps(meta))
    md = os.path.join(REFS, "scale_reference.md")
    head = not os.path.exists(md)
    with open(md, "a") as fh:
        if head:
            fh.write("# Radiance references of the scale benchmark (benchmarks/scale_reference.py)\n\n"
                     "How they are made: the docstring of benchmarks/scale_reference.py (points, units, rtrace "
                     "parameters). Each section below is one `scale_<scene>.npz`; a later run of the same scene "
                     "replaces the file and adds a section.\n\n")
        fh.write(f"## scale_{a.scene}.npz ({made})\n\n"
                 f"`benchmarks/scale_reference.py --scene {a.scene}`: {len(tri):,} triangles, {len(faces)} points "
                 f"(seed {SEED}), rtrace {meta['params']}, {a.replicates} replicates, {seconds / 60:.1f} min of rtrace on "
                 f"{a.nproc} core(s) (oconv {t_oct:.0f} s). Radiance's noise on these points: nRMS {nrms_noise:.2%} "
                 f"(RMS standard error of the replicate mean / mean radiance). Direct light (-ab 0) is "
                 f"{meta['direct_share']:.1%} of the total. Offset {offset:.2g} m.\n\n")
        if check:
            fh.write("Hand check (open up-facing sunlit points, every surface black, -ab 1 -ad 4096): irradiance = "
                     "S cos + pi L x sky fraction, the sun's visibility and the cosine-weighted sky fraction cast with "
                     "Embree (64 x 64 stratified rays):\n\n"
                     "| point (m) | cos | sun seen | sky fraction | S cos + pi L f | Radiance -ab 1 | S cos (seen) | "
                     "Radiance -ab 0 |\n|---|---|---|---|---|---|---|---|\n")
            for c in check:
                fh.write(f"| {c['point']} | {c['cos']:.4f} | {c['sun_visible']} | {c['sky_fraction']:.4f} | "
                         f"{c['hand']:.4f} | {c['radiance_ab1']:.4f} | {c['hand_sun']:.4f} | {c['radiance_ab0']:.4f} |\n")
            fh.write("\n")


if __name__ == "__main__":
    main()

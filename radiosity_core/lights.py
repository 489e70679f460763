"""Direct light from point, spot and sun lights and from a uniform sky, evaluated at receiver points
with shadow rays (shot from the source, so no hemi-cube aliasing).

Cycles' conventions (docs/conventions.md): a point or spot light of power P gives irradiance P/(4 pi d^2) at
normal incidence, a spot is cut off outside its cone (smoothed by its blend) and not brighter inside;
a sun of strength S gives irradiance S on a surface facing it."""
import numpy as np

from . import hemicube

SKY_TURN = 0.2   # rad (11.5 deg): window edges along the axes then cross pixel rows at a generic angle, so
                 # their partly covered pixels do not all err alike (docs/method.md, 'Known limits')


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def point_irradiance(model, light, points, normals, offsets):
    """Irradiance (N,3) from one point or spot light at receiver points on their surfaces; shadow
    rays leave from points + offsets."""
    v = light["position"] - points
    d2 = np.einsum("ij,ij->i", v, v)
    dist = np.sqrt(d2)
    cos = np.einsum("ij,ij->i", v, normals) / np.maximum(dist, 1e-300)
    g = np.where(cos > 0, cos / np.maximum(d2, 1e-300), 0.0)
    if light["direction"] is not None:
        c = -(v @ light["direction"]) / np.maximum(dist, 1e-300)
        ch, blend = light["cos_half"], light["blend"]
        if blend > 0:
            g = g * _smoothstep((c - ch) / ((1 - ch) * blend))
        else:
            g = g * (c > ch)
    rays = 0
    lit = np.flatnonzero(g > 0)
    through = np.zeros((len(points), 3))    # per band: window panes between tint and dim the light
    if lit.size and not model.occlusion:
        through[lit] = 1.0      # a convex room with the lamp inside: nothing can block it, no ray
    elif lit.size:
        o = points[lit] + offsets[lit]
        through[lit] = model.caster.through(o, light["position"] - o, np.full(lit.size, 1 - 1e-6))
        rays = lit.size
    return g[:, None] * light["intensity"][None, :] * through, rays


def sun_irradiance(model, sun, points, normals, offsets):
    to_sun = -sun["direction"]
    g = np.maximum(normals @ to_sun, 0.0)
    lit = np.flatnonzero(g > 0)
    caster = model.caster
    if lit.size and not caster.transmissive:
        # an opaque scene: one occlusion query per lit point, the light a cosine times a flag
        o = points[lit] + offsets[lit]
        g[lit[caster.occluded(o, np.broadcast_to(to_sun, (lit.size, 3)).copy(), np.full(lit.size, np.inf))]] = 0.0
        return g[:, None] * sun["strength"][None, :], lit.size
    through = np.zeros((len(points), 3))
    if lit.size:
        through[lit] = caster.through(points[lit] + offsets[lit], np.broadcast_to(to_sun, (lit.size, 3)).copy(),
                                      np.full(lit.size, np.inf))
    return g[:, None] * sun["strength"][None, :] * through, lit.size


SKY_RAY_BUDGET = 48_000_000   # sky rays for one set of points; more points get coarser hemi-cubes
# where the final gather looks at the sky itself from every output point, the elements' view of it
# only feeds the light they reflect, which each gather averages over the many elements it sees
SKY_RAY_BUDGET_GATHERED = 12_000_000


def sky_open_fraction(model, points, normals, offsets, resolution=None, total=None, budget=SKY_RAY_BUDGET):
    """Cosine-weighted fraction (N,3) of each point's hemisphere that sees the sky (a coarse
    hemi-cube), per band: sky seen through a window pane counts its transmittance. Over
    SKY_RAY_BUDGET rays (a scene of 10^5-10^6 small elements) each point gets a coarser hemi-cube,
    turned about its normal by an angle of its own position, so that neighbours' pixel errors do not
    all fall alike and average out where the elements are interpolated. total: the number of
    points of which these are a slice (the budget is the whole set's); budget: the sky rays for
    that whole set."""
    R = resolution or model.settings.sky_resolution
    n = max(total or len(points), 1)
    jitter = n * 3 * R * R > budget
    if jitter:
        R = max(4, int(np.sqrt(budget / (3 * n))) // 2 * 2)
    d, w, _ = hemicube.table(R)
    # the table's azimuths include the axes and diagonals, and element centres lie on the axes and
    # diagonals of their grids: turned, no ray runs exactly along a seam where two faces' element
    # grids meet without shared vertices (sky would slip through such cracks into a closed room)
    c, s_ = np.cos(SKY_TURN), np.sin(SKY_TURN)
    d = np.stack([c * d[:, 0] - s_ * d[:, 1], s_ * d[:, 0] + c * d[:, 1], d[:, 2]], axis=1)
    K = len(d)
    out = np.empty((len(points), 3))
    rays = 0
    for s in range(0, len(points), 8192):
        P, N = points[s:s + 8192] + offsets[s:s + 8192], normals[s:s + 8192]
        a = np.where(np.abs(N[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        t1 = np.cross(N, a)
        t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
        t2 = np.cross(N, t1)
        if jitter:
            phi = 2 * np.pi * np.modf(np.abs(np.sin(P @ np.array([12.9898, 78.233, 37.719]) * 1e3)) * 43758.5453)[0]
            c_, s2 = np.cos(phi)[:, None], np.sin(phi)[:, None]
            t1, t2 = c_ * t1 + s2 * t2, c_ * t2 - s2 * t1
        dirs = d[None, :, 0:1] * t1[:, None] + d[None, :, 1:2] * t2[:, None] + d[None, :, 2:3] * N[:, None]
        o = np.repeat(P, K, axis=0)
        dirs = dirs.reshape(-1, 3)
        tri, dist = model.caster.intersect(o, dirs)
        rays += len(o)
        _, escape = model.caster.follow(o, dirs, tri, dist)    # (n,3): 1 open, panes' product, 0 blocked
        out[s:s + 8192] = np.einsum("nkc,k->nc", escape.reshape(len(P), K, 3), w)
    return out, rays


def lamp_irradiance(model, points, normals, offsets):
    """Irradiance (N,3) at receiver points from all point/spot and sun lights (shadow rays)."""
    lamps = np.zeros((len(points), 3))
    for L in model.lights["point"]:
        lamps += point_irradiance(model, L, points, normals, offsets)[0]
    for S in model.lights["sun"]:
        lamps += sun_irradiance(model, S, points, normals, offsets)[0]
    return lamps


def lamp_and_sky_irradiance(model, points, normals, offsets, total=None, sky_budget=SKY_RAY_BUDGET):
    """Irradiance (N,3) at receiver points from the point/spot and sun lights, and (N,3) from the
    sky (None without one): what the solver's lights stage delivers, and refinement re-evaluates."""
    lamps = lamp_irradiance(model, points, normals, offsets)
    sky = None
    if np.any(model.sky > 0):
        open_frac, _ = sky_open_fraction(model, points, normals, offsets, total=total, budget=sky_budget)
        sky = np.pi * model.sky[None, :] * open_frac
    return lamps, sky

"""Adaptive refinement (Cohen et al. 1986; Baum et al. 1991) of a converged solution.

What a user sees between sample points is the smoothly interpolated part of the light: direct light
from emitters and lights is re-evaluated exactly at every point (Result.evaluate), but indirect light
and skylight are reconstructed from element values through shared corner values. So elements are
subdivided where that reconstruction departs from the element's own value by more than
`settings.refine` of the scene's mean radiance (the corner spread, in the units the point nRMS counts):
beside contact lines and in corners, where the window's skylight ends, near bright surfaces. Flat,
evenly lit walls stay coarse. Up to settings.refine_levels passes, each halving the elements of the
patches still flagged, so the finest elements gather where the light changes fastest.

Contact lines (contact.py) are flagged by geometry, in settings.contact_refine passes whatever
`refine` is: the corner spread cannot see them. A shelf hides the ceiling from the wall under it
within a few centimetres, and draft's 0.4 m element continues a straight profile through its own
mean and its inner corners, which is self-consistent but too bright at the line; one pass of
refinement removes most of that (docs/method.md, 'Contact lines';
tests/core/hard_cases/test_02_contact.py).

Patches, their rows and every flux already shot stay as they are (nothing restarts). Each pass gives
the children of a refined element:
  - direct light from emitting patches: the parent's received flux, split by the children's own
    exact factors (Lambert with shadow rays) to the emitters, so the parent's sum is untouched;
  - incoming reflected light: gathered at each child from every patch that shot reflected light,
    with exact factors (the parent's value was a hemi-cube pixel count, noisy for small elements);
    the difference to the parent's share is booked like the sky's below;
  - skylight and point/sun light: their own value, evaluated at the child (the parent's one sample
    was a poor integral across a shadow edge); the difference to the parent's share is light that
    entered the scene, so it is added to `emitted`, and what the children reflect of it beyond
    their parent's share is booked as absorbed (its further bounces, second order, are not shot)."""
import threading

import numpy as np

from . import lights, near_field
from .errors import Cancelled
from .formfactors import FormFactors, per_band
from .grid import PointGrid, points_on_segments
from .contact import LINE_TOL
from .interpolation import CornerValues, locate
from .mesh import patch_sizes
from .model import Model
from .stages import Stages, run

SKY_RAYS_PER_STEP = 2 ** 18   # sky rays one step of re-evaluating the children's light casts
THREAD_POLL = 0.02       # seconds a step waits at a time for the finer model's setup
# shares of a pass's time, for its progress: the finer model, then the gather (the rest: lights)
MODEL_SHARE, GATHER_SHARE = 0.1, 0.8
# shooters x children up to which every shooter's light is gathered at the children exactly (it
# bounds the gather's shadow rays); beyond, the near shooters' only (docs/scale.md)
EXACT_GATHER_PAIRS = 8_000_000


def indicator(d, area, interpolated, radiance):
    """Per element: how far the corners' interpolated values depart from its own value (largest over
    corners, RGB sum), relative to the scene's area-mean radiance (RGB sum)."""
    cv = CornerValues(d, area, interpolated).cv.sum(axis=2)
    own = interpolated.sum(axis=1)
    spread = np.abs(cv - own[:, None]).max(axis=1)
    alive = area > 0
    mean = float(np.average(radiance[alive].sum(axis=1), weights=area[alive])) if alive.any() else 0.0
    return np.where(alive, spread / max(mean, 1e-300), 0.0)


def on_contact_line(d, area):
    """Per element: does a receiving element have a corner on a contact line, on either side of it
    (the surface that is cut, as the wall under a shelf, and the one that cuts it, as the shelf's
    underside: both meet at a concave corner)?"""
    ncorner = np.where(d.e_nv == 4, 4, 3)
    ce, ck = np.nonzero(np.arange(4)[None, :] < ncorner[:, None])
    out = np.zeros(len(d.e_area), bool)
    if len(d.contact_lines):
        a = np.array([line[1] for line in d.contact_lines])
        b = np.array([line[2] for line in d.contact_lines])
        _, hit = points_on_segments(d.e_verts[ce, ck], a, b, LINE_TOL)
        out[ce[hit]] = True
    return out & (area > 0)


def contact_children(d, area, passes):
    """How many elements `passes` contact-refinement passes will make: each pass flags the same
    patches (those with an element on a contact line) and quarters their elements again."""
    if passes <= 0 or not len(d.contact_lines):
        return 0
    flagged = np.unique(d.e_patch[on_contact_line(d, area)])
    n = int(np.isin(d.e_patch, flagged).sum())
    return sum(n * 4 ** k for k in range(1, passes + 1))


def refine(solver, scene, backend, levels=None):
    """Subdivide fast-changing elements of a converged solver in place: the patches whose light
    varies fast in up to `levels` passes (default settings.refine_levels, when settings.refine > 0),
    the patches along contact lines in settings.contact_refine passes; elements of patches flagged in
    every pass get 2^passes x finer. Returns the number of patches refined (at least once)."""
    return run(iter_refine(solver, scene, backend, levels))


def iter_refine(solver, scene, backend, levels=None):
    """refine() in steps: a generator that yields (the fraction of the refinement done, an estimate)
    between bounded pieces of work and returns the number of patches refined. The solver changes only
    at the end of each pass, all at once, so between two steps it is either as before the pass or as
    after it (a cancelled refinement leaves a consistent solution, never half-refined arrays)."""
    s = solver.settings
    by_light = (s.refine_levels if levels is None else levels) if s.refine > 0 else 0
    passes = max(by_light, s.contact_refine)
    refined = set()
    for k in range(passes):
        flagged = yield from _iter_refine_once(solver, scene, backend, k < by_light, k < s.contact_refine,
                                               lambda f, k=k: (k + f) / passes)
        if not flagged.size:
            break
        refined.update(flagged.tolist())
        solver.refined_patches = len(refined)
    return len(refined)


def _flagged(solver, by_light, at_contacts):
    """The patches to refine: where the reconstruction departs from the element values by more
    than settings.refine, and/or those with an element on a contact line."""
    d0 = solver.model.disc
    flags = np.zeros(len(d0.e_area), bool)
    if by_light:
        res = solver.result()
        # res._indirect is what is reconstructed between points
        flags |= indicator(d0, solver.area, res._indirect, res.element_radiance) > solver.settings.refine
    if at_contacts:
        flags |= on_contact_line(d0, solver.area)
    return np.unique(d0.e_patch[flags])


def _on_thread(work):
    """Run work() on a thread of its own, yielding while it runs (the finer model's setup is one
    call of seconds on a large scene); returns its value or raises its exception."""
    box = {}

    def target():
        try:
            box["value"] = work()
        except BaseException as e:  # noqa: BLE001  (raised again in the generator)
            box["error"] = e

    t = threading.Thread(target=target, name="radiosity-refine-setup", daemon=True)
    t.start()
    while t.is_alive():
        yield
        t.join(THREAD_POLL)
    if "error" in box:
        raise box["error"]
    return box["value"]


def _finer_model(solver, scene, backend, pm):
    """The model with patch sizes pm (None where the pass must stop), its buried points and form
    factors: (m1, ff1). Runs off the solver's thread: it reads the solver's settings and model only."""
    s, m0, d0 = solver.settings, solver.model, solver.model.disc
    # a cancel stops it at its next stage report (the pass is dropped either way)
    stages = Stages(lambda p: not solver.cancelled)
    m1 = Model(scene, s, backend, patch_m=pm, stages=stages)
    # what was said about the scene (by the mesher, the solver) stays said: the finer model would
    # repeat only the mesher's part
    m1.warnings, m1.occlusion = m0.warnings, m0.occlusion
    d1 = m1.disc
    if len(d1.p_area) != len(d0.p_area):
        return None   # the patch structure must not change (it never does: only elements subdivide)
    if len(d1.e_area) > s.max_elements:
        m0.warnings.append(f"refinement stopped: {len(d1.e_area):,} elements would exceed max_elements "
                           f"({s.max_elements:,}); {len(d0.e_area):,} kept")
        return None
    if solver.occlusion:
        m1.classify_buried(stages=stages)
    return m1, FormFactors(m1)


def _iter_refine_once(solver, scene, backend, by_light=True, at_contacts=False, overall=lambda f: f):
    """One pass, in steps (yields overall(fraction of the pass done)); returns the patches refined.
    Everything is computed aside and given to the solver in one piece at the end."""
    s = solver.settings
    m0, d0 = solver.model, solver.model.disc
    flagged = _flagged(solver, by_light, at_contacts)
    if flagged.size == 0:
        return flagged
    # each flagged element becomes four: a pass that cannot fit is refused before the finer model
    # is built (the setup of a scene's worth of elements, for nothing)
    planned = len(d0.e_area) + 3 * int(np.isin(d0.e_patch, flagged).sum())
    if planned > s.max_elements:
        m0.warnings.append(f"refinement stopped: about {planned:,} elements would exceed max_elements "
                           f"({s.max_elements:,}); {len(d0.e_area):,} kept")
        return flagged[:0]
    yield overall(0.0)
    pm = patch_sizes(d0)
    pm[flagged] *= 2
    try:
        finer = yield from _on_thread(lambda: _finer_model(solver, scene, backend, pm))
    except Cancelled:
        if solver.cancelled:
            return flagged[:0]
        raise
    if finer is None:
        return flagged[:0]
    m1, ff1 = finer
    yield overall(MODEL_SHARE)
    d1 = m1.disc
    E1, nb = len(d1.e_area), solver.bands
    # each new element's parent: the old element under its centroid, same face and side
    parent = np.full(E1, -1)
    for side in (1, -1):
        sel = np.flatnonzero(d1.e_side == side)
        if sel.size:
            parent[sel], _ = locate(d0, d1.e_centroid[sel], d1.e_face[sel], side, m0.face_count)
    area1 = ff1.area
    kids = np.flatnonzero(np.isin(d1.e_patch, flagged) & (parent >= 0) & (area1 > 0))
    by_area = np.repeat(area1[:, None], nb, axis=1).astype(float)
    # the received flux in parts: from emitting patches (direct, exact rows), from point/sun lights
    # (direct) and from the sky (evaluated at each element's point, as the lights stage did), and the
    # rest (reflected light); plus the extrapolated tail the accelerated solve added to the outgoing
    parents = np.unique(parent[kids])
    yield overall(MODEL_SHARE)
    lamps0, sky0 = yield from _iter_light_flux(solver, m0, solver.ff, parents)
    lamps0 = np.minimum(lamps0, solver.received_direct)
    emitter0 = solver.received_direct - lamps0
    sky0 = np.minimum(sky0, solver.received - solver.received_direct)
    rest0 = solver.received - solver.received_direct - sky0
    emit0 = np.pi * m0.emit[:, :nb] * solver.area[:, None]
    tail0 = np.maximum(solver.total - emit0 - solver.rho * solver.received, 0.0)
    w_dir, w_ind = by_area.copy(), by_area.copy()
    shot_elements = solver.shot_elements
    if shot_elements is not None:
        shot_elements = _redistribute(shot_elements, parent, by_area, area1)
    if kids.size:
        w_dir[kids] = (yield from _iter_emitter_weights(solver, m1, ff1, kids)) * area1[kids, None]
        # the children's reflected light gathered anew with exact factors: the parent's share came
        # from hemi-cube pixel counts, and the finer the element the more of a coin toss that is
        # (docs/method.md, 'Contact lines')
        gathered = yield from _iter_gathered_irradiance(solver, m1, ff1, kids, parent, rest0, shot_elements,
                                                        lambda f: overall(MODEL_SHARE + GATHER_SHARE * f))
        w_ind[kids] = gathered * area1[kids, None]
    emitter1 = _redistribute(emitter0, parent, w_dir, area1)
    rest1 = _redistribute(rest0, parent, w_ind, area1)
    tail1 = _redistribute(tail0, parent, w_ind, area1)
    g = None
    if kids.size:
        # what the gather finds beyond the parents' share is light that entered and was absorbed, as
        # for the sky below (a few 1e-4 of the emitted light)
        g = (w_ind[kids] - rest1[kids]).sum(axis=0)
        rest1[kids] = w_ind[kids]
    unsent1 = _redistribute(solver.unsent, parent, by_area, area1)
    # lights and sky: each child its own value (the others keep their parent's)
    lamps1 = _redistribute(lamps0, parent, by_area, area1)
    sky1 = _redistribute(sky0, parent, by_area, area1)
    gain = None
    if kids.size:
        yield overall(MODEL_SHARE + GATHER_SHARE)
        lamps_k, sky_k = yield from _iter_light_flux(solver, m1, ff1, kids)
        gain = (lamps_k[kids] + sky_k[kids] - lamps1[kids] - sky1[kids]).sum(axis=0)
        lamps1[kids], sky1[kids] = lamps_k[kids], sky_k[kids]
    rec_dir = emitter1 + lamps1
    received = rec_dir + sky1 + rest1
    rho = m1.rho[:, :nb]
    emit_flux = np.pi * m1.emit[:, :nb] * area1[:, None]
    # -- from here on the solver changes, in one piece (no yield below)
    if g is not None:
        solver.emitted += g
        solver.absorbed += g
        solver.refine_gain += float(g.sum())
    if gain is not None:
        # light that entered the scene beyond the parents' samples: emitted, and (with its further
        # bounces, which are not shot) absorbed, so the balance holds
        solver.emitted += gain
        solver.absorbed += gain
        solver.refine_gain += float(gain.sum())
    # unsent flux of a parent whose children are all buried will never be shot: it is absorbed
    solver.absorbed += solver.unsent.sum(axis=0) - unsent1.sum(axis=0)
    solver.shot_elements = shot_elements
    solver.model, solver.ff, solver.area = m1, ff1, area1
    solver.received_direct, solver.received = rec_dir, received
    solver.direct = rho * rec_dir
    solver.total = emit_flux + rho * received + tail1
    solver.emit_flux = emit_flux
    solver.unsent = unsent1
    solver.rho = rho
    solver.cache.clear()
    solver.cache_bytes = 0
    solver._sweeps = None
    solver.index_members()
    return flagged


def _redistribute(values, parent, weights, area):
    """Split each parent's value among its children in proportion to the children's weights."""
    E0 = len(values)
    out = np.zeros((len(parent), values.shape[1]))
    ok = parent >= 0
    for c in range(values.shape[1]):
        tot = np.bincount(parent[ok], weights=weights[ok, c], minlength=E0)
        share = np.where(tot[parent[ok]] > 0, weights[ok, c] / np.maximum(tot[parent[ok]], 1e-300), 0.0)
        # children of a parent with no weight at all (nothing reached them) share by area
        atot = np.bincount(parent[ok], weights=area[ok], minlength=E0)
        by_area = area[ok] / np.maximum(atot[parent[ok]], 1e-300)
        share = np.where(tot[parent[ok]] > 0, share, by_area)
        out[ok, c] = values[parent[ok], c] * share
    return out


def _iter_light_flux(solver, m, ff, ids):
    """Flux (E, nb) each of the elements `ids` receives from point/spot/sun lights and from the sky
    (0 elsewhere), evaluated as the solver's lights stage does; in slices, yielding between them."""
    d, nb = m.disc, solver.bands
    lamps, sky = np.zeros((len(d.e_area), nb)), np.zeros((len(d.e_area), nb))
    ids = ids[ff.area[ids] > 0]
    # in slices (each point's value is its own; the sky's ray budget counts all of them: total=)
    R = m.settings.sky_resolution
    n = max(64, SKY_RAYS_PER_STEP // (3 * R * R))
    for a in range(0, ids.size, n):
        part = ids[a:a + n]
        E, E_sky = lights.lamp_and_sky_irradiance(m, m.rep[part], d.e_normal[part], ff.recv_offset[part],
                                                  total=ids.size)
        lamps[part] = E[:, :nb] * ff.area[part, None]
        if E_sky is not None:
            sky[part] = E_sky[:, :nb] * ff.area[part, None]
        yield
    return lamps, sky


def _iter_emitter_weights(solver, m1, ff1, kids):
    """Direct irradiance at each child from the emitting patches (exact factors, shadow rays); one
    emitter per step."""
    d1 = m1.disc
    nb = solver.bands
    p, n, off = m1.rep[kids], d1.e_normal[kids], ff1.recv_offset[kids]
    out = np.zeros((kids.size, 3))
    for j, scale in solver.exact_emitters.items():
        Le = m1.emit[ff1.members[j]].max(axis=0)
        front = (p - d1.p_centroid[j]) @ d1.p_normal[j] > 1e-9
        if front.any():
            F, _ = ff1.exact(j, None, points=p[front], normals=n[front], offsets=off[front], direct=True)
            out[front] += np.pi * scale * per_band(F) * Le[None, :]
        yield
    return out[:, :nb]


def _iter_gathered_irradiance(solver, m1, ff1, kids, parent, rest0, shot, overall=lambda f: f):
    """Irradiance at each child from the reflected light the patches shot, with exact factors
    (Lambert, shadow rays), free of the hemi-cube's pixel counts, which are a coin toss for a small
    element. From every shooter while shooters x children stay within EXACT_GATHER_PAIRS; beyond, from
    the near ones only (within the rows' near field of the family: a parent and its children), the
    far light being the parent's own, split by area (from afar the light varies slowly across a
    parent): the parent's row delivered its near shooters' light exactly, so that is what is taken
    out and gathered anew, and the cost follows the families near each shooter. rest0: the reflected
    flux each old element received; shot: what each (new) element shot, or None. One shooting patch
    per step (yields overall(fraction))."""
    m0, d0, d1 = solver.model, solver.model.disc, m1.disc
    nb = solver.bands
    S = solver.shot_indirect
    shooters = np.flatnonzero(S.sum(axis=1) > 0)
    every = len(shooters) * kids.size <= EXACT_GATHER_PAIRS
    fam, inv = np.unique(parent[kids], return_inverse=True)
    order = np.argsort(inv, kind="stable")          # each family's children, grouped
    bounds = np.searchsorted(inv[order], np.arange(len(fam) + 1))
    fam_pts, fam_nrm, fam_off = m0.rep[fam], d0.e_normal[fam], solver.ff.recv_offset[fam]
    kid_pts = m1.rep[kids]
    near_fam, near_kid = np.zeros((len(fam), nb)), np.zeros((kids.size, nb))
    near_r = solver.settings.near_field * d1.p_size
    grid = None if every else PointGrid(fam_pts, max(float(np.median(near_r[shooters])) if shooters.size else 1.0, 1e-9))
    for i, j in enumerate(shooters):
        if every:
            k = np.flatnonzero(((kid_pts - d1.p_centroid[j]) @ d1.p_normal[j] > 1e-9) & (d1.e_patch[kids] != j))
        else:
            f = grid.within(ff1.p_origin[j], near_r[j])
            f = f[((fam_pts[f] - d1.p_centroid[j]) @ d1.p_normal[j] > 1e-9) & (d0.e_patch[fam[f]] != j)]
            k = order[np.concatenate([np.arange(bounds[a], bounds[a + 1]) for a in f])] if f.size else f
            k = k[(kid_pts[k] - d1.p_centroid[j]) @ d1.p_normal[j] > 1e-9]
            if f.size:
                near_fam[f] += _seen_from(ff1, j, S[j], shot, fam_pts[f], fam_nrm[f], fam_off[f], near_r[j], nb)
        if k.size:
            near_kid[k] += _seen_from(ff1, j, S[j], shot, kid_pts[k], d1.e_normal[kids[k]],
                                      ff1.recv_offset[kids[k]], near_r[j], nb)
        yield overall((i + 1) / len(shooters))
    if every:
        return near_kid
    a0 = solver.area[fam]
    fam_irr = np.where(a0[:, None] > 0, rest0[fam] / np.maximum(a0, 1e-300)[:, None], 0.0)
    return near_kid + np.maximum(fam_irr - near_fam, 0.0)[inv]


def _seen_from(ff1, j, shot_j, shot, pts, nrm, off, near_r, nb):
    """Irradiance (n, nb) at receiver points from what patch j shot of reflected light (shot_j),
    with exact factors; near the patch, what each of its elements shot, as its rows' near field
    sent it."""
    F, _ = ff1.exact(j, None, points=pts, normals=nrm, offsets=off)
    seen = np.repeat(shot_j[None, :] / max(ff1.p_area[j], 1e-300), len(pts), axis=0)
    if shot is not None:
        src = ff1.senders[j]
        close = np.flatnonzero(np.linalg.norm(pts - ff1.p_origin[j], axis=1) < near_r)
        close = close[near_field.nearest(pts[close], ff1.p_origin[j], len(src))]
        if close.size and len(src) > 1:
            share = near_field.element_shares(ff1, src, pts[close], nrm[close])
            seen[close] = share @ (shot[src] / ff1.d.e_area[src][:, None])
    return per_band(F)[:, :nb] * seen

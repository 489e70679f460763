"""Progressive refinement radiosity (Cohen et al. 1988): shoot from the patch with the most unsent
flux until the unsent flux is below tolerance x the light still in the scene (emitted minus
escaped), or a shot/time budget ends the solve.

Stages: 1. direct light from point/spot/sun lights and sky onto every element (shadow rays);
2. each emitting patch shoots its emission once with exact receiver-side factors (the direct light,
kept apart so radiance_at can re-evaluate it at any point); 3. Southwell shooting of reflected
light, reusing each patch's cached form-factor row (reshooting costs no rays).
Flux bookkeeping is float64 per band: emitted = absorbed + escaped + unsent at every step."""
import time
from collections import OrderedDict

import numpy as np

from . import estimate, lights
from .formfactors import FormFactors, band_sum, per_band
from .analysis import analyze_model
from .model import Model
from .near_field import SweepCorrection
from .refine import contact_children, iter_refine
from .result import Result
from .settings import Settings
from .stages import Progress, Stages


LIGHTS_SLICE = 32768   # elements whose direct light one step computes, at most
LIGHTS_STEP_RAYS = 1_000_000   # sky rays one step of the lights stage casts, at most (its slices give the same answer)


def _flat(solver, name):
    """The solver's (n, bands) array `name` as a flat view to index and write through (made
    contiguous first where something assigned it a strided one, e.g. a slice of the model's rho)."""
    a = getattr(solver, name)
    if not a.flags.c_contiguous:
        a = np.ascontiguousarray(a)
        setattr(solver, name, a)
    v = a.view()
    v.shape = (-1,)
    return v


def _flat_index(ids, nb):
    """Flat indices of rows `ids` of an (n, nb) C-ordered array, band-major: (nb * len(ids),)."""
    at = ids.astype(np.int64)
    if nb == 1:
        return at
    at *= nb
    return np.add.outer(np.arange(nb), at).ravel()


class Solver:
    """Incremental solver: step(seconds) advances it, result() gives the current solution."""

    def __init__(self, scene, settings=None, backend="auto", on_stage=None):
        """on_stage(progress): called during the setup (at least every second or so, with the
        stage and its ETA); returning False cancels it (radiosity_core.Cancelled is raised)."""
        self.t_start = time.perf_counter()
        self.scene, self.backend = scene, backend
        self.settings = s = settings if settings is not None else Settings()
        report = Stages(on_stage, self.t_start)
        self.model = m = Model(scene, s, backend, stages=report)
        d = m.disc
        report("planning: which effects the scene needs")
        self.plan = analyze_model(m, s)
        m.occlusion = self.plan.needs["occlusion"]
        self.buried = (0, 0)
        if self.occlusion:
            self.buried = m.classify_buried(stages=report)
        report(f"form factors: {len(d.p_area):,} patches, {len(d.e_area):,} elements")
        self.ff = FormFactors(m)
        E, P = len(d.e_area), len(d.p_area)
        self.area = self.ff.area
        # a grey scene is solved in one band and broadcast to three (the plan's 'color')
        nb = self.bands = 3 if self.plan.needs["color"] else 1
        self.rho = m.rho[:, :nb]
        self.total = np.zeros((E, nb))       # outgoing flux of each element (emitted + reflected)
        self.unsent = np.zeros((E, nb))
        self.direct = np.zeros((E, nb))      # reflected flux that came straight from emitters and lights
        self.received = np.zeros((E, nb))    # incident flux (irradiance x area), all of it
        self.received_direct = np.zeros((E, nb))
        self.shot_indirect = np.zeros((P, nb))   # reflected flux each patch has shot (for refinement)
        # ... and each element, where near receivers see elements (refinement gathers from them)
        self.shot_elements = np.zeros((E, nb)) if s.near_elements else None
        self.refined_patches = None         # patches refined (by the passes completed), once refinement began
        self._refining = None               # refinement's steps while it runs (refine.iter_refine)
        self.p_unsent = np.zeros((P, nb))
        self.emitted = np.zeros(nb)
        self.absorbed = np.zeros(nb)
        self.refine_gain = 0.0                # light refinement found beyond the parents' samples (refine.py)
        self.escaped = np.zeros(nb)
        self.shots = 0
        self.cache = OrderedDict()
        self.cache_bytes = 0
        self.evicted = False
        self._max_first = 0.0
        self._sweeps = None
        self._sweep_shape = None
        self.extrapolated = None
        self.exact_emitters = {}            # emitter patch -> closure scale of its exact row
        self.stage_seconds = {"setup": 0.0, "lights": 0.0, "emitters": 0.0, "shooting": 0.0}
        emit_flux = np.pi * m.emit[:, :nb] * self.area[:, None]
        self.emit_flux = emit_flux
        self.total += emit_flux
        self.emitted += emit_flux.sum(axis=0)
        self.emitter_patches = np.flatnonzero(np.bincount(d.e_patch, weights=emit_flux.sum(1), minlength=P) > 0)
        children = contact_children(d, self.area, s.contact_refine) if self.plan.needs["refinement"] else 0
        # the lights stage's sky rays for all elements (fewer where the final gather sees the sky itself)
        self._sky_budget = lights.SKY_RAY_BUDGET_GATHERED if self.plan.needs.get("final_gather") else lights.SKY_RAY_BUDGET
        sky_rays = min(len(self.ff.alive) * 3 * s.sky_resolution ** 2, self._sky_budget) if np.any(m.sky > 0) else 0
        self.estimated_seconds = estimate.seconds(P, s, elements=E, emitter_patches=len(self.emitter_patches),
                                                  occluded=self.occlusion, children=children,
                                                  near=self.ff.mean_near_receivers(), sky_rays=sky_rays)
        pairs = len(self.emitter_patches) * len(self.ff.alive)
        # direct light: re-evaluated at every point (exact rows with penumbra rays), or, in scenes
        # too big for that, received by elements through exact rows with few shadow rays and
        # interpolated like the indirect light; only beyond that too, shot with the hemi-cube,
        # whose pixel counts are a coin toss for elements smaller than a pixel's footprint
        # (docs/method.md, 'Direct light is exact at the receiver')
        self.exact_direct = pairs <= s.direct_pair_budget
        self.exact_emitter_rows = pairs <= s.element_direct_budget
        if not self.exact_direct:
            where = (f"elements receive it with exact factors ({s.shadow_samples} shadow rays each) and it is "
                     f"interpolated between them, so shadow edges are only as sharp as the elements (Settings.refine "
                     f"subdivides them)" if self.exact_emitter_rows else
                     f"beyond element_direct_budget ({s.element_direct_budget:,}) too: emitters shoot with the "
                     f"hemi-cube, which is noisy for small elements")
            m.warnings.append(f"{len(self.emitter_patches)} emitting patches x {len(self.ff.alive):,} elements exceed "
                              f"the direct-light budget ({s.direct_pair_budget:,}): direct light is not re-evaluated at "
                              f"each point; {where}")
        self._emitter_queue = list(self.emitter_patches)
        self._emitter_reach = {}
        self.stage = "lights"
        self._lights_at = 0                 # next element of the lights stage (it runs in slices)
        self.done = False
        self.cancelled = False
        self.stage_seconds["setup"] = time.perf_counter() - self.t_start

    # -- bookkeeping ---------------------------------------------------------------------------------
    @property
    def occlusion(self):
        """The plan's 'occlusion', kept by the model (lights and form factors read it there)."""
        return self.model.occlusion

    @property
    def tau(self):
        """Transmittance of each element in the solved bands (the model's, also after refinement)."""
        return self.model.tau[:, :self.bands]

    def _receive(self, ids, flux, direct):
        """Elements `ids` receive incident flux (n,3): reflect rho of it, absorb the rest."""
        rho = self.rho[ids]
        refl = flux * rho
        # what passes a window pane is not absorbed there: it is counted again where it lands (the
        # lights' and the sky's flux is what reaches surfaces), so it leaves the emitted total
        passed = flux * self.tau[ids]
        self.absorbed += (flux - refl - passed).sum(axis=0)
        self.emitted -= passed.sum(axis=0)
        self.total[ids] += refl
        self.unsent[ids] += refl
        self.received[ids] += flux
        if direct:
            self.direct[ids] += refl
            self.received_direct[ids] += flux
        # only the patches that received: a pass over every patch per shot would make shooting
        # O(patches) per shot
        np.add.at(self.p_unsent, self.model.disc.e_patch[ids], refl)

    def _row(self, j, all_exact=False, coarse=False, penumbra=False):
        row = self.cache.get(j)
        if row is not None:
            self.cache.move_to_end(j)
            return row
        row = self.ff.row(j, all_exact, coarse, penumbra)
        row.prepare(self.rho, self.model.disc.e_patch, self.tau if self.plan.needs["transmission"] else None)
        self.cache[j] = row
        self.cache_bytes += row.nbytes()
        budget = self.settings.row_cache_mb * 2 ** 20
        while self.cache_bytes > budget and len(self.cache) > 1:
            _, old = self.cache.popitem(last=False)
            self.cache_bytes -= old.nbytes()
            self.evicted = True
        return row

    def _shoot(self, j, flux, direct=False, all_exact=False, coarse=False, phi=None):
        """Send `flux` (3,) from patch j along its form-factor row; phi (k, bands): how it is split
        among the patch's elements, for a row whose near receivers see them (near_field.py).
        direct: booked as direct light, which radiance_at re-evaluates at each point (so its row
        draws penumbrae with direct_shadow_samples rays)."""
        row = self._row(j, all_exact, coarse, penumbra=direct)
        nb, n = self.bands, len(row.ids)
        # band-major (bands, n) arrays and flat indices into the (elements, bands) state: numpy runs
        # an (n, 3) x (3,) broadcast or a 2-D fancy index several times slower than the same work on
        # long rows (docs/accuracy.md), and this runs once per shot
        fl = _flat_index(row.ids, nb)
        F = row.F.astype(np.float64)
        inc = flux[:, None] * F[None, :] if F.ndim == 1 else np.ascontiguousarray((F * flux[None, :]).T)
        rho = np.take(_flat(self, "rho"), fl).reshape(nb, n)
        received = _flat(self, "received")
        rec = np.take(received, fl).reshape(nb, n)
        self.absorbed += flux * (row.absorb + row.black)
        self.escaped += flux * row.escaped
        dp = None
        if phi is not None and row.near is not None:
            # the near field's correction (its receivers are the row's own, opaque and unique,
            # near_field.resolve): no receiver's incident flux may go below zero, and what that
            # clamp changes is booked as escaped, so the balance stays exact
            q = row.near
            lead = inc[:, :q.count]     # Row.prepare put the near field's receivers first
            delta = np.maximum(q.correction_bands(phi), -(rec[:, :q.count] + lead))
            lead += delta
            dr = delta * rho[:, :q.count]
            self.absorbed += (delta - dr).sum(axis=1)
            self.escaped -= delta.sum(axis=1)
            k = len(row.pids)
            at = (q.patch_of[None, :] + (np.arange(nb) * k)[:, None]).ravel()
            dp = np.bincount(at, weights=dr.ravel(), minlength=nb * k).reshape(nb, k)
        refl = (inc * rho).ravel()
        _flat(self, "total")[fl] += refl
        _flat(self, "unsent")[fl] += refl
        received[fl] = (rec + inc).ravel()
        if direct:
            _flat(self, "direct")[fl] += refl
            _flat(self, "received_direct")[fl] += inc.ravel()
        gain = row.GT * flux[:, None]
        _flat(self, "p_unsent")[_flat_index(row.pids, nb)] += (gain if dp is None else gain + dp).ravel()
        if not direct:
            self.shot_indirect[j] += flux
        self.shots += 1
        return row

    def unsent_flux(self):
        """Flux not yet shot, per band: reflected flux waiting in elements, plus the emission of
        emitting patches that have not shot yet (so the balance holds at every step)."""
        u = band_sum(self.unsent)
        if self._emitter_queue:
            u = u + band_sum(self.emit_flux[np.isin(self.model.disc.e_patch, self._emitter_queue)])
        return u

    def _surely_above(self, tolerance):
        """True when the residual is clearly above `tolerance`, judged from the patches' unsent flux
        (what shooting keeps, O(patches)) instead of the elements' (O(elements), which per shot would be
        most of a large scene's shooting). The two sums differ only by rounding, hence the margin;
        refinement redistributes the elements' unsent flux without the patches', so it is not
        trusted from then on, nor while emitters still wait."""
        if self.refined_patches is not None or self._emitter_queue:
            return False
        e = float(self.emitted.sum() - self.escaped.sum())
        return e > 0 and float(self.p_unsent.sum()) > tolerance * e * (1 + 1e-6)

    def residual(self):
        """Unsent flux relative to the light still in the scene (absorbed, or waiting to be shot), not
        to all that entered: light that escaped brightens nothing. Under a sky much of what enters
        falls on the outside of a room and goes back up; measured against all of it, a sky-lit room's dim
        inside would stop early (docs/method.md, 'Known limits'; tests/core/test_stopping.py)."""
        e = float(self.emitted.sum() - self.escaped.sum())
        return float(self.unsent_flux().sum() / e) if e > 0 else 0.0

    # -- stages --------------------------------------------------------------------------------------
    def _stage_lights(self):
        """Direct light from lamps, sun and sky onto the next slice of elements; True once all have it
        (a slice per step, so that a scene of 10^5 elements does not freeze its caller)."""
        m, d = self.model, self.model.disc
        start = self._lights_at
        n = LIGHTS_SLICE if not np.any(m.sky > 0) else \
            int(np.clip(LIGHTS_STEP_RAYS // (3 * self.settings.sky_resolution ** 2), 256, LIGHTS_SLICE))
        alive = self.ff.alive[start:start + n]
        self._lights_at = start + n
        pts, nrm, off = m.rep[alive], d.e_normal[alive], self.ff.recv_offset[alive]
        E_irr, E_sky = lights.lamp_and_sky_irradiance(m, pts, nrm, off, total=len(self.ff.alive),
                                                      sky_budget=self._sky_budget)
        if E_sky is not None:
            sky_flux = E_sky[:, :self.bands] * self.area[alive, None]
            self.emitted += sky_flux.sum(axis=0)
            self._receive(alive, sky_flux, direct=False)   # sky light is smooth: interpolated, not re-evaluated
        flux = E_irr[:, :self.bands] * self.area[alive, None]
        if np.any(flux > 0):
            self.emitted += flux.sum(axis=0)
            self._receive(alive, flux, direct=True)
        return self._lights_at >= len(self.ff.alive)

    def _stage_emitter(self, j):
        d = self.model.disc
        members = d.e_patch == j
        flux = self.emit_flux[members].sum(axis=0)
        row = self._shoot(j, flux, direct=self.exact_direct, all_exact=self.exact_emitter_rows)
        if self.exact_direct:
            self.exact_emitters[j] = row.scale
        face = int(d.e_face[members][0])
        got = self._emitter_reach.setdefault(face, [0.0, 0.0])
        got[0] += float(flux.sum())
        got[1] += float(flux.sum()) * float(np.mean(row.F.astype(np.float64).sum(axis=0)))
        if not self._emitter_queue:
            self._warn_unseen_emitters()

    def _warn_unseen_emitters(self):
        """An emitter whose light reaches (almost) nothing is a modelling slip: a flipped normal,
        a lamp facing the sky. Say so instead of leaving the user with a dark result."""
        lost = [f for f, (sent, got) in self._emitter_reach.items() if sent > 0 and got < 0.01 * sent]
        if lost:
            names = ", ".join(str(f) for f in lost[:8]) + (" ..." if len(lost) > 8 else "")
            self.model.warnings.append(f"{len(lost)} emitting face(s) send less than 1% of their light onto any "
                                       f"surface (faces {names}); the rest escapes: do they face away from the scene?")

    def _pick(self):
        p = self.p_unsent
        power = p[:, 0].copy()
        for c in range(1, p.shape[1]):   # as p.sum(axis=1), the same rounding, faster (docs/accuracy.md)
            power += p[:, c]
        top = power.max()
        # patches equal by symmetry differ only by rounding, which depends on the number of bands
        # summed: compare on a grid of 1e-9 of the brightest, so the first of them shoots first
        j = int(np.argmax(np.rint(power * (1e9 / top)))) if top > 0 else 0
        return j, power[j]

    def _shoot_unsent(self, j):
        d = self.model.disc
        flux = self.p_unsent[j].copy()
        members = self._members[j]
        phi = None
        if self.shot_elements is not None:   # near receivers see the elements (near_field.py)
            sent = self.ff.senders[j]
            phi = self.unsent[sent].copy()
            self.shot_elements[sent] += phi
        self.unsent[members] = 0.0
        self.p_unsent[j] = 0.0
        # importance: a patch whose first shot carries under 2% of the strongest first shot
        # gets a coarser hemi-cube (its row is cached and reused for its later, weaker shots)
        power = float(flux.sum())
        self._max_first = max(self._max_first, power) if j not in self.cache else self._max_first
        coarse = j not in self.cache and power < self.settings.coarse_below * self._max_first
        self._shoot(j, flux, coarse=coarse, phi=phi)

    # -- sweeps: every patch shoots at once once all rows are cached -------------------------------
    def _ready_to_sweep(self):
        """Southwell (shoot the brightest patch) front-loads the big transfers; once every patch
        that holds unsent flux has its row in the cache, whole sweeps of all patches at once cost
        one vectorised pass (group shooting; Greiner et al. 1993) instead of a Python call per shot."""
        if self.shots % 64 or self.evicted:
            return False
        waiting = np.flatnonzero(self.p_unsent.sum(axis=1) > 0)
        return all(int(j) in self.cache for j in waiting)

    def _build_sweeps(self):
        rows = list(self.cache.items())
        nb = self.bands
        P = len(self.p_unsent)
        self._sweep_ids = np.concatenate([r.ids for _, r in rows])
        self._sweep_owner = np.concatenate([np.full(len(r.ids), j, np.int32) for j, r in rows])
        # factors per band where some rows deliver light through window panes
        tinted = any(r.F.ndim == 2 for _, r in rows)
        self._sweep_F = np.concatenate([per_band(r.F)[:, [0] * nb] if r.F.ndim == 1 else r.F for _, r in rows]) \
            if tinted else np.concatenate([r.F for _, r in rows])
        self._sweep_loss = np.zeros((P, nb))
        self._sweep_esc = np.zeros((P, nb))
        self._sweep_has = np.zeros(P, bool)
        for j, r in rows:
            self._sweep_loss[j] = r.absorb + r.black
            self._sweep_esc[j] = r.escaped
            self._sweep_has[j] = True
        self._sweep_near = SweepCorrection(rows, P)
        self._sweeps = []

    def _sweep(self):
        if self._sweeps is None:
            self._build_sweeps()
        missing = np.flatnonzero((self.p_unsent.sum(axis=1) > 0) & ~self._sweep_has)
        if missing.size:  # a patch lit for the first time: fetch its row, then rebuild
            for j in missing:
                self._row(int(j))
            self._build_sweeps()
        E, nb, P = len(self.unsent), self.bands, len(self.p_unsent)
        phi = self.p_unsent.copy()
        self.shot_indirect += phi
        if self.shot_elements is not None:
            self.shot_elements += self.unsent
        shooting = int((phi.sum(axis=1) > 0).sum())
        F = self._sweep_F
        phiT = np.ascontiguousarray(phi.T)    # gathers from a contiguous column: several times faster
        inc = np.stack([np.bincount(self._sweep_ids, weights=(F if F.ndim == 1 else F[:, c])
                                    * np.take(phiT[c], self._sweep_owner), minlength=E) for c in range(nb)], 1)
        if not self._sweep_near.empty:   # as in _shoot, for all rows at once
            delta = np.maximum(self._sweep_near.delta(self.unsent, phi), -(self.received + inc))
            self.absorbed += band_sum(delta * (1 - self.rho))
            self.escaped -= band_sum(delta)
            inc = inc + delta
        self.received += inc
        new = inc * self.rho
        a0, x0 = self.absorbed.copy(), self.escaped.copy()
        self.absorbed += band_sum(phi * self._sweep_loss)
        self.escaped += band_sum(phi * self._sweep_esc)
        self.total += new
        self.unsent = new
        P = len(self.p_unsent)
        self.p_unsent = np.stack([np.bincount(self.model.disc.e_patch, weights=new[:, c], minlength=P)
                                  for c in range(nb)], 1)
        self.shots += shooting
        U = float(new.sum())
        shape = new.sum(axis=1) / U if U > 0 else None
        prev = self._sweep_shape
        self._sweep_shape = shape
        self._sweeps.append(U)
        if self.settings.accelerate and prev is not None and shape is not None and len(self._sweeps) >= 3 \
                and self.residual() >= self.settings.tolerance:
            lam = U / self._sweeps[-2]
            if 0 < lam < 1:
                # the tail is exact once the unsent flux keeps its distribution from sweep to sweep;
                # its error is about that change times the tail's share of all outgoing flux
                change = float(np.abs(shape - prev).sum())
                tail_share = U * lam / (1 - lam) / max(float(self.total.sum()), 1e-300)
                if change * tail_share < 0.1 * self.settings.tolerance:
                    self._extrapolate(lam, self.absorbed - a0, self.escaped - x0)

    def _extrapolate(self, lam, d_abs, d_esc):
        """The unsent flux now shrinks by the same ratio each sweep (the dominant mode): add the rest
        of the geometric series at once. Element i will still reflect unsent_i * lam/(1-lam); what
        is unsent now is all dissipated, split as in the last sweep."""
        self.total += self.unsent * (lam / (1 - lam))
        U = self.unsent.sum(axis=0)
        share = np.where(d_abs + d_esc > 0, d_abs / np.maximum(d_abs + d_esc, 1e-300), 1.0)
        self.absorbed += U * share
        self.escaped += U * (1 - share)
        self.unsent[:] = 0.0
        self.p_unsent[:] = 0.0
        self.extrapolated = lam

    def _finished(self):
        s = self.settings
        if not self._surely_above(s.tolerance) and self.residual() < s.tolerance:
            return True
        if s.max_shots is not None and self.shots >= s.max_shots:
            return True
        if s.time_budget is not None and time.perf_counter() - self.t_start >= s.time_budget:
            return True
        return False

    def index_members(self):
        """The elements of each patch (after discretising or refining)."""
        self._members = self.ff.members

    def step(self, seconds=0.03):
        """Advance for about `seconds`; True once the solve has finished."""
        if self.done:
            return True
        t0 = time.perf_counter()
        if getattr(self, "_members", None) is None:
            self.index_members()
        first = True
        # at least one unit of work per call; a cancel from another thread ends the step early
        while first or (time.perf_counter() - t0 < seconds and not self.cancelled):
            first = False
            if self.stage == "lights":
                t1 = time.perf_counter()
                if self._stage_lights():
                    self.stage = "emitters"
                self.stage_seconds["lights"] += time.perf_counter() - t1
            elif self.stage == "emitters":
                t1 = time.perf_counter()
                if self._emitter_queue:
                    self._stage_emitter(self._emitter_queue.pop(0))
                else:
                    self.stage = "shooting"
                self.stage_seconds["emitters"] += time.perf_counter() - t1
            elif self.stage == "refinement":
                t1 = time.perf_counter()
                self._step_refinement()
                self.stage_seconds["refinement"] += time.perf_counter() - t1
            else:
                t1 = time.perf_counter()
                if self._finished() or not self.plan.needs["interreflection"]:
                    if self.plan.needs["refinement"] and self.refined_patches is None and not self.cancelled:
                        # refinement of the converged solution (its passes, in steps), then finish
                        self.stage, self._refining = "refinement", iter_refine(self, self.scene, self.backend)
                        self.refined_patches = 0
                        self._refine_t0, self._refine_done = time.perf_counter(), 0.0
                        self.stage_seconds["refinement"] = time.perf_counter() - t1
                        continue
                    self.done = True
                    break
                if self._sweeps is not None or self._ready_to_sweep():
                    self._sweep()
                else:
                    j, power = self._pick()
                    if power <= 0:
                        self.done = True
                        break
                    self._shoot_unsent(j)
                self.stage_seconds["shooting"] += time.perf_counter() - t1
        return self.done

    def _step_refinement(self):
        """One piece of the refinement (refine.iter_refine); at its end, back to shooting, which
        finishes at once unless the refined solution still has flux to shoot."""
        try:
            done = next(self._refining)
            if done is not None:
                self._refine_done = done
        except StopIteration:
            self._refining = None
            self.stage = "shooting"

    @property
    def progress(self):
        el = time.perf_counter() - self.t_start
        r = self.residual()
        eta = None
        if self.stage == "shooting" and self.shots > 10 and r > 0:
            # unsent flux decays roughly geometrically; extrapolate the observed rate
            r0 = getattr(self, "_eta_ref", None)
            if r0 is None:
                self._eta_ref = (el, r)
            else:
                dt, dl = el - r0[0], np.log(max(r0[1], 1e-300)) - np.log(r)
                if dl > 1e-6 and dt > 0:
                    eta = max(0.0, dt / dl * (np.log(r) - np.log(self.settings.tolerance)))
        elif self.stage == "refinement" and self._refine_done > 0.02:
            spent = time.perf_counter() - self._refine_t0
            eta = spent * (1 - self._refine_done) / self._refine_done
        return Progress(self.shots, r, el, self.stage, eta)

    def cancel(self):
        self.cancelled = True
        self.done = True

    def result(self, preview=False):
        """The solution so far; preview=True for a live preview (Result: no final gather)."""
        return Result(self, preview)


def solve(scene, settings=None, progress=None, backend="auto"):
    """Solve `scene`; progress(p) is called after each step and returning False cancels (the result
    then holds the partial solution and stats['cancelled'] is True)."""
    solver = Solver(scene, settings, backend)
    while not solver.step(0.05):
        if progress is not None and progress(solver.progress) is False:
            solver.cancel()
            break
    if progress is not None and not solver.cancelled:
        progress(solver.progress)
    return solver.result()

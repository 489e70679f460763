"""A solution: element radiances, face averages, stats, and radiance at any point on a face.

radiance_at re-evaluates the direct light from emitters and lights at the point itself (with shadow
rays, so shadow edges are as sharp as the light) and interpolates the indirect light smoothly over
elements, with corner values shared by neighbouring elements of the same surface."""
import time

import numpy as np

from . import estimate, gather as _gather, lights, stages
from .errors import RadiosityError
from .formfactors import per_band
from .interpolation import CornerValues, locate

SEEN_LAMP_SLICE = 1 << 16   # elements whose lamp light one step of building the gather's view evaluates


class Result:
    def __init__(self, solver, preview=False):
        """preview: interpolate the indirect light even where the plan gathers it (a live preview's
        corners cost no rays; the final result's do)."""
        m, d = solver.model, solver.model.disc
        self._solver = solver
        wide = (lambda x: np.repeat(x, 3, axis=-1)) if solver.bands == 1 else (lambda x: x.copy())
        self._model = m
        area = solver.area
        self.element_area = area
        with np.errstate(invalid="ignore", divide="ignore"):
            L = np.where(area[:, None] > 0, wide(solver.total) / (np.pi * np.maximum(area, 1e-300))[:, None], 0.0)
            Ld = np.where(area[:, None] > 0, wide(solver.direct) / (np.pi * np.maximum(area, 1e-300))[:, None], 0.0)
        emit = np.where(area[:, None] > 0, m.emit, 0.0)
        with np.errstate(invalid="ignore", divide="ignore"):
            # irradiance of each element (W m^-2) and its indirect part
            self.element_irradiance = np.where(area[:, None] > 0, wide(solver.received)
                                               / np.maximum(area, 1e-300)[:, None], 0.0)
            self._indirect_irradiance = np.where(area[:, None] > 0, wide(solver.received - solver.received_direct)
                                                 / np.maximum(area, 1e-300)[:, None], 0.0)
        self.element_radiance = L
        self._indirect = L - Ld - emit
        F = m.face_count
        front = d.e_side > 0
        # area of each input face in scene units (0 for faces skipped as degenerate)
        self.face_area = np.bincount(d.e_face[front], weights=d.e_area[front], minlength=F) / m.scale ** 2
        self.face_radiance = self._face_average(L, +1, F)
        self.face_radiance_back = self._face_average(L, -1, F)
        el = time.perf_counter() - solver.t_start
        watts = 1.0 / m.scale ** 2
        rays = m.caster.rays
        self.stats = {
            # flux in W (scene units squared x radiance): the solver works at extent 1
            "emitted": wide(solver.emitted) * watts, "absorbed": wide(solver.absorbed) * watts,
            "escaped": wide(solver.escaped) * watts, "unsent": wide(solver.unsent_flux()) * watts,
            "bands": solver.bands,
            "shots": solver.shots, "rays": rays, "patches": len(d.p_area), "elements": len(d.e_area),
            "seconds": el, "ray_seconds": m.caster.seconds, "residual": solver.residual(),
            "cancelled": solver.cancelled, "converged": solver.done and not solver.cancelled
            and solver.residual() < solver.settings.tolerance,
            "warnings": list(m.warnings), "skipped_faces": d.skipped_faces, "contact_cuts": d.contact_cuts,
            "occlusion": solver.occlusion, "buried_elements": solver.buried[0],
            "partly_buried_elements": solver.buried[1], "stage_seconds": dict(solver.stage_seconds),
            "cached_rows": len(solver.cache), "row_cache_bytes": solver.cache_bytes,
            "backend": m.caster.backend, "exact_direct": solver.exact_direct,
            # where direct light from emitters is computed: at every point, at elements, or by hemi-cube
            "direct_light": "points" if solver.exact_direct else "elements" if solver.exact_emitter_rows else "hemicube",
            "sweeps": 0 if solver._sweeps is None else len(solver._sweeps),
            "refined_patches": solver.refined_patches or 0,
            "extrapolated_ratio": solver.extrapolated,
        }
        self.plan = solver.plan
        self._gathers = bool(solver.plan.needs.get("final_gather")) and not preview
        # what the benchmark predicts for these settings, and how good the time estimate was
        self.stats["estimated_error"] = estimate.expected_error(solver.settings, solver.scene)
        self.stats["estimated_seconds"] = solver.estimated_seconds
        self.stats["estimate_ratio"] = el / solver.estimated_seconds if solver.estimated_seconds > 0 else None
        self.stats["plan"] = dict(solver.plan.needs)
        self._corners = {}
        self._seen = None

    def _face_average(self, L, side, F):
        d = self._model.disc
        sel = d.e_side == side
        w = self.element_area[sel]
        f = d.e_face[sel]
        den = np.bincount(f, weights=w, minlength=F)
        out = np.zeros((F, 3))
        for c in range(3):
            num = np.bincount(f, weights=w * L[sel, c], minlength=F)
            out[:, c] = np.where(den > 0, num / np.maximum(den, 1e-300), 0.0)
        return out

    # -- point evaluation ----------------------------------------------------------------------------
    def radiance_at(self, points, faces, side=+1):
        """Outgoing radiance (N,3) at `points` (N,3, scene units) lying on input `faces` (N,)."""
        return self.evaluate(points, faces, side, "radiance")[0]

    QUANTITIES = ("radiance", "irradiance", "indirect")

    @property
    def gathers(self):
        """True where evaluate() gathers the indirect light at each point (the plan's final gather)."""
        return self._gathers

    def evaluate(self, points, faces, side=+1, quantity="radiance", shadow_samples=None, gather=True):
        """What a lightmap texel stores, at points on faces: 'radiance' (outgoing, the lit look),
        'irradiance' (W m^-2 arriving, free of albedo) or 'indirect' (outgoing radiance from
        indirect light only, for engines that keep direct light dynamic). Returns (values (N,3),
        visible (N,)): visible is False where the point is buried under or inside other geometry
        or lies on a face skipped as degenerate (its value is then 0). shadow_samples overrides the
        settings' shadow rays per point and emitting patch (a lightmap that averages a texel's
        footprint already samples the penumbra and can use fewer). gather=False interpolates the
        indirect light between elements even where the result gathers it (no gather rays: a caller
        that gathered at a point nearby carries that point's difference over)."""
        return stages.run(self.iter_evaluate(points, faces, side, quantity, shadow_samples, gather))

    RAYS_PER_STEP = 1_000_000    # about 0.3 s of one step's casting and bookkeeping on 2 cores

    def iter_evaluate(self, points, faces, side=+1, quantity="radiance", shadow_samples=None, gather=True):
        """evaluate() in steps: a generator that yields the fraction done after each bounded step
        (a final gather over 10^5-10^6 corners takes minutes: a caller reports progress and may
        stop between steps) and returns (values, visible)."""
        if quantity not in self.QUANTITIES:
            raise RadiosityError(f"quantity {quantity!r} is not one of {', '.join(self.QUANTITIES)}")
        m, d, solver = self._model, self._model.disc, self._solver
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        faces = np.asarray(faces, dtype=np.int64).reshape(-1)
        if faces.size == 1 and len(pts) > 1:
            faces = np.repeat(faces, len(pts))
        if len(faces) != len(pts):
            raise RadiosityError(f"radiance_at: {len(pts)} points but {len(faces)} faces")
        if side not in (1, -1):
            raise RadiosityError("radiance_at: side must be +1 (front) or -1 (back)")
        if not np.all(np.isfinite(pts)):
            raise RadiosityError("radiance_at: points must be finite")
        bad = (faces < 0) | (faces >= m.face_count)
        if bad.any():
            raise RadiosityError(f"radiance_at: face {faces[bad][0]} does not exist")
        out = np.zeros((len(pts), 3))
        visible = np.zeros(len(pts), bool)
        q = (pts - m.centre) * m.scale
        elem, weights = locate(d, q, faces, side, m.face_count)
        ok = elem >= 0
        if not ok.any():
            return out, visible
        e = elem[ok]
        normal = d.e_normal[e]
        # the point itself, moved onto the element's plane and off it by the element's offset
        p = q[ok] - ((q[ok] - d.e_centroid[e]) * normal).sum(1, keepdims=True) * normal
        # a hair toward the element's centre: a point on an edge where a wall stands would start its
        # shadow rays on that wall and find itself in shadow
        p = p + 1e-4 * (d.e_centroid[e] - p)
        off = m.eps[e, None] * normal
        # what depends only on where a point is and which way it faces (the light arriving, whether
        # it is buried) is evaluated once per site: the corners of the triangles around a vertex of a
        # flat surface are one site (and so agree exactly); what the point's own element adds
        # (reflectance, emission, the interpolated indirect light) is per point
        key = np.column_stack([np.round(q[ok] * 1e7), np.round(normal * 1e6)]).astype(np.int64)
        _, site, of_site = np.unique(key, axis=0, return_index=True, return_inverse=True)
        of_site = of_site.reshape(-1)
        S = len(site)
        yield 0.0
        direct = np.zeros((S, 3))
        buried = np.zeros(S, bool)
        gathers = self._gathers and gather
        K = len(_gather._directions(solver.settings.gather_resolution)[1]) if gathers else 0
        work = (6 + K) * S          # until the buried sites, which gather nothing, are known
        chunk = max(256, self.RAYS_PER_STEP // 6)
        for a in range(0, S, chunk):
            s_ = site[a:a + chunk]
            if solver.occlusion:
                buried[a:a + chunk] = m.buried_points(p[s_] + off[s_], normal[s_])
            lit = np.flatnonzero(~buried[a:a + chunk])
            if quantity != "indirect" and lit.size:
                direct[a + lit] = self._direct_at(p[s_[lit]], normal[s_[lit]], off[s_[lit]], shadow_samples)
            yield 6 * min(a + chunk, S) / work
        if gathers:
            # buried sites (the insides of closed parts, the backs of walls) read 0: no gather
            live = np.flatnonzero(~buried)
            first, group, N0 = self._gather_points(q[ok][site[live]], normal[site[live]])
            G = len(first)
            work = 6 * S + K * G
            for _ in self._iter_seen_radiance():    # seconds on 10^5 elements: in steps too
                yield 6 * S / work
            seen = self._seen
            lift = np.zeros(G)
            np.maximum.at(lift, group, m.eps[e[site[live]]])      # clear of every member's own surface
            chunk = max(256, self.RAYS_PER_STEP // K)
            by_group = np.argsort(group, kind="stable")
            bounds = np.searchsorted(group[by_group], np.arange(0, G + chunk, chunk))
            E_in = np.zeros((S, 3))
            for i, a in enumerate(range(0, G, chunk)):
                g = np.arange(a, min(a + chunk, G))
                mine = by_group[bounds[i]:bounds[i + 1]]
                rep = site[live[first[g]]]
                E_in[live[mine]] = _gather.incident_radiance(m, seen, p[rep], N0[g], lift[g][:, None] * N0[g],
                                                            solver.settings.gather_resolution,
                                                            receivers=(group[mine] - a, normal[site[live[mine]]]))
                yield (6 * S + min(a + chunk, G) * K) / work
            E_in = E_in[of_site]
            indirect = np.pi * E_in if quantity == "irradiance" else m.rho[e] * E_in
        else:
            source = self._indirect_irradiance if quantity == "irradiance" else self._indirect
            corners = self._corners.get(quantity == "irradiance")
            if corners is None:
                corners = self._corners[quantity == "irradiance"] = CornerValues(d, self.element_area, source)
            indirect = corners.interpolate(e, weights[ok])
        if quantity == "radiance":
            L = m.emit[e] * (self.element_area[e, None] > 0) + indirect + m.rho[e] * direct[of_site]
        elif quantity == "irradiance":
            L = indirect + np.pi * direct[of_site]
        else:
            L = indirect
        vis = ~buried[of_site]
        L[~vis] = 0.0
        out[ok] = L
        visible[ok] = vis
        return out, visible

    @staticmethod
    def _gather_points(q, normal):
        """Where the final gather casts its rays, for sites at normalised points q facing `normal`:
        the sites at one point (the corners of the faces around a vertex) share one gather when
        their normals lie within gather.SHARE_ANGLE of their mean, each weighing its rays by its
        own cosine; a site beyond that (a crease) gathers alone. Returns (first site of each
        gather (G,), the gather of each site (S,), each gather's normal (G,3))."""
        if not len(q):      # every site buried (a batch of texels inside a closed part)
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3))
        pos = np.round(q * 1e7).astype(np.int64)
        _, at = np.unique(pos, axis=0, return_inverse=True)
        at = at.reshape(-1)
        mean = np.zeros((at.max() + 1, 3))
        np.add.at(mean, at, normal)
        mean /= np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-300)
        alone = np.einsum("ij,ij->i", normal, mean[at]) < np.cos(_gather.SHARE_ANGLE)
        key = np.column_stack([pos, np.where(alone, np.arange(len(q)), -1)])
        _, first, group = np.unique(key, axis=0, return_index=True, return_inverse=True)
        group = group.reshape(-1)
        N0 = np.zeros((len(first), 3))
        np.add.at(N0, group, normal)
        N0 /= np.maximum(np.linalg.norm(N0, axis=1, keepdims=True), 1e-300)
        return first, group, N0

    def _iter_seen_radiance(self):
        """Build, in steps, what each element shows a gathering point (self._seen, a
        gather.SeenRadiance): its outgoing radiance, less the emission of emitters whose direct
        light _direct_at evaluates exactly at the point, and less the light of point, spot and sun
        lights, which each hit evaluates at itself."""
        if self._seen is not None:
            return
        m, d = self._model, self._model.disc
        seen = self.element_radiance.copy()
        if self._solver.exact_emitters:
            exact = np.isin(d.e_patch, np.fromiter(self._solver.exact_emitters, np.int64))
            seen[exact] -= m.emit[exact]
        lamps = m if (m.lights["point"] or m.lights["sun"]) else None
        if lamps is not None:
            alive = np.flatnonzero(self.element_area > 0)
            for a in range(0, alive.size, SEEN_LAMP_SLICE):
                e = alive[a:a + SEEN_LAMP_SLICE]
                n = d.e_normal[e]
                seen[e] -= m.rho[e] * lights.lamp_irradiance(m, m.rep[e], n, self._solver.ff.recv_offset[e]) / np.pi
                yield
        corners = yield from CornerValues.iter_new(d, self.element_area, np.maximum(seen, 0.0))
        self._seen = _gather.SeenRadiance(d, corners.cv, lamps)

    def _direct_at(self, p, n, off, shadow_samples=None):
        """Direct radiance factor at points: sum over exact emitter patches of L_e x F, plus the
        lights' irradiance / pi (multiplied by reflectance by the caller)."""
        solver, m, d = self._solver, self._model, self._model.disc
        out = np.zeros((len(p), 3))
        ff = solver.ff
        for j, scale in solver.exact_emitters.items():
            members = solver._members[j]
            Le = (solver.emit_flux[members].sum(0) / (np.pi * max(ff.p_area[j], 1e-300)))
            front = (p - d.p_centroid[j]) @ d.p_normal[j] > 1e-9
            if not front.any():
                continue
            F, _ = ff.exact(j, None, points=p[front], normals=n[front], offsets=off[front], direct=True,
                            samples=shadow_samples)
            out[front] += scale * per_band(F) * Le[None, :]
        return out + lights.lamp_irradiance(m, p, n, off) / np.pi

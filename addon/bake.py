"""One bake, start to finish: extract the scene, solve, write back, report.

Used by the Bake operator (stepping, through BakeJob) and by the batch command (run_bake).
"""
import dataclasses
import math
import os
import threading
import time

import bpy
import numpy as np

from . import baked_copies, defaults, extract, preflight, rc, report, scene_estimate, writeback
from .solve_worker import SolveWorker
from .extract import BakeError  # noqa: F401  (part of this module's API)
from .report import BakeReport, plan_lines, setup_message  # noqa: F401  (part of this module's API)

QUALITIES, TARGETS, CONTENTS = defaults.QUALITIES, defaults.TARGETS, defaults.CONTENTS
DEFAULT_LIGHTMAP_DIR = defaults.LIGHTMAP_DIR


def settings_for(props, quality):
    """The core Settings for a quality preset, overridden by the Advanced panel when asked."""
    if quality not in QUALITIES:
        raise BakeError(f"Unknown quality '{quality}': use one of {', '.join(QUALITIES)}")
    overrides = {}
    if props is not None and props.use_advanced:
        if props.element_size > 0:
            overrides["element_size"] = float(props.element_size)
        overrides["patch_size"] = float(props.patch_size) if props.patch_size > 0 else None
        overrides["hemicube_resolution"] = int(props.hemicube_resolution)
        overrides["tolerance"] = float(props.tolerance)
        overrides["method"] = props.method
        overrides["near_elements"] = bool(props.near_elements)
        overrides["contact_refine"] = int(props.contact_refine)
        overrides["time_budget"] = float(props.time_budget) if props.time_budget > 0 else None
    try:
        return rc.Settings.preset(quality, **overrides)
    except rc.RadiosityError as e:
        raise BakeError(f"Advanced settings: {e}") from None


def _depsgraph(scene):
    ctx = bpy.context
    if ctx.scene == scene:
        return ctx.evaluated_depsgraph_get(), ctx.view_layer
    view_layer = scene.view_layers[0]
    dg = view_layer.depsgraph
    dg.update()
    return dg, view_layer


class BakeJob:
    """A bake that advances in small steps: step() until it returns True, preview() to write the
    current estimate, finish() to write the final (or partial, after cancel()) result and report."""

    def __init__(self, scene, *, quality=None, target=None, selected_only=None, settings=None,
                 lightmap_dir=None, texel_density=None, lightmap_content=None, lightmap_atlas=None,
                 back_texels=None, on_stage=None, background=False):
        """on_stage(progress): the solver's setup stages (reading faces, contact lines, patches, buried
        points), before the first step; returning False cancels. background: the setup, then the
        solve, run in threads of their own (solve_worker) while step() only polls them and returns at
        once (the UI stays live; the message says the stage); the lightmap phase, which writes bpy
        data, runs in step() a slice at a time either way.
        lightmap_atlas ('shared' / 'object') and back_texels (True: every two-sided mesh) override the
        scene's Atlas and the objects' Back Texels."""
        self.t0 = time.perf_counter()
        self.scene = scene
        props = getattr(scene, "radiosity", None)
        quality = quality or (props.quality if props is not None else defaults.QUALITY)
        target = (target or (props.target if props is not None else defaults.TARGET)).upper()
        if target not in TARGETS:
            raise BakeError(f"Unknown target '{target}': use one of {', '.join(t.lower() for t in TARGETS)}")
        if selected_only is None:
            selected_only = props is not None and props.selection == "SELECTED"
        self.quality = quality
        self.target = target
        self.settings = settings if settings is not None else settings_for(props, quality)
        self.notes = []
        self.lightmap_seconds = 0.0   # the lightmap phase's estimated time (preflight)
        from .properties import retire_unknown_roles
        retired = retire_unknown_roles(scene.objects)
        if retired:
            self.notes.append(f"Role 'Receive Only' no longer exists (it was always baked as Normal): "
                              f"{report.names(retired)} set to Normal")
        self.lightmap = None
        if target in ("LIGHTMAP", "BOTH"):
            self.lightmap = lightmap_options(props, lightmap_dir=lightmap_dir, texel_density=texel_density,
                                             content=lightmap_content, atlas=lightmap_atlas, back_texels=back_texels)

        # Preview materials show the lightmap as emission: the solver must see the user's materials.
        from . import lightmap_bake
        self.previewed = {ob.name: lightmap_bake.preview_source(ob) for ob in scene.objects
                          if ob.get(lightmap_bake.PREVIEW_STATE) is not None}   # name -> what it previews
        for name in self.previewed:
            lightmap_bake.disable_preview(bpy.data.objects[name])
        self.copies = []
        try:
            depsgraph, view_layer = _depsgraph(scene)
            self.extraction = extract.extract(scene, depsgraph, selected_only=selected_only, view_layer=view_layer)
            # text, curves, instances, topology-changing modifiers: a baked copy takes the result
            self.copies = baked_copies.create(scene, self.extraction)
            self.depsgraph = depsgraph
            self.writer = writeback.Writer(self.extraction)
            if not self.writer.targets:
                raise BakeError("No mesh can take the result: " + ("; ".join(self.writer.lines) or "none is writable"))
            self.preflight_warnings = self._check_lightmaps() if self.lightmap is not None else []
            self.solver, self.plan_before, self._setup_stage, self._setup_error = None, [], None, None
            self._result, self._n_written = None, 0
            self._lightmap_steps, self._lm_progress, self._lm_outcome = None, None, None
            self._lm_t0, self._lm_phase, self._lm_fraction = 0.0, "", 0.0
            # the colour attributes' evaluation after the solve (_iter_final): its steps when
            # step() runs them, when it began, how far it is, and where a stop left it
            self._final_steps, self._final_t0, self._final_fraction, self._final_progress = None, None, 0.0, None
            self._final_stop = None   # ("solve" | "final", fraction done) once a stop interpolated the values
            self._gathers, self.final_seconds = False, 0.0
            self._shown_fraction = 0.0
            self._worker = None   # the solve's thread (background bakes), from the end of the setup
            self.cancelled = False
            self.done = False
            if background:
                self._setup_thread = threading.Thread(target=self._build_solver, args=(on_stage, True), daemon=True)
                self._setup_thread.start()
            else:
                self._setup_thread = None
                self._build_solver(on_stage)
        except BaseException:
            self._remove_copies()
            self._restore_previews()
            raise

    def _check_lightmaps(self):
        """Before the solve: the texel budget (densities capped to the image size) and room for the
        UV maps. Raises BakeError; returns warnings for the report."""
        from . import lightmap_bake
        o = self.lightmap
        densities, warnings, texels = preflight.texel_budget(self.writer.targets, self._asked_density, o["max_size"],
                                                             back_texels=self._back_texels)
        o["densities"] = densities
        self.lightmap_seconds = self._lightmap_base = scene_estimate.lightmap_seconds(texels, len(self.writer.targets))
        self._lightmap_texels = texels
        preflight.check_uv_room(self.writer.targets, (lightmap_bake.UV_NAME, lightmap_bake.UV_BACK_NAME),
                                back_texels=self._back_texels)
        return warnings

    def _asked_density(self, ob):
        own = float(getattr(getattr(ob, "radiosity", None), "texel_density", 0.0) or 0.0)
        return own if own > 0 else self.lightmap["texel_density"]

    def _back_texels(self, ob):
        """Does this object's two-sided mesh get texels of its own on its back?"""
        asked = self.lightmap["back_texels"]
        if asked is not None:
            return bool(asked)
        return bool(getattr(getattr(ob, "radiosity", None), "lightmap_back", False))

    def _density(self, ob):
        return self.lightmap.get("densities", {}).get(ob.name) or self._asked_density(ob)

    def _build_solver(self, on_stage, in_thread=False):
        def stage(p):
            self._setup_stage = p
            if self.cancelled:
                return False
            return None if on_stage is None else on_stage(p)

        try:
            try:
                self.solver = rc.Solver(self.extraction.scene, self.settings, on_stage=stage)
            except rc.Cancelled as e:
                raise BakeError(f"The bake was cancelled before the first shot ({e}): nothing was written") from None
            except rc.RadiosityError as e:
                raise BakeError(f"The scene cannot be solved: {e}") from None
        except BakeError as e:
            if not in_thread:
                raise
            self._setup_error = e
            return
        # what the solver will simulate and why, known before the first shot (the panel shows it
        # while the bake runs; the batch command prints it first)
        self.plan_before = ["Plan before the bake:", *plan_lines(self.solver.plan)]
        # the colour attributes' evaluation after the solve (minutes where the plan gathers at every
        # corner): its share of the progress bar
        self._gathers = bool(getattr(self.solver, "plan", None) and self.solver.plan.needs.get("final_gather"))
        if self.writes_attributes:
            self.final_seconds = rc.estimate.evaluation_seconds(self.writer.evaluations, self.settings, self._gathers)
        if getattr(self, "_lightmap_texels", 0):
            # each texel is evaluated at least once (where the plan gathers, the final gather's rays)
            self.lightmap_seconds = self._lightmap_base + rc.estimate.evaluation_seconds(
                self._lightmap_texels, self.settings, self._gathers)
        # the whole bake's estimate: the setup already spent, then the solve from the counts the
        # solver now knows, the colour attributes' evaluation and the lightmaps' texels
        stage = getattr(self.solver, "stage_seconds", {}) or {}
        self.estimate_before = float(stage.get("setup", 0.0)) \
            + float(getattr(self.solver, "estimated_seconds", 0.0) or 0.0) + self.final_seconds + self.lightmap_seconds
        if not in_thread:
            self._show_plan()

    def _show_plan(self):
        props = getattr(self.scene, "radiosity", None)
        if props is not None:
            props.last_report = "\n".join(self.plan_before)

    def _setting_up(self):
        """True while the background setup runs; raises its error once it has failed."""
        t = self._setup_thread
        if t is None:
            return False
        if t.is_alive():
            return True
        self._setup_thread = None
        if self._setup_error is not None:
            self._remove_copies()
            self._restore_previews()
            raise self._setup_error
        self._show_plan()
        if not self.cancelled:
            self._worker = SolveWorker(self.solver, preview=self._preview_values, final=self._iter_final)
        return False

    @property
    def _set_up(self):
        # the solver exists and its setup thread is over (that thread sets self.solver before it
        # ends: until step() has seen it end, the solver is not the main thread's to read)
        return self.solver is not None and self._setup_thread is None

    @property
    def writes_attributes(self):
        return self.target in ("VERTEX", "BOTH")

    def _remove_copies(self):
        # a bake that writes nothing leaves no baked copies (their originals are shown again)
        if self.copies:
            baked_copies.remove(self.scene)
            self.copies = []

    def _restore_previews(self):
        from . import lightmap_bake
        for name, source in dict(self.previewed).items():
            ob = bpy.data.objects.get(name)
            if ob is not None:
                lightmap_bake.restore_preview(ob, source)
        self.previewed = {}

    # -- stepping
    def step(self, seconds=0.03):
        if self._setting_up():
            if self.cancelled:
                self._setup_thread.join()
                self._setup_thread, self.done = None, True
                self._remove_copies()
                self._restore_previews()
                raise BakeError("The bake was cancelled before the first shot: nothing was written")
            time.sleep(min(seconds, 0.05))
            return False
        if self.done:
            return True
        if self._worker is not None:
            return self._poll_worker(seconds)
        if self.cancelled:
            return True
        if self._lightmap_steps is not None:
            self.done = self._lightmap_step(seconds)
            return self.done
        if self._final_steps is not None:
            return self._final_step(seconds)
        try:
            solved = bool(self.solver.step(seconds=seconds))
        except rc.RadiosityError as e:
            raise BakeError(f"The solver stopped: {e}") from None
        if solved:   # the next steps evaluate the colour attributes, then the lightmaps, a slice at a time
            self._final_steps = self._iter_final(self.solver)
        return False

    def _final_step(self, seconds):
        """Advance the colour attributes' evaluation by about `seconds` (at least one of its steps);
        at its end write them, then start the lightmaps or end the bake."""
        t0 = time.perf_counter()
        while True:
            try:
                next(self._final_steps)
            except StopIteration as stop:
                self._final_steps = None
                self._write_attributes(*stop.value)
                if self.lightmap is not None:
                    self._start_lightmaps()
                    return False
                self.done = True
                return True
            if time.perf_counter() - t0 >= seconds:
                return False

    def _poll_worker(self, seconds):
        """step() while the solve runs in its thread: True once it has ended, or after Esc."""
        if not self._take_worker_result():
            time.sleep(min(seconds, 0.005))   # a caller polling in a loop leaves the worker the GIL
            return False
        if self.cancelled:
            return True
        if self.lightmap is not None:
            self._start_lightmaps()
            return False
        self.done = True
        return True

    def _take_worker_result(self):
        """Once the solve's thread has ended: its result and the attributes' values, written now
        (bpy data, on this thread); False while it still runs."""
        w = self._worker
        try:
            if not w.poll():
                return False
        except rc.RadiosityError as e:
            self._worker = None
            raise BakeError(f"The solver stopped: {e}") from None
        except BaseException:
            self._worker = None
            raise
        self._worker = None
        result, values = w.final_value
        self._write_attributes(result, values)
        return True

    @property
    def solve_thread(self):
        """The solve's thread (a SolveWorker) while it runs, else None."""
        return self._worker

    @property
    def result(self):
        """The solution once the solve has ended (the final or, after cancel(), the partial one)."""
        return self._result

    @property
    def stopping(self):
        """True after cancel() while the solve's thread is still finishing its step."""
        return self.cancelled and self._worker is not None and self._worker.running

    # the solve's thread calls these between its steps and at its end: numpy only, no bpy data
    def _preview_values(self, solver):
        try:
            return self.writer.values(solver.result(preview=True))
        except rc.RadiosityError as e:
            raise BakeError(f"The preview cannot be written: {e}") from None

    def _iter_final(self, solver):
        """The solve's end as a generator (run by the solve's thread, else by step()): the result and
        the colour attributes' values, evaluated in the core's bounded steps (a final gather at every
        corner takes minutes on a large scene) with a Progress between two; returns (result, values).
        After cancel() it stops between two steps, or does not start, and interpolates the values
        between elements instead (solver.result(preview=True): no gather rays, a second where the
        gather takes minutes); where the plan does not gather, that is what it evaluates anyway."""
        try:
            result = solver.result()
            if not self.writes_attributes:
                return result, None
            start, self._final_t0 = solver.progress, time.perf_counter()
            steps, started = self.writer.iter_values(result), False
            while not self.cancelled:
                try:
                    f = next(steps)
                except StopIteration as stop:
                    return result, stop.value
                started = True
                self._final_fraction = max(self._final_fraction, min(float(f), 1.0))
                self._final_progress = self._final_report(start)
                yield self._final_progress
            steps.close()
            if self._gathers:
                self._final_stop = ("final" if started else "solve", self._final_fraction)
            return result, self.writer.values(solver.result(preview=True))
        except rc.RadiosityError as e:
            raise BakeError(f"The result cannot be written: {e}") from None

    def _final_report(self, start):
        """The Progress of the colour attributes' evaluation: the solve's last, with this stage."""
        n = self.writer.corners
        done = min(int(round(self._final_fraction * n)), n)
        stage = f"colour attributes{' (final gather)' if self._gathers else ''}: {done:,} of {n:,} corners"
        spent = time.perf_counter() - self._final_t0
        f = self._final_fraction
        # from the phase's own pace once it has one, else from its estimate
        eta = spent / f * (1 - f) if f > 0.02 else max(self.final_seconds - spent, 0.0)
        return dataclasses.replace(start, elapsed=start.elapsed + spent, stage=stage, eta=eta)

    def _solver_progress(self):
        # while the thread solves, the progress it posted after its last step: the solver's arrays
        # are its own then (a step may be resizing them)
        if self._worker is not None:
            return self._worker.progress
        return self._final_progress if self._final_progress is not None else self.solver.progress

    @property
    def fraction(self):
        """Progress in [0, 1]: the solve's share (the unsent energy on a log scale towards the
        tolerance, or the time budget), then the lightmap phase's, each weighted by its estimated time."""
        if self.done:
            return 1.0
        if not self._set_up:
            return 0.0
        solve_share, final_share = self._shares()
        if self._lightmap_steps is not None:
            done = solve_share + final_share
            f = min(done + (1 - done) * self._lm_fraction, 0.999)
        elif self._final_t0 is not None:
            f = min(solve_share + final_share * self._final_fraction, 0.999)
        else:
            f = solve_share * self._solve_fraction()
        # the unsent energy can rise for a while (refinement adds elements): the bar never goes back
        self._shown_fraction = max(self._shown_fraction, float(f))
        return self._shown_fraction

    def _shares(self):
        """The solve's and the colour attributes' shares of the bar (the lightmaps have the rest)."""
        solve = max(float(getattr(self.solver, "estimated_seconds", 0.0) or 0.0), 0.1)
        lightmaps = max(self.lightmap_seconds, 0.1) if self.lightmap is not None else 0.0
        total = solve + self.final_seconds + lightmaps
        return solve / total, self.final_seconds / total

    def _solve_fraction(self):
        p = self._solver_progress()
        tol = float(getattr(self.settings, "tolerance", 0.01) or 0.01)
        r = float(getattr(p, "residual", 1.0) or 0.0)
        f = 1.0 if r <= tol else (math.log(max(r, 1e-300)) / math.log(tol) if 0 < tol < 1 and r < 1 else 0.0)
        budget = getattr(self.settings, "time_budget", None)
        if budget:
            f = max(f, float(p.elapsed) / float(budget))
        return float(min(max(f, 0.0), 0.999))

    @property
    def eta(self):
        if not self._set_up:
            return getattr(self._setup_stage, "eta", None)
        if self._lightmap_steps is not None:
            f, spent = self._lm_fraction, time.perf_counter() - self._lm_t0
            if f > 0.02:   # from the phase's own pace once it has one, else from its estimate
                return spent / f * (1 - f)
            return max(self.lightmap_seconds - spent, 0.0)
        eta = getattr(self._solver_progress(), "eta", None)
        if eta is not None and self._final_t0 is None:
            eta += self.final_seconds
        if eta is not None and self.lightmap is not None:
            eta += self.lightmap_seconds
        return eta

    @property
    def phase(self):
        """'setup', 'solve', 'attributes' (the colour attributes' evaluation after the solve),
        'lightmaps' or 'done': what the progress bar is following."""
        if self.done:
            return "done"
        if not self._set_up:
            return "setup"
        if self._lightmap_steps is not None:
            return "lightmaps"
        return "attributes" if self._final_t0 is not None else "solve"

    @property
    def message(self):
        if not self._set_up:
            return setup_message(self._setup_stage)
        if self._lightmap_steps is not None:
            return f"Radiosity lightmaps: {self._lm_phase}, {self._lm_fraction:.0%}{report.eta_text(self.eta)}"
        if self.stopping:
            if self._final_t0 is not None and self._gathers:
                return ("Radiosity: stopped, writing the colour attributes interpolated between elements "
                        "(no final gather)")
            return "Radiosity: cancelling after the current step, keeping the result so far"
        p = self._solver_progress()
        if self._final_t0 is not None:
            stage = getattr(p, "stage", "")
            stage = stage if stage.startswith("colour") else "colour attributes"
            return f"Radiosity {stage}{report.eta_text(self.eta)}"
        eta = self.eta
        stage = getattr(p, "stage", "")
        long_step = self._worker.in_step_for if self._worker is not None else 0.0
        return (f"Radiosity{' (' + stage + ')' if stage else ''}: {int(p.shots)} shots, unsent {float(p.residual):.2%}"
                + (f", about {eta:.0f} s left" if eta is not None else "")
                + (f", one long step {long_step:.0f} s so far" if long_step >= 2.0 else ""))

    def preview(self):
        """Write the current partial solution to the attributes (the viewport shows it); nothing for
        a lightmap-only bake (it writes no attributes)."""
        if not self.writes_attributes or not self._set_up or self._lightmap_steps is not None or self.done \
                or self._final_t0 is not None:   # the final values are on their way
            return
        if self._worker is not None:   # the thread evaluates it between its steps; written here
            values = self._worker.take_preview()
            if values is not None:
                self.writer.store(values)
            self._worker.request_preview()
            return
        try:
            self.writer.write(self.solver.result(preview=True))
        except rc.RadiosityError as e:
            raise BakeError(f"The preview cannot be written: {e}") from None

    def cancel(self):
        """Esc: the solve stops after its current step (a threaded one ends while step() polls; the
        lightmap phase at its next slice) and finish() keeps the result so far."""
        self.cancelled = True
        if self._worker is not None:
            self._worker.stop()
        elif self.solver is not None and hasattr(self.solver, "cancel"):
            self.solver.cancel()  # the core then marks its stats as cancelled

    def abandon(self):
        """After cancel(), instead of finish() while nothing is written yet: end the bake without
        writing (the baked copies go, the previews come back). True if it did; False once something
        was written or the solve's thread still runs (finish() then keeps the result)."""
        if self._result is not None or self._worker is not None or self.solver is None:
            return False
        if self._final_steps is not None:
            self._final_steps.close()
            self._final_steps = None
        self._remove_copies()
        self._restore_previews()
        self.done = True
        return True

    def finish(self):
        try:
            if self._worker is not None:   # finish() while the thread still solves: wait for it
                self._worker.join()
                self._take_worker_result()
            if self._result is None:     # cancelled during the solve or its final values: write them now
                steps, self._final_steps = self._final_steps or self._iter_final(self.solver), None
                self._write_attributes(*rc.stages.run(steps))
            result, n = self._result, self._n_written
            lm_lines, records = [], []
            if self.lightmap is not None:
                records, lm_lines = self._end_lightmaps()
        finally:
            self._restore_previews()
        props = getattr(self.scene, "radiosity", None)
        if props is not None:   # the preview's source follows what this bake wrote
            from .properties import follow_bake
            follow_bake(props, lightmaps=bool(records), attributes=self.writes_attributes and n > 0)
        seconds = time.perf_counter() - self.t0
        stats = _plain(dict(result.stats))
        stats.update(self.extraction.counts)
        stats["meshes_written"] = n
        stats["estimate_before"] = getattr(self, "estimate_before", None)
        stats["cancelled"] = bool(self.cancelled or stats.get("cancelled", False))
        if self.lightmap is not None:
            stats["lightmaps"] = records
        if self._gathers and self.writes_attributes:
            # how much of the final gather the colour attributes got: 1 all of it, else interpolated
            stats["final_gather_done"] = self._final_stop[1] if self._final_stop is not None else 1.0
        lines, warnings = self._report_lines(result, stats, seconds, lm_lines)
        report = BakeReport(ok=True, cancelled=stats["cancelled"], lines=lines, stats=stats, seconds=seconds,
                            warnings=warnings)
        if props is not None:
            props.last_report = "\n".join(lines)
        return report

    def _report_lines(self, result, stats, seconds, lm_lines):
        """(lines, warnings) of the finished bake, in the words of report.py."""
        warnings = list(self.extraction.warnings) + list(self.writer.warnings) + list(self.preflight_warnings)
        warnings += report.solver_warnings(stats.get("warnings") or [], self.extraction, self.depsgraph)
        notes = self.notes + list(self.writer.notes)
        stop = self._final_stop
        if stop is not None and stop[0] == "final":
            warnings.append(f"Final gather stopped at {stop[1]:.0%} of the corners: the colour attributes are "
                            "interpolated between elements, without its rays (bake again for the gathered ones)")
        elif stop is not None:
            notes.append("Colour attributes interpolated between elements: the final gather does not run on a "
                         "cancelled solve")
        results = []
        if self.writes_attributes:
            n, back = stats["meshes_written"], self.writer.n_back
            results.append(f"Wrote '{writeback.FRONT}' to {n} meshes"
                           + (f" ('{writeback.BACK}' too on {back} two-sided ones)" if back else ""))
        for line in lm_lines:   # bake_objects' lines: what it wrote, else something to look at
            (results if line.startswith(("Wrote ", "Lightmap seams")) else warnings).append(line)
        plan = getattr(result, "plan", None)
        plan_part = []
        if getattr(plan, "needs", None):
            plan_part = ["Plan (what each decision cost or saved):", *plan_lines(plan, stats)]
            stats["plan_reasons"] = dict(getattr(plan, "reasons", {}))
        return report.assemble(head=self.extraction.lines, notes=notes,
                               warnings=warnings, stats_lines=report.stat_lines(stats, self.quality, seconds),
                               plan=plan_part, results=results)

    # -- the lightmap phase, driven a slice at a time by step()
    def _write_attributes(self, result=None, values=None):
        """Write the solution (result and values: the solve's thread already evaluated them)."""
        try:
            self._result = result if result is not None else self.solver.result()
            if not self.writes_attributes:
                self._n_written = 0
            elif values is not None:
                self._n_written = self.writer.store(values)
            else:
                self._n_written = self.writer.write(self._result)
        except rc.RadiosityError as e:
            raise BakeError(f"The result cannot be written: {e}") from None

    def _start_lightmaps(self):
        from . import lightmap_bake
        if self._result is None:
            self._write_attributes()
        o = self.lightmap
        self.writer.prepare()   # linked duplicates get their own mesh before their UV maps are set
        options = dict(texel_density=self._density, padding=o["padding"], max_size=o["max_size"],
                       content=o["content"], preview=False, half=o["half"], unwrap_again=o["unwrap_again"],
                       rgbm_range=o["rgbm_range"], stitch_across=True, atlas=o["atlas"],
                       back_texels=self._back_texels, face_emission=self.extraction.face_emission)
        steps = getattr(lightmap_bake, "iter_bake_objects", None)
        if steps is not None:
            self._lightmap_steps = steps(self._result, self.writer.targets, o["directory"], **options)
        else:   # a lightmap_bake without the generator: one object per step
            self._lightmap_steps = _per_object_steps(lightmap_bake, self._result, self.writer.targets,
                                                     o["directory"], options)
        self._lm_t0 = time.perf_counter()
        self._lm_phase, self._lm_fraction = "starting", 0.0

    def _lightmap_step(self, seconds):
        """Advance the lightmap phase by about `seconds` (at least one of its steps); True when done."""
        t0 = time.perf_counter()
        try:
            while True:
                try:
                    p = next(self._lightmap_steps)
                except StopIteration as stop:
                    self._lm_outcome = stop.value
                    self._lm_fraction = 1.0
                    return True
                self._lm_progress = p
                self._lm_phase, self._lm_fraction = p.phase, float(p.fraction)
                if time.perf_counter() - t0 >= seconds:
                    return False
        except rc.RadiosityError as e:
            raise BakeError(f"The lightmaps cannot be baked: {e}") from None
        except OSError as e:
            raise BakeError(f"The lightmaps cannot be written to {self.lightmap['directory']}: "
                            f"{e.strerror or e}") from None

    def _end_lightmaps(self):
        """(records, lines) of the lightmap phase: all of them, or after Esc what was written and a
        line naming what was not."""
        if self._lightmap_steps is None:      # cancelled during the solve: no lightmap phase
            names = [ob.name for _c, ob in self.writer.targets]
            during = "the final gather" if self._final_stop is not None and self._final_stop[0] == "final" \
                else "the solve"
            return [], [f"Lightmaps not baked (cancelled during {during}): {report.names(names)}"]
        if self._lm_outcome is None and not self.cancelled:
            while not self._lightmap_step(1.0):    # finish() before the phase ended: complete it
                pass
        if self._lm_outcome is not None:
            records, lines = self._lm_outcome
        else:
            self._lightmap_steps.close()           # Esc: stop; keep what was written
            p = self._lm_progress
            records, lines = (list(p.records), list(p.lines)) if p is not None else ([], [])
            written = {r["object"] for r in records}
            missing = [ob.name for _c, ob in self.writer.targets if ob.name not in written]
            if missing:
                lines.append(f"Lightmaps not written (cancelled during '{self._lm_phase}'): {report.names(missing)}"
                             + (f"; kept the {len(records)} written" if records else ""))
        relative_image_paths(records)
        return records, lines


def _per_object_steps(lightmap_bake, result, targets, directory, options):
    """iter_bake_objects' protocol over bake_objects, one object per step (no seams across objects)."""
    from types import SimpleNamespace
    records, lines = [], []
    options = dict(options, stitch_across=False)
    for k, target in enumerate(targets):
        yield SimpleNamespace(phase=f"lightmap of {target[1].name}", fraction=k / max(len(targets), 1),
                              records=records, lines=lines)
        r, l = lightmap_bake.bake_objects(result, [target], directory, **options)
        records += r
        lines += [x for x in l if not x.startswith("Wrote ")]
    if records:
        lines.append(f"Wrote {len(records)} lightmaps ({options['content']}) to {directory}")
    return records, lines


def lightmap_options(props, *, lightmap_dir=None, texel_density=None, content=None, atlas=None, back_texels=None):
    """The lightmap settings of a bake: the arguments given, else the scene's (props), else defaults.
    The folder is resolved here so that a bad one fails before the solve, not after. back_texels
    None leaves it to each object's Back Texels."""
    def get(name, default):
        return getattr(props, name, default) if props is not None else default

    density = float(texel_density if texel_density is not None else get("texel_density", defaults.TEXEL_DENSITY))
    if not (density > 0 and math.isfinite(density)):
        raise BakeError(f"Texel density must be a positive number of texels per unit, not {density:g}")
    content = (content or get("lightmap_content", defaults.LIGHTMAP_CONTENT)).lower()
    if content not in CONTENTS:
        raise BakeError(f"Unknown lightmap content '{content}': use one of {', '.join(CONTENTS)}")
    atlas = (atlas or get("lightmap_atlas", defaults.LIGHTMAP_ATLAS)).lower()
    if atlas not in defaults.ATLAS_MODES:
        raise BakeError(f"Unknown lightmap atlas '{atlas}': use one of {', '.join(defaults.ATLAS_MODES)}")
    folder = lightmap_dir if lightmap_dir else (get("lightmap_dir", "") or DEFAULT_LIGHTMAP_DIR)
    if folder.startswith("//"):
        if not bpy.data.filepath:
            raise BakeError(f"Save the .blend file first: lightmaps go to '{folder}' beside it "
                            "(or set an absolute Lightmap Folder)")
        folder = bpy.path.abspath(folder)
    folder = os.path.abspath(os.path.expanduser(folder))
    if os.path.exists(folder) and not os.path.isdir(folder):
        raise BakeError(f"Lightmap folder {folder} is a file")
    preflight.check_folder(folder)
    return {"directory": folder, "texel_density": density, "content": content, "atlas": atlas,
            "back_texels": None if back_texels is None else bool(back_texels),
            "padding": int(get("lightmap_padding", defaults.LIGHTMAP_PADDING)),
            "max_size": int(get("lightmap_max_size", defaults.LIGHTMAP_MAX_SIZE)),
            "half": not bool(get("lightmap_float", False)),
            "rgbm_range": 8.0 if bool(get("lightmap_rgbm", False)) else None,
            "unwrap_again": bool(get("lightmap_unwrap_again", False))}


def relative_image_paths(records):
    """Store the lightmap images' paths relative to the saved .blend ('//...'), so that the file and
    its lightmaps folder can move together (saving elsewhere remaps them). Unsaved files, and folders
    Blender cannot reach relatively (another drive), keep absolute paths."""
    if not bpy.data.filepath:
        return
    for rec in records:
        image = bpy.data.images.get(rec["image"])
        if image is None:
            continue
        try:
            image.filepath = bpy.path.relpath(bpy.path.abspath(image.filepath))
        except ValueError:
            pass


def _plain(d):
    # numpy arrays and scalars -> lists and floats, so a batch command can print or dump them as JSON.
    out = {}
    for k, v in d.items():
        if isinstance(v, np.ndarray):
            out[k] = v.tolist()
        elif isinstance(v, np.generic):
            out[k] = v.item()
        else:
            out[k] = v
    return out


def run_bake(scene, *, quality=None, target=None, selected_only=None, progress=None,
             lightmap_dir=None, texel_density=None, lightmap_content=None, lightmap_atlas=None,
             back_texels=None, on_plan=None, keep_partial=True):
    """Bake `scene` to completion. progress(fraction, message) is called between steps; returning
    False cancels, keeping the partial result (keep_partial=False: a cancel before anything is
    written ends there, writing nothing; the batch command saves nothing after Ctrl+C, and the
    partial result's colour attributes would be seconds of work for nothing). on_plan(lines) gets
    the solver's plan before the first step. Raises BakeError for a scene that cannot be baked.
    quality, target and selected_only default to the scene's settings (scene.radiosity). Targets
    LIGHTMAP and BOTH write lightmap images into lightmap_dir (default: the scene's Lightmap Folder,
    '//lightmaps' beside the saved .blend): with lightmap_atlas 'shared' a few images the objects
    share, `<scene>_lightmap_<n>.exr`, with 'object' one `<object>_radiosity.exr` each (default: the
    scene's Atlas); at texel_density texels per scene unit (default: the scene's; objects with
    their own density keep it) holding lightmap_content ('radiance', 'irradiance' or 'indirect';
    default: the scene's). back_texels True gives every two-sided mesh back texels (default: each
    object's Back Texels)."""
    def on_stage(p):
        # the setup has no partial result to keep: only a progress that says the user asked to stop
        # (the batch command's Ctrl+C sets its `cancel`) ends it; a False return ends the solve
        if progress is not None:
            progress(0.0, setup_message(p))
            if getattr(progress, "cancel", False):
                return False
        return None

    job = BakeJob(scene, quality=quality, target=target, selected_only=selected_only, lightmap_dir=lightmap_dir,
                  texel_density=texel_density, lightmap_content=lightmap_content, lightmap_atlas=lightmap_atlas,
                  back_texels=back_texels, on_stage=on_stage)
    if on_plan is not None:
        on_plan(job.plan_before)
    while not job.step(0.1):
        if progress is not None and progress(job.fraction, job.message) is False:
            job.cancel()
            if not keep_partial and job.abandon():
                return BakeReport(ok=False, cancelled=True, lines=["Cancelled: nothing written"],
                                  seconds=time.perf_counter() - job.t0)
            break
    report = job.finish()
    if progress is not None and not report.cancelled:
        progress(1.0, "Radiosity: done")
    return report


def clear(scene):
    """Remove the add-on's attributes, lightmap UV maps, lightmap images and previews from `scene`'s
    meshes (the files on disk stay) and give linked duplicates their shared mesh back. Returns the
    report lines."""
    from . import lightmap_bake
    names = writeback.clear(scene)
    lm = lightmap_bake.clear_lightmaps([ob for ob in scene.objects if ob.type == "MESH" and ob.data is not None
                                        and ob.data.library is None])
    shared, kept = writeback.share_again(scene)
    copies = baked_copies.remove(scene)
    lines = [f"Cleared {len(names)} meshes"] if names else []
    if lm:
        lines.append(f"Removed the lightmaps of {len(lm)} objects (the files stay on disk)")
    if copies:
        lines.append(f"Removed {len(copies)} baked copies and showed what they stood for again")
    if shared:
        lines.append(f"Linked duplicates share their mesh again: {report.names(shared)}")
    if kept:
        lines.append(f"Kept the own mesh of {report.names(kept)}: edited since the bake, so it no longer "
                     "matches the mesh it shared (link it again by hand, Ctrl+L > Link Object Data)")
    lines = lines or ["Nothing to clear"]
    if getattr(scene, "radiosity", None) is not None:
        scene.radiosity.last_report = "\n".join(lines)
    return lines

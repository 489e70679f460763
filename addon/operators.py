"""Bake and Clear operators. Bake is modal in the UI (its timer polls the bake, whose setup and solve
run in threads of their own, writes the live preview and steps the lightmap phase; Esc cancels) and
runs to completion in execute() for scripts and background mode."""
import time
import traceback

import bpy

from . import bake, lightmap_bake, properties, scene_estimate

STEP_SECONDS = 0.03
PREVIEW_EVERY = 0.25  # seconds between attribute rewrites while baking: the viewport needs no more


def _object_mode(context):
    # Edit mode keeps its own copy of the mesh and would overwrite the attributes on exit.
    if context.object is not None and context.object.mode != "OBJECT" and bpy.ops.object.mode_set.poll():
        bpy.ops.object.mode_set(mode="OBJECT")


class BakeTicker:
    """What the modal Bake does on each timer event, the UI aside: poll the job (a slice of the
    lightmap phase, else a look at the threads), and write the live preview when it is due."""

    def __init__(self, job):
        self.job = job
        self._last_preview = time.perf_counter()

    def __call__(self):
        """True once the bake has ended (solved, or stopped after cancel())."""
        done = self.job.step(STEP_SECONDS)
        now = time.perf_counter()
        if not done and now - self._last_preview > PREVIEW_EVERY:
            self.job.preview()  # the viewport shows the estimate so far
            self._last_preview = now
        return done


def _run_modal(op, context):
    """Start a modal operator's timer (its steps come on it) and its handler."""
    wm = context.window_manager
    op._timer = wm.event_timer_add(STEP_SECONDS, window=context.window)
    wm.modal_handler_add(op)
    return {"RUNNING_MODAL"}


def _stop_timer(op, context):
    if op._timer is not None:
        context.window_manager.event_timer_remove(op._timer)
        op._timer = None


def _report_lines(op, report):
    # one line in the status bar; the whole report stays in the Last Bake panel
    op.report({"WARNING"} if report.cancelled or report.warnings else {"INFO"}, report.status_line)


class RADIOSITY_OT_bake(bpy.types.Operator):
    """Bake diffuse global illumination into the 'Radiosity' colour attribute and/or lightmaps"""
    bl_idname = "radiosity.bake"
    bl_label = "Bake Radiosity"
    bl_options = {"REGISTER", "UNDO"}

    _job = None
    _timer = None
    _tick = None
    _failed = False   # an unexpected error cancelled the bake: it ends once the solve's thread stops

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not context.scene.radiosity.is_baking

    def _start(self, context):
        _object_mode(context)
        try:
            # the solver's setup runs beside the UI: a scene of 10^5 faces takes seconds to mesh
            return bake.BakeJob(context.scene, target=context.scene.radiosity.target, background=True)
        except bake.BakeError as e:
            self.report({"ERROR"}, str(e))
            context.scene.radiosity.last_report = f"Error: {e}"
            return None
        except Exception as e:  # noqa: BLE001
            traceback.print_exc()
            self.report({"ERROR"}, f"Radiosity bake failed: {e}")
            return None

    def execute(self, context):
        try:
            _object_mode(context)
            props = context.scene.radiosity
            report = bake.run_bake(context.scene, target=props.target)
        except bake.BakeError as e:
            self.report({"ERROR"}, str(e))
            context.scene.radiosity.last_report = f"Error: {e}"
            return {"CANCELLED"}
        except Exception as e:  # noqa: BLE001  (a bug must reach the user as a message, not a crash)
            traceback.print_exc()
            self.report({"ERROR"}, f"Radiosity bake failed: {e}")
            return {"CANCELLED"}
        _report_lines(self, report)
        return {"FINISHED"}

    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)  # modal operators get no events in background mode
        job = self._start(context)
        if job is None:
            return {"CANCELLED"}
        self._job = job
        self._tick, self._failed = BakeTicker(job), False
        props = context.scene.radiosity
        props.is_baking, props.progress, props.progress_text = True, 0.0, "Radiosity: starting"
        context.window_manager.progress_begin(0, 1000)
        return _run_modal(self, context)

    def modal(self, context, event):
        if event.type == "ESC":
            # the solve's thread ends its current step first: the timer polls it until then, and
            # the UI stays live meanwhile
            self._job.cancel()
            return {"RUNNING_MODAL"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if self._failed:
            return {"RUNNING_MODAL"} if self._job.stopping else self._end(context)
        try:
            done = self._tick()
        except bake.BakeError as e:   # the setup or the solve found the scene cannot be solved
            by_user = self._job.cancelled   # Esc during the setup: nothing to keep
            self.report({"WARNING"} if by_user else {"ERROR"}, str(e))
            self._job.cancel()
            self._end(context, quiet=by_user)
            context.scene.radiosity.last_report = str(e) if by_user else f"Error: {e}"
            return {"CANCELLED"}
        except Exception as e:  # noqa: BLE001  (e.g. an object deleted while baking)
            traceback.print_exc()
            self.report({"ERROR"}, f"Radiosity bake failed: {e}")
            self._job.cancel()
            self._failed = True
            return {"RUNNING_MODAL"} if self._job.stopping else self._end(context)
        props = context.scene.radiosity
        props.progress, props.progress_text = self._job.fraction, self._job.message
        context.window_manager.progress_update(int(1000 * props.progress))
        context.workspace.status_text_set(f"{props.progress_text}  (Esc cancels, keeping the result)")
        for area in context.screen.areas:
            if area.type in {"VIEW_3D", "PROPERTIES"}:
                area.tag_redraw()
        if done:
            return self._end(context)
        return {"RUNNING_MODAL"}

    def cancel(self, context):
        # Blender ends the operator itself (another file opened, the window closed): the solve's
        # thread must not go on solving a scene nobody waits for
        if self._job is not None:
            self._job.cancel()

    def _end(self, context, quiet=False):
        _stop_timer(self, context)
        context.window_manager.progress_end()
        context.workspace.status_text_set(None)
        props = context.scene.radiosity
        props.is_baking, props.progress, props.progress_text = False, 0.0, ""
        if self._job.solver is None:   # cancelled while the solver was still being set up
            if not quiet:
                self.report({"WARNING"}, "Radiosity bake cancelled before the first shot: nothing was written")
            return {"CANCELLED"}
        try:
            report = self._job.finish()
        except Exception as e:  # noqa: BLE001
            traceback.print_exc()
            self.report({"ERROR"}, f"Radiosity bake failed while writing: {e}")
            return {"CANCELLED"}
        _report_lines(self, report)
        return {"FINISHED"}  # also when cancelled: the partial result is written and undoable


class _SceneOperator:
    """What Clear, the two previews and Estimate share: not while a bake runs, undoable, and object
    mode before run(context) does the work."""
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return context.scene is not None and not context.scene.radiosity.is_baking

    def execute(self, context):
        _object_mode(context)
        return self.run(context)


class RADIOSITY_OT_clear(_SceneOperator, bpy.types.Operator):
    """Remove the attributes, lightmap UV maps, images and previews the radiosity bake made and restore the colour attributes it replaced (lightmap files stay on disk)"""
    bl_idname = "radiosity.clear"
    bl_label = "Clear Radiosity"

    def run(self, context):
        lines = bake.clear(context.scene)
        self.report({"INFO"}, lines[0])
        return {"FINISHED"}


class RADIOSITY_OT_advanced_from_preset(bpy.types.Operator):
    """Copy the quality preset's values into the Advanced settings, to edit from there"""
    bl_idname = "radiosity.advanced_from_preset"
    bl_label = "Copy from Preset"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        properties.fill_advanced_from_preset(context.scene.radiosity)
        return {"FINISHED"}


class RADIOSITY_OT_preview_enable(_SceneOperator, bpy.types.Operator):
    """Show the baked lighting as emission, in the viewport and in renders: the lightmaps on 'RadiosityUV' or the 'Radiosity' colour attribute, as the Preview Source says (reversible: the materials are copies)"""
    bl_idname = "radiosity.preview_enable"
    bl_label = "Preview Baked Lighting"

    def run(self, context):
        source = context.scene.radiosity.preview_source
        done, lines = lightmap_bake.preview_scene(context.scene, source)
        for line in lines:
            self.report({"WARNING"}, line)
        if not done:
            hint = ("bake with target Lightmap or Both" if source == "LIGHTMAP"
                    else "bake with target Colour Attribute or Both")
            self.report({"WARNING"}, f"Nothing baked to preview from {_SOURCE_NAMES[source]}: {hint}, "
                                     "or change the Preview Source")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Previewing the {_SOURCE_NAMES[source]} of {len(done)} objects")
        return {"FINISHED"}


_SOURCE_NAMES = {"LIGHTMAP": "lightmaps", "ATTRIBUTE": "'Radiosity' colour attribute"}


class RADIOSITY_OT_preview_disable(_SceneOperator, bpy.types.Operator):
    """Stop previewing the baked lighting: the objects get their own materials back"""
    bl_idname = "radiosity.preview_disable"
    bl_label = "End Lighting Preview"

    @classmethod
    def poll(cls, context):
        return True   # ending a preview is never refused

    def run(self, context):
        n = sum(1 for ob in context.scene.objects if lightmap_bake.disable_preview(ob))
        self.report({"INFO"}, f"Ended the preview on {n} objects" if n else "No preview to end")
        return {"FINISHED"}


class RADIOSITY_OT_estimate(_SceneOperator, bpy.types.Operator):
    """Estimate this scene's bake time and error with the current settings (reads the scene as a bake would)"""
    bl_idname = "radiosity.estimate"
    bl_label = "Estimate"
    bl_options = {"REGISTER"}   # it changes nothing: no undo step

    _job = None
    _timer = None

    @classmethod
    def poll(cls, context):
        return super().poll(context) and scene_estimate.running(context.scene) is None

    def run(self, context):
        try:
            est = scene_estimate.estimate_scene(context.scene)
        except bake.BakeError as e:
            self.report({"WARNING"}, f"No estimate: {e}")
            return {"CANCELLED"}
        self.report({"INFO"}, est.text)
        return {"FINISHED"}

    def invoke(self, context, event):
        # in the UI, in steps from a timer (seconds of planning on a large scene): Blender redraws
        # between them, the panel shows the progress, Esc cancels
        if bpy.app.background or context.window is None:
            return self.execute(context)
        _object_mode(context)
        job = self._job = scene_estimate.EstimateJob(context.scene)
        scene_estimate._running[context.scene.name_full] = job
        return _run_modal(self, context)

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
            self._end(context)
            self.report({"INFO"}, "Estimate cancelled")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            done = self._job.step(STEP_SECONDS)
        except bake.BakeError as e:
            self._end(context)
            self.report({"WARNING"}, f"No estimate: {e}")
            return {"CANCELLED"}
        except Exception as e:  # noqa: BLE001  (a bug must reach the user as a message, not a crash)
            traceback.print_exc()
            self._end(context)
            self.report({"ERROR"}, f"Radiosity estimate failed: {e}")
            return {"CANCELLED"}
        if done:
            self._end(context)
            self.report({"INFO"}, self._job.result.text)
            return {"FINISHED"}
        context.workspace.status_text_set(f"{self._job.message}  (Esc cancels)")
        self._redraw(context)
        return {"PASS_THROUGH"}

    def cancel(self, context):
        # Blender ends the operator itself (another file opened, the window closed)
        if self._job is not None:
            self._job.cancel()
            scene_estimate._running.pop(self._job.scene.name_full, None)

    def _end(self, context):
        _stop_timer(self, context)
        scene_estimate._running.pop(context.scene.name_full, None)
        context.workspace.status_text_set(None)
        self._redraw(context)

    @staticmethod
    def _redraw(context):
        for area in context.screen.areas if context.screen is not None else ():
            if area.type == "PROPERTIES":
                area.tag_redraw()


_classes = (RADIOSITY_OT_bake, RADIOSITY_OT_estimate, RADIOSITY_OT_clear, RADIOSITY_OT_advanced_from_preset,
            RADIOSITY_OT_preview_enable, RADIOSITY_OT_preview_disable)

register, unregister = bpy.utils.register_classes_factory(_classes)

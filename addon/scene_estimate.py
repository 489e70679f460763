"""How long this scene's bake will take, before it starts: the core's fitted model
(radiosity_core.estimate) on the counts the core plans for this scene (radiosity_core.plan_estimate:
patches, elements, near receivers, sky rays, whether it gathers at the outputs), the outputs'
evaluation at their corners and texels, and the lightmap phase from its estimated texels.

The lightmap phase costs a child process per object for the unwrap, then a fixed time per texel
(evaluated against the solution with several samples, stitched, written): the two constants below
are measured on the add-on's own test scenes on a 2-core machine and are only a guide.

The Estimate button runs it in steps (EstimateJob, stepped by the operator's timer): the scene is
read on Blender's thread (bpy), then the core's plan, seconds of numpy on a large scene, runs on a
thread of its own while the steps only look at it, so the UI redraws and Esc is seen throughout.
"""
import threading
import time
SECONDS_PER_OBJECT = 0.25
SECONDS_PER_TEXEL = 6e-6
# the plan's pace (radiosity_core.plan_estimate), for the progress bar only: about 1.5e-5 s per core
# face on a 2-core machine
PLAN_SECONDS_PER_FACE = 1.5e-5
READ_SHARE = 0.25     # the progress bar's share of reading the scene; the plan has the rest


def lightmap_seconds(texels, objects):
    return SECONDS_PER_OBJECT * objects + SECONDS_PER_TEXEL * texels


# -- the whole bake, before it starts (the panel's estimate) -----------------------------------------
_cache = {}   # signature -> Estimate: the panel redraws often, an extraction is not free


class Estimate:
    """The bake's time before it starts, in the parts the bake's own estimate has once set up: the
    solver's setup, the solve, the colour attributes' evaluation, the lightmap phase."""

    def __init__(self, solve_seconds, lightmap_seconds, error, patches, triangles, *, setup_seconds=0.0,
                 attribute_seconds=0.0, elements=0, gathers=False):
        self.solve_seconds, self.lightmap_seconds = solve_seconds, lightmap_seconds
        self.error, self.patches, self.triangles = error, patches, triangles
        self.setup_seconds, self.attribute_seconds = setup_seconds, attribute_seconds
        self.elements, self.gathers = elements, gathers

    @property
    def seconds(self):
        return self.setup_seconds + self.solve_seconds + self.attribute_seconds + self.lightmap_seconds

    @property
    def text(self):
        err = f"about {self.error:.1%} error, " if self.error is not None else ""
        parts = [f"solve {_seconds(self.setup_seconds + self.solve_seconds)}"]
        if self.attribute_seconds >= 0.5:
            parts.append(f"colours {_seconds(self.attribute_seconds)}")
        if self.lightmap_seconds >= 0.5:
            parts.append(f"lightmaps {_seconds(self.lightmap_seconds)}")
        return f"This scene: {err}about {_seconds(self.seconds)} ({' + '.join(parts)})"


def _seconds(s):
    return f"{s:.1f} s" if s < 10 else (f"{s:.0f} s" if s < 120 else f"{s / 60:.0f} min")


def signature(scene):
    """What the estimate depends on, cheap enough to compute at every redraw of the panel."""
    props = scene.radiosity
    obs = tuple((ob.name, ob.type, len(ob.data.polygons) if ob.type == "MESH" else 0,
                 tuple(round(v, 3) for v in ob.matrix_world.to_scale()), ob.hide_render)
                for ob in scene.objects)
    adv = tuple(getattr(props, n) for n in ("use_advanced", "element_size", "patch_size", "hemicube_resolution",
                                            "tolerance", "method", "contact_refine"))
    return (props.quality, props.target, props.selection, props.texel_density, props.lightmap_max_size, adv, obs)


def cached(scene):
    return _cache.get(signature(scene))


def _estimate(extraction, settings, lightmaps, est, preflight, corners=0, plan=None, counts=None):
    """The bake's time on this extraction, priced as the bake prices it once the solver is built
    (BakeJob._build_solver): the core's counts planned without building them (plan:
    radiosity_core.plan_estimate; the patches and elements the mesher will make, its near
    receivers and sky rays), then the setup, the solve (est.seconds), the evaluation at the
    `corners` the colour attributes take and at the lightmaps' texels (est.evaluation_seconds: the
    final gather's rays where the plan gathers), and the lightmap phase's own time (lightmaps:
    (targets, density_of, max_size) or None). The error is the model's."""
    if counts is None:
        counts = (plan or _plan_module()).plan_counts(extraction.scene, settings)
    lm = 0.0
    if lightmaps is not None:
        targets, density_of, max_size = lightmaps
        _d, _w, texels = preflight.texel_budget(targets, density_of, max_size, hard=float("inf"))
        lm = lightmap_seconds(texels, len(targets)) + est.evaluation_seconds(texels, settings, counts.gathers)
    chunks = [c for c in extraction.chunks if len(c.tris)]
    return Estimate(counts.solve_seconds(settings), lm, est.expected_error(settings, extraction.scene),
                    counts.patches, int(sum(len(c.tris) for c in chunks)), setup_seconds=counts.setup_seconds(),
                    attribute_seconds=est.evaluation_seconds(corners, settings, counts.gathers),
                    elements=counts.elements, gathers=counts.gathers)


def _plan_module():
    import importlib
    from . import rc
    return importlib.import_module(".plan_estimate", rc.__name__)


def _corners(chunks):
    """The points the colour attributes are evaluated at (Writer.evaluations): each written mesh's
    corners, its back's too where it is two-sided, textured ones once more."""
    n = 0
    for c in chunks:
        if not (c.writable and len(c.faces)):
            continue
        ob = bpy_object(c.object_name)
        loops = len(ob.data.loops) if ob is not None and ob.type == "MESH" and c.same_topology and not c.copy \
            else len(c.world)
        n += loops * (2 if c.two_sided else 1) * (2 if c.albedo is not None else 1)
    return n


def estimate_scene(scene):
    """Extract `scene` as a bake would, estimate it, remember it for the panel (all at once, for
    scripts and tests; the Estimate button steps iter_estimate_scene). Raises BakeError."""
    steps = iter_estimate_scene(scene)
    while True:
        try:
            next(steps)
        except StopIteration as stop:
            return stop.value


def iter_estimate_scene(scene, poll=0.01):
    """estimate_scene as a generator: yields (stage, fraction done) between steps and returns the
    Estimate. Reading the scene is one step on this thread; the core's plan runs on a thread of its
    own, the generator yielding every `poll` seconds while it runs. Closing the generator (Esc)
    removes what the extraction made and leaves the panel's estimate as it was; a plan under way
    then ends by itself, its counts unread."""
    from . import bake, extract, preflight, rc
    props = scene.radiosity
    sig = signature(scene)
    settings = bake.settings_for(props, props.quality)
    yield "reading the scene", 0.0
    depsgraph, view_layer = bake._depsgraph(scene)
    ex = extract.extract(scene, depsgraph, selected_only=props.selection == "SELECTED", view_layer=view_layer)
    try:
        lightmaps = None
        if props.target in ("LIGHTMAP", "BOTH"):
            targets = [(c, bpy_object(c.object_name)) for c in ex.chunks if c.writable and len(c.faces)]
            targets = [(c, ob) for c, ob in targets if ob is not None]

            def density_of(ob):
                own = float(getattr(ob.radiosity, "texel_density", 0.0) or 0.0)
                return own if own > 0 else props.texel_density
            lightmaps = (targets, density_of, props.lightmap_max_size)
        corners = _corners(ex.chunks) if props.target in ("VERTEX", "BOTH") else 0
        yield "planning patches and elements", READ_SHARE
        plan = _plan_module()
        expected = max(PLAN_SECONDS_PER_FACE * ex.scene.face_count, 0.05)
        t0, box = time.perf_counter(), {}

        def work():
            try:
                box["counts"] = plan.plan_counts(ex.scene, settings)
            except BaseException as e:  # noqa: BLE001  (raised again on Blender's thread)
                box["error"] = e

        thread = threading.Thread(target=work, name="radiosity-estimate-plan", daemon=True)
        thread.start()
        while thread.is_alive():
            thread.join(poll)
            f = min((time.perf_counter() - t0) / expected, 1.0)
            yield "planning patches and elements", READ_SHARE + (1 - READ_SHARE) * 0.95 * f
        if "error" in box:
            raise box["error"]
        result = _estimate(ex, settings, lightmaps, rc.estimate, preflight, corners, counts=box["counts"])
    finally:
        # the extraction made meshes for the baked copies a bake would create; the estimate makes none
        extract.discard_copy_meshes(ex.chunks)
    _cache.clear()
    _cache[sig] = result
    return result


class EstimateJob:
    """The Estimate button's work, advanced by step() from the operator's timer: each step runs
    the estimate for about `seconds` (at least one of its steps), so Blender redraws between two;
    cancel() is Esc. `fraction` and `message` are for the progress bar."""

    def __init__(self, scene):
        self.scene = scene
        self._steps = iter_estimate_scene(scene)
        self.stage, self.fraction = "starting", 0.0
        self.result, self.done, self.cancelled = None, False, False
        self.t0 = time.perf_counter()

    def step(self, seconds=0.03):
        """True once the estimate is done (then `result` holds it) or cancelled. Raises BakeError."""
        if self.done:
            return True
        t0 = time.perf_counter()
        while True:
            try:
                self.stage, f = next(self._steps)
            except StopIteration as stop:
                self.result, self.done, self.fraction = stop.value, True, 1.0
                return True
            except BaseException:
                self.done = True
                raise
            self.fraction = max(self.fraction, float(f))
            if time.perf_counter() - t0 >= seconds:
                return False

    @property
    def message(self):
        return f"Radiosity estimate: {self.stage}, {self.fraction:.0%}"

    def cancel(self):
        if not self.done:
            self._steps.close()
            self.done = self.cancelled = True


_running = {}   # scene name -> the EstimateJob the Estimate button is stepping (the panel shows it)


def running(scene):
    """The estimate under way for `scene` (the panel's progress bar), or None."""
    job = _running.get(scene.name_full)
    return job if job is not None and not job.done else None


def bpy_object(name):
    import bpy
    return bpy.data.objects.get(name)

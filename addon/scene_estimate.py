"""How long this scene's bake will take, before it starts: the core's fitted model
(radiosity_core.estimate) on the counts the core plans for this scene (radiosity_core.plan_estimate:
patches, elements, near receivers, sky rays, whether it gathers at the outputs), the outputs'
evaluation at their corners and texels, and the lightmap phase from its estimated texels.

The lightmap phase costs a child process per object for the unwrap, then a fixed time per texel
(evaluated against the solution with several samples, stitched, written): the two constants below
are measured on the add-on's own test scenes on a 2-core machine and are only a guide.
"""
SECONDS_PER_OBJECT = 0.25
SECONDS_PER_TEXEL = 6e-6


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


def _estimate(extraction, settings, lightmaps, est, preflight, corners=0, plan=None):
    """The bake's time on this extraction, priced as the bake prices it once the solver is built
    (BakeJob._build_solver): the core's counts planned without building them (plan:
    radiosity_core.plan_estimate; the patches and elements the mesher will make, its near
    receivers and sky rays), then the setup, the solve (est.seconds), the evaluation at the
    `corners` the colour attributes take and at the lightmaps' texels (est.evaluation_seconds: the
    final gather's rays where the plan gathers), and the lightmap phase's own time (lightmaps:
    (targets, density_of, max_size) or None). The error is the model's."""
    plan = plan or _plan_module()
    counts = plan.plan_counts(extraction.scene, settings)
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
    """Extract `scene` as a bake would, estimate it, remember it for the panel. Raises BakeError."""
    from . import bake, extract
    props = scene.radiosity
    settings = bake.settings_for(props, props.quality)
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
        from . import preflight, rc
        corners = _corners(ex.chunks) if props.target in ("VERTEX", "BOTH") else 0
        result = _estimate(ex, settings, lightmaps, rc.estimate, preflight, corners)
    finally:
        # the extraction made meshes for the baked copies a bake would create; the estimate makes none
        extract.discard_copy_meshes(ex.chunks)
    _cache.clear()
    _cache[signature(scene)] = result
    return result


def bpy_object(name):
    import bpy
    return bpy.data.objects.get(name)

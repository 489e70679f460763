"""How long this scene's bake will take, before it starts: the solve from the core's fitted model
(radiosity_core.estimate) on this scene's counts, the lightmap phase from its estimated texels.

The lightmap phase costs a child process per object for the unwrap, then a fixed time per texel
(evaluated against the solution with several samples, stitched, written): the two constants below
are measured on the add-on's own test scenes on a 2-core machine and are only a guide.
"""
import math

import numpy as np

SECONDS_PER_OBJECT = 0.25
SECONDS_PER_TEXEL = 6e-6


def lightmap_seconds(texels, objects):
    return SECONDS_PER_OBJECT * objects + SECONDS_PER_TEXEL * texels


# -- the whole bake, before it starts (the panel's estimate) -----------------------------------------
_cache = {}   # signature -> Estimate: the panel redraws often, an extraction is not free


class Estimate:
    def __init__(self, solve_seconds, lightmap_seconds, error, patches, triangles):
        self.solve_seconds, self.lightmap_seconds = solve_seconds, lightmap_seconds
        self.error, self.patches, self.triangles = error, patches, triangles

    @property
    def seconds(self):
        return self.solve_seconds + self.lightmap_seconds

    @property
    def text(self):
        err = f"about {self.error:.1%} error, " if self.error is not None else ""
        lm = f" + lightmaps {self.lightmap_seconds:.0f} s" if self.lightmap_seconds >= 0.5 else ""
        return f"This scene: {err}about {_seconds(self.seconds)} (solve {_seconds(self.solve_seconds)}{lm})"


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
    return (props.quality, props.target, props.texel_density, props.lightmap_max_size, adv, obs)


def cached(scene):
    return _cache.get(signature(scene))


def _estimate(extraction, settings, lightmaps, est, preflight):
    """The bake's time on this extraction: the core's fitted model (radiosity_core.estimate.seconds)
    on the patch and element counts the mesher would make (each object's faces cut at the preset's
    patch size, no patch under the scene's area / max_patches), plus the lightmap phase from its
    texels (lightmaps: (targets, density_of, max_size) or None); the error is the model's."""
    chunks = [c for c in extraction.chunks if len(c.tris)]
    areas = np.array([preflight.surface_area(c) for c in chunks])
    total = float(areas.sum()) or 1.0
    floor = math.sqrt(total / settings.max_patches) if settings.max_patches else 0.0
    patches, emitters = 0.0, 0.0
    for c, area in zip(chunks, areas):
        w = np.asarray(c.world)
        extent = float(np.linalg.norm(w.max(axis=0) - w.min(axis=0))) / math.sqrt(2) if len(w) else 1.0
        size = max(settings.patch_size or settings.patch_fraction * extent, floor, 1e-9)
        n = max(len(c.tris) / 2.0, area / (size * size))   # a quad is two triangles, one patch at least
        n *= 2 if c.two_sided else 1
        patches += n
        emission = np.asarray(extraction.face_emission)[c.faces.start:c.faces.stop] if len(c.faces) else []
        if len(emission) and np.max(emission) > 0:
            emitters += n / (2 if c.two_sided else 1)
    m = settings.elements_per_patch
    if settings.element_size and settings.patch_size:
        m = max(1, int(round(settings.patch_size / settings.element_size)))
    solve = est.seconds(int(patches), settings, elements=int(patches * m * m), emitter_patches=max(int(emitters), 1),
                        occluded=True)
    lm = 0.0
    if lightmaps is not None:
        targets, density_of, max_size = lightmaps
        _d, _w, texels = preflight.texel_budget(targets, density_of, max_size, hard=float("inf"))
        lm = lightmap_seconds(texels, len(targets))
    return Estimate(solve, lm, est.expected_error(settings, extraction.scene), int(patches),
                    int(sum(len(c.tris) for c in chunks)))


def estimate_scene(scene):
    """Extract `scene` as a bake would, estimate it, remember it for the panel. Raises BakeError."""
    from . import bake, extract
    props = scene.radiosity
    settings = bake.settings_for(props, props.quality)
    depsgraph, view_layer = bake._depsgraph(scene)
    ex = extract.extract(scene, depsgraph, view_layer=view_layer)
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
        result = _estimate(ex, settings, lightmaps, rc.estimate, preflight)
    finally:
        # the extraction made meshes for the baked copies a bake would create; the estimate makes none
        extract.discard_copy_meshes(ex.chunks)
    _cache.clear()
    _cache[signature(scene)] = result
    return result


def bpy_object(name):
    import bpy
    return bpy.data.objects.get(name)

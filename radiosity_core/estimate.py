"""What accuracy costs in time, before and after a solve.

Each preset carries its error and time measured on the published Cornell box (point nRMS against
the project's reference solve: the preset rows of benchmarks/accuracy_vs_time.py, this 2-core machine).
Other settings get the error a model fitted to the accuracy/time study predicts for them on the
Cornell box, and every solve gets a time estimate from the counts the solver knows before it starts.
Both models are fitted by benchmarks/fit_estimate.py (its docstring has their derivation):

    error^2 = (a h)^2 + (b p / R)^2 + (c tol)^2 + d / n_direct
    seconds = P (t_patch + t_pixel R^2) + t_direct E L n_direct + t_pair E P + refinement
    refinement = n P t_gather_patch + K P t_gather_pair

h the element size and p the patch size as fractions of the mesh extent, R the hemi-cube
resolution, tol the tolerance, n_direct the shadow rays per emitting patch; P patches, E elements,
L emitting patches (the R^2 and direct terms only when the plan casts rays; the E P term, exact
factors between every element and patch, only when it does not: a convex room). Contact refinement
(n passes) makes K children (known before the solve from the contact lines: refine.contact_children),
which gather their reflected light from every patch with exact factors: a numpy call per patch and
pass, and shadow rays per child and patch in front of it. Its two constants are measured on two
scenes, not fitted (the study's rows with contact refinement are all one scene's, where the two
terms cannot be told apart): the Cornell box at draft and the furnished interior (docs/accuracy.md,
'Accuracy against time'). Refinement by the light's spread (settings.refine) is not
modelled: where it flags is known only after convergence."""
from dataclasses import fields

import numpy as np

# preset -> (Cornell point nRMS vs reference, Cornell solve + evaluation seconds): the preset rows of
# benchmarks/results/accuracy_vs_time.md (benchmarks/accuracy_vs_time.py)
MEASURED = {"draft": (0.0172, 2.54), "medium": (0.0067, 6.44), "high": (0.0035, 37.1)}

# benchmarks/fit_estimate.py on benchmarks/results/accuracy_vs_time.csv
# (benchmarks/results/estimate_fit.md: 31 Cornell rows, worst factor 1.60; 43 solve times, worst 1.70;
# the contact-refinement term's part: docs/accuracy.md)
ERROR_COEFFICIENTS = (0.007093, 4.995, 0.5961, 0.0004112)          # a^2, b^2, c^2, d
ERROR_FIT_FACTOR = 1.60       # the fit's worst measured/predicted ratio over its rows
TIME_COEFFICIENTS = (0.001524, 1.225e-06, 8.417e-07, 9.316e-07)   # t_patch, t_pixel, t_direct, t_pair (s)
GATHER_COEFFICIENTS = (1.5e-3, 3.1e-7)   # t_gather_patch, t_gather_pair (s): measured, see above
# measured on the real scene (benchmarks/results/scale_real.md), not fitted: each where a large
# scene spends time that the Cornell box's rows never show
NEAR_RECEIVER_SECONDS = 9.6e-6   # per patch and near receiver beyond the Cornell box's
CORNELL_NEAR = 100.0             # near receivers per row on the Cornell box (88-121 over the presets)
SKY_RAY_SECONDS = 4.5e-7         # per sky ray of the lights stage
POINT_RAY_SECONDS = 6.0e-7       # per ray at an output point (final gather, burial, direct light)


def preset_of(settings):
    """The preset these settings are (ignoring seed and the time budget), or None."""
    from .settings import PRESETS, Settings
    skip = {"seed", "time_budget", "max_shots", "force"}
    for name in PRESETS:
        p = Settings.preset(name)
        if all(getattr(p, f.name) == getattr(settings, f.name) for f in fields(Settings) if f.name not in skip):
            return name
    return None


def _fractions(settings, scene=None):
    """(patch fraction, elements per patch) of the mesh extent. Absolute sizes are turned into
    fractions of the scene's typical mesh (as the mesher sizes small objects); without the scene
    they cannot be, and None is returned."""
    pf, epp = settings.patch_fraction, settings.elements_per_patch
    if settings.patch_size is None and settings.element_size is None:
        return pf, epp
    if scene is None:
        return None
    from .mesh import extent
    ext = [extent(m.vertices[np.unique(np.concatenate(m.polygons))]) for m in scene.meshes if m.polygons]
    typical = float(np.median(ext)) if ext else 1.0
    s_patch = settings.patch_size if settings.patch_size else pf * typical
    if settings.element_size:
        epp = max(1, int(round(s_patch / settings.element_size)))
    return s_patch / typical, epp


def error_terms(settings, scene=None):
    """The squared error sources of the model, before their coefficients (None: not modelled)."""
    fr = _fractions(settings, scene)
    if fr is None or settings.method == "montecarlo":
        return None
    pf, epp = fr
    # exact factors (raytrace) have no hemi-cube aliasing
    alias = (pf / settings.hemicube_resolution) ** 2 if settings.method == "hemicube" else 0.0
    return [(pf / epp) ** 2, alias, settings.tolerance ** 2, 1.0 / settings.direct_shadow_samples]


def expected_error(settings, scene=None):
    """The Cornell-box point nRMS expected for these settings: a preset's measured value, else the
    fitted model's prediction (about within ERROR_FIT_FACTOR), or None for what it does not model
    (Monte Carlo, absolute sizes without the scene)."""
    name = preset_of(settings)
    if name in MEASURED:
        return MEASURED[name][0]
    terms = error_terms(settings, scene)
    if terms is None:
        return None
    return float(np.sqrt(np.dot(terms, ERROR_COEFFICIENTS)))


def time_terms(patches, elements, emitter_patches, occluded, settings):
    R2 = settings.hemicube_resolution ** 2 if settings.method == "hemicube" else 0
    return [patches, patches * R2 * occluded,
            elements * emitter_patches * settings.direct_shadow_samples * occluded,
            elements * patches * (not occluded)]


def refinement_seconds(patches, settings, children):
    """Estimated time (s) of contact refinement's gather: `children` elements made in
    settings.contact_refine passes."""
    if not children:
        return 0.0
    return float(np.dot([settings.contact_refine * patches, children * patches], GATHER_COEFFICIENTS))


def seconds(patches, settings, elements=None, emitter_patches=1, occluded=True, children=0, near=0.0, sky_rays=0):
    """Estimated solve time (s) on this machine for a scene of these counts; `children`: the
    elements contact refinement will make; near: the mean receivers per row with exact near-field
    factors (FormFactors.mean_near_receivers), of which the fit's per-patch constant holds the
    Cornell box's CORNELL_NEAR; sky_rays: the lights stage's sky rays."""
    if elements is None:
        elements = patches * settings.elements_per_patch ** 2
    return float(np.dot(time_terms(patches, elements, emitter_patches, occluded, settings), TIME_COEFFICIENTS)) \
        + refinement_seconds(patches, settings, children) \
        + patches * max(0.0, near - CORNELL_NEAR) * NEAR_RECEIVER_SECONDS * occluded + sky_rays * SKY_RAY_SECONDS


def evaluation_seconds(points, settings, gathers):
    """Estimated time (s) of Result.evaluate at `points` output points (corners, texels): the burial
    probes and direct light's rays at each, and where the plan gathers (gathers), its 2 R^2 rays."""
    rays = 6 + (2 * settings.gather_resolution ** 2 if gathers else 0)
    return points * rays * POINT_RAY_SECONDS

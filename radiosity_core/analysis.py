"""Scene analysis: which effects this scene calls for, and why (simulate only what a scene needs).

plan.needs[effect] is a bool, plan.reasons[effect] one line a person understands. The solver follows
the plan: no occlusion -> no visibility rays (analytic factors); no colour -> one band solved and
broadcast; no interreflection -> one direct pass; light and sky stages only when present.
Settings(force={...}) turns effects on; a forced effect's reason says so."""
from dataclasses import dataclass, field

import numpy as np

from . import gather

EFFECTS = ("occlusion", "color", "interreflection", "point_lights", "sun", "sky", "two_sided", "transmission",
           "refinement", "final_gather")


@dataclass
class Plan:
    needs: dict = field(default_factory=dict)
    reasons: dict = field(default_factory=dict)

    def lines(self):
        return [f"{k}: {'on' if self.needs[k] else 'off'} - {self.reasons[k]}" for k in self.needs]

    def __str__(self):
        return "\n".join(self.lines())


def _occlusion(model):
    """Can any surface hide another from a third? Not when every vertex lies on or in front of every
    face's plane (a convex room with nothing inside, two facing plates) and every light is inside.
    Faces that share a plane are tested once, and the test stops at the first plane with anything
    behind it, so a real scene answers from its first planes (never forming faces x vertices)."""
    d = model.disc
    V = np.unique(d.e_verts.reshape(-1, 3).round(12), axis=0)
    fronts = np.flatnonzero(d.e_side > 0)
    _, first = np.unique(d.e_face[fronts], return_index=True)
    idx = fronts[first]
    P, N = d.e_centroid[idx], d.e_normal[idx]
    offset = np.einsum("ij,ij->i", P, N)
    _, plane = np.unique(np.round(np.column_stack([N, offset]) * 1e7).astype(np.int64), axis=0, return_index=True)
    extra = [L["position"] for L in model.lights["point"]]
    pts = np.vstack([V] + ([np.array(extra)] if extra else []))
    tol = 1e-7
    # planes in chunks whose product with the points stays ~4M entries
    step = max(1, (1 << 22) // max(len(pts), 1))
    for s in range(0, len(plane), step):
        k = plane[s:s + step]
        if np.any(pts @ N[k].T - offset[k][None, :] < -tol):
            return True, (f"{len(idx)} faces do not form a convex arrangement (some have geometry behind "
                          "them): surfaces can shadow each other")
    if model.lights["sun"] or np.any(model.sky > 0):
        return True, "sun or sky light enters from outside and other surfaces can block it"
    return False, f"convex arrangement of {len(idx)} faces with nothing inside: every surface sees every other"


def _transmission(model):
    """Do some faces let light through (window panes, cut-outs)? Only then are rays followed past
    the faces they hit; an opaque scene casts no ray past a hit."""
    d = model.disc
    faces = np.unique(d.e_face[np.any(model.tau > 0, axis=1)])
    if not faces.size:
        return False, "every surface is opaque: rays stop at the first face they hit"
    return True, (f"{faces.size} face(s) let light through (transmittance up to {float(model.tau.max()):.2f}): "
                  f"sky, light and reflected-light rays continue through them, tinted")


def _refinement(d, settings):
    """Refinement after convergence: where the light varies fast (settings.refine) and along the
    contact lines the scene has (settings.contact_refine)."""
    why = []
    if settings.refine > 0:
        why.append(f"elements whose light varies by more than {settings.refine:.0%} across them are subdivided "
                   "after convergence")
    lines = len(d.contact_lines)
    if settings.contact_refine > 0 and lines:
        why.append(f"{lines} contact line(s) where objects rest on or pass through surfaces: the patches along "
                   f"them are refined {settings.contact_refine}x after convergence")
    if why:
        return True, "; ".join(why)
    if lines:
        return False, f"uniform meshing (Settings.refine = 0, contact_refine = 0: {lines} contact line(s) stay coarse)"
    return False, "uniform meshing: no contact lines, and Settings.refine = 0"


GATHER_SHARE = 0.02   # share of the area in patches of several faces above which the plan gathers


def _final_gather(d, settings):
    """A final gather of the indirect light at each output point (gather.py) where patches are
    clusters of small faces: there what an element received while shooting is a count of few pixels.
    On faces gridded into patches the shot light is as good, and the gather's coarse hemi-cube would
    only add its aliasing (docs/method.md)."""
    R = settings.gather_resolution
    if not R:
        return False, "Settings.gather_resolution = 0: the indirect light is interpolated between elements"
    multi = d.p_multi if d.p_multi is not None else np.zeros(len(d.p_area), bool)
    share = float(d.p_area[multi].sum() / max(d.p_area.sum(), 1e-300))
    if share < GATHER_SHARE:
        return False, "every patch is a grid on one face: the indirect light is interpolated between elements"
    return True, (f"{int(multi.sum()):,} of {len(d.p_area):,} patches are clusters of small faces ({share:.0%} of the "
                  f"area): the indirect light at each output point is gathered from the elements it sees "
                  f"({len(gather._directions(R)[1])} rays per point)")


def analyze_model(model, settings):
    d = model.disc
    plan = Plan()
    force = set(settings.force)

    def put(effect, need, reason):
        if effect in force and not need:
            need, reason = True, f"forced on (the scene alone would not need it: {reason})"
        plan.needs[effect] = bool(need)
        plan.reasons[effect] = reason

    put("occlusion", *_occlusion(model))
    rho, emit = model.rho, model.emit
    lights = [L["intensity"] for L in model.lights["point"]] + [S["strength"] for S in model.lights["sun"]]
    bands = np.vstack([rho, emit, model.tau] + ([np.array(lights)] if lights else []) + [model.sky[None, :]])
    grey = np.all(np.abs(bands - bands[:, :1]) <= 1e-12 * np.maximum(np.abs(bands[:, :1]), 1e-300))
    put("color", not grey, "every material, light and the sky is grey: one band solved for all three"
        if grey else "bands differ in materials or lights: three bands solved")
    reflects = bool(np.any(rho > 0))
    put("interreflection", reflects, "some surfaces reflect light: progressive shooting of reflected light"
        if reflects else "no surface reflects (all reflectances 0): one direct pass")
    npt = len(model.lights["point"])
    put("point_lights", npt > 0, f"{npt} point/spot light(s): shot with shadow rays" if npt else "no point or spot lights")
    nsun = len(model.lights["sun"])
    put("sun", nsun > 0, f"{nsun} sun light(s)" if nsun else "no sun light")
    sky = bool(np.any(model.sky > 0))
    put("sky", sky, "the world colour lights open parts of the scene" if sky else "the sky is black")
    two = bool(np.any(d.e_side < 0))
    put("two_sided", two, "two-sided faces: back sides are receivers of their own" if two
        else "every face is one-sided: backs are black and opaque")
    put("transmission", *_transmission(model))
    put("refinement", *_refinement(d, settings))
    put("final_gather", *_final_gather(d, settings))
    if not plan.needs["interreflection"]:
        plan.needs["final_gather"] = False
    return plan


def analyze(scene, settings=None):
    """The plan for `scene` under `settings` (also available as result.plan after solve)."""
    from .model import Model
    from .settings import Settings
    settings = settings if settings is not None else Settings()
    return analyze_model(Model(scene, settings), settings)

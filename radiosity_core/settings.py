"""Solver settings and the quality presets.

Sizes are fractions of each mesh's own extent (so the answer does not depend on the scene's units,
and one huge ground plane does not coarsen every other surface); an absolute size can be given instead.
Presets carry no time budget, so a preset solve is deterministic."""
from dataclasses import dataclass, field, replace

from .errors import RadiosityError

METHODS = ("hemicube", "raytrace", "montecarlo")


@dataclass
class Settings:
    # Patches shoot, elements receive (Cohen et al. 1986). Fractions of the mesh extent.
    patch_fraction: float = 1 / 8
    elements_per_patch: int = 3          # per side: a patch holds n x n elements
    patch_size: float | None = None      # absolute size in scene units; overrides patch_fraction
    element_size: float | None = None    # absolute element size; overrides elements_per_patch
    max_elements: int = 200_000          # sizes grow uniformly if the mesh would exceed this
    max_patches: int = 8_000             # no patch smaller than the scene's area / max_patches (one side)
    hemicube_resolution: int = 48        # pixels across the top face (of one eye if there is one)
    hemicube_eyes: int = 1               # k x k hemi-cubes per patch sharing those pixels
    cluster_eyes: int = 2                # ... for a patch that clusters several small pieces: its light
                                         # leaves from across its cell, not from one point of it
    coarse_below: float = 0.1            # patches whose first shot is weaker than this share of the
                                         # strongest get half the resolution (0 = never)
    method: str = "hemicube"
    tolerance: float = 1e-3              # stop when unsent flux < tolerance x (emitted - escaped)
    max_shots: int | None = None
    time_budget: float | None = None     # seconds; None = no budget (deterministic)
    seed: int = 1
    near_field: float = 3.0              # receivers nearer than this many patch sizes get exact factors
    near_elements: bool = True           # near receivers see the shooting patch's elements, each with
                                         # its own flux, not the patch's mean (near_field.py); False:
                                         # every patch shoots its mean (the references until 12-18)
    shadow_samples: int = 4              # shadow rays per receiver toward a near source patch
    direct_shadow_samples: int = 64      # shadow rays per receiver toward each emitting patch (penumbrae)
    direct_pair_budget: int = 4_000_000  # receiver x emitter-patch pairs evaluated receiver-side
                                         # (direct light re-evaluated at every point)
    element_direct_budget: int = 40_000_000  # beyond that, pairs up to which emitters still shoot exact
                                         # factors to every element (shadow_samples rays each), the
                                         # direct light then interpolated from elements; beyond, hemi-cube
    sky_resolution: int = 16             # hemi-cube pixels across for each element's view of the sky
                                         # (fewer let too few pixels fall in a small window: the floor
                                         # under a skylight reads dark)
    gather_resolution: int = 12          # R: the final gather of indirect light casts about 2 R^2 rays
                                         # at each output point (gather.py); 0: interpolate it between
                                         # elements instead
    contact_max_faces: int = 20_000      # cut faces along contact lines up to this many faces
    row_cache_mb: float = 1024.0         # memory for cached hemi-cube rows (reshooting costs no rays)
    refine: float = 0.0                  # adaptive refinement threshold on the indirect light's spread
                                         # within an element, relative to its radiance (0 = off)
    refine_levels: int = 2               # refinement passes: each halves the elements still flagged
    contact_refine: int = 0              # refinement passes for the patches along contact lines, after
                                         # convergence, whatever `refine` is (0 = off): there the light
                                         # bends within centimetres, which a linear profile across a
                                         # coarse element cannot follow (refine.py; on at draft only:
                                         # medium's elements follow it, docs/method.md)
    accelerate: bool = True              # extrapolate the geometric tail once it is regular (rho near 1)
    force: frozenset = field(default_factory=frozenset)  # effects forced on (see analysis.py)

    def __post_init__(self):
        if self.method not in METHODS:
            raise RadiosityError(f"method {self.method!r} is not one of {', '.join(METHODS)}")
        if not (0 < self.tolerance < 1):
            raise RadiosityError(f"tolerance {self.tolerance} must lie in (0, 1)")
        for name in ("hemicube_resolution", "sky_resolution"):
            v = getattr(self, name)
            if v < 4 or v % 2:
                raise RadiosityError(f"{name} {v} must be an even number >= 4")
        if self.gather_resolution and (self.gather_resolution < 4 or self.gather_resolution % 2):
            raise RadiosityError(f"gather_resolution {self.gather_resolution} must be 0 or an even number >= 4")
        if "final_gather" in self.force and not self.gather_resolution:
            raise RadiosityError("force={'final_gather'} needs gather_resolution > 0")
        if not (0 < self.patch_fraction <= 1):
            raise RadiosityError(f"patch_fraction {self.patch_fraction} must lie in (0, 1]")
        if self.elements_per_patch < 1:
            raise RadiosityError("elements_per_patch must be at least 1")
        if self.refine_levels < 1:
            raise RadiosityError("refine_levels must be at least 1")
        if self.contact_refine < 0:
            raise RadiosityError("contact_refine must be 0 or more")
        for name in ("patch_size", "element_size", "time_budget"):
            v = getattr(self, name)
            if v is not None and not v > 0:
                raise RadiosityError(f"{name} {v} must be positive or None")
        self.force = frozenset(self.force)

    @classmethod
    def preset(cls, name: str, **overrides) -> "Settings":
        try:
            base = PRESETS[name]
        except KeyError:
            raise RadiosityError(f"unknown preset {name!r}; choose one of {', '.join(PRESETS)}") from None
        return replace(cls(**base), **overrides)


PRESETS = {
    # draft: coarse elements, few rays; its tolerance is medium's order, since rows are cached and
    # reshooting costs no rays (docs/accuracy.md, 'Accuracy against time')
    "draft": dict(patch_fraction=1 / 5, elements_per_patch=2, hemicube_resolution=32,
                  tolerance=2e-3, shadow_samples=4, direct_shadow_samples=16, sky_resolution=12,
                  contact_refine=1, max_patches=2_000, gather_resolution=8),
    "medium": dict(),
    "high": dict(patch_fraction=1 / 12, elements_per_patch=3, hemicube_resolution=96,
                 tolerance=2e-4, shadow_samples=9, direct_shadow_samples=144, coarse_below=0.02,
                 sky_resolution=24, max_patches=20_000, gather_resolution=16),
    "reference": dict(patch_fraction=1 / 16, elements_per_patch=4, hemicube_resolution=128,
                      tolerance=2e-5, shadow_samples=16, direct_shadow_samples=256, coarse_below=0.0,
                      direct_pair_budget=40_000_000, sky_resolution=32, max_patches=40_000,
                      gather_resolution=24),
}

"""How long this scene's bake will take, before it starts: the solve from the core's fitted model
(radiosity_core.estimate) on this scene's counts, the lightmap phase from its estimated texels.

The lightmap phase costs a child process per object for the unwrap, then a fixed time per texel
(evaluated against the solution with several samples, stitched, written): the two constants below
are measured on the add-on's own test scenes on a 2-core machine and are only a guide.
"""
SECONDS_PER_OBJECT = 0.25
SECONDS_PER_TEXEL = 6e-6


def lightmap_seconds(texels, objects):
    return SECONDS_PER_OBJECT * objects + SECONDS_PER_TEXEL * texels

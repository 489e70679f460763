"""The settings the panel (properties.py) and the batch command (cli.py) share, defined once.

No bpy here: the batch command reads these to build its --help before Blender's module loads.
The default target is the colour attribute: it works in any file, saved or not, and writes nothing
to disk; lightmaps (Lightmap, Both) need a folder and are chosen on purpose.
"""
QUALITIES = ("draft", "medium", "high", "reference")
QUALITY = "medium"
TARGETS = ("VERTEX", "LIGHTMAP", "BOTH")     # the batch command spells them in lower case
TARGET = "VERTEX"
CONTENTS = ("radiance", "irradiance", "indirect")
LIGHTMAP_CONTENT = "radiance"
TEXEL_DENSITY = 32.0                         # lightmap texels per scene unit
LIGHTMAP_DIR = "//lightmaps"                 # beside the saved .blend
ATLAS_MODES = ("shared", "object")           # lightmap images: a shared atlas, or one per object
LIGHTMAP_ATLAS = "shared"
LIGHTMAP_PADDING = 4                         # texels between charts
LIGHTMAP_MAX_SIZE = 4096                     # largest image side, px

"""Radiosity Baker: a Blender extension that bakes diffuse global illumination with radiosity_core.

The solver lives in `radiosity_core` (pure numpy). In the built extension zip it is copied inside
this package and imported relatively; in the development tree it is the top-level package.
The manifest (blender_manifest.toml) replaces bl_info.
"""
import os

if os.path.isdir(os.path.join(os.path.dirname(__file__), "radiosity_core")):
    from . import radiosity_core as rc  # bundled inside the extension zip
else:
    import radiosity_core as rc  # development tree / pip-installed core

from . import properties, operators, panels, export  # noqa: E402  (rc must exist before these import it)
# Blender's glTF exporter calls these of every enabled add-on: lightmap previews are not exported
from .export import gltf_pre_export as glTF2_pre_export_callback  # noqa: E402,F401
from .export import gltf_post_export as glTF2_post_export_callback  # noqa: E402,F401

_modules = (properties, operators, panels, export)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()

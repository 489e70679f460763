"""Checks that run before the solve, so that a bake that cannot finish fails before any work and
with nothing written: the lightmap folder can take files, the lightmaps fit a texel budget, every
mesh can take the lightmap's UV maps.

The texel count of an object is estimated before any unwrap from its surface area: area x density^2,
times PACKING for what the atlas spends on padding and gaps between charts. Memory and time of the
lightmap phase grow with the texels (each texel is evaluated against the solution with several
samples), hence a hard limit past which a bake would exhaust a workstation, and a soft one past
which it takes long enough to deserve a word before it starts.
"""
import math
import os
import tempfile

import numpy as np

from .extract import BakeError
from .report import names

PACKING = 1.4                 # atlas texels per texel of surface (padding, gaps between charts)
SOFT_TEXELS = 1_000_000       # above: the report warns that the lightmap phase takes a while
HARD_TEXELS = 4_000_000       # above: refused, with a density that fits
MAX_UV_MAPS = 8               # Blender's limit per mesh


def check_folder(folder):
    """Raise BakeError unless files can be created in `folder` (or, when it does not exist yet, in the
    nearest folder above it, where it will be made). Leaves nothing behind."""
    probe = folder
    while not os.path.exists(probe):
        parent = os.path.dirname(probe)
        if parent == probe:
            break
        probe = parent
    if not os.path.isdir(probe):
        raise BakeError(f"Lightmap folder {folder} cannot be made: {probe} is a file")
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".radiosity-probe-"):
            pass
    except OSError as e:
        where = "" if probe == folder else f" (it would be made in {probe})"
        raise BakeError(f"Lightmap folder {folder} cannot be written{where}: {e.strerror or e}") from None


def surface_area(chunk):
    """World-space area of an extracted object's kept triangles."""
    if not len(chunk.tris):
        return 0.0
    p = np.asarray(chunk.world, np.float64)[np.asarray(chunk.tris)]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def texels(area, density):
    return area * density * density * PACKING


def fitting_density(area, max_size):
    """The density at which an object of this area fills one max_size x max_size image."""
    return max_size / math.sqrt(max(area * PACKING, 1e-30))


def _millions(n):
    return f"{n / 1e6:.1f} M" if n >= 1e5 else f"{n:,.0f}"


def texel_budget(targets, density_of, max_size, hard=HARD_TEXELS, soft=SOFT_TEXELS, back_texels=False):
    """The lightmaps of `targets` [(chunk, object)] at density_of(object) texels per unit (a two-sided
    mesh's back counted too where back_texels(object), a bool or a function, asks for it), each capped
    to fit max_size (the unwrap would lower it anyway; lowering it here keeps xatlas from being asked
    for an atlas of millions of texels per side). Raises BakeError above `hard` total texels, naming
    the biggest objects and a density that fits. Returns ({object name: density to use}, warnings,
    estimated texels in all)."""
    rows = []
    for chunk, ob in targets:
        area = surface_area(chunk)
        if chunk.two_sided and bool(back_texels(ob) if callable(back_texels) else back_texels):
            area *= 2.0    # the back side's charts share the image
        asked = float(density_of(ob))
        used = min(asked, fitting_density(area, max_size)) if area > 0 else asked
        rows.append((ob.name, area, asked, used, texels(area, used)))
    total = sum(r[4] for r in rows)
    rows.sort(key=lambda r: -r[4])
    biggest = ", ".join(f"'{n}' {_millions(t)} at {used:.4g} per unit" for n, _a, _asked, used, t in rows[:3])
    if total > hard:
        scale = math.sqrt(hard / total) * 0.95
        top = max(r[3] for r in rows)
        suggestion = float(f"{top * scale:.2g}")
        raise BakeError(f"Lightmaps would need about {_millions(total)} texels, more than the {_millions(hard)} a "
                        f"bake can hold in memory: {biggest}. Lower Texel Density to {suggestion:g} or less "
                        "(and the objects' own Lightmap Density), or bake fewer objects")
    warnings = []
    capped = [n for n, _a, asked, used, _t in rows if used < asked * 0.999]
    if capped:
        warnings.append(f"Lightmap density lowered to fit {max_size} px images: {names(capped)}")
    if total > soft:
        warnings.append(f"Lightmaps: about {_millions(total)} texels ({biggest}); the lightmap phase will take a while")
    return {n: used for n, _a, _asked, used, _t in rows}, warnings, total


def check_uv_room(targets, uv_names, back_texels=False):
    """Raise BakeError naming the meshes that cannot take the lightmap's UV maps (Blender allows 8):
    uv_names (front, back); the back map counts only for a two-sided mesh whose object gets back
    texels (back_texels: a bool, or a function object -> bool)."""
    full = []
    for chunk, ob in targets:
        layers = ob.data.uv_layers
        back = chunk.two_sided and bool(back_texels(ob) if callable(back_texels) else back_texels)
        needed = [n for n in uv_names[:2 if back else 1] if layers.get(n) is None]
        if len(layers) + len(needed) > MAX_UV_MAPS:
            full.append(ob.name)
    if full:
        raise BakeError(f"{names(full)} already {'has' if len(full) == 1 else 'have'} {MAX_UV_MAPS} UV maps: "
                        "the lightmap needs one more (remove one, or bake them without lightmaps)")

"""Image files for lightmaps: linear OpenEXR (half float by default) and RGBM 8-bit PNG, through
OpenImageIO, plus safe file names from object names.

Arrays are (H,W,C) with row 0 at v = 0 (the bottom, as Blender's pixels and UVs count); files are
written top row first, so the rows are flipped on the way out and back in."""
import hashlib
import math
import os
import re
import unicodedata
import warnings

import numpy as np

from .errors import RadiosityError
from .stages import row_bands, run

HALF_MAX = 65504.0
HALF_EPS = math.ldexp(1.0, -11)   # largest relative rounding error of a half float
LINEAR = "lin_rec709"        # OpenImageIO's name for linear Rec.709 primaries (scene-linear sRGB)
# files are checked, encoded and written in bands of rows of at most this many texels, a step each
# (iter_write_exr, iter_write_rgbm_png): a 4096 x 4096 image in one call takes seconds
BAND_TEXELS = 1 << 16


class RangeWarning(UserWarning):
    """A value beyond half float's range: the file was written as 32-bit float instead."""


def _oiio():
    try:
        import OpenImageIO as oiio
    except ImportError as e:  # pragma: no cover - OpenImageIO is a dependency
        raise RadiosityError("writing lightmaps needs OpenImageIO (pip install openimageio)") from e
    return oiio


def _clean(pixels):
    a = np.asarray(pixels, dtype=np.float32)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise RadiosityError(f"image must be (H,W), (H,W,3) or (H,W,4), got {a.shape}")
    bad = ~np.isfinite(a)
    if bad.any():
        warnings.warn(f"{int(bad.sum())} non-finite values replaced by 0", RuntimeWarning, stacklevel=3)
        a = np.where(bad, 0.0, a)
    return a


def write_exr(path, pixels, half=True, metadata=None):
    """Write linear pixels (H,W,C) to an OpenEXR file. half=True stores 16-bit floats unless some
    value lies beyond half's range (65504): then the file is written as 32-bit float and a
    RangeWarning says so. Non-finite values are written as 0. Returns the pixel type written."""
    return run(iter_write_exr(path, pixels, half, metadata))


def iter_write_exr(path, pixels, half=True, metadata=None, rows=None):
    """write_exr as a generator: the pixels checked, then written, a band of rows at a time
    (yields (r0, r1) after each band, of at most BAND_TEXELS texels or `rows` rows), returns the
    pixel type. The file appears at `path` only once whole: it is written beside it under another
    name, and a generator closed (or failing) half way removes that."""
    oiio = _oiio()
    a = _array(pixels)
    H, W, C = a.shape
    bad, top = 0, 0.0
    for r0, r1 in _bands(H, W, rows):
        band = np.asarray(a[r0:r1], np.float32)     # as written: a float64 beyond float32 is not finite
        finite = np.isfinite(band)
        bad += int(band.size - np.count_nonzero(finite))
        top = max(top, float(np.abs(np.where(finite, band, 0.0)).max(initial=0.0)))
        yield r0, r1
    if bad:
        warnings.warn(f"{bad} non-finite values replaced by 0", RuntimeWarning, stacklevel=3)
    kind = "half" if half else "float"
    if half and top > HALF_MAX:
        warnings.warn(f"{path}: values up to {top:.6g} exceed half float's range "
                      f"({HALF_MAX:g}); written as 32-bit float", RangeWarning, stacklevel=3)
        kind = "float"
    spec = oiio.ImageSpec(W, H, C, kind)
    spec.channelnames = ("R", "G", "B", "A")[:C] if C in (3, 4) else ("Y",)
    spec.attribute("oiio:ColorSpace", LINEAR)
    spec.attribute("compression", "zip")
    for k, v in (metadata or {}).items():
        spec.attribute(str(k), v if isinstance(v, (int, float)) else str(v))
    yield from _write_bands(oiio, str(path), spec, a, rows,
                            lambda band: _finite32(band))
    return kind


def _write_bands(oiio, path, spec, a, rows, encode):
    """Write `a` (H,W,C), row 0 at the bottom, to `path` top row first, a band at a time through
    encode(rows) -> pixels; under a temporary name until the last band is written."""
    H, W = a.shape[:2]
    stem, ext = os.path.splitext(path)
    part = f"{stem}.partial{ext}"
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise RadiosityError(f"cannot create {path}: {oiio.geterror()}")
    whole = False
    try:
        if not out.open(part, spec):
            raise RadiosityError(f"cannot open {path}: {out.geterror()}")
        for y0, y1 in _bands(H, W, rows):
            # file rows y0..y1 are the array's rows H - y1 .. H - y0, flipped
            band = np.ascontiguousarray(encode(a[H - y1:H - y0])[::-1])
            if not out.write_scanlines(y0, y1, 0, band):
                raise RadiosityError(f"cannot write {path}: {out.geterror()}")
            yield y0, y1
        whole = True
    finally:
        out.close()
        if whole:
            os.replace(part, path)
        elif os.path.exists(part):
            os.remove(part)


def _finite32(band):
    band = np.asarray(band, np.float32)
    return np.where(np.isfinite(band), band, np.float32(0.0))


def _array(pixels):
    a = np.asarray(pixels)
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise RadiosityError(f"image must be (H,W), (H,W,3) or (H,W,4), got {a.shape}")
    return a


def _bands(H, W, rows=None):
    return row_bands(H, W, BAND_TEXELS, rows)


def read_image(path):
    """Pixels (H,W,C) float32 with row 0 at the bottom, and the file's metadata as a dict
    (including 'format' and 'oiio:ColorSpace'). Alpha is left as stored (never premultiplied on
    reading, which would wreck RGBM)."""
    oiio = _oiio()
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(str(path), config)
    if inp is None:
        raise RadiosityError(f"cannot read {path}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        data = inp.read_image(0, 0, 0, spec.nchannels, "float")
        meta = {a.name: a.value for a in spec.extra_attribs}
        meta["format"] = str(spec.format)
        meta["oiio:ColorSpace"] = spec.get_string_attribute("oiio:ColorSpace")
    finally:
        inp.close()
    if data is None:
        raise RadiosityError(f"cannot read {path}")
    return np.asarray(data, np.float32).reshape(spec.height, spec.width, spec.nchannels)[::-1].copy(), meta


# -- RGBM -----------------------------------------------------------------------------------------
def rgbm_encode(rgb, max_range=8.0):
    """RGBM (8-bit): colour = rgb * a * max_range, stored with sqrt (gamma 2) on the RGB (as common
    engines decode it: rgb^2 * a * range after squaring). Returns uint8 (H,W,4)."""
    c = np.sqrt(np.clip(_clean(rgb)[..., :3] / max_range, 0.0, 1.0))
    m = np.clip(c.max(axis=2, keepdims=True), 1e-6, 1.0)
    m = np.ceil(m * 255.0) / 255.0
    rgb8 = np.clip(np.round(c / m * 255.0), 0, 255)
    return np.concatenate([rgb8, np.round(m * 255.0)], axis=2).astype(np.uint8)


def rgbm_decode(rgbm, max_range=8.0):
    a = np.asarray(rgbm, np.float64) / 255.0
    return ((a[..., :3] * a[..., 3:4]) ** 2 * max_range).astype(np.float32)


def write_rgbm_png(path, rgb, max_range=8.0):
    """An 8-bit RGBM PNG for engines without float textures (decode: (rgb * a)^2 * max_range)."""
    run(iter_write_rgbm_png(path, rgb, max_range))


def iter_write_rgbm_png(path, rgb, max_range=8.0, rows=None):
    """write_rgbm_png as a generator: encoded and written a band of rows at a time (yields (r0, r1)
    after each); the file appears at `path` only once whole."""
    oiio = _oiio()
    a = _array(rgb)
    H, W, _ = a.shape
    spec = oiio.ImageSpec(W, H, 4, "uint8")
    spec.attribute("oiio:ColorSpace", "RGBM")
    spec.attribute("radiosity:rgbm_range", float(max_range))
    spec.attribute("oiio:UnassociatedAlpha", 1)
    yield from _write_bands(oiio, str(path), spec, a, rows, lambda band: rgbm_encode(band, max_range))


# -- file names -----------------------------------------------------------------------------------
_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")
_RESERVED = {"CON", "PRN", "AUX", "NUL", *(f"COM{i}" for i in range(1, 10)), *(f"LPT{i}" for i in range(1, 10))}


def safe_name(name, suffix="_radiosity", max_len=80):
    """A file name stem from an object name: ASCII letters, digits, '.', '_' and '-' only, no path
    separators, no '..', no leading dot, no Windows device names. When anything had to change, a short
    hash of the original name is appended, so names that differ only in unsafe characters never clash
    ('a/b' and 'a:b' give different stems) and an unchanged name stays as it was."""
    raw = str(name)
    text = unicodedata.normalize("NFKD", raw).encode("ascii", "ignore").decode("ascii")
    stem = _UNSAFE.sub("_", text)
    stem = re.sub(r"\.{2,}", ".", stem).strip(". ")
    if not stem:
        stem = "object"
    if stem.upper().split(".")[0] in _RESERVED:
        stem = "_" + stem
    stem = stem[:max_len]
    if stem != raw:
        stem += "_" + hashlib.sha1(raw.encode("utf-8")).hexdigest()[:8]
    return stem + suffix


def lightmap_filename(name, ext=".exr"):
    """'<object>_radiosity.exr' with the object name made safe (safe_name)."""
    return safe_name(name) + ext


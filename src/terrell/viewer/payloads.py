"""The viewer's payloads: what the page uploads to the GPU, as bytes.

Pure functions of the data (no HTTP, no files, no caches): :mod:`terrell.viewer.site` lays them out as
the site's files, which ``terrell export`` writes and ``terrell view`` serves.

* A panorama's mip levels (:func:`pyramid_level_bytes`): ``srgb8`` (8-bit sRGB codes, for an SRGB8
  texture) for 8-bit sources and ``rgb16f-le`` (float16 little-endian linear RGB) for every other.
* The sky (:func:`sky_payload`): the star catalogue (ICRS unit vectors, temperatures and ln Ω,
  float32) and the Planck table (:func:`terrell.colour.blackbody.planck_table`, float32), for the
  stars' and the CMB's shaders.
* A tiled panorama's tiles (:func:`tiled_region_bytes`, :func:`tile_upload_format`): a region of one
  of a :class:`terrell.io.tiled.TiledSource`'s levels in the same upload formats, with a border of
  :data:`TILE_BORDER` texels addressed as a panorama is (round the seam, over the poles), so that the
  page's bilinear taps never leave a tile's slot of its atlas.
* Options (``static/options.js``, :func:`options_script`): :func:`terrell.options.viewer_options`, the
  sky's constants (:func:`sky_constants`), the tone curves' (:func:`curve_constants`), how the page
  builds mips (:data:`~terrell.sampling.mipmap.VIRTUAL_LEVEL_BYTES`) and streams tiles
  (:func:`tile_constants`) as an ES module, so the page's choices, codes, defaults and constants are
  terrell's own, not copies.
"""

from __future__ import annotations

import json
import math

import numpy as np

from terrell.colour.blackbody import LOG_RADIATION_C1, RADIATION_C2_NM_K, PlanckTable
from terrell.colour.transfer import (
    SRGB_ENCODED_KNEE,
    SRGB_EXPONENT,
    SRGB_LINEAR_KNEE,
    SRGB_OFFSET,
    SRGB_SCALE,
    SRGB_SLOPE,
    srgb_decode_lut,
    srgb_encode,
)
from terrell.constants import CMB_TEMPERATURE_K
from terrell.options import SKY_FRAMES, viewer_options
from terrell.render.apex import (
    APEX_REACH,
    BISECTION_STEPS,
    MAX_APEX_SUPERSAMPLE,
    REFERENCE_WAVELENGTH_NM,
    SAMPLES_PER_SCALE,
)
from terrell.render.loop import ACES_CURVE, ACES_INPUT, ACES_OUTPUT
from terrell.render.stars import STAR_PSF_RADIUS_PX, STAR_PSF_SIGMA_PX
from terrell.sampling.mipmap import VIRTUAL_LEVEL_BYTES
from terrell.sky.celestial import sky_to_world
from terrell.sky.photometry import V_EFFECTIVE_NM, V_ZERO_POINT_W_M2_NM
from terrell.sky.star_field import StarField

__all__ = [
    "SITE_FORMAT",
    "options_script",
    "curve_constants",
    "UPLOAD_BYTES",
    "pyramid_level_bytes",
    "sky_constants",
    "sky_payload",
    "upload_format",
    "TILE_BORDER",
    "BASE_MAX_WIDTH",
    "tile_constants",
    "tile_upload_format",
    "tiled_region_bytes",
]

#: Version of the layout of a site's ``data/site.json`` (:mod:`terrell.viewer.site`): the page, told it
#: in ``options.js``, refuses a site of another.
SITE_FORMAT = 1

#: Largest finite float16: brighter texels (an HDR sun) are clipped to it rather than sent as inf.
_FLOAT16_MAX = 65504.0
#: Rows of a level converted per step (about 1 MiB of texels): bounds the float temporaries.
_CHUNK = 1 << 20

#: Bytes per channel of each upload format.
UPLOAD_BYTES = {"srgb8": 1, "rgb16f-le": 2}

#: Texels of border round each tile the page puts in its atlas (the neighbouring tiles' texels, round
#: the seam and over the poles): a bilinear lookup's 2×2 taps reach half a texel past its point, so
#: one texel keeps every tap of a point inside the tile in the tile's own slot.
TILE_BORDER = 1

#: The widest level of a tiled panorama the page holds whole (with its mips, always loaded): the
#: fallback it draws where a region's tiles have not arrived yet. 1024×512 is 1.5 MiB of 8-bit codes
#: (3 MiB as half floats); the finer levels stream as tiles.
BASE_MAX_WIDTH = 1024

#: How the page streams tiles (``static/tiles.js``): the grid of screen cells whose required level it
#: computes each frame, the points sampled per cell along each side, the tile fetches in flight at
#: once, the atlas's side in texels (at most; the GPU's largest texture bounds it too) and the most
#: tiled levels the shader's uniforms hold.
TILE_CELLS = (16, 9)
TILE_CELL_SAMPLES = 5
TILE_MAX_FETCHES = 6
TILE_ATLAS_SIDE = 4096
TILE_MAX_LEVELS = 16


def options_script() -> bytes:
    """``static/options.js``: ``export const OPTIONS = {…};`` of :func:`terrell.options.viewer_options`,
    with the sky's constants as ``OPTIONS.sky`` (:func:`sky_constants`), the tone curves' as
    ``OPTIONS.curves`` (:func:`curve_constants`) and the mips' as ``OPTIONS.mips``."""
    mips = {"virtual_level_bytes": VIRTUAL_LEVEL_BYTES}
    options = {
        **viewer_options(), "sky": sky_constants(), "curves": curve_constants(), "mips": mips,
        "tiles": tile_constants(), "site_format": SITE_FORMAT,
    }  # fmt: skip
    body = json.dumps(options, ensure_ascii=False, allow_nan=False)
    header = "// terrell.options.viewer_options(), made by terrell.viewer.payloads.options_script."
    return f"{header}\nexport const OPTIONS = {body};\n".encode()


def curve_constants() -> dict:
    """The tone curves the shader runs as the CPU loop does (``OPTIONS.curves``): the sRGB transfer
    curve's constants (:mod:`terrell.colour.transfer`) and the ACES fit's matrices (row-major) and
    rational curve's coefficients (:data:`terrell.render.loop.ACES_CURVE`)."""
    return {
        "srgb": {
            "encoded_knee": SRGB_ENCODED_KNEE,
            "linear_knee": SRGB_LINEAR_KNEE,
            "slope": SRGB_SLOPE,
            "scale": SRGB_SCALE,
            "offset": SRGB_OFFSET,
            "exponent": SRGB_EXPONENT,
        },
        "aces": {
            "input": [list(row) for row in ACES_INPUT],
            "output": [list(row) for row in ACES_OUTPUT],
            "curve": list(ACES_CURVE),
        },
    }


def tile_constants() -> dict:
    """How the page streams a tiled panorama (``OPTIONS.tiles``): :data:`TILE_BORDER`,
    :data:`BASE_MAX_WIDTH` and the ``TILE_*`` constants."""
    return {
        "border": TILE_BORDER,
        "base_max_width": BASE_MAX_WIDTH,
        "cells": list(TILE_CELLS),
        "cell_samples": TILE_CELL_SAMPLES,
        "max_fetches": TILE_MAX_FETCHES,
        "atlas_side": TILE_ATLAS_SIDE,
        "max_levels": TILE_MAX_LEVELS,
    }


def sky_constants() -> dict:
    """What the stars' and the CMB's shaders need besides the arrays of :func:`sky_payload`: the frames
    (ICRS → world of each, :func:`terrell.sky.celestial.sky_to_world` without a rotation, row-major), the
    splat, the photometry and the radiation constants, the CMB's temperature, and how finely the CMB is
    sampled near the apex."""
    return {
        "frames": {frame: sky_to_world(frame).tolist() for frame in SKY_FRAMES},
        "psf_sigma_px": STAR_PSF_SIGMA_PX,
        "psf_radius_px": STAR_PSF_RADIUS_PX,
        "v_effective_nm": V_EFFECTIVE_NM,
        "log_v_zero_point": math.log(V_ZERO_POINT_W_M2_NM),
        "radiation_c2_nm_k": RADIATION_C2_NM_K,
        "log_radiation_c1": LOG_RADIATION_C1,
        "cmb_temperature_k": CMB_TEMPERATURE_K,
        # How finely the CMB is sampled near the apex at high rapidity (terrell.render.apex).
        "apex": {
            "samples_per_scale": SAMPLES_PER_SCALE,
            "reach": APEX_REACH,
            "reference_nm": REFERENCE_WAVELENGTH_NM,
            "max_supersample": MAX_APEX_SUPERSAMPLE,
            "bisection_steps": BISECTION_STEPS,
        },
    }


def sky_payload(stars: StarField, table: PlanckTable) -> tuple[dict, bytes]:
    """The JSON and bytes of ``/api/sky``: the stars' ICRS directions (N, 3), temperatures (K) and
    ln Ω (sr), then the Planck table's values and slopes side by side ((n, 2, 3): ln ∫B cmf dλ and its
    ln T-derivative), all little-endian float32, with the table's grid (ln T₀, 1/step, step) and its
    matrix from the integrals to linear sRGB (row-major)."""
    arrays = {
        "direction": stars.directions,
        "temperature": stars.temperature_k,
        "log_solid_angle": np.log(stars.solid_angle_sr),
        "planck": table.kernel_table(),
    }
    described = []
    chunks = []
    offset = 0
    for name, array in arrays.items():
        data = np.ascontiguousarray(array, dtype="<f4").tobytes()
        described.append(
            {"name": name, "dtype": "f32", "shape": list(np.shape(array)), "offset": offset, "length": len(data)}
        )
        chunks.append(data)
        offset += len(data)
    grid = [table.log_start, 1.0 / table.log_step, table.log_step]
    description = {
        "count": len(stars),
        "planck_grid": grid,
        "planck_to_rgb": table.rgb_matrix.tolist(),
        "arrays": described,
    }
    return description, b"".join(chunks)


def upload_format(pyramid) -> str:
    """``srgb8`` (an SRGB8 texture: the GPU decodes to linear before filtering, as the CPU samplers do)
    for 8-bit sRGB panoramas, ``rgb16f-le`` (RGB16F) for every other."""
    return "srgb8" if pyramid.texel_format == "srgb8" else "rgb16f-le"


def pyramid_level_bytes(pyramid, k: int) -> np.ndarray:
    """Level ``k`` of a panorama's pyramid in its upload format (:func:`upload_format`), one array of
    (H_k, W_k, 3) values. ``srgb8``: level 0's own codes, and the 16-bit sRGB mips rounded to 8 bits
    (a WebGL texture has one format for all its levels; a level the pyramid does not store, from its
    linear 2×2 means). ``rgb16f-le``: linear values as float16, decoded a band of rows at a time,
    clipped to 65504."""
    texel_format = upload_format(pyramid)
    width, height = int(pyramid.widths[k]), int(pyramid.heights[k])
    out = np.empty(width * height * 3, dtype=np.uint8 if texel_format == "srgb8" else "<f2")
    rows = max(1, _CHUNK // (3 * width))
    at = 0
    for row in range(0, height, rows):
        if texel_format == "srgb8" and k in pyramid.virtual_levels:
            # A level the pyramid does not store: its linear 2×2 means, encoded to 8 bits.
            linear = pyramid.linear_level(k, slice(row, row + rows)).reshape(-1)
            part = np.rint(srgb_encode(np.clip(linear, 0.0, 1.0)) * 255.0).astype(np.uint8)
            out[at : at + part.size] = part
        elif texel_format == "srgb8":
            codes = pyramid.level(k)[row : row + rows].reshape(-1)
            part = (
                codes
                if codes.dtype == np.uint8
                else ((codes.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
            )
            out[at : at + part.size] = part
        else:
            part = pyramid.linear_level(k, slice(row, row + rows)).reshape(-1)
            np.minimum(part, np.float32(_FLOAT16_MAX), out=out[at : at + part.size], casting="same_kind")
        at += part.size
    return out


def tile_upload_format(source) -> str:
    """The upload format of a tiled source's levels: ``srgb8`` where level 0 holds 8-bit sRGB codes
    (its 16-bit mips rounded to 8 bits, as :func:`pyramid_level_bytes` sends an 8-bit panorama's),
    ``rgb16f-le`` for 16-bit codes and float sources. One format for every level: the page's atlas
    is one texture."""
    return "srgb8" if np.dtype(source.dtypes[0]) == np.uint8 else "rgb16f-le"


def tiled_region_bytes(source, level: int, x0: int, y0: int, x1: int, y1: int, border: int = 0) -> np.ndarray:
    """Texels [y0 − border, y1 + border) × [x0 − border, x1 + border) of level ``level`` of a tiled
    source (:class:`terrell.io.tiled.TiledSource`) in its upload format (:func:`tile_upload_format`),
    one array of (rows, columns, 3) values. Texels outside the level are addressed as the samplers
    address a panorama (docs/design.md §2): columns round the seam, and a row above the top (below
    the bottom) is the row as far below it (above it), half a turn round. Read through the source's
    tile cache."""
    width, height = source.levels[level]
    if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height) or not 0 <= border <= min(width, height):
        raise ValueError(
            f"region [{x0}, {x1}) × [{y0}, {y1}) with border {border} is not inside level {level} ({width}x{height})"
        )
    stored = np.empty((y1 - y0 + 2 * border, x1 - x0 + 2 * border, 3), dtype=source.dtypes[level])
    columns = np.arange(x0 - border, x1 + border)
    rows = np.arange(y0 - border, y1 + border)
    # Over a pole: the mirrored row, half a turn round (sampling/kernels.py, render.frag.glsl wrapped_texel).
    over = (rows < 0) | (rows >= height)
    mirrored = np.where(rows < 0, -1 - rows, np.where(rows >= height, 2 * height - 1 - rows, rows))
    at = 0
    # Bands of output rows read alike: those over the top, those inside, those under the bottom.
    for band in (rows < 0, ~over, rows >= height):
        count = int(band.sum())
        if count == 0:
            continue
        source_rows = mirrored[band]
        shifted = (columns + (width // 2 if over[band][0] else 0)) % width
        top, bottom = int(source_rows.min()), int(source_rows.max()) + 1
        # Runs of consecutive source columns (a region crosses the seam at most once or twice).
        breaks = np.flatnonzero(np.diff(shifted) != 1) + 1
        start = 0
        for stop in [*breaks.tolist(), len(shifted)]:
            left = int(shifted[start])
            block = source.read_region(level, left, top, left + (stop - start), bottom)
            stored[at : at + count, start:stop] = block[source_rows - top]
            start = stop
        at += count
    return _upload_values(stored, tile_upload_format(source))


def _upload_values(stored: np.ndarray, texel_format: str) -> np.ndarray:
    """Stored samples (uint8 or uint16 sRGB codes, or float32 linear) → the upload format's values."""
    if texel_format == "srgb8":
        if stored.dtype == np.uint8:
            return np.ascontiguousarray(stored)
        return ((stored.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
    if stored.dtype.kind == "f":
        linear = stored.astype(np.float32, copy=False)
    else:
        linear = srgb_decode_lut(8 if stored.dtype == np.uint8 else 16)[stored]
    return np.clip(linear, 0.0, np.float32(_FLOAT16_MAX)).astype("<f2")

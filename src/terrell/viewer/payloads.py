"""The viewer's payloads: a panorama's mip pyramid and the colour tables as the browser uploads them.

Pure functions of the data (no HTTP, no caches): :mod:`terrell.viewer.server` serves what they make.

* Pyramids (``/api/panorama`` and ``.bin``): ``srgb8`` (8-bit sRGB codes, for an SRGB8 texture) for
  8-bit sources and ``rgb16f-le`` (float16 little-endian linear RGB) for every other, from the first
  level at most ``max_width`` pixels wide down to the 2×1 level.
* Colour tables (``/api/tables`` and ``.bin``): the CPU renderer's Doppler-stage arrays
  (:meth:`terrell.colour.models.ColourShift.arguments`), little-endian float32 (``bin_start``: int32),
  described by name, dtype, shape, offset and length.
* The sky (``/api/sky`` and ``.bin``): the star catalogue (ICRS unit vectors, temperatures and ln Ω,
  float32) and the Planck table (:func:`terrell.colour.blackbody.planck_table`, float32), for the
  stars' and the CMB's shaders.
* Options (``/static/options.js``): :func:`terrell.options.viewer_options` and the sky's constants
  (:func:`sky_constants`) as an ES module, so the page's choices, codes, defaults and constants are
  terrell's own, not copies.
"""

from __future__ import annotations

import json

import math

import numpy as np

from terrell.colour.blackbody import LOG_RADIATION_C1, RADIATION_C2_NM_K, PlanckTable
from terrell.colour.models import ColourShift
from terrell.colour.transfer import srgb_encode
from terrell.options import SKY_FRAMES, viewer_options
from terrell.render.apex import APEX_REACH, BISECTION_STEPS, MAX_APEX_SUPERSAMPLE, REFERENCE_WAVELENGTH_NM, SAMPLES_PER_SCALE
from terrell.render.sky import CMB_TEMPERATURE_K
from terrell.render.stars import STAR_PSF_RADIUS_PX, STAR_PSF_SIGMA_PX
from terrell.sky.frames import sky_to_world
from terrell.sky.photometry import V_EFFECTIVE_NM, V_ZERO_POINT_W_M2_NM
from terrell.sky.stars import StarField

__all__ = [
    "TABLE_ARRAY_NAMES",
    "options_script",
    "UPLOAD_BYTES",
    "pyramid_description",
    "pyramid_bytes",
    "sky_constants",
    "sky_payload",
    "start_level",
    "table_key",
    "table_payload",
    "upload_format",
]

#: Names of the arrays of ``/api/tables``, in order: those of the colour stage
#: (:attr:`terrell.colour.models.ColourShift.TABLE_NAMES`).
TABLE_ARRAY_NAMES = ColourShift.TABLE_NAMES

#: Largest finite float16: brighter texels (an HDR sun) are clipped to it rather than sent as inf.
_FLOAT16_MAX = 65504.0
#: Rows of a level converted per step (about 1 MiB of texels): bounds the float temporaries.
_CHUNK = 1 << 20

#: Bytes per channel of each upload format.
UPLOAD_BYTES = {"srgb8": 1, "rgb16f-le": 2}


def pyramid_description(pyramid, name: str, ident: int, max_width: int | None = None) -> dict:
    """The JSON of ``/api/panorama`` for a panorama's pyramid, its ``name`` and its ``ident``: the
    levels from :func:`start_level` down to the 2×1 level, each with its offset and length in the
    bytes of :func:`pyramid_bytes`."""
    start = start_level(pyramid, max_width)
    levels = []
    offset = 0
    texel_format = upload_format(pyramid)
    for k in range(start, pyramid.levels):
        w, h = int(pyramid.widths[k]), int(pyramid.heights[k])
        length = w * h * 3 * UPLOAD_BYTES[texel_format]
        levels.append({"width": w, "height": h, "offset": offset, "length": length})
        offset += length
    width, height = levels[0]["width"], levels[0]["height"]
    return {
        "name": name,
        "id": ident,
        "width": width,
        "height": height,
        "format": texel_format,
        "levels": levels,
        "url": f"/api/panorama.bin?id={ident}&max_width={width}",
    }


def options_script() -> bytes:
    """``/static/options.js``: ``export const OPTIONS = {…};`` of :func:`terrell.options.viewer_options`,
    with the sky's constants as ``OPTIONS.sky`` (:func:`sky_constants`)."""
    body = json.dumps({**viewer_options(), "sky": sky_constants()}, ensure_ascii=False, allow_nan=False)
    return f"// terrell.options.viewer_options(), made by the server (terrell.viewer.payloads.options_script).\nexport const OPTIONS = {body};\n".encode()


def sky_constants() -> dict:
    """What the stars' and the CMB's shaders need besides the arrays of :func:`sky_payload`: the frames
    (ICRS → world of each, :func:`terrell.sky.frames.sky_to_world` without a rotation, row-major), the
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
        described.append({"name": name, "dtype": "f32", "shape": list(np.shape(array)), "offset": offset, "length": len(data)})
        chunks.append(data)
        offset += len(data)
    grid = [table.log_start, 1.0 / table.log_step, table.log_step]
    description = {"count": len(stars), "planck_grid": grid, "planck_to_rgb": table.rgb_matrix.tolist(), "arrays": described}
    return description, b"".join(chunks)


def table_key(spectrum: str, shift: ColourShift) -> tuple:
    """What identifies a :func:`table_payload` (speeds whose tables coincide share one key)."""
    tables = shift.tables()
    shapes = tuple(np.shape(a) for a in tables.values())
    return (spectrum, int(shift.code), tuple(float(v) for v in tables["table_params"]), shapes)


def table_payload(spectrum: str, shift: ColourShift) -> tuple[dict, bytes]:
    """The JSON and bytes of ``/api/tables`` for a spectral model's :class:`ColourShift`."""
    described = []
    chunks = []
    offset = 0
    for name, array in shift.tables().items():
        dtype = "<i4" if name == "bin_start" else "<f4"
        data = np.ascontiguousarray(array, dtype=dtype).tobytes()
        kind = "i32" if dtype == "<i4" else "f32"
        described.append({"name": name, "dtype": kind, "shape": list(np.shape(array)), "offset": offset, "length": len(data)})
        chunks.append(data)
        offset += len(data)
    return {"spectrum": spectrum, "code": int(shift.code), "arrays": described}, b"".join(chunks)


def upload_format(pyramid) -> str:
    """``srgb8`` (an SRGB8 texture: the GPU decodes to linear before filtering, as the CPU samplers do)
    for 8-bit sRGB panoramas, ``rgb16f-le`` (RGB16F) for every other."""
    return "srgb8" if pyramid.texel_format == "srgb8" else "rgb16f-le"


def pyramid_bytes(pyramid, start: int) -> np.ndarray:
    """Levels ``start…`` in the upload format, one array. ``srgb8``: level 0's own codes, and the
    16-bit sRGB mips rounded to 8 bits (a WebGL texture has one format for all its levels; a level
    the pyramid does not store, from its linear 2×2 means).
    ``rgb16f-le``: linear values as float16, decoded a band of rows at a time, clipped to 65504."""
    texel_format = upload_format(pyramid)
    total = sum(int(pyramid.widths[k] * pyramid.heights[k]) * 3 for k in range(start, pyramid.levels))
    out = np.empty(total, dtype=np.uint8 if texel_format == "srgb8" else "<f2")
    at = 0
    for k in range(start, pyramid.levels):
        width, height = int(pyramid.widths[k]), int(pyramid.heights[k])
        rows = max(1, _CHUNK // (3 * width))
        for row in range(0, height, rows):
            if texel_format == "srgb8" and k in pyramid.virtual_levels:
                # A level the pyramid does not store: its linear 2×2 means, encoded to 8 bits.
                linear = pyramid.linear_level(k, slice(row, row + rows)).reshape(-1)
                part = np.rint(srgb_encode(np.clip(linear, 0.0, 1.0)) * 255.0).astype(np.uint8)
                out[at : at + part.size] = part
            elif texel_format == "srgb8":
                codes = pyramid.level(k)[row : row + rows].reshape(-1)
                part = codes if codes.dtype == np.uint8 else ((codes.astype(np.uint32) * 255 + 32767) // 65535).astype(np.uint8)
                out[at : at + part.size] = part
            else:
                part = pyramid.linear_level(k, slice(row, row + rows)).reshape(-1)
                np.minimum(part, np.float32(_FLOAT16_MAX), out=out[at : at + part.size], casting="same_kind")
            at += part.size
    return out


def start_level(pyramid, max_width: int | None) -> int:
    """The first level at most ``max_width`` wide (the last, 2×1, if none is; 0 without a limit)."""
    if max_width is None:
        return 0
    for k in range(pyramid.levels):
        if int(pyramid.widths[k]) <= max_width:
            return k
    return pyramid.levels - 1

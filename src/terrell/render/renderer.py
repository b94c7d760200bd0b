"""Render what a camera moving with velocity beta sees, from a panorama (the public entry point).

The image-based method of Weiskopf, Kobras & Ruder (IEEE Visualization 2000): the panorama samples
the plenoptic function at one event; the moving camera sees its Lorentz transform (docs/design.md §3).
Effects (paper §5):

* ``geometry``: aberration only (paper §5.2) — where things appear;
* ``searchlight``: aberration and the D⁻⁴ brightness change of wavelength-integrated radiance;
* ``doppler``: aberration and the Doppler colour shift of the reconstructed spectrum, with each
  colour kept at the luminance it has at rest (the hue and saturation change alone; the physical
  brightness change — D⁻⁴ overall, D⁻⁵ per wavelength — is left out);
* ``full``: all three, the paper's "completely relativistic rendering" (§5.1): the spectrum of the
  chosen model (``spectrum=``, :mod:`terrell.colour.models`) shifted, λ' = Dλ, and scaled,
  L'_λ = D⁻⁵ L_λ, then integrated to colour — by table lookups inside the loop.

A :class:`~terrell.sampling.spectral.SpectralPanorama` (bands at known wavelengths) needs no model:
its own spectrum is shifted.

Everything per pixel runs in one compiled loop (:mod:`terrell.render.kernel`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.dominant_wavelength import DEFAULT_BAND_NM, check_band
from terrell.colour.linear_models import band_matrix_exact
from terrell.colour.models import MATRIX_LOG_STEP, SPECTRA, ColourShift, Spectrum, doppler_range, log_grid
from terrell.colour.transfer import srgb8_tables
from terrell.constants import REC709_LUMA
from terrell.physics.boost import as_velocity
from terrell.projections.camera import FisheyeModel, Projection, camera_rays, focal_length, forward_vector, orientation_matrix, projection_code
from terrell.jit import run_tiles
from terrell.render.kernel import (
    TONEMAP_CODES,
    encode_kernel,
    gamut_map_kernel,
    render_colour_kernel,
    render_kernel,
    tile_count,
)
from terrell.sampling.kernels import SAMPLING_CODES
from terrell.sampling.panorama import Panorama
from terrell.sampling.spectral import SpectralPanorama
from terrell.sources import load_panorama

__all__ = [
    "AUTO_EXPOSURES",
    "EFFECTS",
    "ENCODINGS",
    "SPECTRA",
    "SAMPLINGS",
    "TONEMAPS",
    "AutoExposure",
    "Effects",
    "Encoding",
    "Spectrum",
    "Sampling",
    "Tonemap",
    "View",
    "auto_exposure_ev",
    "encode_srgb",
    "observer_velocity",
    "render",
    "render_view",
]

Effects = Literal["geometry", "searchlight", "doppler", "full"]
Sampling = Literal["anisotropic", "trilinear", "bilinear"]
Tonemap = Literal["clip", "reinhard", "aces"]
Encoding = Literal["srgb", "linear"]
AutoExposure = Literal["log-average", "percentile"]
AUTO_EXPOSURES: tuple[str, ...] = get_args(AutoExposure)
EFFECTS: tuple[str, ...] = get_args(Effects)
SAMPLINGS: tuple[str, ...] = get_args(Sampling)
TONEMAPS: tuple[str, ...] = get_args(Tonemap)
ENCODINGS: tuple[str, ...] = get_args(Encoding)

#: Radiance exponent of each effect: L' = D^power · L (docs/design.md §3, wavelength-integrated).
_RADIANCE_POWER = {"geometry": 0, "searchlight": -4, "doppler": 0, "full": -4}
#: Effects that shift colour through a spectral model.
_SHIFTS_COLOUR = ("doppler", "full")

#: Middle grey that automatic exposure maps the log-average luminance to (Reinhard et al. 2002).
AUTO_EXPOSURE_KEY = 0.18
#: Percentile of the luminance that ``auto_exposure="percentile"`` maps to 1 (white): at most 1 % of
#: the view clips.
AUTO_EXPOSURE_PERCENTILE = 99.0
#: Long side, in pixels, of the preview that automatic exposure measures.
_AUTO_EXPOSURE_PREVIEW = 256
#: Keeps log(L) finite for black pixels in the log-average (Reinhard et al. 2002, Eq. 1).
_LOG_AVERAGE_DELTA = 1e-6
#: Largest exposure in stops either way: 2^±1000 is still a finite float64 (D⁻⁴ at β = 1 − 1e-15 is
#: only 2^±200), so anything beyond is a typo that would overflow.
MAX_EXPOSURE_EV = 1000.0
#: Largest output side accepted (a guard against typos such as 192000x1080).
MAX_OUTPUT_SIDE = 32768
#: Linear values at which the 8-bit sRGB code steps (see :func:`~terrell.colour.transfer.srgb8_tables`).
_SRGB8_TABLES = srgb8_tables()
#: Default cap on anisotropic taps per lookup (as common GPUs' 16×).
DEFAULT_MAX_ANISO = 16


@dataclass(frozen=True)
class View:
    """What a render looks at and how: the observer's motion, the camera and the effects.

    The fields are :func:`render`'s parameters of the same names (see there), checked when the view
    is made; a view is all of :func:`render` but the panorama, the output size, the exposure and the
    encoding. :func:`render_view` renders one, :func:`auto_exposure_ev` measures one, and a film
    makes one per frame with :func:`dataclasses.replace`.

    Raises
    ------
    ValueError, TypeError
        For a field out of its range or of the wrong kind (the message names the field).
    """

    beta: float | tuple[float, float, float] = 0.0
    heading_deg: tuple[float, float] | None = None
    look_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    fov_deg: float = 90.0
    projection: Projection = "perspective"
    fisheye_model: FisheyeModel = "equidistant"
    effects: Effects = "geometry"
    spectrum: Spectrum = "dominant-wavelength"
    band_nm: tuple[float, float] = DEFAULT_BAND_NM
    sampling: Sampling = "anisotropic"
    supersample: int = 1
    max_aniso: int = DEFAULT_MAX_ANISO
    velocity: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The order of the checks is render()'s: the first bad field is the one reported.
        object.__setattr__(self, "velocity", observer_velocity(self.beta, heading_deg=self.heading_deg, look_deg=self.look_deg))
        _check_choice("effects", self.effects, EFFECTS)
        _check_choice("spectrum", self.spectrum, SPECTRA)
        _check_choice("sampling", self.sampling, SAMPLINGS)
        object.__setattr__(self, "supersample", _check_int("supersample", self.supersample, 1, 16))
        object.__setattr__(self, "max_aniso", _check_int("max_aniso", self.max_aniso, 1, 64))
        object.__setattr__(self, "band_nm", check_band(self.band_nm))


def render(
    panorama: Panorama | SpectralPanorama | NDArray | str | os.PathLike[str],
    *,
    beta: float | ArrayLike,
    heading_deg: tuple[float, float] | None = None,
    look_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
    fov_deg: float = 90.0,
    size: tuple[int, int] = (1920, 1080),
    projection: Projection = "perspective",
    fisheye_model: FisheyeModel = "equidistant",
    effects: Effects = "geometry",
    spectrum: Spectrum = "dominant-wavelength",
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    exposure_ev: float | Literal["auto"] = 0.0,
    auto_exposure: AutoExposure = "log-average",
    tonemap: Tonemap = "clip",
    encoding: Encoding = "srgb",
    sampling: Sampling = "anisotropic",
    supersample: int = 1,
    max_aniso: int = DEFAULT_MAX_ANISO,
) -> NDArray:
    """Render the view of a camera moving with velocity ``beta`` through the panorama's world.

    Parameters
    ----------
    panorama : Panorama, SpectralPanorama, Rig, ndarray, (bands, wavelengths_nm) or path
        The plenoptic function in the object frame: a :class:`~terrell.Panorama`, a
        :class:`~terrell.SpectralPanorama`, a camera rig (:class:`terrell.stitch.Rig`, stitched with
        its settings), an (H, 2H, 3) array (float = linear, uint8/uint16 = sRGB), a pair of spectral
        bands (H, 2H, N) and their wavelengths in nm (N,), or an image file / spectral EXR /
        cube-face directory / rig file (``.toml``).
    beta : float or array_like of shape (3,)
        Observer velocity in units of c: a speed (|β| < 1) along ``heading_deg``, or a velocity
        3-vector in the object frame (then ``heading_deg`` must be None).
    heading_deg : (yaw, pitch) in degrees, optional
        Direction of motion; default: the look direction.
    look_deg : (yaw, pitch, roll) in degrees
        Camera orientation (docs/design.md §1; roll sign in :mod:`terrell.projections.camera`).
    fov_deg : float
        Horizontal field of view in degrees: (0, 180) for perspective, (0, 360] for fisheye;
        ignored for equirect.
    size : (width, height)
        Output size in pixels.
    projection : {"perspective", "equirect", "fisheye"}
    fisheye_model : {"equidistant", "equisolid"}
    effects : {"geometry", "searchlight", "doppler", "full"}
        Aberration only; with the D⁻⁴ searchlight; with the Doppler colour shift at the rest
        luminance; or all three (the physical result).
    spectrum : {"dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"}
        Spectral model that reconstructs a spectrum from RGB for ``doppler``/``full``
        (:mod:`terrell.colour.models`); ignored for a spectral panorama, which has its own spectrum.
    band_nm : (min, max)
        Band of the dominant-wavelength model's flat part in nm; must cover [360, 830].
    exposure_ev : float or "auto"
        Exposure in stops (the image is multiplied by 2**EV), or "auto" (:func:`auto_exposure_ev`).
        For a film, measure once with :func:`auto_exposure_ev` and pass the number to every frame.
    auto_exposure : {"log-average", "percentile"}
        Automatic exposure: the log-average luminance to middle grey 0.18, or the 99th percentile
        of luminance to 1.
    tonemap : {"clip", "reinhard", "aces"}
        Tone mapper applied before sRGB encoding (ignored for ``encoding="linear"``).
    encoding : {"srgb", "linear"}
        ``"srgb"``: uint8 (H, W, 3) sRGB image; ``"linear"``: float32 (H, W, 3) linear radiance,
        exposure applied, not tone-mapped or clamped (for EXR).
    sampling : {"anisotropic", "trilinear", "bilinear"}
        Footprint filter (bilinear aliases where the view minifies the panorama).
    supersample : int
        Samples per pixel along each axis (1–16); each sample is filtered by its own footprint.
    max_aniso : int
        Most anisotropic taps per lookup (1–64).

    Returns
    -------
    ndarray
        (height, width, 3) uint8 (sRGB) or float32 (linear, never negative with a colour shift:
        colours outside the sRGB gamut are desaturated at constant luminance).
    """
    pano = load_panorama(panorama)
    view = View(
        beta, heading_deg, look_deg, fov_deg, projection, fisheye_model, effects, spectrum, band_nm, sampling, supersample, max_aniso
    )
    return render_view(pano, view, size=size, exposure_ev=exposure_ev, auto_exposure=auto_exposure, tonemap=tonemap, encoding=encoding)


def render_view(
    panorama: Panorama | SpectralPanorama | NDArray | str | os.PathLike[str],
    view: View,
    *,
    size: tuple[int, int] = (1920, 1080),
    exposure_ev: float | Literal["auto"] = 0.0,
    auto_exposure: AutoExposure = "log-average",
    tonemap: Tonemap = "clip",
    encoding: Encoding = "srgb",
) -> NDArray:
    """Render a :class:`View` of the panorama: :func:`render` with the view's fields given as one
    value (parameters and result as there)."""
    if not isinstance(view, View):
        raise TypeError(f"view must be a terrell.render.View, got {type(view).__name__}")
    compiled = _Compiled(load_panorama(panorama), view)
    width, height = _check_size(size)
    _check_choice("tonemap", tonemap, TONEMAPS)
    _check_choice("encoding", encoding, ENCODINGS)
    _check_choice("auto_exposure", auto_exposure, AUTO_EXPOSURES)
    if exposure_ev == "auto":
        exposure = _measure_exposure(compiled, width / height, auto_exposure)
    else:
        exposure = _check_exposure(exposure_ev)
    scale = 2.0**exposure
    if encoding == "linear":
        out = np.empty((height, width, 3), dtype=np.float32)
        compiled.run(out, None, scale, 0)
        return out
    out8 = np.empty((height, width, 3), dtype=np.uint8)
    compiled.run(None, out8, scale, TONEMAP_CODES[tonemap])
    return out8


def auto_exposure_ev(
    panorama: Panorama | SpectralPanorama | NDArray | str | os.PathLike[str],
    view: View | None = None,
    *,
    aspect: float = 16 / 9,
    method: AutoExposure = "log-average",
    **view_fields,
) -> float:
    """Exposure (EV) for a view: its log-average luminance to middle grey 0.18, or its 99th
    percentile of luminance to 1 (``method="percentile"``).

    Measures a small preview (long side 256 px) of the same view, so the cost is independent of
    the output size and the result is deterministic. The view is ``view`` (a :class:`View`) or, if
    that is None, ``View(**view_fields)``: :func:`render`'s view parameters (``beta``,
    ``heading_deg``, ``look_deg``, ``fov_deg``, ``projection``, ``effects``, ``spectrum`` …). Pixels that see nothing (outside a fisheye circle) are left out. A black view
    gives EV 0. To keep a film's exposure fixed, call this once (e.g. on its first or brightest
    frame) and pass the result as ``exposure_ev`` to every frame.
    """
    _check_choice("method", method, AUTO_EXPOSURES)
    if view is None:
        view = View(**view_fields)
    elif view_fields:
        raise TypeError(f"give either a view or its fields, not both (got {', '.join(sorted(view_fields))})")
    return _measure_exposure(_Compiled(load_panorama(panorama), view), aspect, method)


def _measure_exposure(view: "_Compiled", aspect: float, method: str) -> float:
    """:func:`auto_exposure_ev` of a view already turned into the loop's arguments."""
    if aspect >= 1.0:
        w, h = _AUTO_EXPOSURE_PREVIEW, max(1, round(_AUTO_EXPOSURE_PREVIEW / aspect))
    else:
        w, h = max(1, round(_AUTO_EXPOSURE_PREVIEW * aspect)), _AUTO_EXPOSURE_PREVIEW
    preview = np.empty((h, w, 3), dtype=np.float32)
    view.run(preview, None, 1.0, 0, override_supersample=1)
    luminance = preview.astype(np.float64) @ np.array(REC709_LUMA)
    _, valid = view.valid_mask(w, h)
    values = luminance[valid]
    if values.size == 0 or not np.any(values > 0.0):
        return 0.0
    if method == "percentile":
        high = float(np.percentile(values, AUTO_EXPOSURE_PERCENTILE))
        # A view that is more than 99 % black (stars on black): expose for its brightest pixel.
        return math.log2(1.0 / (high if high > 0.0 else float(values.max())))
    log_average = math.exp(float(np.mean(np.log(_LOG_AVERAGE_DELTA + values))))
    return math.log2(AUTO_EXPOSURE_KEY / log_average)


def observer_velocity(
    beta: float | ArrayLike,
    *,
    heading_deg: tuple[float, float] | None = None,
    look_deg: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> NDArray[np.float64]:
    """The observer's velocity 3-vector (units of c) from a speed and a heading, or a given vector.

    ``beta`` as a number is the speed along ``heading_deg`` = (yaw, pitch) in degrees (default:
    the look direction's yaw and pitch); as a 3-vector it is the velocity itself.
    """
    arr = np.asarray(beta, dtype=np.float64) if not isinstance(beta, str) else None
    if arr is None or arr.ndim not in (0, 1):
        raise TypeError(f"beta must be a speed or a velocity 3-vector, got {beta!r}")
    if arr.ndim == 1:
        if heading_deg is not None:
            raise ValueError("give either beta as a 3-vector or a speed with heading_deg, not both")
        return as_velocity(arr, "beta")
    speed = float(arr)
    if not math.isfinite(speed) or abs(speed) >= 1.0:
        raise ValueError(f"beta must be a speed with |beta| < 1 (units of c), got {speed!r}")
    if heading_deg is None:
        yaw_deg, pitch_deg = _check_angles("look_deg", look_deg, 3)[:2]
    else:
        yaw_deg, pitch_deg = _check_angles("heading_deg", heading_deg, 2)
    return speed * forward_vector(math.radians(yaw_deg), math.radians(pitch_deg))


class _Compiled:
    """A view of one panorama, turned into the compiled loop's arguments once."""

    def __init__(self, pano: Panorama | SpectralPanorama, view: View):
        look_deg, fov_deg, projection, fisheye_model = view.look_deg, view.fov_deg, view.projection, view.fisheye_model
        effects, spectrum, band_nm, sampling = view.effects, view.spectrum, view.band_nm, view.sampling
        yaw, pitch, roll = (math.radians(a) for a in _check_angles("look_deg", look_deg, 3))
        self.pano = pano
        self.beta = np.ascontiguousarray(view.velocity, dtype=np.float64)
        self.gamma = 1.0 / math.sqrt(1.0 - float(self.beta @ self.beta))
        self.rot = orientation_matrix(yaw, pitch, roll)
        self.projection = projection
        self.fisheye_model = fisheye_model
        self.code = projection_code(projection, fisheye_model)
        self.fov = math.radians(_check_finite("fov_deg", fov_deg))
        if projection != "equirect":
            focal_length(projection, 1, self.fov, fisheye_model)  # validates the fov range
        self.power = _RADIANCE_POWER[effects]
        self.keep_luminance = effects == "doppler"
        self.sampling_code = SAMPLING_CODES[sampling]
        self.supersample = view.supersample
        self.max_aniso = view.max_aniso
        shifts = effects in _SHIFTS_COLOUR
        low, high = doppler_range(math.sqrt(float(self.beta @ self.beta))) if shifts else (1.0, 1.0)
        if isinstance(pano, SpectralPanorama):
            # One pass per group of three bands, each with its block of the band → colour matrix.
            self.passes = [(group, shift) for group, shift in zip(pano.groups, _band_shifts(pano.wavelengths_nm, low, high))]
            self.gamut = False  # mapped once the groups are summed
        else:
            shift = ColourShift(spectrum if shifts else None, band_nm, low, high)
            self.passes = [(pano, shift)]
            self.gamut = shifts

    def valid_mask(self, width, height):
        return camera_rays(self.projection, width, height, self.fov if self.projection != "equirect" else 1.0, self.fisheye_model)

    def run(self, out_linear, out_srgb, exposure_scale, tonemap_code, override_supersample=None):
        encode = out_srgb is not None
        width = out_srgb.shape[1] if encode else out_linear.shape[1]
        focal = focal_length(self.projection, width, self.fov, self.fisheye_model)
        if len(self.passes) > 1:
            # Spectral bands: add every group's linear contribution, gamut-map the sum, then encode.
            linear = out_linear if not encode else np.empty(out_srgb.shape, dtype=np.float32)
            linear[...] = 0.0
            for pano, shift in self.passes:
                self._call(pano, shift, focal, linear, None, exposure_scale, 0, True, False, override_supersample)
            gamut_map_kernel(linear)
            if encode:
                encode_kernel(linear, 1.0, tonemap_code, False, *_SRGB8_TABLES, out_srgb)
            return
        pano, shift = self.passes[0]
        self._call(pano, shift, focal, out_linear, out_srgb, exposure_scale, tonemap_code, False, self.gamut, override_supersample)

    def _call(self, pano, shift, focal, out_linear, out_srgb, exposure_scale, tonemap_code, accumulate, gamut, override_supersample):
        encode = out_srgb is not None
        target = out_srgb if encode else out_linear
        run_tiles(
            render_colour_kernel if shift.code != 0 else render_kernel,
            tile_count(target.shape[1], target.shape[0]),
            pano.pyramid.texture,
            self.code,
            focal,
            self.rot,
            self.beta,
            self.gamma,
            self.power,
            *shift.arguments(),
            self.keep_luminance,
            gamut,
            float(exposure_scale),
            self.sampling_code,
            self.max_aniso,
            override_supersample or self.supersample,
            tonemap_code,
            encode,
            accumulate,
            *_SRGB8_TABLES,
            out_linear if out_linear is not None else _EMPTY_LINEAR,
            out_srgb if encode else _EMPTY_SRGB,
        )


_EMPTY_LINEAR = np.empty((0, 0, 3), dtype=np.float32)
_EMPTY_SRGB = np.empty((0, 0, 3), dtype=np.uint8)


def _band_shifts(wavelengths_nm, doppler_min, doppler_max) -> list[ColourShift]:
    """Per group of three bands, the colour stage with its 3×3 blocks of M(D) over the view's D range."""
    first, last = log_grid(doppler_min, doppler_max, MATRIX_LOG_STEP)
    if doppler_min == doppler_max == 1.0:
        first, last = 0, 1  # no shift: M(1) at both nodes
        doppler = np.ones(2)
    else:
        doppler = np.exp(np.arange(first, last + 1) * MATRIX_LOG_STEP)
    matrices = band_matrix_exact(wavelengths_nm, doppler)
    shifts = []
    for start in range(0, matrices.shape[2], 3):
        block = np.zeros((doppler.size, 3, 3))
        block[:, :, : min(3, matrices.shape[2] - start)] = matrices[:, :, start : start + 3]
        shifts.append(ColourShift(None, matrices=block, log_start=first * MATRIX_LOG_STEP))
    return shifts


def encode_srgb(linear: NDArray, *, exposure_ev: float = 0.0, tonemap: Tonemap = "clip") -> NDArray[np.uint8]:
    """Exposure, tone map and 8-bit sRGB encoding of a linear (H, W, 3) image."""
    _check_choice("tonemap", tonemap, TONEMAPS)
    arr = np.ascontiguousarray(linear, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"expected a linear (H, W, 3) image, got shape {arr.shape}")
    out = np.empty(arr.shape, dtype=np.uint8)
    encode_kernel(arr, 2.0 ** _check_exposure(exposure_ev), TONEMAP_CODES[tonemap], False, *_SRGB8_TABLES, out)
    return out


def _check_size(size) -> tuple[int, int]:
    try:
        width, height = (int(s) for s in size)
        exact = all(int(s) == s for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    if not exact or not (1 <= width <= MAX_OUTPUT_SIDE and 1 <= height <= MAX_OUTPUT_SIDE):
        raise ValueError(f"size must be whole pixels, each side in 1..{MAX_OUTPUT_SIDE}, got {size!r}")
    return width, height


def _check_choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def _check_int(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or int(value) != value or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")
    return int(value)


def _check_finite(name: str, value) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def _check_exposure(value) -> float:
    ev = _check_finite("exposure_ev", value)
    if abs(ev) > MAX_EXPOSURE_EV:
        raise ValueError(f"exposure_ev must be within ±{MAX_EXPOSURE_EV:g} stops, got {value!r}")
    return ev


def _check_angles(name: str, angles, count: int) -> tuple[float, ...]:
    try:
        values = tuple(float(a) for a in angles)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {count} angles in degrees, got {angles!r}") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {count} finite angles in degrees, got {angles!r}")
    return values

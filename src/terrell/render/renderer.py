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
its own spectrum is shifted. Nor does a :class:`~terrell.sampling.spectral.TemperaturePanorama`: a
blackbody at T is seen as one at T/D, whose colour the loop reads from a table over T (exact at any D).

Everything per pixel runs in one compiled loop (:mod:`terrell.render.loop`).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell import options
from terrell.colour.linear_models import band_matrix_exact
from terrell.colour.shift_tables import MATRIX_LOG_STEP, ColourShift, log_grid
from terrell.colour.transfer import srgb8_tables
from terrell.constants import REC709_LUMA
from terrell.errors import InputError
from terrell.io.budget import PAGE_BUDGET_VARIABLE
from terrell.jit import run_tiles
from terrell.options import (
    AUTO_EXPOSURE_KEY,
    AUTO_EXPOSURE_PERCENTILE,
    AUTO_EXPOSURE_PREVIEW,
    AUTO_EXPOSURES,
    DEFAULT_BAND_NM,
    DEFAULT_EXPOSURE_EV,
    DEFAULT_FOV_DEG,
    DEFAULT_LOOK_DEG,
    DEFAULT_MAX_ANISO,
    DEFAULT_PANORAMA_RADIANCE,
    DEFAULT_SIZE,
    DEFAULT_SUPERSAMPLE,
    EFFECTS,
    ENCODINGS,
    LOG_AVERAGE_DELTA,
    MAX_ANISO_RANGE,
    RADIANCE_POWER,
    SAMPLINGS,
    SHIFTS_COLOUR,
    SPECTRA,
    SUPERSAMPLE_RANGE,
    TONEMAP_CLIP,
    TONEMAPS,
    AutoExposure,
    Effects,
    Encoding,
    FisheyeModel,
    Projection,
    Sampling,
    Spectrum,
    Tonemap,
    check_angles,
    check_band,
    check_choice,
    check_exposure,
    check_finite,
    check_fov,
    check_frustum,
    check_rapidity,
    check_size,
    check_speed,
)
from terrell.physics.boost import Velocity, as_velocity
from terrell.projections.camera import (
    Intrinsics,
    camera_intrinsics,
    camera_rays,
    forward_vector,
    orientation_matrix,
    projection_code,
)
from terrell.render.apex import apex_sampling
from terrell.render.compile_cache import before_first_call
from terrell.render.loop import (
    MAGNIFYING_KERNELS,
    encode_kernel,
    gamut_map_kernel,
    render_colour_kernel,
    render_kernel,
    render_planck_kernel,
    scratch_shape,
    tile_count,
)
from terrell.render.sky_composite import Sky, cmb_panorama
from terrell.render.stars import splat_stars
from terrell.sampling.paged import PageBudgetError, PagedPyramid
from terrell.sampling.panorama import Panorama
from terrell.sampling.spectral import SpectralPanorama, TemperaturePanorama
from terrell.sky.celestial import SkyFrame
from terrell.sky.star_field import StarField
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

#: Coverage from which a preview pixel counts as seen by the cameras (half its footprint or more).
_COVERED = 0.5
#: float64 machine epsilon.
_EPS = float(np.finfo(np.float64).eps)
#: The codes the compiled loop reads for the tone mappers and the filters.
_TONEMAP_CODES = options.tonemap.codes or {}
_SAMPLING_CODES = options.sampling.codes or {}
#: Linear values at which the 8-bit sRGB code steps (see :func:`~terrell.colour.transfer.srgb8_tables`).
_SRGB8_TABLES = srgb8_tables()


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

    beta: float | ArrayLike | Velocity = 0.0
    heading_deg: tuple[float, float] | None = None
    look_deg: tuple[float, float, float] = DEFAULT_LOOK_DEG
    fov_deg: float = DEFAULT_FOV_DEG
    projection: Projection = options.projection.default
    fisheye_model: FisheyeModel = options.fisheye_model.default
    effects: Effects = options.effects.default
    spectrum: Spectrum = options.spectrum.default
    band_nm: tuple[float, float] = DEFAULT_BAND_NM
    sampling: Sampling = options.sampling.default
    supersample: int = DEFAULT_SUPERSAMPLE
    max_aniso: int = DEFAULT_MAX_ANISO
    rapidity: float | None = None
    frustum_deg: tuple[float, float, float, float] | None = None
    velocity: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    motion: Velocity = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # The order of the checks is render()'s parameters': the first bad field is the one reported.
        object.__setattr__(self, "motion", _motion(self.beta, self.rapidity, self.heading_deg, self.look_deg))
        object.__setattr__(self, "velocity", self.motion.vector)
        object.__setattr__(self, "look_deg", check_angles("look_deg", self.look_deg, 3))
        options.projection.check(self.projection)
        options.fisheye_model.check(self.fisheye_model)
        # With a frustum the fov is not used (any finite value, as for equirect); the frustum is
        # checked after it, in the order of render()'s parameters.
        fov_deg = (
            check_fov(self.projection, self.fov_deg)
            if self.frustum_deg is None
            else check_finite("fov_deg", self.fov_deg)
        )
        object.__setattr__(self, "fov_deg", fov_deg)
        object.__setattr__(self, "frustum_deg", check_frustum(self.projection, self.frustum_deg))
        options.effects.check(self.effects)
        options.spectrum.check(self.spectrum)
        object.__setattr__(self, "band_nm", check_band(self.band_nm))
        options.sampling.check(self.sampling)
        object.__setattr__(self, "supersample", options.check_int("supersample", self.supersample, *SUPERSAMPLE_RANGE))
        object.__setattr__(self, "max_aniso", options.check_int("max_aniso", self.max_aniso, *MAX_ANISO_RANGE))


def render(
    panorama: Panorama | SpectralPanorama | TemperaturePanorama | NDArray | str | os.PathLike[str] | None,
    *,
    beta: float | ArrayLike | Velocity = 0.0,
    heading_deg: tuple[float, float] | None = None,
    look_deg: tuple[float, float, float] = DEFAULT_LOOK_DEG,
    fov_deg: float = DEFAULT_FOV_DEG,
    frustum_deg: tuple[float, float, float, float] | None = None,
    size: tuple[int, int] = DEFAULT_SIZE,
    projection: Projection = options.projection.default,
    fisheye_model: FisheyeModel = options.fisheye_model.default,
    effects: Effects = options.effects.default,
    spectrum: Spectrum = options.spectrum.default,
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    exposure_ev: float | Literal["auto"] = DEFAULT_EXPOSURE_EV,
    auto_exposure: AutoExposure = options.auto_exposure.default,
    tonemap: Tonemap = options.tonemap.default,
    encoding: Encoding = options.encoding.default,
    sampling: Sampling = options.sampling.default,
    supersample: int = DEFAULT_SUPERSAMPLE,
    max_aniso: int = DEFAULT_MAX_ANISO,
    rapidity: float | None = None,
    stars: StarField | None = None,
    cmb: bool = False,
    sky_frame: SkyFrame = "icrs",
    sky_rotation_deg: tuple[float, float, float] | None = None,
    magnitude_limit: float | None = None,
    panorama_radiance: float = DEFAULT_PANORAMA_RADIANCE,
) -> NDArray:
    """Render the view of a camera moving with velocity ``beta`` through the panorama's world.

    Parameters
    ----------
    panorama : Panorama, SpectralPanorama, TemperaturePanorama, Rig, ndarray, (bands, wavelengths_nm) or path
        The plenoptic function in the object frame: a :class:`~terrell.Panorama`, a
        :class:`~terrell.SpectralPanorama`, a :class:`~terrell.TemperaturePanorama` (blackbodies), a
        camera rig (:class:`terrell.stitch.Rig`, stitched with its settings), an (H, 2H, 3) array
        (float = linear, uint8/uint16 = sRGB), a pair of spectral bands (H, 2H, N) and their
        wavelengths in nm (N,), or an image file / spectral EXR /
        cube-face directory / rig file (``.toml``). None (black) with ``stars`` or ``cmb``.
    beta : float, array_like of shape (3,) or Velocity
        Observer velocity in units of c: a speed (|β| < 1) along ``heading_deg``, a velocity
        3-vector in the object frame, or a :class:`terrell.physics.boost.Velocity` (direction and
        rapidity, exact at any speed); for the last two ``heading_deg`` must be None. Default: at rest.
    heading_deg : (yaw, pitch) in degrees, optional
        Direction of motion; default: the look direction.
    look_deg : (yaw, pitch, roll) in degrees
        Camera orientation (docs/design.md §1; roll sign in :mod:`terrell.projections.camera`).
    fov_deg : float
        Horizontal field of view in degrees: (0, 180) for perspective, (0, 360] for fisheye;
        ignored for equirect and with ``frustum_deg``.
    frustum_deg : (left, right, up, down) in degrees, optional
        An off-axis perspective frustum, as OpenXR's ``XrFovf`` (angleLeft, angleRight, angleUp,
        angleDown; left and down usually negative): the angles of the image's left, right, top and
        bottom edges from the camera's forward axis, positive to the right and up, each in (−90°, 90°)
        with left < right and down < up. The image point (x, y) of a W × H output sees the ray
        (tan l + (x/W)(tan r − tan l), tan u − (y/H)(tan u − tan d), 1) (docs/design.md §2); pixels
        need not be square. Only with ``projection="perspective"``; then ``fov_deg`` is not used.
    size : (width, height)
        Output size in pixels.
    projection : {"perspective", "equirect", "fisheye"}
    fisheye_model : {"equidistant", "equisolid"}
    effects : {"geometry", "searchlight", "doppler", "full"}
        Aberration only; with the D⁻⁴ searchlight; with the Doppler colour shift at the rest
        luminance; or all three (the physical result).
    spectrum : {"dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"}
        Spectral model that reconstructs a spectrum from RGB for ``doppler``/``full``
        (:mod:`terrell.colour.models`); ignored for a spectral or temperature panorama, which has its
        own spectrum.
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
    sampling : {"anisotropic", "trilinear", "bilinear", "bicubic", "lanczos"}
        Footprint filter (bilinear aliases where the view minifies the panorama). ``bicubic``
        (Catmull–Rom, 4×4 texels) and ``lanczos`` (Lanczos-3, 6×6) are ``anisotropic`` with a sharper
        filter where the view magnifies the panorama (a footprint of at most one texel, as looking
        back at high speed), and exactly ``anisotropic`` elsewhere (:mod:`terrell.sampling.kernels`).
    supersample : int
        Samples per pixel along each axis (1–16); each sample is filtered by its own footprint.
    max_aniso : int
        Most anisotropic taps per lookup (1–64).
    rapidity : float, optional
        The speed as its rapidity η = artanh β ≥ 0 (up to :data:`terrell.options.MAX_RAPIDITY`),
        along ``heading_deg``, instead of ``beta``: exact where a float β would round to 1 (η ≳ 19),
        and D ahead and behind are e^{∓η} to rounding.
    stars : StarField, optional
        Stars to add as exact point sources (:class:`terrell.StarField`, e.g. ``StarField.hipparcos()``),
        in absolute units; then ``panorama`` may be None (stars on black).
    cmb : bool
        Add the cosmic microwave background (a 2.7255 K blackbody, in absolute units).
    sky_frame : {"icrs", "galactic"}
        The celestial frame of the stars laid on the panorama's world (pole up, longitude 0 ahead,
        increasing to the left; :mod:`terrell.sky.celestial`).
    sky_rotation_deg : (yaw, pitch, roll), optional
        A further turn of the sky against the panorama (degrees).
    magnitude_limit : float, optional
        The faintest V magnitude of stars drawn, as the moving camera sees them.
    panorama_radiance : float
        With stars or the CMB: W·m⁻²·sr⁻¹·nm⁻¹ of a panorama value of 1 (:mod:`terrell.render.sky_composite`).

    Returns
    -------
    ndarray
        (height, width, 3) uint8 (sRGB) or float32 (linear, never negative with a colour shift:
        colours outside the sRGB gamut are desaturated at constant luminance).
    """
    sky = Sky(stars, cmb, sky_frame, sky_rotation_deg, magnitude_limit, panorama_radiance)
    pano = None if panorama is None and not sky.empty else load_panorama(panorama)
    view = View(
        beta=beta, heading_deg=heading_deg, look_deg=look_deg, fov_deg=fov_deg, projection=projection,
        fisheye_model=fisheye_model, effects=effects, spectrum=spectrum, band_nm=band_nm, sampling=sampling,
        supersample=supersample, max_aniso=max_aniso, rapidity=rapidity, frustum_deg=frustum_deg,
    )  # fmt: skip
    return render_view(
        pano, view, size=size, exposure_ev=exposure_ev, auto_exposure=auto_exposure, tonemap=tonemap, encoding=encoding,
        sky=None if sky.empty else sky,
    )  # fmt: skip


def render_view(
    panorama: Panorama | SpectralPanorama | TemperaturePanorama | NDArray | str | os.PathLike[str] | None,
    view: View,
    *,
    size: tuple[int, int] = DEFAULT_SIZE,
    exposure_ev: float | Literal["auto"] = DEFAULT_EXPOSURE_EV,
    auto_exposure: AutoExposure = options.auto_exposure.default,
    tonemap: Tonemap = options.tonemap.default,
    encoding: Encoding = options.encoding.default,
    sky: Sky | None = None,
) -> NDArray:
    """Render a :class:`View` of the panorama: :func:`render` with the view's fields given as one
    value (parameters and result as there), and what :func:`render`'s sky parameters make, a
    :class:`~terrell.render.sky_composite.Sky`, as ``sky`` (then ``panorama`` may be None)."""
    if not isinstance(view, View):
        raise TypeError(f"view must be a terrell.render.View, got {type(view).__name__}")
    if sky is not None:
        return _render_with_sky(panorama, view, sky, size, exposure_ev, auto_exposure, tonemap, encoding)
    bound = _BoundView(load_panorama(panorama), view)
    width, height = check_size(size)
    options.tonemap.check(tonemap)
    options.encoding.check(encoding)
    options.auto_exposure.check(auto_exposure)
    if exposure_ev == "auto":
        exposure = _measure_exposure(bound, width / height, auto_exposure)
    else:
        exposure = check_exposure(exposure_ev)
    scale = 2.0**exposure
    if encoding == "linear":
        out = np.empty((height, width, 3), dtype=np.float32)
        bound.run(out_linear=out, exposure_scale=scale)
        return out
    out8 = np.empty((height, width, 3), dtype=np.uint8)
    bound.run(out_srgb=out8, exposure_scale=scale, tonemap_code=_TONEMAP_CODES[tonemap])
    return out8


def auto_exposure_ev(
    panorama: Panorama | SpectralPanorama | TemperaturePanorama | NDArray | str | os.PathLike[str],
    view: View | None = None,
    *,
    aspect: float = 16 / 9,
    method: AutoExposure = options.auto_exposure.default,
    sky: Sky | None = None,
    **view_fields,
) -> float:
    """Exposure (EV) for a view: its log-average luminance to middle grey 0.18, or its 99th
    percentile of luminance to 1 (``method="percentile"``).

    Measures a small preview (long side 256 px) of the same view, so the cost is independent of
    the output size and the result is deterministic. The view is ``view`` (a :class:`View`) or, if
    that is None, ``View(**view_fields)``: :func:`render`'s view parameters (``beta``,
    ``heading_deg``, ``look_deg``, ``fov_deg``, ``frustum_deg``, ``projection``, ``effects``, ``spectrum`` …);
    the preview has the view's own field of view (a frustum's four angles, whatever the shape of its
    pixels). Pixels that see nothing (outside a fisheye circle) and directions no camera covered (a
    stitched rig's, :meth:`Panorama.with_coverage`) are left out. A black view gives EV 0. To keep a
    film's exposure fixed, call this once (e.g. on its first or brightest frame) and pass the result
    as ``exposure_ev`` to every frame.
    """
    check_choice("method", method, AUTO_EXPOSURES)
    if view is None:
        view = View(**view_fields)
    elif view_fields:
        raise TypeError(f"give either a view or its fields, not both (got {', '.join(sorted(view_fields))})")
    if sky is not None:
        # With a sky (terrell.render.sky_composite.Sky): the composite, in absolute units (panorama may be None).
        return _SkyComposite(panorama, view, sky).exposure(aspect, method)
    return _measure_exposure(_BoundView(load_panorama(panorama), view), aspect, method)


def _preview_size(aspect: float) -> tuple[int, int]:
    """The exposure preview's size (long side AUTO_EXPOSURE_PREVIEW) for an aspect ratio."""
    if aspect >= 1.0:
        return AUTO_EXPOSURE_PREVIEW, max(1, round(AUTO_EXPOSURE_PREVIEW / aspect))
    return max(1, round(AUTO_EXPOSURE_PREVIEW * aspect)), AUTO_EXPOSURE_PREVIEW


def _measure_exposure(view: _BoundView, aspect: float, method: str) -> float:
    """:func:`auto_exposure_ev` of a view already bound to its panorama."""
    w, h = _preview_size(aspect)
    preview = np.empty((h, w, 3), dtype=np.float32)
    view.run(out_linear=preview, exposure_scale=1.0, supersample=1)
    luminance = preview.astype(np.float64) @ np.array(REC709_LUMA)
    _, valid = view.valid_mask(w, h)
    coverage = getattr(view.pano, "coverage", None)
    if coverage is not None:
        # What no camera saw is black, not dark: only the covered part of the view is measured (its
        # coverage seen through the same view, aberration included).
        seen = np.empty((h, w, 3), dtype=np.float32)
        covered = _BoundView(coverage, dataclasses.replace(view.view, effects="geometry"))
        covered.run(out_linear=seen, exposure_scale=1.0, supersample=1)
        valid = valid & (seen[:, :, 0] >= _COVERED)
    return _exposure_of(luminance[valid], method)


def _exposure_of(values: NDArray[np.float64], method: str) -> float:
    """The EV that exposes these luminances (of a preview's seen pixels) by ``method``."""
    if values.size == 0 or not np.any(values > 0.0):
        return 0.0
    if method == "percentile":
        high = float(np.percentile(values, AUTO_EXPOSURE_PERCENTILE))
        # A view that is more than 99 % black (stars on black): expose for its brightest pixel.
        return math.log2(1.0 / (high if high > 0.0 else float(values.max())))
    log_average = math.exp(float(np.mean(np.log(LOG_AVERAGE_DELTA + values))))
    return math.log2(AUTO_EXPOSURE_KEY / log_average)


def _render_with_sky(panorama, view: View, sky: Sky, size, exposure_ev, auto_exposure, tonemap, encoding) -> NDArray:
    """A view of the panorama (if any) with the sky added, in linear light and absolute units, then
    exposed and encoded once."""
    width, height = check_size(size)
    options.tonemap.check(tonemap)
    options.encoding.check(encoding)
    options.auto_exposure.check(auto_exposure)
    composite = _SkyComposite(panorama, view, sky)
    exposure = (
        composite.exposure(width / height, auto_exposure) if exposure_ev == "auto" else check_exposure(exposure_ev)
    )
    linear = composite.render(width, height, 2.0**exposure, None)
    if encoding == "linear":
        return linear
    out8 = np.empty((height, width, 3), dtype=np.uint8)
    run_tiles(encode_kernel, height, linear, 1.0, _TONEMAP_CODES[tonemap], False, *_SRGB8_TABLES, out8)
    return out8


class _SkyComposite:
    """A view's layers in absolute units: the CMB, the panorama (times its declared radiance) and the
    stars, added in linear light."""

    def __init__(self, panorama, view: View, sky: Sky) -> None:
        self.view, self.sky = view, sky
        self.layers = [(_BoundView(cmb_panorama(), view), 1.0)] if sky.cmb else []
        if panorama is not None:
            self.layers.append((_BoundView(load_panorama(panorama), view), sky.panorama_radiance))
        self.directions = sky.star_directions() if sky.stars is not None else None
        motion = view.motion
        self.motion = motion.kernel_motion
        self.gamma = motion.gamma
        self.rotation = orientation_matrix(*(math.radians(a) for a in view.look_deg))
        self.code = projection_code(view.projection, view.fisheye_model)
        self.camera = _CameraOf(view)
        self.limit = math.inf if sky.magnitude_limit is None else float(sky.magnitude_limit)

    def render(self, width: int, height: int, scale: float, supersample: int | None) -> NDArray[np.float32]:
        """The composite (H, W, 3) float32, times ``scale`` (2^EV)."""
        out = np.zeros((height, width, 3), dtype=np.float32)
        layer = np.empty_like(out)
        for bound, radiance in self.layers:
            bound.run(out_linear=layer, exposure_scale=scale * radiance, supersample=supersample)
            out += layer
        stars = self.sky.stars
        if self.directions is not None and stars is not None:
            splat_stars(
                self.directions, stars.temperature_k, stars.solid_angle_sr, self.limit, self.motion, self.gamma,
                self.rotation, self.code, self.camera.intrinsics(width, height), scale, out, self.view.effects,
            )  # fmt: skip
        return out

    def exposure(self, aspect: float, method: str) -> float:
        """:func:`auto_exposure_ev` of the composite, on the same small preview. Measured in units of
        the panorama's radiance (absolute radiances are ~1e-8, which the log-average's δ would swamp),
        then turned back into absolute units."""
        w, h = _preview_size(aspect)
        reference = self.sky.panorama_radiance
        luminance = self.render(w, h, 1.0 / reference, 1).astype(np.float64) @ np.array(REC709_LUMA)
        _, valid = self.camera.rays(w, h)
        return _exposure_of(luminance[valid], method) - math.log2(reference)


def _motion(beta, rapidity, heading_deg, look_deg) -> Velocity:
    """The view's motion as a :class:`Velocity` from ``beta`` (speed, 3-vector or Velocity) or
    ``rapidity`` along the heading (default: the look direction)."""
    if rapidity is not None:
        if not (isinstance(beta, (int, float)) and not isinstance(beta, bool) and beta == 0.0):
            raise ValueError(f"give either beta or rapidity, not both (got beta={beta!r}, rapidity={rapidity!r})")
        eta = check_rapidity("rapidity", rapidity)
        return Velocity.from_rapidity(eta, _heading_vector(heading_deg, look_deg))
    if isinstance(beta, Velocity):
        if heading_deg is not None:
            raise ValueError("give either a Velocity (which has its direction) or heading_deg, not both")
        return beta
    arr = np.asarray(beta, dtype=np.float64) if not isinstance(beta, str) else None
    if arr is not None and arr.ndim == 0:
        # A speed along the heading: its rapidity straight from β, the direction flipped if β < 0.
        speed = check_speed("beta", float(arr))
        direction = _heading_vector(heading_deg, look_deg) * (1.0 if speed >= 0.0 else -1.0)
        return Velocity.from_rapidity(math.atanh(abs(speed)), direction)
    return Velocity.from_beta(observer_velocity(beta, heading_deg=heading_deg, look_deg=look_deg))


def _heading_vector(heading_deg, look_deg) -> NDArray[np.float64]:
    """Unit direction of ``heading_deg`` = (yaw, pitch), or of the look direction if it is None."""
    if heading_deg is None:
        yaw_deg, pitch_deg = check_angles("look_deg", look_deg, 3)[:2]
    else:
        yaw_deg, pitch_deg = check_angles("heading_deg", heading_deg, 2)
    return forward_vector(math.radians(yaw_deg), math.radians(pitch_deg))


def observer_velocity(
    beta: float | ArrayLike,
    *,
    heading_deg: tuple[float, float] | None = None,
    look_deg: tuple[float, float, float] = DEFAULT_LOOK_DEG,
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
    velocity = check_speed("beta", float(arr)) * _heading_vector(heading_deg, look_deg)
    # The heading's unit vector is exact only to an ulp, so within an ulp of |β| = 1 the squares of
    # the components can sum to 1 (no γ). Shorten by ulps until |β| < 1: far less than γ's own
    # rounding at such a speed, and a few steps at most.
    while float(velocity @ velocity) >= 1.0:
        velocity = velocity * (1.0 - _EPS)
    return velocity


class _CameraOf:
    """A view's projection in radians (its fov or frustum), whose intrinsics depend on the output size."""

    def __init__(self, view: View) -> None:
        self.projection, self.fisheye_model = view.projection, view.fisheye_model
        # Equirect ignores the fov (any finite value is accepted for it); 1 rad keeps focal_length quiet.
        self.fov = math.radians(view.fov_deg) if view.projection != "equirect" else 1.0
        self.frustum: tuple[float, float, float, float] | None = None
        if view.frustum_deg is not None:
            left, right, up, down = (math.radians(a) for a in view.frustum_deg)
            self.frustum = (left, right, up, down)

    def intrinsics(self, width: int, height: int) -> Intrinsics:
        """(f_x, f_y, p_x, p_y) of a ``width`` × ``height`` output (terrell.projections.camera)."""
        return camera_intrinsics(self.projection, width, height, self.fov, self.fisheye_model, self.frustum)

    def rays(self, width: int, height: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """:func:`~terrell.projections.camera.camera_rays` of a ``width`` × ``height`` output."""
        return camera_rays(self.projection, width, height, self.fov, self.fisheye_model, self.frustum)


@dataclass(frozen=True)
class _Pass:
    """One run of the compiled loop over a view's output: the panorama and colour stage it reads, and
    where and how it writes (settings made once per render, Python side)."""

    #: The panorama the pass reads (one group of a spectral panorama's bands) and its colour stage.
    pano: Panorama
    shift: ColourShift
    #: The camera's intrinsics (f_x, f_y, p_x, p_y) for the output's size.
    camera: Intrinsics
    #: The output: linear float32 (H, W, 3), or, with ``out_srgb``, uint8 sRGB (tone-mapped).
    out_linear: NDArray[np.float32] | None
    out_srgb: NDArray[np.uint8] | None
    #: 2^EV, and the tone mapper's code (terrell.options.tonemap; read only when encoding).
    exposure_scale: float
    tonemap_code: int
    #: Add to ``out_linear`` rather than store (a spectral panorama's groups); gamut-map each sample.
    accumulate: bool
    gamut: bool
    #: Samples per pixel along each axis.
    supersample: int
    #: Rescale each shifted sample to its luminance at rest (effects="doppler").
    keep_luminance: bool


class _BoundView:
    """A view bound to its panorama, ready to run: the compiled loop's arguments that depend on the
    view and the panorama alone, made once (:meth:`run` adds the output's)."""

    def __init__(self, pano: Panorama | SpectralPanorama | TemperaturePanorama, view: View):
        self.view = view
        look_deg, projection, fisheye_model = view.look_deg, view.projection, view.fisheye_model
        effects, spectrum, band_nm, sampling = view.effects, view.spectrum, view.band_nm, view.sampling
        yaw, pitch, roll = (math.radians(a) for a in look_deg)
        self.pano = pano
        # The motion as the loop reads it: unit direction, β and 1 − β, exact from the rapidity.
        motion = view.motion
        self.motion = motion.kernel_motion
        self.gamma = motion.gamma
        self.rot = orientation_matrix(yaw, pitch, roll)
        self.projection = projection
        self.fisheye_model = fisheye_model
        self.code = projection_code(projection, fisheye_model)
        self.camera = _CameraOf(view)
        self.power = RADIANCE_POWER[effects]
        self.keep_luminance = effects == "doppler"
        self.sampling_code = _SAMPLING_CODES[sampling]
        self.supersample = view.supersample
        self.max_aniso = view.max_aniso
        shifts = effects in SHIFTS_COLOUR
        low, high = motion.doppler_range if shifts else (1.0, 1.0)
        self.spectral = isinstance(pano, SpectralPanorama)
        self.passes: list[tuple[Panorama, ColourShift]]
        self.rest_passes: list[tuple[Panorama, ColourShift]] = []
        self.apex = (0.0, 0.0)  # no refinement near the apex (terrell.render.apex)
        if isinstance(pano, TemperaturePanorama):
            # Blackbodies: the colour of T/D from the Planck table, at any D (no range to cover). Every
            # sample's colour is computed, so it is gamut-mapped, and the stage keeps the rest
            # luminance itself (the loop's would be the temperature's).
            self.passes = [
                (pano.panorama, ColourShift.planck(pano.log_scale, shift=shifts, keep_luminance=self.keep_luminance))
            ]
            self.keep_luminance = False
            self.gamut = True
            # Exact at any D, so at high rapidity its light gathers around the apex into a spot smaller
            # than a pixel: the tiles there are sampled finely enough for their pixels' mean.
            self.apex = apex_sampling(pano.temperature_range_k[1], motion, self.power, shifts)
        elif isinstance(pano, SpectralPanorama):
            # One pass per group of three bands, each with its block of the band → colour matrix.
            self.passes = list(zip(pano.groups, _band_shifts(pano.wavelengths_nm, low, high), strict=True))
            if self.keep_luminance:
                # A group's three bands are not a colour: the rest luminance that effects="doppler"
                # keeps is the summed colour's at D = 1, so it is rendered too and applied per pixel.
                self.rest_passes = list(zip(pano.groups, _band_shifts(pano.wavelengths_nm, 1.0, 1.0), strict=True))
            self.gamut = False  # mapped once the groups are summed
        else:
            shift = ColourShift(spectrum if shifts else None, band_nm, low, high)
            self.passes = [(pano, shift)]
            self.gamut = shifts

    def valid_mask(self, width: int, height: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """The camera's rays and which pixels see anything, for a ``width`` × ``height`` output."""
        return self.camera.rays(width, height)

    def run(
        self,
        out_linear: NDArray[np.float32] | None = None,
        out_srgb: NDArray[np.uint8] | None = None,
        *,
        exposure_scale: float,
        tonemap_code: int = TONEMAP_CLIP,
        supersample: int | None = None,
    ) -> None:
        """Render the view into ``out_linear`` (float32, linear, times ``exposure_scale``) or, if given,
        ``out_srgb`` (uint8 sRGB, tone-mapped by ``tonemap_code``); ``supersample`` in place of the
        view's."""
        encode = out_srgb is not None
        target = out_srgb if out_srgb is not None else out_linear
        if target is None:
            raise ValueError("run needs an output: out_linear or out_srgb, got neither")
        height, width = target.shape[:2]
        # The loop's camera: (f_x, f_y, p_x, p_y) for this output size.
        camera = self.camera.intrinsics(width, height)
        samples = supersample or self.supersample
        if self.spectral:
            # Spectral bands: add every group's linear contribution, gamut-map the sum, then encode.
            linear = np.empty(target.shape, dtype=np.float32) if encode or out_linear is None else out_linear
            linear[...] = 0.0

            def group(pano: Panorama, shift: ColourShift, into: NDArray[np.float32]) -> _Pass:
                return _Pass(
                    pano, shift, camera, out_linear=into, out_srgb=None, exposure_scale=exposure_scale,
                    tonemap_code=TONEMAP_CLIP, accumulate=True, gamut=False, supersample=samples, keep_luminance=False,
                )  # fmt: skip

            for pano, shift in self.passes:
                self._call(group(pano, shift, linear))
            if self.rest_passes:
                rest = np.zeros_like(linear)
                for pano, shift in self.rest_passes:
                    self._call(group(pano, shift, rest))
                _keep_luminance(linear, rest)
            run_tiles(gamut_map_kernel, linear.shape[0], linear)
            if out_srgb is not None:
                # The sum is exposed already (scale 1) and mapped into the gamut (no second map).
                run_tiles(encode_kernel, linear.shape[0], linear, 1.0, tonemap_code, False, *_SRGB8_TABLES, out_srgb)
            return
        pano, shift = self.passes[0]
        self._call(
            _Pass(
                pano, shift, camera, out_linear=out_linear, out_srgb=out_srgb,
                exposure_scale=exposure_scale, tonemap_code=tonemap_code, accumulate=False, gamut=self.gamut,
                supersample=samples, keep_luminance=self.keep_luminance,
            )
        )  # fmt: skip

    def _call(self, settings: _Pass) -> None:
        """Run one pass: the loop of its colour stage (and filters), over the whole output; a paged
        panorama's in groups of tiles whose pages fit the page budget."""
        kernel = _KERNELS.get(settings.shift.code, render_colour_kernel)
        if self.sampling_code in _MAGNIFYING_CODES:
            kernel = MAGNIFYING_KERNELS[kernel]
        # On an empty compile cache: compile the colour loop beside the first image's, or wait for it.
        before_first_call(kernel)
        pyramid = settings.pano.pyramid
        if not isinstance(pyramid, PagedPyramid):
            self._run(kernel, pyramid.texture, settings)
            return
        # A paged panorama (terrell.sampling.paged): which pages the view reads depends on its geometry
        # alone, so the geometry loop over a texture with no page resident marks them (its image is
        # thrown away), a row of tiles at a time; rows are gathered while their pages fit the page
        # budget, and each such group is paged in and rendered (one group, the whole view, unless it
        # reads more than the budget, as a 360° view of a gigapixel panorama does near the poles).
        if settings.accumulate:
            raise ValueError(
                "a paged panorama's passes cannot accumulate (only spectral panoramas' do, and they are not paged)"
            )
        with pyramid.lock:
            marking = _KERNELS[options.COLOUR_CODES["none"]]
            marking = MAGNIFYING_KERNELS[marking] if self.sampling_code in _MAGNIFYING_CODES else marking
            target = _target(settings)
            row, tiles = tile_count(target.shape[1], 1), tile_count(target.shape[1], target.shape[0])
            # The marking pass: geometry alone (no colour stage, gamut map or luminance), unexposed.
            geometry = dataclasses.replace(
                settings, shift=ColourShift(None), exposure_scale=1.0, gamut=False, keep_luminance=False
            )

            def mark(first: int, stop: int) -> set[int]:
                # Into the output itself (its pixels are rendered again after): no image-sized scratch.
                pyramid.clear_misses()
                self._run(marking, pyramid.marking_texture, geometry, tiles=(first, stop))
                return set(np.flatnonzero(pyramid.misses).tolist())

            # The whole view at once; a row of tiles at a time only where it reads more than the budget.
            pages = mark(0, tiles)
            if pyramid.pages_bytes(pages) <= pyramid.budget_bytes:
                self._render_paged(kernel, pyramid, pages, settings, (0, tiles))
                return
            group: set[int] = set()
            first = 0
            for band in range(0, tiles, row):
                pages = mark(band, min(tiles, band + row))
                if group and pyramid.pages_bytes(group | pages) > pyramid.budget_bytes:
                    self._render_paged(kernel, pyramid, group, settings, (first, band))
                    group, first = set(), band
                group |= pages
            self._render_paged(kernel, pyramid, group, settings, (first, tiles))

    def _render_paged(
        self, kernel, pyramid: PagedPyramid, pages: set[int], settings: _Pass, tiles: tuple[int, int]
    ) -> None:
        """Page in ``pages`` and render the tiles ``tiles`` of a paged panorama's view; a page the render
        still misses (none: its samples fall where the marking pass's fell) is paged in, and the tiles
        rendered again."""
        wanted = np.array(sorted(pages), dtype=np.int64)
        for _ in range(_PAGING_PASSES):
            try:
                pyramid.page_in(wanted)
            except PageBudgetError as error:
                raise InputError(
                    f"{error} ({PAGE_BUDGET_VARIABLE}; a smaller output or field of view reads fewer)"
                ) from None
            pyramid.clear_misses()
            self._run(kernel, pyramid.texture, settings, tiles=tiles)
            if not pyramid.missed:
                return
            wanted = np.union1d(wanted, np.flatnonzero(pyramid.misses))
        raise RuntimeError("a paged render still missed pages after paging them in")

    def _run(self, kernel, texture, settings: _Pass, tiles: tuple[int, int] | None = None) -> None:
        """One run of a compiled loop over the output's tiles ``tiles`` (first, stop; default: all),
        reading ``texture``, in the loop's order of arguments (terrell.render.loop._render_tiles)."""
        target = _target(settings)
        first, stop = tiles if tiles is not None else (0, tile_count(target.shape[1], target.shape[0]))
        encode = settings.out_srgb is not None
        run_tiles(
            kernel,
            stop,
            texture,
            self.code,
            settings.camera,
            self.rot,
            self.motion,
            self.gamma,
            self.power,
            *settings.shift.arguments(),
            settings.keep_luminance,
            settings.gamut,
            float(settings.exposure_scale),
            self.sampling_code,
            self.max_aniso,
            settings.supersample,
            *self.apex,
            settings.tonemap_code,
            encode,
            settings.accumulate,
            *_SRGB8_TABLES,
            settings.out_linear if settings.out_linear is not None else _EMPTY_LINEAR,
            settings.out_srgb if settings.out_srgb is not None else _EMPTY_SRGB,
            scratch=scratch_shape(settings.supersample, refines_apex=self.apex[0] > 0.0),
            start=first,
        )


def _target(settings: _Pass) -> NDArray:
    """The array a pass writes: its sRGB output if it encodes, else its linear one."""
    target = settings.out_srgb if settings.out_srgb is not None else settings.out_linear
    if target is None:
        raise ValueError("a pass needs an output: out_linear or out_srgb, got neither")
    return target


def _keep_luminance(shifted: NDArray[np.float32], rest: NDArray[np.float32]) -> None:
    """Scale each pixel of ``shifted`` (in place) to the Rec.709 luminance of ``rest`` (black where the
    shifted colour has none), as the compiled loop does per sample for RGB panoramas."""
    # Luminances and their ratio in float64 (a float32 ratio would cost the result a few more ulps).
    seen = sum(w * shifted[..., c].astype(np.float64) for c, w in enumerate(REC709_LUMA))
    wanted = sum(w * rest[..., c].astype(np.float64) for c, w in enumerate(REC709_LUMA))
    ratio = np.divide(wanted, seen, out=np.zeros_like(seen), where=seen > 0.0)
    shifted *= ratio[..., np.newaxis]


#: Runs of the loop over a group of a paged view's tiles: the first reads every page the marking pass
#: found; a second would only follow a page the first still missed.
_PAGING_PASSES = 2

#: Sampling codes of the magnification filters: their views run the loops that hold them.
_MAGNIFYING_CODES = tuple((options.sampling.codes or {})[name] for name in ("bicubic", "lanczos"))
#: The loop compiled for each colour stage: none, the Planck table, and every spectral model.
_KERNELS = {options.COLOUR_CODES["none"]: render_kernel, options.COLOUR_CODES["planck"]: render_planck_kernel}

_EMPTY_LINEAR = np.empty((0, 0, 3), dtype=np.float32)
_EMPTY_SRGB = np.empty((0, 0, 3), dtype=np.uint8)


def _band_shifts(wavelengths_nm, doppler_min, doppler_max) -> list[ColourShift]:
    """Per group of three bands, the colour stage with its 3×3 blocks of M(D) over the view's D range,
    interpolated by cubics over ln D (a band spectrum can be as steep as Wien's tail)."""
    first, last = log_grid(doppler_min, doppler_max, MATRIX_LOG_STEP)
    if doppler_min == doppler_max == 1.0:
        first, last = 0, 1  # no shift: M(1) at both nodes
        doppler = np.ones(2)
    else:
        # One more node each side: the cubic of the end cells reads its neighbours.
        first, last = first - 1, last + 1
        doppler = np.exp(np.arange(first, last + 1) * MATRIX_LOG_STEP)
    matrices = band_matrix_exact(wavelengths_nm, doppler)
    shifts = []
    for start in range(0, matrices.shape[2], 3):
        block = np.zeros((doppler.size, 3, 3))
        block[:, :, : min(3, matrices.shape[2] - start)] = matrices[:, :, start : start + 3]
        shifts.append(ColourShift(None, matrices=block, log_start=first * MATRIX_LOG_STEP, cubic=True))
    return shifts


def encode_srgb(
    linear: NDArray, *, exposure_ev: float = DEFAULT_EXPOSURE_EV, tonemap: Tonemap = options.tonemap.default
) -> NDArray[np.uint8]:
    """Exposure, tone map and 8-bit sRGB encoding of a linear (H, W, 3) image."""
    options.tonemap.check(tonemap)
    arr = np.ascontiguousarray(linear, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise ValueError(f"expected a linear (H, W, 3) image, got shape {arr.shape}")
    out = np.empty(arr.shape, dtype=np.uint8)
    run_tiles(
        encode_kernel,
        arr.shape[0],
        arr,
        2.0 ** check_exposure(exposure_ev),
        _TONEMAP_CODES[tonemap],
        False,
        *_SRGB8_TABLES,
        out,
    )
    return out

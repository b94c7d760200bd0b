"""Every option of a render, once: the choices, their codes in the compiled loops, the defaults, the
ranges and the checks (docs/design.md §8).

The renderer (:class:`terrell.View`, :func:`terrell.render`), the command line, the scene-file reader
and the web viewer all take their options from here; the viewer's JavaScript receives
:func:`viewer_options` from its server (``/static/options.js``), so nothing is copied by hand. A check
raises ``ValueError`` naming the parameter and what was expected, ending in ``, got <value>``; the
command line and the scene reader put the same facts into their own one-line messages.

This module sits on floor 1, just above :mod:`terrell.constants`, the only part of terrell it
imports, so that physics, colour and projections may use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Generic, Literal, TypeVar, get_args

from terrell.constants import CMF_RANGE_NM, REC709_LUMA

__all__ = [
    "Choice",
    "Effects",
    "Spectrum",
    "Tonemap",
    "Projection",
    "FisheyeModel",
    "Sampling",
    "AutoExposure",
    "Encoding",
    "EFFECTS",
    "SKY_FRAMES",
    "SkyFrame",
    "DEFAULT_PANORAMA_RADIANCE",
    "SPECTRA",
    "TONEMAPS",
    "PROJECTIONS",
    "FISHEYE_MODELS",
    "SAMPLINGS",
    "AUTO_EXPOSURES",
    "ENCODINGS",
    "effects",
    "spectrum",
    "tonemap",
    "projection",
    "fisheye_model",
    "sampling",
    "viewer_sampling",
    "auto_exposure",
    "encoding",
    "TONEMAP_CLIP",
    "TONEMAP_REINHARD",
    "TONEMAP_ACES",
    "SAMPLING_BILINEAR",
    "SAMPLING_TRILINEAR",
    "SAMPLING_ANISOTROPIC",
    "SAMPLING_BICUBIC",
    "SAMPLING_LANCZOS",
    "RADIANCE_POWER",
    "SHIFTS_COLOUR",
    "COLOUR_CODES",
    "PROJECTION_CODES",
    "DEFAULT_BETA",
    "DEFAULT_FOV_DEG",
    "DEFAULT_LOOK_DEG",
    "DEFAULT_SIZE",
    "DEFAULT_BAND_NM",
    "DEFAULT_EXPOSURE_EV",
    "DEFAULT_SUPERSAMPLE",
    "DEFAULT_MAX_ANISO",
    "SUPERSAMPLE_RANGE",
    "MAX_ANISO_RANGE",
    "MAX_OUTPUT_SIDE",
    "MAX_EXPOSURE_EV",
    "MAX_FOV_DEG",
    "MAX_FRUSTUM_ANGLE_DEG",
    "VIEWER_MAX_BETA",
    "MAX_RAPIDITY",
    "check_rapidity",
    "AUTO_EXPOSURE_KEY",
    "AUTO_EXPOSURE_PERCENTILE",
    "AUTO_EXPOSURE_PREVIEW",
    "LOG_AVERAGE_DELTA",
    "check_choice",
    "check_int",
    "check_finite",
    "check_speed",
    "check_angles",
    "check_size",
    "check_exposure",
    "check_band",
    "check_fov",
    "check_frustum",
    "viewer_options",
]


#: The values of a :class:`Choice` (its ``Literal`` type, e.g. :data:`Tonemap`), so that its default
#: has that type.
_Value = TypeVar("_Value", bound=str)


@dataclass(frozen=True)
class Choice(Generic[_Value]):
    """An option with a fixed list of values: its parameter name, the values, the default and a short
    description of each value (for ``--help`` and the viewer's menus). ``codes`` are the integers the
    compiled loops (and the shader) read for each value, where they read one."""

    name: str
    choices: tuple[str, ...]
    default: _Value
    descriptions: dict[str, str]
    codes: dict[str, int] | None = None

    def check(self, value: Any) -> str:
        """``value`` if it is one of :attr:`choices`; else ``ValueError`` naming the option."""
        return check_choice(self.name, value, self.choices)

    def describe(self) -> str:
        """``name = description; …`` of every value, in order (for ``--help``)."""
        return "; ".join(f"{c} = {self.descriptions[c]}" for c in self.choices)


# --- choices ------------------------------------------------------------------------------------

Effects = Literal["geometry", "searchlight", "doppler", "full"]
Spectrum = Literal["dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"]
Tonemap = Literal["clip", "reinhard", "aces"]
Projection = Literal["perspective", "equirect", "fisheye"]
FisheyeModel = Literal["equidistant", "equisolid"]
Sampling = Literal["anisotropic", "trilinear", "bilinear", "bicubic", "lanczos"]
AutoExposure = Literal["log-average", "percentile"]
Encoding = Literal["srgb", "linear"]
#: Celestial frames a sky of stars is given in (terrell.sky.celestial).
SkyFrame = Literal["icrs", "galactic"]

EFFECTS: tuple[str, ...] = get_args(Effects)
SPECTRA: tuple[str, ...] = get_args(Spectrum)
TONEMAPS: tuple[str, ...] = get_args(Tonemap)
PROJECTIONS: tuple[str, ...] = get_args(Projection)
FISHEYE_MODELS: tuple[str, ...] = get_args(FisheyeModel)
SAMPLINGS: tuple[str, ...] = get_args(Sampling)
AUTO_EXPOSURES: tuple[str, ...] = get_args(AutoExposure)
ENCODINGS: tuple[str, ...] = get_args(Encoding)
SKY_FRAMES: tuple[SkyFrame, ...] = get_args(SkyFrame)

#: W·m⁻²·sr⁻¹·nm⁻¹ of a panorama value of 1 when stars or the CMB are added (terrell.render.sky_composite): a
#: night-sky photograph's, the Milky Way's band (~20.5 V mag/arcsec², ~1e-8) at pixel values ~0.4.
DEFAULT_PANORAMA_RADIANCE = 2.5e-8

#: The tone mappers' codes in the compiled loops and the shader (:data:`tonemap`'s ``codes``), by name:
#: numba reads such module-level ints as compile-time constants.
TONEMAP_CLIP, TONEMAP_REINHARD, TONEMAP_ACES = 0, 1, 2
#: The filters' codes (:data:`sampling`'s ``codes``; the viewer's GPU filter, :data:`viewer_sampling`,
#: comes after them). Bicubic and lanczos are anisotropic with a sharper kernel where magnified, so
#: the loops test them as codes above anisotropic's.
SAMPLING_BILINEAR, SAMPLING_TRILINEAR, SAMPLING_ANISOTROPIC, SAMPLING_BICUBIC, SAMPLING_LANCZOS = 0, 1, 2, 3, 4

effects: Choice[Effects] = Choice(
    "effects",
    EFFECTS,
    "geometry",
    {
        "geometry": "aberration",
        "searchlight": "aberration and D⁻⁴ brightness",
        "doppler": "aberration and colour shift (rest luminance)",
        "full": "all three",
    },
)
spectrum: Choice[Spectrum] = Choice(
    "spectrum",
    SPECTRA,
    "dominant-wavelength",
    {
        "dominant-wavelength": "spike at the dominant wavelength plus a flat band",
        "primaries": "three narrow bands at the sRGB primaries",
        "gaussian": "three Gaussian bands",
        "fourier": "smoothest spectrum by its Fourier coefficients",
        "sigmoid": "smooth bounded sigmoid spectrum",
    },
)
tonemap: Choice[Tonemap] = Choice(
    "tonemap",
    TONEMAPS,
    "clip",
    {"clip": "clip at white", "reinhard": "Reinhard L/(1 + L) on luminance", "aces": "ACES filmic curve"},
    codes={"clip": TONEMAP_CLIP, "reinhard": TONEMAP_REINHARD, "aces": TONEMAP_ACES},
)
projection: Choice[Projection] = Choice(
    "projection",
    PROJECTIONS,
    "perspective",
    {"perspective": "pinhole camera", "equirect": "the whole sphere, 2:1", "fisheye": "fisheye lens, up to 360°"},
)
fisheye_model: Choice[FisheyeModel] = Choice(
    "fisheye_model",
    FISHEYE_MODELS,
    "equidistant",
    {"equidistant": "radius ∝ angle", "equisolid": "radius ∝ sin(angle/2)"},
)
sampling: Choice[Sampling] = Choice(
    "sampling",
    SAMPLINGS,
    "anisotropic",
    {
        "anisotropic": "footprint-filtered along the aberration's stretch",
        "trilinear": "mip-mapped, isotropic",
        "bilinear": "no prefilter (aliases when minified)",
        "bicubic": "Catmull–Rom (4×4 taps) where magnified, anisotropic where minified",
        "lanczos": "Lanczos-3 (6×6 taps) where magnified, anisotropic where minified",
    },
    # bicubic and lanczos filter a footprint whose longer axis is at most one texel with their kernel
    # at level 0, any larger one exactly as anisotropic does (terrell.sampling.kernels).
    codes={
        "bilinear": SAMPLING_BILINEAR,
        "trilinear": SAMPLING_TRILINEAR,
        "anisotropic": SAMPLING_ANISOTROPIC,
        "bicubic": SAMPLING_BICUBIC,
        "lanczos": SAMPLING_LANCZOS,
    },
)
#: The viewer's filters: terrell's own, plus the GPU's built-in anisotropic filter (``textureGrad``).
viewer_sampling: Choice[str] = Choice(
    "sampling",
    (*SAMPLINGS, "gpu"),
    sampling.default,
    {**sampling.descriptions, "gpu": "the GPU's own anisotropic filter"},
    codes={**(sampling.codes or {}), "gpu": len(SAMPLINGS)},
)
auto_exposure: Choice[AutoExposure] = Choice(
    "auto_exposure",
    AUTO_EXPOSURES,
    "log-average",
    {"log-average": "log-average luminance to middle grey", "percentile": "99th percentile of luminance to white"},
)
encoding: Choice[Encoding] = Choice(
    "encoding", ENCODINGS, "srgb", {"srgb": "8-bit sRGB, tone-mapped", "linear": "linear radiance, float"}
)

#: Radiance exponent of each effect: L' = D^power · L (docs/design.md §3, wavelength-integrated).
RADIANCE_POWER = {"geometry": 0, "searchlight": -4, "doppler": 0, "full": -4}
#: Effects that shift colour through a spectral model.
SHIFTS_COLOUR = ("doppler", "full")

#: Stages of the compiled colour loop (terrell.colour.kernels): what a spectral model becomes there.
COLOUR_CODES = {"none": 0, "dominant-wavelength": 1, "matrix": 2, "chroma-table": 3, "planck": 4, "matrix-cubic": 5}
#: Codes of the projections inside compiled loops (a fisheye's code says its lens model).
PROJECTION_CODES = {"perspective": 0, "equirect": 1, "fisheye-equidistant": 2, "fisheye-equisolid": 3}

# --- defaults and ranges ------------------------------------------------------------------------

#: Speed of a render when none is given (units of c): the command line's ``--beta``.
DEFAULT_BETA = 0.9
#: Horizontal field of view (degrees).
DEFAULT_FOV_DEG = 90.0
#: Camera orientation (yaw, pitch, roll) in degrees.
DEFAULT_LOOK_DEG = (0.0, 0.0, 0.0)
#: Output size (width, height) in pixels.
DEFAULT_SIZE = (1920, 1080)
#: Flat band of the dominant-wavelength model (nm): it covers the visible window [360, 830] nm seen
#: through every Doppler factor the colour tables reach, D from 1/1024 to 1024 (rest wavelengths
#: [360/D, 830/D]), so that grey stays exactly grey at every speed (a narrower band tints it where the
#: window leaves the band: (36, 8300) nm, the paper's tenfold widening, gave chroma 59 behind at β = 0.99).
DEFAULT_BAND_NM = (360.0 / 1024.0, 830.0 * 1024.0)
#: Exposure in stops.
DEFAULT_EXPOSURE_EV = 0.0
#: Samples per pixel along each axis.
DEFAULT_SUPERSAMPLE = 1
#: Cap on anisotropic taps per lookup (as common GPUs' 16×).
DEFAULT_MAX_ANISO = 16

#: Accepted supersampling factors (inclusive).
SUPERSAMPLE_RANGE = (1, 16)
#: Accepted caps on anisotropic taps (inclusive).
MAX_ANISO_RANGE = (1, 64)
#: Largest output side accepted (a guard against typos such as 192000x1080).
MAX_OUTPUT_SIDE = 32768
#: Largest exposure in stops either way: 2^±1000 is still a finite float64 (D⁻⁴ at β = 1 − 1e-15 is
#: only 2^±200), so anything beyond is a typo that would overflow.
MAX_EXPOSURE_EV = 1000.0
#: Widest field of view of each projection (degrees): a perspective camera's must stay below 180°
#: (tan(fov/2) is infinite there), a fisheye's may reach 360° (the whole sphere).
MAX_FOV_DEG = {"perspective": 180.0, "fisheye": 360.0}
#: Bound of each angle of a perspective frustum (degrees), open: an edge at ±90° would lie on the image
#: plane's horizon (its tangent is infinite), as a perspective fov of 180° would.
MAX_FRUSTUM_ANGLE_DEG = 90.0
#: Largest speed the viewer's controls reach: rapidity atanh(0.999999) ≈ 7.25.
VIEWER_MAX_BETA = 0.999999
#: Largest rapidity η = artanh β a render accepts. Everything stays exact and finite in float64 up to
#: it: the searchlight's D⁻⁴ = e^{4η} ≤ 5e173 (room to spare for HDR radiance and exposure), γ = cosh η,
#: and 1 − β = 2/(e^{2η} + 1) ≥ 1e-87 (far above the smallest normal double). Beyond ~19 a float β
#: rounds to 1, so speeds that fast exist only as rapidities (terrell.physics.boost.Velocity).
MAX_RAPIDITY = 100.0

#: Middle grey that automatic exposure maps the log-average luminance to (Reinhard et al. 2002).
AUTO_EXPOSURE_KEY = 0.18
#: Percentile of the luminance that ``auto_exposure="percentile"`` maps to 1 (white): at most 1 % of
#: the view clips.
AUTO_EXPOSURE_PERCENTILE = 99.0
#: Long side, in pixels, of the preview that automatic exposure measures.
AUTO_EXPOSURE_PREVIEW = 256
#: Keeps log(L) finite for black pixels in the log-average (Reinhard et al. 2002, Eq. 1).
LOG_AVERAGE_DELTA = 1e-6


# --- checks -------------------------------------------------------------------------------------


def check_choice(name: str, value: Any, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``; else ``ValueError`` naming ``name``."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {', '.join(choices)}, got {value!r}")
    return value


def check_int(name: str, value: Any, low: int, high: int) -> int:
    """``value`` as an int if it is a whole number in ``low..high`` (inclusive; booleans refused)."""
    try:
        whole = not isinstance(value, bool) and int(value) == value
    except (TypeError, ValueError, OverflowError):
        whole = False
    if not whole or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in {low}..{high}, got {value!r}")
    return int(value)


def check_finite(name: str, value: Any) -> float:
    """``value`` as a finite float; else ``ValueError`` naming ``name``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def check_speed(name: str, value: Any) -> float:
    """A speed in units of c: finite with |β| < 1."""
    beta = check_finite(name, value)
    if abs(beta) >= 1.0:
        raise ValueError(f"{name} must satisfy |{name}| < 1 (a speed in units of c), got {value!r}")
    return beta


def check_rapidity(name: str, value: Any) -> float:
    """A rapidity η (the speed's artanh, ≥ 0) within :data:`MAX_RAPIDITY`."""
    eta = check_finite(name, value)
    if not 0.0 <= eta <= MAX_RAPIDITY:
        raise ValueError(f"{name} must be a rapidity in [0, {MAX_RAPIDITY:g}] (β = tanh η), got {value!r}")
    return eta


def check_angles(name: str, angles: Any, count: int) -> tuple[float, ...]:
    """``count`` finite angles in degrees (yaw, pitch[, roll]); the pitch, second, in [−90°, 90°]."""
    try:
        values = tuple(float(a) for a in angles)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {count} angles in degrees, got {angles!r}") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must be {count} finite angles in degrees, got {angles!r}")
    if count >= 2 and not -90.0 <= values[1] <= 90.0:
        raise ValueError(f"{name} pitch must be in [-90, 90] degrees, got {values[1]:g}")
    return values


def check_size(size: Any) -> tuple[int, int]:
    """(width, height) in whole pixels, each side in 1..:data:`MAX_OUTPUT_SIDE`."""
    try:
        width, height = (int(s) for s in size)
        exact = all(int(s) == s for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height) in pixels, got {size!r}") from None
    if not exact or not (1 <= width <= MAX_OUTPUT_SIDE and 1 <= height <= MAX_OUTPUT_SIDE):
        raise ValueError(f"size must be whole pixels, each side in 1..{MAX_OUTPUT_SIDE}, got {size!r}")
    return width, height


def check_exposure(value: Any) -> float:
    """An exposure in stops within ±:data:`MAX_EXPOSURE_EV`."""
    ev = check_finite("exposure_ev", value)
    if abs(ev) > MAX_EXPOSURE_EV:
        raise ValueError(f"exposure_ev must be within ±{MAX_EXPOSURE_EV:g} stops, got {value!r}")
    return ev


def check_band(band_nm: Any) -> tuple[float, float]:
    """The flat band [λ_min, λ_max] (nm) of the dominant-wavelength model: finite, 0 < λ_min ≤ 360 nm
    and λ_max ≥ 830 nm.

    The band must cover the colour-matching functions' range (:data:`terrell.constants.CMF_RANGE_NM`),
    or the flat part at D = 1 would not be white and the model would not be the identity at rest.
    """
    first, last = CMF_RANGE_NM
    try:
        low, high = (float(v) for v in band_nm)
    except (TypeError, ValueError):
        raise ValueError(f"band_nm must be (min, max) in nm, got {band_nm!r}") from None
    if not (math.isfinite(low) and math.isfinite(high) and 0.0 < low <= first and high >= last):
        raise ValueError(
            f"band_nm must be finite with 0 < min ≤ {first:g} nm and max ≥ {last:g} nm (it must cover the visible), "
            f"got {band_nm!r}"
        )
    return low, high


def check_fov(projection_name: str, fov_deg: float) -> float:
    """A horizontal field of view (degrees) the projection can show: (0°, 180°) perspective, (0°, 360°]
    fisheye; any finite value for equirect (which shows the whole sphere and ignores it)."""
    fov = check_finite("fov_deg", fov_deg)
    limit = MAX_FOV_DEG.get(projection_name)
    if limit is None:
        return fov
    if projection_name == "perspective" and not 0.0 < fov < limit:
        raise ValueError(f"perspective fov must be in (0°, {limit:g}°), got {fov:g}°")
    if not 0.0 < fov <= limit:
        raise ValueError(f"{projection_name} fov must be in (0°, {limit:g}°], got {fov:g}°")
    return fov


def check_frustum(projection_name: str, frustum_deg: Any) -> tuple[float, float, float, float] | None:
    """An off-axis perspective frustum (left, right, up, down) in degrees, as OpenXR's ``XrFovf``
    (angleLeft, angleRight, angleUp, angleDown): the angles of the image's edges from the camera's
    forward axis, positive to the right and up (left and down are usually negative), each in
    (−:data:`MAX_FRUSTUM_ANGLE_DEG`, :data:`MAX_FRUSTUM_ANGLE_DEG`), with left < right and down < up.
    None (no frustum: the view's ``fov_deg``) passes; a frustum is for ``projection="perspective"`` only."""
    if frustum_deg is None:
        return None
    if projection_name != "perspective":
        raise ValueError(f"frustum_deg is for projection='perspective' only, got projection={projection_name!r}")
    try:
        if isinstance(frustum_deg, (str, bytes)):
            raise TypeError
        values = tuple(float(a) for a in frustum_deg)
    except (TypeError, ValueError):
        raise ValueError(
            f"frustum_deg must be 4 angles (left, right, up, down) in degrees, got {frustum_deg!r}"
        ) from None
    if len(values) != 4 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"frustum_deg must be 4 finite angles (left, right, up, down) in degrees, got {frustum_deg!r}")
    limit = MAX_FRUSTUM_ANGLE_DEG
    for name, value in zip(("left", "right", "up", "down"), values, strict=True):
        if not -limit < value < limit:
            raise ValueError(f"frustum_deg {name} must be in (-{limit:g}°, {limit:g}°), got {value:g}°")
    left, right, up, down = values
    if not left < right:
        raise ValueError(f"frustum_deg must have left < right, got left {left:g}° and right {right:g}°")
    if not down < up:
        raise ValueError(f"frustum_deg must have down < up, got up {up:g}° and down {down:g}°")
    return left, right, up, down


# --- the viewer's copy --------------------------------------------------------------------------


def viewer_options() -> dict[str, Any]:
    """Everything the web viewer's JavaScript and shader need of this module and of
    :mod:`terrell.constants`, as JSON-ready values (served as ``/static/options.js``)."""

    def menu(option: Choice) -> dict[str, Any]:
        return {"choices": list(option.choices), "default": option.default, "descriptions": dict(option.descriptions)}

    # The viewer's fov controls step in whole degrees, so the open perspective limit becomes 179°.
    fov_range = {"perspective": [1.0, MAX_FOV_DEG["perspective"] - 1.0], "fisheye": [1.0, MAX_FOV_DEG["fisheye"]]}
    return {
        "menus": {o.name: menu(o) for o in (effects, spectrum, tonemap, projection, viewer_sampling)},
        "codes": {
            "tonemap": dict(tonemap.codes or {}),
            "sampling": dict(viewer_sampling.codes or {}),
            "projection": dict(PROJECTION_CODES),
            "colour": dict(COLOUR_CODES),
        },
        "radiance_power": dict(RADIANCE_POWER),
        "shifts_colour": list(SHIFTS_COLOUR),
        "defaults": {
            "beta": 0.0,
            "fov_deg": DEFAULT_FOV_DEG,
            "exposure_ev": DEFAULT_EXPOSURE_EV,
            "max_aniso": DEFAULT_MAX_ANISO,
        },
        "fov_range_deg": fov_range,
        "max_exposure_ev": MAX_EXPOSURE_EV,
        "max_beta": VIEWER_MAX_BETA,
        "auto_exposure": {
            "key": AUTO_EXPOSURE_KEY,
            "preview": AUTO_EXPOSURE_PREVIEW,
            "log_average_delta": LOG_AVERAGE_DELTA,
        },
        "rec709_luma": list(REC709_LUMA),
        "cmf_range_nm": list(CMF_RANGE_NM),
        "default_panorama_radiance": DEFAULT_PANORAMA_RADIANCE,
    }

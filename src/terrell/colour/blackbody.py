"""Planck's law: the spectral radiance of a blackbody, for spectral panoramas and the Planck oracle.

B_λ(λ, T) = 2hc² / λ⁵ · 1 / (exp(hc / (λ k_B T)) − 1), returned per nanometre of wavelength. It is the
test case the Lorentz transformation leaves in its family (docs/design.md §6, oracle 5): D⁻⁵ B_λ(λ'/D, T) =
B_λ(λ', T/D), so a blackbody seen with Doppler factor D is a blackbody at T/D; and its Wien peak
λ_max = b/T moves by the factor D.

So a panorama of temperatures needs no spectrum at all: its colour seen with D is the colour of
B_λ(·, T/D), read from :func:`planck_table`, a table of the exact CIE integrals of Planck's law over
ln T (docs/design.md §4, "Blackbodies"). Band spectra of blackbodies (:class:`terrell.SpectralPanorama`)
are linear between their bands, which Wien's tail punishes: :func:`blackbody_band_wavelengths` places
the bands so that the error stays below a bound for a range of D.

References
----------
- M. Planck, "Über das Gesetz der Energieverteilung im Normalspectrum", Ann. Phys. 309 (1901).
- CODATA 2018 / SI 2019 exact values of h, c and k_B; Wien's displacement constant b.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import cmf
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import BOLTZMANN_CONSTANT_J_K, CMF_RANGE_NM, PLANCK_CONSTANT_J_S, REC709_LUMA, SPEED_OF_LIGHT_M_S
from terrell.jit import INLINE

__all__ = [
    "RADIATION_C2_NM_K",
    "LOG_RADIATION_C1",
    "WIEN_CONSTANT_NM_K",
    "BLACKBODY_BAND_ERROR",
    "MAX_BLACKBODY_BANDS",
    "PLANCK_TABLE_LOG_STEP",
    "PLANCK_TABLE_RANGE_K",
    "PlanckTable",
    "planck_radiance",
    "wien_peak_nm",
    "blackbody_xyz_log",
    "blackbody_rgb",
    "blackbody_log_luminance",
    "planck_table",
    "blackbody_band_wavelengths",
    "log_planck_scalar",
]

#: The second radiation constant hc/k_B in nm·K, and ln of 2hc² in W·m⁻²·sr⁻¹·nm⁻¹ at λ in nm
#: (B_λ = 2hc²/λ⁵ / (eˣ − 1) with λ in m is 1e36 × that with λ in nm, per m; 1e-9 per nm).
RADIATION_C2_NM_K = PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S / BOLTZMANN_CONSTANT_J_K * 1e9
LOG_RADIATION_C1 = (
    math.log(2.0 * PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S**2) + 45.0 * math.log(10.0) - 9.0 * math.log(10.0)
)

#: Wien's displacement constant b = hc / (k_B x), x the root of x = 5(1 − e⁻ˣ), in nm·K (2.897771955e6).
WIEN_CONSTANT_NM_K = 2.897771955e6


def planck_radiance(wavelength_nm: ArrayLike, temperature_k: ArrayLike) -> NDArray[np.float64]:
    """Spectral radiance of a blackbody, W·m⁻²·sr⁻¹·nm⁻¹.

    Parameters
    ----------
    wavelength_nm : array_like
        Wavelengths in nm, > 0.
    temperature_k : array_like, broadcastable with ``wavelength_nm``
        Temperatures in kelvin, > 0.
    """
    wavelength = np.asarray(wavelength_nm, dtype=np.float64)
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(wavelength)) and np.all(wavelength > 0.0)):
        raise ValueError("wavelength_nm must be finite and > 0 (nm)")
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K)")
    metres = wavelength * 1e-9
    exponent = PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S / (metres * BOLTZMANN_CONSTANT_J_K * temperature)
    # expm1 keeps the Rayleigh–Jeans end accurate; past ~700 the exponential overflows to inf → 0.
    with np.errstate(over="ignore"):
        radiance = 2.0 * PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S**2 / metres**5 / np.expm1(exponent)
    return radiance * 1e-9


@numba.njit(**INLINE)
def log_planck_scalar(wavelength_nm, temperature_k):
    """ln B_λ (W·m⁻²·sr⁻¹·nm⁻¹) of :func:`planck_radiance`, compiled, without overflow at any
    temperature > 0: ln(2hc²/λ⁵) − ln(eˣ − 1), x = c₂/(λT) (the stars' and the apex's)."""
    x = RADIATION_C2_NM_K / (wavelength_nm * temperature_k)
    # ln(eˣ − 1) = x + ln(1 − e⁻ˣ), exact for large x; log(expm1(x)) for small.
    log_em1 = x + math.log(-math.expm1(-x)) if x > 1.0 else math.log(math.expm1(x))
    return LOG_RADIATION_C1 - 5.0 * math.log(wavelength_nm) - log_em1


def wien_peak_nm(temperature_k: ArrayLike) -> NDArray[np.float64]:
    """Wavelength (nm) at which B_λ(·, T) peaks: b / T."""
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K)")
    return WIEN_CONSTANT_NM_K / temperature


#: Relative luminance error allowed to the linear interpolation of Planck's law between the bands of
#: :func:`blackbody_band_wavelengths` (the issue's bound is 1e-3; the error model is accurate to a few
#: per cent, measured, so 4e-4 leaves more than a factor 2).
BLACKBODY_BAND_ERROR = 4e-4

#: The most bands :func:`blackbody_band_wavelengths` makes: a wider range of temperatures or Doppler
#: factors needs the exact temperature path (:class:`terrell.TemperaturePanorama`) instead.
MAX_BLACKBODY_BANDS = 4096

#: ln T step of :func:`planck_table`. Its cubic Hermite interpolation errs by about step⁴/384 times
#: the fourth ln T-derivative of ln Y, which is ~ hc/(λkT): ≤ 1e-7 relative at 10 K, 1e-9 at 1000 K.
PLANCK_TABLE_LOG_STEP = 0.01

#: Temperatures (K) the table spans. Below the first the loop's colour is black: ∫B ȳ dλ < e^-1736
#: W·m⁻²·sr⁻¹ there, 0 in double precision at any scale a double can hold (< e^710), and a map
#: normalised to its hottest texel is so only from 20 K (:class:`terrell.TemperaturePanorama`). Past the
#: last, the Rayleigh–Jeans law (∝ T) continues it to 1e-8 relative.
PLANCK_TABLE_RANGE_K = (10.0, 1e12)

#: Gauss–Legendre nodes per 1 nm interval of the CMF table for the Planck integrals: Planck's law
#: changes by e⁴ per nm at 10 K, which 8 nodes (exact for degree 15) still integrate to 1e-10.
_PLANCK_GAUSS_NODES = 8


class PlanckTable(NamedTuple):
    """ln ∫ B_λ(λ, T) cmf(λ) dλ (X, Y, Z) and its ln T-derivative on a ln T grid, for compiled loops.

    Attributes
    ----------
    log_values, log_slopes : ndarray, float64, shape (n, 3)
        The logarithm of the integrals (B per nm, λ in nm) and d/d ln T of it at T_k = T₀ e^(k·step).
    log_start : float
        ln T₀ (T₀ = :data:`PLANCK_TABLE_RANGE_K`'s first value).
    log_step : float
        The grid step in ln T (:data:`PLANCK_TABLE_LOG_STEP`).
    """

    log_values: NDArray[np.float64]
    log_slopes: NDArray[np.float64]
    log_start: float
    log_step: float

    def kernel_table(self) -> NDArray[np.float64]:
        """The values and slopes side by side, (n, 2, 3) float64, read-only: the compiled loop's table
        (:func:`terrell.colour.kernels.planck_rgb_scalar`)."""
        table = np.ascontiguousarray(np.stack([self.log_values, self.log_slopes], axis=1))
        table.flags.writeable = False
        return table

    @property
    def rgb_matrix(self) -> NDArray[np.float64]:
        """The 3×3 matrix from the integrals to linear sRGB, where a flat spectrum of 1 is white 1:
        :data:`~terrell.colour.equal_energy.XYZ_E_TO_LINEAR_SRGB` / the flat spectrum's Y."""
        return XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION

    def kernel_params(
        self, log_scale: float, *, shift: bool = True, keep_luminance: bool = False
    ) -> NDArray[np.float64]:
        """The compiled loop's parameters (:func:`terrell.colour.kernels.planck_shift_scalar`): ln T₀,
        1/step, step, ln of the radiance scale, the 3×3 matrix from the integrals to linear sRGB
        (:data:`~terrell.colour.equal_energy.XYZ_E_TO_LINEAR_SRGB` / the flat spectrum's Y) row by
        row (:attr:`rgb_matrix`), then 1 or 0 for ``shift`` (the Doppler shift of the temperature, T/D) and for
        ``keep_luminance`` (the shifted colour at the luminance it has at rest)."""
        matrix = self.rgb_matrix
        head = [self.log_start, 1.0 / self.log_step, self.log_step, float(log_scale)]
        flags = [1.0 if shift else 0.0, 1.0 if keep_luminance else 0.0]
        return np.concatenate([head, matrix.ravel(), flags])


def blackbody_xyz_log(temperature_k: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """ln ∫ B_λ(λ, T) cmf(λ) dλ and its derivative by ln T, for each temperature (…, 3 each).

    The integral is the project's for every spectrum (:mod:`terrell.colour.equal_energy`): the
    piecewise-linear CIE 1931 table from 360 to 830 nm, integrated exactly (Gauss–Legendre on every
    1 nm interval). Worked in logarithms, so that cold blackbodies, whose visible radiance underflows a
    double, still have exact values (ln Y ≈ −1736 at 10 K).

    Parameters
    ----------
    temperature_k : array_like
        Temperatures in kelvin, finite and > 0.
    """
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K)")
    points, cmf_weights = _visible_quadrature()
    flat = temperature.reshape(-1, 1)
    values = np.empty((flat.shape[0], 3))
    slopes = np.empty((flat.shape[0], 3))
    # A block of temperatures at a time keeps the (T, point) temporaries to a few MiB.
    for start in range(0, flat.shape[0], 256):
        block = flat[start : start + 256]
        x = RADIATION_C2_NM_K / (points * block)
        # ln B_λ per nm, with ln(eˣ − 1) = x + ln(1 − e⁻ˣ) so that nothing overflows; then B relative
        # to its largest value over the window, so that nothing underflows either.
        log_planck = LOG_RADIATION_C1 - 5.0 * np.log(points) - (x + np.log(-np.expm1(-x)))
        peak = log_planck.max(axis=1, keepdims=True)
        relative = np.exp(log_planck - peak)
        totals = relative @ cmf_weights
        # ∂ ln B / ∂ ln T = x / (1 − e⁻ˣ), averaged with the integrand's weights.
        values[start : start + 256] = peak + np.log(totals)
        slopes[start : start + 256] = ((relative * (x / -np.expm1(-x))) @ cmf_weights) / totals
    return values.reshape(temperature.shape + (3,)), slopes.reshape(temperature.shape + (3,))


def blackbody_rgb(temperature_k: ArrayLike, *, log_scale: float = 0.0) -> NDArray[np.float64]:
    """Linear sRGB of e^``log_scale`` × B_λ(·, T) (W·m⁻²·sr⁻¹·nm⁻¹; a flat spectrum of 1 is white),
    not gamut-mapped (hot and cold blackbodies lie outside the sRGB gamut). Shape (…, 3); T = 0 is black.

    The scale is given as its logarithm so that cold blackbodies can be normalised (the factor that
    makes 20 K visible is e^869). The exact integrals of :func:`blackbody_xyz_log`, for previews and
    the default scales; the compiled loop reads the same integrals from :func:`planck_table`.
    """
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(temperature)) and np.all(temperature >= 0.0)):
        raise ValueError("temperature_k must be finite and ≥ 0 (K)")
    if not math.isfinite(log_scale):
        raise ValueError(f"log_scale must be finite, got {log_scale!r}")
    hot = temperature > 0.0
    xyz = np.zeros(temperature.shape + (3,))
    log_xyz, _ = blackbody_xyz_log(temperature[hot])
    with np.errstate(under="ignore", over="ignore"):
        xyz[hot] = np.exp(log_xyz + log_scale)
    return (xyz / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


def blackbody_log_luminance(temperature_k: ArrayLike) -> NDArray[np.float64]:
    """ln of the luminance (linear sRGB's Y, :data:`~terrell.constants.REC709_LUMA`) of B_λ(·, T) at
    scale 1, for T > 0: finite where the luminance itself would underflow (the normalisation of cold
    maps)."""
    log_xyz, _ = blackbody_xyz_log(temperature_k)
    # Luminance = the luma row of the integrals → linear sRGB matrix times the integrals, summed
    # relative to the largest channel so that nothing underflows.
    row = np.asarray(REC709_LUMA) @ (XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION)
    peak = log_xyz.max(axis=-1, keepdims=True)
    return peak[..., 0] + np.log(np.exp(log_xyz - peak) @ row)


@functools.cache
def planck_table() -> PlanckTable:
    """The table of ln ∫ B cmf dλ over ln T that the render loop interpolates (cubic Hermite with the
    exact slopes; :data:`PLANCK_TABLE_LOG_STEP`, :data:`PLANCK_TABLE_RANGE_K`). Built once (~0.5 s)."""
    low, high = PLANCK_TABLE_RANGE_K
    count = int(math.ceil(math.log(high / low) / PLANCK_TABLE_LOG_STEP)) + 1
    log_temperature = math.log(low) + PLANCK_TABLE_LOG_STEP * np.arange(count)
    values, slopes = blackbody_xyz_log(np.exp(log_temperature))
    for array in (values, slopes):
        array.flags.writeable = False
    return PlanckTable(values, slopes, math.log(low), PLANCK_TABLE_LOG_STEP)


def blackbody_band_wavelengths(
    temperature_range_k: tuple[float, float],
    doppler_range: tuple[float, float] = (0.1, 10.0),
    *,
    error: float = BLACKBODY_BAND_ERROR,
) -> NDArray[np.float64]:
    """Band wavelengths (nm) at which linear interpolation of B_λ(·, T) keeps the colour seen with any
    Doppler factor in ``doppler_range`` accurate to ``error`` in luminance, for T in the range.

    A band spectrum is linear between its wavelengths (:class:`terrell.SpectralPanorama`), and the
    linear interpolant of a function over a step Δλ errs on average by Δλ²·f''/12. For Planck's law
    f''/f = (g² − g + dg/d ln λ)/λ², with g = d ln B/d ln λ = x/(1 − e⁻ˣ) − 5 and x = hc/(λkT): so
    the step in ln λ is √(12·error / |g² − g + g'|), the largest over the temperatures. Seen with D
    the visible window shows rest wavelengths 360/D … 830/D nm, so the bands span 360/D_max …
    830/D_min (one more step each side). Behind the camera that is Wien's tail, where x is large and
    the steps are short: the bands number about (x_max − x_min)/√(12·error), 400–900 for one
    temperature of a few thousand kelvin over D in [0.1, 10].

    Raises
    ------
    ValueError
        If more than :data:`MAX_BLACKBODY_BANDS` would be needed (then render a
        :class:`terrell.TemperaturePanorama`, which needs no bands).
    """
    t_low, t_high = (float(t) for t in temperature_range_k)
    d_low, d_high = (float(d) for d in doppler_range)
    if not (math.isfinite(t_low) and math.isfinite(t_high) and 0.0 < t_low <= t_high):
        raise ValueError(
            f"temperature_range_k must be two finite temperatures 0 < low ≤ high (K), got {temperature_range_k!r}"
        )
    if not (math.isfinite(d_low) and math.isfinite(d_high) and 0.0 < d_low <= d_high):
        raise ValueError(f"doppler_range must be two finite factors 0 < low ≤ high, got {doppler_range!r}")
    if not (0.0 < error < 0.1):
        raise ValueError(f"error must be a relative error in (0, 0.1), got {error!r}")
    temperatures = np.geomspace(t_low, t_high, 9)
    first, last = CMF_RANGE_NM[0] / d_high, CMF_RANGE_NM[1] / d_low
    # Step along ln λ by the local bound; a fine probe grid finds each step's worst curvature.
    probe = np.geomspace(first * math.exp(-_MAX_BAND_STEP), last * math.exp(_MAX_BAND_STEP), 20_001)
    curvature = np.max([_planck_log_curvature(probe, t) for t in temperatures], axis=0)
    steps = np.minimum(np.sqrt(12.0 * error / np.maximum(curvature, 1e-12)), _MAX_BAND_STEP)
    # The worst step over the probe grid's neighbourhood (a step never jumps past a steeper spot).
    spacing = math.log(probe[1] / probe[0])
    window = max(1, int(_MAX_BAND_STEP / spacing))
    steps = _running_min(steps, window)
    log_probe = np.log(probe)
    wavelengths = [probe[0]]
    log_lambda = log_probe[0]
    while log_lambda < log_probe[-1]:
        index = min(int((log_lambda - log_probe[0]) / spacing), probe.size - 1)
        log_lambda += steps[index]
        wavelengths.append(math.exp(log_lambda))
        if len(wavelengths) > MAX_BLACKBODY_BANDS:
            raise ValueError(
                f"blackbodies from {t_low:g} K to {t_high:g} K seen with D in [{d_low:g}, {d_high:g}] need more than "
                f"{MAX_BLACKBODY_BANDS} bands; render a TemperaturePanorama (exact, no bands) or narrow the range"
            )
    return np.array(wavelengths)


# --- private helpers --------------------------------------------------------------------------------

#: The largest band step in ln λ (a ratio of 1.03), where Planck's law is nearly straight.
_MAX_BAND_STEP = 0.03


def _planck_log_curvature(wavelength_nm: NDArray[np.float64], temperature_k: float) -> NDArray[np.float64]:
    """|g² − g + dg/d ln λ| of B_λ(λ, T) (see :func:`blackbody_band_wavelengths`)."""
    x = RADIATION_C2_NM_K / (wavelength_nm * temperature_k)
    one_minus = -np.expm1(-x)
    g = x / one_minus - 5.0
    # dg/d ln λ = −x dg/dx, dg/dx = (1 − e⁻ˣ − x e⁻ˣ)/(1 − e⁻ˣ)².
    dg = -x * (one_minus - x * np.exp(-x)) / one_minus**2
    return np.abs(g * g - g + dg)


def _running_min(values: NDArray[np.float64], window: int) -> NDArray[np.float64]:
    """The minimum of ``values[i : i + window]`` at each i (the steps ahead of each probe point)."""
    padded = np.concatenate([values, np.full(window, values[-1])])
    view = np.lib.stride_tricks.sliding_window_view(padded, window)[: values.size]
    return view.min(axis=1)


@functools.cache
def _visible_quadrature() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points (P,) over [360, 830] nm and weight × cmf at them (P, 3): the exact integral of the
    piecewise-linear CMF times a smooth spectrum."""
    nodes, weights = np.polynomial.legendre.leggauss(_PLANCK_GAUSS_NODES)
    low = np.arange(CMF_RANGE_NM[0], CMF_RANGE_NM[1])
    points = (low[:, np.newaxis] + 0.5 * (nodes + 1.0)).ravel()
    point_weights = np.tile(0.5 * weights, low.size)
    return points, cmf(points) * point_weights[:, np.newaxis]

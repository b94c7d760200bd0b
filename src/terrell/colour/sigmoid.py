"""The sigmoid-polynomial spectral model (Jakob & Hanika 2019) for linear sRGB, and its Doppler shift.

A linear sRGB colour rgb ≥ 0 with largest component m > 0 is given the emission spectrum

    L(λ) = 2m · S(λ; c),   S(λ) = ½ + x/(2√(1+x²)),   x = c0·λ̂² + c1·λ̂ + c2,   λ̂ = clamp(λ, 400, 700 nm),

PBRT-v4's ``RGBUnboundedSpectrum`` held constant beyond :data:`SIGMOID_DOMAIN_NM` (terrell's change):
the coefficients c are those fitted so that S (values in (0, 1)) stands for rgb/(2m), whose largest
component is ½, so the model is homogeneous of degree 1 in intensity and c depends on the chromaticity
only. Black (m = 0) is L ≡ 0. "Stands for" is terrell's convention (:mod:`terrell.colour.equal_energy`):
S per nm is the colour ``XYZ_E_TO_LINEAR_SRGB @ (∫ S cmf dλ / SPECTRUM_NORMALISATION)``, so S ≡ 1 is white (1, 1, 1).

The coefficients come from the table ``terrell/colour/data/sigmoid_srgb_32.csv``, fitted offline by
``tools/fit_sigmoid_table.py`` (provenance in its header): for the largest channel i and
a = rgb[(i+1) % 3]/m, b = rgb[(i+2) % 3]/m in [0, 1], c is tabulated on a uniform R×R grid of (a, b)
(R = 32) and interpolated bilinearly, as Jakob & Hanika and PBRT do. At the nodes the fit is exact to
ΔE2000 ≈ 1e-11; between nodes the interpolated c is off by up to ΔE2000 ≈ 1.6 in the cells next to
the primaries (where c varies fastest) and ≈ 0.01 typically.

terrell's renderer does not blend coefficients but *spectra*: a colour between nodes gets the bilinear
blend of the four node sigmoids' spectra, with the same weights as its (a, b) (``sigmoid`` in
:mod:`terrell.colour.models`, :func:`sigmoid_blend_rgb_exact`). The blend is linear within a cell, so
(i) the identity at D = 1 holds exactly for every colour (the node spectra reproduce the node colours
to 1e-11 and rgb/m is bilinear in (a, b)), and (ii) the shifted colour is continuous in chromaticity.
Blending coefficients instead is not: far from the visible the sigmoid tends to 0 or 1 with the sign
of c0, which flips between neighbouring nodes where c0 ≈ 0, so under a strong shift (D ≲ 0.1) the
colour of a coefficient blend jumps between black and white inside a cell.

Because λ is not normalised, a Doppler shift λ → λ/D is exact on the coefficients:
S(λ/D; c) = S(λ; c0/D², c1/D, c2) (:func:`shift_coefficients`), and the domain moves to D·[400, 700]
nm. :func:`sigmoid_rgb_exact` integrates the shifted spectrum against the CMFs (the exact path, for
tests and table building): the constant ends through the CMFs' cumulative integral, the rest by
Gauss–Legendre on each 1 nm interval's part inside the moved domain.

Why the domain (issue: colour near grey). Extrapolated, a near-grey colour's polynomial (a few
hundredths off ½ in the visible) runs to 0 or 1 in the infrared and ultraviolet, where the fit hardly
constrains it (the CMFs are ~1 % of their peaks beyond 400 and 700 nm), and a blueshift ahead brought
those wavelengths into view: 128 ± 3 noise scattered 18× its rest spread at D = 0.5. Held constant,
the spectrum deviates from grey nowhere more than inside 400–700 nm, and the same noise scatters at
most 2.0× its rest spread at any D (measured; README, "Colour near grey"). The table is fitted with
the same clamp (``tools/fit_sigmoid_table.py``), so the identity at D = 1 is as exact as before.

References
----------
- W. Jakob, J. Hanika, "A Low-Dimensional Function Space for Efficient Spectral Upsampling",
  Computer Graphics Forum 38(2) (Eurographics 2019), 147–155.
- M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed. (2023), §4.6.6.
- docs/design.md §4, "Colour".
"""

from __future__ import annotations

import functools
import math
from importlib import resources

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import cmf_table, cumulative_cmf
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.colour.kernels import cumulative_cmf_scalar
from terrell.constants import CMF_RANGE_NM
from terrell.jit import CALLABLE, INTERNAL, LOOP, run_tiles

__all__ = [
    "SIGMOID_DOMAIN_NM",
    "TABLE_RESOLUTION",
    "sigmoid_table",
    "parse_sigmoid_table",
    "sigmoid_coefficients",
    "sigmoid",
    "sigmoid_spectrum",
    "shift_coefficients",
    "sigmoid_rgb_exact",
    "sigmoid_blend_rgb_exact",
    "node_colours",
    "node_shift_table",
]

#: The wavelengths (nm) over which the polynomial x(λ) shapes the spectrum; beyond them the spectrum is
#: constant at its value at the nearer end, S(λ; c) = S(x(clamp(λ, 400, 700))). The CMFs there are
#: within ~1 % of their peaks, so the fit hardly constrains the polynomial, and a quadratic extrapolated
#: from the visible grows without bound: a near-grey colour's polynomial, a few hundredths off ½ in
#: the visible, reaches 0 or 1 in the infrared, and any shift that brings those wavelengths into view
#: (D ≈ 0.5–0.8 ahead) multiplied its small difference from grey ~18× (docs/design.md §4). Held
#: constant, a spectrum's deviation from grey anywhere is at most its deviation inside the domain.
SIGMOID_DOMAIN_NM = (400.0, 700.0)

#: Nodes per axis of the (a, b) grid of the shipped table.
TABLE_RESOLUTION = 32
#: The package-data file holding the table, inside ``terrell/colour/data``.
_TABLE_FILE = f"sigmoid_srgb_{TABLE_RESOLUTION}.csv"
#: Its CSV header row, after the ``#`` provenance lines.
_HEADER_ROW = "channel,k,l,c0,c1,c2"

#: 3-point Gauss–Legendre nodes and weights on [−1, 1]: on each sub-interval of a 1 nm CMF interval
#: the CMFs are linear, so the rule is exact for S of degree ≤ 4 there. The fitter uses the same rule
#: on whole 1 nm intervals, so at D = 1 this reproduces the fitted integrals.
_GAUSS_NODES = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GAUSS_WEIGHTS = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])
#: Largest (steepness σ in nm⁻¹) × (sub-interval in nm) allowed; σ = √max(c1² − 4c0c2, 0) + √|c0|
#: bounds |dx/dλ| where S changes (its roots) and the curvature scale. With σh ≤ 1 the rule is within
#: 1e-7 relative of a 64× finer one for every table colour and D in [0.01, 100] (measured).
_STEEPNESS_PER_STEP = 1.0
#: Most sub-intervals per 1 nm (a power of 2); enough for σ ≤ 256 nm⁻¹ (D ≥ 4e-4 for this table).
_MAX_SUBDIVISION = 256
#: |x| beyond which S is taken as exactly 0 or 1 on a whole 1 nm interval by the compiled table
#: builder: the error, 1/(4x²), is then below 3e-10 (relative to the sigmoid's range of 1).
_CONSTANT_SIGMOID_X = 3e4
#: First wavelength (nm) of the 1 nm CMF table (:data:`terrell.constants.CMF_RANGE_NM`), where the
#: compiled integrals' node 0 lies.
_CMF_FIRST_NM = CMF_RANGE_NM[0]


@functools.cache
def sigmoid_table() -> NDArray[np.float64]:
    """The fitted coefficient table, shape (3, R, R, 3), float64, read-only (R = 32).

    ``table[i, k, l]`` is (c0 in nm⁻², c1 in nm⁻¹, c2) for the largest channel i and
    a = k/(R−1), b = l/(R−1). Read once from the package data and cached.

    Raises
    ------
    RuntimeError
        If the installed table is missing or malformed (a broken installation).
    """
    try:
        text = resources.files("terrell.colour").joinpath("data").joinpath(_TABLE_FILE).read_text(encoding="utf-8")
    except OSError as error:
        raise RuntimeError(
            f"sigmoid table {_TABLE_FILE} cannot be read ({error}); the installation is broken "
            "(regenerate with tools/fit_sigmoid_table.py)"
        ) from error
    return parse_sigmoid_table(text)


def parse_sigmoid_table(text: str) -> NDArray[np.float64]:
    """The (3, R, R, 3) coefficient array (R = :data:`TABLE_RESOLUTION`) from the CSV text of a table
    file as ``tools/fit_sigmoid_table.py`` writes it: checked and read-only.

    Raises
    ------
    RuntimeError
        If the text is not such a table (wrong header, rows out of order or missing, a non-number or
        a non-finite value): the shipped table is package data, so a bad one is a broken installation.
    """
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if not lines or lines[0] != _HEADER_ROW:
        got = lines[0] if lines else "nothing"
        raise RuntimeError(
            f"sigmoid table {_TABLE_FILE} must start with {_HEADER_ROW!r}, got {got!r}; "
            "the installation is broken (regenerate with tools/fit_sigmoid_table.py)"
        )
    resolution = TABLE_RESOLUTION
    try:
        rows = np.array([[float(field) for field in line.split(",")] for line in lines[1:]])
    except ValueError as error:
        raise RuntimeError(f"sigmoid table {_TABLE_FILE} holds a non-number: {error}") from error
    count = 3 * resolution * resolution
    # The rows' (channel, k, l) must run through the grid in order: k indexes a, l indexes b.
    channel, a_node, b_node = np.unravel_index(np.arange(count), (3, resolution, resolution))
    expected = np.stack([channel, a_node, b_node], axis=1).astype(np.float64)
    if rows.shape != (count, 6) or not np.array_equal(rows[:, :3], expected):
        raise RuntimeError(
            f"sigmoid table {_TABLE_FILE} must have {count} rows 'channel,k,l,c0,c1,c2' in order "
            f"(R = {resolution}), got shape {rows.shape}"
        )
    if not np.all(np.isfinite(rows)):
        raise RuntimeError(f"sigmoid table {_TABLE_FILE} holds a non-finite value")
    table = np.ascontiguousarray(rows[:, 3:].reshape(3, resolution, resolution, 3))
    table.flags.writeable = False
    return table


def sigmoid(x: ArrayLike) -> NDArray[np.float64]:
    """S(x) = ½ + x/(2√(1+x²)), in (0, 1), robust for any |x| (±∞ give 1 and 0).

    For x < 0 the algebraically equal form 1/(2r(r − x)), r = √(1+x²) (``hypot``), avoids the
    cancellation ½ − ≈½, so the tail S ≈ 1/(4x²) keeps its relative accuracy.

    Parameters
    ----------
    x : array_like, shape (...)
        Real numbers (not NaN).

    Returns
    -------
    ndarray, shape (...), float64
        S(x), dimensionless.

    Raises
    ------
    TypeError
        If x does not hold real numbers.
    ValueError
        If x holds NaN.
    """
    values = _as_real(x, "x")
    if np.any(np.isnan(values)):
        raise ValueError("x must not be NaN")
    return _sigmoid(values)


def sigmoid_spectrum(coefficients: ArrayLike, wavelength_nm: ArrayLike) -> NDArray[np.float64]:
    """S(λ; c) for coefficients c (..., 3) and wavelengths (...), broadcast together: the sigmoid of
    the polynomial itself (the model's spectrum is this at λ clamped to :data:`SIGMOID_DOMAIN_NM`).

    Parameters
    ----------
    coefficients : array_like, shape (..., 3)
        (c0 in nm⁻², c1 in nm⁻¹, c2), finite.
    wavelength_nm : array_like
        Wavelengths in nm, finite; broadcast against ``coefficients[..., 0]``.

    Returns
    -------
    ndarray, float64
        S in [0, 1] (dimensionless), of the broadcast shape.

    Raises
    ------
    TypeError
        If an input does not hold real numbers.
    ValueError
        If the coefficients' last axis is not 3, an input is not finite, or the shapes do not
        broadcast.
    """
    c = _as_coefficients(coefficients)
    wavelengths = _as_real(wavelength_nm, "wavelength_nm")
    _require_finite(wavelengths, "wavelength_nm")
    try:
        shape = np.broadcast_shapes(c.shape[:-1], wavelengths.shape)
    except ValueError as error:
        raise ValueError(f"coefficients {c.shape} and wavelength_nm {wavelengths.shape} do not broadcast") from error
    return _sigmoid(_polynomial(c, np.broadcast_to(wavelengths, shape)))


def shift_coefficients(coefficients: ArrayLike, doppler_factor: ArrayLike) -> NDArray[np.float64]:
    """Coefficients of the Doppler-shifted S: S(λ/D; c) = S(λ; c0/D², c1/D, c2).

    Parameters
    ----------
    coefficients : array_like, shape (..., 3)
        (c0 in nm⁻², c1 in nm⁻¹, c2), finite.
    doppler_factor : array_like
        D = λ_observed/λ_rest > 0, finite; broadcast against ``coefficients[..., 0]``.

    Returns
    -------
    ndarray, shape (broadcast, 3), float64
        The shifted coefficients (c0/D², c1/D, c2).

    Raises
    ------
    TypeError
        If an input does not hold real numbers.
    ValueError
        If the coefficients' last axis is not 3, a value is not finite, D ≤ 0, or the shapes do
        not broadcast.
    """
    c = _as_coefficients(coefficients)
    d = _as_doppler(doppler_factor)
    try:
        shape = np.broadcast_shapes(c.shape[:-1], d.shape)
    except ValueError as error:
        raise ValueError(f"coefficients {c.shape} and doppler_factor {d.shape} do not broadcast") from error
    c = np.broadcast_to(c, shape + (3,))
    d = np.broadcast_to(d, shape)
    with np.errstate(over="ignore"):
        out = np.stack([c[..., 0] / d / d, c[..., 1] / d, c[..., 2]], axis=-1)
    if not np.all(np.isfinite(out)):
        raise ValueError("doppler_factor is so small that the shifted coefficients overflow")
    return out


def sigmoid_coefficients(rgb: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Table coefficients and scale of linear sRGB colours: L(λ) = scale · S(λ; c).

    Negative components are clipped to 0 first. With m the largest component, i its channel (the
    first on ties), a = rgb[(i+1) % 3]/m and b = rgb[(i+2) % 3]/m, c is the bilinear interpolation
    of the table at (i, a, b) and scale = 2m. Black (m = 0) gives scale 0 and c = (0, 0, 0).

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear sRGB (D65 white, unbounded), finite.

    Returns
    -------
    coefficients : ndarray, shape (..., 3), float64
        (c0 in nm⁻², c1 in nm⁻¹, c2).
    scale : ndarray, shape (...), float64
        2m, in the units of rgb.

    Raises
    ------
    TypeError
        If rgb does not hold real numbers.
    ValueError
        If rgb's last axis is not 3 or a component is not finite.
    """
    colours = _as_rgb(rgb)
    table = sigmoid_table()
    resolution = table.shape[1]
    colours = np.maximum(colours, 0.0)
    channel = np.argmax(colours, axis=-1)
    largest = np.take_along_axis(colours, channel[..., np.newaxis], axis=-1)[..., 0]
    black = largest <= 0.0
    safe = np.where(black, 1.0, largest)
    a = np.take_along_axis(colours, ((channel + 1) % 3)[..., np.newaxis], axis=-1)[..., 0] / safe
    b = np.take_along_axis(colours, ((channel + 2) % 3)[..., np.newaxis], axis=-1)[..., 0] / safe
    ka, fa = _cell(a, resolution)
    kb, fb = _cell(b, resolution)
    fa = fa[..., np.newaxis]
    fb = fb[..., np.newaxis]
    c = (
        (1.0 - fa) * (1.0 - fb) * table[channel, ka, kb]
        + fa * (1.0 - fb) * table[channel, ka + 1, kb]
        + (1.0 - fa) * fb * table[channel, ka, kb + 1]
        + fa * fb * table[channel, ka + 1, kb + 1]
    )
    c = np.where(black[..., np.newaxis], 0.0, c)
    return c, np.where(black, 0.0, 2.0 * largest)


def sigmoid_rgb_exact(rgb: ArrayLike, doppler_factor: ArrayLike) -> NDArray[np.float64]:
    """Linear sRGB of the Doppler-shifted sigmoid spectrum, without the searchlight factor D⁻⁴.

    The colour's spectrum L(λ) = 2m·S(λ; c) (:func:`sigmoid_coefficients`) is seen shifted as
    L'(λ') = D⁻⁵ L(λ'/D); the result is D⁴ times the colour L' stands for,

        D⁴ · XYZ_E_TO_LINEAR_SRGB @ (∫ D⁻⁵ L(λ'/D) cmf(λ') dλ' / SPECTRUM_NORMALISATION)
        = XYZ_E_TO_LINEAR_SRGB @ (D⁻¹ · 2m ∫ S(λ'; c0/D², c1/D, c2) cmf(λ') dλ' / N)
        = XYZ_E_TO_LINEAR_SRGB @ (∫ L(λ) cmf(Dλ) dλ / N),

    so at D = 1 it is the colour itself (up to the table's interpolation between nodes). The
    integral over λ' ∈ [360, 830] nm uses the 3-point Gauss–Legendre rule on each 1 nm CMF interval,
    split into 2^j equal parts for spectra that are steep there (small D); the result is within
    1e-6 relative of a much finer integration.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear sRGB (D65 white, unbounded; negatives clipped to 0), finite.
    doppler_factor : array_like
        D = λ_observed/λ_rest > 0, finite; broadcast against ``rgb[..., 0]``.

    Returns
    -------
    ndarray, shape (broadcast, 3), float64
        Linear sRGB; homogeneous of degree 1 in rgb. Black gives 0.

    Raises
    ------
    TypeError
        If an input does not hold real numbers.
    ValueError
        If rgb's last axis is not 3, a value is not finite, D ≤ 0, or the shapes do not broadcast.
    """
    coefficients, scale = sigmoid_coefficients(rgb)
    d = _as_doppler(doppler_factor)
    try:
        shape = np.broadcast_shapes(scale.shape, d.shape)
    except ValueError as error:
        raise ValueError(f"rgb {coefficients.shape} and doppler_factor {d.shape} do not broadcast") from error
    shifted = shift_coefficients(np.broadcast_to(coefficients, shape + (3,)), np.broadcast_to(d, shape))
    integral = _integrate(shifted.reshape(-1, 3), np.broadcast_to(d, shape).ravel()).reshape(shape + (3,))
    factor = (np.broadcast_to(scale, shape) / np.broadcast_to(d, shape))[..., np.newaxis]
    return (factor * integral / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


def node_colours(resolution: int | None = None) -> NDArray[np.float64]:
    """Linear sRGB of the table's nodes with largest component 1, shape (3, R, R, 3): for channel i,
    rgb[i] = 1, rgb[(i+1) % 3] = a_k, rgb[(i+2) % 3] = b_l."""
    resolution = sigmoid_table().shape[1] if resolution is None else resolution
    ratios = np.linspace(0.0, 1.0, resolution)
    rgb = np.zeros((3, resolution, resolution, 3))
    for i in range(3):
        rgb[i, :, :, i] = 1.0
        rgb[i, :, :, (i + 1) % 3] = ratios[:, np.newaxis]
        rgb[i, :, :, (i + 2) % 3] = ratios[np.newaxis, :]
    return rgb


def node_shift_table(doppler_factors: ArrayLike) -> NDArray[np.float64]:
    """D⁴·rgb' of every node's spectrum (max component 1) at each D: shape (3, R, R, n_D, 3).

    The same integration rule as :func:`sigmoid_rgb_exact` (3-point Gauss–Legendre on 2^j parts of
    each 1 nm interval), compiled and multi-threaded; it is what the render loop's table holds.
    """
    d = _as_doppler(doppler_factors).ravel()
    table = sigmoid_table()
    _, cmfs = cmf_table()
    out = np.empty(table.shape[:3] + (d.size, 3))
    nodes = table.reshape(-1, 3)
    run_tiles(
        _node_shift_table,
        nodes.shape[0] * d.size,
        nodes,
        d,
        np.ascontiguousarray(cmfs),
        _cumulative(),
        np.array(SIGMOID_DOMAIN_NM),
        _GAUSS_NODES,
        _GAUSS_WEIGHTS,
        _STEEPNESS_PER_STEP,
        _MAX_SUBDIVISION,
        out.reshape(-1, d.size, 3),
    )
    # Integral → linear sRGB; the node colours have scale 2m = 2.
    return (2.0 / d[:, np.newaxis] * out / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


def sigmoid_blend_rgb_exact(rgb: ArrayLike, doppler_factor: ArrayLike) -> NDArray[np.float64]:
    """Doppler-shifted linear sRGB (D⁴·rgb', no searchlight) of the blended-node sigmoid model.

    The spectrum of rgb is m · Σ w_n L_n(λ), the bilinear blend (weights w_n of its (a, b) in the
    cell) of the four neighbouring node spectra L_n = 2·S(λ; c_n) (each standing for its node colour
    with largest component 1), times the largest component m. Each node spectrum is shifted exactly
    on its coefficients and integrated (:func:`sigmoid_rgb_exact`). The identity at D = 1 holds for
    every colour, to the fit's accuracy at the nodes.

    Parameters and returns as :func:`sigmoid_rgb_exact` (rgb (..., 3), D broadcast against rgb[..., 0]).
    """
    colours = np.maximum(_as_rgb(rgb), 0.0)
    d = _as_doppler(doppler_factor)
    shape = np.broadcast_shapes(colours.shape[:-1], d.shape)
    colours = np.broadcast_to(colours, shape + (3,)).reshape(-1, 3)
    d = np.broadcast_to(d, shape).ravel()
    resolution = sigmoid_table().shape[1]
    channel = np.argmax(colours, axis=-1)
    largest = np.take_along_axis(colours, channel[:, np.newaxis], axis=-1)[:, 0]
    safe = np.where(largest > 0.0, largest, 1.0)
    a = np.take_along_axis(colours, ((channel + 1) % 3)[:, np.newaxis], axis=-1)[:, 0] / safe
    b = np.take_along_axis(colours, ((channel + 2) % 3)[:, np.newaxis], axis=-1)[:, 0] / safe
    ka, fa = _cell(a, resolution)
    kb, fb = _cell(b, resolution)
    nodes = node_colours(resolution)
    out = np.zeros((colours.shape[0], 3))
    for da, wa in ((0, 1.0 - fa), (1, fa)):
        for db, wb in ((0, 1.0 - fb), (1, fb)):
            node_rgb = nodes[channel, ka + da, kb + db]
            out += (wa * wb)[:, np.newaxis] * sigmoid_rgb_exact(node_rgb, d)
    out *= np.where(largest > 0.0, largest, 0.0)[:, np.newaxis]
    return out.reshape(shape + (3,))


# --- private helpers --------------------------------------------------------------------------------


@numba.njit(**LOOP)
def _node_shift_table(first, last, coefficients, doppler, cmfs, cumulative, domain, gauss_nodes, gauss_weights,
                      steepness_per_step, max_subdivision, out):  # fmt: skip
    """out[n, k] = ∫ S(x(clamp(λ', D·domain)); shift(c_n, D_k)) cmf(λ') dλ' over 360–830 nm
    (:func:`_clamped_integral`), for the jobs ``first`` … ``last − 1`` of every (node n, Doppler factor
    D_k), job n·len(doppler) + k (:func:`terrell.jit.run_tiles` runs it over them)."""
    for job in range(first, last):
        n = job // doppler.size
        k = job - n * doppler.size
        d = doppler[k]
        out[n, k, 0], out[n, k, 1], out[n, k, 2] = _clamped_integral(
            coefficients[n, 0] / (d * d), coefficients[n, 1] / d, coefficients[n, 2], domain[0] * d, domain[1] * d,
            cmfs, cumulative, gauss_nodes, gauss_weights, steepness_per_step, max_subdivision,
        )  # fmt: skip


@numba.njit(**CALLABLE)
def _integrate_many(coefficients, lows, highs, cmfs, cumulative, gauss_nodes, gauss_weights, steepness_per_step,
                    max_subdivision, out):  # fmt: skip
    """out[e] = :func:`_clamped_integral` of shifted coefficients e over [lows[e], highs[e]]."""
    for e in range(coefficients.shape[0]):
        out[e, 0], out[e, 1], out[e, 2] = _clamped_integral(
            coefficients[e, 0], coefficients[e, 1], coefficients[e, 2], lows[e], highs[e],
            cmfs, cumulative, gauss_nodes, gauss_weights, steepness_per_step, max_subdivision,
        )  # fmt: skip


@numba.njit(**INTERNAL)
def _clamped_integral(c0, c1, c2, low, high, cmfs, cumulative, gauss_nodes, gauss_weights, steepness_per_step,
                      max_subdivision):  # fmt: skip
    """∫ S(x(clamp(λ, low, high))) cmf(λ) dλ over 360–830 nm, x = (c0 λ + c1) λ + c2: the shifted
    spectrum of a colour whose polynomial holds over [low, high] (the domain times D) and is constant
    beyond. The constant ends are their value times the CMF's integral (exact: the CMFs are linear
    between the 1 nm nodes); the rest by the 3-point Gauss–Legendre rule on each 1 nm interval's part
    inside [low, high], split into 2^j equal parts where the spectrum is steep, so that neither end
    of the domain falls inside a rule's interval (a kink there costs 5e-6 relative)."""
    first = _CMF_FIRST_NM
    last = first + cmfs.shape[0] - 1.0
    start = min(max(low, first), last)
    stop = min(max(high, first), last)
    sx = 0.0
    sy = 0.0
    sz = 0.0
    if low > first:
        level = _sigmoid_scalar((c0 * low + c1) * low + c2)
        ex, ey, ez = cumulative_cmf_scalar(start, cmfs, cumulative)
        sx += level * ex
        sy += level * ey
        sz += level * ez
    if high < last:
        level = _sigmoid_scalar((c0 * high + c1) * high + c2)
        ex, ey, ez = cumulative_cmf_scalar(stop, cmfs, cumulative)
        n = cumulative.shape[0] - 1
        sx += level * (cumulative[n, 0] - ex)
        sy += level * (cumulative[n, 1] - ey)
        sz += level * (cumulative[n, 2] - ez)
    if not (stop > start):
        return sx, sy, sz
    # Sub-intervals per nm from the spectrum's steepness, a power of two.
    disc = c1 * c1 - 4.0 * c0 * c2
    steep = math.sqrt(max(disc, 0.0)) + math.sqrt(abs(c0))
    wanted = min(max(steep / steepness_per_step, 1.0), max_subdivision)
    parts = 1
    while parts < wanted:
        parts *= 2
    vertex = -c1 / (2.0 * c0) if c0 != 0.0 else -1.0
    for i in range(int(start - first), min(int(math.ceil(stop - first)), cmfs.shape[0] - 1)):
        node = first + i
        a = max(node, start)
        b = min(node + 1.0, stop)
        if not (b > a):
            continue
        xa = (c0 * a + c1) * a + c2
        xb = (c0 * b + c1) * b + c2
        # Far from x's roots the sigmoid is 0 or 1 to 1/(4x²): the part's integral is then that
        # constant times the linear CMF's (exact), with no subdivision.
        smallest = min(abs(xa), abs(xb))
        if xa * xb <= 0.0:
            smallest = 0.0
        elif a < vertex < b:
            xv = (c0 * vertex + c1) * vertex + c2
            smallest = 0.0 if xv * xa <= 0.0 else min(smallest, abs(xv))
        ta = a - node
        tb = b - node
        if smallest > _CONSTANT_SIGMOID_X:
            # The linear CMF's integral over the part is its length times its value at the middle.
            level = (b - a) * (1.0 if xa > 0.0 else 0.0)
            middle = 0.5 * (ta + tb)
            sx += level * (cmfs[i, 0] + middle * (cmfs[i + 1, 0] - cmfs[i, 0]))
            sy += level * (cmfs[i, 1] + middle * (cmfs[i + 1, 1] - cmfs[i, 1]))
            sz += level * (cmfs[i, 2] + middle * (cmfs[i + 1, 2] - cmfs[i, 2]))
            continue
        h = (tb - ta) / parts
        for p in range(parts):
            for q in range(3):
                t = ta + (p + 0.5 * (1.0 + gauss_nodes[q])) * h
                lam = node + t
                w = 0.5 * h * gauss_weights[q] * _sigmoid_scalar((c0 * lam + c1) * lam + c2)
                sx += w * (cmfs[i, 0] + t * (cmfs[i + 1, 0] - cmfs[i, 0]))
                sy += w * (cmfs[i, 1] + t * (cmfs[i + 1, 1] - cmfs[i, 1]))
                sz += w * (cmfs[i, 2] + t * (cmfs[i + 1, 2] - cmfs[i, 2]))
    return sx, sy, sz


@numba.njit(**INTERNAL)
def _sigmoid_scalar(x):
    """S(x) of one x for the compiled table builder, with no branches (a select) and one division."""
    # S = (r + x)/(2r) with r = √(1 + x²); for x < 0 the same value as 1/(2r(r − x)), with no
    # cancellation (r² − x² = 1). Beyond |x| = 1e150, r is |x| (x² would overflow).
    r = math.sqrt(1.0 + x * x) if abs(x) < 1e150 else abs(x)
    a = r + abs(x)
    return 0.5 * a / r if x >= 0.0 else 0.5 / (r * a)


def _sigmoid(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """S(x) without validation; NaN-free for any non-NaN x (±∞ included)."""
    root = np.hypot(1.0, x)
    with np.errstate(over="ignore", invalid="ignore"):
        negative = 0.5 / root / (root - np.minimum(x, 0.0))  # x → −∞: 0.5/∞/∞ = 0
        positive = 0.5 + 0.5 * (np.maximum(x, 0.0) / root)  # x = +∞: ∞/∞ is NaN, fixed below
    positive = np.where(np.isposinf(x), 1.0, positive)
    return np.where(x >= 0.0, positive, negative)


def _polynomial(c: NDArray[np.float64], wavelengths: NDArray[np.float64]) -> NDArray[np.float64]:
    """x = (c0 λ + c1) λ + c2 (Horner), ±∞ on overflow rather than a warning."""
    with np.errstate(over="ignore", invalid="ignore"):
        x = (c[..., 0] * wavelengths + c[..., 1]) * wavelengths + c[..., 2]
    # ∞ − ∞ (only for coefficients near the float64 limit) would be NaN; its sign is c0's.
    return np.where(np.isnan(x), np.copysign(np.inf, c[..., 0]), x)


@functools.cache
def _cumulative() -> NDArray[np.float64]:
    """The CMFs' integrals from 360 nm at the 1 nm nodes (471, 3), exact for their linear interpolant."""
    wavelengths, _ = cmf_table()
    table = np.ascontiguousarray(cumulative_cmf(wavelengths))
    table.flags.writeable = False
    return table


def _integrate(c: NDArray[np.float64], doppler: NDArray[np.float64]) -> NDArray[np.float64]:
    """∫ S(x(clamp(λ, D·domain)); c) cmf(λ) dλ (nm) over 360–830 nm for shifted coefficients (E, 3)
    and their Doppler factors (E,) (:func:`_clamped_integral`); shape (E, 3)."""
    _, cmfs = cmf_table()
    out = np.empty((c.shape[0], 3))
    _integrate_many(np.ascontiguousarray(c), SIGMOID_DOMAIN_NM[0] * doppler, SIGMOID_DOMAIN_NM[1] * doppler,
                    np.ascontiguousarray(cmfs), _cumulative(), _GAUSS_NODES, _GAUSS_WEIGHTS, _STEEPNESS_PER_STEP,
                    _MAX_SUBDIVISION, out)  # fmt: skip
    return out


def _cell(u: NDArray[np.float64], resolution: int) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """Lower node index (0…R−2) and fraction in [0, 1] of u ∈ [0, 1] on the uniform node grid."""
    position = np.clip(u, 0.0, 1.0) * (resolution - 1)
    index = np.minimum(np.floor(position), resolution - 2).astype(np.intp)
    return index, position - index


def _as_real(values: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.asarray(values)
    if array.dtype.kind not in "biuf":
        raise TypeError(f"{name} must hold real numbers, got dtype {array.dtype}")
    return array.astype(np.float64, copy=False)


def _require_finite(array: NDArray[np.float64], name: str) -> None:
    if not np.all(np.isfinite(array)):
        bad = float(array[~np.isfinite(array)].ravel()[0])
        raise ValueError(f"{name} must be finite, got {bad!r}")


def _as_coefficients(values: ArrayLike) -> NDArray[np.float64]:
    c = _as_real(values, "coefficients")
    if c.ndim == 0 or c.shape[-1] != 3:
        raise ValueError(f"coefficients must have shape (..., 3) (c0, c1, c2), got shape {c.shape}")
    _require_finite(c, "coefficients")
    return c


def _as_rgb(values: ArrayLike) -> NDArray[np.float64]:
    rgb = _as_real(values, "rgb")
    if rgb.ndim == 0 or rgb.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {rgb.shape}")
    _require_finite(rgb, "rgb")
    return rgb


def _as_doppler(values: ArrayLike) -> NDArray[np.float64]:
    d = _as_real(values, "doppler_factor")
    _require_finite(d, "doppler_factor")
    if np.any(d <= 0.0):
        raise ValueError(f"doppler_factor must be > 0 (λ_observed/λ_rest), got {float(d[d <= 0.0].ravel()[0])!r}")
    return d

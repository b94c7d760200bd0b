"""CIE 1931 2° colour-matching functions: the table, interpolation, cumulative integral, spectrum → XYZ.

The colour-matching functions x̄(λ), ȳ(λ), z̄(λ) of the CIE 1931 2° standard observer, tabulated at
every nanometre from 360 to 830 nm, are the bridge between a spectrum and CIE XYZ (docs/design.md §4). The
table ships as package data (``terrell/colour/data/cie1931_2deg_1nm.csv``, written from
colour-science by ``tools/make_colour_tables.py``, with its provenance in the file's header);
colour-science itself is never imported here, so it stays off the render path.

Between the tabulated wavelengths the functions are taken as linear (the piecewise-linear interpolant
of the table) and outside [360, 830] nm as zero. :func:`cumulative_cmf` is the exact integral of that
same interpolant, which is what the dominant-wavelength model's closed form needs after a Doppler
shift, XYZ' = D⁻⁴ s·cmf(D λ_d) + D⁻⁵ w·[C(D λ_max) − C(D λ_min)], with no integration loop.

Normalisation: the values are those of the CIE table (ȳ = 1 at 555 nm) and nothing here rescales
them — there is no k factor. The XYZ of a spectrum is the plain integral ∫ S(λ) cmf(λ) dλ with λ in
nm, so an equal-energy spectrum of value 1 has Y = ∫ȳ dλ ≈ 106.857 (the trapezoid sum of the table).
Dividing by the Y of a chosen white gives the usual relative XYZ with white Y = 1.

References
----------
- CIE 015:2018, *Colorimetry*, 4th edition, Commission Internationale de l'Éclairage (the 1931
  standard observer and its tables, and tristimulus values as integrals against them).
- docs/design.md §4, "Colour" (the 1 nm table from colour-science as package data, the closed form with
  the cumulative integral C).
"""

from __future__ import annotations

import functools
from importlib import resources

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.constants import CMF_RANGE_NM

__all__ = ["cmf_table", "cmf", "cumulative_cmf", "spectrum_to_xyz", "check_increasing"]

#: The package-data file holding the table, inside ``terrell/colour/data``.
_TABLE_FILE = "cie1931_2deg_1nm.csv"
#: Its CSV header row, after the ``#`` provenance lines.
_HEADER_ROW = "wavelength_nm,x_bar,y_bar,z_bar"
#: First and last tabulated wavelengths (nm); the step is 1 nm.
_FIRST_NM, _LAST_NM = (int(nm) for nm in CMF_RANGE_NM)
_SAMPLES = _LAST_NM - _FIRST_NM + 1


@functools.cache
def cmf_table() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The CIE 1931 2° colour-matching-function table, 360–830 nm at 1 nm.

    Read once from the package data and cached; every call returns the same read-only arrays.

    Returns
    -------
    wavelengths_nm : ndarray, shape (471,), float64, read-only
        360, 361, …, 830 (nm).
    cmfs : ndarray, shape (471, 3), float64, read-only
        Columns x̄, ȳ, z̄ (dimensionless, as tabulated by the CIE: ȳ = 1 at 555 nm).

    Raises
    ------
    RuntimeError
        If the installed table is missing or malformed (a broken installation).
    """
    text = resources.files("terrell.colour").joinpath("data").joinpath(_TABLE_FILE).read_text(encoding="utf-8")
    return _parse_table(text)


def cmf(wavelength_nm: ArrayLike) -> NDArray[np.float64]:
    """x̄, ȳ, z̄ at arbitrary wavelengths, by linear interpolation of the 1 nm table.

    Parameters
    ----------
    wavelength_nm : array_like, shape (...)
        Wavelengths in nm; any finite value. Outside [360, 830] nm the functions are zero; the end
        points 360 and 830 nm themselves take the tabulated values.

    Returns
    -------
    ndarray, shape (..., 3), float64
        x̄, ȳ, z̄ (dimensionless, table normalisation) along the last axis.

    Raises
    ------
    TypeError
        If the wavelengths are not real numbers.
    ValueError
        If a wavelength is not finite.
    """
    wavelengths = _as_wavelengths(wavelength_nm, "wavelength_nm")
    _, table = cmf_table()
    index, fraction, inside = _locate(wavelengths)
    fraction = fraction[..., np.newaxis]
    # (1 − t)·v_i + t·v_{i+1} is exact at both nodes (t = 0 and t = 1), so tabulated wavelengths,
    # 830 nm included, return the table's numbers unchanged.
    values = (1.0 - fraction) * table[index] + fraction * table[index + 1]
    return np.where(inside[..., np.newaxis], values, 0.0)


def cumulative_cmf(wavelength_nm: ArrayLike) -> NDArray[np.float64]:
    """C(λ) = ∫ from 360 nm to λ of cmf(λ') dλ', exactly, for the piecewise-linear :func:`cmf`.

    On each 1 nm interval the interpolant is linear, so its integral is a quadratic in λ; at the
    nodes C is the trapezoid sum of the table. C is 0 below 360 nm, constant (the total ∫cmf dλ)
    above 830 nm and continuous everywhere; C(b) − C(a) is the integral of :func:`cmf` over [a, b].

    Parameters
    ----------
    wavelength_nm : array_like, shape (...)
        Upper limits of integration in nm; any finite value.

    Returns
    -------
    ndarray, shape (..., 3), float64
        ∫x̄, ∫ȳ, ∫z̄ along the last axis, in nm (the functions are dimensionless). C(830 nm) is
        about (106.865, 106.857, 106.892).

    Raises
    ------
    TypeError
        If the wavelengths are not real numbers.
    ValueError
        If a wavelength is not finite.
    """
    wavelengths = _as_wavelengths(wavelength_nm, "wavelength_nm")
    _, table = cmf_table()
    nodes = _cumulative_nodes()
    index, fraction, _ = _locate(wavelengths)
    t = fraction[..., np.newaxis]
    start = table[index]
    partial = nodes[index] + t * start + (0.5 * t * t) * (table[index + 1] - start)
    total = nodes[-1]
    below = (wavelengths < _FIRST_NM)[..., np.newaxis]
    # λ ≥ 830 takes the stored total, so C(830) is exactly the node value, not a re-rounded one.
    beyond = (wavelengths >= _LAST_NM)[..., np.newaxis]
    result = np.where(beyond, total, partial)
    return np.where(below, 0.0, result)


def spectrum_to_xyz(wavelengths_nm: ArrayLike, spectral_values: ArrayLike) -> NDArray[np.float64]:
    """CIE XYZ of sampled spectra: trapezoid rule on the given samples against interpolated CMFs.

    XYZ = Σᵢ wᵢ S(λᵢ) cmf(λᵢ), with wᵢ the trapezoid weights of the sample wavelengths, i.e. the
    trapezoid integral of S·cmf over [λ₀, λ_{N−1}] with the CMFs linearly interpolated (and zero
    outside 360–830 nm) at the samples. The spectrum is not extended beyond its first and last
    samples.

    Normalisation: none is applied (no k factor). XYZ is in the units of ``spectral_values`` times
    nm, on the table's scale: an equal-energy spectrum of value 1 sampled at 360, 361, …, 830 nm gives
    Y = ∫ȳ dλ ≈ 106.857. Divide by the Y of a reference white to get white Y = 1.

    Parameters
    ----------
    wavelengths_nm : array_like, shape (N,)
        Sample wavelengths in nm, finite and strictly increasing, N ≥ 2. They need not be uniform
        nor lie within 360–830 nm.
    spectral_values : array_like, shape (..., N)
        Spectral values at those wavelengths along the last axis (any units per nm, e.g. spectral
        radiance); finite. Leading axes are independent spectra (e.g. the pixels of an N-band image).

    Returns
    -------
    ndarray, shape (..., 3), float64
        X, Y, Z along the last axis.

    Raises
    ------
    TypeError
        If either input does not hold real numbers.
    ValueError
        If the wavelengths are not a finite, strictly increasing 1-D array of at least 2 samples,
        the spectral values' last axis does not match them, or a spectral value is not finite.
    """
    wavelengths = _as_wavelengths(wavelengths_nm, "wavelengths_nm")
    if wavelengths.ndim != 1 or wavelengths.size < 2:
        raise ValueError(f"wavelengths_nm must be a 1-D array of at least 2 samples, got shape {wavelengths.shape}")
    check_increasing(wavelengths, "wavelengths_nm")
    steps = np.diff(wavelengths)
    values = np.asarray(spectral_values)
    if values.dtype.kind not in "biuf":
        raise TypeError(f"spectral_values must hold real numbers, got dtype {values.dtype}")
    if values.ndim == 0 or values.shape[-1] != wavelengths.size:
        raise ValueError(
            f"spectral_values must have shape (..., {wavelengths.size}) to match wavelengths_nm, "
            f"got shape {values.shape}"
        )
    values = values.astype(np.float64, copy=False)
    if not np.all(np.isfinite(values)):
        raise ValueError("spectral_values must be finite, got NaN or infinity")
    weights = np.zeros(wavelengths.size)
    weights[:-1] += 0.5 * steps
    weights[1:] += 0.5 * steps
    # (..., N) @ (N, 3): one matrix product for any number of spectra.
    return values @ (weights[:, np.newaxis] * cmf(wavelengths))


def check_increasing(wavelengths: NDArray[np.float64], name: str) -> None:
    """Raise ValueError naming the first pair of ``wavelengths`` (1-D) that is not strictly increasing."""
    steps = np.diff(wavelengths)
    if not np.all(steps > 0.0):
        first = int(np.flatnonzero(~(steps > 0.0))[0])
        raise ValueError(
            f"{name} must be strictly increasing, got "
            f"{float(wavelengths[first])!r} then {float(wavelengths[first + 1])!r} at index {first}"
        )


# --- private helpers --------------------------------------------------------------------------------


def _parse_table(text: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The table's (wavelengths, cmfs) from the CSV text, checked and read-only."""
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if not lines or lines[0] != _HEADER_ROW:
        got = lines[0] if lines else "nothing"
        raise RuntimeError(
            f"colour-matching table {_TABLE_FILE} must start with {_HEADER_ROW!r}, got {got!r}; "
            "the installation is broken (regenerate with tools/make_colour_tables.py)"
        )
    try:
        rows = np.array([[float(field) for field in line.split(",")] for line in lines[1:]])
    except ValueError as error:
        raise RuntimeError(f"colour-matching table {_TABLE_FILE} holds a non-number: {error}") from error
    expected = np.arange(_FIRST_NM, _LAST_NM + 1, dtype=np.float64)
    if rows.shape != (_SAMPLES, 4) or not np.array_equal(rows[:, 0], expected):
        raise RuntimeError(
            f"colour-matching table {_TABLE_FILE} must have {_SAMPLES} rows of 4 numbers at "
            f"{_FIRST_NM}..{_LAST_NM} nm in 1 nm steps, got shape {rows.shape}"
        )
    if not np.all(np.isfinite(rows)):
        raise RuntimeError(f"colour-matching table {_TABLE_FILE} holds a non-finite value")
    wavelengths = np.ascontiguousarray(rows[:, 0])
    cmfs = np.ascontiguousarray(rows[:, 1:])
    wavelengths.flags.writeable = False
    cmfs.flags.writeable = False
    return wavelengths, cmfs


@functools.cache
def _cumulative_nodes() -> NDArray[np.float64]:
    """C at the 471 nodes, shape (471, 3): 0 at 360 nm, then the running trapezoid sum (1 nm steps)."""
    _, table = cmf_table()
    nodes = np.zeros_like(table)
    np.cumsum(0.5 * (table[:-1] + table[1:]), axis=0, out=nodes[1:])
    nodes.flags.writeable = False
    return nodes


def _locate(
    wavelengths: NDArray[np.float64],
) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.bool_]]:
    """Interval index i (0…469), fraction t in [0, 1] within it, and whether λ is in [360, 830].

    λ = 360 + i + t on the table's 1 nm grid; outside the table i and t are clipped to the nearest
    end so that the indices are always valid (callers mask those results).
    """
    offset = np.clip(wavelengths - _FIRST_NM, 0.0, float(_SAMPLES - 1))
    index = np.minimum(np.floor(offset), _SAMPLES - 2).astype(np.intp)
    fraction = offset - index
    inside = (wavelengths >= _FIRST_NM) & (wavelengths <= _LAST_NM)
    return index, fraction, inside


def _as_wavelengths(values: ArrayLike, name: str) -> NDArray[np.float64]:
    """Wavelengths as a finite float64 array, or a TypeError/ValueError naming them."""
    array = np.asarray(values)
    if array.dtype.kind not in "iuf":
        raise TypeError(f"{name} must hold real numbers (nm), got dtype {array.dtype}")
    array = array.astype(np.float64, copy=False)
    if not np.all(np.isfinite(array)):
        bad = float(array[~np.isfinite(array)].ravel()[0])
        raise ValueError(f"{name} must be finite (nm), got {bad!r}")
    return array

"""Spectral panoramas as multi-channel OpenEXR, in the layout of Fichet, Pacanowski & Wilkie (2021).

A spectral panorama is an (H, W, N) array of spectral radiance sampled at N wavelengths. On disk it
is a single-part, scanline OpenEXR file with one channel per wavelength, following the emissive,
unpolarised case of *An OpenEXR Layout for Spectral Images* (reference below):

Channel names
    Each band is a channel named ``S0.<value><unit>``: ``S0`` is the first Stokes component (total
    radiance; it is the layer name, hence the dot), ``<value>`` a positive decimal number written
    with a **comma** as decimal separator (a dot would start a new OpenEXR layer), optionally
    followed by a power-of-ten exponent (``e`` or ``E``, optional sign, digits), and ``<unit>`` an
    optional SI prefix (``Y Z E P T G M k h da d c m u n p``) followed by ``m`` (a wavelength) or
    ``Hz`` (a frequency). The layout's reference implementation matches names with the regular
    expression::

        ^(S[0-3])\\.(\\d*,?\\d*([Ee][+-]?\\d+)?)(Y|Z|E|P|T|G|M|k|h|da|d|c|m|u|n|p)?(m|Hz)$

    and writes ``S0.`` + C's ``%f`` of the wavelength in nm with the dot replaced by a comma, e.g.
    ``S0.550,000000nm``. terrell writes exactly that form (six decimals, so wavelengths are stored
    to 1e-6 nm) and reads every form the expression allows, for instance ``S0.550nm``,
    ``S0.380,5nm``, ``S0.0,55um``, ``S0.5,5e2nm`` or ``S0.545THz`` (frequencies are converted with
    c = 299 792 458 m/s). As a small extension, ``µm``/``μm`` (micro sign or Greek mu) is read like
    ``um``. The number must contain at least one digit and the wavelength must be positive and
    finite; a channel whose name starts with ``S0.`` but breaks these rules (``S0.550.5nm``,
    ``S0.550``, ``S0.R``) makes the file unreadable rather than being skipped silently.
Other channels
    ``R``, ``G``, ``B``, ``A``, the polarisation components ``S1.``–``S3.``, reflectance ``T.``
    channels and anything else are ignored on reading (the layout recommends an RGB preview
    alongside the spectral channels; terrell does not write one).
Samples
    HALF, FLOAT or UINT channels are read as float32; terrell writes FLOAT (float32) with ZIP
    compression. Values are spectral radiance per nanometre of wavelength, W·m⁻²·sr⁻¹·nm⁻¹ in
    absolute terms, or any relative scale the caller keeps consistently; they must be finite and
    ≥ 0.
Attributes
    terrell writes ``spectralLayoutVersion`` = ``"1.0"`` and ``emissiveUnits`` = ``"W.m^-2.sr^-1"``
    (the emissive-units string of the layout). Neither is required on reading, and no attribute
    changes how the pixels are read.

Bands are returned sorted by increasing wavelength whatever the channel order in the file (OpenEXR
itself sorts channels by name, which puts ``S0.1000nm`` before ``S0.400nm``). Anything that cannot
be read raises :class:`terrell.errors.InputError` with one line naming the file; no OpenEXR
traceback escapes. Every write goes through :func:`terrell.io.atomic.atomic_path`, so a failed
write leaves neither a partial file nor a temporary behind.

References
----------
- A. Fichet, R. Pacanowski, A. Wilkie, "An OpenEXR Layout for Spectral Images", *Journal of Computer
  Graphics Techniques* 10(3), 1–18, 2021. https://jcgt.org/published/0010/03/01/ ; reference code
  (channel-name expression, ``%f`` channel names): https://github.com/afichet/spectral-exr
- OpenEXR file layout, channel and layer naming: https://openexr.com/en/latest/
- BIPM, *The International System of Units (SI)*, 9th ed. (2019): SI prefixes; c = 299 792 458 m/s.
"""

from __future__ import annotations

import decimal
import itertools
import os
import re
from pathlib import Path

import numpy as np
import OpenEXR
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import check_increasing
from terrell.constants import SPEED_OF_LIGHT_M_S
from terrell.errors import InputError, OutputError
from terrell.io._files import as_path, check_input_file, file_problem, names_text
from terrell.io.atomic import atomic_path
from terrell.io.exr import open_exr_header, read_exr_channels, write_exr_channels

__all__ = [
    "EMISSIVE_UNITS",
    "SPECTRAL_LAYOUT_VERSION",
    "is_spectral_exr",
    "parse_spectral_channel_name",
    "read_spectral_exr",
    "spectral_channel_name",
    "write_spectral_exr",
]

#: Value of the ``spectralLayoutVersion`` attribute terrell writes (Fichet et al. 2021).
SPECTRAL_LAYOUT_VERSION = "1.0"

#: Value of the ``emissiveUnits`` attribute terrell writes: the layout's string for radiance; the
#: samples are radiance per nm of wavelength.
EMISSIVE_UNITS = "W.m^-2.sr^-1"


def spectral_channel_name(wavelength_nm: float) -> str:
    """The OpenEXR channel name of the emissive band at a wavelength, as terrell writes it.

    Parameters
    ----------
    wavelength_nm : float
        Wavelength in nm; finite and positive.

    Returns
    -------
    str
        ``"S0."`` + the wavelength with six decimals and a comma as decimal separator + ``"nm"``,
        e.g. ``spectral_channel_name(550)`` is ``"S0.550,000000nm"`` and ``380.5`` gives
        ``"S0.380,500000nm"`` (the wavelength is rounded to 1e-6 nm).

    Raises
    ------
    TypeError
        If ``wavelength_nm`` is not a real number (bool included).
    ValueError
        If it is not finite, not positive, or rounds to 0 at six decimals.
    """
    if isinstance(wavelength_nm, (bool, np.bool_)) or not isinstance(
        wavelength_nm, (int, float, np.integer, np.floating)
    ):
        raise TypeError(f"wavelength_nm must be a real number, got {type(wavelength_nm).__name__}")
    value = float(wavelength_nm)
    if not (np.isfinite(value) and value > 0.0):
        raise ValueError(f"wavelength_nm must be finite and positive, got {value!r}")
    number = f"{value:.6f}"
    if float(number) == 0.0:
        raise ValueError(f"wavelength_nm {value!r} is too small to be written with six decimals in nm")
    return f"{_EMISSIVE_PREFIX}{number.replace('.', ',')}nm"


def parse_spectral_channel_name(name: str) -> float | None:
    """The wavelength in nm of an emissive ``S0.`` channel name, or None for any other channel.

    Parameters
    ----------
    name : str
        An OpenEXR channel name.

    Returns
    -------
    float or None
        The wavelength in nm (frequencies converted with c = 299 792 458 m/s; the conversion is
        done in decimal arithmetic, so ``S0.0,55um`` gives exactly 550.0), or None if ``name`` does
        not start with ``S0.`` (``R``, ``A``, ``S1.550nm``, ``T.550nm``, ...).

    Raises
    ------
    TypeError
        If ``name`` is not a str.
    ValueError
        If ``name`` starts with ``S0.`` but the rest is not ``<number><prefix><m|Hz>`` as described
        in the module docstring, or gives a wavelength that is zero or not finite.
    """
    if not isinstance(name, str):
        raise TypeError(f"channel name must be a str, got {type(name).__name__}")
    if not name.startswith(_EMISSIVE_PREFIX):
        return None
    match = _QUANTITY.fullmatch(name, len(_EMISSIVE_PREFIX))
    if match is None:
        hint = " (the decimal separator is a comma)" if "." in name[len(_EMISSIVE_PREFIX) :] else ""
        raise ValueError(
            f"malformed spectral channel name {name!r}: expected 'S0.<number><unit>' with a unit "
            f"such as nm, um or THz, e.g. 'S0.550,000000nm'{hint}"
        )
    mantissa, exponent, prefix, unit = match.group("mantissa", "exponent", "prefix", "unit")
    wavelength = _to_nanometres(mantissa.replace(",", "."), exponent or "", prefix or "", unit)
    if not (np.isfinite(wavelength) and wavelength > 0.0):
        raise ValueError(
            f"invalid spectral channel name {name!r}: the wavelength must be positive and finite, got {wavelength!r} nm"
        )
    return wavelength


def is_spectral_exr(path: str | os.PathLike[str]) -> bool:
    """Whether a file is an OpenEXR image with at least one emissive spectral (``S0.``) channel.

    Only the header is read. The test is on the name prefix alone, so a file with a malformed
    ``S0.`` channel counts as spectral, and :func:`read_spectral_exr` then says what is wrong.

    Parameters
    ----------
    path : str or os.PathLike
        Any path; the extension is not looked at.

    Returns
    -------
    bool
        True if the file's header can be read and lists a channel whose name starts with ``S0.``;
        False otherwise (including a missing, unreadable or non-EXR file, or an RGB EXR).

    Raises
    ------
    TypeError
        If ``path`` is not a str or path-like object.
    """
    file = as_path(path)
    if file_problem(file) is not None:
        return False
    try:
        # OpenEXR prints its errors on stderr and stdout: kept off the terminal.
        with open_exr_header(file) as exr:
            names = _channel_names(exr)
    except Exception:  # OpenEXR raises RuntimeError, ValueError and others for bad files
        return False
    return any(name.startswith(_EMISSIVE_PREFIX) for name in names)


def read_spectral_exr(
    path: str | os.PathLike[str],
) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """Read a spectral panorama from an OpenEXR file in the Fichet et al. (2021) layout.

    Parameters
    ----------
    path : str or os.PathLike
        An OpenEXR file (recognised by its content, whatever its extension) with emissive ``S0.``
        channels named as described in the module docstring.

    Returns
    -------
    bands : ndarray, shape (H, W, N), float32, C-contiguous
        Spectral radiance per nm (the file's scale: W·m⁻²·sr⁻¹·nm⁻¹ for an absolute file), band
        ``i`` at ``wavelengths_nm[i]``, rows top to bottom. All values are finite and ≥ 0; N ≥ 2.
    wavelengths_nm : ndarray, shape (N,), float64
        The bands' wavelengths in nm, strictly increasing.

    Raises
    ------
    InputError
        If the file is missing, a directory, empty, not a valid OpenEXR image, has no ``S0.``
        channels or only one, has a malformed ``S0.`` channel name, two channels at the same
        wavelength, subsampled spectral channels, or NaN, infinite or negative samples; the
        one-line message names the file.
    TypeError
        If ``path`` is not a str or path-like object.
    """
    file = as_path(path)
    check_input_file(file, None)
    try:
        _, planes = read_exr_channels(file)
    except MemoryError:
        raise InputError(f"cannot read '{file}': not enough memory to decode it") from None

    spectral = _spectral_channels(file, planes)
    names = [name for _, name in spectral]
    wavelengths = np.array([wavelength for wavelength, _ in spectral], dtype=np.float64)

    shapes = {np.shape(planes[name]) for name in names}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise InputError(f"cannot read '{file}': subsampled or non-image spectral channels are not supported")
    height, width = next(iter(shapes))
    try:
        bands = np.empty((height, width, len(names)), dtype=np.float32)
    except MemoryError:
        raise InputError(
            f"cannot read '{file}': not enough memory for its {width}x{height}x{len(names)} samples"
        ) from None
    try:
        # HALF and FLOAT are converted exactly; UINT (unusual for radiance) is taken as a value.
        for index, name in enumerate(names):
            bands[:, :, index] = np.asarray(planes[name], dtype=np.float32)
    except (TypeError, ValueError):
        raise InputError(f"cannot read '{file}': unsupported OpenEXR pixel data") from None
    _check_samples(file, bands, names)
    return bands, wavelengths


def write_spectral_exr(path: str | os.PathLike[str], bands: ArrayLike, wavelengths_nm: ArrayLike) -> None:
    """Write a spectral panorama, atomically, as OpenEXR in the Fichet et al. (2021) layout.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its extension must be ``.exr`` (any letter case). The directory must exist. An
        existing file is replaced only once the new one is complete.
    bands : array_like, shape (H, W, N), float
        Spectral radiance per nm (W·m⁻²·sr⁻¹·nm⁻¹, or a consistent relative scale), band ``i`` at
        ``wavelengths_nm[i]``, rows top to bottom; H, W ≥ 1 and N ≥ 2. Stored as float32, unclamped;
        values must be finite and ≥ 0 (after the cast to float32).
    wavelengths_nm : array_like, shape (N,)
        Wavelengths in nm: finite, positive and strictly increasing. Each becomes a channel named by
        :func:`spectral_channel_name` (six decimals), so they are stored rounded to 1e-6 nm and must
        stay distinct after that rounding.

    Raises
    ------
    OutputError
        If the extension is not ``.exr``, the directory is missing or not writable, or OpenEXR fails
        to write (one-line message naming the file).
    TypeError
        If ``bands`` is not a float array or ``wavelengths_nm`` does not hold real numbers.
    ValueError
        If the shapes are wrong or do not match, the wavelengths are not finite, positive and
        strictly increasing (or two round to the same channel name), or a value is NaN, infinite,
        beyond float32 or negative.
    """
    file = as_path(path)
    extension = file.suffix.lower()
    if extension != ".exr":
        what = f"unsupported extension '{file.suffix}'" if file.suffix else "no file extension"
        raise OutputError(f"cannot write '{file}': {what} (a spectral image must be .exr)")
    # Validate and convert before touching the disk, so a bad argument leaves nothing behind.
    pixels = _prepare_bands(np.asarray(bands))
    names = _channel_names_for(wavelengths_nm, pixels.shape[2])
    channels = {name: np.ascontiguousarray(pixels[:, :, i]) for i, name in enumerate(names)}
    attributes = {"spectralLayoutVersion": SPECTRAL_LAYOUT_VERSION, "emissiveUnits": EMISSIVE_UNITS}
    with atomic_path(file) as temporary:
        write_exr_channels(temporary, file, channels, attributes)


# --- private --------------------------------------------------------------------------------------

#: Layer name of the emissive, unpolarised Stokes component, with OpenEXR's layer separator.
_EMISSIVE_PREFIX = "S0."

#: ``<number><SI prefix><unit>`` after the layer prefix: the layout's expression, except that the
#: number needs at least one digit (the layout's ``\d*,?\d*`` also matches "" and ","), and ``µ``
#: (U+00B5) or ``μ`` (U+03BC) is accepted for micro. The prefix alternatives are tried in order, so
#: "dam" is deca-metres and "mm" milli-metres, as in the layout.
_QUANTITY = re.compile(
    r"(?P<mantissa>[0-9]+(?:,[0-9]*)?|,[0-9]+)"
    r"(?P<exponent>[Ee][+-]?[0-9]+)?"
    r"(?P<prefix>Y|Z|E|P|T|G|M|k|h|da|d|c|m|u|\u00b5|\u03bc|n|p)?"
    r"(?P<unit>m|Hz)"
)

#: Power of ten of each SI prefix the layout allows (micro also as the micro sign and Greek mu).
_SI_PREFIX_EXPONENTS = {
    "Y": 24, "Z": 21, "E": 18, "P": 15, "T": 12, "G": 9, "M": 6, "k": 3, "h": 2, "da": 1, "": 0,
    "d": -1, "c": -2, "m": -3, "u": -6, "\u00b5": -6, "\u03bc": -6, "n": -9, "p": -12,
}  # fmt: skip

#: Speed of light in vacuum, m/s (:data:`terrell.constants.SPEED_OF_LIGHT_M_S`), as a Decimal: a whole
#: number by the SI definition of the metre, so its int is exact.
_SPEED_OF_LIGHT = decimal.Decimal(int(SPEED_OF_LIGHT_M_S))

#: Decimal arithmetic for unit conversion, with every trap off: enough digits that the final float
#: is correctly rounded for any name a writer produces, and an absurd exponent or 0 Hz gives
#: Infinity or 0 (which the caller reports) instead of raising.
_DECIMAL_CONTEXT = decimal.Context(prec=40, Emin=-999_999, Emax=999_999, traps=[])


def _to_nanometres(mantissa: str, exponent: str, prefix: str, unit: str) -> float:
    """A ``<mantissa><exponent><prefix><unit>`` quantity as a wavelength in nm (inf/0 if absurd)."""
    # Decimal, not float: "0,55um" must give exactly 550 nm, as "550nm" does, or the two spellings
    # of one wavelength would differ by an ulp.
    number = _DECIMAL_CONTEXT.create_decimal(mantissa + exponent)
    metres_or_hertz = number.scaleb(_SI_PREFIX_EXPONENTS[prefix], _DECIMAL_CONTEXT)
    if unit == "Hz":
        metres_or_hertz = _DECIMAL_CONTEXT.divide(_SPEED_OF_LIGHT, metres_or_hertz)
    return float(metres_or_hertz.scaleb(9, _DECIMAL_CONTEXT))


def _channel_names(exr: OpenEXR.File) -> list[str]:
    """Channel names from an OpenEXR file opened with ``header_only=True`` (or not)."""
    listed = exr.header().get("channels")
    if listed is not None:
        return [channel.name for channel in listed]
    return list(exr.channels())


def _spectral_channels(file: Path, planes: dict[str, object]) -> list[tuple[float, str]]:
    """(wavelength nm, channel name) of every ``S0.`` channel, sorted by wavelength, checked."""
    spectral: list[tuple[float, str]] = []
    for name in planes:
        try:
            wavelength = parse_spectral_channel_name(name)
        except ValueError as error:
            raise InputError(f"cannot read '{file}': {error}") from None
        if wavelength is not None:
            spectral.append((wavelength, name))
    if not spectral:
        raise InputError(
            f"cannot read '{file}': no spectral channels named 'S0.<wavelength><unit>' (found: {names_text(planes)})"
        )
    if len(spectral) < 2:
        raise InputError(
            f"cannot read '{file}': only one spectral channel ({spectral[0][1]!r}); "
            "a spectral image needs at least 2 bands"
        )
    spectral.sort()
    for (first, first_name), (second, second_name) in itertools.pairwise(spectral):
        if first == second:
            raise InputError(
                f"cannot read '{file}': channels {first_name!r} and {second_name!r} "
                f"have the same wavelength ({first!r} nm)"
            )
    return spectral


def _check_samples(file: Path, bands: NDArray[np.float32], names: list[str]) -> None:
    """Raise InputError for NaN, infinite or negative samples, naming the first bad channel."""
    finite = np.isfinite(bands)
    if not finite.all():
        count = int(finite.size - np.count_nonzero(finite))
        channel = names[int(np.flatnonzero(~finite.all(axis=(0, 1)))[0])]
        raise InputError(
            f"cannot read '{file}': {count} sample values are NaN or infinite (first in channel {channel!r})"
        )
    negative = bands < 0.0
    if negative.any():
        count = int(np.count_nonzero(negative))
        index = int(np.flatnonzero(negative.any(axis=(0, 1)))[0])
        raise InputError(
            f"cannot read '{file}': {count} sample values are negative (first in channel "
            f"{names[index]!r}, min {float(bands.min())!r}); spectral radiance cannot be negative"
        )


def _prepare_bands(bands: NDArray) -> NDArray[np.float32]:
    """Validate a (H, W, N) float array of non-negative finite values; return it as float32."""
    if bands.dtype.kind != "f":
        raise TypeError(f"bands must be a float array of radiance, got dtype {bands.dtype}")
    if bands.ndim != 3:
        raise ValueError(f"bands must have shape (H, W, N), got shape {bands.shape}")
    if bands.shape[0] == 0 or bands.shape[1] == 0:
        raise ValueError(f"bands must not be empty, got shape {bands.shape}")
    if bands.shape[2] < 2:
        raise ValueError(f"bands must have at least 2 bands (N >= 2), got shape {bands.shape}")
    # Values beyond the float32 range become inf in the cast; the check below reports them.
    with np.errstate(over="ignore"):
        pixels = bands.astype(np.float32)
    if not np.all(np.isfinite(pixels)):
        raise ValueError("bands contain NaN or infinite values (or values beyond float32)")
    if np.any(pixels < 0.0):
        raise ValueError(
            f"bands contain negative values (min {float(pixels.min())!r}); spectral radiance cannot be negative"
        )
    return pixels


def _channel_names_for(wavelengths_nm: ArrayLike, count: int) -> list[str]:
    """Channel names for ``count`` wavelengths, after checking them."""
    wavelengths = np.asarray(wavelengths_nm)
    if wavelengths.dtype.kind not in "iuf":
        raise TypeError(f"wavelengths_nm must hold real numbers, got dtype {wavelengths.dtype}")
    wavelengths = wavelengths.astype(np.float64)
    if wavelengths.shape != (count,):
        raise ValueError(f"wavelengths_nm must have shape ({count},) to match the bands, got shape {wavelengths.shape}")
    if not np.all(np.isfinite(wavelengths) & (wavelengths > 0.0)):
        raise ValueError(f"wavelengths_nm must be finite and positive, got {wavelengths.tolist()!r}")
    check_increasing(wavelengths, "wavelengths_nm")
    names = [spectral_channel_name(float(wavelength)) for wavelength in wavelengths]
    for index in range(count - 1):
        if names[index] == names[index + 1]:
            raise ValueError(
                f"wavelengths_nm {float(wavelengths[index])!r} and "
                f"{float(wavelengths[index + 1])!r} are closer than 1e-6 nm and would share the "
                f"channel name {names[index]!r}"
            )
    return names

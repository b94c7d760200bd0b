"""Radiance .hdr (RGBE) images: the text header parsed here, the pixels decoded by OpenCV.

A Radiance picture is linear. Its ``EXPOSURE=`` and ``COLORCORR=`` header lines are undone (Radiance
semantics: the stored values were multiplied by the product of all of them), and a non-zero
``PRIMARIES=`` line is honoured like an OpenEXR ``chromaticities`` attribute (converted to Rec.709/D65
with Bradford adaptation). Only the ``32-bit_rle_rgbe`` format and the ``-Y <height> +X <width>``
orientation (the one OpenCV's reader takes) are read. The resolution line is checked against what the
file's bytes can code, what OpenCV decodes and the decode budget before a buffer of that size is
allocated.

References
----------
- G. Ward, "The RADIANCE Picture File Format" (header variables EXPOSURE, COLORCORR, PRIMARIES, the
  resolution string, run-length encoded scanlines), in *Graphics Gems II* (1991) and
  https://radsite.lbl.gov/radiance/refer/filefmts.pdf
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from terrell.errors import InputError
from terrell.io._decoded import check_finite, to_rec709
from terrell.io._files import read_bytes
from terrell.io.budget import check_decoded_size
from terrell.io.opencv import MAX_OPENCV_PIXELS, decode_with_opencv

__all__ = ["declared_radiance_size", "read_radiance"]

#: At most this many bytes of a Radiance file are searched for the blank line ending its text header
#: (real headers are a few hundred bytes; this bounds the work on a file that is not Radiance at all).
_MAX_RADIANCE_HEADER_BYTES = 1 << 16

#: The resolution line OpenCV's Radiance reader takes: rows top to bottom (-Y), columns left to right
#: (+X); the other orientations of the format are not read.
_RADIANCE_RESOLUTION = re.compile(rb"-Y +([0-9]+) +\+X +([0-9]+)[ \t]*")

#: Most bytes of a resolution line looked at (real ones are some 20 bytes long).
_MAX_RESOLUTION_LINE_BYTES = 64

#: Most pixels a Radiance file can code per byte, with room to spare: flat pixels take 4 bytes, and a
#: run-length encoded scanline (the one compression OpenCV's reader decodes) two bytes for each run of
#: up to 127 values of each of its four components, so at most 16 pixels per byte. The bound is four
#: times that.
_RADIANCE_PIXELS_PER_BYTE = 64


def read_radiance(file: Path) -> NDArray[np.float32]:
    """Radiance RGBE → linear RGB, undoing EXPOSURE/COLORCORR and honouring PRIMARIES.

    Parameters
    ----------
    file : Path
        An existing, non-empty file (the caller has checked it).

    Returns
    -------
    ndarray, shape (H, W, 3), float32
        Linear Rec.709/D65 RGB at the picture's original radiance, all values finite.

    Raises
    ------
    InputError
        If the file is not a Radiance picture terrell reads (signature, header, format, resolution
        line), is larger than its bytes can code, than OpenCV decodes or than the decode budget, has
        invalid header values, or holds values that are not finite (or overflow float32 once the
        header's factors are undone).
    """
    data = read_bytes(file)
    exposure, colour_correction, primaries = _parse_radiance_header(file, data)
    # Radiance: the stored values are the original ones times all EXPOSURE (and, per channel,
    # COLORCORR) factors; dividing restores the original radiance. Factors of a hostile header
    # overflow or underflow (1e-320, 1e300 twice): refused before decoding, not warned about.
    with np.errstate(over="ignore", divide="ignore"):
        factors = exposure * colour_correction
        scale = (1.0 / factors).astype(np.float32)
    if not (np.all(np.isfinite(scale)) and np.all(scale > 0.0)):
        shown = ", ".join(f"{float(f):.3g}" for f in factors)
        raise InputError(
            f"cannot read '{file}': its EXPOSURE and COLORCORR factors ({shown}) cannot be undone in float32"
        )
    decoded = decode_with_opencv(file, data, ".hdr")
    if decoded.ndim != 3 or decoded.shape[2] != 3 or decoded.dtype != np.float32:
        raise InputError(f"cannot read '{file}': not a valid Radiance HDR image")
    rgb = decoded[:, :, ::-1]  # OpenCV's BGR order
    with np.errstate(over="ignore"):
        image = rgb * scale
    if not np.all(np.isfinite(image)):
        check_finite(file, rgb)  # the file's own values first, then what undoing the factors made
        raise InputError(
            f"cannot read '{file}': its values overflow float32 once its EXPOSURE and COLORCORR factors are undone"
        )
    if primaries is not None:
        image = to_rec709(file, image, primaries, "PRIMARIES")
    return image


def declared_radiance_size(file: Path) -> tuple[int, int, int, int] | None:
    """``(width, height, 3, 4)``: what a Radiance file decodes to (float32 RGB), from its resolution
    line alone; None where there is none that OpenCV reads (the decoder then says what is wrong).

    Raises
    ------
    OSError
        If the file cannot be opened or read.
    """
    with open(file, "rb") as stream:
        head = stream.read(_MAX_RADIANCE_HEADER_BYTES + _MAX_RESOLUTION_LINE_BYTES)
    end = head.find(b"\n\n")
    match = _RADIANCE_RESOLUTION.match(head[end + 2 :]) if end >= 0 else None
    return None if match is None else (int(match.group(2)), int(match.group(1)), 3, 4)


def _parse_radiance_header(file: Path, data: bytes) -> tuple[float, NDArray[np.float64], NDArray[np.float64] | None]:
    """Exposure product, per-channel colour correction and primaries (or None) of a Radiance header."""
    if not data.startswith(b"#?"):
        raise InputError(f"cannot read '{file}': not a valid Radiance HDR image (no '#?' signature)")
    # The text header runs up to the first empty line; the resolution line and pixels follow.
    end = data.find(b"\n\n", 0, _MAX_RADIANCE_HEADER_BYTES)
    if end < 0:
        raise InputError(f"cannot read '{file}': not a valid Radiance HDR image (no end of header)")
    lines = data[:end].decode("ascii", errors="replace").split("\n")[1:]

    exposure = 1.0
    colour_correction = np.ones(3)
    primaries = None
    for line in lines:
        key, equals, value = line.partition("=")
        if not equals:
            continue  # comments and command lines (indented by a tab) carry no variables
        key = key.strip()
        if key == "FORMAT" and value.strip() != "32-bit_rle_rgbe":
            raise InputError(
                f"cannot read '{file}': unsupported Radiance format {value.strip()!r} (expected 32-bit_rle_rgbe)"
            )
        if key == "EXPOSURE":
            # EXPOSURE lines are cumulative: each later processing step multiplied the values again.
            exposure *= _positive_numbers(file, key, value, 1)[0]
        elif key == "COLORCORR":
            with np.errstate(over="ignore", under="ignore"):  # judged once the header is read
                colour_correction = colour_correction * _positive_numbers(file, key, value, 3)
        elif key == "PRIMARIES":
            numbers = _numbers(file, key, value, 8)
            # Writers that know nothing of colour put all zeros here (e.g. Photoshop): no information.
            primaries = None if not np.any(numbers) else numbers
    _check_radiance_resolution(file, data, end + 2)
    return exposure, colour_correction, primaries


def _check_radiance_resolution(file: Path, data: bytes, start: int) -> None:
    """Refuse a resolution line OpenCV does not read, or a size that OpenCV refuses or that the
    file's bytes cannot code — before a buffer of that size is allocated."""
    end = data.find(b"\n", start, start + _MAX_RESOLUTION_LINE_BYTES)
    line = data[start:end] if end >= 0 else data[start : start + _MAX_RESOLUTION_LINE_BYTES]
    match = _RADIANCE_RESOLUTION.fullmatch(line)
    if end < 0 or match is None:
        shown = line.decode("ascii", errors="replace")
        raise InputError(
            f"cannot read '{file}': unsupported Radiance resolution line {shown!r} (expected '-Y <height> +X <width>')"
        )
    height, width = int(match.group(1)), int(match.group(2))
    if height == 0 or width == 0:
        raise InputError(f"cannot read '{file}': an empty Radiance image ({width}x{height})")
    if height * width > min(MAX_OPENCV_PIXELS, _RADIANCE_PIXELS_PER_BYTE * len(data)):
        raise InputError(
            f"cannot read '{file}': not a valid Radiance HDR image (its resolution line claims {width}x{height} "
            f"pixels, more than its {len(data)} bytes can code or OpenCV decodes)"
        )
    check_decoded_size(file, width, height, 3, 4)  # OpenCV decodes to float32 RGB


def _numbers(file: Path, key: str, value: str, count: int) -> NDArray[np.float64]:
    """``count`` finite numbers from a Radiance header value, or an InputError naming the line."""
    try:
        numbers = np.array([float(word) for word in value.split()], dtype=np.float64)
    except ValueError:
        numbers = np.empty(0)
    if numbers.size != count or not np.all(np.isfinite(numbers)):
        raise InputError(
            f"cannot read '{file}': invalid header line '{key}={value.strip()}' "
            f"(expected {count} number{'s' if count > 1 else ''})"
        )
    return numbers


def _positive_numbers(file: Path, key: str, value: str, count: int) -> NDArray[np.float64]:
    """As :func:`_numbers`, and all > 0 (a zero factor cannot be undone)."""
    numbers = _numbers(file, key, value, count)
    if np.any(numbers <= 0.0):
        raise InputError(f"cannot read '{file}': invalid header line '{key}={value.strip()}' (expected values > 0)")
    return numbers

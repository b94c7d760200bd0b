"""OpenEXR RGB images, and the OpenEXR file access every EXR reader and writer of terrell shares.

Reading: an RGB (or grey ``Y``) OpenEXR image is linear; HALF, FLOAT and UINT samples are all taken
as linear values. A ``chromaticities`` header attribute other than Rec.709/D65 is honoured by
converting to linear sRGB with Bradford adaptation (:func:`terrell.colour.rgb_to_linear_srgb_matrix`).
Luminance/chroma (``RY``, ``BY``) and subsampled channels are refused rather than guessed at.

Writing: float32 linear RGB, unclamped, ZIP-compressed scanlines, tagged Rec.709/D65 (grey as a single
``Y`` channel).

The OpenEXR package decodes and encodes (this OpenCV build has no EXR codec). What its core library
and its Python binding print is kept off the terminal (:mod:`terrell.io._native`), and its exceptions
become one-line :class:`terrell.errors.InputError` or :class:`terrell.errors.OutputError` naming the
file: :func:`open_exr_header`, :func:`read_exr_channels` and :func:`write_exr_channels` do this for the
RGB files here and for the spectral ones of :mod:`terrell.io.spectral_exr`.

References
----------
- OpenEXR file layout and standard attributes (``dataWindow``, ``chromaticities``):
  https://openexr.com/en/latest/
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import OpenEXR
from numpy.typing import NDArray

from terrell.colour.spaces import D65_WHITE_XY, REC709_PRIMARIES_XY
from terrell.errors import InputError, OutputError
from terrell.io._decoded import check_finite, grey_to_rgb, to_rec709
from terrell.io._files import names_text, os_reason
from terrell.io._native import native_output_captured
from terrell.io.budget import check_decoded_size

__all__ = [
    "declared_exr_size",
    "open_exr_header",
    "read_exr",
    "read_exr_channels",
    "read_exr_size",
    "write_exr",
    "write_exr_channels",
]

#: Rec.709 primaries and D65 white as an EXR ``chromaticities`` attribute (rx ry gx gy bx by wx wy).
_EXR_REC709_CHROMATICITIES = tuple(float(v) for v in np.concatenate([REC709_PRIMARIES_XY.ravel(), D65_WHITE_XY]))


def read_exr(file: Path) -> NDArray[np.float32]:
    """OpenEXR → linear Rec.709 RGB (R, G, B channels, or Y for grey; chromaticities honoured).

    Parameters
    ----------
    file : Path
        An existing, non-empty file (the caller has checked it).

    Returns
    -------
    ndarray, shape (H, W, 3), float32
        Linear Rec.709/D65 RGB, all values finite (grey as three equal channels).

    Raises
    ------
    InputError
        If the file is not a valid OpenEXR image, is larger than the decode budget, holds no R, G, B
        or Y channels, luminance/chroma or subsampled channels, NaN or infinite values, or invalid
        chromaticities.
    MemoryError
        If its pixels do not fit in memory (the caller reports it, naming the file).
    """
    declared = declared_exr_size(file)
    if declared is not None:
        check_decoded_size(file, *declared)
    header, channels = read_exr_channels(file)

    names = set(channels)
    if {"R", "G", "B"} <= names:
        planes = [channels["R"], channels["G"], channels["B"]]
    elif "RY" in names or "BY" in names:
        raise InputError(f"cannot read '{file}': luminance/chroma (Y, RY, BY) OpenEXR images are not supported")
    elif "Y" in names:
        planes = [channels["Y"]]
    else:
        raise InputError(f"cannot read '{file}': no R, G, B or Y channels (found: {names_text(names)})")

    # Subsampled channels (xSampling/ySampling > 1) come back smaller than the image; refuse them
    # rather than guess an upsampling.
    shapes = {np.shape(plane) for plane in planes}
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise InputError(f"cannot read '{file}': subsampled or non-image channels are not supported")
    try:
        # HALF, FLOAT and UINT samples are all taken as linear values.
        image = np.stack([np.asarray(plane, dtype=np.float32) for plane in planes], axis=-1)
    except (TypeError, ValueError):
        raise InputError(f"cannot read '{file}': unsupported OpenEXR pixel data") from None
    check_finite(file, image)

    chromaticities = header.get("chromaticities")
    if chromaticities is not None:
        image = to_rec709(file, image, chromaticities, "chromaticities")
    return grey_to_rgb(image[:, :, 0]) if image.shape[2] == 1 else image


def read_exr_size(file: Path) -> tuple[int, int]:
    """The (width, height) of an OpenEXR file's data window, from its header alone.

    Raises
    ------
    InputError
        If the header cannot be read or the data window is empty.
    """
    try:
        width, height = _data_window_size(file)
    except Exception:  # OpenEXR raises RuntimeError, ValueError and others for bad files
        raise InputError(f"cannot read '{file}': not a valid OpenEXR image") from None
    if width <= 0 or height <= 0:
        raise InputError(f"cannot read '{file}': an empty OpenEXR data window ({width}x{height})")
    return width, height


def declared_exr_size(file: Path) -> tuple[int, int, int, int] | None:
    """``(width, height, 3, 4)``: what an OpenEXR file decodes to (float32 RGB over its data window),
    from its header alone; None where the header cannot be read or the window is empty (the decoder
    then says what is wrong)."""
    try:
        width, height = _data_window_size(file)
    except Exception:  # noqa: BLE001 - any header that cannot be read: the decoder reports it
        return None
    return (width, height, 3, 4) if width > 0 and height > 0 else None


def write_exr(temporary: Path, final: Path, pixels: NDArray[np.float32], quality: int) -> None:
    """float32 RGB (or grey as Y) → ZIP-compressed scanline EXR tagged Rec.709/D65.

    Parameters
    ----------
    temporary : Path
        Where the bytes go (the atomic write's temporary file).
    final : Path
        The file being written, for messages.
    pixels : ndarray, shape (H, W, 3) or (H, W), float32
        Linear Rec.709 values, finite (the caller has checked them).
    quality : int
        Unused: the format is lossless (the writers of :mod:`terrell.io.images` share one signature).

    Raises
    ------
    OutputError
        If OpenEXR fails to write.
    """
    del quality  # lossless format
    if pixels.ndim == 2:
        channels = {"Y": np.ascontiguousarray(pixels)}
    else:
        channels = {name: np.ascontiguousarray(pixels[:, :, i]) for i, name in enumerate("RGB")}
    write_exr_channels(temporary, final, channels, {"chromaticities": _EXR_REC709_CHROMATICITIES})


@contextlib.contextmanager
def open_exr_header(file: Path) -> Iterator[Any]:
    """An OpenEXR file opened for its header alone (``OpenEXR.File(..., header_only=True)``), for the
    ``with`` block, where what the library prints is kept off the terminal.

    Raises
    ------
    Exception
        Whatever OpenEXR raises for a bad file (RuntimeError, ValueError and others): the caller says
        what it means.
    """
    with native_output_captured():
        yield OpenEXR.File(str(file), header_only=True)


def read_exr_channels(file: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """An OpenEXR file's header and its channels' pixels, by channel name.

    Raises
    ------
    InputError
        If OpenEXR cannot read the file.
    MemoryError
        If the pixels do not fit in memory (each caller says so in its own words).
    """
    try:
        # OpenEXR's core prints its errors on stderr, its binding a warning on stdout: kept off both.
        with native_output_captured():
            exr = OpenEXR.File(str(file), separate_channels=True)
            header = exr.header()
            channels = {name: channel.pixels for name, channel in exr.channels().items()}
    except MemoryError:
        raise
    except Exception:  # OpenEXR raises RuntimeError, ValueError and others for bad files
        raise InputError(f"cannot read '{file}': not a valid OpenEXR image") from None
    return header, channels


def write_exr_channels(temporary: Path, final: Path, channels: dict[str, NDArray], attributes: dict[str, Any]) -> None:
    """Write float channels as a ZIP-compressed, single-part scanline OpenEXR file.

    Parameters
    ----------
    temporary : Path
        Where the bytes go (the atomic write's temporary file).
    final : Path
        The file being written, for messages.
    channels : dict of str to ndarray, shape (H, W)
        The channels by name, C-contiguous.
    attributes : dict of str to object
        Header attributes beside compression and type (``chromaticities``, the spectral layout's).

    Raises
    ------
    OutputError
        If writing fails: the OS's reason, or what OpenEXR said (first line).
    """
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **attributes}
    try:
        OpenEXR.File(header, channels).write(str(temporary))
    except OSError as error:
        raise OutputError(f"cannot write '{final}': {os_reason(error)}") from None
    except Exception as error:  # OpenEXR reports I/O failures as RuntimeError
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise OutputError(f"cannot write '{final}': OpenEXR failed ({message})") from None


def _data_window_size(file: Path) -> tuple[int, int]:
    """(width, height) of an OpenEXR file's data window, ≤ 0 where it is empty; raises whatever
    OpenEXR (or a malformed window) raises."""
    with open_exr_header(file) as exr:
        window = exr.header()["dataWindow"]
    (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in window)
    return x1 - x0 + 1, y1 - y0 + 1

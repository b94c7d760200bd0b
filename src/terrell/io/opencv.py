"""OpenCV glue: PNG, JPEG, TIFF and Radiance pixels decoded, PNG and JPEG encoded, and OpenCV kept quiet.

OpenCV decodes from the file's bytes (``cv2.imdecode``: any path, and "cannot open" never confused with
"cannot decode"), except a whole JPEG, which it decodes straight into the one RGB buffer allocated here
from the size in the frame header (:func:`decode_jpeg_in_place`). Its BGR order becomes RGB, in place
where the decoder's buffer allows; alpha is dropped and grey becomes three equal channels.

OpenCV's own messages never reach the terminal: its log is silenced when this module is imported, and
what libjpeg, libpng and libtiff print while decoding is captured (:mod:`terrell.io._native`). Some damage
the decoders only report there, decoding on regardless: libjpeg greys the rest of a JPEG whose data are
missing or undecodable, libtiff leaves unwritten the buffer of a TIFF whose strips it cannot locate.
Such files are refused (:class:`terrell.errors.InputError`), as one cut short is; so is a JPEG that
OpenCV claims to have decoded into the buffer given it without writing a row.

Encoding writes the bytes OpenCV made through Python (not ``cv2.imwrite``), for real OS error messages
and Unicode paths.

References
----------
- OpenCV, *Image file reading and writing* (``imdecode``, ``imread`` into a given array, ``imencode``,
  ``IMREAD_UNCHANGED``, ``IMREAD_COLOR_RGB``, ``IMREAD_IGNORE_ORIENTATION``, ``CV_IO_MAX_IMAGE_PIXELS``):
  https://docs.opencv.org/4.x/d4/da8/group__imgcodecs.html
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from terrell.errors import InputError, OutputError
from terrell.io._decoded import check_finite, grey_to_rgb
from terrell.io._files import read_bytes
from terrell.io._native import native_output_captured
from terrell.io.jpeg import JpegFrame

__all__ = [
    "FORMAT_NAMES",
    "MAX_OPENCV_PIXELS",
    "decode_jpeg_in_place",
    "decode_with_opencv",
    "opencv_channels_to_rgb",
    "read_codes_with_opencv",
    "write_with_opencv",
]

#: Human names of the formats OpenCV decodes or encodes here, by extension, for error messages.
FORMAT_NAMES = {
    ".png": "PNG",
    ".jpg": "JPEG",
    ".jpeg": "JPEG",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".hdr": "Radiance HDR",
}

#: Most pixels OpenCV decodes (its CV_IO_MAX_IMAGE_PIXELS default, 2³⁰): beyond it OpenCV raises, and
#: leaves behind the temporary copy of the file its Radiance reader decodes from. A header claiming
#: more is refused before OpenCV sees the file.
MAX_OPENCV_PIXELS = 1 << 30

#: libjpeg's warnings that image data are missing or cannot be decoded. libjpeg carries on regardless
#: and fills the rest of the image with grey, so terrell refuses such a file, as it refuses one cut
#: short. Its other warnings (extraneous bytes before a marker, a restart marker found late) leave the
#: image whole and are only kept off the terminal.
_JPEG_DATA_LOST = ("premature end of", "bad huffman code", "bad arithmetic code")

#: What libtiff (through OpenCV's log) says when it cannot tell where the image data are: a tag that
#: locates the strips or tiles ignored, or an error while reading. It decodes on, into a buffer it
#: does not fill: the pixels are whatever memory held (NaN now and then, different on every read).
_TIFF_DATA_LOST = re.compile(r'TIFF_Error|"(Strip|Tile)(Offsets|ByteCounts)"; tag ignored')

#: OpenCV's log (cv2.utils.logging; None in bindings without it).
_OPENCV_LOG = getattr(getattr(cv2, "utils", None), "logging", None)


def decode_with_opencv(file: Path, data: bytes, extension: str) -> NDArray:
    """OpenCV's decoding of ``data`` (BGR order, native depth and channels).

    Parameters
    ----------
    file : Path
        The file ``data`` came from, for messages.
    data : bytes
        The encoded image.
    extension : str
        Its format, as a lower-case extension (a key of :data:`FORMAT_NAMES`).

    Raises
    ------
    InputError
        If OpenCV cannot decode it, or libjpeg or libtiff reported image data lost while decoding.
    """
    messages: list[str] = []
    try:
        # imdecode from bytes rather than imread: it handles non-ASCII paths everywhere and never
        # confuses "cannot open" with "cannot decode" (the file was read above, with its own errors).
        with _opencv_warnings_captured() as messages:
            decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        decoded = None
    if decoded is None or decoded.size == 0:
        raise InputError(f"cannot read '{file}': not a valid {FORMAT_NAMES[extension]} image")
    if extension in (".jpg", ".jpeg"):
        _refuse_damaged_jpeg(file, messages)
    elif extension in (".tif", ".tiff"):
        _refuse_damaged_tiff(file, messages)
    return decoded


def read_codes_with_opencv(file: Path, extension: str) -> NDArray:
    """PNG, JPEG or TIFF → RGB (H, W, 3) as stored: uint8/uint16 codes, or float32 (finite) for float
    TIFF. C-contiguous and owning its data (three-channel images are turned round in place).

    Raises
    ------
    InputError
        If the file cannot be read or decoded, has an unsupported sample type or number of channels,
        or (float TIFF) holds NaN or infinite values.
    """
    decoded = decode_with_opencv(file, read_bytes(file), extension)
    if decoded.dtype not in (np.uint8, np.uint16) and decoded.dtype.kind != "f":
        raise InputError(
            f"cannot read '{file}': unsupported sample type {decoded.dtype} (expected 8- or 16-bit unsigned, or float)"
        )
    if decoded.dtype.kind == "f" and decoded.dtype != np.float32:
        decoded = decoded.astype(np.float32)
    rgb: NDArray
    if decoded.ndim == 3 and decoded.shape[2] == 3 and decoded.flags.c_contiguous and decoded.flags.owndata:
        # BGR → RGB in the decoder's buffer: no second full-size array.
        cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB, dst=decoded)
        rgb = decoded
    else:
        rgb = np.ascontiguousarray(grey_to_rgb(opencv_channels_to_rgb(file, decoded)))
    if rgb.dtype == np.float32:
        check_finite(file, rgb)
    return rgb


def decode_jpeg_in_place(file: Path, frame: JpegFrame) -> NDArray[np.uint8] | None:
    """A JPEG decoded by OpenCV straight into an RGB buffer allocated here from the size in its frame
    header, or None where that cannot be done (the caller then decodes from the file's bytes, with its
    errors).

    ``cv2.imdecode`` and a plain ``cv2.imread`` hold a second full-size image while they decode (a
    12000×6000 panorama peaked at 2 × 206 MiB); ``cv2.imread`` into a given array of the right shape
    (OpenCV ≥ 4.11) writes into it and nothing else. The EXIF orientation is ignored, as everywhere in
    terrell: a panorama's pixels are used as stored.

    Raises
    ------
    InputError
        If the buffer cannot be allocated, or libjpeg reported image data lost while decoding.
    """
    try:
        rgb = np.empty((frame.height, frame.width, 3), dtype=np.uint8)
    except MemoryError:
        raise InputError(
            f"cannot read '{file}': not enough memory for its {frame.width}x{frame.height} pixels"
        ) from None
    # OpenCV can report success for a damaged file without having decoded a row, handing back the
    # buffer as it was (uninitialised memory: different pixels on every read). Rows are written top
    # to bottom, so a last row that still holds this pattern afterwards was not written — or, once in
    # a lifetime, is exactly the pattern: either way the file is decoded again the ordinary way,
    # which reports a failure as one.
    sentinel = _unwritten_row(frame.width)
    rgb[-1] = sentinel
    try:
        with native_output_captured() as messages:
            decoded = cv2.imread(os.fspath(file), rgb, cv2.IMREAD_COLOR_RGB | cv2.IMREAD_IGNORE_ORIENTATION)
    except (cv2.error, TypeError, AttributeError):
        return None  # an OpenCV without the overload or the flag, or a path it cannot open
    _refuse_damaged_jpeg(file, messages)
    if decoded is None or decoded.size == 0 or not np.shares_memory(decoded, rgb) or np.array_equal(rgb[-1], sentinel):
        # Not decoded into the buffer: failed, reallocated (the header misled us) or not written.
        return None
    return rgb


def opencv_channels_to_rgb(file: Path, decoded: NDArray) -> NDArray:
    """OpenCV's BGR/BGRA/grey/grey+alpha layout → RGB (H, W, 3) or grey (H, W); alpha dropped.

    Raises
    ------
    InputError
        If the image has more than 4 channels.
    """
    if decoded.ndim == 2:
        return decoded
    channels = decoded.shape[2]
    if channels in (1, 2):  # grey, or grey + alpha
        return decoded[:, :, 0]
    if channels in (3, 4):  # BGR or BGRA: reverse the colour channels, leave alpha out
        return decoded[:, :, 2::-1]
    raise InputError(f"cannot read '{file}': unsupported number of channels ({channels})")


def write_with_opencv(temporary: Path, final: Path, pixels: NDArray, quality: int) -> None:
    """uint8/uint16 RGB or grey → PNG or JPEG bytes via OpenCV, written to ``temporary``.

    Parameters
    ----------
    temporary : Path
        Where the bytes go (the atomic write's temporary file).
    final : Path
        The file being written: its extension picks the format, and messages name it.
    pixels : ndarray, shape (H, W, 3) or (H, W), uint8 or uint16
        sRGB-encoded codes, RGB order (uint16 for PNG only).
    quality : int
        JPEG quality, 0–100 (ignored for PNG).

    Raises
    ------
    OutputError
        If OpenCV cannot encode the image.
    OSError
        If the bytes cannot be written (the caller reports it, naming the file).
    """
    extension = final.suffix.lower()
    # OpenCV expects BGR channel order.
    samples = pixels[:, :, ::-1] if pixels.ndim == 3 else pixels
    parameters = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if extension in (".jpg", ".jpeg") else []
    try:
        ok, encoded = cv2.imencode(extension, np.ascontiguousarray(samples), parameters)
    except cv2.error:
        ok, encoded = False, None
    if not ok or encoded is None:
        raise OutputError(f"cannot write '{final}': OpenCV could not encode the image as {FORMAT_NAMES[extension]}")
    # Writing the bytes ourselves (not cv2.imwrite) gives real OS error messages and Unicode paths.
    with open(temporary, "wb") as stream:
        stream.write(encoded.tobytes())


def _set_opencv_log_level(level: str) -> None:
    """Set OpenCV's log level ("SILENT" or "WARNING") for the process."""
    if _OPENCV_LOG is not None and hasattr(_OPENCV_LOG, "setLogLevel"):
        _OPENCV_LOG.setLogLevel(getattr(_OPENCV_LOG, f"LOG_LEVEL_{level}"))
    elif hasattr(cv2, "setLogLevel"):  # older bindings: 0 silent, 3 warnings
        cv2.setLogLevel(0 if level == "SILENT" else 3)


# OpenCV's log is off for the process: it reports every failed decode on stderr ("[ERROR:0@0.2]
# global loadsave.cpp … RGBE read error") before terrell's own one line. It is turned on only while
# a TIFF is decoded under native_output_captured, where libtiff's warnings (which OpenCV logs) are
# read and dropped.
_set_opencv_log_level("SILENT")


@contextlib.contextmanager
def _opencv_warnings_captured() -> Iterator[list[str]]:
    """OpenCV's warnings and errors, and what the native decoders print, captured for the block."""
    with native_output_captured() as messages:
        _set_opencv_log_level("WARNING")
        try:
            yield messages
        finally:
            _set_opencv_log_level("SILENT")


def _unwritten_row(width: int) -> NDArray[np.uint8]:
    """A (width, 3) row of codes no decoder writes in practice: a ramp of step 89 modulo 251."""
    return (np.arange(width * 3, dtype=np.int64) * 89 % 251).astype(np.uint8).reshape(width, 3)


def _refuse_damaged_tiff(file: Path, messages: list[str]) -> None:
    """Raise InputError if libtiff could not locate or read the image data while decoding."""
    for message in messages:
        if _TIFF_DATA_LOST.search(message):
            reason = message.split("TIFF_Warning ", 1)[-1].split("TIFF_Error ", 1)[-1]
            raise InputError(f"cannot read '{file}': not a valid TIFF image (libtiff: {reason.strip()})")


def _refuse_damaged_jpeg(file: Path, messages: list[str]) -> None:
    """Raise InputError if libjpeg reported missing or undecodable image data while decoding."""
    for message in messages:
        if any(sign in message.lower() for sign in _JPEG_DATA_LOST):
            raise InputError(f"cannot read '{file}': not a valid JPEG image (libjpeg: {message.strip()})")

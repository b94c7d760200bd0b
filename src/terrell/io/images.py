"""Reading panoramas as linear Rec.709 RGB, and writing renders (docs/design.md §4).

Every image enters terrell as a float32 (H, W, 3) array of *linear* Rec.709/sRGB values (D65 white):

- 8- and 16-bit PNG, JPEG and TIFF are sRGB-encoded and are decoded with the IEC 61966-2-1 curve
  (through a lookup table); float TIFF is taken as linear. Decoding uses OpenCV.
- OpenEXR is linear; a ``chromaticities`` header attribute other than Rec.709/D65 is honoured by
  converting to linear sRGB with Bradford adaptation (:func:`terrell.colour.rgb_to_linear_srgb_matrix`).
  Decoding uses the OpenEXR package (this OpenCV build has no EXR codec).
- Radiance .hdr (RGBE) is linear; ``EXPOSURE=`` and ``COLORCORR=`` header lines are undone (Radiance
  semantics: the stored values were multiplied by the product of all of them) and a non-zero
  ``PRIMARIES=`` line is honoured like EXR chromaticities. Pixels are decoded with OpenCV, the text
  header is parsed here.

Grey images become three equal channels; alpha is dropped. Anything that cannot be read raises
:class:`terrell.errors.InputError` with one line naming the file; no OpenCV or OpenEXR traceback escapes,
and neither do the libraries' own messages: OpenCV's log is silenced when this module is imported, and
what libjpeg, libpng, libtiff and OpenEXR print while decoding is captured (:mod:`terrell.io._native`).
Some damage the decoders only report there, decoding on regardless: libjpeg greys the rest of a JPEG
whose data are missing or undecodable, libtiff leaves unwritten the buffer of a TIFF whose strips it
cannot locate. Such files are refused, as one cut short is; so is a JPEG that OpenCV claims to have
decoded into the buffer given it without writing a row. Sizes in headers are checked before a buffer
is allocated for them (a JPEG's frame or a Radiance resolution against what its bytes can code), and
an image too large for the memory available is an InputError too.

Output: ``.exr`` is float32 linear RGB, unclamped, ZIP-compressed, tagged Rec.709/D65; ``.png`` and
``.jpg`` take already-encoded uint8 (uint16 for PNG) as they are, or linear floats, which are clipped to
[0, 1] and sRGB-encoded to 8 bits. Every write goes through :func:`terrell.io.atomic.atomic_path`, so a
failed write never leaves a partial file.

References
----------
- IEC 61966-2-1:1999, *Default RGB colour space — sRGB*.
- OpenEXR file layout and standard attributes (``chromaticities``): https://openexr.com/en/latest/
- G. Ward, "The RADIANCE Picture File Format" (header variables EXPOSURE, COLORCORR, PRIMARIES), in
  *Graphics Gems II* (1991) and https://radsite.lbl.gov/radiance/refer/filefmts.pdf
"""

from __future__ import annotations

import contextlib
import functools
import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np
import OpenEXR
from numpy.typing import ArrayLike, NDArray

from terrell.colour.spaces import D65_WHITE_XY, REC709_PRIMARIES_XY, rgb_to_linear_srgb_matrix
from terrell.colour.transfer import srgb_decode_lut, srgb_encode
from terrell.errors import InputError, OutputError
from terrell.io._files import as_path, check_input_file, describe_extension, names_text, os_reason, read_bytes
from terrell.io._native import native_output_captured
from terrell.io.atomic import atomic_path
from terrell.io.budget import check_decoded_size
from terrell.io.deepzoom import read_dzi

__all__ = [
    "SUPPORTED_INPUT_EXTENSIONS",
    "SUPPORTED_OUTPUT_EXTENSIONS",
    "declared_size",
    "decode_image_bytes",
    "read_image",
    "read_image_codes",
    "read_image_size",
    "tiff_layout",
    "write_image",
]

#: File extensions :func:`read_image` accepts (compared case-insensitively).
SUPPORTED_INPUT_EXTENSIONS: tuple[str, ...] = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".hdr")

#: File extensions :func:`write_image` accepts (compared case-insensitively).
SUPPORTED_OUTPUT_EXTENSIONS: tuple[str, ...] = (".exr", ".png", ".jpg", ".jpeg")


def read_image(path: str | os.PathLike[str]) -> NDArray[np.float32]:
    """Read an image file as linear Rec.709 RGB.

    Parameters
    ----------
    path : str or os.PathLike
        An image file; the format is chosen by the extension (one of
        :data:`SUPPORTED_INPUT_EXTENSIONS`, any letter case).

    Returns
    -------
    ndarray, shape (H, W, 3), float32, C-contiguous
        Linear RGB with Rec.709 primaries and D65 white, relative radiance (sRGB white = 1; HDR formats
        keep their absolute scale and may exceed 1). All values are finite.

    Raises
    ------
    InputError
        If the file is missing, a directory, empty, unreadable, corrupt, of an unsupported format, or
        holds NaN or infinite values; the one-line message names the file.
    TypeError
        If ``path`` is not a str or path-like object.
    """
    file = as_path(path)
    extension = file.suffix.lower()
    check_input_file(file, extension, SUPPORTED_INPUT_EXTENSIONS)
    with _memory_reported(file):
        # Pick the decoder by extension; each returns float32 (H, W, 3) linear RGB.
        if extension == ".exr":
            image = _read_exr(file)
        elif extension == ".hdr":
            image = _read_radiance(file)
        else:
            codes = _read_codes_with_opencv(file, extension)
            # Integer samples are sRGB-encoded: decode through an exact lookup table (one entry per code).
            image = codes if codes.dtype == np.float32 else _decode_lut(8 if codes.dtype == np.uint8 else 16)[codes]
        return np.ascontiguousarray(image, dtype=np.float32)


def read_image_codes(path: str | os.PathLike[str]) -> tuple[NDArray, str]:
    """Read an image file as it is stored: sRGB codes as codes, linear formats as linear floats.

    The panorama loader's reader: 8- and 16-bit images are not widened to float (a quarter or half of
    the memory), and the array returned is the decoder's own buffer, which the loader adopts as level 0
    of the mip pyramid.

    Returns
    -------
    (ndarray (H, W, 3), str)
        ``(uint8 or uint16 codes, "srgb")`` for 8- and 16-bit PNG, JPEG and TIFF, or ``(float32,
        "linear")`` for EXR, Radiance .hdr and float TIFF (as :func:`read_image` returns them). The
        array is C-contiguous and owns its data.

    Raises
    ------
    InputError, TypeError
        As :func:`read_image`.
    """
    file = as_path(path)
    extension = file.suffix.lower()
    check_input_file(file, extension, SUPPORTED_INPUT_EXTENSIONS)
    if extension in (".exr", ".hdr"):
        return read_image(file), "linear"
    with _memory_reported(file):
        codes = _read_codes_with_opencv(file, extension)
    if codes.dtype == np.float32:
        return codes, "linear"
    return codes, "srgb"


def read_image_size(path: str | os.PathLike[str]) -> tuple[int, int]:
    """The (width, height) of an image file: from the header of an OpenEXR file (its data window), a
    tiled or pyramidal TIFF (its first directory) or a Deep Zoom descriptor (``.dzi``), by decoding it
    otherwise (OpenCV has no header-only reader, and a reduced decode rounds sizes).

    Raises
    ------
    InputError, TypeError
        As :func:`read_image`.
    """
    file = as_path(path)
    extension = file.suffix.lower()
    if extension == ".dzi":  # a Deep Zoom pyramid (terrell.io.tiled): its descriptor says its size
        info = read_dzi(file)
        return info.width, info.height
    check_input_file(file, extension, SUPPORTED_INPUT_EXTENSIONS)
    if extension in (".tif", ".tiff"):
        # A tiled or pyramidal TIFF (a gigapixel panorama, read a tile at a time) is never decoded
        # whole for its size: its first directory says it.
        layout = tiff_layout(file)
        if layout is not None and (layout.tiled or layout.bigtiff or layout.subifds):
            return layout.width, layout.height
    if extension != ".exr":
        image = read_image_codes(file)[0]
        return int(image.shape[1]), int(image.shape[0])
    try:
        with native_output_captured():
            window = OpenEXR.File(str(file), header_only=True).header()["dataWindow"]
        (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in window)
    except Exception:  # OpenEXR raises RuntimeError, ValueError and others for bad files
        raise InputError(f"cannot read '{file}': not a valid OpenEXR image") from None
    width, height = x1 - x0 + 1, y1 - y0 + 1
    if width <= 0 or height <= 0:
        raise InputError(f"cannot read '{file}': an empty OpenEXR data window ({width}x{height})")
    return width, height


def write_image(path: str | os.PathLike[str], image: ArrayLike, *, quality: int = 95) -> None:
    """Write an image, atomically, in the format given by the extension.

    Parameters
    ----------
    path : str or os.PathLike
        Output file; its extension (one of :data:`SUPPORTED_OUTPUT_EXTENSIONS`) picks the format. The
        directory must exist. An existing file is replaced only once the new one is complete.
    image : array_like, shape (H, W, 3) or (H, W)
        RGB or grey pixels, rows top to bottom.

        - ``.exr``: a float array of linear Rec.709 values, written as float32 unclamped (ZIP
          compression, ``chromaticities`` = Rec.709/D65). Grey is written as a single ``Y`` channel.
        - ``.png``: uint8 or uint16, already sRGB-encoded, written as is; or a float array of linear
          values, clipped to [0, 1] and sRGB-encoded to 8 bits (rounded to nearest).
        - ``.jpg`` / ``.jpeg``: uint8 as is, or linear floats as for PNG.
    quality : int, optional
        JPEG quality, 0–100 (default 95); ignored for other formats but still validated.

    Raises
    ------
    OutputError
        If the extension is not supported, the directory is missing or not writable, or encoding or
        writing fails (one-line message naming the file).
    TypeError
        If the array's dtype does not suit the format, or ``quality`` is not an int.
    ValueError
        If the shape is not (H, W, 3) or (H, W) with H, W > 0, ``quality`` is outside 0–100, or a float
        image holds NaN (or, for EXR, infinite values).
    """
    file = as_path(path)
    extension = file.suffix.lower()
    if extension not in SUPPORTED_OUTPUT_EXTENSIONS:
        raise OutputError(
            f"cannot write '{file}': {describe_extension(extension)} "
            f"(expected one of {', '.join(SUPPORTED_OUTPUT_EXTENSIONS)})"
        )
    _check_quality(quality)
    # Validate and convert before touching the disk, so a bad argument leaves nothing behind.
    pixels = _prepare_for_output(np.asarray(image), extension)
    writer = _WRITERS[extension]
    with atomic_path(file) as temporary:
        try:
            writer(temporary, file, pixels, quality)
        except OutputError:
            raise
        except OSError as error:
            raise OutputError(f"cannot write '{file}': {os_reason(error)}") from error


def declared_size(path: str | os.PathLike[str]) -> tuple[int, int, int, int] | None:
    """What an image file's header declares it decodes to, read before anything is allocated:
    ``(width, height, channels, bytes per sample)`` of the decoder's output (PNG's IHDR; a JPEG's
    frame, decoded to 8-bit RGB; a TIFF's first directory; an OpenEXR data window, decoded to float32
    RGB; a Radiance resolution line, decoded to float32 RGB), at least 3 channels (grey becomes RGB).
    None where the header cannot be read (the decoder then says what is wrong)."""
    file = as_path(path)
    extension = file.suffix.lower()
    try:
        if extension == ".png":
            return _png_header(file)
        if extension in (".jpg", ".jpeg"):
            frame = _jpeg_frame(file)
            return None if frame is None else (frame.width, frame.height, 3, 1)
        if extension in (".tif", ".tiff"):
            layout = tiff_layout(file)
            return (
                None
                if layout is None
                else (layout.width, layout.height, max(3, layout.samples), max(1, -(-layout.bits // 8)))
            )
        if extension == ".exr":
            with native_output_captured():
                header = OpenEXR.File(str(file), header_only=True).header()
            (x0, y0), (x1, y1) = (tuple(int(v) for v in corner) for corner in header["dataWindow"])
            return (x1 - x0 + 1, y1 - y0 + 1, 3, 4) if x1 >= x0 and y1 >= y0 else None
        if extension == ".hdr":
            with open(file, "rb") as stream:
                head = stream.read(_MAX_RADIANCE_HEADER_BYTES + 64)
            end = head.find(b"\n\n")
            match = _RADIANCE_RESOLUTION.match(head[end + 2 :]) if end >= 0 else None
            return None if match is None else (int(match.group(2)), int(match.group(1)), 3, 4)
    except Exception:  # noqa: BLE001 - any header that cannot be read: the decoder reports it
        return None
    return None


def decode_image_bytes(name: str | os.PathLike[str], data: bytes, extension: str, max_size: tuple[int, int]) -> NDArray:
    """A JPEG or PNG held in memory (a tile of a tiled panorama) → RGB (h, w, 3) codes as stored
    (uint8 or uint16), or InputError naming ``name``. Its header's size is checked against ``max_size``
    (width, height) before it is decoded: a tile claiming more is refused unallocated."""
    file = Path(name)
    extension = extension.lower()
    if extension not in (".jpg", ".jpeg", ".png"):
        raise InputError(f"cannot read '{file}': {describe_extension(extension)} (tiles must be .jpg or .png)")
    size = _png_size(data) if extension == ".png" else _jpeg_size(data)
    if size is None:
        raise InputError(f"cannot read '{file}': not a valid {_FORMAT_NAMES[extension]} image")
    if size[0] > max_size[0] or size[1] > max_size[1]:
        raise InputError(
            f"cannot read '{file}': its header claims {size[0]}x{size[1]} pixels, more than a tile of "
            f"{max_size[0]}x{max_size[1]}"
        )
    decoded = _decode_with_opencv(file, data, extension)
    if decoded.dtype not in (np.uint8, np.uint16):
        raise InputError(f"cannot read '{file}': unsupported sample type {decoded.dtype} (expected 8- or 16-bit)")
    return np.ascontiguousarray(_grey_to_rgb(_opencv_channels_to_rgb(file, decoded)))


class TiffLayout(NamedTuple):
    """What a TIFF's first directory says (:func:`tiff_layout`)."""

    width: int
    height: int
    samples: int
    bits: int
    tiled: bool
    bigtiff: bool
    subifds: bool


#: Most entries read from a TIFF directory (real ones hold a few dozen).
_MAX_TIFF_ENTRIES = 4096


def tiff_layout(path: str | os.PathLike[str]) -> TiffLayout | None:
    """Size, samples per pixel, bits per sample and layout (tiled, BigTIFF, with SubIFDs) of a TIFF's
    first directory, read from its header alone (classic and BigTIFF, either byte order); None for
    anything unexpected."""
    try:
        with open(as_path(path), "rb") as stream:
            head = stream.read(16)
            if len(head) < 8 or head[:2] not in (b"II", b"MM"):
                return None
            order = "little" if head[:2] == b"II" else "big"
            number = lambda raw: int.from_bytes(raw, order)  # noqa: E731
            magic = number(head[2:4])
            if magic == 42:
                bigtiff, offset, count_size, entry_size, value_size = False, number(head[4:8]), 2, 12, 4
            elif magic == 43 and len(head) == 16 and number(head[4:6]) == 8:
                bigtiff, offset, count_size, entry_size, value_size = True, number(head[8:16]), 8, 20, 8
            else:
                return None
            stream.seek(offset)
            count = number(stream.read(count_size))
            if not 0 < count <= _MAX_TIFF_ENTRIES:
                return None
            entries = stream.read(count * entry_size)
            tags: dict[int, tuple[int, int, bytes]] = {}
            for k in range(len(entries) // entry_size):
                entry = entries[k * entry_size : (k + 1) * entry_size]
                tags[number(entry[0:2])] = (
                    number(entry[2:4]),
                    number(entry[4 : 4 + value_size]),
                    entry[4 + value_size :],
                )

            def first(tag: int, default: int | None = None) -> int | None:
                if tag not in tags:
                    return default
                kind, _, value = tags[tag]
                width = {3: 2, 4: 4, 16: 8}.get(kind)  # SHORT, LONG, LONG8
                if width is None:
                    return None
                # The first value sits in the entry when the values fit it (byte order as the file's).
                return number(value[:width])

            width, height = first(256), first(257)
            if not width or not height:
                return None
            samples, bits = first(277, 1), first(258, 1)
            if 258 in tags and tags[258][1] * 2 > value_size:
                # The bits of several samples are listed elsewhere; they are one size in practice.
                stream.seek(number(tags[258][2][:value_size]))
                bits = number(stream.read(2))
            if not samples or not bits:
                return None
            return TiffLayout(int(width), int(height), int(samples), int(bits), 322 in tags, bigtiff, 330 in tags)
    except (OSError, ValueError):
        return None


# --- private: input ----------------------------------------------------------------------------------

#: Human names of the formats, for error messages.
_FORMAT_NAMES = {
    ".png": "PNG",
    ".jpg": "JPEG",
    ".jpeg": "JPEG",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".exr": "OpenEXR",
    ".hdr": "Radiance HDR",
}

#: Chromaticities closer than this to Rec.709/D65 count as Rec.709/D65 and are not converted: files
#: store them as float32 or with 3–4 decimals (D65 as 0.3127/0.3290 or 0.31271/0.32902), and the
#: conversion for such a difference would change colours by < 1e-3 relative anyway.
_SAME_CHROMATICITY_ATOL = 1e-4

#: Largest |x| or |y| of a chromaticity (EXR ``chromaticities``, Radiance ``PRIMARIES``) converted from:
#: real ones lie within [-0.1, 1.1] (ACES AP0's blue has y = -0.077); far beyond, the conversion's
#: matrix loses every digit or overflows.
_MAX_CHROMATICITY = 10.0

#: At most this many bytes of a Radiance file are searched for the blank line ending its text header
#: (real headers are a few hundred bytes; this bounds the work on a file that is not Radiance at all).
_MAX_RADIANCE_HEADER_BYTES = 1 << 16


#: OpenCV's log (cv2.utils.logging; None in bindings without it).
_OPENCV_LOG = getattr(getattr(cv2, "utils", None), "logging", None)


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


@contextlib.contextmanager
def _memory_reported(file: Path) -> Iterator[None]:
    """A MemoryError while decoding ``file`` as an InputError naming it (the allocation's size, where
    numpy says it)."""
    try:
        yield
    except MemoryError as error:
        reason = " ".join(str(error).split()) or "out of memory"
        raise InputError(f"cannot read '{file}': not enough memory to decode it ({reason})") from None


def _decode_with_opencv(file: Path, data: bytes, extension: str) -> NDArray:
    """OpenCV's decoding of ``data`` (BGR order, native depth), or an InputError."""
    messages: list[str] = []
    try:
        # imdecode from bytes rather than imread: it handles non-ASCII paths everywhere and never
        # confuses "cannot open" with "cannot decode" (the file was read above, with its own errors).
        with _opencv_warnings_captured() as messages:
            decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        decoded = None
    if decoded is None or decoded.size == 0:
        raise InputError(f"cannot read '{file}': not a valid {_FORMAT_NAMES[extension]} image")
    if extension in (".jpg", ".jpeg"):
        _refuse_damaged_jpeg(file, messages)
    elif extension in (".tif", ".tiff"):
        _refuse_damaged_tiff(file, messages)
    return decoded


def _read_codes_with_opencv(file: Path, extension: str) -> NDArray:
    """PNG, JPEG or TIFF → RGB (H, W, 3) as stored: uint8/uint16 codes, or float32 (finite) for float
    TIFF. C-contiguous and owning its data (three-channel images are turned round in place)."""
    if extension in (".jpg", ".jpeg"):
        frame = _jpeg_frame(file)
        if frame is not None:
            _check_jpeg_frame_size(file, frame)
            check_decoded_size(file, frame.width, frame.height, 3, 1)
            if frame.complete:
                rgb = _decode_jpeg_in_place(file, frame)
                if rgb is not None:
                    return rgb
    else:
        declared = declared_size(file)
        if declared is not None:
            check_decoded_size(file, *declared)
    decoded = _decode_with_opencv(file, read_bytes(file), extension)
    if decoded.dtype not in (np.uint8, np.uint16) and decoded.dtype.kind != "f":
        raise InputError(
            f"cannot read '{file}': unsupported sample type {decoded.dtype} (expected 8- or 16-bit unsigned, or float)"
        )
    if decoded.dtype.kind == "f" and decoded.dtype != np.float32:
        decoded = decoded.astype(np.float32)
    if decoded.ndim == 3 and decoded.shape[2] == 3 and decoded.flags.c_contiguous and decoded.flags.owndata:
        # BGR → RGB in the decoder's buffer: no second full-size array.
        cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB, dst=decoded)
        rgb = decoded
    else:
        rgb = np.ascontiguousarray(_grey_to_rgb(_opencv_channels_to_rgb(file, decoded)))
    if rgb.dtype == np.float32:
        _check_finite(file, rgb)
    return rgb


def _decode_jpeg_in_place(file: Path, frame: _JpegFrame) -> NDArray[np.uint8] | None:
    """A JPEG decoded by OpenCV straight into an RGB buffer allocated here from the size in its frame
    header, or None where that cannot be done (the caller then decodes from the file's bytes, with its
    errors).

    ``cv2.imdecode`` and a plain ``cv2.imread`` hold a second full-size image while they decode (a
    12000×6000 panorama peaked at 2 × 206 MiB); ``cv2.imread`` into a given array of the right shape
    (OpenCV ≥ 4.11) writes into it and nothing else. The EXIF orientation is ignored, as everywhere in
    terrell: a panorama's pixels are used as stored.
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


def _unwritten_row(width: int) -> NDArray[np.uint8]:
    """A (width, 3) row of codes no decoder writes in practice: a ramp of step 89 modulo 251."""
    return (np.arange(width * 3, dtype=np.int64) * 89 % 251).astype(np.uint8).reshape(width, 3)


#: JPEG start-of-frame markers (SOF0–SOF15 less DHT, JPG and DAC), which carry the image size.
_JPEG_FRAME_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}

#: The frames whose scans are Huffman-coded (baseline, extended, progressive, lossless; the others
#: are arithmetic-coded).
_JPEG_HUFFMAN_FRAMES = frozenset({0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7})

#: Most pixels a Huffman-coded JPEG can code per byte of file. Every 8×8 block of every component takes
#: at least one bit (a Huffman code is 1 to 16 bits long, and each block codes its DC coefficient in
#: the first scan), and the components' blocks cover at least half the image's area (all of it where
#: one component has both the largest horizontal and vertical sampling factors): so at most 128 pixels
#: per bit. Real photographs take 1–3 bits per pixel; a header claiming more is a damaged or hostile
#: file, refused before its buffer is allocated.
_JPEG_PIXELS_PER_BYTE = 1024

#: libjpeg's warnings that image data are missing or cannot be decoded. libjpeg carries on regardless
#: and fills the rest of the image with grey, so terrell refuses such a file, as it refuses one cut
#: short. Its other warnings (extraneous bytes before a marker, a restart marker found late) leave the
#: image whole and are only kept off the terminal.
_JPEG_DATA_LOST = ("premature end of", "bad huffman code", "bad arithmetic code")


class _JpegFrame(NamedTuple):
    """What a JPEG's start-of-frame says: its size and coding, and whether the file ends as one must."""

    height: int
    width: int
    marker: int
    complete: bool


def _jpeg_frame(file: Path) -> _JpegFrame | None:
    """The frame header of a JPEG, walking the marker segments before it; None for anything unexpected
    (the full decoder then reports what is wrong).

    ``complete`` says whether the file ends with the end-of-image marker: decoding into a given array,
    OpenCV fills the missing part of a truncated file with grey instead of failing, so such files (and
    those with data appended after the image) go the way that reports them.
    """
    try:
        with open(file, "rb") as stream:
            stream.seek(-2, os.SEEK_END)
            complete = stream.read(2) == b"\xff\xd9"
            stream.seek(0)
            if stream.read(2) != b"\xff\xd8":
                return None
            while True:
                marker = stream.read(2)
                if len(marker) != 2 or marker[0] != 0xFF:
                    return None
                while marker[1] == 0xFF:  # fill bytes before a marker
                    marker = marker[1:] + stream.read(1)
                    if len(marker) != 2:
                        return None
                length_bytes = stream.read(2)
                if len(length_bytes) != 2:
                    return None
                length = int.from_bytes(length_bytes, "big")
                if marker[1] in _JPEG_FRAME_MARKERS:
                    frame = stream.read(5)  # precision, height, width
                    if len(frame) != 5:
                        return None
                    height, width = int.from_bytes(frame[1:3], "big"), int.from_bytes(frame[3:5], "big")
                    return _JpegFrame(height, width, marker[1], complete) if height > 0 and width > 0 else None
                if length < 2 or marker[1] == 0xDA:  # a scan before any frame: not a JPEG we know
                    return None
                stream.seek(length - 2, os.SEEK_CUR)
    except OSError:
        return None


def _check_jpeg_frame_size(file: Path, frame: _JpegFrame) -> None:
    """Refuse a Huffman-coded JPEG whose frame claims more pixels than its bytes can code."""
    size = file.stat().st_size
    if frame.marker in _JPEG_HUFFMAN_FRAMES and frame.height * frame.width > _JPEG_PIXELS_PER_BYTE * size:
        raise InputError(
            f"cannot read '{file}': not a valid JPEG image (its frame header claims "
            f"{frame.width}x{frame.height} pixels, more than its {size} bytes can code)"
        )


#: PNG's signature, and the colour types' channel counts (grey, RGB, palette → RGB, grey+alpha, RGBA).
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}


def _png_header(file: Path) -> tuple[int, int, int, int] | None:
    """(width, height, channels ≥ 3, bytes per sample) from a PNG's IHDR chunk, or None."""
    with open(file, "rb") as stream:
        return _png_ihdr(stream.read(33))


def _png_ihdr(head: bytes) -> tuple[int, int, int, int] | None:
    if len(head) < 33 or not head.startswith(_PNG_SIGNATURE) or head[12:16] != b"IHDR":
        return None
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    depth, colour = head[24], head[25]
    if width == 0 or height == 0 or colour not in _PNG_CHANNELS:
        return None
    return width, height, max(3, _PNG_CHANNELS[colour]), 2 if depth == 16 else 1


def _png_size(data: bytes) -> tuple[int, int] | None:
    header = _png_ihdr(data[:33])
    return None if header is None else header[:2]


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from the frame header of a JPEG held in memory, or None."""
    if not data.startswith(b"\xff\xd8"):
        return None
    at = 2
    while at + 4 <= len(data):
        if data[at] != 0xFF:
            return None
        marker = data[at + 1]
        if marker == 0xFF:
            at += 1
            continue
        length = int.from_bytes(data[at + 2 : at + 4], "big")
        if marker in _JPEG_FRAME_MARKERS:
            if at + 9 > len(data):
                return None
            height, width = int.from_bytes(data[at + 5 : at + 7], "big"), int.from_bytes(data[at + 7 : at + 9], "big")
            return (width, height) if width and height else None
        if length < 2 or marker == 0xDA:
            return None
        at += 2 + length
    return None


#: What libtiff (through OpenCV's log) says when it cannot tell where the image data are: a tag that
#: locates the strips or tiles ignored, or an error while reading. It decodes on, into a buffer it
#: does not fill: the pixels are whatever memory held (NaN now and then, different on every read).
_TIFF_DATA_LOST = re.compile(r'TIFF_Error|"(Strip|Tile)(Offsets|ByteCounts)"; tag ignored')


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


def _opencv_channels_to_rgb(file: Path, decoded: NDArray) -> NDArray:
    """OpenCV's BGR/BGRA/grey/grey+alpha layout → RGB (H, W, 3) or grey (H, W); alpha dropped."""
    if decoded.ndim == 2:
        return decoded
    channels = decoded.shape[2]
    if channels in (1, 2):  # grey, or grey + alpha
        return decoded[:, :, 0]
    if channels in (3, 4):  # BGR or BGRA: reverse the colour channels, leave alpha out
        return decoded[:, :, 2::-1]
    raise InputError(f"cannot read '{file}': unsupported number of channels ({channels})")


def _grey_to_rgb(image: NDArray[np.float32]) -> NDArray[np.float32]:
    """(H, W) grey → (H, W, 3) with three equal channels; (H, W, 3) unchanged."""
    if image.ndim == 2:
        return np.repeat(image[:, :, np.newaxis], 3, axis=2)
    return image


@functools.lru_cache(maxsize=2)
def _decode_lut(bits: int) -> NDArray[np.float32]:
    """Cached, read-only sRGB decode table for ``bits``-bit codes."""
    table = srgb_decode_lut(bits)
    table.flags.writeable = False
    return table


def _check_finite(file: Path, image: NDArray[np.floating]) -> None:
    """Raise InputError if any value is NaN or infinite (they would poison every filter downstream)."""
    finite = np.isfinite(image)
    if not finite.all():
        count = int(finite.size - np.count_nonzero(finite))
        raise InputError(f"cannot read '{file}': {count} sample values are NaN or infinite")


def _read_exr(file: Path) -> NDArray[np.float32]:
    """OpenEXR → linear Rec.709 RGB (R, G, B channels, or Y for grey; chromaticities honoured)."""
    declared = declared_size(file)
    if declared is not None:
        check_decoded_size(file, *declared)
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
    _check_finite(file, image)

    chromaticities = header.get("chromaticities")
    if chromaticities is not None:
        image = _to_rec709(file, image, chromaticities, "chromaticities")
    return _grey_to_rgb(image[:, :, 0]) if image.shape[2] == 1 else image


def _to_rec709(file: Path, image: NDArray[np.float32], chromaticities: object, what: str) -> NDArray[np.float32]:
    """Convert linear RGB with the given 8 chromaticities (rx ry gx gy bx by wx wy) to Rec.709/D65."""
    try:
        values = np.asarray(chromaticities, dtype=np.float64).reshape(4, 2)
    except (TypeError, ValueError):
        raise InputError(
            f"cannot read '{file}': malformed {what} {_shown(chromaticities)} (expected 8 numbers)"
        ) from None
    primaries, white = values[:3], values[3]
    if _is_rec709(primaries, white):
        return image
    try:
        if not np.all(np.abs(values) <= _MAX_CHROMATICITY):
            raise ValueError("chromaticities out of range")
        # A header's numbers can make the matrix overflow or lose every digit (near-collinear
        # primaries, a white at y ≈ 0): computed quietly, then judged.
        with np.errstate(all="ignore"):
            matrix = rgb_to_linear_srgb_matrix(primaries, white)
        if not np.all(np.isfinite(matrix)):
            raise ValueError("no finite conversion")
    except ValueError:
        raise InputError(f"cannot read '{file}': invalid {what} {tuple(values.ravel().tolist())!r}") from None
    if image.shape[2] == 1:
        # A single Y channel has no primaries to convert; it is luminance in any RGB space.
        return image
    # Matrix product in float32, pixel by pixel (rgb_out = M @ rgb_in), keeping memory at image size.
    with np.errstate(over="ignore", invalid="ignore"):
        converted = image @ matrix.T.astype(np.float32)
    if not np.all(np.isfinite(converted)):
        raise InputError(f"cannot read '{file}': its values overflow float32 once converted from its {what}")
    return converted


#: Characters of a header value shown in a message.
_SHOWN_CHARACTERS = 80


def _shown(value: object) -> str:
    """A header attribute's value for a message: its repr, cut short — or its type, where the repr
    itself fails (OpenEXR's repr of an attribute of unknown type decodes its bytes as UTF-8)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - any failure of a binding's repr
        return f"(a value of type {type(value).__name__})"
    return text if len(text) <= _SHOWN_CHARACTERS else text[: _SHOWN_CHARACTERS - 1] + "…"


def _is_rec709(primaries: NDArray[np.float64], white: NDArray[np.float64]) -> bool:
    """Whether chromaticities are Rec.709/D65 to within the storage precision of file headers."""
    return bool(
        np.allclose(primaries, REC709_PRIMARIES_XY, rtol=0.0, atol=_SAME_CHROMATICITY_ATOL)
        and np.allclose(white, D65_WHITE_XY, rtol=0.0, atol=_SAME_CHROMATICITY_ATOL)
    )


def _read_radiance(file: Path) -> NDArray[np.float32]:
    """Radiance RGBE → linear RGB, undoing EXPOSURE/COLORCORR and honouring PRIMARIES."""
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
    decoded = _decode_with_opencv(file, data, ".hdr")
    if decoded.ndim != 3 or decoded.shape[2] != 3 or decoded.dtype != np.float32:
        raise InputError(f"cannot read '{file}': not a valid Radiance HDR image")
    rgb = decoded[:, :, ::-1]
    with np.errstate(over="ignore"):
        image = rgb * scale
    if not np.all(np.isfinite(image)):
        _check_finite(file, rgb)  # the file's own values first, then what undoing the factors made
        raise InputError(
            f"cannot read '{file}': its values overflow float32 once its EXPOSURE and COLORCORR factors are undone"
        )
    if primaries is not None:
        image = _to_rec709(file, image, primaries, "PRIMARIES")
    return image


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


#: The resolution line OpenCV's Radiance reader takes: rows top to bottom (-Y), columns left to right
#: (+X); the other orientations of the format are not read.
_RADIANCE_RESOLUTION = re.compile(rb"-Y +([0-9]+) +\+X +([0-9]+)[ \t]*")

#: Most pixels OpenCV decodes (its CV_IO_MAX_IMAGE_PIXELS default, 2³⁰): beyond it OpenCV raises, and
#: leaves behind the temporary copy of the file its Radiance reader decodes from. A header claiming
#: more is refused here, before OpenCV sees the file.
_MAX_OPENCV_PIXELS = 1 << 30

#: Most pixels a Radiance file can code per byte, with room to spare: flat pixels take 4 bytes, and a
#: run-length encoded scanline (the one compression OpenCV's reader decodes) two bytes for each run of
#: up to 127 values of each of its four components, so at most 16 pixels per byte. The bound is four
#: times that.
_RADIANCE_PIXELS_PER_BYTE = 64


def _check_radiance_resolution(file: Path, data: bytes, start: int) -> None:
    """Refuse a resolution line OpenCV does not read, or a size that OpenCV refuses or that the
    file's bytes cannot code — before a buffer of that size is allocated."""
    end = data.find(b"\n", start, start + 64)
    line = data[start:end] if end >= 0 else data[start : start + 64]
    match = _RADIANCE_RESOLUTION.fullmatch(line)
    if end < 0 or match is None:
        shown = line.decode("ascii", errors="replace")
        raise InputError(
            f"cannot read '{file}': unsupported Radiance resolution line {shown!r} (expected '-Y <height> +X <width>')"
        )
    height, width = int(match.group(1)), int(match.group(2))
    if height == 0 or width == 0:
        raise InputError(f"cannot read '{file}': an empty Radiance image ({width}x{height})")
    if height * width > min(_MAX_OPENCV_PIXELS, _RADIANCE_PIXELS_PER_BYTE * len(data)):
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


# --- private: output ---------------------------------------------------------------------------------

#: Rec.709 primaries and D65 white as an EXR ``chromaticities`` attribute (rx ry gx gy bx by wx wy).
_EXR_REC709_CHROMATICITIES = tuple(float(v) for v in np.concatenate([REC709_PRIMARIES_XY.ravel(), D65_WHITE_XY]))

#: Linear floats are sRGB-encoded in blocks of about this many samples, bounding the float64
#: temporaries of a large panorama to a few tens of MB.
_ENCODE_BLOCK_SAMPLES = 1 << 22


def _check_quality(quality: object) -> None:
    """Raise TypeError/ValueError unless ``quality`` is an int in 0–100."""
    if isinstance(quality, bool) or not isinstance(quality, (int, np.integer)):
        raise TypeError(f"quality must be an int in 0..100, got {type(quality).__name__}")
    if not 0 <= quality <= 100:
        raise ValueError(f"quality must be in 0..100, got {quality}")


def _prepare_for_output(image: NDArray, extension: str) -> NDArray:
    """Validate shape and dtype for the format; return the samples to store."""
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] != 3):
        raise ValueError(f"image must have shape (H, W, 3) or (H, W), got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ValueError(f"image must not be empty, got shape {image.shape}")
    kind = image.dtype.kind

    if extension == ".exr":
        if kind != "f":
            raise TypeError(f"an .exr image must be a float array of linear values, got dtype {image.dtype}")
        # Values beyond the float32 range become inf in the cast; the check below reports them.
        with np.errstate(over="ignore"):
            pixels = image.astype(np.float32)
        # NaN or inf in an EXR would be written faithfully and then refused by read_image.
        if not np.all(np.isfinite(pixels)):
            raise ValueError("image contains NaN or infinite values (or values beyond float32)")
        return pixels

    if image.dtype == np.uint8:
        return image
    if image.dtype == np.uint16:
        if extension != ".png":
            raise TypeError(f"a {extension} image must be uint8 or float, got dtype uint16")
        return image
    if kind == "f":
        return _encode_linear_to_srgb8(image)
    allowed = "uint8, uint16 or float" if extension == ".png" else "uint8 or float"
    raise TypeError(f"a {extension} image must be {allowed}, got dtype {image.dtype}")


def _encode_linear_to_srgb8(image: NDArray[np.floating]) -> NDArray[np.uint8]:
    """Linear floats → sRGB-encoded uint8 (clipped to [0, 1], rounded to nearest)."""
    if np.isnan(image).any():
        raise ValueError("image contains NaN values; cannot encode them as 8-bit sRGB")
    encoded = np.empty(image.shape, dtype=np.uint8)
    flat_in = image.reshape(image.shape[0], -1)
    flat_out = encoded.reshape(image.shape[0], -1)
    rows = max(1, _ENCODE_BLOCK_SAMPLES // flat_in.shape[1])
    # Block by rows so that the float64 temporaries of srgb_encode stay small for big panoramas.
    for start in range(0, flat_in.shape[0], rows):
        block = srgb_encode(flat_in[start : start + rows])  # clips to [0, 1] (±inf included)
        flat_out[start : start + rows] = np.rint(block * 255.0)
    return encoded


def _write_exr(temporary: Path, final: Path, pixels: NDArray[np.float32], quality: int) -> None:
    """float32 RGB (or grey as Y) → ZIP-compressed scanline EXR tagged Rec.709/D65."""
    del quality  # lossless format
    if pixels.ndim == 2:
        channels = {"Y": np.ascontiguousarray(pixels)}
    else:
        channels = {name: np.ascontiguousarray(pixels[:, :, i]) for i, name in enumerate("RGB")}
    header = {
        "compression": OpenEXR.ZIP_COMPRESSION,
        "type": OpenEXR.scanlineimage,
        "chromaticities": _EXR_REC709_CHROMATICITIES,
    }
    try:
        OpenEXR.File(header, channels).write(str(temporary))
    except Exception as error:  # OpenEXR reports I/O failures as RuntimeError
        message = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise OutputError(f"cannot write '{final}': OpenEXR failed ({message})") from None


def _write_with_opencv(temporary: Path, final: Path, pixels: NDArray, quality: int) -> None:
    """uint8/uint16 RGB or grey → PNG or JPEG bytes via OpenCV, written to ``temporary``."""
    extension = final.suffix.lower()
    # OpenCV expects BGR channel order.
    samples = pixels[:, :, ::-1] if pixels.ndim == 3 else pixels
    parameters = [cv2.IMWRITE_JPEG_QUALITY, int(quality)] if extension in (".jpg", ".jpeg") else []
    try:
        ok, encoded = cv2.imencode(extension, np.ascontiguousarray(samples), parameters)
    except cv2.error:
        ok, encoded = False, None
    if not ok or encoded is None:
        raise OutputError(f"cannot write '{final}': OpenCV could not encode the image as {_FORMAT_NAMES[extension]}")
    # Writing the bytes ourselves (not cv2.imwrite) gives real OS error messages and Unicode paths.
    with open(temporary, "wb") as stream:
        stream.write(encoded.tobytes())


#: Writer per output extension: (temporary path, final path for messages, samples, quality) → None.
_WRITERS: dict[str, Callable[[Path, Path, NDArray, int], None]] = {
    ".exr": _write_exr,
    ".png": _write_with_opencv,
    ".jpg": _write_with_opencv,
    ".jpeg": _write_with_opencv,
}

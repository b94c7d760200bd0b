"""Reading panoramas as linear Rec.709 RGB, and writing renders (docs/design.md §4): the public
functions, which pick a format's reader or writer by the file's extension.

Every image enters terrell as a float32 (H, W, 3) array of *linear* Rec.709/sRGB values (D65 white):

- 8- and 16-bit PNG, JPEG and TIFF are sRGB-encoded and are decoded with the IEC 61966-2-1 curve
  (through a lookup table); float TIFF is taken as linear. Decoding uses OpenCV
  (:mod:`terrell.io.opencv`).
- OpenEXR is linear; a ``chromaticities`` header attribute other than Rec.709/D65 is honoured
  (:mod:`terrell.io.exr`, with the OpenEXR package: this OpenCV build has no EXR codec).
- Radiance .hdr (RGBE) is linear; its ``EXPOSURE=``, ``COLORCORR=`` and ``PRIMARIES=`` header lines are
  honoured (:mod:`terrell.io.radiance`: the text header is parsed there, the pixels decoded by OpenCV).

Grey images become three equal channels; alpha is dropped. Anything that cannot be read raises
:class:`terrell.errors.InputError` with one line naming the file; no OpenCV or OpenEXR traceback escapes,
and neither do the libraries' own messages (:mod:`terrell.io._native`); damage the decoders only report
there refuses the file (:mod:`terrell.io.opencv`). Sizes in headers are checked before a buffer is
allocated for them (:func:`declared_size`: a PNG's IHDR, :mod:`terrell.io.png`; a JPEG's frame, which
must also fit what its bytes can code, :mod:`terrell.io.jpeg`; a TIFF's first directory,
:mod:`terrell.io.tiff`; an OpenEXR data window; a Radiance resolution line), and an image too large for
the memory available is an InputError too.

Output: ``.exr`` is float32 linear RGB, unclamped, ZIP-compressed, tagged Rec.709/D65; ``.png`` and
``.jpg`` take already-encoded uint8 (uint16 for PNG) as they are, or linear floats, which are clipped to
[0, 1] and sRGB-encoded to 8 bits. Every write goes through :func:`terrell.io.atomic.atomic_path`, so a
failed write never leaves a partial file.

References
----------
- IEC 61966-2-1:1999, *Default RGB colour space — sRGB*.
"""

from __future__ import annotations

import contextlib
import functools
import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.transfer import srgb_decode_lut, srgb_encode
from terrell.errors import InputError, OutputError
from terrell.io._decoded import grey_to_rgb
from terrell.io._files import as_path, check_input_file, describe_extension, os_reason
from terrell.io.atomic import atomic_path
from terrell.io.budget import check_decoded_size
from terrell.io.deepzoom import read_dzi
from terrell.io.exr import declared_exr_size, read_exr, read_exr_size, write_exr
from terrell.io.jpeg import check_jpeg_frame_size, jpeg_frame, jpeg_size
from terrell.io.opencv import (
    FORMAT_NAMES,
    decode_jpeg_in_place,
    decode_with_opencv,
    opencv_channels_to_rgb,
    read_codes_with_opencv,
    write_with_opencv,
)
from terrell.io.png import png_header, png_size
from terrell.io.radiance import declared_radiance_size, read_radiance
from terrell.io.tiff import tiff_layout

__all__ = [
    "SUPPORTED_INPUT_EXTENSIONS",
    "SUPPORTED_OUTPUT_EXTENSIONS",
    "declared_size",
    "decode_image_bytes",
    "read_image",
    "read_image_codes",
    "read_image_size",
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
            image = read_exr(file)
        elif extension == ".hdr":
            image = read_radiance(file)
        else:
            codes = _read_codes(file, extension)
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
        codes = _read_codes(file, extension)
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
    if extension == ".exr":
        return read_exr_size(file)
    image = read_image_codes(file)[0]
    return int(image.shape[1]), int(image.shape[0])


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
            return png_header(file)
        if extension in (".jpg", ".jpeg"):
            frame = jpeg_frame(file)
            return None if frame is None else (frame.width, frame.height, 3, 1)
        if extension in (".tif", ".tiff"):
            layout = tiff_layout(file)
            return (
                None
                if layout is None
                else (layout.width, layout.height, max(3, layout.samples), max(1, -(-layout.bits // 8)))
            )
        if extension == ".exr":
            return declared_exr_size(file)
        if extension == ".hdr":
            return declared_radiance_size(file)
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
    size = png_size(data) if extension == ".png" else jpeg_size(data)
    if size is None:
        raise InputError(f"cannot read '{file}': not a valid {FORMAT_NAMES[extension]} image")
    if size[0] > max_size[0] or size[1] > max_size[1]:
        raise InputError(
            f"cannot read '{file}': its header claims {size[0]}x{size[1]} pixels, more than a tile of "
            f"{max_size[0]}x{max_size[1]}"
        )
    decoded = decode_with_opencv(file, data, extension)
    if decoded.dtype not in (np.uint8, np.uint16):
        raise InputError(f"cannot read '{file}': unsupported sample type {decoded.dtype} (expected 8- or 16-bit)")
    return np.ascontiguousarray(grey_to_rgb(opencv_channels_to_rgb(file, decoded)))


# --- private: input ----------------------------------------------------------------------------------


@contextlib.contextmanager
def _memory_reported(file: Path) -> Iterator[None]:
    """A MemoryError while decoding ``file`` as an InputError naming it (the allocation's size, where
    numpy says it)."""
    try:
        yield
    except MemoryError as error:
        reason = " ".join(str(error).split()) or "out of memory"
        raise InputError(f"cannot read '{file}': not enough memory to decode it ({reason})") from None


def _read_codes(file: Path, extension: str) -> NDArray:
    """PNG, JPEG or TIFF → RGB (H, W, 3) as stored (:func:`terrell.io.opencv.read_codes_with_opencv`),
    the size its header declares checked first."""
    if extension in (".jpg", ".jpeg"):
        frame = jpeg_frame(file)
        if frame is not None:
            check_jpeg_frame_size(file, frame)
            check_decoded_size(file, frame.width, frame.height, 3, 1)
            # A whole JPEG is decoded into one buffer of the frame's size; anything else, or a JPEG
            # OpenCV did not decode so, from its bytes (which reports what is wrong).
            if frame.complete:
                rgb = decode_jpeg_in_place(file, frame)
                if rgb is not None:
                    return rgb
    else:
        declared = declared_size(file)
        if declared is not None:
            check_decoded_size(file, *declared)
    return read_codes_with_opencv(file, extension)


@functools.lru_cache(maxsize=2)
def _decode_lut(bits: int) -> NDArray[np.float32]:
    """Cached, read-only sRGB decode table for ``bits``-bit codes."""
    table = srgb_decode_lut(bits)
    table.flags.writeable = False
    return table


# --- private: output ---------------------------------------------------------------------------------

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


#: Writer per output extension: (temporary path, final path for messages, samples, quality) → None.
_WRITERS: dict[str, Callable[[Path, Path, NDArray, int], None]] = {
    ".exr": write_exr,
    ".png": write_with_opencv,
    ".jpg": write_with_opencv,
    ".jpeg": write_with_opencv,
}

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
:class:`terrell.errors.InputError` with one line naming the file; no OpenCV or OpenEXR traceback escapes.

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

import functools
import os
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import OpenEXR
from numpy.typing import ArrayLike, NDArray

from terrell.colour.spaces import D65_WHITE_XY, REC709_PRIMARIES_XY, rgb_to_linear_srgb_matrix
from terrell.colour.transfer import srgb_decode_lut, srgb_encode
from terrell.errors import InputError, OutputError
from terrell.io._files import as_path, check_input_file, describe_extension, os_reason, read_bytes
from terrell.io.atomic import atomic_path

__all__ = [
    "SUPPORTED_INPUT_EXTENSIONS",
    "SUPPORTED_OUTPUT_EXTENSIONS",
    "read_image",
    "read_image_codes",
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
    codes = _read_codes_with_opencv(file, extension)
    if codes.dtype == np.float32:
        return codes, "linear"
    return codes, "srgb"


def write_image(
    path: str | os.PathLike[str], image: ArrayLike, *, quality: int = 95
) -> None:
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

#: At most this many bytes of a Radiance file are searched for the blank line ending its text header
#: (real headers are a few hundred bytes; this bounds the work on a file that is not Radiance at all).
_MAX_RADIANCE_HEADER_BYTES = 1 << 16


def _decode_with_opencv(file: Path, data: bytes, extension: str) -> NDArray:
    """OpenCV's decoding of ``data`` (BGR order, native depth), or an InputError."""
    try:
        # imdecode from bytes rather than imread: it handles non-ASCII paths everywhere and never
        # confuses "cannot open" with "cannot decode" (the file was read above, with its own errors).
        decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        decoded = None
    if decoded is None or decoded.size == 0:
        raise InputError(f"cannot read '{file}': not a valid {_FORMAT_NAMES[extension]} image")
    return decoded


def _read_codes_with_opencv(file: Path, extension: str) -> NDArray:
    """PNG, JPEG or TIFF → RGB (H, W, 3) as stored: uint8/uint16 codes, or float32 (finite) for float
    TIFF. C-contiguous and owning its data (three-channel images are turned round in place)."""
    if extension in (".jpg", ".jpeg"):
        rgb = _decode_jpeg_in_place(file)
        if rgb is not None:
            return rgb
    decoded = _decode_with_opencv(file, read_bytes(file), extension)
    if decoded.dtype not in (np.uint8, np.uint16) and decoded.dtype.kind != "f":
        raise InputError(
            f"cannot read '{file}': unsupported sample type {decoded.dtype} "
            "(expected 8- or 16-bit unsigned, or float)"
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


def _decode_jpeg_in_place(file: Path) -> NDArray[np.uint8] | None:
    """A JPEG decoded by OpenCV straight into an RGB buffer allocated here from the size in its header,
    or None where that cannot be done (the caller then decodes from the file's bytes, with its errors).

    ``cv2.imdecode`` and a plain ``cv2.imread`` hold a second full-size image while they decode (a
    12000×6000 panorama peaked at 2 × 206 MiB); ``cv2.imread`` into a given array of the right shape
    (OpenCV ≥ 4.11) writes into it and nothing else. The EXIF orientation is ignored, as everywhere in
    terrell: a panorama's pixels are used as stored.
    """
    size = _jpeg_size(file)
    if size is None:
        return None
    rgb = np.empty((size[0], size[1], 3), dtype=np.uint8)
    try:
        decoded = cv2.imread(os.fspath(file), rgb, cv2.IMREAD_COLOR_RGB | cv2.IMREAD_IGNORE_ORIENTATION)
    except (cv2.error, TypeError, AttributeError):
        return None  # an OpenCV without the overload or the flag, or a path it cannot open
    if decoded is None or decoded.size == 0:
        return None
    # OpenCV reallocates if the header misled us (the result is still right, only not in place).
    return decoded if decoded.flags.c_contiguous and decoded.flags.owndata else np.ascontiguousarray(decoded)


#: JPEG start-of-frame markers (SOF0–SOF15 less DHT, JPG and DAC), which carry the image size.
_JPEG_FRAME_MARKERS = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}


def _jpeg_size(file: Path) -> tuple[int, int] | None:
    """(height, width) from a JPEG's start-of-frame segment, walking the marker segments before it;
    None for anything unexpected (the full decoder then reports what is wrong).

    The file must also end with the end-of-image marker: decoding into a given array, OpenCV fills
    the missing part of a truncated file with grey instead of failing, so such files (and those with
    data appended after the image) go the way that reports them.
    """
    try:
        with open(file, "rb") as stream:
            stream.seek(-2, os.SEEK_END)
            if stream.read(2) != b"\xff\xd9":
                return None
            stream.seek(0)
            if stream.read(2) != b"\xff\xd8":
                return None
            while True:
                marker = stream.read(2)
                if len(marker) != 2 or marker[0] != 0xFF:
                    return None
                while marker[1] == 0xFF:  # fill bytes before a marker
                    marker = marker[1:] + stream.read(1)
                length_bytes = stream.read(2)
                if len(length_bytes) != 2:
                    return None
                length = int.from_bytes(length_bytes, "big")
                if marker[1] in _JPEG_FRAME_MARKERS:
                    frame = stream.read(5)  # precision, height, width
                    if len(frame) != 5:
                        return None
                    height, width = int.from_bytes(frame[1:3], "big"), int.from_bytes(frame[3:5], "big")
                    return (height, width) if height > 0 and width > 0 else None
                if length < 2 or marker[1] == 0xDA:  # a scan before any frame: not a JPEG we know
                    return None
                stream.seek(length - 2, os.SEEK_CUR)
    except OSError:
        return None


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
    try:
        exr = OpenEXR.File(str(file), separate_channels=True)
        header = exr.header()
        channels = {name: channel.pixels for name, channel in exr.channels().items()}
    except Exception:  # OpenEXR raises RuntimeError, ValueError and others for bad files
        raise InputError(f"cannot read '{file}': not a valid OpenEXR image") from None

    names = set(channels)
    if {"R", "G", "B"} <= names:
        planes = [channels["R"], channels["G"], channels["B"]]
    elif "RY" in names or "BY" in names:
        raise InputError(
            f"cannot read '{file}': luminance/chroma (Y, RY, BY) OpenEXR images are not supported"
        )
    elif "Y" in names:
        planes = [channels["Y"]]
    else:
        found = ", ".join(sorted(names)) or "none"
        raise InputError(f"cannot read '{file}': no R, G, B or Y channels (found: {found})")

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


def _to_rec709(
    file: Path, image: NDArray[np.float32], chromaticities: object, what: str
) -> NDArray[np.float32]:
    """Convert linear RGB with the given 8 chromaticities (rx ry gx gy bx by wx wy) to Rec.709/D65."""
    try:
        values = np.asarray(chromaticities, dtype=np.float64).reshape(4, 2)
    except (TypeError, ValueError):
        raise InputError(f"cannot read '{file}': malformed {what} {chromaticities!r}") from None
    primaries, white = values[:3], values[3]
    if _is_rec709(primaries, white):
        return image
    try:
        matrix = rgb_to_linear_srgb_matrix(primaries, white)
    except ValueError:
        raise InputError(
            f"cannot read '{file}': invalid {what} {tuple(values.ravel().tolist())!r}"
        ) from None
    if image.shape[2] == 1:
        # A single Y channel has no primaries to convert; it is luminance in any RGB space.
        return image
    # Matrix product in float32, pixel by pixel (rgb_out = M @ rgb_in), keeping memory at image size.
    return image @ matrix.T.astype(np.float32)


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
    decoded = _decode_with_opencv(file, data, ".hdr")
    if decoded.ndim != 3 or decoded.shape[2] != 3 or decoded.dtype != np.float32:
        raise InputError(f"cannot read '{file}': not a valid Radiance HDR image")
    rgb = decoded[:, :, ::-1]
    # Radiance: the stored values are the original ones times all EXPOSURE (and, per channel,
    # COLORCORR) factors; dividing restores the original radiance.
    scale = (1.0 / (exposure * colour_correction)).astype(np.float32)
    image = rgb * scale
    _check_finite(file, image)
    if primaries is not None:
        image = _to_rec709(file, image, primaries, "PRIMARIES")
    return image


def _parse_radiance_header(
    file: Path, data: bytes
) -> tuple[float, NDArray[np.float64], NDArray[np.float64] | None]:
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
                f"cannot read '{file}': unsupported Radiance format {value.strip()!r} "
                "(expected 32-bit_rle_rgbe)"
            )
        if key == "EXPOSURE":
            # EXPOSURE lines are cumulative: each later processing step multiplied the values again.
            exposure *= _positive_numbers(file, key, value, 1)[0]
        elif key == "COLORCORR":
            colour_correction = colour_correction * _positive_numbers(file, key, value, 3)
        elif key == "PRIMARIES":
            numbers = _numbers(file, key, value, 8)
            # Writers that know nothing of colour put all zeros here (e.g. Photoshop): no information.
            primaries = None if not np.any(numbers) else numbers
    return exposure, colour_correction, primaries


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
        raise InputError(
            f"cannot read '{file}': invalid header line '{key}={value.strip()}' (expected values > 0)"
        )
    return numbers


# --- private: output ---------------------------------------------------------------------------------

#: Rec.709 primaries and D65 white as an EXR ``chromaticities`` attribute (rx ry gx gy bx by wx wy).
_EXR_REC709_CHROMATICITIES = tuple(
    float(v) for v in np.concatenate([REC709_PRIMARIES_XY.ravel(), D65_WHITE_XY])
)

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
            raise TypeError(
                f"an .exr image must be a float array of linear values, got dtype {image.dtype}"
            )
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
        raise OutputError(
            f"cannot write '{final}': OpenCV could not encode the image as {_FORMAT_NAMES[extension]}"
        )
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

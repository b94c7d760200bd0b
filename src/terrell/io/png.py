"""PNG's image header (IHDR), read without decoding: the size and sample layout a PNG decodes to.

The loader checks a file's declared size against the decode budget before any decoder allocates a
buffer for it (:func:`terrell.io.images.declared_size`), and a tile of a tiled panorama against the
tile size (:func:`terrell.io.images.decode_image_bytes`). Pixels are decoded by OpenCV
(:mod:`terrell.io.opencv`).

References
----------
- ISO/IEC 15948:2004, W3C *Portable Network Graphics (PNG) Specification (Second Edition)*, §5.2 (the
  signature) and §11.2.2 (IHDR: width, height, bit depth, colour type). https://www.w3.org/TR/png/
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["png_header", "png_size"]

#: PNG's signature, and the colour types' channel counts (grey, RGB, palette → RGB, grey+alpha, RGBA).
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}

#: Bytes from the start of a PNG to the end of its IHDR chunk's data: the signature (8), the chunk's
#: length and type (8) and its 13 bytes of data, then its CRC (4).
_IHDR_END = 33


def png_header(file: Path) -> tuple[int, int, int, int] | None:
    """(width, height, channels ≥ 3, bytes per sample) from a PNG file's IHDR chunk, or None.

    Raises
    ------
    OSError
        If the file cannot be opened or read.
    """
    with open(file, "rb") as stream:
        return _png_ihdr(stream.read(_IHDR_END))


def png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from the IHDR chunk of a PNG held in memory, or None."""
    header = _png_ihdr(data[:_IHDR_END])
    return None if header is None else header[:2]


def _png_ihdr(head: bytes) -> tuple[int, int, int, int] | None:
    """(width, height, channels ≥ 3, bytes per sample) from a PNG's first 33 bytes, or None."""
    if len(head) < _IHDR_END or not head.startswith(_PNG_SIGNATURE) or head[12:16] != b"IHDR":
        return None
    width, height = int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")
    depth, colour = head[24], head[25]
    if width == 0 or height == 0 or colour not in _PNG_CHANNELS:
        return None
    # Grey ends up as three equal channels: a decode needs room for at least 3.
    return width, height, max(3, _PNG_CHANNELS[colour]), 2 if depth == 16 else 1

"""A TIFF's first directory, read without decoding: size, samples, bits and layout (tiled, BigTIFF,
with SubIFDs).

What it says decides how a TIFF is read: a strip TIFF is decoded whole by OpenCV
(:mod:`terrell.io.opencv`), a tiled or pyramidal one a tile at a time (:mod:`terrell.io.tiled`); and
the size it declares is checked against the decode budget before any buffer is allocated
(:func:`terrell.io.images.declared_size`).

References
----------
- Adobe, *TIFF Revision 6.0* (1992): §2 (the header and image file directories), tags 256 ImageWidth,
  257 ImageLength, 258 BitsPerSample, 277 SamplesPerPixel, 322 TileWidth (Section 15), 330 SubIFDs
  (TIFF Technical Note 1).
- *BigTIFF* (the 64-bit variant: version 43, 8-byte offsets and counts):
  https://www.awaresystems.be/imaging/tiff/bigtiff.html
"""

from __future__ import annotations

import os
from typing import Literal, NamedTuple

from terrell.io._files import as_path

__all__ = ["TiffLayout", "tiff_layout"]

#: Most entries read from a TIFF directory (real ones hold a few dozen).
_MAX_TIFF_ENTRIES = 4096

#: The tags read (TIFF 6.0 numbers).
_IMAGE_WIDTH, _IMAGE_LENGTH, _BITS_PER_SAMPLE, _SAMPLES_PER_PIXEL = 256, 257, 258, 277
_TILE_WIDTH, _SUB_IFDS = 322, 330

#: Bytes of one value of the field types a size can have: SHORT, LONG and (BigTIFF) LONG8.
_TYPE_BYTES = {3: 2, 4: 4, 16: 8}


class TiffLayout(NamedTuple):
    """What a TIFF's first directory says (:func:`tiff_layout`)."""

    width: int
    height: int
    samples: int
    bits: int
    tiled: bool
    bigtiff: bool
    subifds: bool


def tiff_layout(path: str | os.PathLike[str]) -> TiffLayout | None:
    """Size, samples per pixel, bits per sample and layout (tiled, BigTIFF, with SubIFDs) of a TIFF's
    first directory, read from its header alone (classic and BigTIFF, either byte order); None for
    anything unexpected.

    Raises
    ------
    TypeError
        If ``path`` is not a str or path-like object.
    """
    try:
        with open(as_path(path), "rb") as stream:
            head = stream.read(16)
            if len(head) < 8 or head[:2] not in (b"II", b"MM"):
                return None
            order: Literal["little", "big"] = "little" if head[:2] == b"II" else "big"

            def number(raw: bytes) -> int:
                return int.from_bytes(raw, order)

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
            # Each entry: tag, field type, count of values, then the values (or their offset).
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
                width = _TYPE_BYTES.get(kind)
                if width is None:
                    return None
                # The first value sits in the entry when the values fit it (byte order as the file's).
                return number(value[:width])

            width, height = first(_IMAGE_WIDTH), first(_IMAGE_LENGTH)
            if not width or not height:
                return None
            samples, bits = first(_SAMPLES_PER_PIXEL, 1), first(_BITS_PER_SAMPLE, 1)
            if _BITS_PER_SAMPLE in tags and tags[_BITS_PER_SAMPLE][1] * 2 > value_size:
                # The bits of several samples are listed elsewhere; they are one size in practice.
                stream.seek(number(tags[_BITS_PER_SAMPLE][2][:value_size]))
                bits = number(stream.read(2))
            if not samples or not bits:
                return None
            return TiffLayout(
                int(width), int(height), int(samples), int(bits), _TILE_WIDTH in tags, bigtiff, _SUB_IFDS in tags
            )
    except (OSError, ValueError):
        return None

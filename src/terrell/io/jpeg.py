"""A JPEG's frame header, read without decoding: its size, its coding, and whether the file is whole.

The frame header (the start-of-frame segment, after whatever application segments a camera wrote)
gives the size a JPEG decodes to. terrell reads it before any decoder allocates a buffer: to refuse a
frame that claims more pixels than the file's bytes can code, to check the size against the decode
budget (:mod:`terrell.io.budget`), and to allocate the one buffer OpenCV decodes into
(:func:`terrell.io.opencv.decode_jpeg_in_place`). The pixels are decoded by OpenCV.

References
----------
- ITU-T T.81 | ISO/IEC 10918-1, *Digital compression and coding of continuous-tone still images*
  (1992): Annex B (markers; B.2.2, the frame header; the SOFn markers of Table B.1).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import NamedTuple

from terrell.errors import InputError

__all__ = ["JpegFrame", "check_jpeg_frame_size", "jpeg_frame", "jpeg_size"]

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

#: The start-of-image and end-of-image markers, and the start-of-scan marker's code.
_START_OF_IMAGE = b"\xff\xd8"
_END_OF_IMAGE = b"\xff\xd9"
_START_OF_SCAN = 0xDA


class JpegFrame(NamedTuple):
    """What a JPEG's start-of-frame says: its size and coding, and whether the file ends as one must."""

    height: int
    width: int
    marker: int
    complete: bool


def jpeg_frame(file: Path) -> JpegFrame | None:
    """The frame header of a JPEG file, walking the marker segments before it; None for anything
    unexpected (the full decoder then reports what is wrong).

    ``complete`` says whether the file ends with the end-of-image marker: decoding into a given array,
    OpenCV fills the missing part of a truncated file with grey instead of failing, so such files (and
    those with data appended after the image) go the way that reports them.
    """
    try:
        with open(file, "rb") as stream:
            stream.seek(-2, os.SEEK_END)
            complete = stream.read(2) == _END_OF_IMAGE
            stream.seek(0)
            if stream.read(2) != _START_OF_IMAGE:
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
                    return JpegFrame(height, width, marker[1], complete) if height > 0 and width > 0 else None
                if length < 2 or marker[1] == _START_OF_SCAN:  # a scan before any frame: not a JPEG we know
                    return None
                stream.seek(length - 2, os.SEEK_CUR)
    except OSError:
        return None


def jpeg_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from the frame header of a JPEG held in memory, or None."""
    if not data.startswith(_START_OF_IMAGE):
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
        if length < 2 or marker == _START_OF_SCAN:
            return None
        at += 2 + length
    return None


def check_jpeg_frame_size(file: Path, frame: JpegFrame) -> None:
    """Refuse a Huffman-coded JPEG whose frame claims more pixels than its bytes can code.

    Raises
    ------
    InputError
        If ``frame`` (read from ``file``) claims more pixels than a Huffman code of the file's length
        can hold (at most 1024 a byte, with room to spare).
    """
    size = file.stat().st_size
    if frame.marker in _JPEG_HUFFMAN_FRAMES and frame.height * frame.width > _JPEG_PIXELS_PER_BYTE * size:
        raise InputError(
            f"cannot read '{file}': not a valid JPEG image (its frame header claims "
            f"{frame.width}x{frame.height} pixels, more than its {size} bytes can code)"
        )

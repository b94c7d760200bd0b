"""No decompression bombs (terrell.io.budget): every decoder reads the size its header declares and
refuses, unallocated and in one line that points to ``terrell tile``, an image too large to decode
whole. The files are a few bytes each with crafted headers; nothing large is allocated.
"""

from __future__ import annotations

import struct
import zlib

import cv2
import numpy as np
import OpenEXR
import pytest
import tifffile

from terrell.errors import InputError
from terrell.io.budget import format_bytes, parse_size
from terrell.io.images import declared_size, read_image, read_image_codes, read_image_size
from terrell.sources import load_panorama

TILE_HINT = r"convert it with `terrell tile .* -o .*\.tif` and render from that"


def png_declaring(path, width, height, depth=8, colour=2):
    """A PNG signature and IHDR claiming ``width`` × ``height``, one tiny IDAT, IEND."""

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" * 16)) + chunk(b"IEND", b"")
    )
    return path


def test_sizes_and_messages():
    assert parse_size("4G") == 4 << 30 and parse_size("512MiB") == 512 << 20 and parse_size("1.5k") == 1536
    with pytest.raises(ValueError):
        parse_size("lots")
    assert format_bytes(12 << 30) == "12.0 GiB" and format_bytes(17) == "17 bytes"


def test_a_png_declaring_65536_by_32768_is_refused_before_decoding(tmp_path):
    path = png_declaring(tmp_path / "panorama.png", 65536, 32768)
    assert path.stat().st_size < 100 and declared_size(path) == (65536, 32768, 3, 1)
    for reader in (read_image, read_image_codes, load_panorama):
        with pytest.raises(
            InputError, match=rf"65536×32768 RGB needs 6.0 GiB decoded, more than the 4.0 GiB budget .*; {TILE_HINT}"
        ):
            reader(path)
    with pytest.raises(InputError, match="16.0 GiB"):  # 16-bit RGBA
        read_image(png_declaring(tmp_path / "deep.png", 65536, 32768, depth=16, colour=6))


def test_a_tiff_declaring_a_huge_size_is_refused(tmp_path):
    path = tmp_path / "huge.tif"
    tifffile.imwrite(path, np.zeros((4, 8, 3), np.uint16), photometric="rgb")
    data = bytearray(path.read_bytes())
    # ImageWidth and ImageLength in the first directory (little-endian classic TIFF from tifffile).
    directory = int.from_bytes(data[4:8], "little")
    for k in range(int.from_bytes(data[directory : directory + 2], "little")):
        entry = directory + 2 + 12 * k
        tag = int.from_bytes(data[entry : entry + 2], "little")
        if tag in (256, 257):
            data[entry + 2 : entry + 4] = (4).to_bytes(2, "little")  # LONG
            data[entry + 8 : entry + 12] = (100000 if tag == 256 else 50000).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"100000×50000 RGB needs 27.9 GiB decoded"):
        read_image(path)
    with pytest.raises(InputError, match="27.9 GiB"):  # a striped TIFF's size is decoded: refused too
        read_image_size(path)


def test_an_exr_declaring_a_huge_data_window_is_refused(tmp_path):
    path = tmp_path / "huge.exr"
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    OpenEXR.File(
        header,
        {"R": np.zeros((2, 2), np.float32), "G": np.zeros((2, 2), np.float32), "B": np.zeros((2, 2), np.float32)},
    ).write(str(path))
    data = path.read_bytes()
    at = data.index(b"dataWindow\0box2i\0") + len(b"dataWindow\0box2i\0") + 4
    crafted = data[:at] + struct.pack("<iiii", 0, 0, 99999, 49999) + data[at + 16 :]
    path.write_bytes(crafted)
    with pytest.raises(InputError, match=r"100000×50000 RGB needs 55.9 GiB decoded"):
        read_image(path)


def test_a_radiance_file_and_a_jpeg_over_a_smaller_budget_are_refused(tmp_path, monkeypatch):
    # Their headers are first checked against what their bytes can code (a few bytes cannot code a
    # huge image: another one-line refusal), so the budget is lowered here instead.
    monkeypatch.setenv("TERRELL_DECODE_BUDGET", "64K")
    hdr = tmp_path / "sky.hdr"
    hdr.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100 +X 200\n" + bytes(4 * 200 * 100))
    with pytest.raises(InputError, match=r"200×100 RGB needs 234.4 KiB decoded, more than the 64.0 KiB budget"):
        read_image(hdr)
    ok, encoded = cv2.imencode(".jpg", np.zeros((200, 400, 3), np.uint8))
    jpeg = tmp_path / "pano.jpg"
    jpeg.write_bytes(encoded.tobytes())
    for reader in (read_image, read_image_codes):
        with pytest.raises(
            InputError, match=rf"400×200 RGB needs 234.4 KiB decoded, more than the 64.0 KiB budget .*; {TILE_HINT}"
        ):
            reader(jpeg)


def test_a_bad_budget_variable_is_one_line(tmp_path, monkeypatch):
    monkeypatch.setenv("TERRELL_DECODE_BUDGET", "plenty")
    with pytest.raises(InputError, match="TERRELL_DECODE_BUDGET: expected a size"):
        read_image(png_declaring(tmp_path / "p.png", 4, 2))

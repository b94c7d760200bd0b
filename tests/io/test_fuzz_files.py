"""No traceback, ever, from the image readers: fuzzed JPEG, PNG, TIFF, OpenEXR and Radiance files, spectral
channel names and EXRs, and file names of every shape are each read or refused in one line, quietly,
within the deadline and memory budget, leaving no file behind (the rules and the worker that judges
each case: ``tests/fuzzing.py``). Then one regression test for each bug the fuzzing found, and the
CLI's stderr on corrupt files: exactly terrell's one line, no library's.
"""

from __future__ import annotations

import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from fuzzing import TARGETS, Case, check, fuzz_settings, seed_images, shared_worker
from hypothesis import given

from terrell.errors import InputError
from terrell.io.images import read_image, read_image_codes
from terrell.io.spectral_exr import is_spectral_exr, read_spectral_exr
from terrell.sources import load_panorama

# --- fuzzing ----------------------------------------------------------------------------------------


@fuzz_settings(40)
@given(case=TARGETS["jpeg"].strategy())
def test_fuzzed_jpeg_files(case):
    check(case)


@fuzz_settings(30)
@given(case=TARGETS["png"].strategy())
def test_fuzzed_png_files(case):
    check(case)


@fuzz_settings(25)
@given(case=TARGETS["tiff"].strategy())
def test_fuzzed_tiff_files(case):
    check(case)


@fuzz_settings(25)
@given(case=TARGETS["exr"].strategy())
def test_fuzzed_exr_files(case):
    check(case)


@fuzz_settings(20)
@given(case=TARGETS["hdr"].strategy())
def test_fuzzed_radiance_files(case):
    check(case)


@fuzz_settings(30)
@given(case=TARGETS["hdr-header"].strategy())
def test_fuzzed_radiance_headers(case):
    check(case)


@fuzz_settings(60)
@given(case=TARGETS["spectral-name"].strategy())
def test_fuzzed_spectral_channel_names(case):
    check(case)


@fuzz_settings(25)
@given(case=TARGETS["spectral-exr"].strategy())
def test_fuzzed_spectral_exr_files(case):
    check(case)


@fuzz_settings(30)
@given(case=TARGETS["paths"].strategy())
def test_fuzzed_file_names(case):
    check(case)


# --- regressions: one per bug the fuzzing found -----------------------------------------------------


def refused(case: Case) -> str:
    """The one-line message a case is refused with (the worker checks nothing was printed, no memory
    beyond the budget was used and no file was left)."""
    verdict = check(case)
    assert verdict.outcome == "error", verdict.report()
    return verdict.message


def jpeg_frame_offset(data: bytes) -> int:
    """Offset of the height field of a JPEG's SOF0 frame header."""
    return data.index(b"\xff\xc0") + 5


def test_jpeg_with_missing_data_is_refused_quietly():
    """Cut short and given back its end-of-image marker, a JPEG was decoded with the rest greyed while
    libjpeg printed "Corrupt JPEG data: premature end of data segment" on stderr."""
    data = seed_images()["rgb.jpg"]
    message = refused(Case("jpeg", {"cut.jpg": data[: len(data) * 3 // 4] + b"\xff\xd9"}, "cut.jpg"))
    # libjpeg's words depend on where the data stop: "Premature end of JPEG file", or "Corrupt JPEG
    # data: premature end of data segment".
    assert re.search(r"not a valid JPEG image \(libjpeg: .*[Pp]remature end of", message), message


def test_jpeg_frame_claiming_more_pixels_than_its_bytes_is_refused_before_allocating():
    """A frame header of 65535 × 65535 made the in-place decoder allocate 12 GiB (MemoryError)."""
    data = bytearray(seed_images()["rgb.jpg"])
    at = jpeg_frame_offset(data)
    data[at : at + 4] = struct.pack(">HH", 0xFFFF, 0xFFFF)
    message = refused(Case("jpeg", {"huge.jpg": bytes(data)}, "huge.jpg"))
    assert f"its frame header claims 65535x65535 pixels, more than its {len(data)} bytes can code" in message


@pytest.mark.parametrize("seed", ["rgb.jpg", "progressive.jpg"])
def test_jpeg_that_opencv_does_not_decode_in_place_is_not_read_as_garbage(tmp_path, seed):
    """A frame header of 2 × 65535: cv2.imread into the buffer allocated for it reported success
    without writing a pixel (no libjpeg message either), so read_image returned uninitialised memory,
    different on every read. (cv2.imdecode of the same bytes fails, as it should.)"""
    data = bytearray(seed_images()[seed])
    at = max(data.find(b"\xff\xc0"), data.find(b"\xff\xc2")) + 5
    data[at : at + 4] = struct.pack(">HH", 2, 65535)
    (tmp_path / "wide.jpg").write_bytes(bytes(data))
    for reader in (read_image, read_image_codes):
        with pytest.raises(InputError, match="not a valid JPEG image"):
            reader(tmp_path / "wide.jpg")


def test_jpeg_too_large_for_the_memory_budget_is_an_input_error():
    """A frame of 20000 × 20000 pixels in a file padded (comment segments) to what so many pixels
    need: within the memory budget the allocation fails, and that is an InputError, not a MemoryError."""
    data = seed_images()["rgb.jpg"]
    at = jpeg_frame_offset(data)
    framed = data[:at] + struct.pack(">HH", 20000, 20000) + data[at + 4 :]
    comment = b"\xff\xfe" + struct.pack(">H", 65535) + bytes(65533)
    padded = framed[:2] + comment * 13 + framed[2:]
    message = refused(Case("jpeg", {"big.jpg": padded}, "big.jpg"))
    if shared_worker().memory_limit_mib is not None:
        assert "not enough memory" in message
    else:  # no memory limit here: the decoder runs and libjpeg reports the missing data
        assert "libjpeg" in message


def test_tiff_whose_strips_cannot_be_located_is_refused():
    """PlanarConfiguration switched to separate planes (one strip each) with one strip listed: libtiff
    ignored StripOffsets and StripByteCounts, and OpenCV returned a buffer it had not filled, so that
    the pixels differed from read to read (NaN now and then)."""
    data = bytearray(seed_images()["float.tif"])
    assert data[:2] == b"II"  # OpenCV writes little-endian TIFF
    directory = int.from_bytes(data[4:8], "little")
    for k in range(int.from_bytes(data[directory : directory + 2], "little")):
        entry = directory + 2 + 12 * k
        if int.from_bytes(data[entry : entry + 2], "little") == 284:  # PlanarConfiguration
            data[entry + 8 : entry + 10] = (2).to_bytes(2, "little")  # separate planes
    message = refused(Case("tiff", {"planes.tif": bytes(data)}, "planes.tif"))
    assert (
        'not a valid TIFF image (libtiff: TIFFFetchStripThing: Incorrect count for "StripOffsets"; tag ignored)'
        in message
    )


def write_exr(path: Path, channels: dict, header: dict | None = None) -> Path:
    OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **(header or {})}, channels
    ).write(str(path))
    return path


def test_channel_names_with_line_breaks_are_listed_on_one_line(tmp_path):
    """An EXR without R, G, B or Y listed its channels' names as they were: a name holding \\x1d (a
    line boundary for str.splitlines) broke the message in two."""
    plane = np.ones((2, 4), np.float32)
    path = write_exr(tmp_path / "odd.exr", {"Z\x1dA": plane, "a\nb": plane})
    for reader in (read_image, read_spectral_exr):
        with pytest.raises(InputError) as info:
            reader(path)
        message = str(info.value)
        assert message.splitlines() == [message]
        assert "'Z\\x1dA'" in message and "'a\\nb'" in message


def test_exr_attribute_whose_repr_fails_is_described_by_its_type(tmp_path):
    """A chromaticities attribute retyped (its type name not UTF-8) comes back as an OpaqueAttribute
    whose repr raises UnicodeDecodeError; the message quoted that repr."""
    data = bytearray(seed_images()["ap1.exr"])
    at = data.index(b"chromaticities\x00chromaticities\x00") + len(b"chromaticities\x00")
    data[at : at + 14] = b"chromaticiti\xb3x"
    (tmp_path / "opaque.exr").write_bytes(bytes(data))
    with pytest.raises(InputError, match=r"malformed chromaticities \(a value of type OpaqueAttribute\)"):
        read_image(tmp_path / "opaque.exr")


def radiance(header_lines: list[bytes], resolution: bytes = b"-Y 1 +X 2") -> bytes:
    """A flat (not run-length encoded) 2 × 1 Radiance file with the given header lines."""
    pixels = bytes([128, 64, 32, 129, 10, 200, 90, 130])
    return (
        b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n"
        + b"".join(line + b"\n" for line in header_lines)
        + b"\n"
        + resolution
        + b"\n"
        + pixels
    )


def test_radiance_resolution_beyond_opencv_leaves_no_temporary_file():
    """-Y 65536 +X 65536 made OpenCV raise (more than 2³⁰ pixels) after writing the file's bytes to a
    temporary file it then left behind, one per read."""
    message = refused(Case("hdr-header", {"huge.hdr": radiance([], b"-Y 65536 +X 65536")}, "huge.hdr"))
    assert "its resolution line claims 65536x65536 pixels" in message


def test_radiance_exposure_that_cannot_be_undone_is_refused_without_a_warning(tmp_path):
    """EXPOSURE=1e-320 divided to infinity with numpy's RuntimeWarning on the terminal (an error here:
    the suite turns RuntimeWarnings into errors)."""
    (tmp_path / "dim.hdr").write_bytes(radiance([b"EXPOSURE=1e-320"]))
    with pytest.raises(
        InputError, match=r"its EXPOSURE and COLORCORR factors \(1e-320, 1e-320, 1e-320\) cannot be undone"
    ):
        read_image(tmp_path / "dim.hdr")


def test_radiance_primaries_with_no_finite_conversion_are_refused(tmp_path):
    """Primaries far outside any gamut (or collinear) gave overflowing matrices and RuntimeWarnings."""
    (tmp_path / "wide.hdr").write_bytes(radiance([b"PRIMARIES=1e200 1 0 1e200 0.1 0.1 0.3 0.3"]))
    with pytest.raises(InputError, match="invalid PRIMARIES"):
        read_image(tmp_path / "wide.hdr")


def test_float_tiff_too_bright_for_half_storage_is_refused_without_a_warning(tmp_path):
    """A float TIFF with values near float32's largest overflowed the panorama's half-float table
    (a RuntimeWarning, and infinite texels); read as an image it is fine."""
    import cv2

    image = np.full((8, 16, 3), 3.0e38, np.float32)
    assert cv2.imwrite(str(tmp_path / "bright.tif"), image)
    assert read_image(tmp_path / "bright.tif").max() == np.float32(3.0e38)
    with pytest.raises(InputError, match=r"sample values up to 3e\+38 are too bright to hold as a panorama"):
        load_panorama(tmp_path / "bright.tif")


@pytest.mark.parametrize("name", ["a\x00b.jpg", "x" * 5000 + ".jpg"])
def test_unusable_file_names_are_input_errors(tmp_path, name):
    """A NUL character (ValueError) or a name too long for the file system (OSError from pathlib's
    is_dir and is_file) escaped the readers."""
    path = tmp_path / name
    for reader in (read_image, read_image_codes, load_panorama, read_spectral_exr):
        with pytest.raises(InputError) as info:
            reader(path)
        assert str(info.value).splitlines() == [str(info.value)]
    assert is_spectral_exr(path) is False


def test_file_names_with_line_breaks_give_one_line(tmp_path):
    """Every message quotes the file's name; a name holding a line break broke the message (fixed once,
    in TerrellError: control characters are written as escapes)."""
    with pytest.raises(InputError) as info:
        read_image(tmp_path / "a\nb\u2028c.png")
    message = str(info.value)
    assert message.splitlines() == [message] and "a\\nb\\u2028c.png" in message


# --- the CLI: terrell's one line and nothing else on stderr ------------------------------------------


def corrupt_files() -> dict[str, bytes]:
    """Damaged files whose libraries print on stderr while failing: OpenCV's log (Radiance), libjpeg,
    libpng (a chunk's CRC), OpenEXR (a cut file)."""
    images = seed_images()
    hdr, jpeg, png, exr = images["rle.hdr"], images["rgb.jpg"], bytearray(images["rgb8.png"]), images["float.exr"]
    png[20] ^= 0xFF  # inside IHDR: its CRC no longer matches
    return {
        "corrupt.hdr": hdr[: len(hdr) // 2],
        "corrupt.jpg": jpeg[: len(jpeg) * 3 // 4] + b"\xff\xd9",
        "corrupt.png": bytes(png),
        "corrupt.exr": exr[: len(exr) - 100],
    }


def terrell_command() -> list[str]:
    script = Path(sys.executable).with_name("terrell")
    return [str(script)] if script.exists() else [sys.executable, "-m", "terrell"]


@pytest.mark.parametrize("name", sorted(corrupt_files()))
def test_cli_prints_only_its_own_line_for_a_corrupt_file(tmp_path, name):
    (tmp_path / name).write_bytes(corrupt_files()[name])
    environment = {key: value for key, value in os.environ.items() if key != "OPENCV_LOG_LEVEL"}
    result = subprocess.run(
        [*terrell_command(), "render", name, "-o", "out.png"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env=environment,
        timeout=120,
    )
    assert result.returncode != 0
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("terrell: error:"), result.stderr
    assert name in lines[0]
    assert result.stdout == ""
    assert sorted(os.listdir(tmp_path)) == [name]  # no output file, no temporary

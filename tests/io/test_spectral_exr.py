"""Tests of terrell.io.spectral_exr: the Fichet et al. (2021) spectral OpenEXR layout.

References are independent of the code under test: channel names and wavelengths worked out by hand
from the layout's rules, and files made directly with the OpenEXR API (with channels in any order,
RGB alongside, and deliberately broken contents).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import OpenEXR
import pytest
from tolerances import FEW_ULPS

from terrell.errors import InputError, OutputError
from terrell.io import spectral_exr, write_image
from terrell.io.spectral_exr import (
    is_spectral_exr,
    parse_spectral_channel_name,
    read_spectral_exr,
    spectral_channel_name,
    write_spectral_exr,
)

#: c = 299 792 458 m/s: 545 THz is 299792458 / 545e12 m = 550.077904587... nm (worked by hand).
NM_AT_545_THZ = 299_792_458 / 545e12 * 1e9


# --- helpers --------------------------------------------------------------------------------------


def write_exr_directly(path, channels, header=None):
    """An EXR made with the OpenEXR API, not with write_spectral_exr."""
    full_header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    full_header.update(header or {})
    OpenEXR.File(full_header, channels).write(str(path))


def random_bands(height, width, count, seed=0):
    """Non-negative float32 radiance with a spread of magnitudes (exact round trip expected)."""
    rng = np.random.default_rng(seed)
    return (rng.random((height, width, count)) * 10.0 ** rng.integers(-3, 4, size=count)).astype(np.float32)


def plane(value, shape=(3, 4)):
    return np.full(shape, value, dtype=np.float32)


def files_in(directory):
    return sorted(os.listdir(directory))


def assert_one_line_naming(error_info, path):
    message = str(error_info.value)
    assert Path(path).name in message, message
    assert "\n" not in message, message


# --- channel names --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("wavelength", "name"),
    [
        (550, "S0.550,000000nm"),
        (550.0, "S0.550,000000nm"),
        (380.5, "S0.380,500000nm"),
        (np.float32(412.25), "S0.412,250000nm"),
        (1000.125, "S0.1000,125000nm"),
        (555.1234567, "S0.555,123457nm"),  # rounded to 1e-6 nm
    ],
)
def test_channel_name_formatting(wavelength, name):
    assert spectral_channel_name(wavelength) == name


@pytest.mark.parametrize(
    ("name", "wavelength"),
    [
        ("S0.550,000000nm", 550.0),
        ("S0.550nm", 550.0),
        ("S0.380,5nm", 380.5),
        ("S0.380,500000nm", 380.5),
        ("S0.550,nm", 550.0),
        ("S0.0,55um", 550.0),  # exactly 550, not 550.0000000000001
        ("S0.0,55µm", 550.0),  # micro sign U+00B5
        ("S0.0,55μm", 550.0),  # Greek mu U+03BC
        ("S0.,55um", 550.0),
        ("S0.5,5e2nm", 550.0),
        ("S0.55E+1nm", 550.0),
        ("S0.5500e-1nm", 550.0),
        ("S0.0,00055mm", 550.0),
        ("S0.55cm", 5.5e8),  # 55 cm
        ("S0.5,5e-7m", 550.0),
        ("S0.550000pm", 550.0),
        ("S0.545THz", NM_AT_545_THZ),
    ],
)
def test_channel_name_parsing(name, wavelength):
    assert parse_spectral_channel_name(name) == pytest.approx(wavelength, rel=FEW_ULPS, abs=0)


@pytest.mark.parametrize("name", ["R", "G", "B", "A", "Y", "S1.550nm", "S3.550nm", "T.550nm", "S0"])
def test_non_spectral_names_parse_to_none(name):
    assert parse_spectral_channel_name(name) is None


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("S0.550.5nm", "comma"),  # a dot is OpenEXR's layer separator
        ("S0.550", "malformed"),
        ("S0.R", "malformed"),
        ("S0.nm", "malformed"),
        ("S0.,nm", "malformed"),
        ("S0.", "malformed"),
        ("S0.550 nm", "malformed"),
        ("S0.550Nm", "malformed"),
        ("S0.-550nm", "malformed"),
        ("S0.550nm ", "malformed"),
        ("S0.550in", "malformed"),
        ("S0.0nm", "positive"),
        ("S0.0,000Hz", "positive"),
        ("S0.1e999999999nm", "finite"),
    ],
)
def test_malformed_spectral_names_raise(name, message):
    with pytest.raises(ValueError, match=message):
        parse_spectral_channel_name(name)


@pytest.mark.parametrize("wavelength", [380.5, 550.0, 0.001, 1234.567891, 1e7])
def test_name_round_trips_through_parser(wavelength):
    assert parse_spectral_channel_name(spectral_channel_name(wavelength)) == wavelength


@pytest.mark.parametrize(
    ("wavelength", "error"),
    [(0.0, ValueError), (-1.0, ValueError), (np.nan, ValueError), (np.inf, ValueError),
     (1e-7, ValueError), (True, TypeError), ("550", TypeError), (None, TypeError)],
)  # fmt: skip
def test_channel_name_rejects_bad_wavelengths(wavelength, error):
    with pytest.raises(error, match="wavelength_nm"):
        spectral_channel_name(wavelength)


def test_parse_rejects_non_str():
    with pytest.raises(TypeError, match="str"):
        parse_spectral_channel_name(550)


# --- round trip -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "wavelengths",
    [
        [400.0, 700.0],
        [380.5, 455.25, 512.125, 600.0, 780.75],
        np.linspace(360.0, 830.0, 48),
        [380.5, 999.0, 1000.0, 1650.0],  # name order (1000 < 1650 < 380 < 999) differs from λ order
    ],
)
def test_round_trip_is_exact(tmp_path, wavelengths):
    wavelengths = np.asarray(wavelengths, dtype=np.float64)
    bands = random_bands(5, 7, wavelengths.size, seed=wavelengths.size)
    write_spectral_exr(tmp_path / "s.exr", bands, wavelengths)
    read, read_wavelengths = read_spectral_exr(tmp_path / "s.exr")
    assert read.dtype == np.float32 and read.shape == bands.shape and read.flags.c_contiguous
    assert read_wavelengths.dtype == np.float64 and read_wavelengths.shape == wavelengths.shape
    np.testing.assert_array_equal(read, bands)
    np.testing.assert_array_equal(read_wavelengths, wavelengths)
    assert files_in(tmp_path) == ["s.exr"]


def test_written_file_follows_the_layout(tmp_path):
    wavelengths = np.array([380.5, 550.0, 1000.0])
    bands = np.stack([plane(1.0), plane(2.0), plane(3.0)], axis=-1)
    write_spectral_exr(tmp_path / "s.exr", bands, wavelengths)
    # Read back with the OpenEXR API, independently of read_spectral_exr.
    exr = OpenEXR.File(str(tmp_path / "s.exr"), separate_channels=True)
    header = exr.header()
    assert header["spectralLayoutVersion"] == "1.0"
    assert header["emissiveUnits"] == "W.m^-2.sr^-1"
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    assert header["type"] == OpenEXR.scanlineimage
    channels = exr.channels()
    assert set(channels) == {"S0.380,500000nm", "S0.550,000000nm", "S0.1000,000000nm"}
    for value, name in enumerate(["S0.380,500000nm", "S0.550,000000nm", "S0.1000,000000nm"], 1):
        assert channels[name].pixels.dtype == np.float32
        np.testing.assert_array_equal(channels[name].pixels, plane(float(value)))


def test_float64_input_is_stored_as_float32(tmp_path):
    bands = np.full((2, 3, 2), 0.1, dtype=np.float64)
    write_spectral_exr(tmp_path / "s.exr", bands, [500, 600])
    read, wavelengths = read_spectral_exr(tmp_path / "s.exr")
    np.testing.assert_array_equal(read, np.float32(0.1))
    np.testing.assert_array_equal(wavelengths, [500.0, 600.0])


def test_write_replaces_existing_file(tmp_path):
    target = tmp_path / "s.exr"
    write_spectral_exr(target, np.zeros((2, 2, 2)), [400, 500])
    write_spectral_exr(target, np.ones((3, 2, 4)), [400, 500, 600, 700])
    bands, wavelengths = read_spectral_exr(target)
    assert bands.shape == (3, 2, 4) and np.all(bands == 1.0)
    assert files_in(tmp_path) == ["s.exr"]


# --- reading files made elsewhere -----------------------------------------------------------------


def test_bands_come_back_sorted_from_unsorted_raw_file(tmp_path):
    # Written in an order that is neither by wavelength nor by name, with mixed spellings and units.
    channels = {
        "S0.700nm": plane(7.0),
        "S0.0,4um": plane(4.0),
        "S0.1000,000000nm": plane(10.0),
        "S0.550,5nm": plane(5.5),
        "S0.380,500000nm": plane(3.8),
    }
    write_exr_directly(tmp_path / "raw.exr", channels)
    bands, wavelengths = read_spectral_exr(tmp_path / "raw.exr")
    np.testing.assert_array_equal(wavelengths, [380.5, 400.0, 550.5, 700.0, 1000.0])
    np.testing.assert_array_equal(bands[0, 0], np.float32([3.8, 4.0, 5.5, 7.0, 10.0]))
    assert bands.shape == (3, 4, 5)


def test_rgb_and_other_channels_are_ignored(tmp_path):
    channels = {
        "R": plane(-1.0),  # negative and NaN in ignored channels are not our business
        "G": plane(np.nan),
        "B": plane(0.5),
        "A": plane(1.0),
        "S1.550nm": plane(-2.0),  # a polarisation component
        "T.550nm": plane(0.3),  # a reflectance channel
        "S0.450nm": plane(1.0),
        "S0.650nm": plane(2.0),
    }
    write_exr_directly(tmp_path / "rgb+s.exr", channels, {"spectralLayoutVersion": "1.0"})
    bands, wavelengths = read_spectral_exr(tmp_path / "rgb+s.exr")
    np.testing.assert_array_equal(wavelengths, [450.0, 650.0])
    np.testing.assert_array_equal(bands, np.stack([plane(1.0), plane(2.0)], axis=-1))
    assert is_spectral_exr(tmp_path / "rgb+s.exr")


def test_half_channels_are_read_as_float32(tmp_path):
    values = np.array([[0.5, 0.25], [1024.0, 0.0]], dtype=np.float16)
    write_exr_directly(tmp_path / "half.exr", {"S0.400nm": values, "S0.500nm": values * 2})
    bands, _ = read_spectral_exr(tmp_path / "half.exr")
    assert bands.dtype == np.float32
    np.testing.assert_array_equal(bands[:, :, 1], values.astype(np.float32) * 2)


def test_extension_is_not_required_for_reading(tmp_path):
    write_exr_directly(tmp_path / "cube.bin", {"S0.400nm": plane(1.0), "S0.500nm": plane(2.0)})
    assert is_spectral_exr(tmp_path / "cube.bin")
    _, wavelengths = read_spectral_exr(tmp_path / "cube.bin")
    np.testing.assert_array_equal(wavelengths, [400.0, 500.0])


# --- is_spectral_exr ------------------------------------------------------------------------------


def test_is_spectral_exr_false_for_rgb_exr(tmp_path):
    write_image(tmp_path / "rgb.exr", np.full((4, 6, 3), 0.5, dtype=np.float32))
    assert is_spectral_exr(tmp_path / "rgb.exr") is False


def test_is_spectral_exr_true_for_our_files(tmp_path):
    write_spectral_exr(tmp_path / "s.exr", np.zeros((2, 2, 3)), [400, 500, 600])
    assert is_spectral_exr(tmp_path / "s.exr") is True
    assert is_spectral_exr(str(tmp_path / "s.exr")) is True


def test_is_spectral_exr_false_for_non_exr_and_missing(tmp_path):
    (tmp_path / "junk.exr").write_bytes(b"not an OpenEXR file at all" * 8)
    (tmp_path / "empty.exr").write_bytes(b"")
    write_image(tmp_path / "a.png", np.zeros((2, 2, 3), dtype=np.uint8))
    for name in ("junk.exr", "empty.exr", "a.png", "missing.exr"):
        assert is_spectral_exr(tmp_path / name) is False
    assert is_spectral_exr(tmp_path) is False


def test_is_spectral_exr_reads_only_the_header(tmp_path, monkeypatch):
    write_spectral_exr(tmp_path / "s.exr", np.zeros((2, 2, 2)), [400, 500])
    calls = []
    real_file = OpenEXR.File

    def recording_file(*args, **kwargs):
        calls.append(kwargs)
        return real_file(*args, **kwargs)

    monkeypatch.setattr(spectral_exr.OpenEXR, "File", recording_file)
    assert is_spectral_exr(tmp_path / "s.exr")
    assert calls == [{"header_only": True}]


def test_is_spectral_exr_rejects_non_path():
    with pytest.raises(TypeError, match="path"):
        is_spectral_exr(42)


# --- read errors ----------------------------------------------------------------------------------


def make_broken(tmp_path, kind):
    """A file that read_spectral_exr must refuse, and a fragment of the expected message."""
    path = tmp_path / f"{kind}.exr"
    if kind == "missing":
        return path, "no such file"
    if kind == "directory":
        path.mkdir()
        return path, "directory"
    if kind == "empty":
        path.write_bytes(b"")
        return path, "empty"
    if kind == "not_exr":
        path.write_bytes(b"P6\n2 2\n255\n" + bytes(12))
        return path, "not a valid OpenEXR image"
    if kind == "truncated":
        good = tmp_path / "good.exr"
        write_spectral_exr(good, random_bands(16, 16, 3), [400, 500, 600])
        path.write_bytes(good.read_bytes()[:-40])
        good.unlink()
        return path, "not a valid OpenEXR image"
    if kind == "rgb_only":
        write_image(path, np.zeros((2, 2, 3), dtype=np.float32))
        return path, "no spectral channels"
    if kind == "one_band":
        write_exr_directly(path, {"S0.550nm": plane(1.0), "R": plane(1.0)})
        return path, "at least 2 bands"
    if kind == "duplicate":
        write_exr_directly(path, {"S0.550nm": plane(1.0), "S0.0,55um": plane(2.0)})
        return path, "same wavelength"
    if kind == "malformed":
        write_exr_directly(path, {"S0.550nm": plane(1.0), "S0.600.5nm": plane(2.0)})
        return path, "malformed spectral channel name 'S0.600.5nm'"
    if kind == "zero_wavelength":
        write_exr_directly(path, {"S0.550nm": plane(1.0), "S0.0nm": plane(2.0)})
        return path, "positive"
    if kind == "nan":
        bad = plane(1.0)
        bad[1, 2] = np.nan
        write_exr_directly(path, {"S0.400nm": plane(1.0), "S0.500nm": bad})
        return path, "NaN or infinite"
    if kind == "inf":
        write_exr_directly(path, {"S0.400nm": plane(np.inf), "S0.500nm": plane(1.0)})
        return path, "NaN or infinite"
    if kind == "negative":
        bad = plane(1.0)
        bad[0, 0] = -0.5
        write_exr_directly(path, {"S0.400nm": plane(1.0), "S0.500nm": bad})
        return path, "negative.*'S0.500nm'.*spectral radiance cannot be negative"
    raise AssertionError(kind)


@pytest.mark.parametrize(
    "kind",
    [
        "missing", "directory", "empty", "not_exr", "truncated", "rgb_only", "one_band",
        "duplicate", "malformed", "zero_wavelength", "nan", "inf", "negative",
    ],
)  # fmt: skip
def test_read_errors_are_one_line_input_errors_naming_the_file(tmp_path, kind):
    path, message = make_broken(tmp_path, kind)
    with pytest.raises(InputError, match=message) as info:
        read_spectral_exr(path)
    assert_one_line_naming(info, path)
    assert info.value.__cause__ is None  # no OpenEXR exception chained into the report


def test_read_rejects_non_path():
    with pytest.raises(TypeError, match="path"):
        read_spectral_exr(None)


def test_input_error_is_a_value_error(tmp_path):
    with pytest.raises(ValueError):
        read_spectral_exr(tmp_path / "missing.exr")


# --- write errors ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("bands", "wavelengths", "error", "message"),
    [
        (np.zeros((2, 2, 2), dtype=np.uint8), [400, 500], TypeError, "float"),
        (np.zeros((2, 2, 2), dtype=bool), [400, 500], TypeError, "float"),
        (np.zeros((2, 2)), [400, 500], ValueError, r"\(H, W, N\)"),
        (np.zeros((2, 2, 2, 1)), [400, 500], ValueError, r"\(H, W, N\)"),
        (np.zeros((0, 2, 2)), [400, 500], ValueError, "empty"),
        (np.zeros((2, 2, 1)), [400], ValueError, "at least 2"),
        (np.zeros((2, 2, 3)), [400, 500], ValueError, r"shape \(3,\)"),
        (np.zeros((2, 2, 2)), [[400, 500]], ValueError, r"shape \(2,\)"),
        (np.zeros((2, 2, 2)), ["400", "500"], TypeError, "real numbers"),
        (np.zeros((2, 2, 2)), [400, np.nan], ValueError, "finite and positive"),
        (np.zeros((2, 2, 2)), [400, np.inf], ValueError, "finite and positive"),
        (np.zeros((2, 2, 2)), [0, 500], ValueError, "finite and positive"),
        (np.zeros((2, 2, 2)), [-400, 500], ValueError, "finite and positive"),
        (np.zeros((2, 2, 2)), [500, 400], ValueError, "strictly increasing"),
        (np.zeros((2, 2, 2)), [500, 500], ValueError, "strictly increasing"),
        (np.zeros((2, 2, 2)), [500, 500 + 1e-8], ValueError, "1e-6 nm"),
        (np.full((2, 2, 2), np.nan), [400, 500], ValueError, "NaN"),
        (np.full((2, 2, 2), np.inf), [400, 500], ValueError, "infinite"),
        (np.full((2, 2, 2), 1e39), [400, 500], ValueError, "float32"),
        (np.full((2, 2, 2), -1e-3), [400, 500], ValueError, "negative"),
    ],
)
def test_write_rejects_bad_arguments(tmp_path, bands, wavelengths, error, message):
    with pytest.raises(error, match=message):
        write_spectral_exr(tmp_path / "s.exr", bands, wavelengths)
    assert files_in(tmp_path) == []


@pytest.mark.parametrize("name", ["s.png", "s", "s.EXR.tmp"])
def test_write_requires_exr_extension(tmp_path, name):
    with pytest.raises(OutputError, match=r"\.exr") as info:
        write_spectral_exr(tmp_path / name, np.zeros((2, 2, 2)), [400, 500])
    assert_one_line_naming(info, tmp_path / name)
    assert files_in(tmp_path) == []


def test_upper_case_extension_is_accepted(tmp_path):
    write_spectral_exr(tmp_path / "S.EXR", np.zeros((2, 2, 2)), [400, 500])
    assert files_in(tmp_path) == ["S.EXR"]


def test_write_into_missing_directory_is_output_error(tmp_path):
    target = tmp_path / "missing" / "s.exr"
    with pytest.raises(OutputError, match="does not exist") as info:
        write_spectral_exr(target, np.zeros((2, 2, 2)), [400, 500])
    assert_one_line_naming(info, target)
    assert files_in(tmp_path) == []


def test_openexr_failure_midway_leaves_old_file_and_no_temporary(tmp_path, monkeypatch):
    target = tmp_path / "s.exr"
    write_spectral_exr(target, np.zeros((2, 2, 2)), [400, 500])
    before = target.read_bytes()

    class FailingFile:
        def __init__(self, *args, **kwargs):
            pass

        def write(self, filename):
            # Write part of a file, then fail as a full disk would.
            Path(filename).write_bytes(b"v/1\x01partial")
            raise RuntimeError("Cannot write image file\nsecond line of detail")

    monkeypatch.setattr(spectral_exr.OpenEXR, "File", FailingFile)
    with pytest.raises(OutputError, match="OpenEXR failed") as info:
        write_spectral_exr(target, np.ones((2, 2, 2)), [400, 500])
    assert_one_line_naming(info, target)
    assert target.read_bytes() == before
    assert files_in(tmp_path) == ["s.exr"]


def test_os_error_midway_is_output_error_and_leaves_nothing(tmp_path, monkeypatch):
    class FullDisk:
        def __init__(self, *args, **kwargs):
            pass

        def write(self, filename):
            Path(filename).write_bytes(b"v/1\x01")
            raise OSError(28, "No space left on device")

    monkeypatch.setattr(spectral_exr.OpenEXR, "File", FullDisk)
    target = tmp_path / "s.exr"
    with pytest.raises(OutputError, match="no space left on device") as info:
        write_spectral_exr(target, np.ones((2, 2, 2)), [400, 500])
    assert_one_line_naming(info, target)
    assert files_in(tmp_path) == []


def test_interrupted_write_leaves_nothing(tmp_path, monkeypatch):
    class Interrupted:
        def __init__(self, *args, **kwargs):
            pass

        def write(self, filename):
            Path(filename).write_bytes(b"v/1\x01")
            raise KeyboardInterrupt

    monkeypatch.setattr(spectral_exr.OpenEXR, "File", Interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_spectral_exr(tmp_path / "s.exr", np.ones((2, 2, 2)), [400, 500])
    assert files_in(tmp_path) == []


def test_output_error_is_an_os_error(tmp_path):
    with pytest.raises(OSError):
        write_spectral_exr(tmp_path / "missing" / "s.exr", np.zeros((1, 1, 2)), [400, 500])


def test_write_rejects_non_path():
    with pytest.raises(TypeError, match="path"):
        write_spectral_exr(3.5, np.zeros((1, 1, 2)), [400, 500])

"""Tests of terrell.io.images: formats, colour handling, error messages and atomic writes.

References are independent of the code under test: the IEC 61966-2-1 formula written out here, files
made directly with OpenCV or the OpenEXR API, hand-made Radiance bytes, and published matrices.
"""

from __future__ import annotations

import contextlib
import os
import resource
from pathlib import Path

import cv2
import numpy as np
import OpenEXR
import pytest
from tolerances import FLOAT32_ROUNDOFF, NEAR_ZERO_ATOL

from terrell.errors import InputError, OutputError
from terrell.io import (
    SUPPORTED_INPUT_EXTENSIONS,
    SUPPORTED_OUTPUT_EXTENSIONS,
    exr,
    images,
    opencv,
    read_image,
    write_image,
)

DATA = Path(__file__).resolve().parents[1] / "data" / "hdr"

# float32 has a 24-bit significand: values computed in float64 and rounded, or a float32 3×3 matrix
# product of values ~1, agree with the float64 reference to a few float32 ulps (FLOAT32_ROUNDOFF).
#: JPEG at quality 95 on a smooth image: per-sample error in 8-bit code values (measured max 7, mean
#: 0.79 with OpenCV's default 4:2:0 chroma subsampling; the bounds leave room for other libjpeg builds).
JPEG_MAX_CODE_ERROR = 10
JPEG_MEAN_CODE_ERROR = 1.5
#: Published matrices printed to 5 decimals: half a unit of the last decimal, plus float32 rounding.
FIVE_DECIMALS_ATOL = 0.5e-5 + 2e-6
#: RGBE stores an 8-bit mantissa per channel with a shared exponent: relative error < 2⁻⁷ for the
#: largest channel of a pixel (OpenCV's writer truncates).
RGBE_RTOL = 2.0**-7

#: IEC 61966-2-1: sRGB-encoded 128/255 decodes to ((128/255 + 0.055)/1.055)^2.4 = 0.215860500…
SRGB_CODE_128_LINEAR = 0.2158605

AP0_CHROMATICITIES = (0.7347, 0.2653, 0.0, 1.0, 0.0001, -0.0770, 0.32168, 0.33767)
AP1_CHROMATICITIES = (0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767)
REC709_CHROMATICITIES = (0.64, 0.33, 0.30, 0.60, 0.15, 0.06, 0.3127, 0.3290)
#: ACEScg (AP1) → linear Rec.709 with Bradford adaptation, as printed in the ACES/OCIO configs.
ACESCG_TO_SRGB = np.array(
    [
        [1.70505, -0.62179, -0.08326],
        [-0.13026, 1.14080, -0.01055],
        [-0.02400, -0.12897, 1.15297],
    ]
)


# --- helpers ---------------------------------------------------------------------------------------


def srgb_decode_reference(codes, levels):
    """IEC 61966-2-1 inverse transfer function, written out independently of terrell."""
    c = np.asarray(codes, dtype=np.float64) / levels
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def srgb_encode_reference(linear):
    """IEC 61966-2-1 transfer function on values clipped to [0, 1]."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= 0.0031308, 12.92 * v, 1.055 * v ** (1 / 2.4) - 0.055)


def random_codes(shape, dtype, seed=0):
    rng = np.random.default_rng(seed)
    return rng.integers(0, np.iinfo(dtype).max, size=shape, endpoint=True, dtype=dtype)


def smooth_rgb8(height=48, width=64):
    """A smooth colour gradient (JPEG-friendly), uint8 RGB."""
    y, x = np.mgrid[0:height, 0:width]
    rgb = np.stack([x / (width - 1), y / (height - 1), 0.5 + 0.4 * np.sin(x / 9.0)], axis=-1)
    return np.rint(rgb * 255).astype(np.uint8)


def write_exr_directly(path, channels, header=None):
    """An EXR made with the OpenEXR API, not with write_image."""
    full_header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    full_header.update(header or {})
    OpenEXR.File(full_header, channels).write(str(path))


def rgb_planes(image):
    return {name: np.ascontiguousarray(image[:, :, i]) for i, name in enumerate("RGB")}


def files_in(directory):
    return sorted(os.listdir(directory))


def assert_one_line_naming(error_info, path):
    message = str(error_info.value)
    assert Path(path).name in message, message
    assert "\n" not in message, message


# --- PNG, JPEG, TIFF --------------------------------------------------------------------------------


def test_png_8bit_round_trip_decodes_srgb(tmp_path):
    codes = random_codes((6, 7, 3), np.uint8)
    write_image(tmp_path / "a.png", codes)
    image = read_image(tmp_path / "a.png")
    assert image.dtype == np.float32 and image.shape == (6, 7, 3)
    assert image.flags.c_contiguous
    np.testing.assert_allclose(image, srgb_decode_reference(codes, 255), rtol=FLOAT32_ROUNDOFF, atol=0)


def test_srgb_code_128_decodes_to_iec_value(tmp_path):
    grey = np.full((2, 3), 128, dtype=np.uint8)
    write_image(tmp_path / "grey.png", grey)
    image = read_image(tmp_path / "grey.png")
    assert image.shape == (2, 3, 3)  # grey becomes three equal channels
    np.testing.assert_allclose(image, SRGB_CODE_128_LINEAR, rtol=FLOAT32_ROUNDOFF, atol=0)


def test_png_16bit_round_trip(tmp_path):
    codes = random_codes((5, 4, 3), np.uint16, seed=1)
    write_image(tmp_path / "b.png", codes)
    # The file is really 16-bit, in RGB order (read back with OpenCV, which returns BGR).
    raw = cv2.imread(str(tmp_path / "b.png"), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16
    np.testing.assert_array_equal(raw[:, :, ::-1], codes)
    image = read_image(tmp_path / "b.png")
    np.testing.assert_allclose(image, srgb_decode_reference(codes, 65535), rtol=FLOAT32_ROUNDOFF, atol=NEAR_ZERO_ATOL)


def test_jpeg_round_trip_within_jpeg_error(tmp_path):
    codes = smooth_rgb8()
    write_image(tmp_path / "c.jpg", codes, quality=95)
    image = read_image(tmp_path / "c.jpg")
    assert image.shape == codes.shape
    back = srgb_encode_reference(image) * 255.0
    error = np.abs(back - codes)
    assert error.max() <= JPEG_MAX_CODE_ERROR
    assert error.mean() <= JPEG_MEAN_CODE_ERROR


def test_jpeg_quality_changes_file_size(tmp_path):
    codes = random_codes((32, 32, 3), np.uint8, seed=2)
    write_image(tmp_path / "low.jpeg", codes, quality=10)
    write_image(tmp_path / "high.jpeg", codes, quality=100)
    assert (tmp_path / "low.jpeg").stat().st_size < (tmp_path / "high.jpeg").stat().st_size


def test_tiff_16bit_read_with_channel_order(tmp_path):
    codes = random_codes((4, 5, 3), np.uint16, seed=3)
    codes[0, 0] = (65535, 0, 0)  # pure red in RGB
    # Written with OpenCV directly (BGR order), as any 16-bit TIFF from elsewhere.
    assert cv2.imwrite(str(tmp_path / "d.tif"), codes[:, :, ::-1].copy())
    image = read_image(tmp_path / "d.tif")
    np.testing.assert_allclose(image, srgb_decode_reference(codes, 65535), rtol=FLOAT32_ROUNDOFF, atol=NEAR_ZERO_ATOL)
    np.testing.assert_array_equal(image[0, 0], [1.0, 0.0, 0.0])


def test_float_tiff_is_linear(tmp_path):
    linear = np.random.default_rng(4).uniform(0, 20, (3, 4, 3)).astype(np.float32)
    assert cv2.imwrite(str(tmp_path / "f.tiff"), linear[:, :, ::-1].copy())
    np.testing.assert_array_equal(read_image(tmp_path / "f.tiff"), linear)


def test_alpha_is_dropped(tmp_path):
    rgba = random_codes((3, 4, 4), np.uint8, seed=5)
    assert cv2.imwrite(str(tmp_path / "rgba.png"), rgba[:, :, [2, 1, 0, 3]].copy())
    image = read_image(tmp_path / "rgba.png")
    np.testing.assert_allclose(image, srgb_decode_reference(rgba[:, :, :3], 255), rtol=FLOAT32_ROUNDOFF, atol=0)


def test_float_to_png_is_srgb_encoded_and_clipped(tmp_path):
    linear = np.array([[[0.0, SRGB_CODE_128_LINEAR, 1.0], [-0.5, 2.0, np.inf], [0.001, 0.5, 0.9]]])
    write_image(tmp_path / "e.png", linear)
    raw = cv2.imread(str(tmp_path / "e.png"), cv2.IMREAD_UNCHANGED)[:, :, ::-1]
    assert raw.dtype == np.uint8
    expected = np.rint(srgb_encode_reference(linear) * 255)
    np.testing.assert_array_equal(raw, expected)
    assert raw[0, 0, 1] == 128


def test_uppercase_extension(tmp_path):
    codes = random_codes((2, 2, 3), np.uint8, seed=6)
    write_image(tmp_path / "UP.PNG", codes)
    assert read_image(tmp_path / "UP.PNG").shape == (2, 2, 3)


# --- OpenEXR ----------------------------------------------------------------------------------------


def test_exr_round_trip_exact_and_unclamped(tmp_path):
    rng = np.random.default_rng(7)
    linear = rng.uniform(0, 1, (5, 6, 3)).astype(np.float32)
    linear[0, 0] = (1e4, 3.5e5, 65504.0)  # far above 1
    linear[1, 1] = (1e-30, 1e-7, 0.0)  # tiny (one subnormal-adjacent) and zero
    linear[2, 2] = (-0.25, 0.0, 0.0)  # negative (out of gamut) is kept too
    write_image(tmp_path / "g.exr", linear)
    np.testing.assert_array_equal(read_image(tmp_path / "g.exr"), linear)


def test_exr_header_is_zip_and_rec709(tmp_path):
    write_image(tmp_path / "h.exr", np.ones((2, 3, 3)))
    header = OpenEXR.File(str(tmp_path / "h.exr"), header_only=True).header()
    assert header["compression"] == OpenEXR.ZIP_COMPRESSION
    np.testing.assert_allclose(header["chromaticities"], REC709_CHROMATICITIES, rtol=FLOAT32_ROUNDOFF)
    channels = OpenEXR.File(str(tmp_path / "h.exr"), separate_channels=True).channels()
    assert sorted(channels) == ["B", "G", "R"]
    assert channels["R"].pixels.dtype == np.float32


def test_exr_grey_is_written_as_y_and_read_as_rgb(tmp_path):
    grey = np.linspace(0, 100, 12, dtype=np.float32).reshape(3, 4)
    write_image(tmp_path / "y.exr", grey)
    assert list(OpenEXR.File(str(tmp_path / "y.exr"), separate_channels=True).channels()) == ["Y"]
    image = read_image(tmp_path / "y.exr")
    np.testing.assert_array_equal(image, np.repeat(grey[:, :, None], 3, axis=2))


def test_exr_half_pixels_become_float32(tmp_path):
    linear = np.array([[[0.5, 2.0, 1000.0], [0.1, 0.2, 0.3]]], dtype=np.float16)
    write_exr_directly(tmp_path / "half.exr", rgb_planes(linear))
    image = read_image(tmp_path / "half.exr")
    assert image.dtype == np.float32
    np.testing.assert_array_equal(image, linear.astype(np.float32))


def test_exr_rec709_chromaticities_are_not_converted(tmp_path):
    linear = np.random.default_rng(8).uniform(0, 3, (3, 3, 3)).astype(np.float32)
    write_exr_directly(tmp_path / "709.exr", rgb_planes(linear), {"chromaticities": REC709_CHROMATICITIES})
    np.testing.assert_array_equal(read_image(tmp_path / "709.exr"), linear)


def test_exr_ap0_white_becomes_srgb_white(tmp_path):
    # ACES2065-1: (1, 1, 1) is the ACES white (0.32168, 0.33767); Bradford to D65 gives sRGB white.
    linear = np.full((2, 2, 3), 4.0, dtype=np.float32)
    write_exr_directly(tmp_path / "ap0.exr", rgb_planes(linear), {"chromaticities": AP0_CHROMATICITIES})
    image = read_image(tmp_path / "ap0.exr")
    np.testing.assert_allclose(image, 4.0, rtol=0, atol=4 * FLOAT32_ROUNDOFF)


def test_exr_acescg_primaries_convert_to_published_matrix(tmp_path):
    # Pure AP1 red, green and blue become the columns of the published ACEScg → Rec.709 matrix.
    linear = np.eye(3, dtype=np.float32).reshape(1, 3, 3)
    write_exr_directly(tmp_path / "ap1.exr", rgb_planes(linear), {"chromaticities": AP1_CHROMATICITIES})
    image = read_image(tmp_path / "ap1.exr")
    np.testing.assert_allclose(image[0].T, ACESCG_TO_SRGB, rtol=0, atol=FIVE_DECIMALS_ATOL)


def test_exr_y_only_file(tmp_path):
    grey = np.array([[0.25, 8.0]], dtype=np.float32)
    write_exr_directly(tmp_path / "lum.exr", {"Y": grey})
    np.testing.assert_array_equal(read_image(tmp_path / "lum.exr"), np.repeat(grey[..., None], 3, 2))


def test_exr_without_colour_channels(tmp_path):
    write_exr_directly(tmp_path / "depth.exr", {"Z": np.ones((2, 2), dtype=np.float32)})
    with pytest.raises(InputError, match=r"no R, G, B or Y channels \(found: Z\)") as info:
        read_image(tmp_path / "depth.exr")
    assert_one_line_naming(info, tmp_path / "depth.exr")


def test_exr_with_nan_is_refused(tmp_path):
    linear = np.ones((2, 2, 3), dtype=np.float32)
    linear[1, 0, 2] = np.nan
    write_exr_directly(tmp_path / "nan.exr", rgb_planes(linear))
    with pytest.raises(InputError, match="NaN or infinite") as info:
        read_image(tmp_path / "nan.exr")
    assert_one_line_naming(info, tmp_path / "nan.exr")


# --- Radiance HDR -----------------------------------------------------------------------------------


def write_hdr_with_header_lines(path, linear_rgb, extra_lines):
    """An .hdr written by OpenCV, with extra header lines inserted after the '#?' signature line."""
    assert cv2.imwrite(str(path), np.ascontiguousarray(linear_rgb[:, :, ::-1], dtype=np.float32))
    data = path.read_bytes()
    start = data.index(b"\n") + 1
    path.write_bytes(data[:start] + b"".join(line + b"\n" for line in extra_lines) + data[start:])


def hdr_values(seed=9):
    return np.random.default_rng(seed).uniform(0.01, 50.0, (4, 6, 3)).astype(np.float32)


def test_hdr_flat_rgbe_bytes_decode_in_rgb_order(tmp_path):
    # Hand-made uncompressed RGBE (width < 8 is never run-length encoded): mantissa 128 with
    # exponent byte 129 is 128 · 2^(129 − 136) = 1.0; one red, one green, one blue pixel.
    header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 1 +X 3\n"
    pixels = bytes([128, 0, 0, 129, 0, 128, 0, 129, 0, 0, 128, 129])
    (tmp_path / "flat.hdr").write_bytes(header + pixels)
    np.testing.assert_array_equal(read_image(tmp_path / "flat.hdr")[0], np.eye(3))


def test_hdr_round_trip_without_exposure(tmp_path):
    values = hdr_values()
    write_hdr_with_header_lines(tmp_path / "plain.hdr", values, [])
    image = read_image(tmp_path / "plain.hdr")
    np.testing.assert_allclose(image, values, rtol=RGBE_RTOL, atol=values.max() * RGBE_RTOL)


def test_hdr_exposure_is_divided_out(tmp_path):
    values = hdr_values()
    write_hdr_with_header_lines(tmp_path / "plain.hdr", values, [])
    write_hdr_with_header_lines(tmp_path / "exp.hdr", values, [b"EXPOSURE=2"])
    plain = read_image(tmp_path / "plain.hdr")
    # Dividing by 2 is exact in binary floating point.
    np.testing.assert_array_equal(read_image(tmp_path / "exp.hdr"), plain / 2)


def test_hdr_exposures_are_cumulative(tmp_path):
    values = hdr_values()
    write_hdr_with_header_lines(tmp_path / "plain.hdr", values, [])
    write_hdr_with_header_lines(tmp_path / "exp.hdr", values, [b"EXPOSURE=2", b"# a comment", b"EXPOSURE= 1.5e0"])
    plain = read_image(tmp_path / "plain.hdr")
    np.testing.assert_allclose(read_image(tmp_path / "exp.hdr"), plain / 3.0, rtol=FLOAT32_ROUNDOFF)


def test_hdr_colorcorr_is_divided_out_per_channel(tmp_path):
    values = hdr_values()
    write_hdr_with_header_lines(tmp_path / "plain.hdr", values, [])
    write_hdr_with_header_lines(tmp_path / "cc.hdr", values, [b"COLORCORR=1 2 4"])
    plain = read_image(tmp_path / "plain.hdr")
    np.testing.assert_array_equal(read_image(tmp_path / "cc.hdr"), plain / [1, 2, 4])


def test_hdr_zero_primaries_are_ignored_and_real_ones_honoured(tmp_path):
    values = np.eye(3, dtype=np.float32).reshape(1, 3, 3)
    write_hdr_with_header_lines(tmp_path / "zero.hdr", values, [b"PRIMARIES=0 0 0 0 0 0 0 0"])
    np.testing.assert_array_equal(read_image(tmp_path / "zero.hdr"), values)
    line = b"PRIMARIES= " + " ".join(str(v) for v in AP1_CHROMATICITIES).encode()
    write_hdr_with_header_lines(tmp_path / "ap1.hdr", values, [line])
    image = read_image(tmp_path / "ap1.hdr")
    np.testing.assert_allclose(image[0].T, ACESCG_TO_SRGB, rtol=0, atol=FIVE_DECIMALS_ATOL)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (b"EXPOSURE=abc", "EXPOSURE=abc"),
        (b"EXPOSURE=0", "> 0"),
        (b"COLORCORR=1 2", "COLORCORR"),
        (b"PRIMARIES=1 2 3", "PRIMARIES"),
    ],
)
def test_hdr_bad_header_lines(tmp_path, line, message):
    write_hdr_with_header_lines(tmp_path / "bad.hdr", hdr_values(), [line])
    with pytest.raises(InputError, match=message) as info:
        read_image(tmp_path / "bad.hdr")
    assert_one_line_naming(info, tmp_path / "bad.hdr")


def test_hdr_xyze_is_refused(tmp_path):
    header = b"#?RADIANCE\nFORMAT=32-bit_rle_xyze\n\n-Y 1 +X 1\n"
    (tmp_path / "xyz.hdr").write_bytes(header + bytes([128, 128, 128, 129]))
    with pytest.raises(InputError, match="32-bit_rle_xyze"):
        read_image(tmp_path / "xyz.hdr")


# --- real data -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["quarry_01_1k.hdr", "courtyard.exr"])
def test_real_hdr_panoramas_load(name):
    image = read_image(DATA / name)
    assert image.dtype == np.float32
    assert image.shape == (512, 1024, 3)
    assert np.isfinite(image).all()
    assert image.max() > 10.0  # a sun or sky far brighter than diffuse white


def test_real_exr_matches_openexr_in_rgb_order():
    direct = OpenEXR.File(str(DATA / "courtyard.exr"), separate_channels=True).channels()
    image = read_image(DATA / "courtyard.exr")
    for i, name in enumerate("RGB"):
        np.testing.assert_array_equal(image[:, :, i], direct[name].pixels)


def test_real_hdr_matches_opencv_in_rgb_order():
    # The quarry header has no EXPOSURE and all-zero PRIMARIES, so the values are OpenCV's, reordered.
    direct = cv2.imread(str(DATA / "quarry_01_1k.hdr"), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(read_image(DATA / "quarry_01_1k.hdr"), direct[:, :, ::-1])


# --- bad inputs ----------------------------------------------------------------------------------------


def jpeg_bytes():
    ok, encoded = cv2.imencode(".jpg", smooth_rgb8())
    assert ok
    return encoded.tobytes()


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.jpg", None, "no such file"),
        ("garbage.jpg", b"this is not a JPEG" * 20, "not a valid JPEG image"),
        ("truncated.jpg", "truncated-jpeg", "not a valid JPEG image"),
        ("garbage.png", b"\x89PNG\r\n\x1a\n" + b"\x00" * 50, "not a valid PNG image"),
        ("garbage.tif", b"II*\x00garbage", "not a valid TIFF image"),
        ("garbage.exr", b"v/1\x01garbage", "not a valid OpenEXR image"),
        ("garbage.hdr", b"not radiance", "not a valid Radiance HDR image"),
        ("headless.hdr", b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n", "no end of header"),
        ("bad-pixels.hdr", b"#?RADIANCE\n\n-Y 2 +X 2\n\x01", "not a valid Radiance HDR image"),
        ("empty.png", b"", "the file is empty"),
        ("empty.exr", b"", "the file is empty"),
        ("data.xyz", b"whatever", "unsupported extension '.xyz'"),
        ("no-extension", b"whatever", "no file extension"),
    ],
)
def test_bad_input_is_one_line_input_error(tmp_path, name, content, message):
    path = tmp_path / name
    if content == "truncated-jpeg":
        data = jpeg_bytes()
        path.write_bytes(data[: len(data) // 2])
    elif content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=message) as info:
        read_image(path)
    assert_one_line_naming(info, path)
    # No OpenCV or OpenEXR exception is chained for display.
    assert not isinstance(info.value.__cause__, (cv2.error, RuntimeError))


def test_directory_is_input_error(tmp_path):
    folder = tmp_path / "folder.png"
    folder.mkdir()
    with pytest.raises(InputError, match="directory") as info:
        read_image(folder)
    assert_one_line_naming(info, folder)


def test_input_error_is_a_value_error(tmp_path):
    with pytest.raises(ValueError):
        read_image(tmp_path / "missing.png")


def test_read_rejects_non_path():
    with pytest.raises(TypeError, match="str or os.PathLike"):
        read_image(3)


def test_supported_extension_tuples():
    assert isinstance(SUPPORTED_INPUT_EXTENSIONS, tuple)
    assert isinstance(SUPPORTED_OUTPUT_EXTENSIONS, tuple)
    assert set(SUPPORTED_OUTPUT_EXTENSIONS) <= set(SUPPORTED_INPUT_EXTENSIONS)
    assert {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".hdr"} == set(SUPPORTED_INPUT_EXTENSIONS)


# --- bad outputs and atomicity ----------------------------------------------------------------------------


def test_write_to_missing_directory(tmp_path):
    target = tmp_path / "nowhere" / "out.png"
    with pytest.raises(OutputError, match="does not exist") as info:
        write_image(target, np.zeros((2, 2, 3), dtype=np.uint8))
    assert_one_line_naming(info, target)
    assert files_in(tmp_path) == []


def test_unsupported_output_extension(tmp_path):
    with pytest.raises(OutputError, match="unsupported extension '.bmp'") as info:
        write_image(tmp_path / "out.bmp", np.zeros((2, 2, 3), dtype=np.uint8))
    assert_one_line_naming(info, tmp_path / "out.bmp")
    assert files_in(tmp_path) == []


@pytest.mark.parametrize(
    ("name", "image", "error", "message"),
    [
        ("a.exr", np.zeros((2, 2, 3), dtype=np.uint8), TypeError, "float array"),
        ("a.jpg", np.zeros((2, 2, 3), dtype=np.uint16), TypeError, "uint8 or float"),
        ("a.png", np.zeros((2, 2, 3), dtype=np.int32), TypeError, "uint8, uint16 or float"),
        ("a.png", np.zeros((2, 2, 4), dtype=np.uint8), ValueError, r"\(H, W, 3\) or \(H, W\)"),
        ("a.png", np.zeros((2, 2, 3, 1), dtype=np.uint8), ValueError, "got shape"),
        ("a.png", np.zeros((0, 2, 3), dtype=np.uint8), ValueError, "empty"),
        ("a.png", np.full((2, 2, 3), np.nan), ValueError, "NaN"),
        ("a.exr", np.full((2, 2, 3), np.inf), ValueError, "infinite"),
        ("a.exr", np.full((2, 2, 3), 1e39), ValueError, "float32"),
    ],
)
def test_write_rejects_bad_images(tmp_path, name, image, error, message):
    with pytest.raises(error, match=message):
        write_image(tmp_path / name, image)
    assert files_in(tmp_path) == []


@pytest.mark.parametrize(
    ("quality", "error"), [(101, ValueError), (-1, ValueError), (9.5, TypeError), (True, TypeError)]
)
def test_write_rejects_bad_quality(tmp_path, quality, error):
    with pytest.raises(error, match="quality"):
        write_image(tmp_path / "q.jpg", np.zeros((2, 2, 3), dtype=np.uint8), quality=quality)
    assert files_in(tmp_path) == []


@contextlib.contextmanager
def file_size_limit(nbytes: int):
    """Files this process writes may not grow past ``nbytes``: writes beyond fail with EFBIG, as a full
    disk fails them (Python ignores SIGXFSZ, so the process is not killed)."""
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, hard))
    try:
        yield
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))


@pytest.mark.parametrize("suffix", [".png", ".exr"])
def test_write_failing_midway_leaves_old_file_and_no_temporary(tmp_path, suffix):
    target = tmp_path / f"out{suffix}"
    write_image(target, np.zeros((2, 2, 3), dtype=np.float32 if suffix == ".exr" else np.uint8))
    before = target.read_bytes()
    noise = np.random.default_rng(0).random((64, 64, 3))
    image = noise.astype(np.float32) if suffix == ".exr" else (noise * 255).astype(np.uint8)
    # The new file would need ~10 KB: the write stops part of the way, as on a full disk.
    with file_size_limit(1000), pytest.raises(OutputError, match="too large") as info:
        write_image(target, image)
    assert str(target) in str(info.value) and "\n" not in str(info.value)
    assert target.read_bytes() == before
    assert files_in(tmp_path) == [target.name]


def test_encoder_refusal_is_output_error(tmp_path, monkeypatch):
    monkeypatch.setattr(opencv.cv2, "imencode", lambda *args, **kwargs: (False, None))
    with pytest.raises(OutputError, match="could not encode") as info:
        write_image(tmp_path / "out.jpg", np.zeros((2, 2, 3), dtype=np.uint8))
    assert_one_line_naming(info, tmp_path / "out.jpg")
    assert files_in(tmp_path) == []


def test_exr_writer_failure_is_output_error(tmp_path, monkeypatch):
    class FailingFile:
        def __init__(self, *args, **kwargs):
            pass

        def write(self, filename):
            Path(filename).write_bytes(b"v/1\x01partial")
            raise RuntimeError("Cannot write image file")

    monkeypatch.setattr(exr.OpenEXR, "File", FailingFile)
    with pytest.raises(OutputError, match="OpenEXR failed") as info:
        write_image(tmp_path / "out.exr", np.zeros((2, 2, 3), dtype=np.float32))
    assert_one_line_naming(info, tmp_path / "out.exr")
    assert files_in(tmp_path) == []


def test_output_error_is_an_os_error(tmp_path):
    with pytest.raises(OSError):
        write_image(tmp_path / "missing" / "x.exr", np.zeros((1, 1, 3)))


def _jpeg_variants() -> dict[str, bytes]:
    """JPEG files whose headers differ: what the loader's size parsing must walk or refuse."""
    rng = np.random.default_rng(8)
    colour = (rng.random((37, 53, 3)) * 255).astype(np.uint8)
    baseline = cv2.imencode(".jpg", colour)[1].tobytes()
    # An application segment of 60 KB before the frame (cameras write EXIF, XMP and ICC profiles so).
    payload = b"Exif\x00\x00" + bytes(60000)
    app1 = b"\xff\xe1" + (len(payload) + 2).to_bytes(2, "big") + payload
    return {
        "baseline": baseline,
        "large application segment": baseline[:2] + app1 + baseline[2:],
        "progressive": cv2.imencode(".jpg", colour, [cv2.IMWRITE_JPEG_PROGRESSIVE, 1])[1].tobytes(),
        "grey": cv2.imencode(".jpg", colour[:, :, 0])[1].tobytes(),
        "data after the image": baseline + b"trailer written by a camera",
    }


@pytest.mark.parametrize("variant", list(_jpeg_variants()))
def test_jpeg_codes_are_what_opencv_decodes_from_the_bytes(tmp_path, variant):
    """Every JPEG reads as OpenCV's decoding of its bytes (RGB order, grey as three equal channels),
    into an array the loader may adopt (C-contiguous, owning its data)."""
    data = _jpeg_variants()[variant]
    path = tmp_path / "photo.jpg"
    path.write_bytes(data)
    codes, encoding = images.read_image_codes(path)
    reference = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
    assert encoding == "srgb" and codes.dtype == np.uint8
    np.testing.assert_array_equal(codes, reference)
    assert codes.flags.c_contiguous and codes.flags.owndata

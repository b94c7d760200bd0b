"""Compact texel storage (8-bit and 16-bit sRGB codes, half floats) against float64 references.

References are independent of the code under test: colour-science's sRGB transfer functions (IEC
61966-2-1) in float64, and numpy box averages in float64 for the mips. Renders from compact storage
are compared with renders of the same panorama held as float32 (the exact path).
"""

from __future__ import annotations

import sys
from pathlib import Path

import colour
import cv2
import numpy as np
import pytest
from tolerances import CODE16, CODE16_LINEAR_ATOL, FLOAT32_ROUNDOFF, NEAR_ZERO_ATOL

import terrell
from terrell.colour.models import SPECTRA
from terrell.sampling.mipmap import TEXEL_FORMATS, MipPyramid, half_scale

DATA = Path(__file__).parents[1] / "data"

#: Half floats round to 11 significant bits: relative error at most 2⁻¹¹ of a normal value.
HALF_RELATIVE = 2.0**-11
#: Half's subnormals are spaced 2⁻²⁴ (in units of the scale): rounding to them is at most half that.
HALF_SUBNORMAL_ROUNDING = 2.0**-25
#: 8-bit output of compact and float32 storage: at most one code apart (the issue's bound; the mips'
#: 16-bit rounding is 1/257 of an 8-bit code, so only values at a rounding boundary can step).
OUTPUT_CODES = 1
#: Linear HDR output from half-float storage against float32 storage (the issue's bound).
HDR_RELATIVE = 1e-3
#: The floor under that relative bound, as a share of the view's brightest pixel: where a pixel is 0 in
#: both, or nearly, a relative comparison means nothing.
HDR_FLOOR = 1e-3


def _box_mips(level0: np.ndarray) -> list[np.ndarray]:
    """float64 area averages of an even-sized (H, 2H, 3) image, level by level (2×2 boxes)."""
    levels = [level0]
    while levels[-1].shape[0] > 1 and levels[-1].shape[0] % 2 == 0:
        a = levels[-1]
        levels.append(0.25 * (a[0::2, 0::2] + a[1::2, 0::2] + a[0::2, 1::2] + a[1::2, 1::2]))
    return levels


@pytest.mark.parametrize("bits", [8, 16])
def test_srgb_codes_decode_exactly_and_mips_average_in_linear_light(bits):
    rng = np.random.default_rng(bits)
    top = 2**bits - 1
    codes = rng.integers(0, top + 1, size=(64, 128, 3)).astype(np.uint8 if bits == 8 else np.uint16)
    panorama = terrell.Panorama(codes)
    assert panorama.texel_format == f"srgb{bits}"
    assert panorama.pyramid.level_data.dtype == TEXEL_FORMATS[f"srgb{bits}"][0]
    # Level 0 keeps the codes themselves, and decodes to the IEC 61966-2-1 curve.
    np.testing.assert_array_equal(panorama.pyramid.level(0), codes)
    reference0 = colour.models.eotf_sRGB(codes / top)
    np.testing.assert_allclose(panorama.pyramid.linear_level(0), reference0, rtol=FLOAT32_ROUNDOFF, atol=NEAR_ZERO_ATOL)
    # The mips: area averages of the *linear* float64 values, held as 16-bit sRGB codes.
    for k, reference in enumerate(_box_mips(reference0)[1:], start=1):
        assert panorama.pyramid.level(k).dtype == np.uint16
        encoded = colour.models.eotf_inverse_sRGB(panorama.pyramid.linear_level(k).astype(np.float64))
        expected = colour.models.eotf_inverse_sRGB(reference)
        # Each level rounds once to the nearest code (a level is made from the already rounded level above
        # it); the errors of the levels above it average. The average and re-encoding in float32 add float32
        # rounding, in encoded units.
        assert np.max(np.abs(encoded - expected)) <= k * 0.5 * CODE16 + 0.5 * CODE16 + FLOAT32_ROUNDOFF


def test_srgb8_mips_are_not_averaged_codes():
    # Black and white texels average to linear 0.5 (code ~188), not to code 127.5.
    codes = np.zeros((2, 4, 3), dtype=np.uint8)
    codes[0, 0::2] = 255
    codes[1, 1::2] = 255
    level1 = terrell.Panorama(codes).pyramid.linear_level(1)
    np.testing.assert_allclose(level1, 0.5, atol=CODE16_LINEAR_ATOL)


def test_half_floats_hold_a_sun_and_the_shadows_with_one_scale():
    rng = np.random.default_rng(7)
    # Shadows 2²⁶ below a sun far beyond half's largest value (65504): within the 2²⁹ documented.
    image = rng.uniform(0.05, 2.0, size=(64, 128, 3))
    image[10, 20] = (4e6, 3e6, 2e6)
    image[30, 40] = (1e-4, 1e-5, 0.0)  # deeper than that: half's subnormals, absolute rounding only
    panorama = terrell.Panorama(image.astype(np.float32), storage="half")
    assert panorama.texel_format == "half"
    scale = half_scale(float(np.float32(image.max())))
    assert 2.0**14 <= image.max() / scale < 2.0**15
    decoded = panorama.pyramid.linear_level(0).astype(np.float64)
    subnormal = np.zeros(image.shape, dtype=bool)
    subnormal[30, 40] = True
    np.testing.assert_allclose(decoded[~subnormal], image.astype(np.float32)[~subnormal], rtol=HALF_RELATIVE)
    # Half's subnormals are spaced 2⁻²⁴ (times the scale): rounding to them is at most half that.
    assert np.max(np.abs(decoded[subnormal] - image[subnormal])) <= HALF_SUBNORMAL_ROUNDING * scale
    for k, reference in enumerate(_box_mips(image.astype(np.float32).astype(np.float64))[1:], start=1):
        got = panorama.pyramid.linear_level(k).astype(np.float64)
        # One rounding per level, relative to each value (the sun's neighbours included).
        np.testing.assert_allclose(got, reference, rtol=(k + 1) * HALF_RELATIVE, atol=HALF_SUBNORMAL_ROUNDING * scale)


def test_half_scale_is_a_power_of_two_that_puts_the_brightest_just_below_two_to_the_fifteen():
    for brightest in (1e-30, 3.7e-5, 1.0, 65504.0, 1e9):
        scale = half_scale(brightest)
        assert np.log2(scale) == int(np.log2(scale))
        assert 2.0**14 <= brightest / scale < 2.0**15
    assert half_scale(0.0) == 1.0


def test_float_arrays_stay_float32_and_float16_arrays_stay_half():
    image = np.random.default_rng(3).random((16, 32, 3))
    assert terrell.Panorama(image).texel_format == "float32"
    assert terrell.Panorama(image.astype(np.float16)).texel_format == "half"
    assert terrell.Panorama((image * 255).astype(np.uint8), storage="float32").texel_format == "float32"
    with pytest.raises(ValueError, match="storage must be one of"):
        terrell.Panorama(image, storage="bf16")


def test_the_loader_keeps_file_precision(tmp_path, summit_srgb8):
    # JPEG: 8-bit codes, the decoder's own buffer as level 0.
    jpeg = terrell.load_panorama(terrell.bundled_panorama_path())
    assert jpeg.texel_format == "srgb8"
    np.testing.assert_array_equal(jpeg.pyramid.level(0), summit_srgb8)
    # 16-bit PNG: 16-bit codes.
    codes16 = (np.random.default_rng(5).random((32, 64, 3)) * 65535).astype(np.uint16)
    cv2.imwrite(str(tmp_path / "p16.png"), codes16[:, :, ::-1])
    png16 = terrell.load_panorama(tmp_path / "p16.png")
    assert png16.texel_format == "srgb16"
    np.testing.assert_array_equal(png16.pyramid.level(0), codes16)
    # Radiance HDR: half floats.
    assert terrell.load_panorama(DATA / "hdr" / "quarry_01_1k.hdr").texel_format == "half"


@pytest.mark.parametrize("texel_format", list(TEXEL_FORMATS))
def test_from_image_builds_every_format_like_the_panorama_does(texel_format):
    rng = np.random.default_rng(11)
    if texel_format.startswith("srgb"):
        image = rng.integers(0, 256 if texel_format == "srgb8" else 65536, (16, 32, 3)).astype(
            TEXEL_FORMATS[texel_format][0]
        )
        reference = terrell.Panorama(image).pyramid
    else:
        image = rng.uniform(0.0, 3e5, (16, 32, 3)).astype(np.float32)
        reference = terrell.Panorama(image, storage=texel_format).pyramid
    pyramid = MipPyramid.from_image(image, texel_format)
    assert pyramid.texel_format == texel_format == reference.texel_format
    for k in range(pyramid.levels):
        np.testing.assert_array_equal(pyramid.level(k), reference.level(k))


def test_adopt_refuses_arrays_it_cannot_own():
    codes = np.zeros((4, 8, 3), dtype=np.uint8)
    with pytest.raises(ValueError, match="owns its data"):
        MipPyramid.adopt(codes[:, :, ::-1], "srgb8")
    with pytest.raises(TypeError, match="srgb16"):
        MipPyramid.adopt(codes.copy(), "srgb16")


@pytest.fixture(scope="module")
def summit_pair(summit_srgb8):
    """The summit at 1024×512 as 8-bit codes, and the same codes decoded and held as float32."""
    small = np.ascontiguousarray(summit_srgb8[::4, ::4])
    return terrell.Panorama(small), terrell.Panorama(small, storage="float32")


@pytest.fixture(scope="module")
def summit_unstored_level(summit_srgb8):
    """The same 8-bit codes with level 1 not stored (as a panorama taller than 4728 rows keeps it)."""
    small = np.ascontiguousarray(summit_srgb8[::4, ::4])
    return terrell.Panorama.from_pyramid(MipPyramid.adopt(small.copy(), "srgb8", virtual_level=True))


@pytest.mark.parametrize("level_one", ["stored", "unstored"])
@pytest.mark.parametrize(
    "view",
    [
        dict(),
        dict(sampling="trilinear"),
        dict(projection="equirect", size=(256, 128)),
        dict(projection="fisheye", fov_deg=200.0, size=(160, 160), look_deg=(30.0, 80.0, 0.0)),
        dict(effects="full", exposure_ev=-3.0),
        dict(effects="full", spectrum="primaries", exposure_ev=-3.0),
        dict(effects="doppler"),
        dict(beta=0.0, look_deg=(180.0, 89.0, 0.0)),
    ],
)
def test_8bit_storage_renders_within_one_code_of_float32_storage(summit_pair, summit_unstored_level, view, level_one):
    compact, exact = summit_pair
    if level_one == "unstored":
        compact = summit_unstored_level
        assert compact.pyramid.virtual_levels == (1,)
    kwargs = dict(beta=0.9, size=(192, 108)) | view
    a = terrell.render(compact, **kwargs).astype(int)
    b = terrell.render(exact, **kwargs).astype(int)
    assert np.max(np.abs(a - b)) <= OUTPUT_CODES


@pytest.mark.parametrize("projection", ["equirect", "perspective"])
def test_level0_lookups_are_bit_identical_across_the_seam_and_the_poles(summit_pair, projection):
    # Bilinear lookups read level 0 only, whose decoded codes are the float32 texels exactly: wrap
    # addressing across the seam and over the poles must agree to the bit. The equirect view sees the
    # seam and both poles; the perspective one looks straight up across the seam.
    compact, exact = summit_pair
    kwargs = dict(beta=0.5, sampling="bilinear", encoding="linear", projection=projection)
    kwargs |= dict(size=(256, 128)) if projection == "equirect" else dict(size=(96, 96), look_deg=(180.0, 90.0, 0.0))
    np.testing.assert_array_equal(terrell.render(compact, **kwargs), terrell.render(exact, **kwargs))


def test_hdr_half_storage_renders_within_1e_3_of_float32_storage():
    linear = terrell.load_panorama(DATA / "hdr" / "quarry_01_1k.hdr")
    exact = terrell.Panorama(linear.image, storage="float32")
    for effects in ("geometry", "full"):
        kwargs = dict(beta=0.9, size=(128, 72), effects=effects, encoding="linear")
        a = terrell.render(linear, **kwargs).astype(np.float64)
        b = terrell.render(exact, **kwargs).astype(np.float64)
        # Relative to each pixel, with a floor against 0/0.
        np.testing.assert_allclose(a, b, rtol=HDR_RELATIVE, atol=HDR_RELATIVE * HDR_FLOOR * b.max())


def test_two_compiled_render_loops_serve_every_mode_and_format(summit_pair, tmp_path):
    compact, exact = summit_pair
    half = terrell.Panorama(exact.image, storage="half")
    spectral = terrell.blackbody_panorama(5000.0, height=8, wavelengths_nm=np.linspace(300.0, 900.0, 7))
    for panorama in (compact, exact, half, spectral):
        for effects in ("geometry", "searchlight", "doppler", "full"):
            for spectrum in SPECTRA:
                terrell.render(panorama, beta=0.6, size=(8, 6), effects=effects, spectrum=spectrum)
        for projection, fov in (("perspective", 90.0), ("equirect", 90.0), ("fisheye", 180.0)):
            for sampling in ("anisotropic", "trilinear", "bilinear"):
                for encoding in ("srgb", "linear"):
                    terrell.render(
                        panorama,
                        beta=0.6,
                        size=(8, 6),
                        projection=projection,
                        fov_deg=fov,
                        sampling=sampling,
                        encoding=encoding,
                        supersample=2,
                    )
    # Two compiled loops in all, one signature each: one without the spectral models (geometry,
    # searchlight), compiled for the first image, and one with them, compiled at the first colour view;
    # every texel format, projection, sampling mode, encoding and model shares them.
    kernels = sys.modules["terrell.render.loop"]
    assert len(kernels.render_kernel.signatures) == 1
    assert len(kernels.render_colour_kernel.signatures) == 1
    assert kernels.render_kernel.signatures == kernels.render_colour_kernel.signatures

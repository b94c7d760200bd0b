"""An 8-bit panorama's unstored level 1 (terrell.sampling.mipmap VIRTUAL_LEVEL_BYTES): it is chosen by
size, reads as the 2×2 means of level 0 (against float64 references, across the seam and the poles),
builds the levels below it as a stored level 1 would, and goes to the viewer as the same 8-bit codes.
Its renders against float32 storage: tests/sampling/test_texel_formats.py."""

from __future__ import annotations

import colour
import numpy as np
import pytest
from sampler_reference import bilinear_reference, run_samplers, wrapped_texel
from tolerances import CODE16, CODE16_LINEAR_ATOL, FLOAT32_ROUNDOFF, NEAR_ZERO_ATOL

from terrell.sampling.mipmap import VIRTUAL_LEVEL_BYTES, MipPyramid
from terrell.viewer.payloads import pyramid_level_bytes, upload_format

# A lookup of the unstored level (float32 decoded texels; their means and weights in float64) against
# the float64 reference of the same codes: the decode table's float32 rounding (FLOAT32_ROUNDOFF).


@pytest.fixture(scope="module")
def codes() -> np.ndarray:
    return np.random.default_rng(7).integers(0, 256, size=(32, 64, 3)).astype(np.uint8)


def test_large_8bit_panoramas_leave_level_one_unstored():
    # The threshold: level 1's 16-bit codes above 64 MiB, i.e. more than 4728 rows (allocating only
    # reserves the memory, so these cost nothing).
    below = 4728  # (4728 / 2) · 4728 · 3 · 2 bytes = 67 060 512 ≤ 64 MiB
    assert below // 2 * below * 3 * 2 <= VIRTUAL_LEVEL_BYTES < (below + 2) // 2 * (below + 2) * 3 * 2
    assert MipPyramid.allocate(below, 2 * below, 3, "srgb8").virtual_levels == ()
    big = MipPyramid.allocate(below + 2, 2 * (below + 2), 3, "srgb8")
    assert big.virtual_levels == (1,) and big.offsets[1] == -1
    assert big.mip_data.size == 3 * sum(int(h * w) for h, w in zip(big.heights[2:], big.widths[2:], strict=True))
    # 12000×6000 and 16384×8192 JPEGs do; 16-bit, half and float32 storage never do.
    assert MipPyramid.allocate(6000, 12000, 3, "srgb8").virtual_levels == (1,)
    assert MipPyramid.allocate(8192, 16384, 3, "srgb8").virtual_levels == (1,)
    for fmt in ("srgb16", "half", "float32"):
        assert MipPyramid.allocate(6000, 12000, 3, fmt).virtual_levels == ()
    with pytest.raises(ValueError, match="even height"):
        MipPyramid.allocate(33, 66, 3, "srgb8", virtual_level=True)
    with pytest.raises(ValueError, match="even height"):
        MipPyramid.allocate(32, 64, 3, "float32", virtual_level=True)


@pytest.mark.parametrize("height", [32, 30])  # level 1 of even and of odd height (level 2 by area weights)
def test_the_unstored_level_is_the_2x2_means_of_level_zero(height):
    codes = np.random.default_rng(height).integers(0, 256, size=(height, 2 * height, 3)).astype(np.uint8)
    virtual = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=True)
    stored = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=False)
    assert virtual.nbytes == stored.nbytes - (height // 2) * height * 3 * 2
    with pytest.raises(ValueError, match="not stored"):
        virtual.level(1)
    linear0 = colour.models.eotf_sRGB(codes / 255.0)
    means = 0.25 * (linear0[0::2, 0::2] + linear0[1::2, 0::2] + linear0[0::2, 1::2] + linear0[1::2, 1::2])
    np.testing.assert_allclose(virtual.linear_level(1), means, rtol=FLOAT32_ROUNDOFF, atol=NEAR_ZERO_ATOL)
    np.testing.assert_allclose(
        virtual.linear_level(1, slice(5, 9)), means[5:9], rtol=FLOAT32_ROUNDOFF, atol=NEAR_ZERO_ATOL
    )
    assert virtual.linear_level(1, slice(20, 30)).shape == (0, height, 3)
    with pytest.raises(ValueError, match="contiguous"):
        virtual.linear_level(1, slice(None, None, 2))
    # The levels below are built from the exact means (a stored level 1 is rounded to 16 bits first):
    # within a code of the stored pyramid's, and (even sizes: 2×2 boxes all the way) each rounded once
    # to the nearest 16-bit code against float64 box means of the means.
    reference = means
    for k in range(2, virtual.levels):
        assert np.max(np.abs(virtual.level(k).astype(int) - stored.level(k).astype(int))) <= 1
        if reference is None or reference.shape[0] % 2:
            reference = None
            continue
        reference = 0.25 * (
            reference[0::2, 0::2] + reference[1::2, 0::2] + reference[0::2, 1::2] + reference[1::2, 1::2]
        )
        encoded = colour.models.eotf_inverse_sRGB(virtual.linear_level(k).astype(np.float64))
        assert (
            np.max(np.abs(encoded - colour.models.eotf_inverse_sRGB(reference)))
            <= (k - 1) * 0.5 * CODE16 + FLOAT32_ROUNDOFF
        )


def test_lookups_in_the_unstored_level_across_the_seam_and_over_the_poles(codes):
    # Trilinear at lod 1 reads level 1 alone: bilinear between its texels, each the 2×2 mean of level
    # 0 addressed as the panorama is (round the seam, over a pole half a turn round).
    virtual = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=True)
    linear0 = colour.models.eotf_sRGB(codes / 255.0)
    means = 0.25 * (linear0[0::2, 0::2] + linear0[1::2, 0::2] + linear0[0::2, 1::2] + linear0[1::2, 1::2])
    # Level-0 coordinates (the sampler scales them to level 1): the seam, both poles, both at once.
    points = np.array([(0.3, 10.2, 1.0), (63.8, 17.0, 1.0), (20.0, 0.4, 1.0), (44.5, 31.7, 1.0), (0.2, 0.3, 1.0),
                       (63.9, 31.9, 1.0), (31.0, 15.0, 1.0), (64.0, 8.0, 1.0)])  # fmt: skip
    ours = run_samplers(virtual, 1, points)
    reference = np.array([bilinear_reference(means, u / 2, v / 2, wrapped_texel) for u, v, _ in points])
    np.testing.assert_allclose(ours, reference, atol=FLOAT32_ROUNDOFF, rtol=0)
    # Between levels 1 and 2 (and 0 and 1) the blend is the stored pyramid's, within its 16-bit rounding.
    stored = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=False)
    blended = np.array([(u, v, lod) for u, v, _ in points for lod in (0.5, 1.5)])
    np.testing.assert_allclose(
        run_samplers(virtual, 1, blended), run_samplers(stored, 1, blended), atol=CODE16_LINEAR_ATOL, rtol=0
    )


def test_the_viewer_gets_the_unstored_level_as_8bit_codes(codes):
    virtual = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=True)
    stored = MipPyramid.adopt(codes.copy(), "srgb8", virtual_level=False)
    assert upload_format(virtual) == "srgb8"
    a = [pyramid_level_bytes(virtual, k) for k in range(virtual.levels)]
    b = [pyramid_level_bytes(stored, k) for k in range(stored.levels)]
    assert [x.shape for x in a] == [y.shape for y in b] and all(x.dtype == np.uint8 for x in a)
    # Encoded from the exact means, against the stored 16-bit codes rounded to 8: at most one code;
    # level 0 the same codes; the levels below within a code (built from the means or the codes).
    np.testing.assert_array_equal(a[0], b[0])
    assert np.max(np.abs(a[1].astype(int) - b[1].astype(int))) <= 1
    for x, y in zip(a[2:], b[2:], strict=True):
        assert np.max(np.abs(x.astype(int) - y.astype(int))) <= 1

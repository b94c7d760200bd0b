"""The compiled samplers (terrell.sampling.kernels) against numpy references written here.

The references follow the definitions, not the code: bilinear interpolation between the four texel
centres around a point (centres at +0.5); ``wrap`` addressing continues a panorama round the
longitude seam and over the poles (the row above the top is the top row half a turn round), ``clamp``
addressing repeats an image's edge texels (OpenGL's CLAMP_TO_EDGE); mips are OpenCV's area averages
of each previous level (``cv2.resize`` with ``INTER_AREA``), level k's coordinates are level 0's times
W_k/W_0 and H_k/H_0, and trilinear blends the two levels around the level of detail linearly.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from sampler_reference import bilinear_reference as _bilinear_reference
from sampler_reference import lookups
from sampler_reference import run_samplers as _run
from sampler_reference import wrapped_texel as _wrapped
from tolerances import CODE16_LINEAR_ATOL, FLOAT32_ROUNDOFF, ROUNDOFF

from terrell.sampling.mipmap import MipPyramid

# Compiled (float64 weights on float32 texels) against numpy (float64 throughout): float32 texels are
# read exactly, so only the float64 rounding of a four-term sum differs (ROUNDOFF). Mips made by the
# pyramid (OpenCV in float32, level by level) against OpenCV in float32 here: the same operations, so
# equal up to how the buffer was filled (FLOAT32_ROUNDOFF).


def _clamped(level: np.ndarray, i: int, j: int) -> np.ndarray:
    height, width = level.shape[:2]
    return level[min(max(j, 0), height - 1), min(max(i, 0), width - 1)].astype(np.float64)


def _area_mips(image: np.ndarray, wrap: bool) -> list[np.ndarray]:
    levels = [image.astype(np.float32)]
    while (levels[-1].shape[0] > 1) if wrap else (levels[-1].shape[:2] != (1, 1)):
        h, w = levels[-1].shape[:2]
        h = max(1, h // 2)
        w = 2 * h if wrap else max(1, w // 2)
        levels.append(cv2.resize(levels[-1], (w, h), interpolation=cv2.INTER_AREA).reshape(h, w, 3))
    return levels


def test_wrap_addressing_at_the_seam_and_over_the_poles():
    rng = np.random.default_rng(1)
    image = rng.random((8, 16, 3)).astype(np.float32)
    pyramid = MipPyramid.from_image(image)
    # Points near the seam (u within a texel of 0 or W), past the top and bottom rows, and inside.
    points = np.array(
        [
            (0.1, 3.3, 0),
            (15.9, 4.7, 0),
            (0.5, 0.2, 0),
            (7.25, 0.1, 0),
            (12.0, 7.9, 0),
            (15.95, 0.05, 0),
            (6.3, 4.4, 0),
            (16.0, 2.0, 0),
        ]
    )
    ours = _run(pyramid, 0, points)
    reference = np.array([_bilinear_reference(image, u, v, _wrapped) for u, v, _ in points])
    np.testing.assert_allclose(ours, reference, atol=ROUNDOFF, rtol=0)


def test_panorama_trilinear_blends_the_area_averaged_levels():
    rng = np.random.default_rng(2)
    image = rng.random((16, 32, 3)).astype(np.float32)
    pyramid = MipPyramid.from_image(image)
    levels = _area_mips(image, wrap=True)
    for k, level in enumerate(levels):
        np.testing.assert_allclose(pyramid.level(k), level, atol=FLOAT32_ROUNDOFF, rtol=0)
    points = np.array(
        [(u, v, lod) for u, v in [(0.3, 0.4), (17.2, 9.9), (31.8, 15.7)] for lod in (0.0, 0.6, 1.0, 2.25, 9.0)]
    )
    ours = _run(pyramid, 1, points)
    reference = []
    top = len(levels) - 1
    for u, v, lod in points:
        k = min(int(lod), top)
        t = 0.0 if lod >= top else lod - k
        scale = levels[k].shape[1] / 32
        value = _bilinear_reference(levels[k], u * scale, v * scale, _wrapped)
        if t > 0:
            scale1 = levels[k + 1].shape[1] / 32
            value = value + t * (_bilinear_reference(levels[k + 1], u * scale1, v * scale1, _wrapped) - value)
        reference.append(value)
    np.testing.assert_allclose(ours, np.array(reference), atol=FLOAT32_ROUNDOFF, rtol=0)


def test_image_stacks_have_their_own_level_chains_down_to_one_texel():
    shapes = [(23, 37), (16, 16), (1, 5)]
    pyramid = MipPyramid.allocate_images(shapes, 3)
    assert pyramid.addressing == "clamp" and pyramid.images == 3
    for m, (height, width) in enumerate(shapes):
        chain = []
        while True:
            chain.append((height, width))
            if (height, width) == (1, 1):
                break
            height, width = max(1, height // 2), max(1, width // 2)
        assert int(pyramid.level_counts[m]) == len(chain)
        for k, (h, w) in enumerate(chain):
            assert pyramid.image_level(m, k).shape == (h, w, 3)
            entry = int(pyramid.first_levels[m]) + k
            # Level-0 coordinates scale to level k by width and height apart (odd sizes halve unevenly).
            assert pyramid.scales[entry] == w / chain[0][1] and pyramid.scales_v[entry] == h / chain[0][0]
    with pytest.raises(IndexError, match="levels"):
        pyramid.image_level(1, 5)


def test_clamp_addressing_repeats_the_edge_texels():
    rng = np.random.default_rng(3)
    images = [rng.random((7, 11, 3)).astype(np.float32), rng.random((5, 5, 3)).astype(np.float32)]
    pyramid = MipPyramid.from_images(images)
    for m, image in enumerate(images):
        h, w = image.shape[:2]
        # Corners, edges, a point past the image, and the inside.
        points = np.array(
            [
                (0.0, 0.0, 0),
                (w, h, 0),
                (0.2, h / 2, 0),
                (w - 0.1, 1.3, 0),
                (-3.0, h + 2.0, 0),
                (w / 2 + 0.3, h / 2 - 0.2, 0),
            ]
        )
        ours = _run(pyramid, 2, points, image=m)
        reference = np.array([_bilinear_reference(image, u, v, _clamped) for u, v, _ in points])
        np.testing.assert_allclose(ours, reference, atol=ROUNDOFF, rtol=0)


@pytest.mark.parametrize("texel_format", ["float32", "srgb8"])
def test_image_trilinear_scales_width_and_height_apart(texel_format):
    rng = np.random.default_rng(4)
    size = (13, 27)  # odd: 13×27 → 6×13 → 3×6 → 1×3 → 1×1
    if texel_format == "srgb8":
        codes = rng.integers(0, 256, size=(*size, 3)).astype(np.uint8)
        pyramid = MipPyramid.from_images([np.zeros((4, 4, 3), np.uint8), codes], "srgb8")
        image = pyramid.linear_level(int(pyramid.first_levels[1]))
    else:
        image = rng.random((*size, 3)).astype(np.float32)
        pyramid = MipPyramid.from_images([np.zeros((4, 4, 3), np.float32), image])
    levels = _area_mips(image, wrap=False)
    first = int(pyramid.first_levels[1])
    # 16-bit mips of 8-bit sources round each level to a 16-bit sRGB code (≤ 1/65535 in encoded units,
    # below 1e-4 in linear): compare the float32 pyramid exactly and the compact one to that rounding.
    tolerance = FLOAT32_ROUNDOFF if texel_format == "float32" else CODE16_LINEAR_ATOL
    for k, level in enumerate(levels):
        np.testing.assert_allclose(pyramid.linear_level(first + k), level, atol=tolerance, rtol=0)
    points = np.array(
        [(u, v, lod) for u, v in [(0.2, 12.9), (13.4, 6.6), (26.9, 0.1)] for lod in (0.0, 0.5, 1.7, 3.0, 7.0)]
    )
    ours = _run(pyramid, 3, points, image=1)
    top = len(levels) - 1
    reference = []
    for u, v, lod in points:
        k = min(int(lod), top)
        t = 0.0 if lod >= top else lod - k

        def at(level, u=u, v=v):
            sx, sy = level.shape[1] / size[1], level.shape[0] / size[0]
            return _bilinear_reference(level, u * sx, v * sy, _clamped)

        value = at(levels[k])
        if t > 0:
            value = value + t * (at(levels[k + 1]) - value)
        reference.append(value)
    np.testing.assert_allclose(ours, np.array(reference), atol=tolerance, rtol=0)


def test_a_panorama_and_an_image_stack_share_one_argument_signature():
    """One compiled specialization of a loop serves panoramas and image stacks of every format."""
    rng = np.random.default_rng(5)
    pyramids = [
        MipPyramid.from_image(rng.random((4, 8, 3)).astype(np.float32)),
        MipPyramid.from_image(rng.integers(0, 256, (4, 8, 3)).astype(np.uint8), "srgb8"),
        MipPyramid.from_images([rng.random((3, 5, 3)).astype(np.float32)]),
        MipPyramid.from_images([rng.integers(0, 65536, (3, 5, 3)).astype(np.uint16)], "srgb16"),
        MipPyramid.from_images([rng.random((3, 5, 3)).astype(np.float32)], "half"),
    ]
    for pyramid in pyramids:
        _run(pyramid, 0 if pyramid.addressing == "wrap" else 2, np.array([[1.0, 1.0, 0.0]]))
    # Every lookup of this module, whatever it sampled, went through one specialization.
    assert len(lookups.signatures) == 1

"""The magnification filters (``bicubic``, ``lanczos``; terrell.sampling.kernels) against independent
references.

* Pillow's ``resize`` in mode ``"F"`` (float32): ``Image.BICUBIC`` is Keys' cubic convolution with
  a = −0.5 (Catmull–Rom) and ``Image.LANCZOS`` is Lanczos-3, both with their weights normalised to sum
  1. An integer-factor upscale by s puts output pixel x at input texel coordinate (x + ½)/s, the very
  points a sampler is asked for. Pillow drops the taps past an image's edge (and renormalises), which
  is neither addressing, so the image is first padded by more than the kernel's reach as the pyramid
  addresses it — round the seam and over the poles for a panorama, the edge texel repeated for an
  image — and the padding cropped from Pillow's result, then clamped at 0 as the samplers clamp
  (their negative lobes can undershoot below 0 beside a bright texel). (OpenCV does not serve: its
  ``INTER_CUBIC`` is a = −0.75 and its ``INTER_LANCZOS4`` 8×8 taps; SciPy is not a dependency.)
* The separable kernels evaluated directly in float64 numpy here (sinc from ``np.sinc``), with wrap
  addressing written as a loop of reflections, for points anywhere, 8-bit sRGB texels included.

And the filters' own properties: they reproduce constants (their weights sum to 1) and, bicubic
exactly, Lanczos-3 to its kernel's first moment, linear ramps; where the footprint is larger than a
texel the sampler is the anisotropic one, bit for bit.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest
from PIL import Image
from tolerances import FEW_ULPS, FLOAT32_ROUNDOFF, ROUNDOFF

from terrell.sampling.kernels import (
    sample_anisotropic,
    sample_anisotropic_magnified,
    sample_bicubic,
    sample_bilinear,
    sample_image_bicubic,
    sample_image_lanczos,
    sample_lanczos,
)
from terrell.sampling.mipmap import MipPyramid

# Compiled (float64 weights on float32 texels) against numpy in float64: only the order of a 16- or
# 36-term sum and of the weights' arithmetic differs (ROUNDOFF).
#: Against Pillow, which keeps its horizontal pass's result as float32 before the vertical one: the
#: float32 rounding of values in [0, 1] (FLOAT32_ROUNDOFF; measured ≤ 7e-8).
PILLOW_TOLERANCE = FLOAT32_ROUNDOFF
#: Lanczos-3's weights, normalised, have a first moment Σ w_m (x_m − x) of up to 0.01998 texels
#: (0 at texel centres and midpoints, by symmetry): how far it moves a linear ramp (Catmull–Rom: 0).
LANCZOS_RAMP_TEXELS = 0.02
#: On the ramp at least half that moment shows (the Lanczos case is not the bicubic one again).
LANCZOS_RAMP_SEEN = 0.01
#: Pillow's upscale of the unpadded image differs from ours at its edges by more than this: the padded
#: comparison is not passing by accident.
UNPADDED_DIFFERENCE = 1e-3
#: Both kernels dip below −LOBE_DEPTH on their negative lobe (and overshoot white by as much), so the
#: clamp below 0 and the overshoot above 1 are exercised.
LOBE_DEPTH = 0.01
#: The filter of one bright texel against the raw kernel product: Lanczos-3's weights, normalised over
#: its window, are ~1e-3 off the raw product (Catmull–Rom's sum to 1 already).
NORMALISED_KERNEL_ATOL = 0.01
#: Texels of padding round an image for Pillow: more than Lanczos-3's reach (3 texels).
PAD = 4

MODES = {"bicubic": (0, 2, Image.BICUBIC), "lanczos": (1, 3, Image.LANCZOS)}


@numba.njit(cache=True)
def _lookups(texture, image, mode, points, out):
    """One magnification sampler at every (u, v) of ``points``: mode 0 panorama bicubic, 1 panorama
    Lanczos, 2 image bicubic, 3 image Lanczos."""
    for n in range(points.shape[0]):
        u, v = points[n, 0], points[n, 1]
        if mode == 0:
            r, g, b = sample_bicubic(texture, u, v)
        elif mode == 1:
            r, g, b = sample_lanczos(texture, u, v)
        elif mode == 2:
            r, g, b = sample_image_bicubic(texture, image, u, v)
        else:
            r, g, b = sample_image_lanczos(texture, image, u, v)
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = b


@numba.njit(cache=True)
def _footprint_lookups(texture, mode, footprints, out):
    """At every row (u, v, du/dx, dv/dx, du/dy, dv/dy, cos φ) of ``footprints``: mode 0 anisotropic,
    1 bicubic-magnified, 2 Lanczos-magnified, 3 bilinear, 4 bicubic, 5 Lanczos (16 taps at most)."""
    for n in range(footprints.shape[0]):
        u, v, a, b, c, d, cos_latitude = (
            footprints[n, 0],
            footprints[n, 1],
            footprints[n, 2],
            footprints[n, 3],
            footprints[n, 4],
            footprints[n, 5],
            footprints[n, 6],
        )
        if mode == 0:
            r, g, bl = sample_anisotropic(texture, u, v, a, b, c, d, cos_latitude, 16)
        elif mode == 1:
            r, g, bl = sample_anisotropic_magnified(texture, u, v, a, b, c, d, cos_latitude, 16, False)
        elif mode == 2:
            r, g, bl = sample_anisotropic_magnified(texture, u, v, a, b, c, d, cos_latitude, 16, True)
        elif mode == 3:
            r, g, bl = sample_bilinear(texture, u, v)
        elif mode == 4:
            r, g, bl = sample_bicubic(texture, u, v)
        else:
            r, g, bl = sample_lanczos(texture, u, v)
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = bl


def _run(pyramid: MipPyramid, mode: int, points: np.ndarray, image: int = 0) -> np.ndarray:
    out = np.empty((len(points), 3))
    _lookups(pyramid.texture, image, mode, np.ascontiguousarray(points, dtype=np.float64), out)
    return out


def _run_footprints(pyramid: MipPyramid, mode: int, footprints: np.ndarray) -> np.ndarray:
    out = np.empty((len(footprints), 3))
    _footprint_lookups(pyramid.texture, mode, np.ascontiguousarray(footprints, dtype=np.float64), out)
    return out


# --- references -------------------------------------------------------------------------------------


def _keys(t: np.ndarray, a: float = -0.5) -> np.ndarray:
    """Keys' cubic convolution kernel (1981)."""
    t = np.abs(t)
    return np.where(
        t <= 1, (a + 2) * t**3 - (a + 3) * t**2 + 1, np.where(t < 2, a * t**3 - 5 * a * t**2 + 8 * a * t - 4 * a, 0.0)
    )


def _lanczos3(t: np.ndarray) -> np.ndarray:
    return np.where(np.abs(t) < 3, np.sinc(t) * np.sinc(t / 3), 0.0)


KERNELS = {"bicubic": (_keys, 2), "lanczos": (_lanczos3, 3)}


def _wrapped_any(level: np.ndarray, i: int, j: int) -> np.ndarray:
    """Texel (i, j) of a panorama, any distance past its rows: each step over a pole mirrors the row
    and turns half a revolution."""
    height, width = level.shape[:2]
    while not 0 <= j < height:
        j, i = (-1 - j, i + width // 2) if j < 0 else (2 * height - 1 - j, i + width // 2)
    return level[j, i % width].astype(np.float64)


def _clamped(level: np.ndarray, i: int, j: int) -> np.ndarray:
    height, width = level.shape[:2]
    return level[min(max(j, 0), height - 1), min(max(i, 0), width - 1)].astype(np.float64)


def _separable_reference(level: np.ndarray, u: float, v: float, name: str, texel) -> np.ndarray:
    """The kernel's weights at the texel centres within its reach of (u, v), each axis normalised;
    clamped at 0."""
    kernel, reach = KERNELS[name]
    i0, j0 = int(np.floor(u - 0.5)), int(np.floor(v - 0.5))
    columns = np.arange(i0 - reach + 1, i0 + reach + 1)
    rows = np.arange(j0 - reach + 1, j0 + reach + 1)
    wx = kernel(u - (columns + 0.5))
    wy = kernel(v - (rows + 0.5))
    wx, wy = wx / wx.sum(), wy / wy.sum()
    value = sum(wy[b] * wx[a] * texel(level, int(i), int(j)) for b, j in enumerate(rows) for a, i in enumerate(columns))
    return np.maximum(value, 0.0)


def _padded(image: np.ndarray, texel) -> np.ndarray:
    """``image`` with PAD texels round it, each fetched by ``texel`` (its addressing)."""
    height, width = image.shape[:2]
    return np.array(
        [[texel(image, i, j) for i in range(-PAD, width + PAD)] for j in range(-PAD, height + PAD)], dtype=np.float32
    )


def _pillow_upscale(image: np.ndarray, scale: int, resample, texel) -> np.ndarray:
    """Pillow's ``scale``× resize of ``image`` (H, W, 3) as addressed by ``texel``, per channel in mode F."""
    padded = _padded(image, texel)
    channels = []
    for c in range(image.shape[2]):
        plane = Image.fromarray(np.ascontiguousarray(padded[:, :, c]), mode="F")
        resized = np.asarray(
            plane.resize((padded.shape[1] * scale, padded.shape[0] * scale), resample), dtype=np.float64
        )
        channels.append(resized[PAD * scale : -PAD * scale, PAD * scale : -PAD * scale])
    return np.maximum(np.stack(channels, axis=-1), 0.0)


def _upscale_points(height: int, width: int, scale: int) -> np.ndarray:
    """The texel coordinates of the output pixels of a ``scale``× upscale, row by row."""
    y, x = np.mgrid[0 : height * scale, 0 : width * scale]
    return np.stack([(x.ravel() + 0.5) / scale, (y.ravel() + 0.5) / scale], axis=1)


# --- against Pillow ---------------------------------------------------------------------------------


@pytest.mark.parametrize("scale", [2, 3])
@pytest.mark.parametrize("name", MODES)
def test_panorama_upscale_matches_pillow_round_the_seam_and_over_the_poles(name, scale):
    """Every output pixel of an integer upscale of a small random panorama, the first and last columns
    (the seam) and rows (the poles) included."""
    rng = np.random.default_rng(10 + scale)
    image = rng.random((8, 16, 3)).astype(np.float32)
    mode, _, resample = MODES[name]
    ours = _run(MipPyramid.from_image(image), mode, _upscale_points(8, 16, scale)).reshape(8 * scale, 16 * scale, 3)
    reference = _pillow_upscale(image, scale, resample, _wrapped_any)
    np.testing.assert_allclose(ours, reference, atol=PILLOW_TOLERANCE, rtol=0)
    # The padding matters: the seam's columns see the far side, the poles' rows the far half.
    unpadded = np.stack(
        [
            np.asarray(
                Image.fromarray(np.ascontiguousarray(image[:, :, c]), mode="F").resize(
                    (16 * scale, 8 * scale), resample
                )
            )
            for c in range(3)
        ],
        axis=-1,
    )
    assert np.abs(ours[0] - unpadded[0]).max() > UNPADDED_DIFFERENCE
    assert np.abs(ours[:, 0] - unpadded[:, 0]).max() > UNPADDED_DIFFERENCE


@pytest.mark.parametrize("name", MODES)
def test_image_upscale_matches_pillow_with_the_edge_texels_repeated(name):
    """The second image of a stack (odd sizes), clamp-addressed: its edges repeat the edge texels."""
    rng = np.random.default_rng(20)
    images = [rng.random((5, 9, 3)).astype(np.float32), rng.random((7, 11, 3)).astype(np.float32)]
    pyramid = MipPyramid.from_images(images)
    _, mode, resample = MODES[name]
    ours = _run(pyramid, mode, _upscale_points(7, 11, 2), image=1).reshape(14, 22, 3)
    np.testing.assert_allclose(ours, _pillow_upscale(images[1], 2, resample, _clamped), atol=PILLOW_TOLERANCE, rtol=0)


# --- against the kernels in numpy -----------------------------------------------------------------


@pytest.mark.parametrize("texel_format", ["float32", "srgb8"])
@pytest.mark.parametrize("name", MODES)
def test_panorama_lookups_match_the_kernel_anywhere(name, texel_format):
    """Random points, and points on texel centres, across the seam and within a texel of each pole;
    8-bit sRGB texels are decoded to linear before they are weighted."""
    rng = np.random.default_rng(30)
    if texel_format == "srgb8":
        pyramid = MipPyramid.from_image(rng.integers(0, 256, (8, 16, 3)).astype(np.uint8), "srgb8")
    else:
        pyramid = MipPyramid.from_image(rng.random((8, 16, 3)).astype(np.float32))
    level = pyramid.linear_level(0)
    points = np.concatenate(
        [
            rng.uniform((0.0, 0.0), (16.0, 8.0), (40, 2)),
            [
                (0.0, 4.0),
                (16.0, 4.0),
                (0.1, 0.05),
                (15.9, 7.95),
                (8.0, 0.0),
                (3.5, 0.5),
                (12.5, 7.5),
                (0.5, 3.5),
                (7.25, 0.3),
            ],
        ]
    )
    mode = MODES[name][0]
    ours = _run(pyramid, mode, points)
    reference = np.array([_separable_reference(level, u, v, name, _wrapped_any) for u, v in points])
    np.testing.assert_allclose(ours, reference, atol=ROUNDOFF, rtol=0)


@pytest.mark.parametrize("name", MODES)
def test_image_lookups_clamp_anywhere(name):
    rng = np.random.default_rng(31)
    image = rng.random((6, 4, 3)).astype(np.float32)
    pyramid = MipPyramid.from_images([rng.random((3, 3, 3)).astype(np.float32), image])
    points = np.array([(0.0, 0.0), (4.0, 6.0), (-2.0, 7.5), (2.2, 0.1), (3.9, 3.3), (1.7, 2.9), (10.0, -4.0)])
    ours = _run(pyramid, MODES[name][1], points, image=1)
    reference = np.array([_separable_reference(image, u, v, name, _clamped) for u, v in points])
    np.testing.assert_allclose(ours, reference, atol=ROUNDOFF, rtol=0)


@pytest.mark.parametrize("name", MODES)
def test_small_panoramas_reflect_over_the_poles_as_often_as_it_takes(name):
    """A panorama of 1 or 2 rows: Lanczos-3's six rows reach past both poles (no read outside it)."""
    rng = np.random.default_rng(32)
    for height in (1, 2):
        image = rng.random((height, 2 * height, 3)).astype(np.float32)
        points = rng.uniform((0.0, 0.0), (2.0 * height, float(height)), (12, 2))
        ours = _run(MipPyramid.from_image(image), MODES[name][0], points)
        reference = np.array([_separable_reference(image, u, v, name, _wrapped_any) for u, v in points])
        np.testing.assert_allclose(ours, reference, atol=ROUNDOFF, rtol=0)


# --- the filters' own properties ----------------------------------------------------------------


@pytest.mark.parametrize("name", MODES)
def test_constants_are_reproduced(name):
    """The weights sum to 1 (Lanczos-3's after its normalisation), seam and poles included."""
    value = np.float32(0.3)
    pyramid = MipPyramid.from_image(np.full((8, 16, 3), value, dtype=np.float32))
    points = np.random.default_rng(40).uniform((0.0, 0.0), (16.0, 8.0), (200, 2))
    ours = _run(pyramid, MODES[name][0], points)
    np.testing.assert_allclose(ours, float(value), rtol=8 * FEW_ULPS, atol=0)


@pytest.mark.parametrize("name", MODES)
def test_linear_ramps_are_reproduced(name):
    """A ramp across an image's columns (clamp addressing, away from its edges; rows constant):
    Catmull–Rom reproduces it exactly, Lanczos-3 exactly on texel centres and midpoints and within its
    first moment elsewhere (LANCZOS_RAMP_TEXELS)."""
    width = 24
    # Texel i holds (i + ½)/32, exact in float32 (a power-of-two divisor): the ramp's value is u/32.
    ramp = np.tile((np.arange(width, dtype=np.float32) + 0.5)[None, :, None], (6, 1, 3)) / np.float32(32)
    pyramid = MipPyramid.from_images([ramp])
    u = np.linspace(4.0, width - 4.0, 97)
    points = np.stack([u, np.full_like(u, 3.2)], axis=1)
    ours = _run(pyramid, MODES[name][1], points)[:, 0] * 32  # in texels
    if name == "bicubic":
        np.testing.assert_allclose(ours, u, atol=ROUNDOFF, rtol=0)
    else:
        np.testing.assert_allclose(ours, u, atol=LANCZOS_RAMP_TEXELS, rtol=0)
        exact = np.isclose((u * 2) % 1.0, 0.0)  # centres (x.5) and midpoints (whole x)
        assert exact.sum() >= 9
        np.testing.assert_allclose(ours[exact], u[exact], atol=ROUNDOFF, rtol=0)
        assert np.abs(ours - u).max() > LANCZOS_RAMP_SEEN  # the moment is real: this is not the bicubic test again


def test_minified_footprints_are_the_anisotropic_filter_bit_for_bit():
    """Footprints longer than a texel (on the sphere) are filtered exactly as anisotropic filters them;
    those up to a texel by the magnification kernel alone, where anisotropic makes one bilinear lookup."""
    rng = np.random.default_rng(50)
    pyramid = MipPyramid.from_image(rng.integers(0, 256, (64, 128, 3)).astype(np.uint8), "srgb8")
    n = 400
    centres = rng.uniform((0.0, 0.0), (128.0, 64.0), (n, 2))
    # Footprint axes from 0.05 to 20 texels, any direction, at latitudes from the equator to a pole.
    lengths = np.exp(rng.uniform(np.log(0.05), np.log(20.0), (n, 2)))
    angles = rng.uniform(0.0, 2 * np.pi, (n, 2))
    cos_latitude = np.sin(np.pi * centres[:, 1] / 64.0).clip(1e-9, None)
    footprints = np.column_stack(
        [
            centres,
            lengths[:, 0] * np.cos(angles[:, 0]),
            lengths[:, 0] * np.sin(angles[:, 0]),
            lengths[:, 1] * np.cos(angles[:, 1]),
            lengths[:, 1] * np.sin(angles[:, 1]),
            cos_latitude,
        ]
    )
    sphere = np.hypot(footprints[:, [2, 4]] * cos_latitude[:, None], footprints[:, [3, 5]])
    minified = sphere.max(axis=1) > 1.0
    assert 50 < minified.sum() < n - 50
    anisotropic = _run_footprints(pyramid, 0, footprints)
    for mode, kernel_mode in ((1, 4), (2, 5)):
        ours = _run_footprints(pyramid, mode, footprints)
        assert np.array_equal(ours[minified], anisotropic[minified])
        # Magnified: the kernel (as sample_bicubic / sample_lanczos), where anisotropic is bilinear.
        assert np.array_equal(ours[~minified], _run_footprints(pyramid, kernel_mode, footprints)[~minified])
        assert np.array_equal(anisotropic[~minified], _run_footprints(pyramid, 3, footprints)[~minified])
        assert np.all(np.abs(ours[~minified] - anisotropic[~minified]).max(axis=1) > 0)


@pytest.mark.parametrize("name", MODES)
def test_undershoot_below_zero_is_clamped_and_overshoot_kept(name):
    """One bright texel on black: beside it the negative lobes would take the value below 0, which is
    clamped; a dark texel on white: the overshoot above white is the kernel's and stays."""
    bright = np.zeros((8, 16, 3), dtype=np.float32)
    bright[4, 8] = 1.0
    dark = np.ones((8, 16, 3), dtype=np.float32)
    dark[4, 8] = 0.0
    points = _upscale_points(8, 16, 4)
    mode = MODES[name][0]
    kernel, reach = KERNELS[name]
    # Unclamped, the filter of the bright texel is the kernel itself, negative on its second lobe.
    raw = kernel(points[:, 0] - 8.5) * kernel(points[:, 1] - 4.5)
    assert raw.min() < -LOBE_DEPTH
    seen = _run(MipPyramid.from_image(bright), mode, points)
    assert seen.min() == 0.0 and np.all(seen[raw < 0] == 0.0)
    np.testing.assert_allclose(seen[raw >= 0, 0], raw[raw >= 0], atol=NORMALISED_KERNEL_ATOL, rtol=0)
    assert _run(MipPyramid.from_image(dark), mode, points).max() > 1.0 + LOBE_DEPTH

"""The render loop's magnification filters (``sampling="bicubic"`` and ``"lanczos"``).

* End to end against Pillow: an equirect view at rest twice the panorama's size asks for the texel
  coordinates (x + ½)/2 of a 2× upscale, every footprint half a texel; its linear output is Pillow's
  ``BICUBIC`` / ``LANCZOS`` resize (mode F) of the panorama padded as it wraps, round the seam and over
  the poles (see tests/sampling/test_magnification.py for the references).
* Where the view minifies, the filters are ``anisotropic`` bit for bit; where it magnifies they differ.
* Looking back at β = 0.99 (the view ~14× magnified), a smooth panorama is reconstructed closer to
  the function itself than bilinear interpolation reconstructs it.
"""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image
from tolerances import FLOAT32_ROUNDOFF

import terrell

#: Pillow's float32 intermediate and the render's float32 output (values in [0, 1]).
PILLOW_TOLERANCE = FLOAT32_ROUNDOFF
#: The magnification filter changes the view from the plain bilinear one by more than this (the
#: comparison with Pillow is about the filter).
FILTER_CHANGE = 0.05
#: Padding for Pillow: more than Lanczos-3's reach of 3 texels.
PAD = 4

RESAMPLE = {"bicubic": Image.BICUBIC, "lanczos": Image.LANCZOS}


def _wrapped(image: np.ndarray, i: int, j: int) -> np.ndarray:
    """A panorama's texel (i, j), past a pole mirrored and half a turn round, round the seam."""
    height, width = image.shape[:2]
    while not 0 <= j < height:
        j, i = (-1 - j, i + width // 2) if j < 0 else (2 * height - 1 - j, i + width // 2)
    return image[j, i % width]


def _pillow_upscale_wrapped(image: np.ndarray, scale: int, resample) -> np.ndarray:
    height, width = image.shape[:2]
    padded = np.array(
        [[_wrapped(image, i, j) for i in range(-PAD, width + PAD)] for j in range(-PAD, height + PAD)], dtype=np.float32
    )
    out = []
    for c in range(3):
        plane = Image.fromarray(np.ascontiguousarray(padded[:, :, c]), mode="F")
        resized = np.asarray(
            plane.resize((padded.shape[1] * scale, padded.shape[0] * scale), resample), dtype=np.float64
        )
        out.append(resized[PAD * scale : -PAD * scale, PAD * scale : -PAD * scale])
    return np.maximum(np.stack(out, axis=-1), 0.0)  # clamped at 0, as the samplers clamp undershoot


@pytest.mark.parametrize("sampling", ["bicubic", "lanczos"])
def test_an_equirect_view_at_rest_is_pillows_upscale(sampling):
    rng = np.random.default_rng(60)
    image = rng.random((16, 32, 3)).astype(np.float32)
    seen = terrell.render(
        terrell.Panorama(image), beta=0.0, projection="equirect", size=(64, 32), sampling=sampling, encoding="linear"
    )
    np.testing.assert_allclose(
        seen, _pillow_upscale_wrapped(image, 2, RESAMPLE[sampling]), atol=PILLOW_TOLERANCE, rtol=0
    )
    # And the anisotropic view there is bilinear: the magnification filter is what changed it.
    plain = terrell.render(terrell.Panorama(image), beta=0.0, projection="equirect", size=(64, 32), encoding="linear")
    assert np.abs(seen - plain).max() > FILTER_CHANGE


@pytest.mark.parametrize("sampling", ["bicubic", "lanczos"])
def test_minified_views_are_anisotropic_bit_for_bit(sampling):
    """The summit (4096×2048) at 160×90 looking ahead at β = 0.9 (every footprint several texels), in
    8-bit and in linear output, in a perspective (vectorised row pass) and a fisheye view."""
    summit = terrell.load_panorama(terrell.bundled_panorama_path())
    for view in (
        dict(beta=0.9, size=(160, 90)),
        dict(beta=0.9, size=(96, 96), projection="fisheye", fov_deg=180.0, encoding="linear"),
    ):
        anisotropic = terrell.render(summit, **view)
        assert np.array_equal(terrell.render(summit, sampling=sampling, **view), anisotropic)


def _smooth(d: np.ndarray) -> np.ndarray:
    """A smooth function of the direction (smooth in 3-D, so on the sphere and at its poles too)."""
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    return np.stack(
        [0.5 + 0.3 * np.sin(4 * x + 3 * y), 0.5 + 0.3 * np.cos(5 * z - 2 * x), 0.5 + 0.2 * np.sin(3 * y * z + 2 * z)],
        axis=-1,
    )


def _smooth_panorama(height: int) -> terrell.Panorama:
    v, u = np.mgrid[0:height, 0 : 2 * height] + 0.5
    longitude = np.pi * u / height - np.pi
    latitude = np.pi / 2 - np.pi * v / height
    d = np.stack(
        [np.cos(latitude) * np.sin(longitude), np.sin(latitude), np.cos(latitude) * np.cos(longitude)], axis=-1
    )
    return terrell.Panorama(_smooth(d).astype(np.float32))


#: RMS errors (linear) against the fine view, measured: the function sampled on 2H × H texels.
#: H = 32 (its shortest wavelength ~14 texels): bilinear 1.8e-3, bicubic 1.4e-4, Lanczos-3 1.0e-3;
#: H = 8 (~3.5 texels, near the texels' Nyquist limit): 3.6e-2, 1.2e-2, 7.9e-3. Lanczos-3 keeps detail
#: near the texel scale best, but its normalised weights shift a linear ramp by up to 0.02 texels
#: (tests/sampling/test_magnification.py), which on slowly varying content (H = 64: 4.4e-4, 1.7e-5,
#: 6.0e-4) is more than bilinear's error; Catmull–Rom reproduces ramps and quadratics.
SMOOTH_CASES = {32: {"bicubic": 0.2, "lanczos": 0.7}, 8: {"bicubic": 0.5, "lanczos": 0.3}}


@pytest.mark.parametrize("height", SMOOTH_CASES)
def test_looking_back_the_filters_reconstruct_a_smooth_panorama_better_than_bilinear(height):
    """The rear view at β = 0.99 of a smooth function sampled on 2H × H texels (each tens of output
    pixels wide there), against the same view of it sampled on 2048 × 1024 (within 6e-6 of the view
    of 1024 × 512: the function itself). Bilinear errs by the texels' curvature; the kernels less, each
    by at most its bound's share of bilinear's error (SMOOTH_CASES)."""
    view = dict(beta=0.99, look_deg=(180.0, 0.0, 0.0), heading_deg=(0.0, 0.0), size=(96, 54), encoding="linear")
    truth = terrell.render(_smooth_panorama(1024), sampling="bilinear", **view).astype(np.float64)
    coarse = _smooth_panorama(height)
    errors = {
        s: float(np.sqrt(np.mean((terrell.render(coarse, sampling=s, **view) - truth) ** 2)))
        for s in ("anisotropic", "bilinear", "bicubic", "lanczos")
    }
    # Every pixel magnified: anisotropic is bilinear here.
    assert errors["anisotropic"] == errors["bilinear"]
    for sampling, share in SMOOTH_CASES[height].items():
        assert errors[sampling] < share * errors["bilinear"], errors

"""β = 0 renders against real peers (docs/design.md §6 oracle 7), and the aberration map against an
independent numpy + OpenCV implementation of the same inverse map.

py360convert's ``e2p`` places its first and last pixel *centres* on the field-of-view edges
(``linspace(-tan, tan, n)``), this package puts the pixel *edges* there (docs/design.md §2), so e2p is
given the field of view spanning pixel centres: tan(fov'/2) = tan(fov/2)·(n−1)/n. e2p samples with
OpenCV's fixed-point maps (1/32 pixel), which bounds how closely two bilinear samplers can agree.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import py360convert
import pytest

import terrell
from terrell.colour.transfer import srgb_encode
from terrell.projections.equirect import direction_to_equirect, equirect_to_direction

#: Mean |difference| in 8-bit codes between our bilinear and e2p's bilinear sampling: OpenCV's
#: fixed-point remap quantises coordinates to 1/32 pixel and both round to 8 bit, so a mean of a
#: few hundredths of a code plus rounding; 0.5 leaves room for high-contrast edges.
E2P_BILINEAR_MEAN_CODES = 0.5
#: 99th percentile of that difference: one code of rounding.
E2P_BILINEAR_P99_CODES = 1.0
#: With footprint filtering on, near the horizon the summit panorama is minified by at most ~1.5×
#: at 1024 px for 90°, so the mip filter blurs a little where e2p aliases: mean within 1 code.
E2P_FILTERED_MEAN_CODES = 1.0
#: Our linear equirect render vs numpy map + OpenCV remap, both float32 images: OpenCV gets float32
#: coordinates (~1e-4 px rounding at x ≈ 1000) and both accumulate in float32, so differences are
#: ~1e-6 of radiance in [0, 1]. For scale: a 0.5° error of the heading already gives ~2e-2.
REMAP_MEAN_ABS = 1e-5
REMAP_P99_ABS = 5e-5


def _e2p_fov(fov_deg: float, width: int, height: int) -> tuple[float, float]:
    """e2p's (h_fov, v_fov) in degrees for our pixel-edge convention and square pixels."""
    t = math.tan(math.radians(fov_deg) / 2)
    horizontal = 2 * math.atan(t * (width - 1) / width)
    vertical = 2 * math.atan(t * height / width * (height - 1) / height)
    return math.degrees(horizontal), math.degrees(vertical)


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (60.0, 20.0), (-120.0, -30.0), (170.0, 45.0)])
def test_beta_zero_perspective_equals_py360convert_e2p(summit, yaw, pitch):
    width, height = 640, 480
    ours = terrell.render(
        summit, beta=0.0, size=(width, height), fov_deg=90.0, look_deg=(yaw, pitch, 0.0), sampling="bilinear"
    )
    reference_linear = py360convert.e2p(summit.image, _e2p_fov(90.0, width, height), yaw, pitch, (height, width))
    reference = np.round(srgb_encode(reference_linear) * 255).astype(np.int16)
    difference = np.abs(ours.astype(np.int16) - reference)
    assert difference.mean() <= E2P_BILINEAR_MEAN_CODES
    assert np.percentile(difference, 99) <= E2P_BILINEAR_P99_CODES


def test_beta_zero_filtered_render_stays_close_to_e2p_at_the_horizon(summit):
    width, height = 1024, 576
    ours = terrell.render(summit, beta=0.0, size=(width, height), fov_deg=90.0)
    reference_linear = py360convert.e2p(summit.image, _e2p_fov(90.0, width, height), 0.0, 0.0, (height, width))
    reference = np.round(srgb_encode(reference_linear) * 255).astype(np.int16)
    assert np.abs(ours.astype(np.int16) - reference).mean() <= E2P_FILTERED_MEAN_CODES


@pytest.mark.parametrize("beta, heading", [(0.5, (0.0, 0.0)), (0.9, (30.0, 10.0)), (0.99, (-150.0, -20.0))])
def test_equirect_render_equals_numpy_map_and_opencv_remap(summit_1k, beta, heading):
    """The compiled loop's whole map (equirect camera ray → aberration → panorama coordinates)
    equals the numpy physics core's map sampled by OpenCV's bilinear remap with wrapping."""
    width, height = 512, 256
    ours = terrell.render(
        summit_1k,
        beta=beta,
        heading_deg=heading,
        projection="equirect",
        size=(width, height),
        sampling="bilinear",
        encoding="linear",
    )
    u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    observed = equirect_to_direction(u, v, width, height)
    velocity = terrell.observer_velocity(beta, heading_deg=heading)
    rest = terrell.rest_direction(observed, velocity)
    x, y = direction_to_equirect(rest, summit_1k.width, summit_1k.height)
    # Pad one row over each pole (half a turn round) so OpenCV's sampling matches the pole rule.
    image = summit_1k.image
    padded = np.vstack(
        [np.roll(image[:1], image.shape[1] // 2, axis=1), image, np.roll(image[-1:], image.shape[1] // 2, axis=1)]
    )
    reference = cv2.remap(
        padded, (x - 0.5).astype(np.float32), (y + 0.5).astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP
    )
    difference = np.abs(ours - reference)
    assert difference.mean() <= REMAP_MEAN_ABS
    assert np.percentile(difference, 99) <= REMAP_P99_ABS

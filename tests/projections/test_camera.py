"""Camera orientation, projections and the heading/look split (docs/design.md §1–2)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ROUNDOFF

import terrell
from terrell.projections import camera_rays, forward_vector, orientation_matrix

#: The edge pixel's angle from the axis against the equidistant value 90°(1 − ½/200), in degrees: exact
#: for the equidistant model, 0.06° less for the equisolid one; 0.3° is two thirds of a pixel (0.45°).
FISHEYE_EDGE_DEG_ATOL = 0.3
#: D recovered as (D⁻⁴)^(−¼) from one pixel of a float32 render: float32 rounding of D and of the loop's
#: arithmetic (~1e-7 each), with a margin.
CENTRE_DOPPLER_RTOL = 1e-5
#: A 1° view's mean against the mean of the 8 × 8 panorama texels it covers: the filter's footprint
#: reaches the texels around them.
PATCH_MEAN_RTOL = 0.05


def test_forward_ray_formula():
    for yaw, pitch in [(0.3, 0.2), (-2.0, -1.1), (3.0, 1.5)]:
        expected = (math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw))
        np.testing.assert_allclose(orientation_matrix(yaw, pitch, 0.7)[:, 2], expected, atol=ROUNDOFF)
        np.testing.assert_allclose(forward_vector(yaw, pitch), expected, atol=ROUNDOFF)


def test_yaw_turns_right_and_pitch_looks_up():
    np.testing.assert_allclose(forward_vector(math.pi / 2, 0.0), [1, 0, 0], atol=ROUNDOFF)
    np.testing.assert_allclose(forward_vector(0.0, math.pi / 2), [0, 1, 0], atol=ROUNDOFF)


def test_positive_roll_tilts_the_camera_up_vector_to_its_right():
    rotation = orientation_matrix(0.0, 0.0, math.pi / 2)
    np.testing.assert_allclose(rotation[:, 1], [1, 0, 0], atol=ROUNDOFF)  # camera up → world +x
    np.testing.assert_allclose(rotation[:, 2], [0, 0, 1], atol=ROUNDOFF)  # forward unchanged


def test_orientation_is_a_rotation():
    r = orientation_matrix(0.4, -0.3, 1.2)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=ROUNDOFF)
    assert np.linalg.det(r) == pytest.approx(1.0)


def test_perspective_rays_span_the_horizontal_fov_at_the_pixel_edges():
    width, height, fov = 200, 100, math.radians(90)
    rays, valid = camera_rays("perspective", width, height, fov)
    assert valid.all()
    # Centre of the left-most pixel is half a pixel inside the edge at tan = −1.
    f = (width / 2) / math.tan(fov / 2)
    assert math.atan2(rays[50, 0, 0], rays[50, 0, 2]) == pytest.approx(math.atan((0.5 - width / 2) / f))
    # Image rows run downwards: row 0 looks up.
    assert rays[0, 100, 1] > 0 > rays[-1, 100, 1]


@pytest.mark.parametrize("model", ["equidistant", "equisolid"])
def test_fisheye_maps_the_half_width_to_half_the_fov(model):
    width, height, fov = 400, 400, math.radians(180)
    rays, valid = camera_rays("fisheye", width, height, fov, model)
    # The pixel centres next to the right edge of the middle row look ~90° off axis.
    angle = math.degrees(math.acos(rays[200, -1, 2]))
    assert angle == pytest.approx(90.0 * (1 - 0.5 / 200), abs=FISHEYE_EDGE_DEG_ATOL)
    assert valid[200, -1]
    np.testing.assert_allclose(np.linalg.norm(rays, axis=-1), 1.0, atol=ROUNDOFF)


def test_fisheye_beyond_180_degrees_sees_nothing():
    rays, valid = camera_rays("fisheye", 300, 300, math.radians(360))
    assert valid[150, 150] and valid[150, 1]
    assert not valid[0, 0]  # corner radius ≈ 1.41 × half width → α ≈ 255° > 180°


def _centre_doppler(look, heading, beta):
    grey = np.ones((16, 32, 3), dtype=np.float32)
    image = terrell.render(
        grey, beta=beta, heading_deg=heading, look_deg=look, size=(3, 3), effects="searchlight", encoding="linear"
    )
    return float(image[1, 1, 0]) ** -0.25


def test_heading_defaults_to_the_look_direction():
    beta = 0.6
    ahead = math.sqrt((1 - beta) / (1 + beta))
    assert _centre_doppler((120.0, 30.0, 0.0), None, beta) == pytest.approx(ahead, rel=CENTRE_DOPPLER_RTOL)


def test_looking_back_while_moving_forward_sees_redshift():
    beta = 0.6
    behind = math.sqrt((1 + beta) / (1 - beta))
    assert _centre_doppler((180.0, 0.0, 0.0), (0.0, 0.0), beta) == pytest.approx(behind, rel=CENTRE_DOPPLER_RTOL)


def test_looking_sideways_sees_the_transverse_doppler_factor():
    beta = 0.8
    transverse = 1 / math.sqrt(1 - beta**2)
    assert _centre_doppler((90.0, 0.0, 25.0), (0.0, 0.0), beta) == pytest.approx(transverse, rel=CENTRE_DOPPLER_RTOL)


def test_yaw_ninety_at_rest_shows_the_panorama_three_quarters_across(summit):
    """Yaw +90° looks at +x: longitude +90°, i.e. x = 3W/4 in the panorama (docs/design.md §2)."""
    view = terrell.render(summit, beta=0.0, look_deg=(90.0, 0.0, 0.0), size=(8, 8), fov_deg=1.0, encoding="linear")
    column = summit.image[1020:1028, 3068:3076].mean(axis=(0, 1))
    np.testing.assert_allclose(view.mean(axis=(0, 1)), column, rtol=PATCH_MEAN_RTOL)


#: Central difference of the numpy rays at ±1e-4 px: truncation ~1e-8·|∂³r| and rounding ~1e-12,
#: against the kernel's closed forms (perspective, equirect) or its own 1e-3 px difference (fisheye,
#: truncation ~1e-6 relative).
RAY_DIFFERENCE_STEP = 1e-4
RAY_DERIVATIVE_ATOL = {"perspective": 1e-9, "equirect": 1e-9, "fisheye": 1e-6}


@pytest.mark.parametrize("projection", ["perspective", "equirect", "fisheye"])
def test_camera_ray_derivatives_match_numerical_derivatives(projection):
    """The footprint that drives the mip filter starts from ∂r/∂x and ∂r/∂y of the camera ray."""
    from terrell.projections.camera import camera_intrinsics, camera_ray_differential_scalar, projection_code

    width, height = 64, 48 if projection != "equirect" else 32
    fov = math.radians(100.0 if projection == "perspective" else 200.0)
    code = projection_code(projection)
    f = camera_intrinsics(projection, width, height, fov)
    rng = np.random.default_rng(5)
    h = RAY_DIFFERENCE_STEP
    for x, y in rng.uniform([2, 2], [width - 2, height - 2], size=(50, 2)):
        *ray, ok, ax, ay, az, bx, by, bz = camera_ray_differential_scalar(code, x, y, width, height, f)
        if not ok:
            continue

        def ray_at(px, py):
            out = camera_ray_differential_scalar(code, px, py, width, height, f)
            return np.array(out[:3])

        np.testing.assert_allclose(
            (ray_at(x + h, y) - ray_at(x - h, y)) / (2 * h), (ax, ay, az), atol=RAY_DERIVATIVE_ATOL[projection]
        )
        np.testing.assert_allclose(
            (ray_at(x, y + h) - ray_at(x, y - h)) / (2 * h), (bx, by, bz), atol=RAY_DERIVATIVE_ATOL[projection]
        )
    # And the ray itself is the one the numpy reference gives for a pixel centre.
    rays, valid = camera_rays(projection, width, height, fov)
    for j, i in [(0, 0), (height // 2, width // 3), (height - 1, width - 1)]:
        *ray, ok = camera_ray_differential_scalar(code, i + 0.5, j + 0.5, width, height, f)[:4]
        assert ok == valid[j, i]
        np.testing.assert_allclose(ray, rays[j, i], atol=ROUNDOFF)

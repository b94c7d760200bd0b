"""Off-axis perspective frusta: the rays, their derivatives and the intrinsics (docs/design.md §2,
"Perspective"; terrell.projections.camera).

The reference is the mapping as design §2 states it, written out here in numpy: for a W × H image and
a frustum (l, r, u, d), the image point (x, y) (x right, y down, pixel centres at i + ½, j + ½) sees
q = (tan l + (x/W)(tan r − tan l), tan u − (y/H)(tan u − tan d), 1), normalised. The derivatives are
central differences of that reference.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF

from terrell.projections import camera_intrinsics, camera_rays
from terrell.projections.camera import (
    PERSPECTIVE_CODE,
    camera_ray_differential_scalar,
    camera_ray_scalar,
    focal_length,
    perspective_ray_differential_scalar,
)

#: A Quest-like eye (OpenXR XrFovf, degrees: left, right, up, down) on a 128×120 image: asymmetric,
#: and its pixels are not square (f_x/f_y ≈ 1.18).
QUEST_FRUSTUM_DEG = (-52.0, 43.0, 48.0, -53.0)
QUEST_SIZE = (128, 120)

#: Frusta (degrees) and image sizes the rays are checked on: the Quest eye; one wholly right of and
#: above the axis; a near-horizon one (edges at ±89°, tangents up to 57); a narrow symmetric one.
FRUSTA = [
    (QUEST_FRUSTUM_DEG, QUEST_SIZE),
    ((10.0, 35.0, 30.0, 5.0), (40, 50)),
    ((-89.0, 20.0, 89.0, -15.0), (64, 48)),
    ((-2.0, 2.0, 1.0, -1.0), (33, 17)),
]

#: The rays against the reference, per unit of 1 + the frustum's largest |tan|: the two compute q in
#: different orders (principal point and focal lengths, or the tangents directly), each rounding a
#: handful of times at the scale of the tangents, so the unit rays differ by a few ulps times the
#: largest tangent (measured: 1.5 ulps at the Quest eye, 33 at the near-horizon frustum, tan 57).
RAY_ATOL_PER_TANGENT = FEW_ULPS

#: Central difference of the reference at ±1e-4 px: truncation ~1e-8·|∂³r| and rounding ~1e-12
#: (as tests/projections/test_camera.py does for the symmetric views).
DIFFERENCE_STEP = 1e-4
DERIVATIVE_ATOL = 1e-9
#: The Quest eye's f_x/f_y quoted as 1.175: a unit in its last decimal.
QUOTED_ASPECT_ATOL = 1e-3


def _reference_rays(frustum_deg, width, height, x, y) -> np.ndarray:
    """Unit camera-space rays of image points (x, y), from the tangents of the frustum's edges."""
    tan_left, tan_right, tan_up, tan_down = np.tan(np.radians(frustum_deg))
    q = np.stack(
        [tan_left + (x / width) * (tan_right - tan_left), tan_up - (y / height) * (tan_up - tan_down), np.ones_like(x)],
        axis=-1,
    )
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _intrinsics(frustum_deg, width, height):
    return camera_intrinsics("perspective", width, height, 1.0, frustum=tuple(math.radians(a) for a in frustum_deg))


@pytest.mark.parametrize("frustum_deg, size", FRUSTA)
def test_frustum_rays_are_the_tangent_plane_mapping(frustum_deg, size):
    width, height = size
    rays, valid = camera_rays("perspective", width, height, 1.0, frustum=tuple(math.radians(a) for a in frustum_deg))
    x, y = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    expected = _reference_rays(frustum_deg, width, height, x, y)
    assert valid.all()
    largest_tangent = float(np.max(np.abs(np.tan(np.radians(frustum_deg)))))
    np.testing.assert_allclose(rays, expected, rtol=0, atol=RAY_ATOL_PER_TANGENT * (1.0 + largest_tangent))


@pytest.mark.parametrize("frustum_deg, size", FRUSTA)
def test_the_image_edges_look_along_the_frustum_angles(frustum_deg, size):
    # The left edge (x = 0) is the plane at angle l from the forward axis, whatever the row, and so on.
    width, height = size
    camera = _intrinsics(frustum_deg, width, height)
    left, right, up, down = (math.radians(a) for a in frustum_deg)
    for t in (0.0, 0.3, 1.0):
        rx, ry, rz, ok = camera_ray_scalar(PERSPECTIVE_CODE, 0.0, t * height, width, height, camera)
        assert ok and math.atan2(rx, rz) == pytest.approx(left, abs=ROUNDOFF)
        rx, ry, rz, _ = camera_ray_scalar(PERSPECTIVE_CODE, float(width), t * height, width, height, camera)
        assert math.atan2(rx, rz) == pytest.approx(right, abs=ROUNDOFF)
        rx, ry, rz, _ = camera_ray_scalar(PERSPECTIVE_CODE, t * width, 0.0, width, height, camera)
        assert math.atan2(ry, rz) == pytest.approx(up, abs=ROUNDOFF)  # image rows run downwards: row 0 is the top
        rx, ry, rz, _ = camera_ray_scalar(PERSPECTIVE_CODE, t * width, float(height), width, height, camera)
        assert math.atan2(ry, rz) == pytest.approx(down, abs=ROUNDOFF)


@pytest.mark.parametrize("frustum_deg, size", FRUSTA)
def test_frustum_ray_derivatives_are_those_of_the_mapping(frustum_deg, size):
    """The footprint that drives the anisotropic filter starts from ∂r/∂x and ∂r/∂y: with pixels that
    are not square, ∂r/∂y carries f_x/f_y."""
    width, height = size
    camera = _intrinsics(frustum_deg, width, height)
    focal_x, focal_y, centre_x, centre_y = camera
    rng = np.random.default_rng(17)
    h = DIFFERENCE_STEP
    for x, y in rng.uniform([0.0, 0.0], [width, height], size=(40, 2)):
        general = camera_ray_differential_scalar(PERSPECTIVE_CODE, x, y, width, height, camera)
        # The form the render loop inlines, with the aspect f_x/f_y divided once: the same values.
        inlined = perspective_ray_differential_scalar(x, y, focal_x, focal_x / focal_y, centre_x, centre_y)
        assert general == inlined
        *ray, ok, ax, ay, az, bx, by, bz = general
        assert ok

        def at(px, py):
            return _reference_rays(frustum_deg, width, height, np.array(px), np.array(py))

        np.testing.assert_allclose(ray, at(x, y), atol=ROUNDOFF)
        np.testing.assert_allclose((at(x + h, y) - at(x - h, y)) / (2 * h), (ax, ay, az), atol=DERIVATIVE_ATOL)
        np.testing.assert_allclose((at(x, y + h) - at(x, y - h)) / (2 * h), (bx, by, bz), atol=DERIVATIVE_ATOL)


def test_the_quest_eye_has_pixels_that_are_not_square():
    # What the tests above rely on to cover f_x ≠ f_y: the Quest eye's pixels are 18 % taller than wide.
    focal_x, focal_y, centre_x, centre_y = _intrinsics(QUEST_FRUSTUM_DEG, *QUEST_SIZE)
    assert focal_x / focal_y == pytest.approx(1.175, abs=QUOTED_ASPECT_ATOL)
    # The principal point is off the centre: the forward axis is where tan = 0 on each axis.
    tan_left, _, tan_up, _ = np.tan(np.radians(QUEST_FRUSTUM_DEG))
    assert centre_x == pytest.approx(-tan_left * focal_x, rel=ROUNDOFF) and centre_x > QUEST_SIZE[0] / 2
    assert centre_y == pytest.approx(tan_up * focal_y, rel=ROUNDOFF) and centre_y < QUEST_SIZE[1] / 2


def test_the_ordinary_view_is_the_symmetric_form_exactly():
    # Without a frustum the intrinsics are (f, f, W/2, H/2) exactly: f_x/f_y is 1.0 and the loop's
    # arithmetic is the symmetric form's, operation for operation (renders bit-identical).
    width, height, fov = 97, 41, math.radians(75.0)
    focal = focal_length("perspective", width, fov)
    assert camera_intrinsics("perspective", width, height, fov) == (focal, focal, width / 2, height / 2)
    # A symmetric frustum with tan r / tan u = W / H is that view, to rounding.
    tan_half = math.tan(fov / 2)
    right = math.degrees(math.atan(tan_half))
    up = math.degrees(math.atan(tan_half * height / width))
    np.testing.assert_allclose(
        _intrinsics((-right, right, up, -up), width, height), (focal, focal, width / 2, height / 2), rtol=ROUNDOFF
    )


@pytest.mark.parametrize("projection", ["equirect", "fisheye"])
def test_a_frustum_is_for_perspective_only(projection):
    with pytest.raises(ValueError, match="frustum_deg is for projection='perspective' only"):
        camera_rays(projection, 8, 8, math.radians(90.0), frustum=(-0.5, 0.5, 0.5, -0.5))

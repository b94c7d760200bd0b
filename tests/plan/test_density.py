"""The source resolution a view needs (terrell.plan.density) against closed forms and the physics.

Oracles: the Doppler factor D = γ(1 − β cos θ′) (docs/design.md §3) and terrell.physics.boost's own
aberration and D; the renderer's compiled pixel → ray maps (terrell.projections.camera.camera_rays);
each projection's pixel density written out here (pinhole f/cos²θ, fisheye fα/sin α and f/cos(α/2),
equirect W/2π); and, for the premise itself (the map is conformal with scale D), finite differences
of the aberration.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import ROUNDOFF

from terrell.physics.boost import Velocity, doppler_factor, observed_direction, rest_direction
from terrell.plan.density import (
    DEFAULT_SAMPLES,
    equirect_density,
    output_density,
    pixel_rays,
    plan_views,
    required_along,
    required_density,
    sample_view,
    sphere_map,
    view_geometry,
    view_points,
)
from terrell.projections.camera import camera_rays, forward_vector

#: A grid of 256 samples along the longer side finds the view's maximum requirement to within this
#: share of the maximum over every pixel (the requirement is smooth; the grid holds the corners,
#: where a perspective view's maximum lies).
GRID_MAXIMUM = 1e-2
#: Central differences of the aberration with a step of 1e-6 rad: error ~ h² ≈ 1e-12 of the
#: (unit-scale) magnification, plus rounding ε/h ≈ 2e-10.
FINITE_DIFFERENCE = 1e-8
#: The conformality check's tolerance: a thousand times that estimate, a wide margin (it has not been
#: measured).
CONFORMAL_RTOL = FINITE_DIFFERENCE * 1e3
#: A pixel centre to its ray and back, in pixels: float64 rounding at coordinates up to ~2e3
#: (ε·2e3 ≈ 4e-13) through the projection's trigonometry, with a margin.
PIXEL_ROUND_TRIP_ATOL = 1e-9
#: 1/σ_min of the pixel → ray Jacobian against central differences of the rays with a step of 1e-4 px:
#: truncation ~h² ≈ 1e-8 and rounding ε/h ≈ 2e-12, relative.
PIXEL_DIFFERENCE_RTOL = 1e-6
#: The requirement through the view's rotation, the aberration and the projection against the closed
#: form γ(1 − β cos θ′)·f/cos²θ at β ≤ 0.99: float64 rounding of both routes (the aberration's ~γ²ε),
#: with a wide margin.
REQUIREMENT_RTOL = 1e-10
#: A sphere map of 0.5° cells, against the maximum over a view's pixels: the cells miss the view's
#: very corners by up to half a cell, where the requirement changes by a few per cent per degree.
MAP_CELL = 0.1

BACK = (math.pi, 0.0, 0.0)


def _motion(beta: float, yaw_deg: float = 0.0, pitch_deg: float = 0.0) -> Velocity:
    return Velocity.from_rapidity(math.atanh(beta), forward_vector(math.radians(yaw_deg), math.radians(pitch_deg)))


def _fibonacci(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - 2.0 * i / n)
    azimuth = math.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.cos(azimuth) * np.sin(polar), np.cos(polar), np.sin(azimuth) * np.sin(polar)], axis=-1)


# --- the projections' maps and densities -------------------------------------------------------------


@pytest.mark.parametrize(
    "projection, model, size, fov_deg, frustum_deg",
    [
        ("perspective", "equidistant", (40, 24), 90.0, None),
        ("perspective", "equidistant", (40, 24), 90.0, (-50.0, 30.0, 40.0, -20.0)),
        ("equirect", "equidistant", (40, 20), 90.0, None),
        ("fisheye", "equidistant", (30, 30), 200.0, None),
        ("fisheye", "equisolid", (30, 24), 360.0, None),
    ],
)
def test_pixel_rays_are_the_renderers(projection, model, size, fov_deg, frustum_deg):
    frustum = None if frustum_deg is None else tuple(math.radians(a) for a in frustum_deg)
    geometry = view_geometry(_motion(0.5), (0.0, 0.0, 0.0), projection=projection, size=size, fov=math.radians(fov_deg),
                             fisheye_model=model, frustum=frustum)  # fmt: skip
    expected, expected_valid = camera_rays(
        projection, *size, math.radians(fov_deg) if projection != "equirect" else 1.0, model, frustum
    )
    y, x = np.mgrid[0 : size[1], 0 : size[0]] + 0.5
    rays, valid = pixel_rays(geometry, x, y)
    np.testing.assert_array_equal(valid, expected_valid)
    np.testing.assert_allclose(rays[valid], expected[valid], rtol=0, atol=ROUNDOFF)
    # And back: every valid pixel centre's ray lands on that centre, inside the image.
    px, py, inside = view_points(geometry, rays[valid])
    assert inside.all()
    if projection == "equirect":
        px = np.where(np.abs(px - x[valid]) > size[0] / 2, px - size[0], px)
    np.testing.assert_allclose(px, x[valid], atol=PIXEL_ROUND_TRIP_ATOL)
    np.testing.assert_allclose(py, y[valid], atol=PIXEL_ROUND_TRIP_ATOL)


def test_pinhole_density_is_f_over_cos_squared():
    geometry = view_geometry(_motion(0.0), (0.0, 0.0, 0.0), size=(1920, 1080), fov=math.radians(90.0))
    focal = geometry.intrinsics[0]
    y, x = np.mgrid[0:1080:37, 0:1920:41] + 0.5
    rays, _ = pixel_rays(geometry, x, y)
    np.testing.assert_allclose(output_density(geometry, rays), focal / rays[..., 2] ** 2, rtol=ROUNDOFF)


def test_off_axis_density_is_the_jacobians_finer_direction():
    """Non-square pixels: the finer density is 1/σ_min of the pixel → ray Jacobian, here by finite
    differences of the renderer's own rays."""
    frustum = tuple(math.radians(a) for a in (-50.0, 30.0, 40.0, -20.0))
    width, height = 64, 20  # far from square pixels
    geometry = view_geometry(_motion(0.0), (0.0, 0.0, 0.0), size=(width, height), frustum=frustum)
    points = np.array([[3.5, 2.5], [32.0, 10.0], [60.5, 17.5], [10.25, 15.75]])
    step = 1e-4
    for x, y in points:
        centre, _ = pixel_rays(geometry, x, y)
        across = (pixel_rays(geometry, x + step, y)[0] - pixel_rays(geometry, x - step, y)[0]) / (2 * step)
        down = (pixel_rays(geometry, x, y + step)[0] - pixel_rays(geometry, x, y - step)[0]) / (2 * step)
        smallest = np.linalg.svd(np.stack([across, down], axis=-1), compute_uv=False)[-1]
        assert output_density(geometry, centre) == pytest.approx(1.0 / smallest, rel=PIXEL_DIFFERENCE_RTOL)


@pytest.mark.parametrize("model", ["equidistant", "equisolid"])
def test_fisheye_density_is_across_the_radius(model):
    geometry = view_geometry(
        _motion(0.0),
        (0.0, 0.0, 0.0),
        projection="fisheye",
        size=(400, 400),
        fov=math.radians(300.0),
        fisheye_model=model,
    )
    focal = geometry.intrinsics[0]
    alpha = np.linspace(0.0, math.radians(150.0), 31)
    rays = np.stack([np.sin(alpha), np.zeros_like(alpha), np.cos(alpha)], axis=-1)
    sinc = np.where(alpha > 0, np.sin(alpha) / np.where(alpha > 0, alpha, 1.0), 1.0)
    expected = focal / sinc if model == "equidistant" else focal / np.cos(alpha / 2)
    np.testing.assert_allclose(output_density(geometry, rays), expected, rtol=ROUNDOFF)


def test_equirect_output_at_rest_needs_its_own_size():
    """A W × H equirect render of a W × H panorama at rest needs exactly the panorama's density."""
    geometry = view_geometry(_motion(0.0), (0.3, 0.1, 0.2), projection="equirect", size=(4096, 2048))
    plan = plan_views([geometry], source_density=equirect_density(4096))
    assert plan.shortfall == pytest.approx(1.0, rel=ROUNDOFF)
    assert plan.short_fraction == 0.0
    assert equirect_density(4096) * math.pi / 180 == pytest.approx(4096 / 360, rel=ROUNDOFF)


# --- the requirement: D times the output's density -----------------------------------------------------


def test_aberration_is_conformal_with_scale_d():
    """The premise: around any direction the map observer → object frame shrinks every small angle
    by D (dΩ′ = D² dΩ, docs/design.md §3, and no shear), by finite differences of the physics."""
    beta = 0.9 * np.array(forward_vector(0.4, 0.2))
    rng = np.random.default_rng(7)
    for d in _fibonacci(40):
        doppler = float(doppler_factor(d, beta))
        # Two orthonormal tangents at d, each turned by h.
        t1 = np.cross(d, rng.normal(size=3))
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(d, t1)
        h = 1e-6
        lengths = []
        for t in (t1, t2, (t1 + t2) / math.sqrt(2)):
            change = (rest_direction(d + h * t, beta) - rest_direction(d - h * t, beta)) / (2 * h)
            lengths.append(np.linalg.norm(change))
        np.testing.assert_allclose(np.array(lengths) * doppler, 1.0, rtol=CONFORMAL_RTOL)


@pytest.mark.parametrize("beta", [0.0, 0.5, 0.99])
def test_requirement_is_doppler_times_pinhole_density(beta):
    """ρ = γ(1 − β cos θ′) · f/cos²θ at object-frame directions in view (θ′ from the motion in the
    observer frame, θ from the camera's axis), with the aberration and D of terrell.physics."""
    motion = _motion(beta, yaw_deg=20.0, pitch_deg=-10.0)
    look = (math.radians(170.0), math.radians(5.0), math.radians(10.0))
    geometry = view_geometry(motion, look, size=(800, 600), fov=math.radians(100.0))
    focal = geometry.intrinsics[0]
    velocity = beta * np.array(motion.direction)
    # Object-frame directions: the rays of some pixels, taken to the object frame by physics.boost.
    y, x = np.mgrid[0:600:53, 0:800:71] + 0.5
    rays, _ = pixel_rays(geometry, x, y)
    observed = rays.reshape(-1, 3) @ geometry.rotation.T
    directions = rest_direction(observed, velocity)
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    cos_motion = observed @ np.array(motion.direction)
    cos_axis = rays.reshape(-1, 3)[:, 2]
    expected = gamma * (1.0 - beta * cos_motion) * focal / cos_axis**2
    np.testing.assert_allclose(required_density(geometry, directions), expected, rtol=REQUIREMENT_RTOL)
    np.testing.assert_allclose(expected / (focal / cos_axis**2), doppler_factor(observed, velocity), rtol=ROUNDOFF)
    # The observer's side gives the same, and the same directions.
    density, seen = required_along(geometry, rays.reshape(-1, 3))
    np.testing.assert_allclose(density, expected, rtol=REQUIREMENT_RTOL)
    np.testing.assert_allclose(seen, directions, atol=ROUNDOFF)
    # A direction the view does not see needs nothing.
    behind_camera = observed_direction(-(geometry.rotation[:, 2]), velocity)
    assert float(required_density(geometry, rest_direction(behind_camera, velocity))) == 0.0


def test_requirement_at_any_rapidity():
    """At η = 30 (β rounds to 1) straight back is D = e^η to rounding: the plan stays exact."""
    eta = 30.0
    geometry = view_geometry(
        Velocity.from_rapidity(eta, (0.0, 0.0, 1.0)), BACK, size=(101, 101), fov=math.radians(60.0)
    )
    focal = geometry.intrinsics[0]
    density = required_density(geometry, np.array([0.0, 0.0, -1.0]))
    assert float(density) == pytest.approx(math.exp(eta) * focal, rel=ROUNDOFF)


def test_grid_finds_the_maximum_over_every_pixel():
    geometry = view_geometry(_motion(0.99), BACK, size=(1280, 720), fov=math.radians(90.0))
    every, _ = sample_view(geometry, samples=1280)
    grid, _ = sample_view(geometry, samples=DEFAULT_SAMPLES)
    assert every.size == 1280 * 720
    assert grid.max() == pytest.approx(every.max(), rel=GRID_MAXIMUM)
    # Looking back at a perspective view, the corners need most: D falls off more slowly than f/cos²θ grows.
    y, x = 0.5, 0.5
    corner, _ = required_along(geometry, pixel_rays(geometry, x, y)[0])
    assert every.max() == pytest.approx(float(corner), rel=ROUNDOFF)


def test_film_maximum_is_over_every_frame():
    """Faster frames need more; the plan's maximum and worst frame are those of its frames."""
    frames = [view_geometry(Velocity.from_rapidity(eta, (0.0, 0.0, 1.0)), BACK, size=(320, 180), fov=math.radians(90.0))
              for eta in (0.0, 1.0, 2.5, 2.0, 0.5)]  # fmt: skip
    plan = plan_views(frames, source_density=equirect_density(2048))
    singles = [plan_views([f]).required_density for f in frames]
    assert plan.required_density == max(singles)
    assert plan.worst_frame == 2
    assert plan.frames == 5
    # Repeated views change nothing (a film at constant speed).
    again = plan_views(frames + frames[:2], source_density=equirect_density(2048))
    assert again.required_density == plan.required_density
    assert 0.0 < plan.short_fraction_2x <= plan.short_fraction <= 1.0


def test_sphere_map_has_the_views_requirement_where_it_sees():
    geometry = view_geometry(_motion(0.9), (0.0, 0.0, 0.0), projection="equirect", size=(720, 360))
    density_map = sphere_map([geometry], height=90)
    assert density_map.shape == (90, 180)
    assert density_map.min() > 0.0  # an equirect view sees everything
    plan = plan_views([geometry])
    assert density_map.max() == pytest.approx(plan.required_density, rel=MAP_CELL)
    assert density_map.max() <= plan.required_density * (1 + MAP_CELL)
    # Straight ahead: D = e^{−η}, the smallest requirement; straight back the largest.
    eta = math.atanh(0.9)
    centre = equirect_density(720)
    assert float(required_density(geometry, np.array([0.0, 0.0, 1.0]))) == pytest.approx(
        math.exp(-eta) * centre, rel=ROUNDOFF
    )
    assert float(required_density(geometry, np.array([0.0, 0.0, -1.0]))) == pytest.approx(
        math.exp(eta) * centre, rel=ROUNDOFF
    )


def test_sphere_map_is_zero_where_no_view_sees():
    geometry = view_geometry(_motion(0.99), BACK, size=(192, 108), fov=math.radians(90.0))
    density_map = sphere_map([geometry], height=180)
    seen = density_map > 0
    # Looking back at 0.99 the view sees a few degrees around yaw 180° of the panorama.
    assert 0 < seen.sum() < 0.01 * seen.size
    v, u = np.nonzero(seen)
    assert np.all((u < 20) | (u > 340))
    assert np.all(np.abs(v + 0.5 - 90) < 10)

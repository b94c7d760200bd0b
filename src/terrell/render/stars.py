"""Stars as exact point sources, splatted into a rendered view (docs/design.md §4, "Stars").

For each star (object-frame direction d, temperature T, solid angle Ω: F_λ = Ω·B_λ(λ, T)) the compiled
loop finds where the moving camera sees it and how::

    d → observer-frame direction d′ (the inverse aberration: the map of §3 with β → −β)
      → D = γ(1 − β·d′)  → seen spectral flux F′_λ(λ) = D⁻³ F_λ(λ/D) = D²·Ω·B_λ(λ, T/D)
      → colour: the Planck table at T/D (no integration per star), × D²Ω
      → pixel: the projection's own inverse (perspective with its intrinsics, any frustum; equirect; fisheye)
      → a small Gaussian point-spread function, normalised over its 5×5 pixels, each pixel's
        share divided by that pixel's solid angle (flux → radiance): the star's flux is conserved
        exactly wherever it falls, so it neither aliases nor twinkles as the view moves.

A magnitude limit applies to the magnitude the moving camera sees (faint stars ahead brighten): the
flux at 545 nm, D²·Ω·B(545 nm, T/D), against the V zero point.
"""

from __future__ import annotations

import functools
import math

import numba
import numpy as np
from numpy.typing import NDArray

from terrell.colour.blackbody import log_planck_scalar, planck_table
from terrell.colour.kernels import gamut_map_scalar, planck_shift_scalar
from terrell.jit import CALLABLE, INTERNAL
from terrell.options import PROJECTION_CODES, RADIANCE_POWER, SHIFTS_COLOUR
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_scalar
from terrell.projections.equirect import direction_to_equirect_scalar
from terrell.sky.photometry import V_EFFECTIVE_NM, V_ZERO_POINT_W_M2_NM

__all__ = ["STAR_PSF_RADIUS_PX", "STAR_PSF_SIGMA_PX", "splat_stars"]

#: Standard deviation of the stars' Gaussian point-spread function (pixels): a FWHM of 1.65 px, so a
#: star covers about two pixels either way, and its weights over the 5×5 pixels around it are
#: normalised to 1 (the Gaussian's tail beyond 2.5 px is 1e-3 of it).
STAR_PSF_SIGMA_PX = 0.7

#: Half-width of the splat in pixels: 5×5.
STAR_PSF_RADIUS_PX = 2

_PERSPECTIVE, _EQUIRECT, _EQUIDISTANT, _EQUISOLID = (
    PROJECTION_CODES[name] for name in ("perspective", "equirect", "fisheye-equidistant", "fisheye-equisolid")
)


def splat_stars(
    directions: NDArray[np.float64],
    temperature_k: NDArray[np.float64],
    solid_angle_sr: NDArray[np.float64],
    magnitude_limit: float,
    motion: NDArray[np.float64],
    gamma: float,
    rotation: NDArray[np.float64],
    projection_code: int,
    camera: float | tuple[float, float, float, float],
    exposure_scale: float,
    out: NDArray[np.float32],
    effects: str = "full",
) -> int:
    """Add the stars, seen by the camera, to the linear image ``out`` (H, W, 3), in its radiance units
    (a flat spectrum of 1 W·m⁻²·sr⁻¹·nm⁻¹ is white 1) times ``exposure_scale``; returns how many were
    drawn.

    ``directions`` are object-frame (world) unit vectors (N, 3); ``motion`` is the loop's
    (unit heading, β, 1 − β) and ``gamma`` γ; ``rotation`` the camera orientation (camera → world);
    ``camera`` the projection's intrinsics (f_x, f_y, p_x, p_y) in pixels
    (:func:`~terrell.projections.camera.camera_intrinsics`), or its focal length alone for square
    pixels about the image's centre (f, f, W/2, H/2);
    ``magnitude_limit`` the faintest seen V magnitude drawn (``inf``: all). ``effects`` as for the
    panorama, through the same colour stage (:func:`~terrell.colour.kernels.planck_shift_scalar`)
    and its radiance power less the D² of the solid angle: ``full`` is the physics above; ``geometry``
    moves the stars only; ``searchlight`` adds the bolometric D⁻² at the rest colour; ``doppler`` the
    colour of T/D at the rest luminance.
    """
    table = planck_table()
    # D⁴·rgb(T/D) from the stage, times D^power: the radiance's power, −4, plus 2 for the solid angle
    # (dΩ′ = D² dΩ) when there is one (a point source's flux goes as D⁻² where a pixel's as D⁻⁴).
    radiance_power = RADIANCE_POWER[effects]
    flux_power = radiance_power + 2 if radiance_power else 0
    params = table.kernel_params(0.0, shift=effects in SHIFTS_COLOUR, keep_luminance=effects == "doppler")
    height, width = out.shape[0], out.shape[1]
    # A focal length alone: square pixels about the image's centre.
    values = np.asarray(camera, dtype=np.float64)
    if values.ndim == 0:
        values = np.array([values, values, 0.5 * width, 0.5 * height])
    intrinsics = tuple(float(c) for c in values)
    return int(
        _splat(
            np.ascontiguousarray(directions, dtype=np.float64),
            np.ascontiguousarray(temperature_k, dtype=np.float64),
            np.log(np.ascontiguousarray(solid_angle_sr, dtype=np.float64)),
            float(magnitude_limit),
            motion,
            float(gamma),
            np.ascontiguousarray(rotation, dtype=np.float64),
            int(projection_code),
            intrinsics,
            float(exposure_scale),
            table.kernel_table(),
            params,
            out,
            float(flux_power),
            _solid_angles(int(projection_code), width, height, intrinsics),
        )
    )


@numba.njit(**CALLABLE)
def _splat(
    directions,
    temperature,
    log_solid_angle,
    magnitude_limit,
    motion,
    gamma,
    rot,
    code,
    camera,
    exposure_scale,
    table,
    params,
    out,
    flux_power,
    inv_pixel_solid_angle,
):
    height, width = out.shape[0], out.shape[1]
    nx, ny, nz, beta, one_minus_beta = motion[0], motion[1], motion[2], motion[3], motion[4]
    drawn = 0
    for s in range(directions.shape[0]):
        dx, dy, dz = directions[s, 0], directions[s, 1], directions[s, 2]
        # Object frame → observer frame: the aberration's inverse is the same map with −β.
        ox, oy, oz = rest_direction_scalar(dx, dy, dz, -nx, -ny, -nz, beta, one_minus_beta, gamma)
        doppler = doppler_factor_scalar(ox, oy, oz, nx, ny, nz, beta, one_minus_beta, gamma)
        log_doppler = math.log(doppler)
        # The flux factor Ω·D^power on the stage's D⁴·rgb(T/D) (full: D²·Ω·B(λ, T/D)).
        log_scale = log_solid_angle[s] + flux_power * log_doppler
        # The magnitude seen: that flux at 545 nm against the V zero point (the stage's spectrum is
        # D⁴·B(λ, T/D) when it shifts and keeps no luminance, B(λ, T) otherwise).
        if magnitude_limit < math.inf:
            if params[13] != 0.0 and params[14] == 0.0:
                log_flux = log_scale + 4.0 * log_doppler + log_planck_scalar(V_EFFECTIVE_NM, temperature[s] / doppler)
            else:
                log_flux = log_scale + log_planck_scalar(V_EFFECTIVE_NM, temperature[s])
            if -2.5 * (log_flux - math.log(V_ZERO_POINT_W_M2_NM)) / math.log(10.0) > magnitude_limit:
                continue
        # World → camera (the orientation's transpose), then the projection's inverse.
        cx = rot[0, 0] * ox + rot[1, 0] * oy + rot[2, 0] * oz
        cy = rot[0, 1] * ox + rot[1, 1] * oy + rot[2, 1] * oz
        cz = rot[0, 2] * ox + rot[1, 2] * oy + rot[2, 2] * oz
        x, y, ok = _pixel(code, cx, cy, cz, width, height, camera)
        if not ok:
            continue
        # The colour stage of temperature panoramas, then (hot and cold blackbodies lie outside the
        # sRGB gamut) desaturated at constant luminance.
        r, g, b = gamut_map_scalar(*planck_shift_scalar(temperature[s], doppler, table, params))
        flux = math.exp(log_scale) * exposure_scale
        r *= flux
        g *= flux
        b *= flux
        _deposit(out, code, x, y, r, g, b, width, height, inv_pixel_solid_angle)
        drawn += 1
    return drawn


@numba.njit(**INTERNAL)
def _pixel(code, cx, cy, cz, width, height, camera):
    """Image point (x, y) of a camera-space unit direction, and whether the camera sees it there;
    ``camera`` = (f_x, f_y, p_x, p_y) (the fisheyes': f_x = f_y)."""
    if code == _EQUIRECT:
        x, y = direction_to_equirect_scalar(cx, cy, cz, width, height)
        return x, y, True
    focal, focal_y, centre_x, centre_y = camera
    if code == _PERSPECTIVE:
        if cz <= 0.0:
            return 0.0, 0.0, False
        # The pinhole's inverse: the tangent-plane point (cx/cz, cy/cz) times each axis's focal length.
        x = centre_x + focal * cx / cz
        y = centre_y - focal_y * cy / cz
    else:
        rho = math.sqrt(cx * cx + cy * cy)
        alpha = math.atan2(rho, cz)
        radius = focal * alpha if code == _EQUIDISTANT else 2.0 * focal * math.sin(0.5 * alpha)
        if rho > 0.0:
            x = centre_x + radius * cx / rho
            y = centre_y - radius * cy / rho
        else:
            x = centre_x
            y = centre_y
    inside = (
        -STAR_PSF_RADIUS_PX <= x < width + STAR_PSF_RADIUS_PX and -STAR_PSF_RADIUS_PX <= y < height + STAR_PSF_RADIUS_PX
    )
    return x, y, inside


@functools.lru_cache(maxsize=4)
def _solid_angles(code: int, width: int, height: int, camera: tuple[float, float, float, float]) -> NDArray[np.float64]:
    """1 / the solid angle (sr) of every pixel (H, W): the radiance of a flux spread over a pixel is
    flux / its solid angle. From each projection's closed form at the pixel's centre (``camera`` =
    (f_x, f_y, p_x, p_y)); 0 where a fisheye sees nothing (outside its image circle: a star's share
    there is dropped, as the panorama is black there). Read-only, cached."""
    focal, focal_y, centre_x, centre_y = camera
    if code == _EQUIRECT:
        latitude = 0.5 * math.pi - (np.arange(height) + 0.5) * math.pi / height
        rows = (2.0 * math.pi / width) * (math.pi / height) * np.maximum(np.cos(latitude), 1e-12)
        solid = np.repeat(rows[:, np.newaxis], width, axis=1)
    else:
        px, py = np.meshgrid(np.arange(width) + 0.5 - centre_x, centre_y - (np.arange(height) + 0.5))
        if code == _PERSPECTIVE:
            # A pixel of the pinhole is dx/f_x by dy/f_y of the tangent plane at (X, Y), which subtends
            # dΩ = dX dY / (1 + X² + Y²)^(3/2). With q = (cx, cy·f_x/f_y, f_x) = f_x (X, Y, 1) that is
            # (f_x²/f_y) / |q|³ per pixel: f/|q|³ for square pixels (f_x/f_y exactly 1 there).
            y_scale = focal / focal_y
            py = py * y_scale
            solid = (focal * y_scale) / (px * px + py * py + focal * focal) ** 1.5
        elif code == _EQUISOLID:
            solid = np.full((height, width), 1.0 / (focal * focal))  # r = 2f sin(α/2): r dr = f² sin α dα
            unseen = np.hypot(px, py) > 2.0 * focal
        else:
            # Equidistant: r = f α, so dΩ = sin α dα dφ = sin α / (f² α) · r dr dφ.
            alpha = np.maximum(np.hypot(px, py) / focal, 1e-9)
            solid = np.sin(alpha) / (focal * focal * alpha)
            unseen = alpha > math.pi
    inverse = 1.0 / np.maximum(solid, 1e-300)
    if code not in (_EQUIRECT, _PERSPECTIVE):
        inverse[unseen] = 0.0
    inverse.flags.writeable = False
    return inverse


@numba.njit(**INTERNAL)
def _deposit(out, code, x, y, r, g, b, width, height, inv_pixel_solid_angle):
    """Spread the flux (r, g, b) over the 5×5 pixels around (x, y) with Gaussian weights normalised
    over the whole 5×5 (so a star at the image's edge loses the share that falls outside it, as a
    bigger image would show); each pixel gets its share as radiance (flux / its solid angle)."""
    i0 = int(math.floor(x)) - STAR_PSF_RADIUS_PX
    j0 = int(math.floor(y)) - STAR_PSF_RADIUS_PX
    inv_two_sigma2 = 1.0 / (2.0 * STAR_PSF_SIGMA_PX * STAR_PSF_SIGMA_PX)
    # The Gaussian is separable: five weights a side.
    wx0, wx1, wx2, wx3, wx4 = _weights(x, i0, inv_two_sigma2)
    wy0, wy1, wy2, wy3, wy4 = _weights(y, j0, inv_two_sigma2)
    inv_total = 1.0 / ((wx0 + wx1 + wx2 + wx3 + wx4) * (wy0 + wy1 + wy2 + wy3 + wy4))
    for dj in range(2 * STAR_PSF_RADIUS_PX + 1):
        j = j0 + dj
        # Past a pole an equirect goes on over it: the row reflected, half a turn round.
        across_pole = 0
        if j < 0 or j >= height:
            if code != _EQUIRECT:
                continue
            j = -1 - j if j < 0 else 2 * height - 1 - j
            across_pole = width // 2
        wy = wy0 if dj == 0 else (wy1 if dj == 1 else (wy2 if dj == 2 else (wy3 if dj == 3 else wy4)))
        for di in range(2 * STAR_PSF_RADIUS_PX + 1):
            i = i0 + di + across_pole
            if code == _EQUIRECT:
                while i >= width:  # round the seam
                    i -= width
                while i < 0:
                    i += width
            elif i < 0 or i >= width:
                continue
            wx = wx0 if di == 0 else (wx1 if di == 1 else (wx2 if di == 2 else (wx3 if di == 3 else wx4)))
            share = wx * wy * inv_total * inv_pixel_solid_angle[j, i]
            out[j, i, 0] += r * share
            out[j, i, 1] += g * share
            out[j, i, 2] += b * share


@numba.njit(**INTERNAL)
def _weights(centre, first, inv_two_sigma2):
    """The Gaussian's weights at pixels first … first + 4 along one axis."""
    return (
        _weight(centre, first, inv_two_sigma2),
        _weight(centre, first + 1, inv_two_sigma2),
        _weight(centre, first + 2, inv_two_sigma2),
        _weight(centre, first + 3, inv_two_sigma2),
        _weight(centre, first + 4, inv_two_sigma2),
    )


@numba.njit(**INTERNAL)
def _weight(centre, index, inv_two_sigma2):
    offset = index + 0.5 - centre
    return math.exp(-offset * offset * inv_two_sigma2)

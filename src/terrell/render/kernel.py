"""The fused render loop: one compiled, multi-threaded pass over output pixels.

For every output pixel (and every supersample in it) the loop runs the whole inverse map of the
image-based method (Weiskopf, Kobras & Ruder 2000, §4):

    pixel → camera ray → observer-frame view direction d' (camera orientation)
          → object-frame view direction d (aberration, DESIGN.md §3)
          → panorama lookup at d, filtered by the pixel's footprint (mip pyramid)
          → radiance factor D^power (searchlight: power = −4 on wavelength-integrated radiance)
          → exposure → tone map → sRGB encoding

with no full-size temporaries. The footprint comes from the aberration map itself: the object-frame
directions of the points half a pixel to each side, turned into level-0 texel derivatives with the
exact Jacobian of the equirect mapping.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terrell.colour.transfer import srgb_encode_scalar
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_scalar
from terrell.projections.camera import camera_ray_scalar
from terrell.projections.equirect import direction_to_equirect_scalar
from terrell.sampling.kernels import sample_anisotropic, sample_bilinear, sample_trilinear

__all__ = ["render_kernel", "TONEMAP_CODES"]

#: Integer codes of the tone mappers inside the compiled loop.
TONEMAP_CODES = {"clip": 0, "reinhard": 1}

#: Rec.709 luminance weights of linear sRGB (the Y row of the sRGB → XYZ matrix).
_LUMA_R, _LUMA_G, _LUMA_B = 0.2126, 0.7152, 0.0722

#: Lower bound of cos(latitude) in the equirect Jacobian: keeps the longitude derivative finite at
#: the exact pole, where the footprint covers whole rows anyway.
_MIN_COS_LATITUDE = 1e-9


@numba.njit(cache=True, inline="always")
def _rest_direction_of_pixel(code, x, y, width, height, focal, rot, beta_x, beta_y, beta_z, gamma):
    rx, ry, rz, ok = camera_ray_scalar(code, x, y, width, height, focal)
    # Camera → world (observer frame): the camera orientation.
    ox = rot[0, 0] * rx + rot[0, 1] * ry + rot[0, 2] * rz
    oy = rot[1, 0] * rx + rot[1, 1] * ry + rot[1, 2] * rz
    oz = rot[2, 0] * rx + rot[2, 1] * ry + rot[2, 2] * rz
    # Observer frame → object frame: aberration.
    dx, dy, dz = rest_direction_scalar(ox, oy, oz, beta_x, beta_y, beta_z, gamma)
    return ox, oy, oz, dx, dy, dz, ok


@numba.njit(cache=True, inline="always")
def _texel_derivative(dx, dy, dz, ex, ey, ez, fx, fy, fz, width0, height0):
    """Level-0 texel step (du, dv) between object-frame directions e and f around the unit direction d."""
    ax = fx - ex
    ay = fy - ey
    az = fz - ez
    rho_sq = dx * dx + dz * dz
    if rho_sq < _MIN_COS_LATITUDE * _MIN_COS_LATITUDE:
        rho_sq = _MIN_COS_LATITUDE * _MIN_COS_LATITUDE
    # dλ = (z dx − x dz)/(x² + z²), dφ = dy / cos φ; U = W(λ+π)/2π, V = H(π/2 − φ)/π.
    du = width0 / (2.0 * math.pi) * (dz * ax - dx * az) / rho_sq
    dv = -height0 / math.pi * ay / math.sqrt(rho_sq)
    return du, dv


@numba.njit(parallel=True, cache=True)
def render_kernel(
    data,
    offsets,
    widths,
    heights,
    projection_code,
    focal,
    rot,
    beta,
    gamma,
    radiance_power,
    exposure_scale,
    sampling_code,
    max_aniso,
    supersample,
    tonemap_code,
    encode,
    out_linear,
    out_srgb,
):
    """Render into ``out_linear`` (float32, linear, exposure applied) or, if ``encode``, ``out_srgb``
    (uint8 sRGB after tone mapping). Both are (H, W, 3); the unused one may be empty.
    Returns nothing; pixels that see nothing (outside a fisheye circle) are black."""
    if encode:
        height, width = out_srgb.shape[0], out_srgb.shape[1]
    else:
        height, width = out_linear.shape[0], out_linear.shape[1]
    width0 = widths[0]
    height0 = heights[0]
    beta_x, beta_y, beta_z = beta[0], beta[1], beta[2]
    n = supersample
    h = 0.5 / n  # half a sample spacing: the footprint of one sample
    inv_samples = 1.0 / (n * n)
    for j in numba.prange(height):
        for i in range(width):
            r = 0.0
            g = 0.0
            b = 0.0
            for sy in range(n):
                for sx in range(n):
                    x = i + (sx + 0.5) / n
                    y = j + (sy + 0.5) / n
                    ox, oy, oz, dx, dy, dz, ok = _rest_direction_of_pixel(
                        projection_code, x, y, width, height, focal, rot, beta_x, beta_y, beta_z, gamma
                    )
                    if not ok:
                        continue
                    u0, v0 = direction_to_equirect_scalar(dx, dy, dz, width0, height0)
                    if sampling_code == 0:
                        sr, sg, sb = sample_bilinear(data, offsets, widths, heights, u0, v0)
                    else:
                        # The footprint, from the aberration map at the sample's neighbours.
                        _, _, _, ax, ay, az, _ = _rest_direction_of_pixel(
                            projection_code, x - h, y, width, height, focal, rot, beta_x, beta_y, beta_z, gamma
                        )
                        _, _, _, bx, by, bz, _ = _rest_direction_of_pixel(
                            projection_code, x + h, y, width, height, focal, rot, beta_x, beta_y, beta_z, gamma
                        )
                        _, _, _, cx, cy, cz, _ = _rest_direction_of_pixel(
                            projection_code, x, y - h, width, height, focal, rot, beta_x, beta_y, beta_z, gamma
                        )
                        _, _, _, ex, ey, ez, _ = _rest_direction_of_pixel(
                            projection_code, x, y + h, width, height, focal, rot, beta_x, beta_y, beta_z, gamma
                        )
                        dudx, dvdx = _texel_derivative(dx, dy, dz, ax, ay, az, bx, by, bz, width0, height0)
                        dudy, dvdy = _texel_derivative(dx, dy, dz, cx, cy, cz, ex, ey, ez, width0, height0)
                        if sampling_code == 1:
                            p = max(dudx * dudx + dvdx * dvdx, dudy * dudy + dvdy * dvdy)
                            lod = 0.5 * math.log2(p) if p > 1.0 else 0.0
                            sr, sg, sb = sample_trilinear(data, offsets, widths, heights, u0, v0, lod)
                        else:
                            sr, sg, sb = sample_anisotropic(
                                data, offsets, widths, heights, u0, v0, dudx, dvdx, dudy, dvdy, max_aniso
                            )
                    if radiance_power != 0:
                        # Searchlight: L' = D^power L (power −4 for wavelength-integrated radiance).
                        doppler = doppler_factor_scalar(ox, oy, oz, beta_x, beta_y, beta_z, gamma)
                        factor = doppler**radiance_power
                        sr *= factor
                        sg *= factor
                        sb *= factor
                    r += sr
                    g += sg
                    b += sb
            scale = exposure_scale * inv_samples
            r *= scale
            g *= scale
            b *= scale
            if not encode:
                out_linear[j, i, 0] = r
                out_linear[j, i, 1] = g
                out_linear[j, i, 2] = b
                continue
            r, g, b = _tonemap(r, g, b, tonemap_code)
            out_srgb[j, i, 0] = _encode_8bit(r)
            out_srgb[j, i, 1] = _encode_8bit(g)
            out_srgb[j, i, 2] = _encode_8bit(b)


@numba.njit(parallel=True, cache=True)
def encode_kernel(linear, exposure_scale, tonemap_code, out_srgb):
    """Exposure, tone map and 8-bit sRGB encoding of a linear image (for images rendered linear first)."""
    height, width = linear.shape[0], linear.shape[1]
    for j in numba.prange(height):
        for i in range(width):
            r, g, b = _tonemap(
                linear[j, i, 0] * exposure_scale, linear[j, i, 1] * exposure_scale, linear[j, i, 2] * exposure_scale, tonemap_code
            )
            out_srgb[j, i, 0] = _encode_8bit(r)
            out_srgb[j, i, 1] = _encode_8bit(g)
            out_srgb[j, i, 2] = _encode_8bit(b)


@numba.njit(cache=True)
def _tonemap(r, g, b, tonemap_code):
    if tonemap_code == 1:
        # Reinhard's global operator on luminance, L/(1+L), applied as a common scale so hue stays.
        luminance = _LUMA_R * r + _LUMA_G * g + _LUMA_B * b
        if luminance > 0.0:
            s = 1.0 / (1.0 + luminance)
            r *= s
            g *= s
            b *= s
    return r, g, b


@numba.njit(cache=True)
def _encode_8bit(linear):
    # NaN-safe: srgb_encode_scalar clips, NaN would fall through both comparisons.
    if not (linear == linear):
        return np.uint8(0)
    return np.uint8(int(srgb_encode_scalar(linear) * 255.0 + 0.5))

"""The fused render loop: one compiled, multi-threaded pass over output pixels.

For every output pixel (and every supersample in it) the loop runs the whole inverse map of the
image-based method (Weiskopf, Kobras & Ruder 2000, §4):

    pixel → camera ray → observer-frame view direction d' (camera orientation)
          → object-frame view direction d (aberration, DESIGN.md §3)
          → panorama lookup at d, filtered by the pixel's footprint (mip pyramid)
          → radiance factor D^power (searchlight: power = −4 on wavelength-integrated radiance)
          → exposure → tone map → sRGB encoding

with no full-size temporaries. The footprint comes from the aberration map itself: the camera ray's
derivatives along the image axes, carried through the orientation and the exact Jacobian of the
aberration, then turned into level-0 texel derivatives with the Jacobian of the equirect mapping
(the analytic counterpart of GPU screen-space derivatives, with no extra map evaluations).
"""

from __future__ import annotations

import math

import numba

from terrell.colour.transfer import srgb8_encode_scalar
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_differential_scalar, rest_direction_scalar
from terrell.projections.camera import camera_ray_differential_scalar, camera_ray_scalar
from terrell.projections.equirect import direction_to_equirect_scalar
from terrell.sampling.kernels import footprint_length, sample_anisotropic, sample_bilinear, sample_trilinear

__all__ = ["render_kernel", "TONEMAP_CODES"]

#: Integer codes of the tone mappers inside the compiled loop.
TONEMAP_CODES = {"clip": 0, "reinhard": 1}

#: Rec.709 luminance weights of linear sRGB (the Y row of the sRGB → XYZ matrix).
_LUMA_R, _LUMA_G, _LUMA_B = 0.2126, 0.7152, 0.0722

#: Lower bound of cos(latitude) in the equirect Jacobian: keeps the longitude derivative finite at
#: the exact pole, where the footprint covers whole rows anyway.
_MIN_COS_LATITUDE = 1e-9

#: Side of the square pixel tiles the threads work on.
_TILE = 16


@numba.njit(cache=True, error_model="numpy", inline="always")
def _rotate(rot, x, y, z):
    # Camera → world (observer frame): the camera orientation.
    return (
        rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z,
        rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z,
        rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z,
    )


@numba.njit(cache=True, error_model="numpy", inline="always")
def _texel_derivative(dx, dy, dz, ex, ey, ez, cos_latitude, width0, height0):
    """Level-0 texel change (du, dv) for a small change e of the unit object-frame direction d."""
    # dλ = (z dx − x dz)/(x² + z²), dφ = dy / cos φ; U = W(λ+π)/2π, V = H(π/2 − φ)/π.
    du = width0 / (2.0 * math.pi) * (dz * ex - dx * ez) / (cos_latitude * cos_latitude)
    dv = -height0 / math.pi * ey / cos_latitude
    return du, dv


@numba.njit(parallel=True, cache=True, error_model="numpy")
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
    thresholds,
    start_codes,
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
    beta_x, beta_y, beta_z = beta[0], beta[1], beta[2]
    n = supersample
    spacing = 1.0 / n  # sample spacing in pixels: the footprint of one sample
    inv_samples = 1.0 / (n * n)
    # Square tiles rather than whole rows: neighbouring pixels read neighbouring texels, so a tile's
    # lookups stay in cache (the panorama's level 0 is far larger than any cache).
    tiles_x = (width + _TILE - 1) // _TILE
    tiles_y = (height + _TILE - 1) // _TILE
    for tile in numba.prange(tiles_x * tiles_y):
        tile_j = tile // tiles_x
        tile_i = tile - tile_j * tiles_x
        for j in range(tile_j * _TILE, min(height, (tile_j + 1) * _TILE)):
            for i in range(tile_i * _TILE, min(width, (tile_i + 1) * _TILE)):
                r = 0.0
                g = 0.0
                b = 0.0
                for sy in range(n):
                    for sx in range(n):
                        sr, sg, sb, doppler, ok = _sample(
                            data, offsets, widths, heights, projection_code, i + (sx + 0.5) * spacing,
                            j + (sy + 0.5) * spacing, width, height, focal, rot, beta_x, beta_y, beta_z, gamma,
                            spacing, sampling_code, max_aniso,
                        )
                        if not ok:
                            continue
                        if radiance_power != 0:
                            # Searchlight: L' = D^power L (power −4 for wavelength-integrated radiance).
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
                out_srgb[j, i, 0] = srgb8_encode_scalar(r, thresholds, start_codes)
                out_srgb[j, i, 1] = srgb8_encode_scalar(g, thresholds, start_codes)
                out_srgb[j, i, 2] = srgb8_encode_scalar(b, thresholds, start_codes)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def encode_kernel(linear, exposure_scale, tonemap_code, thresholds, start_codes, out_srgb):
    """Exposure, tone map and 8-bit sRGB encoding of a linear image (for images rendered linear first)."""
    height, width = linear.shape[0], linear.shape[1]
    for j in numba.prange(height):
        for i in range(width):
            r, g, b = _tonemap(
                linear[j, i, 0] * exposure_scale, linear[j, i, 1] * exposure_scale, linear[j, i, 2] * exposure_scale, tonemap_code
            )
            out_srgb[j, i, 0] = srgb8_encode_scalar(r, thresholds, start_codes)
            out_srgb[j, i, 1] = srgb8_encode_scalar(g, thresholds, start_codes)
            out_srgb[j, i, 2] = srgb8_encode_scalar(b, thresholds, start_codes)


@numba.njit(cache=True, error_model="numpy")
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


@numba.njit(cache=True, error_model="numpy")
def _sample(
    data, offsets, widths, heights, projection_code, x, y, width, height, focal, rot,
    beta_x, beta_y, beta_z, gamma, spacing, sampling_code, max_aniso,
):
    """One sample at image point (x, y): its filtered object-frame radiance (r, g, b), its Doppler
    factor D and whether the camera sees anything there."""
    if sampling_code == 0:
        cx, cy, cz, ok = camera_ray_scalar(projection_code, x, y, width, height, focal)
        ax = ay = az = bx = by = bz = 0.0
    else:
        cx, cy, cz, ok, ax, ay, az, bx, by, bz = camera_ray_differential_scalar(projection_code, x, y, width, height, focal)
    if not ok:
        return 0.0, 0.0, 0.0, 1.0, False
    ox, oy, oz = _rotate(rot, cx, cy, cz)
    # Observer frame → object frame: aberration.
    dx, dy, dz = rest_direction_scalar(ox, oy, oz, beta_x, beta_y, beta_z, gamma)
    doppler = doppler_factor_scalar(ox, oy, oz, beta_x, beta_y, beta_z, gamma)
    width0 = widths[0]
    height0 = heights[0]
    u0, v0 = direction_to_equirect_scalar(dx, dy, dz, width0, height0)
    if sampling_code == 0:
        sr, sg, sb = sample_bilinear(data, offsets, widths, heights, u0, v0)
        return sr, sg, sb, doppler, True
    # The sample's footprint (one sample spacing each way) carried through the orientation and the
    # exact Jacobian of the aberration, then into level-0 texels.
    ax, ay, az = _rotate(rot, ax * spacing, ay * spacing, az * spacing)
    bx, by, bz = _rotate(rot, bx * spacing, by * spacing, bz * spacing)
    ax, ay, az = rest_direction_differential_scalar(ox, oy, oz, dx, dy, dz, ax, ay, az, beta_x, beta_y, beta_z, gamma)
    bx, by, bz = rest_direction_differential_scalar(ox, oy, oz, dx, dy, dz, bx, by, bz, beta_x, beta_y, beta_z, gamma)
    # cos φ = √(x² + z²), kept off zero at the exact pole (see _MIN_COS_LATITUDE).
    cos_latitude = max(math.sqrt(dx * dx + dz * dz), _MIN_COS_LATITUDE)
    dudx, dvdx = _texel_derivative(dx, dy, dz, ax, ay, az, cos_latitude, width0, height0)
    dudy, dvdy = _texel_derivative(dx, dy, dz, bx, by, bz, cos_latitude, width0, height0)
    if sampling_code == 1:
        p = max(footprint_length(dudx, dvdx, cos_latitude), footprint_length(dudy, dvdy, cos_latitude))
        lod = math.log2(p) if p > 1.0 else 0.0
        sr, sg, sb = sample_trilinear(data, offsets, widths, heights, u0, v0, lod)
    else:
        sr, sg, sb = sample_anisotropic(
            data, offsets, widths, heights, u0, v0, dudx, dvdx, dudy, dvdy, cos_latitude, max_aniso
        )
    return sr, sg, sb, doppler, True

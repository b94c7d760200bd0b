"""The compiled stitching loop: equirect texel → direction → every camera → filtered sample → blend.

One inverse map, like the renderer's (:mod:`terrell.render.kernel`): for each output texel of the
equirect panorama the loop makes its view direction d (docs/design.md §2, pixel centres at +0.5), and for
every camera of the rig

1. turns d into camera space, l = Rᵀd (R camera-to-world, :mod:`terrell.stitch.rig`), and projects it
   with the pinhole + OpenCV radial model (x = l_x/l_z, y = −l_y/l_z, r² = x² + y²,
   u = f·x·(1 + k1 r² + k2 r⁴) + cx, likewise v), refusing directions behind the camera and where the
   radial model folds back (d r_d / d r ≤ 0);
2. measures the texel's footprint in the image: the projections of d + ∂d/∂x and d + ∂d/∂y (one texel
   step in longitude and latitude) give how many camera pixels one texel spans, and the mip level is
   log2 of the longer of the two steps, less :data:`LOD_BIAS` (isotropic, as OpenGL's ``textureLod``);
3. samples the camera's mip pyramid (area-averaged halvings of the image, made in linear light)
   trilinearly, clamping at the image edges, so a panorama coarser than the photos does not alias;
4. weights the sample by its distance in pixels to the nearest image border (feathering; or 1) and by
   the camera's exposure gain.

The texel is Σ wᵢ·gᵢ·cᵢ / Σ wᵢ, the background where Σ w = 0, and its coverage min(1, Σ w).

Level k of camera i has size (W_k, H_k) with W_{k+1} = max(1, W_k // 2) (likewise H); a level-0
image coordinate u (continuous, from the image corner) is u·W_k/W_0 at level k (``cv2.resize`` maps
the full extents onto each other), so odd sizes stay exact.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terrell.jit import INLINE

__all__ = ["stitch_rows", "project_scalar", "INTRINSICS_FIELDS", "LOD_BIAS"]

#: Levels subtracted from log2(footprint). A bilinear tap at level k spreads over about 2^(k+1) level-0
#: pixels (a 2^k box under a tent two texels wide), so level log2(footprint) − 1 already averages over
#: the footprint; without the bias the stitch is twice as blurred. Measured on six 90° views of the
#: summit against the area-downscaled original, for footprints of 1.6–12.6 camera pixels per texel:
#: PSNR 38.6–41.8 dB with the bias, 32.9–33.8 dB without, 25.1–43.1 dB with no mip filtering at all.
LOD_BIAS = 1.0

#: Columns of the per-camera intrinsics array the loop reads.
INTRINSICS_FIELDS = ("focal_px", "cx", "cy", "k1", "k2", "width", "height")


@numba.njit(**INLINE)
def project_scalar(rotation, intrinsics, dx, dy, dz):
    """Image point (u, v) of the world direction (dx, dy, dz) in one camera, and whether it is valid.

    ``rotation`` is the (3, 3) camera-to-world matrix, ``intrinsics`` the row
    (focal_px, cx, cy, k1, k2, width, height). Valid means in front of the camera and where the radial
    model is monotonic; the point may still lie outside the image.
    """
    # Camera space: l = Rᵀ d (the columns of R are the camera's axes in world coordinates).
    lx = rotation[0, 0] * dx + rotation[1, 0] * dy + rotation[2, 0] * dz
    ly = rotation[0, 1] * dx + rotation[1, 1] * dy + rotation[2, 1] * dz
    lz = rotation[0, 2] * dx + rotation[1, 2] * dy + rotation[2, 2] * dz
    if lz <= 0.0:
        return 0.0, 0.0, False
    # Pinhole, image rows running downwards.
    x = lx / lz
    y = -ly / lz
    r2 = x * x + y * y
    k1 = intrinsics[3]
    k2 = intrinsics[4]
    # Beyond the turning point of r·(1 + k1 r² + k2 r⁴) the model maps two rays to one pixel.
    if 1.0 + r2 * (3.0 * k1 + 5.0 * k2 * r2) <= 0.0:
        return 0.0, 0.0, False
    radial = 1.0 + r2 * (k1 + k2 * r2)
    focal = intrinsics[0]
    return focal * x * radial + intrinsics[1], focal * y * radial + intrinsics[2], True


@numba.njit(**INLINE)
def _bilinear_clamped(data, offset, width, height, x, y, c):
    """Bilinear tap of channel c at integer-centred coordinates (x, y), clamped to the image."""
    if x < 0.0:
        x = 0.0
    elif x > width - 1.0:
        x = width - 1.0
    if y < 0.0:
        y = 0.0
    elif y > height - 1.0:
        y = height - 1.0
    i0 = int(x)
    j0 = int(y)
    fx = x - i0
    fy = y - j0
    i1 = min(i0 + 1, width - 1)
    j1 = min(j0 + 1, height - 1)
    row0 = offset + j0 * width * 3
    row1 = offset + j1 * width * 3
    top = (1.0 - fx) * data[row0 + i0 * 3 + c] + fx * data[row0 + i1 * 3 + c]
    bottom = (1.0 - fx) * data[row1 + i0 * 3 + c] + fx * data[row1 + i1 * 3 + c]
    return (1.0 - fy) * top + fy * bottom


@numba.njit(**INLINE)
def _footprint(rotation, intrinsics, u, v, ex, ey, ez):
    """Length in level-0 pixels of the image step made by the direction step (ex, ey, ez); 0 if invalid."""
    u1, v1, ok = project_scalar(rotation, intrinsics, ex, ey, ez)
    if not ok:
        return 0.0
    return math.hypot(u1 - u, v1 - v)


@numba.njit(parallel=True, cache=True, error_model="numpy")
def stitch_rows(
    row0, row1, height, rotations, intrinsics, feather, data, offsets, widths, heights, levels, gains, background,
    panorama, coverage,
):  # fmt: skip
    """Stitch rows [row0, row1) of a ``height``×``2·height`` equirect panorama (method: module docstring).

    ``rotations`` (n, 3, 3) and ``intrinsics`` (n, 7) describe the cameras; ``data`` holds every level
    of every camera's RGB pyramid (float32, row-major), level k of camera i at ``offsets[i, k]`` with
    size ``widths[i, k]``×``heights[i, k]``, ``levels[i]`` levels in all. ``gains`` (n,) multiply each
    camera's samples. ``panorama`` (row1 − row0, 2·height, 3) and ``coverage`` (row1 − row0, 2·height)
    are written.
    """
    width = 2 * height
    cameras = rotations.shape[0]
    step_longitude = 2.0 * math.pi / width
    step_latitude = math.pi / height
    for j in numba.prange(row0, row1):
        latitude = 0.5 * math.pi - step_latitude * (j + 0.5)
        sin_lat = math.sin(latitude)
        cos_lat = math.cos(latitude)
        for i in range(width):
            longitude = step_longitude * (i + 0.5) - math.pi
            sin_lon = math.sin(longitude)
            cos_lon = math.cos(longitude)
            dx = cos_lat * sin_lon
            dy = sin_lat
            dz = cos_lat * cos_lon
            # One texel step east (∂d/∂x) and south (∂d/∂y): the texel's extent on the sphere.
            ex = dx + step_longitude * cos_lat * cos_lon
            ez = dz - step_longitude * cos_lat * sin_lon
            sx = dx + step_latitude * sin_lat * sin_lon
            sy = dy - step_latitude * cos_lat
            sz = dz + step_latitude * sin_lat * cos_lon
            total = 0.0
            red = 0.0
            green = 0.0
            blue = 0.0
            for cam in range(cameras):
                rotation = rotations[cam]
                intr = intrinsics[cam]
                u, v, ok = project_scalar(rotation, intr, dx, dy, dz)
                if not ok:
                    continue
                w0 = intr[5]
                h0 = intr[6]
                if u < 0.0 or u > w0 or v < 0.0 or v > h0:
                    continue
                # Feathering: the distance to the nearest border, so seams fade over the overlap.
                weight = 1.0
                if feather:
                    weight = min(min(u, w0 - u), min(v, h0 - v))
                    if weight <= 0.0:
                        continue
                # Mip level from the longer texel step in the image (isotropic footprint).
                length = max(_footprint(rotation, intr, u, v, ex, dy, ez), _footprint(rotation, intr, u, v, sx, sy, sz))
                lod = 0.0
                if length > 1.0:
                    lod = max(0.0, math.log2(length) - LOD_BIAS)
                top = levels[cam] - 1
                if lod >= top:
                    k = top
                    t = 0.0
                else:
                    k = int(lod)
                    t = lod - k
                sample_r = 0.0
                sample_g = 0.0
                sample_b = 0.0
                for step in range(2):
                    share = 1.0 - t if step == 0 else t
                    if share <= 0.0:
                        continue
                    level = k + step
                    wk = widths[cam, level]
                    hk = heights[cam, level]
                    # Level-k coordinates (full extents map onto each other), integer-centred.
                    x = u * (wk / w0) - 0.5
                    y = v * (hk / h0) - 0.5
                    off = offsets[cam, level]
                    sample_r += share * _bilinear_clamped(data, off, wk, hk, x, y, 0)
                    sample_g += share * _bilinear_clamped(data, off, wk, hk, x, y, 1)
                    sample_b += share * _bilinear_clamped(data, off, wk, hk, x, y, 2)
                scale = weight * gains[cam]
                red += scale * sample_r
                green += scale * sample_g
                blue += scale * sample_b
                total += weight
            out_row = j - row0
            if total > 0.0:
                panorama[out_row, i, 0] = red / total
                panorama[out_row, i, 1] = green / total
                panorama[out_row, i, 2] = blue / total
            else:
                panorama[out_row, i, 0] = background[0]
                panorama[out_row, i, 1] = background[1]
                panorama[out_row, i, 2] = background[2]
            coverage[out_row, i] = min(1.0, total)

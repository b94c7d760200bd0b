"""The compiled stitching loops: equirect texel → direction → camera → filtered sample → blend.

One inverse map, like the renderer's (:mod:`terrell.render.loop`), and the same sampling engine
(:mod:`terrell.sampling.kernels`, clamp addressing). For each output texel of the equirect panorama
the loop takes its view direction d and the texel's extent on the sphere from
:func:`terrell.projections.equirect.equirect_differential_scalar` (docs/design.md §2, pixel centres at
+0.5), and for every camera of the rig

1. projects d into the camera's image (:func:`terrell.projections.pinhole.pinhole_project_scalar`:
   pinhole + OpenCV radial model), skipping directions behind the camera or where the radial model
   folds back;
2. measures the texel's footprint in the image: the projections of d + ∂d/∂x and d + ∂d/∂y give how
   many camera pixels one texel spans, and the mip level is log2 of the longer of the two steps, less
   :data:`LOD_BIAS` (isotropic, as OpenGL's ``textureLod``);
3. samples the camera's mip pyramid trilinearly (:func:`terrell.sampling.kernels.sample_image_trilinear`),
   so a panorama coarser than the photos does not alias;
4. weights the sample by its distance in pixels to the nearest image border (feathering; or 1) and by
   the camera's exposure gain.

The texel is Σ wᵢ·gᵢ·cᵢ / Σ wᵢ, the background where Σ w = 0, and its coverage min(1, Σ w).

A cube map is a rig of six 90° cameras whose images tile the sphere: :func:`cube_rows` looks each
texel up in the one face that sees it (:func:`terrell.projections.cubemap.cube_face_scalar`), with the
same footprint rule.
"""

from __future__ import annotations

import math

import numba

from terrell.jit import INTERNAL, LOOP
from terrell.projections.cubemap import cube_face_scalar
from terrell.projections.equirect import equirect_differential_scalar
from terrell.projections.pinhole import pinhole_project_scalar
from terrell.sampling.kernels import sample_image_trilinear

__all__ = ["stitch_rows", "cube_rows", "LOD_BIAS"]

#: Levels subtracted from log2(footprint). A bilinear tap at level k spreads over about 2^(k+1) level-0
#: pixels (a 2^k box under a tent two texels wide), so level log2(footprint) − 1 already averages over
#: the footprint; without the bias the stitch is twice as blurred. Measured on six 90° views of the
#: summit against the area-downscaled original, for footprints of 1.6–12.6 camera pixels per texel:
#: PSNR 38.6–41.8 dB with the bias, 32.9–33.8 dB without, 25.1–43.1 dB with no mip filtering at all.
LOD_BIAS = 1.0


@numba.njit(**INTERNAL)
def _footprint(rotation, intrinsics, u, v, ex, ey, ez):
    """Length in level-0 pixels of the image step made by the direction step (ex, ey, ez); 0 if invalid."""
    u1, v1, ok = pinhole_project_scalar(rotation, intrinsics, ex, ey, ez)
    if not ok:
        return 0.0
    return math.hypot(u1 - u, v1 - v)


@numba.njit(**INTERNAL)
def _filtered_sample(texture, image, rotation, intrinsics, u, v, dx, dy, dz, ex, ey, ez, sx, sy, sz):
    """Camera ``image``'s trilinear sample at its image point (u, v) of direction d, at the mip level
    of the texel's footprint (d + ∂d/∂x, d + ∂d/∂y projected into the image)."""
    length = max(
        _footprint(rotation, intrinsics, u, v, dx + ex, dy + ey, dz + ez),
        _footprint(rotation, intrinsics, u, v, dx + sx, dy + sy, dz + sz),
    )
    lod = 0.0
    if length > 1.0:
        lod = max(0.0, math.log2(length) - LOD_BIAS)
    return sample_image_trilinear(texture, image, u, v, lod)


@numba.njit(**LOOP)
def stitch_rows(
    first_row, last_row, cameras, rotations, intrinsics, feather, texture, gains, background, panorama, coverage
):
    """Stitch the ``cameras`` (indices into the rig) into rows ``first_row`` … ``last_row − 1`` of the
    equirect ``panorama`` (H, 2H, 3) and its ``coverage`` (H, 2H) (method: module docstring). The GIL
    is released: :func:`terrell.jit.run_tiles` runs row ranges on threads.

    ``rotations`` (n, 3, 3) and ``intrinsics`` (n, 7) describe the rig's cameras; ``texture`` is the
    clamp-addressed :attr:`~terrell.sampling.mipmap.MipPyramid.texture` of their images (image i is
    camera i); ``gains`` (n,) multiply each camera's samples.
    """
    height, width = coverage.shape
    for j in range(first_row, last_row):
        for i in range(width):
            dx, dy, dz, ex, ey, ez, sx, sy, sz = equirect_differential_scalar(i + 0.5, j + 0.5, width, height)
            total = 0.0
            red = 0.0
            green = 0.0
            blue = 0.0
            for n in range(cameras.shape[0]):
                cam = cameras[n]
                rotation = rotations[cam]
                intr = intrinsics[cam]
                u, v, ok = pinhole_project_scalar(rotation, intr, dx, dy, dz)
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
                r, g, b = _filtered_sample(texture, cam, rotation, intr, u, v, dx, dy, dz, ex, ey, ez, sx, sy, sz)
                scale = weight * gains[cam]
                red += scale * r
                green += scale * g
                blue += scale * b
                total += weight
            if total > 0.0:
                panorama[j, i, 0] = red / total
                panorama[j, i, 1] = green / total
                panorama[j, i, 2] = blue / total
            else:
                panorama[j, i, 0] = background[0]
                panorama[j, i, 1] = background[1]
                panorama[j, i, 2] = background[2]
            coverage[j, i] = min(1.0, total)


@numba.njit(**LOOP)
def cube_rows(first_row, last_row, rotations, intrinsics, texture, panorama):
    """Resample a cube map into rows ``first_row`` … ``last_row − 1`` of the equirect ``panorama``
    (H, 2H, 3): each texel from the face that sees it (GIL released, as :func:`stitch_rows`).
    ``rotations``/``intrinsics`` are the six face cameras', ``texture`` the clamp-addressed texture of
    the faces in :data:`~terrell.projections.cubemap.CUBE_FACE_ORDER`."""
    _cube_rows(first_row, last_row, rotations, intrinsics, texture, panorama, 0, panorama.shape[0])


@numba.njit(**LOOP)
def cube_band_rows(first_row, last_row, rotations, intrinsics, texture, band, top, height):
    """:func:`cube_rows` into a band of rows: ``band`` (n, 2·height, 3) holds rows ``top`` … ``top + n − 1``
    of the equirect panorama of ``height`` rows; rows ``first_row`` … ``last_row − 1`` of the band are
    made (a panorama too large to hold is converted a band at a time, from regions of the faces)."""
    _cube_rows(first_row, last_row, rotations, intrinsics, texture, band, top, height)


@numba.njit(**LOOP)
def cube_band_extents(top, bottom, height, rotations, intrinsics, extents):
    """Per face, the least and greatest pixel coordinates (u_min, v_min, u_max, v_max) that rows ``top`` …
    ``bottom − 1`` of the equirect panorama of ``height`` rows look up in it (``extents`` (6, 4), filled;
    a face no row sees keeps u_min > u_max)."""
    width = 2 * height
    for f in range(6):
        extents[f, 0] = extents[f, 1] = math.inf
        extents[f, 2] = extents[f, 3] = -math.inf
    for j in range(top, bottom):
        for i in range(width):
            dx, dy, dz, ex, ey, ez, sx, sy, sz = equirect_differential_scalar(i + 0.5, j + 0.5, width, height)
            face = cube_face_scalar(dx, dy, dz)
            u, v, _ = pinhole_project_scalar(rotations[face], intrinsics[face], dx, dy, dz)
            extents[face, 0] = min(extents[face, 0], u)
            extents[face, 1] = min(extents[face, 1], v)
            extents[face, 2] = max(extents[face, 2], u)
            extents[face, 3] = max(extents[face, 3], v)


@numba.njit(**INTERNAL)
def _cube_rows(first_row, last_row, rotations, intrinsics, texture, panorama, top, height):
    """Rows ``first_row`` … ``last_row − 1`` of ``panorama``, rows ``top`` + those of an equirect of ``height`` rows."""
    width = panorama.shape[1]
    for j in range(first_row, last_row):
        for i in range(width):
            dx, dy, dz, ex, ey, ez, sx, sy, sz = equirect_differential_scalar(i + 0.5, top + j + 0.5, width, height)
            face = cube_face_scalar(dx, dy, dz)
            rotation = rotations[face]
            intr = intrinsics[face]
            # In front of the face by construction; a point a rounding error past its edge is clamped.
            u, v, _ = pinhole_project_scalar(rotation, intr, dx, dy, dz)
            r, g, b = _filtered_sample(texture, face, rotation, intr, u, v, dx, dy, dz, ex, ey, ez, sx, sy, sz)
            panorama[j, i, 0] = r
            panorama[j, i, 1] = g
            panorama[j, i, 2] = b

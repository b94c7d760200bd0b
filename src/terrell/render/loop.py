"""The fused render loop: one compiled, multi-threaded pass over output pixels.

For every output pixel (and every supersample in it) the loop runs the whole inverse map of the
image-based method (Weiskopf, Kobras & Ruder 2000, §4):

    pixel → camera ray → observer-frame view direction d' (camera orientation)
          → object-frame view direction d (aberration, docs/design.md §3)
          → panorama lookup at d, filtered by the pixel's footprint (mip pyramid)
          → colour change of the spectral model at D (Doppler shift, :mod:`terrell.colour.kernels`)
          → radiance factor D^power (searchlight: power = −4 on wavelength-integrated radiance)
          → gamut mapping (shifted spectral colours) → exposure → tone map → sRGB encoding

with no full-size temporaries. The footprint comes from the aberration map itself: the camera ray's
derivatives along the image axes, carried through the orientation and the exact Jacobian of the
aberration, then turned into level-0 texel derivatives with the Jacobian of the equirect mapping
(the analytic counterpart of GPU screen-space derivatives, with no extra map evaluations).
"""

from __future__ import annotations

import math
import types

import numba

from terrell.colour.kernels import gamut_map_scalar, log_scalar
from terrell.colour.shift_stage import (
    no_preparation,
    planck_colour,
    prepare_colour_row,
    shift_prepared_scalar,
    unchanged_colour,
)
from terrell.colour.transfer import srgb8_encode_scalar
from terrell.constants import REC709_LUMA
from terrell.jit import INTERNAL, LOOP, UNCOUNTED_LOOP
from terrell.options import (
    COLOUR_CODES,
    RADIANCE_POWER,
    SAMPLING_ANISOTROPIC,
    SAMPLING_BILINEAR,
    SAMPLING_LANCZOS,
    SAMPLING_TRILINEAR,
    TONEMAP_ACES,
    TONEMAP_CLIP,
    TONEMAP_REINHARD,
)
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_differential_scalar, rest_direction_scalar
from terrell.projections.camera import (
    PERSPECTIVE_CODE,
    camera_ray_differential_scalar,
    camera_ray_scalar,
    perspective_ray_differential_scalar,
)
from terrell.projections.equirect import atan2_scalar, direction_to_equirect_scalar
from terrell.render.apex import MAX_APEX_SUPERSAMPLE, SAMPLES_PER_SCALE
from terrell.sampling.kernels import (
    anisotropic_footprint,
    anisotropic_taps,
    magnified_taps,
    sample_bilinear,
    sample_trilinear,
)

__all__ = [
    "render_kernel",
    "render_colour_kernel",
    "render_planck_kernel",
    "MAGNIFYING_KERNELS",
    "scratch_shape",
    "tile_count",
    "encode_kernel",
    "gamut_map_kernel",
    "ACES_INPUT",
    "ACES_OUTPUT",
    "ACES_CURVE",
]

#: Rec.709 luminance weights of linear sRGB (the Y row of the sRGB → XYZ matrix).
_LUMA_R, _LUMA_G, _LUMA_B = REC709_LUMA

#: The searchlight's power of D on wavelength-integrated radiance (L' = D⁻⁴ L).
_SEARCHLIGHT_POWER = RADIANCE_POWER["searchlight"]

#: The colour code of no colour shift (terrell.options.COLOUR_CODES).
_COLOUR_NONE = COLOUR_CODES["none"]

#: Lower bound of cos(latitude) in the equirect Jacobian: keeps the longitude derivative finite at
#: the exact pole, where the footprint covers whole rows anyway.
_MIN_COS_LATITUDE = 1e-9

#: Side of the square pixel tiles the threads work on.
_TILE = 16

#: Values the row pass (:func:`_footprint_row`) keeps per sample: u0, v0, P_max, taps, axis_u, axis_v,
#: step_u, step_v, D (fields 0–8); per pixel, the sums r, g, b of its samples (9–11); each sample's
#: image x (12), ln D (13), filtered colour r, g, b (14–16), the colour stage's first steps
#: (17–21, :func:`~terrell.colour.shift_stage.prepare_colour_row`) and the taps' mip level (22).
_ROW_FIELDS = 23


def tile_count(width: int, height: int) -> int:
    """Number of tiles of an image of ``width`` × ``height`` pixels."""
    return ((width + _TILE - 1) // _TILE) * ((height + _TILE - 1) // _TILE)


@numba.njit(**INTERNAL)
def _rotate(rot, x, y, z):
    # Camera → world (observer frame): the camera orientation.
    return (
        rot[0, 0] * x + rot[0, 1] * y + rot[0, 2] * z,
        rot[1, 0] * x + rot[1, 1] * y + rot[1, 2] * z,
        rot[2, 0] * x + rot[2, 1] * y + rot[2, 2] * z,
    )


@numba.njit(**INTERNAL)
def _texel_derivative(dx, dy, dz, ex, ey, ez, inv_cos_latitude, u_per_radian, v_per_radian):
    """Level-0 texel change (du, dv) for a small change e of the unit object-frame direction d."""
    # dλ = (z dx − x dz)/(x² + z²), dφ = dy / cos φ; U = W(λ+π)/2π, V = H(π/2 − φ)/π. The caller's
    # 1/cos φ replaces three divisions per sample by multiplications.
    du = u_per_radian * (dz * ex - dx * ez) * (inv_cos_latitude * inv_cos_latitude)
    dv = -v_per_radian * ey * inv_cos_latitude
    return du, dv


# The colour stage the loop below calls, as two globals (here: no colour shift). Each kernel at the end
# of the module is the same code compiled with a pair of its own (_compiled_loop): one body, and each
# kernel a single compiled function with everything per sample inlined into it by LLVM, no level in
# between whose module LLVM would optimise and emit once more (~2 s of every first compile a level).
_colour_stage = unchanged_colour
_colour_prepare = no_preparation
# Whether the loop samples the tiles near the apex more finely (terrell.render.apex): only the
# temperature kernel does (the others' branch is compiled away, and their compile stays as it was).
_refines_apex = False
# Whether the loop holds the magnification filters (bicubic, lanczos): only the kernels compiled for
# them do. Their 4×4 and 6×6 taps for every texel format, unrolled, doubled the first image's compile
# (16 → 28 s on 2 cores, measured); a loop without them samples those modes as anisotropic.
_magnifies = False


def _render_tiles(
    first_tile,
    last_tile,
    scratch,
    texture,
    projection_code,
    camera,
    rot,
    motion,
    gamma,
    radiance_power,
    colour_code,
    dominant,
    matrices,
    chroma,
    table_params,
    keep_luminance,
    gamut,
    exposure_scale,
    sampling_code,
    max_aniso,
    supersample,
    apex_scale,
    apex_reach,
    tonemap_code,
    encode,
    accumulate,
    thresholds,
    start_codes,
    out_linear,
    out_srgb,
):
    """Render tiles ``first_tile`` … ``last_tile − 1`` (of :func:`tile_count`, row by row): the view of
    the panorama ``texture`` (:attr:`~terrell.sampling.mipmap.MipPyramid.texture`) into ``out_linear``
    (float32, linear, exposure applied; added to it if ``accumulate``) or, if ``encode``, ``out_srgb``
    (uint8 sRGB after tone mapping). Both are (H, W, 3); the unused one may be empty. ``camera`` is the
    projection's intrinsics (f_x, f_y, p_x, p_y) in pixels (:func:`~terrell.projections.camera.camera_intrinsics`;
    equirect ignores them). ``scratch`` is
    the call's own (:func:`scratch_shape`). ``colour_code`` … ``table_params`` are a
    :class:`~terrell.colour.shift_tables.ColourShift`'s arguments; ``keep_luminance`` rescales each shifted
    sample to its luminance at rest (the colour change alone); ``gamut`` maps each sample into the
    sRGB gamut. In the temperature kernel, tiles that may look within ``apex_reach`` (radians) of the
    direction of motion are sampled finely enough for a radiance that changes over the angle
    ``apex_scale`` there (:mod:`terrell.render.apex`; an ``apex_scale`` of 0 refines none). Pixels that
    see nothing (outside a fisheye circle) are black.

    The GIL is released: threads render disjoint tile ranges of one image at once
    (:func:`terrell.jit.run_tiles`). No reference counts (the arrays are the caller's, the scratch
    row too), so none are taken per sample or per tile.
    """
    if encode:
        height, width = out_srgb.shape[0], out_srgb.shape[1]
    else:
        height, width = out_linear.shape[0], out_linear.shape[1]
    # The motion as its unit direction n, the speed β and 1 − β (exact; physics/kernels.py).
    heading_x, heading_y, heading_z, speed, one_minus_speed = motion[0], motion[1], motion[2], motion[3], motion[4]
    # Level 0's size and texels per radian, once per frame rather than per sample.
    width0 = texture[7][0]
    height0 = texture[8][0]
    u_per_radian = width0 / (2.0 * math.pi)
    v_per_radian = height0 / math.pi
    # The perspective row pass's camera: f_x, the pixels' aspect f_x/f_y (1 for square pixels, where the
    # rays are exactly the symmetric form's) and the principal point, divided once per frame.
    focal_x, y_scale, centre_x, centre_y = camera[0], camera[0] / camera[1], camera[2], camera[3]
    # Square tiles rather than whole rows: neighbouring pixels read neighbouring texels, so a tile's
    # lookups stay in cache (the panorama's level 0 is far larger than any cache).
    tiles_x = (width + _TILE - 1) // _TILE
    for tile in range(first_tile, last_tile):
        tile_j = tile // tiles_x
        tile_i = tile - tile_j * tiles_x
        i_first = tile_i * _TILE
        i_last = min(width, (tile_i + 1) * _TILE)
        j_first = tile_j * _TILE
        j_last = min(height, (tile_j + 1) * _TILE)
        tile_i_first, tile_i_last, tile_j_first = i_first, i_last, j_first
        # A tile near the apex at high rapidity, where D changes within a pixel, is rendered a pixel at
        # a time, each with enough samples for its mean (terrell.render.apex); any other in one block.
        blocks = 1
        if _refines_apex and apex_scale > 0.0:
            if (
                _apex_samples(
                    projection_code,
                    i_first,
                    i_last,
                    j_first,
                    j_last,
                    width,
                    height,
                    camera,
                    rot,
                    heading_x,
                    heading_y,
                    heading_z,
                    apex_scale,
                    apex_reach,
                    supersample,
                )
                > supersample
            ):
                blocks = (i_last - i_first) * (j_last - j_first)
        for block in range(blocks):
            n = supersample
            if blocks > 1:
                i_first = tile_i_first + block % (tile_i_last - tile_i_first)
                j_first = tile_j_first + block // (tile_i_last - tile_i_first)
                i_last = i_first + 1
                j_last = j_first + 1
                n = _apex_samples(
                    projection_code,
                    i_first,
                    i_last,
                    j_first,
                    j_last,
                    width,
                    height,
                    camera,
                    rot,
                    heading_x,
                    heading_y,
                    heading_z,
                    apex_scale,
                    apex_reach,
                    supersample,
                )
            spacing = 1.0 / n  # sample spacing in pixels: the footprint of one sample
            inv_samples = 1.0 / (n * n)
            # Each row of the tile in three passes: first the geometry of all its samples (the ray, the
            # aberration, D and ln D, the equirect coordinates and the footprint) into the scratch row,
            # vectorised for perspective views (_footprint_row), sample by sample for the others
            # (_geometry_row); then the lookups; then the colour stage and the sums. One copy of the last two
            # passes serves every projection, so the loop compiles them once. The colour stage is a loop of
            # its own because its work per sample is a long chain of dependent steps (a table index, its
            # reads, the next index): in a short loop body the processor overlaps several samples' chains,
            # which it cannot do behind the lookups (measured: full colour 10–25 % faster); for the same
            # reason the nonlinear stages' first steps run before it, each over the whole row (the first,
            # arithmetic alone, vectorised).
            count = (i_last - i_first) * n
            # The samples' x, in the order the pixels' samples are summed (sy, then sx).
            for i in range(i_last - i_first):
                for sx in range(n):
                    scratch[12, i * n + sx] = i_first + i + (sx + 0.5) * spacing
            for j in range(j_first, j_last):
                for i in range(i_last - i_first):
                    scratch[9, i] = 0.0
                    scratch[10, i] = 0.0
                    scratch[11, i] = 0.0
                for sy in range(n):
                    y = j + (sy + 0.5) * spacing
                    if projection_code == PERSPECTIVE_CODE:
                        _footprint_row(
                            scratch,
                            count,
                            spacing,
                            y,
                            width0,
                            height0,
                            u_per_radian,
                            v_per_radian,
                            focal_x,
                            y_scale,
                            centre_x,
                            centre_y,
                            rot,
                            heading_x,
                            heading_y,
                            heading_z,
                            speed,
                            one_minus_speed,
                            gamma,
                            max_aniso,
                        )
                    else:
                        _geometry_row(
                            scratch,
                            count,
                            projection_code,
                            sampling_code,
                            spacing,
                            y,
                            width0,
                            height0,
                            u_per_radian,
                            v_per_radian,
                            width,
                            height,
                            camera,
                            rot,
                            heading_x,
                            heading_y,
                            heading_z,
                            speed,
                            one_minus_speed,
                            gamma,
                            max_aniso,
                        )
                    for k in range(count):
                        if scratch[3, k] == 0.0:
                            # No taps: the camera sees nothing there (outside a fisheye circle).
                            sr = sg = sb = 0.0
                        elif sampling_code == SAMPLING_ANISOTROPIC or (
                            sampling_code > SAMPLING_ANISOTROPIC and not (_magnifies and scratch[2, k] <= 1.0)
                        ):
                            # Anisotropic; and bicubic's and lanczos's (the codes above it) where the
                            # footprint is more than a texel (sampling/kernels.py anisotropic_magnified_taps;
                            # one call site of the taps in the loop: a second would compile them twice).
                            sr, sg, sb = anisotropic_taps(
                                texture,
                                scratch[0, k],
                                scratch[1, k],
                                scratch[2, k],
                                scratch[3, k],
                                scratch[22, k],
                                scratch[4, k],
                                scratch[5, k],
                                scratch[6, k],
                                scratch[7, k],
                            )
                        elif sampling_code == SAMPLING_TRILINEAR:
                            # Trilinear at the longer axis (P_max is the larger footprint_length).
                            p = scratch[2, k]
                            sr, sg, sb = sample_trilinear(
                                texture, scratch[0, k], scratch[1, k], math.log2(p) if p > 1.0 else 0.0
                            )
                        elif sampling_code == SAMPLING_BILINEAR:
                            sr, sg, sb = sample_bilinear(texture, scratch[0, k], scratch[1, k])
                        elif _magnifies:
                            # bicubic or lanczos where the footprint is at most a texel: their kernel at level 0.
                            sr, sg, sb = magnified_taps(
                                texture,
                                scratch[0, k],
                                scratch[1, k],
                                scratch[6, k],
                                scratch[7, k],
                                sampling_code == SAMPLING_LANCZOS,
                            )
                        else:
                            # Not reached: without the filters, the codes above anisotropic's are anisotropic.
                            sr = sg = sb = 0.0
                        scratch[14, k] = sr
                        scratch[15, k] = sg
                        scratch[16, k] = sb
                    _colour_prepare(
                        count,
                        scratch[14],
                        scratch[15],
                        scratch[16],
                        scratch[13],
                        colour_code,
                        dominant,
                        chroma,
                        table_params,
                        scratch[17],
                        scratch[18],
                        scratch[19],
                        scratch[20],
                        scratch[21],
                    )
                    for k in range(count):
                        sr, sg, sb = _shade(
                            scratch[14, k],
                            scratch[15, k],
                            scratch[16, k],
                            scratch[17, k],
                            scratch[18, k],
                            scratch[19, k],
                            scratch[20, k],
                            scratch[21, k],
                            scratch[8, k],
                            scratch[13, k],
                            _colour_stage,
                            colour_code,
                            dominant,
                            matrices,
                            chroma,
                            table_params,
                            keep_luminance,
                            radiance_power,
                            gamut,
                        )
                        # k // n without a division: the pixels' samples are n consecutive entries.
                        i = k // n if n > 1 else k
                        scratch[9, i] += sr
                        scratch[10, i] += sg
                        scratch[11, i] += sb
                for i in range(i_first, i_last):
                    _store(
                        scratch[9, i - i_first],
                        scratch[10, i - i_first],
                        scratch[11, i - i_first],
                        j,
                        i,
                        exposure_scale * inv_samples,
                        tonemap_code,
                        encode,
                        accumulate,
                        thresholds,
                        start_codes,
                        out_linear,
                        out_srgb,
                    )


@numba.njit(**INTERNAL)
def _apex_samples(projection_code, x0, x1, y0, y1, width, height, camera, rot, nx, ny, nz, scale, reach, supersample):
    """Samples per pixel side for the image rectangle [x0, x1] × [y0, y1] (:mod:`terrell.render.apex`):
    ``supersample`` unless it may see within the angle ``reach`` of the world direction n (its centre's
    angle to n, less its angular radius about its centre, its widest corner, is within ``reach``);
    then enough for samples ``scale`` / SAMPLES_PER_SCALE apart (its pixels' angle taken as its
    diagonal's share), at most MAX_APEX_SUPERSAMPLE. A rectangle with no valid centre (outside a
    fisheye circle) is measured from its first valid corner; one that sees nothing is not refined. The
    rays are the camera's own (``camera`` = (f_x, f_y, p_x, p_y), any frustum), so the angles are too."""
    ax, ay, az, seen = camera_ray_scalar(projection_code, 0.5 * (x0 + x1), 0.5 * (y0 + y1), width, height, camera)
    spread = 0.0
    for corner in range(4):
        bx, by, bz, ok = camera_ray_scalar(
            projection_code, x0 if corner % 2 == 0 else x1, y0 if corner < 2 else y1, width, height, camera
        )
        if not ok:
            continue
        if not seen:
            ax, ay, az, seen = bx, by, bz, True
        spread = max(spread, _angle(ax, ay, az, bx, by, bz))
    if not seen:
        return supersample
    wx, wy, wz = _rotate(rot, ax, ay, az)
    if _angle(wx, wy, wz, nx, ny, nz) - spread > reach:
        return supersample
    pixel_angle = 2.0 * spread / math.sqrt((x1 - x0) ** 2 + (y1 - y0) ** 2)
    needed = math.ceil(SAMPLES_PER_SCALE * pixel_angle / scale)
    return max(supersample, min(MAX_APEX_SUPERSAMPLE, needed))


@numba.njit(**INTERNAL)
def _angle(ax, ay, az, bx, by, bz):
    """The angle between unit vectors a and b, radians, accurate at any size (atan2 of |a × b| and a·b)."""
    cx = ay * bz - az * by
    cy = az * bx - ax * bz
    cz = ax * by - ay * bx
    return math.atan2(math.sqrt(cx * cx + cy * cy + cz * cz), ax * bx + ay * by + az * bz)


@numba.njit(**INTERNAL)
def _shade(
    sr,
    sg,
    sb,
    p0,
    p1,
    p2,
    p3,
    p4,
    doppler,
    log_doppler,
    colour_stage,
    colour_code,
    dominant,
    matrices,
    chroma,
    table_params,
    keep_luminance,
    radiance_power,
    gamut,
):
    """One sample's object-frame radiance as seen (the colour stage's first steps, D and ln D given):
    colour shift, searchlight, gamut mapping."""
    if colour_code != _COLOUR_NONE:
        rest_luminance = _LUMA_R * sr + _LUMA_G * sg + _LUMA_B * sb
        # Doppler shift of the reconstructed spectrum (times D⁴: no searchlight yet).
        sr, sg, sb = colour_stage(
            sr, sg, sb, p0, p1, p2, p3, p4, doppler, log_doppler, colour_code, dominant, matrices, chroma, table_params
        )
        if keep_luminance:
            # Colour alone: the shifted colour at the luminance it had at rest.
            seen = _LUMA_R * sr + _LUMA_G * sg + _LUMA_B * sb
            k = rest_luminance / seen if seen > 0.0 else 0.0
            sr *= k
            sg *= k
            sb *= k
    if radiance_power != 0:
        # Searchlight: L' = D^power L (power −4 for wavelength-integrated radiance).
        if radiance_power == _SEARCHLIGHT_POWER:
            # The power every searchlight view uses, unrolled (the same products as numba's ** makes):
            # ** loops over the exponent's bits and tests the reciprocal for a zero base, ~1 ns a
            # sample (~5 % of a colour pass).
            square = doppler * doppler
            factor = 1.0 / (square * square)
        else:
            factor = doppler**radiance_power
        sr *= factor
        sg *= factor
        sb *= factor
    if gamut:
        sr, sg, sb = gamut_map_scalar(sr, sg, sb)
    return sr, sg, sb


@numba.njit(**INTERNAL)
def _store(r, g, b, j, i, scale, tonemap_code, encode, accumulate, thresholds, start_codes, out_linear, out_srgb):
    """A pixel's sum of samples, times ``scale``, into the output: added, stored linear, or encoded."""
    r *= scale
    g *= scale
    b *= scale
    if accumulate:
        out_linear[j, i, 0] += r
        out_linear[j, i, 1] += g
        out_linear[j, i, 2] += b
        return
    if not encode:
        out_linear[j, i, 0] = r
        out_linear[j, i, 1] = g
        out_linear[j, i, 2] = b
        return
    r, g, b = _tonemap(r, g, b, tonemap_code)
    out_srgb[j, i, 0] = srgb8_encode_scalar(r, thresholds, start_codes)
    out_srgb[j, i, 1] = srgb8_encode_scalar(g, thresholds, start_codes)
    out_srgb[j, i, 2] = srgb8_encode_scalar(b, thresholds, start_codes)


@numba.njit(**INTERNAL)
def _footprint_row(
    scratch,
    count,
    spacing,
    y,
    width0,
    height0,
    u_per_radian,
    v_per_radian,
    focal_x,
    y_scale,
    centre_x,
    centre_y,
    rot,
    heading_x,
    heading_y,
    heading_z,
    speed,
    one_minus_speed,
    gamma,
    max_aniso,
):
    """What :func:`_geometry_row` does, for ``count`` samples of one row of a perspective
    view (image points (scratch[12, k], y), one sample ``spacing`` apart), into scratch[:9, k],
    scratch[13, k] and scratch[22, k]: u0, v0, the anisotropic footprint
    (:func:`~terrell.sampling.kernels.anisotropic_footprint`), D and ln D. The camera is f_x,
    ``y_scale`` = f_x/f_y and the principal point (centre_x, centre_y)
    (:func:`~terrell.projections.camera.perspective_ray_differential_scalar`).

    The same arithmetic as :func:`_geometry_row`, but with no branches (selects) and
    no calls (the latitude is atan2(y, √(x² + z²)) rather than libm's asin, ln D is
    :func:`~terrell.colour.kernels.log_scalar` rather than libm's log), writing a structure of
    arrays: LLVM vectorises it (8 samples per AVX-512 instruction), which makes the anisotropic view
    ~1.8× faster than computing the same values sample by sample between the lookups.
    """
    r00, r01, r02 = rot[0, 0], rot[0, 1], rot[0, 2]
    r10, r11, r12 = rot[1, 0], rot[1, 1], rot[1, 2]
    r20, r21, r22 = rot[2, 0], rot[2, 1], rot[2, 2]
    u_scale = width0 / (2.0 * math.pi)
    v_scale = height0 / math.pi
    for k in range(count):
        cx, cy, cz, _, ax, ay, az, bx, by, bz = perspective_ray_differential_scalar(
            scratch[12, k], y, focal_x, y_scale, centre_x, centre_y
        )
        ox = r00 * cx + r01 * cy + r02 * cz
        oy = r10 * cx + r11 * cy + r12 * cz
        oz = r20 * cx + r21 * cy + r22 * cz
        dx, dy, dz = rest_direction_scalar(ox, oy, oz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma)
        doppler = doppler_factor_scalar(ox, oy, oz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma)
        rho = math.sqrt(dx * dx + dz * dz)
        u0 = (atan2_scalar(dx, dz) + math.pi) * u_scale
        v0 = (0.5 * math.pi - atan2_scalar(dy, rho)) * v_scale
        # The footprint, as in _geometry_row (one sample spacing each way).
        ax, ay, az = ax * spacing, ay * spacing, az * spacing
        bx, by, bz = bx * spacing, by * spacing, bz * spacing
        eax = r00 * ax + r01 * ay + r02 * az
        eay = r10 * ax + r11 * ay + r12 * az
        eaz = r20 * ax + r21 * ay + r22 * az
        ebx = r00 * bx + r01 * by + r02 * bz
        eby = r10 * bx + r11 * by + r12 * bz
        ebz = r20 * bx + r21 * by + r22 * bz
        eax, eay, eaz = rest_direction_differential_scalar(
            ox, oy, oz, dx, dy, dz, eax, eay, eaz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma
        )
        ebx, eby, ebz = rest_direction_differential_scalar(
            ox, oy, oz, dx, dy, dz, ebx, eby, ebz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma
        )
        cos_latitude = max(rho, _MIN_COS_LATITUDE)
        inv_cos_latitude = 1.0 / cos_latitude
        dudx, dvdx = _texel_derivative(dx, dy, dz, eax, eay, eaz, inv_cos_latitude, u_per_radian, v_per_radian)
        dudy, dvdy = _texel_derivative(dx, dy, dz, ebx, eby, ebz, inv_cos_latitude, u_per_radian, v_per_radian)
        scratch[0, k] = u0
        scratch[1, k] = v0
        scratch[8, k] = doppler
        scratch[13, k] = log_scalar(doppler)
        _store_footprint(scratch, k, dudx, dvdx, dudy, dvdy, cos_latitude, width0, height0, max_aniso)


@numba.njit(**LOOP)
def encode_kernel(first_row, last_row, linear, exposure_scale, tonemap_code, gamut, thresholds, start_codes, out_srgb):
    """Exposure, tone map and 8-bit sRGB encoding of rows ``first_row`` … ``last_row − 1`` of a linear image
    (for images rendered linear first; :func:`terrell.jit.run_tiles` runs it over the rows)."""
    width = linear.shape[1]
    for j in range(first_row, last_row):
        for i in range(width):
            r = linear[j, i, 0] * exposure_scale
            g = linear[j, i, 1] * exposure_scale
            b = linear[j, i, 2] * exposure_scale
            if gamut:
                r, g, b = gamut_map_scalar(r, g, b)
            r, g, b = _tonemap(r, g, b, tonemap_code)
            out_srgb[j, i, 0] = srgb8_encode_scalar(r, thresholds, start_codes)
            out_srgb[j, i, 1] = srgb8_encode_scalar(g, thresholds, start_codes)
            out_srgb[j, i, 2] = srgb8_encode_scalar(b, thresholds, start_codes)


@numba.njit(**LOOP)
def gamut_map_kernel(first_row, last_row, linear):
    """Gamut-map rows ``first_row`` … ``last_row − 1`` of a linear (H, W, 3) float32 image in place (after
    spectral bands were accumulated; :func:`terrell.jit.run_tiles` runs it over the rows)."""
    width = linear.shape[1]
    for j in range(first_row, last_row):
        for i in range(width):
            linear[j, i, 0], linear[j, i, 1], linear[j, i, 2] = gamut_map_scalar(
                linear[j, i, 0], linear[j, i, 1], linear[j, i, 2]
            )


#: ACES filmic curve, S. Hill's fit of the ACES reference rendering transform and sRGB output
#: transform (BakingLab, MIT licence): linear sRGB → ACES AP1-ish input matrix (rows), the rational fit
#: of RRT + ODT per channel, output matrix (rows) back to linear sRGB, clamp to [0, 1]. The viewer's
#: shader declares the same values (terrell.viewer.payloads).
ACES_INPUT = ((0.59719, 0.35458, 0.04823), (0.07600, 0.90834, 0.01566), (0.02840, 0.13383, 0.83777))
ACES_OUTPUT = ((1.60475, -0.53108, -0.07367), (-0.10208, 1.10813, -0.00605), (-0.00327, -0.07276, 1.07602))
#: The coefficients (a, b, c, d, e) of the fit's rational curve (v(v + a) − b) / (v(c·v + d) + e).
ACES_CURVE = (0.0245786, 0.000090537, 0.983729, 0.4329510, 0.238081)
_ACES_A, _ACES_B, _ACES_C, _ACES_D, _ACES_E = ACES_CURVE


@numba.njit(**INTERNAL)
def _aces_curve(v):
    return (v * (v + _ACES_A) - _ACES_B) / (v * (_ACES_C * v + _ACES_D) + _ACES_E)


#: Tone mappers saturate long before this; clamping to it keeps their squares finite (no inf/inf).
_TONEMAP_INPUT_LIMIT = 1e30


@numba.njit(**INTERNAL)
def _tonemap(r, g, b, tonemap_code):
    if tonemap_code != TONEMAP_CLIP:
        r = min(r, _TONEMAP_INPUT_LIMIT)
        g = min(g, _TONEMAP_INPUT_LIMIT)
        b = min(b, _TONEMAP_INPUT_LIMIT)
    if tonemap_code == TONEMAP_ACES:
        m = ACES_INPUT
        a0 = _aces_curve(m[0][0] * r + m[0][1] * g + m[0][2] * b)
        a1 = _aces_curve(m[1][0] * r + m[1][1] * g + m[1][2] * b)
        a2 = _aces_curve(m[2][0] * r + m[2][1] * g + m[2][2] * b)
        o = ACES_OUTPUT
        return (
            min(max(o[0][0] * a0 + o[0][1] * a1 + o[0][2] * a2, 0.0), 1.0),
            min(max(o[1][0] * a0 + o[1][1] * a1 + o[1][2] * a2, 0.0), 1.0),
            min(max(o[2][0] * a0 + o[2][1] * a1 + o[2][2] * a2, 0.0), 1.0),
        )
    if tonemap_code == TONEMAP_REINHARD:
        # Reinhard's global operator on luminance, L/(1+L), applied as a common scale so hue stays.
        luminance = _LUMA_R * r + _LUMA_G * g + _LUMA_B * b
        if luminance > 0.0:
            s = 1.0 / (1.0 + luminance)
            r *= s
            g *= s
            b *= s
    return r, g, b


#: Inlined (like the samplers it calls) so the arrays it is handed are not reference-counted once per
#: sample: those atomic counts on one shared counter cost both threads several per cent.
@numba.njit(**INTERNAL)
def _geometry_row(
    scratch,
    count,
    projection_code,
    sampling_code,
    spacing,
    y,
    width0,
    height0,
    u_per_radian,
    v_per_radian,
    width,
    height,
    camera,
    rot,
    heading_x,
    heading_y,
    heading_z,
    speed,
    one_minus_speed,
    gamma,
    max_aniso,
):
    """:func:`_footprint_row` for any projection, sample by sample: for the samples at image points
    (scratch[12, k], y), u0, v0, the footprint, D and ln D into scratch[:9, k], scratch[13, k] and scratch[22, k]; no
    taps (scratch[3, k] = 0) where the camera sees nothing, and one (the bilinear filter's) without a
    footprint."""
    for k in range(count):
        x = scratch[12, k]
        if sampling_code == SAMPLING_BILINEAR:
            cx, cy, cz, ok = camera_ray_scalar(projection_code, x, y, width, height, camera)
            ax = ay = az = bx = by = bz = 0.0
        else:
            cx, cy, cz, ok, ax, ay, az, bx, by, bz = camera_ray_differential_scalar(
                projection_code, x, y, width, height, camera
            )
        if not ok:
            # No taps, and D = 1: the colour pass then shades black at rest (no stale D to raise to
            # the searchlight's power).
            scratch[3, k] = 0.0
            scratch[8, k] = 1.0
            scratch[13, k] = 0.0
            continue
        ox, oy, oz = _rotate(rot, cx, cy, cz)
        # Observer frame → object frame: aberration.
        dx, dy, dz = rest_direction_scalar(ox, oy, oz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma)
        doppler = doppler_factor_scalar(ox, oy, oz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma)
        scratch[8, k] = doppler
        scratch[13, k] = log_scalar(doppler)
        scratch[0, k], scratch[1, k] = direction_to_equirect_scalar(dx, dy, dz, width0, height0)
        if sampling_code == SAMPLING_BILINEAR:
            scratch[3, k] = 1.0
            continue
        # The sample's footprint (one sample spacing each way) carried through the orientation and the
        # exact Jacobian of the aberration, then into level-0 texels.
        ax, ay, az = _rotate(rot, ax * spacing, ay * spacing, az * spacing)
        bx, by, bz = _rotate(rot, bx * spacing, by * spacing, bz * spacing)
        ax, ay, az = rest_direction_differential_scalar(
            ox, oy, oz, dx, dy, dz, ax, ay, az, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma
        )
        bx, by, bz = rest_direction_differential_scalar(
            ox, oy, oz, dx, dy, dz, bx, by, bz, heading_x, heading_y, heading_z, speed, one_minus_speed, gamma
        )
        # cos φ = √(x² + z²), kept off zero at the exact pole (see _MIN_COS_LATITUDE).
        cos_latitude = max(math.sqrt(dx * dx + dz * dz), _MIN_COS_LATITUDE)
        inv_cos_latitude = 1.0 / cos_latitude
        dudx, dvdx = _texel_derivative(dx, dy, dz, ax, ay, az, inv_cos_latitude, u_per_radian, v_per_radian)
        dudy, dvdy = _texel_derivative(dx, dy, dz, bx, by, bz, inv_cos_latitude, u_per_radian, v_per_radian)
        _store_footprint(scratch, k, dudx, dvdx, dudy, dvdy, cos_latitude, width0, height0, max_aniso)


@numba.njit(**INTERNAL)
def _store_footprint(scratch, k, dudx, dvdx, dudy, dvdy, cos_latitude, width0, height0, max_aniso):
    """Sample k's anisotropic footprint (:func:`~terrell.sampling.kernels.anisotropic_footprint`) into
    scratch[2:8, k] and scratch[22, k]: P_max, the taps, the longer axis, the prefetch step and the
    taps' mip level."""
    p_max, taps, lod, axis_u, axis_v, step_u, step_v = anisotropic_footprint(
        dudx, dvdx, dudy, dvdy, cos_latitude, width0, height0, max_aniso
    )
    scratch[2, k] = p_max
    scratch[3, k] = taps
    scratch[22, k] = lod
    scratch[4, k] = axis_u
    scratch[5, k] = axis_v
    scratch[6, k] = step_u
    scratch[7, k] = step_v


def scratch_shape(supersample: int, refines_apex: bool = False) -> tuple[int, int]:
    """Shape of the scratch row a call of a render kernel needs (float64), at ``supersample``² samples
    a pixel, or up to MAX_APEX_SUPERSAMPLE² near the apex if ``refines_apex``: every call running at
    once has its own (:func:`terrell.jit.run_tiles`)."""
    return _ROW_FIELDS, _TILE * (max(supersample, MAX_APEX_SUPERSAMPLE) if refines_apex else supersample)


def _compiled_loop(
    name: str, colour_stage, colour_prepare, doc: str, refines_apex: bool = False, magnifies: bool = False
):
    """:func:`_render_tiles` compiled with the colour stage ``colour_stage`` and its row steps
    ``colour_prepare`` (the loop's globals ``_colour_stage`` and ``_colour_prepare``), sampling near the
    apex more finely if ``refines_apex`` (``_refines_apex``), with the magnification filters if
    ``magnifies`` (``_magnifies``), as the cached kernel ``name``.

    The same code object under another name and with its own copy of the module's globals: numba
    caches a function by its qualified name and code, so each kernel has a cache entry of its own; a
    function handed to the loop as an argument instead would key the cache on a dispatcher, which
    numba cannot cache, and a second compiled level would cost LLVM its whole body again.
    """
    code = _render_tiles.__code__.replace(co_name=name, co_qualname=name)
    namespace = dict(
        globals(),
        _colour_stage=colour_stage,
        _colour_prepare=colour_prepare,
        _refines_apex=refines_apex,
        _magnifies=magnifies,
    )
    loop = types.FunctionType(code, namespace, name)
    loop.__doc__ = doc
    return numba.njit(**UNCOUNTED_LOOP)(loop)


render_kernel = _compiled_loop(
    "render_kernel",
    unchanged_colour,
    no_preparation,
    """:func:`_render_tiles` with no colour shift: the first image (geometry) does not wait for the
    spectral models to compile.""",
)
render_colour_kernel = _compiled_loop(
    "render_colour_kernel",
    shift_prepared_scalar,
    prepare_colour_row,
    """:func:`_render_tiles` with the Doppler colour shift of the spectral model ``colour_code``
    (:func:`~terrell.colour.shift_stage.shift_colour_scalar`, in two parts): compiled at the first colour
    view, with the samplers and the physics the first image compiled (their own functions are cached
    and shared).""",
)
render_planck_kernel = _compiled_loop(
    "render_planck_kernel",
    planck_colour,
    no_preparation,
    """:func:`_render_tiles` of a temperature panorama: each sample's temperature becomes the colour
    of its blackbody, Doppler-shifted exactly (:func:`~terrell.colour.shift_stage.planck_colour`), with the
    tiles near the apex sampled finely enough for their pixels' mean (:mod:`terrell.render.apex`).
    Compiled on the first temperature view only.""",
    refines_apex=True,
)

#: The kernels above with the magnification filters (``sampling="bicubic"`` or ``"lanczos"``),
#: compiled at their first view (terrell.render.renderer picks them), keyed by the kernel they extend.
MAGNIFYING_KERNELS = {
    kernel: _compiled_loop(
        f"{name}_magnifying", colour_stage, colour_prepare,
        f""":data:`{name}` with the magnification filters (bicubic, lanczos) where a footprint is at most a texel.""",
        refines_apex=refines, magnifies=True,
    )
    for kernel, name, colour_stage, colour_prepare, refines in (
        (render_kernel, "render_kernel", unchanged_colour, no_preparation, False),
        (render_colour_kernel, "render_colour_kernel", shift_prepared_scalar, prepare_colour_row, False),
        (render_planck_kernel, "render_planck_kernel", planck_colour, no_preparation, True),
    )
}  # fmt: skip

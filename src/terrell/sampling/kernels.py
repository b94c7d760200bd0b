"""Compiled texture lookups in mip pyramids (see :mod:`terrell.sampling.mipmap`): the one sampling
engine of the renderer, the stitcher and the cube-map conversion.

Coordinates are continuous texel coordinates (U, V) of level 0, with texel centres at +0.5, so the
same point addresses every level after scaling by the level's size. Past an image's edge the
pyramid's addressing decides:

* ``wrap`` (equirect panoramas): lookups wrap across the longitude seam, and past the top or bottom
  row they continue over the pole (row −1 is row 0 half a turn round), so there is no seam and no
  clamping artefact at the poles;
* ``clamp`` (camera images, cube faces): the edge texel repeats (OpenGL's ``CLAMP_TO_EDGE``).

Filters:

* ``bilinear``: level 0 only (aliases when the map minifies);
* ``trilinear``: isotropic mip filtering, level log2 of the footprint's longer axis;
* ``anisotropic``: up to ``max_aniso`` trilinear taps along the footprint's longer axis at the level
  of its shorter one, as in the EXT_texture_filter_anisotropic rule (wherever the camera projection
  stretches the footprint). Footprint lengths are measured on the sphere: near the poles the equirect
  map stretches rings by 1/cos φ, and measured in raw texels that stretch would call for more taps
  than the cap and blur a "star" into each pole;
* ``bicubic`` and ``lanczos``: where the map magnifies (the footprint's longer axis, measured on the
  sphere as for ``anisotropic``, is at most one texel: P_max ≤ 1), a sharper reconstruction filter at
  level 0 in place of the bilinear lookup ``anisotropic`` makes there — Catmull–Rom (Keys' cubic
  convolution with a = −0.5, 4×4 taps) or Lanczos-3 (sinc(t)·sinc(t/3) for |t| < 3, 6×6 taps, the
  weights of each axis normalised to sum 1); where it minifies (P_max > 1), exactly the
  ``anisotropic`` taps, bit for bit. The switch sits where ``anisotropic`` itself switches from one
  bilinear lookup to its taps, so the two agree wherever the footprint is larger than a texel, and at
  P_max = 1 both sides reconstruct level 0 at the texel's own scale (the magnification filter only
  sharper than the bilinear taps). The taps use the pyramid's addressing like every lookup: round the
  seam and over the poles (at any distance) for a panorama, the edge texel repeated for an image.
  Both kernels have negative lobes; a result below 0 (beside a bright edge) is clamped at 0.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from llvmlite import binding as _llvm
from llvmlite import ir
from numba.core import cgutils, types
from numba.extending import intrinsic

from terrell.colour.kernels import log_scalar
from terrell.jit import INTERNAL, OUTLINED
from terrell.sampling.mipmap import ADDRESSING, PAGED_ADDRESSING_CODE, VIRTUAL_READ_CODE

__all__ = [
    "sample_bilinear",
    "sample_trilinear",
    "sample_anisotropic",
    "anisotropic_footprint",
    "anisotropic_taps",
    "sample_image_bilinear",
    "sample_image_trilinear",
    "footprint_length",
    "sample_bicubic",
    "sample_lanczos",
    "sample_image_bicubic",
    "sample_image_lanczos",
    "sample_anisotropic_magnified",
    "anisotropic_magnified_taps",
    "magnified_taps",
    "CUBIC_A",
    "LANCZOS_LOBES",
]

#: How many samples ahead along the image row (the order the render loop walks) the anisotropic
#: filter asks for its texels. The pyramid is far larger than the caches, and every new texel row a
#: footprint reaches is a cache miss that the CPU would otherwise wait for; one sample's work is
#: about as long as a miss takes, so two samples ahead is early enough and still close to where the
#: footprint will really be (profiled at β = 0.9 on 8192×4096: ~8 % fewer cycles; 1–4 ahead all help).
_PREFETCH_AHEAD = 2.0

#: 1/ln 2: log2 x = ln x / ln 2.
_INV_LN2 = 1.0 / math.log(2.0)

#: The prefetch intrinsic's mangled name: LLVM 15 and later have opaque pointers (``p0``); the LLVM 14
#: of older llvmlite releases (numba 0.59–0.60) mangles the i8* argument type (``p0i8``).
_PREFETCH_NAME = "llvm.prefetch.p0" if _llvm.llvm_version_info >= (15,) else "llvm.prefetch.p0i8"


@intrinsic
def _prefetch(typingctx, data, index):
    """Hint to the CPU to bring ``data[index]`` into the cache (LLVM's ``llvm.prefetch``: a read, kept
    in all cache levels). It changes no value and cannot fault."""

    def codegen(context, builder, signature, args):
        array = context.make_array(signature.args[0])(context, builder, args[0])
        address = builder.bitcast(builder.gep(array.data, [args[1]]), ir.IntType(8).as_pointer())
        i32 = ir.IntType(32)
        function_type = ir.FunctionType(ir.VoidType(), [address.type, i32, i32, i32])
        function = cgutils.get_or_insert_function(builder.module, function_type, _PREFETCH_NAME)
        # Arguments: read (0, not write), locality 3 (keep in every cache level), data cache (1).
        builder.call(function, [address, i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return types.void(data, types.intp), codegen


#: :data:`terrell.sampling.mipmap.ADDRESSING`'s code of ``clamp`` (the compiled loops see only codes).
_CLAMP = ADDRESSING["clamp"]
#: The code of a paged panorama (:mod:`terrell.sampling.paged`): ``wrap``, each texel through the page table.
_PAGED = PAGED_ADDRESSING_CODE


@numba.njit(**INTERNAL)
def _texel_index(offset, width, height, channels, i, j, addressing):
    if addressing == _CLAMP:
        # Clamp to the edge: the nearest texel of the image.
        i = min(max(i, 0), width - 1)
        j = min(max(j, 0), height - 1)
        return offset + (j * width + i) * channels
    i, j = _wrap_texel(width, height, i, j)
    return offset + (j * width + i) * channels


@numba.njit(**INTERNAL)
def _wrap_texel(width, height, i, j):
    """Texel (i, j) of a panorama level, addressed as ``wrap``: over the poles and round the seam."""
    # Over the pole: mirror the row and turn half a revolution in longitude.
    if j < 0:
        j = -1 - j
        i += width // 2
    elif j >= height:
        j = 2 * height - 1 - j
        i += width // 2
    # Taps stay within a turn of the seam, so two compares replace a costly integer modulo.
    if i < 0:
        i += width
        if i < 0:
            i = i % width
    elif i >= width:
        i -= width
        if i >= width:
            i = i % width
    return i, j


@numba.njit(**INTERNAL)
def _bilinear_level(texture, level, u, v):
    """Bilinear RGB lookup in one level at that level's continuous texel coordinates (u, v)."""
    read = texture[0][level]
    if read == VIRTUAL_READ_CODE:
        return _bilinear_virtual(texture, level, u, v)
    offset, width, height = texture[6][level], texture[7][level], texture[8][level]
    i0, j0, fx, fy = _cell(u, v)
    addressing = texture[13]
    if addressing == _PAGED:
        # A paged panorama: its texels are where the page table says (the same values, found apart).
        a, b, c, d = _paged_cell(texture, level, i0, j0)
    elif 0 <= i0 < width - 1 and 0 <= j0 < height - 1:
        # Inside: the four texels are two neighbours in two neighbouring rows.
        a = offset + (j0 * width + i0) * 3
        b = a + 3
        c = a + width * 3
        d = c + 3
    else:
        # At an edge (the seam or a pole of a panorama, the border of an image): per texel.
        a = _texel_index(offset, width, height, 3, i0, j0, addressing)
        b = _texel_index(offset, width, height, 3, i0 + 1, j0, addressing)
        c = _texel_index(offset, width, height, 3, i0, j0 + 1, addressing)
        d = _texel_index(offset, width, height, 3, i0 + 1, j0 + 1, addressing)
    w_a = (1.0 - fx) * (1.0 - fy)
    w_b = fx * (1.0 - fy)
    w_c = (1.0 - fx) * fy
    w_d = fx * fy
    # One branch per lookup on the level's storage (the same for every lookup of a level, so the CPU
    # predicts it); codes are decoded to linear before they are blended, as sRGB textures are.
    if read == 0:
        return _blend_codes(texture[1], texture[4], a, b, c, d, w_a, w_b, w_c, w_d)
    if read == 1:
        return _blend_codes(texture[2], texture[5], a, b, c, d, w_a, w_b, w_c, w_d)
    return _blend_linear(texture[3], a, b, c, d, w_a, w_b, w_c, w_d)


@numba.njit(**INTERNAL)
def _cell(u, v):
    """The texel whose centre is up and left of (u, v) (centres at +0.5) and the offsets from it."""
    x = u - 0.5
    y = v - 0.5
    fx0 = math.floor(x)
    fy0 = math.floor(y)
    return int(fx0), int(fy0), x - fx0, y - fy0


@numba.njit(**INTERNAL)
def _bilinear_virtual(texture, level, u, v):
    """:func:`_bilinear_level` in a level that is not stored (:data:`~terrell.sampling.mipmap.VIRTUAL_LEVEL_BYTES`):
    each of its four texels the mean of its 2×2 texels of the 8-bit level before it, decoded first."""
    width, height = texture[7][level], texture[8][level]
    offset, above = texture[6][level - 1], texture[7][level - 1]
    i0, j0, fx, fy = _cell(u, v)
    # The four texels, addressed in this level (a panorama's: wrap), each from its 2×2 above.
    ia, ja = _wrap_texel(width, height, i0, j0)
    ib, jb = _wrap_texel(width, height, i0 + 1, j0)
    ic, jc = _wrap_texel(width, height, i0, j0 + 1)
    id_, jd = _wrap_texel(width, height, i0 + 1, j0 + 1)
    codes, decode = texture[1], texture[4]
    if texture[13] == _PAGED:
        # Each 2×2 box lies in one page (pages have an even side): found by its first texel, its rows
        # a page's side apart.
        stride = 1 << texture[18]
        first_a = _paged_texel(texture, level - 1, 2 * ia, 2 * ja)
        first_b = _paged_texel(texture, level - 1, 2 * ib, 2 * jb)
        first_c = _paged_texel(texture, level - 1, 2 * ic, 2 * jc)
        first_d = _paged_texel(texture, level - 1, 2 * id_, 2 * jd)
    else:
        stride = above
        first_a = offset + (2 * ja * above + 2 * ia) * 3
        first_b = offset + (2 * jb * above + 2 * ib) * 3
        first_c = offset + (2 * jc * above + 2 * ic) * 3
        first_d = offset + (2 * jd * above + 2 * id_) * 3
    ra, ga, ba = _box(codes, decode, first_a, stride)
    rb, gb, bb = _box(codes, decode, first_b, stride)
    rc, gc, bc = _box(codes, decode, first_c, stride)
    rd, gd, bd = _box(codes, decode, first_d, stride)
    w_a = (1.0 - fx) * (1.0 - fy)
    w_b = fx * (1.0 - fy)
    w_c = (1.0 - fx) * fy
    w_d = fx * fy
    return (
        w_a * ra + w_b * rb + w_c * rc + w_d * rd,
        w_a * ga + w_b * gb + w_c * gc + w_d * gd,
        w_a * ba + w_b * bb + w_c * bc + w_d * bd,
    )


@numba.njit(**INTERNAL)
def _box(codes, decode, a, width):
    """The mean of the 2×2 RGB texels from index ``a`` (rows ``width`` texels apart), decoded."""
    b = a + 3
    c = a + width * 3
    d = c + 3
    # In float64 (each term 0.25 times its float32 value), as the blends weight their terms.
    r = 0.25 * decode[codes[a]] + 0.25 * decode[codes[b]] + 0.25 * decode[codes[c]] + 0.25 * decode[codes[d]]
    g = (
        0.25 * decode[codes[a + 1]]
        + 0.25 * decode[codes[b + 1]]
        + 0.25 * decode[codes[c + 1]]
        + 0.25 * decode[codes[d + 1]]
    )
    bl = (
        0.25 * decode[codes[a + 2]]
        + 0.25 * decode[codes[b + 2]]
        + 0.25 * decode[codes[c + 2]]
        + 0.25 * decode[codes[d + 2]]
    )
    return r, g, bl


@numba.njit(**INTERNAL)
def _blend_codes(codes, decode, a, b, c, d, w_a, w_b, w_c, w_d):
    """Weighted sum of four RGB texels stored as codes, each decoded to linear by table."""
    r = w_a * decode[codes[a]] + w_b * decode[codes[b]] + w_c * decode[codes[c]] + w_d * decode[codes[d]]
    g = (
        w_a * decode[codes[a + 1]]
        + w_b * decode[codes[b + 1]]
        + w_c * decode[codes[c + 1]]
        + w_d * decode[codes[d + 1]]
    )
    bl = (
        w_a * decode[codes[a + 2]]
        + w_b * decode[codes[b + 2]]
        + w_c * decode[codes[c + 2]]
        + w_d * decode[codes[d + 2]]
    )
    return r, g, bl


@numba.njit(**INTERNAL)
def _blend_linear(data, a, b, c, d, w_a, w_b, w_c, w_d):
    """Weighted sum of four linear float32 RGB texels."""
    r = w_a * data[a] + w_b * data[b] + w_c * data[c] + w_d * data[d]
    g = w_a * data[a + 1] + w_b * data[b + 1] + w_c * data[c + 1] + w_d * data[d + 1]
    bl = w_a * data[a + 2] + w_b * data[b + 2] + w_c * data[c + 2] + w_d * data[d + 2]
    return r, g, bl


#: Index, from a bilinear lookup's first value, of the last value it reads in the same texel row (the
#: blue of the right-hand texel): two RGB float32 texels are 24 bytes, and a quarter of such pairs
#: straddle a 64-byte cache line, so prefetching the first value alone leaves the second line to a
#: miss (prefetching both ends measured ~6 % fewer CPU cycles at β = 0.9 on 8192×4096; where both ends
#: share a line, as most 6-byte pairs of 8-bit texels do, the second hint costs next to nothing).
_PAIR_LAST = 5


@numba.njit(**INTERNAL)
def _prefetch_level(texture, level, u, v):
    """Prefetch the texels a bilinear lookup at (u, v) of one level will read: both ends of the texel
    pair in each of its two rows (inside the level only: the rare lookups at the seam or a pole are
    left to the cache)."""
    read = texture[0][level]
    if read == VIRTUAL_READ_CODE or texture[13] == _PAGED:
        # A virtual level's texels are in the level before it, four times as many; a paged level's
        # would need the page table, and asking for a page not resident would mark it needed: both
        # are left to the cache.
        return
    offset, width, height = texture[6][level], texture[7][level], texture[8][level]
    i0 = int(math.floor(u - 0.5))
    j0 = int(math.floor(v - 0.5))
    if 0 <= i0 < width - 1 and 0 <= j0 < height - 1:
        a = offset + (j0 * width + i0) * 3
        c = a + width * 3
        if read == 0:
            _prefetch_pairs(texture[1], a, c)
        elif read == 1:
            _prefetch_pairs(texture[2], a, c)
        else:
            _prefetch_pairs(texture[3], a, c)


@numba.njit(**INTERNAL)
def _prefetch_pairs(data, a, c):
    _prefetch(data, a)
    _prefetch(data, a + _PAIR_LAST)
    _prefetch(data, c)
    _prefetch(data, c + _PAIR_LAST)


#: Level 0 as an int64, not a literal: numba compiles a function once more for a literal argument, so a
#: literal 0 here would compile a second copy of each level reader (~1 s of the first image's compile).
_LEVEL_0 = np.int64(0)


# The public samplers are inlined into the render loop by LLVM and keep no reference counts
# (terrell.jit.INTERNAL).
@numba.njit(**INTERNAL)
def sample_bilinear(texture, u0, v0):
    """Bilinear lookup in level 0 at level-0 texel coordinates (u0, v0). ``texture`` is a
    :attr:`~terrell.sampling.mipmap.MipPyramid.texture`."""
    return _bilinear_level(texture, _LEVEL_0, u0, v0)


@numba.njit(**INTERNAL)
def sample_trilinear(texture, u0, v0, lod):
    """Trilinear lookup: bilinear in the two levels around ``lod``, blended linearly."""
    k, t, s0, s1 = _levels(texture[9], lod)
    return _trilinear(texture, u0, v0, k, t, s0, s0, s1, s1)


@numba.njit(**INTERNAL)
def _levels(scales, lod):
    """Lower level k, blend t towards level k + 1, and the two levels' scales from level-0 texels
    (looked up, not divided: a division per sample sits on the loop's critical path). ``scales`` are
    the levels' sizes relative to level 0 (:attr:`~terrell.sampling.mipmap.MipPyramid.scales`)."""
    top = len(scales) - 1
    if lod <= 0.0:
        return 0, 0.0, 1.0, 1.0
    if lod >= top:
        s = scales[top]
        return top, 0.0, s, s
    k = int(lod)
    return k, lod - k, scales[k], scales[k + 1]


@numba.njit(**INTERNAL)
def _trilinear(texture, u0, v0, k, t, su0, sv0, su1, sv1):
    """Bilinear in level entries k and k + 1 at level-0 coordinates scaled by each level's width and
    height scales, blended by t (level k alone when t is 0)."""
    r0, g0, b0 = _bilinear_level(texture, k, u0 * su0, v0 * sv0)
    if t == 0.0:
        return r0, g0, b0
    r1, g1, b1 = _bilinear_level(texture, k + 1, u0 * su1, v0 * sv1)
    return r0 + t * (r1 - r0), g0 + t * (g1 - g0), b0 + t * (b1 - b0)


@numba.njit(**INTERNAL)
def footprint_length(du, dv, cos_latitude):
    """Length on the sphere, in level-0 texels of the equator, of a texel step (du, dv) at latitude φ.

    A step of du texels along a ring spans cos φ · du equatorial texels of arc: the equirect map
    samples a ring near a pole many times more densely than the photograph it was made from, so
    those extra texels carry no finer detail to filter away (docs/design.md §6 oracle 9's supersampled
    reference agrees: see tests/render/test_antialiasing.py).
    """
    su = du * cos_latitude
    return math.sqrt(su * su + dv * dv)


@numba.njit(**INTERNAL)
def sample_anisotropic(texture, u0, v0, dudx, dvdx, dudy, dvdy, cos_latitude, max_aniso):
    """Anisotropic lookup for a footprint with level-0 texel derivatives (du/dx, dv/dx, du/dy, dv/dy).

    ``N = min(ceil(P_max / P_min), max_aniso)`` trilinear taps spread evenly along the longer axis,
    each at level log2(P_max / N). The axis lengths P are measured on the sphere, in texels of the
    equator (see :func:`footprint_length`), so the rings near the poles, which the equirect map
    stretches by 1/cos φ, are not blurred by an anisotropy the content does not have. The footprint
    (:func:`anisotropic_footprint`) and the taps (:func:`anisotropic_taps`) are two steps, so that the
    render loop can find the footprints of a whole row of samples first, in one vectorised pass.
    """
    p_max, taps, lod, axis_u, axis_v, step_u, step_v = anisotropic_footprint(
        dudx, dvdx, dudy, dvdy, cos_latitude, texture[7][0], texture[8][0], max_aniso
    )
    return anisotropic_taps(texture, u0, v0, p_max, taps, lod, axis_u, axis_v, step_u, step_v)


@numba.njit(**INTERNAL)
def anisotropic_footprint(dudx, dvdx, dudy, dvdy, cos_latitude, width0, height0, max_aniso):
    """The footprint of :func:`sample_anisotropic`: its longer axis's length P_max on the sphere, the
    number of taps N (a float), their mip level log2(P_max / N), the longer axis (axis_u, axis_v) in
    level-0 texels and the step to the sample :data:`_PREFETCH_AHEAD` further along the row (both
    bounded, see below). Selects, no branches, no calls: a loop over a row of samples vectorises."""
    px = footprint_length(dudx, dvdx, cos_latitude)
    py = footprint_length(dudy, dvdy, cos_latitude)
    x_longer = px >= py
    p_max = px if x_longer else py
    p_min = py if x_longer else px
    axis_u = dudx if x_longer else dudy
    axis_v = dvdx if x_longer else dvdy
    # Taps never need to go round a ring more than once, nor further than pole to pole: beyond that
    # (a footprint larger than the sphere, as at extreme rapidity) they would also leave the one
    # reflection over a pole that the texel addressing makes.
    axis_u = min(max(axis_u, -width0), width0)
    axis_v = min(max(axis_v, -height0), height0)
    # From this sample to the one _PREFETCH_AHEAD steps further along the row (one step is
    # (du/dx, dv/dx)), whose texels are prefetched; bounded the same way.
    step_u = min(max(_PREFETCH_AHEAD * dudx, -width0), width0)
    step_v = min(max(_PREFETCH_AHEAD * dvdx, -height0), height0)
    # N = min(ceil(P_max / P_min), max_aniso), at least 1 (meaningless where P_max ≤ 1: one lookup).
    taps = min(max(math.ceil(p_max / max(p_min, 1e-12)), 1.0), float(max_aniso))
    # The taps' level, by fdlibm's log on the float's bits rather than libm's log2 (a call per
    # sample, ~6 % of a view, where the row pass vectorises this): within ~2 ulp of log2.
    lod = log_scalar(p_max / taps) * _INV_LN2
    return p_max, taps, lod, axis_u, axis_v, step_u, step_v


@numba.njit(**INTERNAL)
def anisotropic_taps(texture, u0, v0, p_max, taps, lod, axis_u, axis_v, step_u, step_v):
    """The lookups of :func:`sample_anisotropic` for a footprint from :func:`anisotropic_footprint`."""
    if p_max <= 1.0:
        # Magnified or 1:1: one bilinear lookup is exact enough and cheapest. Its texels for the
        # later sample are fetched now too: level 0 is the largest level and the likeliest to miss.
        _prefetch_level(texture, _LEVEL_0, u0 + step_u, v0 + step_v)
        return _bilinear_level(texture, _LEVEL_0, u0, v0)
    n = int(taps)
    # One reciprocal serves the level, the tap positions and the average (divisions are the slowest
    # arithmetic on the loop's critical path).
    inv_n = 1.0 / n
    # All taps share one level pair: find it once.
    level, blend, s0, s1 = _levels(texture[9], lod)
    r = 0.0
    g = 0.0
    b = 0.0
    for k in range(n):
        t = (k + 0.5) * inv_n - 0.5
        u = u0 + t * axis_u
        v = v0 + t * axis_v
        # The same tap of that later sample: start fetching its texels now, so they are in cache
        # when it needs them.
        u_ahead = u + step_u
        v_ahead = v + step_v
        _prefetch_level(texture, level, u_ahead * s0, v_ahead * s0)
        if blend != 0.0:
            _prefetch_level(texture, level + 1, u_ahead * s1, v_ahead * s1)
        rk, gk, bk = _trilinear(texture, u, v, level, blend, s0, s0, s1, s1)
        r += rk
        g += gk
        b += bk
    return r * inv_n, g * inv_n, b * inv_n


@numba.njit(**INTERNAL)
def sample_anisotropic_magnified(texture, u0, v0, dudx, dvdx, dudy, dvdy, cos_latitude, max_aniso, lanczos):
    """:func:`sample_anisotropic`, with a magnification filter where the footprint is at most a texel:
    Lanczos-3 (:func:`sample_lanczos`) if ``lanczos``, else Catmull–Rom (:func:`sample_bicubic`).

    Where the footprint's longer axis P_max (on the sphere, :func:`footprint_length`) exceeds one
    texel the result is :func:`sample_anisotropic`'s, bit for bit (the ``bicubic`` and ``lanczos``
    filters of the module docstring)."""
    p_max, taps, lod, axis_u, axis_v, step_u, step_v = anisotropic_footprint(
        dudx, dvdx, dudy, dvdy, cos_latitude, texture[7][0], texture[8][0], max_aniso
    )
    return anisotropic_magnified_taps(texture, u0, v0, p_max, taps, lod, axis_u, axis_v, step_u, step_v, lanczos)


@numba.njit(**INTERNAL)
def anisotropic_magnified_taps(texture, u0, v0, p_max, taps, lod, axis_u, axis_v, step_u, step_v, lanczos):
    """The lookups of :func:`sample_anisotropic_magnified` for a footprint from
    :func:`anisotropic_footprint`: the magnification filter at level 0 where P_max ≤ 1 (where
    :func:`anisotropic_taps` makes one bilinear lookup), :func:`anisotropic_taps` itself elsewhere."""
    if p_max <= 1.0:
        return magnified_taps(texture, u0, v0, step_u, step_v, lanczos)
    return anisotropic_taps(texture, u0, v0, p_max, taps, lod, axis_u, axis_v, step_u, step_v)


@numba.njit(**INTERNAL)
def magnified_taps(texture, u0, v0, step_u, step_v, lanczos):
    """The magnification filter's lookup of :func:`anisotropic_magnified_taps` (P_max ≤ 1): Lanczos-3
    (``lanczos``) or Catmull–Rom at level 0, after a prefetch of the texels of the sample
    ``_PREFETCH_AHEAD`` samples on (the render loop calls it, and :func:`anisotropic_taps` where the
    footprint is larger, itself: one copy of each in the loop)."""
    # As anisotropic_taps does for its one lookup: level 0's texels for the later sample now.
    _prefetch_level(texture, _LEVEL_0, u0 + step_u, v0 + step_v)
    return _separable_level(texture, _LEVEL_0, u0, v0, lanczos)


@numba.njit(**INTERNAL)
def sample_image_bilinear(texture, image, u0, v0):
    """Bilinear lookup in level 0 of image ``image`` of a stack (clamp addressing), at that image's
    level-0 texel coordinates (u0, v0) from its corner."""
    return _bilinear_level(texture, texture[10][image], u0, v0)


@numba.njit(**INTERNAL)
def sample_image_trilinear(texture, image, u0, v0, lod):
    """Trilinear lookup in image ``image`` of a stack: bilinear in its two levels around ``lod``,
    blended linearly. Each level's width and height scale apart (odd sizes halve unevenly)."""
    first = texture[10][image]
    top = texture[11][image] - 1
    if lod <= 0.0 or top == 0:
        k, t = 0, 0.0
    elif lod >= top:
        k, t = top, 0.0
    else:
        k = int(lod)
        t = lod - k
    level = first + k
    upper = level + 1 if t != 0.0 else level  # read only when blended (t > 0 implies k < top)
    return _trilinear(
        texture, u0, v0, level, t, texture[9][level], texture[12][level], texture[9][upper], texture[12][upper]
    )


# --- magnification filters (bicubic, lanczos) -------------------------------------------------------

#: Catmull–Rom's parameter a of Keys' cubic convolution kernel (R. Keys, "Cubic convolution
#: interpolation for digital image processing", IEEE Trans. ASSP 29, 1981): the one value for which
#: the interpolant reproduces quadratics (Pillow's ``BICUBIC``; OpenCV's ``INTER_CUBIC`` uses −0.75).
CUBIC_A = -0.5
#: Lobes a of the Lanczos kernel L(t) = sinc(t)·sinc(t/a), |t| < a (Pillow's ``LANCZOS``; OpenCV's
#: ``INTER_LANCZOS4`` has 4): 2a = 6 taps per axis.
LANCZOS_LOBES = 3

#: √3/2 = sin(π/3) = sin(2π/3): the sines of the taps' offsets m·π/3 in the Lanczos weights.
_HALF_SQRT3 = 0.5 * math.sqrt(3.0)
#: The least value a magnification filter returns: their negative lobes can undershoot below 0 beside
#: a bright edge (a sun, a hot texel of a temperature map), and no texel — radiance, a band, a
#: temperature — is negative. Overshoot above the brightest texel is kept (it is the kernel's).
_NO_UNDERSHOOT = 0.0


@numba.njit(**INTERNAL)
def _cubic_weights(f):
    """Keys' weights W(t) (a = :data:`CUBIC_A`) of the four texels i0 − 1 … i0 + 2 around a point a
    fraction ``f`` in [0, 1) past texel i0's centre (t = f + 1, f, 1 − f, 2 − f):
    W(t) = (a + 2)|t|³ − (a + 3)|t|² + 1 for |t| ≤ 1, a|t|³ − 5a|t|² + 8a|t| − 4a for 1 < |t| < 2.
    They sum to 1 (to rounding) and reproduce linear ramps exactly."""
    a = CUBIC_A
    t0 = f + 1.0
    g = 1.0 - f
    t3 = 2.0 - f
    w0 = (((t0 - 5.0) * t0 + 8.0) * t0 - 4.0) * a
    w1 = ((a + 2.0) * f - (a + 3.0)) * f * f + 1.0
    w2 = ((a + 2.0) * g - (a + 3.0)) * g * g + 1.0
    w3 = (((t3 - 5.0) * t3 + 8.0) * t3 - 4.0) * a
    return w0, w1, w2, w3


@numba.njit(**INTERNAL)
def _lanczos_weights(f):
    """Lanczos-3 weights of the six texels i0 − 2 … i0 + 3 around a point a fraction ``f`` in [0, 1)
    past texel i0's centre, normalised to sum 1 (the kernel's own sum is 0.994–1).

    L(t) = sinc(t)·sinc(t/3) = 3 sin(πt) sin(πt/3)/(πt)² at t = f − m for the taps m = −2 … 3, where
    sin(πt) = (−1)^m sin(πf) and sin(πt/3) = s cos(mπ/3) − c sin(mπ/3) with s = sin(πf/3) and
    c = cos(πf/3) = √(1 − s²) (πf/3 < π/3): one sine a lookup, and the common factor 3 sin(πf)/π²
    cancels in the normalisation."""
    if f == 0.0:
        return 0.0, 0.0, 1.0, 0.0, 0.0, 0.0  # on texel i0's centre: the texel itself
    s = math.sin(f * (math.pi / LANCZOS_LOBES))
    c = math.sqrt(1.0 - s * s)
    hs = 0.5 * s
    hc = _HALF_SQRT3 * c
    t0 = f + 2.0
    t1 = f + 1.0
    t3 = f - 1.0
    t4 = f - 2.0
    t5 = f - 3.0
    w0 = (hc - hs) / (t0 * t0)
    w1 = -(hs + hc) / (t1 * t1)
    w2 = s / (f * f)
    w3 = (hc - hs) / (t3 * t3)
    w4 = -(hs + hc) / (t4 * t4)
    w5 = s / (t5 * t5)
    inv = 1.0 / (w0 + w1 + w2 + w3 + w4 + w5)
    return w0 * inv, w1 * inv, w2 * inv, w3 * inv, w4 * inv, w5 * inv


@numba.njit(**INTERNAL)
def _tap_index(offset, width, height, addressing, i, j):
    """Index of texel (i, j) of a level (RGB), any distance past its edges: clamped for an image;
    for a panorama, reflected over the poles as often as it takes (row j is row j mod 2H, and a
    reflection, rows H … 2H − 1, is half a revolution round) and wrapped round the seam. Within one
    reflection this is :func:`_wrap_texel`; the 6 rows of a Lanczos lookup may reach further on a
    panorama of fewer than 3 rows."""
    if addressing == _CLAMP:
        i = min(max(i, 0), width - 1)
        j = min(max(j, 0), height - 1)
        return offset + (j * width + i) * 3
    i, j = _wrap_tap(width, height, i, j)
    return offset + (j * width + i) * 3


@numba.njit(**INTERNAL)
def _wrap_tap(width, height, i, j):
    """Texel (i, j) of a panorama level at any distance past its edges, wrapped as :func:`_tap_index`
    says: over the poles as often as it takes, round the seam."""
    j = j % (2 * height)
    if j >= height:
        j = 2 * height - 1 - j
        i += width // 2
    return i % width, j


@numba.njit(**INTERNAL)
def _separable_level(texture, level, u, v, lanczos):
    """Lanczos-3 (``lanczos``) or Catmull–Rom lookup in a stored level entry (a level 0) at its
    continuous texel coordinates (u, v): the separable kernel's weights times the 6×6 or 4×4 texels
    around (u, v), addressed as the pyramid is, clamped at 0 (:data:`_NO_UNDERSHOOT`)."""
    i0, j0, fx, fy = _cell(u, v)
    if lanczos:
        r, g, b = _weighted_taps(texture, level, i0 - 2, j0 - 2, _lanczos_weights(fx), _lanczos_weights(fy))
    else:
        r, g, b = _weighted_taps(texture, level, i0 - 1, j0 - 1, _cubic_weights(fx), _cubic_weights(fy))
    return max(r, _NO_UNDERSHOOT), max(g, _NO_UNDERSHOOT), max(b, _NO_UNDERSHOOT)


@numba.njit(**INTERNAL)
def _weighted_taps(texture, level, i_first, j_first, wx, wy):
    """Σ_n wy[n] Σ_m wx[m] texel(i_first + m, j_first + n) in level entry ``level``, per channel; the
    texels decoded to linear first (as every lookup does), by the level's storage."""
    read = texture[0][level]
    offset, width, height, addressing = texture[6][level], texture[7][level], texture[8][level], texture[13]
    if addressing == _PAGED:
        return _weighted_paged(texture, level, read, i_first, j_first, wx, wy)
    if read == 0:
        return _weighted_codes(texture[1], texture[4], offset, width, height, addressing, i_first, j_first, wx, wy)
    if read == 1:
        return _weighted_codes(texture[2], texture[5], offset, width, height, addressing, i_first, j_first, wx, wy)
    return _weighted_linear(texture[3], offset, width, height, addressing, i_first, j_first, wx, wy)


@numba.njit(**INTERNAL)
def _weighted_codes(codes, decode, offset, width, height, addressing, i_first, j_first, wx, wy):
    """:func:`_weighted_taps` of texels stored as codes, each decoded to linear by table."""
    # Inside the level every texel of a row follows the last (the common case); at an edge, per texel.
    inside = 0 <= i_first and i_first + len(wx) <= width and 0 <= j_first and j_first + len(wy) <= height
    r = 0.0
    g = 0.0
    b = 0.0
    for n in range(len(wy)):
        row = offset + ((j_first + n) * width + i_first) * 3
        rr = 0.0
        gg = 0.0
        bb = 0.0
        for m in range(len(wx)):
            a = row + 3 * m if inside else _tap_index(offset, width, height, addressing, i_first + m, j_first + n)
            w = wx[m]
            rr += w * decode[codes[a]]
            gg += w * decode[codes[a + 1]]
            bb += w * decode[codes[a + 2]]
        w = wy[n]
        r += w * rr
        g += w * gg
        b += w * bb
    return r, g, b


@numba.njit(**INTERNAL)
def _weighted_linear(data, offset, width, height, addressing, i_first, j_first, wx, wy):
    """:func:`_weighted_taps` of linear float32 texels."""
    inside = 0 <= i_first and i_first + len(wx) <= width and 0 <= j_first and j_first + len(wy) <= height
    r = 0.0
    g = 0.0
    b = 0.0
    for n in range(len(wy)):
        row = offset + ((j_first + n) * width + i_first) * 3
        rr = 0.0
        gg = 0.0
        bb = 0.0
        for m in range(len(wx)):
            a = row + 3 * m if inside else _tap_index(offset, width, height, addressing, i_first + m, j_first + n)
            w = wx[m]
            rr += w * data[a]
            gg += w * data[a + 1]
            bb += w * data[a + 2]
        w = wy[n]
        r += w * rr
        g += w * gg
        b += w * bb
    return r, g, b


@numba.njit(**INTERNAL)
def sample_bicubic(texture, u0, v0):
    """Catmull–Rom lookup in level 0: Keys' cubic convolution with a = :data:`CUBIC_A` over the 4×4
    texels around the point, addressed as the pyramid is (a panorama: round the seam and over the
    poles; an image: its edge texels repeated).

    Parameters
    ----------
    texture : tuple
        A :attr:`~terrell.sampling.mipmap.MipPyramid.texture`.
    u0, v0 : float
        Level-0 texel coordinates (texel centres at +0.5).

    Returns
    -------
    r, g, b : float
        The linear value there (texels decoded before they are weighted). It reproduces constants and
        linear ramps; its weights go negative (to −0.074), so it may overshoot beside an edge (and it
        is clamped at 0 where it would undershoot below it).

    References
    ----------
    R. Keys, "Cubic convolution interpolation for digital image processing", IEEE Transactions on
    Acoustics, Speech, and Signal Processing 29 (6), 1153–1160 (1981).
    """
    return _separable_level(texture, _LEVEL_0, u0, v0, False)


@numba.njit(**INTERNAL)
def sample_lanczos(texture, u0, v0):
    """Lanczos-3 lookup in level 0: L(t) = sinc(t)·sinc(t/3), |t| < :data:`LANCZOS_LOBES`, over the
    6×6 texels around the point, each axis's weights normalised to sum 1, addressed as the pyramid is.

    Parameters
    ----------
    texture : tuple
        A :attr:`~terrell.sampling.mipmap.MipPyramid.texture`.
    u0, v0 : float
        Level-0 texel coordinates (texel centres at +0.5).

    Returns
    -------
    r, g, b : float
        The linear value there. It reproduces constants; a linear ramp it moves by up to 0.02 texels
        (the normalised kernel's first moment; exact on texel centres and midpoints). Its weights go
        negative (to −0.148), so it may ring beside an edge (clamped at 0 below).

    References
    ----------
    C. E. Duchon, "Lanczos filtering in one and two dimensions", Journal of Applied Meteorology 18 (8),
    1016–1022 (1979); K. Turkowski, "Filters for common resampling tasks", Graphics Gems (1990).
    """
    return _separable_level(texture, _LEVEL_0, u0, v0, True)


@numba.njit(**INTERNAL)
def sample_image_bicubic(texture, image, u0, v0):
    """:func:`sample_bicubic` in level 0 of image ``image`` of a stack (clamp addressing)."""
    return _separable_level(texture, texture[10][image], u0, v0, False)


@numba.njit(**INTERNAL)
def sample_image_lanczos(texture, image, u0, v0):
    """:func:`sample_lanczos` in level 0 of image ``image`` of a stack (clamp addressing)."""
    return _separable_level(texture, texture[10][image], u0, v0, True)


# --- paged panoramas (terrell.sampling.paged) -------------------------------------------------------
# The same lookups as above, each texel found through the page table: its page's slot in the atlas,
# then its place in the slot (rows a page's side apart). The weights, the texels' values and the order
# of the sums are the same as in a whole level, so a paged render is the in-memory one bit for bit.
# Out of line: one copy serves every lookup of every loop, and loops of in-memory panoramas only pay
# the branch that leads here.


@numba.njit(**OUTLINED)
def _paged_texel(texture, level, i, j):
    """Index in its buffer of texel (i, j), inside level entry ``level`` of a paged texture. A texel of
    a page that is not resident marks the page missed (``texture[17]``) and reads slot 0 instead,
    which holds zeros: the renderer pages the missed pages in and renders again."""
    shift = texture[18]
    mask = (1 << shift) - 1
    page = texture[14][level] + (j >> shift) * texture[15][level] + (i >> shift)
    base = texture[16][page]
    if base < 0:
        texture[17][page] = 1
        base = 0
    return base + (((j & mask) << shift) + (i & mask)) * 3


@numba.njit(**OUTLINED)
def _paged_cell(texture, level, i0, j0):
    """The indices of the four texels (i0, j0), (i0 + 1, j0), (i0, j0 + 1), (i0 + 1, j0 + 1) of a
    bilinear lookup in a paged level, addressed as ``wrap`` (over the poles, round the seam)."""
    width, height, shift = texture[7][level], texture[8][level], texture[18]
    mask = (1 << shift) - 1
    if 0 <= i0 < width - 1 and 0 <= j0 < height - 1 and (i0 & mask) != mask and (j0 & mask) != mask:
        # All four in one page (the common case): two neighbours in two neighbouring rows of its slot.
        a = _paged_texel(texture, level, i0, j0)
        c = a + (3 << shift)
        return a, a + 3, c, c + 3
    ia, ja = _wrap_texel(width, height, i0, j0)
    ib, jb = _wrap_texel(width, height, i0 + 1, j0)
    ic, jc = _wrap_texel(width, height, i0, j0 + 1)
    id_, jd = _wrap_texel(width, height, i0 + 1, j0 + 1)
    return (
        _paged_texel(texture, level, ia, ja),
        _paged_texel(texture, level, ib, jb),
        _paged_texel(texture, level, ic, jc),
        _paged_texel(texture, level, id_, jd),
    )


@numba.njit(**OUTLINED)
def _weighted_paged(texture, level, read, i_first, j_first, wx, wy):
    """:func:`_weighted_taps` in a paged level, each texel through the page table (as
    :func:`_weighted_codes` and :func:`_weighted_linear` weight them, term for term)."""
    width, height = texture[7][level], texture[8][level]
    r = 0.0
    g = 0.0
    b = 0.0
    for n in range(len(wy)):
        rr = 0.0
        gg = 0.0
        bb = 0.0
        for m in range(len(wx)):
            i, j = _wrap_tap(width, height, i_first + m, j_first + n)
            a = _paged_texel(texture, level, i, j)
            w = wx[m]
            if read == 0:
                rr += w * texture[4][texture[1][a]]
                gg += w * texture[4][texture[1][a + 1]]
                bb += w * texture[4][texture[1][a + 2]]
            elif read == 1:
                rr += w * texture[5][texture[2][a]]
                gg += w * texture[5][texture[2][a + 1]]
                bb += w * texture[5][texture[2][a + 2]]
            else:
                rr += w * texture[3][a]
                gg += w * texture[3][a + 1]
                bb += w * texture[3][a + 2]
        w = wy[n]
        r += w * rr
        g += w * gg
        b += w * bb
    return r, g, b

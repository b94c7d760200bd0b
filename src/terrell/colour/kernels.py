"""Scalar, compiled colour stages of the fused render loop: the Doppler colour shift and gamut mapping.

Twins of the vectorised numpy models (:mod:`terrell.colour.dominant_wavelength`,
:mod:`terrell.colour.models`) for one colour at a time, reading precomputed tables; no validation
(the public boundary has done it). Every stage returns the *colour change alone*, D⁴·rgb' (the
searchlight factor D⁻⁴ is applied by the caller), so that at D = 1 it is the identity.

Stages (:data:`terrell.options.COLOUR_CODES`):

* ``dominant-wavelength``: the closed form, XYZ'·D⁴ = s·cmf(Dλ_d) + s₂·cmf(Dλ₂) + (w/D)·[C(Dλ_max) −
  C(Dλ_min)], with λ_d's 1 nm segment of the locus found from a table over the hue (as a
  pseudo-angle: no arctangent) and λ_d solved exactly within it (the same decomposition as the
  numpy path, so only rounding differs);
* ``matrix``: models linear in their input (primaries, Gaussians, Fourier basis, spectral bands):
  rgb' = M(D)·v with M tabulated over ln D and interpolated linearly (the stages over ln D take ln D,
  which the render loop computes for a whole row at once with :func:`log_scalar`);
* ``matrix-cubic``: spectral bands: the same with M interpolated by cubics over ln D (steep spectra);
* ``chroma-table``: models that are not linear (sigmoid): a table over (max channel, the other two
  channels' ratios to it, ln D), interpolated trilinearly, times the max channel.

* ``planck``: temperature panoramas (:class:`terrell.TemperaturePanorama`) need no spectral model:
  :func:`planck_shift_scalar` gives the colour of the blackbody at T/D exactly, by
  :func:`planck_rgb_scalar` from :func:`terrell.colour.blackbody.planck_table`.

The nonlinear stages come in steps (the dominant wavelength's hue, spikes and spectrum; the chroma
table's coordinates, cell and lookup), each a function of its own, the first two also over a row:
the render loop runs each of those over a row of samples before the next (the first, arithmetic
alone, vectorised) and the last sample by sample, so that each loop is a short chain of dependent
operations that the processor overlaps across samples (a whole stage per sample is a chain too long
for that: measured, the row steps make the dominant-wavelength stage ~15 % faster). Every stage is
compiled with :data:`terrell.jit.INLINE_CONTRACT`: inlined, with a·b + c contracted into fused
multiply-adds.

References: docs/design.md §4 (fast path: homogeneous of degree 1, tabulate over chromaticity and log D).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from terrell.constants import CMF_RANGE_NM, REC709_LUMA
from terrell.jit import INLINE_CONTRACT

__all__ = [
    "cmf_scalar",
    "pseudo_angle_scalar",
    "cumulative_cmf_scalar",
    "dominant_wavelength_shift_scalar",
    "hue_constants",
    "dominant_wavelength_hue_scalar",
    "dominant_wavelength_hue_row",
    "dominant_wavelength_spikes_scalar",
    "dominant_wavelength_spikes_row",
    "dominant_wavelength_spectrum_scalar",
    "matrix_shift_scalar",
    "matrix_cubic_shift_scalar",
    "chroma_table_shift_scalar",
    "chroma_coordinates_scalar",
    "chroma_coordinates_row",
    "chroma_cell_scalar",
    "chroma_cell_row",
    "chroma_table_from_cell_scalar",
    "gamut_map_scalar",
    "log_scalar",
    "planck_rgb_scalar",
    "planck_shift_scalar",
]

#: First and last wavelengths of the 1 nm CMF table (nm).
_FIRST_NM, _LAST_NM = CMF_RANGE_NM

#: Rec.709 luminance weights of linear sRGB (the Y row of the sRGB → XYZ matrix).
_LUMA_R, _LUMA_G, _LUMA_B = REC709_LUMA

#: ln 2 split in two (fdlibm's e_log.c): k·ln2_hi is exact for every exponent k of a double.
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
#: fdlibm's minimax coefficients of (ln(1 + f) − 2s)/s with s = f/(2 + f), in powers of s²
#: (|error| < 2⁻⁵⁸·⁴⁵ on the reduced range).
_LOG_COEFFICIENTS = (
    6.666666666666735130e-01,
    3.999999999940941908e-01,
    2.857142874366239149e-01,
    2.222219843214978396e-01,
    1.818357216161805012e-01,
    1.531383769920937332e-01,
    1.479819860511658591e-01,
)
#: The smallest positive normal double: smaller inputs (and 0) are read as it.
_SMALLEST_NORMAL = 2.2250738585072014e-308
_MANTISSA_MASK = np.int64(0x000FFFFFFFFFFFFF)
#: Added to the mantissa bits, carries into bit 52 exactly when the mantissa is ≥ √2 (fdlibm's 0x95f64).
_SQRT2_CARRY = np.int64(0x00095F6400000000)
_BIT_52 = np.int64(0x0010000000000000)
_EXPONENT_ONE = np.int64(0x3FF0000000000000)

#: Table indices are held unsigned: numba then skips the wrap-around of negative indices (a compare
#: and a select per dimension and read). Sums stay unsigned, as uint64 + int64 would be a float.
_ONE = np.uint64(1)


@numba.njit(**INLINE_CONTRACT)
def cmf_scalar(wavelength, nodes):
    """The CMFs at ``wavelength`` (nm) in the three columns of ``nodes`` (x̄, ȳ, z̄, or their linear
    sRGB): linear between the 1 nm nodes (471, 3), zero outside."""
    if not (wavelength >= _FIRST_NM and wavelength <= _LAST_NM):
        return 0.0, 0.0, 0.0
    offset = wavelength - _FIRST_NM
    node = min(int(offset), 469)
    t = offset - node
    i = np.uint64(node)
    j = i + _ONE
    return (
        nodes[i, 0] + t * (nodes[j, 0] - nodes[i, 0]),
        nodes[i, 1] + t * (nodes[j, 1] - nodes[i, 1]),
        nodes[i, 2] + t * (nodes[j, 2] - nodes[i, 2]),
    )


@numba.njit(**INLINE_CONTRACT)
def cumulative_cmf_scalar(wavelength, nodes, cumulative):
    """C(λ) = ∫ from 360 nm to λ of cmf, exactly for the linear interpolant (``cumulative`` at the
    nodes; both in the same three columns as ``nodes``)."""
    if not (wavelength > _FIRST_NM):
        return 0.0, 0.0, 0.0
    if wavelength >= _LAST_NM:
        return cumulative[470, 0], cumulative[470, 1], cumulative[470, 2]
    offset = wavelength - _FIRST_NM
    node = min(int(offset), 469)
    t = offset - node
    i = np.uint64(node)
    h = 0.5 * t * t
    j = i + _ONE
    return (
        cumulative[i, 0] + t * nodes[i, 0] + h * (nodes[j, 0] - nodes[i, 0]),
        cumulative[i, 1] + t * nodes[i, 1] + h * (nodes[j, 1] - nodes[i, 1]),
        cumulative[i, 2] + t * nodes[i, 2] + h * (nodes[j, 2] - nodes[i, 2]),
    )


@numba.njit(**INLINE_CONTRACT)
def pseudo_angle_scalar(dx, dy):
    """A monotonic stand-in for atan2(dy, dx) mod 2π, in [0, 4): one division, no arctangent, and
    no branches (the quadrant's offset and ratio by selects, so a loop of it vectorises)."""
    upper = dy >= 0.0
    right = dx >= 0.0
    # Quadrants 0 … 3 counter-clockwise from +x: the offset, then the ratio that rises from 0 to 1.
    base = (0.0 if right else 1.0) if upper else (3.0 if right else 2.0)
    numerator = (dy if right else -dx) if upper else (dx if right else -dy)
    denominator = (dx + dy if right else dy - dx) if upper else (dx - dy if right else -dx - dy)
    return base + (numerator / denominator if denominator > 0.0 else 0.0)


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_shift_scalar(
    r,
    g,
    b,
    doppler,
    locus_psi,
    bin_start,
    segment_inverse,
    nodes,
    cmf_rgb,
    cumulative,
    to_xyz,
    to_rgb,
    purple_inverse,
    params,
    block_inverse,
):
    """D⁴·rgb' of the dominant-wavelength spectrum of (r, g, b) (≥ 0) seen with Doppler factor D
    (the tables of :func:`terrell.colour.dominant_wavelength.kernel_tables`): its three steps,
    :func:`dominant_wavelength_hue_scalar`, :func:`dominant_wavelength_spikes_scalar` and
    :func:`dominant_wavelength_spectrum_scalar`."""
    x, y, z, psi = dominant_wavelength_hue_scalar(r, g, b, *hue_constants(to_xyz, params))
    weight, wavelength, h0, h1, h2 = dominant_wavelength_spikes_scalar(
        x, y, z, psi, locus_psi, bin_start, segment_inverse, purple_inverse, params, block_inverse
    )
    return dominant_wavelength_spectrum_scalar(
        weight, wavelength, h0, h1, h2, doppler, nodes, cmf_rgb, cumulative, to_rgb, params
    )


@numba.njit(**INLINE_CONTRACT)
def hue_constants(to_xyz, params):
    """The numbers :func:`dominant_wavelength_hue_scalar` reads, as two tuples: ``to_xyz`` row by
    row, and (white x, white y, ψ of the first locus wavelength, Φx, Φy, Φz)."""
    return (
        (
            to_xyz[0, 0],
            to_xyz[0, 1],
            to_xyz[0, 2],
            to_xyz[1, 0],
            to_xyz[1, 1],
            to_xyz[1, 2],
            to_xyz[2, 0],
            to_xyz[2, 1],
            to_xyz[2, 2],
        ),
        (params[0], params[1], params[2], params[5], params[6], params[7]),
    )


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_hue_scalar(r, g, b, to_xyz, constants):
    """The first step of the dominant-wavelength stage, arithmetic alone (no branches, no table
    reads: a loop of it over a row vectorises): the colour's XYZ and its hue ψ in [0, 4), the
    pseudo-angle round the white from the locus's first wavelength; ψ = −1 for a grey colour (its
    hue is rounding noise: all flat part) and −2 for black. ``to_xyz`` and ``constants`` as
    :func:`hue_constants` gives them."""
    # rgb → XYZ against the flat spectrum's white, in spectral units (the flat spectrum 1 is Φ).
    x = to_xyz[0] * r + to_xyz[1] * g + to_xyz[2] * b
    y = to_xyz[3] * r + to_xyz[4] * g + to_xyz[5] * b
    z = to_xyz[6] * r + to_xyz[7] * g + to_xyz[8] * b
    total = x + y + z
    white_x, white_y, psi_first, fx, fy, fz = constants
    # n = XYZ × Φ: the plane through the colour and the white; its size says how far from grey.
    nx = y * fz - z * fy
    ny = z * fx - x * fz
    nz = x * fy - y * fx
    norm2 = nx * nx + ny * ny + nz * nz
    ff = fx * fx + fy * fy + fz * fz
    grey = norm2 <= 1e-24 * (x * x + y * y + z * z) * ff
    # Hue as a pseudo-angle from the locus's first wavelength (it depends on direction only, so the
    # chromaticity's division by X+Y+Z is skipped).
    psi = psi_first - pseudo_angle_scalar(x - white_x * total, y - white_y * total)
    psi = psi + 4.0 if psi < 0.0 else psi
    psi = -1.0 if grey else psi
    psi = psi if total > 0.0 else -2.0
    return x, y, z, psi


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_hue_row(count, r, g, b, to_xyz, params, out_x, out_y, out_z, out_psi):
    """:func:`dominant_wavelength_hue_scalar` of the first ``count`` colours of the rows r, g, b into
    the rows out_x … out_psi."""
    xyz, constants = hue_constants(to_xyz, params)
    for k in range(count):
        out_x[k], out_y[k], out_z[k], out_psi[k] = dominant_wavelength_hue_scalar(r[k], g[k], b[k], xyz, constants)


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_spikes_scalar(
    x, y, z, psi, locus_psi, bin_start, segment_inverse, purple_inverse, params, block_inverse
):
    """The second step of the dominant-wavelength stage: from the colour's XYZ and hue ψ
    (:func:`dominant_wavelength_hue_scalar`), the spectrum at rest as five numbers (s, λ, h₀, h₁, h₂):
    a spike of weight s at λ (nm) and the heights of the three blocks (the flat part, blended near
    grey with the block metamer: :mod:`terrell.colour.dominant_wavelength`, step 4; the spikes'
    weights already carry the blend's 1 − t). A purple's two spikes, at the two ends of the line of
    purples, have λ = −s₂ ≤ 0 in the second place (s at the first end, s₂ at the last): five numbers
    fit the render loop's five rows. Nothing here depends on D."""
    if psi == -2.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0  # black
    fx, fy, fz = params[5], params[6], params[7]
    if psi < 0.0:
        flat = (x * fx + y * fy + z * fz) / (fx * fx + fy * fy + fz * fz)  # grey: all flat part
        return 0.0, 0.0, flat, flat, flat
    # The hue's segment of the locus from the bin table.
    last = locus_psi.shape[0] - 1
    if psi > locus_psi[last]:
        # Purple: two spikes at the ends of the line of purples, plus the flat part.
        weight = max(purple_inverse[0, 0] * x + purple_inverse[0, 1] * y + purple_inverse[0, 2] * z, 0.0)
        weight2 = max(purple_inverse[1, 0] * x + purple_inverse[1, 1] * y + purple_inverse[1, 2] * z, 0.0)
        flat = max(purple_inverse[2, 0] * x + purple_inverse[2, 1] * y + purple_inverse[2, 2] * z, 0.0)
        keep, h0, h1, h2 = _near_grey_blocks(x, y, z, flat, params, block_inverse)
        return keep * weight, -keep * weight2, h0, h1, h2
    bins = bin_start.shape[0]
    lo = np.uint64(bin_start[np.uint64(min(int(psi * params[10]), bins - 1))])
    while lo < last - 1 and locus_psi[lo + _ONE] <= psi:
        lo += _ONE
    # Within the segment: X = α·c_lo + β·c_hi + w·Φ with the segment's precomputed inverse
    # (no division but one): the spike is s = α + β at λ = λ_lo + β/(α + β).
    m = segment_inverse[lo]
    alpha = m[0, 0] * x + m[0, 1] * y + m[0, 2] * z
    beta = m[1, 0] * x + m[1, 1] * y + m[1, 2] * z
    flat = max(m[2, 0] * x + m[2, 1] * y + m[2, 2] * z, 0.0)
    weight = alpha + beta
    if weight > 0.0:
        t = min(max(beta / weight, 0.0), 1.0)
    else:
        weight = 0.0
        t = 0.0
    # The segment as a signed integer: int → float is one instruction, uint64 → float five.
    keep, h0, h1, h2 = _near_grey_blocks(x, y, z, flat, params, block_inverse)
    return keep * weight, params[8] + np.int64(lo) + t, h0, h1, h2


@numba.njit(**INLINE_CONTRACT)
def _near_grey_blocks(x, y, z, flat, params, block_inverse):
    """(1 − t, h₀, h₁, h₂): the spikes' share and the block heights h_k = (1 − t)·w + t·b_k, t the
    smoothstep of the purity p = 1 − w·|Φ|₁/(X+Y+Z) from 1 at p_full to 0 at p_none, b = B⁻¹·XYZ."""
    purity = 1.0 - flat * (params[5] + params[6] + params[7]) / (x + y + z)
    if purity >= params[14]:
        return 1.0, flat, flat, flat  # saturated enough: the paper's spikes and flat part alone
    u = min(max((purity - params[13]) / (params[14] - params[13]), 0.0), 1.0)
    share = 1.0 - u * u * (3.0 - 2.0 * u)
    keep = 1.0 - share
    h0 = keep * flat + share * (block_inverse[0, 0] * x + block_inverse[0, 1] * y + block_inverse[0, 2] * z)
    h1 = keep * flat + share * (block_inverse[1, 0] * x + block_inverse[1, 1] * y + block_inverse[1, 2] * z)
    h2 = keep * flat + share * (block_inverse[2, 0] * x + block_inverse[2, 1] * y + block_inverse[2, 2] * z)
    return keep, h0, h1, h2


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_spikes_row(
    count, locus_psi, bin_start, segment_inverse, purple_inverse, params, block_inverse, x, y, z, psi, out4
):
    """:func:`dominant_wavelength_spikes_scalar` of the first ``count`` entries of the rows x, y, z, ψ,
    in place: they and ``out4`` become s, λ, h₀, h₁ and h₂."""
    for k in range(count):
        x[k], y[k], z[k], psi[k], out4[k] = dominant_wavelength_spikes_scalar(
            x[k], y[k], z[k], psi[k], locus_psi, bin_start, segment_inverse, purple_inverse, params, block_inverse
        )


@numba.njit(**INLINE_CONTRACT)
def dominant_wavelength_spectrum_scalar(
    weight, wavelength, h0, h1, h2, doppler, nodes, cmf_rgb, cumulative, to_rgb, params
):
    """The last step of the dominant-wavelength stage: D⁴·rgb' of the spikes and blocks of
    :func:`dominant_wavelength_spikes_scalar` seen with Doppler factor D. The spikes move to Dλ (their
    colour straight from the CMFs' sRGB: no XYZ → RGB step at the end of the chain), the blocks'
    edges to D·e_k at heights h_k/D (one flat band [Dλ_min, Dλ_max] when the heights are equal)."""
    out_r = out_g = out_b = 0.0
    if weight > 0.0:
        # The spike; a purple's first (λ ≤ 0 in its place) at the first end of the line of purples.
        sr, sg, sb = cmf_scalar(doppler * (wavelength if wavelength > 0.0 else params[8]), cmf_rgb)
        out_r = weight * sr
        out_g = weight * sg
        out_b = weight * sb
    if wavelength < 0.0:
        # A purple's second spike, s₂ = −λ, at the last end.
        sr, sg, sb = cmf_scalar(doppler * params[9], cmf_rgb)
        out_r -= wavelength * sr
        out_g -= wavelength * sg
        out_b -= wavelength * sb
    if h0 > 0.0 or h1 > 0.0 or h2 > 0.0:
        # The band's integral as a difference in XYZ, then to sRGB: where the band ends near an end of
        # the CMFs the two integrals all but cancel, and in XYZ they cancel as the exact path's do.
        hx, hy, hz = cumulative_cmf_scalar(doppler * params[4], nodes, cumulative)
        lx, ly, lz = cumulative_cmf_scalar(doppler * params[3], nodes, cumulative)
        ox = h2 * hx - h0 * lx
        oy = h2 * hy - h0 * ly
        oz = h2 * hz - h0 * lz
        if h0 != h1 or h1 != h2:
            # Blocks of different heights: Σ h_k [C(D e_{k+1}) − C(D e_k)] adds the inner edges' steps.
            ax, ay, az = cumulative_cmf_scalar(doppler * params[11], nodes, cumulative)
            bx, by, bz = cumulative_cmf_scalar(doppler * params[12], nodes, cumulative)
            ox += (h0 - h1) * ax + (h1 - h2) * bx
            oy += (h0 - h1) * ay + (h1 - h2) * by
            oz += (h0 - h1) * az + (h1 - h2) * bz
        k = 1.0 / doppler
        ox *= k
        oy *= k
        oz *= k
        out_r += to_rgb[0, 0] * ox + to_rgb[0, 1] * oy + to_rgb[0, 2] * oz
        out_g += to_rgb[1, 0] * ox + to_rgb[1, 1] * oy + to_rgb[1, 2] * oz
        out_b += to_rgb[2, 0] * ox + to_rgb[2, 1] * oy + to_rgb[2, 2] * oz
    return out_r, out_g, out_b


@numba.njit(**INLINE_CONTRACT)
def log_scalar(x):
    """ln x for x > 0, to within 1 ulp of the correctly rounded value (fdlibm's ``__ieee754_log``),
    with no branches and no call: a loop over many x (the render loop's row of ln D) vectorises,
    which libm's ``log`` does not. Inputs below the smallest normal double (and 0) give its ln,
    −708.4; inf and NaN are not handled (D is finite and positive).
    """
    x = max(x, _SMALLEST_NORMAL)
    # x = 2^k·m with m in [√2/2, √2): the exponent and mantissa bits, with m halved (k one more)
    # when the mantissa is ≥ √2, so that f = m − 1 is small either side of 0.
    bits = np.float64(x).view(np.int64)
    mantissa = bits & _MANTISSA_MASK
    carry = (mantissa + _SQRT2_CARRY) & _BIT_52
    m = np.int64(mantissa | (carry ^ _EXPONENT_ONE)).view(np.float64)
    k = float((bits >> 52) - 1023 + (carry >> 52))
    # ln(1 + f) = f − f²/2 + s·(f²/2 + R(s²)), s = f/(2 + f), R the minimax polynomial.
    f = m - 1.0
    s = f / (2.0 + f)
    z = s * s
    w = z * z
    c = _LOG_COEFFICIENTS
    even = w * (c[1] + w * (c[3] + w * c[5]))
    odd = z * (c[0] + w * (c[2] + w * (c[4] + w * c[6])))
    half_square = 0.5 * f * f
    return k * _LN2_HI - ((half_square - (s * (half_square + odd + even) + k * _LN2_LO)) - f)


@numba.njit(**INLINE_CONTRACT)
def _log_index(log_doppler, table_params, count):
    # Position on the uniform ln D grid, clamped to the table (colour beyond its ends is frozen).
    position = (log_doppler - table_params[0]) * table_params[1]
    if not (position > 0.0):
        return 0, 0.0
    if position >= count - 1:
        return count - 2, 1.0
    k = int(position)
    return k, position - k


@numba.njit(**INLINE_CONTRACT)
def matrix_shift_scalar(r, g, b, log_doppler, matrices, table_params):
    """D⁴·rgb' = M(ln D)·(r, g, b), M interpolated linearly between the table's ln D nodes
    (``log_doppler`` = ln D)."""
    k, t = _log_index(log_doppler, table_params, matrices.shape[0])
    s = 1.0 - t
    out_r = 0.0
    out_g = 0.0
    out_b = 0.0
    for c in range(3):
        m0 = s * matrices[k, 0, c] + t * matrices[k + 1, 0, c]
        m1 = s * matrices[k, 1, c] + t * matrices[k + 1, 1, c]
        m2 = s * matrices[k, 2, c] + t * matrices[k + 1, 2, c]
        v = r if c == 0 else (g if c == 1 else b)
        out_r += m0 * v
        out_g += m1 * v
        out_b += m2 * v
    return out_r, out_g, out_b


@numba.njit(**INLINE_CONTRACT)
def matrix_cubic_shift_scalar(r, g, b, log_doppler, matrices, table_params):
    """:func:`matrix_shift_scalar` with M interpolated by the cubic through the four nearest ln D
    nodes (clamped at the table's ends): for spectral bands, whose colour can change with D as steeply
    as e^{−x ln D} (Wien's tail, x = hc/λkT up to ~90), where the linear interpolation's error
    h²x²/8 reaches 1e-3 and the cubic's 0.023·(hx)⁴ stays near 1e-5."""
    k, t = _log_index(log_doppler, table_params, matrices.shape[0])
    last = matrices.shape[0] - 1
    # Lagrange weights of the nodes k − 1 … k + 2 at k + t.
    w0 = -t * (t - 1.0) * (t - 2.0) / 6.0
    w1 = (t + 1.0) * (t - 1.0) * (t - 2.0) / 2.0
    w2 = -(t + 1.0) * t * (t - 2.0) / 2.0
    w3 = (t + 1.0) * t * (t - 1.0) / 6.0
    k0 = max(k - 1, 0)
    k3 = min(k + 2, last)
    out_r = 0.0
    out_g = 0.0
    out_b = 0.0
    for c in range(3):
        m0 = w0 * matrices[k0, 0, c] + w1 * matrices[k, 0, c] + w2 * matrices[k + 1, 0, c] + w3 * matrices[k3, 0, c]
        m1 = w0 * matrices[k0, 1, c] + w1 * matrices[k, 1, c] + w2 * matrices[k + 1, 1, c] + w3 * matrices[k3, 1, c]
        m2 = w0 * matrices[k0, 2, c] + w1 * matrices[k, 2, c] + w2 * matrices[k + 1, 2, c] + w3 * matrices[k3, 2, c]
        v = r if c == 0 else (g if c == 1 else b)
        out_r += m0 * v
        out_g += m1 * v
        out_b += m2 * v
    return out_r, out_g, out_b


@numba.njit(**INLINE_CONTRACT)
def chroma_table_shift_scalar(r, g, b, log_doppler, table, resolution, count, table_params):
    """D⁴·rgb' from the chroma table over (max channel, ratios a and b to it, ln D) × max
    (``log_doppler`` = ln D): :func:`chroma_coordinates_scalar`, :func:`chroma_cell_scalar`, then
    :func:`chroma_table_from_cell_scalar`. ``table`` is the (3, R, R, N_D, 3) table read flat, with
    R = ``resolution`` and N_D = ``count``; ``table_params`` = [ln D of its first node, 1/step]."""
    channel, m, pa, pb = chroma_coordinates_scalar(r, g, b, resolution)
    m, offset, ta, tb, td = chroma_cell_scalar(channel, m, pa, pb, log_doppler, resolution, count, table_params)
    return chroma_table_from_cell_scalar(m, offset, ta, tb, td, table, resolution, count)


@numba.njit(**INLINE_CONTRACT)
def chroma_coordinates_scalar(r, g, b, resolution):
    """The first step of the chroma-table stage, arithmetic alone (a loop of it vectorises): the
    colour's largest channel i (0, 1 or 2, as a float), its value m and the next two channels
    (cyclically) as ratios to it, in table cells (0 … ``resolution`` − 1)."""
    r = max(r, 0.0)
    g = max(g, 0.0)
    b = max(b, 0.0)
    r_max = (r >= g) & (r >= b)
    g_max = ~r_max & (g >= b)
    channel = 0.0 if r_max else (1.0 if g_max else 2.0)
    m = r if r_max else (g if g_max else b)
    p = g if r_max else (b if g_max else r)
    q = b if r_max else (r if g_max else g)
    scale = (resolution - 1) / m if m > 0.0 else 0.0
    return channel, m, p * scale, q * scale


@numba.njit(**INLINE_CONTRACT)
def chroma_coordinates_row(count, r, g, b, resolution, out_channel, out_m, out_a, out_b):
    """:func:`chroma_coordinates_scalar` of the first ``count`` colours of the rows r, g, b into the
    rows out_channel … out_b."""
    for k in range(count):
        out_channel[k], out_m[k], out_a[k], out_b[k] = chroma_coordinates_scalar(r[k], g[k], b[k], resolution)


@numba.njit(**INLINE_CONTRACT)
def chroma_cell_scalar(channel, m, pa, pb, log_doppler, resolution, count, table_params):
    """The second step of the chroma-table stage: from the coordinates of
    :func:`chroma_coordinates_scalar` and ln D, the table cell and the place in it, as (m, offset,
    t_a, t_b, t_D): the flat offset of the cell's first corner (a whole number, exact in a double)
    and the three fractions."""
    # Signed cells for the fractions (int → float is one instruction, uint64 → float five).
    cell_a = min(int(pa), resolution - 2)
    cell_b = min(int(pb), resolution - 2)
    k, td = _log_index(log_doppler, table_params, count)
    offset = (((int(channel) * resolution + cell_a) * resolution + cell_b) * count + k) * 3
    return m, float(offset), pa - cell_a, pb - cell_b, td


@numba.njit(**INLINE_CONTRACT)
def chroma_cell_row(samples, log_doppler, resolution, count, table_params, channel, m, pa, pb, out_td):
    """:func:`chroma_cell_scalar` of the first ``samples`` entries of the rows, in place: channel, m,
    pa, pb become m, offset, t_a, t_b, and t_D goes to ``out_td``."""
    for k in range(samples):
        channel[k], m[k], pa[k], pb[k], out_td[k] = chroma_cell_scalar(
            channel[k], m[k], pa[k], pb[k], log_doppler[k], resolution, count, table_params
        )


@numba.njit(**INLINE_CONTRACT)
def chroma_table_from_cell_scalar(m, offset, ta, tb, td, table, resolution, count):
    """The last step of the chroma-table stage: the table's trilinear value in the cell of
    :func:`chroma_cell_scalar`, times m."""
    if not (m > 0.0):
        return 0.0, 0.0, 0.0
    # Strides of the flat table: the next D node, the next b cell, the next a cell.
    step_d = np.uint64(3)
    step_b = np.uint64(3 * count)
    step_a = step_b * np.uint64(resolution)
    first = np.uint64(int(offset))
    # Trilinear: eight corners, weights the products of the three 1-D ones.
    ua, ub, ud = 1.0 - ta, 1.0 - tb, 1.0 - td
    weights = (
        ua * ub * ud,
        ua * ub * td,
        ua * tb * ud,
        ua * tb * td,
        ta * ub * ud,
        ta * ub * td,
        ta * tb * ud,
        ta * tb * td,
    )
    return (
        m * _trilinear(table, first, step_a, step_b, step_d, weights),
        m * _trilinear(table, first + _ONE, step_a, step_b, step_d, weights),
        m * _trilinear(table, first + _ONE + _ONE, step_a, step_b, step_d, weights),
    )


@numba.njit(**INLINE_CONTRACT)
def gamut_map_scalar(r, g, b):
    """Bring a linear colour into the sRGB gamut (no negative component) at constant luminance.

    Spectral colours after a shift lie outside sRGB; mixing in grey of the same luminance, just enough
    for the smallest component to reach 0, keeps hue and brightness (a clip would change both). A
    colour with no positive luminance becomes black. NaN never comes out.
    """
    low = min(r, min(g, b))
    if low >= 0.0:
        return r, g, b
    luminance = _LUMA_R * r + _LUMA_G * g + _LUMA_B * b
    if not (luminance > 0.0):
        return 0.0, 0.0, 0.0
    t = luminance / (luminance - low)
    return (
        max(luminance + t * (r - luminance), 0.0),
        max(luminance + t * (g - luminance), 0.0),
        max(luminance + t * (b - luminance), 0.0),
    )


@numba.njit(**INLINE_CONTRACT)
def planck_rgb_scalar(temperature, table, params):
    """Linear sRGB of e^log_scale × B_λ(·, T) (:func:`terrell.colour.blackbody.blackbody_rgb`), from the
    Planck table ``table`` (n, 2, 3): ln ∫B cmf dλ (``[:, 0]``) by cubic Hermite interpolation over
    ln T with its exact slopes (``[:, 1]``), then exp and the table's 3×3 matrix. ``table`` and
    ``params`` are :meth:`~terrell.colour.blackbody.PlanckTable.kernel_table` and
    :meth:`~terrell.colour.blackbody.PlanckTable.kernel_params`.

    Below the table (T < 10 K, or T ≤ 0) the colour is black; above it ln ∫B cmf dλ continues along
    its last slope (the Rayleigh–Jeans law, ∝ T)."""
    if not (temperature > 0.0):
        return 0.0, 0.0, 0.0
    position = (math.log(temperature) - params[0]) * params[1]
    if not (position >= 0.0):
        return 0.0, 0.0, 0.0
    last = table.shape[0] - 1
    step = params[2]
    log_scale = params[3]
    if position < last:
        # The cell and the cubic Hermite basis on [0, 1] (the slopes are per ln T, so times the step).
        k = int(position)
        t = position - k
        h00 = (1.0 + 2.0 * t) * (1.0 - t) * (1.0 - t)
        h10 = t * (1.0 - t) * (1.0 - t) * step
        h01 = t * t * (3.0 - 2.0 * t)
        h11 = t * t * (t - 1.0) * step
    else:
        # Past the table: on along the last node's slope.
        k = last - 1
        h00, h10, h01, h11 = 0.0, 0.0, 1.0, (position - last) * step
    x = math.exp(_hermite(table, k, 0, h00, h10, h01, h11) + log_scale)
    y = math.exp(_hermite(table, k, 1, h00, h10, h01, h11) + log_scale)
    z = math.exp(_hermite(table, k, 2, h00, h10, h01, h11) + log_scale)
    return (
        params[4] * x + params[5] * y + params[6] * z,
        params[7] * x + params[8] * y + params[9] * z,
        params[10] * x + params[11] * y + params[12] * z,
    )


@numba.njit(**INLINE_CONTRACT)
def planck_shift_scalar(temperature, doppler, table, params):
    """The colour stage of temperature panoramas: D⁴·rgb of the blackbody at T seen with Doppler
    factor D, the colour change alone as every stage returns it (docs/design.md §4).

    With λ' = Dλ and L'_λ = D⁻⁵ L_λ, the spectrum seen is D⁻⁵ B(λ'/D, T) = B(λ', T/D): a blackbody
    at T/D, so rgb' = rgb(T/D) and the stage returns D⁴·rgb(T/D). ``params[13]`` = 0 turns the shift
    off (rgb(T): geometry and searchlight); ``params[14]`` = 1 rescales the shifted colour to the
    luminance at rest (``effects="doppler"``)."""
    if params[13] == 0.0:
        return planck_rgb_scalar(temperature, table, params)
    d4 = doppler * doppler * doppler * doppler
    r, g, b = planck_rgb_scalar(temperature / doppler, table, params)
    r *= d4
    g *= d4
    b *= d4
    if params[14] != 0.0:
        # Colour alone: the shifted colour at the luminance it had at rest.
        rr, rg, rb = planck_rgb_scalar(temperature, table, params)
        rest = _LUMA_R * rr + _LUMA_G * rg + _LUMA_B * rb
        seen = _LUMA_R * r + _LUMA_G * g + _LUMA_B * b
        k = rest / seen if seen > 0.0 else 0.0
        r *= k
        g *= k
        b *= k
    return r, g, b


@numba.njit(**INLINE_CONTRACT)
def _hermite(table, k, c, h00, h10, h01, h11):
    """Channel c of the Planck table between nodes k and k + 1 with the Hermite weights given."""
    return h00 * table[k, 0, c] + h10 * table[k, 1, c] + h01 * table[k + 1, 0, c] + h11 * table[k + 1, 1, c]


@numba.njit(**INLINE_CONTRACT)
def _trilinear(table, first, step_a, step_b, step_d, weights):
    """One channel of the flat chroma table's eight corners from ``first`` (its offset at the cell's
    first corner), weighted."""
    w000, w001, w010, w011, w100, w101, w110, w111 = weights
    return (
        w000 * table[first]
        + w001 * table[first + step_d]
        + w010 * table[first + step_b]
        + w011 * table[first + step_b + step_d]
        + w100 * table[first + step_a]
        + w101 * table[first + step_a + step_d]
        + w110 * table[first + step_a + step_b]
        + w111 * table[first + step_a + step_b + step_d]
    )

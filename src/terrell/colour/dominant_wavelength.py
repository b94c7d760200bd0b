"""The dominant-wavelength spectral model (the paper's choice) and its closed-form Doppler shift.

Weiskopf, Kobras & Ruder (2000, §5.3) reconstruct a spectrum from each RGB colour as Foley et al. do:
a spike at the colour's dominant wavelength λ_d on top of a flat part. Colour = spike (the saturated
part) + white (the unsaturated part); the flat part is widened beyond the visible, to a band
[λ_min, λ_max], so that colour survives the Doppler shift instead of sliding out of the window.

Decomposition (docs/design.md §4):

1. rgb → XYZ adapted to the flat spectrum's own white W_E (:mod:`terrell.colour.equal_energy`), so that
   grey is the flat part alone and the model is the identity at D = 1.
2. On the chromaticity diagram, the ray from the white through the colour meets the spectral locus at
   λ_d ∈ [380, 699] nm (the CIE locus is frozen beyond 699 nm: longer wavelengths have the same
   chromaticity, so λ_d stops there). The locus between two tabulated wavelengths is a straight
   segment (the CMFs are piecewise linear and chromaticity is a projective map), and λ_d within it is
   where the plane through the colour and the white (in XYZ) cuts the linear CMF: exact, no search.
3. XYZ = s·cmf(λ_d) + w·Φ, with Φ = ∫cmf dλ the flat part's XYZ at unit height: two non-negative
   weights. Purples (the ray meets the line of purples instead) have no dominant wavelength; they get
   two spikes at the ends of that line, XYZ = s₁·cmf(380) + s₂·cmf(699) + w·Φ — never a negative spike.

4. Near grey the spike gives way to blocks. A colour of low excitation purity p (the spikes' share
   of X+Y+Z) has a spike of weight ~p/‖cmf(λ_d)‖: at the ends of the locus, where the CMFs are small,
   a huge spike on a flat part, which a small shift moves to where the CMFs are large (a purple
   3 ΔE from grey has a 380 nm spike 1300 times the flat part's height per nm, seen at D = 1.1 as a
   vivid blue). So the hue, undefined at grey, and the spike's weight, unbounded at the locus's ends,
   turned near-grey noise into confetti (99th-percentile spread 30× its rest value at D = 1.1–1.2).
   Below :data:`NEAR_GREY_PURITY` the spectrum blends (weight t, smoothstep in p from 1 at p ≤ 0.1 to
   0 at p ≥ 0.3) into the *block* metamer of the same colour: three constant heights b_k over the
   blocks [λ_min, 490], [490, 590], [590, λ_max] nm (:data:`BLOCK_EDGES_NM`), b = B⁻¹·XYZ with B's
   columns the blocks' XYZ. A block spectrum's deviation from flat is bounded by its deviation
   anywhere in the visible, and a shift can only move block edges, never bring a spike into view:
   on 128 ± 3 noise the seen spread stays below its rest value at every D (measured, ≤ 0.9×). Grey is
   the flat part alone either way (b_k = w), so the mapping is continuous and the identity at D = 1
   holds (both metamers reproduce XYZ). The blend is linear in the spectrum, so the shift stays
   closed form: L = (1 − t)·spikes + Σ_k h_k·1[e_k, e_{k+1}], h_k = (1 − t)·w + t·b_k.

Shift: with λ' = Dλ and L'_λ(λ') = D⁻⁵ L_λ(λ'/D), a spike of weight s keeps its shape and scales by
D⁻⁴, a block by D⁻⁵ over its shifted edges:

    XYZ' = D⁻⁴ (1 − t)[s·cmf(D λ_d) + s₂·cmf(D λ₂)] + D⁻⁵ Σ_k h_k·[C(D e_{k+1}) − C(D e_k)],

C the cumulative CMF integral (:func:`terrell.colour.cmf.cumulative_cmf`), e₀ = λ_min, e₃ = λ_max:
O(1) per colour.

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, "Real-world relativity: image-based special relativistic
  visualization", IEEE Visualization 2000, §5.3 (dominant wavelength, the widened flat part).
- J. D. Foley, A. van Dam, S. K. Feiner, J. F. Hughes, *Computer Graphics: Principles and Practice*,
  2nd ed., §13.2.2 (dominant wavelength, excitation purity, the line of purples).
- CIE 015:2018, *Colorimetry*, §9.1 (dominant and complementary wavelength).
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import cmf, cmf_table, cumulative_cmf
from terrell.colour.equal_energy import (
    EQUAL_ENERGY_WHITE_XYZ,
    LINEAR_SRGB_TO_XYZ_E,
    SPECTRUM_NORMALISATION,
    XYZ_E_TO_LINEAR_SRGB,
)
from terrell.options import DEFAULT_BAND_NM, check_band

__all__ = [
    "LOCUS_FIRST_NM",
    "LOCUS_LAST_NM",
    "NEAR_GREY_PURITY",
    "BLOCK_EDGES_NM",
    "Decomposition",
    "DominantTables",
    "decompose",
    "dominant_wavelength_rgb_exact",
    "kernel_tables",
]

#: Shortest and longest wavelengths a spike may sit at (nm): the ends of the line of purples. Beyond
#: 699 nm the CIE 1931 locus does not move any more (chromaticities equal to 1e-7), so a dominant
#: wavelength there would be ill defined. At the violet end the locus barely moves below 380 nm
#: (0.003 in x from 360 to 380 nm) while the CMFs fall tenfold, so a spike there would need a huge
#: weight that a slight redshift would turn into a flash of blue; 380 nm, the usual start of the
#: visible, bounds it.
LOCUS_FIRST_NM = 380
LOCUS_LAST_NM = 699

#: Excitation purities (p_full, p_none) between which a colour's spectrum goes from all blocks to all
#: spikes (smoothstep in p; module docstring, step 4). 128 ± 3 noise reaches p = 0.05, ± 10 p = 0.16;
#: up to 0.1 the gain near grey is below 1 (measured), above 0.3 the paper's model is untouched.
NEAR_GREY_PURITY = (0.1, 0.3)
#: The inner edges of the three blocks (nm): the blue, green and red thirds of the visible, where the
#: dominant wavelengths of the sRGB primaries lie (blue ~465, green ~550, red ~610 nm).
BLOCK_EDGES_NM = (490.0, 590.0)

#: Bins of the hue lookup of the compiled stage (:func:`kernel_tables`): most bins hold one or two
#: locus segments, so the walk to a colour's segment is a step or two.
_HUE_BINS = 16384

#: Below this |colour × white| / (|colour| |white|) (the sine of the angle between them in XYZ) a
#: colour counts as grey: its hue angle is then rounding noise and it is all flat part.
_GREY_SINE = 1e-12


class Decomposition:
    """A colour as spike(s) + flat part: L(λ) = s·δ(λ − λ_d) + s₂·δ(λ − λ₂) + w·1[λ_min, λ_max](λ),
    and its near-grey blend with blocks (module docstring, step 4).

    Attributes (arrays of the input's leading shape): ``wavelength_nm`` λ_d, ``weight`` s,
    ``second_wavelength_nm`` λ₂ (= 699 for purples, else λ_d), ``second_weight`` s₂ (0 unless purple),
    ``flat`` w (spectral radiance per nm), ``purple`` (bool), ``purity`` p (the spikes' share of
    X+Y+Z, 0 for grey), ``block_share`` t ∈ [0, 1] and ``blocks`` b (..., 3), the block metamer's
    heights. The spectrum the model shifts is (1 − t)·spikes + Σ_k ((1 − t)·w + t·b_k)·block_k. Units:
    spike weights are the spike's integral (radiance); 1 in ``flat`` and ``blocks`` is the flat
    spectrum of sRGB white (1, 1, 1).
    """

    def __init__(
        self, wavelength_nm, weight, second_wavelength_nm, second_weight, flat, purple, purity, block_share, blocks
    ):
        self.wavelength_nm = wavelength_nm
        self.weight = weight
        self.second_wavelength_nm = second_wavelength_nm
        self.second_weight = second_weight
        self.flat = flat
        self.purple = purple
        self.purity = purity
        self.block_share = block_share
        self.blocks = blocks

    @property
    def block_heights(self):
        """h_k = (1 − t)·w + t·b_k (..., 3): the heights of the three blocks of the shifted spectrum."""
        t = self.block_share[..., np.newaxis]
        return (1.0 - t) * self.flat[..., np.newaxis] + t * self.blocks


def decompose(rgb: ArrayLike, band_nm: tuple[float, float] = DEFAULT_BAND_NM) -> Decomposition:
    """Split linear sRGB colours (..., 3) into spike(s) and flat part, and their block metamer (see
    the module docstring).

    Negative components are clipped to 0 first (no spectrum has negative power). The spikes and the
    flat part do not depend on the band as long as the band covers the visible
    (:func:`terrell.options.check_band`); the blocks do, a little, through the outer blocks' ends.
    """
    values = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, None)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    shape = values.shape[:-1]
    xyz = (values.reshape(-1, 3) @ LINEAR_SRGB_TO_XYZ_E.T) * SPECTRUM_NORMALISATION
    tables = _tables()
    flat_xyz = tables["flat_xyz"]
    # Hue angle around the white, measured from the 380 nm end along the locus (0 … 2π).
    phi = _locus_angle(xyz, tables)
    segment = np.clip(np.searchsorted(tables["phi"], phi, side="right") - 1, 0, tables["phi"].size - 2)
    purple = phi > tables["phi"][-1]
    # λ_d within the segment: the plane through the colour and the white, n = X × Φ, cuts the linear
    # CMF (1 − t)·c_i + t·c_{i+1} where n·c = 0.
    normal = np.cross(xyz, flat_xyz)
    locus = tables["locus_xyz"]
    d0 = np.einsum("ij,ij->i", normal, locus[segment])
    d1 = np.einsum("ij,ij->i", normal, locus[segment + 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.where(d0 != d1, d0 / (d0 - d1), 0.0), 0.0, 1.0)
    wavelength = LOCUS_FIRST_NM + segment + t
    spike = cmf(wavelength)
    # XYZ = s·q + w·Φ (consistent: the three lie in one plane), by the normal equations.
    qq = np.einsum("ij,ij->i", spike, spike)
    qf = spike @ flat_xyz
    ff = flat_xyz @ flat_xyz
    qx = np.einsum("ij,ij->i", spike, xyz)
    fx = xyz @ flat_xyz
    det = qq * ff - qf * qf
    with np.errstate(invalid="ignore", divide="ignore"):
        weight = np.where(det > 0, (qx * ff - qf * fx) / det, 0.0)
        flat = np.where(det > 0, (qq * fx - qf * qx) / det, fx / ff)
    # Purples: two spikes at the ends of the line of purples and the flat part.
    two = xyz @ tables["purple_inverse"].T
    weight = np.where(purple, two[:, 0], weight)
    second_weight = np.where(purple, two[:, 1], 0.0)
    flat = np.where(purple, two[:, 2], flat)
    wavelength = np.where(purple, float(LOCUS_FIRST_NM), wavelength)
    second = np.where(purple, float(LOCUS_LAST_NM), wavelength)
    # Greys: all flat part (their hue angle is noise).
    norm = np.linalg.norm(xyz, axis=1) * math.sqrt(ff)
    with np.errstate(invalid="ignore", divide="ignore"):
        grey = ~(np.linalg.norm(normal, axis=1) > _GREY_SINE * norm)
    weight = np.where(grey, 0.0, np.maximum(weight, 0.0))
    second_weight = np.where(grey, 0.0, np.maximum(second_weight, 0.0))
    flat = np.where(grey, fx / ff, np.maximum(flat, 0.0))
    purple = purple & ~grey
    # Near grey: the share of the block metamer, from the purity (the flat part's complement in X+Y+Z).
    total = xyz.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        purity = np.where(total > 0.0, np.clip(1.0 - flat * flat_xyz.sum() / total, 0.0, 1.0), 0.0)
    block_share = _block_share(purity)
    blocks = xyz @ _block_inverse(check_band(band_nm)).T
    return Decomposition(
        wavelength.reshape(shape),
        weight.reshape(shape),
        second.reshape(shape),
        second_weight.reshape(shape),
        flat.reshape(shape),
        purple.reshape(shape),
        purity.reshape(shape),
        block_share.reshape(shape),
        blocks.reshape(shape + (3,)),
    )


def dominant_wavelength_rgb_exact(
    rgb: ArrayLike, doppler_factor: ArrayLike, band_nm: tuple[float, float] = DEFAULT_BAND_NM
) -> NDArray[np.float64]:
    """Doppler-shifted linear sRGB of the dominant-wavelength spectrum, by the closed form.

    Returns D⁴·rgb': the colour change alone, without the searchlight factor D⁻⁴ (multiply by
    D⁻⁴ for the full transform). Not gamut-mapped: spectral colours outside sRGB have negative
    components.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear sRGB in the object frame (negatives clipped to 0).
    doppler_factor : array_like, broadcastable to rgb's leading shape
        D = λ_observed/λ_rest, > 0.
    band_nm : (float, float)
        The flat part's band [λ_min, λ_max] in nm (:func:`terrell.options.check_band`).
    """
    low, high = check_band(band_nm)
    values = np.asarray(rgb, dtype=np.float64)
    parts = decompose(values, (low, high))
    doppler = np.broadcast_to(np.asarray(doppler_factor, dtype=np.float64), parts.flat.shape)
    if not np.all(np.isfinite(doppler) & (doppler > 0.0)):
        raise ValueError("doppler_factor must be finite and > 0")
    d = doppler[..., np.newaxis]
    spikes = 1.0 - parts.block_share[..., np.newaxis]
    # The blocks' edges seen through D: each block's integral is a difference of the cumulative CMF.
    edges = [low, *BLOCK_EDGES_NM, high]
    cumulative = [cumulative_cmf(doppler * edge) for edge in edges]
    heights = parts.block_heights
    blocks = sum(heights[..., k, np.newaxis] * (cumulative[k + 1] - cumulative[k]) for k in range(3))
    xyz = (
        spikes * parts.weight[..., np.newaxis] * cmf(doppler * parts.wavelength_nm)
        + spikes * parts.second_weight[..., np.newaxis] * cmf(doppler * parts.second_wavelength_nm)
        + blocks / d
    )
    return (xyz / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


class DominantTables(NamedTuple):
    """The arrays of the compiled dominant-wavelength stage, by name (:func:`kernel_tables`); the
    names are the web viewer's too (its server sends them by these names, its shader reads them)."""

    locus_psi: NDArray[np.float64]
    bin_start: NDArray[np.int64]
    segment_inverse: NDArray[np.float64]
    cmf_nodes: NDArray[np.float64]
    cmf_rgb: NDArray[np.float64]
    cumulative: NDArray[np.float64]
    to_xyz: NDArray[np.float64]
    to_rgb: NDArray[np.float64]
    purple_inverse: NDArray[np.float64]
    params: NDArray[np.float64]
    block_inverse: NDArray[np.float64]


def kernel_tables(band_nm: tuple[float, float] = DEFAULT_BAND_NM) -> DominantTables:
    """The arrays the compiled loop's dominant-wavelength stage reads (:mod:`terrell.colour.kernels`).

    A :class:`DominantTables` ``(locus_psi, bin_start, segment_inverse, cmf_nodes, cmf_rgb, cumulative,
    to_xyz, to_rgb, purple_inverse, params, block_inverse)``: ``locus_psi`` is the locus's hue as a
    *pseudo-angle* around the white (a monotonic stand-in for the angle that needs one division
    instead of an arctangent, in [0, 4)), increasing from the first locus wavelength;
    ``bin_start[k]`` is the last locus node whose ψ is at most k·ψ_last/K (K bins), where a short
    walk finds a colour's segment; ``segment_inverse[i]`` is
    the inverse of the matrix with columns cmf(λ_i), cmf(λ_i + 1 nm) and Φ, which splits a colour in
    that segment's cone into the two CMF nodes and the flat part; ``cmf_nodes`` are the CMFs at the
    1 nm nodes 360…830, ``cmf_rgb`` the same as linear sRGB (a spike's colour with no XYZ → RGB step
    after it), ``cumulative`` their integrals from 360 nm in XYZ (the flat part is a difference of
    two, which in XYZ cancels exactly where the exact path's does); ``to_xyz`` and ``to_rgb`` turn
    linear sRGB into XYZ in spectral units and back; ``params = [white_x,
    white_y, psi_first, lambda_min, lambda_max, Φx, Φy, Φz, first locus wavelength, last locus
    wavelength, K/ψ_last, first inner block edge, second inner block edge, p_full, p_none]``
    (:data:`BLOCK_EDGES_NM`, :data:`NEAR_GREY_PURITY`); ``block_inverse`` is B⁻¹, which gives a colour's
    XYZ its three block heights.
    """
    low, high = check_band(band_nm)
    t = _tables()
    _, table = cmf_table()
    cumulative = cumulative_cmf(np.arange(360, 831, dtype=np.float64))
    xy = t["locus_xyz"][:, :2] / t["locus_xyz"].sum(axis=1, keepdims=True)
    white = t["white_xy"]
    raw = _pseudo_angle(xy[:, 0] - white[0], xy[:, 1] - white[1])
    psi = np.mod(raw[0] - raw, 4.0)
    if not np.all(np.diff(psi) > 0.0):
        raise RuntimeError("the locus's pseudo-angle must increase monotonically")
    edges = np.arange(_HUE_BINS) * (psi[-1] / _HUE_BINS)
    bin_start = np.clip(np.searchsorted(psi, edges, side="right") - 1, 0, psi.size - 2).astype(np.int64)
    locus = t["locus_xyz"]
    flat = np.broadcast_to(t["flat_xyz"], locus[:-1].shape)
    segment_inverse = np.ascontiguousarray(np.linalg.inv(np.stack([locus[:-1], locus[1:], flat], axis=-1)))
    params = np.array(
        [white[0], white[1], raw[0], low, high, *t["flat_xyz"], LOCUS_FIRST_NM, LOCUS_LAST_NM, _HUE_BINS / psi[-1],
         *BLOCK_EDGES_NM, *NEAR_GREY_PURITY],
        dtype=np.float64,
    )  # fmt: skip
    to_rgb = XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION
    return DominantTables(
        psi,
        bin_start,
        segment_inverse,
        np.ascontiguousarray(table),
        np.ascontiguousarray(table @ to_rgb.T),
        np.ascontiguousarray(cumulative),
        np.ascontiguousarray(LINEAR_SRGB_TO_XYZ_E * SPECTRUM_NORMALISATION),
        np.ascontiguousarray(to_rgb),
        t["purple_inverse"],
        params,
        np.ascontiguousarray(_block_inverse((low, high))),
    )


# --- private helpers --------------------------------------------------------------------------------


@functools.cache
def _tables() -> dict[str, NDArray[np.float64]]:
    """The locus 380…699 nm as XYZ and as hue angle φ around the white (strictly increasing)."""
    _, table = cmf_table()
    locus = np.ascontiguousarray(table[LOCUS_FIRST_NM - 360 : LOCUS_LAST_NM - 360 + 1])
    flat_xyz = EQUAL_ENERGY_WHITE_XYZ * SPECTRUM_NORMALISATION
    white_xy = flat_xyz[:2] / flat_xyz.sum()
    xy = locus[:, :2] / locus.sum(axis=1, keepdims=True)
    theta0 = math.atan2(xy[0, 1] - white_xy[1], xy[0, 0] - white_xy[0])
    theta = np.arctan2(xy[:, 1] - white_xy[1], xy[:, 0] - white_xy[0])
    phi = np.mod(theta0 - theta, 2.0 * math.pi)
    if not np.all(np.diff(phi) > 0.0):
        raise RuntimeError("the spectral locus must turn monotonically around the white from 380 to 699 nm")
    purple_inverse = np.linalg.inv(np.column_stack([locus[0], locus[-1], flat_xyz]))
    return {
        "phi": phi,
        "locus_xyz": locus,
        "flat_xyz": flat_xyz,
        "white_xy": white_xy,
        "theta0": np.float64(theta0),
        "purple_inverse": purple_inverse,
    }


def _block_share(purity: NDArray[np.float64]) -> NDArray[np.float64]:
    """t(p): 1 up to p_full, 0 from p_none, smoothstep between (:data:`NEAR_GREY_PURITY`)."""
    full, none = NEAR_GREY_PURITY
    u = np.clip((purity - full) / (none - full), 0.0, 1.0)
    return 1.0 - u * u * (3.0 - 2.0 * u)


@functools.lru_cache(maxsize=8)
def _block_inverse(band: tuple[float, float]) -> NDArray[np.float64]:
    """B⁻¹: B's columns are the XYZ (spectral units) of the three blocks at unit height."""
    edges = [band[0], *BLOCK_EDGES_NM, band[1]]
    columns = [cumulative_cmf(float(edges[k + 1])) - cumulative_cmf(float(edges[k])) for k in range(3)]
    inverse = np.linalg.inv(np.column_stack(columns))
    inverse.flags.writeable = False
    return inverse


def _locus_angle(xyz: NDArray[np.float64], tables) -> NDArray[np.float64]:
    """Hue angle φ of XYZ colours around the white, from the 380 nm end of the locus, in [0, 2π)."""
    total = xyz.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        x = np.where(total > 0, xyz[:, 0] / total, tables["white_xy"][0])
        y = np.where(total > 0, xyz[:, 1] / total, tables["white_xy"][1])
    theta = np.arctan2(y - tables["white_xy"][1], x - tables["white_xy"][0])
    return np.mod(float(tables["theta0"]) - theta, 2.0 * math.pi)


def _pseudo_angle(dx, dy):
    """A monotonic stand-in for atan2(dy, dx) mod 2π, in [0, 4) ("diamond angle"), vectorised."""
    dx = np.asarray(dx, dtype=np.float64)
    dy = np.asarray(dy, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        upper = np.where(dx >= 0.0, dy / (dx + dy), 1.0 - dx / (dy - dx))
        lower = np.where(dx < 0.0, 2.0 - dy / (-dx - dy), 3.0 + dx / (dx - dy))
    return np.where(dy >= 0.0, upper, lower)

"""Tests of the spectral models and their Doppler shift (docs/design.md §4; §6 oracles 5, 6, 8).

References, independent of the code under test:

* colour-science: XYZ → CIELAB and ΔE2000 (the table-vs-exact judge), its CIE 1931 2° observer for
  brute-force integrals, its Bradford adaptation;
* brute-force numerical integration (numpy ``trapezoid`` on fine grids) of the very spectrum a
  model builds, against the closed forms (oracle 8);
* the physics identities: a flat spectrum keeps its colour shape and scales as D⁻⁴ in total power;
  every model is the identity at D = 1.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF

from terrell.colour import dominant_wavelength, linear_models, shift_tables
from terrell.colour.cmf import cmf_table
from terrell.colour.equal_energy import (
    EQUAL_ENERGY_WHITE_XYZ,
    LINEAR_SRGB_TO_XYZ_E,
    SPECTRUM_NORMALISATION,
    XYZ_E_TO_LINEAR_SRGB,
)
from terrell.colour.models import SPECTRA, doppler_shift_rgb, doppler_shift_rgb_fast, gamut_map
from terrell.colour.sigmoid import node_shift_table
from terrell.colour.spaces import D65_WHITE_XY, LINEAR_SRGB_TO_XYZ
from terrell.options import DEFAULT_BAND_NM

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science notes that Matplotlib is absent
    import colour

#: The issue's aim for the fast (table) path against the exact path, ΔE2000.
TABLE_DELTA_E_AIM = 1.0
#: Colours the shift makes darker than this fraction of the input (after removing D⁻⁴) are judged
#: at that brightness: an error on a colour 1000× darker than the same surface at rest is judged as
#: a dark grey against it, not blown up to full brightness (which would make ΔE meaningless at 0).
DELTA_E_BRIGHTNESS_FLOOR = 1e-3
#: Identity at D = 1: the closed forms and matrices reproduce rgb to float64 rounding of a few
#: 3×3 products (measured ≤ 4e-15); the sigmoid nodes are fitted to ΔE2000 1e-3, reproduced at
#: the nodes to ~1e-13, and the blend between nodes is exact.
IDENTITY_RTOL = 1e-9
#: The fast path's sigmoid table is float32 (half the memory the render loop touches): its entries
#: carry float32 rounding, 2⁻²⁴ ≈ 6e-8 relative.
FLOAT32_TABLE_RTOL = 1.2e-7
#: Closed form against brute force (oracle 8): relative, as the issue states.
BRUTE_FORCE_RTOL = 1e-6
#: The dominant-wavelength fast path evaluates the same closed form as the exact one with a
#: different segment search and solve; they agree to rounding (measured ≤ 5e-11 relative).
DOMINANT_FAST_RTOL = 1e-9
#: float64 results a handful of operations apart (a 3×3 product of the white, D⁻⁴ applied by the model
#: and here, a power of D times a difference): some tens of ulps.
ARITHMETIC_RTOL = 1e-14
#: Our sRGB → equal-energy matrix against colour-science's Bradford adaptation of the sRGB matrix: two
#: routes through a matrix inverse each, and colour-science's XYZ of the white from its xy.
ADAPTATION_RTOL = 1e-9
#: The shifted colour of 1000·rgb against 1000 times that of rgb: the models' float64 rounding at two
#: scales (their logarithms and roots are not exactly homogeneous in floating point).
HOMOGENEITY_RTOL = 1e-10
#: An absolute floor of (almost) nothing: the relative tolerance alone decides, also where a channel is 0.
NO_ABS = 1e-300
#: A colour rebuilt from its dominant-wavelength parts with colour-science's CMFs against the colour:
#: float64 rounding of the decomposition's solve and of the rebuild (other code, other order of sums).
DECOMPOSITION_RTOL = 1e-9
#: colour-science's dominant wavelength snaps to its 1 nm samples: half a sample.
SNAPPED_NM_ATOL = 0.5

#: Doppler factors of the table test: the issue's range [0.05, 20], 73 values off the ln D nodes.
DOPPLER_GRID = np.geomspace(0.05, 20.0, 73) * 1.000731
#: Colours of the table test: every rgb on a 7-level grid (black left out), saturated and pastel.
_LEVELS = np.array([0.0, 0.02, 0.1, 0.25, 0.5, 0.75, 1.0])
COLOUR_GRID = np.stack(np.meshgrid(_LEVELS, _LEVELS, _LEVELS, indexing="ij"), axis=-1).reshape(-1, 3)[1:]


def delta_e_2000(candidate: np.ndarray, reference: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """ΔE2000 between linear sRGB colours, both scaled so the reference's largest XYZ is 1 (or the
    floor × the rest colour's), in CIELAB with the D65 white — by colour-science."""
    xyz_c = candidate @ LINEAR_SRGB_TO_XYZ.T
    xyz_r = reference @ LINEAR_SRGB_TO_XYZ.T
    floor = DELTA_E_BRIGHTNESS_FLOOR * np.max(rest @ LINEAR_SRGB_TO_XYZ.T, axis=-1, keepdims=True)
    scale = 1.0 / np.maximum(np.max(np.abs(xyz_r), axis=-1, keepdims=True), floor)
    white = colour.xy_to_XYZ(D65_WHITE_XY)
    lab_c = colour.XYZ_to_Lab(xyz_c * scale, colour.XYZ_to_xy(white))
    lab_r = colour.XYZ_to_Lab(xyz_r * scale, colour.XYZ_to_xy(white))
    return colour.delta_E(lab_c, lab_r, method="CIE 2000")


# --- the bridge between sRGB and spectra ----------------------------------------------------------------


def test_flat_spectrum_is_white_and_the_adaptation_matches_colour_science():
    # The flat spectrum integrates to W_E; sRGB white maps there, by a Bradford adaptation that
    # colour-science computes independently.
    _, cmfs = (
        colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].wavelengths,
        colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].values,
    )
    reference = np.trapezoid(cmfs[(_ >= 360) & (_ <= 830)], dx=1.0, axis=0)
    np.testing.assert_allclose(EQUAL_ENERGY_WHITE_XYZ * SPECTRUM_NORMALISATION, reference, rtol=ROUNDOFF)
    adaptation = colour.adaptation.matrix_chromatic_adaptation_VonKries(
        colour.xy_to_XYZ(D65_WHITE_XY), EQUAL_ENERGY_WHITE_XYZ, transform="Bradford"
    )
    np.testing.assert_allclose(
        LINEAR_SRGB_TO_XYZ_E, adaptation @ LINEAR_SRGB_TO_XYZ, rtol=ADAPTATION_RTOL, atol=ROUNDOFF
    )
    np.testing.assert_allclose(XYZ_E_TO_LINEAR_SRGB @ EQUAL_ENERGY_WHITE_XYZ, [1.0, 1.0, 1.0], rtol=ARITHMETIC_RTOL)


# --- every model: identity at rest, homogeneity, the searchlight -------------------------------------------


@pytest.mark.parametrize("spectrum", SPECTRA)
@pytest.mark.parametrize("path", ["exact", "fast"])
def test_every_model_is_the_identity_at_rest(spectrum, path):
    rgb = np.vstack([COLOUR_GRID, [[3.0, 2.0, 1.0], [1e4, 0.0, 1e4], [0.3, 0.3, 0.3]]])
    shift = doppler_shift_rgb if path == "exact" else doppler_shift_rgb_fast
    out = shift(rgb, 1.0, spectrum=spectrum)
    scale = rgb.max(axis=1, keepdims=True)
    tolerance = FLOAT32_TABLE_RTOL if (spectrum == "sigmoid" and path == "fast") else IDENTITY_RTOL
    np.testing.assert_allclose(out / scale, rgb / scale, rtol=0.0, atol=tolerance)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_shifted_colour_is_homogeneous_of_degree_one(spectrum):
    rgb = np.array([[0.2, 0.5, 0.9], [1.0, 0.0, 1.0], [0.7, 0.6, 0.1]])
    doppler = np.array([0.4, 1.3, 2.5])
    once = doppler_shift_rgb(rgb, doppler, spectrum=spectrum)
    np.testing.assert_allclose(
        doppler_shift_rgb(1000.0 * rgb, doppler, spectrum=spectrum), 1000.0 * once, rtol=HOMOGENEITY_RTOL, atol=NO_ABS
    )
    np.testing.assert_array_equal(doppler_shift_rgb(np.zeros((2, 3)), doppler[:2], spectrum=spectrum), 0.0)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_searchlight_is_d_to_the_minus_four_on_top_of_the_colour_change(spectrum):
    rgb = np.array([[0.2, 0.5, 0.9], [1.0, 1.0, 1.0]])
    doppler = np.array([0.6, 1.7])
    colour_only = doppler_shift_rgb(rgb, doppler, spectrum=spectrum, searchlight=False)
    full = doppler_shift_rgb(rgb, doppler, spectrum=spectrum)
    np.testing.assert_allclose(full, colour_only * doppler[:, None] ** -4.0, rtol=ARITHMETIC_RTOL)


# --- the fast path against the exact path (the ΔE statement) ----------------------------------------


def _worst_table_error(spectrum: str, colours: np.ndarray, dopplers: np.ndarray) -> tuple[float, tuple]:
    rgb = np.repeat(colours, dopplers.size, axis=0)
    doppler = np.tile(dopplers, colours.shape[0])
    exact = doppler_shift_rgb(rgb, doppler, spectrum=spectrum, searchlight=False)
    fast = doppler_shift_rgb_fast(rgb, doppler, spectrum=spectrum, searchlight=False)
    errors = delta_e_2000(fast, exact, rgb)
    worst = int(np.argmax(errors))
    return float(errors[worst]), (rgb[worst].tolist(), float(doppler[worst]))


@pytest.mark.parametrize("spectrum", [s for s in SPECTRA if s != "sigmoid"])
def test_fast_path_matches_exact_path_within_delta_e_one(spectrum):
    worst, where = _worst_table_error(spectrum, COLOUR_GRID, DOPPLER_GRID)
    assert worst <= TABLE_DELTA_E_AIM, f"{spectrum}: worst ΔE2000 {worst:.3g} at rgb, D = {where}"


def test_sigmoid_fast_path_matches_exact_path_within_delta_e_one():
    # The sigmoid's exact path integrates four node spectra per colour: a coarser grid keeps it fast.
    levels = np.array([0.0, 0.05, 0.3, 0.7, 1.0])
    colours = np.stack(np.meshgrid(levels, levels, levels, indexing="ij"), axis=-1).reshape(-1, 3)[1:]
    worst, where = _worst_table_error("sigmoid", colours, DOPPLER_GRID[::2])
    assert worst <= TABLE_DELTA_E_AIM, f"sigmoid: worst ΔE2000 {worst:.3g} at rgb, D = {where}"


def test_sigmoid_tables_integrate_each_node_of_the_grid_once(monkeypatch):
    # Two views whose D ranges overlap (two frames of an accelerating film): the second integrates
    # only the nodes the first did not need, and is the same table as one made from scratch.
    integrated = []

    def counting(doppler_factors):
        integrated.append(np.asarray(doppler_factors).copy())
        return node_shift_table(doppler_factors)

    monkeypatch.setattr(shift_tables, "node_shift_table", counting)
    monkeypatch.setattr(shift_tables, "_SIGMOID_COLUMNS", {})
    shift_tables._sigmoid_table.cache_clear()
    step = shift_tables._CHROMA_LOG_STEP
    shift_tables._sigmoid_table(-30, 10)
    second = shift_tables._sigmoid_table(-20, 25)
    shift_tables._sigmoid_table.cache_clear()
    np.testing.assert_array_equal(integrated[1], np.exp(np.arange(11, 26) * step))
    np.testing.assert_array_equal(second, node_shift_table(np.exp(np.arange(-20, 26) * step)))
    assert not second.flags.writeable


def test_dominant_wavelength_fast_path_is_the_closed_form_to_rounding():
    rng = np.random.default_rng(7)
    rgb = rng.random((20000, 3)) ** 3 * 10.0
    doppler = np.exp(rng.uniform(math.log(1e-3), math.log(1e3), rgb.shape[0]))
    exact = doppler_shift_rgb(rgb, doppler, searchlight=False)
    fast = doppler_shift_rgb_fast(rgb, doppler, searchlight=False)
    scale = np.maximum(np.abs(exact).max(axis=1, keepdims=True), 1e-300)
    np.testing.assert_allclose(fast / scale, exact / scale, atol=DOMINANT_FAST_RTOL)


# --- the dominant-wavelength model --------------------------------------------------------------------------


def test_decomposition_reproduces_the_colour_with_non_negative_parts():
    rng = np.random.default_rng(3)
    rgb = np.vstack([rng.random((5000, 3)), np.eye(3), [[1.0, 0.0, 1.0], [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]]])
    parts = dominant_wavelength.decompose(rgb)
    for name in ("weight", "second_weight", "flat"):
        assert np.all(getattr(parts, name) >= 0.0), name
    assert np.all((parts.wavelength_nm >= 380.0) & (parts.wavelength_nm <= 699.0))
    # Rebuild XYZ from the parts with colour-science's own CMFs (linear interpolation of its table).
    observer = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lam, table = observer.wavelengths, observer.values

    def cmf_cs(w):
        return np.stack([np.interp(w, lam, table[:, k], left=0.0, right=0.0) for k in range(3)], axis=-1)

    flat = np.trapezoid(table[(lam >= 360) & (lam <= 830)], dx=1.0, axis=0)
    xyz = (
        parts.weight[:, None] * cmf_cs(parts.wavelength_nm)
        + parts.second_weight[:, None] * cmf_cs(parts.second_wavelength_nm)
        + parts.flat[:, None] * flat
    )
    np.testing.assert_allclose(
        xyz / SPECTRUM_NORMALISATION, rgb @ LINEAR_SRGB_TO_XYZ_E.T, rtol=DECOMPOSITION_RTOL, atol=ROUNDOFF
    )


def test_dominant_wavelengths_of_the_primaries_match_colour_science():
    # colour-science's dominant wavelength (against the same white, on its own locus) — the
    # primaries are far from the violet end and the frozen red end, where the two conventions agree.
    white_xy = EQUAL_ENERGY_WHITE_XYZ[:2] / EQUAL_ENERGY_WHITE_XYZ.sum()
    ours = dominant_wavelength.decompose(np.eye(3)).wavelength_nm
    for k in range(3):
        xy = colour.XYZ_to_xy(LINEAR_SRGB_TO_XYZ_E @ np.eye(3)[k])
        reference = colour.dominant_wavelength(xy, white_xy)[0]
        assert ours[k] == pytest.approx(float(reference), abs=SNAPPED_NM_ATOL)


def test_purples_get_two_spikes_at_the_ends_of_the_line_of_purples():
    parts = dominant_wavelength.decompose(np.array([[1.0, 0.0, 1.0], [0.6, 0.1, 0.9]]))
    assert np.all(parts.purple)
    np.testing.assert_array_equal(parts.wavelength_nm, 380.0)
    np.testing.assert_array_equal(parts.second_wavelength_nm, 699.0)
    assert np.all(parts.weight > 0.0) and np.all(parts.second_weight > 0.0)


def test_grey_is_all_flat_part():
    parts = dominant_wavelength.decompose(np.array([[0.5, 0.5, 0.5], [2.0, 2.0, 2.0]]))
    np.testing.assert_array_equal(parts.weight, 0.0)
    np.testing.assert_allclose(parts.flat, [0.5, 2.0], rtol=ROUNDOFF)


def test_dominant_wavelength_closed_form_equals_brute_force_integration():
    # Oracle 8: the shifted spectrum D⁻⁵ L(λ'/D) built explicitly and integrated against
    # colour-science's CMFs: each spike (weight s at λ_d) is seen at Dλ_d with weight D⁻⁴ s, so it
    # contributes D⁻⁴ s · cmf(Dλ_d) (the integral of a delta); the flat band is integrated on a fine
    # grid over its shifted support within the visible, end points included.
    observer = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lam, table = observer.wavelengths, observer.values

    def cmf_cs(w):
        return np.array([np.interp(w, lam, table[:, k], left=0.0, right=0.0) for k in range(3)])

    low, high = DEFAULT_BAND_NM
    for rgb in ([0.2, 0.5, 0.9], [1.0, 0.0, 1.0], [0.9, 0.6, 0.1]):
        parts = dominant_wavelength.decompose(np.array(rgb))
        for doppler in (0.37, 1.0, 1.9, 12.0):
            xyz = doppler**-4 * (
                parts.weight * cmf_cs(doppler * parts.wavelength_nm)
                + parts.second_weight * cmf_cs(doppler * parts.second_wavelength_nm)
            )
            start, stop = max(360.0, doppler * low), min(830.0, doppler * high)
            grid = np.union1d(np.linspace(start, stop, 400_001), np.arange(math.ceil(start), math.floor(stop) + 1.0))
            cmfs = np.stack([np.interp(grid, lam, table[:, k]) for k in range(3)], axis=-1)
            xyz = xyz + doppler**-5 * parts.flat * np.trapezoid(cmfs, grid, axis=0)
            expected = (xyz / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T
            got = doppler_shift_rgb(np.array(rgb), doppler)
            np.testing.assert_allclose(
                got, expected, rtol=BRUTE_FORCE_RTOL, atol=BRUTE_FORCE_RTOL * np.abs(expected).max()
            )


def test_flat_spectrum_keeps_its_shape_and_its_total_power_scales_as_d_to_the_minus_four():
    # Grey is the flat band [λ_min, λ_max]: after the shift it is flat at D⁻⁵ over [Dλ_min, Dλ_max],
    # so its colour stays white (while the visible stays inside the band) at D⁻⁵ per nm, and its
    # power over the whole band, D⁻⁵ · D(λ_max − λ_min), is D⁻⁴ times the rest power.
    low, high = DEFAULT_BAND_NM
    for doppler in (0.1, 0.5, 2.0, 10.0):
        out = doppler_shift_rgb(np.array([1.0, 1.0, 1.0]), doppler)
        np.testing.assert_allclose(out, doppler**-5, rtol=ROUNDOFF)
        power_rest = high - low
        power_seen = doppler**-5 * (doppler * high - doppler * low)
        assert power_seen == pytest.approx(doppler**-4 * power_rest, rel=ARITHMETIC_RTOL)
    # Beyond D = 10 the band's blue end enters the visible: the colour reddens (no light below 36D nm).
    far = doppler_shift_rgb(np.array([1.0, 1.0, 1.0]), 20.0)
    assert far[2] < far[0]


def test_band_must_cover_the_visible():
    with pytest.raises(ValueError, match="band_nm"):
        doppler_shift_rgb(np.ones(3), 1.0, band_nm=(400.0, 800.0))
    with pytest.raises(ValueError, match="band_nm"):
        doppler_shift_rgb(np.ones(3), 1.0, band_nm=("a", 900.0))


# --- the linear models -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", linear_models.LINEAR_MODELS)
def test_linear_model_matrices_equal_brute_force_integration(model):
    # Oracle 8 for the bases: build the rest spectrum of a colour explicitly, shift it, integrate
    # on a fine grid with colour-science's CMFs.
    observer = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lam, table = observer.wavelengths, observer.values
    centres = linear_models.primary_wavelengths_nm()
    widths = linear_models.gaussian_widths_nm()
    rgb = np.array([0.3, 0.6, 0.2])

    def basis(wavelength):
        if model == "gaussian":
            return np.exp(-0.5 * ((wavelength[:, None] - centres) / widths) ** 2)
        phase = 2 * math.pi * (wavelength - 360.0) / 470.0
        inside = ((wavelength >= 360.0) & (wavelength <= 830.0))[:, None]
        return np.stack([np.ones_like(phase), np.cos(phase), np.sin(phase)], axis=-1) * inside

    for doppler in (0.8, 1.0, 1.25):
        if model == "primaries":
            # Line spectra: the integral is the CMFs at the shifted lines, times D⁻⁴.
            shifted = np.stack([np.interp(doppler * centres, lam, table[:, k]) for k in range(3)])
            rest = np.stack([np.interp(centres, lam, table[:, k]) for k in range(3)])
        else:
            # D⁴ ∫ D⁻⁵ B(λ'/D) cmf(λ') dλ' and at rest ∫ B cmf, on fine grids that end where the
            # (Fourier) basis jumps, so the integrands are continuous on them.
            def integral(d):
                start, stop = (max(360.0, 360.0 * d), min(830.0, 830.0 * d)) if model == "fourier" else (360.0, 830.0)
                grid = np.union1d(
                    np.linspace(start, stop, 200_001), np.arange(math.ceil(start), math.floor(stop) + 1.0)
                )
                grid = grid[(grid >= start) & (grid <= stop)]
                cmfs = np.stack([np.interp(grid, lam, table[:, k]) for k in range(3)], axis=-1)
                # Evaluate the basis a hair inside its support at the ends (the jump belongs outside).
                inner = np.clip(grid / d, 360.0 + 1e-12, 830.0 - 1e-12) if model == "fourier" else grid / d
                return np.trapezoid(basis(inner)[:, None, :] * cmfs[:, :, None], grid, axis=0) / d

            shifted = integral(doppler)
            rest = integral(1.0)
        coefficients = np.linalg.solve(rest, LINEAR_SRGB_TO_XYZ_E @ rgb)
        expected = XYZ_E_TO_LINEAR_SRGB @ (shifted @ coefficients)
        got = doppler_shift_rgb(rgb, doppler, spectrum=model, searchlight=False)
        np.testing.assert_allclose(got, expected, rtol=BRUTE_FORCE_RTOL, atol=BRUTE_FORCE_RTOL * np.abs(expected).max())


def test_band_matrix_of_a_flat_spectrum_is_white_and_matches_brute_force():
    wavelengths = np.array([300.0, 420.5, 500.0, 610.0, 700.0, 900.0])
    # Zero at both ends, so the shifted spectrum is continuous and the fine trapezoid is O(h²).
    values = np.array([0.0, 1.0, 0.5, 0.8, 0.3, 0.0])
    np.testing.assert_allclose(
        linear_models.band_matrix_exact(np.array([300.0, 900.0]), 1.0) @ [1.0, 1.0], [1.0, 1.0, 1.0], rtol=ROUNDOFF
    )
    observer = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lam, table = observer.wavelengths, observer.values
    grid = np.arange(360.0, 830.0 + 1e-9, 0.005)
    cmfs = np.stack([np.interp(grid, lam, table[:, k]) for k in range(3)], axis=-1)
    for doppler in (0.7, 1.0, 1.4):
        rest = np.interp(grid / doppler, wavelengths, values, left=0.0, right=0.0)
        xyz = np.trapezoid(rest[:, None] * cmfs, grid, axis=0) / doppler  # D⁴ × D⁻⁵ ∫ L(λ'/D) cmf
        expected = XYZ_E_TO_LINEAR_SRGB @ (xyz / SPECTRUM_NORMALISATION)
        got = linear_models.band_matrix_exact(wavelengths, doppler) @ values
        np.testing.assert_allclose(got, expected, rtol=BRUTE_FORCE_RTOL)


# --- gamut mapping ------------------------------------------------------------------------------------------


def test_gamut_map_keeps_luminance_and_hue_and_leaves_in_gamut_colours_alone():
    inside = np.array([[0.2, 0.5, 0.9], [0.0, 0.0, 0.0], [5.0, 1.0, 0.0]])
    np.testing.assert_array_equal(gamut_map(inside), inside)
    outside = np.array([[-0.2, 0.8, 0.1], [1.2, -0.05, -0.3]])
    mapped = gamut_map(outside)
    assert np.all(mapped >= 0.0) and np.all(np.min(mapped, axis=1) == pytest.approx(0.0, abs=FEW_ULPS))
    luma = np.array([0.2126, 0.7152, 0.0722])
    np.testing.assert_allclose(mapped @ luma, outside @ luma, rtol=ROUNDOFF)
    # Same hue: the mapped colour lies on the line from the grey of its luminance to the colour.
    grey = (outside @ luma)[:, None]
    direction_in = (outside - grey) / np.linalg.norm(outside - grey, axis=1, keepdims=True)
    direction_out = (mapped - grey) / np.linalg.norm(mapped - grey, axis=1, keepdims=True)
    np.testing.assert_allclose(direction_out, direction_in, atol=ROUNDOFF)
    np.testing.assert_array_equal(gamut_map(np.array([[-1.0, -1.0, 0.5]])), 0.0)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_fast_path_with_gamut_mapping_is_never_negative_or_nan(spectrum):
    rgb = np.array(
        [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [1.0, 0.0, 1.0],
            [1e6, 1e6, 1e6],
            [1e-30, 0.0, 0.0],
        ]
    )
    # Beyond the tables' [1/1024, 1024] the colour is frozen (the D⁻⁴ factor is not): the cheap
    # models are taken far past it; the integrated tables (Gaussian, Fourier, sigmoid) over the
    # issue's range, to keep the test fast.
    cheap = spectrum in ("dominant-wavelength", "primaries")
    doppler = np.geomspace(1e-4, 1e4, 41) if cheap else np.geomspace(0.05, 20.0, 41)
    out = doppler_shift_rgb_fast(
        np.repeat(rgb, doppler.size, axis=0), np.tile(doppler, rgb.shape[0]), spectrum=spectrum, gamut=True
    )
    assert np.all(np.isfinite(out)) and np.all(out >= 0.0)


def test_invalid_inputs_are_rejected():
    with pytest.raises(ValueError, match="spectrum"):
        doppler_shift_rgb(np.ones(3), 1.0, spectrum="rainbow")
    with pytest.raises(ValueError, match="doppler_factor"):
        doppler_shift_rgb(np.ones(3), 0.0)
    with pytest.raises(ValueError, match="doppler_factor"):
        doppler_shift_rgb_fast(np.ones(3), np.nan)
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        doppler_shift_rgb(np.ones(4), 1.0)


def test_cmf_table_starts_where_the_kernels_assume():
    wavelengths, _ = cmf_table()
    assert wavelengths[0] == 360.0 and wavelengths[-1] == 830.0 and wavelengths.size == 471

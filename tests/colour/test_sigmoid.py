"""Tests of terrell.colour.sigmoid (Jakob & Hanika sigmoid-polynomial model) against independent references.

References: colour-science's CIELAB (``colour.XYZ_to_Lab``) and ΔE2000 (``colour.delta_E``) for the
fit, a brute-force trapezoid over the rest-frame wavelength λ of ∫ L(λ) cmf(Dλ) dλ (the other side
of the substitution λ' = Dλ the module integrates), the closed form S(λ/D; c) evaluated directly,
and the committed fitter's ``--check``.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF

import terrell.colour
from terrell.colour.cmf import cmf
from terrell.colour.equal_energy import (
    EQUAL_ENERGY_WHITE_XYZ,
    LINEAR_SRGB_TO_XYZ_E,
    SPECTRUM_NORMALISATION,
    XYZ_E_TO_LINEAR_SRGB,
)
from terrell.colour.sigmoid import (
    SIGMOID_DOMAIN_NM,
    TABLE_RESOLUTION,
    node_colours,
    node_shift_table,
    parse_sigmoid_table,
    shift_coefficients,
    sigmoid,
    sigmoid_coefficients,
    sigmoid_rgb_exact,
    sigmoid_spectrum,
    sigmoid_table,
)

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science's import-time Matplotlib notice
    import colour

REPO = Path(__file__).resolve().parents[2]
FITTER = REPO / "tools" / "fit_sigmoid_table.py"


def _load_fitter():
    spec = importlib.util.spec_from_file_location("fit_sigmoid_table", FITTER)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FIT = _load_fitter()

#: The fitter's guard: every node within this ΔE2000 of its target.
DELTA_E_THRESHOLD = FIT.DELTA_E_THRESHOLD
#: Round trip at D = 1 for colours on the table's nodes, relative to the largest component, from the
#: fit's threshold: L* = 116·Y^(1/3) − 16 gives dY/Y = 3·ΔE/(116·Y^(1/3)), which for ΔE = 1e-3 and the
#: darkest target (blue at ½, Y ≈ 0.036) is 8e-5; 1e-4 bounds it. (Measured: ≤ 2e-13, the fit
#: reaching ΔE ≈ 1e-11.)
NODE_IDENTITY_RTOL = 1e-4
#: Off the nodes the interpolated coefficients are off by up to this ΔE2000: measured 1.55 (at
#: b ≈ 0.018 next to pure red, by dense sampling; the header's 1.39 is at cell midpoints only),
#: typically ≈ 0.01; the bound has a margin.
BETWEEN_NODES_DELTA_E = 2.0
#: The module's quadrature against a brute-force one (relative to the largest |component|).
INTEGRAL_RTOL = 1e-6
#: S(λ/D; c) vs S(λ; shifted c): the same polynomial rounded in two orders (x up to ~1e6 here,
#: S' ≤ ½, so differences of a few ulp of x relative to 1 + |x|).
SHIFT_ATOL = 1e-12
#: The render loop's node table against the exact path where its builder takes a whole interval of a
#: steep sigmoid as exactly 0 or 1 (beyond |x| = 3e4: off by 1/(4x²) < 3e-10 of the sigmoid's range,
#: sigmoid.py's _CONSTANT_SIGMOID_X), relative to the largest |component|. Elsewhere it is the same
#: rule summed in another order (ROUNDOFF).
CONSTANT_SIGMOID_RTOL = 3e-10
#: The sigmoid's coefficients depend on the chromaticity alone: those of 5·rgb against rgb's differ by
#: the float64 rounding of the fit (some hundreds of ulps).
COEFFICIENT_SCALE_RTOL = 1e-13

WHITE_XY = EQUAL_ENERGY_WHITE_XYZ[:2] / EQUAL_ENERGY_WHITE_XYZ.sum()

#: Primaries, secondaries, grey, black, HDR and a few off-white node colours (all on table nodes).
NODE_COLOURS = np.array(
    [
        [1, 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 1, 0],
        [0, 1, 1],
        [1, 0, 1],
        [1, 1, 1],
        [0.5, 0.5, 0.5],
        [0, 0, 0],
        [1000, 0, 0],
        [0, 0, 1000],
        [1000, 1000, 1000],
        [1000, 0, 1000],
        [1.0, 10 / 31, 20 / 31],
        [3 / 31, 1.0, 0.0],
        [0.25, 0.25 * 7 / 31, 0.25],
    ],
    dtype=np.float64,
)


def _delta_e(xyz_a, xyz_b):
    lab_a = colour.XYZ_to_Lab(xyz_a, WHITE_XY)
    lab_b = colour.XYZ_to_Lab(xyz_b, WHITE_XY)
    return np.asarray(colour.delta_E(lab_a, lab_b, method="CIE 2000"))


def _brute_force(rgb, doppler, samples_per_nm):
    """XYZ_E → rgb of ∫ L(λ) cmf(Dλ) dλ by a fine trapezoid over λ ∈ [360/D, 830/D], L the model's
    spectrum: the polynomial over its domain, constant beyond (λ clamped, written here afresh)."""
    coefficients, scale = sigmoid_coefficients(rgb)
    lam = np.linspace(360.0 / doppler, 830.0 / doppler, 470 * samples_per_nm + 1)
    weights = np.full(lam.size, lam[1] - lam[0])
    weights[0] *= 0.5
    weights[-1] *= 0.5
    kernel = weights[:, np.newaxis] * cmf(doppler * lam)
    spectrum = scale[:, np.newaxis] * sigmoid_spectrum(
        coefficients[:, np.newaxis, :], np.clip(lam, *SIGMOID_DOMAIN_NM)[np.newaxis, :]
    )
    return (spectrum @ kernel / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


# (a) the shipped table ------------------------------------------------------------------------------


def test_table_shape_and_read_only():
    table = sigmoid_table()
    assert table.shape == (3, TABLE_RESOLUTION, TABLE_RESOLUTION, 3)
    assert table.dtype == np.float64 and not table.flags.writeable
    assert np.all(np.isfinite(table))
    # grey is S ≡ ½ exactly; shared edges (two channels equal the max) agree between sub-tables
    assert np.all(table[:, -1, -1] == 0.0)
    for i in range(3):
        np.testing.assert_array_equal(table[i, -1, :], table[(i + 1) % 3, :, -1])


def test_every_node_reproduces_its_target():
    table = sigmoid_table()
    axis = np.arange(TABLE_RESOLUTION) / (TABLE_RESOLUTION - 1)
    targets = np.zeros(table.shape)
    for i in range(3):
        targets[i, ..., i] = 0.5
        targets[i, ..., (i + 1) % 3] = 0.5 * axis[:, np.newaxis]
        targets[i, ..., (i + 2) % 3] = 0.5 * axis[np.newaxis, :]
    # the node's spectrum (constant beyond its domain), integrated by an independent fine trapezoid (1/8 nm)
    lam = np.linspace(360.0, 830.0, 470 * 8 + 1)
    weights = np.full(lam.size, lam[1] - lam[0])
    weights[0] *= 0.5
    weights[-1] *= 0.5
    kernel = weights[:, np.newaxis] * cmf(lam) / SPECTRUM_NORMALISATION
    xyz = sigmoid_spectrum(table[..., np.newaxis, :], np.clip(lam, *SIGMOID_DOMAIN_NM)) @ kernel
    delta_e = _delta_e(xyz, targets @ LINEAR_SRGB_TO_XYZ_E.T)
    assert float(delta_e.max()) <= DELTA_E_THRESHOLD


def test_between_nodes_within_stated_error():
    rng = np.random.default_rng(7)
    rgb = rng.random((3000, 3)) ** 2
    rgb[np.arange(300), rng.integers(0, 3, 300)] = 0.0  # include the edges next to the primaries
    result = sigmoid_rgb_exact(rgb, 1.0)
    delta_e = _delta_e(result @ LINEAR_SRGB_TO_XYZ_E.T, rgb @ LINEAR_SRGB_TO_XYZ_E.T)
    assert float(delta_e.max()) <= BETWEEN_NODES_DELTA_E


# (b) identity at D = 1 ------------------------------------------------------------------------------


def test_identity_on_nodes():
    result = sigmoid_rgb_exact(NODE_COLOURS, 1.0)
    largest = np.max(NODE_COLOURS, axis=-1, keepdims=True)
    assert np.all(np.abs(result - NODE_COLOURS) <= NODE_IDENTITY_RTOL * largest)
    assert np.all(result[8] == 0.0)  # black


def test_identity_in_delta_e_on_nodes():
    rgb = NODE_COLOURS[np.max(NODE_COLOURS, axis=-1) > 0]
    result = sigmoid_rgb_exact(rgb, 1.0)
    scale = 2.0 * np.max(rgb, axis=-1, keepdims=True)
    delta_e = _delta_e((result / scale) @ LINEAR_SRGB_TO_XYZ_E.T, (rgb / scale) @ LINEAR_SRGB_TO_XYZ_E.T)
    assert float(delta_e.max()) <= DELTA_E_THRESHOLD


# (c) the shift is exact on the coefficients ---------------------------------------------------------


def test_shift_is_exact():
    rng = np.random.default_rng(3)
    c = sigmoid_table()[rng.integers(0, 3, 200), rng.integers(0, 32, 200), rng.integers(0, 32, 200)]
    doppler = np.exp(rng.uniform(np.log(0.05), np.log(20.0), 200))
    lam = np.linspace(300.0, 900.0, 61)
    shifted = shift_coefficients(c, doppler)
    np.testing.assert_array_equal(shifted[:, 2], c[:, 2])
    direct = sigmoid_spectrum(c[:, np.newaxis, :], lam[np.newaxis, :] / doppler[:, np.newaxis])
    via_shift = sigmoid_spectrum(shifted[:, np.newaxis, :], lam[np.newaxis, :])
    np.testing.assert_allclose(via_shift, direct, rtol=0, atol=SHIFT_ATOL)
    np.testing.assert_array_equal(shift_coefficients(c, 1.0), c)


# (d) homogeneity ------------------------------------------------------------------------------------


@pytest.mark.parametrize("doppler", [0.1, 1.0, 7.0])
def test_homogeneous_of_degree_one(doppler):
    rng = np.random.default_rng(11)
    rgb = rng.random((50, 3))
    base = sigmoid_rgb_exact(rgb, doppler)
    for k in (1e-3, 2.0, 1e4):
        np.testing.assert_allclose(sigmoid_rgb_exact(k * rgb, doppler), k * base, rtol=ROUNDOFF, atol=0)
    c1, s1 = sigmoid_coefficients(rgb)
    c2, s2 = sigmoid_coefficients(5.0 * rgb)
    np.testing.assert_allclose(c2, c1, rtol=COEFFICIENT_SCALE_RTOL, atol=0)
    np.testing.assert_allclose(s2, 5.0 * s1, rtol=FEW_ULPS)


# (f) quadrature vs brute force ----------------------------------------------------------------------


@pytest.mark.parametrize("doppler", [0.01, 0.07, 0.5, 1.0, 2.0, 14.0, 100.0])
def test_integral_matches_brute_force(doppler):
    rng = np.random.default_rng(5)
    rgb = np.concatenate([NODE_COLOURS[:7], rng.random((8, 3)) ** 3])
    got = sigmoid_rgb_exact(rgb, doppler)
    # 1/64 nm in λ' (1/256 for the steepest, small-D case): trapezoid error ≪ 1e-7 there.
    wanted = _brute_force(rgb, doppler, 256 if doppler < 0.05 else 64)
    error = np.max(np.abs(got - wanted), axis=-1) / np.max(np.abs(wanted), axis=-1)
    assert float(error.max()) <= INTEGRAL_RTOL


def test_flat_white_redshift_scales_as_one_over_d_inside_the_band():
    # grey has S ≡ ½ for every D, so the result is D⁻¹ · white · (the 360–830 nm band is all of it)
    for doppler in (0.5, 2.0):
        np.testing.assert_allclose(
            sigmoid_rgb_exact([1.0, 1.0, 1.0], doppler), np.full(3, 1.0 / doppler), rtol=ROUNDOFF
        )


@pytest.mark.parametrize("doppler", [1e-3, 0.01, 0.25, 1.0, 4.0, 100.0, 1e3])
def test_node_shift_table_is_the_exact_integral(doppler):
    # The table the render loop reads (compiled, multi-threaded: 2^j parts of each 1 nm interval where
    # the spectrum is steep, at small D, the constant ends exactly) against the exact path on the node
    # colours themselves (a ninth of them: the steep cases are slow in numpy).
    nodes = node_colours(TABLE_RESOLUTION)[:, ::3, ::3]
    table = node_shift_table([doppler])[:, ::3, ::3, 0, :]
    exact = sigmoid_rgb_exact(nodes, doppler)
    error = float(np.abs(table - exact).max() / np.abs(exact).max())
    assert error <= (CONSTANT_SIGMOID_RTOL if doppler < 0.05 else ROUNDOFF)


# (g) extremes ---------------------------------------------------------------------------------------


def test_no_nan_inf_or_negative_for_extremes():
    rgb = np.array(
        [[1e-300, 0, 0], [1e300, 1e-300, 0], [1, 1e-12, 0], [0, 0, 1e6], [1, 1, 1 - 1e-15], [-5, 1, 0], [1e-8, 2e-8, 0]]
    )
    doppler = np.geomspace(0.01, 100.0, 9)[:, np.newaxis]
    c, scale = sigmoid_coefficients(rgb)
    assert np.all(np.isfinite(c)) and np.all(scale >= 0)
    shifted = shift_coefficients(c, doppler)
    lam = np.linspace(360.0, 830.0, 95)
    spectrum = sigmoid_spectrum(shifted[..., np.newaxis, :], lam)
    assert np.all(np.isfinite(spectrum)) and np.all(spectrum >= 0.0) and np.all(spectrum <= 1.0)
    result = sigmoid_rgb_exact(rgb, doppler)
    assert result.shape == (9, 7, 3) and np.all(np.isfinite(result))
    xyz = result @ LINEAR_SRGB_TO_XYZ_E.T
    assert np.all(xyz >= -1e-12 * np.max(np.abs(xyz), axis=-1, keepdims=True))


def test_sigmoid_robust():
    x = np.array([-np.inf, -1e308, -1e200, -1e8, -1.0, 0.0, 1.0, 1e8, 1e308, np.inf])
    s = sigmoid(x)
    assert np.all(np.isfinite(s)) and np.all((s >= 0) & (s <= 1))
    assert s[0] == 0.0 and s[-1] == 1.0 and s[5] == 0.5
    np.testing.assert_allclose(s[3], 1.0 / (4.0 * 1e16), rtol=ROUNDOFF)  # tail keeps relative accuracy
    np.testing.assert_allclose(sigmoid(-x[4:7]) + sigmoid(x[4:7]), 1.0, rtol=FEW_ULPS)


# (h) validation -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("call", "error"),
    [
        (lambda: sigmoid_coefficients([1.0, 2.0]), ValueError),
        (lambda: sigmoid_coefficients([np.nan, 0.0, 0.0]), ValueError),
        (lambda: sigmoid_coefficients(["a", "b", "c"]), TypeError),
        (lambda: sigmoid_rgb_exact([1.0, 0.0, 0.0], 0.0), ValueError),
        (lambda: sigmoid_rgb_exact([1.0, 0.0, 0.0], -1.0), ValueError),
        (lambda: sigmoid_rgb_exact([1.0, 0.0, 0.0], np.inf), ValueError),
        (lambda: sigmoid_rgb_exact(np.ones((2, 3)), np.ones(3)), ValueError),
        (lambda: shift_coefficients([1.0, 2.0, 3.0, 4.0], 1.0), ValueError),
        (lambda: shift_coefficients([1.0, 2.0, 3.0], "x"), TypeError),
        (lambda: sigmoid_spectrum([0.0, 0.0, 0.0], np.nan), ValueError),
        (lambda: sigmoid_spectrum(np.zeros((2, 3)), np.ones(3)), ValueError),
        (lambda: sigmoid(np.nan), ValueError),
        (lambda: sigmoid("1"), TypeError),
    ],
)
def test_bad_inputs_raise(call, error):
    with pytest.raises(error):
        call()


def test_broken_table_raises_runtime_error():
    shipped = (Path(terrell.colour.__file__).parent / "data" / f"sigmoid_srgb_{TABLE_RESOLUTION}.csv").read_text(
        encoding="utf-8"
    )
    assert np.array_equal(parse_sigmoid_table(shipped), sigmoid_table())
    lines = shipped.splitlines()
    broken = {
        "too few rows": "channel,k,l,c0,c1,c2\n0,0,0,1,2,3\n",
        "no header": "something else\n",
        "a non-number": "\n".join(lines[:-1] + [lines[-1].rsplit(",", 1)[0] + ",x"]),
        "a non-finite value": "\n".join(lines[:-1] + [lines[-1].rsplit(",", 1)[0] + ",inf"]),
        "rows out of order": "\n".join(lines[:-2] + [lines[-1], lines[-2]]),
    }
    for why, text in broken.items():
        with pytest.raises(RuntimeError, match="sigmoid table"):
            parse_sigmoid_table(text)
            pytest.fail(f"a table with {why} was accepted")


# (i) the fitter -------------------------------------------------------------------------------------


def test_fitter_check_passes_on_committed_file():
    completed = subprocess.run([sys.executable, str(FITTER), "--check"], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    assert "matches" in completed.stdout


def test_fitter_check_fails_on_a_changed_number(tmp_path):
    table = tmp_path / "table.csv"
    lines = (REPO / "src" / "terrell" / "colour" / "data" / "sigmoid_srgb_32.csv").read_text().splitlines()
    row = next(i for i, line in enumerate(lines) if line.startswith("1,5,7,"))
    fields = lines[row].split(",")
    fields[5] = repr(float(fields[5]) * (1.0 + 1e-4) + 1e-4)
    lines[row] = ",".join(fields)
    table.write_text("\n".join(lines) + "\n")
    assert FIT.main(["--check", "--path", str(table)]) == 1

"""Tests of terrell.colour.cmf against colour-science as an independent reference.

References: colour-science's own copy of the CIE 1931 2° observer (``colour.MSDS_CMFS``), numpy's
``interp`` and ``trapezoid`` on that dataset (not on terrell's table), colour-science's
``sd_to_XYZ`` of its ``sd_blackbody``, and the committed generator's ``--check``.
"""

from __future__ import annotations

import ast
import importlib.util
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from tolerances import ROUNDOFF

from terrell.colour import cmf, cmf_table, cumulative_cmf, spectrum_to_xyz

with warnings.catch_warnings():
    # colour-science notes at import that Matplotlib is absent; nothing here plots.
    warnings.simplefilter("ignore")
    import colour

REPO = Path(__file__).resolve().parents[2]
GENERATOR = REPO / "tools" / "make_colour_tables.py"
CMF_SOURCE = REPO / "src" / "terrell" / "colour" / "cmf.py"

#: The table is colour-science's float64 numbers written by repr and read back: exact.
TABLE_ATOL = 0.0
#: Two float64 orders of the same linear interpolation ((1 − t)a + tb vs a + t(b − a)) differ by a
#: few ulps of the largest value (x̄ ≤ 1.8, ulp 2.2e-16).
INTERP_ATOL = 2e-15
#: A fine trapezoid that includes the 1 nm nodes is exact for a piecewise-linear function; what is
#: left is float64 summation over ≤ 5e5 terms (measured ≤ 6e-12 relative).
INTEGRAL_RTOL = 1e-9
#: C(b) − C(a) subtracts two values of up to 107 nm (ulp 1.4e-14), so a short interval's integral
#: (e.g. 1e-6 near 830 nm) is only good to a few such ulps, whatever the relative tolerance.
CUMULATIVE_ATOL = 1e-12
#: Cumulative sum vs numpy's trapezoid over the same 471 samples: rounding only.
TOTAL_RTOL = 1e-13
#: terrell integrates by the trapezoid rule, colour-science's "Integration" method by the plain sum
#: Σ S·cmf·Δλ (CIE 015); they differ by half the two end samples' weight. For 6500 K over 360–830 nm
#: that moves xy by 3.6e-7 (measured), so 1e-6 is the bound with a margin.
BLACKBODY_XY_ATOL = 1e-6
#: After adding those half end samples back, the two sums are the same numbers in another order.
BLACKBODY_CORRECTED_XY_ATOL = 1e-14
#: A central difference (h = 1e-4 nm) of the quadratic pieces is exact but for its cancellation: a
#: few ulps of C ≤ 107 (1.4e-14) over 2h, ~2e-10.
SLOPE_ATOL = 1e-9
#: C just left of a node against C at it: the slope (≤ 2) times 1e-12 nm, plus a few ulps of C.
CONTINUITY_ATOL = 1e-11
#: The equal-energy Y, quoted as 106.857: half a unit in its last digit.
QUOTED_Y_ATOL = 5e-4

DATASET = "CIE 1931 2 Degree Standard Observer"


@pytest.fixture(scope="module")
def reference() -> tuple[np.ndarray, np.ndarray]:
    """colour-science's CIE 1931 2° table: wavelengths (nm) and x̄ȳz̄ values, 360–830 nm at 1 nm."""
    cmfs = colour.MSDS_CMFS[DATASET]
    assert cmfs.shape == colour.SpectralShape(360, 830, 1)
    return np.asarray(cmfs.wavelengths, dtype=np.float64), np.asarray(cmfs.values, dtype=np.float64)


def reference_interp(reference, wavelengths: np.ndarray) -> np.ndarray:
    """Linear interpolation of colour-science's table with numpy, zero outside 360–830 nm."""
    nm, values = reference
    return np.stack([np.interp(wavelengths, nm, values[:, k], left=0.0, right=0.0) for k in range(3)], axis=-1)


# --- the table ------------------------------------------------------------------------------------


def test_table_equals_colour_science_at_every_nm(reference):
    nm, values = reference
    wavelengths, cmfs = cmf_table()
    assert wavelengths.shape == (471,) and cmfs.shape == (471, 3)
    assert wavelengths.dtype == np.float64 and cmfs.dtype == np.float64
    np.testing.assert_array_equal(wavelengths, np.arange(360.0, 831.0))
    np.testing.assert_array_equal(wavelengths, nm)
    np.testing.assert_allclose(cmfs, values, rtol=0, atol=TABLE_ATOL)
    # Anchors of the CIE table: ȳ(555 nm) = 1, x̄ peaks at 599 nm (1.0622).
    assert cmfs[555 - 360, 1] == 1.0
    assert int(wavelengths[np.argmax(cmfs[:, 0])]) == 599


def test_table_is_cached_and_read_only():
    wavelengths, cmfs = cmf_table()
    assert cmf_table()[0] is wavelengths and cmf_table()[1] is cmfs
    assert not wavelengths.flags.writeable and not cmfs.flags.writeable
    with pytest.raises(ValueError):
        cmfs[0, 0] = 1.0


def test_generator_check_passes_on_committed_file():
    result = subprocess.run([sys.executable, str(GENERATOR), "--check"], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    text = (REPO / "src" / "terrell" / "colour" / "data" / "cie1931_2deg_1nm.csv").read_text()
    header = [line for line in text.splitlines() if line.startswith("#")]
    joined = "\n".join(header)
    for needle in (
        DATASET,
        colour.__version__,
        "360..830 nm",
        "step 1 nm",
        "python tools/make_colour_tables.py",
        "date:",
        "public data",
    ):
        assert needle in joined, needle


def test_generator_check_fails_on_a_changed_number(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("make_colour_tables", GENERATOR)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    table = tmp_path / "table.csv"
    assert module.main(["--path", str(table)]) == 0
    assert module.main(["--check", "--path", str(table)]) == 0
    text = table.read_text()
    table.write_text(text.replace("555,0.5120501,1.0,", "555,0.5120501,1.0000001,"))
    capsys.readouterr()
    assert module.main(["--check", "--path", str(table)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "data row 196" in err, err


def test_cmf_module_does_not_import_colour_science():
    tree = ast.parse(CMF_SOURCE.read_text())
    imported = {
        alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names
    }
    imported |= {
        node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module
    }
    assert "colour" not in imported


# --- interpolation --------------------------------------------------------------------------------


def test_cmf_at_fractional_wavelengths_is_linear_interpolation(reference):
    rng = np.random.default_rng(1931)
    wavelengths = np.concatenate(
        [rng.uniform(350.0, 840.0, 5000), np.arange(360.0, 831.0), [359.999, 360.0, 830.0, 830.001]]
    )
    np.testing.assert_allclose(cmf(wavelengths), reference_interp(reference, wavelengths), rtol=0, atol=INTERP_ATOL)


def test_cmf_is_exact_at_nodes_and_zero_outside(reference):
    _, values = reference
    np.testing.assert_array_equal(cmf(np.arange(360, 831)), values)
    np.testing.assert_array_equal(cmf([-1e9, 0.0, 359.9999, 830.0001, 1e9]), np.zeros((5, 3)))


def test_cmf_keeps_shape():
    wavelengths = np.linspace(400.0, 700.0, 24).reshape(2, 3, 4)
    out = cmf(wavelengths)
    assert out.shape == (2, 3, 4, 3) and out.dtype == np.float64
    np.testing.assert_array_equal(out.reshape(-1, 3), cmf(wavelengths.ravel()))
    assert cmf(555.0).shape == (3,)
    np.testing.assert_array_equal(cmf(np.float32(555.0)), cmf(555))


# --- cumulative integral --------------------------------------------------------------------------


def brute_force_integral(reference, a: float, b: float) -> np.ndarray:
    """Trapezoid of numpy's interpolant on a 0.001 nm grid (plus the 1 nm nodes) over [a, b]."""
    fine = np.linspace(a, b, max(2, int(np.ceil((b - a) / 0.001)) + 1))
    nodes = np.arange(np.ceil(a), np.floor(b) + 1.0)
    grid = np.union1d(fine, nodes[(nodes > a) & (nodes < b)])
    return np.trapezoid(reference_interp(reference, grid), grid, axis=0)


def test_cumulative_differences_equal_brute_force_integrals(reference):
    rng = np.random.default_rng(2018)
    pairs = [(360.0, 830.0), (380.25, 780.75), (555.5, 555.9), (359.0, 361.5), (829.2, 900.0)]
    pairs += [tuple(sorted(rng.uniform(360.0, 830.0, 2))) for _ in range(6)]
    for a, b in pairs:
        expected = brute_force_integral(reference, max(a, 360.0), min(b, 830.0))
        got = cumulative_cmf(b) - cumulative_cmf(a)
        np.testing.assert_allclose(got, expected, rtol=INTEGRAL_RTOL, atol=CUMULATIVE_ATOL, err_msg=f"[{a}, {b}]")


def test_cumulative_total_equals_numpy_trapezoid_of_table(reference):
    nm, values = reference
    total = np.trapezoid(values, nm, axis=0)
    np.testing.assert_allclose(cumulative_cmf(830.0), total, rtol=TOTAL_RTOL)
    np.testing.assert_array_equal(cumulative_cmf([830.0, 831.0, 1e6]), np.tile(cumulative_cmf(830.0), (3, 1)))
    np.testing.assert_array_equal(cumulative_cmf([-5.0, 0.0, 359.99, 360.0]), np.zeros((4, 3)))


def test_cumulative_is_continuous_and_its_derivative_is_cmf():
    rng = np.random.default_rng(7)
    # Away from the 1 nm nodes (where the interpolant has kinks) a central difference of the
    # quadratic pieces is exact up to rounding.
    wavelengths = np.floor(rng.uniform(360.0, 830.0, 200)) + rng.uniform(0.1, 0.9, 200)
    h = 1e-4
    slope = (cumulative_cmf(wavelengths + h) - cumulative_cmf(wavelengths - h)) / (2 * h)
    np.testing.assert_allclose(slope, cmf(wavelengths), rtol=0, atol=SLOPE_ATOL)
    nodes = np.arange(361.0, 830.0)
    np.testing.assert_allclose(cumulative_cmf(nodes - 1e-12), cumulative_cmf(nodes), rtol=0, atol=CONTINUITY_ATOL)


# --- spectrum → XYZ -------------------------------------------------------------------------------


def test_equal_energy_spectrum_has_table_normalisation(reference):
    nm, values = reference
    xyz = spectrum_to_xyz(nm, np.ones(nm.size))
    np.testing.assert_allclose(xyz, np.trapezoid(values, nm, axis=0), rtol=TOTAL_RTOL)
    assert xyz[1] == pytest.approx(106.857, abs=QUOTED_Y_ATOL)


def test_blackbody_chromaticity_matches_colour_science(reference):
    nm, values = reference
    cmfs = colour.MSDS_CMFS[DATASET]
    sd = colour.sd_blackbody(6500, cmfs.shape)
    # "Integration" over the full 360–830 nm (colour's default, ASTM E308, trims 1 nm data to
    # 360–780 nm); an explicit equal-energy illuminant on the same shape is colour's emissive case.
    reference_xy = colour.XYZ_to_xy(colour.sd_to_XYZ(sd, cmfs, colour.sd_ones(cmfs.shape), method="Integration"))
    xyz = spectrum_to_xyz(sd.wavelengths, sd.values)
    xy = xyz[:2] / xyz.sum()
    np.testing.assert_allclose(xy, reference_xy, rtol=0, atol=BLACKBODY_XY_ATOL)
    # The whole difference is the trapezoid's half weight at the two end samples.
    ends = 0.5 * (sd.values[0] * values[0] + sd.values[-1] * values[-1])
    corrected = xyz + ends
    np.testing.assert_allclose(corrected[:2] / corrected.sum(), reference_xy, rtol=0, atol=BLACKBODY_CORRECTED_XY_ATOL)


def test_non_uniform_samples_and_batches(reference):
    rng = np.random.default_rng(99)
    wavelengths = np.sort(rng.uniform(300.0, 900.0, 300))
    spectra = rng.uniform(0.0, 2.0, (2, 3, wavelengths.size))
    integrand = spectra[..., np.newaxis] * reference_interp(reference, wavelengths)
    expected = np.trapezoid(integrand, wavelengths, axis=-2)
    out = spectrum_to_xyz(wavelengths, spectra)
    assert out.shape == (2, 3, 3)
    np.testing.assert_allclose(out, expected, rtol=ROUNDOFF, atol=0)
    np.testing.assert_allclose(spectrum_to_xyz(wavelengths, spectra[1, 2]), expected[1, 2], rtol=ROUNDOFF)


# --- validation -----------------------------------------------------------------------------------


@pytest.mark.parametrize("function", [cmf, cumulative_cmf])
def test_wavelength_validation(function):
    with pytest.raises(ValueError, match="finite.*nan"):
        function([500.0, np.nan])
    with pytest.raises(ValueError, match="finite.*inf"):
        function(np.inf)
    with pytest.raises(TypeError, match="real numbers.*got dtype"):
        function(["500"])
    with pytest.raises(TypeError, match="real numbers"):
        function(np.array([500 + 1j]))


def test_spectrum_validation():
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 3\).*got shape \(2,\)"):
        spectrum_to_xyz([400.0, 500.0, 600.0], [1.0, 2.0])
    with pytest.raises(ValueError, match=r"shape \(\.\.\., 2\).*got shape \(\)"):
        spectrum_to_xyz([400.0, 500.0], 1.0)
    with pytest.raises(ValueError, match="strictly increasing.*500.0 then 500.0"):
        spectrum_to_xyz([400.0, 500.0, 500.0], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="1-D.*at least 2"):
        spectrum_to_xyz([500.0], [1.0])
    with pytest.raises(ValueError, match="1-D"):
        spectrum_to_xyz([[400.0, 500.0]], [[1.0, 1.0]])
    with pytest.raises(ValueError, match="wavelengths_nm must be finite"):
        spectrum_to_xyz([400.0, np.nan], [1.0, 1.0])
    with pytest.raises(ValueError, match="spectral_values must be finite"):
        spectrum_to_xyz([400.0, 500.0], [1.0, np.inf])
    with pytest.raises(TypeError, match="spectral_values must hold real numbers"):
        spectrum_to_xyz([400.0, 500.0], ["a", "b"])

"""``terrell render`` with colour: ``--effects full`` for every ``--spectrum``, spectral EXR input,
exposure (``--exposure auto``, ``--auto-exposure``), ``--tonemap``, the help text, and one-line errors.

Renders go through :func:`terrell.cli.main.main` in this process (no interpreter start-up per call)
and are small (32×18 from a 64×32 panorama; the bundled panorama to 64×36), so the module runs in
seconds; the sigmoid's colour tables are built for β = 0.5 only.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import OpenEXR
import pytest
from tolerances import FLOAT32_ROUNDOFF

import terrell
from terrell.cli.main import main
from terrell.colour.blackbody import BLACKBODY_BAND_ERROR, blackbody_band_wavelengths, planck_radiance
from terrell.io.spectral_exr import write_spectral_exr
from terrell.render import AUTO_EXPOSURES, EFFECTS, SPECTRA, TONEMAPS

W, H = 32, 18
SMALL = ["--size", f"{W}x{H}"]
# "full" at β = 0 against "geometry": D = 1 everywhere, and every model is the identity there
# (docs/design.md §4); float32 rounding of the spectral round trip (~1e-7) is all that may differ
# (FLOAT32_ROUNDOFF).
#: A spectral panorama's colour at rest, rendered, against its band → colour sum: float32 filtering
#: and the accumulation over 32 groups of three bands.
SPECTRAL_RELATIVE = 1e-5


# --- fixtures and helpers --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def pano(tmp_path_factory) -> Path:
    """A smooth, colourful 64×32 PNG panorama (colours reaching the gamut's edges: 0 and 255)."""
    v, u = np.mgrid[0:32, 0:64]
    picture = np.stack(
        [127.5 + 127.5 * np.sin(2 * np.pi * u / 64), 127.5 + 127.5 * np.cos(2 * np.pi * v / 64), (4 * u + 2 * v) % 256],
        axis=-1,
    ).astype(np.uint8)
    path = tmp_path_factory.mktemp("colour") / "pano.png"
    assert cv2.imwrite(str(path), picture[:, :, ::-1])
    return path


@pytest.fixture(scope="module")
def blackbody_bands() -> tuple[np.ndarray, np.ndarray]:
    """Planck's law at 6500 K on the bands blackbody_panorama would choose for D in [0.5, 2] (94 of
    them; the tests look with β ≤ 0.5), an 8×16 panorama, scaled to peak 1."""
    wavelengths = blackbody_band_wavelengths((6500.0, 6500.0), (0.5, 2.0))
    spectrum = planck_radiance(wavelengths, 6500.0)
    bands = np.broadcast_to(spectrum / spectrum.max(), (8, 16, wavelengths.size)).astype(np.float32)
    return bands, wavelengths


@pytest.fixture(scope="module")
def spectral_exr(tmp_path_factory, blackbody_bands) -> Path:
    path = tmp_path_factory.mktemp("spectral") / "blackbody-6500K.exr"
    write_spectral_exr(path, *blackbody_bands)
    return path


def read_exr(path: Path) -> np.ndarray:
    exr = OpenEXR.File(str(path), separate_channels=True)
    channels = exr.channels()
    return np.stack([np.asarray(channels[c].pixels) for c in "RGB"], axis=-1)


def read_png(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert bgr is not None and bgr.dtype == np.uint8 and bgr.shape[2] == 3, path
    return bgr[:, :, ::-1]


def render_ok(capsys, argv: list[str]) -> Path:
    """``terrell render …`` succeeds, says where it wrote and writes that file; returns its path."""
    code = main(["render", *argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    output = Path(argv[argv.index("-o") + 1])
    assert "wrote" in out and str(output) in out, out
    assert output.is_file()
    return output


def assert_one_error_line(code: int, err: str, *names: str) -> None:
    """A non-zero status and exactly one ``terrell: error:`` line on stderr naming each of ``names``
    (as tests/cli/test_cli_errors.py's helper; test modules are not importable under importlib mode)."""
    assert code != 0, f"expected a failure, got status {code}"
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}: {err!r}"
    assert lines[0].startswith("terrell: error: ") and len(lines[0]) > len("terrell: error: "), lines[0]
    for name in names:
        assert name in lines[0], f"{name!r} not named in {lines[0]!r}"


# --- --effects full, every spectrum --------------------------------------------------------------------


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_full_effect_writes_png_for_every_spectrum(capsys, pano, tmp_path, spectrum):
    out = render_ok(
        capsys,
        [
            str(pano),
            "-o",
            str(tmp_path / "view.png"),
            "--beta",
            "0.5",
            "--effects",
            "full",
            "--spectrum",
            spectrum,
            *SMALL,
        ],
    )
    # The command line's picture is the library's render of the same view, code for code (the
    # physics of each model is tested against colour-science in tests/colour and tests/render).
    expected = terrell.render(pano, beta=0.5, effects="full", spectrum=spectrum, size=(W, H))
    assert expected.std() > 10.0  # the test panorama has structure, so equality means something
    np.testing.assert_array_equal(read_png(out), expected)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["view.png"]


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_full_effect_at_rest_is_geometry_in_linear_exr(capsys, pano, tmp_path, spectrum):
    common = [str(pano), "--beta", "0", "--look=30,-10,0", *SMALL]
    geometry = read_exr(render_ok(capsys, [*common, "-o", str(tmp_path / "geometry.exr"), "--effects", "geometry"]))
    full = read_exr(
        render_ok(capsys, [*common, "-o", str(tmp_path / "full.exr"), "--effects", "full", "--spectrum", spectrum])
    )
    assert full.dtype == np.float32 and full.shape == (H, W, 3)
    assert geometry.max() > 0.5  # a real picture, so the comparison means something
    np.testing.assert_allclose(full, geometry, rtol=FLOAT32_ROUNDOFF, atol=0.0)


def test_paper_figure_4_setting_equals_the_library(capsys, tmp_path):
    """Fig. 4 of the paper (β = 0.3, all effects, one stop darker), from the command line, is the
    library's render of the same view, code for code."""
    source = terrell.bundled_panorama_path()
    size = (64, 36)
    out = render_ok(
        capsys,
        [
            str(source),
            "-o",
            str(tmp_path / "fig4.png"),
            "--beta",
            "0.3",
            "--effects",
            "full",
            "--exposure=-1",
            "--size",
            f"{size[0]}x{size[1]}",
        ],
    )
    expected = terrell.render(source, beta=0.3, effects="full", exposure_ev=-1.0, size=size)
    np.testing.assert_array_equal(read_png(out), expected)


# --- spectral EXR input ---------------------------------------------------------------------------------


def test_spectral_exr_renders_with_full_effects(capsys, spectral_exr, blackbody_bands, tmp_path):
    out = render_ok(
        capsys,
        [
            str(spectral_exr),
            "-o",
            str(tmp_path / "view.png"),
            "--beta",
            "0.5",
            "--effects",
            "full",
            "--exposure=-3",
            *SMALL,
        ],
    )
    image = read_png(out)
    expected = terrell.render(
        terrell.SpectralPanorama(*blackbody_bands), beta=0.5, effects="full", exposure_ev=-3.0, size=(W, H)
    )
    np.testing.assert_array_equal(image, expected)


def test_spectral_exr_at_rest_has_the_colour_of_its_spectrum(capsys, spectral_exr, blackbody_bands, tmp_path):
    linear = read_exr(
        render_ok(
            capsys, [str(spectral_exr), "-o", str(tmp_path / "rest.exr"), "--beta", "0", "--effects", "full", *SMALL]
        )
    )
    rest = terrell.SpectralPanorama(*blackbody_bands).rgb()[0, 0]
    np.testing.assert_allclose(linear, np.broadcast_to(rest, linear.shape), rtol=SPECTRAL_RELATIVE)
    # The chromaticity of the exact 6500 K blackbody (which has another scale), but for the bands'
    # linear interpolation of Planck's law.
    reference = terrell.TemperaturePanorama(6500.0, height=8).rgb()[0, 0]
    np.testing.assert_allclose(rest / rest.sum(), reference / reference.sum(), rtol=BLACKBODY_BAND_ERROR)


# --- exposure and tone mapping ----------------------------------------------------------------------------


@pytest.mark.parametrize("method", AUTO_EXPOSURES)
def test_auto_exposure_from_the_command_line(capsys, pano, tmp_path, method):
    out = render_ok(
        capsys,
        [
            str(pano),
            "-o",
            str(tmp_path / "auto.png"),
            "--beta",
            "0.5",
            "--effects",
            "full",
            "--exposure",
            "auto",
            "--auto-exposure",
            method,
            "--tonemap",
            "aces",
            *SMALL,
        ],
    )
    expected = terrell.render(
        pano, beta=0.5, effects="full", exposure_ev="auto", auto_exposure=method, tonemap="aces", size=(W, H)
    )
    np.testing.assert_array_equal(read_png(out), expected)


@pytest.mark.parametrize("tonemap", TONEMAPS)
def test_tonemap_from_the_command_line(capsys, pano, tmp_path, tonemap):
    out = render_ok(
        capsys,
        [str(pano), "-o", str(tmp_path / "view.png"), "--beta", "0.5", "--exposure", "2", "--tonemap", tonemap, *SMALL],
    )
    expected = terrell.render(pano, beta=0.5, exposure_ev=2.0, tonemap=tonemap, size=(W, H))
    np.testing.assert_array_equal(read_png(out), expected)


def test_help_lists_colour_options_and_choices(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["render", "--help"])
    assert exit_info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    for option in ("--effects", "--spectrum", "--band", "--exposure", "--auto-exposure", "--tonemap"):
        assert option in text, option
    for choice in (*EFFECTS, *SPECTRA, *AUTO_EXPOSURES, *TONEMAPS):
        assert choice in text, choice
    assert "MIN,MAX" in text and "EV|auto" in text


# --- bad values: one line, non-zero exit ------------------------------------------------------------------


@pytest.mark.parametrize(
    "arguments, names",
    [
        pytest.param(["--effects", "full", "--band", "400,800"], ["--band", "400,800"], id="band-too-narrow"),
        pytest.param(["--effects", "full", "--band", "x,y"], ["--band", "x"], id="band-not-numbers"),
        pytest.param(["--effects", "full", "--band", "36,8300,9000"], ["--band"], id="band-three-values"),
        pytest.param(["--effects", "full", "--spectrum", "nope"], ["--spectrum", "nope"], id="spectrum"),
        pytest.param(
            ["--exposure", "auto", "--auto-exposure", "nope"], ["--auto-exposure", "nope"], id="auto-exposure"
        ),
        pytest.param(["--tonemap", "nope"], ["--tonemap", "nope"], id="tonemap"),
        pytest.param(["--effects", "nope"], ["--effects", "nope"], id="effects"),
    ],
)
def test_bad_colour_values_give_one_error_line(capsys, pano, tmp_path, arguments, names):
    target = tmp_path / "view.png"
    code = main(["render", str(pano), "-o", str(target), *arguments, *SMALL])
    out, err = capsys.readouterr()
    assert_one_error_line(code, err, *names)
    assert "wrote" not in out
    assert not any(tmp_path.iterdir())  # no output, no temporary file


# --- the sky ----------------------------------------------------------------------------------------------


def test_stars_and_the_cmb_on_black_are_the_library_render(capsys, tmp_path):
    # No panorama: the catalogue's stars brighter than magnitude 5 as seen, and the CMB, at β = 0.99
    # in full colour, in the galactic frame; the EXR is terrell.render of the same sky.
    out = render_ok(
        capsys,
        [
            "-o",
            str(tmp_path / "sky.exr"),
            "--stars",
            "5",
            "--cmb",
            "--sky-frame",
            "galactic",
            "--beta",
            "0.99",
            "--effects",
            "full",
            "--projection",
            "equirect",
            "--exposure",
            "20",
            *SMALL,
        ],
    )
    expected = terrell.render(
        None,
        stars=terrell.StarField.hipparcos(),
        cmb=True,
        sky_frame="galactic",
        magnitude_limit=5.0,
        beta=0.99,
        effects="full",
        projection="equirect",
        exposure_ev=20.0,
        size=(W, H),
        encoding="linear",
    )
    np.testing.assert_array_equal(read_exr(out), expected)
    assert expected.max() > 0.0


def test_a_render_without_a_panorama_or_a_sky_is_one_line(capsys, tmp_path):
    code = main(["render", "-o", str(tmp_path / "x.png")])
    assert_one_error_line(code, capsys.readouterr().err, "--stars")
    assert not (tmp_path / "x.png").exists()

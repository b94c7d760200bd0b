"""Full relativistic colour through the whole renderer (docs/design.md §4; §6 oracles 5, 6, 7).

References independent of the code under test: colour-science's blackbody spectra and their
tristimulus values (oracle 5), Planck's law and Wien's displacement law from their closed forms
(oracle 6), and the plain (geometry) render of the same view, which is itself checked against
py360convert elsewhere (oracle 7, β = 0). The Doppler factor of each output pixel is computed here
from its direction with the closed form D = γ(1 − β·d').
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from tolerances import FLOAT32_ATOL, FLOAT32_ROUNDOFF, ROUNDOFF

import terrell
from terrell.colour.blackbody import planck_radiance, wien_peak_nm
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import REC709_LUMA
from terrell.render import SPECTRA

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science notes that Matplotlib is absent
    import colour

#: Bands of the blackbody test: 200 log-spaced from 150 to 3000 nm (ratio 1.015; rest wavelengths
#: of the visible for D in [0.5, 2.4]).
TEST_BANDS_NM = np.geomspace(150.0, 3000.0, 200)
#: The renderer interpolates Planck's law linearly between the bands: the error of a smooth spectrum
#: is ~ (ln ratio)²/8 × its log-curvature, a few 1e-5 here (measured ≤ 6e-5); float32 adds 1e-7.
BAND_INTERPOLATION_RTOL = 3e-4
#: The radiation constants from the exact 2019 SI h, c, k_B (colour-science's defaults are older
#: roundings, c2 = 1.4388e-2 m K, off by 2e-5 relative in the exponent).
_H, _C, _K = 6.62607015e-34, 299792458.0, 1.380649e-23
EXACT_C1 = 2 * math.pi * _H * _C**2
EXACT_C2 = _H * _C / _K
#: One 8-bit code: the identity at rest through sRGB encoding (the issue's 1/255).
ONE_CODE = 1
#: float32 output of a float64 computation (a few roundings of 6e-8).
FLOAT32_RTOL = 2e-6
#: Planck's law coded here and by colour-science (with the exact constants): exp(c2/λT), c2/λT up to
#: ~700, turns the argument's rounding into ~700ε ≈ 1.5e-13; a wide margin.
PLANCK_LAW_RTOL = 1e-10
#: The peak found on a grid against Wien's law: within half the grid's step (7.5e-6 and 6.8e-6 of the
#: peak).
WIEN_GRID_RTOL = 1e-5
#: At β = 0.6 the Doppler effect moves the summit's mean chromaticity by more than this.
CHROMATICITY_SHIFT = 0.02
#: A spectral panorama's band path against the RGB path of its colour, at rest: float32 sums over the
#: bands against one float32 colour (a few float32 roundings per band), relative and for dark pixels.
BAND_PATH_RTOL = 1e-5
BAND_PATH_ATOL = 1e-6
#: Where no band reaches the visible, the image is black but for rounding.
BLACK_ATOL = 1e-9


def _equirect_dopplers(width: int, height: int, beta: float) -> np.ndarray:
    """D = γ(1 − β cos θ') at the centre of every pixel of an equirect view looking (and moving) along +z."""
    longitude = (np.arange(width) + 0.5) / width * 2 * math.pi - math.pi
    latitude = math.pi / 2 - (np.arange(height) + 0.5) / height * math.pi
    cos_theta = np.cos(latitude)[:, None] * np.cos(longitude)[None, :]  # z = cos φ cos λ
    gamma = 1 / math.sqrt(1 - beta * beta)
    return gamma * (1 - beta * cos_theta)


def _blackbody_rgb_colour_science(temperature: np.ndarray) -> np.ndarray:
    """Linear sRGB of B_λ(·, T) (W·m⁻²·sr⁻¹·nm⁻¹, flat = white convention) from colour-science."""
    observer = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    shape = colour.SpectralShape(360, 830, 1)
    out = []
    for t in np.ravel(temperature):
        sd = colour.sd_blackbody(float(t), shape, c1=EXACT_C1, c2=EXACT_C2)
        # k = 1: the plain sum over 1 nm, i.e. ∫ B cmf dλ with B per nm.
        xyz = colour.sd_to_XYZ(sd, observer, method="Integration", k=1)
        out.append(XYZ_E_TO_LINEAR_SRGB @ (np.asarray(xyz) / SPECTRUM_NORMALISATION))
    return np.array(out).reshape(np.shape(temperature) + (3,))


@pytest.mark.parametrize("temperature, beta", [(5000.0, 0.3), (6500.0, 0.5), (9000.0, 0.6)])
def test_blackbody_seen_moving_has_the_colour_of_a_blackbody_at_t_over_d(temperature, beta):
    # Oracle 5 through the whole pipeline: D⁻⁵ B(λ'/D, T) = B(λ', T/D), absolute (not just hue).
    panorama = terrell.blackbody_panorama(temperature, height=16, scale=1.0, wavelengths_nm=TEST_BANDS_NM)
    width, height = 48, 24
    image = terrell.render(
        panorama, beta=beta, projection="equirect", size=(width, height), effects="full", encoding="linear"
    )
    doppler = _equirect_dopplers(width, height, beta)
    # Several D per test: a column of pixels from ahead (D < 1) to behind (D > 1).
    rows, cols = np.meshgrid(np.arange(0, height, 3), np.arange(0, width, 4), indexing="ij")
    reference = _blackbody_rgb_colour_science(temperature / doppler[rows, cols])
    assert doppler[rows, cols].min() < 0.9 and doppler[rows, cols].max() > 1.1
    in_gamut = np.all(reference >= 0.0, axis=-1)
    assert in_gamut.mean() > 0.5
    np.testing.assert_allclose(image[rows, cols][in_gamut], reference[in_gamut], rtol=BAND_INTERPOLATION_RTOL)


def test_planck_and_wien_against_independent_references():
    wavelengths = np.geomspace(100.0, 20000.0, 200)
    for temperature in (300.0, 3000.0, 5778.0, 20000.0):
        # colour-science's default radiation constants are older roundings (c2 = 1.4388e-2 m K), which
        # matter in the Wien tail (e^(c2/λT) with c2/λT ~ 500); given the exact 2019 SI values it is
        # the same law.
        reference = colour.colorimetry.planck_law(wavelengths * 1e-9, temperature, c1=EXACT_C1, c2=EXACT_C2) * 1e-9
        np.testing.assert_allclose(planck_radiance(wavelengths, temperature), reference, rtol=PLANCK_LAW_RTOL)
        # Wien: the peak of B_λ on a fine grid.
        grid = np.linspace(0.5, 2.0, 200_001) * wien_peak_nm(temperature)
        assert grid[np.argmax(planck_radiance(grid, temperature))] == pytest.approx(
            wien_peak_nm(temperature), rel=WIEN_GRID_RTOL
        )


@pytest.mark.parametrize("doppler", [0.3, 0.8, 1.7, 4.0])
def test_wien_peak_of_the_seen_spectrum_moves_by_d(doppler):
    # Oracle 6: the seen spectrum D⁻⁵ B(λ'/D, T) peaks at D·λ_max(T), and is B(λ', T/D).
    temperature = 5000.0
    grid = np.linspace(0.3, 3.0, 400_001) * doppler * wien_peak_nm(temperature)
    seen = doppler**-5 * planck_radiance(grid / doppler, temperature)
    assert grid[np.argmax(seen)] == pytest.approx(doppler * wien_peak_nm(temperature), rel=WIEN_GRID_RTOL)
    np.testing.assert_allclose(seen, planck_radiance(grid, temperature / doppler), rtol=ROUNDOFF)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_full_at_rest_equals_geometry_on_the_summit_panorama(summit, spectrum):
    # Every model is the identity at D = 1: at β = 0, full = geometry within one 8-bit code.
    kwargs = dict(beta=0.0, look_deg=(40.0, -10.0, 0.0), size=(160, 90))
    geometry = terrell.render(summit, **kwargs)
    full = terrell.render(summit, effects="full", spectrum=spectrum, **kwargs)
    assert int(np.abs(full.astype(int) - geometry).max()) <= ONE_CODE


def test_grey_seen_moving_is_white_at_d_to_the_minus_five_per_wavelength():
    # A grey surface is the dominant-wavelength model's flat band: seen shifted it stays flat over
    # the visible, at D⁻⁵ per nm (its power over the whole band goes as D⁻⁴; tested in test_models).
    grey = np.full((16, 32, 3), 0.25, dtype=np.float32)
    beta = 0.7
    width, height = 32, 16
    image = terrell.render(
        grey, beta=beta, projection="equirect", size=(width, height), effects="full", encoding="linear"
    )
    doppler = _equirect_dopplers(width, height, beta)
    np.testing.assert_allclose(image, np.repeat((0.25 * doppler**-5)[..., None], 3, axis=2), rtol=FLOAT32_RTOL)


def test_doppler_effect_changes_colour_and_keeps_the_rest_luminance(summit):
    kwargs = dict(beta=0.6, look_deg=(0.0, 0.0, 0.0), size=(96, 54), encoding="linear")
    geometry = terrell.render(summit, **kwargs)
    shifted = terrell.render(summit, effects="doppler", **kwargs)
    luma = np.array([0.2126, 0.7152, 0.0722])
    np.testing.assert_allclose(shifted @ luma, geometry @ luma, rtol=FLOAT32_RTOL, atol=FLOAT32_ATOL)

    # … but not its chromaticity.
    def chromaticity(image):
        return image[..., :2] / np.maximum(image.sum(-1, keepdims=True), 1e-12)

    assert np.mean(np.abs(chromaticity(shifted) - chromaticity(geometry))) > CHROMATICITY_SHIFT


@pytest.mark.parametrize("look_yaw", [0.0, 180.0], ids=["ahead", "behind"])
def test_full_brightness_of_a_flat_spectrum_is_d_to_the_minus_5_at_every_pixel(look_yaw):
    # A uniform grey world is all flat part in the dominant-wavelength model: L'_λ = D⁻⁵ L_λ(λ/D) is
    # flat again, D⁻⁵ as bright, wherever the band still covers the window [360/D, 830/D] nm (D in
    # [0.1, 10] for the default band). So every pixel is grey with luminance 0.18·D⁻⁵ — the exponent
    # itself, ahead (brighter) and behind (darker); spikes would scale as D⁻⁴ (docs/design.md §4).
    grey = terrell.Panorama(np.full((64, 128, 3), 0.18, dtype=np.float32))
    beta, width, height = 0.5, 33, 19
    image = terrell.render(grey, beta=beta, heading_deg=(0.0, 0.0), look_deg=(look_yaw, 0.0, 0.0), size=(width, height),
                           effects="full", encoding="linear").astype(np.float64)  # fmt: skip
    # Each pixel centre's ray of the 90° pinhole, and its angle to the motion (+z).
    focal = 0.5 * width / math.tan(math.radians(45.0))
    x, y = np.meshgrid(np.arange(width) + 0.5 - 0.5 * width, 0.5 * height - (np.arange(height) + 0.5))
    cos_theta = focal / np.sqrt(x * x + y * y + focal * focal) * (1.0 if look_yaw == 0.0 else -1.0)
    doppler = (1.0 - beta * cos_theta) / math.sqrt(1.0 - beta * beta)
    expected = 0.18 * doppler**-5
    for channel in range(3):
        np.testing.assert_allclose(image[:, :, channel], expected, rtol=FLOAT32_RTOL)
    assert (expected.max() > 0.18 * 4) if look_yaw == 0.0 else (expected.max() < 0.18 / 4)


def test_spectral_panorama_at_rest_renders_as_its_rgb():
    rng = np.random.default_rng(5)
    wavelengths = np.linspace(380.0, 780.0, 8)
    bands = rng.random((16, 32, 8)).astype(np.float32)
    spectral = terrell.SpectralPanorama(bands, wavelengths)
    rgb = spectral.rgb()
    assert np.all(rgb >= 0.0)  # gamut-mapped as the renderer maps the summed bands
    kwargs = dict(beta=0.0, projection="equirect", size=(32, 16), encoding="linear", sampling="bilinear")
    # Both through the renderer: the band path (geometry, no shift) and the RGB path of its colour.
    spectral_image = terrell.render(spectral, **kwargs)
    # A (bands, wavelengths) pair is the same panorama.
    np.testing.assert_array_equal(terrell.render((bands, wavelengths), **kwargs), spectral_image)
    rgb_image = terrell.render(np.ascontiguousarray(rgb), **kwargs)
    np.testing.assert_allclose(spectral_image, rgb_image, rtol=BAND_PATH_RTOL, atol=BAND_PATH_ATOL)
    # With a shift the bands move: seen with D = 1/3 (ahead at β = 0.8) the visible window shows
    # rest wavelengths 1080–2490 nm, beyond the last band, so full colour ahead is black.
    ahead = terrell.render(spectral, beta=0.8, size=(8, 8), fov_deg=2.0, effects="full", encoding="linear")
    np.testing.assert_allclose(ahead, 0.0, atol=BLACK_ATOL)


def test_every_effect_renders_a_spectral_panorama_as_its_definition_says():
    # Blackbodies from 1000 K to 30000 K across the panorama, seen at β = 0.9 over the whole sphere.
    # 96 log-spaced bands over the window of D in [0.1, 10]: the definitions hold for any bands (their
    # accuracy against Planck's law is tests/render/test_blackbody.py's).
    panorama = terrell.blackbody_panorama(np.linspace(1000.0, 30000.0, 32)[None, :].repeat(16, axis=0), scale=None,
                                          wavelengths_nm=np.geomspace(36.0, 8300.0, 96))  # fmt: skip
    beta, width, height = 0.9, 32, 16
    images = {
        effects: terrell.render(
            panorama, beta=beta, projection="equirect", size=(width, height), effects=effects, encoding="linear"
        )
        for effects in ("geometry", "searchlight", "doppler", "full")
    }
    for effects, image in images.items():
        assert np.all(np.isfinite(image)) and np.all(image >= 0.0), effects
    geometry = images["geometry"].astype(np.float64)
    assert geometry.max() > 0.0
    # searchlight = geometry × D⁻⁴ at each pixel centre, D = γ(1 − β cos θ) for the pixel's view
    # direction (docs/design.md §1–3), written out here from the equirect pixel mapping.
    latitude = 0.5 * np.pi - np.pi * (np.arange(height) + 0.5) / height
    longitude = 2.0 * np.pi * (np.arange(width) + 0.5) / width - np.pi
    cos_theta = np.cos(latitude)[:, None] * np.cos(longitude)[None, :]
    doppler = (1.0 - beta * cos_theta) / math.sqrt(1.0 - beta * beta)
    np.testing.assert_allclose(images["searchlight"], geometry * doppler[..., None] ** -4, rtol=FLOAT32_ROUNDOFF)
    # doppler shifts colour at the rest luminance: its luminance is geometry's (gamut mapping keeps it).
    luma = np.array(REC709_LUMA)
    np.testing.assert_allclose(images["doppler"] @ luma, geometry @ luma, rtol=FLOAT32_ROUNDOFF)
    # ... while its colours did change (the spectra were shifted).
    assert np.abs(images["doppler"] - geometry).max() > 0.1 * geometry.max()


def test_spectral_panorama_validation():
    with pytest.raises(ValueError, match="wavelengths"):
        terrell.SpectralPanorama(np.zeros((4, 8, 3), np.float32), [500.0, 400.0, 600.0])
    with pytest.raises(ValueError, match="shape"):
        terrell.SpectralPanorama(np.zeros((4, 8), np.float32), [500.0])
    with pytest.raises(TypeError, match="float"):
        terrell.SpectralPanorama(np.zeros((4, 8, 3), np.uint8), [400.0, 500.0, 600.0])
    with pytest.raises(ValueError, match="temperature"):
        terrell.blackbody_panorama(-5.0)
    with pytest.raises(ValueError, match="scale"):
        terrell.blackbody_panorama(5000.0, scale=0.0)


def test_band_is_validated_for_every_effect():
    grey = np.full((8, 16, 3), 0.5, dtype=np.float32)
    for effects in ("geometry", "full"):
        with pytest.raises(ValueError, match="band_nm"):
            terrell.render(grey, beta=0.5, size=(4, 4), effects=effects, band_nm=(400.0, 800.0))


def test_a_spectral_panorama_of_one_band_group_keeps_its_rest_luminance_with_doppler():
    # Three bands are one group of the compiled loop: its three values are radiances at three
    # wavelengths, not a colour, so the rest luminance kept by effects="doppler" is the colour's.
    rng = np.random.default_rng(7)
    bands = rng.uniform(0.1, 1.0, (8, 16, 3)).astype(np.float32)
    panorama = terrell.SpectralPanorama(bands, np.array([450.0, 550.0, 650.0]))
    kwargs = dict(beta=0.6, projection="equirect", size=(16, 8), encoding="linear")
    geometry = terrell.render(panorama, effects="geometry", **kwargs).astype(np.float64)
    doppler = terrell.render(panorama, effects="doppler", **kwargs).astype(np.float64)
    luma = np.array(REC709_LUMA)
    # Where D moves all three lines out of the visible (behind: D up to 2, 450 nm → 900 nm) the
    # shifted colour is black and has no luminance to scale, as for RGB panoramas.
    seen = doppler @ luma > 0.0
    assert 0.5 < seen.mean() < 1.0
    np.testing.assert_allclose((doppler @ luma)[seen], (geometry @ luma)[seen], rtol=FLOAT32_ROUNDOFF)
    assert np.abs(doppler - geometry).max() > 0.05 * geometry.max()  # the colours did shift

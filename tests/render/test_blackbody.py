"""Blackbodies through the renderer: the exact temperature path and the band path (docs/design.md §4,
"Blackbodies"; §6 oracles 5 and 6).

The reference is colour-science's Planck's law and CIE table, integrated as the project defines the
integral (``planck_reference``; its docstring says why not ``sd_to_XYZ``). Each output pixel's
direction and Doppler factor come from the closed forms of docs/design.md §1 and §3, written out here;
the temperature seen from a rendered colour, from colour-science's CCT.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from planck_reference import REFERENCE_RTOL, reference_xyz
from tolerances import FLOAT32_ROUNDOFF

import terrell
from terrell.colour.blackbody import WIEN_CONSTANT_NM_K, blackbody_rgb
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import REC709_LUMA
from terrell.errors import InputError

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science notes that Matplotlib is absent
    import colour

#: The temperature path against the reference, per channel relative to the pixel's luminance: the
#: reference's own quadrature error (REFERENCE_RTOL, 1.2e-5 at 300 K) and float32 output (6e-8); the
#: Planck table's interpolation adds ≤ 1e-8 (measured in all: 3e-7 at β = 0.99, ahead and behind).
TEMPERATURE_PATH_RTOL = REFERENCE_RTOL + FLOAT32_ROUNDOFF
#: The band path's bound, from the issue: luminance within 1e-3 of the exact colour, and ΔE2000 ≤ 0.1.
BAND_LUMINANCE_RTOL = 1e-3
BAND_DELTA_E = 0.1
#: The temperature recovered from a rendered colour by colour-science's Ohno (2013) CCT, for the exact
#: path: Ohno's method on the Planckian locus and colour-science's locus (from its 1 nm sums) against
#: the project's integral, each ~1e-5 relative from 3000 K to 13000 K (measured in all: 9e-6).
RECOVERED_TEMPERATURE_RTOL = 3e-5
#: … and for the band path, whose interpolation error (BLACKBODY_BAND_ERROR, 4e-4 by design) moves
#: the chromaticity by about as much (measured: 4.2e-4).
BAND_RECOVERED_TEMPERATURE_RTOL = 1e-3

_LUMA = np.array(REC709_LUMA)
#: The integrals (per nm) → linear sRGB: the project's convention that a flat spectrum of 1 is white.
_XYZ_TO_RGB = XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION


def _reference_rgb(temperature: np.ndarray, log_scale: float = 0.0) -> np.ndarray:
    """Linear sRGB of e^log_scale × B_λ(·, T), from the reference integrals."""
    return reference_xyz(temperature, log_scale) @ _XYZ_TO_RGB.T


def _equirect_view(width: int, height: int, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """Each pixel centre's view direction d′ of an equirect view along +z (docs/design.md §1), and its
    D = γ(1 − β d′_z) for motion along +z (§3)."""
    longitude = (np.arange(width) + 0.5) / width * 2 * math.pi - math.pi
    latitude = math.pi / 2 - (np.arange(height) + 0.5) / height * math.pi
    lat, lon = np.meshgrid(latitude, longitude, indexing="ij")
    direction = np.stack([np.cos(lat) * np.sin(lon), np.sin(lat), np.cos(lat) * np.cos(lon)], axis=-1)
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    return direction, gamma * (1.0 - beta * direction[..., 2])


def _render(panorama, beta: float, effects: str = "full", size=(64, 32)) -> np.ndarray:
    return terrell.render(
        panorama, beta=beta, projection="equirect", size=size, effects=effects, encoding="linear", sampling="bilinear"
    ).astype(np.float64)


def _check_colour(image, reference, rtol, *, some_in_gamut=True):
    """Every channel within rtol of the pixel's luminance where the reference is in the sRGB gamut
    (some pixels must be, unless ``some_in_gamut`` is False); the luminance everywhere (the gamut
    mapping keeps it)."""
    luminance = reference @ _LUMA
    in_gamut = np.all(reference >= 0.0, axis=-1)
    assert in_gamut.any() or not some_in_gamut
    error = np.abs(image - reference) / luminance[..., np.newaxis]
    assert np.all(error[in_gamut] <= rtol)
    np.testing.assert_allclose(image @ _LUMA, luminance, rtol=rtol)


# --- the temperature path ------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [0.9, 0.99])
def test_a_temperature_panorama_is_seen_as_a_blackbody_at_t_over_d_ahead_and_behind(beta):
    # Oracle 5, exact: D⁻⁵ B(λ′/D, T) = B(λ′, T/D) at every pixel of the whole sphere (D from
    # 0.23 to 4.4 at β = 0.9, 0.088 to 14 at β = 0.99), in absolute units.
    # Pixels small against the angle over which D changes (at 64×32 and β = 0.99 the loop would take
    # 3² samples a pixel near the apex for the pixel's mean, terrell.render.apex): each pixel is then
    # its centre's colour.
    panorama = terrell.TemperaturePanorama(6500.0, height=8)
    image = _render(panorama, beta, size=(256, 128))
    _, doppler = _equirect_view(256, 128, beta)
    assert doppler.min() < 1.0 / 4.0 and doppler.max() > 4.0
    _check_colour(image, _reference_rgb(6500.0 / doppler, panorama.log_scale), TEMPERATURE_PATH_RTOL)


def test_a_temperature_map_is_aberrated_and_shifted_texel_by_texel():
    # A map linear in the texel row, T_j = 2000 K + 300 K·j: bilinear sampling reproduces it exactly
    # between row centres, so each pixel sees T(v) at the object-frame direction the closed-form
    # aberration gives, d = [d′ + ((γ − 1) d′_z − γβ) ẑ] / (γ(1 − β d′_z)), shifted to T(v)/D.
    beta, height = 0.9, 64
    rows = 2000.0 + 300.0 * np.arange(height)
    panorama = terrell.TemperaturePanorama(np.repeat(rows[:, None], 2 * height, axis=1), scale=1.0)
    # Pixels small against the angle over which D changes, as above (at 64×32 the searchlight's D⁻⁴
    # would take 2² samples a pixel near the apex).
    direction, doppler = _equirect_view(256, 128, beta)
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    rest = direction.copy()
    rest[..., 2] += (gamma - 1.0) * direction[..., 2] - gamma * beta
    rest /= (gamma * (1.0 - beta * direction[..., 2]))[..., np.newaxis]
    v = height * (0.5 - np.arcsin(np.clip(rest[..., 1], -1.0, 1.0)) / math.pi)
    temperature = 2000.0 + 300.0 * (v - 0.5)
    # Pixels whose lookup falls between the first and last row centres (not clamped at a pole).
    inner = (v > 0.5 + 1e-6) & (v < height - 0.5 - 1e-6)
    assert inner.mean() > 0.9
    images = {
        effects: _render(panorama, beta, effects, size=(256, 128))
        for effects in ("geometry", "searchlight", "doppler", "full")
    }
    full = _reference_rgb(temperature / doppler)
    _check_colour(images["full"][inner], full[inner], TEMPERATURE_PATH_RTOL)
    # geometry: the colour at rest of the temperature seen there; searchlight: that × D⁻⁴.
    rest_colour = _reference_rgb(temperature)
    _check_colour(images["geometry"][inner], rest_colour[inner], TEMPERATURE_PATH_RTOL)
    np.testing.assert_allclose(
        images["searchlight"], images["geometry"] * doppler[..., None] ** -4.0, rtol=FLOAT32_ROUNDOFF
    )
    # doppler: full's colour at geometry's luminance (where full's colour is in gamut; gamut mapping
    # keeps luminance, not the ratio of the channels).
    doppler_image = images["doppler"][inner]
    np.testing.assert_allclose(doppler_image @ _LUMA, rest_colour[inner] @ _LUMA, rtol=TEMPERATURE_PATH_RTOL)
    in_gamut = np.all(full[inner] >= 0.0, axis=-1)
    ratio = (rest_colour[inner] @ _LUMA) / (full[inner] @ _LUMA)
    error = np.abs(doppler_image - full[inner] * ratio[:, None]) / (rest_colour[inner] @ _LUMA)[:, None]
    assert in_gamut.mean() > 0.5 and error[in_gamut].max() <= TEMPERATURE_PATH_RTOL


def test_a_cold_map_needs_a_scale_and_a_hot_one_is_normalised_to_luminance_one():
    panorama = terrell.TemperaturePanorama(np.full((8, 16), 40.0))
    # At 40 K the visible radiance is e^-434 W·m⁻²·sr⁻¹: normalised in logarithms, it is 1 at rest.
    assert _render(panorama, 0.0, size=(8, 4)) @ _LUMA == pytest.approx(np.ones((4, 8)), rel=TEMPERATURE_PATH_RTOL)
    assert panorama.rgb() @ _LUMA == pytest.approx(np.ones((8, 16)), rel=TEMPERATURE_PATH_RTOL)
    # The microwave background: black at rest in absolute units, and not normalisable.
    with pytest.raises(ValueError, match="scale="):
        terrell.TemperaturePanorama(2.7255, height=4)
    cmb = terrell.TemperaturePanorama(2.7255, height=4, scale=1.0)
    assert np.all(_render(cmb, 0.0, size=(8, 4)) == 0.0)
    # Seen at η = 7.6 (γ ≈ 1000) it is a blackbody at 2.7255 K · e^7.6 ahead (~5450 K), visible.
    eta = 7.6
    ahead = terrell.render(cmb, rapidity=eta, size=(3, 3), fov_deg=1e-3, effects="full", encoding="linear")[
        1, 1
    ].astype(np.float64)
    reference = _reference_rgb(np.array(2.7255 * math.exp(eta)))
    np.testing.assert_allclose(ahead @ _LUMA, reference @ _LUMA, rtol=TEMPERATURE_PATH_RTOL)


def test_temperature_panorama_validation():
    with pytest.raises(ValueError, match="temperature"):
        terrell.TemperaturePanorama(-1.0)
    with pytest.raises(ValueError, match="temperature"):
        terrell.TemperaturePanorama(np.full((4, 8), np.nan))
    with pytest.raises(ValueError, match="scale"):
        terrell.TemperaturePanorama(5000.0, scale=0.0)
    with pytest.raises(InputError, match="2:1"):
        terrell.TemperaturePanorama(np.full((4, 6), 5000.0))
    # T = 0 is black, everywhere the renderer looks.
    black = terrell.TemperaturePanorama(np.zeros((4, 8)), scale=1.0)
    assert np.all(_render(black, 0.9, size=(8, 4)) == 0.0)


def test_the_loops_planck_colour_matches_the_exact_integrals_from_20_k_to_1e13_k():
    # The compiled stage (the Planck table, cubic Hermite over ln T, and Rayleigh–Jeans past 1e12 K)
    # against the integrals it tabulates, each temperature normalised to luminance 1 at rest: 20 K to
    # 300 K against blackbody_rgb (colour-science's planck_law overflows there; the integrals are
    # checked against it from 300 K in tests/colour/test_blackbody.py), above against the reference.
    for temperature in np.geomspace(20.0, 1e13, 13):
        panorama = terrell.TemperaturePanorama(temperature, height=2)
        seen = _render(panorama, 0.0, size=(4, 2))
        if temperature < 300.0:
            exact = blackbody_rgb(np.full((2, 4), temperature), log_scale=panorama.log_scale)
        else:
            exact = _reference_rgb(np.full((2, 4), temperature), panorama.log_scale)
        # Below ~1900 K and above ~2e5 K the Planckian locus leaves the sRGB gamut (then luminance only).
        _check_colour(seen, exact, TEMPERATURE_PATH_RTOL, some_in_gamut=False)
        assert exact @ _LUMA == pytest.approx(np.ones((2, 4)), rel=TEMPERATURE_PATH_RTOL)


# --- the band path -------------------------------------------------------------------------------


@pytest.mark.parametrize("temperature", [6500.0, 3000.0])
@pytest.mark.parametrize("beta", [0.9, 0.98])
def test_blackbody_bands_are_accurate_for_d_from_a_tenth_to_ten(temperature, beta):
    # The default bands of blackbody_panorama serve D in [0.1, 10]: β = 0.98 sees D from 0.10 to 9.95.
    panorama = terrell.blackbody_panorama(temperature, height=8, scale=1.0)
    width, height = 48, 24
    image = _render(panorama, beta, size=(width, height))
    _, doppler = _equirect_view(width, height, beta)
    seen_xyz = reference_xyz(temperature / doppler)
    reference = seen_xyz @ _XYZ_TO_RGB.T
    np.testing.assert_allclose(image @ _LUMA, reference @ _LUMA, rtol=BAND_LUMINANCE_RTOL)
    # ΔE2000 of the colours in the sRGB gamut (the rest are desaturated by design), each normalised to
    # the reference's Y = 100 under the equal-energy white the integrals are relative to.
    in_gamut = np.all(reference >= 0.0, axis=-1)
    assert in_gamut.any()
    image_xyz = image @ np.linalg.inv(_XYZ_TO_RGB).T
    white = np.array([1.0 / 3.0, 1.0 / 3.0])
    y = seen_xyz[..., 1:2]
    delta_e = colour.delta_E(
        colour.XYZ_to_Lab(image_xyz / y, illuminant=white),
        colour.XYZ_to_Lab(seen_xyz / y, illuminant=white),
        method="CIE 2000",
    )
    assert delta_e[in_gamut].max() <= BAND_DELTA_E


# --- Wien's law through the renderer -------------------------------------------------------------


def _recovered_temperature(rgb: np.ndarray) -> np.ndarray:
    """Colour-science's CCT (Ohno 2013) of linear sRGB colours in the project's convention."""
    xyz = rgb @ np.linalg.inv(_XYZ_TO_RGB).T
    uv = colour.xy_to_UCS_uv(xyz[..., :2] / xyz.sum(axis=-1, keepdims=True))
    return np.asarray(colour.temperature.uv_to_CCT(uv, method="Ohno 2013"))[..., 0]


@pytest.mark.parametrize("path", ["temperature", "bands"])
def test_the_wien_peak_seen_moves_by_d(path):
    # Oracle 6 through the renderer: the seen spectrum peaks at D·λ_max(T), i.e. it is a blackbody
    # at T′ = T/D. T′ is recovered from each rendered colour with colour-science's CCT, and
    # b/T′ = D·b/T checked along the equator, ahead and behind (T/D from 3300 K to 12900 K, where the
    # colours are in gamut and the CCT is reliable).
    temperature, beta = 6500.0, 0.6
    panorama = (
        terrell.TemperaturePanorama(temperature, height=8)
        if path == "temperature"
        else terrell.blackbody_panorama(temperature, height=8)
    )
    width, height = 48, 24
    image = _render(panorama, beta, size=(width, height))
    _, doppler = _equirect_view(width, height, beta)
    row = image[height // 2]
    d = doppler[height // 2]
    recovered = _recovered_temperature(row)
    peak_seen = WIEN_CONSTANT_NM_K / recovered
    rtol = RECOVERED_TEMPERATURE_RTOL if path == "temperature" else BAND_RECOVERED_TEMPERATURE_RTOL
    np.testing.assert_allclose(peak_seen, d * WIEN_CONSTANT_NM_K / temperature, rtol=rtol)
    assert d.min() < 0.55 and d.max() > 1.9  # the peak moved both ways: to 224 nm ahead, 890 nm behind

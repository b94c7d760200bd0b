"""Exposure, tone mapping and automatic exposure (docs/design.md §4: "exposure and tone mapping are
separate from physics … never clamp before the physics"), and the "full" effect's output range.

The tone mappers are checked against formulas written here from their published definitions (S. Hill's
fit of the ACES RRT + sRGB ODT, BakingLab ``ACES.hlsl``; Reinhard et al. 2002's global operator), the
8-bit encoding against the IEC 61966-2-1 curve written here too. Panoramas are tiny (16×32 … 128×256)
and renders small, so the module runs in seconds once the colour tables of each spectrum are built.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import FLOAT32_ROUNDOFF, SAME_EV_ATOL

import terrell
from terrell.constants import REC709_LUMA
from terrell.options import AUTO_EXPOSURE_KEY, LOG_AVERAGE_DELTA
from terrell.render import SPECTRA, auto_exposure_ev, encode_srgb
from terrell.sampling.panorama import COVERAGE_HEIGHT

#: The 8-bit result of a float32 pipeline against a float64 formula: a value within rounding of a
#: code boundary may land on either side, so one code value either way.
CODE_TOLERANCE = 1
# Reinhard et al.'s δ in the log-average (terrell.options.LOG_AVERAGE_DELTA), exp(mean ln(δ + L)): for
# constant L it gives L + δ, so the EV is off log2(0.18/L) by log2(1 + δ/L) ≤ δ/(L ln 2); the bound
# below uses L ≥ 0.5.
# float32 filtering of a constant panorama: the filter weights sum to 1 only to float32 rounding
# (FLOAT32_ROUNDOFF).
#: EV tolerance of the log-average on a constant panorama of luminance ≥ 0.5: the δ bias plus filtering.
LOG_AVERAGE_EV_TOLERANCE = LOG_AVERAGE_DELTA / (0.5 * math.log(2.0)) + 2 * FLOAT32_ROUNDOFF
#: EV tolerance of the percentile on a constant panorama: float32 filtering only (no δ there).
PERCENTILE_EV_TOLERANCE = 2 * FLOAT32_ROUNDOFF
#: What 0.4 % of pixels 2·10⁴ times brighter pull the log-average down by, at least (ln 2·10⁴ ≈ 9.9 times
#: 0.4 %: ~0.06 stops).
BRIGHT_PULL_EV = 0.05
#: A covered panorama's exposure by hand (its coverage rendered as an image through the same view) against
#: auto_exposure_ev's own: the two routes' float32 rounding of the coverage and the preview. Not measured,
#: and much looser than SAME_EV_ATOL.
COVERAGE_EV_ATOL = 1e-4

#: Rec.709 luminance weights (the Y row of the sRGB → XYZ matrix, IEC 61966-2-1).
LUMA = np.array([0.2126, 0.7152, 0.0722])

# S. Hill, BakingLab ACES.hlsl (MIT): sRGB → (RRT_SAT ∘ AP1 ∘ D65→D60) and (ODT_SAT ∘ … → sRGB).
HILL_INPUT = np.array(
    [
        [0.59719, 0.35458, 0.04823],
        [0.07600, 0.90834, 0.01566],
        [0.02840, 0.13383, 0.83777],
    ]
)
HILL_OUTPUT = np.array(
    [
        [1.60475, -0.53108, -0.07367],
        [-0.10208, 1.10813, -0.00605],
        [-0.00327, -0.07276, 1.07602],
    ]
)


def hill_aces(rgb: np.ndarray) -> np.ndarray:
    """Hill's ACESFitted: input matrix, RRTAndODTFit per channel, output matrix, saturate."""
    v = rgb @ HILL_INPUT.T
    a = v * (v + 0.0245786) - 0.000090537
    b = v * (0.983729 * v + 0.4329510) + 0.238081
    return np.clip((a / b) @ HILL_OUTPUT.T, 0.0, 1.0)


def srgb8(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding of linear values clipped to [0, 1], rounded to 8-bit codes."""
    x = np.clip(linear, 0.0, 1.0)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    return np.rint(255.0 * encoded).astype(np.int64)


def as_image(values) -> np.ndarray:
    """(N, 3) colours (or N greys) as a float32 (1, N, 3) image."""
    arr = np.asarray(values, dtype=np.float32)
    if arr.ndim == 1:
        arr = np.repeat(arr[:, None], 3, axis=1)
    return arr.reshape(1, -1, 3)


def constant_panorama(value, height: int = 16) -> terrell.Panorama:
    return terrell.Panorama(np.broadcast_to(np.asarray(value, dtype=np.float32), (height, 2 * height, 3)).copy())


@pytest.fixture(scope="module")
def hdr_colours() -> np.ndarray:
    """Colours from black to HDR: random ones over five decades, primaries, greys, a few huge values."""
    rng = np.random.default_rng(2024)
    random = rng.random((400, 3)) * np.exp(rng.uniform(np.log(1e-3), np.log(1e2), (400, 1)))
    special = [
        [0, 0, 0],
        [1, 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [1, 0, 1],
        [1, 1, 1],
        [0.18, 0.18, 0.18],
        [8, 0.1, 0],
        [1e3, 1e3, 1e3],
    ]
    return np.vstack([random, special]).astype(np.float32)


@pytest.fixture(scope="module")
def colourful() -> terrell.Panorama:
    """A smooth, colourful, partly HDR 32×64 float panorama."""
    v, u = np.mgrid[0:32, 0:64]
    rgb = np.stack(
        [
            0.6 + 0.5 * np.sin(2 * np.pi * u / 64),
            0.5 + 0.4 * np.cos(2 * np.pi * v / 32),
            0.2 + 3.0 * ((u + 2 * v) % 16 == 0),
        ],
        axis=-1,
    )
    return terrell.Panorama(rgb.astype(np.float32))


# --- ACES ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("exposure_ev", [0.0, 1.5, -2.25])
def test_aces_matches_hills_fit(hdr_colours, exposure_ev):
    image = as_image(hdr_colours)
    got = encode_srgb(image, exposure_ev=exposure_ev, tonemap="aces").astype(np.int64)
    expected = srgb8(hill_aces(image.astype(np.float64) * 2.0**exposure_ev))
    assert got.shape == expected.shape
    assert np.abs(got - expected).max() <= CODE_TOLERANCE
    # The curve's ends: black stays code 0 (its fit dips below 0 there and is clamped) and the
    # brightest white saturates at 255.
    ends = encode_srgb(
        np.array([[[0.0, 0.0, 0.0], [1e3, 1e3, 1e3]]], dtype=np.float32), exposure_ev=exposure_ev, tonemap="aces"
    )
    assert ends[0, 0].tolist() == [0, 0, 0] and ends[0, 1].tolist() == [255, 255, 255]


def test_aces_is_monotone_in_exposure_for_grey():
    evs = np.arange(-12.0, 12.0, 0.125)
    codes = np.array([encode_srgb(as_image([0.18]), exposure_ev=ev, tonemap="aces")[0, 0] for ev in evs])
    assert np.all(codes[:, 0] == codes[:, 1]) and np.all(codes[:, 1] == codes[:, 2])  # grey stays grey
    assert np.all(np.diff(codes[:, 1].astype(int)) >= 0)
    assert codes[0, 1] == 0 and codes[-1, 1] == 255  # the whole range is reached
    ramp = encode_srgb(as_image(np.geomspace(1e-5, 1e5, 2000)), tonemap="aces")[0, :, 1].astype(int)
    assert np.all(np.diff(ramp) >= 0)


@pytest.mark.parametrize("tonemap", ["clip", "reinhard", "aces"])
def test_huge_hdr_is_white_and_black_is_black(tonemap):
    image = as_image([[1e6, 1e6, 1e6], [1e30, 1e30, 1e30], [3e38, 3e38, 3e38], [0.0, 0.0, 0.0]])
    out = encode_srgb(image, tonemap=tonemap)
    # NaN would encode as 0 (srgb8_encode_scalar maps NaN to black): 255 shows it stayed a number.
    np.testing.assert_array_equal(out[0, :3], 255)
    np.testing.assert_array_equal(out[0, 3], 0)
    assert out.dtype == np.uint8


# --- Reinhard and clip -----------------------------------------------------------------------------


def test_reinhard_grey_maps_to_l_over_one_plus_l():
    grey = np.geomspace(1e-4, 1e4, 1500)
    got = encode_srgb(as_image(grey), tonemap="reinhard")[0].astype(np.int64)
    g32 = grey.astype(np.float32).astype(np.float64)
    expected = srgb8(g32 / (1.0 + g32))
    assert np.abs(got - expected[:, None]).max() <= CODE_TOLERANCE


def test_reinhard_scales_colour_by_its_luminance(hdr_colours):
    """Global operator on luminance, applied as one factor per pixel: hue kept."""
    rgb = hdr_colours.astype(np.float64)
    got = encode_srgb(as_image(hdr_colours), exposure_ev=0.5, tonemap="reinhard")[0].astype(np.int64)
    scaled = rgb * 2.0**0.5
    expected = srgb8(scaled / (1.0 + scaled @ LUMA)[:, None])
    assert np.abs(got - expected).max() <= CODE_TOLERANCE


def test_clip_saturates_above_one():
    out = encode_srgb(as_image([1.0, 1.0001, 2.0, 1e6]), tonemap="clip")
    np.testing.assert_array_equal(out, 255)
    # Exposure is applied before the clip: 0.5 · 2^1.1 > 1.
    np.testing.assert_array_equal(encode_srgb(as_image([0.5]), exposure_ev=1.1, tonemap="clip"), 255)
    below = np.linspace(0.0, 1.0, 200)
    got = encode_srgb(as_image(below), tonemap="clip")[0, :, 0].astype(np.int64)
    assert np.abs(got - srgb8(below.astype(np.float32).astype(np.float64))).max() <= CODE_TOLERANCE


# --- automatic exposure ------------------------------------------------------------------------------


@pytest.mark.parametrize("luminance", [0.5, 3.0])
def test_auto_exposure_of_constant_luminance(luminance):
    pano = constant_panorama(luminance)
    log_average = auto_exposure_ev(pano, beta=0.0)
    assert log_average == pytest.approx(math.log2(0.18 / luminance), abs=LOG_AVERAGE_EV_TOLERANCE)
    # … and the bias is the δ of the definition, not more.
    assert log_average == pytest.approx(math.log2(0.18 / (luminance + LOG_AVERAGE_DELTA)), abs=2 * FLOAT32_ROUNDOFF)
    percentile = auto_exposure_ev(pano, beta=0.0, method="percentile")
    assert percentile == pytest.approx(math.log2(1.0 / luminance), abs=PERCENTILE_EV_TOLERANCE)


def _grey_with_bright_patch(rows: int, cols: int, bright: float = 1e4) -> tuple[terrell.Panorama, float]:
    """A 128×256 grey (0.5) panorama with a bright rows×cols block on the equator; its pixel fraction."""
    image = np.full((128, 256, 3), 0.5, dtype=np.float32)
    image[64 - rows // 2 : 64 - rows // 2 + rows, 100 : 100 + cols] = bright
    return terrell.Panorama(image), rows * cols / image[..., 0].size


def test_percentile_ignores_a_few_bright_pixels():
    # 0.39 % of the view is 2·10⁴ times brighter than the rest: fewer than the 1 % the 99th
    # percentile lets clip, even with the filter's bleed around the block (≤ 0.2 %).
    pano, fraction = _grey_with_bright_patch(8, 16)
    assert fraction < 0.005
    view = dict(beta=0.0, projection="equirect", aspect=2.0)  # the whole panorama, 1:1 in the preview
    percentile = auto_exposure_ev(pano, method="percentile", **view)
    assert percentile == pytest.approx(math.log2(1.0 / 0.5), abs=PERCENTILE_EV_TOLERANCE)
    # The log-average is pulled down by them (ln 2·10⁴ ≈ 9.9, times 0.4 %: ~0.06 stops at least).
    log_average = auto_exposure_ev(pano, **view)
    assert log_average < math.log2(0.18 / 0.5) - BRIGHT_PULL_EV


def test_percentile_is_the_99th_percentile_of_the_preview():
    """With 2 % bright pixels (more than the 1 % that may clip) the 99th percentile is theirs: the
    result equals np.percentile of the same 256×128 preview rendered independently."""
    pano, fraction = _grey_with_bright_patch(16, 42)
    assert 0.019 < fraction < 0.022
    preview = terrell.render(pano, beta=0.0, projection="equirect", size=(256, 128), encoding="linear")
    reference = float(np.percentile(preview.astype(np.float64) @ LUMA, 99.0))
    got = auto_exposure_ev(pano, beta=0.0, projection="equirect", aspect=2.0, method="percentile")
    assert got == pytest.approx(math.log2(1.0 / reference), abs=SAME_EV_ATOL)
    assert reference > 100.0  # i.e. set by the bright block


@pytest.mark.parametrize("method", ["log-average", "percentile"])
@pytest.mark.parametrize("effects", ["geometry", "full"])
def test_black_panorama_gives_ev_zero(method, effects):
    assert auto_exposure_ev(constant_panorama(0.0), beta=0.9, effects=effects, method=method) == 0.0


def test_fisheye_outside_the_circle_is_ignored():
    # A 360° equidistant fisheye on a square preview: 1 − π/4 ≈ 21 % of it sees nothing (black). Were
    # those pixels counted, ln(δ) = −13.8 would move the log-average by ~4 stops.
    pano = constant_panorama(0.5)
    ev = auto_exposure_ev(pano, beta=0.0, projection="fisheye", fov_deg=360.0, aspect=1.0)
    assert ev == pytest.approx(math.log2(0.18 / 0.5), abs=LOG_AVERAGE_EV_TOLERANCE)
    image = terrell.render(pano, beta=0.0, projection="fisheye", fov_deg=360.0, size=(32, 32), encoding="linear")
    assert image[0, 0].max() == 0.0  # the corners really are black


@pytest.mark.parametrize(
    ("effects", "spectrum"),
    [
        ("searchlight", "primaries"),
        ("full", "dominant-wavelength"),
        ("full", "primaries"),
        ("full", "sigmoid"),
        ("doppler", "gaussian"),
    ],
)
def test_fisheye_outside_the_circle_is_black_in_every_colour_stage(effects, spectrum):
    # Samples outside the circle have no taps; the colour pass still shades them (at D = 1), so a D
    # left over from another row must never reach the searchlight's power or a table index.
    pano = constant_panorama(0.5)
    image = terrell.render(
        pano,
        beta=0.9,
        projection="fisheye",
        fov_deg=360.0,
        size=(32, 32),
        effects=effects,
        spectrum=spectrum,
        encoding="linear",
    )
    assert np.isfinite(image).all()
    assert image[0, 0].max() == 0.0 and image[-1, -1].max() == 0.0
    assert image.max() > 0.0  # (ahead, the primaries' lines have left the visible: black there)


@pytest.mark.parametrize("method", ["log-average", "percentile"])
@pytest.mark.parametrize("encoding", ["srgb", "linear"])
def test_auto_equals_the_measured_ev_passed_explicitly(colourful, method, encoding):
    view = dict(beta=0.6, heading_deg=(20.0, 5.0), look_deg=(10.0, -5.0, 3.0), fov_deg=100.0, effects="full")
    size = (48, 27)
    ev = auto_exposure_ev(colourful, aspect=size[0] / size[1], method=method, **view)
    explicit = terrell.render(colourful, size=size, exposure_ev=ev, tonemap="aces", encoding=encoding, **view)
    auto = terrell.render(
        colourful, size=size, exposure_ev="auto", auto_exposure=method, tonemap="aces", encoding=encoding, **view
    )
    np.testing.assert_array_equal(auto, explicit)
    assert ev != 0.0


# --- linear output -----------------------------------------------------------------------------------


@pytest.mark.parametrize("effects", ["geometry", "full"])
def test_linear_output_is_unclamped_and_exposed(colourful, effects):
    bright = terrell.Panorama(colourful.image * 4.0)
    view = dict(beta=0.4, size=(32, 18), effects=effects, encoding="linear")
    base = terrell.render(bright, exposure_ev=0.0, **view)
    plus3 = terrell.render(bright, exposure_ev=3.0, **view)
    assert plus3.dtype == np.float32
    assert plus3.max() > 8.0
    # × 2³ is exact in binary floating point, so the two agree bit for bit.
    np.testing.assert_array_equal(plus3, 8.0 * base)


# --- effects "full": never negative, NaN or infinite ------------------------------------------------

EXTREME_PANORAMAS = {
    "black": (0.0, 0.0, 0.0),
    "red": (1.0, 0.0, 0.0),
    "green": (0.0, 1.0, 0.0),
    "blue": (0.0, 0.0, 1.0),
    "purple": (1.0, 0.0, 1.0),
    "hdr-white": (1e4, 1e4, 1e4),
    "hdr-orange": (1e4, 2e3, 0.0),
}
#: (look yaw, heading yaw, projection): ahead, behind, and every direction at once.
DIRECTIONS = [(0.0, 0.0, "perspective"), (180.0, 0.0, "perspective"), (0.0, 0.0, "equirect")]


@pytest.mark.parametrize("beta", [0.5, 0.99, 0.999])
@pytest.mark.parametrize("spectrum", SPECTRA)
def test_full_effect_output_is_finite_and_non_negative(spectrum, beta):
    """One test per (spectrum, speed): the colour tables of a view are made for its range of D, so
    each is built once, in one worker (the sigmoid's take seconds at β = 0.999)."""
    panoramas = {name: constant_panorama(value) for name, value in EXTREME_PANORAMAS.items()}
    for look_yaw, heading_yaw, projection in DIRECTIONS:
        for name, pano in panoramas.items():
            image = terrell.render(
                pano,
                beta=beta,
                look_deg=(look_yaw, 0.0, 0.0),
                heading_deg=(heading_yaw, 0.0),
                projection=projection,
                size=(32, 16),
                effects="full",
                spectrum=spectrum,
                encoding="linear",
            )
            where = f"{name}, beta={beta}, look={look_yaw}, {projection}"
            assert image.shape == (16, 32, 3) and image.dtype == np.float32, where
            assert np.all(np.isfinite(image)), where
            assert image.min() >= 0.0, f"{where}: min {image.min()}"
            if name == "black":
                assert image.max() == 0.0, where


# --- invalid choices -----------------------------------------------------------------------------------


@pytest.mark.parametrize("parameter", ["tonemap", "auto_exposure", "effects", "spectrum"])
def test_render_rejects_unknown_choice(parameter):
    with pytest.raises(ValueError, match=parameter):
        terrell.render(constant_panorama(0.5), beta=0.5, size=(8, 8), **{parameter: "nope"})


def test_encode_and_auto_exposure_reject_unknown_choice():
    with pytest.raises(ValueError, match="tonemap"):
        encode_srgb(as_image([0.5]), tonemap="filmic")
    with pytest.raises(ValueError, match="method"):
        auto_exposure_ev(constant_panorama(0.5), beta=0.5, method="median")
    with pytest.raises(ValueError, match="spectrum"):
        auto_exposure_ev(constant_panorama(0.5), beta=0.5, effects="full", spectrum="rainbow")


def test_auto_exposure_leaves_out_what_no_camera_covered():
    # A rig saw only the half of the world around yaw +90°; the rest is the stitcher's black
    # background. Looking across the edge, the exposure is the covered pixels' log-average → 0.18
    # (the definition, applied here to the preview and its coverage), not dragged down by the black.
    height = 64
    longitude = (np.arange(2 * height) + 0.5) / (2 * height) * 360.0 - 180.0
    seen = (longitude > 0.0).astype(np.float32)[None, :].repeat(height, axis=0)
    rng = np.random.default_rng(3)
    image = (seen[:, :, None] * rng.uniform(0.05, 0.5, (height, 2 * height, 3))).astype(np.float32)
    plain = terrell.Panorama(image)
    covered = terrell.Panorama(image).with_coverage(seen)
    view = terrell.View(beta=0.3, look_deg=(20.0, 0.0, 0.0), fov_deg=100.0)
    ev = terrell.auto_exposure_ev(covered, view, aspect=16 / 9)
    # The same preview (256×144) and its coverage through the same view, by hand.
    preview = terrell.render_view(plain, view, size=(256, 144), encoding="linear").astype(np.float64)
    coverage = terrell.render_view(terrell.Panorama(np.repeat(seen[:, :, None], 3, axis=2)), view, size=(256, 144),
                                   encoding="linear")[:, :, 0]  # fmt: skip
    luminance = (preview @ np.array(REC709_LUMA))[coverage >= 0.5]
    assert 0.2 < (coverage >= 0.5).mean() < 0.8  # the view does straddle the edge
    expected = math.log2(AUTO_EXPOSURE_KEY / math.exp(np.mean(np.log(LOG_AVERAGE_DELTA + luminance))))
    assert ev == pytest.approx(expected, abs=COVERAGE_EV_ATOL)
    # Without the coverage the black half counts, and the view is exposed far brighter.
    assert terrell.auto_exposure_ev(plain, view, aspect=16 / 9) > ev + 3.0


@pytest.mark.parametrize("height", [1181, 1024, 300])
def test_a_coverage_of_any_height_is_held_2_to_1_as_block_averages(height):
    # A stitch's coverage may have an odd height (the Arches rig stitches to 1181 rows): it is held at
    # most COVERAGE_HEIGHT rows, 2:1, each value the mean of its whole block of the given map.
    rng = np.random.default_rng(height)
    seen = rng.uniform(0.0, 1.0, (height, 2 * height)).astype(np.float32)
    covered = terrell.Panorama(np.zeros((height, 2 * height, 3), dtype=np.float32)).with_coverage(seen)
    factor = -(-height // COVERAGE_HEIGHT)
    rows = height // factor
    held = covered.coverage.image[:, :, 0]
    assert held.shape == (rows, 2 * rows) and rows <= COVERAGE_HEIGHT
    expected = seen[: rows * factor, : 2 * rows * factor].reshape(rows, factor, 2 * rows, factor).mean(axis=(1, 3))
    np.testing.assert_allclose(held, expected, rtol=FLOAT32_ROUNDOFF)

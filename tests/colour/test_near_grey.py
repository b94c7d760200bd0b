"""Colour near grey (issue 27; docs/design.md §4): every spectral model maps near-grey colours to
near-grey colours at every Doppler factor its tables reach, and the dominant-wavelength and sigmoid
models see exact grey as grey.

The colours are 128 ± 3 codes per channel; each is shifted through the render loop's own compiled
stage and tables (``doppler_shift_rgb_fast``) and, as ``effects="doppler"`` does, scaled back to its
luminance at rest and brought into the gamut; the images are measured by colour-science (tests/near_grey.py).
With one D for every colour there is no gradient across the "image": its spread is scatter alone.
"""

from __future__ import annotations

import numpy as np
import pytest
from near_grey import (
    BLACK_LIGHTNESS,
    GREY_CHROMA_BOUND,
    SPREAD_RATIO_BOUND,
    chroma,
    codes_of_linear,
    near_grey_codes,
    spread,
)
from tolerances import ROUNDOFF

from terrell.colour.models import SPECTRA, doppler_shift_rgb, doppler_shift_rgb_fast, gamut_map
from terrell.colour.shift_tables import DOPPLER_TABLE_RANGE
from terrell.colour.transfer import srgb_decode
from terrell.constants import REC709_LUMA

#: Doppler factors over the tables' whole range, log-spaced, with the ones near 1 where the old
#: models scattered most (D = 0.5–0.8 ahead, 1.1–1.7 behind and across) sampled more densely.
DOPPLER_FACTORS = np.unique(
    np.concatenate([np.geomspace(*DOPPLER_TABLE_RANGE, 41), np.geomspace(0.4, 2.5, 25), [14.1, 1.0 / 14.1]])
)

CODES = near_grey_codes((4096,))
LUMA = np.array(REC709_LUMA)


def _seen(rgb: np.ndarray, doppler: float, spectrum: str, *, fast: bool = True) -> np.ndarray:
    """Codes of linear colours seen with Doppler factor D in Doppler colour (effects="doppler")."""
    d = np.full(rgb.shape[0], doppler)
    shift = doppler_shift_rgb_fast if fast else doppler_shift_rgb
    out = shift(rgb, d, spectrum=spectrum, searchlight=False)
    # The colour change alone: each colour at its rest luminance, then into the gamut.
    seen = out @ LUMA
    scale = np.divide(rgb @ LUMA, seen, out=np.zeros_like(seen), where=seen > 0.0)
    return codes_of_linear(gamut_map(out * scale[:, np.newaxis]))


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_near_grey_colours_stay_near_each_other_at_every_doppler_factor(spectrum):
    rgb = srgb_decode(CODES / 255.0)
    rest_ab, rest_de, _ = spread(_seen(rgb, 1.0, spectrum))
    assert rest_ab > 1.0 and rest_de > 1.0  # the noise is visible at rest: the ratio means something
    de_ratios, ab_ratios = [], []
    for doppler in DOPPLER_FACTORS:
        codes = _seen(rgb, float(doppler), spectrum)
        ab, de2000, lightness = spread(codes)
        if lightness < BLACK_LIGHTNESS:
            continue  # the model's light has left the window: nothing to scatter
        de_ratios.append((de2000 / rest_de, float(doppler)))
        # The a*b* spread of a view whose colour the 8-bit output clips (a channel of the median at 255,
        # another at 0: a saturated colour at the rest luminance outside the display's gamut) measures
        # the clip, which moves hue at the gamut's corners, not the model: docs/guide/colour.md, "Colour near grey".
        median = np.median(codes, axis=0)
        if not (median.max() >= 255 and median.min() <= 0):
            ab_ratios.append((ab / rest_ab, float(doppler)))
    assert len(de_ratios) > 10 and len(ab_ratios) > 10
    ratio, doppler = max(de_ratios)
    assert ratio <= SPREAD_RATIO_BOUND, f"{spectrum}: ΔE2000 {ratio:.2f}× the rest spread at D = {doppler:.4g}"
    ratio, doppler = max(ab_ratios)
    assert ratio <= SPREAD_RATIO_BOUND, f"{spectrum}: a*b* {ratio:.2f}× the rest spread at D = {doppler:.4g}"


@pytest.mark.parametrize("spectrum", ["dominant-wavelength", "sigmoid"])
@pytest.mark.parametrize("fast", [True, False], ids=["tables", "exact"])
def test_exact_grey_is_seen_grey_at_every_doppler_factor(spectrum, fast):
    # A flat spectrum keeps its shape under the shift: grey of every level stays grey (chroma of the
    # rounded codes, which 8-bit rounding alone keeps below 0.5 for an exact grey).
    levels = np.array([0.01, 0.2158605, 0.5, 1.0])  # 0.2158605: code 128
    rgb = np.repeat(levels[:, np.newaxis], 3, axis=1)
    for doppler in DOPPLER_FACTORS:
        codes = _seen(rgb, float(doppler), spectrum, fast=fast)
        assert chroma(codes) <= GREY_CHROMA_BOUND, (spectrum, doppler, codes)


def test_grey_blend_is_continuous_and_exact_at_rest():
    # The dominant-wavelength model's near-grey blocks: the identity at D = 1 holds for colours on
    # either side of the blend (purity below, inside and above NEAR_GREY_PURITY), and the shifted
    # colour moves continuously as a colour crosses it (no jump between neighbouring colours).
    from terrell.colour.dominant_wavelength import decompose

    grey = np.full(3, 0.3)
    directions = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [-0.3, 0.6, -0.3]])
    steps = np.linspace(0.0, 1.2, 4801)[:, np.newaxis]
    for direction in directions:
        rgb = np.clip(grey + steps * direction, 0.0, None)
        purity = decompose(rgb).purity
        assert purity[0] == 0.0 and purity[-1] > 0.3  # the walk crosses the whole blend
        np.testing.assert_allclose(doppler_shift_rgb(rgb, 1.0, searchlight=False), rgb, rtol=0, atol=ROUNDOFF)
        for doppler in (0.7, 1.15, 1.7):
            seen = doppler_shift_rgb(rgb, doppler, searchlight=False)
            # Continuous: where neighbours are seen furthest apart, sixteen times finer steps bring
            # them sixteen times closer (a jump would stay as large however fine the steps).
            worst = int(np.argmax(np.abs(np.diff(seen, axis=0)).max(axis=1)))
            coarse = np.abs(seen[worst + 1] - seen[worst]).max()
            fine = np.linspace(rgb[worst], rgb[worst + 1], 17)
            finer = np.abs(np.diff(doppler_shift_rgb(fine, doppler, searchlight=False), axis=0)).max()
            assert finer <= coarse / 8.0, (direction, doppler, coarse, finer)

"""Near-grey colour stability (issue 27, "colour that jumps near grey"): the panoramas and the measures
the colour and render tests share, every colour measure by colour-science (an independent reference:
sRGB decoding, XYZ → CIELAB and ΔE2000 are its, not terrell's).

- **spread**: the 99th percentile of each pixel's CIELAB a*b* distance from the image's median a*b*
  (the issue's definition); also as ΔE2000 from the median colour;
- **scatter**: the same percentile of each pixel's a*b* distance from the same pixel of the same view
  of an exactly grey panorama: where D changes across a view (across the motion) a model whose grey
  is tinted by an amount that depends on D shows that tint's gradient in the spread, not scatter of
  nearby colours (benchmarks/bench_grey.py says more).
"""

from __future__ import annotations

import warnings

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

#: The issue's bound: a near-grey image's spread seen at any speed, over its spread at rest.
SPREAD_RATIO_BOUND = 3.0
#: The issue's bound on the chroma (CIELAB C*ab) of an exactly grey texel seen at any speed.
GREY_CHROMA_BOUND = 0.5
#: An image whose median L* is below this is black (a model's light shifted out of the window): its
#: spread says nothing about scatter.
BLACK_LIGHTNESS = 1.0
#: The noise of the near-grey panoramas: every channel 128 ± 3 codes (chroma ≤ ~12 at rest).
NOISE_CODES = 3

_D65 = colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"]


def near_grey_codes(shape: tuple[int, ...], noise: int = NOISE_CODES, seed: int = 27) -> np.ndarray:
    """uint8 sRGB codes of the given leading shape (…, 3): every channel 128 ± ``noise``, seeded."""
    rng = np.random.default_rng(seed)
    return rng.integers(128 - noise, 128 + noise + 1, (*shape, 3)).astype(np.uint8)


def lab_of_codes(codes: np.ndarray) -> np.ndarray:
    """CIELAB (D65) of 8-bit sRGB codes (…, 3), by colour-science, flattened to (N, 3)."""
    encoded = np.asarray(codes, dtype=np.float64).reshape(-1, 3) / 255.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        xyz = colour.RGB_to_XYZ(encoded, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_decoding=True)
        return colour.XYZ_to_Lab(xyz, _D65)


def codes_of_linear(linear: np.ndarray) -> np.ndarray:
    """8-bit sRGB codes of linear sRGB (clipped to [0, 1]), by colour-science's sRGB encoding."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        encoded = colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB")
    return np.round(encoded * 255.0).astype(np.uint8)


def spread(codes: np.ndarray) -> tuple[float, float, float]:
    """(a*b* spread, ΔE2000 spread, median L*) of an image's codes (…, 3): 99th percentiles of each
    pixel's distance from the image's median colour."""
    lab = lab_of_codes(codes)
    median = np.median(lab, axis=0)
    ab = float(np.percentile(np.hypot(*(lab[:, 1:] - median[1:]).T), 99))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        de2000 = float(np.percentile(colour.delta_E(lab, median, method="CIE 2000"), 99))
    return ab, de2000, float(median[0])


def scatter(codes: np.ndarray, grey_codes: np.ndarray) -> float:
    """p99 of each pixel's a*b* distance from the same pixel of ``grey_codes`` (the same view of a grey
    panorama)."""
    ab = lab_of_codes(codes)[:, 1:]
    reference = lab_of_codes(grey_codes)[:, 1:]
    return float(np.percentile(np.hypot(*(ab - reference).T), 99))


def chroma(codes: np.ndarray) -> float:
    """The largest CIELAB chroma C*ab of an image's codes."""
    lab = lab_of_codes(codes)
    return float(np.max(np.hypot(lab[:, 1], lab[:, 2])))

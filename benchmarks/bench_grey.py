"""Benchmark: how much each spectral model scatters colours near grey (issue 27, "colour that jumps near
grey"), as a table per model and speed.

Run by hand (``python benchmarks/bench_grey.py``), not in the tests. The panorama is near-grey noise:
every texel 128 ± 3 codes in each channel (8-bit sRGB, seeded), so its colours lie within a few CIELAB
units of grey. It is seen in Doppler colour (``effects="doppler"``: the colour change at the rest
luminance, so that the searchlight's brightness does not enter) through narrow views (10°, 128×128)
ahead, across (90° from the motion in the observer's frame) and behind, where D is nearly one value
across the view: a model may tint the whole view, and what is measured is how far the pixels scatter
about the view's own median colour.

- **spread**: the 99th percentile of each pixel's CIELAB a*b* distance from the view's median a*b*
  (colour-science: sRGB → XYZ → L*a*b*, D65), and its ratio to the same view at rest (β = 0);
- **scatter**: the same percentile of each pixel's a*b* distance from the same pixel of the same view
  of an exactly grey panorama (128 codes), and its ratio at rest. Ahead and behind, D is stationary and
  nearly one value across the view, and the two measures agree; across the motion D changes by ±4 % over
  10° (at β = 0.5), so a model whose grey is tinted by an amount that depends on D (the linear models:
  their grey is three bands, not a flat spectrum) shows that tint's gradient in the spread about the
  median, not scatter of nearby colours. The scatter separates the two;
- **chroma**: the 99th percentile of √(a*² + b*²), and the median's (how strongly grey is tinted).

The issue's goal: spread ≤ 3× its value at rest at every speed the tables reach, for every model.
"""

from __future__ import annotations

import argparse

import numpy as np

SPECTRA = ["dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"]
BETAS = [0.0, 0.3, 0.5, 0.9, 0.99]
#: (name, look yaw in degrees) with the heading fixed at yaw 0: the observer-frame angle from the motion.
DIRECTIONS = [("ahead", 0.0), ("across", 90.0), ("behind", 180.0)]
#: A view whose median L* is below this is black: its spread is no measure of scatter.
BLACK_LIGHTNESS = 1.0


def near_grey_panorama(height: int = 256, noise: int = 3, seed: int = 27):
    """Every texel 128 ± ``noise`` codes per channel (seeded); ``noise`` 0 is exactly grey."""
    import terrell

    rng = np.random.default_rng(seed)
    codes = rng.integers(128 - noise, 128 + noise + 1, (height, 2 * height, 3)).astype(np.uint8)
    return terrell.Panorama(codes)


def lab_of(image: np.ndarray) -> np.ndarray:
    import colour

    rgb = image.reshape(-1, 3) / 255.0
    xyz = colour.RGB_to_XYZ(rgb, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_decoding=True)
    return colour.XYZ_to_Lab(xyz, colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"])


def spread_and_chroma(image: np.ndarray) -> tuple[float, float, float, float]:
    """(spread, p99 chroma, the median's chroma, the median L*) of a view."""
    lab = lab_of(image)
    ab = lab[:, 1:]
    median = np.median(ab, axis=0)
    spread = float(np.percentile(np.hypot(*(ab - median).T), 99))
    chroma = np.hypot(ab[:, 0], ab[:, 1])
    return spread, float(np.percentile(chroma, 99)), float(np.hypot(*median)), float(np.median(lab[:, 0]))


def scatter(image: np.ndarray, grey: np.ndarray) -> float:
    """p99 of each pixel's a*b* distance from the same pixel of the grey panorama's view."""
    ab = lab_of(image)[:, 1:]
    reference = lab_of(grey)[:, 1:]
    return float(np.percentile(np.hypot(*(ab - reference).T), 99))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", type=int, default=128, help="view side in pixels (default 128)")
    parser.add_argument("--fov", type=float, default=10.0, help="view's field of view in degrees (default 10)")
    parser.add_argument("--spectra", default=",".join(SPECTRA), help="models, comma-separated (default all)")
    args = parser.parse_args(argv)

    import warnings

    import terrell

    warnings.filterwarnings("ignore", module="colour")
    panorama = near_grey_panorama()
    grey_panorama = near_grey_panorama(noise=0)
    rows = []
    for spectrum in args.spectra.split(","):
        for name, yaw in DIRECTIONS:
            rest = rest_scatter = None
            for beta in BETAS:
                view = dict(
                    beta=beta, heading_deg=(0.0, 0.0), look_deg=(yaw, 0.0, 0.0), fov_deg=args.fov,
                    size=(args.size, args.size), effects="doppler", spectrum=spectrum,
                )  # fmt: skip
                image = terrell.render(panorama, **view)
                spread, chroma99, tint, lightness = spread_and_chroma(image)
                near = scatter(image, terrell.render(grey_panorama, **view))
                rest = spread if rest is None else rest
                rest_scatter = near if rest_scatter is None else rest_scatter
                rows.append(
                    (spectrum, name, beta, spread, spread / rest, near, near / rest_scatter, chroma99, tint, lightness)
                )
    print(
        "Colour near grey: 128 ± 3 codes, effects=doppler, 10° views (spread: p99 of a*b* distance from the"
        " view's median; scatter: from the grey panorama's same pixel)\n"
    )
    print("| model | view | β | median L* | spread | × rest | scatter | × rest | p99 chroma | median's chroma (tint) |")
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for spectrum, name, beta, spread, ratio, near, near_ratio, chroma99, tint, lightness in rows:
        # A view the shift leaves black (its light comes from outside the model's band) says nothing.
        black = lightness < BLACK_LIGHTNESS
        shown, near_shown = ("black", "black") if black else (f"{ratio:.1f}", f"{near_ratio:.1f}")
        print(
            f"| {spectrum} | {name} | {beta:g} | {lightness:.0f} | {spread:.2f} | {shown} | {near:.2f} | {near_shown}"
            f" | {chroma99:.1f} | {tint:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Fit terrell's sigmoid-polynomial spectral table for linear sRGB (Jakob & Hanika 2019; docs/design.md §4).

The model is S(λ) = ½ + x/(2√(1+x²)) with x = c0·λ² + c1·λ + c2 and λ in nm (not normalised, so a
Doppler shift λ → λ/D is exactly (c0, c1, c2) → (c0/D², c1/D, c2)). A linear sRGB colour rgb ≥ 0 with
maximum component m > 0 is the emission spectrum L(λ) = 2m·S(λ; c), PBRT-v4's
``RGBUnboundedSpectrum``; the coefficients c depend only on the chromaticity, through the target
rgb/(2m), whose largest component is ½. Following Jakob & Hanika, the chromaticity is the index i of
the largest channel and a = rgb[(i+1) % 3]/m, b = rgb[(i+2) % 3]/m in [0, 1]; the table holds c at
the nodes (i, a_k, b_l) of a uniform R×R grid on [0, 1]² (0 and 1 included), and
:mod:`terrell.colour.sigmoid` interpolates them bilinearly.

Convention (:mod:`terrell.colour.equal_energy`): a spectrum S per nm stands for the linear sRGB colour
``XYZ_E_TO_LINEAR_SRGB @ (∫ S cmf dλ / SPECTRUM_NORMALISATION)``, the integral being the
integral of S times the CIE 1931 2° table's piecewise-linear interpolant over 360–830 nm, taken by
the 3-point Gauss–Legendre rule on each of the table's 1 nm intervals (the 1 nm trapezoid would be
off by up to 9e-5 relative for these smooth but curved spectra; see ``_grid``). Each node is
fitted by Levenberg–Marquardt (Gauss–Newton with Marquardt's diagonal damping) on the residual in
CIELAB, with the white of the flat spectrum (E, as the table integrates it) as the Lab reference
white, as Jakob & Hanika fit in Lab.
The grey node a = b = 1 (target ½, ½, ½) is c = (0, 0, 0) exactly (S ≡ ½); the fit walks outward
from it, each node starting from an already fitted neighbour, and falls back to a continuation in
smaller steps of the target if a start does not converge.

Guard: after the fit every node's coefficients, as written to the file (read back from their text),
are integrated again and compared with the node's target by ΔE2000 (colour-science's
``colour.delta_E(..., method="CIE 2000")`` on ``colour.XYZ_to_Lab`` with the same white); if any node
exceeds :data:`DELTA_E_THRESHOLD` the tool prints the worst nodes and exits with status 1 without
writing. colour-science is used for that check only.

Usage::

    python tools/fit_sigmoid_table.py                    # fit and (re)write the table, atomically
    python tools/fit_sigmoid_table.py --check            # refit in memory; exit 1 if the file differs
    python tools/fit_sigmoid_table.py --resolution 64 --path /tmp/t.csv

The output is deterministic apart from the date line (which honours ``SOURCE_DATE_EPOCH``).

References
----------
- W. Jakob, J. Hanika, "A Low-Dimensional Function Space for Efficient Spectral Upsampling",
  Computer Graphics Forum 38(2) (Eurographics 2019), 147–155.
- M. Pharr, W. Jakob, G. Humphreys, *Physically Based Rendering*, 4th ed. (2023), §4.6.6
  (``RGBToSpectrumTable``, ``RGBUnboundedSpectrum``).
- docs/design.md §4, "Colour".
"""

from __future__ import annotations

import argparse
import datetime
import os
import shlex
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

_REPO = Path(__file__).resolve().parents[1]
if str(_REPO / "src") not in sys.path:  # run from a checkout without installing terrell
    sys.path.insert(0, str(_REPO / "src"))

from terrell.colour.cmf import cmf, cmf_table  # noqa: E402
from terrell.colour.equal_energy import (  # noqa: E402
    EQUAL_ENERGY_WHITE_XYZ,
    LINEAR_SRGB_TO_XYZ_E,
    SPECTRUM_NORMALISATION,
)
from terrell.colour.sigmoid import SIGMOID_DOMAIN_NM  # noqa: E402

__all__ = [
    "DEFAULT_RESOLUTION",
    "DELTA_E_THRESHOLD",
    "CHECK_RTOL",
    "HEADER_ROW",
    "default_path",
    "node_targets",
    "fit_table",
    "delta_e_2000",
    "node_rgb_integrals",
    "interpolation_delta_e_2000",
    "render",
    "read_table",
    "main",
]

#: Nodes per axis of the (a, b) grid. 32 keeps the bilinear interpolation between nodes within
#: ΔE2000 ≈ 0.1 in the worst cell (measured; see the provenance header) at 96 KiB of text.
DEFAULT_RESOLUTION = 32
#: Largest ΔE2000 allowed between a node's spectrum and its target; the fit reaches ~1e-10, so
#: anything near this means a failed fit, not a hard colour.
DELTA_E_THRESHOLD = 1e-3
#: --check: largest |difference| between committed and refitted coefficients, relative to the
#: largest |coefficient| of the node's own row scaled per power of λ (see _row_scale). The fit is
#: deterministic, so on one machine the numbers are equal; across BLAS/CPU builds the iterations can
#: round differently, which moves a converged root by far less than this.
CHECK_RTOL = 1e-6
#: The CSV header row after the ``#`` provenance lines.
HEADER_ROW = "channel,k,l,c0,c1,c2"

#: Fitting is done in a centred, scaled wavelength t = (λ − _MID_NM)/_HALF_NM ∈ [−1, 1] (well
#: conditioned); the result is converted to nm coefficients exactly enough (see _to_nm).
_MID_NM = 595.0
_HALF_NM = 235.0
#: LM stops when the Lab residual's norm is below this (Lab units; ΔE2000 ≈ ΔE76 for tiny errors).
_RESIDUAL_TOL = 1e-11
_MAX_ITERATIONS = 200
#: 3-point Gauss–Legendre nodes and weights on [−1, 1] (exact for polynomials of degree ≤ 5).
_GAUSS_NODES = np.array([-np.sqrt(0.6), 0.0, np.sqrt(0.6)])
_GAUSS_WEIGHTS = np.array([5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0])
#: Continuation: a node whose start fails is approached in 2, 4, … up to this many target steps.
_MAX_CONTINUATION = 256


def default_path(resolution: int) -> Path:
    """The committed table for ``resolution`` nodes per axis, inside the package data."""
    return _REPO / "src" / "terrell" / "colour" / "data" / f"sigmoid_srgb_{resolution}.csv"


# --- the forward model ------------------------------------------------------------------------------


def _grid():
    """Quadrature points λ (nm), kernel = weights × cmf(λ) / SPECTRUM_NORMALISATION (P, 3), t = scaled λ.

    The 3-point Gauss–Legendre rule on every 1 nm interval of the CMF table: the CMFs are linear
    there (the table's interpolant), so the rule integrates S·cmf as accurately as S is smooth over
    1 nm (≤ 1e-8 relative for every node here, measured), where the plain trapezoid on the 1 nm nodes
    is off by up to 9e-5. :func:`terrell.colour.sigmoid.sigmoid_rgb_exact` uses the same rule, so
    the round trip at D = 1 reproduces the fitted integrals.
    """
    wavelengths, _ = cmf_table()
    lower = wavelengths[:-1, np.newaxis]
    step = np.diff(wavelengths)[:, np.newaxis]
    points = (lower + 0.5 * step * (1.0 + _GAUSS_NODES)).ravel()
    weights = (0.5 * step * _GAUSS_WEIGHTS).ravel()
    kernel = weights[:, np.newaxis] * cmf(points) / SPECTRUM_NORMALISATION
    # The model's polynomial is evaluated at λ clamped to its domain: constant beyond (see the module).
    t = (np.clip(points, *SIGMOID_DOMAIN_NM) - _MID_NM) / _HALF_NM
    return np.clip(points, *SIGMOID_DOMAIN_NM), kernel, t


def _sigmoid_and_slope(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """S(x) = ½ + x/(2√(1+x²)) and dS/dx = ½(1+x²)^(-3/2), without overflow or cancellation.

    For x < 0 the form S = 1/(2r(r − x)), r = √(1+x²), avoids ½ − (≈½) (same as the runtime).
    """
    root = np.hypot(1.0, x)
    with np.errstate(over="ignore"):
        negative = 0.5 / root / (root - np.minimum(x, 0.0))
        slope = 0.5 / root / root / root
    value = np.where(x >= 0.0, 0.5 + 0.5 * (np.maximum(x, 0.0) / root), negative)
    return value, slope


def _lab(xyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CIELAB (CIE 015) of XYZ with white W_E, and its 3×3 Jacobian d Lab / d XYZ."""
    ratio = xyz / EQUAL_ENERGY_WHITE_XYZ
    epsilon = 216.0 / 24389.0
    kappa = 24389.0 / 27.0
    cube = np.cbrt(np.maximum(ratio, epsilon))
    linear = (kappa * ratio + 16.0) / 116.0
    above = ratio > epsilon
    f = np.where(above, cube, linear)
    df = np.where(above, 1.0 / (3.0 * cube * cube), kappa / 116.0) / EQUAL_ENERGY_WHITE_XYZ
    lab = np.array([116.0 * f[1] - 16.0, 500.0 * (f[0] - f[1]), 200.0 * (f[1] - f[2])])
    jacobian = np.array(
        [[0.0, 116.0 * df[1], 0.0], [500.0 * df[0], -500.0 * df[1], 0.0], [0.0, 200.0 * df[1], -200.0 * df[2]]]
    )
    return lab, jacobian


def _residual(d: np.ndarray, target_lab: np.ndarray, model) -> tuple[np.ndarray, np.ndarray]:
    """Lab residual of the scaled coefficients d and its Jacobian (3×3)."""
    _, kernel, t = model
    x = (d[0] * t + d[1]) * t + d[2]
    value, slope = _sigmoid_and_slope(x)
    xyz = value @ kernel
    basis = np.stack([t * t, t, np.ones_like(t)], axis=1)  # dx/dd
    dxyz = (kernel * slope[:, np.newaxis]).T @ basis  # (3 xyz, 3 d)
    lab, dlab = _lab(xyz)
    return lab - target_lab, dlab @ dxyz


def _levenberg_marquardt(d0: np.ndarray, target_lab: np.ndarray, model) -> tuple[np.ndarray, float, bool]:
    """Minimise |Lab(d) − target|² from d0; returns (d, residual norm, converged)."""
    d = d0.copy()
    residual, jacobian = _residual(d, target_lab, model)
    cost = float(residual @ residual)
    damping = 1e-3
    for _ in range(_MAX_ITERATIONS):
        if np.sqrt(cost) < _RESIDUAL_TOL:
            return d, np.sqrt(cost), True
        normal = jacobian.T @ jacobian
        gradient = jacobian.T @ residual
        improved = False
        for _ in range(40):
            damped = normal + damping * np.diag(np.maximum(np.diag(normal), 1e-12))
            try:
                step = np.linalg.solve(damped, -gradient)
            except np.linalg.LinAlgError:
                damping *= 10.0
                continue
            trial = d + step
            trial_residual, trial_jacobian = _residual(trial, target_lab, model)
            trial_cost = float(trial_residual @ trial_residual)
            if np.isfinite(trial_cost) and trial_cost < cost:
                d, residual, jacobian, cost = trial, trial_residual, trial_jacobian, trial_cost
                damping = max(damping / 10.0, 1e-12)
                improved = True
                break
            damping *= 10.0
        if not improved:
            break
    return d, np.sqrt(cost), bool(np.sqrt(cost) < _RESIDUAL_TOL)


def _target_rgb(channel: int, a: float, b: float) -> np.ndarray:
    """rgb/(2m) of node (channel, a, b): ½ in the channel, ½a and ½b in the next two."""
    rgb = np.zeros(3)
    rgb[channel] = 0.5
    rgb[(channel + 1) % 3] = 0.5 * a
    rgb[(channel + 2) % 3] = 0.5 * b
    return rgb


def node_targets(resolution: int) -> np.ndarray:
    """Target linear sRGB rgb/(2m) of every node, shape (3, R, R, 3)."""
    axis = _axis(resolution)
    out = np.empty((3, resolution, resolution, 3))
    for channel in range(3):
        for k, a in enumerate(axis):
            for j, b in enumerate(axis):
                out[channel, k, j] = _target_rgb(channel, a, b)
    return out


def _axis(resolution: int) -> np.ndarray:
    """The node positions k/(R−1), k = 0…R−1, exactly 0 and 1 at the ends."""
    return np.arange(resolution, dtype=np.float64) / (resolution - 1)


def _fit_node(start: np.ndarray, start_rgb: np.ndarray, rgb: np.ndarray, model) -> np.ndarray:
    """Coefficients d for target rgb, from d = start fitted to start_rgb (continuation on failure)."""
    steps = 1
    while steps <= _MAX_CONTINUATION:
        d = start.copy()
        ok = True
        for s in range(1, steps + 1):
            partial = start_rgb + (rgb - start_rgb) * (s / steps)
            target_lab, _ = _lab(LINEAR_SRGB_TO_XYZ_E @ partial)
            d, _, converged = _levenberg_marquardt(d, target_lab, model)
            if not converged:
                ok = False
                break
        if ok:
            return d
        steps *= 2
    raise RuntimeError(f"the fit of target rgb {rgb.tolist()} did not converge")


def _to_nm(d: np.ndarray) -> np.ndarray:
    """Coefficients in t = (λ − mid)/half → coefficients in λ (nm): x = c0 λ² + c1 λ + c2."""
    mid, half = _MID_NM, _HALF_NM
    c0 = d[0] / (half * half)
    c1 = d[1] / half - 2.0 * d[0] * mid / (half * half)
    c2 = d[0] * (mid / half) ** 2 - d[1] * (mid / half) + d[2]
    return np.array([c0, c1, c2])


def fit_table(resolution: int) -> np.ndarray:
    """Fit all nodes; coefficients in nm, shape (3, R, R, 3) (channel, a index, b index, c0..c2).

    Each sub-table is walked from its grey node (a = b = 1, c = 0) along b = 1 to a = 0, then from
    each (a, b = 1) along b down to 0, every node starting from its fitted neighbour.
    """
    if resolution < 2:
        raise ValueError(f"resolution must be at least 2, got {resolution}")
    model = _grid()
    axis = _axis(resolution)
    scaled = np.zeros((3, resolution, resolution, 3))
    last = resolution - 1
    for channel in range(3):
        # grey: S ≡ ½ is exactly the target (½, ½, ½): d = 0 (checked by the ΔE guard).
        for k in range(last - 1, -1, -1):
            scaled[channel, k, last] = _fit_node(
                scaled[channel, k + 1, last],
                _target_rgb(channel, axis[k + 1], 1.0),
                _target_rgb(channel, axis[k], 1.0),
                model,
            )
        for k in range(last, -1, -1):
            for j in range(last - 1, -1, -1):
                scaled[channel, k, j] = _fit_node(
                    scaled[channel, k, j + 1],
                    _target_rgb(channel, axis[k], axis[j + 1]),
                    _target_rgb(channel, axis[k], axis[j]),
                    model,
                )
    coefficients = np.apply_along_axis(_to_nm, -1, scaled)
    return coefficients


# --- the guard --------------------------------------------------------------------------------------


def node_rgb_integrals(coefficients: np.ndarray) -> np.ndarray:
    """XYZ_E (..., 3) of S(λ; c) for nm coefficients c (..., 3), by the rule of :func:`_grid`."""
    wavelengths, kernel, _ = _grid()
    c = np.asarray(coefficients, dtype=np.float64)[..., np.newaxis, :]
    x = (c[..., 0] * wavelengths + c[..., 1]) * wavelengths + c[..., 2]
    value, _ = _sigmoid_and_slope(x)
    return value @ kernel


def delta_e_2000(coefficients: np.ndarray, resolution: int) -> np.ndarray:
    """ΔE2000 (3, R, R) of every node's spectrum against its target (colour-science, white W_E)."""
    colour = _import_colour()
    white_xy = EQUAL_ENERGY_WHITE_XYZ[:2] / EQUAL_ENERGY_WHITE_XYZ.sum()
    got = colour.XYZ_to_Lab(node_rgb_integrals(coefficients), white_xy)
    wanted = colour.XYZ_to_Lab(node_targets(resolution) @ LINEAR_SRGB_TO_XYZ_E.T, white_xy)
    return np.asarray(colour.delta_E(got, wanted, method="CIE 2000"), dtype=np.float64)


def interpolation_delta_e_2000(coefficients: np.ndarray) -> np.ndarray:
    """ΔE2000 (3, 2R−1, 2R−1) of bilinearly interpolated c at nodes and cell/edge midpoints."""
    colour = _import_colour()
    resolution = coefficients.shape[1]
    fine = np.arange(2 * resolution - 1) / 2.0  # position in node units
    index = np.minimum(np.floor(fine).astype(int), resolution - 2)
    fraction = (fine - index)[:, np.newaxis, np.newaxis]
    c = coefficients
    # interpolate along a, then along b
    along_a = (1.0 - fraction) * c[:, index] + fraction * c[:, index + 1]
    fb = fraction[np.newaxis, np.newaxis, :, :, 0]
    both = (1.0 - fb) * along_a[:, :, index] + fb * along_a[:, :, index + 1]
    u = fine / (resolution - 1)
    targets = np.zeros(both.shape)
    for channel in range(3):
        targets[channel, ..., channel] = 0.5
        targets[channel, ..., (channel + 1) % 3] = 0.5 * u[:, np.newaxis]
        targets[channel, ..., (channel + 2) % 3] = 0.5 * u[np.newaxis, :]
    white_xy = EQUAL_ENERGY_WHITE_XYZ[:2] / EQUAL_ENERGY_WHITE_XYZ.sum()
    got = colour.XYZ_to_Lab(node_rgb_integrals(both), white_xy)
    wanted = colour.XYZ_to_Lab(targets @ LINEAR_SRGB_TO_XYZ_E.T, white_xy)
    return np.asarray(colour.delta_E(got, wanted, method="CIE 2000"), dtype=np.float64)


# --- the file ---------------------------------------------------------------------------------------


def _rows(coefficients: np.ndarray) -> list[str]:
    resolution = coefficients.shape[1]
    rows = []
    for channel in range(3):
        for k in range(resolution):
            for j in range(resolution):
                c = coefficients[channel, k, j].tolist()
                rows.append(f"{channel},{k},{j},{c[0]!r},{c[1]!r},{c[2]!r}")
    return rows


def render(coefficients: np.ndarray, worst_delta_e: float, between: float, command: str, date: str) -> str:
    """The CSV text: ``#`` provenance lines, the header row, one row per node."""
    resolution = coefficients.shape[1]
    header = [
        "# Sigmoid-polynomial spectral upsampling table for linear sRGB (Jakob & Hanika 2019).",
        "# model: S(lambda) = 1/2 + x/(2 sqrt(1 + x^2)), x = c0*lambda^2 + c1*lambda + c2, lambda in nm"
        " (not normalised: a Doppler shift lambda -> lambda/D is (c0, c1, c2) -> (c0/D^2, c1/D, c2)).",
        "# use: rgb >= 0 with m = max(rgb) > 0 is the emission spectrum L = 2m * S(lambda; c), c fitted to"
        " rgb/(2m) (max component 1/2), as PBRT-v4's RGBUnboundedSpectrum; black is L = 0.",
        "# parameterisation: channel i = index of the max component; a = rgb[(i+1)%3]/m, b = rgb[(i+2)%3]/m;"
        f" nodes a = k/{resolution - 1}, b = l/{resolution - 1}, k, l = 0..{resolution - 1} (R = {resolution});"
        " interpolate c bilinearly in (a, b).",
        f"# domain: x is evaluated at lambda clamped to [{SIGMOID_DOMAIN_NM[0]:g}, {SIGMOID_DOMAIN_NM[1]:g}] nm: the"
        " spectrum is constant beyond (it says nothing there that a Doppler shift could bring into view).",
        "# rows: channel i, node indices k, l, then c0 (nm^-2), c1 (nm^-1), c2 (1) by repr (exact float64).",
        "# CMFs: CIE 1931 2 degree observer, 360..830 nm at 1 nm, terrell/colour/data/cie1931_2deg_1nm.csv;"
        " integral: 3-point Gauss-Legendre on each 1 nm interval (CMFs linear there).",
        "# white: S = 1 is rgb (1,1,1) = XYZ_E_TO_LINEAR_SRGB @ (int S cmf / int y_bar); sRGB adapted (Bradford)"
        " D65 -> the flat spectrum's white W_E (terrell.colour.equal_energy). Lab/DeltaE white: W_E.",
        "# fit: Levenberg-Marquardt on the CIELAB residual, warm starts walking out from grey (c = 0 at a = b = 1).",
        f"# worst DeltaE2000 over all {3 * resolution * resolution} nodes (colour-science, CIE 2000):"
        f" {worst_delta_e:.3e} (threshold {DELTA_E_THRESHOLD:g}).",
        f"# between nodes (bilinear c, at cell and edge midpoints): worst DeltaE2000 {between:.3f}, at the"
        " edges next to the primaries, where c varies fastest; not guarded.",
        f"# generated by: {command} (check with --check); do not edit.",
        f"# date: {date}",
        HEADER_ROW,
    ]
    return "\n".join(header + _rows(coefficients)) + "\n"


def read_table(path: Path, resolution: int) -> np.ndarray:
    """Coefficients (3, R, R, 3) from a table file; ValueError naming the problem."""
    text = path.read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    if not lines or lines[0] != HEADER_ROW:
        raise ValueError(f"header row is {lines[0] if lines else 'nothing'!r}, expected {HEADER_ROW!r}")
    data = lines[1:]
    if len(data) != 3 * resolution * resolution:
        raise ValueError(f"has {len(data)} data rows, expected {3 * resolution * resolution}")
    out = np.empty((3, resolution, resolution, 3))
    expected = _rows(np.zeros((3, resolution, resolution, 3)))
    for number, (line, template) in enumerate(zip(data, expected, strict=True), start=1):
        fields = line.split(",")
        if len(fields) != 6 or fields[:3] != template.split(",")[:3]:
            raise ValueError(f"data row {number} ({line!r}) does not start with {','.join(template.split(',')[:3])}")
        channel, k, j = _divmod_index(number - 1, resolution)
        out[channel, k, j] = [float(v) for v in fields[3:]]
    return out


def _divmod_index(row: int, resolution: int) -> tuple[int, int, int]:
    """(channel, k, l) of data row number ``row`` (0-based): the node's indices along a and b (the
    file's columns k and l; j in the code)."""
    channel, rest = divmod(row, resolution * resolution)
    k, j = divmod(rest, resolution)
    return channel, k, j


def _row_scale(coefficients: np.ndarray) -> np.ndarray:
    """Per-node size of each coefficient's contribution to x over the visible, in c's own units."""
    size = np.max(np.abs(coefficients * np.array([_MID_NM**2, _MID_NM, 1.0])), axis=-1, keepdims=True)
    return np.maximum(size, 1.0) / np.array([_MID_NM**2, _MID_NM, 1.0])


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="refit in memory; exit 1 if the file differs")
    parser.add_argument("--path", type=Path, default=None, help="the table file (default: the package data)")
    parser.add_argument("--resolution", type=int, default=DEFAULT_RESOLUTION, help="nodes per axis (R)")
    args = parser.parse_args(argv)
    if args.resolution < 2:
        parser.error(f"--resolution must be at least 2, got {args.resolution}")
    path = args.path if args.path is not None else default_path(args.resolution)

    started = time.perf_counter()
    coefficients = fit_table(args.resolution)
    seconds = time.perf_counter() - started
    # Guard the numbers as they will be read back from the text (repr round-trips float64 exactly).
    delta_e = delta_e_2000(coefficients, args.resolution)
    worst = float(np.max(delta_e))
    if not np.all(np.isfinite(coefficients)) or not worst <= DELTA_E_THRESHOLD:
        bad = np.argwhere(~(delta_e <= DELTA_E_THRESHOLD))
        print(
            f"fit failed: {len(bad)} node(s) exceed DeltaE2000 {DELTA_E_THRESHOLD:g} (worst {worst:.3e}); "
            f"first: {[tuple(int(v) for v in node) for node in bad[:10]]}",
            file=sys.stderr,
        )
        return 1
    if args.check:
        try:
            committed = read_table(path, args.resolution)
        except (OSError, ValueError) as error:
            print(f"{path}: {error}; regenerate with python tools/fit_sigmoid_table.py", file=sys.stderr)
            return 1
        difference = np.abs(committed - coefficients) / _row_scale(coefficients)
        largest = float(np.max(difference))
        if not largest <= CHECK_RTOL:
            node = tuple(int(v) for v in np.unravel_index(np.argmax(difference), difference.shape))
            print(
                f"{path}: coefficients differ from a refit by {largest:.3e} (relative, at {node}) > "
                f"{CHECK_RTOL:g}; regenerate with python tools/fit_sigmoid_table.py",
                file=sys.stderr,
            )
            return 1
        print(f"{path}: matches a refit (largest relative difference {largest:.3e}; worst DeltaE2000 {worst:.3e})")
        return 0
    command = "python tools/fit_sigmoid_table.py" + (
        f" --resolution {args.resolution}" if args.resolution != DEFAULT_RESOLUTION else ""
    )
    if args.path is not None:
        command += f" --path {shlex.quote(str(args.path))}"
    between = float(np.max(interpolation_delta_e_2000(coefficients)))
    _write_atomically(path, render(coefficients, worst, between, command, _today()))
    print(f"wrote {path} (R = {args.resolution}, worst DeltaE2000 {worst:.3e}, fit {seconds:.1f} s)")
    return 0


def _import_colour():
    """Import colour-science without its import-time notice about the (unneeded) Matplotlib."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore")
        import colour
    return colour


def _today() -> str:
    """Today's date (ISO 8601, UTC), or that of ``SOURCE_DATE_EPOCH`` for reproducible builds."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH")
    if epoch:
        return datetime.datetime.fromtimestamp(int(epoch), tz=datetime.UTC).date().isoformat()
    return datetime.datetime.now(tz=datetime.UTC).date().isoformat()


def _write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", encoding="utf-8", newline="\n") as stream:
            stream.write(text)
        os.chmod(temporary, 0o644)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


if __name__ == "__main__":
    sys.exit(main())

"""Make ``docs/images/doppler-vs-angle.svg``, the plot of the Doppler and searchlight factors in the
README and docs/guide/what-it-does.md.

Run from the repository root: ``.venv/bin/python docs/make_doppler_plot.py``.

Two panels side by side, against the viewing angle θ' in the observer's frame (0° = looking in the
direction of motion, 180° = looking back), for β = 0.3, 0.6, 0.9 and 0.99, both with a logarithmic y
axis:

* left: the Doppler factor D = λ_obs/λ_rest = γ (1 − β·d') (``docs/design.md`` §3);
* right: the searchlight factor D⁻⁴ of wavelength-integrated radiance.

D comes from terrell's own :func:`terrell.physics.doppler_factor` (velocity along +z, view directions
at angle θ' from +z in the observer frame), checked before plotting against the closed forms
√((1−β)/(1+β)) ahead, √((1+β)/(1−β)) behind and γ at θ' = 90° (docs/design.md §6, oracle 2), so a wrong
sign cannot get into the README.

The SVG is written by hand with the standard library only (no plotting dependency); the output is
deterministic (no timestamps), so re-running the script without a physics change leaves it unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
from numpy.typing import NDArray

from terrell.physics import doppler_factor

OUTPUT = Path(__file__).resolve().parent / "images" / "doppler-vs-angle.svg"

#: Speeds plotted, with Okabe–Ito colours (colour-blind safe): blue, bluish green, orange, vermillion.
CURVES: tuple[tuple[float, str], ...] = (
    (0.3, "#0072B2"),
    (0.6, "#009E73"),
    (0.9, "#E69F00"),
    (0.99, "#D55E00"),
)
SAMPLES = 361  # θ' = 0°, 0.5°, …, 180°

# Layout, in SVG user units (the figure is 1000 wide; at 800 px the 15-unit tick labels are 12 px).
WIDTH, HEIGHT = 1000, 470
PANEL_LEFT = (82.0, 466.0)  # x range of the left plot area
PANEL_RIGHT = (588.0, 972.0)  # x range of the right plot area
PLOT_TOP, PLOT_BOTTOM = 58.0, 368.0
FONT = "Helvetica, Arial, 'DejaVu Sans', 'Liberation Sans', sans-serif"

#: y-axis ranges in decades: D spans ~0.07–14 at β = 0.99, D⁻⁴ spans ~2.5e-5–4e4.
D_DECADES = (-2, 2)
SEARCHLIGHT_DECADES = (-5, 5)

NDArrayF = NDArray[np.float64]

LEGEND_ROW = 22.0
LEGEND_WIDTH, LEGEND_HEIGHT = 112.0, 34.0 + LEGEND_ROW * len(CURVES)

SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def _doppler_curves() -> tuple[NDArrayF, list[NDArrayF]]:
    """D(θ') for each speed, from terrell's physics, with the closed-form checks applied."""
    theta_deg = np.linspace(0.0, 180.0, SAMPLES)
    theta = np.deg2rad(theta_deg)
    # View directions in the observer frame at angle θ' from +z (the direction of motion), in the x–z plane.
    observed = np.stack([np.sin(theta), np.zeros_like(theta), np.cos(theta)], axis=-1)
    curves = []
    for beta, _ in CURVES:
        velocity = np.array([0.0, 0.0, beta])
        d = np.asarray(doppler_factor(observed, velocity), dtype=np.float64)
        _check(beta, theta_deg, d)
        curves.append(d)
    return theta_deg, curves


def _require(condition: object, message: str) -> None:
    """Like ``assert``, but not removed by ``python -O``."""
    if not condition:
        raise AssertionError(message)


def _check(beta: float, theta_deg: NDArrayF, d: NDArrayF) -> None:
    """Assert the axial and transverse closed forms (docs/design.md §6, oracle 2) and the expected shape."""
    ahead = math.sqrt((1.0 - beta) / (1.0 + beta))
    behind = math.sqrt((1.0 + beta) / (1.0 - beta))
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)  # closed form, independent of terrell
    _require(theta_deg[0] == 0.0 and theta_deg[-1] == 180.0, "samples must run from 0° to 180°")
    (i90,) = np.flatnonzero(theta_deg == 90.0)
    _require(math.isclose(d[0], ahead, rel_tol=1e-12, abs_tol=0.0), f"β={beta}: D(0°)={d[0]!r}, want {ahead!r}")
    _require(math.isclose(d[-1], behind, rel_tol=1e-12, abs_tol=0.0), f"β={beta}: D(180°)={d[-1]!r}, want {behind!r}")
    _require(math.isclose(d[i90], gamma, rel_tol=1e-12, abs_tol=0.0), f"β={beta}: D(90°)={d[i90]!r}, want γ={gamma!r}")
    # Blueshift ahead, redshift behind, increasing monotonically in between.
    _require(d[0] < 1.0 < d[-1], f"β={beta}: expected D < 1 ahead and D > 1 behind")
    _require(np.all(np.diff(d) > 0.0), f"β={beta}: D must increase with θ'")
    # Every curve must fit the axes (nothing is clipped).
    for values, (lo, hi) in ((d, D_DECADES), (d**-4.0, SEARCHLIGHT_DECADES)):
        _require(10.0**lo < values.min() and values.max() < 10.0**hi, f"β={beta}: curve leaves the y range")


def _num(value: float) -> str:
    """A coordinate with 4 significant digits, without exponent or trailing zeros."""
    if value == 0.0 or abs(value) < 5e-4:
        return "0"
    digits = max(0, 3 - math.floor(math.log10(abs(value))))
    text = f"{round(value, digits):.{digits}f}"
    if "." in text:
        text = text.rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _text(x: float, y: float, content: str, *, size: float = 15, anchor: str = "middle", **attrs: str) -> str:
    extra = "".join(f' {key.replace("_", "-")}="{value}"' for key, value in attrs.items())
    return (
        f'<text x="{_num(x)}" y="{_num(y)}" font-size="{_num(size)}" text-anchor="{anchor}"{extra}>'
        f"{escape(content)}</text>"
    )


def _decade_label(exponent: int, plain: bool) -> str:
    if plain:
        return f"{10.0**exponent:g}"
    return "1" if exponent == 0 else f"10{str(exponent).translate(SUPERSCRIPT)}"


def _panel(
    x_range: tuple[float, float],
    decades: tuple[int, int],
    theta_deg: NDArrayF,
    curves: Sequence[NDArrayF],
    *,
    title: str,
    y_label: str,
    plain_labels: bool,
    above: str,
    below: str,
) -> list[str]:
    x0, x1 = x_range
    lo, hi = decades

    def sx(theta: float | NDArrayF) -> float | NDArrayF:
        return x0 + (x1 - x0) * np.asarray(theta) / 180.0

    def sy(log_value: float | NDArrayF) -> float | NDArrayF:
        return PLOT_BOTTOM - (PLOT_BOTTOM - PLOT_TOP) * (np.asarray(log_value) - lo) / (hi - lo)

    out = [f"<g>{_text((x0 + x1) / 2, 34, title, size=17, font_weight='bold')}"]
    # Grid: minor ticks at 2..9 × each decade (only where a decade is tall enough), decades, θ' every 30°.
    decade_height = (PLOT_BOTTOM - PLOT_TOP) / (hi - lo)
    grid = []
    if decade_height >= 40:
        for exponent in range(lo, hi):
            for m in range(2, 10):
                y = float(sy(exponent + math.log10(m)))
                grid.append(f"M{_num(x0)} {_num(y)}H{_num(x1)}")
        out.append(f'<path d="{"".join(grid)}" stroke="#f0f0f0" stroke-width="1"/>')
        grid = []
    for exponent in range(lo, hi + 1):
        if exponent != 0:
            grid.append(f"M{_num(x0)} {_num(float(sy(exponent)))}H{_num(x1)}")
    for theta in range(30, 180, 30):
        grid.append(f"M{_num(float(sx(theta)))} {_num(PLOT_TOP)}V{_num(PLOT_BOTTOM)}")
    out.append(f'<path d="{"".join(grid)}" stroke="#d9d9d9" stroke-width="1"/>')
    # D = 1 (no shift): a darker dashed reference line; what each side means is written in an empty
    # corner (above: top right; below: bottom left), clear of every curve.
    out.append(
        f'<path d="M{_num(x0)} {_num(float(sy(0.0)))}H{_num(x1)}" stroke="#555" stroke-width="1.3" '
        'stroke-dasharray="6 4"/>'
    )
    out.append(_text(x1 - 10, PLOT_TOP + 22, above, size=14, anchor="end", fill="#555", font_style="italic"))
    out.append(_text(x0 + 10, PLOT_BOTTOM - 12, below, size=14, anchor="start", fill="#555", font_style="italic"))
    # Curves.
    xs = sx(theta_deg)
    for (_, colour), d in zip(CURVES, curves, strict=True):
        log_values = np.log10(d) if plain_labels else -4.0 * np.log10(d)
        ys = sy(log_values)
        points = " ".join(f"{_num(float(x))},{_num(float(y))}" for x, y in zip(xs, ys, strict=True))
        out.append(
            f'<polyline points="{points}" fill="none" stroke="{colour}" stroke-width="2.4" stroke-linejoin="round"/>'
        )
    # Frame, ticks and tick labels.
    out.append(
        f'<rect x="{_num(x0)}" y="{_num(PLOT_TOP)}" width="{_num(x1 - x0)}" height="{_num(PLOT_BOTTOM - PLOT_TOP)}" '
        'fill="none" stroke="#222" stroke-width="1.2"/>'
    )
    ticks = []
    for theta in range(0, 181, 30):
        x = float(sx(theta))
        ticks.append(f"M{_num(x)} {_num(PLOT_BOTTOM)}v6")
        out.append(_text(x, PLOT_BOTTOM + 23, f"{theta}°"))
    for exponent in range(lo, hi + 1):
        y = float(sy(exponent))
        ticks.append(f"M{_num(x0)} {_num(y)}h-6")
        label = _decade_label(exponent, plain_labels)
        out.append(_text(x0 - 10, y + 5, label, anchor="end", font_weight="bold" if exponent == 0 else "normal"))
    out.append(f'<path d="{"".join(ticks)}" stroke="#222" stroke-width="1.2"/>')
    # Axis labels.
    out.append(_text((x0 + x1) / 2, PLOT_BOTTOM + 50, "viewing angle from the direction of motion θ′ (deg)"))
    yc = (PLOT_TOP + PLOT_BOTTOM) / 2
    xl = x0 - (60 if plain_labels else 56)
    out.append(_text(xl, yc, y_label, transform=f"rotate(-90 {_num(xl)} {_num(yc)})"))
    out.append("</g>")
    return out


def _legend(x: float, y: float) -> list[str]:
    row, width, height = LEGEND_ROW, LEGEND_WIDTH, LEGEND_HEIGHT
    out = [
        "<g>",
        f'<rect x="{_num(x)}" y="{_num(y)}" width="{_num(width)}" height="{_num(height)}" rx="3" '
        'fill="#fff" fill-opacity="0.92" stroke="#bbb"/>',
        _text(x + 12, y + 22, "speed β = v/c", size=14, anchor="start"),
    ]
    for i, (beta, colour) in enumerate(CURVES):
        yy = y + 22 + row * (i + 1)
        out.append(
            f'<path d="M{_num(x + 12)} {_num(yy - 5)}h28" stroke="{colour}" stroke-width="3" stroke-linecap="round"/>'
        )
        out.append(_text(x + 50, yy, f"{beta:g}", size=14, anchor="start"))
    out.append("</g>")
    return out


def make_svg() -> str:
    theta_deg, curves = _doppler_curves()
    title = "Relativistic Doppler factor and searchlight factor against viewing angle"
    desc = (
        "Left: Doppler factor D = λ_obs/λ_rest = γ(1 − β cos θ′) against the viewing angle θ′ from the "
        "direction of motion, in the observer's frame, for β = 0.3, 0.6, 0.9 and 0.99, log scale. "
        "Right: searchlight factor D⁻⁴ of wavelength-integrated radiance, log scale. "
        "Computed with terrell.physics.doppler_factor."
    )
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{HEIGHT}" '
        f'viewBox="0 0 {WIDTH} {HEIGHT}" font-family="{FONT}" fill="#222" role="img">',
        f"<title>{escape(title)}</title>",
        f"<desc>{escape(desc)}</desc>",
        f'<rect width="{WIDTH}" height="{HEIGHT}" fill="#fff"/>',
    ]
    out += _panel(
        PANEL_LEFT,
        D_DECADES,
        theta_deg,
        curves,
        title="Doppler shift: D < 1 ahead, D > 1 behind",
        y_label="Doppler factor D = λ_obs/λ_rest",
        plain_labels=True,
        above="D > 1: redshift",
        below="D < 1: blueshift",
    )
    out += _panel(
        PANEL_RIGHT,
        SEARCHLIGHT_DECADES,
        theta_deg,
        curves,
        title="Searchlight: radiance × D⁻⁴",
        y_label="searchlight factor D⁻⁴",
        plain_labels=False,
        above="D⁻⁴ > 1: brighter",
        below="D⁻⁴ < 1: dimmer",
    )
    # The legend sits in the left panel's empty bottom-right corner (D < 1 never happens beyond 90°).
    out += _legend(PANEL_LEFT[1] - 12 - LEGEND_WIDTH, PLOT_BOTTOM - 12 - LEGEND_HEIGHT)
    caption = (
        "D = γ(1 − β cos θ′) from terrell.physics.doppler_factor: "
        "√((1−β)/(1+β)) ahead, γ at θ′ = 90°, √((1+β)/(1−β)) behind"
    )
    out.append(_text(WIDTH / 2, HEIGHT - 16, caption, size=14, fill="#444"))
    out.append("</svg>")
    return "\n".join(out) + "\n"


def main() -> None:
    svg = make_svg()
    OUTPUT.parent.mkdir(parents=True, exist_ok=True)
    OUTPUT.write_text(svg, encoding="utf-8", newline="\n")
    print(f"wrote {OUTPUT} ({len(svg.encode('utf-8'))} bytes)")


if __name__ == "__main__":
    main()

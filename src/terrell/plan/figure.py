"""The sphere map of a plan as a picture: the required density on a logarithmic colour scale.

An equirect image (docs/design.md §2 layout: yaw 0 in the centre column, the zenith on top) of the
source pixels per degree each direction of the panorama needs (:func:`terrell.plan.density.sphere_map`),
coloured by matplotlib's *viridis* (through OpenCV's copy of it) on a log scale, directions no view
sees in dark grey, and, when a source is given, the edges of the regions where it falls short (white:
short, magenta: short by more than 2×). A legend strip below gives the scale in pixels per degree and
marks the source's own density.

References
----------
- S. van der Walt, N. Smith, "viridis", matplotlib's default colour map (2015).
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["map_picture"]

#: Colour of directions no view sees (sRGB codes).
_UNSEEN = (48, 48, 48)
#: Edges of the regions where the source falls short, and short by more than 2× (sRGB codes).
_SHORT = (255, 255, 255)
_SHORT_2X = (255, 0, 255)
#: Height of the legend strip as a share of the map's height (at least 48 pixels).
_LEGEND_SHARE = 0.15


def map_picture(density_deg: NDArray[np.float64], source_deg: float | None = None) -> NDArray[np.uint8]:
    """An RGB picture (uint8, sRGB codes) of a sphere map.

    Parameters
    ----------
    density_deg : ndarray, shape (H, 2H)
        Required source pixels per degree at each cell; 0 where no view sees.
    source_deg : float, optional
        The source's pixels per degree: outlines where the requirement exceeds it (and twice it), and
        a mark on the legend.

    Returns
    -------
    ndarray of uint8, shape (H + legend, 2H, 3)
    """
    density = np.asarray(density_deg, dtype=np.float64)
    height, width = density.shape
    seen = density > 0.0
    values = density[seen]
    low = float(values.min()) if values.size else 1.0
    high = float(values.max()) if values.size else 1.0
    if source_deg is not None:
        low, high = min(low, source_deg), max(high, source_deg)
    if high <= low * 1.0001:
        low, high = low / 1.5, high * 1.5
    scale = lambda v: np.clip((np.log(v) - math.log(low)) / (math.log(high) - math.log(low)), 0.0, 1.0)  # noqa: E731
    codes = np.zeros((height, width), dtype=np.uint8)
    codes[seen] = np.rint(255.0 * scale(values)).astype(np.uint8)
    picture = cv2.applyColorMap(codes, cv2.COLORMAP_VIRIDIS)[:, :, ::-1].copy()
    picture[~seen] = _UNSEEN
    if source_deg is not None:
        for threshold, colour in ((source_deg, _SHORT), (2.0 * source_deg, _SHORT_2X)):
            picture[_edge(density > threshold)] = colour
    legend = _legend(width, max(48, round(_LEGEND_SHARE * height)), low, high, scale, source_deg)
    return np.concatenate([picture, legend], axis=0)


# --- private helpers --------------------------------------------------------------------------------


def _edge(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Cells of ``mask`` with a 4-neighbour outside it (wrapping in longitude)."""
    inner = mask.copy()
    inner[1:] &= mask[:-1]
    inner[:-1] &= mask[1:]
    inner &= np.roll(mask, 1, axis=1) & np.roll(mask, -1, axis=1)
    return mask & ~inner


def _legend(width: int, height: int, low: float, high: float, scale, source_deg: float | None) -> NDArray[np.uint8]:
    """The colour bar from ``low`` to ``high`` pixels per degree, labelled, with the source marked
    on it and named on a line of its own."""
    strip = np.zeros((height, width, 3), dtype=np.uint8)
    bar = height // 3
    ramp = np.rint(np.linspace(0.0, 255.0, width)).astype(np.uint8)[None, :].repeat(bar, axis=0)
    strip[:bar] = cv2.applyColorMap(ramp, cv2.COLORMAP_VIRIDIS)[:, :, ::-1]
    font, size = cv2.FONT_HERSHEY_SIMPLEX, max(0.3, height / 120.0)
    first, second = bar + (height - bar) * 4 // 9, height - max(2, height // 12)
    cv2.putText(strip, f"{low:.3g} px/deg", (2, first), font, size, (255, 255, 255), 1, cv2.LINE_AA)
    text = f"{high:.3g} px/deg"
    (text_width, _), _ = cv2.getTextSize(text, font, size, 1)
    cv2.putText(strip, text, (max(0, width - text_width - 2), first), font, size, (255, 255, 255), 1, cv2.LINE_AA)
    if source_deg is not None:
        x = round(float(scale(np.array([source_deg]))[0]) * (width - 1))
        strip[:bar, max(0, x - 1) : x + 2] = _SHORT
        label = f"source {source_deg:.3g} px/deg; outlined: short (white), short by more than 2x (magenta)"
        (label_width, _), _ = cv2.getTextSize(label, font, size, 1)
        left = min(max(0, x - label_width // 2), max(0, width - label_width))
        cv2.putText(strip, label, (left, second), font, size, _SHORT, 1, cv2.LINE_AA)
    return strip

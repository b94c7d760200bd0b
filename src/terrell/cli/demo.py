"""``terrell demo``: the bundled panorama seen at several speeds, without and with full relativistic
colour, and a labelled contact sheet of each."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from terrell.errors import OutputError
from terrell.io.images import write_image
from terrell.physics.boost import lorentz_factor
from terrell.render.renderer import auto_exposure_ev, render
from terrell.sources import panorama_from_file

__all__ = ["run_demo"]

#: Height of the caption strip under each view of the contact sheet, in pixels.
_CAPTION_HEIGHT = 44

_ATTRIBUTION = """\
Images rendered by terrell from the "Pannellum example panorama" (distributed with the Pannellum
project; photographer not named), licensed CC BY-SA 3.0
(https://creativecommons.org/licenses/by-sa/3.0/). These renders are adaptations of it and are
shared under the same licence.
"""


def run_demo(panorama_path: Path, output_dir: Path, *, betas: Sequence[float], size: tuple[int, int]) -> list[Path]:
    """Render ``panorama_path`` looking ahead at each β into ``output_dir``: aberration only, and full
    relativistic colour (Doppler shift and searchlight, dominant-wavelength spectra, automatic
    exposure per view since D⁻⁴ spans orders of magnitude, ACES tone mapping).

    Returns the written paths: two PNGs per β, the two contact sheets, and the attribution note.
    """
    if output_dir.exists() and not output_dir.is_dir():
        raise OutputError(f"cannot write the demo to '{output_dir}': it exists and is not a directory")
    try:
        output_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create '{output_dir}': {exc.strerror or exc}") from None
    panorama = panorama_from_file(panorama_path)
    written: list[Path] = []
    for effects, stem, sheet_name in (
        ("geometry", "summit", "contact-sheet.png"),
        ("full", "summit-full", "contact-sheet-full.png"),
    ):
        tiles = []
        for beta in betas:
            if effects == "full":
                exposure = auto_exposure_ev(panorama, beta=beta, effects="full", fov_deg=90.0, aspect=size[0] / size[1])
                image = render(
                    panorama, beta=beta, size=size, fov_deg=90.0, effects="full", exposure_ev=exposure, tonemap="aces"
                )
                note = f"   full colour, {exposure:+.1f} EV"
            else:
                image = render(panorama, beta=beta, size=size, fov_deg=90.0)
                note = ""
            path = output_dir / f"{stem}-beta-{beta:g}.png"
            write_image(path, image)
            written.append(path)
            tiles.append(_caption(image, beta, note))
        sheet_path = output_dir / sheet_name
        write_image(sheet_path, _contact_sheet(tiles))
        written.append(sheet_path)
    attribution = output_dir / "ATTRIBUTION.txt"
    attribution.write_text(_ATTRIBUTION, encoding="utf-8")
    written.append(attribution)
    return written


def _caption(image: np.ndarray, beta: float, note: str = "") -> np.ndarray:
    """The view with a strip below it: β, γ and the Doppler factors ahead and behind (and ``note``)."""
    height, width = image.shape[:2]
    gamma = float(lorentz_factor(beta))
    ahead = math.sqrt((1.0 - beta) / (1.0 + beta))
    text = f"beta = {beta:g}   gamma = {gamma:.3g}   D ahead = {ahead:.3g}   D behind = {1.0 / ahead:.3g}{note}"
    strip = np.full((_CAPTION_HEIGHT, width, 3), 24, dtype=np.uint8)
    scale = max(0.4, min(1.0, width / 1200))
    cv2.putText(
        strip, text, (12, int(_CAPTION_HEIGHT * 0.68)), cv2.FONT_HERSHEY_SIMPLEX, scale, (240, 240, 240), 1, cv2.LINE_AA
    )
    return np.vstack([image, strip])


def _contact_sheet(tiles: list[np.ndarray]) -> np.ndarray:
    """Tiles side by side in rows of two, with a thin gap."""
    gap = 4
    h, w = tiles[0].shape[:2]
    columns = 2 if len(tiles) > 1 else 1
    rows = math.ceil(len(tiles) / columns)
    sheet = np.zeros((rows * h + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), dtype=np.uint8)
    for k, tile in enumerate(tiles):
        r, c = divmod(k, columns)
        sheet[r * (h + gap) : r * (h + gap) + h, c * (w + gap) : c * (w + gap) + w] = tile
    return sheet

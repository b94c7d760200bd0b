"""Make the gallery (docs/gallery.md) (run: ``.venv/bin/python docs/make_gallery.py [--check-cli]``).

Writes three JPEGs into ``docs/images/``, all renders of the bundled summit panorama (CC BY-SA 3.0,
see ``docs/images/NOTICE.md``) with ``effects="full"`` (aberration, Doppler colour shift and the D⁻⁴
searchlight):

* ``gallery-speeds.jpg``: β = 0, 0.3, 0.6, 0.9 looking ahead and looking behind (the camera moving
  away from what it sees), first at one fixed exposure for the whole sheet (−1 EV, ACES), so that
  the brightness change shows, then with automatic exposure per tile, so that the colour shows
  where the fixed exposure blows out or goes black;
* ``gallery-models.jpg``: the five spectral models at β = 0.6, ahead and behind, below the
  geometry-only view, at −1 EV (ACES) and with automatic exposure per tile;
* ``gallery-fig4.jpg``: the setting of Fig. 4 of Weiskopf, Kobras & Ruder (IEEE Visualization
  2000) — β = 0.3, full colour, intensity halved (−1 EV, clipped), looking ahead — next to the same
  view at rest. Its right half is the image of the command line::

      python -m terrell render src/terrell/data/summit-4096x2048.jpg -o fig4.png \\
          --beta 0.3 --effects full --exposure=-1 --size 960x540

  (every other option at its default: fov 90°, perspective, anisotropic sampling, dominant-wavelength
  spectra, clip). ``--check-cli`` runs that command and checks the two images are bit-identical.

The output is deterministic (fixed views, fixed exposures or the renderer's deterministic automatic
exposure; labels drawn with OpenCV's Hershey font and a drawn β glyph).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

import terrell
from terrell.colour.models import SPECTRA

HERE = Path(__file__).resolve().parent / "images"
JPEG_QUALITY = 88

#: Each small tile of the contact sheets (width, height) and its field of view.
TILE = (360, 240)
#: The models sheet has 24 tiles: a little smaller, to keep the JPEG under 400 KB.
MODEL_TILE = (336, 224)
FOV_DEG = 90.0
#: The fixed exposure of the sheets (the paper's Fig. 4 halving) and their tone mapper.
SHEET_EV = -1.0
SHEET_TONEMAP = "aces"
SPEEDS = (0.0, 0.3, 0.6, 0.9)
MODEL_BETA = 0.6
FIG4_BETA = 0.3
FIG4_SIZE = (960, 540)

AHEAD = {"look_deg": (0.0, 0.0, 0.0), "heading_deg": (0.0, 0.0)}
#: Looking back while moving forward: the camera moves away from what it sees.
BEHIND = {"look_deg": (180.0, 0.0, 0.0), "heading_deg": (0.0, 0.0)}

_FONT = cv2.FONT_HERSHEY_SIMPLEX
_INK = (240, 240, 240)
_PAPER = 24
_GAP = 4
_CAPTION = 28

#: The β glyph as a stroke in units of the font's cap height (x right, y up, baseline at 0).
_BETA_STROKE = np.array(
    [
        (0.08, -0.32),
        (0.08, 0.55),
        (0.13, 0.76),
        (0.27, 0.86),
        (0.42, 0.80),
        (0.47, 0.66),
        (0.42, 0.53),
        (0.24, 0.47),
        (0.44, 0.40),
        (0.53, 0.24),
        (0.48, 0.07),
        (0.33, -0.01),
        (0.17, 0.02),
        (0.08, 0.12),
    ]
)
_BETA_ADVANCE = 0.66


def _smooth(points: np.ndarray, steps: int = 8) -> np.ndarray:
    """A Catmull-Rom curve through ``points`` (ends held), sampled ``steps`` times per segment."""
    p = np.vstack([points[:1], points, points[-1:]])
    t = np.linspace(0.0, 1.0, steps, endpoint=False)[:, None]
    out = []
    for k in range(1, len(p) - 2):
        p0, p1, p2, p3 = p[k - 1], p[k], p[k + 1], p[k + 2]
        out.append(
            0.5
            * ((2 * p1) + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2 + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3)
        )
    out.append(p[-2:-1])
    return np.vstack(out)


_BETA_CURVE = _smooth(_BETA_STROKE)


def _put_text(image: np.ndarray, text: str, origin: tuple[int, int], scale: float, thickness: int = 1) -> None:
    """cv2.putText, except that each "β" is drawn as a stroke (Hershey fonts are ASCII only)."""
    x, y = origin
    cap = cv2.getTextSize("H", _FONT, scale, thickness)[0][1]
    for k, part in enumerate(text.split("β")):
        if k:
            pts = np.round(np.column_stack([x + _BETA_CURVE[:, 0] * cap, y - _BETA_CURVE[:, 1] * cap]) * 16).astype(
                np.int32
            )
            cv2.polylines(image, [pts], False, _INK, thickness, cv2.LINE_AA, shift=4)
            x += round(_BETA_ADVANCE * cap)
        if part:
            cv2.putText(image, part, (x, y), _FONT, scale, _INK, thickness, cv2.LINE_AA)
            x += cv2.getTextSize(part, _FONT, scale, thickness)[0][0]


def _strip(width: int, text: str, height: int = _CAPTION, scale: float = 0.5) -> np.ndarray:
    strip = np.full((height, width, 3), _PAPER, dtype=np.uint8)
    _put_text(strip, text, (8, int(height * 0.68)), scale)
    return strip


def _captioned(image: np.ndarray, text: str, scale: float = 0.5) -> np.ndarray:
    return np.vstack([image, _strip(image.shape[1], text, scale=scale)])


def _grid(rows: list[list[np.ndarray]], footer: str) -> np.ndarray:
    """Tiles (all the same size) in rows with thin gaps, and a footer line."""
    h, w = rows[0][0].shape[:2]
    columns = max(len(r) for r in rows)
    width = columns * w + (columns - 1) * _GAP
    sheet = np.full((len(rows) * (h + _GAP), width, 3), _PAPER // 2, dtype=np.uint8)
    for i, row in enumerate(rows):
        for j, tile in enumerate(row):
            sheet[i * (h + _GAP) : i * (h + _GAP) + h, j * (w + _GAP) : j * (w + _GAP) + w] = tile
    return np.vstack([sheet, _strip(width, footer, height=32, scale=0.55)])


def _write(name: str, rgb: np.ndarray) -> Path:
    path = HERE / name
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]):
        raise SystemExit(f"could not write {path}")
    print(f"wrote {path.relative_to(HERE.parent.parent)} ({path.stat().st_size // 1024} KB)")
    return path


def _speeds(pano: terrell.Panorama) -> None:
    rows: list[list[np.ndarray]] = [[], [], [], []]
    for beta in SPEEDS:
        for k, (where, view) in enumerate((("ahead", AHEAD), ("behind", BEHIND))):
            name = "rest" if beta == 0 else f"β = {beta:g} {where}"
            common = dict(beta=beta, fov_deg=FOV_DEG, effects="full", **view)
            fixed = terrell.render(pano, size=TILE, exposure_ev=SHEET_EV, tonemap=SHEET_TONEMAP, **common)
            rows[k].append(
                _captioned(fixed, f"{name}   {SHEET_EV:+g} EV" if beta else f"rest ({where})   {SHEET_EV:+g} EV")
            )
            # The renderer's own automatic exposure ("auto"), measured first so the label can say it.
            ev = terrell.auto_exposure_ev(pano, aspect=TILE[0] / TILE[1], **common)
            auto = terrell.render(pano, size=TILE, exposure_ev=ev, tonemap=SHEET_TONEMAP, **common)
            rows[2 + k].append(_captioned(auto, f"{name if beta else f'rest ({where})'}   auto {ev:+.1f} EV"))
    footer = (
        f"rows 1-2: one exposure for the sheet ({SHEET_EV:+g} EV, ACES); rows 3-4: same, auto exposure per tile.   "
        "full relativistic colour (Doppler + searchlight), dominant-wavelength spectra"
    )
    _write("gallery-speeds.jpg", _grid(rows, footer))


def _models(pano: terrell.Panorama) -> None:
    rows = []
    for spectrum in ("geometry only",) + tuple(SPECTRA):
        kwargs = dict(effects="geometry") if spectrum == "geometry only" else dict(effects="full", spectrum=spectrum)
        fixed, auto = [], []
        for where, view in (("ahead", AHEAD), ("behind", BEHIND)):
            common = dict(beta=MODEL_BETA, fov_deg=FOV_DEG, **view, **kwargs)
            image = terrell.render(pano, size=MODEL_TILE, exposure_ev=SHEET_EV, tonemap=SHEET_TONEMAP, **common)
            fixed.append(_captioned(image, f"{spectrum}, {where}"))
            ev = terrell.auto_exposure_ev(pano, aspect=MODEL_TILE[0] / MODEL_TILE[1], **common)
            image = terrell.render(pano, size=MODEL_TILE, exposure_ev=ev, tonemap=SHEET_TONEMAP, **common)
            auto.append(_captioned(image, f"{spectrum}, {where}, auto {ev:+.1f} EV"))
        rows.append(fixed + auto)
    footer = (
        f"β = {MODEL_BETA:g}, full colour per spectral model; columns 1-2: {SHEET_EV:+g} EV, "
        "columns 3-4: auto exposure per tile; ACES"
    )
    _write("gallery-models.jpg", _grid(rows, footer))


def _fig4_render(pano: terrell.Panorama, beta: float) -> np.ndarray:
    """The CLI's ``render`` with its defaults, except --beta, --effects full, --exposure=-1, --size."""
    return terrell.render(
        pano,
        beta=beta,
        heading_deg=None,
        look_deg=(0.0, 0.0, 0.0),
        fov_deg=90.0,
        size=FIG4_SIZE,
        projection="perspective",
        fisheye_model="equidistant",
        effects="full",
        spectrum="dominant-wavelength",
        exposure_ev=-1.0,
        auto_exposure="log-average",
        tonemap="clip",
        encoding="srgb",
        sampling="anisotropic",
        supersample=1,
    )


def _fig4(pano: terrell.Panorama, check_cli: bool) -> None:
    rest = _fig4_render(pano, 0.0)
    moving = _fig4_render(pano, FIG4_BETA)
    if check_cli:
        _check_cli(moving)
    tiles = [
        [
            _captioned(rest, "rest (β = 0), -1 EV", scale=0.6),
            _captioned(moving, f"β = {FIG4_BETA:g} ahead, full colour, intensity halved (-1 EV, clip)", scale=0.6),
        ]
    ]
    footer = (
        "the setting of Fig. 4 of Weiskopf, Kobras & Ruder (2000): Doppler + searchlight, dominant-wavelength spectra"
    )
    _write("gallery-fig4.jpg", _grid(tiles, footer))


def _check_cli(image: np.ndarray) -> None:
    """Run the command line of the docstring and compare its PNG with ``image`` (bit for bit)."""
    from terrell.cli.main import main

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "fig4.png"
        argv = ["render", str(terrell.bundled_panorama_path()), "-o", str(out), "--beta", str(FIG4_BETA)]
        argv += ["--effects", "full", "--exposure=-1", "--size", f"{FIG4_SIZE[0]}x{FIG4_SIZE[1]}"]
        if main(argv) != 0:
            raise SystemExit("terrell render failed")
        cli = cv2.cvtColor(cv2.imread(str(out), cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
    if cli.shape != image.shape or cli.dtype != image.dtype or not np.array_equal(cli, image):
        diff = np.abs(cli.astype(int) - image.astype(int)).max() if cli.shape == image.shape else "shape"
        raise SystemExit(f"the Fig. 4 render differs from the CLI's (max difference {diff})")
    print("Fig. 4 render is bit-identical to the CLI's output")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check-cli", action="store_true", help="check the Fig. 4 image against `python -m terrell render`"
    )
    args = parser.parse_args(argv)
    pano = terrell.load_panorama(terrell.bundled_panorama_path())
    _speeds(pano)
    _models(pano)
    _fig4(pano, args.check_cli)
    return 0


if __name__ == "__main__":
    sys.exit(main())

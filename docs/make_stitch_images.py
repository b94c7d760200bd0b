"""Make the stitching images of docs/guide/stitching.md: the Petra photos calibrated, stitched and seen moving.

Run: ``.venv/bin/python docs/make_stitch_images.py`` (about half a minute on 2 cores). It runs the two
commands a user would (``terrell calibrate`` on the three Petra photos in ``tests/data/stitching``,
then the stitch with the rig's settings), and writes ``docs/images/stitch-petra.jpg``: the stitched
equirect cropped to what the photos cover (uncovered directions in the rig's background, black),
then the view of the stitched tomb at rest and looking at it at β = 0.5 and 0.9 in full colour.
Deterministic.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np

import terrell
from terrell.cli.main import main as terrell_main
from terrell.io.images import read_image

HERE = Path(__file__).resolve().parent
PHOTOS = sorted((HERE.parent / "tests" / "data" / "stitching" / "petra").glob("DFM_*.jpg"))
TILE_H = 300
_CAPTION = 30


def main() -> int:
    with tempfile.TemporaryDirectory() as folder:
        rig_file = Path(folder) / "petra.toml"
        pano_file = Path(folder) / "petra.exr"
        assert terrell_main(["calibrate", *map(str, PHOTOS), "-o", str(rig_file)]) == 0
        assert terrell_main(["stitch", str(rig_file), "-o", str(pano_file), "--height", "2048"]) == 0
        panorama = read_image(pano_file)
    # The covered region of the equirect (the rest is the background, black).
    seen = np.argwhere(panorama.max(axis=2) > 0)
    (r0, c0), (r1, c1) = seen.min(axis=0), seen.max(axis=0) + 1
    crop = terrell.encode_srgb(panorama[r0:r1, c0:c1])
    crop = cv2.resize(crop, (round(crop.shape[1] * TILE_H / crop.shape[0]), TILE_H), interpolation=cv2.INTER_AREA)
    tiles = [_caption(crop, "stitched equirect (3 photos)")]
    pano = terrell.Panorama(panorama)
    # The photos look up at the facade: camera 0 is the reference (yaw 0, pitch 0), the tomb above it.
    look = (8.0, 8.0, 0.0)
    for beta, effects in ((0.0, "geometry"), (0.5, "full"), (0.9, "full")):
        image = terrell.render(
            pano,
            beta=beta,
            look_deg=look,
            fov_deg=80.0,
            size=(TILE_H * 4 // 5, TILE_H),
            effects=effects,
            exposure_ev="auto",
            auto_exposure="percentile",
            tonemap="aces",
        )
        tiles.append(_caption(image, f"beta = {beta:g}" + (", full colour" if effects == "full" else "")))
    gap = np.zeros((tiles[0].shape[0], 4, 3), dtype=np.uint8)
    sheet = np.hstack([t for tile in tiles for t in (tile, gap)][:-1])
    out = HERE / "images" / "stitch-petra.jpg"
    cv2.imwrite(str(out), np.ascontiguousarray(sheet[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


def _caption(image: np.ndarray, text: str) -> np.ndarray:
    strip = np.full((_CAPTION, image.shape[1], 3), 24, dtype=np.uint8)
    cv2.putText(strip, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1, cv2.LINE_AA)
    return np.vstack([image, strip])


if __name__ == "__main__":
    raise SystemExit(main())

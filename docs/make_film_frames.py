"""Make the README's film stills: four frames of each example film in examples/.

Run: ``.venv/bin/python docs/make_film_frames.py`` (about a minute on 2 cores). For each example
scene it takes the film renderer's own frame plan and exposures (``terrell.film.movie``) and renders
the frames at τ = 0, ⅓, ⅔ and the end of the film at a small size, labelled with τ and β, into
``docs/images/film-<example>.jpg``. They are exactly the film's frames at that size. Deterministic.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

import terrell
from terrell.film import load_scene
from terrell.film import movie

HERE = Path(__file__).resolve().parent
EXAMPLES = HERE.parent / "examples"
#: Width of each still; the height follows the film's aspect.
STILL_WIDTH = 360
_CAPTION = 30


def main() -> int:
    for path in sorted(EXAMPLES.glob("*.toml")):
        scene = load_scene(path)
        plans = movie.plan_frames(scene)
        width, height = scene.camera.size
        size = (STILL_WIDTH, round(STILL_WIDTH * height / width))
        panorama = terrell.load_panorama(scene.source.path)
        view = dict(
            projection=scene.camera.projection,
            fov_deg=math.degrees(scene.camera.fov) if scene.camera.fov is not None else 90.0,
            effects=scene.colour.effects,
            spectrum=scene.colour.spectrum or "dominant-wavelength",
        )
        # The film's exposures (automatic exposure depends on the aspect, not the size).
        exposures = movie._exposures(scene, plans, panorama, {"size": (width, height), **view}, terrell.auto_exposure_ev)
        tiles = []
        for k in (0, len(plans) // 3, 2 * len(plans) // 3, len(plans) - 1):
            plan = plans[k]
            image = terrell.render(panorama, beta=plan.velocity, look_deg=plan.look_deg, size=size, exposure_ev=exposures[k],
                                   tonemap=scene.colour.tonemap or "clip", **view)
            strip = np.full((_CAPTION, size[0], 3), 24, dtype=np.uint8)
            text = f"tau = {plan.tau_s:.1f} s   beta = {plan.beta:.3f}   gamma = {plan.gamma:.2f}"
            cv2.putText(strip, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1, cv2.LINE_AA)
            tiles.append(np.vstack([image, strip]))
        gap = np.zeros((tiles[0].shape[0], 4, 3), dtype=np.uint8)
        sheet = np.hstack([t for tile in tiles for t in (tile, gap)][:-1])
        out = HERE / "images" / f"film-{path.stem}.jpg"
        cv2.imwrite(str(out), np.ascontiguousarray(sheet[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 88])
        print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

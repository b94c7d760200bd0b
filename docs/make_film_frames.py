"""Make the film stills of docs/guide/films.md: four frames of each example film in examples/.

Run: ``.venv/bin/python docs/make_film_frames.py`` (about a minute on 2 cores). For each example
scene it takes the film renderer's own frame plan and exposures (``terrell.film.movie``) and renders
the frames at τ = 0, ⅓, ⅔ and the end of the film at a small size, labelled with τ and β, into
``docs/images/film-<example>.jpg``. They are exactly the film's frames at that size. Deterministic.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

import terrell
from terrell.film import load_scene, movie
from terrell.film.frames import FilmJob, FilmSources, film_exposures, film_sky, frame_view, measure_exposure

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
        # The film's own view, sources, sky and exposures (automatic exposure depends on the aspect,
        # not the size): what render_movie renders, at a small size.
        job = FilmJob(
            scene,
            movie._scene_view(scene, False),
            (width, height),
            "srgb",
            scene.colour.tonemap or "clip",
            "",
            "stills",
        )
        sources = FilmSources(scene.source)
        # This scene's job and sources bound now (film_exposures calls it at once, in this iteration).
        exposures = film_exposures(
            scene, plans, lambda runs, job=job, sources=sources: [measure_exposure(job, sources, p) for p in runs]
        )
        tiles = []
        for k in (0, len(plans) // 3, 2 * len(plans) // 3, len(plans) - 1):
            plan = plans[k]
            seen = sources.panorama(plan.source[0] if plan.source is not None else None)
            image = terrell.render_view(seen, frame_view(job.view, plan), size=size, exposure_ev=exposures[k],
                                        tonemap=job.tonemap, sky=film_sky(scene.sky))  # fmt: skip
            strip = np.full((_CAPTION, size[0], 3), 24, dtype=np.uint8)
            text = f"tau = {_duration(plan.tau_s)}   beta = {plan.beta:.3f}   gamma = {plan.gamma:.4g}"
            cv2.putText(strip, text, (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (235, 235, 235), 1, cv2.LINE_AA)
            tiles.append(np.vstack([image, strip]))
        sources.close()
        gap = np.zeros((tiles[0].shape[0], 4, 3), dtype=np.uint8)
        sheet = np.hstack([t for tile in tiles for t in (tile, gap)][:-1])
        out = HERE / "images" / f"film-{path.stem}.jpg"
        cv2.imwrite(str(out), np.ascontiguousarray(sheet[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, 88])
        print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


def _duration(seconds: float) -> str:
    """Proper time as a film maker reads it: seconds, or years for a long flight."""
    return f"{seconds:.1f} s" if seconds < 1e5 else f"{seconds / 3.15576e7:.2f} yr"


if __name__ == "__main__":
    raise SystemExit(main())

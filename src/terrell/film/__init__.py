"""Films: a scene file (TOML) describing a relativistic flight through panoramas.

:func:`load_scene` reads and validates one (format: ``docs/scene-format.md``) into a frozen
:class:`Scene`; :func:`render_movie` renders it, in this process or on a Dask cluster
(:mod:`terrell.film.farm`).
"""

from terrell.film.movie import render_movie
from terrell.film.scene import (
    Camera,
    Colour,
    Direction,
    Film,
    Look,
    MotionSettings,
    Output,
    Scene,
    Source,
)
from terrell.film.scene_file import load_scene, parse_scene

__all__ = [
    "Camera",
    "Colour",
    "Direction",
    "Film",
    "Look",
    "MotionSettings",
    "Output",
    "Scene",
    "Source",
    "load_scene",
    "parse_scene",
    "render_movie",
]

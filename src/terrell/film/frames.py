"""One frame of a film, wherever it renders: this process, or a farm worker (:mod:`terrell.film.farm`).

A frame is a function of its film's :class:`FilmJob` (the scene, its view, size and output) and its
:class:`FramePlan` (the kinematics of :func:`terrell.film.movie.plan_frames`) alone, so it is the same
bytes on every machine and every run (docs/design.md §5). :class:`FilmSources` loads the film's source
once per process: the panorama, or a recording's frames (decoded forwards).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import cast

import numpy as np

from terrell.film.recording import Recording
from terrell.film.scene import SKY_ONLY, Scene, SkySettings
from terrell.io.atomic import atomic_path
from terrell.io.images import write_image
from terrell.options import AutoExposure, Encoding, SkyFrame, Tonemap
from terrell.physics.boost import Velocity
from terrell.render.renderer import View, auto_exposure_ev, encode_srgb, render_view
from terrell.render.sky_composite import Sky
from terrell.sampling.panorama import Panorama
from terrell.sampling.spectral import SpectralPanorama, TemperaturePanorama
from terrell.sky.star_field import StarField
from terrell.sources import load_panorama

__all__ = [
    "FramePlan",
    "FilmJob",
    "FilmSources",
    "film_exposures",
    "film_sky",
    "frame_view",
    "measure_exposure",
    "smooth_exposures",
    "render_frame",
]


@dataclass(frozen=True)
class FramePlan:
    """Everything about frame ``index`` that does not need the renderer."""

    index: int
    tau_s: float
    t_s: float
    x_m: float
    beta: float
    gamma: float
    velocity: tuple[float, float, float]
    look_deg: tuple[float, float, float]
    exposure_ev: float | None  # None: measured (automatic exposure), see render_movie
    #: Recorded source: indices of the recorded frames around the camera and the second's weight.
    source: tuple[int, int, float] | None = None
    #: The rapidity η = artanh β (β and γ are tanh η and cosh η; η stays exact where β rounds to 1).
    rapidity: float = 0.0
    #: Unit direction of travel in the object frame.
    heading: tuple[float, float, float] = (0.0, 0.0, 1.0)

    @property
    def motion(self) -> Velocity:
        """The frame's velocity, exact at any rapidity (what the renderer is given)."""
        return Velocity(self.heading, self.rapidity)

    @property
    def doppler_range(self) -> tuple[float, float]:
        """Smallest and largest D the camera sees: γ(1 − β) = e^{−η} ahead, γ(1 + β) = e^{η} behind."""
        return self.motion.doppler_range


@dataclass(frozen=True)
class FilmJob:
    """What every frame of one film needs besides its plan (small and picklable: a farm sends it to
    its workers, which load the source themselves from ``scene``'s paths)."""

    scene: Scene
    #: The scene's view; each frame replaces the motion and the look (:func:`frame_view`).
    view: View
    size: tuple[int, int]
    encoding: Encoding
    tonemap: Tonemap
    #: The frames' path pattern (``%d`` = frame index): a sequence's own, or the MP4's frame cache.
    pattern: str
    #: Names the film's source and size (the scene hash): what a worker's source cache is keyed by.
    key: str


class FilmSources:
    """The film's source in one process: the panorama, loaded once, or the recording's frames.

    ``recording`` may be one already open (for its geometry); otherwise one is opened when needed.
    """

    def __init__(self, source, recording: Recording | None = None) -> None:
        self._source = source
        self._recording = recording
        self._owns_recording = False
        self._panorama: Panorama | SpectralPanorama | TemperaturePanorama | None = None
        # A farm worker may run tasks in several threads: one loads, or decodes, at a time.
        self._lock = threading.Lock()

    def panorama(self, index: int | None):
        """The panorama a frame sees: the scene's, or recorded panorama ``index``."""
        with self._lock:
            return self._panorama_locked(index)

    def _panorama_locked(self, index: int | None):
        if self._source.kind == SKY_ONLY:
            return None  # the sky on black: render_view composites the sky alone
        if not self._source.recorded:
            if self._panorama is None:
                # The renderer's own loader: a spectral EXR becomes a SpectralPanorama, anything else a Panorama.
                self._panorama = load_panorama(self._source.path)
            return self._panorama
        if index is None:
            raise ValueError("a frame of a recorded source needs the index of its recording, got None")
        if self._recording is None:
            self._recording = Recording(self._source)
            self._owns_recording = True
        return self._recording.panorama(index)

    def close(self) -> None:
        """Stop the decoders of a recording this object opened."""
        with self._lock:
            if self._owns_recording and self._recording is not None:
                self._recording.close()
                self._recording = None


def measure_exposure(job: FilmJob, sources: FilmSources, plan: FramePlan) -> float:
    """The automatic exposure (EV) measured on one frame, before smoothing (:func:`smooth_exposures`)."""
    seen = sources.panorama(plan.source[0] if plan.source is not None else None)
    width, height = job.size
    # The scene reader sets the method whenever the exposure is "auto", to one of the choices.
    method = cast(AutoExposure, job.scene.colour.auto_exposure)
    return auto_exposure_ev(seen, frame_view(job.view, plan), aspect=width / height, method=method,
                            sky=film_sky(job.scene.sky))  # fmt: skip


@functools.lru_cache(maxsize=2)
def film_sky(settings: SkySettings | None) -> Sky | None:
    """The :class:`~terrell.render.sky_composite.Sky` of a scene's ``[sky]`` (the catalogue read once per
    process), or None."""
    if settings is None or not (settings.stars or settings.cmb):
        return None  # nothing to add: the panorama in its own units, as without [sky]
    stars = StarField.hipparcos() if settings.stars else None
    rotation = None
    if settings.rotation is not None:
        yaw, pitch, roll = settings.rotation
        rotation = (math.degrees(yaw), math.degrees(pitch), math.degrees(roll))
    frame = cast(SkyFrame, settings.frame)  # one of the choices: the scene reader checked it
    return Sky(stars, settings.cmb, frame, rotation, settings.magnitude_limit, settings.panorama_radiance)


def film_exposures(
    scene: Scene, plans: list[FramePlan], measure: Callable[[list[FramePlan]], list[float]]
) -> list[float]:
    """Every frame's EV: the scene's fixed one, or ``measure``'s (unsmoothed, per frame: in this
    process or on a farm's workers) smoothed by :func:`smooth_exposures`."""
    if scene.colour.exposure_ev != "auto":
        return [float(scene.colour.exposure_ev)] * len(plans)
    return smooth_exposures(scene, measure(plans))


def smooth_exposures(scene: Scene, measured: list[float]) -> list[float]:
    """Each frame's EV from the measured ones, smoothed exponentially in proper time (from the start,
    so a resumed or distributed film computes the same exposures)."""
    smoothed: list[float] = []
    for value in measured:
        if not smoothed or not scene.colour.exposure_smoothing_s:
            smoothed.append(value)
            continue
        # EV_k = EV_{k−1} + (measured − EV_{k−1})·(1 − e^{−Δτ/T}): a camera's slow auto exposure.
        weight = 1.0 - math.exp(-scene.film.tau_step_s / scene.colour.exposure_smoothing_s)
        smoothed.append(smoothed[-1] + (value - smoothed[-1]) * weight)
    return smoothed


def render_frame(job: FilmJob, sources: FilmSources, plan: FramePlan, exposure_ev: float) -> tuple[int, str, str]:
    """Render one frame and write it atomically; returns its index, path and the sha256 of its file."""
    view = frame_view(job.view, plan)
    size, encoding = job.size, job.encoding
    image: np.ndarray  # linear float32, or sRGB uint8
    if plan.source is not None and plan.source[2] > 0.0:
        # Blend of the two recordings around the camera, in linear light, then the exposure and tone
        # map of a single frame.
        i, j, w = plan.source
        # The sky is in both and the blend is linear, so it is kept whole.
        sky = film_sky(job.scene.sky)
        first = render_view(sources.panorama(i), view, size=size, encoding="linear", sky=sky)
        second = render_view(sources.panorama(j), view, size=size, encoding="linear", sky=sky)
        mixed = np.ascontiguousarray((1.0 - w) * first + w * second, dtype=np.float32)
        if encoding == "linear":
            image = mixed * np.float32(2.0**exposure_ev)
        else:
            image = encode_srgb(mixed, exposure_ev=exposure_ev, tonemap=job.tonemap)
    else:
        seen = sources.panorama(plan.source[0] if plan.source is not None else None)
        image = render_view(
            seen,
            view,
            size=size,
            exposure_ev=exposure_ev,
            tonemap=job.tonemap,
            encoding=encoding,
            sky=film_sky(job.scene.sky),
        )
    path = Path(job.pattern % plan.index)
    _write_frame(path, image)
    return plan.index, str(path), _file_hash(path)


def frame_view(scene_view: View, plan: FramePlan) -> View:
    """The scene's view with a frame's velocity (direction and rapidity, exact) and look."""
    return dataclasses.replace(scene_view, beta=plan.motion, heading_deg=None, look_deg=plan.look_deg)


# --- private helpers --------------------------------------------------------------------------------


def _file_hash(path: Path) -> str:
    """sha256 (hex) of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_frame(path: Path, image: np.ndarray) -> None:
    """Write one frame atomically (a temporary name, then rename)."""
    if path.suffix == ".npy":
        with atomic_path(path) as temporary:
            with open(temporary, "wb") as handle:
                np.save(handle, image, allow_pickle=False)
        return
    write_image(path, image)

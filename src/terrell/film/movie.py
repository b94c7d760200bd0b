"""The batch film renderer: a scene file → frames of a relativistic flight → MP4 or a frame sequence.

The paper's *Off-Terdingen* films (Weiskopf, Kobras & Ruder 2000, §5.4): the camera's path is
sampled at equal steps of its proper time τ (what the moving camera records); each frame's speed
comes from the motion's closed-form kinematics (:mod:`terrell.physics.kinematics`, docs/design.md §5)
and the frame is the single-frame renderer's view (:func:`terrell.render`) with that velocity.

Guarantees a film maker relies on:

* **deterministic**: the same scene gives byte-identical frames (automatic exposure is smoothed
  over the whole film from the start, so a resumed run computes the same exposures);
* **resumable**: frames are written atomically (temporary name, then rename) and a state file next
  to them records the scene's hash; a rerun after a kill renders only the missing frames. An MP4 is
  encoded at the end from uncompressed frames kept in ``<name>.mp4.frames/`` (about 6 MiB a frame
  at 1080p; removed once the MP4 is written);
* **sidecar**: ``<output>.csv`` with ``frame,tau_s,t_s,x_m,beta,gamma,doppler_min,doppler_max``
  per frame (x_m: distance travelled in the object frame; D over the whole sphere);
* equirect MP4s carry the spherical-video metadata (:mod:`terrell.io.spherical_metadata`);
* footage recorded along a path (:mod:`terrell.film.recording`): each frame sees the recording at
  the camera's position (the nearest, or a blend of the two neighbours in linear light), and can
  travel along the path's tangent.

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, "Real-world relativity: image-based special relativistic
  visualization", IEEE Visualization 2000, §5.4.
- docs/design.md §5 (kinematics for films).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import TextIO, cast

import numpy as np

from terrell import options
from terrell.errors import InputError, OutputError
from terrell.film import farm
from terrell.film.frames import FilmJob, FilmSources, FramePlan, film_exposures, measure_exposure, render_frame
from terrell.film.recording import Recording
from terrell.film.scene import Scene, _given
from terrell.film.scene_file import load_scene
from terrell.io.atomic import atomic_path
from terrell.io.video import Mp4Writer
from terrell.options import (
    DEFAULT_BAND_NM,
    DEFAULT_FOV_DEG,
    Effects,
    FisheyeModel,
    Projection,
    Sampling,
    Spectrum,
    Tonemap,
)
from terrell.projections.camera import forward_vector, orientation_angles, orientation_matrix
from terrell.render.renderer import View

__all__ = ["FramePlan", "plan_frames", "render_movie", "SIDECAR_COLUMNS", "PREVIEW_SCALE"]

#: Columns of the sidecar CSV, in order.
SIDECAR_COLUMNS = ("frame", "tau_s", "t_s", "x_m", "beta", "gamma", "doppler_min", "doppler_max")
#: ``--preview`` renders at this fraction of the size (and without supersampling).
PREVIEW_SCALE = 0.25
#: x264 preset of the MP4 (see :func:`_encode`).
_X264_PRESET = "veryfast"
#: Name of the state file kept beside the frames (scene hash, size, count).
_STATE_NAME = ".terrell-movie.json"


def plan_frames(scene: Scene, recording: Recording | None = None) -> list[FramePlan]:
    """The kinematics of every frame: proper and coordinate time, distance, β, γ, velocity, the
    camera's absolute orientation (the look relative to the direction of travel) and, for a recorded
    source, the recorded frames at the camera's position."""
    # A scene read from a file was checked there; one built in code is checked here, before any frame.
    problem = scene.limit_problem()
    if problem is not None:
        raise InputError(problem)
    if scene.source.recorded and recording is None:
        # Its geometry only (no frame is decoded): nothing to close afterwards.
        recording = Recording(scene.source)
    motion = scene.motion.model()
    count = scene.film.frame_count
    tau = np.arange(count) * scene.film.tau_step_s
    state = motion.evaluate(tau)
    plans = []
    look = scene.camera.look
    for k in range(count):
        x = float(state.x_m[k])
        if scene.direction.kind == "path":
            if recording is None:
                raise ValueError(f'along = "path" needs a recorded source, got a {scene.source.kind!r} source')
            yaw, pitch = recording.tangent(x)
        else:
            yaw, pitch = _heading(scene, float(tau[k]))
        source = None
        if recording is not None:
            i, j, w = recording.locate(x)
            source = (i, j, w) if scene.source.select == "blend" else (recording.nearest(x),) * 2 + (0.0,)
        # Camera orientation = travel frame ∘ look relative to it.
        rotation = orientation_matrix(yaw, pitch, 0.0) @ orientation_matrix(look.yaw, look.pitch, look.roll)
        beta = float(state.beta[k])
        heading = forward_vector(yaw, pitch)
        velocity = beta * heading
        # A motion backwards along the heading is a motion forwards along its opposite.
        eta = float(state.rapidity[k])
        if eta < 0.0:
            heading, eta = -heading, -eta
        exposure = None if scene.colour.exposure_ev == "auto" else float(scene.colour.exposure_ev)
        plans.append(
            FramePlan(
                index=k,
                tau_s=float(tau[k]),
                t_s=float(state.t_s[k]),
                x_m=float(state.x_m[k]),
                beta=beta,
                gamma=float(state.gamma[k]),
                velocity=_vector(velocity),
                look_deg=_angles_deg(rotation),
                exposure_ev=exposure,
                source=source,
                rapidity=eta,
                heading=_vector(heading),
            )
        )
    return plans


def render_movie(
    scene: Scene | str | os.PathLike[str],
    *,
    output: str | os.PathLike[str] | None = None,
    preview: bool = False,
    progress: TextIO | None = None,
    client=None,
) -> Path:
    """Render a scene's film; returns the output path (the MP4, or the frame pattern's folder).

    Parameters
    ----------
    scene : Scene or path of a scene file
    output : path, optional
        Overrides ``[output] path`` (same format rules: ``.mp4``, a ``%d`` pattern of .png/.exr).
    preview : bool
        Render at :data:`PREVIEW_SCALE` of the size, into ``<name>-preview.<ext>``.
    progress : text stream, optional
        Where the progress bar goes (default: stderr).
    client : distributed.Client, optional
        Render the frames on this Dask cluster (:mod:`terrell.film.farm`): its workers read the
        scene's files and write the frames at the same paths as this process, so both must be on
        storage every worker sees. Default: in this process. The frames are the same bytes either way.
    """
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    stream = sys.stderr if progress is None else progress
    fmt, target = _output(scene, output, preview)
    width, height = _size(scene, preview)
    # The plans need the recording's geometry only (no frame decoded): its decoders stop with the film.
    with Recording(scene.source) if scene.source.recorded else contextlib.nullcontext() as recording:
        plans = plan_frames(scene, recording)
        frames_dir, pattern = _frame_location(fmt, target)
        scene_hash = scene.scene_hash()
        job = FilmJob(
            scene=scene,
            view=_scene_view(scene, preview),
            size=(width, height),
            encoding="linear" if fmt == "exr" else "srgb",
            # One of the choices (the scene reader checked it).
            tonemap=cast(Tonemap, scene.colour.tonemap or options.tonemap.default),
            pattern=str(Path(pattern).absolute()),  # workers may run elsewhere
            key=f"{scene_hash}-{width}x{height}{'-preview' if preview else ''}",
        )
        _write_sidecar(_sidecar_path(fmt, target), plans)
        key = {"scene": scene_hash, "size": [width, height], "frames": len(plans), "preview": preview, "format": fmt}
        done, hashes = _resume_state(frames_dir, key)
        todo = [plan for plan in plans if not (plan.index in done and Path(job.pattern % plan.index).is_file())]
        done.difference_update(plan.index for plan in todo)
        tracker = _Tracker(stream, frames_dir, key, done, hashes, len(plans))
        try:
            if client is not None:
                farm.render_frames(client, job, plans, todo, tracker)
            else:
                # In this process: the source loaded once (or the recording, decoded forwards).
                sources = FilmSources(scene.source, recording)
                exposures = film_exposures(
                    scene, plans, lambda runs: [measure_exposure(job, sources, plan) for plan in runs]
                )
                for plan in todo:
                    tracker.finished(*render_frame(job, sources, plan, exposures[plan.index]))
        except BaseException:
            # The error's own line (the CLI's) starts on a line of its own, after the bar.
            tracker.end_line()
            raise
        if fmt != "mp4":
            _finish_progress(stream)
            return frames_dir
        _encode(scene, pattern, len(plans), target, width, height)
        shutil.rmtree(frames_dir, ignore_errors=True)
        _finish_progress(stream)
        return target


def _heading(scene: Scene, tau: float) -> tuple[float, float]:
    """Direction of travel (yaw, pitch) in radians at proper time ``tau``."""
    d = scene.direction
    if d.kind == "heading":
        return d.yaw or 0.0, d.pitch or 0.0
    # Keyframes: linear in τ, held after the last (np.interp holds both ends).
    tau_s = _given(d.tau_s, "tau_s", d.kind)
    yaws, pitches = _given(d.yaws, "yaws", d.kind), _given(d.pitches, "pitches", d.kind)
    return float(np.interp(tau, tau_s, yaws)), float(np.interp(tau, tau_s, pitches))


def _vector(v: np.ndarray) -> tuple[float, float, float]:
    """A 3-vector as a tuple of floats."""
    x, y, z = (float(c) for c in v)
    return x, y, z


def _angles_deg(rotation: np.ndarray) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in degrees of a camera rotation R = R_y(ψ)·R_x(−θ)·R_z(−roll)."""
    return tuple(math.degrees(a) for a in orientation_angles(rotation))  # type: ignore[return-value]


def _scene_view(scene: Scene, preview: bool) -> View:
    """The scene's camera and colour as a :class:`View` (the motion and look are each frame's)."""
    camera, colour = scene.camera, scene.colour
    # Every choice is one of its values (the scene reader checked them): the casts only name their types.
    return View(
        projection=cast(Projection, camera.projection),
        fov_deg=math.degrees(camera.fov) if camera.fov is not None else DEFAULT_FOV_DEG,
        fisheye_model=cast(FisheyeModel, camera.fisheye_model or options.fisheye_model.default),
        effects=cast(Effects, colour.effects),
        spectrum=cast(Spectrum, colour.spectrum or options.spectrum.default),
        band_nm=colour.band_nm or DEFAULT_BAND_NM,
        sampling=cast(Sampling, camera.sampling),
        supersample=1 if preview else camera.supersample,
    )


def _output(scene: Scene, output, preview: bool) -> tuple[str, Path]:
    fmt, path = scene.output.format, scene.output.path
    if output is not None:
        path = Path(output)
        suffix = path.suffix.lower()
        if suffix == ".mp4":
            fmt = "mp4"
        elif suffix in (".png", ".exr") and "%" in path.name:
            fmt = suffix[1:]
        else:
            raise InputError(f"output must be a .mp4 file or a %d pattern of .png/.exr frames, got '{path}'")
    if preview:
        path = path.with_name(path.stem + "-preview" + path.suffix)
    return fmt, path


def _size(scene: Scene, preview: bool) -> tuple[int, int]:
    width, height = scene.camera.size
    if not preview:
        return width, height
    # Even sides (H.264) of at least 2 pixels.
    return max(2, 2 * round(width * PREVIEW_SCALE / 2)), max(2, 2 * round(height * PREVIEW_SCALE / 2))


def _frame_location(fmt: str, target: Path) -> tuple[Path, Path]:
    if fmt == "mp4":
        # Uncompressed frames (.npy, 6 MiB at 1080p): PNG compression would cost a third of the
        # render time, and the cache is deleted once the MP4 is written.
        folder = target.with_name(target.name + ".frames")
        pattern = folder / "frame-%06d.npy"
    else:
        folder = target.parent
        pattern = target
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"cannot create '{folder}': {error.strerror or error}") from None
    return folder, pattern


def _sidecar_path(fmt: str, target: Path) -> Path:
    if fmt == "mp4":
        return target.with_suffix(".csv")
    stem = target.name.split("%", 1)[0].rstrip("-_.") or "frames"
    return target.parent / f"{stem}.csv"


def _write_sidecar(path: Path, plans: list[FramePlan]) -> None:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(SIDECAR_COLUMNS)
    for p in plans:
        low, high = p.doppler_range
        writer.writerow([p.index, *(repr(float(v)) for v in (p.tau_s, p.t_s, p.x_m, p.beta, p.gamma, low, high))])
    with atomic_path(path) as temporary:
        Path(temporary).write_text(buffer.getvalue(), encoding="utf-8")


def _resume_state(folder: Path, key: dict) -> tuple[set[int], dict[int, str]]:
    """The frames already rendered for this very scene and size, and their files' hashes (none if
    the state differs)."""
    try:
        state = json.loads((folder / _STATE_NAME).read_text(encoding="utf-8"))
        if state.get("key") != key:
            return set(), {}
        return {int(k) for k in state.get("done", [])}, {int(k): str(v) for k, v in state.get("sha256", {}).items()}
    except (OSError, ValueError, TypeError, AttributeError):
        return set(), {}


def _save_state(folder: Path, key: dict, done: set[int], hashes: dict[int, str]) -> None:
    state = {"key": key, "done": sorted(done), "sha256": {str(k): hashes[k] for k in sorted(hashes) if k in done}}
    with atomic_path(folder / _STATE_NAME) as temporary:
        Path(temporary).write_text(json.dumps(state), encoding="utf-8")


class _Tracker:
    """The film's progress where it is run: the state file (frames done and their hashes, saved after
    each frame) and the progress bar."""

    def __init__(
        self, stream: TextIO, folder: Path, key: dict, done: set[int], hashes: dict[int, str], total: int
    ) -> None:
        self.stream, self.folder, self.key, self.done, self.hashes, self.total = (
            stream,
            folder,
            key,
            done,
            hashes,
            total,
        )
        self.rendered = 0
        self.started = time.perf_counter()
        self.workers: int | None = None
        self.line_open = False

    def finished(self, index: int, path: str, sha256: str) -> None:
        """Frame ``index`` is written (at ``path``, with this hash): record it and move the bar."""
        self.done.add(index)
        self.hashes[index] = sha256
        _save_state(self.folder, self.key, self.done, self.hashes)
        self.rendered += 1
        self.show()

    def show(self) -> None:
        _progress(
            self.stream, len(self.done), self.total, self.rendered, time.perf_counter() - self.started, self.workers
        )
        self.line_open = True

    def end_line(self) -> None:
        """End the progress line, if one was written."""
        if self.line_open:
            _finish_progress(self.stream)
            self.line_open = False


def _encode(scene: Scene, pattern: Path, count: int, target: Path, width: int, height: int) -> None:
    """The cached frames → H.264 MP4 (atomic; 360° metadata for equirect films)."""
    spherical = scene.camera.projection == "equirect"
    crf = scene.output.crf if scene.output.crf is not None else 18
    # crf sets the quality; x264's "veryfast" encodes these detailed frames ~3× faster than
    # "medium" (17 vs 6 frames/s at 1080p on 2 cores) at the same quality and no larger files.
    with Mp4Writer(
        target, fps=scene.film.fps, size=(width, height), crf=crf, preset=_X264_PRESET, spherical=spherical
    ) as writer:
        for k in range(count):
            path = Path(str(pattern) % k)
            try:
                frame = np.load(path, allow_pickle=False)
            except (OSError, ValueError) as error:
                raise OutputError(f"cannot read back frame '{path}': {error}") from None
            writer.write(np.ascontiguousarray(frame))


def _progress(stream: TextIO, done: int, total: int, rendered: int, elapsed: float, workers: int | None = None) -> None:
    rate = rendered / elapsed if elapsed > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else float("nan")
    bar = "#" * round(30 * done / total)
    eta_text = f"{int(eta // 60):d}:{int(eta % 60):02d}" if math.isfinite(eta) else "--:--"
    farm = "" if workers is None else f"  {workers} worker{'s' if workers != 1 else ''}"
    stream.write(f"\r[{bar:<30}] frame {done}/{total}  {rate:.2f} frames/s  ETA {eta_text}{farm}")
    stream.flush()


def _finish_progress(stream: TextIO) -> None:
    stream.write("\n")
    stream.flush()

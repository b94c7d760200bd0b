"""The film scene file: a TOML description of a relativistic flight, parsed into frozen dataclasses.

The format's reference is ``docs/scene-format.md``. In short::

    [source]     exactly one of panorama | frames | video | rig; for frames/video/rig: speed_m_s | positions_csv
    [motion]     kind = "uniform" | "accelerate" | "keyframes"; speed_of_light_m_s
    [direction]  heading_deg | along = "path" | heading_keyframes          (optional table)
    [camera]     projection, fov_deg, size, look_deg (relative to travel), … (optional table)
    [colour]     effects, spectrum, exposure_ev (or "auto"), tonemap, …     (optional table)
    [film]       duration_s (proper time), fps
    [output]     path (.mp4, a %d pattern or a folder), format, crf

Rules: every key is checked (type, range, and whether it is used at all: a key the scene would
ignore is an error, as is an unknown one); every error is one :class:`~terrell.errors.InputError`
line ``'<file>': [table.key] expected …, got …``. Values inside are typed and in SI units, angles in
radians (the file says degrees, in ``_deg`` keys), paths absolute (resolved against the scene file's
folder). Only the positions CSV is read at parse time (small, and its errors are best reported with
the scene's); every other file is opened by whoever renders the scene.

:meth:`Scene.to_dict` gives the canonical mapping (every applicable key spelled out, angles in the
file's degrees) that :func:`parse_scene` turns back into an equal scene, and :meth:`Scene.scene_hash`
the sha256 of its canonical JSON (with the positions' content), for sidecars and resuming.
"""

from __future__ import annotations

import csv
import difflib
import hashlib
import json
import math
import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from terrell.constants import CMF_RANGE_NM, SPEED_OF_LIGHT_M_S
from terrell.colour.dominant_wavelength import DEFAULT_BAND_NM
from terrell.errors import InputError
from terrell.projections.camera import FISHEYE_MODELS, PROJECTIONS
from terrell.render import AUTO_EXPOSURES, EFFECTS, SAMPLINGS, SPECTRA, TONEMAPS
from terrell.render.renderer import MAX_EXPOSURE_EV, MAX_OUTPUT_SIDE

__all__ = [
    "SCENE_FORMAT_VERSION",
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
]

#: The speed of light in vacuum (m/s, exact): the default of ``[motion] speed_of_light_m_s``.
#: Part of :meth:`Scene.scene_hash`: bump it when the meaning of a scene changes, so old sidecars
#: no longer match.
SCENE_FORMAT_VERSION = 1
#: Longest film, and longest time span of any other time key (proper time, s): one day.
MAX_DURATION_S = 86_400.0
#: Highest frame rate (per second) of the film and of a recorded source.
MAX_FPS = 240.0
#: Most keyframes in one list (a guard against a runaway generator).
MAX_KEYFRAMES = 100_000

SOURCE_KINDS = ("panorama", "frames", "video", "rig")
MOTION_KINDS = ("uniform", "accelerate", "keyframes")
SELECTS = ("nearest", "blend")
OUTPUT_FORMATS = ("mp4", "png", "exr")
POSITION_COLUMNS = ("frame", "x_m", "y_m", "z_m")
#: Frame files written into an output folder given without a pattern.
DEFAULT_FRAME_NAME = "frame-%06d"

_TABLES: dict[str, tuple[str, ...]] = {
    "source": ("panorama", "frames", "video", "rig", "first", "last", "recorded_fps", "speed_m_s", "positions_csv", "select"),
    "motion": (
        "kind",
        "beta",
        "proper_acceleration_m_s2",
        "reach_beta",
        "in_proper_time_s",
        "cruise_beta",
        "tau_s",
        "speed_of_light_m_s",
    ),
    "direction": ("heading_deg", "along", "heading_keyframes"),
    "camera": ("projection", "fov_deg", "size", "look_deg", "fisheye_model", "sampling", "supersample"),
    "colour": ("effects", "spectrum", "band_nm", "exposure_ev", "auto_exposure", "exposure_smoothing_s", "tonemap"),
    "film": ("duration_s", "fps"),
    "output": ("path", "format", "crf"),
}
_REQUIRED_TABLES = ("source", "motion", "film", "output")
_HEADING_KEYFRAME_KEYS = ("tau_s", "yaw_deg", "pitch_deg")
# One integer conversion of printf: %d, %4d, %04d (what ffmpeg's image2 pattern accepts).
_PRINTF_INT = re.compile(r"%0?\d*d")


# ---------------------------------------------------------------------------------------------------
# The scene
# ---------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Source:
    """Where the plenoptic function comes from.

    ``kind`` ``"panorama"``: one static panorama at ``path`` (any input :func:`terrell.render`
    takes: an image, linear or spectral EXR, ``.hdr`` or a cube-face folder); every recorded-path
    field is None. ``"frames"``: ``path`` is a printf pattern (``…/frame-%04d.jpg``) of panoramas
    numbered ``first`` … ``last`` (None: up to the first missing file). ``"video"``: ``path`` is an
    equirectangular 360° video, frames counted from 0. ``"rig"``: ``path`` is a camera rig file
    (:mod:`terrell.stitch.rig`) of synchronised videos, each instant stitched into the panorama
    recorded there; frames counted from 0 like a video's.

    Positions of a recorded source: either ``speed_m_s`` (a constant recording speed; frame n lies
    ``speed_m_s·(n − first)/recorded_fps`` metres along the path, ``recorded_fps`` None for a video
    = its own frame rate) or ``positions`` read from ``positions_csv``: (frame, x, y, z) in metres
    in the world frame (y up, z = yaw 0 of the panoramas), frames strictly increasing — only the
    listed frames are used. ``select``: the recording at the camera's position, ``"nearest"`` or
    ``"blend"`` of the two nearest.
    """

    kind: str
    path: Path
    first: int | None = None
    last: int | None = None
    recorded_fps: float | None = None
    speed_m_s: float | None = None
    positions_csv: Path | None = None
    positions: tuple[tuple[int, float, float, float], ...] | None = None
    select: str | None = None

    @property
    def recorded(self) -> bool:
        """Whether the source is panoramas recorded along a path (frames, video or rig)."""
        return self.kind != "panorama"

    def frame_path(self, number: int) -> Path:
        """The file of frame ``number`` of a ``"frames"`` source."""
        if self.kind != "frames":
            raise ValueError(f"frame_path is for a frames source, this one is {self.kind!r}")
        return Path(str(self.path) % number)


@dataclass(frozen=True)
class MotionSettings:
    """The observer's speed over its proper time τ (the numbers for ``terrell.physics.kinematics``).

    ``kind`` ``"uniform"``: ``beta``. ``"accelerate"``: constant ``proper_acceleration_m_s2`` from
    rest (hyperbolic motion), up to ``cruise_beta`` (None: no limit) and uniform from then on.
    ``"keyframes"``: ``betas`` at proper times ``tau_s`` (from 0, strictly increasing). Fields of
    the other kinds are None.
    """

    kind: str
    speed_of_light_m_s: float = SPEED_OF_LIGHT_M_S
    beta: float | None = None
    proper_acceleration_m_s2: float | None = None
    cruise_beta: float | None = None
    tau_s: tuple[float, ...] | None = None
    betas: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Direction:
    """The direction of travel in the object frame (radians; yaw about +y, pitch up, docs/design.md §1).

    ``kind`` ``"heading"``: fixed (``yaw``, ``pitch``). ``"path"``: the recorded path's tangent at the
    camera's position. ``"keyframes"``: ``yaws`` and ``pitches`` at proper times ``tau_s``, linear in
    between (yaw as written: 350° → 370° turns 20° right), held after the last.
    """

    kind: str = "heading"
    yaw: float | None = 0.0
    pitch: float | None = 0.0
    tau_s: tuple[float, ...] | None = None
    yaws: tuple[float, ...] | None = None
    pitches: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Look:
    """Camera orientation relative to the direction of travel (radians): (0, 0, 0) looks ahead,
    yaw π looks back. Roll's sign as in :mod:`terrell.projections.camera`."""

    yaw: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0


@dataclass(frozen=True)
class Camera:
    """Projection, horizontal field of view ``fov`` (radians; None for equirect), ``size`` = (w, h),
    ``look`` relative to travel, ``fisheye_model`` (None unless fisheye), sampling, supersample."""

    projection: str = "perspective"
    fov: float | None = math.radians(90.0)
    size: tuple[int, int] = (1920, 1080)
    look: Look = Look()
    fisheye_model: str | None = None
    sampling: str = "anisotropic"
    supersample: int = 1


@dataclass(frozen=True)
class Colour:
    """Effects and colour pipeline. ``spectrum`` is None unless the effects shift colour, ``band_nm``
    None unless that spectrum is dominant-wavelength; ``exposure_ev`` a number or ``"auto"`` (then
    ``auto_exposure`` and ``exposure_smoothing_s``, the time constant in proper time of the
    exponential smoothing of the measured EV, 0 = none; both None for a fixed exposure);
    ``tonemap`` None for EXR output (linear, not tone-mapped)."""

    effects: str = "geometry"
    spectrum: str | None = None
    band_nm: tuple[float, float] | None = None
    exposure_ev: float | str = 0.0
    auto_exposure: str | None = None
    exposure_smoothing_s: float | None = None
    tonemap: str | None = "clip"


@dataclass(frozen=True)
class Film:
    """``duration_s`` of proper time, sampled at ``fps``: frames at τ = i/fps while τ < duration."""

    duration_s: float
    fps: float = 30.0

    @property
    def frame_count(self) -> int:
        """Number of frames: every i ≥ 0 with i/fps < duration_s (at least 1)."""
        return max(1, math.ceil(self.duration_s * self.fps - 1e-9))

    def frame_tau_s(self, index: int) -> float:
        """Proper time of frame ``index`` (seconds)."""
        return index / self.fps


@dataclass(frozen=True)
class Output:
    """``format`` ``"mp4"``: H.264 file ``path``, quality ``crf`` (0–51). ``"png"``/``"exr"``: ``path`` is
    a printf pattern of the frame files (frame numbers from 0); ``crf`` None."""

    format: str
    path: Path
    crf: int | None = None

    def frame_path(self, index: int) -> Path:
        """The file of frame ``index`` of a frame sequence."""
        if self.format == "mp4":
            raise ValueError("frame_path is for a frame sequence; this output is an MP4 file")
        return Path(str(self.path) % index)


@dataclass(frozen=True)
class Scene:
    """A validated film scene (see :func:`load_scene`)."""

    source: Source
    motion: MotionSettings
    direction: Direction
    camera: Camera
    colour: Colour
    film: Film
    output: Output

    @property
    def speed_of_light_m_s(self) -> float:
        return self.motion.speed_of_light_m_s

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The canonical mapping of this scene: the file's tables and keys, every applicable key
        spelled out (defaults included), paths absolute, only TOML/JSON types.
        ``parse_scene(scene.to_dict(), anywhere) == scene``."""
        return _to_dict(self)

    def to_json(self) -> str:
        """Canonical JSON of :meth:`to_dict` (sorted keys, no spaces)."""
        return json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)

    def scene_hash(self) -> str:
        """sha256 (hex) of the canonical JSON of the scene, the positions' content and the format
        version: equal for equal scenes, across runs and machines (paths are absolute, so moving
        the files changes it)."""
        payload = {"format": SCENE_FORMAT_VERSION, "scene": self.to_dict()}
        if self.source.positions is not None:
            payload["positions"] = [list(p) for p in self.source.positions]
        text = json.dumps(payload, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---------------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------------


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene file (TOML). Relative paths in it are relative to its folder.

    Raises :class:`~terrell.errors.InputError` (one line naming the file and the key) for a file that
    cannot be read, a TOML syntax error (with its line) or any invalid value.
    """
    path = Path(path)
    label = str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"'{label}': cannot read the scene file ({exc.strerror or exc})") from None
    try:
        mapping = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"'{label}': not a TOML file: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(_one_line(f"'{label}': TOML syntax error: {exc}")) from None
    return parse_scene(mapping, _absolute(path.parent), name=label)


def parse_scene(mapping: Mapping[str, Any], base_dir: str | os.PathLike[str], *, name: str | None = None) -> Scene:
    """Validate a scene given as a mapping (what ``tomllib`` returns, or :meth:`Scene.to_dict`).

    ``base_dir``: the folder relative paths are resolved against (the scene file's). ``name``: what
    the error messages call the scene (default ``<scene>``).
    """
    label = name if name is not None else "<scene>"
    base = _absolute(Path(base_dir))
    if not isinstance(mapping, Mapping):
        raise InputError(f"'{label}': expected a table of tables, got {_show(mapping)}")
    for table, value in mapping.items():
        if table not in _TABLES:
            raise InputError(_one_line(f"'{label}': [{table}] {_unknown('table', table, tuple(_TABLES))}"))
        if not isinstance(value, Mapping):
            raise InputError(_one_line(f"'{label}': [{table}] expected a table ([{table}] with keys), got {_show(value)}"))
    for table in _REQUIRED_TABLES:
        if table not in mapping:
            raise InputError(f"'{label}': [{table}] expected a table [{table}] (required), got nothing")

    def reader(table: str) -> _Reader:
        return _Reader(label, table, mapping.get(table, {}), _TABLES[table])

    source = _parse_source(reader("source"), base)
    motion = _parse_motion(reader("motion"))
    direction = _parse_direction(reader("direction"), source)
    output = _parse_output(reader("output"), base)
    camera = _parse_camera(reader("camera"), output)
    colour = _parse_colour(reader("colour"), output)
    film = _parse_film(reader("film"))
    return Scene(source, motion, direction, camera, colour, film, output)


# ---------------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------------


def _parse_source(r: _Reader, base: Path) -> Source:
    given = [k for k in SOURCE_KINDS if r.has(k)]
    if not given:
        r.fail(None, "expected one of panorama, frames, video or rig, got none")
    if len(given) > 1:
        r.fail(given[1], f"expected one of panorama, frames, video or rig, got both {given[0]} and {given[1]}")
    kind = given[0]
    recorded_keys = ("first", "last", "recorded_fps", "speed_m_s", "positions_csv", "select")
    if kind == "panorama":
        r.unused(recorded_keys, "is only for a recorded source (frames, video or rig), not a panorama")
        path = r.path("panorama", base, "a panorama file or cube-face folder")
        r.finish()
        return Source("panorama", path)

    if kind == "frames":
        pattern = r.string("frames", "a printf pattern of numbered panoramas such as \"walk/frame-%04d.jpg\"")
        _check_pattern(r, "frames", pattern, "a file pattern with one %d (or %04d …) for the frame number")
        path = _resolve(pattern, base)
    elif kind == "video":
        path = r.path("video", base, "an equirectangular 360° video file")
    else:
        path = r.path("rig", base, "a camera rig file (.toml) of synchronised videos")

    has_speed, has_csv = r.has("speed_m_s"), r.has("positions_csv")
    if has_speed == has_csv:
        got = "both speed_m_s and positions_csv" if has_speed else "neither"
        r.fail("speed_m_s" if has_speed else None, f"expected one of speed_m_s or positions_csv for a recorded source, got {got}")

    first = last = recorded_fps = speed = csv_path = positions = None
    if has_speed:
        speed = r.number("speed_m_s", 0.0, math.inf, lo_open=True, unit=" m/s")
        if kind == "frames":
            first = r.integer("first", 0, 10**9, default=0)
            if r.has("last"):
                last = r.integer("last", first, 10**9)
            recorded_fps = r.number("recorded_fps", 0.0, MAX_FPS, lo_open=True, unit=" frames/s", required_why="with speed_m_s and frames")
        else:
            r.unused(("first", "last"), f"is only for a frames source (a {kind}'s frames count from 0)")
            if r.has("recorded_fps"):
                recorded_fps = r.number("recorded_fps", 0.0, MAX_FPS, lo_open=True, unit=" frames/s")
    else:
        r.unused(("first", "last"), "is not used with positions_csv (its frame column lists the frames)")
        r.unused(("recorded_fps",), "is only for speed_m_s (positions_csv gives every frame's position)")
        csv_path = r.path("positions_csv", base, "a CSV file with columns frame,x_m,y_m,z_m")
        positions = _read_positions(r, "positions_csv", csv_path)
    select = r.choice("select", SELECTS, default="nearest")
    r.finish()
    return Source(kind, path, first, last, recorded_fps, speed, csv_path, positions, select)


def _parse_motion(r: _Reader) -> MotionSettings:
    kind = r.choice("kind", MOTION_KINDS)
    c = r.number("speed_of_light_m_s", 0.0, math.inf, lo_open=True, unit=" m/s", default=SPEED_OF_LIGHT_M_S)
    if kind == "uniform":
        r.unused(("proper_acceleration_m_s2", "reach_beta", "in_proper_time_s", "cruise_beta"), 'is only for kind = "accelerate"')
        r.unused(("tau_s",), 'is only for kind = "keyframes"')
        beta = r.number("beta", 0.0, 1.0, hi_open=True, what="a speed β (units of c)")
        r.finish()
        return MotionSettings("uniform", c, beta=beta)
    if kind == "keyframes":
        r.unused(("proper_acceleration_m_s2", "reach_beta", "in_proper_time_s", "cruise_beta"), 'is only for kind = "accelerate"')
        tau = _keyframe_times(r, "tau_s")
        betas = r.number_list("beta", len(tau), 0.0, 1.0, hi_open=True, what="speeds β (units of c)", count_why="one per tau_s")
        r.finish()
        return MotionSettings("keyframes", c, tau_s=tau, betas=betas)

    r.unused(("beta",), 'is only for kind = "uniform" or "keyframes" (use cruise_beta or reach_beta)')
    r.unused(("tau_s",), 'is only for kind = "keyframes"')
    has_alpha = r.has("proper_acceleration_m_s2")
    has_reach = r.has("reach_beta") or r.has("in_proper_time_s")
    if has_alpha == has_reach:
        if has_alpha:
            other = "reach_beta" if r.has("reach_beta") else "in_proper_time_s"
            r.fail(
                other,
                f"expected proper_acceleration_m_s2 or reach_beta with in_proper_time_s, got both proper_acceleration_m_s2 and {other}",
            )
        r.fail(None, 'expected proper_acceleration_m_s2, or reach_beta with in_proper_time_s, for kind = "accelerate", got neither')
    if has_alpha:
        alpha = r.number("proper_acceleration_m_s2", 0.0, math.inf, lo_open=True, unit=" m/s²")
        reach = None
    else:
        reach = r.number(
            "reach_beta", 0.0, 1.0, lo_open=True, hi_open=True, what="a speed β (units of c)", required_why="with in_proper_time_s"
        )
        seconds = r.number("in_proper_time_s", 0.0, MAX_DURATION_S, lo_open=True, unit=" s", required_why="with reach_beta")
        alpha = c * math.atanh(reach) / seconds  # β = tanh(ατ/c)
    cruise = None
    if r.has("cruise_beta"):
        low = 0.0 if reach is None else reach
        what = "a speed β (units of c)" + ("" if reach is None else " ≥ reach_beta")
        cruise = r.number("cruise_beta", low, 1.0, lo_open=reach is None, hi_open=True, what=what)
    r.finish()
    return MotionSettings("accelerate", c, proper_acceleration_m_s2=alpha, cruise_beta=cruise)


def _parse_direction(r: _Reader, source: Source) -> Direction:
    given = [k for k in ("heading_deg", "along", "heading_keyframes") if r.has(k)]
    if len(given) > 1:
        r.fail(given[1], f"expected one of heading_deg, along or heading_keyframes, got both {given[0]} and {given[1]}")
    kind = given[0] if given else "heading_deg"
    if kind == "heading_deg":
        yaw, pitch = r.angles("heading_deg", 2, default=(0.0, 0.0))
        r.finish()
        return Direction("heading", yaw, pitch)
    if kind == "along":
        r.choice("along", ("path",))
        if not source.recorded:
            r.fail("along", 'expected a recorded source (frames, video or rig) for along = "path", got a single panorama')
        if source.positions is None:
            r.fail(
                "along",
                'expected positions_csv in [source] for along = "path" (with speed_m_s the path\'s shape is unknown: '
                "give heading_deg, the walking direction in the panoramas), got speed_m_s",
            )
        r.finish()
        return Direction("path", None, None)
    sub = _Reader(r.label, f"{r.table}.heading_keyframes", r.raw("heading_keyframes"), _HEADING_KEYFRAME_KEYS)
    tau = _keyframe_times(sub, "tau_s")
    yaws = sub.number_list("yaw_deg", len(tau), -math.inf, math.inf, what="yaw angles in degrees", count_why="one per tau_s")
    pitches = sub.number_list(
        "pitch_deg", len(tau), -90.0, 90.0, what="pitch angles in degrees", count_why="one per tau_s", default=(0.0,) * len(tau)
    )
    sub.finish()
    r.finish()
    return Direction("keyframes", None, None, tau, tuple(map(math.radians, yaws)), tuple(map(math.radians, pitches)))


def _parse_camera(r: _Reader, output: Output) -> Camera:
    projection = r.choice("projection", PROJECTIONS, default="perspective")
    fov = fisheye_model = None
    if projection == "equirect":
        r.unused(("fov_deg",), 'is not used with projection = "equirect" (it shows the whole sphere)')
    elif projection == "perspective":
        fov = math.radians(r.number("fov_deg", 0.0, 180.0, lo_open=True, hi_open=True, unit="°", default=90.0))
    else:
        fov = math.radians(r.number("fov_deg", 0.0, 360.0, lo_open=True, unit="°", default=180.0))
    if projection == "fisheye":
        fisheye_model = r.choice("fisheye_model", FISHEYE_MODELS, default=FISHEYE_MODELS[0])
    else:
        r.unused(("fisheye_model",), 'is only for projection = "fisheye"')
    size = r.size("size", default=(1920, 1080), even=output.format == "mp4")
    yaw, pitch, roll = r.angles("look_deg", 3, default=(0.0, 0.0, 0.0))
    sampling = r.choice("sampling", SAMPLINGS, default="anisotropic")
    supersample = r.integer("supersample", 1, 16, default=1)
    r.finish()
    return Camera(projection, fov, size, Look(yaw, pitch, roll), fisheye_model, sampling, supersample)


def _parse_colour(r: _Reader, output: Output) -> Colour:
    effects = r.choice("effects", EFFECTS, default="geometry")
    spectrum = band = None
    if effects in ("doppler", "full"):
        spectrum = r.choice("spectrum", SPECTRA, default="dominant-wavelength")
        if spectrum == "dominant-wavelength":
            band = r.band("band_nm", default=DEFAULT_BAND_NM)
        else:
            r.unused(("band_nm",), 'is only for spectrum = "dominant-wavelength"')
    else:
        r.unused(("spectrum", "band_nm"), 'is only for effects = "doppler" or "full" (the ones that shift colour)')
    exposure: float | str
    auto = smoothing = None
    if r.has("exposure_ev") and isinstance(r.peek("exposure_ev"), str):
        exposure = r.choice("exposure_ev", ("auto",), what='a number of stops or "auto"')
        auto = r.choice("auto_exposure", AUTO_EXPOSURES, default="log-average")
        smoothing = r.number("exposure_smoothing_s", 0.0, MAX_DURATION_S, unit=" s", default=1.0)
    else:
        exposure = r.number("exposure_ev", -MAX_EXPOSURE_EV, MAX_EXPOSURE_EV, what='a number of stops (or "auto")', default=0.0)
        r.unused(("auto_exposure", "exposure_smoothing_s"), 'is only for exposure_ev = "auto"')
    if output.format == "exr":
        r.unused(("tonemap",), "is not used with EXR output (linear, not tone-mapped)")
        tonemap = None
    else:
        tonemap = r.choice("tonemap", TONEMAPS, default="clip")
    r.finish()
    return Colour(effects, spectrum, band, exposure, auto, smoothing, tonemap)


def _parse_film(r: _Reader) -> Film:
    duration = r.number("duration_s", 0.0, MAX_DURATION_S, lo_open=True, unit=" s of proper time")
    fps = r.number("fps", 0.0, MAX_FPS, lo_open=True, unit=" frames/s", default=30.0)
    r.finish()
    return Film(duration, fps)


def _parse_output(r: _Reader, base: Path) -> Output:
    text = r.string("path", 'an output: a ".mp4" file, a frame pattern such as "frames/f-%05d.png" or a folder')
    fmt = r.choice("format", OUTPUT_FORMATS, default=None) if r.has("format") else None
    suffix = Path(text).suffix.lower().lstrip(".")
    is_folder = text.endswith(("/", os.sep)) or not suffix
    if _PRINTF_INT.search(text.replace("%%", "")):
        _check_pattern(r, "path", text, "a frame pattern with one %d (or %05d …) for the frame number")
        if suffix not in ("png", "exr"):
            r.fail("path", f'expected a frame pattern ending in ".png" or ".exr", got {_show(text)}')
        if fmt is not None and fmt != suffix:
            r.fail("format", f'expected "{suffix}" (what path ends in) or no format, got {_show(fmt)}')
        fmt, path = suffix, _resolve(text, base)
    elif is_folder:
        if fmt == "mp4":
            r.fail("path", f'expected a file ending in ".mp4" for format = "mp4", got {_show(text)}')
        fmt = fmt or "png"
        path = _resolve(text, base) / f"{DEFAULT_FRAME_NAME}.{fmt}"
    elif suffix == "mp4":
        if fmt is not None and fmt != "mp4":
            r.fail("format", f'expected "mp4" (what path ends in) or no format, got {_show(fmt)}')
        fmt, path = "mp4", _resolve(text, base)
    elif suffix in ("png", "exr"):
        example = f"{Path(text).stem}-%05d.{suffix}"
        r.fail("path", f'expected a frame pattern with %d (e.g. "{example}") or a folder for a frame sequence, got {_show(text)}')
    else:
        r.fail("path", f'expected a ".mp4" file, a ".png"/".exr" frame pattern or a folder, got {_show(text)}')
    crf = None
    if fmt == "mp4":
        crf = r.integer("crf", 0, 51, default=18)
    else:
        r.unused(("crf",), "is only for MP4 output")
    r.finish()
    return Output(fmt, path, crf)


# ---------------------------------------------------------------------------------------------------
# Values
# ---------------------------------------------------------------------------------------------------

_MISSING: Any = object()


class _Reader:
    """Reads one table's keys, each checked, and knows which keys were used."""

    def __init__(self, label: str, table: str, mapping: Any, keys: tuple[str, ...]):
        self.label, self.table, self.keys = label, table, keys
        if not isinstance(mapping, Mapping):
            self.fail(None, f"expected a table with keys {', '.join(keys)}, got {_show(mapping)}")
        self.mapping = mapping
        self.used: set[str] = set()
        self.reasons: dict[str, str] = {}
        for key in mapping:
            if key not in keys:
                self.fail(key, _unknown("key", key, keys, f"[{table}]"))

    # -- plumbing -------------------------------------------------------------------------------------
    def fail(self, key: str | None, message: str):
        where = self.table if key is None else f"{self.table}.{key}"
        raise InputError(_one_line(f"'{self.label}': [{where}] {message}"))

    def has(self, key: str) -> bool:
        return key in self.mapping

    def peek(self, key: str) -> Any:
        return self.mapping[key]

    def raw(self, key: str) -> Any:
        self.used.add(key)
        return self.mapping[key]

    def _take(self, key: str, expected: str, default: Any, required_why: str | None = None) -> Any:
        if key not in self.mapping:
            if default is _MISSING:
                why = f"required {required_why}" if required_why else "required"
                self.fail(key, f"expected {expected} ({why}), got nothing")
            return default
        return self.raw(key)

    def unused(self, keys: tuple[str, ...], reason: str) -> None:
        """Keys that this scene does not use: an error if present (reported by :meth:`finish`)."""
        for key in keys:
            self.reasons.setdefault(key, reason)

    def finish(self) -> None:
        for key, value in self.mapping.items():
            if key not in self.used:
                reason = self.reasons.get(key, "is not used by this scene")
                self.fail(key, f"expected no {key}: it {reason}; remove it, got {_show(value)}")

    # -- checked values -------------------------------------------------------------------------------
    def number(self, key, lo, hi, *, lo_open=False, hi_open=False, unit="", what=None, default=_MISSING, required_why=None) -> float:
        expected = f"{what or 'a number'} in {_interval(lo, hi, lo_open, hi_open)}{unit}"
        value = self._take(key, expected, default, required_why)
        if value is default and key not in self.mapping:
            return value
        return self._check_number(key, value, lo, hi, lo_open, hi_open, expected)

    def _check_number(self, key, value, lo, hi, lo_open, hi_open, expected, shown=None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"expected {expected}, got {shown or _show(value)}")
        try:
            x = float(value)
        except OverflowError:  # a TOML integer beyond any float
            x = math.inf
        ok = math.isfinite(x) and (lo < x if lo_open else lo <= x) and (x < hi if hi_open else x <= hi)
        if not ok:
            self.fail(key, f"expected {expected}, got {shown or _show(value)}")
        return x

    def integer(self, key, lo, hi, *, default=_MISSING) -> int:
        expected = f"an integer in {lo}..{hi}"
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            self.fail(key, f"expected {expected}, got {_show(value)}")
        return int(value)

    def string(self, key, expected, *, default=_MISSING) -> str:
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f"expected {expected}, got {_show(value)}")
        return value

    def path(self, key, base: Path, expected) -> Path:
        return _resolve(self.string(key, f"{expected} (a path, relative to the scene file)"), base)

    def choice(self, key, choices, *, default=_MISSING, what=None) -> str:
        expected = what or ("one of " + ", ".join(f'"{c}"' for c in choices))
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, str) or value not in choices:
            hint = ""
            if isinstance(value, str):
                close = difflib.get_close_matches(value.lower(), choices, n=1, cutoff=0.6)
                hint = f' (did you mean "{close[0]}"?)' if close else ""
            self.fail(key, f"expected {expected}, got {_show(value)}{hint}")
        return value

    def _list(self, key, expected, default, count=None, count_why=None, required_why=None) -> list | Any:
        value = self._take(key, expected, default, required_why)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"expected {expected}, got {_show(value)}")
        if count is not None and len(value) != count:
            why = f" ({count_why})" if count_why else ""
            self.fail(key, f"expected {expected}: {count} values{why}, got {len(value)}: {_show(value)}")
        return list(value)

    def number_list(self, key, count, lo, hi, *, lo_open=False, hi_open=False, what, count_why=None, default=_MISSING) -> tuple[float, ...]:
        each = f"in {_interval(lo, hi, lo_open, hi_open)}" if math.isfinite(lo) or math.isfinite(hi) else "finite"
        expected = f"a list of {what}, each {each}"
        values = self._list(key, expected, default, count, count_why)
        if values is default and key not in self.mapping:
            return tuple(values)
        return tuple(
            self._check_number(key, v, lo, hi, lo_open, hi_open, expected, f"{_show(v)} at index {i}") for i, v in enumerate(values)
        )

    def angles(self, key, count, *, default) -> tuple[float, ...]:
        names = ("yaw", "pitch", "roll")[:count]
        expected = f"[{', '.join(names)}] in degrees (finite, pitch in [-90, 90])"
        values = self._list(key, expected, default, count)
        if values is default and key not in self.mapping:
            return tuple(map(math.radians, default))
        out = []
        for i, v in enumerate(values):
            lo, hi = (-90.0, 90.0) if i == 1 else (-math.inf, math.inf)
            out.append(math.radians(self._check_number(key, v, lo, hi, False, False, expected, f"{_show(values)} ({names[i]} {_show(v)})")))
        return tuple(out)

    def size(self, key, *, default, even: bool) -> tuple[int, int]:
        expected = f"[width, height] in pixels, whole numbers in 1..{MAX_OUTPUT_SIDE}"
        if even:
            expected += " and even (H.264 in an MP4 needs even sides)"
        values = self._list(key, expected, default, 2)
        if values is default and key not in self.mapping:
            values = list(default)
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= MAX_OUTPUT_SIDE or (even and v % 2):
                self.fail(key, f"expected {expected}, got {_show(values)}")
        return int(values[0]), int(values[1])

    def band(self, key, *, default) -> tuple[float, float]:
        expected = "[min, max] in nm with 0 < min ≤ 360 and max ≥ 830 (it must cover the visible)"
        values = self._list(key, expected, default, 2)
        if values is default and key not in self.mapping:
            return tuple(default)
        low = self._check_number(key, values[0], 0.0, CMF_RANGE_NM[0], True, False, expected, _show(values))
        high = self._check_number(key, values[1], CMF_RANGE_NM[1], math.inf, False, True, expected, _show(values))
        return low, high


def _keyframe_times(r: _Reader, key: str) -> tuple[float, ...]:
    expected = "a list of at least 2 proper times in s, strictly increasing from 0"
    values = r._list(key, expected, _MISSING)
    if len(values) < 2 or len(values) > MAX_KEYFRAMES:
        r.fail(key, f"expected {expected}, got {_show(values)}")
    out = tuple(
        r._check_number(key, v, 0.0, MAX_DURATION_S, False, False, expected, f"{_show(v)} at index {i}") for i, v in enumerate(values)
    )
    if out[0] != 0.0:
        r.fail(key, f"expected {expected}, got {_show(values)} (starting at {_show(values[0])})")
    for i in range(1, len(out)):
        if not out[i] > out[i - 1]:
            r.fail(key, f"expected {expected}, got {_show(values)} ({_show(values[i])} at index {i} after {_show(values[i - 1])})")
    return out


def _check_pattern(r: _Reader, key: str, text: str, expected: str) -> None:
    stripped = text.replace("%%", "")
    if len(_PRINTF_INT.findall(stripped)) != 1 or "%" in _PRINTF_INT.sub("", stripped):
        r.fail(key, f"expected {expected}, got {_show(text)}")


def _read_positions(r: _Reader, key: str, path: Path) -> tuple[tuple[int, float, float, float], ...]:
    header = ",".join(POSITION_COLUMNS)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        r.fail(key, f"expected a readable CSV file with columns {header}, got {_show(str(path))} ({exc.strerror or exc})")
    except (UnicodeDecodeError, csv.Error) as exc:
        r.fail(key, f"expected a CSV file (UTF-8 text) with columns {header}, got {_show(str(path))} ({exc})")
    numbered = [(i + 1, [c.strip() for c in row]) for i, row in enumerate(rows) if any(c.strip() for c in row)]
    if not numbered:
        r.fail(key, f"expected a header line {header} and rows, got an empty file {_show(str(path))}")
    line, names = numbered[0]
    if sorted(names) != sorted(POSITION_COLUMNS):
        r.fail(key, f"expected the header {header} (any order) on line {line} of {path.name}, got {_show(','.join(names))}")
    column = {name: names.index(name) for name in POSITION_COLUMNS}
    out: list[tuple[int, float, float, float]] = []
    for line, cells in numbered[1:]:
        if len(cells) != len(POSITION_COLUMNS):
            r.fail(key, f"expected 4 values ({header}) on line {line} of {path.name}, got {len(cells)}: {_show(','.join(cells))}")
        text = cells[column["frame"]]
        try:
            frame = int(text)
        except ValueError:
            frame = -1
        if frame < 0:
            r.fail(key, f"expected a frame number (an integer ≥ 0) on line {line} of {path.name}, got {_show(text)}")
        if out and frame <= out[-1][0]:
            r.fail(key, f"expected frame numbers strictly increasing, got {frame} after {out[-1][0]} on line {line} of {path.name}")
        xyz = []
        for name in POSITION_COLUMNS[1:]:
            text = cells[column[name]]
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                r.fail(key, f"expected a finite number of metres for {name} on line {line} of {path.name}, got {_show(text)}")
            xyz.append(v)
        out.append((frame, xyz[0], xyz[1], xyz[2]))
    if len(out) < 2:
        r.fail(key, f"expected at least 2 positions in {path.name}, got {len(out)}")
    length = sum(math.dist(a[1:], b[1:]) for a, b in zip(out, out[1:]))
    if not length > 0.0:
        r.fail(key, f"expected a path of positive length in {path.name}, got every position equal")
    return tuple(out)


# ---------------------------------------------------------------------------------------------------
# Canonical form
# ---------------------------------------------------------------------------------------------------


def _to_dict(s: Scene) -> dict[str, dict[str, Any]]:
    src = s.source
    source: dict[str, Any] = {src.kind: str(src.path)}
    if src.recorded:
        if src.speed_m_s is not None:
            source["speed_m_s"] = src.speed_m_s
            if src.kind == "frames":
                source["first"] = src.first
                if src.last is not None:
                    source["last"] = src.last
            if src.recorded_fps is not None:
                source["recorded_fps"] = src.recorded_fps
        else:
            source["positions_csv"] = str(src.positions_csv)
        source["select"] = src.select

    m = s.motion
    motion: dict[str, Any] = {"kind": m.kind, "speed_of_light_m_s": m.speed_of_light_m_s}
    if m.kind == "uniform":
        motion["beta"] = m.beta
    elif m.kind == "accelerate":
        motion["proper_acceleration_m_s2"] = m.proper_acceleration_m_s2
        if m.cruise_beta is not None:
            motion["cruise_beta"] = m.cruise_beta
    else:
        motion["tau_s"] = list(m.tau_s)
        motion["beta"] = list(m.betas)

    d = s.direction
    if d.kind == "heading":
        direction: dict[str, Any] = {"heading_deg": [_deg(d.yaw), _deg(d.pitch)]}
    elif d.kind == "path":
        direction = {"along": "path"}
    else:
        direction = {
            "heading_keyframes": {
                "tau_s": list(d.tau_s),
                "yaw_deg": [_deg(a) for a in d.yaws],
                "pitch_deg": [_deg(a) for a in d.pitches],
            }
        }

    cam = s.camera
    camera: dict[str, Any] = {"projection": cam.projection}
    if cam.fov is not None:
        camera["fov_deg"] = _deg(cam.fov)
    if cam.fisheye_model is not None:
        camera["fisheye_model"] = cam.fisheye_model
    camera["size"] = list(cam.size)
    camera["look_deg"] = [_deg(cam.look.yaw), _deg(cam.look.pitch), _deg(cam.look.roll)]
    camera["sampling"] = cam.sampling
    camera["supersample"] = cam.supersample

    col = s.colour
    colour: dict[str, Any] = {"effects": col.effects}
    if col.spectrum is not None:
        colour["spectrum"] = col.spectrum
    if col.band_nm is not None:
        colour["band_nm"] = list(col.band_nm)
    colour["exposure_ev"] = col.exposure_ev
    if col.auto_exposure is not None:
        colour["auto_exposure"] = col.auto_exposure
        colour["exposure_smoothing_s"] = col.exposure_smoothing_s
    if col.tonemap is not None:
        colour["tonemap"] = col.tonemap

    film = {"duration_s": s.film.duration_s, "fps": s.film.fps}
    output: dict[str, Any] = {"path": str(s.output.path), "format": s.output.format}
    if s.output.crf is not None:
        output["crf"] = s.output.crf
    return {
        "source": source,
        "motion": motion,
        "direction": direction,
        "camera": camera,
        "colour": colour,
        "film": film,
        "output": output,
    }


def _deg(radians: float) -> float:
    """Degrees that convert back to exactly ``radians`` (the shortest such, so 90° stays 90.0)."""
    d = math.degrees(radians)
    candidates = [d]
    lo = hi = d
    for _ in range(8):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        candidates += [lo, hi]
    exact = [c for c in candidates if math.radians(c) == radians]
    return min(exact, key=lambda c: (len(repr(c)), abs(c - d))) if exact else d


# ---------------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------------


def _absolute(path: Path) -> Path:
    return Path(os.path.normpath(os.path.abspath(path.expanduser())))


def _resolve(text: str, base: Path) -> Path:
    p = Path(text).expanduser()
    return Path(os.path.normpath(p if p.is_absolute() else base / p))


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _unknown(what: str, name: str, known: tuple[str, ...], where: str = "") -> str:
    close = difflib.get_close_matches(str(name).lower(), known, n=1, cutoff=0.6)
    if not close and what == "table" and str(name).lower() == "color":
        close = ["colour"]
    hint = f"; did you mean {close[0]}?" if close else ""
    listing = ", ".join(known)
    scope = f" of {where}" if where else ""
    return f"expected a {what}{scope} ({listing}), got unknown {what} {_show(name)}{hint}"


def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    lo_open, hi_open = lo_open or math.isinf(lo), hi_open or math.isinf(hi)
    return f"{'(' if lo_open else '['}{_num(lo)}, {_num(hi)}{')' if hi_open else ']'}"


def _num(x: float) -> str:
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return f"{x:g}" if abs(x) < 1e6 else f"{x:.0f}"


def _show(value: Any, depth: int = 0) -> str:
    """A value as the scene file would write it (strings quoted), kept short."""
    if value is None:
        return "None (not a TOML value)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        # Long values (paths) keep their end, where the file name is.
        return text if len(text) <= 80 else '"…' + text[-77:]
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        text = str(value)
        return text if len(text) <= 24 else f"{text[:12]}…({len(text)} digits)"
    if isinstance(value, (list, tuple)):
        if depth > 1:
            return "[…]"
        items = [_show(v, depth + 1) for v in value[:8]]
        return "[" + ", ".join(items) + (", …]" if len(value) > 8 else "]")
    if isinstance(value, Mapping):
        keys = ", ".join(str(k) for k in list(value)[:6])
        return f"a table {{{keys}{', …' if len(value) > 6 else ''}}}"
    return f"{value} (a {type(value).__name__})"

"""The film scene: a relativistic flight as frozen dataclasses (read from TOML by :mod:`terrell.film.scene_file`).

The format's reference is ``docs/scene-format.md``. In short::

    [source]     exactly one of panorama | frames | video | rig; for frames/video/rig: speed_m_s | positions_csv
    [motion]     kind = "uniform" | "accelerate" | "keyframes"; speed_of_light_m_s
    [direction]  heading_deg | along = "path" | heading_keyframes          (optional table)
    [camera]     projection, fov_deg, size, look_deg (relative to travel), … (optional table)
    [colour]     effects, spectrum, exposure_ev (or "auto"), tonemap, …     (optional table)
    [film]       duration_s (proper time), fps, time_scale (proper seconds per film second)
    [output]     path (.mp4, a %d pattern or a folder), format, crf
    [sky]        stars (true or a magnitude limit), cmb, frame, rotation_deg, panorama_radiance (optional)

Rules (enforced by the reader, :mod:`terrell.film.scene_file`): every key is checked (type, range, and
whether it is used at all: a key the scene would ignore is an error, as is an unknown one); every error
is one :class:`~terrell.errors.InputError` line ``'<file>': [table.key] expected …, got …``. Values
inside are typed and in SI units, angles in radians (the file says degrees, in ``_deg`` keys), paths
absolute (resolved against the scene file's folder). Only the positions CSV is read at parse time
(small, and its errors are best reported with the scene's); every other file is opened by whoever
renders the scene.

:meth:`Scene.to_dict` gives the canonical mapping (every applicable key spelled out, angles in the
file's degrees) that :func:`parse_scene` turns back into an equal scene, and :meth:`Scene.scene_hash`
the sha256 of its canonical JSON (with the positions' content), for sidecars and resuming.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from terrell import options
from terrell.colour.shift_tables import DOPPLER_TABLE_RANGE
from terrell.constants import SPEED_OF_LIGHT_M_S
from terrell.options import (
    DEFAULT_EXPOSURE_EV,
    DEFAULT_FOV_DEG,
    DEFAULT_PANORAMA_RADIANCE,
    DEFAULT_SIZE,
    DEFAULT_SUPERSAMPLE,
    MAX_RAPIDITY,
    SHIFTS_COLOUR,
)
from terrell.physics.kinematics import HyperbolicMotion, KeyframedMotion, Motion, UniformMotion

__all__ = [
    "SCENE_FORMAT_VERSION",
    "SKY_ONLY",
    "Camera",
    "Colour",
    "Direction",
    "Film",
    "Look",
    "MotionSettings",
    "Output",
    "Scene",
    "SkySettings",
    "Source",
]

#: The speed of light in vacuum (m/s, exact): the default of ``[motion] speed_of_light_m_s``.
#: Part of :meth:`Scene.scene_hash`: bump it when the meaning of a scene changes, so old sidecars
#: no longer match.
SCENE_FORMAT_VERSION = 1
#: Longest film, and longest time span of any other time key (proper time, s): a century (a flight at
#: 1 g to γ = 1000 takes 7.4 years of proper time; ``[film] time_scale`` shows it in seconds).
MAX_DURATION_S = 3.2e9
#: Most frames of one film (ten days at 30 fps): ``duration_s × fps / time_scale``.
MAX_FRAMES = 26_000_000
#: Largest ``[film] time_scale`` (seconds of proper time per second of film).
MAX_TIME_SCALE = 1e12
#: Highest frame rate (per second) of the film and of a recorded source.
MAX_FPS = 240.0
#: Most keyframes in one list (a guard against a runaway generator).
MAX_KEYFRAMES = 100_000

SOURCE_KINDS = ("panorama", "frames", "video", "rig")
#: The source kind of a scene without [source]: its [sky] (stars, CMB) on black.
SKY_ONLY = "sky-only"
MOTION_KINDS = ("uniform", "accelerate", "keyframes")
SELECTS = ("nearest", "blend")
OUTPUT_FORMATS = ("mp4", "png", "exr")
POSITION_COLUMNS = ("frame", "x_m", "y_m", "z_m")
#: Frame files written into an output folder given without a pattern.
DEFAULT_FRAME_NAME = "frame-%06d"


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
    ``"blend"`` of the two nearest. ``"sky-only"`` (:data:`SKY_ONLY`, a scene without ``[source]``):
    no panorama, ``path`` None; the scene's ``[sky]`` on black.
    """

    kind: str
    path: Path | None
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
        return self.kind not in ("panorama", SKY_ONLY)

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

    def model(self) -> Motion:
        """The motion itself (:mod:`terrell.physics.kinematics`)."""
        c = self.speed_of_light_m_s
        if self.kind == "uniform":
            return UniformMotion(_given(self.beta, "beta", self.kind), speed_of_light=c)
        if self.kind == "accelerate":
            acceleration = _given(self.proper_acceleration_m_s2, "proper_acceleration_m_s2", self.kind)
            return HyperbolicMotion(acceleration, cruise_beta=self.cruise_beta, speed_of_light=c)
        tau_s, betas = _given(self.tau_s, "tau_s", self.kind), _given(self.betas, "betas", self.kind)
        return KeyframedMotion(tau_s, betas, speed_of_light=c)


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

    projection: str = options.projection.default
    fov: float | None = math.radians(DEFAULT_FOV_DEG)
    size: tuple[int, int] = DEFAULT_SIZE
    look: Look = Look()
    fisheye_model: str | None = None
    sampling: str = options.sampling.default
    supersample: int = DEFAULT_SUPERSAMPLE


@dataclass(frozen=True)
class Colour:
    """Effects and colour pipeline. ``spectrum`` is None unless the effects shift colour, ``band_nm``
    None unless that spectrum is dominant-wavelength; ``exposure_ev`` a number or ``"auto"`` (then
    ``auto_exposure`` and ``exposure_smoothing_s``, the time constant in proper time of the
    exponential smoothing of the measured EV, 0 = none; both None for a fixed exposure);
    ``tonemap`` None for EXR output (linear, not tone-mapped)."""

    effects: str = options.effects.default
    spectrum: str | None = None
    band_nm: tuple[float, float] | None = None
    exposure_ev: float | str = DEFAULT_EXPOSURE_EV
    auto_exposure: str | None = None
    exposure_smoothing_s: float | None = None
    tonemap: str | None = options.tonemap.default


@dataclass(frozen=True)
class Film:
    """``duration_s`` of proper time, shown at ``time_scale`` seconds of proper time per second of film
    and sampled at ``fps`` frames per second of film: frames at τ = i·time_scale/fps while τ < duration."""

    duration_s: float
    fps: float = 30.0
    time_scale: float = 1.0

    @property
    def tau_step_s(self) -> float:
        """Proper time between frames (s)."""
        return self.time_scale / self.fps

    @property
    def frame_count(self) -> int:
        """Number of frames: every i ≥ 0 with i·time_scale/fps < duration_s (at least 1)."""
        estimate = self.duration_s * self.fps / self.time_scale
        if not estimate < 2.0**53:
            return 2**53  # far beyond any film (the reader refuses more than MAX_FRAMES)
        count = max(1, math.ceil(estimate))
        # The quotient is rounded: step to the exact count by the frames' own proper times.
        while count > 1 and self.frame_tau_s(count - 1) >= self.duration_s:
            count -= 1
        while self.frame_tau_s(count) < self.duration_s:
            count += 1
        return count

    def frame_tau_s(self, index: int) -> float:
        """Proper time of frame ``index`` (seconds)."""
        return index * self.time_scale / self.fps


@dataclass(frozen=True)
class SkySettings:
    """``[sky]``: the catalogue's stars (``stars``; brighter than ``magnitude_limit`` as seen, if
    given) and the CMB (``cmb``), in the celestial ``frame`` turned by ``rotation_deg`` (radians here,
    like every angle of a scene), with the panorama's pixel value 1 at ``panorama_radiance``
    W·m⁻²·sr⁻¹·nm⁻¹ (:mod:`terrell.render.sky_composite`)."""

    stars: bool = False
    magnitude_limit: float | None = None
    cmb: bool = False
    frame: str = "icrs"
    rotation: tuple[float, float, float] | None = None
    panorama_radiance: float = DEFAULT_PANORAMA_RADIANCE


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
    sky: SkySettings | None = None

    @property
    def speed_of_light_m_s(self) -> float:
        return self.motion.speed_of_light_m_s

    def peak_rapidity(self) -> tuple[float, float]:
        """The largest rapidity |η| = artanh |β| of any frame, and that frame's proper time (s)."""
        # The rapidity is piecewise linear in τ (constant, or ramps between the keyframes or up to the
        # cruise), so its largest value is at the film's first or last frame or at a knot between:
        # a handful of evaluations, however long the film.
        last = self.film.frame_tau_s(self.film.frame_count - 1)
        m = self.motion
        knots = list(m.tau_s or ())
        if m.kind == "accelerate" and m.cruise_beta is not None:
            acceleration = _given(m.proper_acceleration_m_s2, "proper_acceleration_m_s2", m.kind)
            knots.append(m.speed_of_light_m_s * math.atanh(m.cruise_beta) / acceleration)
        # Knots fall between frames: the frames on either side of each are the candidates.
        frames = {0, self.film.frame_count - 1}
        for t in knots:
            if 0.0 <= t <= last:
                k = int(t / self.film.tau_step_s)
                frames.update((k, min(k + 1, self.film.frame_count - 1)))
        tau = np.array(sorted(frames), dtype=np.float64) * self.film.tau_step_s
        eta = np.abs(m.model().evaluate(tau).rapidity)
        k = int(np.argmax(eta))
        return float(eta[k]), float(tau[k])

    def limit_problem(self) -> str | None:
        """Why this film cannot be rendered exactly to its end, as one line naming the key and the
        limit (None if it can): checked when the scene is read, so that no film stops half-way."""
        eta, tau = self.peak_rapidity()
        where = f"rapidity η = {eta:.4g} (β = tanh η) at τ = {tau:g} s"
        if eta > MAX_RAPIDITY:
            return (
                f"[motion] reaches {where}, beyond the η = {MAX_RAPIDITY:g} terrell renders exactly: "
                "end the film sooner ([film] duration_s), accelerate less, or set cruise_beta"
            )
        table_limit = math.log(DOPPLER_TABLE_RANGE[1])
        # A sky alone (no [source]) is exact at any rapidity: stars and the CMB are blackbodies.
        if self.colour.effects in SHIFTS_COLOUR and eta > table_limit and self.source.kind != SKY_ONLY:
            return (
                f'[colour] effects = "{self.colour.effects}" shifts colour through spectra known for Doppler '
                f"factors in [1/{DOPPLER_TABLE_RANGE[1]:g}, {DOPPLER_TABLE_RANGE[1]:g}] (η ≤ {table_limit:.4g}), "
                f"and this film reaches {where}: "
                'use effects = "geometry" or "searchlight", or end the film sooner'
            )
        if (
            self.output.format == "exr"
            and self.colour.effects in ("searchlight", "full")
            and self.colour.exposure_ev != "auto"
        ):
            # The searchlight brightens the view ahead by D⁻⁴ = e^{4η}: with the exposure, that must
            # stay inside float32 with room for HDR radiance (float16's 65504 < 2^16).
            stops = 4.0 * eta / math.log(2.0)
            if stops + float(self.colour.exposure_ev) > _EXR_HEADROOM_STOPS:
                return (
                    f"[colour] exposure_ev = {float(self.colour.exposure_ev):g}: "
                    "the searchlight brightens the view ahead "
                    f'{stops:.4g} stops at {where}, beyond what a float32 EXR holds; use exposure_ev = "auto" '
                    f"or at most {_EXR_HEADROOM_STOPS - stops:.4g}"
                )
        return None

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


#: Stops above 1 a float32 EXR frame may be brightened: float32 reaches 2^128, and HDR radiance up to
#: float16's 65504 (< 2^16) must still fit.
_EXR_HEADROOM_STOPS = 112.0


def _to_dict(s: Scene) -> dict[str, dict[str, Any]]:
    src = s.source
    source: dict[str, Any] = {} if src.kind == SKY_ONLY else {src.kind: str(src.path)}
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
        motion["tau_s"] = list(_given(m.tau_s, "tau_s", m.kind))
        motion["beta"] = list(_given(m.betas, "betas", m.kind))

    d = s.direction
    if d.kind == "heading":
        direction: dict[str, Any] = {
            "heading_deg": [_deg(_given(d.yaw, "yaw", d.kind)), _deg(_given(d.pitch, "pitch", d.kind))]
        }
    elif d.kind == "path":
        direction = {"along": "path"}
    else:
        direction = {
            "heading_keyframes": {
                "tau_s": list(_given(d.tau_s, "tau_s", d.kind)),
                "yaw_deg": [_deg(a) for a in _given(d.yaws, "yaws", d.kind)],
                "pitch_deg": [_deg(a) for a in _given(d.pitches, "pitches", d.kind)],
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

    film: dict[str, Any] = {"duration_s": s.film.duration_s, "fps": s.film.fps}
    if s.film.time_scale != 1.0:
        film["time_scale"] = s.film.time_scale  # absent at 1: the hashes of scenes before it stay
    output: dict[str, Any] = {"path": str(s.output.path), "format": s.output.format}
    if s.output.crf is not None:
        output["crf"] = s.output.crf
    tables = {
        "source": source,
        "motion": motion,
        "direction": direction,
        "camera": camera,
        "colour": colour,
        "film": film,
        "output": output,
    }
    if src.kind == SKY_ONLY:
        del tables["source"]  # a sky on black has no [source]
    if s.sky is not None:
        stars = s.sky.stars if s.sky.magnitude_limit is None else s.sky.magnitude_limit
        sky: dict[str, Any] = {"stars": stars, "cmb": s.sky.cmb, "frame": s.sky.frame,
                               "panorama_radiance": s.sky.panorama_radiance}  # fmt: skip
        if s.sky.rotation is not None:
            sky["rotation_deg"] = [_deg(a) for a in s.sky.rotation]
        tables["sky"] = sky
    return tables


_T = TypeVar("_T")


def _given(value: _T | None, name: str, kind: str) -> _T:
    """``value``, a field that the scene reader always fills for this ``kind`` of table (motion,
    direction, source); ValueError if it is None (settings made by hand without it)."""
    if value is None:
        raise ValueError(f"{kind!r} settings need {name}, got None")
    return value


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

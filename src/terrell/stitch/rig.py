"""Rotation-only camera rigs: the TOML rig file (multi-camera stitching, part 1).

A rig is a set of cameras that share one centre of projection (the cameras only rotate, so their
images can be stitched into one panorama without parallax). The rig file is TOML::

    [stitch]                 # optional: how the rig becomes a panorama (all keys optional)
    height = 2048            # panorama height in texels (width 2·height); default: automatic
    exposure_compensation = true   # match the cameras' brightness in their overlaps (default true)
    feather = true           # blend by distance to each image's border (default true)
    background = [0.0, 0.0, 0.0]   # linear RGB of directions no camera sees (default black)

    [[cameras]]
    image = "front.exr"      # relative to the rig file ...
    # video = "front.mp4"    # ... or a video (exactly one of the two); frame n of every video is
    # frame_offset = 0       # one instant, or frame n + frame_offset of this one (synchronisation)
    focal_px = 256.0         # focal length in pixels ...
    # fov_deg = 90.0         # ... or the horizontal field of view (exactly one of the two)
    cx = 256.0               # principal point (optional, default: the image centre)
    cy = 200.0
    k1 = 0.0                 # OpenCV radial distortion (optional, default 0)
    k2 = 0.0
    yaw_deg = 0.0            # orientation per docs/design.md §1 (optional, default 0) ...
    pitch_deg = 0.0
    roll_deg = 0.0
    # rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]   # ... or the camera-to-world matrix
    exposure_ev = 0.0        # how many stops brighter than the reference this image was exposed

**Automatic height**: ⌈π·f⌉ rounded up to even, f the longest focal length in pixels (the cameras'
centres are then sampled about one pixel per texel: a camera's pixels subtend 1/f radians there, a
texel π/height), at most :data:`AUTO_HEIGHT_LIMIT`.

**Video rigs**: with ``video`` the cameras are synchronised videos taken while the rig moved (a film
source, :mod:`terrell.film`); all must have the same frame rate. Used as one panorama, a video rig
gives the instant of frame 0 (``terrell stitch --frame`` picks another).

**Pixel convention** (terrell's, as in :mod:`terrell.projections.camera`): the image plane's
continuous coordinates run from (0, 0) at the top-left *corner* of the image to (W, H) at the
bottom-right corner, so the centre of pixel (i, j) is (i + 0.5, j + 0.5) and the default principal
point is (W/2, H/2). OpenCV's calibration puts pixel centres at integers, so an OpenCV principal point
(cx', cy') is (cx' + 0.5, cy' + 0.5) here. A camera-space direction (X, Y, Z) (x right, y up,
z forward) with Z > 0 projects to x = X/Z, y = −Y/Z, r² = x² + y²,
x_d = x·(1 + k1 r² + k2 r⁴) (likewise y_d), u = f·x_d + cx, v = f·y_d + cy. With k1 = k2 = 0 and the
default principal point this is exactly the inverse of terrell's ``perspective`` projection.

**Rotation**: ``rotation`` is the camera-to-world matrix R whose columns are the camera's right, up and
forward vectors in world coordinates (rows as written in the file); yaw/pitch/roll give
R = R_y(ψ)·R_x(−θ)·R_z(−ρ) (:func:`terrell.projections.camera.orientation_matrix`).

Every error is a :class:`terrell.errors.InputError` with one line of the form
``'<file>': [cameras[i].key] expected …, got …``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from terrell.errors import InputError
from terrell.io.atomic import atomic_path
from terrell.io.config import TableReader, file_problem, one_line, read_toml, show, unknown_message
from terrell.io.images import SUPPORTED_INPUT_EXTENSIONS, read_image_size
from terrell.io.video import read_video_info
from terrell.projections.camera import orientation_angles, orientation_matrix

__all__ = [
    "Rig",
    "RigCamera",
    "StitchSettings",
    "load_rig",
    "write_rig",
    "auto_height",
    "VIDEO_EXTENSIONS",
    "AUTO_HEIGHT_LIMIT",
]

#: Largest |k1|, |k2| accepted: beyond this the radial model is meaningless for any real lens.
MAX_ABS_DISTORTION = 10.0

#: Tolerance of the orthonormality check of a rotation matrix (max |RᵀR − I| and |det R − 1|).
ROTATION_TOLERANCE = 1e-6

#: Largest automatic panorama height (texels): 4096 × 8192 float32 RGB is 400 MB before its mip pyramid.
AUTO_HEIGHT_LIMIT = 4096

#: Largest panorama height a rig file may ask for.
MAX_STITCH_HEIGHT = 16384

#: Files taken as videos (decoded by the ffmpeg of imageio-ffmpeg).
VIDEO_EXTENSIONS = (".mp4", ".m4v", ".mov", ".mkv", ".webm", ".avi")

#: Keys of the [stitch] table and of each [[cameras]] table, in the order the messages list them.
_STITCH_KEYS = ("height", "exposure_compensation", "feather", "background")
_CAMERA_KEYS = (
    "image", "video", "frame_offset", "focal_px", "fov_deg", "cx", "cy", "k1", "k2",
    "yaw_deg", "pitch_deg", "roll_deg", "rotation", "exposure_ev",
)  # fmt: skip


@dataclass(frozen=True)
class RigCamera:
    """One camera of a rotation-only rig (pixel convention and model: module docstring).

    ``rotation`` is the camera-to-world matrix as a tuple of three row tuples (hashable, comparable);
    :attr:`matrix` gives it as an array.
    """

    image_path: Path
    width: int
    height: int
    focal_px: float
    cx: float
    cy: float
    k1: float
    k2: float
    rotation: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
    exposure_ev: float
    is_video: bool = False
    frame_offset: int = 0

    @property
    def matrix(self) -> NDArray[np.float64]:
        """Camera-to-world rotation as a (3, 3) float64 array."""
        return np.array(self.rotation, dtype=np.float64)


@dataclass(frozen=True)
class StitchSettings:
    """How a rig becomes a panorama (the optional ``[stitch]`` table; ``height=None``: automatic)."""

    height: int | None = None
    exposure_compensation: bool = True
    feather: bool = True
    background: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Rig:
    """A rotation-only rig: cameras sharing one centre of projection, and its stitch settings."""

    cameras: tuple[RigCamera, ...]
    stitch: StitchSettings = StitchSettings()

    @property
    def is_video(self) -> bool:
        """Whether the cameras are videos (all or none are: :func:`load_rig` checks)."""
        return bool(self.cameras) and self.cameras[0].is_video


def auto_height(rig: Rig) -> int:
    """The automatic panorama height of ``rig``: ⌈π·f_max⌉ rounded up to even, at most AUTO_HEIGHT_LIMIT."""
    focal = max(cam.focal_px for cam in rig.cameras)
    height = math.ceil(math.pi * focal)
    height += height % 2
    return int(min(AUTO_HEIGHT_LIMIT, max(2, height)))


def load_rig(path: str | os.PathLike[str]) -> Rig:
    """Read and validate a TOML rig file (format: module docstring).

    Image paths are taken relative to the rig file's directory; each image must exist and its size is
    read (header only for EXR) so that the principal point can be checked.

    Raises
    ------
    InputError
        One line ``'<file>': [cameras[i].key] expected …, got …`` for any problem.
    """
    file = Path(path)
    data = read_toml(file, "rig")

    for table in data:
        if table not in ("cameras", "stitch"):
            raise InputError(one_line(f"'{file}': [{table}] {unknown_message('table', table, ('cameras', 'stitch'))}"))
    cameras = data.get("cameras")
    if not isinstance(cameras, list) or not cameras or not all(isinstance(c, dict) for c in cameras):
        raise InputError(f"'{file}': [cameras] expected a non-empty array of tables [[cameras]], got {show(cameras)}")
    settings = _parse_stitch(TableReader(str(file), "stitch", data.get("stitch", {}), _STITCH_KEYS, kind="rig"))
    base = file.parent
    parsed = tuple(
        _parse_camera(file, base, TableReader(str(file), f"cameras[{i}]", entry, _CAMERA_KEYS, kind="rig"))
        for i, entry in enumerate(cameras)
    )
    kinds = {cam.is_video for cam in parsed}
    if len(kinds) > 1:
        first_video = next(i for i, cam in enumerate(parsed) if cam.is_video)
        raise InputError(
            f"'{file}': [cameras[{first_video}].video] expected every camera to be a still image "
            "or every camera a video, got both"
        )
    if parsed[0].is_video:
        _check_video_rates(file, parsed)
    return Rig(parsed, settings)


def write_rig(rig: Rig, path: str | os.PathLike[str]) -> None:
    """Write ``rig`` as a TOML rig file, atomically; :func:`load_rig` reads back an equal rig.

    Image paths are written relative to the rig file's directory where possible; the focal length is
    written in pixels and the orientation as yaw, pitch and roll in degrees (what a person reads and
    edits; floats in full precision, so the rotation reads back within 1e-15).
    """
    file = Path(path)
    base = file.absolute().parent
    lines = ["# terrell camera rig (rotation-only); pixel centres at +0.5, see terrell.stitch.rig", ""]
    settings = rig.stitch
    lines += ["[stitch]"]
    if settings.height is None:
        lines += ["# height = 2048  (not set: automatic, from the focal lengths)"]
    else:
        lines += [f"height = {int(settings.height)}"]
    background = ", ".join(repr(float(v)) for v in settings.background)
    lines += [
        f"exposure_compensation = {str(bool(settings.exposure_compensation)).lower()}",
        f"feather = {str(bool(settings.feather)).lower()}",
        f"background = [{background}]",
        "",
    ]
    for cam in rig.cameras:
        image = Path(cam.image_path)
        try:
            shown = os.path.relpath(image.absolute(), base)
        except ValueError:  # other drive on Windows
            shown = str(image.absolute())
        yaw, pitch, roll = (math.degrees(a) for a in orientation_angles(cam.matrix))
        lines += ["[[cameras]]"]
        if cam.is_video:
            lines += [f"video = {_toml_string(Path(shown).as_posix())}", f"frame_offset = {int(cam.frame_offset)}"]
        else:
            lines += [f"image = {_toml_string(Path(shown).as_posix())}"]
        lines += [
            f"focal_px = {float(cam.focal_px)!r}",
            f"cx = {float(cam.cx)!r}",
            f"cy = {float(cam.cy)!r}",
            f"k1 = {float(cam.k1)!r}",
            f"k2 = {float(cam.k2)!r}",
            f"yaw_deg = {yaw!r}",
            f"pitch_deg = {pitch!r}",
            f"roll_deg = {roll!r}",
            f"exposure_ev = {float(cam.exposure_ev)!r}",
            "",
        ]
    with atomic_path(file) as tmp:
        tmp.write_text("\n".join(lines), encoding="utf-8")


# --------------------------------------------------------------------------------------------------


def _toml_string(text: str) -> str:
    escaped = text.replace("\\", "\\\\").replace('"', '\\"')
    return f'"{escaped}"'


def _check_exists(file: Path, where: str, expected: str, path: Path, shown: str) -> None:
    """Refuse, in the rig's one line, a camera file that is not an existing regular file (the OS's
    reason added where it is not simply missing: a directory, a name too long, no permission)."""
    problem = file_problem(path)
    if problem is not None:
        why = "" if problem == "no such file" else f" ({problem})"
        raise InputError(f"'{file}': [{where}] expected {expected}, got {show(shown)}{why}")


def _image_size(file: Path, where: str, image: Path, shown: str) -> tuple[int, int]:
    _check_exists(file, f"{where}.image", "an existing image file", image, shown)
    ext = image.suffix.lower()
    if ext not in SUPPORTED_INPUT_EXTENSIONS:
        raise InputError(
            f"'{file}': [{where}.image] expected an image ({', '.join(SUPPORTED_INPUT_EXTENSIONS)}), got {show(shown)}"
        )
    try:
        # Header only for EXR; the other formats are decoded (with terrell's checks, and the decoders'
        # messages kept off the terminal).
        width, height = read_image_size(image)
    except InputError:
        raise InputError(f"'{file}': [{where}.image] expected a readable image, got {show(shown)}") from None
    return width, height


def _parse_camera(file: Path, base: Path, r: TableReader) -> RigCamera:
    """One [[cameras]] table; every key checked by ``r`` (unknown keys refused as it is made)."""
    where = r.table
    if r.has("image") and r.has("video"):
        r.fail("video", "expected either image or video, got both")
    is_video = r.has("video")
    key = "video" if is_video else "image"
    image_value = r.path_string(key, "a video file name" if is_video else "an image file name")
    image = (base / image_value).expanduser().resolve()
    if is_video:
        width, height = _video_size(file, where, image, image_value)
        frame_offset = r.integer("frame_offset", 0, 2**31 - 1, default=0)
    else:
        width, height = _image_size(file, where, image, image_value)
        r.unused(("frame_offset",), "is for video cameras, and this one is a still image")
        frame_offset = 0

    if r.has("focal_px") and r.has("fov_deg"):
        r.fail("fov_deg", "expected either focal_px or fov_deg, got both")
    if r.has("focal_px"):
        focal = r.number("focal_px", 0.0, math.inf, lo_open=True, what="a focal length", unit=" pixels")
    elif r.has("fov_deg"):
        fov = r.number(
            "fov_deg", 0.0, 180.0, lo_open=True, hi_open=True, what="a horizontal field of view", unit=" degrees"
        )
        focal = 0.5 * width / math.tan(math.radians(0.5 * fov))
    else:
        r.fail("focal_px", "expected focal_px or fov_deg, got neither")

    cx = r.number("cx", 0.0, width, what="a principal point x", unit=" pixels", default=0.5 * width)
    cy = r.number("cy", 0.0, height, what="a principal point y", unit=" pixels", default=0.5 * height)
    ks = [
        r.number(k, -MAX_ABS_DISTORTION, MAX_ABS_DISTORTION, what="a radial distortion coefficient", default=0.0)
        for k in ("k1", "k2")
    ]

    angle_keys = [k for k in ("yaw_deg", "pitch_deg", "roll_deg") if r.has(k)]
    if r.has("rotation"):
        if angle_keys:
            r.fail("rotation", f"expected either rotation or yaw/pitch/roll, got both (rotation and {angle_keys[0]})")
        rotation = _rotation(r, r.raw("rotation"))
    else:
        angles = [
            r.number(k, -math.inf, math.inf, what="an angle", unit=" degrees", default=0.0)
            for k in ("yaw_deg", "pitch_deg", "roll_deg")
        ]
        rotation = orientation_matrix(*(math.radians(a) for a in angles))
    exposure = r.number("exposure_ev", -math.inf, math.inf, what="an exposure offset", unit=" stops (EV)", default=0.0)
    r.finish()
    return RigCamera(
        image_path=image,
        width=int(width),
        height=int(height),
        focal_px=float(focal),
        cx=float(cx),
        cy=float(cy),
        k1=ks[0],
        k2=ks[1],
        rotation=tuple(tuple(float(v) for v in row) for row in rotation),  # type: ignore[arg-type]
        exposure_ev=float(exposure),
        is_video=is_video,
        frame_offset=int(frame_offset),
    )


def _video_size(file: Path, where: str, video: Path, shown: str) -> tuple[int, int]:
    _check_exists(file, f"{where}.video", "an existing video file", video, shown)
    if video.suffix.lower() not in VIDEO_EXTENSIONS:
        raise InputError(
            f"'{file}': [{where}.video] expected a video ({', '.join(VIDEO_EXTENSIONS)}), got {show(shown)}"
        )

    try:
        info = read_video_info(video)
    except InputError:
        raise InputError(f"'{file}': [{where}.video] expected a readable video, got {show(shown)}") from None
    return int(info["width"]), int(info["height"])


def _check_video_rates(file: Path, cameras: tuple[RigCamera, ...]) -> None:
    """Synchronised videos need one frame rate (frame n of each is one instant)."""
    rates = [read_video_info(cam.image_path)["fps_rational"] for cam in cameras]
    for i, rate in enumerate(rates[1:], start=1):
        if rate != rates[0]:
            raise InputError(
                f"'{file}': [cameras[{i}].video] expected the frame rate of cameras[0] ({float(rates[0]):g}/s), "
                f"got {float(rate):g}/s"
            )


def _parse_stitch(r: TableReader) -> StitchSettings:
    """The optional [stitch] table."""
    # A key left out keeps the settings' own default.
    defaults = StitchSettings()
    # In the table's order: a table with several bad keys reports the first.
    height = r.integer("height", 1, MAX_STITCH_HEIGHT, default=defaults.height)
    exposure_compensation = r.boolean("exposure_compensation", default=defaults.exposure_compensation)
    feather = r.boolean("feather", default=defaults.feather)
    red, green, blue = r.number_list(
        "background", 3, 0.0, math.inf, hi_open=True, what="linear RGB values", default=defaults.background
    )
    settings = StitchSettings(
        height=height, exposure_compensation=exposure_compensation, feather=feather, background=(red, green, blue)
    )
    r.finish()
    return settings


def _rotation(r: TableReader, value: object) -> NDArray[np.float64]:
    rows_ok = (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(r, list) and len(r) == 3 for r in value)
        and all(isinstance(v, (int, float)) and not isinstance(v, bool) for r in value for v in r)
    )
    if not rows_ok:
        r.fail("rotation", f"expected a 3x3 array of numbers, got {show(value)}")
    matrix = np.array(value, dtype=np.float64)
    if not np.all(np.isfinite(matrix)):
        r.fail("rotation", f"expected finite numbers, got {show(value)}")
    error = float(np.max(np.abs(matrix.T @ matrix - np.eye(3))))
    det = float(np.linalg.det(matrix))
    if error > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        r.fail(
            "rotation",
            f"expected an orthonormal matrix with determinant +1 (tolerance {ROTATION_TOLERANCE:g}), "
            f"got max|RᵀR − I| = {error:.3g}, det = {det:.6g}",
        )
    return matrix

"""Reading scene files: TOML (``docs/scene-format.md``) into the frozen dataclasses of
:mod:`terrell.film.scene`, every key checked by :class:`terrell.io.config.TableReader`.

Every error is one :class:`~terrell.errors.InputError` line ``'<file>': [table.key] expected …, got …``;
a key the scene would ignore is an error, as is an unknown one. Only the positions CSV is read here
(small, and its errors are best reported with the scene's).
"""

from __future__ import annotations

import csv
import itertools
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from terrell import options
from terrell.constants import CMF_RANGE_NM, SPEED_OF_LIGHT_M_S
from terrell.errors import InputError
from terrell.film.scene import (
    DEFAULT_FRAME_NAME,
    MAX_DURATION_S,
    MAX_FPS,
    MAX_FRAMES,
    MAX_KEYFRAMES,
    MAX_TIME_SCALE,
    MOTION_KINDS,
    OUTPUT_FORMATS,
    POSITION_COLUMNS,
    SELECTS,
    SKY_ONLY,
    SOURCE_KINDS,
    Camera,
    Colour,
    Direction,
    Film,
    Look,
    MotionSettings,
    Output,
    Scene,
    SkySettings,
    Source,
)
from terrell.io.config import (
    MISSING,
    TableReader,
    absolute_path,
    one_line,
    read_toml,
    resolve_path,
    show,
    unknown_message,
)
from terrell.options import (
    DEFAULT_BAND_NM,
    DEFAULT_EXPOSURE_EV,
    DEFAULT_FOV_DEG,
    DEFAULT_LOOK_DEG,
    DEFAULT_PANORAMA_RADIANCE,
    DEFAULT_SIZE,
    DEFAULT_SUPERSAMPLE,
    MAX_EXPOSURE_EV,
    MAX_FOV_DEG,
    MAX_OUTPUT_SIDE,
    SHIFTS_COLOUR,
    SKY_FRAMES,
    SUPERSAMPLE_RANGE,
    check_band,
)

__all__ = ["load_scene", "parse_scene"]

_TABLES: dict[str, tuple[str, ...]] = {
    "source": (
        "panorama",
        "frames",
        "video",
        "rig",
        "first",
        "last",
        "recorded_fps",
        "speed_m_s",
        "positions_csv",
        "select",
    ),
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
    "film": ("duration_s", "fps", "time_scale"),
    "output": ("path", "format", "crf"),
    "sky": ("stars", "cmb", "frame", "rotation_deg", "panorama_radiance"),
}

_REQUIRED_TABLES = ("motion", "film", "output")

_HEADING_KEYFRAME_KEYS = ("tau_s", "yaw_deg", "pitch_deg")

#: Largest frame number of a recording (``first``, ``last`` and the positions CSV's frame column): a
#: billion frames is over a year of 30 fps footage, and the numbers stay within the 64-bit integers
#: the recording indexes with.
_MAX_FRAME_NUMBER = 10**9

#: Field of view of a fisheye film without ``fov_deg`` (degrees): the half sphere ahead.
_FISHEYE_FOV_DEG = 180.0
# One integer conversion of printf: %d, %4d, %04d (what ffmpeg's image2 pattern accepts).

_PRINTF_INT = re.compile(r"%0?\d*d")


class _SceneReader(TableReader):
    """The scene's table reader: the generic checks plus the scene's output size and band."""

    def size(self, key, *, default, even: bool) -> tuple[int, int]:
        expected = f"[width, height] in pixels, whole numbers in 1..{MAX_OUTPUT_SIDE}"
        if even:
            expected += " and even (H.264 in an MP4 needs even sides)"
        values = self._list(key, expected, default, 2)
        if values is default and key not in self.mapping:
            values = list(default)
        # TOML integers only (a float 1920.0 is refused), then terrell.options' own check of the range.
        if any(isinstance(v, bool) or not isinstance(v, int) for v in values) or (even and any(v % 2 for v in values)):
            self.fail(key, f"expected {expected}, got {show(values)}")
        return self.checked(key, values, options.check_size, expected)

    def band(self, key, *, default) -> tuple[float, float]:
        first, last = CMF_RANGE_NM
        expected = f"[min, max] in nm with 0 < min ≤ {first:g} and max ≥ {last:g} (it must cover the visible)"
        values = self._list(key, expected, default, 2)
        if values is default and key not in self.mapping:
            return tuple(default)
        if any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in values):
            self.fail(key, f"expected {expected}, got {show(values)}")
        return self.checked(key, values, check_band, expected)


# ---------------------------------------------------------------------------------------------------
# Loading
# ---------------------------------------------------------------------------------------------------


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene file (TOML). Relative paths in it are relative to its folder.

    Raises :class:`~terrell.errors.InputError` (one line naming the file and the key) for a file that
    cannot be read, a TOML syntax error (with its line) or any invalid value.
    """
    path = Path(path)
    mapping = read_toml(path, "scene")
    return parse_scene(mapping, absolute_path(path.parent), name=str(path))


def parse_scene(mapping: Mapping[str, Any], base_dir: str | os.PathLike[str], *, name: str | None = None) -> Scene:
    """Validate a scene given as a mapping (what ``tomllib`` returns, or :meth:`Scene.to_dict`).

    ``base_dir``: the folder relative paths are resolved against (the scene file's). ``name``: what
    the error messages call the scene (default ``<scene>``).
    """
    label = name if name is not None else "<scene>"
    base = absolute_path(Path(base_dir))
    if not isinstance(mapping, Mapping):
        raise InputError(f"'{label}': expected a table of tables, got {show(mapping)}")
    for table, value in mapping.items():
        if table not in _TABLES:
            raise InputError(one_line(f"'{label}': [{table}] {unknown_message('table', table, tuple(_TABLES))}"))
        if not isinstance(value, Mapping):
            raise InputError(
                one_line(f"'{label}': [{table}] expected a table ([{table}] with keys), got {show(value)}")
            )
    for table in _REQUIRED_TABLES:
        if table not in mapping:
            raise InputError(f"'{label}': [{table}] expected a table [{table}] (required), got nothing")

    def reader(table: str) -> _SceneReader:
        return _SceneReader(label, table, mapping.get(table, {}), _TABLES[table])

    sky = mapping.get("sky")
    stars_given = isinstance(sky, Mapping) and sky.get("stars") is not None and sky.get("stars") is not False
    sky_given = stars_given or (isinstance(sky, Mapping) and sky.get("cmb") is True)
    if "source" not in mapping and not sky_given:
        raise InputError(
            f"'{label}': [source] expected a table [source] (required without a [sky] of stars or the CMB), got nothing"
        )
    # Without [source], the [sky] on black (stars and the CMB are exact at any speed).
    source = _parse_source(reader("source"), base) if "source" in mapping else Source(SKY_ONLY, None)
    motion = _parse_motion(reader("motion"))
    direction = _parse_direction(reader("direction"), source)
    output = _parse_output(reader("output"), base)
    camera = _parse_camera(reader("camera"), output)
    colour = _parse_colour(reader("colour"), output)
    film = _parse_film(reader("film"))
    sky = _parse_sky(reader("sky")) if "sky" in mapping else None
    scene = Scene(source, motion, direction, camera, colour, film, output, sky)
    # The whole film must stay exact: refused now, not after frames (terrell.film.scene.Scene.limit_problem).
    problem = scene.limit_problem()
    if problem is not None:
        raise InputError(one_line(f"'{label}': {problem}"))
    return scene


# ---------------------------------------------------------------------------------------------------
# Tables
# ---------------------------------------------------------------------------------------------------


def _parse_source(r: _SceneReader, base: Path) -> Source:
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
        pattern = r.path_string("frames", 'a printf pattern of numbered panoramas such as "walk/frame-%04d.jpg"')
        _check_pattern(r, "frames", pattern, "a file pattern with one %d (or %04d …) for the frame number")
        path = resolve_path(pattern, base)
    elif kind == "video":
        path = r.path("video", base, "an equirectangular 360° video file")
    else:
        path = r.path("rig", base, "a camera rig file (.toml) of synchronised videos")

    has_speed, has_csv = r.has("speed_m_s"), r.has("positions_csv")
    if has_speed == has_csv:
        got = "both speed_m_s and positions_csv" if has_speed else "neither"
        r.fail(
            "speed_m_s" if has_speed else None,
            f"expected one of speed_m_s or positions_csv for a recorded source, got {got}",
        )

    first = last = recorded_fps = speed = csv_path = positions = None
    if has_speed:
        speed = r.number("speed_m_s", 0.0, math.inf, lo_open=True, unit=" m/s")
        if kind == "frames":
            first = r.integer("first", 0, _MAX_FRAME_NUMBER, default=0)
            if r.has("last"):
                last = r.integer("last", first, _MAX_FRAME_NUMBER)
            recorded_fps = r.number(
                "recorded_fps", 0.0, MAX_FPS, lo_open=True, unit=" frames/s", required_why="with speed_m_s and frames"
            )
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


def _parse_motion(r: _SceneReader) -> MotionSettings:
    kind = r.choice("kind", MOTION_KINDS)
    c = r.number("speed_of_light_m_s", 0.0, math.inf, lo_open=True, unit=" m/s", default=SPEED_OF_LIGHT_M_S)
    if kind == "uniform":
        r.unused(
            ("proper_acceleration_m_s2", "reach_beta", "in_proper_time_s", "cruise_beta"),
            'is only for kind = "accelerate"',
        )
        r.unused(("tau_s",), 'is only for kind = "keyframes"')
        beta = r.number("beta", 0.0, 1.0, hi_open=True, what="a speed β (units of c)")
        r.finish()
        return MotionSettings("uniform", c, beta=beta)
    if kind == "keyframes":
        r.unused(
            ("proper_acceleration_m_s2", "reach_beta", "in_proper_time_s", "cruise_beta"),
            'is only for kind = "accelerate"',
        )
        tau = _keyframe_times(r, "tau_s")
        betas = r.number_list(
            "beta", len(tau), 0.0, 1.0, hi_open=True, what="speeds β (units of c)", count_why="one per tau_s"
        )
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
                "expected proper_acceleration_m_s2 or reach_beta with in_proper_time_s, "
                f"got both proper_acceleration_m_s2 and {other}",
            )
        r.fail(
            None,
            "expected proper_acceleration_m_s2, or reach_beta with in_proper_time_s, "
            'for kind = "accelerate", got neither',
        )
    if has_alpha:
        alpha = r.number("proper_acceleration_m_s2", 0.0, math.inf, lo_open=True, unit=" m/s²")
        reach = None
    else:
        reach = r.number(
            "reach_beta",
            0.0,
            1.0,
            lo_open=True,
            hi_open=True,
            what="a speed β (units of c)",
            required_why="with in_proper_time_s",
        )
        seconds = r.number(
            "in_proper_time_s", 0.0, MAX_DURATION_S, lo_open=True, unit=" s", required_why="with reach_beta"
        )
        alpha = c * math.atanh(reach) / seconds  # β = tanh(ατ/c)
    cruise = None
    if r.has("cruise_beta"):
        low = 0.0 if reach is None else reach
        what = "a speed β (units of c)" + ("" if reach is None else " ≥ reach_beta")
        cruise = r.number("cruise_beta", low, 1.0, lo_open=reach is None, hi_open=True, what=what)
    r.finish()
    return MotionSettings("accelerate", c, proper_acceleration_m_s2=alpha, cruise_beta=cruise)


def _parse_direction(r: _SceneReader, source: Source) -> Direction:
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
            r.fail(
                "along", 'expected a recorded source (frames, video or rig) for along = "path", got a single panorama'
            )
        if source.positions is None:
            r.fail(
                "along",
                'expected positions_csv in [source] for along = "path" (with speed_m_s the path\'s shape is unknown: '
                "give heading_deg, the walking direction in the panoramas), got speed_m_s",
            )
        r.finish()
        return Direction("path", None, None)
    sub = _SceneReader(r.label, f"{r.table}.heading_keyframes", r.raw("heading_keyframes"), _HEADING_KEYFRAME_KEYS)
    tau = _keyframe_times(sub, "tau_s")
    yaws = sub.number_list(
        "yaw_deg", len(tau), -math.inf, math.inf, what="yaw angles in degrees", count_why="one per tau_s"
    )
    pitches = sub.number_list(
        "pitch_deg",
        len(tau),
        -90.0,
        90.0,
        what="pitch angles in degrees",
        count_why="one per tau_s",
        default=(0.0,) * len(tau),
    )
    sub.finish()
    r.finish()
    return Direction("keyframes", None, None, tau, tuple(map(math.radians, yaws)), tuple(map(math.radians, pitches)))


def _parse_camera(r: _SceneReader, output: Output) -> Camera:
    projection = r.option(options.projection)
    fov = fisheye_model = None
    if projection == "equirect":
        r.unused(("fov_deg",), 'is not used with projection = "equirect" (it shows the whole sphere)')
    elif projection == "perspective":
        limit = MAX_FOV_DEG[projection]
        fov = math.radians(
            r.number("fov_deg", 0.0, limit, lo_open=True, hi_open=True, unit="°", default=DEFAULT_FOV_DEG)
        )
    else:
        limit = MAX_FOV_DEG[projection]
        fov = math.radians(r.number("fov_deg", 0.0, limit, lo_open=True, unit="°", default=_FISHEYE_FOV_DEG))
    if projection == "fisheye":
        fisheye_model = r.option(options.fisheye_model)
    else:
        r.unused(("fisheye_model",), 'is only for projection = "fisheye"')
    size = r.size("size", default=DEFAULT_SIZE, even=output.format == "mp4")
    yaw, pitch, roll = r.angles("look_deg", 3, default=DEFAULT_LOOK_DEG)
    sampling = r.option(options.sampling)
    supersample = r.integer("supersample", *SUPERSAMPLE_RANGE, default=DEFAULT_SUPERSAMPLE)
    r.finish()
    return Camera(projection, fov, size, Look(yaw, pitch, roll), fisheye_model, sampling, supersample)


def _parse_colour(r: _SceneReader, output: Output) -> Colour:
    effects = r.option(options.effects)
    spectrum = band = None
    if effects in SHIFTS_COLOUR:
        spectrum = r.option(options.spectrum)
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
        auto = r.option(options.auto_exposure)
        smoothing = r.number("exposure_smoothing_s", 0.0, MAX_DURATION_S, unit=" s", default=1.0)
    else:
        exposure = r.number(
            "exposure_ev",
            -MAX_EXPOSURE_EV,
            MAX_EXPOSURE_EV,
            what='a number of stops (or "auto")',
            default=DEFAULT_EXPOSURE_EV,
        )
        r.unused(("auto_exposure", "exposure_smoothing_s"), 'is only for exposure_ev = "auto"')
    if output.format == "exr":
        r.unused(("tonemap",), "is not used with EXR output (linear, not tone-mapped)")
        tonemap = None
    else:
        tonemap = r.option(options.tonemap)
    r.finish()
    return Colour(effects, spectrum, band, exposure, auto, smoothing, tonemap)


def _parse_film(r: _SceneReader) -> Film:
    duration = r.number("duration_s", 0.0, MAX_DURATION_S, lo_open=True, unit=" s of proper time")
    fps = r.number("fps", 0.0, MAX_FPS, lo_open=True, unit=" frames/s", default=30.0)
    scale = r.number(
        "time_scale", 0.0, MAX_TIME_SCALE, lo_open=True, unit=" s of proper time per second of film", default=1.0
    )
    frames = duration * fps / scale
    if not frames <= MAX_FRAMES:
        r.fail("duration_s", f"expected at most {MAX_FRAMES} frames (duration_s × fps / time_scale), got {frames:.6g}")
    film = Film(duration, fps, scale)
    r.finish()
    return film


def _parse_sky(r: _SceneReader) -> SkySettings:
    stars = r.peek("stars") if r.has("stars") else None
    limit = None
    if isinstance(stars, bool) or stars is None:
        with_stars = r.boolean("stars", default=False)
    else:
        limit = r.number("stars", -30.0, 30.0, what="true, false or the faintest V magnitude drawn (as seen)")
        with_stars = True
    cmb = r.boolean("cmb", default=False)
    frame = r.choice("frame", SKY_FRAMES, default="icrs")
    rotation = None
    if r.has("rotation_deg"):
        yaw, pitch, roll = r.angles("rotation_deg", 3, default=(0.0, 0.0, 0.0))
        rotation = (yaw, pitch, roll)
    radiance = r.number(
        "panorama_radiance", 0.0, 1e30, lo_open=True, unit=" W·m⁻²·sr⁻¹·nm⁻¹", default=DEFAULT_PANORAMA_RADIANCE
    )
    r.finish()
    return SkySettings(with_stars, limit, cmb, frame, rotation, radiance)


def _parse_output(r: _SceneReader, base: Path) -> Output:
    text = r.path_string("path", 'an output: a ".mp4" file, a frame pattern such as "frames/f-%05d.png" or a folder')
    fmt = r.choice("format", OUTPUT_FORMATS, default=None) if r.has("format") else None
    suffix = Path(text).suffix.lower().lstrip(".")
    is_folder = text.endswith(("/", os.sep)) or not suffix
    if _PRINTF_INT.search(text.replace("%%", "")):
        _check_pattern(r, "path", text, "a frame pattern with one %d (or %05d …) for the frame number")
        if suffix not in ("png", "exr"):
            r.fail("path", f'expected a frame pattern ending in ".png" or ".exr", got {show(text)}')
        if fmt is not None and fmt != suffix:
            r.fail("format", f'expected "{suffix}" (what path ends in) or no format, got {show(fmt)}')
        fmt, path = suffix, resolve_path(text, base)
    elif is_folder:
        if fmt == "mp4":
            r.fail("path", f'expected a file ending in ".mp4" for format = "mp4", got {show(text)}')
        fmt = fmt or "png"
        path = resolve_path(text, base) / f"{DEFAULT_FRAME_NAME}.{fmt}"
    elif suffix == "mp4":
        if fmt is not None and fmt != "mp4":
            r.fail("format", f'expected "mp4" (what path ends in) or no format, got {show(fmt)}')
        fmt, path = "mp4", resolve_path(text, base)
    elif suffix in ("png", "exr"):
        example = f"{Path(text).stem}-%05d.{suffix}"
        r.fail(
            "path",
            f'expected a frame pattern with %d (e.g. "{example}") or a folder for a frame sequence, got {show(text)}',
        )
    else:
        r.fail("path", f'expected a ".mp4" file, a ".png"/".exr" frame pattern or a folder, got {show(text)}')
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


def _keyframe_times(r: _SceneReader, key: str) -> tuple[float, ...]:
    expected = "a list of at least 2 proper times in s, strictly increasing from 0"
    values = r._list(key, expected, MISSING)
    if len(values) < 2 or len(values) > MAX_KEYFRAMES:
        r.fail(key, f"expected {expected}, got {show(values)}")
    out = tuple(
        r._check_number(key, v, 0.0, MAX_DURATION_S, False, False, expected, f"{show(v)} at index {i}")
        for i, v in enumerate(values)
    )
    if out[0] != 0.0:
        r.fail(key, f"expected {expected}, got {show(values)} (starting at {show(values[0])})")
    for i in range(1, len(out)):
        if not out[i] > out[i - 1]:
            r.fail(
                key,
                f"expected {expected}, got {show(values)} ({show(values[i])} at index {i} after {show(values[i - 1])})",
            )
    return out


def _check_pattern(r: _SceneReader, key: str, text: str, expected: str) -> None:
    stripped = text.replace("%%", "")
    if len(_PRINTF_INT.findall(stripped)) != 1 or "%" in _PRINTF_INT.sub("", stripped):
        r.fail(key, f"expected {expected}, got {show(text)}")


def _read_positions(r: _SceneReader, key: str, path: Path) -> tuple[tuple[int, float, float, float], ...]:
    header = ",".join(POSITION_COLUMNS)
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            rows = list(csv.reader(f))
    except OSError as exc:
        r.fail(
            key, f"expected a readable CSV file with columns {header}, got {show(str(path))} ({exc.strerror or exc})"
        )
    except (UnicodeDecodeError, csv.Error) as exc:
        r.fail(key, f"expected a CSV file (UTF-8 text) with columns {header}, got {show(str(path))} ({exc})")
    numbered = [(i + 1, [c.strip() for c in row]) for i, row in enumerate(rows) if any(c.strip() for c in row)]
    if not numbered:
        r.fail(key, f"expected a header line {header} and rows, got an empty file {show(str(path))}")
    line, names = numbered[0]
    if sorted(names) != sorted(POSITION_COLUMNS):
        r.fail(
            key, f"expected the header {header} (any order) on line {line} of {path.name}, got {show(','.join(names))}"
        )
    column = {name: names.index(name) for name in POSITION_COLUMNS}
    out: list[tuple[int, float, float, float]] = []
    for line, cells in numbered[1:]:
        if len(cells) != len(POSITION_COLUMNS):
            r.fail(
                key,
                f"expected 4 values ({header}) on line {line} of {path.name}, "
                f"got {len(cells)}: {show(','.join(cells))}",
            )
        text = cells[column["frame"]]
        try:
            frame = int(text)
        except ValueError:
            frame = -1
        if not 0 <= frame <= _MAX_FRAME_NUMBER:
            r.fail(
                key,
                f"expected a frame number (an integer in 0..{_MAX_FRAME_NUMBER}) on line {line} of {path.name}, "
                f"got {show(text)}",
            )
        if out and frame <= out[-1][0]:
            r.fail(
                key,
                "expected frame numbers strictly increasing, "
                f"got {frame} after {out[-1][0]} on line {line} of {path.name}",
            )
        xyz = []
        for name in POSITION_COLUMNS[1:]:
            text = cells[column[name]]
            try:
                v = float(text)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                r.fail(
                    key,
                    f"expected a finite number of metres for {name} on line {line} of {path.name}, got {show(text)}",
                )
            xyz.append(v)
        out.append((frame, xyz[0], xyz[1], xyz[2]))
    if len(out) < 2:
        r.fail(key, f"expected at least 2 positions in {path.name}, got {len(out)}")
    length = sum(math.dist(a[1:], b[1:]) for a, b in itertools.pairwise(out))
    if not length > 0.0:
        r.fail(key, f"expected a path of positive length in {path.name}, got every position equal")
    if not math.isfinite(length):
        # Each coordinate is finite, but two can be more than the largest float apart.
        r.fail(
            key,
            f"expected a path of finite length in {path.name}, got positions too far apart to measure (an overflow)",
        )
    return tuple(out)


# ---------------------------------------------------------------------------------------------------
# Canonical form
# ---------------------------------------------------------------------------------------------------

"""The film scene file (docs/scene-format.md): examples, every validation rule, round trip and hash."""

from __future__ import annotations

import copy
import math
import random
import re
import tomllib
from pathlib import Path

import pytest
from tolerances import FEW_ULPS

from terrell.constants import SPEED_OF_LIGHT_M_S
from terrell.errors import InputError
from terrell.film import Look, load_scene, parse_scene

DOC = Path(__file__).resolve().parents[2] / "docs" / "scene-format.md"
BASE = Path("/scenes")
NAME = "test.toml"


def doc_examples() -> dict[str, str]:
    """The TOML blocks of docs/scene-format.md, by the name in the `<!-- example: NAME -->` line above."""
    text = DOC.read_text(encoding="utf-8")
    return dict(re.findall(r"<!-- example: ([\w-]+) -->\s*```toml\n(.*?)```", text, flags=re.S))


EXAMPLES = doc_examples()


def minimal() -> dict:
    return {
        "source": {"panorama": "pano.jpg"},
        "motion": {"kind": "uniform", "beta": 0.5},
        "film": {"duration_s": 2.0},
        "output": {"path": "out.mp4"},
    }


def parse(mapping: dict, base: Path = BASE):
    return parse_scene(mapping, base, name=NAME)


def with_(mapping: dict | None = None, **tables) -> dict:
    """``minimal()`` (or ``mapping``) with tables replaced (a dict) or updated (keys; None deletes a key)."""
    out = copy.deepcopy(mapping if mapping is not None else minimal())
    for table, change in tables.items():
        if isinstance(change, tuple):  # ("replace", value)
            out[table] = change[1]
            continue
        t = out.setdefault(table, {})
        for key, value in change.items():
            if value is None:
                t.pop(key, None)
            else:
                t[key] = value
    return out


def expect_error(mapping: dict, where: str, *phrases: str, base: Path = BASE) -> str:
    with pytest.raises(InputError) as info:
        parse(mapping, base)
    message = str(info.value)
    assert "\n" not in message, message
    assert message.startswith(f"'{NAME}': [{where}] "), message
    for phrase in phrases:
        assert phrase in message, message
    return message


# ---------------------------------------------------------------------------------------------------
# The documented examples
# ---------------------------------------------------------------------------------------------------


def test_doc_has_the_examples():
    assert set(EXAMPLES) == {"flight", "milky-way", "flight-360", "walk", "rig"}


def test_example_flight():
    s = parse(tomllib.loads(EXAMPLES["flight"]))
    assert s.source.kind == "panorama" and s.source.path == BASE / "summit-4096x2048.jpg"
    assert not s.source.recorded
    m = s.motion
    assert m.kind == "accelerate" and m.speed_of_light_m_s == SPEED_OF_LIGHT_M_S
    assert m.proper_acceleration_m_s2 == pytest.approx(SPEED_OF_LIGHT_M_S * math.atanh(0.99) / 10.0, rel=FEW_ULPS)
    assert math.tanh(m.proper_acceleration_m_s2 * 10.0 / m.speed_of_light_m_s) == pytest.approx(0.99, abs=FEW_ULPS)
    assert m.cruise_beta == 0.99 and m.beta is None and m.tau_s is None
    assert (s.direction.kind, s.direction.yaw, s.direction.pitch) == ("heading", 0.0, 0.0)
    assert s.camera.projection == "perspective" and s.camera.fov == math.pi / 2 and s.camera.size == (1920, 1080)
    assert s.camera.look == Look(0.0, 0.0, 0.0) and s.camera.fisheye_model is None
    c = s.colour
    assert (c.effects, c.spectrum, c.band_nm) == ("full", "dominant-wavelength", (360.0 / 1024.0, 830.0 * 1024.0))
    assert (c.exposure_ev, c.auto_exposure, c.exposure_smoothing_s, c.tonemap) == ("auto", "log-average", 0.5, "aces")
    assert (s.film.duration_s, s.film.fps, s.film.frame_count) == (12.0, 30.0, 360)
    assert (s.output.format, s.output.path, s.output.crf) == ("mp4", BASE / "flight.mp4", 18)


def test_example_milky_way_turns():
    s = parse(tomllib.loads(EXAMPLES["milky-way"]))
    assert s.source.path == BASE / "eso-milkyway-6000x3000.jpg"
    assert (s.motion.kind, s.motion.beta) == ("uniform", 0.9)
    d = s.direction
    assert d.kind == "keyframes" and d.yaw is None
    assert d.tau_s == (0.0, 5.0, 15.0)
    assert d.yaws == pytest.approx((0.0, 0.0, math.pi / 2), abs=FEW_ULPS)
    assert d.pitches == pytest.approx((0.0, 0.0, math.radians(20)), abs=FEW_ULPS)
    assert s.camera.fov == pytest.approx(math.radians(100))
    assert (s.colour.exposure_ev, s.colour.auto_exposure, s.colour.exposure_smoothing_s) == ("auto", "percentile", 1.0)
    assert s.colour.tonemap == "reinhard"
    assert (s.film.fps, s.film.frame_count) == (24.0, 480)
    assert s.output.format == "png" and s.output.crf is None
    assert s.output.path == BASE / "milky-way" / "frame-%06d.png"
    assert s.output.frame_path(7) == BASE / "milky-way" / "frame-000007.png"


def test_example_flight_360_is_flight_with_an_equirect_camera():
    flight = parse(tomllib.loads(EXAMPLES["flight"]))
    s = parse(tomllib.loads(EXAMPLES["flight-360"]))
    assert s.camera.projection == "equirect" and s.camera.fov is None and s.camera.size == (4096, 2048)
    assert s.motion == flight.motion and s.source == flight.source and s.direction == flight.direction
    assert s.colour == flight.colour and s.film == flight.film
    assert s.output.path == BASE / "flight-360.mp4"


def test_example_walk():
    s = parse(tomllib.loads(EXAMPLES["walk"]))
    src = s.source
    assert (src.kind, src.path, src.speed_m_s, src.recorded_fps, src.select) == (
        "video",
        BASE / "walk.mp4",
        1.4,
        None,
        "nearest",
    )
    assert src.recorded and src.first is None and src.positions is None
    assert (s.motion.beta, s.motion.speed_of_light_m_s) == (0.7, 2.0)
    assert s.camera.look == Look(math.pi, 0.0, 0.0)
    assert s.colour.exposure_ev == -1.0 and s.colour.tonemap is None  # EXR: linear
    assert s.output.format == "exr" and s.output.frame_path(3) == BASE / "walk-frames" / "back-00003.exr"


def test_example_rig(tmp_path):
    # The CSV is read when the scene is parsed: give it one.
    (tmp_path / "drive.csv").write_text("frame,x_m,y_m,z_m\n0,0,1.8,0\n25,0,1.8,10\n50,5,1.8,18\n", encoding="utf-8")
    s = parse(tomllib.loads(EXAMPLES["rig"]), tmp_path)
    src = s.source
    assert (src.kind, src.path, src.select) == ("rig", tmp_path / "rig.toml", "blend")
    assert src.recorded and src.positions == ((0, 0.0, 1.8, 0.0), (25, 0.0, 1.8, 10.0), (50, 5.0, 1.8, 18.0))
    assert s.direction.kind == "path"
    assert parse(s.to_dict(), tmp_path) == s


def test_defaults():
    s = parse(minimal())
    assert s.direction.kind == "heading" and (s.direction.yaw, s.direction.pitch) == (0.0, 0.0)
    assert s.camera.projection == "perspective" and s.camera.fov == math.pi / 2
    assert (s.camera.size, s.camera.sampling, s.camera.supersample) == ((1920, 1080), "anisotropic", 1)
    assert (s.colour.effects, s.colour.spectrum, s.colour.exposure_ev, s.colour.tonemap) == (
        "geometry",
        None,
        0.0,
        "clip",
    )
    assert s.film.fps == 30.0 and s.film.frame_count == 60 and s.film.frame_tau_s(30) == 1.0
    assert s.motion.speed_of_light_m_s == 299_792_458.0


def test_frame_count_includes_every_frame_before_the_end():
    s = parse(with_(film={"duration_s": 10.0, "fps": 29.97}))
    assert s.film.frame_count == 300  # τ = 299/29.97 = 9.977 s < 10 s
    assert parse(with_(film={"duration_s": 0.001, "fps": 24})).film.frame_count == 1


def test_keyframed_motion_and_fisheye():
    s = parse(
        with_(
            motion={"kind": "keyframes", "beta": [0, 0.9, 0.5], "tau_s": [0, 5, 10.5]},
            camera={"projection": "fisheye", "fov_deg": 360, "fisheye_model": "equisolid", "size": [1024, 1024]},
        )
    )
    assert (s.motion.tau_s, s.motion.betas, s.motion.beta) == ((0.0, 5.0, 10.5), (0.0, 0.9, 0.5), None)
    assert s.camera.fov == 2 * math.pi and s.camera.fisheye_model == "equisolid"
    assert parse(with_(camera={"projection": "fisheye"})).camera.fov == math.pi  # default 180°


def test_accelerate_with_proper_acceleration_and_slow_light():
    s = parse(
        with_(motion={"kind": "accelerate", "beta": None, "proper_acceleration_m_s2": 9.81, "speed_of_light_m_s": 10})
    )
    assert (s.motion.proper_acceleration_m_s2, s.motion.cruise_beta, s.speed_of_light_m_s) == (9.81, None, 10.0)


# ---------------------------------------------------------------------------------------------------
# Files and paths
# ---------------------------------------------------------------------------------------------------


def write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text, encoding="utf-8")
    return path


def test_paths_resolve_relative_to_the_scene_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "data" / "walk.csv", "frame,x_m,y_m,z_m\n1,0,0,0\n2,0,0,1\n")
    scene_file = write(
        tmp_path / "scenes" / "walk.toml",
        '[source]\nframes = "../data/frames/f-%03d.jpg"\npositions_csv = "../data/walk.csv"\n'
        '[motion]\nkind = "uniform"\nbeta = 0.5\n[direction]\nalong = "path"\n'
        f'[film]\nduration_s = 1\n[output]\npath = "{tmp_path / "abs" / "out.mp4"}"\n',
    )
    s = load_scene(Path("scenes") / "walk.toml")  # a relative path to the file itself
    assert s.source.path == tmp_path / "data" / "frames" / "f-%03d.jpg"
    assert s.source.frame_path(12) == tmp_path / "data" / "frames" / "f-012.jpg"
    assert s.source.positions_csv == tmp_path / "data" / "walk.csv"
    assert s.source.positions == ((1, 0.0, 0.0, 0.0), (2, 0.0, 0.0, 1.0))
    assert s.output.path == tmp_path / "abs" / "out.mp4"  # absolute stays
    assert s.direction.kind == "path"
    assert load_scene(scene_file) == s
    # the frame files and the output folder are not looked at while parsing
    assert not (tmp_path / "data" / "frames").exists() and not (tmp_path / "abs").exists()


def test_missing_files_other_than_the_csv_are_not_checked():
    s = parse(with_(source=("replace", {"video": "nowhere/walk.mp4", "speed_m_s": 1.0})))
    assert s.source.path == BASE / "nowhere" / "walk.mp4"


def test_toml_syntax_error_gives_its_line(tmp_path):
    f = write(tmp_path / "bad.toml", '[source]\npanorama = "a.jpg"\n\n[motion]\nkind = uniform\n')
    with pytest.raises(InputError) as info:
        load_scene(f)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"'{f}': TOML syntax error") and "line 5" in message


def test_unreadable_scene_files(tmp_path):
    with pytest.raises(InputError, match=r"cannot read the scene file") as info:
        load_scene(tmp_path / "missing.toml")
    assert "\n" not in str(info.value)
    f = tmp_path / "latin1.toml"
    f.write_bytes(b'[source]\npanorama = "caf\xe9.jpg"\n')
    with pytest.raises(InputError, match="not UTF-8"):
        load_scene(f)


def test_load_scene_errors_name_the_file(tmp_path):
    f = write(
        tmp_path / "s.toml",
        '[source]\npanorama = "a.jpg"\n[motion]\nkind = "uniform"\nbeta = 1\n'
        '[film]\nduration_s = 1\n[output]\npath = "o.mp4"\n',
    )
    with pytest.raises(InputError) as info:
        load_scene(f)
    assert str(info.value) == f"'{f}': [motion.beta] expected a speed β (units of c) in [0, 1), got 1"


# ---------------------------------------------------------------------------------------------------
# Positions CSV
# ---------------------------------------------------------------------------------------------------


def csv_scene(tmp_path: Path, text: str | None) -> dict:
    if text is not None:
        write(tmp_path / "walk.csv", text)
    return with_(source=("replace", {"video": "walk.mp4", "positions_csv": "walk.csv", "select": "blend"}))


def test_positions_csv_any_column_order_blank_lines_and_bom(tmp_path):
    s = parse(csv_scene(tmp_path, "\ufeffz_m, frame ,x_m,y_m\n\n3,0,1,1.6\n-1.5,7,2,1.6\n"), tmp_path)
    assert s.source.positions == ((0, 1.0, 1.6, 3.0), (7, 2.0, 1.6, -1.5))
    assert s.source.select == "blend"


@pytest.mark.parametrize(
    ("key", "value", "phrases"),
    [
        ("first", 1, ["positions_csv", "frame column"]),
        ("last", 9, ["positions_csv"]),
        ("recorded_fps", 30, ["only for speed_m_s"]),
    ],
)
def test_frame_range_keys_are_not_used_with_a_csv(tmp_path, key, value, phrases):
    write(tmp_path / "walk.csv", "frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,1\n")
    mapping = with_(source=("replace", {"frames": "f-%03d.png", "positions_csv": "walk.csv", key: value}))
    expect_error(mapping, f"source.{key}", *phrases, base=tmp_path)


@pytest.mark.parametrize(
    ("text", "phrases"),
    [
        (None, ["readable CSV", "walk.csv"]),
        ("", ["empty file"]),
        ("frame,x,y,z\n0,0,0,0\n1,1,0,0\n", ["header frame,x_m,y_m,z_m", "line 1", '"frame,x,y,z"']),
        ("frame,x_m,y_m,z_m,t_s\n0,0,0,0,0\n", ["header", "line 1"]),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0\n", ["4 values", "line 3"]),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n1.5,0,0,1\n", ["frame number", "line 3", '"1.5"']),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n-1,0,0,1\n", ["frame number", "line 3"]),
        ("frame,x_m,y_m,z_m\n5,0,0,0\n5,0,0,1\n", ["strictly increasing", "line 3"]),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n1,0,north,1\n", ["y_m", "line 3", '"north"']),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,inf\n", ["z_m", "line 3"]),
        ("frame,x_m,y_m,z_m\n0,0,0,0\n", ["at least 2 positions", "got 1"]),
        ("frame,x_m,y_m,z_m\n0,1,1,1\n1,1,1,1\n", ["positive length"]),
    ],
)
def test_positions_csv_errors(tmp_path, text, phrases):
    expect_error(csv_scene(tmp_path, text), "source.positions_csv", *phrases, base=tmp_path)


# ---------------------------------------------------------------------------------------------------
# Every rule: one line, naming the key
# ---------------------------------------------------------------------------------------------------

RECORDED_FRAMES = {"frames": "walk/f-%04d.jpg", "speed_m_s": 1.4, "recorded_fps": 30}

ERRORS = [
    # tables
    ("unknown table", with_(colr={"effects": "full"}), "colr", ["unknown table", "did you mean colour?"]),
    ("american spelling", with_(color={"effects": "full"}), "color", ["did you mean colour?"]),
    ("table not a table", with_(camera=("replace", 3)), "camera", ["expected a table", "got 3"]),
    ("missing table", {k: v for k, v in minimal().items() if k != "output"}, "output", ["required", "got nothing"]),
    ("unknown key", with_(camera={"fovdeg": 90}), "camera.fovdeg", ["unknown key", "did you mean fov_deg?"]),
    ("sub-table for a key", with_(camera={"look": {"yaw": 1}}), "camera.look", ["did you mean look_deg?"]),
    # numbers and types
    ("bool is not a number", with_(motion={"beta": True}), "motion.beta", ["got true"]),
    ("string is not a number", with_(motion={"beta": "0.9"}), "motion.beta", ['got "0.9"']),
    ("beta = 1", with_(motion={"beta": 1.0}), "motion.beta", ["[0, 1)", "got 1.0"]),
    ("negative beta", with_(motion={"beta": -0.1}), "motion.beta", ["got -0.1"]),
    ("nan", with_(motion={"beta": math.nan}), "motion.beta", ["got nan"]),
    ("fps 0", with_(film={"fps": 0}), "film.fps", ["(0, 240]", "got 0"]),
    ("fps 241", with_(film={"fps": 241}), "film.fps", ["got 241"]),
    ("huge integer", with_(film={"fps": 10**400}), "film.fps", ["(0, 240]"]),
    ("duration 0", with_(film={"duration_s": 0}), "film.duration_s", ["(0, 3200000000]"]),
    (
        "duration over a century",
        with_(film={"duration_s": 3.3e9, "time_scale": 1e8}),
        "film.duration_s",
        ["got 3300000000"],
    ),
    (
        "too many frames",
        with_(film={"duration_s": 1e6, "fps": 30}),
        "film.duration_s",
        ["at most 26000000 frames", "got 3e+07"],
    ),
    (
        "time scale tiny",
        with_(film={"time_scale": 1e-300}),
        "film.duration_s",
        ["at most 26000000 frames", "got 6e+301"],
    ),
    ("time scale 0", with_(film={"time_scale": 0}), "film.time_scale", ["(0, 1000000000000]"]),
    ("sky stars not a magnitude", with_(sky={"stars": "bright"}), "sky.stars", ["magnitude"]),
    ("sky frame", with_(sky={"frame": "ecliptic"}), "sky.frame", ['"galactic"']),
    ("sky radiance 0", with_(sky={"panorama_radiance": 0}), "sky.panorama_radiance", ["got 0"]),
    ("duration missing", with_(film={"duration_s": None, "fps": 30}), "film.duration_s", ["required", "got nothing"]),
    ("speed of light 0", with_(motion={"speed_of_light_m_s": 0}), "motion.speed_of_light_m_s", ["(0, ∞) m/s"]),
    ("speed of light inf", with_(motion={"speed_of_light_m_s": math.inf}), "motion.speed_of_light_m_s", ["got inf"]),
    # camera
    ("size zero", with_(camera={"size": [0, 720]}), "camera.size", ["1..32768", "got [0, 720]"]),
    ("size too big", with_(camera={"size": [32770, 10]}), "camera.size", ["1..32768"]),
    ("size float", with_(camera={"size": [1280.0, 720]}), "camera.size", ["whole numbers"]),
    ("size one value", with_(camera={"size": [1280]}), "camera.size", ["2 values", "got 1"]),
    ("odd size for mp4", with_(camera={"size": [1281, 720]}), "camera.size", ["even", "H.264"]),
    ("perspective fov 180", with_(camera={"fov_deg": 180}), "camera.fov_deg", ["(0, 180)°"]),
    ("perspective fov 0", with_(camera={"fov_deg": 0}), "camera.fov_deg", ["got 0"]),
    ("fisheye fov 361", with_(camera={"projection": "fisheye", "fov_deg": 361}), "camera.fov_deg", ["(0, 360]°"]),
    (
        "fov with equirect",
        with_(camera={"projection": "equirect", "fov_deg": 90}),
        "camera.fov_deg",
        ["equirect", "remove it"],
    ),
    (
        "fisheye model with perspective",
        with_(camera={"fisheye_model": "equisolid"}),
        "camera.fisheye_model",
        ['"fisheye"'],
    ),
    (
        "bad projection",
        with_(camera={"projection": "Perspective"}),
        "camera.projection",
        ['did you mean "perspective"?'],
    ),
    ("look pitch", with_(camera={"look_deg": [0, 95, 0]}), "camera.look_deg", ["pitch in [-90, 90]", "pitch 95"]),
    ("look two values", with_(camera={"look_deg": [180, 0]}), "camera.look_deg", ["3 values"]),
    ("look not a list", with_(camera={"look_deg": "back"}), "camera.look_deg", ['got "back"']),
    ("supersample 0", with_(camera={"supersample": 0}), "camera.supersample", ["1..16"]),
    ("bad sampling", with_(camera={"sampling": "nearest"}), "camera.sampling", ['"anisotropic"']),
    # motion
    ("kind missing", with_(motion={"kind": None}), "motion.kind", ["required"]),
    ("kind typo", with_(motion={"kind": "uniformm"}), "motion.kind", ['did you mean "uniform"?']),
    (
        "beta with accelerate",
        with_(motion={"kind": "accelerate", "proper_acceleration_m_s2": 9.81}),
        "motion.beta",
        ['kind = "uniform"', "remove it"],
    ),
    (
        "acceleration 0",
        with_(motion={"kind": "accelerate", "beta": None, "proper_acceleration_m_s2": 0}),
        "motion.proper_acceleration_m_s2",
        ["(0, ∞) m/s²"],
    ),
    (
        "neither acceleration",
        with_(motion={"kind": "accelerate", "beta": None}),
        "motion",
        ["proper_acceleration_m_s2", "reach_beta", "neither"],
    ),
    (
        "both accelerations",
        with_(
            motion={
                "kind": "accelerate",
                "beta": None,
                "proper_acceleration_m_s2": 1,
                "reach_beta": 0.9,
                "in_proper_time_s": 2,
            }
        ),
        "motion.reach_beta",
        ["got both proper_acceleration_m_s2 and reach_beta"],
    ),
    (
        "reach without time",
        with_(motion={"kind": "accelerate", "beta": None, "reach_beta": 0.9}),
        "motion.in_proper_time_s",
        ["required with reach_beta"],
    ),
    (
        "time without reach",
        with_(motion={"kind": "accelerate", "beta": None, "in_proper_time_s": 3}),
        "motion.reach_beta",
        ["required with in_proper_time_s"],
    ),
    (
        "reach 0",
        with_(motion={"kind": "accelerate", "beta": None, "reach_beta": 0, "in_proper_time_s": 3}),
        "motion.reach_beta",
        ["(0, 1)"],
    ),
    (
        "cruise below reach",
        with_(
            motion={"kind": "accelerate", "beta": None, "reach_beta": 0.9, "in_proper_time_s": 3, "cruise_beta": 0.5}
        ),
        "motion.cruise_beta",
        ["≥ reach_beta", "[0.9, 1)"],
    ),
    (
        "cruise 1",
        with_(motion={"kind": "accelerate", "beta": None, "proper_acceleration_m_s2": 9.8, "cruise_beta": 1}),
        "motion.cruise_beta",
        ["(0, 1)"],
    ),
    ("cruise with uniform", with_(motion={"cruise_beta": 0.5}), "motion.cruise_beta", ['kind = "accelerate"']),
    ("tau with uniform", with_(motion={"tau_s": [0, 1]}), "motion.tau_s", ['kind = "keyframes"']),
    (
        "keyframes not from 0",
        with_(motion={"kind": "keyframes", "tau_s": [1, 2], "beta": [0, 0.5]}),
        "motion.tau_s",
        ["from 0", "got [1, 2] (starting at 1)"],
    ),
    (
        "keyframes not increasing",
        with_(motion={"kind": "keyframes", "tau_s": [0, 2, 2], "beta": [0, 0.5, 0.6]}),
        "motion.tau_s",
        ["strictly increasing", "(2 at index 2 after 2)"],
    ),
    ("one keyframe", with_(motion={"kind": "keyframes", "tau_s": [0], "beta": [0.5]}), "motion.tau_s", ["at least 2"]),
    (
        "keyframe lengths",
        with_(motion={"kind": "keyframes", "tau_s": [0, 1, 2], "beta": [0, 0.5]}),
        "motion.beta",
        ["3 values (one per tau_s)", "got 2"],
    ),
    (
        "keyframe beta range",
        with_(motion={"kind": "keyframes", "tau_s": [0, 1], "beta": [0, 1.5]}),
        "motion.beta",
        ["1.5 at index 1"],
    ),
    (
        "keyframe beta a number",
        with_(motion={"kind": "keyframes", "tau_s": [0, 1], "beta": 0.5}),
        "motion.beta",
        ["a list of speeds"],
    ),
    # source
    (
        "no source",
        with_(source=("replace", {"select": "nearest"})),
        "source",
        ["one of panorama, frames, video or rig", "got none"],
    ),
    ("two sources", with_(source={"video": "a.mp4"}), "source.video", ["got both panorama and video"]),
    ("empty path", with_(source={"panorama": ""}), "source.panorama", ['got ""']),
    ("panorama with speed", with_(source={"speed_m_s": 1.4}), "source.speed_m_s", ["recorded source", "remove it"]),
    ("panorama with select", with_(source={"select": "blend"}), "source.select", ["recorded source"]),
    (
        "pattern without %d",
        with_(source=("replace", RECORDED_FRAMES | {"frames": "walk/f.jpg"})),
        "source.frames",
        ["one %d"],
    ),
    (
        "pattern with two %d",
        with_(source=("replace", RECORDED_FRAMES | {"frames": "w%d/f-%04d.jpg"})),
        "source.frames",
        ["one %d"],
    ),
    (
        "pattern with %s",
        with_(source=("replace", RECORDED_FRAMES | {"frames": "w%s/f-%04d.jpg"})),
        "source.frames",
        ["one %d"],
    ),
    (
        "recorded without positions",
        with_(source=("replace", {"video": "a.mp4"})),
        "source",
        ["speed_m_s or positions_csv", "neither"],
    ),
    (
        "recorded with both",
        with_(source=("replace", {"video": "a.mp4", "speed_m_s": 1, "positions_csv": "p.csv"})),
        "source.speed_m_s",
        ["got both speed_m_s and positions_csv"],
    ),
    (
        "frames without recorded fps",
        with_(source=("replace", {"frames": "walk/f-%04d.jpg", "speed_m_s": 1.4})),
        "source.recorded_fps",
        ["required with speed_m_s and frames"],
    ),
    ("speed 0", with_(source=("replace", RECORDED_FRAMES | {"speed_m_s": 0})), "source.speed_m_s", ["(0, ∞) m/s"]),
    (
        "last before first",
        with_(source=("replace", RECORDED_FRAMES | {"first": 10, "last": 5})),
        "source.last",
        ["10..1000000000"],
    ),
    ("negative first", with_(source=("replace", RECORDED_FRAMES | {"first": -1})), "source.first", ["0..1000000000"]),
    (
        "first with video",
        with_(source=("replace", {"video": "a.mp4", "speed_m_s": 1, "first": 1})),
        "source.first",
        ["frames source"],
    ),
    (
        "bad select",
        with_(source=("replace", RECORDED_FRAMES | {"select": "mix"})),
        "source.select",
        ['"nearest", "blend"'],
    ),
    # direction
    (
        "along path with a panorama",
        with_(direction={"along": "path"}),
        "direction.along",
        ["recorded source", "single panorama"],
    ),
    (
        "along path with speed",
        with_(source=("replace", RECORDED_FRAMES), direction={"along": "path"}),
        "direction.along",
        ["positions_csv", "heading_deg"],
    ),
    ("along something else", with_(direction={"along": "road"}), "direction.along", ['"path"', 'got "road"']),
    (
        "heading and along",
        with_(direction={"heading_deg": [0, 0], "along": "path"}),
        "direction.along",
        ["got both heading_deg and along"],
    ),
    ("heading pitch", with_(direction={"heading_deg": [0, 91]}), "direction.heading_deg", ["pitch 91"]),
    ("heading three values", with_(direction={"heading_deg": [0, 0, 0]}), "direction.heading_deg", ["2 values"]),
    (
        "heading keyframe lengths",
        with_(direction={"heading_keyframes": {"tau_s": [0, 1], "yaw_deg": [0, 10, 20]}}),
        "direction.heading_keyframes.yaw_deg",
        ["2 values (one per tau_s)"],
    ),
    (
        "heading keyframe key",
        with_(direction={"heading_keyframes": {"tau_s": [0, 1], "yaw": [0, 1]}}),
        "direction.heading_keyframes.yaw",
        ["did you mean yaw_deg?"],
    ),
    (
        "heading keyframe pitch",
        with_(direction={"heading_keyframes": {"tau_s": [0, 1], "yaw_deg": [0, 1], "pitch_deg": [0, -100]}}),
        "direction.heading_keyframes.pitch_deg",
        ["[-90, 90]"],
    ),
    (
        "heading keyframe times",
        with_(direction={"heading_keyframes": {"tau_s": [0, -1], "yaw_deg": [0, 1]}}),
        "direction.heading_keyframes.tau_s",
        ["-1 at index 1"],
    ),
    (
        "heading keyframes not a table",
        with_(direction={"heading_keyframes": [0, 1]}),
        "direction.heading_keyframes",
        ["expected a table"],
    ),
    # colour
    ("bad effects", with_(colour={"effects": "relativistic"}), "colour.effects", ['"geometry"', '"full"']),
    ("exposure Auto", with_(colour={"exposure_ev": "Auto"}), "colour.exposure_ev", ['did you mean "auto"?']),
    ("exposure too big", with_(colour={"exposure_ev": 2000}), "colour.exposure_ev", ["[-1000, 1000]"]),
    ("exposure bool", with_(colour={"exposure_ev": False}), "colour.exposure_ev", ["got false"]),
    (
        "auto method with fixed exposure",
        with_(colour={"auto_exposure": "percentile"}),
        "colour.auto_exposure",
        ['exposure_ev = "auto"'],
    ),
    (
        "smoothing with fixed exposure",
        with_(colour={"exposure_smoothing_s": 1}),
        "colour.exposure_smoothing_s",
        ['exposure_ev = "auto"'],
    ),
    (
        "negative smoothing",
        with_(colour={"exposure_ev": "auto", "exposure_smoothing_s": -1}),
        "colour.exposure_smoothing_s",
        ["[0, 3200000000] s"],
    ),
    (
        "bad auto method",
        with_(colour={"exposure_ev": "auto", "auto_exposure": "mean"}),
        "colour.auto_exposure",
        ['"log-average"'],
    ),
    (
        "spectrum with geometry",
        with_(colour={"spectrum": "sigmoid"}),
        "colour.spectrum",
        ['effects = "doppler" or "full"'],
    ),
    ("bad spectrum", with_(colour={"effects": "full", "spectrum": "rainbow"}), "colour.spectrum", ['"sigmoid"']),
    ("band not covering", with_(colour={"effects": "full", "band_nm": [400, 830]}), "colour.band_nm", ["min ≤ 360"]),
    (
        "band with sigmoid",
        with_(colour={"effects": "full", "spectrum": "sigmoid", "band_nm": [36, 8300]}),
        "colour.band_nm",
        ["dominant-wavelength"],
    ),
    ("bad tonemap", with_(colour={"tonemap": "filmic"}), "colour.tonemap", ['"aces"']),
    ("tonemap with exr", with_(output={"path": "f-%04d.exr"}, colour={"tonemap": "aces"}), "colour.tonemap", ["EXR"]),
    # output
    ("output png without pattern", with_(output={"path": "flight.png"}), "output.path", ['"flight-%05d.png"']),
    ("output mov", with_(output={"path": "flight.mov"}), "output.path", ['".mp4"', 'got "flight.mov"']),
    ("pattern jpg", with_(output={"path": "f-%04d.jpg"}), "output.path", ['".png" or ".exr"']),
    ("format mismatch", with_(output={"path": "flight.mp4", "format": "png"}), "output.format", ['expected "mp4"']),
    (
        "pattern format mismatch",
        with_(output={"path": "f-%04d.png", "format": "exr"}),
        "output.format",
        ['expected "png"'],
    ),
    ("mp4 folder", with_(output={"path": "frames/", "format": "mp4"}), "output.path", [".mp4"]),
    ("bad format", with_(output={"path": "frames/", "format": "gif"}), "output.format", ['"mp4", "png", "exr"']),
    ("crf with png", with_(output={"path": "frames/", "crf": 20}), "output.crf", ["MP4"]),
    ("crf 52", with_(output={"crf": 52}), "output.crf", ["0..51"]),
    ("output path missing", with_(output={"path": None, "format": "png"}), "output.path", ["required"]),
]


@pytest.mark.parametrize(("mapping", "where", "phrases"), [e[1:] for e in ERRORS], ids=[e[0] for e in ERRORS])
def test_errors_name_the_key_in_one_line(mapping, where, phrases):
    message = expect_error(mapping, where, *phrases)
    assert re.search(r", got ", message) or "got nothing" in message, message


def test_error_without_a_name_says_scene():
    with pytest.raises(InputError, match=r"^'<scene>': \[motion.beta\] "):
        parse_scene(with_(motion={"beta": 2}), BASE)


def test_odd_sizes_are_fine_for_frame_sequences():
    assert parse(with_(camera={"size": [1281, 721]}, output={"path": "frames/"})).camera.size == (1281, 721)


def test_output_forms():
    out = parse(with_(output={"path": "frames", "format": "exr"}), BASE).output
    assert (out.format, out.path) == ("exr", BASE / "frames" / "frame-%06d.exr")
    out = parse(with_(output={"path": "100%%/f-%03d.PNG"})).output
    assert out.format == "png" and out.frame_path(5) == BASE / "100%" / "f-005.PNG"
    out = parse(with_(output={"path": "Flight.MP4", "crf": 0})).output
    assert (out.format, out.crf) == ("mp4", 0)
    with pytest.raises(ValueError):
        out.frame_path(0)


# ---------------------------------------------------------------------------------------------------
# Round trip and hash
# ---------------------------------------------------------------------------------------------------


def variants(tmp_path: Path) -> list:
    write(tmp_path / "walk.csv", "frame,x_m,y_m,z_m\n0,0,1.6,0\n30,0.1,1.6,1.4\n60,0.3,1.6,2.7\n")
    write(tmp_path / "drive.csv", "frame,x_m,y_m,z_m\n0,0,1.8,0\n25,0,1.8,10\n50,5,1.8,18\n")  # example "rig"
    scenes = [parse(tomllib.loads(text), tmp_path) for text in EXAMPLES.values()]
    scenes += [
        parse(minimal(), tmp_path),
        parse(csv_scene(tmp_path, None) | {"direction": {"along": "path"}}, tmp_path),
        parse(with_(source=("replace", RECORDED_FRAMES | {"first": 3, "last": 90})), tmp_path),
        parse(
            with_(
                motion={"kind": "keyframes", "beta": [0, 0.31, 0.7], "tau_s": [0, 0.1, 7.3]},
                direction={"heading_keyframes": {"tau_s": [0, 3.3], "yaw_deg": [12.7, -361.1]}},
                camera={"projection": "fisheye", "fov_deg": 197.3, "look_deg": [33.3, -12.9, 0.1], "size": [999, 777]},
                colour={"effects": "doppler", "spectrum": "gaussian", "exposure_ev": "auto", "exposure_smoothing_s": 0},
                output={"path": "out/"},
            ),
            tmp_path,
        ),
        parse(with_(motion={"kind": "accelerate", "beta": None, "reach_beta": 0.7, "in_proper_time_s": 3.3}), tmp_path),
        # A century of proper time shown fast, with stars to magnitude 6, the CMB and a turned sky.
        parse(
            with_(
                film={"duration_s": 2.4e8, "fps": 30, "time_scale": 1.2e7},
                sky={
                    "stars": 6.0,
                    "cmb": True,
                    "frame": "galactic",
                    "rotation_deg": [3.0, -2.0, 0.5],
                    "panorama_radiance": 1e-8,
                },
            ),
            tmp_path,
        ),  # fmt: skip
        parse(with_(sky={"stars": True}), tmp_path),
    ]
    return scenes


def test_round_trip(tmp_path):
    for scene in variants(tmp_path):
        d = scene.to_dict()
        assert parse_scene(d, "/somewhere/else") == scene
        assert tomllib.loads(toml_dumps(d)) == d  # only TOML types
        assert parse_scene(tomllib.loads(toml_dumps(d)), "/x") == scene


def test_degrees_round_trip_exactly():
    """Scene.to_dict() writes angles that read back as exactly the radians parsed, and the degrees a
    person wrote (90, 100, 0.1) as they were written."""
    rng = random.Random(1)
    for _ in range(400):
        yaw = rng.uniform(-720, 720) if rng.random() < 0.8 else round(rng.uniform(-360, 360), rng.randrange(4))
        pitch = rng.uniform(-90, 90) if rng.random() < 0.8 else round(rng.uniform(-90, 90), rng.randrange(4))
        roll = rng.uniform(-720, 720)
        scene = parse(with_(camera={"look_deg": [yaw, pitch, roll]}))
        written = scene.to_dict()["camera"]["look_deg"]
        assert [math.radians(a) for a in written] == [
            scene.camera.look.yaw,
            scene.camera.look.pitch,
            scene.camera.look.roll,
        ]
    for degrees in (90, 100, 0.1):
        assert parse(with_(camera={"look_deg": [degrees, 0, 0]})).to_dict()["camera"]["look_deg"][0] == degrees


def test_scene_hash_is_stable_and_sensitive(tmp_path):
    s = parse(tomllib.loads(EXAMPLES["flight"]))
    assert (
        s.scene_hash()
        == parse(tomllib.loads(EXAMPLES["flight"])).scene_hash()
        == parse_scene(s.to_dict(), "/x").scene_hash()
    )
    # a golden value: the same on every run and machine (update it, and SCENE_FORMAT_VERSION if the
    # meaning changed, when the canonical form changes on purpose; last: the default band became
    # 0.35 nm–0.85 mm, issue 27)
    assert s.scene_hash() == "60f32ff0ec5656428ff3b9b17fd4f873ca268a966a62c54289e5812159cda349"
    assert re.fullmatch(r"[0-9a-f]{64}", s.scene_hash())
    changed = tomllib.loads(EXAMPLES["flight"])
    changed["film"]["fps"] = 31
    assert parse(changed).scene_hash() != s.scene_hash()
    hashes = {v.scene_hash() for v in variants(tmp_path)}
    assert len(hashes) == len(variants(tmp_path))


def test_scene_hash_covers_the_positions_content(tmp_path):
    mapping = csv_scene(tmp_path, "frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,1\n")
    before = parse(mapping, tmp_path)
    write(tmp_path / "walk.csv", "frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,2\n")
    after = parse(mapping, tmp_path)
    assert before.to_dict() == after.to_dict() and before != after
    assert before.scene_hash() != after.scene_hash()


def test_scene_is_frozen():
    s = parse(minimal())
    with pytest.raises(AttributeError):
        s.film = None  # type: ignore[misc]
    assert hash(s.camera) == hash(parse(minimal()).camera)


def toml_dumps(d: dict) -> str:
    """A tiny TOML writer for the canonical mapping (tables of scalars, lists and one inline table)."""

    def value(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(v, float):
            return repr(v)
        if isinstance(v, int):
            return str(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{k} = {value(x)}" for k, x in v.items()) + " }"
        raise TypeError(type(v))

    return "".join(f"[{t}]\n" + "".join(f"{k} = {value(v)}\n" for k, v in keys.items()) for t, keys in d.items())


def test_a_time_scale_spaces_the_frames_in_proper_time(tmp_path):
    # [film] time_scale: seconds of proper time per second of film; frames at τ = i·time_scale/fps.
    scene = parse(with_(film={"duration_s": 2.4e8, "fps": 30, "time_scale": 1.2e7}), tmp_path)
    assert scene.film.frame_count == 600 and scene.film.frame_tau_s(1) == 4e5
    # Without it a scene's canonical form, and so its hash, is what it was before time_scale existed.
    assert "time_scale" not in parse(minimal(), tmp_path).to_dict()["film"]
    assert "sky" not in parse(minimal(), tmp_path).to_dict()


def test_a_sky_alone_with_a_magnitude_limit_of_zero_round_trips(tmp_path):
    # stars = 0 is a magnitude limit (not false): a sky on black, without [source].
    mapping = with_(sky={"stars": 0.0})
    del mapping["source"]
    scene = parse(mapping, tmp_path)
    assert scene.source.kind == "sky-only" and scene.sky.magnitude_limit == 0.0
    assert parse_scene(scene.to_dict(), "/elsewhere") == scene

"""No traceback, ever, from the scene reader: the documented scenes with values, types, keys and tables
changed, their TOML text edited, and fuzzed positions CSVs are each parsed or refused in one line; a
scene parsed reads back from its canonical form and its motion is accepted by the kinematics, and a
recording made from a CSV locates every distance and gives a finite direction (``tests/fuzzing.py``).
Then one regression test for each bug the fuzzing found.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from fuzzing import TARGETS, check, fuzz_settings
from hypothesis import given
from tolerances import ROUNDOFF

from terrell.errors import InputError
from terrell.film import load_scene, parse_scene
from terrell.film.recording import Recording

# --- fuzzing ----------------------------------------------------------------------------------------


@fuzz_settings(60)
@given(case=TARGETS["scene"].strategy())
def test_fuzzed_scene_mappings(case):
    check(case)


@fuzz_settings(40)
@given(case=TARGETS["scene-text"].strategy())
def test_fuzzed_scene_texts(case):
    check(case)


@fuzz_settings(40)
@given(case=TARGETS["positions-csv"].strategy())
def test_fuzzed_positions_csvs(case):
    check(case)


# --- regressions: one per bug the fuzzing found -----------------------------------------------------

NAME = "scene.toml"


def video_scene(**source) -> dict:
    return {
        "source": {"video": "walk.mp4", **source},
        "motion": {"kind": "uniform", "beta": 0.5, "speed_of_light_m_s": 3.0},
        "film": {"duration_s": 1.0},
        "output": {"path": "out.mp4"},
    }


def refused(mapping: dict, base: Path, where: str) -> str:
    with pytest.raises(InputError) as info:
        parse_scene(mapping, base, name=NAME)
    message = str(info.value)
    assert message.splitlines() == [message] and message.startswith(f"'{NAME}': [{where}] "), message
    return message


def csv_scene(tmp_path: Path, text: str) -> dict:
    (tmp_path / "walk.csv").write_text(text, encoding="utf-8")
    return video_scene(positions_csv="walk.csv")


def test_toml_nested_too_deeply_is_a_syntax_error(tmp_path):
    """Arrays nested a few hundred deep exhausted tomllib's recursion (RecursionError)."""
    path = tmp_path / NAME
    path.write_text("deep = " + "[" * 1000 + "]" * 1000 + "\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"TOML syntax error: arrays or inline tables nested too deeply") as info:
        load_scene(path)
    assert str(info.value).splitlines() == [str(info.value)]


@pytest.mark.parametrize("frame", [10**9 + 1, 2**63, 10**30])
def test_csv_frame_numbers_beyond_a_billion_are_refused(tmp_path, frame):
    """A frame number beyond 64 bits was read, and the recording's int64 array overflowed."""
    message = refused(
        csv_scene(tmp_path, f"frame,x_m,y_m,z_m\n0,0,0,0\n{frame},0,0,1\n"), tmp_path, "source.positions_csv"
    )
    assert "expected a frame number (an integer in 0..1000000000) on line 3" in message


def test_csv_path_too_long_for_a_float_is_refused(tmp_path):
    """Finite coordinates more than the largest float apart gave a path of infinite length."""
    message = refused(
        csv_scene(tmp_path, "frame,x_m,y_m,z_m\n0,-1e308,0,0\n1,1e308,0,0\n"), tmp_path, "source.positions_csv"
    )
    assert "expected a path of finite length in walk.csv" in message


@pytest.mark.parametrize("scale", [1e-300, 1e200])
def test_recording_measures_tiny_and_huge_paths_as_the_scene_does(tmp_path, scale):
    """numpy's norm squares the coordinates: 1e-300 m steps measured 0 (a path the scene had found of
    positive length), 1e200 m steps overflowed with a RuntimeWarning."""
    rows = "".join(f"{k},{k * scale!r},0,{2 * k * scale!r}\n" for k in range(3))
    scene = parse_scene(csv_scene(tmp_path, "frame,x_m,y_m,z_m\n" + rows), tmp_path)
    recording = Recording(scene.source)
    assert recording.length_m == pytest.approx(2 * math.hypot(scale, 2 * scale), rel=ROUNDOFF)
    yaw, pitch = recording.tangent(recording.length_m / 2)
    assert yaw == pytest.approx(math.atan2(1.0, 2.0), abs=ROUNDOFF) and pitch == 0.0


def test_tangent_where_the_camera_stood_still_is_the_nearest_direction(tmp_path):
    """The first two and the last two positions equal (the camera still at the start and the end): the
    path's direction there was 0/0 (NaN, with a RuntimeWarning)."""
    text = "frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,0\n2,1,0,0\n3,1,0,1\n4,1,0,1\n"
    recording = Recording(parse_scene(csv_scene(tmp_path, text), tmp_path).source)
    assert recording.tangent(0.0) == (pytest.approx(math.pi / 2), 0.0)  # along +x, the first move
    assert recording.tangent(recording.length_m) == (0.0, 0.0)  # along +z, the last move
    assert np.isfinite(recording.tangent(-1.0)).all()


def test_unknown_user_in_a_path_is_kept_as_written(tmp_path):
    """ "~no-such-user/x.jpg": pathlib's expanduser raised RuntimeError; a shell keeps such a path."""
    mapping = video_scene() | {"source": {"panorama": "~no-such-user/x.jpg"}}
    scene = parse_scene(mapping, tmp_path, name=NAME)
    assert scene.source.path == tmp_path / "~no-such-user" / "x.jpg"


@pytest.mark.parametrize(
    ("table", "key", "value"),
    [
        ("source", "positions_csv", "a\x00b.csv"),
        ("source", "panorama", "a\x00b.jpg"),
        ("output", "path", "o\x00ut.mp4"),
    ],
)
def test_paths_with_a_nul_character_are_refused(tmp_path, table, key, value):
    """A NUL in positions_csv made open() raise ValueError; one in another path was accepted, to fail
    the same way when the file was opened."""
    mapping = video_scene(positions_csv="walk.csv") if key == "positions_csv" else video_scene(speed_m_s=1.0)
    if key == "panorama":
        mapping["source"] = {}
    mapping[table][key] = value
    (tmp_path / "walk.csv").write_text("frame,x_m,y_m,z_m\n0,0,0,0\n1,0,0,1\n", encoding="utf-8")
    assert "a path cannot hold a NUL character" in refused(mapping, tmp_path, f"{table}.{key}")

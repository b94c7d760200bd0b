"""``terrell plan`` and the resolution warning of ``terrell render`` and ``terrell movie``.

The numbers are checked against the closed form written out here: a perspective view's requirement
at a pixel is D = γ(1 − β cos θ′) times its radial density f/cos²θ (docs/design.md §10), and looking
back the maximum is at the corners.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import warnings
from pathlib import Path
from xml.etree import ElementTree

import cv2
import numpy as np
import pytest
from tolerances import ROUNDOFF

import terrell
from terrell.cli.main import main
from terrell.cli.plan import SHORTFALL_WARNING, warn_if_short_film
from terrell.film.scene_file import load_scene
from terrell.plan import SourceResolutionWarning

SUMMIT = str(terrell.bundled_panorama_path())
BACK = ["--beta", "0.99", "--look", "180,0,0", "--heading", "0,0"]
HD = ["--size", "1920x1080", "--fov", "90"]

#: The report's worst direction lies within this (degrees) of straight back, on the panorama a few degrees
#: round yaw 180°.
WORST_DIRECTION_DEG = 5.0
#: A film frame's requirement against the closed form at β = tanh η: β from the rapidity carries ~γ²ε,
#: which D and γ amplify; a wide margin.
TANH_REQUIREMENT_RTOL = 1e-9
#: The detail preset's shots lie within this of straight back (degrees), where the view needs most.
DETAIL_SPREAD_DEG = 20.0


def _plan(capsys, argv: list[str]) -> str:
    code = main(["plan", *argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    return out


def _plan_json(capsys, argv: list[str]) -> dict:
    return json.loads(_plan(capsys, [*argv, "--json"]))


def _corner_requirement(beta: float, width: int, height: int, fov_deg: float) -> float:
    """D·f/cos²θ at the corner pixel's centre of a view looking straight back, px/deg."""
    focal = 0.5 * width / math.tan(math.radians(fov_deg) / 2)
    x, y = 0.5 * width - 0.5, 0.5 * height - 0.5  # from the centre to the corner pixel's centre
    cos_axis = focal / math.sqrt(x * x + y * y + focal * focal)
    # Looking back, the angle from the motion is π minus the angle from the axis.
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    doppler = gamma * (1.0 + beta * cos_axis)
    return doppler * focal / cos_axis**2 * math.pi / 180


def _no_temporaries(folder: Path) -> None:
    assert not [p.name for p in folder.iterdir() if ".tmp-" in p.name]


# --- the plan of one view ------------------------------------------------------------------------------


def test_json_of_the_summit_looking_back(capsys):
    report = _plan_json(capsys, [SUMMIT, *BACK, *HD])
    assert {"required_px_per_deg", "source_px_per_deg", "shortfall", "worst", "frames"} <= set(report)
    assert report["required_px_per_deg"] == pytest.approx(_corner_requirement(0.99, 1920, 1080, 90.0), rel=ROUNDOFF)
    assert report["source_px_per_deg"] == pytest.approx(4096 / 360, rel=ROUNDOFF)
    assert report["shortfall"] == pytest.approx(
        report["required_px_per_deg"] / report["source_px_per_deg"], rel=ROUNDOFF
    )
    assert report["frames"] == 1
    assert report["source"]["size"] == [4096, 2048]
    # The worst direction is on the panorama a few degrees round yaw 180°.
    assert abs(abs(report["worst"]["yaw_deg"]) - 180.0) < WORST_DIRECTION_DEG
    assert abs(report["worst"]["pitch_deg"]) < WORST_DIRECTION_DEG
    # The centre: D = √((1 + β)/(1 − β)) behind, times f.
    centre = math.sqrt(1.99 / 0.01) * 960.0 * math.pi / 180
    assert report["centre_px_per_deg"] == pytest.approx(centre, rel=ROUNDOFF)
    assert report["short_fraction"] == report["short_fraction_2x"] == 1.0
    width, height = report["equirect_needed"]
    assert width == 2 * height and width / 360 >= report["required_px_per_deg"]


def test_text_says_the_same(capsys):
    out = _plan(capsys, [SUMMIT, *BACK, *HD])
    report = _plan_json(capsys, [SUMMIT, *BACK, *HD])
    assert f"{report['required_px_per_deg']:.4g} px/deg" in out
    assert f"shortfall: {report['shortfall']:.3g}x" in out
    assert "4096x2048" in out


def test_without_a_source(capsys):
    report = _plan_json(capsys, ["--beta", "0", "--size", "640x360"])
    assert "source_px_per_deg" not in report and "shortfall" not in report
    assert report["required_px_per_deg"] == pytest.approx(_corner_requirement(0.0, 640, 360, 90.0), rel=ROUNDOFF)


def test_map_is_written(capsys, tmp_path):
    target = tmp_path / "map.png"
    report = _plan_json(
        capsys,
        [
            SUMMIT,
            "--beta",
            "0.9",
            "--projection",
            "equirect",
            "--size",
            "1024x512",
            "--map",
            str(target),
            "--map-height",
            "90",
        ],
    )
    assert report["map"] == str(target)
    picture = cv2.imread(str(target), cv2.IMREAD_COLOR)
    assert picture is not None and picture.shape[1] == 180 and picture.shape[0] > 90
    # An equirect view sees the whole sphere: no cell in the unseen grey.
    assert not np.all(picture[:90] == 48, axis=-1).any()
    _no_temporaries(tmp_path)


def test_papywizard_presets(capsys, tmp_path):
    target = tmp_path / "shots.xml"
    report = _plan_json(capsys, [SUMMIT, *BACK, *HD, "--papywizard", str(target), "--focal-mm", "24", "--portrait"])
    shots = report["papywizard"]
    root = ElementTree.parse(target).getroot()
    presets = root.findall("preset")
    # 24 mm gives 70 px/deg, the view needs ~450: the whole sphere at 24 mm and the region behind longer.
    assert [p["focal_mm"] for p in shots["presets"]] == [24.0, math.ceil(shots["focal_mm_needed"])]
    assert shots["focal_mm_needed"] == pytest.approx(
        report["required_px_per_deg"] * 180 / math.pi * 0.006, rel=ROUNDOFF
    )
    assert [len(p.find("shoot").findall("pict")) for p in presets] == [p["shots"] for p in shots["presets"]]
    assert all(p.find("tooltip").text for p in presets)
    detail = [(float(p.get("yaw")), float(p.get("pitch"))) for p in presets[1].find("shoot").findall("pict")]
    assert all(abs(yaw - 180.0) < DETAIL_SPREAD_DEG and abs(pitch) < DETAIL_SPREAD_DEG for yaw, pitch in detail)
    _no_temporaries(tmp_path)


def test_papywizard_with_a_lens_long_enough(capsys, tmp_path):
    target = tmp_path / "shots.xml"
    report = _plan_json(
        capsys,
        [
            SUMMIT,
            "--beta",
            "0",
            "--size",
            "640x360",
            "--papywizard",
            str(target),
            "--focal-mm",
            "35",
            "--sensor",
            "aps-c",
            "--sensor-px",
            "6000x3990",
        ],
    )
    assert len(report["papywizard"]["presets"]) == 1
    assert len(ElementTree.parse(target).getroot().findall("preset")) == 1


# --- a film ---------------------------------------------------------------------------------------------------


def _scene(tmp_path: Path, camera: str = "look_deg = [180, 0, 0]\nsize = [640, 360]") -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(f"""
[source]
panorama = "{SUMMIT}"
[motion]
kind = "accelerate"
reach_beta = 0.99
in_proper_time_s = 2.0
[camera]
{camera}
[film]
duration_s = 2.0
fps = 4
[output]
path = "{tmp_path / 'film.mp4'}"
""", encoding="utf-8")  # fmt: skip
    return path


def test_film_maximum_is_the_fastest_frame(capsys, tmp_path):
    scene = _scene(tmp_path)
    report = _plan_json(capsys, ["--scene", str(scene)])
    assert report["frames"] == 8
    # Accelerating, the last frame is the fastest; looking back it needs most.
    assert report["worst"]["frame"] == 7
    assert report["source_px_per_deg"] == pytest.approx(4096 / 360)  # the scene's panorama
    from terrell.film.movie import plan_frames

    last = plan_frames(load_scene(scene))[-1]
    assert report["required_px_per_deg"] == pytest.approx(
        _corner_requirement(math.tanh(last.rapidity), 640, 360, 90.0), rel=TANH_REQUIREMENT_RTOL
    )


# --- the warning of render and movie ------------------------------------------------------------------------


def _render(tmp_path: Path, beta: str) -> subprocess.CompletedProcess:
    output = tmp_path / f"view-{beta}.png"
    argv = [
        sys.executable,
        "-m",
        "terrell",
        "render",
        SUMMIT,
        "-o",
        str(output),
        "--beta",
        beta,
        "--look",
        "180,0,0",
        "--heading",
        "0,0",
        "--size",
        "480x270",
    ]
    # No heartbeat lines (TERRELL_PROGRESS=0) and no warning filters from outside.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"} | {"TERRELL_PROGRESS": "0"}
    return subprocess.run(argv, capture_output=True, text=True, timeout=300, check=False, env=env)


def test_render_warns_in_one_line_when_short(tmp_path):
    """Looking back at β = 0.99 a 480×270 view needs ~5× the summit's 11.4 px/deg; at rest ~0.85×."""
    fast = _render(tmp_path, "0.99")
    assert fast.returncode == 0, fast.stderr
    lines = fast.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("terrell: warning: "), fast.stderr
    assert "too coarse" in lines[0] and "terrell plan" in lines[0]
    rest = _render(tmp_path, "0")
    assert rest.returncode == 0 and rest.stderr == ""


def test_render_warning_is_a_python_warning(capsys, tmp_path):
    with pytest.warns(SourceResolutionWarning, match="too coarse"):
        assert main(["render", SUMMIT, "-o", str(tmp_path / "v.png"), *BACK, "--size", "480x270"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("error", SourceResolutionWarning)
        assert main(["render", SUMMIT, "-o", str(tmp_path / "v.png"), "--beta", "0", "--size", "480x270"]) == 0


def test_movie_warns_before_rendering(capsys, tmp_path, monkeypatch):
    scene = _scene(tmp_path)
    with pytest.warns(SourceResolutionWarning, match="too coarse for this film"):
        warn_if_short_film(load_scene(scene))
    # Through the command, without rendering the film.
    import terrell.film.movie as movie

    monkeypatch.setattr(movie, "render_movie", lambda *a, **k: tmp_path / "film.mp4")
    with pytest.warns(SourceResolutionWarning):
        assert main(["movie", str(scene)]) == 0
    slow = _scene(tmp_path, "size = [320, 180]")
    with warnings.catch_warnings():
        warnings.simplefilter("error", SourceResolutionWarning)
        assert main(["movie", str(slow)]) == 0  # looking ahead the corners need 1.4x the summit: no warning
    assert SHORTFALL_WARNING == 2.0


# --- bad input ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, named",
    [
        pytest.param(["--papywizard", "{tmp}/s.xml"], "--focal-mm", id="no-focal"),
        pytest.param(
            ["--papywizard", "{tmp}/s.xml", "--focal-mm", "24", "--sensor", "huge"], "--sensor", id="bad-sensor"
        ),
        pytest.param(
            ["--papywizard", "{tmp}/s.xml", "--focal-mm", "24", "--sensor-px", "4000x6000"],
            "square pixels",
            id="sensor-mismatch",
        ),
        pytest.param(["--papywizard", "{tmp}/s.txt", "--focal-mm", "24"], ".xml", id="shots-extension"),
        pytest.param(["--map", "{tmp}/m.gif"], ".png", id="map-extension"),
        pytest.param(["--map", "{tmp}/missing/m.png"], "does not exist", id="map-folder"),
        pytest.param(["--overlap", "2"], "overlap", id="overlap"),
        pytest.param(["--focal-mm", "-3"], "positive", id="focal"),
        pytest.param(["{tmp}/missing.jpg"], "missing.jpg", id="missing-source"),
        pytest.param(["--scene", "{tmp}/missing.toml"], "missing.toml", id="missing-scene"),
        pytest.param(["--scene", "{scene}", "--beta", "0.5"], "--beta", id="scene-and-view"),
        pytest.param(["--beta", "1.5"], "beta", id="beta"),
        pytest.param(
            ["--papywizard", "{tmp}/s.xml", "--focal-mm", "24", "--detail-focal-mm", "5000", *BACK, *HD],
            "shots",
            id="too-many-shots",
        ),
    ],
)
def test_bad_input_is_one_line(capsys, tmp_path, argv, named):
    scene = _scene(tmp_path)
    argv = [a.format(tmp=tmp_path, scene=scene) for a in argv]
    code = main(["plan", *argv])
    err = capsys.readouterr().err
    assert code != 0
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("terrell: error: "), err
    assert named in lines[0]
    assert "Traceback" not in err
    assert not [p for p in tmp_path.iterdir() if p.suffix in (".xml", ".png", ".gif", ".txt")]


def test_command_line_defaults_are_the_plans():
    from terrell.cli.main import build_parser
    from terrell.plan import DEFAULT_MAP_HEIGHT, DEFAULT_OVERLAP

    args = build_parser().parse_args(["plan"])
    assert args.map_height == DEFAULT_MAP_HEIGHT
    assert args.overlap == DEFAULT_OVERLAP


def test_help_lists_plan(capsys):
    with pytest.raises(SystemExit):
        main(["plan", "--help"])
    out = capsys.readouterr().out
    assert "--papywizard" in out and "--scene" in out and "--beta" in out
    with pytest.raises(SystemExit):
        main(["--help"])
    assert "plan" in capsys.readouterr().out

"""The batch film renderer (terrell.film.movie and ``terrell movie``).

References: the closed forms of hyperbolic motion (β = tanh(ατ/c), t = (c/α) sinh(ατ/c)), the
single-frame renderer :func:`terrell.render` given those numbers directly (a frame must equal it),
ffmpeg's own decoder for the MP4, and an uninterrupted run for resuming.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF

import terrell
from terrell.cli.main import main
from terrell.errors import InputError
from terrell.film import frames as frames_module
from terrell.film import load_scene
from terrell.film.movie import SIDECAR_COLUMNS, plan_frames, render_movie
from terrell.io.images import read_image
from terrell.projections.camera import orientation_angles, orientation_matrix

#: H.264 at crf 18 in yuv420p on a small, detailed frame: mean absolute error per channel (measured
#: ~2/255 on the summit; chroma subsampling dominates).
MP4_MEAN_ABS_ERROR = 6.0

SIZE = (64, 36)

#: pytest.approx's absolute floor, set to (almost) nothing: the relative tolerance alone decides, also at
#: τ = 0 where the value is 0.
NO_ABS = 1e-300
#: x = (c²/α)(cosh η − 1) computed here cancels at small η: ε/(η²/2) relative.
POSITION_RTOL = 1e-9
#: ffmpeg's reported duration of 8 frames at 8 fps against 1 s: containers count the last frame's
#: duration or not, about a frame (0.125 s).
DURATION_ATOL_S = 0.15
#: 2^EV scales every pixel alike: the frame and the unexposed render in float32 storage, a few ulps each.
EXPOSURE_SCALE_RTOL = 1e-5


def _scene(
    tmp_path, output="frames/f-%03d.png", extra_colour="", camera="", motion=None, film="duration_s = 1.0\nfps = 4"
):
    motion = motion or 'kind = "accelerate"\nproper_acceleration_m_s2 = 3.0e8'
    text = f"""
[source]
panorama = "{terrell.bundled_panorama_path()}"
[motion]
{motion}
[camera]
size = [{SIZE[0]}, {SIZE[1]}]
{camera}
[colour]
effects = "full"
exposure_ev = -1.0
{extra_colour}
[film]
{film}
[output]
path = "{output}"
"""
    path = tmp_path / "scene.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def summit():
    return terrell.load_panorama(terrell.bundled_panorama_path())


def test_frame_kinematics_follow_hyperbolic_motion(tmp_path):
    scene = load_scene(_scene(tmp_path))
    alpha, c = 3.0e8, 299_792_458.0
    plans = plan_frames(scene)
    assert [p.tau_s for p in plans] == [0.0, 0.25, 0.5, 0.75]
    for p in plans:
        eta = alpha * p.tau_s / c
        assert p.beta == pytest.approx(math.tanh(eta), rel=ROUNDOFF, abs=NO_ABS)
        assert p.gamma == pytest.approx(math.cosh(eta), rel=ROUNDOFF)
        assert p.t_s == pytest.approx(c / alpha * math.sinh(eta), rel=ROUNDOFF, abs=NO_ABS)
        assert p.x_m == pytest.approx(c * c / alpha * (math.cosh(eta) - 1.0), rel=POSITION_RTOL, abs=NO_ABS)
        np.testing.assert_allclose(p.velocity, [0.0, 0.0, p.beta], atol=FEW_ULPS)


def test_frames_equal_the_single_frame_renderer_and_the_sidecar_is_written(tmp_path, summit):
    scene_path = _scene(tmp_path, camera="look_deg = [180, 0, 0]")
    render_movie(scene_path, progress=_Sink())
    frames = sorted((tmp_path / "frames").glob("f-*.png"))
    assert [f.name for f in frames] == ["f-000.png", "f-001.png", "f-002.png", "f-003.png"]
    alpha, c = 3.0e8, 299_792_458.0
    for k, frame in enumerate(frames):
        eta = alpha * (k / 4) / c
        # Moving along +z, looking back.
        expected = terrell.render(
            summit,
            rapidity=eta,
            heading_deg=(0.0, 0.0),
            look_deg=(180.0, 0.0, 0.0),
            size=SIZE,
            effects="full",
            exposure_ev=-1.0,
        )
        got = cv2.imread(str(frame), cv2.IMREAD_COLOR)[:, :, ::-1]
        np.testing.assert_array_equal(got, expected)
    with open(tmp_path / "frames" / "f.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    assert tuple(rows[0]) == SIDECAR_COLUMNS
    assert len(rows) == 5
    # The sidecar's D range against the rapidity's closed form e^{∓η} (not its own β and γ).
    eta = alpha * 0.5 / c
    beta, gamma = float(rows[3][4]), float(rows[3][5])
    assert beta == pytest.approx(math.tanh(eta), rel=ROUNDOFF)
    assert gamma == pytest.approx(math.cosh(eta), rel=ROUNDOFF)
    assert float(rows[3][6]) == pytest.approx(math.exp(-eta), rel=ROUNDOFF, abs=0.0)
    assert float(rows[3][7]) == pytest.approx(math.exp(eta), rel=ROUNDOFF, abs=0.0)


def _fast_scene(tmp_path, effects: str, exposure: str) -> Path:
    """Reach β = 0.99 in half a second, then keep accelerating for 8 s (η = 16·atanh(0.99) = 42.4 at
    the end), as 8 EXR frames of 16×9."""
    path = tmp_path / "fast.toml"
    path.write_text(
        f"""
[source]
panorama = "{terrell.bundled_panorama_path()}"
[motion]
kind = "accelerate"
reach_beta = 0.99
in_proper_time_s = 0.5
[camera]
size = [16, 9]
[colour]
effects = "{effects}"
exposure_ev = {exposure}
[film]
duration_s = 8.0
fps = 1
[output]
path = "frames/f-%03d.exr"
""",
        encoding="utf-8",
    )
    return path


#: Rapidity gained per second of proper time by the fast scene.
FAST_RATE = math.atanh(0.99) / 0.5


@pytest.mark.parametrize("effects, exposure", [("geometry", "0.0"), ("searchlight", '"auto"')])
def test_a_film_past_the_float_speed_of_light_is_exact_and_complete(tmp_path, summit, effects, exposure):
    # A float β = tanh η is 1.0 from frame 3 on (η ≥ 19.1); this film used to stop there with "beta
    # must have magnitude |beta| < 1", after frames whose sidecar said D = 0.
    render_movie(_fast_scene(tmp_path, effects, exposure), progress=_Sink())
    frames = sorted((tmp_path / "frames").glob("f-*.exr"))
    assert len(frames) == 8
    with open(tmp_path / "frames" / "f.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    for k, (frame, row) in enumerate(zip(frames, rows, strict=True)):
        eta = FAST_RATE * k
        assert float(row["doppler_min"]) == pytest.approx(math.exp(-eta), rel=ROUNDOFF, abs=0.0)
        assert float(row["doppler_max"]) == pytest.approx(math.exp(eta), rel=ROUNDOFF, abs=0.0)
        assert float(row["gamma"]) == pytest.approx(math.cosh(eta), rel=ROUNDOFF)
        assert all(math.isfinite(float(v)) for v in row.values())
        image = read_image(frame)
        assert np.all(np.isfinite(image))
        if effects == "geometry":
            expected = terrell.render(summit, rapidity=eta, heading_deg=(0.0, 0.0), size=(16, 9), encoding="linear")
            np.testing.assert_array_equal(image, expected)


def test_a_killed_run_resumes_to_byte_identical_frames(tmp_path, monkeypatch):
    clean_dir = tmp_path / "clean"
    clean_dir.mkdir()
    render_movie(_scene(clean_dir), progress=_Sink())
    resumed_dir = tmp_path / "resumed"
    resumed_dir.mkdir()
    scene = _scene(resumed_dir)

    renderer = frames_module  # frames render through the name it imported

    real_render = renderer.render_view
    calls = []

    def dying_render(*args, **kwargs):
        if len(calls) == 2:
            raise KeyboardInterrupt  # killed while rendering the third frame
        calls.append(1)
        return real_render(*args, **kwargs)

    monkeypatch.setattr(renderer, "render_view", dying_render)
    with pytest.raises(KeyboardInterrupt):
        render_movie(scene, progress=_Sink())
    monkeypatch.setattr(renderer, "render_view", real_render)
    written = sorted(p.name for p in (resumed_dir / "frames").glob("f-*.png"))
    assert written == ["f-000.png", "f-001.png"]  # nothing half-written
    assert not [p for p in (resumed_dir / "frames").iterdir() if p.name.startswith(".") and p.suffix == ".png"]

    counted = []
    monkeypatch.setattr(renderer, "render_view", lambda *a, **k: counted.append(1) or real_render(*a, **k))
    render_movie(scene, progress=_Sink())
    assert len(counted) == 2  # only the missing frames
    for k in range(4):
        name = f"f-{k:03d}.png"
        assert (resumed_dir / "frames" / name).read_bytes() == (clean_dir / "frames" / name).read_bytes()


def test_a_changed_scene_renders_again(tmp_path, monkeypatch):
    render_movie(_scene(tmp_path), progress=_Sink())
    renderer = frames_module  # frames render through the name it imported

    real_render = renderer.render_view
    counted = []
    monkeypatch.setattr(renderer, "render_view", lambda *a, **k: counted.append(1) or real_render(*a, **k))
    render_movie(_scene(tmp_path, extra_colour='tonemap = "aces"'), progress=_Sink())
    assert len(counted) == 4


def test_mp4_decodes_to_the_frames(tmp_path, summit):
    import imageio_ffmpeg

    render_movie(_scene(tmp_path, output="flight.mp4", film="duration_s = 1.0\nfps = 8"), progress=_Sink())
    target = tmp_path / "flight.mp4"
    assert target.is_file() and not (tmp_path / "flight.mp4.frames").exists()
    reader = imageio_ffmpeg.read_frames(str(target))
    meta = next(reader)
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(SIZE[1], SIZE[0], 3) for f in reader]
    assert len(frames) == 8
    assert meta["fps"] == pytest.approx(8.0)
    assert meta["duration"] == pytest.approx(1.0, abs=DURATION_ATOL_S)
    beta = math.tanh(3.0e8 * (5 / 8) / 299_792_458.0)
    expected = terrell.render(summit, beta=beta, heading_deg=(0.0, 0.0), size=SIZE, effects="full", exposure_ev=-1.0)
    assert np.abs(frames[5].astype(float) - expected).mean() <= MP4_MEAN_ABS_ERROR
    assert (tmp_path / "flight.csv").is_file()


def test_equirect_mp4_carries_spherical_metadata(tmp_path):
    from terrell.io.spherical_metadata import read_spherical_metadata

    path = _scene(tmp_path, output="sphere.mp4", camera='projection = "equirect"', film="duration_s = 0.5\nfps = 4")
    text = path.read_text().replace(f"size = [{SIZE[0]}, {SIZE[1]}]", "size = [64, 32]")
    path.write_text(text)
    render_movie(path, progress=_Sink())
    assert read_spherical_metadata(tmp_path / "sphere.mp4")


def test_preview_renders_small_into_its_own_output(tmp_path):
    render_movie(_scene(tmp_path, film="duration_s = 0.5\nfps = 4"), preview=True, progress=_Sink())
    previews = sorted((tmp_path / "frames").glob("f-*-preview.png"))
    assert [p.name for p in previews] == ["f-000-preview.png", "f-001-preview.png"]
    assert not list((tmp_path / "frames").glob("f-00?.png"))  # the full-size output is untouched
    image = cv2.imread(str(previews[0]))
    assert image.shape[1] <= SIZE[0] // 2


def test_automatic_exposure_is_smoothed_in_proper_time(tmp_path, summit):
    """Each frame's EV follows the EV measured for its view (terrell.auto_exposure_ev) exponentially,
    with the time constant in proper time: EV_k = EV_{k−1} + (measured_k − EV_{k−1})·(1 − e^{−Δτ/T}).
    Read back from linear EXR frames, which are 2^EV times the unexposed render of the same view."""
    path = _scene(tmp_path, output="frames/f-%03d.exr", film="duration_s = 1.0\nfps = 4")
    path.write_text(path.read_text().replace("exposure_ev = -1.0", 'exposure_ev = "auto"\nexposure_smoothing_s = 0.5'))
    scene = load_scene(path)
    render_movie(scene, progress=_Sink())
    weight = 1 - math.exp(-0.25 / 0.5)  # frames 1/fps = 0.25 s of proper time apart
    expected = []
    for plan in plan_frames(scene):
        view = terrell.View(beta=tuple(plan.velocity), look_deg=plan.look_deg, effects="full")
        measured = terrell.auto_exposure_ev(summit, view, aspect=SIZE[0] / SIZE[1])
        expected.append(measured if not expected else expected[-1] + (measured - expected[-1]) * weight)
        unexposed = terrell.render_view(summit, view, size=SIZE, encoding="linear").astype(np.float64)
        frame = read_image(tmp_path / "frames" / f"f-{plan.index:03d}.exr").astype(np.float64)
        lit = unexposed > 1e-3
        np.testing.assert_allclose(frame[lit] / unexposed[lit], 2.0 ** expected[-1], rtol=EXPOSURE_SCALE_RTOL)
    assert expected[1] != expected[0]  # the view changed enough to show the smoothing


@pytest.mark.parametrize("yaw, pitch, roll", [(0, 0, 0), (30, 10, 0), (-120, 45, 20), (179, -80, -170), (90, 0, 90)])
def test_camera_angles_round_trip(yaw, pitch, roll):
    rotation = orientation_matrix(math.radians(yaw), math.radians(pitch), math.radians(roll))
    back = orientation_angles(rotation)
    np.testing.assert_allclose(orientation_matrix(*back), rotation, atol=ROUNDOFF)


def test_cli_movie_and_its_errors(tmp_path, capsys):
    scene = _scene(tmp_path, film="duration_s = 0.25\nfps = 4")
    assert main(["movie", str(scene)]) == 0
    out, _ = capsys.readouterr()
    assert "wrote" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(scene.read_text().replace("fps = 4", "fps = -4"))
    assert main(["movie", str(bad)]) == 2
    _, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "fps" in lines[0] and "Traceback" not in err
    recorded = tmp_path / "walk.toml"
    recorded.write_text(
        scene.read_text().replace(
            f'panorama = "{terrell.bundled_panorama_path()}"',
            'frames = "walk/f-%04d.jpg"\nrecorded_fps = 30\nspeed_m_s = 1.4',
        )
    )
    assert main(["movie", str(recorded)]) == 2
    _, err = capsys.readouterr()
    assert "missing" in err and len([line for line in err.splitlines() if line.strip()]) == 1


class _Sink:
    """A progress stream that keeps nothing."""

    def write(self, text):
        return len(text)

    def flush(self):
        pass


@pytest.mark.parametrize(
    "effects, exposure, output, duration, expected",
    [
        # η = 16·atanh(0.99)·(duration/8): the limits of terrell.options.MAX_RAPIDITY, the colour
        # tables' D range and float32 EXR.
        ("geometry", "0.0", "f-%03d.exr", "20.0", r"\[motion\] reaches rapidity η = 1\d\d.* beyond the η = 100"),
        ("full", '"auto"', "f-%03d.png", "8.0", r'\[colour\] effects = "full" .*η ≤ 6\.931.*η = 37\.05'),
        ("searchlight", "-1.0", "f-%03d.exr", "8.0", r"\[colour\] exposure_ev = -1: .* use exposure_ev = \"auto\""),
    ],
)
def test_a_film_that_cannot_stay_exact_is_refused_before_any_frame(
    tmp_path, effects, exposure, output, duration, expected
):
    path = _fast_scene(tmp_path, effects, exposure)
    path.write_text(
        path.read_text().replace("f-%03d.exr", output).replace("duration_s = 8.0", f"duration_s = {duration}")
    )
    with pytest.raises(InputError, match=expected) as caught:
        render_movie(path, progress=_Sink())
    assert "\n" not in str(caught.value)
    assert not (tmp_path / "frames").exists()


def test_a_film_with_a_sky_is_the_renderers_view_with_that_sky(tmp_path):
    # [sky]: the frames are terrell.render of each frame's view with the same stars, CMB and frame,
    # in absolute units (linear EXR), and [film] time_scale spaces them in proper time.
    text = f"""
[source]
panorama = "{terrell.bundled_panorama_path()}"
[motion]
kind = "accelerate"
proper_acceleration_m_s2 = 9.80665
[camera]
size = [64, 32]
projection = "equirect"
[colour]
effects = "full"
exposure_ev = 20.0
[film]
duration_s = 1.5e8
time_scale = 5.0e7
fps = 1
[sky]
stars = 5.0
cmb = true
frame = "galactic"
panorama_radiance = 1e-6
[output]
path = "{tmp_path / "f-%d.exr"}"
"""
    (tmp_path / "sky.toml").write_text(text, encoding="utf-8")
    scene = load_scene(tmp_path / "sky.toml")
    render_movie(scene, progress=_Sink())
    plans = plan_frames(scene)
    assert [p.tau_s for p in plans] == [0.0, 5.0e7, 1.0e8]
    stars = terrell.StarField.hipparcos()
    for plan in plans:
        expected = terrell.render(
            terrell.bundled_panorama_path(),
            beta=plan.motion,
            look_deg=plan.look_deg,
            projection="equirect",
            size=(64, 32),
            effects="full",
            exposure_ev=20.0,
            encoding="linear",
            stars=stars,
            cmb=True,
            sky_frame="galactic",
            magnitude_limit=5.0,
            panorama_radiance=1e-6,
        )
        np.testing.assert_array_equal(read_image(tmp_path / f"f-{plan.index}.exr"), expected)


def test_a_sky_alone_flies_past_gamma_1000_exactly(tmp_path):
    # No [source]: the [sky] on black. Stars and the CMB are blackbodies, exact at any rapidity, so
    # the film may pass η = 6.93, where a photograph's spectral models end: 1 g to γ ≈ 1000 (η = 7.6).
    text = f"""
[motion]
kind = "accelerate"
proper_acceleration_m_s2 = 9.80665
[camera]
size = [64, 32]
[colour]
effects = "full"
exposure_ev = 30.0
[film]
duration_s = 2.33e8
time_scale = 1.162e8
fps = 1
[sky]
stars = 4.0
cmb = true
frame = "galactic"
[output]
path = "{tmp_path / "f-%d.exr"}"
"""
    (tmp_path / "sky.toml").write_text(text, encoding="utf-8")
    scene = load_scene(tmp_path / "sky.toml")
    assert "source" not in scene.to_dict() and load_scene(tmp_path / "sky.toml") == scene
    render_movie(scene, progress=_Sink())
    plans = plan_frames(scene)
    assert len(plans) == 3 and plans[-1].rapidity > 6.93 and 990.0 < plans[-1].gamma < 1010.0
    stars = terrell.StarField.hipparcos()
    for plan in plans:
        expected = terrell.render(
            None,
            beta=plan.motion,
            look_deg=plan.look_deg,
            size=(64, 32),
            effects="full",
            exposure_ev=30.0,
            encoding="linear",
            stars=stars,
            cmb=True,
            sky_frame="galactic",
            magnitude_limit=4.0,
        )
        np.testing.assert_array_equal(read_image(tmp_path / f"f-{plan.index}.exr"), expected)
    # A scene with neither a [source] nor a sky to show is one line.
    (tmp_path / "empty.toml").write_text(text.replace("stars = 4.0\ncmb = true", "stars = false"), encoding="utf-8")
    with pytest.raises(InputError, match=r"\[source\].*required without a \[sky\]"):
        load_scene(tmp_path / "empty.toml")

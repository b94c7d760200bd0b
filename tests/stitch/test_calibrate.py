"""Rig calibration from overlapping photos: synthetic views cut from the bundled panorama."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from tolerances import ROUNDOFF

import terrell
from terrell.cli.main import main
from terrell.errors import InputError
from terrell.io.images import read_image, write_image
from terrell.projections.camera import orientation_matrix
from terrell.stitch import Rig, load_rig, stitch_equirect
from terrell.stitch.calibrate import calibrate

VIEW_W, VIEW_H, FOV = 640, 480, 90.0
FOCAL = VIEW_W / 2 / math.tan(math.radians(FOV / 2))  # 320 px
VIEWS = ((0.0, 0.0), (45.0, 0.0), (90.0, 0.0), (135.0, 0.0), (30.0, 30.0))  # (yaw, pitch) in degrees

#: A calibrated camera's orientation against the true one, in degrees: the feature matches' sub-pixel
#: noise, compounded along the chain of yaws (measured ≤ 0.119° for stills, 0.131° for H.264 frames).
ORIENTATION_DEG = 0.2
#: The estimated focal length against the true 320 px (measured 319.1–320.2 px, within 0.3 %).
FOCAL_RTOL = 0.01
#: The share of the sphere a calibrated rig covers against the true rig's (29 %): the borders move with
#: the small errors in orientation and focal length.
COVERAGE_SHARE_ATOL = 0.01
#: The mean difference of the two stitches where both cover (linear units): the same small errors.
STITCH_MEAN_DIFFERENCE = 0.01


@pytest.fixture(scope="module")
def views(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("calib")
    source = read_image(terrell.bundled_panorama_path())
    paths = []
    for i, (yaw, pitch) in enumerate(VIEWS):
        view = terrell.render(
            source, beta=0.0, look_deg=(yaw, pitch, 0.0), fov_deg=FOV, size=(VIEW_W, VIEW_H), encoding="srgb"
        )
        path = folder / f"view{i}.png"
        write_image(path, view)
        paths.append(path)
    return paths


def _true(i: int) -> np.ndarray:
    yaw, pitch = VIEWS[i]
    return orientation_matrix(math.radians(yaw), math.radians(pitch), 0.0)


def _errors_deg(rig) -> list[float]:
    """Angle of R_est·R_trueᵀ, both relative to camera 0 (camera 0 is level here, so R_true,0 = I)."""
    out = []
    for i, cam in enumerate(rig.cameras):
        rel_true = _true(0).T @ _true(i)
        rel_est = rig.cameras[0].matrix.T @ cam.matrix
        e = rel_est @ rel_true.T
        out.append(math.degrees(math.acos(np.clip((np.trace(e) - 1.0) / 2.0, -1.0, 1.0))))
    return out


@pytest.fixture(scope="module")
def estimated(views):
    return calibrate(views)


def test_orientations_and_focal_are_recovered(estimated):
    rig = estimated
    assert len(rig.cameras) == len(VIEWS)
    np.testing.assert_allclose(rig.cameras[0].matrix, np.eye(3), atol=ROUNDOFF)  # relative calibration
    errors = _errors_deg(rig)
    # Measured 0, 0.011, 0.035, 0.119, 0.015 degrees (the error grows along the chain of yaws).
    assert max(errors) < ORIENTATION_DEG, errors
    for cam in rig.cameras:
        assert cam.focal_px == pytest.approx(FOCAL, rel=FOCAL_RTOL)
        assert (cam.width, cam.height) == (VIEW_W, VIEW_H)
        assert (cam.cx, cam.cy) == (VIEW_W / 2, VIEW_H / 2)  # terrell's convention: the image centre
        assert (cam.k1, cam.k2, cam.exposure_ev) == (0.0, 0.0, 0.0)
        m = cam.matrix
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=ROUNDOFF)
        assert np.linalg.det(m) == pytest.approx(1.0, abs=ROUNDOFF)


def test_known_focal_is_kept(views):
    rig = calibrate(views, focal_px=FOCAL)
    assert all(cam.focal_px == FOCAL for cam in rig.cameras)
    assert all((cam.cx, cam.cy) == (VIEW_W / 2, VIEW_H / 2) for cam in rig.cameras)
    errors = _errors_deg(rig)
    # Measured 0, 0.030, 0.050, 0.068, 0.017 degrees.
    assert max(errors) < ORIENTATION_DEG, errors


def test_calibrated_rig_stitches(estimated):
    """The calibrated rig stitches like the true one (same orientations, focal length and coverage)."""
    panorama, coverage = stitch_equirect(estimated, 128)
    assert panorama.shape == (128, 256, 3) and np.all(np.isfinite(panorama))
    true_rig = Rig(
        tuple(
            dataclasses.replace(cam, focal_px=FOCAL, rotation=tuple(tuple(float(v) for v in row) for row in _true(i)))
            for i, cam in enumerate(estimated.cameras)
        )
    )
    reference, true_coverage = stitch_equirect(true_rig, 128)
    # The views cover 29 % of the sphere; the coverage maps differ only along the borders.
    assert (coverage > 0).mean() == pytest.approx((true_coverage > 0).mean(), abs=COVERAGE_SHARE_ATOL)
    both = (coverage > 0) & (true_coverage > 0)
    assert np.mean(np.abs(panorama[both] - reference[both])) < STITCH_MEAN_DIFFERENCE


def test_unrelated_images_give_one_line(views, tmp_path):
    noise = np.random.default_rng(1).integers(0, 256, size=(VIEW_H, VIEW_W, 3), dtype=np.uint8)
    write_image(tmp_path / "noise.png", noise)
    with pytest.raises(InputError) as info:
        calibrate([views[0], tmp_path / "noise.png"])
    message = str(info.value)
    assert "\n" not in message and "overlapping" in message and "noise.png" in message, message


@pytest.mark.parametrize(
    ("paths", "text"),
    [
        (lambda v, t: [v[0]], "at least 2"),
        (lambda v, t: [v[0], t / "missing.png"], "missing.png"),
        (lambda v, t: [v[0], t / "garbage.png"], "garbage.png"),
    ],
)
def test_bad_inputs_give_one_line(views, tmp_path, paths, text):
    (tmp_path / "garbage.png").write_bytes(b"not an image")
    with pytest.raises(InputError) as info:
        calibrate(paths(views, tmp_path))
    message = str(info.value)
    assert "\n" not in message and text in message, message


def test_cli_calibrate_then_stitch(views, tmp_path, capsys):
    rig_file = tmp_path / "rig.toml"
    assert main(["calibrate", *map(str, views), "-o", str(rig_file)]) == 0
    rig = load_rig(rig_file)
    assert max(_errors_deg(rig)) < ORIENTATION_DEG
    pano = tmp_path / "pano.png"
    assert main(["stitch", str(rig_file), "-o", str(pano), "--height", "64"]) == 0
    image = read_image(pano)
    assert image.shape == (64, 128, 3)
    assert main(["calibrate", *map(str, views[:2]), "-o", str(tmp_path / "fixed.toml"), "--focal", "320"]) == 0
    assert all(c.focal_px == 320.0 for c in load_rig(tmp_path / "fixed.toml").cameras)
    capsys.readouterr()

    assert main(["stitch", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "out.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("terrell: error: ") and "nope.toml" in err, err
    assert not (tmp_path / "out.png").exists()


def test_calibrating_a_rig_of_videos(views, tmp_path, capsys):
    """Synchronised videos are calibrated on one frame each; the rig written names the videos."""
    from terrell.io.video import Mp4Writer

    videos = []
    for i, view in enumerate(views):
        image = np.round(255 * terrell.colour.transfer.srgb_encode(np.clip(read_image(view), 0, 1))).astype(np.uint8)
        path = tmp_path / f"cam{i}.mp4"
        with Mp4Writer(path, fps=10, size=(VIEW_W, VIEW_H), crf=0, preset="veryfast") as film:
            film.write(np.zeros_like(image))  # frame 0: black (the cameras were still starting)
            film.write(image)
        videos.append(path)
    rig_file = tmp_path / "rig.toml"
    assert main(["calibrate", *map(str, videos), "--frame", "1", "-o", str(rig_file)]) == 0
    rig = load_rig(rig_file)
    assert rig.is_video and [c.image_path.name for c in rig.cameras] == [v.name for v in videos]
    # H.264 at crf 0 keeps the luma: measured 0, 0.008, 0.037, 0.131, 0.013 degrees (stills: up to 0.119).
    assert max(_errors_deg(rig)) < ORIENTATION_DEG
    capsys.readouterr()
    # Frame 0 is black: nothing to match, one line.
    assert main(["calibrate", *map(str, videos), "-o", str(tmp_path / "none.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "features" in err, err
    with pytest.raises(InputError, match="only still images or only videos"):
        calibrate([views[0], videos[1]])

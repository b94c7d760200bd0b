"""Cameras with radial lens distortion (OpenCV's k1, k2): the model, and stitching distorted views.

References: OpenCV's ``projectPoints`` (the forward model) and ``undistortPoints`` (its iterative
inverse), independent of terrell's projection; views made by undistorting every pixel with OpenCV and
sampling the bundled summit panorama there; the analytic turning point of the radial model.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import terrell
from terrell.io.images import read_image, write_image
from terrell.projections.camera import orientation_matrix
from terrell.projections.equirect import direction_to_equirect
from terrell.projections.pinhole import pinhole_project_scalar
from terrell.stitch import load_rig, stitch_equirect

#: The y flip between terrell's camera axes (y up) and OpenCV's (y down).
FLIP = np.diag([1.0, -1.0, 1.0])

#: Agreement with OpenCV's projectPoints, in pixels: float64 rounding of the same polynomial.
PROJECTION_TOLERANCE_PX = 1e-9
#: OpenCV's iterative undistortion, projected back, against the pixels, in pixels: the iteration
#: converged (its criterion is 1e-12 in normalised units; one that stopped early is off by far more).
UNDISTORT_CONVERGED_PX = 1e-6
#: The stitch of distorted views with their model against the source, in dB (measured 40.2 dB)…
DISTORTED_PSNR_DB = 37.0
#: … and by how much it beats the stitch that leaves the distortion out (measured 22.5 dB).
DISTORTION_GAIN_DB = 10.0

VIEW_W, VIEW_H, FOCAL = 512, 400, 256.0  # 90° wide without distortion
YAWS = (0, 60, 120, 180, 240, 300)
PANO_H = 256


def _intrinsics(f, cx, cy, k1, k2, w, h):
    return np.array([f, cx, cy, k1, k2, w, h], dtype=np.float64)


@pytest.mark.parametrize(("k1", "k2"), [(0.0, 0.0), (-0.25, 0.06), (0.12, -0.01), (-0.05, -0.02)])
def test_projection_matches_opencv(k1, k2):
    rng = np.random.default_rng(7)
    rotation = orientation_matrix(0.4, -0.2, 0.1)
    f, cx, cy, w, h = 700.0, 650.3, 470.9, 1280, 960
    intr = _intrinsics(f, cx, cy, k1, k2, w, h)
    # Directions within ±40° of the optical axis (inside the monotonic range of every model here).
    local = np.column_stack([rng.uniform(-0.8, 0.8, 400), rng.uniform(-0.6, 0.6, 400), np.ones(400)])
    world = local @ rotation.T
    ours = np.array([pinhole_project_scalar(rotation, intr, *d)[:2] for d in world])
    assert all(pinhole_project_scalar(rotation, intr, *d)[2] for d in world)
    # OpenCV: camera-space points with y down, pixel centres at integers (terrell's minus 0.5).
    camera_cv = (world @ rotation) @ FLIP
    k = np.array([[f, 0, cx - 0.5], [0, f, cy - 0.5], [0, 0, 1]])
    theirs, _ = cv2.projectPoints(
        camera_cv.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), k, np.array([k1, k2, 0.0, 0.0])
    )
    np.testing.assert_allclose(ours, theirs.reshape(-1, 2) + 0.5, atol=PROJECTION_TOLERANCE_PX, rtol=0)


def test_directions_past_the_turning_point_are_refused():
    """r·(1 + k1 r²) turns at r² = −1/(3 k1): beyond it two rays would share a pixel, so none is used."""
    k1 = -0.5
    r_turn = math.sqrt(-1.0 / (3.0 * k1))
    intr = _intrinsics(100.0, 500.0, 500.0, k1, 0.0, 1000, 1000)
    identity = np.eye(3)
    for r in (0.5 * r_turn, 0.99 * r_turn):
        assert pinhole_project_scalar(identity, intr, r, 0.0, 1.0)[2]
    for r in (1.01 * r_turn, 2.0 * r_turn):
        assert not pinhole_project_scalar(identity, intr, r, 0.0, 1.0)[2]
    assert not pinhole_project_scalar(identity, intr, 0.0, 0.0, -1.0)[2]  # behind the camera


def _distorted_view(source_small, yaw_deg, k1, k2):
    """The view of a distorted camera: each pixel undistorted by OpenCV, the panorama sampled there."""
    k = np.array([[FOCAL, 0, VIEW_W / 2 - 0.5], [0, FOCAL, VIEW_H / 2 - 0.5], [0, 0, 1]])
    i, j = np.meshgrid(np.arange(VIEW_W, dtype=np.float64), np.arange(VIEW_H, dtype=np.float64))
    pixels = np.stack([i.ravel(), j.ravel()], axis=1).reshape(-1, 1, 2)
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
    dist = np.array([k1, k2, 0.0, 0.0])
    normalised = cv2.undistortPoints(pixels, k, dist, None, None, criteria=criteria).reshape(-1, 2)
    # The iteration converged: the undistorted rays project back onto the pixels.
    rays = np.column_stack([normalised, np.ones(len(normalised))])
    back, _ = cv2.projectPoints(rays.reshape(-1, 1, 3), np.zeros(3), np.zeros(3), k, dist)
    assert np.max(np.abs(back.reshape(-1, 2) - pixels.reshape(-1, 2))) < UNDISTORT_CONVERGED_PX
    local = np.column_stack([normalised[:, 0], -normalised[:, 1], np.ones(len(normalised))])
    world = local @ orientation_matrix(math.radians(yaw_deg), 0.0, 0.0).T
    h, w = source_small.shape[:2]
    x, y = direction_to_equirect(world, w, h)
    # Wrap the longitude seam by padding one column each side, then sample bilinearly.
    padded = np.concatenate([source_small[:, -1:], source_small, source_small[:, :1]], axis=1)
    view = cv2.remap(
        padded,
        (x + 0.5).astype(np.float32).reshape(VIEW_H, VIEW_W),
        (y - 0.5).astype(np.float32).reshape(VIEW_H, VIEW_W),
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_REPLICATE,
    )
    return view


@pytest.fixture(scope="module")
def distorted_rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("distorted")
    source = read_image(terrell.bundled_panorama_path())
    small = cv2.resize(source, (2048, 1024), interpolation=cv2.INTER_AREA)  # ~1.3 texels per view pixel
    k1, k2 = -0.22, 0.05  # barrel, like a wide zoom at its short end
    lines = ["[stitch]", "exposure_compensation = false", ""]
    for n, yaw in enumerate(YAWS):
        write_image(folder / f"cam{n}.exr", _distorted_view(small, yaw, k1, k2))
        lines += [
            "[[cameras]]",
            f'image = "cam{n}.exr"',
            f"focal_px = {FOCAL}",
            f"k1 = {k1}",
            f"k2 = {k2}",
            f"yaw_deg = {float(yaw)}",
            "",
        ]
    (folder / "rig.toml").write_text("\n".join(lines), encoding="utf-8")
    (folder / "ignored.toml").write_text(
        "\n".join(line for line in lines if not line.startswith(("k1", "k2"))), encoding="utf-8"
    )
    return folder, source


def _psnr(a, b):
    return 10.0 * math.log10(1.0 / float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2)))


def test_distorted_views_stitch_back_to_the_panorama(distorted_rig):
    folder, source = distorted_rig
    reference = cv2.resize(source, (2 * PANO_H, PANO_H), interpolation=cv2.INTER_AREA)
    panorama, coverage = stitch_equirect(load_rig(folder / "rig.toml"), PANO_H)
    seen = coverage > 0
    psnr = _psnr(panorama[seen], reference[seen])
    # Leaving the distortion out of the rig misplaces the views' outer parts.
    ignored, ignored_coverage = stitch_equirect(load_rig(folder / "ignored.toml"), PANO_H)
    both = seen & (ignored_coverage > 0)
    psnr_ignored = _psnr(ignored[both], reference[both])
    assert psnr > DISTORTED_PSNR_DB, psnr
    assert psnr > psnr_ignored + DISTORTION_GAIN_DB, (psnr, psnr_ignored)
    # Barrel distortion lets each 512-px image see wider than 90°: the rig covers more of the sphere
    # (measured 46.5 % against 40.8 %).
    assert seen.mean() > (ignored_coverage > 0).mean() + 0.03

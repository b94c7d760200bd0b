"""The stitching loop against a numpy reference: OpenCV's projectPoints for where a direction lands in a
camera, and bilinear interpolation with the image's edge texels repeated (written here) for what the
camera sees there, blended as docs/design.md and terrell.stitch.blend define.

The panorama is made fine enough that no texel spans more than two camera pixels, so the loop
samples level 0 only (log2(footprint) − LOD_BIAS ≤ 0) and the reference needs no mip pyramid; mip
filtering is covered by tests/sampling/test_samplers.py and test_rig_and_blend.py.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from terrell.projections.camera import orientation_matrix
from terrell.projections.equirect import equirect_to_direction
from terrell.stitch import Rig, RigCamera, StitchSettings, stitch_equirect

#: The y flip between terrell's camera axes (y up) and OpenCV's (y down).
FLIP = np.diag([1.0, -1.0, 1.0])
#: Compiled float64 (float32 texels) against numpy float64, stored as float32: a few float32 ulps.
STITCH_TOLERANCE = 1e-5

PANO_H = 256


def _camera(yaw_deg: float, pitch_deg: float, width: int, height: int, focal: float, k1: float, ev: float) -> RigCamera:
    rotation = orientation_matrix(np.radians(yaw_deg), np.radians(pitch_deg))
    return RigCamera(
        Path(f"cam{yaw_deg}.png"), width, height, focal, 0.5 * width + 0.7, 0.5 * height - 0.4, k1, 0.0,
        tuple(tuple(float(x) for x in row) for row in rotation), ev,
    )  # fmt: skip


def _bilinear_clamped(image: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    x, y = u - 0.5, v - 0.5
    i, j = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - i)[:, None], (y - j)[:, None]

    def at(ii, jj):
        return image[np.clip(jj, 0, h - 1), np.clip(ii, 0, w - 1)].astype(np.float64)

    top = (1 - fx) * at(i, j) + fx * at(i + 1, j)
    bottom = (1 - fx) * at(i, j + 1) + fx * at(i + 1, j + 1)
    return (1 - fy) * top + fy * bottom


def _reference(rig: Rig, images, gains, background):
    y, x = np.mgrid[0:PANO_H, 0 : 2 * PANO_H] + 0.5
    d = equirect_to_direction(x, y, 2 * PANO_H, PANO_H).reshape(-1, 3)
    total = np.zeros(len(d))
    colour = np.zeros((len(d), 3))
    for cam, image, gain in zip(rig.cameras, images, gains, strict=True):
        local = d @ cam.matrix  # Rᵀd, as rows
        front = local[:, 2] > 0
        # Beyond the turning point of r·(1 + k1 r² + k2 r⁴), d r_d/d r = 1 + 3 k1 r² + 5 k2 r⁴ ≤ 0, the
        # model folds back over the image: those rays are not the camera's.
        r2 = np.where(front, (local[:, 0] ** 2 + local[:, 1] ** 2) / np.where(front, local[:, 2], 1.0) ** 2, 0.0)
        front &= 1.0 + 3.0 * cam.k1 * r2 + 5.0 * cam.k2 * r2**2 > 0
        k = np.array([[cam.focal_px, 0, cam.cx - 0.5], [0, cam.focal_px, cam.cy - 0.5], [0, 0, 1]])
        uv = np.zeros((len(d), 2))
        points = (local[front] @ FLIP).reshape(-1, 1, 3)
        projected, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), k, np.array([cam.k1, cam.k2, 0.0, 0.0]))
        uv[front] = projected.reshape(-1, 2) + 0.5
        u, v = uv[:, 0], uv[:, 1]
        inside = front & (u >= 0) & (u <= cam.width) & (v >= 0) & (v <= cam.height)
        weight = np.where(inside, np.minimum(np.minimum(u, cam.width - u), np.minimum(v, cam.height - v)), 0.0)
        weight[weight < 0] = 0.0
        seen = weight > 0
        colour[seen] += weight[seen, None] * gain * _bilinear_clamped(image, u[seen], v[seen])
        total += weight
    out = np.where(total[:, None] > 0, colour / np.maximum(total, 1e-300)[:, None], background)
    return out.reshape(PANO_H, 2 * PANO_H, 3), np.minimum(1.0, total).reshape(PANO_H, 2 * PANO_H)


def test_stitch_matches_the_numpy_reference():
    rng = np.random.default_rng(11)
    # Two overlapping cameras (one with barrel distortion), coarse enough that a texel spans ≤ 2 pixels.
    cameras = (_camera(0.0, 10.0, 60, 44, 40.0, -0.08, 0.0), _camera(50.0, -5.0, 48, 48, 36.0, 0.0, 1.0))
    rig = Rig(cameras, StitchSettings(height=PANO_H, exposure_compensation=False, feather=True))
    images = [rng.random((cam.height, cam.width, 3)).astype(np.float32) for cam in cameras]
    gains = [2.0 ** (-cam.exposure_ev) for cam in cameras]
    background = (0.25, 0.5, 0.75)
    panorama, coverage = stitch_equirect(rig, images=images, background=background)
    expected, expected_coverage = _reference(rig, images, gains, background)
    np.testing.assert_allclose(panorama, expected, atol=STITCH_TOLERANCE, rtol=0)
    np.testing.assert_allclose(coverage, expected_coverage, atol=STITCH_TOLERANCE, rtol=0)
    assert 0.02 < np.mean(coverage > 0) < 0.5  # the test sees cameras and background alike

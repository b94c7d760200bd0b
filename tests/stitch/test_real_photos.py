"""The real photo sets in tests/data/stitching (with their licence): they calibrate, stitch, and their overlaps agree.

Three sets of handheld photos, all taken with a Nikon D7000 (APS-C, 23.6 mm sensor width; EXIF and
the licence file): Arches at 18 mm (three portrait 477×720 photos), Arches at 40 mm (three landscape
720×477) and Petra at 18 mm (three 3000×1987). References:

* the nominal focal length in pixels, f_mm · (long side in px) / 23.6 mm, for the estimated focal
  lengths (zoom lenses are marked to a few per cent);
* feature matches found independently of the calibration (brute-force SIFT with Lowe's ratio test,
  RANSAC for outliers), reprojected through the calibrated rig: where the overlaps agree
  geometrically, one camera's feature lands on its match in the other;
* each camera stitched on its own, compared with its neighbours where both see (sRGB codes): the mean
  step across a seam, with and without exposure compensation, and the PSNR of the overlap.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from tolerances import ROUNDOFF

from terrell.colour.transfer import srgb_encode
from terrell.projections.camera import orientation_matrix
from terrell.stitch import Rig, stitch_equirect
from terrell.stitch.blend import camera_gains, read_rig_images
from terrell.stitch.calibrate import calibrate

DATA = Path(__file__).resolve().parents[1] / "data" / "stitching"  # the photo sets, with their licence

#: (files, nominal focal length in mm, long side in pixels).
SETS = {
    "arches-18mm": (sorted((DATA / "arches").glob("JDW_03*.jpg")), 18.0, 720),
    "arches-40mm": (sorted((DATA / "arches").glob("JDW_95*.jpg")), 40.0, 720),
    "petra-18mm": (sorted((DATA / "petra").glob("DFM_*.jpg")), 18.0, 3000),
}
SENSOR_WIDTH_MM = 23.6  # Nikon D7000

#: Estimated focal length against the lens marking. Measured −2.5 % (Petra) to +2.6 % (Arches 18 mm).
FOCAL_TOLERANCE = 0.05

#: Median distance (full-size pixels) between a reprojected feature and its match. Measured 0.28–1.9 px:
#: handheld shots turn about a point a few centimetres from the lens's centre, and near things shift.
MAX_MEDIAN_RESIDUAL_PX = 2.5

#: Panorama height of the overlap comparisons (3.5–13.7 camera pixels per texel: mip-filtered).
OVERLAP_HEIGHT = 512

#: Largest mean step across a seam with exposure compensation, in 8-bit sRGB codes: about 2 % of
#: luminance at mid grey, the order of the Weber threshold below which a step does not show. Measured
#: at most 2.5 codes (Petra, whose photos were exposed 0.8 stops apart: 23–30 codes uncompensated).
MAX_STEP_CODES = 3.0

#: Smallest PSNR (sRGB, dB) between two cameras over their overlap. Measured 25.7–33.1 dB: moving
#: plants, parallax and vignetting of handheld photos; a camera turned 0.5° off drops it (asserted).
MIN_OVERLAP_PSNR_DB = 24.0


@pytest.fixture(scope="module", params=sorted(SETS))
def photo_set(request):
    files, focal_mm, long_side = SETS[request.param]
    assert len(files) == 3, f"expected three photos in {request.param}, found {files}"
    rig = calibrate(files)
    return request.param, files, focal_mm * long_side / SENSOR_WIDTH_MM, rig


def test_calibrates_with_the_lens_focal_length(photo_set):
    name, files, nominal_px, rig = photo_set
    assert [cam.image_path.name for cam in rig.cameras] == [f.name for f in files]
    for cam in rig.cameras:
        assert cam.focal_px == pytest.approx(nominal_px, rel=FOCAL_TOLERANCE), name
        m = cam.matrix
        np.testing.assert_allclose(m.T @ m, np.eye(3), atol=ROUNDOFF)


def test_stitches_without_error(photo_set):
    name, _, _, rig = photo_set
    panorama, coverage = stitch_equirect(rig, 256, background=(0.25, 0.5, 0.75))
    assert panorama.shape == (256, 512, 3) and np.all(np.isfinite(panorama)) and panorama.min() >= 0.0
    # Three photos of 30–60° each: a few per cent of the sphere, all of it joined.
    seen = coverage > 0
    assert 0.01 < seen.mean() < 0.2, (name, seen.mean())
    assert cv2.connectedComponents(seen.astype(np.uint8))[0] == 2  # background + one patch
    assert np.all(panorama[~seen] == np.array([0.25, 0.5, 0.75], dtype=np.float32))


def _features(path: Path):
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    return cv2.SIFT_create().detectAndCompute(grey, None)


def _rays(cam, points):
    """World directions of OpenCV pixel positions (centres at integers: +0.5 in terrell's convention)."""
    x = (points[:, 0] + 0.5 - cam.cx) / cam.focal_px
    y = (points[:, 1] + 0.5 - cam.cy) / cam.focal_px
    d = np.stack([x, -y, np.ones_like(x)], axis=1)
    return (d / np.linalg.norm(d, axis=1, keepdims=True)) @ cam.matrix.T


def _pixels(cam, directions):
    local = directions @ cam.matrix
    return np.stack(
        [
            cam.focal_px * local[:, 0] / local[:, 2] + cam.cx - 0.5,
            -cam.focal_px * local[:, 1] / local[:, 2] + cam.cy - 0.5,
        ],
        axis=1,
    )


def test_overlaps_agree_geometrically(photo_set):
    name, files, _, rig = photo_set
    features = [_features(f) for f in files]
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    checked = 0
    for i in range(len(files)):
        for j in range(i + 1, len(files)):
            pairs = matcher.knnMatch(features[i][1], features[j][1], k=2)
            good = [a for a, b in pairs if a.distance < 0.7 * b.distance]
            if len(good) < 50:
                continue  # not neighbours
            pi = np.float64([features[i][0][m.queryIdx].pt for m in good])
            pj = np.float64([features[j][0][m.trainIdx].pt for m in good])
            _, inliers = cv2.findHomography(pi, pj, cv2.RANSAC, 3.0)
            keep = inliers.ravel() > 0
            residual = np.linalg.norm(_pixels(rig.cameras[j], _rays(rig.cameras[i], pi[keep])) - pj[keep], axis=1)
            assert np.median(residual) < MAX_MEDIAN_RESIDUAL_PX, (name, i, j, np.median(residual))
            checked += 1
    assert checked >= 2, name  # three photos in a row: at least two overlapping pairs


def _singles(rig, images, gains):
    return [
        stitch_equirect(Rig((cam,), rig.stitch), OVERLAP_HEIGHT, images=[im], gains=[g])
        for cam, im, g in zip(rig.cameras, images, gains, strict=True)
    ]


def _overlaps(singles):
    """(i, j, mean step in codes, PSNR) where cameras i and j both see at least a pixel inside their borders."""
    out = []
    for i in range(len(singles)):
        for j in range(i + 1, len(singles)):
            both = (singles[i][1] >= 1.0) & (singles[j][1] >= 1.0)
            if both.sum() < 1000:
                continue
            a = 255.0 * srgb_encode(np.clip(singles[i][0][both], 0, 1))
            b = 255.0 * srgb_encode(np.clip(singles[j][0][both], 0, 1))
            out.append((i, j, float(np.mean(a - b)), 10.0 * math.log10(255.0**2 / float(np.mean((a - b) ** 2)))))
    return out


def test_overlaps_agree_photometrically(photo_set):
    name, _, _, rig = photo_set
    images = read_rig_images(rig)
    gains = camera_gains(rig, images, exposure_compensation=True)
    overlaps = _overlaps(_singles(rig, images, gains))
    assert len(overlaps) >= 2, name
    for i, j, step, psnr in overlaps:
        assert abs(step) < MAX_STEP_CODES, (name, i, j, step)
        assert psnr > MIN_OVERLAP_PSNR_DB, (name, i, j, psnr)
    if name.startswith("petra"):
        # Exposed differently: without compensation the seams step by 23–30 codes.
        plain = _overlaps(_singles(rig, images, np.ones(len(images))))
        assert max(abs(step) for _, _, step, _ in plain) > 5 * MAX_STEP_CODES

    # The PSNR measures alignment: camera 1 turned 0.5° about its vertical axis loses at least 3 dB.
    i, j, _, psnr = next(o for o in overlaps if 1 in o[:2])
    turned = dataclasses.replace(
        rig.cameras[1],
        rotation=tuple(
            tuple(r) for r in (rig.cameras[1].matrix @ orientation_matrix(math.radians(0.5), 0.0, 0.0)).tolist()
        ),
    )
    off = Rig(tuple(turned if k == 1 else cam for k, cam in enumerate(rig.cameras)), rig.stitch)
    worse = {(a, b): p for a, b, _, p in _overlaps(_singles(off, images, gains))}
    assert worse[(i, j)] < psnr - 3.0, (name, psnr, worse[(i, j)])

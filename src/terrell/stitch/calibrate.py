"""Calibrating a rotation-only rig from overlapping photos (multi-camera stitching, part 3).

:func:`calibrate` estimates every camera's orientation (and, unless given, its focal length) from the
images alone, with OpenCV's stitching machinery (M. Brown & D. Lowe, "Automatic panoramic image
stitching using invariant features", IJCV 74 (2007)):

1. features: SIFT (ORB where SIFT is missing) through ``cv2.detail.computeImageFeatures2``, on the
   images scaled down (area filter, one scale for all) to at most :data:`REGISTRATION_MEGAPIXELS`,
   as OpenCV's ``stitching_detailed`` does; focal lengths scale back exactly by the same factor;
2. pairwise matches with a RANSAC homography per pair (``cv2.detail_BestOf2NearestMatcher``); every
   image must be connected to the others by confident matches (``cv2.detail.leaveBiggestComponent``);
3. an initial guess of focal lengths and rotations from the homographies
   (``cv2.detail_HomographyBasedEstimator``);
4. a rotation-only bundle adjustment: without ``focal_px``, ``cv2.detail_BundleAdjusterRay``
   (minimises the distances between matched rays, refining each camera's rotation and focal length);
   with ``focal_px``, ``cv2.detail_BundleAdjusterReproj`` with an all-zero refinement mask (the Ray
   adjuster ignores the mask), which refines the rotations only (reprojection error) and holds the
   focal length at ``focal_px``.

**Conventions.** OpenCV's camera rotation R' maps camera coordinates with x right, **y down**, z
forward to a world frame with y down. terrell's cameras (docs/design.md §1) have y up, so with
F = diag(1, −1, 1) the terrell camera-to-world matrix is F·R'·F. The result is a **relative**
calibration: photos carry no absolute orientation, so the global rotation is fixed such that camera 0
has yaw 0, pitch 0 and roll 0 (its rotation is the identity) and every other camera is expressed
relative to it: Rᵢ = R₀ᵀ·Rᵢ. Level the rig afterwards (edit camera 0's orientation) if camera 0 was
not level.

**Principal point.** The principal point is held at the image centre. OpenCV puts pixel centres at
integers, so its centre is ((W − 1)/2, (H − 1)/2); in terrell's convention (pixel centres at +0.5,
:mod:`terrell.stitch.rig`) that is (W/2, H/2): cx = cx' + 0.5, cy = cy' + 0.5. No lens distortion is
estimated (k1 = k2 = 0).

Every error is a one-line :class:`terrell.errors.InputError`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import NDArray

from terrell.colour.transfer import srgb_decode_lut
from terrell.errors import InputError
from terrell.io.images import read_image
from terrell.io.video import VideoFrameReader
from terrell.stitch.rig import VIDEO_EXTENSIONS, Rig, RigCamera

__all__ = ["calibrate", "MATCH_CONFIDENCE", "COMPONENT_CONFIDENCE", "REGISTRATION_MEGAPIXELS"]

#: Match confidence of the nearest-neighbour ratio test of ``BestOf2NearestMatcher`` (OpenCV's default
#: for SIFT-like features is 0.65 for ORB, 0.3 for SURF; 0.3 suits SIFT).
MATCH_CONFIDENCE = 0.3

#: Pairwise confidence (inliers / (8 + 0.3·matches)) above which two images count as overlapping.
COMPONENT_CONFIDENCE = 1.0

#: Largest image area (in megapixels) on which features are found and the rig is adjusted (OpenCV's
#: ``stitching_detailed`` default ``work_megapix``). Rotations do not depend on the resolution. Measured
#: on the Petra photos (3000×1987, handheld): 11.4 s at full size, 4.2 s at 0.6 MP, with median
#: residuals of independent SIFT matches through the calibrated rig of 1.2–1.8 px and 1.2–1.9 px
#: (full-size pixels; 1.3–1.9 px at 3 MP: the handheld parallax, not the scale, limits them).
REGISTRATION_MEGAPIXELS = 0.6

#: The y-flip between OpenCV's camera/world frames (y down) and terrell's (y up).
_FLIP = np.diag([1.0, -1.0, 1.0])


def calibrate(image_paths: Sequence[str | os.PathLike[str]], *, focal_px: float | None = None, frame: int = 0) -> Rig:
    """Estimate a rotation-only rig from overlapping photos (method and conventions: module docstring).

    Parameters
    ----------
    image_paths : sequence of paths
        Two or more overlapping images taken from one centre of projection (any format
        :func:`terrell.io.images.read_image` reads). Camera 0 defines the reference orientation.
    focal_px : float, optional
        Known focal length in pixels, the same for every camera; estimated when None.
    frame : int
        For videos (all paths must then be videos of a synchronised rig,
        :data:`terrell.stitch.rig.VIDEO_EXTENSIONS`): the frame (from 0) of each that is matched. The
        rig written names the videos, with frame offset 0.

    Returns
    -------
    Rig
        One camera per image, in order: focal length, principal point at the image centre (terrell's
        convention), no distortion, exposure 0 EV, and the rotation relative to camera 0.

    Raises
    ------
    InputError
        Fewer than two images, an unreadable image, images that do not overlap (no confident matches)
        or a failed estimation.
    """
    paths = [Path(p) for p in image_paths]
    if len(paths) < 2:
        raise InputError(f"calibration needs at least 2 overlapping images, got {len(paths)}")
    if focal_px is not None:
        if (
            isinstance(focal_px, bool)
            or not isinstance(focal_px, (int, float))
            or not math.isfinite(focal_px)
            or focal_px <= 0
        ):
            raise InputError(f"focal_px must be a positive focal length in pixels, got {focal_px!r}")

    is_video = [p.suffix.lower() in VIDEO_EXTENSIONS for p in paths]
    if any(is_video) and not all(is_video):
        raise InputError(
            f"expected only still images or only videos, got both ('{paths[is_video.index(True)]}' is a video)"
        )
    if isinstance(frame, bool) or not isinstance(frame, int) or frame < 0:
        raise InputError(f"frame must be an integer >= 0, got {frame!r}")

    images = []
    sizes = []
    for path in paths:
        try:
            linear = _read_frame(path, frame) if is_video[0] else read_image(path)
        except InputError as exc:
            raise InputError(" ".join(str(exc).split())) from None
        except Exception as exc:  # noqa: BLE001 - any decoder failure is a bad input
            raise InputError(f"'{path}': expected a readable image, got {type(exc).__name__}") from None
        sizes.append(linear.shape[:2])
        images.append(linear)
    # One registration scale for all images (from the largest), so that focal lengths scale uniformly.
    largest = max(h * w for h, w in sizes)
    scale = min(1.0, math.sqrt(REGISTRATION_MEGAPIXELS * 1e6 / largest))
    # Scaled in linear light (where averaging is right), then encoded as the 8-bit sRGB the detectors expect.
    if scale < 1.0:
        images = [_downscale(image, scale) for image in images]
    srgb8 = [_to_srgb8_bgr(image) for image in images]

    finder = cv2.SIFT_create() if hasattr(cv2, "SIFT_create") else cv2.ORB.create(nfeatures=4000)
    features = []
    for i, (path, image) in enumerate(zip(paths, srgb8, strict=True)):
        feat = cv2.detail.computeImageFeatures2(finder, image)
        feat.img_idx = i
        if len(feat.keypoints) < 8:
            raise InputError(f"'{path}': expected an image with detail to match, got {len(feat.keypoints)} features")
        features.append(feat)

    matcher = cv2.detail.BestOf2NearestMatcher(False, MATCH_CONFIDENCE)
    pairwise = matcher.apply2(features)
    matcher.collectGarbage()
    pairwise = _restore_close_pairs(pairwise)

    kept = list(cv2.detail.leaveBiggestComponent(features, pairwise, COMPONENT_CONFIDENCE))
    kept = [int(np.asarray(k).ravel()[0]) for k in kept]
    if len(kept) != len(paths):
        alone = [str(paths[i]) for i in range(len(paths)) if i not in kept]
        raise InputError(
            f"expected overlapping images (confident feature matches linking all of them), got {len(alone)} "
            f"not connected to the rest: {', '.join(repr(a) for a in alone)}"
        )

    estimator = cv2.detail.HomographyBasedEstimator()
    # cameras is an output argument: None asks OpenCV for a new list (its stubs want a list there).
    ok, cameras = estimator.apply(features, pairwise, None)  # type: ignore[arg-type]
    if not ok or len(cameras) != len(paths):
        raise InputError("expected images whose overlaps give consistent homographies, got a failed rotation estimate")
    for cam, image in zip(cameras, srgb8, strict=True):
        h, w = image.shape[:2]
        cam.R = cam.R.astype(np.float32)
        cam.ppx = 0.5 * (w - 1)
        cam.ppy = 0.5 * (h - 1)
        cam.aspect = 1.0
        if focal_px is not None:
            cam.focal = float(focal_px) * scale

    adjuster: cv2.detail.BundleAdjusterBase
    if focal_px is None:
        adjuster = cv2.detail.BundleAdjusterRay()
    else:
        # BundleAdjusterRay always refines the focal length (it ignores the refinement mask);
        # BundleAdjusterReproj honours the mask, so with an all-zero mask only the rotations move.
        adjuster = cv2.detail.BundleAdjusterReproj()
        adjuster.setRefinementMask(np.zeros((3, 3), np.uint8))
    adjuster.setConfThresh(COMPONENT_CONFIDENCE)
    ok, cameras = adjuster.apply(features, pairwise, cameras)
    if not ok:
        raise InputError("expected images whose overlaps give a consistent calibration, got a failed bundle adjustment")

    rotations = [_FLIP @ np.asarray(cam.R, dtype=np.float64) @ _FLIP for cam in cameras]
    rotations = [_orthonormalise(r) for r in rotations]
    reference = rotations[0].T
    out = []
    for path, (h, w), image, cam, rotation in zip(paths, sizes, srgb8, cameras, rotations, strict=True):
        # Back to full-size pixels with this image's own (rounded) scale.
        focal = float(focal_px) if focal_px is not None else float(cam.focal) * w / image.shape[1]
        if not math.isfinite(focal) or focal <= 0:
            raise InputError(f"'{path}': expected a positive estimated focal length, got {focal!r}")
        relative = _orthonormalise(reference @ rotation)
        out.append(
            RigCamera(
                image_path=path.absolute(),
                width=int(w),
                height=int(h),
                focal_px=focal,
                cx=0.5 * (w - 1) + 0.5,  # OpenCV's (held) principal point, +0.5 per axis = w/2
                cy=0.5 * (h - 1) + 0.5,
                k1=0.0,
                k2=0.0,
                rotation=tuple(tuple(float(v) for v in row) for row in relative),  # type: ignore[arg-type]
                exposure_ev=0.0,
                is_video=is_video[0],
            )
        )
    return Rig(tuple(out))


def _read_frame(path: Path, frame: int) -> NDArray[np.float32]:
    """Frame ``frame`` of a video in linear light."""
    with VideoFrameReader(path) as reader:
        return srgb_decode_lut(8)[reader.frame(frame)]


def _restore_close_pairs(pairwise):
    """Undo OpenCV's zeroing of very confident pairs.

    ``BestOf2NearestMatcher`` sets the confidence of a pair to 0 when it exceeds 3 (it takes such
    images for near-duplicates), which drops strongly overlapping neighbours (e.g. 90° views 45° apart)
    from the graph. Their homography is still estimated, so the confidence is recomputed with OpenCV's
    own formula, inliers / (8 + 0.3·matches).
    """
    restored = []
    for info in pairwise:
        if (
            info.src_img_idx >= 0
            and info.confidence == 0.0
            and info.num_inliers > 0
            and info.H is not None
            and np.size(info.H) == 9
        ):
            info.confidence = float(info.num_inliers) / (8.0 + 0.3 * len(info.matches))
        restored.append(info)
    return restored


def _downscale(image: NDArray[np.float32], scale: float) -> NDArray[np.float32]:
    """``image`` resized by ``scale`` (area filter). The sizes round, so the scale is exact only to half a
    pixel over the image: a relative focal-length error below 1/(2·min(w, h)·scale)."""
    h, w = image.shape[:2]
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    # (OpenCV's stubs type the result as a matrix of any number type: it is float32, as is ``image``.)
    return cast(NDArray[np.float32], cv2.resize(image, size, interpolation=cv2.INTER_AREA))


def _to_srgb8_bgr(linear: NDArray[np.float32]) -> NDArray[np.uint8]:
    """8-bit sRGB-encoded BGR (what OpenCV's feature detectors expect)."""
    x = np.clip(linear, 0.0, 1.0).astype(np.float64)
    encoded = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)
    rgb = np.round(encoded * 255.0).astype(np.uint8)
    return np.ascontiguousarray(rgb[..., ::-1])


def _orthonormalise(matrix: NDArray[np.float64]) -> NDArray[np.float64]:
    """The nearest rotation (OpenCV's float32 matrices are orthonormal only to ~1e-7)."""
    u, _, vt = np.linalg.svd(matrix)
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:
        u[:, -1] *= -1
        rotation = u @ vt
    return rotation

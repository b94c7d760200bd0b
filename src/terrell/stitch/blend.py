"""Stitching a rotation-only rig into an equirect panorama, with feathered blending.

Every output texel's direction d (:func:`terrell.projections.equirect.equirect_to_direction`, pixel
centres at +0.5) is looked up in every camera by one compiled loop (:mod:`terrell.stitch.loops`):
the camera-space direction Rᵀd is projected with the pinhole + radial distortion model of
:mod:`terrell.stitch.rig` (terrell's pixel convention: continuous coordinates from the image corner,
pixel centres at +0.5, so an undistorted camera with the default principal point is the exact inverse
of terrell's ``perspective`` projection), and the image is sampled trilinearly from its mip pyramid at
the level the texel's footprint in the image asks for, so a panorama coarser than the photos does not
alias.

Blend: c(d) = Σ wᵢ·gᵢ·cᵢ(d) / Σ wᵢ with

* wᵢ the distance in pixels from (u, v) to the nearest border of image i (``feather=True``) or 1
  (``feather=False``) inside the image, and 0 outside it, behind the camera, or where the radial model
  folds back (d r_d / d r ≤ 0);
* gᵢ = 2^(−EVᵢ) undoing the rig's exposure offsets, times, with ``exposure_compensation=True``, a gain
  estimated from the overlaps (least squares on the log mean luminance of each overlapping pair, with a
  weak prior towards gain 1; after M. Brown & D. Lowe, "Automatic panoramic image stitching using
  invariant features", IJCV 74 (2007), §6, in the log domain).

Directions that no camera sees (Σ w = 0) get ``background`` and coverage 0. Coverage is min(1, Σ w):
1 wherever some camera sees the direction at least one pixel inside its border (with ``feather=False``:
anywhere inside), ramping to 0 at the edge of what the rig sees — an alpha for compositing.

**Why an intermediate panorama** (rather than sampling the cameras while rendering): the renderer's
anti-aliasing filters each output pixel's footprint over a mip pyramid of one equirect texture
(:mod:`terrell.sampling`); the strongly minified view ahead at high β needs that prefiltering, which
for raw cameras would mean a pyramid and a footprint transform per camera inside the hot loop, for
every output pixel of every frame. Stitching once makes the blend, the exposure compensation and the
coverage a one-off cost, gives the browser viewer one texture to upload, and lets every later stage
(render, viewer, films, spectral colour) treat a rig exactly as a panorama. The price is one extra
resampling, kept small by the automatic height (:func:`terrell.stitch.rig.auto_height`: about one
texel per camera pixel at the cameras' centres) and by the trilinear filter here.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.transfer import srgb_decode_lut
from terrell.constants import REC709_LUMA
from terrell.errors import InputError
from terrell.io.images import read_image
from terrell.io.video import VideoFrameReader
from terrell.jit import run_tiles
from terrell.projections.pinhole import INTRINSICS_FIELDS
from terrell.sampling.mipmap import MipPyramid
from terrell.stitch.loops import stitch_rows
from terrell.stitch.rig import Rig, RigCamera, auto_height

__all__ = ["stitch_equirect", "camera_gains", "read_rig_images", "decode_video_frame"]

#: Rec.709 luminance weights.
_LUMA = np.array(REC709_LUMA, dtype=np.float64)

#: Height of the panorama on which exposure gains are estimated, and the weight of the prior.
_GAIN_HEIGHT = 128
_GAIN_PRIOR = 1e-3


def stitch_equirect(
    rig: Rig,
    height: int | None = None,
    *,
    feather: bool | None = None,
    exposure_compensation: bool | None = None,
    background: Sequence[float] | None = None,
    images: Sequence[NDArray[np.float32]] | None = None,
    gains: ArrayLike | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Stitch the rig's images into an equirect panorama of ``height``×``2·height`` texels.

    Parameters
    ----------
    rig : Rig
        The cameras; its ``[stitch]`` settings give every option left as None.
    height : int, optional
        Panorama height in texels; None: the rig's, else :func:`terrell.stitch.rig.auto_height`.
    feather, exposure_compensation, background : optional
        Blend settings (module docstring); None: the rig's.
    images : sequence of (H, W, 3) float32 arrays, optional
        Linear images to use instead of reading the rig's files (one per camera, the rig's sizes):
        a frame of a video rig (:func:`read_rig_images`).
    gains : array_like of float, optional
        Per-camera multipliers to use as they are (instead of 2^(−EV) and the estimated compensation),
        e.g. :func:`camera_gains` measured once for all frames of a film.

    Returns
    -------
    panorama : ndarray, shape (height, 2·height, 3), float32
        Linear RGB (the images as :func:`terrell.io.images.read_image` decodes them, exposure offsets
        undone); ``background`` where no camera sees.
    coverage : ndarray, shape (height, 2·height), float32, in [0, 1]
        min(1, Σ w); exactly 0 where no camera sees the direction.

    Raises
    ------
    InputError
        If an image cannot be read or its size differs from the rig's.
    ValueError
        For a bad ``height``, ``background``, ``images`` or ``gains``.
    """
    if not rig.cameras:
        raise ValueError("the rig has no cameras")
    settings = rig.stitch
    if height is None:
        height = settings.height if settings.height is not None else auto_height(rig)
    if isinstance(height, bool) or not isinstance(height, (int, np.integer)) or height <= 0:
        raise ValueError(f"height must be a positive integer, got {height!r}")
    height = int(height)
    feather = settings.feather if feather is None else bool(feather)
    compensate = settings.exposure_compensation if exposure_compensation is None else bool(exposure_compensation)
    bg = np.asarray(settings.background if background is None else background, dtype=np.float32)
    if bg.shape != (3,) or not np.all(np.isfinite(bg)):
        raise ValueError(f"background must be three finite numbers (linear RGB), got {background!r}")
    images = read_rig_images(rig) if images is None else _check_images(rig, images)
    prepared = _prepare(rig, images)  # once, for the gains and the stitch
    if gains is None:
        gains_arr = _camera_gains(rig, prepared, compensate, feather)
    else:
        gains_arr = np.asarray(gains, dtype=np.float64)
        if gains_arr.shape != (len(rig.cameras),) or not np.all(np.isfinite(gains_arr)) or np.any(gains_arr < 0):
            raise ValueError(f"gains must be {len(rig.cameras)} finite numbers >= 0, got {gains!r}")
    return _stitch(prepared, height, feather, gains_arr, bg)


def camera_gains(
    rig: Rig, images: Sequence[NDArray[np.float32]], *, exposure_compensation: bool = True, feather: bool = True
) -> NDArray[np.float64]:
    """Per-camera multipliers: 2^(−EV) of the rig file, times the estimated compensation if asked."""
    return _camera_gains(rig, _prepare(rig, _check_images(rig, images)), exposure_compensation, feather)


def read_rig_images(rig: Rig, frame: int = 0) -> list[NDArray[np.float32]]:
    """The rig's images in linear light: the files of a still rig, or frame ``frame`` (+ each camera's
    ``frame_offset``) of a video rig.

    Raises
    ------
    InputError
        An unreadable file, a size that differs from the rig's, or a video shorter than the frame.
    """
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or frame < 0:
        raise ValueError(f"frame must be an integer >= 0, got {frame!r}")
    if not rig.is_video:
        return [_load_image(cam) for cam in rig.cameras]

    out = []
    for cam in rig.cameras:
        with VideoFrameReader(cam.image_path) as reader:
            out.append(decode_video_frame(cam, reader.frame(int(frame) + cam.frame_offset)))
    return out


def decode_video_frame(cam: RigCamera, frame: NDArray[np.uint8]) -> NDArray[np.float32]:
    """A camera's 8-bit sRGB video frame in linear light, its size checked against the rig's."""
    if frame.shape[:2] != (cam.height, cam.width):
        raise InputError(
            f"'{cam.image_path}': expected {cam.width}x{cam.height} frames as the rig says, "
            f"got {frame.shape[1]}x{frame.shape[0]}"
        )
    return srgb_decode_lut(8)[frame]


# --------------------------------------------------------------------------------------------------


def _load_image(cam: RigCamera) -> NDArray[np.float32]:
    image = read_image(cam.image_path)
    if image.shape[:2] != (cam.height, cam.width):
        raise InputError(
            f"'{cam.image_path}': expected a {cam.width}x{cam.height} image as the rig says, "
            f"got {image.shape[1]}x{image.shape[0]}"
        )
    return image


def _check_images(rig: Rig, images: Sequence[NDArray]) -> list[NDArray[np.float32]]:
    if len(images) != len(rig.cameras):
        raise ValueError(f"expected {len(rig.cameras)} images (one per camera), got {len(images)}")
    out = []
    for i, (cam, image) in enumerate(zip(rig.cameras, images, strict=True)):
        arr = np.asarray(image, dtype=np.float32)
        if arr.shape != (cam.height, cam.width, 3):
            raise ValueError(f"images[{i}] must have shape {(cam.height, cam.width, 3)}, got {arr.shape}")
        out.append(arr)
    return out


def _camera_gains(rig: Rig, prepared: _Prepared, compensate: bool, feather: bool) -> NDArray[np.float64]:
    gains = np.array([2.0 ** (-cam.exposure_ev) for cam in rig.cameras])
    if compensate and len(rig.cameras) > 1:
        gains = gains * _estimate_gains(prepared, gains, feather)
    return gains


def _estimate_gains(prepared: _Prepared, gains: NDArray[np.float64], feather: bool) -> NDArray[np.float64]:
    """Relative gains (multipliers, geometric mean pulled to 1) that match the cameras in their overlaps.

    ``gains`` are the gains already applied (2^(−EV)). For each overlapping pair (i, j), with Lᵢⱼ the
    log2 mean luminance of camera i over the overlap (solid-angle weighted), the log gains a minimise
    Σ Nᵢⱼ (aᵢ + Lᵢⱼ − aⱼ − Lⱼᵢ)² + λ Σ aᵢ², Nᵢⱼ the overlap's share of the sphere.
    """
    n = prepared.rotations.shape[0]
    height = _GAIN_HEIGHT
    y = np.arange(height) + 0.5
    area = np.broadcast_to(np.cos(0.5 * np.pi - np.pi * y / height)[:, None], (height, 2 * height))
    # Each camera on its own: where it sees, and its luminance there (gain applied).
    seen, luminance = [], []
    for i in range(n):
        colour, cover = _stitch(prepared, height, feather, gains, np.zeros(3, np.float32), camera=i)
        seen.append(cover > 0.0)
        luminance.append(colour.astype(np.float64) @ _LUMA)
    total = 0.0
    matrix = _GAIN_PRIOR * np.eye(n)
    rhs = np.zeros(n)
    tiny = 1e-12
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            both = seen[i] & seen[j]
            if not np.any(both):
                continue
            a = area[both]
            count = float(np.sum(a))
            sum_i = float(np.sum(a * luminance[i][both]))
            sum_j = float(np.sum(a * luminance[j][both]))
            if count <= 0.0 or sum_i <= tiny or sum_j <= tiny:
                continue
            pairs.append((i, j, count, np.log2(sum_i) - np.log2(sum_j)))  # L_ij − L_ji (same count cancels)
            total += count
    for i, j, count, diff in pairs:
        weight = count / total
        # residual a_i − a_j + diff
        matrix[i, i] += weight
        matrix[j, j] += weight
        matrix[i, j] -= weight
        matrix[j, i] -= weight
        rhs[i] -= weight * diff
        rhs[j] += weight * diff
    log_gain = np.linalg.solve(matrix, rhs)
    log_gain -= log_gain.mean()
    return 2.0**log_gain


class _Prepared(NamedTuple):
    """Everything the compiled loop reads about the cameras (their images' pyramid, poses, intrinsics)."""

    pyramid: MipPyramid
    rotations: NDArray[np.float64]
    intrinsics: NDArray[np.float64]


def _prepare(rig: Rig, images: Sequence[NDArray[np.float32]]) -> _Prepared:
    # One clamp-addressed pyramid holds every camera's image (area-averaged halvings in linear light).
    pyramid = MipPyramid.from_images([np.ascontiguousarray(image, dtype=np.float32) for image in images])
    rotations = np.array([cam.matrix for cam in rig.cameras], dtype=np.float64)
    intrinsics = np.array(
        [[getattr(cam, field) for field in INTRINSICS_FIELDS] for cam in rig.cameras], dtype=np.float64
    )
    return _Prepared(pyramid, rotations, intrinsics)


def _stitch(prepared: _Prepared, height, feather, gains, background, camera: int | None = None):
    """Run the compiled loop over the whole panorama, for every camera or only ``camera``."""
    count = prepared.rotations.shape[0]
    cameras = np.arange(count, dtype=np.int64) if camera is None else np.array([camera], dtype=np.int64)
    panorama = np.empty((height, 2 * height, 3), dtype=np.float32)
    coverage = np.empty((height, 2 * height), dtype=np.float32)
    bg = np.asarray(background, dtype=np.float32)
    gains = np.ascontiguousarray(gains, dtype=np.float64)
    run_tiles(
        stitch_rows,
        height,
        cameras,
        prepared.rotations,
        prepared.intrinsics,
        bool(feather),
        prepared.pyramid.texture,
        gains,
        bg,
        panorama,
        coverage,
    )
    return panorama, coverage

"""Panoramas recorded along a path: which recording a moving camera sees at each position.

The paper's film renderer (Weiskopf, Kobras & Ruder 2000, §5.4) evaluates the plenoptic function at
the camera's position from footage recorded there: a numbered image sequence or a 360° video taken
while walking (or driving) along a path. Each recorded frame has a position along the path, from a
constant recording speed (frame n at speed·(n − first)/recorded_fps metres) or from a CSV of
per-frame positions (distances are the lengths along the polyline through them). For a camera that
has travelled x metres (in the object frame), :meth:`Recording.locate` gives the recorded frame(s)
there — the nearest, or the two neighbours and the blend weight — holding the last recording past
the end of the path. :meth:`Recording.tangent` gives the path's direction there (``along = "path"``).

Video frames are decoded in order (films only move forward along the path), with the two most
recent kept; an image sequence is read frame by frame. Frames are sRGB-decoded to linear light.

A ``rig`` source is the paper's multi-camera footage: a rotation-only rig of synchronised videos
(:mod:`terrell.stitch.rig`; frame n + ``frame_offset`` of each camera is one instant). Recorded frame n
is the stitch of the cameras' frames at that instant (:func:`terrell.stitch.stitch_equirect`, with the
rig's ``[stitch]`` settings). The cameras' exposure gains (offsets and, if on, the compensation) are
measured once, on the first recorded frame, and held for the whole film so that the stitch does not
flicker; the recording has as many frames as its shortest camera (after its offset).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from terrell.errors import InputError
from terrell.film.scene import Source, _given
from terrell.io.config import file_problem
from terrell.io.video import VideoFrameReader, read_video_info
from terrell.sampling.panorama import Panorama
from terrell.sources import panorama_from_file
from terrell.stitch.blend import camera_gains, decode_video_frame, stitch_equirect
from terrell.stitch.rig import Rig, load_rig

__all__ = ["Recording"]

#: Recorded panoramas kept decoded at once (the two a blend needs).
_CACHE = 2


class Recording:
    """The recorded frames of a ``frames`` or ``video`` source and their distances along the path.

    Video frames are decoded by ffmpeg processes started on demand; :meth:`close` (or the ``with``
    block) stops them, as :func:`terrell.film.render_movie` does when a film ends.
    """

    def __init__(self, source: Source) -> None:
        if not source.recorded:
            raise ValueError("a Recording needs a recorded source (frames, video or rig)")
        self.source = source
        # Every recorded source has a path (only a sky-only scene has none).
        self._path: Path = _given(source.path, "a path", source.kind)
        self._rig: Rig | None = None
        self._rig_gains: NDArray[np.float64] | None = None
        self._rig_readers: list[VideoFrameReader] = []
        if source.kind == "rig":
            self._rig = load_rig(self._path)
            if not self._rig.is_video:
                raise InputError(
                    f"'{source.path}': a rig source needs cameras that are videos; "
                    "a rig of still images is one panorama (give it as [source] panorama)"
                )
        if source.positions is not None:
            numbers = np.array([p[0] for p in source.positions], dtype=np.int64)
            points = np.array([p[1:] for p in source.positions], dtype=np.float64)
            steps = _segment_lengths(points)
            self.positions_m: NDArray[np.float64] | None = points
            self.distances_m = np.concatenate([[0.0], np.cumsum(steps)])
        else:
            first, count, fps = self._extent()
            numbers = first + np.arange(count, dtype=np.int64)
            self.positions_m = None
            speed_m_s = _given(source.speed_m_s, "speed_m_s or positions", source.kind)
            self.distances_m = speed_m_s * np.arange(count) / fps
        if numbers.size < 1:
            raise InputError(f"'{source.path}': the recording has no frames")
        self.frame_numbers = numbers
        self._moving: NDArray[np.int64] | None = None
        self._cache: OrderedDict[int, object] = OrderedDict()
        self._video: VideoFrameReader | None = None

    @property
    def length_m(self) -> float:
        """Length of the recorded path (m)."""
        return float(self.distances_m[-1])

    def locate(self, x_m: float) -> tuple[int, int, float]:
        """Indices (into the recording) of the frames around distance ``x_m`` and the weight of the
        second: (i, i + 1, w) with x between their distances (w in [0, 1]); past the end, the last."""
        d = self.distances_m
        if x_m <= d[0] or d.size == 1:
            return 0, 0, 0.0
        if x_m >= d[-1]:
            last = d.size - 1
            return last, last, 0.0
        i = int(np.searchsorted(d, x_m, side="right") - 1)
        w = (x_m - d[i]) / (d[i + 1] - d[i])
        return i, i + 1, float(w)

    def nearest(self, x_m: float) -> int:
        """Index of the recorded frame nearest to distance ``x_m``."""
        i, j, w = self.locate(x_m)
        return j if w >= 0.5 else i

    def tangent(self, x_m: float) -> tuple[float, float]:
        """(yaw, pitch) in radians of the path's direction at distance ``x_m`` (CSV positions only)."""
        if self.positions_m is None:
            raise InputError(
                f"'{self.source.path}': along = \"path\" needs positions_csv (a constant speed gives no direction)"
            )
        i, _, _ = self.locate(x_m)
        i = min(i, len(self.positions_m) - 2)
        # Where the camera stood still between two recordings (at the path's ends: locate never
        # stops inside such a segment) the segment has no direction: take the nearest that has one.
        moving = self._moving_segments()
        if moving.size == 0:
            raise InputError(
                f"'{self.source.path}': along = \"path\" needs a path of positive length, got every position equal"
            )
        k = int(np.searchsorted(moving, i))
        around = moving[max(k - 1, 0) : k + 1]
        i = int(around[np.argmin(np.abs(around - i))])
        step = self.positions_m[i + 1] - self.positions_m[i]
        x, y, z = step / _segment_lengths(self.positions_m[i : i + 2])[0]
        return math.atan2(x, z), math.asin(max(-1.0, min(1.0, y)))

    def panorama(self, index: int):
        """The recorded panorama ``index`` (into :attr:`frame_numbers`) as a :class:`Panorama`."""
        if index in self._cache:
            self._cache.move_to_end(index)
            return self._cache[index]
        if self.source.kind == "frames":
            panorama = panorama_from_file(self.source.frame_path(int(self.frame_numbers[index])))
        elif self.source.kind == "rig":
            panorama = Panorama(self._rig_frame(int(self.frame_numbers[index])), encoding="linear")
        else:
            panorama = Panorama(self._video_frame(int(self.frame_numbers[index])))
        self._cache[index] = panorama
        while len(self._cache) > _CACHE:
            self._cache.popitem(last=False)
        return panorama

    # --- private -------------------------------------------------------------------------------------

    def _moving_segments(self) -> NDArray[np.int64]:
        """Indices of the path's segments of positive length (computed once)."""
        if self._moving is None:
            self._moving = np.flatnonzero(np.diff(self.distances_m) > 0.0)
        return self._moving

    def _extent(self) -> tuple[int, int, float]:
        """First frame number, frame count and recording rate of a constant-speed recording."""
        source = self.source
        if source.kind == "frames":
            first = source.first or 0
            if source.last is not None:
                count = source.last - first + 1
            else:
                count = 0
                while file_problem(source.frame_path(first + count)) is None:
                    count += 1
            if count < 1:
                raise InputError(f"'{source.frame_path(first)}': the first frame of the recording is missing")
            return first, count, float(_given(source.recorded_fps, "recorded_fps", source.kind))

        if source.kind == "rig":
            assert self._rig is not None  # loaded in __init__ for a rig source
            cameras = self._rig.cameras
            infos = [read_video_info(cam.image_path) for cam in cameras]
            count = min(int(info["frames"]) - cam.frame_offset for info, cam in zip(infos, cameras, strict=True))
            if count < 1:
                raise InputError(f"'{source.path}': the rig's videos have no frame in common after their frame offsets")
            return 0, count, float(source.recorded_fps or infos[0]["fps"])
        info = read_video_info(self._path)
        fps = float(source.recorded_fps or info["fps"])
        return 0, int(info["frames"]), fps

    def _rig_frame(self, number: int) -> NDArray[np.float32]:
        """The stitched panorama of the rig's instant ``number`` (linear light)."""
        rig = self._rig
        assert rig is not None  # loaded in __init__ for a rig source
        images = None
        if self._rig_gains is None:
            # Measured once, always on the recording's first frame (whatever frame a resumed film
            # starts with), and held: no flicker, and the same film on every run.
            first_number = int(self.frame_numbers[0])
            first = self._rig_images(first_number)
            self._rig_gains = camera_gains(
                rig, first, exposure_compensation=rig.stitch.exposure_compensation, feather=rig.stitch.feather
            )
            if number == first_number:
                images = first  # not decoded twice
        if images is None:
            images = self._rig_images(number)
        panorama, _coverage = stitch_equirect(rig, images=images, gains=self._rig_gains)
        return panorama

    def _rig_images(self, number: int) -> list[NDArray[np.float32]]:
        """Every camera's frame of instant ``number`` (frame number + its offset), in linear light."""
        assert self._rig is not None  # loaded in __init__ for a rig source
        cameras = self._rig.cameras
        if not self._rig_readers:
            self._rig_readers = [VideoFrameReader(cam.image_path) for cam in cameras]
        return [
            decode_video_frame(cam, reader.frame(number + cam.frame_offset))
            for cam, reader in zip(cameras, self._rig_readers, strict=True)
        ]

    def close(self) -> None:
        """Stop every video decoder the recording started (a later frame starts them again)."""
        if self._video is not None:
            self._video.close()
            self._video = None
        for reader in self._rig_readers:
            reader.close()
        self._rig_readers = []

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _video_frame(self, number: int) -> NDArray[np.uint8]:
        """Frame ``number`` of the video (sRGB uint8), decoding forwards (restarting if asked back)."""
        if self._video is None:
            self._video = VideoFrameReader(self._path)
        return self._video.frame(number)


#: Segment lengths (m) numpy's norm computes exactly enough: it squares the coordinates, which
#: overflow beyond 1e154 and lose digits (to 0 at last) below 1e-154. Outside this range the lengths
#: are taken from math.dist, which scales first, as the scene reader measures the path; inside it
#: nothing changes for real footage.
_NORM_RANGE_M = (1e-150, 1e150)


def _segment_lengths(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Lengths of the segments of a polyline, (N, 3) → (N − 1,): numpy's norm, or math.dist where
    the norm's squares would overflow or underflow (:data:`_NORM_RANGE_M`)."""
    with np.errstate(over="ignore", under="ignore"):
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    low, high = _NORM_RANGE_M
    for k in np.flatnonzero(~((lengths >= low) & (lengths <= high))):
        lengths[k] = math.dist(points[k], points[k + 1])
    return lengths

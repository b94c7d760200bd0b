"""Video files: H.264 MP4 writing (optionally tagged as 360° equirect video) and frame reading.

:class:`Mp4Writer` pipes 8-bit sRGB frames to the ffmpeg binary bundled with ``imageio-ffmpeg`` and
encodes them with libx264 (``yuv420p``, limited range, BT.709 matrix, tagged BT.709 primaries and the
sRGB transfer curve, ``+faststart`` so that the index comes before the media data and a film can be
played while it downloads). The output is deterministic: the same frames and settings give a
byte-identical file (bit-exact muxing without version strings or dates, bit-exact swscale conversion,
a fixed x264 thread count so that the result does not depend on the number of CPU cores).

Writes are atomic (:func:`terrell.io.atomic.atomic_path`): ffmpeg writes a hidden temporary file beside
the target which is renamed onto it only when encoding (and metadata injection) succeeded. An
exception inside the ``with`` block, or a failed encode, deletes the temporary and leaves an existing
file of that name untouched. With ``spherical=True`` the finished file gets the 360° metadata VR players
read (:func:`terrell.io.spherical_metadata.inject_spherical_metadata`).

:func:`read_video_info` and :class:`VideoFrameReader` read videos (a rig's cameras, a recorded film's
source) through the same ffmpeg, as 8-bit sRGB RGB frames.

References
----------
- ITU-R BT.709-6 (matrix, primaries); IEC 61966-2-1:1999 (sRGB transfer characteristic).
- FFmpeg documentation: ``mov``/``mp4`` muxer (``-movflags +faststart``), ``scale`` and ``setparams``
  filters, ``framecrc`` muxer; x264 ``--threads``.
"""

from __future__ import annotations

import math
import numbers
import os
import subprocess
import tempfile
from contextlib import AbstractContextManager
from fractions import Fraction
from pathlib import Path
from typing import IO, Any

import numpy as np

from terrell.errors import InputError, OutputError
from terrell.io._files import file_problem
from terrell.io.atomic import atomic_path
from terrell.io.spherical_metadata import inject_spherical_metadata

__all__ = [
    "X264_PRESETS",
    "Mp4Writer",
    "VideoFrameReader",
    "read_video_info",
]

#: libx264 presets, fastest first (``preset`` argument of :class:`Mp4Writer`).
X264_PRESETS: tuple[str, ...] = (
    "ultrafast",
    "superfast",
    "veryfast",
    "faster",
    "fast",
    "medium",
    "slow",
    "slower",
    "veryslow",
    "placebo",
)

#: x264 frame threads. Fixed, not "auto" (1.5 × the number of cores), because x264's bitstream depends
#: on its thread count (measured: 8 threads give different packets from 1-4 at 1080p, and the count is
#: written into the stream's option string): a fixed count makes the file independent of the machine.
#: Runs of the same count are byte-identical; 8 keeps most of the parallel speed-up of ordinary CPUs.
X264_THREADS = 8


def _ffmpeg_exe() -> str:
    """Path of the ffmpeg binary bundled with imageio-ffmpeg."""
    try:
        import imageio_ffmpeg
    except ImportError as error:  # pragma: no cover - a declared dependency
        raise OutputError("cannot encode video: the imageio-ffmpeg package is not installed") from error
    return imageio_ffmpeg.get_ffmpeg_exe()


# --- writer ----------------------------------------------------------------------------------------


class Mp4Writer:
    """Context manager that encodes RGB frames into an H.264 MP4 file, atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The MP4 file to write (its directory must exist). Replaced only once the film is complete.
    fps : float, fractions.Fraction or str
        Frame rate. Floats are turned into the nearest fraction with denominator at most 1001, so that
        ``30000 / 1001`` (29.97) and ``24000 / 1001`` come out exact; ``Fraction(30000, 1001)`` and
        ``"30000/1001"`` are taken as they are.
    size : tuple of int
        ``(width, height)`` of every frame in pixels; both must be even (H.264 4:2:0 chroma).
    crf : int, optional
        x264 constant rate factor, 0 (lossless luma) to 51; 18 (default) is visually transparent for
        most content.
    preset : str, optional
        x264 speed/size trade-off, one of :data:`X264_PRESETS` (default ``"medium"``).
    spherical : bool, optional
        Tag the film as monoscopic 360° equirectangular video (Spherical Video V1 and V2 metadata).

    Raises
    ------
    ValueError
        If ``size`` is not two positive even integers, ``fps`` is not a positive finite rate, ``crf`` is
        not an integer in [0, 51] or ``preset`` is unknown.
    OutputError
        If the directory of ``path`` does not exist or is not writable, or ffmpeg cannot be started
        (one-line message).

    Notes
    -----
    Frames are sRGB-encoded uint8 (H, W, 3) arrays in RGB order. They are converted to Y'CbCr with
    the BT.709 matrix into limited range and 4:2:0 by ffmpeg's bit-exact swscale, and the stream is
    tagged BT.709 (matrix, primaries) with the IEC 61966-2-1 (sRGB) transfer curve.

    Examples
    --------
    >>> with Mp4Writer("flight.mp4", fps=24, size=(1920, 1080)) as film:  # doctest: +SKIP
    ...     for frame in frames:
    ...         film.write(frame)
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        fps: float | Fraction | str,
        size: tuple[int, int],
        crf: int = 18,
        preset: str = "medium",
        spherical: bool = False,
    ) -> None:
        if not isinstance(path, (str, os.PathLike)):
            raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
        self._path = Path(path)
        self._width, self._height = _check_size(size)
        self._fps = _as_frame_rate(fps)
        if isinstance(crf, bool) or not isinstance(crf, numbers.Integral) or not 0 <= crf <= 51:
            raise ValueError(f"crf must be an integer from 0 to 51, got {crf!r}")
        if preset not in X264_PRESETS:
            raise ValueError(f"preset must be one of {', '.join(X264_PRESETS)}; got {preset!r}")
        # Annotated for mypy, which does not infer these attributes here.
        self._crf: int = int(crf)
        self._preset: str = preset
        self._spherical: bool = bool(spherical)
        self._frames: int = 0
        self._closed: bool = False
        self._process: subprocess.Popen[bytes] | None = None

        # ffmpeg's messages go to an anonymous file (a pipe could fill up and block it).
        self._stderr: IO[bytes] = tempfile.TemporaryFile()
        # The temporary file beside the target; atomic_path raises OutputError for a bad directory.
        self._atomic: AbstractContextManager[Path] = atomic_path(self._path)
        try:
            self._temporary: Path = self._atomic.__enter__()
        except BaseException:
            self._closed = True
            self._stderr.close()
            raise
        try:
            self._process = subprocess.Popen(
                self._command(),
                stdin=subprocess.PIPE,
                stdout=subprocess.DEVNULL,
                stderr=self._stderr,
            )
        except OSError as error:
            self._discard()
            raise OutputError(f"cannot write '{self._path}': cannot start ffmpeg ({error})") from error

    # -- public interface --

    @property
    def path(self) -> Path:
        """The final path of the film."""
        return self._path

    @property
    def fps(self) -> Fraction:
        """The frame rate as an exact fraction."""
        return self._fps

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` of the frames."""
        return (self._width, self._height)

    @property
    def frames_written(self) -> int:
        """Number of frames handed to :meth:`write` so far."""
        return self._frames

    @property
    def closed(self) -> bool:
        """Whether the writer has been closed or aborted."""
        return self._closed

    def write(self, frame: np.ndarray) -> None:
        """Append one frame.

        Parameters
        ----------
        frame : numpy.ndarray
            uint8 array of shape ``(height, width, 3)``, sRGB-encoded, RGB order.

        Raises
        ------
        TypeError
            If ``frame`` is not a uint8 array.
        ValueError
            If its shape is not ``(height, width, 3)``, or the writer is closed.
        OutputError
            If ffmpeg stopped (the film is then abandoned: no file is left).
        """
        if self._closed:
            raise ValueError(f"cannot write to '{self._path}': the writer is closed")
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
            kind = frame.dtype if isinstance(frame, np.ndarray) else type(frame).__name__
            raise TypeError(f"frame must be a uint8 numpy array, got {kind}")
        expected = (self._height, self._width, 3)
        if frame.shape != expected:
            raise ValueError(f"frame must have shape {expected} (height, width, RGB), got {frame.shape}")
        assert self._process is not None and self._process.stdin is not None
        try:
            self._process.stdin.write(np.ascontiguousarray(frame).data.cast("B"))
        except (BrokenPipeError, OSError) as error:
            message = self._failure_message()
            self._discard()
            raise OutputError(message) from error
        self._frames += 1

    def close(self) -> None:
        """Finish the film: flush the encoder, add spherical metadata if asked, rename into place.

        Calling it again does nothing.

        Raises
        ------
        OutputError
            If no frame was written, ffmpeg failed, or the file cannot be renamed into place; no file
            is left behind in that case.
        """
        if self._closed:
            return
        assert self._process is not None and self._process.stdin is not None
        if self._frames == 0:
            self._discard()
            raise OutputError(f"cannot write '{self._path}': no frames were written")
        try:
            self._process.stdin.close()
        except OSError:
            pass  # ffmpeg already gone: its exit status below says why
        returncode = self._process.wait()
        if returncode != 0:
            message = self._failure_message()
            self._discard()
            raise OutputError(message)
        try:
            if self._spherical:
                inject_spherical_metadata(self._temporary)
        except BaseException as error:
            self._discard()
            if isinstance(error, (InputError, OutputError)):
                raise OutputError(f"cannot write '{self._path}': {error}") from error
            raise
        self._closed = True
        self._stderr.close()
        self._atomic.__exit__(None, None, None)  # os.replace onto the final path

    def abort(self) -> None:
        """Abandon the film: stop ffmpeg and delete the temporary file (an existing file is kept)."""
        if not self._closed:
            self._discard()

    def __enter__(self) -> Mp4Writer:
        return self

    def __exit__(self, exc_type, exc, traceback) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:
        # An unclosed writer being collected: never let the temporary file or ffmpeg outlive it.
        if not getattr(self, "_closed", True) and getattr(self, "_atomic", None) is not None:
            try:
                self._discard()
            except Exception:  # pragma: no cover - interpreter shutdown
                pass

    def __repr__(self) -> str:
        state = "closed" if self._closed else f"{self._frames} frames"
        return (
            f"Mp4Writer('{self._path}', fps={self._fps}, size={self.size}, crf={self._crf}, "
            f"preset={self._preset!r}, spherical={self._spherical}, {state})"
        )

    # -- private --

    def _command(self) -> list[str]:
        """The ffmpeg command line: raw RGB on stdin → libx264 MP4 in the temporary file."""
        colour_conversion = (
            # BT.709 matrix into limited range, bit-exact (C code path, independent of the CPU's SIMD).
            "scale=out_color_matrix=bt709:out_range=tv:flags=bicubic+accurate_rnd+bitexact,"
            "format=yuv420p,"
            "setparams=range=tv:colorspace=bt709:color_primaries=bt709:color_trc=iec61966-2-1"
        )
        return [
            _ffmpeg_exe(),
            "-hide_banner",
            "-nostats",
            "-loglevel",
            "error",
            "-y",
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-video_size",
            f"{self._width}x{self._height}",
            "-framerate",
            f"{self._fps.numerator}/{self._fps.denominator}",
            "-i",
            "pipe:0",
            "-map",
            "0:v:0",
            "-vf",
            colour_conversion,
            "-c:v",
            "libx264",
            "-preset",
            self._preset,
            "-crf",
            str(self._crf),
            "-x264-params",
            f"threads={X264_THREADS}",
            "-pix_fmt",
            "yuv420p",
            "-colorspace",
            "bt709",
            "-color_primaries",
            "bt709",
            "-color_trc",
            "iec61966-2-1",
            "-color_range",
            "tv",
            "-movflags",
            "+faststart",
            "-fflags",
            "+bitexact",
            "-flags:v",
            "+bitexact",
            "-map_metadata",
            "-1",
            "-map_chapters",
            "-1",
            "-f",
            "mp4",
            str(self._temporary),
        ]

    def _failure_message(self) -> str:
        """One line saying that ffmpeg failed, with its last error line."""
        process = self._process
        if process is not None and process.poll() is None:
            try:
                process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                pass
        detail = _last_line(self._stderr)
        status = process.returncode if process is not None else None
        reason = detail or f"ffmpeg exited with status {status}"
        return f"cannot write '{self._path}': ffmpeg failed: {reason}"

    def _discard(self) -> None:
        """Stop ffmpeg and remove the temporary file; mark the writer closed."""
        self._closed = True
        process = self._process
        if process is not None:
            if process.stdin is not None:
                try:
                    process.stdin.close()
                except OSError:
                    pass
            if process.poll() is None:
                process.kill()
            process.wait()
        if not self._stderr.closed:
            self._stderr.close()
        # Throwing into atomic_path's generator deletes the temporary and re-raises our marker, which
        # the context manager protocol swallows (it returns False for the very exception it was given).
        marker = _Abandoned()
        try:
            self._atomic.__exit__(_Abandoned, marker, None)
        except _Abandoned:
            pass


class _Abandoned(Exception):
    """Marker thrown into atomic_path to make it delete the temporary file."""


def _check_size(size: Any) -> tuple[int, int]:
    """Validate ``(width, height)``: two positive even integers."""
    try:
        width, height = size
    except (TypeError, ValueError):
        raise ValueError(f"size must be (width, height), got {size!r}") from None
    for value in (width, height):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value <= 0:
            raise ValueError(f"size must be two positive integers (width, height), got {size!r}")
    if width % 2 or height % 2:
        raise ValueError(f"size must be even in both dimensions for H.264 4:2:0 video, got {int(width)}x{int(height)}")
    return int(width), int(height)


def _as_frame_rate(fps: Any) -> Fraction:
    """A positive, finite frame rate as an exact fraction (floats: denominator at most 1001)."""
    try:
        if isinstance(fps, bool):
            raise TypeError
        if isinstance(fps, str):
            rate = Fraction(fps.strip())
        elif isinstance(fps, numbers.Rational):
            rate = Fraction(fps)
        elif isinstance(fps, numbers.Real):
            if not math.isfinite(fps):
                raise ValueError
            rate = Fraction(float(fps)).limit_denominator(1001)
        else:
            raise TypeError
    except (TypeError, ValueError, ZeroDivisionError):
        raise ValueError(f"fps must be a positive frame rate (e.g. 24 or '30000/1001'), got {fps!r}") from None
    if rate <= 0 or rate > 1000:
        raise ValueError(f"fps must be a frame rate in (0, 1000], got {fps!r}")
    return rate


def _last_line(stream) -> str:
    """The last non-empty line of a binary temporary file, decoded, at most 300 characters."""
    try:
        stream.seek(0)
        text = stream.read().decode("utf-8", "replace")
    except (OSError, ValueError):
        return ""
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return lines[-1][:300] if lines else ""


# --- video information ------------------------------------------------------------------------------


def read_video_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Frame count, frame rate, size and duration of the first video stream of a file.

    The packets are listed by ffmpeg's ``framecrc`` muxer with stream copy (no decoding), which gives
    the exact time base and packet durations; for H.264 in MP4 one packet is one frame.

    Parameters
    ----------
    path : str or os.PathLike
        A video file ffmpeg can read.

    Returns
    -------
    dict
        ``frames`` (int), ``fps`` (float), ``fps_rational`` (:class:`fractions.Fraction`, from the most
        common packet duration), ``width`` and ``height`` (int, pixels) and ``duration_s`` (float,
        sum of the packet durations).

    Raises
    ------
    InputError
        If the file does not exist or has no readable video stream (one-line message).
    """
    file = Path(path)
    problem = file_problem(file)
    if problem is not None:
        raise InputError(f"cannot read video '{file}': {problem}")
    command = [
        _ffmpeg_exe(), "-hide_banner", "-nostdin", "-loglevel", "error",
        "-i", str(file), "-map", "0:v:0", "-c", "copy", "-f", "framecrc", "-",
    ]  # fmt: skip
    result = subprocess.run(command, capture_output=True, check=False)
    stderr = result.stderr.decode("utf-8", "replace").strip().splitlines()
    if result.returncode != 0:
        reason = stderr[-1] if stderr else f"ffmpeg exited with status {result.returncode}"
        raise InputError(f"cannot read video '{file}': {reason[:300]}")
    time_base: Fraction | None = None
    width = height = None
    durations: list[int] = []
    try:
        for line in result.stdout.decode("utf-8", "replace").splitlines():
            if line.startswith("#tb 0:"):
                time_base = Fraction(line.split(":", 1)[1].strip())
            elif line.startswith("#dimensions 0:"):
                width, height = (int(value) for value in line.split(":", 1)[1].strip().split("x"))
            elif line and not line.startswith("#"):
                fields = [value.strip() for value in line.split(",")]
                durations.append(int(fields[3]))
    except (ValueError, IndexError, ZeroDivisionError) as error:
        # framecrc lines of a damaged stream: a time base like 1/0, a missing field.
        raise InputError(f"cannot read video '{file}': unexpected stream listing from ffmpeg ({error})") from None
    if time_base is None or width is None or height is None or not durations:
        raise InputError(f"cannot read video '{file}': no video frames found")
    if width <= 0 or height <= 0:
        raise InputError(f"cannot read video '{file}': the video stream has no picture size ({width}x{height})")
    typical = max(set(durations), key=lambda value: (durations.count(value), value))
    if typical <= 0 or time_base <= 0:
        raise InputError(f"cannot read video '{file}': no frame rate (packets last {typical} × {time_base} s)")
    rate = 1 / (typical * time_base)
    return {
        "frames": len(durations),
        "fps": float(rate),
        "fps_rational": rate,
        "width": width,
        "height": height,
        "duration_s": float(sum(durations) * time_base),
    }


class VideoFrameReader:
    """Frames of a video file by number, decoded forwards (8-bit sRGB RGB, as ffmpeg gives them).

    Films and stitched rig recordings only move forwards, so frames are decoded in order from the last
    one asked for; asking for an earlier frame restarts decoding from the start of the file.
    ``close()`` (or the ``with`` block) stops ffmpeg.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._frames = None
        self._next = 0
        self._size: tuple[int, int] = (0, 0)

    def frame(self, number: int) -> np.ndarray:
        """Frame ``number`` (from 0) as an (H, W, 3) uint8 array (a copy)."""
        import imageio_ffmpeg

        if isinstance(number, bool) or not isinstance(number, numbers.Integral) or number < 0:
            raise ValueError(f"frame number must be an integer >= 0, got {number!r}")
        if self._frames is None or number < self._next:
            self.close()
            problem = file_problem(self.path)
            if problem is not None:
                raise InputError(f"cannot read video '{self.path}': {problem}")
            try:
                self._frames = imageio_ffmpeg.read_frames(str(self.path))
                meta = next(self._frames)
            except (OSError, RuntimeError, StopIteration) as exc:
                self._frames = None
                raise InputError(f"cannot read video '{self.path}': {' '.join(str(exc).split())[:300]}") from None
            self._size = tuple(meta["size"])  # (width, height)
            self._next = 0
        data = None
        while self._next <= number:
            try:
                data = next(self._frames)
            except StopIteration:
                self.close()
                raise InputError(f"'{self.path}': the video ends before frame {number}") from None
            self._next += 1
        width, height = self._size
        return np.frombuffer(data, dtype=np.uint8).reshape(height, width, 3).copy()

    def close(self) -> None:
        """Stop the decoder (a later :meth:`frame` starts it again)."""
        if self._frames is not None:
            self._frames.close()
            self._frames = None
        self._next = 0

    def __enter__(self) -> VideoFrameReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

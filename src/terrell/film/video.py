"""Writing films as H.264 MP4, optionally tagged as 360° equirectangular video.

:class:`Mp4Writer` pipes 8-bit sRGB frames to the ffmpeg binary bundled with ``imageio-ffmpeg`` and
encodes them with libx264 (``yuv420p``, limited range, BT.709 matrix, tagged BT.709 primaries and the
sRGB transfer curve, ``+faststart`` so that the index comes before the media data and a film can be
played while it downloads). The output is deterministic: the same frames and settings give a
byte-identical file (bit-exact muxing without version strings or dates, bit-exact swscale conversion,
a fixed x264 thread count so that the result does not depend on the number of CPU cores).

Writes are atomic (:func:`terrell.io.atomic.atomic_path`): ffmpeg writes a hidden temporary file beside
the target which is renamed onto it only when encoding (and metadata injection) succeeded. An
exception inside the ``with`` block, or a failed encode, deletes the temporary and leaves an existing
file of that name untouched.

360° films: with ``spherical=True`` the finished file gets the metadata that VR players and video sites
read to show an equirectangular film as a sphere. Both generations of Google's open scheme are
written, by a small pure-Python ISO-BMFF box rewriter (:func:`inject_spherical_metadata`):

- Spherical Video V1: a ``uuid`` box (UUID ``ffcc8263-f855-4a93-8814-587a02521fdd``) in the video
  ``trak``, before ``mdia``, holding RDF/XML ``GSpherical`` properties (Spherical, Stitched,
  StitchingSoftware, ProjectionType = equirectangular);
- Spherical Video V2: ``st3d`` (stereo mode 0, monoscopic) and ``sv3d`` (``svhd`` + ``proj`` with
  ``prhd`` and ``equi``, zero pose and zero crop) inside the video sample entry (``avc1``), after the
  codec configuration and before the optional ``pasp``/``colr``/``btrt`` boxes.

Inserting bytes into ``moov`` moves everything after it, so every ``stco``/``co64`` chunk offset that
points past ``moov`` is shifted by the inserted length (with ``+faststart`` that is all of them);
32-bit ``stco`` tables are promoted to ``co64`` if a shifted offset no longer fits.

References
----------
- Google spatial-media, *Spherical Video RFC* (V1) and *Spherical Video V2 RFC*:
  https://github.com/google/spatial-media/tree/master/docs
- ISO/IEC 14496-12, *ISO base media file format* (box header, ``largesize``, ``stsd``,
  VisualSampleEntry, ``stco``/``co64``, ``hdlr``).
- ISO/IEC 14496-15, *Carriage of NAL unit structured video* (``avc1``/``avcC``).
- ITU-R BT.709-6 (matrix, primaries); IEC 61966-2-1:1999 (sRGB transfer characteristic).
- FFmpeg documentation: ``mov``/``mp4`` muxer (``-movflags +faststart``), ``scale`` and ``setparams``
  filters, ``framecrc`` muxer; x264 ``--threads``.
"""

from __future__ import annotations

import math
import numbers
import os
import shutil
import struct
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from terrell.errors import InputError, OutputError
from terrell.io.atomic import atomic_path

__all__ = [
    "X264_PRESETS",
    "Mp4Writer",
    "VideoFrameReader",
    "inject_spherical_metadata",
    "read_spherical_metadata",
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

#: Name written into the V1 ``StitchingSoftware`` property and the V2 ``svhd`` metadata source.
METADATA_SOURCE = "terrell"

#: UUID of the Spherical Video V1 ``uuid`` box.
SPHERICAL_V1_UUID = uuid.UUID("ffcc8263-f855-4a93-8814-587a02521fdd")

_RDF_NS = "http://www.w3.org/1999/02/22-rdf-syntax-ns#"
_GSPHERICAL_NS = "http://ns.google.com/videos/1.0/spherical/"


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
        self._crf = int(crf)
        self._preset = preset
        self._spherical = bool(spherical)
        self._frames = 0
        self._closed = False
        self._process: subprocess.Popen[bytes] | None = None

        # ffmpeg's messages go to an anonymous file (a pipe could fill up and block it).
        self._stderr = tempfile.TemporaryFile()
        # The temporary file beside the target; atomic_path raises OutputError for a bad directory.
        self._atomic = atomic_path(self._path)
        try:
            self._temporary = self._atomic.__enter__()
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
            self._process.stdin.write(memoryview(np.ascontiguousarray(frame)).cast("B"))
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

    def __exit__(self, exc_type, exc, traceback) -> bool:
        if exc_type is None:
            self.close()
        else:
            self.abort()
        return False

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
        raise ValueError(
            f"size must be even in both dimensions for H.264 4:2:0 video, got {int(width)}x{int(height)}"
        )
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
        raise ValueError(
            f"fps must be a positive frame rate (e.g. 24 or '30000/1001'), got {fps!r}"
        ) from None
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
    if not file.is_file():
        raise InputError(f"cannot read video '{file}': no such file")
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
    for line in result.stdout.decode("utf-8", "replace").splitlines():
        if line.startswith("#tb 0:"):
            time_base = Fraction(line.split(":", 1)[1].strip())
        elif line.startswith("#dimensions 0:"):
            width, height = (int(value) for value in line.split(":", 1)[1].strip().split("x"))
        elif line and not line.startswith("#"):
            fields = [value.strip() for value in line.split(",")]
            durations.append(int(fields[3]))
    if time_base is None or width is None or height is None or not durations:
        raise InputError(f"cannot read video '{file}': no video frames found")
    typical = max(set(durations), key=lambda value: (durations.count(value), value))
    rate = 1 / (typical * time_base) if typical > 0 else Fraction(0)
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
            if not self.path.is_file():
                raise InputError(f"cannot read video '{self.path}': no such file")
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

    def __enter__(self) -> "VideoFrameReader":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# --- ISO base media file format boxes ---------------------------------------------------------------

#: Boxes made only of child boxes, walked on the way to the sample entries and chunk offset tables.
_CONTAINERS = frozenset({b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"dinf"})

#: Visual sample entries: 78 bytes of fields (ISO/IEC 14496-12 §12.1.3) before their child boxes.
_VISUAL_SAMPLE_ENTRIES = frozenset(
    {b"avc1", b"avc3", b"hvc1", b"hev1", b"av01", b"vp08", b"vp09", b"mp4v", b"encv"}
)
_VISUAL_SAMPLE_ENTRY_FIELDS = 78

#: Optional boxes at the end of a VisualSampleEntry; st3d and sv3d go before the first of them.
_TRAILING_SAMPLE_ENTRY_BOXES = frozenset(
    {b"clap", b"pasp", b"colr", b"clli", b"mdcv", b"btrt", b"fiel", b"gama", b"cmfy", b"sinf"}
)


@dataclass
class _Box:
    """One ISO-BMFF box: a leaf with ``payload``, or a container with ``prefix`` fields and children."""

    type: bytes
    payload: bytes = b""
    prefix: bytes = b""
    children: list[_Box] | None = None

    def find(self, box_type: bytes) -> _Box | None:
        """First direct child of this type, or None."""
        for child in self.children or ():
            if child.type == box_type:
                return child
        return None

    def walk(self):
        """This box and all its descendants, depth first."""
        yield self
        for child in self.children or ():
            yield from child.walk()

    def serialise(self) -> bytes:
        """The box as bytes, sizes recomputed (64-bit ``largesize`` only where needed)."""
        if self.children is None:
            body = self.payload
        else:
            body = self.prefix + b"".join(child.serialise() for child in self.children)
        size = 8 + len(body)
        if size <= 0xFFFFFFFF:
            return struct.pack(">I4s", size, self.type) + body
        return struct.pack(">I4sQ", 1, self.type, size + 8) + body


class _BoxError(ValueError):
    """A malformed box structure (reported as InputError by the public functions)."""


def _box_header(data: bytes | memoryview, offset: int, end: int) -> tuple[bytes, int, int]:
    """Parse the box header at ``offset``: (type, header length, total size)."""
    if end - offset < 8:
        raise _BoxError(f"truncated box header at byte {offset}")
    size, box_type = struct.unpack_from(">I4s", data, offset)
    header = 8
    if size == 1:
        if end - offset < 16:
            raise _BoxError(f"truncated 64-bit box header at byte {offset}")
        (size,) = struct.unpack_from(">Q", data, offset + 8)
        header = 16
    elif size == 0:
        size = end - offset
    if size < header or offset + size > end:
        raise _BoxError(f"box '{box_type.decode('latin-1')}' at byte {offset} has a bad size {size}")
    return box_type, header, size


def _parse_boxes(data: bytes, start: int, end: int, parent: bytes = b"") -> list[_Box]:
    """Parse the sequence of boxes in ``data[start:end]``, descending into known containers."""
    boxes = []
    offset = start
    while offset < end:
        box_type, header, size = _box_header(data, offset, end)
        body_start, body_end = offset + header, offset + size
        if box_type in _CONTAINERS:
            box = _Box(box_type, children=_parse_boxes(data, body_start, body_end, box_type))
        elif box_type == b"stsd":
            # FullBox (version, flags) + entry_count, then the sample entries.
            if body_end - body_start < 8:
                raise _BoxError("truncated 'stsd' box")
            box = _Box(
                box_type,
                prefix=data[body_start : body_start + 8],
                children=_parse_boxes(data, body_start + 8, body_end, box_type),
            )
        elif parent == b"stsd" and box_type in _VISUAL_SAMPLE_ENTRIES:
            fields_end = body_start + _VISUAL_SAMPLE_ENTRY_FIELDS
            if fields_end > body_end:
                raise _BoxError(f"truncated '{box_type.decode('latin-1')}' sample entry")
            box = _Box(
                box_type,
                prefix=data[body_start:fields_end],
                children=_parse_boxes(data, fields_end, body_end, box_type),
            )
        else:
            box = _Box(box_type, payload=data[body_start:body_end])
        boxes.append(box)
        offset = body_end
    return boxes


def _top_level_boxes(file) -> list[tuple[bytes, int, int]]:
    """(type, offset, size) of the top-level boxes of an open binary file, without reading mdat."""
    file.seek(0, os.SEEK_END)
    length = file.tell()
    boxes = []
    offset = 0
    while offset < length:
        file.seek(offset)
        header = file.read(16)
        box_type, _, size = _box_header(header + b"\0" * (16 - len(header)), 0, length - offset)
        boxes.append((box_type, offset, size))
        offset += size
    return boxes


def _read_moov(file, source: Path) -> tuple[_Box, int, int]:
    """Parse the ``moov`` box of an open MP4 file: (tree, offset, size)."""
    try:
        boxes = _top_level_boxes(file)
    except _BoxError as error:
        raise InputError(f"cannot read '{source}': not an MP4 file ({error})") from None
    moovs = [(offset, size) for box_type, offset, size in boxes if box_type == b"moov"]
    if len(moovs) != 1:
        raise InputError(
            f"cannot read '{source}': not an MP4 file (expected one 'moov' box, found {len(moovs)})"
        )
    offset, size = moovs[0]
    file.seek(offset)
    data = file.read(size)
    try:
        (moov,) = _parse_boxes(data, 0, len(data))
    except (_BoxError, struct.error, ValueError) as error:
        raise InputError(f"cannot read '{source}': malformed MP4 'moov' box ({error})") from None
    return moov, offset, size


def _video_track(moov: _Box, source: Path) -> tuple[_Box, _Box]:
    """The first video ``trak`` (handler 'vide') and its visual sample entry."""
    for trak in moov.children or ():
        if trak.type != b"trak":
            continue
        mdia = trak.find(b"mdia")
        hdlr = mdia.find(b"hdlr") if mdia is not None else None
        # hdlr: FullBox header (4), pre_defined (4), handler_type (4).
        if hdlr is None or hdlr.payload[8:12] != b"vide":
            continue
        stbl = _descend(mdia, b"minf", b"stbl")
        stsd = stbl.find(b"stsd") if stbl is not None else None
        for entry in (stsd.children or ()) if stsd is not None else ():
            if entry.type in _VISUAL_SAMPLE_ENTRIES:
                return trak, entry
        raise InputError(f"cannot read '{source}': the video track has no supported sample entry")
    raise InputError(f"cannot read '{source}': no video track")


def _descend(box: _Box | None, *path: bytes) -> _Box | None:
    for box_type in path:
        if box is None:
            return None
        box = box.find(box_type)
    return box


def _full_box(box_type: bytes, body: bytes, version: int = 0, flags: int = 0) -> _Box:
    return _Box(box_type, payload=struct.pack(">I", (version << 24) | flags) + body)


def _spherical_v1_box() -> _Box:
    """The Spherical Video V1 ``uuid`` box: RDF/XML global metadata for equirectangular mono video."""
    xml = (
        '<?xml version="1.0"?>'
        f'<rdf:SphericalVideo xmlns:rdf="{_RDF_NS}" xmlns:GSpherical="{_GSPHERICAL_NS}">'
        "<GSpherical:Spherical>true</GSpherical:Spherical>"
        "<GSpherical:Stitched>true</GSpherical:Stitched>"
        f"<GSpherical:StitchingSoftware>{METADATA_SOURCE}</GSpherical:StitchingSoftware>"
        "<GSpherical:ProjectionType>equirectangular</GSpherical:ProjectionType>"
        "</rdf:SphericalVideo>"
    )
    return _Box(b"uuid", payload=SPHERICAL_V1_UUID.bytes + xml.encode("utf-8"))


def _spherical_v2_boxes() -> list[_Box]:
    """The V2 ``st3d`` (monoscopic) and ``sv3d`` (equirectangular, zero pose, uncropped) boxes."""
    st3d = _full_box(b"st3d", struct.pack(">B", 0))
    svhd = _full_box(b"svhd", METADATA_SOURCE.encode("utf-8") + b"\0")
    prhd = _full_box(b"prhd", struct.pack(">iii", 0, 0, 0))  # yaw, pitch, roll (16.16 degrees)
    equi = _full_box(b"equi", struct.pack(">IIII", 0, 0, 0, 0))  # crop top/bottom/left/right (0.32)
    proj = _Box(b"proj", children=[prhd, equi])
    sv3d = _Box(b"sv3d", children=[svhd, proj])
    return [st3d, sv3d]


def _is_v1_box(box: _Box) -> bool:
    return box.type == b"uuid" and box.payload[:16] == SPHERICAL_V1_UUID.bytes


def _chunk_offset_tables(moov: _Box) -> list[tuple[_Box, list[int]]]:
    """Every ``stco``/``co64`` box of ``moov`` with its decoded chunk offsets."""
    tables = []
    for box in moov.walk():
        if box.type not in (b"stco", b"co64"):
            continue
        if len(box.payload) < 8:
            raise _BoxError(f"truncated '{box.type.decode()}' box")
        (count,) = struct.unpack_from(">I", box.payload, 4)
        width = 4 if box.type == b"stco" else 8
        if len(box.payload) < 8 + count * width:
            raise _BoxError(f"truncated '{box.type.decode()}' box")
        offsets = list(struct.unpack_from(f">{count}{'I' if width == 4 else 'Q'}", box.payload, 8))
        tables.append((box, offsets))
    return tables


def _serialise_moov(moov: _Box, old_offset: int, old_size: int) -> bytes:
    """Serialise an edited ``moov``, shifting chunk offsets that point past the original ``moov``.

    The shift is the change in the size of ``moov``; a ``stco`` whose shifted offsets no longer fit in
    32 bits becomes a ``co64``, which grows ``moov`` again, so the size is iterated to a fixed point.
    """
    old_end = old_offset + old_size
    tables = _chunk_offset_tables(moov)
    delta = len(moov.serialise()) - old_size
    for _ in range(len(tables) + 2):
        for box, offsets in tables:
            shifted = [value + delta if value >= old_end else value for value in offsets]
            if min(shifted, default=0) < 0:
                raise _BoxError("chunk offset out of range")
            if box.type == b"stco" and max(shifted, default=0) > 0xFFFFFFFF:
                box.type = b"co64"
            code = "I" if box.type == b"stco" else "Q"
            box.payload = box.payload[:8] + struct.pack(f">{len(shifted)}{code}", *shifted)
        data = moov.serialise()
        new_delta = len(data) - old_size
        if new_delta == delta:
            return data
        delta = new_delta
    raise _BoxError("chunk offsets did not converge")  # pragma: no cover - at most one promotion each


def inject_spherical_metadata(path: str | os.PathLike[str]) -> None:
    """Tag an MP4 file in place as monoscopic 360° equirectangular video (Spherical Video V1 + V2).

    Any earlier V1 ``uuid`` box and V2 ``st3d``/``sv3d`` boxes of the video track are replaced, so
    injecting twice gives the same file as injecting once. The file is rewritten through a temporary
    file and renamed into place: on failure it is left untouched.

    Parameters
    ----------
    path : str or os.PathLike
        An MP4 (ISO-BMFF) file with a video track whose sample entry is a known visual one (``avc1``,
        ``hvc1``, ``av01``, ...).

    Raises
    ------
    InputError
        If the file is missing, is not an MP4 file, or has no video track (one-line message).
    OutputError
        If the rewritten file cannot be written.
    """
    source = Path(path)
    if not source.is_file():
        raise InputError(f"cannot read '{source}': no such file")
    with open(source, "rb") as file:
        moov, moov_offset, moov_size = _read_moov(file, source)
    trak, entry = _video_track(moov, source)
    assert trak.children is not None and entry.children is not None
    # V1: a uuid box in the trak, before mdia.
    trak.children = [child for child in trak.children if not _is_v1_box(child)]
    position = next(
        (index for index, child in enumerate(trak.children) if child.type == b"mdia"),
        len(trak.children),
    )
    trak.children.insert(position, _spherical_v1_box())
    # V2: st3d then sv3d in the sample entry, after the codec configuration, before pasp/colr/btrt.
    entry.children = [child for child in entry.children if child.type not in (b"st3d", b"sv3d")]
    position = next(
        (
            index
            for index, child in enumerate(entry.children)
            if child.type in _TRAILING_SAMPLE_ENTRY_BOXES
        ),
        len(entry.children),
    )
    entry.children[position:position] = _spherical_v2_boxes()
    try:
        new_moov = _serialise_moov(moov, moov_offset, moov_size)
    except (_BoxError, struct.error) as error:
        raise InputError(f"cannot read '{source}': malformed MP4 'moov' box ({error})") from None

    # Both files are closed before atomic_path renames the temporary onto the source.
    with atomic_path(source) as temporary:
        try:
            with open(source, "rb") as file, open(temporary, "wb") as out:
                _copy_bytes(file, out, moov_offset)
                out.write(new_moov)
                file.seek(moov_offset + moov_size)
                shutil.copyfileobj(file, out, 1 << 20)
        except OSError as error:
            raise OutputError(f"cannot write '{source}': {error.strerror or error}") from error


def _copy_bytes(source, destination, count: int) -> None:
    """Copy exactly ``count`` bytes between open binary files."""
    while count > 0:
        chunk = source.read(min(count, 1 << 20))
        if not chunk:
            raise OutputError("unexpected end of file while copying")
        destination.write(chunk)
        count -= len(chunk)


def read_spherical_metadata(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The spherical video metadata of an MP4 file's video track, or None if it has none.

    Parameters
    ----------
    path : str or os.PathLike
        An MP4 (ISO-BMFF) file.

    Returns
    -------
    dict or None
        None when the video track carries neither V1 nor V2 metadata; otherwise a dict with keys

        - ``"v1"``: None, or the V1 ``GSpherical`` properties by name (``Spherical`` and ``Stitched``
          as bool, the others as str; integer-valued properties as int), plus ``"in_trak_before_mdia"``;
        - ``"v2"``: None, or ``stereo_mode`` (int, None without ``st3d``), ``metadata_source`` (str),
          ``projection`` (``"equirectangular"``, ``"cubemap"``, ``"mesh"`` or the box type),
          ``pose_degrees`` (yaw, pitch, roll floats) and, for ``equi``, ``bounds`` (top, bottom,
          left, right as fractions in [0, 1)).

    Raises
    ------
    InputError
        If the file is missing, is not an MP4 file, or has no video track (one-line message).
    """
    source = Path(path)
    if not source.is_file():
        raise InputError(f"cannot read '{source}': no such file")
    with open(source, "rb") as file:
        moov, _, _ = _read_moov(file, source)
    trak, entry = _video_track(moov, source)
    try:
        v1 = _parse_v1(trak)
        v2 = _parse_v2(entry)
    except (struct.error, ValueError, ElementTree.ParseError) as error:
        raise InputError(f"cannot read '{source}': malformed spherical metadata ({error})") from None
    if v1 is None and v2 is None:
        return None
    return {"v1": v1, "v2": v2}


def _parse_v1(trak: _Box) -> dict[str, Any] | None:
    children = trak.children or []
    for index, box in enumerate(children):
        if not _is_v1_box(box):
            continue
        text = box.payload[16:].decode("utf-8")
        if "<!DOCTYPE" in text or "<!ENTITY" in text:
            raise ValueError("XML with a document type declaration")
        root = ElementTree.fromstring(text)
        if root.tag != f"{{{_RDF_NS}}}SphericalVideo":
            raise ValueError(f"unexpected XML root element {root.tag}")
        properties: dict[str, Any] = {}
        for element in root:
            if not element.tag.startswith(f"{{{_GSPHERICAL_NS}}}"):
                continue
            name = element.tag[len(_GSPHERICAL_NS) + 2 :]
            value = (element.text or "").strip()
            if name in ("Spherical", "Stitched"):
                properties[name] = value.lower() == "true"
            elif value.lstrip("-").isdigit():
                properties[name] = int(value)
            else:
                properties[name] = value
        mdia_index = next((i for i, child in enumerate(children) if child.type == b"mdia"), None)
        properties["in_trak_before_mdia"] = mdia_index is not None and index < mdia_index
        return properties
    return None


def _parse_v2(entry: _Box) -> dict[str, Any] | None:
    st3d = entry.find(b"st3d")
    sv3d_box = entry.find(b"sv3d")
    if st3d is None and sv3d_box is None:
        return None
    result: dict[str, Any] = {
        "stereo_mode": st3d.payload[4] if st3d is not None else None,
        "metadata_source": None,
        "projection": None,
        "pose_degrees": None,
    }
    if sv3d_box is None:
        return result
    sv3d = _Box(b"sv3d", children=_parse_boxes(sv3d_box.payload, 0, len(sv3d_box.payload)))
    svhd = sv3d.find(b"svhd")
    if svhd is not None:
        result["metadata_source"] = svhd.payload[4:].split(b"\0", 1)[0].decode("utf-8")
    proj_box = sv3d.find(b"proj")
    if proj_box is not None:
        proj = _parse_boxes(proj_box.payload, 0, len(proj_box.payload))
        names = {b"equi": "equirectangular", b"cbmp": "cubemap", b"mshp": "mesh"}
        for box in proj:
            if box.type == b"prhd":
                yaw, pitch, roll = struct.unpack_from(">iii", box.payload, 4)
                result["pose_degrees"] = (yaw / 65536, pitch / 65536, roll / 65536)
            elif box.type in names:
                result["projection"] = names[box.type]
                if box.type == b"equi":
                    bounds = struct.unpack_from(">IIII", box.payload, 4)
                    result["bounds"] = tuple(value / 2**32 for value in bounds)
            elif result["projection"] is None:
                result["projection"] = box.type.decode("latin-1")  # an unknown projection
    return result

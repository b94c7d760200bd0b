"""Tests of terrell.io.video and terrell.io.spherical_metadata: H.264 MP4 writing, determinism,
atomicity and 360° metadata.

Every check decodes with the real bundled ffmpeg (imageio-ffmpeg). Decoding back to RGB uses
``-sws_flags accurate_rnd+full_chroma_int``: ffmpeg's default YUV→RGB path truncates and shifts
colours by about one level (240 grey comes back as 239 even from a lossless file), which would measure
the decoder instead of the writer. The files' boxes are read by a small ISO-BMFF walker written here
from ISO/IEC 14496-12 (box headers, ``stsd``, the 78 bytes of a VisualSampleEntry, ``stco``/``co64``).
"""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import time
from fractions import Fraction
from pathlib import Path

import imageio_ffmpeg
import numpy as np
import pytest
from tolerances import ROUNDOFF

from terrell.errors import InputError, OutputError
from terrell.io import video
from terrell.io.spherical_metadata import inject_spherical_metadata, read_spherical_metadata
from terrell.io.video import Mp4Writer, read_video_info

FFMPEG = imageio_ffmpeg.get_ffmpeg_exe()
WIDTH, HEIGHT = 64, 32
N_FRAMES = 12
ACCURATE_DECODE = ["-sws_flags", "accurate_rnd+full_chroma_int"]

#: The container's duration in seconds against N/fps: the MP4 timescale's whole ticks turned to seconds
#: in float64.
CONTAINER_DURATION_ATOL_S = 1e-9
#: imageio-ffmpeg reads the fps and the duration from ffmpeg's printed text, to two decimals.
FFMPEG_PRINTED_ATOL = 0.01
#: Mean error per frame at crf 18, in 8-bit levels: twice the measured 0.84–1.01 (crf 0 gives 0.37, the
#: 4:2:0 and 8-bit limited-range quantisation alone).
CRF18_MEAN_LEVELS = 2.0
#: Mean error per frame of solid colours, in 8-bit levels (measured: 0 for greys, at most 0.67).
SOLID_MEAN_LEVELS = 1.0
#: A code rounded to the nearest: half a code, and float64 slack for the formula's own rounding.
ROUNDED_CODE = 0.5 + 1e-9


def smooth_frames() -> list[np.ndarray]:
    """Twelve smooth RGB gradients that drift from frame to frame (no channel clipped)."""
    rows, columns = np.mgrid[0:HEIGHT, 0:WIDTH]
    frames = []
    for index in range(N_FRAMES):
        red = 64 + 2 * columns + index
        green = 80 + 3 * rows
        blue = 200 - columns - 2 * index
        frames.append(np.stack([red, green, blue], axis=-1).clip(0, 255).astype(np.uint8))
    return frames


#: Solid colours: primaries, greys, and a few saturated and muted mixtures.
SOLID_COLOURS = [
    (255, 0, 0), (0, 255, 0), (0, 0, 255), (255, 255, 255), (0, 0, 0), (128, 128, 128),
    (200, 100, 50), (30, 180, 220), (255, 255, 0), (16, 16, 16), (240, 240, 240), (90, 10, 160),
]  # fmt: skip


def solid_frames() -> list[np.ndarray]:
    return [np.full((HEIGHT, WIDTH, 3), colour, np.uint8) for colour in SOLID_COLOURS]


def write_film(path, frames, **options) -> Path:
    options.setdefault("fps", 24)
    with Mp4Writer(path, size=(WIDTH, HEIGHT), **options) as film:
        for frame in frames:
            film.write(frame)
    return Path(path)


def decode(path) -> tuple[dict, list[np.ndarray]]:
    """Metadata and RGB frames of a film, decoded by ffmpeg through imageio-ffmpeg."""
    reader = imageio_ffmpeg.read_frames(str(path), output_params=ACCURATE_DECODE)
    meta = next(reader)
    width, height = meta["size"]
    frames = [np.frombuffer(data, np.uint8).reshape(height, width, 3).copy() for data in reader]
    return meta, frames


def ffmpeg_probe_text(path) -> str:
    """What ``ffmpeg -i`` prints about a file (it exits 1: no output file given)."""
    result = subprocess.run([FFMPEG, "-hide_banner", "-i", str(path)], capture_output=True, text=True)
    return result.stderr


def files_in(directory) -> list[str]:
    return sorted(os.listdir(directory))


def mean_abs_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a.astype(np.int16) - b.astype(np.int16)).mean())


# --- round trip -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("fps", "exact", "duration"),
    [(24, Fraction(24), 0.5), ("30000/1001", Fraction(30000, 1001), 12 * 1001 / 30000)],
)
def test_round_trip_frames_size_rate_and_duration(tmp_path, fps, exact, duration):
    frames = smooth_frames()
    path = write_film(tmp_path / "film.mp4", frames, fps=fps)
    assert files_in(tmp_path) == ["film.mp4"]

    info = read_video_info(path)
    assert info["frames"] == N_FRAMES
    assert (info["width"], info["height"]) == (WIDTH, HEIGHT)
    assert info["fps_rational"] == exact
    assert info["fps"] == pytest.approx(float(exact), rel=ROUNDOFF)
    assert info["duration_s"] == pytest.approx(duration, abs=CONTAINER_DURATION_ATOL_S)

    meta, decoded = decode(path)
    assert meta["size"] == (WIDTH, HEIGHT)
    assert meta["fps"] == pytest.approx(float(exact), abs=FFMPEG_PRINTED_ATOL)
    assert meta["duration"] == pytest.approx(duration, abs=FFMPEG_PRINTED_ATOL)
    assert len(decoded) == N_FRAMES
    # Measured at crf 18: 0.84-1.01 levels (mean) per frame; lossless (crf 0) gives 0.37, the 4:2:0 and
    # 8-bit limited-range quantisation alone.
    errors = [mean_abs_error(got, want) for got, want in zip(decoded, frames, strict=True)]
    assert max(errors) <= CRF18_MEAN_LEVELS, errors


def test_solid_colours_survive_within_a_level(tmp_path):
    frames = solid_frames()
    path = write_film(tmp_path / "solid.mp4", frames)
    _, decoded = decode(path)
    assert len(decoded) == N_FRAMES
    # Measured: 0 for greys, at most 0.67 (one channel of a saturated colour off by 1-2 levels, the
    # rounding of 8-bit BT.709 Y'CbCr).
    errors = [mean_abs_error(got, want) for got, want in zip(decoded, frames, strict=True)]
    assert max(errors) <= SOLID_MEAN_LEVELS, errors


def test_float_ntsc_rate_becomes_exact_fraction(tmp_path):
    writer = Mp4Writer(tmp_path / "ntsc.mp4", fps=30000 / 1001, size=(WIDTH, HEIGHT))
    try:
        assert writer.fps == Fraction(30000, 1001)
    finally:
        writer.abort()
    assert files_in(tmp_path) == []
    for fps, exact in ((23.976023976023978, Fraction(24000, 1001)), (Fraction(60000, 1001), Fraction(60000, 1001))):
        writer = Mp4Writer(tmp_path / "rate.mp4", fps=fps, size=(WIDTH, HEIGHT))
        try:
            assert writer.fps == exact
        finally:
            writer.abort()


def test_bt709_limited_range_conversion_and_colour_tags(tmp_path):
    # Y'CbCr values of solid colours, read without any conversion, against BT.709 limited range:
    # Y' = 16 + 219 (0.2126 R' + 0.7152 G' + 0.0722 B'), Cb = 128 + 224 (B' - Y')/1.8556, Cr likewise.
    colours = [(240, 240, 240), (200, 100, 50), (255, 255, 0), (30, 180, 220)]
    frames = [np.full((HEIGHT, WIDTH, 3), colour, np.uint8) for colour in colours]
    path = write_film(tmp_path / "tags.mp4", frames, crf=0)
    raw = subprocess.run(
        [FFMPEG, "-v", "error", "-i", str(path), "-f", "rawvideo", "-pix_fmt", "yuv420p", "-"],
        capture_output=True,
        check=True,
    ).stdout
    plane = WIDTH * HEIGHT
    frame_bytes = plane * 3 // 2
    for index, colour in enumerate(colours):
        frame = np.frombuffer(raw, np.uint8, frame_bytes, index * frame_bytes)
        y_code, cb_code, cr_code = int(frame[0]), int(frame[plane]), int(frame[plane + plane // 4])
        red, green, blue = (value / 255 for value in colour)
        luma = 0.2126 * red + 0.7152 * green + 0.0722 * blue
        expected = (
            16 + 219 * luma,
            128 + 224 * (blue - luma) / 1.8556,
            128 + 224 * (red - luma) / 1.5748,
        )
        for got, want in zip((y_code, cb_code, cr_code), expected, strict=True):
            assert abs(got - want) <= ROUNDED_CODE, (colour, (y_code, cb_code, cr_code), expected)
    text = ffmpeg_probe_text(path)
    assert "yuv420p(tv, bt709/bt709/iec61966-2-1" in text
    assert "Video: h264" in text


# --- determinism ----------------------------------------------------------------------------------


def test_same_frames_give_byte_identical_files(tmp_path):
    first = write_film(tmp_path / "a.mp4", smooth_frames(), fps="30000/1001")
    second = write_film(tmp_path / "b.mp4", smooth_frames(), fps="30000/1001")
    assert first.read_bytes() == second.read_bytes()
    # No version strings or dates that would make the bytes depend on the machine or the day.
    data = first.read_bytes()
    assert b"Lavf" not in data
    assert b"threads=%d " % video.X264_THREADS in data  # x264's option string: the fixed count


def test_faststart_puts_moov_before_mdat(tmp_path):
    path = write_film(tmp_path / "fast.mp4", solid_frames())
    order = [box.type for box in boxes(path.read_bytes())]
    assert order.index(b"moov") < order.index(b"mdat")


# --- spherical metadata ---------------------------------------------------------------------------


class Box:
    """One box of a file: its type, its whole bytes and, for containers, its children."""

    def __init__(self, box_type: bytes, data: bytes, children: list[Box], header: int = 8):
        self.type, self.data, self.children, self.header = box_type, data, children, header

    def serialise(self) -> bytes:
        """The box again, containers rebuilt from their (possibly replaced) children, 32-bit sizes."""
        if not self.children:
            return self.data
        prefix = self.data[self.header : self.header + PREFIX.get(self.type, 0)]
        body = prefix + b"".join(child.serialise() for child in self.children)
        return struct.pack(">I4s", 8 + len(body), self.type) + body

    def find(self, *path: bytes) -> Box | None:
        box = self
        for box_type in path:
            box = next((child for child in box.children if child.type == box_type), None)
            if box is None:
                return None
        return box


#: Boxes made of child boxes, and the fields some of them have before their children.
CONTAINERS = {b"moov", b"trak", b"mdia", b"minf", b"stbl", b"edts", b"dinf"}
PREFIX = {b"stsd": 8, b"avc1": 78}


def boxes(data: bytes, start: int = 0, end: int | None = None) -> list[Box]:
    """The boxes in data[start:end], containers walked (32- and 64-bit sizes)."""
    end = len(data) if end is None else end
    out = []
    while start < end:
        size, box_type = struct.unpack(">I4s", data[start : start + 8])
        header = 8
        if size == 1:
            (size,) = struct.unpack(">Q", data[start + 8 : start + 16])
            header = 16
        elif size == 0:
            size = end - start
        body = start + header
        children = []
        if box_type in CONTAINERS or box_type in PREFIX:
            children = boxes(data, body + PREFIX.get(box_type, 0), start + size)
        out.append(Box(box_type, data[start : start + size], children, header))
        start += size
    return out


def moov(path) -> Box:
    return next(box for box in boxes(Path(path).read_bytes()) if box.type == b"moov")


def chunk_offsets(path) -> list[int]:
    """Every stco/co64 entry of every track."""
    out = []
    for trak in moov(path).children:
        table = trak.find(b"mdia", b"minf", b"stbl") if trak.type == b"trak" else None
        for box in table.children if table else []:
            if box.type in (b"stco", b"co64"):
                (count,) = struct.unpack(">I", box.data[12:16])
                width = 4 if box.type == b"stco" else 8
                fmt = ">I" if width == 4 else ">Q"
                out += [struct.unpack(fmt, box.data[16 + width * k : 16 + width * (k + 1)])[0] for k in range(count)]
    return out


def moov_size(path) -> int:
    return len(moov(path).data)


def sample_entry_boxes(path) -> dict[bytes, bytes]:
    """The child boxes of the video track's sample entry, by type, in file order."""
    for trak in moov(path).children:
        handler = trak.find(b"mdia", b"hdlr") if trak.type == b"trak" else None
        if handler is not None and handler.data[16:20] == b"vide":
            entry = trak.find(b"mdia", b"minf", b"stbl", b"stsd", b"avc1")
            return {child.type: child.data for child in entry.children}
    raise AssertionError("no video track")


@pytest.fixture(scope="module")
def films(tmp_path_factory):
    """The same frames written plainly and as a spherical film."""
    directory = tmp_path_factory.mktemp("spherical")
    frames = smooth_frames()
    plain = write_film(directory / "plain.mp4", frames, fps="30000/1001")
    spherical = write_film(directory / "sphere.mp4", frames, fps="30000/1001", spherical=True)
    assert files_in(directory) == ["plain.mp4", "sphere.mp4"]
    return plain, spherical


def test_spherical_metadata_reads_back(films):
    plain, spherical = films
    assert read_spherical_metadata(plain) is None
    metadata = read_spherical_metadata(spherical)
    assert metadata["v1"] == {
        "Spherical": True,
        "Stitched": True,
        "StitchingSoftware": "terrell",
        "ProjectionType": "equirectangular",
        "in_trak_before_mdia": True,
    }
    assert metadata["v2"] == {
        "stereo_mode": 0,
        "metadata_source": "terrell",
        "projection": "equirectangular",
        "pose_degrees": (0.0, 0.0, 0.0),
        "bounds": (0.0, 0.0, 0.0, 0.0),
    }
    entry = sample_entry_boxes(spherical)
    order = list(entry)
    assert order[0] == b"avcC" and order[1:3] == [b"st3d", b"sv3d"]


def test_spherical_film_decodes_cleanly_and_identically(films):
    plain, spherical = films
    # ffmpeg reads the whole file without a single complaint.
    result = subprocess.run(
        [FFMPEG, "-v", "error", "-i", str(spherical), "-f", "null", "-"], capture_output=True, text=True
    )
    assert result.returncode == 0
    assert result.stderr == ""
    # Same frames, bit for bit, as the film without metadata; same timing.
    _, want = decode(plain)
    _, got = decode(spherical)
    assert len(got) == N_FRAMES
    assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
    assert read_video_info(spherical) == read_video_info(plain)


def test_chunk_offsets_shift_by_the_inserted_length(films):
    plain, spherical = films
    grown = moov_size(spherical) - moov_size(plain)
    assert grown > 0
    assert chunk_offsets(spherical) == [value + grown for value in chunk_offsets(plain)]
    # Everything after moov (free + mdat) is unchanged, byte for byte.
    assert spherical.read_bytes()[-1000:] == plain.read_bytes()[-1000:]
    assert spherical.stat().st_size == plain.stat().st_size + grown


def test_ffmpeg_recognises_v2_metadata(films, tmp_path):
    _, spherical = films
    text = ffmpeg_probe_text(spherical)
    # ffmpeg 7+: "Spherical Mapping: equirectangular"; older: "spherical: equirectangular (0/0/0)".
    assert re.search(r"spherical(?: mapping)?: equirectangular", text, re.IGNORECASE), text
    assert re.search(r"stereo ?3d: 2d", text, re.IGNORECASE), text
    # ffmpeg's own muxer, remuxing from that side data, writes the same V2 boxes (but for the tool name).
    remuxed = tmp_path / "remux.mp4"
    subprocess.run(
        [FFMPEG, "-v", "error", "-i", str(spherical), "-c", "copy", "-strict", "unofficial",
         "-fflags", "+bitexact", str(remuxed)],
        check=True,
    )  # fmt: skip
    ours, theirs = sample_entry_boxes(spherical), sample_entry_boxes(remuxed)
    assert ours[b"st3d"] == theirs[b"st3d"]
    assert ours[b"sv3d"].endswith(theirs[b"sv3d"][-60:])  # the whole proj box (prhd + equi)
    assert read_spherical_metadata(remuxed)["v2"]["projection"] == "equirectangular"


def test_inject_is_idempotent_and_works_with_moov_at_the_end(films, tmp_path):
    plain, spherical = films
    again = tmp_path / "again.mp4"
    again.write_bytes(spherical.read_bytes())
    inject_spherical_metadata(again)
    assert again.read_bytes() == spherical.read_bytes()
    assert files_in(tmp_path) == ["again.mp4"]

    # Without faststart the index comes last: inserting into it moves no media data.
    tail = tmp_path / "tail.mp4"
    subprocess.run([FFMPEG, "-v", "error", "-i", str(plain), "-c", "copy", str(tail)], check=True)
    order = [box.type for box in boxes(tail.read_bytes())]
    assert order.index(b"mdat") < order.index(b"moov")
    before = chunk_offsets(tail)
    inject_spherical_metadata(tail)
    assert chunk_offsets(tail) == before
    assert read_spherical_metadata(tail)["v1"]["ProjectionType"] == "equirectangular"
    _, got = decode(tail)
    assert len(got) == N_FRAMES


def test_64_bit_box_sizes_are_walked_and_overflowing_offsets_promote_stco(films, tmp_path):
    """A film whose top-level boxes use 64-bit sizes, and whose 32-bit chunk offsets would overflow
    once shifted: injecting walks the former and turns the table into co64 with every offset moved."""
    plain, _ = films
    data = plain.read_bytes()
    top = boxes(data)
    # Rebuild the file with its moov's stco offsets replaced by two that sit near 2³² (pointing past
    # moov: the injection must shift them) and a 64-bit-size free box at the front.
    moov_box = next(box for box in top if box.type == b"moov")
    video_trak = next(
        trak
        for trak in moov_box.children
        if trak.type == b"trak" and trak.find(b"mdia", b"hdlr").data[16:20] == b"vide"
    )
    table = video_trak.find(b"mdia", b"minf", b"stbl")
    offsets = [0xFFFFFF00, 0xFFFFFFF0]
    stco = next(box for box in table.children if box.type == b"stco")
    stco.data = struct.pack(">I4sII", 16 + 8, b"stco", 0, 2) + struct.pack(">2I", *offsets)
    moov_bytes = moov_box.serialise()
    large_free = struct.pack(">I4sQ", 1, b"free", 16 + 5) + b"hello"
    rebuilt = b"".join(box.data if box.type != b"moov" else large_free + moov_bytes for box in top)
    path = tmp_path / "large.mp4"
    path.write_bytes(rebuilt)
    assert chunk_offsets(path)[-2:] == offsets

    inject_spherical_metadata(path)
    assert read_spherical_metadata(path)["v2"]["projection"] == "equirectangular"
    grown = moov_size(path) - len(moov_bytes)
    trak = next(t for t in moov(path).children if t.type == b"trak" and t.find(b"mdia", b"hdlr").data[16:20] == b"vide")
    assert trak.find(b"mdia", b"minf", b"stbl", b"co64") is not None
    assert trak.find(b"mdia", b"minf", b"stbl", b"stco") is None
    assert chunk_offsets(path)[-2:] == [value + grown for value in offsets]


def test_metadata_functions_reject_non_mp4(tmp_path):
    bogus = tmp_path / "bogus.mp4"
    bogus.write_bytes(b"this is not an mp4 file at all")
    for function in (read_spherical_metadata, inject_spherical_metadata, read_video_info):
        with pytest.raises(InputError) as caught:
            function(bogus)
        assert "\n" not in str(caught.value) and "bogus.mp4" in str(caught.value)
    with pytest.raises(InputError, match="no such file"):
        read_spherical_metadata(tmp_path / "missing.mp4")
    with pytest.raises(InputError, match="no such file"):
        read_video_info(tmp_path / "missing.mp4")
    assert bogus.read_bytes() == b"this is not an mp4 file at all"


# --- atomicity and errors -------------------------------------------------------------------------


def test_exception_mid_write_leaves_no_file(tmp_path):
    path = tmp_path / "film.mp4"
    with pytest.raises(RuntimeError, match="render failed"):
        with Mp4Writer(path, fps=24, size=(WIDTH, HEIGHT)) as film:
            for frame in smooth_frames()[:5]:
                film.write(frame)
            raise RuntimeError("render failed")
    assert files_in(tmp_path) == []


def test_exception_mid_write_keeps_existing_file(tmp_path):
    path = tmp_path / "film.mp4"
    path.write_bytes(b"previous film")
    with pytest.raises(KeyboardInterrupt):
        with Mp4Writer(path, fps=24, size=(WIDTH, HEIGHT), spherical=True) as film:
            film.write(smooth_frames()[0])
            raise KeyboardInterrupt
    assert path.read_bytes() == b"previous film"
    assert files_in(tmp_path) == ["film.mp4"]


def test_failed_encode_raises_one_line_output_error_and_leaves_no_file(tmp_path):
    path = tmp_path / "film.mp4"
    path.write_bytes(b"previous film")
    film = Mp4Writer(path, fps=24, size=(WIDTH, HEIGHT))
    film.write(smooth_frames()[0])
    _kill_encoders()  # the encoder dies mid-film
    with pytest.raises(OutputError) as caught:
        for frame in smooth_frames() * 50:  # the pipe buffer hides the death for a while
            film.write(frame)
        film.close()
    message = str(caught.value)
    assert "\n" not in message and "film.mp4" in message and "ffmpeg" in message
    assert film.closed
    assert path.read_bytes() == b"previous film"
    assert files_in(tmp_path) == ["film.mp4"]


def _kill_encoders() -> None:
    """Kill this test process's ffmpeg children (found in /proc, as an outside event would) and wait."""
    killed = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            command = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        if parent == os.getpid() and b"ffmpeg" in command:
            os.kill(int(entry.name), signal.SIGKILL)
            killed.append(entry)
    assert killed, "no ffmpeg encoder was running"
    deadline = time.monotonic() + 10
    while any(
        (e / "stat").exists() and (e / "stat").read_text().rsplit(")", 1)[1].split()[0] not in "ZX" for e in killed
    ):
        assert time.monotonic() < deadline, "the killed encoder did not stop"
        time.sleep(0.01)


def test_no_frames_is_an_output_error(tmp_path):
    with pytest.raises(OutputError, match="no frames"):
        with Mp4Writer(tmp_path / "empty.mp4", fps=24, size=(WIDTH, HEIGHT)):
            pass
    assert files_in(tmp_path) == []


def test_missing_directory_is_a_one_line_output_error(tmp_path):
    target = tmp_path / "no" / "such" / "film.mp4"
    with pytest.raises(OutputError) as caught:
        Mp4Writer(target, fps=24, size=(WIDTH, HEIGHT))
    message = str(caught.value)
    assert "\n" not in message and "does not exist" in message and "film.mp4" in message
    assert files_in(tmp_path) == []


@pytest.mark.parametrize("size", [(63, 32), (64, 31), (0, 32), (64.0, 32), (64,), "64x32"])
def test_bad_size_is_a_value_error(tmp_path, size):
    with pytest.raises(ValueError, match="size"):
        Mp4Writer(tmp_path / "film.mp4", fps=24, size=size)
    assert files_in(tmp_path) == []


@pytest.mark.parametrize(
    "options",
    [{"fps": 0}, {"fps": -24}, {"fps": float("nan")}, {"fps": "fast"}, {"crf": 52}, {"crf": 1.5},
     {"preset": "quick"}],
)  # fmt: skip
def test_bad_settings_are_value_errors(tmp_path, options):
    options = {"fps": 24, **options}
    with pytest.raises(ValueError):
        Mp4Writer(tmp_path / "film.mp4", size=(WIDTH, HEIGHT), **options)
    assert files_in(tmp_path) == []


def test_bad_frames_are_rejected_without_ending_the_film(tmp_path):
    path = tmp_path / "film.mp4"
    with Mp4Writer(path, fps=24, size=(WIDTH, HEIGHT)) as film:
        with pytest.raises(ValueError, match="shape"):
            film.write(np.zeros((WIDTH, HEIGHT, 3), np.uint8))  # transposed
        with pytest.raises(TypeError, match="uint8"):
            film.write(np.zeros((HEIGHT, WIDTH, 3), np.float32))
        film.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))
        assert film.frames_written == 1
    assert read_video_info(path)["frames"] == 1
    with pytest.raises(ValueError, match="closed"):
        film.write(np.zeros((HEIGHT, WIDTH, 3), np.uint8))

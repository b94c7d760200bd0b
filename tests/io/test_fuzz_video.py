"""No traceback, ever, from the MP4 readers and the 360° metadata rewriter: small films made by
``Mp4Writer`` with boxes dropped, repeated, retyped and nested, payloads cut, and sizes and counts
mangled are read, tagged or refused in one line (a failed tag leaving the file as it was), quietly and
leaving no file behind (``tests/fuzzing.py``). Then one regression test for each bug found.
"""

from __future__ import annotations

import struct

import pytest
from fuzzing import TARGETS, Case, check, fuzz_settings, mp4_bytes, mp4_tree, seed_videos
from hypothesis import given

from terrell.errors import InputError
from terrell.io.spherical_metadata import inject_spherical_metadata, read_spherical_metadata
from terrell.io.video import read_video_info

# --- fuzzing ----------------------------------------------------------------------------------------


@fuzz_settings(30)
@given(case=TARGETS["mp4-read"].strategy())
def test_fuzzed_films_metadata_read(case):
    check(case)


@fuzz_settings(30)
@given(case=TARGETS["mp4-inject"].strategy())
def test_fuzzed_films_metadata_injected(case):
    check(case)


@fuzz_settings(10)
@given(case=TARGETS["mp4-info"].strategy())
def test_fuzzed_films_video_info(case):
    check(case)


# --- regressions: one per bug the fuzzing found -----------------------------------------------------


def edited(seed: str, edit) -> bytes:
    """A seed film with ``edit(node)`` applied to every box of its tree (sizes recomputed)."""
    tree = mp4_tree(seed_videos()[seed])
    stack = list(tree)
    while stack:
        node = stack.pop()
        edit(node)
        stack.extend(node.children or ())
    return mp4_bytes(tree)


def one_line_input_error(function, path) -> str:
    with pytest.raises(InputError) as info:
        function(path)
    message = str(info.value)
    assert message.splitlines() == [message], message
    return message


def test_box_type_with_control_bytes_is_named_on_one_line(tmp_path):
    """A first box typed b"\\x00\\x1dA\\x9a" with a bad size: the type, decoded as Latin-1, put a line
    boundary (\\x1d) in the message."""
    path = tmp_path / "film.mp4"
    path.write_bytes(struct.pack(">I4s", 0x81500000, b"\x00\x1dA\x9a") + seed_videos()["plain.mp4"][8:])
    for function in (read_spherical_metadata, inject_spherical_metadata):
        message = one_line_input_error(function, path)
        assert "box '\\x00\\x1dA\\x9a' at byte 0 has a bad size 2169503744" in message


def test_boxes_nested_thousands_deep_are_refused_and_the_file_kept(tmp_path):
    """A trak wrapped in 3000 trak boxes (24 kB) overflowed Python's stack (RecursionError)."""

    def nest(node):
        if node.type == b"moov":
            raw = mp4_bytes(node.children)
            for _ in range(3000):
                raw = struct.pack(">I4s", 8 + len(raw), b"trak") + raw
            node.children = [type(node)(b"trak", raw=raw)]

    path = tmp_path / "deep.mp4"
    path.write_bytes(edited("plain.mp4", nest))
    before = path.read_bytes()
    for function in (read_spherical_metadata, inject_spherical_metadata):
        assert "boxes nested more than 32 deep" in one_line_input_error(function, path)
    assert path.read_bytes() == before
    assert check(Case("mp4-inject", {"deep.mp4": before}, "deep.mp4")).passed


def test_truncated_st3d_box_is_malformed_metadata(tmp_path):
    """An st3d box of 4 bytes: its stereo mode was read past the end (IndexError)."""

    def cut(node):
        if node.type == b"st3d":
            node.payload = node.payload[:4]

    path = tmp_path / "film.mp4"
    path.write_bytes(edited("spherical.mp4", cut))
    assert "malformed spherical metadata (truncated 'st3d' box (4 bytes))" in one_line_input_error(
        read_spherical_metadata, path
    )


def test_video_stream_without_a_picture_size_is_refused(tmp_path):
    """An H.264 stream labelled HEVC, its sample entry's size zeroed: ffmpeg lists it as 0x0 and
    read_video_info returned width 0 and height 0 (a rig camera of no pixels)."""

    def relabel(node):
        if node.type == b"avc1":
            node.type = b"hvc1"
            node.prefix = node.prefix[:24] + bytes(4) + node.prefix[28:]  # width, height

    path = tmp_path / "film.mp4"
    path.write_bytes(edited("plain.mp4", relabel))
    assert "the video stream has no picture size (0x0)" in one_line_input_error(read_video_info, path)

"""Films from panoramas recorded along a path (terrell.film.recording and the film renderer).

References: the positions the scene gives (constant speed or a CSV polyline) and the closed-form
distance travelled (uniform motion: x = γβcτ), and synthetic recordings whose frames are solid
colours, so the frame a film shows can be read off its pixels.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF, VIDEO_CODES

from terrell.colour.transfer import srgb_decode
from terrell.film import load_scene
from terrell.film.movie import plan_frames, render_movie
from terrell.film.recording import Recording

#: Distinct sRGB colours of the recorded frames (8-bit codes).
COLOURS = [
    (200, 40, 40),
    (40, 200, 40),
    (40, 40, 200),
    (200, 200, 40),
    (40, 200, 200),
    (200, 40, 200),
    (120, 120, 120),
    (250, 250, 250),
]
#: An 8-bit code of rounding either way.
ONE_CODE = 1


def _write_frames(folder):
    folder.mkdir()
    for n, colour in enumerate(COLOURS):
        image = np.zeros((16, 32, 3), dtype=np.uint8)
        image[...] = colour[::-1]  # BGR for OpenCV
        cv2.imwrite(str(folder / f"f-{n:02d}.png"), image)


def _scene(
    tmp_path, source, direction="", select="nearest", motion='kind = "uniform"\nbeta = 0.5\nspeed_of_light_m_s = 2.0'
):
    path = tmp_path / "walk.toml"
    path.write_text(
        f"""
[source]
{source}
select = "{select}"
[motion]
{motion}
{direction}
[camera]
size = [16, 8]
[film]
duration_s = 2.0
fps = 4
[output]
path = "out/f-%02d.png"
""",
        encoding="utf-8",
    )
    return path


def _colour_of(path):
    return cv2.imread(str(path), cv2.IMREAD_COLOR)[:, :, ::-1].reshape(-1, 3).mean(axis=0)


def test_constant_speed_recording_positions_and_the_frames_a_film_sees(tmp_path):
    _write_frames(tmp_path / "rec")
    scene = load_scene(_scene(tmp_path, 'frames = "rec/f-%02d.png"\nrecorded_fps = 10\nspeed_m_s = 1.0'))
    recording = Recording(scene.source)
    np.testing.assert_allclose(recording.distances_m, np.arange(len(COLOURS)) * 0.1)
    plans = plan_frames(scene, recording)
    gamma = 1 / math.sqrt(1 - 0.25)
    for plan in plans:
        x = gamma * 0.5 * 2.0 * plan.tau_s  # x = γβcτ with c = 2 m/s
        assert plan.x_m == pytest.approx(x, rel=ROUNDOFF, abs=FEW_ULPS)
        expected = min(round(x / 0.1 + 1e-9), len(COLOURS) - 1)  # past the end: the last recording
        assert plan.source[0] == expected
    render_movie(scene, progress=_Sink())
    for plan in plans:
        got = _colour_of(tmp_path / "out" / f"f-{plan.index:02d}.png")
        np.testing.assert_allclose(got, COLOURS[plan.source[0]], atol=ONE_CODE)


def test_blend_mixes_the_two_neighbours_in_linear_light(tmp_path):
    _write_frames(tmp_path / "rec")
    scene = load_scene(
        _scene(tmp_path, 'frames = "rec/f-%02d.png"\nrecorded_fps = 10\nspeed_m_s = 1.0', select="blend")
    )
    render_movie(scene, progress=_Sink())
    for plan in plan_frames(scene):
        i, j, w = plan.source
        linear = (1 - w) * srgb_decode(np.array(COLOURS[i]) / 255) + w * srgb_decode(np.array(COLOURS[j]) / 255)
        from terrell.colour.transfer import srgb_encode

        expected = np.round(255 * srgb_encode(linear))
        np.testing.assert_allclose(_colour_of(tmp_path / "out" / f"f-{plan.index:02d}.png"), expected, atol=ONE_CODE)


def test_csv_positions_and_travel_along_the_path(tmp_path):
    _write_frames(tmp_path / "rec")
    # An L-shaped path: 0.3 m along +x (yaw 90°), then along +z (yaw 0°).
    rows = ["frame,x_m,y_m,z_m"] + [
        f"{n},{min(n, 3) * 0.1:.3f},0,{max(n - 3, 0) * 0.1:.3f}" for n in range(len(COLOURS))
    ]
    (tmp_path / "walk.csv").write_text("\n".join(rows) + "\n")
    scene = load_scene(
        _scene(
            tmp_path, 'frames = "rec/f-%02d.png"\npositions_csv = "walk.csv"', direction='[direction]\nalong = "path"'
        )
    )
    recording = Recording(scene.source)
    np.testing.assert_allclose(recording.distances_m, np.arange(len(COLOURS)) * 0.1, atol=ROUNDOFF)
    assert recording.tangent(0.15) == pytest.approx((math.pi / 2, 0.0))
    assert recording.tangent(0.45) == pytest.approx((0.0, 0.0))
    for plan in plan_frames(scene, recording):
        yaw, _ = recording.tangent(plan.x_m)
        direction = np.array(plan.velocity) / plan.beta
        np.testing.assert_allclose(direction, [math.sin(yaw), 0.0, math.cos(yaw)], atol=ROUNDOFF)
        assert plan.look_deg[0] == pytest.approx(math.degrees(yaw))


def test_a_360_video_recording(tmp_path):
    from terrell.io.video import Mp4Writer

    with Mp4Writer(tmp_path / "walk.mp4", fps=10, size=(32, 16), spherical=True) as writer:
        for colour in COLOURS:
            writer.write(np.full((16, 32, 3), colour, dtype=np.uint8))
    scene = load_scene(_scene(tmp_path, 'video = "walk.mp4"\nspeed_m_s = 1.0'))
    recording = Recording(scene.source)
    assert recording.frame_numbers.tolist() == list(range(len(COLOURS)))
    render_movie(scene, progress=_Sink())
    for plan in plan_frames(scene):
        got = _colour_of(tmp_path / "out" / f"f-{plan.index:02d}.png")
        np.testing.assert_allclose(got, COLOURS[plan.source[0]], atol=VIDEO_CODES)


def test_along_path_needs_positions(tmp_path):
    _write_frames(tmp_path / "rec")
    scene = load_scene(_scene(tmp_path, 'frames = "rec/f-%02d.png"\nrecorded_fps = 10\nspeed_m_s = 1.0'))
    with pytest.raises(Exception, match="positions_csv"):
        Recording(scene.source).tangent(0.1)


class _Sink:
    def write(self, text):
        return len(text)

    def flush(self):
        pass


def _ffmpeg_children() -> list[int]:
    """ffmpeg processes whose parent is this test process, from /proc (zombies too: a child never
    waited for is a leak as well)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            command = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if int(fields[1]) == os.getpid() and fields[0] != "X" and (b"ffmpeg" in command or fields[0] == "Z"):
            found.append(int(entry.name))
    return found


@pytest.mark.parametrize("ends", ["done", "interrupted"])
def test_no_ffmpeg_outlives_a_film_from_a_video(tmp_path, monkeypatch, ends):
    from terrell.film import frames as frames_module
    from terrell.io.video import Mp4Writer

    # Long enough (400 frames) that the decoder is still running, blocked on its pipe, mid-film.
    with Mp4Writer(tmp_path / "walk.mp4", fps=10, size=(32, 16), spherical=True) as writer:
        for k in range(400):
            writer.write(np.full((16, 32, 3), COLOURS[k % len(COLOURS)], dtype=np.uint8))
    scene = load_scene(_scene(tmp_path, 'video = "walk.mp4"\nspeed_m_s = 1.0'))
    assert _ffmpeg_children() == []
    if ends == "interrupted":
        real = frames_module.render_view
        calls = []

        def dying(*args, **kwargs):
            # Stop mid-film, once the decoder has started (a user's Ctrl-C).
            calls.append(_ffmpeg_children())
            if len(calls) == 3:
                raise KeyboardInterrupt
            return real(*args, **kwargs)

        monkeypatch.setattr(frames_module, "render_view", dying)
        # The exception is kept, as a caller reporting it would: its traceback holds the film's
        # frame and so the recording, which garbage collection can then not stop for it.
        with pytest.raises(KeyboardInterrupt) as caught:
            render_movie(scene, progress=_Sink())
        assert any(calls), "the decoder never ran: the test shows nothing"
        assert caught.traceback
    else:
        render_movie(scene, progress=_Sink())
    # The decoder is stopped with the film: no ffmpeg child left (zombies reaped: ffmpeg waited on).
    deadline = time.monotonic() + 10
    while _ffmpeg_children() and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _ffmpeg_children() == []

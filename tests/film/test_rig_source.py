"""Films from multi-camera footage: a rig of synchronised videos as a film's source.

References: synthetic rigs whose cameras film (a) solid colours that change every instant, so the
instant a stitched frame shows can be read off its pixels, and (b) views cut from the bundled
summit panorama with known orientations, so each stitched instant can be compared with the
panorama it was cut from.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from tolerances import FLOAT32_ATOL, FLOAT32_ROUNDOFF, VIDEO_CODES

import terrell
from terrell.cli.main import main
from terrell.errors import InputError
from terrell.film import load_scene
from terrell.film.movie import plan_frames, render_movie
from terrell.film.recording import Recording
from terrell.io.images import read_image, write_image
from terrell.io.video import Mp4Writer
from terrell.stitch import load_rig, stitch_equirect
from terrell.stitch.blend import read_rig_images

#: sRGB colours of the recorded instants (8-bit codes).
COLOURS = [(200, 40, 40), (40, 200, 40), (40, 40, 200), (200, 200, 40), (40, 200, 200), (200, 40, 200)]
#: Four cameras looking around the horizon, 90° wide and high (square images).
YAWS = (0, 90, 180, 270)
#: The horizon band's mean colour against the filmed one, in linear light: 8-bit sRGB through H.264
#: (VIDEO_CODES) and two resamplings (the views' render, the stitch).
BAND_MEAN_ATOL = 0.03
#: The stitched instants against the reference stitch, in dB (measured 35.5–36.9 dB, peak = the
#: instant's white): 8-bit sRGB, 4:2:0 chroma of H.264 and two resamplings at about one camera pixel
#: per texel.
MIN_PSNR_DB = 33.0
#: Held gains: the instants' mean brightness ratios against the ratios they were filmed with (the same
#: H.264 and resampling errors, on means).
HELD_GAIN_RTOL = 0.02


def _write_rig(folder, frames_of_camera, *, offsets=(0, 0, 0, 0), fps=10, size=32, extra="") -> None:
    """One MP4 per camera (its frames from ``frames_of_camera(cam)``) and the rig file naming them."""
    lines = [extra] if extra else []
    for cam, yaw in enumerate(YAWS):
        with Mp4Writer(folder / f"cam{cam}.mp4", fps=fps, size=(size, size), crf=0, preset="veryfast") as film:
            for frame in frames_of_camera(cam):
                film.write(frame)
        lines += ["[[cameras]]", f'video = "cam{cam}.mp4"', "fov_deg = 90.0", f"yaw_deg = {float(yaw)}"]
        if offsets[cam]:
            lines += [f"frame_offset = {offsets[cam]}"]
        lines += [""]
    (folder / "rig.toml").write_text("\n".join(lines), encoding="utf-8")


def _solid(colour, size=32):
    return np.full((size, size, 3), colour, dtype=np.uint8)


def _scene(folder, *, height=16):
    path = folder / "walk.toml"
    path.write_text(
        """
[source]
rig = "rig.toml"
speed_m_s = 1.0
[motion]
kind = "uniform"
beta = 0.5
speed_of_light_m_s = 2.0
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


class _Sink:
    def write(self, text):
        return len(text)

    def flush(self):
        pass


def test_each_film_frame_shows_the_instant_the_rig_filmed_there(tmp_path):
    # Camera 2 started filming one frame early (a black frame first) and says so with frame_offset.
    def frames(cam):
        lead = [_solid((0, 0, 0))] if cam == 2 else []
        return lead + [_solid(c) for c in COLOURS]

    _write_rig(tmp_path, frames, offsets=(0, 0, 1, 0), extra="[stitch]\nheight = 32\n")
    scene = load_scene(_scene(tmp_path))
    recording = Recording(scene.source)
    assert recording.frame_numbers.tolist() == list(range(len(COLOURS)))  # the shortest camera after its offset
    np.testing.assert_allclose(recording.distances_m, np.arange(len(COLOURS)) * 0.1)  # 1 m/s at 10 frames/s

    # Every recorded instant stitches to its colour wherever the rig sees (the horizon band).
    for n, colour in enumerate(COLOURS):
        image = recording.panorama(n).image
        band = image[12:20]  # ±22° of latitude: inside every camera's 90° square
        expected = terrell.colour.transfer.srgb_decode(np.array(colour) / 255.0)
        np.testing.assert_allclose(band.reshape(-1, 3).mean(axis=0), expected, atol=BAND_MEAN_ATOL)

    # The film: looking ahead at yaw 0, each frame shows the instant nearest the camera's distance.
    render_movie(scene, progress=_Sink())
    for plan in plan_frames(scene):
        got = cv2.imread(str(tmp_path / "out" / f"f-{plan.index:02d}.png"))[:, :, ::-1]
        centre = got[3:5, 7:9].reshape(-1, 3).mean(axis=0)
        np.testing.assert_allclose(centre, COLOURS[plan.source[0]], atol=VIDEO_CODES)


def test_stitched_instants_reproduce_the_panorama_they_were_filmed_in(tmp_path):
    """Instant n is the summit panorama scaled by (n + 1)/4 in brightness; cut into four 90° views, filmed
    and stitched back, each instant matches its own panorama, with the gains held from instant 0."""
    source = read_image(terrell.bundled_panorama_path())
    size = 128
    views = [
        terrell.render(source, beta=0.0, look_deg=(yaw, 0.0, 0.0), fov_deg=90.0, size=(size, size), encoding="linear")
        for yaw in YAWS
    ]
    scales = [0.25, 0.5, 0.75, 1.0]
    encode = terrell.colour.transfer.srgb_encode

    def frames(cam):
        return [np.round(255 * encode(np.clip(views[cam] * s, 0, 1))).astype(np.uint8) for s in scales]

    _write_rig(tmp_path, frames, size=size, extra="[stitch]\nheight = 128\n")
    scene = load_scene(_scene(tmp_path))
    recording = Recording(scene.source)
    reference = cv2.resize(source, (256, 128), interpolation=cv2.INTER_AREA)
    band = slice(40, 88)  # ±33° of latitude: seen by some camera everywhere
    for n, s in enumerate(scales):
        image = recording.panorama(n).image
        got = np.clip(image[band], 0, 1)
        want = np.clip(reference[band] * s, 0, 1)
        psnr = 10 * math.log10(s * s / float(np.mean((got - want) ** 2)))
        assert psnr > MIN_PSNR_DB, (n, psnr)
    # Held gains: the instants keep the brightness ratios they were filmed with.
    means = [float(recording.panorama(n).image[band].mean()) for n in range(len(scales))]
    np.testing.assert_allclose(np.array(means) / means[-1], scales, rtol=HELD_GAIN_RTOL)

    # Used as one panorama, a video rig is its frame 0; terrell stitch --frame picks another instant.
    frame0 = terrell.load_panorama(tmp_path / "rig.toml").image
    np.testing.assert_array_equal(frame0, recording.panorama(0).image)
    assert (
        main(
            [
                "stitch",
                str(tmp_path / "rig.toml"),
                "-o",
                str(tmp_path / "third.exr"),
                "--frame",
                "2",
                "--no-exposure-compensation",
            ]
        )
        == 0
    )
    third = read_image(tmp_path / "third.exr")
    expected, _ = stitch_equirect(
        load_rig(tmp_path / "rig.toml"),
        images=read_rig_images(load_rig(tmp_path / "rig.toml"), 2),
        exposure_compensation=False,
    )
    np.testing.assert_allclose(third, expected, rtol=FLOAT32_ROUNDOFF, atol=FLOAT32_ATOL)


def test_rig_source_errors_are_one_line(tmp_path, capsys):
    # A rig of still images is one panorama, not a recording.
    write_image(tmp_path / "still.png", _solid((90, 90, 90)))
    (tmp_path / "rig.toml").write_text('[[cameras]]\nimage = "still.png"\nfov_deg = 90.0\n', encoding="utf-8")
    scene = load_scene(_scene(tmp_path))
    with pytest.raises(InputError, match="panorama") as info:
        Recording(scene.source)
    assert "\n" not in str(info.value)
    assert main(["movie", str(tmp_path / "walk.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "rig source needs cameras that are videos" in err, err


def test_video_rig_validation(tmp_path):
    _write_rig(tmp_path, lambda cam: [_solid(c) for c in COLOURS[:2]])
    with Mp4Writer(tmp_path / "fast.mp4", fps=25, size=(32, 32), crf=0, preset="veryfast") as film:
        film.write(_solid((1, 2, 3)))
    write_image(tmp_path / "still.png", _solid((90, 90, 90)))
    base = (tmp_path / "rig.toml").read_text()
    cases = {
        "cameras[1].video": base + '[[cameras]]\nvideo = "fast.mp4"\nfov_deg = 90.0\n',  # another frame rate
        "cameras[4].video": base + '[[cameras]]\nimage = "still.png"\nvideo = "fast.mp4"\nfov_deg = 90.0\n',
        "cameras[0].frame_offset": '[[cameras]]\nimage = "still.png"\nfov_deg = 90.0\nframe_offset = 1\n',
        "cameras[0].frame_offset ": '[[cameras]]\nvideo = "cam0.mp4"\nfov_deg = 90.0\nframe_offset = -1\n',
        "cameras[1].video ": (
            '[[cameras]]\nimage = "still.png"\nfov_deg = 90.0\n[[cameras]]\nvideo = "cam0.mp4"\nfov_deg = 90.0\n'
        ),
        "cameras[0].video": '[[cameras]]\nvideo = "still.png"\nfov_deg = 90.0\n',
        "stitch.height": "[stitch]\nheight = 0\n" + base,
        "stitch.background": "[stitch]\nbackground = [1, 2]\n" + base,
        "stitch.exposure_compensation": '[stitch]\nexposure_compensation = "yes"\n' + base,
        "stitch.blend": "[stitch]\nblend = true\n" + base,
    }
    for key, text in cases.items():
        if key == "cameras[1].video":
            # The rate check is against cameras[0]: put the 25 fps camera second.
            text = '[[cameras]]\nvideo = "cam0.mp4"\nfov_deg = 90.0\n[[cameras]]\nvideo = "fast.mp4"\nfov_deg = 90.0\n'
        file = tmp_path / "bad.toml"
        file.write_text(text, encoding="utf-8")
        with pytest.raises(InputError) as info:
            load_rig(file)
        message = str(info.value)
        assert "\n" not in message and message.startswith(f"'{file}': [{key.strip()}] expected "), message

    # A frame past the end of the footage.
    rig = load_rig(tmp_path / "rig.toml")
    assert rig.is_video
    with pytest.raises(InputError, match="ends before frame 5"):
        read_rig_images(rig, 5)

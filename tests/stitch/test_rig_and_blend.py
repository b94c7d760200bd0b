"""Rig files and stitching: a synthetic rig rendered from the bundled panorama, stitched back."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import cv2
import numpy as np
import pytest
from tolerances import FEW_ULPS, FLOAT32_ATOL, FLOAT32_ROUNDOFF, ROUNDOFF

import terrell
from terrell.errors import InputError
from terrell.io.images import read_image, write_image
from terrell.projections.camera import orientation_matrix
from terrell.projections.equirect import equirect_to_direction
from terrell.stitch import Rig, load_rig, stitch_equirect, write_rig

VIEW_W, VIEW_H, FOV = 512, 400, 90.0
YAWS = (0, 60, 120, 180, 240, 300)
PANO_H = 512

#: Directions within this of a camera's frame border (in tangent units) are left out of the coverage
#: check: the stitch and the check may put them on either side.
BORDER_MARGIN = 1e-6
#: A camera exposed +1 EV that says so against the evenly exposed pair: float32 blending of the same
#: values in another order (the factor 2 itself is exact).
EXPOSURE_RTOL = 1e-5
#: The luminance ratio to the reference across the seam stays 1 within this (with the matching
#: exposure_ev).
SEAM_RATIO_ATOL = 1e-4
#: Without it, the feathered ratio climbs from 1 to 2 as a ramp: its largest step per texel (measured
#: 0.078) stays below this …
FEATHERED_STEP = 0.15
#: … where the unfeathered blend jumps by at least 0.5 at camera 1's border: more than this.
HARD_STEP = 0.45
#: Feathered and hard blends differ in the overlaps by more than this.
BLEND_DIFFERENCE = 1e-3
#: A stitch against the area-downscaled original, in dB (linear values, peak 1; measured 38.9 and
#: 37.7 dB): the views are filtered once by the renderer and again by the stitch (about 1.6 camera pixels
#: per texel), so the stitch is a slightly blurred copy.
STITCH_PSNR_DB = 36.0
#: The filtered stitch beats the point-sampled one (measured 24.0 dB) by more than this.
FILTER_GAIN_DB = 6.0
#: With exposure compensation the luminance ratio across the seam is one global gain: its spread.
COMPENSATED_RATIO_SPREAD = 0.05
#: A camera with its principal point where the rig says against the source, in dB (measured 34.5 dB)…
CENTRED_PSNR_DB = 33.0
#: … and what half a pixel off either way loses, at least (measured 31.2–31.3 dB).
OFF_CENTRE_LOSS_DB = 2.0


def _rig_text(entries: list[dict]) -> str:
    out = []
    for entry in entries:
        out.append("[[cameras]]")
        for key, value in entry.items():
            out.append(f"{key} = {value!r}" if not isinstance(value, str) else f'{key} = "{value}"')
        out.append("")
    return "\n".join(out)


@pytest.fixture(scope="module")
def source() -> np.ndarray:
    return read_image(terrell.bundled_panorama_path())


@pytest.fixture(scope="module")
def rig_dir(tmp_path_factory, source) -> Path:
    """Six horizontal 90°×76° perspective views (linear EXR) and their rig file."""
    folder = tmp_path_factory.mktemp("rig")
    pano = source
    entries = []
    for i, yaw in enumerate(YAWS):
        view = terrell.render(
            pano, beta=0.0, look_deg=(yaw, 0.0, 0.0), fov_deg=FOV, size=(VIEW_W, VIEW_H), encoding="linear"
        )
        write_image(folder / f"cam{i}.exr", view)
        entries.append({"image": f"cam{i}.exr", "fov_deg": FOV, "yaw_deg": float(yaw)})
    (folder / "rig.toml").write_text(_rig_text(entries))
    return folder


@pytest.fixture(scope="module")
def stitched(rig_dir):
    return stitch_equirect(load_rig(rig_dir / "rig.toml"), PANO_H, background=(0.25, 0.5, 0.75))


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((np.clip(a, 0, 1) - np.clip(b, 0, 1)) ** 2))
    return 10.0 * math.log10(1.0 / mse)


def test_stitch_reproduces_panorama(stitched, source):
    panorama, coverage = stitched
    assert panorama.shape == (PANO_H, 2 * PANO_H, 3) and panorama.dtype == np.float32
    assert coverage.shape == (PANO_H, 2 * PANO_H) and coverage.dtype == np.float32
    assert coverage.min() >= 0.0 and coverage.max() <= 1.0
    reference = cv2.resize(source, (2 * PANO_H, PANO_H), interpolation=cv2.INTER_AREA)
    seen = coverage > 0
    psnr = _psnr(panorama[seen], reference[seen])
    assert psnr > STITCH_PSNR_DB, psnr


def test_coarse_stitch_is_filtered_not_aliased(rig_dir, source):
    """A panorama far coarser than the photos (12.6 camera pixels per texel at the views' centres) is the
    area average of what the cameras saw, not a point sample of it: the mip-filtered stitch stays close
    to the area-downscaled original, where bilinear point samples of the same views are far off."""
    rig = load_rig(rig_dir / "rig.toml")
    height = 64
    panorama, coverage = stitch_equirect(rig, height, exposure_compensation=False)
    reference = cv2.resize(source, (2 * height, height), interpolation=cv2.INTER_AREA)
    seen = coverage > 0
    # Point samples: the bilinear lookup of each view at each texel's direction, with
    # OpenCV's remap (independent of the stitcher), for the camera facing each direction.
    width = 2 * height
    d = equirect_to_direction((np.arange(width) + 0.5)[None, :], (np.arange(height) + 0.5)[:, None], width, height)
    point = np.zeros_like(panorama)
    for i, cam in enumerate(rig.cameras):
        local = d @ cam.matrix
        with np.errstate(divide="ignore", invalid="ignore"):
            u = cam.focal_px * local[..., 0] / local[..., 2] + cam.cx
            v = -cam.focal_px * local[..., 1] / local[..., 2] + cam.cy
        facing = np.abs(
            np.angle(np.exp(1j * (np.arctan2(d[..., 0], d[..., 2]) - math.radians(YAWS[i]))))
        ) <= math.radians(30)
        image = read_image(rig_dir / f"cam{i}.exr")
        sample = cv2.remap(
            image,
            (u - 0.5).astype(np.float32),
            (v - 0.5).astype(np.float32),
            cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )
        point[facing] = sample[facing]
    filtered_psnr = _psnr(panorama[seen], reference[seen])
    point_psnr = _psnr(point[seen], reference[seen])
    assert filtered_psnr > STITCH_PSNR_DB, filtered_psnr
    assert filtered_psnr > point_psnr + FILTER_GAIN_DB, (filtered_psnr, point_psnr)


def test_coverage_is_exactly_where_cameras_look(stitched):
    panorama, coverage = stitched
    width = 2 * PANO_H
    u = np.arange(width) + 0.5
    v = np.arange(PANO_H) + 0.5
    d = equirect_to_direction(u[None, :], v[:, None], width, PANO_H)
    tan_x = math.tan(math.radians(FOV / 2))
    tan_y = tan_x * VIEW_H / VIEW_W
    margin = np.full(coverage.shape, -np.inf)  # > 0 inside some view, < 0 outside all
    for yaw in YAWS:
        psi = math.radians(yaw)
        z = d[..., 2] * math.cos(psi) + d[..., 0] * math.sin(psi)
        x = d[..., 0] * math.cos(psi) - d[..., 2] * math.sin(psi)
        with np.errstate(divide="ignore", invalid="ignore"):
            m = np.minimum(tan_x - np.abs(x / z), tan_y - np.abs(d[..., 1] / z))
        margin = np.maximum(margin, np.where(z > 0, m, -np.inf))
    sure_in, sure_out = margin > BORDER_MARGIN, margin < -BORDER_MARGIN
    assert np.all(coverage[sure_in] > 0) and np.all(coverage[sure_out] == 0)
    assert sure_out[:20].all() and sure_out[-20:].all()  # the poles: no up/down views
    assert np.all(panorama[coverage == 0] == np.array([0.25, 0.5, 0.75], dtype=np.float32))
    assert np.all(np.isfinite(panorama))


def test_exposure_offset_leaves_no_seam(rig_dir, tmp_path):
    """Camera 1 exposed +1 EV (and saying so) stitches exactly like the evenly exposed pair."""
    cams = []
    for i in (0, 1):
        image = read_image(rig_dir / f"cam{i}.exr") * (2.0 if i == 1 else 1.0)
        write_image(tmp_path / f"cam{i}.exr", image)
        cams.append({"image": f"cam{i}.exr", "fov_deg": FOV, "yaw_deg": float(YAWS[i])})
    even = [dict(c, image=str(rig_dir / f"cam{i}.exr")) for i, c in enumerate(cams)]
    (tmp_path / "even.toml").write_text(_rig_text(even))
    (tmp_path / "bright.toml").write_text(_rig_text([cams[0], dict(cams[1], exposure_ev=1.0)]))
    (tmp_path / "unknown.toml").write_text(_rig_text(cams))
    ref, cov = stitch_equirect(load_rig(tmp_path / "even.toml"), 256, exposure_compensation=False)
    out, cov2 = stitch_equirect(load_rig(tmp_path / "bright.toml"), 256, exposure_compensation=False)
    np.testing.assert_array_equal(cov, cov2)
    np.testing.assert_allclose(out, ref, rtol=EXPOSURE_RTOL, atol=FLOAT32_ATOL)

    # Across the seam (the equator row, through the overlap from camera 0 only to camera 1 only), the
    # luminance ratio to the reference stays 1 with the matching exposure_ev; without it, it climbs to 2.
    luma = np.array([0.2126, 0.7152, 0.0722])
    row = 128
    cols = np.nonzero(cov[row] > 0)[0]
    ratio_ok = (out[row, cols] @ luma) / (ref[row, cols] @ luma)
    assert np.max(np.abs(ratio_ok - 1.0)) < SEAM_RATIO_ATOL
    wrong, _ = stitch_equirect(load_rig(tmp_path / "unknown.toml"), 256, exposure_compensation=False)
    ratio_bad = (wrong[row, cols] @ luma) / (ref[row, cols] @ luma)
    assert ratio_bad.min() < 1.01 and ratio_bad.max() > 1.99
    # Feathered: a ramp over the 30° overlap (measured largest step 0.078 per texel), where the
    # unfeathered blend jumps at the border of camera 1 (average of 1 and 2 → a step of ≥ 0.5).
    assert np.max(np.abs(np.diff(ratio_bad))) < FEATHERED_STEP
    hard, _ = stitch_equirect(load_rig(tmp_path / "unknown.toml"), 256, feather=False, exposure_compensation=False)
    ratio_hard = (hard[row, cols] @ luma) / (ref[row, cols] @ luma)
    assert np.max(np.abs(np.diff(ratio_hard))) > HARD_STEP

    # Exposure compensation recovers the unknown factor 2 up to a global gain.
    comp, _ = stitch_equirect(load_rig(tmp_path / "unknown.toml"), 256, exposure_compensation=True)
    ratio_comp = (comp[row, cols] @ luma) / (ref[row, cols] @ luma)
    assert ratio_comp.max() / ratio_comp.min() < 1.0 + COMPENSATED_RATIO_SPREAD


def test_rig_round_trip(rig_dir, tmp_path):
    rig = load_rig(rig_dir / "rig.toml")
    assert isinstance(rig, Rig) and len(rig.cameras) == len(YAWS)
    cam = rig.cameras[1]
    assert (cam.width, cam.height) == (VIEW_W, VIEW_H)
    assert cam.focal_px == pytest.approx(VIEW_W / 2 / math.tan(math.radians(FOV / 2)))
    assert (cam.cx, cam.cy) == (VIEW_W / 2, VIEW_H / 2)
    np.testing.assert_allclose(
        cam.matrix[:, 2], [math.sin(math.radians(60)), 0, math.cos(math.radians(60))], atol=FEW_ULPS
    )
    write_rig(rig, rig_dir / "copy.toml")
    _assert_same_rig(load_rig(rig_dir / "copy.toml"), rig)
    # Written for people: the angles, not the matrix.
    written = tomllib.loads((rig_dir / "copy.toml").read_text())["cameras"][1]
    assert "rotation" not in written and written["yaw_deg"] == pytest.approx(60.0, abs=ROUNDOFF)
    assert written["pitch_deg"] == pytest.approx(0.0, abs=ROUNDOFF) and written["roll_deg"] == pytest.approx(
        0.0, abs=ROUNDOFF
    )
    sub = tmp_path / "elsewhere"
    sub.mkdir()
    write_rig(rig, sub / "moved.toml")
    _assert_same_rig(load_rig(sub / "moved.toml"), rig)


def _assert_same_rig(got: Rig, want: Rig) -> None:
    """Equal rigs, the rotations within float64 rounding (the file holds yaw/pitch/roll in degrees)."""
    assert got.stitch == want.stitch and len(got.cameras) == len(want.cameras)
    for a, b in zip(got.cameras, want.cameras, strict=True):
        np.testing.assert_allclose(a.matrix, b.matrix, rtol=0, atol=FEW_ULPS)
        assert dataclasses.replace(a, rotation=b.rotation) == b


def test_written_angles_read_back_for_any_orientation(tmp_path, rig_dir):
    """Yaw/pitch/roll written for edits give back the rotation, including looking straight up or down."""
    rng = np.random.default_rng(3)
    cams = []
    base = load_rig(rig_dir / "rig.toml").cameras[0]
    for angles in [
        *(rng.uniform(-180, 180, 3) * (1, 0.5, 1) for _ in range(20)),
        (30, 90, 10),
        (-50, -90, 0),
        (0, 0, 180),
    ]:
        rotation = orientation_matrix(*(math.radians(a) for a in angles))
        cams.append(dataclasses.replace(base, rotation=tuple(tuple(map(float, row)) for row in rotation)))
    rig = Rig(tuple(cams))
    write_rig(rig, tmp_path / "angles.toml")
    _assert_same_rig(load_rig(tmp_path / "angles.toml"), rig)


GOOD = {"image": "cam0.exr", "focal_px": 256.0}


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"image": "missing.exr"}, "cameras[0].image"),
        ({"colour": 1.0}, "cameras[0].colour"),
        ({"focal_px": 0.0}, "cameras[0].focal_px"),
        ({"focal_px": -5.0}, "cameras[0].focal_px"),
        ({"focal_px": "wide"}, "cameras[0].focal_px"),
        ({"cx": 600.0}, "cameras[0].cx"),
        ({"cy": -1.0}, "cameras[0].cy"),
        ({"fov_deg": 90.0}, "cameras[0].fov_deg"),
        ({"k1": 1e6}, "cameras[0].k1"),
        ({"rotation": [[1.0, 0.0], [0.0, 1.0]]}, "cameras[0].rotation"),
        ({"rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.5, 1.0]]}, "cameras[0].rotation"),
        ({"rotation": [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]}, "cameras[0].rotation"),
    ],
)
def test_bad_rig_gives_one_line_naming_the_key(rig_dir, tmp_path, change, key):
    entry = {k: (str(rig_dir / v) if k == "image" else v) for k, v in {**GOOD, **change}.items()}
    if "image" in change:
        entry["image"] = change["image"]
    file = tmp_path / "bad.toml"
    file.write_text(_rig_text([entry]))
    with pytest.raises(InputError) as info:
        load_rig(file)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"'{file}': [{key}] expected "), message
    assert ", got " in message


def test_missing_rig_file(tmp_path):
    with pytest.raises(InputError, match="cannot read the rig file"):
        load_rig(tmp_path / "nope.toml")


def test_pixel_convention_matches_perspective_render(source, tmp_path):
    """A pitched, rolled view reprojects best with the principal point at exactly the image centre."""
    view = terrell.render(
        source, beta=0.0, look_deg=(30.0, 10.0, 5.0), fov_deg=FOV, size=(VIEW_W, VIEW_H), encoding="linear"
    )
    write_image(tmp_path / "c.exr", view)
    reference = cv2.resize(source, (2048, 1024), interpolation=cv2.INTER_AREA)
    psnr = {}
    for dx in (0.0, 0.5, -0.5):
        entry = {
            "image": "c.exr",
            "fov_deg": FOV,
            "yaw_deg": 30.0,
            "pitch_deg": 10.0,
            "roll_deg": 5.0,
            "cx": VIEW_W / 2 + dx,
        }
        (tmp_path / "r.toml").write_text(_rig_text([entry]))
        panorama, coverage = stitch_equirect(load_rig(tmp_path / "r.toml"), 1024)
        full = coverage >= 1
        psnr[dx] = _psnr(panorama[full], reference[full])
    assert psnr[0.0] > CENTRED_PSNR_DB
    assert psnr[0.0] > psnr[0.5] + OFF_CENTRE_LOSS_DB and psnr[0.0] > psnr[-0.5] + OFF_CENTRE_LOSS_DB


def test_a_rig_file_is_accepted_wherever_a_panorama_is(rig_dir, tmp_path, capsys):
    """terrell.render, terrell render, the viewer and films take the rig file, stitched with its settings."""
    from terrell.cli.main import main
    from terrell.film import load_scene
    from terrell.film.movie import render_movie
    from terrell.viewer.server import ViewerServer

    rig_file = rig_dir / "rig.toml"
    rig = load_rig(rig_file)
    stitched, _ = stitch_equirect(rig)
    assert stitched.shape == (806, 1612, 3)  # automatic height: ⌈π · 256⌉ rounded up to even
    kwargs = dict(beta=0.5, look_deg=(30.0, 0.0, 0.0), size=(64, 32), encoding="linear")
    expected = terrell.render(terrell.Panorama(stitched), **kwargs)
    np.testing.assert_array_equal(terrell.render(str(rig_file), **kwargs), expected)
    np.testing.assert_array_equal(terrell.render(rig, **kwargs), expected)

    out = tmp_path / "view.exr"
    assert main(["render", str(rig_file), "-o", str(out), "--beta", "0.5", "--look=30,0,0", "--size", "64x32"]) == 0
    np.testing.assert_allclose(read_image(out), expected, rtol=FLOAT32_ROUNDOFF)

    with ViewerServer(rig_file) as server:
        np.testing.assert_array_equal(server.panorama.image, stitched)

    scene = tmp_path / "film.toml"
    scene.write_text(
        f'[source]\npanorama = "{rig_file.as_posix()}"\n[motion]\nkind = "uniform"\nbeta = 0.5\n'
        "[direction]\nheading_deg = [30, 0]\n[camera]\nsize = [64, 32]\n[film]\nduration_s = 0.1\nfps = 10\n"
        f'[output]\npath = "{(tmp_path / "f-%02d.exr").as_posix()}"\n',
        encoding="utf-8",
    )

    class _Sink:
        def write(self, text):
            return len(text)

        def flush(self):
            pass

    render_movie(load_scene(scene), progress=_Sink())
    np.testing.assert_allclose(read_image(tmp_path / "f-00.exr"), expected, rtol=FLOAT32_ROUNDOFF)
    capsys.readouterr()


def test_stitch_settings_round_trip_and_apply(rig_dir, tmp_path):
    text = (rig_dir / "rig.toml").read_text()
    settings = (
        "[stitch]\nheight = 96\nexposure_compensation = false\nfeather = false\nbackground = [0.5, 0.25, 1.0]\n\n"
    )
    (rig_dir / "set.toml").write_text(settings + text)
    rig = load_rig(rig_dir / "set.toml")
    assert (rig.stitch.height, rig.stitch.exposure_compensation, rig.stitch.feather, rig.stitch.background) == (
        96,
        False,
        False,
        (0.5, 0.25, 1.0),
    )
    write_rig(rig, tmp_path / "copy.toml")
    _assert_same_rig(load_rig(tmp_path / "copy.toml"), rig)
    panorama, coverage = stitch_equirect(rig)
    assert panorama.shape == (96, 192, 3)
    assert np.all(panorama[coverage == 0] == np.array([0.5, 0.25, 1.0], dtype=np.float32))
    assert set(np.unique(coverage)) <= {0.0, 1.0}  # no feathering: weights are 0 or 1
    # Arguments override the file.
    feathered, feathered_coverage = stitch_equirect(rig, 48, feather=True, background=(0, 0, 0))
    hard, hard_coverage = stitch_equirect(rig, 48)
    assert feathered.shape == (48, 96, 3)
    np.testing.assert_array_equal(feathered_coverage > 0, hard_coverage > 0)
    assert np.all(feathered[feathered_coverage == 0] == 0.0)
    assert np.max(np.abs(feathered - hard)[hard_coverage > 0]) > BLEND_DIFFERENCE  # the overlaps blend differently


@pytest.mark.parametrize(
    ("arguments", "text"),
    [
        (["stitch", "{rig}", "-o", "{out}", "--frame", "1"], "--frame is for a rig of videos"),
        (["stitch", "{bad}", "-o", "{out}"], "[cameras[0].focal_px] expected"),
        (["render", "{bad}", "-o", "{out}"], "[cameras[0].focal_px] expected"),
        (["stitch", "{rig}", "-o", "{out}", "--height", "0"], "--height"),
    ],
)
def test_cli_rig_errors_are_one_line(rig_dir, tmp_path, capsys, arguments, text):
    from terrell.cli.main import main

    (tmp_path / "bad.toml").write_text(f'[[cameras]]\nimage = "{(rig_dir / "cam0.exr").as_posix()}"\nfocal_px = -1.0\n')
    out = tmp_path / "out.png"
    names = {"rig": str(rig_dir / "rig.toml"), "bad": str(tmp_path / "bad.toml"), "out": str(out)}
    assert main([a.format(**names) for a in arguments]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("terrell: error: ") and text in err, err
    assert not out.exists()


def test_cli_stitch_writes_the_coverage_as_an_alpha(rig_dir, tmp_path, capsys):
    from terrell.cli.main import main

    rig = load_rig(rig_dir / "rig.toml")
    panorama, coverage = stitch_equirect(rig, 64)
    for suffix in (".exr", ".png"):
        mask = tmp_path / f"mask{suffix}"
        assert (
            main(
                [
                    "stitch",
                    str(rig_dir / "rig.toml"),
                    "-o",
                    str(tmp_path / "p.exr"),
                    "--height",
                    "64",
                    "--coverage",
                    str(mask),
                ]
            )
            == 0
        )
        np.testing.assert_array_equal(read_image(tmp_path / "p.exr"), panorama)
        if suffix == ".exr":
            got = read_image(mask)[..., 0]  # grey EXR (Y) reads as RGB
            np.testing.assert_array_equal(got, coverage)
        else:
            got = cv2.imread(str(mask), cv2.IMREAD_UNCHANGED)
            np.testing.assert_array_equal(got, np.rint(coverage * 255).astype(np.uint8))
    capsys.readouterr()
    assert (
        main(
            ["stitch", str(rig_dir / "rig.toml"), "-o", str(tmp_path / "p.exr"), "--coverage", str(tmp_path / "p.exr")]
        )
        == 2
    )
    assert "must differ" in capsys.readouterr().err


def test_an_image_that_changed_size_since_the_rig_was_read(rig_dir, tmp_path):
    """The rig records each image's size; a file replaced by one of another size is one clear error."""
    write_image(tmp_path / "cam0.exr", read_image(rig_dir / "cam0.exr"))
    (tmp_path / "one.toml").write_text(_rig_text([{"image": "cam0.exr", "fov_deg": FOV}]))
    rig = load_rig(tmp_path / "one.toml")
    write_image(tmp_path / "cam0.exr", np.zeros((100, 120, 3), dtype=np.float32))
    with pytest.raises(InputError) as info:
        stitch_equirect(rig, 32)
    message = str(info.value)
    assert "\n" not in message and f"expected a {VIEW_W}x{VIEW_H} image as the rig says, got 120x100" in message, (
        message
    )
    with pytest.raises(ValueError, match="images\\[0\\] must have shape"):
        stitch_equirect(rig, 32, images=[np.zeros((100, 120, 3), dtype=np.float32)])

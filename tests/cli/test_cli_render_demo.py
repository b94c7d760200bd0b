"""``terrell render`` and ``terrell demo`` when all goes well: formats, sizes, angles, projections,
help text, the demo set, and two physical checks made through the command line (D = 1 at β = 0, and
the D⁻⁴ searchlight factor straight ahead)."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import OpenEXR
import pytest
from tolerances import FLOAT32_ROUNDOFF, ROUNDOFF

import terrell
from terrell.cli.main import DEMO_BETAS, main

W, H = 32, 18
SMALL = ["--size", f"{W}x{H}"]
GREY = 0.18
#: The grey as the renderer holds it: an EXR's texels are half floats (docs: texel formats), and 0.18
#: rounds to 0.1800537 there (11 significant bits, the pyramid's power-of-two scale changes nothing).
GREY_HELD = float(np.float16(GREY))
#: A uniform grey rendered in float32 and written as a float32 EXR, against its float64 value (D⁻⁴ with
#: D's float32 rounding taken to the 4th power): some float32 roundings.
FLOAT32_RENDER_RTOL = 1e-5
#: Linear light differs from the PNG's codes / 255 by more than this somewhere (a mid-grey code 128 is
#: 0.22 in linear light).
NOT_ENCODED_ATOL = 0.05


# --- fixtures and helpers --------------------------------------------------------------------------


def _write_exr(path: Path, rgb: np.ndarray) -> None:
    channels = {name: np.ascontiguousarray(rgb[:, :, i], dtype=np.float32) for i, name in enumerate("RGB")}
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, channels).write(str(path))


def read_exr(path: Path) -> np.ndarray:
    exr = OpenEXR.File(str(path), separate_channels=True)
    channels = exr.channels()
    planes = [np.asarray(channels[c].pixels) for c in "RGB"]
    for plane in planes:
        assert plane.dtype == np.float32
    return np.stack(planes, axis=-1)


def read_8bit(path: Path) -> np.ndarray:
    bgr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert bgr is not None, f"cannot decode {path}"
    assert bgr.dtype == np.uint8
    assert bgr.ndim == 3 and bgr.shape[2] == 3
    return bgr[:, :, ::-1]


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encoding of linear values clipped to [0, 1] (independent of terrell's)."""
    x = np.clip(linear.astype(np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


@pytest.fixture(scope="module")
def panos(tmp_path_factory):
    """64×32 panoramas: a smooth colourful PNG and JPEG (the same picture), and a uniform grey EXR."""
    d = tmp_path_factory.mktemp("panos")
    v, u = np.mgrid[0:32, 0:64]
    picture = np.stack(
        [
            127.5 + 127.5 * np.sin(2 * np.pi * u / 64),
            127.5 + 127.5 * np.cos(2 * np.pi * v / 64),
            (4 * u + 2 * v) % 256,
        ],
        axis=-1,
    ).astype(np.uint8)
    png, jpg = d / "pano.png", d / "pano.jpg"
    assert cv2.imwrite(str(png), picture[:, :, ::-1])
    assert cv2.imwrite(str(jpg), picture[:, :, ::-1])
    grey = d / "grey.exr"
    _write_exr(grey, np.full((32, 64, 3), GREY, dtype=np.float32))
    return {"png": png, "jpg": jpg, "grey": grey}


def render_ok(capsys, argv: list[str]) -> str:
    """Run ``terrell render …``; assert success and that stdout says where it wrote; return stdout."""
    code = main(["render", *argv])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""
    output = argv[argv.index("-o") + 1]
    assert output in out and "wrote" in out, out
    assert Path(output).is_file()
    return out


# --- formats and sizes -----------------------------------------------------------------------------


@pytest.mark.parametrize("source", ["png", "jpg", "grey"])
def test_render_png_is_srgb8_of_requested_size(capsys, panos, tmp_path, source):
    out = tmp_path / "view.png"
    render_ok(capsys, [str(panos[source]), "-o", str(out), *SMALL])
    image = read_8bit(out)
    assert image.shape == (H, W, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["view.png"]  # no temporary files left


@pytest.mark.parametrize("suffix", [".jpg", ".jpeg", ".JPG"])
def test_render_jpeg(capsys, panos, tmp_path, suffix):
    out = tmp_path / f"view{suffix}"
    render_ok(capsys, [str(panos["png"]), "-o", str(out), *SMALL])
    assert read_8bit(out).shape == (H, W, 3)
    with open(out, "rb") as stream:
        assert stream.read(2) == b"\xff\xd8"  # really a JPEG


def test_render_exr_is_linear_float32(capsys, panos, tmp_path):
    exr, png = tmp_path / "view.exr", tmp_path / "view.png"
    common = [str(panos["png"]), *SMALL, "--beta", "0.5", "--look=30,-10,5"]
    render_ok(capsys, [*common, "-o", str(exr)])
    render_ok(capsys, [*common, "-o", str(png)])
    linear = read_exr(exr)
    assert linear.shape == (H, W, 3) and linear.dtype == np.float32
    assert np.all(np.isfinite(linear)) and linear.min() >= 0.0
    # The EXR holds linear light: sRGB-encoding it gives the PNG of the same render (to rounding).
    encoded = np.rint(255.0 * srgb_encode(linear)).astype(int)
    assert np.abs(encoded - read_8bit(png).astype(int)).max() <= 1
    # … and is not itself sRGB-encoded: mid-tones of the picture are well below their code values.
    assert not np.allclose(linear, read_8bit(png) / 255.0, atol=NOT_ENCODED_ATOL)


def test_render_replaces_existing_output(capsys, panos, tmp_path):
    out = tmp_path / "view.png"
    out.write_bytes(b"old")
    render_ok(capsys, [str(panos["png"]), "-o", str(out), *SMALL])
    assert read_8bit(out).shape == (H, W, 3)


def test_render_relative_output_in_working_directory(capsys, panos, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = render_ok(capsys, [str(panos["png"]), "-o", "view.png", *SMALL])
    assert "view.png" in out
    assert read_8bit(tmp_path / "view.png").shape == (H, W, 3)


def test_render_default_options_except_size(capsys, panos, tmp_path):
    """No options but -o and --size: β = 0.9 perspective geometry render."""
    out = tmp_path / "view.png"
    render_ok(capsys, [str(panos["png"]), "-o", str(out), "--size", "20x10"])
    assert read_8bit(out).shape == (10, 20, 3)


@pytest.mark.parametrize(
    "options, shape",
    [
        pytest.param(["--projection", "fisheye", "--size", "24x24"], (24, 24, 3), id="fisheye"),
        pytest.param(
            ["--projection", "fisheye", "--fisheye-model", "equisolid", "--fov", "360", "--size", "24x20"],
            (20, 24, 3),
            id="fisheye-equisolid-360",
        ),
        pytest.param(["--projection", "equirect", "--size", "40x20"], (20, 40, 3), id="equirect"),
        pytest.param(
            ["--projection", "perspective", "--fov", "120", "--size", "30x10"], (10, 30, 3), id="perspective-wide"
        ),
    ],
)
def test_projections_give_requested_size(capsys, panos, tmp_path, options, shape):
    out = tmp_path / "view.png"
    render_ok(capsys, [str(panos["png"]), "-o", str(out), *options])
    assert read_8bit(out).shape == shape


@pytest.mark.parametrize(
    "options",
    [
        pytest.param(["--exposure", "auto"], id="exposure-auto"),
        pytest.param(["--exposure", "AUTO"], id="exposure-auto-caps"),
        pytest.param(["--exposure", "1.5"], id="exposure-ev"),
        pytest.param(["--tonemap", "reinhard"], id="tonemap-reinhard"),
        pytest.param(
            ["--exposure", "auto", "--tonemap", "reinhard", "--effects", "searchlight"], id="auto-reinhard-searchlight"
        ),
        pytest.param(["--sampling", "bilinear", "--supersample", "2"], id="bilinear-supersample"),
    ],
)
def test_exposure_and_tonemap_options_run(capsys, panos, tmp_path, options):
    out = tmp_path / "view.png"
    render_ok(capsys, [str(panos["png"]), "-o", str(out), *SMALL, *options])
    assert read_8bit(out).shape == (H, W, 3)


def test_auto_exposure_brightens_a_dark_view(capsys, panos, tmp_path):
    """--exposure auto takes the grey world (0.18) to middle grey whatever the searchlight did."""
    fixed, auto = tmp_path / "fixed.exr", tmp_path / "auto.exr"
    common = [
        str(panos["grey"]),
        *SMALL,
        "--beta",
        "0.9",
        "--look",
        "180,0,0",
        "--heading",
        "0,0",
        "--effects",
        "searchlight",
    ]
    render_ok(capsys, [*common, "-o", str(fixed)])
    render_ok(capsys, [*common, "--exposure", "auto", "-o", str(auto)])
    assert read_exr(auto).mean() > 10 * read_exr(fixed).mean()


# --- negative values on the command line -----------------------------------------------------------


def test_negative_angles_with_and_without_equals(capsys, panos, tmp_path):
    joined, spaced, ahead = tmp_path / "joined.exr", tmp_path / "spaced.exr", tmp_path / "ahead.exr"
    render_ok(capsys, [str(panos["png"]), "-o", str(joined), *SMALL, "--look=-90,0,0"])
    render_ok(capsys, [str(panos["png"]), "-o", str(spaced), *SMALL, "--look", "-90,0,0"])
    render_ok(capsys, [str(panos["png"]), "-o", str(ahead), *SMALL, "--look", "0,0,0"])
    np.testing.assert_array_equal(read_exr(joined), read_exr(spaced))
    assert not np.allclose(read_exr(joined), read_exr(ahead))  # the angle was really taken


def test_negative_heading_pitch_and_roll(capsys, panos, tmp_path):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    render_ok(capsys, [str(panos["png"]), "-o", str(a), *SMALL, "--heading", "-30,-10", "--look", "-20,-5,-15"])
    render_ok(capsys, [str(panos["png"]), "-o", str(b), *SMALL, "--heading=-30,-10", "--look=-20,-5,-15"])
    np.testing.assert_array_equal(read_exr(a), read_exr(b))


@pytest.mark.parametrize("value", ["-0.5", "-.5", "-0.25"])
def test_negative_beta_and_exposure(capsys, panos, tmp_path, value):
    a, b = tmp_path / "a.exr", tmp_path / "b.exr"
    render_ok(capsys, [str(panos["png"]), "-o", str(a), *SMALL, "--beta", value, "--exposure", "-1"])
    render_ok(capsys, [str(panos["png"]), "-o", str(b), *SMALL, f"--beta={value}", "--exposure=-1"])
    np.testing.assert_array_equal(read_exr(a), read_exr(b))


@pytest.mark.parametrize(
    "options",
    [
        pytest.param(["--beta", "-1e-3"], id="beta-exponent"),
        pytest.param(["--look", "-1e1,0,0"], id="look-exponent"),
        pytest.param(["--exposure", "-5e-1"], id="exposure-exponent"),
    ],
)
def test_negative_numbers_in_exponent_notation(capsys, panos, tmp_path, options):
    """``--beta 1e-3`` is accepted, so ``--beta -1e-3`` must be too (not taken for an option)."""
    render_ok(capsys, [str(panos["png"]), "-o", str(tmp_path / "view.png"), *SMALL, *options])


# --- cube faces --------------------------------------------------------------------------------------


def test_cube_face_directory_as_input(capsys, cube_dir, tmp_path):
    out = tmp_path / "cube.png"
    render_ok(capsys, [str(cube_dir), "-o", str(out), "--size", "24x14", "--beta", "0.5"])
    image = read_8bit(out)
    # The folder is read as the cube map it is: the picture is the library's render of the stitched
    # faces, code for code (the conversion itself is tested against analytic faces in
    # tests/stitch/test_cube.py).
    expected = terrell.render(terrell.load_panorama(cube_dir), beta=0.5, size=(24, 14))
    np.testing.assert_array_equal(image, expected)


# --- help --------------------------------------------------------------------------------------------


def _help(capsys, argv: list[str]) -> str:
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code in (0, None)
    out, err = capsys.readouterr()
    assert err == ""
    return out


def test_render_help_shows_defaults(capsys):
    text = " ".join(_help(capsys, ["render", "--help"]).split())
    for expected in [
        "--beta",
        "default: 0.9",
        "--fov",
        "default: 90",
        "default: perspective",
        "default: geometry",
        "default: clip",
        "--exposure",
        "--heading",
        "--look",
        "--size",
        "--tonemap",
        "--look=-90,0,0",
    ]:
        assert expected in text, expected


def test_render_help_has_no_meaningless_defaults(capsys):
    """``-o`` is required and ``--heading`` documents its own default, so no "(default: None)"."""
    text = " ".join(_help(capsys, ["render", "--help"]).split())
    assert "default: None" not in text


def test_demo_and_top_level_help(capsys):
    demo = " ".join(_help(capsys, ["demo", "--help"]).split())
    assert "default: terrell-demo" in demo and "--size" in demo
    top = _help(capsys, ["--help"])
    assert "render" in top and "demo" in top


def test_version(capsys):
    from terrell import __version__

    assert __version__ in _help(capsys, ["--version"])


# --- demo ----------------------------------------------------------------------------------------


def test_demo_writes_views_contact_sheet_and_attribution(capsys, tmp_path):
    target = tmp_path / "new" / "demo"  # created, parents included
    code = main(["demo", "-o", str(target), "--size", "160x90"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert err == ""

    views = sorted(target.glob("*.png"))
    names = {p.name for p in target.iterdir()}
    assert not [n for n in names if n.startswith(".")], names
    sheets = ["contact-sheet.png", "contact-sheet-full.png"]
    assert set(sheets) <= names and "ATTRIBUTION.txt" in names
    beta_views = [p for p in views if p.name not in sheets]
    assert len(beta_views) == 2 * len(DEMO_BETAS) == 8
    for stem in ("summit-beta-", "summit-full-beta-"):
        for beta in (0.0, 0.5, 0.9, 0.99):
            assert (target / f"{stem}{beta:g}.png") in beta_views, (stem, beta, beta_views)
    tiles = {}
    for path in beta_views:
        image = read_8bit(path)
        assert image.shape == (90, 160, 3)
        tiles[path.name] = image
    # Different speeds give different pictures, and full colour differs from geometry when moving.
    assert not np.array_equal(tiles["summit-beta-0.png"], tiles["summit-beta-0.99.png"])
    assert not np.array_equal(tiles["summit-beta-0.5.png"], tiles["summit-full-beta-0.5.png"])

    for name in sheets:
        sheet = read_8bit(target / name)
        # 2×2 tiles, each with a caption strip below the view: more than twice a view each way.
        assert sheet.shape[0] > 2 * 90 and sheet.shape[1] >= 2 * 160
        assert sheet.shape[1] < 3 * 160 and sheet.shape[0] < 4 * 90

    note = (target / "ATTRIBUTION.txt").read_text(encoding="utf-8")
    assert "CC BY-SA" in note

    # stdout names every file written.
    for path in [*beta_views, *(target / name for name in sheets), target / "ATTRIBUTION.txt"]:
        assert str(path) in out, (path, out)
    lines = out.splitlines()
    # First what it is doing (the first run compiles quietly for a minute), then one line per file.
    assert lines[0].startswith("rendering the demo into ") and "compiles" in lines[0]
    assert len(lines) == 12 and all(line.startswith("wrote ") for line in lines[1:])


def test_demo_into_existing_directory(capsys, tmp_path):
    keep = tmp_path / "keep.txt"
    keep.write_text("mine")
    code = main(["demo", "-o", str(tmp_path), "--size", "32x18"])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert keep.read_text() == "mine"
    assert (tmp_path / "contact-sheet.png").is_file()


# --- physics through the command line ------------------------------------------------------------


def test_beta_zero_searchlight_equals_geometry(capsys, panos, tmp_path):
    """At β = 0 the Doppler factor is 1 everywhere, so the searchlight changes nothing."""
    for suffix in (".exr", ".png"):
        geometry, searchlight = tmp_path / f"geometry{suffix}", tmp_path / f"searchlight{suffix}"
        common = [str(panos["png"]), *SMALL, "--beta", "0", "--look", "40,10,0"]
        render_ok(capsys, [*common, "-o", str(geometry)])
        render_ok(capsys, [*common, "--effects", "searchlight", "-o", str(searchlight)])
        if suffix == ".exr":
            np.testing.assert_allclose(read_exr(searchlight), read_exr(geometry), rtol=FLOAT32_ROUNDOFF, atol=0)
        else:
            np.testing.assert_array_equal(read_8bit(searchlight), read_8bit(geometry))


@pytest.mark.parametrize(
    "beta, options, power",
    [
        pytest.param(0.9, [], 2, id="ahead"),
        pytest.param(0.9, ["--look", "180,0,0", "--heading", "0,0"], -2, id="behind"),
        pytest.param(0.5, ["--look=-60,20,30"], 2, id="ahead-tilted"),
    ],
)
def test_searchlight_factor_at_the_centre(capsys, panos, tmp_path, beta, options, power):
    """A uniform grey world seen along (against) the motion is grey × D⁻⁴ = grey × ((1+β)/(1−β))^±2."""
    out = tmp_path / "searchlight.exr"
    # Odd size: the centre pixel's ray is exactly the optical axis.
    render_ok(
        capsys,
        [
            str(panos["grey"]),
            "-o",
            str(out),
            "--size",
            "33x19",
            "--beta",
            str(beta),
            "--effects",
            "searchlight",
            *options,
        ],
    )
    image = read_exr(out)
    expected = GREY_HELD * ((1.0 + beta) / (1.0 - beta)) ** power
    np.testing.assert_allclose(image[9, 16], expected, rtol=FLOAT32_RENDER_RTOL)
    # Geometry alone leaves a uniform world uniform.
    geometry = tmp_path / "geometry.exr"
    render_ok(capsys, [str(panos["grey"]), "-o", str(geometry), "--size", "33x19", "--beta", str(beta), *options])
    np.testing.assert_allclose(read_exr(geometry), GREY_HELD, rtol=FLOAT32_RENDER_RTOL)


def test_searchlight_is_d_to_the_minus_4_at_every_pixel(capsys, panos, tmp_path):
    """A uniform grey world seen at β = 0.9 with the searchlight: every pixel is the grey times D⁻⁴,
    D = γ(1 − β cos θ) for the angle θ between the pixel's ray and the motion (docs/design.md §3),
    so the exponent itself is checked, not just "brighter ahead"."""
    beta, width, height = 0.9, 33, 19
    out = tmp_path / "searchlight.exr"
    render_ok(
        capsys,
        [
            str(panos["grey"]),
            "-o",
            str(out),
            "--size",
            f"{width}x{height}",
            "--beta",
            str(beta),
            "--effects",
            "searchlight",
        ],
    )
    # Each pixel centre's ray (a 90° pinhole looking along the motion), written out independently.
    focal = 0.5 * width / math.tan(math.radians(45.0))
    x, y = np.meshgrid(np.arange(width) + 0.5 - 0.5 * width, 0.5 * height - (np.arange(height) + 0.5))
    cos_theta = focal / np.sqrt(x * x + y * y + focal * focal)
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    expected = GREY_HELD * (gamma * (1.0 - beta * cos_theta)) ** -4
    image = read_exr(out)
    for channel in range(3):
        np.testing.assert_allclose(image[:, :, channel], expected, rtol=FLOAT32_ROUNDOFF)
    # Ahead, D⁻⁴ = ((1 + β)/(1 − β))² = 361: the searchlight's full strength.
    assert expected.max() == pytest.approx(GREY_HELD * ((1 + beta) / (1 - beta)) ** 2, rel=ROUNDOFF)

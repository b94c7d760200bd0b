"""``terrell tile``: round trips into a pyramidal tiled BigTIFF (levels bit for bit the in-memory mips),
existing outputs kept without --force, one-line errors; and ``terrell render`` / ``terrell movie`` from a
tiled source."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import tifffile

import terrell
from terrell.cli.main import main
from terrell.io.tiled import open_tiled
from terrell.sampling.mipmap import MipPyramid

RNG = np.random.default_rng(7)


def test_tile_round_trip_of_a_jpeg(tmp_path, capsys):
    image = RNG.integers(0, 256, (64, 128, 3), dtype=np.uint8)
    cv2.imwrite(str(tmp_path / "pano.png"), image[:, :, ::-1])
    assert main(["tile", str(tmp_path / "pano.png"), "-o", str(tmp_path / "pano.tif"), "--tile-size", "256"]) == 0
    assert "wrote" in capsys.readouterr().out
    reference = MipPyramid.adopt(image.copy(), "srgb8")
    with open_tiled(tmp_path / "pano.tif") as tiled:
        assert tiled.own_pyramid and tiled.tile_size == (256, 256)
        assert len(tiled.levels) == reference.levels
        for k in range(reference.levels):
            assert np.array_equal(tiled.read_level(k), reference.level(k)), k
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary left behind


def test_tile_keeps_an_existing_output_without_force(tmp_path, capsys):
    source = tmp_path / "pano.tif"
    tifffile.imwrite(source, RNG.integers(0, 256, (32, 64, 3), dtype=np.uint8), rowsperstrip=4, photometric="rgb")
    (tmp_path / "out.tif").write_bytes(b"keep")
    assert main(["tile", str(source), "-o", str(tmp_path / "out.tif")]) == 2
    assert (
        capsys.readouterr().err.strip()
        == f"terrell: error: '{tmp_path / 'out.tif'}' exists: give --force to replace it"
    )
    assert (tmp_path / "out.tif").read_bytes() == b"keep"
    assert main(["tile", str(source), "-o", str(tmp_path / "out.tif"), "--force"]) == 0
    with open_tiled(tmp_path / "out.tif") as tiled:
        assert tiled.levels[0] == (64, 32)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["missing.png", "-o", "out.tif"], "cannot read 'missing.png': no such file"),
        (["pano.png", "-o", "out.png"], "terrell tile writes a TIFF"),
        (["pano.png", "-o", "nowhere/out.tif"], "directory 'nowhere' does not exist"),
        (["wide.png", "-o", "out.tif"], "must be 2:1"),
        (
            ["pano.png", "-o", "out.tif", "--budget", "1K"],
            "is decoded whole, so `terrell tile` needs that much memory too",
        ),
    ],
)
def test_tile_errors_are_one_line(tmp_path, capsys, monkeypatch, arguments, message):
    monkeypatch.chdir(tmp_path)
    cv2.imwrite("pano.png", np.zeros((32, 64, 3), np.uint8))
    cv2.imwrite("wide.png", np.zeros((32, 48, 3), np.uint8))
    assert main(["tile", *arguments]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("terrell: error: ") and message in err, err
    assert "Traceback" not in err and not (tmp_path / "out.tif").exists()


def test_render_and_movie_from_a_tiled_source(tmp_path, capsys):
    image = RNG.integers(0, 256, (64, 128, 3), dtype=np.uint8)
    tifffile.imwrite(tmp_path / "pano.tif", image, tile=(32, 32), photometric="rgb", compression="zlib")
    assert (
        main(
            ["render", str(tmp_path / "pano.tif"), "-o", str(tmp_path / "view.png"), "--size", "32x16", "--beta", "0.5"]
        )
        == 0
    )
    expected = terrell.render(terrell.Panorama(image), beta=0.5, size=(32, 16), encoding="srgb")
    assert np.array_equal(cv2.imread(str(tmp_path / "view.png"))[:, :, ::-1], expected)
    scene = tmp_path / "scene.toml"
    scene.write_text(f'''
[source]
panorama = "{tmp_path / "pano.tif"}"
[motion]
kind = "uniform"
beta = 0.5
[camera]
size = [32, 16]
[film]
duration_s = 0.5
fps = 4
[output]
path = "{tmp_path / "frames" / "f-%03d.png"}"
''')
    assert main(["movie", str(scene)]) == 0, capsys.readouterr().err
    frames = sorted((tmp_path / "frames").glob("f-*.png"))
    assert len(frames) == 2

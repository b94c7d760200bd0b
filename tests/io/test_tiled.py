"""Tiled sources (terrell.io.tiled): tiled TIFF and BigTIFF with and without pyramids (SubIFDs and
chains of directories), Deep Zoom and Pannellum folders, all written here by the tests; regions and
tiles against the pixels written, terrell's levels against the in-memory mip pyramid (bit for bit),
the tile cache's bound, and the loader's choice of level against the texture budget.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
import tifffile
from tolerances import FLOAT32_ROUNDOFF

import terrell
from terrell.errors import InputError
from terrell.io.tiled import PANNELLUM_FACES, TileCache, is_tiled_source, level_sizes, open_tiled, with_levels
from terrell.projections.cubemap import CUBE_FACE_ORDER
from terrell.sampling.mipmap import MipPyramid
from terrell.sampling.panorama import Panorama
from terrell.sources import (
    BoxFilter,
    CoarserLevelWarning,
    load_panorama,
    panorama_from_cube_faces,
    panorama_from_file,
    panorama_from_tiled,
)

RNG = np.random.default_rng(27)


def codes(height: int, dtype=np.uint8) -> np.ndarray:
    top = np.iinfo(dtype).max + 1
    return RNG.integers(0, top, (height, 2 * height, 3), dtype=np.int64).astype(dtype)


def halves(image: np.ndarray, count: int) -> list[np.ndarray]:
    """Stand-in pyramid levels of a source's own (any filter will do: they are read as stored)."""
    levels = [image]
    for _ in range(count):
        levels.append(np.ascontiguousarray(levels[-1][::2, ::2]))
    return levels


@pytest.fixture()
def cache():
    return TileCache(1 << 20)


# --- TIFF ------------------------------------------------------------------------------------------


@pytest.mark.parametrize("bigtiff", [False, True])
@pytest.mark.parametrize("dtype", [np.uint8, np.uint16])
def test_tiled_tiff_regions_and_tiles_are_the_pixels_written(tmp_path, bigtiff, dtype, cache):
    image = codes(80, dtype)
    path = tmp_path / "pano.tif"
    tifffile.imwrite(path, image, tile=(32, 48), photometric="rgb", compression="zlib", bigtiff=bigtiff)
    assert is_tiled_source(path)
    with open_tiled(path, cache) as source:
        assert source.levels == [(160, 80)] and source.tile_size == (48, 32) and not source.own_pyramid
        assert source.dtypes[0] == dtype and source.encoding == "srgb"
        assert np.array_equal(source.read_region(0, 5, 3, 151, 77), image[3:77, 5:151])
        assert np.array_equal(source.read_tile(0, 3, 2), image[64:80, 144:160])  # cut at both edges
        assert np.array_equal(source.read_level(0), image)


def test_float_and_grey_tiffs_become_rgb(tmp_path, cache):
    linear = RNG.random((32, 64, 3), dtype=np.float32) * 10.0
    tifffile.imwrite(tmp_path / "f.tif", linear.astype(np.float16), tile=(16, 16), photometric="rgb")
    with open_tiled(tmp_path / "f.tif", cache) as source:
        assert source.encoding == "linear" and source.dtypes[0] == np.float32
        assert np.array_equal(source.read_level(0), linear.astype(np.float16).astype(np.float32))
    grey = codes(32)[:, :, 0]
    tifffile.imwrite(tmp_path / "g.tif", grey, tile=(16, 16), photometric="minisblack")
    with open_tiled(tmp_path / "g.tif", cache) as source:
        assert np.array_equal(source.read_level(0), np.repeat(grey[:, :, None], 3, axis=2))


def test_striped_tiff_streams_a_strip_at_a_time(tmp_path, cache):
    image = codes(40)
    tifffile.imwrite(tmp_path / "s.tif", image, rowsperstrip=8, photometric="rgb")
    assert not is_tiled_source(tmp_path / "s.tif")  # an ordinary image for the loader
    with open_tiled(tmp_path / "s.tif", cache) as source:
        assert source.tile_size == (80, 8)
        assert [band.shape[0] for _, band in source.bands(0)] == [8] * 5
        assert np.array_equal(source.read_region(0, 1, 9, 70, 33), image[9:33, 1:70])


@pytest.mark.parametrize("layout", ["subifds", "chain"])
def test_pyramids_as_subifds_or_as_a_chain_of_directories(tmp_path, layout, cache):
    levels = halves(codes(64), 3)
    path = tmp_path / "pyramid.tif"
    with tifffile.TiffWriter(path, bigtiff=True) as tiff:
        tiff.write(levels[0], tile=(16, 16), photometric="rgb", subifds=3 if layout == "subifds" else None)
        for level in levels[1:]:
            tiff.write(level, tile=(16, 16), photometric="rgb", subfiletype=1)
    with open_tiled(path, cache) as source:
        assert source.own_pyramid and source.levels == [(128, 64), (64, 32), (32, 16), (16, 8)]
        for k, level in enumerate(levels):
            assert np.array_equal(source.read_level(k), level)
        assert np.array_equal(source.read_region(2, 3, 4, 30, 15), levels[2][4:15, 3:30])


def test_levels_built_for_a_tiff_without_a_pyramid_are_the_in_memory_mips(tmp_path, cache):
    # 96 rows: levels of 96, 48, 24, 12, 6, 3 and 1 rows, the 3 → 1 step odd (area weights, not boxes).
    for dtype in (np.uint8, np.uint16):
        image = codes(96, dtype)
        path = tmp_path / f"plain-{np.dtype(dtype).name}.tif"
        tifffile.imwrite(path, image, tile=(32, 32), photometric="rgb")
        reference = MipPyramid.adopt(image.copy(), "srgb8" if dtype == np.uint8 else "srgb16")
        with open_tiled(path, cache) as plain:
            source = with_levels(plain, BoxFilter(plain.dtypes[0], 96))
            assert (
                source.levels
                == level_sizes(192, 96)
                == [(int(w), int(h)) for w, h in zip(reference.widths, reference.heights, strict=True)]
            )
            for k in range(1, len(source.levels)):
                level = source.read_level(k)
                assert level.dtype == reference.level(k).dtype and np.array_equal(level, reference.level(k)), k
            source.close()
        assert (tmp_path / f".{path.name}.terrell-levels.tif").is_file()


def test_float_levels_are_the_float32_pyramids(tmp_path, cache):
    linear = RNG.random((64, 128, 3), dtype=np.float32) * 3.0 - 0.25  # negatives are clipped, as in memory
    path = tmp_path / "linear.tif"
    tifffile.imwrite(path, linear, tile=(16, 16), photometric="rgb")
    reference = Panorama(linear, encoding="linear", storage="float32").pyramid
    with open_tiled(path, cache) as plain:
        source = with_levels(plain, BoxFilter(np.float32, 64))
        for k in range(1, len(source.levels)):
            assert np.array_equal(source.read_level(k), reference.level(k)), k
        source.close()


def test_the_levels_cache_is_built_once_and_rebuilt_when_the_source_changes(tmp_path, cache):
    path = tmp_path / "p.tif"
    tifffile.imwrite(path, codes(32), tile=(16, 16), photometric="rgb")
    calls = []
    with open_tiled(path, cache) as plain:
        with_levels(plain, BoxFilter(np.uint8, 32), progress=lambda f, what: calls.append(f)).close()
    assert calls and calls[-1] == pytest.approx(1.0)
    built = (tmp_path / ".p.tif.terrell-levels.tif").stat().st_mtime_ns
    with open_tiled(path, cache) as plain:
        with_levels(plain, BoxFilter(np.uint8, 32), progress=lambda f, what: calls.append("again")).close()
    assert "again" not in calls and (tmp_path / ".p.tif.terrell-levels.tif").stat().st_mtime_ns == built
    second = codes(32)
    tifffile.imwrite(path, second, tile=(16, 16), photometric="rgb")
    with open_tiled(path, cache) as plain:
        source = with_levels(plain, BoxFilter(np.uint8, 32))
        assert np.array_equal(source.read_level(1), MipPyramid.adopt(second.copy(), "srgb8").level(1))
        source.close()


def test_the_cache_holds_at_most_its_bytes_and_counts_what_it_decodes(tmp_path):
    image = codes(64)
    path = tmp_path / "p.tif"
    tifffile.imwrite(path, image, tile=(16, 16), photometric="rgb")
    tile_bytes = 16 * 16 * 3
    cache = TileCache(5 * tile_bytes)
    with open_tiled(path, cache) as source:
        decoded = cache.decoded_tiles  # opening decodes one tile (the codec is there)
        for _ in range(2):
            for ty in range(4):
                for tx in range(8):
                    source.read_tile(0, tx, ty)
                    assert cache.bytes <= cache.max_bytes and len(cache) <= 5
        assert cache.decoded_tiles - decoded == 64  # 32 tiles, twice: each pass evicts the one before
        assert cache.decoded_bytes == cache.decoded_tiles * tile_bytes
        before = cache.decoded_tiles
        source.read_region(0, 0, 0, 32, 16)  # tiles (0, 0) and (1, 0), evicted long ago
        source.read_region(0, 0, 0, 32, 16)
        assert cache.decoded_tiles - before == 2 and cache.hits >= 2
        source.read_level(0)  # a whole level bypasses the cache
        assert cache.decoded_tiles - before == 2


def test_bad_tiffs_are_one_line_input_errors(tmp_path, cache):
    planes = tmp_path / "planes.tif"
    tifffile.imwrite(planes, codes(16).transpose(2, 0, 1), tile=(16, 16), photometric="rgb", planarconfig="separate")
    with pytest.raises(InputError, match="separate colour planes"):
        open_tiled(planes, cache)
    (tmp_path / "junk.tif").write_bytes(b"II*\x00" + bytes(40))
    with pytest.raises(InputError, match="not a valid TIFF"):
        open_tiled(tmp_path / "junk.tif", cache)
    with pytest.raises(InputError, match="no such file"):
        open_tiled(tmp_path / "none.tif", cache)


# --- Deep Zoom -------------------------------------------------------------------------------------


def write_dzi(folder, name, image, tile=32, overlap=1, form="png"):
    """A Deep Zoom pyramid of ``image`` (levels by OpenCV's area filter; tiles with overlap)."""
    height, width = image.shape[:2]
    top = int(np.ceil(np.log2(max(width, height))))
    (folder / f"{name}.dzi").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><Image xmlns="http://schemas.microsoft.com/deepzoom/2008" '
        f'TileSize="{tile}" Overlap="{overlap}" Format="{form}"><Size Width="{width}" Height="{height}"/></Image>'
    )
    levels = {}
    for level in range(top, -1, -1):
        scale = 2 ** (top - level)
        size = (-(-width // scale), -(-height // scale))
        data = image if level == top else cv2.resize(image, size, interpolation=cv2.INTER_AREA)
        levels[level] = data
        (folder / f"{name}_files" / str(level)).mkdir(parents=True)
        for ty in range(-(-size[1] // tile)):
            for tx in range(-(-size[0] // tile)):
                x0, y0 = max(0, tx * tile - overlap), max(0, ty * tile - overlap)
                x1, y1 = min(size[0], (tx + 1) * tile + overlap), min(size[1], (ty + 1) * tile + overlap)
                cv2.imwrite(str(folder / f"{name}_files" / str(level) / f"{tx}_{ty}.{form}"), data[y0:y1, x0:x1, ::-1])
    return levels


def test_deep_zoom_levels_and_regions_are_the_tiles_without_their_overlap(tmp_path, cache):
    image = codes(48)
    levels = write_dzi(tmp_path, "pano", image, tile=32, overlap=2)
    assert is_tiled_source(tmp_path / "pano.dzi")
    with open_tiled(tmp_path / "pano.dzi", cache) as source:
        assert source.own_pyramid and source.levels[0] == (96, 48) and source.levels[-1] == (1, 1)
        assert np.array_equal(source.read_level(0), image)
        assert np.array_equal(source.read_region(0, 30, 30, 70, 47), image[30:47, 30:70])
        assert np.array_equal(source.read_level(1), levels[6])
    assert terrell.io.images.read_image_size(tmp_path / "pano.dzi") == (96, 48)


def test_a_deep_zoom_tile_of_the_wrong_size_is_refused(tmp_path, cache):
    write_dzi(tmp_path, "pano", codes(32), tile=32, overlap=0)
    cv2.imwrite(str(tmp_path / "pano_files" / "6" / "1_0.png"), np.zeros((8, 8, 3), np.uint8))
    with open_tiled(tmp_path / "pano.dzi", cache) as source:
        with pytest.raises(InputError, match="a Deep Zoom tile of 8x8 where 32x32 belongs"):
            source.read_level(0)
    (tmp_path / "bomb.dzi").write_text(
        '<!DOCTYPE x [<!ENTITY a "aaaa">]><Image TileSize="1" Format="png"><Size Width="2" Height="1"/></Image>'
    )
    with pytest.raises(InputError, match="DOCTYPE"):
        open_tiled(tmp_path / "bomb.dzi", cache)


# --- Pannellum -----------------------------------------------------------------------------------------


def write_pannellum(folder, faces_gl, tile, levels):
    """A Pannellum multires folder (config.json and %l/%s%y_%x tiles) of six faces in terrell's order."""
    side = faces_gl[0].shape[0]
    letters = dict(zip(PANNELLUM_FACES, faces_gl, strict=True))
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"type": "multires", "multiRes": {
        "basePath": "./tiles", "path": "/%l/%s%y_%x", "extension": "png", "tileResolution": tile,
        "maxLevel": levels, "cubeResolution": side}}))  # fmt: skip
    for letter, face in letters.items():
        size = side
        for level in range(levels, 0, -1):
            data = face if size == side else cv2.resize(face, (size, size), interpolation=cv2.INTER_AREA)
            (folder / "tiles" / str(level)).mkdir(parents=True, exist_ok=True)
            for y in range(-(-size // tile)):
                for x in range(-(-size // tile)):
                    cv2.imwrite(
                        str(folder / "tiles" / str(level) / f"{letter}{y}_{x}.png"),
                        data[y * tile : (y + 1) * tile, x * tile : (x + 1) * tile, ::-1],
                    )
            size //= 2


def test_pannellum_faces_land_where_terrells_cube_faces_do(tmp_path, cache):
    # Each face painted with the colour of the direction it looks along, plus a mark in its top-left
    # quarter: the equirect made from the folder equals the one made from the faces given in terrell's
    # order (docs/design.md §2), and the marks land where terrell's convention puts them.
    side = 32
    faces = []
    for k in range(len(CUBE_FACE_ORDER)):
        face = np.full((side, side, 3), 40 * k + 20, dtype=np.uint8)
        face[:8, :8] = (255, 0, 0)
        faces.append(face)
    write_pannellum(tmp_path / "multires", faces, tile=16, levels=2)
    assert is_tiled_source(tmp_path / "multires")
    with open_tiled(tmp_path / "multires", cache) as source:
        assert source.levels == [32, 16]
        for got, face in zip(source.read_faces(0), faces, strict=True):
            assert np.array_equal(got, face)
    panorama = load_panorama(tmp_path / "multires")
    table = terrell.colour.transfer.srgb_decode_lut(8)
    expected = panorama_from_cube_faces([table[face] for face in faces], order="gl")
    assert np.array_equal(panorama.image, expected.image)
    # Ahead (posz, "f") is the panorama's centre, the zenith (posy, "u") its top row.
    centre = panorama.image[panorama.height // 2, panorama.width // 2]
    assert np.allclose(centre, table[np.full(3, 40 * 4 + 20)], atol=FLOAT32_ROUNDOFF)
    top = panorama.image[0, panorama.width // 4]
    assert np.allclose(top, table[np.full(3, 40 * 2 + 20)], atol=FLOAT32_ROUNDOFF)
    # Right (yaw +90°, posx, "r") at three quarters of the width.
    right = panorama.image[panorama.height // 2, 3 * panorama.width // 4]
    assert np.allclose(right, table[np.full(3, 20)], atol=FLOAT32_ROUNDOFF)


def test_pannellum_errors_are_one_line(tmp_path, cache):
    folder = tmp_path / "remote"
    folder.mkdir()
    (folder / "config.json").write_text(
        json.dumps(
            {
                "multiRes": {
                    "basePath": "https://example.org/x",
                    "path": "/%l/%s%y_%x",
                    "extension": "jpg",
                    "tileResolution": 512,
                    "maxLevel": 3,
                    "cubeResolution": 2048,
                }
            }
        )
    )
    with pytest.raises(InputError, match="is a URL"):
        open_tiled(folder, cache)
    (folder / "config.json").write_text("{}")
    with pytest.raises(InputError, match="not a Pannellum multires configuration"):
        open_tiled(folder, cache)


# --- the loader ------------------------------------------------------------------------------------------


def test_the_loader_holds_a_source_that_fits_and_pages_one_that_does_not(tmp_path, monkeypatch):
    image = codes(64)
    path = tmp_path / "pano.tif"
    tifffile.imwrite(path, image, tile=(16, 16), photometric="rgb")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        whole = load_panorama(path)  # fits: no warning
    assert whole.texel_format == "srgb8" and np.array_equal(whole.pyramid.level(0), image) and not whole.paged
    monkeypatch.setenv("TERRELL_TEXTURE_BUDGET", "20K")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paged = load_panorama(path)  # too large to hold: paged, at its full resolution, silently
    assert paged.paged and paged.texel_format == "srgb8" and (paged.width, paged.height) == (128, 64)
    # Not paged: the finest level that fits, said in one line.
    with pytest.warns(
        CoarserLevelWarning,
        match=r"is rendered from its level 1, 64x32: the finest whose texture \(16.0 KiB\) fits the 20.0 KiB budget",
    ):
        coarse = panorama_from_tiled(path, paged=False)
    reference = MipPyramid.adopt(image.copy(), "srgb8")
    assert coarse.texel_format == "srgb16" and np.array_equal(coarse.pyramid.level(0), reference.level(1))
    monkeypatch.setenv("TERRELL_TEXTURE_BUDGET", "1")
    with pytest.raises(InputError, match="fits the 1 bytes texture budget"):
        panorama_from_tiled(path, paged=False)


def test_a_render_from_a_tiled_source_is_the_in_memory_render(tmp_path, monkeypatch):
    image = codes(64)
    path = tmp_path / "pano.tif"
    tifffile.imwrite(path, image, tile=(16, 16), photometric="rgb", compression="zlib")
    view = dict(beta=0.6, size=(48, 32), fov_deg=100.0, look_deg=(30.0, 10.0, 0.0), effects="full")
    in_memory = terrell.render(Panorama(image), **view)
    assert np.array_equal(terrell.render(str(path), **view), in_memory)
    # Paged (too large for the texture budget): the same render, bit for bit.
    monkeypatch.setenv("TERRELL_TEXTURE_BUDGET", "20K")
    assert np.array_equal(terrell.render(str(path), **view), in_memory)
    # From a coarser level: the render of that level's codes held in memory.
    level1 = MipPyramid.adopt(image.copy(), "srgb8").level(1).copy()
    with pytest.warns(CoarserLevelWarning):
        coarse = terrell.render(panorama_from_tiled(path, paged=False), **view)
    assert np.array_equal(coarse, terrell.render(Panorama(level1), **view))


#: A paged cube map's equirect against the in-memory conversion, linear: the cache holds 16-bit sRGB
#: codes (half a code step is at most 1.9e-5 in linear light, at white), and a band's face cameras have
#: their principal points moved to its regions' corners (rounding of 1e-13 px).
CUBE_BAND_ATOL = 2e-5


def test_a_cube_map_too_large_to_hold_is_converted_once_a_band_at_a_time_and_paged(tmp_path, monkeypatch):
    faces = [
        cv2.cvtColor(cv2.imread(str(path)), cv2.COLOR_BGR2RGB)
        for path in sorted((Path(__file__).parents[1] / "data" / "cube-summit").glob("face*.jpg"))
    ]
    faces = [cv2.resize(face, (256, 256), interpolation=cv2.INTER_AREA) for face in faces]
    gl = terrell.projections.cubemap.reorder_cube_faces(faces, "pannellum")
    write_pannellum(tmp_path / "multires", gl, tile=64, levels=2)
    whole = load_panorama(tmp_path / "multires")
    assert not whole.paged and whole.height == 512
    monkeypatch.setenv("TERRELL_TEXTURE_BUDGET", "1M")
    paged = load_panorama(tmp_path / "multires")
    assert paged.paged and paged.tiled is not None and (paged.width, paged.height) == (whole.width, whole.height)
    cache = tmp_path / ".multires.terrell-equirect.tif"
    built = cache.stat().st_mtime_ns
    table = terrell.colour.transfer.srgb_decode_lut(16)
    assert np.abs(table[paged.tiled.read_level(0)] - whole.image).max() <= CUBE_BAND_ATOL
    view = dict(beta=0.8, look_deg=(100.0, 70.0, 0.0), size=(96, 54), effects="full")
    assert np.abs(terrell.render(paged, **view).astype(int) - terrell.render(whole, **view)).max() <= 1
    # Built once: the next load pages the same cache.
    assert panorama_from_file(tmp_path / "multires").paged and cache.stat().st_mtime_ns == built

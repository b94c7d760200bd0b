"""A tiled panorama's site (no browser: tests/viewer/test_viewer_tiles.py drives the page): its
description, the tiles ``terrell view`` serves (the source's tiles with their border, converted as
whole levels are), what it refuses, and ``terrell export``'s tiles.

The sources are small pyramidal TIFFs written here (2048×1024, tiles of 256): level 0 is tiled (8×4
tiles), level 1 (1024×512, :data:`~terrell.viewer.payloads.BASE_MAX_WIDTH`) is the page's base. A
panorama streamed out of core carries its source as ``panorama.tiled`` (terrell.sources); here one is
made by hand, an in-memory panorama of a coarse level with the source set on it.
"""

from __future__ import annotations

import http.client
import json
import socket
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from loopback import running
from site_files import decoded_file

import terrell
from terrell.colour.transfer import srgb_decode
from terrell.io.tiled import array_source, open_tiled, write_pyramid_tiff
from terrell.sources import BoxFilter
from terrell.viewer import site as site_module
from terrell.viewer.payloads import BASE_MAX_WIDTH, TILE_BORDER, tiled_region_bytes
from terrell.viewer.server import ViewerServer
from terrell.viewer.site import SITE_JSON, Site, export_site

SIZE = (2048, 1024)
TILE = 256
PATTERN = "data/panorama/tiles/{level}/{x}_{y}.bin"


def get(server, target: str, headers=()) -> tuple[int, http.client.HTTPMessage, bytes]:
    """(status, headers, body) of a GET of ``target`` as sent, from the server's own Host."""
    lines = [
        f"GET {target} HTTP/1.1",
        f"Host: 127.0.0.1:{server.port}",
        *(f"{k}: {v}" for k, v in headers),
        "Connection: close",
    ]
    with socket.create_connection(("127.0.0.1", server.port), timeout=60) as sock:
        sock.sendall(("\r\n".join(lines) + "\r\n\r\n").encode("latin-1"))
        response = http.client.HTTPResponse(sock, method="GET")
        response.begin()
        return response.status, response.headers, response.read()


def tiled_tiff(folder: Path, image: np.ndarray, encoding: str) -> Path:
    """``image`` written as ``terrell tile`` writes a pyramid (its level 0 and terrell's levels)."""
    path = folder / f"source-{image.dtype}.tif"
    source = array_source(path, image, encoding)
    write_pyramid_tiff(path, source, BoxFilter(image.dtype, image.shape[0]), tile=TILE)
    return path


def streamed(path: Path) -> terrell.Panorama:
    """A panorama as terrell.sources streams one: in memory at a coarse level, its source as ``tiled``."""
    source = open_tiled(path)
    panorama = terrell.Panorama(source.read_level(len(source.levels) - 3))
    panorama.tiled = source
    return panorama


@pytest.fixture(scope="module")
def sources(tmp_path_factory) -> dict[str, Path]:
    rng = np.random.default_rng(27)
    folder = tmp_path_factory.mktemp("tiled")
    height, width = SIZE[1], SIZE[0]
    return {
        "uint8": tiled_tiff(folder, rng.integers(0, 256, (height, width, 3), dtype=np.uint8), "srgb"),
        "uint16": tiled_tiff(folder, rng.integers(0, 65536, (height, width, 3), dtype=np.uint16), "srgb"),
        "float32": tiled_tiff(folder, rng.uniform(0.0, 8.0, (height, width, 3)).astype(np.float32), "linear"),
    }


@pytest.fixture(scope="module")
def server(sources):
    with running(ViewerServer(streamed(sources["uint8"]), name="tiled")) as s:
        yield s


def bordered(level: np.ndarray, x0: int, y0: int, x1: int, y1: int, border: int) -> np.ndarray:
    """Texels [y0 − b, y1 + b) × [x0 − b, x1 + b) of a whole level by fancy indexing: columns wrapped
    round the seam, rows past a pole mirrored and half a turn round (docs/design.md §2)."""
    height, width = level.shape[:2]
    rows, columns = np.arange(y0 - border, y1 + border), np.arange(x0 - border, x1 + border)
    over = (rows < 0) | (rows >= height)
    mirrored = np.where(rows < 0, -1 - rows, np.where(rows >= height, 2 * height - 1 - rows, rows))
    shifted = (columns[None, :] + np.where(over, width // 2, 0)[:, None]) % width
    return level[mirrored[:, None], shifted]


def upload(stored: np.ndarray, texel_format: str) -> np.ndarray:
    """Stored samples in the page's upload format, written out again here: 8-bit codes (16-bit ones
    rounded to 8 bits), or linear light as float16 (sRGB codes decoded by IEC 61966-2-1's curve)."""
    if texel_format == "srgb8":
        return (
            stored if stored.dtype == np.uint8 else np.rint(stored.astype(np.float64) * (255 / 65535)).astype(np.uint8)
        )
    linear = stored if stored.dtype.kind == "f" else srgb_decode(stored / float(np.iinfo(stored.dtype).max))
    return np.minimum(linear.astype(np.float32), 65504).astype("<f2")


def test_the_description_is_a_tile_set_and_a_base(server):
    status, _, body = get(server, "/" + SITE_JSON)
    assert status == 200
    entry = json.loads(body)["panorama"]
    assert (entry["name"], entry["width"], entry["height"]) == ("tiled", *SIZE)
    tiles = entry["tiles"]
    assert tiles["url"] == PATTERN and tiles["format"] == "srgb8" and tiles["border"] == TILE_BORDER
    assert tiles["encoding"] == "raw" and tiles["element_bytes"] == 1
    assert tiles["levels"] == [
        {
            "width": 2048,
            "height": 1024,
            "tile_width": 256,
            "tile_height": 256,
            "columns": 8,
            "rows": 4,
            "format": "srgb8",
        }
    ]
    # The base, the finest level at most BASE_MAX_WIDTH wide, and every coarser one, whole.
    assert entry["levels"][0]["width"] == BASE_MAX_WIDTH == 1024 and entry["levels"][-1]["width"] == 2
    assert [level["url"] for level in entry["levels"]] == [f"data/panorama/level-{k}.bin" for k in range(1, 11)]


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float32"])
def test_served_tiles_are_the_sources_with_their_border(sources, dtype):
    source = open_tiled(sources[dtype])
    with running(ViewerServer(streamed(sources[dtype]), name="tiled")) as server:
        tiles = json.loads(get(server, "/" + SITE_JSON)[2])["panorama"]["tiles"]
        texel_format = tiles["format"]
        assert texel_format == ("srgb8" if dtype == "uint8" else "rgb16f-le")
        whole = source.read_level(0)
        # Inside, at the seam (x = 0, 7) and at the poles (y = 0, 3).
        for x, y in [(3, 1), (0, 0), (7, 3), (7, 0), (0, 3)]:
            status, headers, body = get(server, "/" + PATTERN.format(level=0, x=x, y=y))
            assert status == 200 and headers["Content-Type"] == "application/octet-stream"
            expected = upload(
                bordered(whole, x * TILE, y * TILE, (x + 1) * TILE, (y + 1) * TILE, TILE_BORDER), texel_format
            )
            assert body == expected.tobytes(), (x, y)
        # The base and coarser levels: whole, in the same format.
        for k in (1, 4):
            body = get(server, f"/data/panorama/level-{k}.bin")[2]
            assert body == upload(source.read_level(k), texel_format).tobytes()


def test_a_region_reads_the_seam_and_the_poles_of_small_levels(sources):
    # The coarsest levels are smaller than a tile: their one tile's border wraps onto itself.
    source = open_tiled(sources["uint16"])
    for level in (8, 9, 10):
        width, height = source.levels[level]
        got = tiled_region_bytes(source, level, 0, 0, width, height, 1)
        assert np.array_equal(got, upload(bordered(source.read_level(level), 0, 0, width, height, 1), "rgb16f-le"))


@pytest.mark.parametrize(
    "target",
    [
        "/data/panorama/tiles/0/8_0.bin",  # past the level's columns
        "/data/panorama/tiles/0/0_4.bin",  # past its rows
        "/data/panorama/tiles/1/0_0.bin",  # the base is no tile level
        "/data/panorama/tiles/00/0_0.bin",  # one name a tile: no leading zeros
        "/data/panorama/tiles/0/01_0.bin",
        "/data/panorama/tiles/0/-1_0.bin",
        "/data/panorama/tiles/0/0_0.bin?x=1",
        "/data/panorama/tiles/0/0_0",
        "/data/panorama/tiles/0/0_0.bin/",
        "/data/panorama/tiles/0/0_0_0.bin",
        "/data/panorama/tiles/0/%30_0.bin",
        "/data/panorama/tiles/0/../0_0.bin",
        "/data/panorama/tiles/0/9999999999_0.bin",
        "/data/panorama/tiles/x/0_0.bin",
        "/data/panorama/tiles/",
        "/data/other/tiles/0/0_0.bin",
        "/data/panorama/level-0.bin",  # level 0 is tiles only
    ],
)
def test_anything_but_a_tile_of_the_set_is_not_found(server, target):
    status, _, body = get(server, target)
    assert status == 404 and body == b"not found\n"


#: Tile names the fuzzer bends: numbers of any size and sign, other separators, escapes, suffixes.
tile_names = st.tuples(
    st.sampled_from(
        ["/data/panorama/tiles/", "/data/panorama/tiles//", "/data/panorama/Tiles/", "/data/panorama/tiles/0/../"]
    ),
    st.integers(-3, 12),
    st.sampled_from(["/", "%2f", "_", "/./"]),
    st.integers(-3, 1 << 40),
    st.sampled_from(["_", "-", "_0_", "%5f"]),
    st.integers(-3, 1 << 40),
    st.sampled_from([".bin", ".BIN", ".bin%00", ".bin?", "", ".bin/x", ".png"]),
).map(lambda p: "".join(map(str, p)))


def test_fuzzed_tile_names_are_a_tile_or_nothing(server, capfd):
    # A name is a tile's exact name, answered with its very bytes, or it is nothing: 404, one line.
    @settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(target=tile_names)
    @example(target="/data/panorama/tiles/0/3_2.bin")
    @example(target="/data/panorama/tiles/0/3_2.bin?")
    def check(target: str) -> None:
        status, _, body = get(server, target)
        seen.add(status)
        plain = target.startswith("/data/panorama/tiles/") and target.count("/") == 5 and target.endswith(".bin")
        level, _, name = target[len("/data/panorama/tiles/") :].partition("/")
        x, _, y = name.removesuffix(".bin").partition("_")
        if status == 200:
            assert plain and level == "0" and 0 <= int(x) < 8 and 0 <= int(y) < 4 and len(body) == 258 * 258 * 3, target
            assert body == get(server, f"/data/panorama/tiles/0/{int(x)}_{int(y)}.bin")[2]
        else:
            assert status == 404 and body == b"not found\n", (target, status, body)

    seen: set[int] = set()
    check()
    assert seen == {200, 404} and capfd.readouterr().err == ""


def test_an_ordinary_panorama_has_no_tiles(sources):
    panorama = terrell.Panorama(open_tiled(sources["uint8"]).read_level(3))
    with running(ViewerServer(panorama, name="in memory")) as server:
        entry = json.loads(get(server, "/" + SITE_JSON)[2])["panorama"]
        assert "tiles" not in entry and entry["width"] == 256
        assert get(server, "/data/panorama/tiles/0/0_0.bin")[0] == 404


def test_a_source_no_wider_than_the_base_is_its_own_base(tmp_path):
    path = tiled_tiff(tmp_path, np.random.default_rng(2).integers(0, 256, (512, 1024, 3), dtype=np.uint8), "srgb")
    site = Site(streamed(path), name="small")
    entry = site.description()["panorama"]
    assert "tiles" not in entry and (entry["width"], entry["levels"][0]["width"], len(entry["levels"])) == (
        1024,
        1024,
        10,
    )
    assert site.data_file("data/panorama/level-0.bin") == open_tiled(path).read_level(0).tobytes()


def test_other_sites_pages_cannot_fetch_tiles(server):
    status, _, _ = get(server, "/data/panorama/tiles/0/0_0.bin", headers=[("Sec-Fetch-Site", "cross-site")])
    assert status == 403


def test_an_export_writes_every_tile(sources, tmp_path, monkeypatch):
    # No colour tables (they take 20 s and are tested in test_site.py): the panorama's files only.
    monkeypatch.setattr(site_module, "SPECTRA", ())
    source = open_tiled(sources["uint16"])
    site = Site(streamed(sources["uint16"]), name="tiled", encoding="shuffle-gzip")
    told = []
    sizes = export_site(site, tmp_path / "site", progress=told.append)
    tiles = [f"data/panorama/tiles/0/{x}_{y}.bin" for y in range(4) for x in range(8)]
    assert set(tiles) <= set(sizes) and not any(p.startswith("data/panorama/level-0") for p in sizes)
    assert all(any(p in line for line in told) for p in tiles)
    entry = json.loads((tmp_path / "site" / SITE_JSON).read_text())["panorama"]["tiles"]
    assert entry["encoding"] == "shuffle-gzip" and entry["element_bytes"] == 2
    whole = source.read_level(0)
    for x, y in [(0, 0), (5, 2)]:
        stored = (tmp_path / "site" / PATTERN.format(level=0, x=x, y=y)).read_bytes()
        expected = upload(bordered(whole, x * TILE, y * TILE, (x + 1) * TILE, (y + 1) * TILE, TILE_BORDER), "rgb16f-le")
        assert decoded_file(stored, entry) == expected.tobytes()


def test_terrell_export_says_it_writes_every_tile(sources, tmp_path, monkeypatch, capsys):
    from terrell.cli import export as export_module

    monkeypatch.setattr(site_module, "SPECTRA", ())
    monkeypatch.setattr(export_module, "panorama_from_file", streamed)  # the loader once it streams (issue 27)
    assert export_module.run_export(sources["uint8"], tmp_path / "site", defaults={}) == 0
    out = capsys.readouterr().out
    assert "is tiled: writing every one of its 32 tiles" in out
    assert any(line.split()[:2] == ["panorama", "tiles"] for line in out.splitlines())
    assert len(list((tmp_path / "site" / "data/panorama/tiles/0").iterdir())) == 32

"""The viewer's site as ``terrell export`` writes it (no browser: tests/viewer/test_viewer_static.py opens
it): the files it holds, that they are the server's files compressed, that an export is the same bytes
each time, that it never replaces a folder holding anything else, and the command line."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from site_files import decoded_file

import terrell
from terrell.cli.main import main
from terrell.errors import OutputError
from terrell.viewer.site import CONTENT_SECURITY_POLICY, SITE_JSON, STATIC_DIR, Site, encode_file, export_site


@pytest.fixture(scope="module")
def small_png(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("png") / "tiny.png"
    assert cv2.imwrite(str(path), np.random.default_rng(4).integers(0, 256, (16, 32, 3), dtype=np.uint8))
    return path


@pytest.fixture(scope="module")
def exported(tmp_path_factory, small_png) -> tuple[Path, dict[str, int]]:
    folder = tmp_path_factory.mktemp("export") / "site"
    site = Site(
        terrell.load_panorama(small_png),
        name="tiny.png",
        source=small_png,
        defaults={"beta": "0.9"},
        encoding="shuffle-gzip",
    )
    return folder, export_site(site, folder)


def test_the_site_holds_the_page_its_data_and_nothing_else(exported, small_png):
    folder, sizes = exported
    files = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    assert files == sorted(sizes) and all((folder / f).stat().st_size == n for f, n in sizes.items())
    # The page and every static file of the package, terrell's options, and the data.
    static = sorted(
        p.relative_to(STATIC_DIR).as_posix() for p in STATIC_DIR.rglob("*") if p.is_file() and p.name != "index.html"
    )
    assert "index.html" in files and all(f"static/{rel}" in files for rel in static) and "static/options.js" in files
    description = json.loads((folder / SITE_JSON).read_text())
    assert description["defaults"] == {"beta": "0.9"} and description["upload"] is None
    # The PNG as it was given; every data file the description names is there, and no other.
    assert (folder / "data/panorama.png").read_bytes() == small_png.read_bytes()
    named = {
        description["panorama"]["image"]["url"],
        description["sky"]["description"],
        description["sky"]["file"]["url"],
    }
    for model in description["tables"].values():
        named |= {model["file"]["url"]} if model.get("file") else set()
        named |= {chunk["url"] for chunk in (model["log_table"] or {"chunks": []})["chunks"]}
    assert {f for f in files if f.startswith("data/") and f != SITE_JSON} == named
    assert (folder / "index.html").read_text(encoding="utf-8").count(CONTENT_SECURITY_POLICY) == 1


def test_its_files_are_the_servers_compressed(exported, small_png):
    # Inflated, each data file is byte for byte the server's (which sends them raw).
    folder, _ = exported
    raw = Site(terrell.load_panorama(small_png), name="tiny.png", source=small_png, defaults={"beta": "0.9"})
    description = json.loads((folder / SITE_JSON).read_text())
    entries = {description["sky"]["file"]["url"]: description["sky"]["file"]}
    for model in description["tables"].values():
        if model.get("file"):
            entries[model["file"]["url"]] = model["file"]
        for chunk in (model["log_table"] or {"chunks": []})["chunks"]:
            entries[chunk["url"]] = chunk
    for url, entry in entries.items():
        stored = (folder / url).read_bytes()
        assert entry["encoding"] == "shuffle-gzip" and stored[:2] == b"\x1f\x8b", url
        assert decoded_file(stored, entry) == raw.data_file(url), url
    # The compression is worth its code: the sigmoid's tables a half smaller.
    sigmoid = [entries[c["url"]] for c in description["tables"]["sigmoid"]["log_table"]["chunks"]]
    stored = sum((folder / e["url"]).stat().st_size for e in sigmoid)
    assert stored < 0.6 * sum(len(raw.data_file(e["url"])) for e in sigmoid)


def test_an_export_is_the_same_bytes_each_time(exported, small_png, tmp_path):
    folder, sizes = exported
    again = tmp_path / "again"
    export_site(
        Site(
            terrell.load_panorama(small_png),
            name="tiny.png",
            source=small_png,
            defaults={"beta": "0.9"},
            encoding="shuffle-gzip",
        ),
        again,
    )
    for path in sizes:
        assert (again / path).read_bytes() == (folder / path).read_bytes(), path


@settings(max_examples=50, deadline=None)
@given(data=st.binary(max_size=4096).map(lambda b: b[: len(b) - len(b) % 4]))
def test_the_encoding_round_trips(data):
    assert decoded_file(encode_file(data, "shuffle-gzip", 4), {"encoding": "shuffle-gzip", "element_bytes": 4}) == data
    assert encode_file(data, "raw", 4) == data


def test_it_never_replaces_a_folder_of_other_files(small_png, tmp_path):
    site = Site(terrell.load_panorama(small_png), name="tiny.png", source=small_png)
    mine = tmp_path / "photos"
    mine.mkdir()
    (mine / "holiday.jpg").write_bytes(b"precious")
    with pytest.raises(OutputError, match="holding other files"):
        export_site(site, mine)
    assert [p.name for p in mine.iterdir()] == ["holiday.jpg"] and (mine / "holiday.jpg").read_bytes() == b"precious"
    file = tmp_path / "a-file"
    file.write_text("x")
    with pytest.raises(OutputError, match="not a directory"):
        export_site(site, file)
    with pytest.raises(OutputError, match="does not exist"):
        export_site(site, tmp_path / "missing" / "site")
    # Nothing half-written is left beside them.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file", "photos"]


def test_a_site_written_before_is_replaced_whole(small_png, tmp_path, monkeypatch):
    folder = tmp_path / "site"
    site = Site(terrell.load_panorama(small_png), name="tiny.png", source=small_png)
    export_site(site, folder)
    (folder / "data" / "stale.bin").write_bytes(b"from an older export")
    export_site(site, folder)
    assert not (folder / "data" / "stale.bin").exists() and (folder / SITE_JSON).is_file()
    # A failure while writing leaves the old site as it was, and no temporary folder.
    before = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*"))

    def broken(self, path):
        raise OSError("disk full")

    monkeypatch.setattr(Site, "data_file", broken)
    with pytest.raises(OSError, match="disk full"):
        export_site(site, folder)
    assert sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*")) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["site"]


def test_the_command_line(small_png, tmp_path, capsys):
    out = tmp_path / "flight"
    assert (
        main(
            [
                "export",
                str(small_png),
                "-o",
                str(out),
                "--beta",
                "0.95",
                "--stars",
                "5",
                "--cmb",
                "--look=-30,2,0",
                "--spectrum",
                "sigmoid",
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "tables sigmoid" in text and "panorama" in text and "total" in text and "http.server" in text
    assert json.loads((out / SITE_JSON).read_text())["defaults"] == {
        "beta": "0.95", "look": "-30.0,2.0,0.0", "spectrum": "sigmoid", "stars": "5.0", "cmb": "1",
    }  # fmt: skip
    # Bad input: one line on stderr, a non-zero status, nothing written.
    for argv in (["export", str(tmp_path / "missing.jpg"), "-o", str(tmp_path / "x")], ["export", "-o", str(small_png)],
                 ["export", "--beta", "1.5", "-o", str(tmp_path / "y")]):  # fmt: skip
        assert main(argv) != 0
        err = capsys.readouterr().err
        assert len(err.splitlines()) == 1 and err.startswith("terrell: error: "), err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()

"""``terrell export``: the viewer and a panorama as a static site (:mod:`terrell.viewer.site`).

The folder holds the page, the panorama (a JPEG or PNG as it was given, anything else as its mip
levels), the colour tables of every spectral model over every speed the slider reaches, and the sky.
Its ``.bin`` files are stored compressed (``shuffle-gzip``), and an export is the same bytes each time.
A tiled panorama (a gigapixel one, read out of core) is written as its small base and every tile of
its finer levels, which the page fetches as its view needs them: the folder is about as large as the
panorama's pyramid.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from terrell.cli.progress import heartbeat
from terrell.sources import bundled_panorama_path, panorama_from_file
from terrell.viewer.site import Site, export_site

__all__ = ["run_export", "size_table"]

#: How to look at the folder on this machine (a module script and fetch() need http, not file://).
_OPEN_HINT = "python3 -m http.server --bind 127.0.0.1 --directory {directory} 8000   # then open http://127.0.0.1:8000/"


def run_export(panorama: str | os.PathLike[str] | None, output: Path, *, defaults: Mapping[str, str]) -> int:
    """Export ``panorama`` (default: the bundled summit) into the folder ``output`` with the page's
    initial state ``defaults``; prints what was written and how to open it. Returns 0."""
    source = Path(panorama) if panorama is not None else bundled_panorama_path()
    print(f"exporting {source.name} as a static site into {output}", flush=True)
    with heartbeat() as beat:
        beat.step(f"reading {source.name}")
        pano = panorama_from_file(source)
        site = Site(pano, name=source.name, source=source, defaults=defaults, encoding="shuffle-gzip")
        tiles = sum(1 for path in site.data_paths() if _part(path) == "panorama tiles")
        if tiles:
            print(
                f"{source.name} is tiled: writing every one of its {tiles} tiles "
                "(the site is about as large as its pyramid)",
                flush=True,
            )
        beat.step("writing the site", "the colour tables of every spectral model take about 20 s")
        sizes = export_site(site, output, progress=lambda what: beat.step(what, _note(what, tiles)))
    for line in size_table(sizes, source):
        print(line)
    print(f"wrote {output} ({len(sizes)} files). To open it here:")
    print("  " + _OPEN_HINT.format(directory=output))
    print("or copy the folder to any static web host (GitHub Pages, S3, a web server) and open its index.html there.")
    return 0


def size_table(sizes: Mapping[str, int], source: Path | None = None) -> list[str]:
    """A site's weight by part (panorama, colour tables by model, sky, page), as text lines; with
    ``source``, the panorama file's own size and the goal's ratio (site / (panorama file + tables))."""
    parts: dict[str, int] = {}
    for path, size in sizes.items():
        parts[_part(path)] = parts.get(_part(path), 0) + size
    total = sum(parts.values())
    width = max(len(name) for name in parts)
    lines = [f"  {name:<{width}}  {size / 1e6:8.2f} MB" for name, size in sorted(parts.items(), key=lambda kv: -kv[1])]
    lines.append(f"  {'total':<{width}}  {total / 1e6:8.2f} MB")
    if source is not None and source.is_file():
        tables = sum(size for name, size in parts.items() if name.startswith("tables"))
        file_size = source.stat().st_size
        lines.append(
            f"  (the panorama file is {file_size / 1e6:.2f} MB; "
            f"site / (file + tables) = {total / (file_size + tables):.2f})"
        )
    return lines


def _note(what: str, tiles: int) -> str:
    """The heartbeat's note while ``what`` (export_site's progress line) is written."""
    if "/tiles/" in what:
        return f"{tiles} tiles, the whole pyramid"
    return "the colour tables take about 20 s in all"


def _part(path: str) -> str:
    """Which part of a site a file belongs to: "panorama", "panorama tiles", "tables <model>", "sky"
    or "page"."""
    if path.startswith("data/panorama/tiles/"):
        return "panorama tiles"
    if path.startswith("data/panorama"):
        return "panorama"
    if path.startswith("data/tables/"):
        model = path[len("data/tables/") :].split("/")[0].removesuffix(".bin")
        return f"tables {model}"
    if path.startswith("data/sky"):
        return "sky"
    return "page"  # index.html, static/…, data/site.json

"""Gigapixel panoramas: whole-process peak memory and time of ``terrell tile`` against loading the same
panorama into memory (docs/design.md §7: side by side, ratios, whole-process peak RSS).

The script writes a synthetic 8-bit panorama (default 16384×8192, a smooth field plus noise so that
Deflate has something to do) as a tiled TIFF without a pyramid in a temporary folder, a row of tiles
at a time, then runs each case in a fresh interpreter, ``--runs`` times, and reports the medians:

- ``import``: ``python -c "import terrell.sources"`` (the floor every case stands on);
- ``load``: ``load_panorama`` of the tiled TIFF (level 0 held whole with its mips, as a render does);
- ``tile``: ``terrell tile IN -o OUT.tif`` (streams rows of tiles; terrell's levels; Deflate);
- ``levels``: building the levels cache alone (what a render under a smaller texture budget does once).

Peak RSS is the child's ``ru_maxrss`` (os.wait4). Usage: ``python benchmarks/bench_tiled.py [--height 8192]
[--runs 3]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import tifffile

TILE = 512


def write_source(path: Path, height: int) -> None:
    """A tiled 8-bit RGB TIFF of height × 2·height, generated a row of tiles at a time."""
    width = 2 * height
    rng = np.random.default_rng(0)
    x = np.linspace(0.0, 12.0 * np.pi, width, dtype=np.float32)

    def tiles():
        for top in range(0, height, TILE):
            y = np.linspace(top / height, (top + TILE) / height, TILE, dtype=np.float32)[:, None] * 6.0 * np.pi
            field = 0.5 + 0.25 * np.sin(x[None, :] + y) * np.cos(0.37 * x[None, :] - y)
            band = np.empty((TILE, width, 3), dtype=np.uint8)
            for c in range(3):
                band[:, :, c] = np.clip((field * (0.8 + 0.1 * c)) * 255 + rng.normal(0, 6, field.shape), 0, 255)
            for left in range(0, width, TILE):
                yield band[:, left : left + TILE]

    tifffile.imwrite(path, tiles(), shape=(height, width, 3), dtype=np.uint8, tile=(TILE, TILE), photometric="rgb",
                     compression="zlib", compressionargs={"level": 1}, bigtiff=True, metadata=None)  # fmt: skip


def run(arguments: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(seconds, peak RSS in MiB) of one child process."""
    start = time.perf_counter()
    child = subprocess.Popen(arguments, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    elapsed = time.perf_counter() - start
    stderr = child.stderr.read().decode() if child.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(arguments)} failed: {stderr.strip()}")
    return elapsed, usage.ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--height", type=int, default=8192)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    python = sys.executable
    with tempfile.TemporaryDirectory(prefix="bench-tiled-") as folder:
        source = Path(folder) / "pano.tif"
        started = time.perf_counter()
        write_source(source, args.height)
        print(f"source: {2 * args.height}x{args.height} tiled TIFF, {source.stat().st_size / 2**20:.0f} MiB on disk "
              f"(written in {time.perf_counter() - started:.1f} s)")  # fmt: skip
        env = dict(os.environ, TERRELL_PROGRESS="0")
        cases = {
            "import": [python, "-c", "import terrell.sources"],
            "load": [python, "-c", f"from terrell.sources import load_panorama; load_panorama({str(source)!r})"],
            "tile": [python, "-m", "terrell", "tile", str(source), "-o", str(Path(folder) / "out.tif"), "--force"],
            "levels": [python, "-c", "import numpy as np; from terrell.io.tiled import open_tiled, with_levels; "
                       "from terrell.sources import BoxFilter; "
                       f"s = open_tiled({str(source)!r}); with_levels(s, BoxFilter(np.uint8, {args.height})).close()"],
        }  # fmt: skip
        results: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
        for _ in range(args.runs):  # interleaved rounds: a busy spell slows every case alike
            for name, command in cases.items():
                (Path(folder) / f".{source.name}.terrell-levels.tif").unlink(missing_ok=True)
                results[name].append(run(command, env))
        medians = {
            name: (statistics.median(t for t, _ in rows), statistics.median(m for _, m in rows))
            for name, rows in results.items()
        }
        load_time, load_rss = medians["load"]
        print("\n| case | time (s) | peak RSS (MiB) | time / load | peak RSS / load |")
        print("| --- | ---: | ---: | ---: | ---: |")
        for name, (seconds, rss) in medians.items():
            print(f"| {name} | {seconds:.2f} | {rss:.0f} | {seconds / load_time:.2f} | {rss / load_rss:.2f} |")
        raw = 2 * args.height * args.height * 3 / 2**20
        print(f"\nlevel 0 decoded: {raw:.0f} MiB; runs: {args.runs} (medians)")


if __name__ == "__main__":
    main()

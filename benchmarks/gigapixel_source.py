"""A synthetic gigapixel panorama for the out-of-core benchmark and the README's rear-view pictures.

No panorama of more than 6000 px across ships with terrell or its shared data, so this one is made:
the bundled summit photograph (src/terrell/data, 4096×2048) enlarged 16× by bilinear interpolation
(65536×32768 by default: smooth, no detail finer than the photo's), with a resolution chart drawn at
the full resolution around the direction straight behind a camera that looks ahead (+z, docs/design.md
§1) — where a view looking back at β = 0.99 magnifies the panorama 14×, and where only a source of
this size has the detail such a view asks for: lines of text from 6 to 48 px high, line pairs 1 to 8
px wide, a Siemens star of 180 spokes. It is written as ``terrell tile`` writes any panorama (a
pyramidal tiled BigTIFF of terrell's levels, tiles of 512, Deflate), a row of tiles at a time: about
2 min and 3 GiB of disk on 2 cores at 65536×32768, 0.3 GiB of memory.

Usage: ``python benchmarks/gigapixel_source.py OUT.tif [--height 32768]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from terrell.io.tiled import TileCache, TiledSource, write_pyramid_tiff
from terrell.projections.camera import forward_vector
from terrell.projections.equirect import direction_to_equirect
from terrell.sources import BoxFilter, bundled_panorama_path

__all__ = ["write_gigapixel", "chart_centre"]

#: Rows made at a time (a row of 512-px tiles).
_ROWS = 512
#: The panorama height the chart is drawn for (65536×32768: a texel is 1/182°).
_CHART_HEIGHT = 32768


def chart_centre(height: int) -> tuple[float, float]:
    """Level-0 texel coordinates (u, v) of the direction straight behind (look yaw 180°)."""
    direction = np.asarray(forward_vector(math.pi, 0.0), dtype=np.float64)
    u, v = direction_to_equirect(direction[None, :], 2 * height, height)
    return float(np.ravel(u)[0]), float(np.ravel(v)[0])


class _Synthetic(TiledSource):
    """The synthetic panorama as a source of bands of rows (made when asked for, never held whole)."""

    def __init__(self, height: int) -> None:
        super().__init__(TileCache(0))
        self.path = Path(f"synthetic-{2 * height}x{height}")
        self.levels, self.tile_sizes = [(2 * height, height)], [(2 * height, _ROWS)]
        self.dtypes, self.encoding, self.own_pyramid = [np.dtype(np.uint8)], "srgb", False
        self._photo = cv2.cvtColor(cv2.imread(str(bundled_panorama_path())), cv2.COLOR_BGR2RGB)
        self._scale = height // self._photo.shape[0]
        self._chart = _chart(height)

    def _decode_tile(self, level: int, tx: int, ty: int) -> np.ndarray:
        width, height = self.levels[0]
        scale, photo = self._scale, self._photo
        top, bottom = ty * _ROWS, min(height, (ty + 1) * _ROWS)
        # The photo's rows these rows interpolate, one more each side; bilinear at an integer scale is
        # the same for a crop of rows as for the whole (the crop starts on a source row).
        first = max(0, top // scale - 1)
        last = min(photo.shape[0], -(-bottom // scale) + 1)
        band = cv2.resize(photo[first:last], (width, (last - first) * scale), interpolation=cv2.INTER_LINEAR)
        band = np.ascontiguousarray(band[top - first * scale : bottom - first * scale])
        (x0, y0), chart = self._chart
        rows = slice(max(top, y0), min(bottom, y0 + chart.shape[0]))
        if rows.start < rows.stop:
            # Its columns wrap round the seam (straight behind is longitude ±180°, the seam itself).
            columns = np.arange(x0, x0 + chart.shape[1]) % width
            band[rows.start - top : rows.stop - top, columns] = chart[rows.start - y0 : rows.stop - y0]
        return band


def _chart(height: int) -> tuple[tuple[int, int], np.ndarray]:
    """The resolution chart (its top-left texel, which may lie left of the seam, and its codes), 7° × 5°
    of the sphere centred straight behind: drawn for a panorama of :data:`_CHART_HEIGHT` rows and
    area-averaged to a smaller one (the same chart, less of its detail kept)."""
    full = _CHART_HEIGHT
    side_x, side_y = int(2 * full * 7.0 / 360.0), int(full * 5.0 / 180.0)
    chart = np.full((side_y, side_x, 3), 235, dtype=np.uint8)
    # A Siemens star right of centre: spokes narrow to a texel and below towards its middle.
    radius = min(side_x, side_y) // 5
    cx, cy = side_x // 2 + side_x // 4, side_y // 2
    yy, xx = np.mgrid[-radius:radius, -radius:radius]
    spokes = (np.floor(np.arctan2(yy, xx) / (2 * math.pi) * 180.0) % 2 == 0) & (xx * xx + yy * yy < radius * radius)
    chart[cy - radius : cy + radius, cx - radius : cx + radius][spokes] = (20, 20, 20)
    # Text from 48 px high down to 6 at the left, line pairs 8 px wide down to 1 below it.
    y = 40
    for size in (48, 32, 24, 16, 12, 8, 6):
        scale = size / 22.0
        cv2.putText(chart, f"{size} px: terrell {2 * full}", (40, y + size), cv2.FONT_HERSHEY_SIMPLEX, scale,
                    (200, 30, 30), max(1, round(scale * 1.5)), cv2.LINE_AA)  # fmt: skip
        y += int(size * 1.8) + 8
    y = side_y - 200
    x = 40
    for pair in (8, 6, 4, 3, 2, 1):
        for k in range(10):
            chart[y : y + 80, x + 2 * k * pair : x + (2 * k + 1) * pair] = (10, 10, 90)
            chart[y + 100 + 2 * k * pair : y + 100 + (2 * k + 1) * pair, x : x + 20 * pair] = (10, 90, 10)
        x += 20 * pair + 60
    if height != full:
        chart = cv2.resize(
            chart, (max(1, side_x * height // full), max(1, side_y * height // full)), interpolation=cv2.INTER_AREA
        )
    u, v = chart_centre(height)
    return (int(u) - chart.shape[1] // 2, int(v) - chart.shape[0] // 2), chart


def write_gigapixel(path: str | Path, height: int = 32768) -> None:
    """Write the synthetic panorama of ``height`` rows (2·height across) to ``path`` (module docstring)."""
    source = _Synthetic(height)
    started = time.perf_counter()
    last = [0.0]

    def progress(fraction: float, what: str) -> None:
        now = time.perf_counter()
        if now - last[0] >= 2.0 or fraction >= 1.0:
            last[0] = now
            print(f"\r{what}: {100 * fraction:5.1f} % ({now - started:.0f} s)", end="", file=sys.stderr, flush=True)

    write_pyramid_tiff(path, source, BoxFilter(np.uint8, height), tile=512, progress=progress)
    print(file=sys.stderr)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--height", type=int, default=32768)
    args = parser.parse_args()
    write_gigapixel(args.out, args.height)


if __name__ == "__main__":
    main()

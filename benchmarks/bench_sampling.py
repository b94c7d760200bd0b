"""Benchmark: what the magnification filters cost — bilinear, anisotropic, bicubic and lanczos on the
bundled summit (4096×2048) rendered 1920×1080, looking back at β = 0.99 (at the tree line, the view
magnified ~14×: every footprint is under a texel, so bicubic and lanczos take their 4×4 and 6×6 taps
there), and looking ahead at β = 0.99 (the centre minified, where they are anisotropic bit for bit;
the edges, ~90° from the motion where D ≈ γ ≈ 7, magnified as well).

Run by hand (``python benchmarks/bench_sampling.py``), not in the tests. One process calls every
filter in turn, round after round (docs/design.md §7: on a shared machine a busy spell then slows
them all alike), after one warm-up call each (the compile); it prints, per view, each filter's
median time and the median over rounds of its ratio to ``anisotropic`` and to ``bilinear`` in the
same round, as a Markdown table. ``--repeat`` sets the rounds, ``--size`` the output.

``--pictures DIR`` instead writes the README's comparison: a 640×360 crop of the rear view at
1920×1080, bilinear and lanczos (``DIR/magnified-bilinear.png``, ``DIR/magnified-lanczos.png``).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

import terrell

FILTERS = ("bilinear", "anisotropic", "bicubic", "lanczos")
#: Looking back at the tree line (yaw −10°, pitch 12°) while moving away from it.
BEHIND = dict(beta=0.99, look_deg=(-10.0, 12.0, 0.0), heading_deg=(170.0, -12.0))
VIEWS = {
    "behind, β = 0.99 (magnified)": BEHIND,
    "ahead, β = 0.99 (centre minified)": dict(beta=0.99),
}
#: The pictures' crop of the 1920×1080 rear view (rows, columns): a tree's edge against the sky.
CROP = (slice(160, 520), slice(1220, 1860))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="rounds (default 7)")
    parser.add_argument("--size", default="1920x1080", help="output WxH (default 1920x1080)")
    parser.add_argument(
        "--pictures", type=Path, metavar="DIR", help="write the README's bilinear/lanczos crops to DIR instead"
    )
    args = parser.parse_args()
    size = tuple(int(s) for s in args.size.lower().split("x"))
    panorama = terrell.load_panorama(terrell.bundled_panorama_path())
    if args.pictures:
        for f in ("bilinear", "lanczos"):
            image = terrell.render(panorama, size=(1920, 1080), sampling=f, **BEHIND)[CROP]
            path = args.pictures / f"magnified-{f}.png"
            cv2.imwrite(str(path), np.ascontiguousarray(image[:, :, ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 9])
            print(f"wrote {path} ({path.stat().st_size // 1024} KiB)")
        return 0
    print(
        f"terrell {terrell.__version__}, {platform.machine()} {os.cpu_count()} cores, "
        f"{size[0]}×{size[1]} from the 4096×2048 summit, {args.repeat} interleaved rounds\n"
    )
    print("| view | filter | median ms | × anisotropic (median of rounds) | × bilinear |")
    print("| --- | --- | ---: | ---: | ---: |")
    for name, view in VIEWS.items():
        images = {f: terrell.render(panorama, size=size, sampling=f, **view) for f in FILTERS}  # warm-up (compile)
        times: dict[str, list[float]] = {f: [] for f in FILTERS}
        for _ in range(args.repeat):
            for f in FILTERS:
                start = time.perf_counter()
                terrell.render(panorama, size=size, sampling=f, **view)
                times[f].append(time.perf_counter() - start)
        for f in FILTERS:
            to_aniso = statistics.median(t / a for t, a in zip(times[f], times["anisotropic"], strict=True))
            to_bilinear = statistics.median(t / b for t, b in zip(times[f], times["bilinear"], strict=True))
            print(f"| {name} | {f} | {1e3 * statistics.median(times[f]):.0f} | {to_aniso:.2f} | {to_bilinear:.2f} |")
        changed = {
            f: float(np.mean(np.any(images[f] != images["anisotropic"], axis=-1))) for f in ("bicubic", "lanczos")
        }
        print(
            f"| {name} | pixels that differ from anisotropic | "
            f"| bicubic {100 * changed['bicubic']:.1f} %, lanczos {100 * changed['lanczos']:.1f} % | |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: frames per second of a 1920×1080 full-colour film, and what encoding and I/O add.

Run by hand (``python benchmarks/bench_movie.py [--frames N]``), not in the tests. On the bundled
summit panorama, a flight accelerating from rest (full colour, fixed exposure):

* pure render: :func:`terrell.render` of every frame's view into memory, nothing written;
* ``terrell movie`` to PNG frames (atomic writes, sidecar, resume state);
* ``terrell movie`` to MP4 (the PNG frames cached losslessly, then H.264 through imageio-ffmpeg).

The issue's target: encoding and I/O add ≤ 20 % to the pure render time. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import terrell
from terrell.film import load_scene
from terrell.film.movie import plan_frames, render_movie

WIDTH, HEIGHT = 1920, 1080


class _Quiet:
    def write(self, text):
        return len(text)

    def flush(self):
        pass


def _scene(folder: Path, frames: int, output: str) -> Path:
    path = folder / f"bench-{output.replace('%', '').replace('/', '-')}.toml"
    path.write_text(
        f"""
[source]
panorama = "{terrell.bundled_panorama_path()}"
[motion]
kind = "accelerate"
reach_beta = 0.99
in_proper_time_s = {frames / 30:.6f}
[camera]
size = [{WIDTH}, {HEIGHT}]
[colour]
effects = "full"
exposure_ev = -2.0
tonemap = "aces"
[film]
duration_s = {frames / 30:.6f}
fps = 30
[output]
path = "{output}"
""",
        encoding="utf-8",
    )
    return path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        scene_path = _scene(folder, args.frames, "pure.mp4")
        scene = load_scene(scene_path)
        panorama = terrell.load_panorama(terrell.bundled_panorama_path())
        plans = plan_frames(scene)
        # Warm-up: compile caches and the colour tables of the speeds the flight reaches.
        terrell.render(panorama, beta=plans[-1].velocity, size=(64, 36), effects="full")
        start = time.perf_counter()
        for plan in plans:
            terrell.render(
                panorama,
                beta=plan.velocity,
                look_deg=plan.look_deg,
                size=(WIDTH, HEIGHT),
                effects="full",
                exposure_ev=-2.0,
                tonemap="aces",
            )
        pure = time.perf_counter() - start
        results = {"pure render (in memory)": pure}
        for label, output in (
            ("terrell movie → PNG frames", "png/f-%05d.png"),
            ("terrell movie → MP4 (H.264)", "film.mp4"),
        ):
            path = _scene(folder, args.frames, output)
            start = time.perf_counter()
            render_movie(path, progress=_Quiet())
            results[label] = time.perf_counter() - start
    print(f"{args.frames} frames of {WIDTH}×{HEIGHT}, full colour, β from 0 to {plans[-1].beta:.3f}")
    print("| case | total (s) | frames/s | × pure render |")
    print("| --- | ---: | ---: | ---: |")
    for label, seconds in results.items():
        print(f"| {label} | {seconds:.1f} | {args.frames / seconds:.2f} | {seconds / pure:.2f}× |")
    return 0 if math.isfinite(pure) else 1


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: a film in-process against the same film on a local Dask cluster (terrell.film.farm).

Run by hand (``python benchmarks/bench_farm.py``), not in the tests. In one run, on the same machine
and the same scene (the bundled summit panorama, ``--frames`` frames at 1920×1080 in full colour, a
PNG sequence), it times the whole ``render_movie`` call:

* in-process (numba's threads: ``NUMBA_NUM_THREADS``, every core by default);
* ``--workers 2`` with one render thread each (two frames at a time);
* ``--workers 1`` with two render threads (one frame at a time, as in-process: the difference is the
  farm's own cost — warm-up, tasks, hashing the files, the client's state file).

Each case renders two films, of a third of ``--frames`` and of ``--frames``: their time difference is
the steady cost per frame, and the rest the one-off start (loading the panorama; on a farm each
worker's warm-up too: loading it and numba's cache). The clusters are started before (their start is
printed apart).
Every farm run's frames are checked to be byte-identical to the in-process ones. Then, from the
measured per-frame cost and the bytes that cross the network per frame (the task out, the frame
written to the shared folder, the reply back), the throughput expected on k machines of this kind:
k × the one-machine rate until the shared folder's bandwidth (``--storage-mb-s``, 110 MB/s for one
gigabit NFS server) caps it. Prints Markdown tables.
"""

from __future__ import annotations

import argparse
import io
import os
import pickle
import shutil
import sys
import tempfile
import time
from pathlib import Path

import terrell
from terrell.film import farm, load_scene
from terrell.film.frames import frame_view
from terrell.film.movie import plan_frames, render_movie
from terrell.render import View

WIDTH, HEIGHT = 1920, 1080


def _scene(folder: Path, frames: int) -> Path:
    path = folder / "scene.toml"
    path.write_text(
        f"""
[source]
panorama = "{terrell.bundled_panorama_path()}"
[motion]
kind = "accelerate"
proper_acceleration_m_s2 = 3.0e8
[camera]
size = [{WIDTH}, {HEIGHT}]
[colour]
effects = "full"
exposure_ev = -1.0
[film]
duration_s = {frames / 8}
fps = 8
[output]
path = "{folder / "frames" / "f-%04d.png"}"
""",
        encoding="utf-8",
    )
    return path


def _frames(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "frames").glob("f-*.png"))}


def _timed(scene: Path, client=None) -> float:
    start = time.perf_counter()
    render_movie(scene, progress=io.StringIO(), client=client)
    return time.perf_counter() - start


def _costs(root: Path, name: str, frames: tuple[int, int], client=None) -> tuple[float, float, dict[str, bytes]]:
    """(seconds per frame, one-off seconds) of a film: two films of different lengths, whose time
    difference is the steady per-frame cost and whose remainder the start (loading, warm-up)."""
    times = []
    for count in frames:
        folder = root / f"{name}-{count}"
        folder.mkdir()
        times.append(_timed(_scene(folder, count), client))
    per_frame = (times[1] - times[0]) / (frames[1] - frames[0])
    return per_frame, times[0] - frames[0] * per_frame, _frames(root / f"{name}-{frames[1]}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--frames", type=int, default=24, help="frames of the longer film (the shorter has a third; default 24)"
    )
    parser.add_argument(
        "--storage-mb-s", type=float, default=110.0, help="shared folder bandwidth for the k-machine estimate"
    )
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    lengths = (max(1, args.frames // 3), args.frames)
    root = Path(tempfile.mkdtemp(prefix="terrell-bench-farm-"))
    try:
        # One warm-up film in this process: numba's cache is filled for every run below.
        warm = root / "warm"
        warm.mkdir()
        render_movie(_scene(warm, 2), progress=io.StringIO())

        per_frame, start, expected = _costs(root, "in-process", lengths)
        rows = [("in-process", f"{cores} threads", per_frame, start)]
        cluster_start = {}
        for workers, threads in ((2, 1), (1, 2)):
            started = time.perf_counter()
            with farm.local_cluster(workers, threads, progress=io.StringIO()) as client:
                cluster_start[(workers, threads)] = time.perf_counter() - started
                per_frame, start, frames = _costs(root, f"farm-{workers}x{threads}", lengths, client)
            if frames != expected:
                print(f"farm {workers}×{threads}: frames differ from in-process", file=sys.stderr)
                return 1
            rows.append(
                (f"--workers {workers}", f"{threads} thread{'s' if threads > 1 else ''} each", per_frame, start)
            )

        base = rows[0][2]
        print(f"Films of {lengths[0]} and {lengths[1]} frames, {WIDTH}×{HEIGHT}, full colour, PNG; {cores} cores. "
              "Frames byte-identical in every run. "
              "Per frame: the difference of the two films; start: the rest.\n")  # fmt: skip
        print("| run | render threads | s per frame | frames/s | per frame vs in-process | start (s) |")
        print("| --- | --- | ---: | ---: | ---: | ---: |")
        for name, threads, cost, start in rows:
            print(f"| {name} | {threads} | {cost:.3f} | {1 / cost:.2f} | {cost / base:.2f}× | {start:.2f} |")
        one = next(cost for name, _, cost, _ in rows if name == "--workers 1")
        print(
            "\nFarm overhead per frame (--workers 1 with 2 threads against in-process): "
            f"{100 * (one / base - 1):+.1f} % (target ≤ 10 %)"
        )
        print(
            "Cluster start, before the above: "
            + ", ".join(f"{w}×{t}: {s:.1f} s" for (w, t), s in cluster_start.items())
        )

        # What crosses the network per frame: the task (the pickled job and plan), the frame file
        # written to the shared folder, and the reply (index, path, sha256).
        scene = load_scene(_scene(root / f"in-process-{lengths[1]}", lengths[1]))
        plans = plan_frames(scene)
        job_bytes = len(pickle.dumps((scene, plans[0], frame_view(View(effects="full"), plans[0]))))
        frame_bytes = sum(len(b) for b in expected.values()) / len(expected)
        best = min(cost for name, _, cost, _ in rows if name != "in-process")
        cap = args.storage_mb_s * 1e6 / (frame_bytes + job_bytes + 200)
        print(f"\nPer frame: ~{job_bytes / 1e3:.1f} kB of task, {frame_bytes / 1e6:.2f} MB of PNG to the shared "
              "folder, ~0.2 kB of reply; the panorama is read once per worker.\n")  # fmt: skip
        print(
            "| machines like this one "
            f"| expected frames/s (best farm layout, {1 / best:.2f} frames/s each) | limited by |"
        )
        print("| ---: | ---: | --- |")
        for k in (1, 2, 4, 8, 16, 32, 64):
            rate = min(k / best, cap)
            limit = f"the shared folder ({args.storage_mb_s:g} MB/s)" if rate == cap else "rendering"
            print(f"| {k} | {rate:.1f} | {limit} |")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

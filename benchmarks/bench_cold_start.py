"""Cold start: wall time from an empty compile cache to the first image, per mode (2 cores).

What a new user meets right after installing: every process here is fresh and numba's cache
(``NUMBA_CACHE_DIR``) starts empty, so the first ``terrell render`` pays for compiling the render loop.
The modes then run one after another on the same cache, as a user trying them would: each row's time
includes whatever that mode still had to compile. A last column gives the same command once the cache
is warm, and "compile" is the difference. Two more rows render other sources on the same cache: a
cube-face folder and a rig file (the first use of the cube and stitch loops). ``terrell view`` is
timed to the line with its URL, and ``terrell demo`` (what ``make demo`` runs once the packages are
installed) from an empty cache of its own.

Run from a checkout (it renders the bundled summit panorama); ``--source DIR`` times another checkout's
``src`` (e.g. a worktree of an older commit) with the same script, for before/after tables:

    .venv/bin/python benchmarks/bench_cold_start.py [--source OTHER/src] [--markdown]

It also reports the longest silence on the terminal (the most seconds between two output lines, or
from the start to the first), with the heartbeat a terminal would get (``TERRELL_PROGRESS=1``): no
command should be silent for more than 2 s.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

#: Modes in the order a user meets them: geometry first (the demo's and the default), then every
#: effect, spectral model, projection, sampling mode and output encoding once.
MODES: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("geometry (perspective, anisotropic)", ()),
    ("searchlight", ("--effects", "searchlight")),
    ("full, dominant-wavelength", ("--effects", "full")),
    ("full, primaries", ("--effects", "full", "--spectrum", "primaries")),
    ("full, gaussian", ("--effects", "full", "--spectrum", "gaussian")),
    ("full, fourier", ("--effects", "full", "--spectrum", "fourier")),
    ("full, sigmoid", ("--effects", "full", "--spectrum", "sigmoid")),
    ("doppler (colour only)", ("--effects", "doppler")),
    ("equirect projection", ("--projection", "equirect", "--size", "2048x1024")),
    ("fisheye projection", ("--projection", "fisheye", "--fov", "180", "--size", "1080x1080")),
    ("trilinear sampling", ("--sampling", "trilinear")),
    ("bilinear sampling", ("--sampling", "bilinear")),
    ("linear EXR output", ("--output-suffix", ".exr")),
    ("supersample 2", ("--supersample", "2")),
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--source", type=Path, default=Path(__file__).resolve().parents[1] / "src", help="the src folder to time"
    )
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = parser.parse_args()
    source = args.source.resolve()
    panorama = source / "terrell" / "data" / "summit-4096x2048.jpg"
    rows = []
    with tempfile.TemporaryDirectory(prefix="terrell-cold-") as tmp:
        env = dict(
            os.environ,
            PYTHONUNBUFFERED="1",
            TERRELL_PROGRESS="1",
            NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache"),
            PYTHONPATH=str(source),
        )
        env.pop("NUMBA_DISABLE_JIT", None)
        print(
            f"timing {source} with an empty numba cache in {tmp} ({os.cpu_count()} cores)", file=sys.stderr, flush=True
        )
        for name, flags in MODES:
            command = _render_command(panorama, Path(tmp), flags)
            cold, silence = _timed(command, env)
            warm, _ = _timed(command, env)
            rows.append((name, cold, warm, silence))
            print(
                f"  {name}: {cold:.1f} s cold, {warm:.1f} s warm, longest silence {silence:.1f} s",
                file=sys.stderr,
                flush=True,
            )
        # Other sources, on the same cache: a cube-face folder and a rig file (three Arches photos,
        # calibrated first), whose first use compiles the cube and stitch loops.
        data = source.parent / "tests" / "data"
        rig = Path(tmp) / "arches.toml"
        photos = sorted(str(p) for p in (data / "stitching" / "arches").glob("JDW_03*.jpg"))
        subprocess.run(
            [sys.executable, "-m", "terrell", "calibrate", *photos, "-o", str(rig)],
            env=env,
            check=True,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for name, path in (
            ("a cube-face folder (summit faces)", data / "cube-summit"),
            ("a rig file (Arches, 3 photos)", rig),
        ):
            command = _render_command(Path(path), Path(tmp), ())
            cold, silence = _timed(command, env)
            warm, _ = _timed(command, env)
            rows.append((name, cold, warm, silence))
            print(
                f"  {name}: {cold:.1f} s cold, {warm:.1f} s warm, longest silence {silence:.1f} s",
                file=sys.stderr,
                flush=True,
            )
        view_s, view_silence = _time_to_url(
            [sys.executable, "-m", "terrell", "view", str(panorama), "--no-browser"], env
        )
        # make demo's job on an empty cache of its own (what a fresh clone's `make demo` runs once the
        # packages are installed).
        demo_env = dict(env, NUMBA_CACHE_DIR=str(Path(tmp) / "numba-cache-demo"))
        demo_s, demo_silence = _timed(
            [sys.executable, "-m", "terrell", "demo", "-o", str(Path(tmp) / "demo")], demo_env
        )
        print(f"  terrell demo: {demo_s:.1f} s, longest silence {demo_silence:.1f} s", file=sys.stderr, flush=True)
        # A background compile a command started (terrell.render.compile_cache) may outlive it, still
        # writing to the cache: let it finish before the folder goes.
        _wait_for_background_compiles()
    total = sum(cold for _, cold, _, _ in rows)
    if args.markdown:
        print("| mode (in this order, one cache) | first run (s) | warm run (s) | compile (s) | longest silence (s) |")
        print("| --- | ---: | ---: | ---: | ---: |")
        for name, cold, warm, silence in rows:
            print(f"| {name} | {cold:.1f} | {warm:.1f} | {cold - warm:.1f} | {silence:.1f} |")
        print(f"| all of the above | {total:.1f} | | | |")
        print(f"| `terrell view` to its URL (after the above) | {view_s:.1f} | | | {view_silence:.1f} |")
        print(f"| `terrell demo` (make demo's job), empty cache of its own | {demo_s:.1f} | | | {demo_silence:.1f} |")
    else:
        for name, cold, warm, silence in rows:
            print(f"{name:40s} {cold:7.1f} {warm:7.1f} {cold - warm:7.1f} {silence:6.1f}")
        print(f"{'terrell view to its URL':40s} {view_s:7.1f}")
        print(f"{'terrell demo, empty cache':40s} {demo_s:7.1f}")


def _wait_for_background_compiles(limit_s: float = 120.0) -> None:
    """Wait (up to ``limit_s``) while any ``python -m terrell.render.warm`` process runs."""
    started = time.perf_counter()
    while time.perf_counter() - started < limit_s:
        found = subprocess.run(["pgrep", "-f", "terrell.render.warm"], capture_output=True, text=True)
        if not found.stdout.strip():
            return
        time.sleep(0.5)


def _render_command(panorama: Path, tmp: Path, flags: tuple[str, ...]) -> list[str]:
    suffix = ".png"
    rest = list(flags)
    if "--output-suffix" in rest:
        at = rest.index("--output-suffix")
        suffix = rest[at + 1]
        del rest[at : at + 2]
    return [sys.executable, "-m", "terrell", "render", str(panorama), "-o", str(tmp / f"out{suffix}"), *rest]


def _timed(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Wall time of a command and its longest silence (seconds between output lines)."""
    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    last = [start]
    longest = [0.0]
    assert process.stdout is not None
    for _line in process.stdout:
        now = time.perf_counter()
        longest[0] = max(longest[0], now - last[0])
        last[0] = now
    code = process.wait()
    end = time.perf_counter()
    longest[0] = max(longest[0], end - last[0]) if last[0] == start else longest[0]
    if code != 0:
        raise SystemExit(f"{' '.join(command)} failed with status {code}")
    return end - start, longest[0]


def _time_to_url(command: list[str], env: dict[str, str]) -> tuple[float, float]:
    """Seconds until a line with an http:// URL appears (then the server is stopped), and the longest
    silence before it."""
    start = time.perf_counter()
    process = subprocess.Popen(command, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert process.stdout is not None
    timer = threading.Timer(600.0, process.kill)
    timer.start()
    last = start
    longest = 0.0
    try:
        for line in process.stdout:
            now = time.perf_counter()
            longest = max(longest, now - last)
            last = now
            if "http://" in line:
                return now - start, longest
        raise SystemExit(f"{' '.join(command)} printed no URL")
    finally:
        timer.cancel()
        process.kill()
        process.wait()


if __name__ == "__main__":
    main()

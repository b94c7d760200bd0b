"""Whole-process peak memory: ``terrell render`` of a 12K and a 16K JPEG against py360convert ``e2p``.

Makes its own panoramas (the bundled summit photo upscaled to 12000×6000 and 16384×8192, JPEG quality
90, in a temporary folder), then runs each job in a fresh process and reads that process's peak
resident set from the kernel (``wait4``'s ``ru_maxrss``): everything it held, Python, numba and the
libraries included. The jobs, each 1920×1080 at 90° horizontal field of view:

* py360convert ``e2p``: ``cv2.imread`` the file, then the plain projection (what a user would do
  without terrell; no relativity);
* ``terrell render FILE -o out.png --beta 0.9`` (geometry, anisotropic filtering), the command line as
  a user runs it;
* the same with ``--effects full``.

Run by hand (not in the tests): ``.venv/bin/python benchmarks/bench_memory.py``; ``--source
OTHER/src`` also measures another checkout's ``terrell render`` (e.g. a worktree of an older commit),
in the same run, as a column of its own. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

SIZES = ((12000, 6000), (16384, 8192))

_E2P = """
import sys, math, cv2, py360convert
image = cv2.imread(sys.argv[1], cv2.IMREAD_COLOR)[:, :, ::-1]
t = math.tan(math.radians(90.0) / 2)
fov = (90.0, math.degrees(2 * math.atan(t * 1080 / 1920)))
out = py360convert.e2p(image, fov, 0.0, 0.0, (1080, 1920))
cv2.imwrite(sys.argv[2], out[:, :, ::-1])
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--source", type=Path, help="another checkout's src folder, measured too")
    args = parser.parse_args()
    import cv2

    here = Path(__file__).resolve().parents[1] / "src"
    sys.path.insert(0, str(here))
    import terrell

    other = args.source.resolve() if args.source else None

    rows = []
    with tempfile.TemporaryDirectory(prefix="terrell-memory-") as tmp:
        small = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)
        # Warm the compile cache first, so every row measures a render and not the compiler.
        for source in (here, other) if other else (here,):
            for effects in ("geometry", "full"):
                _peak_mib(
                    [
                        sys.executable,
                        "-m",
                        "terrell",
                        "render",
                        str(terrell.bundled_panorama_path()),
                        "-o",
                        f"{tmp}/warm.png",
                        "--size",
                        "64x36",
                        "--effects",
                        effects,
                    ],
                    source,
                )
        for width, height in SIZES:
            path = Path(tmp) / f"pano-{width}x{height}.jpg"
            print(f"making {path.name}", file=sys.stderr, flush=True)
            big = cv2.resize(small, (width, height), interpolation=cv2.INTER_CUBIC)
            cv2.imwrite(str(path), big, [cv2.IMWRITE_JPEG_QUALITY, 90])
            del big
            e2p = _peak_mib([sys.executable, "-c", _E2P, str(path), f"{tmp}/e2p.png"], here)
            geometry = _peak_mib(
                [sys.executable, "-m", "terrell", "render", str(path), "-o", f"{tmp}/g.png", "--beta", "0.9"], here
            )
            full = _peak_mib(
                [
                    sys.executable,
                    "-m",
                    "terrell",
                    "render",
                    str(path),
                    "-o",
                    f"{tmp}/f.png",
                    "--beta",
                    "0.9",
                    "--effects",
                    "full",
                ],
                here,
            )
            before = (
                _peak_mib(
                    [sys.executable, "-m", "terrell", "render", str(path), "-o", f"{tmp}/b.png", "--beta", "0.9"], other
                )
                if other
                else None
            )
            rows.append((f"{width}×{height}", e2p, geometry, full, before))
            print(
                f"  {width}x{height}: e2p {e2p:.0f} MiB, terrell {geometry:.0f} / {full:.0f} MiB, other {before}",
                file=sys.stderr,
                flush=True,
            )
    print(f"Whole-process peak resident memory, 1920×1080 output, {os.cpu_count()} cores")
    print()
    extra = f" {other} geometry (MiB) | ratio |" if other else ""
    print(
        "| panorama (JPEG) | py360convert e2p (MiB) | terrell render, geometry (MiB) | ratio "
        f"| terrell render, full colour (MiB) | ratio |{extra}"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: |" + (" ---: | ---: |" if other else ""))
    for name, e2p, geometry, full, before in rows:
        row = f"| {name} | {e2p:.0f} | {geometry:.0f} | {geometry / e2p:.2f}× | {full:.0f} | {full / e2p:.2f}× |"
        if before is not None:
            row += f" {before:.0f} | {before / e2p:.2f}× |"
        print(row)


def _peak_mib(command: list[str], source: Path) -> float:
    """Peak resident set of a command's process (run with ``source`` first on the path), in MiB."""
    env = dict(os.environ, PYTHONPATH=str(source))
    if source != Path(__file__).resolve().parents[1] / "src":
        # Another checkout compiles into a cache of its own.
        env["NUMBA_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "terrell-bench-baseline-cache")
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(process.pid, 0)
    stderr = process.stderr.read().decode() if process.stderr else ""
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{' '.join(command[:3])}… failed: {stderr.strip()}")
    return usage.ru_maxrss / 1024.0


if __name__ == "__main__":
    main()

"""Benchmark: calibrating and stitching real photo sets, terrell against OpenCV's own Stitcher.

Run by hand (``python benchmarks/bench_stitch.py``), not in the tests. On the photo sets in
``tests/data/stitching`` (with their licence in ``tests/data/NOTICE.md``), in one run, it times as medians of
``--repeat`` runs after one warm-up, each case in a fresh subprocess:

* OpenCV ``cv2.Stitcher`` in PANORAMA mode, ``stitch(images)``: the peer a user would otherwise pick —
  feature matching, bundle adjustment, seam finding, exposure compensation and multi-band blending into a
  cropped spherical image at full resolution;
* ``terrell calibrate`` (``terrell.stitch.calibrate``): feature matching and bundle adjustment only;
* ``terrell stitch``: the images read and blended into the full-sphere equirect at the rig's
  automatic height (about one texel per camera pixel, at most 4096) with exposure compensation;
* both together (what ``terrell calibrate`` followed by ``terrell stitch`` costs).

The outputs differ in kind (OpenCV: a cropped image of the photos' region; terrell: the whole sphere,
most of it uncovered), so output sizes are listed. Peak memory is the largest resident set seen during
one more call minus the resident set before it. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

from peak_memory import peak_extra_mib

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "stitching"
SETS = {
    "Arches 18 mm (3 × 477×720)": sorted((DATA / "arches").glob("JDW_03*.jpg")),
    "Petra 18 mm (3 × 3000×1987)": sorted((DATA / "petra").glob("DFM_*.jpg")),
}
CASES = (
    "OpenCV Stitcher (PANORAMA)",
    "terrell calibrate",
    "terrell stitch (auto height)",
    "terrell calibrate + stitch",
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timed runs per case (median reported)")
    parser.add_argument("--case", nargs=2, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.case is not None:
        print(json.dumps(_run_case(args.case[0], args.case[1], args.repeat)))
        return 0
    print(f"{os.cpu_count()} cores, median of {args.repeat} runs")
    print()
    print("| photo set | case | median time (s) | ratio to OpenCV | output | peak extra memory (MiB) |")
    print("| --- | --- | ---: | ---: | --- | ---: |")
    for name in SETS:
        results = {}
        for case in CASES:
            out = subprocess.run(
                [sys.executable, __file__, "--case", name, case, "--repeat", str(args.repeat)],
                check=True,
                capture_output=True,
                text=True,
            )
            results[case] = json.loads(out.stdout.strip().splitlines()[-1])
        base = results[CASES[0]]["median_s"]
        for case in CASES:
            r = results[case]
            print(
                f"| {name} | {case} | {r['median_s']:.2f} | {r['median_s'] / base:.2f}× | {r['output']} "
                f"| {r['peak_mib']:.0f} |"
            )
    return 0


def _run_case(name: str, case: str, repeat: int) -> dict:
    import cv2

    from terrell.stitch import calibrate, stitch_equirect

    paths = SETS[name]
    output = {"size": ""}

    def opencv():
        images = [cv2.imread(str(p)) for p in paths]
        status, pano = cv2.Stitcher_create(cv2.Stitcher_PANORAMA).stitch(images)
        if status != cv2.Stitcher_OK:
            raise RuntimeError(f"OpenCV Stitcher failed with status {status}")
        output["size"] = f"{pano.shape[1]}×{pano.shape[0]} cropped"

    rig = calibrate(paths)

    def stitch(current=rig):
        pano, _ = stitch_equirect(current)
        output["size"] = f"{pano.shape[1]}×{pano.shape[0]} sphere"

    def both():
        stitch(calibrate(paths))

    call = {
        "OpenCV Stitcher (PANORAMA)": opencv,
        "terrell calibrate": lambda: calibrate(paths),
        "terrell stitch (auto height)": stitch,
        "terrell calibrate + stitch": both,
    }[case]
    call()  # warm-up: numba's compile cache, page faults
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    peak_mib = peak_extra_mib(call, interval_s=0.002)
    return {"median_s": statistics.median(times), "peak_mib": peak_mib, "output": output["size"] or "rig file"}


if __name__ == "__main__":
    sys.exit(main())

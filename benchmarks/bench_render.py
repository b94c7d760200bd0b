"""Benchmark: one 8192×4096 panorama → 1920×1080, terrell against the peers a user would pick.

Run by hand (``make bench`` or ``python benchmarks/bench_render.py``), not in the tests. In one run,
on the same machine and the same panorama (the bundled summit photo upscaled to 8192×4096), it
times, as medians of ``--repeat`` runs after one warm-up:

* py360convert ``e2p`` (bilinear): the plain projection a user would otherwise use; it caches its
  coordinate map per view (``lru_cache``), so it is timed both for a repeated view (cached) and for a
  new view each call (a moving camera);
* OpenCV ``remap`` with precomputed float32 maps: the gather floor (no map computation at all);
* terrell ``geometry`` and ``searchlight`` at β = 0.9, with footprint (anisotropic mip) filtering,
  and ``geometry`` with plain bilinear sampling;
* terrell ``full`` (Doppler colour shift and searchlight) at β = 0.9 for every spectral model, whose
  target is ≤ 1.2× ``geometry``; the colour tables are made in the warm-up call (once per view
  speed and model), and their one-off cost is timed as cases of its own;
* terrell's one-off preparation of a panorama (sRGB decode and mip pyramid).

``--baseline OTHER/src`` also times another checkout's terrell cases, each right after the same case
here, for before/after ratios in one run. ``--interleaved`` instead times ``e2p`` (new view),
geometry and every model's ``full`` view in one process, one call of each in turn per round (so a busy
machine slows them alike), and prints each one's ratio to ``e2p`` and to geometry (median and fastest
of the rounds). Otherwise each case runs in a fresh subprocess; peak memory is the largest resident
set seen during one more (untimed) call minus the resident set just before it (the input panorama
already loaded). Ratios are to ``e2p`` (new view) and, for the ``full`` cases, to terrell
``geometry``. Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

from peak_memory import peak_extra_mib

CASES = [
    "e2p (new view each call)",
    "e2p (same view, cached map)",
    "OpenCV remap, precomputed maps",
    "terrell geometry β=0.9",
    "terrell searchlight β=0.9",
    "terrell geometry β=0.9, bilinear (no filtering)",
    "terrell full β=0.9, dominant-wavelength",
    "terrell full β=0.9, primaries",
    "terrell full β=0.9, gaussian",
    "terrell full β=0.9, fourier",
    "terrell full β=0.9, sigmoid",
    "terrell prepare panorama (once)",
    "terrell gaussian matrix table for β=0.9 (once)",
    "terrell sigmoid colour table for β=0.9 (once)",
]
#: Spectral models of the ``full`` cases.
SPECTRA = ("dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid")

WIDTH, HEIGHT, FOV_DEG, BETA = 1920, 1080, 90.0, 0.9


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per case (median reported)")
    parser.add_argument("--case", help=argparse.SUPPRESS)
    parser.add_argument(
        "--baseline",
        type=os.path.abspath,
        metavar="SRC",
        help="another checkout's src folder (e.g. a worktree of an older commit): its terrell cases run too, "
        "each right after the same case of this one, and the table gains a column of ratios to it",
    )
    parser.add_argument(
        "--interleaved",
        action="store_true",
        help="only the full-colour ratios to geometry, every case in one process, in turn round by round",
    )
    args = parser.parse_args()
    if args.interleaved:
        return _interleaved(args.repeat)
    if args.case is not None:
        print(json.dumps(_run_case(args.case, args.repeat)))
        return 0
    results = {}
    baseline = {}
    for case in CASES:
        results[case] = _subprocess_case(case, args.repeat, None)
        if args.baseline and case.startswith("terrell"):
            baseline[case] = _subprocess_case(case, args.repeat, args.baseline)
    base = results[CASES[0]]["median_s"]
    print(f"8192×4096 → {WIDTH}×{HEIGHT}, fov {FOV_DEG:g}°, {os.cpu_count()} cores, median of {args.repeat} runs")
    print()
    geometry = results["terrell geometry β=0.9"]["median_s"]
    extra = " baseline (ms) | ratio to baseline |" if baseline else ""
    print(f"| case | median time (ms) | ratio to e2p | ratio to geometry | peak extra memory (MiB) |{extra}")
    print("| --- | ---: | ---: | ---: | ---: |" + (" ---: | ---: |" if baseline else ""))
    for case in CASES:
        r = results[case]
        to_geometry = f"{r['median_s'] / geometry:.2f}×" if " full " in case else ""
        row = (
            f"| {case} | {r['median_s'] * 1e3:.0f} | {r['median_s'] / base:.2f}× | {to_geometry} "
            f"| {r['peak_mib']:.0f} |"
        )
        if baseline:
            old = baseline.get(case)
            row += f" {old['median_s'] * 1e3:.0f} | {r['median_s'] / old['median_s']:.2f}× |" if old else " | |"
        print(row)
    return 0


def _interleaved(repeat: int) -> int:
    """``e2p`` (a new view each call), geometry and the full-colour views in one process, one call of
    each per round: their ratios to ``e2p`` and to geometry, with no process-to-process drift in them."""
    import cv2
    import numpy as np

    import terrell

    panorama = _panorama_8k()
    peer = "e2p (new view each call)"
    cases = [peer, "terrell geometry β=0.9"] + [f"terrell full β=0.9, {spectrum}" for spectrum in SPECTRA]
    # e2p's calls cycle through its views (a new one each round); terrell's views are all new anyway.
    calls = {case: itertools.cycle(_make_calls(case, panorama, np, cv2, terrell)) for case in cases}
    for case, call in calls.items():
        print(f"warming up {case} …", file=sys.stderr, flush=True)
        next(call)()
    times = {case: [] for case in cases}
    for _ in range(repeat):
        for case, call in calls.items():
            function = next(call)
            t0 = time.perf_counter()
            function()
            times[case].append(time.perf_counter() - t0)
    median_peer, fastest_peer = statistics.median(times[peer]), min(times[peer])
    median_geometry, fastest_geometry = statistics.median(times[cases[1]]), min(times[cases[1]])
    print(f"8192×4096 → {WIDTH}×{HEIGHT}, fov {FOV_DEG:g}°, {os.cpu_count()} cores, {repeat} rounds in one process")
    print()
    print(
        "| case | median (ms) | ratio to e2p | ratio to geometry | fastest (ms) | ratio to e2p | ratio to geometry "
        "| per round: ratio to e2p | ratio to geometry |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for case in cases:
        median, fastest = statistics.median(times[case]), min(times[case])
        to_geometry = (
            (f"{median / median_geometry:.2f}×", f"{fastest / fastest_geometry:.2f}×") if case != peer else ("", "")
        )
        # The median over rounds of each round's own ratio: the calls of one round run within a second
        # of each other, so a machine whose speed drifts over minutes moves both sides of it alike.
        per_round_peer = statistics.median(t / p for t, p in zip(times[case], times[peer], strict=True))
        per_round_geometry = (
            statistics.median(t / g for t, g in zip(times[case], times[cases[1]], strict=True))
            if case != peer
            else None
        )
        print(
            f"| {case} | {median * 1e3:.0f} | {median / median_peer:.2f}× | {to_geometry[0]} | {fastest * 1e3:.0f} | "
            f"{fastest / fastest_peer:.2f}× | {to_geometry[1]} | {per_round_peer:.2f}× | "
            f"{'' if per_round_geometry is None else f'{per_round_geometry:.2f}×'} |"
        )
    return 0


def _subprocess_case(case: str, repeat: int, source: str | None) -> dict:
    """One case in a fresh process, of this checkout or of the ``source`` folder (with a compile cache
    of its own, so the two never share cached kernels)."""
    env = dict(os.environ)
    if source is not None:
        env["PYTHONPATH"] = source
        env["NUMBA_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "terrell-bench-baseline-cache")
    out = subprocess.run(
        [sys.executable, __file__, "--case", case, "--repeat", str(repeat)],
        check=True,
        capture_output=True,
        text=True,
        env=env,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def _run_case(case: str, repeat: int) -> dict:
    import cv2
    import numpy as np

    import terrell

    panorama = _panorama_8k()
    calls = _make_calls(case, panorama, np, cv2, terrell)
    calls[0]()  # warm-up: compile caches, e2p's first map, page faults
    # Timed runs with nothing else running: a memory sampler would take a core from the
    # multi-threaded cases.
    times = []
    for k in range(repeat):
        call = calls[(k + 1) % len(calls)]
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    # Then one more call, untimed, with the resident set sampled every millisecond.
    peak_mib = peak_extra_mib(calls[(repeat + 1) % len(calls)])
    return {"median_s": statistics.median(times), "peak_mib": peak_mib}


def _make_calls(case, panorama, np, cv2, terrell):
    import py360convert

    t = math.tan(math.radians(FOV_DEG) / 2)
    fov_pair = (math.degrees(2 * math.atan(t)), math.degrees(2 * math.atan(t * HEIGHT / WIDTH)))
    if case.startswith("e2p (new view"):
        # A different yaw each call defeats the per-view map cache, as a moving camera would.
        return [
            lambda yaw=yaw: py360convert.e2p(panorama, fov_pair, yaw, 0.0, (HEIGHT, WIDTH))
            for yaw in np.linspace(0, 10, 64)
        ]
    if case.startswith("e2p (same view"):
        return [lambda: py360convert.e2p(panorama, fov_pair, 0.0, 0.0, (HEIGHT, WIDTH))]
    if case.startswith("OpenCV remap"):
        from terrell.projections import camera_rays
        from terrell.projections.equirect import direction_to_equirect

        rays, _ = camera_rays("perspective", WIDTH, HEIGHT, math.radians(FOV_DEG))
        x, y = direction_to_equirect(rays, panorama.shape[1], panorama.shape[0])
        map_x = (x - 0.5).astype(np.float32)
        map_y = (y - 0.5).astype(np.float32)
        return [lambda: cv2.remap(panorama, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)]
    if case.startswith("terrell prepare"):
        return [lambda: terrell.Panorama(panorama)]
    if case.endswith("table for β=0.9 (once)"):
        from terrell.colour import shift_tables
        from terrell.physics.boost import Velocity

        model = case.split()[1]
        cache = shift_tables._sigmoid_table if model == "sigmoid" else shift_tables._matrix_table
        low, high = Velocity.from_rapidity(math.atanh(BETA)).doppler_range

        def build():
            cache.cache_clear()
            shift_tables.ColourShift(model, doppler_min=low, doppler_max=high)

        return [build]
    prepared = terrell.Panorama(panorama)
    if " full " in case:
        spectrum = case.rsplit(", ", 1)[1]
        return [
            lambda: terrell.render(
                prepared,
                beta=BETA,
                size=(WIDTH, HEIGHT),
                fov_deg=FOV_DEG,
                effects="full",
                spectrum=spectrum,
                exposure_ev=-1.0,
            )
        ]
    effects = "searchlight" if "searchlight" in case else "geometry"
    sampling = "bilinear" if "bilinear" in case else "anisotropic"
    exposure = "auto" if effects == "searchlight" else 0.0
    return [
        lambda: terrell.render(
            prepared,
            beta=BETA,
            size=(WIDTH, HEIGHT),
            fov_deg=FOV_DEG,
            effects=effects,
            sampling=sampling,
            exposure_ev=exposure,
        )
    ]


def _panorama_8k():
    import cv2

    import terrell

    small = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)[:, :, ::-1]
    return cv2.resize(small, (8192, 4096), interpolation=cv2.INTER_CUBIC)


if __name__ == "__main__":
    sys.exit(main())

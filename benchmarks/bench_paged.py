"""Out-of-core rendering: a 65536×32768 panorama paged (terrell.sampling.paged) against an 8192×4096 one held
in memory, the same view of the same synthetic scene (docs/design.md §7: side by side, in one run, ratios,
whole-process peak RSS).

The sources are ``benchmarks/gigapixel_source.py``'s synthetic panorama (the bundled photo enlarged, a
resolution chart straight behind) at both sizes, pyramidal tiled TIFFs as ``terrell tile`` writes them,
made once into ``--folder`` (the 64K one takes a few minutes). The view is the issue's: 1920×1080, 90°,
looking back while moving ahead at β = 0.99 (D = 14.1 at the centre). Cases, each in a fresh
interpreter on a warm compile cache, ``--runs`` times interleaved, medians reported:

- ``in-memory 8K``: the 8K source loaded whole (it fits the texture budget), rendered twice;
- ``paged 8K``: the same source paged (``panorama_from_tiled(paged=True)``), rendered twice, and its
  image compared with the in-memory one (bit for bit);
- ``paged 64K``: the 64K source (paged: it does not fit), rendered twice.

"first view" is the first render call (for a paged source: its marking pass, the pages' decoding and
the render), "again" the same view once more (pages resident). Peak RSS is the child's ``ru_maxrss``.
Usage: ``python benchmarks/bench_paged.py [--folder DIR] [--runs 3] [--effects geometry]``.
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
from gigapixel_source import write_gigapixel  # noqa: E402

#: The issue's view: looking back while moving ahead at β = 0.99.
VIEW = dict(beta=0.99, heading_deg=(0.0, 0.0), look_deg=(180.0, 0.0, 0.0), size=(1920, 1080), fov_deg=90.0)

_CHILD = """
import hashlib, json, sys, time
import terrell
from terrell.sources import panorama_from_tiled
path, paged, view = sys.argv[1], sys.argv[2] == "paged", json.loads(sys.argv[3])
view["heading_deg"] = tuple(view["heading_deg"])
view["look_deg"] = tuple(view["look_deg"])
view["size"] = tuple(view["size"])
started = time.perf_counter()
panorama = panorama_from_tiled(path, paged=True) if paged else terrell.load_panorama(path)
loaded = time.perf_counter()
image = terrell.render(panorama, **view)
first = time.perf_counter()
terrell.render(panorama, **view)
again = time.perf_counter()
pages = panorama.pyramid.pages_decoded if panorama.paged else 0
print(json.dumps(dict(load=loaded - started, first=first - loaded, again=again - first, paged=panorama.paged,
                      pages=pages, sha=hashlib.sha256(image.tobytes()).hexdigest())))
"""


def child(path: Path, mode: str, view: dict) -> tuple[dict, float]:
    """(the child's timings, its peak RSS in MiB)."""
    process = subprocess.Popen([sys.executable, "-c", _CHILD, str(path), mode, json.dumps(view)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               env=dict(os.environ, TERRELL_PROGRESS="0"))  # fmt: skip
    _, status, usage = os.wait4(process.pid, 0)
    out, err = process.stdout.read().decode(), process.stderr.read().decode()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"{mode} {path} failed: {err.strip()}")
    return json.loads(out.strip().splitlines()[-1]), usage.ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--folder",
        type=Path,
        default=Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "terrell-bench",
    )
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--effects", default="geometry")
    parser.add_argument("--height", type=int, default=32768, help="rows of the large source (65536×32768 by default)")
    args = parser.parse_args()
    args.folder.mkdir(parents=True, exist_ok=True)
    small, large = (
        args.folder / "synthetic-8192x4096.tif",
        args.folder / f"synthetic-{2 * args.height}x{args.height}.tif",
    )
    for path, height in ((small, 4096), (large, args.height)):
        if not path.exists():
            started = time.perf_counter()
            print(f"writing {path.name} (once) …", file=sys.stderr)
            write_gigapixel(path, height)
            print(f"  {path.stat().st_size / 2**20:.0f} MiB in {time.perf_counter() - started:.0f} s", file=sys.stderr)
    view = dict(VIEW, effects=args.effects)
    # One unmeasured run of each first: the compile cache and the levels, warm.
    cases = {
        "in-memory 8K": (small, "whole"),
        "paged 8K": (small, "paged"),
        f"paged {2 * args.height // 1024}K": (large, "paged"),
    }
    for path, mode in cases.values():
        child(path, mode, view)
    results: dict[str, list[tuple[dict, float]]] = {name: [] for name in cases}
    for _ in range(args.runs):
        for name, (path, mode) in cases.items():
            results[name].append(child(path, mode, view))
    base = statistics.median(r["first"] for r, _ in results["in-memory 8K"])
    base_rss = statistics.median(m for _, m in results["in-memory 8K"])
    print(
        f"\nview: 1920x1080, 90°, looking back at β = 0.99, effects {args.effects}; {os.cpu_count()} cores; "
        f"{args.runs} runs (medians)\n"
    )
    print(
        "| case | load (s) | first view (s) | again (s) | pages read | peak RSS (MiB) "
        "| first view / in-memory 8K | peak RSS / in-memory 8K |"
    )
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, rows in results.items():
        load = statistics.median(r["load"] for r, _ in rows)
        first = statistics.median(r["first"] for r, _ in rows)
        again = statistics.median(r["again"] for r, _ in rows)
        rss = statistics.median(m for _, m in rows)
        pages = rows[0][0]["pages"]
        print(
            f"| {name} | {load:.2f} | {first:.2f} | {again:.2f} | {pages} | {rss:.0f} "
            f"| {first / base:.2f} | {rss / base_rss:.2f} |"
        )
    same = {r["sha"] for r, _ in results["in-memory 8K"]} == {r["sha"] for r, _ in results["paged 8K"]}
    print(f"\npaged 8K image {'==' if same else '!='} in-memory 8K image (bit for bit)")


if __name__ == "__main__":
    main()

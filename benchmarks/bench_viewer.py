"""Benchmark: the web viewer's frame time, geometry against full colour (each spectral model).

Run by hand (``python benchmarks/bench_viewer.py``), not in the tests. One Chromium, one page, one
panorama (the bundled summit, 4096×2048, or ``--panorama``), canvas ``--size`` (default 1920×1080),
β = 0.9 looking along the motion. Each case is rendered ``--repeat`` times with ``terrell.renderNow()``
(draw + ``gl.finish`` + a one-pixel ``readPixels`` that waits for the frame, timed with ``performance.now`` inside the page) after two warm-up frames (which
also fetch the colour tables); the table prints medians and the ratio to ``geometry``. The target is
full ≤ 1.5× geometry. ``--sky`` adds the sky's cases (the panorama and the CMB into a float target, the
stars added as point sprites, a last pass to tone-map).

By default Chromium runs WebGL2 in software (SwiftShader through ANGLE), so the numbers are a CPU's;
``--gpu`` drops the SwiftShader flags so Chromium uses the machine's GPU if it has one. The renderer
string printed with the table says which ran.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import threading
from pathlib import Path

SWIFTSHADER_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
COMMON_ARGS = ["--no-sandbox", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SPECTRA = ["dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--size", default="1920x1080", help="canvas size WxH (default 1920x1080)")
    parser.add_argument("--repeat", type=int, default=7, help="timed frames per case (default 7)")
    parser.add_argument("--beta", type=float, default=0.9)
    parser.add_argument("--panorama", help="panorama file (default: the bundled summit)")
    parser.add_argument("--chromium", default=None, help="Chromium executable (default: TERRELL_CHROMIUM or /usr/bin/chromium)")
    parser.add_argument("--gpu", action="store_true", help="use the machine's GPU instead of SwiftShader")
    parser.add_argument("--sampling", action="store_true", help="also time the other footprint filters")
    parser.add_argument("--sky", action="store_true", help="also time the sky: every Hipparcos star, the CMB, both")
    parser.add_argument("--first-frame", action="store_true",
                        help="instead: time a fresh page to its first frame, with the panorama uploaded as SRGB8 "
                        "(8-bit sources) and as RGB16F (the same panorama held as float32)")
    args = parser.parse_args(argv)
    width, height = (int(v) for v in args.size.lower().split("x"))

    tests = Path(__file__).resolve().parents[1] / "tests"
    sys.path[:0] = [str(tests / "viewer"), str(tests)]  # the viewer tests' conftest and its helpers
    from conftest import CHROMIUM_MESSAGE, find_chromium  # the tests' finder: same rules
    from playwright.sync_api import sync_playwright

    import terrell
    from terrell.viewer.server import ViewerServer

    chromium = args.chromium or find_chromium()
    if chromium is None:
        print(CHROMIUM_MESSAGE, file=sys.stderr)
        return 1
    source = args.panorama or terrell.bundled_panorama_path()
    panorama = terrell.load_panorama(source)
    flags = COMMON_ARGS + ([] if args.gpu else SWIFTSHADER_ARGS)
    if args.first_frame:
        return _first_frame(panorama, chromium, flags, args.repeat, sync_playwright, ViewerServer, terrell)
    server = ViewerServer(panorama, port=0, name=Path(source).name)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()

    cases = [("geometry", {"effects": "geometry"}), ("searchlight", {"effects": "searchlight", "exposure": -6})]
    cases += [(f"full, {s}", {"effects": "full", "spectrum": s, "exposure": -6}) for s in SPECTRA]
    if args.sampling:
        cases += [(f"geometry, sampling={s}", {"effects": "geometry", "sampling": s}) for s in ("trilinear", "bilinear", "gpu")]
        cases += [("full, dominant-wavelength, sampling=gpu", {"effects": "full", "exposure": -6, "sampling": "gpu"})]
    if args.sky:
        full = {"effects": "full", "exposure": -6}
        cases += [("full + all 117955 stars", {**full, "stars": "all"}), ("full + CMB", {**full, "cmb": True}),
                  ("full + stars + CMB", {**full, "stars": "all", "cmb": True}),
                  ("full + stars, equirect", {**full, "stars": "all", "projection": "equirect"})]
    rows = []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=flags)
            page = browser.new_page(viewport={"width": 640, "height": 360})
            page.goto(server.url)
            page.evaluate("window.terrell.ready")
            info = page.evaluate("terrell.info()")
            page.evaluate(f"terrell.setCanvasSize({width}, {height})")
            for name, partial in cases:
                state = {"beta": args.beta, "look": [0, 0, 0], "heading": None, "fov": 90, "exposure": 0,
                         "spectrum": "dominant-wavelength", "tonemap": "clip", "projection": "perspective",
                         "sampling": "anisotropic", **partial}
                page.evaluate("s => terrell.setState(s)", state)
                times = page.evaluate(
                    """async (n) => { const t = []; await terrell.renderNow(); await terrell.renderNow();
                       for (let i = 0; i < n; i++) t.push(await terrell.renderNow()); return t; }""",
                    args.repeat,
                )
                rows.append((name, statistics.median(times)))
            browser.close()
    finally:
        server.shutdown()

    base = rows[0][1]
    print(f"terrell viewer frame time, {width}×{height}, β = {args.beta}, panorama {info['panorama']['width']}×"
          f"{info['panorama']['height']}, median of {args.repeat}; renderer: {info['renderer']}\n")
    print("| case | frame (ms) | × geometry |")
    print("|---|---:|---:|")
    for name, ms in rows:
        print(f"| {name} | {ms:.1f} | {ms / base:.2f} |")
    return 0


def _first_frame(panorama, chromium, flags, repeat, sync_playwright, ViewerServer, terrell) -> int:
    """Seconds from a fresh page (its own browser context: no cached bytes) to its first drawn frame,
    for the panorama's own upload format and for RGB16F, in alternation; prints a Markdown table."""
    import time

    cases = [(panorama.texel_format, panorama), ("float32", terrell.Panorama(panorama.image, storage="float32"))]
    servers = []
    for _, held in cases:
        server = ViewerServer(held, port=0, name="bench")
        threading.Thread(target=server.serve_forever, daemon=True).start()
        servers.append(server)
    times = {name: [] for name, _ in cases}
    sizes = {}
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=flags)
            for _ in range(repeat):
                for (name, _), server in zip(cases, servers):
                    context = browser.new_context(viewport={"width": 640, "height": 360})
                    page = context.new_page()
                    start = time.perf_counter()
                    page.goto(server.url)
                    page.evaluate("window.terrell.ready")
                    page.evaluate("terrell.renderNow()")
                    times[name].append(time.perf_counter() - start)
                    sizes[name] = (page.evaluate("terrell.info()")["panorama"], server.pyramid_bytes(server.current_id).nbytes)
                    context.close()
            browser.close()
    finally:
        for server in servers:
            server.shutdown()
    print(f"terrell viewer, fresh page to its first frame (640×360), median of {repeat}\n")
    print("| panorama held as | upload format | upload (MB) | first frame (s) |")
    print("|---|---|---:|---:|")
    for name, _ in cases:
        upload = "SRGB8" if name == "srgb8" else "RGB16F"
        print(f"| {name} | {upload} | {sizes[name][1] / 1e6:.1f} | {statistics.median(times[name]):.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

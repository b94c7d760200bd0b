"""Benchmark: the web viewer's frame time, geometry against full colour (each spectral model); with
``--vr``, a headset's frame beside the desktop's; with ``--first-frame``, a fresh page of the static site
against the server-backed viewer; with ``--site``, what an exported site weighs.

Run by hand (``python benchmarks/bench_viewer.py``), not in the tests. One Chromium, one page, one
panorama (the bundled summit, 4096×2048, or ``--panorama``), canvas ``--size`` (default 1920×1080),
β = 0.9 looking along the motion. Each case is rendered ``--repeat`` times with ``terrell.renderNow()``
(draw + ``gl.finish`` + a one-pixel ``readPixels`` that waits for the frame, timed with
``performance.now`` inside the page) after two warm-up frames (which also fetch the colour tables);
the table prints medians and the ratio to ``geometry``. The target is full ≤ 1.5× geometry.
``--sky`` adds the sky's cases (the panorama and the CMB into a float target, the stars added as
point sprites, a last pass to tone-map).

By default Chromium runs WebGL2 in software (SwiftShader through ANGLE), so the numbers are a CPU's;
``--gpu`` drops the SwiftShader flags so Chromium uses the machine's GPU if it has one. The renderer
string printed with the table says which ran.

``--vr``: the same page with an emulated Meta Quest 3 (IWER, vendored for the tests) in a window of
``--size``, both eyes side by side (each (W/2)×H: the desktop canvas's pixels in all), in an
immersive-vr session entered through the page's button; each XR frame waits for the GPU
(``terrell.xr.setMeasure``), and the table gives the median render time of ``--repeat`` × 10 frames
per case beside the desktop's ``renderNow`` at W×H, the frames' interval, and the CPU's part of a frame
(the XR callback's own time when it does not wait for the GPU: uniforms, controllers, the HUD).

``--first-frame``: seconds from a fresh page (its own browser context: nothing cached) to its first
drawn frame, alternating between the exported static site of the panorama on a plain static host and
``terrell view``'s server of the same file, with the page's own timings of its steps.

``--site``: export the panorama into a temporary folder and print its weight by part.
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
    parser.add_argument(
        "--chromium", default=None, help="Chromium executable (default: TERRELL_CHROMIUM or /usr/bin/chromium)"
    )
    parser.add_argument("--gpu", action="store_true", help="use the machine's GPU instead of SwiftShader")
    parser.add_argument("--sampling", action="store_true", help="also time the other footprint filters")
    parser.add_argument("--sky", action="store_true", help="also time the sky: every Hipparcos star, the CMB, both")
    parser.add_argument(
        "--first-frame",
        action="store_true",
        help="instead: time a fresh page to its first frame, the static site against the server",
    )
    parser.add_argument("--vr", action="store_true", help="instead: a headset's frame time beside the desktop's")
    parser.add_argument(
        "--site", action="store_true", help="instead: export the panorama and print what the site weighs"
    )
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
    source = Path(args.panorama or terrell.bundled_panorama_path())
    if args.site:
        return _site(source)
    panorama = terrell.load_panorama(source)
    flags = COMMON_ARGS + ([] if args.gpu else SWIFTSHADER_ARGS)
    if args.first_frame:
        return _first_frame(source, chromium, flags, args.repeat, sync_playwright, ViewerServer)
    if args.vr:
        return _vr(source, chromium, flags, args, width, height, sync_playwright, ViewerServer)
    server = ViewerServer(panorama, port=0, name=Path(source).name)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()

    cases = [("geometry", {"effects": "geometry"}), ("searchlight", {"effects": "searchlight", "exposure": -6})]
    cases += [(f"full, {s}", {"effects": "full", "spectrum": s, "exposure": -6}) for s in SPECTRA]
    if args.sampling:
        cases += [
            (f"geometry, sampling={s}", {"effects": "geometry", "sampling": s})
            for s in ("trilinear", "bilinear", "gpu")
        ]
        cases += [("full, dominant-wavelength, sampling=gpu", {"effects": "full", "exposure": -6, "sampling": "gpu"})]
    if args.sky:
        full = {"effects": "full", "exposure": -6}
        cases += [
            ("full + all 117955 stars", {**full, "stars": "all"}),
            ("full + CMB", {**full, "cmb": True}),
            ("full + stars + CMB", {**full, "stars": "all", "cmb": True}),
            ("full + stars, equirect", {**full, "stars": "all", "projection": "equirect"}),
        ]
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
                state = {
                    "beta": args.beta,
                    "look": [0, 0, 0],
                    "heading": None,
                    "fov": 90,
                    "exposure": 0,
                    "spectrum": "dominant-wavelength",
                    "tonemap": "clip",
                    "projection": "perspective",
                    "sampling": "anisotropic",
                    **partial,
                }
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
    print(
        f"terrell viewer frame time, {width}×{height}, β = {args.beta}, panorama {info['panorama']['width']}×"
        f"{info['panorama']['height']}, median of {args.repeat}; renderer: {info['renderer']}\n"
    )
    print("| case | frame (ms) | × geometry |")
    print("|---|---:|---:|")
    for name, ms in rows:
        print(f"| {name} | {ms:.1f} | {ms / base:.2f} |")
    return 0


def _site(source: Path) -> int:
    """Export ``source`` into a temporary folder and print its weight by part (terrell export's table)."""
    import tempfile

    from terrell.cli.export import size_table
    from terrell.sources import panorama_from_file
    from terrell.viewer.site import Site, export_site

    with tempfile.TemporaryDirectory() as folder:
        site = Site(panorama_from_file(source), name=source.name, source=source, encoding="shuffle-gzip")
        sizes = export_site(site, Path(folder) / "site")
    print(f"terrell export of {source.name}: the site's weight by part\n")
    for line in size_table(sizes, source):
        print(line)
    return 0


def _first_frame(source: Path, chromium, flags, repeat, sync_playwright, ViewerServer) -> int:
    """Seconds from a fresh page (its own browser context: no cached bytes) to its first drawn frame:
    the static site of ``source`` on a plain static host, and ``terrell view``'s server of it, in
    alternation; prints a Markdown table with the page's own timings of its steps."""
    import tempfile
    import time

    from loopback import hosting

    from terrell.sources import panorama_from_file
    from terrell.viewer.site import Site, export_site

    folder = Path(tempfile.mkdtemp())
    print("exporting the static site…", file=sys.stderr)
    export_site(
        Site(panorama_from_file(source), name=source.name, source=source, encoding="shuffle-gzip"), folder / "site"
    )
    server = ViewerServer(source, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    cases = {"static site (python's http.server)": None, "terrell view (server)": server.url}
    times = {name: [] for name in cases}
    steps = {name: [] for name in cases}
    try:
        with hosting(folder) as host, sync_playwright() as playwright:
            cases["static site (python's http.server)"] = host.url + "site/"
            browser = playwright.chromium.launch(executable_path=chromium, args=flags)
            for _ in range(repeat):
                for name, url in cases.items():
                    context = browser.new_context(viewport={"width": 640, "height": 360})
                    page = context.new_page()
                    start = time.perf_counter()
                    page.goto(url)
                    page.evaluate("window.terrell.ready")
                    times[name].append(time.perf_counter() - start)
                    steps[name].append(page.evaluate("terrell.timings"))
                    context.close()
            browser.close()
    finally:
        server.shutdown()
    print(f"terrell viewer, fresh page to its first frame (640×360, {source.name}), median of {repeat}\n")
    print("| page | first frame (s) | shaders (s) | panorama (s) | tables (s) |")
    print("|---|---:|---:|---:|---:|")
    for name in cases:
        step = {key: statistics.median(t[key] for t in steps[name]) / 1000 for key in ("shaders", "panorama", "tables")}
        print(
            f"| {name} | {statistics.median(times[name]):.2f} | {step['shaders']:.2f} | {step['panorama']:.2f} "
            f"| {step['tables']:.2f} |"
        )
    ratio = statistics.median(times["static site (python's http.server)"]) / statistics.median(
        times["terrell view (server)"]
    )
    print(f"\nstatic / server: {ratio:.2f}")
    return 0


def _vr(source: Path, chromium, flags, args, width, height, sync_playwright, ViewerServer) -> int:
    """The headset's frame (both eyes, each (W/2)×H) beside the desktop's (W×H), per case."""
    tests = Path(__file__).resolve().parents[1] / "tests" / "viewer"
    iwer = tests / "vendor" / "iwer" / "iwer.min.js"
    install = (
        "window.xrDevice = new IWER.XRDevice(IWER.metaQuest3); xrDevice.installRuntime({forceInstall: true}); "
        "xrDevice.stereoEnabled = true;"
    )
    server = ViewerServer(source, port=0)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    cases = [("geometry", {"effects": "geometry"}), ("full, dominant-wavelength", {"effects": "full", "exposure": -6}),
             ("full, sigmoid", {"effects": "full", "spectrum": "sigmoid", "exposure": -6}),
             ("full + stars + CMB", {"effects": "full", "exposure": -6, "stars": "all", "cmb": True})]  # fmt: skip
    rows = []
    try:
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(executable_path=chromium, args=flags)
            context = browser.new_context(viewport={"width": width, "height": height}, device_scale_factor=1)
            context.add_init_script(path=str(iwer))
            context.add_init_script(script=install)
            page = context.new_page()
            page.goto(server.url)
            page.evaluate("window.terrell.ready")
            renderer = page.evaluate("terrell.info().renderer")
            for name, partial in cases:
                state = {
                    "beta": args.beta,
                    "look": [0, 0, 0],
                    "heading": None,
                    "fov": 90,
                    "exposure": 0,
                    "spectrum": "dominant-wavelength",
                    "tonemap": "clip",
                    "projection": "perspective",
                    "sampling": "anisotropic",
                    "stars": None,
                    "cmb": False,
                    **partial,
                }
                page.evaluate("s => terrell.setState(s)", state)
                page.evaluate(f"terrell.setCanvasSize({width}, {height})")
                desktop = page.evaluate(
                    """async (n) => { const t = []; await terrell.renderNow(); await terrell.renderNow();
                       for (let i = 0; i < n; i++) t.push(await terrell.renderNow()); return t; }""",
                    args.repeat,
                )
                page.evaluate("terrell.setCanvasSize(0, 0)")
                page.click("#vr")
                page.wait_for_function("() => terrell.xr.active()")
                page.evaluate("terrell.xr.setMeasure(true)")
                # From two frames after the measuring began (the first frames do not wait for the GPU).
                first = page.evaluate("terrell.xr.frames().length") + 2
                frames = 10 * args.repeat
                page.wait_for_function(f"() => terrell.xr.frames().length >= {first + frames}", timeout=600_000)
                measured = page.evaluate("terrell.xr.frames()")[first:]
                # What a frame costs the CPU alone: the callback's time when it does not wait.
                page.evaluate("terrell.xr.setMeasure(false)")
                start = page.evaluate("terrell.xr.frames().length") + 2
                page.wait_for_function(f"() => terrell.xr.frames().length >= {start + frames}", timeout=600_000)
                cpu = statistics.median(m[1] for m in page.evaluate("terrell.xr.frames()")[start:])
                page.evaluate("terrell.xr.exit()")
                page.wait_for_function("() => !terrell.xr.active()")
                rows.append(
                    (
                        name,
                        statistics.median(desktop),
                        statistics.median(m[1] for m in measured),
                        statistics.median(m[0] for m in measured),
                        cpu,
                    )
                )
            browser.close()
    finally:
        server.shutdown()
    print(
        f"terrell viewer: a headset's frame (IWER's Quest 3, two eyes of {width // 2}×{height}) beside the desktop's "
        f"({width}×{height}), β = {args.beta}; renderer: {renderer}\n"
    )
    print(
        "| case | desktop frame (ms) | VR frame, both eyes (ms) | VR / desktop | VR frame interval (ms) "
        "| CPU's part of a VR frame (ms) |"
    )
    print("|---|---:|---:|---:|---:|---:|")
    for name, desktop, vr, interval, cpu in rows:
        print(f"| {name} | {desktop:.1f} | {vr:.1f} | {vr / desktop:.2f} | {interval:.1f} | {cpu:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The ``terrell`` command line.

Its subcommands are ``render``, ``demo``, ``view``, ``export``, ``movie``, ``plan``, ``calibrate``, ``stitch`` and
``tile``. Every failure is reported as one line on stderr (``terrell: error: …``) with a non-zero exit status,
never a traceback (``--debug`` prints it too: for a bug, the line says so); outputs are written to a temporary
name and renamed, so a failed run leaves no half-written file.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from terrell import options
from terrell.cli.progress import COMPILE_ESTIMATE, heartbeat
from terrell.errors import FarmError, InputError, TerrellError
from terrell.options import (
    DEFAULT_BAND_NM,
    DEFAULT_BETA,
    DEFAULT_FOV_DEG,
    DEFAULT_LOOK_DEG,
    DEFAULT_PANORAMA_RADIANCE,
    DEFAULT_SIZE,
    SKY_FRAMES,
)

__all__ = ["main", "build_parser"]

#: Exit status for bad input (usage, values, files) and for failures while writing.
EXIT_INPUT = 2
EXIT_FAILURE = 1

#: β values of ``terrell demo``.
DEMO_BETAS = (0.0, 0.5, 0.9, 0.99)


#: A negative number or a comma-separated list starting with one ("-0.5", "-1e-3", "-90,0,0"): taken
#: as an option's value, not as an unknown option.
_NUMBER = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?"
_NEGATIVE_NUMBERS = re.compile(rf"^-{_NUMBER}(,[-+]?{_NUMBER})*$")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        _error(str(exc))
        return EXIT_INPUT
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_INPUT
    debug = getattr(args, "debug", False)
    try:
        with _one_line_warnings():
            return args.handler(args)
    except KeyboardInterrupt:
        _error("interrupted")
        return 130
    except FarmError as exc:
        _debug_traceback(debug)
        _error(_one_line(exc))
        return EXIT_FAILURE
    except (TerrellError, ValueError, TypeError) as exc:
        _debug_traceback(debug)
        _error(_one_line(exc))
        return EXIT_INPUT
    except (OSError, MemoryError) as exc:
        _debug_traceback(debug)
        _error(_one_line(exc))
        return EXIT_FAILURE
    except Exception as exc:  # the last resort: a bug, still one line (the traceback with --debug)
        _debug_traceback(debug)
        hint = "" if debug else "; rerun with --debug for the traceback"
        _error(f"unexpected {type(exc).__name__}: {_one_line(exc)} (a bug in terrell, please report it{hint})")
        return EXIT_FAILURE


def build_parser() -> argparse.ArgumentParser:
    """The argument parser.

    Its subcommands are ``render``, ``demo``, ``view``, ``export``, ``movie``, ``plan``, ``calibrate``, ``stitch``
    and ``tile``.
    """
    parser = _Parser(
        prog="terrell", description="What a camera moving close to the speed of light sees, from a 360° panorama."
    )
    parser.add_argument("--version", action="version", version=f"terrell {_version()}")
    parser.add_argument(
        "--debug", action="store_true", help="on an error, print the traceback as well as the one-line message"
    )
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    render = sub.add_parser(
        "render",
        help="render one view",
        description="Render the view of a camera moving with speed BETA through the world of a panorama. "
        "Angles in degrees; write negative values as --look=-90,0,0.",
        formatter_class=_DefaultsFormatter,
    )
    render.add_argument(
        "input",
        metavar="IN",
        nargs="?",
        default=None,
        help="equirect panorama (JPEG/PNG/TIFF/EXR/HDR, 2:1), a spectral EXR (channels S0.<wavelength>nm), "
        "a directory of six cube faces or a camera rig file (.toml, stitched with its [stitch] settings); "
        "optional with --stars or --cmb (a sky on black)",
    )
    render.add_argument(
        "-o", "--output", metavar="OUT", required=True, help="output image: .png, .jpg or .exr (linear, unclamped)"
    )
    _view_arguments(render)
    _choice(render, options.effects, options.effects.describe())
    _choice(render, options.spectrum, "spectral model for doppler/full (RGB input): " + options.spectrum.describe())
    render.add_argument(
        "--band",
        type=_band,
        metavar="MIN,MAX",
        default=_text(DEFAULT_BAND_NM),
        help="flat band of the dominant-wavelength model in nm",
    )
    render.add_argument(
        "--exposure",
        type=_exposure,
        metavar="EV|auto",
        default=_text([options.DEFAULT_EXPOSURE_EV]),
        help="exposure in stops, or auto",
    )
    _choice(render, options.auto_exposure, "method of --exposure auto", flag="--auto-exposure")
    _choice(render, options.tonemap, "tone mapper for PNG/JPEG output")
    _choice(render, options.sampling, "panorama filter")
    render.add_argument(
        "--supersample",
        type=_supersample,
        metavar="N",
        default=options.DEFAULT_SUPERSAMPLE,
        help="N×N samples per pixel",
    )
    _sky_arguments(render)
    render.set_defaults(handler=_run_render)

    demo = sub.add_parser(
        "demo",
        help="render the bundled panorama at several speeds",
        description="Render the bundled summit panorama looking ahead at beta = "
        f"{', '.join(f'{b:g}' for b in DEMO_BETAS)} without and with full relativistic colour, "
        "and write the images and a labelled contact sheet of each.",
        formatter_class=_DefaultsFormatter,
    )
    demo.add_argument("-o", "--output", metavar="DIR", default="terrell-demo", help="output directory")
    demo.add_argument("--size", type=_size, metavar="WxH", default="960x540", help="size of each view")
    demo.set_defaults(handler=_run_demo)

    view = sub.add_parser(
        "view",
        help="explore a panorama at any speed in the web browser",
        description="Start the interactive viewer: a local web server on 127.0.0.1 (nothing loads from the internet) "
        "and the default browser pointed at it. Ctrl-C stops it.",
        formatter_class=_DefaultsFormatter,
    )
    view.add_argument(
        "panorama",
        metavar="PANORAMA",
        nargs="?",
        default=None,
        help="equirect panorama (JPEG/PNG/TIFF/EXR/HDR, 2:1), a directory of six cube faces "
        "or a camera rig file (.toml) (default: the bundled summit panorama)",
    )
    view.add_argument("--port", type=_port, metavar="N", default=0, help="TCP port on 127.0.0.1; 0 = a free one")
    view.add_argument(
        "--no-browser", action="store_true", help="only print the URL (default: open it in the default browser)"
    )
    _page_arguments(view)
    view.set_defaults(handler=_run_view)

    export = sub.add_parser(
        "export",
        help="write the viewer and a panorama as a static site (any web host, a USB stick)",
        description="Write a self-contained folder: the viewer's page, the panorama, the colour tables of every "
        "spectral model and the sky. Any static file host serves it (GitHub Pages, S3, python -m http.server); "
        "it loads nothing from anywhere else. The view options set the page's initial state "
        "(a URL's query overrides them). A tiled (gigapixel) panorama is written as every tile of its pyramid, "
        "which the page fetches as its view needs them: the folder is about as large as the pyramid "
        "(several GB for a 65536x32768 photograph).",
        formatter_class=_DefaultsFormatter,
    )
    export.add_argument(
        "panorama", metavar="PANORAMA", nargs="?", default=None,
        help="equirect panorama (JPEG/PNG/TIFF/EXR/HDR, 2:1), a directory of six cube faces "
        "or a camera rig file (.toml) (default: the bundled summit panorama)",
    )  # fmt: skip
    export.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        required=True,
        help="the folder to write (new, empty, or a site written before)",
    )
    _page_arguments(export)
    export.set_defaults(handler=_run_export)

    movie = sub.add_parser(
        "movie",
        help="render a film of a relativistic flight from a scene file",
        description="Render the film a scene file describes (format: docs/scene-format.md). Frames are written "
        "atomically and a rerun continues where a killed run stopped.",
        formatter_class=_DefaultsFormatter,
    )
    movie.add_argument("scene", metavar="SCENE.toml", help="the scene file")
    movie.add_argument(
        "-o",
        "--output",
        metavar="OUT",
        default=None,
        help="override [output] path: a .mp4 or a %%d pattern of .png/.exr",
    )
    movie.add_argument("--preview", action="store_true", help="quick low-resolution render into <name>-preview")
    farm = movie.add_mutually_exclusive_group()
    farm.add_argument(
        "--workers", type=_positive_int, metavar="N", default=None,
        help="render on a local Dask cluster of N worker processes (needs terrell[farm])",
    )  # fmt: skip
    farm.add_argument(
        "--scheduler", metavar="ADDRESS", default=None,
        help="render on an existing Dask cluster: its scheduler's tcp://host:port or scheduler file; the scene's "
        "files and the output must be on storage every worker sees",
    )  # fmt: skip
    movie.add_argument(
        "--threads-per-worker", type=_positive_int, metavar="T", default=None,
        help="render threads of each --workers process (default: the cores shared out)",
    )  # fmt: skip
    movie.set_defaults(handler=_run_movie)

    plan = sub.add_parser(
        "plan",
        help="the source resolution a view or a film needs, and a shot list to capture it",
        description="Plan a capture: how many source pixels per degree each direction of the panorama needs "
        "for this view (or every frame of a scene), where the panorama IN falls short and by how much; "
        "optionally a map of it over the sphere and a Papywizard shot list for a robotic panoramic head. "
        "Angles in degrees.",
        formatter_class=_DefaultsFormatter,
    )
    plan.add_argument(
        "input", metavar="IN", nargs="?", default=None,
        help="the source panorama, as for render (default: none, or a scene's [source] panorama)",
    )  # fmt: skip
    plan.add_argument(
        "--scene",
        metavar="SCENE.toml",
        default=None,
        help="plan every frame of a film's scene file instead of one view",
    )
    _view_arguments(plan)
    plan.add_argument("--json", action="store_true", help="print one JSON object instead of text")
    plan.add_argument(
        "--map",
        metavar="OUT.png",
        default=None,
        help="write the required density over the sphere: an equirect picture, log colour scale",
    )
    # The defaults below are terrell.plan's DEFAULT_MAP_HEIGHT and DEFAULT_OVERLAP, written here so that
    # --help need not import the plan (tests/cli/test_cli_plan.py checks they agree).
    plan.add_argument("--map-height", type=_positive_int, metavar="H", default=360, help="rows of the map (2H columns)")
    shots = plan.add_argument_group("shot list", "a Papywizard presets file for a robotic panoramic head")
    shots.add_argument(
        "--papywizard",
        metavar="OUT.xml",
        default=None,
        help="write the shots of the whole sphere (and of the region that needs a longer lens)",
    )
    shots.add_argument("--focal-mm", type=_positive_float, metavar="MM", default=None, help="the lens's focal length")
    shots.add_argument(
        "--sensor",
        metavar="WxH|NAME",
        default="full-frame",
        help="sensor size in mm (landscape), or full-frame, aps-c, aps-c-canon, micro-four-thirds, one-inch",
    )
    shots.add_argument(
        "--sensor-px", type=_size, metavar="WxH", default="6000x4000", help="the photos' size in pixels (landscape)"
    )
    shots.add_argument("--portrait", action="store_true", help="the camera is turned to portrait on the head")
    shots.add_argument(
        "--overlap",
        type=_overlap,
        metavar="FRACTION",
        default=0.25,
        help="share of a photo's width and height its neighbours overlap",
    )
    shots.add_argument(
        "--detail-focal-mm", type=_positive_float, metavar="MM", default=None,
        help="the longer lens of the detail shots (default: the shortest that meets the plan, rounded up to a mm)",
    )  # fmt: skip
    plan.set_defaults(handler=_run_plan)

    calib = sub.add_parser(
        "calibrate",
        help="estimate a rotation-only rig from overlapping photos",
        description="Estimate every camera's orientation (and focal length unless --focal is given) from overlapping "
        "photos taken from one point, and write a rig file. "
        "Orientations are relative: camera 0 gets yaw, pitch and roll 0.",
        formatter_class=_DefaultsFormatter,
    )
    calib.add_argument(
        "images", metavar="IMAGE", nargs="+",
        help="two or more overlapping images (JPEG/PNG/TIFF/EXR/HDR), or the synchronised videos of a rig",
    )  # fmt: skip
    calib.add_argument("-o", "--output", metavar="RIG.toml", required=True, help="the rig file to write")
    calib.add_argument(
        "--focal",
        type=_positive_float,
        metavar="PX",
        default=None,
        help="known focal length in pixels (default: estimated)",
    )
    calib.add_argument(
        "--frame", type=_non_negative_int, metavar="N", default=0, help="videos: the frame of each that is matched"
    )
    calib.set_defaults(handler=_run_calibrate)

    stitch = sub.add_parser(
        "stitch",
        help="stitch a rig's images into an equirect panorama",
        description="Blend the images of a rig file into an equirect panorama (2:1). "
        "EXR output is linear; PNG/JPEG sRGB-encoded.",
        formatter_class=_DefaultsFormatter,
    )
    stitch.add_argument("rig", metavar="RIG.toml", help="the rig file")
    stitch.add_argument("-o", "--output", metavar="PANO", required=True, help="output panorama: .exr, .png or .jpg")
    stitch.add_argument(
        "--height", type=_positive_int, metavar="H", default=None,
        help="panorama height in texels, width 2H "
        "(default: the rig's [stitch] height, else about one texel per camera pixel)",
    )  # fmt: skip
    stitch.add_argument(
        "--exposure-compensation", action=argparse.BooleanOptionalAction, default=None,
        help="match the cameras' brightness in their overlaps "
        "(default: the rig's [stitch] setting, on unless it says false)",
    )  # fmt: skip
    stitch.add_argument(
        "--frame", type=_non_negative_int, metavar="N", default=0, help="video rigs: the frame (instant) to stitch"
    )
    stitch.add_argument(
        "--coverage", metavar="MASK", default=None,
        help="also write the coverage (0 where no camera sees, 1 well inside the photos; an alpha) "
        "as a grey .exr, or .png (linear 8 bit)",
    )  # fmt: skip
    stitch.set_defaults(handler=_run_stitch)

    tile = _tile_parser(sub)

    for p in (parser, render, demo, view, movie, plan, calib, stitch, tile):
        # Let "-90,0" be a value (a negative angle list), not an unknown option.
        p._negative_number_matcher = _NEGATIVE_NUMBERS
    for p in (render, demo, view, movie, plan, calib, stitch, tile):
        # --debug after the command as well; SUPPRESS keeps "terrell --debug render …" from being reset.
        p.add_argument(
            "--debug", action="store_true", default=argparse.SUPPRESS, help="on an error, print the traceback too"
        )
    return parser


def _tile_parser(sub) -> argparse.ArgumentParser:
    from terrell.io import budget

    tile = sub.add_parser(
        "tile",
        help="convert a panorama into a pyramidal tiled BigTIFF (for gigapixel panoramas)",
        description="Convert any panorama terrell reads into a pyramidal tiled BigTIFF, which terrell reads "
        "a tile at a time: level 0 as stored and terrell's own levels (the box filter of its in-memory mips). "
        "TIFFs, Deep Zoom and Pannellum sources stream in rows of tiles; "
        "JPEG, PNG, EXR and HDR are decoded whole (within --budget). Every "
        f"command renders a tiled panorama too large for the texture budget ({budget.TEXTURE_BUDGET_VARIABLE}, "
        f"{budget.format_bytes(budget.TEXTURE_BUDGET_BYTES)}) out of core, decoding the tiles each view reads (at most "
        f"{budget.PAGE_BUDGET_VARIABLE} of them, {budget.format_bytes(budget.PAGE_BUDGET_BYTES)}).",
        formatter_class=_DefaultsFormatter,
    )
    tile.add_argument(
        "input",
        metavar="IN",
        help="equirect panorama (TIFF, JPEG, PNG, EXR, HDR, .dzi), a Pannellum folder, cube faces or a rig",
    )
    tile.add_argument("-o", "--output", metavar="OUT.tif", required=True, help="the tiled BigTIFF to write")
    tile.add_argument("--tile-size", type=int, choices=(256, 512), default=512, help="tile side in pixels")
    tile.add_argument("--force", action="store_true", help="replace OUT if it exists")
    tile.add_argument(
        "--budget", type=_byte_size, metavar="SIZE", default=None,
        help="most memory for decoding an input whole, e.g. 8G (default: 4G, or TERRELL_DECODE_BUDGET)",
    )  # fmt: skip
    tile.set_defaults(handler=_run_tile)
    return tile


def _run_tile(args: argparse.Namespace) -> int:
    from terrell.cli.tile import run_tile

    return run_tile(args)


def _byte_size(text: str) -> int:
    from terrell.io.budget import parse_size

    return _checked(text, parse_size, text)


def _view_arguments(parser: argparse.ArgumentParser) -> None:
    """The view's motion, camera and projection, for ``render`` and ``plan``."""
    parser.add_argument("--beta", type=_speed, default=DEFAULT_BETA, help="speed in units of c, |beta| < 1")
    parser.add_argument(
        "--heading",
        type=_angles(2),
        metavar="YAW,PITCH",
        default=None,
        help="direction of motion (default: the look direction)",
    )
    parser.add_argument(
        "--look", type=_angles(3), metavar="YAW,PITCH,ROLL", default=_text(DEFAULT_LOOK_DEG), help="camera orientation"
    )
    parser.add_argument(
        "--fov",
        type=_positive_float,
        metavar="DEG",
        default=DEFAULT_FOV_DEG,
        help="horizontal field of view (perspective, fisheye)",
    )
    parser.add_argument(
        "--size", type=_size, metavar="WxH", default="x".join(map(str, DEFAULT_SIZE)), help="output size in pixels"
    )
    _choice(parser, options.projection, "output projection")
    _choice(parser, options.fisheye_model, "fisheye lens model")


def _run_render(args: argparse.Namespace) -> int:
    with heartbeat() as beat:
        from terrell.io.images import write_image
        from terrell.render.renderer import render
        from terrell.sources import load_panorama

        output = Path(args.output)
        # Fail before the (long) render if the output cannot be written.
        _check_output(output)
        encoding = "linear" if output.suffix.lower() == ".exr" else "srgb"
        sky = args.stars is not None or args.cmb
        if args.input is None and not sky:
            raise InputError("give a panorama (IN), or --stars and/or --cmb for a sky on black")
        panorama = None
        if args.input is not None:
            beat.step(f"reading {args.input}")
            from terrell.cli.tile import progress_of

            panorama = load_panorama(args.input, progress=progress_of(beat, f"building the levels of {args.input}"))
            _warn_if_short(args, panorama)
        if args.stars is not None:
            from terrell.sky import StarField

            beat.step("reading the Hipparcos catalogue")
            args.star_field = StarField.hipparcos()
        beat.step(f"rendering {args.size[0]}x{args.size[1]}", COMPILE_ESTIMATE)
        image = _render_view(render, panorama, args, encoding)
        beat.step(f"writing {output}")
        write_image(output, image)
    print(f"wrote {output}")
    return 0


def _warn_if_short(args: argparse.Namespace, panorama) -> None:
    """One line on stderr if the panorama is more than 2x too coarse somewhere in the view (terrell plan)."""
    from terrell.cli.plan import view_of, warn_if_short

    warn_if_short([view_of(args)], panorama.width)


def _render_view(render, panorama, args: argparse.Namespace, encoding: str):
    return render(
        panorama,
        beta=args.beta,
        heading_deg=args.heading,
        look_deg=args.look,
        fov_deg=args.fov,
        size=args.size,
        projection=args.projection,
        fisheye_model=args.fisheye_model,
        effects=args.effects,
        spectrum=args.spectrum,
        band_nm=args.band,
        exposure_ev=args.exposure,
        auto_exposure=args.auto_exposure,
        tonemap=args.tonemap,
        encoding=encoding,
        sampling=args.sampling,
        supersample=args.supersample,
        stars=getattr(args, "star_field", None),
        cmb=args.cmb,
        sky_frame=args.sky_frame,
        sky_rotation_deg=args.sky_rotation,
        magnitude_limit=None if args.stars in (None, math.inf) else args.stars,
        panorama_radiance=args.panorama_radiance,
    )


def _run_demo(args: argparse.Namespace) -> int:
    from terrell.cli.demo import run_demo
    from terrell.sources import bundled_panorama_path

    # Printed first (and flushed): the first run after installing compiles the render loop.
    print(f"rendering the demo into {args.output} ({COMPILE_ESTIMATE})", flush=True)
    with heartbeat() as beat:
        beat.step("rendering the demo", COMPILE_ESTIMATE)
        outputs = run_demo(bundled_panorama_path(), Path(args.output), betas=DEMO_BETAS, size=args.size)
    for path in outputs:
        print(f"wrote {path}")
    return 0


def _run_movie(args: argparse.Namespace) -> int:
    from terrell.film.movie import render_movie
    from terrell.film.scene_file import load_scene

    if args.threads_per_worker is not None and args.workers is None:
        raise InputError("--threads-per-worker goes with --workers (an existing cluster's workers set their own)")
    # The scene first: its errors come before any worker is started.
    scene = load_scene(args.scene)
    if not args.preview:
        from terrell.cli.plan import warn_if_short_film

        warn_if_short_film(scene)
    try:
        if args.workers is None and args.scheduler is None:
            target = render_movie(scene, output=args.output, preview=args.preview)
        else:
            from terrell.film import farm

            cluster = (
                farm.local_cluster(args.workers, args.threads_per_worker)
                if args.workers
                else farm.connect(args.scheduler)
            )
            with cluster as client:
                target = render_movie(scene, output=args.output, preview=args.preview, client=client)
    except KeyboardInterrupt:
        _error("interrupted: the frames written are kept, and a rerun renders only the missing ones")
        return 130
    print(f"wrote {target}")
    return 0


def _run_plan(args: argparse.Namespace) -> int:
    from terrell.cli.plan import run_plan

    return run_plan(args)


def _run_calibrate(args: argparse.Namespace) -> int:
    from terrell.errors import OutputError
    from terrell.stitch.calibrate import calibrate
    from terrell.stitch.rig import write_rig

    output = Path(args.output)
    parent = output.parent if str(output.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write '{output}': directory '{parent}' does not exist")
    rig = calibrate(args.images, focal_px=args.focal, frame=args.frame)
    write_rig(rig, output)
    print(f"wrote {output}")
    return 0


def _run_stitch(args: argparse.Namespace) -> int:
    import numpy as np

    from terrell.errors import InputError
    from terrell.io.images import write_image
    from terrell.stitch.blend import read_rig_images, stitch_equirect
    from terrell.stitch.rig import load_rig

    output = Path(args.output)
    _check_output(output)
    mask = None if args.coverage is None else Path(args.coverage)
    if mask is not None:
        _check_output(mask)
        if mask.resolve() == output.resolve():
            raise InputError(f"--coverage '{mask}' must differ from the panorama's output")
    rig = load_rig(args.rig)
    if args.frame and not rig.is_video:
        raise InputError(f"'{args.rig}': --frame is for a rig of videos, this rig's cameras are still images")
    images = read_rig_images(rig, args.frame)
    panorama, coverage = stitch_equirect(
        rig, args.height, exposure_compensation=args.exposure_compensation, images=images
    )
    write_image(output, panorama)
    print(f"wrote {output}")
    if mask is not None:
        # An alpha is linear: 8-bit files get round(255·coverage), not the sRGB curve.
        write_image(mask, coverage if mask.suffix.lower() == ".exr" else np.rint(coverage * 255.0).astype(np.uint8))
        print(f"wrote {mask}")
    return 0


def _sky_arguments(parser: argparse.ArgumentParser, note: str = "in absolute units") -> None:
    """The sky's options of ``render`` and ``view``."""
    sky = parser.add_argument_group("sky", f"stars (Hipparcos 2) and the cosmic microwave background, {note}")
    sky.add_argument(
        "--stars", type=_magnitude, metavar="MAG", nargs="?", const=math.inf, default=None,
        help="add the catalogue's stars (brighter than MAG as the moving camera sees them, if given)",
    )  # fmt: skip
    sky.add_argument("--cmb", action="store_true", help="add the cosmic microwave background (2.7255 K)")
    sky.add_argument("--sky-frame", choices=SKY_FRAMES, default="icrs", help="celestial frame laid on the panorama")
    sky.add_argument(
        "--sky-rotation", type=_angles(3), metavar="YAW,PITCH,ROLL", default=None, help="a further turn of the sky"
    )
    sky.add_argument(
        "--panorama-radiance", type=_positive_float, metavar="W", default=DEFAULT_PANORAMA_RADIANCE,
        help="W·m⁻²·sr⁻¹·nm⁻¹ of a panorama value of 1, with a sky",
    )  # fmt: skip


def _page_arguments(parser: argparse.ArgumentParser) -> None:
    """The page's initial state, for ``view`` and ``export``: the view's options (the page's defaults
    where not given) and the sky's."""
    page = parser.add_argument_group(
        "initial view", "where the page starts (its controls change all of it; a URL's query overrides it)"
    )
    page.add_argument(
        "--beta",
        type=_viewer_speed,
        default=None,
        help=f"speed in units of c, 0 <= beta <= {options.VIEWER_MAX_BETA:g}",
    )
    page.add_argument(
        "--heading",
        type=_angles(2),
        metavar="YAW,PITCH",
        default=None,
        help="direction of motion (default: the look direction)",
    )
    page.add_argument("--look", type=_angles(3), metavar="YAW,PITCH,ROLL", default=None, help="camera orientation")
    page.add_argument(
        "--fov",
        type=_positive_float,
        metavar="DEG",
        default=None,
        help="horizontal field of view (perspective, fisheye)",
    )
    for option in (options.effects, options.spectrum, options.tonemap, options.projection):
        flag = "--" + option.name.replace("_", "-")
        page.add_argument(
            flag,
            dest=option.name,
            choices=option.choices,
            default=None,
            help=f"{option.describe()} (default: {option.default})",
        )
    page.add_argument("--exposure", type=_exposure, metavar="EV|auto", default=None, help="exposure in stops, or auto")
    _sky_arguments(parser, "the page opens with them (its sky controls toggle them)")


def _page_defaults(args: argparse.Namespace) -> dict[str, str]:
    """The page's initial state from ``view``'s or ``export``'s options, in the names and forms of its
    URL query (viewer/static/state.js): only what was given."""
    angles = lambda values: ",".join(repr(float(a)) for a in values)  # noqa: E731 - a one-line formatter
    query: dict[str, str] = {}
    if args.beta is not None:
        query["beta"] = repr(args.beta)
    if args.look is not None:
        query["look"] = angles(args.look)
    if args.heading is not None:
        query["heading"] = angles(args.heading)
    if args.fov is not None:
        query["fov"] = repr(args.fov)
    for name in ("effects", "spectrum", "tonemap", "projection"):
        if getattr(args, name) is not None:
            query[name] = getattr(args, name)
    if args.exposure is not None:
        query["exposure"] = args.exposure if args.exposure == "auto" else repr(args.exposure)
    if args.stars is not None:
        query["stars"] = "all" if args.stars == math.inf else repr(args.stars)
    if args.cmb:
        query["cmb"] = "1"
    if args.sky_frame != SKY_FRAMES[0]:
        query["sky_frame"] = args.sky_frame
    if args.sky_rotation is not None:
        query["sky_rotation"] = angles(args.sky_rotation)
    if args.panorama_radiance != DEFAULT_PANORAMA_RADIANCE:
        query["panorama_radiance"] = repr(args.panorama_radiance)
    return query


def _run_view(args: argparse.Namespace) -> int:
    from terrell.viewer.launch import view

    return view(args.panorama, port=args.port, open_browser=not args.no_browser, defaults=_page_defaults(args))


def _run_export(args: argparse.Namespace) -> int:
    from terrell.cli.export import run_export

    return run_export(args.panorama, Path(args.output), defaults=_page_defaults(args))


def _check_output(output: Path) -> None:
    """An OutputError now, rather than after the render, if ``output`` cannot be written."""
    from terrell.cli.paths import check_output_place
    from terrell.errors import OutputError
    from terrell.io.images import SUPPORTED_OUTPUT_EXTENSIONS

    if output.suffix.lower() not in SUPPORTED_OUTPUT_EXTENSIONS:
        raise OutputError(
            f"cannot write '{output}': unsupported output format {output.suffix or '(none)'!r}; "
            f"use one of {', '.join(SUPPORTED_OUTPUT_EXTENSIONS)}"
        )
    check_output_place(output)


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows "(default: …)" only where there is a default to show and the help does not give one."""

    def _get_help_string(self, action: argparse.Action) -> str | None:  # the base class's type (typeshed)
        text = action.help or ""
        if action.default is None or action.required or "(default:" in text:
            return text
        return super()._get_help_string(action)


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (raised, so main() reports them)."""

    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{self.prog}: {message}")


def _error(message: str) -> None:
    print(f"terrell: error: {message}", file=sys.stderr)


@contextlib.contextmanager
def _one_line_warnings():
    """terrell's own warnings (those of its ``terrell.*`` categories) as one line each on stderr,
    ``terrell: warning: …``, while a command runs; Python's ``-W`` and ``PYTHONWARNINGS`` still
    filter them, and any other warning keeps Python's format."""
    import warnings

    original = warnings.formatwarning

    def one_line(message, category, filename, lineno, line=None):
        if category.__module__.startswith("terrell."):
            return f"terrell: warning: {message}\n"
        return original(message, category, filename, lineno, line)

    warnings.formatwarning = one_line
    try:
        yield
    finally:
        warnings.formatwarning = original


def _debug_traceback(debug: bool) -> None:
    """With ``--debug``, the traceback of the exception being handled, before its one line."""
    if debug:
        traceback.print_exc(file=sys.stderr)


def _one_line(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def _version() -> str:
    from importlib.metadata import version

    return version("terrell")


def _choice(parser: argparse.ArgumentParser, option: options.Choice, help: str, flag: str | None = None) -> None:
    """An option of :mod:`terrell.options` as ``--name`` (its choices and default from there)."""
    flag = flag or "--" + option.name.replace("_", "-")
    parser.add_argument(flag, dest=option.name, choices=option.choices, default=option.default, help=help)


def _text(values) -> str:
    """Numbers as the command line writes them: ``0,0,0``, ``36,8300``."""
    return ",".join(f"{v:.15g}" for v in values)  # exact for every default (0.3515625 too)


def _checked(text: str, check, *args):
    """``check(*args)`` of :mod:`terrell.options`, its ``ValueError`` as argparse's message, which
    shows what was typed (the checks' messages end in ``, got <value>``)."""
    try:
        return check(*args)
    except ValueError as exc:
        expected = str(exc).rsplit(", got ", 1)[0]
        raise argparse.ArgumentTypeError(f"{expected}, got {text!r}") from None


def _speed(text: str) -> float:
    return _checked(text, options.check_speed, "beta", _float(text, "beta"))


def _viewer_speed(text: str) -> float:
    value = _float(text, "beta")
    if not 0.0 <= value <= options.VIEWER_MAX_BETA:
        raise argparse.ArgumentTypeError(
            f"beta must be in [0, {options.VIEWER_MAX_BETA:g}] (the viewer's speeds), got {text!r}"
        )
    return value


def _supersample(text: str) -> int:
    if not re.fullmatch(r"\s*\d+\s*", text):
        raise argparse.ArgumentTypeError(f"supersample must be an integer, got {text!r}")
    return _checked(text, options.check_int, "supersample", int(text), *options.SUPERSAMPLE_RANGE)


def _port(text: str) -> int:
    if not re.fullmatch(r"\s*\d{1,5}\s*", text) or int(text) > 65535:
        raise argparse.ArgumentTypeError(f"port must be an integer in 0..65535, got {text!r}")
    return int(text)


def _positive_int(text: str) -> int:
    if not re.fullmatch(r"\s*\d+\s*", text) or int(text) <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return int(text)


def _non_negative_int(text: str) -> int:
    if not re.fullmatch(r"\s*\d+\s*", text):
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return int(text)


def _magnitude(text: str) -> float:
    try:
        return _float(text, "magnitude")
    except argparse.ArgumentTypeError:
        # `--stars` takes an optional magnitude, so a panorama after it is read as one.
        raise argparse.ArgumentTypeError(
            f"expected a magnitude, got {text!r} (a panorama goes before --stars, or write --stars=MAG)"
        ) from None


def _overlap(text: str) -> float:
    value = _float(text, "overlap")
    if not 0.0 <= value <= 0.9:
        raise argparse.ArgumentTypeError(f"overlap must be a fraction in [0, 0.9], got {text!r}")
    return value


def _positive_float(text: str) -> float:
    value = _float(text, "value")
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def _float(text: str, name: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{name} must be finite, got {text!r}")
    return value


def _angles(count: int):
    names = ("YAW,PITCH", "YAW,PITCH,ROLL")[count - 2]

    def parse(text: str) -> tuple[float, ...]:
        parts = text.split(",")
        try:
            values = tuple(float(p) for p in parts)
        except ValueError:
            values = ()
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise argparse.ArgumentTypeError(f"expected {names} in degrees, got {text!r}")
        return _checked(text, options.check_angles, ("heading", "look")[count - 2], values, count)

    return parse


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not match:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT in pixels, e.g. 1920x1080, got {text!r}")
    return _checked(text, options.check_size, (int(match.group(1)), int(match.group(2))))


def _band(text: str) -> tuple[float, float]:
    parts = text.split(",")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"band must be MIN,MAX in nm, got {text!r}")
    return _checked(text, options.check_band, tuple(_float(p, "band") for p in parts))


def _exposure(text: str) -> float | str:
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return _float(text, "exposure")
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"exposure must be a number of stops (EV) or 'auto', got {text!r}") from None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""``terrell tile IN -o OUT.tif``: any panorama terrell reads → a pyramidal tiled BigTIFF.

The output is what :mod:`terrell.io.tiled` reads a tile at a time, for panoramas too large to decode
whole: level 0 as the input stores it and terrell's levels past it, made with the in-memory
pyramid's box filter (:func:`terrell.sources.tile_panorama`). TIFFs and tiled sources stream in rows
of tiles; JPEG, PNG, OpenEXR and Radiance files are decoded whole first, within the decode budget
(``--budget``). The heartbeat's line (:mod:`terrell.cli.progress`) says how far it is.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

from terrell.cli.paths import check_output_place
from terrell.cli.progress import Heartbeat, heartbeat

__all__ = ["run_tile", "progress_of"]


def progress_of(beat: Heartbeat, what: str) -> Callable[[float, str], None]:
    """A ``progress(fraction, stage)`` callback that names the step ``what: stage`` on the heartbeat,
    with the percentage done (a new step only when the stage or the whole percent changes)."""
    shown: list[tuple[str, int] | None] = [None]

    def progress(fraction: float, stage: str) -> None:
        state = (stage, int(100 * fraction))
        if state != shown[0]:
            shown[0] = state
            beat.step(f"{what}: {stage}", f"{state[1]} % done")

    return progress


def run_tile(args: argparse.Namespace) -> int:
    from terrell.errors import InputError, OutputError
    from terrell.io.budget import DECODE_BUDGET_VARIABLE
    from terrell.sources import tile_panorama

    source, output = Path(args.input), Path(args.output)
    if output.suffix.lower() not in (".tif", ".tiff"):
        raise OutputError(
            f"cannot write '{output}': terrell tile writes a TIFF (.tif or .tiff), "
            f"got {output.suffix or 'no extension'!r}"
        )
    check_output_place(output)
    if output.exists() and source.exists() and output.resolve() == source.resolve():
        raise InputError(f"'{output}' is the input itself: write the tiled panorama to another file")
    if output.exists() and not args.force:
        raise OutputError(f"'{output}' exists: give --force to replace it")
    # The decoders read the budget from the environment: --budget sets it for this command only.
    before = os.environ.get(DECODE_BUDGET_VARIABLE)
    if args.budget is not None:
        os.environ[DECODE_BUDGET_VARIABLE] = str(args.budget)
    try:
        with heartbeat() as beat:
            beat.step(f"tiling {source}")
            width, height = tile_panorama(
                source, output, tile=args.tile_size, progress=progress_of(beat, f"tiling {source}")
            )
    finally:
        if before is None:
            os.environ.pop(DECODE_BUDGET_VARIABLE, None)
        else:
            os.environ[DECODE_BUDGET_VARIABLE] = before
    print(f"wrote {output} ({width}x{height}, tiles of {args.tile_size})")
    return 0

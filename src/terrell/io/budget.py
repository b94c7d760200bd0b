"""Memory budgets: how large a panorama may be to be decoded whole, or held whole as a texture.

A file's header declares its size; a decoder believes it only after checking that width × height ×
channels × bytes per sample fits :func:`decode_budget`, before it allocates anything. A file that
does not fit (a gigapixel panorama, or a few bytes of a decompression bomb claiming to be one) is
refused in one line that points to ``terrell tile``, which converts it into a pyramidal tiled TIFF
read a tile at a time (:mod:`terrell.io.tiled`). The loader holds a tiled source whole if its texture
(level 0 and its mips) fits :func:`texture_budget`, else pages it (:mod:`terrell.sampling.paged`),
holding at most :func:`page_budget` bytes of its pages.

The budgets are named constants that an environment variable overrides, as a byte count with an
optional binary suffix (``TERRELL_DECODE_BUDGET=8G``, ``TERRELL_TEXTURE_BUDGET=512MiB``, ``TERRELL_PAGE_BUDGET=256M``).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from terrell.errors import InputError

__all__ = [
    "DECODE_BUDGET_BYTES",
    "TEXTURE_BUDGET_BYTES",
    "DECODE_BUDGET_VARIABLE",
    "TEXTURE_BUDGET_VARIABLE",
    "PAGE_BUDGET_BYTES",
    "PAGE_BUDGET_VARIABLE",
    "decode_budget",
    "texture_budget",
    "page_budget",
    "parse_size",
    "format_bytes",
    "check_decoded_size",
    "whole_decode_hint",
]

#: Most bytes a decoder allocates for one image decoded whole (4 GiB): a 16-bit 26000×13000 TIFF, an
#: 8-bit 37800×18900 JPEG.
DECODE_BUDGET_BYTES = 4 << 30

#: Most bytes the loader spends on a tiled source's texture, its level and that level's mips (1 GiB:
#: the 8-bit level of 16384×8192 with its 16-bit mips, 0.6 GiB, fits; 32768×16384 does not).
TEXTURE_BUDGET_BYTES = 1 << 30

#: Most bytes of decoded pages a paged panorama holds (384 MiB: 512 pages of 512² 8-bit texels, 256 of
#: 16-bit mips; a 1920×1080 view reads a few dozen): with the compiled loops, the process stays within
#: 1 GiB however large the panorama.
PAGE_BUDGET_BYTES = 384 << 20

#: The environment variables that override the budgets.
DECODE_BUDGET_VARIABLE = "TERRELL_DECODE_BUDGET"
TEXTURE_BUDGET_VARIABLE = "TERRELL_TEXTURE_BUDGET"
PAGE_BUDGET_VARIABLE = "TERRELL_PAGE_BUDGET"

_SIZE = re.compile(r"\s*([0-9]+(?:\.[0-9]*)?)\s*([kmgt]?)(i?b)?\s*", re.IGNORECASE)
_UNITS = {"": 1, "k": 1 << 10, "m": 1 << 20, "g": 1 << 30, "t": 1 << 40}


def parse_size(text: str) -> int:
    """Bytes from ``"4294967296"``, ``"512M"``, ``"1.5GiB"`` or ``"2g"`` (binary units); ValueError
    for anything else or for zero."""
    match = _SIZE.fullmatch(text)
    if match is None:
        raise ValueError(f"expected a size in bytes such as 512M or 4G, got {text!r}")
    size = int(float(match.group(1)) * _UNITS[match.group(2).lower()])
    if size <= 0:
        raise ValueError(f"a memory budget must be more than 0 bytes, got {text!r}")
    return size


def decode_budget() -> int:
    """The decode budget in bytes: ``TERRELL_DECODE_BUDGET`` if set, else :data:`DECODE_BUDGET_BYTES`."""
    return _budget(DECODE_BUDGET_VARIABLE, DECODE_BUDGET_BYTES)


def texture_budget() -> int:
    """The texture budget in bytes: ``TERRELL_TEXTURE_BUDGET`` if set, else :data:`TEXTURE_BUDGET_BYTES`."""
    return _budget(TEXTURE_BUDGET_VARIABLE, TEXTURE_BUDGET_BYTES)


def page_budget() -> int:
    """The page budget in bytes: ``TERRELL_PAGE_BUDGET`` if set, else :data:`PAGE_BUDGET_BYTES`."""
    return _budget(PAGE_BUDGET_VARIABLE, PAGE_BUDGET_BYTES)


def format_bytes(size: float) -> str:
    """``12.0 GiB``, ``512.0 MiB``, ``3.0 KiB``, ``17 bytes``."""
    for unit, shift in (("TiB", 40), ("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if size >= 1 << shift:
            return f"{size / (1 << shift):.1f} {unit}"
    return f"{int(size)} bytes"


#: Names of the channel counts in messages.
_CHANNELS = {1: "grey", 2: "grey+alpha", 3: "RGB", 4: "RGBA"}


def check_decoded_size(
    file: Path,
    width: int,
    height: int,
    channels: int,
    sample_bytes: int,
    *,
    budget: int | None = None,
    hint: str | None = None,
) -> None:
    """Raise InputError if decoding ``file`` whole (``width`` × ``height`` pixels of ``channels``
    samples of ``sample_bytes`` each, as its header declares) needs more than ``budget`` bytes
    (default :func:`decode_budget`). ``hint`` replaces the advice to convert it with ``terrell tile``."""
    limit = decode_budget() if budget is None else budget
    needed = int(width) * int(height) * int(channels) * int(sample_bytes)
    if needed <= limit:
        return
    kind = _CHANNELS.get(int(channels), f"{channels}-channel")
    if hint is None:
        tiled = file.with_name(file.stem + ("-tiled.tif" if file.suffix.lower() in (".tif", ".tiff") else ".tif"))
        hint = f"convert it with `terrell tile {file} -o {tiled}` and render from that"
    raise InputError(
        f"'{file}': {width}×{height} {kind} needs {format_bytes(needed)} decoded, more than the "
        f"{format_bytes(limit)} budget ({DECODE_BUDGET_VARIABLE}); {hint}"
    )


def whole_decode_hint(file: Path) -> str:
    """The advice for a file that ``terrell tile`` itself must decode whole (JPEG, PNG, OpenEXR,
    Radiance: no band of their rows is decoded alone by OpenCV or OpenEXR)."""
    return (
        f"{file.suffix.lstrip('.').upper() or 'this format'} is decoded whole, "
        "so `terrell tile` needs that much memory too: "
        f"give it --budget (or set {DECODE_BUDGET_VARIABLE}) where the memory is there"
    )


def _budget(variable: str, default: int) -> int:
    text = os.environ.get(variable, "").strip()
    if not text:
        return default
    try:
        return parse_size(text)
    except ValueError as error:
        raise InputError(f"{variable}: {error}") from None

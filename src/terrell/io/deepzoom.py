"""Deep Zoom image descriptors (``.dzi``): the XML that says how a Deep Zoom pyramid is tiled.

A ``NAME.dzi`` file describes tiles in ``NAME_files/LEVEL/COLUMN_ROW.FORMAT``: level L of
0 … ⌈log2 max(W, H)⌉ is the image scaled to ⌈W / 2^(max − L)⌉ × ⌈H / 2^(max − L)⌉ (the last level is the
image itself), cut into tiles of ``TileSize`` pixels, each with ``Overlap`` extra pixels on every side
that has a neighbour. The tiles are read by :mod:`terrell.io.tiled`; this module only parses the
descriptor (its size is what :func:`terrell.io.images.read_image_size` reports for it).

References
----------
- Microsoft, *Deep Zoom File Format Overview* (DZI schema ``http://schemas.microsoft.com/deepzoom/2008``).
- OpenSeadragon, ``DziTileSource`` (the levels and the tile overlap as viewers read them).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import NamedTuple

from terrell.errors import InputError
from terrell.io._files import os_reason

__all__ = ["DeepZoomInfo", "read_dzi"]

#: A descriptor is a few hundred bytes: a larger one is not a descriptor (and XML is not parsed
#: from files of any size).
_MAX_DESCRIPTOR_BYTES = 1 << 16

#: Most pixels along a side (2³¹: DZI levels past that would need more than 31 levels).
_MAX_SIDE = 1 << 31


class DeepZoomInfo(NamedTuple):
    """A ``.dzi`` descriptor: the image's size, its tiles and where they are."""

    width: int
    height: int
    tile_size: int
    overlap: int
    format: str  # "jpg", "jpeg" or "png"
    tiles: Path  # the NAME_files folder

    @property
    def max_level(self) -> int:
        """The DZI level that is the image itself."""
        return max(0, math.ceil(math.log2(max(self.width, self.height))))

    def level_size(self, level: int) -> tuple[int, int]:
        """(width, height) of DZI level ``level`` (0 … :attr:`max_level`)."""
        scale = 1 << (self.max_level - level)
        return -(-self.width // scale), -(-self.height // scale)


def read_dzi(path: str | Path) -> DeepZoomInfo:
    """Parse a ``.dzi`` file; InputError (one line naming it) for anything it does not say plainly."""
    file = Path(path)
    try:
        with open(file, "rb") as stream:
            data = stream.read(_MAX_DESCRIPTOR_BYTES + 1)
    except OSError as error:
        raise InputError(f"cannot read '{file}': {os_reason(error)}") from None
    if len(data) > _MAX_DESCRIPTOR_BYTES:
        raise InputError(f"cannot read '{file}': not a Deep Zoom descriptor (more than {_MAX_DESCRIPTOR_BYTES} bytes)")
    if b"<!ENTITY" in data or b"<!DOCTYPE" in data:
        raise InputError(f"cannot read '{file}': not a Deep Zoom descriptor (it declares a DOCTYPE or entities)")
    try:
        root = ElementTree.fromstring(data)
    except ElementTree.ParseError as error:
        raise InputError(f"cannot read '{file}': not a Deep Zoom descriptor (XML: {error})") from None
    name = lambda element: element.tag.rsplit("}", 1)[-1]  # noqa: E731 - the tag without its namespace
    size = next((child for child in root if name(child) == "Size"), None)
    if name(root) != "Image" or size is None:
        raise InputError(f"cannot read '{file}': not a Deep Zoom descriptor (expected <Image> holding <Size>)")
    try:
        width, height = int(size.attrib["Width"]), int(size.attrib["Height"])
        tile_size, overlap = int(root.attrib["TileSize"]), int(root.attrib.get("Overlap", "0"))
        form = root.attrib["Format"].lower()
    except (KeyError, ValueError) as error:
        raise InputError(
            f"cannot read '{file}': not a Deep Zoom descriptor (bad or missing attribute {error})"
        ) from None
    if not (
        0 < width <= _MAX_SIDE and 0 < height <= _MAX_SIDE and 0 < tile_size <= 1 << 16 and 0 <= overlap < tile_size
    ):
        raise InputError(
            f"cannot read '{file}': a Deep Zoom image of {width}x{height} in tiles of {tile_size} "
            f"with overlap {overlap} is not one terrell reads"
        )
    if form not in ("jpg", "jpeg", "png"):
        raise InputError(f"cannot read '{file}': Deep Zoom tiles in {form!r} are not supported (expected jpg or png)")
    return DeepZoomInfo(width, height, tile_size, overlap, form, file.with_name(file.stem + "_files"))

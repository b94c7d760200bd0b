"""Image input and output: linear Rec.709 float32 in, atomic writes out (DESIGN.md §4).

See :mod:`terrell.io.images` for the formats and :mod:`terrell.io.atomic` for the write guarantee.
"""

from terrell.io.atomic import atomic_path
from terrell.io.images import (
    SUPPORTED_INPUT_EXTENSIONS,
    SUPPORTED_OUTPUT_EXTENSIONS,
    read_image,
    write_image,
)

__all__ = [
    "SUPPORTED_INPUT_EXTENSIONS",
    "SUPPORTED_OUTPUT_EXTENSIONS",
    "atomic_path",
    "read_image",
    "write_image",
]

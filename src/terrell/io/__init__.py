"""Image input and output: linear Rec.709 float32 in, atomic writes out (docs/design.md §4).

See :mod:`terrell.io.images` for the formats and :mod:`terrell.io.atomic` for the write guarantee.
"""

from terrell.io.atomic import atomic_path
from terrell.io.images import (
    SUPPORTED_INPUT_EXTENSIONS,
    SUPPORTED_OUTPUT_EXTENSIONS,
    read_image,
    write_image,
)
from terrell.io.spectral_exr import is_spectral_exr, read_spectral_exr, write_spectral_exr

__all__ = [
    "SUPPORTED_INPUT_EXTENSIONS",
    "SUPPORTED_OUTPUT_EXTENSIONS",
    "atomic_path",
    "is_spectral_exr",
    "read_image",
    "read_spectral_exr",
    "write_image",
    "write_spectral_exr",
]

"""The command line's check of an output path before any work: one place for what every command that
writes a file refuses (a missing or read-only folder, a directory in the file's place), in one line.
"""

from __future__ import annotations

import os
from pathlib import Path

from terrell.errors import OutputError

__all__ = ["check_output_place"]


def check_output_place(path: Path) -> None:
    """An OutputError now, before any work, if no file can be written at ``path``: its folder is
    missing or not writable, or ``path`` is a directory."""
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot write '{path}': directory '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot write '{path}': directory '{parent}' is not writable")
    if path.is_dir():
        raise OutputError(f"cannot write '{path}': it is a directory")

"""Exceptions raised for bad input, caught by the CLI and reported as one line on stderr."""

from __future__ import annotations

__all__ = ["TerrellError", "InputError", "OutputError"]


class TerrellError(Exception):
    """Base class of every error terrell raises on purpose."""


class InputError(TerrellError, ValueError):
    """An input file or value that cannot be used: missing, corrupt, unsupported or out of range."""


class OutputError(TerrellError, OSError):
    """An output that cannot be written (unwritable directory, unsupported format)."""

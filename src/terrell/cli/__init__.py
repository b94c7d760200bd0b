"""The ``terrell`` command line."""

from terrell.cli.main import main

__all__ = ["main"]

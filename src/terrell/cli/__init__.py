"""The ``terrell`` command line: :func:`terrell.cli.main.main` (also ``python -m terrell``).

Nothing is imported here, so ``python -m terrell.cli.main`` runs without a double import.
"""

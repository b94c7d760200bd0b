"""``python -m terrell``: the same as the ``terrell`` command."""

import sys

from terrell.cli.main import main

if __name__ == "__main__":
    sys.exit(main())

"""Make the images shown in the README and docs/guide/install.md (run: ``.venv/bin/python docs/make_readme_images.py``).

They are renders of the bundled summit panorama (CC BY-SA 3.0, see ``docs/images/NOTICE.md``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2

from terrell.cli.main import main

HERE = Path(__file__).resolve().parent / "images"


def _contact_sheet() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        if main(["demo", "-o", tmp, "--size", "640x360"]) != 0:
            raise SystemExit("terrell demo failed")
        sheet = cv2.imread(str(Path(tmp) / "contact-sheet.png"))
        cv2.imwrite(str(HERE / "summit-contact-sheet.jpg"), sheet, [cv2.IMWRITE_JPEG_QUALITY, 85])


if __name__ == "__main__":
    _contact_sheet()

"""The gigapixel picture (guide): the view behind a camera at β = 0.99 from an 8K and a 64K panorama, each
with the default filter (bilinear where the panorama is magnified) and with Lanczos-3.

The panoramas are ``benchmarks/gigapixel_source.py``'s synthetic scene (the bundled photo enlarged, a
resolution chart straight behind: no panorama this large ships with terrell), made once into
``--folder`` (the 64K one takes a few minutes and 3.5 GB of disk; ``benchmarks/bench_paged.py`` uses
the same folder). The 64K one is paged (it does not fit the texture budget); the 8K one is held whole.
Each panel is the 1920×1080 render scaled to 960×540, labelled.

Usage: ``.venv/bin/python docs/make_gigapixel_images.py [--folder DIR]`` (writes
``docs/images/rear-gigapixel.jpg``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import cv2
import numpy as np

import terrell

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "benchmarks"))
from gigapixel_source import write_gigapixel  # noqa: E402

#: bench_paged.py's view: looking back while moving ahead at β = 0.99 (D = 14.1 at the centre).
VIEW = dict(beta=0.99, heading_deg=(0.0, 0.0), look_deg=(180.0, 0.0, 0.0), size=(1920, 1080), fov_deg=90.0)
PANEL = (960, 540)


def _label(image: np.ndarray, text: str) -> np.ndarray:
    """The panel with ``text`` on a dark bar along its top."""
    out = image.copy()
    cv2.rectangle(out, (0, 0), (out.shape[1], 34), (30, 30, 30), thickness=-1)
    cv2.putText(out, text, (12, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (240, 240, 240), 1, cv2.LINE_AA)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--folder",
        type=Path,
        default=Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "terrell-bench",
    )
    args = parser.parse_args()
    args.folder.mkdir(parents=True, exist_ok=True)
    sources = {"8192x4096": 4096, "65536x32768": 32768}
    panels = []
    for name, height in sources.items():
        path = args.folder / f"synthetic-{name}.tif"
        if not path.exists():
            print(f"writing {path} (once) …", file=sys.stderr)
            write_gigapixel(path, height)
        panorama = terrell.load_panorama(str(path))
        held = "paged" if panorama.paged else "in memory"
        for sampling, filter_name in (("anisotropic", "bilinear (default)"), ("lanczos", "Lanczos-3")):
            image = terrell.render(panorama, sampling=sampling, **VIEW)
            small = cv2.resize(image, PANEL, interpolation=cv2.INTER_AREA)
            panels.append(_label(small, f"{name} ({held}), {filter_name}, looking back at beta = 0.99"))
    sheet = np.vstack([np.hstack(panels[:2]), np.hstack(panels[2:])])
    target = HERE / "images" / "rear-gigapixel.jpg"
    cv2.imwrite(str(target), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 88])
    print(f"wrote {target}")


if __name__ == "__main__":
    main()

"""Golden hashes: a guard for moves that must not change a single output bit.

Restructuring (moving code between modules, splitting files) must leave every output as it was. This
script computes SHA-256 hashes of a set of outputs made only through public interfaces — renders in
every effect, spectral model, projection, sampling mode and source kind, a 360° film, a stitched rig
and the viewer's payloads — and writes them (``--write FILE``) or compares them with a file written
before (``--check FILE``: prints what differs, exit status 1 if anything does).

The hashes hold on one machine and one set of package versions: the compiled loops target the CPU
they run on (fused multiply-adds where it has them), and the encoders may differ between releases.
Record them on the machine that will check them, before the first move (``tools/golden-hashes.json``
holds the set recorded before the moves of docs/design.md §8, with the commit and machine):

    .venv/bin/python tools/golden_hashes.py --write /tmp/golden-before.json
    ... move code ...
    .venv/bin/python tools/golden_hashes.py --check /tmp/golden-before.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numba
import numpy as np

import terrell

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "tests" / "data"

#: Small outputs: enough pixels to exercise every path, quick enough to run before and after each move.
SIZE = (160, 90)

#: A short 360° film: accelerating, full colour, auto exposure, MP4 with the spherical metadata.
_SCENE = """
[source]
panorama = "{panorama}"

[motion]
kind = "accelerate"
reach_beta = 0.9
in_proper_time_s = 1.0

[camera]
projection = "equirect"
size = [128, 64]

[colour]
effects = "full"
exposure_ev = "auto"
tonemap = "aces"

[film]
duration_s = 0.5
fps = 8

[output]
path = "{output}"
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, metavar="FILE", help="write the hashes to FILE")
    group.add_argument("--check", type=Path, metavar="FILE", help="compare with the hashes in FILE")
    args = parser.parse_args()
    hashes = _hashes()
    if args.write:
        provenance = {
            "_recorded": f"{_commit()} on {platform.machine()} {platform.processor() or ''} ({os.cpu_count()} cores), "
            f"numpy {np.__version__}, numba {numba.__version__}, OpenCV {cv2.__version__}"
        }
        args.write.write_text(json.dumps(provenance | hashes, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(hashes)} hashes to {args.write}")
        return 0
    recorded = {k: v for k, v in json.loads(args.check.read_text()).items() if not k.startswith("_")}
    differ = sorted(k for k in recorded.keys() | hashes.keys() if recorded.get(k) != hashes.get(k))
    for key in differ:
        print(f"differs: {key} ({recorded.get(key, 'absent')[:12]} → {hashes.get(key, 'absent')[:12]})")
    print(f"{len(hashes) - len(differ)} of {len(recorded.keys() | hashes.keys())} outputs bit-identical")
    return 1 if differ else 0


def _commit() -> str:
    done = subprocess.run(["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True, text=True)
    return done.stdout.strip() or "an unknown commit"


def _digest(*parts) -> str:
    """SHA-256 of arrays (their dtype, shape and bytes) and byte strings."""
    sha = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            sha.update(f"{part.dtype.str}{part.shape}".encode())
            sha.update(np.ascontiguousarray(part).tobytes())
        else:
            sha.update(part if isinstance(part, bytes) else str(part).encode())
    return sha.hexdigest()


def _hashes() -> dict[str, str]:
    out: dict[str, str] = {}
    summit = str(terrell.bundled_panorama_path())
    renders = {
        "geometry": dict(),
        "searchlight": dict(effects="searchlight"),
        "doppler": dict(effects="doppler"),
        "equirect": dict(projection="equirect", size=(128, 64)),
        "fisheye": dict(projection="fisheye", fov_deg=180.0, size=(96, 96)),
        "bilinear": dict(sampling="bilinear"),
        "trilinear": dict(sampling="trilinear"),
        "supersample 2": dict(supersample=2),
        "linear": dict(encoding="linear"),
        "look and heading": dict(look_deg=(120.0, -20.0, 10.0), heading_deg=(30.0, 5.0)),
        "velocity vector": dict(beta=[0.3, 0.1, 0.6]),
        "reinhard, exposure": dict(tonemap="reinhard", exposure_ev=-1.0),
    }
    for spectrum in ("dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid"):
        renders[f"full {spectrum}"] = dict(effects="full", spectrum=spectrum)
    for name, kwargs in renders.items():
        out[f"render {name}"] = _digest(terrell.render(summit, **(dict(beta=0.9, size=SIZE) | kwargs)))
    # Other source kinds: an HDR file, a cube-face folder, a spectral blackbody panorama, a temperature map.
    out["render hdr file"] = _digest(
        terrell.render(str(DATA / "hdr" / "quarry_01_1k.hdr"), beta=0.6, size=SIZE, encoding="linear")
    )
    out["render cube folder"] = _digest(terrell.render(str(DATA / "cube-summit"), beta=0.6, size=SIZE))
    blackbody = terrell.blackbody_panorama(np.full((32, 64), 5800.0))
    out["render blackbody"] = _digest(terrell.render(blackbody, beta=0.5, size=SIZE, effects="full", encoding="linear"))
    temperatures = terrell.TemperaturePanorama(np.linspace(2000.0, 20000.0, 32)[:, None].repeat(64, axis=1))
    out["render temperature"] = _digest(
        terrell.render(temperatures, beta=0.9, size=SIZE, effects="full", encoding="linear")
    )
    with tempfile.TemporaryDirectory(prefix="terrell-golden-") as tmp:
        out.update(_film(Path(tmp), summit))
        out.update(_stitch(Path(tmp)))
    out.update(_viewer(summit))
    return out


def _film(tmp: Path, summit: str) -> dict[str, str]:
    scene = tmp / "film.toml"
    video = tmp / "film.mp4"
    scene.write_text(_SCENE.format(panorama=summit, output=video))
    subprocess.run([sys.executable, "-m", "terrell", "movie", str(scene)], check=True, capture_output=True)
    return {"film mp4": _digest(video.read_bytes())}


def _stitch(tmp: Path) -> dict[str, str]:
    photos = sorted(str(p) for p in (DATA / "stitching" / "arches").glob("JDW_03*.jpg"))
    rig = tmp / "arches.toml"
    subprocess.run(
        [sys.executable, "-m", "terrell", "calibrate", *photos, "-o", str(rig)], check=True, capture_output=True
    )
    stitched = tmp / "arches.exr"
    coverage = tmp / "coverage.png"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "terrell",
            "stitch",
            str(rig),
            "-o",
            str(stitched),
            "--height",
            "256",
            "--coverage",
            str(coverage),
        ],
        check=True,
        capture_output=True,
    )
    return {
        "stitch rig file": _digest(rig.read_text().replace(str(DATA), "DATA")),
        "stitch panorama": _digest(cv2.imread(str(stitched), cv2.IMREAD_UNCHANGED)),
        "stitch coverage": _digest(cv2.imread(str(coverage), cv2.IMREAD_UNCHANGED)),
    }


def _viewer(summit: str) -> dict[str, str]:
    """The viewer's site for the summit as its levels (the page's own decode of a JPEG is the file itself,
    hashed above): its description and every data file, the colour tables of every model included."""
    from terrell.sources import panorama_from_file
    from terrell.viewer.site import SITE_JSON, Site

    site = Site(panorama_from_file(summit), name="summit")
    out = {"viewer site.json": _digest(site.data_file(SITE_JSON))}
    for path in site.data_paths():
        group = path.rsplit("/", 1)[0] if "/tables/" in path and path.count("/") > 2 else path
        out.setdefault(f"viewer {group}", [])
        out[f"viewer {group}"].append(site.data_file(path))
    return {key: (value if isinstance(value, str) else _digest(*value)) for key, value in out.items()}


if __name__ == "__main__":
    sys.exit(main())

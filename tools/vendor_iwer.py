"""Vendor Meta's Immersive Web Emulation Runtime (IWER) for the viewer's WebXR tests.

IWER (npm ``iwer``, MIT) emulates a WebXR headset in a plain browser; the viewer tests inject its
UMD build into headless Chromium to drive the viewer's "Enter VR" path. It is a test-only file:
nothing in the package loads it and nothing here needs Node at test time. This script (standard
library only) needs ``npm`` on PATH and the npm registry, and only when it is run.

What it does: ``npm pack`` the pinned tarballs into a temporary directory, check each one's sha512
against the integrity pinned below (the registry's ``dist.integrity``), read the files straight out
of the tarballs (nothing is extracted to disk) and write ``tests/viewer/vendor/iwer/``:

* ``iwer.min.js``  — ``package/build/iwer.min.js`` of iwer 2.5.0, byte for byte (the UMD build;
  it defines the global ``IWER``);
* ``LICENSE``      — iwer's MIT licence;
* ``licenses/``    — the licences of what that bundle inlines: gl-matrix 3.4.4 (MIT, imported by
  iwer itself), webxr-layers-polyfill 1.1.0 (Apache-2.0) and the gl-matrix 3.4.3 (MIT) that the
  polyfill's own prebuilt module inlines (its ``@license`` banner is kept in the bundle);
* ``NOTICE.md``    — what the files are, versions, licences, sources, hashes and how to redo this.

Usage::

    python tools/vendor_iwer.py            # (re)write tests/viewer/vendor/iwer/
    python tools/vendor_iwer.py --check    # exit 1, listing the differences, if the folder differs

The output depends only on the pinned tarballs, so ``--check`` is exact (byte comparison, and no
file may be missing or extra).
"""

from __future__ import annotations

import argparse
import base64
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

__all__ = ["IWER", "DEPENDENCIES", "VENDOR_DIR", "expected_files", "main"]


@dataclass(frozen=True)
class Pin:
    """One npm tarball: name, exact version, the registry's sha512 integrity, licence."""

    name: str
    version: str
    integrity: str
    license: str
    source: str

    @property
    def spec(self) -> str:
        return f"{self.name}@{self.version}"

    @property
    def tarball_url(self) -> str:
        return f"https://registry.npmjs.org/{self.name}/-/{self.name}-{self.version}.tgz"


#: The runtime itself (``npm view iwer@2.5.0 dist.integrity``).
IWER = Pin(
    "iwer",
    "2.5.0",
    "sha512-grq7iMyWo4s2DYnATKLPPoAByhcNuwLjMHHOILrFU9q8EGHIEzHyUuq1mz+9Xqy6+xrYPn3Ho8Z9eymZCE+D6w==",
    "MIT",
    "https://github.com/meta-quest/immersive-web-emulation-runtime",
)

#: What build/iwer.min.js inlines, each with the licence file taken from its own tarball and the
#: name it is written under in ``licenses/``. gl-matrix appears twice in the bundle: 3.4.4 from
#: iwer's own ``import 'gl-matrix'`` (iwer asks for ^3.4.4; that copy uses ``Math.sqrt`` in
#: vec3.length, new in 3.4.4) and 3.4.3 inlined, with its ``@license`` banner, in
#: webxr-layers-polyfill's prebuilt ``build/webxr-layers-polyfill.module.js``.
DEPENDENCIES: tuple[tuple[Pin, str, str], ...] = (
    (
        Pin(
            "gl-matrix",
            "3.4.4",
            "sha512-latSnyDNt/8zYUB6VIJ6PCh2jBjJX6gnDsoCZ7LyW7GkqrD51EWwa9qCoGixj8YqBtETQK/xY7OmpTF8xz1DdQ==",
            "MIT",
            "https://github.com/toji/gl-matrix",
        ),
        "package/LICENSE.md",
        "licenses/gl-matrix-3.4.4-LICENSE.md",
    ),
    (
        Pin(
            "webxr-layers-polyfill",
            "1.1.0",
            "sha512-GqWE6IFlut8a1Lnh9t1RPnOXud1rZ7wLPvWp7mqTDOYtgorXqlNMhEnI9EqjU33grBx0v3jm0Oc13opkAdmgMQ==",
            "Apache-2.0",
            "https://github.com/immersive-web/webxr-layers-polyfill",
        ),
        "package/LICENSE",
        "licenses/webxr-layers-polyfill-1.1.0-LICENSE",
    ),
    (
        Pin(
            "gl-matrix",
            "3.4.3",
            "sha512-wcCp8vu8FT22BnvKVPjXa/ICBWRq/zjFfdofZy1WSpQZpphblv12/bOQLBC1rMM7SGOFS9ltVmKOHil5+Ml7gA==",
            "MIT",
            "https://github.com/toji/gl-matrix",
        ),
        "package/LICENSE.md",
        "licenses/gl-matrix-3.4.3-LICENSE.md",
    ),
)

#: Files taken from the iwer tarball: (path in the tarball, path in the vendor folder).
IWER_FILES = (("package/build/iwer.min.js", "iwer.min.js"), ("package/LICENSE", "LICENSE"))

#: The vendor folder, relative to this script's repository.
VENDOR_DIR = Path(__file__).resolve().parents[1] / "tests" / "viewer" / "vendor" / "iwer"


class VendorError(RuntimeError):
    """npm failed, or a tarball is not what was pinned."""


def _sri_sha512(data: bytes) -> str:
    return "sha512-" + base64.b64encode(hashlib.sha512(data).digest()).decode("ascii")


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _npm() -> str:
    npm = shutil.which("npm")
    if npm is None:
        raise VendorError("npm not found on PATH (it is needed to fetch the pinned tarballs)")
    return npm


def fetch(pin: Pin, into: Path) -> bytes:
    """``npm pack`` one pinned tarball into ``into``; return its bytes once its sha512 matches."""
    cmd = [_npm(), "pack", pin.spec, "--json", "--ignore-scripts", "--pack-destination", str(into)]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=into)
    if proc.returncode != 0:
        raise VendorError(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr.strip()}")
    try:
        filename = json.loads(proc.stdout)[0]["filename"]
    except (ValueError, LookupError, TypeError) as exc:
        raise VendorError(f"could not read npm pack's JSON output for {pin.spec}: {exc}") from exc
    # npm ≥ 7 names scoped tarballs "scope-name-version.tgz"; none of ours is scoped.
    data = (into / Path(filename).name).read_bytes()
    got = _sri_sha512(data)
    if got != pin.integrity:
        raise VendorError(f"{pin.spec}: tarball integrity {got} != pinned {pin.integrity}")
    return data


def _member(tgz: bytes, name: str, spec: str) -> bytes:
    """One regular file's bytes out of a gzipped tarball held in memory."""
    with tarfile.open(fileobj=io.BytesIO(tgz), mode="r:gz") as tar:
        try:
            info = tar.getmember(name)
        except KeyError:
            raise VendorError(f"{spec}: the tarball has no {name}") from None
        if not info.isfile():
            raise VendorError(f"{spec}: {name} in the tarball is not a regular file")
        handle = tar.extractfile(info)
        assert handle is not None
        return handle.read()


def _notice(files: dict[str, bytes]) -> bytes:
    deps = "\n".join(
        f"| {pin.spec} | {pin.license} | `{dest}` | <{pin.tarball_url}> | `{pin.integrity}` |"
        for pin, _src, dest in DEPENDENCIES
    )
    sums = "\n".join(f"| `{name}` | `{_sha256(data)}` |" for name, data in sorted(files.items()))
    text = f"""# Vendored: IWER {IWER.version} (test-only)

`iwer.min.js` is `build/iwer.min.js` from the npm package **iwer {IWER.version}**, Meta's
Immersive Web Emulation Runtime, copied byte for byte. It is the UMD build: loaded as a classic
script it defines the global `IWER` (`IWER.XRDevice`, `IWER.metaQuest3`, …). The
viewer's browser tests inject it into headless Chromium (Playwright's `page.add_init_script`) to
emulate a headset, e.g. `new IWER.XRDevice(IWER.metaQuest3).installRuntime({{forceInstall: true}})`
(Chromium has its own `navigator.xr`, hence `forceInstall`). Nothing in the terrell package loads
it, ships it or needs Node.

- Package: `{IWER.spec}`, licence {IWER.license} (`LICENSE`, copied from the tarball)
- Source: <{IWER.source}>
- Tarball: <{IWER.tarball_url}>
- Integrity (sha512, as `npm view {IWER.spec} dist.integrity` gives it): `{IWER.integrity}`

## What the bundle contains, and the licences here

The bundle inlines, besides IWER itself (MIT, © Meta Platforms, Inc. and affiliates):

| package | licence | licence file here | tarball | integrity |
|---|---|---|---|---|
{deps}

gl-matrix is in the bundle twice: 3.4.4 from IWER's own `import … from 'gl-matrix'` (IWER depends
on `^3.4.4`), and 3.4.3, which webxr-layers-polyfill 1.1.0's prebuilt module inlines with its
`@license` banner. The two gl-matrix licences differ only in the copyright years. The banners of
webxr-layers-polyfill (Apache-2.0) and gl-matrix 3.4.3 (MIT) are also kept inside `iwer.min.js`.
webxr-layers-polyfill's tarball carries no NOTICE file. Each licence file is copied unchanged from
its package's tarball.

## Regenerating

    python tools/vendor_iwer.py            # re-fetch (npm pack) and rewrite this folder
    python tools/vendor_iwer.py --check    # exit 1 and list the differences if this folder differs

The script (standard library only; it needs `npm` and the npm registry when run) fetches the
tarballs above with `npm pack` into a temporary directory, checks each against the sha512 pinned in
it and reads the files straight out of the tarballs. This file is written by it too.
To move to another IWER version, change the pins in `tools/vendor_iwer.py` (the version and
`npm view iwer@VERSION dist.integrity`, and the dependencies' if the bundle changes) and rerun it.

## Files (sha256)

| file | sha256 |
|---|---|
{sums}
"""
    return text.encode("utf-8")


def expected_files(workdir: Path) -> dict[str, bytes]:
    """Every file the vendor folder should hold (relative POSIX path → bytes), from the tarballs."""
    files: dict[str, bytes] = {}
    tgz = fetch(IWER, workdir)
    for src, dest in IWER_FILES:
        files[dest] = _member(tgz, src, IWER.spec)
    for pin, src, dest in DEPENDENCIES:
        files[dest] = _member(fetch(pin, workdir), src, pin.spec)
    files["NOTICE.md"] = _notice(files)
    return files


def _present(root: Path) -> dict[str, Path]:
    if not root.is_dir():
        return {}
    return {p.relative_to(root).as_posix(): p for p in root.rglob("*") if p.is_file() or p.is_symlink()}


def check(root: Path, files: dict[str, bytes]) -> list[str]:
    """The differences between ``root`` and ``files``, one line each (empty when they agree)."""
    problems = []
    present = _present(root)
    for name, data in sorted(files.items()):
        path = present.get(name)
        if path is None:
            problems.append(f"missing: {name}")
        elif path.is_symlink():
            problems.append(f"is a symlink: {name}")
        else:
            have = path.read_bytes()
            if have != data:
                problems.append(
                    f"differs: {name} ({len(have)} bytes, sha256 {_sha256(have)}; "
                    f"expected {len(data)} bytes, sha256 {_sha256(data)})"
                )
    for name in sorted(set(present) - set(files)):
        problems.append(f"unexpected: {name}")
    return problems


def write(root: Path, files: dict[str, bytes]) -> None:
    """Make ``root`` hold exactly ``files`` (each written atomically; strays removed)."""
    root.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        dest = root / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=f".{dest.name}.")
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
            os.chmod(tmp, 0o644)
            os.replace(tmp, dest)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    for name, path in _present(root).items():
        if name not in files:
            path.unlink()
    for folder in sorted((p for p in root.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        if not any(folder.iterdir()):
            folder.rmdir()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare, write nothing; exit 1 on any difference")
    parser.add_argument("--dir", type=Path, default=VENDOR_DIR, help=f"vendor folder (default {VENDOR_DIR})")
    args = parser.parse_args(argv)
    try:
        with tempfile.TemporaryDirectory(prefix="vendor-iwer-") as tmp:
            files = expected_files(Path(tmp))
    except VendorError as exc:
        print(f"vendor_iwer: {exc}", file=sys.stderr)
        return 2
    if args.check:
        problems = check(args.dir, files)
        if problems:
            print(f"vendor_iwer: {args.dir} does not match {IWER.spec} ({IWER.integrity}):", file=sys.stderr)
            for line in problems:
                print(f"  {line}", file=sys.stderr)
            print("rerun: python tools/vendor_iwer.py", file=sys.stderr)
            return 1
        print(f"vendor_iwer: {args.dir} matches {IWER.spec} ({len(files)} files)")
        return 0
    write(args.dir, files)
    print(f"vendor_iwer: wrote {len(files)} files to {args.dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

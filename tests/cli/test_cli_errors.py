"""``terrell`` command line: every failure is one ``terrell: error: …`` line on stderr, a non-zero exit
status, no traceback, and no (half-written or temporary) output left behind.

Inputs are tiny panoramas written here (64×32), and renders that get as far as the renderer are
32×18, so the whole module runs in a few seconds.
"""

from __future__ import annotations

import importlib
import os
import resource
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import OpenEXR
import pytest

from terrell.cli.main import main
from terrell.io.images import read_image

SMALL = ["--size", "32x18"]


# --- fixtures ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> SimpleNamespace:
    """Input files, good and bad, in one directory that the tests only read."""
    d = tmp_path_factory.mktemp("inputs")
    rng = np.random.default_rng(12345)
    pano = d / "pano.png"
    assert cv2.imwrite(str(pano), rng.integers(0, 256, (32, 64, 3), dtype=np.uint8))
    wide = d / "wide.png"  # 3:1
    assert cv2.imwrite(str(wide), rng.integers(0, 256, (32, 96, 3), dtype=np.uint8))
    square = d / "square.png"  # 1:1
    assert cv2.imwrite(str(square), rng.integers(0, 256, (32, 32, 3), dtype=np.uint8))
    corrupt_jpg = d / "corrupt.jpg"
    corrupt_jpg.write_bytes(rng.bytes(2000))
    corrupt_exr = d / "corrupt.exr"
    corrupt_exr.write_bytes(b"\x76\x2f\x31\x01" + rng.bytes(2000))  # EXR magic, then garbage
    empty = d / "empty.png"
    empty.write_bytes(b"")
    gif = d / "anim.gif"
    gif.write_bytes(b"GIF89a\x01\x00\x01\x00\x00\x00\x00;")
    xyz = d / "data.xyz"
    xyz.write_bytes(b"1 2 3\n4 5 6\n")
    nofaces = d / "nofaces"
    nofaces.mkdir()
    assert cv2.imwrite(str(nofaces / "face0.png"), rng.integers(0, 256, (8, 8, 3), dtype=np.uint8))
    grey = np.full((32, 64), 0.18, dtype=np.float32)
    exr = d / "pano.exr"
    OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
        {"R": grey, "G": grey, "B": grey},
    ).write(str(exr))
    return SimpleNamespace(
        dir=d,
        pano=pano,
        exr=exr,
        wide=wide,
        square=square,
        corrupt_jpg=corrupt_jpg,
        corrupt_exr=corrupt_exr,
        empty=empty,
        gif=gif,
        xyz=xyz,
        nofaces=nofaces,
        missing=d / "missing.png",
    )


@pytest.fixture
def out_dir(tmp_path) -> Path:
    d = tmp_path / "out"
    d.mkdir()
    return d


# --- helpers -------------------------------------------------------------------------------------


def listing(directory: Path) -> set[str]:
    return {p.name for p in directory.iterdir()}


def assert_one_error_line(code: int, err: str, *names: str) -> str:
    """A non-zero status and exactly one non-empty ``terrell: error:`` line naming each of ``names``."""
    assert code != 0, f"expected a failure, got status {code} (stderr: {err!r})"
    assert "Traceback" not in err, err
    lines = err.splitlines()
    assert len(lines) == 1, f"expected exactly one line on stderr, got {len(lines)}: {err!r}"
    line = lines[0]
    assert line.strip(), "the error line is empty"
    assert line.startswith("terrell: error:"), line
    assert len(line) > len("terrell: error: "), line
    for name in names:
        assert name in line, f"{name!r} not named in {line!r}"
    return line


def assert_nothing_left(directory: Path, before: set[str]) -> None:
    """``directory`` holds exactly what it held before: no output, no hidden temporary files."""
    after = listing(directory)
    hidden = sorted(n for n in after if n.startswith("."))
    assert not hidden, f"temporary files left behind: {hidden}"
    assert after == before, f"new files: {sorted(after - before)}, removed: {sorted(before - after)}"


def run_main(capsys, argv: list[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# --- render: bad inputs, values and outputs --------------------------------------------------------

#: (id, arguments after "render"; {in}, {pano}, {out} … are filled in, names the message must contain)
#: {out} is OUT/view.png unless the arguments name another output.
CASES = [
    # input files
    ("missing-input", ["{missing}", "-o", "{out}"], ["missing.png"]),
    ("directory-without-cube-faces", ["{nofaces}", "-o", "{out}"], ["nofaces"]),
    ("corrupt-jpeg", ["{corrupt_jpg}", "-o", "{out}"], ["corrupt.jpg"]),
    ("corrupt-exr", ["{corrupt_exr}", "-o", "{out}"], ["corrupt.exr"]),
    ("empty-file", ["{empty}", "-o", "{out}"], ["empty.png"]),
    ("unsupported-input-gif", ["{gif}", "-o", "{out}"], ["anim.gif", ".gif"]),
    ("unsupported-input-xyz", ["{xyz}", "-o", "{out}"], ["data.xyz", ".xyz"]),
    ("panorama-3-to-1", ["{wide}", "-o", "{out}", *SMALL], ["wide.png", "2:1"]),
    ("panorama-1-to-1", ["{square}", "-o", "{out}", *SMALL], ["square.png", "2:1"]),
    # speed
    ("beta-1", ["{pano}", "-o", "{out}", "--beta", "1", *SMALL], ["--beta"]),
    ("beta-1.5", ["{pano}", "-o", "{out}", "--beta", "1.5", *SMALL], ["--beta"]),
    ("beta-minus-1", ["{pano}", "-o", "{out}", "--beta", "-1", *SMALL], ["--beta"]),
    ("beta-minus-1-equals", ["{pano}", "-o", "{out}", "--beta=-1", *SMALL], ["--beta"]),
    ("beta-nan", ["{pano}", "-o", "{out}", "--beta", "nan", *SMALL], ["--beta"]),
    ("beta-inf", ["{pano}", "-o", "{out}", "--beta", "inf", *SMALL], ["--beta"]),
    ("beta-abc", ["{pano}", "-o", "{out}", "--beta", "abc", *SMALL], ["--beta", "abc"]),
    # size
    ("size-0x10", ["{pano}", "-o", "{out}", "--size", "0x10"], ["--size", "0x10"]),
    ("size-10", ["{pano}", "-o", "{out}", "--size", "10"], ["--size", "10"]),
    ("size-100000x10", ["{pano}", "-o", "{out}", "--size", "100000x10"], ["--size", "100000x10"]),
    ("size-axb", ["{pano}", "-o", "{out}", "--size", "axb"], ["--size", "axb"]),
    ("size-negative", ["{pano}", "-o", "{out}", "--size=-32x18"], ["--size"]),
    # angles
    ("look-too-few", ["{pano}", "-o", "{out}", "--look", "1,2", *SMALL], ["--look", "1,2"]),
    ("look-too-many", ["{pano}", "-o", "{out}", "--look", "1,2,3,4", *SMALL], ["--look"]),
    ("look-pitch-out-of-range", ["{pano}", "-o", "{out}", "--look", "0,100,0", *SMALL], ["--look", "pitch"]),
    ("heading-pitch-out-of-range", ["{pano}", "-o", "{out}", "--heading=0,-91", *SMALL], ["--heading", "pitch"]),
    ("heading-not-numbers", ["{pano}", "-o", "{out}", "--heading", "x,y", *SMALL], ["--heading", "x,y"]),
    ("look-nan", ["{pano}", "-o", "{out}", "--look=nan,0,0", *SMALL], ["--look"]),
    ("look-inf", ["{pano}", "-o", "{out}", "--look=0,0,inf", *SMALL], ["--look"]),
    # field of view
    ("fov-0", ["{pano}", "-o", "{out}", "--fov", "0", *SMALL], ["--fov"]),
    ("fov-minus-10", ["{pano}", "-o", "{out}", "--fov", "-10", *SMALL], ["--fov"]),
    ("fov-nan", ["{pano}", "-o", "{out}", "--fov", "nan", *SMALL], ["--fov"]),
    ("fov-180-perspective", ["{pano}", "-o", "{out}", "--fov", "180", *SMALL], ["fov", "180"]),
    ("fov-400-fisheye", ["{pano}", "-o", "{out}", "--fov", "400", "--projection", "fisheye", *SMALL], ["fov", "400"]),
    # exposure and choices
    ("exposure-foo", ["{pano}", "-o", "{out}", "--exposure", "foo", *SMALL], ["--exposure", "foo"]),
    ("exposure-nan", ["{pano}", "-o", "{out}", "--exposure", "nan", *SMALL], ["--exposure"]),
    (
        "projection-unknown",
        ["{pano}", "-o", "{out}", "--projection", "cylindrical", *SMALL],
        ["--projection", "cylindrical"],
    ),
    ("effects-unknown", ["{pano}", "-o", "{out}", "--effects", "colour", *SMALL], ["--effects", "colour"]),
    (
        "spectrum-unknown",
        ["{pano}", "-o", "{out}", "--effects", "full", "--spectrum", "rainbow", *SMALL],
        ["--spectrum", "rainbow"],
    ),
    ("band-narrow", ["{pano}", "-o", "{out}", "--effects", "full", "--band", "400,800", *SMALL], ["--band", "400,800"]),
    ("band-malformed", ["{pano}", "-o", "{out}", "--effects", "full", "--band", "36", *SMALL], ["--band", "36"]),
    ("tonemap-unknown", ["{pano}", "-o", "{out}", "--tonemap", "filmic", *SMALL], ["--tonemap", "filmic"]),
    ("supersample-0", ["{pano}", "-o", "{out}", "--supersample", "0", *SMALL], ["supersample"]),
    ("unknown-option", ["{pano}", "-o", "{out}", "--speed", "0.5", *SMALL], ["--speed"]),
    # outputs
    ("output-missing-directory", ["{pano}", "-o", "{outdir}/nodir/view.png", *SMALL], ["nodir"]),
    ("output-bmp", ["{pano}", "-o", "{outdir}/view.bmp", *SMALL], ["view.bmp", ".bmp"]),
    ("output-gif", ["{pano}", "-o", "{outdir}/view.gif", *SMALL], ["view.gif", ".gif"]),
    ("output-no-extension", ["{pano}", "-o", "{outdir}/view", *SMALL], ["view"]),
    ("output-missing", ["{pano}", *SMALL], ["-o"]),
    ("input-missing", ["-o", "{out}", *SMALL], ["IN"]),
]


def _fill(arguments: list[str], inputs: SimpleNamespace, out_dir: Path) -> list[str]:
    names = {k: str(v) for k, v in vars(inputs).items()}
    names.update(out=str(out_dir / "view.png"), outdir=str(out_dir))
    return [a.format(**names) for a in arguments]


@pytest.mark.parametrize("arguments, names", [pytest.param(a, n, id=i) for i, a, n in CASES])
def test_render_error(capsys, inputs, out_dir, arguments, names):
    before = listing(out_dir)
    inputs_before = listing(inputs.dir)
    code, out, err = run_main(capsys, ["render", *_fill(arguments, inputs, out_dir)])
    assert_one_error_line(code, err, *names)
    assert "wrote" not in out
    assert not (out_dir / "view.png").exists()
    assert_nothing_left(out_dir, before)
    assert listing(inputs.dir) == inputs_before  # nothing written beside the inputs either


def test_render_error_output_is_existing_directory(capsys, inputs, out_dir):
    target = out_dir / "view.png"
    target.mkdir()
    before = listing(out_dir)
    code, _, err = run_main(capsys, ["render", str(inputs.pano), "-o", str(target), *SMALL])
    assert_one_error_line(code, err, "view.png", "directory")
    assert target.is_dir() and not any(target.iterdir())
    assert_nothing_left(out_dir, before)


def test_render_error_output_is_dot(capsys, inputs, out_dir, monkeypatch):
    monkeypatch.chdir(out_dir)
    code, _, err = run_main(capsys, ["render", str(inputs.pano), "-o", ".", *SMALL])
    assert_one_error_line(code, err, "'.'")
    assert_nothing_left(out_dir, set())


def test_render_error_output_directory_not_writable(capsys, inputs, out_dir, monkeypatch):
    locked = out_dir / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    if os.geteuid() == 0:
        # Permission bits do not bind root (as in CI containers): have os.open answer as the kernel
        # does for anyone else, EACCES for a new file in the locked directory.
        real_open = os.open

        def open_as_unprivileged(path, flags, mode=0o777, *args, **kwargs):
            if Path(path).parent == locked and flags & os.O_CREAT:
                raise PermissionError(13, "Permission denied", str(path))
            return real_open(path, flags, mode, *args, **kwargs)

        monkeypatch.setattr(os, "open", open_as_unprivileged)
    try:
        code, _, err = run_main(capsys, ["render", str(inputs.pano), "-o", str(locked / "view.png"), *SMALL])
        assert_one_error_line(code, err, "locked", "permission denied")
        assert_nothing_left(locked, set())
    finally:
        locked.chmod(0o755)


def test_render_error_output_directory_refuses_files(capsys, inputs):
    # procfs (Linux, where CI runs) looks writable to root, but no new file can be created there.
    code, _, err = run_main(capsys, ["render", str(inputs.pano), "-o", "/proc/terrell-view.png", *SMALL])
    assert_one_error_line(code, err, "/proc/terrell-view.png")
    assert not Path("/proc/terrell-view.png").exists()


# --- an existing output survives a failed run ------------------------------------------------------

PRECIOUS = b"precious bytes, not an image\n"


@pytest.mark.parametrize(
    "arguments, names",
    [
        pytest.param(["{corrupt_jpg}"], ["corrupt.jpg"], id="corrupt-input"),
        pytest.param(["{missing}"], ["missing.png"], id="missing-input"),
        pytest.param(["{wide}"], ["wide.png"], id="not-2-to-1"),
        pytest.param(["{pano}", "--fov", "180"], ["fov"], id="fov-rejected-by-renderer"),
        pytest.param(["{pano}", "--beta", "1.5"], ["--beta"], id="bad-beta"),
    ],
)
def test_existing_output_survives_failed_render(capsys, inputs, out_dir, arguments, names):
    target = out_dir / "view.png"
    target.write_bytes(PRECIOUS)
    before = listing(out_dir)
    argv = ["render", *_fill(arguments, inputs, out_dir), "-o", str(target), *SMALL]
    code, _, err = run_main(capsys, argv)
    assert_one_error_line(code, err, *names)
    assert target.read_bytes() == PRECIOUS
    assert_nothing_left(out_dir, before)


@pytest.mark.parametrize("suffix", [".png", ".exr"])
def test_write_failure_half_way_leaves_nothing(capsys, inputs, out_dir, suffix):
    """A write that fails after writing part of the file (as on a full disk: here the process may not
    write files past 1000 bytes, and Python ignores SIGXFSZ): one line, status != 0, the old file
    untouched, the partial temporary file gone."""
    # The same render once first: whatever it compiles and caches is written before the limit.
    warm = out_dir / f"warm{suffix}"
    assert run_main(capsys, ["render", str(inputs.pano), "-o", str(warm), *SMALL])[0] == 0
    warm.unlink()
    target = out_dir / f"view{suffix}"
    target.write_bytes(PRECIOUS)
    before = listing(out_dir)
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    resource.setrlimit(resource.RLIMIT_FSIZE, (1000, hard))
    try:
        code, out, err = run_main(capsys, ["render", str(inputs.pano), "-o", str(target), *SMALL])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
    assert_one_error_line(code, err, target.name, "too large")
    assert "wrote" not in out
    assert target.read_bytes() == PRECIOUS
    assert_nothing_left(out_dir, before)


# --- demo ----------------------------------------------------------------------------------------


def test_demo_output_is_existing_file(capsys, out_dir):
    target = out_dir / "not-a-dir.png"
    target.write_bytes(PRECIOUS)
    before = listing(out_dir)
    code, out, err = run_main(capsys, ["demo", "-o", str(target), "--size", "32x18"])
    assert_one_error_line(code, err, "not-a-dir.png")
    assert "wrote" not in out
    assert target.read_bytes() == PRECIOUS
    assert_nothing_left(out_dir, before)


def test_demo_output_below_a_file(capsys, out_dir):
    blocker = out_dir / "file.txt"
    blocker.write_bytes(PRECIOUS)
    before = listing(out_dir)
    code, _, err = run_main(capsys, ["demo", "-o", str(blocker / "sub"), "--size", "32x18"])
    assert_one_error_line(code, err, "file.txt")
    assert blocker.read_bytes() == PRECIOUS
    assert_nothing_left(out_dir, before)


@pytest.mark.parametrize("size", ["0x0", "axb", "160"])
def test_demo_bad_size(capsys, tmp_path, size):
    target = tmp_path / "demo"
    code, _, err = run_main(capsys, ["demo", "-o", str(target), "--size", size])
    assert_one_error_line(code, err, "--size")
    assert not target.exists()


def test_no_subcommand_fails(capsys):
    code = main([])
    _, err = capsys.readouterr()
    assert code != 0
    assert "Traceback" not in err


def test_unknown_subcommand(capsys):
    code, _, err = run_main(capsys, ["paint"])
    assert_one_error_line(code, err, "paint")


# --- real processes: nothing but the one line reaches stderr ---------------------------------------


def _console_script() -> list[str]:
    script = Path(sys.executable).with_name("terrell")
    if script.exists():
        return [str(script)]
    return [sys.executable, "-m", "terrell"]


@pytest.mark.parametrize(
    "command, arguments, names",
    [
        pytest.param(_console_script(), ["{corrupt_jpg}", "-o", "{out}"], ["corrupt.jpg"], id="script-corrupt-jpeg"),
        pytest.param(_console_script(), ["{pano}", "-o", "{out}", "--beta", "1.5"], ["--beta"], id="script-beta"),
        pytest.param(
            _console_script(), ["{pano}", "-o", "{out}", "--fov", "180", *SMALL], ["fov"], id="script-fov-in-renderer"
        ),
        pytest.param(
            [sys.executable, "-m", "terrell"],
            ["{pano}", "-o", "{outdir}/nodir/view.png", *SMALL],
            ["nodir"],
            id="module-missing-output-directory",
        ),
    ],
)
def test_subprocess_error_has_no_traceback(inputs, out_dir, command, arguments, names):
    before = listing(out_dir)
    result = subprocess.run(
        [*command, "render", *_fill(arguments, inputs, out_dir)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=out_dir,
    )
    assert_one_error_line(result.returncode, result.stderr, *names)
    assert result.stdout == ""
    assert_nothing_left(out_dir, before)


# --- the last resort: a bug is one line too, its traceback behind --debug ---------------------------


def _broken_render(*args, **kwargs):
    raise ZeroDivisionError("float division by zero")


def test_an_unexpected_error_is_one_line_naming_debug(capsys, inputs, out_dir, monkeypatch):
    # Stands in for a bug deep in the renderer: an exception type no handler expects.
    monkeypatch.setattr(importlib.import_module("terrell.render.renderer"), "render", _broken_render)
    before = listing(out_dir)
    code, out, err = run_main(capsys, ["render", str(inputs.pano), "-o", str(out_dir / "view.png"), *SMALL])
    line = assert_one_error_line(code, err, "ZeroDivisionError", "float division by zero", "--debug", "bug")
    assert code == 1 and out == "", line
    assert_nothing_left(out_dir, before)


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_prints_the_traceback_before_the_line(capsys, inputs, out_dir, monkeypatch, where):
    monkeypatch.setattr(importlib.import_module("terrell.render.renderer"), "render", _broken_render)
    render = ["render", str(inputs.pano), "-o", str(out_dir / "view.png"), *SMALL]
    argv = ["--debug", *render] if where == "before" else [*render, "--debug"]
    code, _, err = run_main(capsys, argv)
    assert code == 1
    assert err.startswith("Traceback (most recent call last):"), err[:200]
    assert "_broken_render" in err
    last = err.splitlines()[-1]
    assert last.startswith("terrell: error: unexpected ZeroDivisionError") and "--debug" not in last


def test_an_input_error_with_debug_shows_where_it_came_from(capsys, inputs, out_dir):
    code, _, err = run_main(capsys, ["--debug", "render", str(inputs.corrupt_jpg), "-o", str(out_dir / "view.png")])
    assert code == 2
    assert err.startswith("Traceback") and "InputError" in err
    assert err.splitlines()[-1].startswith("terrell: error:") and "corrupt.jpg" in err.splitlines()[-1]


def test_a_speed_within_an_ulp_of_light_along_any_heading_renders(capsys, inputs, out_dir):
    # |β| = 1 − 1.1e-16 along (91°, 20°): the heading's unit vector times β has components whose
    # squares sum to 1 in float64 (γ was 1/0, a ZeroDivisionError traceback); the speed is valid.
    beta = 1.0 - float(np.finfo(np.float64).eps) / 2
    assert beta < 1.0
    out = out_dir / "view.exr"
    code, _, err = run_main(
        capsys,
        ["render", str(inputs.pano), "-o", str(out), "--beta", repr(beta), "--heading", "91,20", "--size", "4x4"],
    )
    assert code == 0, err
    image = read_image(out)
    assert image.shape == (4, 4, 3) and np.all(np.isfinite(image))

"""Fuzzing terrell's parsers and decoders: seeded mutation strategies, and a worker that judges cases.

The contract fuzzed (the issue "No traceback, ever"): whatever bytes or values a parser is given, it
either succeeds, returning something usable (each target checks what came back), or raises a
:class:`~terrell.errors.TerrellError` whose message is one line. Never another exception and never a
Python warning; nothing written on stdout or stderr, by terrell or by a library it drives; at most
:data:`CASE_DEADLINE_S` per case and :data:`MEMORY_BUDGET_MIB` of address space beyond what decoding a
valid file needs; and no file left behind.

Cases are valid inputs, mutated: the documented scene files and small rigs with values, types, keys
and tables changed, or their TOML text edited; positions CSVs; spectral channel names and spectral
EXRs; small images of every format with bits flipped, bytes cut, inserted or repeated, and the sizes in
their headers rewritten (JPEG segment lengths and frame size, PNG chunks with their CRCs mended so that
the decoder reads on, TIFF directory entries, Radiance header lines and resolution); MP4 files with
boxes dropped, repeated, retyped, nested thousands deep or given hostile payloads, and box sizes and
table counts mangled. Each kind of case is a :class:`Target`; :data:`TARGETS` lists them by name.

Every case runs in a :class:`Worker`: a child process that imports terrell once, decodes every
target's valid seed (which must succeed: a check of the seeds themselves) and is then held to its
address space at that point plus :data:`MEMORY_BUDGET_MIB` (``RLIMIT_AS``), so that an allocation sized
by a hostile header fails there instead of swapping the machine. File descriptors 1 and 2 of the
worker go to a file that must stay empty (so C libraries' messages are caught as well as Python's),
OpenCV's temporary files go to a folder that must stay empty, the case's own folder must hold the same
files afterwards, and a case still running after :data:`KILL_AFTER_S` is killed. A crash or a kill
fails the case and the worker is restarted for the next one.

Used by ``tests/*/test_fuzz_*.py`` (a few hundred derandomized cases, :func:`fuzz_settings`) and by
``tools/fuzz.py`` (as many cases as asked, with a seed, every failure listed).
"""

from __future__ import annotations

import copy
import dataclasses
import datetime as dt
import functools
import importlib
import math
import os
import pickle
import queue
import re
import shutil
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

try:  # POSIX only: elsewhere the worker runs without a memory limit
    import resource
except ImportError:  # pragma: no cover - Windows
    resource = None

__all__ = [
    "CASE_DEADLINE_S",
    "KILL_AFTER_S",
    "MEMORY_BUDGET_MIB",
    "Case",
    "Target",
    "TARGETS",
    "Verdict",
    "Worker",
    "check",
    "fuzz_settings",
    "shared_worker",
]

TESTS_DIR = Path(__file__).resolve().parent
REPOSITORY = TESTS_DIR.parent

#: The longest one case may take in the worker (s). The slowest valid case, a rig of two video cameras
#: (four ffmpeg runs), takes about 0.3 s; the rest take milliseconds. Ten seconds leaves room for a
#: loaded machine and still catches a decoder that loops over a header's claimed size.
CASE_DEADLINE_S = 10.0

#: A case still running after this long is a hang: the worker is killed (and restarted) and the case
#: fails.
KILL_AFTER_S = 30.0

#: Address space a case may use beyond the warmed-up worker's (MiB): a thousand times what the seeds
#: need (a few kB of pixels), a tenth of what a header claiming 65535 × 65535 RGB pixels (12 GiB) asks.
MEMORY_BUDGET_MIB = 1024

#: A loaded rig's rotations are orthonormal to the loader's own check (terrell.stitch.rig's
#: ROTATION_TOLERANCE, 1e-6): a matrix written in the file may be off by as much.
ROTATION_ATOL = 1e-6


def fuzz_settings(max_examples: int) -> settings:
    """Hypothesis settings of the suite's fuzz tests: derandomized (the seed comes from the test's
    name, so every run draws the same cases), no example database, ``max_examples`` cases.

    The per-case deadline is the worker's (:data:`CASE_DEADLINE_S`, measured in the worker, where the
    case runs), not Hypothesis's, which would also count the parent's drawing of the case.
    """
    return settings(
        max_examples=max_examples,
        derandomize=True,
        database=None,
        deadline=None,
        print_blob=False,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much],
    )


# ---------------------------------------------------------------------------------------------------
# Cases, targets and the judgement of one case
# ---------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Case:
    """One input: files written into a fresh folder, and a value handed to the target with it."""

    target: str
    files: dict[str, bytes] = dataclasses.field(default_factory=dict)
    payload: Any = None

    def __repr__(self) -> str:
        files = ", ".join(f"{name!r}: {_short_bytes(data)}" for name, data in self.files.items())
        return f"Case({self.target!r}, files={{{files}}}, payload={_short_repr(self.payload)})"


@dataclasses.dataclass(frozen=True)
class Target:
    """A parser or decoder under fuzzing: how its cases are drawn, a valid seed case, and what the
    worker runs (``call(folder, payload)``, which checks what the parser returned)."""

    name: str
    description: str
    cases: Callable[[], st.SearchStrategy[Case]]
    seed: Callable[[], Case]
    call: Callable[[Path, Any], None]
    #: Whether the seed must be read without any one-line error (not so where one case runs every
    #: reader, as for file names).
    seed_reads: bool = True

    def strategy(self) -> st.SearchStrategy[Case]:
        """The cases, built on first draw (seeds are made lazily, not at import)."""
        return st.deferred(self.cases)


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What became of one case: the worker's outcome and every broken rule (empty: the case passed)."""

    case: Case
    outcome: str  # "ok", "error" (a one-line TerrellError), "exception", "died" or "killed"
    message: str
    seconds: float
    problems: tuple[str, ...]

    @property
    def passed(self) -> bool:
        return not self.problems

    def report(self) -> str:
        lines = [
            f"target {self.case.target!r}: {self.outcome} {self.message!r}, "
            f"{len(self.problems)} rule(s) broken ({self.seconds:.2f} s)"
        ]
        lines += [f"- {problem}" for problem in self.problems]
        lines.append(f"case: {self.case!r}")
        return "\n".join(lines)


def check(case: Case) -> Verdict:
    """Run ``case`` in the shared worker; an AssertionError listing every broken rule if any is."""
    verdict = shared_worker().run(case)
    if not verdict.passed:
        raise AssertionError(verdict.report())
    return verdict


def assert_one_line(error: BaseException) -> None:
    """An AssertionError unless ``error``'s message is one non-empty line (no line break of any kind:
    ``str.splitlines`` also breaks at ``\\r``, ``\\v``, ``\\f``, ``\\x1c``–``\\x1e``, ``\\x85``, U+2028/9)."""
    message = str(error)
    if not message or message.splitlines() != [message]:
        raise AssertionError(f"{type(error).__name__} message is not one line: {message!r}")


#: Whether the worker is running a seed, which must succeed: :func:`attempt` then lets a TerrellError
#: through, to be reported.
_STRICT = False

#: The one-line errors :func:`attempt` met in the case being run (the first says what the case was
#: refused for).
_ERRORS: list[str] = []


def attempt(function: Callable, *args, **kwargs) -> tuple[bool, Any]:
    """``(True, result)``, or ``(False, error)`` for a TerrellError with a one-line message. Anything
    else propagates: the worker reports it as the failure it is."""
    from terrell.errors import TerrellError

    if _STRICT:
        return True, function(*args, **kwargs)
    try:
        return True, function(*args, **kwargs)
    except TerrellError as error:
        assert_one_line(error)
        _ERRORS.append(str(error))
        return False, error


def _short_bytes(data: bytes, limit: int = 4096) -> str:
    """Bytes for a report: all of them up to ``limit`` (a seed is a few kB), else the head and size."""
    if len(data) <= limit:
        return repr(data)
    return f"{data[:limit]!r}… ({len(data)} bytes)"


def _short_repr(value: Any, limit: int = 4000) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + f"… ({len(text)} characters)"


# ---------------------------------------------------------------------------------------------------
# The worker process
# ---------------------------------------------------------------------------------------------------

#: What the worker runs: put the tests folder on the path, import this module, serve requests.
_WORKER_BOOT = "import sys; sys.path.insert(0, sys.argv[1]); import fuzzing; fuzzing.serve()"

#: Bytes of the length that frames every pickled request and reply.
_FRAME_HEADER = struct.Struct(">Q")


class Worker:
    """A child process that runs cases, one at a time (module docstring: what it guards)."""

    def __init__(self) -> None:
        self.root = Path(tempfile.mkdtemp(prefix="terrell-fuzz-"))
        self.output = self.root / "worker-output.txt"
        self.opencv_temp = self.root / "opencv-temp"
        self.cases = self.root / "cases"
        self.opencv_temp.mkdir()
        self.cases.mkdir()
        self.output.touch()
        self._process: subprocess.Popen | None = None
        self._replies: queue.Queue = queue.Queue()
        self.memory_limit_mib: float | None = None

    # -- life cycle -----------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the process, run every target's seed (each must pass) and set the memory limit."""
        environment = dict(os.environ, OPENCV_TEMP_PATH=str(self.opencv_temp), PYTHONDONTWRITEBYTECODE="1")
        with open(self.output, "ab") as output:
            self._process = subprocess.Popen(
                [sys.executable, "-c", _WORKER_BOOT, str(TESTS_DIR)],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=output,
                env=environment,
                cwd=self.root,
            )
        self._replies = queue.Queue()
        threading.Thread(target=_read_frames, args=(self._process.stdout, self._replies), daemon=True).start()
        # Warm up: every decoder runs once on valid input (OpenCV's thread pool, numba's compiled
        # loops, ffmpeg), and the seeds are checked to be valid while at it.
        for target in TARGETS.values():
            verdict = self.run(target.seed(), warming_up=True, strict=target.seed_reads)
            if not verdict.passed or (target.seed_reads and verdict.outcome != "ok"):  # read, not refused
                self.close()
                raise RuntimeError(f"the seed of fuzz target {target.name!r} does not pass:\n{verdict.report()}")
        reply = self._ask({"command": "limit", "budget_mib": MEMORY_BUDGET_MIB})
        self.memory_limit_mib = reply.get("limit_mib") if isinstance(reply, dict) else None

    def close(self) -> None:
        """Stop the process (if running) and remove its folder."""
        self._stop()
        shutil.rmtree(self.root, ignore_errors=True)

    def _stop(self) -> None:
        process, self._process = self._process, None
        if process is None:
            return
        try:
            process.stdin.close()
            process.wait(timeout=5)
        except (OSError, subprocess.TimeoutExpired):
            process.kill()
            process.wait()

    @property
    def alive(self) -> bool:
        return self._process is not None and self._process.poll() is None

    # -- one case -------------------------------------------------------------------------------------
    def run(self, case: Case, *, warming_up: bool = False, strict: bool = False) -> Verdict:
        """Run ``case`` and judge it (module docstring: the rules)."""
        if not warming_up and not self.alive:
            self.start()
        folder = Path(tempfile.mkdtemp(prefix="case-", dir=self.cases))
        for name, data in case.files.items():
            (folder / name).write_bytes(data)
        before = _listing(folder)
        output_size = self.output.stat().st_size
        request = {
            "command": "case",
            "target": case.target,
            "folder": str(folder),
            "payload": case.payload,
            "strict": strict,
        }
        reply = self._ask(request)
        problems = []
        outcome, message, seconds = reply.get("outcome", "died"), reply.get("message", ""), reply.get("seconds", 0.0)
        if outcome == "exception":
            problems.append(f"raised {message}\n{reply.get('traceback', '')}".rstrip())
        elif outcome == "died":
            problems.append(f"the worker died ({message}): a crash, or memory beyond the limit")
        elif outcome == "killed":
            problems.append(f"still running after {KILL_AFTER_S:g} s: killed")
        elif seconds > CASE_DEADLINE_S:
            problems.append(f"took {seconds:.1f} s, more than the {CASE_DEADLINE_S:g} s deadline")
        for warning in reply.get("warnings", ()):
            problems.append(f"a warning would reach the terminal: {warning}")
        with open(self.output, "rb") as stream:
            stream.seek(output_size)
            printed = stream.read()
        if printed:
            problems.append(f"wrote to stdout/stderr: {printed.decode('utf-8', 'replace')!r}")
        after = _listing(folder) if folder.exists() else None
        if after != before:
            problems.append(f"left the case folder changed: {sorted(before)} before, {sorted(after or ())} after")
        leftovers = sorted(os.listdir(self.opencv_temp))
        if leftovers:
            problems.append(f"left OpenCV temporary files behind: {leftovers}")
            for name in leftovers:
                _remove(self.opencv_temp / name)
        shutil.rmtree(folder, ignore_errors=True)
        return Verdict(case, outcome, message, seconds, tuple(problems))

    def _ask(self, request: dict) -> dict:
        """Send a request and wait for the reply (a hang kills the worker; a death is a reply too)."""
        process = self._process
        if process is None or process.poll() is not None:
            return {"outcome": "died", "message": "not running"}
        try:
            data = pickle.dumps(request, protocol=pickle.HIGHEST_PROTOCOL)
            process.stdin.write(_FRAME_HEADER.pack(len(data)) + data)
            process.stdin.flush()
        except OSError:
            pass  # it died: the reader sees the end of its output
        try:
            reply = self._replies.get(timeout=KILL_AFTER_S)
        except queue.Empty:
            process.kill()
            process.wait()
            self._process = None
            return {"outcome": "killed", "message": "", "seconds": KILL_AFTER_S}
        if reply is None:
            code = process.wait()
            self._process = None
            return {"outcome": "died", "message": f"exit status {code}"}
        return reply


def _read_frames(stream, replies: queue.Queue) -> None:
    """Reader thread: every framed reply of the worker into ``replies``, then None at its end."""
    try:
        while True:
            reply = _read_frame(stream)
            replies.put(reply)
            if reply is None:
                return
    except Exception:  # noqa: BLE001 - a broken stream is the worker's death, reported as such
        replies.put(None)


def _read_frame(stream) -> Any:
    header = stream.read(_FRAME_HEADER.size)
    if len(header) < _FRAME_HEADER.size:
        return None
    (length,) = _FRAME_HEADER.unpack(header)
    data = stream.read(length)
    if len(data) < length:
        return None
    return pickle.loads(data)


def _write_frame(stream, value: Any) -> None:
    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_FRAME_HEADER.pack(len(data)) + data)
    stream.flush()


def _listing(folder: Path) -> set[str]:
    """Every path under ``folder``, hidden temporaries included, relative to it."""
    return {str(path.relative_to(folder)) for path in folder.rglob("*")}


def _remove(path: Path) -> None:
    if path.is_dir():
        shutil.rmtree(path, ignore_errors=True)
    else:
        path.unlink(missing_ok=True)


@functools.cache
def shared_worker() -> Worker:
    """The worker of this process (started on first use, stopped at exit)."""
    import atexit

    worker = Worker()
    atexit.register(worker.close)
    return worker


def serve() -> None:
    """The worker's main loop (run by :class:`Worker` in the child process)."""
    # Replies go out on a copy of the original stdout; descriptor 1 then joins 2, the output file the
    # parent watches, so that nothing printed by anyone can corrupt the replies.
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    requests = sys.stdin.buffer
    # The imports every case shares, done once.
    for module in ("terrell", "terrell.sources", "terrell.film.recording", "terrell.io.spherical_metadata"):
        importlib.import_module(module)

    while True:
        request = _read_frame(requests)
        if request is None:
            return
        if request["command"] == "limit":
            _write_frame(replies, {"limit_mib": _limit_memory(request["budget_mib"])})
        else:
            _write_frame(
                replies, _run_request(request["target"], Path(request["folder"]), request["payload"], request["strict"])
            )


def _limit_memory(budget_mib: float) -> float | None:
    """Hold the address space to its present size plus ``budget_mib``; the limit in MiB (None where
    the platform has no RLIMIT_AS)."""
    if resource is None or not hasattr(resource, "RLIMIT_AS"):
        return None
    size = _address_space_bytes()
    if size is None:
        return None
    limit = int(size + budget_mib * 2**20)
    _, hard = resource.getrlimit(resource.RLIMIT_AS)
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    return limit / 2**20


def _address_space_bytes() -> int | None:
    """This process's virtual memory size (Linux ``/proc``; None elsewhere)."""
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def _run_request(target: str, folder: Path, payload: Any, strict: bool) -> dict:
    """Run one case in the worker: its outcome, the warnings it raised and the time it took."""
    from terrell.errors import TerrellError

    global _STRICT
    _STRICT = strict
    _ERRORS.clear()
    started = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            TARGETS[target].call(folder, payload)
            outcome, message, trace = ("error", _ERRORS[0], "") if _ERRORS else ("ok", "", "")
        except TerrellError as error:
            try:
                assert_one_line(error)
                outcome, message, trace = "error", str(error), ""
            except AssertionError as problem:
                outcome, message, trace = "exception", str(problem), traceback.format_exc()
        except BaseException as error:  # noqa: BLE001 - MemoryError, RecursionError, … are findings
            outcome = "exception"
            message = f"{type(error).__name__}: {_short_repr(str(error), 2000)}"
            trace = traceback.format_exc()[-8000:]
    seconds = time.perf_counter() - started
    shown = [f"{w.category.__name__}: {w.message} ({Path(w.filename).name}:{w.lineno})" for w in caught]
    return {"outcome": outcome, "message": message, "traceback": trace, "seconds": seconds, "warnings": shown}


# ---------------------------------------------------------------------------------------------------
# Generic mutations: bytes, text, TOML values and documents
# ---------------------------------------------------------------------------------------------------

#: Bytes written over a position: the ends of the signed and unsigned byte ranges, and 0/1.
_INTERESTING_BYTES = (0x00, 0x01, 0x7F, 0x80, 0xFE, 0xFF)

#: Values written over a 16- or 32-bit length, size or count field (taken modulo the field's range).
_INTERESTING_WORDS = (
    0, 1, 2, 3, 7, 8, 9, 16, 0x7F, 0x80, 0xFF, 0x100, 0x7FFF, 0x8000, 0xFFFF, 0x10000,
    0x7FFFFFFF, 0x80000000, 0xFFFFFFF0, 0xFFFFFFFF,
)  # fmt: skip

_BYTE_EDITS = ("flip", "byte", "word", "flip", "insert", "delete", "duplicate", "zeros", "truncate")


def one_in(draw, n: int) -> bool:
    """True about once in ``n`` draws. (Hypothesis favours small integers and the first of sampled
    values, so ``integers(0, n - 1) == 0`` would be true far more often; here the rare value is last.)"""
    return draw(st.sampled_from((False,) * (n - 1) + (True,)))


def _position(draw, size: int, header: int) -> int:
    """A position in ``range(size)`` (0 if empty), as often in the first and last ``header`` bytes
    (where formats keep their headers and directories) as anywhere."""
    if size <= 0:
        return 0
    head = min(size, header)
    return draw(st.one_of(st.integers(0, head - 1), st.integers(size - head, size - 1), st.integers(0, size - 1)))


@st.composite
def mutated_bytes(draw, seed: bytes, *, header: int = 256, max_edits: int = 4) -> bytes:
    """``seed`` with 1 to ``max_edits`` byte-level edits: cut, bits flipped, bytes or words overwritten,
    bytes inserted, deleted, repeated or zeroed."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, max_edits))):
        edit = draw(st.sampled_from(_BYTE_EDITS))
        size = len(data)
        if edit == "truncate":
            del data[_position(draw, size, header) :]
        elif edit == "flip" and size:
            data[_position(draw, size, header)] ^= 1 << draw(st.integers(0, 7))
        elif edit == "byte" and size:
            data[_position(draw, size, header)] = draw(st.sampled_from(_INTERESTING_BYTES) | st.integers(0, 255))
        elif edit == "word" and size >= 4:
            width = draw(st.sampled_from((2, 4)))
            at = min(_position(draw, size, header), size - width)
            value = draw(st.sampled_from(_INTERESTING_WORDS) | st.integers(0, 2 ** (8 * width) - 1)) % 2 ** (8 * width)
            data[at : at + width] = value.to_bytes(width, draw(st.sampled_from(("big", "little"))))
        elif edit == "insert":
            at = _position(draw, size + 1, header)
            data[at:at] = draw(st.binary(min_size=1, max_size=16))
        elif edit == "delete" and size:
            at = _position(draw, size, header)
            del data[at : at + draw(st.integers(1, 32))]
        elif edit == "duplicate" and size:
            at = _position(draw, size, header)
            chunk = data[at : at + draw(st.integers(1, 64))]
            where = _position(draw, size, header)
            data[where:where] = chunk
        elif edit == "zeros" and size:
            at = _position(draw, size, header)
            length = min(draw(st.integers(1, 64)), size - at)
            data[at : at + length] = bytes(length)
    return bytes(data)


#: Pieces of TOML inserted into a file's text: its punctuation, quotes, escapes, keywords, literals of
#: every type, headers and line breaks, and characters that are not allowed where they land.
_TOML_FRAGMENTS = (
    "[", "]", "[[", "]]", "{", "}", "=", " = ", ",", ".", '"', "'", '"""', "'''", "#", "\n", "\r\n", "\r",
    "\\", "\\u", "\\uD800", "\\U0010FFFF", "\\U00110000", "\\x", "\t", "\x00", "\x7f", "\x1b", "é", "\u2028",
    "\ufeff", "inf", "-inf", "+nan", "nan", "true", "false", "0x7f", "0o7", "0b1", "1_000", "1__0", "01",
    "1e400", "-0.0", "1.", ".5", "9223372036854775808", "-9223372036854775809", "1979-05-27T07:32:00Z",
    "1979-05-27 07:32:00.999999-07:00", "07:32:00", "1979-05-27", "1979-13-45", "[source]", "[motion]",
    "[[cameras]]", "[stitch]", "a.b = 1", "kind = ", "beta = ", "image = ", "x = [1, 'a']", "x = {}",
)  # fmt: skip

_TEXT_EDITS = ("insert", "insert", "delete", "dup-line", "drop-line", "swap-lines", "replace-line", "nest")


@st.composite
def mutated_text(draw, text: str, *, max_edits: int = 3) -> bytes:
    """TOML (or any) text with 1 to ``max_edits`` edits — fragments inserted, spans deleted, lines
    repeated, dropped, swapped or replaced, values nested up to thousands deep — then encoded, now and
    then not as UTF-8 or with stray bytes."""
    for _ in range(draw(st.integers(1, max_edits))):
        edit = draw(st.sampled_from(_TEXT_EDITS))
        lines = text.split("\n")
        if edit == "insert":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.sampled_from(_TOML_FRAGMENTS) | st.text(max_size=4)) + text[at:]
        elif edit == "delete" and text:
            at = draw(st.integers(0, len(text) - 1))
            text = text[:at] + text[at + draw(st.integers(1, 12)) :]
        elif edit == "dup-line":
            at = draw(st.integers(0, len(lines) - 1))
            lines.insert(draw(st.integers(0, len(lines))), lines[at])
            text = "\n".join(lines)
        elif edit == "drop-line":
            del lines[draw(st.integers(0, len(lines) - 1))]
            text = "\n".join(lines)
        elif edit == "swap-lines":
            i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
            text = "\n".join(lines)
        elif edit == "replace-line":
            lines[draw(st.integers(0, len(lines) - 1))] = "".join(
                draw(st.lists(st.sampled_from(_TOML_FRAGMENTS), max_size=4))
            )
            text = "\n".join(lines)
        elif edit == "nest":
            # Arrays or inline tables nested n deep: a recursive-descent parser's stack.
            depth = draw(st.one_of(st.integers(1, 8), st.integers(200, 3000)))
            value = "[" * depth + "]" * depth if draw(st.booleans()) else "{a=" * depth + "1" + "}" * depth
            lines.insert(draw(st.integers(0, len(lines))), f"deep = {value}")
            text = "\n".join(lines)
    encoding = draw(st.sampled_from(("utf-8",) * 6 + ("utf-8-sig", "utf-16", "latin-1", "stray")))
    if encoding == "stray":
        data = bytearray(text.encode("utf-8"))
        at = draw(st.integers(0, len(data)))
        data[at:at] = draw(st.sampled_from((b"\xff", b"\xc3", b"\xed\xa0\x80", b"\x80\x80", b"\xf4\x90\x80\x80")))
        return bytes(data)
    return text.encode(encoding, errors="replace")


#: Numbers at and around the edges of the ranges the scene and rig files allow (0, 1, 86400 s, 240 fps,
#: 51 crf, 32768 px, ±90°, 180°, 360°, the visible band), the float extremes and integers beyond 64 bits.
BOUNDARY_NUMBERS = (
    0, 1, -1, 2, 3, 0.0, -0.0, 0.5, 0.9, 0.99, 0.999999999999, 1.0, 1.0000000001, 10.0, 24, 30, 51, 52, 90,
    90.000001, -90, -90.5, 180, 180.0, 359.9, 360, 360.0001, 36, 360.0, 830, 8300, 240, 240.0001, 1000,
    1000.5, 1920, 32768, 32769, 86400, 86400.0001, 100000, 100001, 10**9, 10**9 + 1, 2**31 - 1, 2**31,
    2**53 + 1, 2**63 - 1, 2**63, 2**64, 10**30, 10**400, -(10**400), 5e-324, 1e-320, 1e-300, 1e-12, 1e300,
    1.7976931348623157e308, -1.7976931348623157e308, math.inf, -math.inf, math.nan,
)  # fmt: skip

#: Strings a scene or rig might hold: every choice a key takes, near misses, frame patterns.
CHOICE_STRINGS = (
    "", " ", "\t", "auto", "path", "uniform", "accelerate", "keyframes", "perspective", "equirect",
    "fisheye", "equidistant", "equisolid", "anisotropic", "trilinear", "bilinear", "geometry",
    "searchlight", "doppler", "full", "dominant-wavelength", "primaries", "gaussian", "fourier", "sigmoid",
    "log-average", "percentile", "clip", "reinhard", "aces", "nearest", "blend", "mp4", "png", "exr",
    "jpg", "Perspective", "colour", "color",
)  # fmt: skip

#: File names of every shape: those the seeds use, missing ones, frame patterns, folders, and names that
#: are hard on whatever opens them (a NUL, a line break, ~ and ~user, very long names and paths).
PATH_STRINGS = (
    "pano.jpg", "out.mp4", "out.MP4", "frames/", "frames", "f-%05d.png", "f-%d.exr", "f-%d-%d.png",
    "f-%%d.png", "f-%s.png", "f-%5.png", "%", "%%", "%d", "walk.csv", "drive.csv", "rig.toml", "cam0.png",
    "cam1.exr", "cam2.jpg", "video0.mp4", "missing.png", "missing.csv", ".", "..", "/", "~", "~/x.png",
    "~no-such-user/x.png", "a\x00b.png", "a\x00b.csv", "f-%d\x00.png", "a\nb.csv", "é/ü.png", "x" * 300,
    "/" * 5000, "a" * 5000 + ".csv",
)  # fmt: skip

#: Keys whose value names a file or folder (scene and rig files).
PATH_KEYS = ("panorama", "frames", "video", "rig", "positions_csv", "path", "image")

INTERESTING_STRINGS = CHOICE_STRINGS + PATH_STRINGS

_TOML_TIMES = st.one_of(
    st.datetimes(min_value=dt.datetime(1, 1, 1), max_value=dt.datetime(9999, 12, 31)),
    st.datetimes(timezones=st.just(dt.UTC)),
    st.dates(),
    st.times(),
)

#: Any value TOML can hold (tomllib's types: str, int, float, bool, datetime, date, time, list, dict).
TOML_VALUES = st.recursive(
    st.one_of(
        st.integers(),
        st.floats(),
        st.booleans(),
        st.text(max_size=12),
        st.sampled_from(BOUNDARY_NUMBERS),
        st.sampled_from(INTERESTING_STRINGS),
        _TOML_TIMES,
    ),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=8,
)

#: Values that a key of a scene or rig nearly takes: boundary numbers and choices, short lists of them
#: (sizes, angles, bands, background colours, keyframes) and, as often, any TOML value at all.
PLAUSIBLE_VALUES = st.one_of(
    st.sampled_from(BOUNDARY_NUMBERS),
    st.sampled_from(INTERESTING_STRINGS),
    st.lists(st.sampled_from(BOUNDARY_NUMBERS) | st.floats(-1e3, 1e3), min_size=0, max_size=4),
    st.lists(
        st.lists(st.sampled_from(BOUNDARY_NUMBERS) | st.floats(-2, 2), min_size=3, max_size=3), min_size=3, max_size=3
    ),
    TOML_VALUES,
)


def _containers(node: Any) -> list[Any]:
    """Every dict and list of a document, the document first (iteratively: documents can be deep)."""
    found, stack = [], [node]
    while stack:
        item = stack.pop()
        if isinstance(item, (dict, list)):
            found.append(item)
            stack.extend(item.values() if isinstance(item, dict) else item)
    return found


@st.composite
def mutated_document(draw, seed: dict, keys: tuple[str, ...], *, max_edits: int = 3) -> dict:
    """A copy of a TOML document with 1 to ``max_edits`` edits anywhere in it: a key set (a known one
    or not) to a plausible or arbitrary value — a table or array replaced by a scalar included — a key
    deleted or renamed, an array element repeated, replaced or deleted."""
    document = copy.deepcopy(seed)
    for _ in range(draw(st.integers(1, max_edits))):
        containers = _containers(document)
        node = containers[draw(st.integers(0, len(containers) - 1))]
        if isinstance(node, dict):
            edit = draw(st.sampled_from(("set", "set", "set", "nudge", "nudge", "path", "delete", "rename")))
            named = sorted(key for key in node if key in PATH_KEYS)
            if edit == "path" and named:  # a file name of another shape where one is expected
                node[draw(st.sampled_from(named))] = draw(st.sampled_from(PATH_STRINGS))
            elif edit in ("set", "path") or not node:
                key = draw(st.sampled_from(keys) | st.text(max_size=10))
                paths = key in PATH_KEYS and draw(st.booleans())
                node[key] = draw(st.sampled_from(PATH_STRINGS) if paths else PLAUSIBLE_VALUES)
            elif edit == "nudge":
                key = draw(st.sampled_from(sorted(node)))
                node[key] = _nudged(draw, node[key])
            elif edit == "delete":
                del node[draw(st.sampled_from(sorted(node)))]
            else:
                node[draw(st.sampled_from(keys))] = node.pop(draw(st.sampled_from(sorted(node))))
        else:
            edit = draw(st.sampled_from(("repeat", "replace", "delete", "append")))
            if edit == "append" or not node:
                node.append(draw(PLAUSIBLE_VALUES))
            elif edit == "repeat":
                node.insert(draw(st.integers(0, len(node))), copy.deepcopy(node[draw(st.integers(0, len(node) - 1))]))
            elif edit == "replace":
                node[draw(st.integers(0, len(node) - 1))] = draw(PLAUSIBLE_VALUES)
            else:
                del node[draw(st.integers(0, len(node) - 1))]
    return document


#: Factors a number is nudged by: across zero, halved, doubled and just past itself either way (most
#: nudged values stay valid, so the cases reach the checks of parsed scenes and rigs).
_NUDGES = (-1.0, 0.0, 0.5, 0.999999, 1.000001, 2.0, 1e3)


def _nudged(draw, value: Any) -> Any:
    """``value`` changed a little: a number scaled (an integer kept an integer), one element of a list
    nudged, a string swapped for another plausible one; anything else replaced."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)):
        factor = draw(st.sampled_from(_NUDGES))
        nudged = value * factor if math.isfinite(value) else 0.0
        return round(nudged) if isinstance(value, int) and math.isfinite(nudged) else nudged
    if isinstance(value, list) and value:
        index = draw(st.integers(0, len(value) - 1))
        return value[:index] + [_nudged(draw, value[index])] + value[index + 1 :]
    if isinstance(value, str):
        return draw(st.sampled_from(INTERESTING_STRINGS))
    return draw(PLAUSIBLE_VALUES)


_BARE_KEY = re.compile(r"[A-Za-z0-9_-]+")


def toml_text(document: dict) -> str:
    """TOML text of a document: top-level values, then its tables and arrays of tables, anything
    deeper inline. (Only for fuzzing: it writes what tomllib reads back, not pretty TOML.)"""
    lines, tables = [], []
    for key, value in document.items():
        if isinstance(value, dict):
            tables.append((f"[{_toml_key(key)}]", [value]))
        elif isinstance(value, list) and value and all(isinstance(item, dict) for item in value):
            tables.append((f"[[{_toml_key(key)}]]", value))
        else:
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for header, entries in tables:
        for entry in entries:
            lines += ["", header] + [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in entry.items()]
    return "\n".join(lines) + "\n"


def _toml_key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else _toml_string(key)


def _toml_string(text: str) -> str:
    def escape(character: str) -> str:
        if character in '"\\':
            return "\\" + character
        if ord(character) < 0x20 or ord(character) == 0x7F:
            return f"\\u{ord(character):04X}"
        return character

    return '"' + "".join(escape(c) for c in text) + '"'


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (dt.datetime, dt.date, dt.time)):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"not a TOML value: {value!r}")


# ---------------------------------------------------------------------------------------------------
# Seeds: small valid inputs of every kind (made once per process, in memory where possible)
# ---------------------------------------------------------------------------------------------------

#: Size of the seed images (H, W): 2:1, so that they load as panoramas too, and at least 8 wide, so that
#: the Radiance writer run-length encodes its scanlines.
SEED_IMAGE_SHAPE = (8, 16)


def _gradient(dtype: str = "uint8", channels: int = 3):
    import numpy as np

    height, width = SEED_IMAGE_SHAPE
    rows, columns = np.mgrid[0:height, 0:width]
    planes = [(columns * 13 + rows * 7) % 256, (rows * 29) % 256, (255 - columns * 11) % 256, np.full_like(rows, 200)]
    image = np.stack(planes[:channels], axis=-1).astype(np.float64) / 255.0
    if dtype == "uint8":
        return np.rint(image * 255).astype(np.uint8)
    if dtype == "uint16":
        return np.rint(image * 65535).astype(np.uint16)
    return (image * 4.0).astype(np.float32)


def _encode(extension: str, image, parameters=()) -> bytes:
    import cv2

    ok, encoded = cv2.imencode(extension, image, list(parameters))
    assert ok, extension
    return encoded.tobytes()


def _tiles(side: int):
    """An OpenEXR tile description: ``side`` × ``side`` tiles, one level."""
    import OpenEXR

    tiles = OpenEXR.TileDescription()
    tiles.xSize = tiles.ySize = side
    tiles.mode = OpenEXR.ONE_LEVEL
    return tiles


def _exr_bytes(channels: dict, header: dict | None = None) -> bytes:
    import OpenEXR

    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "seed.exr"
        # OpenEXR.File turns the arrays of the dict it is given into Channel objects: give it a copy.
        OpenEXR.File(
            {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **(header or {})}, dict(channels)
        ).write(str(path))
        return path.read_bytes()


@functools.cache
def seed_images() -> dict[str, bytes]:
    """Small valid images of every input format, by file name: 8- and 16-bit, grey, alpha, float,
    progressive JPEG, tiled and half-float EXR, a non-Rec.709 EXR, run-length and flat Radiance."""
    import cv2
    import numpy as np
    import OpenEXR

    rgb8, rgb16, rgba8, linear = _gradient("uint8"), _gradient("uint16"), _gradient("uint8", 4), _gradient("float32")
    grey8 = rgb8[:, :, 0].copy()
    planes = {name: np.ascontiguousarray(linear[:, :, i]) for i, name in enumerate("RGB")}
    # AP1 (ACEScg) primaries with the ACES white: converted on reading.
    ap1 = (0.713, 0.293, 0.165, 0.830, 0.128, 0.044, 0.32168, 0.33767)
    flat_header = b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\nEXPOSURE=2\n\n-Y 1 +X 2\n"
    return {
        "rgb.jpg": _encode(".jpg", rgb8, (cv2.IMWRITE_JPEG_QUALITY, 90)),
        "progressive.jpg": _encode(".jpg", rgb8, (cv2.IMWRITE_JPEG_PROGRESSIVE, 1)),
        "grey.jpg": _encode(".jpg", grey8),
        "rgb8.png": _encode(".png", rgb8),
        "rgb16.png": _encode(".png", rgb16),
        "grey.png": _encode(".png", grey8),
        "rgba.png": _encode(".png", rgba8),
        "rgb8.tif": _encode(".tif", rgb8),
        "rgb16.tif": _encode(".tif", rgb16),
        "float.tif": _encode(".tif", linear),
        "grey.tif": _encode(".tif", grey8),
        "rle.hdr": _encode(".hdr", linear),
        "flat.hdr": flat_header + bytes([128, 64, 32, 129, 10, 200, 90, 130]),
        "float.exr": _exr_bytes(planes),
        "half.exr": _exr_bytes({k: v.astype(np.float16) for k, v in planes.items()}),
        "grey.exr": _exr_bytes({"Y": planes["G"]}),
        "ap1.exr": _exr_bytes(planes, {"chromaticities": ap1}),
        "tiled.exr": _exr_bytes(planes, {"type": OpenEXR.tiledimage, "tiles": _tiles(4)}),
        "spectral.exr": _exr_bytes(
            {"S0.450,000000nm": planes["B"], "S0.550,000000nm": planes["G"], "S0.650,000000nm": planes["R"]}
        ),
    }


def _seeds_of(extensions: tuple[str, ...]) -> list[str]:
    return [name for name in seed_images() if name.endswith(extensions)]


@functools.cache
def seed_videos() -> dict[str, bytes]:
    """Small valid MP4 films: plain (index first), tagged 360° (V1 and V2 boxes), index last."""
    import imageio_ffmpeg
    import numpy as np

    from terrell.io.video import Mp4Writer

    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder)
        frames = [np.full((16, 32, 3), (40 * k, 90, 200 - 40 * k), np.uint8) for k in range(3)]
        for name, spherical in (("plain.mp4", False), ("spherical.mp4", True)):
            with Mp4Writer(root / name, fps=24, size=(32, 16), spherical=spherical) as film:
                for frame in frames:
                    film.write(frame)
        # Without +faststart ffmpeg's muxer puts the index (moov) after the media data.
        subprocess.run(
            [
                imageio_ffmpeg.get_ffmpeg_exe(),
                "-v",
                "error",
                "-i",
                str(root / "plain.mp4"),
                "-c",
                "copy",
                "-fflags",
                "+bitexact",
                str(root / "tail.mp4"),
            ],
            check=True,
        )
        return {name: (root / name).read_bytes() for name in ("plain.mp4", "spherical.mp4", "tail.mp4")}


# ---------------------------------------------------------------------------------------------------
# Images: format-aware mutations and the image target
# ---------------------------------------------------------------------------------------------------

#: Input extensions (terrell.io.images.SUPPORTED_INPUT_EXTENSIONS), and upper-case spellings: a file is
#: now and then given another format's extension.
_IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".exr", ".hdr", ".JPG", ".PNG")

#: JPEG markers written over a marker byte: frames (baseline, progressive, arithmetic, lossless),
#: tables, scan, restart, application, comment and the image's start and end.
_JPEG_MARKERS = (
    0xC0,
    0xC1,
    0xC2,
    0xC3,
    0xC4,
    0xC9,
    0xCC,
    0xD0,
    0xD8,
    0xD9,
    0xDA,
    0xDB,
    0xDD,
    0xE0,
    0xE1,
    0xFE,
    0xFF,
    0x00,
)


def jpeg_segments(data: bytes) -> list[tuple[int, int, int | None]]:
    """(marker offset, marker, length offset or None) of a JPEG's segments up to its first scan."""
    segments, at = [], 2
    while at + 4 <= len(data) and data[at] == 0xFF:
        marker = data[at + 1]
        if marker in (0xD8, 0xD9, 0x01) or 0xD0 <= marker <= 0xD7:
            segments.append((at, marker, None))
            at += 2
            continue
        segments.append((at, marker, at + 2))
        if marker == 0xDA:
            break
        at += 2 + int.from_bytes(data[at + 2 : at + 4], "big")
    return segments


def _word_near(draw, original: int, width: int = 2) -> int:
    top = 2 ** (8 * width) - 1
    candidates = st.sampled_from((0, 1, 2, 3, max(original - 1, 0), original + 1, 2 * original, 0x7FFF, 0xFFFF, top))
    return draw(candidates | st.integers(0, top)) % (top + 1)


@st.composite
def mutated_jpeg(draw, seed: bytes) -> bytes:
    """A JPEG with its segment lengths, frame size or markers rewritten, cut short (with an
    end-of-image marker put back now and then: the in-place decoder's path), or bytes edited."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 3))):
        segments = jpeg_segments(bytes(data))
        edit = draw(st.sampled_from(("length", "frame-size", "frame-size", "marker", "cut", "bytes")))
        sized = [s for s in segments if s[2] is not None and s[2] + 2 <= len(data)]
        frames = [s for s in sized if 0xC0 <= s[1] <= 0xCF and s[1] not in (0xC4, 0xC8, 0xCC) and s[0] + 9 <= len(data)]
        if edit == "length" and sized:
            _, _, at = draw(st.sampled_from(sized))
            data[at : at + 2] = _word_near(draw, int.from_bytes(data[at : at + 2], "big")).to_bytes(2, "big")
        elif edit == "frame-size" and frames:
            at = draw(st.sampled_from(frames))[0] + 5  # marker (2), length (2), precision (1): height, width
            for field in draw(st.sampled_from(((0,), (2,), (0, 2)))):
                value = int.from_bytes(data[at + field : at + field + 2], "big")
                data[at + field : at + field + 2] = _word_near(draw, value).to_bytes(2, "big")
        elif edit == "marker" and segments:
            data[draw(st.sampled_from(segments))[0] + 1] = draw(st.sampled_from(_JPEG_MARKERS))
        elif edit == "cut" and len(data) > 4:
            del data[draw(st.integers(2, len(data) - 1)) :]
            if draw(st.booleans()):
                data += b"\xff\xd9"
        else:
            data = bytearray(draw(mutated_bytes(bytes(data))))
    return bytes(data)


def png_chunks(data: bytes) -> list[tuple[int, int, bytes]]:
    """(offset, data length, type) of a PNG's chunks, as far as they can be followed."""
    chunks, at = [], 8
    while at + 12 <= len(data):
        length = int.from_bytes(data[at : at + 4], "big")
        chunks.append((at, length, bytes(data[at + 4 : at + 8])))
        at += 12 + length
    return chunks


def _mend_png_crcs(data: bytearray) -> None:
    """Recompute every chunk's CRC, so that libpng reads on into whatever an edit made of the chunk."""
    for at, length, _ in png_chunks(bytes(data)):
        end = at + 8 + length
        if end + 4 <= len(data):
            data[end : end + 4] = zlib.crc32(data[at + 4 : end]).to_bytes(4, "big")


@st.composite
def mutated_png(draw, seed: bytes) -> bytes:
    """A PNG with its header fields (width, height, bit depth, colour type, interlace), chunk lengths,
    chunks or bytes edited; the CRCs mended more often than not."""
    data = bytearray(seed)
    for _ in range(draw(st.integers(1, 3))):
        chunks = png_chunks(bytes(data))
        edit = draw(st.sampled_from(("header", "header", "length", "drop", "cut-data", "chunk", "bytes")))
        if edit == "header" and chunks and chunks[0][2] == b"IHDR" and len(data) >= 29:
            field = draw(st.sampled_from(((16, 4), (20, 4), (24, 1), (25, 1), (26, 1), (27, 1), (28, 1))))
            at, width = field
            value = _word_near(draw, int.from_bytes(data[at : at + width], "big"), width)
            data[at : at + width] = value.to_bytes(width, "big")
        elif edit == "length" and chunks:
            at = draw(st.sampled_from(chunks))[0]
            data[at : at + 4] = _word_near(draw, int.from_bytes(data[at : at + 4], "big"), 4).to_bytes(4, "big")
        elif edit == "drop" and chunks:
            at, length, _ = draw(st.sampled_from(chunks))
            del data[at : at + 12 + length]
        elif edit == "chunk" and len(chunks) > 1:
            # A chunk before IEND: ancillary (its decoder may skip it) or critical, of any content.
            kind = draw(
                st.sampled_from((b"tEXt", b"gAMA", b"iCCP", b"sRGB", b"pHYs", b"zzZz", b"PLTE", b"IDAT", b"ZZZZ"))
            )
            body = draw(st.binary(max_size=40))
            at = chunks[-1][0]
            data[at:at] = len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")
        elif edit == "cut-data":
            idat = [c for c in chunks if c[2] == b"IDAT"]
            if idat:
                at, length, _ = idat[0]
                keep = draw(st.integers(0, length))
                del data[at + 8 + keep : at + 8 + length]
                data[at : at + 4] = keep.to_bytes(4, "big")
        else:
            data = bytearray(draw(mutated_bytes(bytes(data))))
    if not one_in(draw, 4):
        _mend_png_crcs(data)
    return bytes(data)


def tiff_entries(data: bytes) -> list[int]:
    """Offsets of the 12-byte entries of a TIFF's first image directory."""
    if len(data) < 8 or data[:2] not in (b"II", b"MM"):
        return []
    order = "little" if data[:2] == b"II" else "big"
    at = int.from_bytes(data[4:8], order)
    if at + 2 > len(data):
        return []
    count = int.from_bytes(data[at : at + 2], order)
    return [at + 2 + 12 * k for k in range(count) if at + 14 + 12 * k <= len(data)]


@st.composite
def mutated_tiff(draw, seed: bytes) -> bytes:
    """A TIFF with a directory entry's type, count or value rewritten, or bytes edited."""
    data = bytearray(seed)
    order = "little" if data[:2] == b"II" else "big"
    for _ in range(draw(st.integers(1, 3))):
        entries = tiff_entries(bytes(data))
        if entries and draw(st.booleans()):
            at = draw(st.sampled_from(entries))
            offset, width = draw(st.sampled_from(((2, 2), (4, 4), (8, 4), (8, 2))))
            value = _word_near(draw, int.from_bytes(data[at + offset : at + offset + width], order), width)
            data[at + offset : at + offset + width] = value.to_bytes(width, order)
        else:
            data = bytearray(draw(mutated_bytes(bytes(data))))
    return bytes(data)


_MUTATORS = {".jpg": mutated_jpeg, ".png": mutated_png, ".tif": mutated_tiff}


@st.composite
def image_cases(draw, target: str, extensions: tuple[str, ...]) -> Case:
    """A mutated seed image of one of ``extensions``, named with its own extension (or now and then
    another's)."""
    seed_name = draw(st.sampled_from(_seeds_of(extensions)))
    seed = seed_images()[seed_name]
    extension = Path(seed_name).suffix
    mutate = _MUTATORS.get(extension)
    if mutate is not None and draw(st.integers(0, 3)):
        data = draw(mutate(seed))
    else:
        data = draw(mutated_bytes(seed, header=512))
    if one_in(draw, 10):
        extension = draw(st.sampled_from(_IMAGE_EXTENSIONS))
    name = "image" + extension
    return Case(target, {name: data}, name)


#: Header variable values: numbers, too many or too few of them, zeros, negatives, non-finite numbers
#: and words.
_RADIANCE_NUMBERS = (
    "1",
    "2",
    "0.5",
    "0",
    "-1",
    "1e-320",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "abc",
    "1,5",
    "",
    " ",
    "1e308",
    "3e38",
)

_RADIANCE_SIGNATURES = (b"#?RADIANCE",) * 4 + (b"#?RGBE", b"#?", b"#!RADIANCE", b"")


@st.composite
def radiance_numbers(draw, count: int) -> str:
    """``count`` positive numbers half the time (a valid value), else any words, nearly as many."""
    if draw(st.booleans()):
        words = draw(
            st.lists(
                st.floats(1e-3, 1e3).map(repr) | st.sampled_from(("1", "0.5", "2")), min_size=count, max_size=count
            )
        )
    else:
        words = draw(
            st.lists(
                st.sampled_from(_RADIANCE_NUMBERS) | st.floats().map(repr),
                min_size=max(0, count - 2),
                max_size=count + 2,
            )
        )
    return " ".join(words)


@st.composite
def radiance_header_line(draw) -> bytes:
    kind = draw(st.sampled_from(("FORMAT", "EXPOSURE", "COLORCORR", "PRIMARIES", "comment", "other", "text")))
    if kind == "FORMAT":
        value = draw(st.sampled_from(("32-bit_rle_rgbe", "32-bit_rle_xyze", "", "rgbe", " 32-bit_rle_rgbe ")))
    elif kind == "EXPOSURE":
        value = draw(radiance_numbers(1))
    elif kind == "COLORCORR":
        value = draw(radiance_numbers(3))
    elif kind == "PRIMARIES":
        chromaticities = (
            "0.640 0.330 0.300 0.600 0.150 0.060 0.3127 0.3290",
            "0 0 0 0 0 0 0 0",
            "1 1 1 1 1 1 1 1",
            "0.64 0.33 0.3 0.6 0.15 0.06 0.3127 0",
        )
        value = draw(st.sampled_from(chromaticities) | radiance_numbers(8))
    elif kind == "comment":
        return b"# " + draw(st.binary(max_size=12)).replace(b"\n", b"")
    elif kind == "other":
        return draw(
            st.sampled_from((b"GAMMA=1", b"SOFTWARE=x", b"\tpfilt -1", b"VIEW= -vtv", b"=", b"EXPOSURE", b"FORMAT"))
        )
    else:
        return draw(st.binary(max_size=16)).replace(b"\n", b"")
    key = (
        kind.encode()
        if not one_in(draw, 6)
        else draw(st.sampled_from((b" " + kind.encode(), kind.lower().encode(), kind.encode() + b"\x0b")))
    )
    return key + b"=" + value.encode()


#: Resolution line sizes: empty, one, the seed's, negative, and past 16-bit, 32-bit and any memory.
_RADIANCE_SIZES = (0, 1, 2, 8, 16, -3, 32767, 32768, 65536, 2**31, 10**12)


@st.composite
def radiance_cases(draw) -> Case:
    """A Radiance .hdr built line by line: signature, header variables (valid, malformed, repeated),
    the blank line (or not), a resolution line of any size and order, and a seed's pixels, edited."""
    lines = draw(st.lists(radiance_header_line(), max_size=6))
    if not one_in(draw, 4):  # OpenCV's reader needs the FORMAT line
        lines.insert(draw(st.integers(0, len(lines))), b"FORMAT=32-bit_rle_rgbe")
    lines.insert(0, draw(st.sampled_from(_RADIANCE_SIGNATURES)))
    newline = draw(st.sampled_from((b"\n", b"\n", b"\n", b"\r\n")))
    header = newline.join(lines) + draw(st.sampled_from((newline * 2,) * 4 + (b"\n\n", newline)))
    seed = seed_images()[draw(st.sampled_from(("rle.hdr", "flat.hdr")))]
    header_end = seed.index(b"\n\n") + 2
    resolution_end = seed.index(b"\n", header_end)
    resolution, pixels = seed[header_end:resolution_end], seed[resolution_end + 1 :]
    if draw(st.booleans()):  # otherwise the seed's own resolution line and pixels
        height, width = (draw(st.sampled_from(_RADIANCE_SIZES) | st.integers(-2, 40)) for _ in range(2))
        layout = (
            "-Y {h} +X {w}",
            "-Y {h} +X {w}",
            "+Y {h} +X {w}",
            "+X {w} -Y {h}",
            "-Y {h}",
            "{h} {w}",
            "-Y {h} +X {w} extra",
        )
        resolution = draw(st.sampled_from(layout)).format(h=height, w=width).encode()
    if one_in(draw, 3):
        pixels = draw(mutated_bytes(pixels, header=64))
    data = header + resolution + b"\n" + pixels
    return Case("hdr-header", {"image.hdr": data}, "image.hdr")


def _run_images(folder: Path, name: str) -> None:
    """Read one image file every way terrell does; each either succeeds with a well-formed result or
    fails with one line, and the three readers agree on whether the file can be read."""
    import numpy as np

    from terrell.io.images import read_image, read_image_codes
    from terrell.io.spectral_exr import is_spectral_exr
    from terrell.sampling import Panorama, SpectralPanorama
    from terrell.sources import load_panorama

    path = folder / name
    read, image = attempt(read_image, path)
    if read:
        assert image.dtype == np.float32 and image.ndim == 3 and image.shape[2] == 3 and image.size > 0, image.shape
        assert image.flags.c_contiguous and np.all(np.isfinite(image)), "read_image returned non-finite values"
        # Read again, the same pixels: a decoder that leaves part of its buffer unwritten returns
        # whatever the memory held, which differs from read to read.
        assert np.array_equal(read_image(path), image), "two reads of one file gave different pixels"
    coded, result = attempt(read_image_codes, path)
    if coded:
        codes, encoding = result
        assert (codes.dtype, encoding) in ((np.uint8, "srgb"), (np.uint16, "srgb"), (np.float32, "linear")), (
            codes.dtype,
            encoding,
        )
        assert codes.shape == image.shape if read else True
    assert read == coded, (
        f"read_image {'read' if read else 'refused'} the file but read_image_codes {'read' if coded else 'refused'} it"
    )
    loaded, panorama = attempt(load_panorama, path)
    if loaded:
        assert isinstance(panorama, (Panorama, SpectralPanorama)), type(panorama)
    spectral = is_spectral_exr(path)
    assert spectral is True or spectral is False, spectral


def _image_seed(target: str, seed_name: str) -> Callable[[], Case]:
    name = "image" + Path(seed_name).suffix
    return lambda: Case(target, {name: seed_images()[seed_name]}, name)


# ---------------------------------------------------------------------------------------------------
# Spectral EXR: channel names and files
# ---------------------------------------------------------------------------------------------------

#: The channel-name expression of Fichet et al.'s reference code (terrell.io.spectral_exr's docstring).
_LAYOUT_NAME = r"S0\.\d*,?\d*([Ee][+-]?\d+)?(Y|Z|E|P|T|G|M|k|h|da|d|c|m|u|n|p)?(m|Hz)"

#: Names around the edges of the expression: other layers, empty or huge numbers and exponents, zero.
_EDGE_NAMES = (
    "R", "G", "B", "Y", "A", "S1.550nm", "T.550nm", "S0.", "S0.550", "S0.550.5nm", "S0.1e999999999nm",
    "S0.1e-999999999nm", "S0.0Hz", "S0.0nm", "S0.,0nm", "S0.1e99999999999999999999nm", "S0.5,5e2nm",
    "S0.550µm", "S0.550μm", "S0.\u0665\u0665\u0660nm", "S0." + "9" * 400 + "nm", "S0.0," + "0" * 400 + "1nm",
)  # fmt: skip

SPECTRAL_NAMES = st.one_of(
    st.from_regex(_LAYOUT_NAME, fullmatch=True),
    st.floats(min_value=0.0, exclude_min=True, allow_infinity=False).map(
        lambda w: "S0." + f"{w:f}".replace(".", ",") + "nm"
    ),
    st.text(alphabet="0123456789,.eE+-nmuµHzkTdapY\u0663 \n", max_size=14).map(lambda s: "S0." + s),
    st.sampled_from(_EDGE_NAMES),
    st.text(max_size=10),
)

#: Names that read as wavelengths: terrell's own form, and other spellings the layout allows.
VALID_SPECTRAL_NAMES = st.one_of(
    st.floats(min_value=200.0, max_value=2000.0).map(lambda w: "S0." + f"{w:f}".replace(".", ",") + "nm"),
    st.sampled_from(("S0.380nm", "S0.0,55um", "S0.545THz", "S0.5,5e2nm", "S0.700nm", "S0.400,5nm", "S0.1,2e-6m")),
)

#: How close a wavelength read back from the name written for it must be: half the 1e-6 nm that the
#: six decimals keep, plus float64 rounding of the wavelength itself.
NAME_ROUNDING_NM = 5e-7


def _run_spectral_name(folder: Path, name: str) -> None:
    """parse_spectral_channel_name's contract: None, a positive finite wavelength or a one-line
    ValueError; a wavelength read is written back (spectral_channel_name) as a name that reads back
    to it within the six decimals, or refused with a one-line ValueError."""
    from terrell.io.spectral_exr import parse_spectral_channel_name, spectral_channel_name

    del folder
    try:
        wavelength = parse_spectral_channel_name(name)
    except ValueError as error:
        assert_one_line(error)
        return
    if wavelength is None:
        assert not name.startswith("S0."), name
        return
    assert isinstance(wavelength, float) and math.isfinite(wavelength) and wavelength > 0.0, wavelength
    try:
        written = spectral_channel_name(wavelength)
    except ValueError as error:
        assert_one_line(error)
        return
    again = parse_spectral_channel_name(written)
    assert abs(again - wavelength) <= NAME_ROUNDING_NM + 4 * math.ulp(wavelength), (written, again, wavelength)


#: Sample values of a spectral plane: ordinary, zero, negative, non-finite, the float32 extremes.
_SPECTRAL_VALUES = (1.0, 0.0, 0.25, -0.5, math.nan, math.inf, -math.inf, 3.4e38, 1e-45)


@st.composite
def spectral_exr_cases(draw) -> Case:
    """An EXR whose channels have fuzzed names (spectral or not), shapes, sample types and values,
    written by OpenEXR (a name it refuses is replaced), and now and then with its bytes edited."""
    import numpy as np

    names = draw(st.lists(VALID_SPECTRAL_NAMES if draw(st.booleans()) else SPECTRAL_NAMES, max_size=5, unique=True))
    if draw(st.booleans()):
        names += ["S0.450nm", "S0.550nm"]
    height, width = draw(st.sampled_from(((1, 1), (1, 2), (2, 4), (3, 1))))
    dtype = draw(st.sampled_from((np.float32, np.float32, np.float16, np.uint32)))
    channels = {}
    for name in dict.fromkeys(names):
        plane = np.full((height, width), draw(st.sampled_from(_SPECTRAL_VALUES[:3])), dtype=np.float64)
        plane.flat[draw(st.integers(0, plane.size - 1))] = draw(st.sampled_from(_SPECTRAL_VALUES))
        with np.errstate(invalid="ignore", over="ignore"):
            channels[name] = (
                plane.astype(dtype) if dtype != np.uint32 else np.nan_to_num(plane).clip(0, 1e9).astype(dtype)
            )
    try:
        data = _exr_bytes(channels) if channels else seed_images()["float.exr"]
    except Exception:  # noqa: BLE001 - OpenEXR refuses some names (empty, too long): keep the rest
        data = _exr_bytes({f"S0.{400 + 10 * k}nm": plane for k, plane in enumerate(channels.values())})
    if one_in(draw, 5):
        data = draw(mutated_bytes(data, header=512))
    return Case("spectral-exr", {"bands.exr": data}, "bands.exr")


def _run_spectral_exr(folder: Path, name: str) -> None:
    """read_spectral_exr and the loader on a fuzzed EXR; what is read is well-formed."""
    import numpy as np

    from terrell.io.spectral_exr import is_spectral_exr, read_spectral_exr
    from terrell.sampling import Panorama, SpectralPanorama
    from terrell.sources import load_panorama

    path = folder / name
    read, result = attempt(read_spectral_exr, path)
    if read:
        bands, wavelengths = result
        assert bands.dtype == np.float32 and bands.ndim == 3 and bands.shape[2] == wavelengths.size >= 2
        assert np.all(np.isfinite(bands)) and np.all(bands >= 0) and np.all(np.diff(wavelengths) > 0)
        assert is_spectral_exr(path) is True
    loaded, panorama = attempt(load_panorama, path)
    if loaded:
        assert isinstance(panorama, (Panorama, SpectralPanorama)), type(panorama)
    if not read:
        # Not spectral, or not readable as such: what the RGB reader makes of it.
        _run_images(folder, name)


# ---------------------------------------------------------------------------------------------------
# MP4: box trees, their mutations, and the metadata rewriter's targets
# ---------------------------------------------------------------------------------------------------

#: Boxes the fuzzer descends into (ISO/IEC 14496-12) and the bytes of fields before their children:
#: stsd's version, flags and entry count (8), a visual sample entry's fields (78).
_MP4_CONTAINERS = {
    b"moov": 0, b"trak": 0, b"mdia": 0, b"minf": 0, b"stbl": 0, b"edts": 0, b"dinf": 0, b"udta": 0,
    b"stsd": 8, b"avc1": 78, b"sv3d": 0, b"proj": 0,
}  # fmt: skip

#: Box types written over a box's type: every container and table the rewriter reads, and nonsense.
_MP4_TYPES = (
    b"moov", b"trak", b"mdia", b"minf", b"stbl", b"stsd", b"stco", b"co64", b"avc1", b"hdlr", b"uuid",
    b"st3d", b"sv3d", b"proj", b"prhd", b"equi", b"svhd", b"free", b"mdat", b"\0\0\0\0", b"\xff\xff\xff\xff",
)  # fmt: skip


@dataclasses.dataclass
class _Node:
    """A box of a fuzzed MP4: children (a container) or a payload, or raw bytes written as they are."""

    type: bytes
    prefix: bytes = b""
    children: list[_Node] | None = None
    payload: bytes = b""
    raw: bytes | None = None


def mp4_tree(data: bytes, start: int = 0, end: int | None = None) -> list[_Node]:
    """The boxes of a valid MP4 (the seeds), containers parsed down to the sample entries."""
    end = len(data) if end is None else end
    nodes, at = [], start
    while at + 8 <= end:
        size, box_type = struct.unpack_from(">I4s", data, at)
        header = 8
        if size == 1:
            (size,) = struct.unpack_from(">Q", data, at + 8)
            header = 16
        elif size == 0:
            size = end - at
        body = at + header
        if box_type in _MP4_CONTAINERS:
            fields = _MP4_CONTAINERS[box_type]
            nodes.append(_Node(box_type, data[body : body + fields], mp4_tree(data, body + fields, at + size)))
        else:
            nodes.append(_Node(box_type, payload=data[body : at + size]))
        at += size
    return nodes


def mp4_bytes(nodes: list[_Node]) -> bytes:
    """The boxes as bytes, every size recomputed (raw nodes as they are)."""
    out = []
    for node in nodes:
        if node.raw is not None:
            out.append(node.raw)
            continue
        body = node.prefix + mp4_bytes(node.children) if node.children is not None else node.payload
        out.append(struct.pack(">I4s", 8 + len(body), node.type) + body)
    return b"".join(out)


def _mp4_nodes(nodes: list[_Node]) -> list[tuple[list[_Node], int]]:
    """(sibling list, index) of every box, for edits in place."""
    found, stack = [], [nodes]
    while stack:
        siblings = stack.pop()
        for index, node in enumerate(siblings):
            found.append((siblings, index))
            if node.children is not None:
                stack.append(node.children)
    return found


def mp4_box_offsets(data: bytes) -> list[tuple[int, int]]:
    """(offset, size) of every box of well-formed MP4 bytes, containers descended."""
    found, stack = [], [(0, len(data))]
    while stack:
        at, end = stack.pop()
        while at + 8 <= end:
            size, box_type = struct.unpack_from(">I4s", data, at)
            if size < 8 or at + size > end:
                break
            found.append((at, size))
            if box_type in _MP4_CONTAINERS:
                stack.append((at + 8 + _MP4_CONTAINERS[box_type], at + size))
            at += size
    return found


#: V1 (RDF/XML) payloads: terrell's own, malformed, with a document type (an entity expansion), nested
#: deeply, not UTF-8, or text.
def _v1_payloads() -> st.SearchStrategy[bytes]:
    good = (
        b'<?xml version="1.0"?><rdf:SphericalVideo xmlns:rdf="http://www.w3.org/1999/02/22-rdf-syntax-ns#" '
        b'xmlns:GSpherical="http://ns.google.com/videos/1.0/spherical/"><GSpherical:Spherical>true</GSpherical:Spherical>'
        b"<GSpherical:InitialViewHeadingDegrees>\xc2\xb2</GSpherical:InitialViewHeadingDegrees></rdf:SphericalVideo>"
    )
    return st.one_of(
        st.just(good),
        st.binary(max_size=40),
        st.text(max_size=40).map(lambda s: s.encode("utf-8")),
        st.just(b'<!DOCTYPE x [<!ENTITY a "aaaa">]><x>&a;</x>'),
        st.integers(1, 5000).map(lambda n: b"<a>" * n + b"</a>" * n),
        st.just(b"<rdf:SphericalVideo"),
        st.just(good[:-5]),
    )


@st.composite
def mutated_mp4(draw, seed: bytes) -> bytes:
    """An MP4 with 0 to 3 edits of its box tree (sizes kept consistent: boxes dropped, repeated,
    retyped, nested up to thousands deep, payloads cut, replaced or hostile, table counts rewritten),
    then 0 to 2 edits of its bytes (box sizes set to nonsense, bytes edited); at least one edit."""
    tree = mp4_tree(seed)
    tree_edits = draw(st.integers(0, 3))
    for _ in range(tree_edits):
        places = _mp4_nodes(tree)
        siblings, index = places[draw(st.integers(0, len(places) - 1))]
        node = siblings[index]
        edit = draw(st.sampled_from(("drop", "repeat", "retype", "nest", "payload", "payload", "count", "v1")))
        if edit == "drop":
            del siblings[index]
        elif edit == "repeat":
            siblings.insert(index, copy.deepcopy(node))
        elif edit == "retype":
            node.type = draw(st.sampled_from(_MP4_TYPES))
        elif edit == "nest":
            depth = draw(st.one_of(st.integers(1, 4), st.integers(200, 3000)))
            box_type = draw(st.sampled_from((b"trak", b"moov", b"mdia", b"sv3d", b"proj")))
            raw = mp4_bytes([node])
            for _ in range(depth):  # wrapped iteratively: the fuzzer's own stack stays shallow
                raw = struct.pack(">I4s", 8 + len(raw), box_type) + raw
            siblings[index] = _Node(box_type, raw=raw)
        elif edit == "payload" and node.children is None:
            node.payload = draw(
                st.one_of(st.just(node.payload[: draw(st.integers(0, len(node.payload)))]), st.binary(max_size=24))
            )
        elif edit == "count" and node.children is None and len(node.payload) >= 8:
            node.payload = (
                node.payload[:4] + draw(st.sampled_from(_INTERESTING_WORDS)).to_bytes(4, "big") + node.payload[8:]
            )
        elif edit == "v1" and node.type == b"uuid":
            node.payload = node.payload[:16] + draw(_v1_payloads())
    data = mp4_bytes(tree)
    byte_edits = draw(st.integers(0 if tree_edits else 1, 2))
    for _ in range(byte_edits):
        offsets = mp4_box_offsets(data)
        if offsets and draw(st.booleans()):
            at, size = draw(st.sampled_from(offsets))
            value = draw(
                st.sampled_from(
                    (
                        0,
                        1,
                        7,
                        8,
                        9,
                        size - 1,
                        size + 1,
                        2 * size,
                        len(data) - at,
                        len(data) - at + 1,
                        0x7FFFFFFF,
                        0xFFFFFFFF,
                    )
                )
            )
            patched = bytearray(data)
            patched[at : at + 4] = (value % 2**32).to_bytes(4, "big")
            if value == 1 and at + 16 <= len(data):  # a 64-bit size follows the type
                large = draw(st.sampled_from((0, 15, 16, size, size + 8, 2**63, 2**64 - 1)))
                patched[at + 8 : at + 16] = large.to_bytes(8, "big")
            data = bytes(patched)
        else:
            data = draw(mutated_bytes(data, header=1024))
    return data


@st.composite
def mp4_cases(draw, target: str) -> Case:
    seed = seed_videos()[draw(st.sampled_from(("plain.mp4", "spherical.mp4", "spherical.mp4", "tail.mp4")))]
    return Case(target, {"film.mp4": draw(mutated_mp4(seed))}, "film.mp4")


def _run_mp4_read(folder: Path, name: str) -> None:
    from terrell.io.spherical_metadata import read_spherical_metadata

    read, metadata = attempt(read_spherical_metadata, folder / name)
    if read:
        assert metadata is None or (isinstance(metadata, dict) and set(metadata) == {"v1", "v2"}), metadata


def _run_mp4_inject(folder: Path, name: str) -> None:
    """inject_spherical_metadata: on success the file reads back as tagged equirectangular; on a
    one-line failure it is left as it was, byte for byte."""
    from terrell.io.spherical_metadata import inject_spherical_metadata, read_spherical_metadata

    path = folder / name
    before = path.read_bytes()
    injected, _ = attempt(inject_spherical_metadata, path)
    if not injected:
        assert path.read_bytes() == before, "a failed injection changed the file"
        return
    metadata = read_spherical_metadata(path)
    assert metadata is not None and metadata["v2"]["projection"] == "equirectangular", metadata
    assert metadata["v1"]["ProjectionType"] == "equirectangular", metadata


def _run_video_info(folder: Path, name: str) -> None:
    from terrell.io.video import read_video_info

    read, info = attempt(read_video_info, folder / name)
    if read:
        assert info["width"] > 0 and info["height"] > 0 and info["fps"] > 0 and info["frames"] >= 0, info


def _mp4_seed(target: str) -> Callable[[], Case]:
    return lambda: Case(target, {"film.mp4": seed_videos()["spherical.mp4"]}, "film.mp4")


# ---------------------------------------------------------------------------------------------------
# Scene files and positions CSVs
# ---------------------------------------------------------------------------------------------------

#: Tables and keys of a scene file (docs/scene-format.md), and the heading keyframes' keys.
SCENE_KEYS = (
    "source", "motion", "direction", "camera", "colour", "film", "output", "color",
    "panorama", "frames", "video", "rig", "first", "last", "recorded_fps", "speed_m_s", "positions_csv", "select",
    "kind", "beta", "proper_acceleration_m_s2", "reach_beta", "in_proper_time_s", "cruise_beta", "tau_s",
    "speed_of_light_m_s", "heading_deg", "along", "heading_keyframes", "yaw_deg", "pitch_deg",
    "projection", "fov_deg", "size", "look_deg", "fisheye_model", "sampling", "supersample",
    "effects", "spectrum", "band_nm", "exposure_ev", "auto_exposure", "exposure_smoothing_s", "tonemap",
    "duration_s", "fps", "path", "format", "crf",
)  # fmt: skip

#: A valid positions CSV (the documentation's example).
POSITIONS_CSV = b"frame,x_m,y_m,z_m\n0,0.0,1.6,0.0\n30,0.0,1.6,1.4\n60,0.3,1.6,2.7\n"


def _doc_scenes() -> dict[str, dict]:
    import tomllib

    text = (REPOSITORY / "docs" / "scene-format.md").read_text(encoding="utf-8")
    blocks = re.findall(r"<!-- example: ([\w-]+) -->\s*```toml\n(.*?)```", text, flags=re.S)
    return {name: tomllib.loads(block) for name, block in blocks}


@functools.cache
def seed_scenes() -> tuple[dict, ...]:
    """Valid scene documents: the documented examples, and scenes that use the keys they leave out
    (keyframed motion and heading, fisheye, proper acceleration, frames, EXR folders, spectra)."""
    scenes = list(_doc_scenes().values())
    base = {"source": {"panorama": "pano.jpg"}, "film": {"duration_s": 2.0}, "output": {"path": "out.mp4"}}
    scenes += [
        {
            **base,
            "motion": {"kind": "keyframes", "tau_s": [0, 1, 2.5], "beta": [0, 0.5, 0.9]},
            "direction": {"heading_keyframes": {"tau_s": [0, 2], "yaw_deg": [0, 90], "pitch_deg": [0, 10]}},
            "camera": {
                "projection": "fisheye",
                "fov_deg": 200,
                "fisheye_model": "equisolid",
                "size": [640, 640],
                "look_deg": [0, 10, 5],
                "sampling": "trilinear",
                "supersample": 2,
            },
        },
        {
            **base,
            "motion": {
                "kind": "accelerate",
                "proper_acceleration_m_s2": 9.81,
                "cruise_beta": 0.5,
                "speed_of_light_m_s": 10,
            },
            "direction": {"heading_deg": [45, -10]},
            "colour": {"effects": "doppler", "spectrum": "primaries", "exposure_ev": 1.5, "tonemap": "reinhard"},
        },
        {
            "source": {
                "frames": "walk/f-%04d.jpg",
                "speed_m_s": 1.4,
                "first": 3,
                "last": 90,
                "recorded_fps": 30,
                "select": "blend",
            },
            "motion": {"kind": "uniform", "beta": 0.7, "speed_of_light_m_s": 2.0},
            "colour": {
                "effects": "full",
                "spectrum": "dominant-wavelength",
                "band_nm": [100, 1000],
                "exposure_ev": "auto",
                "auto_exposure": "percentile",
            },
            "film": {"duration_s": 1.0, "fps": 24},
            "output": {"path": "frames/", "format": "exr"},
        },
    ]
    return tuple(scenes)


@functools.cache
def seed_csv_scenes() -> tuple[dict, ...]:
    """Valid scenes with a positions CSV ("walk.csv"): a video, frames and a rig, along the path or not."""
    common = {
        "motion": {"kind": "uniform", "beta": 0.5, "speed_of_light_m_s": 3.0},
        "film": {"duration_s": 1.0, "fps": 10},
        "output": {"path": "out.mp4"},
    }
    return (
        {
            **common,
            "source": {"video": "walk.mp4", "positions_csv": "walk.csv", "select": "blend"},
            "direction": {"along": "path"},
        },
        {**common, "source": {"frames": "f-%03d.png", "positions_csv": "walk.csv"}},
        {
            **common,
            "source": {"rig": "rig.toml", "positions_csv": "walk.csv", "select": "nearest"},
            "direction": {"along": "path"},
        },
    )


def _scene_files() -> dict[str, bytes]:
    """The files beside every scene case: the CSVs the seeds name."""
    return {"walk.csv": POSITIONS_CSV, "drive.csv": b"frame,x_m,y_m,z_m\n0,0,1.8,0\n25,0,1.8,10\n50,5,1.8,18\n"}


@st.composite
def scene_cases(draw) -> Case:
    """A seed scene as a mapping, mutated (parse_scene)."""
    seed = draw(st.sampled_from(seed_scenes() + seed_csv_scenes()))
    return Case("scene", _scene_files(), draw(mutated_document(seed, SCENE_KEYS)))


@st.composite
def scene_text_cases(draw) -> Case:
    """A seed scene (mutated now and then) as TOML text, the text then edited (load_scene)."""
    document = draw(st.sampled_from(seed_scenes() + seed_csv_scenes()))
    if draw(st.booleans()):
        document = draw(mutated_document(document, SCENE_KEYS))
    return Case("scene-text", {**_scene_files(), "scene.toml": draw(mutated_text(toml_text(document)))})


#: Cells of a positions CSV: numbers of every spelling Python's int() and float() take or refuse,
#: non-finite and overflowing numbers, integers beyond 64 bits and beyond int()'s digit limit.
_CSV_CELLS = (
    "0", "1", "-1", "2", "10", "1.5", "-0", "+3", " 4 ", "1e3", "1e999", "-1e999", "nan", "inf", "-inf", "",
    " ", "x", "0x10", "1_000", "\u0661\u0662", "\u0663.\u0665", "9" * 25, "9" * 5000, "1.7976931348623157e308",
    "-1.7976931348623157e308", "5e-324", "2147483648", "9223372036854775807", "9223372036854775808", '"3"', "3;4",
)  # fmt: skip

#: Frame numbers a CSV starts at: small, and at and beyond the 32- and 64-bit integer limits.
_CSV_FIRST_FRAMES = (0, 1, 5, 10**9, 10**9 + 1, 2**31, 2**63 - 2, 2**63, 10**30)

#: Coordinates (m): ordinary, zero, and the float extremes (a path of overflowing length).
_CSV_COORDINATES = (0.0, 1.0, -1.0, 1.6, 1e-300, 1e300, 1.7976931348623157e308, -1.7976931348623157e308)


@st.composite
def positions_csv(draw) -> bytes:
    """A positions CSV: its header in any order (or broken), rows valid (frames increasing, positions
    repeated now and then) or made of any cells, any line ending, blank lines, a BOM; then, now and
    then, its bytes edited (NUL bytes, invalid UTF-8, a field past the csv module's limit)."""
    columns = list(draw(st.permutations(("frame", "x_m", "y_m", "z_m"))))
    if one_in(draw, 8):
        columns = draw(st.lists(st.sampled_from(("frame", "x_m", "y_m", "z_m", "t", "X_M", " frame", "")), max_size=5))
    rows = [columns]
    frame = draw(st.sampled_from(_CSV_FIRST_FRAMES[:3] * 3 + _CSV_FIRST_FRAMES))
    point = [0.0, 0.0, 0.0]
    for _ in range(draw(st.sampled_from((3, 2, 4, 5, 6, 2, 3, 1, 0)))):
        if not one_in(draw, 6):
            frame += draw(st.sampled_from((1,) * 8 + (10, 0, -1)))
            if not one_in(draw, 3):  # otherwise the camera stood still
                ordinary = st.floats(-100, 100)
                point = [
                    draw(st.one_of(ordinary, ordinary, ordinary, st.sampled_from(_CSV_COORDINATES))) for _ in range(3)
                ]
            values = {"frame": str(frame), "x_m": repr(point[0]), "y_m": repr(point[1]), "z_m": repr(point[2])}
            rows.append([values.get(name, "0") for name in columns] or ["0"])
        else:
            rows.append(draw(st.lists(st.sampled_from(_CSV_CELLS) | st.text(max_size=6), max_size=6)))
    newline = draw(st.sampled_from(("\n", "\r\n", "\r")))
    lines = [",".join(row) for row in rows]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "")
    text = ("\ufeff" if one_in(draw, 6) else "") + newline.join(lines) + newline
    data = text.encode("utf-8", errors="replace")
    if one_in(draw, 10):
        data = draw(mutated_bytes(data))
    elif one_in(draw, 20):
        data += b'"' + b"9" * 140_000 + b'"\n'  # past csv.field_size_limit() (131072)
    return data


@st.composite
def positions_cases(draw) -> Case:
    """A scene with a positions CSV, the CSV fuzzed (and the scene mutated now and then)."""
    document = draw(st.sampled_from(seed_csv_scenes()))
    if one_in(draw, 4):
        document = draw(mutated_document(document, SCENE_KEYS, max_edits=1))
    return Case("positions-csv", {"walk.csv": draw(positions_csv())}, document)


def _check_scene(scene, folder: Path) -> None:
    """What a parsed scene must allow: its canonical form reads back equal and hashes, its film has
    frames, and the kinematics accept its motion (built and evaluated at the first frame)."""
    from terrell.film import parse_scene

    assert parse_scene(scene.to_dict(), folder) == scene, "the canonical form does not read back equal"
    assert re.fullmatch(r"[0-9a-f]{64}", scene.scene_hash())
    assert scene.film.frame_count >= 1
    motion = scene.motion
    start = {"uniform": motion.beta, "accelerate": 0.0, "keyframes": (motion.betas or (None,))[0]}[motion.kind]
    assert motion.model().evaluate([0.0]).beta[0] == start, (motion, start)


def _run_scene(folder: Path, mapping: dict) -> None:
    from terrell.film import parse_scene

    parsed, scene = attempt(parse_scene, mapping, folder, name="scene.toml")
    if parsed:
        _check_scene(scene, folder)


def _run_scene_text(folder: Path, payload: None) -> None:
    from terrell.film import load_scene

    parsed, scene = attempt(load_scene, folder / "scene.toml")
    if parsed:
        _check_scene(scene, folder)


def _run_positions(folder: Path, mapping: dict) -> None:
    """Parse a scene with a fuzzed CSV; a recording made from what was read locates every distance
    (before, along and past the path) and gives the path's direction there."""
    from terrell.film import parse_scene
    from terrell.film.recording import Recording

    parsed, scene = attempt(parse_scene, mapping, folder, name="scene.toml")
    if not parsed:
        return
    _check_scene(scene, folder)
    if scene.source.kind not in ("frames", "video"):
        return  # a rig source's recording opens the rig
    recording = Recording(scene.source)
    length = recording.length_m
    assert math.isfinite(length) and length > 0.0, length
    count = len(recording.frame_numbers)
    for x in (-1.0, 0.0, length / 3, length / 2, length, 2 * length):
        i, j, w = recording.locate(x)
        assert 0 <= i <= j < count and 0.0 <= w <= 1.0, (x, i, j, w)
        assert 0 <= recording.nearest(x) < count
        yaw, pitch = recording.tangent(x)
        assert math.isfinite(yaw) and math.isfinite(pitch), (x, yaw, pitch)


def _scene_seed() -> Case:
    return Case("scene", _scene_files(), seed_scenes()[0])


def _scene_text_seed() -> Case:
    return Case("scene-text", {**_scene_files(), "scene.toml": toml_text(seed_scenes()[0]).encode()})


def _positions_seed() -> Case:
    return Case("positions-csv", {"walk.csv": POSITIONS_CSV}, seed_csv_scenes()[0])


# ---------------------------------------------------------------------------------------------------
# Rig files
# ---------------------------------------------------------------------------------------------------

#: Tables and keys of a rig file (terrell.stitch.rig's docstring).
RIG_KEYS = (
    "cameras", "stitch", "height", "exposure_compensation", "feather", "background", "image", "video",
    "frame_offset", "focal_px", "fov_deg", "cx", "cy", "k1", "k2", "yaw_deg", "pitch_deg", "roll_deg",
    "rotation", "exposure_ev",
)  # fmt: skip


@functools.cache
def seed_rigs() -> tuple[dict, ...]:
    """Valid rigs of the seed images and films: by field of view, by focal length with every optional
    key and a rotation matrix, and of two synchronised videos."""
    identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    return (
        {
            "cameras": [
                {"image": "cam0.png", "fov_deg": 90.0, "yaw_deg": 0.0},
                {"image": "cam1.exr", "fov_deg": 90.0, "yaw_deg": 180.0},
            ]
        },
        {
            "stitch": {"height": 16, "exposure_compensation": False, "feather": True, "background": [0.1, 0.2, 0.3]},
            "cameras": [
                {
                    "image": "cam2.jpg",
                    "focal_px": 8.0,
                    "cx": 8.0,
                    "cy": 4.0,
                    "k1": -0.1,
                    "k2": 0.01,
                    "rotation": identity,
                    "exposure_ev": 0.5,
                },
                {"image": "cam0.png", "focal_px": 8.0, "yaw_deg": 90.0, "pitch_deg": 10.0, "roll_deg": -5.0},
            ],
        },
        {
            "cameras": [
                {"video": "video0.mp4", "fov_deg": 100.0},
                {"video": "video1.mp4", "frame_offset": 1, "fov_deg": 100.0, "yaw_deg": 120.0},
            ]
        },
    )


def _rig_files() -> dict[str, bytes]:
    images = seed_images()
    return {"cam0.png": images["rgb8.png"], "cam1.exr": images["float.exr"], "cam2.jpg": images["rgb.jpg"],
            "video0.mp4": seed_videos()["plain.mp4"], "video1.mp4": seed_videos()["plain.mp4"]}  # fmt: skip


@st.composite
def _rig_camera_files(draw) -> dict[str, bytes]:
    """The rig's camera files, one of them now and then replaced by a mutated image."""
    files = _rig_files()
    if one_in(draw, 5):
        name = draw(st.sampled_from(("cam0.png", "cam1.exr", "cam2.jpg")))
        files[name] = draw(mutated_bytes(files[name], header=512))
    return files


@st.composite
def rig_cases(draw) -> Case:
    """A seed rig, mutated, written as TOML (load_rig)."""
    document = draw(mutated_document(draw(st.sampled_from(seed_rigs())), RIG_KEYS))
    return Case("rig", {**draw(_rig_camera_files()), "rig.toml": toml_text(document).encode()})


@st.composite
def rig_text_cases(draw) -> Case:
    """A seed rig (mutated now and then) as TOML text, the text then edited (load_rig)."""
    document = draw(st.sampled_from(seed_rigs()))
    if draw(st.booleans()):
        document = draw(mutated_document(document, RIG_KEYS))
    return Case("rig-text", {**draw(_rig_camera_files()), "rig.toml": draw(mutated_text(toml_text(document)))})


def _run_rig(folder: Path, payload: None) -> None:
    """load_rig; a rig read has usable cameras and an automatic panorama height."""
    import numpy as np

    from terrell.stitch.rig import AUTO_HEIGHT_LIMIT, auto_height, load_rig

    loaded, rig = attempt(load_rig, folder / "rig.toml")
    if not loaded:
        return
    height = auto_height(rig)
    assert 2 <= height <= AUTO_HEIGHT_LIMIT and height % 2 == 0, height
    for camera in rig.cameras:
        assert camera.width > 0 and camera.height > 0 and math.isfinite(camera.focal_px) and camera.focal_px > 0, camera
        matrix = camera.matrix
        assert np.allclose(matrix.T @ matrix, np.eye(3), atol=ROTATION_ATOL), matrix


def _rig_seed(target: str, index: int) -> Callable[[], Case]:
    return lambda: Case(target, {**_rig_files(), "rig.toml": toml_text(seed_rigs()[index]).encode()})


# ---------------------------------------------------------------------------------------------------
# File names
# ---------------------------------------------------------------------------------------------------


def _run_paths(folder: Path, name: str) -> None:
    """Every reader given one fuzzed file name (in the case's folder: a leading / is dropped, so that
    nothing outside it is named): each refuses it in one line or reads what is there."""
    from terrell.film import load_scene
    from terrell.io.images import read_image, read_image_codes
    from terrell.io.spectral_exr import is_spectral_exr, read_spectral_exr
    from terrell.io.spherical_metadata import read_spherical_metadata
    from terrell.io.video import read_video_info
    from terrell.sources import load_panorama
    from terrell.stitch.rig import load_rig

    path = folder / name.lstrip("/")
    for reader in (
        read_image,
        read_image_codes,
        load_panorama,
        read_spectral_exr,
        read_spherical_metadata,
        read_video_info,
        load_rig,
        load_scene,
    ):
        attempt(reader, path)
    assert is_spectral_exr(path) in (True, False)


@st.composite
def path_cases(draw) -> Case:
    """A file name of any shape beside a valid panorama ("pano.jpg")."""
    name = draw(st.sampled_from(PATH_STRINGS) | st.text(max_size=20))
    return Case("paths", {"pano.jpg": seed_images()["rgb.jpg"]}, name)


# ---------------------------------------------------------------------------------------------------
# The targets
# ---------------------------------------------------------------------------------------------------

TARGETS: dict[str, Target] = {
    target.name: target
    for target in (
        Target("scene", "parse_scene on mutated scene mappings", scene_cases, _scene_seed, _run_scene),
        Target("scene-text", "load_scene on edited TOML text", scene_text_cases, _scene_text_seed, _run_scene_text),
        Target(
            "positions-csv",
            "parse_scene and Recording on fuzzed positions CSVs",
            positions_cases,
            _positions_seed,
            _run_positions,
        ),
        Target("rig", "load_rig on mutated rig documents", rig_cases, _rig_seed("rig", 2), _run_rig),
        Target("rig-text", "load_rig on edited TOML text", rig_text_cases, _rig_seed("rig-text", 1), _run_rig),
        Target(
            "jpeg",
            "read_image, load_panorama: JPEG segments, frame size, truncation",
            lambda: image_cases("jpeg", (".jpg",)),
            _image_seed("jpeg", "rgb.jpg"),
            _run_images,
        ),
        Target(
            "png",
            "read_image, load_panorama: PNG header, chunks and CRCs",
            lambda: image_cases("png", (".png",)),
            _image_seed("png", "rgb16.png"),
            _run_images,
        ),
        Target(
            "tiff",
            "read_image, load_panorama: TIFF directory entries",
            lambda: image_cases("tiff", (".tif",)),
            _image_seed("tiff", "float.tif"),
            _run_images,
        ),
        Target(
            "exr",
            "read_image, load_panorama: OpenEXR bytes",
            lambda: image_cases("exr", (".exr",)),
            _image_seed("exr", "ap1.exr"),
            _run_images,
        ),
        Target(
            "hdr",
            "read_image, load_panorama: Radiance .hdr bytes",
            lambda: image_cases("hdr", (".hdr",)),
            _image_seed("hdr", "rle.hdr"),
            _run_images,
        ),
        Target(
            "hdr-header",
            "read_image, load_panorama: Radiance .hdr header lines and resolution",
            radiance_cases,
            _image_seed("hdr-header", "flat.hdr"),
            _run_images,
        ),
        Target(
            "spectral-name",
            "parse_spectral_channel_name",
            lambda: st.builds(lambda n: Case("spectral-name", {}, n), SPECTRAL_NAMES),
            lambda: Case("spectral-name", {}, "S0.550,000000nm"),
            _run_spectral_name,
        ),
        Target(
            "spectral-exr",
            "read_spectral_exr on EXRs with fuzzed channels",
            spectral_exr_cases,
            lambda: Case("spectral-exr", {"bands.exr": seed_images()["spectral.exr"]}, "bands.exr"),
            _run_spectral_exr,
        ),
        Target(
            "mp4-read",
            "read_spherical_metadata on mangled MP4s",
            lambda: mp4_cases("mp4-read"),
            _mp4_seed("mp4-read"),
            _run_mp4_read,
        ),
        Target(
            "mp4-inject",
            "inject_spherical_metadata on mangled MP4s",
            lambda: mp4_cases("mp4-inject"),
            _mp4_seed("mp4-inject"),
            _run_mp4_inject,
        ),
        Target(
            "mp4-info",
            "read_video_info (ffmpeg) on mangled MP4s",
            lambda: mp4_cases("mp4-info"),
            _mp4_seed("mp4-info"),
            _run_video_info,
        ),
        Target(
            "paths",
            "every reader on file names of every shape",
            path_cases,
            lambda: Case("paths", {"pano.jpg": seed_images()["rgb.jpg"]}, "pano.jpg"),
            _run_paths,
            seed_reads=False,
        ),
    )
}

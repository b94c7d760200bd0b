"""Native libraries' messages kept off the terminal.

The C and C++ decoders terrell drives print on the process's standard output and error, past Python:
libjpeg its warnings ("Corrupt JPEG data: premature end of data segment"), libpng its errors and
warnings ("libpng error: IHDR: CRC error"), OpenEXR the errors of its core library and a warning of its
Python binding, OpenCV its log (which :mod:`terrell.io.opencv` also silences at import). terrell reports
a file it cannot read in one line of its own; what a library said is captured here and either used
(libjpeg's report of missing image data refuses the file) or dropped, never shown.

:func:`native_output_captured` points file descriptors 1 and 2 at an anonymous temporary file while a
decoder runs and hands back the lines written there. Python's streams are flushed before, and the C
library's stdio buffers both before and after, so that nothing printed earlier is swallowed and nothing
printed during the call escapes later from a buffer (OpenEXR's binding writes through ``std::cout``,
buffered when the output is not a terminal). Descriptors belong to the whole process: one lock
serialises the captures, and Python's ``sys.stderr`` is pointed at the saved descriptor meanwhile,
so that progress lines of other threads still reach the terminal (``sys.stdout`` stays captured:
OpenEXR's binding prints its warnings through it). A line another thread is half-way through
printing as a capture starts may lose its end to the capture. As it ends, the descriptors are put
back before ``sys.stderr`` is, and a thread still holding the capture's stand-in writes on through it
to the restored stream: no line is lost there, and none is split between the capture and the terminal.

Private to :mod:`terrell.io`.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import tempfile
import threading
from collections.abc import Iterator

__all__ = ["native_output_captured"]

#: At most this much captured output is read back (a library in a loop must not fill memory); the
#: messages that matter are the first lines.
_MAX_CAPTURED_BYTES = 1 << 16

#: Serialises captures: the redirected descriptors are the process's.
_LOCK = threading.RLock()


def _c_library():
    """The C runtime, for ``fflush(NULL)``; None where it cannot be loaded."""
    for load in (lambda: ctypes.CDLL(None), lambda: ctypes.cdll.msvcrt):
        try:
            library = load()
            library.fflush.argtypes = [ctypes.c_void_p]
            return library
        except (OSError, TypeError, AttributeError):
            continue
    return None


_LIBC = _c_library()


def _flush_c_streams() -> None:
    """Flush every C stdio stream (``fflush(NULL)``), so that buffered output goes where fd 1/2 point now."""
    if _LIBC is not None:
        _LIBC.fflush(None)


def _flush_python_streams() -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, OSError, ValueError):
            stream.flush()


def _stream_on(fd: int, like):
    """A stand-in for ``like`` writing to descriptor ``fd`` (not closing it), with ``like``'s encoding
    (a :class:`_Relay`); ``like`` itself if it has no descriptor (a test's capture object: not affected
    by the redirection)."""
    try:
        like.fileno()
    except (AttributeError, OSError, ValueError):
        return like
    encoding = getattr(like, "encoding", None) or "utf-8"
    errors = getattr(like, "errors", None) or "backslashreplace"
    return _Relay(open(fd, "w", encoding=encoding, errors=errors, closefd=False, buffering=1), like)


class _Relay:
    """``sys.stderr`` during a capture: writes go to the terminal's saved descriptor until
    :meth:`release`, then to the restored stream. A thread that took ``sys.stderr`` during the capture
    may still be printing after it (``print`` writes a line and its end in two calls): its writes must
    neither fail on a closed stream nor land on a descriptor about to be closed."""

    def __init__(self, stream, restored) -> None:
        self._lock = threading.Lock()
        self._stream = stream
        self._target = stream
        self._restored = restored

    def write(self, text: str) -> int:
        with self._lock:
            return self._target.write(text)

    def flush(self) -> None:
        with self._lock:
            self._target.flush()

    def release(self) -> None:
        """Send later writes to the restored stream and close the stream on the saved descriptor
        (which the caller closes afterwards)."""
        with self._lock:
            self._target = self._restored
            self._stream.close()

    def __getattr__(self, name: str):
        # Everything else (encoding, isatty, fileno, …) as the current target has it.
        return getattr(self._target, name)


@contextlib.contextmanager
def native_output_captured() -> Iterator[list[str]]:
    """Descriptors 1 and 2 redirected to an anonymous temporary file for the ``with`` block.

    Yields a list that, once the block has ended (normally or not), holds the lines written to them.
    Where the descriptors cannot be duplicated (a process without them), the block runs uncaptured and
    the list stays empty.
    """
    lines: list[str] = []
    with _LOCK:
        _flush_python_streams()
        _flush_c_streams()
        try:
            # TemporaryFile has no name (unlinked at once on POSIX, deleted on close elsewhere): no
            # file is left behind, whatever happens.
            capture = tempfile.TemporaryFile()
        except OSError:
            capture = None
        try:
            saved = (os.dup(1), os.dup(2))
        except OSError:
            saved = None
        if capture is None or saved is None:
            if capture is not None:
                capture.close()
            yield lines
            return
        # Python's sys.stderr keeps writing to the terminal meanwhile (through the saved descriptor):
        # only the native libraries' writes to fd 2 are captured there, so another thread's progress
        # line (the CLI's heartbeat during a long decode) is not lost.
        streams = (sys.stdout, sys.stderr)
        # sys.stdout stays captured: OpenEXR's binding prints its warnings through it.
        stand_ins = (sys.stdout, _stream_on(saved[1], sys.stderr))
        try:
            sys.stdout, sys.stderr = stand_ins
            os.dup2(capture.fileno(), 1)
            os.dup2(capture.fileno(), 2)
            yield lines
        finally:
            _flush_c_streams()
            _flush_python_streams()
            # The descriptors first: from here on the process's stderr is the terminal again, so a
            # write through either the stand-in or the restored stream reaches it.
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            sys.stdout, sys.stderr = streams
            for stand_in in stand_ins:
                if isinstance(stand_in, _Relay):  # a stand-in of its own, not the stream itself
                    stand_in.release()  # its descriptor is the saved one, closed below
            os.close(saved[0])
            os.close(saved[1])
            with capture:
                capture.seek(0)
                text = capture.read(_MAX_CAPTURED_BYTES).decode("utf-8", errors="replace")
            lines.extend(line for line in text.splitlines() if line.strip())

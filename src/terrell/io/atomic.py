"""Atomic file output: write to a temporary file beside the target, then rename it into place.

A render that fails or is interrupted half-way must not leave a truncated image under the final name,
nor destroy an existing file of that name. :func:`atomic_path` hands out a fresh temporary path in the
target's own directory (same file system, so the final :func:`os.replace` is an atomic rename on
POSIX and Windows) whose name keeps the final extension, because encoders such as OpenCV's choose the
format from it.

The guarantee is against failures and concurrent readers, not power loss: the data are not fsync'ed.

References
----------
- POSIX.1-2017, ``rename()``: "If the link named by the new argument exists, it shall be removed and
  old renamed to new. [...] there shall be no point at which a link named new does not exist."
- Python documentation, :func:`os.replace`.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from terrell.errors import OutputError

__all__ = ["atomic_path"]


@contextlib.contextmanager
def atomic_path(final_path: str | os.PathLike[str]) -> Iterator[Path]:
    """Context manager yielding a temporary path that replaces ``final_path`` on success.

    The temporary file is created empty (with the usual permissions, i.e. 0o666 less the umask) in the
    directory of ``final_path``, named ``.<name>.tmp-<random><ext>``; the caller writes or overwrites
    it. When the ``with`` block ends normally it is renamed onto ``final_path`` with
    :func:`os.replace`; when the block raises anything (including ``KeyboardInterrupt``) it is deleted
    and the exception propagates unchanged, leaving any existing ``final_path`` untouched.

    Parameters
    ----------
    final_path : str or os.PathLike
        Where the file must end up. Its directory must exist and be writable.

    Yields
    ------
    pathlib.Path
        The temporary path, in the same directory and with the same extension as ``final_path``.

    Raises
    ------
    OutputError
        If the directory does not exist, is not a directory or is not writable, if ``final_path`` is an
        existing directory, or if the final rename fails (one-line message naming the path).
    TypeError
        If ``final_path`` is not a str or path-like object.
    """
    if not isinstance(final_path, (str, os.PathLike)):
        raise TypeError(f"final_path must be a str or os.PathLike, got {type(final_path).__name__}")
    final = Path(final_path)
    directory = final.parent
    # Check the cheap, common mistakes first so the message can say exactly what is wrong.
    if not directory.exists():
        raise OutputError(f"cannot write '{final}': directory '{directory}' does not exist")
    if not directory.is_dir():
        raise OutputError(f"cannot write '{final}': '{directory}' is not a directory")
    if final.is_dir():
        raise OutputError(f"cannot write '{final}': it is an existing directory")

    temporary = _create_temporary(final)
    try:
        yield temporary
    except BaseException:
        # Any failure inside the block: the half-written file must not survive.
        _remove_quietly(temporary)
        raise
    if not temporary.exists():
        raise OutputError(f"cannot write '{final}': temporary file '{temporary}' disappeared")
    try:
        os.replace(temporary, final)
    except OSError as error:
        _remove_quietly(temporary)
        raise OutputError(f"cannot write '{final}': {_reason(error)}") from error


# --- private helpers -------------------------------------------------------------------------------

#: Random hex digits in a temporary name (64 bits: collisions between concurrent writers are negligible,
#: and O_EXCL catches the rest).
_RANDOM_BYTES = 8
_CREATE_ATTEMPTS = 16


def _create_temporary(final: Path) -> Path:
    """Create an empty, new temporary file beside ``final`` and return its path."""
    # The suffix is the final extension so that extension-driven encoders pick the right format;
    # the leading dot hides the file from ordinary listings while it is being written.
    for _ in range(_CREATE_ATTEMPTS):
        name = f".{final.stem}.tmp-{secrets.token_hex(_RANDOM_BYTES)}{final.suffix}"
        temporary = final.with_name(name)
        try:
            # O_EXCL: never reuse or clobber a file that someone else created; mode 0o666 lets the
            # umask decide the permissions, as for any ordinary new file (mkstemp would give 0o600).
            descriptor = os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        except OSError as error:
            raise OutputError(f"cannot write '{final}': {_reason(error)}") from error
        os.close(descriptor)
        return temporary
    raise OutputError(f"cannot write '{final}': could not create a unique temporary file")


def _remove_quietly(path: Path) -> None:
    """Delete ``path`` if it exists; a failure here must not hide the original error."""
    with contextlib.suppress(OSError):
        path.unlink(missing_ok=True)


def _reason(error: OSError) -> str:
    """A short, one-line description of an OS error (``strerror`` without the errno noise)."""
    if isinstance(error, PermissionError):
        return "permission denied"
    text = (error.strerror or str(error) or type(error).__name__).splitlines()[0]
    return text[:1].lower() + text[1:]

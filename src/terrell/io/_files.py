"""File helpers the io modules share: path arguments, input checks and one-line OS error reasons.

Private to :mod:`terrell.io` (images, spectral EXR): every message names the file and says what is
wrong in one line.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from terrell.errors import InputError

__all__ = ["as_path", "describe_extension", "check_input_file", "file_problem", "read_bytes", "os_reason", "names_text"]

#: At most this many names are listed in a message, each cut to this many characters: a file's
#: channel list is its writer's to choose, and the message must stay one readable line.
_MAX_NAMES_SHOWN = 12
_MAX_NAME_CHARACTERS = 40


def as_path(path: object) -> Path:
    """``path`` as a Path, or a TypeError saying what was expected."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}")
    return Path(path)


def describe_extension(extension: str) -> str:
    """What is wrong with an unsupported extension, for an error message."""
    return f"unsupported extension '{extension}'" if extension else "no file extension"


def check_input_file(file: Path, extension: str | None, supported: tuple[str, ...] = ()) -> None:
    """Raise InputError unless ``file`` is an existing, non-empty regular file whose ``extension`` is
    one of ``supported`` (any type if ``extension`` is None: the caller judges the content)."""
    try:
        status = file.stat()
    except FileNotFoundError:
        raise InputError(f"cannot read '{file}': no such file") from None
    except OSError as error:
        raise InputError(f"cannot read '{file}': {os_reason(error)}") from None
    except ValueError:  # "embedded null byte": no file system takes the name
        raise InputError(f"cannot read '{file}': not a valid path (it holds a NUL character)") from None
    if file.is_dir():
        raise InputError(f"cannot read '{file}': it is a directory, not an image file")
    if extension is not None and extension not in supported:
        raise InputError(
            f"cannot read '{file}': {describe_extension(extension)} (expected one of {', '.join(supported)})"
        )
    if status.st_size == 0:
        raise InputError(f"cannot read '{file}': the file is empty")


def file_problem(file: Path) -> str | None:
    """None if ``file`` is an existing regular file, else what is wrong in a few words ("no such
    file", "it is a directory", the OS's reason) — never an exception, where pathlib's ``is_file``
    raises for a name too long (OSError) or one holding a NUL character (ValueError)."""
    try:
        status = file.stat()
    except (FileNotFoundError, NotADirectoryError):
        return "no such file"
    except OSError as error:
        return os_reason(error)
    except ValueError:
        return "not a valid path (it holds a NUL character)"
    if stat.S_ISDIR(status.st_mode):
        return "it is a directory"
    if not stat.S_ISREG(status.st_mode):
        return "not a regular file"
    return None


def read_bytes(file: Path) -> bytes:
    """The whole file, or an InputError with the OS's reason."""
    try:
        return file.read_bytes()
    except OSError as error:
        raise InputError(f"cannot read '{file}': {os_reason(error)}") from None


def os_reason(error: OSError) -> str:
    """A short, one-line description of an OS error."""
    if isinstance(error, PermissionError):
        return "permission denied"
    if isinstance(error, IsADirectoryError):
        return "it is a directory"
    text = (error.strerror or str(error) or type(error).__name__).splitlines()[0]
    return text[:1].lower() + text[1:]


def names_text(names) -> str:
    """Names from a file (channel names) for a one-line message: sorted, each as it is if printable and
    quoted with escapes if not (a name may hold a line break or a terminal escape), long ones and long
    lists cut short; "none" for no names."""
    shown = []
    for name in sorted(names)[:_MAX_NAMES_SHOWN]:
        text = name if name.isprintable() else repr(name)
        shown.append(text if len(text) <= _MAX_NAME_CHARACTERS else text[: _MAX_NAME_CHARACTERS - 1] + "…")
    if len(names) > _MAX_NAMES_SHOWN:
        shown.append(f"… ({len(names)} in all)")
    return ", ".join(shown) or "none"

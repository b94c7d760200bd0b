"""Configuration files (scenes, rigs): reading TOML and checking every key, with one-line errors.

One reader for every TOML file terrell takes: :func:`read_toml` turns a file into a mapping, and
:class:`TableReader` reads one table's keys, each checked (type, range, whether it is used at all:
an unknown key is an error, with the nearest known one suggested), failing with one
:class:`~terrell.errors.InputError` line ``'<file>': [table.key] expected …, got …``. :func:`show`
writes a value as the file would, kept short.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NoReturn

from terrell.errors import InputError
from terrell.io._files import file_problem

__all__ = [
    "MISSING",
    "file_problem",
    "TableReader",
    "read_toml",
    "show",
    "one_line",
    "unknown_message",
    "interval",
    "number_text",
    "resolve_path",
    "absolute_path",
]


def read_toml(path: str | os.PathLike[str], kind: str) -> dict[str, Any]:
    """The mapping of a TOML file (``kind`` names it in errors: "scene", "rig").

    Raises
    ------
    InputError
        One line naming the file: it cannot be read (with the OS's reason), is not UTF-8, or has a
        TOML syntax error (with its line).
    """
    label = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"'{label}': cannot read the {kind} file ({exc.strerror or exc})") from None
    except ValueError:  # "embedded null byte"
        raise InputError(f"'{label}': cannot read the {kind} file (its name holds a NUL character)") from None
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"'{label}': not a TOML file: not UTF-8 text (byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(one_line(f"'{label}': TOML syntax error: {exc}")) from None
    except RecursionError:
        # tomllib parses arrays and inline tables recursively: a few hundred nested brackets exhaust
        # Python's stack (no scene or rig nests deeper than 3).
        raise InputError(f"'{label}': TOML syntax error: arrays or inline tables nested too deeply") from None


#: The default of a required key.
MISSING: Any = object()


class TableReader:
    """Reads one table's keys, each checked, and knows which keys were used."""

    def __init__(self, label: str, table: str, mapping: Any, keys: tuple[str, ...], *, kind: str = "scene"):
        self.label, self.table, self.keys, self.kind = label, table, keys, kind
        if not isinstance(mapping, Mapping):
            self.fail(None, f"expected a table with keys {', '.join(keys)}, got {show(mapping)}")
        self.mapping = mapping
        self.used: set[str] = set()
        self.reasons: dict[str, str] = {}
        for key in mapping:
            if key not in keys:
                self.fail(key, unknown_message("key", key, keys, f"[{table}]"))

    # -- plumbing -------------------------------------------------------------------------------------
    def fail(self, key: str | None, message: str) -> NoReturn:
        where = self.table if key is None else f"{self.table}.{key}"
        raise InputError(one_line(f"'{self.label}': [{where}] {message}"))

    def has(self, key: str) -> bool:
        return key in self.mapping

    def peek(self, key: str) -> Any:
        return self.mapping[key]

    def raw(self, key: str) -> Any:
        self.used.add(key)
        return self.mapping[key]

    def _take(self, key: str, expected: str, default: Any, required_why: str | None = None) -> Any:
        if key not in self.mapping:
            if default is MISSING:
                why = f"required {required_why}" if required_why else "required"
                self.fail(key, f"expected {expected} ({why}), got nothing")
            return default
        return self.raw(key)

    def unused(self, keys: tuple[str, ...], reason: str) -> None:
        """Keys that this scene does not use: an error if present (reported by :meth:`finish`)."""
        for key in keys:
            self.reasons.setdefault(key, reason)

    def finish(self) -> None:
        for key, value in self.mapping.items():
            if key not in self.used:
                reason = self.reasons.get(key, "is not used by this scene")
                self.fail(key, f"expected no {key}: it {reason}; remove it, got {show(value)}")

    # -- checked values -------------------------------------------------------------------------------
    def number(
        self, key, lo, hi, *, lo_open=False, hi_open=False, unit="", what=None, default=MISSING, required_why=None
    ) -> float:
        expected = f"{what or 'a number'} in {interval(lo, hi, lo_open, hi_open)}{unit}"
        value = self._take(key, expected, default, required_why)
        if value is default and key not in self.mapping:
            return value
        return self._check_number(key, value, lo, hi, lo_open, hi_open, expected)

    def _check_number(self, key, value, lo, hi, lo_open, hi_open, expected, shown=None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"expected {expected}, got {shown or show(value)}")
        try:
            x = float(value)
        except OverflowError:  # a TOML integer beyond any float
            x = math.inf
        ok = math.isfinite(x) and (lo < x if lo_open else lo <= x) and (x < hi if hi_open else x <= hi)
        if not ok:
            self.fail(key, f"expected {expected}, got {shown or show(value)}")
        return x

    def integer(self, key, lo, hi, *, default=MISSING) -> int:
        expected = f"an integer in {lo}..{hi}"
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
            self.fail(key, f"expected {expected}, got {show(value)}")
        return int(value)

    def boolean(self, key, *, default=MISSING) -> bool:
        value = self._take(key, "true or false", default)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {show(value)}")
        return value

    def string(self, key, expected, *, default=MISSING) -> str:
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, str) or not value.strip():
            self.fail(key, f"expected {expected}, got {show(value)}")
        return value

    def path_string(self, key, expected, *, default=MISSING) -> str:
        """A string that names a file (:meth:`string`); it cannot hold a NUL character, which no file
        system takes (and which makes Python's file functions raise ValueError)."""
        value = self.string(key, expected, default=default)
        if isinstance(value, str) and "\0" in value:
            self.fail(key, f"expected {expected}, got {show(value)} (a path cannot hold a NUL character)")
        return value

    def path(self, key, base: Path, expected) -> Path:
        return resolve_path(self.path_string(key, f"{expected} (a path, relative to the {self.kind} file)"), base)

    def choice(self, key, choices, *, default=MISSING, what=None) -> str:
        expected = what or ("one of " + ", ".join(f'"{c}"' for c in choices))
        value = self._take(key, expected, default)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, str) or value not in choices:
            hint = ""
            if isinstance(value, str):
                close = difflib.get_close_matches(value.lower(), choices, n=1, cutoff=0.6)
                hint = f' (did you mean "{close[0]}"?)' if close else ""
            self.fail(key, f"expected {expected}, got {show(value)}{hint}")
        return value

    def option(self, option, *, default=MISSING) -> str:
        """The value of a :class:`terrell.options.Choice` (its name is the key; default: its default)."""
        return self.choice(option.name, option.choices, default=option.default if default is MISSING else default)

    def checked(self, key, value, check, expected):
        """``check(value)`` (a :mod:`terrell.options` check), its ``ValueError`` reported as this
        reader's one line: ``expected …, got …``."""
        try:
            return check(value)
        except ValueError:
            self.fail(key, f"expected {expected}, got {show(value)}")

    def _list(self, key, expected, default, count=None, count_why=None, required_why=None) -> list | Any:
        value = self._take(key, expected, default, required_why)
        if value is default and key not in self.mapping:
            return value
        if not isinstance(value, (list, tuple)):
            self.fail(key, f"expected {expected}, got {show(value)}")
        if count is not None and len(value) != count:
            why = f" ({count_why})" if count_why else ""
            self.fail(key, f"expected {expected}: {count} values{why}, got {len(value)}: {show(value)}")
        return list(value)

    def number_list(
        self, key, count, lo, hi, *, lo_open=False, hi_open=False, what, count_why=None, default=MISSING
    ) -> tuple[float, ...]:
        each = f"in {interval(lo, hi, lo_open, hi_open)}" if math.isfinite(lo) or math.isfinite(hi) else "finite"
        expected = f"a list of {what}, each {each}"
        values = self._list(key, expected, default, count, count_why)
        if values is default and key not in self.mapping:
            return tuple(values)
        return tuple(
            self._check_number(key, v, lo, hi, lo_open, hi_open, expected, f"{show(v)} at index {i}")
            for i, v in enumerate(values)
        )

    def angles(self, key, count, *, default) -> tuple[float, ...]:
        names = ("yaw", "pitch", "roll")[:count]
        expected = f"[{', '.join(names)}] in degrees (finite, pitch in [-90, 90])"
        values = self._list(key, expected, default, count)
        if values is default and key not in self.mapping:
            return tuple(map(math.radians, default))
        out = []
        for i, v in enumerate(values):
            lo, hi = (-90.0, 90.0) if i == 1 else (-math.inf, math.inf)
            out.append(
                math.radians(
                    self._check_number(key, v, lo, hi, False, False, expected, f"{show(values)} ({names[i]} {show(v)})")
                )
            )
        return tuple(out)


def absolute_path(path: Path) -> Path:
    """``path`` made absolute and normalised (``~`` expanded)."""
    return Path(os.path.normpath(os.path.abspath(os.path.expanduser(path))))


def resolve_path(text: str, base: Path) -> Path:
    """A path from a file, relative to ``base`` unless absolute (``~`` expanded), normalised.

    ``~user`` of a user who does not exist stays as written, as in a shell (``os.path.expanduser``;
    pathlib's ``expanduser`` raises RuntimeError for it)."""
    p = Path(os.path.expanduser(text))
    return Path(os.path.normpath(p if p.is_absolute() else base / p))


def one_line(text: str) -> str:
    """``text`` with its whitespace runs (line breaks included) made single spaces."""
    return " ".join(text.split())


def unknown_message(what: str, name: str, known: tuple[str, ...], where: str = "") -> str:
    """The error text for an unknown key or table ``name``: what was expected, and the nearest known name."""
    close = difflib.get_close_matches(str(name).lower(), known, n=1, cutoff=0.6)
    if not close and what == "table" and str(name).lower() == "color":
        close = ["colour"]
    hint = f"; did you mean {close[0]}?" if close else ""
    listing = ", ".join(known)
    scope = f" of {where}" if where else ""
    return f"expected a {what}{scope} ({listing}), got unknown {what} {show(name)}{hint}"


def interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    """An interval as text, ``[lo, hi)`` and the like (infinite ends open)."""
    lo_open, hi_open = lo_open or math.isinf(lo), hi_open or math.isinf(hi)
    return f"{'(' if lo_open else '['}{number_text(lo)}, {number_text(hi)}{')' if hi_open else ']'}"


def number_text(x: float) -> str:
    """A bound as text (``∞`` for infinity)."""
    if math.isinf(x):
        return "∞" if x > 0 else "-∞"
    return f"{x:g}" if abs(x) < 1e6 else f"{x:.0f}"


def show(value: Any, depth: int = 0) -> str:
    """A value as the scene file would write it (strings quoted), kept short."""
    if value is None:
        return "None (not a TOML value)"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
        # Long values (paths) keep their end, where the file name is.
        return text if len(text) <= 80 else '"…' + text[-77:]
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        text = str(value)
        return text if len(text) <= 24 else f"{text[:12]}…({len(text)} digits)"
    if isinstance(value, (list, tuple)):
        if depth > 1:
            return "[…]"
        items = [show(v, depth + 1) for v in value[:8]]
        return "[" + ", ".join(items) + (", …]" if len(value) > 8 else "]")
    if isinstance(value, Mapping):
        keys = ", ".join(str(k) for k in list(value)[:6])
        return f"a table {{{keys}{', …' if len(value) > 6 else ''}}}"
    return f"{value} (a {type(value).__name__})"

"""Tests of terrell.io.atomic.atomic_path: rename on success, clean up on failure, clear errors."""

from __future__ import annotations

import os
import stat

import pytest

from terrell.errors import OutputError
from terrell.io import atomic
from terrell.io.atomic import atomic_path


def files_in(directory):
    """Names of everything in ``directory``, hidden files included."""
    return sorted(os.listdir(directory))


def test_success_renames_temporary_onto_final(tmp_path):
    final = tmp_path / "render.png"
    with atomic_path(final) as temporary:
        # Same directory, hidden, keeps the extension (encoders choose the format from it).
        assert temporary.parent == tmp_path
        assert temporary.name.startswith(".render.tmp-")
        assert temporary.suffix == ".png"
        assert temporary.exists()
        assert not final.exists()
        temporary.write_bytes(b"new")
    assert final.read_bytes() == b"new"
    assert files_in(tmp_path) == ["render.png"]


def test_success_replaces_existing_file(tmp_path):
    final = tmp_path / "out.exr"
    final.write_bytes(b"old")
    with atomic_path(str(final)) as temporary:
        temporary.write_bytes(b"new")
    assert final.read_bytes() == b"new"
    assert files_in(tmp_path) == ["out.exr"]


def test_temporary_names_are_unique(tmp_path):
    final = tmp_path / "a.jpg"
    with atomic_path(final) as first, atomic_path(final) as second:
        assert first != second
        first.write_bytes(b"1")
        second.write_bytes(b"2")
    assert final.read_bytes() in (b"1", b"2")
    assert files_in(tmp_path) == ["a.jpg"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_failure_removes_temporary_and_keeps_existing_file(tmp_path, error):
    final = tmp_path / "out.png"
    final.write_bytes(b"old")
    with pytest.raises(type(error)):
        with atomic_path(final) as temporary:
            temporary.write_bytes(b"half")
            raise error
    assert final.read_bytes() == b"old"
    assert files_in(tmp_path) == ["out.png"]


def test_failure_without_existing_file_leaves_nothing(tmp_path):
    with pytest.raises(ValueError, match="bad"):
        with atomic_path(tmp_path / "x.png") as temporary:
            temporary.write_bytes(b"half")
            raise ValueError("bad")
    assert files_in(tmp_path) == []


def test_missing_directory(tmp_path):
    final = tmp_path / "no-such-dir" / "x.png"
    with pytest.raises(OutputError, match="does not exist") as info:
        with atomic_path(final):
            pytest.fail("the block must not run")
    message = str(info.value)
    assert "x.png" in message and "\n" not in message
    assert files_in(tmp_path) == []


def test_parent_is_a_file(tmp_path):
    (tmp_path / "file").write_bytes(b"")
    with pytest.raises(OutputError, match="not a directory"):
        with atomic_path(tmp_path / "file" / "x.png"):
            pass


def test_final_path_is_a_directory(tmp_path):
    (tmp_path / "x.png").mkdir()
    with pytest.raises(OutputError, match="directory"):
        with atomic_path(tmp_path / "x.png"):
            pass
    assert files_in(tmp_path) == ["x.png"]


def test_permission_error_is_output_error(tmp_path, monkeypatch):
    # Root ignores directory permissions, so simulate the refusal where the temporary is created.
    real_open = os.open

    def refusing_open(path, *args, **kwargs):
        if os.path.dirname(os.fspath(path)) == str(tmp_path):
            raise PermissionError(13, "Permission denied")
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(atomic.os, "open", refusing_open)
    with pytest.raises(OutputError, match="permission denied") as info:
        with atomic_path(tmp_path / "x.png"):
            pytest.fail("the block must not run")
    assert "x.png" in str(info.value)
    monkeypatch.undo()
    assert files_in(tmp_path) == []


def test_failed_rename_is_output_error_and_cleans_up(tmp_path, monkeypatch):
    def failing_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", failing_replace)
    with pytest.raises(OutputError, match="no space left on device"):
        with atomic_path(tmp_path / "x.png") as temporary:
            temporary.write_bytes(b"data")
    assert files_in(tmp_path) == []


def test_temporary_removed_by_caller_is_output_error(tmp_path):
    with pytest.raises(OutputError, match="disappeared"):
        with atomic_path(tmp_path / "x.png") as temporary:
            temporary.unlink()
    assert files_in(tmp_path) == []


def test_new_file_gets_ordinary_permissions(tmp_path):
    # A temporary made by mkstemp would be 0o600; the output must be an ordinary file (0o666 − umask).
    umask = os.umask(0)
    os.umask(umask)
    final = tmp_path / "x.png"
    with atomic_path(final) as temporary:
        temporary.write_bytes(b"data")
    assert stat.S_IMODE(final.stat().st_mode) == 0o666 & ~umask


def test_rejects_non_path():
    with pytest.raises(TypeError, match="str or os.PathLike"):
        with atomic_path(42):
            pass

"""The render loops' compile cache (terrell.render.compile_cache, terrell.render.warm): on an empty cache
the first geometry view starts the colour loop's compile in a second process, a colour view waits for a
compile that is running rather than compiling the same loop twice, and the warm-up command refuses
what it does not know in one line.

The compiles themselves are not run here (each takes ~10 s): ``make test`` runs
``python -m terrell.render.warm all`` before the tests, so a broken warm-up fails there.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from terrell.render import compile_cache
from terrell.render.loop import render_colour_kernel, render_kernel

#: How long the fake compile below runs (s), and the slack a wait for it may take beyond that (the
#: poll's period and a process's start on a busy machine).
FAKE_COMPILE_S = 0.6
WAIT_SLACK_S = 5.0


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """A process state as after starting: no kernel seen yet, locks in a folder of the test's own."""
    monkeypatch.setattr(compile_cache, "_seen", set())
    monkeypatch.setattr(compile_cache, "_lock_path", lambda family: tmp_path / f"{family}.pid")
    monkeypatch.delenv(compile_cache.BACKGROUND_ENV, raising=False)
    started = []
    monkeypatch.setattr(compile_cache, "spawn", lambda family, nice=0: started.append((family, nice)))
    return started


def test_is_cached_reads_numba_s_index():
    # The tests' renders compiled (or loaded) both loops in this session's cache by now.
    import numpy as np

    import terrell

    terrell.render(terrell.Panorama(np.full((8, 16, 3), 0.5, np.float32)), size=(8, 4), effects="full")
    assert compile_cache.is_cached(render_colour_kernel)


def test_is_cached_is_false_on_an_empty_cache(tmp_path):
    # A fresh process on an empty numba cache: nothing compiled, nothing cached (and nothing compiles
    # to find that out).
    script = (
        "from terrell.render import compile_cache; "
        "from terrell.render.loop import render_kernel, render_colour_kernel; "
        "print(compile_cache.is_cached(render_kernel), compile_cache.is_cached(render_colour_kernel))"
    )
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    assert done.stdout.split() == ["False", "False"]


def test_the_first_geometry_view_on_an_empty_cache_starts_the_colour_compile(fresh, monkeypatch):
    monkeypatch.setattr(compile_cache, "is_cached", lambda kernel: False)
    compile_cache.before_first_call(render_kernel)
    compile_cache.before_first_call(render_kernel)  # once a process
    assert fresh == [("colour", compile_cache._BACKGROUND_NICE)]


def test_nothing_starts_when_cached_or_turned_off(fresh, monkeypatch):
    monkeypatch.setattr(compile_cache, "is_cached", lambda kernel: kernel is render_colour_kernel)
    compile_cache.before_first_call(render_kernel)  # the colour loop is cached already
    monkeypatch.setattr(compile_cache, "_seen", set())
    monkeypatch.setattr(compile_cache, "is_cached", lambda kernel: False)
    monkeypatch.setenv(compile_cache.BACKGROUND_ENV, "0")
    compile_cache.before_first_call(render_kernel)
    assert fresh == []


@pytest.mark.parametrize("kernel", ["colour", "magnifying geometry"])
def test_a_colour_or_magnifying_view_waits_for_the_compile_running_beside_it(fresh, monkeypatch, tmp_path, kernel):
    from terrell.render.loop import MAGNIFYING_KERNELS

    first = render_colour_kernel if kernel == "colour" else MAGNIFYING_KERNELS[render_kernel]
    monkeypatch.setattr(compile_cache, "is_cached", lambda kernel: False)
    # The compile this process started holds the colour lock while it "compiles" (and, once it has
    # exited, is not mistaken for a running one while it waits to be reaped); the background compile
    # takes the colour loop and the geometry loop with the magnification filters, so both wait.
    other = subprocess.Popen([sys.executable, "-c", f"import time; time.sleep({FAKE_COMPILE_S})"])
    monkeypatch.setattr(compile_cache, "_background", other)
    (tmp_path / "colour.pid").write_text(str(other.pid))
    started = time.perf_counter()
    compile_cache.before_first_call(first)
    waited = time.perf_counter() - started
    other.wait()
    assert FAKE_COMPILE_S * 0.5 <= waited <= FAKE_COMPILE_S + WAIT_SLACK_S


def test_no_wait_without_a_running_compile(fresh, monkeypatch, tmp_path):
    monkeypatch.setattr(compile_cache, "is_cached", lambda kernel: False)
    (tmp_path / "colour.pid").write_text("999999999")  # a pid no process has
    started = time.perf_counter()
    compile_cache.before_first_call(render_colour_kernel)
    assert time.perf_counter() - started < 1.0


def test_the_lock_holds_this_process_s_pid_while_it_runs(fresh, tmp_path):
    with compile_cache.compile_lock("colour"):
        assert (tmp_path / "colour.pid").read_text() == str(os.getpid())
        assert not compile_cache._running("colour")  # this process does not wait for itself
    assert not (tmp_path / "colour.pid").exists()


def test_warm_refuses_an_unknown_family_in_one_line():
    done = subprocess.run([sys.executable, "-m", "terrell.render.warm", "everything"], capture_output=True, text=True)
    assert done.returncode == 2 and done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1 and "geometry, colour, planck" in done.stderr

"""Render farms: a film's frames as tasks on a Dask cluster (``dask.distributed``).

:func:`terrell.film.movie.render_movie` with a ``client`` hands its frames here (each rendered by
:func:`terrell.film.frames.render_frame`, as in-process). The film is planned,
and its state file, progress bar and MP4 kept, by the client as in-process; the workers only render:

* **tasks** are frames (chunks of consecutive frames for recorded sources, so that each worker's video
  decoder reads forwards), keyed by the scene's hash and the frame numbers: idempotent, and a frame
  rendered twice (a worker lost after writing it) is written twice with the same bytes;
* **sources** are loaded by each worker from the scene's own paths (a folder every machine sees), once
  per worker and film (:class:`~terrell.film.frames.FilmSources`: the panorama's pyramid, the colour
  tables, a recording's decoders, a rig's stitch). Nothing is scattered from the client: data held by
  one worker alone is lost with it;
* **warm-up**: before any frame is handed out every worker loads the source and renders a 16×8 frame
  of the film's view, so numba's compilation (or its cache's loading) is paid once per worker, at once;
* **frames** are written by the workers atomically (a temporary name, then rename) at the film's frame
  paths; a task returns only the paths and the sha256 of the files, which the client records;
* **automatic exposure** is measured per frame by tasks too and smoothed by the client, as in-process.

Faults: a lost worker's tasks run again elsewhere (Dask reschedules them); a task that has been on
:data:`ALLOWED_FAILURES` workers that died stops the film (it is probably what kills them). A
:class:`~terrell.errors.TerrellError` in a task (a corrupt input frame) is returned, not raised: it is
not retried, and the film stops with that one line. Anything else is retried :data:`FARM_RETRIES` times.
The frames already written are kept whatever stops a film, and a rerun, on a farm or in-process,
renders only the missing ones.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TextIO

from terrell.errors import FarmError, InputError, TerrellError
from terrell.film.frames import (
    FilmJob,
    FilmSources,
    FramePlan,
    film_exposures,
    film_sky,
    frame_view,
    measure_exposure,
    render_frame,
)
from terrell.render.renderer import encode_srgb, render_view

__all__ = ["ALLOWED_FAILURES", "FARM_RETRIES", "connect", "import_distributed", "local_cluster", "render_frames"]

#: Retries of a task that raised something unexpected (not a TerrellError, which is returned and
#: stops the film at once): one, so that a transient fault of one machine (a full temporary disk, a
#: stale NFS handle) costs a frame's time, while a bug fails after two tries instead of looping.
FARM_RETRIES = 1

#: How many workers may die while running one task before the film stops (Dask's
#: ``distributed.scheduler.allowed-failures``), set on the clusters terrell starts: a worker lost once or
#: twice (preempted, killed by a neighbour's memory) loses nothing, while a frame on which three workers
#: have died is probably what kills them (out of memory at that frame's size), so the film stops and
#: names it rather than killing the farm. An existing cluster keeps its own setting (also 3 by default).
ALLOWED_FAILURES = 3

#: The most consecutive frames of a recorded source in one task: long enough that a worker's video
#: decoder reads forwards, short enough that a lost worker costs little and the workers stay balanced.
_MAX_CHUNK = 16

#: Size of the warm-up frame each worker renders before the film (compiles the film's loop).
_WARM_UP_SIZE = (16, 8)

#: How often the progress line asks the scheduler how many workers are alive (s).
_WORKER_POLL_S = 1.0

#: Seconds to wait for a scheduler to answer (a remote one may be slow to accept).
_CONNECT_TIMEOUT_S = 20.0

#: Seconds to wait for the first worker of a cluster.
_WORKER_WAIT_S = 60.0


def import_distributed():
    """The ``distributed`` package, or an :class:`~terrell.errors.InputError` saying how to install it."""
    try:
        import distributed
    except ImportError:
        raise InputError("rendering on a Dask cluster needs the farm extra: pip install 'terrell[farm]'") from None
    return distributed


@contextlib.contextmanager
def local_cluster(workers: int, threads: int | None = None, *, progress: TextIO | None = None) -> Iterator:
    """A Dask cluster of ``workers`` worker processes on this machine, listening on loopback only, and
    a client of it (closed on exit).

    Each worker runs one task at a time with ``threads`` render threads (numba's, ``NUMBA_NUM_THREADS``;
    default: the cores shared out between the workers). ``progress`` (default stderr) is told that
    the workers are starting.
    """
    distributed = import_distributed()
    import dask

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"--workers must be a whole number ≥ 1, got {workers!r}")
    if threads is None:
        threads = max(1, (os.cpu_count() or 1) // workers)
    elif isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise InputError(f"--threads-per-worker must be a whole number ≥ 1, got {threads!r}")
    stream = sys.stderr if progress is None else progress
    stream.write(
        f"farm: starting {workers} local Dask worker{'s' if workers != 1 else ''} "
        f"({threads} render thread{'s' if threads != 1 else ''} each) …\n"
    )
    stream.flush()
    with _quiet_dask(), dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
        cluster = distributed.LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.CRITICAL,
            env={"NUMBA_NUM_THREADS": str(threads)},
        )
        try:
            with distributed.Client(cluster) as client:
                yield client
        finally:
            cluster.close()


@contextlib.contextmanager
def connect(address: str, *, progress: TextIO | None = None) -> Iterator:
    """A client of the Dask scheduler at ``address`` (``tcp://host:port``, or a scheduler file's path),
    closed on exit."""
    distributed = import_distributed()
    stream = sys.stderr if progress is None else progress
    stream.write(f"farm: connecting to the Dask scheduler at {address} (up to {_CONNECT_TIMEOUT_S:g} s) …\n")
    stream.flush()
    with _quiet_dask():
        try:
            timeout = f"{_CONNECT_TIMEOUT_S}s"
            if os.path.isfile(address):
                client = distributed.Client(scheduler_file=address, timeout=timeout)
            else:
                client = distributed.Client(address, timeout=timeout)
        except (OSError, TimeoutError, ValueError) as error:
            raise FarmError(f"cannot reach the Dask scheduler at '{address}': {error}") from None
        with client:
            yield client


def render_frames(client, job: FilmJob, plans: list[FramePlan], todo: list[FramePlan], tracker) -> None:
    """Render the frames ``todo`` of a film on the cluster of ``client``, telling ``tracker`` (the
    film's state file and progress bar) of each frame written.

    Raises
    ------
    InputError
        The first input error a task met (the other tasks are cancelled).
    FarmError
        When the scheduler is lost, or a frame was on :data:`ALLOWED_FAILURES` workers that died.
    """
    distributed = import_distributed()
    if not todo:
        return
    stream = tracker.stream
    futures: list = []
    try:
        with _quiet_dask():
            _wait_for_workers(client, stream)
            stream.write(
                "farm: loading the source and compiling on every worker (up to a minute on a fresh install) …\n"
            )
            stream.flush()
            # A worker lost during its warm-up is no error (its tasks go elsewhere); an input error is.
            problems = client.run(_warm_up, job, todo[0], on_error="return")
            _raise_failure(next((p for p in problems.values() if isinstance(p, _Failure)), None))
            if job.scene.colour.exposure_ev == "auto":
                stream.write(f"farm: measuring the automatic exposure of {len(plans)} frames …\n")
                stream.flush()
            exposures = film_exposures(
                job.scene, plans, lambda runs: _measured_exposures(client, job, runs, distributed)
            )
            chunk = _chunk_size(job, len(todo), len(client.nthreads()))
            runs = [todo[k : k + chunk] for k in range(0, len(todo), chunk)]
            futures = [
                client.submit(
                    _render_chunk, job, run, [exposures[plan.index] for plan in run],
                    key=_task_key("frames", job, run), retries=FARM_RETRIES, pure=False,
                )
                for run in runs
            ]  # fmt: skip
            # The rate counts from the first frame handed out (warm-up and exposure are behind us).
            tracker.started = time.perf_counter()
            tracker.workers = len(client.nthreads())
            tracker.show()
            polled = time.monotonic()
            for future in distributed.as_completed(futures):
                result = _result(future, distributed)
                _raise_failure(result)
                for index, path, sha256 in result:
                    if time.monotonic() - polled > _WORKER_POLL_S:
                        tracker.workers, polled = len(client.nthreads()), time.monotonic()
                    tracker.finished(index, path, sha256)
    except BaseException:
        # Whatever stopped the film (an error, the user), the cluster stops working on it; the frames
        # written are kept (and recorded in the state file as they came).
        for future in futures:
            with contextlib.suppress(Exception):
                future.cancel()
        raise


# --- on the workers ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Failure:
    """A task's input error, returned rather than raised so that Dask does not retry it."""

    message: str


#: The sources of the film a worker is rendering (one film at a time), by FilmJob.key.
_SOURCES: dict[str, FilmSources] = {}
_SOURCES_LOCK = threading.Lock()


def _sources(job: FilmJob) -> FilmSources:
    """This worker's sources of the film, loaded on first use (the previous film's are closed)."""
    with _SOURCES_LOCK:
        sources = _SOURCES.get(job.key)
        if sources is None:
            for old in _SOURCES.values():
                old.close()
            _SOURCES.clear()
            sources = _SOURCES[job.key] = FilmSources(job.scene.source)
        return sources


def _warm_up(job: FilmJob, plan: FramePlan) -> _Failure | None:
    """Load the film's source on this worker and compile its loop on a tiny frame; the input error,
    if any."""
    try:
        sources = _sources(job)
        seen = sources.panorama(plan.source[0] if plan.source is not None else None)
        image = render_view(
            seen, frame_view(job.view, plan), size=_WARM_UP_SIZE, encoding="linear", sky=film_sky(job.scene.sky)
        )
        if job.encoding == "srgb":
            encode_srgb(image)  # the blend of recorded frames encodes separately
        return None
    except TerrellError as error:
        return _Failure(str(error))


def _render_chunk(job: FilmJob, plans: list[FramePlan], exposures: list[float]):
    """Render consecutive frames on this worker: [(index, path, sha256)], or the input error."""
    try:
        sources = _sources(job)
        return [render_frame(job, sources, plan, exposure) for plan, exposure in zip(plans, exposures, strict=True)]
    except TerrellError as error:
        return _Failure(str(error))


def _measure_chunk(job: FilmJob, plans: list[FramePlan]):
    """The measured (unsmoothed) automatic exposures of consecutive frames, or the input error."""
    try:
        sources = _sources(job)
        return [measure_exposure(job, sources, plan) for plan in plans]
    except TerrellError as error:
        return _Failure(str(error))


# --- on the client -----------------------------------------------------------------------------------


def _measured_exposures(client, job: FilmJob, plans: list[FramePlan], distributed) -> list[float]:
    """Every frame's measured (unsmoothed) EV, by the workers in runs of frames."""
    chunk = _chunk_size(job, len(plans), len(client.nthreads()))
    runs = [plans[k : k + chunk] for k in range(0, len(plans), chunk)]
    futures = [
        client.submit(_measure_chunk, job, run, key=_task_key("exposure", job, run), retries=FARM_RETRIES, pure=False)
        for run in runs
    ]
    measured: list[float] = []
    for future in futures:
        result = _result(future, distributed)
        _raise_failure(result)
        measured.extend(result)
    return measured


def _chunk_size(job: FilmJob, frames: int, workers: int) -> int:
    """Frames per task: one for a still panorama (the finest balance, the least lost with a worker);
    for a recording, runs of consecutive frames (about four tasks per worker, at most _MAX_CHUNK)."""
    if not job.scene.source.recorded:
        return 1
    return max(1, min(_MAX_CHUNK, math.ceil(frames / (4 * max(1, workers)))))


def _task_key(kind: str, job: FilmJob, run: list[FramePlan]) -> str:
    """The task's name: the film (scene hash and size) and its frames."""
    return f"terrell-{kind}-{job.key}-{run[0].index:06d}-{run[-1].index:06d}"


def _result(future, distributed):
    """A task's result, with a lost scheduler and a frame that kills workers turned into FarmErrors."""
    try:
        return future.result()
    except distributed.KilledWorker:
        raise FarmError(
            f"task {future.key} was on {ALLOWED_FAILURES} workers that died while running it (out of memory?); "
            "the frames written are kept, rerun to render the missing ones"
        ) from None
    except (distributed.comm.CommClosedError, distributed.client.FutureCancelledError) as error:
        # (A task's own OSError, a full disk writing a frame, comes through as itself: one line too.)
        raise FarmError(
            f"lost the connection to the Dask scheduler ({type(error).__name__}); the frames written are kept: "
            "rerun, on a farm or without one, to render the missing ones"
        ) from None


def _raise_failure(result) -> None:
    """Stop the film with a task's input error (once: the other tasks are cancelled by the caller)."""
    if isinstance(result, _Failure):
        raise InputError(result.message)


def _wait_for_workers(client, stream) -> None:
    """Wait (saying so) until the cluster has a worker."""
    if client.nthreads():
        return
    stream.write(f"farm: waiting up to {_WORKER_WAIT_S:.0f} s for a Dask worker to join …\n")
    stream.flush()
    try:
        client.wait_for_workers(1, timeout=_WORKER_WAIT_S)
    except TimeoutError:
        raise FarmError(f"no Dask worker joined the scheduler within {_WORKER_WAIT_S:.0f} s") from None


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own log lines (a worker lost, a connection retried) kept off the terminal while a farm
    runs: the progress line says what matters (the workers alive), and errors come as one line."""
    # Every logger of theirs: Dask sets levels on some children itself (distributed.client …), which a
    # parent's level would not reach.
    names = [
        name for name in logging.root.manager.loggerDict if name.split(".")[0] in ("distributed", "dask", "tornado")
    ]
    loggers = [logging.getLogger(name) for name in {"distributed", "dask", *names}]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)

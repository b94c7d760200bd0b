"""Films on a Dask cluster (terrell.film.farm, ``terrell movie --workers / --scheduler``).

References: the in-process render of the same scene, byte for byte (the farm must not change a
frame), and the state file's hashes against the files' own sha256. The clusters are real: a
``LocalCluster`` of worker processes, and a ``dask scheduler`` with two ``dask worker`` processes
started here on loopback.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import terrell
from terrell.cli.main import main
from terrell.film import farm
from terrell.film import movie as movie_module
from terrell.film.movie import render_movie

#: Seconds a test waits for a cluster to do something (start, restart a killed worker, finish).
CLUSTER_TIMEOUT_S = 120.0


def _scene(
    folder: Path, *, frames: int = 8, supersample: int = 1, source: str | None = None, exposure='"auto"'
) -> Path:
    """A film of ``frames`` frames at 64×32 (equirect, full colour, automatic exposure) into
    ``folder/frames``."""
    source = source or f'panorama = "{terrell.bundled_panorama_path()}"'
    text = f"""
[source]
{source}
[motion]
kind = "accelerate"
proper_acceleration_m_s2 = 3.0e8
[camera]
size = [64, 32]
projection = "equirect"
supersample = {supersample}
[colour]
effects = "full"
exposure_ev = {exposure}
[film]
duration_s = {frames / 4}
fps = 4
[output]
path = "{folder / "frames" / "f-%03d.png"}"
"""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "scene.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _frames(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((folder / "frames").glob("f-*.png"))}


def _state(folder: Path) -> dict:
    return json.loads((folder / "frames" / ".terrell-movie.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def client():
    """Two worker processes of one render thread each, on loopback."""
    with farm.local_cluster(2, 1, progress=io.StringIO()) as client:
        yield client


@pytest.fixture(scope="module")
def in_process(tmp_path_factory) -> tuple[Path, dict[str, bytes]]:
    """The reference film, rendered in this process."""
    folder = tmp_path_factory.mktemp("in-process")
    render_movie(_scene(folder), progress=io.StringIO())
    return folder, _frames(folder)


def test_farm_frames_are_the_in_process_frames_byte_for_byte(client, in_process, tmp_path):
    _, expected = in_process
    progress = io.StringIO()
    render_movie(_scene(tmp_path), progress=progress, client=client)
    assert _frames(tmp_path) == expected and len(expected) == 8
    # The state file records every frame with its file's hash, as the workers reported them.
    state = _state(tmp_path)
    assert state["done"] == list(range(8))
    for index, sha256 in state["sha256"].items():
        assert hashlib.sha256((tmp_path / "frames" / f"f-{int(index):03d}.png").read_bytes()).hexdigest() == sha256
    # The progress line counts the workers alive.
    assert "frame 8/8" in progress.getvalue() and "2 workers" in progress.getvalue()


def test_a_worker_killed_mid_film_loses_no_frame(client, tmp_path):
    reference = tmp_path / "reference"
    render_movie(_scene(reference, frames=16, supersample=16), progress=io.StringIO())
    folder = tmp_path / "farm"
    scene = _scene(folder, frames=16, supersample=16)
    outcome: dict = {}

    def run():
        try:
            render_movie(scene, progress=io.StringIO(), client=client)
        except BaseException as error:  # reported to the test below
            outcome["error"] = error

    thread = threading.Thread(target=run)
    thread.start()
    # Once the first frame is in, kill (SIGKILL) a worker that is rendering one.
    deadline = time.monotonic() + CLUSTER_TIMEOUT_S
    while (
        time.monotonic() < deadline
        and not (folder / "frames" / "f-000.png").exists()
        and not list((folder / "frames").glob("f-*.png"))
    ):
        time.sleep(0.01)
    busy = {address: keys for address, keys in client.processing().items() if keys}
    assert busy, "the film finished before a worker could be killed"
    victim = next(iter(busy))
    pid = client.run(os.getpid, workers=[victim])[victim]
    os.kill(pid, signal.SIGKILL)
    thread.join(CLUSTER_TIMEOUT_S)
    assert not thread.is_alive() and "error" not in outcome, outcome
    assert len(list((folder / "frames").glob("f-*.png"))) == 16
    assert _frames(folder) == _frames(reference)
    # The nanny restarted the worker: the cluster is whole again for the next test.
    client.wait_for_workers(2, timeout=CLUSTER_TIMEOUT_S)


def _interrupted_farm_run(client, scene: Path, frames: int, monkeypatch) -> set[int]:
    """Run the film on the farm and press Ctrl-C once the client has recorded ``frames`` frames;
    returns the frames the state file holds then."""
    real_finished = movie_module._Tracker.finished

    def interrupted(self, *args):
        real_finished(self, *args)
        if len(self.done) == frames:
            raise KeyboardInterrupt

    monkeypatch.setattr(movie_module._Tracker, "finished", interrupted)
    with pytest.raises(KeyboardInterrupt):
        render_movie(scene, progress=io.StringIO(), client=client)
    monkeypatch.setattr(movie_module._Tracker, "finished", real_finished)
    done = set(_state(scene.parent)["done"])
    assert len(done) == frames
    return done


def test_an_interrupted_farm_run_resumes_and_renders_only_the_missing_frames(client, in_process, tmp_path, monkeypatch):
    _, expected = in_process
    scene = _scene(tmp_path)
    done_before = _interrupted_farm_run(client, scene, 3, monkeypatch)
    kept = {k: (tmp_path / "frames" / f"f-{k:03d}.png").stat().st_mtime_ns for k in done_before}
    # The rerun, on the farm, hands out only the frames the state file does not hold.
    handed_out = []
    real_render_frames = farm.render_frames

    def counted(client, job, plans, todo, tracker):
        handed_out.extend(plan.index for plan in todo)
        return real_render_frames(client, job, plans, todo, tracker)

    monkeypatch.setattr(farm, "render_frames", counted)
    render_movie(scene, progress=io.StringIO(), client=client)
    assert sorted(handed_out) == sorted(set(range(8)) - done_before)
    assert {k: (tmp_path / "frames" / f"f-{k:03d}.png").stat().st_mtime_ns for k in done_before} == kept
    assert _frames(tmp_path) == expected


def test_an_interrupted_farm_run_resumes_in_process_too(client, in_process, tmp_path, monkeypatch):
    _, expected = in_process
    scene = _scene(tmp_path)
    done_before = _interrupted_farm_run(client, scene, 4, monkeypatch)
    rendered = []
    real_render_frame = movie_module.render_frame

    def counted(job, sources, plan, exposure):
        rendered.append(plan.index)
        return real_render_frame(job, sources, plan, exposure)

    monkeypatch.setattr(movie_module, "render_frame", counted)
    render_movie(scene, progress=io.StringIO())
    assert sorted(rendered) == sorted(set(range(8)) - done_before)
    assert _frames(tmp_path) == expected


def test_a_recorded_video_renders_on_the_farm_as_in_process(client, tmp_path):
    # A 360° video walked at 1 m/s, each film frame a blend of the two recorded frames around the
    # camera: the tasks are runs of consecutive frames, each worker decoding the video itself.
    from terrell.io.video import Mp4Writer

    rng = np.random.default_rng(3)
    with Mp4Writer(tmp_path / "walk.mp4", fps=10, size=(64, 32), spherical=True) as writer:
        for _ in range(12):
            writer.write(rng.integers(0, 256, (32, 64, 3), dtype=np.uint8))
    source = f'video = "{tmp_path / "walk.mp4"}"\nspeed_m_s = 1.0\nselect = "blend"'
    films = []
    for name, farm_client in (("in-process", None), ("farm", client)):
        text = _scene(tmp_path / name, frames=12, source=source).read_text(encoding="utf-8")
        text = text.replace(
            'kind = "accelerate"\nproper_acceleration_m_s2 = 3.0e8',
            'kind = "uniform"\nbeta = 0.5\nspeed_of_light_m_s = 2.0',
        )
        (tmp_path / name / "scene.toml").write_text(text, encoding="utf-8")
        render_movie(tmp_path / name / "scene.toml", progress=io.StringIO(), client=farm_client)
        films.append(_frames(tmp_path / name))
    assert len(films[0]) == 12 and films[1] == films[0]
    # The film does show the recording: frames differ as the camera walks on.
    assert len(set(films[0].values())) > 6


def test_an_input_error_stops_the_film_with_one_line(tmp_path, capfd):
    # A recorded image sequence whose fourth frame is cut short: the worker that meets it reports the
    # one line, the film stops, and nothing else reaches the terminal (no Dask log, no traceback).
    recording = tmp_path / "rec"
    recording.mkdir()
    for n in range(8):
        image = np.full((16, 32, 3), 40 + 25 * n, dtype=np.uint8)
        assert cv2.imwrite(str(recording / f"r-{n:02d}.png"), image)
    broken = recording / "r-03.png"
    broken.write_bytes(broken.read_bytes()[:40])
    source = f'frames = "{recording / "r-%02d.png"}"\nrecorded_fps = 4\nspeed_m_s = 1.0'
    scene = _scene(tmp_path / "film", source=source, exposure="0.0").read_text(encoding="utf-8")
    scene = scene.replace(
        'kind = "accelerate"\nproper_acceleration_m_s2 = 3.0e8',
        'kind = "uniform"\nbeta = 0.5\nspeed_of_light_m_s = 2.0',
    )
    (tmp_path / "film" / "scene.toml").write_text(scene, encoding="utf-8")
    capfd.readouterr()
    status = main(["movie", str(tmp_path / "film" / "scene.toml"), "--workers", "2", "--threads-per-worker", "1"])
    out, err = capfd.readouterr()
    assert status == 2
    errors = [line for line in err.replace("\r", "\n").splitlines() if line.startswith("terrell:")]
    assert len(errors) == 1 and "r-03.png" in errors[0], err
    assert "Traceback" not in err and "distributed" not in err.lower(), err


def test_without_distributed_the_farm_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed now fails
    status = main(["movie", str(_scene(tmp_path)), "--workers", "2"])
    err = capsys.readouterr().err
    assert status == 2 and "pip install 'terrell[farm]'" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "frames" / "f-000.png").exists()


@contextlib.contextmanager
def _dask_processes(folder: Path, workers: int = 2):
    """`dask scheduler` and ``workers`` `dask worker` processes on loopback, as a studio would start
    them; yields the scheduler's address and process. All are stopped on exit."""
    dask = str(Path(sys.executable).with_name("dask"))
    address_file = folder / "scheduler.json"
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ, NUMBA_NUM_THREADS="1"))
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(address_file)], **quiet)  # fmt: skip
    processes = [scheduler]
    try:
        deadline = time.monotonic() + CLUSTER_TIMEOUT_S
        while not address_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for _ in range(workers):
            processes.append(subprocess.Popen([dask, "worker", "--scheduler-file", str(address_file), "--nthreads", "1",
                                               "--host", "127.0.0.1", "--no-dashboard"], **quiet))  # fmt: skip
        address = json.loads(address_file.read_text(encoding="utf-8"))["address"]
        assert address.startswith("tcp://127.0.0.1:")
        yield address, scheduler
    finally:
        for process in processes[::-1]:
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=CLUSTER_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                process.kill()


def test_scheduler_flag_renders_on_an_existing_cluster(in_process, tmp_path):
    _, expected = in_process
    with _dask_processes(tmp_path) as (address, _):
        assert main(["movie", str(_scene(tmp_path / "film")), "--scheduler", address]) == 0
    assert _frames(tmp_path / "film") == expected


def test_losing_the_scheduler_is_one_line_and_a_rerun_finishes_the_film(tmp_path, capfd):
    reference = tmp_path / "reference"
    render_movie(_scene(reference, frames=16, supersample=16), progress=io.StringIO())
    scene = _scene(tmp_path / "film", frames=16, supersample=16)
    frames = tmp_path / "film" / "frames"
    with _dask_processes(tmp_path, workers=1) as (address, scheduler):

        def kill_the_scheduler():
            deadline = time.monotonic() + CLUSTER_TIMEOUT_S
            # Once the client has recorded a frame in the state file.
            while not (frames / ".terrell-movie.json").exists() and time.monotonic() < deadline:
                time.sleep(0.01)
            scheduler.kill()

        killer = threading.Thread(target=kill_the_scheduler)
        killer.start()
        capfd.readouterr()
        status = main(["movie", str(scene), "--scheduler", address])
        killer.join()
        err = capfd.readouterr().err
    errors = [line for line in err.replace("\r", "\n").splitlines() if line.startswith("terrell:")]
    assert status == 1 and len(errors) == 1 and "lost the connection to the Dask scheduler" in errors[0], err
    assert "Traceback" not in err, err
    kept = len(_state(tmp_path / "film")["done"])
    assert 1 <= kept < 16
    # The rerun, in this process, renders the rest into the same film.
    render_movie(scene, progress=io.StringIO())
    assert _frames(tmp_path / "film") == _frames(reference)


def test_an_unreachable_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(farm, "_CONNECT_TIMEOUT_S", 1.0)  # nothing listens on the discard port
    status = main(["movie", str(_scene(tmp_path)), "--scheduler", "tcp://127.0.0.1:9"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert status == 1 and lines[0].startswith("farm: connecting") and len(lines) == 2
    assert lines[1].startswith("terrell: error: cannot reach the Dask scheduler")


def test_threads_per_worker_needs_workers(tmp_path, capsys):
    assert main(["movie", str(_scene(tmp_path)), "--threads-per-worker", "2"]) == 2
    assert "--threads-per-worker goes with --workers" in capsys.readouterr().err


def test_a_tiled_source_too_large_to_hold_films_paged_on_the_farm(in_process, tmp_path, monkeypatch):
    """The bundled photo as a pyramidal tiled TIFF, under a texture budget it does not fit: in this
    process and on each worker (a cluster started under that budget, each worker with pages of its own)
    the film is paged, and its frames are the in-memory film's byte for byte."""
    from terrell.io.tiled import array_source, write_pyramid_tiff
    from terrell.sources import BoxFilter, panorama_from_file

    image = np.ascontiguousarray(panorama_from_file(terrell.bundled_panorama_path()).pyramid.level(0))
    tiled = tmp_path / "summit.tif"
    write_pyramid_tiff(tiled, array_source(tiled, image, "srgb"), BoxFilter(np.uint8, image.shape[0]), tile=256)
    monkeypatch.setenv("TERRELL_TEXTURE_BUDGET", "1M")
    assert terrell.load_panorama(str(tiled)).paged
    _, expected = in_process
    source = f'panorama = "{tiled}"'
    render_movie(_scene(tmp_path / "here", source=source), progress=io.StringIO())
    assert _frames(tmp_path / "here") == expected
    with farm.local_cluster(2, 1, progress=io.StringIO()) as client:
        render_movie(_scene(tmp_path / "farm", source=source), progress=io.StringIO(), client=client)
    assert _frames(tmp_path / "farm") == expected

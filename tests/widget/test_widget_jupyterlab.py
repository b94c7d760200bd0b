"""The notebook widget in a real JupyterLab, in the test Chromium (WebGL2 in software, as the viewer's
browser tests): a notebook's cell shows a widget, Python sets β, and the frame the widget draws — read
back through ``Viewer.screenshot`` — is terrell.render's of the same view within the viewer's
tolerances (tests/viewer_states.py); a drag in the view reaches Python's ``look_deg``.

JupyterLab runs on loopback in a temporary folder with its own settings (a known token, no browser of
its own, nothing from the internet); the widget's files come from the kernel over its comm.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from viewer.conftest import PANORAMA_SIZE
from viewer_states import FULL_MAE_BOUND, SIZE, mae

import terrell
from terrell.colour.transfer import srgb_decode

#: The server's token (it listens on loopback only).
TOKEN = "terrell-widget-test"
#: Seconds JupyterLab, the kernel and the widget each get.
START_S = 60

#: The notebook's one cell: the widget, shown (its last line).
CELL = """\
import numpy as np
import terrell
from terrell.widget import Viewer

viewer = Viewer(terrell.Panorama(np.load("panorama.npy")), effects="full", exposure_ev=-6, size={size})
viewer
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _notebook(cell: str) -> dict:
    return {
        "cells": [
            {
                "cell_type": "code",
                "execution_count": None,
                "id": "widget",
                "metadata": {},
                "outputs": [],
                "source": cell,
            }
        ],
        "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
        "nbformat": 4,
        "nbformat_minor": 5,
    }


@pytest.fixture(scope="module")
def panorama() -> terrell.Panorama:
    """The viewer tests' small summit (512×256, linear float32)."""
    import cv2

    bgr = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)
    linear = srgb_decode(bgr[:, :, ::-1] / 255.0).astype(np.float32)
    return terrell.Panorama(
        np.ascontiguousarray(cv2.resize(linear, PANORAMA_SIZE, interpolation=cv2.INTER_AREA), dtype=np.float32)
    )


@pytest.fixture(scope="module")
def lab(tmp_path_factory, panorama):
    """A JupyterLab server on loopback in a temporary folder holding the notebook; yields (url, folder)."""
    root = tmp_path_factory.mktemp("lab")
    np.save(root / "panorama.npy", panorama.pyramid.level(0))
    (root / "widget.ipynb").write_text(json.dumps(_notebook(CELL.format(size=tuple(SIZE)))), encoding="utf-8")
    home = root / ".home"
    env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(home / "config"),
        "JUPYTER_RUNTIME_DIR": str(home / "runtime"),
        "IPYTHONDIR": str(home / "ipython"),
        "JUPYTER_PLATFORM_DIRS": "1",
        # The kernel imports terrell as this test process does (a snapshot's src first).
        "PYTHONPATH": os.pathsep.join(
            p for p in [str(Path(terrell.__file__).parents[1]), os.environ.get("PYTHONPATH", "")] if p
        ),
    }
    port = _free_port()
    command = [
        sys.executable, "-m", "jupyterlab", "--no-browser", "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0", f"--IdentityProvider.token={TOKEN}", f"--ServerApp.root_dir={root}",
        "--LabApp.expose_app_in_browser=True", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
        "--LabApp.extension_manager=readonly", "--ServerApp.allow_root=True",
    ]  # fmt: skip
    log = open(home.parent / "jupyterlab.log", "wb")  # noqa: SIM115 - closed below
    home.mkdir()
    server = subprocess.Popen(command, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + START_S
        while True:
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={TOKEN}", timeout=2) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if server.poll() is not None or time.monotonic() > deadline:
                pytest.fail(
                    f"JupyterLab did not start:\n{(home.parent / 'jupyterlab.log').read_text(errors='replace')[-3000:]}"
                )
            time.sleep(0.2)
        yield url, root
    finally:
        server.terminate()
        try:
            server.wait(10)
        except subprocess.TimeoutExpired:
            server.kill()
        log.close()


#: Runs Python in the notebook's kernel (as a cell would) and resolves to the reply's status.
RUN_PYTHON = """async (code) => {
  const kernel = window.jupyterapp.shell.currentWidget.sessionContext.session.kernel;
  const reply = await kernel.requestExecute({ code, store_history: false }).done;
  return reply.content.status === "ok" ? "ok" : `${reply.content.ename}: ${reply.content.evalue}`;
}"""


def _until(check, what: str, timeout: float = START_S):
    """``check()`` once it is not None, trying again for ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while True:
        value = check()
        if value is not None:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.2)


def test_widget_in_jupyterlab_matches_cpu_render(lab, browser, panorama):
    url, root = lab
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(f"{url}/lab/tree/widget.ipynb?token={TOKEN}", timeout=START_S * 1000)
        # The notebook open, its kernel ready: run its cell as the user would.
        page.wait_for_function(
            "() => window.jupyterapp && window.jupyterapp.shell.currentWidget"
            " && window.jupyterapp.shell.currentWidget.sessionContext"
            " && window.jupyterapp.shell.currentWidget.sessionContext.session"
            " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel"
            " && window.jupyterapp.shell.currentWidget.sessionContext.session.kernel.connectionStatus === 'connected'",
            timeout=START_S * 1000,
        )
        page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
        canvas = page.wait_for_selector(".terrell-widget canvas", timeout=START_S * 1000)
        assert canvas.evaluate("c => [c.width, c.height]") == list(SIZE)

        def python(code: str) -> None:
            status = page.evaluate(RUN_PYTHON, code)
            assert status == "ok", status

        def shot(name: str) -> np.ndarray | None:
            # The frame comes back once the kernel is free: try again until it has.
            python(f"try:\n    np.save({name!r}, viewer.screenshot())\nexcept RuntimeError:\n    pass")
            return np.load(root / name) if (root / name).exists() else None

        _until(lambda: shot("rest.npy"), "the widget's first frame")
        python("assert viewer.error == '', viewer.error")

        # β from Python; the page draws it with the colour tables it fetches from the kernel.
        python("viewer.beta = 0.9")
        gpu = _until(lambda: shot("moving.npy"), "the frame at beta 0.9")
        cpu = terrell.render(panorama, size=SIZE, beta=0.9, effects="full", exposure_ev=-6)
        assert gpu.shape == cpu.shape == (SIZE[1], SIZE[0], 3)
        assert mae(gpu, cpu) <= FULL_MAE_BOUND, mae(gpu, cpu)
        assert np.percentile(np.abs(gpu.astype(int) - cpu.astype(int)), 99) <= 1
        assert mae(gpu, np.load(root / "rest.npy")) > 5  # it moved

        # The other way: a drag in the view turns Python's look.
        box = canvas.bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x - 60, y, steps=4)
        page.mouse.up()

        def look() -> list | None:
            python("import json\nopen('look.json', 'w').write(json.dumps(viewer.look_deg))")
            value = json.loads((root / "look.json").read_text())
            return value if value[0] > 1 else None

        yaw, pitch, roll = _until(look, "the drag's look in Python", timeout=20)
        assert pitch == 0 and roll == 0
        assert errors == []
    finally:
        page.close()

"""The notebook widget in a real browser: JupyterLab, headless on loopback, driven by Chromium.

A notebook that runs a small V formation and shows ``result.show()`` is opened in JupyterLab
(a token, a random free port, no browser of its own, a temporary root folder and Jupyter
folders), run with *Run All Cells*, and the widget's page is checked: it draws every device
(a non-background pixel under each device's position) and pressing *play* moves the frame.
Skipped, saying why, without Chromium (``tests/viz/conftest.py``) or JupyterLab.
"""

from __future__ import annotations

import json
import os
import secrets
import socket
import subprocess
import sys
import time
import urllib.request

import pytest

from macroswarm.viz.viewer.bundle import colormaps

ID_COLOURS = colormaps()["ids"]
nbformat = pytest.importorskip("nbformat")
pytest.importorskip("jupyterlab", reason="the notebook browser test needs jupyterlab")
pytest.importorskip("anywidget", reason="the notebook widget needs anywidget")

DEVICES = 9
LATTICE = [(x, y) for y in (0.0, 150.0, 300.0) for x in (0.0, 150.0, 300.0)]
"""The devices' initial positions, m, in id order (``deployments.grid``, no jitter)."""
CELLS = [
    "import numpy as np\n"
    "import macroswarm.viz.notebook  # plugs result._repr_html_ and result.show() in\n"
    "from macroswarm.core import mid\n"
    "from macroswarm.sim import Simulation, deployments\n"
    "from macroswarm.swarm import v_shape",
    "sim = Simulation(\n"
    "    lambda: v_shape(mid() == 4, distance=30.0, opening=np.pi / 2, confidence=1.0),\n"
    "    deployments.grid((0, 0), (300, 300), step=150), radius=200.0, max_speed=5.5, seed=1)\n"
    "result = sim.run(duration=60.0, record_every=2.0)",
    "result.show()",
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory):
    """A JupyterLab server on 127.0.0.1 whose root holds ``widget.ipynb``: ``(url, token)``."""
    root = tmp_path_factory.mktemp("lab")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(c) for c in CELLS]
    nb.metadata["kernelspec"] = {
        "name": "python3",
        "display_name": "Python 3",
        "language": "python",
    }
    nbformat.write(nb, root / "widget.ipynb")
    home = tmp_path_factory.mktemp("jupyter")
    env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(home / "config"),
        "JUPYTER_RUNTIME_DIR": str(home / "runtime"),
        "JUPYTERLAB_SETTINGS_DIR": str(home / "settings"),
        "JUPYTERLAB_WORKSPACES_DIR": str(home / "workspaces"),
        "IPYTHONDIR": str(home / "ipython"),
    }
    # only what the test needs: no language server, terminals, jupytext or debugger
    (home / "config" / "labconfig").mkdir(parents=True)
    (home / "config" / "jupyter_server_config.json").write_text(json.dumps({"ServerApp": {
        "jpserver_extensions": {"jupyter_lsp": False, "jupyterlab_jupytext": False,
                                "jupyter_server_terminals": False}}}))  # fmt: skip
    (home / "config" / "labconfig" / "page_config.json").write_text(json.dumps({
        "disabledExtensions": {"@jupyterlab/debugger-extension": True,
                               "jupyterlab-jupytext": True, "@jupyterlab/terminal-extension": True,
                               "@jupyterlab/extensionmanager-extension": True}}))  # fmt: skip
    port, token = _free_port(), secrets.token_hex(16)
    cmd = [
        sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
        "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={root}", "--LabApp.news_url=", "--ServerApp.open_browser=False",
    ]  # fmt: skip
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # CI containers run as root
        cmd.append("--allow-root")
    log = (home / "lab.log").open("w")
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        end = time.monotonic() + 60
        while True:
            try:
                with urllib.request.urlopen(f"{url}/api/status?token={token}", timeout=2):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > end:
                    pytest.fail("JupyterLab did not start:\n" + (home / "lab.log").read_text())
                time.sleep(0.3)
        yield url, token
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
        log.close()


def _viewer_frame(page, timeout: float = 240.0):
    """The widget's iframe once its viewer is ready (generous: the kernel starts and imports
    JAX and the package; on a loaded 2-core machine at the end of the suite that took over
    90 s once)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        for fr in page.frames:
            if fr.url == "about:srcdoc":
                try:
                    if fr.evaluate("!!(window.msv && window.msv.ready)"):
                        return fr
                except Exception:  # the frame is still loading
                    pass
        page.wait_for_timeout(250)  # (lets Playwright take in the new frames)
    pytest.fail("the widget's viewer did not become ready")


# Not reliable yet, so not part of the suite: on fresh clones the widget's viewer did not
# become ready within 4 minutes in 3 of 4 runs (twice at the end of the whole suite, once
# alone); it passed alone in about 40 s the other time and in the session that wrote it.
# Run it by hand while its cause is found: MACROSWARM_NOTEBOOK_BROWSER=1 python -m pytest
# tests/viz/test_notebook_browser.py
ISOLATED = os.environ.get("MACROSWARM_NOTEBOOK_BROWSER") == "1"


@pytest.mark.skipif(
    not ISOLATED,
    reason="not reliable yet (the widget's viewer did not become ready in 3 of 4 fresh-clone "
    "runs): MACROSWARM_NOTEBOOK_BROWSER=1 python -m pytest tests/viz/test_notebook_browser.py",
)
def test_widget_draws_every_device_and_plays(browser, lab):
    url, token = lab
    page = browser.new_page()
    try:
        page.goto(f"{url}/lab/tree/widget.ipynb?token={token}", timeout=180_000)
        page.locator(".jp-Notebook").first.wait_for(timeout=180_000)
        page.locator(".jp-Notebook-ExecutionIndicator[data-status='idle']").wait_for(
            timeout=180_000
        )
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.get_by_text("Run All Cells", exact=True).click()
        fr = _viewer_frame(page)
        assert fr.evaluate("msv.devices()") == DEVICES
        frames = fr.evaluate("msv.frames()")
        assert frames == 31  # t = 0 and 30 samples
        # every device is drawn: at frame 0 (the 3 x 3 lattice, 150 m apart) the pixel under
        # each device's position has the device's id colour
        fr.evaluate("msv.setFrame(0)")
        v = fr.evaluate("msv.view()")
        for i, (x, y) in enumerate(LATTICE):
            sx, sy = v["cx"] + (x - v["mx"]) * v["s"], v["cy"] - (y - v["my"]) * v["s"]
            rgb = fr.evaluate(f"msv.pixel({sx}, {sy})")[:3]
            want = ID_COLOURS[round(i * 255 / (DEVICES - 1))]
            assert max(abs(a - b) for a, b in zip(rgb, want, strict=True)) <= 3, (i, rgb, want)
        # the widget mirrors the page's state into its element (and model)
        host = page.locator(".jp-OutputArea-output [data-devices]").first
        host.wait_for(timeout=60_000)
        assert host.get_attribute("data-devices") == str(DEVICES)
        # play changes the frame
        before = fr.evaluate("msv.frame()")
        fr.locator("#play").click()
        end = time.monotonic() + 10
        while fr.evaluate("msv.frame()") == before and time.monotonic() < end:
            page.wait_for_timeout(100)
        assert fr.evaluate("msv.frame()") != before
        end = time.monotonic() + 5
        while host.get_attribute("data-frame") == str(before) and time.monotonic() < end:
            page.wait_for_timeout(100)
        assert host.get_attribute("data-frame") != str(before)
    finally:
        page.close()

"""The notebook widget in a real browser: JupyterLab, headless on loopback, driven by Chromium.

A notebook that runs a small V formation and shows ``result.show()`` is opened in JupyterLab
(a token, a random free port, no browser of its own, a temporary root folder and Jupyter
folders, and its own kernel running this Python), run with *Run All Cells* once the session's
kernel is idle and connected, and the widget's page is checked: it draws every device (the
device's id colour under each device's position) and pressing *play* moves the frame. A failure
says what the page saw: the browser's console, the cells' state and outputs, a screenshot and
the end of JupyterLab's log. Skipped, saying why, without Chromium or Playwright
(``tests/viz/conftest.py``), JupyterLab, ipykernel or anywidget.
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
from pathlib import Path

import pytest

import macroswarm
from macroswarm.viz.viewer.bundle import colormaps

ID_COLOURS = colormaps()["ids"]
nbformat = pytest.importorskip("nbformat")
pytest.importorskip("jupyterlab", reason="the notebook browser test needs jupyterlab")
pytest.importorskip("anywidget", reason="the notebook widget needs anywidget")
pytest.importorskip("ipykernel", reason="the notebook browser test needs ipykernel")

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
    "    deployments.grid((0, 0), (300, 300), step=150), radius=200.0, max_speed=5.5, seed=1,\n"
    "    backend='numpy')\n"
    "result = sim.run(duration=60.0, record_every=2.0)",
    "result.show()",
]


KERNEL = "macroswarm-test"
"""The kernel the notebook names: written into the test's own Jupyter data folder, it runs this
interpreter (``sys.executable``), so no kernelspec of the machine (``~/.local/share/jupyter``,
``/usr/local/share/jupyter``) can put another Python under the notebook."""
SRC = Path(macroswarm.__file__).resolve().parents[1]
"""The checkout under test: first on the kernel's ``PYTHONPATH``, so the notebook imports the
same ``macroswarm`` as this test (a fresh clone, not another installed copy)."""
KERNEL_WAIT_S = 180.0
"""Seconds for the kernel to start and connect (a loaded 2-core machine at the end of the
suite: tens of seconds)."""
VIEWER_WAIT_S = 180.0
"""Seconds from *Run All Cells* to the widget's viewer being ready (the cells take a few
seconds alone)."""

STATE_JS = """() => {
  const app = window.jupyterapp;
  if (!app) return { app: false };
  const w = app.shell.currentWidget;
  const sc = w && w.sessionContext;
  const k = sc && sc.session ? sc.session.kernel : null;
  const cells = w && w.content && w.content.widgets ? w.content.widgets : [];
  return {
    app: true,
    path: w && w.context ? w.context.path : null,
    ready: !!(sc && sc.isReady),
    kernel: k ? k.name : null,
    status: k ? k.status : null,
    connection: k ? k.connectionStatus : null,
    cells: cells.map((c) => ({
      count: c.model.executionCount === undefined ? null : c.model.executionCount,
      state: c.model.executionState || null,
      outputs: c.model.outputs ? c.model.outputs.toJSON() : [],
    })),
  };
}"""
"""The notebook as JupyterLab's own objects see it (``exposeAppInBrowser``): the session's
kernel and each cell's execution count, state and outputs."""

KERNEL_READY_JS = f"""() => {{
  const s = ({STATE_JS})();
  return s.app && s.path === 'widget.ipynb' && s.ready && s.kernel === '{KERNEL}'
    && s.status === 'idle' && s.connection === 'connected';
}}"""
"""The notebook's session has its kernel, idle and connected. (Not the toolbar's execution
indicator: JupyterLab 4 shows it as ``data-status="idle"`` from the moment the notebook is
attached, before a kernel exists; and a cell run while the session has no kernel yet is
silently not run — ``CodeCell.execute`` clears it and returns — which is what made this test
fail on loaded machines: *Run All Cells* was clicked before the kernel's session existed.)"""


DRAWN_JS = """(points) => {
  const canvas = document.getElementById('view');
  const dpr = window.devicePixelRatio || 1;
  const size = [canvas.width, canvas.height];
  if (size[0] !== Math.round(canvas.clientWidth * dpr)
      || size[1] !== Math.round(canvas.clientHeight * dpr)) {
    window.dispatchEvent(new Event('resize'));  // resized, its event not handled yet
  }
  msv.setFrame(0);
  const v = msv.view();
  const rgb = points.map(([x, y]) =>
    msv.pixel(v.cx + (x - v.mx) * v.s, v.cy - (y - v.my) * v.s).slice(0, 3));
  return { view: v, rgb, window: [innerWidth, innerHeight], canvas: size };
}"""
"""Frame 0 drawn, and the pixel under each of ``points`` (m), in one turn of the page (the
canvas first brought to its element's size, should a resize of the iframe be pending)."""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _write_json(path: Path, value: object) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(value, indent=1))


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory):
    """A JupyterLab server on 127.0.0.1 whose root holds ``widget.ipynb``: ``(url, token, log)``.

    Every Jupyter folder (config, data, runtime, settings, workspaces, IPython) is a fresh
    temporary one, so nothing of the machine's own Jupyter set-up leaks in."""
    root = tmp_path_factory.mktemp("lab")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(c) for c in CELLS]
    nb.metadata["kernelspec"] = {"name": KERNEL, "display_name": KERNEL, "language": "python"}
    nbformat.write(nb, root / "widget.ipynb")
    home = tmp_path_factory.mktemp("jupyter")
    path = os.environ.get("PYTHONPATH")
    env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(home / "config"),
        "JUPYTER_DATA_DIR": str(home / "data"),
        "JUPYTER_RUNTIME_DIR": str(home / "runtime"),
        "JUPYTERLAB_SETTINGS_DIR": str(home / "settings"),
        "JUPYTERLAB_WORKSPACES_DIR": str(home / "workspaces"),
        "IPYTHONDIR": str(home / "ipython"),
        "PYTHONPATH": os.pathsep.join([str(SRC), *([path] if path else [])]),
        "JAX_PLATFORMS": "cpu",
    }
    _write_json(home / "data" / "kernels" / KERNEL / "kernel.json", {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": KERNEL, "language": "python"})  # fmt: skip
    # only what the test needs: no language server, terminals, jupytext or debugger
    _write_json(home / "config" / "jupyter_server_config.json", {"ServerApp": {
        "jpserver_extensions": {"jupyter_lsp": False, "jupyterlab_jupytext": False,
                                "jupyter_server_terminals": False}}})  # fmt: skip
    # the app on window.jupyterapp (the test reads the session's kernel from it)
    _write_json(home / "config" / "labconfig" / "page_config.json", {
        "exposeAppInBrowser": True,
        "disabledExtensions": {"@jupyterlab/debugger-extension": True,
                               "jupyterlab-jupytext": True, "@jupyterlab/terminal-extension": True,
                               "@jupyterlab/extensionmanager-extension": True}})  # fmt: skip
    # no news or update toasts; every cell in the DOM (no windowing of off-screen cells)
    settings = home / "settings" / "@jupyterlab"
    quiet = {"fetchNews": "false", "checkForUpdates": False, "doNotDisturbMode": True}
    _write_json(settings / "apputils-extension" / "notification.jupyterlab-settings", quiet)
    _write_json(settings / "notebook-extension" / "tracker.jupyterlab-settings",
                {"windowingMode": "none"})  # fmt: skip
    port, token = _free_port(), secrets.token_hex(16)
    cmd = [
        sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
        "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
        f"--ServerApp.root_dir={root}", "--LabApp.news_url=", "--ServerApp.open_browser=False",
    ]  # fmt: skip
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # CI containers run as root
        cmd.append("--allow-root")
    log_path = home / "lab.log"
    log = log_path.open("w")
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
                    pytest.fail("JupyterLab did not start:\n" + log_path.read_text())
                time.sleep(0.3)
        yield url, token, log_path
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        log.close()


class _Watch:
    """What the page said (console, page errors, frames), for the message of a failure."""

    def __init__(self, page, lab_log: Path, shots: Path) -> None:
        self.page, self.lab_log, self.shots = page, lab_log, shots
        self.t0 = time.monotonic()
        self.lines: list[str] = []
        page.on("console", lambda m: self.note(f"console.{m.type}: {m.text}"))
        page.on("pageerror", lambda e: self.note(f"page error: {e}"))
        page.on("crash", lambda _p: self.note("the page crashed"))
        page.on("frameattached", lambda f: self.note(f"frame attached: {f.url or '(no url)'}"))
        page.on("requestfailed", lambda r: self.note(f"request failed: {r.url} {r.failure}"))

    def note(self, text: str) -> None:
        self.lines.append(f"{time.monotonic() - self.t0:7.1f} s  {text[:2000]}")

    def state(self) -> dict:
        try:
            return self.page.evaluate(STATE_JS)
        except Exception as e:  # the page is gone or still loading
            return {"error": repr(e)}

    def fail(self, why: str) -> None:
        parts = [f"{why} ({time.monotonic() - self.t0:.1f} s after opening the notebook)"]
        parts.append("notebook: " + json.dumps(self.state(), default=str)[:6000])
        for fr in self.page.frames:
            try:
                hook = fr.evaluate(
                    "JSON.stringify({msv: !!window.msv, ready: !!(window.msv && window.msv.ready),"
                    " body: document.body ? {...document.body.dataset} : null,"
                    " timings: window.msv && window.msv.timings ? window.msv.timings() : null})"
                )
            except Exception as e:
                hook = repr(e)
            parts.append(f"frame {fr.url[:80]}: {hook}")
        try:
            shot = self.shots / "notebook-browser-failure.png"
            self.page.screenshot(path=str(shot), full_page=True)
            parts.append(f"screenshot: {shot}")
        except Exception as e:
            parts.append(f"no screenshot: {e!r}")
        parts.append("browser log:\n" + "\n".join(self.lines[-300:]))
        try:
            lab_log = self.lab_log.read_text(errors="replace").splitlines()[-120:]
            parts.append("JupyterLab log (end):\n" + "\n".join(lab_log))
        except OSError as e:
            parts.append(f"no JupyterLab log: {e!r}")
        pytest.fail("\n\n".join(parts), pytrace=False)


def _errors(state: dict) -> list[str]:
    """The error outputs of the notebook's cells, as text."""
    out = []
    for i, cell in enumerate(state.get("cells") or []):
        for o in cell.get("outputs") or []:
            if o.get("output_type") == "error":
                tb = "\n".join(o.get("traceback") or [])
                out.append(f"cell {i + 1}: {o.get('ename')}: {o.get('evalue')}\n{tb}")
    return out


def _run_all(page, watch: _Watch) -> None:
    """*Run All Cells* from the Run menu, once the session's kernel is idle and connected, and
    check that the run began (a cell running or counted); clicked again once if it did not."""
    try:
        page.wait_for_function(KERNEL_READY_JS, timeout=KERNEL_WAIT_S * 1000, polling=250)
    except Exception:
        watch.fail(f"the notebook's kernel was not idle and connected within {KERNEL_WAIT_S:g} s")
    watch.note("kernel idle and connected")
    for attempt in (1, 2):
        page.get_by_role("menuitem", name="Run", exact=True).click()
        page.get_by_text("Run All Cells", exact=True).click()
        watch.note(f"Run All Cells clicked (attempt {attempt})")
        end = time.monotonic() + 15
        while time.monotonic() < end:
            cells = watch.state().get("cells") or []
            if any(c["count"] is not None or c["state"] == "running" for c in cells):
                return
            page.wait_for_timeout(200)
        watch.note("no cell began to run")
    watch.fail("Run All Cells did not run the notebook's cells")


def _viewer_frame(page, watch: _Watch):
    """The widget's iframe once its viewer is ready; a cell's error fails at once."""
    end = time.monotonic() + VIEWER_WAIT_S
    checked = 0.0
    while time.monotonic() < end:
        for fr in page.frames:
            if fr.url == "about:srcdoc":
                try:
                    if fr.evaluate("!!(window.msv && window.msv.ready)"):
                        watch.note("viewer ready")
                        return fr
                except Exception:  # the frame is still loading
                    pass
        if time.monotonic() - checked > 1:
            checked = time.monotonic()
            errors = _errors(watch.state())
            if errors:
                watch.fail("a cell failed:\n" + "\n".join(errors))
        page.wait_for_timeout(250)  # (lets Playwright take in the new frames)
    watch.fail(f"the widget's viewer did not become ready within {VIEWER_WAIT_S:g} s")


def test_widget_draws_every_device_and_plays(browser, lab, tmp_path):
    url, token, lab_log = lab
    page = browser.new_page()
    watch = _Watch(page, lab_log, tmp_path)
    try:
        page.goto(f"{url}/lab/tree/widget.ipynb?token={token}", timeout=180_000)
        page.locator(".jp-Notebook").first.wait_for(timeout=180_000)
        _run_all(page, watch)
        fr = _viewer_frame(page, watch)
        assert fr.evaluate("msv.devices()") == DEVICES
        frames = fr.evaluate("msv.frames()")
        assert frames == 31  # t = 0 and 30 samples
        # every device is drawn: at frame 0 (the 3 x 3 lattice, 150 m apart) the pixel under
        # each device's position has the device's id colour. Drawn and read in one script: the
        # iframe may still be resized while JupyterLab lays the output out, and a resize
        # clears the canvas until the viewer's next animation frame redraws it
        drawn = fr.evaluate(DRAWN_JS, LATTICE)
        want = [ID_COLOURS[round(i * 255 / (DEVICES - 1))] for i in range(DEVICES)]
        wrong = [
            (i, rgb, w)
            for i, (rgb, w) in enumerate(zip(drawn["rgb"], want, strict=True))
            if max(abs(a - b) for a, b in zip(rgb, w, strict=True)) > 3
        ]
        if wrong:
            watch.fail(f"devices not in their id colour (id, drawn, wanted): {wrong}; {drawn}")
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
        if fr.evaluate("msv.frame()") == before:
            watch.fail("pressing play did not change the viewer's frame")
        end = time.monotonic() + 5
        while host.get_attribute("data-frame") == str(before) and time.monotonic() < end:
            page.wait_for_timeout(100)
        if host.get_attribute("data-frame") == str(before):
            watch.fail("the widget's element did not mirror the new frame")
    finally:
        page.close()

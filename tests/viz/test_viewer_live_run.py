"""``macroswarm run SCENARIO --live`` in a real browser (headless Chromium): the page gets the
frames while the simulation runs, its pause button holds the simulation and resume lets it go
on, and the run folder is written as usual."""

from __future__ import annotations

import threading
import time

import pytest

pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("aiohttp", reason="--live needs aiohttp")

from macroswarm import cli  # noqa: E402
from macroswarm.experiments.runs.live import LiveRun  # noqa: E402


def _wait(page, expr: str, timeout: float = 15.0) -> None:
    """Poll ``expr`` in the page until it is true (the page's CSP forbids string eval)."""
    end = time.monotonic() + timeout
    while not page.evaluate(expr):
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {expr}")
        time.sleep(0.03)


class StartsPaused(LiveRun):
    """The command's LiveRun, paused as soon as it serves, so that the simulation stops at its
    first chunk until the page resumes it, and a little slower per chunk, so that a pause from
    the page lands mid-run even on a fast machine (the test never races the run)."""

    started = threading.Event()
    instance: StartsPaused | None = None

    def start(self, *args, **kwargs) -> str:
        url = super().start(*args, **kwargs)
        self.feed.pause()
        StartsPaused.instance = self
        StartsPaused.started.set()
        return url

    def on_chunk(self, part) -> None:
        time.sleep(0.05)
        super().on_chunk(part)


def test_run_live_streams_frames_pauses_and_resumes_the_simulation(browser, tmp_path, monkeypatch):
    monkeypatch.setattr(cli, "LiveRun", StartsPaused)
    StartsPaused.started.clear()
    out = tmp_path / "live"
    argv = ["run", "obstacle-avoidance", "--duration", "300", "--live", "--no-open"]
    argv += ["--port", "0", "--out", str(out), "--json"]
    code: list[int] = []
    th = threading.Thread(target=lambda: code.append(cli.main(argv)), daemon=True)
    th.start()
    assert StartsPaused.started.wait(60), "the live server did not start"
    live = StartsPaused.instance
    feed = live.feed
    page = browser.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    try:
        page.goto(live.url)
        _wait(page, "window.msv && window.msv.ready && msv.frames() >= 2")
        assert not errors, errors
        assert page.evaluate("msv.devices()") == 12
        fields = {f["name"]: f["kind"] for f in page.evaluate("msv.fields()")}
        assert fields == {"entered": "bool", "closest": "numeric"}  # the recorded outputs
        _wait(page, "document.body.dataset.live === 'paused'")
        held = feed.frames  # the initial positions and the first chunk (20 ticks)
        assert held == 1 + 20
        time.sleep(0.3)
        assert feed.frames == held and th.is_alive()  # paused: the simulation waits
        t0 = page.evaluate("msv.time()")

        page.click("#live-pause")  # resume
        _wait(page, "document.body.dataset.live === 'running'")
        _wait(page, f"msv.frames() >= {held + 40}")
        assert page.evaluate("msv.time()") > t0  # the page follows the newest frame

        page.click("#live-pause")  # pause again, mid-run
        _wait(page, "document.body.dataset.live === 'paused'")
        assert feed.paused and th.is_alive()
        now = feed.frames
        time.sleep(0.3)
        assert feed.frames <= now + 20  # at most the chunk in flight
        stopped = feed.frames
        time.sleep(0.2)
        assert feed.frames == stopped < 1 + 300  # the simulation is held, not finished

        page.click("#live-pause")  # resume to the end...
        _wait(page, "document.body.dataset.live === 'running'")
        assert not errors, errors
    except BaseException:
        feed.resume()  # let the run end
        raise
    finally:
        page.close()  # ...and close the page: the run goes on
    th.join(60)
    assert not th.is_alive() and code == [0]
    assert feed.frames == 1 + 300 and feed.done and not feed.paused
    files = {p.name for p in out.iterdir()}
    assert {"run.json", "outcome.json", "config.json", "samples.parquet"} <= files
    assert {"metrics.parquet", "initial.parquet", "trace.png"} <= files
    samples = pq.ParquetFile(out / "samples.parquet")
    assert samples.metadata.num_rows == 300 * 12
    assert samples.num_row_groups == 15  # chunks of 20 ticks (LIVE_CHUNK_TICKS)
    assert pq.ParquetFile(out / "metrics.parquet").num_row_groups == 15

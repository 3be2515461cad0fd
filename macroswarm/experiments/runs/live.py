"""Watch a run in the browser while it runs (``macroswarm run SCENARIO --live``).

A :class:`LiveRun` is handed to :func:`~macroswarm.experiments.runs.run.run_scenario`. Once the
simulation is built it starts a :class:`~macroswarm.viz.viewer.LiveFeed` and its
:class:`~macroswarm.viz.viewer.ViewerServer` (before anything runs: a port that is taken is
bad input), says where the page is and opens a browser unless asked not to.
:func:`~.progress.run_with_progress` then cuts the run into small chunks (:func:`live_chunk`)
and, after each recorded chunk, :meth:`LiveRun.on_chunk` pushes it to the pages (the first
with the initial positions) and holds the run while a page has paused it. The run writes its
files as usual; a page that closes changes nothing (when the last page leaves a paused run, the
run resumes).
"""

from __future__ import annotations

import time
import webbrowser
from collections.abc import Callable
from typing import Any

import numpy as np

from ...sim.recording.recorder import chunk_plan
from ...viz.viewer.live import LiveFeed
from ...viz.viewer.run import ViewerError
from ...viz.viewer.server import ViewerServer

LIVE_CHUNK_TICKS = 20
"""A live run's chunks span at most this many ticks (at least one sample): a frame reaches the
page every 20 ticks of simulation — a fraction of a second to a few seconds of wall time for
the ready scenarios on numpy (one sample per chunk when samples are further apart)."""

GRACE_S = 0.3
"""At the end, open pages get this long to receive the last frames before the server stops."""

POLL_S = 0.25
"""While paused, the run checks this often (so Ctrl-C and SIGTERM still stop it)."""


def live_chunk(dt: float, record_every: float | None, samples: int, per_sample: int = 0) -> int:
    """Samples per chunk of a live run (:func:`~macroswarm.sim.recording.recorder.chunk_plan`):
    at most :data:`LIVE_CHUNK_TICKS` ticks, at least 1.

    Args:
        dt: the tick, s.
        record_every: seconds between samples (None: every tick).
        samples: the run's number of samples.
        per_sample: bytes of a sample (:func:`~macroswarm.sim.recording.recorder.sample_bytes`; 0:
            unknown, no bound by size).
    """
    every = max(1, round(float(record_every or dt) / dt)) if dt > 0 else 1
    return chunk_plan(
        max(1, int(samples)),
        per_sample,
        ticks_per_sample=every,
        chunks=None,
        max_ticks=LIVE_CHUNK_TICKS,
    )


class LiveRun:
    """The live view of one run: a feed, its server and the browser.

    Args:
        port: the port (None: 8765, else a free one; 0: any free one; a taken one is an error).
        host: the address to listen on (default: this machine only).
        open_browser: open the page in the default browser.
        announce: called with a line for a person (the page's address, a note on the port).
    """

    def __init__(
        self,
        *,
        port: int | None = None,
        host: str = "127.0.0.1",
        open_browser: bool = True,
        announce: Callable[[str], None] | None = None,
    ) -> None:
        self.port, self.host, self.open_browser = port, host, open_browser
        self.announce = announce or (lambda line: None)
        self.feed: LiveFeed | None = None
        self.server: ViewerServer | None = None
        self._initial: np.ndarray | None = None

    @property
    def url(self) -> str | None:
        """The page's address once started."""
        return None if self.server is None else self.server.url

    def start(
        self,
        sim: Any,
        duration: float,
        *,
        metrics: list[str] | tuple[str, ...] = (),
        run: dict[str, Any] | None = None,
        title: str = "live run",
    ) -> str:
        """Serve the page for ``sim`` (a built :class:`~macroswarm.sim.Simulation`); return the
        page's URL. Its initial positions go to the pages with the first chunk.

        Raises:
            ViewerError: the port is taken or the server cannot start; aiohttp is missing.
        """
        import importlib.util

        if importlib.util.find_spec("aiohttp") is None:
            raise ViewerError("--live needs aiohttp: pip install 'macroswarm[view]'")
        config = {**sim.config(duration), "duration": duration}
        feed = LiveFeed.for_run(config, run, metrics=list(metrics), title=title)
        server = ViewerServer(feed=feed, title=title, host=self.host, port=self.port)
        url = server.start()
        self.feed, self.server = feed, server
        if server.note:
            self.announce(f"note: {server.note}")
        self.announce(f"live: watch the run at {url} (closing the page does not stop it)")
        if self.open_browser:
            webbrowser.open(url)
        self._initial = np.array(sim.initial_positions)
        return url

    def on_chunk(self, part: dict[str, Any]) -> None:
        """After each recorded chunk: push it to the pages, then wait while a page paused.

        The first chunk says what is recorded (a page takes its colour-by fields from the
        header it gets before its first frame), so the initial positions go out with it."""
        if self.feed is None:
            return
        if self._initial is not None:
            self.feed.describe(part.get("outputs") or {})
            self.feed.push({"times": [0.0], "positions": self._initial[None]})
            self._initial = None
        self.feed.push(part)
        while not self.feed.wait_if_paused(POLL_S):
            pass

    def finish(self) -> None:
        """The run is over (done or not): tell the pages, stop serving."""
        if self.feed is not None:
            self.feed.finish()
        if self.server is not None:
            if self.server.pages:  # let the open pages get the last frames and the end
                time.sleep(GRACE_S)
            self.server.stop()
            self.server = None


__all__ = ["LIVE_CHUNK_TICKS", "LiveRun", "live_chunk"]

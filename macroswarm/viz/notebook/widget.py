"""The viewer as a Jupyter widget: :class:`RunWidget` plays a run inline, live or finished.

The widget shows the browser viewer's own page (``macroswarm/viz/viewer/static``, rendered by
:func:`~macroswarm.viz.viewer.render_page`) in a sandboxed iframe, so it has exactly the
controls of ``macroswarm view``: play / pause, speed, the timeline, replica, colour by,
trails, links, fit, pan and zoom, the metric charts. Its data are the viewer's bundles
(:mod:`macroswarm.viz.viewer.bundle`):

* a finished run (a run folder, or a :class:`~macroswarm.sim.SimulationResult`) is packed
  with :func:`~macroswarm.viz.viewer.run_bundle` and embedded in the page;
* a run in progress (a :class:`~macroswarm.viz.viewer.LiveFeed`, or an object with a
  ``feed`` such as ``macroswarm.experiments.runs.live.LiveRun``) is the ``--live`` stream:
  the kernel sends the feed's header, its frames so far and then each new chunk over the
  widget's comm, and ``bridge.js`` hands them to the page in place of its WebSocket (the
  page's *pause run* pauses the simulation, as in the browser).

The page reports its state back: :attr:`RunWidget.devices`, ``frames``, ``frame``,
``playing``, ``live`` are read-only mirrors of what the page shows. Needs ``anywidget``
(``pip install 'macroswarm[notebook]'``) and, for a finished run, pyarrow.
"""

from __future__ import annotations

import json
import tempfile
import threading
import time
from importlib import resources
from pathlib import Path
from typing import Any

import anywidget
import traitlets

from ..viewer.bundle import run_bundle
from ..viewer.live import LiveFeed
from ..viewer.page import render_page
from ..viewer.run import describe_run

MAX_BYTES = 32 * 2**20
"""The byte budget of an embedded run (the page travels in the notebook): a longer run is
decimated in time, as ``macroswarm view`` does past its own budget."""
HEIGHT = 600
"""The widget's height, pixels."""
_HOOK = '<script id="msv-config"'


def _bridge() -> str:
    return resources.files(__package__).joinpath("bridge.js").read_text(encoding="utf-8")


def viewer_page(
    source: str, title: str, bundle: bytes | None = None, colour: str | None = None
) -> str:
    """The viewer's page with the notebook bridge loaded before the viewer's script.

    Args:
        source: ``embedded`` (``bundle`` inside the page) or ``live`` (bundles from the kernel).
        title: the page's title.
        bundle: the run's bundle, for ``embedded``.
        colour: what the devices are coloured by at first (a field's name; default ``id``).
    """
    page = render_page(source, title, bundle, colour)
    head, sep, tail = page.partition(_HOOK)
    if not sep:
        raise ValueError("the viewer's page has no configuration block to load the bridge before")
    return f"{head}<script>{_bridge()}</script>\n{sep}{tail}"


class RunWidget(anywidget.AnyWidget):
    """The browser viewer, inline, for one run (finished or in progress).

    Build one with :meth:`from_folder`, :meth:`from_result` or :meth:`from_live`; display it
    as the last expression of a cell. :meth:`play`, :meth:`pause` and :meth:`seek` drive
    every view of it from Python.
    """

    _esm = resources.files(__package__).joinpath("widget.js").read_text(encoding="utf-8")
    page = traitlets.Unicode("").tag(sync=True)
    height = traitlets.Int(HEIGHT).tag(sync=True)
    ready = traitlets.Bool(False).tag(sync=True)
    devices = traitlets.Int(0).tag(sync=True)
    frames = traitlets.Int(0).tag(sync=True)
    frame = traitlets.Int(0).tag(sync=True)
    playing = traitlets.Bool(False).tag(sync=True)
    live = traitlets.Unicode("").tag(sync=True)
    error = traitlets.Unicode("").tag(sync=True)

    def __init__(self, page: str, *, feed: LiveFeed | None = None, **kwargs: Any) -> None:
        super().__init__(page=page, **kwargs)
        self._feed = feed
        self._lock = threading.Lock()
        self._views: dict[str, Any] = {}
        self.on_msg(self._on_msg)

    # -- building ----------------------------------------------------------------------------
    @classmethod
    def from_folder(
        cls, folder: str | Path, *, colour: str | None = None, max_bytes: int = MAX_BYTES
    ) -> RunWidget:
        """The widget of a run folder (``macroswarm run --out DIR``, ``Simulation.run(out=)``).

        Raises:
            ViewerError: the folder is not a run (see :func:`~macroswarm.viz.viewer.describe_run`).
        """
        info = describe_run(folder)
        return cls(viewer_page("embedded", info.title, run_bundle(info, max_bytes), colour))

    @classmethod
    def from_result(
        cls, result: Any, *, colour: str | None = None, max_bytes: int = MAX_BYTES
    ) -> RunWidget:
        """The widget of a :class:`~macroswarm.sim.SimulationResult`: its folder when it has
        one, else the result saved to a temporary folder first (the same files)."""
        if result.folder is not None:
            return cls.from_folder(result.folder, colour=colour, max_bytes=max_bytes)
        with tempfile.TemporaryDirectory(prefix="macroswarm-show-") as tmp:
            folder = result.save(Path(tmp) / "run")
            return cls.from_folder(folder, colour=colour, max_bytes=max_bytes)

    @classmethod
    def from_live(cls, source: Any, *, colour: str | None = None, wait: float = 30.0) -> RunWidget:
        """The widget of a run in progress.

        Args:
            source: a :class:`~macroswarm.viz.viewer.LiveFeed`, or an object whose ``feed``
                attribute becomes one (``LiveRun``: it is set once the run has started; this
                waits up to ``wait`` seconds for it).
            colour: what the devices are coloured by at first.
            wait: seconds to wait for ``source.feed``.

        Raises:
            TimeoutError: ``source.feed`` stayed None for ``wait`` seconds.
        """
        feed = source if isinstance(source, LiveFeed) else None
        end = time.monotonic() + wait
        while feed is None:
            feed = getattr(source, "feed", None)
            if feed is None:
                if time.monotonic() > end:
                    raise TimeoutError(f"no live feed after {wait:g} s: has the run started?")
                time.sleep(0.05)
        return cls(viewer_page("live", feed.title, None, colour), feed=feed)

    # -- driving -----------------------------------------------------------------------------
    def play(self) -> None:
        """Start playing (every view)."""
        self.send({"kind": "control", "cmd": "play"})

    def pause(self) -> None:
        """Stop playing (every view)."""
        self.send({"kind": "control", "cmd": "pause"})

    def seek(self, frame: int) -> None:
        """Show frame ``frame`` (0 = the initial positions; every view)."""
        self.send({"kind": "control", "cmd": "seek", "frame": int(frame)})

    # -- the live stream ---------------------------------------------------------------------
    def _on_msg(self, _widget: Any, content: dict[str, Any], buffers: list[Any]) -> None:
        cmd, view = content.get("cmd"), str(content.get("view", ""))
        if cmd == "connect":
            self._connect(view)
        elif cmd == "disconnect":
            self._disconnect(view)
        elif cmd == "live" and self._feed is not None:
            try:
                asked = json.loads(content.get("text", "")).get("cmd")
            except (ValueError, AttributeError):
                return
            if asked == "pause":
                self._feed.pause()
            elif asked == "resume":
                self._feed.resume()
            state = {"paused": self._feed.paused, "done": self._feed.done}
            self.send({"kind": "text", "view": view, "text": json.dumps(state)})

    def _send_to(self, view: str, msg: bytes | None) -> None:
        if msg is None:
            self.send({"kind": "text", "view": view, "text": json.dumps({"done": True})})
        else:
            self.send({"kind": "bundle", "view": view}, buffers=[msg])

    def _connect(self, view: str) -> None:
        feed = self._feed
        if feed is None:
            return
        self._disconnect(view)

        def send(msg: bytes | None) -> None:
            with self._lock:  # after the history, in order
                if self._views.get(view) is send:
                    self._send_to(view, msg)

        with self._lock:
            self._views[view] = send
            history = feed.subscribe(send)
            self._send_to(view, feed.header())
            for msg in history:
                self._send_to(view, msg)
            if feed.done:
                self._send_to(view, None)

    def _disconnect(self, view: str) -> None:
        with self._lock:
            send = self._views.pop(view, None)
        if send is not None and self._feed is not None:
            self._feed.unsubscribe(send)

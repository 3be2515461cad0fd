"""A live feed: a running simulation pushes its samples, the viewer's page receives them.

The producer (the run loop) calls :meth:`LiveFeed.push` with each chunk of samples it records
(the same dict the Parquet sink writes), then :meth:`LiveFeed.wait_if_paused` so the page's
pause button holds the run between chunks; :meth:`LiveFeed.finish` at the end. The server
(:class:`~.server.ViewerServer` with ``feed=``) sends every connected page a ``live`` header
bundle, the frames pushed so far, then each new chunk as one bundle per WebSocket message.
Pages may come and go: a page that closes changes nothing, and when the last page leaves a
paused run, the run resumes.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from ...sim.recording.recorder import columns_of
from .bundle import colormaps, field_dtype, field_values, pack
from .run import fields_of_outputs, marks_of, radius_of

DEFAULT_HISTORY_BYTES = 256 * 2**20
"""Frames kept for pages that connect later; beyond it every other kept chunk is dropped."""


class LiveFeed:
    """Samples of a running simulation, for the viewer's live mode.

    Args:
        replicas: B.
        devices: N.
        outputs: the recorded outputs, name → ``{"shape": [...], "dtype": "..."}``; None:
            taken from the first chunk pushed (its ``outputs``' per-device shapes and types).
        metrics: the metric names.
        radius: the communication radius, m (one number or ``(B,)``), for the links.
        title: the page's title.
        marks: ``obstacles`` / ``alarms`` / ``goals`` / ``leader`` as in the replay header.
        history_bytes: how much of the past to keep for pages that connect later.
    """

    def __init__(
        self,
        *,
        replicas: int,
        devices: int,
        outputs: dict[str, dict[str, Any]] | None = None,
        metrics: list[str] | tuple[str, ...] = (),
        radius: float | list[float] | None = None,
        title: str = "live run",
        marks: dict[str, Any] | None = None,
        history_bytes: int = DEFAULT_HISTORY_BYTES,
    ) -> None:
        self.replicas, self.devices = int(replicas), int(devices)
        self._infer = outputs is None
        self.outputs = dict(outputs or {})
        self.fields = fields_of_outputs(self.outputs)
        self.metrics = list(metrics)
        r = np.broadcast_to(np.asarray(np.nan if radius is None else radius, float), (replicas,))
        self.radius = [None if not np.isfinite(x) else float(x) for x in r]
        self.title = title
        self.marks = dict(marks or {})
        self.history_bytes = int(history_bytes)
        self._lock = threading.Lock()
        self._history: list[bytes] = []
        self._history_size = 0
        self._subscribers: list[Callable[[bytes | None], None]] = []
        self._running = threading.Event()
        self._running.set()
        self.frames = 0
        self.done = False

    @classmethod
    def for_run(
        cls,
        config: dict[str, Any],
        run: dict[str, Any] | None = None,
        *,
        metrics: list[str] | tuple[str, ...] = (),
        title: str = "live run",
        history_bytes: int = DEFAULT_HISTORY_BYTES,
    ) -> LiveFeed:
        """A feed for a simulation about to run, described as a finished run's header is.

        Args:
            config: the simulation's resolved configuration (``Simulation.config(duration)``
                with ``duration``): B, N, the radius, obstacles and alarms.
            run: ``run.json``'s fields (``params``: goals, the leader), if any.
            metrics: the metric names the run computes.
            title: the page's title.
            history_bytes: how much of the past to keep for pages that connect later.
        """
        marks = marks_of(config, run)
        shown = {
            "obstacles": [np.asarray(o).tolist() for o in marks["obstacles"]],
            "alarms": [np.asarray(a).tolist() for a in marks["alarms"]],
            "goals": {k: [float(x) for x in v] for k, v in marks["goals"].items()},
            "leader": marks["leader"],
        }
        return cls(
            replicas=int(config["replicas"]),
            devices=int(config["devices"]),
            metrics=metrics,
            radius=radius_of(config).tolist(),
            title=title,
            marks=shown,
            history_bytes=history_bytes,
        )

    # -- the page's side ---------------------------------------------------------------------
    def header(self) -> bytes:
        """The ``live`` header bundle a page gets first (no arrays)."""
        fields = [{"name": f.name, "kind": f.kind, "static": False} for f in self.fields]
        head = {
            "kind": "live",
            "title": self.title,
            "replicas": self.replicas,
            "devices": self.devices,
            "radius": self.radius,
            "fields": fields,
            "metrics": [{"name": m} for m in self.metrics],
            "obstacles": self.marks.get("obstacles", []),
            "alarms": self.marks.get("alarms", []),
            "goals": self.marks.get("goals", {}),
            "leader": self.marks.get("leader"),
            "colormaps": colormaps(),
            "paused": self.paused,
            "done": self.done,
        }
        return pack(head, {})

    def subscribe(self, send: Callable[[bytes | None], None]) -> list[bytes]:
        """Register ``send`` (called with each new chunk's bundle, None at the end).

        Returns:
            The chunks kept so far, to send first (atomically with the registration, so no
            chunk is missed or sent twice).
        """
        with self._lock:
            self._subscribers.append(send)
            return list(self._history)

    def unsubscribe(self, send: Callable[[bytes | None], None]) -> None:
        """Forget a page; when the last one leaves a paused run, resume it."""
        with self._lock:
            if send in self._subscribers:
                self._subscribers.remove(send)
            last = not self._subscribers
        if last and self.paused:
            self.resume()

    # -- control -----------------------------------------------------------------------------
    @property
    def paused(self) -> bool:
        """Whether a page asked the run to pause."""
        return not self._running.is_set()

    def pause(self) -> None:
        """Hold the producer at its next :meth:`wait_if_paused`."""
        self._running.clear()

    def resume(self) -> None:
        """Let the producer go on."""
        self._running.set()

    def wait_if_paused(self, timeout: float | None = None) -> bool:
        """Block while paused (the producer calls it between chunks); True when running."""
        return self._running.wait(timeout)

    # -- the producer's side -----------------------------------------------------------------
    def _set_outputs(self, outputs: dict[str, Any]) -> None:
        self._infer = False
        self.outputs = {
            k: {"shape": list(np.shape(v)[3:]), "dtype": np.asarray(v).dtype.name}
            for k, v in outputs.items()
        }
        self.fields = fields_of_outputs(self.outputs)

    def describe(self, outputs: dict[str, Any]) -> None:
        """Say what is recorded before the first push, from a chunk's ``outputs`` (name →
        ``(S, B, N, ...)``): what ``outputs=None`` would take from the first chunk pushed.
        Connected pages get the new header. A frame pushed before the first chunk (the
        initial positions) then goes out under the right header, its outputs missing.

        Raises:
            ValueError: frames were pushed already (pages keep the header of their first).
        """
        if self.frames:
            raise ValueError("LiveFeed.describe() must come before the first push")
        self._set_outputs(outputs)
        header = self.header()
        with self._lock:
            subs = list(self._subscribers)
        for send in subs:
            send(header)

    def push(self, chunk: dict[str, Any]) -> None:
        """Send a chunk of samples to every page.

        Args:
            chunk: ``times`` ``(S,)`` s; ``positions`` ``(S, B, N, 3)`` m; ``alive``
                ``(S, B, N)`` (optional, all alive); ``outputs`` name → ``(S, B, N, ...)``
                (the recorded outputs given at construction); ``metrics`` name → ``(S, B)``
                (optional).
        """
        times = np.asarray(chunk["times"], dtype=np.float64).reshape(-1)
        s, b, n = len(times), self.replicas, self.devices
        pos = np.asarray(chunk["positions"], dtype=np.float32)
        if pos.shape[:3] != (s, b, n):
            raise ValueError(
                f"live chunk positions must be (S, B, N, 3) = ({s}, {b}, {n}, 3), got {pos.shape}"
            )
        alive = chunk.get("alive")
        alive = np.ones((s, b, n), np.uint8) if alive is None else np.asarray(alive, np.uint8)
        arrays: dict[str, np.ndarray] = {
            "times": times,
            "positions": np.ascontiguousarray(pos[..., :2]),
            "alive": alive.reshape(s, b, n),
        }
        outputs = chunk.get("outputs") or {}
        header = None
        if self._infer:  # the first chunk says what is recorded; pages get a new header
            self._set_outputs(outputs)
            header = self.header()
        columns: dict[str, np.ndarray] = {}
        for name, spec in self.outputs.items():
            if name not in outputs:
                continue
            shape = tuple(spec.get("shape", ()))
            v = np.asarray(outputs[name]).reshape(s * b * n, -1)
            for j, c in enumerate(columns_of(name, shape)):
                columns[c] = v[:, j]
        for f in self.fields:
            if all(c in columns for c in f.columns):
                vals = field_values(f, columns.__getitem__).astype(field_dtype(f))
                arrays[f"field:{f.name}"] = vals.reshape(s, b, n)
        metrics = chunk.get("metrics") or {}
        for m in self.metrics:
            if m in metrics:
                arrays[f"metric:{m}"] = np.asarray(metrics[m], np.float32).reshape(s, b)
        msg = pack({"kind": "frames", "count": s}, arrays)
        with self._lock:
            self._history.append(msg)
            self._history_size += len(msg)
            while self._history_size > self.history_bytes and len(self._history) > 2:
                dropped = self._history[1:-1:2]
                self._history = self._history[:1] + self._history[2:-1:2] + self._history[-1:]
                self._history_size -= sum(len(d) for d in dropped)
            self.frames += s
            subs = list(self._subscribers)
        for send in subs:
            if header is not None:
                send(header)
            send(msg)

    def finish(self) -> None:
        """The run is over: tell every page."""
        self.done = True
        self.resume()
        with self._lock:
            subs = list(self._subscribers)
        for send in subs:
            send(None)

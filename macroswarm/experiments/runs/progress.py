"""A progress line on stderr while a simulation runs (no extra dependency).

On a terminal: a bar ``[#####.....]  45%  t=450/1000 s  3.2 s  ETA 4.1 s`` redrawn in place
(driven by ``Simulation.run(progress=...)``), or, for a simulation that cannot report progress,
a spinner with the elapsed time. Elsewhere (a pipe, a log): a line when the run starts, a plain
line every :data:`PLAIN_EVERY` seconds, and one at the end. Either way: the simulation's own
messages (``on_event``: compiling, re-allocating neighbour capacity) on lines of their own, the
estimated wall time once the first chunk says the run will be long, and, when a run is
interrupted, how far it got.
"""

from __future__ import annotations

import inspect
import math
import signal
import threading
import time
from typing import TYPE_CHECKING, Any, TextIO

from ...sim.recording.recorder import CHUNK_TICKS, chunk_plan, sample_bytes

if TYPE_CHECKING:
    from .live import LiveRun

WIDTH = 30
"""Characters of the bar."""

PLAIN_EVERY = 10.0
"""Seconds between two progress lines when the stream is not a terminal."""

LONG = 60.0
"""A run whose estimated wall time exceeds this many seconds says so after its first chunk."""

ESTIMATE_AFTER = 1.0
"""A first chunk that took less wall time than this (a live run's 20 ticks) is mostly the run's
start-up (the first evaluation, JAX's compilation): the estimate then waits until this long has
passed and uses the rate since that first chunk."""


class Terminated(KeyboardInterrupt):
    """The process was asked to stop by a signal (SIGTERM, SIGHUP): handled like Ctrl-C, exit
    status 128 + :attr:`signum` (143 for SIGTERM, 129 for SIGHUP)."""

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(int(signum))
        self.signum = int(signum)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "unknown"
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    if seconds < 2 * 86400:
        return f"{seconds / 3600:.1f} h"
    if seconds < 2 * 365 * 86400:
        return f"{seconds / 86400:.0f} days"
    return f"{seconds / (365 * 86400):.3g} years"


class ProgressLine:
    """The line itself: :meth:`update` with the simulated time, :meth:`event` for a message,
    :meth:`close` at the end.

    Args:
        stream: where to write (None: nowhere).
        total: the simulated duration, seconds.
        label: a prefix (the scenario's name).
    """

    def __init__(self, stream: TextIO | None, total: float, label: str = "") -> None:
        self.stream = stream
        self.total = float(total)
        self.label = label
        self.start = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.done = 0.0
        self._last_draw = 0.0
        self._last_plain = self.start
        self._estimated = False
        self._first: tuple[float, float] | None = None  # (simulated, wall) at the first update
        self._drawn = False
        self._lock = threading.Lock()
        self._spin = 0

    def _write(self, text: str) -> None:
        if self.stream is None:
            return
        with self._lock:
            self.stream.write(text)
            self.stream.flush()

    def _line(self, text: str) -> None:
        """A whole line (clearing the bar first on a terminal)."""
        self._write(("\r\033[K" if self.tty and self._drawn else "") + text + "\n")
        self._drawn = False

    def begin(self) -> None:
        """Say that the run starts (only when not on a terminal, where the bar says it)."""
        if not self.tty:
            self._line(f"{self.label}: running {self.total:g} s simulated")

    def _frac(self, t: float) -> float:
        return min(max(t / self.total, 0.0), 1.0) if self.total > 0 else 1.0

    def eta(self, t: float, now: float | None = None) -> float:
        """Estimated wall seconds left at simulated time ``t`` (inf before any progress)."""
        now = time.perf_counter() if now is None else now
        frac = self._frac(t)
        if frac <= 0:
            return math.inf
        return (now - self.start) * (1.0 - frac) / frac

    def update(self, t: float) -> None:
        """Record progress at simulated time ``t``; redraw the bar (at most 10 times a second),
        or write a plain line every :data:`PLAIN_EVERY` seconds when not on a terminal."""
        now = time.perf_counter()
        self.done = float(t)
        frac = self._frac(t)
        eta = self.eta(t, now)
        if self._first is None and frac > 0:
            self._first = (float(t), now)
        if not self._estimated and 0 < frac < 1 and now - self.start >= ESTIMATE_AFTER:
            self._estimated = True
            t1, w1 = self._first or (0.0, self.start)
            if t > t1 and now > w1:  # a later update: the rate since the first chunk
                eta = (self.total - t) * (now - w1) / (t - t1)
            if eta > LONG:
                total = now - self.start + eta
                self._line(
                    f"{self.label}: estimated wall time {_duration(total)} "
                    f"({t:g} of {self.total:g} s simulated in {now - self.start:.1f} s); "
                    "Ctrl-C stops it, nothing is written"
                )
        if not self.tty:
            if now - self._last_plain >= PLAIN_EVERY and frac < 1:
                self._last_plain = now
                self._line(
                    f"{self.label}: {frac:.0%}, t={t:g}/{self.total:g} s, "
                    f"{now - self.start:.0f} s elapsed, ETA {_duration(eta)}"
                )
            return
        if now - self._last_draw < 0.1:
            return
        self._last_draw = now
        fill = int(round(frac * WIDTH))
        bar = "#" * fill + "." * (WIDTH - fill)
        left = f"  ETA {_duration(eta)}" if frac < 1 else ""
        self._write(
            f"\r{self.label} [{bar}] {frac:4.0%}  t={t:g}/{self.total:g} s  "
            f"{now - self.start:.1f} s{left} "
        )
        self._drawn = True

    def event(self, message: str) -> None:
        """A message from the simulation (compiling, re-allocating), on a line of its own."""
        self._line(f"{self.label}: {message}")

    def tick(self) -> None:
        """Redraw a spinner with the elapsed time (when the simulated time is unknown)."""
        if not self.tty:
            return
        self._spin += 1
        c = "|/-\\"[self._spin % 4]
        self._write(f"\r{self.label} {c} running  {time.perf_counter() - self.start:.1f} s ")
        self._drawn = True

    def close(self, status: str = "done") -> None:
        """End the line: ``done`` (the whole duration) or how far it got when ``status`` is
        ``failed``, ``interrupted`` or ``terminated``."""
        elapsed = time.perf_counter() - self.start
        if status == "done":
            text = f"{self.label}: done, {self.total:g} s simulated in {elapsed:.1f} s"
        else:
            text = (
                f"{self.label}: {status} at t={self.done:g} of {self.total:g} s simulated "
                f"({self._frac(self.done):.0%}) after {elapsed:.1f} s"
            )
        self._line(text)


def accepts(run: Any, name: str) -> bool:
    """Whether the callable ``run`` takes a keyword argument ``name``."""
    try:
        return name in inspect.signature(run).parameters
    except (TypeError, ValueError):
        return False


def _accepts_progress(run: Any) -> bool:
    return accepts(run, "progress")


def _chunk(sim: Any, duration: float, run_kwargs: dict[str, Any], live: bool = False) -> int | None:
    """Samples per chunk (:func:`~macroswarm.sim.recording.recorder.chunk_plan`): about 20 chunks
    of at most :data:`~macroswarm.sim.recording.recorder.CHUNK_TICKS` ticks, or with ``live``
    chunks of at most :data:`~.live.LIVE_CHUNK_TICKS`; None where ``run_kwargs`` gives ``chunk``
    or ``sim.run`` takes none. Every recorded value counts as a vector (only the run knows their
    shapes)."""
    if run_kwargs.get("chunk") is not None or not accepts(sim.run, "chunk"):
        return None
    dt = float(getattr(sim, "dt", 0.0) or 0.0)
    every = float(run_kwargs.get("record_every") or dt or (1.0 if live else 0.0))
    if every <= 0:
        return None
    samples = max(1, round(duration / every))
    b, n = int(getattr(sim, "replicas", 1)), int(getattr(sim, "n", 1))
    per_sample = sample_bytes(b, n, 3 * len(tuple(run_kwargs.get("record", ()))))
    if live:
        from .live import live_chunk

        return live_chunk(dt, every, samples, per_sample)
    ticks = max(1, round(every / dt)) if dt > 0 else 1
    return chunk_plan(samples, per_sample, ticks_per_sample=ticks, max_ticks=CHUNK_TICKS)


def run_with_progress(
    sim: Any,
    duration: float,
    run_kwargs: dict[str, Any],
    *,
    stream: TextIO | None,
    label: str = "",
    live: LiveRun | None = None,
) -> Any:
    """``sim.run(duration=duration, **run_kwargs)`` with a progress line on ``stream``.

    :meth:`Simulation.run`'s ``progress(done_s, total_s)`` callback drives the line, with the
    run cut into chunks the same way on a terminal and elsewhere (so a run's results do not
    depend on where its output goes); a simulation without that callback gets a spinner from a
    background thread on a terminal. When ``sim.run`` takes ``on_event``, its messages are
    printed on lines of their own. On an interrupt the line says how far the run got.

    With ``live`` (a started :class:`~.live.LiveRun`), the run is cut into small chunks
    (:func:`~.live.live_chunk`, unless ``run_kwargs`` gives ``chunk``) and each recorded chunk
    goes to :meth:`~.live.LiveRun.on_chunk` (which holds the run while a page paused it).
    """
    line = ProgressLine(stream, duration, label)
    status = "failed"
    kwargs = dict(run_kwargs)
    if accepts(sim.run, "on_event"):
        kwargs["on_event"] = line.event
    if live is not None:
        kwargs["on_chunk"] = live.on_chunk
    chunk = _chunk(sim, duration, kwargs, live=live is not None)
    if chunk is not None and (live is not None or _accepts_progress(sim.run)):
        kwargs["chunk"] = chunk
    try:
        line.begin()
        if _accepts_progress(sim.run):
            result = sim.run(
                duration=duration, **kwargs, progress=lambda done, total: line.update(done)
            )
        elif line.tty:
            stop = threading.Event()

            def spin() -> None:
                while not stop.wait(0.2):
                    line.tick()

            th = threading.Thread(target=spin, daemon=True)
            th.start()
            try:
                result = sim.run(duration=duration, **kwargs)
            finally:
                stop.set()
                th.join()
        else:
            result = sim.run(duration=duration, **kwargs)
        status = "done"
        return result
    except Terminated:
        status = "terminated"
        raise
    except KeyboardInterrupt:
        status = "interrupted"
        raise
    finally:
        line.close(status)

"""A progress line on stderr while a simulation runs (no extra dependency).

On a terminal: a bar ``[#####.....]  45%  t=450/1000 s  3.2 s`` redrawn in place (driven by
``Simulation.run(progress=...)``), or, for a simulation that cannot report progress, a spinner
with the elapsed time. Elsewhere (a pipe, a log): a single line when the run ends.
"""

from __future__ import annotations

import inspect
import threading
import time
from typing import Any, TextIO

WIDTH = 30
"""Characters of the bar."""


class ProgressLine:
    """The line itself: call :meth:`update` with the simulated time, :meth:`close` at the end.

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
        self._last_draw = 0.0
        self._lock = threading.Lock()
        self._spin = 0

    def _write(self, text: str) -> None:
        if self.stream is None:
            return
        with self._lock:
            self.stream.write(text)
            self.stream.flush()

    def update(self, t: float) -> None:
        """Redraw the bar at simulated time ``t`` (at most 10 times a second)."""
        now = time.perf_counter()
        if not self.tty or now - self._last_draw < 0.1:
            return
        self._last_draw = now
        frac = min(max(t / self.total, 0.0), 1.0) if self.total > 0 else 1.0
        fill = int(round(frac * WIDTH))
        bar = "#" * fill + "." * (WIDTH - fill)
        self._write(
            f"\r{self.label} [{bar}] {frac:4.0%}  t={t:g}/{self.total:g} s  "
            f"{now - self.start:.1f} s "
        )

    def tick(self) -> None:
        """Redraw a spinner with the elapsed time (when the simulated time is unknown)."""
        if not self.tty:
            return
        self._spin += 1
        c = "|/-\\"[self._spin % 4]
        self._write(f"\r{self.label} {c} running  {time.perf_counter() - self.start:.1f} s ")

    def close(self, ok: bool = True) -> None:
        """End the line (a summary line when not on a terminal)."""
        elapsed = time.perf_counter() - self.start
        status = "done" if ok else "failed"
        if self.tty:
            self._write("\r\033[K")
        self._write(f"{self.label}: {status}, {self.total:g} s simulated in {elapsed:.1f} s\n")


def _accepts_progress(run: Any) -> bool:
    try:
        return "progress" in inspect.signature(run).parameters
    except (TypeError, ValueError):
        return False


def run_with_progress(
    sim: Any,
    duration: float,
    run_kwargs: dict[str, Any],
    *,
    stream: TextIO | None,
    label: str = "",
) -> Any:
    """``sim.run(duration=duration, **run_kwargs)`` with a progress line on ``stream``.

    On a terminal, :meth:`Simulation.run`'s ``progress(done_s, total_s)`` callback drives the
    bar (a simulation without one gets a spinner from a background thread). Elsewhere no
    callback is passed (on JAX it would split the run into chunks) and one line is written at
    the end.
    """
    line = ProgressLine(stream, duration, label)
    ok = False
    try:
        if line.tty and _accepts_progress(sim.run):
            result = sim.run(
                duration=duration, **run_kwargs, progress=lambda done, total: line.update(done)
            )
        elif line.tty:
            stop = threading.Event()

            def spin() -> None:
                while not stop.wait(0.2):
                    line.tick()

            th = threading.Thread(target=spin, daemon=True)
            th.start()
            try:
                result = sim.run(duration=duration, **run_kwargs)
            finally:
                stop.set()
                th.join()
        else:
            result = sim.run(duration=duration, **run_kwargs)
        ok = True
        return result
    finally:
        line.close(ok)

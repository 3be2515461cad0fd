"""SIGTERM on a real ``python -m macroswarm run`` process, and what the progress line says."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from macroswarm.experiments.runs import progress


def test_sigterm_cleans_up_and_says_how_far_it_got(tmp_path: Path) -> None:
    out = tmp_path / "out"
    env = {**os.environ, "MACROSWARM_JAX_CACHE": "off"}
    argv = [sys.executable, "-m", "macroswarm", "run", "moving-gradient", "--duration", "100000"]
    argv += ["--backend", "numpy"]  # (auto would say first which backend it chose, and compile)
    proc = subprocess.Popen(
        [*argv, "--out", str(out)],
        stderr=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    try:
        first = proc.stderr.readline()  # written once the run has started (handlers installed)
        assert "running 100000 s simulated" in first, first
        time.sleep(1.0)
        assert any(p.name.startswith(".out.") for p in tmp_path.iterdir())  # staging exists
        proc.send_signal(signal.SIGTERM)
        _, rest = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143, rest
    assert "terminated at t=" in rest and "of 100000 s simulated" in rest
    assert "nothing written" in rest
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its staging


class Clock:
    """perf_counter stand-in: advanced by hand."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class FakeTty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_every_ten_seconds_and_an_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    stream = io.StringIO()
    line = progress.ProgressLine(stream, 1e12, "big")
    line.begin()
    clock.now = 2.0
    line.update(1e6)  # the first chunk: 1e6 of 1e12 s in 2 s → about 2e6 s of wall time
    text = stream.getvalue()
    assert "big: running 1e+12 s simulated" in text
    assert "estimated wall time 23 days" in text and "Ctrl-C" in text
    for k in range(1, 40):
        clock.now = 2.0 + k
        line.update(1e6 * (k + 1))
    plain = [x for x in stream.getvalue().splitlines() if "elapsed" in x]
    assert len(plain) == 4  # at 10, 20, 30, 40 s
    assert "ETA" in plain[0] and "\r" not in stream.getvalue()
    line.close("interrupted")
    last = stream.getvalue().splitlines()[-1]
    assert last.startswith("big: interrupted at t=4e+07 of 1e+12 s simulated (0%)")


def test_a_short_run_gives_no_estimate(monkeypatch: pytest.MonkeyPatch) -> None:
    clock = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    stream = io.StringIO()
    line = progress.ProgressLine(stream, 100.0, "s")
    clock.now = 1.0
    line.update(10.0)
    clock.now = 10.0
    line.update(100.0)
    line.close()
    assert "estimated" not in stream.getvalue()
    assert stream.getvalue().splitlines()[-1] == "s: done, 100 s simulated in 10.0 s"


def test_simulation_events_are_printed_when_run_takes_on_event() -> None:
    class Sim:
        dt = 1.0
        replicas = n = 1

        def run(self, duration, *, progress=None, chunk=None, on_event=None, record_every=None):
            on_event("compiling the chunk")
            progress(duration / 2, duration)
            on_event("neighbour capacity 21 → 33, recompiling")
            progress(duration, duration)
            return chunk

    stream = FakeTty()
    chunk = progress.run_with_progress(
        Sim(), 100.0, {"record_every": 1.0}, stream=stream, label="e"
    )
    text = stream.getvalue()
    assert "e: compiling the chunk\n" in text
    assert "\r\033[Ke: neighbour capacity 21 → 33, recompiling\n" in text  # the bar cleared first
    assert chunk == 5  # 100 samples in about 20 chunks


def test_interrupt_says_how_far_it_got() -> None:
    class Sim:
        dt = 1.0
        replicas = n = 1

        def run(self, duration, *, progress=None, chunk=None):
            progress(30.0, duration)
            raise KeyboardInterrupt

    stream = io.StringIO()
    with pytest.raises(KeyboardInterrupt):
        progress.run_with_progress(Sim(), 100.0, {}, stream=stream, label="i")
    assert "i: interrupted at t=30 of 100 s simulated (30%)" in stream.getvalue()


def test_a_quick_first_chunk_is_start_up_and_the_estimate_uses_the_rate_after_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A live run's first chunk (20 ticks) is mostly start-up: 20 s in 0.3 s would say 25 min
    for 1e5 s; the chunks after it run at 20 s per 0.05 s, so the run takes about 4 min."""
    clock = Clock()
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    stream = io.StringIO()
    line = progress.ProgressLine(stream, 1e5, "live")
    line.begin()
    clock.now, t = 0.3, 20.0
    line.update(t)
    assert "estimated" not in stream.getvalue()  # not from the start-up alone
    while clock.now < 1.0:
        clock.now, t = clock.now + 0.05, t + 20.0
        line.update(t)
    estimates = [x for x in stream.getvalue().splitlines() if "estimated wall time" in x]
    assert len(estimates) == 1 and "estimated wall time 4 min" in estimates[0], estimates

"""Run an experiment: plan the batches, run them (locally or on Dask), write the dataset.

Example:
    >>> from macroswarm.experiments.grid import Experiment
    >>> from macroswarm.experiments.sweep import run_sweep
    >>> exp = Experiment("v-shape", grid={"loss": [0.0, 0.2], "noise": [0.0, 5.0]}, seeds=4,
    ...                  duration=100.0)
    >>> summary = run_sweep(exp, "runs/vshape-dp")          # doctest: +SKIP

The four cells differ only in per-replica values, so they run as one Simulation of 16 replicas.
Re-running the same call skips what is done; a cell that raises is reported in the summary (and
``errors.json``) while the others are kept.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from .batching import MAX_REPLICAS, BatchSpec, plan
from .dataset import Dataset
from .grid import Experiment, ExperimentError
from .runners import DaskRunner, LocalRunner

PLAIN_EVERY = 5.0
"""Seconds between plain progress lines when not on a terminal."""


class SweepProgress:
    """Progress over the whole experiment: cells done / total, simulated seconds, ETA and the
    batch being run; redrawn in place on a terminal, a plain line every few seconds otherwise.
    """

    def __init__(
        self, stream: TextIO | None, exp: Experiment, total_cells: int, already: int
    ) -> None:
        self.stream = stream
        self.exp = exp
        self.total = total_cells
        self.done = already
        self.start_done = already
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._last = 0.0
        self.status = ""

    def _eta(self) -> str:
        new = self.done - self.start_done
        if new <= 0:
            return "?"
        rate = (time.perf_counter() - self.t0) / new
        return f"{rate * (self.total - self.done):.0f} s"

    def line(self) -> str:
        sim_s = self.done * self.exp.seeds * self.exp.duration
        return (
            f"{self.exp.name}: {self.done}/{self.total} cells, {sim_s:g} s simulated, "
            f"{time.perf_counter() - self.t0:.1f} s, ETA {self._eta()}"
            + (f", {self.status}" if self.status else "")
        )

    def show(self, force: bool = False) -> None:
        if self.stream is None:
            return
        now = time.perf_counter()
        if self.tty:
            self.stream.write("\r\033[K" + self.line())
        elif force or now - self._last >= PLAIN_EVERY:
            self.stream.write(self.line() + "\n")
        else:
            return
        self._last = now
        self.stream.flush()

    def close(self) -> None:
        if self.stream is None:
            return
        self.status = "finished"
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(self.line() + "\n")
        self.stream.flush()


def _describe(spec: BatchSpec, i: int, n: int) -> str:
    return f"batch {i}/{n}: {len(spec.cells)} cell(s), B = {spec.replicas} (compiling + running)"


def run_sweep(
    exp: Experiment,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    runner: Any = None,
    max_replicas: int = MAX_REPLICAS,
    share: bool = True,
    progress: TextIO | None = None,
    on_batch: Callable[[BatchSpec, dict[str, Any]], None] | None = None,
) -> dict[str, Any]:
    """Run ``exp`` into the dataset folder ``out`` (see :mod:`.dataset`), resuming it.

    Args:
        exp: the experiment.
        out: the dataset folder: new, empty, or holding this same experiment (then the cells
            already done are skipped and the failed ones retried).
        workers: run on a Dask ``LocalCluster`` of this many processes.
        scheduler: run on the Dask cluster at this address.
        runner: a runner object (:class:`~.runners.LocalRunner`, :class:`~.runners.DaskRunner`)
            instead of the two above.
        max_replicas: replicas per batch at most.
        share: False runs one batch per cell (no sharing of compiled programs).
        progress: where to write the progress (None: nowhere).
        on_batch: called as ``on_batch(spec, result)`` after each batch is written.
    Returns:
        A summary: ``out``, ``cells`` (total), ``done``, ``skipped`` (done before this run),
        ``failed`` (cell key → error), ``batches`` (run now), ``replicas`` (run now),
        ``wall_s``.
    Raises:
        ExperimentError: bad input (an ``out`` of another experiment, an unreachable
            scheduler, ...), before anything runs.
    """
    t0 = time.perf_counter()
    if not isinstance(exp, Experiment):
        raise ExperimentError("run_sweep needs an Experiment(...)")
    if max_replicas < 1:
        raise ExperimentError(f"max_replicas = {max_replicas}: must be >= 1")
    if runner is None:
        runner = (
            DaskRunner(workers=workers, scheduler=scheduler)
            if workers is not None or scheduler is not None
            else LocalRunner()
        )
    ds = Dataset(out)
    try:
        ds.open_for(exp)
        done = ds.done_cells()
        skipped = len([c for c in exp.cells() if c.key in done])
        todo = [c for c in exp.cells() if c.key not in done]
        errors: dict[str, str] = {}
        bar = SweepProgress(progress, exp, len(exp.cells()), skipped)
        batches, build_errors = plan(exp, todo, max_replicas=max_replicas, share=share)
        errors.update(build_errors)
        ran = replicas = 0
        total = len(batches)
        started = [0]

        def on_start(spec: BatchSpec) -> None:
            started[0] += 1
            bar.status = _describe(spec, started[0], total)
            bar.show(force=True)

        runner.on_start = on_start
        for b in batches:
            runner.submit(b)
        bar.status = f"{total} batch(es) submitted"
        bar.show(force=True)
        try:
            for spec, result, error in runner.results():
                if error is not None:
                    if len(spec.cells) > 1:  # find the cell that raises: rerun them one by one
                        for one in spec.alone():
                            runner.submit(one)
                            total += 1
                    else:
                        errors[spec.cells[0].key] = f"{type(error).__name__}: {error}"
                    continue
                path = ds.write_batch(exp, result)
                ran += 1
                replicas += spec.replicas
                for c in spec.cells:
                    done[c.key] = path.stem
                    errors.pop(c.key, None)
                bar.done = len([c for c in exp.cells() if c.key in done])
                bar.status = f"{ran}/{total} batches done"
                bar.show()
                if on_batch is not None:
                    on_batch(spec, result)
        finally:
            ds.write_errors(errors)
            ds.write_cells(exp, done, errors)
        bar.close()
    finally:
        runner.close()
    return {
        "out": str(Path(out)),
        "experiment": exp.hash,
        "cells": len(exp.cells()),
        "seeds": exp.seeds,
        "done": len([c for c in exp.cells() if c.key in done]),
        "skipped": skipped,
        "failed": errors,
        "batches": ran,
        "replicas": replicas,
        "wall_s": round(time.perf_counter() - t0, 3),
    }


__all__ = ["SweepProgress", "run_sweep"]

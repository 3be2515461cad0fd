"""Run an experiment: plan the batches, run them (locally or on Dask), write the dataset.

Example:
    >>> from macroswarm.experiments.sweeps.grid import Experiment
    >>> from macroswarm.experiments.sweeps.sweep import run_sweep
    >>> exp = Experiment("v-shape", grid={"loss": [0.0, 0.2], "noise": [0.0, 5.0]}, seeds=4,
    ...                  duration=100.0)
    >>> summary = run_sweep(exp, "runs/vshape-dp")          # doctest: +SKIP

The four cells differ only in per-replica values, so they run as one Simulation of 16 replicas.
Re-running the same call skips what is done; a cell that raises is reported in the summary (and
``errors.json``) while the others are kept. :func:`run_sweeps` runs several sweeps at once, their
cells of the same structure sharing batches (``macroswarm reproduce``).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO, overload

from .batching import MAX_REPLICAS, BatchSpec, plan_jobs
from .dataset import Dataset
from .grid import Cell, Experiment, ExperimentError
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


def size_line(exp: Experiment) -> str:
    """What ``exp`` asks for, said before anything is planned: cells x seeds = runs, the
    simulated seconds and, where the scenario records every ``record_every`` seconds, about how
    many timeseries rows the dataset will hold."""
    cells = exp.cells()
    runs = len(cells) * exp.seeds
    duration = float(exp.duration or 0.0)
    out = (
        f"{exp.name}: {len(cells)} cells x {exp.seeds} seeds = {runs} runs, "
        f"{runs * duration:g} s simulated"
    )
    every = [c.params.get("record_every") for c in cells]
    if all(isinstance(e, int | float) and e > 0 for e in every):
        rows = sum(max(1, round(duration / e)) for e in every) * exp.seeds  # (from t = e)
        out += f", about {rows:,} timeseries rows"
    return out + "; planning builds each cell once (one tick)"


class PlanProgress:
    """Progress of the planning (every cell is built once): cells planned / total and the
    elapsed time; redrawn in place on a terminal, a plain line every few seconds otherwise."""

    def __init__(self, stream: TextIO | None, total: int) -> None:
        self.stream = stream
        self.total = total
        self.done = 0
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self._last = self.t0

    def line(self) -> str:
        return f"planning: {self.done}/{self.total} cells, {time.perf_counter() - self.t0:.1f} s"

    def tick(self) -> None:
        """One more cell planned."""
        self.done = min(self.done + 1, self.total)
        if self.stream is None:
            return
        now = time.perf_counter()
        if self.tty:
            if now - self._last < 0.1 and self.done < self.total:
                return
            self.stream.write("\r\033[K" + self.line())
        elif now - self._last >= PLAIN_EVERY:
            self.stream.write(self.line() + "\n")
        else:
            return
        self._last = now
        self.stream.flush()

    def close(self, batches: int) -> None:
        if self.stream is None:
            return
        if self.tty:
            self.stream.write("\r\033[K")
        self.stream.write(
            f"planned: {self.total} cells into {batches} batch(es) in "
            f"{time.perf_counter() - self.t0:.1f} s\n"
        )
        self.stream.flush()


class _Planned(Sequence[Cell]):
    """A job's cells to plan, counting those the planner has gone past (it builds them in
    order) on a :class:`PlanProgress`."""

    def __init__(self, cells: list[Cell], bar: PlanProgress) -> None:
        self._cells = cells
        self._bar = bar

    def __len__(self) -> int:
        return len(self._cells)

    @overload
    def __getitem__(self, i: int) -> Cell: ...
    @overload
    def __getitem__(self, i: slice) -> list[Cell]: ...
    def __getitem__(self, i: int | slice) -> Cell | list[Cell]:
        return self._cells[i]

    def __iter__(self) -> Iterator[Cell]:
        for c in self._cells:
            yield c
            self._bar.tick()


def _describe(spec: BatchSpec, i: int, n: int) -> str:
    return f"batch {i}/{n}: {len(spec.cells)} cell(s), B = {spec.replicas} (compiling + running)"


@dataclass(frozen=True)
class SweepJob:
    """One sweep of :func:`run_sweeps`: an experiment into its dataset folder.

    Attributes:
        exp: the experiment.
        out: its dataset folder (see :func:`run_sweep`).
        capacity: JAX: the neighbour capacity its batches start from
            (:attr:`~.batching.BatchSpec.capacity`).
    """

    exp: Experiment
    out: str | Path
    capacity: int | str | None = None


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
    capacity: int | str | None = None,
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
        capacity: JAX: the neighbour capacity the batches start from (an int or ``"all"``).
    Returns:
        A summary: ``out``, ``cells`` (total), ``done``, ``skipped`` (done before this run),
        ``failed`` (cell key → error), ``batches`` (run now), ``replicas`` (run now),
        ``wall_s``.
    Raises:
        ExperimentError: bad input (an ``out`` of another experiment, an unreachable
            scheduler, ...), before anything runs.
    """
    if not isinstance(exp, Experiment):
        raise ExperimentError("run_sweep needs an Experiment(...)")
    return run_sweeps(
        [SweepJob(exp, out, capacity)],
        workers=workers,
        scheduler=scheduler,
        runner=runner,
        max_replicas=max_replicas,
        share=share,
        progress=progress,
        on_batch=on_batch,
    )[0]


def run_sweeps(
    jobs: Sequence[SweepJob],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    runner: Any = None,
    max_replicas: int = MAX_REPLICAS,
    share: bool = True,
    progress: TextIO | None = None,
    on_batch: Callable[[BatchSpec, dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """Run several sweeps together: their cells are planned jointly, so cells of different
    sweeps with the same structure share a batch (one compilation on JAX); each sweep's
    dataset gets its own cells (as :func:`run_sweep` would write them).

    Args:
        jobs: the sweeps.
        workers, scheduler, runner, max_replicas, share, progress: as :func:`run_sweep`.
        on_batch: called as ``on_batch(spec, result)`` after each batch is written (the whole
            batch, all sweeps' cells).
    Returns:
        One summary per job (see :func:`run_sweep`); a shared batch's wall time is split
        between its sweeps by replicas, the planning equally (with several batches at once,
        the sweeps' wall times add up to more than the elapsed time).
    Raises:
        ExperimentError: as :func:`run_sweep`, before anything runs.
    """
    t0 = time.perf_counter()
    for job in jobs:
        if not isinstance(job, SweepJob) or not isinstance(job.exp, Experiment):
            raise ExperimentError("run_sweeps needs SweepJob(Experiment(...), out) items")
    if max_replicas < 1:
        raise ExperimentError(f"max_replicas = {max_replicas}: must be >= 1")
    if runner is None:
        runner = (
            DaskRunner(workers=workers, scheduler=scheduler)
            if workers is not None or scheduler is not None
            else LocalRunner()
        )
    states: list[_Job] = []
    try:
        for job in jobs:
            if progress is not None:
                progress.write(size_line(job.exp) + "\n")
                progress.flush()
            states.append(_Job(job, progress))
        bar = PlanProgress(progress, sum(len(st.todo) for st in states))
        planned, build_errors = plan_jobs(
            [(st.exp, _Planned(st.todo, bar), st.capacity) for st in states],
            max_replicas=max_replicas,
            share=share,
        )
        bar.close(len(planned))
        plan_s = time.perf_counter() - t0
        for st, errs in zip(states, build_errors, strict=True):
            st.errors.update(errs)
        owners = {spec.hash: own for spec, own in planned}
        total = len(planned)
        started = [0]

        def on_start(spec: BatchSpec) -> None:
            started[0] += 1
            for j in _jobs_of(owners[spec.hash]):
                states[j].bar.status = _describe(spec, started[0], total)
                states[j].bar.show(force=True)

        runner.on_start = on_start
        for spec, _ in planned:
            runner.submit(spec)
        for st in states:
            st.bar.status = f"{total} batch(es) submitted"
        if states:
            states[0].bar.show(force=True)
        ran = 0
        try:
            for spec, result, error in runner.results():
                own = owners[spec.hash]
                if error is not None:
                    if len(spec.cells) > 1:  # find the cell that raises: rerun them one by one
                        for one in spec.alone():
                            owners[one.hash] = {one.cells[0].key: own[one.cells[0].key]}
                            runner.submit(one)
                            total += 1
                    else:
                        for j in own[spec.cells[0].key]:
                            states[j].errors[spec.cells[0].key] = f"{type(error).__name__}: {error}"
                    continue
                ran += 1
                for j in _jobs_of(own):
                    states[j].write(spec, result, [k for k, js in own.items() if j in js])
                    states[j].bar.status = f"{ran}/{total} batches done"
                    states[j].bar.show()
                if on_batch is not None:
                    on_batch(spec, result)
        finally:
            for st in states:
                st.ds.write_errors(st.errors)
                st.ds.write_cells(st.exp, st.done, st.errors)
        for st in states:
            st.bar.close()
    finally:
        runner.close()
    wall = time.perf_counter() - t0
    if len(states) == 1:  # one sweep: its whole wall time (planning and writing included)
        return [states[0].summary(wall - states[0].wall_s)]
    return [st.summary(plan_s / len(states)) for st in states]


def _jobs_of(own: dict[str, list[int]]) -> list[int]:
    return sorted({j for js in own.values() for j in js})


class _Job:
    """One sweep's dataset and bookkeeping inside :func:`run_sweeps`."""

    def __init__(self, job: SweepJob, progress: TextIO | None) -> None:
        self.exp, self.out, self.capacity = job.exp, job.out, job.capacity
        self.ds = Dataset(job.out)
        self.ds.open_for(self.exp)
        self.done = self.ds.done_cells()
        cells = self.exp.cells()
        self.total = len(cells)
        self.skipped = self.n_done = sum(1 for c in cells if c.key in self.done)
        self.todo = [c for c in cells if c.key not in self.done]
        self.traces = {c.key for c in self.todo if self.exp.keeps_traces(c)}
        self.errors: dict[str, str] = {}
        self.bar = SweepProgress(progress, self.exp, self.total, self.skipped)
        self.batches = self.replicas = 0
        self.wall_s = 0.0

    def write(self, spec: BatchSpec, result: dict[str, Any], keys: list[str]) -> None:
        """Write this sweep's cells of a finished batch as its own part."""
        mine = spec.only(keys, [k for k in keys if k in self.traces])
        cells = {}
        for c in mine.cells:
            r = result["cells"][c.key]
            cells[c.key] = r if c.keep_traces else {**r, "positions": None, "alive": None}
        share = mine.replicas / max(1, spec.replicas)
        path = self.ds.write_batch(self.exp, {**result, "hash": mine.hash, "cells": cells})
        self.batches += 1
        self.replicas += mine.replicas
        self.wall_s += float(result.get("wall_s", 0.0)) * share
        for c in mine.cells:
            if c.key not in self.done:
                self.n_done += 1
            self.done[c.key] = path.stem
            self.errors.pop(c.key, None)
        self.bar.done = self.n_done

    def summary(self, plan_s: float) -> dict[str, Any]:
        return {
            "out": str(Path(self.out)),
            "experiment": self.exp.hash,
            "cells": self.total,
            "seeds": self.exp.seeds,
            "done": self.n_done,
            "skipped": self.skipped,
            "failed": self.errors,
            "batches": self.batches,
            "replicas": self.replicas,
            "wall_s": round(self.wall_s + plan_s, 3),
        }


__all__ = ["PlanProgress", "SweepJob", "SweepProgress", "run_sweep", "run_sweeps", "size_line"]

"""Recording: samples every Δt kept in memory or streamed to Parquet, and the chunk plan.

A *sample* (taken at the end of every ``record_every`` seconds) holds the true positions, the
alive mask, the chosen outputs/sensors and the metric values. In memory, the samples of a run
are stacked into arrays ``(T, B, N, ...)``. Streamed (``out=folder``), every chunk of samples is
appended to ``samples.parquet`` as one row group as soon as it is computed, and its metrics to
``metrics.parquet`` likewise (:mod:`.metric_file`), so memory stays bounded by the chunk size
whatever the duration. Every file is written under a temporary name and renamed when complete.

Files of a result folder:

* ``config.json`` — the fully resolved configuration (what was asked for: enough to repeat it);
* ``outcome.json`` — what the run came to: ``stats`` (messages, rounds, NaN/inf velocity goals,
  capacity re-allocations, wall time) and the neighbour capacity it grew to;
* ``samples.parquet`` — one row per (time, replica, device): ``time``, ``replica``, ``device``,
  ``alive``, ``x``, ``y``, ``z`` and one column per recorded value (vectors as ``name_x``,
  ``name_y``, ``name_z``; other shapes flattened as ``name[i]``, ``name[i,j]``, ...);
* ``metrics.parquet`` — one row per (time, replica): ``time``, ``replica`` and each metric;
* ``initial.parquet`` — the initial positions: ``replica``, ``device``, ``x``, ``y``, ``z``.

A run advances and records chunk by chunk; :func:`chunk_plan` sizes the chunks for every caller
(:meth:`~macroswarm.sim.Simulation.run`, progress, the live view). :mod:`.result` reads and
writes the folder as a whole.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .metric_file import FILE, MetricsFile, MetricSink, PartialParquet

# -- columns ----------------------------------------------------------------------------------


def columns_of(name: str, shape: tuple[int, ...]) -> list[str]:
    """Parquet column names of a recorded value of per-device shape ``shape``."""
    if shape == ():
        return [name]
    if shape == (3,):
        return [f"{name}_x", f"{name}_y", f"{name}_z"]
    return [f"{name}[{','.join(map(str, ix))}]" for ix in np.ndindex(*shape)]


def sample_columns(
    chunk: dict[str, Any], shapes: dict[str, tuple[int, ...]]
) -> dict[str, np.ndarray]:
    """The columns of ``samples.parquet`` for a chunk of ``S`` samples (time-major, then replica,
    then device): ``chunk`` holds ``times`` ``(S,)`` s, ``positions`` ``(S, B, N, 3)`` m,
    ``alive`` ``(S, B, N)`` and ``outputs`` name → ``(S, B, N, *shapes[name])``."""
    times = np.asarray(chunk["times"])
    pos = np.asarray(chunk["positions"])
    s, b, n = pos.shape[:3]
    cols: dict[str, np.ndarray] = {
        "time": np.repeat(times, b * n),
        "replica": np.tile(np.repeat(np.arange(b, dtype=np.int32), n), s),
        "device": np.tile(np.arange(n, dtype=np.int32), s * b),
        "alive": np.asarray(chunk["alive"]).reshape(-1),
        "x": pos[..., 0].reshape(-1),
        "y": pos[..., 1].reshape(-1),
        "z": pos[..., 2].reshape(-1),
    }
    for name, shape in shapes.items():
        v = np.asarray(chunk["outputs"][name]).reshape(s * b * n, -1)
        for j, c in enumerate(columns_of(name, shape)):
            cols[c] = v[:, j]
    return cols


CHUNKS = 20
"""Chunks per run, about (progress is reported after each; JAX compiles one scan per size)."""

CHUNK_BYTES = 4 * 2**20
"""A streamed run's chunk holds at most about this many bytes of samples (:func:`sample_bytes`),
so that its memory stays bounded whatever the duration."""

CHUNK_TICKS = 1000
"""A run reported on as it goes (:func:`macroswarm.experiments.runs.progress.run_with_progress`)
spans
at most this many ticks per chunk, so that the first report and the estimate come early."""


def sample_bytes(b: int, n: int, values: int) -> int:
    """Bytes one sample takes in a chunk: ``B·N·(48 + 8·values)``.

    Every device of every replica has 48 bytes (its position, ``alive``, and the ``time``,
    ``replica`` and ``device`` columns of ``samples.parquet``), and 8 more (float64) per number
    recorded for it: ``values`` is the count of numbers recorded per device (1 for a scalar,
    3 for a vector, ``∏ shape`` for an array).
    """
    return int(b) * int(n) * (48 + 8 * int(values))


def chunk_plan(
    samples: int,
    per_sample: int,
    streamed: bool = True,
    chunk: int | None = None,
    *,
    ticks_per_sample: int = 1,
    chunks: int | None = CHUNKS,
    max_ticks: int | None = None,
) -> int:
    """Samples per chunk of a run of ``samples`` samples: the one chunk planner of every run.

    ``chunk`` if given (at most ``samples``); else the largest size within every bound:

    * about ``samples / chunks`` (``chunks`` None: no bound by count);
    * ``CHUNK_BYTES // per_sample`` when ``streamed`` (``per_sample``: :func:`sample_bytes`;
      a run kept in memory holds every sample anyway);
    * ``max_ticks // ticks_per_sample`` when ``max_ticks`` is given;

    at least one sample, lowered to a divisor of ``samples`` when one lies within half of it
    (then every chunk has the same size and JAX compiles one scan). The plan depends on these
    arguments only, never on where a run's progress goes (a terminal or a log).
    """
    if samples <= 0:
        return 1
    if chunk is not None:
        return max(1, min(int(chunk), samples))
    target = samples if chunks is None else max(1, math.ceil(samples / chunks))
    if streamed:
        target = min(target, max(1, CHUNK_BYTES // max(1, per_sample)))
    if max_ticks is not None:
        target = min(target, max(1, max_ticks // max(1, ticks_per_sample)))
    for c in range(target, max(1, target // 2) - 1, -1):  # a divisor close below the target
        if samples % c == 0:
            return c
    return target


class Recorder:
    """Collects the samples of a run, chunk by chunk: in memory, or streamed to Parquet.

    Args:
        folder: stream ``samples.parquet`` and ``metrics.parquet`` there (bounded memory), or
            None to keep the samples and metrics in memory.
        shapes: recorded name → per-device shape.
        b, n: replicas and devices.
        metrics: the metric names (column order of ``metrics.parquet``).
        on_chunk: called with each chunk (the dict :meth:`add` takes, ``times`` included)
            once it is recorded; it may block (a live viewer's pause holds the run there).
    """

    def __init__(
        self,
        folder: Path | None,
        shapes: dict[str, tuple[int, ...]],
        b: int,
        n: int,
        metrics: Sequence[str] = (),
        on_chunk: Callable[[dict[str, Any]], None] | None = None,
    ) -> None:
        self.shapes, self.b, self.n = shapes, b, n
        self.folder = folder
        self.names = list(metrics)
        self.on_chunk = on_chunk
        self.sink = ParquetSink(folder, shapes) if folder is not None else None
        self.metric_sink = MetricSink(folder, self.names, b) if folder is not None else None
        self.kept: list[dict] = []
        self.metric_parts: list[dict] = []
        self.samples = 0

    def add(self, part: dict[str, Any]) -> None:
        """One chunk: ``times`` ``(S,)``, ``positions`` ``(S, B, N, 3)``, ``alive``,
        ``outputs`` and ``metrics`` (name → ``(S, B)``)."""
        self.samples += len(part["times"])
        if self.sink is not None and self.metric_sink is not None:
            self.sink.write(part)
            self.metric_sink.write(part["times"], part["metrics"])
        else:
            self.kept.append(part)
            self.metric_parts.append(part["metrics"])
        if self.on_chunk is not None:
            self.on_chunk(part)

    def close(self) -> None:
        if self.sink is not None and self.metric_sink is not None:
            self.sink.close()
            self.metric_sink.close()

    def abort(self) -> None:
        if self.sink is not None and self.metric_sink is not None:
            self.sink.abort()
            self.metric_sink.abort()

    def metrics(self) -> Mapping[str, np.ndarray]:
        """name → ``(T, B)``: arrays in memory, or the streamed file read lazily."""
        if self.folder is not None:
            return MetricsFile(self.folder / FILE, self.samples, self.b, self.names)
        b = self.b
        return {
            k: np.concatenate([np.asarray(p[k]).reshape(-1, b) for p in self.metric_parts])
            if self.metric_parts
            else np.zeros((0, b))
            for k in self.names
        }

    def in_memory(self) -> Samples | None:
        """The samples kept in memory (None when streamed)."""
        if self.sink is not None:
            return None
        b, n = self.b, self.n
        return Samples(
            positions=_cat([p["positions"] for p in self.kept], (0, b, n, 3)),
            alive=_cat([p["alive"] for p in self.kept], (0, b, n)),
            outputs={
                k: _cat([p["outputs"][k] for p in self.kept], (0, b, n) + s)
                for k, s in self.shapes.items()
            },
        )


def _cat(parts: list, empty_shape: tuple) -> np.ndarray:
    if not parts:
        return np.zeros(empty_shape)
    return np.concatenate([np.asarray(p) for p in parts])


class ParquetSink(PartialParquet):
    """Streams chunks of samples to ``folder/samples.parquet`` (one row group per chunk)."""

    def __init__(self, folder: Path, shapes: dict[str, tuple[int, ...]]) -> None:
        super().__init__(Path(folder) / "samples.parquet")
        self.folder = Path(folder)
        self.shapes = shapes
        self.rows = 0

    def write(self, chunk: dict[str, Any]) -> None:
        import pyarrow as pa

        table = pa.table(sample_columns(chunk, self.shapes))
        self.append(table)
        self.rows += table.num_rows

    def close(self) -> None:
        """Finish the file (no samples: still an empty file with the schema)."""
        self.finish(
            {
                "time": np.zeros(0),
                "replica": np.zeros(0, np.int32),
                "device": np.zeros(0, np.int32),
                "alive": np.zeros(0, bool),
                "x": np.zeros(0),
                "y": np.zeros(0),
                "z": np.zeros(0),
            }
        )


@dataclass(frozen=True)
class Samples:
    """The per-device samples of a run, in memory.

    Attributes:
        positions: ``(T, B, N, 3)`` true positions, m.
        alive: ``(T, B, N)`` devices not removed.
        outputs: name → ``(T, B, N, ...)`` the recorded values.
    """

    positions: np.ndarray
    alive: np.ndarray
    outputs: dict[str, np.ndarray]


__all__ = [
    "CHUNKS",
    "CHUNK_BYTES",
    "CHUNK_TICKS",
    "ParquetSink",
    "Recorder",
    "Samples",
    "chunk_plan",
    "columns_of",
    "sample_bytes",
    "sample_columns",
]

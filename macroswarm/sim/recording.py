"""Recording: samples every Δt kept in memory or streamed to Parquet, and the run's result.

A *sample* (taken at the end of every ``record_every`` seconds) holds the true positions, the
alive mask, the chosen outputs/sensors and the metric values. In memory, the samples of a run
are stacked into arrays ``(T, B, N, ...)``. Streamed (``out=folder``), every chunk of samples is
appended to ``samples.parquet`` as one row group as soon as it is computed, so memory stays
bounded by the chunk size; metrics (``(T, B)``, small) are kept in memory and written at the
end. Every file is written under a temporary name and renamed when complete.

Files of a result folder:

* ``config.json`` — the fully resolved configuration;
* ``samples.parquet`` — one row per (time, replica, device): ``time``, ``replica``, ``device``,
  ``alive``, ``x``, ``y``, ``z`` and one column per recorded value (vectors as ``name_x``,
  ``name_y``, ``name_z``; other shapes flattened as ``name[i]``, ``name[i,j]``, ...);
* ``metrics.parquet`` — one row per (time, replica): ``time``, ``replica`` and each metric;
* ``initial.parquet`` — the initial positions: ``replica``, ``device``, ``x``, ``y``, ``z``.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..files import atomic, write_json


@dataclass
class Frame:
    """What a metric function sees at a sample.

    Attributes:
        positions: ``(B, N, 3)`` true positions, m.
        velocity: ``(B, N, 3)`` applied velocities, m/s.
        alive: ``(B, N)`` devices not removed.
        outputs: the recorded values by name, ``(B, N, ...)``.
        env: the environment's state (see :mod:`.environment`), e.g. ``alarms_active``.
        time: the simulated time, s (a scalar).
    """

    positions: Any
    velocity: Any
    alive: Any
    outputs: dict[str, Any]
    env: dict[str, Any]
    time: Any


# -- columns ----------------------------------------------------------------------------------


def columns_of(name: str, shape: tuple[int, ...]) -> list[str]:
    """Parquet column names of a recorded value of per-device shape ``shape``."""
    if shape == ():
        return [name]
    if shape == (3,):
        return [f"{name}_x", f"{name}_y", f"{name}_z"]
    return [f"{name}[{','.join(map(str, ix))}]" for ix in np.ndindex(*shape)]


def _write_table(path: Path, cols: dict[str, np.ndarray]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    with atomic(path) as tmp:
        pq.write_table(pa.table({k: np.ascontiguousarray(v) for k, v in cols.items()}), tmp)


def _sample_columns(
    chunk: dict[str, Any], shapes: dict[str, tuple[int, ...]]
) -> dict[str, np.ndarray]:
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


class ParquetSink:
    """Streams chunks of samples to ``folder/samples.parquet`` (one row group per chunk)."""

    def __init__(self, folder: Path, shapes: dict[str, tuple[int, ...]]) -> None:
        self.folder = Path(folder)
        self.shapes = shapes
        self.path = self.folder / "samples.parquet"
        self.tmp = self.folder / "samples.parquet.partial"
        self.writer: Any = None
        self.rows = 0

    def write(self, chunk: dict[str, Any]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table(_sample_columns(chunk, self.shapes))
        if self.writer is None:
            self.writer = pq.ParquetWriter(self.tmp, table.schema)
        self.writer.write_table(table)
        self.rows += table.num_rows

    def close(self) -> None:
        if self.writer is None:  # no samples: still write an empty file with the schema
            import pyarrow as pa
            import pyarrow.parquet as pq

            empty = {
                "time": np.zeros(0),
                "replica": np.zeros(0, np.int32),
                "device": np.zeros(0, np.int32),
                "alive": np.zeros(0, bool),
                "x": np.zeros(0),
                "y": np.zeros(0),
                "z": np.zeros(0),
            }
            pq.write_table(pa.table(empty), self.tmp)
        else:
            self.writer.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()
        if self.tmp.exists():
            self.tmp.unlink()


# -- the result -----------------------------------------------------------------------------


@dataclass
class SimulationResult:
    """What :meth:`Simulation.run` returns.

    Attributes:
        times: ``(T,)`` sample times, s (the first is ``record_every``).
        metrics: name → ``(T, B)``.
        config: the fully resolved configuration (JSON-able).
        initial_positions: ``(B, N, 3)`` positions at time 0, m.
        stats: counters of the run (``sent`` / ``delivered`` messages per replica,
            ``rounds`` per replica, capacity re-allocations, wall time).
        folder: where the run was streamed to (None for an in-memory run).

    ``positions`` ``(T, B, N, 3)``, ``alive`` ``(T, B, N)`` and ``outputs[name]``
    ``(T, B, N, ...)`` are arrays; for a streamed run they are read from the folder's Parquet
    file on first access.
    """

    times: np.ndarray
    metrics: dict[str, np.ndarray]
    config: dict[str, Any]
    initial_positions: np.ndarray
    stats: dict[str, Any] = field(default_factory=dict)
    folder: Path | None = None
    _positions: np.ndarray | None = None
    _alive: np.ndarray | None = None
    _outputs: dict[str, np.ndarray] | None = None

    # lazily loaded arrays -------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        self._ensure()
        return self._positions  # type: ignore[return-value]

    @property
    def alive(self) -> np.ndarray:
        self._ensure()
        return self._alive  # type: ignore[return-value]

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        self._ensure()
        return self._outputs  # type: ignore[return-value]

    @property
    def shape(self) -> tuple[int, int]:
        """``(B, N)``."""
        return tuple(self.initial_positions.shape[:2])  # type: ignore[return-value]

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        rec = self.config.get("recording", {}).get("outputs", {})
        return {k: tuple(v["shape"]) for k, v in rec.items()}

    def _dtypes(self) -> dict[str, str]:
        rec = self.config.get("recording", {}).get("outputs", {})
        return {k: v["dtype"] for k, v in rec.items()}

    def _ensure(self) -> None:
        if self._positions is not None:
            return
        if self.folder is None:
            raise ValueError("this result holds no samples")
        import pyarrow.parquet as pq

        table = pq.read_table(self.folder / "samples.parquet")
        t = len(self.times)
        b, n = self.shape
        col = {name: table.column(name).to_numpy() for name in table.column_names}
        self._positions = np.stack([col["x"], col["y"], col["z"]], axis=-1).reshape(t, b, n, 3)
        self._alive = col["alive"].reshape(t, b, n)
        outs = {}
        dtypes = self._dtypes()
        for name, shape in self._shapes().items():
            parts = [col[c] for c in columns_of(name, shape)]
            v = np.stack(parts, axis=-1).reshape((t, b, n) + shape)
            outs[name] = v.astype(dtypes.get(name, v.dtype), copy=False)
        self._outputs = outs

    # files --------------------------------------------------------------------------------
    def save(self, folder: str | Path) -> Path:
        """Write the configuration, samples, metrics and initial positions to ``folder``.

        Every file goes to a temporary name first and is renamed when complete.
        Returns:
            The folder.
        """
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        if not os.access(folder, os.W_OK):
            raise ValueError(f"cannot write to {str(folder)!r}")
        if self.folder is not None and Path(self.folder).resolve() != folder.resolve():
            tmp = folder / "samples.parquet.partial"
            shutil.copyfile(Path(self.folder) / "samples.parquet", tmp)
            os.replace(tmp, folder / "samples.parquet")
        elif self.folder is None:
            chunk = {
                "times": self.times,
                "positions": self.positions,
                "alive": self.alive,
                "outputs": self.outputs,
            }
            _write_table(folder / "samples.parquet", _sample_columns(chunk, self._shapes()))
        write_side_files(folder, self)
        return folder

    @classmethod
    def load(cls, folder: str | Path) -> SimulationResult:
        """Read back a result folder written by :meth:`save` or a streamed run."""
        import pyarrow.parquet as pq

        folder = Path(folder)
        cfg_path = folder / "config.json"
        if not cfg_path.is_file():
            raise ValueError(f"{str(folder)!r} holds no config.json: not a simulation result")
        config = json.loads(cfg_path.read_text())
        init = pq.read_table(folder / "initial.parquet")
        b, n = config["replicas"], config["devices"]
        ini = np.stack([init.column(c).to_numpy() for c in "xyz"], axis=-1).reshape(b, n, 3)
        mt = pq.read_table(folder / "metrics.parquet")
        rec = config["recording"]
        times = (np.arange(1, rec["samples"] + 1) * rec["every_ticks"]) * config["dt"]
        metrics = {
            c: mt.column(c).to_numpy().reshape(len(times), b)
            for c in mt.column_names
            if c not in ("time", "replica")
        }
        return cls(times, metrics, config, ini, dict(config.get("stats", {})), folder)


def write_side_files(folder: Path, result: SimulationResult) -> None:
    """``metrics.parquet``, ``initial.parquet`` and ``config.json`` (written last)."""
    b, n = result.shape
    t = len(result.times)
    mcols: dict[str, np.ndarray] = {
        "time": np.repeat(result.times, b),
        "replica": np.tile(np.arange(b, dtype=np.int32), t),
    }
    for k, v in result.metrics.items():
        mcols[k] = np.asarray(v).reshape(-1)
    _write_table(folder / "metrics.parquet", mcols)
    ini = result.initial_positions
    _write_table(
        folder / "initial.parquet",
        {
            "replica": np.repeat(np.arange(b, dtype=np.int32), n),
            "device": np.tile(np.arange(n, dtype=np.int32), b),
            "x": ini[..., 0].reshape(-1),
            "y": ini[..., 1].reshape(-1),
            "z": ini[..., 2].reshape(-1),
        },
    )
    cfg = dict(result.config)
    cfg["stats"] = result.stats
    write_json(folder / "config.json", cfg)

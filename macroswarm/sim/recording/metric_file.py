"""``metrics.parquet``: written chunk by chunk while a run streams, read lazily afterwards.

The file has one row per (time, replica): ``time`` (s), ``replica`` and one column per metric,
time-major (the ``B`` rows of a sample time are consecutive). A streamed run appends one row
group per recorded chunk (:class:`MetricSink`), so the metrics of a run never sit in memory
whatever its duration; :class:`MetricsFile` is the result's view of such a file: a mapping
name → ``(T, B)`` that reads a column on first access, and :meth:`MetricsFile.last` reads the
last row group(s) only.
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

FILE = "metrics.parquet"


def metric_columns(
    times: np.ndarray, metrics: Mapping[str, Any], names: Sequence[str], b: int
) -> dict[str, np.ndarray]:
    """The columns of ``metrics.parquet`` for ``S`` samples.

    Args:
        times: ``(S,)`` sample times, s.
        metrics: name → ``(S, B)`` values (or anything that reshapes to it).
        names: the metrics to write, in column order.
        b: replicas B.
    """
    times = np.asarray(times, dtype=np.float64).reshape(-1)
    s = len(times)
    cols: dict[str, np.ndarray] = {
        "time": np.repeat(times, b),
        "replica": np.tile(np.arange(b, dtype=np.int32), s),
    }
    for k in names:
        cols[k] = np.ascontiguousarray(np.asarray(metrics[k]).reshape(-1))
    return cols


class PartialParquet:
    """A Parquet file written one row group at a time under ``NAME.partial`` and renamed into
    place by :meth:`finish` (or dropped by :meth:`abort`): never half-written."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.tmp = self.path.with_name(self.path.name + ".partial")
        self.writer: Any = None

    def append(self, table: Any) -> None:
        """Write the pyarrow ``table`` as the next row group (its schema fixes the file's)."""
        import pyarrow.parquet as pq

        if self.writer is None:
            self.writer = pq.ParquetWriter(self.tmp, table.schema)
        self.writer.write_table(table)

    def finish(self, empty: Mapping[str, np.ndarray]) -> None:
        """Close and rename into place; with no row group written, a file of the columns
        ``empty`` (zero rows) instead."""
        if self.writer is None:
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.table(dict(empty)), self.tmp)
        else:
            self.writer.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        """Drop the partial file."""
        if self.writer is not None:
            self.writer.close()
        if self.tmp.exists():
            self.tmp.unlink()


class MetricSink(PartialParquet):
    """Appends the metrics of each chunk to ``folder/metrics.parquet`` as one row group.

    The file is written as ``metrics.parquet.partial`` and renamed by :meth:`close`.

    Args:
        folder: the result folder.
        names: the metric names (column order).
        b: replicas B.
    """

    def __init__(self, folder: Path, names: Sequence[str], b: int) -> None:
        super().__init__(Path(folder) / FILE)
        self.names, self.b = list(names), int(b)

    def write(self, times: np.ndarray, metrics: Mapping[str, Any]) -> None:
        """One chunk: ``times`` ``(S,)`` s and ``metrics`` name → ``(S, B)``."""
        import pyarrow as pa

        self.append(pa.table(metric_columns(times, metrics, self.names, self.b)))

    def close(self) -> None:
        """Finish the file and rename it into place (no sample at all: the fixed columns)."""
        zeros = {k: np.zeros(0) for k in self.names}
        self.finish(metric_columns(np.zeros(0), zeros, self.names, 0))


class MetricsFile(Mapping[str, np.ndarray]):
    """The metrics of a result read from its ``metrics.parquet``: name → ``(T, B)``.

    A column is read on first access and kept; :meth:`last` reads only the row groups that
    hold the last sample (the last one of a streamed file).

    Args:
        path: the ``metrics.parquet`` file.
        t: samples T.
        b: replicas B.
        names: the metric columns (default: every column but ``time`` and ``replica``).
    """

    def __init__(self, path: Path, t: int, b: int, names: Sequence[str] | None = None) -> None:
        self.path, self.t, self.b = Path(path), int(t), int(b)
        if names is None:
            import pyarrow.parquet as pq

            names = [c for c in pq.read_schema(self.path).names if c not in ("time", "replica")]
        self.names = list(names)
        self._read: dict[str, np.ndarray] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        if name not in self.names:
            have = ", ".join(self.names) or "none"
            raise KeyError(f"no metric {name!r} in {str(self.path)!r}; it has: {have}")
        if name not in self._read:
            import pyarrow.parquet as pq

            col = pq.read_table(self.path, columns=[name]).column(0)
            self._read[name] = col.to_numpy().reshape(self.t, self.b)
        return self._read[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __len__(self) -> int:
        return len(self.names)

    def __repr__(self) -> str:
        return f"MetricsFile({str(self.path)!r}, T={self.t}, B={self.b}, names={self.names})"

    def last(self) -> dict[str, np.ndarray]:
        """name → ``(B,)``: the values at the last sample time (empty arrays when T = 0)."""
        import pyarrow.parquet as pq

        if self.t == 0 or not self.names:
            return {k: np.zeros(0) for k in self.names}
        f = pq.ParquetFile(self.path)
        groups: list[int] = []  # from the end until they hold the last sample's B rows
        rows, g = 0, f.num_row_groups - 1
        while g >= 0 and rows < self.b:
            groups.insert(0, g)
            rows += f.metadata.row_group(g).num_rows
            g -= 1
        table = f.read_row_groups(groups, columns=self.names)
        return {k: table.column(k).to_numpy()[-self.b :] for k in self.names}


def last_values(metrics: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """name → ``(B,)`` the last sample of each ``(T, B)`` metric; a :class:`MetricsFile`
    reads only its last row group (empty arrays for a metric without samples)."""
    if isinstance(metrics, MetricsFile):
        return metrics.last()
    out: dict[str, np.ndarray] = {}
    for k, v in metrics.items():
        a = np.asarray(v)
        out[k] = np.zeros(0) if a.size == 0 else np.atleast_1d(a[-1] if a.ndim >= 1 else a)
    return out


__all__ = ["FILE", "MetricSink", "MetricsFile", "last_values", "metric_columns"]

"""Series of the reproduction's datasets, as numpy, for the report's claims.

A :class:`Evidence` holds one table per study (the columns of a dataset's ``timeseries/``: cell,
seed, time, the grid's keys and the metrics), read from the study folders or given in memory
(tests). :meth:`Evidence.series` selects one cell by its grid values and returns its metric as
``(S, T)`` (seeds × sampled times).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


class MissingError(LookupError):
    """The run does not hold what a claim needs (a study, a metric or a cell)."""


@dataclass
class Series:
    """One cell's metric: ``times`` ``(T,)`` s, ``values`` ``(S, T)``, the cell's label and
    its ``seeds`` ``(S,)`` (None: not known)."""

    times: np.ndarray
    values: np.ndarray
    cell: str
    seeds: np.ndarray | None = None


def _columns(table: Any) -> dict[str, np.ndarray]:
    if isinstance(table, Mapping):
        return {k: np.asarray(v) for k, v in table.items()}
    return {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float | int | np.number) else str(v)


class Evidence:
    """The studies' time series.

    Args:
        tables: study name → a pyarrow Table or a dict of equal-length columns (``seed``,
            ``time``, the grid's keys, the metrics).

    :attr:`used` records every series a claim read (study, cell label) → ``(S,)`` seeds, so
    the report can write the per-cell tables behind each row.
    """

    NAMES = {"loss": "D", "noise": "P", "failure_fraction": "K"}

    def __init__(self, tables: Mapping[str, Any]) -> None:
        self.tables = {k: _columns(v) for k, v in tables.items()}
        self.used: list[tuple[str, str, Series]] = []

    def view(self, study: str, source: str, **where: Any) -> Evidence:
        """A copy whose ``study`` is the rows of ``source`` matching ``where`` (the other
        studies kept): an attribution variant read by the claims as if it were ``study``.

        Raises:
            MissingError: ``source`` absent, or none of its rows match.
        """
        cols = self.tables.get(source)
        if cols is None:
            raise MissingError(f"study {source} not in this run")
        m = np.ones(len(cols["time"]), bool)
        for k, v in where.items():
            if k not in cols:
                raise MissingError(f"{source} has no grid key {k}")
            c = cols[k]
            m &= (
                np.isclose(c.astype(float), float(v))
                if np.issubdtype(c.dtype, np.number)
                else (c == v)
            )
        if not m.any():
            raise MissingError(f"no cell of {source} matches {where}")
        out = Evidence({})
        out.tables = {**self.tables, study: {k: v[m] for k, v in cols.items()}}
        return out

    @classmethod
    def from_folder(cls, out: str | Path, names: list[str]) -> Evidence:
        """Read the studies ``names`` under ``out`` (absent or empty ones are left out)."""
        from ..sweeps.dataset import Dataset

        tables = {}
        for n in names:
            folder = Path(out) / n
            if (folder / "timeseries").is_dir() and any((folder / "timeseries").glob("*.parquet")):
                tables[n] = Dataset(folder).timeseries()
        return cls(tables)

    def has(self, study: str) -> bool:
        return study in self.tables

    def values_of(self, study: str, key: str) -> list[Any]:
        """The sorted distinct values of a grid key in a study (empty when absent)."""
        cols = self.tables.get(study)
        if cols is None or key not in cols:
            return []
        return sorted(set(cols[key].tolist()))

    def series(self, study: str, metric: str, **where: Any) -> Series:
        """The metric of the one cell of ``study`` whose grid values are ``where``.

        Raises:
            MissingError: no such study, metric or cell (the message names what is missing).
        """
        cols = self.tables.get(study)
        if cols is None:
            raise MissingError(f"study {study} not in this run")
        if metric not in cols:
            raise MissingError(f"metric {metric} not recorded in {study}")
        m = np.ones(len(cols["time"]), bool)
        for k, v in where.items():
            if k not in cols:
                raise MissingError(f"{study} has no grid key {k}")
            c = cols[k]
            m &= (
                np.isclose(c.astype(float), float(v))
                if np.issubdtype(c.dtype, np.number)
                else (c == v)
            )
        label = ", ".join(f"{self.NAMES.get(k, k)} = {_fmt(v)}" for k, v in where.items())
        if not m.any():
            raise MissingError(f"cell {label or '(defaults)'} not in this run of {study}")
        seeds, times = cols["seed"][m], cols["time"][m].astype(float)
        if "cell" in cols and len(set(cols["cell"][m].tolist())) > 1:
            raise MissingError(f"{study}: {label} matches several cells; name every grid key")
        us, ut = np.unique(seeds), np.unique(times)
        grid = np.full((len(us), len(ut)), np.nan)
        grid[np.searchsorted(us, seeds), np.searchsorted(ut, times)] = cols[metric][m].astype(float)
        out = Series(ut, grid, label, us)
        self.used.append((study, metric, out))
        return out


def steady(s: Series, until: float | None = None, fraction: float = 0.25) -> np.ndarray:
    """``(S,)`` per seed: the mean over the last ``fraction`` of the run (of ``[0, until]``)."""
    end = s.times[-1] if until is None else until
    w = (s.times >= end * (1 - fraction)) & (s.times <= end)
    if not w.any():
        w = s.times <= end
    return np.nanmean(s.values[:, w], axis=1)


def settle_time(s: Series, tol: float, after: float = 0.0) -> np.ndarray:
    """``(S,)`` per seed: the first time ≥ ``after`` from which on the values stay ≤ ``tol``,
    minus ``after`` (s); inf when they never settle."""
    out = np.full(len(s.values), np.inf)
    w = s.times >= after
    t, v = s.times[w], s.values[:, w]
    for i, row in enumerate(v):  # per seed (a handful), not per device
        bad = np.nonzero(~(row <= tol))[0]
        if len(bad) == 0:
            out[i] = t[0] - after if len(t) else np.inf
        elif bad[-1] + 1 < len(t):
            out[i] = t[bad[-1] + 1] - after
    return out


__all__ = ["Evidence", "MissingError", "Series", "settle_time", "steady"]

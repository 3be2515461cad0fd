"""Aggregation over seeds: mean, standard deviation and a 95 % confidence interval.

The interval is Student's: mean ± t₀.₉₇₅(n − 1) · s / √n over the n seeds of a group (none for
n = 1). Groups are the distinct values of the ``by`` columns (default: the grid's keys), per
sampled time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from .dataset import Dataset, DatasetError

# t quantiles 0.975 for 1..30 degrees of freedom (beyond: the normal 1.96)
_T975 = (
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
)


def t975(dof: int) -> float:
    """Student's t 0.975 quantile for ``dof`` degrees of freedom (NaN for 0)."""
    if dof < 1:
        return math.nan
    return _T975[dof - 1] if dof <= len(_T975) else 1.96


def summarise(
    ds: Dataset | Any, metric: str, by: Sequence[str] | None = None
) -> list[dict[str, Any]]:
    """Per group of ``by`` values: the time series of the metric over seeds.

    Args:
        ds: a :class:`Dataset` (or its folder).
        metric: a metric column of ``timeseries/``.
        by: grouping columns (default: the grid's keys).
    Returns:
        One dict per group, sorted by the ``by`` values: the ``by`` values, ``times``
        ``(T,)``, ``mean``, ``std``, ``lo``, ``hi`` (the mean's 95 % Student interval), ``min``,
        ``max`` (over the seeds) ``(T,)`` and ``n`` (seeds).
    """
    ds = ds if isinstance(ds, Dataset) else Dataset(ds)
    table = ds.timeseries()
    meta = ds.read_meta()
    by = list(meta["spec"]["keys"] if by is None else by)
    names = table.column_names
    missing = [c for c in [metric, *by] if c not in names]
    if missing:
        metrics = [c for c in names if c not in ("cell", "seed", "time", *meta["spec"]["keys"])]
        raise DatasetError(
            f"unknown column(s) {', '.join(missing)}; metrics: {', '.join(metrics)}; grid keys: "
            f"{', '.join(meta['spec']['keys']) or '(none)'}"
        )
    cols = {
        c: table.column(c).to_numpy(zero_copy_only=False) for c in ["seed", "time", metric, *by]
    }
    keys = (
        list(zip(*[cols[c].tolist() for c in by], strict=True)) if by else [()] * len(cols["time"])
    )
    groups: dict[tuple, list[int]] = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    out = []
    # groups in the order of their values (not of the rows: batches may finish in any order)
    for k, rows in sorted(groups.items(), key=lambda kv: [(v is None, v) for v in kv[0]]):
        rows_a = np.asarray(rows)
        times = np.unique(cols["time"][rows_a])
        seeds = np.unique(cols["seed"][rows_a])
        grid = np.full((len(seeds), len(times)), np.nan)
        si = np.searchsorted(seeds, cols["seed"][rows_a])
        ti = np.searchsorted(times, cols["time"][rows_a])
        grid[si, ti] = cols[metric][rows_a].astype(float)
        n = np.isfinite(grid).sum(axis=0)
        mean = np.nanmean(grid, axis=0)
        std = np.nanstd(grid, axis=0, ddof=1) if len(seeds) > 1 else np.zeros(len(times))
        half = np.array([t975(int(m) - 1) for m in n]) * std / np.sqrt(np.maximum(n, 1))
        out.append(
            {
                **dict(zip(by, k, strict=True)),
                "times": times,
                "mean": mean,
                "std": std,
                "lo": mean - half,
                "hi": mean + half,
                "min": np.nanmin(grid, axis=0),
                "max": np.nanmax(grid, axis=0),
                "n": int(len(seeds)),
            }
        )
    return out


def final(ds: Dataset | Any, metric: str, by: Sequence[str] | None = None) -> list[dict]:
    """Per group: the metric at the last sampled time (mean, std, lo, hi, n over seeds)."""
    rows = summarise(ds, metric, by)
    return [
        {
            **{k: v for k, v in r.items() if k not in ("times", "mean", "std", "lo", "hi")},
            "time": float(r["times"][-1]),
            "mean": float(r["mean"][-1]),
            "std": float(r["std"][-1]),
            "lo": float(r["lo"][-1]),
            "hi": float(r["hi"][-1]),
        }
        for r in rows
    ]


__all__ = ["final", "summarise", "t975"]

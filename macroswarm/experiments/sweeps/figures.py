"""Figures of an experiment's dataset, in the paper's style (matplotlib, PNG and SVG).

* :func:`plot_timeseries` — a metric over time, mean ± std over seeds, one line per value of a
  parameter (the other grid keys fixed at their first value, named in the title);
* :func:`plot_heatmap` — the final value of a metric over two parameters (e.g. D × P);
* :func:`plot_trajectories` — the kept trajectories of one cell and seed, alpha growing with
  time, one colour per device id (the paper's "pattern formation under ideal conditions");
* :func:`plot_choices` — a consensus metric (distinct choices) over time, one step line per
  seed;
* :func:`write_figures` — all of them for a dataset, as ``NAME.png`` and ``NAME.svg``.

Every figure has axis labels with units, a legend (or a colour bar) and a title naming the
cell(s). The functions return the ``matplotlib.figure.Figure`` (closed by the caller or by
:func:`save`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...files import atomic
from .aggregate import final, summarise
from .dataset import Dataset, DatasetError

UNITS = {
    "in_slot": "fraction",
    "slot_error": "m",
    "lost": "drones",
    "arm_angle": "°",
    "error": "drones",
    "alpha": "°",
    "delta": "m",
    "v": "m",
    "rho": "m",
    "order": "0..1",
    "spread": "m",
    "nearest": "m",
    "min_distance": "m",
    "speed": "m/s",
    "choices": "choices",
    "leader_won": "0/1",
    "intra_team": "m",
    "in_danger": "devices",
    "healed": "alarms",
    "radius": "m",
    "line_error": "m",
}
"""Units of the metrics the scenarios and :mod:`macroswarm.metrics.paper` record."""

PARAM_UNITS = {
    "loss": "D",
    "noise": "P, m",
    "failure_fraction": "K",
    "radius": "m",
    "max_speed": "m/s",
    "spacing": "m",
    "opening": "°",
    "failure_at": "s",
}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def metric_label(metric: str) -> str:
    """``metric (unit)``."""
    u = UNITS.get(metric)
    return f"{metric} ({u})" if u else metric


def param_label(key: str) -> str:
    """``key (unit)``."""
    u = PARAM_UNITS.get(key)
    return f"{key} ({u})" if u else key


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _ds(ds: Dataset | str | Path) -> Dataset:
    return ds if isinstance(ds, Dataset) else Dataset(ds)


def _keys(ds: Dataset) -> list[str]:
    return list(ds.read_meta()["spec"]["keys"])


def _name(ds: Dataset) -> str:
    return str(ds.read_meta()["definition"].get("name") or ds.folder.name)


def plot_timeseries(
    ds: Dataset | str | Path,
    metric: str,
    hue: str | None = None,
    fixed: dict[str, Any] | None = None,
) -> Any:
    """A metric over time: mean ± std over seeds, one line per value of ``hue``.

    Args:
        ds: the dataset.
        metric: a recorded metric.
        hue: the parameter whose values get one line each (default: the first grid key; no
            key: one line).
        fixed: values of the other grid keys (default: each one's first value in the data).
    """
    plt = _plt()
    ds = _ds(ds)
    keys = _keys(ds)
    if hue is not None and hue not in keys:
        raise DatasetError(f"--hue {hue!r} is not a grid key; grid keys: {', '.join(keys)}")
    hue = hue if hue is not None else (keys[0] if keys else None)
    rows = summarise(ds, metric, keys)
    fixed = dict(fixed or {})
    for k in keys:
        if k != hue and k not in fixed:
            fixed[k] = rows[0][k]
    rows = [r for r in rows if all(r[k] == v for k, v in fixed.items())]
    rows.sort(key=lambda r: r[hue] if hue else 0)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    cmap = plt.get_cmap("viridis")
    for i, r in enumerate(rows):
        colour = cmap(i / max(1, len(rows) - 1))
        label = f"{hue} = {_fmt(r[hue])}" if hue else "all cells"
        ax.plot(r["times"], r["mean"], color=colour, label=label, lw=1.5)
        ax.fill_between(r["times"], *std_band(r), color=colour, alpha=0.2, lw=0)
    ax.set_xlabel("time (s)")
    ax.set_ylabel(metric_label(metric))
    where = ", ".join(f"{k} = {_fmt(v)}" for k, v in fixed.items())
    n = rows[0]["n"] if rows else 0
    ax.set_title(
        f"{_name(ds)}: {metric}"
        + (f" ({where})" if where else "")
        + f", mean ± std over {n} seeds (within their range)",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def std_band(row: dict[str, Any]) -> tuple[Any, Any]:
    """The band of a :func:`~.aggregate.summarise` row: mean ± std, kept within the seeds'
    smallest and largest values (a distance's band does not go below 0 where the seeds never
    do, nor a fraction's above 1)."""
    lower = np.maximum(row["mean"] - row["std"], row["min"])
    upper = np.minimum(row["mean"] + row["std"], row["max"])
    return lower, upper


def label_colour(rgba: Any) -> str:
    """Black or white text, whichever reads on a cell of colour ``rgba`` (relative luminance
    above or below 0.4: white on magma's dark end, black on its pale yellow)."""
    r, g, b = (float(c) for c in rgba[:3])
    return "k" if 0.2126 * r + 0.7152 * g + 0.0722 * b > 0.4 else "w"


def plot_heatmap(
    ds: Dataset | str | Path, metric: str, x: str, y: str, fixed: dict[str, Any] | None = None
) -> Any:
    """The final value of ``metric`` (mean over seeds) over the grid keys ``x`` × ``y``."""
    plt = _plt()
    ds = _ds(ds)
    keys = _keys(ds)
    for k in (x, y):
        if k not in keys:
            raise DatasetError(f"{k!r} is not a grid key; grid keys: {', '.join(keys)}")
    rows = final(ds, metric, keys)
    fixed = dict(fixed or {})
    for k in keys:
        if k not in (x, y) and k not in fixed:
            fixed[k] = rows[0][k]
    rows = [r for r in rows if all(r[k] == v for k, v in fixed.items())]
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    z = np.full((len(ys), len(xs)), np.nan)
    for r in rows:
        z[ys.index(r[y]), xs.index(r[x])] = r["mean"]
    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    im = ax.imshow(z, origin="lower", aspect="auto", cmap="magma")
    ax.set_xticks(range(len(xs)), [_fmt(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_fmt(v) for v in ys])
    for (i, j), v in np.ndenumerate(z):
        if np.isfinite(v):
            colour = label_colour(im.cmap(im.norm(v)))
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=7, color=colour)
    ax.set_xlabel(param_label(x))
    ax.set_ylabel(param_label(y))
    bar = fig.colorbar(im, ax=ax)
    bar.set_label(f"final {metric_label(metric)}")
    where = ", ".join(f"{k} = {_fmt(v)}" for k, v in fixed.items())
    t = rows[0]["time"] if rows else 0
    ax.set_title(
        f"{_name(ds)}: {metric} at t = {t:g} s over {x} × {y}" + (f" ({where})" if where else ""),
        fontsize=9,
    )
    fig.tight_layout()
    return fig


def plot_trajectories(
    ds: Dataset | str | Path, cell: str | None = None, seed: int | None = None
) -> Any:
    """The kept trajectories of a cell (default: the first kept) and seed (default: first),
    drawn by :func:`macroswarm.viz.picture.trace_figure` (the runs' own picture): paths whose
    opacity grows with time, start and end marks, colour by device id, a legend."""
    from ...viz.picture import trace_figure

    ds = _ds(ds)
    folder = ds.folder / "traces"
    kept = sorted(p.stem for p in folder.glob("[!.]*.parquet")) if folder.is_dir() else []
    if not kept:
        raise DatasetError(f"{str(ds.folder)!r} kept no trajectories (run with --keep-traces)")
    cell = cell or kept[0]
    t = ds.trace(cell)
    c = {k: t.column(k).to_numpy() for k in ("seed", "time", "device", "alive", "x", "y")}
    seed = int(c["seed"][0]) if seed is None else seed
    m = c["seed"] == seed
    if not (m & c["alive"]).any():
        raise DatasetError(f"cell {cell} has no trajectory for seed {seed}")
    times = np.unique(c["time"][m])
    n = int(c["device"][m].max()) + 1
    ti = np.searchsorted(times, c["time"][m])
    dev = c["device"][m]
    positions = np.zeros((len(times), n, 3))
    alive = np.zeros((len(times), n), dtype=bool)
    positions[ti, dev, 0] = c["x"][m]
    positions[ti, dev, 1] = c["y"][m]
    alive[ti, dev] = c["alive"][m]
    label = ""
    meta = t.schema.metadata or {}
    if b"macroswarm" in meta:
        import json

        label = json.loads(meta[b"macroswarm"]).get("label", "")
    return trace_figure(
        positions, alive=alive, times=times, title=f"{_name(ds)}: {label or cell}, seed {seed}"
    )


def plot_choices(ds: Dataset | str | Path, metric: str = "choices", cell: str | None = None) -> Any:
    """A consensus metric (distinct choices) over time for one cell, one step line per seed.

    ``cell``: a cell key; default the experiment's first grid cell that has results.
    """
    plt = _plt()
    ds = _ds(ds)
    table = ds.timeseries()
    if metric not in table.column_names:
        raise DatasetError(f"no metric {metric!r} in the dataset")
    cells = table.column("cell").to_numpy(zero_copy_only=False)
    if cell is None:  # the grid's order (cells.parquet), not the keys' (hashes)
        have = set(cells.tolist())
        grid = ds.cells().column("cell").to_pylist()
        cell = next((str(c) for c in grid if c in have), str(cells[0]))
    m = cells == cell
    seeds = table.column("seed").to_numpy()[m]
    times = table.column("time").to_numpy()[m]
    vals = table.column(metric).to_numpy()[m]
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, s in enumerate(np.unique(seeds)):
        k = seeds == s
        ax.step(
            times[k],
            vals[k],
            where="post",
            lw=1,
            alpha=0.7,
            label="one line per seed" if i == 0 else None,
        )
    ax.set_xlabel("time (s)")
    ax.set_ylabel(metric_label(metric))
    label = _cell_label(ds, cell)
    ax.set_title(f"{_name(ds)}: {metric} over time ({label})", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _cell_label(ds: Dataset, cell: str) -> str:
    keys = _keys(ds)
    cells = ds.cells()
    ck = cells.column("cell").to_pylist()
    if cell not in ck:
        return cell
    i = ck.index(cell)
    return ", ".join(f"{k} = {_fmt(cells.column(k)[i].as_py())}" for k in keys) or "defaults"


def save(fig: Any, base: str | Path) -> list[str]:
    """Write ``base.png`` and ``base.svg`` (atomically) and close the figure."""
    plt = _plt()
    out = []
    for ext in ("png", "svg"):
        path = Path(f"{base}.{ext}")
        with atomic(path) as tmp:
            fig.savefig(tmp, format=ext, dpi=150)
        out.append(str(path))
    plt.close(fig)
    return out


def write_figures(
    ds: Dataset | str | Path,
    out: str | Path | None = None,
    *,
    metrics: Sequence[str] | None = None,
    x: str | None = None,
    hue: str | None = None,
) -> list[str]:
    """Every figure of a dataset into ``out`` (default ``DATASET/figures``): per metric a time
    series (one line per ``hue`` value) and, with two grid keys or more, a heat map over ``x``
    and the next key; the trajectories kept; returns the files written."""
    ds = _ds(ds)
    ds.read_meta()  # a folder that is not a dataset: say so first
    folder = Path(out) if out is not None else ds.folder / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    table = ds.timeseries()
    keys = _keys(ds)
    names = [c for c in table.column_names if c not in ("cell", "seed", "time", *keys)]
    for m in metrics or ():
        if m not in names:
            raise DatasetError(f"--metric {m!r}: not in the dataset; metrics: {', '.join(names)}")
    if x is not None and x not in keys:
        raise DatasetError(f"--x {x!r} is not a grid key; grid keys: {', '.join(keys) or '-'}")
    files: list[str] = []
    for m in metrics or names:
        files += save(plot_timeseries(ds, m, hue=hue), folder / f"timeseries-{m}")
        if len(keys) >= 2:
            xk = x or keys[0]
            yk = next(k for k in keys if k != xk)
            files += save(plot_heatmap(ds, m, xk, yk), folder / f"heatmap-{m}-{xk}-{yk}")
    if (ds.folder / "traces").is_dir():
        for p in sorted((ds.folder / "traces").glob("[!.]*.parquet")):
            files += save(plot_trajectories(ds, p.stem), folder / f"trajectories-{p.stem}")
    return files


__all__ = [
    "plot_choices",
    "plot_heatmap",
    "plot_timeseries",
    "plot_trajectories",
    "save",
    "write_figures",
]

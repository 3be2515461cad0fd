"""The figures of a reproduction, the paper's figure types, from the studies' datasets.

The paper's metrics (Sect. 6.1; recorded by the scenarios, :mod:`macroswarm.metrics.paper`):
the shape metric of a family (V ``alpha`` α(t) °, separation ``delta`` δ(t) m, line ``v_bar``
v̄(t) m, circle ``rho_bar`` ρ̄(t) m) and the error count ``errors`` (followers farther than ε
from their perfect-communication slot; V, line, circle). Written as
``OUT/figures/<stem>.png|svg``; a study, a cell or a metric missing from the run (``--tiny``,
``--quick``) leaves its figure or panel out.

Per D × P study (``{family}-dp``, the middle shape value):

- ``-metric``: the shape metric over time, three panels: per D (P = 0), per P (D = 0), per
  D + P (the cells with both, beside the ideal one) — the paper's Figs. "depth-message-loss",
  "depth-perception", "depth-both";
- ``-error``: the error count over time, the same three panels (Figs. "depth-errors-*");
- ``-heatmap``: the final ``error_fraction`` (separation: δ) over D × P;
- ``-shapes``: per shape value (ideal): the shape metric (and the error count);

``trajectories-ideal|noise|both``: one grid, a row per family (V, separation, line, circle), a
column per shape value, of the kept trajectories of that condition (the paper's Fig.
"pattern-eval" and its P = 10 and D = 0.7, P = 10 versions; an empty panel where the run kept
none). Per failure study (``-k``): the error count (separation: δ) over time per K, T_k marked;
K × D (``-kd``): a panel per K, a line per D; sizes: the shape metric and the error count per
size; attribution (``attr-*``): ``error_fraction`` over time per variant, a panel per (D, P)
cell. Consensus: the distinct choices over time per seed at D = 0, 0.1 and the largest D
(``consensus-choices``, ``-choices-0.1``, ``-choices-lossy``), the fraction on the leader's
choice per D (``consensus-leader``) and the kept trajectories (``consensus-traces``). Rescue
(``rescue-panels``): one row per condition of ``rescue``, ``rescue-p`` and ``rescue-dp``
(ideal, D alone, P alone, D + P), columns intra-team distance, minimum distance and nodes in
danger (the paper's Fig. "results").
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ...sweeps.dataset import Dataset, DatasetError
from ...sweeps.figures import _plt, plot_choices, plot_heatmap, plot_trajectories, save, std_band
from .studies import Study

SHAPE_METRIC = {"v": "alpha", "separation": "delta", "line": "v_bar", "circle": "rho_bar"}
"""The paper's shape metric of each family (Sect. 6.1: α, δ, v̄, ρ̄)."""
ERRORS = "errors"
"""The paper's error count (V, line, circle)."""
UNIT = {
    "alpha": "°",
    "delta": "m",
    "v_bar": "m",
    "rho_bar": "m",
    "errors": "drones",
    "error_fraction": "0..1",
    "intra_team_distance": "m",
    "min_distance": "m",
    "danger_nodes": "alarms",
    "on_leader": "0..1",
    "options": "choices",
}
"""The unit of each plotted metric (axis labels)."""
FAMILIES = ("v", "separation", "line", "circle")
"""The rows of the trajectory grids."""
TRACE_CONDITIONS = {"ideal": "ideal", "noise": "with P", "both": "with D + P"}
"""The trajectory grids: stem suffix → title (the kept traces of each D × P study: ideal, the
largest P, the largest D with the largest P)."""


def _png(files: list[str]) -> str:
    return next(f for f in files if f.endswith(".png"))


def _label(metric: str) -> str:
    return f"{metric} ({UNIT[metric]})" if metric in UNIT else metric


def _fmt(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _cells(ds: Dataset) -> list[dict[str, Any]]:
    """The dataset's cells: ``cell`` (its key) and its grid values."""
    t = ds.cells()
    cols = {c: t.column(c).to_pylist() for c in t.column_names}
    return [{c: cols[c][i] for c in cols} for i in range(t.num_rows)]


def _has(ds: Dataset, metric: str) -> bool:
    try:
        return metric in ds.timeseries().column_names
    except DatasetError:
        return False


def _rows(ds: Dataset, metric: str) -> list[dict[str, Any]]:
    """:func:`~macroswarm.experiments.sweeps.aggregate.summarise` by every grid key (none where
    the metric is missing)."""
    from ...sweeps.aggregate import summarise

    if not _has(ds, metric):
        return []
    return summarise(ds, metric, list(ds.read_meta()["spec"]["keys"]))


def _lines(ax: Any, rows: list[dict[str, Any]], label: Callable[[dict], str]) -> None:
    """One line per row (mean over seeds) with its ± std band (within the seeds' range)."""
    plt = _plt()
    cmap = plt.get_cmap("viridis")
    for i, r in enumerate(rows):
        colour = cmap(i / max(1, len(rows) - 1))
        ax.plot(r["times"], r["mean"], color=colour, label=label(r), lw=1.4)
        ax.fill_between(r["times"], *std_band(r), color=colour, alpha=0.2, lw=0)


PANELS_PER_ROW = 4
"""The most panels a figure puts side by side before starting another row."""


def _panels(
    title: str,
    metric: str,
    panels: list[tuple[str, list[dict[str, Any]], Callable[[dict], str]]],
    vline: float | None = None,
) -> Any:
    """A figure of ``panels`` (title, rows, label) side by side, :data:`PANELS_PER_ROW` to a
    row; None when every one is empty."""
    panels = [p for p in panels if p[1]]
    if not panels:
        return None
    plt = _plt()
    cols = min(len(panels), PANELS_PER_ROW)
    nrows = -(-len(panels) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.6 * cols, 3.6 * nrows), squeeze=False)
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    for ax, (sub, rows, label) in zip(axes.flat, panels, strict=False):
        _lines(ax, rows, label)
        if vline is not None:
            ax.axvline(vline, color="k", lw=0.8, ls="--")
        ax.set_title(sub, fontsize=9)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(_label(metric))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    n = panels[0][1][0]["n"]
    fig.suptitle(f"{title}: mean ± std over {n} seed(s) (within their range)", fontsize=9)
    fig.tight_layout()
    return fig


def _dlabel(r: dict) -> str:
    return f"D = {r['loss']:g}"


def _plabel(r: dict) -> str:
    return f"P = {r['noise']:g}"


def _dplabel(r: dict) -> str:
    return f"D = {r['loss']:g}, P = {r['noise']:g}"


def _by_condition(rows: list[dict], key: str | None, value: Any) -> list[tuple[str, list, Any]]:
    """The three panels of a D × P metric at ``key = value``: per D (P = 0), per P (D = 0),
    per D + P (ideal and the cells with both)."""
    at = [r for r in rows if key is None or r[key] == value]
    by_d = sorted((r for r in at if r["noise"] == 0.0), key=lambda r: r["loss"])
    by_p = sorted((r for r in at if r["loss"] == 0.0), key=lambda r: r["noise"])
    both = sorted(
        (r for r in at if (r["loss"] > 0) == (r["noise"] > 0)),
        key=lambda r: (r["loss"], r["noise"]),
    )
    return [
        ("per D (P = 0)", by_d if len(by_d) > 1 else [], _dlabel),
        ("per P (D = 0)", by_p if len(by_p) > 1 else [], _plabel),
        ("per D + P", both if len(both) > 1 else [], _dplabel),
    ]


def _save(out: dict[str, str], fig: Any, folder: Path, stem: str) -> None:
    if fig is not None:
        out[stem] = _png(save(fig, folder / stem))


def _value(st: Study) -> Any:
    """The shape value the study's claims read (``claim_value``; else the middle one)."""
    vals = st.settings["values"]
    return st.settings.get("claim_value", vals[len(vals) // 2])


def _dp(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    key, mid = st.shape_key, _value(st)
    shape_m = SHAPE_METRIC[st.family]
    out: dict[str, str] = {}
    where = f"{st.name}, {key} = {_fmt(mid)}"
    fig = _panels(f"{where}: {shape_m}", shape_m, _by_condition(_rows(ds, shape_m), key, mid))
    _save(out, fig, folder, f"{st.name}-metric")
    err = _rows(ds, ERRORS)  # none for the separation: no slots, its δ is its error
    if err:
        fig = _panels(f"{where}: {ERRORS}", ERRORS, _by_condition(err, key, mid))
        _save(out, fig, folder, f"{st.name}-error")
    heat = "error_fraction" if _has(ds, "error_fraction") else shape_m
    if _has(ds, heat):
        _save(
            out, plot_heatmap(ds, heat, "loss", "noise", {key: mid}), folder, f"{st.name}-heatmap"
        )
    ideal = [r for r in _rows(ds, shape_m) if r["loss"] == 0.0 and r["noise"] == 0.0]
    ideal_e = [r for r in err if r["loss"] == 0.0 and r["noise"] == 0.0]
    shapes = [(shape_m, ideal), (ERRORS, ideal_e)]
    shapes = [(m, sorted(rows, key=lambda r: r[key])) for m, rows in shapes if rows]
    if shapes:
        plt = _plt()
        fig, axes = plt.subplots(1, len(shapes), figsize=(4.8 * len(shapes), 3.6), squeeze=False)
        for ax, (m, rows) in zip(axes[0], shapes, strict=True):
            _lines(ax, rows, lambda r: f"{key} = {_fmt(r[key])}")
            ax.set(xlabel="time (s)", ylabel=_label(m))
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle(f"{st.name}: per shape value, ideal (D = P = 0)", fontsize=9)
        fig.tight_layout()
        _save(out, fig, folder, f"{st.name}-shapes")
    return out


def _k(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    key, mid = st.shape_key, _value(st)
    m = ERRORS if _has(ds, ERRORS) else SHAPE_METRIC[st.family]
    rows = sorted((r for r in _rows(ds, m) if r[key] == mid), key=lambda r: r["failure_fraction"])
    t_k = st.settings.get("failure_at")
    if st.kind == "k":
        panels = [("per K", rows, lambda r: f"K = {r['failure_fraction']:g}")]
    else:  # kd: a panel per K, a line per D (P = 0)
        ks = sorted({r["failure_fraction"] for r in rows})
        panels = [
            (f"K = {k:g}", sorted((r for r in rows if r["failure_fraction"] == k),
                                  key=lambda r: r["loss"]), _dlabel)
            for k in ks
        ]  # fmt: skip
    out: dict[str, str] = {}
    title = f"{st.name}, {key} = {_fmt(mid)}: {m} (T_k = {t_k:g} s dashed)"
    _save(out, _panels(title, m, panels, vline=t_k), folder, f"{st.name}-error")
    return out


def _sizes(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    fam = st.settings.get("shape", "v")
    panels = []
    for m in (SHAPE_METRIC.get(fam, "alpha"), ERRORS):
        rows = sorted(_rows(ds, m), key=lambda r: r["size"])
        if rows:
            panels.append((m, rows))
    if not panels:
        return {}
    plt = _plt()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.8 * len(panels), 3.6), squeeze=False)
    for ax, (m, rows) in zip(axes[0], panels, strict=True):
        _lines(ax, rows, lambda r: f"{r['size']} × {r['size']}")
        ax.set(xlabel="time (s)", ylabel=_label(m))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{st.name}: per lattice size, ideal", fontsize=9)
    fig.tight_layout()
    return {st.name: _png(save(fig, folder / st.name))}


def _variant_of(row: dict[str, Any], variants: dict[str, dict[str, Any]]) -> str:
    """The attribution variant whose parameters a cell's row carries (``?`` if none)."""
    for name, params in variants.items():
        if all(k in row and row[k] == v for k, v in params.items()):
            return name
    return "?"


ATTR_METRIC = ("error_fraction", "delta", "on_leader", "intra_team_distance")
"""What an attribution figure plots: the first of these its study records (V / line / circle,
separation, consensus, rescue)."""


def _attr(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    """``error_fraction`` (separation δ, consensus the fraction on the leader's choice) over time
    per variant, a panel per cell (D, P; or K, D for ``attr-*-k``, T_k dashed)."""
    variants = st.settings.get("variants", {})
    m = next((x for x in ATTR_METRIC if _has(ds, x)), None)
    rows = _rows(ds, m) if m else []
    shape = [k for k in (st.shape_key, "size") if k and rows and len({r.get(k) for r in rows}) > 1]
    keys = [k for k in (*shape, "failure_fraction", "loss", "noise") if rows and k in rows[0]]
    cells = sorted({tuple(r[k] for k in keys) for r in rows})
    names = {"failure_fraction": "K", "loss": "D", "noise": "P", **{k: k for k in shape}}
    panels = [
        (
            ", ".join(f"{names[k]} = {v:g}" for k, v in zip(keys, c, strict=True)),
            [r for r in rows if tuple(r[k] for k in keys) == c],
            lambda r: _variant_of(r, variants),
        )
        for c in cells
    ]
    out: dict[str, str] = {}
    fig = _panels(f"{st.name}: {m} per variant", m or "", panels, st.settings.get("failure_at"))
    _save(out, fig, folder, f"{st.name}-variants")
    return out


def _trace_xy(ds: Dataset, cell: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(times (T,), positions (T, N, 2) m, alive (T, N))`` of the first seed kept for
    ``cell``."""
    t = ds.trace(cell)
    c = {k: t.column(k).to_numpy() for k in ("seed", "time", "device", "alive", "x", "y")}
    m = c["seed"] == c["seed"][0]
    times = np.unique(c["time"][m])
    n = int(c["device"][m].max()) + 1
    ti, dev = np.searchsorted(times, c["time"][m]), c["device"][m]
    pos = np.zeros((len(times), n, 2))
    alive = np.zeros((len(times), n), dtype=bool)
    pos[ti, dev, 0], pos[ti, dev, 1] = c["x"][m], c["y"][m]
    alive[ti, dev] = c["alive"][m]
    return times, pos, alive


def _draw_paths(ax: Any, pos: np.ndarray, alive: np.ndarray) -> None:
    """The paper's trajectory picture: each device's positions as dots coloured by id, their
    opacity growing with time (the oldest most transparent)."""
    plt = _plt()
    t, n = alive.shape
    cmap = plt.get_cmap("turbo")
    every = max(1, t // 60)
    for i in range(n):
        k = np.flatnonzero(alive[::every, i]) * every
        if len(k) == 0:
            continue
        rgba = np.tile(cmap(i / max(1, n - 1)), (len(k), 1))
        rgba[:, 3] = 0.1 + 0.9 * (k + 1) / t
        ax.scatter(pos[k, i, 0], pos[k, i, 1], s=4, c=rgba, lw=0, rasterized=True)
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=6)


def _trajectory_grids(out_dir: Path, sts: list[Study], folder: Path) -> dict[str, str]:
    """``trajectories-ideal|noise|both``: a row per family, a column per shape value."""
    dps = {st.family: st for st in sts if st.kind == "dp" and (out_dir / st.name).is_dir()}
    if not dps:
        return {}
    kept: dict[str, dict[str, list[tuple[Any, str]]]] = {c: {} for c in TRACE_CONDITIONS}
    values: dict[str, list[Any]] = {}
    for fam, st in dps.items():
        ds = Dataset(out_dir / st.name)
        traces = ds.folder / "traces"
        have = {p.stem for p in traces.glob("[!.]*.parquet")} if traces.is_dir() else set()
        try:
            cells = [c for c in _cells(ds) if c["cell"] in have]
        except DatasetError:
            continue
        values[fam] = sorted({c[st.shape_key] for c in cells})
        if not cells:
            continue
        d_max, p_max = max(c["loss"] for c in cells), max(c["noise"] for c in cells)
        for c in cells:
            cond = (
                "ideal"
                if c["loss"] == 0 and c["noise"] == 0
                else "noise"
                if c["loss"] == 0 and c["noise"] == p_max
                else "both"
                if c["loss"] == d_max and c["noise"] == p_max
                else None
            )
            if cond:
                kept[cond].setdefault(fam, []).append((c[st.shape_key], c["cell"]))
    plt = _plt()
    files: dict[str, str] = {}
    cols = max((len(v) for v in values.values()), default=0)
    rows = [f for f in FAMILIES if f in dps]
    for cond, title in TRACE_CONDITIONS.items():
        if not any(kept[cond].values()) or cols == 0:
            continue
        fig, axes = plt.subplots(
            len(rows), cols, figsize=(3.2 * cols, 3.0 * len(rows)), squeeze=False
        )
        for i, fam in enumerate(rows):
            st = dps[fam]
            ds = Dataset(out_dir / st.name)
            by_value = dict(kept[cond].get(fam, []))
            for j in range(cols):
                ax = axes[i][j]
                vals = values.get(fam, [])
                v = vals[j] if j < len(vals) else None
                if v is None or v not in by_value:
                    ax.set_axis_off()
                    if v is not None:
                        ax.set_title(f"{st.name}, {st.shape_key} = {_fmt(v)}: not kept", fontsize=7)
                    continue
                _, pos, alive = _trace_xy(ds, by_value[v])
                _draw_paths(ax, pos, alive)
                ax.set_title(f"{st.name}, {st.shape_key} = {_fmt(v)}", fontsize=8)
        fig.suptitle(f"trajectories, {title} (seed of the first kept replica)", fontsize=9)
        fig.tight_layout()
        files[f"trajectories-{cond}"] = _png(save(fig, folder / f"trajectories-{cond}"))
    return files


def _consensus(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    out: dict[str, str] = {}
    cells = _cells(ds)
    losses = sorted({c["loss"] for c in cells})
    if not losses:
        return out
    by_loss = {c["loss"]: c["cell"] for c in cells}
    stems = [("consensus-choices", losses[0])]
    if 0.1 in by_loss and losses[-1] != 0.1:
        stems.append(("consensus-choices-0.1", 0.1))
    if len(losses) > 1:
        stems.append(("consensus-choices-lossy", losses[-1]))
    for name, d in stems:
        out[name] = _png(save(plot_choices(ds, "options", by_loss[d]), folder / name))
    m = "on_leader" if _has(ds, "on_leader") else "on_favourite"
    rows = sorted(_rows(ds, m), key=lambda r: r["loss"])
    _save(
        out, _panels(f"consensus: {m}", m, [("per D", rows, _dlabel)]), folder, "consensus-leader"
    )
    traces = ds.folder / "traces"
    kept = sorted(p.stem for p in traces.glob("[!.]*.parquet")) if traces.is_dir() else []
    if kept:
        out["consensus-traces"] = _png(
            save(plot_trajectories(ds, kept[0]), folder / "consensus-traces")
        )
    return out


RESCUE_PANELS = (
    ("intra_team_distance", "intra-team distance"),
    ("min_distance", "minimum distance"),
    ("danger_nodes", "nodes in danger"),
)
"""The rescue figure's columns (the paper's Fig. "results")."""


def _rescue(out_dir: Path, sts: list[Study], folder: Path) -> dict[str, str]:
    """``rescue-panels``: one row per condition (D, P) of the rescue studies that ran, the
    first study holding a condition drawing it; columns :data:`RESCUE_PANELS`."""
    conds: dict[tuple[float, float], tuple[str, dict[str, list[dict]]]] = {}
    for st in sts:
        if st.family != "rescue" or not (out_dir / st.name / "timeseries").is_dir():
            continue
        ds = Dataset(out_dir / st.name)
        per = {m: _rows(ds, m if _has(ds, m) else "in_danger") for m, _ in RESCUE_PANELS}
        for m, rows in per.items():
            for r in rows:
                c = (r["loss"], r["noise"])
                if c not in conds or conds[c][0] == st.name:
                    conds.setdefault(c, (st.name, {}))[1].setdefault(m, []).append(r)
    if not conds:
        return {}
    order = sorted(conds, key=lambda c: (c[0] > 0 and c[1] > 0, c[1] > 0, c[0], c[1]))
    plt = _plt()
    fig, axes = plt.subplots(
        len(order), len(RESCUE_PANELS), figsize=(12.0, 2.6 * len(order)), squeeze=False
    )
    for i, c in enumerate(order):
        name, per = conds[c]
        for j, (m, title) in enumerate(RESCUE_PANELS):
            ax = axes[i][j]
            rows = per.get(m, [])
            _lines(ax, rows, lambda r, n=name: f"{n}: D = {r['loss']:g}, P = {r['noise']:g}")
            if m == "intra_team_distance":
                ax.axhline(50.0, color="k", lw=0.8, ls="--")
            ax.set_title(f"{title}, D = {c[0]:g}, P = {c[1]:g} ({name})", fontsize=8)
            ax.set(xlabel="time (s)", ylabel=_label(m))
            ax.grid(alpha=0.3)
    fig.suptitle(
        "rescue: mean ± std over seeds (within their range), a row per condition", fontsize=9
    )
    fig.tight_layout()
    return {"rescue-panels": _png(save(fig, folder / "rescue-panels"))}


def draw_all(out: str | Path, sts: list[Study]) -> dict[str, str]:
    """Every figure of the studies under ``out``; returns figure stem → PNG file (the studies
    not in the run, or not finished, draw nothing)."""
    out = Path(out)
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    for st in sts:
        path = out / st.name
        if not (path / "timeseries").is_dir():
            continue
        ds = Dataset(path)
        if st.kind == "dp":
            files.update(_dp(ds, st, folder))
        elif st.kind in ("k", "kd"):
            files.update(_k(ds, st, folder))
        elif st.kind == "sizes":
            files.update(_sizes(ds, st, folder))
        elif st.kind in ("attr", "attr-k"):
            files.update(_attr(ds, st, folder))
        elif st.kind == "consensus":
            files.update(_consensus(ds, st, folder))
    files.update(_trajectory_grids(out, sts, folder))
    files.update(_rescue(out, sts, folder))
    return files


__all__ = ["ERRORS", "RESCUE_PANELS", "SHAPE_METRIC", "draw_all"]

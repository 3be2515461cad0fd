"""The figures of a reproduction, the paper's figure types, from the studies' datasets.

Per D × P study: the kept trajectories (ideal, with P, with D + P), the main metric over time
per D (at the largest P) and per P (at D = 0), per shape value (ideal), and its final value over
D × P (heat map). Per failure study: the metric over time per K. Sizes: the metric over time per
size. Consensus: the distinct choices over time per seed (D = 0 and the largest D) and the
fraction on the leader's choice per D. Rescue: three panels over time (intra-team distance,
minimum distance, nodes in danger). Written as ``OUT/figures/<study>-<kind>.png|svg``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .dataset import Dataset
from .figures import (
    _plt,
    plot_choices,
    plot_heatmap,
    plot_timeseries,
    plot_trajectories,
    save,
    std_band,
)
from .lmcs2025 import Study

MAIN = {"separation": "nearest"}
"""The main metric of a family (default ``in_slot``: the fraction of the followers in slot)."""
RECOVERY = {"separation": "rho"}
"""The metric a family's failure (K) figure plots, where it is not :data:`MAIN`: the one its
recovery claim reads (the separation's ρ, ``report_claims.recovers_spacing``)."""


def _main(st: Study) -> str:
    return MAIN.get(st.family, "in_slot")


def _png(files: list[str]) -> str:
    return next(f for f in files if f.endswith(".png"))


def _dp(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    key, vals = st.shape_key, st.settings["values"]
    mid = vals[len(vals) // 2]
    cells = ds.cells()
    losses = sorted(set(cells.column("loss").to_pylist()))
    noises = sorted(set(cells.column("noise").to_pylist()))
    m, out = _main(st), {}
    out[f"{st.name}-heatmap"] = _png(
        save(plot_heatmap(ds, m, "loss", "noise", {key: mid}), folder / f"{st.name}-heatmap")
    )
    out[f"{st.name}-error"] = _png(
        save(
            plot_timeseries(ds, m, hue="loss", fixed={key: mid, "noise": noises[-1]}),
            folder / f"{st.name}-error",
        )
    )
    out[f"{st.name}-noise"] = _png(
        save(
            plot_timeseries(ds, m, hue="noise", fixed={key: mid, "loss": losses[0]}),
            folder / f"{st.name}-noise",
        )
    )
    out[f"{st.name}-shapes"] = _png(
        save(
            plot_timeseries(ds, m, hue=key, fixed={"loss": losses[0], "noise": noises[0]}),
            folder / f"{st.name}-shapes",
        )
    )
    traces = ds.folder / "traces"
    for i, p in enumerate(sorted(traces.glob("[!.]*.parquet")) if traces.is_dir() else []):
        stem = f"{st.name}-trajectories-{i}"
        out[stem] = _png(save(plot_trajectories(ds, p.stem), folder / stem))
    return out


def _rescue(ds: Dataset, st: Study, folder: Path) -> dict[str, str]:
    from .aggregate import summarise

    plt = _plt()
    panels = [("intra_team_distance", "m"), ("min_distance", "m"), ("in_danger", "devices")]
    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.6))
    for ax, (metric, unit) in zip(axes, panels, strict=True):
        for r in summarise(ds, metric, ["loss", "noise"]):
            label = f"D = {r['loss']:g}, P = {r['noise']:g}"
            ax.plot(r["times"], r["mean"], label=label, lw=1.3)
            ax.fill_between(r["times"], *std_band(r), alpha=0.2)
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"{metric} ({unit})")
        ax.grid(alpha=0.3)
    axes[0].axhline(50.0, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=7)
    fig.suptitle("rescue: mean ± std over seeds (within their range)", fontsize=9)
    fig.tight_layout()
    return {"rescue-panels": _png(save(fig, folder / "rescue-panels"))}


def draw_all(out: str | Path, sts: list[Study]) -> dict[str, str]:
    """Every figure of the studies under ``out``; returns figure stem → PNG file."""
    out = Path(out)
    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    files: dict[str, str] = {}
    for st in sts:
        path = out / st.name
        if not (path / "timeseries").is_dir():
            continue
        ds = Dataset(path)
        m = _main(st)
        if st.kind == "dp":
            files.update(_dp(ds, st, folder))
        elif st.kind == "k":
            vals = st.settings["values"]
            fixed: dict[str, Any] = {st.shape_key: vals[len(vals) // 2]}
            m = RECOVERY.get(st.family, m)
            fig = plot_timeseries(ds, m, hue="failure_fraction", fixed=fixed)
            fig.axes[0].axvline(st.settings["failure_at"], color="k", lw=0.8, ls="--")
            files[f"{st.name}-error"] = _png(save(fig, folder / f"{st.name}-error"))
        elif st.kind == "sizes":
            files[st.name] = _png(save(plot_timeseries(ds, m, hue="size"), folder / st.name))
        elif st.kind == "consensus":
            cells = ds.cells()
            keys, losses = cells.column("cell").to_pylist(), cells.column("loss").to_pylist()
            for name, d in (
                ("consensus-choices", min(losses)),
                ("consensus-choices-lossy", max(losses)),
            ):
                cell = keys[losses.index(d)]
                files[name] = _png(save(plot_choices(ds, "options", cell), folder / name))
            files["consensus-leader"] = _png(
                save(plot_timeseries(ds, "on_favourite", hue="loss"), folder / "consensus-leader")
            )
        elif st.kind == "rescue":
            files.update(_rescue(ds, st, folder))
    return files


__all__ = ["MAIN", "draw_all"]

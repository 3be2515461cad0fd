"""HTML summaries for Jupyter: a table of facts and a small picture, as ``_repr_html_`` returns.

* :func:`result_html` — a :class:`~macroswarm.sim.SimulationResult`: B, N, samples, the time
  span, the backend, the final metrics (mean over replicas), the recorded outputs, its folder,
  and the trajectories of replica 0 (:func:`~macroswarm.viz.picture.trace_figure`);
* :func:`dataset_html` — a sweep's dataset (``macroswarm.experiments.sweeps.dataset.Dataset``,
  read through its public methods): the experiment, the cells done / failed, the metrics,
  and the first metric over time (mean over seeds, one line per cell);
* :func:`report_html` — a reproduction's ``report.json``: its header, one row per claim
  (verdict, measured, why), and the count of verdicts as bars.

Pictures are PNGs inlined as ``data:`` URIs (no file, works offline). A summary never raises:
what cannot be read is said in the table.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

MAX_LINES = 8
"""Cells drawn in a dataset's picture (the first ones, by cell key)."""
STYLE = (
    "<style>.msv-summary table{border-collapse:collapse;font-size:12px}"
    ".msv-summary th,.msv-summary td{padding:2px 8px;text-align:left;border-bottom:1px solid #eee}"
    ".msv-summary th{font-weight:600}.msv-summary img{max-width:360px}</style>"
)


def _fmt(v: Any) -> str:
    if isinstance(v, float | np.floating):
        return f"{float(v):.4g}"
    return str(v)


def table(rows: Iterable[tuple[str, Any]]) -> str:
    """A two-column HTML table (name, value), escaped."""
    body = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(_fmt(v))}</td></tr>" for k, v in rows
    )
    return f"<table>{body}</table>"


def grid(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """An HTML table with a header row, escaped."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_fmt(c))}</td>" for c in r) + "</tr>" for r in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def png_uri(fig: Any, dpi: int = 60) -> str:
    """A matplotlib figure as a ``data:image/png;base64,...`` URI (and the figure closed,
    where pyplot holds it). Draws with no change of matplotlib's backend."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def summary(title: str, parts: Sequence[str], picture: str | None = None) -> str:
    """The summary block: a title, the HTML ``parts`` and the picture (a URI) beside them."""
    img = f'<img alt="{html.escape(title)}" src="{picture}">' if picture else ""
    return (
        f'{STYLE}<div class="msv-summary"><b>{html.escape(title)}</b>'
        '<div style="display:flex;gap:16px;align-items:flex-start;flex-wrap:wrap">'
        f"<div>{''.join(parts)}</div>{img}</div></div>"
    )


def _failed(title: str, what: str, e: Exception) -> str:
    return summary(title, [table([(what, f"cannot be read: {e}")])])


# -- a simulation result --------------------------------------------------------------------


def result_html(result: Any) -> str:
    """The summary of a :class:`~macroswarm.sim.SimulationResult` (see the module doc)."""
    from ..picture import trace_figure

    b, n = result.shape
    t = np.asarray(result.times, float)
    cfg = result.config
    program = str(cfg.get("program", "")).split(".")[-1] or "run"
    rows: list[tuple[str, Any]] = [
        ("replicas × devices", f"{b} × {n}"),
        ("samples", f"{len(t)}, t = {t[0]:g} … {t[-1]:g} s" if len(t) else "0"),
        ("tick dt", f"{cfg.get('dt', '?')} s"),
        ("backend", cfg.get("backend", "?")),
    ]
    try:
        for name in result.metrics:
            final = np.asarray(result.metrics[name], float)[-1]
            rows.append((f"{name} (final, mean of {b})", float(np.nanmean(final))))
    except Exception as e:  # a truncated metrics file: say so
        rows.append(("metrics", f"cannot be read: {e}"))
    outputs = cfg.get("recording", {}).get("outputs", {})
    if outputs:
        rows.append(("outputs", ", ".join(f"{k} {tuple(v['shape'])}" for k, v in outputs.items())))
    rows.append(("folder", result.folder if result.folder is not None else "in memory"))
    picture = None
    try:
        fig = trace_figure(result.positions, alive=result.alive, times=t, title=program)
        fig.set_size_inches(4.5, 4.5)
        picture = png_uri(fig)
    except Exception as e:
        rows.append(("picture", f"cannot be drawn: {e}"))
    return summary(f"SimulationResult: {program}", [table(rows)], picture)


# -- a sweep's dataset ----------------------------------------------------------------------


def dataset_html(dataset: Any) -> str:
    """The summary of a sweep's dataset, through its public methods (``read_meta``,
    ``cells``, ``timeseries``)."""
    title = f"Dataset: {dataset.folder}"
    try:
        meta = dataset.read_meta()
    except Exception as e:
        return _failed(title, "experiment.json", e)
    d: Mapping[str, Any] = meta.get("definition", {})
    keys = list(meta.get("spec", {}).get("keys", [])) or list(d.get("grid") or {})
    rows: list[tuple[str, Any]] = [
        ("scenario", d.get("scenario", "?")),
        ("grid", d.get("grid", {})),
        ("seeds per cell", d.get("seeds", "?")),
        ("duration", f"{d.get('duration', '?')} s"),
        ("backend", d.get("backend", "?")),
    ]
    picture = None
    try:
        cells = dataset.cells().to_pydict()
        status = cells.get("status", [])
        rows.append(("runs", ", ".join(f"{s}: {status.count(s)}" for s in sorted(set(status)))))
    except Exception as e:
        rows.append(("cells.parquet", f"cannot be read: {e}"))
    try:
        ts = dataset.timeseries().to_pydict()
        skip = {"cell", "seed", "time", *keys}
        metrics = [c for c in ts if c not in skip]
        rows.append(("metrics", ", ".join(metrics)))
        if metrics:
            picture = _dataset_picture(ts, metrics[0], keys)
    except Exception as e:
        rows.append(("timeseries", f"none yet ({e})"))
    return summary(title, [table(rows)], picture)


def _dataset_picture(ts: Mapping[str, list], metric: str, keys: Sequence[str]) -> str:
    from matplotlib.figure import Figure

    cell = np.asarray(ts["cell"])
    time = np.asarray(ts["time"], float)
    value = np.asarray(ts[metric], float)
    fig = Figure(figsize=(4.5, 3.0))
    ax = fig.subplots()
    for key in sorted(set(cell.tolist()))[:MAX_LINES]:
        sel = cell == key
        times = np.unique(time[sel])
        mean = [np.nanmean(value[sel & (time == x)]) for x in times]
        first = int(np.flatnonzero(sel)[0])
        label = ", ".join(f"{k}={ts[k][first]}" for k in keys if k in ts) or str(key)
        ax.plot(times, mean, label=label)
    ax.set_xlabel("time, s")
    ax.set_ylabel(f"{metric} (mean over seeds)")
    ax.legend(fontsize=7)
    return png_uri(fig)


# -- a reproduction's report ----------------------------------------------------------------


def report_html(report: Mapping[str, Any], title: str = "Reproduction report") -> str:
    """The summary of a reproduction's ``report.json`` (``header`` and ``claims``)."""
    header = report.get("header", {})
    claims = report.get("claims", [])
    parts = [table(list(header.items()))] if header else []
    rows = [
        (c.get("id", ""), c.get("verdict", ""), c.get("measured", ""), c.get("why", ""))
        for c in claims
    ]
    parts.append(grid(["claim", "verdict", "measured", "why"], rows))
    picture = _verdict_picture([str(c.get("verdict", "")) for c in claims]) if claims else None
    return summary(title, parts, picture)


def _verdict_picture(verdicts: list[str]) -> str:
    from matplotlib.figure import Figure

    kinds = sorted({v.split(" ")[0].split("(")[0] or "?" for v in verdicts})
    counts = [
        sum(1 for v in verdicts if (v.split(" ")[0].split("(")[0] or "?") == k) for k in kinds
    ]
    fig = Figure(figsize=(4.0, 0.5 + 0.4 * len(kinds)))
    ax = fig.subplots()
    ax.barh(kinds, counts, color="#1f5fa8")
    ax.set_xlabel("claims")
    for y, c in enumerate(counts):
        ax.text(c, y, f" {c}", va="center", fontsize=8)
    return png_uri(fig)

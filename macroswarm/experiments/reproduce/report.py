"""``report.md`` of a reproduction: one row per claim of Sect. 6 (see
:mod:`.lmcs2025.claims`).

Columns: the claim, what the paper says, what we measured (mean ± std over seeds, with the
cell), the verdict (holds / differs / differs (better) / not testable) with why — for a row
that differs, the change that makes it hold, from its attribution — and the figure; then per
differing row its attribution table (variant → verdict). Its last line is :data:`MARKER`, by
which ``reproduce --publish`` knows a file it may replace.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...files import atomic
from .lmcs2025.claims import CAUSES, CLAIMS, VERDICTS, Claim, Finding, attribution, cause
from .report_data import Evidence

TITLE = "# Reproduction of MacroSwarm (LMCS 2025) Sect. 6:"
"""How a report begins (reports written before :data:`MARKER` existed are known by it)."""
MARKER = "<!-- written by `macroswarm reproduce`: --publish replaces this file -->"
"""The last line of every report (an HTML comment: invisible where the markdown is shown)."""


def is_report(text: str) -> bool:
    """Whether ``text`` is a report that :func:`render` wrote (it may then be replaced)."""
    return MARKER in text or text.startswith(TITLE)


def evaluate(
    ev: Evidence, context: dict[str, Any], claims: Sequence[Claim] = CLAIMS
) -> list[tuple[Claim, Finding]]:
    """Every claim's finding on the evidence; ``context``: study name → its settings."""
    return [(c, c.check(ev, context)) for c in claims]


def attributions(
    findings: list[tuple[Claim, Finding]], ev: Evidence, context: dict[str, Any]
) -> dict[str, dict[str, str]]:
    """Claim id → (attribution variant → verdict) for every row that differs."""
    out = {}
    for c, f in findings:
        if f.verdict.startswith("differs"):
            a = attribution(c, ev, context)
            if a:
                out[c.id] = a
    return out


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(
    findings: list[tuple[Claim, Finding]],
    header: dict[str, Any],
    figures: dict[str, str] | None = None,
    attrs: dict[str, dict[str, str]] | None = None,
) -> str:
    """The report's markdown: a header (``header`` key → value), the claims' table and the
    attribution tables (claim id → variant → verdict).

    ``figures``: figure stem → its path relative to the report (absent: no link).
    """
    figures = figures or {}
    lines = [f"{TITLE} {header.get('title', '')}", ""]
    lines += [f"- **{k}**: {v}" for k, v in header.items() if k != "title"]
    counts: dict[str, int] = {}
    for _, f in findings:
        counts[f.verdict] = counts.get(f.verdict, 0) + 1
    lines += [
        "- **verdicts**: " + ", ".join(f"{v} {counts.get(v, 0)}" for v in VERDICTS),
        "",
        "| # | family | the paper says | we measured (mean ± std over seeds; cell) | verdict "
        "| figure |",
        "|---|---|---|---|---|---|",
    ]
    attrs = attrs or {}
    for i, (c, f) in enumerate(findings, 1):
        fig = f"[{c.figure}]({figures[c.figure]})" if c.figure in figures else "—"
        why = f.why + (f" Attribution: {cause(attrs[c.id])}" if c.id in attrs else "")
        lines.append(
            f"| {i} | {c.family} | {_cell(c.paper)} | {_cell(f.measured)} | "
            f"**{f.verdict}**: {_cell(why)} | {fig} |"
        )
    if attrs:
        lines += ["", "## Attribution of the rows that differ", ""]
        lines += [
            "The row's check rerun with every study it reads replaced by the same cells under "
            "each variant (`attr-FAMILY`, `attr-FAMILY-k`, `attr-consensus`; the claims' shape "
            "value; the failure rows at K = 0.2): `paper` is the preset's own parameters; "
            + "; ".join(f"`{k}`: {v}" for k, v in CAUSES.items())
            + ".",
            "",
        ]
        for cid, table in attrs.items():
            lines += [f"**{cid}**: {cause(table)}", "", "| variant | verdict |", "|---|---|"]
            lines += [f"| {k} | {_cell(v)} |" for k, v in table.items()]
            lines.append("")
    lines += [
        "",
        "Verdict rules (tolerances): see `macroswarm/experiments/reproduce/lmcs2025/claims.py` and "
        "docs/reproduction.md.",
        "",
        MARKER,
        "",
    ]
    return "\n".join(lines)


def write_report(
    path: str | Path,
    ev: Evidence,
    context: dict[str, Any],
    header: dict[str, Any],
    figures: dict[str, str] | None = None,
) -> list[tuple[Claim, Finding]]:
    """Evaluate the claims and write ``path`` (atomically); returns the findings."""
    n_used = len(ev.used)
    findings = evaluate(ev, context)
    used = ev.used[n_used:]
    attrs = attributions(findings, ev, context)
    path = Path(path)
    with atomic(path) as tmp:
        Path(tmp).write_text(render(findings, header, figures, attrs))
    write_json(path.with_name("report.json"), findings, attrs, header)
    write_tables(path.parent / "tables", used)
    return findings


def to_json(
    findings: list[tuple[Claim, Finding]], attrs: dict[str, dict[str, str]], header: dict
) -> dict[str, Any]:
    """``report.json``: the header and, per claim, id, family, the paper's statement (our
    words), metric, cells, per-seed values (cell → list), verdict, why, attribution (variant →
    verdict) and cause (which change makes it hold; "" without an attribution)."""
    return {
        "header": {k: str(v) for k, v in header.items()},
        "claims": [
            {
                "id": c.id,
                "family": c.family,
                "paper": c.paper,
                "metric": c.metric,
                "studies": list(c.studies),
                "cells": list(f.values),
                "values": f.values,
                "measured": f.measured,
                "verdict": f.verdict,
                "why": f.why,
                "attribution": attrs.get(c.id, {}),
                "cause": cause(attrs.get(c.id, {})),
            }
            for c, f in findings
        ],
    }


def write_json(
    path: str | Path,
    findings: list[tuple[Claim, Finding]],
    attrs: dict[str, dict[str, str]],
    header: dict,
) -> None:
    """Write :func:`to_json` to ``path`` (atomically)."""

    def clean(x: Any) -> Any:  # JSON has no inf / nan
        if isinstance(x, float) and not (x == x and abs(x) != float("inf")):
            return None if x != x else ("inf" if x > 0 else "-inf")
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x

    with atomic(Path(path)) as tmp:
        Path(tmp).write_text(json.dumps(clean(to_json(findings, attrs, header)), indent=1))


def write_tables(folder: str | Path, used: list) -> list[str]:
    """The per-cell tables behind the rows: one CSV per (study, metric), the columns study,
    metric, cell, seed, steady (the last quarter's mean), final (the last sample)."""
    import numpy as np

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rows: dict[tuple[str, str], dict[tuple[str, Any], list]] = {}
    for study, metric, s in used:
        w = s.times >= s.times[-1] * 0.75
        seeds = s.seeds if s.seeds is not None else range(len(s.values))
        for seed, row in zip(seeds, s.values, strict=True):
            fin = row[w][np.isfinite(row[w])]  # NaN: not defined at that sample (no team yet)
            rows.setdefault((study, metric), {})[(s.cell, seed)] = [
                study,
                metric,
                s.cell,
                int(seed),
                float(fin.mean()) if fin.size else float("nan"),
                float(row[-1]),
            ]
    files = []
    for (study, metric), table in sorted(rows.items()):
        f = folder / f"{study}-{metric}.csv"
        with atomic(f) as tmp, open(tmp, "w", newline="") as fh:
            out = csv.writer(fh)
            out.writerow(["study", "metric", "cell", "seed", "steady", "final"])
            out.writerows(table.values())
        files.append(str(f))
    return files


def side_by_side(paper_out: str | Path, artifact_out: str | Path) -> str:
    """A markdown table of two reproductions' verdicts (the ``report.json`` of sibling folders,
    e.g. ``runs/lmcs2025-paper`` and ``runs/lmcs2025-artifact``): claim → paper preset's
    verdict, artifact preset's verdict."""
    a = json.loads((Path(paper_out) / "report.json").read_text())["claims"]
    b = {c["id"]: c for c in json.loads((Path(artifact_out) / "report.json").read_text())["claims"]}
    lines = ["| claim | the paper says | paper preset | artifact preset |", "|---|---|---|---|"]
    for c in a:
        other = b.get(c["id"], {}).get("verdict", "—")
        lines.append(f"| {c['id']} | {_cell(c['paper'])} | {c['verdict']} | {other} |")
    return "\n".join(lines) + "\n"


__all__ = [
    "MARKER",
    "TITLE",
    "attributions",
    "evaluate",
    "is_report",
    "render",
    "side_by_side",
    "to_json",
    "write_json",
    "write_report",
    "write_tables",
]

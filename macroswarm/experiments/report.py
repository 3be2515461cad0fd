"""``report.md`` of a reproduction: one row per claim of Sect. 6 (see :mod:`.report_claims`).

Columns: the claim, what the paper says, what we measured (mean ± std over seeds, with the
cell), the verdict (holds / differs / not testable) with one sentence why, and the figure.
Its last line is :data:`MARKER`, by which ``reproduce --publish`` knows a file it may replace.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..files import atomic
from .report_claims import CLAIMS, Claim, Finding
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


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(
    findings: list[tuple[Claim, Finding]],
    header: dict[str, Any],
    figures: dict[str, str] | None = None,
) -> str:
    """The report's markdown: a header (``header`` key → value) and the claims' table.

    ``figures``: figure stem → its path relative to the report (absent: no link).
    """
    figures = figures or {}
    lines = [f"{TITLE} {header.get('title', '')}", ""]
    lines += [f"- **{k}**: {v}" for k, v in header.items() if k != "title"]
    counts: dict[str, int] = {}
    for _, f in findings:
        counts[f.verdict] = counts.get(f.verdict, 0) + 1
    lines += [
        "- **verdicts**: "
        + ", ".join(f"{v} {counts.get(v, 0)}" for v in ("holds", "differs", "not testable")),
        "",
        "| # | family | the paper says | we measured (mean ± std over seeds; cell) | verdict "
        "| figure |",
        "|---|---|---|---|---|---|",
    ]
    for i, (c, f) in enumerate(findings, 1):
        fig = f"[{c.figure}]({figures[c.figure]})" if c.figure in figures else "—"
        lines.append(
            f"| {i} | {c.family} | {_cell(c.paper)} | {_cell(f.measured)} | "
            f"**{f.verdict}**: {_cell(f.why)} | {fig} |"
        )
    lines += [
        "",
        "Verdict rules (tolerances): see `macroswarm/experiments/report_claims.py` and "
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
    findings = evaluate(ev, context)
    path = Path(path)
    with atomic(path) as tmp:
        Path(tmp).write_text(render(findings, header, figures))
    return findings


__all__ = ["MARKER", "TITLE", "evaluate", "is_report", "render", "write_report"]

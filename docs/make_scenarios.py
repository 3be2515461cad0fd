"""Rewrite the "The scenarios" section of docs/cli.md from the registry.

``python docs/make_scenarios.py`` after adding or changing a scenario; the test suite checks
that docs/cli.md names every scenario, its default duration, its metrics and its columns.
"""

from __future__ import annotations

from pathlib import Path

from macroswarm.files import atomic
from macroswarm.scenarios import scenarios

DOC = Path(__file__).resolve().parent / "cli.md"
HEADING = "## The scenarios\n"
INTRO = (
    "Every run records `time` (s), `replica`, `device`, `alive` and the true position `x`, `y`,"
    " `z`\n(m) of every device at every sample, plus the columns listed below.\n"
)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def section() -> str:
    """The markdown of every package scenario, in name order."""
    parts = [HEADING, "\n", INTRO]
    for name, sc in scenarios().items():
        if not sc.build.__module__.startswith("macroswarm."):
            continue  # a user's scenario (registered by a snippet or a test)
        parts.append(f"\n### `{name}`\n\n{sc.summary[0].upper()}{sc.summary[1:]}. ")
        parts.append(f"Default duration {sc.duration:g} s.\n")
        if sc.metrics:
            parts.append("\n| metric | meaning, unit |\n|---|---|\n")
            parts += [f"| `{k}` | {_cell(v)} |\n" for k, v in sc.metrics.items()]
        base = "`time`, `replica`, `device`, `alive`, `x`, `y`, `z`"
        if sc.columns:
            parts.append(f"\nRecorded columns besides {base}:\n\n| column | meaning, unit |\n")
            parts.append("|---|---|\n")
            parts += [f"| `{k}` | {_cell(v)} |\n" for k, v in sc.columns.items()]
        else:
            parts.append(f"\nRecorded columns: {base}.\n")
    return "".join(parts)


def main() -> None:
    doc = DOC.read_text(encoding="utf-8")
    start = doc.index(HEADING)
    rest = doc.find("\n## ", start + len(HEADING))
    new = doc[:start] + section() + ("" if rest < 0 else doc[rest:])
    with atomic(DOC) as tmp:
        tmp.write_text(new, encoding="utf-8")
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()

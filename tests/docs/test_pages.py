"""The Python code of the tutorial and how-to pages runs as written, page by page.

The blocks of one page run in order in one namespace (a page builds on its earlier blocks),
from a temporary working folder; a block holding ``# not run`` (a sketch with placeholders,
or one that needs a long command first) is skipped, as in ``test_snippets.py``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PAGES = sorted((ROOT / "docs" / "tutorial").glob("*.md")) + sorted(
    (ROOT / "docs" / "howto").glob("*.md")
)
BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _runnable(page: Path) -> list[str]:
    return [c for c in BLOCK.findall(page.read_text()) if "# not run" not in c]


@pytest.mark.parametrize(
    "page", [p for p in PAGES if _runnable(p)], ids=lambda p: f"{p.parent.name}/{p.name}"
)
def test_page_code_runs(page: Path, tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__doc_page__"}
    for code in _runnable(page):
        exec(compile(code, f"<{page.name}>", "exec"), namespace)

"""MkDocs hook: links from the docs to repository files outside ``docs/`` keep working.

The guides link to files of the repository (``../examples/x.py``, ``../bench/results/y.md``),
which are not part of the site. For every such link whose target exists, this hook adds a
page ``repo/<path>.md`` showing the file (as a code listing) and points the link there; a
link to a file that does not exist is left alone, so ``mkdocs build --strict`` still reports
it. The pages are not in the nav.
"""

from __future__ import annotations

import posixpath
import re
from pathlib import Path
from typing import Any

from mkdocs.structure.files import File, Files, InclusionLevel

LINK = re.compile(r"\]\(((?:\.\./)+[^)#\s]+)(#[^)\s]*)?\)")
PREFIX = "repo"
LANGS = {".py": "python", ".toml": "toml", ".json": "json", ".md": "markdown", ".sh": "bash"}
_targets: dict[str, str] = {}  # repository path -> generated page's src_uri


def _repo_path(page_uri: str, link: str, docs: Path, root: Path) -> str | None:
    """The repository-relative path a page's link points to, if outside docs/ and a file."""
    target = (docs / posixpath.dirname(page_uri) / link).resolve()
    try:
        rel = target.relative_to(root)
    except ValueError:
        return None
    if target.is_relative_to(docs) or not target.is_file():
        return None
    return rel.as_posix()


def _listing(path: Path, rel: str) -> str:
    lang = LANGS.get(path.suffix, "text")
    text = path.read_text(encoding="utf-8", errors="replace")
    fence = "````" if "```" in text else "```"
    head = f"# `{rel}`\n\nA file of the repository, as it was when the site was built.\n\n"
    return f"{head}{fence}{lang}\n{text}\n{fence}\n"


def on_files(files: Files, config: Any, **kwargs: Any) -> Files:
    """Add a page for every existing repository file a doc page links to."""
    docs = Path(config.docs_dir).resolve()
    root = docs.parent
    _targets.clear()
    for f in list(files.documentation_pages()):
        if f.generated_by or not f.src_uri.endswith(".md"):
            continue
        text = Path(f.abs_src_path).read_text(encoding="utf-8")
        for m in LINK.finditer(text):
            rel = _repo_path(f.src_uri, m.group(1), docs, root)
            if rel is None or rel in _targets:
                continue
            uri = f"{PREFIX}/{rel}.md"
            _targets[rel] = uri
            files.append(
                File.generated(
                    config,
                    uri,
                    content=_listing(root / rel, rel),
                    inclusion=InclusionLevel.NOT_IN_NAV,
                )
            )
    return files


def on_page_markdown(markdown: str, page: Any, config: Any, **kwargs: Any) -> str:
    """Point the links to repository files at their pages."""
    docs = Path(config.docs_dir).resolve()
    root = docs.parent

    def swap(m: re.Match[str]) -> str:
        rel = _repo_path(page.file.src_uri, m.group(1), docs, root)
        if rel is None or rel not in _targets:
            return m.group(0)
        new = posixpath.relpath(_targets[rel], posixpath.dirname(page.file.src_uri) or ".")
        return f"]({new}{m.group(2) or ''})"

    return LINK.sub(swap, markdown)

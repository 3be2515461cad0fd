"""MkDocs hook: the block catalogue (``catalogue.md``), generated from the code at every build.

Every public name of :mod:`macroswarm.lib` and :mod:`macroswarm.swarm` (their ``__all__``,
a re-exported object listed once, under the module that defines it) gets an entry: its
signature, the paper's / ScaFi's name (read from the docstring's first paragraph, where it
is written ``(MacroSwarm ``goTo``)`` or ``(ScaFi ``G``)``), its summary, the ``Args`` and
``Returns`` sections of its docstring (where the shapes and units are stated) and, for a
function, its picture ``img/blocks/<name>.png`` drawn by ``docs/make_blocks.py``. A
function without a picture is a warning, so ``mkdocs build --strict`` fails until one is
drawn. :func:`blocks` is what ``make_blocks.py`` and the tests list.
"""

from __future__ import annotations

import importlib
import inspect
import logging
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

PACKAGES = ("macroswarm.lib", "macroswarm.swarm")
PICTURES = "img/blocks"
PAGE = "catalogue.md"
SECTIONS = ("Args", "Returns", "Yields", "Raises", "Attributes")
log = logging.getLogger("mkdocs.hooks.catalogue")


@dataclass(frozen=True)
class Block:
    """One catalogue entry."""

    name: str
    module: str
    kind: str  # "function", "class" or "value"
    signature: str
    paper: str | None
    summary: str
    sections: dict[str, str]

    @property
    def picture(self) -> str:
        """The picture's path relative to ``docs/``."""
        return f"{PICTURES}/{self.name}.png"


def paper_name(doc: str) -> str | None:
    """The paper's / ScaFi's name in a docstring's first paragraph, or None."""
    first = " ".join(doc.split("\n\n", 1)[0].split())
    m = re.search(r"(?:MacroSwarm|ScaFi)[^`()]*``([^`]+)``", first)
    if m is None:
        m = re.search(r"\(``([A-Za-z_][\w.]*)``", first)
    return m.group(1) if m else None


def sections(doc: str) -> dict[str, str]:
    """The Google-style sections of a docstring named in :data:`SECTIONS`, as text."""
    out: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in doc.splitlines():
        head = line.strip().rstrip(":")
        if line.strip().endswith(":") and not line.startswith(" ") and head in SECTIONS:
            current = out.setdefault(head, [])
        elif line and not line.startswith(" ") and line.strip().endswith(":"):
            current = None  # another section (Example:, Note:)
        elif current is not None:
            current.append(line[4:] if line.startswith("    ") else line)
    return {k: "\n".join(v).strip() for k, v in out.items() if "\n".join(v).strip()}


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj):
        return "function"
    return "value"


def blocks() -> list[Block]:
    """Every public name of :data:`PACKAGES`, each object once, in ``__all__`` order."""
    seen: set[int] = set()
    out = []
    for pkg_name in PACKAGES:
        pkg = importlib.import_module(pkg_name)
        for name in pkg.__all__:
            obj = getattr(pkg, name)
            if id(obj) in seen:
                continue
            seen.add(id(obj))
            kind = _kind(obj)
            doc = (inspect.getdoc(obj) or "") if kind != "value" else ""
            try:
                sig = f"{name}{inspect.signature(obj)}" if kind != "value" else name
            except (TypeError, ValueError):
                sig = name
            module = getattr(obj, "__module__", pkg_name) if kind != "value" else pkg_name
            if not str(module).startswith(pkg_name):
                module = pkg_name
            summary = " ".join(doc.split("\n\n", 1)[0].split())
            out.append(Block(name, module, kind, sig, paper_name(doc), summary, sections(doc)))
    return out


def _entry(b: Block, docs: Path) -> list[str]:
    lines = [f"### `{b.name}`", ""]
    facts = [f"`{b.module}`"]
    if b.paper:
        facts.append(f"paper / ScaFi: `{b.paper}`")
    lines += [" · ".join(facts), "", "```python", b.signature, "```", ""]
    if b.summary:
        lines += [b.summary, ""]
    for head, text in b.sections.items():
        lines += [f"**{head}**", "", "```text", text, "```", ""]
    if b.kind == "function":
        if (docs / b.picture).is_file():
            lines += [f"![{b.name}]({b.picture})", ""]
        else:
            log.warning(
                "block %s.%s has no picture %s (python docs/make_blocks.py)",
                b.module,
                b.name,
                b.picture,
            )
    lines += [f"[API reference](reference/{b.module}.md#{b.module}.{b.name})", ""]
    return lines


def page(docs: Path) -> str:
    """The catalogue's Markdown."""
    bs = blocks()
    lines = [
        "# Block catalogue",
        "",
        "Generated from the code at every build: every public name of `macroswarm.lib` and "
        "`macroswarm.swarm`, with its signature, the paper's (or ScaFi's) name, its shapes "
        "and units as its docstring states them (`B` replicas, `N` devices, `K` neighbour "
        "slots; metres, seconds, m/s) and, for each function, a picture of a short run "
        "drawn by `python docs/make_blocks.py`. [The block library](blocks.md) explains how "
        "they compose.",
        "",
    ]
    for pkg in PACKAGES:
        mods = sorted({b.module for b in bs if b.module.startswith(pkg) and b.kind != "value"})
        for mod in mods:
            lines += [f"## `{mod}`", ""]
            for b in bs:
                if b.module == mod and b.kind != "value":
                    lines += _entry(b, docs)
        values = [b for b in bs if b.module == pkg and b.kind == "value"]
        if values:
            lines += [f"## Constants and types of `{pkg}`", "", "| name | value |", "|---|---|"]
            for b in values:
                obj = getattr(importlib.import_module(pkg), b.name)
                lines.append(f"| `{b.name}` | `{_short(obj)}` |")
            lines.append("")
    return "\n".join(lines)


def _short(obj: Any) -> str:
    text = " ".join(repr(obj).split())
    return (text[:80] + " …" if len(text) > 80 else text).replace("|", "\\|").replace("`", "'")


def on_files(files: Any, config: Any, **kwargs: Any) -> Any:
    """Add the generated catalogue page."""
    from mkdocs.structure.files import File

    docs = Path(config.docs_dir)
    files.append(File.generated(config, PAGE, content=page(docs)))
    return files

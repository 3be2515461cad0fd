"""MkDocs hook: the API reference, generated from the package tree at every build.

It walks ``macroswarm/`` (every module and package whose dotted name has no part starting
with ``_``), writes one page per module, ``reference/<dotted.name>.md``, holding a
mkdocstrings ``::: dotted.name`` block, and puts them under the nav entry ``API reference``
(grouped by top-level package). A module added to the package appears without editing the
site; one removed disappears. Each object is documented once, on the page of the module that
defines it: a package's page shows its docstring and links to its modules, and its members
only when it has private modules (``_x.py``) whose objects have no page of their own.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files

PACKAGE = "macroswarm"
SECTION = "API reference"
PREFIX = "reference"


def modules(root: Path) -> list[str]:
    """The public dotted module names under ``root`` (the package folder), sorted."""
    out = []
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        elif parts[-1] == "__main__":
            continue
        if any(p.startswith("_") for p in parts):
            continue
        out.append(".".join(parts))
    return sorted(set(out))


def _root(config: MkDocsConfig) -> Path:
    return Path(config.config_file_path).resolve().parent / PACKAGE


def page_uri(module: str) -> str:
    """The generated page of ``module``."""
    return f"{PREFIX}/{module}.md"


def _page(module: str, children: list[str], package: bool) -> str:
    """A module's page (``package``: only its docstring, not its re-exported members)."""
    lines = [f"# `{module}`", "", f"::: {module}"]
    if package:
        lines += ["    options:", "      members: false"]
    lines.append("")
    if children:
        lines += ["## Modules", ""]
        lines += [f"- [`{c}`]({c}.md)" for c in children]
        lines.append("")
    return "\n".join(lines)


def _index(mods: list[str]) -> str:
    tops = [m for m in mods if m.count(".") == 1]
    lines = [
        "# API reference",
        "",
        "Generated from the docstrings of the package at build time, one page per module.",
        "",
        "| package | what |",
        "|---|---|",
    ]
    for m in tops:
        lines.append(f"| [`{m}`]({m}.md) | {_summary(m)} |")
    return "\n".join(lines) + "\n"


def _summary(module: str) -> str:
    import importlib

    try:
        doc = importlib.import_module(module).__doc__ or ""
    except Exception:  # a module that needs an optional extra: its page still renders
        return ""
    first = doc.strip().split("\n\n", 1)[0]
    return " ".join(first.split()).replace("|", "\\|")


def on_config(config: MkDocsConfig, **kwargs: Any) -> MkDocsConfig:
    """Fill the ``API reference`` nav entry with the generated pages."""
    mods = modules(_root(config))
    groups: dict[str, list[Any]] = {}
    for m in mods:
        parts = m.split(".")
        if len(parts) == 1:
            continue
        groups.setdefault(parts[1], []).append({m: page_uri(m)})
    entry = [{"Overview": f"{PREFIX}/index.md"}, {PACKAGE: page_uri(PACKAGE)}] + [
        {f"{PACKAGE}.{top}": pages} for top, pages in groups.items()
    ]
    nav = config.nav or []
    for i, item in enumerate(nav):
        if isinstance(item, dict) and SECTION in item:
            nav[i] = {SECTION: entry}
            break
    else:
        nav.append({SECTION: entry})
    config.nav = nav
    return config


def on_files(files: Files, config: MkDocsConfig, **kwargs: Any) -> Files:
    """Add the generated pages."""
    root = _root(config)
    mods = modules(root)
    for m in mods:
        children = [c for c in mods if c.rsplit(".", 1)[0] == m and c != m]
        folder = root.parent / m.replace(".", "/")
        package = (folder / "__init__.py").is_file() and not any(
            p.name.startswith("_") and p.name not in ("__init__.py", "__main__.py")
            for p in folder.glob("*.py")
        )
        page = _page(m, children, package)
        files.append(File.generated(config, page_uri(m), content=page))
    files.append(File.generated(config, f"{PREFIX}/index.md", content=_index(mods)))
    return files

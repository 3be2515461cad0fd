"""Griffe extension for the API reference: read ``Example:`` as a Google ``Examples:`` section.

The package's docstrings title their doctests ``Example:`` (singular); Griffe's Google parser
knows only ``Examples:`` as the section whose ``>>>`` lines are code, and would render the
singular one as Markdown prose. Loaded by mkdocstrings (``extensions:`` in ``mkdocs.yml``).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_TITLE = re.compile(r"^(\s*)Example:\s*$", re.MULTILINE)


class ExampleSections(griffe.Extension):
    """Rename every ``Example:`` section title to ``Examples:`` before parsing."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        """Rewrite the docstring of each loaded object."""
        if obj.docstring is not None:
            obj.docstring.value = _TITLE.sub(r"\1Examples:", obj.docstring.value)

"""The viewer's page: one HTML document with its CSS and JavaScript inlined.

The static files (``static/viewer.html``, ``viewer.css``, ``viewer.js``) ship as package data.
The page takes its data from one of three sources, named in a small JSON block: ``embedded``
(a bundle in base64 inside the page: ``--html``, works from ``file://`` with no network),
``fetch`` (``data.bin`` from the server) or ``live`` (a WebSocket at ``live``).
"""

from __future__ import annotations

import base64
import html
import json
import os
from importlib import resources
from pathlib import Path

from ...files import atomic


def _static(name: str) -> str:
    return resources.files(__package__).joinpath("static", name).read_text(encoding="utf-8")


def render_page(
    source: str, title: str, bundle: bytes | None = None, colour: str | None = None
) -> str:
    """The page as a string.

    Args:
        source: ``embedded``, ``fetch`` or ``live``.
        title: the document's title.
        bundle: the data (see :mod:`.bundle`), required for ``embedded``.
        colour: what the devices are coloured by at first (a field's name; default ``id``).
    """
    if source not in ("embedded", "fetch", "live"):
        raise ValueError(f"source must be 'embedded', 'fetch' or 'live', got {source!r}")
    if source == "embedded" and bundle is None:
        raise ValueError("an embedded page needs its bundle")
    js, css = _static("viewer.js"), _static("viewer.css")
    if "</script" in js.lower() or "</style" in css.lower():
        raise ValueError("the viewer's static files must not close their own tags")
    data = base64.b64encode(bundle).decode("ascii") if source == "embedded" else ""
    config = json.dumps({"source": source, "colour": colour}).replace("</", "<\\/")
    page = _static("viewer.html")
    for key, value in (
        ("{{TITLE}}", html.escape(title)),
        ("{{CSS}}", css),
        ("{{CONFIG}}", config),
        ("{{JS}}", js),
    ):
        page = page.replace(key, value)
    # the (large) data last, so no placeholder search runs through it
    return page.replace("{{DATA}}", data)


def write_html(
    path: str | os.PathLike[str], bundle: bytes, title: str, colour: str | None = None
) -> Path:
    """Write the self-contained page of ``bundle`` to ``path`` (atomically); return it."""
    path = Path(path).expanduser()
    if path.is_dir():
        raise ValueError(f"--html {str(path)!r} is a folder; give a file name such as run.html")
    if not path.parent.is_dir():
        raise ValueError(f"--html {str(path)!r}: folder {str(path.parent)!r} does not exist")
    with atomic(path) as tmp:
        Path(tmp).write_text(render_page("embedded", title, bundle, colour), encoding="utf-8")
    return path

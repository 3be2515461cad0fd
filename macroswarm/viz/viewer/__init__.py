"""The browser viewer: replay a finished run (served, or one offline HTML file), watch a live one.

* :func:`describe_run` checks a run folder and says what it holds;
* :func:`run_bundle` packs its samples (decimated in time past a byte budget) into one binary
  bundle of typed arrays;
* :func:`write_html` writes the self-contained page (``macroswarm view RUN --html FILE``);
* :class:`ViewerServer` serves the page and the bundle, or a :class:`LiveFeed` over a
  WebSocket (``macroswarm view RUN``; the live mode of ``macroswarm run``).

See docs/viewer.md.
"""

from .bundle import DEFAULT_MAX_BYTES, pack, run_bundle, unpack
from .live import LiveFeed
from .page import render_page, write_html
from .run import RunInfo, ViewerError, describe_run
from .server import ViewerServer

__all__ = [
    "DEFAULT_MAX_BYTES",
    "LiveFeed",
    "RunInfo",
    "ViewerError",
    "ViewerServer",
    "describe_run",
    "pack",
    "render_page",
    "run_bundle",
    "unpack",
    "write_html",
]

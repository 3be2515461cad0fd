"""The ``view`` command::

    macroswarm view RUN_DIR [--port P] [--host H] [--no-open] [--html FILE [--force]]
                    [--colour-by OUTPUT] [--max-mb M]

:func:`add_parser` adds the ``view`` sub-command to the ``macroswarm`` parser; :func:`main`
runs it (returns the exit status: 0, 2 for bad input with a message on stderr, 130 when
interrupted, 128 + the signal after SIGTERM or SIGHUP). ``python -m macroswarm.viz.viewer``
runs the same command on its own.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import signal
import sys
import time
import webbrowser
from pathlib import Path
from typing import Any

from .bundle import DEFAULT_MAX_BYTES, run_bundle
from .page import write_html
from .run import ViewerError, describe_run
from .server import ViewerServer


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``view`` to ``subparsers`` (what ``ArgumentParser.add_subparsers`` returned)."""
    p = subparsers.add_parser(
        "view",
        help="watch a finished run in the browser (or write it as one HTML file)",
        description="Serve a viewer for a finished run, or write one self-contained HTML file.",
    )
    configure(p)
    return p


def configure(p: argparse.ArgumentParser) -> None:
    """The ``view`` arguments, on any parser."""
    p.add_argument("run_dir", metavar="RUN_DIR", help="a run folder (`macroswarm run --out`)")
    p.add_argument(
        "--port", type=int, default=None, help="port to serve on (default 8765, else a free one)"
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default: local)")
    p.add_argument("--no-open", action="store_true", help="do not open a browser")
    p.add_argument(
        "--html", default=None, metavar="FILE", help="write one offline HTML file instead"
    )
    p.add_argument("--force", action="store_true", help="with --html: replace FILE if it exists")
    p.add_argument(
        "--colour-by", default=None, metavar="OUTPUT", help="colour at first by this output"
    )
    p.add_argument(
        "--max-mb",
        type=float,
        default=DEFAULT_MAX_BYTES / 2**20,
        help="data budget in MB; a larger run is shown at fewer time samples (default %(default)g)",
    )


def _check_extras(serving: bool) -> None:
    need = ["pyarrow"] + (["aiohttp"] if serving else [])
    missing = [m for m in need if importlib.util.find_spec(m) is None]
    if missing:
        raise ViewerError(
            f"the viewer needs {' and '.join(missing)}: pip install 'macroswarm[view]'"
        )


def check_file(option: str, path: str | Path, force: bool) -> Path:
    """The file ``option`` (``--html``, ``--gif``, ...) will write: refused when it exists
    (unless ``force``), is a folder, or its folder does not exist."""
    p = Path(path).expanduser()
    if not str(path).strip():
        raise ViewerError(f"{option} '': give a file name")
    if p.is_dir():
        raise ViewerError(f"{option} {str(p)!r} is a folder; give a file name")
    if not p.parent.is_dir():
        raise ViewerError(f"{option} {str(p)!r}: folder {str(p.parent)!r} does not exist")
    if (p.exists() or p.is_symlink()) and not force:
        raise ViewerError(
            f"{option} {str(p)!r} already exists; choose another name, or add --force to replace it"
        )
    return p


def stopped(e: KeyboardInterrupt) -> tuple[str | None, int]:
    """The signal that stopped a command (None: Ctrl-C) and its exit status: 130 for Ctrl-C,
    128 + the signal for ``Terminated`` (SIGTERM 143, SIGHUP 129)."""
    signum = getattr(e, "signum", None)
    if signum:
        return signal.Signals(signum).name, 128 + signum
    return None, 130


def run(args: argparse.Namespace) -> int:
    """The command's work; raises :class:`ViewerError` on bad input."""
    if args.force and args.html is None:
        raise ViewerError("--force goes with --html FILE (it replaces an existing FILE)")
    if args.html is not None:
        check_file("--html", args.html, args.force)
    _check_extras(serving=args.html is None)
    if not (math.isfinite(args.max_mb) and args.max_mb * 2**20 >= 1):
        raise ViewerError(f"--max-mb {args.max_mb:g}: must be a positive number of megabytes")
    if args.port is not None and not 0 <= args.port <= 65535:
        raise ViewerError(f"--port {args.port}: must be 0..65535 (0: any free port)")
    info = describe_run(args.run_dir)
    colour = args.colour_by
    names = ["id", *(f.name for f in info.fields)]
    if colour is not None and colour not in names:
        raise ViewerError(
            f"--colour-by {colour!r}: not recorded in this run; recorded: {', '.join(names)}"
        )
    colour = None if colour == "id" else colour
    bundle = run_bundle(info, int(args.max_mb * 2**20))
    if args.html is not None:
        try:
            path = write_html(args.html, bundle, info.title, colour)
        except (ValueError, OSError) as e:
            raise ViewerError(str(e)) from None
        print(f"wrote {path} ({path.stat().st_size / 2**20:.1f} MB): open it in a browser")
        return 0
    server = ViewerServer(
        bundle=bundle, title=info.title, host=args.host, port=args.port, colour=colour
    )
    url = server.start()
    if server.note:
        print(f"note: {server.note}", file=sys.stderr)
    print(f"serving {info.folder} at {url} (Ctrl-C to stop)", flush=True)
    if not args.no_open:
        webbrowser.open(url)
    try:
        while True:
            time.sleep(3600)
    finally:
        server.stop()


def main(args: argparse.Namespace) -> int:
    """Run ``view`` with parsed arguments; return the exit status."""
    try:
        return run(args)
    except ViewerError as e:
        print(f"macroswarm view: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        name, status = stopped(e)
        print("macroswarm view: stopped" + (f" ({name})" if name else ""), file=sys.stderr)
        return status

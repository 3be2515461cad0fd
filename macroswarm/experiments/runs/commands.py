"""What the experiment commands (``sweep``, ``plot``, ``reproduce``) share.

Each command's module exposes ``add_parser(subparsers)`` for the ``macroswarm`` command and a
``run(argv)`` for tests and ``python -m``; :func:`standalone` is that ``run``.
"""

from __future__ import annotations

import argparse
import signal
from collections.abc import Callable, Sequence
from typing import Any

from .progress import Terminated


def interrupt_on_sigterm(signum: int, frame: Any) -> None:
    """A SIGTERM / SIGHUP handler: stop like Ctrl-C (the finished batches are kept for a
    resume)."""
    raise Terminated(signum)


def interrupted_status(error: KeyboardInterrupt) -> int:
    """The exit status of a command stopped by ``error``: 128 + the signal (SIGTERM 143, SIGHUP
    129), 130 for Ctrl-C."""
    return 128 + error.signum if isinstance(error, Terminated) else 130


def stopped(error: KeyboardInterrupt) -> str:
    """How a command stopped by ``error`` says so: ``terminated (SIGTERM)`` (or SIGHUP) or
    ``interrupted`` (Ctrl-C), as ``macroswarm run`` does."""
    if isinstance(error, Terminated):
        return f"terminated ({signal.Signals(error.signum).name})"
    return "interrupted"


def standalone(adders: Sequence[Callable[[Any], Any]], argv: Sequence[str]) -> int:
    """Parse ``argv`` with the subcommands that ``adders`` add and run the chosen one's
    ``handler``; argparse's own exit (``--help``: 0, a usage error: 2) is returned."""
    parser = argparse.ArgumentParser(prog="macroswarm")
    sub = parser.add_subparsers(dest="command", required=True)
    for add in adders:
        add(sub)
    try:
        args = parser.parse_args(list(argv))
    except SystemExit as e:
        return int(e.code) if isinstance(e.code, int) else 2
    return int(args.handler(args))

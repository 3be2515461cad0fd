"""The ``macroswarm reproduce`` command (parsing and printing only; see :mod:`.driver`).

Usage::

    macroswarm reproduce lmcs2025 [--preset paper|artifact] [--quick | --tiny]
                         [--workers N | --scheduler ADDR | --threads N] [--max-replicas B]
                         [--out DIR]
                         [--backend numpy|jax]
                         [--no-figures] [--report-only]
                         [--publish DOC.md [--img-dir DIR] [--force]] [--json]

Exit status: 0 all done (the verdicts are in ``report.md``), 1 some cell raised (listed; the
rest is kept and the report written), 2 bad input (nothing run), 130 interrupted, 143
SIGTERM, 129 SIGHUP (the finished batches are kept: the same command resumes).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...files import jsonable
from ..runs.commands import interrupt_on_sigterm, interrupted_status, standalone, stopped
from ..sweeps.grid import ExperimentError


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``reproduce`` to the ``macroswarm`` command's subparsers; returns its parser."""
    from .driver import PAPERS
    from .lmcs2025.studies import PRESETS

    p = subparsers.add_parser(
        "reproduce",
        help="re-run a paper's evaluation and write report.md, claim by claim (resumable)",
    )
    p.add_argument("paper", metavar="PAPER", help=f"the paper: {', '.join(PAPERS)}")
    p.add_argument(
        "--preset",
        default="paper",
        help=f"'paper' (the text's parameters) or 'artifact' (the public artifact's): "
        f"{', '.join(PRESETS)}",
    )
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="few seeds, a subset of the cells")
    size.add_argument("--tiny", action="store_true", help="seconds on numpy (CI)")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="a local Dask cluster of N workers")
    g.add_argument("--scheduler", default=None, metavar="ADDR", help="a running Dask scheduler")
    g.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="N batches at once on this machine (default: 2 on JAX, 1 on numpy)",
    )
    p.add_argument(
        "--in-process",
        action="store_true",
        help="run the batches in threads of this process (default on JAX with 2+ batches at "
        "once: one worker process per batch, each pinned to a core)",
    )
    p.add_argument(
        "--max-replicas",
        type=int,
        default=None,
        metavar="B",
        help="replicas per batch at most (default: 64 on JAX, which keeps a batch's neighbour "
        "arrays near a core's cache; 512 on numpy)",
    )
    p.add_argument("--out", default=None, help="output folder (default runs/PAPER-PRESET[-SUBSET])")
    p.add_argument("--backend", choices=("numpy", "jax"), default="jax", help="array backend")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--report-only",
        action="store_true",
        help="run nothing: the figures and report of the cells OUT holds so far (marked partial)",
    )
    p.add_argument(
        "--publish",
        default=None,
        metavar="DOC.md",
        help="copy the report there (a file that exists must be an earlier report, or --force)",
    )
    p.add_argument("--img-dir", default="docs/img", help="with --publish: where the PNG figures go")
    p.add_argument(
        "--force",
        action="store_true",
        help="with --publish: replace DOC.md even if it is not a report of this command",
    )
    p.add_argument("--json", action="store_true", help="one summary object on stdout")
    p.set_defaults(handler=main)
    return p


def main(args: argparse.Namespace) -> int:
    """Run ``macroswarm reproduce``; returns the exit status."""
    from .driver import check_publish, publish, reproduce

    subset = "quick" if args.quick else ("tiny" if args.tiny else "full")
    out = Path(
        args.out or f"runs/{args.paper}-{args.preset}" + ("" if subset == "full" else f"-{subset}")
    )
    if args.in_process and (args.workers is not None or args.scheduler is not None):
        print(
            "macroswarm: error: --in-process runs the batches in this process; it cannot be "
            "combined with --workers or --scheduler (a Dask cluster's processes)",
            file=sys.stderr,
        )
        return 2
    if args.force and not args.publish:
        print(
            "macroswarm: error: --force goes with --publish DOC.md (it lets the report replace "
            "a file that is not an earlier report)",
            file=sys.stderr,
        )
        return 2
    old = signal.signal(signal.SIGTERM, interrupt_on_sigterm)
    try:
        if args.publish:  # before anything runs: a refused target costs no simulation
            check_publish(args.publish, args.img_dir, force=args.force)
        summary = reproduce(
            args.paper,
            args.preset,
            subset,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            threads=args.threads,
            processes=not args.in_process,
            backend=args.backend,
            progress=None if args.json and not sys.stderr.isatty() else sys.stderr,
            figures=not args.no_figures,
            max_replicas=args.max_replicas,
            run=not args.report_only,
        )
        if args.publish:
            prefix = f"repro-{args.preset}" + ("" if subset == "full" else f"-{subset}")
            summary["published"] = publish(
                out, args.publish, args.img_dir, prefix, force=args.force
            )
    except ExperimentError as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(
            f"macroswarm: {stopped(e)}; the finished batches are kept: run the same command to "
            f"resume (--out {out})",
            file=sys.stderr,
        )
        return interrupted_status(e)
    finally:
        signal.signal(signal.SIGTERM, old)
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        counts: dict[str, int] = {}
        for v in summary["findings"].values():
            counts[v] = counts.get(v, 0) + 1
        print(
            f"{args.paper} {args.preset} {subset}: {len(summary['studies'])} studies in "
            f"{summary['wall_s']:.0f} s; claims: "
            + ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))
            + f"; report: {summary['report']}"
        )
        for study, cells in summary["failed"].items():
            for k, err in cells.items():
                print(f"  {study}: cell {k} failed: {err}")
    return 1 if summary["failed"] else 0


def run(argv: Sequence[str]) -> int:
    """``macroswarm reproduce ...`` without the main command (tests, ``python -m``)."""
    return standalone([add_parser], argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(sys.argv[1:]))

"""The ``macroswarm sweep`` and ``macroswarm plot`` commands (parsing and printing only).

Usage::

    macroswarm sweep SCENARIO --grid KEY=V1,V2,... [--grid ...] [--one-at-a-time]
                     [--set KEY=VALUE ...] --seeds N [--seed S] [--duration T]
                     [--backend numpy|jax] [--workers N | --scheduler ADDR] [--out DIR]
                     [--keep-traces [KEY=V,...]] [--max-replicas B] [--max-runs N]
                     [--figures] [--json]
    macroswarm sweep FILE.toml [options above override the file, --grid key by key]
    macroswarm sweep --resume DIR [--keep-traces ...] [--max-runs N]
                     [--workers N | --scheduler ADDR] [--json]
    macroswarm plot DIR [--metric M ...] [--x KEY] [--hue KEY] [--out FOLDER] [--json]

A sweep of more than :data:`MAX_RUNS` runs (cells x seeds) is refused unless ``--max-runs``
allows it; ``--resume`` counts the whole experiment the same way. A ``--grid`` key is given
once; with a FILE.toml it replaces that key's values in the file's ``[grid]``.

Exit status: 0 when every cell is done, 1 when some cell raised (the others are kept, the
errors listed) or the run failed, 2 on bad input (nothing run), 130 when interrupted (the
finished batches are kept; ``--resume DIR`` goes on).
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ...files import default_out, jsonable
from ..runs.commands import interrupt_on_sigterm, interrupted_status, standalone, stopped
from .grid import Experiment, ExperimentError, count_cells, read_toml

MAX_RUNS = 10_000
"""Runs (cells x seeds) a sweep does at most unless ``--max-runs`` allows more: planning
builds every cell once and ``experiment.json`` lists every cell, so a grid of tens of
thousands of cells takes minutes before the first batch starts."""

_EXAMPLE = {"--grid": "loss=0,0.1,0.4", "--set": "n=100", "--keep-traces": "loss=0,noise=5"}


def _kv(item: str, opt: str) -> tuple[str, str]:
    key, sep, value = item.partition("=")
    if not sep or not key.strip():
        raise ExperimentError(
            f"{opt} {item!r}: expected KEY=VALUE, e.g. {opt} {_EXAMPLE.get(opt, 'loss=0')}"
        )
    return key.strip(), value.strip()


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``sweep`` to the ``macroswarm`` command's subparsers; returns its parser."""
    p = subparsers.add_parser(
        "sweep", help="run a scenario over a grid of parameters x seeds (resumable)"
    )
    p.add_argument(
        "target",
        nargs="?",
        metavar="SCENARIO|FILE.toml",
        help="a scenario from `macroswarm list`, or an experiment TOML file",
    )
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="values of one parameter (repeatable; the cells are their product)",
    )
    p.add_argument(
        "--one-at-a-time",
        action="store_true",
        help="vary each --grid key alone around the base instead of the product",
    )
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a fixed parameter value for every cell (the base)",
    )
    p.add_argument("--seeds", type=int, default=None, help="seeds per cell (default 1)")
    p.add_argument("--seed", type=int, default=None, help="base seed the cells' seeds derive from")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds")
    p.add_argument("--backend", choices=("numpy", "jax"), default=None, help="array backend")
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run on a local Dask cluster of N worker processes",
    )
    g.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDR",
        help="run on an existing Dask cluster (tcp://HOST:PORT)",
    )
    p.add_argument("--out", default=None, metavar="DIR", help="dataset folder")
    p.add_argument(
        "--resume", default=None, metavar="DIR", help="continue the experiment stored in DIR"
    )
    p.add_argument(
        "--keep-traces",
        action="append",
        nargs="?",
        const="all",
        default=None,
        metavar="KEY=V,...",
        help="keep full trajectories (all cells, or the cells matching KEY=V,...; repeatable)",
    )
    p.add_argument(
        "--max-replicas", type=int, default=None, help="replicas per batch at most (default 512)"
    )
    p.add_argument(
        "--max-runs",
        type=int,
        default=None,
        metavar="N",
        help=f"allow up to N runs (cells x seeds; default {MAX_RUNS}: a larger sweep is refused)",
    )
    p.add_argument("--figures", action="store_true", help="write the figures at the end")
    p.add_argument("--json", action="store_true", help="print one JSON summary to stdout")
    p.set_defaults(handler=main)
    return p


def add_plot_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``plot`` to the ``macroswarm`` command's subparsers; returns its parser."""
    p = subparsers.add_parser("plot", help="write the figures of a sweep's dataset")
    p.add_argument("dataset", metavar="DIR", help="a folder written by `macroswarm sweep`")
    p.add_argument("--metric", action="append", default=None, help="only this metric (repeat)")
    p.add_argument("--x", default=None, help="the heat map's x parameter")
    p.add_argument("--hue", default=None, help="one line per value of this parameter")
    p.add_argument("--out", default=None, metavar="FOLDER", help="default DIR/figures")
    p.add_argument("--json", action="store_true", help="print the files as JSON")
    p.set_defaults(handler=plot_main)
    return p


def _selectors(items: list[str] | None) -> bool | list[dict[str, str]]:
    if not items:
        return False
    if "all" in items:
        return True
    out = []
    for item in items:
        sel: dict[str, str] = {}
        for part in item.split(","):
            k, v = _kv(part, "--keep-traces")
            if k in sel:
                raise ExperimentError(
                    f"--keep-traces {item!r}: {k} given twice; a selector names each key once "
                    "(repeat --keep-traces to keep several cells)"
                )
            sel[k] = v
        out.append(sel)
    return out


def _check_size(d: dict[str, Any], limit: int | None) -> None:
    """Refuse a definition of more runs than ``limit`` (default :data:`MAX_RUNS`), counted
    before its cells are expanded."""
    if limit is not None and limit < 1:
        raise ExperimentError(f"--max-runs {limit}: must be >= 1")
    limit = MAX_RUNS if limit is None else limit
    cells = count_cells(d)
    seeds = d.get("seeds", 1)
    if not isinstance(seeds, int) or isinstance(seeds, bool) or seeds < 1:
        return  # (Experiment refuses it)
    runs = cells * seeds
    if runs > limit:
        raise ExperimentError(
            f"{cells} cells x {seeds} seeds = {runs} runs, more than the limit of {limit} "
            f"(planning builds every cell, every run is simulated and stored); give "
            f"--max-runs {runs} to run it anyway, or fewer values or seeds"
        )


def experiment_from_args(args: argparse.Namespace) -> Experiment:
    """The experiment the command line describes (ExperimentError on bad input, including a
    sweep of more runs than ``--max-runs`` / :data:`MAX_RUNS`)."""
    limit = getattr(args, "max_runs", None)
    keep = _selectors(args.keep_traces)
    if args.resume is not None:
        from .dataset import Dataset

        given = [
            opt
            for opt, v in (
                ("a scenario", args.target),
                ("--grid", args.grid),
                ("--set", args.sets),
                ("--out", args.out),
                ("--seeds", args.seeds),
                ("--seed", args.seed),
                ("--duration", args.duration),
                ("--backend", args.backend),
                ("--one-at-a-time", args.one_at_a_time),
            )
            if v not in (None, [], False)
        ]
        if given:
            raise ExperimentError(
                "--resume DIR continues the experiment stored there; give no "
                f"{', '.join(given)} with it (only --keep-traces, --max-runs, --max-replicas, "
                "--workers / --scheduler, --figures and --json)"
            )
        d = dict(Dataset(args.resume).read_meta()["definition"])
        if args.keep_traces:
            d["keep_traces"] = keep
        _check_size(d, limit)
        exp = Experiment.from_dict(d)
        return _checked(exp, "--keep-traces") if args.keep_traces else exp
    if not args.target:
        raise ExperimentError(
            "give a SCENARIO (see `macroswarm list`), a FILE.toml or --resume DIR"
        )
    over: dict[str, Any] = {}
    for k in ("seeds", "seed", "duration", "backend"):
        if getattr(args, k) is not None:
            over[k] = getattr(args, k)
    if keep:
        over["keep_traces"] = keep
    if args.target.endswith(".toml") or Path(args.target).is_file():
        base = read_toml(args.target)  # (checked by Experiment.from_dict, once merged)
        if "cells" in base and "grid" not in base:
            base["grid"], base["mode"] = base.pop("cells"), "list"
        base.setdefault("grid", {})
        if args.grid and not isinstance(base.get("grid"), dict):
            raise ExperimentError(
                f"{args.target} lists its cells; --grid adds to a product grid only"
            )
    else:
        base = {"scenario": args.target, "grid": {}}
    grid = dict(base.get("grid") or {}) if isinstance(base.get("grid"), dict) else base["grid"]
    given: dict[str, str] = {}
    for item in args.grid:  # a key of the file's [grid]: the command line's values replace it
        k, v = _kv(item, "--grid")
        if k in given:
            raise ExperimentError(
                f"--grid {k} given twice ({given[k]!r} and {item!r}); give each key once with "
                f"all its values, e.g. --grid {k}=V1,V2,V3"
            )
        given[k] = item
        vals = [x.strip() for x in v.split(",") if x.strip()]
        if not vals:
            raise ExperimentError(f"--grid {item!r}: no values; give KEY=V1,V2,...")
        grid[k] = vals
    base["grid"] = grid
    if args.one_at_a_time:
        base["mode"] = "one-at-a-time"
    sets = dict(base.get("base") or {})
    for item in args.sets:
        k, v = _kv(item, "--set")
        sets[k] = v
    base["base"] = sets
    base.update(over)
    if base.get("mode") is None:
        base.pop("mode", None)
    if isinstance(base.get("seeds"), int) and base["seeds"] < 1:
        raise ExperimentError(f"--seeds {base['seeds']}: need at least 1 seed per cell")
    _check_size(base, limit)
    where = "--keep-traces" if args.keep_traces else f"keep_traces (in {args.target})"
    return _checked(Experiment.from_dict(base), where)


def _checked(exp: Experiment, where: str) -> Experiment:
    """``exp``, unless a ``keep_traces`` selector (given as ``where`` says) matches none of
    its cells."""
    bad = exp.unmatched_traces()
    if bad:
        raise ExperimentError(f"{where} {bad[0]}; give values of the grid, or drop it")
    return exp


def main(args: argparse.Namespace) -> int:
    """Run ``macroswarm sweep``; returns the exit status."""
    from .batching import MAX_REPLICAS
    from .sweep import run_sweep

    out: Path | None = None
    try:
        exp = experiment_from_args(args)
        out = Path(args.resume or args.out or default_out(f"sweep-{exp.scenario}"))
        if args.max_replicas is not None and args.max_replicas < 1:
            raise ExperimentError(f"--max-replicas {args.max_replicas}: must be >= 1")
        old = signal.signal(signal.SIGTERM, interrupt_on_sigterm)
        try:
            summary = run_sweep(
                exp,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                max_replicas=args.max_replicas or MAX_REPLICAS,
                progress=None if args.json and not sys.stderr.isatty() else sys.stderr,
            )
        finally:
            signal.signal(signal.SIGTERM, old)
        if args.figures and summary["done"]:
            from .figures import write_figures

            summary["figures"] = write_figures(out)
    except ExperimentError as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        print(
            f"macroswarm: {stopped(e)}; the finished batches are kept: resume with "
            f"`macroswarm sweep --resume {out}`",
            file=sys.stderr,
        )
        return interrupted_status(e)
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        print(
            f"{exp.name}: {summary['done']}/{summary['cells']} cells x {exp.seeds} seeds done "
            f"({summary['skipped']} before), {summary['batches']} batch(es), "
            f"{summary['wall_s']:.1f} s; dataset: {summary['out']}"
        )
        for k, err in summary["failed"].items():
            print(f"  cell {k} failed: {err}")
    return 1 if summary["failed"] else 0


def plot_main(args: argparse.Namespace) -> int:
    """Run ``macroswarm plot``; returns the exit status."""
    from .figures import write_figures

    try:
        files = write_figures(args.dataset, args.out, metrics=args.metric, x=args.x, hue=args.hue)
    except ExperimentError as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({"files": files}))
    else:
        for f in files:
            print(f)
    return 0


def run(argv: Sequence[str]) -> int:
    """``macroswarm sweep|plot ...`` without the main command (tests, ``python -m``)."""
    return standalone([add_parser, add_plot_parser], argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(run(sys.argv[1:]))

"""The ``macroswarm tune`` command (parsing and printing; the work is :func:`.tune.tune`).

Usage::

    macroswarm tune SCENARIO --param NAME=LO..HI [--param ...] --objective METRIC[:GOAL]
                    --steps K --seeds B [--method adam|grid] [--lr LR] [--start NAME=X ...]
                    [--tolerance TOL] [--set KEY=VALUE ...] [--duration T] [--seed S]
                    [--out DIR] [--json]

Writes into a new folder (``runs/tune-SCENARIO-<date>-<time>`` unless ``--out``, which must not
exist or be empty), atomically: ``tune.csv`` (one row per run: step, each parameter, the
metric, the loss, each gradient component, wall seconds), ``tune.json`` (the settings, the
best row, the step the target was reached at) and ``tune.png`` (metric and parameters per
step; needs matplotlib, the ``[sim]`` extra). Exit status 0, 2 on bad input (nothing written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, TextIO

from ..experiments.runs.run import RunConfigError
from ..files import OutputError, Staging, default_out, jsonable, write_json
from ..scenarios import parse_sets
from .tune import METHODS, Objective, TuneError, TuneResult, parse_range, tune


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``tune`` to the ``macroswarm`` command's subparsers (with its handler); returns it."""
    p = subparsers.add_parser(
        "tune", help="tune a scenario's float parameters by gradient through its runs (Adam)"
    )
    p.add_argument("scenario", metavar="SCENARIO", help="a scenario from `macroswarm list`")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=LO..HI",
        help="a float parameter to tune and its range (repeatable)",
    )
    p.add_argument(
        "--objective",
        required=True,
        metavar="METRIC[:GOAL]",
        help="a metric of the scenario; GOAL: min (default), max or a target value",
    )
    p.add_argument("--steps", type=int, default=20, help="Adam steps or grid points (runs)")
    p.add_argument("--seeds", type=int, default=4, help="replicas per run, one batch (B)")
    p.add_argument("--method", choices=METHODS, default="adam", help="adam (default) or grid")
    p.add_argument("--lr", type=float, default=0.1, help="Adam's learning rate, range units")
    p.add_argument(
        "--start", action="append", default=[], metavar="NAME=X", help="Adam's first point"
    )
    p.add_argument("--tolerance", type=float, default=None, help="report the first step within TOL")
    p.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="fixed"
    )
    p.add_argument("--duration", type=float, default=None, help="simulated seconds per run")
    p.add_argument("--seed", type=int, default=0, help="the first replica's seed")
    p.add_argument("--out", default=None, metavar="DIR", help="the result folder")
    p.add_argument("--json", action="store_true", help="print one JSON summary to stdout")
    p.set_defaults(handler=main)
    return p


class _Bar:
    """A progress bar on a terminal (one line per run elsewhere)."""

    def __init__(self, stream: TextIO | None) -> None:
        self.stream = stream

    def __call__(self, step: int, steps: int, row: dict[str, Any]) -> None:
        if self.stream is None:
            return
        params = " ".join(f"{k}={v:.4g}" for k, v in row["params"].items())
        done = int(20 * step / steps)
        text = (
            f"[{'#' * done}{'.' * (20 - done)}] {step}/{steps} {params} "
            f"metric={row['metric']:.5g} ({row['wall_s']:.1f} s)"
        )
        tty = getattr(self.stream, "isatty", lambda: False)()
        end = "\n" if not tty or step == steps else ""
        self.stream.write(("\r" if tty else "") + text + end)
        self.stream.flush()


def _starts(items: list[str]) -> dict[str, float]:
    try:
        raw = parse_sets(items, example="alpha=0.5")
        return {k: float(v) for k, v in raw.items()}
    except ValueError as e:
        raise TuneError(f"--start: {e}") from None


def write_result(folder: str | Path, result: TuneResult) -> Path:
    """Write ``tune.csv``, ``tune.json`` and (with matplotlib) ``tune.png`` into the new or
    empty ``folder``, all or nothing (a staging folder renamed at the end)."""
    staging = Staging(folder)
    with staging as tmp:
        names = list(result.rows[0]["params"])
        head = ["step", *names, "metric", "loss", *[f"d_{n}" for n in names], "wall_s"]
        lines = [",".join(head)]
        for r in result.rows:
            grad = r["gradient"] or {}
            vals = [
                r["step"],
                *[r["params"][n] for n in names],
                r["metric"],
                r["loss"],
                *[grad.get(n, "") for n in names],
                r["wall_s"],
            ]
            lines.append(",".join(repr(v) if isinstance(v, float) else str(v) for v in vals))
        (tmp / "tune.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
        summary = {**result.config, "best": result.best, "reached_at": result.reached_at}
        write_json(tmp / "tune.json", summary)
        _plot(tmp / "tune.png", result, names)
        return staging.commit()


def _plot(path: Path, result: TuneResult, names: list[str]) -> None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    steps = [r["step"] for r in result.rows]
    fig, axes = plt.subplots(1 + len(names), 1, figsize=(6, 2.2 * (1 + len(names))), sharex=True)
    axes[0].plot(steps, [r["metric"] for r in result.rows], "o-")
    axes[0].set_ylabel(result.config["objective"].split(":")[0])
    goal = result.config["objective"].split(":")[1]
    if goal not in ("min", "max"):
        axes[0].axhline(float(goal), color="k", ls="--", lw=1)
    for ax, n in zip(axes[1:], names, strict=True):
        ax.plot(steps, [r["params"][n] for r in result.rows], "o-")
        ax.set_ylabel(n)
    axes[-1].set_xlabel(f"step ({result.config['method']}, {result.config['seeds']} seeds)")
    fig.suptitle(f"tune {result.config['scenario']}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(args: argparse.Namespace) -> int:
    """Run ``macroswarm tune``; returns the exit status."""
    try:
        ranges = [parse_range(t) for t in args.param]
        objective = Objective.parse(args.objective)
        try:
            sets = parse_sets(args.sets) if args.sets else {}
        except ValueError as e:
            raise TuneError(str(e)) from None
        if args.seeds < 1:
            raise TuneError(f"--seeds {args.seeds}: need at least 1")
        out = Path(args.out) if args.out else default_out(f"tune-{args.scenario}")
        if out.exists() and (not out.is_dir() or any(out.iterdir())):
            raise OutputError(f"--out {str(out)!r} exists and is not an empty folder")
        result = tune(
            args.scenario,
            ranges,
            objective,
            steps=args.steps,
            seeds=args.seeds,
            method=args.method,
            sets=sets,
            duration=args.duration,
            seed=args.seed,
            learning_rate=args.lr,
            start=_starts(args.start),
            tolerance=args.tolerance,
            progress=_Bar(None if args.json and not sys.stderr.isatty() else sys.stderr),
        )
        folder = write_result(out, result)
    except (RunConfigError, OutputError) as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    summary = {"out": str(folder.resolve()), "best": result.best, "reached_at": result.reached_at}
    if args.json:
        print(json.dumps(jsonable(summary)))
    else:
        b = result.best
        params = ", ".join(f"{k} = {v:.6g}" for k, v in b["params"].items())
        print(
            f"tune {result.config['scenario']}: best {params}: {objective.metric} = "
            f"{b['metric']:.6g} (step {b['step']} of {len(result.rows)})"
        )
        if result.reached_at is not None:
            print(f"  target reached at step {result.reached_at}")
        print(f"results: {summary['out']}")
    return 0


__all__ = ["add_parser", "main", "write_result"]

"""The ``macroswarm`` command: list, run, rerun and demo scenarios (parsing and printing only).

Usage::

    macroswarm list [-v]
    macroswarm run SCENARIO [--set key=value ...] [--seed S] [--replicas B] [--duration T]
                   [--backend auto|numpy|jax] [--live [--port P] [--no-open]] [--out DIR] [--json]
    macroswarm rerun RUN_DIR [--out DIR] [--json]
    macroswarm demo [the options of run]
    macroswarm sweep EXPERIMENT.toml ... / macroswarm plot DATASET ...   (docs/experiments.md)
    macroswarm reproduce lmcs2025 [--preset paper|artifact] [--quick|--tiny] (docs/reproduction.md)
    macroswarm view RUN_DIR [--html FILE] / macroswarm render RUN_DIR ... (docs/viewer.md)
    macroswarm device ... / macroswarm swarm-local ...                   (docs/runtime.md)

``SCENARIO`` is a name from ``macroswarm list`` or a Python file ``path/to/file.py[:NAME]``.
The work is :func:`macroswarm.experiments.run_scenario`'s. Exit status: 0 (done; a picture that
failed is a warning, the data is kept), 2 (bad input: nothing ran, nothing written), 1 (the run
failed: nothing written), 130 (Ctrl-C), 143 (SIGTERM) or 129 (SIGHUP: the terminal closed):
nothing written.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from . import __version__
from .engine.jax_cache import jax_cache_dir
from .experiments.runs.live import LiveRun
from .experiments.runs.progress import Terminated
from .experiments.runs.run import BACKENDS, RunConfigError, prepare, read_run, rerun, run_scenario
from .files import OutputError, default_out, jsonable, symlink_loop
from .scenarios import Scenario, load_errors, scenarios
from .scenarios import parse_sets as scenario_sets

DEMO = "demo-vshape"
"""The scenario ``macroswarm demo`` runs."""

JAX_NOTE = (
    "jax runs the whole simulation jitted (pip install 'macroswarm[jax]'); choosing it switches "
    "the whole process to 64-bit JAX (jax_enable_x64) and caches compiled programs in "
    "$XDG_CACHE_HOME/macroswarm/jax (MACROSWARM_JAX_CACHE=DIR or off)"
)

__all__ = ["DEMO", "UsageError", "jax_cache_dir", "main", "parse_sets"]


class UsageError(Exception):
    """Bad input: reported on stderr, exit status 2, nothing written."""


# -- parsing -------------------------------------------------------------------------------


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written (they hold examples)."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="macroswarm",
        description="Field-based swarm programming (MacroSwarm): run the ready scenarios.",
        epilog=(
            "examples:\n"
            "  macroswarm list -v\n"
            "  macroswarm run v-shape --set opening=60 --duration 300 --out runs/v\n"
            "  macroswarm run my_scenarios.py:patrol --backend jax\n"
            "  macroswarm rerun runs/v --out runs/v-again\n"
            "  macroswarm demo"
        ),
        formatter_class=_Formatter,
    )
    p.add_argument("--version", action="version", version=f"macroswarm {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", title="commands")

    ls = sub.add_parser("list", help="the registered scenarios, one line each")
    ls.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also their default duration, parameters, metrics and recorded columns",
    )

    run = sub.add_parser(
        "run",
        help="run a scenario and write its results",
        description="Run a scenario and write its results into a new folder (see docs/cli.md).",
    )
    run.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a name from `macroswarm list`, or a Python file path/to/file.py[:NAME]",
    )
    _run_options(run)

    again = sub.add_parser(
        "rerun",
        help="repeat a run from its folder (same scenario, parameters, settings)",
        description="Repeat the run saved in RUN_DIR (its run.json) into a new folder; numpy "
        "gives identical Parquet data.",
    )
    again.add_argument("run_dir", metavar="RUN_DIR", help="a folder written by `macroswarm run`")
    _out_options(again)

    demo = sub.add_parser(
        "demo",
        help=f"run the showcase ({DEMO}) and say where its picture is",
        description=f"Run the showcase scenario {DEMO} (same options as run).",
    )
    _run_options(demo)
    _extensions(sub)
    return p


def _extensions(sub: Any) -> None:
    """The commands that live with their packages: sweeps, the reproduction, the viewer,
    tuning, the device runtime."""
    from .experiments.reproduce import cli as reproduce_cli
    from .experiments.sweeps import cli as sweep_cli
    from .learn import cli as learn_cli
    from .runtime import cli as runtime_cli
    from .viz.viewer import cli as viewer_cli
    from .viz.viewer import render as viewer_render

    sweep_cli.add_parser(sub)
    sweep_cli.add_plot_parser(sub)
    reproduce_cli.add_parser(sub)
    sub.choices["reproduce"].set_defaults(handler=reproduce_cli.main)
    viewer_cli.add_parser(sub).set_defaults(handler=viewer_cli.main)
    viewer_render.add_parser(sub).set_defaults(handler=viewer_render.main)
    learn_cli.add_parser(sub)
    runtime_cli.add_parser(sub)
    for name in ("device", "swarm-local"):
        sub.choices[name].set_defaults(handler=runtime_cli.main)


def _run_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a scenario parameter (repeatable; `macroswarm list -v` shows them and their "
        "defaults)",
    )
    p.add_argument(
        "--seed", type=int, default=0, help="seed of replica 0; replica b gets S+b (default: 0)"
    )
    p.add_argument(
        "--replicas",
        type=int,
        default=None,
        help="number of replicas B (default: the scenario's, 1 for all ready ones)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="simulated seconds (default: the scenario's, see `macroswarm list -v`)",
    )
    p.add_argument(
        "--backend",
        choices=BACKENDS,
        default="auto",
        help="array backend (default: auto: JAX when it is installed and the run is large or "
        "long enough to pay back compiling it, numpy otherwise; the choice and why are "
        f"printed and saved in run.json); {JAX_NOTE}",
    )
    p.add_argument(
        "--live",
        action="store_true",
        help="watch the run in the browser while it runs (pause/resume from the page; "
        "see docs/viewer.md)",
    )
    p.add_argument(
        "--port",
        type=int,
        default=None,
        help="with --live: port of the page (default 8765, else a free one; 0: any free one)",
    )
    p.add_argument("--no-open", action="store_true", help="with --live: do not open a browser")
    _out_options(p)


def _out_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="results folder, must not exist or be empty (default: runs/NAME-YYYYmmdd-HHMMSS)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")


def parse_sets(items: Sequence[str]) -> dict[str, str]:
    """``["k=v", ...]`` → ``{"k": "v"}``; UsageError on a malformed item or a key given twice."""
    try:
        return scenario_sets(items)
    except ValueError as e:
        raise UsageError(str(e)) from None


# -- printing ------------------------------------------------------------------------------


def _print_summary(s: dict[str, Any], stream: TextIO) -> None:
    st = s["settings"]
    print(
        f"{s['scenario']}: {st['duration']:g} s simulated, {st['replicas']} replica(s), "
        f"{st['backend']}, in {s['wall_s']:.1f} s",
        file=stream,
    )
    width = max((len(k) for k in s["metrics"]), default=0)
    for k, v in s["metrics"].items():
        shown = "n/a" if v is None else f"{v:.4g}"
        print(f"  {k:<{width}} = {shown}  (final, mean over replicas)", file=stream)
    print(f"results: {s['out']}", file=stream)
    if "trace.png" in s["files"]:
        print(f"picture: {Path(s['out']) / 'trace.png'}", file=stream)


def _check_extras() -> None:
    """Results need pyarrow (Parquet): the ``sim`` extra (matplotlib, for the picture, too)."""
    if importlib.util.find_spec("pyarrow") is None:
        raise UsageError("writing results needs pyarrow: pip install 'macroswarm[sim]'")


def _out(args: argparse.Namespace, name: str) -> Path:
    if args.out is not None and not args.out.strip():
        raise UsageError("--out '': give a folder name (e.g. --out runs/first)")
    out = (
        Path(args.out)
        if args.out
        else default_out(Path(name).stem if name.endswith(".py") else name)
    )
    loop = symlink_loop(out)
    if loop is not None:
        raise UsageError(
            f"--out {args.out!r}: {str(loop)!r} is a symbolic link loop (it points back to "
            "itself); remove the link or choose another --out"
        )
    return out


def _report(summary: dict[str, Any], args: argparse.Namespace) -> int:
    for w in summary.get("warnings", ()):
        print(f"macroswarm: warning: {w}", file=sys.stderr)
    if args.json:
        print(json.dumps(jsonable(summary)), file=sys.stdout)
    else:
        _print_summary(summary, sys.stdout)
    return 0


def _progress_stream(args: argparse.Namespace) -> TextIO | None:
    return None if args.json and not sys.stderr.isatty() else sys.stderr


def cmd_run(args: argparse.Namespace, spec: str | Scenario, sets: Sequence[str] = ()) -> int:
    """``macroswarm run`` (and ``demo``): everything is checked first, then run and saved."""
    _check_extras()
    settings = {
        "seed": args.seed,
        "replicas": args.replicas,
        "duration": args.duration,
        "backend": args.backend,
    }
    sc, _, _ = prepare(spec, parse_sets(sets), settings)  # bad input: before any folder name
    summary = run_scenario(
        spec,
        parse_sets(sets),
        settings,
        _out(args, sc.name),
        progress=_progress_stream(args),
        live=_live(args),
    )
    return _report(summary, args)


def _live(args: argparse.Namespace) -> LiveRun | None:
    """``--live [--port P] [--no-open]``: the page's address goes to stderr."""
    if not args.live:
        if args.port is not None or args.no_open:
            raise UsageError("--port and --no-open go with --live")
        return None

    def announce(line: str) -> None:
        print(f"macroswarm: {line}", file=sys.stderr, flush=True)

    return LiveRun(port=args.port, open_browser=not args.no_open, announce=announce)


def cmd_rerun(args: argparse.Namespace) -> int:
    """``macroswarm rerun RUN_DIR``: the same configuration into a new folder."""
    _check_extras()
    cfg = read_run(args.run_dir)
    summary = rerun(args.run_dir, _out(args, cfg["scenario"]), progress=_progress_stream(args))
    return _report(summary, args)


def _range(p: Any) -> str:
    if p.choices:
        return f" {{{', '.join(map(str, p.choices))}}}"
    lo, hi = p.bounds()
    if lo is None:
        return ""
    return f" [{lo:g}..{hi:g}]"


def cmd_list(args: argparse.Namespace) -> int:
    """``macroswarm list``: one line per scenario (``-v``: everything about each)."""
    all_ = scenarios()
    width = max((len(n) for n in all_), default=0)
    for name, sc in all_.items():
        print(f"{name:<{width}}  {sc.summary}")
        if not args.verbose:
            continue
        print(f"    default duration: {sc.duration:g} s, replicas: {sc.replicas}")
        print("    parameters:")
        for k, p in sc.params.items():
            print(f"      {k}={p.default!r}  ({p.type.__name__}{_range(p)}) {p.help}")
        print("    metrics (final values in outcome.json, all samples in metrics.parquet):")
        for k, text in sc.metrics.items():
            print(f"      {k}: {text}")
        print("    samples.parquet columns: time, replica, device, alive, x, y, z, and")
        for k, text in sc.columns.items():
            print(f"      {k}: {text}")
        if not sc.columns:
            print("      (no other column)")
    return 0


# -- the entry point -------------------------------------------------------------------------


STOP_SIGNALS = tuple(getattr(signal, n) for n in ("SIGTERM", "SIGHUP") if hasattr(signal, n))
"""Signals that stop a command like Ctrl-C (cleaning up), with exit status 128 + the signal."""


def _on_signal(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


def _dispatch(args: argparse.Namespace) -> int:
    handler = getattr(args, "handler", None)
    if handler is not None:  # a command of experiments, viz or runtime
        return int(handler(args))
    if args.command == "list":
        return cmd_list(args)
    if args.command == "demo":
        return cmd_run(args, DEMO, args.sets)
    if args.command == "rerun":
        return cmd_rerun(args)
    return cmd_run(args, args.scenario, args.sets)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``macroswarm`` console script; returns the exit status."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # argparse: --help (0) or a usage error (2), already printed
        return int(e.code) if isinstance(e.code, int) else 2
    if args.command is None:  # bare `macroswarm`: the help, with the commands
        parser.print_help(sys.stdout)
        return 0
    for mod, err in load_errors().items():
        print(
            f"macroswarm: warning: scenario module {mod!r} failed to load: {err}", file=sys.stderr
        )
    previous: dict[int, Any] = {}
    try:
        for sig in STOP_SIGNALS:
            old = signal.signal(sig, _on_signal)
            if old is not None:  # None: set outside Python, cannot be put back
                previous[sig] = old
    except ValueError:  # not the main thread: leave the signals alone
        pass
    try:
        status = _dispatch(args)
        sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
        return status
    except BrokenPipeError:  # `macroswarm list -v | head`: the reader has gone, say nothing
        with contextlib.suppress(OSError, ValueError):
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a command that lost its reader
    except (UsageError, RunConfigError, OutputError) as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    except Terminated as e:
        name = signal.Signals(e.signum).name
        print(f"macroswarm: terminated ({name}); nothing written", file=sys.stderr)
        return 128 + e.signum
    except KeyboardInterrupt:
        print("macroswarm: interrupted; nothing written", file=sys.stderr)
        return 130
    except Exception as e:  # a failure while building, running or saving
        running = args.command in ("run", "demo", "rerun")
        what = "the run failed, nothing written" if running else f"{args.command} failed"
        print(f"macroswarm: error: {what}: {type(e).__name__}: {e}", file=sys.stderr)
        if os.environ.get("MACROSWARM_DEBUG"):
            raise
        return 1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

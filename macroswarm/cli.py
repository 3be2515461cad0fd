"""The ``macroswarm`` command: list, run and demo the registered scenarios.

Usage::

    macroswarm list [-v]
    macroswarm run SCENARIO [--set key=value ...] [--seed S] [--replicas B] [--duration T]
                   [--backend numpy|jax] [--out DIR] [--json]
    macroswarm demo [--out DIR] [--backend numpy|jax] [--json]

``run`` writes the results (Parquet samples, the resolved configuration as JSON, a PNG trace of
the trajectories) into a staging folder next to ``--out`` and renames it into place when
everything is written: a failed run leaves nothing at ``--out``. Bad input exits with status 2
and a message on stderr; a failure while running exits with status 1.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from . import __version__
from .experiments.progress import run_with_progress
from .files import OutputError, Staging, check_target, jsonable, write_json
from .scenarios import RUN_SETTINGS, Scenario, get, load_errors, scenarios

DEMO = "demo-vshape"
"""The scenario ``macroswarm demo`` runs."""

BACKENDS = ("numpy", "jax")


class UsageError(Exception):
    """Bad input: reported on stderr, exit status 2, nothing written."""


# -- parsing -------------------------------------------------------------------------------


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="macroswarm",
        description="Field-based swarm programming (MacroSwarm): run the ready scenarios.",
    )
    p.add_argument("--version", action="version", version=f"macroswarm {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    ls = sub.add_parser("list", help="the registered scenarios, one line each")
    ls.add_argument("-v", "--verbose", action="store_true", help="also list their parameters")

    run = sub.add_parser("run", help="run a scenario and write its results")
    run.add_argument("scenario", metavar="SCENARIO", help="a name from `macroswarm list`")
    run.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a scenario parameter (repeatable; `macroswarm list -v` shows them)",
    )
    _common(run)
    run.add_argument("--seed", type=int, default=0, help="seed of replica 0 (replica b: S+b)")
    run.add_argument("--replicas", type=int, default=None, help="number of replicas B")
    run.add_argument("--duration", type=float, default=None, help="simulated seconds")

    demo = sub.add_parser("demo", help=f"run the showcase ({DEMO}) on its defaults")
    _common(demo)
    return p


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=BACKENDS, default="numpy", help="array backend")
    p.add_argument("--out", default=None, metavar="DIR", help="results folder (must not exist)")
    p.add_argument("--json", action="store_true", help="print one JSON object to stdout")


def parse_sets(items: Sequence[str]) -> dict[str, str]:
    """``["k=v", ...]`` → ``{"k": "v"}`` (later ones win); UsageError on a malformed item."""
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set n=100")
        out[key] = value.strip()
    return out


def _settings(sc: Scenario, args: argparse.Namespace) -> dict[str, Any]:
    replicas = sc.replicas if getattr(args, "replicas", None) is None else args.replicas
    duration = sc.duration if getattr(args, "duration", None) is None else args.duration
    seed = getattr(args, "seed", 0)
    if replicas < 1:
        raise UsageError(f"--replicas {replicas}: must be >= 1")
    if not (math.isfinite(duration) and duration > 0):
        raise UsageError(f"--duration {duration}: must be a positive number of seconds")
    if seed < 0:
        raise UsageError(f"--seed {seed}: must be >= 0")
    if args.backend == "jax" and importlib.util.find_spec("jax") is None:
        raise UsageError("--backend jax needs JAX: pip install 'macroswarm[jax]'")
    return {"seed": seed, "replicas": replicas, "duration": duration, "backend": args.backend}


def _scenario(name: str) -> Scenario:
    try:
        return get(name)
    except KeyError as e:
        raise UsageError(e.args[0]) from None


def _resolve(sc: Scenario, sets: dict[str, str]) -> dict[str, Any]:
    try:
        return sc.resolve(sets)
    except KeyError as e:
        raise UsageError(e.args[0]) from None
    except ValueError as e:
        raise UsageError(f"--set {e}") from None


# -- running -------------------------------------------------------------------------------


def _final_metrics(result: Any) -> tuple[dict[str, float | None], dict[str, list]]:
    mean: dict[str, float | None] = {}
    per: dict[str, list] = {}
    for name, series in dict(getattr(result, "metrics", {}) or {}).items():
        a = np.asarray(series, dtype=float)
        if a.size == 0:
            mean[name], per[name] = None, []
            continue
        last = a[-1] if a.ndim >= 1 else a
        last = np.atleast_1d(last)
        finite = last[np.isfinite(last)]
        mean[name] = float(finite.mean()) if finite.size else None
        per[name] = [float(x) if np.isfinite(x) else None for x in last]
    return mean, per


def _world(sim: Any, duration: float) -> dict[str, Any]:
    """Obstacles and alarms of replica 0 for the picture (empty when there are none)."""
    env = getattr(sim, "environment", None)
    out: dict[str, Any] = {}
    if env is None:
        return out
    try:
        static = env.resolve(np.asarray(sim.seeds, dtype=np.uint64), sim.n, duration)
    except (AttributeError, TypeError, ValueError):
        return out
    for comp in getattr(env, "components", ()):
        data = static.get(getattr(comp, "name", None), {})
        if "centers" in data:
            out["obstacles"] = np.asarray(data["centers"])[0]
            out["obstacle_radius"] = data.get("radii")
        if "positions" in data and "times" in data:
            spawned = np.asarray(data["times"])[0] <= duration
            out["points"] = np.asarray(data["positions"])[0][spawned]
    return out


def _trace(result: Any, sim: Any, path: Path, title: str, duration: float) -> None:
    from .viz import trace

    positions = np.concatenate([result.initial_positions[None], result.positions])
    alive = result.alive
    alive = np.concatenate([np.ones((1,) + alive.shape[1:], dtype=bool), alive])
    times = np.concatenate([[0.0], result.times])
    trace.save_trace(
        path, positions, alive=alive, times=times, title=title, **_world(sim, duration)
    )


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def _check_timing(sim: Any, duration: float, run_kwargs: dict[str, Any]) -> None:
    """The duration must be whole ticks and whole sampling periods: say so before running."""
    dt = float(getattr(sim, "dt", 0.0) or 0.0)
    every = float(run_kwargs.get("record_every") or dt)
    if dt <= 0:
        return
    for what, q, hint in (
        ("a whole number of ticks", duration / dt, f"dt = {dt:g} s"),
        ("a whole number of samples", duration / every, f"record_every = {every:g} s"),
    ):
        if abs(q - round(q)) > 1e-6 * max(1.0, abs(q)) or round(q) < 1:
            good = max(1, round(q)) * (dt if "ticks" in what else every)
            raise UsageError(
                f"--duration {duration:g}: must be {what} ({hint}); try --duration {good:g}"
            )


def jax_cache_dir() -> Path | None:
    """Where the command keeps JAX's compiled programs between runs, or None for nowhere.

    ``MACROSWARM_JAX_CACHE``: unset → ``$XDG_CACHE_HOME/macroswarm/jax`` (else
    ``~/.cache/macroswarm/jax``); ``off`` (or ``0``, or empty) → no cache; anything else → that
    folder. A second run of the same scenario and shapes then skips compilation (measured: a
    B = 80 v-shape run of 1000 s, 13.2 s → 7.7 s).
    """
    value = os.environ.get("MACROSWARM_JAX_CACHE")
    if value is not None:
        return None if value.strip().lower() in ("", "0", "off", "no", "false") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "macroswarm" / "jax"


def _use_jax_cache() -> None:
    """Turn on JAX's persistent compilation cache (once; never over a user's own setting)."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return
    folder = jax_cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # an unwritable cache is no reason to fail a run: compile as usual
        return
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def execute(
    sc: Scenario,
    params: dict[str, Any],
    settings: dict[str, Any],
    out: Path,
    *,
    progress: TextIO | None,
) -> dict[str, Any]:
    """Build, run and save one scenario run into ``out`` (atomically); return its summary.

    The samples stream to Parquet in a staging folder (``Simulation.run(out=...)`` writes
    ``samples.parquet``, ``metrics.parquet``, ``initial.parquet`` and the simulation's
    resolved ``config.json``); ``run.json`` (the scenario, its resolved parameters, the
    settings and the final metrics) and ``trace.png`` are added, then the folder is renamed
    to ``out``.
    """
    t0 = time.perf_counter()
    if settings["backend"] == "jax":
        _use_jax_cache()
    sim, run_kwargs = sc.build({**params, **settings})
    run_kwargs = {k: v for k, v in dict(run_kwargs).items() if k not in (*RUN_SETTINGS, "out")}
    duration = settings["duration"]
    _check_timing(sim, duration, run_kwargs)
    staging = Staging(out)
    with staging as tmp:
        result = run_with_progress(
            sim, duration, {**run_kwargs, "out": tmp}, stream=progress, label=sc.name
        )
        wall = time.perf_counter() - t0
        metrics, per_replica = _final_metrics(result)
        summary = {
            "scenario": sc.name,
            "params": params,
            "settings": settings,
            "metrics": metrics,
            "metrics_per_replica": per_replica,
            "wall_s": round(wall, 3),
            "macroswarm": __version__,
        }
        write_json(tmp / "run.json", summary)
        title = f"{sc.name}: {duration:g} s, replica 0 of {settings['replicas']}"
        _trace(result, sim, tmp / "trace.png", title, duration)
        files = _files(tmp)
        final = staging.commit()
    summary["out"] = str(final)
    summary["files"] = files
    return summary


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
    print(f"picture: {Path(s['out']) / 'trace.png'}", file=stream)


def _default_out(name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{name}-{stamp}"
    out, i = base, 1
    while out.exists():
        out, i = Path(f"{base}-{i}"), i + 1
    return out


def _check_extras() -> None:
    """Results need pyarrow (Parquet) and matplotlib (the trace): the ``sim`` extra."""
    import importlib.util

    missing = [m for m in ("pyarrow", "matplotlib") if importlib.util.find_spec(m) is None]
    if missing:
        raise UsageError(
            f"writing results needs {' and '.join(missing)}: pip install 'macroswarm[sim]'"
        )


def cmd_run(args: argparse.Namespace, name: str, sets: Sequence[str] = ()) -> int:
    """``macroswarm run`` (and ``demo``): validate everything, then run and save."""
    _check_extras()
    sc = _scenario(name)
    params = _resolve(sc, parse_sets(sets))
    settings = _settings(sc, args)
    out = Path(args.out) if args.out else _default_out(sc.name)
    try:
        out = check_target(out)
    except OutputError as e:
        raise UsageError(str(e)) from None
    progress = None if args.json and not sys.stderr.isatty() else sys.stderr
    try:
        summary = execute(sc, params, settings, out, progress=progress)
    except OutputError as e:
        raise UsageError(str(e)) from None
    if args.json:
        print(json.dumps(jsonable(summary)), file=sys.stdout)
    else:
        _print_summary(summary, sys.stdout)
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    """``macroswarm list``: one line per scenario (``-v``: and its parameters)."""
    all_ = scenarios()
    width = max((len(n) for n in all_), default=0)
    for name, sc in all_.items():
        print(f"{name:<{width}}  {sc.summary}")
        if args.verbose:
            for k, p in sc.params.items():
                rng = ""
                if p.min is not None or p.max is not None:
                    lo = "" if p.min is None else f"{p.min:g}"
                    hi = "" if p.max is None else f"{p.max:g}"
                    rng = f" [{lo}..{hi}]"
                if p.choices:
                    rng = f" {{{', '.join(map(str, p.choices))}}}"
                print(f"    {k}={p.default!r}  ({p.type.__name__}{rng}) {p.help}")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``macroswarm`` console script; returns the exit status."""
    try:
        args = _parser().parse_args(argv)
    except SystemExit as e:  # argparse: --help (0) or a usage error (2), already printed
        return int(e.code) if isinstance(e.code, int) else 2
    for mod, err in load_errors().items():
        print(
            f"macroswarm: warning: scenario module {mod!r} failed to load: {err}", file=sys.stderr
        )
    try:
        if args.command == "list":
            return cmd_list(args)
        if args.command == "demo":
            return cmd_run(args, DEMO)
        return cmd_run(args, args.scenario, args.sets)
    except UsageError as e:
        print(f"macroswarm: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("macroswarm: interrupted; nothing written", file=sys.stderr)
        return 130
    except Exception as e:  # a failure while building, running or saving
        print(
            f"macroswarm: error: the run failed, nothing written: {type(e).__name__}: {e}",
            file=sys.stderr,
        )
        if os.environ.get("MACROSWARM_DEBUG"):
            raise
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

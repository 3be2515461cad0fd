"""Run one scenario and save it: the one place the command, sweeps and the viewer call.

:func:`run_scenario` checks everything first (the scenario, its parameters, the settings, the
output folder, the duration against the tick and the sampling period) and raises
:class:`RunConfigError` before anything runs; then it builds the simulation, streams the
samples into a hidden staging folder next to ``out`` and renames it into place when everything
is written (:class:`~macroswarm.files.Staging`): a failed or interrupted run leaves nothing.

A result folder holds the configuration and the outcome apart:

* ``run.json`` — the configuration: ``scenario`` (its name), ``source`` (how to find it again:
  a registered name or ``/path/file.py:NAME``), ``params`` (every scenario parameter,
  resolved), ``settings`` (``seed``, ``replicas``, ``duration``, ``backend``) and the
  ``macroswarm`` version: enough for :func:`rerun` to repeat the run;
* ``outcome.json`` — what the run gave: the final metrics (mean over replicas and per
  replica), the run's counters (``stats``), the neighbour capacity it grew to, the wall time,
  warnings;
* ``samples.parquet``, ``metrics.parquet``, ``initial.parquet``, ``config.json`` — the
  simulation's files (see :mod:`macroswarm.sim.recording`);
* ``trace.png`` — a picture of replica 0, best-effort: if drawing fails the data is kept and
  the outcome carries a warning.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from .. import __version__
from ..files import OutputError, Staging, check_target, write_json
from ..scenarios import RUN_SETTINGS, Scenario, find, source
from ..sim.metric_file import last_values
from .jax_cache import use_jax_cache
from .progress import run_with_progress

if TYPE_CHECKING:
    from .live import LiveRun

BACKENDS = ("numpy", "jax")


class RunConfigError(ValueError):
    """A run cannot start: bad scenario, parameter, setting or output folder (nothing ran)."""


def check_out(out: str | os.PathLike[str]) -> Path:
    """The absolute folder a run will be written to; RunConfigError if it cannot be.

    ``out`` must not be empty; a symbolic link is resolved to the folder it points to (which
    must then be empty or not exist yet); the folder must not exist or be empty.
    """
    if not str(out).strip():
        raise RunConfigError("output folder '': give a folder name (e.g. --out runs/first)")
    path = Path(out).expanduser()
    if path.is_symlink():
        target = path.resolve()
        if not target.exists():
            raise RunConfigError(
                f"output {str(path)!r} is a symbolic link to {str(target)!r}, which does not "
                "exist; create that folder or choose another --out"
            )
        path = target
    try:
        return check_target(path)
    except OutputError as e:
        raise RunConfigError(str(e)) from None


def check_settings(sc: Scenario, settings: Mapping[str, Any] | None) -> dict[str, Any]:
    """The run settings with the scenario's defaults filled in, checked."""
    given = dict(settings or {})
    unknown = sorted(set(given) - set(RUN_SETTINGS))
    if unknown:
        raise RunConfigError(
            f"unknown run setting(s) {', '.join(unknown)}; valid: {', '.join(RUN_SETTINGS)}"
        )
    seed = given.get("seed", 0)
    replicas = given.get("replicas", sc.replicas)
    duration = given.get("duration", sc.duration)
    backend = given.get("backend", "numpy")
    if replicas is None:
        replicas = sc.replicas
    if duration is None:
        duration = sc.duration
    if isinstance(replicas, bool) or not isinstance(replicas, int | np.integer) or replicas < 1:
        raise RunConfigError(f"--replicas {replicas}: must be a whole number >= 1")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise RunConfigError(f"--seed {seed}: must be a whole number >= 0")
    if seed + replicas > 2**63 - 1:
        raise RunConfigError(f"--seed {seed}: seed + replicas must stay below 2**63")
    try:
        duration = float(duration)
    except (TypeError, ValueError):
        raise RunConfigError(f"--duration {duration!r}: expected a number of seconds") from None
    if not (math.isfinite(duration) and duration > 0):
        raise RunConfigError(f"--duration {duration:g}: must be a positive number of seconds")
    if backend not in BACKENDS:
        raise RunConfigError(f"--backend {backend!r}: must be one of {', '.join(BACKENDS)}")
    if backend == "jax" and importlib.util.find_spec("jax") is None:
        raise RunConfigError("--backend jax needs JAX: pip install 'macroswarm[jax]'")
    return {"seed": int(seed), "replicas": int(replicas), "duration": duration, "backend": backend}


def check_timing(dt: float, duration: float, record_every: float | None) -> None:
    """The duration must be whole ticks and whole sampling periods: say so before running."""
    if not dt or dt <= 0:
        return
    every = float(record_every or dt)
    for what, q, unit, hint in (
        ("a whole number of ticks", duration / dt, dt, f"dt = {dt:g} s"),
        ("a whole number of samples", duration / every, every, f"record_every = {every:g} s"),
    ):
        if abs(q - round(q)) > 1e-6 * max(1.0, abs(q)) or round(q) < 1:
            good = max(1, round(q)) * unit
            raise RunConfigError(
                f"--duration {duration:g}: must be {what} ({hint}); try --duration {good:g}"
            )
    if abs(every / dt - round(every / dt)) > 1e-6 * max(1.0, every / dt):
        raise RunConfigError(
            f"record_every = {every:g} s must be a whole number of ticks (dt = {dt:g} s)"
        )


def final_metrics(metrics: Mapping[str, Any]) -> tuple[dict[str, float | None], dict[str, list]]:
    """The last sample of each ``(T, B)`` metric: mean over replicas (finite values only) and
    per replica (None for a non-finite value). A streamed result's metrics
    (:class:`~macroswarm.sim.metric_file.MetricsFile`) are read at their last row group only."""
    mean: dict[str, float | None] = {}
    per: dict[str, list] = {}
    for name, values in last_values(metrics or {}).items():
        last = np.asarray(values, dtype=float)
        if last.size == 0:
            mean[name], per[name] = None, []
            continue
        finite = last[np.isfinite(last)]
        mean[name] = float(finite.mean()) if finite.size else None
        per[name] = [float(x) if np.isfinite(x) else None for x in last]
    return mean, per


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())


def _picture(sim: Any, folder: Path, title: str, duration: float) -> str | None:
    """Draw ``trace.png``; return a warning instead of raising when it cannot be drawn."""
    target = folder / "trace.png"
    try:
        if importlib.util.find_spec("matplotlib") is None:
            return "no picture: drawing needs matplotlib (pip install 'macroswarm[sim]')"
        from ..viz import trace

        world = trace.world_of(
            getattr(sim, "environment", None), getattr(sim, "seeds", [0]), sim.n, duration
        )
        trace.save_run_trace(folder, target, title=title, world=world)
        return None
    except Exception as e:  # best-effort: the data matters more than the picture
        if target.exists():
            target.unlink()
        return f"the picture failed, the data is kept: {type(e).__name__}: {e}"


def prepare(
    scenario: str | Scenario,
    params: Mapping[str, Any] | None = None,
    settings: Mapping[str, Any] | None = None,
) -> tuple[Scenario, dict[str, Any], dict[str, Any]]:
    """The scenario, its resolved parameters and the checked settings (RunConfigError if bad)."""
    try:
        sc = find(scenario)
    except KeyError as e:
        raise RunConfigError(e.args[0]) from None
    try:
        resolved = sc.resolve(dict(params or {}))
    except KeyError as e:
        raise RunConfigError(e.args[0]) from None
    except ValueError as e:
        raise RunConfigError(f"--set {e}") from None
    return sc, resolved, check_settings(sc, settings)


def run_scenario(
    scenario: str | Scenario,
    params: Mapping[str, Any] | None,
    settings: Mapping[str, Any] | None,
    out: str | os.PathLike[str],
    *,
    progress: TextIO | None = None,
    picture: bool = True,
    live: LiveRun | None = None,
) -> dict[str, Any]:
    """Run one scenario and save it into ``out``, atomically.

    Args:
        scenario: a registered name, a ``path/file.py[:NAME]`` or a :class:`Scenario`.
        params: scenario parameters to change (typed values or ``--set`` strings).
        settings: ``seed``, ``replicas``, ``duration``, ``backend`` (missing ones: defaults).
        out: the result folder (must not exist, or be empty; a symbolic link is resolved).
        progress: where the progress line goes (None: nowhere).
        picture: draw ``trace.png`` (best-effort).
        live: show the run in the browser while it runs (:class:`~.live.LiveRun`): its server
            starts once the simulation is built, before anything runs, and stops at the end.
    Returns:
        The summary: run.json's and outcome.json's fields, plus ``out`` and ``files``.
    Raises:
        RunConfigError: bad input, raised before anything runs (a taken ``--port`` too).
    """
    t0 = time.perf_counter()
    sc, resolved, st = prepare(scenario, params, settings)
    final_out = check_out(out)
    if st["backend"] == "jax":
        use_jax_cache()
    try:
        sim, run_kwargs = sc.build({**resolved, **st})
    except ValueError as e:  # the simulation refused what the scenario made of the params
        raise RunConfigError(f"scenario {sc.name!r} cannot be built with these values: {e}") from e
    run_kwargs = {k: v for k, v in dict(run_kwargs).items() if k not in (*RUN_SETTINGS, "out")}
    duration = st["duration"]
    check_timing(float(getattr(sim, "dt", 0.0) or 0.0), duration, run_kwargs.get("record_every"))
    config = {
        "scenario": sc.name,
        "source": source(scenario),
        "params": resolved,
        "settings": st,
        "macroswarm": __version__,
    }
    if live is not None:
        _start_live(live, sim, sc, duration, run_kwargs, config)
    try:
        staging = Staging(final_out)
        with staging as tmp:
            result = run_with_progress(
                sim, duration, {**run_kwargs, "out": tmp}, stream=progress, label=sc.name, live=live
            )
            mean, per = final_metrics(result.metrics)
            warnings: list[str] = []
            outcome: dict[str, Any] = {
                "metrics": mean,
                "metrics_per_replica": per,
                "stats": dict(getattr(result, "stats", {}) or {}),
                # the neighbour search the run ended with (capacity; under JAX its method too)
                "neighbours": dict(getattr(result, "outcome", {}).get("neighbours", {}) or {}),
                "warnings": warnings,
            }
            write_json(tmp / "run.json", config)
            if picture:
                title = f"{sc.name}: {duration:g} s, replica 0 of {st['replicas']}"
                warn = _picture(sim, tmp, title, duration)
                if warn:
                    warnings.append(warn)
            outcome["wall_s"] = round(time.perf_counter() - t0, 3)
            write_json(tmp / "outcome.json", outcome)
            files = _files(tmp)
            final = staging.commit()
    finally:
        if live is not None:
            live.finish()
    return {**config, **outcome, "out": str(final), "files": files}


def _start_live(
    live: LiveRun,
    sim: Any,
    sc: Scenario,
    duration: float,
    run_kwargs: Mapping[str, Any],
    config: dict[str, Any],
) -> None:
    """Start ``live``'s server for ``sim`` (RunConfigError: it cannot, or ``sim`` cannot
    hand over its chunks)."""
    from ..viz.viewer.run import ViewerError
    from .progress import accepts

    if not accepts(getattr(sim, "run", None), "on_chunk"):
        raise RunConfigError(
            f"--live: scenario {sc.name!r} builds a {type(sim).__name__}, whose run cannot hand "
            "over its samples while it runs; run it without --live and `macroswarm view` it"
        )
    title = f"{sc.name}: {duration:g} s, {config['settings']['replicas']} replica(s), live"
    metrics = list(run_kwargs.get("metrics") or {})
    try:
        live.start(sim, duration, metrics=metrics, run=config, title=title)
    except ViewerError as e:
        raise RunConfigError(str(e)) from None


def read_run(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """A result folder's configuration (its ``run.json``); RunConfigError naming the file."""
    path = Path(folder).expanduser() / "run.json"
    if not path.is_file():
        raise RunConfigError(f"{str(folder)!r} holds no run.json: not a scenario run folder")
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RunConfigError(f"{str(path)!r} cannot be read: {e}") from None
    missing = [k for k in ("scenario", "params", "settings") if k not in cfg]
    if not isinstance(cfg, dict) or missing:
        raise RunConfigError(f"{str(path)!r} lacks {', '.join(missing)}: not a run's config")
    return cfg


def rerun(
    folder: str | os.PathLike[str],
    out: str | os.PathLike[str],
    *,
    progress: TextIO | None = None,
    picture: bool = True,
) -> dict[str, Any]:
    """Repeat the run saved in ``folder`` (from its ``run.json``) into ``out``.

    The same scenario (found again by its ``source``), parameters and settings give the same
    Parquet data: identical on numpy.
    """
    cfg = read_run(folder)
    spec = cfg.get("source") or cfg["scenario"]
    return run_scenario(
        spec, cfg["params"], cfg["settings"], out, progress=progress, picture=picture
    )


__all__ = [
    "BACKENDS",
    "RunConfigError",
    "check_out",
    "check_settings",
    "check_timing",
    "final_metrics",
    "prepare",
    "read_run",
    "rerun",
    "run_scenario",
]

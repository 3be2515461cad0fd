"""Run one scenario and save it: the one place the command, sweeps and the viewer call.

:func:`run_scenario` checks everything first (the scenario, its parameters, the settings, the
output folder, failures that would never happen, the duration against the tick and the
sampling period, the memory the run needs: :func:`check_memory`, before anything is built and
again once the simulation is built) and raises :class:`RunConfigError` before anything runs;
then it builds the simulation, streams the samples into a hidden staging folder next to
``out`` and renames it into place when everything is written
(:class:`~macroswarm.files.Staging`): a failed or interrupted run leaves nothing.

A result folder holds the configuration and the outcome apart:

* ``run.json`` — the configuration: ``scenario`` (its name), ``source`` (how to find it again:
  a registered name or ``/path/file.py:NAME``), ``params`` (every scenario parameter,
  resolved), ``settings`` (``seed``, ``replicas``, ``duration``, ``backend``) and the
  ``macroswarm`` version: enough for :func:`rerun` to repeat the run;
* ``outcome.json`` — what the run gave: the final metrics (mean over replicas and per
  replica), the run's counters (``stats``), the neighbour capacity it grew to, the wall time,
  warnings;
* ``samples.parquet``, ``metrics.parquet``, ``initial.parquet``, ``config.json`` — the
  simulation's files (see :mod:`macroswarm.sim.recording.recorder`);
* ``trace.png`` — a picture of replica 0, best-effort: if drawing fails the data is kept and
  the outcome carries a warning.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import math
import os
import shlex
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from ... import __version__
from ...engine.jax_cache import use_jax_cache
from ...files import OutputError, Staging, check_target, symlink_loop, write_json
from ...scenarios import RUN_SETTINGS, Scenario, find, source
from ...scenarios._template import DT
from ...sim.recording.metric_file import last_values
from ...sim.recording.recorder import chunk_plan, sample_bytes
from .progress import run_with_progress

if TYPE_CHECKING:
    from .live import LiveRun

BACKENDS = ("auto", "numpy", "jax")
"""``auto``: :func:`choose_backend` picks numpy or JAX for the run's size and length."""

NUMPY_TICK_S = 2e-3
""":func:`choose_backend`'s estimate of numpy's fixed cost per tick, s (a small program's
constructs at a few devices)."""

NUMPY_DEVICE_S = 5e-6
"""… and of its cost per device-round, s (the library's blocks at 10³–10⁵ devices)."""

PAYS_BACK_S = 20.0
"""``auto`` picks JAX where numpy is estimated to take longer than this, s: about twice a
first compilation of a scenario's program (the persistent cache makes later ones cheaper)."""


def choose_backend(devices: int, replicas: int, ticks: int) -> tuple[str, str]:
    """``(backend, reason)`` for ``--backend auto``: JAX when it is installed and the run is
    large or long enough to pay back compiling it (numpy estimated at ``ticks ·
    (NUMPY_TICK_S + NUMPY_DEVICE_S · devices · replicas)`` s, above :data:`PAYS_BACK_S`),
    numpy otherwise.

    Args:
        devices: N. replicas: B. ticks: the run's ticks (duration / dt).
    """
    est = ticks * (NUMPY_TICK_S + NUMPY_DEVICE_S * devices * replicas)
    size = f"{devices} devices x {replicas} replica(s) x {ticks} ticks"
    if est <= PAYS_BACK_S:
        return "numpy", f"{size}: about {est:.0f} s on numpy, too short to pay back compiling"
    if importlib.util.find_spec("jax") is None:
        return "numpy", f"{size}: JAX would pay back its compilation but is not installed"
    return "jax", f"{size}: about {est:.0f} s on numpy, JAX pays back its compilation"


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
    loop = symlink_loop(path)
    if loop is not None:
        raise RunConfigError(
            f"output {str(path)!r}: {str(loop)!r} is a symbolic link loop (it points back to "
            "itself); remove the link or choose another --out"
        )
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


def _setting(key: str, shown: str, origin: str | None) -> str:
    """How an error names a run setting: the command's option (``--replicas 0``), or the
    entry of the file it comes from (``RUN/run.json: settings.replicas = 0``)."""
    return f"--{key} {shown}" if origin is None else f"{origin}: settings.{key} = {shown}"


def check_settings(
    sc: Scenario, settings: Mapping[str, Any] | None, *, origin: str | None = None
) -> dict[str, Any]:
    """The run settings with the scenario's defaults filled in, checked (``origin``: the file
    they come from, a rerun's ``run.json``, which the errors name; None: the command's
    options)."""
    given = dict(settings or {})
    unknown = sorted(set(given) - set(RUN_SETTINGS))
    if unknown:
        where = "" if origin is None else f"{origin}: "
        raise RunConfigError(
            f"{where}unknown run setting(s) {', '.join(unknown)}; valid: {', '.join(RUN_SETTINGS)}"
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
        raise RunConfigError(
            f"{_setting('replicas', str(replicas), origin)}: must be a whole number >= 1"
        )
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise RunConfigError(f"{_setting('seed', str(seed), origin)}: must be a whole number >= 0")
    if seed + replicas > 2**63 - 1:
        raise RunConfigError(
            f"{_setting('seed', str(seed), origin)}: seed + replicas must stay below 2**63"
        )
    try:
        if isinstance(duration, bool):
            raise TypeError(duration)
        duration = float(duration)
    except (TypeError, ValueError):
        raise RunConfigError(
            f"{_setting('duration', repr(duration), origin)}: expected a number of seconds"
        ) from None
    if not (math.isfinite(duration) and duration > 0):
        raise RunConfigError(
            f"{_setting('duration', f'{duration:g}', origin)}: must be a positive number of seconds"
        )
    if backend not in BACKENDS:
        raise RunConfigError(
            f"{_setting('backend', repr(backend), origin)}: must be one of {', '.join(BACKENDS)}"
        )
    if backend == "jax" and importlib.util.find_spec("jax") is None:
        raise RunConfigError("--backend jax needs JAX: pip install 'macroswarm[jax]'")
    return {"seed": int(seed), "replicas": int(replicas), "duration": duration, "backend": backend}


def check_timing(
    dt: float, duration: float, record_every: float | None, *, origin: str | None = None
) -> None:
    """The duration must be whole ticks and whole sampling periods: say so before running
    (``origin``: the file the duration comes from, as in :func:`check_settings`)."""
    if not dt or dt <= 0:
        return
    every = float(record_every or dt)
    for what, q, unit, hint in (
        ("a whole number of ticks", duration / dt, dt, f"dt = {dt:g} s"),
        ("a whole number of samples", duration / every, every, f"record_every = {every:g} s"),
    ):
        if abs(q - round(q)) > 1e-6 * max(1.0, abs(q)) or round(q) < 1:
            good = max(1, round(q)) * unit
            fix = f"--duration {good:g}" if origin is None else f"a duration of {good:g} s"
            raise RunConfigError(
                f"{_setting('duration', f'{duration:g}', origin)}: must be {what} ({hint}); "
                f"try {fix}"
            )
    if abs(every / dt - round(every / dt)) > 1e-6 * max(1.0, every / dt):
        where = "" if origin is None else f"{origin}: "
        raise RunConfigError(
            f"{where}record_every = {every:g} s must be a whole number of ticks (dt = {dt:g} s)"
        )


def check_failures(
    params: Mapping[str, Any],
    duration: float,
    explicit: Any = (),
    *,
    origin: str | None = None,
) -> str | None:
    """Failures that would never happen: ``failure_fraction`` > 0 with ``failure_at`` at or
    after the end of the run (a device fails on the first tick after ``failure_at``).

    Refused (RunConfigError) when either parameter was given (``explicit`` holds the names
    given: ``--set``, a rerun's run.json): whoever asked for failures gets none, and run.json
    would record failures its data do not hold (a study of failures would compare runs without
    any), which a warning in a long or scripted run does not prevent. Returns a warning when
    both are the scenario's defaults (then ``--duration`` cut them off); None otherwise.
    """
    fraction, at = params.get("failure_fraction"), params.get("failure_at")
    if not isinstance(fraction, int | float) or not isinstance(at, int | float) or fraction <= 0:
        return None
    if at < duration:
        return None
    why = (
        f"the devices fail at failure_at = {at:g} s (on the first tick after it), but the run "
        f"ends at {duration:g} s: the failures would never happen"
    )
    given = {"failure_fraction", "failure_at"} & set(explicit)
    if not given:
        return (
            f"failure_fraction = {fraction:g}: {why} (give failure_at below the duration, or a "
            "longer --duration)"
        )
    if origin is not None:
        raise RunConfigError(
            f"{origin}: params.failure_fraction = {fraction:g}: {why}; edit params.failure_at "
            f"below {duration:g} or settings.duration above {at:g}"
        )
    raise RunConfigError(
        f"--set {' --set '.join(f'{k}={params[k]:g}' for k in sorted(given))}: {why}; set "
        f"failure_at below the duration (e.g. --set failure_at={duration / 2:g}) or a "
        f"--duration above {at:g} (or failure_fraction=0 for no failures)"
    )


# -- memory -------------------------------------------------------------------------------

GB = 1e9

DEFAULT_CAPACITY = 32
"""Neighbour slots per device assumed before the simulation is built (when the scenario does
not pin a ``capacity``): a lattice or a formation needs 8 to 30."""


def estimate_memory(
    devices: int,
    replicas: int,
    *,
    capacity: int,
    samples: int,
    columns: int,
    pair_metrics: bool = False,
    backend: str = "numpy",
    picture: bool = True,
) -> dict[str, float]:
    """The memory a run of these sizes needs at its peak, in bytes, by part (their sum is the
    estimate; within about a factor of 2 of the peak resident size of ordinary runs).

    Args:
        devices, replicas: N and B.
        capacity: K, neighbour slots per device (self included).
        samples: recorded samples (``duration / record_every``, plus the first).
        columns: columns of ``samples.parquet`` (time, replica, device, alive, x, y, z and
            the recorded outputs, three for a vector).
        pair_metrics: the metrics compare every pair of devices (``(B, N, N)`` arrays).
        backend: ``"numpy"`` or ``"jax"`` (JAX and its compiler need more to start with).
        picture: ``trace.png`` is drawn (replica 0, at most 201 samples read back).
    Returns:
        ``{"base", "state", "pairs", "recording", "picture"}`` in bytes: the process with its
        libraries, the simulation state and neighbour tables (``B·N·(DEVICE + K·SLOT)``),
        the pair metrics' arrays, a streamed chunk of samples (in the recorder, stacked and as
        a Parquet table), and the picture's samples.

    The constants were measured (peak ``ru_maxrss`` of ``macroswarm run`` in a new process,
    numpy unless said, on x86-64 Linux): the smallest runs take 140-180 MB (JAX: 650-700 MB);
    ``circle-large`` (K = 32, a program sharing many fields) 27 KB per device-replica
    (n = 1000 / 4000: 153 / 234 MB; n = 2000 x 4 replicas: 370 MB; JAX n = 4000: 724 MB);
    ``vicsek`` 6x6 x 200 replicas (K = 36) 218 MB, 50x50 (pairs) 490 MB, 100x100 5.6 GB, i.e.
    about 56 bytes per pair and sample for ``nearest`` + ``min_distance``; ``flocking-toy``
    n = 1000 in its 50 m box (K ~ N) 517 MB, about 380 bytes per neighbour slot;
    ``constant-movement`` 80x80 for 200 samples 327 MB against 176 MB for 20.
    """
    b, n = max(1, int(replicas)), max(1, int(devices))
    k = max(1, int(capacity))
    base = (650 if backend == "jax" else 150) * 1e6
    state = b * n * (2_000 + k * 400.0)
    pairs = 64.0 * b * n * n if pair_metrics else 0.0
    per_sample = sample_bytes(b, n, max(0, int(columns) - 7))
    chunk = chunk_plan(max(1, int(samples)), per_sample)
    recording = 3.0 * chunk * per_sample
    shown = min(max(1, int(samples)), 201)
    drawn = 40e6 + shown * n * 100.0 if picture else 0.0
    return {"base": base, "state": state, "pairs": pairs, "recording": recording, "picture": drawn}


def machine_memory() -> int | None:
    """The memory this process may use, bytes: the machine's physical memory, or the control
    group's limit where lower (a container); None where neither can be read."""
    found: list[int] = []
    with contextlib.suppress(AttributeError, OSError, ValueError):
        found.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    for limit in ("/sys/fs/cgroup/memory.max", "/sys/fs/cgroup/memory/memory.limit_in_bytes"):
        try:
            text = Path(limit).read_text().strip()
        except OSError:
            continue
        if text.isdigit() and 0 < int(text) < 2**60:
            found.append(int(text))
    return min(found) if found else None


def available_memory() -> int | None:
    """The memory available now (``MemAvailable`` of ``/proc/meminfo``), bytes; None if
    unknown."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _bytes(x: float) -> str:
    return f"{x / GB:,.1f} GB" if x >= 0.1 * GB else f"{x / 1e6:,.0f} MB"


def _fits(total: Any, limit: float, hi: int) -> int:
    """The largest ``x`` in ``[0, hi]`` with ``total(x) <= limit`` (``total`` grows with x)."""
    lo = 0
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if total(mid) <= limit:
            lo = mid
        else:
            hi = mid - 1
    return lo


def check_memory(name: str, sizes: Mapping[str, Any], warnings: list[str] | None = None) -> None:
    """Refuse a run whose :func:`estimate_memory` (of ``sizes``, its keyword arguments) is more
    than the machine's memory (RunConfigError saying both and what to reduce); add a warning
    to ``warnings`` when it is more than the memory available now."""
    parts = estimate_memory(**sizes)
    total = sum(parts.values())
    limit = machine_memory()
    n, b = int(sizes["devices"]), int(sizes["replicas"])
    if limit is not None and total > limit:

        def with_(**change: Any) -> float:
            return sum(estimate_memory(**{**sizes, **change}).values())

        names = {
            "state": "simulation state and neighbour tables",
            "pairs": "metrics over every pair of devices",
            "recording": "recorded samples",
            "picture": "the picture",
        }
        shown = ", ".join(
            f"{names[k]} {_bytes(v)}" for k, v in parts.items() if k in names and v >= 0.05 * GB
        )
        n_fit = _fits(lambda x: with_(devices=max(1, x)), limit, n)
        b_fit = _fits(lambda x: with_(replicas=max(1, x)), limit, b)
        hints = [f"the devices (at most about {n_fit:,} fit)" if n_fit >= 2 else "the devices"]
        if b > 1:
            hints.append(f"--replicas (at most {b_fit:,} fit)" if b_fit >= 1 else "--replicas")
        if parts["recording"] + parts["picture"] > 0.5 * total:
            hints.append("the samples (a larger record_every or a shorter --duration)")
        raise RunConfigError(
            f"scenario {name!r} with {n:,} devices x {b:,} replica(s) needs about "
            f"{_bytes(total)} of memory ({shown}), more than this machine's {_bytes(limit)}: "
            f"reduce {', or '.join(hints)}"
        )
    free = available_memory()
    if warnings is not None and free is not None and total > free:
        warnings.append(
            f"this run needs about {_bytes(total)} of memory and {_bytes(free)} is available "
            "now: it may be slow (swapping) or killed by the system"
        )


def _neighbour_slots(sim: Any) -> int:
    """K a built simulation will likely use: its pinned ``capacity``, or the most devices
    within range of one of a sample of devices at the initial positions, with the headroom the
    neighbour search adds (1.5x and 4 more, at most N)."""
    n = int(sim.n)
    pinned = getattr(sim, "capacity", None)
    degree = 1
    positions = getattr(sim, "initial_positions", None)
    radius = getattr(sim, "radius", None)
    if positions is not None and radius is not None:
        pos = np.asarray(positions)[0].reshape(n, -1)
        r2 = float(np.max(radius)) ** 2
        for i in np.unique(np.linspace(0, n - 1, min(n, 64)).astype(int)):
            degree = max(degree, int((((pos - pos[i]) ** 2).sum(axis=-1) <= r2).sum()))
        adapt = getattr(sim, "adaptive_range", None)
        if adapt:
            degree = min(degree, int(adapt) + 1)
    k = min(n, max(math.ceil(1.5 * degree), degree + 4))
    return max(k, int(pinned)) if pinned else k


def _is_pairwise(fn: Any) -> bool:
    """Whether a metric is one of the library's that compare every pair of devices."""
    from ...metrics import min_distance, nearest, paper

    if fn in (nearest, min_distance, paper.min_distance):
        return True
    qual = getattr(fn, "__qualname__", "")
    return str(getattr(fn, "__module__", "")).startswith("macroswarm.metrics") and qual.startswith(
        ("nearest_k.", "make_nearest_distance.")
    )


def _samples(duration: float, every: Any) -> int:
    every = float(every) if isinstance(every, int | float) and every > 0 else 1.0
    return int(min(duration / every, 1e15)) + 1


def final_metrics(metrics: Mapping[str, Any]) -> tuple[dict[str, float | None], dict[str, list]]:
    """The last sample of each ``(T, B)`` metric: mean over replicas (finite values only) and
    per replica (None for a non-finite value). A streamed result's metrics
    (:class:`~macroswarm.sim.recording.metric_file.MetricsFile`) are read at their last row
    group only."""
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
        from ...viz import trace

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
    *,
    origin: str | None = None,
) -> tuple[Scenario, dict[str, Any], dict[str, Any]]:
    """The scenario, its resolved parameters and the checked settings (RunConfigError if bad;
    ``origin``: the file the parameters and settings come from, which the errors name, as a
    rerun's ``run.json``; None: the command's ``--set`` and options)."""
    try:
        sc = find(scenario)
    except KeyError as e:
        raise RunConfigError(e.args[0]) from None
    where = "--set " if origin is None else f"{origin}: params: "
    try:
        resolved = sc.resolve(dict(params or {}))
    except KeyError as e:
        raise RunConfigError(e.args[0] if origin is None else f"{origin}: {e.args[0]}") from None
    except ValueError as e:
        raise RunConfigError(f"{where}{e}") from None
    return sc, resolved, check_settings(sc, settings, origin=origin)


def _auto_backend(
    sc: Scenario, resolved: dict[str, Any], st: dict[str, Any], n: int | None
) -> dict[str, str]:
    """``{"asked": "auto", "chosen", "reason"}`` (:func:`choose_backend`); the devices from
    the scenario's parameters, else from building it on numpy."""
    if n is None:
        sim, _ = _build(sc, {**resolved, **st, "backend": "numpy"})
        n = int(sim.n)
    ticks = max(1, int(round(float(st["duration"]) / DT)))
    chosen, reason = choose_backend(int(n), int(st["replicas"]), ticks)
    return {"asked": "auto", "chosen": chosen, "reason": reason}


def _kind(x: Any) -> str:
    if isinstance(x, tuple | list):
        return f"a {type(x).__name__} of {len(x)}: ({', '.join(type(v).__name__ for v in x)})"
    return type(x).__name__


def _build(sc: Scenario, p: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
    """``sc.build(p)``, checked: a (Simulation, run options) pair computing the metrics the
    scenario declares (when it declares any)."""
    try:
        built = sc.build(p)
    except ValueError as e:  # the simulation refused what the scenario made of the params
        raise RunConfigError(f"scenario {sc.name!r} cannot be built with these values: {e}") from e
    ok = isinstance(built, tuple | list) and len(built) == 2
    if not ok or not callable(getattr(built[0], "run", None)) or not isinstance(built[1], Mapping):
        raise RunConfigError(
            f"scenario {sc.name!r}: build() must return (Simulation, run options), "
            f"got {_kind(built)}"
        )
    sim, run_kwargs = built
    computed = set(dict(run_kwargs.get("metrics") or {}))
    declared = set(sc.metrics)
    if declared and computed != declared:
        parts = []
        if computed - declared:
            parts.append(f"computed but not declared: {', '.join(sorted(computed - declared))}")
        if declared - computed:
            parts.append(f"declared but not computed: {', '.join(sorted(declared - computed))}")
        raise RunConfigError(
            f"scenario {sc.name!r}: its build computes other metrics than its Scenario(metrics="
            f"...) declares ({'; '.join(parts)}); make the two name the same metrics"
        )
    return sim, dict(run_kwargs)


def run_scenario(
    scenario: str | Scenario,
    params: Mapping[str, Any] | None,
    settings: Mapping[str, Any] | None,
    out: str | os.PathLike[str],
    *,
    progress: TextIO | None = None,
    picture: bool = True,
    live: LiveRun | None = None,
    origin: str | None = None,
    backend_choice: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one scenario and save it into ``out``, atomically.

    Args:
        scenario: a registered name, a ``path/file.py[:NAME]`` or a :class:`Scenario`.
        params: scenario parameters to change (typed values or ``--set`` strings).
        settings: ``seed``, ``replicas``, ``duration``, ``backend`` (missing ones: defaults).
        out: the result folder (must not exist, or be empty; a symbolic link is resolved).
        progress: where the progress line goes (None: nowhere).
        picture: draw ``trace.png`` (best-effort).
        backend_choice: what an earlier ``--backend auto`` chose and why (``asked``,
            ``chosen``, ``reason``), kept in run.json when :func:`rerun` repeats that run with
            the backend it chose.
        live: show the run in the browser while it runs (:class:`~.live.LiveRun`): its server
            starts once the simulation is built, before anything runs, and stops at the end.
        origin: the file ``params`` and ``settings`` come from (a rerun's ``run.json``), which
            the errors name; None: the command's ``--set`` and options.
    Returns:
        The summary: run.json's and outcome.json's fields, plus ``out`` and ``files``.
    Raises:
        RunConfigError: bad input, raised before anything runs (a taken ``--port`` too), a
            run needing more memory than the machine has (:func:`check_memory`) included.
    """
    t0 = time.perf_counter()
    sc, resolved, st = prepare(scenario, params, settings, origin=origin)
    duration = st["duration"]
    warnings: list[str] = []
    failing = check_failures(resolved, duration, set(params or {}), origin=origin)
    if failing:
        warnings.append(failing)
    final_out = check_out(out)
    n = sc.device_count(resolved)
    choice = None if backend_choice is None else dict(backend_choice)
    if st["backend"] == "auto":
        choice = _auto_backend(sc, resolved, st, n)
        st = {**st, "backend": choice["chosen"]}
        print(f"backend auto: {choice['chosen']} ({choice['reason']})", file=sys.stderr)
    sizes: dict[str, Any] = {
        "replicas": st["replicas"],
        "samples": _samples(duration, resolved.get("record_every")),
        "pair_metrics": sc.pair_metrics,
        "backend": st["backend"],
        "picture": picture,
    }
    if n is not None:  # before anything is built (a build may allocate per device)
        cap = resolved.get("capacity")
        k = int(cap) if isinstance(cap, int) and not isinstance(cap, bool) else DEFAULT_CAPACITY
        columns = 7 + 3 * len(sc.columns)
        check_memory(sc.name, {**sizes, "devices": n, "capacity": min(k, n), "columns": columns})
    if st["backend"] == "jax":
        use_jax_cache()
    sim, run_kwargs = _build(sc, {**resolved, **st})
    run_kwargs = {k: v for k, v in run_kwargs.items() if k not in (*RUN_SETTINGS, "out")}
    check_timing(
        float(getattr(sim, "dt", 0.0) or 0.0),
        duration,
        run_kwargs.get("record_every"),
        origin=origin,
    )
    if isinstance(getattr(sim, "n", None), int | np.integer):  # the built sizes, before running
        metrics = dict(run_kwargs.get("metrics") or {})
        check_memory(
            sc.name,
            {
                **sizes,
                "devices": int(sim.n),
                "replicas": int(getattr(sim, "replicas", st["replicas"])),
                "capacity": _neighbour_slots(sim),
                "samples": _samples(duration, run_kwargs.get("record_every")),
                "columns": 7 + 3 * len(tuple(run_kwargs.get("record") or ())),
                "pair_metrics": sc.pair_metrics or any(map(_is_pairwise, metrics.values())),
            },
            warnings,
        )
    config = {
        "scenario": sc.name,
        "source": source(scenario),
        "params": resolved,
        "settings": st,
        "macroswarm": __version__,
    }
    if choice is not None:  # the settings hold the backend chosen: a rerun uses it again
        config["backend_choice"] = choice
    if live is not None:
        _start_live(live, sim, sc, duration, run_kwargs, config)
    try:
        staging = Staging(final_out)
        with staging as tmp:
            result = run_with_progress(
                sim, duration, {**run_kwargs, "out": tmp}, stream=progress, label=sc.name, live=live
            )
            mean, per = final_metrics(result.metrics)
            if mean.get("placed") == 0.0:  # the large formations' tree allocation
                warnings.append(
                    "placed = 0: no follower got a slot (the network fell apart or never "
                    "settled): try adaptive_range=0 or a larger radius"
                )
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
    from ...viz.viewer.run import ViewerError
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


SWARM_LOCAL = "swarm-local"
"""``run.json``'s ``kind`` in a folder written by ``macroswarm swarm-local``."""


def _swarm_local_command(folder: Path, cfg: Mapping[str, Any] | None) -> str | None:
    """The ``macroswarm swarm-local`` command line that repeats the device run in ``folder``
    (its run.json's ``command``, else rebuilt from what run.json or runtime.json hold), or
    "" when it was one but the command cannot be rebuilt; None when it was no device run."""
    runtime: Any = None
    if cfg is None:  # no run.json: an older swarm-local folder holds runtime.json only
        try:
            runtime = json.loads((folder / "runtime.json").read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            return None
        if not (isinstance(runtime, dict) and "transport" in runtime and "devices" in runtime):
            return None
        cfg = {"scenario": runtime.get("scenario"), "params": runtime.get("params")}
        local = {"devices": runtime["devices"], "period": runtime.get("period")}
    elif cfg.get("kind") == SWARM_LOCAL or "swarm_local" in cfg:
        if isinstance(cfg.get("command"), str) and cfg["command"].strip():
            return cfg["command"].strip()
        local = cfg.get("swarm_local")
    else:
        return None
    if not isinstance(local, dict) or not isinstance(cfg.get("scenario"), str):
        return ""
    argv = ["macroswarm", "swarm-local", str(local.get("devices", "N")), cfg["scenario"]]
    params = cfg.get("params") if isinstance(cfg.get("params"), dict) else {}
    try:
        defaults = {k: p.default for k, p in find(cfg["scenario"]).params.items()}
    except KeyError:
        defaults = {}
    for k, v in params.items():
        if k not in defaults or defaults[k] != v:
            argv += ["--set", f"{k}={str(v).lower() if isinstance(v, bool) else v}"]
    for key, flag in (
        ("duration", "--duration"),
        ("seed", "--seed"),
        ("period", "--period"),
        ("record_every", "--record-every"),
    ):
        if local.get(key) is not None:
            argv += [flag, str(local[key])]
    return shlex.join(argv)


def _not_a_run(folder: str | os.PathLike[str], command: str) -> RunConfigError:
    how = f"`{command} --out NEW_DIR`" if command else "`macroswarm swarm-local N SCENARIO ...`"
    return RunConfigError(
        f"{str(folder)!r} was written by `macroswarm swarm-local` (the device runtime), not by "
        f"`macroswarm run`; repeat it with {how}"
    )


def read_run(folder: str | os.PathLike[str]) -> dict[str, Any]:
    """A result folder's configuration (its ``run.json``); RunConfigError naming the file, or
    saying how to repeat a folder of ``macroswarm swarm-local`` (a device run)."""
    root = Path(folder).expanduser()
    path = root / "run.json"
    if not path.is_file():
        command = _swarm_local_command(root, None) if root.is_dir() else None
        if command is not None:
            raise _not_a_run(folder, command)
        raise RunConfigError(f"{str(folder)!r} holds no run.json: not a scenario run folder")
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise RunConfigError(f"{str(path)!r} cannot be read: {e}") from None
    if not isinstance(cfg, dict):
        raise RunConfigError(f"{str(path)!r} holds no JSON object: not a run's config")
    command = _swarm_local_command(root, cfg)
    if command is not None:
        raise _not_a_run(folder, command)
    missing = [k for k in ("scenario", "params", "settings") if k not in cfg]
    if missing:
        raise RunConfigError(f"{str(path)!r} lacks {', '.join(missing)}: not a run's config")
    for k in ("params", "settings"):
        if not isinstance(cfg[k], dict):
            raise RunConfigError(
                f"{str(path)!r}: {k} must be an object (name: value), got {type(cfg[k]).__name__}"
            )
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
    Parquet data: identical on numpy. A bad value in run.json is refused naming that file.
    """
    cfg = read_run(folder)
    spec = cfg.get("source") or cfg["scenario"]
    return run_scenario(
        spec,
        cfg["params"],
        cfg["settings"],
        out,
        progress=progress,
        picture=picture,
        origin=str(Path(folder) / "run.json"),
        backend_choice=cfg.get("backend_choice"),
    )


__all__ = [
    "BACKENDS",
    "DEFAULT_CAPACITY",
    "SWARM_LOCAL",
    "RunConfigError",
    "available_memory",
    "check_failures",
    "check_memory",
    "check_out",
    "check_settings",
    "check_timing",
    "estimate_memory",
    "final_metrics",
    "machine_memory",
    "prepare",
    "read_run",
    "rerun",
    "run_scenario",
]

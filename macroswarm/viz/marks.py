"""What a picture of a run marks, read once from its folder: the viewer and ``trace.png`` share it.

:func:`read_marks` reads a run folder's ``config.json`` and ``run.json`` (and, for a flag that is
a recorded output, the last sample's rows of ``samples.parquet``) and says what to draw besides
the devices:

* ``obstacles`` — per replica ``(M, 3)``: x, y, radius (m), from the environment's config;
* ``alarms`` — per replica ``(A, 3)``: x, y (m) and spawn time (s) of every alarm of the run;
* ``goals`` — name → (x, y) m: parameters ``*goal*_x`` / ``*goal*_y`` (or ``*target*``) and
  ``run.json``'s ``view.goals``;
* ``leader`` — the leader's id when every replica has the same, else None; ``leaders`` — per
  replica (an id or None). From ``view.leader``, else the parameter ``leader_id``, else a
  boolean flag ``leader`` / ``is_leader`` true at exactly one device: a per-device constant
  (a sensor in ``config.json``) or a recorded output, read at the last sample;
* ``healers`` — per replica the ids where a flag ``healer`` / ``is_healer`` holds (same sources);
* ``colour_by`` — the output to colour the devices by: ``view.colour_by``, else the run's only
  recorded output when it is a non-boolean scalar (``moving-gradient``'s ``gradient``,
  ``consensus``'s ``choice``), else None (colour by id);
* ``coverage`` — draw the visited area: ``view.coverage``, else whether the run measures
  coverage (a metric ``occupied`` or ``coverage``, as ``explore`` does).

``run.json``'s optional ``view`` entry (``leader``, ``goals``, ``colour_by``, ``coverage``) is how
a run states its marks explicitly.
"""

from __future__ import annotations

import contextlib
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

LEADER_FLAGS = ("leader", "is_leader")
"""Boolean per-device values that name the leader."""

HEALER_FLAGS = ("healer", "is_healer")
"""Boolean per-device values that name the healers."""

COVERAGE_METRICS = ("occupied", "coverage")
"""Metrics whose presence says a run is about covering an area."""


def alarms_of(env: dict[str, Any], config: dict[str, Any], duration: float) -> list[np.ndarray]:
    """Per replica ``(A, 3)``: x, y and spawn time of every alarm that appears in the run."""
    from ..sim.world.environment import Alarms

    spec = env["alarms"]

    def num(key: str) -> float | None:
        v = spec.get(key)
        return None if v is None else float(v)

    try:
        comp = Alarms(
            every=num("every"),
            rate=num("rate"),
            times=spec.get("times"),
            positions=spec.get("positions"),
            box=spec.get("box", ((0.0, 0.0), (1000.0, 1000.0))),
            start=num("start") or 0.0,
            until=num("until") if spec.get("until") is not None else math.inf,
        )
        seeds = np.asarray(config.get("seeds", [0]), dtype=np.uint64)
        static = comp.resolve(seeds, int(config["devices"]), duration)
    except (TypeError, ValueError, KeyError):
        return []
    out = []
    for times, pos in zip(static["times"], static["positions"], strict=True):
        keep = np.isfinite(times) & (times <= duration)
        out.append(np.stack([pos[keep, 0], pos[keep, 1], times[keep]], axis=-1))
    return out


def static_flag(config: dict[str, Any], name: str, b: int, n: int) -> np.ndarray | None:
    """``(B, N)`` a boolean per-device constant ``name`` of ``config.json``'s sensors, or None."""
    spec = (config.get("sensors") or {}).get(name)
    if not isinstance(spec, dict) or "values" not in spec:
        return None
    try:
        v = np.asarray(spec["values"])
    except (TypeError, ValueError):
        return None
    if v.dtype != np.bool_:
        return None
    if v.shape == (n,):
        v = np.broadcast_to(v, (b, n))
    return np.array(v) if v.shape == (b, n) else None


def last_sample(folder: Path, columns: list[str], b: int, n: int) -> dict[str, np.ndarray]:
    """``(B, N)`` per column: the values of the last recorded sample (reads the last row groups
    only, through the Parquet statistics of ``time``)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    f = pq.ParquetFile(folder / "samples.parquet")
    meta = f.metadata
    if meta.num_row_groups == 0 or not columns:
        return {}
    ti = f.schema_arrow.get_field_index("time")
    groups: list[int] = []
    last = -math.inf
    for g in range(meta.num_row_groups - 1, -1, -1):  # from the end: the last chunk(s)
        st = meta.row_group(g).column(ti).statistics
        top = st.max if st is not None and st.has_min_max else math.inf
        if groups and top < last:
            break
        groups.append(g)
        if st is not None and st.has_min_max:
            last = max(last, st.max)
            if st.min < st.max:
                break
    table = f.read_row_groups(sorted(groups), columns=["time", "replica", "device", *columns])
    t = table.column("time")
    rows = table.filter(pc.equal(t, pc.max(t)))
    r = rows.column("replica").to_numpy()
    d = rows.column("device").to_numpy()
    out = {}
    for c in columns:
        v = np.zeros((b, n), dtype=bool)
        v[r, d] = rows.column(c).to_numpy(zero_copy_only=False)
        out[c] = v
    return out


def flags(
    folder: Path | None,
    config: dict[str, Any],
    columns: set[str],
    names: tuple[str, ...],
    b: int,
    n: int,
) -> np.ndarray | None:
    """``(B, N)`` the first boolean flag among ``names``: a constant sensor, else a recorded
    boolean output at the last sample; None when the run has neither."""
    outputs = (config.get("recording") or {}).get("outputs") or {}
    for name in names:
        v = static_flag(config, name, b, n)
        if v is not None:
            return v
        spec = outputs.get(name)
        if (
            folder is not None
            and isinstance(spec, dict)
            and name in columns
            and tuple(spec.get("shape", ())) == ()
            and np.dtype(spec.get("dtype", "float64")) == np.bool_
        ):
            with contextlib.suppress(OSError, ValueError, KeyError, IndexError):
                return last_sample(folder, [name], b, n)[name]
    return None


def _colour_by(config: dict[str, Any], columns: set[str], view: dict[str, Any]) -> str | None:
    if view.get("colour_by"):
        return str(view["colour_by"])
    outputs = (config.get("recording") or {}).get("outputs") or {}
    if len(outputs) != 1:
        return None
    ((name, spec),) = outputs.items()
    scalar = tuple(spec.get("shape", ())) == ()
    boolean = np.dtype(spec.get("dtype", "float64")) == np.bool_
    return name if scalar and not boolean and name in columns else None


def read_marks(
    folder: str | Path | None,
    config: dict[str, Any] | None = None,
    run: dict[str, Any] | None = None,
    columns: set[str] | None = None,
    metrics: list[str] | None = None,
) -> dict[str, Any]:
    """The marks of the run folder ``folder`` (see the module doc for each key).

    ``config`` (``config.json``), ``run`` (``run.json``), ``columns`` (of ``samples.parquet``)
    and ``metrics`` (of ``metrics.parquet``) are read from the folder when not given. With
    ``folder`` None (a run that has not written samples yet, e.g. a live one) ``config`` is
    required and only constant sensors can name the leader or the healers.
    """
    import pyarrow.parquet as pq

    if folder is None:
        if config is None:
            raise ValueError("read_marks: without a folder, give the run's config")
        return _marks(None, config, run or {}, columns or set(), metrics or [])
    folder = Path(folder)
    if config is None:
        config = json.loads((folder / "config.json").read_text())
    if run is None:
        run = {}
        if (folder / "run.json").is_file():
            with contextlib.suppress(ValueError):
                run = json.loads((folder / "run.json").read_text())
    if columns is None:
        columns = set(pq.ParquetFile(folder / "samples.parquet").schema_arrow.names)
    if metrics is None:
        metrics = []
        if (folder / "metrics.parquet").is_file():
            metrics = list(pq.ParquetFile(folder / "metrics.parquet").schema_arrow.names)
    return _marks(folder, config, run, columns, metrics)


def _marks(
    folder: Path | None,
    config: dict[str, Any],
    run: dict[str, Any],
    columns: set[str],
    metrics: list[str],
) -> dict[str, Any]:
    b, n = int(config["replicas"]), int(config["devices"])
    marks: dict[str, Any] = {"obstacles": [], "alarms": [], "goals": {}, "leader": None}
    env = config.get("environment") or {}
    if isinstance(env, dict) and "obstacles" in env:
        ob = env["obstacles"]
        c = np.asarray(ob.get("centers", []), dtype=float).reshape(-1, 3)
        r = np.broadcast_to(np.asarray(ob.get("radii", 0.0), dtype=float), (len(c),))
        marks["obstacles"] = [np.stack([c[:, 0], c[:, 1], r], axis=-1)] * b
    if isinstance(env, dict) and "alarms" in env:
        marks["alarms"] = alarms_of(env, config, float(config.get("duration", math.inf)))
    view = run.get("view") if isinstance(run.get("view"), dict) else {}
    params = run.get("params") if isinstance(run.get("params"), dict) else {}
    for key in params:
        if key.endswith("_x") and key[:-2] + "_y" in params:
            stem = key[:-2]
            if "goal" in stem or "target" in stem:
                with contextlib.suppress(TypeError, ValueError):
                    marks["goals"][stem] = (float(params[key]), float(params[stem + "_y"]))
    for name, xy in (view.get("goals") or {}).items():
        marks["goals"][str(name)] = (float(xy[0]), float(xy[1]))
    leader = view.get("leader", params.get("leader_id"))
    if isinstance(leader, (int, np.integer)) and not isinstance(leader, bool):
        leaders: list[int | None] = [int(leader)] * b
    else:
        lead = flags(folder, config, columns, LEADER_FLAGS, b, n)
        leaders = [None] * b
        if lead is not None:
            leaders = [int(np.flatnonzero(r)[0]) if r.sum() == 1 else None for r in lead]
    marks["leaders"] = leaders
    if leaders and leaders[0] is not None and all(x == leaders[0] for x in leaders):
        marks["leader"] = leaders[0]
    heal = flags(folder, config, columns, HEALER_FLAGS, b, n)
    marks["healers"] = [] if heal is None else [np.flatnonzero(r).tolist() for r in heal]
    marks["colour_by"] = _colour_by(config, columns, view)
    cov = view.get("coverage")
    measured = any(m in metrics for m in COVERAGE_METRICS)
    marks["coverage"] = bool(cov) if cov is not None else measured
    return marks

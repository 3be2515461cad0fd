"""Reading a finished run folder for the viewer: what it holds, checked, in viewer terms.

A run folder is what ``macroswarm run`` or ``Simulation.run(out=...)`` writes (see
:mod:`macroswarm.sim.recording.recorder`): ``config.json``, ``initial.parquet``,
``samples.parquet``,
``metrics.parquet`` and, from the command, ``run.json``. :func:`describe_run` checks the folder
and collects the *fields* (what a device can be coloured by), the metrics and the *marks*
(obstacles, alarms, goals, the leader) without reading the samples; the samples are read by
:mod:`.bundle`, a few row groups at a time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...sim.recording.recorder import columns_of
from ..marks import read_marks

REQUIRED = ("config.json", "initial.parquet", "samples.parquet")
"""The files a folder must hold to be a run."""


class ViewerError(ValueError):
    """Bad input to the viewer (not a run, a missing output, a port in use, ...)."""


@dataclass
class Field:
    """One thing a device can be coloured by.

    Attributes:
        name: shown in the colour-by menu (``speed``, ``offset_x``, ``|offset|``).
        kind: ``numeric``, ``bool`` or ``categorical`` (integers: team, leader id).
        columns: the Parquet columns it is computed from (one, or three for a vector's norm).
        static: a per-device constant from ``config.json``'s sensors (no time axis).
        values: ``(B, N)`` the constant's values when ``static``.
    """

    name: str
    kind: str
    columns: list[str]
    static: bool = False
    values: np.ndarray | None = None


@dataclass
class RunInfo:
    """What :func:`describe_run` found in a run folder.

    Attributes:
        folder: the run folder.
        config: ``config.json``.
        run: ``run.json`` (empty for a ``Simulation.run(out=...)`` folder).
        replicas, devices, samples: B, N and the number of recorded samples T (without t = 0).
        times: ``(T,)`` sample times, s.
        radius: ``(B,)`` communication radius of each replica, m (NaN when not recorded).
        fields: what a device can be coloured by.
        metrics: the metric names in ``metrics.parquet``.
        marks: what :func:`macroswarm.viz.marks.read_marks` finds: ``obstacles`` (per replica
            ``(M, 3)`` x, y, radius), ``alarms`` (per replica ``(A, 3)`` x, y, spawn time),
            ``goals`` (name → (x, y)), ``leader`` (an id or None), ``leaders`` (per replica),
            ``healers``, ``colour_by``, ``coverage``.
        has_z: whether any position leaves the plane z = 0.
    """

    folder: Path
    config: dict[str, Any]
    run: dict[str, Any]
    replicas: int
    devices: int
    samples: int
    times: np.ndarray
    radius: np.ndarray
    fields: list[Field]
    metrics: list[str]
    marks: dict[str, Any] = field(default_factory=dict)
    has_z: bool = False

    @property
    def title(self) -> str:
        """The scenario's name (or the program's) and the time span."""
        name = self.run.get("scenario") or str(self.config.get("program", "run")).split(".")[-1]
        end = float(self.times[-1]) if len(self.times) else 0.0
        return f"{name}: {self.devices} devices, {self.replicas} replica(s), 0–{end:g} s"


def _not_a_run(folder: Path) -> ViewerError:
    missing = [f for f in REQUIRED if not (folder / f).is_file()]
    runs = sorted(
        p.name for p in folder.iterdir() if p.is_dir() and all((p / f).is_file() for f in REQUIRED)
    )
    hint = ""
    if runs:
        shown = ", ".join(runs[:5]) + (", ..." if len(runs) > 5 else "")
        hint = f"; it holds {len(runs)} run folder(s), pass one of them: {shown}"
    return ViewerError(
        f"{str(folder)!r} is not a run folder: it lacks {', '.join(missing)} (a run folder is "
        f"what `macroswarm run --out DIR` or Simulation.run(out=DIR) writes){hint}"
    )


def _radius(config: dict[str, Any], b: int) -> np.ndarray:
    r = config.get("radius")
    try:
        a = np.asarray(r, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return np.full(b, np.nan)
    if a.size == 1:
        return np.full(b, float(a[0]))
    return a[:b] if a.size >= b else np.full(b, np.nan)


def fields_of_outputs(outputs: dict[str, dict[str, Any]]) -> list[Field]:
    """The fields of recorded outputs given as ``config["recording"]["outputs"]``.

    A scalar output is one field (booleans ``bool``, integers ``categorical``, floats
    ``numeric``); a vector ``(3,)`` gives its components and its norm ``|name|``; any other
    shape one numeric field per element.
    """
    out: list[Field] = []
    for name, spec in outputs.items():
        shape = tuple(spec.get("shape", ()))
        dtype = np.dtype(spec.get("dtype", "float64"))
        cols = columns_of(name, shape)
        if dtype == np.bool_:
            kind = "bool"
        elif np.issubdtype(dtype, np.integer):
            kind = "categorical"
        else:
            kind = "numeric"
        if shape == ():
            out.append(Field(name, kind, cols))
            continue
        out.extend(Field(c, "numeric" if kind == "categorical" else kind, [c]) for c in cols)
        if shape == (3,) and kind == "numeric":
            out.append(Field(f"|{name}|", "numeric", cols))
    return out


def _fields(config: dict[str, Any], columns: set[str], b: int, n: int) -> list[Field]:
    rec = config.get("recording", {}).get("outputs", {})
    out = [f for f in fields_of_outputs(rec) if all(c in columns for c in f.columns)]
    for name, spec in (config.get("sensors") or {}).items():
        if not isinstance(spec, dict) or "values" not in spec:
            continue
        try:
            v = np.asarray(spec["values"])
        except (TypeError, ValueError):
            continue
        if v.shape == (n,):
            v = np.broadcast_to(v, (b, n))
        if v.shape != (b, n):
            continue
        if v.dtype == np.bool_:
            kind = "bool"
        elif np.issubdtype(v.dtype, np.integer):
            kind = "categorical"
        elif np.issubdtype(v.dtype, np.floating):
            kind = "numeric"
        else:
            continue
        out.append(Field(name, kind, [], static=True, values=np.array(v)))
    return out


def marks_of(config: dict[str, Any], run: dict[str, Any] | None = None) -> dict[str, Any]:
    """The marks a run's page shows (obstacles, alarms, goals, the leader) from its
    ``config.json`` (and ``run.json``), as :attr:`RunInfo.marks` holds them: also for a run
    that has not run yet (``Simulation.config(duration)`` with ``duration``; flags recorded as
    outputs are then unknown, constant sensors are used)."""
    return read_marks(None, config, run or {}, set(), [])


def radius_of(config: dict[str, Any]) -> np.ndarray:
    """``(B,)`` the communication radius per replica from ``config.json`` (NaN: unknown), m."""
    return _radius(config, int(config["replicas"]))


def describe_run(folder: str | Path) -> RunInfo:
    """Check that ``folder`` is a run and say what it holds (reads no samples).

    Raises:
        ViewerError: the folder is missing, is not a run (names the files it lacks and any run
            folders inside it), records no positions, or its files disagree.
    """

    folder = Path(folder).expanduser()
    if not folder.exists():
        raise ViewerError(f"run folder {str(folder)!r} does not exist")
    if not folder.is_dir():
        raise ViewerError(f"{str(folder)!r} is a file, not a run folder")
    if not all((folder / f).is_file() for f in REQUIRED):
        raise _not_a_run(folder)
    try:
        config = json.loads((folder / "config.json").read_text())
        b, n = int(config["replicas"]), int(config["devices"])
        rec = config["recording"]
        t = int(rec["samples"])
        times = np.arange(1, t + 1) * int(rec["every_ticks"]) * float(config["dt"])
    except (ValueError, KeyError, TypeError) as e:
        raise ViewerError(
            f"{str(folder / 'config.json')!r} is not a simulation configuration ({e!r})"
        ) from None
    run: dict[str, Any] = {}
    if (folder / "run.json").is_file():
        try:
            run = json.loads((folder / "run.json").read_text())
        except ValueError:
            run = {}
    meta = _parquet_metadata(folder / "samples.parquet")
    columns = set(meta.schema.names)
    if not {"x", "y"} <= columns:
        raise ViewerError(
            f"{str(folder / 'samples.parquet')!r} records no positions (columns x, y); "
            f"it has: {', '.join(sorted(columns)) or 'none'}"
        )
    if meta.num_rows != t * b * n:
        raise ViewerError(
            f"{str(folder / 'samples.parquet')!r} has {meta.num_rows} rows, expected "
            f"samples × replicas × devices = {t} × {b} × {n} = {t * b * n} (incomplete run?)"
        )
    metrics: list[str] = []
    if (folder / "metrics.parquet").is_file():
        names = _parquet_metadata(folder / "metrics.parquet").schema.names
        metrics = [c for c in names if c not in ("time", "replica")]
    fields = _fields(config, columns, b, n)
    has_z = "z" in columns and _any_z(folder)
    if has_z:
        fields.insert(0, Field("z", "numeric", ["z"]))
    return RunInfo(
        folder=folder,
        config=config,
        run=run,
        replicas=b,
        devices=n,
        samples=t,
        times=times,
        radius=_radius(config, b),
        fields=fields,
        metrics=metrics,
        marks=read_marks(folder, config, run, columns, metrics),
        has_z=has_z,
    )


def _parquet_metadata(path: Path) -> Any:
    """The Parquet metadata of ``path``.

    Raises:
        ViewerError: the file is not readable Parquet (truncated or corrupt); names the file.
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(path).metadata
    except (pa.ArrowException, OSError) as e:
        raise ViewerError(
            f"{str(path)!r} is not a readable Parquet file (truncated or corrupt?): {e}"
        ) from None


def _any_z(folder: Path) -> bool:
    """Whether the ``z`` column leaves 0 (from the Parquet statistics when present)."""
    import pyarrow.parquet as pq

    f = pq.ParquetFile(folder / "samples.parquet")
    j = f.schema_arrow.get_field_index("z")
    for g in range(f.metadata.num_row_groups):
        st = f.metadata.row_group(g).column(j).statistics
        if st is None or not st.has_min_max:
            return True
        if st.min != 0 or st.max != 0:
            return True
    return False

"""A PNG of a run's trajectories in the paper's style, and the reading of a result folder for it.

:func:`save_trace` writes :func:`~macroswarm.viz.picture.trace_figure` (paths as lines whose
opacity grows with time, start and end marks, the leader, healers, goals, obstacles, alarms, a
legend, colour by id or by an output) as a PNG; :func:`save_run_trace` draws one replica of a
result folder with the marks :func:`~macroswarm.viz.marks.read_marks` finds there (the viewer
reads the same), reading only what it draws. Uses matplotlib's Agg backend (no display needed).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .picture import MAX_DEVICES, MAX_SAMPLES, pick, trace_figure

__all__ = [
    "MAX_DEVICES",
    "MAX_SAMPLES",
    "read_replica",
    "run_trace_inputs",
    "save_run_trace",
    "save_trace",
    "world_of",
]


def save_trace(
    path: str | os.PathLike[str], positions: Any, *, dpi: int = 120, **marks: Any
) -> str:
    """Draw the trajectories of one replica and write them as a PNG.

    Args:
        path: the file to write (``.png``).
        positions: ``(T, B, N, 3)`` or ``(T, N, 3)`` recorded positions, metres.
        dpi: resolution.
        **marks: what :func:`~macroswarm.viz.picture.trace_figure` takes besides the
            positions: ``alive``, ``times``, ``replica``, ``obstacles``, ``obstacle_radius``,
            ``points`` (alarms), ``goals``, ``leader``, ``healers``, ``colour``,
            ``colour_name``, ``coverage``, ``title``.
    Returns:
        The path written.
    """
    import matplotlib.pyplot as plt

    fig = trace_figure(positions, **marks)
    try:
        fig.savefig(path, dpi=dpi, bbox_inches="tight")
    finally:
        plt.close(fig)
    return str(path)


# -- a run folder's picture, reading only what it draws -------------------------------------


def read_replica(
    folder: str | os.PathLike[str], replica: int = 0, max_samples: int = MAX_SAMPLES
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The positions of one replica from a result folder, at most ``max_samples`` samples.

    Reads ``initial.parquet`` (time 0) and, from ``samples.parquet``, only the columns
    ``time``, ``replica``, ``device``, ``alive``, ``x``, ``y``, ``z``, one row group (one
    streamed chunk) at a time and only the row groups holding a chosen time, keeping the rows
    of ``replica`` at evenly spaced sample times (the last one always): memory is bounded by
    one row group plus ``max_samples × N``, whatever the run's length.

    Returns:
        ``times`` ``(T,)`` s, ``positions`` ``(T, N, 3)`` m and ``alive`` ``(T, N)``, with
        ``T <= max_samples + 1`` (time 0 first).
    """
    times, pos, alive, _ = read_replica_columns(folder, replica, max_samples)
    return times, pos, alive


def read_replica_columns(
    folder: str | os.PathLike[str],
    replica: int = 0,
    max_samples: int = MAX_SAMPLES,
    columns: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """:func:`read_replica` and the recorded ``columns`` of the same rows.

    Returns:
        ``times``, ``positions``, ``alive`` as :func:`read_replica`, and per column a ``(T, N)``
        array (its Parquet type; at time 0, which ``initial.parquet`` does not record, the
        first sample's values).
    """
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    folder = os.fspath(folder)
    init = pq.read_table(
        os.path.join(folder, "initial.parquet"), filters=[("replica", "=", replica)]
    )
    order = np.argsort(init.column("device").to_numpy())
    p0 = np.stack([init.column(c).to_numpy()[order] for c in "xyz"], axis=-1)
    n = len(p0)
    samples = pq.ParquetFile(os.path.join(folder, "samples.parquet"))
    groups = range(samples.num_row_groups)  # one row group (one streamed chunk) at a time
    all_times = np.zeros(0)
    for g in groups:
        t = samples.read_row_group(g, columns=["time"]).column(0).to_numpy()
        all_times = np.union1d(all_times, np.unique(t))
    keep = all_times[pick(len(all_times), max_samples)]
    pos = np.zeros((len(keep), n, 3))
    alive = np.zeros((len(keep), n), dtype=bool)
    schema = samples.schema_arrow
    extra = {
        c: np.zeros((len(keep), n), dtype=schema.field(c).type.to_pandas_dtype()) for c in columns
    }
    cols = ["time", "replica", "device", "alive", "x", "y", "z", *columns]
    wanted = _arrow(keep)
    for g in groups:
        t = samples.read_row_group(g, columns=["time"]).column(0)
        if not pc.any(pc.is_in(t, value_set=wanted)).as_py():
            continue
        batch = samples.read_row_group(g, columns=cols)
        mask = pc.and_(
            pc.equal(batch.column("replica"), replica),
            pc.is_in(batch.column("time"), value_set=wanted),
        )
        rows = batch.filter(mask)
        if rows.num_rows == 0:
            continue
        ti = np.searchsorted(keep, rows.column("time").to_numpy())  # exact: same values
        dev = rows.column("device").to_numpy()
        alive[ti, dev] = rows.column("alive").to_numpy(zero_copy_only=False)
        for j, c in enumerate("xyz"):
            pos[ti, dev, j] = rows.column(c).to_numpy()
        for c, a in extra.items():
            a[ti, dev] = rows.column(c).to_numpy(zero_copy_only=False)
        del batch, rows
    times = np.concatenate([[0.0], keep])
    first = {c: np.concatenate([a[:1], a]) if len(a) else a for c, a in extra.items()}
    return (
        times,
        np.concatenate([p0[None], pos]),
        np.concatenate([np.ones((1, n), bool), alive]),
        first,
    )


def _arrow(values: np.ndarray) -> Any:
    import pyarrow as pa

    return pa.array(values, type=pa.float64())


def world_of(
    environment: Any, seeds: Any, n: int, duration: float, replica: int = 0
) -> dict[str, Any]:
    """What a picture draws of an :class:`~macroswarm.sim.Environment` for one replica.

    Obstacles from their public ``centers`` / ``radii``; alarms from what metrics see of them
    (``frame.env``'s documented ``alarms_position`` and ``alarms_spawned`` at ``duration``).

    Returns:
        A dict with (when present) ``obstacles`` ``(M, 3)`` m, ``obstacle_radius`` ``(M,)`` m
        and ``points`` ``(P, 3)`` m (the alarms spawned by the end), ready for
        :func:`save_trace`.
    """
    out: dict[str, Any] = {}
    if environment is None:
        return out
    from ..sim.world.environment import Obstacles

    for comp in getattr(environment, "components", ()):
        if isinstance(comp, Obstacles):
            c = np.asarray(comp.centers, dtype=float)
            out["obstacles"] = c[replica] if c.ndim == 3 else c
            out["obstacle_radius"] = np.asarray(comp.radii, dtype=float)
    one = np.asarray(seeds, dtype=np.uint64)[replica : replica + 1]
    static = environment.resolve(one, n, duration)
    env = environment.frame(np, static, environment.init(np, static), duration)
    if "alarms_position" in env and "alarms_spawned" in env:
        out["points"] = np.asarray(env["alarms_position"])[0][np.asarray(env["alarms_spawned"])[0]]
    return out


ID_COLOURS = ("id", "device")
"""``colour_by`` names of the default colouring, by device id (unless an output has the name)."""


def save_run_trace(
    folder: str | os.PathLike[str],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    world: dict[str, Any] | None = None,
    replica: int = 0,
    colour_by: str | None = None,
) -> str:
    """Draw replica ``replica`` of the result folder ``folder`` into ``path`` (a PNG).

    What is drawn is :func:`run_trace_inputs`'s (the same arguments).
    """
    positions, kwargs = run_trace_inputs(
        folder, title=title, world=world, replica=replica, colour_by=colour_by
    )
    return save_trace(path, positions, **kwargs)


def run_trace_inputs(
    folder: str | os.PathLike[str],
    *,
    title: str | None = None,
    world: dict[str, Any] | None = None,
    replica: int = 0,
    colour_by: str | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The positions ``(T, N, 3)`` and the keyword arguments of
    :func:`~macroswarm.viz.picture.trace_figure` that draw replica ``replica`` of ``folder``.

    The marks (leader, healers, goals, obstacles, alarms spawned by the end, what to colour by,
    the visited area) are :func:`~macroswarm.viz.marks.read_marks`'s, the viewer's; ``world``
    (:func:`world_of`'s dict, from the simulation itself) fills in obstacles and alarms the
    folder does not describe. ``colour_by`` names a recorded output to colour by (default: the
    marks' ``colour_by``, else the device id). Reads only what it draws (:func:`read_replica`,
    plus the colour's column and the last sample of a recorded leader flag).
    """
    import json

    from .marks import read_marks

    folder = Path(folder)
    config = json.loads((folder / "config.json").read_text())
    b = int(config.get("replicas", 1))
    if (
        isinstance(replica, bool)
        or not isinstance(replica, int | np.integer)
        or not 0 <= replica < b
    ):
        raise ValueError(f"replica {replica!r}: this run has replicas 0..{b - 1}")
    marks = read_marks(folder, config=config)
    name = colour_by or marks.get("colour_by")
    recorded_outputs = (config.get("recording") or {}).get("outputs") or {}
    if colour_by in ID_COLOURS and colour_by not in recorded_outputs:
        name = None  # the default colouring, asked for by name
    if name is not None:
        import pyarrow.parquet as pq

        recorded = pq.ParquetFile(folder / "samples.parquet").schema_arrow.names
        outputs = sorted(recorded_outputs)
        if name not in recorded and colour_by is not None:
            raise ValueError(
                f"cannot colour by {name!r}: not a recorded column; recorded outputs: "
                f"{', '.join(outputs) or 'none'} (or 'id', the default)"
            )
        name = name if name in recorded else None
    times, pos, alive, extra = read_replica_columns(folder, replica, columns=[name] if name else ())
    draw: dict[str, Any] = dict(world or {})
    obstacles = marks["obstacles"][replica] if marks["obstacles"] else None
    if obstacles is not None and len(obstacles):
        draw["obstacles"], draw["obstacle_radius"] = obstacles[:, :2], obstacles[:, 2]
    if marks["alarms"]:
        a = marks["alarms"][replica]
        draw["points"] = a[a[:, 2] <= times[-1], :2]
    if title is None:
        run = {}
        if (folder / "run.json").is_file():
            run = json.loads((folder / "run.json").read_text())
        scenario = run.get("scenario") or str(config.get("program", "run")).split(".")[-1]
        title = f"{scenario}: replica {replica} of {config.get('replicas', 1)}"
    return pos, dict(
        alive=alive,
        times=times,
        title=title,
        goals=marks["goals"],
        leader=marks["leaders"][replica] if marks["leaders"] else None,
        healers=marks["healers"][replica] if marks["healers"] else (),
        colour=extra.get(name) if name else None,
        colour_name=name,
        coverage=marks["coverage"],
        **draw,
    )

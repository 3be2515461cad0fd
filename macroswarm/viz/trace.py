"""A PNG of a run's trajectories in the paper's style, and the reading of a result folder for it.

One colour per device; every recorded position is a dot, older positions fainter; the final
positions are drawn larger and opaque. Obstacles (grey discs) and points of interest such as the
rescue scenario's alarms (red crosses) are drawn when given. Uses matplotlib's Agg backend
(no display needed).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

MAX_SAMPLES = 200
"""At most this many time samples are drawn (evenly spaced, the last one always kept)."""

MAX_DEVICES = 1000
"""At most this many devices are drawn (evenly spaced ids)."""


def _pick(n: int, limit: int) -> np.ndarray:
    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(int))


def _as_points(points: Any) -> np.ndarray | None:
    if points is None:
        return None
    a = np.asarray(points, dtype=float)
    if a.size == 0:
        return None
    return a.reshape(-1, a.shape[-1])[:, :2]


def save_trace(
    path: str | os.PathLike[str],
    positions: Any,
    *,
    alive: Any = None,
    times: Any = None,
    replica: int = 0,
    obstacles: Any = None,
    obstacle_radius: float | Any = None,
    points: Any = None,
    title: str | None = None,
    dpi: int = 120,
) -> str:
    """Draw the trajectories of one replica and write them as a PNG.

    Args:
        path: the file to write (``.png``).
        positions: ``(T, B, N, 3)`` or ``(T, N, 3)`` recorded positions, metres.
        alive: ``(T, B, N)`` / ``(T, N)`` booleans; positions of removed devices are not drawn.
        times: ``(T,)`` sample times, seconds (only used in the title).
        replica: which replica to draw.
        obstacles: ``(M, 2|3)`` obstacle centres, metres.
        obstacle_radius: their radius (a number or ``(M,)``), metres; small markers if None.
        points: ``(P, 2|3)`` points of interest (e.g. alarms), drawn as red crosses.
        title: the figure's title (default: the number of devices and the time span).
        dpi: resolution.
    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    pos = np.asarray(positions, dtype=float)
    if pos.ndim == 3:
        pos = pos[:, None]
    if pos.ndim != 4 or pos.shape[-1] < 2:
        raise ValueError(f"positions must be (T, B, N, 3) or (T, N, 3), got {pos.shape}")
    t_all, _, n, _ = pos.shape
    live = np.ones(pos.shape[:3], dtype=bool) if alive is None else np.asarray(alive, bool)
    if live.ndim == 2:
        live = live[:, None]
    ts = _pick(t_all, MAX_SAMPLES)
    ds = _pick(n, MAX_DEVICES)
    xy = pos[ts][:, replica][:, ds, :2]  # (T', N', 2)
    ok = live[ts][:, replica][:, ds]

    cmap = plt.get_cmap("tab20" if len(ds) <= 20 else "hsv")
    base = np.array([cmap(i % cmap.N if len(ds) <= 20 else i / len(ds)) for i in range(len(ds))])
    age = np.linspace(0.08, 0.7, len(ts)) if len(ts) > 1 else np.full(len(ts), 0.7)
    colours = np.broadcast_to(base[None], (len(ts), len(ds), 4)).copy()
    colours[..., 3] = age[:, None]

    fig, ax = plt.subplots(figsize=(6.4, 6.4))
    try:
        m = ok.reshape(-1)
        ax.scatter(
            xy[..., 0].reshape(-1)[m],
            xy[..., 1].reshape(-1)[m],
            s=4,
            c=colours.reshape(-1, 4)[m],
            linewidths=0,
        )
        if len(ts):
            last = ok[-1]
            ax.scatter(
                xy[-1, last, 0],
                xy[-1, last, 1],
                s=22,
                c=base[last],
                edgecolors="k",
                linewidths=0.4,
                zorder=3,
            )
        obs = _as_points(obstacles)
        if obs is not None:
            if obstacle_radius is None:
                ax.scatter(obs[:, 0], obs[:, 1], s=60, marker="s", c="0.4", zorder=2)
            else:
                r = np.broadcast_to(np.asarray(obstacle_radius, float), (len(obs),))
                discs = [Circle((x, y), rr) for (x, y), rr in zip(obs, r, strict=True)]
                ax.add_collection(
                    PatchCollection(discs, facecolor="0.6", edgecolor="0.3", alpha=0.7, zorder=2)
                )
        pts = _as_points(points)
        if pts is not None:
            ax.scatter(pts[:, 0], pts[:, 1], s=50, marker="x", c="red", linewidths=1.5, zorder=4)
        if title is None:
            span = ""
            if times is not None and len(np.asarray(times)):
                tt = np.asarray(times, dtype=float)
                span = f", t = {tt[0]:g}..{tt[-1]:g} s"
            title = f"{n} devices{span}"
        ax.set_title(title)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.grid(True, alpha=0.2)
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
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
    keep = all_times[_pick(len(all_times), max_samples)]
    pos = np.zeros((len(keep), n, 3))
    alive = np.zeros((len(keep), n), dtype=bool)
    cols = ["time", "replica", "device", "alive", "x", "y", "z"]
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
        del batch, rows
    times = np.concatenate([[0.0], keep])
    return (
        times,
        np.concatenate([p0[None], pos]),
        np.concatenate([np.ones((1, n), bool), alive]),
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
    from ..sim.environment import Obstacles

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


def save_run_trace(
    folder: str | os.PathLike[str],
    path: str | os.PathLike[str],
    *,
    title: str | None = None,
    world: dict[str, Any] | None = None,
    replica: int = 0,
) -> str:
    """Draw replica ``replica`` of the result folder ``folder`` into ``path`` (a PNG).

    Reads only what it draws (:func:`read_replica`); ``world`` is :func:`world_of`'s dict.
    """
    times, pos, alive = read_replica(folder, replica)
    return save_trace(path, pos, alive=alive, times=times, title=title, **(world or {}))

"""Per-device round logs and their merge into a result folder like a simulation run's.

A device with ``--log DIR`` appends one JSON line per round to ``DIR/device-<id>.jsonl``
(created if missing; an existing file is continued only if it is a round log, e.g. the
device's own before a restart; flushed every line, so a killed device leaves a readable log; a
truncated last line is skipped): ``wall`` (Unix s), ``time`` (s since the swarm's origin),
``round``, ``x, y, z`` (true position, m), ``vx, vy, vz`` (applied velocity, m/s),
``neighbours``, ``outputs`` (the program's named outputs, its velocity goal as ``goal`` and its
actuators, per-device values as nested lists), ``counters`` (messages accepted and dropped by
reason), ``latency`` (ages of the exports accepted for this round, s), ``bytes`` (of the
message sent) and ``cpu`` (process CPU seconds so far). The swarm key is never written.

:func:`merge` samples the logs of a swarm every ``record_every`` seconds (each device's last
round at or before the sample time) into plain arrays (:class:`Merged`: what a simulation
result holds, with one replica). The runtime does not import the simulator: the scenarios layer
turns them into a :class:`~macroswarm.sim.SimulationResult` and writes its files
(``samples.parquet``, ``metrics.parquet``, ``initial.parquet``, ``config.json``: the layout of
a simulation run, so :meth:`~macroswarm.sim.SimulationResult.load` and the viewers read it;
:func:`macroswarm.scenarios._runtime.save_merged`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from ..core.tree import flatten


def named_outputs(out: Any) -> dict[str, np.ndarray]:
    """The per-device values ``(...)`` of a device's outputs (leaves ``(1, 1, ...)``), by name.

    A bare velocity is ``goal`` (another bare value ``value``); a dict's ``velocity`` is
    ``goal``, its actuators keep their names, and a structured value ``name`` gives ``name.0``,
    ``name.1``, ...
    """
    items: dict[str, Any] = {}
    if isinstance(out, dict):
        for k, v in out.items():
            if k == "velocity":
                items["goal"] = v
            elif k == "actuators" and isinstance(v, dict):
                items.update(v)
            else:
                items[str(k)] = v
    else:
        a = np.asarray(getattr(out, "data", out)) if not isinstance(out, tuple) else None
        vector = a is not None and a.shape == (1, 1, 3) and a.dtype.kind == "f"
        items["goal" if vector else "value"] = out
    flat: dict[str, np.ndarray] = {}
    for k, v in items.items():
        leaves, _ = flatten(v)
        for i, leaf in enumerate(leaves):
            a = np.asarray(getattr(leaf, "data", leaf))
            if a.ndim >= 2 and a.shape[:2] == (1, 1) and a.dtype.kind in "biuf":
                flat[k if len(leaves) == 1 else f"{k}.{i}"] = a[0, 0]
    return flat


RECORD_KEYS = ("wall", "time", "round", "x", "y", "z")
"""Keys every round record has: how an existing file is recognised as a round log."""


class LogError(ValueError):
    """A round log that cannot be written (the message says what to change)."""


class RoundLog:
    """Appends a device's rounds to ``folder/device-<id>.jsonl``.

    The folder is created if missing. An existing file is continued only if it is a round log
    (a restarted device); anything else there is refused. A log that got no round is removed
    again by :meth:`close` if this object created it (with the folders it created).

    Raises:
        LogError: the folder cannot be created or written, or the file is not a round log.
    """

    def __init__(self, folder: str | Path, device_id: int) -> None:
        folder = Path(folder)
        self.path = folder / f"device-{int(device_id)}.jsonl"
        self.records = 0
        self._created: list[Path] = []
        if folder.exists() and not folder.is_dir():
            raise LogError(
                f"{str(folder)!r} is a file, not a folder: give a folder (it is created if "
                f"missing) where the device writes {self.path.name}"
            )
        missing = [p for p in (folder, *folder.parents) if not p.exists()]
        try:
            for d in reversed(missing):
                d.mkdir()
                self._created.append(d)
        except OSError as e:
            self._remove_created()
            raise LogError(
                f"cannot create the folder {str(folder)!r} ({e.strerror or e}): give a folder "
                "that exists or can be created, and is writable"
            ) from None
        if self.path.is_dir():
            raise LogError(f"{str(self.path)!r} is a folder, not a log file: remove it")
        self._new = not self.path.exists()
        if not self._new and not _is_round_log(self.path):
            raise LogError(
                f"{str(self.path)!r} exists and is not a round log of a device: it is not "
                "overwritten; remove it or give another folder"
            )
        try:
            self.file: TextIO = open(self.path, "a", encoding="utf-8", buffering=1)  # noqa: SIM115
            if not self._new and _ends_mid_line(self.path):  # a device killed mid-record
                self.file.write("\n")
        except OSError as e:
            self._remove_created()
            raise LogError(
                f"cannot write {str(self.path)!r} ({e.strerror or e}): give a writable folder"
            ) from None

    def __call__(self, device: Any, out: Any) -> None:
        body = device.body
        pos = np.asarray(getattr(body, "true_position", body.position)(), float)
        vel = np.asarray(body.velocity(), float)
        rec = {
            "wall": device.last_time,
            "time": device.last_time - device.origin,
            "round": device.rounds - 1,
            "x": pos[0],
            "y": pos[1],
            "z": pos[2],
            "vx": vel[0],
            "vy": vel[1],
            "vz": vel[2],
            "neighbours": device.neighbours,
            "outputs": {k: v.tolist() for k, v in named_outputs(out).items()},
            "counters": device.counters(),
            "latency": [round(x, 6) for x in device.latency],
            "bytes": device.message_bytes,
            "cpu": time.process_time(),
        }
        self.file.write(json.dumps(rec, default=float) + "\n")
        self.records += 1

    def close(self) -> None:
        """Close the file; remove it if this object created it and no round was written."""
        self.file.close()
        if self._new and self.records == 0:
            self.path.unlink(missing_ok=True)
            self._remove_created()

    def _remove_created(self) -> None:
        for d in reversed(self._created):
            try:
                d.rmdir()
            except OSError:
                break
        self._created = []


def _ends_mid_line(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() == 0:
            return False
        f.seek(-1, 2)
        return f.read(1) != b"\n"


def _is_round_log(path: Path) -> bool:
    """Whether ``path`` is empty or starts with a round record (what :class:`RoundLog` writes)."""
    try:
        with open(path, encoding="utf-8") as f:
            first = f.readline()
    except (OSError, UnicodeDecodeError):
        return False
    if not first:
        return True
    try:
        rec = json.loads(first)
    except json.JSONDecodeError:
        return False
    return isinstance(rec, dict) and all(k in rec for k in RECORD_KEYS)


def read(path: str | Path) -> list[dict[str, Any]]:
    """The complete records of one device log (a truncated last line is skipped)."""
    out = []
    with open(path, encoding="utf-8") as f:
        for line in f:
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                continue
    return out


def read_all(folder: str | Path) -> dict[int, list[dict[str, Any]]]:
    """Every device log in ``folder``, by device id."""
    logs = {}
    for p in sorted(Path(folder).glob("device-*.jsonl")):
        logs[int(p.stem.split("-", 1)[1])] = read(p)
    return logs


def outcome_of(
    logs: dict[int, list[dict[str, Any]]], n: int, metrics: dict[str, np.ndarray], alive: np.ndarray
) -> dict[str, Any]:
    """What a device swarm's run came to (``outcome.json``): the rounds each device logged,
    the devices alive at the last sample, and each metric's last value (None if not finite).

    Args:
        logs: the device logs by id. n: devices. metrics: name → ``(T, 1)``.
        alive: ``(T, 1, N)`` the samples' alive flags.
    """
    rounds = [len(logs.get(i, [])) for i in range(n)]
    final = {}
    for name, values in metrics.items():
        v = float(values[-1, 0]) if len(values) else math.nan
        final[name] = v if math.isfinite(v) else None
    return {
        "stats": {
            "rounds": int(sum(rounds)),
            "rounds_per_device": {"min": min(rounds, default=0), "max": max(rounds, default=0)},
            "devices_logged": int(sum(r > 0 for r in rounds)),
        },
        "alive_at_end": int(alive[-1].sum()) if len(alive) else 0,
        "metrics": final,
    }


def sample(
    logs: dict[int, list[dict[str, Any]]], n: int, times: np.ndarray, stale: float
) -> dict[str, Any]:
    """Samples ``(T, 1, N, ...)`` of the logs at ``times`` (s since the origin).

    A device is ``alive`` at a sample if its last round before it is at most ``stale`` s old.
    """
    t = len(times)
    pos = np.zeros((t, 1, n, 3))
    vel = np.zeros((t, 1, n, 3))
    alive = np.zeros((t, 1, n), bool)
    outs: dict[str, np.ndarray] = {}
    for dev, recs in logs.items():
        if not recs or not 0 <= dev < n:
            continue
        rt = np.array([r["time"] for r in recs])
        order = np.argsort(rt, kind="stable")
        rt = rt[order]
        recs = [recs[i] for i in order]
        idx = np.searchsorted(rt, times, side="right") - 1
        have = idx >= 0
        j = np.maximum(idx, 0)
        alive[:, 0, dev] = have & (times - rt[j] <= stale)
        xyz = np.array([[r["x"], r["y"], r["z"]] for r in recs])
        vxyz = np.array([[r["vx"], r["vy"], r["vz"]] for r in recs])
        first = xyz[0]
        pos[:, 0, dev] = np.where(have[:, None], xyz[j], first)
        vel[:, 0, dev] = np.where(have[:, None], vxyz[j], 0.0)
        for name in recs[-1]["outputs"]:
            vals = [r["outputs"].get(name) for r in recs]
            if any(v is None for v in vals):
                continue
            a = np.asarray(vals)
            if name not in outs:
                outs[name] = np.zeros((t, 1, n) + a.shape[1:], a.dtype)
            if outs[name].shape[3:] == a.shape[1:]:
                outs[name][:, 0, dev] = a[j]
    return {"positions": pos, "velocity": vel, "alive": alive, "outputs": outs}


@dataclass(frozen=True)
class Merged:
    """A swarm's logs sampled like a simulation run with one replica (``B = 1``), numpy arrays:
    the fields of a :class:`~macroswarm.sim.SimulationResult`.

    Attributes:
        times: ``(T,)`` sample times, s since the swarm's origin.
        metrics: name → ``(T, 1)``.
        config: the run's configuration, with its ``recording`` section.
        initial_positions: ``(1, N, 3)`` positions at time 0, m.
        positions: ``(T, 1, N, 3)`` m. alive: ``(T, 1, N)``.
        outputs: name → ``(T, 1, N, ...)`` (the logged outputs and ``velocity``).
        outcome: what the run came to (``outcome.json``; :func:`outcome_of`).
    """

    times: np.ndarray
    metrics: dict[str, np.ndarray]
    config: dict[str, Any]
    initial_positions: np.ndarray
    positions: np.ndarray
    alive: np.ndarray
    outputs: dict[str, np.ndarray]
    outcome: dict[str, Any]


def merge(
    logs_dir: str | Path,
    *,
    n: int,
    duration: float,
    record_every: float,
    config: dict[str, Any],
    initial: np.ndarray,
    metrics: dict[str, Callable[[Any, Any], Any]] | None = None,
    stale: float = math.inf,
) -> Merged:
    """A swarm's logs sampled every ``record_every`` seconds, with the metrics evaluated per
    sample (plain arrays; :func:`macroswarm.scenarios._runtime.save_merged` makes them a result
    folder).

    Args:
        logs_dir: the devices' ``--log`` folder.
        n: devices. duration: seconds sampled. record_every: seconds between samples.
        config: the run's configuration (the recording section is added).
        initial: ``(N, 3)`` initial positions, m.
        metrics: name → ``fn(frame, xp) -> (B,)`` (a scenario's metrics), evaluated per sample.
        stale: seconds after its last round a device counts as no longer alive.
    """
    from ..metrics.frame import Frame

    steps = max(1, int(math.floor(duration / record_every + 1e-9)))
    times = np.arange(1, steps + 1) * record_every
    logs = read_all(logs_dir)
    s = sample(logs, n, times, stale)
    mets: dict[str, np.ndarray] = {}
    skipped: dict[str, str] = {}
    # the T samples as the replica axis of one frame: one call per metric
    frame = Frame(
        positions=s["positions"][:, 0],
        velocity=s["velocity"][:, 0],
        alive=s["alive"][:, 0],
        outputs={k: v[:, 0] for k, v in s["outputs"].items()},
        env={},
        time=times,
    )
    for name, fn in (metrics or {}).items():
        try:
            mets[name] = np.asarray(fn(frame, np), float).reshape(steps, 1)
        except Exception as e:  # a metric that needs what devices do not log
            skipped[name] = f"{type(e).__name__}: {e}"
    outs = dict(s["outputs"])
    outs["velocity"] = s["velocity"]
    shapes = {k: (tuple(v.shape[3:]), str(v.dtype)) for k, v in outs.items()}
    cfg = dict(config)
    cfg.update(replicas=1, devices=n, dt=record_every, duration=duration, ticks=steps)
    cfg["recording"] = {
        "every": record_every,
        "every_ticks": 1,
        "samples": steps,
        "outputs": {k: {"shape": list(sh), "dtype": d} for k, (sh, d) in shapes.items()},
        "metrics": list(mets),
    }
    if skipped:
        cfg["metrics_skipped"] = skipped
    return Merged(
        times=times,
        metrics=mets,
        config=cfg,
        initial_positions=np.asarray(initial, float).reshape(1, n, 3),
        positions=s["positions"],
        alive=s["alive"],
        outputs=outs,
        outcome=outcome_of(logs, n, mets, s["alive"]),
    )

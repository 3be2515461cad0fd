"""``swarm-local``: N device processes on loopback, placed as a scenario's deployment.

The launcher builds the scenario once to check it (N must be its deployment's size; no
environment or failures, which devices do not simulate), generates a fresh swarm key (passed to
the children in their environment, never written), picks N free loopback ports, and starts
``python -m macroswarm.runtime device --scenario ...`` per device: each rebuilds the scenario's
program and takes its own position, range, speed and sensors from it. When every device has run
its first round, the run lasts ``duration`` seconds; then all children get SIGTERM (SIGKILL
after a grace period), also on Ctrl-C or an error, and each one stops by itself if the launcher
dies. The round logs are merged into a result folder in the layout of a simulation run.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

from ..files import OutputError, Staging, write_json
from .programs import ProgramError, scenario
from .security import KEY_ENV, SwarmKey

GRACE = 5.0  # seconds a child has to stop after SIGTERM
STARTUP = 120.0  # seconds the devices have to start


class LocalError(ValueError):
    """Bad input to ``swarm-local``."""


def free_ports(n: int) -> list[int]:
    """``n`` distinct free TCP ports on 127.0.0.1 (bound, read, released)."""
    socks, ports = [], []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind(("127.0.0.1", 0))
            socks.append(s)
            ports.append(s.getsockname()[1])
    finally:
        for s in socks:
            s.close()
    return ports


def endpoints(n: int) -> list[str]:
    """``n`` loopback Zenoh endpoints on free ports."""
    return [f"tcp/127.0.0.1:{p}" for p in free_ports(n)]


def device_command(i: int, eps: list[str], args: list[str]) -> list[str]:
    """The command line of device ``i``: it listens on its endpoint and connects to the
    others (so any device can die without splitting the swarm)."""
    cmd = [sys.executable, "-m", "macroswarm.runtime", "device", "--id", str(i)]
    cmd += ["--listen", eps[i]]
    for j, e in enumerate(eps):
        if j != i:
            cmd += ["--connect", e]
    return cmd + args


def spawn(cmd: list[str], key: SwarmKey | str, stderr: Any = None) -> subprocess.Popen:
    """Start a device process with the swarm key in its environment."""
    env = dict(os.environ)
    env.update({KEY_ENV: key} if isinstance(key, str) else key.environment())
    return subprocess.Popen(
        cmd, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr
    )


def stop_all(procs: list[subprocess.Popen], grace: float = GRACE) -> None:
    """SIGTERM every child still running, then SIGKILL what is left after ``grace`` s."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    end = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(max(0.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _first_rounds(logs: Path, n: int) -> int:
    count = 0
    for i in range(n):
        f = logs / f"device-{i}.jsonl"
        if f.is_file() and f.stat().st_size > 0:
            count += 1
    return count


def swarm_local(
    n: int,
    name: str,
    sets: dict[str, str],
    *,
    duration: float | None = None,
    seed: int = 0,
    period: float | None = None,
    record_every: float | None = None,
    out: str | Path | None = None,
    stream: Any = sys.stdout,
) -> int:
    """Run the scenario ``name`` as ``n`` device processes; write the result folder.

    Returns:
        0 when every device ran to the end, 1 if one failed (its error is shown).
    Raises:
        LocalError: bad input (the message says what to change).
    """
    try:
        sc, sim, run, params, _ = scenario(name, sets, seed)
    except ProgramError as e:
        raise LocalError(str(e)) from None
    if n != sim.n:
        raise LocalError(
            f"scenario {name!r} with these settings deploys {sim.n} devices, not {n}: give "
            f"N = {sim.n}, or change the deployment's size with --set (e.g. --set rows=3 "
            "--set cols=3 where the scenario has rows and cols)"
        )
    if sim.environment is not None:
        raise LocalError(f"scenario {name!r} needs the simulator's environment; devices do not")
    if sim.failures:
        raise LocalError(f"scenario {name!r} removes devices (failures); set them off")
    duration = sc.duration if duration is None else float(duration)
    if not (math.isfinite(duration) and duration > 0):
        raise LocalError(f"--duration {duration}: must be a positive number of seconds")
    sim_period = float(sim.schedule.resolve(1, sim.n, sim.dt).period[0])
    period = sim_period if period is None else float(period)
    if not (math.isfinite(period) and period > 0):
        raise LocalError(f"--period {period}: must be a positive number of seconds")
    every = float(record_every or run.get("record_every") or period)
    if not every > 0:
        raise LocalError(f"--record-every {every}: must be > 0 s")
    target = Path(out) if out else _default_out(name)
    try:
        staging = Staging(target)
    except OutputError as e:
        raise LocalError(str(e)) from None

    key = SwarmKey.generate()
    with staging as folder:
        logs = folder / "devices"
        logs.mkdir()
        eps = endpoints(n)
        origin = time.time()
        common = ["--scenario", name, "--seed", str(seed), "--period", repr(period)]
        for k, v in sets.items():
            common += ["--set", f"{k}={v}"]
        common += ["--log", str(logs), "--origin", repr(origin), "--parent-pid", str(os.getpid())]
        procs: list[subprocess.Popen] = []
        errs = [open(logs / f"device-{i}.stderr", "wb") for i in range(n)]  # noqa: SIM115
        failed = []
        try:
            for i in range(n):
                procs.append(spawn(device_command(i, eps, common), key, errs[i]))
            deadline = time.monotonic() + STARTUP
            while _first_rounds(logs, n) < n:
                dead = [i for i, p in enumerate(procs) if p.poll() is not None]
                if dead or time.monotonic() > deadline:
                    failed = dead or list(range(n))
                    break
                time.sleep(0.1)
            started = time.time() - origin
            if not failed:
                end = time.monotonic() + duration
                while time.monotonic() < end:
                    dead = [i for i, p in enumerate(procs) if p.poll() is not None]
                    if dead:
                        failed = dead
                        break
                    time.sleep(0.1)
        finally:
            stop_all(procs)
            for f in errs:
                f.close()
        if failed:
            msg = (logs / f"device-{failed[0]}.stderr").read_text(errors="replace").strip()
            print(
                f"swarm-local: device {failed[0]} stopped early: {msg[-2000:] or '(no message)'}",
                file=sys.stderr,
            )
            return 1
        from .log import merge

        cfg = sim.config(duration)
        cfg["runtime"] = {
            "devices": n,
            "transport": "zenoh (peer, loopback)",
            "period": period,
            "startup_s": started,
            "origin_unix": origin,
            "scenario": name,
            "params": params,
        }
        result = merge(
            logs,
            folder,
            n=n,
            duration=started + duration,
            record_every=every,
            config=cfg,
            initial=sim.initial_positions[0],
            metrics=run.get("metrics"),
            stale=max(3 * period, every),
        )
        write_json(folder / "runtime.json", cfg["runtime"])
        _trace(result, folder / "trace.png", f"{name}: {n} device processes")
        final = staging.commit()
    print(f"swarm-local: {n} devices, {result.times[-1]:.1f} s; results: {final}", file=stream)
    return 0


def _trace(result: Any, path: Path, title: str) -> None:
    """``trace.png`` of the trajectories, as ``macroswarm run`` draws it (needs matplotlib)."""
    import importlib.util

    if importlib.util.find_spec("matplotlib") is None:
        return
    import numpy as np

    from ..viz.trace import save_trace

    positions = np.concatenate([result.initial_positions[None], result.positions])
    alive = np.concatenate([np.ones((1,) + result.alive.shape[1:], bool), result.alive])
    save_trace(path, positions, alive=alive, times=np.r_[0.0, result.times], title=title)


def _default_out(name: str) -> Path:
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    base = Path("runs") / f"{name.replace(':', '-')}-devices-{stamp}"
    out, i = base, 1
    while out.exists():
        out, i = Path(f"{base}-{i}"), i + 1
    return out

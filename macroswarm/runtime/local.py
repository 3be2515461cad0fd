"""``swarm-local``: N device processes on loopback, placed as a scenario's deployment.

The launcher builds the scenario once to check it (N must be its deployment's size; no
environment or failures, which devices do not simulate), generates a fresh swarm key (passed to
the children in their environment, never written) — or, with ``identities``, a fresh swarm
authority in a private temporary folder (mode 0700, removed at the end) that issues every device
its own credential bound to the scenario's program hash —, picks N free loopback ports, and starts
``python -m macroswarm.runtime device --scenario ...`` per device: each rebuilds the scenario's
program and takes its own position, range, speed and sensors from it. When every device has run
its first round, the run lasts ``duration`` seconds; then all children get SIGTERM (SIGKILL
after a grace period), also on Ctrl-C or an error, and each one stops by itself if the launcher
dies. Progress goes to ``progress`` (the command: stderr), the final metrics and the folder to
``stream``. The round logs are merged into a result folder with a simulation's data files
(``samples.parquet``, ``metrics.parquet``, ``initial.parquet``, ``config.json``), and its
``run.json`` says ``kind: "swarm-local"`` and the ``command`` that repeats it (see
:func:`run_record`; ``macroswarm rerun`` repeats simulations only).
"""

from __future__ import annotations

import contextlib
import importlib.util
import math
import os
import shlex
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, TextIO

from .. import __version__
from ..files import OutputError, Staging, default_out, write_json
from .programs import ProgramError, scenario
from .security import KEY_ENV, SwarmKey

GRACE = 5.0  # seconds a child has to stop after SIGTERM
STARTUP = 120.0  # seconds the devices have to start
PLAIN_EVERY = 10.0  # seconds between two progress lines when not on a terminal (as `run`)
WIDTH = 30  # characters of the progress bar on a terminal (as `run`)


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


def spawn(cmd: list[str], key: SwarmKey | str | None, stderr: Any = None) -> subprocess.Popen:
    """Start a device process with the swarm key in its environment (None: no key, for a
    device with ``--credential``; an inherited key is removed)."""
    env = dict(os.environ)
    env.pop(KEY_ENV, None)
    if key is not None:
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


class SwarmProgress:
    """``swarm-local``'s progress on ``stream`` (None: nowhere), as ``macroswarm run`` shows it.

    On a terminal a line redrawn in place (devices started, then a bar of the wall-clock
    duration); elsewhere plain lines: at the start, once every device runs, every
    :data:`PLAIN_EVERY` seconds, and at the end.
    """

    def __init__(self, stream: TextIO | None, label: str, n: int, duration: float) -> None:
        self.stream, self.label, self.n, self.duration = stream, label, n, duration
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.start = time.monotonic()
        self.running_since: float | None = None
        self.done = 0.0
        self._drawn = False
        self._last_draw = 0.0
        self._last_plain = self.start

    def _write(self, text: str) -> None:
        if self.stream is not None:
            self.stream.write(text)
            self.stream.flush()

    def line(self, text: str) -> None:
        """A whole line (clearing the redrawn one first on a terminal)."""
        self._write(("\r\033[K" if self._drawn else "") + f"{self.label}: {text}\n")
        self._drawn = False

    def _redraw(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_draw >= 0.1:
            self._last_draw = now
            self._write(f"\r\033[K{self.label} {text}")
            self._drawn = True

    def begin(self) -> None:
        """Say that the devices are starting."""
        self.line(f"starting {_count(self.n, 'device process')} on loopback")

    def starting(self, running: int) -> None:
        """While the devices start: ``running`` of them have run their first round."""
        if self.tty:
            elapsed = time.monotonic() - self.start
            self._redraw(f"{running}/{_count(self.n, 'device')} running, {elapsed:.1f} s")

    def running(self) -> None:
        """Every device runs: the duration starts now."""
        self.running_since = time.monotonic()
        self._last_plain = self.running_since
        self.line(
            f"{_count(self.n, 'device')} running after {self.running_since - self.start:.1f} s; "
            f"running for {self.duration:g} s"
        )

    def update(self, t: float) -> None:
        """``t`` seconds of the duration have passed."""
        self.done = t
        frac = min(max(t / self.duration, 0.0), 1.0)
        left = max(self.duration - t, 0.0)
        if self.tty:
            bar = "#" * round(frac * WIDTH) + "." * (WIDTH - round(frac * WIDTH))
            self._redraw(f"[{bar}] {frac:4.0%}  {t:.0f}/{self.duration:g} s  {left:.0f} s left ")
            return
        now = time.monotonic()
        if now - self._last_plain >= PLAIN_EVERY and frac < 1:
            self._last_plain = now
            self.line(f"{frac:.0%}, {t:.0f}/{self.duration:g} s, {left:.0f} s left")

    def close(self, status: str) -> None:
        """The end: ``done``, or how far it got (``failed``, ``interrupted``)."""
        elapsed = time.monotonic() - self.start
        if status == "done":
            self.line(f"done, {self.duration:g} s on {_count(self.n, 'device')} in {elapsed:.1f} s")
        elif self.running_since is None:
            self.line(f"{status} while the devices started, after {elapsed:.1f} s")
        else:
            self.line(f"{status} at {self.done:.1f} of {self.duration:g} s, after {elapsed:.1f} s")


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
    identities: bool = False,
    stream: TextIO | None = sys.stdout,
    progress: TextIO | None = None,
) -> int:
    """Run the scenario ``name`` as ``n`` device processes; write the result folder.

    Args:
        identities: every device gets its own Ed25519 credential (from a fresh authority in a
            temporary folder, removed at the end) instead of a shared swarm key.
        stream: where the summary goes (final metrics, the folder; None: nowhere).
        progress: where the progress lines go (None: nowhere; the command: stderr).
    Returns:
        0 when every device ran to the end, 1 if one failed (its error is shown).
    Raises:
        LocalError: bad input (the message says what to change).
    """
    t0 = time.perf_counter()
    try:
        sc, sim, run, params, desc = scenario(name, sets, seed)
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
    if not (math.isfinite(every) and every > 0):
        raise LocalError(f"--record-every {every}: must be a positive number of seconds")
    if importlib.util.find_spec("pyarrow") is None:
        raise LocalError("writing the results needs pyarrow: pip install 'macroswarm[runtime]'")
    target = Path(out) if out else default_out(f"{name}-devices")
    try:
        staging = Staging(target)
    except OutputError as e:
        raise LocalError(str(e)) from None

    key = SwarmKey.generate()
    line = SwarmProgress(progress, name, n, duration)
    status = "failed"
    with contextlib.ExitStack() as stack:
        folder = stack.enter_context(staging)
        auth = _credentials(stack, sim, desc, n) if identities else None
        logs = folder / "devices"
        logs.mkdir()
        eps = endpoints(n)
        origin = time.time()
        common = ["--scenario", name, "--seed", str(seed), "--period", repr(period)]
        for k, v in sets.items():
            common += ["--set", f"{k}={v}"]
        common += ["--log", str(logs), "--origin", repr(origin), "--parent-pid", str(os.getpid())]
        if auth is not None:
            common += ["--authority", auth[0]]
        procs: list[subprocess.Popen] = []
        errs = [open(logs / f"device-{i}.stderr", "wb") for i in range(n)]  # noqa: SIM115
        failed = []
        try:
            line.begin()
            for i in range(n):
                cmd = device_command(i, eps, common)
                if auth is not None:
                    cmd += ["--credential", auth[1][i]]
                procs.append(spawn(cmd, None if auth is not None else key, errs[i]))
            deadline = time.monotonic() + STARTUP
            while (running := _first_rounds(logs, n)) < n:
                line.starting(running)
                dead = [i for i, p in enumerate(procs) if p.poll() is not None]
                if dead or time.monotonic() > deadline:
                    failed = dead or list(range(n))
                    break
                time.sleep(0.1)
            started = time.time() - origin
            if not failed:
                line.running()
                begin = time.monotonic()
                end = begin + duration
                while (now := time.monotonic()) < end:
                    line.update(now - begin)
                    dead = [i for i, p in enumerate(procs) if p.poll() is not None]
                    if dead:
                        failed = dead
                        break
                    time.sleep(0.1)
                line.update(min(time.monotonic() - begin, duration))
            status = "done" if not failed else "failed"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        finally:
            stop_all(procs)
            for f in errs:
                f.close()
            line.close(status)
        if failed:
            msg = (logs / f"device-{failed[0]}.stderr").read_text(errors="replace").strip()
            print(
                f"swarm-local: device {failed[0]} stopped early: {msg[-2000:] or '(no message)'}",
                file=sys.stderr,
            )
            return 1
        from ..scenarios._runtime import save_merged
        from .log import merge

        cfg = sim.config(duration)
        cfg["runtime"] = {
            "devices": n,
            "transport": "zenoh (peer, loopback)",
            "authentication": "ed25519 (device identities)" if identities else "hmac-sha256",
            "period": period,
            "startup_s": started,
            "origin_unix": origin,
            "scenario": name,
            "params": params,
        }
        merged = merge(
            logs,
            n=n,
            duration=started + duration,
            record_every=every,
            config=cfg,
            initial=sim.initial_positions[0],
            metrics=run.get("metrics"),
            stale=max(3 * period, every),
        )
        result = save_merged(merged, folder)  # folder: the staging folder (renamed when done)
        write_json(folder / "runtime.json", cfg["runtime"])
        settings = {
            "devices": n,
            "duration": duration,
            "seed": seed,
            "period": period,
            "record_every": every,
            "identities": identities,
        }
        write_json(folder / "run.json", run_record(name, sets, params, settings))
        _trace(result, folder / "trace.png", f"{name}: {_count(n, 'device process')}")
        final = staging.commit()
    for metric, why in result.config.get("metrics_skipped", {}).items():
        print(f"swarm-local: warning: metric {metric!r} not computed: {why}", file=sys.stderr)
    if stream is not None:
        _print_summary(
            name, n, duration, time.perf_counter() - t0, result.outcome["metrics"], final, stream
        )
    return 0


def _credentials(
    stack: contextlib.ExitStack, sim: Any, description: str, n: int
) -> tuple[str, list[str]]:
    """A fresh authority in a private temporary folder (removed when ``stack`` closes) and a
    credential per device, bound to the scenario's program hash: ``(authority file, files)``."""
    from .authority import PUBLIC, AuthorityDir
    from .keys_cli import program_hash_for

    tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="macroswarm-keys-")))
    os.chmod(tmp, 0o700)
    authority = AuthorityDir.init(tmp / "authority")
    sensors = {k: v[0, 0] for k, v in sim.consts.items()}
    h = program_hash_for(sim.program, description, sim.initial_positions[0, 0], sensors)
    files = [str(authority.issue(i, days=1.0, programs=[h])[1]) for i in range(n)]
    return str(authority.folder / PUBLIC), files


KIND = "swarm-local"
"""``run.json``'s ``kind`` in a ``swarm-local`` folder (a simulation run's has no ``kind``)."""


def command_line(n: int, name: str, sets: dict[str, str], settings: dict[str, Any]) -> str:
    """The ``macroswarm swarm-local`` command that repeats a run (without ``--out``)."""
    argv = ["macroswarm", "swarm-local", str(n), name]
    for k, v in sets.items():
        argv += ["--set", f"{k}={v}"]
    argv += ["--duration", repr(float(settings["duration"])), "--seed", str(settings["seed"])]
    argv += ["--period", repr(float(settings["period"]))]
    argv += ["--record-every", repr(float(settings["record_every"]))]
    if settings.get("identities"):
        argv.append("--identities")
    return shlex.join(argv)


def run_record(
    name: str, sets: dict[str, str], params: dict[str, Any], settings: dict[str, Any]
) -> dict[str, Any]:
    """A ``swarm-local`` folder's ``run.json``: ``kind`` (:data:`KIND`), ``command`` (the
    command line that repeats it, add ``--out``), ``scenario``, ``params`` (resolved),
    ``swarm_local`` (devices, duration, seed, period, record_every, identities) and the version.

    It has no ``settings``: ``macroswarm rerun`` repeats simulations, not device runs."""
    return {
        "kind": KIND,
        "command": command_line(int(settings["devices"]), name, sets, settings),
        "scenario": name,
        "params": params,
        "swarm_local": settings,
        "macroswarm": __version__,
    }


def _print_summary(
    name: str,
    n: int,
    duration: float,
    wall: float,
    metrics: dict[str, float | None],
    out: Path,
    stream: TextIO,
) -> None:
    """The final metrics and where the results are, in ``macroswarm run``'s format."""
    print(
        f"{name}: {duration:g} s on {_count(n, 'device process')} (Zenoh, loopback), "
        f"in {wall:.1f} s",
        file=stream,
    )
    width = max((len(k) for k in metrics), default=0)
    for k, v in metrics.items():
        shown = "n/a" if v is None else f"{v:.4g}"
        print(f"  {k:<{width}} = {shown}  (final)", file=stream)
    print(f"results: {out}", file=stream)
    if (out / "trace.png").is_file():
        print(f"picture: {out / 'trace.png'}", file=stream)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "es" if noun.endswith("s") else "s")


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

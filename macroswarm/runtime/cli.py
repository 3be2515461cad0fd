"""The runtime's commands: ``macroswarm device`` and ``macroswarm swarm-local``.

``device`` runs one device of a swarm (a Zenoh peer) until stopped (SIGINT / SIGTERM) or for
``--duration`` seconds; ``swarm-local`` starts N such processes on loopback with simulated
bodies placed as a scenario's deployment, stops them all at the end and records the run like a
simulation (see :mod:`.local`). Also runnable as ``python -m macroswarm.runtime COMMAND``.

Exit status: 0 done, 2 bad input (message on stderr), 3 another device has the same id,
1 a failure while running, 130 interrupted.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Sequence
from typing import Any

import numpy as np


class UsageError(Exception):
    """Bad input: reported on stderr, exit status 2."""


def add_parser(subparsers: Any) -> None:
    """Add ``device`` and ``swarm-local`` to an ``argparse`` subparsers object."""
    dev = subparsers.add_parser("device", help="run one device of a swarm (a Zenoh peer)")
    dev.add_argument("--id", type=int, required=True, help="this device's id (unique, >= 0)")
    what = dev.add_mutually_exclusive_group(required=True)
    what.add_argument("--program", metavar="MODULE:FUNCTION", help="the aggregate program")
    what.add_argument(
        "--scenario", metavar="NAME", help="run this scenario's program (with --set ...)"
    )
    dev.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    dev.add_argument("--period", type=float, default=None, help="seconds between rounds")
    dev.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint to bind, e.g. tcp/127.0.0.1:7447 (repeatable)",
    )
    dev.add_argument(
        "--connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="Zenoh endpoint of a peer (repeatable)",
    )
    dev.add_argument("--scouting", action="store_true", help="find peers by multicast scouting")
    dev.add_argument("--swarm", default="default", help="swarm name (the Zenoh key space)")
    dev.add_argument(
        "--zenoh-config",
        default=None,
        metavar="FILE",
        help="a Zenoh JSON5 configuration to start from (e.g. TLS certificates)",
    )
    dev.add_argument(
        "--key-file",
        default=None,
        metavar="F",
        help="file holding the swarm key (default: $MACROSWARM_SWARM_KEY)",
    )
    dev.add_argument("--log", default=None, metavar="DIR", help="append one JSON line per round")
    dev.add_argument(
        "--position",
        default=None,
        metavar="X,Y[,Z]",
        help="simulated body's start, m (default: the scenario's deployment, or 0)",
    )
    dev.add_argument(
        "--range",
        type=float,
        default=None,
        help="neighbourhood range, m (default: scenario radius; none: all heard)",
    )
    dev.add_argument("--max-speed", type=float, default=None, help="m/s (simulated body)")
    dev.add_argument("--noise", type=float, default=None, help="position noise sigma, m")
    dev.add_argument(
        "--retention",
        type=float,
        default=None,
        help="seconds a neighbour's export stays valid (default 5 periods)",
    )
    dev.add_argument("--seed", type=int, default=0, help="seed of the program's random draws")
    dev.add_argument("--duration", type=float, default=None, help="stop after S seconds")
    dev.add_argument(
        "--origin",
        type=float,
        default=None,
        help="Unix time the swarm's clock counts from (default: now)",
    )
    dev.add_argument("--parent-pid", type=int, default=None, help=argparse.SUPPRESS)

    loc = subparsers.add_parser(
        "swarm-local", help="run N device processes on loopback as a scenario's deployment"
    )
    loc.add_argument("n", type=int, metavar="N", help="number of device processes")
    loc.add_argument("scenario", metavar="SCENARIO", help="a name from `macroswarm list`")
    loc.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    loc.add_argument("--duration", type=float, default=None, help="seconds (wall clock)")
    loc.add_argument("--seed", type=int, default=0)
    loc.add_argument(
        "--period",
        type=float,
        default=None,
        help="seconds between rounds (default: the scenario's round period)",
    )
    loc.add_argument("--record-every", type=float, default=None, help="seconds between samples")
    loc.add_argument("--out", default=None, metavar="DIR", help="results folder (must not exist)")


def _sets(items: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        k, sep, v = item.partition("=")
        if not sep or not k.strip():
            raise UsageError(f"--set {item!r}: expected KEY=VALUE, e.g. --set rows=3")
        out[k.strip()] = v.strip()
    return out


def _position(text: str) -> np.ndarray:
    try:
        p = np.array([float(x) for x in text.split(",")])
    except ValueError:
        p = np.zeros(0)
    if p.shape not in ((2,), (3,)) or not np.all(np.isfinite(p)):
        raise UsageError(f"--position {text!r}: expected X,Y or X,Y,Z in metres, e.g. 10,0")
    return p


def _positive(value: float | None, name: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} {value}: must be a positive number")


def build_device(args: argparse.Namespace) -> Any:
    """The :class:`~.device.Device` the ``device`` command runs (its transport open)."""
    from .body import SimulatedBody
    from .device import Device
    from .programs import ProgramError, load, scenario
    from .security import SwarmKey, SwarmKeyError
    from .transport import TransportError, ZenohTransport

    if args.id < 0:
        raise UsageError(f"--id {args.id}: must be an integer >= 0")
    for name in ("period", "retention", "duration", "range"):
        _positive(getattr(args, name), "--" + name)
    try:
        key = SwarmKey.load(args.key_file)
    except SwarmKeyError as e:
        raise UsageError(str(e)) from None
    sensors: dict[str, Any] = {}
    pos = radius = speed = noise = period = retention = None
    try:
        if args.program:
            if args.sets:
                raise UsageError("--set applies to --scenario, not to --program")
            program, desc = load(args.program)
        else:
            _, sim, _, _, desc = scenario(args.scenario, _sets(args.sets), args.seed)
            if args.id >= sim.n:
                raise UsageError(
                    f"--id {args.id}: scenario {args.scenario!r} deploys {sim.n} devices "
                    f"(ids 0..{sim.n - 1})"
                )
            program = sim.program
            pos = sim.initial_positions[0, args.id]
            radius, speed = float(sim.radius[0]), float(sim.max_speed[0])
            noise, retention = float(sim.noise[0]), None
            period = float(sim.schedule.resolve(1, sim.n, sim.dt).period[0])
            sensors = {k: v[0, args.id] for k, v in sim.consts.items()}
    except ProgramError as e:
        raise UsageError(str(e)) from None
    if args.position is not None:
        pos = _position(args.position)
    period = args.period if args.period is not None else (period or 0.1)
    body = SimulatedBody(
        np.zeros(3) if pos is None else pos,
        max_speed=args.max_speed if args.max_speed is not None else (speed or 1.0),
        noise=args.noise if args.noise is not None else (noise or 0.0),
        seed=args.seed * 100003 + args.id,
        sensors=sensors,
    )
    try:
        transport = ZenohTransport(
            args.id,
            args.swarm,
            listen=args.listen,
            connect=args.connect,
            scouting=args.scouting,
            config_file=args.zenoh_config,
        )
    except TransportError as e:
        raise UsageError(str(e)) from None
    try:
        return Device(
            args.id,
            body,
            program,
            transport,
            key,
            period=period,
            radius=args.range if args.range is not None else radius,
            retention=args.retention if args.retention is not None else retention,
            seed=args.seed,
            description=desc,
            origin=args.origin,
        )
    except Exception as e:
        transport.close()
        raise UsageError(f"--program: {e}") from None


def cmd_device(args: argparse.Namespace) -> int:
    """``macroswarm device``: run until SIGINT / SIGTERM, ``--duration`` or the parent dies."""
    from .log import RoundLog
    from .security import DuplicateIdError

    device = build_device(args)
    log = RoundLog(args.log, args.id) if args.log else None
    device.on_round = log
    stops = (signal.SIGTERM, signal.SIGINT)
    previous = {s: signal.signal(s, lambda *_: device.stop()) for s in stops}
    parent = args.parent_pid
    try:
        device.run(
            args.duration,
            should_stop=None if parent is None else (lambda: os.getppid() != parent),
        )
    except DuplicateIdError as e:
        print(f"macroswarm device: error: {e}", file=sys.stderr)
        return 3
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        device.transport.close()
        if log is not None:
            log.close()
    print(f"macroswarm device {args.id}: {device.counters()}", file=sys.stderr)
    return 0


def main(args: argparse.Namespace) -> int:
    """Run the parsed ``device`` or ``swarm-local`` command; returns the exit status."""
    try:
        if args.command == "device":
            return cmd_device(args)
        from .local import LocalError, swarm_local

        try:
            return swarm_local(
                args.n,
                args.scenario,
                _sets(args.sets),
                duration=args.duration,
                seed=args.seed,
                period=args.period,
                record_every=args.record_every,
                out=args.out,
            )
        except LocalError as e:
            raise UsageError(str(e)) from None
    except UsageError as e:
        print(f"macroswarm {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"macroswarm {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        print(f"macroswarm {args.command}: error: {type(e).__name__}: {e}", file=sys.stderr)
        if os.environ.get("MACROSWARM_DEBUG"):
            raise
        return 1


def run(argv: Sequence[str] | None = None) -> int:
    """``python -m macroswarm.runtime COMMAND ...``."""
    p = argparse.ArgumentParser(prog="macroswarm", description="the device runtime")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    add_parser(sub)
    try:
        args = p.parse_args(argv)
    except SystemExit as e:
        return int(e.code) if isinstance(e.code, int) else 2
    return main(args)

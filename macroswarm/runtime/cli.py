"""The runtime's commands: ``macroswarm device``, ``swarm-local`` and ``keys``.

``device`` runs one device of a swarm (a Zenoh peer) until stopped (SIGINT / SIGTERM) or for
``--duration`` seconds; every option, the ``--log`` folder included, is checked before its
Zenoh session opens, and the session is closed on every way out. ``swarm-local`` starts N such
processes on loopback with simulated bodies placed as a scenario's deployment, shows its
progress on stderr, stops them all at the end, records the run like a simulation and prints the
final metrics and the folder (see :mod:`.local`). Also runnable as
``python -m macroswarm.runtime COMMAND``. ``keys`` manages a swarm authority and the
devices' credentials (:mod:`.keys_cli`).

Exit status: 0 done, 2 bad input (message on stderr: also an expired, foreign, revoked or
corrupt credential), 3 another device has the same id (shared-key mode, sustained evidence),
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
    """Add ``device``, ``swarm-local`` and ``keys`` to an ``argparse`` subparsers object
    (``keys`` with its handler set: this module's :func:`main`)."""
    from .keys_cli import add_keys_parser

    dev = subparsers.add_parser("device", help="run one device of a swarm (a Zenoh peer)")
    dev.add_argument(
        "--id", type=_device_id, required=True, help="this device's id (unique, 0 .. 2**63 - 1)"
    )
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
    dev.add_argument(
        "--swarm",
        default=None,
        help="swarm name (the Zenoh key space; default: the authority's, or 'default')",
    )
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
    dev.add_argument(
        "--credential",
        default=None,
        metavar="FILE",
        help="this device's credential (macroswarm keys issue): identity mode, no shared key",
    )
    dev.add_argument(
        "--authority",
        default=None,
        metavar="FILE",
        help="the swarm authority's authority.json (with --credential)",
    )
    dev.add_argument(
        "--revocations",
        default=None,
        metavar="FILE",
        help="a signed revocation list to start with (the authority's revocations.crl)",
    )
    dev.add_argument(
        "--log",
        default=None,
        metavar="DIR",
        help="write one JSON line per round to DIR/device-ID.jsonl (continued after a restart)",
    )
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
    loc.add_argument(
        "--identities",
        action="store_true",
        help="give every device its own Ed25519 credential from a fresh authority",
    )
    add_keys_parser(subparsers).set_defaults(handler=main)


def _id_range() -> str:
    from .security import MAX_ID

    return f"a device id is a whole number from 0 to {MAX_ID} (the message header's 64-bit id)"


def _device_id(text: str) -> int:
    """``--id``: an integer (its range is checked with the other options)."""
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer; {_id_range()}") from None


def _sets(items: Sequence[str]) -> dict[str, str]:
    from ..scenarios import parse_sets

    try:
        return parse_sets(items, example="rows=3")
    except ValueError as e:
        raise UsageError(str(e)) from None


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


def _device_spec(args: argparse.Namespace) -> dict[str, Any]:
    """Everything a device needs but its transport and log, checked (nothing is opened)."""
    from .body import SimulatedBody
    from .programs import ProgramError, load, scenario
    from .security import MAX_ID
    from .transport import TransportError, check_endpoints

    if not 0 <= args.id <= MAX_ID:
        raise UsageError(f"--id {args.id}: out of range; {_id_range()}")
    for name in ("period", "retention", "duration", "range"):
        _positive(getattr(args, name), "--" + name)
    from .keys_cli import KeysError, device_key

    try:
        key, swarm = device_key(args)
    except KeysError as e:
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
    body = SimulatedBody(
        np.zeros(3) if pos is None else pos,
        max_speed=args.max_speed if args.max_speed is not None else (speed or 1.0),
        noise=args.noise if args.noise is not None else (noise or 0.0),
        seed=args.seed * 100003 + args.id,
        sensors=sensors,
    )
    try:
        check_endpoints(args.listen, args.connect)
    except TransportError as e:
        raise UsageError(str(e)) from None
    return {
        "body": body,
        "program": program,
        "key": key,
        "swarm": swarm,
        "period": args.period if args.period is not None else (period or 0.1),
        "radius": args.range if args.range is not None else radius,
        "retention": args.retention if args.retention is not None else retention,
        "description": desc,
    }


def _open_device(args: argparse.Namespace, spec: dict[str, Any], on_round: Any = None) -> Any:
    """The :class:`~.device.Device` of ``spec`` with its Zenoh transport open (closed again
    if the device cannot be made)."""
    from .device import Device
    from .identity import IdentityError
    from .transport import TransportError, ZenohTransport

    try:
        transport = ZenohTransport(
            args.id,
            spec["swarm"],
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
            spec["body"],
            spec["program"],
            transport,
            spec["key"],
            period=spec["period"],
            radius=spec["radius"],
            retention=spec["retention"],
            seed=args.seed,
            description=spec["description"],
            origin=args.origin,
            on_round=on_round,
            swarm=spec["swarm"],
            report=lambda line: print(f"macroswarm device: warning: {line}", file=sys.stderr),
        )
    except IdentityError as e:
        transport.close()
        raise UsageError(str(e)) from None
    except Exception as e:
        transport.close()
        raise UsageError(f"{'--program' if args.program else '--scenario'}: {e}") from None


def build_device(args: argparse.Namespace) -> Any:
    """The :class:`~.device.Device` the ``device`` command runs (its transport open)."""
    return _open_device(args, _device_spec(args))


def cmd_device(args: argparse.Namespace) -> int:
    """``macroswarm device``: run until SIGINT / SIGTERM, ``--duration`` or the parent dies.

    Everything is checked and the log opened before the Zenoh session; the session and the log
    are closed on every path out.
    """
    from .log import LogError, RoundLog

    spec = _device_spec(args)
    try:
        log = RoundLog(args.log, args.id) if args.log else None
    except LogError as e:
        raise UsageError(f"--log {args.log}: {e}") from None
    try:
        device = _open_device(args, spec, log)
        try:
            return _run_device(device, args)
        finally:
            device.transport.close()
    finally:
        if log is not None:
            log.close()


def _run_device(device: Any, args: argparse.Namespace) -> int:
    from .security import DuplicateIdError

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
    print(f"macroswarm device {args.id}: {device.counters()}", file=sys.stderr)
    return 0


def main(args: argparse.Namespace) -> int:
    """Run the parsed ``device``, ``swarm-local`` or ``keys`` command; returns the exit
    status."""
    try:
        if args.command == "device":
            return cmd_device(args)
        if args.command == "keys":
            from .keys_cli import KeysError, cmd_keys

            try:
                return cmd_keys(args)
            except KeysError as e:
                raise UsageError(str(e)) from None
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
                identities=args.identities,
                stream=sys.stdout,
                progress=sys.stderr,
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

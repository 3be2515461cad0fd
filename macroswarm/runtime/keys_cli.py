"""``macroswarm keys``: a swarm authority, device credentials, revocations.

* ``keys init DIR [--swarm NAME]``: a new authority (see :mod:`.authority` for its files);
* ``keys issue DIR --id N [--days D] [--program REF | --scenario NAME [--set K=V]]
  [--program-hash HEX] [--out FILE]``: a device credential (mode 0600), optionally bound to the
  program hashes it may run;
* ``keys revoke DIR --id N [--id M ...]``: revoke every certificate issued to those ids (a new
  signed ``revocations.crl``);
* ``keys publish DIR --connect ENDPOINT [--seconds S]``: send the current revocation list to a
  running swarm; its devices gossip it on to every device that hears them;
* ``keys tls DIR --id N --host ADDRESS``: the device's Zenoh TLS certificate, key and
  configuration (mTLS), signed by the same authority (:mod:`.tls`).

Bad input (a folder that is not an authority's, an id never issued, an unknown program) exits
with status 2 and one ``macroswarm keys: error: ...`` line. No key is ever printed.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

from .authority import DEFAULT_DAYS, PUBLIC, REVOCATIONS, AuthorityDir
from .identity import IdentityError


class KeysError(ValueError):
    """Bad input to ``macroswarm keys`` (the message says what to change)."""


def add_keys_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``keys`` and its actions to an ``argparse`` subparsers object; returns its parser."""
    keys = subparsers.add_parser(
        "keys", help="a swarm authority: device credentials (Ed25519) and revocations"
    )
    act = keys.add_subparsers(dest="keys_command", metavar="ACTION")
    act.required = True
    init = act.add_parser("init", help="make a new swarm authority in DIR")
    init.add_argument("dir", metavar="DIR", help="a new (or empty) folder")
    init.add_argument("--swarm", default="default", help="the swarm's name (default: default)")

    issue = act.add_parser("issue", help="issue a device its credential file")
    issue.add_argument("dir", metavar="DIR", help="the authority's folder")
    issue.add_argument("--id", type=int, required=True, help="the device id")
    issue.add_argument(
        "--days", type=float, default=DEFAULT_DAYS, help="validity, days (default 365)"
    )
    which = issue.add_mutually_exclusive_group()
    which.add_argument("--program", metavar="MODULE:FUNCTION", help="allow only this program")
    which.add_argument("--scenario", metavar="NAME", help="allow only this scenario's program")
    issue.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE")
    issue.add_argument(
        "--program-hash",
        action="append",
        default=[],
        metavar="HEX",
        help="allow this program hash (32 hex digits; repeatable)",
    )
    issue.add_argument("--out", default=None, metavar="FILE", help="the credential file")

    revoke = act.add_parser("revoke", help="revoke every credential of a device")
    revoke.add_argument("dir", metavar="DIR", help="the authority's folder")
    revoke.add_argument("--id", type=int, action="append", required=True, help="(repeatable)")

    tls = act.add_parser("tls", help="a device's Zenoh TLS certificate (mTLS) from the authority")
    tls.add_argument("dir", metavar="DIR", help="the authority's folder")
    tls.add_argument("--id", type=int, required=True, help="the device id")
    tls.add_argument("--host", required=True, help="the device's IP address or host name")
    tls.add_argument("--days", type=float, default=DEFAULT_DAYS, help="validity, days")

    pub = act.add_parser("publish", help="send the revocation list to a running swarm")
    pub.add_argument("dir", metavar="DIR", help="the authority's folder")
    pub.add_argument(
        "--connect", action="append", required=True, metavar="ENDPOINT", help="a device's endpoint"
    )
    pub.add_argument("--seconds", type=float, default=3.0, help="how long to send (default 3)")
    return keys


def program_hashes(args: argparse.Namespace) -> list[bytes]:
    """The program hashes ``keys issue`` binds the credential to (none: any program)."""
    out = []
    for text in args.program_hash:
        try:
            h = bytes.fromhex(text)
        except ValueError:
            h = b""
        if len(h) != 16:
            raise KeysError(
                f"--program-hash {text!r}: give 32 hex digits (a device that refuses its "
                "credential prints its program hash)"
            )
        out.append(h)
    if args.program or args.scenario:
        out.append(_hash_of(args))
    elif args.sets:
        raise KeysError("--set goes with --scenario")
    return out


def _hash_of(args: argparse.Namespace) -> bytes:
    """The program hash a device running ``--program`` / ``--scenario`` computes."""
    import numpy as np

    from ..scenarios import parse_sets
    from .programs import ProgramError, load, scenario

    sensors: dict[str, Any] = {}
    pos = np.zeros(3)
    try:
        if args.program:
            if args.sets:
                raise KeysError("--set applies to --scenario, not to --program")
            program, desc = load(args.program)
        else:
            _, sim, _, _, desc = scenario(args.scenario, parse_sets(args.sets, example="rows=3"))
            if not 0 <= args.id < sim.n:
                raise KeysError(f"--id {args.id}: scenario {args.scenario!r} deploys {sim.n}")
            program, pos = sim.program, sim.initial_positions[0, args.id]
            sensors = {k: v[0, args.id] for k, v in sim.consts.items()}
        return program_hash_for(program, desc, pos, sensors)
    except (ProgramError, ValueError) as e:
        if isinstance(e, KeysError):
            raise
        raise KeysError(str(e)) from None


def program_hash_for(
    program: Any, description: str, position: Any = (0.0, 0.0, 0.0), sensors: Any = None
) -> bytes:
    """The 16-byte program hash a device running ``program`` computes (one round on an
    in-memory transport: the hash covers the export layout). ValueError if it cannot run."""
    from .body import SimulatedBody
    from .device import Device
    from .security import SwarmKey
    from .transport import LoopbackHub

    body = SimulatedBody(position, sensors=sensors or {})
    dev = Device(0, body, program, LoopbackHub().transport(), SwarmKey.generate(),
                 description=description)  # fmt: skip
    return dev.program_hash


def device_key(args: argparse.Namespace) -> tuple[Any, str]:
    """``(SwarmKey or Identity, swarm name)`` from ``device``'s options (``--key-file``,
    ``--credential``, ``--authority``, ``--revocations``, ``--swarm``), checked; KeysError
    says what is wrong."""
    from .identity import Authority, Credential, Identity, RevocationList
    from .identity import check_credential as check
    from .security import SwarmKey, SwarmKeyError

    if args.credential is None:
        for flag in ("authority", "revocations"):
            if getattr(args, flag) is not None:
                raise KeysError(f"--{flag} goes with --credential (the identity mode)")
        try:
            return SwarmKey.load(args.key_file), args.swarm or "default"
        except SwarmKeyError as e:
            raise KeysError(str(e)) from None
    if args.key_file is not None:
        raise KeysError(
            "give --credential (a device identity) or --key-file (the shared swarm key), not both"
        )
    if args.authority is None:
        raise KeysError(
            "--credential needs --authority FILE: the authority.json of the swarm's authority "
            "(macroswarm keys init DIR writes DIR/authority.json)"
        )
    try:
        authority = Authority.load(args.authority)
        swarm = args.swarm or authority.swarm
        if swarm != authority.swarm:
            raise IdentityError(
                f"--swarm {swarm}: the authority is swarm {authority.swarm!r}'s; give "
                f"--swarm {authority.swarm} or that swarm's authority"
            )
        credential = Credential.load(args.credential, authority)
        crl = None
        if args.revocations is not None:
            crl = RevocationList.load(args.revocations, authority)
        check(credential, device=args.id, swarm=swarm, revocations=crl)
        return Identity(credential, authority, crl), swarm
    except IdentityError as e:
        raise KeysError(str(e)) from None


def cmd_keys(args: argparse.Namespace) -> int:
    """Run ``macroswarm keys ACTION``; returns the exit status (KeysError on bad input)."""
    try:
        if args.keys_command == "init":
            a = AuthorityDir.init(args.dir, args.swarm)
            print(f"authority of swarm {a.swarm!r}: {a.folder}")
            print(f"  give devices: --authority {a.folder / PUBLIC}")
            print(f"  keep private: {a.folder / 'authority-private.json'} (mode 0600)")
            return 0
        a = AuthorityDir(args.dir)
        if args.keys_command == "issue":
            cred, path = a.issue(
                args.id, days=args.days, programs=program_hashes(args), out=args.out
            )
            c = cred.certificate
            allowed = ", ".join(p.hex() for p in c.programs) or "any program"
            print(f"device {c.device}, serial {c.serial}, swarm {c.swarm!r}: {path} (mode 0600)")
            print(f"  valid until {time.strftime('%Y-%m-%d %H:%M', time.gmtime(c.not_after))} "
                  f"UTC; runs {allowed}")  # fmt: skip
            print(f"  run: macroswarm device --id {c.device} --credential {path} "
                  f"--authority {a.folder / PUBLIC} ...")  # fmt: skip
            return 0
        if args.keys_command == "revoke":
            crl, added = a.revoke(args.id)
            print(f"revocation list #{crl.sequence}: {a.folder / REVOCATIONS}")
            print(f"  revoked serials {added or 'none new'}; {len(crl.serials)} in all")
            print(f"  send it to the swarm: macroswarm keys publish {a.folder} --connect ENDPOINT")
            return 0
        if args.keys_command == "tls":
            from .tls import issue_tls

            paths = issue_tls(a, args.id, args.host, args.days)
            print(f"device {args.id} TLS for {args.host}: {paths['cert']} (key 0600)")
            print(f"  CA: {paths['ca']}")
            print(f"  run: macroswarm device --id {args.id} ... --zenoh-config {paths['config']} "
                  f"--listen tls/{args.host}:7447")  # fmt: skip
            return 0
        return _publish(a, args)
    except IdentityError as e:
        raise KeysError(str(e)) from None


def _publish(a: AuthorityDir, args: argparse.Namespace) -> int:
    import zenoh

    from .transport import TransportError, _first_line, zenoh_config

    if not args.seconds > 0:
        raise KeysError(f"--seconds {args.seconds}: must be > 0")
    crl = a.revocations()
    try:
        session = zenoh.open(zenoh_config(connect=args.connect))
    except TransportError as e:
        raise KeysError(str(e)) from None
    except Exception as e:
        raise KeysError(f"cannot open a Zenoh session: {_first_line(e)}") from None
    try:
        pub = session.declare_publisher(f"macroswarm/{a.swarm}/export/authority")
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            pub.put(crl.raw)
            time.sleep(0.2)
        pub.undeclare()
    finally:
        session.close()
    print(
        f"sent revocation list #{crl.sequence} ({len(crl.serials)} serials) for {args.seconds:g} s"
    )
    return 0

"""Zenoh TLS with mutual authentication from the swarm authority (``keys tls``), on loopback:
devices with the authority's TLS certificates link and exchange exports; a peer without a
certificate, or one speaking plain TCP, gets nothing through."""

from __future__ import annotations

import json
import os
import stat
import time

import pytest
from swarm_helpers import wait_for

from macroswarm.runtime import cli as rcli
from macroswarm.runtime.local import free_ports
from macroswarm.runtime.transport import ZenohTransport

pytestmark = pytest.mark.zenoh


def test_mtls_links_only_peers_with_the_authoritys_certificates(tmp_path, capsys):
    ca = tmp_path / "ca"
    assert rcli.run(["keys", "init", str(ca)]) == 0
    for i in (1, 2):
        assert rcli.run(["keys", "tls", str(ca), "--id", str(i), "--host", "127.0.0.1"]) == 0
    out = capsys.readouterr().out
    assert "--zenoh-config" in out and "BEGIN" not in out  # no key printed
    assert stat.S_IMODE(os.stat(ca / "tls" / "device-1-key.pem").st_mode) == 0o600
    assert rcli.run(["keys", "tls", str(ca), "--id", "1", "--host", "127.0.0.1"]) == 2  # exists
    no_cert = json.loads((ca / "tls" / "device-2.json5").read_text())
    tls = no_cert["transport"]["link"]["tls"]
    for k in [k for k in tls if k.endswith(("_certificate", "_private_key")) and "root" not in k]:
        del tls[k]  # trusts the CA, but has no certificate of its own
    (tmp_path / "nocert.json5").write_text(json.dumps(no_cert))

    ep = f"tls/127.0.0.1:{free_ports(1)[0]}"
    a = ZenohTransport(1, listen=[ep], config_file=str(ca / "tls" / "device-1.json5"))
    links = [
        ZenohTransport(2, connect=[ep], config_file=str(ca / "tls" / "device-2.json5")),
        ZenohTransport(3, connect=[ep], config_file=str(tmp_path / "nocert.json5")),
        ZenohTransport(4, connect=[ep.replace("tls/", "tcp/")]),
    ]
    try:
        got: list[tuple[int | None, bytes]] = []

        def heard() -> bool:
            for t in links:
                t.publish(b"an export")  # any bytes: which links carry them is what is tested
            got.extend(a.drain())
            return any(ch == 2 for ch, _ in got)

        wait_for(heard, "device 2 over mTLS", 60)
        time.sleep(1.0)  # give the others the same chance
        heard()
        assert {ch for ch, _ in got} == {2}  # never 3 (no certificate) nor 4 (plain TCP)
    finally:
        for t in (a, *links):
            t.close()

"""The runtime tests' zenoh mark (skipped, saying why, when no session can be opened)."""

from __future__ import annotations

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers", "zenoh: needs a Zenoh session on loopback (skipped when none can be opened)"
    )


def _zenoh_reason() -> str | None:
    try:
        import zenoh

        from macroswarm.runtime.transport import zenoh_config

        s = zenoh.open(zenoh_config(listen=["tcp/127.0.0.1:0"]))
        s.close()
    except Exception as e:  # no package, no loopback, no sockets
        return f"cannot open a Zenoh session on loopback: {type(e).__name__}: {e}"
    return None


_REASON: list[str | None] = []


def pytest_collection_modifyitems(config: pytest.Config, items: list) -> None:
    marked = [it for it in items if it.get_closest_marker("zenoh")]
    if not marked:
        return
    if not _REASON:
        _REASON.append(_zenoh_reason())
    if _REASON[0]:
        skip = pytest.mark.skip(reason=_REASON[0])
        for it in marked:
            it.add_marker(skip)

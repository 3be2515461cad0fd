"""What every command-line test shares: no JAX cache under the user's home."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _no_jax_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    """In-process runs keep nothing under the user's cache (tested in a subprocess in
    test_cli.py)."""
    monkeypatch.setenv("MACROSWARM_JAX_CACHE", "off")

"""Fixtures of the viewer's tests: small run folders and, when Chromium is there, a browser."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

CHROMIUM = os.environ.get("MACROSWARM_CHROMIUM", "/usr/bin/chromium")
BROWSER_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def _run(tmp: Path, scenario: str, *args: str) -> Path:
    from macroswarm.cli import main

    out = tmp / scenario
    assert main(["run", scenario, "--out", str(out), *args]) == 0
    return out


@pytest.fixture(scope="session")
def vshape_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """v-shape, 49 devices, 2 replicas, 100 s sampled every 5 s (20 samples)."""
    pytest.importorskip("pyarrow")
    return _run(tmp_path_factory.mktemp("runs"), "v-shape", "--duration", "100", "--replicas", "2")


@pytest.fixture(scope="session")
def obstacle_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """obstacle-avoidance (three discs), 12 devices, 20 s."""
    pytest.importorskip("pyarrow")
    return _run(tmp_path_factory.mktemp("runs"), "obstacle-avoidance", "--duration", "20")


@pytest.fixture(scope="session")
def browser():
    """A headless Chromium context (Debian's /usr/bin/chromium driven by Playwright).

    Skipped, with the reason, when Playwright or the browser is missing.
    """
    if not os.path.exists(CHROMIUM):
        pytest.skip(
            f"browser tests need Chromium at {CHROMIUM} (apt-get install -y chromium) "
            "or MACROSWARM_CHROMIUM=/path/to/chromium"
        )
    sync_api = pytest.importorskip("playwright.sync_api", reason="browser tests need playwright")
    with sync_api.sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=BROWSER_ARGS,
            viewport={"width": 1000, "height": 760},
            device_scale_factor=1,
        )
        try:
            yield ctx
        finally:
            ctx.close()

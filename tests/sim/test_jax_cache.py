"""A Simulation run directly on JAX keeps its compiled chunks in the persistent cache (as the
CLI's runs do): a second process finds them; ``MACROSWARM_JAX_CACHE=off`` or the user's own
JAX setting leaves JAX's configuration alone."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("jax")

RUN = """
import jax
{before}
from macroswarm.core import mid
from macroswarm.lib import gradient
from macroswarm.sim import Simulation
from macroswarm.sim.world import deployments
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
sim = Simulation(lambda: {{"d": gradient(mid() == 0)}}, deployments.grid((0, 0), (20, 20), 10),
                 radius=12.0, backend="jax", seed=1)
sim.run(3.0, record=("d",))
print("DIR", jax.config.jax_compilation_cache_dir)
"""


def _run(env_value: str | None, before: str = "") -> str:
    env = {k: v for k, v in os.environ.items() if k != "MACROSWARM_JAX_CACHE"}
    if env_value is not None:
        env["MACROSWARM_JAX_CACHE"] = env_value
    code = RUN.format(before=before)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-3000:]
    return next(line for line in out.stdout.splitlines() if line.startswith("DIR"))[4:]


def test_a_direct_run_fills_the_cache_and_off_turns_it_off(tmp_path: Path) -> None:
    folder = tmp_path / "cache"
    assert _run(str(folder)) == str(folder)
    written = sorted(p.name for p in folder.iterdir())
    assert written, "no compiled program was written to the persistent cache"
    assert _run(str(folder)) == str(folder)  # the second process reads them
    assert _run("off") == "None"


def test_the_users_own_cache_setting_wins(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    before = f"jax.config.update('jax_compilation_cache_dir', {str(mine)!r})"
    assert _run(str(tmp_path / "ours"), before) == str(mine)
    assert not (tmp_path / "ours").exists()

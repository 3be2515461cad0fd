"""``--backend auto`` (issue 36, item 5): numpy for short small runs, JAX where it pays back
its compilation; the choice and its reason saved with the run."""

from __future__ import annotations

import json

import pytest

from macroswarm.experiments.runs import run as runmod


def test_small_short_runs_stay_on_numpy():
    chosen, reason = runmod.choose_backend(36, 1, 100)
    assert chosen == "numpy" and "36 devices x 1 replica(s) x 100 ticks" in reason


def test_large_runs_pick_jax_where_installed(monkeypatch):
    pytest.importorskip("jax")
    assert runmod.choose_backend(10_000, 4, 1000)[0] == "jax"
    monkeypatch.setattr(runmod.importlib.util, "find_spec", lambda name: None)
    chosen, reason = runmod.choose_backend(10_000, 4, 1000)
    assert chosen == "numpy" and "not installed" in reason


def test_auto_is_a_setting_and_is_resolved_in_the_saved_config(tmp_path, capsys):
    settings = {"backend": "auto", "duration": 5.0}
    summary = runmod.run_scenario("vicsek", {}, settings, tmp_path / "r", picture=False)
    cfg = json.loads((tmp_path / "r" / "run.json").read_text())
    assert cfg["settings"]["backend"] == "numpy"  # a rerun runs the same backend again
    assert cfg["backend_choice"]["asked"] == "auto"
    assert cfg["backend_choice"]["chosen"] == "numpy"
    assert "backend auto: numpy" in capsys.readouterr().err
    assert summary["settings"]["backend"] == "numpy"

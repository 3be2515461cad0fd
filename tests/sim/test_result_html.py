"""A result's own HTML summary (``_repr_html_`` without the viz layer): a table naming N, B, the
duration and the metrics, its text escaped."""

from __future__ import annotations

import html
import re

import numpy as np
import pytest

from macroswarm.core import mid
from macroswarm.lib import gradient
from macroswarm.sim import Simulation, SimulationResult
from macroswarm.sim.world import deployments


def _text(h: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", " ", h))


@pytest.fixture
def plain(monkeypatch: pytest.MonkeyPatch) -> None:
    """The result class as sim alone defines it (no renderer plugged in by viz)."""
    monkeypatch.delattr(SimulationResult, "html_renderer", raising=False)


def _run() -> SimulationResult:
    sim = Simulation(
        lambda: {"distance": gradient(mid() == 0)},
        deployments.grid((0.0, 0.0), (20.0, 10.0), 10.0),
        replicas=2,
        seed=3,
        radius=15.0,
    )
    mets = {"spread": lambda f, xp: f.outputs["distance"].max(axis=1)}
    return sim.run(3.0, record_every=1.0, record=("distance",), metrics=mets)


def test_a_fresh_result_shows_a_table_of_n_b_duration_and_metrics(plain) -> None:
    r = _run()
    h = r._repr_html_()
    assert isinstance(h, str) and h.startswith("<table") and h.endswith("</table>")
    text = " ".join(_text(h).split())
    assert "devices N 6" in text and "replicas B 2" in text
    assert "duration 3 s" in text and "samples 3" in text
    want = float(np.mean(np.asarray(r.metrics["spread"])[-1]))
    assert f"metric spread {want:.6g} (mean of 2)" in text
    assert "outputs distance" in text


def test_the_summary_escapes_text(plain, tmp_path) -> None:
    r = _run()
    odd = tmp_path / "<b>&run"
    r2 = SimulationResult.load(r.save(odd))
    h = r2._repr_html_()
    assert "<b>" not in h and "&lt;b&gt;&amp;run" in h
    assert "metric spread" in _text(h)


def test_the_viz_renderer_still_takes_over(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(
        SimulationResult, "html_renderer", lambda self: "<p>rich</p>", raising=False
    )
    assert _run()._repr_html_() == "<p>rich</p>"

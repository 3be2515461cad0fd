"""The inline summaries (``_repr_html_``) of a result, a sweep's dataset and a reproduction's
report, and the widget's page, without a browser."""

from __future__ import annotations

import html
import json
import re

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("matplotlib")

from macroswarm.core import mid  # noqa: E402
from macroswarm.sim import Simulation, SimulationResult, deployments  # noqa: E402
from macroswarm.swarm import go_to  # noqa: E402


def _speed(frame, xp):
    return xp.sqrt((frame.velocity**2).sum(axis=-1)).mean(axis=-1)


@pytest.fixture(scope="module")
def result() -> SimulationResult:
    import macroswarm.viz.notebook  # noqa: F401  (plugs the renderer in)

    sim = Simulation(
        lambda: {"velocity": go_to((30.0, 0.0)), "far": mid() > 2},
        deployments.grid((0, 0), (20, 10), step=10.0),
        radius=15.0,
        replicas=2,
    )
    return sim.run(duration=12.0, record_every=3.0, record=["far"], metrics={"speed": _speed})


def _text(h: str) -> str:
    return html.unescape(re.sub(r"<[^>]+>", " ", h))


def test_a_result_shows_its_facts_and_a_picture(result):
    h = result._repr_html_()
    text = " ".join(_text(h).split())
    assert "2 × 6" in text  # B × N
    assert "4, t = 3 … 12 s" in text  # samples and their span
    final = float(np.asarray(result.metrics["speed"])[-1].mean())
    assert f"speed (final, mean of 2) {final:.4g}" in text
    assert "far (" in text and "in memory" in text
    png = re.findall(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', h)
    assert len(png) == 1 and len(png[0]) > 1000


def test_a_loaded_result_names_its_folder(result, tmp_path):
    folder = result.save(tmp_path / "run")
    h = SimulationResult.load(folder)._repr_html_()
    assert str(folder) in _text(h)


def test_show_embeds_the_viewer_with_the_run(result):
    from macroswarm.viz.viewer import unpack

    w = result.show()
    page = w.page
    assert "msv-config" in page and "BridgeSocket" in page  # the viewer and the bridge
    assert page.index("BridgeSocket") < page.index('id="msv-config"')  # bridge loads first
    data = re.search(r'<script id="msv-data"[^>]*>([^<]+)</script>', page).group(1)
    import base64

    header, arrays = unpack(base64.b64decode(data))
    assert header["devices"] == 6 and header["replicas"] == 2
    assert arrays["positions"].shape == (5, 2, 6, 2)  # t = 0 + 4 samples
    np.testing.assert_allclose(arrays["positions"][-1], result.positions[-1][..., :2], atol=1e-4)


def _dataset(tmp_path):
    from macroswarm.experiments.sweeps.dataset import Dataset
    from macroswarm.experiments.sweeps.grid import Experiment
    from macroswarm.experiments.sweeps.sweep import run_sweep

    exp = Experiment(
        "constant-movement", grid={"loss": [0.0, 0.5]}, seeds=2, duration=6.0,
        base={"record_every": 2.0},
    )  # fmt: skip
    run_sweep(exp, tmp_path / "ds")
    return Dataset(tmp_path / "ds")


def test_a_dataset_shows_its_experiment_runs_and_metrics(tmp_path):
    ds = _dataset(tmp_path)
    h = ds._repr_html_()
    text = " ".join(_text(h).split())
    assert "constant-movement" in text
    assert "done: 4" in text  # 2 cells × 2 seeds
    for metric in ("speed", "spread"):
        assert metric in text
    assert h.count("data:image/png;base64,") == 1


def test_a_dataset_without_its_files_says_so(tmp_path):
    from macroswarm.experiments.sweeps.dataset import Dataset

    text = _text(Dataset(tmp_path / "missing")._repr_html_())
    assert "experiment.json" in text and "cannot be read" in text


def test_a_report_shows_every_claim_and_counts_the_verdicts(tmp_path):
    from macroswarm.experiments.reproduce.view import Report

    claims = [
        {"id": "v-forms", "verdict": "holds", "measured": "2.1 ± 0.3 m", "why": "below 5 m"},
        {"id": "d-hurts", "verdict": "differs (weaker)", "measured": "0.9", "why": "flat"},
        {"id": "k-heals", "verdict": "holds", "measured": "30 s", "why": "re-forms"},
    ]
    (tmp_path / "report.json").write_text(
        json.dumps({"header": {"title": "tiny"}, "claims": claims})
    )
    r = Report.load(tmp_path)
    assert r.verdicts() == {"v-forms": "holds", "d-hurts": "differs (weaker)", "k-heals": "holds"}
    text = " ".join(_text(r._repr_html_()).split())
    for c in claims:
        assert f"{c['id']} {c['verdict']} {c['measured']} {c['why']}" in text
    assert "tiny" in text and "data:image/png" in r._repr_html_()


def test_a_folder_without_a_report_is_refused(tmp_path):
    from macroswarm.experiments.reproduce.view import Report

    with pytest.raises(FileNotFoundError, match="report.json"):
        Report.load(tmp_path)
    (tmp_path / "report.json").write_text("[1, 2]")
    with pytest.raises(ValueError, match="not a reproduction report"):
        Report.load(tmp_path)

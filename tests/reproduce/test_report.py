"""The report generator on small datasets with known answers, and its verdict rules."""

from __future__ import annotations

import json

import numpy as np
import pytest

from macroswarm.experiments.reproduce.lmcs2025.claims import (
    BETTER,
    CLAIMS,
    DIFFERS,
    HOLDS,
    UNTESTABLE,
    Unpaired,
    against_paper,
    bootstrap_ci,
    excludes_zero,
    rounding,
    same_as,
    time_order,
)
from macroswarm.experiments.reproduce.report import evaluate, render, to_json, write_report
from macroswarm.experiments.reproduce.report_data import Evidence, Series, steady

TIMES = np.arange(10.0, 401.0, 10.0)  # 40 samples
SEEDS = [11, 12, 13, 14, 15]


def _table(cells: list[dict], metrics) -> dict[str, np.ndarray]:
    """Columns for ``cells`` × SEEDS × TIMES; ``metrics(cell, seed_index, times)`` → dict."""
    cols: dict[str, list] = {}
    for ci, cell in enumerate(cells):
        for si, seed in enumerate(SEEDS):
            vals = metrics(cell, si, TIMES)
            rows = {"cell": [f"c{ci}"] * len(TIMES), "seed": [seed] * len(TIMES), "time": TIMES}
            rows.update({k: [v] * len(TIMES) for k, v in cell.items()})
            rows.update(vals)
            for k, v in rows.items():
                cols.setdefault(k, []).extend(list(v))
    return {k: np.asarray(v) for k, v in cols.items()}


def _v_metrics(cell, si, t):
    # error fraction: 0 while D < 0.4 and P <= 5; 0.6 above; 0.2 (± seed jitter) at D 0.1, P 5
    d, p = cell["loss"], cell["noise"]
    err = (0.6 if d >= 0.4 or p > 5 else 0.0) + (0.2 + 0.01 * (si - 2) if (d, p) == (0.1, 5) else 0)
    frac = np.where(t < 100 + si, 1.0, err)
    return {"error_fraction": frac, "errors": np.round(frac * 48)}


def _evidence(lossy_converges: bool = True) -> tuple[Evidence, dict]:
    v_cells = [
        {"sweep": 60.0, "loss": d, "noise": p}
        for d in (0.0, 0.1, 0.2, 0.4, 0.7)
        for p in (0.0, 1.0, 5.0, 10.0)
    ]

    def cons(cell, si, t):
        ok = cell["loss"] < 0.4 or lossy_converges or si > 0
        return {"on_leader": np.where(t > 200, 1.0 if ok else 0.5, 0.1)}

    def rescue(cell, si, t):
        return {
            "intra_team_distance": np.where(t > 100, 49.0 + 0.5 * si, 10.0),
            "min_distance": np.full(t.shape, 3.0),
            "danger_nodes": np.where(t < 300, 3.0, 0.0),
            "formed": np.ones(t.shape),
        }

    ev = Evidence(
        {
            "v-dp": _table(v_cells, _v_metrics),
            "consensus": _table([{"loss": d} for d in (0.0, 0.1, 0.4)], cons),
            "rescue": _table([{"loss": 0.0, "noise": 0.0}], rescue),
        }
    )
    ctx = {
        "v-dp": {"shape_key": "sweep", "values": [30.0, 60.0, 120.0]},
        "rescue": {"alarms_until": 250.0, "separation": 5.0},
    }
    return ev, ctx


def _found(ev, ctx):
    return {c.id: f for c, f in evaluate(ev, ctx)}


def test_known_answers_hold_and_differ():
    f = _found(*_evidence())
    v = {k: x.verdict for k, x in f.items()}
    assert v["v-ideal"] == HOLDS and v["v-loss"] == HOLDS and v["v-noise"] == HOLDS
    assert v["v-loss-beyond"] == HOLDS and v["v-noise-beyond"] == HOLDS
    assert v["v-20"] == HOLDS  # 0.2 ± 0.016 over the seeds
    assert v["cons"] == HOLDS and v["cons-01"] == HOLDS
    assert v["cons-04"] == BETTER  # every seed converges at D = 0.4: more robust
    assert v["rescue-intra"] == HOLDS and v["rescue-min"] == HOLDS
    assert v["rescue-danger"] == HOLDS and v["rescue-teams"] == HOLDS
    assert v["rescue-3min"] == HOLDS  # within 50 ± 5 m from 110 s
    # what the synthetic run lacks is not testable, with the reason
    assert v["v-angles"] == UNTESTABLE and v["line-k"] == UNTESTABLE
    assert "not in this run" in f["line-k"].why
    assert f["v-20"].values and len(next(iter(f["v-20"].values.values()))) == len(SEEDS)


def test_a_metric_not_recorded_is_not_testable():
    ev, ctx = _evidence()
    del ev.tables["v-dp"]["errors"]
    f = _found(ev, ctx)["v-ideal"]
    assert f.verdict == UNTESTABLE and "metric errors not recorded" in f.why


def test_far_better_than_the_paper_is_differs_better_and_worse_differs():
    ev, ctx = _evidence(lossy_converges=False)
    cols = ev.tables["v-dp"]
    cell = np.isclose(cols["loss"], 0.1) & np.isclose(cols["noise"], 5.0) & (cols["time"] > 120)
    cols["error_fraction"] = np.where(cell, 0.01, cols["error_fraction"])
    f = _found(ev, ctx)
    assert f["v-20"].verdict == BETTER
    assert f["cons-04"].verdict == HOLDS  # one seed ends split at D = 0.4: "sometimes not"
    cols["error_fraction"] = np.where(cell, 0.5, cols["error_fraction"])
    assert _found(ev, ctx)["v-20"].verdict == DIFFERS


def test_a_run_too_short_is_not_testable():
    ev, ctx = _evidence()
    ctx["rescue"]["alarms_until"] = 3000.0  # S_k after the run's end (400 s)
    f = _found(ev, ctx)["rescue-danger"]
    assert f.verdict == UNTESTABLE and "the run ends at 400 s before" in f.why


def test_bootstrap_interval_excludes_or_includes_zero():
    assert excludes_zero([1.0, 1.2, 0.9, 1.1]) == 1
    assert excludes_zero([-1.0, -1.2, -0.9]) == -1
    assert excludes_zero([1.0, -1.0, 0.5, -0.6]) == 0
    assert bootstrap_ci([1.0, 2.0, 3.0]) == bootstrap_ci([1.0, 2.0, 3.0])  # fixed seed
    assert excludes_zero(Unpaired(([5.0, 5.1, 4.9], [1.0, 1.1, 0.9]))) == 1
    assert same_as([0.0, 0.1, -0.1], "x")[0] == HOLDS
    assert same_as([0.3, 0.4, 0.35], "x")[0] == DIFFERS


def test_paper_rounding_and_times_within_one_sample():
    assert rounding(20) == 5 and rounding(5) == 0.5 and rounding(1000) == 500
    assert rounding(0.2) == pytest.approx(0.05) and rounding(50) == 5
    assert against_paper([0.22, 0.23, 0.24], 0.2)[0] == HOLDS  # within 0.2 ± 0.05
    assert against_paper([0.9, 0.95], 0.2)[0] == DIFFERS
    assert against_paper([1.0, 1.1], 50.0, lower_is_better=False)[0] == DIFFERS
    assert time_order(np.array([5.0, -5.0, 8.0]), 10.0, "t")[0] == 0  # within one sample
    assert time_order(np.array([100.0, 120.0, 110.0]), 10.0, "t")[0] == 1


def test_a_failed_premise_makes_the_claim_not_testable():
    # a recovery whose formation was never in place before T_k: inf recovery past the end
    cells = [{"sweep": 60.0, "failure_fraction": 0.2}]
    ev = Evidence({"v-k": _table(cells, lambda c, si, t: {"error_fraction": np.ones(t.shape)})})
    ev.tables["v-k"]["error_fraction"] = np.where(
        ev.tables["v-k"]["time"] > 200, np.linspace(0, 1, len(TIMES) * len(SEEDS)), 1.0
    )
    kctx = {"v-k": {"shape_key": "sweep", "values": [60.0], "failure_at": 200.0}}
    f = _found(ev, kctx)["v-k"]
    assert f.verdict == UNTESTABLE and "before T_k" in f.why


def test_render_json_and_tables(tmp_path):
    ev, ctx = _evidence()
    md = render(evaluate(ev, ctx), {"title": "t"}, {"v-dp-heatmap": "f/v.png"})
    rows = [line for line in md.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(CLAIMS)
    assert "[v-dp-heatmap](f/v.png)" in md
    findings = write_report(tmp_path / "report.md", ev, ctx, {"title": "t"})
    data = json.loads((tmp_path / "report.json").read_text())
    assert [c["id"] for c in data["claims"]] == [c.id for c in CLAIMS]
    one = next(c for c in data["claims"] if c["id"] == "v-20")
    assert one["metric"] == "error_fraction" and one["verdict"] == HOLDS and one["cells"]
    assert (tmp_path / "tables" / "v-dp-error_fraction.csv").read_text().startswith("study,")
    assert to_json(findings, {}, {})["claims"][0]["id"] == CLAIMS[0].id


def test_steady():
    s = Series(TIMES, np.vstack([np.where(TIMES < 100, 1.0, 0.0), np.ones(len(TIMES))]), "x")
    assert list(steady(s)) == [0.0, 1.0]

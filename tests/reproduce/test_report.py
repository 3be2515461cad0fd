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
            "team_healers": np.where(t > 50, 1.0, np.nan),
            "team_explorers": np.where(t > 50, 3.0 + si, np.nan),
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
    # α of a V formed at sweep 60 is 30°: the v-dp fixture records none, so not testable
    assert v["v-angle"] == UNTESTABLE and "metric alpha not recorded" in f["v-angle"].why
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


def test_v_angle_separation_and_teams_against_their_targets():
    cells = [{"sweep": a, "loss": 0.0, "noise": 0.0} for a in (30.0, 60.0)]

    def alpha(cell, si, t):  # sweep / 2 once formed, ± 0.5° between seeds
        return {"alpha": np.where(t < 100, 80.0, cell["sweep"] / 2 + 0.25 * (si - 2))}

    sep = [
        {"distance": 60.0, "loss": d, "noise": p}
        for d, p in ((0.0, 0.0), (0.1, 5.0), (0.4, 10.0), (0.7, 10.0))
    ]

    def delta(cell, si, t):  # 62 m ideal, worse at D 0.7 + P 10
        rise = {0.0: 0.0, 0.1: 0.5, 0.4: 1.0, 0.7: 5.0}[cell["loss"]]
        return {"delta": np.full(t.shape, 62.0 + rise + 0.1 * si)}

    ev = Evidence({"v-dp": _table(cells, alpha), "separation-dp": _table(sep, delta)})
    ctx = {
        "v-dp": {"shape_key": "sweep", "values": [60.0], "angles": [30.0, 60.0]},
        "separation-dp": {"shape_key": "distance", "values": [60.0]},
    }
    f = _found(ev, ctx)
    assert f["v-angle"].verdict == HOLDS and "target 15°" in f["v-angle"].measured
    assert f["sep-ideal"].verdict == HOLDS  # 62 m within 60 ± 5 m (the paper's rounding)
    assert f["sep-resilient"].verdict == HOLDS  # D 0.7 + P 10 worse than every other cell
    ev.tables["v-dp"]["alpha"] = ev.tables["v-dp"]["alpha"] + 10.0  # 10° off: beyond ± 2.5°
    ev.tables["separation-dp"]["delta"] = ev.tables["separation-dp"]["delta"] + 10.0
    f = _found(ev, ctx)
    assert f["v-angle"].verdict == DIFFERS and f["sep-ideal"].verdict == DIFFERS


def test_teams_need_a_healer_and_several_explorers():
    ev, ctx = _evidence()
    cols = ev.tables["rescue"]
    assert _found(ev, ctx)["rescue-teams"].verdict == HOLDS
    cols["team_explorers"] = np.where(cols["seed"] == SEEDS[0], 1.0, cols["team_explorers"])
    assert _found(ev, ctx)["rescue-teams"].verdict == DIFFERS  # one team of one explorer
    cols["team_healers"] = np.full(cols["time"].shape, np.nan)  # no team ever formed
    f = _found(ev, ctx)["rescue-teams"]
    assert f.verdict == UNTESTABLE and "premise failed" in f.why


def test_attribution_reruns_the_row_on_each_variant_and_names_the_cause():
    from macroswarm.experiments.reproduce.lmcs2025.claims import attribution, cause

    ev, ctx = _evidence()
    cols = ev.tables["v-dp"]
    cell = np.isclose(cols["loss"], 0.1) & np.isclose(cols["noise"], 5.0) & (cols["time"] > 120)
    cols["error_fraction"] = np.where(cell, 0.6, cols["error_fraction"])  # v-20 differs
    claim = next(c for c in CLAIMS if c.id == "v-20")
    assert claim.check(ev, ctx).verdict == DIFFERS
    attr = [
        {"sweep": 60.0, "loss": d, "noise": p, "max_speed": s}
        for s in (5.5, 1.0)
        for d, p in ((0.0, 0.0), (0.1, 5.0))
    ]

    def err(c, si, t):  # at 1 m/s the error rate is the paper's 20 %
        e = 0.0 if c["loss"] == 0 else (0.6 if c["max_speed"] > 1 else 0.2 + 0.01 * (si - 2))
        return {"error_fraction": np.where(t < 100, 1.0, e)}

    ev.tables["attr-v"] = _table(attr, err)
    variants = {"paper": {"max_speed": 5.5}, "artifact-platform": {"max_speed": 1.0}}
    ctx["attr-v"] = {"values": [60.0], "variants": {**variants, "eps-2": {"max_speed": 9.0}}}
    table = attribution(claim, ev, ctx)
    assert table["paper"] == DIFFERS and table["artifact-platform"] == HOLDS
    assert table["eps-2"].startswith(UNTESTABLE) and "no cell of attr-v" in table["eps-2"]
    assert cause(table).startswith("It holds with the platform")
    assert cause({"paper": DIFFERS, "eps-2": DIFFERS}).startswith("No single change")


def test_seed_averaged_convergence_is_for_good_not_passing_through():
    from macroswarm.experiments.reproduce.lmcs2025.claims import mean_convergence

    t = np.arange(10.0, 410.0, 10.0)
    rise = np.minimum(t / 4.0, 50.0)  # 45 m (inside 50 ± 5) at 180 s, then stays at 50
    seeds = np.stack([rise + d for d in (-1.0, 0.0, 1.0)])
    point, boot = mean_convergence(Series(t, seeds, "rescue"))
    assert point == 180.0 and boot.min() >= 170.0 and boot.max() <= 190.0
    overshoot = np.where(t < 200.0, rise, 60.0)  # through the band at 180-190 s, then 60 m
    point, boot = mean_convergence(Series(t, np.stack([overshoot] * 3), "rescue"))
    assert point == t[-1] and np.all(boot == t[-1])  # never converges: the run's end


def test_a_recovery_needs_a_formation_in_place_before_t_k_not_still_settling():
    from macroswarm.experiments.reproduce.lmcs2025.claims import NotTestableError, _recoveries

    t = np.arange(10.0, 4010.0, 10.0)
    # each seed's own fluctuation: ± 0.5 m, alternating sample by sample
    wobble = 0.5 * (-1.0) ** (np.arange(t.size) + np.arange(8)[:, None])
    dip = np.where((t > 2000.0) & (t < 2300.0), 5.0, 0.0)  # the failure's transient
    flat = 60.0 + wobble + dip
    r = _recoveries(Series(t, flat, "in place"), 2000.0, None)
    assert np.all(np.isfinite(r)) and np.all(r <= 310.0)
    drifting = flat - np.minimum(t, 2000.0) * 0.01  # still falling 1 m per 100 s at T_k
    with pytest.raises(NotTestableError, match="still settling"):
        _recoveries(Series(t, drifting, "settling"), 2000.0, None)
    # a formation known to be in place (its error count reached 0) is not asked again
    _recoveries(Series(t, drifting, "formed"), 2000.0, None, settled=True)

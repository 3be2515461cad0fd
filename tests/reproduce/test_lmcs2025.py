"""The paper's experiments are registered with the parameters of Sect. 6 (and the artifact's)."""

from __future__ import annotations

import dataclasses

import pytest

from macroswarm.experiments.reproduce.lmcs2025.studies import studies
from macroswarm.experiments.sweeps.grid import ExperimentError
from macroswarm.experiments.sweeps.sweep import run_sweep


def _by(sts):
    return {s.name: s for s in sts}


def test_paper_preset_is_the_text():
    s = _by(studies("paper"))
    v = s["v-dp"].experiment
    assert v.grid == {
        "sweep": [30.0, 60.0, 120.0],
        "loss": [0.0, 0.1, 0.2, 0.4, 0.7],
        "noise": [0.0, 1.0, 5.0, 10.0],
    }
    assert v.seeds == 16 and v.duration == 4000.0
    assert v.base["radius"] == 200.0 and v.base["max_speed"] == pytest.approx(20 / 3.6, rel=0.02)
    assert v.base["noise_model"] == "position" and v.base["step"] * 6 == 900.0
    assert s["separation-dp"].experiment.grid["distance"] == [30.0, 60.0, 120.0]
    assert s["line-dp"].experiment.grid["spacing"] == [10.0, 20.0, 40.0]
    assert s["circle-dp"].experiment.grid["circle_radius"] == [30.0, 60.0, 120.0]
    for fam in ("v", "separation", "line", "circle"):
        k = s[f"{fam}-k"].experiment
        assert k.grid["failure_fraction"] == [0.1, 0.2, 0.3]
        assert k.base["failure_at"] == 2000.0 and k.base.get("loss", 0) == 0
    for fam in ("v", "line", "circle"):
        # the paper's 8×8 and 9×9, and 7×7 so that "larger swarms take longer" is measured
        assert s[f"sizes-{fam}"].experiment.grid == {"size": [7, 8, 9]}
    assert s["separation-k"].experiment.scenario == "towards-leader"
    c = s["consensus"].experiment
    assert c.grid == {"loss": [0.0, 0.1, 0.2, 0.4]} and c.base["leader"] is True
    r = s["rescue"].experiment
    assert (r.base["explorers"], r.base["healers"], r.seeds, r.duration) == (50, 5, 64, 5400.0)
    assert r.base["alarms_until"] == 3000.0


def test_artifact_preset_is_what_it_ran():
    s = _by(studies("artifact"))
    v = s["v-dp"].experiment
    assert v.grid["opening"] == [90.0, 60.0, 120.0] and v.grid["loss"][-1] == 0.7
    assert (v.base["radius"], v.base["max_speed"], v.duration, v.seeds) == (350, 1, 2700, 17)
    assert s["circle-dp"].experiment.base["radius"] == 250.0
    assert s["circle-dp"].experiment.grid["circle_radius"] == [125.0, 166.7, 83.3]
    assert s["consensus"].experiment.duration == 500.0
    assert s["rescue"].experiment.base["healers"] == 9


def test_quick_and_tiny_are_subsets():
    full = _by(studies("paper"))
    for sub in ("quick", "tiny"):
        for name, st in _by(studies("paper", sub)).items():
            assert name in full
            assert st.experiment.seeds <= full[name].experiment.seeds
            assert len(st.experiment.cells()) <= len(full[name].experiment.cells())


@pytest.mark.parametrize("bad", [("papers", "full"), ("paper", "medium")])
def test_unknown_preset_or_subset_is_refused(bad):
    with pytest.raises(ExperimentError, match="unknown"):
        studies(*bad)


def test_tiny_v_study_runs_on_jax(tmp_path):
    st = _by(studies("paper", "tiny"))["v-dp"]
    exp = dataclasses.replace(st.experiment, backend="jax")
    summary = run_sweep(exp, tmp_path / "v")
    assert summary["done"] == len(exp.cells()) and not summary["failed"]


@pytest.mark.parametrize("preset", ["paper", "artifact"])
def test_quick_has_two_v_angles_in_the_ideal_cell(preset):
    st = _by(studies(preset, "quick"))["v-dp"]
    key, angles = st.shape_key, st.settings["angles"]
    ideal = [c for c in st.experiment.grid if c["loss"] == 0.0 and c["noise"] == 0.0]
    assert sorted(c[key] for c in ideal) == sorted(angles) and len(set(angles)) == 2
    # the other claims still read the one shape value of the (D, P) cells
    assert st.settings["values"] == [angles[1]]


def test_new_studies_of_the_contract():
    s = _by(studies("paper"))
    for fam in ("v", "line", "circle"):
        kd = s[f"{fam}-kd"].experiment
        # the paper's K × D figure: D = 0, 0.2, 0.4, 0.7 with the failures at T_k
        assert kd.grid["failure_fraction"] == [0.1, 0.2, 0.3]
        assert kd.grid["loss"] == [0.0, 0.2, 0.4, 0.7]
        assert kd.base["failure_at"] == s[f"{fam}-k"].experiment.base["failure_at"]
        attr = s[f"attr-{fam}"]
        variants = attr.settings["variants"]
        assert set(variants) >= {"artifact-platform", "reference-controller", "eps-2", "eps-10"}
        assert variants["artifact-platform"]["max_speed"] == 1.0
        assert variants["reference-controller"]["approach"] == "unit"
        # every attribution cell names every varied parameter: a variant selects its cells
        for cell in attr.experiment.grid:
            assert set(variants["paper"]) <= set(cell)
        # the recovery and K × D rows: the failure cells per variant, failing at T_k
        ak = s[f"attr-{fam}-k"]
        assert ak.experiment.base["failure_at"] == 2000.0
        assert {c["failure_fraction"] for c in ak.experiment.grid} == {0.2}
        assert {c["loss"] for c in ak.experiment.grid} == {0.0, 0.2, 0.4}
        assert set(ak.settings["variants"]) == set(variants)
        # equal parameters are one cell: eps-5 is the paper preset's eps
        assert len(attr.experiment.grid) == len(
            {tuple(sorted(c.items())) for c in attr.experiment.grid}
        )
        # the rows comparing shape values: the ideal cell at every value, per variant; the
        # small-D transient: D = 0.1 at the claims' value
        ideal = {c[attr.shape_key] for c in attr.experiment.grid if c["loss"] == c["noise"] == 0}
        assert ideal == set(s[f"{fam}-dp"].experiment.grid[attr.shape_key])
        assert any(c["loss"] == 0.1 and c["noise"] == 0.0 for c in attr.experiment.grid)
    assert set(s["attr-separation"].settings["variants"]) == {"paper", "artifact-platform"}
    # the rescue's ideal cell with one of the artifact's settings at a time, the text's seeds
    ar = s["attr-rescue"]
    assert set(ar.settings["variants"]) == {"artifact-speed", "artifact-teams", "artifact-alarms"}
    assert ar.experiment.seeds == s["rescue"].experiment.seeds == 64
    cells = {tuple(sorted(c.items())) for c in ar.experiment.grid}
    assert len(cells) == 3 and all(c["loss"] == c["noise"] == 0 for c in ar.experiment.grid)
    assert {c["healers"] for c in ar.experiment.grid} == {5, 9}
    # the sizes per variant: every size under each of the formation's variants
    for fam in ("v", "line", "circle"):
        az = s[f"attr-sizes-{fam}"]
        assert {c["size"] for c in az.experiment.grid} == set(
            s[f"sizes-{fam}"].experiment.grid["size"]
        )
        assert set(az.settings["variants"]) == set(s[f"attr-{fam}"].settings["variants"])
    # the rows on P and on D + P per variant: their cells on fewer seeds
    high = {(0.0, 0.0), (0.4, 10.0), (0.7, 10.0)}
    for name, cells in (("attr-rescue-p", {(0.0, 0.0), (0.0, 10.0)}), ("attr-rescue-dp", high)):
        st = s[name]
        assert set(st.settings["variants"]) == set(ar.settings["variants"])
        assert {(c["loss"], c["noise"]) for c in st.experiment.grid} == cells
        assert len(st.experiment.grid) == 3 * len(cells) and st.experiment.seeds == 16
    assert s["attr-consensus"].settings["variants"]["artifact-platform"] == {"radius": 350.0}
    assert s["line-dp"].settings["claim_value"] == 10.0  # "stable [...] at 10m"
    assert s["rescue-p"].experiment.grid == {"loss": [0.0], "noise": [0.0, 1.0, 5.0, 10.0]}
    dp = [(c["loss"], c["noise"]) for c in s["rescue-dp"].experiment.grid]
    assert dp == [(0.0, 0.0), (0.4, 10.0), (0.7, 10.0)]
    tiny, quick = _by(studies("paper", "tiny")), _by(studies("paper", "quick"))
    assert set(s) == set(tiny)
    # --quick: no attribution (its cells are the full paper preset's), the rest as full
    assert set(quick) == {n for n in s if not n.startswith("attr-")}
    # --quick observes "nodes in danger tend to zero after S_k": alarms until half the run
    r = quick["rescue"].experiment
    assert r.base["alarms_until"] == r.duration / 2


@pytest.mark.parametrize("preset", ["paper", "artifact"])
def test_every_formation_cell_allocates_slots_by_id(preset):
    # the paper's error count compares a follower with its slot in id order (metrics.paper:
    # desired_positions), the block's id-based allocation: no study may choose another one
    for st in studies(preset):
        if st.family in ("v", "line", "circle", "sizes"):
            for cell in st.experiment.cells():
                assert cell.params.get("allocation", "id") == "id", (st.name, cell.key)

"""Sweeps' bad input and scale (cases of an adversarial probe): the size said before planning
and refused above a limit, planning progress, linear bookkeeping, repeated --grid keys,
--keep-traces checked before anything runs."""

from __future__ import annotations

import io
import json
import re

import pytest

from macroswarm.experiments.sweeps import grid as grid_mod
from macroswarm.experiments.sweeps import sweep as sweep_mod
from macroswarm.experiments.sweeps.cli import MAX_RUNS, run
from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment, ExperimentError, count_cells
from macroswarm.experiments.sweeps.sweep import run_sweep

TINY = ["--duration", "2", "--set", "n=4"]  # flocking-toy: 4 devices, 2 ticks of 1 s


def _sweep(*args: str) -> list[str]:
    return ["sweep", "flocking-toy", *TINY, *args]


def _values(n: int, scale: float) -> str:
    return ",".join(f"{i * scale:g}" for i in range(n))


# -- 1. size, limit, progress, linear bookkeeping ----------------------------------------------


def test_the_size_is_said_before_planning_then_planning_progress(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep_mod, "PLAIN_EVERY", 0.0)  # a plain line at every step
    out = tmp_path / "d"
    assert run(_sweep("--grid", "alpha=0,0.5,1", "--seeds", "2", "--out", str(out))) == 0
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == (
        "flocking-toy: 3 cells x 2 seeds = 6 runs, 12 s simulated, about 6 timeseries rows; "
        "planning builds each cell once (one tick)"
    )
    planning = [ln.split(",")[0] for ln in lines if ln.startswith("planning: ")]
    assert planning == ["planning: 1/3 cells", "planning: 2/3 cells", "planning: 3/3 cells"]
    planned = [i for i, ln in enumerate(lines) if ln.startswith("planned: 3 cells into ")]
    first_batch = next(i for i, ln in enumerate(lines) if "batch 1/" in ln)
    assert planned and planned[0] < first_batch
    assert Dataset(out).timeseries().num_rows == 6  # the estimate was exact here


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_planning_progress_is_redrawn_in_place_on_a_terminal():
    stream = _Terminal()
    bar = sweep_mod.PlanProgress(stream, 3)
    for _ in range(3):  # quick ticks: only the last one is drawn
        bar.tick()
    bar.close(1)
    drawn = r"\r\033\[Kplanning: 3/3 cells, \d+\.\d s"
    done = r"\r\033\[Kplanned: 3 cells into 1 batch\(es\) in \d+\.\d s\n"
    assert re.fullmatch(drawn + done, stream.getvalue())


def test_a_huge_sweep_is_refused_at_once_before_its_cells_exist(tmp_path, capsys, monkeypatch):
    def expand(self):
        raise AssertionError("the cells were expanded before the size was checked")

    monkeypatch.setattr(Experiment, "_expand", expand)
    out = tmp_path / "d"
    argv = _sweep(
        *("--grid", f"alpha={_values(400, 1 / 400)}", "--grid", f"noise={_values(160, 0.01)}"),
        *("--seeds", "10", "--out", str(out)),
    )
    assert run(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "macroswarm: error: 64000 cells x 10 seeds = 640000 runs, more than the limit of "
        f"{MAX_RUNS} (planning builds every cell, every run is simulated and stored); give "
        "--max-runs 640000 to run it anyway, or fewer values or seeds"
    )
    assert not out.exists()


def test_max_runs_sets_the_limit(tmp_path, capsys):
    out = tmp_path / "d"
    assert run(_sweep("--grid", "alpha=0,1", "--seeds", "2", "--max-runs", "3", "--out", str(out)))
    err = capsys.readouterr().err
    assert "2 cells x 2 seeds = 4 runs, more than the limit of 3" in err
    assert "give --max-runs 4" in err and not out.exists()
    argv = _sweep("--grid", "alpha=0,1", "--seeds", "2", "--max-runs", "4", "--out", str(out))
    assert run([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["done"] == 2
    assert run(_sweep("--max-runs", "0", "--out", str(tmp_path / "e"))) == 2
    assert "--max-runs 0: must be >= 1" in capsys.readouterr().err


def test_resume_counts_the_whole_experiment_against_the_limit(tmp_path, capsys):
    exp = Experiment("flocking-toy", grid={"alpha": [0.0, 0.5, 1.0]}, seeds=2, duration=2.0)
    out = tmp_path / "d"
    Dataset(out).open_for(exp)  # a dataset whose planning was cut short
    before = sorted(p.name for p in out.rglob("*"))
    assert run(["sweep", "--resume", str(out), "--max-runs", "5"]) == 2
    assert "3 cells x 2 seeds = 6 runs, more than the limit of 5" in capsys.readouterr().err
    assert sorted(p.name for p in out.rglob("*")) == before  # nothing written
    assert run(["sweep", "--resume", str(out), "--max-runs", "6", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["done"] == 3


@pytest.mark.parametrize(
    "definition, cells",
    [
        ({"grid": {"alpha": ["0", 0.0, 0, "0.5"], "noise": [0.1, 1.0]}}, 4),  # repeats dropped
        ({"grid": {"alpha": [0.5], "noise": [1.0]}, "mode": "one-at-a-time"}, 3),
        ({"grid": {"alpha": [1.0, 0.5], "noise": [0.1]}, "mode": "one-at-a-time"}, 2),
        ({"grid": {"alpha": [0.0, 0.5]}, "base": {"alpha": 0.5}, "mode": "one-at-a-time"}, 2),
        ({"grid": {}}, 1),
        ({"cells": [{"alpha": 0.0}, {"alpha": 0.5}]}, 2),
    ],
)
def test_count_cells_is_the_expansion_s_size(definition, cells):
    d = {"scenario": "flocking-toy", **definition}
    assert count_cells(d) == cells == len(Experiment.from_dict(d).cells())


def test_the_bookkeeping_per_batch_does_not_walk_every_cell(tmp_path, monkeypatch):
    # one batch per cell: before, every batch written walked every cell of the grid (twice)
    # recomputing its key (a hash), so a sweep's own cost grew as cells x batches
    exp = Experiment(
        "flocking-toy", grid={"loss": [i / 40 for i in range(40)]}, duration=2.0, base={"n": 2}
    )
    calls = {"digest": 0, "cells": 0, "keeps_traces": 0}

    def counting(name, real):
        def wrapper(*a, **kw):
            calls[name] += 1
            return real(*a, **kw)

        return wrapper

    monkeypatch.setattr(grid_mod, "digest", counting("digest", grid_mod.digest))
    monkeypatch.setattr(Experiment, "cells", counting("cells", Experiment.cells))
    monkeypatch.setattr(
        Experiment, "keeps_traces", counting("keeps_traces", Experiment.keeps_traces)
    )
    s = run_sweep(exp, tmp_path / "d", max_replicas=1)
    assert s["batches"] == 40 and s["done"] == 40
    assert calls["digest"] == 1  # the experiment's hash; the cells' keys were computed once
    assert calls["cells"] <= 5  # a few walks of the grid, none per batch
    assert calls["keeps_traces"] <= 2 * 40  # planning's and the sweep's, once a cell each


# -- 2. repeated --grid keys, TOML and command line --------------------------------------------


def test_a_grid_key_given_twice_is_refused(tmp_path, capsys):
    out = tmp_path / "d"
    assert run(_sweep("--grid", "alpha=0,0.5", "--grid", "alpha=1", "--out", str(out))) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "macroswarm: error: --grid alpha given twice ('alpha=0,0.5' and 'alpha=1'); give each "
        "key once with all its values, e.g. --grid alpha=V1,V2,V3"
    )
    assert not out.exists()


def test_the_command_line_s_grid_key_replaces_the_file_s(tmp_path, capsys):
    toml = tmp_path / "study.toml"
    toml.write_text(
        'scenario = "flocking-toy"\nduration = 2\n[grid]\nalpha = [0.0, 0.5]\nnoise = [0.1, 1.0]\n'
        "[base]\nn = 4\n"
    )
    out = tmp_path / "d"
    assert run(["sweep", str(toml), "--grid", "alpha=1", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["cells"] == 2  # alpha = 1 x the file's noise
    grid = Dataset(out).read_meta()["definition"]["grid"]
    assert grid == {"alpha": ["1"], "noise": [0.1, 1.0]}
    toml.write_text(toml.read_text().replace("[grid]", "keep_traces = [{alpha = 0.3}]\n[grid]"))
    assert run(["sweep", str(toml), "--out", str(tmp_path / "e")]) == 2
    assert f"keep_traces (in {toml}) alpha=0.3 matches no cell" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()


# -- 3. --keep-traces checked before anything runs ---------------------------------------------


@pytest.mark.parametrize(
    "selector, message",
    [
        (
            "alha=0",
            "keep_traces: unknown parameter 'alha' for scenario 'flocking-toy'; valid: alpha, "
            "box, loss, n, noise, radius, record_every, speed",
        ),
        (
            "alpha=x",
            "keep_traces: alpha='x': expected a value of type float (weight of the neighbours' "
            "mean heading)",
        ),
        (
            "alpha=7",
            "keep_traces: alpha=7.0: must be <= 1 (weight of the neighbours' mean heading)",
        ),
        (
            "alpha=0.3",
            "--keep-traces alpha=0.3 matches no cell of the grid (alpha takes 0, 0.5); give "
            "values of the grid, or drop it",
        ),
        (
            "alpha=0,noise=5",
            "--keep-traces alpha=0,noise=5 matches no cell of the grid (alpha takes 0, 0.5; "
            "noise takes 0.1); give values of the grid, or drop it",
        ),
        (
            "alpha=0,0.5",
            "--keep-traces '0.5': expected KEY=VALUE, e.g. --keep-traces loss=0,noise=5",
        ),
        ("alpha=0,alpha=0.5", "--keep-traces 'alpha=0,alpha=0.5': alpha given twice"),
    ],
)
def test_bad_keep_traces_are_refused_before_anything_is_written(
    tmp_path, capsys, selector, message
):
    out = tmp_path / "d"
    argv = _sweep("--grid", "alpha=0,0.5", "--keep-traces", selector, "--out", str(out))
    assert run(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"macroswarm: error: {message}") and err.count("\n") == 1
    assert not out.exists()


@pytest.mark.parametrize(
    "keep, words",
    [
        ([{"los": 0.0}], ["unknown parameter 'los'", "valid:", "loss"]),
        ([{"loss": "abc"}], ["loss='abc'", "expected a value of type float"]),
        ([{"loss": 2.0}], ["loss=2.0", "<= 1"]),
        ("loss=0", ["keep_traces = 'loss=0'", "a list of {key: value} selectors"]),
    ],
)
def test_an_experiment_checks_its_keep_traces(keep, words):
    with pytest.raises(ExperimentError) as e:
        Experiment("v-shape", grid={"loss": [0.0]}, keep_traces=keep)
    for w in words:
        assert w in str(e.value)


def test_resume_takes_keep_traces_and_refuses_what_would_change_the_experiment(tmp_path, capsys):
    out = tmp_path / "d"
    exp = Experiment("flocking-toy", grid={"alpha": [0.0, 0.5]}, duration=2.0, base={"n": 4})
    Dataset(out).open_for(exp)
    assert run(["sweep", "--resume", str(out), "--seeds", "3", "--one-at-a-time"]) == 2
    err = capsys.readouterr().err
    assert "give no --seeds, --one-at-a-time with it" in err
    assert run(["sweep", "--resume", str(out), "--keep-traces", "alpha=9"]) == 2
    assert "alpha=9.0: must be <= 1" in capsys.readouterr().err
    assert not (out / "cells.parquet").exists()  # nothing run
    assert run(["sweep", "--resume", str(out), "--keep-traces", "alpha=0.5"]) == 0
    other, kept = exp.cells()
    assert Dataset(out).trace(kept.key).num_rows == 4  # one sample (t = 2 s) x 4 devices
    with pytest.raises(ExperimentError, match="no trajectories kept"):
        Dataset(out).trace(other.key)

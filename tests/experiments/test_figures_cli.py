"""Figures (checked on the matplotlib objects) and the sweep / plot commands."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import numpy as np
import pytest

from macroswarm.experiments.sweeps import figures
from macroswarm.experiments.sweeps.aggregate import final, summarise, t975
from macroswarm.experiments.sweeps.cli import run
from macroswarm.experiments.sweeps.dataset import Dataset
from macroswarm.experiments.sweeps.grid import Experiment
from macroswarm.experiments.sweeps.sweep import run_sweep


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("fig") / "d"
    exp = Experiment(
        "v-shape",
        grid={"loss": [0.0, 0.3], "noise": [0.0, 5.0, 10.0]},
        seeds=3,
        duration=20.0,
        base={"record_every": 5.0},
        keep_traces=[{"loss": 0.0, "noise": 0.0}],
        name="vdp",
    )
    run_sweep(exp, out)
    return Dataset(out)


def test_summary_is_mean_std_and_student_ci_over_seeds(dataset):
    rows = summarise(dataset, "slot_error")
    assert len(rows) == 6 and all(r["n"] == 3 for r in rows)
    ts = dataset.timeseries()
    r = next(r for r in rows if r["loss"] == 0.3 and r["noise"] == 5.0)
    m = (np.asarray(ts.column("loss")) == 0.3) & (np.asarray(ts.column("noise")) == 5.0)
    last = m & (np.asarray(ts.column("time")) == 20.0)
    vals = np.asarray(ts.column("slot_error"))[last]
    assert len(vals) == 3
    np.testing.assert_allclose(r["mean"][-1], vals.mean())
    np.testing.assert_allclose(r["std"][-1], vals.std(ddof=1))
    np.testing.assert_allclose(r["hi"][-1] - r["mean"][-1], t975(2) * vals.std(ddof=1) / 3**0.5)
    f = final(dataset, "slot_error", ["loss"])
    assert [x["loss"] for x in f] == [0.0, 0.3] and f[0]["time"] == 20.0


def test_timeseries_figure_has_one_line_per_hue_value_with_units(dataset):
    fig = figures.plot_timeseries(dataset, "slot_error", hue="noise")
    ax = fig.axes[0]
    assert ax.get_xlabel() == "time (s)" and ax.get_ylabel() == "slot_error (m)"
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["noise = 0", "noise = 5", "noise = 10"]
    assert "loss = 0" in ax.get_title() and "3 seeds" in ax.get_title()
    assert len(ax.lines) == 3 and len(ax.lines[0].get_xdata()) == 4
    ref = next(r for r in summarise(dataset, "slot_error") if r["loss"] == 0 and r["noise"] == 5)
    np.testing.assert_allclose(ax.lines[1].get_ydata(), ref["mean"])


def test_heatmap_holds_the_final_means_over_two_parameters(dataset):
    fig = figures.plot_heatmap(dataset, "in_slot", "loss", "noise")
    ax = fig.axes[0]
    z = ax.images[0].get_array()
    assert z.shape == (3, 2)  # noise rows x loss columns
    assert ax.get_xlabel() == "loss (D)" and ax.get_ylabel() == "noise (P, m)"
    want = {(r["loss"], r["noise"]): r["mean"] for r in final(dataset, "in_slot")}
    assert z[2, 1] == pytest.approx(want[(0.3, 10.0)])
    assert "final in_slot (fraction)" in fig.axes[1].get_ylabel()


def test_trajectories_figure_is_the_runs_picture_of_the_kept_trace(dataset):
    fig = figures.plot_trajectories(dataset)
    ax = fig.axes[0]
    by_gid = {a.get_gid(): a for a in ax.get_children() if a.get_gid()}
    paths, ends = by_gid["paths"], by_gid["ends"]
    assert len(ends.get_offsets()) == 49  # every device's last position, one mark each
    assert len(paths.get_segments()) == 3 * 49  # 4 samples → 3 segments per device
    alpha = paths.get_colors()[:, 3]
    assert alpha.min() < alpha.max()  # the past fainter
    assert ax.get_xlabel() == "x (m)" and "loss=0, noise=0" in ax.get_title()
    plt.close(fig)


def test_choices_figure_has_one_step_line_per_seed(dataset):
    fig = figures.plot_choices(dataset, "lost")
    ax = fig.axes[0]
    assert len(ax.lines) == 3 and ax.get_xlabel() == "time (s)"
    assert ax.get_ylabel() == "lost (drones)" and "loss = 0, noise = 0" in ax.get_title()


def test_write_figures_writes_png_and_svg(dataset, tmp_path):
    files = figures.write_figures(dataset, tmp_path / "f", metrics=["in_slot"], x="noise")
    names = sorted(p.split("/")[-1] for p in files)
    assert "timeseries-in_slot.png" in names and "timeseries-in_slot.svg" in names
    assert "heatmap-in_slot-noise-loss.svg" in names
    assert any(n.startswith("trajectories-") for n in names)
    assert all((tmp_path / "f" / n).stat().st_size > 1000 for n in names)


def test_sweep_command_end_to_end_resume_and_plot(tmp_path, capsys):
    out = tmp_path / "s"
    argv = [
        "sweep",
        "v-shape",
        "--grid",
        "loss=0,0.2",
        "--set",
        "record_every=5",
        "--seeds",
        "2",
        "--duration",
        "10",
        "--out",
        str(out),
        "--json",
    ]
    assert run(argv) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["done"] == 2 and s["batches"] == 1
    assert run(["sweep", "--resume", str(out), "--json"]) == 0
    s2 = json.loads(capsys.readouterr().out)
    assert s2["skipped"] == 2 and s2["batches"] == 0
    assert run(["plot", str(out), "--metric", "in_slot", "--json"]) == 0
    assert any(
        f.endswith("timeseries-in_slot.png") for f in json.loads(capsys.readouterr().out)["files"]
    )


def test_sweep_command_reads_toml(tmp_path, capsys):
    p = tmp_path / "e.toml"
    p.write_text(
        'scenario = "v-shape"\nseeds = 1\nduration = 10\n[grid]\nloss = [0.0, 0.1]\n'
        "[base]\nrecord_every = 5.0\n"
    )
    assert (
        run(["sweep", str(p), "--grid", "noise=0,1", "--out", str(tmp_path / "o"), "--json"]) == 0
    )
    assert json.loads(capsys.readouterr().out)["cells"] == 4


@pytest.mark.parametrize(
    "argv, words",
    [
        (["sweep", "nope", "--grid", "loss=0"], ["unknown scenario 'nope'"]),
        (["sweep", "v-shape", "--grid", "lss=0"], ["unknown parameter(s) lss", "valid:"]),
        (["sweep", "v-shape", "--grid", "loss="], ["no values"]),
        (["sweep", "v-shape", "--grid", "loss"], ["expected KEY=VALUE"]),
        (["sweep", "v-shape", "--grid", "loss=0,x"], ["expected a value of type float"]),
        (["sweep", "v-shape", "--grid", "loss=0,1.5"], ["must be <= 1"]),
        (["sweep", "v-shape", "--seeds", "0"], ["--seeds 0"]),
        (["sweep", "v-shape", "--workers", "0"], ["--workers 0"]),
        (["sweep"], ["give a SCENARIO"]),
        (["plot", "/nonexistent/x"], ["not an experiment dataset"]),
    ],
)
def test_bad_command_lines_exit_2_with_a_message(argv, words, capsys, tmp_path):
    code = run(
        argv + (["--out", str(tmp_path / "o")] if argv[0] == "sweep" and len(argv) > 1 else [])
    )
    err = capsys.readouterr().err
    assert code == 2
    for w in words:
        assert w in err
    assert not (tmp_path / "o").exists()  # nothing written


def test_plot_with_an_unknown_metric_or_key(dataset, capsys):
    assert run(["plot", str(dataset.folder), "--metric", "nope"]) == 2
    assert "metrics: " in capsys.readouterr().err
    assert run(["plot", str(dataset.folder), "--hue", "radius"]) == 2
    assert "not a grid key" in capsys.readouterr().err


def test_bands_stay_within_the_seeds_range_and_labels_read_on_their_cells(dataset):
    # three seeds of a distance at 0, 0 and 9 m: mean 3, std 5.2: the band stops at 0, not -2.2
    grid = np.array([[0.0, 1.0], [0.0, 1.0], [9.0, 1.0]])
    row = {"mean": grid.mean(0), "std": grid.std(0, ddof=1), "min": grid.min(0)}
    row["max"] = grid.max(0)
    lower, upper = figures.std_band(row)
    np.testing.assert_allclose(lower, [0.0, 1.0])
    np.testing.assert_allclose(upper, [3.0 + grid[:, 0].std(ddof=1), 1.0])
    rows = summarise(dataset, "in_slot")
    for r in rows:
        lower, upper = figures.std_band(r)
        assert (lower >= r["min"] - 1e-12).all() and (upper <= r["max"] + 1e-12).all()
    fig = figures.plot_timeseries(dataset, "in_slot", hue="noise")
    for coll, r in zip(fig.axes[0].collections, [x for x in rows if x["loss"] == 0], strict=True):
        ys = coll.get_paths()[0].vertices[:, 1]
        assert ys.min() >= r["min"].min() - 1e-9 and ys.max() <= r["max"].max() + 1e-9
    assert figures.label_colour((0.0, 0.0, 0.02, 1.0)) == "w"  # magma's dark end
    assert figures.label_colour((0.99, 0.99, 0.75, 1.0)) == "k"  # its pale yellow
    fig = figures.plot_heatmap(dataset, "in_slot", "loss", "noise")
    ax = fig.axes[0]
    im = ax.images[0]
    for t in ax.texts:  # each label's colour from its own cell's colour
        j, i = (round(c) for c in t.get_position())
        want = figures.label_colour(im.cmap(im.norm(im.get_array()[i, j])))
        assert t.get_color() == want

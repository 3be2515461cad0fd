"""``macroswarm tune``: Adam improves the objective and writes its dataset; Adam reaches a
target (issue 37); grid; bad input."""

from __future__ import annotations

import argparse
import json
import math

import pytest

pytest.importorskip("optax")

from macroswarm.learn import cli as learn_cli  # noqa: E402

SMALL = ["--set", "rows=3", "--set", "cols=3", "--set", "radius=100", "--duration", "20"]


def _main(argv):
    parser = argparse.ArgumentParser(prog="macroswarm")
    learn_cli.add_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["tune", *argv])
    return args.handler(args)


def _rows(folder):
    lines = (folder / "tune.csv").read_text().splitlines()
    head = lines[0].split(",")
    return [dict(zip(head, line.split(","), strict=True)) for line in lines[1:]]


def test_adam_improves_order_and_writes_the_dataset(tmp_path, capsys):
    out = tmp_path / "t"
    argv = ["vicsek", "--param", "alpha=0.02..0.9", "--objective", "order:max", "--steps", "5"]
    assert _main([*argv, "--seeds", "2", "--start", "alpha=0.05", "--lr", "0.2", *SMALL,
                  "--out", str(out), "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    rows = _rows(out)
    assert [int(r["step"]) for r in rows] == [1, 2, 3, 4, 5]
    alphas = [float(r["alpha"]) for r in rows]
    orders = [float(r["metric"]) for r in rows]
    grads = [float(r["d_alpha"]) for r in rows]
    assert all(math.isfinite(g) for g in grads)
    # maximising order: d(-order)/d(alpha) < 0 at a small alpha, so Adam raises alpha
    assert grads[0] < 0 and alphas[-1] > alphas[0]
    assert orders[-1] > orders[0]
    assert summary["best"]["metric"] == max(orders)
    meta = json.loads((out / "tune.json").read_text())
    assert meta["method"] == "adam" and meta["objective"] == "order:max"
    assert (out / "tune.png").stat().st_size > 0
    # the same setting on a grid of 3 points: cell centres of the range, same compiled run
    grid = tmp_path / "g"
    assert _main([*argv[:-1], "3", "--method", "grid", "--seeds", "2", *SMALL,
                  "--out", str(grid)]) == 0  # fmt: skip
    g = _rows(grid)
    assert [round(float(r["alpha"]), 6) for r in g] == [round(0.02 + 0.88 * (i + 0.5) / 3, 6)
                                                        for i in range(3)]  # fmt: skip
    assert all(r["d_alpha"] == "" for r in g)


def test_adam_reaches_a_hidden_target_on_the_line_gain(tmp_path, capsys):
    # bench/bench_learn.py's setup at small sizes: the target is the settled slot error of a
    # run at a hidden gain, read by tune itself (a 1-point grid on a degenerate range, which
    # also shares the compiled run with the Adam tune below); reached within 1 % of it
    hidden, lo, hi, start = 0.23, 0.05, 1.0, 0.145
    line = ["line", "--seeds", "2", "--duration", "20",
            "--set", "size=4", "--set", "step=30", "--set", "radius=150", "--json"]  # fmt: skip
    assert _main([*line, "--param", f"gain={hidden}..{hidden + 1e-9}", "--objective",
                  "slot_error", "--method", "grid", "--steps", "1",
                  "--out", str(tmp_path / "ref")]) == 0  # fmt: skip
    target = json.loads(capsys.readouterr().out)["best"]["metric"]
    tol = 0.01 * abs(target)
    out = tmp_path / "t"
    assert _main([*line, "--param", f"gain={lo}..{hi}", "--objective", f"slot_error:{target!r}",
                  "--steps", "8", "--lr", "0.05", "--start", f"gain={start}",
                  "--tolerance", repr(tol), "--out", str(out)]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    rows = _rows(out)
    metrics = [float(r["metric"]) for r in rows]
    assert abs(metrics[0] - target) > tol  # the start is away from the target
    best = summary["best"]
    assert abs(best["metric"] - target) <= tol
    at = summary["reached_at"]
    assert at is not None and 1 < at <= 8 and abs(metrics[at - 1] - target) <= tol
    assert all(abs(m - target) > tol for m in metrics[: at - 1])
    assert json.loads((out / "tune.json").read_text())["reached_at"] == at
    # the gain moved from the start toward the hidden value (it is not identifiable exactly)
    assert abs(best["params"]["gain"] - hidden) < 0.5 * abs(start - hidden)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--param", "rows=1..5", "--objective", "order"], "structural"),
        (["--param", "alpha=0.9..0.1", "--objective", "order"], "LO < HI"),
        (["--param", "alpha=0.1", "--objective", "order"], "NAME=LO..HI"),
        (["--param", "nope=0..1", "--objective", "order"], "no parameter 'nope'"),
        (["--param", "alpha=0.1..0.9", "--objective", "speed"], "no metric 'speed'"),
        (["--param", "alpha=0.1..0.9", "--objective", "order:up"], "min, max or a number"),
        (["--param", "alpha=0.1..2", "--objective", "order"], "alpha"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "t"
    assert _main(["vicsek", *argv, "--steps", "2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("macroswarm: error:") and message in err
    assert not out.exists()

"""``macroswarm tune``: Adam improves the objective and writes its dataset; grid; bad input."""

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

"""``macroswarm reproduce lmcs2025 --tiny`` end to end: datasets, figures, report, resume."""

from __future__ import annotations

import json
import re
import shutil

from macroswarm.experiments.reproduce.cli import run
from macroswarm.experiments.reproduce.lmcs2025.claims import CLAIMS


def test_tiny_end_to_end_then_resume(tmp_path, capsys):
    out = tmp_path / "r"
    assert run(["reproduce", "lmcs2025", "--tiny", "--out", str(out), "--json"]) == 0
    first = json.loads(capsys.readouterr().out)
    report = (out / "report.md").read_text()
    rows = [line for line in report.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(CLAIMS)
    assert set(first["findings"]) == {c.id for c in CLAIMS}
    assert (out / "figures" / "v-dp-heatmap.png").stat().st_size > 1000
    assert (out / "figures" / "rescue-panels.png").exists()
    assert (out / "figures" / "trajectories-ideal.png").exists()  # a row per shape
    assert (out / "figures" / "attr-v-k-variants.png").exists()  # the recovery's attribution
    data = json.loads((out / "report.json").read_text())["claims"]
    differing = [c for c in data if c["verdict"].startswith("differs") and c["attribution"]]
    assert differing and all(c["cause"] for c in differing)  # each names its cause
    # the separation's failure figure plots what its recovery claim reads: rho
    assert "<!-- delta (m) -->" in (out / "figures" / "separation-k-error.svg").read_text()
    assert all(s["done"] == s["cells"] for s in first["studies"].values())
    # the wall time is the elapsed one (studies overlap on threads: their walls add up to more)
    wall = re.search(r"simulation wall time\*\*: (\d+) s elapsed this run", report)
    assert wall is not None and int(wall.group(1)) <= first["run_s"] + 1
    # interrupted: one study lost entirely, another one part; the same command does the rest
    shutil.rmtree(out / "rescue")
    next((out / "line-dp" / "timeseries").glob("*.parquet")).unlink()
    # --report-only runs nothing: the report of what is finished, marked partial
    argv = ["reproduce", "lmcs2025", "--tiny", "--out", str(out), "--json", "--no-figures"]
    assert run([*argv, "--report-only"]) == 0
    part = json.loads(capsys.readouterr().out)
    assert part["run_s"] == 0.0 and part["findings"]["rescue-intra"] == "not testable"
    assert "**partial**" in (out / "report.md").read_text() and not (out / "rescue").exists()
    assert (
        run(["reproduce", "lmcs2025", "--tiny", "--out", str(out), "--json", "--no-figures"]) == 0
    )
    again = json.loads(capsys.readouterr().out)["studies"]
    assert again["rescue"]["skipped"] == 0 and again["rescue"]["done"] == again["rescue"]["cells"]
    assert again["line-dp"]["batches"] > 0 and again["v-dp"]["batches"] == 0
    assert again["v-dp"]["skipped"] == again["v-dp"]["cells"]


def test_bad_input(tmp_path, capsys):
    out = tmp_path / "r"
    assert run(["reproduce", "lmcs2025", "--tiny", "--out", str(out), "--no-figures"]) == 0
    capsys.readouterr()
    # --quick on the folder of a --tiny run (or of a full one): refused, nothing run
    assert run(["reproduce", "lmcs2025", "--quick", "--out", str(out)]) == 2
    assert "no mixing" in capsys.readouterr().err
    assert run(["reproduce", "lmcs2025", "--preset", "artifact", "--tiny", "--out", str(out)]) == 2
    assert "preset=paper" in capsys.readouterr().err
    # a folder of something else (here: one sweep dataset)
    assert run(["reproduce", "lmcs2025", "--tiny", "--out", str(out / "v-dp")]) == 2
    assert "holds no reproduction" in capsys.readouterr().err
    assert run(["reproduce", "lmcs2026", "--tiny", "--out", str(tmp_path / "x")]) == 2
    assert "unknown paper 'lmcs2026'; registered: lmcs2025" in capsys.readouterr().err
    assert run(["reproduce", "lmcs2025", "--preset", "text", "--out", str(tmp_path / "y")]) == 2
    assert "the presets are paper, artifact" in capsys.readouterr().err
    assert run(["reproduce", "lmcs2025", "--quick", "--tiny"]) == 2  # argparse: exclusive
    z, w = tmp_path / "z", tmp_path / "w"
    assert run(["reproduce", "lmcs2025", "--tiny", "--threads", "0", "--out", str(z)]) == 2
    assert "threads = 0: need an integer >= 1" in capsys.readouterr().err
    argv = ["reproduce", "lmcs2025", "--tiny", "--in-process", "--workers", "2", "--out", str(w)]
    assert run(argv) == 2
    assert "cannot be combined with --workers" in capsys.readouterr().err
    for folder in ("x", "y", "z", "w"):  # nothing written for a refused command
        assert not (tmp_path / folder).exists(), folder


def _series(folder):
    """Every study's time series, as sorted rows (cell, seed, time, metrics...)."""
    import pyarrow.parquet as pq

    def same(v):  # NaN (a metric not defined yet, e.g. no team formed) equals NaN, sorts last
        return (1, 0.0) if isinstance(v, float) and v != v else (0, v)

    out = {}
    for study in sorted(p for p in folder.iterdir() if (p / "timeseries").is_dir()):
        t = pq.read_table(study / "timeseries").to_pydict()
        rows = zip(*(t[k] for k in sorted(t)), strict=True)
        out[study.name] = sorted(tuple(same(v) for v in r) for r in rows)
    return out


def test_smaller_batches_give_the_same_dataset(tmp_path, capsys):
    # one cell per batch (a cell is never split) against the default planning: more batches,
    # the same numbers (a replica computes the same alone or in a batch)
    one, many = tmp_path / "one", tmp_path / "many"
    assert (
        run(["reproduce", "lmcs2025", "--tiny", "--out", str(one), "--json", "--no-figures"]) == 0
    )
    a = json.loads(capsys.readouterr().out)["studies"]
    argv = ["reproduce", "lmcs2025", "--tiny", "--out", str(many), "--json", "--no-figures"]
    assert run([*argv, "--max-replicas", "1", "--in-process"]) == 0
    b = json.loads(capsys.readouterr().out)["studies"]
    assert sum(s["batches"] for s in b.values()) > sum(s["batches"] for s in a.values())
    assert _series(one) == _series(many)
    assert run([*argv, "--max-replicas", "0"]) == 2
    assert "max_replicas = 0: must be >= 1" in capsys.readouterr().err

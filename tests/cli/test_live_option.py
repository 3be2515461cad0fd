"""``macroswarm run --live``: its options, a taken port refused before anything runs, and a
live run (no page) writes the same data as a plain one."""

from __future__ import annotations

import socket
from pathlib import Path

import numpy as np
import pytest

pq = pytest.importorskip("pyarrow.parquet")
pytest.importorskip("aiohttp", reason="--live needs aiohttp")

from macroswarm import cli  # noqa: E402
from macroswarm.experiments import run_scenario  # noqa: E402
from macroswarm.experiments.runs.live import LIVE_CHUNK_TICKS, LiveRun, live_chunk  # noqa: E402
from macroswarm.viz.viewer import unpack  # noqa: E402

SHORT = ["--duration", "40"]


def test_port_and_no_open_need_live(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for extra in (["--port", "9000"], ["--no-open"]):
        out = tmp_path / "x"
        assert cli.main(["run", "constant-movement", *SHORT, *extra, "--out", str(out)]) == 2
        assert "go with --live" in capsys.readouterr().err and not out.exists()


def test_a_taken_port_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = tmp_path / "x"
        argv = ["run", "constant-movement", *SHORT, "--live", "--no-open", "--port", str(port)]
        assert cli.main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--port {port} is in use" in err and not out.exists()
    assert not [p for p in tmp_path.iterdir()]  # no staging folder left either


def test_live_chunks_span_at_most_the_live_ticks() -> None:
    assert live_chunk(1.0, 1.0, 1000) == LIVE_CHUNK_TICKS
    assert live_chunk(1.0, 5.0, 1000) == LIVE_CHUNK_TICKS // 5
    assert live_chunk(0.1, 5.0, 10) == 1  # samples further apart than the live ticks
    assert live_chunk(1.0, 1.0, 3) == 3


def test_a_live_run_without_a_page_writes_what_a_plain_run_writes(tmp_path: Path) -> None:
    live = LiveRun(port=0, open_browser=False)
    settings = {"duration": 60.0}
    got = run_scenario("obstacle-avoidance", {}, settings, tmp_path / "live", live=live)
    plain = run_scenario("obstacle-avoidance", {}, settings, tmp_path / "plain")
    assert live.feed is not None and live.feed.done and live.server is None  # stopped
    assert live.feed.frames == 1 + 60  # t = 0 and every sample (record_every = 1 s)
    assert got["metrics"] == plain["metrics"] and got["files"] == plain["files"]
    for name in ("samples.parquet", "metrics.parquet"):
        a = pq.read_table(tmp_path / "live" / name)
        b = pq.read_table(tmp_path / "plain" / name)
        assert a.column_names == b.column_names
        for c in a.column_names:
            assert np.array_equal(a.column(c).to_numpy(), b.column(c).to_numpy()), (name, c)
    assert pq.ParquetFile(tmp_path / "live" / "samples.parquet").num_row_groups == 3  # 20 ticks
    header, _ = unpack(live.feed.header())
    assert header["kind"] == "live" and header["devices"] == 12
    assert len(header["obstacles"][0]) == 3  # the discs, as a replay shows them
    assert [f.name for f in live.feed.fields] == ["entered", "closest"]  # from the 1st chunk
    with pytest.raises(ValueError, match="before the first push"):
        live.feed.describe({})

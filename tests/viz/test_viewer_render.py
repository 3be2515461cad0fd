"""``macroswarm render``: GIF and MP4 with the expected frames and size, read back by imageio."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

pytest.importorskip("pyarrow")
pytest.importorskip("matplotlib")

from macroswarm.viz.viewer import ViewerError  # noqa: E402
from macroswarm.viz.viewer.render import configure, main, render  # noqa: E402


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    configure(p)
    return p.parse_args(list(argv))


def test_gif_has_one_frame_per_kept_sample(vshape_run, tmp_path):
    iio = pytest.importorskip("imageio.v3")
    out = tmp_path / "v.gif"
    r = render(vshape_run, out, colour_by="|offset|", trail=20, size=128, max_frames=6)
    assert r == {"path": str(out), "frames": 6, "size": (128, 128)}
    frames = iio.imread(out, index=None)
    assert frames.shape == (6, 128, 128, 3)
    assert not np.array_equal(frames[0], frames[-1])  # the swarm moved
    assert not list(tmp_path.glob(".*partial*"))


def test_mp4_is_streamed_to_ffmpeg(obstacle_run, tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    imageio = pytest.importorskip("imageio")
    out = tmp_path / "o.mp4"
    assert (
        main(_args(str(obstacle_run), "--mp4", str(out), "--size", "136", "--max-frames", "9")) == 0
    )
    assert "9 frames, 128x128" in capsys.readouterr().out  # rounded to a multiple of 16
    reader = imageio.get_reader(out)
    assert reader.count_frames() == 9
    assert tuple(reader.get_meta_data()["size"]) == (128, 128)
    reader.close()


def test_bad_render_input_names_what_is_right(vshape_run, tmp_path, capsys):
    with pytest.raises(ViewerError, match=r"'speed': not recorded.*recorded: id, offset_x"):
        render(vshape_run, tmp_path / "a.gif", colour_by="speed", size=64, max_frames=2)
    assert not list(tmp_path.iterdir())
    assert main(_args(str(vshape_run), "--gif", str(tmp_path / "a.png"))) == 2
    assert "must end in .gif or .mp4" in capsys.readouterr().err
    with pytest.raises(ViewerError, match="replicas 0..1"):
        render(vshape_run, tmp_path / "a.gif", replica=5)

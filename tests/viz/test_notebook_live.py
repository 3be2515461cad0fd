"""The widget on a run in progress: the ``--live`` stream over the widget's comm.

A :class:`LiveFeed` is fed by hand; the page's side is played by calling the widget's message
handler as the page's bridge would (``connect``, ``live`` pause / resume, ``disconnect``) and
recording what the widget sends: the feed's header first, the frames so far, each new chunk,
the end, each only to the view that asked.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("anywidget")

from macroswarm.viz.notebook.widget import RunWidget  # noqa: E402
from macroswarm.viz.viewer import LiveFeed, unpack  # noqa: E402


def _chunk(t0: float, s: int = 2) -> dict:
    times = t0 + np.arange(1, s + 1, dtype=float)
    pos = np.zeros((s, 1, 3, 3))
    pos[..., 0] = times[:, None, None]
    return {"times": times, "positions": pos, "metrics": {"speed": np.ones((s, 1))}}


class Recorder:
    def __init__(self, w: RunWidget) -> None:
        self.sent: list[tuple[dict, list]] = []
        w.send = lambda content, buffers=None: self.sent.append((content, buffers or []))

    def kinds(self, view: str) -> list[str]:
        out = []
        for content, buffers in self.sent:
            if content.get("view") != view:
                continue
            if content["kind"] == "bundle":
                out.append(unpack(bytes(buffers[0]))[0]["kind"])
            else:
                out.append(content.get("text", content["kind"]))
        return out


@pytest.fixture
def feed() -> LiveFeed:
    return LiveFeed(replicas=1, devices=3, metrics=["speed"], title="live test")


def test_a_live_page_gets_the_header_the_past_and_each_new_chunk(feed):
    feed.push(_chunk(0.0))
    w = RunWidget.from_live(feed)
    assert "BridgeSocket" in w.page and '"source": "live"' in w.page
    rec = Recorder(w)
    w._on_msg(w, {"cmd": "connect", "view": "a"}, [])
    assert rec.kinds("a") == ["live", "frames"]
    feed.push(_chunk(2.0, 3))
    assert rec.kinds("a") == ["live", "frames", "frames"]
    header, arrays = unpack(bytes(rec.sent[-1][1][0]))
    assert header["count"] == 3
    np.testing.assert_array_equal(arrays["times"], [3.0, 4.0, 5.0])
    feed.finish()
    assert rec.kinds("a")[-1] == json.dumps({"done": True})


def test_a_later_view_gets_everything_and_views_are_kept_apart(feed):
    w = RunWidget.from_live(feed)
    rec = Recorder(w)
    w._on_msg(w, {"cmd": "connect", "view": "a"}, [])
    feed.push(_chunk(0.0))
    w._on_msg(w, {"cmd": "connect", "view": "b"}, [])
    assert rec.kinds("b") == ["live", "frames"]  # the past, once
    w._on_msg(w, {"cmd": "disconnect", "view": "a"}, [])
    feed.push(_chunk(2.0))
    # (a: the header, the header the first chunk brings — what it records —, that chunk)
    assert rec.kinds("a") == ["live", "live", "frames"]  # nothing after it left
    assert rec.kinds("b") == ["live", "frames", "frames"]


def test_the_page_pauses_and_resumes_the_run(feed):
    w = RunWidget.from_live(feed)
    rec = Recorder(w)
    w._on_msg(w, {"cmd": "connect", "view": "a"}, [])
    w._on_msg(w, {"cmd": "live", "view": "a", "text": json.dumps({"cmd": "pause"})}, [])
    assert feed.paused
    assert rec.kinds("a")[-1] == json.dumps({"paused": True, "done": False})
    w._on_msg(w, {"cmd": "live", "view": "a", "text": json.dumps({"cmd": "resume"})}, [])
    assert not feed.paused
    w._on_msg(w, {"cmd": "live", "view": "a", "text": json.dumps({"cmd": "pause"})}, [])
    w._on_msg(w, {"cmd": "disconnect", "view": "a"}, [])
    assert not feed.paused  # the last page leaving a paused run resumes it


def test_from_live_waits_for_a_run_to_start(feed):
    class Pending:
        feed = None

    with pytest.raises(TimeoutError, match="no live feed"):
        RunWidget.from_live(Pending(), wait=0.1)
    Pending.feed = feed
    assert RunWidget.from_live(Pending()).page

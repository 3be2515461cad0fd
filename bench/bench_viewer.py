"""Frames per second of the browser viewer on a large run, measured in headless Chromium.

Writes a synthetic run (N devices doing a smooth random walk, T samples, one numeric and one
boolean output, two metrics) as a real run folder, builds its bundle, opens it in Debian's
Chromium (driven by Playwright) both served and as the offline HTML file, plays it and reads
the page's own counters (draws per second while playing, mean draw time). Also takes the
screenshots of docs/viewer.md when given ``--screenshots DIR`` (from a small v-shape run).

Usage::

    nice python bench/bench_viewer.py [--devices 10000] [--samples 1000] [--seconds 3]
        [--screenshots docs/img]

Prints one table; ``--json FILE`` also writes the numbers.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def synthetic_run(folder: Path, n: int, t: int, seed: int = 0) -> Path:
    """A run folder of N devices × T samples (one replica), written like a real run."""
    from macroswarm.sim import SimulationResult

    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    start = np.stack(np.divmod(np.arange(n), side), -1).astype(float) * 10.0
    heading = np.cumsum(rng.normal(0, 0.15, (t, n)), axis=0) + rng.uniform(0, 6.3, n)
    step = np.stack([np.cos(heading), np.sin(heading)], -1)  # (T, N, 2), 1 m per sample
    xy = start[None] + np.cumsum(step, axis=0)
    pos = np.zeros((t, 1, n, 3))
    pos[..., :2] = xy[:, None]
    centre = xy.mean(axis=1, keepdims=True)
    far = (np.linalg.norm(xy - centre, axis=-1) > side * 4.0)[:, None]
    times = np.arange(1, t + 1, dtype=float)
    config = {
        "program": "bench.synthetic",
        "replicas": 1,
        "devices": n,
        "seeds": [seed],
        "radius": [15.0],
        "dt": 1.0,
        "duration": float(t),
        "environment": None,
        "sensors": {},
        "recording": {
            "every": 1.0,
            "every_ticks": 1,
            "samples": t,
            "outputs": {
                "turn": {"shape": [], "dtype": "float64"},
                "far": {"shape": [], "dtype": "bool"},
            },
            "metrics": ["spread", "far_fraction"],
        },
    }
    spread = np.linalg.norm(xy - centre, axis=-1).mean(axis=1)[:, None]
    result = SimulationResult(
        times=times,
        metrics={"spread": spread, "far_fraction": far.mean(axis=-1)},
        config=config,
        initial_positions=np.concatenate([start, np.zeros((n, 1))], -1)[None],
        _positions=pos,
        _alive=np.ones((t, 1, n), bool),
        _outputs={"turn": np.gradient(heading, axis=0)[:, None], "far": far},
    )
    result.save(folder)
    return folder


RAF_RATE = """() => new Promise((done) => {
  let k = 0; const t0 = performance.now();
  const f = (now) => {
    k++;
    if (now - t0 < 1000) requestAnimationFrame(f); else done(k / ((now - t0) / 1000));
  };
  requestAnimationFrame(f);
})"""
"""The page's animation-frame rate with nothing to draw: the ceiling of any frame rate."""


def _wait(page, expr: str, timeout: float = 120.0) -> None:
    end = time.monotonic() + timeout
    while not page.evaluate(expr):
        if time.monotonic() > end:
            raise TimeoutError(expr)
        time.sleep(0.05)


def _play(page, seconds: float, setup: str = "") -> dict:
    # fast enough that every animation frame shows a new sample, slow enough not to reach the end
    speed = min(240.0, 0.9 * (page.evaluate("msv.frames()") - 1) / seconds)
    page.evaluate(f"msv.setFrame(0); {setup} msv.setSpeed({speed}); msv.play()")
    s0 = page.evaluate("msv.stats()")
    t0 = time.perf_counter()
    time.sleep(seconds)
    st = page.evaluate("msv.stats()")
    el = time.perf_counter() - t0
    page.evaluate("msv.pause()")
    draws = st["draws"] - s0["draws"]
    return {"fps": draws / el, "draw_ms": (st["drawMs"] - s0["drawMs"]) / max(draws, 1)}


def measure(folder: Path, seconds: float) -> dict:
    from playwright.sync_api import sync_playwright

    from macroswarm.viz.viewer import ViewerServer, describe_run, run_bundle, write_html

    out: dict = {}
    t0 = time.perf_counter()
    info = describe_run(folder)
    bundle = run_bundle(info)
    out["bundle_s"] = time.perf_counter() - t0
    out["bundle_mb"] = len(bundle) / 2**20
    html = folder / "view.html"
    write_html(html, bundle, info.title)
    out["html_mb"] = html.stat().st_size / 2**20
    with (
        sync_playwright() as p,
        tempfile.TemporaryDirectory() as profile,
        ViewerServer(bundle=bundle, port=0) as server,
    ):
        ctx = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, headless=True, args=ARGS,
            viewport={"width": 1280, "height": 860}, device_scale_factor=1,
        )  # fmt: skip
        for mode, url in (("served", server.url), ("file", html.as_uri())):
            page = ctx.new_page()
            t0 = time.perf_counter()
            page.goto(url, timeout=180000)
            _wait(page, "window.msv && window.msv.ready")
            out[f"{mode}_load_s"] = time.perf_counter() - t0
            out[f"{mode}_timings_ms"] = page.evaluate("msv.timings()")
            if mode == "served":
                out["raf_hz"] = page.evaluate(RAF_RATE)
                out["devices"] = page.evaluate("msv.devices()")
                out["frames"] = page.evaluate("msv.frames()")
                out["play"] = _play(page, seconds)
                out["play_colour"] = _play(page, seconds, "msv.colourBy('turn');")
                tr = "document.getElementById('trails').checked = true;"
                out["play_trails"] = _play(page, seconds, tr)
                off = "document.getElementById('trails').checked = false;"
                ln = off + "document.getElementById('links').checked = true;"
                out["play_links"] = _play(page, seconds, ln)
                out["links"] = page.evaluate("msv.stats().links")
            page.close()
        ctx.close()
    return out


def screenshots(target: Path) -> None:
    """The pictures of docs/viewer.md, from short runs of v-shape and obstacle-avoidance."""
    from playwright.sync_api import sync_playwright

    from macroswarm.cli import main
    from macroswarm.viz.viewer import describe_run, run_bundle, write_html

    target.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as p:
        runs = {
            "vshape": ["v-shape", "--duration", "300", "--set", "leader_speed=1"],
            "obstacles": ["obstacle-avoidance", "--duration", "200"],
        }
        ctx = p.chromium.launch_persistent_context(
            str(Path(tmp) / "profile"), executable_path=CHROMIUM, headless=True, args=ARGS,
            viewport={"width": 1100, "height": 720}, device_scale_factor=1,
        )  # fmt: skip
        for name, argv in runs.items():
            folder = Path(tmp) / name
            assert main(["run", *argv[:1], "--out", str(folder), *argv[1:]]) == 0
            info = describe_run(folder)
            html = Path(tmp) / f"{name}.html"
            write_html(html, run_bundle(info), info.title)
            page = ctx.new_page()
            page.goto(html.as_uri())
            _wait(page, "window.msv && window.msv.ready")
            if name == "vshape":
                page.evaluate("msv.colourBy('|offset|')")
                page.evaluate("document.getElementById('trails').checked = true;")
                page.evaluate("document.getElementById('links').checked = true;")
            else:
                page.evaluate("document.getElementById('trails').checked = true;")
                page.fill("#trail-length", "200")
            page.evaluate(f"msv.setFrame({info.samples * 2 // 3})")
            page.screenshot(path=str(target / f"viewer-{name}.png"))
            page.close()
        ctx.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--devices", type=int, default=10_000)
    ap.add_argument("--samples", type=int, default=1_000)
    ap.add_argument("--seconds", type=float, default=3.0, help="play time per measurement")
    ap.add_argument("--json", default=None, help="also write the numbers here")
    ap.add_argument("--screenshots", default=None, metavar="DIR", help="write docs pictures")
    a = ap.parse_args(argv)
    if a.screenshots:
        screenshots(Path(a.screenshots))
        print(f"screenshots in {a.screenshots}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        folder = synthetic_run(Path(tmp) / "run", a.devices, a.samples)
        write_s = time.perf_counter() - t0
        r = measure(folder, a.seconds)
    r["write_run_s"] = write_s
    print(f"viewer, {a.devices} devices x {a.samples} samples (headless Chromium, no GPU)")
    print(f"  run folder written in {write_s:.1f} s; bundle {r['bundle_mb']:.0f} MB in "
          f"{r['bundle_s']:.1f} s; HTML file {r['html_mb']:.0f} MB")  # fmt: skip
    print(f"  animation frames offered by the browser: {r['raf_hz']:.0f} /s (the ceiling)")
    print(f"  page ready: served {r['served_load_s']:.1f} s, from file {r['file_load_s']:.1f} s")
    for key, what in (
        ("play", "play, colour by id"),
        ("play_colour", "play, colour by a numeric output"),
        ("play_trails", "play, trails on"),
        ("play_links", f"play, links on ({r['links']} links)"),
    ):
        fps, ms = r[key]["fps"], r[key]["draw_ms"]
        print(f"  {what:<40} {fps:5.1f} fps (a frame drawn in {ms:.1f} ms)")
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

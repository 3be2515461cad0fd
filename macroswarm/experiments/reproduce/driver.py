"""Run a paper's registered experiments into one folder, draw the figures, write ``report.md``.

Layout of ``OUT``::

    OUT/reproduce.json      which reproduction this is (paper, preset, subset): a resume must match
    OUT/<study>/            one sweep dataset per study (see ``sweeps.dataset``), resumable
    OUT/figures/            the figures (PNG + SVG), named by study and kind
    OUT/report.md           one row per claim (see :mod:`.report`), then the attributions
    OUT/report.json         per claim: id, paper, metric, cells, per-seed values, verdict, why
    OUT/tables/             the per-cell CSV tables behind the rows (study-metric.csv)
    OUT/side-by-side.md     both presets' verdicts, when a sibling folder holds the other one

Every study is a sweep (:func:`~macroswarm.experiments.sweeps.sweep.run_sweep`), so running
the same command again skips what is done: an interrupted reproduction resumes where it
stopped.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

from ... import __version__
from ...files import atomic, symlink_loop
from ..sweeps.batching import MAX_REPLICAS
from ..sweeps.grid import ExperimentError
from .lmcs2025.studies import PAPER, Study, studies
from .report import is_report, write_report
from .report_data import Evidence

PAPERS: dict[str, Callable[..., list[Study]]] = {PAPER: studies}
"""The registered papers: name → ``studies(preset, subset, backend)``."""

MARKER = "reproduce.json"
THREADS = 2
"""Batches at once on JAX (overlapping one's compilation with another's run); the command
runs each in a worker process pinned to a core of its own."""
REPLICAS = 64
"""Replicas per batch at most on JAX (on numpy:
:data:`~macroswarm.experiments.sweeps.batching.MAX_REPLICAS`). A batch's ``(B, N, K)``
neighbour arrays then stay near a core's L2 cache (2 MiB here): measured per device-round
after compilation, the paper's V (N = 49, K = 33) costs 1.1 µs at B = 64 and
2.1 µs at B = 368, the rescue (N = 55, K = 50) 4-6 µs at B = 32-64 and 10 µs at B = 448
(``bench/results/reproduce-paper-full.md``); the batches of one planned group and size run one
compiled program (``batching._share_compiled``)."""
FIRST = ("rescue", "sizes")
"""Families whose batches start first: the longest compilations (measured on ``--quick``: the
rescue ~100 s, the 9×9 formations ~30-45 s, the rest ≤ 35 s), so that threads end together."""


def _check_out(out: Path, meta: dict[str, Any]) -> None:
    """Refuse an ``OUT`` holding something else or another reproduction (nothing is touched)."""
    loop = symlink_loop(out)
    if loop is not None:
        raise ExperimentError(
            f"--out {out}: {loop} is a symbolic link loop (it points back to itself); remove "
            "the link or choose another --out"
        )
    if (out.exists() or out.is_symlink()) and not out.is_dir():
        raise ExperimentError(
            f"--out {out} exists and is not a folder; give a new or empty folder (or the "
            "folder of this reproduction, to resume it)"
        )
    marker = out / MARKER
    if marker.exists():
        try:
            old = json.loads(marker.read_text())
        except (OSError, ValueError) as e:
            raise ExperimentError(
                f"{marker}: unreadable ({e}); remove it or use another --out"
            ) from None
        for k in ("paper", "preset", "subset"):
            if old.get(k) != meta[k]:
                raise ExperimentError(
                    f"--out {out} holds the reproduction paper={old.get('paper')} "
                    f"preset={old.get('preset')} subset={old.get('subset')}; this is "
                    f"paper={meta['paper']} preset={meta['preset']} subset={meta['subset']}. "
                    "Resume it with the same options or use another --out (no mixing of "
                    "--quick/--tiny with a full run)"
                )
    elif out.exists() and any(out.iterdir()):
        raise ExperimentError(
            f"--out {out} is not empty and holds no reproduction ({MARKER} missing): "
            "give a new or empty folder"
        )


class _Shared:
    """A runner shared by several sweeps: their ``close()`` leaves it open."""

    def __init__(self, runner: Any) -> None:
        object.__setattr__(self, "_runner", runner)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._runner, name)

    def __setattr__(self, name: str, value: Any) -> None:
        setattr(self._runner, name, value)

    def close(self) -> None:
        """Keep the runner (closed by the reproduction at the end)."""


def context_of(sts: list[Study]) -> dict[str, Any]:
    """Study name → the settings its claims need."""
    return {s.name: {"shape_key": s.shape_key, **s.settings} for s in sts}


def reproduce(
    paper: str = PAPER,
    preset: str = "paper",
    subset: str = "full",
    out: str | Path = "runs/reproduce",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    threads: int | None = None,
    processes: bool = False,
    backend: str = "jax",
    progress: TextIO | None = None,
    figures: bool = True,
    max_replicas: int | None = None,
    run: bool = True,
) -> dict[str, Any]:
    """Run every study of ``paper`` under ``preset`` / ``subset`` into ``out`` (resuming).

    The studies are planned together (cells of the same structure share batches, hence JAX
    compilations; see :func:`~macroswarm.experiments.sweeps.sweep.run_sweeps`). Without
    ``workers`` / ``scheduler`` the batches run in this process, ``threads`` at a time
    (default: :data:`THREADS` on JAX, whose compilations are single-threaded, 1 on numpy), in
    threads of this process, or with ``processes`` (on JAX with 2+ threads; what
    ``macroswarm reproduce`` does) each in a worker process of its own pinned to a core
    (:class:`~macroswarm.experiments.sweeps.runners.LocalRunner`; a script that calls this
    with ``processes=True`` needs the usual ``if __name__ == "__main__":`` guard, as the
    spawned workers import it). ``max_replicas``: replicas per batch at most (default
    :data:`REPLICAS` on JAX, :data:`~macroswarm.experiments.sweeps.batching.MAX_REPLICAS` on
    numpy). ``run=False`` runs nothing: the figures and the report of the cells finished so
    far in an existing ``out`` (a run still going, or interrupted), the report's header
    marking it partial with what is missing.

    Returns:
        A summary: ``out``, ``studies`` (name → the sweep's summary), ``failed`` (study →
        cell → error), ``figures`` (stem → file), ``findings`` (claim id → verdict),
        ``wall_s``, ``report``.
    Raises:
        ExperimentError: unknown paper, preset or subset, an ``out`` of something else.
    """
    from ..sweeps.runners import DaskRunner, LocalRunner
    from ..sweeps.sweep import SweepJob, run_sweeps

    t0 = time.perf_counter()
    if paper not in PAPERS:
        raise ExperimentError(f"unknown paper {paper!r}; registered: {', '.join(PAPERS)}")
    sts = PAPERS[paper](preset, subset, backend)
    if not run:
        return _report_only(paper, preset, subset, Path(out), sts, figures, t0)
    on_jax = any(s.experiment.backend == "jax" for s in sts)
    if max_replicas is None:
        max_replicas = REPLICAS if on_jax else MAX_REPLICAS
    if max_replicas < 1:
        raise ExperimentError(f"max_replicas = {max_replicas}: must be >= 1")
    if on_jax:  # before JAX creates its backend: the flags are read then
        from ...engine.jax_cache import use_fast_compile

        use_fast_compile()
    local = None
    if workers is None and scheduler is None:  # (built first: it refuses a bad thread count
        if threads is None:  # before anything is written; it holds nothing until it runs)
            threads = min(THREADS, os.cpu_count() or 1) if on_jax else 1
        local = LocalRunner(threads=threads, processes=processes and on_jax and threads > 1)
    out = Path(out)
    meta = {"paper": paper, "preset": preset, "subset": subset, "format": 1}
    _check_out(out, meta)
    out.mkdir(parents=True, exist_ok=True)
    if not (out / MARKER).exists():
        with atomic(out / MARKER) as tmp:
            Path(tmp).write_text(json.dumps(meta, indent=1))
    if local is None:
        runner: Any = DaskRunner(workers=workers, scheduler=scheduler)
    else:
        if on_jax:  # once, here, rather than racing in the batches' threads
            from ...engine.jax_cache import use_jax_cache

            use_jax_cache()
        runner = local
    if progress is not None:
        progress.write(f"[{paper} {preset} {subset}] {', '.join(s.name for s in sts)}\n")
    try:
        # planned together: studies of the same structure (a shape's D × P grid and its
        # failure study) share batches, hence compilations
        rank = {f: i for i, f in enumerate(FIRST)}
        order = sorted(sts, key=lambda s: rank.get(s.family, len(FIRST)))  # heavy ones first
        jobs = [SweepJob(s.experiment, out / s.name, s.capacity) for s in order]
        done = run_sweeps(
            jobs, runner=_Shared(runner), progress=progress, max_replicas=max_replicas
        )
    finally:
        runner.close()
    by_name = {s.name: d for s, d in zip(order, done, strict=True)}
    summaries: dict[str, Any] = {s.name: by_name[s.name] for s in sts}
    run_s = time.perf_counter() - t0
    # elapsed, not the studies' walls summed (studies overlap when batches run at once)
    wall = (
        f"{run_s:.0f} s elapsed this run "
        f"({sum(s['skipped'] for s in summaries.values())} cells done before)"
    )
    return _finish(paper, preset, subset, out, sts, figures, summaries, wall, {}, t0, run_s)


def _report_only(
    paper: str, preset: str, subset: str, out: Path, sts: list[Study], figures: bool, t0: float
) -> dict[str, Any]:
    """``reproduce(run=False)``: the figures and the report of what ``out`` holds so far."""
    from ..sweeps.dataset import Dataset

    meta = {"paper": paper, "preset": preset, "subset": subset, "format": 1}
    if not (out / MARKER).exists():
        raise ExperimentError(
            f"--out {out} holds no reproduction ({MARKER} missing): nothing to report; run it"
        )
    _check_out(out, meta)
    summaries: dict[str, Any] = {}
    missing = []
    for s in sts:
        keys = {c.key for c in s.experiment.cells()}
        folder = out / s.name
        done = set(Dataset(folder).done_cells()) & keys if folder.is_dir() else set()
        n = len(done)
        summaries[s.name] = {"cells": len(keys), "done": n, "skipped": n, "failed": {}}
        if n < len(keys):
            missing.append(f"{s.name} {n}/{len(keys)}")
    n_done = sum(v["done"] for v in summaries.values())
    n_all = sum(v["cells"] for v in summaries.values())
    wall = "— (a report of the finished cells; nothing was run)"
    extra = {}
    if missing:
        extra["partial"] = (
            f"**{n_done} of {n_all} cells finished**; the rows that read an unfinished study's "
            f"missing cells are `not testable` — unfinished: {', '.join(missing)}"
        )
    return _finish(paper, preset, subset, out, sts, figures, summaries, wall, extra, t0, 0.0)


def _finish(
    paper: str,
    preset: str,
    subset: str,
    out: Path,
    sts: list[Study],
    figures: bool,
    summaries: dict[str, Any],
    wall: str,
    extra: dict[str, str],
    t0: float,
    run_s: float,
) -> dict[str, Any]:
    """The figures, ``report.md`` (its header with the simulation wall time ``wall`` and the
    ``extra`` lines), the side-by-side table, and the summary :func:`reproduce` returns."""
    files: dict[str, str] = {}
    if figures:
        from .lmcs2025.figures import draw_all

        files = draw_all(out, sts)
    ev = Evidence.from_folder(out, [s.name for s in sts])
    header = _header(paper, preset, subset, sts)
    header["simulation wall time"] = wall
    header.update(extra)
    rel = {k: str(Path(v).relative_to(out)) for k, v in files.items()}
    findings = write_report(out / "report.md", ev, context_of(sts), header, rel)
    _side_by_side(out, preset)
    return {
        "out": str(out),
        "studies": summaries,
        "failed": {k: v["failed"] for k, v in summaries.items() if v["failed"]},
        "figures": files,
        "findings": {c.id: f.verdict for c, f in findings},
        "report": str(out / "report.md"),
        "wall_s": round(time.perf_counter() - t0, 3),
        "run_s": round(run_s, 3),
    }


def _header(paper: str, preset: str, subset: str, sts: list[Study]) -> dict[str, Any]:
    """The report's header: title, command, studies, version (the caller adds the wall
    time)."""
    seeds = sorted({s.experiment.seeds for s in sts})
    durations = ", ".join(f"{d:g}" for d in sorted({s.experiment.duration for s in sts}))
    return {
        "title": f"preset `{preset}`, subset `{subset}`",
        "command": f"`macroswarm reproduce {paper} --preset {preset}"
        + ("" if subset == "full" else f" --{subset}")
        + "`",
        "studies": f"{len(sts)} ({sum(len(s.experiment.cells()) for s in sts)} cells; seeds "
        f"per cell {', '.join(map(str, seeds))}; durations {durations} s"
        f"; backend {sts[0].experiment.backend})",
        "macroswarm": __version__,
    }


def _side_by_side(out: Path, preset: str) -> Path | None:
    """When a sibling folder holds the other preset's reproduction (the folder's name with
    ``paper`` and ``artifact`` swapped, e.g. ``runs/lmcs2025-paper-quick`` and
    ``runs/lmcs2025-artifact-quick``), write ``OUT/side-by-side.md``: both presets' verdicts."""
    from .report import side_by_side

    other = "artifact" if preset == "paper" else "paper"
    if preset not in out.name:
        return None
    sib = out.with_name(out.name.replace(preset, other))
    if not (sib / "report.json").exists() or not (out / "report.json").exists():
        return None
    pair = (out, sib) if preset == "paper" else (sib, out)
    target = out / "side-by-side.md"
    with atomic(target) as tmp:
        Path(tmp).write_text(side_by_side(*pair))
    return target


def check_publish(doc: str | Path, img_dir: str | Path, *, force: bool = False) -> None:
    """Refuse a ``--publish`` target that cannot be written or must not be replaced.

    ``doc`` may be replaced only when it is a report this command wrote
    (:func:`~.report.is_report`) or with ``force``; its folder must exist, ``img_dir`` must be
    a folder or not exist yet.

    Raises:
        ExperimentError: what is wrong, and what would do.
    """
    doc, img_dir = Path(doc).expanduser(), Path(img_dir).expanduser()
    if doc.is_dir():
        raise ExperimentError(
            f"--publish {doc} is a folder; give a file name such as {doc / 'reproduction.md'}"
        )
    if not doc.parent.is_dir():
        raise ExperimentError(f"--publish {doc}: folder {doc.parent} does not exist; create it")
    if doc.exists() and not force:
        try:
            ours = is_report(doc.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError):
            ours = False
        if not ours:
            raise ExperimentError(
                f"--publish {doc} exists and is not a report written by macroswarm reproduce; "
                "give another file, or add --force to replace it"
            )
    if img_dir.exists() and not img_dir.is_dir():
        raise ExperimentError(f"--img-dir {img_dir} exists and is not a folder; give a folder")


def publish(
    out: str | Path, doc: str | Path, img_dir: str | Path, prefix: str, *, force: bool = False
) -> list[str]:
    """Copy ``OUT/report.md`` to ``doc`` and its PNG figures to ``img_dir/prefix-*.png``,
    the links rewritten relative to ``doc``; returns the files written.

    ``doc`` is checked first (:func:`check_publish`): an existing file that is not an earlier
    report is replaced only with ``force``.
    """
    check_publish(doc, img_dir, force=force)
    out, doc, img_dir = Path(out), Path(doc).expanduser(), Path(img_dir).expanduser()
    text = (out / "report.md").read_text()
    img_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for png in sorted((out / "figures").glob("*.png")):
        target = img_dir / f"{prefix}-{png.name}"
        shutil.copyfile(png, target)
        written.append(str(target))
        rel = os.path.relpath(target, doc.parent)
        text = text.replace(f"(figures/{png.name})", f"({rel})")
    with atomic(doc) as tmp:
        Path(tmp).write_text(text)
    return [str(doc), *written]


__all__ = ["PAPERS", "THREADS", "check_publish", "context_of", "publish", "reproduce"]

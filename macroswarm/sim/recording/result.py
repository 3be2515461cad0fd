"""The result of a run: its arrays, configuration and outcome, and its folder on disk.

A :class:`SimulationResult` holds the sample times, the metrics, the resolved configuration,
the outcome and the samples (in memory, or read lazily from the folder of a streamed run).
:meth:`SimulationResult.save` writes a whole folder atomically and refuses to mix two runs;
:meth:`SimulationResult.load` reads one back and names the file in every error. The files are
described in :mod:`.recording`.
"""

from __future__ import annotations

import html
import json
import os
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ...files import atomic, write_json
from .metric_file import FILE as METRICS_FILE
from .metric_file import MetricsFile, last_values, metric_columns
from .recorder import Samples, columns_of, sample_columns


def _duration(result: SimulationResult) -> float:
    """The simulated seconds of a run: its configuration's ``duration``, else its last sample
    time (0 without samples)."""
    d = result.config.get("duration")
    if isinstance(d, int | float) and not isinstance(d, bool):
        return float(d)
    return float(result.times[-1]) if len(result.times) else 0.0


class ResultError(ValueError):
    """A result folder cannot be read (missing, truncated or inconsistent files)."""


@dataclass
class SimulationResult:
    """What :meth:`Simulation.run` returns.

    Attributes:
        times: ``(T,)`` sample times, s (the first is ``record_every``).
        metrics: name → ``(T, B)``: a dict of arrays, or for a streamed or loaded run a
            :class:`~.metric_file.MetricsFile` that reads each metric from the folder's
            ``metrics.parquet`` on first access (``MetricsFile.last()``: the final values only).
        config: the fully resolved configuration (JSON-able): what the run was asked to do.
        initial_positions: ``(B, N, 3)`` positions at time 0, m.
        outcome: what the run came to (JSON-able): ``stats`` and the neighbour capacity it
            grew to (``neighbours``).
        folder: where the run was streamed to or loaded from (None for an in-memory run).
        samples: the samples in memory (None: read from ``folder`` on first access).

    ``positions`` ``(T, B, N, 3)``, ``alive`` ``(T, B, N)`` and ``outputs[name]``
    ``(T, B, N, ...)`` are arrays; for a streamed run they are read from the folder's Parquet
    file on first access.
    """

    times: np.ndarray
    metrics: Mapping[str, np.ndarray]
    config: dict[str, Any]
    initial_positions: np.ndarray
    outcome: dict[str, Any] = field(default_factory=dict)
    folder: Path | None = None
    samples: Samples | None = None

    @property
    def stats(self) -> dict[str, Any]:
        """Counters of the run: ``sent`` / ``delivered`` messages per replica, ``rounds`` per
        replica, ``nonfinite_velocities`` per replica, capacity re-allocations, wall time."""
        return self.outcome.get("stats", {})

    # lazily loaded arrays -------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        return self._ensure().positions

    @property
    def alive(self) -> np.ndarray:
        return self._ensure().alive

    @property
    def outputs(self) -> dict[str, np.ndarray]:
        return self._ensure().outputs

    @property
    def shape(self) -> tuple[int, int]:
        """``(B, N)``."""
        return tuple(self.initial_positions.shape[:2])  # type: ignore[return-value]

    def _shapes(self) -> dict[str, tuple[int, ...]]:
        rec = self.config.get("recording", {}).get("outputs", {})
        return {k: tuple(v["shape"]) for k, v in rec.items()}

    def _dtypes(self) -> dict[str, str]:
        rec = self.config.get("recording", {}).get("outputs", {})
        return {k: v["dtype"] for k, v in rec.items()}

    def _ensure(self) -> Samples:
        if self.samples is not None:
            return self.samples
        if self.folder is None:
            raise ValueError("this result holds no samples")
        self.samples = _read_samples(
            Path(self.folder) / "samples.parquet", len(self.times), self.shape, self._shapes(),
            self._dtypes(),
        )  # fmt: skip
        return self.samples

    # files --------------------------------------------------------------------------------
    def write_files(self, folder: str | Path) -> None:
        """Write the result's files into ``folder``, an existing folder the caller owns (e.g.
        a staging folder that is renamed into place later): no atomicity of its own, and
        files of the same names are replaced. :meth:`save` is the safe way for a user."""
        folder = Path(folder)
        source = None if self.folder is None else Path(self.folder).absolute()
        if source is not None:
            shutil.copyfile(source / "samples.parquet", folder / "samples.parquet")
        else:
            chunk = {
                "times": self.times,
                "positions": self.positions,
                "alive": self.alive,
                "outputs": self.outputs,
            }
            _write_table(folder / "samples.parquet", sample_columns(chunk, self._shapes()))
        write_side_files(folder, self)

    def save(self, folder: str | Path, *, overwrite: bool = False) -> Path:
        """Write the configuration, outcome, samples, metrics and initial positions to
        ``folder``.

        The files are written into a staging folder next to ``folder`` and renamed into place
        when complete: ``folder`` holds one whole result or is left as it was.

        Args:
            folder: the result folder; it must not exist or be empty, unless ``overwrite``.
            overwrite: replace an existing result folder (atomically).
        Returns:
            The folder.
        """
        target = Path(folder).expanduser().absolute()
        if target.exists() and not target.is_dir():
            raise ValueError(f"cannot save to {str(target)!r}: it exists and is not a folder")
        busy = target.is_dir() and any(target.iterdir())
        if busy and not overwrite:
            raise ValueError(
                f"cannot save to {str(target)!r}: the folder is not empty (it would mix two "
                "runs); choose an empty or new folder, or pass overwrite=True to replace it"
            )
        source = None if self.folder is None else Path(self.folder).absolute()
        if source is not None and source == target:
            raise ValueError(f"this result is already in {str(target)!r}")
        target.parent.mkdir(parents=True, exist_ok=True)
        if not os.access(target.parent, os.W_OK):
            raise ValueError(f"cannot write to {str(target.parent)!r}")
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
        try:
            self.write_files(tmp)
            if target.is_dir() and busy:
                old = Path(tempfile.mkdtemp(prefix=f".{target.name}.old.", dir=target.parent))
                os.replace(target, old / "x")
                os.replace(tmp, target)
                shutil.rmtree(old, ignore_errors=True)
            else:
                if target.is_dir():
                    target.rmdir()
                os.replace(tmp, target)
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
        return target

    # Jupyter ------------------------------------------------------------------------------
    def _repr_html_(self) -> str:
        """What Jupyter shows for the result: a plain summary table (:meth:`summary_html`: N,
        B, samples, duration, the final metrics, the outputs, the folder). Where
        ``macroswarm.viz.notebook`` was imported, the viz layer has plugged in a richer one as
        the class's ``html_renderer`` (the same facts and the trajectories of replica 0,
        ``macroswarm.viz.notebook.result_html``; sim imports no layer above it), shown
        instead."""
        render = getattr(type(self), "html_renderer", None)
        return self.summary_html() if render is None else render(self)

    def summary_html(self) -> str:
        """An HTML table of the result's facts (text escaped): devices N, replicas B, samples,
        duration (s), every metric's final value (mean over the replicas), the recorded
        outputs and the folder. Reads no samples (a streamed metric: its last row group)."""
        b, n = self.shape
        rows: list[tuple[str, str]] = [
            ("devices N", str(n)),
            ("replicas B", str(b)),
            ("samples", str(len(self.times))),
            ("duration", f"{_duration(self):g} s"),
        ]
        try:
            finals = last_values(self.metrics)
        except Exception as e:  # a summary never raises: say what could not be read
            finals = {}
            rows.append(("metrics", f"unreadable ({type(e).__name__}: {e})"))
        for name, v in finals.items():
            a = np.asarray(v, dtype=float).reshape(-1)
            shown = f"{float(np.nanmean(a)):.6g}" if a.size and np.isfinite(a).any() else "-"
            rows.append((f"metric {name}", shown + (f" (mean of {a.size})" if a.size > 1 else "")))
        outputs = sorted(self._shapes())
        if outputs:
            rows.append(("outputs", ", ".join(outputs)))
        if self.folder is not None:
            rows.append(("folder", str(self.folder)))
        body = "".join(
            f"<tr><th>{html.escape(k)}</th><td>{html.escape(v)}</td></tr>" for k, v in rows
        )
        return f'<table class="macroswarm-result">{body}</table>'

    def show(self, **kwargs: Any) -> Any:
        """The run in the browser viewer, inline in Jupyter, with the controls of
        ``macroswarm view`` (``macroswarm.viz.notebook.RunWidget.from_result``).

        Args:
            **kwargs: ``colour`` (a recorded output's name to colour the devices by) and
                ``max_bytes`` (the embedded data's budget; a longer run is decimated in time).

        Raises:
            RuntimeError: ``macroswarm.viz.notebook`` (which plugs itself in as the class's
                ``widget_factory``) has not been imported.
        """
        factory = getattr(type(self), "widget_factory", None)
        if factory is None:
            raise RuntimeError(
                "result.show() needs the notebook viewer: import macroswarm.viz.notebook "
                "first (it needs anywidget: pip install anywidget)"
            )
        return factory(self, **kwargs)

    @classmethod
    def load(cls, folder: str | Path) -> SimulationResult:
        """Read back a result folder written by :meth:`save` or a streamed run.

        Raises:
            ResultError: a file is missing, truncated, corrupt or does not match the
                configuration (the message names the file).
        """
        folder = Path(folder)
        if not folder.is_dir():
            raise ResultError(f"{str(folder)!r} is not a folder: not a simulation result")
        config = _read_json(folder / "config.json", required=True)
        outcome = _read_json(folder / "outcome.json", required=False)
        if "stats" in config and not outcome:  # a folder written before outcome.json
            outcome = {"stats": config.pop("stats")}
        try:
            b, n = int(config["replicas"]), int(config["devices"])
            rec = config["recording"]
            times = (np.arange(1, int(rec["samples"]) + 1) * rec["every_ticks"]) * config["dt"]
        except (KeyError, TypeError, ValueError) as e:
            raise ResultError(
                f"{str(folder / 'config.json')!r} is not a simulation configuration "
                f"(missing or bad {e})"
            ) from None
        samples = folder / "samples.parquet"
        if not samples.is_file():
            raise ResultError(f"{str(samples)!r} is missing: the result folder is incomplete")
        meta = _parquet_meta(samples)
        if meta.num_rows != len(times) * b * n:
            raise ResultError(
                f"{str(samples)!r} holds {meta.num_rows} rows but config.json describes "
                f"{len(times)} samples × {b} replicas × {n} devices = {len(times) * b * n}: "
                "the files do not belong together"
            )
        init = _read_parquet(folder / "initial.parquet")
        try:
            ini = np.stack([init.column(c).to_numpy() for c in "xyz"], axis=-1).reshape(b, n, 3)
        except (KeyError, ValueError) as e:
            raise ResultError(
                f"{str(folder / 'initial.parquet')!r} does not match config.json ({e})"
            ) from None
        mpath = folder / METRICS_FILE
        if not mpath.is_file():
            raise ResultError(f"{str(mpath)!r} is missing: the result folder is incomplete")
        mmeta = _parquet_meta(mpath)
        if mmeta.num_rows != len(times) * b:
            raise ResultError(
                f"{str(mpath)!r} holds {mmeta.num_rows} rows but config.json describes "
                f"{len(times)} samples × {b} replicas = {len(times) * b}: "
                "the files do not belong together"
            )
        names = [c for c in mmeta.schema.names if c not in ("time", "replica")]
        metrics = MetricsFile(mpath, len(times), b, names)
        return cls(times, metrics, config, ini, outcome, folder)


def _write_table(path: Path, cols: dict[str, np.ndarray]) -> None:
    """Write the columns ``cols`` as one Parquet table at ``path`` (atomically)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    with atomic(path) as tmp:
        pq.write_table(pa.table({k: np.ascontiguousarray(v) for k, v in cols.items()}), tmp)


def _read_json(path: Path, *, required: bool) -> dict[str, Any]:
    if not path.is_file():
        if required:
            raise ResultError(f"{str(path)!r} is missing: not a simulation result folder")
        return {}
    try:
        text = path.read_text(encoding="utf-8")
        out = json.loads(text)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        what = "empty" if path.stat().st_size == 0 else f"not valid JSON ({e})"
        raise ResultError(f"{str(path)!r} is {what}: the file is truncated or corrupt") from None
    if not isinstance(out, dict):
        raise ResultError(f"{str(path)!r} holds {type(out).__name__}, expected a JSON object")
    return out


def _parquet_meta(path: Path) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(path).metadata
    except (OSError, pa.ArrowException) as e:
        raise ResultError(f"{str(path)!r} is not a readable Parquet file: {e}") from None


def _read_parquet(path: Path, columns: list[str] | None = None) -> Any:
    import pyarrow as pa
    import pyarrow.parquet as pq

    if not path.is_file():
        raise ResultError(f"{str(path)!r} is missing: the result folder is incomplete")
    try:
        return pq.read_table(path, columns=columns)
    except (OSError, pa.ArrowException) as e:
        raise ResultError(f"{str(path)!r} is corrupt or truncated: {e}") from None


def _read_samples(
    path: Path,
    t: int,
    shape: tuple[int, int],
    shapes: dict[str, tuple[int, ...]],
    dtypes: dict[str, str],
) -> Samples:
    table = _read_parquet(path)
    b, n = shape
    try:
        col = {name: table.column(name).to_numpy() for name in table.column_names}
        positions = np.stack([col["x"], col["y"], col["z"]], axis=-1).reshape(t, b, n, 3)
        alive = col["alive"].reshape(t, b, n)
        outs = {}
        for name, s in shapes.items():
            parts = [col[c] for c in columns_of(name, s)]
            v = np.stack(parts, axis=-1).reshape((t, b, n) + s)
            outs[name] = v.astype(dtypes.get(name, v.dtype), copy=False)
    except (KeyError, ValueError) as e:
        raise ResultError(f"{str(path)!r} does not match config.json (column {e})") from None
    return Samples(positions, alive, outs)


def write_side_files(folder: Path, result: SimulationResult) -> None:
    """``metrics.parquet`` (unless it was streamed there), ``initial.parquet``, ``outcome.json``
    and ``config.json`` (last)."""
    b, n = result.shape
    m = result.metrics
    target = folder / METRICS_FILE
    if isinstance(m, MetricsFile):  # streamed or loaded: the file is there already
        if m.path.absolute() != target.absolute():
            shutil.copyfile(m.path, target)
    else:
        _write_table(target, metric_columns(result.times, m, list(m), b))
    ini = result.initial_positions
    _write_table(
        folder / "initial.parquet",
        {
            "replica": np.repeat(np.arange(b, dtype=np.int32), n),
            "device": np.tile(np.arange(n, dtype=np.int32), b),
            "x": ini[..., 0].reshape(-1),
            "y": ini[..., 1].reshape(-1),
            "z": ini[..., 2].reshape(-1),
        },
    )
    write_json(folder / "outcome.json", result.outcome)
    write_json(folder / "config.json", result.config)


def prepare_folder(out: str | Path) -> Path:
    """Create (or accept an empty) folder ``out`` for a run streaming its result there; a
    ValueError says why it cannot be (not a folder, not empty, not creatable, not writable)."""
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"the output {str(folder)!r} exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()):
        raise ValueError(
            f"the output folder {str(folder)!r} is not empty (a run there would mix with what "
            "it holds); choose an empty or new folder"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise ValueError(f"cannot create the output folder {str(folder)!r}: {e.strerror}") from None
    if not os.access(folder, os.W_OK):
        raise ValueError(f"the output folder {str(folder)!r} is not a writable folder")
    return folder


__all__ = ["ResultError", "SimulationResult", "prepare_folder", "write_side_files"]

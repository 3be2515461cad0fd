"""The dataset of an experiment: tidy Parquet, one part per finished batch, resumable.

Layout of the folder ``--out``::

    experiment.json            the experiment (definition, resolved spec, hash, format, version)
    cells.parquet              one row per cell × seed: cell, seed, status, error, batch and
                               every scenario parameter as a column
    timeseries/<batch>.parquet one row per (cell, seed, time): cell, seed, time, the grid's
                               keys and one column per metric (one part per finished batch)
    traces/<cell>.parquet      the full trajectories of the cells asked for (--keep-traces):
                               seed, time, device, alive, x, y, z
    errors.json                the cells that raised, with their errors (retried on resume)

Every file is written under a temporary name (a hidden ``.NAME.partial``, which Parquet readers
skip) and renamed when complete, so an interrupted run leaves only whole parts. A part is named
by the content hash of its batch's resolved configuration; re-running the same experiment
skips the cells that a part already holds. ``timeseries/`` reads as one table with pandas
(``pd.read_parquet(out / "timeseries")``), polars
(``pl.read_parquet(out / "timeseries/*.parquet")``) or DuckDB
(``SELECT * FROM 'out/timeseries/*.parquet'``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ... import __version__
from ...files import atomic, write_json
from .grid import Cell, Experiment, ExperimentError

FORMAT = 1
"""Version of the folder layout (a dataset of another format is refused)."""


class DatasetError(ExperimentError):
    """A dataset folder that cannot be used: corrupt, incompatible, or another experiment's."""


def _table(cols: dict[str, Any]) -> Any:
    import pyarrow as pa

    return pa.table(
        {k: (v if isinstance(v, list) else np.ascontiguousarray(v)) for k, v in cols.items()}
    )


def _write(path: Path, cols: dict[str, Any], meta: dict[str, Any] | None = None) -> None:
    import pyarrow.parquet as pq

    table = _table(cols)
    if meta:
        table = table.replace_schema_metadata({"macroswarm": json.dumps(meta)})
    with atomic(path) as tmp:
        pq.write_table(table, tmp)


class Dataset:
    """An experiment's folder (see the module docstring).

    Args:
        folder: the folder.
    """

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    # -- opening -------------------------------------------------------------------------------
    @property
    def meta_path(self) -> Path:
        return self.folder / "experiment.json"

    def read_meta(self) -> dict[str, Any]:
        """``experiment.json``; DatasetError naming the file if missing or corrupt."""
        p = self.meta_path
        if not p.is_file():
            raise DatasetError(f"{str(self.folder)!r} is not an experiment dataset (no {p.name})")
        try:
            meta = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise DatasetError(
                f"{str(p)!r} is corrupt ({e}); remove the folder or fix it"
            ) from None
        if not isinstance(meta, dict) or "hash" not in meta or "definition" not in meta:
            raise DatasetError(f"{str(p)!r} is not an experiment description (corrupt)")
        if meta.get("format") != FORMAT:
            raise DatasetError(
                f"{str(p)!r} has dataset format {meta.get('format')!r}; this macroswarm "
                f"({__version__}) reads format {FORMAT}: re-run the experiment in a new folder"
            )
        return meta

    def experiment(self) -> Experiment:
        """The experiment this dataset holds (for ``--resume``)."""
        return Experiment.from_dict(self.read_meta()["definition"])

    def open_for(self, exp: Experiment) -> None:
        """Create the folder for ``exp``, or check that it holds ``exp`` (to resume it).

        Raises:
            DatasetError: the folder holds another experiment, or files that are not a
                dataset of this format.
        """
        f = self.folder
        if f.exists() and not f.is_dir():
            raise DatasetError(f"--out {str(f)!r} exists and is not a folder")
        if f.is_dir() and any(f.iterdir()):
            meta = self.read_meta()
            if meta["hash"] != exp.hash:
                raise DatasetError(
                    f"{str(f)!r} holds another experiment ({meta['definition'].get('name')!r}, "
                    f"hash {meta['hash'][:12]}); choose a new --out, or use --resume {f} to "
                    "continue that one"
                )
            return
        try:
            (f / "timeseries").mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise DatasetError(f"cannot create {str(f)!r}: {e.strerror}") from None
        write_json(
            self.meta_path,
            {
                "format": FORMAT,
                "hash": exp.hash,
                "macroswarm": __version__,
                "definition": exp.definition(),
                "spec": exp.spec(),
            },
        )

    # -- parts ---------------------------------------------------------------------------------
    def parts(self) -> list[Path]:
        """The finished batch parts."""
        ts = self.folder / "timeseries"
        return sorted(ts.glob("[!.]*.parquet")) if ts.is_dir() else []

    def done_cells(self) -> dict[str, str]:
        """Cell key → the part (batch hash) that holds it."""
        import pyarrow.parquet as pq

        out = {}
        for p in self.parts():
            try:
                meta = pq.read_schema(p).metadata or {}
                info = json.loads(meta[b"macroswarm"])
            except Exception as e:
                raise DatasetError(
                    f"{str(p)!r} is not a readable part of this dataset ({type(e).__name__}: "
                    f"{e}); delete it and resume to redo its batch"
                ) from None
            for key in info["cells"]:
                out[key] = info["batch"]
        return out

    def write_batch(self, exp: Experiment, result: dict[str, Any]) -> Path:
        """Write one finished batch: its timeseries part and the traces it kept."""
        times = np.asarray(result["times"], float)
        t = len(times)
        cols: dict[str, list | np.ndarray] = {"cell": [], "seed": [], "time": []}
        keys = exp.keys
        metrics = sorted({m for c in result["cells"].values() for m in c["metrics"]})
        for k in keys:
            cols[k] = []
        for m in metrics:
            cols[m] = []
        for key, r in result["cells"].items():
            cell = exp.cell(key)
            seeds = exp.seeds_of(cell)
            s = len(seeds)
            cols["cell"] += [key] * (s * t)
            cols["seed"].append(np.repeat(np.asarray(seeds, np.int64), t))
            cols["time"].append(np.tile(times, s))
            for k in keys:
                cols[k] += [cell.params[k]] * (s * t)
            for m in metrics:
                cols[m].append(np.asarray(r["metrics"][m], float).T.reshape(-1))
            if r.get("positions") is not None:
                self._write_trace(cell, seeds, times, r["positions"], r["alive"])
        for k in ("seed", "time", *metrics):
            cols[k] = np.concatenate(cols[k]) if cols[k] else np.zeros(0)
        path = self.folder / "timeseries" / f"{result['hash']}.parquet"
        _write(path, cols, {"batch": result["hash"], "cells": list(result["cells"])})
        return path

    def _write_trace(
        self, cell: Cell, seeds: list[int], times: np.ndarray, pos: Any, alive: Any
    ) -> None:
        pos, alive = np.asarray(pos), np.asarray(alive)
        t, s, n = alive.shape
        folder = self.folder / "traces"
        folder.mkdir(exist_ok=True)
        grid = np.indices((t, s, n)).reshape(3, -1)
        _write(
            folder / f"{cell.key}.parquet",
            {
                "seed": np.asarray(seeds, np.int64)[grid[1]],
                "time": times[grid[0]],
                "device": grid[2].astype(np.int64),
                "alive": alive.reshape(-1),
                "x": pos[..., 0].reshape(-1),
                "y": pos[..., 1].reshape(-1),
                "z": pos[..., 2].reshape(-1),
            },
            {"cell": cell.key, "label": cell.label()},
        )

    # -- errors and cells ----------------------------------------------------------------------
    def read_errors(self) -> dict[str, str]:
        p = self.folder / "errors.json"
        if not p.is_file():
            return {}
        try:
            return dict(json.loads(p.read_text(encoding="utf-8")))
        except (OSError, ValueError) as e:
            raise DatasetError(f"{str(p)!r} is corrupt ({e}); delete it and resume") from None

    def write_errors(self, errors: dict[str, str]) -> None:
        p = self.folder / "errors.json"
        if errors:
            write_json(p, errors)
        elif p.exists():
            p.unlink()

    def write_cells(self, exp: Experiment, done: dict[str, str], errors: dict[str, str]) -> None:
        """``cells.parquet``: one row per cell × seed with its status."""
        cells = exp.cells()
        names = list(cells[0].params) if cells else []
        cols: dict[str, list] = {"cell": [], "seed": [], "status": [], "error": [], "batch": []}
        for k in names:
            cols[k] = []
        for c in cells:
            status = "done" if c.key in done else "failed" if c.key in errors else "pending"
            for s in exp.seeds_of(c):
                cols["cell"].append(c.key)
                cols["seed"].append(s)
                cols["status"].append(status)
                cols["error"].append(errors.get(c.key, ""))
                cols["batch"].append(done.get(c.key, ""))
                for k in names:
                    cols[k].append(c.params[k])
        _write(self.folder / "cells.parquet", cols)

    def _repr_html_(self) -> str:
        """What Jupyter shows: the experiment, the runs done / failed, the metrics and the first
        metric over time, mean over seeds, one line per cell
        (:func:`macroswarm.viz.notebook.dataset_html`)."""
        from ...viz.notebook import dataset_html

        return dataset_html(self)

    # -- reading -------------------------------------------------------------------------------
    def timeseries(self) -> Any:
        """All the finished parts as one ``pyarrow.Table`` (sorted by cell, seed, time)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        parts = self.parts()
        if not parts:
            raise DatasetError(f"{str(self.folder)!r} holds no finished batch yet")
        tables = []
        for p in parts:
            try:
                tables.append(pq.read_table(p).replace_schema_metadata(None))
            except Exception as e:
                raise DatasetError(f"{str(p)!r} is corrupt ({e}); delete it and resume") from None
        table = pa.concat_tables(tables, promote_options="default")
        return table.sort_by([("cell", "ascending"), ("seed", "ascending"), ("time", "ascending")])

    def cells(self) -> Any:
        """``cells.parquet`` as a ``pyarrow.Table``."""
        import pyarrow.parquet as pq

        p = self.folder / "cells.parquet"
        try:
            return pq.read_table(p)
        except Exception as e:
            raise DatasetError(f"{str(p)!r} cannot be read ({e})") from None

    def trace(self, cell_key: str) -> Any:
        """The trajectories kept for a cell, as a ``pyarrow.Table``."""
        import pyarrow.parquet as pq

        p = self.folder / "traces" / f"{cell_key}.parquet"
        if not p.is_file():
            raise DatasetError(f"no trajectories kept for cell {cell_key} (run with --keep-traces)")
        return pq.read_table(p)


__all__ = ["Dataset", "DatasetError", "FORMAT"]

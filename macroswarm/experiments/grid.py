"""Experiments: a scenario, a grid of parameter cells and seeds per cell.

A grid is one of

* a **Cartesian product** of values per key (``{"loss": [0, 0.1], "noise": [0, 5]}`` → 4 cells);
* an **explicit list** of cells (``[{"loss": 0.1}, {"loss": 0.4, "noise": 5}]``);
* **one at a time** around a base: every key varies alone over its values while the others keep
  the base value (``base={"loss": 0, "noise": 0}``; duplicates of the base cell are dropped).

A :class:`Cell` is the scenario's **resolved** parameters (defaults + the grid's values). Its
seeds are derived from the experiment's base seed and those parameters — never from the cell's
position in the grid — so the same cell gets the same seeds, hence the same numbers, in every
sweep it appears in (:func:`cell_seeds`).

Example:
    >>> exp = Experiment("v-shape", grid={"loss": [0.0, 0.2]}, seeds=4, duration=100.0)
    >>> [c.overrides for c in exp.cells()]
    [{'loss': 0.0}, {'loss': 0.2}]
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import __version__
from ..files import jsonable
from ..scenarios import RUN_SETTINGS, Scenario, get

MODES = ("product", "list", "one-at-a-time")
"""How a grid is expanded into cells."""

BACKENDS = ("numpy", "jax")


class ExperimentError(ValueError):
    """An experiment that cannot run as given: the message says what is wrong and what works."""


def _canonical(obj: Any) -> str:
    return json.dumps(jsonable(obj), sort_keys=True, separators=(",", ":"))


def digest(obj: Any, size: int = 16) -> str:
    """A hex content hash of a JSON-able object (stable across processes and machines)."""
    return hashlib.blake2b(_canonical(obj).encode(), digest_size=size // 2).hexdigest()


@dataclass(frozen=True)
class Cell:
    """One point of the grid.

    Attributes:
        scenario: the scenario's name.
        params: every parameter of the scenario, resolved (defaults + overrides).
        overrides: the keys the grid sets, with their values (what the figures label).
    """

    scenario: str
    params: dict[str, Any]
    overrides: dict[str, Any]

    @property
    def key(self) -> str:
        """The cell's identity: a hash of the scenario and its resolved parameters."""
        return "c" + digest({"scenario": self.scenario, "params": self.params}, 12)

    def label(self) -> str:
        """``key=value, ...`` of the grid's keys (the base cell: ``defaults``)."""
        return (
            ", ".join(
                f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                for k, v in self.overrides.items()
            )
            or "defaults"
        )


def cell_seeds(base_seed: int, cell: Cell, count: int) -> list[int]:
    """The ``count`` seeds of ``cell``: 63-bit hashes of (base seed, scenario, parameters, i).

    Seed ``i`` of a cell is the same whatever the other cells of the sweep, the order of the
    grid or the number of seeds asked for (the first ``count`` of a longer list).
    """
    out = []
    for i in range(count):
        h = hashlib.blake2b(
            _canonical([int(base_seed), cell.scenario, cell.params, i]).encode(), digest_size=8
        )
        out.append(int.from_bytes(h.digest(), "little") >> 1)
    return out


@dataclass
class Experiment:
    """A scenario over a grid of cells × ``seeds`` seeds per cell.

    Args:
        scenario: a registered scenario's name.
        grid: ``{key: [values]}`` (product / one-at-a-time) or a list of ``{key: value}`` cells
            (``mode="list"``).
        seeds: seeds per cell (>= 1).
        duration: simulated seconds (default: the scenario's).
        mode: ``"product"``, ``"list"`` or ``"one-at-a-time"`` (default: ``"list"`` for a list
            grid, else ``"product"``).
        base: fixed parameter values for every cell (one-at-a-time: the centre).
        seed: the base seed the cells' seeds derive from.
        backend: ``"numpy"`` or ``"jax"``.
        keep_traces: cells (dicts of grid values, matched on their keys) whose full
            trajectories are kept; ``True`` for all.
        name: a label for the figures and the progress line.
    """

    scenario: str
    grid: Mapping[str, Sequence[Any]] | Sequence[Mapping[str, Any]] = field(default_factory=dict)
    seeds: int = 1
    duration: float | None = None
    mode: str | None = None
    base: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    backend: str = "numpy"
    keep_traces: bool | Sequence[Mapping[str, Any]] = False
    name: str = ""

    def __post_init__(self) -> None:
        try:
            self._sc: Scenario = get(self.scenario)
        except KeyError as e:
            raise ExperimentError(e.args[0]) from None
        if self.mode is None:
            self.mode = "list" if isinstance(self.grid, Sequence) else "product"
        if self.mode not in MODES:
            raise ExperimentError(f"mode {self.mode!r}: must be one of {', '.join(MODES)}")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ExperimentError(f"seeds = {self.seeds!r}: need an integer >= 1 seeds per cell")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ExperimentError(f"seed = {self.seed!r}: the base seed must be an integer >= 0")
        if self.backend not in BACKENDS:
            raise ExperimentError(f"backend {self.backend!r}: must be 'numpy' or 'jax'")
        if self.duration is None:
            self.duration = float(self._sc.duration)
        d = self.duration
        if (
            isinstance(d, bool)
            or not isinstance(d, int | float)
            or not (math.isfinite(d) and d > 0)
        ):
            raise ExperimentError(f"duration = {d!r}: must be a positive number of seconds")
        self.duration = float(d)
        self.name = self.name or self.scenario
        self._cells = self._expand()

    # -- expansion -----------------------------------------------------------------------------
    def _check_keys(self, keys: Sequence[str], where: str) -> None:
        bad = sorted(set(keys) - set(self._sc.params))
        reserved = sorted(set(keys) & set(RUN_SETTINGS))
        if reserved:
            raise ExperimentError(
                f"{where}: {', '.join(reserved)} are run settings, not grid keys (use the "
                "experiment's seeds / seed / duration / backend)"
            )
        if bad:
            raise ExperimentError(
                f"{where}: unknown parameter(s) {', '.join(bad)} for scenario {self.scenario!r}; "
                f"valid: {', '.join(sorted(self._sc.params))}"
            )

    def _resolve(self, overrides: dict[str, Any]) -> Cell:
        try:
            params = self._sc.resolve({**self.base, **overrides})
        except (KeyError, ValueError) as e:
            raise ExperimentError(f"cell {overrides}: {e.args[0]}") from None
        for k, v in params.items():  # an int given for a float parameter is that float
            if self._sc.params[k].type is float and isinstance(v, int) and not isinstance(v, bool):
                params[k] = float(v)
        shown = {k: params[k] for k in overrides}
        return Cell(self.scenario, params, shown)

    def _expand(self) -> list[Cell]:
        self._check_keys(list(self.base), "base")
        if self.mode == "list":
            if isinstance(self.grid, Mapping) or not all(isinstance(c, Mapping) for c in self.grid):
                raise ExperimentError("a 'list' grid is a list of {key: value} cells")
            raw = [dict(c) for c in self.grid]
            for c in raw:
                self._check_keys(list(c), "grid")
        else:
            if not isinstance(self.grid, Mapping):
                raise ExperimentError(
                    f"a {self.mode!r} grid is {{key: [values]}}; a list of cells needs mode='list'"
                )
            self._check_keys(list(self.grid), "grid")
            values = {}
            for k, v in self.grid.items():
                vals = [v] if isinstance(v, str) or not isinstance(v, Sequence) else list(v)
                if not vals:
                    raise ExperimentError(f"grid key {k!r} has no values; give at least one")
                values[k] = vals
            if self.mode == "product":
                keys = list(values)
                raw = (
                    [
                        dict(zip(keys, combo, strict=True))
                        for combo in itertools.product(*values.values())
                    ]
                    if keys
                    else [{}]
                )
            else:
                raw = [{}]
                for k, vals in values.items():
                    raw += [{k: v} for v in vals]
        if not raw:
            raise ExperimentError("the grid is empty: give at least one cell")
        cells, seen = [], set()
        for ov in raw:
            c = self._resolve(ov)
            if c.key not in seen:  # one-at-a-time repeats the base; a list may repeat a cell
                seen.add(c.key)
                cells.append(c)
        return cells

    # -- public --------------------------------------------------------------------------------
    def cells(self) -> list[Cell]:
        """The grid's cells, in grid order, without duplicates."""
        return list(self._cells)

    @property
    def keys(self) -> list[str]:
        """The parameters the grid varies (in order of first appearance)."""
        out: list[str] = []
        for c in self._cells:
            out += [k for k in c.overrides if k not in out]
        return out

    def seeds_of(self, cell: Cell) -> list[int]:
        """The seeds of ``cell`` in this experiment (see :func:`cell_seeds`)."""
        return cell_seeds(self.seed, cell, self.seeds)

    def keeps_traces(self, cell: Cell) -> bool:
        """Whether the full trajectories of ``cell`` are kept."""
        if self.keep_traces is True:
            return True
        if not self.keep_traces:
            return False
        return any(
            all(k in cell.params and cell.params[k] == self._value(k, v) for k, v in sel.items())
            for sel in self.keep_traces
        )

    def _value(self, key: str, value: Any) -> Any:
        if key not in self._sc.params:
            raise ExperimentError(
                f"keep_traces: unknown parameter {key!r}; valid: "
                f"{', '.join(sorted(self._sc.params))}"
            )
        p = self._sc.params[key]
        v = p.parse(key, value) if isinstance(value, str) else value
        return float(v) if p.type is float and isinstance(v, int) and not isinstance(v, bool) else v

    def spec(self) -> dict[str, Any]:
        """The resolved experiment (JSON-able): what its hash is computed from."""
        return jsonable(
            {
                "scenario": self.scenario,
                "cells": [c.params for c in self._cells],
                "keys": self.keys,
                "seeds": self.seeds,
                "seed": self.seed,
                "duration": self.duration,
                "backend": self.backend,
                "macroswarm": __version__,
            }
        )

    def definition(self) -> dict[str, Any]:
        """The experiment as given (JSON-able; :meth:`from_dict` reads it back)."""
        return jsonable(
            {
                "scenario": self.scenario,
                "grid": self.grid if isinstance(self.grid, Mapping) else list(self.grid),
                "mode": self.mode,
                "base": dict(self.base),
                "seeds": self.seeds,
                "seed": self.seed,
                "duration": self.duration,
                "backend": self.backend,
                "keep_traces": self.keep_traces
                if isinstance(self.keep_traces, bool)
                else list(self.keep_traces),
                "name": self.name,
            }
        )

    @property
    def hash(self) -> str:
        """A content hash of :meth:`spec`."""
        return digest(self.spec())

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Experiment:
        """An experiment from a dict (a TOML file's or :meth:`definition`'s)."""
        known = {
            "scenario",
            "grid",
            "cells",
            "mode",
            "base",
            "seeds",
            "seed",
            "duration",
            "backend",
            "keep_traces",
            "name",
        }
        bad = sorted(set(d) - known)
        if bad:
            raise ExperimentError(
                f"unknown experiment field(s) {', '.join(bad)}; valid: {', '.join(sorted(known))}"
            )
        if "scenario" not in d:
            raise ExperimentError('the experiment needs a scenario = "NAME"')
        kw = {k: v for k, v in d.items() if k != "cells"}
        if "cells" in d:
            if "grid" in d:
                raise ExperimentError("give either grid (product/one-at-a-time) or cells (list)")
            kw["grid"], kw["mode"] = list(d["cells"]), "list"
        return cls(**kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> Experiment:
        """An experiment from a TOML file (see docs/experiments.md)::

        scenario = "v-shape"
        seeds = 8
        duration = 600
        [grid]
        loss = [0.0, 0.1, 0.4]
        noise = [0.0, 5.0]
        """
        p = Path(path)
        try:
            data = tomllib.loads(p.read_text(encoding="utf-8"))
        except OSError as e:
            raise ExperimentError(f"cannot read {str(p)!r}: {e.strerror}") from None
        except tomllib.TOMLDecodeError as e:
            raise ExperimentError(f"{str(p)!r} is not valid TOML: {e}") from None
        return cls.from_dict(data)


__all__ = ["Cell", "Experiment", "ExperimentError", "MODES", "cell_seeds", "digest"]

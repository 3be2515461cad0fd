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

import functools
import hashlib
import itertools
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ... import __version__
from ...files import jsonable
from ...scenarios import RUN_SETTINGS, Scenario, get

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


def _show(v: Any) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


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

    @functools.cached_property
    def key(self) -> str:
        """The cell's identity: a hash of the scenario and its resolved parameters."""
        return "c" + digest({"scenario": self.scenario, "params": self.params}, 12)

    def label(self) -> str:
        """``key=value, ...`` of the grid's keys (the base cell: ``defaults``)."""
        return ", ".join(f"{k}={_show(v)}" for k, v in self.overrides.items()) or "defaults"


def cell_seeds(base_seed: int, cell: Cell, count: int) -> list[int]:
    """The ``count`` seeds of ``cell``: 63-bit hashes of (base seed, scenario, parameters, i).

    Seed ``i`` of a cell is the same whatever the other cells of the sweep, the order of the
    grid or the number of seeds asked for (the first ``count`` of a longer list).
    """
    head = _canonical([int(base_seed), cell.scenario, cell.params])[:-1]  # (once per cell)
    out = []
    for i in range(count):  # the hash of _canonical([base_seed, scenario, params, i])
        h = hashlib.blake2b(f"{head},{int(i)}]".encode(), digest_size=8)
        out.append(int.from_bytes(h.digest(), "little") >> 1)
    return out


def count_cells(definition: Mapping[str, Any]) -> int:
    """How many cells an experiment definition (what :meth:`Experiment.from_dict` reads)
    expands to, without expanding it: each grid key's values are parsed once and repeats
    dropped, so a huge product is counted at once. Exact for a product or one-at-a-time grid
    of valid values; a list of cells counts its cells, repeats included. Values that do not
    parse count as distinct (:class:`Experiment` then refuses them).

    Raises:
        ExperimentError: an unknown scenario.
    """
    try:
        sc = get(str(definition.get("scenario")))
    except KeyError as e:
        raise ExperimentError(e.args[0]) from None
    grid = definition.get("cells", definition.get("grid", {}))
    if isinstance(grid, str) or not isinstance(grid, Mapping | Sequence):
        return 1
    if not isinstance(grid, Mapping):
        return len(grid)
    base = definition.get("base") or {}

    def parsed(key: str, value: Any) -> Any:
        p = sc.params.get(key)
        try:
            if p is None:
                raise ValueError(key)
            v = p.parse(key, value) if isinstance(value, str) else p.check(key, value)
            hash(v)
            return v
        except (TypeError, ValueError):
            return ("unparsed", key, repr(value))  # distinct from every valid value

    distinct = {}
    for k, v in grid.items():
        vals = [v] if isinstance(v, str) or not isinstance(v, Sequence) else list(v)
        distinct[k] = {parsed(k, x) for x in vals}
    if definition.get("mode") == "one-at-a-time":
        centre = {
            k: parsed(k, base[k]) if k in base else sc.params[k].default
            for k in distinct
            if k in sc.params
        }
        return 1 + sum(len(vals - {centre.get(k, ("none",))}) for k, vals in distinct.items())
    return math.prod(len(vals) for vals in distinct.values())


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
        keep_traces: cells (dicts of parameter values, matched on their keys) whose full
            trajectories are kept; ``True`` for all. Each key must be a parameter of the
            scenario and each value valid for it (ExperimentError otherwise).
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
        self._by_key = {c.key: c for c in self._cells}
        keys: dict[str, None] = {}
        for c in self._cells:
            keys.update(dict.fromkeys(c.overrides))
        self._keys = list(keys)
        self._seeds: dict[tuple[int, int, str], list[int]] = {}
        self._hash: tuple[tuple, str] | None = None
        self._traces = self._check_traces()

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

    def _check_traces(self) -> list[dict[str, Any]] | bool:
        """``keep_traces`` with every selector's values parsed (ExperimentError if invalid)."""
        kt = self.keep_traces
        if kt is None or isinstance(kt, bool):
            return bool(kt)
        if (
            isinstance(kt, str | Mapping)
            or not isinstance(kt, Sequence)
            or not all(isinstance(sel, Mapping) for sel in kt)
        ):
            raise ExperimentError(
                f"keep_traces = {kt!r}: give true (every cell) or a list of {{key: value}} "
                "selectors, e.g. [{loss = 0.0}]"
            )
        return [{k: self._value(k, v) for k, v in sel.items()} for sel in kt]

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

    def cell(self, key: str) -> Cell:
        """The cell whose :attr:`Cell.key` is ``key`` (KeyError if the grid has none)."""
        return self._by_key[key]

    @property
    def keys(self) -> list[str]:
        """The parameters the grid varies (in order of first appearance)."""
        return list(self._keys)

    def seeds_of(self, cell: Cell) -> list[int]:
        """The seeds of ``cell`` in this experiment (see :func:`cell_seeds`)."""
        at = (self.seed, self.seeds, cell.key)
        got = self._seeds.get(at)
        if got is None:
            got = self._seeds[at] = cell_seeds(self.seed, cell, self.seeds)
        return list(got)

    def keeps_traces(self, cell: Cell) -> bool:
        """Whether the full trajectories of ``cell`` are kept."""
        if isinstance(self._traces, bool):
            return self._traces
        return any(
            all(k in cell.params and cell.params[k] == v for k, v in sel.items())
            for sel in self._traces
        )

    def unmatched_traces(self) -> list[str]:
        """The ``keep_traces`` selectors that match no cell of the grid, each described with
        the values its keys take in the grid (``macroswarm sweep`` refuses them)."""
        if isinstance(self._traces, bool):
            return []
        out = []
        for sel in self._traces:
            if any(all(c.params[k] == v for k, v in sel.items()) for c in self._cells):
                continue
            given = ",".join(f"{k}={_show(v)}" for k, v in sel.items())
            takes = "; ".join(
                f"{k} takes "
                + ", ".join(map(_show, dict.fromkeys(c.params[k] for c in self._cells)))
                for k in sel
            )
            out.append(f"{given} matches no cell of the grid ({takes})")
        return out

    def _value(self, key: str, value: Any) -> Any:
        if key not in self._sc.params:
            raise ExperimentError(
                f"keep_traces: unknown parameter {key!r} for scenario {self.scenario!r}; valid: "
                f"{', '.join(sorted(self._sc.params))}"
            )
        p = self._sc.params[key]
        try:
            v = p.parse(key, value) if isinstance(value, str) else p.check(key, value)
        except (TypeError, ValueError) as e:
            raise ExperimentError(f"keep_traces: {e}") from None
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
        at = (self.scenario, self.seeds, self.seed, self.duration, self.backend)
        if self._hash is None or self._hash[0] != at:
            self._hash = (at, digest(self.spec()))
        return self._hash[1]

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
        return cls.from_dict(read_toml(path))


def read_toml(path: str | Path) -> dict[str, Any]:
    """An experiment TOML file as a dict, not yet checked (:meth:`Experiment.from_dict` checks
    it); ExperimentError naming the file if it cannot be read or is not TOML."""
    p = Path(path)
    try:
        return tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise ExperimentError(f"cannot read {str(p)!r}: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise ExperimentError(f"{str(p)!r} is not valid TOML: {e}") from None


__all__ = [
    "Cell",
    "Experiment",
    "ExperimentError",
    "MODES",
    "cell_seeds",
    "count_cells",
    "digest",
    "read_toml",
]

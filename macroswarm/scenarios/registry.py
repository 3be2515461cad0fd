"""The scenario registry: named, parameterised simulations the ``macroswarm`` command runs.

A scenario module (one per scenario, in this package) builds a
:class:`~macroswarm.sim.Simulation` from a dict of parameters and registers itself::

    SCENARIO = register(Scenario(
        name="gradient",
        summary="a gradient over a moving swarm",
        params={"n": Param(100, "devices", int, min=1)},
        build=build,            # params -> (Simulation, run kwargs for Simulation.run)
        duration=100.0,
    ))

``build`` receives the scenario's resolved parameters **and** the run settings under the
reserved keys of :data:`RUN_SETTINGS` — ``seed`` (int: replica ``b`` gets ``seed + b``),
``replicas`` (int B), ``backend`` (``"numpy"`` or ``"jax"``) and ``duration`` (simulated
seconds) — and must pass ``seed``, ``replicas`` and ``backend`` on to the ``Simulation``. The
command passes ``duration`` to ``Simulation.run`` itself, so the run kwargs must not hold it.
A scenario cannot declare a parameter with a reserved name.

Besides its parameters, a scenario declares what its results hold, for ``macroswarm list -v``
and docs/cli.md: ``metrics`` (name → meaning and unit) and ``columns`` (each recorded output of
``samples.parquet`` → meaning and unit).

Where scenarios come from (:func:`find`): the modules of this package; installed packages, by
an entry point of the group ``macroswarm.scenarios`` (naming a :class:`Scenario` or a module
with a ``SCENARIO``); a Python file, ``path/to/file.py`` or ``path/to/file.py:NAME``; or a
:class:`Scenario` object itself.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.metadata
import importlib.util
import math
import numbers
import os
import pkgutil
import sys
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

LIMIT = 1e9
"""A number parameter without a declared range must lie within ±LIMIT (and be finite)."""

ENTRY_POINTS = "macroswarm.scenarios"
"""The entry-point group through which installed packages add scenarios."""


@dataclass(frozen=True)
class Param:
    """One scenario parameter: a default, a one-line help, a type and an allowed range."""

    default: Any
    help: str
    type: type = float
    min: float | None = None
    max: float | None = None
    choices: tuple[Any, ...] | None = None

    def parse(self, name: str, text: Any) -> Any:
        """Convert ``text`` (from ``--set name=text``) and check it; raise ValueError if bad."""
        try:
            if self.type is bool and isinstance(text, str):
                low = text.strip().lower()
                if low not in ("true", "false", "1", "0", "yes", "no"):
                    raise ValueError
                value: Any = low in ("true", "1", "yes")
            else:
                value = self.type(text)
        except (TypeError, ValueError):
            raise ValueError(
                f"{name}={text!r}: expected a value of type {self.type.__name__} ({self.help})"
            ) from None
        return self.check(name, value)

    def _kind(self, name: str, value: Any) -> Any:
        """``value`` if it is of this parameter's kind (a number for a number, ...), else
        ValueError; a whole-valued float for an int parameter becomes that int."""
        if self.type is int and isinstance(value, float) and value.is_integer():
            return int(value)
        kinds: dict[type, tuple[type, ...]] = {
            int: (numbers.Integral,),
            float: (numbers.Real,),
            bool: (bool, np.bool_),
            str: (str,),
        }
        want = kinds.get(self.type)
        bad_bool = self.type in (int, float) and isinstance(value, bool | np.bool_)
        if want is not None and (bad_bool or not isinstance(value, want)):
            what = {int: "a whole number", float: "a number", bool: "true or false"}.get(
                self.type, f"a {self.type.__name__}"
            )
            raise ValueError(f"{name}={value!r}: expected {what} ({self.help})")
        return value

    def range_text(self) -> str:
        """The allowed values, as ``macroswarm list -v`` shows them: ``{a, b}``, ``[lo..hi]``
        or ``any``."""
        if self.choices is not None:
            return "{" + ", ".join(map(str, self.choices)) + "}"
        lo, hi = self.bounds()
        return "any" if lo is None else f"[{lo:g}..{hi:g}]"

    def bounds(self) -> tuple[float | None, float | None]:
        """The range a number must lie in: the declared ``min``/``max``, else ±:data:`LIMIT`."""
        if self.choices is not None or self.type not in (int, float):
            return None, None
        lo = -LIMIT if self.min is None else self.min
        hi = LIMIT if self.max is None else self.max
        return lo, hi

    def check(self, name: str, value: Any) -> Any:
        """Check an already-typed value (its kind, the choices, the range); return it (a
        whole-valued float for an int parameter as an int)."""
        value = self._kind(name, value)
        if isinstance(value, float) and math.isnan(value):
            raise ValueError(f"{name}=nan: expected a number ({self.help})")
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"{name}={value!r}: expected a finite number ({self.help})")
        if self.choices is not None and value not in self.choices:
            raise ValueError(
                f"{name}={value!r}: must be one of {', '.join(map(str, self.choices))}"
            )
        lo, hi = self.bounds()
        if lo is not None and value < lo:
            raise ValueError(f"{name}={value!r}: must be >= {lo:g} ({self.help})")
        if hi is not None and value > hi:
            raise ValueError(f"{name}={value!r}: must be <= {hi:g} ({self.help})")
        return value


@dataclass(frozen=True)
class Scenario:
    """A registered scenario.

    Attributes:
        name: what ``macroswarm run NAME`` takes.
        summary: one line for ``macroswarm list``.
        params: the parameters ``--set key=value`` accepts (the common ones — ``seed``,
            ``replicas``, ``duration``, ``backend`` — are options of the command).
        build: ``params -> (Simulation, run_kwargs)``; ``run_kwargs`` go to
            ``Simulation.run`` (``record_every``, ``record``, ``metrics``, ...).
        duration: default simulated seconds.
        replicas: default number of replicas.
        tags: free-form labels.
        metrics: what each metric means, with its unit (name → one line).
        columns: what each recorded output in ``samples.parquet`` means, with its unit (name →
            one line; a vector ``v`` is the columns ``v_x``, ``v_y``, ``v_z``). ``time``,
            ``replica``, ``device``, ``alive``, ``x``, ``y``, ``z`` are in every run.
        check: a check of the parameters together (e.g. one below another), called by
            :meth:`resolve` after each is checked alone; raises ValueError saying what is wrong.
        devices: ``params -> N``, the number of devices a run of these (resolved) parameters
            deploys, for the memory check made before anything is built. Default: the ``n``
            parameter, else ``rows × cols``, else ``size²`` (an int ``size``), where the
            scenario has them (:meth:`device_count`).
        pair_metrics: whether its metrics compare every pair of devices at each sample
            (``(B, N, N)`` arrays, as ``nearest`` and ``min_distance`` do): the memory check
            counts them.

    A parameter whose default lies outside its own range or choices, or defaults that fail
    ``check``, are refused when the Scenario is made (ValueError naming both).
    """

    name: str
    summary: str
    params: dict[str, Param]
    build: Callable[[dict[str, Any]], tuple[Any, dict[str, Any]]]
    duration: float = 100.0
    replicas: int = 1
    tags: tuple[str, ...] = field(default_factory=tuple)
    metrics: Mapping[str, str] = field(default_factory=dict)
    columns: Mapping[str, str] = field(default_factory=dict)
    check: Callable[[dict[str, Any]], None] | None = None
    devices: Callable[[dict[str, Any]], int] | None = None
    pair_metrics: bool = False

    def __post_init__(self) -> None:
        for k, p in self.params.items():
            if p.default is None:  # "unset": the build chooses (e.g. a range from the step)
                continue
            try:
                p.check(k, p.default)
            except (TypeError, ValueError) as e:
                raise ValueError(
                    f"scenario {self.name!r}: parameter {k!r} has the default {p.default!r}, "
                    f"outside its own range {p.range_text()} ({e}); change the default or "
                    "the range"
                ) from None
        if self.check is not None:
            try:
                self.check({k: p.default for k, p in self.params.items()})
            except ValueError as e:
                raise ValueError(
                    f"scenario {self.name!r}: its defaults fail its own check: {e}"
                ) from None

    def device_count(self, params: Mapping[str, Any]) -> int | None:
        """How many devices a run of these resolved parameters deploys: :attr:`devices`'s
        answer, else ``n``, ``rows × cols`` or ``size²`` (an int ``size``); None when the
        scenario says nothing of it (then only the built simulation tells)."""
        if self.devices is not None:
            return int(self.devices(dict(params)))

        def whole(key: str) -> int | None:
            p = self.params.get(key)
            v = params.get(key)
            if p is None or p.type is not int or isinstance(v, bool):
                return None
            return int(v) if isinstance(v, numbers.Integral) else None

        n, rows, cols, size = whole("n"), whole("rows"), whole("cols"), whole("size")
        if n is not None:
            return n
        if rows is not None and cols is not None:
            return rows * cols
        return size * size if size is not None else None

    def resolve(self, overrides: dict[str, Any]) -> dict[str, Any]:
        """Defaults updated with ``overrides`` (already-typed values or strings)."""
        unknown = sorted(set(overrides) - set(self.params))
        if unknown:
            valid = ", ".join(sorted(self.params)) or "(none)"
            raise KeyError(
                f"unknown parameter(s) {', '.join(unknown)} for scenario {self.name!r}; "
                f"valid: {valid}"
            )
        out = {k: p.default for k, p in self.params.items()}
        for k, v in overrides.items():
            p = self.params[k]
            out[k] = p.parse(k, v) if isinstance(v, str) else p.check(k, v)
        if self.check is not None:
            self.check(out)
        return out


RUN_SETTINGS = ("seed", "replicas", "duration", "backend")
"""Keys ``build`` finds in its parameters besides the scenario's own (see the module doc)."""

_REGISTRY: dict[str, Scenario] = {}
_FAILED: dict[str, Exception] = {}
_LOADED = False


def register(scenario: Scenario) -> Scenario:
    """Add a scenario (names are unique; parameters cannot use the reserved names)."""
    reserved = sorted(set(scenario.params) & set(RUN_SETTINGS))
    if reserved:
        raise ValueError(
            f"scenario {scenario.name!r} declares {', '.join(reserved)}: these are run settings "
            "(command options, passed to build under those keys); rename the parameter(s)"
        )
    if scenario.name in _REGISTRY and _REGISTRY[scenario.name] is not scenario:
        raise ValueError(f"scenario {scenario.name!r} is registered twice")
    _REGISTRY[scenario.name] = scenario
    return scenario


def _load_all() -> None:
    global _LOADED
    if _LOADED:
        return
    _LOADED = True
    package = __name__.rpartition(".")[0]  # its modules, found by path (no import cycle)
    for info in pkgutil.iter_modules([str(Path(__file__).resolve().parent)]):
        if info.name not in ("registry",) and not info.name.startswith("_"):
            try:
                importlib.import_module(f"{package}.{info.name}")
            except Exception as e:  # one broken module must not hide the others
                _FAILED[info.name] = e
    for ep in importlib.metadata.entry_points(group=ENTRY_POINTS):
        try:
            sc = _scenario_in(ep.load(), None, f"entry point {ep.name!r} ({ep.value})")
            if _REGISTRY.get(sc.name) is not sc:
                register(sc)
        except Exception as e:
            _FAILED[f"entry point {ep.name}"] = e


def load_errors() -> dict[str, Exception]:
    """Scenario modules (and entry points) that failed to load, by name (the others load)."""
    _load_all()
    return dict(_FAILED)


def scenarios() -> dict[str, Scenario]:
    """Every registered scenario, by name (this package's and the installed entry points')."""
    _load_all()
    return dict(sorted(_REGISTRY.items()))


def get(name: str) -> Scenario:
    """The registered scenario called ``name``; KeyError listing the known ones otherwise
    (and the closest names, for a typo)."""
    all_ = scenarios()
    if name not in all_:
        close = difflib.get_close_matches(name, list(all_), n=3, cutoff=0.6)
        hint = f" (did you mean {' or '.join(map(repr, close))}?)" if close else ""
        raise KeyError(f"unknown scenario {name!r}{hint}; known scenarios: {', '.join(all_)}")
    return all_[name]


def _scenario_in(obj: Any, name: str | None, where: str) -> Scenario:
    """The scenario an entry point or a file's module gives: a Scenario, or a module holding
    ``NAME`` (a Scenario or a scenario's name), ``SCENARIO``, or exactly one Scenario."""
    if isinstance(obj, Scenario):
        return obj
    found = {k: v for k, v in vars(obj).items() if isinstance(v, Scenario)}
    if name is not None:
        if isinstance(found.get(name), Scenario):
            return found[name]
        by_name = [v for v in found.values() if v.name == name]
        if by_name:
            return by_name[0]
        have = sorted({*found, *(v.name for v in found.values())})
        raise KeyError(f"{where} defines no scenario {name!r}; it has: {', '.join(have) or 'none'}")
    if isinstance(found.get("SCENARIO"), Scenario):
        return found["SCENARIO"]
    distinct = list({id(v): v for v in found.values()}.values())
    if len(distinct) == 1:
        return distinct[0]
    if not distinct:
        raise KeyError(f"{where} defines no Scenario (give it SCENARIO = Scenario(...))")
    names = ", ".join(sorted(found))
    raise KeyError(f"{where} defines several scenarios ({names}): choose one with {where}:NAME")


def _split_file(spec: str) -> tuple[Path, str | None] | None:
    """``"dir/f.py"`` / ``"dir/f.py:NAME"`` → (path, NAME); None when ``spec`` is no file."""
    path, sep, name = spec.rpartition(":")
    if sep and path.endswith(".py"):
        return Path(path), name or None
    if spec.endswith(".py"):
        return Path(spec), None
    return None


DATA_SUFFIXES = (".toml", ".json", ".yaml", ".yml", ".txt", ".csv", ".md", ".ipynb", ".cfg")
"""Suffixes of files that are no scenario (a name with one is taken for a file)."""


def _not_python(spec: str) -> str | None:
    """What is wrong when ``spec`` (no registered name) names a file that is not Python:
    an existing file, a path, or a name with a data file's suffix; None otherwise."""
    if spec in scenarios():
        return None
    path = Path(spec.rpartition(":")[0] or spec).expanduser()
    suffix = path.suffix.lower()
    if not (path.exists() or os.sep in spec or "/" in spec or suffix in DATA_SUFFIXES):
        return None
    if (path / "run.json").is_file():
        return f"{spec!r} is a run's folder, not a scenario: repeat it with macroswarm rerun {path}"
    if suffix == ".toml":
        return (
            f"{spec!r}: scenario files are Python (.py); sweeps take .toml: macroswarm sweep {path}"
        )
    return (
        f"{spec!r} is not a scenario: scenario files are Python (.py), e.g. macroswarm run "
        "my_scenarios.py:NAME; sweeps take .toml: macroswarm sweep EXPERIMENT.toml"
    )


def _load_file(path: Path) -> Any:
    """Import a user's scenario file once (a second call returns the same module)."""
    full = path.expanduser().resolve()
    if not full.is_file():
        raise KeyError(f"scenario file {str(path)!r} does not exist")
    key = "macroswarm_user_" + hashlib.sha256(str(full).encode()).hexdigest()[:16]
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, full)
    if spec is None or spec.loader is None:
        raise KeyError(f"cannot import {str(path)!r} as a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    try:
        spec.loader.exec_module(module)
    except Exception as e:
        del sys.modules[key]
        raise KeyError(
            f"scenario file {str(path)!r} failed to import: {type(e).__name__}: {e}"
        ) from e
    return module


def find(spec: str | Scenario) -> Scenario:
    """The scenario ``spec`` names: a :class:`Scenario` (returned as is), a registered name,
    or a Python file ``path/to/file.py[:NAME]`` (see :func:`_scenario_in` for what it must
    define). Raises KeyError saying what is known or what the file holds."""
    if isinstance(spec, Scenario):
        return spec
    file = _split_file(str(spec))
    if file is None:
        not_python = _not_python(str(spec))
        if not_python is not None:
            raise KeyError(not_python)
        return get(str(spec))
    path, name = file
    return _scenario_in(_load_file(path), name, str(path))


def source(spec: str | Scenario) -> str | None:
    """How to find ``spec`` again (for a rerun): a registered name, or ``/abs/file.py:NAME``;
    None for a Scenario object that is not registered."""
    if isinstance(spec, Scenario):
        return spec.name if scenarios().get(spec.name) is spec else None
    file = _split_file(str(spec))
    if file is None:
        return str(spec)
    path, name = file
    full = str(path.expanduser().resolve())
    return f"{full}:{name}" if name else full


def parse_sets(items: Sequence[str], example: str = "n=100") -> dict[str, str]:
    """``["k=v", ...]`` (the ``--set`` options) → ``{"k": "v"}``, keys and values stripped.

    Raises:
        ValueError: an item is not ``KEY=VALUE``, or a key is given twice (which value was meant
            cannot be known: neither wins).
    """
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. --set {example}")
        if key in out:
            raise ValueError(
                f"--set {key}: given twice ({key}={out[key]} and {key}={value.strip()}); "
                "give each parameter once"
            )
        out[key] = value.strip()
    return out

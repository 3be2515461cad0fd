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
"""

from __future__ import annotations

import importlib
import math
import pkgutil
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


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

    def check(self, name: str, value: Any) -> Any:
        """Check an already-typed value against the choices and the range; return it."""
        if isinstance(value, float) and math.isnan(value):
            raise ValueError(f"{name}=nan: expected a number ({self.help})")
        if self.choices is not None and value not in self.choices:
            raise ValueError(
                f"{name}={value!r}: must be one of {', '.join(map(str, self.choices))}"
            )
        if self.min is not None and value < self.min:
            raise ValueError(f"{name}={value!r}: must be >= {self.min} ({self.help})")
        if self.max is not None and value > self.max:
            raise ValueError(f"{name}={value!r}: must be <= {self.max} ({self.help})")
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
    """

    name: str
    summary: str
    params: dict[str, Param]
    build: Callable[[dict[str, Any]], tuple[Any, dict[str, Any]]]
    duration: float = 100.0
    replicas: int = 1
    tags: tuple[str, ...] = field(default_factory=tuple)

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
    import macroswarm.scenarios as pkg

    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name not in ("registry",) and not info.name.startswith("_"):
            try:
                importlib.import_module(f"{pkg.__name__}.{info.name}")
            except Exception as e:  # one broken module must not hide the others
                _FAILED[info.name] = e


def load_errors() -> dict[str, Exception]:
    """Scenario modules that failed to import, by module name (the others still load)."""
    _load_all()
    return dict(_FAILED)


def scenarios() -> dict[str, Scenario]:
    """Every registered scenario, by name."""
    _load_all()
    return dict(sorted(_REGISTRY.items()))


def get(name: str) -> Scenario:
    """The scenario called ``name``; KeyError listing the known ones otherwise."""
    all_ = scenarios()
    if name not in all_:
        raise KeyError(f"unknown scenario {name!r}; known scenarios: {', '.join(all_)}")
    return all_[name]

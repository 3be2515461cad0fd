"""Which program a device runs: ``MODULE:FUNCTION`` or a registered scenario's program.

The description returned with the program goes into the program hash (with the export layout),
so devices running different programs — or the same module at another version, or a scenario
with other parameters — never mix their exports.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import json
from collections.abc import Callable
from typing import Any


class ProgramError(ValueError):
    """A program reference that does not name an aggregate program."""


def load(ref: str) -> tuple[Callable[[], Any], str]:
    """``(program, description)`` of ``MODULE:FUNCTION``.

    Raises:
        ProgramError: the module does not import, the attribute is missing, or it is not a
            function of no arguments.
    """
    if not isinstance(ref, str) or ref.count(":") != 1 or not all(ref.split(":")):
        raise ProgramError(
            f"--program {ref!r}: expected MODULE:FUNCTION, e.g. macroswarm.runtime.demo:gradient"
        )
    mod_name, attr = ref.split(":")
    try:
        module = importlib.import_module(mod_name)
    except Exception as e:
        raise ProgramError(
            f"--program {ref!r}: cannot import module {mod_name!r} ({type(e).__name__}: {e}); "
            "check the name and that its folder is on PYTHONPATH"
        ) from None
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ProgramError(
                f"--program {ref!r}: module {mod_name!r} has no attribute {attr!r}; give the name "
                "of an aggregate program function defined in it"
            )
        obj = getattr(obj, part)
    check_program(obj, ref)
    try:
        source = inspect.getsource(module)
    except (OSError, TypeError):
        source = ""
    digest = hashlib.sha256(source.encode()).hexdigest()
    return obj, f"program:{ref}:{digest}"


def check_program(obj: Any, what: str) -> None:
    """Raise ProgramError unless ``obj`` is callable with no arguments."""
    if not callable(obj):
        raise ProgramError(
            f"{what} is a {type(obj).__name__}, not an aggregate program (a function of no "
            "arguments written with rep / nbr / share ...)"
        )
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return
    required = [
        p
        for p in sig.parameters.values()
        if p.default is p.empty and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    if required:
        raise ProgramError(
            f"{what} takes arguments ({', '.join(p.name for p in required)}); an aggregate "
            "program takes none: wrap it, e.g. def program(): return gradient(mid() == 0)"
        )


def scenario(name: str, sets: dict[str, str], seed: int = 0) -> tuple[Any, Any, dict, dict, str]:
    """``(scenario, simulation, run options, resolved parameters, description)``.

    ``name`` is a registered scenario or ``MODULE:ATTRIBUTE`` naming a
    :class:`~macroswarm.scenarios.registry.Scenario` object (a user scenario).
    """
    from ..scenarios import registry

    if ":" in name:
        mod_name, attr = name.split(":", 1)
        try:
            sc = getattr(importlib.import_module(mod_name), attr)
        except Exception as e:
            raise ProgramError(
                f"scenario {name!r}: cannot load it ({type(e).__name__}: {e})"
            ) from None
        if not isinstance(sc, registry.Scenario):
            raise ProgramError(f"scenario {name!r} is a {type(sc).__name__}, not a Scenario")
    else:
        try:
            sc = registry.get(name)
        except KeyError as e:
            raise ProgramError(str(e).strip("'\"")) from None
    try:
        params = sc.resolve(sets)
    except (KeyError, ValueError) as e:
        raise ProgramError(str(e).strip("'\"")) from None
    full = dict(params, seed=seed, replicas=1, backend="numpy", duration=sc.duration)
    sim, run = sc.build(full)
    desc = "scenario:" + name + ":" + json.dumps(params, sort_keys=True, default=str)
    return sc, sim, run, params, desc

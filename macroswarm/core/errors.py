"""Errors raised by the aggregate language, each with a message that says what to do."""

from __future__ import annotations


class MacroswarmError(Exception):
    """Base class of every error raised by macroswarm."""


class FieldTruthError(MacroswarmError, TypeError):
    """A field was used where Python needs one truth value (``if``, ``and``, ``or``, ``not``)."""


class FieldConversionError(MacroswarmError, TypeError):
    """A field was used where a plain Python value (a number, an index) is needed."""


class FieldShapeError(MacroswarmError, ValueError):
    """Two fields whose shapes cannot be combined."""


class NestedNeighbourFieldError(MacroswarmError, TypeError):
    """A neighbour field was used where only a local field is allowed."""


class UnknownSensorError(MacroswarmError, KeyError):
    """``sense(name)`` with a name the platform does not provide."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class ContextError(MacroswarmError, RuntimeError):
    """A construct was called outside of a round, or the program's structure changed."""


class ImpureProgramError(MacroswarmError, ValueError):
    """Two evaluations of the same round of a program gave different results (it reads
    Python's ``random``, the clock, or changing global state; see :mod:`~.purity`)."""


class AlignmentError(MacroswarmError, ValueError):
    """Misuse of ``branch`` / ``align`` (a key that is not an integer field, ...)."""


TRUTH_MESSAGE = (
    "a Field has no single truth value: it holds one value per device. "
    "Python `if`, `and`, `or`, `not` and `while` cannot look at it. "
    "Use mux(cond, a, b) to pick a value per device, branch(cond, then_fn, else_fn) to run "
    "different code on different devices, align(key, fn) to split the swarm by a key, and the "
    "operators & | ~ instead of and / or / not."
)

CONVERSION_MESSAGE = (
    "a Field was used where a plain Python {what} is needed (it holds one value per device). "
    "Pass a Python number here, or, if the value really varies per device, use a block that "
    "accepts a field; to look at the numbers after a run, use the arrays the runner returns."
)

"""Counting devices in a source's area (MacroSwarm ``countIn``)."""

from __future__ import annotations

from ..core import Field
from ..core.types import FieldLike
from .accumulation import C
from .spreading import broadcast_along, gradient


def count_in(source: FieldLike) -> Field:
    """Number of devices whose nearest source is this one's, known at every device.

    C of 1s down the gradient from ``source``, then broadcast back along it.
    """
    potential = gradient(source)
    return broadcast_along(potential, C(potential, "sum", 1.0))

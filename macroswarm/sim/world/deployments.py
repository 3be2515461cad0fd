"""Where the devices start: jittered lattices, random boxes, circles, explicit positions.

A deployment gives ``(B, N, 3)`` initial positions (metres) for B replicas from their seeds.
Randomness is counter-based (a hash of the replica seed, a name and the device id, see
:mod:`macroswarm.core.random`), so replica ``b`` gets the same positions whether it runs alone
or in a batch. Device ids are the row order of the positions.

Example:
    >>> from macroswarm.sim import deployments
    >>> d = deployments.grid((0, 0), (900, 900), step=150, jitter=12.5)   # 7 x 7, ±12.5 m
    >>> d.n
    49
"""

from __future__ import annotations

import csv
import io
import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...core.random import stable_hash, uniform
from ...engine.checks import finite_float, positive_int

__all__ = [
    "Circle",
    "Deployment",
    "Explicit",
    "Grid",
    "MAX_DEVICES",
    "Uniform",
    "box_sides",
    "circle",
    "explicit",
    "from_csv",
    "grid",
    "grid_positions",
    "random",
    "random_positions",
    "resolve",
    "uniform_box",
]


class Deployment(ABC):
    """Initial positions of ``n`` devices, one placement per replica seed."""

    n: int

    @abstractmethod
    def positions(self, seeds: np.ndarray) -> np.ndarray:
        """``(B, N, 3)`` float64 positions for the replica seeds ``(B,)``."""

    @abstractmethod
    def config(self) -> dict[str, Any]:
        """A JSON-able description (for the resolved configuration)."""

    def _draws(self, seeds: np.ndarray, tag: str, k: int) -> np.ndarray:
        """``(B, N, k)`` counter-based uniforms in [0, 1) for this deployment."""
        seeds = np.asarray(seeds, dtype=np.uint64)
        ids = np.broadcast_to(np.arange(self.n, dtype=np.int64), (seeds.shape[0], self.n))
        return uniform(np, seeds, 0, stable_hash(f"deployments.{tag}"), ids, (k,))


MAX_DEVICES = 100_000_000
"""The most devices a lattice deployment lays out (2.4 GB of positions per replica): more is
a step too small for its bounds, refused with the count rather than a MemoryError."""


def _check_count(n: int, what: str) -> None:
    if n > MAX_DEVICES:
        raise ValueError(
            f"{what} would hold {n:.3g} devices, more than the {MAX_DEVICES:,} a deployment "
            "may have: make the step larger or the bounds (or rows and cols) smaller"
        )


def box_sides(box: Any, name: str = "box") -> tuple[float, float]:
    """The sides ``(x, y)`` of a box ``[0, x] × [0, y]`` given as a number or a pair: finite and
    > 0 m, else a ValueError saying so."""
    return _pair(box, name, positive=True)


def _pair(value: Any, name: str, *, positive: bool = False) -> tuple[float, float]:
    if np.ndim(value) == 0:
        v = finite_float(value, name)
        out = (v, v)
    else:
        vals = [float(v) for v in np.asarray(value, dtype=float).ravel()]
        if len(vals) != 2:
            raise ValueError(f"{name} must be a number or a pair (x, y), got {value!r}")
        out = (finite_float(vals[0], name), finite_float(vals[1], name))
    if positive and min(out) <= 0:
        raise ValueError(f"{name} must be > 0 (a number or a pair (x, y), each > 0), got {value!r}")
    return out


def _point(value: Any, name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float).ravel()
    if a.shape not in ((2,), (3,)) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be a finite point (x, y) or (x, y, z), got {value!r}")
    return np.concatenate([a, np.zeros(3 - a.size)])


class Grid(Deployment):
    """A jittered lattice, as Alchemist's ``Grid`` deployment.

    Points at ``start + (i·step_x, j·step_y)`` for every ``i, j`` with the point inside
    ``[start, end]`` (both ends included), ordered row by row (id = row·cols + col, rows along
    y), each moved by a uniform offset in ``[-jitter, +jitter]`` per axis.

    Args:
        start: ``(x, y)`` lower corner, m.
        end: ``(x, y)`` upper corner, m.
        step: lattice spacing, m (a number or ``(step_x, step_y)``).
        jitter: half-width of the random offset, m (a number or a pair); Alchemist's
            ``randomness`` is ``2 · jitter``.
    """

    def __init__(self, start: Any, end: Any, step: Any, jitter: Any = 0.0) -> None:
        self.start = _pair(start, "grid start")
        self.end = _pair(end, "grid end")
        self.step = _pair(step, "grid step", positive=True)
        self.jitter = _pair(jitter, "grid jitter")
        if min(self.jitter) < 0:
            raise ValueError(f"grid jitter must be >= 0, got {jitter!r}")
        counts = []
        for a, b, s, name in zip(self.start, self.end, self.step, "xy", strict=True):
            if b < a:
                raise ValueError(f"grid end must be >= start on {name}, got {start!r}, {end!r}")
            counts.append(int(math.floor((b - a) / s + 1e-9)) + 1)
        _check_count(counts[0] * counts[1], f"a grid from {start!r} to {end!r} by step {step!r}")
        self.cols, self.rows = counts
        self.n = self.rows * self.cols
        rr, cc = np.meshgrid(np.arange(self.rows), np.arange(self.cols), indexing="ij")
        base = np.zeros((self.n, 3))
        base[:, 0] = self.start[0] + cc.ravel() * self.step[0]
        base[:, 1] = self.start[1] + rr.ravel() * self.step[1]
        self.base = base

    def positions(self, seeds: np.ndarray) -> np.ndarray:
        b = len(seeds)
        out = np.broadcast_to(self.base, (b, self.n, 3)).copy()
        if max(self.jitter) > 0:
            u = self._draws(seeds, "grid", 2)
            out[..., :2] += (2.0 * u - 1.0) * np.asarray(self.jitter)
        return out

    def config(self) -> dict[str, Any]:
        return {
            "kind": "grid",
            "start": list(self.start),
            "end": list(self.end),
            "step": list(self.step),
            "jitter": list(self.jitter),
            "rows": self.rows,
            "cols": self.cols,
            "n": self.n,
        }


class Uniform(Deployment):
    """``n`` devices uniformly at random in the box ``[low, high]`` (2-D or 3-D)."""

    def __init__(self, n: int, low: Any, high: Any) -> None:
        self.n = positive_int(n, "n", minimum=1)
        lo, hi = np.asarray(low, dtype=float).ravel(), np.asarray(high, dtype=float).ravel()
        if lo.shape != hi.shape or lo.size not in (2, 3):
            raise ValueError(
                f"uniform box corners must both be (x, y) or (x, y, z), got {low!r}, {high!r}"
            )
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi >= lo)):
            raise ValueError(
                f"uniform box needs finite corners with high >= low, got {low!r}, {high!r}"
            )
        self.dims = lo.size
        self.low = np.concatenate([lo, np.zeros(3 - lo.size)])
        self.high = np.concatenate([hi, np.zeros(3 - hi.size)])

    def positions(self, seeds: np.ndarray) -> np.ndarray:
        u = self._draws(seeds, "uniform", 3)
        out = self.low + u * (self.high - self.low)
        if self.dims == 2:
            out[..., 2] = 0.0
        return out

    def config(self) -> dict[str, Any]:
        return {
            "kind": "uniform",
            "n": self.n,
            "low": self.low[: self.dims].tolist(),
            "high": self.high[: self.dims].tolist(),
        }


class Circle(Deployment):
    """``n`` devices in a disc (uniformly at random, as Alchemist's ``Circle``) or evenly spaced
    on its circumference (``on_edge=True``, device ``i`` at angle ``2πi/n``)."""

    def __init__(self, n: int, center: Any, radius: float, *, on_edge: bool = False) -> None:
        self.n = positive_int(n, "n", minimum=1)
        self.center = _point(center, "circle center")
        self.radius = finite_float(radius, "circle radius", low=0.0)
        self.on_edge = bool(on_edge)

    def positions(self, seeds: np.ndarray) -> np.ndarray:
        b = len(seeds)
        if self.on_edge:
            t = 2.0 * np.pi * np.arange(self.n) / self.n
            r = np.full(self.n, self.radius)
            t, r = np.broadcast_to(t, (b, self.n)), np.broadcast_to(r, (b, self.n))
        else:
            u = self._draws(seeds, "circle", 2)
            r = self.radius * np.sqrt(u[..., 0])
            t = 2.0 * np.pi * u[..., 1]
        out = np.zeros((b, self.n, 3))
        out[..., 0] = r * np.cos(t)
        out[..., 1] = r * np.sin(t)
        return out + self.center

    def config(self) -> dict[str, Any]:
        return {
            "kind": "circle",
            "n": self.n,
            "center": self.center.tolist(),
            "radius": self.radius,
            "on_edge": self.on_edge,
        }


class Explicit(Deployment):
    """Given positions: ``(N, 2)``, ``(N, 3)`` (the same for every replica) or ``(B, N, 3)``."""

    def __init__(self, positions: Any, source: str | None = None) -> None:
        p = np.asarray(positions, dtype=float)
        if p.ndim == 2 and p.shape[-1] == 2:
            p = np.concatenate([p, np.zeros(p.shape[:-1] + (1,))], axis=-1)
        if p.ndim not in (2, 3) or p.shape[-1] != 3 or p.shape[-2] < 1:
            raise ValueError(
                "explicit positions must have shape (N, 2), (N, 3) or (B, N, 3) with N >= 1, "
                f"got {np.shape(positions)}"
            )
        if p.ndim == 3 and p.shape[0] < 1:
            raise ValueError(
                "explicit positions (B, N, 3) need at least one replica (B >= 1), got "
                f"{np.shape(positions)}; give (N, 3) positions to share them between replicas"
            )
        if not np.all(np.isfinite(p)):
            raise ValueError("explicit positions must be finite (found NaN or inf)")
        self.array = p
        self.n = p.shape[-2]
        self.source = source

    def positions(self, seeds: np.ndarray) -> np.ndarray:
        b = len(seeds)
        if self.array.ndim == 3:
            if self.array.shape[0] != b:
                raise ValueError(
                    f"explicit positions have {self.array.shape[0]} replicas but the simulation "
                    f"runs {b}; give (N, 3) positions or one set per replica"
                )
            return self.array.copy()
        return np.broadcast_to(self.array, (b, self.n, 3)).copy()

    def config(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kind": "explicit", "n": self.n}
        if self.source is not None:
            out["source"] = self.source
        if self.array.size <= 30_000:
            out["positions"] = self.array.tolist()
        else:  # too big for a readable config: identify the array instead
            import hashlib

            out["sha256"] = hashlib.sha256(np.ascontiguousarray(self.array).tobytes()).hexdigest()
            out["shape"] = list(self.array.shape)
        return out


def grid_positions(
    rows: int, cols: int, step: float, *, origin: Sequence[float] = (0.0, 0.0)
) -> np.ndarray:
    """Positions of devices laid out on a regular rectangular grid in the plane ``z = 0``.

    Args:
        rows: Number of grid rows (``>= 0``).
        cols: Number of grid columns (``>= 0``).
        step: Grid spacing (finite, ``> 0``).
        origin: ``(x, y)`` of device 0.

    Returns:
        ``(rows * cols, 3)`` float64 array. Device ``r * cols + c`` (row-major) sits at
        ``x = origin[0] + c * step``, ``y = origin[1] + r * step``, ``z = 0``.

    Raises:
        ValueError: On negative sizes, non-positive or non-finite step, or a bad origin.
    """
    rows = positive_int(rows, "rows", minimum=0)
    cols = positive_int(cols, "cols", minimum=0)
    _check_count(rows * cols, f"a {rows} x {cols} grid")
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise ValueError(f"step must be a finite number > 0, got {step!r}") from None
    if not (math.isfinite(step) and step > 0.0):
        raise ValueError(f"step must be finite and > 0, got {step!r}")
    ox, oy = _pair(origin, "origin")
    rr, cc = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    pos = np.zeros((rows * cols, 3), dtype=np.float64)
    pos[:, 0] = ox + cc.ravel() * step
    pos[:, 1] = oy + rr.ravel() * step
    return pos


def random_positions(
    n: int, *, box: Sequence[float] = (100.0, 100.0), replicas: int = 1, seed: int = 0
) -> np.ndarray:
    """``(replicas, n, 3)`` positions uniform in ``[0, box_x] × [0, box_y]`` (``z = 0``).

    Counter-based like every deployment: replica ``b`` is :class:`Uniform`'s placement for
    seed ``seed + b``, the same whether drawn alone or in a batch.
    """
    replicas = positive_int(replicas, "replicas")
    bx, by = box_sides(box)
    seeds = (int(seed) + np.arange(replicas)).astype(np.uint64)
    return Uniform(n, (0.0, 0.0), (bx, by)).positions(seeds)


def grid(start: Any, end: Any, step: Any, jitter: Any = 0.0) -> Grid:
    """A jittered lattice over ``[start, end]`` with spacing ``step`` (see :class:`Grid`)."""
    return Grid(start, end, step, jitter)


def uniform_box(n: int, low: Any, high: Any) -> Uniform:
    """``n`` devices uniformly at random in the box ``[low, high]`` (see :class:`Uniform`)."""
    return Uniform(n, low, high)


random = uniform_box


def circle(n: int, center: Any, radius: float, *, on_edge: bool = False) -> Circle:
    """``n`` devices in (or, with ``on_edge``, on) a circle (see :class:`Circle`)."""
    return Circle(n, center, radius, on_edge=on_edge)


def explicit(positions: Any) -> Explicit:
    """Devices at the given positions (see :class:`Explicit`)."""
    return Explicit(positions)


def from_csv(path: str | Path) -> Explicit:
    """Positions from a CSV file with a header naming columns ``x``, ``y`` and optionally ``z``
    (other columns are ignored; names are case-insensitive; a UTF-8 byte-order mark, as Excel
    writes, is accepted); one row per device, in id order."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"positions file {str(p)!r} does not exist")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as e:
        raise ValueError(
            f"{str(p)!r} is not UTF-8 text (byte {e.start}: {e.reason}); save it as UTF-8 CSV"
        ) from None
    except OSError as e:
        raise ValueError(f"cannot read the positions file {str(p)!r}: {e.strerror}") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    header = next(reader, None)
    if header is None:
        raise ValueError(f"{str(p)!r} is empty: expected a header naming columns x, y[, z]")
    fields = [c.strip().lower() for c in header]
    dup = sorted({c for c in fields if fields.count(c) > 1 and c})
    if dup:
        raise ValueError(f"{str(p)!r}: duplicate column names {dup}; name every column once")
    if "x" not in fields or "y" not in fields:
        raise ValueError(
            f"{str(p)!r}: the header must name columns x and y (and optionally z), got {header}"
        )
    cols = [fields.index(c) for c in ["x", "y"] + (["z"] if "z" in fields else [])]
    rows = []
    for line, row in enumerate(reader, start=2):
        if not row:
            continue
        try:
            rows.append([float(row[c]) for c in cols])
        except (IndexError, ValueError):
            raise ValueError(
                f"{str(p)!r} line {line}: x, y[, z] must be numbers, got {row}"
            ) from None
    if not rows:
        raise ValueError(f"{str(p)!r} has no device rows")
    try:
        return Explicit(np.asarray(rows), source=str(p))
    except ValueError as e:
        raise ValueError(f"{str(p)!r}: {e}") from None


def resolve(deployment: Deployment | Sequence | np.ndarray | str | Path) -> Deployment:
    """A :class:`Deployment` from a deployment, an array of positions or a CSV path."""
    if isinstance(deployment, Deployment):
        return deployment
    if isinstance(deployment, str | Path):
        return from_csv(deployment)
    try:
        return Explicit(deployment)
    except (TypeError, ValueError) as e:
        raise ValueError(
            "deployment must be a Deployment (deployments.grid/uniform_box/circle/...), an "
            f"(N, 3)/(N, 2)/(B, N, 3) array of positions or a CSV path; {e}"
        ) from None

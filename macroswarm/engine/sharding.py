"""One run over several JAX devices: the replica axis or the device axis of its arrays sharded.

A :class:`Layout` names a :class:`jax.sharding.Mesh` of one axis over ``devices`` and which axis
of the run's arrays lies along it:

* ``"replicas"`` — the ``B`` axis (data parallel): every replica's computation stays on one
  device; devices exchange scalar reductions (the overflow flags, the largest degree) and,
  once per tick, the ``(B·N, 3)`` positions: the neighbour vectors are gathered from the
  positions flattened over replicas and devices, which XLA cannot prove stays within a
  replica.
* ``"devices"`` — the ``N`` axis of one swarm: each device holds ``N / D`` of the swarm's
  devices. This is XLA's partitioning (GSPMD) of the same program, not a hand-written spatial
  halo exchange: the neighbour-index gathers, the neighbour search (all pairs, or the cell
  grid's sort) and every reduction over the devices read rows held by other devices, which
  XLA serves with collectives (all-gathers of the gathered arrays, typically the positions
  and the exports, every tick). It spreads memory and the per-device work; the communication
  grows with ``N`` rather than with a partition's boundary.

Placing an array is only placement: the jitted computation is the same program, so results
are the same computation (how far bit for bit: docs/howto/gpu.md#one-run-over-several-devices).
A leaf's replica axis is found by the state's conventions (axis 0; axis 1 under a ring, the
failures and an explicit schedule's mask), the device axis right after it; a leaf whose shape
does not match (scalars, ``(3,)`` axes) and an environment's arrays are replicated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

MODES = ("replicas", "devices")
"""What :class:`Layout` can shard: the replica axis or the device axis."""

AXIS = "shard"
"""The mesh axis' name."""

_OFFSET_1 = ("ring", "fail", "mask")  # leaves (H|E|ticks, B, N, ...)


@dataclass(frozen=True)
class Layout:
    """Where a run's arrays lie: ``mode``'s axis split evenly over the mesh's devices.

    Attributes:
        mode: ``"replicas"`` or ``"devices"``.
        mesh: a one-axis :class:`jax.sharding.Mesh` (axis :data:`AXIS`).
        b, n: the run's replicas and devices (a leaf's axis is matched by its size).
    """

    mode: str
    mesh: Any
    b: int
    n: int

    @property
    def count(self) -> int:
        """How many devices."""
        return int(self.mesh.devices.size)

    def sharding(self, path: Any, shape: tuple[int, ...]) -> Any:
        """The :class:`~jax.sharding.NamedSharding` of the leaf at ``path`` of ``shape``."""
        from jax.sharding import NamedSharding, PartitionSpec

        names = {getattr(k, "name", None) for k in path}  # (attributes, not dict keys)
        spec: list[str | None] = [None] * len(shape)
        if "env" in names:  # an environment's arrays: replicated
            return NamedSharding(self.mesh, PartitionSpec(*spec))
        at = 1 if names & set(_OFFSET_1) else 0
        if self.mode == "devices":
            at += 1
        size = self.b if self.mode == "replicas" else self.n
        ok = len(shape) > at and shape[at] == size
        if ok and self.mode == "devices":
            ok = shape[at - 1] == self.b  # (B, N, ...): the N axis right after B
        if ok:
            spec[at] = AXIS
        return NamedSharding(self.mesh, PartitionSpec(*spec))

    def place(self, tree: Any) -> Any:
        """``tree`` (numpy or JAX arrays) put on the mesh, each leaf sharded as it should be."""
        import jax

        return jax.device_put(tree, self.shardings(tree))

    def shardings(self, tree: Any) -> Any:
        """The tree of each leaf's sharding."""
        import jax

        return jax.tree_util.tree_map_with_path(lambda p, a: self.sharding(p, tuple(a.shape)), tree)

    def constrain(self, tree: Any) -> Any:
        """Inside a jitted function: ``tree`` kept sharded as :meth:`place` puts it."""
        import jax

        return jax.lax.with_sharding_constraint(tree, self.shardings(tree))

    def whole(self, tree: Any) -> Any:
        """Inside a jitted function: ``tree`` whole on every device where :attr:`mode` is
        ``"devices"`` (a reduction over the swarm's devices then runs in the unsharded order,
        not as partial sums joined across devices), else as it is."""
        if self.mode != "devices":
            return tree
        import jax
        from jax.sharding import NamedSharding, PartitionSpec

        whole = NamedSharding(self.mesh, PartitionSpec())
        # (the barrier: gathered as computed, not computed again whole, maybe fused otherwise)
        tree = jax.lax.optimization_barrier(tree)
        return jax.tree_util.tree_map(lambda a: jax.lax.with_sharding_constraint(a, whole), tree)

    def config(self) -> dict[str, Any]:
        """JSON-able: the mode and the devices."""
        return {"mode": self.mode, "devices": [str(d) for d in self.mesh.devices.flat]}


def layout(
    shard: str | None,
    devices: int | Sequence[Any] | None,
    b: int,
    n: int,
    *,
    backend: str,
) -> Layout | None:
    """The checked layout of ``shard`` over ``devices`` (None: every one of
    ``jax.devices()``; an int: the first that many; or a list of JAX devices), or None.

    Raises:
        ValueError: an unknown mode, the numpy backend, devices without a mode, or an axis
            that does not split evenly (saying what would).
    """
    if shard is None:
        if devices is not None:
            raise ValueError("shard_devices needs shard='replicas' or shard='devices'")
        return None
    if shard not in MODES:
        raise ValueError(
            f"shard must be None, 'replicas' (the B axis over the devices) or 'devices' (the "
            f"N axis of one swarm), got {shard!r}"
        )
    if backend != "jax":
        raise ValueError(f"shard={shard!r} needs backend='jax' (got backend={backend!r})")
    import jax
    import numpy as np
    from jax.sharding import Mesh

    avail = jax.devices()
    if devices is None:
        chosen = list(avail)
    elif isinstance(devices, int):
        if not 1 <= devices <= len(avail):
            raise ValueError(
                f"shard_devices={devices}: JAX has {len(avail)} device(s) here "
                f"({avail[0].platform}); choose 1 to {len(avail)}"
            )
        chosen = list(avail[:devices])
    else:
        chosen = list(devices)
        if not chosen:
            raise ValueError("shard_devices: an empty list of devices")
    d = len(chosen)
    size, what = (b, "replicas") if shard == "replicas" else (n, "devices (N)")
    if size % d:
        fits = [k for k in range(1, d + 1) if size % k == 0]
        raise ValueError(
            f"shard={shard!r} needs the {size} {what} split evenly over {d} JAX devices, "
            f"and {size} is not a multiple of {d}: use {what.split()[0]} = "
            f"{(size // d + 1) * d} (a multiple of {d}) or shard_devices in {fits}"
        )
    return Layout(shard, Mesh(np.array(chosen), (AXIS,)), b, n)


__all__ = ["AXIS", "MODES", "Layout", "layout"]

"""Array backends: ``"numpy"`` (eager, the default) and ``"jax"`` (jitted, 64-bit)."""

from __future__ import annotations

from typing import Any

import numpy as np

BACKENDS = ("numpy", "jax")


def get(name: str) -> Any:
    """The array namespace for a backend name.

    JAX is switched to 64-bit mode (``jax_enable_x64``) so that floats are float64 and the
    counter-based random hashes use uint64, giving the same numbers as numpy.
    """
    if name == "numpy":
        return np
    if name == "jax":
        try:
            import jax
        except ImportError as e:  # pragma: no cover - depends on the install
            raise ImportError(
                "backend='jax' needs JAX: pip install 'macroswarm[jax]' (or pip install jax)"
            ) from e
        jax.config.update("jax_enable_x64", True)
        import jax.numpy as jnp

        return jnp
    raise ValueError(f"unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")


def to_numpy(tree: Any) -> Any:
    """Convert every array leaf of a (tuple/list/dict) tree to numpy."""
    from .tree import tree_map

    return tree_map(lambda a: np.asarray(a), tree)

"""JAX settings for runs: the persistent compilation cache (a second identical run, in another
process, skips compiling) and XLA flags that make the (first) compilation cheaper.

Every JAX run turns the cache on — a :class:`~macroswarm.sim.Simulation` run directly as well as
the CLI's — unless the user configured JAX's own ``jax_compilation_cache_dir`` or set
``MACROSWARM_JAX_CACHE=off``. Measured effects: bench/results/ (simulation.md, reproduce-*)."""

from __future__ import annotations

import os
from pathlib import Path

FAST_COMPILE = "--xla_llvm_disable_expensive_passes=true"
"""XLA flag for experiment runs: skip LLVM's expensive optimisation passes (compilation is
cheaper; the metrics stay identical, since XLA's CPU code keeps IEEE semantics without
fast-math, so skipping passes does not reassociate arithmetic)."""


JAX_MIN_COMPILE_SECS = 1.0
"""JAX's default ``jax_persistent_cache_min_compile_time_secs``."""


def jax_cache_dir() -> Path | None:
    """Where scenario runs keep JAX's compiled programs between runs, or None for nowhere.

    ``MACROSWARM_JAX_CACHE``: unset → ``$XDG_CACHE_HOME/macroswarm/jax`` (else
    ``~/.cache/macroswarm/jax``); ``off`` (or ``0``, or empty) → no cache; anything else → that
    folder. A second run of the same program and shapes then skips compilation.
    """
    value = os.environ.get("MACROSWARM_JAX_CACHE")
    if value is not None:
        return None if value.strip().lower() in ("", "0", "off", "no", "false") else Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "macroswarm" / "jax"


def use_jax_cache() -> None:
    """Turn on JAX's persistent compilation cache (never over a user's own setting)."""
    import jax

    if jax.config.jax_compilation_cache_dir:
        return
    folder = jax_cache_dir()
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:  # an unwritable cache is no reason to fail a run: compile as usual
        return
    jax.config.update("jax_compilation_cache_dir", str(folder))
    if jax.config.jax_persistent_cache_min_compile_time_secs == JAX_MIN_COMPILE_SECS:
        # JAX's default keeps only programs over 1 s; ours are kept from 0.5 s (a user's
        # own threshold stays)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def use_fast_compile() -> bool:
    """Add :data:`FAST_COMPILE` to ``XLA_FLAGS`` unless the user chose that flag already.

    Only takes effect before JAX creates its CPU backend (call it before any JAX computation);
    ``XLA_FLAGS=--xla_llvm_disable_expensive_passes=false`` opts out.

    Returns:
        Whether the flag was added now.
    """
    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_llvm_disable_expensive_passes" in flags:
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {FAST_COMPILE}".strip()
    return True

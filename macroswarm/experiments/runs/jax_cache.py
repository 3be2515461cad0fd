"""JAX settings for scenario runs: the persistent compilation cache (a second identical run skips
compiling) and XLA flags that make the (first) compilation cheaper."""

from __future__ import annotations

import os
from pathlib import Path

FAST_COMPILE = "--xla_llvm_disable_expensive_passes=true"
"""XLA flag for experiment runs: skip LLVM's expensive optimisation passes. Measured on the
paper's programs (2 cores, loaded, ``--quick`` cells; compile / run): a 7×7 V of B = 14,
21.2 / 7.0 s → 12.9 / 4.1 s; the rescue mission of B = 6, ~100-127 / 20-35 s → 48 / 10.6 s
(the large programs run faster too); the metrics came out identical (XLA's CPU code keeps
IEEE semantics without fast-math, so skipping passes does not reassociate arithmetic)."""


def jax_cache_dir() -> Path | None:
    """Where scenario runs keep JAX's compiled programs between runs, or None for nowhere.

    ``MACROSWARM_JAX_CACHE``: unset → ``$XDG_CACHE_HOME/macroswarm/jax`` (else
    ``~/.cache/macroswarm/jax``); ``off`` (or ``0``, or empty) → no cache; anything else → that
    folder. A second run of the same scenario and shapes then skips compilation (measured: a
    B = 80 v-shape run of 1000 s, 13.2 s → 7.7 s).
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

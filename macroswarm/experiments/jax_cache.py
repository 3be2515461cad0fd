"""JAX's persistent compilation cache for scenario runs (a second identical run skips compiling)."""

from __future__ import annotations

import os
from pathlib import Path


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

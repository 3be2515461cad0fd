"""Experiment runs add the fast-compile XLA flag unless the user chose it."""

from __future__ import annotations

import os

from macroswarm.engine.jax_cache import FAST_COMPILE, use_fast_compile


def test_the_flag_is_added_next_to_the_users_flags(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_use_thunk_runtime=true")
    assert use_fast_compile() is True
    assert os.environ["XLA_FLAGS"] == f"--xla_cpu_use_thunk_runtime=true {FAST_COMPILE}"
    assert use_fast_compile() is False  # once only


def test_a_users_own_choice_is_kept(monkeypatch):
    monkeypatch.setenv("XLA_FLAGS", "--xla_llvm_disable_expensive_passes=false")
    assert use_fast_compile() is False
    assert os.environ["XLA_FLAGS"] == "--xla_llvm_disable_expensive_passes=false"


def test_without_flags(monkeypatch):
    monkeypatch.delenv("XLA_FLAGS", raising=False)
    use_fast_compile()
    assert os.environ["XLA_FLAGS"] == FAST_COMPILE

"""The vectorised engine computes what the per-device interpreter computes, step by step.

Every test draws a few random unit-disk networks of the same size (the engine runs them as
replicas of one batch), runs a program on the engine and on the interpreter (interpreter.py),
and compares every step's outputs of every device: under synchronous rounds
(``schedule="sync"``) and under explicit firing sequences (one random device per step, or a
random subset per step) given to the engine as a ``(rounds, B, N)`` mask. Half of the
examples put devices on a coarse lattice: equal distances and coincident devices exercise the
tie-breaking (lowest neighbour id).
"""

from __future__ import annotations

import interpreter as itp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

B = 3  # replicas per example: each one its own graph and firing sequence
SETTINGS = settings(max_examples=15, deadline=None, derandomize=True, database=None)


@st.composite
def swarms(draw: st.DrawFn, max_n: int = 25) -> dict:
    """``B`` random graphs of N devices (N 2..max_n): positions, radii, sensors, a seed."""
    n = draw(st.integers(2, max_n) | st.integers(max_n // 2, max_n))
    seed = draw(st.integers(0, 2**31 - 1))
    lattice = draw(st.booleans())
    radii = draw(st.lists(st.floats(0.8, 6.0), min_size=B, max_size=B))
    rng = np.random.default_rng(seed)
    return {
        "n": n,
        "seed": seed,
        "positions": itp.random_positions(rng, B, n, lattice=lattice),
        "radii": np.asarray(radii),
        "sensors": itp.random_sensors(rng, B, n),
    }


def check_both_schedules(name: str, interp_program, engine_program, sw: dict) -> None:
    n = sw["n"]
    args = (sw["positions"], sw["radii"], sw["sensors"])
    itp.compare(name, interp_program, engine_program, *args, rounds=n // 2 + 8)
    steps = 3 * n + 10
    firings = itp.firing_sequences(sw["seed"], B, n, steps, ["one", "one", "subset"])
    itp.compare(name, interp_program, engine_program, *args, rounds=steps, firings=firings)


@SETTINGS
@given(swarms())
def test_spreading(sw: dict) -> None:
    """gradient (range and hop metrics), G (vector and numeric accumulation), broadcast,
    broadcast_along, G_along."""
    check_both_schedules("spreading", itp.p_spreading, itp.e_spreading, sw)


@SETTINGS
@given(swarms())
def test_collect(sw: dict) -> None:
    """C with sum of 1, max of id, min, or, and; count_in."""
    check_both_schedules("collect", itp.p_collect, itp.e_collect, sw)


@SETTINGS
@given(swarms(), st.floats(0.5, 12.0))
def test_election(sw: dict, grain: float) -> None:
    """S with the uids given as a sensor."""
    check_both_schedules("S", itp.make_p_election(grain), itp.make_e_election(grain), sw)


@SETTINGS
@given(swarms())
def test_branch(sw: dict) -> None:
    """A static branch (gradient from A or B) and one whose condition changes over time
    (re-entering a side restarts its state)."""
    check_both_schedules("branch", itp.p_branch, itp.e_branch, sw)


@SETTINGS
@given(swarms())
def test_align(sw: dict) -> None:
    """align on id % 3, on a key that changes over time, and a branch nested in an align."""
    check_both_schedules("align", itp.p_align, itp.e_align, sw)


@SETTINGS
@given(swarms())
def test_nested(sw: dict) -> None:
    """share and rep nested in rep, custom folds (order-dependent), mean, count."""
    check_both_schedules("nested", itp.p_nested, itp.e_nested, sw)


@SETTINGS
@given(swarms())
def test_capture(sw: dict) -> None:
    """Neighbour fields (nbr, nbr_range, nbr_vector, a share field) built outside a branch
    side or an align body and reduced, selected or folded inside it see only the neighbours
    aligned there; a captured metric drives a gradient inside a side; nested scopes."""
    check_both_schedules("capture", itp.p_capture, itp.e_capture, sw)


@SETTINGS
@given(swarms(max_n=16))
def test_blocks(sw: dict) -> None:
    """summarize, average, channel, goes_up/goes_down, delay, once, stable_for, any_hood /
    every_hood (with and without self). Up to 16 devices: the interpreter's rounds of these
    blocks are the costliest of the file (a run grows with N²)."""
    check_both_schedules("blocks", itp.p_blocks, itp.e_blocks, sw)


def test_explicit_all_true_schedule_is_sync() -> None:
    """An explicit all-true mask runs exactly the synchronous rounds."""
    rng = np.random.default_rng(7)
    pos, radii = itp.random_positions(rng, 2, 12), np.array([3.0, 4.5])
    sens = itp.random_sensors(rng, 2, 12)
    a = itp.engine_run(itp.e_collect, pos, radii, sens, 15, "sync")
    b = itp.engine_run(itp.e_collect, pos, radii, sens, 15, np.ones((15, 2, 12), dtype=bool))
    np.testing.assert_array_equal(itp.flat_engine(a.history, 3), itp.flat_engine(b.history, 3))


# -- JAX: the same comparisons, a few fixed cases (every run is a compile) --------------------

JAX_CASES = [
    ("spreading", itp.p_spreading, itp.e_spreading, "sync"),
    ("collect", itp.p_collect, itp.e_collect, "scheduled"),
    ("S", itp.make_p_election(3.0), itp.make_e_election(3.0), "scheduled"),
    ("align", itp.p_align, itp.e_align, "sync"),
    ("capture", itp.p_capture, itp.e_capture, "scheduled"),
]


@pytest.mark.parametrize(("name", "pp", "ep", "kind"), JAX_CASES, ids=[c[0] for c in JAX_CASES])
def test_jax(name: str, pp, ep, kind: str) -> None:
    pytest.importorskip("jax")
    n = 14
    rng = np.random.default_rng(len(name))
    pos, radii = itp.random_positions(rng, B, n), np.array([2.0, 3.0, 4.5])
    sens = itp.random_sensors(rng, B, n)
    if kind == "sync":
        itp.compare(name, pp, ep, pos, radii, sens, rounds=16, backend="jax")
    else:
        steps = 40
        firings = itp.firing_sequences(5, B, n, steps, ["one", "subset"])
        itp.compare(name, pp, ep, pos, radii, sens, rounds=steps, firings=firings, backend="jax")

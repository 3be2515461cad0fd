"""The find-and-rescue mission completes its plan cycle in a small world (paper Sect. 6.2)."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.experiments.sweeps.batching import build_cell
from macroswarm.scenarios.registry import get
from macroswarm.scenarios.rescue import PARAMS, PHASES, rescue_program
from macroswarm.sim import Alarms, Environment, Simulation

ALARM = (220.0, 200.0)
SPAWN = 60.0


def _small_world(seed: int = 2):
    p = {k: v.default for k, v in PARAMS.items()}
    p.update(area=300.0, circle_radius=20.0, max_speed=3.0)
    rng = np.random.default_rng(1)
    pos = np.zeros((7, 3))
    pos[:6, :2] = 100 + rng.uniform(-25, 25, (6, 2))
    pos[6, :2] = 100.0  # the healer, id 6
    healer = np.zeros(7, bool)
    healer[6] = True
    alarms = Alarms(times=[SPAWN], positions=[ALARM], sense_radius=50.0, heal_radius=10.0)
    sim = Simulation(
        rescue_program(p),
        pos,
        radius=100.0,
        max_speed=3.0,
        environment=Environment(alarms=alarms),
        sensors={"healer": healer},
        seed=seed,
    )

    def healed_at(frame, xp):
        return frame.env["alarms_healed_at"][:, 0]

    def active(frame, xp):
        return frame.env["alarms_active"].sum(axis=1) * 1.0

    return sim.run(
        240.0,
        record=("phase", "team", "heal", "healer"),
        metrics={"healed_at": healed_at, "active": active},
    )


def _runs(x: np.ndarray) -> list[int]:
    keep = np.concatenate([[True], x[1:] != x[:-1]])
    return [int(v) for v in x[keep]]


def test_team_finds_reaches_heals_and_explores_again():
    r = _small_world()
    phase = r.outputs["phase"][:, 0]  # (T, N)
    assert np.all(r.outputs["team"][-1, 0] == 6)  # one team, around the healer
    # the paper's "teams of at least one healer and several explorers", as recorded
    from macroswarm.metrics import Frame, paper

    last = {k: np.asarray(r.outputs[k][-1]) for k in ("team", "healer")}
    f = Frame(np.asarray(r.positions[-1]), None, np.asarray(r.alive[-1]), last, {}, 0.0)
    assert paper.make_team_fewest(healers=True)(f, np).tolist() == [1.0]
    assert paper.make_team_fewest(healers=False)(f, np).tolist() == [6.0]
    seq = _runs(phase[:, 6])
    # forming, circle, explore, go to the danger, heal, circle, explore (and it stays exploring)
    assert seq == [-1, 0, 1, 2, 3, 0, 1], [PHASES[i] if i >= 0 else "forming" for i in seq]
    assert np.all(phase[-1] == 1)  # every member follows the healer's plan
    healed = r.metrics["healed_at"][-1, 0]
    assert SPAWN < healed < r.times[-1]
    assert r.metrics["active"][-1, 0] == 0  # the alarm is gone
    heal = r.outputs["heal"][:, 0]
    t_heal = r.times[heal.any(axis=1)]
    assert heal[:, :6].sum() == 0  # only the healer actuates heal
    # a sample holds the tick that ends at its time: healed in the first healing tick
    assert healed == t_heal.min() - 1.0 and len(t_heal) <= 3
    i = int(np.searchsorted(r.times, t_heal.min()))
    assert np.linalg.norm(r.positions[i, 0, 6, :2] - ALARM) <= 10.0 + 3.0  # within heal_radius


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_rescue_scenario_runs_with_the_paper_metrics(backend):
    params = {k: v.default for k, v in get("rescue").params.items()}
    params.update(explorers=10, healers=2, area=300.0, alarms=3, alarms_until=10.0)
    sim, run, _ = build_cell("rescue", params, [0, 1], backend, 12.0)
    res = sim.run(duration=12.0, **{**run, "record_every": 4.0})
    m = {k: np.asarray(v) for k, v in res.metrics.items()}
    assert m["min_distance"].shape == (3, 2) and np.all(m["min_distance"] > 0)
    assert np.all(m["alarms_active"] + m["alarms_healed"] <= 10)
    assert np.all((m["formed"] >= 0) & (m["formed"] <= 1))
    # a formed team is led by its healer: at least one healer in it (NaN while none formed)
    assert np.all(np.isnan(m["team_healers"]) | (m["team_healers"] >= 1))
    assert np.all(np.isnan(m["team_explorers"]) | (m["team_explorers"] >= 0))

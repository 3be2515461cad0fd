"""Batching: cells that share a program run as one Simulation, and a cell's numbers do not
depend on the batch it ran in (bit for bit on numpy)."""

from __future__ import annotations

import numpy as np
import pytest

from macroswarm.experiments.runs.fingerprint import TrackedParams, fingerprint
from macroswarm.experiments.sweeps.batching import plan, run_batch, shareable_params
from macroswarm.experiments.sweeps.grid import Experiment

BASE = {"record_every": 5.0, "failure_at": 15.0}


def _run_all(batches):
    out = {}
    for b in batches:
        out.update(run_batch(b)["cells"])
    return out


def test_per_replica_parameters_share_one_batch_and_give_the_same_numbers_as_alone():
    exp = Experiment(
        "v-shape",
        grid={
            "loss": [0.0, 0.3],
            "noise": [0.0, 3.0],
            "failure_fraction": [0.0, 0.2],
            "radius": [200.0, 250.0],
        },
        seeds=1,
        duration=20.0,
        base=BASE,
    )
    batches, errors = plan(exp)
    assert errors == {}
    assert len(batches) == 1 and len(batches[0].cells) == 16 and batches[0].replicas == 16
    together = _run_all(batches)
    alone = _run_all(plan(exp, share=False)[0])
    for c in exp.cells():
        for m, v in together[c.key]["metrics"].items():
            assert v.shape == (4, 1)
            np.testing.assert_array_equal(v, alone[c.key]["metrics"][m], err_msg=c.label())
    # and the cells really differ (the parameters reached their replicas)
    slot = {c.label(): together[c.key]["metrics"]["slot_error"][-1, 0] for c in exp.cells()}
    assert len({round(float(v), 9) for v in slot.values()}) == 16


def test_the_same_cell_in_another_sweep_gives_the_same_numbers():
    a = Experiment("v-shape", grid={"loss": [0.0, 0.2, 0.4]}, seeds=2, duration=20.0, base=BASE)
    b = Experiment(
        "v-shape",
        grid=[{"loss": 0.2, "noise": 0.0}, {"noise": 4.0}],
        seeds=2,
        duration=20.0,
        base=BASE,
    )
    ra, rb = _run_all(plan(a)[0]), _run_all(plan(b)[0])
    key = next(c.key for c in a.cells() if c.params["loss"] == 0.2)
    assert key == b.cells()[0].key
    for m in ra[key]["metrics"]:
        np.testing.assert_array_equal(ra[key]["metrics"][m], rb[key]["metrics"][m])


def test_a_parameter_the_program_captures_separates_batches():
    # the V's opening is a value inside the program (its shape): one batch per opening
    exp = Experiment(
        "v-shape", grid={"opening": [60.0, 120.0], "loss": [0.0, 0.1]}, duration=10.0, base=BASE
    )
    batches, _ = plan(exp)
    assert sorted(len(b.cells) for b in batches) == [2, 2]
    for b in batches:
        assert len({c.params["opening"] for c in b.cells}) == 1


def test_max_replicas_splits_a_group_between_cells():
    exp = Experiment("v-shape", grid={"loss": [0.0, 0.1, 0.2]}, seeds=2, duration=10.0, base=BASE)
    batches, _ = plan(exp, max_replicas=4)
    assert [b.replicas for b in batches] == [4, 2]
    assert batches[0].program != batches[1].program  # (another size: another program)
    four, _ = plan(exp, max_replicas=2)
    assert four[0].program != four[1].program == four[2].program  # lossless, then lossy


def test_fingerprint_sees_captured_values_and_only_the_params_a_program_reads():
    def make(k):
        return lambda: k * 2

    assert fingerprint(make(1.0)) == fingerprint(make(1.0))
    assert fingerprint(make(1.0)) != fingerprint(make(2.0))
    p1 = TrackedParams({"a": 1.0, "loss": 0.1})
    p2 = TrackedParams({"a": 1.0, "loss": 0.4})

    def prog(p):
        return lambda: p["a"]

    f1, f2 = prog(p1), prog(p2)
    for p, f in ((p1, f1), (p2, f2)):
        p.tracking = True
        f()
        p.tracking = False
    assert p1.read == {"a"}
    assert fingerprint(f1) == fingerprint(f2)  # loss is not read by the program
    p2.read.add("loss")
    assert fingerprint(f1) != fingerprint(f2)
    p3 = TrackedParams({"a": 1.0, "loss": 0.1})
    p3.tracking = True
    dict(p3.items())  # walking the whole dict reads every key
    assert p3.read == {"a", "loss"}


def test_shareable_params_tells_per_replica_parameters_from_program_ones():
    r = shareable_params("v-shape")
    for k in ("loss", "noise", "radius", "failure_fraction", "failure_at", "jitter"):
        assert r[k] is True, k
    for k in ("opening", "spacing", "max_speed", "orient", "record_every"):
        assert r[k] is False, k  # captured by the program (or the run settings)


def test_batches_of_one_group_share_the_compiled_program_and_give_the_same_numbers():
    from jax import monitoring

    from macroswarm.experiments.sweeps import batching

    exp = Experiment(
        "v-shape",
        grid={"noise": [0.0, 2.0, 3.0]},
        seeds=2,
        duration=10.0,
        base=BASE,
        backend="jax",
    )
    assert len(plan(exp)[0]) == 1  # one group: noise is per replica
    batches, _ = plan(exp, max_replicas=2)
    assert len(batches) == 3 and len({b.group for b in batches}) == 1
    assert batches[0].group and len({b.hash for b in batches}) == 3
    # one program for the three: the noise-free batch compiles noise in at zero (planned on
    # JAX: it joins the two noisy batches' program instead of compiling its own)
    assert [b.models for b in batches] == [("noise",), (), ()]
    programs = [b.program for b in batches]
    assert programs[0] and programs[0] == programs[1] == programs[2]
    batching._SHARED.clear()
    traced = []  # the chunks traced (the discovery's abstract round is traced per batch)
    monitoring.register_event_duration_secs_listener(
        lambda event, duration, **kw: (
            traced.append(event)
            if event == "/jax/core/compile/jaxpr_trace_duration" and kw.get("fun_name") == "chunk"
            else None
        )
    )
    shared = {}
    for i, b in enumerate(batches):
        before = len(traced)
        shared.update(run_batch(b)["cells"])
        if i == 0:  # the first batch traces its chunks, the others reuse them
            assert len(traced) > before
        else:
            assert len(traced) == before
    alone = {}
    for b in batches:  # each with its own program, traced again
        batching._SHARED.clear()
        alone.update(run_batch(b)["cells"])
    for c in exp.cells():
        for m, v in shared[c.key]["metrics"].items():
            np.testing.assert_array_equal(v, alone[c.key]["metrics"][m], err_msg=c.label())
    slot = {c.label(): shared[c.key]["metrics"]["slot_error"][-1, 0] for c in exp.cells()}
    assert len({round(float(v), 9) for v in slot.values()}) == 3  # the cells' own parameters


def test_sharing_refuses_another_shape():
    import pytest

    from macroswarm.sim import Simulation
    from macroswarm.sim.world import deployments

    a = Simulation(
        lambda: {}, deployments.uniform_box(9, (0.0, 0.0), (50.0, 50.0)), replicas=2, radius=20.0
    )
    b = Simulation(
        lambda: {}, deployments.uniform_box(9, (0.0, 0.0), (50.0, 50.0)), replicas=3, radius=20.0
    )
    with pytest.raises(ValueError, match=r"\(replicas, devices, backend\) = \(3, 9, 'numpy'\)"):
        b.sharing(a)


def test_promote_moves_a_lone_program_to_the_bigger_one_of_its_size():
    from macroswarm.experiments.sweeps.batching import _promote

    noise, both, fail = (True, False, 0, False), (True, True, 5, False), (False, False, 0, True)
    # a formation group: noise only, then noise + loss four times, then the failure cells
    sw, extra = _promote([noise, both, both, both, both, fail], [64] * 5 + [48], [5] * 6)
    assert sw == [both] * 5 + [fail] and extra == [("loss",)] + [()] * 5
    # the failures model is never added, nor a program of another size joined
    sw, extra = _promote([fail, both, noise], [64, 64, 48], [5] * 3)
    assert sw == [fail, both, noise] and extra == [()] * 3
    # the rescue mission: none, then loss and noise three times each: the cheaper (noise)
    none, loss = (False, False, 0, False), (False, True, 5, False)
    sw, _ = _promote([none, loss, loss, loss, noise, noise, noise], [64] * 7, [5] * 7)
    assert sw == [noise, loss, loss, loss, noise, noise, noise]
    # loss only where the ring would be as long as the batch's retention needs
    sw, extra = _promote([noise, both, both], [64] * 3, [3, 5, 5])
    assert sw == [noise, both, both] and extra == [()] * 3
    short = (True, True, 3, False)  # lossy too, with a shorter ring: stays on its own
    sw, extra = _promote([short, both, both], [64] * 3, [3, 5, 5])
    assert sw == [short, both, both] and extra == [()] * 3


@pytest.mark.parametrize("backend", ["numpy", "jax"])
def test_models_switched_on_at_zero_give_the_same_numbers(backend):
    from macroswarm.experiments.sweeps.batching import build_cell
    from macroswarm.scenarios import get

    runs = []
    for models in ((), ("noise", "loss")):
        params = get("v-shape").resolve({"record_every": 5.0})
        # 20 s: before the neighbour capacity grows (tick 25), whose recompile JAX would redo
        sim, run, _ = build_cell("v-shape", params, (3, 4), backend, 20.0)
        sim = sim.replace(always_on=models)
        assert sim.switches[:2] == (bool(models), bool(models))
        runs.append(sim.run(duration=20.0, **run))
    for m, v in runs[0].metrics.items():
        np.testing.assert_array_equal(np.asarray(v), np.asarray(runs[1].metrics[m]), err_msg=m)
    np.testing.assert_array_equal(np.asarray(runs[0].positions), np.asarray(runs[1].positions))
    assert sim.replace(always_on="loss").switches[:2] == (False, True)  # (one model by name)
    with pytest.raises(ValueError, match="'noise' and/or 'loss'"):
        sim.replace(always_on=("failures",))


def test_a_jax_batch_joins_the_program_of_its_group_and_keeps_its_numbers():
    exp = Experiment(
        "v-shape",
        grid=[{"noise": 2.0}, {"noise": 3.0}, {"noise": 2.0, "loss": 0.2}, {"loss": 0.3}],
        seeds=1,
        duration=10.0,
        base=BASE,
        backend="jax",
    )
    batches, _ = plan(exp, max_replicas=1)
    assert [b.models for b in batches] == [("loss",), ("loss",), (), ("noise",)]
    assert len({b.program for b in batches}) == 1
    promoted = _run_all(batches[:1])
    (own,) = plan(exp, max_replicas=1, share=False)[0][:1]
    assert own.models == ()
    alone = _run_all([own])
    for m, v in promoted[own.cells[0].key]["metrics"].items():
        np.testing.assert_array_equal(v, alone[own.cells[0].key]["metrics"][m], err_msg=m)

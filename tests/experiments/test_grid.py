"""Grid expansion, parameter-derived seeds and bad experiment definitions."""

from __future__ import annotations

import pytest

from macroswarm.experiments.sweeps.grid import Cell, Experiment, ExperimentError, cell_seeds


def test_product_expands_every_combination_in_order():
    exp = Experiment("v-shape", grid={"loss": [0.0, 0.2], "noise": [0, 5]}, seeds=2)
    got = [c.overrides for c in exp.cells()]
    assert got == [
        {"loss": 0.0, "noise": 0.0},
        {"loss": 0.0, "noise": 5.0},
        {"loss": 0.2, "noise": 0.0},
        {"loss": 0.2, "noise": 5.0},
    ]
    assert exp.keys == ["loss", "noise"]
    # every other parameter is the scenario's default
    assert all(c.params["spacing"] == 30.0 for c in exp.cells())


def test_list_keeps_the_given_cells_and_drops_repeats():
    exp = Experiment("v-shape", grid=[{"loss": 0.1}, {"loss": 0.4, "noise": 5.0}, {"loss": 0.1}])
    assert exp.mode == "list"
    assert [c.overrides for c in exp.cells()] == [{"loss": 0.1}, {"loss": 0.4, "noise": 5.0}]


def test_one_at_a_time_varies_each_key_alone_around_the_base():
    exp = Experiment(
        "v-shape",
        grid={"loss": [0.0, 0.2, 0.4], "noise": [0.0, 5.0]},
        base={"loss": 0.0, "noise": 0.0},
        mode="one-at-a-time",
    )
    pts = [(c.params["loss"], c.params["noise"]) for c in exp.cells()]
    # the base once, then each key alone (the base's duplicates dropped)
    assert pts == [(0.0, 0.0), (0.2, 0.0), (0.4, 0.0), (0.0, 5.0)]


def test_seeds_depend_on_the_cell_not_on_its_position_or_the_sweep():
    a = Experiment("v-shape", grid={"loss": [0.0, 0.2, 0.4]}, seeds=3, seed=7)
    b = Experiment("v-shape", grid=[{"loss": 0.4}, {"noise": 1.0}], seeds=5, seed=7)
    ca = {c.params["loss"]: c for c in a.cells()}[0.4]
    cb = b.cells()[0]
    assert ca.key == cb.key
    assert a.seeds_of(ca) == b.seeds_of(cb)[:3]  # the first seeds of a longer list
    seeds = [s for c in a.cells() for s in a.seeds_of(c)]
    assert len(set(seeds)) == len(seeds)  # all distinct
    c = Experiment("v-shape", grid={"loss": [0.4]}, seeds=3, seed=8).cells()[0]
    assert cell_seeds(8, c, 3) != a.seeds_of(ca)  # another base seed: other seeds
    assert all(0 <= s < 2**63 for s in seeds)


def test_an_int_for_a_float_parameter_is_the_same_cell():
    a = Experiment("v-shape", grid={"noise": [5]}).cells()[0]
    b = Experiment("v-shape", grid={"noise": [5.0]}).cells()[0]
    assert a.key == b.key and isinstance(a.params["noise"], float)


def test_string_values_are_parsed_by_the_scenario():
    c = Experiment("v-shape", grid={"loss": ["0.25"], "orient": ["own"]}).cells()[0]
    assert c.params["loss"] == 0.25 and c.params["orient"] == "own"
    assert isinstance(c, Cell) and c.label() == "loss=0.25, orient=own"


def test_toml_definition(tmp_path):
    p = tmp_path / "exp.toml"
    p.write_text(
        'scenario = "v-shape"\nseeds = 3\nduration = 50\n[grid]\nloss = [0.0, 0.1]\n'
        "[base]\nnoise = 1.0\n"
    )
    exp = Experiment.from_toml(p)
    assert exp.seeds == 3 and exp.duration == 50.0
    assert [c.params["noise"] for c in exp.cells()] == [1.0, 1.0]
    assert Experiment.from_dict(exp.definition()).hash == exp.hash


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"scenario": "nope"}, ["unknown scenario 'nope'", "v-shape"]),
        ({"grid": {"los": [0.1]}}, ["unknown parameter(s) los", "valid:", "loss"]),
        ({"grid": {"loss": []}}, ["no values"]),
        ({"grid": []}, ["empty"]),
        ({"grid": {"loss": [2.0]}}, ["loss=2.0", "<= 1"]),
        ({"grid": {"loss": ["abc"]}}, ["expected a value of type float"]),
        ({"grid": {"orient": ["sideways"]}}, ["must be one of"]),
        ({"grid": {"seed": [1, 2]}}, ["run settings"]),
        ({"seeds": 0}, ["seeds = 0", ">= 1"]),
        ({"duration": -1.0}, ["duration", "positive"]),
        ({"backend": "torch"}, ["backend 'torch'"]),
        ({"mode": "diagonal"}, ["mode 'diagonal'"]),
    ],
)
def test_bad_experiments_say_what_is_wrong(kwargs, words):
    kw = {"scenario": "v-shape", "grid": {"loss": [0.0]}, **kwargs}
    with pytest.raises(ExperimentError) as e:
        Experiment(**kw)
    for w in words:
        assert w in str(e.value)


def test_bad_toml_names_the_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("scenario = \n")
    with pytest.raises(ExperimentError, match="bad.toml.*not valid TOML"):
        Experiment.from_toml(p)
    q = tmp_path / "x.toml"
    q.write_text('scenario = "v-shape"\ngird = 1\n')
    with pytest.raises(ExperimentError, match="unknown experiment field.*gird"):
        Experiment.from_toml(q)

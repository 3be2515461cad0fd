"""The experiments of MacroSwarm (LMCS 2025) Sect. 6, registered for ``macroswarm reproduce``.

Two presets:

- ``paper``: the text — 7×7 jittered lattice (150 m step, over ~1000 × 1000 m), range 200 m,
  central leader, 20 km/h (5.5 m/s), 4000 s, 16 seeds (random lattice jitter per seed), failures
  at T_k = 2000 s, the paper's position-noise model (``noise_model="position"``: each device
  perceives ``x + N(0, P²)`` per axis; neighbour vectors between perceived positions);
- ``artifact``: what the public artifact ran — range 350 m (250 m for the circle), ~1 m/s,
  2700 s, 17 seeds, its shape parameters (V openings 90°/60°/120° between the arms, circle radii
  125/166.7/83.3 m), the per-pair noise model (it had none).

The V's angle: the paper's parameter (ScaFi ``vShape`` ``radius``, our ``sweep``) puts each arm
``sweep / 2`` behind the line perpendicular to the leader's heading, so the arms are
``180° − sweep`` apart: the paper's 30° V is a 150° V (the "wider" one), 60° → 120°, 120° → 60°
(the tightest).

Subsets: ``full`` (everything), ``quick`` (2 seeds, 1000 s, the middle shape parameter, the
(D, P) cells of :data:`QUICK_DP` plus the wider V's ideal cell, one failure fraction, 9×9,
consensus D ∈ {0, 0.4}) and
``tiny`` (CI: 1 seed, a few seconds on numpy, 3×3 lattices).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ...sweeps.grid import Experiment, ExperimentError

PAPER = "lmcs2025"
PRESETS = ("paper", "artifact")
SUBSETS = ("full", "quick", "tiny")
D_ALL = [0.0, 0.1, 0.2, 0.4, 0.7]
P_ALL = [0.0, 1.0, 5.0, 10.0]
K_ALL = [0.1, 0.2, 0.3]
QUICK_DP = [(0.0, 0.0), (0.1, 0.0), (0.0, 5.0), (0.1, 5.0), (0.0, 10.0), (0.4, 10.0), (0.7, 10.0)]
"""The (D, P) cells of ``--quick``: ideal, and those Sect. 6's claims name."""
CAPACITY: dict[str, int | str] = {
    "v": 33,
    "separation": 46,
    "line": "all",
    "circle": "all",
    "sizes-v": 33,
    "sizes-line": 38,
    "sizes-circle": "all",
    "rescue": 50,
}
"""Neighbour capacity (slots per device, self included) each family starts from on JAX (see
:attr:`Study.capacity`): the need measured on the ``--quick`` cells (the largest degree + 1
over every tick, numpy: V 26, separation 37, line 42, circle all 49, 9×9 V 26, 9×9 line 30,
rescue 40) plus 25 %, or every device when that comes close to N. XLA's compile time grows
with the capacity and a too small one grows during the run (13 → 20 → 32 for the V, each a
recompilation), which is still the fallback when a cell needs more."""


@dataclass(frozen=True)
class Study:
    """One registered experiment of the paper.

    Attributes:
        name: the study's folder under the reproduction's ``OUT``.
        family: ``v``, ``separation``, ``line``, ``circle``, ``sizes``, ``consensus``.
        kind: ``dp`` (D × P grid), ``k`` (failures), ``sizes``, ``consensus``.
        shape_key: the scenario parameter of the shape (``sweep``, ``distance``, ...).
        experiment: the sweep.
        settings: the values the report needs (``failure_at``, the shape values, ...).
        capacity: JAX: the neighbour capacity its batches start from (see :data:`CAPACITY`;
            :attr:`~macroswarm.experiments.sweeps.batching.BatchSpec.capacity`).
    """

    name: str
    family: str
    kind: str
    shape_key: str | None
    experiment: Experiment
    settings: dict[str, Any] = field(default_factory=dict)
    capacity: int | str | None = None


_FORMATIONS = {  # family -> (scenario, shape key, paper values, artifact values)
    "v": ("v-shape", "sweep", [30.0, 60.0, 120.0], None),
    "separation": ("towards-leader", "distance", [30.0, 60.0, 120.0], [30.0, 60.0, 120.0]),
    "line": ("line", "spacing", [10.0, 20.0, 40.0], [10.0, 20.0, 40.0]),
    "circle": ("circle", "circle_radius", [30.0, 60.0, 120.0], [125.0, 166.7, 83.3]),
}
_ARTIFACT_V = [90.0, 60.0, 120.0]  # its openings (between the arms), degrees


def _platform(preset: str, family: str, subset: str) -> tuple[dict[str, Any], float, int]:
    """(base parameters, duration s, seeds) of a family under a preset and subset."""
    if subset == "tiny":
        base: dict[str, Any] = {"step": 40.0, "jitter": 2.0, "radius": 60.0, "max_speed": 5.5}
        if family == "separation" or family == "consensus":
            base.update({"rows": 3, "cols": 3})
        else:
            base["size"] = 3
        base["record_every"] = 2.0
        return base, 8.0, 1
    if preset == "paper":
        base = {"step": 150.0, "jitter": 12.5, "radius": 200.0, "max_speed": 5.5}
        duration, seeds = 4000.0, 16
    else:
        radius = 250.0 if family == "circle" else 350.0
        base = {"step": 150.0, "jitter": 12.5, "radius": radius, "max_speed": 1.0}
        duration, seeds = 2700.0, 17
    if family in ("separation", "consensus"):
        base.update({"rows": 7, "cols": 7})
    base["record_every"] = 10.0
    if subset == "quick":
        duration, seeds = 1000.0, 2
    return base, duration, seeds


def _formation_base(preset: str, family: str) -> dict[str, Any]:
    if family == "separation":  # the paper's noise model for every family of the text
        return {"noise_model": "position"} if preset == "paper" else {}
    b: dict[str, Any] = {"eps": 5.0, "confidence": 1.0 if preset == "paper" else 5.0}
    b["noise_model"] = "position" if preset == "paper" else "pair"
    if preset == "artifact":
        b["approach"] = "unit"
    return b


def studies(preset: str = "paper", subset: str = "full", backend: str = "jax") -> list[Study]:
    """The paper's experiments under ``preset`` (``paper`` / ``artifact``) and ``subset``.

    Raises:
        ExperimentError: an unknown preset or subset (the valid ones are named).
    """
    if preset not in PRESETS:
        raise ExperimentError(f"unknown preset {preset!r}; the presets are {', '.join(PRESETS)}")
    if subset not in SUBSETS:
        raise ExperimentError(f"unknown subset {subset!r}; the subsets are {', '.join(SUBSETS)}")
    if subset == "tiny":
        backend = "numpy"
    out: list[Study] = []
    t_k = 2000.0
    for family, (scenario, key, paper_vals, art_vals) in _FORMATIONS.items():
        base, duration, seeds = _platform(preset, family, subset)
        base.update(_formation_base(preset, family))
        values = paper_vals if preset == "paper" else (art_vals or _ARTIFACT_V)
        if family == "v" and preset == "artifact":
            key = "opening"
        d_vals, p_vals, k_vals = D_ALL, P_ALL, K_ALL
        settings: dict[str, Any] = {}
        if subset != "full":
            if (family == "v" and subset == "quick") or subset == "tiny":
                # "tighter forms faster" (tiny: every shape trend): a second ideal cell
                settings["angles"] = [values[0], values[1]]
            values = [values[0] if family == "line" else values[1]]  # the claims' values
            d_vals, p_vals, k_vals = [0.0, 0.7], [0.0, 10.0], [0.2]
            if subset == "tiny":
                d_vals, p_vals = [0.0, 0.4], [0.0, 5.0]
        fk = min(t_k, duration / 2)
        common = {"seeds": seeds, "duration": duration, "backend": backend, "seed": 0}
        grid: Any = {key: values, "loss": d_vals, "noise": p_vals}
        if subset == "quick":  # the cells the claims name, not the D × P corners only
            grid = [{key: values[0], "loss": d, "noise": p} for d, p in QUICK_DP]
            grid += [{key: a, "loss": 0.0, "noise": 0.0} for a in settings.get("angles", [])[:1]]
        elif subset == "tiny":
            grid = [{key: values[0], "loss": d, "noise": p} for d in d_vals for p in p_vals]
            grid += [
                {key: a, "loss": 0.0, "noise": 0.0} for a in settings["angles"] if a not in values
            ]
        mid = values[len(values) // 2]
        traces = [  # the paper's trajectory figures: ideal (each shape value), with P, with D + P
            *({key: v, "loss": 0.0, "noise": 0.0} for v in values),
            {key: mid, "loss": 0.0, "noise": p_vals[-1]},
            {key: mid, "loss": d_vals[-1], "noise": p_vals[-1]},
        ]
        out.append(
            Study(
                f"{family}-dp",
                family,
                "dp",
                key,
                Experiment(scenario, grid=grid, base=base, keep_traces=traces, **common),
                {
                    "values": values,
                    "claim_value": _attr_value(family, values),
                    **settings,
                    "max_speed": base["max_speed"],
                },  # fmt: skip
                CAPACITY[family],
            )
        )
        kb = {**base, "failure_at": fk}
        out.append(
            Study(
                f"{family}-k",
                family,
                "k",
                key,
                Experiment(
                    scenario, grid={key: values, "failure_fraction": k_vals}, base=kb, **common
                ),
                {"failure_at": fk, "values": values, "claim_value": _attr_value(family, values)},
                CAPACITY[family],
            )
        )
        if family != "separation":
            out.append(_kd(family, scenario, key, values, kb, fk, subset, common))
        if preset == "paper" and subset != "quick":  # quick: the paper preset's full run
            out.append(_attr(family, scenario, key, values, base, subset, common))
            out.append(_attr_k(family, scenario, key, values, kb, fk, subset, common))
    base, duration, seeds = _platform(preset, "v", subset)
    # 7×7 beside the paper's 8×8 and 9×9: "larger swarms take longer" needs a smaller one
    sizes = [7, 8, 9] if subset == "full" else ([9] if subset == "quick" else [3, 4])
    for family, (scenario, key, paper_vals, art_vals) in _FORMATIONS.items():
        if family == "separation":
            continue
        values = paper_vals if preset == "paper" else (art_vals or _ARTIFACT_V)
        k = "opening" if (family == "v" and preset == "artifact") else key
        sb = {**base, **_formation_base(preset, family), k: values[1]}
        sb.pop("size", None)
        out.append(
            Study(
                f"sizes-{family}",
                "sizes",
                "sizes",
                k,
                Experiment(
                    scenario,
                    grid={"size": sizes},
                    base=sb,
                    seeds=seeds,
                    duration=duration,
                    backend=backend,
                ),
                {"shape": family, "values": [values[1]]},
                CAPACITY[f"sizes-{family}"],
            )
        )
        if preset == "paper" and subset != "quick":  # the sizes per attribution variant
            allv = attr_variants(family, {"approach": "proportional", **sb})
            names = [n for n in ATTR_VARIANTS if n in allv][: 2 if subset == "tiny" else None]
            grid = _unique([{"size": z, **allv[n]} for n in names for z in sizes])
            out.append(
                Study(
                    f"attr-sizes-{family}",
                    "sizes",
                    "attr",
                    k,
                    Experiment(
                        scenario,
                        grid=grid,
                        base=sb,
                        seeds=seeds,
                        duration=duration,
                        backend=backend,
                    ),
                    {
                        "shape": family,
                        "values": [values[1]],
                        "variants": {n: allv[n] for n in names},
                    },
                    "all",
                )
            )
    base, duration, seeds = _platform(preset, "consensus", subset)
    if preset == "artifact" and subset != "tiny":
        duration = 500.0 if subset == "full" else duration / 2
    base.update({"leader": True, "favourite": 1, "speed": 1.0})
    cd = [0.0, 0.1, 0.2, 0.4] if subset == "full" else [0.0, 0.4]
    cexp = {"base": base, "seeds": seeds, "duration": duration, "backend": backend}
    out.append(
        Study(
            "consensus",
            "consensus",
            "consensus",
            None,
            Experiment("consensus", grid={"loss": cd}, keep_traces=[{"loss": 0.0}], **cexp),
            {"radius": base["radius"], "step": base["step"]},
        )
    )
    if preset == "paper" and subset != "quick":  # the artifact's range, where it ran
        variants = {"paper": {"radius": base["radius"]}, "artifact-platform": {"radius": 350.0}}
        grid = [{"loss": d, **v} for v in variants.values() for d in ATTR_CONSENSUS if d in cd]
        out.append(
            Study(
                "attr-consensus",
                "consensus",
                "attr",
                None,
                Experiment("consensus", grid=grid, **cexp),
                {"variants": variants, "radius": base["radius"], "step": base["step"]},
            )
        )
    out += _rescue_studies(preset, subset, backend)
    return out


KD_LOSS = [0.0, 0.2, 0.4, 0.7]
"""D of the failure-and-loss studies (``{family}-kd``), P = 0: the paper's Fig.
"depth-errors-message-loss" (D = 0, 0.2, 0.4, 0.7 with the failures at T_k); ``--quick`` and
``--tiny`` the first three."""
ATTR_CELLS = {
    "v": [(0.0, 5.0), (0.1, 5.0)],
    "separation": [(0.7, 10.0)],
    "line": [(0.4, 10.0), (0.7, 10.0)],
    "circle": [(0.4, 10.0), (0.7, 10.0)],
}
"""The (D, P) cells the claims name, rerun per attribution variant beside the ideal cell
(V: "P does not impact until P > 5" and "20 % at D = 0.1, P = 5"; separation: "5 m at D = 0.7,
P = 10"; line: "stable at D = 0.4, P = 10" and "D + P destabilises"; circle: "robust at
D = 0.4, P = 10", "5 m at D = 0.7, P = 10")."""
ATTR_TRANSIENT = (0.1, 0.0)
"""The (D, P) cell rerun per attribution variant for "a small D lengthens the transient"
(every family: D = 0.1 against the ideal cell's formation time)."""
ATTR_K = (0.2, [0.0, 0.2, 0.4])
"""The failure cells rerun per attribution variant (``attr-{family}-k``): K = 0.2 (the middle
K) at D = 0 (the recovery rows), 0.2 (moderate D) and 0.4 (high D), P = 0."""
ATTR_CONSENSUS = [0.0, 0.1, 0.4]
"""The D of the consensus cells rerun at the artifact's range (``attr-consensus``)."""
ATTR_VARIANTS = ("paper", "artifact-platform", "reference-controller", "eps-2", "eps-5", "eps-10")
"""The attribution variants (``attr-{family}``): ``paper`` the preset's own cell,
``artifact-platform`` the artifact's speed (1 m/s) and range (350 m, circle 250 m),
``reference-controller`` ScaFi's unit-speed rule (``approach=unit``, its confidence 5 m),
``eps-E`` the error threshold ε = E m. The separation (``towards-leader``: no slots, no ε, no
approach rule) has ``paper`` and ``artifact-platform`` only. Cells of equal parameters are run
once (``eps-5`` is the paper preset's ε: its cells are ``paper``'s)."""


def _kd(
    family: str,
    scenario: str,
    key: str,
    values: list,
    kb: dict[str, Any],
    fk: float,
    subset: str,
    common: dict[str, Any],
) -> Study:
    """Failures K combined with message loss D (P = 0), failing at the ``-k`` studies' T_k."""
    ks = K_ALL if subset == "full" else [0.2]
    ds = KD_LOSS if subset == "full" else KD_LOSS[:3]
    grid = {key: values, "failure_fraction": ks, "loss": ds}
    return Study(
        f"{family}-kd",
        family,
        "kd",
        key,
        Experiment(scenario, grid=grid, base=kb, **common),
        {
            "failure_at": fk,
            "values": values,
            "losses": ds,
            "claim_value": _attr_value(family, values),
        },
        CAPACITY[family],
    )


def attr_variants(family: str, base: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Variant name → the parameters (``max_speed``, ``radius``, ``approach``, ``confidence``,
    ``eps``) of an attribution cell of ``family`` over the preset's ``base``."""
    art_range = 250.0 if family == "circle" else 350.0
    if family == "separation":  # no slots: speed and range only
        plat = {"max_speed": base["max_speed"], "radius": base["radius"]}
        return {"paper": plat, "artifact-platform": {"max_speed": 1.0, "radius": art_range}}
    paper = {
        "max_speed": base["max_speed"],
        "radius": base["radius"],
        "approach": base.get("approach", "proportional"),
        "confidence": base["confidence"],
        "eps": base["eps"],
    }
    return {
        "paper": paper,
        "artifact-platform": {**paper, "max_speed": 1.0, "radius": art_range},
        "reference-controller": {**paper, "approach": "unit", "confidence": 5.0},
        **{f"eps-{e:g}": {**paper, "eps": e} for e in (2.0, 5.0, 10.0)},
    }


def _attr(
    family: str,
    scenario: str,
    key: str,
    values: list,
    base: dict[str, Any],
    subset: str,
    common: dict[str, Any],
) -> Study:
    """The attribution cells of a formation family (paper preset): the ideal cell and the cells
    of :data:`ATTR_CELLS` rerun under each of :data:`ATTR_VARIANTS` (``settings["variants"]``:
    variant → its parameters; every cell names them all, so a variant selects its cells)."""
    allv = attr_variants(family, {"approach": "proportional", **base})
    names = [n for n in ATTR_VARIANTS if n in allv]
    dp = [(0.0, 0.0), *ATTR_CELLS[family], ATTR_TRANSIENT]
    mid = _attr_value(family, values)
    ideal = values  # the ideal cell at every shape value: the rows comparing shape values
    if subset == "tiny":  # the code path: two variants, the ideal and one named cell
        names, dp, ideal = names[:2], dp[:2], [mid]
    cells = [(x, 0.0, 0.0) for x in ideal] + [(mid, d, p) for d, p in dp[1:]]
    grid = _unique([{key: x, "loss": d, "noise": p, **allv[n]} for n in names for x, d, p in cells])
    return Study(
        f"attr-{family}",
        family,
        "attr",
        key,
        Experiment(scenario, grid=grid, base=base, **common),
        {
            "values": list(ideal),
            "claim_value": mid,
            "variants": {n: allv[n] for n in names},
            "cells": dp,
        },
        "all",
    )


def _attr_value(family: str, values: list) -> Any:
    """The shape value the attribution reruns: the one the claims read (line: the paper's
    10 m of "stable at D = 0.4, P = 10"; else the middle one)."""
    return values[0] if family == "line" else values[len(values) // 2]


def _unique(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``cells`` without repeats (variants of equal parameters name the same cell)."""
    out: list[dict[str, Any]] = []
    for c in cells:
        if c not in out:
            out.append(c)
    return out


def _attr_k(
    family: str,
    scenario: str,
    key: str,
    values: list,
    kb: dict[str, Any],
    fk: float,
    subset: str,
    common: dict[str, Any],
) -> Study:
    """The failure cells of :data:`ATTR_K` rerun per attribution variant (the recovery rows and
    the K × D rows): ``attr-{family}-k``, failing at the ``-k`` studies' T_k (separation: D = 0
    only, it has no K × D study)."""
    allv = attr_variants(family, {"approach": "proportional", **kb})
    names = [n for n in ATTR_VARIANTS if n in allv]
    k, ds = ATTR_K
    if family == "separation":
        ds = [0.0]
    if subset == "tiny":
        names = names[:2]
    mid = _attr_value(family, values)
    grid = _unique(
        [{key: mid, "failure_fraction": k, "loss": d, **allv[n]} for n in names for d in ds]
    )
    return Study(
        f"attr-{family}-k",
        family,
        "attr-k",
        key,
        Experiment(scenario, grid=grid, base=kb, **common),
        {
            "values": [mid],
            "claim_value": mid,
            "variants": {n: allv[n] for n in names},
            "failure_at": fk,
            "losses": ds,
        },
        "all",
    )


def _rescue_studies(preset: str, subset: str, backend: str) -> list[Study]:
    """The case study (ideal, D alone, P alone), P in P_ALL (``rescue-p``, D = 0), and the
    combined high D + P (``rescue-dp``: (0, 0), (0.4, 10), (0.7, 10))."""
    r = _rescue(preset, subset, backend)
    e = r.experiment
    base = {k: v for k, v in e.base.items() if k not in ("loss", "noise")}
    ps = P_ALL if subset == "full" else ([0.0, 10.0] if subset == "quick" else [0.0, 5.0])
    dps = [(0.0, 0.0), (0.4, 10.0), (0.7, 10.0)]
    if subset != "full":
        dps = dps[:2]
    settings = {"alarms_until": base["alarms_until"], "separation": base.get("separation", 5.0)}
    common = {"base": base, "seeds": e.seeds, "duration": e.duration, "backend": backend}
    p_exp = Experiment("rescue", grid={"loss": [0.0], "noise": ps}, seed=0, **common)
    dp_exp = Experiment("rescue", grid=[{"loss": d, "noise": p} for d, p in dps], seed=0, **common)
    out = [
        dataclasses.replace(r, settings={**r.settings, **settings}),
        Study("rescue-p", "rescue", "rescue-p", None, p_exp, settings, CAPACITY["rescue"]),
        Study("rescue-dp", "rescue", "rescue-dp", None, dp_exp, settings, CAPACITY["rescue"]),
    ]
    if preset == "paper" and subset != "quick":  # quick: the paper preset's full run
        names = list(RESCUE_VARIANTS) if subset != "tiny" else ["artifact-speed"]
        # every cell names every varied parameter (the text's where not varied): a variant's
        # parameters select its cell
        own = {k: base.get(k, RESCUE_DEFAULTS[k]) for k in RESCUE_DEFAULTS}
        variants = {n: {**own, **RESCUE_VARIANTS[n]} for n in names}
        # the ideal cell on the text's seeds (the rows on it); the P and D + P rows' cells (the
        # ideal one, the largest P, the high D + P) on ATTR_RESCUE_SEEDS (a quarter of the
        # text's: 15 cells at 64 would cost as much as the whole rescue study again)
        few = min(common["seeds"], ATTR_RESCUE_SEEDS)
        for name, pairs, seeds in (
            ("attr-rescue", [(0.0, 0.0)], common["seeds"]),
            ("attr-rescue-p", [(0.0, ps[0]), (0.0, ps[-1])], few),
            ("attr-rescue-dp", dps, few),
        ):
            grid = [{"loss": d, "noise": q, **v} for v in variants.values() for d, q in pairs]
            out.append(
                Study(
                    name,
                    "rescue",
                    "attr",
                    None,
                    Experiment("rescue", grid=grid, seed=0, **{**common, "seeds": seeds}),
                    {**settings, "variants": variants},
                    CAPACITY["rescue"],
                )
            )
    return out


ATTR_RESCUE_SEEDS = 16
"""Seeds per cell of ``attr-rescue-p`` and ``attr-rescue-dp`` (``attr-rescue``, the ideal
cell the rows on it read, keeps the text's 64)."""


RESCUE_DEFAULTS = {"max_speed": 5.5, "explorers": 50, "healers": 5, "alarms": 10}
"""The rescue parameters the attribution varies, at the text's values."""
RESCUE_VARIANTS = {
    "artifact-speed": {"max_speed": 1.0},
    "artifact-teams": {"explorers": 49, "healers": 9},
    "artifact-alarms": {"alarms": 36},
}
"""The rescue's attribution variants (``attr-rescue``, the ideal cell, the paper preset's 64
seeds): one of the artifact's settings at a time over the text's — its ≈ 1 m/s (the text: 20
km/h), its 49 explorers and 9 healers (50 and 5), its 36 alarms (10). The paper variant is the
``rescue`` study's own ideal cell."""


def _rescue(preset: str, subset: str, backend: str) -> Study:
    """The find-and-rescue case study (Sect. 6.2) under the preset: ideal, then D and P alone."""
    if subset == "tiny":
        base: dict[str, Any] = {
            "explorers": 10,
            "healers": 2,
            "area": 300.0,
            "alarms": 3,
            "alarms_until": 10.0,
            "record_every": 2.0,
        }
        duration, seeds, grid = 12.0, 1, {"loss": [0.2], "noise": [5.0]}
    elif preset == "paper":  # 50 + 5 at random in 1 km², 100 m, 20 km/h, alarms in [0, 50] min
        base = {"explorers": 50, "healers": 5, "max_speed": 5.5, "alarms": 10}
        duration, seeds = 5400.0, 64
        grid = {"loss": [0.1, 0.2, 0.4], "noise": [1.0, 5.0, 10.0]}
    else:  # the artifact's: 49 + 9, ~1 m/s, an alarm every ~83 s until 3000 s, no P
        base = {
            "explorers": 49,
            "healers": 9,
            "max_speed": 1.0,
            "alarms": 36,
            "noise_model": "pair",
        }
        duration, seeds = 5400.0, 17
        grid = {"loss": [0.2, 0.4, 0.7], "noise": [5.0]}
    if subset == "quick":  # alarms until half the run: "tend to zero after S_k" observable
        duration, seeds, grid = 1800.0, 2, {"loss": [0.4], "noise": [10.0]}
        base["alarms_until"] = duration / 2
    base.update({"loss": 0.0, "noise": 0.0, "alarms_until": base.get("alarms_until", 3000.0)})
    exp = Experiment(
        "rescue",
        grid=grid,
        mode="one-at-a-time",
        base=base,
        seeds=seeds,
        duration=duration,
        backend=backend,
        seed=0,
    )
    return Study("rescue", "rescue", "rescue", None, exp, capacity=CAPACITY["rescue"])


__all__ = [
    "ATTR_CELLS",
    "ATTR_RESCUE_SEEDS",
    "ATTR_TRANSIENT",
    "ATTR_CONSENSUS",
    "ATTR_K",
    "ATTR_VARIANTS",
    "RESCUE_VARIANTS",
    "CAPACITY",
    "KD_LOSS",
    "PAPER",
    "PRESETS",
    "SUBSETS",
    "Study",
    "attr_variants",
    "studies",
]

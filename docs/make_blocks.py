"""Draw the block catalogue's pictures: ``python docs/make_blocks.py [NAME ...]``.

One small PNG per function block of ``macroswarm.lib`` and ``macroswarm.swarm`` (the list is
``docs/hooks/catalogue.py``'s :func:`blocks`) into ``docs/img/blocks/<name>.png``, each from a
short run of the block in the program of :data:`DEMOS`:

* ``field`` — on a fixed 8 × 8 grid (1 m step, 8 neighbours each; :class:`Network`), the
  block's value at every device after a number of rounds, as colours (sources ringed);
* ``series`` — the same grid, the value of a few devices round by round;
* ``motion`` — a moving swarm (:class:`Simulation`), the trajectories of every device from
  grey (start) to coloured (end), with the leader or goal marked.

A block without a demo is an error (so a new block gets one); ``--check`` only checks that.
Drawn with matplotlib's Agg backend at 60 dpi, a few kB to a few tens of kB each.
"""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from macroswarm.core import ZERO, mid, mux, normalize, rep, sense, vec  # noqa: E402
from macroswarm.lib import (  # noqa: E402
    C,
    C_multipath,
    G,
    G_along,
    IdMap,
    S,
    any_hood,
    average,
    bis_gradient,
    broadcast,
    broadcast_along,
    channel,
    count_in,
    crf_gradient,
    delay,
    descent,
    distance_between,
    every_hood,
    find_parent,
    flex_gradient,
    goes_down,
    goes_up,
    gradient,
    gradient_classic,
    gradient_with_descent,
    hops,
    impulses_every,
    merge_hood,
    metric_field,
    once,
    round_counter,
    run_growing,
    spawn,
    stable_for,
    summarize,
    svd_gradient,
    timer,
    timer_expired,
    ult_gradient,
    union_hood,
)
from macroswarm.sim import Environment, Network, Obstacles, Simulation, deployments  # noqa: E402
from macroswarm.swarm import (  # noqa: E402
    Circle,
    DistanceBased,
    Line,
    OneHopNeighbourhood,
    OneHopNeighbourhoodWithinRange,
    TreeRanked,
    align_with_leader,
    alignment,
    as_point,
    brownian,
    centered_circle,
    certainty,
    cohesion,
    consensus,
    consensus_on,
    consensus_state,
    cucker_smale,
    execute,
    explore,
    form_shape,
    formation,
    formation_potential,
    go_to,
    is_circle_formed,
    is_close,
    is_team_formed,
    last_heading,
    leader_heading,
    line,
    maintain_trajectory,
    maintain_until,
    obstacle_avoidance,
    plan,
    reynolds,
    separation,
    sink_at,
    spin_around,
    stand_still,
    team_formation,
    team_formation_with_leader,
    v_shape,
    vector_to_leader,
    vicsek,
)

DOCS = Path(__file__).resolve().parent
OUT = DOCS / "img" / "blocks"
DPI = 60
GRID = 8


def _catalogue() -> Any:
    spec = importlib.util.spec_from_file_location("catalogue", DOCS / "hooks" / "catalogue.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["catalogue"] = mod
    spec.loader.exec_module(mod)
    return mod


# -- the three pictures ----------------------------------------------------------------------


def _net() -> Network:
    return Network.grid(GRID, GRID, step=1.0)


def _colour_scatter(ax: Any, xy: np.ndarray, v: np.ndarray, label: str) -> None:
    v = np.asarray(v)
    if v.dtype == bool:
        c = np.where(v, "#d62728", "#c7c7c7")
        ax.scatter(xy[:, 0], xy[:, 1], c=c, s=70, edgecolors="0.3", linewidths=0.5)
        ax.set_title(f"{label}: red = true", fontsize=8)
        return
    v = v.astype(float)
    finite = np.isfinite(v)
    sc = ax.scatter(
        xy[finite, 0], xy[finite, 1], c=v[finite], s=70, cmap="viridis", edgecolors="0.3",
        linewidths=0.5,
    )  # fmt: skip
    if (~finite).any():
        ax.scatter(xy[~finite, 0], xy[~finite, 1], c="0.85", s=70, edgecolors="0.3")
    if finite.any():
        ax.figure.colorbar(sc, ax=ax, shrink=0.8)
    ax.set_title(label, fontsize=8)


def field(
    program: Callable[[], Any],
    rounds: int = 20,
    label: str = "value",
    sources: Callable[[np.ndarray], np.ndarray] | None = None,
    reduce: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Any:
    """The value at every device of the 8 × 8 grid after ``rounds`` synchronous rounds."""
    net = _net()
    out = np.asarray(net.run(program, rounds=rounds).outputs)[0]
    if reduce is not None:
        out = reduce(out)
    xy = net.positions[0, :, :2]
    fig, ax = plt.subplots(figsize=(3.6, 3.0))
    _colour_scatter(ax, xy, out, label)
    ids = np.arange(len(xy))
    if sources is not None:
        ring = sources(ids)
        ax.scatter(xy[ring, 0], xy[ring, 1], s=160, facecolors="none", edgecolors="k", lw=1.2)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    return fig


def series(
    program: Callable[[], Any],
    rounds: int = 20,
    label: str = "value",
    devices: tuple[int, ...] = (0, 27, 63),
    reduce: Callable | None = None,
) -> Any:
    """The value of a few devices of the grid, round by round (1 s rounds)."""
    h = np.asarray(_net().run(program, rounds=rounds, history=True).history)[:, 0]
    if reduce is not None:
        h = np.stack([reduce(x) for x in h])
    fig, ax = plt.subplots(figsize=(3.6, 2.4))
    for i in devices:
        ax.plot(np.arange(1, rounds + 1), h[:, i].astype(float), marker=".", label=f"device {i}")
    ax.set_xlabel("round", fontsize=8)
    ax.set_ylabel(label, fontsize=8)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)
    return fig


def motion(
    program: Callable[[], Any],
    duration: float = 60.0,
    *,
    n: int = 4,
    step: float = 10.0,
    radius: float = 25.0,
    max_speed: float = 2.0,
    colour: str | None = None,
    mark: tuple[float, float] | None = None,
    leader: int | None = None,
    environment: Any = None,
    sensors: dict[str, Any] | None = None,
    discs: np.ndarray | None = None,
    **sim_kw: Any,
) -> Any:
    """Trajectories of an ``n`` × ``n`` lattice (``step`` m apart) for ``duration`` s."""
    sim = Simulation(
        program,
        deployments.grid((0.0, 0.0), ((n - 1) * step, (n - 1) * step), step=step),
        radius=radius, max_speed=max_speed, environment=environment, sensors=sensors,
        seed=3, **sim_kw,
    )  # fmt: skip
    run_kw: dict[str, Any] = {"record_every": 1.0}
    if colour is not None:
        run_kw["record"] = [colour]
    r = sim.run(duration=duration, **run_kw)
    pos = np.concatenate([np.asarray(r.initial_positions)[None], np.asarray(r.positions)])[:, 0]
    fig, ax = plt.subplots(figsize=(3.6, 3.2))
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], color="0.55", lw=0.8)
    ax.scatter(pos[0, :, 0], pos[0, :, 1], c="0.75", s=14, zorder=2)
    if colour is not None:
        _colour_scatter(ax, pos[-1, :, :2], np.asarray(r.outputs[colour])[-1, 0], colour)
    else:
        ax.scatter(pos[-1, :, 0], pos[-1, :, 1], c="#1f5fa8", s=22, zorder=3)
    if discs is not None:
        for x, y, rr in discs:
            ax.add_patch(plt.Circle((x, y), rr, color="0.3", alpha=0.35))
    if mark is not None:
        ax.scatter([mark[0]], [mark[1]], marker="D", c="#2ca02c", s=50, zorder=4)
    if leader is not None:
        ax.scatter(pos[-1, leader, 0], pos[-1, leader, 1], marker="*", c="gold", s=160,
                   edgecolors="k", zorder=5)  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.tick_params(labelsize=7)
    ax.set_title(f"{duration:g} s, grey = start", fontsize=8)
    return fig


# -- the demos -------------------------------------------------------------------------------


def _src() -> Any:
    return mid() == 0


def _two() -> Any:
    return (mid() == 0) | (mid() == GRID * GRID - 1)


def CORNER(ids: np.ndarray) -> np.ndarray:
    return ids == 0


def CORNERS(ids: np.ndarray) -> np.ndarray:
    return (ids == 0) | (ids == GRID * GRID - 1)


def _first(values: np.ndarray) -> np.ndarray:
    return values[..., 0]


def _spawned() -> Any:
    starts = mux((round_counter() == 1) & _two(), mid(), -1)
    s = spawn(lambda k, _: (gradient(mid() == k), gradient(mid() == k) < 3.5), starts, None,
              capacity=4)  # fmt: skip
    return s.present.map(lambda p: p.sum(axis=-1))


def _grown() -> Any:
    def make(c: int) -> Callable[[], Any]:
        def prog() -> Any:
            starts = mux((round_counter() == 1) & _two(), mid(), -1)
            s = spawn(lambda k, _: (gradient(mid() == k), gradient(mid() == k) < 3.5), starts,
                      None, capacity=c, on_overflow="flag")  # fmt: skip
            return {"n": s.present.map(lambda p: p.sum(axis=-1)), "over": s.overflow}

        return prog

    (res, cap) = run_growing(lambda c: _net().run(make(c), 20), 1,
                             lambda r: bool(np.asarray(r.outputs["over"]).any()))  # fmt: skip
    fig, ax = plt.subplots(figsize=(3.6, 3.0))
    _colour_scatter(ax, _net().positions[0, :, :2], np.asarray(res.outputs["n"])[0],
                    f"instances per device (capacity grew to {cap})")  # fmt: skip
    ax.set_aspect("equal")
    return fig


def _form(colour: str, **kw: Any) -> Callable[[], Any]:
    def prog() -> Any:
        st = formation(mid() == 5, Line(8.0), 0.5, max_speed=2.0, **kw)
        return {"velocity": st.velocity, colour: getattr(st, colour)}

    return prog


def _team() -> Any:
    t = team_formation(8.0, 25.0, 1.0, lambda lead: is_team_formed(lead, 12.0))
    return {"velocity": t.velocity, "leader": t.leader}


def _team_led() -> Any:
    t = team_formation_with_leader((mid() == 0) | (mid() == 15), 8.0, 1.0,
                                   lambda lead: is_team_formed(lead, 12.0))  # fmt: skip
    return {"velocity": t.velocity, "leader": t.leader}


def _plan() -> Any:
    return execute.repeat(
        plan(go_to((60.0, 0.0), 2.0)).end_when(is_close((60.0, 0.0), 5.0)),
        plan(go_to((0.0, 60.0), 2.0)).end_when(is_close((0.0, 60.0), 5.0)),
    ).run()


DISCS = np.array([[45.0, 45.0, 8.0]])


def _avoid() -> Any:
    push = obstacle_avoidance(sense("obstacles"), 15.0, 5.0, sense("obstacles_mask"))
    return normalize(go_to((80.0, 80.0)) + push)


def _consensus_prefs() -> Any:
    one = mux(mid() < 8, vec(1.0, 0.0, 0.0), vec(0.2, 0.4, 0.4))
    return one


def _obstacles() -> Any:
    return Environment(obstacles=Obstacles(DISCS[:, :2], radii=DISCS[:, 2]))


F = field
DEMOS: dict[str, Callable[[], Any]] = {
    # -- macroswarm.lib: fields on the grid
    "C": lambda: F(
        lambda: C(gradient(_src(), hops), "sum", 1.0),
        label="devices below me (sum)",
        sources=CORNER,
    ),  # fmt: skip
    "C_multipath": lambda: F(
        lambda: C_multipath(gradient(_src()), 1.0), label="multi-path sum", sources=CORNER
    ),  # fmt: skip
    "G": lambda: F(
        lambda: G(_src(), 0.0, lambda v: v + 1.0), label="hops from the source", sources=CORNER
    ),  # fmt: skip
    "G_along": lambda: F(
        lambda: G_along(gradient(_src()), 0.0, lambda v: v + 1.0),
        label="hops along the gradient",
        sources=CORNER,
    ),  # fmt: skip
    "S": lambda: F(lambda: S(3.0), rounds=30, label="elected leaders (grain 3 m)"),
    "any_hood": lambda: F(
        lambda: any_hood(_src()), label="a neighbour is the source", sources=CORNER
    ),  # fmt: skip
    "average": lambda: F(
        lambda: average(_src(), mid() * 1.0),
        rounds=40,
        label="mean id of the region",
        sources=CORNER,
    ),  # fmt: skip
    "bis_gradient": lambda: F(
        lambda: bis_gradient(_src(), 2.0, 1.5), label="distance, m", sources=CORNER
    ),  # fmt: skip
    "broadcast": lambda: F(
        lambda: broadcast(_two(), mid() * 1.0), label="nearest source's id", sources=CORNERS
    ),  # fmt: skip
    "broadcast_along": lambda: F(
        lambda: broadcast_along(gradient(_two()), mid() * 1.0),
        label="id broadcast along the gradient",
        sources=CORNERS,
    ),
    "descent": lambda: F(
        lambda: find_parent(gradient(_src()), descent(gradient(_src()))),
        label="id of the neighbour read",
        sources=CORNER,
    ),  # fmt: skip
    "channel": lambda: F(
        lambda: channel(_src(), mid() == GRID * GRID - 1, 0.8),
        rounds=30,
        label="in the channel",
        sources=CORNERS,
    ),  # fmt: skip
    "count_in": lambda: F(
        lambda: count_in(_two()), rounds=40, label="devices in my area", sources=CORNERS
    ),  # fmt: skip
    "crf_gradient": lambda: F(lambda: crf_gradient(_src()), label="distance, m", sources=CORNER),
    "delay": lambda: series(
        lambda: delay(round_counter() * 1.0, 0.0), label="round counter, one round late"
    ),  # fmt: skip
    "distance_between": lambda: F(
        lambda: distance_between(_src(), mid() == GRID * GRID - 1),
        rounds=30,
        label="source–target distance, m",
        sources=CORNERS,
    ),  # fmt: skip
    "every_hood": lambda: F(lambda: every_hood(mid() % 2 == 0), label="every neighbour even"),
    "find_parent": lambda: F(
        lambda: find_parent(gradient(_src())), label="parent's id", sources=CORNER
    ),  # fmt: skip
    "flex_gradient": lambda: F(
        lambda: flex_gradient(_src(), radius=1.5), label="distance, m", sources=CORNER
    ),  # fmt: skip
    "goes_down": lambda: series(
        lambda: goes_down(round_counter() < 5 + mid() % 7), label="goes down (1 = that round)"
    ),  # fmt: skip
    "goes_up": lambda: series(
        lambda: goes_up(round_counter() > 5 + mid() % 7), label="goes up (1 = that round)"
    ),  # fmt: skip
    "gradient": lambda: F(lambda: gradient(_src()), label="distance, m", sources=CORNER),
    "gradient_classic": lambda: F(
        lambda: gradient_classic(_src()), label="distance, m", sources=CORNER
    ),  # fmt: skip
    "gradient_with_descent": lambda: F(
        lambda: gradient_with_descent(_two())[0], label="distance, m", sources=CORNERS
    ),  # fmt: skip
    "hops": lambda: F(lambda: gradient(_src(), hops), label="hops", sources=CORNER),
    "impulses_every": lambda: series(
        lambda: impulses_every(3.0), label="impulse (every 3 s)", devices=(0,)
    ),  # fmt: skip
    "merge_hood": lambda: F(
        lambda: merge_hood(IdMap.single(GRID * GRID, mid() * 1.0)).present.map(
            lambda p: p.sum(axis=-1)
        ),
        rounds=2,
        label="ids in the merged map",
    ),  # fmt: skip
    "metric_field": lambda: F(
        lambda: metric_field(None).max(include_self=False), label="farthest neighbour, m"
    ),  # fmt: skip
    "once": lambda: series(lambda: once(round_counter() * 1.0 + mid()), label="kept value"),
    "round_counter": lambda: series(lambda: round_counter() * 1.0, label="rounds run"),
    "run_growing": _grown,
    "spawn": lambda: F(_spawned, label="instances per device"),
    "stable_for": lambda: series(lambda: stable_for(round_counter() // 4), label="rounds stable"),
    "summarize": lambda: F(
        lambda: summarize(_two(), "sum", 1.0),
        rounds=40,
        label="devices in my region",
        sources=CORNERS,
    ),  # fmt: skip
    "svd_gradient": lambda: F(lambda: svd_gradient(_src()), label="distance, m", sources=CORNER),
    "timer": lambda: series(lambda: timer(8.0), label="seconds left", devices=(0,)),
    "timer_expired": lambda: series(lambda: timer_expired(8.0), label="expired", devices=(0,)),
    "ult_gradient": lambda: F(
        lambda: ult_gradient(_src(), 2.0, 1.5), label="distance, m", sources=CORNER
    ),  # fmt: skip
    "union_hood": lambda: F(
        lambda: rep(
            mid().map(lambda i: i[..., None] == np.arange(64)), lambda m: union_hood(m)
        ).map(lambda p: p.sum(axis=-1)),
        rounds=3,
        label="set size after 3 rounds",
    ),  # fmt: skip
    # -- formation internals: a line formation (leader 5), coloured by what each computes
    "permutation_check": lambda: motion(
        _form("rank", allocation=TreeRanked(settle=5.0)), colour="rank", leader=5
    ),  # fmt: skip
    "stable_ranks": lambda: motion(
        _form("rank", allocation=TreeRanked(settle=5.0)), colour="rank", leader=5
    ),  # fmt: skip
    "tree_ranks": lambda: motion(
        _form("rank", allocation=TreeRanked(settle=5.0)), colour="rank", leader=5
    ),  # fmt: skip
    "allocate_slots": lambda: motion(
        _form("rank", allocation=DistanceBased()), colour="rank", leader=5
    ),  # fmt: skip
    "approach_velocity": lambda: motion(_form("in_formation"), colour="in_formation", leader=5),
    "broadcast_slots": lambda: motion(_form("leader_id"), colour="leader_id", leader=5),
    "collect_members": lambda: motion(_form("size"), colour="size", leader=5),
    "dead_reckoning": lambda: motion(_form("lost"), colour="lost", leader=5, loss=0.6),
    "formation": lambda: motion(_form("in_formation"), colour="in_formation", leader=5),
    "formation_potential": lambda: F(
        lambda: formation_potential(_src()), label="hops", sources=CORNER
    ),  # fmt: skip
    "slot_of": lambda: motion(_form("rank"), colour="rank", leader=5),
    # -- macroswarm.swarm: motion
    "align_with_leader": lambda: motion(
        lambda: align_with_leader(mid() == 5, vec(1.0, 0.5, 0.0)), leader=5
    ),  # fmt: skip
    "alignment": lambda: motion(
        lambda: rep(brownian(), lambda v: normalize(v + alignment(v, OneHopNeighbourhood()))),
        radius=15.0,
    ),  # fmt: skip
    "as_point": lambda: motion(lambda: go_to(as_point((20.0, 50.0))), mark=(20.0, 50.0)),
    "brownian": lambda: motion(lambda: brownian(1.0), duration=40.0),
    "centered_circle": lambda: motion(
        lambda: centered_circle(mid() == 5, 12.0, 0.5), leader=5
    ),  # fmt: skip
    "certainty": lambda: F(
        lambda: certainty(consensus_state(_consensus_prefs())), rounds=20, label="certainty 1/(H+1)"
    ),  # fmt: skip
    "cohesion": lambda: motion(
        lambda: cohesion(ZERO, OneHopNeighbourhood()), step=15.0, radius=40.0
    ),  # fmt: skip
    "consensus": lambda: F(lambda: consensus(_consensus_prefs()), rounds=20, label="choice"),
    "consensus_on": lambda: F(lambda: consensus_on(4), rounds=30, label="choice of 4"),
    "consensus_state": lambda: F(
        lambda: consensus_state(_consensus_prefs()).map(lambda p: p[..., 0]),
        rounds=20,
        label="p(option 0)",
    ),  # fmt: skip
    "cucker_smale": lambda: motion(
        lambda: rep(brownian(), lambda v: cucker_smale(v, OneHopNeighbourhood())), radius=15.0
    ),  # fmt: skip
    "explore": lambda: motion(lambda: explore((0.0, 0.0), (60.0, 60.0), 2.0), duration=80.0),
    "form_shape": lambda: motion(
        lambda: form_shape(mid() == 5, ZERO, Circle(10.0), 0.5), leader=5
    ),  # fmt: skip
    "go_to": lambda: motion(lambda: go_to((70.0, 20.0), 1.5), mark=(70.0, 20.0)),
    "is_circle_formed": lambda: motion(
        lambda: {
            "velocity": centered_circle(mid() == 5, 12.0, 0.5),
            "formed": is_circle_formed(mid() == 5, 12.0, 1.0),
        },
        colour="formed",
        leader=5,
    ),  # fmt: skip
    "is_close": lambda: motion(
        lambda: {"velocity": go_to((40.0, 15.0), 1.0), "close": is_close((40.0, 15.0), 15.0)},
        colour="close",
        mark=(40.0, 15.0),
        duration=20.0,
    ),  # fmt: skip
    "is_team_formed": lambda: motion(_team, colour="leader", step=12.0),
    "last_heading": lambda: motion(
        lambda: {
            "velocity": mux(mid() < 8, vec(1.0, 0.0, 0.0), ZERO),
            "heading_x": last_heading(mux(mid() < 8, vec(1.0, 0.0, 0.0), ZERO)).map(
                lambda h: h[..., 0]
            ),
        },
        colour="heading_x",
        duration=20.0,
    ),  # fmt: skip
    "leader_heading": lambda: motion(
        lambda: align_with_leader(
            mid() == 5, leader_heading(mid() == 5, mux(mid() == 5, vec(0.0, 1.0, 0.0), ZERO))
        ),
        leader=5,
    ),  # fmt: skip
    "line": lambda: motion(lambda: line(mid() == 5, 6.0, 0.5), leader=5),
    "maintain_trajectory": lambda: motion(
        lambda: maintain_trajectory(brownian, 10.0), duration=60.0
    ),  # fmt: skip
    "maintain_until": lambda: motion(
        lambda: maintain_until(
            vec(1.0, 0.0, 0.0), sense("position").map(lambda p: p[..., 0] > 40.0)
        ),
        duration=70.0,
    ),  # fmt: skip
    "obstacle_avoidance": lambda: motion(
        _avoid, duration=90.0, environment=_obstacles(), discs=DISCS, mark=(80.0, 80.0)
    ),  # fmt: skip
    "plan": lambda: motion(_plan, duration=120.0, n=3),
    "reynolds": lambda: motion(
        lambda: rep(
            brownian(),
            lambda v: reynolds(v, OneHopNeighbourhood(), OneHopNeighbourhoodWithinRange(6.0)),
        ),
        radius=15.0,
    ),
    "separation": lambda: motion(
        lambda: rep(ZERO, lambda v: separation(v, OneHopNeighbourhoodWithinRange(12.0))),
        step=4.0,
        radius=15.0,
        duration=30.0,
    ),
    "sink_at": lambda: motion(lambda: sink_at(mid() == 5), leader=5),
    "spin_around": lambda: motion(lambda: spin_around(mid() == 5), leader=5),
    "stand_still": lambda: motion(lambda: stand_still(), duration=10.0),
    "team_formation": lambda: motion(_team, colour="leader", step=12.0),
    "team_formation_with_leader": lambda: motion(_team_led, colour="leader", step=12.0),
    "v_shape": lambda: motion(lambda: v_shape(mid() == 5, 6.0, np.pi / 2, 0.5), leader=5),
    "vector_to_leader": lambda: motion(
        lambda: {
            "velocity": ZERO,
            "distance": vector_to_leader(mid() == 5).map(lambda v: np.sqrt((v**2).sum(axis=-1))),
        },
        colour="distance",
        leader=5,
        duration=10.0,
    ),  # fmt: skip
    "vicsek": lambda: motion(
        lambda: rep(brownian(), lambda v: vicsek(v, OneHopNeighbourhood(), alpha=0.2)), radius=15.0
    ),
}


def main(argv: list[str]) -> int:
    """Draw the named blocks' pictures (all without names); ``--check``: check only."""
    cat = _catalogue()
    names = [b.name for b in cat.blocks() if b.kind == "function"]
    missing = sorted(set(names) - set(DEMOS))
    if missing:
        print("blocks without a demo in docs/make_blocks.py:", ", ".join(missing))
        return 1
    if "--check" in argv:
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    chosen = [a for a in argv if not a.startswith("-")] or names
    failed = []
    for name in chosen:
        try:
            fig = DEMOS[name]()
        except Exception as e:  # report every failing demo, then fail
            failed.append(f"{name}: {type(e).__name__}: {e}")
            continue
        tmp = OUT / f".{name}.png.tmp"
        fig.savefig(tmp, dpi=DPI, bbox_inches="tight", format="png")
        plt.close(fig)
        tmp.replace(OUT / f"{name}.png")
        print(f"{name}: {(OUT / f'{name}.png').stat().st_size / 1024:.0f} kB")
    for msg in failed:
        print("FAILED", msg)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""macroswarm.learn, measured: gradient errors, tune vs grid, RL env throughput.

1. ``value_and_grad`` against central finite differences (h = 1e-5, float64) for the
   separation weight (mean nearest distance), Vicsek alpha (order) and the formation gain
   (slot error), at three points each: the relative errors.
2. ``macroswarm tune`` (Adam) against a grid search of equal budget on two scenarios
   (vicsek: alpha → order; line: gain → slot_error). The target is the settled metric of a
   run at a hidden parameter value; a run is within the target when
   ``|metric − target| ≤ 1 % · |target|``. Simulations-to-target: Adam's step count; for the
   grid, the smallest budget K whose regular grid (cell centres) holds a point within it.
3. ``SwarmVectorEnv`` agent-steps/s (one step = one 1 s tick of N = 16 drones) at
   B = 1, 100, 1000 on JAX.

Run: ``python bench/bench_learn.py`` (about 10 minutes on 2 cores). Writes
bench/results/learn.json and bench/results/learn.md.
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from macroswarm.core import normalize, rep  # noqa: E402
from macroswarm.files import write_json  # noqa: E402
from macroswarm.learn import objectives as obj  # noqa: E402
from macroswarm.learn import value_and_grad  # noqa: E402
from macroswarm.learn.envs import SwarmVectorEnv  # noqa: E402
from macroswarm.learn.tune import Objective, tune  # noqa: E402
from macroswarm.scenarios import find  # noqa: E402
from macroswarm.sim import Simulation, deployments  # noqa: E402
from macroswarm.swarm.flocking import cohesion, separation, vicsek  # noqa: E402
from macroswarm.swarm.movement import brownian  # noqa: E402

H = 1e-5


def gradient_checks() -> dict:
    def vicsek_make(th):
        def program():
            return rep(brownian(), lambda v: normalize(vicsek(v, None, th["alpha"], 0.1)))

        grid = deployments.grid((0, 0), (40, 40), step=10, jitter=2.0)
        return Simulation(program, grid, replicas=4, seed=1, radius=200.0, backend="jax")

    def separation_make(th):
        def program():
            return rep(brownian(), lambda v: normalize(cohesion(v) * 0.3 + separation(v) * th["w"]))

        grid = deployments.grid((0, 0), (24, 24), step=6, jitter=1.5)
        return Simulation(program, grid, replicas=4, seed=3, radius=200.0, backend="jax")

    line = find("line")
    base = line.resolve({"size": 3, "step": 20.0, "jitter": 3.0, "radius": 200.0})

    def line_make(th):
        return line.build(dict(base, **th, seed=0, replicas=4, backend="jax", duration=30.0))[0]

    checks = [
        ("separation weight", "w", separation_make, "nearest", obj.nearest, 20.0, [0.3, 0.8, 1.5]),
        ("Vicsek alpha", "alpha", vicsek_make, "order", obj.order, 30.0, [0.2, 0.5, 0.8]),
        (
            "formation gain",
            "gain",
            line_make,
            "slot error",
            obj.slot_error(4),
            30.0,
            [0.15, 0.3, 0.6],
        ),
    ]
    out = {}
    for label, name, make, metric, fn, duration, points in checks:
        for mode in ("forward", "reverse"):
            vg = value_and_grad(make, lambda r: r.metrics["m"][-5:].mean(), duration,
                                metrics={"m": fn}, mode=mode)  # fmt: skip
            t0 = time.perf_counter()
            vg({name: points[0]})
            compile_s = time.perf_counter() - t0
            rows = []
            for x in points:
                _, g = vg({name: x})
                fd = (float(vg({name: x + H})[0]) - float(vg({name: x - H})[0])) / (2 * H)
                rows.append({"x": x, "grad": float(g[name]), "fd": fd,
                             "rel_error": abs(float(g[name]) - fd) / abs(fd)})  # fmt: skip
            out[f"{label} ({mode})"] = {"objective": metric, "duration_s": duration,
                                        "first_call_s": compile_s, "points": rows}  # fmt: skip
            print(label, mode, [f"{r['rel_error']:.1e}" for r in rows], flush=True)
    return out


def tune_vs_grid(budget: int = 20) -> dict:
    cases = [
        ("vicsek", "alpha", 0.02, 0.9, 0.37, "order",
         {"rows": 5, "cols": 5, "radius": 25.0, "epsilon": 0.3}, 60.0, 0.05),
        ("line", "gain", 0.05, 1.0, 0.23, "slot_error",
         {"size": 4, "step": 30.0, "radius": 150.0}, 30.0, 0.05),
    ]  # fmt: skip
    out = {}
    for scenario, name, lo, hi, hidden, metric, sets, duration, lr in cases:
        common = {"steps": 1, "seeds": 4, "sets": sets, "duration": duration}
        ref = tune(scenario, [(name, hidden, hidden + 1e-9)], Objective(metric), method="grid",
                   **common)  # fmt: skip
        target = ref.rows[0]["metric"]
        tol = 0.01 * abs(target)
        goal = Objective(metric, target)
        common["steps"] = budget
        t0 = time.perf_counter()
        adam = tune(scenario, [(name, lo, hi)], goal, method="adam", learning_rate=lr,
                    start={name: lo + 0.1 * (hi - lo)}, tolerance=tol, **common)  # fmt: skip
        adam_s = time.perf_counter() - t0
        grid_at = None
        runs = 0
        t0 = time.perf_counter()
        for k in range(1, budget + 1):
            common["steps"] = k
            g = tune(scenario, [(name, lo, hi)], goal, method="grid", tolerance=tol, **common)
            runs += k
            if g.reached_at is not None:
                grid_at = k
                break
        grid_s = time.perf_counter() - t0
        out[scenario] = {
            "param": name, "range": [lo, hi], "hidden": hidden, "metric": metric,
            "target": target, "tolerance": tol, "budget": budget, "seeds": 4,
            "sets": sets, "duration_s": duration, "learning_rate": lr,
            "adam_runs_to_target": adam.reached_at,
            "adam_best": adam.best, "adam_wall_s": adam_s,
            "adam_trace": [(r["params"][name], r["metric"]) for r in adam.rows],
            "grid_budget_to_target": grid_at, "grid_runs_spent_searching": runs,
            "grid_wall_s": grid_s,
        }  # fmt: skip
        print(scenario, "adam", adam.reached_at, "grid", grid_at, flush=True)
    return out


def env_throughput(sizes=(1, 100, 1000), steps: int = 50) -> dict:
    out = {}
    for b in sizes:
        env = SwarmVectorEnv(b, side=4, horizon=10_000)
        env.reset(seed=0)
        act = np.zeros((b, 16, 2))
        act[..., 0] = 1.0
        t0 = time.perf_counter()
        env.step(act)  # (compiles)
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(steps):
            env.step(act)
        dt = time.perf_counter() - t0
        out[str(b)] = {"replicas": b, "agents": b * 16, "steps": steps, "wall_s": dt,
                       "agent_steps_per_s": b * 16 * steps / dt, "first_step_s": first}  # fmt: skip
        print("B", b, f"{b * 16 * steps / dt:.3g} agent-steps/s", flush=True)
    return out


def markdown(res: dict) -> str:
    lines = ["# macroswarm.learn: measured", "", f"Command: `{res['command']}`  ",
             f"Machine: {res['machine']}", "", "## Gradients vs central finite differences",
             "", "| check | mode | x | gradient | finite difference | relative error |",
             "|---|---|---|---|---|---|"]  # fmt: skip
    for label, c in res["gradients"].items():
        base, mode = label.rsplit(" (", 1)
        for r in c["points"]:
            lines.append(f"| {base} ({c['objective']}) | {mode[:-1]} | {r['x']} | "
                         f"{r['grad']:.6g} | {r['fd']:.6g} | {r['rel_error']:.1e} |")  # fmt: skip
    lines += ["", "## tune (Adam) vs grid search, simulations to target", "",
              "| scenario | parameter | target | Adam: runs to target | grid: budget to target "
              "| Adam wall s | grid wall s |", "|---|---|---|---|---|---|---|"]  # fmt: skip
    for sc, t in res["tune"].items():
        lines.append(f"| {sc} | {t['param']} in {t['range']} (hidden {t['hidden']}) | "
                     f"{t['metric']} = {t['target']:.4g} ± {t['tolerance']:.2g} | "
                     f"{t['adam_runs_to_target']} | {t['grid_budget_to_target']} | "
                     f"{t['adam_wall_s']:.1f} | {t['grid_wall_s']:.1f} |")  # fmt: skip
    lines += ["", "## SwarmVectorEnv throughput (JAX, N = 16 per replica)", "",
              "| B | agents | agent-steps/s |", "|---|---|---|"]  # fmt: skip
    for e in res["envs"].values():
        lines.append(f"| {e['replicas']} | {e['agents']} | {e['agent_steps_per_s']:.3g} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    res = {"command": "python bench/bench_learn.py",
           "machine": f"{platform.processor() or platform.machine()}, CPU only"}  # fmt: skip
    res["envs"] = env_throughput()
    res["gradients"] = gradient_checks()
    res["tune"] = tune_vs_grid()
    out = ROOT / "bench" / "results"
    write_json(out / "learn.json", res)
    text = markdown(res)
    tmp = out / ".learn.md.partial"
    tmp.write_text(text, encoding="utf-8")
    tmp.replace(out / "learn.md")
    print(text)


if __name__ == "__main__":
    main()

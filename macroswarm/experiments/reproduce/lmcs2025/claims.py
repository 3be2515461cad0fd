"""The claims of MacroSwarm (LMCS 2025) Sect. 6, each with the test that decides it.

A claim names what the paper says, the paper's metric it reads, the study and cells it is
measured on, and a check that turns the measured series into a :class:`Finding`: what we
measured (mean ± std over seeds), the per-seed values, and a verdict — ``holds``, ``differs``,
``differs (better)`` or ``not testable`` — with one sentence why.

Verdict rules (no tolerance invented for a test):

- **a difference counts** when the 95 % bootstrap interval of its mean over the seeds
  (:func:`bootstrap_ci`, :data:`N_BOOT` resamples, fixed seed :data:`BOOT_SEED`) excludes zero;
  cells of one study share their seeds, so differences are paired per seed;
- **against the paper's number** x: the bootstrap interval of the measured mean, widened by the
  paper's rounding (half a unit of x's last non-zero digit, :func:`rounding`: 20 % → ±5 %,
  5 m → ±0.5 m, 1000 s → ±500 s), must contain x; an interval entirely on the good side is
  ``differs (better)``, on the bad side ``differs``;
- **times** (formation, recovery) compared within one sample interval count as equal; "later"
  needs more than one sample and an interval above zero;
- **"no misplaced node"**: the paper's error count (``errors``, followers farther than ε from
  the slot the block assigns with perfect communication) is 0 at every sample of the last
  quarter, for every seed;
- a **premise** that fails makes its dependent claim ``not testable``, saying why, rather than
  letting it hold vacuously: a comparison with a cell needs that cell to form (:func:`formed`:
  its error count reaches 0, before T_k for a failure study), "sometimes not at D = 0.4" needs
  every seed to converge at D = 0, the rescue's convergence rows need the ideal teams to reach
  50 ± 5 m; so does a run too short to observe the claim ("the run ends at X s before
  S_k = Y s") or a metric or cell not recorded;
- **collisions**: two drones nearer than :data:`COLLISION_FRACTION` of the separation distance.

The steady state of a cell is the mean over the last quarter of the run (of ``[0, T_k]``
before failures). A row that differs is re-decided on the attribution studies' cells, one
variant at a time (:func:`attribution`), and :func:`cause` names the change that makes it hold.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..report_data import Evidence, MissingError, Series, steady

N_BOOT = 2000
"""Bootstrap resamples of the seeds."""
BOOT_SEED = 20250101
"""The bootstrap's fixed random seed (verdicts are reproducible)."""
COLLISION_FRACTION = 0.1
"""Two drones nearer than this fraction of the separation distance collide (0.5 m at the
rescue's 5 m: about a drone's size), the physical floor of "minimum distance stays > 0"."""

HOLDS, DIFFERS, BETTER, UNTESTABLE = "holds", "differs", "differs (better)", "not testable"
VERDICTS = (HOLDS, DIFFERS, BETTER, UNTESTABLE)


class NotTestableError(MissingError):
    """A premise failed or the run cannot observe the claim (the message says why)."""


@dataclass(frozen=True)
class Finding:
    """What a claim's check found: ``values`` cell label → per-seed values."""

    measured: str
    verdict: str
    why: str
    values: dict[str, list[float]] = field(default_factory=dict)


@dataclass(frozen=True)
class Claim:
    """One claim of Sect. 6.

    Attributes:
        id: short id. family: the experiment family. paper: the claim, in our words.
        figure: the figure's file stem under ``figures/`` (empty: none).
        check: ``check(evidence, context) -> Finding``; context: study name → settings.
        metric: the paper's metric the check reads (the contract's name).
        studies: the studies whose cells it reads (the attribution reruns the first).
    """

    id: str
    family: str
    paper: str
    figure: str
    check: Callable[[Evidence, dict[str, Any]], Finding]
    metric: str = ""
    studies: tuple[str, ...] = ()


# --- the verdict rules ------------------------------------------------------------------------


class Unpaired(tuple):
    """``(b, a)``: per-seed values of two cells run on different seeds; their difference
    ``mean(b) − mean(a)`` is bootstrapped by resampling each cell's seeds on its own."""


class Contrast(tuple):
    """``((sign, values), ...)``: Σ sign · mean(values) over groups of per-seed values run on
    different seeds, bootstrapped by resampling each group on its own (a difference of two
    unpaired differences: the rise of one shape value over its ideal cell minus another's)."""


def contrast(*terms: tuple[float, Any]) -> Contrast:
    """``Σ sign · x`` for ``(sign, x)`` terms, each ``x`` a paired difference (one group), an
    :class:`Unpaired` (two groups) or a :class:`Contrast`."""
    groups: list[tuple[float, np.ndarray]] = []
    for sign, x in terms:
        if isinstance(x, Contrast):
            groups += [(sign * g, v) for g, v in x]
        elif isinstance(x, Unpaired):
            groups += [(sign, np.asarray(x[0], float)), (-sign, np.asarray(x[1], float))]
        else:
            groups.append((sign, np.asarray(x, float)))
    return Contrast(groups)


def diff(sb: Series, xb: Any, sa: Series, xa: Any) -> Any:
    """``xb − xa`` per seed when both cells ran the same seeds (paired), else
    :class:`Unpaired`."""
    xb, xa = np.asarray(xb, float), np.asarray(xa, float)
    same = sb.seeds is not None and sa.seeds is not None and np.array_equal(sb.seeds, sa.seeds)
    return xb - xa if same else Unpaired((xb, xa))


def _mean(x: Any) -> float:
    """The mean of the finite per-seed values (of a difference or contrast: its value)."""
    if isinstance(x, Contrast):
        return float(sum(g * _mean(v) for g, v in x))
    if isinstance(x, Unpaired):
        return _mean(x[0]) - _mean(x[1])
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    return float(np.mean(x)) if x.size else float("nan")


def bootstrap_ci(x: Any, level: float = 0.95) -> tuple[float, float]:
    """The ``level`` bootstrap interval of the mean of the per-seed values ``x`` ``(S,)``
    (non-finite ones dropped; one seed: that value twice); of ``mean(b) − mean(a)`` for an
    :class:`Unpaired` ``(b, a)``; of Σ sign · mean for a :class:`Contrast`."""
    if isinstance(x, Contrast):
        groups = [(g, np.asarray(v, float)) for g, v in x]
        groups = [(g, v[np.isfinite(v)]) for g, v in groups]
        if any(v.size == 0 for _, v in groups):
            return (np.nan, np.nan)
        rng = np.random.default_rng(BOOT_SEED)
        tot = sum(g * v[rng.integers(0, v.size, (N_BOOT, v.size))].mean(axis=1) for g, v in groups)
        q = (1 - level) / 2
        return (float(np.quantile(tot, q)), float(np.quantile(tot, 1 - q)))
    if isinstance(x, Unpaired):
        b, a = (np.asarray(v, float) for v in x)
        b, a = b[np.isfinite(b)], a[np.isfinite(a)]
        if b.size == 0 or a.size == 0:
            return (np.nan, np.nan)
        rng = np.random.default_rng(BOOT_SEED)
        mb = b[rng.integers(0, b.size, (N_BOOT, b.size))].mean(axis=1)
        ma = a[rng.integers(0, a.size, (N_BOOT, a.size))].mean(axis=1)
        q = (1 - level) / 2
        return (float(np.quantile(mb - ma, q)), float(np.quantile(mb - ma, 1 - q)))
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (np.nan, np.nan)
    if x.size == 1:
        return (float(x[0]), float(x[0]))
    rng = np.random.default_rng(BOOT_SEED)
    means = x[rng.integers(0, x.size, (N_BOOT, x.size))].mean(axis=1)
    a = (1 - level) / 2
    return (float(np.quantile(means, a)), float(np.quantile(means, 1 - a)))


def excludes_zero(diff: Any) -> int:
    """+1 / −1 when the bootstrap interval of the mean difference lies above / below zero,
    0 when it includes zero."""
    lo, hi = bootstrap_ci(diff)
    if lo > 0:
        return 1
    if hi < 0:
        return -1
    return 0


def rounding(x: float) -> float:
    """Half a unit of the last non-zero digit of the paper's number ``x`` (20 → 5, 5 → 0.5,
    1000 → 500, 0.2 → 0.05, 2 → 0.5)."""
    x = abs(float(x))
    if x == 0:
        return 0.0
    e = int(np.floor(np.log10(x)))
    while e > -12 and not np.isclose(round(x / 10.0**e) * 10.0**e, x):
        e -= 1
    while np.isclose(round(x / 10.0 ** (e + 1)) * 10.0 ** (e + 1), x):
        e += 1
    return 0.5 * 10.0**e


def against_paper(
    x: Any, paper: float, lower_is_better: bool | None = True, tol: float | None = None
) -> tuple[str, str]:
    """The verdict of per-seed values ``x`` against the paper's number: (verdict, why).

    ``tol``: the paper's rounding (default :func:`rounding` of ``paper``); ``lower_is_better``
    None: a deviation either way differs (a target, not a score)."""
    tol = rounding(paper) if tol is None else tol
    lo, hi = bootstrap_ci(x)
    span = f"95 % interval [{lo:.3g}, {hi:.3g}] vs the paper's {paper:g} ± {tol:g} (its rounding)"
    if lo - tol <= paper <= hi + tol:
        return HOLDS, span + "."
    if lower_is_better is None:
        return DIFFERS, span + "."
    better = (hi + tol < paper) == lower_is_better
    return (BETTER if better else DIFFERS), span + "."


def same_as(diff: Any, what: str) -> tuple[str, str]:
    """ "does not change" (a rise would be worse): holds unless the paired difference's
    interval lies above zero."""
    lo, hi = bootstrap_ci(diff)
    s = f"{what}: {_mean(diff):+.3g}, 95 % interval [{lo:.3g}, {hi:.3g}]"
    if excludes_zero(diff) > 0:
        return DIFFERS, s + " excludes zero."
    return HOLDS, s + (" includes zero." if excludes_zero(diff) == 0 else " (lower).")


def worse_than(diff: Any, what: str) -> tuple[str, str]:
    """ "increases / degrades": holds when the paired difference's interval lies above zero."""
    lo, hi = bootstrap_ci(diff)
    s = f"{what}: {_mean(diff):+.3g}, 95 % interval [{lo:.3g}, {hi:.3g}]"
    sign = excludes_zero(diff)
    if sign > 0:
        return HOLDS, s + " above zero."
    return (BETTER if sign < 0 else DIFFERS), s + (" below zero." if sign < 0 else " includes 0.")


def time_order(d: Any, dt: float, what: str) -> tuple[int, str]:
    """Compare times by their difference ``d`` (later minus earlier, per seed, or
    :class:`Unpaired`): +1 later (interval above zero and the mean gap more than one sample
    interval ``dt``), −1 earlier, 0 equal."""
    lo, hi = bootstrap_ci(d)
    s = f"{what}: {_mean(d):+.0f} s, 95 % interval [{lo:.0f}, {hi:.0f}] s (sample {dt:g} s)"
    if abs(_mean(d)) <= dt:
        return 0, s + ": equal within one sample."
    return excludes_zero(d), s + "."


def observable(end: float, needed: float, what: str) -> None:
    """Raise :class:`NotTestableError` when the run ends (``end`` s) before ``needed`` s."""
    if end < needed:
        raise NotTestableError(f"the run ends at {end:g} s before {what} = {needed:g} s")


# --- reading the evidence ---------------------------------------------------------------------


def ms(x: np.ndarray, unit: str = "", digits: int = 3) -> str:
    """``mean ± std`` of the per-seed values (finite ones; "never" counts shown)."""
    x = np.asarray(x, float)
    fin = x[np.isfinite(x)]
    if fin.size == 0:
        return "never"
    s = f"{np.mean(fin):.{digits}g} ± {np.std(fin, ddof=1) if fin.size > 1 else 0.0:.2g}{unit}"
    if fin.size < x.size:
        s += f" ({x.size - fin.size} of {x.size} seeds never)"
    return s


def _n(s: Series) -> str:
    return f"n = {len(s.values)}, {s.cell}"


def _ctx(ctx: dict[str, Any], study: str) -> dict[str, Any]:
    if study not in ctx:
        raise MissingError(f"study {study} not in this run")
    return ctx[study]


def _mid(ctx: dict[str, Any], study: str) -> tuple[str, Any]:
    """(shape key, the shape value the claims read): the study's ``claim_value`` (line: the
    paper's 10 m; else the middle value)."""
    c = _ctx(ctx, study)
    vals = c["values"]
    return c["shape_key"], c.get("claim_value", vals[len(vals) // 2])


def _dt(s: Series) -> float:
    return float(np.median(np.diff(s.times))) if len(s.times) > 1 else 0.0


def _guard(fn: Callable[[Evidence, dict], Finding]) -> Callable[[Evidence, dict], Finding]:
    def run(ev: Evidence, ctx: dict) -> Finding:
        try:
            return fn(ev, ctx)
        except MissingError as e:
            return Finding("—", UNTESTABLE, f"{e}.")

    run.__wrapped__ = fn  # type: ignore[attr-defined]
    return run


def _fast(ctx: dict, study: str) -> str:
    """A note on a differing V / line / circle cell flown faster than the artifact's ~1 m/s:
    its cause is measured by the row's attribution (the same cells at the artifact's speed and
    range, with the reference controller, at other ε; :func:`attribution`)."""
    speed = ctx.get(study, {}).get("max_speed")
    fam = study.split("-")[0]
    if speed is None or speed <= 1.0 or fam not in ("v", "line", "circle"):
        return ""
    if f"attr-{fam}" not in ctx:
        return f" (flown at {speed:g} m/s; the attribution runs in the full paper preset.)"
    return f" (flown at {speed:g} m/s: see the row's attribution.)"


def _settle(s: Series, level: np.ndarray, tol: np.ndarray, after: float = 0.0) -> np.ndarray:
    """``(S,)`` per seed: the first time ≥ ``after`` from which ``|value − level| ≤ tol`` holds
    to the end, minus ``after`` (s); inf when never."""
    out = np.full(len(s.values), np.inf)
    w = s.times >= after
    t = s.times[w]
    for i, row in enumerate(s.values[:, w]):  # per seed (a handful), not per device
        bad = np.nonzero(~(np.abs(row - level[i]) <= tol[i] + 1e-12))[0]
        if len(bad) == 0:
            out[i] = t[0] - after if len(t) else np.inf
        elif bad[-1] + 1 < len(t):
            out[i] = t[bad[-1] + 1] - after
    return out


def _band(s: Series, until: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Per seed: the centre and half the width of the range of the values over the steady
    window (the last quarter of the run, or of ``[0, until]``): the seed's own fluctuation,
    every sample of the window inside."""
    end = s.times[-1] if until is None else until
    w = (s.times >= end * 0.75) & (s.times <= end)
    if not w.any():
        w = s.times <= end
    v = s.values[:, w]
    hi, lo = np.nanmax(v, axis=1), np.nanmin(v, axis=1)
    return (hi + lo) / 2, (hi - lo) / 2


def formation_time(s: Series) -> np.ndarray:
    """``(S,)`` s: when each seed enters, for good, the band of its steady last quarter."""
    level, half = _band(s)
    return _settle(s, level, half)


def recovery_time(s: Series, t_k: float) -> tuple[np.ndarray, np.ndarray]:
    """``(S,)`` s after T_k: when each seed is back, for good, within its own fluctuation
    (the wider half-range of the windows before T_k and at the end) of its level before
    T_k; and that level."""
    before, hb = _band(s, until=t_k)
    _, he = _band(s)
    return _settle(s, before, np.maximum(hb, he), after=t_k), before


def _f(measured: str, verdict_why: tuple[str, str], values: dict, extra: str = "") -> Finding:
    v, why = verdict_why
    return Finding(measured, v, why + extra, {k: [float(x) for x in a] for k, a in values.items()})


# --- formation checks -------------------------------------------------------------------------


def formed(ev: Evidence, study: str, until: float | None = None, **where: Any) -> bool:
    """The premise of a comparison with a cell: it forms — the paper's error count reaches 0
    at some sample (before ``until``, s) in every seed ("no misplaced node after the
    transient"). Raises :class:`NotTestableError` when it does not; a study that records no
    error count (the separation: no slots) has no such premise. Returns whether the error
    count was checked."""
    try:
        s = ev.series(study, "errors", **where)
    except MissingError as e:
        if "not recorded" in str(e):
            return False
        raise
    w = s.times <= (s.times[-1] if until is None else until)
    ok = np.any(s.values[:, w] == 0, axis=1)
    if not ok.all():
        when = "" if until is None else f" before {until:g} s"
        raise NotTestableError(
            f"premise failed: at {s.cell} the formation never forms{when} in {int((~ok).sum())} "
            f"of {ok.size} seed(s) (its error count never reaches 0)"
        )
    return True


def _cell(key: str, v: Any, d: float, p: float) -> dict[str, Any]:
    return {key: v, "loss": d, "noise": p}


def no_misplaced(study: str, every_value: bool = True) -> Callable:
    """Ideal cell(s): the paper's error count is 0 at every steady sample of every seed."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        c = _ctx(ctx, study)
        key = c["shape_key"]
        vals = [x for x in c["values"] if x in ev.values_of(study, key)] if every_value else []
        vals = vals or [_mid(ctx, study)[1]]
        rows, bad, values = [], [], {}
        for x in vals:
            s = ev.series(study, "errors", **_cell(key, x, 0.0, 0.0))
            w = s.times >= s.times[-1] * 0.75
            worst = np.nanmax(s.values[:, w], axis=1)
            values[s.cell] = worst
            rows.append(f"{key} {x:g}: {ms(worst)}")
            if np.any(worst > 0):
                bad.append(f"{key} {x:g}")
        m = "largest error count in the last quarter, ideal: " + "; ".join(rows)
        if not bad:
            return _f(
                m, (HOLDS, "no follower is misplaced in the steady state of any seed."), values
            )
        return _f(m, (DIFFERS, f"misplaced followers remain at {', '.join(bad)}."), values)

    return check


def unchanged_below(study: str, axis: str, vals: list[float], metric: str = "error_fraction"):
    """ "``axis`` (D or P) does not destabilise the formation below the threshold": each of
    ``vals`` vs the ideal cell, paired per seed (the other axis at 0)."""
    other = "noise" if axis == "loss" else "loss"

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        b0 = ev.series(study, metric, **{key: v, axis: 0.0, other: 0.0})
        base = steady(b0)
        present = [x for x in vals if x in ev.values_of(study, axis)]
        if not present:
            raise MissingError(f"no {Evidence.NAMES[axis]} in {vals} in this run of {study}")
        rows, values, verdict, whys = [], {}, HOLDS, []
        for x in present:
            s = ev.series(study, metric, **{key: v, axis: x, other: 0.0})
            d = diff(s, steady(s), b0, base)
            values[s.cell] = steady(s)
            verd, why = same_as(d, f"{Evidence.NAMES[axis]} = {x:g} minus ideal")
            rows.append(f"{Evidence.NAMES[axis]} = {x:g}: {ms(steady(s))}")
            whys.append(why)
            if verd == DIFFERS:
                verdict = DIFFERS
        m = f"steady {metric} {'; '.join(rows)} vs {ms(base)} ideal ({key} = {v:g})"
        return _f(m, (verdict, " ".join(whys)), values, _fast(ctx, study) * (verdict != HOLDS))

    return check


def worse_at(study: str, cells: list[tuple[float, float]], metric: str = "error_fraction"):
    """ "beyond the threshold instability increases": each (D, P) of ``cells`` worse than the
    ideal cell (paired per seed); absent cells are skipped, none present is not testable."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        b0 = ev.series(study, metric, **_cell(key, v, 0.0, 0.0))
        base = steady(b0)
        rows, values, whys, verdicts = [], {}, [], []
        for d, p in cells:
            try:
                s = ev.series(study, metric, **_cell(key, v, d, p))
            except MissingError:
                continue
            values[s.cell] = steady(s)
            verd, why = worse_than(
                diff(s, steady(s), b0, base), f"D = {d:g}, P = {p:g} minus ideal"
            )
            rows.append(f"D = {d:g}, P = {p:g}: {ms(steady(s))}")
            whys.append(why)
            verdicts.append(verd)
        if not rows:
            raise MissingError(f"none of the cells {cells} in this run of {study}")
        verdict = HOLDS if all(x == HOLDS for x in verdicts) else DIFFERS
        m = f"steady {metric} {'; '.join(rows)} vs {ms(base)} ideal ({key} = {v:g})"
        return _f(m, (verdict, " ".join(whys)), values)

    return check


def near(study: str, metric: str, d: float, p: float, paper: float, target: str | None = None):
    """The steady ``metric`` (or ``|metric − shape value|`` when ``target`` names it) at (D, P)
    against the paper's number."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        s = ev.series(study, metric, **_cell(key, v, d, p))
        x = steady(s)
        label = metric
        if target == "value":
            x, label = np.abs(x - float(v)), f"|{metric} − {v:g}|"
        m = f"steady {label} {ms(x)} ({_n(s)})"
        if target == "value":  # how much of it the ideal cell has already
            try:
                i = ev.series(study, metric, **_cell(key, v, 0.0, 0.0))
                m += f"; ideal cell {ms(np.abs(steady(i) - float(v)))}"
            except MissingError:
                pass
        return _f(m, against_paper(x, paper), {s.cell: x}, _fast(ctx, study))

    return check


def shape_trend(study: str, metric: str, faster_when: str, deviation: bool = False):
    """ "tighter V / bigger separation: faster and more stable": in the ideal cells, ordered so
    that the paper's better shape comes last, the formation time and the steady value of
    ``metric`` (``deviation``: ``|metric − shape value|``) must not increase."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        c = _ctx(ctx, study)
        key = c["shape_key"]
        vals = list(c.get("angles", c["values"]))
        present = sorted(x for x in set(vals) if x in ev.values_of(study, key))
        if len(present) < 2:
            raise MissingError(f"one shape value only in this run ({key} = {present})")
        # the paper's better shape last: larger `sweep` (tighter V), smaller `opening`,
        # larger separation distance
        if faster_when == "smaller":
            present.reverse()
        ts, es, ss, values, rows = [], [], [], {}, []
        for x in present:
            formed(ev, study, **_cell(key, x, 0.0, 0.0))
            s = ev.series(study, metric, **_cell(key, x, 0.0, 0.0))
            t = formation_time(s)
            e = steady(s)
            if deviation:
                e = np.abs(e - float(x))
            if not np.all(np.isfinite(t)):
                raise NotTestableError(f"premise failed: {key} {x:g} never forms (ideal cell)")
            ts.append(t)
            es.append(e)
            ss.append(s)
            values[s.cell] = t
            rows.append(f"{key} {x:g}: forms at {ms(t, ' s')}, steady {ms(e)}")
        dt = _dt(s)
        pairs = list(zip(range(len(ss)), range(1, len(ss)), strict=False))
        orders = [time_order(diff(ss[j], ts[j], ss[i], ts[i]), dt, "") for i, j in pairs]
        worse = [excludes_zero(diff(ss[j], es[j], ss[i], es[i])) for i, j in pairs]
        faster = all(o[0] < 0 for o in orders)
        stabler = all(w <= 0 for w in worse)
        m = "; ".join(rows)
        why = (
            f"towards the paper's better shape the formation time changes by "
            f"{[round(_mean(diff(ss[j], ts[j], ss[i], ts[i]))) for i, j in pairs]} s "
            f"(sample {dt:g} s), the steady {metric} by "
            f"{[round(_mean(diff(ss[j], es[j], ss[i], es[i])), 3) for i, j in pairs]}."
        )
        return _f(m, (HOLDS if faster and stabler else DIFFERS, why), values)

    return check


def _steady_targets(
    ev: Evidence,
    study: str,
    key: str,
    present: list,
    metric: str,
    target: Callable[[Any], float],
    tol: Callable[[Any], float | None],
    show: Callable[[Any, np.ndarray], str],
) -> tuple[list[str], tuple[str, str], dict]:
    """The ideal cell of every shape value ``x`` of ``present``: its steady ``metric`` against
    the paper's ``target(x)`` ± ``tol(x)`` (None: its rounding, :func:`against_paper`).
    Returns the rows (``show(x, steady)`` each), (verdict, why) — holds when every value
    holds — and the per-seed values per cell."""
    rows, values, verdicts, whys = [], {}, [], []
    for x in present:
        s = ev.series(study, metric, **_cell(key, x, 0.0, 0.0))
        a = steady(s)
        verd, why = against_paper(a, target(x), None, tol(x))
        verdicts.append(verd)
        whys.append(f"{key} {x:g}: {why}")
        rows.append(f"{key} {x:g}: {show(x, a)}")
        values[s.cell] = a
    verdict = HOLDS if all(v == HOLDS for v in verdicts) else DIFFERS
    return rows, (verdict, " ".join(whys)), values


def v_target(study: str = "v-dp") -> Callable:
    """ "consistent achievement of the target angle across various scenarios": in the ideal
    cell of every V angle of the run, the steady α (°) against the angle the V's parameter
    sets: each arm ``sweep / 2`` behind the line perpendicular to the heading (``opening``:
    (180° − opening) / 2), within the paper's rounding of its angle, halved (60° ± 5° →
    30° ± 2.5°)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        c = _ctx(ctx, study)
        key = c["shape_key"]
        vals = sorted(set(c.get("angles", [])) | set(c["values"]))
        present = [x for x in vals if x in ev.values_of(study, key)]
        if not present:
            raise MissingError(f"no V angle of {vals} in this run of {study}")

        def target(x: float) -> float:
            return x / 2 if key == "sweep" else (180.0 - x) / 2

        rows, verdict_why, values = _steady_targets(
            ev, study, key, present, "alpha", target, lambda x: rounding(x) / 2,
            lambda x, a: f"α {ms(a, '°')} (target {target(x):g}°)",
        )  # fmt: skip
        return _f("steady α, ideal: " + "; ".join(rows), verdict_why, values)

    return check


def sep_ideal(study: str = "separation-dp") -> Callable:
    """ "Under ideal conditions [...] the drones achieved the desired formation" (the evolution
    of δ̄): the steady δ̄ of every separation distance s of the run, ideal cell, against s within
    the paper's rounding of s (60 m ± 5 m)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key = _ctx(ctx, study)["shape_key"]
        present = ev.values_of(study, key)
        if not present:
            raise MissingError(f"no separation distance in this run of {study}")
        rows, verdict_why, values = _steady_targets(
            ev, study, key, present, "delta", float, lambda x: None,
            lambda x, d: f"δ̄ {ms(d, ' m')}",
        )  # fmt: skip
        return _f("steady δ̄, ideal: " + "; ".join(rows), verdict_why, values)

    return check


def sep_resilient(study: str = "separation-dp") -> Callable:
    """ "the formation proved resilient to both message loss and perception noise, even when
    combined. However, with a very high message loss rate (D=0.7) and significant perception
    error (P=10), the formation degraded considerably": the steady ``|δ̄ − s|`` at D = 0.7,
    P = 10 above that of every other cell of the run with D or P > 0 (paired per seed)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        worst = ev.series(study, "delta", **_cell(key, v, 0.7, 10.0))
        xw = np.abs(steady(worst) - float(v))
        cells = [
            (d, p)
            for d in ev.values_of(study, "loss")
            for p in ev.values_of(study, "noise")
            if (d, p) not in ((0.0, 0.0), (0.7, 10.0))
        ]
        rows, values, whys, ok = [], {worst.cell: xw}, [], True
        for d, p in cells:
            try:
                s = ev.series(study, "delta", **_cell(key, v, d, p))
            except MissingError:
                continue
            x = np.abs(steady(s) - float(v))
            verd, why = worse_than(
                diff(worst, xw, s, x), f"D 0.7 + P 10 minus D = {d:g}, P = {p:g}"
            )
            ok &= verd == HOLDS
            rows.append(f"D = {d:g}, P = {p:g}: {ms(x, ' m')}")
            whys.append(why)
            values[s.cell] = x
        if not rows:
            raise MissingError(f"no cell with D or P > 0 besides D = 0.7, P = 10 in {study}")
        m = f"steady |δ̄ − {v:g}| {ms(xw, ' m')} at D = 0.7, P = 10; " + "; ".join(rows)
        return _f(m, (HOLDS if ok else DIFFERS, " ".join(whys)), values)

    return check


LOSS_TRANSIENT = {"v-dp": "error_fraction", "separation-dp": "delta", "line-dp": "error_fraction",
                  "circle-dp": "error_fraction"}  # fmt: skip
"""The metric whose formation time each D × P study's "longer transient" row compares."""


@_guard
def loss_transient(ev: Evidence, ctx: dict) -> Finding:
    """Caption of Fig. "depth-message-loss": "In all structures, the message loss introduces a
    longer transient phase": per shape, the formation time at the lowest D > 0 of the run
    (P = 0) later than at D = 0 (by more than one sample; paired per seed)."""
    rows, values, ok, seen = [], {}, True, False
    for study, metric in LOSS_TRANSIENT.items():
        if not ev.has(study) or study not in ctx:
            continue
        key, v = _mid(ctx, study)
        losses = [d for d in ev.values_of(study, "loss") if d > 0]
        if not losses:
            continue
        try:
            b = ev.series(study, metric, **_cell(key, v, losses[0], 0.0))
        except MissingError:
            continue
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        formed(ev, study, **_cell(key, v, losses[0], 0.0))
        a = ev.series(study, metric, **_cell(key, v, 0.0, 0.0))
        ta, tb = formation_time(a), formation_time(b)
        if not (np.all(np.isfinite(ta)) and np.all(np.isfinite(tb))):
            raise NotTestableError(f"premise failed: {study} does not form at D = 0 or D > 0")
        order, why = time_order(diff(b, tb, a, ta), _dt(a), f"{study} D = {losses[0]:g} minus 0")
        ok &= order > 0
        seen = True
        rows.append(why)
        values[f"{study} {a.cell}"], values[f"{study} {b.cell}"] = ta, tb
    if not seen:
        raise MissingError("no D × P study with an ideal and a lossy cell (P = 0) in this run")
    why = "every shape forms later with loss." if ok else "not every shape forms later."
    return _f("formation time: " + " ".join(rows), (HOLDS if ok else DIFFERS, why), values)


def _failure(ev: Evidence, ctx: dict, study: str) -> tuple[str, Any, float, list]:
    c = _ctx(ctx, study)
    ks = ev.values_of(study, "failure_fraction")
    if not ks:
        raise MissingError(f"no failure cell in this run of {study}")
    return c["shape_key"], _mid(ctx, study)[1], float(c["failure_at"]), ks


def disturbed(s: Series, t_k: float) -> np.ndarray:
    """``(S,)`` bool per seed: some sample after T_k leaves the band of the seed's level before
    T_k (the wider half-range of the windows before T_k and at the end)."""
    before, hb = _band(s, until=t_k)
    _, he = _band(s)
    after = s.values[:, s.times > t_k]
    tol = np.maximum(hb, he)[:, None] + 1e-12
    return np.any(~(np.abs(after - before[:, None]) <= tol), axis=1)


def _recoveries(s: Series, t_k: float, within: float | None, settled: bool = False) -> np.ndarray:
    """``(S,)`` per seed: the recovery time after T_k (:func:`recovery_time`), after the
    premises. ``settled``: the formation is known to be in place before T_k (its error count
    reached 0: :func:`formed`); otherwise — a metric with no error count, the separation's δ̄ —
    the level of the last quarter before T_k must not have moved from the quarter before it
    by more than the seed's own fluctuation there (half its range), else the recovery would
    be measured against a level still changing."""
    r, before = recovery_time(s, t_k)
    if not np.any(s.times < t_k):
        raise NotTestableError(f"premise failed: no sample before T_k = {t_k:g} s")
    if not settled:
        drift = steady(s, until=t_k) - steady(s, until=0.75 * t_k)
        excess = np.abs(drift) - _band(s, until=t_k)[1]
        if excludes_zero(excess) > 0:
            lo, hi = bootstrap_ci(excess)
            raise NotTestableError(
                f"premise failed: at {s.cell} the formation is still settling at T_k = "
                f"{t_k:g} s (the quarter before T_k minus the one before: {_mean(drift):+.3g}, "
                f"beyond the seeds' own fluctuation by {_mean(excess):.3g}, 95 % interval "
                f"[{lo:.3g}, {hi:.3g}])"
            )
    if not np.all(np.isfinite(r)):
        need = t_k + (within + rounding(within) if within else 0.0)
        observable(float(s.times[-1]), need, "T_k + the paper's recovery time")
    return r


def recovers(study: str, within: float | None, metric: str, every_value: bool = False):
    """ "recovers within ``within`` s after T_k" (None: "recovers", no time given): per seed
    the time after T_k from which ``metric`` stays within the seed's own fluctuation of its
    level before T_k; the mean for the slowest K against the paper's time. Premise: the
    formation is in place before T_k (the level before T_k is the steady one)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v, t_k, ks = _failure(ev, ctx, study)
        vals = [v]
        if every_value:
            vals = [x for x in ev.values_of(study, key)] or [v]
        rows, values, worst = [], {}, None
        for x in vals:
            for k in ks:
                ok = formed(ev, study, t_k, **{key: x, "failure_fraction": k})
                s = ev.series(study, metric, **{key: x, "failure_fraction": k})
                r = _recoveries(s, t_k, within, settled=ok)
                values[s.cell] = r
                rows.append(f"{key} {x:g}, K = {k:g}: {ms(r, ' s')}")
                if worst is None or np.nanmean(np.where(np.isfinite(r), r, np.inf)) > np.mean(
                    np.where(np.isfinite(worst), worst, np.inf)
                ):
                    worst = r
        m = f"{metric} recovery after T_k = {t_k:g} s: " + "; ".join(rows)
        if not np.any(np.isfinite(worst) & (worst > 0)):
            m += f" (back within one sample, {_dt(s):g} s)"
        if not np.all(np.isfinite(worst)):
            return _f(m, (DIFFERS, "some seed never recovers before the run ends."), values)
        if within is None:
            return _f(m, (HOLDS, "every seed of every cell recovers before the run ends."), values)
        return _f(m, against_paper(worst, within), values, " (the slowest cell)")

    return check


def kd_moderate(study: str, metric: str = "error_fraction") -> Callable:
    """Caption (failures and loss): "resilience to moderate message loss (e.g., D=0.2),
    exhibiting a longer convergence time but ultimately achieving the desired shape": with
    failures, D = 0.2 (else the lowest 0 < D < 0.4) recovers after T_k later than D = 0 (by
    more than one sample) and ends at D = 0's steady value (paired per seed)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v, t_k, ks = _failure(ev, ctx, study)
        losses = [d for d in ev.values_of(study, "loss") if 0 < d < 0.4]
        if not losses:
            raise MissingError(f"no moderate D (0 < D < 0.4) in this run of {study}")
        d = 0.2 if 0.2 in losses else losses[0]
        k = ks[len(ks) // 2]
        ok = all(
            formed(ev, study, t_k, **{key: v, "failure_fraction": k, "loss": dd}) for dd in (0.0, d)
        )
        a = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": 0.0})
        b = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": d})
        verd, why = same_as(
            diff(b, steady(b), a, steady(a)), f"steady {metric} at D = {d:g} minus D = 0"
        )
        ra, rb = _recoveries(a, t_k, None, ok), _recoveries(b, t_k, None, ok)
        m = (
            f"K = {k:g}: steady {metric} {ms(steady(b))} at D = {d:g}, {ms(steady(a))} at "
            f"D = 0; recovery after T_k {ms(rb, ' s')} at D = {d:g}, {ms(ra, ' s')} at D = 0"
        )
        values = {a.cell: steady(a), b.cell: steady(b)}
        if not (np.all(np.isfinite(ra)) and np.all(np.isfinite(rb))):
            return _f(m, (DIFFERS, why + " Some seed never recovers."), values)
        order, twhy = time_order(diff(b, rb, a, ra), _dt(a), f"recovery at D = {d:g} minus D = 0")
        later = order > 0
        verdict = HOLDS if verd == HOLDS and later else DIFFERS
        extra = "" if later else " Not a longer convergence."
        return _f(m, (verdict, f"{why} {twhy}{extra}"), values)

    return check


def kd_high(study: str, metric: str = "error_fraction") -> Callable:
    """Caption: "higher message loss (D=0.4 and D=0.7) results in increased positional errors
    (V and line formations)": with failures, the steady ``metric`` at D = 0.4 and at D = 0.7
    (those in the run) above D = 0's (paired per seed)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v, t_k, ks = _failure(ev, ctx, study)
        high = [d for d in (0.4, 0.7) if d in ev.values_of(study, "loss")]
        if not high:
            raise MissingError(f"neither D = 0.4 nor D = 0.7 in this run of {study}")
        k = ks[len(ks) // 2]
        formed(ev, study, t_k, **{key: v, "failure_fraction": k, "loss": 0.0})
        a = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": 0.0})
        rows, whys, values, ok = [], [], {a.cell: steady(a)}, True
        for d in high:
            b = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": d})
            verd, why = worse_than(
                diff(b, steady(b), a, steady(a)), f"steady {metric} at D = {d:g} minus D = 0"
            )
            ok &= verd == HOLDS
            whys.append(why)
            rows.append(f"{ms(steady(b))} at D = {d:g}")
            values[b.cell] = steady(b)
        m = f"K = {k:g}: steady {metric} {'; '.join(rows)}; {ms(steady(a))} at D = 0"
        return _f(m, (HOLDS if ok else DIFFERS, " ".join(whys)), values)

    return check


def kd_extreme(metric: str = "error_fraction") -> Callable:
    """Caption: "Even at the highest loss rate (D=0.7), a pattern is formed, albeit with
    significant positional inaccuracies": with failures at D = 0.7, for V, line and circle, the
    steady error fraction above D = 0's (inaccuracies) and below 1 (a pattern: some followers
    in their slots), both paired / bootstrapped over the seeds."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        rows, whys, values, ok, seen = [], [], {}, True, False
        for fam in ("v", "line", "circle"):
            study = f"{fam}-kd"
            if not ev.has(study) or 0.7 not in ev.values_of(study, "loss"):
                continue
            key, v, t_k, ks = _failure(ev, ctx, study)
            k = ks[len(ks) // 2]
            formed(ev, study, t_k, **{key: v, "failure_fraction": k, "loss": 0.0})
            a = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": 0.0})
            b = ev.series(study, metric, **{key: v, "failure_fraction": k, "loss": 0.7})
            worse, why = worse_than(diff(b, steady(b), a, steady(a)), f"{fam}: D = 0.7 minus 0")
            below = bootstrap_ci(steady(b))[1] < 1.0
            ok &= worse == HOLDS and below
            seen = True
            whys.append(why + ("" if below else " No follower in place (no pattern)."))
            rows.append(f"{fam} {ms(steady(b))} at D = 0.7, {ms(steady(a))} at D = 0")
            values[f"{study} {b.cell}"], values[f"{study} {a.cell}"] = steady(b), steady(a)
        if not seen:
            raise MissingError("no K × D study with D = 0.7 in this run")
        m = f"steady {metric} with failures: " + "; ".join(rows)
        return _f(m, (HOLDS if ok else DIFFERS, " ".join(whys)), values)

    return check


def stable_at(study: str, d: float, p: float, metric: str, value: Any = None) -> Callable:
    """ "a stable formation at (D, P)": the steady ``metric`` does not grow (last quarter vs the
    quarter before, paired per seed)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        v = v if value is None else value
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        s = ev.series(study, metric, **_cell(key, v, d, p))
        last, prev = steady(s), steady(s, until=s.times[-1] * 0.75)
        verd, why = same_as(last - prev, f"{metric} last quarter minus the quarter before")
        m = f"steady {metric} {ms(last)} ({_n(s)})"
        return _f(m, (verd, why), {s.cell: last}, _fast(ctx, study) * (verd != HOLDS))

    return check


def combined_worse(study: str, d: float, p: float, metric: str = "error_fraction"):
    """ "the combined effect of D and P significantly destabilises": (D, P) worse than D alone
    and P alone (paired)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, study)
        formed(ev, study, **_cell(key, v, 0.0, 0.0))
        both = ev.series(study, metric, **_cell(key, v, d, p))
        values, whys, ok = {both.cell: steady(both)}, [], True
        for dd, pp in ((d, 0.0), (0.0, p)):
            try:
                one = ev.series(study, metric, **_cell(key, v, dd, pp))
            except MissingError:
                continue
            verd, why = worse_than(
                diff(both, steady(both), one, steady(one)), f"minus D = {dd:g}, P = {pp:g}"
            )
            whys.append(why)
            ok &= verd == HOLDS
            values[one.cell] = steady(one)
        if not whys:
            raise MissingError(f"neither D = {d:g} alone nor P = {p:g} alone in {study}")
        m = f"steady {metric} {ms(steady(both))} at D = {d:g}, P = {p:g}"
        return _f(m, (HOLDS if ok else DIFFERS, " ".join(whys)), values)

    return check


def smaller_less_affected(study: str, d: float, p: float, metric: str = "error_fraction"):
    """Line: "the impact [of D and P] is less pronounced with smaller inter-node distances":
    the rise over the ideal cell at (D, P) grows with the spacing (smallest vs largest)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key = _ctx(ctx, study)["shape_key"]
        vals = sorted(ev.values_of(study, key))
        if len(vals) < 2:
            raise MissingError(f"one spacing only in this run ({key} = {vals})")
        rise = {}
        for x in (vals[0], vals[-1]):
            formed(ev, study, **_cell(key, x, 0.0, 0.0))
            s = ev.series(study, metric, **_cell(key, x, d, p))
            s0 = ev.series(study, metric, **_cell(key, x, 0.0, 0.0))
            rise[x] = diff(s, steady(s), s0, steady(s0))
        delta = contrast((1.0, rise[vals[-1]]), (-1.0, rise[vals[0]]))
        verd = worse_than(delta, f"rise at {vals[-1]:g} minus {vals[0]:g}")
        m = "; ".join(f"{key} {x:g}: rise {_mean(r):+.3g}" for x, r in rise.items())
        values = {}
        for x, r in rise.items():
            for i, (_, v) in enumerate(contrast((1.0, r))):
                values[f"{key} = {x:g}" + ("" if i == 0 else " (ideal)")] = v
        return _f(m, verd, values)

    return check


CONTRADICTION = (
    " The paper contradicts itself here (text: robust, minimal deviation; caption of Fig. "
    '"depth-errors-both": strongly affected, ~10 errors out of 50 drones): both are tested.'
)


def circle_dp(text: bool) -> Callable:
    """The circle at D = 0.4, P = 10. The text: "robust [...] exhibiting low error and minimal
    deviation from the desired formation even with substantial message loss (0.4) and
    perception noise (10.0)" (``text``: ``|ρ̄ − r|`` not above the ideal cell's, paired); a
    caption: "also the circle formation is strongly affected (~10 errors out of 50 drones)"
    (the steady error count against the paper's 10)."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        key, v = _mid(ctx, "circle-dp")
        formed(ev, "circle-dp", **_cell(key, v, 0.0, 0.0))
        if not text:
            s = ev.series("circle-dp", "errors", **_cell(key, v, 0.4, 10.0))
            x = steady(s)
            m = f"steady error count {ms(x)} (the paper: ~10 of its 50 drones; {_n(s)})"
            return _f(
                m, against_paper(x, 10.0), {s.cell: x}, CONTRADICTION + _fast(ctx, "circle-dp")
            )
        a = ev.series("circle-dp", "rho_bar", **_cell(key, v, 0.0, 0.0))
        b = ev.series("circle-dp", "rho_bar", **_cell(key, v, 0.4, 10.0))
        ea, eb = np.abs(steady(a) - float(v)), np.abs(steady(b) - float(v))
        what = "|ρ̄ − r| at D = 0.4, P = 10 minus ideal"
        verd = same_as(diff(b, eb, a, ea), what)
        m = f"|ρ̄ − {v:g}| {ms(eb, ' m')} at D = 0.4, P = 10, {ms(ea, ' m')} ideal"
        extra = CONTRADICTION + _fast(ctx, "circle-dp") * (verd[0] != HOLDS)
        return _f(m, verd, {a.cell: ea, b.cell: eb}, extra)

    return check


# --- sizes ------------------------------------------------------------------------------------

_SIZES = ("sizes-v", "sizes-line", "sizes-circle")


@_guard
def sizes_correct(ev: Evidence, ctx: dict) -> Finding:
    """8×8 and 9×9 reach their correct positions: no misplaced follower in the steady state."""
    rows, bad, values = [], [], {}
    present = [n for n in _SIZES if ev.has(n)]
    if not present:
        raise MissingError("no size study in this run")
    for n in present:
        for size in ev.values_of(n, "size"):
            s = ev.series(n, "errors", size=size)
            w = s.times >= s.times[-1] * 0.75
            worst = np.nanmax(s.values[:, w], axis=1)
            values[f"{n} {s.cell}"] = worst
            rows.append(f"{n[6:]} {int(size)}×{int(size)}: {ms(worst)}")
            if np.any(worst > 0):
                bad.append(f"{n[6:]} {int(size)}×{int(size)}")
    m = "largest error count in the last quarter: " + "; ".join(rows)
    if not bad:
        return _f(m, (HOLDS, "every size and shape ends with no follower misplaced."), values)
    return _f(m, (DIFFERS, f"{', '.join(bad)} keep misplaced followers."), values)


@_guard
def sizes_longer(ev: Evidence, ctx: dict) -> Finding:
    """ "even with increased time due to the larger spatial extent": the formation time (of the
    error fraction) grows with the lattice size, per shape (smallest vs largest size)."""
    rows, values, ok = [], {}, True
    for n in _SIZES:
        sizes = ev.values_of(n, "size")
        if len(sizes) < 2:
            continue
        formed(ev, n, size=sizes[0])
        formed(ev, n, size=sizes[-1])
        a = ev.series(n, "error_fraction", size=sizes[0])
        b = ev.series(n, "error_fraction", size=sizes[-1])
        ta, tb = formation_time(a), formation_time(b)
        if not (np.all(np.isfinite(ta)) and np.all(np.isfinite(tb))):
            raise NotTestableError(f"premise failed: {n} does not form at every size")
        order, why = time_order(
            diff(b, tb, a, ta), _dt(a), f"{n[6:]} {int(sizes[-1])} minus {int(sizes[0])}"
        )
        rows.append(why)
        ok &= order > 0
        values[f"{n} {a.cell}"], values[f"{n} {b.cell}"] = ta, tb
    if not rows:
        raise MissingError("fewer than two sizes per shape in this run")
    why = "every shape forms later at the larger size." if ok else "not every shape is slower."
    return _f("formation time: " + " ".join(rows), (HOLDS if ok else DIFFERS, why), values)


@_guard
def sizes_less_stable(ev: Evidence, ctx: dict) -> Finding:
    """Line: "larger formations tend to be less stable": the steady error fraction of the
    largest size above the smallest's (paired)."""
    sizes = ev.values_of("sizes-line", "size")
    if len(sizes) < 2:
        raise MissingError("fewer than two line sizes in this run")
    formed(ev, "sizes-line", size=sizes[0])
    a = ev.series("sizes-line", "error_fraction", size=sizes[0])
    b = ev.series("sizes-line", "error_fraction", size=sizes[-1])
    verd = worse_than(diff(b, steady(b), a, steady(a)), f"{int(sizes[-1])}² minus {int(sizes[0])}²")
    m = f"steady error fraction {ms(steady(b))} at {int(sizes[-1])}², {ms(steady(a))} smallest"
    return _f(m, verd, {a.cell: steady(a), b.cell: steady(b)})


# --- consensus --------------------------------------------------------------------------------


def _on_leader(ev: Evidence, loss: float) -> tuple[np.ndarray, Series]:
    s = ev.series("consensus", "on_leader", loss=loss)
    return s.values[:, -1] >= 1.0 - 1e-9, s


def _four_connected(ctx: dict) -> str:
    """Why the consensus splits where the range links each drone to its 4 side neighbours only
    (measured, docs/reproduction.md), or "" where it does not."""
    c = ctx.get("consensus", {})
    r, step = c.get("radius"), c.get("step")
    if r is None or step is None or r >= step * np.sqrt(2.0):
        return ""
    return (
        f" At {r:g} m the {step:g} m lattice links each drone to its 4 side neighbours only "
        f"(diagonals {step * np.sqrt(2.0):.0f} m), and the followers (weight 0.01) lock into "
        "local majorities before the leader's choice spreads (docs/reproduction.md)."
    )


def consensus_all(loss: float) -> Callable:
    """ "always converges to a single choice, the leader's" (at D = ``loss``): every seed ends
    with every drone on the leader's choice."""

    @_guard
    def check(ev: Evidence, ctx: dict) -> Finding:
        ok, s = _on_leader(ev, loss)
        m = f"{ok.sum()} of {ok.size} seeds all on the leader's choice at {s.times[-1]:g} s"
        vals = {s.cell: s.values[:, -1]}
        if ok.all():
            return _f(m, (HOLDS, "every seed ends on the leader's choice."), vals)
        return _f(
            m,
            (DIFFERS, f"{ok.size - ok.sum()} seed(s) end elsewhere or split."),
            vals,
            _four_connected(ctx),
        )

    return check


@_guard
def consensus_lossy(ev: Evidence, ctx: dict) -> Finding:
    """ "with D = 0.4, in some runs the drones do not converge to the leader's preference".
    Premise: at D = 0 every seed converges (else a split at D = 0.4 is not the loss's)."""
    ok0, s0 = _on_leader(ev, 0.0)
    if not ok0.all():
        raise NotTestableError(
            f"premise failed: at D = 0 already {ok0.size - ok0.sum()} of {ok0.size} seeds do "
            "not converge to the leader's choice"
        )
    ok, s = _on_leader(ev, 0.4)
    m = f"{ok.sum()} of {ok.size} seeds all on the leader's choice at {s.times[-1]:g} s"
    vals = {s.cell: s.values[:, -1]}
    if not ok.all():
        return _f(m, (HOLDS, f"{ok.size - ok.sum()} seed(s) do not converge at D = 0.4."), vals)
    return _f(m, (BETTER, "every seed still converges at D = 0.4 (more robust)."), vals)


# --- rescue -----------------------------------------------------------------------------------


def _intra_time(s: Series) -> np.ndarray:
    """``(S,)`` per seed: the time (s) from which the intra-team distance stays within the
    paper's 50 m ± its rounding (5 m); inf when it never does."""
    n = len(s.values)
    return _settle(s, np.full(n, 50.0), np.full(n, rounding(50.0)))


def _curve_settle(times: np.ndarray, curves: np.ndarray) -> np.ndarray:
    """``(R,)``: for each curve of ``curves`` ``(R, T)``, the time from which it stays
    within 50 ± 5 m to the run's end (converged for good, not merely passing through); a
    curve outside the band at its last sample counts at the run's end (a lower bound)."""
    bad = ~(np.abs(curves - 50.0) <= rounding(50.0))
    t = curves.shape[1]
    last_bad = np.where(bad.any(axis=1), t - 1 - np.argmax(bad[:, ::-1], axis=1), -1)
    return np.where(last_bad >= t - 1, times[-1], times[np.minimum(last_bad + 1, t - 1)])


def mean_convergence(s: Series, stream: int = 0) -> tuple[float, np.ndarray]:
    """The paper's reading of its rescue figure (the average of its 64 runs, "the average team
    distance in the first two minutes"; "after an initial adjustment phase, the system should
    converge to an average distance of 50 meters"): when the intra-team distance averaged
    over the seeds reaches 50 ± 5 m for good (s), and that time for :data:`N_BOOT` resamples of
    the seeds (``stream`` picks an independent random stream, for comparing two cells run on
    different seeds)."""
    v = np.where(np.isfinite(s.values), s.values, np.nan)
    point = float(_curve_settle(s.times, np.nanmean(v, axis=0)[None])[0])
    rng = np.random.default_rng(BOOT_SEED + stream)
    out = []
    for _ in range(N_BOOT // 100):  # 100 resamples at a time: (100, S, T) at most in memory
        idx = rng.integers(0, len(v), (100, len(v)))
        out.append(_curve_settle(s.times, np.nanmean(v[idx], axis=1)))
    return point, np.concatenate(out)


def _settles(point: float, s: Series) -> None:
    """Premise of a comparison with the ideal cell's convergence: it converges in the run."""
    if point >= s.times[-1]:
        raise NotTestableError(
            f"premise failed: at {s.cell} the seed-averaged intra-team distance never reaches "
            "50 ± 5 m"
        )


def _q(x: np.ndarray) -> tuple[float, float]:
    return float(np.quantile(x, 0.025)), float(np.quantile(x, 0.975))


@_guard
def rescue_intra(ev: Evidence, ctx: dict) -> Finding:
    """The intra-team distance converges to 50 m (ideal)."""
    s = ev.series("rescue", "intra_team_distance", loss=0.0, noise=0.0)
    x = steady(s)
    return _f(
        f"steady intra-team distance {ms(x, ' m')} ({_n(s)})",
        against_paper(x, 50.0, lower_is_better=False),
        {s.cell: x},
    )


@_guard
def rescue_three_minutes(ev: Evidence, ctx: dict) -> Finding:
    """ "convergence to the correct inter-peer distance in under three minutes" (ideal)."""
    s = ev.series("rescue", "intra_team_distance", loss=0.0, noise=0.0)
    observable(float(s.times[-1]), 180.0, "three minutes")
    point, boot = mean_convergence(s)
    lo, hi = _q(boot)
    t = _intra_time(s)
    m = (
        f"the seed-averaged intra-team distance within 50 ± 5 m for good from {point:g} s "
        f"(95 % interval [{lo:.0f}, {hi:.0f}] s); each seed on its own from {ms(t, ' s')} "
        f"({_n(s)})"
    )
    ok = hi <= 180.0 + _dt(s)
    why = f"the interval's upper end {hi:.0f} s vs 180 s (+ one sample, {_dt(s):g} s)."
    cause = "" if ok else _teams_late(ev)
    return _f(m, (HOLDS if ok else DIFFERS, why + cause), {s.cell: t})


def _teams_late(ev: Evidence) -> str:
    """The measured cause of a late intra-team convergence: the share of nodes whose team has
    formed at 180 s and when half of them have (the intra-team distance averages the formed
    teams only, and each team that forms later joins it from its own distance)."""
    try:
        f = ev.series("rescue", "formed", loss=0.0, noise=0.0)
    except MissingError:
        return ""
    at = f.values[:, np.searchsorted(f.times, 180.0, side="right") - 1]
    half = np.array([f.times[np.argmax(r >= 0.5)] if np.any(r >= 0.5) else np.inf
                     for r in f.values])  # fmt: skip
    return (
        f" Teams form late: at 180 s {ms(at)} of the nodes are in a formed team; half of them "
        f"from {ms(half, ' s')}."
    )


@_guard
def rescue_min(ev: Evidence, ctx: dict) -> Finding:
    """ "the minimum inter-node distance remains positive": above the collision floor."""
    s = ev.series("rescue", "min_distance", loss=0.0, noise=0.0)
    floor = COLLISION_FRACTION * float(ctx.get("rescue", {}).get("separation", 5.0))
    lo = np.nanmin(s.values, axis=1)
    m = f"minimum over the run {ms(lo, ' m')} (lowest {lo.min():.3g} m; {_n(s)})"
    if np.all(lo > floor):
        return _f(m, (HOLDS, f"no two nodes ever nearer than {floor:g} m."), {s.cell: lo})
    return _f(m, (DIFFERS, f"two nodes come nearer than {floor:g} m (a collision)."), {s.cell: lo})


def _danger_end(ev: Evidence, ctx: dict, study: str, d: float, p: float) -> tuple[Series, Any]:
    s = ev.series(study, "danger_nodes", loss=d, noise=p)
    s_k = float(ctx.get(study, ctx.get("rescue", {})).get("alarms_until", 3000.0))
    observable(float(s.times[-1]), s_k + _dt(s), "past S_k")
    return s, s.values[:, -1]


@_guard
def rescue_danger(ev: Evidence, ctx: dict) -> Finding:
    """ "the nodes in danger ... tending towards zero" after S_k (ideal): 0 at the end."""
    s, end = _danger_end(ev, ctx, "rescue", 0.0, 0.0)
    m = f"active alarms at {s.times[-1]:g} s: {ms(end)} ({_n(s)})"
    if np.all(end == 0):
        return _f(m, (HOLDS, "every seed ends with no alarm left."), {s.cell: end})
    return _f(m, (DIFFERS, f"{int(np.sum(end > 0))} seed(s) end with alarms left."), {s.cell: end})


SEVERAL = 2
"""The fewest explorers that are "several" (the paper's word; more than one)."""


@_guard
def rescue_teams(ev: Evidence, ctx: dict) -> Finding:
    """ "The node should form teams of at least one healer and several explorers": at the end
    of every seed, every formed team holds ≥ 1 healer and ≥ :data:`SEVERAL` explorers
    (``team_healers`` / ``team_explorers``: the fewest over the teams). Premise: some team has
    formed in every seed. The share of nodes in no team is reported beside."""
    h = ev.series("rescue", "team_healers", loss=0.0, noise=0.0)
    e = ev.series("rescue", "team_explorers", loss=0.0, noise=0.0)
    f = ev.series("rescue", "formed", loss=0.0, noise=0.0)
    hv, evv, out = h.values[:, -1], e.values[:, -1], 1.0 - f.values[:, -1]
    if not (np.all(np.isfinite(hv)) and np.all(np.isfinite(evv))):
        raise NotTestableError(
            f"premise failed: no team formed by {h.times[-1]:g} s in some seed ({_n(h)})"
        )
    m = (
        f"at {h.times[-1]:g} s, the fewest healers in a team {ms(hv)}, the fewest explorers "
        f"{ms(evv)}; nodes in no team {ms(out)} ({_n(h)})"
    )
    vals = {f"healers {h.cell}": hv, f"explorers {e.cell}": evv, f"no team {f.cell}": out}
    if np.all(hv >= 1) and np.all(evv >= SEVERAL):
        why = f"every team of every seed has a healer and {SEVERAL} or more explorers."
        return _f(m, (HOLDS, why), vals)
    return _f(m, (DIFFERS, "some team lacks a healer or several explorers."), vals)


def _alarms_left(ev: Evidence, ctx: dict, study: str, d: float, p: float) -> tuple[Any, Any]:
    """(cell's alarms left at the end, ideal's) of ``study`` as a paired / unpaired
    difference and the cell's per-seed values."""
    b, end_b = _danger_end(ev, ctx, study, d, p)
    a, end_a = _danger_end(ev, ctx, study, 0.0, 0.0)
    return diff(b, end_b, a, end_a), end_b


@_guard
def rescue_p(ev: Evidence, ctx: dict) -> Finding:
    """Under P: "still allows the system to form the desired shape, but with slight
    misalignment and increased convergence time. Crucially, node in danger detection and
    recovery remain functional": per P > 0 of the run, the steady intra-team distance within
    the paper's 50 m ± its rounding, the convergence of the seed-averaged intra-team distance
    (:func:`mean_convergence`) later than the ideal cell's by more than one sample (the
    difference's bootstrap interval above zero), and no more alarms left at the end than
    ideal."""
    ps = [p for p in ev.values_of("rescue-p", "noise") if p > 0]
    if not ps:
        raise MissingError("no P > 0 in this run of rescue-p")
    a = ev.series("rescue-p", "intra_team_distance", loss=0.0, noise=0.0)
    ta = _intra_time(a)
    pa, ba = mean_convergence(a, 0)
    _settles(pa, a)
    rows, values, bad = [], {a.cell: ta}, []
    for p in ps:
        b = ev.series("rescue-p", "intra_team_distance", loss=0.0, noise=p)
        tb = _intra_time(b)
        values[b.cell] = tb
        pb, bb = mean_convergence(b, 1)
        lo, hi = _q(bb - ba)
        dt = _dt(a)
        order = 0 if abs(pb - pa) <= dt else (1 if lo > 0 else (-1 if hi < 0 else 0))
        why = (
            f"P = {p:g}: the seed-averaged distance within 50 ± 5 m for good from {pb:g} s vs "
            f"{pa:g} s ideal ({pb - pa:+g} s, 95 % interval [{lo:.0f}, {hi:.0f}] s; sample "
            f"{dt:g} s)."
        )
        shape, swhy = against_paper(steady(b), 50.0, lower_is_better=None)
        left, end = _alarms_left(ev, ctx, "rescue-p", 0.0, p)
        worse = excludes_zero(left) > 0
        rows.append(
            f"{why} Steady intra-team distance {ms(steady(b), ' m')} ({swhy[:-1]}); alarms "
            f"left {ms(end)}."
        )
        bad += [f"P = {p:g}: {w}" for w, x in (("not later", order <= 0), ("not the shape",
                shape != HOLDS), ("more alarms left than ideal", worse)) if x]  # fmt: skip
    why = "; ".join(bad) + "." if bad else "the shape, a longer convergence, alarms healed."
    return _f("convergence time: " + " ".join(rows), (DIFFERS if bad else HOLDS, why), values)


@_guard
def rescue_dp(ev: Evidence, ctx: dict) -> Finding:
    """Combined high D + P: "Convergence time doubles and endangered node recovery fails":
    per (D, P) of (0.4, 10) and (0.7, 10) in the run, the ratio of the convergence time of the
    seed-averaged intra-team distance (:func:`mean_convergence`) to the ideal cell's (each
    cell's seeds resampled on their own) against the paper's 2 (± its rounding), and more
    alarms left at the end than ideal. Both must hold; a ratio far below 2 is ``differs
    (better)``, and an interval that includes 1 (no rise resolved) cannot show a doubling."""
    a = ev.series("rescue-dp", "intra_team_distance", loss=0.0, noise=0.0)
    ta = _intra_time(a)
    pa, ba = mean_convergence(a, 0)
    rows, values, verdicts = [], {a.cell: ta}, []
    for d, p in ((0.4, 10.0), (0.7, 10.0)):
        try:
            b = ev.series("rescue-dp", "intra_team_distance", loss=d, noise=p)
        except MissingError:
            continue
        _settles(pa, a)
        tb = _intra_time(b)
        values[b.cell] = tb
        pb, bb = mean_convergence(b, 1)
        floor = max(_dt(a), 1e-9)
        lo, hi = _q(bb / np.maximum(ba, floor))
        tol = rounding(2.0)
        ratio = pb / max(pa, floor)
        why = (
            f"the seed-averaged distance within 50 ± 5 m for good from {pb:g} s vs {pa:g} s "
            f"ideal: ratio {ratio:.3g}, 95 % interval [{lo:.3g}, {hi:.3g}] vs the paper's "
            f"2 ± {tol:g} (a curve that never gets there counts at the run's end)."
        )
        if hi + tol < 2.0:
            verd = BETTER
        elif lo <= 1.0:  # "doubles" needs a rise at least: an interval holding 1 shows none
            verd = DIFFERS
            why += " The interval includes 1: no change of the convergence time is resolved."
        elif lo - tol <= 2.0:
            verd = HOLDS
        else:  # more than doubled even with the never-converging seeds' lower bounds
            verd = DIFFERS
        left, end = _alarms_left(ev, ctx, "rescue-dp", d, p)
        fails = excludes_zero(left) > 0
        verdicts.append(
            HOLDS if verd == HOLDS and fails else (BETTER if verd == BETTER else DIFFERS)
        )
        rows.append(
            f"D = {d:g}, P = {p:g} ({verdicts[-1]}): {why} Alarms left {ms(end)} "
            f"({'more' if fails else 'not more'} than ideal)"
        )
    if not rows:
        raise MissingError("no combined high D + P cell in this run of rescue-dp")
    verdict = (
        HOLDS if all(v == HOLDS for v in verdicts) else (DIFFERS if DIFFERS in verdicts else BETTER)
    )
    if verdict == HOLDS:
        return _f("; ".join(rows), (HOLDS, "time doubles and more alarms are left."), values)
    return _f("; ".join(rows), (verdict, "not both doubled time and failed recovery."), values)


# --- the rows ---------------------------------------------------------------------------------


def _c(id_, family, paper, figure, check, metric, *studies) -> Claim:
    return Claim(id_, family, paper, figure, check, metric, tuple(studies))


CLAIMS: list[Claim] = [
    _c(
        "v-ideal",
        "V",
        "ideal: no misplaced node after the transient",
        "v-dp-error",
        no_misplaced("v-dp"),
        "errors",
        "v-dp",
    ),
    _c(
        "v-angle",
        "V",
        "consistent achievement of the target angle (ideal, every angle)",
        "v-dp-shapes",
        v_target(),
        "alpha",
        "v-dp",
    ),
    _c(
        "v-loss",
        "V",
        "message loss does not destabilise the formation below D = 0.4",
        "v-dp-heatmap",
        unchanged_below("v-dp", "loss", [0.1, 0.2]),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-loss-beyond",
        "V",
        "from D = 0.4 on, instability increases significantly",
        "v-dp-heatmap",
        worse_at("v-dp", [(0.4, 0.0), (0.7, 0.0)]),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-noise",
        "V",
        "P does not significantly impact it until P > 5",
        "v-dp-heatmap",
        unchanged_below("v-dp", "noise", [1.0, 5.0]),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-noise-beyond",
        "V",
        "beyond P = 5 accurate positioning becomes challenging",
        "v-dp-heatmap",
        worse_at("v-dp", [(0.0, 10.0)]),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-20",
        "V",
        "with D = 0.1 and P = 5 the error rate reaches 20 %",
        "v-dp-error",
        near("v-dp", "error_fraction", 0.1, 5.0, 0.2),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-angles",
        "V",
        "tighter angles form faster and more stably",
        "v-dp-shapes",
        shape_trend("v-dp", "error_fraction", "larger"),
        "error_fraction",
        "v-dp",
    ),
    _c(
        "v-k",
        "V",
        "self-healing after T_k, the transient up to ~1000 s",
        "v-k-error",
        recovers("v-k", 1000.0, "error_fraction"),
        "error_fraction",
        "v-k",
    ),
    _c(
        "v-kd-moderate",
        "V",
        "with failures, moderate D converges later but to the shape",
        "",
        kd_moderate("v-kd"),
        "error_fraction",
        "v-kd",
    ),
    _c(
        "v-kd-high",
        "V",
        "with failures, D = 0.4 and 0.7 increase the positional errors",
        "",
        kd_high("v-kd"),
        "error_fraction",
        "v-kd",
    ),
    _c(
        "sep-ideal",
        "separation",
        "ideal: the drones achieve the desired separation",
        "separation-dp-shapes",
        sep_ideal(),
        "delta",
        "separation-dp",
    ),
    _c(
        "sep-shapes",
        "separation",
        "bigger separation distances form faster and more stably",
        "separation-dp-shapes",
        shape_trend("separation-dp", "delta", "larger", deviation=True),
        "delta",
        "separation-dp",
    ),
    _c(
        "sep-k",
        "separation",
        "recovers within 500 s after T_k",
        "separation-k-error",
        recovers("separation-k", 500.0, "delta"),
        "delta",
        "separation-k",
    ),
    _c(
        "sep-dp",
        "separation",
        "with D = 0.7 and P = 10 an average error of 5 m",
        "separation-dp-heatmap",
        near("separation-dp", "delta", 0.7, 10.0, 5.0, target="value"),
        "delta",
        "separation-dp",
    ),
    _c(
        "sep-resilient",
        "separation",
        "resilient to D and P, even combined (below D = 0.7 + P = 10)",
        "separation-dp-heatmap",
        sep_resilient(),
        "delta",
        "separation-dp",
    ),
    _c(
        "line-ideal",
        "line",
        "ideal: no misplaced node after the initial transient",
        "line-dp-error",
        no_misplaced("line-dp"),
        "errors",
        "line-dp",
    ),
    _c(
        "line-k",
        "line",
        "recovers after node failures within ~1000 s",
        "line-k-error",
        recovers("line-k", 1000.0, "error_fraction"),
        "error_fraction",
        "line-k",
    ),
    _c(
        "line-kd-moderate",
        "line",
        "with failures, moderate D converges later but to the shape",
        "",
        kd_moderate("line-kd"),
        "error_fraction",
        "line-kd",
    ),
    _c(
        "line-kd-high",
        "line",
        "with failures, D = 0.4 and 0.7 increase the positional errors",
        "",
        kd_high("line-kd"),
        "error_fraction",
        "line-kd",
    ),
    _c(
        "line-spacing",
        "line",
        "the impact of D and P is less pronounced at smaller spacing",
        "line-dp-heatmap",
        smaller_less_affected("line-dp", 0.4, 10.0),
        "error_fraction",
        "line-dp",
    ),
    _c(
        "line-dp",
        "line",
        "stable with D = 0.4 and P = 10 at 10 m",
        "line-dp-error",
        stable_at("line-dp", 0.4, 10.0, "v_bar", value=10.0),
        "v_bar",
        "line-dp",
    ),
    _c(
        "line-dp-both",
        "line",
        "the combined effect of D and P significantly destabilises it",
        "line-dp-heatmap",
        combined_worse("line-dp", 0.7, 10.0),
        "error_fraction",
        "line-dp",
    ),
    _c(
        "line-sizes",
        "line",
        "larger formations tend to be less stable",
        "sizes-line",
        sizes_less_stable,
        "error_fraction",
        "sizes-line",
    ),
    _c(
        "circle-ideal",
        "circle",
        "ideal: the desired distance with no misplaced node",
        "circle-dp-error",
        no_misplaced("circle-dp"),
        "errors",
        "circle-dp",
    ),
    _c(
        "circle-k",
        "circle",
        "recovers from node failures, for all tested radii",
        "circle-k-error",
        recovers("circle-k", None, "error_fraction", every_value=True),
        "error_fraction",
        "circle-k",
    ),
    _c(
        "circle-kd-moderate",
        "circle",
        "with failures, moderate D converges later but to the shape",
        "",
        kd_moderate("circle-kd"),
        "error_fraction",
        "circle-kd",
    ),
    _c(
        "circle-dp-text",
        "circle",
        "text: robust at D = 0.4, P = 10 (minimal deviation)",
        "circle-dp-error",
        circle_dp(text=True),
        "rho_bar",
        "circle-dp",
    ),
    _c(
        "circle-dp-caption",
        "circle",
        "caption: at D = 0.4, P = 10 strongly affected, ~10 errors",
        "circle-dp-error",
        circle_dp(text=False),
        "errors",
        "circle-dp",
    ),
    _c(
        "circle-07",
        "circle",
        "with D = 0.7 and P = 10 an average error of 5 m",
        "circle-dp-heatmap",
        near("circle-dp", "rho_bar", 0.7, 10.0, 5.0, target="value"),
        "rho_bar",
        "circle-dp",
    ),
    _c(
        "loss-transient",
        "all shapes",
        "message loss introduces a longer transient phase",
        "v-dp-metric",
        loss_transient,
        "error_fraction / delta",
        *LOSS_TRANSIENT,
    ),
    _c(
        "kd-07",
        "all shapes",
        "with failures at D = 0.7 a pattern forms, with large errors",
        "v-kd-error",
        kd_extreme(),
        "error_fraction",
        "v-kd",
        "line-kd",
        "circle-kd",
    ),
    _c(
        "sizes",
        "sizes",
        "8×8 and 9×9 reach their correct positions",
        "sizes-v",
        sizes_correct,
        "errors",
        *_SIZES,
    ),
    _c(
        "sizes-time",
        "sizes",
        "larger swarms take longer to form",
        "sizes-v",
        sizes_longer,
        "error_fraction",
        *_SIZES,
    ),
    _c(
        "cons",
        "consensus",
        "always converges to a single choice, the leader's (D = 0)",
        "consensus-choices",
        consensus_all(0.0),
        "on_leader",
        "consensus",
    ),
    _c(
        "cons-01",
        "consensus",
        "with D = 0.1 it converges to the leader's choice",
        "consensus-choices",
        consensus_all(0.1),
        "on_leader",
        "consensus",
    ),
    _c(
        "cons-04",
        "consensus",
        "with D = 0.4 sometimes not",
        "consensus-choices-lossy",
        consensus_lossy,
        "on_leader",
        "consensus",
    ),
    _c(
        "rescue-teams",
        "rescue",
        "nodes form teams of at least one healer and several explorers",
        "rescue-panels",
        rescue_teams,
        "team_healers, team_explorers",
        "rescue",
    ),
    _c(
        "rescue-intra",
        "rescue",
        "the intra-team distance converges to 50 m",
        "rescue-panels",
        rescue_intra,
        "intra_team_distance",
        "rescue",
    ),
    _c(
        "rescue-3min",
        "rescue",
        "that convergence takes under three minutes",
        "rescue-panels",
        rescue_three_minutes,
        "intra_team_distance",
        "rescue",
    ),
    _c(
        "rescue-min",
        "rescue",
        "the minimum distance between nodes stays > 0",
        "rescue-panels",
        rescue_min,
        "min_distance",
        "rescue",
    ),
    _c(
        "rescue-danger",
        "rescue",
        "nodes in danger tend to zero after S_k",
        "rescue-panels",
        rescue_danger,
        "danger_nodes",
        "rescue",
    ),
    _c(
        "rescue-p",
        "rescue",
        "under P: the shape, longer convergence, detection and recovery still work",
        "",
        rescue_p,
        "intra_team_distance",
        "rescue-p",
    ),
    _c(
        "rescue-dp",
        "rescue",
        "combined high D + P: convergence time doubles, recovery fails",
        "",
        rescue_dp,
        "intra_team_distance",
        "rescue-dp",
    ),
]
"""The claims, in the order of Sect. 6."""


def attr_study(study: str) -> str | None:
    """The attribution study that reruns ``study``'s cells per variant (None: none):
    ``{family}-dp`` → ``attr-{family}``; ``{family}-k`` and ``-kd`` → ``attr-{family}-k``;
    ``consensus`` → ``attr-consensus``; ``rescue``, ``rescue-p``, ``rescue-dp`` and
    ``sizes-{v,line,circle}`` → ``attr-`` the same."""
    if study == "consensus":
        return "attr-consensus"
    if study in ("rescue", "rescue-p", "rescue-dp", "sizes-v", "sizes-line", "sizes-circle"):
        return "attr-" + study
    fam, _, kind = study.partition("-")
    if fam not in ("v", "separation", "line", "circle"):
        return None
    return {"dp": f"attr-{fam}", "k": f"attr-{fam}-k", "kd": f"attr-{fam}-k"}.get(kind)


def attribution(claim: Claim, ev: Evidence, ctx: dict[str, Any]) -> dict[str, str]:
    """Attribution variant → the claim's verdict with every study it reads replaced by that
    variant's cells of the study's attribution study (:func:`attr_study`; a ``-k`` study by
    those at D = 0), read at the attribution's shape value; empty when none was run.

    A variant that its study lacks, or whose cells do not hold what the claim needs, is
    ``not testable`` with the reason."""
    pairs = [(s, attr_study(s)) for s in claim.studies]
    pairs = [(s, a) for s, a in pairs if a is not None and ev.has(a) and a in ctx]
    if not pairs:
        return {}
    names: list[str] = []
    for _, a in pairs:
        names += [n for n in ctx[a].get("variants", {}) if n not in names]
    out = {}
    for name in names:
        if name.startswith("eps-") and not reads_eps(claim):
            out[name] = f"n/a: ε does not enter the row's metric ({claim.metric})"
            continue
        view, vctx = ev, dict(ctx)
        try:
            for study, a in pairs:
                params = ctx[a]["variants"].get(name)
                if params is None:
                    raise MissingError(f"{a} has no variant {name}")
                where = {**params, **({"loss": 0.0} if study.endswith("-k") else {})}
                view = view.view(study, a, **where)
                vctx[study] = {**ctx.get(study, {}), "values": ctx[a].get("values", [])}
                if "claim_value" in ctx[a]:
                    vctx[study]["claim_value"] = ctx[a]["claim_value"]
        except MissingError as e:
            out[name] = f"{UNTESTABLE}: {e}"
            continue
        f = claim.check(view, vctx)
        out[name] = f.verdict if f.verdict != UNTESTABLE else f"{UNTESTABLE}: {f.why}"
    return out


EPS_METRICS = ("errors", "error_fraction")
"""The metrics that read ε (the error threshold): only their rows have ``eps-E`` variants."""


def reads_eps(claim: Claim) -> bool:
    """Whether ε enters the row's metric (the error count and fraction); for any other
    metric an ``eps-E`` cell differs from ``paper``'s only by its seeds (a cell's seeds come
    from its parameters, ε included)."""
    return any(m.strip() in EPS_METRICS for m in claim.metric.split("/"))


CAUSES = {
    "artifact-platform": "the platform (the artifact's 1 m/s and 350 m range, circle 250 m, "
    "instead of the text's 20 km/h and 200 m)",
    "reference-controller": "the follower controller (ScaFi's unit-speed rule, confidence "
    "5 m, instead of this project's proportional one)",
    "eps-2": "the error threshold (ε = 2 m instead of 5 m)",
    "eps-10": "the error threshold (ε = 10 m instead of 5 m)",
    "artifact-speed": "the artifact's ≈ 1 m/s (instead of the text's 20 km/h)",
    "artifact-teams": "the artifact's 49 explorers and 9 healers (instead of the text's 50 and 5)",
    "artifact-alarms": "the artifact's 36 alarms (instead of the text's 10)",
}
"""What each attribution variant changes against the paper preset's cells."""


def cause(table: dict[str, str]) -> str:
    """One sentence naming which change makes a differing row hold (from its attribution
    ``table``: variant → verdict), or that none does; "" without a table."""
    if not table:
        return ""
    if table.get("paper") == HOLDS:  # the cells rerun do not show the row's difference
        return (
            "On the attribution's cells (the claims' shape value, the named cells) the paper "
            "preset's own verdict is holds: the difference lies in cells not rerun, so no "
            "change is measured."
        )
    holds = [n for n, v in table.items() if v == HOLDS and n in CAUSES]
    # a row already better than the paper says: "better" under a variant says nothing new
    better = [n for n, v in table.items() if v == BETTER and n in CAUSES]
    better = better if table.get("paper") != BETTER else []
    out = []
    if holds:
        out.append("It holds with " + "; with ".join(CAUSES[n] for n in holds) + ".")
    if better:
        out.append(
            "It is better than the paper says with "
            + "; with ".join(CAUSES[n] for n in better)
            + "."
        )
    if out:
        return " ".join(out)
    tested = [n for n, v in table.items() if n in CAUSES and v in (DIFFERS, BETTER, HOLDS)]
    if not tested:
        return "No variant's cells could test it."
    return "No single change tested (" + ", ".join(tested) + ") makes it hold."


__all__ = [
    "BETTER",
    "CAUSES",
    "EPS_METRICS",
    "BOOT_SEED",
    "CLAIMS",
    "COLLISION_FRACTION",
    "DIFFERS",
    "HOLDS",
    "N_BOOT",
    "UNTESTABLE",
    "VERDICTS",
    "Claim",
    "Finding",
    "NotTestableError",
    "Unpaired",
    "diff",
    "formed",
    "against_paper",
    "attr_study",
    "attribution",
    "bootstrap_ci",
    "cause",
    "disturbed",
    "excludes_zero",
    "formation_time",
    "ms",
    "observable",
    "reads_eps",
    "recovery_time",
    "rounding",
    "same_as",
    "time_order",
    "worse_than",
]

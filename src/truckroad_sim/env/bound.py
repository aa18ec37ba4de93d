"""Clairvoyant upper bound of the ride-height task: the best schedule found with the
whole route known, scored by simulation.

A clairvoyant controller knows the whole route, its road and its speed profile, and may
command any sequence of levels. Every value here is the simulated return of one such
sequence on the route, in the same env (same seed, weights, decision period), so each is
achievable; the bound of a route is the best of them:

1. **fixed presets**: the route driven at each preset;
2. **candidate schedules**: the realised action sequences of causal policies (the
   tuned rules, or any runs passed in with their traces). The env is deterministic given
   the actions, so replaying a sequence returns the policy's return: the clairvoyant
   can do whatever a causal policy did, on every route;
3. **dynamic programming over sections**: the fixed-preset rewards summed per section
   (``sections`` metres of front-axle travel) give ``R[level, s]``; the DP picks one
   preset per section maximising ``sum_s R[l_s, s] - w_change * [l_s != l_{s-1}]``,
   at most ``max_jump`` presets between neighbours; each schedule is driven with the
   section's level commanded ``lead`` seconds before the front axle enters it (the
   ECU's lag), for each section length and lead;
4. **splice**: a second DP over all runs so far, choosing per block of ``splice``
   agent steps which run's actions to follow, with its realised block rewards and a
   level-change cost where the commands differ at a switch; the spliced sequence is
   driven and scored like the others;
5. **dock timing** (an env with the dock horizon, v1): two cruises per route, the
   route's best schedule so far with its final dock commands replaced by the level it
   cruised at, and the normal level throughout (the dock rules' cruise), each with a
   switch to the dock action ``t`` seconds before the front axle reaches the
   dock (within 0.5 m of it), for ``t`` on ``dock_leads`` and then every whole agent
   step between the best one's neighbours on that grid. Each candidate is simulated:
   the route is driven once with the cruise, and each switch continues from a copy of
   the vector env taken at its switch step (the others trucks paused), which is exact
   (the env is deterministic and a copy continues bit-identically).

With the dock horizon the fixed presets include "dock" (the dock action throughout)
and the DP's options are the presets and the dock height, ordered by height per route
(``max_jump`` counts in that order).

So the bound is above every policy whose actions are among the candidates, by
construction, and above the fixed presets; against other policies (the rule baselines
when their traces are not passed, trained agents) it is the best open-loop schedule
this search found, not a proof of optimality. :meth:`BoundResult.check` lists runs
that beat it; such a run's trace can be passed back in (``traces=``) to tighten it.
Every score is the simulated return of the schedule (a trace's own reward sum for
runs passed in); ``verify=True`` drives the winning schedules again and checks that
they return the bound. The DP, the splice and the dock timing are what make it more
than the best of the candidates (:attr:`BoundResult.scores` says by how much per
route).

Measured with the dock (2026-12-15) on the first 10 v1 test routes (seed 0, sections
(100 m,), leads (3 s, 6 s), no baseline runs passed in): -10.754 ct per route, 0.262
[0.086, 0.462] ct (paired bootstrap) above the best baseline, the tuned dock_approach
(-11.016; its rules, all "never lower" plus the same trigger, score the same;
dock_at_stop -14.032, fixed_normal -59.208); no baseline beats it on any of these
routes. The dock timing gave the bound on 6 of them (leads 2-60 s), the normal level on
2 (dock at normal height), a DP schedule and NL2 on one each; 1208 s on 2 cores that
other jobs shared (load about 10). On all 40 test routes with the defaults and the
baselines' runs passed in (``results/ride_height``, the CLI's ``--bound``): -12.00 ct
per route, 0.38 [0.09, 0.88] above the best baseline, the dock timing the best schedule
on 21 routes; about 22 min on 2 threads with another evaluation beside it.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroad_sim.env.core import DOCK_REACH
from truckroad_sim.env.evaluate import RunResult, episode_seeds, run_policy
from truckroad_sim.env.routes import RouteSpec, frozen_route
from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = [
    "DOCK_LEADS",
    "BoundResult",
    "clairvoyant_bound",
    "dp_schedule",
    "fan_out_switches",
    "violations",
]


@dataclass(frozen=True)
class BoundResult:
    """The bound per route and the simulated candidates it was taken from."""

    routes: tuple[str, ...]
    returns: np.ndarray  # (routes,) the bound: best simulated return per route
    candidates: tuple[str, ...]  # names of the simulated schedules
    scores: np.ndarray  # (candidates, routes) simulated return of each schedule
    choice: tuple[str, ...]  # per route: the candidate that gave the bound
    dp_predicted: np.ndarray  # (routes,) DP objective of the first section length
    schedules: tuple[np.ndarray, ...]  # per route: the actions of the bound's schedule
    #: per route: the dock timing search's best lead [s] before arrival (nan: no dock
    #: or no search) and its return (nan likewise)
    dock_lead: np.ndarray | None = None
    dock_return: np.ndarray | None = None

    def check(self, results: Sequence[RunResult], tol: float = 1e-9) -> list[dict[str, Any]]:
        """Runs of ``results`` on these routes that score above the bound (empty: none).

        Each entry names the policy, route, its return, the bound and the excess.
        Compare runs of the same seed and env arguments as the bound's.
        """
        return violations(
            self.routes, self.returns, ((r.policy, r.route, r.reward) for r in results), tol
        )

    def gain_over(self, names: Sequence[str]) -> np.ndarray:
        """Per route: the bound minus the best of the named candidates (>= 0)."""
        idx = [self.candidates.index(n) for n in names]
        return self.returns - self.scores[idx].max(axis=0)


def violations(
    routes: Sequence[str],
    returns: Sequence[float],
    runs: Iterable[tuple[str, str, float]],
    tol: float = 1e-9,
) -> list[dict[str, Any]]:
    """Runs ``(policy, route, return)`` above the bound ``returns`` of their ``routes``
    (by more than ``tol``), each with the policy, route, return, bound and excess; runs
    on other routes are ignored."""
    best = {r: float(b) for r, b in zip(routes, returns, strict=True)}
    return [
        {"policy": p, "route": rt, "return": v, "bound": best[rt], "excess": v - best[rt]}
        for p, rt, v in runs
        if rt in best and v > best[rt] + tol
    ]


def dp_schedule(
    gains: np.ndarray, change_cost: float, max_jump: int = 1
) -> tuple[np.ndarray, float]:
    """Best option per section for section rewards ``gains`` (options, sections).

    Starts at any option; a change between sections costs ``change_cost`` and may move
    at most ``max_jump`` options (any number with ``max_jump < 0``). Returns the
    schedule and its objective.
    """
    nl, ns = gains.shape
    jump = nl if max_jump < 0 else max_jump
    idx = np.arange(nl)
    dist = np.abs(idx[:, None] - idx[None, :])  # (from, to)
    trans = np.where(dist == 0, 0.0, -change_cost)
    trans[dist > jump] = -np.inf
    val = gains[:, 0].copy()
    back = np.zeros((nl, ns), dtype=np.int64)
    for s in range(1, ns):
        cand = val[:, None] + trans  # first best predecessor on ties, as a scan would
        back[:, s] = np.argmax(cand, axis=0)
        val = cand[back[:, s], idx] + gains[:, s]
    sched = np.empty(ns, dtype=np.int64)
    sched[-1] = int(np.argmax(val))
    for s in range(ns - 1, 0, -1):
        sched[s - 1] = back[sched[s], s]
    return sched, float(val.max())


def _splice(runs: list[dict[str, np.ndarray]], block: int, change_cost: float) -> np.ndarray:
    """Actions that follow, per block of ``block`` steps, the run the DP picks."""
    k = runs[0]["reward"].size
    edges = np.arange(0, k, block)
    nb = edges.size
    gains = np.array([np.add.reduceat(r["reward"], edges) for r in runs])  # (runs, blocks)
    acts = np.array([r["action"] for r in runs])  # (runs, k)
    nr = len(runs)
    val = gains[:, 0].copy()
    back = np.zeros((nr, nb), dtype=np.int64)
    for b in range(1, nb):
        last = acts[:, edges[b] - 1]  # command before the switch, per run
        first = acts[:, edges[b]]
        cost = np.where(last[:, None] != first[None, :], change_cost, 0.0)  # (from, to)
        cand = val[:, None] - cost
        back[:, b] = np.argmax(cand, axis=0)
        val = cand[back[:, b], np.arange(nr)] + gains[:, b]
    pick = np.empty(nb, dtype=np.int64)
    pick[-1] = int(np.argmax(val))
    for b in range(nb - 1, 0, -1):
        pick[b - 1] = back[pick[b], b]
    out = np.empty(k, dtype=np.int64)
    for b in range(nb):
        stop = edges[b + 1] if b + 1 < nb else k
        out[edges[b] : stop] = acts[pick[b], edges[b] : stop]
    return out


class _Schedule:
    """A causal-looking policy that plays per-route action sequences (the replay)."""

    def __init__(self, actions: Sequence[np.ndarray]) -> None:
        self.actions = [np.asarray(a, dtype=np.int64) for a in actions]
        self.k = np.zeros(len(actions), dtype=np.int64)

    def __call__(self, obs: np.ndarray, info: Mapping[str, Any], first: np.ndarray) -> np.ndarray:
        self.k[first] = 0
        out = np.array([a[min(k, a.size - 1)] for a, k in zip(self.actions, self.k, strict=True)])
        self.k += 1
        return out


class _Follow:
    """Plays a section schedule: the level of the section ``lead`` seconds ahead."""

    def __init__(
        self, speed_col: int, edges: list[np.ndarray], sched: list[np.ndarray], lead: float
    ) -> None:
        self.speed_col, self.edges, self.sched, self.lead = speed_col, edges, sched, lead

    def __call__(self, obs: np.ndarray, info: Mapping[str, Any], first: np.ndarray) -> np.ndarray:
        v = obs[:, self.speed_col]  # the speed the ECU knows [m/s]
        x = np.asarray(info["x"]) if "x" in info else np.array([e[0] for e in self.edges])
        x = np.where(first, np.array([e[0] for e in self.edges]), x)
        out = np.empty(x.size, dtype=np.int64)
        for i in range(x.size):
            e = self.edges[i]
            s = int(
                np.clip(
                    np.searchsorted(e, x[i] + v[i] * self.lead, side="right") - 1, 0, e.size - 1
                )
            )
            out[i] = self.sched[i][s]
        return out


#: Dock timing search: coarse leads [s] before arrival at the dock, refined at every
#: agent step between the best one's neighbours.
DOCK_LEADS: tuple[float, ...] = (0.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 45.0, 60.0)


def _cruise(actions: np.ndarray, dock: int) -> np.ndarray:
    """``actions`` with their final run of dock commands replaced by the command before it
    (the level the schedule cruised at; -1 if it docked throughout)."""
    a = np.asarray(actions, dtype=np.int64).copy()
    j = a.size
    while j > 0 and a[j - 1] == dock:
        j -= 1
    if j < a.size:
        a[j:] = a[j - 1] if j > 0 else -1
    return a


def _arrival_step(x: np.ndarray, dock_x: float) -> int:
    """First agent step whose start has the front axle at the dock (within the core's
    ``DOCK_REACH``, where its dock window applies) or past it."""
    idx = np.flatnonzero(x >= dock_x - DOCK_REACH)
    return int(idx[0]) if idx.size else int(x.size - 1)


def fan_out_switches(
    specs: Sequence[RouteSpec],
    cruise: Sequence[np.ndarray],
    switches: Sequence[Sequence[int]],
    action: int,
    seed: int | Sequence[int] = 0,
    nthread: int = 0,
    **env_kwargs: Any,
) -> list[dict[int, float]]:
    """Returns of ``cruise`` schedules switched to ``action`` from given agent steps on.

    Route ``i`` is driven with ``cruise[i]`` (one action per agent step) and, for each
    step ``s`` of ``switches[i]``, from a copy of the env taken before step ``s``, with
    ``action`` from ``s`` to the end. All routes run in one vector env (each route's
    episode reset with :func:`~truckroad_sim.env.evaluate.episode_seeds` of ``seed``, as
    :func:`~truckroad_sim.env.evaluate.run_policy` does, or with ``seed[i]`` for a
    sequence); a truck
    waiting for the others' switch steps is paused (not stepped), which leaves its state
    untouched, and the rewards are summed in the order ``run_policy`` sums them, so each
    return equals a ``run_policy`` drive of the switched schedule to the bit.

    Returns, per route, ``{switch step: return}``.
    """
    n = len(specs)
    env = RideHeightVectorEnv(n, nthread=nthread, autoreset=False, **env_kwargs)
    seeds = episode_seeds(seed, specs) if isinstance(seed, int) else [int(x) for x in seed]
    env.reset(seed=seeds, options={"routes": list(specs)})
    plans = [sorted({int(s) for s in sw}) for sw in switches]
    ranks = max((len(p) for p in plans), default=0)
    k = np.zeros(n, dtype=np.int64)  # agent steps done per truck
    acc = np.zeros(n)
    ended = np.zeros(n, dtype=bool)
    out: list[dict[int, float]] = [{} for _ in range(n)]

    # the cruises padded with their last action (a truck past its schedule holds it)
    size = np.array([np.asarray(c).size for c in cruise])
    pad = np.zeros((n, max(int(size.max(initial=1)), 1)), dtype=np.int64)
    for i, c in enumerate(cruise):
        pad[i] = np.asarray(c, dtype=np.int64)[np.minimum(np.arange(pad.shape[1]), size[i] - 1)]
    rows = np.arange(n)

    def act_of(plan_k: np.ndarray, switched: np.ndarray) -> np.ndarray:
        step = np.minimum(plan_k, pad.shape[1] - 1)
        return np.where(switched, action, pad[rows, step]).astype(np.int64)

    def run(e: RideHeightVectorEnv, stop: np.ndarray, kk: np.ndarray, rr: np.ndarray,
            done: np.ndarray, switched: np.ndarray) -> None:  # fmt: skip
        """Step ``e`` until each truck has done ``stop`` steps or ended (``stop < 0``:
        to the end), pausing those that got there."""
        while True:
            live = ~done & ((stop < 0) | (kk < stop))
            if not live.any():
                return
            e.finished[:] = ~live
            _o, r, term, trunc, _i = e.step(act_of(kk, switched))
            rr[live] += r[live]
            kk[live] += 1
            done |= live & (term | trunc)

    for rank in range(ranks):
        stop = np.array([p[rank] if rank < len(p) else -2 for p in plans], dtype=np.int64)
        has = stop >= 0
        # the cruise to this rank's switch steps (trucks without one wait)
        run(env, np.where(has, stop, k), k, acc, ended, np.zeros(n, dtype=bool))
        branch = copy.deepcopy(env)
        bk, bacc, bdone = k.copy(), acc.copy(), ended | ~has
        run(branch, np.full(n, -1), bk, bacc, bdone, np.ones(n, dtype=bool))
        branch.close()
        for i in np.flatnonzero(has):
            out[i][int(stop[i])] = float(bacc[i])
    env.close()
    return out


def clairvoyant_bound(
    routes: Sequence[str | RouteSpec],
    *,
    sections: Sequence[float] = (100.0, 50.0),
    leads: Sequence[float] = (3.0, 6.0),
    max_jump: int = 1,
    splice: int = 10,
    dock_leads: Sequence[float] = DOCK_LEADS,
    candidates: Mapping[str, Callable[..., np.ndarray]] | None = None,
    traces: Sequence[RunResult] = (),
    seed: int = 0,
    nthread: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    verify: bool = False,
    **env_kwargs: Any,
) -> BoundResult:
    """The clairvoyant bound on ``routes`` (see the module docstring).

    Parameters
    ----------
    routes : sequence of str or RouteSpec
        Frozen route names or specs.
    sections : sequence of float
        Section lengths [m] of the DP schedules.
    leads : sequence of float
        Anticipation times [s] with which each DP schedule is driven.
    max_jump : int
        Most options (presets and, with the dock horizon, the dock height, in height
        order) of change between neighbouring DP sections.
    splice : int
        Agent steps per block of the splice DP (0: no splice).
    dock_leads : sequence of float
        Coarse grid of the dock timing search [s before arrival at the dock], refined
        around its best (empty: no search).
    candidates : mapping of str to policy, optional
        Causal policies (``policy(obs, info, first)``, discrete actions) whose realised
        schedules are candidates; each is driven once here.
    traces : sequence of RunResult
        Runs already driven with ``trace=True`` on these routes with this ``seed`` and
        env (e.g. by the evaluation), used as candidates without driving them again
        (scored by their trace's reward sum); a run whose actions are one preset (or
        the dock action) throughout also serves as that fixed preset.
    seed : int
        Reset seed (as the evaluation's).
    nthread : int
        MuJoCo threads.
    progress : callable, optional
        ``progress(label, done_steps, total_steps)``.
    verify : bool
        Drive each route's winning schedule again and raise ``RuntimeError`` unless it
        returns the bound (to 1e-9).
    **env_kwargs
        Env arguments (``version``, ``weights``, ...); discrete actions.
    """
    specs = [r if isinstance(r, RouteSpec) else frozen_route(r) for r in routes]
    names = [s.name for s in specs]
    n = len(specs)
    env_kwargs = {**env_kwargs, "action_type": "discrete"}
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    nl = probe.level_values.size
    # with the dock horizon the dock action is the last discrete index
    dock = nl if "dock_distance" in probe.feature_names else -1
    nopt = nl + (dock >= 0)  # fixed options: the presets and the dock action
    change_w = probe.config.weights.get("level_change", 0.0) * probe.config.reward_scale
    speed_i = probe.feature_names.index("speed")
    period = probe.config.decision_period
    levels = probe.level_values.copy()
    probe.close()

    def drive(label: str, policy: Callable[..., np.ndarray]) -> list[dict[str, np.ndarray]]:
        cb = None if progress is None else (lambda d, t: progress(label, d, t))
        res = run_policy(
            policy, specs, seed, name=label, nthread=nthread, progress=cb, trace=True,
            **env_kwargs,
        )  # fmt: skip
        return [r.trace for r in res]  # type: ignore[misc]

    runs: dict[str, list[dict[str, np.ndarray]]] = {}
    by_policy: dict[str, dict[str, RunResult]] = {}
    for r in traces:
        if r.trace is None:
            raise ValueError(f"traces: the run of {r.policy!r} on {r.route!r} has no trace")
        by_policy.setdefault(r.policy, {})[r.route] = r
    for pname, rr in by_policy.items():
        if set(names) <= set(rr):
            runs[pname] = [rr[nm].trace for nm in names]  # type: ignore[misc]
    fixed: list[list[dict[str, np.ndarray]]] = []
    for lv in range(nopt):
        got = next(
            (
                r
                for r in runs.values()
                if all(np.array_equal(t["action"], np.full(t["action"].size, lv)) for t in r)
            ),
            None,
        )
        if got is None:
            what = "dock" if lv == dock else f"preset {lv}"
            got = drive(f"bound: fixed {what}", lambda o, i, f, lv=lv: np.full(len(o), lv))
            runs["fixed:dock" if lv == dock else f"fixed:{lv}"] = got
        fixed.append(got)
    for cname, pol in (candidates or {}).items():
        if cname not in runs:
            runs[cname] = drive(f"bound: candidate {cname}", pol)

    x0 = [fixed[0][i]["x"] for i in range(n)]
    # DP options per route in height order (the dock's height is the route's own)
    dock_h = [float(s.dock[1]) if s.dock else 0.0 for s in specs]
    orders = [np.argsort(np.append(levels, dock_h[i])[:nopt], kind="stable") for i in range(n)]
    predicted = np.zeros(n)
    for si, sec in enumerate(sections):
        edges, scheds = [], []
        for i in range(n):
            x = x0[i]
            e = np.arange(x[0], x[-1] + sec, sec)
            gains = np.zeros((nopt, e.size))
            for lv in range(nopt):
                idx = np.clip(np.searchsorted(e, fixed[lv][i]["x"], side="right") - 1, 0, None)
                np.add.at(gains[lv], idx, fixed[lv][i]["reward"])
            sched, obj = dp_schedule(gains[orders[i]], change_w, max_jump)
            edges.append(e)
            scheds.append(orders[i][sched])
            if si == 0:
                predicted[i] = obj
        for lead in leads:
            label = f"dp:{sec:g}m:{lead:g}s"
            runs[label] = drive(f"bound: {label}", _Follow(speed_i, edges, scheds, lead))
    if splice > 0:
        usable = [
            r for r in runs.values() if all(np.issubdtype(t["action"].dtype, np.integer) for t in r)
        ]
        acts = [_splice([r[i] for r in usable], splice, change_w) for i in range(n)]
        runs["splice"] = drive("bound: splice", _Schedule(acts))
    labels = list(runs)
    scores = np.array([[float(t["reward"].sum()) for t in runs[c]] for c in labels])
    schedules = {c: [np.asarray(t["action"]) for t in runs[c]] for c in labels}

    lead_best = np.full(n, np.nan)
    lead_ret = np.full(n, np.nan)
    with_dock = [i for i in range(n) if specs[i].dock] if dock >= 0 and len(dock_leads) else []
    if with_dock:
        # Two cruises per route: the best schedule's, and the normal level (what the
        # dock rules cruise at); a route's second is skipped where they are the same.
        best0 = np.argmax(scores, axis=0)
        normal = int(np.argmin(np.abs(levels)))
        cruise, arrive = [], []
        for i in range(n):
            c = _cruise(schedules[labels[best0[i]]][i], dock)
            if c.size and c[0] < 0:  # docked throughout: cruise at normal level
                c[:] = normal
            cruise.append(c)
            arrive.append(_arrival_step(x0[i], float(specs[i].dock[0])) if specs[i].dock else 0)
        for i in range(n):
            cruise.append(np.full(cruise[i].size, normal, dtype=np.int64))
        twice = [specs[i % n] for i in range(2 * n)]
        seeds2 = episode_seeds(seed, twice)
        searched = [
            (j % n) in with_dock and (j < n or not np.array_equal(cruise[j], cruise[j - n]))
            for j in range(2 * n)
        ]

        def steps_of(t: Sequence[float], j: int) -> list[int]:
            i = j % n
            return sorted({max(arrive[i] - round(tt / period), 0) for tt in t})

        coarse = [steps_of(dock_leads, j) if searched[j] else [] for j in range(2 * n)]
        if progress is not None:
            progress("bound: dock timing (coarse)", 0, 1)
        got = fan_out_switches(twice, cruise, coarse, dock, seeds2, nthread, **env_kwargs)
        fine: list[list[int]] = []
        for j in range(2 * n):
            if not got[j]:
                fine.append([])
                continue
            sw = sorted(got[j])
            b = sw.index(max(sw, key=lambda s, g=got[j]: g[s]))
            lo, hi = sw[max(b - 1, 0)], sw[min(b + 1, len(sw) - 1)]
            fine.append([s for s in range(lo, hi + 1) if s not in got[j]])
        if any(fine):
            if progress is not None:
                progress("bound: dock timing (fine)", 0, 1)
            more = fan_out_switches(twice, cruise, fine, dock, seeds2, nthread, **env_kwargs)
            for j in range(2 * n):
                got[j].update(more[j])
        row = scores.min(axis=0).copy()  # routes without a search: never the best
        sched_dock = [np.asarray(schedules[labels[best0[i]]][i]) for i in range(n)]
        for i in with_dock:
            cands = [(got[j][s], s, j) for j in (i, i + n) for s in got[j]]
            val, s_best, j_best = max(cands)
            row[i] = val
            lead_best[i] = (arrive[i] - s_best) * period
            lead_ret[i] = val
            a = cruise[j_best].copy()
            a[s_best:] = dock
            sched_dock[i] = a
        labels.append("dock_timing")
        scores = np.vstack([scores, row])
        schedules["dock_timing"] = sched_dock
    best = np.argmax(scores, axis=0)
    result = BoundResult(
        tuple(names),
        scores[best, np.arange(n)],
        tuple(labels),
        scores,
        tuple(labels[b] for b in best),
        predicted,
        tuple(np.asarray(schedules[labels[b]][i]) for i, b in enumerate(best)),
        lead_best,
        lead_ret,
    )
    if verify:
        again = run_policy(
            _Schedule(list(result.schedules)), specs, seed, nthread=nthread, **env_kwargs
        )
        bad = [
            (nm, r.reward, float(b))
            for nm, r, b in zip(names, again, result.returns, strict=True)
            if abs(r.reward - b) > 1e-9
        ]
        if bad:
            raise RuntimeError(f"clairvoyant bound: replayed schedules do not return it: {bad}")
    return result

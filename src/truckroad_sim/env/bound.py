"""Clairvoyant upper bound of the ride-height task: dynamic programming over levels.

A clairvoyant controller knows the whole route. It is built and scored by simulation:

1. every route is driven at each fixed level preset; the rewards of each run are summed
   per route section (``section`` metres of front-axle travel), giving ``R[level, s]``;
2. dynamic programming picks one preset per section maximising
   ``sum_s R[l_s, s] - change_cost * [l_s != l_{s-1}]`` with at most ``max_jump``
   presets of change between neighbouring sections (the valve moves the level at
   10-15 mm/s and the ECU filters over 5 s, so a section of 100 m at 80 km/h allows
   about one preset step);
3. the schedule is driven in the env, each section's level commanded ``lead`` seconds
   before the front axle enters it (the ECU's lag), and the clairvoyant takes, per
   route, the best of the simulated candidates (the DP schedules for each ``lead`` and
   the fixed levels). That value is the bound.

It is a bound in the practical sense only: nothing causal sees more than the route,
but the DP works on fixed-level section rewards and a simple command timing, so it is
not optimal. Measured on the first 16 v1 test routes it is above every tuned baseline in
mean return and on 15 of 16 routes; on one (``v1-test-007``) the inhibited speed rule
beat it by 0.036 EUR cents (``tests/test_env.py``, slow). Finer sections, more leads or
a search over the commanded times would tighten it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from truckroad_sim.env.routes import RouteSpec, frozen_route
from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = ["BoundResult", "clairvoyant_bound", "dp_schedule"]


@dataclass(frozen=True)
class BoundResult:
    """The bound per route and how it was reached."""

    routes: tuple[str, ...]
    returns: np.ndarray  # (routes,) best simulated return per route
    fixed: np.ndarray  # (levels, routes) return at each fixed preset
    dp_predicted: np.ndarray  # (routes,) DP objective (from the fixed-level runs)
    dp_scored: np.ndarray  # (leads, routes) simulated return of the DP schedules
    leads: tuple[float, ...]
    choice: tuple[str, ...]  # per route: "fixed:<i>" or "dp:<lead>"
    schedules: tuple[np.ndarray, ...]  # per route: preset index per section


def _drive(
    routes: Sequence[RouteSpec],
    policy: Callable[[RideHeightVectorEnv, np.ndarray], np.ndarray],
    seed: int,
    nthread: int,
    env_kwargs: dict[str, Any],
    progress: Callable[[int, int], None] | None,
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Per truck: reward and front-axle position [m] at the start of every step."""
    env = RideHeightVectorEnv(len(routes), nthread=nthread, autoreset=False, **env_kwargs)
    env.reset(seed=seed, options={"routes": list(routes)})
    n = len(routes)
    rew: list[list[float]] = [[] for _ in range(n)]
    xs: list[list[float]] = [[] for _ in range(n)]
    total = int(env.core.n_steps.sum())
    k = 0
    while not env.finished.all():
        live = ~env.finished
        x_now = np.array([env.core.routes[i].x_ctrl[env.core.step_i[i]] for i in range(n)])
        act = policy(env, x_now)
        _, r, *_ = env.step(act)
        for i in np.flatnonzero(live):
            rew[i].append(float(r[i]))
            xs[i].append(float(x_now[i]))
        k += 1
        if progress is not None and k % 50 == 0:
            progress(int(env.core.step_i.sum()), total)
    env.close()
    return [np.array(r) for r in rew], [np.array(x) for x in xs]


def dp_schedule(
    gains: np.ndarray, change_cost: float, max_jump: int = 1
) -> tuple[np.ndarray, float]:
    """Best preset per section for section rewards ``gains`` (levels, sections).

    Starts at any preset; a change between sections costs ``change_cost`` and may move at
    most ``max_jump`` presets. Returns the schedule and its objective.
    """
    nl, ns = gains.shape
    val = gains[:, 0].copy()
    back = np.zeros((nl, ns), dtype=np.int64)
    for s in range(1, ns):
        new = np.full(nl, -np.inf)
        for j in range(nl):
            for i in range(max(0, j - max_jump), min(nl, j + max_jump + 1)):
                v = val[i] - (change_cost if i != j else 0.0)
                if v > new[j]:
                    new[j], back[j, s] = v, i
        val = new + gains[:, s]
    sched = np.empty(ns, dtype=np.int64)
    sched[-1] = int(np.argmax(val))
    for s in range(ns - 1, 0, -1):
        sched[s - 1] = back[sched[s], s]
    return sched, float(val.max())


def clairvoyant_bound(
    routes: Sequence[str | RouteSpec],
    *,
    section: float = 100.0,
    leads: Sequence[float] = (4.0, 8.0),
    max_jump: int = 1,
    seed: int = 0,
    nthread: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    **env_kwargs: Any,
) -> BoundResult:
    """The clairvoyant bound on ``routes`` (see the module docstring).

    Parameters
    ----------
    routes : sequence of str or RouteSpec
        Frozen route names or specs.
    section : float
        Section length [m] of the schedule.
    leads : sequence of float
        Anticipation times [s] tried when scoring the schedule.
    max_jump : int
        Most presets of change between neighbouring sections.
    seed : int
        Reset seed (as the evaluation's).
    nthread : int
        MuJoCo threads.
    progress : callable, optional
        ``progress(label, done_steps, total_steps)``.
    **env_kwargs
        Env arguments (``version``, ``weights``, ...); discrete actions.
    """
    specs = [r if isinstance(r, RouteSpec) else frozen_route(r) for r in routes]
    env_kwargs = {**env_kwargs, "action_type": "discrete"}
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    nl = probe.level_values.size
    change_w = probe.config.weights.get("level_change", 0.0) * probe.config.reward_scale
    probe.close()

    def cb(label: str) -> Callable[[int, int], None] | None:
        return None if progress is None else (lambda d, t: progress(label, d, t))

    fixed_rew, fixed_x = [], []
    for lv in range(nl):
        r, x = _drive(
            specs,
            lambda env, x, lv=lv: np.full(x.size, lv),
            seed,
            nthread,
            env_kwargs,
            cb(f"bound: fixed preset {lv}"),
        )
        fixed_rew.append(r)
        fixed_x.append(x)
    n = len(specs)
    fixed = np.array([[fixed_rew[lv][i].sum() for i in range(n)] for lv in range(nl)])
    schedules, predicted, edges = [], np.zeros(n), []
    for i in range(n):
        x = fixed_x[0][i]
        e = np.arange(x[0], x[-1] + section, section)
        edges.append(e)
        ns = e.size
        gains = np.zeros((nl, ns))
        for lv in range(nl):
            sec = np.clip(np.searchsorted(e, fixed_x[lv][i], side="right") - 1, 0, ns - 1)
            np.add.at(gains[lv], sec, fixed_rew[lv][i])
        sched, obj = dp_schedule(gains, change_w, max_jump)
        schedules.append(sched)
        predicted[i] = obj
    scored = np.zeros((len(leads), n))
    for li, lead in enumerate(leads):

        def follow(env: RideHeightVectorEnv, x: np.ndarray, lead: float = lead) -> np.ndarray:
            v = env.core.v_hist[:, -1]
            out = np.empty(x.size, dtype=np.int64)
            for i in range(x.size):
                e = edges[i]
                s = int(
                    np.clip(np.searchsorted(e, x[i] + v[i] * lead, side="right") - 1, 0, e.size - 1)
                )
                out[i] = schedules[i][s]
            return out

        r, _ = _drive(specs, follow, seed, nthread, env_kwargs, cb(f"bound: DP lead {lead} s"))
        scored[li] = [ri.sum() for ri in r]
    cands = np.vstack([fixed, scored])
    labels = [f"fixed:{lv}" for lv in range(nl)] + [f"dp:{lead:g}" for lead in leads]
    best = np.argmax(cands, axis=0)
    return BoundResult(
        tuple(s.name for s in specs),
        cands[best, np.arange(n)],
        fixed,
        predicted,
        scored,
        tuple(float(x) for x in leads),
        tuple(labels[b] for b in best),
        tuple(schedules),
    )

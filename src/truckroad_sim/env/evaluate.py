"""Evaluate ride-height policies on frozen routes: return with its interval, costs per 100 km.

Each (policy, seed) drives every route once in a :class:`RideHeightVectorEnv` (one
sub-env per route, all stepped together in C, ``autoreset=False`` so a finished truck
costs no more steps). Per run: the return and the totals of every numeric info term.
:func:`summarise` gives per policy the mean return per route with a bootstrap 95 %
interval over routes, and the v0 rates per 100 km (aero energy saved [MJ] and as a
share of the drag energy [%], rear bump-stop hits, near misses, level changes, air [NL])
or the v1 costs per 100 km in their units. :func:`compare` gives the paired difference
of two policies' returns on the same routes with its bootstrap interval. The rule
baselines are deterministic, so their seeds repeat one result (run once); the random
policy and learned agents may vary.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from truckroad_sim.env.baselines import (
    BASELINES,
    DOCK_BASELINES,
    DOCK_DISTANCE,
    DOCK_SPEED,
    Policy,
    make_baseline,
)
from truckroad_sim.env.routes import (
    FROZEN_ROUTES,
    RouteSpec,
    episode_seed,
    frozen_route,
    route_set,
)
from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = [
    "TEST_ROUTES",
    "ProgressPrinter",
    "RunResult",
    "bootstrap_mean",
    "compare",
    "dock_returns",
    "episode_seeds",
    "evaluate",
    "format_table",
    "pareto_plot",
    "route_names",
    "run_policy",
    "summarise",
]

#: The held-out v0 test routes (never drawn in training: fixed seeds 90000+).
TEST_ROUTES = tuple(name for name in FROZEN_ROUTES if name.startswith("test-"))
_DETERMINISTIC = {
    "fixed_normal",
    "fixed_lowest",
    "fixed_highest",
    "speed_rule",
    "speed_rule_inhibited",
    "level_roughness_rule",
    "dock_at_stop",
    "dock_approach",
    "oracle",
}


def route_names(which: str, count: int | None = None) -> tuple[str, ...]:
    """Names of a frozen route set: ``test`` (v0), ``v1-train``/``v1-validation``/``v1-test``.

    ``count`` keeps the first ``count`` routes of the set.
    """
    if which == "test":
        names = TEST_ROUTES
    elif which.startswith("v1-") and which[3:] in ("train", "validation", "test"):
        names = tuple(s.name for s in route_set(which[3:]))
    else:
        raise ValueError(f"route set {which!r}: use test (v0), v1-train, v1-validation or v1-test")
    if count is not None:
        if count < 1:
            raise ValueError(f"route count must be >= 1, got {count}")
        names = names[:count]
    return names


@dataclass(frozen=True)
class RunResult:
    """Totals of one policy on one route with one seed."""

    policy: str
    route: str
    payload: str
    seed: int
    distance: float  # [m]
    duration: float  # [s]
    aero_saved: float  # [J]
    drag_energy: float  # [J]
    bump_hits: int
    near_miss: int
    level_changes: int
    air_used: float  # [NL]
    reward: float
    diverged: bool
    totals: dict[str, float] = field(default_factory=dict)  # every numeric info term
    #: With ``run_policy(trace=True)``: per agent step the action, the reward and the
    #: front-axle position at the step's start [m] (arrays); None otherwise.
    trace: dict[str, np.ndarray] | None = field(default=None, repr=False, compare=False)

    def per_100km(self, value: float) -> float:
        """``value`` scaled to 100 km of this run's distance."""
        return value * 1e5 / self.distance


def _spec(route: str | RouteSpec) -> RouteSpec:
    return route if isinstance(route, RouteSpec) else frozen_route(route)


def episode_seeds(seed: int, routes: Sequence[str | RouteSpec]) -> list[int]:
    """Reset seed of each route's episode in an evaluation with ``seed``.

    :func:`~truckroad_sim.env.routes.episode_seed` of ``seed`` and the route's name, not
    ``seed`` plus the route's place in the list: a route's run (the noise and dropouts
    of its road preview) is then the same whichever routes are driven beside it, so a
    subset of a test set reproduces the full set's runs, and a route listed twice gets
    the same episode twice.
    """
    return [episode_seed(seed, _spec(r).name) for r in routes]


def run_policy(
    policy: Policy | Callable[..., np.ndarray],
    routes: Sequence[str | RouteSpec],
    seed: int = 0,
    *,
    name: str | None = None,
    nthread: int = 0,
    progress: Callable[[int, int], None] | None = None,
    trace: bool = False,
    **env_kwargs: Any,
) -> list[RunResult]:
    """Drive every route of ``routes`` once with ``policy``; totals per route.

    Parameters
    ----------
    policy : callable
        ``policy(obs (n, d), info (dict of (n,) arrays), first (n,) bool) -> actions``.
    routes : sequence of str or RouteSpec
        Frozen route names or specs, one sub-env each.
    seed : int
        Seed of the evaluation: each route's episode is reset with
        :func:`episode_seeds` of it (its own seed whichever routes run beside it).
    nthread : int
        MuJoCo threads (0: all CPUs).
    progress : callable, optional
        ``progress(done_steps, total_steps)`` every 50 steps.
    trace : bool
        Keep each run's actions, rewards and positions per step (``RunResult.trace``).
    **env_kwargs
        :class:`~truckroad_sim.env.RideHeightEnv` arguments.
    """
    env = RideHeightVectorEnv(len(routes), nthread=nthread, autoreset=False, **env_kwargs)
    specs = [_spec(r) for r in routes]
    obs, info = env.reset(seed=episode_seeds(seed, specs), options={"routes": specs})
    n = len(routes)
    total_steps = int(env.core.n_decisions.sum())
    if env.config.max_episode_steps is not None:
        total_steps = int(np.minimum(env.core.n_decisions, env.config.max_episode_steps).sum())
    sums: dict[str, np.ndarray] = {}
    steps = np.zeros(n, dtype=np.int64)
    rew = np.zeros(n)
    div = np.zeros(n, dtype=bool)
    first = np.ones(n, dtype=bool)
    k = 0
    traces: list[list[tuple[Any, float, float]]] = [[] for _ in range(n)]
    while not env.finished.all():
        act = policy(obs, info, first)
        first[:] = False
        live = ~env.finished
        if trace:
            x0 = [env.core.routes[i].x_ctrl[env.core.step_i[i]] for i in range(n)]
        obs, r, _term, _trunc, info = env.step(act)
        if trace:
            a = np.asarray(act).reshape(n, -1)
            for i in np.flatnonzero(live):
                traces[i].append((a[i].copy(), float(r[i]), float(x0[i])))
        rew[live] += r[live]
        steps[live] += 1
        for key, val in info.items():
            if key.startswith("_") or not isinstance(val, np.ndarray) or val.dtype == object:
                continue
            if key in ("x", "speed", "level", "level_command", "min_clearance", "road_class"):
                continue
            if key == "class_ahead":
                continue
            acc = sums.setdefault(key, np.zeros(n))
            acc[live] += val[live].astype(float)
        div |= live & info.get("sim_diverged", np.zeros(n, dtype=bool)).astype(bool)
        k += 1
        if progress is not None and k % 50 == 0:
            progress(int(steps.sum()), total_steps)
    if progress is not None:
        progress(int(steps.sum()), total_steps)
    periods = env.core.step_i.copy()  # control periods driven
    dist = np.array(
        [
            float(env.core.routes[i].x_ctrl[periods[i]] - env.core.routes[i].x_ctrl[0])
            for i in range(n)
        ]
    )
    env.close()
    pname = name or getattr(policy, "name", "policy")
    z = np.zeros(n)
    return [
        RunResult(
            pname,
            specs[i].name,
            specs[i].payload,
            seed,
            float(dist[i]),
            float(periods[i] * env.core.cfg.control_period),
            float(sums.get("aero_energy_saved", z)[i]),
            float(sums.get("drag_energy", z)[i]),
            int(sums.get("bump_hits", z)[i]),
            int(sums.get("near_miss", z)[i]),
            int(sums.get("level_change", z)[i]),
            float(sums.get("air_used", z)[i]),
            float(rew[i]),
            bool(div[i]),
            {k: float(v[i]) for k, v in sums.items() if k != "sim_diverged"},
            _trace(traces[i]) if trace else None,
        )
        for i in range(n)
    ]


def _trace(rows: list[tuple[Any, float, float]]) -> dict[str, np.ndarray]:
    act = np.array([a for a, _, _ in rows])
    if act.ndim == 2 and act.shape[1] == 1:
        act = act[:, 0]
    return {
        "action": act,
        "reward": np.array([r for _, r, _ in rows]),
        "x": np.array([x for _, _, x in rows]),
    }


def dock_returns(
    distance: float,
    routes: Sequence[str | RouteSpec],
    seed: int = 0,
    *,
    nthread: int = 0,
    **env_kwargs: Any,
) -> list[float]:
    """Return per route [EUR cents] of the ``dock_approach`` rule that commands the dock
    from ``distance`` [m] before it at any speed; at or below ``DOCK_DISTANCE`` it docks
    on arrival (``DOCK_DISTANCE`` m, ``DOCK_SPEED`` m/s). ``env_kwargs`` as in
    :func:`run_policy` (e.g. ``version="v1"``)."""
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    rule = make_baseline(
        "dock_approach",
        probe,
        dock_distance=max(distance, DOCK_DISTANCE),
        dock_speed=DOCK_SPEED if distance <= DOCK_DISTANCE else 30.0,
    )
    probe.close()
    runs = run_policy(rule, routes, seed, name=f"dock@{distance:g}", nthread=nthread, **env_kwargs)
    return [r.reward for r in runs]


def evaluate(
    policies: Sequence[str] | None = None,
    routes: Sequence[str | RouteSpec] = TEST_ROUTES,
    seeds: Sequence[int] = (0, 1, 2),
    *,
    nthread: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    params: dict[str, dict[str, Any]] | None = None,
    trace: bool = False,
    **env_kwargs: Any,
) -> list[RunResult]:
    """Run baselines ``policies`` on ``routes`` for ``seeds`` (deterministic ones once).

    ``policies`` None: every baseline the env takes (the dock baselines need v1's dock
    horizon).

    ``params`` maps a baseline name to keyword arguments of its constructor (tuned
    thresholds); ``progress(label, done, total)`` reports steps; ``trace`` keeps the
    per-step actions and rewards (for :func:`~truckroad_sim.env.bound.clairvoyant_bound`).
    """
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    if policies is None:
        dock = "dock_distance" in probe.feature_names
        policies = [p for p in BASELINES if dock or p not in DOCK_BASELINES]
    out: list[RunResult] = []
    for pname in policies:
        for s in seeds[:1] if pname in _DETERMINISTIC else seeds:
            pol = make_baseline(pname, probe, seed=s, **(params or {}).get(pname, {}))
            cb = None if progress is None else (lambda d, t, p=pname: progress(p, d, t))
            out += run_policy(
                pol, routes, s, name=pname, nthread=nthread, progress=cb, trace=trace,
                **env_kwargs,
            )  # fmt: skip
    return out


class ProgressPrinter:
    """``progress(label, done, total)`` printing steps, rate and ETA to a stream."""

    def __init__(self, stream: Any, total_runs: int = 1) -> None:
        self.stream, self.total_runs = stream, total_runs
        self.t0 = time.perf_counter()
        self.label: str | None = None
        self.run = 0
        self.last = 0.0

    def __call__(self, label: str, done: int, total: int) -> None:
        now = time.perf_counter()
        if label != self.label:
            self.label, self.run, self.t_run = label, self.run + 1, now
        if done == 0 or (now - self.last < 2.0 and done < total):
            return
        self.last = now
        el = now - self.t_run
        rate = done / el if el > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else float("nan")
        print(
            f"[{self.run}/{self.total_runs}] {label}: {done}/{total} env-steps "
            f"({rate:.0f}/s), run ETA {eta:.0f} s, elapsed {now - self.t0:.0f} s",
            file=self.stream,
            flush=True,
        )


def bootstrap_mean(
    x: np.ndarray, rng: np.random.Generator, n: int = 4000
) -> tuple[float, float, float]:
    """Mean and percentile-bootstrap 95 % interval of ``x``."""
    if x.size == 1:
        return float(x[0]), float(x[0]), float(x[0])
    idx = rng.integers(0, x.size, (n, x.size))
    bs = x[idx].mean(axis=1)
    lo, hi = np.percentile(bs, [2.5, 97.5])
    return float(x.mean()), float(lo), float(hi)


def _boot_rate(x: np.ndarray, w: np.ndarray, rng: np.random.Generator, n: int = 2000) -> tuple:
    """Distance-weighted mean and bootstrap 95 % interval of per-run rates."""
    mean = float((x * w).sum() / w.sum())
    idx = rng.integers(0, x.size, (n, x.size))
    bs = (x[idx] * w[idx]).sum(axis=1) / w[idx].sum(axis=1)
    lo, hi = np.percentile(bs, [2.5, 97.5])
    return mean, float(lo), float(hi)


def _per_route(results: Sequence[RunResult], pname: str) -> dict[str, float]:
    """Return per route of ``pname``, averaged over its seeds."""
    by: dict[str, list[float]] = {}
    for r in results:
        if r.policy == pname:
            by.setdefault(r.route, []).append(r.reward)
    return {k: float(np.mean(v)) for k, v in by.items()}


def summarise(results: Sequence[RunResult], seed: int = 0) -> list[dict[str, Any]]:
    """Per policy: mean return per route [95 % CI], rates per 100 km [95 % CI]."""
    rng = np.random.default_rng(seed)
    rows = []
    for pname in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == pname]
        w = np.array([r.distance for r in rs])
        row: dict[str, Any] = {"policy": pname, "runs": len(rs), "km": float(w.sum() / 1e3)}
        per = np.array(list(_per_route(results, pname).values()))
        row["return"], lo, hi = bootstrap_mean(per, rng)
        row["return_ci"] = (lo, hi)
        for key, fn in (
            ("aero_MJ_per_100km", lambda r: r.per_100km(r.aero_saved) / 1e6),
            ("hits_per_100km", lambda r: r.per_100km(r.bump_hits)),
            ("near_miss_per_100km", lambda r: r.per_100km(r.near_miss)),
            ("changes_per_100km", lambda r: r.per_100km(r.level_changes)),
            ("air_NL_per_100km", lambda r: r.per_100km(r.air_used)),
        ):
            m, lo, hi = _boot_rate(np.array([fn(r) for r in rs]), w, rng)
            row[key], row[key + "_ci"] = m, (lo, hi)
        drag = sum(r.drag_energy for r in rs)
        row["aero_saved_pct"] = 100.0 * sum(r.aero_saved for r in rs) / drag if drag else 0.0
        for key in sorted({k for r in rs for k in r.totals if k.startswith("cost_")}):
            row[f"{key}_per_100km"] = float(sum(r.totals.get(key, 0.0) for r in rs) * 1e5 / w.sum())
        row["diverged"] = sum(r.diverged for r in rs)
        rows.append(row)
    return rows


def compare(results: Sequence[RunResult], a: str, b: str, seed: int = 0) -> dict[str, float]:
    """Paired difference of mean return per route, ``a - b``, with its bootstrap 95 % CI.

    Only routes both policies drove count (returns averaged over seeds per route).
    """
    ra, rb = _per_route(results, a), _per_route(results, b)
    common = [k for k in ra if k in rb]
    if not common:
        raise ValueError(f"policies {a!r} and {b!r} share no route")
    d = np.array([ra[k] - rb[k] for k in common])
    m, lo, hi = bootstrap_mean(d, np.random.default_rng(seed))
    return {"a": a, "b": b, "routes": len(common), "diff": m, "lo": lo, "hi": hi}


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Plain-text table of :func:`summarise` rows: return [95 % CI] first."""
    v1 = any(k.startswith("cost_") for r in rows for k in r)
    head = f"{'policy':24s} {'runs':>4s} {'km':>6s} {'return/route [95% CI]':>30s}"
    if v1:
        keys = sorted({k for r in rows for k in r if k.startswith("cost_")})
        head += "".join(f" {k[5:-10]:>12s}" for k in keys)
        lines = [head, " " * 66 + "costs per 100 km in their units (see COST_UNITS)"]
        for r in rows:
            lo, hi = r["return_ci"]
            line = (
                f"{r['policy']:24s} {r['runs']:4d} {r['km']:6.1f} "
                f"{r['return']:10.2f} [{lo:8.2f},{hi:8.2f}]"
            )
            line += "".join(f" {r.get(k, 0.0):12.3f}" for k in keys)
            lines.append(line)
        return "\n".join(lines)
    head += (
        f" {'aero MJ/100km [95% CI]':>26s} {'%drag':>6s} "
        f"{'hits/100km [95% CI]':>24s} {'near/100km':>10s} {'chg/100km':>9s} {'air NL/100km':>12s}"
    )
    lines = [head]
    for r in rows:
        lo, hi = r["return_ci"]
        a, (alo, ahi) = r["aero_MJ_per_100km"], r["aero_MJ_per_100km_ci"]
        h, (hlo, hhi) = r["hits_per_100km"], r["hits_per_100km_ci"]
        lines.append(
            f"{r['policy']:24s} {r['runs']:4d} {r['km']:6.1f} "
            f"{r['return']:10.2f} [{lo:8.2f},{hi:8.2f}] "
            f"{a:8.3f} [{alo:7.3f},{ahi:7.3f}] {r['aero_saved_pct']:6.2f} "
            f"{h:7.1f} [{hlo:6.1f},{hhi:6.1f}] {r['near_miss_per_100km']:10.1f} "
            f"{r['changes_per_100km']:9.1f} {r['air_NL_per_100km']:12.1f}"
        )
    return "\n".join(lines)


def pareto_plot(rows: Sequence[dict[str, Any]], path: str | None = None) -> Any:
    """Aero energy saved vs bump-stop hits per 100 km, Pareto-efficient policies joined."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    xs = np.array([r["hits_per_100km"] for r in rows])
    ys = np.array([r["aero_MJ_per_100km"] for r in rows])
    for r, x, y in zip(rows, xs, ys, strict=True):
        xe = np.abs(np.array(r["hits_per_100km_ci"]) - x)[:, None]
        ye = np.abs(np.array(r["aero_MJ_per_100km_ci"]) - y)[:, None]
        ax.errorbar(x, y, xerr=xe, yerr=ye, fmt="o", capsize=3)
        ax.annotate(r["policy"], (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    # Pareto front: no other policy has fewer (or equal) hits and more saving.
    eff = [
        i
        for i in range(len(rows))
        if not any(
            (xs[j] <= xs[i]) & (ys[j] >= ys[i]) & ((xs[j] < xs[i]) | (ys[j] > ys[i]))
            for j in range(len(rows))
        )
    ]
    order = sorted(eff, key=lambda i: xs[i])
    ax.plot(xs[order], ys[order], "k--", lw=0.8, label="Pareto front")
    # Hit rates span four decades between the oracle and the lowest fixed level.
    ax.set_xscale("symlog", linthresh=10.0)
    ax.set_xlabel("rear bump-stop hits per 100 km (symlog)")
    ax.set_ylabel("aero energy saved vs normal level [MJ / 100 km]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    if path is not None:
        from truckroad_sim.io import atomic_path

        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120)
    return fig


def results_as_dicts(results: Sequence[RunResult]) -> list[dict[str, Any]]:
    """JSON-able records."""
    return [{k: v for k, v in asdict(r).items() if k != "trace"} for r in results]

"""Evaluate ride-height policies on frozen held-out routes: energy saved vs bump hits.

Each (policy, seed) runs every route once in a :class:`RideHeightVectorEnv` (one
sub-env per route, all stepped together in C). Reported per 100 km: aero energy saved
relative to normal level [MJ] and as a share of the drag energy [%], rear bump-stop
hits, near misses, level changes and air used [NL]; with bootstrap 95 % intervals over
routes x seeds. The rule baselines are deterministic, so their seeds repeat one result
(run once, said so in the table); the random policy and learned agents vary.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from truckroad_sim.env.baselines import BASELINES, Policy, make_baseline
from truckroad_sim.env.routes import FROZEN_ROUTES
from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = ["TEST_ROUTES", "RunResult", "evaluate", "pareto_plot", "run_policy", "summarise"]

#: The held-out test routes (never drawn in training: fixed seeds 90000+).
TEST_ROUTES = tuple(name for name in FROZEN_ROUTES if name.startswith("test-"))
_DETERMINISTIC = {"fixed_normal", "fixed_lowest", "speed_rule", "speed_rule_inhibited", "oracle"}


@dataclass(frozen=True)
class RunResult:
    """Totals of one policy on one route with one seed."""

    policy: str
    route: str
    payload: str
    seed: int
    distance: float  # [m]
    aero_saved: float  # [J]
    drag_energy: float  # [J]
    bump_hits: int
    near_miss: int
    level_changes: int
    air_used: float  # [NL]
    reward: float
    diverged: bool

    def per_100km(self, value: float) -> float:
        """``value`` scaled to 100 km of this run's distance."""
        return value * 1e5 / self.distance


def run_policy(
    policy: Policy | Callable[..., np.ndarray],
    routes: Sequence[str],
    seed: int = 0,
    *,
    name: str | None = None,
    nthread: int = 0,
    **env_kwargs: Any,
) -> list[RunResult]:
    """Drive every route of ``routes`` once with ``policy``; totals per route."""
    env = RideHeightVectorEnv(len(routes), nthread=nthread, **env_kwargs)
    obs, info = env.reset(seed=seed, options={"routes": list(routes)})
    n = len(routes)
    tot = {k: np.zeros(n) for k in ("d", "saved", "drag", "hits", "near", "chg", "air", "rew")}
    done = np.zeros(n, dtype=bool)
    div = np.zeros(n, dtype=bool)
    first = np.ones(n, dtype=bool)
    while not done.all():
        act = policy(obs, info, first)
        first[:] = False
        obs, rew, term, trunc, info = env.step(act)
        live = ~done
        tot["d"][live] += info["speed"][live] * env.core.cfg.control_period
        tot["saved"][live] += info["aero_energy_saved"][live]
        tot["drag"][live] += info["drag_energy"][live]
        tot["hits"][live] += info["bump_hits"][live]
        tot["near"][live] += info["near_miss"][live]
        tot["chg"][live] += info["level_change"][live]
        tot["air"][live] += info["air_used"][live]
        tot["rew"][live] += rew[live]
        div |= live & info["sim_diverged"]
        done |= term | trunc
    env.close()
    pname = name or getattr(policy, "name", "policy")
    return [
        RunResult(
            pname,
            routes[i],
            FROZEN_ROUTES[routes[i]].payload if routes[i] in FROZEN_ROUTES else "?",
            seed,
            float(tot["d"][i]),
            float(tot["saved"][i]),
            float(tot["drag"][i]),
            int(tot["hits"][i]),
            int(tot["near"][i]),
            int(tot["chg"][i]),
            float(tot["air"][i]),
            float(tot["rew"][i]),
            bool(div[i]),
        )
        for i in range(n)
    ]


def evaluate(
    policies: Sequence[str] = tuple(BASELINES),
    routes: Sequence[str] = TEST_ROUTES,
    seeds: Sequence[int] = (0, 1, 2),
    *,
    nthread: int = 0,
    **env_kwargs: Any,
) -> list[RunResult]:
    """Run baselines ``policies`` on ``routes`` for ``seeds`` (deterministic ones once)."""
    probe = RideHeightVectorEnv(1, nthread=1, **env_kwargs)
    out: list[RunResult] = []
    for pname in policies:
        for s in seeds[:1] if pname in _DETERMINISTIC else seeds:
            pol = make_baseline(pname, probe, seed=s)
            out += run_policy(pol, routes, s, name=pname, nthread=nthread, **env_kwargs)
    return out


def _boot(x: np.ndarray, w: np.ndarray, rng: np.random.Generator, n: int = 2000) -> tuple:
    """Distance-weighted mean and bootstrap 95 % interval of per-run rates."""
    mean = float((x * w).sum() / w.sum())
    idx = rng.integers(0, x.size, (n, x.size))
    bs = (x[idx] * w[idx]).sum(axis=1) / w[idx].sum(axis=1)
    lo, hi = np.percentile(bs, [2.5, 97.5])
    return mean, float(lo), float(hi)


def summarise(results: Sequence[RunResult], seed: int = 0) -> list[dict[str, Any]]:
    """Per policy: rates per 100 km with bootstrap 95 % intervals over runs."""
    rng = np.random.default_rng(seed)
    rows = []
    for pname in dict.fromkeys(r.policy for r in results):
        rs = [r for r in results if r.policy == pname]
        w = np.array([r.distance for r in rs])
        row: dict[str, Any] = {"policy": pname, "runs": len(rs), "km": float(w.sum() / 1e3)}
        for key, fn in (
            ("aero_MJ_per_100km", lambda r: r.per_100km(r.aero_saved) / 1e6),
            ("hits_per_100km", lambda r: r.per_100km(r.bump_hits)),
            ("near_miss_per_100km", lambda r: r.per_100km(r.near_miss)),
            ("changes_per_100km", lambda r: r.per_100km(r.level_changes)),
            ("air_NL_per_100km", lambda r: r.per_100km(r.air_used)),
        ):
            m, lo, hi = _boot(np.array([fn(r) for r in rs]), w, rng)
            row[key], row[key + "_ci"] = m, (lo, hi)
        row["aero_saved_pct"] = (
            100.0 * sum(r.aero_saved for r in rs) / sum(r.drag_energy for r in rs)
        )
        row["diverged"] = sum(r.diverged for r in rs)
        rows.append(row)
    return rows


def format_table(rows: Sequence[dict[str, Any]]) -> str:
    """Plain-text table of :func:`summarise` rows."""
    head = (
        f"{'policy':22s} {'runs':>4s} {'km':>6s} {'aero MJ/100km [95% CI]':>26s} {'%drag':>6s} "
        f"{'hits/100km [95% CI]':>24s} {'near/100km':>10s} {'chg/100km':>9s} {'air NL/100km':>12s}"
    )
    lines = [head]
    for r in rows:
        a, (alo, ahi) = r["aero_MJ_per_100km"], r["aero_MJ_per_100km_ci"]
        h, (hlo, hhi) = r["hits_per_100km"], r["hits_per_100km_ci"]
        lines.append(
            f"{r['policy']:22s} {r['runs']:4d} {r['km']:6.1f} "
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
    return [asdict(r) for r in results]

"""Benchmark: the chunk plan's pulse forecast against the previous plan.

A rollout call (chunk) that contains the start of a new ECU valve pulse is valid only up
to it: the rest is re-run from there, and in ``simulate()`` the chunk it queued behind
(speculatively, with the old valve plan) is discarded too. ``simulate()`` also watches the
rolling chunk and stops it soon after the ECU decides a pulse, so it rolls far fewer
steps than it asks for: the script counts the steps each call actually rolled. Short
chunks waste fewer steps but each costs 0.5-1.4 ms of bookkeeping, which
``simulate_batch`` pays in full (both threads roll physics) and ``simulate()`` mostly
hides behind its worker thread.

The drives are a mixed set: ISO 8608 classes A-D, the unladen and laden tractor and the
40 t combination, constant 25 and 15 m/s, a stop (20 m/s, standstill 20-30 s), a level
schedule (normal, NL2 at 20 s, normal at 40 s) and a low start (bellows charge 0.85),
60 s each. For each driver the same drives run with the forecast (``DriveRun.next_span``)
and with the previous plan (doubling from 1.25 s, and 1.25 s chunks for the first 15 s,
where the level filter's first correction usually comes), in the same process, and
the script prints the rollout calls, the steps rolled beyond the drives' own (re-runs
and discarded speculation), wall times and their ratio. The step counts are exact and
machine-independent; the wall times are the noisy part.

Run: ``PYTHONPATH=src python benchmarks/bench_chunk_plan.py [--drives 60] [--rounds 1]``.
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any
from unittest.mock import patch

import mujoco.rollout
import numpy as np
from timing import steps_rolled

from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.sim import Case, simulate, simulate_batch
from truckroad_sim.sim.run import DriveRun
from truckroad_sim.vehicle import build_model


def mixed_cases(limit: int | None = None) -> list[Case]:
    """The benchmark's drives (see the module docstring), deterministic."""
    models = {n: build_model(n) for n in ("unladen", "laden_40t", "combination_40t")}
    stop = (np.array([0.0, 15.0, 20.0, 30.0, 35.0, 60.0]), np.array([20, 20, 0, 0, 20, 20.0]))
    speeds: dict[str, Any] = {"c25": 25.0, "c15": 15.0, "stop": stop, "sched": 22.0, "low": 20.0}
    cases = []
    for cls in "ABCD":
        for name, tm in models.items():
            for variant, speed in speeds.items():
                kw: dict[str, Any] = {"duration": 60.0}
                if variant == "sched":
                    kw["level"] = [(0.0, "normal"), (20.0, "NL2"), (40.0, "normal")]
                if variant == "low":
                    kw["charge_scale"] = 0.85
                road = generate(RoadSpec.iso(cls, 1700.0), 100 + len(cases))
                cases.append(Case(road, speed, tm, name=f"{cls}-{name}-{variant}", **kw))
    return cases[:limit]


@contextmanager
def counting() -> Any:
    """Count rollout calls and the steps they rolled while the block runs (a rollout that
    ``simulate()`` stops early rolls fewer than its ``nstep``: counted from the time its
    MjData reached, one rollout per call as in ``sim``)."""
    seen = {"calls": 0, "steps": 0}
    rollout = mujoco.rollout.Rollout.rollout

    def counted(self, model, data, state0, *a, **k):  # type: ignore[no-untyped-def]
        seen["calls"] += 1
        out = rollout(self, model, data, state0, *a, **k)
        seen["steps"] += steps_rolled(model, data, state0, k["nstep"])
        return out

    with patch.object(mujoco.rollout.Rollout, "rollout", counted):
        yield seen


@contextmanager
def previous_plan() -> Any:
    """The plan before the forecast: doubling from 1.25 s, and 1.25 s chunks for the
    first 3 tau_drive (15 s) after the start, where the level filter's first correction
    usually comes."""
    plan = DriveRun._plan_span

    def settle(self: DriveRun, span: int) -> int:
        if self.forecast and self.stop < round(3.0 * self.tm.params.ecu.tau_drive / self.dt):
            return min(span, self.first_span)
        return span

    DriveRun._plan_span = settle  # type: ignore[method-assign]
    try:
        yield
    finally:
        DriveRun._plan_span = plan  # type: ignore[method-assign]


def run(driver: Callable[[list[Case]], list[Any]], cases: list[Case]) -> dict[str, float]:
    with counting() as seen:
        t0 = time.perf_counter()
        drives = driver(cases)
        wall = time.perf_counter() - t0
    steps = sum(d.t.size * d.meta["sim"]["record_every"] for d in drives)
    return {"calls": seen["calls"], "extra": seen["steps"] - steps, "steps": steps, "wall": wall}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--drives", type=int, default=60, help="first N drives of the set (60)")
    ap.add_argument("--rounds", type=int, default=1, help="paired rounds (order alternating)")
    args = ap.parse_args()
    cases = mixed_cases(args.drives)
    drivers = {
        "simulate()": lambda cs: [simulate(**c.kwargs(i)) for i, c in enumerate(cs)],
        "simulate_batch, 2 thr": lambda cs: simulate_batch(cs, nthread=2),
    }
    simulate(**{**cases[0].kwargs(), "duration": 1.0})  # warm-up
    print(
        f"{len(cases)} drives of 60 s, {args.rounds} round(s); "
        f"load average before {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'driver':24s} {'plan':9s} {'calls':>6s} {'extra steps':>12s} {'extra %':>8s} "
        f"{'wall s':>7s}"
    )
    for name, driver in drivers.items():
        res: dict[str, list[dict[str, float]]] = {"forecast": [], "previous": []}
        for r in range(args.rounds):
            for plan in ("forecast", "previous") if r % 2 == 0 else ("previous", "forecast"):
                if plan == "forecast":
                    res[plan].append(run(driver, cases))
                else:
                    with previous_plan():
                        res[plan].append(run(driver, cases))
        for plan, rows in res.items():
            a = rows[0]
            wall = float(np.median([x["wall"] for x in rows]))
            print(
                f"{name:24s} {plan:9s} {a['calls']:6.0f} {a['extra']:12,.0f} "
                f"{100 * a['extra'] / a['steps']:8.2f} {wall:7.2f}"
            )
        ratio = [
            d["wall"] / f["wall"] for f, d in zip(res["forecast"], res["previous"], strict=True)
        ]
        print(f"{name:24s} speed forecast / previous: median {np.median(ratio):.3f} per round")
    print(f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

"""Benchmark: env-steps per second of the ride-height env, single and vectorised.

One agent step is ``decision_period`` of driving: at the v1 default of 1 s, 500 physics
steps of the model's RK4 at 2 ms (0.1 s: 50). Measured in one run, round-robin, on the
same compiled model, for each decision period:

- single env (``RideHeightEnv``, v1, batch of 1 on 1 thread), a level change every 30 s;
- its physics-only ceiling: ``Batch(model, 1, nthread=1).rollout`` of the same number
  of steps with the same control block size and sensordata recording, no Python in
  between;
- vector env (``RideHeightVectorEnv``, ``--envs`` trucks) on 1 and on ``--threads``
  threads, and its ceiling ``Batch(model, envs, nthread).rollout`` likewise.

Ratios env / ceiling are printed (what the ECU, features, costs and Python cost, and the
re-run of the rest of a step after a valve pulse the ECU decided inside it).
Run: ``python benchmarks/bench_env.py [--envs 16] [--threads 2] [--seconds 200]``.

Measured 2026-12-15 (2 shared cores, other jobs running), ratio env / ceiling at the
1 s decision period, with both cores free for the 2-thread case (08:47 UTC, after the
last speed-up): single 0.90 (96 env-steps/s = 96x real time), vector 16 x 1 thread
0.92, 16 x 2 threads 0.90 (187 env-steps/s); earlier runs on a busier machine gave
0.89-0.93, 0.93-0.94 and 0.84-0.94. At 0.1 s: single 0.61-0.66 (Python per step is then
a fifth of the 1 ms of physics), vector 0.80-0.88.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco
import mujoco.batch
import numpy as np

from truckroad_sim.env.core import truck_model
from truckroad_sim.env.ride_height import RideHeightEnv
from truckroad_sim.env.vector import RideHeightVectorEnv

ROUTE = 30000.0  # m: long enough that no episode ends inside a timing


def _actions(k: int, dp: float) -> int:
    """Normal level, 30 s at NL2 every minute (the ECU acts, as under a policy)."""
    return 1 if int(k * dp) // 30 % 2 else 2


def bench_single(dp: float, steps: int) -> float:
    env = RideHeightEnv(version="v1", route_length=ROUTE, decision_period=dp)
    env.reset(seed=0)
    t = time.perf_counter()
    for k in range(steps):
        env.step(_actions(k, dp))
    return steps / (time.perf_counter() - t)


def bench_vector(n: int, threads: int, dp: float, steps: int) -> float:
    env = RideHeightVectorEnv(
        n, nthread=threads, version="v1", route_length=ROUTE, decision_period=dp
    )
    env.reset(seed=0)
    t = time.perf_counter()
    for k in range(steps):
        env.step(np.full(n, _actions(k, dp)))
    return n * steps / (time.perf_counter() - t)


def bench_physics(n: int, threads: int, dp: float, steps: int) -> float:
    """Env-step equivalents per second of the bare batch rollout."""
    tm = truck_model("unladen")
    m = tm.model
    h = round(dp / m.opt.timestep)
    b = mujoco.batch.Batch(m, n, nthread=threads)
    b.reset(keyframe=[tm.key_static] * n)
    ctrl = np.zeros((n, h, m.nu))
    out = {"sensordata": np.empty((n, h, m.nsensordata))}
    spec = int(mujoco.mjtState.mjSTATE_CTRL)
    t = time.perf_counter()
    for _ in range(steps):
        b.rollout(h, ctrl, control_spec=spec, record=("sensordata",), out=out)
    return n * steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=16)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=200.0, help="simulated s per timing")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n = args.envs
    print(f"median of {args.repeats} round-robin repeats; RK4 2 ms; v1 env")
    for dp in (1.0, 0.1):
        s = max(20, round(args.seconds / dp))
        vs = max(10, s // n)
        res: dict[str, list[float]] = {}
        for _ in range(args.repeats):
            res.setdefault("single", []).append(bench_single(dp, s))
            res.setdefault("phys1", []).append(bench_physics(1, 1, dp, s))
            for th in sorted({1, args.threads}):
                res.setdefault(f"vec{th}", []).append(bench_vector(n, th, dp, vs))
                res.setdefault(f"phys{n}x{th}", []).append(bench_physics(n, th, dp, vs))
        med = {k: statistics.median(v) for k, v in res.items()}
        print(f"decision period {dp:g} s ({round(dp / 0.002)} physics steps per env step)")
        r1 = med["single"] / med["phys1"]
        print(
            f"  single env               {med['single']:9.1f} env-steps/s   physics "
            f"{med['phys1']:9.1f}   ratio {r1:.2f}   real-time x{med['single'] * dp:.0f}"
        )
        for th in sorted({1, args.threads}):
            v, p = med[f"vec{th}"], med[f"phys{n}x{th}"]
            print(
                f"  vector env {n:3d} x, {th} thr {v:9.1f} env-steps/s   physics {p:9.1f}   "
                f"ratio {v / p:.2f}   real-time x{v * dp:.0f}"
            )


if __name__ == "__main__":
    main()

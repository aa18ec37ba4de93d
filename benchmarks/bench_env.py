"""Benchmark: env-steps per second of ``TruckRoad/RideHeight-v0``, single and vectorised.

Each env step is 0.1 s of driving = 100 physics substeps at 1 ms. Measured in one run,
round-robin, on the same compiled model:

- single env (``RideHeightEnv``, batch of 1 on 1 thread), fixed action;
- its physics-only ceiling: ``Batch(model, 1, nthread=1).rollout(100, ...)`` with the
  same control block size and sensordata recording, no Python in between;
- vector env (``RideHeightVectorEnv``, ``--envs`` trucks, ``--threads`` threads);
- its ceiling: ``Batch(model, envs, nthread).rollout(100, ...)``.

Ratios env / ceiling are printed (what the ECU, features and rewards in numpy cost).
Run: ``python benchmarks/bench_env.py [--envs 64] [--threads 2] [--steps 300]``.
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


def bench_single(steps: int) -> float:
    env = RideHeightEnv(route_length=20000.0)
    env.reset(seed=0)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(1)
    return steps / (time.perf_counter() - t)


def bench_vector(n: int, threads: int, steps: int) -> float:
    env = RideHeightVectorEnv(n, nthread=threads, route_length=20000.0)
    env.reset(seed=0)
    a = np.ones(n, dtype=np.int64)
    t = time.perf_counter()
    for _ in range(steps):
        env.step(a)
    return n * steps / (time.perf_counter() - t)


def bench_physics(n: int, threads: int, steps: int) -> float:
    """Env-step equivalents per second of the bare batch rollout (100 substeps each)."""
    tm = truck_model("unladen")
    m = tm.model
    b = mujoco.batch.Batch(m, n, nthread=threads)
    b.reset(keyframe=[tm.key_static] * n)
    ctrl = np.zeros((n, 100, m.nu))
    out = {"sensordata": np.empty((n, 100, m.nsensordata))}
    spec = int(mujoco.mjtState.mjSTATE_CTRL)
    t = time.perf_counter()
    for _ in range(steps):
        b.rollout(100, ctrl, control_spec=spec, record=("sensordata",), out=out)
    return n * steps / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--envs", type=int, default=64)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--steps", type=int, default=300, help="env steps per timing")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    n, th, s = args.envs, args.threads, args.steps
    vsteps = max(20, s // 4)
    res: dict[str, list[float]] = {k: [] for k in ("single", "phys1", "vector", "physN")}
    for _ in range(args.repeats):
        res["single"].append(bench_single(s))
        res["phys1"].append(bench_physics(1, 1, s))
        res["vector"].append(bench_vector(n, th, vsteps))
        res["physN"].append(bench_physics(n, th, vsteps))
    med = {k: statistics.median(v) for k, v in res.items()}
    print(f"median of {args.repeats} round-robin repeats; 1 env step = 100 physics steps (0.1 s)")
    print(f"single env              {med['single']:10.0f} env-steps/s")
    r1, rn = med["single"] / med["phys1"], med["vector"] / med["physN"]
    print(f"  physics ceiling (1)   {med['phys1']:10.0f} env-steps/s  ratio {r1:.2f}")
    print(f"vector env ({n} x, {th} thr) {med['vector']:8.0f} env-steps/s")
    print(f"  physics ceiling       {med['physN']:10.0f} env-steps/s  ratio {rn:.2f}")
    print(f"vector / single         {med['vector'] / med['single']:10.2f}x")
    print(
        f"real-time factor single {med['single'] * 0.1:10.0f}x, vector {med['vector'] * 0.1:.0f}x"
    )


if __name__ == "__main__":
    main()

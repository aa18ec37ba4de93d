"""Benchmark: bare ``mj_step`` cost per simulated second of each preset's model.

For every preset, in one process and round-robin (so machine load hits all alike):

- the default mode of the MJCF (RK4 at 2 ms, chosen by the accuracy-per-CPU-second
  study in ``models/README.md``);
- implicitfast at 1 ms, the default before that study (same model otherwise);

and the ratio of the two (the issue's budget: within 2x of the old default for the
tractor-only presets). Also prints nu, na and the sensor count of each model.

Run: ``PYTHONPATH=src python benchmarks/bench_truck_model.py [--repeats 5] [--seconds 20]``.
CPU times are the fastest of the repeats (process time); ratios are the trustworthy part.
"""

from __future__ import annotations

import argparse
import time

import mujoco

from truckroad_sim.vehicle import PRESETS, build_model


def _cpu_per_sim_second(m: mujoco.MjModel, key: int, seconds: float) -> float:
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    nstep = round(seconds / m.opt.timestep)
    t0 = time.process_time()
    mujoco.mj_step(m, d, nstep=nstep)
    return (time.process_time() - t0) / seconds


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="round-robin repeats")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run")
    args = ap.parse_args()
    models = {}
    for name in PRESETS:
        models[(name, "default")] = build_model(name)
        models[(name, "implicitfast 1 ms")] = build_model(name, integrator="implicitfast")
    best = dict.fromkeys(models, float("inf"))
    for _ in range(args.repeats):
        for k, tm in models.items():
            best[k] = min(best[k], _cpu_per_sim_second(tm.model, tm.key_static, args.seconds))
    print(f"{'preset':10s} {'nu':>3s} {'na':>3s} {'nsensordata':>11s}  default (RK4 2 ms)  "
          "implicitfast 1 ms  ratio")  # fmt: skip
    for name in PRESETS:
        m = models[(name, "default")].model
        a, b = best[(name, "default")], best[(name, "implicitfast 1 ms")]
        print(f"{name:10s} {m.nu:3d} {m.na:3d} {m.nsensordata:11d}  {a * 1e3:8.2f} ms/s"
              f"        {b * 1e3:8.2f} ms/s     {a / b:5.2f}x")  # fmt: skip


if __name__ == "__main__":
    main()

"""Benchmark: bare ``mj_step`` cost per simulated second of each preset's model.

For every preset (``vehicle.params.PRESETS``), in one process, each repeat timing the two
modes back to back (alternating which goes first) so machine drift largely cancels in
their ratio:

- the default mode of the MJCF (RK4 at 2 ms, chosen by the accuracy-per-CPU-second
  study in ``models/README.md``);
- implicitfast at 1 ms, the default before that study (same model otherwise);

and the median of the per-repeat ratios (issue 11's budget: within 2x of the old default
for the tractor-only presets), with the model's sizes. ``bench_drive.py`` prints the same
table at its end.

Run: ``PYTHONPATH=src python benchmarks/bench_truck_model.py [--repeats 5] [--seconds 20]``.
CPU times are process time, medians of the repeats; ratios are the trustworthy part.
"""

from __future__ import annotations

import argparse
import statistics
import time

import mujoco

from truckroad_sim.vehicle import PRESETS, build_model


def preset_costs(repeats: int, seconds: float = 20.0) -> None:
    """Bare cost of each preset: CPU seconds per simulated second, default and baseline.

    The baseline is the same preset built with implicitfast at 1 ms (the shipped default
    before the accuracy-per-cost study, against which issue 11 budgets "within 2x" for
    the tractor-only presets), timed in the same process; each repeat times the two
    back to back so machine drift largely cancels in the ratio.
    """
    print(
        f"bare mj_step(nstep) per preset, {seconds:g} s simulated, median of {repeats}; "
        "baseline: the same preset with implicitfast 1 ms"
    )
    print(
        f"{'preset':16s} {'nq':>3s} {'nu':>3s} {'na':>3s} {'nsens':>5s} {'us/step':>8s} "
        f"{'CPU-s per sim-s':>15s} {'steps/CPU-s':>12s} {'base CPU-s/sim-s':>16s} "
        f"{'vs base':>8s}"
    )
    for name in PRESETS:
        models = {
            "default": build_model(name),
            "base": build_model(name, integrator="implicitfast", timestep=0.001),
        }
        cpu: dict[str, list[float]] = {k: [] for k in models}
        for r in range(repeats):
            order = list(models) if r % 2 == 0 else list(models)[::-1]
            for k in order:
                tm = models[k]
                m = tm.model
                d = mujoco.MjData(m)
                n = round(seconds / m.opt.timestep)
                mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
                t0 = time.process_time()
                mujoco.mj_step(m, d, nstep=n)
                cpu[k].append(time.process_time() - t0)
        m = models["default"].model
        n = round(seconds / m.opt.timestep)
        c = statistics.median(cpu["default"])
        cb = statistics.median(cpu["base"])
        ratio = statistics.median(a / b for a, b in zip(cpu["default"], cpu["base"], strict=True))
        print(
            f"{name:16s} {m.nq:3d} {m.nu:3d} {m.na:3d} {m.nsensordata:5d} {c / n * 1e6:8.2f} "
            f"{c / seconds:15.4f} {n / c:12,.0f} {cb / seconds:16.4f} {ratio:7.2f}x"
        )
    print("(vs base: median over repeats of the per-repeat CPU ratio default / baseline)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="repeats (5)")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run (20)")
    args = ap.parse_args()
    preset_costs(args.repeats, args.seconds)


if __name__ == "__main__":
    main()

"""Benchmark: instructions per physics step of ``simulate()`` and its baselines (valgrind).

Wall-time ratios on a shared 2-core machine move by several per cent from run to run
(``bench_drive.py --paired`` gives intervals 5-30 % wide), more than the margins that
issue 11's speed targets are about. Instruction counts do not: valgrind's cachegrind
counts the instructions a process executes, the same for the same binary, inputs and
environment whatever else runs on the machine. They measure work, not time: cache misses,
page faults (kernel work is not counted) and the overlap of ``simulate()``'s two threads
(valgrind runs them one at a time) are outside them, so this complements the wall-time
benchmark and does not replace it.

Each method runs in its own child process under ``valgrind --tool=cachegrind
--cache-sim=no`` with ``PYTHONHASHSEED=0``. Every child does the same set-up (imports,
the unladen tractor, the bench's 10 km road, every method's inputs, a 1 s warm-up drive),
then its one method on a drive of ``--seconds`` at 25 m/s; a child that runs no method
gives the set-up's count, which is subtracted. Printed: instructions per simulated step
and the ratio bare / method (> 1: the method does less work than bare ``mj_step``).

- ``bare``: ``mj_step(m, d, nstep)`` from the static state, constant ctrl (the ceiling);
- ``rollout``: ``mujoco.rollout`` with the per-step road ctrl, 20 s calls, sensordata kept;
- ``simulate``: ``simulate()`` with the ECU on, the full-rate Drive;
- ``simulate_nowatch``: the same without its watch for valve pulses (the steps after a
  pulse's start are re-run);
- ``loop``: a Python loop of ``mj_step`` writing the road ctrl each step;
- ``loop_rec``: the same loop copying each step's sensordata.

Run: ``PYTHONPATH=src python benchmarks/bench_instructions.py [--seconds 40] [--jobs 2]``
(about 2 min per child at 40 s, ``--jobs`` children at a time).
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

METHODS = ("none", "bare", "rollout", "simulate", "simulate_nowatch", "loop", "loop_rec")
V = 25.0


def child(method: str, seconds: float) -> None:
    """Set up as every child does, then run ``method`` once (``none``: nothing)."""
    import mujoco
    import mujoco.rollout
    import numpy as np

    sys.path.insert(0, str(Path(__file__).parent))
    from bench_drive import make_road

    from truckroad_sim.sim import road_heights, simulate
    from truckroad_sim.vehicle import build_model

    tm = build_model("unladen")
    m = tm.model
    dt = m.opt.timestep
    n = round(seconds / dt)
    road = make_road(V * seconds + 20.0)
    heights = road_heights(road, 3.70 + V * dt * np.arange(n), 3.70)
    ctrl = np.zeros((1, n, m.nu))
    ctrl[0][:, tm.tyre_ctrl] = heights
    s0 = tm.static_state()[None]
    sens = np.empty((1, n, m.nsensordata))
    rec = np.empty((n, m.nsensordata))
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
    roller = mujoco.rollout.Rollout(nthread=0)
    simulate(make_road(200.0), V, tm, duration=1.0)  # warm-up: lazy imports, caches
    cols = tm.tyre_ctrl
    if method == "bare":
        mujoco.mj_step(m, d, nstep=n)
    elif method == "rollout":
        for a in range(0, n, 10_000):
            b = min(n, a + 10_000)
            roller.rollout(
                [m], [d], s0, ctrl[:, a:b], nstep=b - a, sensordata=sens[:, a:b], skip_checks=True
            )
    elif method == "simulate":
        simulate(road, V, tm, duration=seconds)
    elif method == "simulate_nowatch":
        import importlib

        importlib.import_module("truckroad_sim.sim.simulate")._WATCH = False
        simulate(road, V, tm, duration=seconds)
    elif method == "loop":
        for i in range(n):
            d.ctrl[cols] = heights[i]
            mujoco.mj_step(m, d)
    elif method == "loop_rec":
        for i in range(n):
            d.ctrl[cols] = heights[i]
            mujoco.mj_step(m, d)
            rec[i] = d.sensordata
    elif method != "none":
        raise SystemExit(f"bench_instructions: unknown method {method!r}; give one of {METHODS}")
    roller.close()


def count(method: str, seconds: float, out_dir: str) -> int:
    """Instructions of one child under cachegrind."""
    env = {**os.environ, "PYTHONHASHSEED": "0", "OPENBLAS_NUM_THREADS": "1"}
    cmd = [
        "valgrind",
        "--tool=cachegrind",
        "--cache-sim=no",
        f"--cachegrind-out-file={out_dir}/cg.{method}",
        sys.executable,
        __file__,
        "--child",
        method,
        "--seconds",
        str(seconds),
    ]
    res = subprocess.run(cmd, env=env, capture_output=True, text=True)
    hit = re.search(r"I\s+refs:\s+([\d,]+)", res.stderr)
    if res.returncode != 0 or hit is None:
        raise SystemExit(f"bench_instructions: {method} failed:\n{res.stderr[-2000:]}")
    return int(hit.group(1).replace(",", ""))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=40.0, help="simulated seconds (40)")
    ap.add_argument("--jobs", type=int, default=2, help="children at a time (2)")
    ap.add_argument("--child", choices=METHODS, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args.child, args.seconds)
        return
    if shutil.which("valgrind") is None:
        raise SystemExit("bench_instructions: valgrind not found; install it (Debian: valgrind)")
    # the steps the children take: the model's own integrator and step, not assumed
    import mujoco

    from truckroad_sim.vehicle import build_model

    m = build_model("unladen").model
    dt = float(m.opt.timestep)
    n = round(args.seconds / dt)
    integrator = mujoco.mjtIntegrator(m.opt.integrator).name.removeprefix("mjINT_")
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(args.jobs) as pool:
        ir = dict(
            zip(METHODS, pool.map(lambda k: count(k, args.seconds, tmp), METHODS), strict=True)
        )
    base = ir.pop("none")
    work = {k: v - base for k, v in ir.items()}
    print(
        f"truck_4x2 unladen, {args.seconds:g} s at {V} m/s = {n} steps of {dt * 1e3:g} ms "
        f"({integrator}); "
        f"set-up {base:,} instructions, subtracted"
    )
    print(f"{'method':16s} {'instructions':>15s} {'per step':>10s} {'bare / method':>14s}")
    for k, w in work.items():
        print(f"{k:16s} {w:15,d} {w / n:10,.0f} {work['bare'] / w:14.4f}")
    print(
        f"simulate() / plain loop (> 1: simulate does less work): "
        f"{work['loop'] / work['simulate']:.4f}; / loop keeping sensordata "
        f"{work['loop_rec'] / work['simulate']:.4f}"
    )


if __name__ == "__main__":
    main()

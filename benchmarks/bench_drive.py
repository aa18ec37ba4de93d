"""Benchmark: a 10 km drive at 25 m/s (400 s, 400 k physics steps at 1 ms).

Prints steps/s and real-time factor of ``simulate()`` (ECU on, full-rate Drive output)
against, in the same process and on the same model:

- bare ``mj_step(m, d, nstep=N)`` (constant ctrl, one C call): the ceiling;
- ``mujoco.rollout`` with the per-step road ctrl array alone (no ECU, no output copy);
- a Python loop of ``mj_step`` writing the road ctrl each step (the baseline to beat);
- ``scipy.integrate.solve_ivp`` (RK45) of the same model linearised (7-DOF linear ride
  model, continuous time), on a 20 s section.

Run: ``PYTHONPATH=src python benchmarks/bench_drive.py [--repeats 3] [--km 10]``.
Timings are medians over round-robin repeats; ratios are the trustworthy part.
"""

from __future__ import annotations

import argparse
import statistics
import time
from types import SimpleNamespace

import mujoco
import mujoco.rollout
import numpy as np
from scipy.integrate import solve_ivp

from truckroad_sim.sim import road_heights, simulate
from truckroad_sim.vehicle import build_model


def make_road(length_m: float, seed: int = 1) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    dx = 0.05
    n = int(length_m / dx) + 1
    k = np.hanning(9) / np.hanning(9).sum()
    left = 0.004 * np.convolve(rng.standard_normal(n), k, mode="same") / 0.33
    right = 0.004 * np.convolve(rng.standard_normal(n), k, mode="same") / 0.33
    return SimpleNamespace(x0=0.0, dx=dx, left=left, right=right)


def linear_model(tm) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time A, B (input: 4 road heights) by central differences of qacc."""
    m = tm.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
    nv = m.nv
    q0 = d.qpos.copy()
    a = np.zeros((2 * nv, 2 * nv))
    a[:nv, nv:] = np.eye(nv)
    b = np.zeros((2 * nv, 4))
    eps = 1e-7
    for i in range(2 * nv + 4):
        acc = []
        for sgn in (1, -1):
            d.qpos[:], d.qvel[:], d.ctrl[:] = q0, 0.0, 0.0
            if i < 2 * nv:
                (d.qpos if i < nv else d.qvel)[i % nv] += sgn * eps
            else:
                d.ctrl[tm.tyre_ctrl[i - 2 * nv]] = sgn * eps
            mujoco.mj_forward(m, d)
            acc.append(d.qacc.copy())
        col = (acc[0] - acc[1]) / (2 * eps)
        if i < 2 * nv:
            a[nv:, i] = col
        else:
            b[nv:, i - 2 * nv] = col
    return a, b


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--km", type=float, default=10.0)
    ap.add_argument(
        "--loop-steps", type=int, default=100_000, help="steps of the Python-loop baseline"
    )
    args = ap.parse_args()

    v = 25.0
    tm = build_model("unladen")
    m = tm.model
    dt = m.opt.timestep
    road = make_road(args.km * 1000.0 + 10.0)
    duration = args.km * 1000.0 / v
    n = round(duration / dt)
    x = 3.70 + v * dt * np.arange(n)
    heights = road_heights(road, x, 3.70)
    ctrl = np.zeros((1, n, m.nu))
    ctrl[0][:, tm.tyre_ctrl] = heights
    s0 = tm.static_state()[None]
    sens = np.empty((1, n, m.nsensordata))

    def t_simulate() -> float:
        t0 = time.perf_counter()
        simulate(road, v, tm, duration=duration)
        return time.perf_counter() - t0

    def t_bare() -> float:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, nstep=n)
        return time.perf_counter() - t0

    roller = mujoco.rollout.Rollout(nthread=0)
    dr = mujoco.MjData(m)

    def t_rollout() -> float:
        t0 = time.perf_counter()
        for a in range(0, n, 20_000):  # 20 s chunks, as simulate()
            b = min(n, a + 20_000)
            roller.rollout(
                [m],
                [dr],
                s0,
                ctrl[:, a:b],
                nstep=b - a,
                sensordata=sens[:, a:b],
                skip_checks=True,
                state=None,
            )
        return time.perf_counter() - t0

    nl = min(args.loop_steps, n)

    def t_loop() -> float:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        cols = tm.tyre_ctrl
        h = heights[:nl]
        t0 = time.perf_counter()
        for i in range(nl):
            d.ctrl[cols] = h[i]
            mujoco.mj_step(m, d)
        return (time.perf_counter() - t0) * n / nl

    a_lin, b_lin = linear_model(tm)
    t_ivp_s = 20.0
    n_ivp = int(t_ivp_s / dt)

    def t_ivp() -> float:
        tt = np.arange(n_ivp) * dt
        hh = heights[:n_ivp]

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            u = np.array([np.interp(t, tt, hh[:, j]) for j in range(4)])
            return a_lin @ y + b_lin @ u

        t0 = time.perf_counter()
        solve_ivp(
            rhs,
            (0.0, tt[-1]),
            np.zeros(a_lin.shape[0]),
            t_eval=tt,
            max_step=2 * dt,
            rtol=1e-6,
            atol=1e-9,
        )
        return (time.perf_counter() - t0) * n / n_ivp

    tests = {
        "simulate()": t_simulate,
        "bare mj_step(nstep)": t_bare,
        "rollout, road ctrl only": t_rollout,
        "Python mj_step loop": t_loop,
        "solve_ivp linear 7-DOF": t_ivp,
    }
    times: dict[str, list[float]] = {k: [] for k in tests}
    simulate(make_road(200.0), v, tm, duration=1.0)  # warm-up (bellows fit cached, pages touched)
    for _ in range(args.repeats):
        for k, f in tests.items():
            times[k].append(f())
    roller.close()

    med = {k: statistics.median(vals) for k, vals in times.items()}
    bare = med["bare mj_step(nstep)"]
    print(
        f"truck_4x2 unladen: nq={m.nq} nu={m.nu} na={m.na} nsensordata={m.nsensordata}; "
        f"{args.km:g} km at {v} m/s = {duration:g} s = {n} steps of {dt * 1e3:g} ms; "
        f"median of {args.repeats}"
    )
    print(f"{'method':28s} {'steps/s':>12s} {'real-time x':>12s} {'vs bare':>8s}")
    for k, t in med.items():
        print(f"{k:28s} {n / t:12,.0f} {duration / t:12,.0f} {bare / t:8.2f}")
    print(
        "(Python loop timed on",
        nl,
        "steps and solve_ivp on",
        n_ivp,
        "steps, both scaled to the full drive)",
    )


if __name__ == "__main__":
    main()

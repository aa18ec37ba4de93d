"""Benchmark: a 10 km drive at 25 m/s (400 s; 200 k physics steps at the default RK4 2 ms).

Prints steps/s and real-time factor of ``simulate()`` (ECU on, full-rate Drive output, and
decimated to 100 Hz records) against, in the same process and on the same model:

- bare ``mj_step(m, d, nstep=N)`` (constant ctrl, one C call): the ceiling;
- ``mujoco.rollout`` with the per-step road ctrl array alone (no ECU, no output copy);
- a Python loop of ``mj_step`` writing the road ctrl each step (the baseline to beat), and
  the same loop copying the sensordata of each step (what a user's loop would keep);
- with ``--paired``, also ``simulate()`` without its watch for valve pulses (a rollout
  runs to its planned end and the steps after a pulse's start are re-run);
- ``scipy.integrate.solve_ivp`` (RK45) of the same model linearised (7-DOF linear ride
  model, continuous time), on a 5 s section;
- ``simulate_batch`` of ``--batch`` drives (different roads, speeds and loads) with the
  same total number of steps on 2 threads, and the bare ``Batch.rollout`` of the same
  number of steps (road ctrl and sensordata only) as its ceiling. "vs bare" of the batch
  rows compares total steps/s on 2 threads with single-thread bare ``mj_step``.

Then the bare cost of each vehicle preset (``vehicle.params.PRESETS``, default integrator
and step): ``mj_step(nstep)`` from the static state with a constant ctrl, CPU seconds per
simulated second (median of the repeats) and the model's sizes, next to the same preset
built with implicitfast at 1 ms (the previous default) and the ratio of the two
(``bench_truck_model.preset_costs``, which that script prints alone).

``--paired ROUNDS`` times the single-thread methods in paired rounds instead of the table
(``--core``: only ``simulate()``, bare and the two loops); ``--decompose ROUNDS`` replays
the rollouts of one ``simulate()`` call alone to show where its time goes against bare
(the rollout's own per-step cost, the moving truck's physics, the outputs, the serial
parts).

Run: ``PYTHONPATH=src python benchmarks/bench_drive.py [--repeats 3] [--km 10]``.
Timings are medians over round-robin repeats; ratios are the trustworthy part.
``simulate()`` rolls the physics on a worker thread while its caller's thread does the
bookkeeping, so its process-CPU time counts both threads: judge it by wall time (on a
machine with a free core), the others by either.
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import os
import statistics
import time
from types import SimpleNamespace
from unittest.mock import patch

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
from bench_truck_model import preset_costs
from scipy.integrate import solve_ivp
from timing import bare_timer, clock, paired_rounds, report, since, steps_rolled

from truckroad_sim.sim import Case, road_heights, simulate, simulate_batch
from truckroad_sim.vehicle import build_model

sim_mod = importlib.import_module("truckroad_sim.sim.simulate")  # the module, not the function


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
    ap.add_argument("--batch", type=int, default=8, help="drives in the batch benchmark (8)")
    ap.add_argument(
        "--paired",
        type=int,
        default=0,
        metavar="ROUNDS",
        help="instead of the table: ROUNDS rounds of the single-thread methods back to back "
        "(order rotating), ratios per round, median and bootstrap 95%% interval",
    )
    ap.add_argument(
        "--core",
        action="store_true",
        help="with --paired: only simulate(), bare mj_step and the two Python loops (the "
        "issue's comparisons), so more rounds fit in the same time",
    )
    ap.add_argument(
        "--decompose",
        type=int,
        default=0,
        metavar="ROUNDS",
        help="instead of the table: where simulate()'s time goes against bare mj_step "
        "(its rollouts replayed alone, standing and moving truck, with and without "
        "outputs; its serial parts), ROUNDS paired rounds",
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

    def t_simulate() -> np.ndarray:
        t0 = clock()
        simulate(road, v, tm, duration=duration)
        return since(t0)

    def t_simulate_dec() -> np.ndarray:
        t0 = clock()
        simulate(road, v, tm, duration=duration, record_every=10)
        return since(t0)

    def t_simulate_unwatched() -> np.ndarray:
        # the same, without the watch that stops a rollout at a valve pulse (sim.simulate)
        with patch.object(sim_mod, "_WATCH", False):
            return t_simulate()

    t_bare = bare_timer(tm, n)
    roller = mujoco.rollout.Rollout(nthread=0)
    dr = mujoco.MjData(m)

    def t_rollout() -> np.ndarray:
        t0 = clock()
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
        return since(t0)

    nl = min(args.loop_steps, n)

    def t_loop() -> np.ndarray:
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        cols = tm.tyre_ctrl
        h = heights[:nl]
        t0 = clock()
        for i in range(nl):
            d.ctrl[cols] = h[i]
            mujoco.mj_step(m, d)
        return since(t0) * (n / nl)

    def t_loop_rec() -> np.ndarray:
        # the loop a user would write to keep what simulate() keeps: the sensors per step
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
        cols = tm.tyre_ctrl
        h = heights[:nl]
        rec = np.empty((nl, m.nsensordata))
        t0 = clock()
        for i in range(nl):
            d.ctrl[cols] = h[i]
            mujoco.mj_step(m, d)
            rec[i] = d.sensordata
        return since(t0) * (n / nl)

    a_lin, b_lin = linear_model(tm)
    t_ivp_s = 5.0
    n_ivp = int(t_ivp_s / dt)

    def t_ivp() -> np.ndarray:
        tt = np.arange(n_ivp) * dt
        hh = heights[:n_ivp]

        def rhs(t: float, y: np.ndarray) -> np.ndarray:
            u = np.array([np.interp(t, tt, hh[:, j]) for j in range(4)])
            return a_lin @ y + b_lin @ u

        t0 = clock()
        solve_ivp(
            rhs,
            (0.0, tt[-1]),
            np.zeros(a_lin.shape[0]),
            t_eval=tt,
            max_step=2 * dt,
            rtol=1e-6,
            atol=1e-9,
        )
        return since(t0) * (n / n_ivp)

    # Batch: the same total number of steps as nbatch drives of duration / nbatch each,
    # different roads, speeds and loads, on 2 threads.
    nb = args.batch
    per = duration / nb
    models = {name: build_model(name) for name in ("unladen", "laden_40t")}
    cases = [
        Case(
            make_road(per * 27.0 + 20.0, seed=10 + i),
            22.0 + i % 5,
            models["unladen" if i % 2 else "laden_40t"],
            name=f"b{i}",
            duration=per,
        )
        for i in range(nb)
    ]

    def t_batch() -> np.ndarray:
        t0 = clock()
        simulate_batch(cases, nthread=2)
        return since(t0)

    bctrl = np.repeat(ctrl[:, : n // nb], nb, axis=0)
    batch = mujoco.batch.Batch(m, nb, nthread=2)
    bsens = np.empty((nb, n // nb, m.nsensordata))

    def t_batch_bare() -> np.ndarray:
        batch.reset(keyframe=tm.key_static)
        t0 = clock()
        batch.rollout(n // nb, bctrl, record=("sensordata",), out={"sensordata": bsens})
        return since(t0)

    def t_batch_fresh() -> np.ndarray:
        # the same into a new output array per call, as simulate_batch returns new Drives
        # (its first-touch page faults are part of producing fresh output)
        batch.reset(keyframe=tm.key_static)
        t0 = clock()
        batch.rollout(n // nb, bctrl, record=("sensordata",))
        return since(t0)

    if args.decompose:
        simulate(make_road(200.0), v, tm, duration=1.0)  # warm-up
        print(
            f"truck_4x2 unladen: {args.km:g} km at {v} m/s = {n} steps of {dt * 1e3:g} ms; "
            f"load average before {os.getloadavg()[0]:.2f}"
        )
        decompose(tm, road, v, duration, args.decompose)
        print(f"load average after {os.getloadavg()[0]:.2f}")
        roller.close()
        return

    if args.paired:
        single = {
            "simulate()": t_simulate,
            "bare mj_step(nstep)": t_bare,
            "rollout, road ctrl only": t_rollout,
            "Python mj_step loop": t_loop,
            "Python loop + sensordata copy": t_loop_rec,
            "simulate(), no watch": t_simulate_unwatched,
        }
        if args.core:
            for k in ("rollout, road ctrl only", "simulate(), no watch"):
                del single[k]
        simulate(make_road(200.0), v, tm, duration=1.0)  # warm-up
        print(
            f"truck_4x2 unladen: {args.km:g} km at {v} m/s = {n} steps of {dt * 1e3:g} ms; "
            f"{args.paired} paired rounds; load average before {os.getloadavg()[0]:.2f}"
        )
        paired(single, args.paired, "simulate()")
        physics_cpu(tm, road, v, duration, n, args.paired)
        ks, kb = f"simulate_batch, {nb} drives, 2 thr", f"Batch.rollout bare, {nb}, 2 thr"
        kf = f"Batch.rollout bare, {nb}, new output"
        paired({ks: t_batch, kb: t_batch_bare, kf: t_batch_fresh}, args.paired, ks)
        print(f"load average after {os.getloadavg()[0]:.2f}")
        roller.close()
        return

    tests = {
        "simulate()": t_simulate,
        "simulate(record_every=10)": t_simulate_dec,
        "bare mj_step(nstep)": t_bare,
        "rollout, road ctrl only": t_rollout,
        "Python mj_step loop": t_loop,
        "Python loop + sensordata copy": t_loop_rec,
        "solve_ivp linear 7-DOF": t_ivp,
        f"simulate_batch, {nb} drives, 2 thr": t_batch,
        f"Batch.rollout bare, {nb}, 2 thr": t_batch_bare,
    }
    times: dict[str, list[np.ndarray]] = {k: [] for k in tests}
    load0 = f"{os.getloadavg()[0]:.2f}"
    simulate(make_road(200.0), v, tm, duration=1.0)  # warm-up (bellows fit cached, pages touched)
    for _ in range(args.repeats):
        for k, f in tests.items():
            times[k].append(f())
    roller.close()

    # Wall and CPU medians separately. On a machine shared with other jobs, wall time of a
    # single-threaded method is inflated by whatever else runs; its process CPU time is
    # not, so single-thread ratios are given on CPU time too. The batch uses 2 threads: its
    # CPU time is the sum over both (steps per CPU-second: the parallel efficiency), its
    # wall time the throughput actually obtained.
    med_w = {k: statistics.median(float(v[0]) for v in vals) for k, vals in times.items()}
    med_c = {k: statistics.median(float(v[1]) for v in vals) for k, vals in times.items()}
    # Best (minimum) CPU time: the least disturbed repeat, the best estimate of the
    # intrinsic cost when other jobs share the machine.
    min_c = {k: min(float(v[1]) for v in vals) for k, vals in times.items()}
    bare_w, bare_c = med_w["bare mj_step(nstep)"], med_c["bare mj_step(nstep)"]
    bare_b = min_c["bare mj_step(nstep)"]
    print(
        f"truck_4x2 unladen: nq={m.nq} nu={m.nu} na={m.na} nsensordata={m.nsensordata}; "
        f"{args.km:g} km at {v} m/s = {duration:g} s = {n} steps of {dt * 1e3:g} ms; "
        f"median of {args.repeats}; load average before/after {load0} / {os.getloadavg()[0]:.2f}"
    )
    print(
        f"{'method':34s} {'steps/s wall':>13s} {'real-time x':>12s} {'vs bare wall':>13s}"
        f" {'steps/CPU-s':>12s} {'vs bare CPU':>12s} {'best CPU':>9s}"
    )
    for k in tests:
        steps = nb * (n // nb) if "Batch.rollout" in k else n
        tw, tc, tb = med_w[k], med_c[k], min_c[k]
        f = steps / n
        print(
            f"{k:34s} {steps / tw:13,.0f} {steps * dt / tw:12,.0f} {bare_w * f / tw:13.2f}"
            f" {steps / tc:12,.0f} {bare_c * f / tc:12.2f} {bare_b * f / tb:9.2f}"
        )
    ro = "rollout, road ctrl only"
    print(
        f"simulate() / rollout with road ctrl only: wall {med_w[ro] / med_w['simulate()']:.3f},"
        f" CPU {med_c[ro] / med_c['simulate()']:.3f},"
        f" best CPU {min_c[ro] / min_c['simulate()']:.3f}"
    )
    lp = "Python mj_step loop"
    min_w = {k: min(float(v[0]) for v in vals) for k, vals in times.items()}
    print(
        f"simulate() / Python loop (> 1: simulate faster): wall "
        f"{med_w[lp] / med_w['simulate()']:.3f},"
        f" best wall {min_w[lp] / min_w['simulate()']:.3f}; simulate() / bare: best wall "
        f"{min_w['bare mj_step(nstep)'] / min_w['simulate()']:.3f}"
    )
    kb, ks = f"Batch.rollout bare, {nb}, 2 thr", f"simulate_batch, {nb} drives, 2 thr"
    print(
        f"simulate_batch / Batch.rollout bare: wall {med_w[kb] / med_w[ks]:.3f},"
        f" CPU {med_c[kb] / med_c[ks]:.3f}, best CPU {min_c[kb] / min_c[ks]:.3f}"
    )
    print(
        "(Python loop timed on",
        nl,
        "steps and solve_ivp on",
        n_ivp,
        "steps, both scaled to the full drive)",
    )

    preset_costs(args.repeats)


def paired(tests: dict, rounds: int, subject: str, seed: int = 0) -> dict[str, list[float]]:
    """Time ``tests`` back to back in each round and print per-round wall-time ratios.

    A shared machine drifts (other jobs, frequency) on scales of seconds to minutes; the
    methods of one round run within a few seconds of each other, so the ratio of their
    times cancels most of the drift that separate medians keep. The order rotates from
    round to round so no method always runs first or last. The interval is a percentile
    bootstrap (seeded) of the median of the per-round ratios.

    "fastest" is the ratio of the two methods' fastest rounds. A shared host only ever
    adds time (other jobs, cache and memory contention), so each method's fastest round
    is the least disturbed estimate of its own cost, as ``timeit`` takes the minimum; it
    complements the median, which also says how each method fares on the host as it is.
    """
    wall = paired_rounds(tests, rounds)
    report(wall, [(subject, k) for k in tests if k != subject], seed)
    return wall


def decompose(tm, road, v: float, duration: float, rounds: int) -> None:
    """Where ``simulate()``'s wall time goes against bare ``mj_step(nstep)``.

    One ``simulate()`` call is recorded: each rollout's start state and the ctrl rows of
    the steps it actually rolled (a stopped rollout's own, a discarded speculation's too,
    since it was rolled). These rollouts are then replayed back to back on this thread
    alone, with no ECU, bookkeeping or second thread beside them, in paired rounds with
    bare ``mj_step`` of the same number of steps (the truck standing, ctrl constant) and
    with ``simulate()`` itself:

    - replay, truck standing: the same calls from the static state with zero ctrl,
      outputs kept (the rollout's own per-step cost: ctrl in, sensordata and state out);
    - replay, drive: the recorded calls with outputs (adds the moving truck's
      physics: road, valves, the force laws' kinks);
    - the same without outputs (what writing sensordata and state per step costs).

    Also the medians of ``simulate()``'s serial parts: before the first rollout starts,
    after the last one ends, and the gaps between rollouts.
    """
    m = tm.model
    rollout = mujoco.rollout.Rollout.rollout
    calls: list[tuple[np.ndarray, np.ndarray]] = []
    marks: list[tuple[float, float]] = []
    capture = [True]

    def recorded(self, model, data, initial_state, control, **kw):
        s0 = initial_state.copy() if capture[0] else None
        t0 = time.perf_counter()
        try:
            return rollout(self, model, data, initial_state, control, **kw)
        finally:
            marks.append((t0, time.perf_counter()))
            if s0 is not None:
                done = steps_rolled(model, data, s0, kw["nstep"])
                if done > 0:
                    calls.append((s0, control[:, :done].copy()))

    with patch.object(mujoco.rollout.Rollout, "rollout", recorded):
        simulate(road, v, tm, duration=duration)
    steps = sum(c.shape[1] for _, c in calls)
    nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    sens = np.empty((1, steps, m.nsensordata))
    states = np.empty((1, max(c.shape[1] for _, c in calls), nstate))
    roller = mujoco.rollout.Rollout(nthread=0)
    static = tm.static_state()[None]
    standing = [(static, np.zeros_like(c)) for _, c in calls]

    def replay(chunks, outputs: bool):
        def run() -> np.ndarray:
            d = mujoco.MjData(m)
            a = 0
            t0 = clock()
            for s0, c in chunks:
                ns = c.shape[1]
                roller.rollout(
                    [m],
                    [d],
                    s0,
                    c,
                    nstep=ns,
                    sensordata=sens[:, a : a + ns] if outputs else None,
                    state=states[:, :ns] if outputs else None,
                    skip_checks=True,
                )
                a += ns
            return since(t0)

        return run

    bare = bare_timer(tm, steps)
    serial: list[tuple[float, float, float]] = []

    def t_simulate() -> np.ndarray:
        marks.clear()
        t0 = clock()
        with patch.object(mujoco.rollout.Rollout, "rollout", recorded):
            simulate(road, v, tm, duration=duration)
        took = since(t0)
        gaps = sum(max(0.0, b[0] - a[1]) for a, b in itertools.pairwise(marks))
        serial.append((marks[0][0] - t0[0], t0[0] + took[0] - marks[-1][1], gaps))
        return took

    capture[0] = False
    tests = {
        "bare mj_step(nstep)": bare,
        "replay, truck standing": replay(standing, True),
        "replay, drive": replay(calls, True),
        "replay, drive, no outputs": replay(calls, False),
        "simulate()": t_simulate,
    }
    print(
        f"decomposition: {len(calls)} rollouts, {steps} steps rolled by one simulate() "
        f"call; {rounds} paired rounds"
    )
    bare_name = "bare mj_step(nstep)"
    others = [k for k in tests if k != bare_name]
    wall = paired_rounds(tests, rounds)
    pairs = [(k, bare_name) for k in others]
    pairs += [
        ("replay, drive", "replay, truck standing"),
        ("replay, drive", "replay, drive, no outputs"),
        ("simulate()", "replay, drive"),
    ]
    report(wall, pairs)
    head, tail, gaps = np.median(np.array(serial), axis=0) * 1e3
    share = (head + tail + gaps) / 1e3 / np.median(wall["simulate()"]) * 100
    print(
        f"simulate() serial parts, medians: {head:.1f} ms before the first rollout, "
        f"{tail:.1f} ms after the last, {gaps:.1f} ms of gaps "
        f"({share:.2f} % of its wall time)"
    )
    roller.close()


def physics_cpu(tm, road, v: float, duration: float, n: int, rounds: int) -> None:
    """Thread CPU time of the physics inside ``simulate()`` against bare ``mj_step(nstep)``.

    Thread CPU time does not count the time slices other jobs take, so it isolates what
    the physics thread itself costs: the per-step ctrl, sensordata and state of the
    rollout, the ECU's valve columns and re-run steps. The rollout calls are timed by
    wrapping ``Rollout.rollout`` for this measurement only.
    """
    m = tm.model
    spent = [0.0]
    rollout = mujoco.rollout.Rollout.rollout

    def timed(self, *a, **k):
        t0 = time.thread_time()
        try:
            return rollout(self, *a, **k)
        finally:
            spent[0] += time.thread_time() - t0

    ratios, main = [], []
    with patch.object(mujoco.rollout.Rollout, "rollout", timed):
        for _ in range(rounds):
            d = mujoco.MjData(m)
            mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
            t0 = time.thread_time()
            mujoco.mj_step(m, d, nstep=n)
            bare = time.thread_time() - t0
            spent[0] = 0.0
            t0 = time.thread_time()
            simulate(road, v, tm, duration=duration)
            main.append(time.thread_time() - t0)
            ratios.append(bare / spent[0])
    print(
        f"thread CPU: bare mj_step(nstep) / simulate()'s physics thread {np.median(ratios):.3f} "
        f"(min {min(ratios):.3f}, max {max(ratios):.3f}); the caller's thread "
        f"{np.median(main):.3f} s CPU beside it"
    )


if __name__ == "__main__":
    main()

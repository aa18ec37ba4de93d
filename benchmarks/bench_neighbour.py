"""What work on the other core costs bare ``mj_step``: a neighbour process by duty cycle.

``simulate()`` rolls the physics on one core while its calling thread does the ECU and
the records on the other. Its rollouts run slower than the same rollouts alone
(``bench_drive.py --decompose``). This benchmark asks the machine how much any work on
the second core costs a single-threaded physics loop, with no thread, lock or memory
shared: bare ``mj_step(nstep)`` runs pinned to one core while a separate process, pinned
to the other, wakes ``rate`` times a second and computes for ``work`` seconds each time
(small matrix products), for several duty cycles (``rate * work``). With no neighbour
the second core is idle, as it is for bare ``mj_step`` in ``bench_drive.py``.

``--set`` picks the neighbours:

- ``duty`` (default): wake rates and durations at 3 % and 30 % duty;
- ``kind``: what the neighbour does, at 150 wakes a second or all the time: wake and
  sleep again at once, compute 0.4 ms per wake, spin in Python, compute without pause,
  call ``sched_yield`` without pause (a busy core that gives way at every call);
- ``burst``: the same 6 % duty as 1 to 150 bursts a second (run it with ``--steps``
  large enough that bare takes over a second, so a round sees the slowest rate's burst).

Paired rounds (order rotating), ratio of times (> 1: faster than with that neighbour),
median, bootstrap 95 % interval and the ratio of the fastest rounds.

Run: ``python benchmarks/bench_neighbour.py [--rounds 12] [--steps 40000] [--set duty]``. Linux only
(core affinity).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from timing import bare_timer, paired_rounds, report

from truckroad_sim.sim.truck import truck_model

_CHILD = """
import os, sys, time
import numpy as np
os.sched_setaffinity(0, {int(sys.argv[3])})
rate, work, kind = float(sys.argv[1]), float(sys.argv[2]), sys.argv[4]
a = np.random.default_rng(0).random((120, 120))
period = 1.0 / rate
print("ready", flush=True)
if kind == "spin":
    while True:
        pass
if kind == "compute":
    while True:
        a @ a
if kind == "yield":
    while True:
        os.sched_yield()
while True:
    t = time.perf_counter()
    while time.perf_counter() - t < work:
        a @ a
    time.sleep(max(0.0, period - (time.perf_counter() - t)))
"""

#: Per set, (wakes per second, seconds of work per wake, kind) of each neighbour; kind
#: "wake" computes for the work and sleeps out the period, the others never sleep.
NEIGHBOURS = {
    "duty": {
        "5/s x 6 ms (3 %)": (5.0, 0.006, "wake"),
        "10/s x 3 ms (3 %)": (10.0, 0.003, "wake"),
        "100/s x 0.3 ms (3 %)": (100.0, 0.0003, "wake"),
        "100/s x 3 ms (30 %)": (100.0, 0.003, "wake"),
        "1000/s x 0.3 ms (30 %)": (1000.0, 0.0003, "wake"),
    },
    "kind": {
        "150/s x 0 (wake only)": (150.0, 0.0, "wake"),
        "150/s x 0.4 ms (6 %)": (150.0, 0.0004, "wake"),
        "spin in Python (100 %)": (1.0, 0.0, "spin"),
        "compute (100 %)": (1.0, 0.0, "compute"),
        "sched_yield loop (100 %)": (1.0, 0.0, "yield"),
    },
    "burst": {
        "1/s x 60 ms (6 %)": (1.0, 0.06, "wake"),
        "5/s x 12 ms (6 %)": (5.0, 0.012, "wake"),
        "20/s x 3 ms (6 %)": (20.0, 0.003, "wake"),
        "150/s x 0.4 ms (6 %)": (150.0, 0.0004, "wake"),
    },
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=12)
    ap.add_argument("--steps", type=int, default=40_000)
    ap.add_argument("--set", choices=sorted(NEIGHBOURS), default="duty", help="neighbours")
    args = ap.parse_args()
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) < 2:
        sys.exit("bench_neighbour: needs two cores")
    mine, other = cores[0], cores[1]
    os.sched_setaffinity(0, {mine})
    tm = truck_model("unladen", None, None)
    bare = bare_timer(tm, args.steps)
    bare()

    def beside(spec):
        def run():
            p = None
            if spec is not None:
                p = subprocess.Popen(
                    [sys.executable, "-c", _CHILD, *map(str, (spec[0], spec[1], other, spec[2]))],
                    stdout=subprocess.PIPE,
                    text=True,
                )
                p.stdout.readline()  # its imports done
                time.sleep(0.1)
            try:
                return bare()
            finally:
                if p is not None:
                    p.kill()
                    p.wait()

        return run

    chosen = {"no neighbour": None, **NEIGHBOURS[args.set]}
    tests = {name: beside(spec) for name, spec in chosen.items()}
    print(
        f"bare mj_step({args.steps}) on core {mine}, neighbour process on core {other} "
        f"(set {args.set!r}); {args.rounds} paired rounds; load average {os.getloadavg()[0]:.2f}"
    )
    wall = paired_rounds(tests, args.rounds)
    report(wall, [("no neighbour", k) for k in list(tests)[1:]])


if __name__ == "__main__":
    main()

"""Many drives in parallel: ``simulate_batch(cases, nthread=2) -> list[Drive]``.

The drives run on a pool of ``nthread`` threads (the caller's included), each with its
own ``mujoco.rollout.Rollout`` (which releases the GIL) and one MjData per model, so
roads, loads, speeds, level commands and integrators may all differ. A thread takes the
next waiting drive, rolls its next chunk straight into the drive's records, runs the
ECU level controller on it and puts the drive back: the same ``DriveRun`` bookkeeping
and chunk plan as :func:`~truckroad_sim.sim.simulate`, so every Drive is bit-identical
to the sequential ``simulate()`` of its case (``tests/test_sim_batch.py``). While one
thread does a drive's bookkeeping the others' physics goes on: there is no barrier per
chunk, and a drive whose ECU cuts a chunk short (a new valve pulse) holds up no other.

An earlier version stepped all drives of a chunk together on ``mujoco.batch.Batch``; the
barrier per chunk and the copy of each chunk's records out of the batch's buffer left
it at 0.85-0.89 of a bare ``Batch.rollout`` (8 drives, 2 threads), against 0.91-0.97 now
(``benchmarks/bench_drive.py``).
"""

from __future__ import annotations

import collections
import os
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import mujoco
import mujoco.rollout
import numpy as np

from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.run import DriveRun, Speed
from truckroad_sim.sim.truck import RoadLike, SimulationDivergedError, truck_model, warning_names
from truckroad_sim.vehicle.ecu import LevelCommand
from truckroad_sim.vehicle.model import TruckModel
from truckroad_sim.vehicle.params import VehicleParams

__all__ = ["Case", "simulate_batch"]


@dataclass(frozen=True)
class Case:
    """One drive of a batch: the arguments of :func:`~truckroad_sim.sim.simulate`.

    Parameters
    ----------
    road : RoadLike
        Road profile (``x0``, ``dx`` [m], ``left``, ``right`` [m]).
    speed : float, (times, speeds) or callable
        Constant speed [m/s] or a speed profile, as in ``simulate``.
    vehicle : VehicleParams, str or TruckModel
        Parameters, preset name or a compiled model.
    name : str, optional
        Case name used in errors and metadata (default ``case<i>``).
    duration, start, level, ecu, charge_scale, integrator, timestep, record_every, seed, scenario
        As in ``simulate`` (duration and timestep [s], start [m]).
    """

    road: RoadLike
    speed: Speed
    vehicle: VehicleParams | str | TruckModel = "unladen"
    name: str | None = None
    duration: float | None = None
    start: float | None = None
    level: LevelCommand = "normal"
    ecu: bool = True
    charge_scale: float = 1.0
    integrator: str | None = None
    timestep: float | None = None
    record_every: int = 1
    seed: int | None = None
    scenario: Any = field(default=None, compare=False)

    def kwargs(self, index: int = 0) -> dict[str, Any]:
        """Keyword arguments of ``simulate(**case.kwargs())`` for the same drive."""
        return {
            "road": self.road,
            "speed": self.speed,
            "vehicle": self.vehicle,
            "duration": self.duration,
            "start": self.start,
            "level": self.level,
            "ecu": self.ecu,
            "charge_scale": self.charge_scale,
            "integrator": self.integrator,
            "timestep": self.timestep,
            "record_every": self.record_every,
            "case": self.name or f"case{index}",
            "seed": self.seed,
            "scenario": self.scenario,
        }


def _model_key(vehicle: Any, integrator: str | None, timestep: float | None) -> tuple[Any, ...]:
    # Frozen parameter dataclasses hash by value; anything unhashable is keyed by identity.
    try:
        hash(vehicle)
        v = vehicle
    except TypeError:
        v = ("id", id(vehicle))
    return (v, integrator, timestep)


def simulate_batch(
    cases: Sequence[Case],
    nthread: int = 2,
    *,
    chunk_duration: float = 10.0,
    errors: Literal["raise", "return"] = "raise",
    progress: Any = None,
) -> list[Drive | SimulationDivergedError]:
    """Simulate many drives in parallel on a thread pool; bit-identical to ``simulate``.

    Parameters
    ----------
    cases : sequence of Case
        The drives. Models are compiled once per distinct (vehicle, integrator, timestep).
    nthread : int
        Threads of the batch, including the caller's (0: all CPUs).
    chunk_duration : float
        Longest rollout call per drive [s], as in ``simulate`` (chunks start at 1.25 s
        after the start and after each valve pulse and double up to it, and end shortly
        after a forecast pulse); results do not depend on it. Memory is about
        ``len(cases) * chunk / dt * nu * 8`` bytes on top of the Drives (the control block
        of each drive; 10 s at 2 ms: 2.6 MB per solo tractor, 6.3 MB with the semitrailer)
        and a state block per thread. Speed against a bare ``Batch.rollout`` of the same
        road inputs: ``benchmarks/bench_drive.py``, ``benchmarks/bench_chunk_plan.py``.
    errors : {"raise", "return"}
        ``raise``: the first diverging case raises :class:`SimulationDivergedError` naming
        it. ``return``: its list entry is that error and the other cases carry on.
    progress : callable, optional
        Called as ``progress(done_steps, total_steps)`` on the caller's thread after each
        chunk it rolls, and after each chunk of the other threads once there is no drive
        left for it to take (from when every drive's run is built; a failed drive counts
        as done).

    Returns
    -------
    list of Drive (or SimulationDivergedError with ``errors="return"``)
        In the order of ``cases``.

    Raises
    ------
    SimulationDivergedError
        With ``errors="raise"``, for a case that diverges (MuJoCo warning, MuJoCo error,
        non-finite values or a suspension extension beyond 1 m): the first one a thread
        finds; the other threads stop after their current chunk.
    ValueError
        For invalid case arguments (e.g. a drive leaving its road), naming the case.
    """
    if errors not in ("raise", "return"):
        raise ValueError(f"errors must be 'raise' or 'return', got {errors!r}")
    models: dict[tuple[Any, ...], TruckModel] = {}
    tms: list[TruckModel] = []
    for c in cases:
        key = _model_key(c.vehicle, c.integrator, c.timestep)
        if key not in models:
            models[key] = truck_model(c.vehicle, c.integrator, c.timestep)
        tms.append(models[key])

    def make(i: int) -> DriveRun:
        # simulate()'s arguments (Case.kwargs), less those already compiled into the model
        kw = cases[i].kwargs(i)
        for compiled in ("vehicle", "integrator", "timestep"):
            del kw[compiled]
        road, speed = kw.pop("road"), kw.pop("speed")
        return DriveRun(
            road, speed, tms[i], chunk_duration=chunk_duration, direct=True, ramp=True, **kw
        )

    return _run_pool(len(cases), make, nthread, errors, progress)


class _Roller:
    """One thread's rollout engine: a ``mujoco.rollout.Rollout``, and per model an MjData
    and the per-step state buffer of a chunk (used within a turn only, so one per thread
    and model, not one per drive)."""

    def __init__(self) -> None:
        self.roller = mujoco.rollout.Rollout(nthread=0)
        self.datas: dict[int, tuple[mujoco.MjData, list[Any], np.ndarray]] = {}

    def chunk(self, run: DriveRun, state: np.ndarray) -> None:
        """Roll ``run``'s next chunk into its Drive, scan and record it (``simulate()``'s
        step, serially); ``state`` (1, nstate) is updated to the next chunk's start."""
        m = run.tm.model
        if id(m) not in self.datas:
            data = mujoco.MjData(m)
            fp = mujoco.mjtState.mjSTATE_FULLPHYSICS
            states = np.empty((1, run.chunk, mujoco.mj_stateSize(m, fp)))
            self.datas[id(m)] = (data, list(data.warning), states)
        data, warnings, states = self.datas[id(m)]
        if states.shape[1] < run.chunk:
            states = np.empty((1, run.chunk, states.shape[2]))
            self.datas[id(m)] = (data, warnings, states)
        ns = run.prepare()
        for w in warnings:
            w.number = 0
        sd = run.sensordata_target(ns)
        if sd is None:
            sd = np.empty((1, ns, m.nsensordata))
        self.roller.rollout(
            [m],
            [data],
            state,
            run.ctrl[None, :ns],
            nstep=ns,
            sensordata=sd,
            skip_checks=True,
            state=states[:, :ns],
        )
        warned = warning_names(np.array([w.number for w in warnings]))
        valid = run.accept(sd[0], warned)
        # State row i is the state after step i, i.e. at the start of step i + 1.
        state[0] = states[0, valid - 1]

    def close(self) -> None:
        self.roller.close()


def _run_pool(
    n: int,
    make: Callable[[int], DriveRun],
    nthread: int,
    errors: str,
    progress: Callable[[int, int], None] | None,
) -> list[Drive | SimulationDivergedError]:
    """Simulate drives ``make(0) .. make(n - 1)`` on ``nthread`` threads (this one
    included), a chunk at a time.

    Each thread takes the next waiting drive (building its ``DriveRun`` on its first
    turn), rolls its chunk straight into its Drive (``mujoco.rollout`` releases the GIL),
    scans and records it, and puts it back, or finishes its Drive once it is done. While
    one thread does a drive's bookkeeping the other threads' physics goes on, so the
    cores stay busy without a barrier per chunk; building and finishing the Drives
    overlap the physics too. A drive is only ever on one thread at a time and steps
    exactly as in ``simulate()``: results are bit-identical to it. Any exception (a
    divergence with ``errors="raise"``, a bad case, a failing ``progress``, Ctrl-C) stops
    every thread after its current turn and is raised here.
    """
    if nthread <= 0:
        nthread = os.cpu_count() or 1
    nthread = max(1, min(nthread, n))
    runs: list[DriveRun | None] = [None] * n
    start: list[np.ndarray] = [np.empty(0)] * n
    results: list[Drive | SimulationDivergedError | None] = [None] * n
    waiting = collections.deque(range(n))
    cond = threading.Condition()
    stop: list[BaseException] = []
    ended = [0]  # drives finished or failed

    def report() -> None:
        # once every drive is built (the total is known); a failed drive counts as done
        if progress is None or any(r is None for r in runs):
            return
        done = sum(
            r.n if isinstance(results[i], SimulationDivergedError) else r.k  # type: ignore[union-attr]
            for i, r in enumerate(runs)
        )
        progress(done, sum(r.n for r in runs))  # type: ignore[union-attr]

    def turn(eng: _Roller, i: int) -> bool:
        """One turn of drive ``i``; True if it goes back to the queue."""
        run = runs[i]
        if run is None:
            run = make(i)
            start[i] = run.state0[None, :].copy()
            runs[i] = run
        if not run.done:
            eng.chunk(run, start[i])
        if run.done:
            results[i] = run.finish()
            return False
        return True

    def work(main: bool = False) -> None:
        eng = _Roller()
        try:
            while True:
                with cond:
                    if stop or not waiting:
                        return
                    i = waiting.popleft()
                try:
                    again = turn(eng, i)
                except SimulationDivergedError as exc:
                    if errors == "raise":
                        raise
                    results[i], again = exc, False
                with cond:
                    if again:
                        waiting.append(i)
                    else:
                        ended[0] += 1
                    cond.notify_all()
                if main:  # the caller's callback, on the caller's thread only
                    report()
        except BaseException as exc:  # ends the batch: the others stop after their turn
            with cond:
                stop.append(exc)
                cond.notify_all()
        finally:
            eng.close()

    threads = [
        threading.Thread(target=work, name=f"truckroad-batch-{t}") for t in range(1, nthread)
    ]
    for t in threads:
        t.start()
    try:
        work(main=True)
        # The queue is empty, but other threads may still be on their last drives: keep
        # reporting on this thread as they finish turns.
        while True:
            with cond:
                if stop or ended[0] == n:
                    break
                cond.wait()
            report()
    except BaseException as exc:
        with cond:
            stop.append(exc)
        raise
    finally:
        for t in threads:
            t.join()
    if stop:
        raise stop[0]
    report()
    return results  # type: ignore[return-value]

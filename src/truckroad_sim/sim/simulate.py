"""Drive the truck over a road profile: all physics in MuJoCo via ``mujoco.rollout``.

The truck stands still in x ("shaker rig"): per physics step, the road height under each
wheel is the ctrl of its tyre actuator, the rear wheels seeing the profile at
``x - wheelbase``. A drive is cut into chunks (``chunk_duration``) so memory stays
bounded; each chunk is one ``rollout`` call with per-step ctrl arrays, continued from the
full-physics state where the previous chunk ended (bit-identical to one long call). The
ECU (``vehicle.ecu``) runs on each chunk's output and may shorten it to the start of a
valve pulse it decides (speculative execution, exact: the next chunk starts from the
full-physics state the rollout recorded at the pulse start). ``sim.batch`` runs many
drives the same way on a thread pool. The rollout runs on a worker thread (it releases
the GIL): while it steps one chunk, this thread records the previous chunk and computes
the next chunk's road inputs; the next chunk is queued speculatively behind the rolling one,
so the worker goes straight on while this thread runs the ECU's scan of the chunk before it
(kept unless the scan opens a valve pulse). While it waits, this thread also watches the
rows the worker has written (``DriveRun.watch``, the ECU's own scan in pieces) and stops
the rollout soon after the ECU decides a pulse, instead of letting it roll steps that
would be re-run from the pulse's start.

This module is the driver only: the static start state is :mod:`.equilibrium`, the
bookkeeping of a drive between chunks :class:`~truckroad_sim.sim.run.DriveRun`, and the
per-step pieces shared with the environment :mod:`.truck`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import mujoco
import mujoco.rollout
import numpy as np

from truckroad_sim.arrays import small_pages
from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.run import DriveRun, Speed
from truckroad_sim.sim.truck import RoadLike, truck_model, warning_names
from truckroad_sim.vehicle.ecu import LevelCommand
from truckroad_sim.vehicle.model import TruckModel
from truckroad_sim.vehicle.params import VehicleParams

__all__ = ["simulate"]

#: The MuJoCo warning counter a rollout is stopped with, and the value it is set to (a
#: real warning adds 1 to its counter, so it is never taken for a stop).
_STOP_WARNING = int(mujoco.mjtWarning.mjWARN_CNSTRFULL)
_STOP = 0x5EED_0000
#: Shortest and longest pause [s] between simulate()'s looks at a rolling chunk's rows
#: (its watch for valve pulses). The valve's dead time, 0.15 s of simulated time (75 RK4
#: steps of 2 ms), is 1.2-1.4 ms of wall time on the project machine (55-65 k steps/s).
_WATCH_POLL = (0.0005, 0.02)
_WATCH = True  # off: benchmarks' baseline


# Per caller thread: the per-chunk buffers of its last simulate() call, free for the next.
_SCRATCH = threading.local()


def _take(shapes: list[tuple[int, ...]]) -> list[np.ndarray]:
    """Float64 arrays of ``shapes``: this thread's free ones where the shapes match, else new.

    Why: these buffers only ever hold what the rollout writes before it is read (per-step
    states and decimated sensordata of a chunk), and a new 11 MB array pays its page
    faults again, in the physics thread, on every call (on the project's VM about 1.5-2 %
    of a 160 s drive's physics time, paired rounds). A nested call (from a ``progress``
    callback) finds none free and allocates its own.
    """
    free: list[np.ndarray] = getattr(_SCRATCH, "free", [])
    _SCRATCH.free = []  # taken: a nested call allocates its own
    if [a.shape for a in free] == shapes:
        return free
    return [small_pages(np.empty(shape)) for shape in shapes]


def _give_back(arrays: list[np.ndarray]) -> None:
    """Keep ``arrays`` as this thread's free buffers, in place of any older ones."""
    _SCRATCH.free = arrays


def simulate(
    road: RoadLike,
    speed: Speed,
    vehicle: VehicleParams | str | TruckModel = "unladen",
    *,
    duration: float | None = None,
    start: float | None = None,
    level: LevelCommand = "normal",
    ecu: bool = True,
    charge_scale: float = 1.0,
    integrator: str | None = None,
    timestep: float | None = None,
    chunk_duration: float = 20.0,
    record_every: int = 1,
    case: str = "drive",
    seed: int | None = None,
    scenario: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> Drive:
    """Simulate a drive over ``road`` and return its full-rate ground truth.

    Parameters
    ----------
    road : RoadLike
        Profile with ``x0``, ``dx`` [m] and ``left``, ``right`` heights [m].
    speed : float, (times, speeds) or callable
        Constant speed [m/s], a piecewise-linear profile (times [s], speeds [m/s]) or a
        function of time arrays.
    vehicle : VehicleParams, str or TruckModel
        Parameters, preset name, or an already compiled model (reused, not modified).
    duration : float, optional
        Simulated time [s]; default: until the rear axle reaches the profile's end
        (constant speed only).
    start : float, optional
        Initial front-axle position [m]; default ``x0 + wheelbase`` (rear axle at the
        profile start).
    level : LevelCommand
        Commanded level: ``"normal"``, ``"NL2"``, ``"NL3"``, metres, ``"<n> mm"`` or a
        schedule ``[(t, level), ...]``.
    ecu : bool
        Run the level controller; False keeps the valve closed.
    charge_scale : float
        Initial bellows charge relative to the static charge of this load (e.g. 0.8: the
        truck starts low, as after loading, and the ECU has to raise it).
    integrator : str, optional
        Default: the model's own (``RK4`` at 2 ms from the MJCF, or whatever a passed
        ``TruckModel`` was built with). ``implicitfast`` (1 ms unless ``timestep``) keeps
        the historical mode. With RK4 the road is sampled at mid-step, since MuJoCo holds
        ctrl over the RK4 stages; the recorded tyre forces are re-evaluated at the record
        instant, but the accelerations and the other force channels are MuJoCo's,
        computed with the mid-step road.
    timestep : float, optional
        Physics timestep [s]; default the model's (2 ms; 1 ms for a first-order
        ``integrator`` named without a step).
    chunk_duration : float
        Longest rollout call [s]; results do not depend on it. With the ECU on, calls
        start at 1.25 s (or ``chunk_duration`` if shorter) and double up to it, again after
        each valve pulse; a call that would contain the next pulse the ECU's filtered
        level is forecast to start ends 0.1 s after it (``sim.run``). A call in which the
        ECU decides a pulse is stopped soon after that decision (usually within the
        valve's dead time, 0.15 s, so before the pulse starts); the results never
        depend on where a call ends.
    record_every : int
        Keep every k-th physics step in the Drive.
    case : str
        Name used in error messages and metadata.
    seed : int, optional
        Recorded in the provenance (the simulation itself uses no random numbers).
    scenario : Any
        JSON-serialisable description recorded in the metadata.
    progress : callable, optional
        Called as ``progress(done_steps, total_steps)`` after every chunk.

    Returns
    -------
    Drive

    Raises
    ------
    SimulationDivergedError
        If MuJoCo warns (e.g. bad qacc), the physics becomes non-finite or a suspension
        extension exceeds 1 m.
    ValueError
        If the drive would leave the road profile.
    """
    tm = truck_model(vehicle, integrator, timestep)
    run = DriveRun(
        road,
        speed,
        tm,
        duration=duration,
        start=start,
        level=level,
        ecu=ecu,
        charge_scale=charge_scale,
        chunk_duration=chunk_duration,
        record_every=record_every,
        case=case,
        seed=seed,
        scenario=scenario,
        direct=True,
        ramp=True,
        short_tail=True,
    )
    m = tm.model
    # Two of each per-chunk buffer: while the physics rolls one chunk on a worker thread
    # (the rollout releases the GIL), this thread records the previous chunk and writes
    # the next chunk's road inputs into the other buffer. The physics and the arithmetic
    # are those of a sequential loop, only overlapped: results are bit-identical.
    # np.zeros, not zeros_like: calloc'd pages are zeroed lazily, by the first write of
    # this thread's `inputs` (overlapped), instead of 5 MB written before the first chunk.
    # The second buffer is made once the first chunk rolls (its allocation, ~1 ms, off
    # the serial start).
    ctrls: list[Any] = [run.ctrl, None]
    # Per-step states of a chunk, two buffers; chunk sensordata buffers only when the
    # Drive is decimated (else the rollout writes in place). Rollout outputs only, so they
    # are reused from this thread's previous call.
    nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    shapes = [(1, run.chunk, nstate)] * 2
    if not run.direct:
        shapes += [(1, run.chunk, m.nsensordata)] * 2
    scratch = _take(shapes)
    sdatas = None if run.direct else scratch[2:]
    data = mujoco.MjData(m)
    # The wrappers alias data's memory; building them anew per chunk costs ~0.3 ms.
    warnings = list(data.warning)
    roller = mujoco.rollout.Rollout(nthread=0)
    dt = m.opt.timestep
    watch = run.ecu and _WATCH  # the ECU on: its pulses may cut chunks
    views: list[Any] = [None, None]
    # Per buffer: the chunk's start state and its per-step full-physics states. Where the
    # ECU starts a new valve pulse inside a chunk, the next chunk starts from the state
    # recorded there instead of re-running the chunk (writing the state per step costs
    # far less than re-simulating up to a chunk).
    starts = [run.state0[None, :].copy(), np.empty((1, nstate))]
    states = scratch[:2]

    # Stopping a rollout early. MuJoCo's rollout checks the warning counters before each
    # step and, if one is set, fills the remaining outputs with the current state and
    # returns. Where this thread, watching the rows the worker has written, sees the ECU
    # decide a valve pulse (DriveRun.watch), it sets a counter to _STOP: the steps after
    # the pulse's start would be re-run anyway. So is a discarded speculation. `lock`
    # makes a stop reach only the rollout it is meant for (`job`: the buffer rolling
    # now); `skip[b]`: a discarded chunk not started yet returns at once. The watch is
    # advisory: were a MuJoCo version to stop checking the counters, rollouts would run to
    # their planned ends as before, and where a rollout ends never changes a result.
    lock = threading.Lock()
    job: list[int | None] = [None]
    skip = [False, False]
    ended = [threading.Event(), threading.Event()]
    t_start = [0.0, 0.0]
    t_wall = [0.0, 0.0]
    jobs: list[Future[Any] | None] = [None, None]  # the last job launched per buffer
    flag = warnings[_STOP_WARNING]

    def rolled(b: int) -> int:
        # steps buffer b's rollout has taken, from the time it has reached in `data`
        return round((data.time - t_start[b]) / dt)

    def roll(
        b: int, nstep: int, sd: np.ndarray, after: tuple[int, int] | None
    ) -> tuple[np.ndarray, str | None, int]:
        # On the worker thread. `after` = (buffer, steps) of the chunk queued before this
        # speculated one: it starts where that chunk ended. skip_checks: the buffers are
        # made here with the right shapes and dtypes; the single-threaded rollout steps
        # `data` in place. Returns the sensordata, MuJoCo's warnings, the steps rolled.
        try:
            with lock:
                if skip[b]:
                    return sd[0], None, 0
                if after is not None:
                    # State row i is the state after step i, i.e. at the start of step i + 1.
                    starts[b][0] = states[after[0]][0, after[1] - 1]
                for w in warnings:
                    w.number = 0
                t_start[b] = data.time = starts[b][0, 0]  # the watch's clock, from the start
                t_wall[b] = time.perf_counter()
                job[0] = b
            roller.rollout(
                [m],
                [data],
                starts[b],
                ctrls[b][None, :nstep],
                nstep=nstep,
                sensordata=sd,
                skip_checks=True,
                state=states[b][:, :nstep],
            )
            done = min(nstep, rolled(b))
            with lock:
                job[0] = None  # no stop reaches `data` from here on
                if done < nstep:
                    # stopped: the chunk queued behind this one starts where this one was
                    # planned to end, so it is discarded; it need not roll
                    skip[1 - b] = True
            counts = np.array([w.number for w in warnings])
            if counts[_STOP_WARNING] == _STOP:
                counts[_STOP_WARNING] = 0  # ours, not MuJoCo's
            return sd[0], warning_names(counts), done
        finally:
            with lock:
                job[0] = None
            ended[b].set()

    def launch(b: int, inp: Any, after: tuple[int, int] | None = None) -> None:
        ns = inp.stop - inp.k
        sd = run.sensordata_target(ns, inp.k)
        if sd is None:
            sd = sdatas[b][:, :ns]
        skip[b] = False
        ended[b].clear()
        views[b] = sd[0]
        jobs[b] = pool.submit(roll, b, ns, sd, after)

    def halt(b: int) -> None:
        # Stop buffer b's rollout if it is rolling; skip it if it has not started. Not
        # over a real warning (it stops the rollout too, and must not read as ours).
        with lock:
            skip[b] = True
            if job[0] == b and flag.number == 0:
                flag.number = _STOP

    def settle(b: int) -> None:
        # Stop buffer b's job, if any, and wait for it to end. rollout.cc clears the
        # counters when it starts, so a stop set just before is lost: it is repeated.
        fut = jobs[b]
        if fut is None or fut.cancel():
            return
        halt(b)
        while not ended[b].wait(_WATCH_POLL[0]):
            halt(b)

    def wait(b: int) -> tuple[np.ndarray, str | None, int]:
        # The rolling chunk's result; meanwhile, the ECU's scan of the rows written so
        # far, and a stop where it sees a pulse coming. The scans are spaced by the rows
        # the filter needs at least to leave the dead band (DriveRun.watch), the sleeps
        # by the worker's pace in this chunk, within _WATCH_POLL.
        if watch:
            need, pause = 1, _WATCH_POLL[0]
            while not ended[b].wait(pause):
                with lock:
                    if job[0] != b:
                        continue
                    done = rolled(b)
                    pace = (time.perf_counter() - t_wall[b]) / max(done, 1)
                rows = done - 1  # rows surely written
                if rows >= need:
                    if run.watch(views[b], rows):
                        halt(b)
                        break
                    need = run.watch_row + 1
                pause = min(max((need - rows) * pace, _WATCH_POLL[0]), _WATCH_POLL[1])
        return jobs[b].result()  # type: ignore[union-attr]

    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="truckroad-rollout")
    try:
        b = 0
        inputs: list[Any] = [run.inputs(run.k, run.span, ctrls[0]), None]
        run.commit(inputs[0])
        launch(b, inputs[0])
        ctrls[1] = small_pages(np.zeros(run.ctrl.shape))
        pending = None
        while True:
            # Overlapped with the rollout: the previous chunk's records, and the inputs of
            # the chunk that follows if this one runs to its end (the usual case).
            if pending is not None:
                run.record(pending)
            nxt = 1 - b
            spec = None
            if run.stop < run.n:
                inputs[nxt] = run.inputs(run.stop, run.next_span(), ctrls[nxt])
                run.touch(inputs[nxt])
                # Speculation: the next chunk, with the valve plan as it stands before
                # this chunk's scan, is queued behind it, so the worker rolls it straight
                # on while this thread scans this one. The scan only rarely changes the
                # plan (a new valve pulse); then the speculated chunk is discarded. Also
                # where a pulse is forecast inside this chunk: if it comes, the watch stops
                # this chunk and the worker skips the one behind; if not (the forecast
                # was early), the worker goes on instead of waiting for this thread's scan
                # (on a 160 s drive, 4-9 ms idle per such chunk).
                spec = run.speculate(inputs[nxt])
                launch(nxt, inputs[nxt], after=(b, run.stop - run.k))
            sd, warned, done = wait(b)
            if done < run.stop - run.k and warned is None:
                run.truncate(done)
                sd = sd[:done]
            pending = run.scan(sd, warned)
            if progress is not None:
                progress(run.k, run.n)
            if run.done:
                break
            if spec is None or not run.confirm(spec):
                if spec is not None:
                    settle(nxt)  # discarded, but it steps `data`: let it end, soon
                starts[nxt][0] = states[b][0, pending.valid - pending.k - 1]
                if not run.follows(inputs[nxt]):  # a valve pulse cut this chunk short
                    inputs[nxt] = run.inputs(run.k, run.span, ctrls[nxt])
                run.commit(inputs[nxt])
                launch(nxt, inputs[nxt])
            b = nxt  # its job: the confirmed speculation or the chunk just launched
        run.record(pending)
    finally:
        settle(0)  # after an error: a chunk still rolling ends now
        settle(1)
        pool.shutdown(wait=True, cancel_futures=True)  # a queued speculation never starts
        roller.close()
        _give_back(scratch)
    return run.finish()

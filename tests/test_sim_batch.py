"""Parallel drives (simulate_batch, a thread pool on mujoco.rollout): bit-identical to
sequential simulate(), divergence named."""

from __future__ import annotations

import numpy as np
import pytest

from test_sim import noise_road, step_road
from truckroad_sim.sim import Case, SimulationDivergedError, simulate, simulate_batch


def mixed_cases() -> list[Case]:
    """Different roads, loads, speeds, level commands, integrators and decimation."""
    return [
        Case(
            noise_road(600.0, seed=1),
            25.0,
            "unladen",
            name="nl2",
            duration=8.0,
            level=[(0.0, "normal"), (1.0, "NL2")],
        ),
        Case(
            noise_road(600.0, seed=2, rms=0.008),
            18.0,
            "laden_40t",
            name="low-start",
            duration=6.3,
            charge_scale=0.9,
        ),
        Case(noise_road(600.0, seed=3), 22.0, "thesis", duration=8.0, record_every=4),
        Case(
            noise_road(600.0, seed=4),
            22.0,
            "thesis",
            name="rk4",
            duration=4.0,
            integrator="RK4",
            timestep=0.002,
        ),
        Case(
            noise_road(600.0, seed=5),
            (np.array([0.0, 10.0]), np.array([5.0, 25.0])),
            "unladen",
            name="accelerating",
            duration=7.0,
        ),
        Case(step_road(20.0, -0.15), 20.0, "unladen", name="drop", duration=2.0),
    ]


def test_batch_equals_sequential_bit_for_bit() -> None:
    cases = mixed_cases()
    calls: list[tuple[int, int]] = []
    got = simulate_batch(
        cases, nthread=2, chunk_duration=1.3, progress=lambda a, b: calls.append((a, b))
    )
    seq = [simulate(**c.kwargs(i)) for i, c in enumerate(cases)]
    assert sum(len(d.meta["valve_pulses"]) for d in seq) >= 2, "the test needs ECU pulses"
    assert seq[-1].lift_off.any(), "the test needs lift-off"
    for i, (b, s) in enumerate(zip(got, seq, strict=True)):
        assert isinstance(b, type(s))
        assert b.equals(s), f"case {i} ({b.meta['case']}) differs from simulate()"
    assert got[2].meta["case"] == "case2"
    steps = sum(round(d.meta["sim"]["duration"] / d.meta["sim"]["timestep"]) for d in seq)
    assert calls[-1] == (steps, steps)
    assert [a for a, _ in calls] == sorted(a for a, _ in calls)


def test_batch_progress_comes_on_the_callers_thread_and_any_thread_count_works() -> None:
    import threading

    cases = mixed_cases()[:3]
    ref = simulate_batch(cases, nthread=1)
    for nthread in (0, 8):  # all CPUs; more threads than drives
        seen: set[int] = set()
        got = simulate_batch(
            cases, nthread=nthread, progress=lambda a, b, s=seen: s.add(threading.get_ident())
        )
        assert seen == {threading.get_ident()}
        assert all(x.equals(y) for x, y in zip(got, ref, strict=True))


def test_batch_progress_goes_on_while_another_thread_finishes_a_long_drive() -> None:
    # a 30 s and a 2 s drive on 2 threads: the caller's thread runs out of drives early
    cases = [
        Case(noise_road(900.0, seed=1), 25.0, "unladen", name="long", duration=30.0),
        Case(noise_road(100.0, seed=2), 25.0, "unladen", name="short", duration=2.0),
    ]
    calls: list[tuple[int, int]] = []
    simulate_batch(cases, nthread=2, progress=lambda a, b: calls.append((a, b)))
    total = calls[-1][1]
    assert calls[-1] == (total, total)
    before_end = [a for a, _ in calls[:-1]]
    # reports keep coming through the long drive, not only at its start and end
    assert sum(0.2 * total < a < 0.9 * total for a in before_end) >= 3


def test_a_failing_progress_callback_stops_the_batch(monkeypatch) -> None:
    from truckroad_sim.sim.run import DriveRun

    finished: list[str] = []
    finish = DriveRun.finish

    def counted(self):
        finished.append(self.case)
        return finish(self)

    monkeypatch.setattr(DriveRun, "finish", counted)
    cases = [Case(noise_road(300.0, seed=i), 25.0, "unladen", duration=10.0) for i in range(4)]

    def progress(done: int, total: int) -> None:
        raise RuntimeError("progress bar closed")

    with pytest.raises(RuntimeError, match="progress bar closed"):
        simulate_batch(cases, nthread=2, progress=progress)
    # the other thread stops after its current chunk instead of driving the rest
    assert len(finished) < len(cases)


def test_batch_chunking_and_threads_do_not_matter() -> None:
    cases = mixed_cases()[:2]
    a = simulate_batch(cases, nthread=2, chunk_duration=0.7)
    b = simulate_batch(cases, nthread=1, chunk_duration=5.0)
    assert all(x.equals(y) for x, y in zip(a, b, strict=True))


def test_diverging_case_is_named_and_others_survive(tmp_path, monkeypatch) -> None:
    """50 ms is beyond the explicit stability limit of the axle modes: that case diverges
    (MuJoCo warns and carries on from a reset state; the batch must report it)."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    good = Case(noise_road(200.0, seed=9), 20.0, "unladen", name="fine", duration=2.0)
    bad = Case(noise_road(200.0), 20.0, "unladen", name="coarse-dt", duration=3.0, timestep=0.05)
    with pytest.raises(SimulationDivergedError, match="coarse-dt"):
        simulate_batch([good, bad], nthread=2)
    out = simulate_batch([good, bad, good], nthread=2, errors="return")
    assert isinstance(out[1], SimulationDivergedError)
    assert "coarse-dt" in str(out[1])
    ref = simulate(**good.kwargs())
    assert out[0].equals(ref)
    assert out[2].equals(ref)


def test_bad_case_arguments_name_the_case() -> None:
    with pytest.raises(ValueError, match="short-road"):
        simulate_batch([Case(noise_road(50.0), 20.0, name="short-road", duration=5.0)])


def test_simulate_speculation_is_kept_or_discarded_exactly(monkeypatch) -> None:
    """simulate() rolls the next chunk while it scans the last one and keeps it unless
    the scan opened a valve pulse or cut the chunk: both outcomes occur in these drives
    (a level change, a low start; with the forecast off), and each Drive, with the
    forecast on or off, still equals simulate_batch's, which does not speculate."""
    from truckroad_sim.sim.run import DriveRun

    outcomes: list[bool] = []
    confirm = DriveRun.confirm

    def spy(self, spec):  # type: ignore[no-untyped-def]
        ok = confirm(self, spec)
        outcomes.append(ok)
        return ok

    monkeypatch.setattr(DriveRun, "confirm", spy)
    cases = mixed_cases()[:2]
    got = simulate_batch(cases, nthread=2, chunk_duration=0.9)
    # With the pulse forecast, simulate() does not speculate where it expects a cut; with
    # the plain doubling plan it speculates everywhere and some speculations are wrong.
    seq = [simulate(**c.kwargs(i), chunk_duration=0.9) for i, c in enumerate(cases)]
    with monkeypatch.context() as mp:
        mp.setattr(DriveRun, "_plan_span", lambda self, span: span)
        seq += [simulate(**c.kwargs(i), chunk_duration=0.9) for i, c in enumerate(cases)]
    assert True in outcomes and False in outcomes, outcomes
    for b, s in zip(got * 2, seq, strict=True):
        assert b.equals(s), b.meta["case"]


def _rolled_steps(monkeypatch, cases, **kw):  # type: ignore[no-untyped-def]
    """Drives of ``simulate_batch(cases, nthread=1)`` and the steps its rollouts rolled."""
    from truckroad_sim.sim.run import DriveRun

    rolled = [0]
    scan = DriveRun.scan

    def spy(self, sd, warned=None):  # type: ignore[no-untyped-def]
        rolled[0] += sd.shape[0]
        return scan(self, sd, warned)

    with monkeypatch.context() as mp:
        mp.setattr(DriveRun, "scan", spy)
        drives = simulate_batch(cases, nthread=1, **kw)
    return drives, rolled[0]


def test_pulse_forecast_shapes_chunks_only(monkeypatch) -> None:
    """The chunk plan's pulse forecast (``DriveRun.next_span``) changes where rollout calls
    end, never a result: with the plain doubling plan the Drives are equal. On a level
    change known in advance the forecast ends the chunk just after the pulse starts (pad
    0.1 s), where doubling re-runs the rest of a 5 s chunk."""
    from truckroad_sim.sim import run as run_mod

    change = Case(
        noise_road(600.0, seed=6), 22.0, "unladen", name="nl2-at-4s", duration=9.0,
        level=[(0.0, "normal"), (4.0, "NL2")],
    )  # fmt: skip
    cases = [*mixed_cases(), change]
    fc, fc_rolled = _rolled_steps(monkeypatch, cases)
    _, fc_change = _rolled_steps(monkeypatch, [change])
    monkeypatch.setattr(run_mod.DriveRun, "_plan_span", lambda self, span: span)
    plain, plain_rolled = _rolled_steps(monkeypatch, cases)
    _, plain_change = _rolled_steps(monkeypatch, [change])
    for a, b in zip(fc, plain, strict=True):
        assert a.equals(b), a.meta["case"]
    assert fc_rolled < plain_rolled
    # the change's pulse starts one dead time (0.15 s) after the first sample at 4 s
    assert fc[-1].meta["valve_pulses"][0][0] == pytest.approx(4.15, abs=0.011)
    n = round(9.0 / fc[-1].meta["sim"]["timestep"])
    pad = round(0.1 / fc[-1].meta["sim"]["timestep"])
    assert fc_change - n <= pad + 5  # the pad, and a sample period of slack
    assert plain_change - n > 1000  # doubling: 1.25 + 2.5 s, then 3.75-8.75 s cut at 4.15


def test_chunk_plan_restarts_where_the_truck_starts_or_stops(monkeypatch) -> None:
    """The pulse forecast extrapolates the level measured while driving; at a stop or a
    start the damper jacking goes or comes, which it cannot see. So a chunk ends just
    after each start or stop and the doubling restarts: on this stop-and-go drive the
    rollouts re-run fewer steps (1075 against 2725 when written), and the Drive is the
    same."""
    from truckroad_sim.sim import run as run_mod

    go = (np.array([0.0, 15.0, 20.0, 30.0, 35.0, 60.0]), np.array([20, 20, 0, 0, 20, 20.0]))
    case = Case(noise_road(800.0, seed=1, rms=0.006), go, "unladen", name="stop-go", duration=45.0)
    restart, restart_rolled = _rolled_steps(monkeypatch, [case])
    init = run_mod.DriveRun.__init__

    def no_restart(self, *a, **k):  # type: ignore[no-untyped-def]
        init(self, *a, **k)
        assert self.mode_steps.size == 2  # the stop at 20 s and the start at 30 s
        self.mode_steps = self.mode_steps[:0]

    monkeypatch.setattr(run_mod.DriveRun, "__init__", no_restart)
    plain, plain_rolled = _rolled_steps(monkeypatch, [case])
    assert restart[0].equals(plain[0])
    assert len(restart[0].meta["valve_pulses"]) >= 3  # pulses while driving and standing
    assert restart_rolled < plain_rolled


def test_simulate_keeps_its_last_chunk_short(monkeypatch) -> None:
    """The last chunk's scan and record cannot overlap any physics, so simulate() plans
    it at most 1.25 s long (simulate_batch, whose other drives keep the cores busy, does
    not); the Drive is the same, and its per-chunk rows of t, x, speed, lift-off and level
    command are those of the drive as a whole."""
    import mujoco.rollout

    calls: list[int] = []
    rollout = mujoco.rollout.Rollout.rollout

    def spy(self, *a, **k):  # type: ignore[no-untyped-def]
        calls.append(int(k["nstep"]))
        return rollout(self, *a, **k)

    case = Case(noise_road(900.0, seed=5), 25.0, "unladen", name="tail", duration=30.0)
    with monkeypatch.context() as mp:
        mp.setattr(mujoco.rollout.Rollout, "rollout", spy)
        d = simulate(**case.kwargs())
    dt = d.meta["sim"]["timestep"]
    assert calls[-1] <= round(1.25 / dt) < calls[-2]
    assert d.equals(simulate_batch([case], nthread=1)[0])
    np.testing.assert_array_equal(d.t, np.arange(d.t.size) * dt)
    np.testing.assert_allclose(d.x, d.meta["sim"]["start"] + 25.0 * d.t, rtol=0, atol=1e-9)
    assert np.all(d.speed == 25.0)
    np.testing.assert_array_equal(d.lift_off, d.tyre_force == 0.0)
    assert np.all(d.level_command == 0.0)  # "normal" throughout

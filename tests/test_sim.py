"""Drive simulation: determinism, chunking, road delay, symmetry, lift-off, ECU, I/O."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from oracles import vm_flags
from truckroad_sim.sim import Drive, SimulationDivergedError, simulate
from truckroad_sim.vehicle import Tyre, build_model, preset


@dataclass(frozen=True)
class Road:
    """Stand-in for the road package's RoadProfile (duck-typed)."""

    x0: float
    dx: float
    left: np.ndarray
    right: np.ndarray


def noise_road(
    length: float = 400.0, seed: int = 3, rms: float = 0.004, symmetric: bool = False
) -> Road:
    rng = np.random.default_rng(seed)
    n = int(length / 0.05) + 1
    # Smoothed white noise: roughly a mid-class road without high-frequency spikes.
    kernel = np.hanning(9) / np.hanning(9).sum()
    left = np.convolve(rng.standard_normal(n), kernel, mode="same")
    right = left.copy() if symmetric else np.convolve(rng.standard_normal(n), kernel, mode="same")
    scale = rms / left.std()
    return Road(0.0, 0.05, left * scale, right * scale)


def step_road(x_step: float, height: float, length: float = 100.0) -> Road:
    x = np.arange(0.0, length + 1e-9, 0.01)
    h = np.where(x >= x_step, height, 0.0)
    return Road(0.0, 0.01, h, h.copy())


@pytest.fixture(scope="module")
def unladen():
    return build_model("unladen")


def test_same_inputs_bit_identical_and_chunking_invariant(unladen) -> None:
    """Same inputs -> bit-identical Drive; chunk size (0.37 s vs one call) changes nothing,
    also while the ECU lowers to NL2 with valve pulses crossing chunk boundaries."""
    road = noise_road(500.0, seed=7)
    kw = {"duration": 16.0, "level": [(0.0, "normal"), (1.0, "NL2")], "seed": 7}
    a = simulate(road, 25.0, unladen, chunk_duration=100.0, **kw)
    b = simulate(road, 25.0, unladen, chunk_duration=100.0, **kw)
    c = simulate(road, 25.0, unladen, chunk_duration=0.37, **kw)
    assert a.meta["valve_pulses"], "the test needs valve activity"
    assert a.equals(b)
    assert a.equals(c)
    dt = unladen.model.opt.timestep  # the model's default step
    assert a.t.size == round(16.0 / dt)
    assert a.t[0] == 0.0
    assert a.t[1] == pytest.approx(dt)


def test_reused_scratch_buffers_change_nothing(unladen) -> None:
    """simulate() keeps its per-chunk state (and decimated sensordata) buffers for the
    thread's next call. A drive repeated after another one, and a drive that runs a whole
    other drive from its progress callback (which must get buffers of its own), are
    bit-identical to the same drives run alone; both decimate and re-run from a valve
    pulse's recorded state (NL2), which reads those buffers."""
    import importlib

    sim_mod = importlib.import_module("truckroad_sim.sim.simulate")  # the module
    road = noise_road(500.0, seed=8)
    kw = {"duration": 6.0, "level": [(0.0, "normal"), (1.0, "NL2")], "chunk_duration": 2.0}
    a = simulate(road, 25.0, unladen, record_every=3, **kw)
    kept = list(sim_mod._SCRATCH.free)
    assert len(kept) == 4  # two state and two sensordata chunk buffers
    other = simulate(noise_road(500.0, seed=9), 20.0, unladen, record_every=3, **kw)
    assert [x is y for x, y in zip(sim_mod._SCRATCH.free, kept, strict=True)] == [True] * 4
    nested: list[Drive] = []

    def progress(done: int, total: int) -> None:
        if not nested:
            nested.append(simulate(noise_road(500.0, seed=9), 20.0, unladen, record_every=3, **kw))

    again = simulate(road, 25.0, unladen, record_every=3, progress=progress, **kw)
    assert a.meta["valve_pulses"], "the test needs a pulse"
    assert a.equals(again)
    assert other.equals(nested[0])


def test_rollouts_stopped_anywhere_change_nothing(unladen, monkeypatch) -> None:
    """simulate() stops a rolling chunk early where its watch of the written rows sees a
    valve pulse coming (MuJoCo's rollout returns at a set warning counter). A watch that
    also says "stop" at random polls, so that rollouts stop at arbitrary steps (and the
    speculated chunks behind them are skipped), gives the Drive of simulate() without the
    watch: full rate (sensordata written in place) and decimated, through pulses, and
    with the semitrailer's controller as well."""
    import importlib

    from truckroad_sim.sim import run as run_mod

    sim_mod = importlib.import_module("truckroad_sim.sim.simulate")  # the module
    road = noise_road(500.0, seed=8)
    kw = {"duration": 8.0, "level": [(0.0, "normal"), (1.0, "NL2")]}
    stops: list[tuple[int, int]] = []
    truncate, watch = run_mod.DriveRun.truncate, run_mod.DriveRun.watch

    def spy(self, steps: int) -> None:
        stops.append((self.k, steps))
        truncate(self, steps)

    monkeypatch.setattr(run_mod.DriveRun, "truncate", spy)
    for vehicle, every in ((unladen, 1), (unladen, 3), (build_model("combination_40t"), 1)):
        monkeypatch.setattr(sim_mod, "_WATCH", False)
        calm = simulate(road, 25.0, vehicle, record_every=every, **kw)
        assert calm.meta["valve_pulses"], "the test needs pulses"
        monkeypatch.setattr(sim_mod, "_WATCH", True)
        coin = np.random.default_rng(every).random

        def jumpy(self, sd, rows, c=coin):  # type: ignore[no-untyped-def]
            due = watch(self, sd, rows)
            self.watch_row = 0  # asked again at every poll, not only where a pulse may come
            return due or c() < 0.3

        monkeypatch.setattr(run_mod.DriveRun, "watch", jumpy)
        stops.clear()
        for _ in range(2):
            assert simulate(road, 25.0, vehicle, record_every=every, **kw).equals(calm), stops
        # stopped short (a poll every 0.5 ms of a chunk of >= 0.25 s, ~2 ms of physics)
        assert len(stops) >= 3, stops


def test_watch_sees_a_pulse_exactly_when_its_sample_is_written(unladen, monkeypatch) -> None:
    """DriveRun.watch is the ECU's own scan of the rows written so far: it says a pulse
    is coming exactly when the sample that decides a pulse starting inside the chunk is
    among them, never earlier (the controllers are put back before the chunk's scan).
    Checked on every poll of drives that start from rest (the first pulse comes while
    the damper jacking still lowers the truck) and lower to NL2."""
    from truckroad_sim.sim import run as run_mod

    watched: list[tuple[int, int, int, bool]] = []
    watch, scan = run_mod.DriveRun.watch, run_mod.DriveRun.scan

    def spy_watch(self, sd, rows):  # type: ignore[no-untyped-def]
        due = watch(self, sd, rows)
        watched.append((self.k, self.stop, rows, due))
        return due

    def spy_scan(self, sd, warned=None):  # type: ignore[no-untyped-def]
        # the pulses before the chunk (a watch may have added some; the scan drops them)
        k = self.k
        n0 = len(self.ctl.pulses) if self.watch_marks is None else self.watch_marks[0][2]
        out = scan(self, sd, warned)
        new = self.ctl.pulses[n0:]
        scanned[k] = (new[0].decided_at, new[0].start) if new else None
        return out

    scanned: dict[int, tuple[int, int] | None] = {}
    monkeypatch.setattr(run_mod.DriveRun, "watch", spy_watch)
    monkeypatch.setattr(run_mod.DriveRun, "scan", spy_scan)
    for road, speed, kw in (
        (noise_road(500.0, seed=8), 25.0, {"duration": 12.0}),
        (noise_road(500.0, seed=9), 20.0, {"duration": 8.0, "level": "NL2"}),
    ):
        watched.clear()
        scanned.clear()
        assert simulate(road, speed, unladen, **kw).meta["valve_pulses"]
        assert watched, "no poll saw a rolling chunk"
        for k, stop, rows, due in watched:
            # rows [k, k + rows) of the chunk [k, stop) were written; a sample at step s
            # reads row s - k; the first pulse the chunk's scan found: (decided at, start)
            first = scanned[k]
            expect = first is not None and first[0] - k < rows and first[1] < stop
            assert due == expect, (k, stop, rows, first)


@pytest.mark.skipif(
    not Path("/sys/kernel/mm/transparent_hugepage").is_dir(),
    reason="a Linux kernel with transparent huge pages",
)
def test_the_drives_sensordata_block_is_on_normal_pages(unladen, monkeypatch) -> None:
    """The per-step sensordata block behind a full-rate Drive's channels is advised off
    huge pages (truckroad_sim.arrays.small_pages: their first write costs ~6x on the
    project's VMs), and the Drive is the same drive as without the advice."""
    from truckroad_sim.arrays import _HUGE_FROM

    road = noise_road(900.0, seed=5)
    d = simulate(road, 25.0, unladen, duration=30.0)  # 15 000 steps: a 5.6 MB block
    block = d.level
    while isinstance(block.base, np.ndarray):
        block = block.base
    assert block.nbytes >= _HUGE_FROM, "the test needs a block numpy would put on huge pages"
    assert "nh" in vm_flags(block.ctypes.data + block.nbytes // 2)
    # advice only: the same drive with numpy's huge pages
    monkeypatch.setattr("truckroad_sim.arrays._HUGE_FROM", 1 << 62)
    assert simulate(road, 25.0, unladen, duration=30.0).equals(d)


def test_save_load_roundtrip(tmp_path: Path, unladen) -> None:
    d = simulate(
        noise_road(200.0), 20.0, unladen, duration=2.0, seed=11, scenario={"name": "noise"}
    )
    path = d.save(tmp_path / "drive.npz")
    assert d.save(tmp_path / "other.bin") == tmp_path / "other.bin.npz"  # as numpy.savez
    # Written atomically (temporary file + rename): nothing else is left in the folder.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["drive.npz", "other.bin.npz"]
    back = Drive.load(path)
    assert back.equals(d)
    prov = back.meta["provenance"]
    assert prov["mujoco"] == mujoco.__version__
    assert back.meta["seed"] == 11
    assert back.meta["scenario"] == {"name": "noise"}
    assert back.meta["vehicle"]["name"] == "unladen"


def test_symmetric_road_gives_no_roll(unladen) -> None:
    d = simulate(noise_road(300.0, symmetric=True), 25.0, unladen, duration=6.0)
    assert d.extension.std() > 1e-3
    np.testing.assert_allclose(d.extension[:, 0], d.extension[:, 1], atol=1e-12)
    np.testing.assert_allclose(d.extension[:, 2], d.extension[:, 3], atol=1e-12)
    assert np.abs(d.angacc_chassis[:, 0]).max() < 1e-8  # roll acceleration


def test_accelerations_exclude_gravity(unladen) -> None:
    """Standing on a flat road, every recorded acceleration is zero (not +g)."""
    flat = Road(0.0, 0.05, np.zeros(400), np.zeros(400))
    d = simulate(flat, 0.0, unladen, duration=0.5, ecu=False)
    for a in (d.acc_chassis, d.acc_seat, d.acc_axle, d.angacc_chassis):
        assert np.abs(a).max() < 1e-6


def test_rear_wheels_see_front_track_delayed(unladen) -> None:
    """A step at x = 30 m reaches the rear tyres wheelbase / v after the front tyres."""
    v = 10.0
    d = simulate(step_road(30.0, 0.01), v, unladen, duration=4.0)
    dt = d.dt
    t_front = d.t[np.argmax(d.road[:, 0] > 0)]
    t_rear = d.t[np.argmax(d.road[:, 2] > 0)]
    assert t_rear - t_front == pytest.approx(3.70 / v, abs=dt)
    # The response (tyre force change) follows the same delay.
    f0 = d.tyre_force[0]
    r_front = d.t[np.argmax(np.abs(d.tyre_force[:, 0] - f0[0]) > 100.0)]
    r_rear = d.t[np.argmax(np.abs(d.tyre_force[:, 2] - f0[2]) > 100.0)]
    assert r_rear - r_front == pytest.approx(3.70 / v, abs=3 * dt)
    np.testing.assert_allclose(d.road[:, 0], d.road[:, 1])


def test_lift_off_on_a_drop(unladen) -> None:
    """Driving off a 0.15 m drop at 20 m/s: the front tyres leave the road (force exactly 0)
    and land again; the bump stops engage on landing."""
    d = simulate(step_road(20.0, -0.15), 20.0, unladen, duration=2.0)
    assert d.lift_off[:, 0].any()
    assert d.lift_off[:, 2].any()
    assert np.all(d.tyre_force[d.lift_off] == 0.0)
    assert not d.lift_off[-1].any()
    assert d.bumpstop_force.max() > 0.0
    assert np.all(d.tyre_force >= 0.0)


def test_diverging_simulation_names_the_case(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    # 50 ms is beyond the explicit stability limit of the ~10 Hz axle modes (omega h > 2).
    with pytest.raises(SimulationDivergedError, match="coarse-dt"):
        simulate(noise_road(100.0), 20.0, "unladen", duration=3.0, timestep=0.05, case="coarse-dt")
    # Stiff but stable: no error.
    stiff = replace(preset("unladen"), tyre_front=Tyre(stiffness=3e6))
    simulate(noise_road(100.0), 20.0, stiff, duration=1.0)


def test_leaving_the_road_is_an_error(unladen) -> None:
    with pytest.raises(ValueError, match="leaves the road"):
        simulate(noise_road(50.0), 20.0, unladen, duration=5.0, case="short")


@pytest.mark.parametrize("name", ["thesis", "unladen", "laden_40t"])
def test_controller_restores_design_height(name: str) -> None:
    """Starting with 15 % too little charge (as after loading), the ECU brings the level back
    into its standstill dead band within 25 s; the valve only ever raises."""
    d = simulate(noise_road(60.0), 0.0, name, duration=25.0, charge_scale=0.85)
    assert d.level[0] < -0.010
    assert abs(d.level[-1]) <= preset(name).ecu.deadband_standstill + 1e-3
    assert np.all(d.valve >= 0.0)
    assert d.valve.max() > 0.0
    assert d.charge[-1, 0] > d.charge[0, 0]


def test_nl2_while_driving_and_pressure_follows_level(unladen) -> None:
    d = simulate(noise_road(1200.0, seed=5, rms=0.002), 25.0, unladen, duration=40.0, level="NL2")
    nl2 = preset("unladen").ecu.nl2
    assert d.level_command[-1] == pytest.approx(nl2)
    tail = d.t > 30.0
    assert abs(d.level[tail].mean() - nl2) < preset("unladen").ecu.deadband_drive
    assert d.charge[-1, 0] < d.charge[0, 0]  # lowering vents air
    assert np.all(d.valve <= 0.0)


def test_pressure_follows_level_at_standstill() -> None:
    """Lowered to NL2 at standstill, the bellows still carry the unchanged corner load, so
    the gauge pressure is that load over the effective area at the new bellows extension,
    p = F / (A0 + dA/de * r * e): the area grows in compression, so the pressure drops.
    (While driving the 3:1 damper's mean tension adds to the load the bellows carry.)"""
    from truckroad_sim.vehicle.statics import derive

    p = preset("unladen")
    d = simulate(noise_road(300.0, rms=0.0), 0.0, "unladen", duration=20.0, level="NL2")
    assert abs(d.level[-1] - p.ecu.nl2) < p.ecu.deadband_standstill
    e_bellows = p.bellows.lever_ratio * d.extension[-1, 2:]
    area = p.bellows.area + p.bellows.area_slope * e_bellows
    np.testing.assert_allclose(d.bellows_pressure[-1], derive(p).bellows_force / area, rtol=1e-3)
    assert np.all(d.bellows_pressure[-1] < d.bellows_pressure[0])


def test_speed_profile(unladen) -> None:
    """Accelerating 0 -> 20 m/s in 10 s: position is the integral of speed."""
    d = simulate(
        noise_road(300.0), (np.array([0.0, 10.0]), np.array([0.0, 20.0])), unladen, duration=10.0
    )
    expected = 3.70 + 0.5 * 2.0 * d.t**2
    np.testing.assert_allclose(d.x, expected, atol=1e-9)
    np.testing.assert_allclose(d.speed, 2.0 * d.t, atol=1e-12)


def test_record_every_decimates(unladen) -> None:
    road = noise_road(200.0)
    full = simulate(road, 20.0, unladen, duration=2.0)
    dec = simulate(road, 20.0, unladen, duration=2.0, record_every=2)
    np.testing.assert_array_equal(dec.extension, full.extension[::2])
    np.testing.assert_array_equal(dec.t, full.t[::2])


# The integrator convergence tests live in tests/test_truck_convergence.py.


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": -5.0}, r"short: speed = -5 m/s: speeds must be finite, >= 0"),
        ({"speed": float("nan"), "duration": 1.0}, r"short: speed = nan m/s"),
        ({"speed": 80.0}, r"speed = 80 m/s: .*at most 60 m/s \(80 km/h = 22.2 m/s\)"),
        ({"speed": ([0.0, 1.0], [10.0, -1.0]), "duration": 1.0}, r"speed profile = -1 m/s"),
        ({"speed": ([1.0, 0.0], [10.0, 10.0]), "duration": 1.0}, r"strictly increasing"),
        ({"speed": ([0.0, 1.0], [10.0]), "duration": 1.0}, r"same length"),
        ({"speed": ([0.0, 1.0], [10.0, 10.0])}, r"give a duration \[s\] for a speed profile"),
        ({"speed": 0.0}, r"at zero speed the drive has no end"),
        ({"speed": 10.0, "duration": float("inf")}, r"duration = inf"),
        ({"speed": 10.0, "duration": 1.0, "chunk_duration": 0.0}, r"chunk_duration = 0.0"),
        ({"speed": 10.0, "duration": 1.0, "charge_scale": 0.0}, r"charge_scale = 0.0"),
        ({"speed": 10.0, "duration": 1.0, "timestep": -1e-3}, r"timestep = -0.001 s: give a pos"),
    ],
)
def test_bad_drive_arguments_are_clear_errors(unladen, kwargs, message) -> None:
    """Before these checks a NaN speed raised an IndexError deep in the road lookup, a
    negative one asked for a duration, 80 (km/h meant) drove at 288 km/h and a negative
    step said the drive was shorter than one step."""
    timestep = kwargs.pop("timestep", None)
    vehicle = "unladen" if timestep is not None else unladen
    with pytest.raises(ValueError, match=message):
        simulate(noise_road(200.0), vehicle=vehicle, case="short", timestep=timestep, **kwargs)


def test_an_ecu_period_off_the_physics_grid_is_reported(unladen) -> None:
    """The controller acts on whole physics steps: a 10 ms ECU period at a 4 ms step
    runs at 8 ms, which used to happen silently."""
    with pytest.warns(UserWarning, match=r"ECU period 0.01 s is not a multiple of the physics "
                      r"step 0.004 s: it runs at 0.008 s \(2 steps\)"):  # fmt: skip
        simulate(noise_road(200.0), 20.0, "unladen", duration=0.5, timestep=0.004)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # the default 2 ms step divides it
        simulate(noise_road(200.0), 20.0, unladen, duration=0.5)
        # with the ECU off its timing does not matter: no warning
        simulate(noise_road(200.0), 20.0, "unladen", duration=0.5, timestep=0.004, ecu=False)

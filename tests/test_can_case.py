"""The validation case's bus: a scenario's broadcast override keeps the preset's polling."""

import dataclasses
import types

import numpy as np
import pytest

from truckroad_sim.can import FRAME_TIME, decode, encode, load_database, pgn_of
from truckroad_sim.can.codec import RESPONSE_TIME
from truckroad_sim.scenario import SensorScenario
from truckroad_sim.sensors import bus_signals_from_drive, chain_preset
from truckroad_sim.validation.case import level_chain


def _drive(seconds=6.0, fs=500.0):
    """A Drive stand-in with what the bus reads (the vehicle presets' sensor geometry)."""
    t = np.arange(0.0, seconds, 1.0 / fs)
    n = t.size
    ext = np.zeros((n, 4))
    ext[:, 2] = 0.01 * np.sin(2 * np.pi * 1.2 * t)
    ext[:, 3] = -0.01 * np.sin(2 * np.pi * 0.7 * t)
    return types.SimpleNamespace(
        t=t,
        speed=np.full(n, 20.0),
        level=ext[:, 2],
        extension=ext,
        bellows_pressure=np.full((n, 2), 5.5e5),
        level_command=np.zeros(n),
        valve=np.zeros(n),
        bumpstop_force=np.zeros((n, 4)),
        tyre_force=np.full((n, 4), 12000.0),
        meta={"vehicle": {"geometry": {"bellows_spacing_rear": 1.25, "sensor_y": 0.43}}},
    )


@pytest.mark.parametrize("period", [0.05, 0.1])
def test_broadcast_period_override_keeps_a_polled_preset_polled(period):
    preset = chain_preset("thesis_observed").broadcast
    assert preset.on_request  # the precondition: the thesis's logger polls ASC3
    b = level_chain(
        SensorScenario(level_chain="thesis_observed", broadcast_period=period)
    ).broadcast
    assert b == dataclasses.replace(preset, period=period)
    assert b.on_request and b.period == period


def test_polled_override_goes_on_the_bus_as_requests_at_its_period():
    # Before the fix the override turned ASC3 into a 20 Hz broadcast, which the DBC's
    # 100 ms cycle time refuses: encode raised instead of polling.
    chain = level_chain(SensorScenario(level_chain="thesis_observed", broadcast_period=0.05))
    rng = np.random.default_rng(5)
    bus = bus_signals_from_drive(_drive(), rng, chain, "spec")
    frames = encode(bus, rng)
    log = decode(frames)
    asc3_pgn = pgn_of(load_database().get_message_by_name("ASC3").frame_id)
    rq = log["RQST.RequestedPGN"]
    req_t = rq.t[rq.value == asc3_pgn]
    # one request per 50 ms over the 6 s record (phase and frame spacing aside)
    assert len(req_t) == pytest.approx(6.0 / 0.05, abs=2)
    assert np.median(np.diff(req_t)) == pytest.approx(0.05, abs=1e-3)
    t3, _ = log.series("ASC3.RelativeLevelRearAxleLeft")
    assert len(t3) == len(req_t)  # every request answered (no drops configured)
    # each answer follows its request after the ECU's response time (bus spacing aside)
    np.testing.assert_allclose(t3 - req_t, RESPONSE_TIME, atol=2 * FRAME_TIME)


def test_broadcast_period_override_of_a_broadcast_preset_stays_broadcast():
    b = level_chain(SensorScenario(level_chain="spec", broadcast_period=0.2)).broadcast
    assert b == dataclasses.replace(chain_preset("spec").broadcast, period=0.2)
    assert not b.on_request


def test_truckroad_run_never_leaves_a_log_beside_another_runs_truth(tmp_path, monkeypatch):
    # An earlier run's pair, then a rerun killed while it builds the new sidecar: with
    # write_log + write_ground_truth the new log stood beside the old truth.
    import truckroad_sim.can.truth as truth
    from truckroad_sim.can.frames import file_sha256
    from truckroad_sim.cli.run import run_closed_loop
    from truckroad_sim.road import RoadSpec
    from truckroad_sim.scenario import Scenario

    rng = np.random.default_rng(1)
    bus = bus_signals_from_drive(_drive(), rng, "spec", "spec")
    log, _ = truth.export_log(encode(bus, rng), tmp_path / "drive.blf", bus)
    old = file_sha256(log)

    def killed(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(truth, "_sidecar_bytes", killed)
    with pytest.raises(KeyboardInterrupt):
        run_closed_loop(Scenario("rerun", RoadSpec.iso("B", 60.0)), tmp_path, 3)
    header, _ = truth.read_ground_truth(log)
    assert header["log_sha256"] == file_sha256(log) == old  # the old pair, untouched
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("drive.blf")) == [
        "drive.blf",
        "drive.blf.truth.npz",
    ]  # and no temporary file left behind

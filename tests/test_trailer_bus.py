"""Semitrailer axle loads: recorded in the Drive, weighed onto VW (PGN 65258), decoded back."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.can import decode, encode, read_log, write_log
from truckroad_sim.can.dbc import load_database, pack, unpack
from truckroad_sim.constants import GRAVITY
from truckroad_sim.sensors.bus import bus_signals_from_drive
from truckroad_sim.sim import simulate
from truckroad_sim.sim.drive import Drive
from truckroad_sim.vehicle.params import preset
from truckroad_sim.vehicle.statics import derive


class _Flat:
    def __init__(self, length: float = 120.0) -> None:
        self.x0, self.dx = 0.0, 0.01
        n = round(length / self.dx) + 1
        self.left, self.right = np.zeros(n), np.zeros(n)


@pytest.fixture(scope="module")
def combo() -> Drive:
    # 4 s at 10 m/s on a flat road: the static state throughout (four VW requests)
    return simulate(_Flat(), 10.0, "combination_40t", duration=4.0, start=20.0, seed=3)


def _total_mass(name: str) -> float:
    p = preset(name)
    t, m = p.trailer, p.masses
    trailer = t.tare_sprung + t.payload + len(t.axle_offsets) * t.unsprung_per_axle
    return m.front_axle_load + m.rear_axle_load + trailer


def test_the_drive_records_the_trailer_tyre_forces(combo: Drive, tmp_path) -> None:
    p = preset("combination_40t")
    dv = derive(p)
    f = combo.trailer_tyre_force
    assert f.shape == (combo.t.size, 6)
    # static: tractor and trailer tyres carry m g, each trailer axle its hand-calculated
    # share (small-angle statics vs MuJoCo's hinge geometry: < 0.1 %, test_truck_trailer)
    total = combo.tyre_force[0].sum() + f[0].sum()
    assert total == pytest.approx(_total_mass("combination_40t") * GRAVITY, rel=1e-9)
    axles = f[0].reshape(3, 2).sum(axis=1) / GRAVITY
    np.testing.assert_allclose(axles, dv.trailer.axle_loads, rtol=1e-3)
    assert np.ptp(f, axis=0).max() < 1e-3  # flat road, constant speed: nothing moves [N]
    # NPZ round trip: float64 bit-exact, float32 within its rounding (6e-8 relative)
    back = Drive.load(combo.save(tmp_path / "d64.npz"))
    assert back.equals(combo)
    b32 = Drive.load(combo.save(tmp_path / "d32.npz", precision="float32"))
    assert b32.trailer_tyre_force.dtype == np.float64
    np.testing.assert_allclose(b32.trailer_tyre_force, f, rtol=6e-8, atol=0)
    assert not b32.equals(combo)


def test_a_solo_tractor_has_no_trailer_channel(tmp_path) -> None:
    d = simulate(_Flat(40.0), 10.0, "unladen", duration=0.2, start=10.0, ecu=False)
    assert d.trailer_tyre_force is None and "trailer_tyre_force" not in d.arrays()
    path = d.save(tmp_path / "solo.npz")
    assert "trailer_tyre_force" not in np.load(path).files
    back = Drive.load(path)
    assert back.trailer_tyre_force is None and back.equals(d)


def test_the_drive_axle_frame_keeps_its_bytes() -> None:
    # AxleLocation 0x20 (axle 2, whole axle), 0.5 kg/bit from byte 2; trailer and cargo
    # weight not available: what the solo tractor always sent
    data, sat = pack("VW", {"AxleLocation": np.array([0x20]), "AxleWeight": np.array([8123.5])}, 1)
    raw = round(8123.5 / 0.5)
    assert sat == 0
    assert list(data[0]) == [0x20, raw & 0xFF, raw >> 8, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]
    # a trailer axle's frame carries only its own multiplexed weight
    v = {
        "AxleLocation": np.array([0x20, 0x40]),
        "AxleWeight": np.array([8123.5, 8123.5]),
        "AxleWeightTrailer2": np.array([7000.0, 7000.0]),
    }
    data, _ = pack("VW", v, 2)
    assert list(data[0]) == [0x20, raw & 0xFF, raw >> 8, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF]
    assert list(data[1][:3]) == [0x40, 14000 & 0xFF, 14000 >> 8]
    back = unpack("VW", data)
    np.testing.assert_array_equal(back["AxleWeight"], [8123.5, np.nan])
    np.testing.assert_array_equal(back["AxleWeightTrailer2"], [np.nan, 7000.0])
    assert np.isnan(back["AxleWeightTrailer1"]).all()
    # cantools reads the multiplexing of the shipped DBC the same way
    ref = load_database().get_message_by_name("VW").decode(bytes(data[1]))
    assert ref["AxleLocation"] == 0x40 and ref["AxleWeightTrailer2"] == 7000.0
    assert "AxleWeight" not in ref


def test_trailer_axle_loads_round_trip_through_the_log(combo: Drive, tmp_path) -> None:
    bus = bus_signals_from_drive(combo, np.random.default_rng(7))
    assert len(bus.trailer_axle_weight) == 3
    frames = encode(bus, np.random.default_rng(8))
    log = decode(read_log(write_log(frames, tmp_path / "combo.blf")))
    t0 = frames.t[0]
    # each request is answered by one frame per weighed axle, in axle order
    loc = log["VW.AxleLocation"].value
    n_req = loc.size // 4
    assert n_req >= 3
    np.testing.assert_array_equal(loc, np.tile([0x20, 0x30, 0x40, 0x50], n_req))
    lsb = {"VW.AxleWeight": 0.5, "VW.TrailerWeight": 2.0}
    sigs = {"VW.AxleWeight": bus.axle_weight, "VW.TrailerWeight": bus.trailer_weight}
    for i, sig in enumerate(bus.trailer_axle_weight, start=1):
        sigs[f"VW.AxleWeightTrailer{i}"] = sig
        lsb[f"VW.AxleWeightTrailer{i}"] = 0.5
    for key, sig in sigs.items():
        dec = log[key]
        # the trailer weight is in every frame, an axle weight in its axle's only
        assert dec.t.size == (4 * n_req if key == "VW.TrailerWeight" else n_req), key
        # sampled at the request's nominal time, within jitter and bus queueing of a few
        # frames: one of the truths 4 ms either side of the stamp is it
        err = np.minimum(
            np.abs(dec.value - sig.held(dec.t + t0 - 0.004)),
            np.abs(dec.value - sig.held(dec.t + t0 + 0.004)),
        )
        assert np.max(err) <= lsb[key] / 2 * (1 + 1e-9), key
    # static weights on the bus: the weighed axles (drive axle and the trailer's, each to
    # half an LSB of 0.5 kg) plus the leaf-sprung front axle, which the ECU does not weigh
    # (its static load from the drive's tyre forces), sum to the combination's mass
    front = combo.tyre_force[0, :2].sum() / GRAVITY
    weighed = log.series("VW.AxleWeight")[1] + sum(
        log.series(f"VW.AxleWeightTrailer{i}")[1] for i in (1, 2, 3)
    )
    mass = _total_mass("combination_40t")
    np.testing.assert_allclose(front + weighed, mass, rtol=0, atol=4 * 0.25 + 1e-6)
    # the trailer's weight (SPN 180, 2 kg/bit): tare, payload and axles
    t = preset("combination_40t").trailer
    trailer = t.tare_sprung + t.payload + 3 * t.unsprung_per_axle
    np.testing.assert_allclose(log.series("VW.TrailerWeight")[1], trailer, rtol=0, atol=1.0)


def test_a_solo_tractor_sends_one_vw_frame_per_request() -> None:
    t = np.arange(0, 3.0, 0.002)
    d = simulate(_Flat(60.0), 10.0, "unladen", duration=3.0, start=10.0)
    bus = bus_signals_from_drive(d, np.random.default_rng(1))
    assert bus.trailer_axle_weight == () and bus.trailer_weight is None
    log = decode(encode(bus, np.random.default_rng(2)))
    assert set(log["VW.AxleLocation"].value) == {0x20}
    assert np.isnan(log["VW.TrailerWeight"].value).all()
    assert not any(k.startswith("VW.AxleWeightTrailer") for k in log.signals)
    assert log["VW.AxleWeight"].t.size == log["VW.AxleLocation"].t.size == t[::500].size


def test_rk4_trailer_tyre_force_describes_the_record_instant() -> None:
    # RK4 feeds the road at mid-step; the recorded force is re-evaluated at the record
    # instant (as the tractor's). Over a 20 mm cosine bump at 15 m/s, 2 ms agrees with
    # 0.5 ms within 50 N, where the mid-step road would be off by kt v dt / 2 x slope.
    class Bump:
        def __init__(self) -> None:
            self.x0, self.dx = 0.0, 0.01
            x = np.arange(8001) * self.dx
            u = (x - 30.0) / 0.5
            self.left = np.where(np.abs(u) < 1, 0.02 * (1 + np.cos(np.pi * u)) / 2, 0.0)
            self.right = self.left.copy()
            self.slope = float(np.abs(np.diff(self.left)).max() / self.dx)

    road = Bump()
    kw = {"duration": 2.0, "start": 25.0, "ecu": False, "integrator": "rk4"}
    coarse = simulate(road, 15.0, "combination_40t", timestep=0.002, **kw)
    fine = simulate(road, 15.0, "combination_40t", timestep=0.0005, **kw)
    f, ref = coarse.trailer_tyre_force, fine.trailer_tyre_force[::4]
    assert np.abs(ref - ref[0]).max() > 10e3  # every trailer tyre rides over it [N]
    kt = preset("combination_40t").trailer.tyre.stiffness
    assert kt * 15.0 * 0.001 * road.slope > 500.0
    assert np.abs(f - ref).max() < 50.0

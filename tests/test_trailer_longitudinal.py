"""Braking a tractor-semitrailer: load transfer through the fifth wheel vs the hand
calculation (each unit brakes its own mass), the ECU holds both level valves."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import derive, preset
from truckroad_sim.vehicle.longitudinal import (
    Longitudinal,
    quasi_static_combination,
    trailer_couple,
)

DECEL = -3.0  # [m/s^2] firm service braking


class _Flat:
    def __init__(self, n: int = 30001, dx: float = 0.01) -> None:
        self.x0, self.dx = 0.0, dx
        self.left, self.right = np.zeros(n), np.zeros(n)


def _braking(v0: float = 20.0, t_brake: float = 1.0, t_hold: float = 5.0):
    v1 = v0 + DECEL * t_hold
    return np.array([0.0, t_brake, t_brake + t_hold, 60.0]), np.array([v0, v0, v1, v1])


@pytest.mark.parametrize("name", ["combination_40t", "empty_trailer"])
def test_braking_moves_trailer_load_through_the_fifth_wheel(name: str) -> None:
    lon = Longitudinal(enabled=True)
    p = preset(name).with_(longitudinal=lon)
    dv, t, g, m = derive(p), p.trailer, p.geometry, p.masses
    d = simulate(_Flat(), _braking(), p, duration=6.0, start=15.0, ecu=True)
    steady = (d.t > 0.8) & (d.t < 1.0)  # before braking
    braked = (d.t > 5.0) & (d.t < 6.0)  # 4-5 s into the deceleration: settled

    def change(f: np.ndarray) -> float:
        return float(f[braked].mean() - f[steady].mean())

    front = change(d.tyre_force[:, :2].sum(axis=1))
    rear = change(d.tyre_force[:, 2:].sum(axis=1))
    axles = np.array(
        [change(d.trailer_tyre_force[:, 2 * i : 2 * i + 2].sum(axis=1)) for i in range(3)]
    )
    group = float(axles.sum())
    tractor_mh = (
        dv.sprung_mass * lon.height(dv.cog_height)
        + m.unsprung_front * g.tyre_radius_front
        + m.unsprung_rear * g.tyre_radius_rear
    )
    trailer_mh = dv.trailer.sprung_mass * dv.trailer.cog_height
    trailer_mh += 3 * t.unsprung_per_axle * t.tyre_radius
    x_kp, d_axles = m.fifth_wheel_ahead_of_rear, np.asarray(t.axle_offsets)
    hand = quasi_static_combination(
        DECEL, tractor_mh, trailer_mh, g.wheelbase, x_kp, float(d_axles.mean())
    )
    couple = float(trailer_couple([DECEL], *_trailer_terms(p))[0])
    assert couple == pytest.approx(-DECEL * trailer_mh, rel=1e-12)
    # vertical equilibrium: what the trailer's axles lose, the tractor's gain
    assert abs(front + rear + group) < 2e-3 * hand.kingpin
    # the trailer's moments about the kingpin: its axles' load changes balance the couple
    # (within the tilt of its CoG above the kingpin as the body pitches, < 1 %)
    assert float(axles @ d_axles) == pytest.approx(-couple, rel=0.015)
    # the fifth wheel takes C / d, d to the group's centre; the compliances share the
    # change unequally across the group (the rearmost axle loses most), which moves its
    # centre by about 2 % towards the pure rotation about the kingpin
    assert -group == pytest.approx(hand.kingpin, rel=0.03)
    assert np.all(axles < 0) and np.all(np.diff(axles) < 0)
    # the tractor carries that kingpin load as any kingpin load, plus its own transfer
    own = -DECEL * tractor_mh / g.wheelbase
    share = x_kp / g.wheelbase
    assert front == pytest.approx(own - group * share, rel=5e-3)
    assert rear == pytest.approx(-own - group * (1 - share), rel=5e-3)
    assert front == pytest.approx(hand.front, rel=0.02)
    # both level controllers hold while braking
    assert not [pl for pl in d.meta["valve_pulses"] if 1.0 <= pl[0] <= 6.0]
    assert not [pl for pl in d.meta["trailer"]["valve_pulses"] if 1.0 <= pl[0] <= 6.0]


def _trailer_terms(p) -> tuple[float, float, float, float]:
    dv, t = derive(p), p.trailer
    return (
        dv.trailer.sprung_mass,
        dv.trailer.cog_height,
        len(t.axle_offsets) * t.unsprung_per_axle,
        t.tyre_radius,
    )


def test_constant_speed_is_unchanged_by_the_switch() -> None:
    # no acceleration, no load transfer: the combination with the switch on drives as off
    road = _Flat(8001)
    off = simulate(road, 15.0, "combination_40t", duration=1.0, start=15.0)
    p = preset("combination_40t").with_(longitudinal=Longitudinal(enabled=True))
    on = simulate(road, 15.0, p, duration=1.0, start=15.0)
    np.testing.assert_allclose(on.trailer_tyre_force, off.trailer_tyre_force, rtol=0, atol=1e-6)
    np.testing.assert_allclose(on.tyre_force, off.tyre_force, rtol=0, atol=1e-6)


def test_batch_equals_sequential_with_the_trailer_switches_on() -> None:
    from truckroad_sim.sim import Case, simulate_batch
    from truckroad_sim.vehicle.tyre import TyreFootprint

    p = preset("combination_40t").with_(
        longitudinal=Longitudinal(enabled=True), tyre_footprint=TyreFootprint(model="tandem")
    )
    rng = np.random.default_rng(5)
    road = _Flat(6001)
    road.left = np.cumsum(rng.normal(size=road.left.size)) * 1e-4
    road.right = np.cumsum(rng.normal(size=road.right.size)) * 1e-4
    kw = {"duration": 2.0, "start": 15.0, "charge_scale": 0.95}  # the trailer valve pulses
    cases = [Case(road, _braking(15.0, 0.5, 1.0), p, **kw), Case(road, 12.0, p, **kw)]
    batch = simulate_batch(cases, nthread=2)
    seq = [simulate(**c.kwargs(i)) for i, c in enumerate(cases)]
    for s, b in zip(seq, batch, strict=True):
        assert s.equals(b)  # every array bit for bit, the metadata too
        assert s.trailer_tyre_force is not None and s.meta["trailer"]["valve_pulses"]

"""Air supply in full drives: mass conservation through valve and reservoir, laden raising
slower than unladen, air and compressor energy reported per drive."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import preset
from truckroad_sim.vehicle.air import AirSupply, AirSystem, compressor_work


class _Flat:
    x0, dx = 0.0, 0.05

    def __init__(self) -> None:
        self.left = np.zeros(400)
        self.right = np.zeros(400)


def _standstill(name: str, air: bool, duration: float, **kw):
    supply = AirSupply(enabled=air, initial_pressure=10.6e5)
    p = preset(name)
    # a long hold-off after each pulse: the first pulse's effect settles undisturbed
    p = p.with_(air=supply, ecu=replace(p.ecu, hold_factor=12.0))
    return simulate(_Flat(), 0.0, p, duration=duration, charge_scale=0.9, **kw), p


def test_air_mass_is_conserved_through_valve_and_reservoir():
    # Raise from 10 % low charge, then lower to NL2: supply, exhaust and the compressor
    # (the draw takes the reservoir below cut-in) all act.
    d, p = _standstill("unladen", True, 25.0, level=[(0.0, "normal"), (15.0, "NL2")])
    air = d.meta["air"]
    sys0 = AirSystem(p.air, p.bellows.p_atm, p.bellows.volume)
    kg = sys0.kg_per_charge
    assert d.valve[-1] == 0.0  # valve closed: the last recorded charge is the final one
    bellows0, bellows1 = kg * d.charge[0].sum(), kg * d.charge[-1].sum()
    before = sys0.ledger.reservoir + bellows0
    after = air["reservoir_mass_kg"] + bellows1 + air["air_exhausted_kg"]
    after -= air["air_compressed_kg"]
    assert air["air_supplied_kg"] > 0 and air["air_exhausted_kg"] > 0
    assert air["air_compressed_kg"] > 0
    assert abs(after - before) < 1e-12  # kg, round-off
    assert bellows1 - bellows0 == pytest.approx(air["air_to_bellows_kg"], rel=1e-9)
    assert air["air_to_bellows_kg"] == pytest.approx(
        air["air_supplied_kg"] - air["air_exhausted_kg"], rel=1e-12
    )
    # compressor energy: delivered mass x specific work between the governor limits
    lo = float(compressor_work(p.air.cut_in * 0.99 + 101325.0, efficiency=0.6))
    hi = float(compressor_work(p.air.cut_out + 101325.0, efficiency=0.6))
    e = air["compressor_energy_MJ"] * 1e6
    assert lo * air["air_compressed_kg"] < e < hi * air["air_compressed_kg"]
    # the governor refilled the reservoir to cut-out and stopped there
    assert air["reservoir_pressure_end_Pa"] == pytest.approx(p.air.cut_out, rel=1e-12)


def _rise_rate(d) -> float:
    # Level gained by the first pulse once settled (2.5 s after it; the overdamped
    # unladen rear lags the charge by c / k ~ 0.4 s), over the pulse length.
    start, stop = d.meta["valve_pulses"][0][:2]
    i0, i1 = np.searchsorted(d.t, [start, stop + 2.5])
    return float((d.level[i1] - d.level[i0]) / (stop - start))


def test_laden_raises_slower_than_unladen():
    rates = {
        (name, air): _rise_rate(_standstill(name, air, 4.5)[0])
        for name in ("unladen", "laden_40t")
        for air in (False, True)
    }
    # Nominal valve (switch off): the same level rate whatever the load.
    assert rates[("unladen", False)] == pytest.approx(0.010, rel=0.1)
    assert rates[("laden_40t", False)] == pytest.approx(0.010, rel=0.1)
    # Orifice flow: the laden bellows at 7.4 bar needs ~4x the air per mm and gets subsonic
    # flow from a 10.6 bar reservoir.
    assert rates[("laden_40t", True)] < 0.3 * rates[("unladen", True)]
    assert 0.005 < rates[("unladen", True)] < 0.011

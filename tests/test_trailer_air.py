"""The semitrailer with the air supply: one reservoir for the tractor's and the trailer's
level valves, their flows in one time order (vehicle.air), in drives (sim.run)."""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import replace

import numpy as np
import pytest

from truckroad_sim.sim import Case, simulate, simulate_batch
from truckroad_sim.vehicle import preset
from truckroad_sim.vehicle.air import (
    GAS_CONSTANT_AIR,
    AirSupply,
    AirSystem,
    compressor_work,
    orifice_mass_flow,
)
from truckroad_sim.vehicle.model import derive

P_ATM = 101325.0
T = 293.15
DT = 1e-3
PER = 10  # ECU period 10 ms in steps of 1 ms


def _two_valves(**kw) -> AirSystem:
    air = AirSystem(AirSupply(enabled=True, **kw), P_ATM, 0.0108, 2, 0.01, DT)
    s = air.s
    air.add_valve("trailer", 0.020, 6, s.trailer_supply_area, s.trailer_exhaust_area)
    return air


#: (valve, start step, steps, raising, bellows gauge pressure [Pa]): overlapping pulses of
#: both valves, one starting off the ECU grid, raise and lower.
PULSES = [
    (0, 100, 1500, True, 7.0e5),
    (1, 605, 2000, True, 4.2e5),
    (1, 2900, 400, False, 4.3e5),
    (0, 3000, 300, False, 7.2e5),
    (0, 3100, 900, True, 7.1e5),
]


def _reference(supply: AirSupply, pulses: list[tuple], n_end: int) -> tuple[list, float]:
    """Time-ordered reference written out directly: all pulses known in advance, flows of
    every open valve from the reservoir pressure at the start of each segment (segments
    end at the ECU grid and at pulse edges), numpy orifice law and compressor work."""
    rt = GAS_CONSTANT_AIR * T
    kg = [P_ATM * 0.0108 / rt, P_ATM * 0.020 / rt]
    nb = [2, 6]
    area = [
        (supply.supply_area, supply.exhaust_area),
        (supply.trailer_supply_area, supply.trailer_exhaust_area),
    ]
    v_res = supply.reservoir_volume
    m = (supply.initial_pressure + P_ATM) * v_res / rt
    on = False
    rates = [np.zeros(n) for _, _, n, _, _ in pulses]
    edges = {0, n_end, *range(0, n_end, PER)}
    for _, s, n, _, _ in pulses:
        edges |= {s, s + n}
    edges = sorted(e for e in edges if e <= n_end)
    for k0, k1 in itertools.pairwise(edges):
        pr = m * rt / v_res
        for i, (v, s, n, up, pb) in enumerate(pulses):
            if not s <= k0 < s + n:
                continue
            if up:
                mdot = max(float(orifice_mass_flow(pr, pb + P_ATM, area[v][0], T)), 0.0)
                r = mdot / (kg[v] * nb[v])
            else:
                mdot = float(orifice_mass_flow(pb + P_ATM, P_ATM, area[v][1], T))
                r = -mdot / (kg[v] * nb[v])
            rates[i][k0 - s : k1 - s] = r
            m -= r * (k1 - k0) * DT * kg[v] * nb[v] if up else 0.0
        p = m * rt / v_res - P_ATM
        on = True if p < supply.cut_in else (False if p >= supply.cut_out else on)
        if on:
            room = max((supply.cut_out + P_ATM) * v_res / rt - m, 0.0)
            dm = min(supply.compressor_flow * (k1 - k0) * DT, room)
            m += dm
            on = dm == supply.compressor_flow * (k1 - k0) * DT
    return rates, m


def test_overlapping_valves_are_planned_in_time_order_whatever_the_opening_order():
    # Opened in time order (the driver) and in reverse (every opening re-plans the pulses
    # already planned past its start): the same rates and reservoir, to the bit, and the
    # time-ordered reference to round-off (the draw takes the reservoir below cut-in).
    n_end = 4200
    kw = {"initial_pressure": 10.8e5}
    runs = []
    for order in (PULSES, PULSES[::-1]):
        air = _two_valves(**kw)
        got = {pl: air.open(pl[0], pl[1], pl[2], pl[3], pl[4]) for pl in order}
        air.seek(n_end)
        runs.append(([got[pl] for pl in PULSES], air.ledger.reservoir, air.ledger.compressed))
    (r0, m0, c0), (r1, m1, c1) = runs
    for a, b in zip(r0, r1, strict=True):
        np.testing.assert_array_equal(a, b)
    assert (m0, c0) == (m1, c1) and c0 > 0
    ref, m_ref = _reference(_two_valves(**kw).s, PULSES, n_end)
    for a, b in zip(r0, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=0)
    assert m0 == pytest.approx(m_ref, rel=1e-12)
    # while both draw, each valve's rate falls with the shared reservoir's pressure (choked)
    tractor, trailer = r0[0], r0[1]
    assert tractor[600] < tractor[400] and trailer[100] > trailer[900]


def test_a_new_pulse_never_changes_rates_before_its_start_even_at_the_reservoir_cap():
    # A nearly empty reservoir (0.5 L at 4 bar, compressor off) feeding bellows at
    # 3.90-4.00 bar: the draw is capped so the reservoir never falls below the bellows.
    # A second valve opening off the ECU grid (dt 2 ms, period 5 steps) splits a segment
    # on the replay; the steps before its start are already rolled and must keep their
    # rates (the cap is per ECU period, not per segment).
    s = AirSupply(
        enabled=True,
        initial_pressure=4.0e5,
        compressor_flow=0.0,
        cut_in=1e5,
        cut_out=12.5e5,
        reservoir_volume=0.0005,
    )
    capped = 0
    for pb in np.linspace(3.90e5, 3.9999e5, 40):
        ref = AirSystem(s, 101325.0, 0.004, 2, 0.01, 0.002)
        ref.add_valve("trailer", 0.004, 6, s.trailer_supply_area, s.trailer_exhaust_area)
        alone = ref.open(0, 0, 200, True, pb).copy()
        nz = np.flatnonzero(alone)
        last = int(nz[-1]) if nz.size else 0
        capped += bool(nz.size and nz.size < 200)
        for start in range(max(1, last - 6), last + 6):
            a = AirSystem(s, 101325.0, 0.004, 2, 0.01, 0.002)
            tv = a.add_valve("trailer", 0.004, 6, s.trailer_supply_area, s.trailer_exhaust_area)
            rates = a.open(0, 0, 200, True, pb)
            before = rates.copy()
            a.open(tv, start, 50, True, pb)
            assert np.array_equal(before[:start], rates[:start]), (pb, start)
    assert capped > 0, "the test needs pulses that the reservoir cap ends early"


def test_air_mass_conserved_with_overlapping_pulses_of_both_valves():
    air = _two_valves(initial_pressure=10.6e5)
    m0 = air.ledger.reservoir
    rng = np.random.default_rng(11)
    bellows = [0.0, 0.0]
    starts = [0, 0]
    pulses = []
    for _ in range(60):
        v = int(rng.integers(0, 2))
        starts[v] += int(rng.integers(50, 4000))
        n = int(rng.integers(20, 3000))
        pulses.append((v, starts[v], n, bool(rng.integers(0, 2)), float(rng.uniform(0.5e5, 7e5))))
        starts[v] += n
    rates = [air.open(*pl) for pl in sorted(pulses, key=lambda pl: pl[1])]
    air.seek(max(starts) + 30_000)
    for pl, r in zip(sorted(pulses, key=lambda pl: pl[1]), rates, strict=True):
        v = air.valves[pl[0]]
        # what MuJoCo integrates: act += dt * rate per step, in each of the valve's bellows
        bellows[pl[0]] += v.n_bellows * v.kg_per_charge * float(np.sum(r * DT))
        assert np.all(r >= 0) if pl[3] else np.all(r <= 0)
    led = air.ledger
    total = led.reservoir + sum(bellows) + led.exhausted - led.compressed
    assert led.compressed > 0 and led.exhausted > 0 and air.valves[1].supplied > 0
    assert abs(total - m0) < 1e-12  # kg, round-off on ~0.4 kg
    for i in (0, 1):
        assert bellows[i] == pytest.approx(air.valves[i].to_bellows, rel=1e-11)
    rep = air.report()
    assert rep["tractor_air_supplied_kg"] + rep["trailer_air_supplied_kg"] == pytest.approx(
        rep["air_supplied_kg"], rel=1e-12
    )


def test_both_valves_drawing_lower_the_reservoir_more_than_one():
    # compressor off (above cut-in throughout): the drops add up; choked flow is
    # proportional to the reservoir pressure, so together each draws a little less
    drops = {}
    for name, pulses in (
        ("tractor", [(0, 0, 2000, True, 7.0e5)]),
        ("trailer", [(1, 0, 2000, True, 4.2e5)]),
        ("both", [(0, 0, 2000, True, 7.0e5), (1, 0, 2000, True, 4.2e5)]),
    ):
        air = _two_valves(initial_pressure=12.4e5)
        for pl in pulses:
            air.open(*pl)
        assert air.ledger.compressed == 0.0
        drops[name] = 12.4e5 - air.pressure
    assert drops["both"] > max(drops["tractor"], drops["trailer"])
    single = drops["tractor"] + drops["trailer"]
    assert drops["both"] < single and drops["both"] == pytest.approx(single, rel=0.02)


class _Flat:
    x0, dx = 0.0, 0.05

    def __init__(self) -> None:
        self.left = np.zeros(800)
        self.right = np.zeros(800)


def _standstill(name: str, duration: float, hold_factor: float = 2.0, **kw):
    p = preset(name)
    p = p.with_(
        air=AirSupply(enabled=True, initial_pressure=10.6e5),
        ecu=replace(p.ecu, hold_factor=hold_factor),
    )
    return simulate(_Flat(), 0.0, p, duration=duration, charge_scale=0.9, **kw), p


def test_combination_air_mass_conserved_through_both_valves_and_the_reservoir():
    # Both units start 10 % low: their first raising pulses overlap; then NL2 lowers
    # both (exhaust), and the draw brings the compressor on.
    d, p = _standstill("combination_40t", 8.0, level=[(0.0, "normal"), (4.5, "NL2")])
    air, tr = d.meta["air"], d.meta["trailer"]
    tp, pp = tr["valve_pulses"], d.meta["valve_pulses"]
    assert any(a[0] < b[1] and b[0] < a[1] for a in tp for b in pp)  # overlapping pulses
    assert max(pl[1] for pl in tp + pp) < d.t[-1]  # both valves closed at the end
    sys0 = AirSystem(p.air, p.bellows.p_atm, p.bellows.volume)
    kg_t = sys0.kg_per_charge
    kg_tr = p.trailer.bellows.p_atm * p.trailer.bellows.volume / (GAS_CONSTANT_AIR * T)
    nb_tr = 2 * len(p.trailer.axle_offsets)
    b0 = kg_t * d.charge[0].sum() + kg_tr * nb_tr * tr["charge_start"]
    b1 = kg_t * d.charge[-1].sum() + kg_tr * nb_tr * tr["charge_end"]
    before = sys0.ledger.reservoir + b0
    after = air["reservoir_mass_kg"] + b1 + air["air_exhausted_kg"] - air["air_compressed_kg"]
    assert air["trailer_air_supplied_kg"] > 0 and air["trailer_air_exhausted_kg"] > 0
    assert air["tractor_air_exhausted_kg"] > 0 and air["air_compressed_kg"] > 0
    assert abs(after - before) < 1e-12  # kg, round-off
    # what each valve's actuators integrated is what the air system booked for it
    assert kg_tr * nb_tr * (tr["charge_end"] - tr["charge_start"]) == pytest.approx(
        air["trailer_air_to_bellows_kg"], rel=1e-9
    )
    assert kg_t * (d.charge[-1].sum() - d.charge[0].sum()) == pytest.approx(
        air["tractor_air_to_bellows_kg"], rel=1e-9
    )
    # compressor energy: delivered mass x specific work between the lowest and cut-out
    lo = float(compressor_work(air["reservoir_pressure_min_Pa"] + P_ATM, efficiency=0.6))
    hi = float(compressor_work(p.air.cut_out + P_ATM, efficiency=0.6))
    e = air["compressor_energy_MJ"] * 1e6
    assert lo * air["air_compressed_kg"] < e < hi * air["air_compressed_kg"]


def test_laden_trailer_raises_slower_than_the_empty_one_by_the_orifice_law():
    # First trailer pulse of each, settled (long hold-off; the trailer's level sensor at
    # its middle axle barely sees the tractor's pulses: the body pivots about the group).
    # Orifice law: level rate = mdot(p_res, p_bellows) / (air per metre of rise); the
    # laden bellows (4.2 bar) needs 3.3x the air per mm of the empty one (0.6 bar), both
    # choked from a 10.6 bar reservoir.
    meas, pred = {}, {}
    for name, dur in (("empty_trailer", 4.9), ("combination_40t", 5.2)):
        d, p = _standstill(name, dur, hold_factor=12.0)
        tr = d.meta["trailer"]
        start, stop = tr["valve_pulses"][0][:2]
        assert stop + 2.0 < dur and len(tr["valve_pulses"]) == 1
        meas[name] = (tr["level_end"] - tr["level_start"]) / (stop - start)
        td = derive(p).trailer
        b = p.trailer.bellows
        kg = b.p_atm * b.volume / (GAS_CONSTANT_AIR * T) * 2 * len(p.trailer.axle_offsets)
        dact_dz = td.charge_rate_raise / p.trailer.valve.raise_rate  # charge per metre
        mdot = float(
            orifice_mass_flow(
                10.6e5 + P_ATM, td.bellows_pressure + P_ATM, p.air.trailer_supply_area
            )
        )
        pred[name] = mdot / (kg * dact_dz)
    # the reservoir falls ~3 % during the pulse (both valves draw) and the level lags
    assert meas["empty_trailer"] == pytest.approx(pred["empty_trailer"], rel=0.08)
    ratio = meas["combination_40t"] / meas["empty_trailer"]
    assert ratio == pytest.approx(pred["combination_40t"] / pred["empty_trailer"], rel=0.05)
    assert ratio < 0.35


class _Road:
    def __init__(self, n: int, dx: float, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.x0, self.dx = 0.0, dx
        # smooth random road (a few mm): valve pulses from the rough ride and the low start
        kern = np.hanning(41) / np.hanning(41).sum()
        self.left = np.convolve(rng.normal(0, 0.01, n), kern, "same")
        self.right = np.convolve(rng.normal(0, 0.01, n), kern, "same")


def test_batch_equals_sequential_with_trailer_and_air():
    road = _Road(8001, 0.01, seed=5)
    kw = {"duration": 3.0, "charge_scale": 0.9}
    air = AirSupply(enabled=True, initial_pressure=10.6e5)
    cases = [
        Case(road, 8.0, preset(name).with_(air=air), **kw)
        for name in ("empty_trailer", "combination_40t")
    ]
    batch = simulate_batch(cases, nthread=2)
    seq = [simulate(road, c.speed, c.vehicle, **kw) for c in cases]
    for s, b in zip(seq, batch, strict=True):
        np.testing.assert_array_equal(s.extension, b.extension)
        np.testing.assert_array_equal(s.charge, b.charge)
        np.testing.assert_array_equal(s.trailer_tyre_force, b.trailer_tyre_force)
        assert s.meta["air"] == b.meta["air"] and s.meta["trailer"] == b.meta["trailer"]
        assert s.meta["air"]["trailer_air_supplied_kg"] > 0


def test_trailer_presets_keep_the_air_switch_off():
    # as the tractor presets: every realism switch off by default
    for name in ("empty_trailer", "combination_40t", "unladen", "laden_40t", "thesis"):
        assert not preset(name).air.enabled


def _drive_columns(d) -> int:
    """Columns of the Drive's per-record arrays, counted from the Drive itself."""
    n = d.t.size
    cols = 0
    for f in dataclasses.fields(d):
        v = getattr(d, f.name)
        if isinstance(v, np.ndarray) and v.shape[:1] == (n,):
            cols += int(np.prod(v.shape[1:]))
    return cols


def test_drive_memory_estimate_follows_the_model(monkeypatch):
    from truckroad_sim.limits import (
        DRIVE_COLUMNS,
        MEMORY_ENV,
        STEP_COLUMNS,
        ResourceLimitError,
        drive_bytes,
    )
    from truckroad_sim.sim.run import record_columns, step_columns
    from truckroad_sim.sim.truck import truck_model

    d_t = simulate(_Flat(), 0.0, "unladen", duration=0.05, ecu=False)
    d_tr = simulate(_Flat(), 0.0, "combination_40t", duration=0.05, ecu=False)
    # the tractor's constants are its model's; the trailer adds a tyre force per tyre (a
    # Drive channel) and a wheel height per tyre (held while the drive runs)
    assert record_columns(preset("unladen")) == _drive_columns(d_t) == DRIVE_COLUMNS
    n_tyres = d_tr.trailer_tyre_force.shape[1]
    assert record_columns(preset("combination_40t")) == _drive_columns(d_tr) + n_tyres == 74
    tm_t, tm_tr = truck_model("unladen"), truck_model("combination_40t")
    assert step_columns(tm_t) == STEP_COLUMNS
    assert step_columns(tm_tr) > 2 * STEP_COLUMNS  # 2 x 99 states, 82 sensors, 2 x 158 actuators
    n, chunk = 500_000, 10_000
    tractor = drive_bytes(n, 1, chunk, record_columns(preset("unladen")), step_columns(tm_t))
    trailer = drive_bytes(n, 1, chunk, 74, step_columns(tm_tr))
    assert tractor == drive_bytes(n, 1, chunk)
    assert trailer > tractor
    # the drive guard uses it: a limit between the two estimates refuses only the trailer
    kw = {"duration": 2.0, "ecu": False, "chunk_duration": 1.0}
    n2, c2 = round(2.0 / tm_t.model.opt.timestep), round(1.0 / tm_t.model.opt.timestep)
    lo = drive_bytes(n2, 1, c2, DRIVE_COLUMNS, step_columns(tm_t))
    hi = drive_bytes(n2, 1, c2, 74, step_columns(tm_tr))
    monkeypatch.setenv(MEMORY_ENV, str((lo + hi) / 2e9))
    simulate(_Flat(), 0.0, tm_t, **kw)
    with pytest.raises(ResourceLimitError, match="needs about"):
        simulate(_Flat(), 0.0, tm_tr, **kw)

"""Scenario TOML ``[vehicle.realism]``: the issue-11 realism switches, mapped strictly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.config import ConfigError
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.scenario import load_scenario
from truckroad_sim.sim import simulate
from truckroad_sim.validation.case import vehicle_params
from truckroad_sim.vehicle import preset
from truckroad_sim.vehicle.tyre import HEAVY_TRUCK_TYRE_DAMPING

HEAD = """name = "realism"
seed = 3

[road]
dx = 0.05

[[road.segments]]
length = 200.0
iso_class = "C"

[vehicle]
preset = "laden_40t"
"""


def _write(tmp_path: Path, body: str) -> Path:
    p = tmp_path / "case.toml"
    p.write_text(HEAD + body, encoding="utf-8")
    return p


def test_no_table_keeps_the_preset(tmp_path) -> None:
    sc = load_scenario(_write(tmp_path, ""))
    assert sc.vehicle.realism is None
    assert vehicle_params(sc) == preset("laden_40t")


def test_every_switch_maps_onto_vehicle_params(tmp_path) -> None:
    body = """
[vehicle.realism]
tyre_footprint = "tandem"
tyre_damping = true
air_supply = true
longitudinal = true
roll_axis = false
anti_roll_bars = false
payload_inertia = false
ecu_hold_by_mode = true
"""
    p = vehicle_params(load_scenario(_write(tmp_path, body)))
    base = preset("laden_40t")
    assert p.tyre_footprint.model == "tandem"
    assert p.tyre_front.damping == HEAVY_TRUCK_TYRE_DAMPING["front"]
    assert p.tyre_rear.damping == HEAVY_TRUCK_TYRE_DAMPING["rear"]
    assert p.tyre_rear.stiffness == base.tyre_rear.stiffness
    assert p.air.enabled and p.longitudinal.enabled
    assert not p.roll.roll_axis and not p.roll.anti_roll_bars
    assert not p.masses.payload_inertia
    assert p.ecu.hold_by_mode and not base.ecu.hold_by_mode
    assert p.ecu == base.ecu.__class__(hold_by_mode=True)  # nothing else of the ECU moved
    # Only the switches moved: everything else is the preset's.
    assert p.masses.kingpin_load == base.masses.kingpin_load
    assert p.damper_rear == base.damper_rear
    # Unset switches stay the preset's; a partial table changes only what it names.
    q = vehicle_params(load_scenario(_write(tmp_path, "[vehicle.realism]\nair_supply = true\n")))
    assert q == base.with_(air=base.air.__class__(enabled=True))


def test_switches_reach_the_drive(tmp_path) -> None:
    """End to end: the air report exists only with the air supply on, and tyre damping
    changes the tyre force on the same road (2 s on class C at 22 m/s)."""
    on = "[vehicle.realism]\nair_supply = true\ntyre_damping = true\n"
    sc_on = load_scenario(_write(tmp_path, on))
    sc_off = load_scenario(_write(tmp_path, ""))
    road = generate(RoadSpec.iso("C", 100.0), 3)
    d_on = simulate(road, 22.0, vehicle_params(sc_on), duration=2.0, record_every=10)
    d_off = simulate(road, 22.0, vehicle_params(sc_off), duration=2.0, record_every=10)
    assert "air" in d_on.meta and "air" not in d_off.meta
    assert d_on.meta["vehicle"]["tyre_rear"]["damping"] == HEAVY_TRUCK_TYRE_DAMPING["rear"]
    f_on, f_off = d_on.tyre_force[:, 2], d_off.tyre_force[:, 2]
    # same static load, different dynamics
    assert abs(f_on.mean() / f_off.mean() - 1) < 0.02
    assert not np.allclose(f_on, f_off, rtol=1e-3)


@pytest.mark.parametrize(
    ("body", "match"),
    [
        (
            '[vehicle.realism]\ntyre_fotprint = "tandem"\n',
            r"vehicle\.realism\.tyre_fotprint.*unknown key",
        ),
        (
            '[vehicle.realism]\ntyre_footprint = "radial"\n',
            r"vehicle\.realism\.tyre_footprint.*radial.*tandem",
        ),
        ("[vehicle.realism]\nair_supply = 1\n", r"vehicle\.realism\.air_supply.*true or false"),
        # unit mistakes: km/h for m/s, mm for m, and a level the ECU does not know
        ("[drive]\nspeed = 79.0\n", r"key 'drive': speed 79.0 m/s is above 60 m/s: give m/s"),
        (
            "[drive]\nspeed_profile = [[0.0, 20.0], [10.0, 90.0]]\nduration = 10.0\n",
            r"key 'drive': speed 90.0 m/s is above 60",
        ),
        ('[drive]\nlevel = "NL7"\n', r"key 'drive': unknown level 'NL7': use normal, NL2, NL3"),
        (
            '[[road.events]]\nkind = "pothole"\nposition = 50.0\nlength = 1.0\ndepth = 40.0\n',
            r"key 'road.events\[0\]': pothole depth 40.0 m is above 0.5 m: give metres",
        ),
    ],
)
def test_bad_keys_and_values_name_file_and_key(tmp_path, body, match) -> None:
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError, match=match) as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)


def test_realism_must_be_a_table(tmp_path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text(HEAD + "realism = true\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"realism") as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)


def test_footprint_given_twice_is_an_error(tmp_path) -> None:
    body = 'tyre_footprint = "rigid"\n\n[vehicle.realism]\ntyre_footprint = "tandem"\n'
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError, match=r"tyre_footprint is given twice") as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)


def test_trailer_switch(tmp_path) -> None:
    """trailer = true adds the (empty) semitrailer to the solo tractor, false drops it from
    a combination; with the laden tractor's kingpin point mass it is an error."""
    solo = HEAD.replace('preset = "laden_40t"', 'preset = "unladen"')
    p = tmp_path / "solo.toml"
    p.write_text(solo + "[vehicle.realism]\ntrailer = true\n", encoding="utf-8")
    assert vehicle_params(load_scenario(p)).trailer == preset("empty_trailer").trailer
    comb = HEAD.replace('preset = "laden_40t"', 'preset = "combination_40t"')
    p.write_text(comb + "[vehicle.realism]\ntrailer = false\n", encoding="utf-8")
    q = vehicle_params(load_scenario(p))
    assert not q.trailer.enabled and q.masses.kingpin_load == 0
    bad = _write(tmp_path, "[vehicle.realism]\ntrailer = true\n")
    with pytest.raises(ConfigError, match=r"combination_40t") as exc:
        load_scenario(bad)
    assert str(bad) in str(exc.value)


def test_masses_table_sets_the_loads_and_the_truck_carries_them(tmp_path) -> None:
    """A load sweep from TOML: ``[vehicle.masses]`` replaces the preset's loads, and the
    statics carry them (the tyre forces sum to m g: a physical identity)."""
    from truckroad_sim.vehicle.statics import derive

    body = "[vehicle.masses]\nkingpin_load = 9000.0\nrear_axle_load = 2800.0\n"
    sc = load_scenario(_write(tmp_path, body))
    p = vehicle_params(sc)
    base = preset("laden_40t").masses
    assert (p.masses.kingpin_load, p.masses.rear_axle_load) == (9000.0, 2800.0)
    assert p.masses.front_axle_load == base.front_axle_load  # unset keys keep the preset's
    total = p.masses.front_axle_load + 2800.0 + 9000.0  # [kg]
    assert sum(derive(p).axle_loads) == pytest.approx(total, rel=1e-12)
    # a lighter kingpin load lowers the rear bellows' static pressure
    empty = _write(tmp_path, "[vehicle.masses]\nkingpin_load = 0.0\n")
    light = vehicle_params(load_scenario(empty))
    assert derive(light).bellows_pressure < derive(p).bellows_pressure


@pytest.mark.parametrize(
    ("body", "match"),
    [
        ("[vehicle.masses]\nkingpin = 9000.0\n", r"vehicle\.masses\.kingpin.*unknown key"),
        ("[vehicle.masses]\nrear_axle_load = -1.0\n", r"key 'vehicle'.*rear_axle_load = -1"),
        # 30 t on the rear axle needs more bellows charge than the model's range
        ("[vehicle.masses]\nrear_axle_load = 30000.0\n", r"key 'vehicle'.*charge"),
    ],
)
def test_bad_masses_name_file_and_key(tmp_path, body, match) -> None:
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError, match=match) as exc:
        load_scenario(p)
    assert str(p) in str(exc.value)

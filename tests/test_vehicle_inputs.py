"""Vehicle parameters a researcher might try that the presets never do.

Non-physical values must be refused with a one-line error naming the field, the value and
a hint, at construction of the dataclass or at ``build_model`` (before MuJoCo compiles or a
NaN appears); unusual but physical ones must build a truck at rest whose statics and modes
follow the hand calculation.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from truckroad_sim.config import ConfigError
from truckroad_sim.constants import GRAVITY
from truckroad_sim.vehicle import VehicleParams, build_model, derive, preset
from truckroad_sim.vehicle.air import AirSupply
from truckroad_sim.vehicle.bellows import fit_bellows
from truckroad_sim.vehicle.longitudinal import Longitudinal
from truckroad_sim.vehicle.modes import ride_modes
from truckroad_sim.vehicle.params import Damper
from truckroad_sim.vehicle.statics import CHARGE_RANGE

U = preset("unladen")
C = preset("combination_40t")
NAN, INF = float("nan"), float("inf")


def _sub(obj, **changes):
    return replace(obj, **changes)


#: (builder of the bad nested object, regex the message must match)
BAD = {
    "rear_axle_load 0": (
        lambda: _sub(U.masses, rear_axle_load=0.0),
        r"Masses\.rear_axle_load = 0\.0 kg",
    ),
    "unsprung negative": (lambda: _sub(U.masses, unsprung_rear=-100.0), r"Masses\.unsprung_rear"),
    "front load NaN": (lambda: _sub(U.masses, front_axle_load=NAN), r"front_axle_load = nan"),
    "rear load inf": (lambda: _sub(U.masses, rear_axle_load=INF), r"rear_axle_load = inf"),
    "kingpin negative": (lambda: _sub(U.masses, kingpin_load=-500.0), r"kingpin_load = -500"),
    "pitch inertia": (lambda: _sub(U.masses, pitch_inertia=-1.0), r"pitch_inertia = -1\.0 kg m\^2"),
    "dynamic index": (lambda: _sub(U.masses, dynamic_index=-1.0), r"dynamic_index = -1\.0"),
    "tyre stiffness": (lambda: _sub(U.tyre_rear, stiffness=0.0), r"Tyre\.stiffness = 0\.0 N/m"),
    "tyre damping": (lambda: _sub(U.tyre_rear, damping=-1e3), r"Tyre\.damping = -1000"),
    "leaf rate NaN": (lambda: _sub(U.leaf_front, rate=NAN), r"LeafSpring\.rate = nan"),
    "damper negative": (lambda: _sub(U.damper_rear, rebound=-1e3), r"Damper\.rebound"),
    "knee velocity": (lambda: _sub(U.damper_rear, knee_velocity=0.0), r"knee_velocity = 0\.0"),
    "knee ratio": (lambda: _sub(U.damper_rear, knee_slope_ratio=1.5), r"knee_slope_ratio"),
    "bellows volume": (lambda: _sub(U.bellows, volume=0.0), r"Bellows\.volume = 0\.0 m\^3"),
    "bellows area": (lambda: _sub(U.bellows, area=-0.04), r"Bellows\.area = -0\.04"),
    "p_atm": (lambda: _sub(U.bellows, p_atm=0.0), r"Bellows\.p_atm"),
    "lever ratio": (lambda: _sub(U.bellows, lever_ratio=0.0), r"lever_ratio = 0\.0"),
    "n pieces": (lambda: _sub(U.bellows, n_pieces=0), r"n_pieces = 0"),
    "polytropic": (lambda: _sub(U.bellows, polytropic_exponent=0.0), r"polytropic_exponent"),
    "fit range": (lambda: _sub(U.bellows, fit_range=(0.1, -0.1)), r"fit_range"),
    "tyre radius": (lambda: _sub(U.geometry, tyre_radius_rear=0.0), r"tyre_radius_rear = 0\.0 m"),
    "wheelbase": (lambda: _sub(U.geometry, wheelbase=-3.0), r"Geometry\.wheelbase = -3\.0 m"),
    "track": (lambda: _sub(U.geometry, track_front=0.0), r"track_front = 0\.0 m"),
    "bump-stop gap": (lambda: _sub(U.bumpstop_rear, gap=-0.01), r"BumpStop\.gap = -0\.01 m"),
    "rebound limit": (lambda: _sub(U.bumpstop_rear, rebound_limit=-0.01), r"rebound_limit"),
    "stop rates": (lambda: _sub(U.bumpstop_rear, rates=(-1e6, 3e6, 8e6)), r"BumpStop\.rates"),
    "stop onsets": (lambda: _sub(U.bumpstop_rear, onsets=(0.0, 0.01)), r"one rate per onset"),
    "level limits": (
        lambda: _sub(U.ecu, lower_limit=0.05, upper_limit=-0.05),
        r"Ecu\.lower_limit = 0\.05 m: must be below upper_limit",
    ),
    "ECU period": (lambda: _sub(U.ecu, period=0.0), r"Ecu\.period = 0\.0 s"),
    # clipped by the ECU to its upper limit (0.09 m), silently
    "NL3 above the limit": (
        lambda: _sub(U.ecu, nl3=0.12),
        r"Ecu\.nl3 = 0\.12 m: must be in \[-0\.07, 0\.09\]; a level preset",
    ),
    "NL2 below the limit": (lambda: _sub(U.ecu, nl2=-0.08), r"Ecu\.nl2 = -0\.08 m"),
    "valve rate": (lambda: _sub(U.valve, raise_rate=0.0), r"Valve\.raise_rate"),
    "payload": (lambda: _sub(C.trailer, payload=-1000.0), r"Trailer\.payload = -1000"),
    "trailer axles": (lambda: _sub(C.trailer, axle_offsets=()), r"Trailer\.axle_offsets"),
    "trailer tare": (lambda: _sub(C.trailer, tare_sprung=0.0), r"Trailer\.tare_sprung"),
    "compressor NaN": (lambda: AirSupply(compressor_flow=NAN), r"compressor_flow = nan"),
    "initial pressure": (lambda: AirSupply(initial_pressure=-1.0), r"initial_pressure = -1\.0"),
    "hold_after NaN": (lambda: Longitudinal(hold_after=NAN), r"hold_after = nan"),
}


@pytest.mark.parametrize("case", BAD)
def test_a_non_physical_value_is_refused_at_construction(case: str) -> None:
    """Every one of these once built a model, crashed inside scipy/MuJoCo or ran to NaN."""
    make, match = BAD[case]
    with pytest.raises(ValueError, match=match) as exc:
        make()
    assert "\n" not in str(exc.value)  # one line


def test_the_field_path_is_named_from_a_plain_dict() -> None:
    data = U.to_dict()
    data["masses"]["rear_axle_load"] = -1.0
    with pytest.raises(ConfigError, match=r"key 'masses': Masses\.rear_axle_load = -1\.0 kg"):
        VehicleParams.from_dict(data)


def test_a_small_bellows_volume_emptied_inside_the_fit_range_is_named() -> None:
    """V0 = 3 L with A0 = 455 cm^2 is empty after 66 mm of compression; the fit range goes
    to -150 mm: V = 0.003 - 0.0455 x 0.15 - 0.01 x 0.15^2 = -0.00405 m^3 (the fit once died
    in LAPACK with 'SVD did not converge')."""
    with pytest.raises(ValueError, match=r"Bellows\.volume = 0\.003 m\^3: .* -0\.00405 m\^3"):
        _sub(U.bellows, volume=0.003)


def test_a_rear_load_beyond_the_charge_range_is_refused() -> None:
    """A 30 t rear axle: corner load (30000 - 1200) g / 2, bellows force / 1.5, gauge
    pressure / 0.0455 m^2 = 20.7 bar, above the MJCF's 20 atm charge limit: MuJoCo clamped the
    charge and the truck sank 9 mm in 3 s from its 'static' keyframe."""
    p = _sub(U, masses=_sub(U.masses, rear_axle_load=30000.0))
    gauge = (30000.0 - 1200.0) * GRAVITY / 2 / 1.5 / 0.0455
    assert gauge + 101325.0 > CHARGE_RANGE[1] * 101325.0
    with pytest.raises(
        ValueError, match=rf"bellows: static charge .* \(gauge pressure {gauge / 1e5:.3g} bar\)"
    ):
        build_model(p)


@pytest.mark.parametrize("rear", [2000.0, 20000.0])
def test_a_light_or_heavy_rear_axle_builds_a_truck_at_rest(rear: float) -> None:
    """Inside the range the keyframe is an equilibrium and stays one: after 1 s the level is
    still at design height (the charge is not clamped)."""
    tm = build_model(_sub(U, masses=_sub(U.masses, rear_axle_load=rear)))
    m = tm.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
    mujoco.mj_forward(m, d)
    assert np.abs(d.qacc).max() < 1e-8
    mujoco.mj_step(m, d, nstep=500)
    assert abs(d.sensordata[tm.sensor["level_rear_left"]][0]) < 1e-6
    assert d.sensordata[tm.sensor["bumpstop_force_rear_left"]][0] == 0.0


def test_a_front_on_its_rebound_stop_is_refused() -> None:
    """Front axle 1000 kg (350 kg sprung): corner load 350 g / 2 = 1716 N against the design
    force 21330 N of a 150 kN/m leaf: sag +131 mm, past the 100 mm rebound limit."""
    p = _sub(
        U,
        masses=_sub(U.masses, front_axle_load=1000.0),
        leaf_front=_sub(U.leaf_front, rate=150e3),
    )
    sag = (U.leaf_front.design_force - 350.0 * GRAVITY / 2) / 150e3
    assert sag > U.bumpstop_front.rebound_limit
    with pytest.raises(ValueError, match=rf"sag {sag * 1e3:.0f} mm reaches the rebound stop"):
        derive(p)


def test_a_sprung_com_outside_the_axles_is_named() -> None:
    """10 t on a fifth wheel 10 m ahead of the rear axle (wheelbase 3.7 m): the rear spring
    would pull; the message names the fifth-wheel position, not a front bump stop."""
    p = _sub(U, masses=_sub(U.masses, kingpin_load=10000.0, fifth_wheel_ahead_of_rear=10.0))
    with pytest.raises(ValueError, match=r"between the axles .*fifth_wheel_ahead_of_rear = 10\.0"):
        derive(p)


def test_a_trailer_resting_on_its_bump_stops_is_refused() -> None:
    """The laden trailer sits 3.6 mm below design height (the tractor's static pitch lowers
    the kingpin); a 2 mm bump-stop gap puts it on the stops at rest."""
    ext = derive(C).trailer.extension
    assert -0.004 < ext < -0.002
    p = _sub(C, trailer=_sub(C.trailer, bumpstop=_sub(C.trailer.bumpstop, gap=0.002)))
    with pytest.raises(ValueError, match=r"trailer static extension -4 mm .*trailer\.bumpstop"):
        derive(p)


def test_a_trailer_cog_outside_the_axles_names_the_fields() -> None:
    p = _sub(C, trailer=_sub(C.trailer, payload_cog_behind_kingpin=20.0))
    with pytest.raises(ValueError, match=r"trailer\.payload_cog_behind_kingpin = 20\.0 m"):
        derive(p)


def test_compression_above_rebound_warns_but_builds() -> None:
    """Unusual (swapped arguments?) but physical: a warning, not an error."""
    with pytest.warns(UserWarning, match=r"compression 60000\.0 Ns/m > rebound 45000\.0"):
        Damper(rebound=45e3, compression=60e3)
    Damper(rebound=30e3, compression=30e3)  # symmetric, the thesis damper: silent


@pytest.mark.parametrize(
    "change",
    [
        {"rear_axle_load": 2000.0},
        {"rear_axle_load": 20000.0},
        {"front_axle_load": 7000.0, "kingpin_load": 6000.0},
    ],
)
def test_static_loads_sum_to_the_mass_of_a_modified_tractor(change: dict) -> None:
    """Physical identity: the tyre forces carry every kilogram (m g = sum of tyre forces)."""
    p = _sub(U, masses=_sub(U.masses, **change))
    m = p.masses
    total = m.front_axle_load + m.rear_axle_load + m.kingpin_load
    assert sum(derive(p).axle_loads) == pytest.approx(total, rel=1e-12)


@pytest.mark.parametrize("payload", [0.0, 5000.0, 30000.0])
def test_static_loads_sum_to_the_mass_of_a_modified_combination(payload: float) -> None:
    p = _sub(C, trailer=_sub(C.trailer, payload=payload))
    dv, m, t = derive(p), p.masses, p.trailer
    total = m.front_axle_load + m.rear_axle_load + t.tare_sprung + 3 * t.unsprung_per_axle
    total += payload
    assert sum(dv.axle_loads) + dv.trailer.axle_loads.sum() == pytest.approx(total, rel=1e-12)


def test_modes_of_a_reloaded_thesis_truck_follow_the_quarter_car() -> None:
    """Dynamic index 1 decouples the rear: with an 11 t rear axle the rear corner is the
    2-DOF quarter car of its own statics (sprung corner mass, wheel rate at the wheel, tyre):
    undamped eigenfrequencies of M^-1 K, body and wheel hop within 0.5 %."""
    t = preset("thesis")
    tm = build_model(_sub(t, masses=_sub(t.masses, rear_axle_load=11000.0)))
    dv = tm.derived
    ms, mu = dv.spring_force_rear / GRAVITY, t.masses.unsprung_rear / 2
    ks, kt = dv.wheel_rate_rear, t.tyre_rear.stiffness
    k = np.array([[ks, -ks], [-ks, ks + kt]])
    w2 = np.sort(np.linalg.eigvals(np.diag([1 / ms, 1 / mu]) @ k).real)
    body, hop = np.sqrt(w2) / (2 * math.pi)
    modes = ride_modes(tm)
    assert modes["bounce"].frequency == pytest.approx(body, rel=5e-3)
    assert modes["hop_rear"].frequency == pytest.approx(hop, rel=5e-3)


def test_the_bellows_fit_keeps_the_design_height_rate_when_a_knot_hits_the_range_end() -> None:
    """Oracle: the linearised polytropic law K = n p_abs A0^2 / V0 - p_gauge a1. With
    V0 = 10.8 L the knot optimiser put a knot on the end of the fit range, whose piece is
    collinear with the affine part; its gain was 2e13 and the rate at design height 1.8 %
    off (noise of the cancelling terms). Both must stay sane."""
    b = _sub(U.bellows, volume=0.0108)
    fit = fit_bellows(
        b.area, b.area_slope, b.volume, b.polytropic_exponent, b.p_atm, b.n_pieces, b.fit_range
    )
    scale = b.p_atm * b.area  # C_ref f(0): the force per unit charge at design height [N]
    assert max(abs(g) for g in fit.piece_gain) < 1e3 * scale  # no cancelling giants [N/m]
    dv = derive(_sub(U, bellows=b))
    pg = dv.bellows_force / b.area
    k = b.polytropic_exponent * (pg + b.p_atm) * b.area**2 / b.volume - pg * b.area_slope
    assert dv.bellows_rate == pytest.approx(k, rel=2e-4)


def test_changing_a_parameter_gives_new_statics_and_equal_params_the_same() -> None:
    """No stale cache: the bellows fit is cached by hardware values, so A, B, A again give
    A's rate back exactly, and B's differs as the closed form says (K ~ 1 / V0 here)."""
    a = _sub(U, bellows=_sub(U.bellows, volume=0.012))
    b = _sub(U, bellows=_sub(U.bellows, volume=0.030))
    ka, kb, ka2 = derive(a).bellows_rate, derive(b).bellows_rate, derive(a).bellows_rate
    assert ka2 == ka
    pg = derive(a).bellows_force / U.bellows.area
    n, area, p_atm, a1 = 1.38, U.bellows.area, U.bellows.p_atm, U.bellows.area_slope
    for v, k in ((0.012, ka), (0.030, kb)):
        assert k == pytest.approx(n * (pg + p_atm) * area**2 / v - pg * a1, rel=2e-4)
    assert build_model(a).params == a and build_model(a).derived.bellows_rate == ka

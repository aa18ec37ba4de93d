"""Varying speed (issue 12): Method 1 in the distance domain, compensated Method 2 by blocks.

The oracle is the linear quarter-car driven open loop over a generated road with a
piecewise-linear speed profile (:func:`simulate_level`), so the only error left is
the estimator's own. Measured on 8 seeds of 2 km class C at 20 Hz, accelerating at
0.17 m/s^2 from 6 m/s (27 m/s at the road's end): the distance domain has bias
+0.02 dB and spread 0.27 dB (largest 0.45 dB), the time domain at the mean speed
-0.53 dB and 0.42 dB. Stop-and-go (22 m/s, stop, 25 m/s): -0.06 +/- 0.39 dB against
-1.44 +/- 0.26 dB.
"""

import math

import numpy as np
import pytest

from truckroad_sim.estimator import (
    Method1Config,
    QuarterCar,
    method1_signal,
    method2_compensated,
    method2_compensated_varying,
    simulate_level,
)
from truckroad_sim.road import RoadSpec, classify, generate
from truckroad_sim.scenario import DriveScenario, Scenario, SensorScenario
from truckroad_sim.validation.case import run_case
from truckroad_sim.validation.sweep import Case

ACCEL = (np.array([0.0, 140.0]), np.array([6.0, 30.0]))
STOP_GO = (np.array([0, 30, 36, 46, 90, 300.0]), np.array([22, 22, 0, 0, 25, 25.0]))


def _err_db(road, sig, result):
    truth = classify(
        road.slice(0, sig.length), fit_range=result.fit_range, fit_bands=result.fit_bands
    )
    return 10 * math.log10(result.gd_n0 / truth.gd_n0), truth.iso_class


@pytest.fixture(scope="module")
def accelerating():
    out = []
    for seed in range(8):
        road = generate(RoadSpec.iso("C", 2000.0), seed)
        out.append((road, simulate_level(road, ACCEL, 20.0)))
    return out


def test_distance_domain_recovers_the_class_on_an_accelerating_drive(accelerating):
    errs = []
    for road, sig in accelerating:
        assert sig.speed.min() < 7 and sig.speed.max() > 26  # 6 m/s up to ~27 at the road end
        r = method1_signal(sig, QuarterCar())  # domain="auto" picks the distance domain
        assert r.valid and "distance-domain" in r.warnings[0]
        err, true_class = _err_db(road, sig, r)
        assert r.iso_class == true_class
        errs.append(err)
    # stated tolerance: every seed within 1 dB, the mean within 0.3 dB
    assert np.max(np.abs(errs)) < 1.0
    assert abs(np.mean(errs)) < 0.3


def test_time_domain_refuses_a_varying_speed_and_says_why(accelerating):
    _road, sig = accelerating[0]
    r = method1_signal(sig, QuarterCar(), Method1Config(domain="time"))
    assert not r.valid
    assert any("time-domain Method 1 assumes constant speed" in e for e in r.errors)


def test_distance_domain_equals_time_domain_at_constant_speed():
    road = generate(RoadSpec.iso("B", 1500.0), 4)
    sig = simulate_level(road, 20.0, 50.0)
    t = method1_signal(sig, QuarterCar(), Method1Config(domain="time"))
    d = method1_signal(sig, QuarterCar(), Method1Config(domain="distance"))
    # same grid, same segments, same gain: equal to rounding of the resampling
    assert 10 * math.log10(d.gd_n0 / t.gd_n0) == pytest.approx(0.0, abs=0.01)
    assert d.iso_class == t.iso_class


def test_distance_domain_through_a_stop():
    errs = []
    for seed in range(4):
        road = generate(RoadSpec.iso("D", 2000.0), seed)
        sig = simulate_level(road, STOP_GO, 20.0)
        assert np.count_nonzero(sig.speed == 0) > 0  # it stands still for a while
        r = method1_signal(sig, QuarterCar())
        err, true_class = _err_db(road, sig, r)
        assert r.iso_class == true_class
        errs.append(err)
    assert np.max(np.abs(errs)) < 1.0


def test_compensated_method2_on_varying_speed(accelerating):
    errs = []
    for road, sig in accelerating[:4]:
        r = method2_compensated_varying(sig.level, sig.fs, sig.speed, QuarterCar())
        truth = classify(road.slice(0, sig.length), fit_range=r.band_n, fit_bands="third")
        errs.append(10 * math.log10(r.gd_n0 / truth.gd_n0))
    # blocks of 400 m hold few cycles of 0.02 cycles/m: mean within 1 dB of the truth
    assert abs(np.mean(errs)) < 1.0
    # at constant speed the block version agrees with one zero-phase call
    road = generate(RoadSpec.iso("C", 2000.0), 9)
    sig = simulate_level(road, 20.0, 20.0)
    one = method2_compensated(sig.level, sig.fs, 20.0, QuarterCar(), realisable=False)
    blocks = method2_compensated_varying(sig.level, sig.fs, sig.speed, QuarterCar())
    assert 10 * math.log10(blocks.gd_n0 / one.gd_n0) == pytest.approx(0.0, abs=0.5)


@pytest.mark.parametrize("seed", [0, 1])
def test_mujoco_accelerating_drive_bus_only(seed):
    # The MuJoCo thesis truck accelerating 8 -> 28 m/s on 2.2 km of class C, the spec
    # ECU chain, bus-only information (CCVS1 speed integrated to distance, VW load,
    # data-sheet prior). Measured -0.24 and +0.12 dB.
    prof = ((0.0, 8.0), (80.0, 28.0))
    sc = Scenario(
        "accelerating",
        RoadSpec.iso("C", 2200.0),
        drive=DriveScenario(speed_profile=prof, duration=80.0),
        sensors=SensorScenario(level_chain="spec"),
    )
    row = run_case(Case("acc", 0, 0, seed, {}, sc, "test"))
    assert row["information"] == "bus"
    assert row["m1_valid"] and row["m1_class"] == row["true_class"]
    assert abs(row["m1_error_db"]) < 1.0
    assert "distance-domain" in row["m1_warnings"]

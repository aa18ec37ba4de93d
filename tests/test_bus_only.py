"""Bus-only information (issue 12): the estimator stage reads nothing from the simulator's truth.

The sensor stage (:func:`observe`) reads the drive as sensors do: the level, the speed
through the CCVS1 wheel-speed path, the tyre forces through on-board weighing. The
estimator stage (:func:`estimator_input` plus the estimate) in the default ``bus``
mode must give the same result when every truth field the sensors did not already
consume is replaced by NaN or absurd values afterwards; the ``oracle`` mode must not
(otherwise the poisoning would prove nothing).
"""

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from truckroad_sim.estimator import THESIS_PRIOR, Method1Config, QuarterCar, estimate
from truckroad_sim.road import RoadSpec
from truckroad_sim.scenario import EstimatorScenario, Scenario, SensorScenario
from truckroad_sim.thesis import THESIS_QUARTER_CAR
from truckroad_sim.validation.case import (
    CCVS1_SPEED_STEP,
    estimator_input,
    observe,
    simulate_case,
)
from truckroad_sim.validation.sweep import Case


def _case(estimator=None, sensors=None, length=700.0, iso_class="C", speed=20.0):
    sc = Scenario(
        "bus_only",
        RoadSpec.iso(iso_class, length),
        sensors=sensors or SensorScenario(level_chain="spec"),
        estimator=estimator or EstimatorScenario(skip=20.0),
    )
    sc = dataclasses.replace(sc, drive=dataclasses.replace(sc.drive, speed=speed))
    return Case("c0", 0, 0, 7, {}, sc, "test")


@pytest.fixture(scope="module")
def drive_and_obs(tmp_path_factory):
    case = _case()
    _road, params, drive, *_ = simulate_case(case)
    obs = observe(case.scenario, drive, np.random.default_rng([case.seed, 1]), Path("."))
    return case, params, drive, obs


def _poisoned(drive, params):
    nan = lambda a: np.full_like(np.asarray(a, dtype=float), np.nan)  # noqa: E731
    bad_drive = dataclasses.replace(
        drive,
        speed=nan(drive.speed),
        x=nan(drive.x),
        road=nan(drive.road),
        tyre_force=nan(drive.tyre_force),
        extension=nan(drive.extension),
        level=nan(drive.level),
        meta={"vehicle": "absurd"},
    )
    bad_params = SimpleNamespace(
        geometry=SimpleNamespace(wheelbase=-1e9), masses=None, damper_rear=None
    )
    return bad_drive, bad_params


def _result(case, obs, truth):
    inp = estimator_input(case.scenario, obs, case.seed, truth)
    est = estimate(inp.signal, inp.model, Method1Config.thesis())
    return inp, est


def test_bus_observation_has_the_bus_resolutions(drive_and_obs):
    *_, obs = drive_and_obs
    # CCVS1 at 10 Hz with 1/256 km/h steps
    np.testing.assert_allclose(np.diff(obs.speed_t), 0.1, atol=1e-9)
    steps = obs.speed / CCVS1_SPEED_STEP
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.max(np.abs(obs.speed - 20.0)) < 0.1
    # VW once a second, 0.5 kg steps, the whole rear axle of the thesis truck
    # (2 x (2591 + 600) kg) to within the ride motion left in a 5 s mean (0.5 %)
    np.testing.assert_allclose(np.diff(obs.load_t), 1.0, atol=1e-9)
    np.testing.assert_allclose(obs.load * 2, np.round(obs.load * 2), atol=1e-6)
    axle = 2 * (THESIS_QUARTER_CAR["ms"] + THESIS_QUARTER_CAR["mus"])
    assert np.median(obs.load[5:]) == pytest.approx(axle, rel=0.005)


def test_bus_only_estimate_is_unchanged_when_the_truth_is_poisoned(drive_and_obs):
    case, params, drive, obs = drive_and_obs
    inp, est = _result(case, obs, (drive, params))
    assert inp.information == "bus" and case.scenario.estimator.model == "prior"
    bad = _poisoned(drive, params)
    inp2, est2 = _result(case, obs, bad)
    assert inp2.model == inp.model
    np.testing.assert_array_equal(inp2.signal.speed, inp.signal.speed)
    np.testing.assert_array_equal(inp2.selected, inp.selected)
    assert est2.method1.gd_n0 == est.method1.gd_n0
    assert est2.method1.iso_class == est.method1.iso_class
    assert est2.method2.rms == est.method2.rms
    # and with no truth at all
    _inp3, est3 = _result(case, obs, None)
    assert est3.method1.gd_n0 == est.method1.gd_n0
    # the prior model: Ms from VW minus the data sheet's unsprung mass, so close to
    # table 3.1 for the thesis truck (VW within 0.5 %, so Ms within 0.7 %)
    assert inp.model.ms == pytest.approx(THESIS_QUARTER_CAR["ms"], rel=0.007)
    assert inp.model.kt == THESIS_PRIOR.kt and inp.model.c == THESIS_PRIOR.c
    assert inp.model.ks / inp.model.ms == pytest.approx(THESIS_PRIOR.ks / THESIS_PRIOR.ms_ref)


def test_oracle_reads_the_truth_so_the_poison_is_real(drive_and_obs):
    case, params, drive, obs = drive_and_obs
    sc = dataclasses.replace(
        case.scenario, estimator=EstimatorScenario(information="oracle", model="corner")
    )
    oracle = dataclasses.replace(case, scenario=sc)
    _inp, est = _result(oracle, obs, (drive, params))
    assert math.isfinite(est.method1.gd_n0)
    with pytest.raises((ValueError, AttributeError, TypeError)):
        _result(oracle, obs, _poisoned(drive, params))
    with pytest.raises(ValueError, match="needs the simulator's truth"):
        _result(oracle, obs, None)


def test_bus_and_oracle_agree_on_the_thesis_truck(drive_and_obs):
    # The thesis truck's rear corner is the data sheet: the bus-only estimate differs
    # from the oracle only by the VW load (0.5 %) and CCVS1 speed (1/256 km/h at 10 Hz)
    case, params, drive, obs = drive_and_obs
    _, bus = _result(case, obs, None)
    sc = dataclasses.replace(
        case.scenario, estimator=EstimatorScenario(information="oracle", model="corner")
    )
    _, ora = _result(dataclasses.replace(case, scenario=sc), obs, (drive, params))
    assert 10 * math.log10(bus.method1.gd_n0 / ora.method1.gd_n0) == pytest.approx(0, abs=0.1)


def test_speed_radius_and_load_errors_reach_the_estimator(drive_and_obs):
    case, _params, drive, _ = drive_and_obs
    sens = SensorScenario(level_chain="spec", speed_radius_error=0.02, load_error=0.05)
    sc = dataclasses.replace(case.scenario, sensors=sens)
    obs = observe(sc, drive, np.random.default_rng([case.seed, 1]), Path("."))
    obs0 = drive_and_obs[3]
    assert np.median(obs.speed / obs0.speed) == pytest.approx(1.02, abs=1e-3)
    assert np.median(obs.load[5:] / obs0.load[5:]) == pytest.approx(1.05, abs=1e-3)


def test_prior_draws_stay_within_the_tolerances():
    rng = np.random.default_rng(3)
    for _ in range(50):
        d = THESIS_PRIOR.draw(rng, 1.0)
        for k, tol in THESIS_PRIOR.tolerance.items():
            assert abs(getattr(d, k) / getattr(THESIS_PRIOR, k) - 1) <= tol + 1e-12
    assert THESIS_PRIOR.draw(rng, 0.0) is THESIS_PRIOR
    assert THESIS_PRIOR.model() == QuarterCar()  # the data sheet at its reference load
    with pytest.raises(ValueError, match="no sprung mass"):
        THESIS_PRIOR.model(1000.0)


def test_corner_model_says_it_reads_the_truth(drive_and_obs):
    case, _params, _drive, obs = drive_and_obs
    sc = dataclasses.replace(case.scenario, estimator=EstimatorScenario(model="corner"))
    with pytest.raises(ValueError, match="needs the simulator's truth"):
        estimator_input(sc, obs, case.seed, None)


def test_study_switches_reach_the_vehicle_parameters():
    from truckroad_sim.scenario import VehicleScenario
    from truckroad_sim.validation.case import vehicle_params

    base = vehicle_params(_case().scenario)
    assert base.masses.dynamic_index == 1.0 and not base.roll.roll_axis
    assert base.tyre_footprint.model == "point"
    vs = VehicleScenario(dynamic_index=0.8, roll=True, tyre_footprint="tandem")
    p = vehicle_params(dataclasses.replace(_case().scenario, vehicle=vs))
    assert p.masses.dynamic_index == 0.8
    assert p.roll.roll_axis and p.roll.anti_roll_bars
    assert p.tyre_footprint.model == "tandem"
    with pytest.raises(ValueError, match="dynamic_index"):
        VehicleScenario(dynamic_index=5.0)

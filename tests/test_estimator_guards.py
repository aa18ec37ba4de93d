"""Guards from the signal itself (issue 12): undeclared low-pass, quantisation, non-linearity.

Measured on the bundled ``ecu_cutoff`` study (MuJoCo thesis truck, class C at 20 m/s,
spec chain at 20 Hz, an undeclared first-order ECU low-pass of 0.2-5 Hz, 10 seeds):
all 69 cases more than 1.5 dB off are refused (the waviness check below about 0.7 Hz,
the roll-off guard above: limit 1.45 dB of predicted fit bias), none of the 29 cases
within 1 dB. On 3 seeds each of classes A, B, D at 15 and 25 m/s (other seeds) 5 of 77
cases within 1 dB are refused (6 %: a 2 Hz low-pass at 15 m/s gives -1.0 dB, at the
edge). The lift-off prediction (quarter-car, Gaussian tyre force) gives 1.7 % and
4.8 % on class D at 15 and 25 m/s where the MuJoCo truck's rear tyres are off the
ground 0.9-1.4 % and 3.9-5.2 % of the time.
"""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from truckroad_sim.estimator import (
    LevelSignal,
    Method1Config,
    QuarterCar,
    estimate,
    method1_signal,
    simulate_level,
)
from truckroad_sim.estimator.guards import (
    lift_off_share,
    nonlinearity,
    quantisation_step,
    rolloff,
)
from truckroad_sim.road import N0, BandValues, RoadSpec, frequency_bands, generate
from truckroad_sim.scenario import Scenario, SensorScenario
from truckroad_sim.sensors import quantise
from truckroad_sim.validation.case import estimator_input, observe, simulate_case
from truckroad_sim.validation.sweep import Case

THESIS = QuarterCar()


@pytest.fixture(scope="module")
def spec_drives():
    out = []
    for seed in (1000, 1001):
        base = Scenario(
            "guards",
            RoadSpec.iso("C", 1500.0),
            sensors=SensorScenario(level_chain="spec", broadcast_period=0.05),
        )
        case = Case("g", 0, 0, seed, {}, base, "test")
        out.append((case, simulate_case(case)[2]))
    return out


def _estimate(case, drive, cutoff):
    sc = case.scenario
    sc = dataclasses.replace(sc, sensors=dataclasses.replace(sc.sensors, ecu_cutoff=cutoff))
    obs = observe(sc, drive, np.random.default_rng([case.seed, 1]), Path("."))
    inp = estimator_input(sc, obs, case.seed)
    return estimate(inp.signal, inp.model, Method1Config.thesis(travel=(0.075, 0.1))).method1


def test_guards_flag_an_undeclared_1_hz_ecu_lowpass_and_pass_the_spec_chain(spec_drives):
    for case, drive in spec_drives:
        spec = _estimate(case, drive, 0.0)
        assert spec.valid, spec.errors
        # the spec chain is quantised (0.1 mm, undeclared here): found from the values
        assert any("quantised in steps of 0.1 mm" in w for w in spec.warnings)
        lp = _estimate(case, drive, 1.0)
        assert not lp.valid
        assert any("rolls off" in e and "undeclared ECU low-pass" in e for e in lp.errors)
        # and it was worth refusing: the fit is more than 3 dB low
        assert 10 * math.log10(lp.gd_n0 / spec.gd_n0) < -3.0


def test_rolloff_finds_the_cutoff_of_a_filtered_oracle_signal():
    # the ECU filters at its ADC rate (here 500 Hz: nearly analog below 25 Hz) and
    # broadcasts every 10th sample
    road = generate(RoadSpec.iso("C", 2000.0), 3)
    fast = simulate_level(road, 20.0, 500.0)
    clean = method1_signal(LevelSignal(fast.level[::10], 50.0, 20.0), THESIS)
    assert clean.valid and rolloff(clean.third_octave, 20.0, clean.fit_range).fit_bias_db > -0.5
    b, a = scipy.signal.butter(1, 1.5, fs=500.0)
    r = method1_signal(
        LevelSignal(scipy.signal.lfilter(b, a, fast.level)[::10], 50.0, 20.0), THESIS
    )
    ro = rolloff(r.third_octave, 20.0, r.fit_range)
    # the linear model is exact here; the road's own spectrum scatters: measured 1.43 and
    # 1.75 Hz on four seeds, so within a factor 1.25
    assert 1.5 / 1.25 < ro.cutoff < 1.5 * 1.25
    assert not r.valid and any("rolls off" in e for e in r.errors)


def test_rolloff_of_a_synthetic_spectrum_is_exact():
    b = frequency_bands(3, 0.02, 0.5)
    v, fc = 20.0, 2.0
    psd = 1e-4 * (b.centres / N0) ** -2 / (1 + (v * b.centres / fc) ** 2)
    ro = rolloff(BandValues(b, psd, np.full(len(b), 50.0)), v, (0.02, 0.159))
    assert ro.cutoff == pytest.approx(fc, rel=0.03)  # the grid's spacing is 5 %
    inside = (b.lower >= 0.02) & (b.upper <= 0.159)
    expect = -np.mean(10 * np.log10(1 + (v * b.centres[inside] / fc) ** 2))
    assert ro.fit_bias_db == pytest.approx(expect, abs=0.15)


def test_quantisation_step_is_found_and_guards_like_a_declared_one():
    road = generate(RoadSpec.iso("A", 1500.0), 2)
    sig = simulate_level(road, 20.0, 20.0)
    q = quantise(sig.level, 1e-3)
    assert quantisation_step(q) == pytest.approx(1e-3, rel=1e-9)
    assert quantisation_step(sig.level) is None
    undeclared = method1_signal(LevelSignal(q, 20.0, 20.0), THESIS)
    declared = method1_signal(LevelSignal(q, 20.0, 20.0, resolution=1e-3), THESIS)
    assert any("quantised in steps of 1 mm" in w for w in undeclared.warnings)
    assert [str(r) for r in undeclared.refused] == [str(r) for r in declared.refused]
    assert any("quantisation noise" in r.reason for r in declared.refused)
    off = method1_signal(
        LevelSignal(q, 20.0, 20.0), THESIS, Method1Config(detect_quantisation=False)
    )
    assert not any("quantisation" in r.reason for r in off.refused)


def test_lift_off_share_matches_a_time_domain_simulation():
    # The dynamic tyre force of the linear quarter-car on a generated class E road at
    # 20 m/s, simulated in time (scipy lsim), against the spectral prediction
    road = generate(RoadSpec.iso("E", 3000.0), 5)
    v, fs = 20.0, 200.0
    t = np.arange(0, 2900.0 / v, 1 / fs)
    u = np.interp(v * t, road.x, road.track("left"))
    A, B, _, _ = THESIS.state_space()
    C = np.array([[0.0, 0.0, -THESIS.kt, 0.0]])
    _, force, _ = scipy.signal.lsim((A, B, C, np.array([[THESIS.kt]])), u, t)
    force = force[int(10 * fs) :]
    static = (THESIS.ms + THESIS.mus) * 9.80665
    measured = float(np.mean(force < -static))
    gd = float(road.spec.segments[0].spectrum.gd_n0)
    predicted = lift_off_share(THESIS, gd, v)
    assert 0.01 < predicted < 0.3
    # Gaussian tail of a 3 km record: within a factor 1.5
    assert predicted / 1.5 < measured < predicted * 1.5
    assert lift_off_share(THESIS, gd / 100, v) < 1e-6  # class B-like roads: never


def test_nonlinearity_flags_heavy_tails_and_the_travel_limits():
    rng = np.random.default_rng(0)
    fs = 20.0
    y = 0.005 * rng.standard_normal(20000)
    assert nonlinearity(y, fs, max_kurtosis=1.0, travel=(0.075, 0.1)) == []
    spiky = y.copy()
    spiky[::200] += 0.04  # the wheel hanging in rebound now and then
    reasons = nonlinearity(spiky, fs, max_kurtosis=1.0, travel=(0.075, 0.1))
    assert any("kurtosis" in r for r in reasons)
    low = y - 0.07  # sitting near the bump stop
    assert any(
        "bump stop" in r for r in nonlinearity(low, fs, max_kurtosis=1e9, travel=(0.075, 0.1))
    )


def test_too_much_speed_variation_within_a_segment_is_refused():
    road = generate(RoadSpec.iso("C", 2000.0), 1)
    sig = simulate_level(road, (np.array([0.0, 30.0, 200.0]), np.array([2.0, 40.0, 40.0])), 50.0)
    with pytest.raises(ValueError, match="within one Welch segment"):
        method1_signal(
            sig, THESIS, Method1Config(domain="distance", max_segment_speed_variation=0.5)
        )

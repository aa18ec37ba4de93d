"""Sensitivity analysis (thesis chapter 6, claim T7) from exact derivatives.

Measured with the exact model of section 3.1.1 (10 % parameter errors, first order):
low frequency (0.1 rad/s): ks +20 %, Ms -20 %, the others ~0; near the body resonance
(10 rad/s): Ms -23 %, c +20 %, kt +4.5 %, Mus -0.9 %, ks -0.6 %; high frequency
(300 rad/s): Mus +20 %, kt -21 %, the others < 1 %.

The thesis reports ks about 40 % at low frequency, about 20 % near 10 rad/s, and Mus
and c falling off while "the remaining" stay near 20 %. Its printed transfer function
(eq. 6.4, dimensionally inconsistent) reproduces exactly that: ks +39.8 % at low
frequency, all five within 19.7-22.1 % at 10 rad/s, and Ms and c falling off while ks,
Mus and kt stay at 20-28 %. So the thesis's figure 6.1 follows its garbled formula:
the 40 % (T7) does not hold for the model the thesis otherwise uses; the 20 % near the
body resonance holds for Ms and c only.
"""

import numpy as np
import pytest

from truckroad_sim.estimator import PARAMETERS, QuarterCar, log_sensitivity, sensitivity

THESIS = QuarterCar()
F = np.geomspace(0.001, 80.0, 120)


@pytest.mark.parametrize("name", PARAMETERS)
def test_log_sensitivity_matches_finite_differences_and_complex_step(name):
    a = log_sensitivity(THESIS, F, name)
    cs = log_sensitivity(THESIS, F, name, method="complex-step")
    h = 1e-6
    gp = np.abs(THESIS.scaled(name, 1 + h).response(F)) ** -2
    gm = np.abs(THESIS.scaled(name, 1 - h).response(F)) ** -2
    fd = np.log(gp / gm) / (2 * h)
    # central differences, h = 1e-6: truncation ~h^2, rounding ~1e-16/h -> 1e-9 measured;
    # the complex step is exact to rounding (measured 1e-15)
    np.testing.assert_allclose(a, fd, atol=1e-7)
    np.testing.assert_allclose(a, cs, atol=1e-12)


def test_exact_ten_percent_change_is_close_to_the_linear_one():
    s = sensitivity(rel_error=0.1)
    for name in PARAMETERS:
        # second-order terms of a 10 % change stay below 5 percentage points
        assert np.max(np.abs(s.exact[name] - s.linear[name])) < 0.05, name


def test_ten_percent_errors_compared_with_thesis_chapter_6():
    s = sensitivity(rel_error=0.1)
    low, body, high = s.at(0.1), s.at(10.0), s.at(300.0)
    # low frequency: G ~ s^2 Ms / ks, so g ~ (ks / Ms)^2: exactly +-20 %, not 40 %
    assert low["ks"] == pytest.approx(0.20, abs=0.005)
    assert low["ms"] == pytest.approx(-0.20, abs=0.005)
    assert max(abs(low[k]) for k in ("mus", "c", "kt")) < 0.005
    # near the body resonance (10 rad/s): the oracle is a central difference of
    # log |G|^-2 evaluated by linear solves of the state space (no transfer-function
    # polynomial, no quotient-rule derivative), times the 10 % error
    w = np.array([10.0 / (2 * np.pi)])
    for name in PARAMETERS:
        h = 1e-5
        gp = np.abs(THESIS.scaled(name, 1 + h).response_state_space(w)) ** -2
        gm = np.abs(THESIS.scaled(name, 1 - h).response_state_space(w)) ** -2
        oracle = 0.1 * float(np.log(gp / gm)[0]) / (2 * h)
        # at() interpolates a 10 % error on a 120-point log grid: 2e-3 absolute
        assert body[name] == pytest.approx(oracle, abs=2e-3), name
    # the thesis's statement: Ms and c near 20 % there, the others well below
    assert 0.15 < -body["ms"] < 0.3 and 0.15 < body["c"] < 0.3
    assert max(abs(body[k]) for k in ("ks", "mus", "kt")) < 0.1
    # high frequency: G ~ kt / (Mus s^2): Mus and kt stay at 20 %
    assert high["mus"] == pytest.approx(0.20, abs=0.01)
    assert high["kt"] == pytest.approx(-0.20, abs=0.01)
    assert max(abs(high[k]) for k in ("ms", "c", "ks")) < 0.02
    # speed: the factor passes on linearly (thesis), but with the n = f / v mapping a
    # w = 2 road sees (1 + e)^-1 - 1 = -9.1 %
    assert low["v"] == pytest.approx(0.1)
    assert s.speed_mapped == pytest.approx(-0.0909, abs=1e-4)


def test_thesis_printed_formula_reproduces_the_thesis_numbers():
    p = sensitivity(rel_error=0.1, formula="thesis-printed")
    low, body, high = p.at(0.1), p.at(10.0), p.at(300.0)
    assert low["ks"] == pytest.approx(0.40, abs=0.01)  # "around 40 % for low frequencies"
    assert all(0.19 < abs(body[k]) < 0.23 for k in PARAMETERS)  # "approximately 20 %"
    assert abs(high["ms"]) < 0.01 and abs(high["c"]) < 0.01  # falls off at high frequency
    assert all(0.19 < abs(high[k]) < 0.30 for k in ("ks", "mus", "kt"))  # stays near 20 %


def test_unknown_parameter_is_refused():
    with pytest.raises(ValueError, match="unknown parameter"):
        log_sensitivity(THESIS, F, "mass")

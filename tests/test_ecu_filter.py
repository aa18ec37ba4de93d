"""The ECU's level filter: the first-order recursion it claims, sample by sample."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.vehicle.ecu import LevelController
from truckroad_sim.vehicle.params import unladen


def test_filter_is_the_first_order_recursion_with_each_samples_own_mode() -> None:
    """y_n = a(m_n) x_n + (1 - a(m_n)) y_(n-1), a(m) = 1 - exp(-T / tau(m)) with the
    driving or standstill time constant, across mode changes, to rounding (the filter runs
    one lfilter per run of constant mode, which must carry the state and switch
    coefficients at the right sample)."""
    p = unladen()
    dt = 0.002
    c = LevelController(p.ecu, p.valve, (0.1, -0.1), dt)
    rng = np.random.default_rng(7)
    n = 400
    x = 0.01 * rng.standard_normal(n)
    moving = np.repeat(rng.random(n // 20) < 0.5, 20)
    moving[:3] = [True, False, True]  # runs of one sample too
    c.y = 0.003
    got = c._filter(x, moving)

    period = c.period * dt
    y, want = 0.003, np.empty(n)
    for i in range(n):
        tau = p.ecu.tau_drive if moving[i] else p.ecu.tau_standstill
        a = 1.0 - np.exp(-period / tau)
        y = a * x[i] + (1.0 - a) * y
        want[i] = y
    # to 4 ulp: equal bit for bit with today's scipy, whose lfilter does this arithmetic
    np.testing.assert_allclose(got, want, rtol=4 * np.finfo(float).eps, atol=0)
    # the mode switches the coefficient: standing, the filter is about tau_drive /
    # tau_standstill times faster (within 2 %: a = T / tau to first order)
    ratio = c._alpha[0] / c._alpha[1]
    assert ratio == pytest.approx(p.ecu.tau_drive / p.ecu.tau_standstill, rel=0.02)

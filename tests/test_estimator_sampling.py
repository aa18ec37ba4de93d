"""Bus samples back on their sender's schedule (``estimator.sampling``).

Oracle: samples taken every ``period`` by the sender, stamped with uniform jitter of up to
a few percent of the period and some lost, must come back as exactly the values sent, in
their slots, at the sender's rate to well under the jitter's share; the median-interval
interpolation that this replaces is shown to lose signal power at the same jitter.
"""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.estimator.sampling import gaps, longest_common_stretch, on_schedule


@pytest.mark.parametrize("period", [0.02, 0.05, 0.1])
def test_jittered_samples_come_back_exactly_in_their_slots(period):
    rng = np.random.default_rng(7)
    n = 3000
    sent = rng.standard_normal(n)  # white: any smoothing would show as lost power
    keep = np.ones(n, dtype=bool)
    keep[rng.choice(np.arange(1, n - 1), 40, replace=False)] = False  # lost frames
    keep[1000:1003] = False  # three in a row
    t = 12345.0 + period * np.arange(n) + rng.uniform(-0.015, 0.015, n) * period
    s = on_schedule(t[keep], sent[keep])
    assert s.regular
    assert s.t.size == n
    assert s.fs == pytest.approx(1.0 / period, rel=1e-5)  # jitter 1.5 % of one period
    np.testing.assert_array_equal(s.values[keep], sent[keep])  # the samples themselves
    assert s.missing == (~keep).sum() and s.longest_missing == 3
    # the interpolation at the median interval that this replaces smooths white noise
    fs_med = 1.0 / np.median(np.diff(t[keep]))
    grid = t[0] + np.arange(int((t[-1] - t[0]) * fs_med)) / fs_med
    smoothed = np.interp(grid, t[keep], sent[keep])
    assert np.var(smoothed) < 0.9 * np.var(sent)


def test_irregular_stamps_fall_back_to_interpolation():
    t = np.cumsum(np.r_[0.0, np.random.default_rng(1).uniform(0.05, 0.15, 200)])
    s = on_schedule(t, np.sin(t))
    assert not s.regular
    assert s.fs == pytest.approx(1.0 / np.median(np.diff(t)))
    np.testing.assert_allclose(s.values, np.sin(s.t), atol=5e-3)


def test_bad_stamps_are_clear_errors():
    with pytest.raises(ValueError, match="non-decreasing"):
        on_schedule([0.0, 0.2, 0.1], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="median interval 0 s"):
        on_schedule([0.0, 0.0, 0.0, 0.1], [1.0, 2.0, 3.0, 4.0])


def test_longest_common_stretch_cuts_at_every_series_gap():
    level = np.r_[np.arange(0.0, 30.0, 0.1), np.arange(32.0, 100.0, 0.1)]  # 2 s dropout
    speed = np.r_[np.arange(0.0, 60.0, 0.1), np.arange(61.0, 100.0, 0.1)]  # 1 s dropout
    assert gaps(level, 0.6) == [(pytest.approx(29.9), 32.0)]
    a, b, found = longest_common_stretch((level, speed), 0.5)
    assert (a, b) == (pytest.approx(61.0), pytest.approx(99.9))  # 38.9 s beats 28 s and 29.9 s
    assert [g[0] for g in found] == [0, 1]
    # a 0.3 s hole is within the tolerance: no gap
    assert longest_common_stretch((np.r_[0:10:0.1, 10.3:20:0.1],), 0.5)[2] == []
    with pytest.raises(ValueError, match="do not overlap"):
        longest_common_stretch((np.arange(0, 10.0), np.arange(20, 30.0)), 0.5)

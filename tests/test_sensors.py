"""The ECU signal chain: quantiser, filters, decimation, broadcast timing, presets."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from truckroad_sim.sensors import (
    Broadcast,
    LeverKinematics,
    LowPass,
    SignalChain,
    chain_preset,
    decimate,
    decimation_stages,
    quantise,
)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)
resolutions = st.sampled_from([1e-4, 1e-3, 0.1, 0.25, 1.0])


@settings(max_examples=300, deadline=None)
@given(x=finite, r=resolutions)
def test_quantiser_error_is_at_most_half_a_step(x, r):
    q = quantise(np.array([x]), r)[0]
    assert abs(q - x) <= r / 2 * (1 + 1e-9) + 1e-15


@settings(max_examples=300, deadline=None)
@given(x=finite, r=resolutions)
def test_quantiser_is_idempotent(x, r):
    q = quantise(np.array([x]), r)
    np.testing.assert_array_equal(quantise(q, r), q)


@settings(max_examples=300, deadline=None)
@given(x=finite, y=finite, r=resolutions)
def test_quantiser_is_monotone(x, y, r):
    lo, hi = min(x, y), max(x, y)
    qlo, qhi = quantise(np.array([lo, hi]), r)
    assert qlo <= qhi


def _steady_gain(chain_filter: LowPass, f: float, fs: float) -> float:
    t = np.arange(0, 40.0 / f + 20.0, 1 / fs)
    x = np.sin(2 * np.pi * f * t)
    y = chain_filter.apply(x, fs)
    tail = t > t[-1] - 10.0 / f  # after the transient: last ten periods
    return float(np.sqrt(2) * np.std(y[tail]))


@pytest.mark.parametrize("order", [1, 2])
def test_lowpass_matches_its_transfer_function(order):
    fs, fc = 100.0, 0.2
    lp = LowPass(order, fc)
    sos = lp.sos(fs)
    for f in (0.05, 0.2, 1.5, 10.0):
        _, h = signal.sosfreqz(sos, worN=[f], fs=fs)
        analog = 1 / math.sqrt(1 + (f / fc) ** (2 * order))
        gain = _steady_gain(lp, f, fs)
        assert gain == pytest.approx(abs(h[0]), rel=0.01)  # the digital filter, measured
        # = the analog Butterworth, up to the bilinear warping (3.5 % per order at fs/10)
        assert abs(h[0]) == pytest.approx(analog, rel=0.02 if f <= 2.0 else 0.04 * order)
    # first order, |H| = 1 / sqrt(1 + (f / 0.2 Hz)^2): 13 % at 1.5 Hz, 2 % at 10 Hz
    if order == 1:
        assert _steady_gain(lp, 1.5, fs) == pytest.approx(0.13, abs=0.005)
        assert _steady_gain(lp, 10.0, fs) == pytest.approx(0.02, abs=0.001)


def test_lowpass_uses_the_faster_cutoff_at_standstill():
    fs = 100.0
    lp = LowPass(1, 0.2, cutoff_standstill=2.0)
    t = np.arange(0, 20, 1 / fs)
    step = (t >= 1 - 1e-9).astype(float)
    driving = lp.apply(step, fs, np.full(t.size, 20.0))
    still = lp.apply(step, fs, np.zeros(t.size))
    # first-order: 63 % after one time constant 1 / (2 pi fc)
    for y, fc in ((driving, 0.2), (still, 2.0)):
        y_tau = np.interp(1 + 1 / (2 * np.pi * fc), t, y)
        assert y_tau == pytest.approx(1 - math.exp(-1), abs=0.03)


def test_decimation_equals_matlab_decimate_transfer_function():
    assert decimation_stages(50) == [10, 5]
    assert decimation_stages(100) == [10, 10]
    assert decimation_stages(12) == [12]
    with pytest.raises(ValueError, match="prime factor"):
        decimation_stages(34)
    fs, fs_out = 500.0, 10.0
    t = np.arange(0, 200, 1 / fs)
    # Per stage q: order-8 Chebyshev I, 0.05 dB ripple, edge 0.8 * (fs/q)/2, run twice.
    for f in (0.5, 2.0, 3.5):
        y = decimate(np.sin(2 * np.pi * f * t), fs, fs_out)
        expected = 1.0
        rate = fs
        for q in decimation_stages(50):
            b, a = signal.cheby1(8, 0.05, 0.8 / q)
            _, h = signal.freqz(b, a, worN=[f], fs=rate)
            expected *= abs(h[0]) ** 2  # forward-backward: squared magnitude, zero phase
            rate /= q
        mid = slice(len(y) // 4, 3 * len(y) // 4)
        tt = t[::50][: len(y)]
        ref = np.sin(2 * np.pi * f * tt)
        gain = np.dot(y[mid], ref[mid]) / np.dot(ref[mid], ref[mid])
        assert gain == pytest.approx(expected, abs=2e-3)  # in phase (zero-phase) and scaled
    # a tone above the new Nyquist (5 Hz) is suppressed, not aliased
    y = decimate(np.sin(2 * np.pi * 7.0 * t), fs, fs_out)
    assert np.std(y[len(y) // 4 : 3 * len(y) // 4]) < 1e-3


def _constant_speed_input(seconds=30.0, fs=1000.0):
    t = np.arange(0, seconds, 1 / fs)
    x = 0.01 * np.sin(2 * np.pi * 1.3 * t) + 0.004 * np.sin(2 * np.pi * 0.11 * t)
    return t, x


def test_latency_shifts_by_exactly_the_configured_time():
    t, x = _constant_speed_input()
    rng = np.random.default_rng(0)
    base = SignalChain(adc_rate=100.0, broadcast=Broadcast(0.1, phase=0.02))
    late = base.with_(broadcast=Broadcast(0.1, latency=0.03, phase=0.02))
    a = base.apply(t, x, rng)
    b = late.apply(t, x, rng)
    n = b.t.size
    np.testing.assert_array_equal(b.value, a.value[:n])
    np.testing.assert_allclose(b.t - a.t[:n], 0.03, atol=1e-12)


def test_broadcast_timing_jitter_drops_and_order():
    t, x = _constant_speed_input(120.0)
    rng = np.random.default_rng(1)
    b = Broadcast(0.1, jitter=0.002, drop_probability=0.05)
    out = SignalChain(adc_rate=100.0, broadcast=b).apply(t, x, rng)
    assert np.all(np.diff(out.t) > 0)  # strictly increasing, no duplicates
    assert np.max(np.abs(out.t - out.t_nominal)) <= 0.002
    periods = np.diff(out.t_nominal) / 0.1
    np.testing.assert_allclose(periods, np.round(periods), atol=1e-9)  # on the nominal grid
    sent_share = out.t.size / (120.0 / 0.1)
    assert sent_share == pytest.approx(0.95, abs=0.02)  # 1200 frames: sigma 0.6 %
    grid, _ = out.uniform()  # drops held over on the nominal grid
    assert np.allclose(np.diff(grid), 0.1)
    assert grid.size >= out.t.size


def test_presets_do_what_they_say():
    t, x = _constant_speed_input(60.0)
    rng = np.random.default_rng(2)
    spec = chain_preset("spec").apply(t, x, rng, np.full(t.size, 20.0))
    assert spec.fs == pytest.approx(10.0)
    steps = np.unique(np.round(np.diff(np.unique(spec.value)) / 1e-4))
    assert steps.min() >= 1  # values on the 0.1 mm grid
    np.testing.assert_allclose(spec.value / 1e-4, np.round(spec.value / 1e-4), atol=1e-6)
    obs = chain_preset("thesis_observed").apply(t, x, rng, np.full(t.size, 20.0))
    assert obs.fs == pytest.approx(20.0)
    np.testing.assert_allclose(obs.value / 1e-3, np.round(obs.value / 1e-3), atol=1e-6)  # 1 mm
    # a 10 mm, 1.3 Hz body motion is cut to |H| = 1/sqrt(1 + (1.3/0.2)^2) = 0.152 by the
    # 0.2 Hz filter; the 1 mm steps add about 0.29 mm RMS of quantisation noise
    body = 0.01 * np.sin(2 * np.pi * 1.3 * t)
    obs = chain_preset("thesis_observed").apply(t, body, rng, np.full(t.size, 20.0))
    ratio = np.std(obs.value[obs.t > 20]) / np.std(body)
    assert ratio == pytest.approx(0.152, abs=0.02)
    analog = chain_preset("analog").apply(t, x, rng)
    assert analog.fs == pytest.approx(500.0)
    np.testing.assert_allclose(analog.value, np.interp(analog.t, t, x), atol=2e-4)  # 300 Hz AA
    with pytest.raises(ValueError, match="unknown signal-chain preset"):
        chain_preset("perfect")


def test_lever_kinematics_reads_high_at_large_deflections():
    lever = LeverKinematics(0.15)
    z = np.array([0.0, 0.01, 0.05, -0.05])
    err = lever(z) - z
    u = z / 0.15  # arcsin(u) = u + u^3/6 + 3 u^5/40 + ...
    np.testing.assert_allclose(err, 0.15 * (u**3 / 6 + 3 * u**5 / 40), rtol=0.01, atol=1e-12)


def test_chain_rejects_bad_inputs():
    t, x = _constant_speed_input(2.0, fs=200.0)
    rng = np.random.default_rng(3)
    with pytest.raises(ValueError, match="exceeds the input rate"):
        SignalChain(adc_rate=500.0).apply(t, x, rng)
    with pytest.raises(ValueError, match="Nyquist"):  # a 300 Hz anti-alias at a 200 Hz input
        SignalChain(adc_rate=100.0, anti_alias=LowPass(2, 300.0)).apply(t, x, rng)
    with pytest.raises(ValueError, match="uniformly sampled"):
        SignalChain().apply(np.array([0, 0.01, 0.03]), np.zeros(3), rng)
    with pytest.raises(ValueError, match="jitter"):
        Broadcast(0.1, jitter=0.06)
    with pytest.raises(ValueError, match="order"):
        LowPass(3)


def test_chain_is_deterministic_for_a_seed():
    t, x = _constant_speed_input(10.0)
    chain = chain_preset("spec").with_(
        noise_std=2e-4, broadcast=Broadcast(0.1, jitter=0.001, drop_probability=0.1)
    )
    a = chain.apply(t, x, np.random.default_rng(9))
    b = chain.apply(t, x, np.random.default_rng(9))
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.value, b.value)

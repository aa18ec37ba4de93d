"""Estimator core (issue 5): model, Method 1 oracle, guards, Method 2, along, RTS, inputs."""

import json
import math
import subprocess
import sys
import warnings
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.signal

from truckroad_sim.estimator import (
    THESIS_BAND,
    EstimationError,
    LevelSignal,
    Method1Config,
    QuarterCar,
    TabulatedResponse,
    drive_open_loop,
    estimate,
    estimate_along,
    method1,
    method1_signal,
    method2,
    method2_compensated,
    rts_smooth,
    simulate_level,
)
from truckroad_sim.estimator.signals import UnitsWarning
from truckroad_sim.estimator.smoothing import F, steady_state_gains
from truckroad_sim.road import CLASS_NAMES, RoadSpec, Segment, classify, fit_line, generate

THESIS = QuarterCar()


def _truth_db(road, result):
    """Gd(n0) [dB] of the true road over exactly the bands the estimate used."""
    truth = classify(road, fit_range=result.fit_range, fit_bands=result.fit_bands)
    return fit_line(
        truth.third_octave if result.fit_bands == "third" else truth.octave, result.fit.used
    ).gd_n0_db


# ---------------------------------------------------------------- the model


def test_thesis_modes_are_1_52_and_7_12_hz():
    f = THESIS.damped_frequencies()
    # thesis 3.1.1 quotes 1.52 and 7.12 Hz (2 decimals): we get 1.5225 and 7.1219 Hz
    np.testing.assert_allclose(f, [1.52, 7.12], atol=0.005)
    p = THESIS.poles()
    ms, mus, ks, kt, c = THESIS.ms, THESIS.mus, THESIS.ks, THESIS.kt, THESIS.c
    # Vieta on the characteristic polynomial written out by hand from the equations of
    # motion (not from the code): its four coefficients fix the four poles
    e1 = np.sum(p)
    e2 = sum(p[i] * p[j] for i in range(4) for j in range(i + 1, 4))
    e3 = sum(p[i] * p[j] * p[k] for i in range(4) for j in range(i + 1, 4) for k in range(j + 1, 4))
    e4 = np.prod(p)
    expect = [
        -c * (ms + mus) / (ms * mus),
        (ms * ks + ms * kt + mus * ks) / (ms * mus),
        -c * kt / (ms * mus),
        ks * kt / (ms * mus),
    ]
    for got, want in zip((e1, e2, e3, e4), expect, strict=True):
        assert got.real == pytest.approx(want, rel=1e-9)
        assert abs(got.imag) < 1e-9 * abs(want)


def test_frequency_response_equals_state_space():
    f = np.geomspace(1e-3, 200.0, 500)
    A, B, C, D = THESIS.state_space()
    num, den = scipy.signal.ss2tf(A, B, C, D)
    _, h_ss = scipy.signal.freqs(num[0], den, worN=2 * np.pi * f)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        _, h_resp = scipy.signal.freqresp(scipy.signal.StateSpace(A, B, C, D), w=2 * np.pi * f)
    g = THESIS.response(f)
    # Same rational function; ss2tf leaves rounding-level s^1, s^0 numerator terms
    # that show at 1 mHz (measured 1.1e-8 relative): tolerance 1e-6.
    np.testing.assert_allclose(g, h_ss, rtol=1e-6)
    np.testing.assert_allclose(g, h_resp, rtol=1e-6)
    np.testing.assert_allclose(den / den[0], np.poly(np.linalg.eigvals(A)).real, rtol=1e-9)
    np.testing.assert_allclose(g, THESIS.response_state_space(f), rtol=1e-6)
    # the erratum: B = kt/Mus (with kt/Ms the static behaviour would be wrong by Ms/Mus)
    assert B[3, 0] == pytest.approx(THESIS.kt / THESIS.mus)
    # low-frequency asymptote of a deflection response: G ~ s^2 Ms / ks
    s = 2j * np.pi * 1e-4  # at 0.1 mHz the next term is 7e-5 relative
    assert THESIS.response(1e-4) == pytest.approx(s**2 * THESIS.ms / THESIS.ks, rel=2e-4)


@pytest.mark.parametrize("name", ["ms", "mus", "c", "ks", "kt"])
def test_response_derivative_quotient_rule_equals_state_space(name):
    f = np.geomspace(0.01, 50.0, 60)
    p = getattr(THESIS, name)
    a = p * THESIS.response_derivative(f, name) / THESIS.response(f)
    b = p * THESIS.response_derivative_state_space(f, name) / THESIS.response(f)
    # normalised (log) derivatives, absolute 1e-6: independent derivations agree
    np.testing.assert_allclose(a, b, atol=1e-6)


def test_from_axle_load_and_parameter_checks():
    assert QuarterCar.from_axle_load(5182.0).ms == pytest.approx(2591.0)
    assert QuarterCar.from_axle_load(5182.0, subtract_unsprung=True).ms == pytest.approx(1991.0)
    with pytest.raises(ValueError, match="positive"):
        QuarterCar(ks=-1.0)


def test_tabulated_response_interpolates_and_refuses_outside():
    tab = TabulatedResponse.from_model(THESIS, np.geomspace(0.05, 30.0, 400))
    f = np.geomspace(0.06, 25.0, 50)
    # log-log interpolation on 400 points per 2.8 decades: 0.2 % is ample
    np.testing.assert_allclose(np.abs(tab.response(f)), np.abs(THESIS.response(f)), rtol=2e-3)
    assert np.isnan(tab.response(0.01))
    # estimating with the table at 2 m/s: the thesis band starts at 0.02 x 2 = 0.04 Hz,
    # below the table's 0.05 Hz, so the lowest bands are refused, not extrapolated
    _road, sig = drive_open_loop("C", 1000.0, 2.0, 50.0, seed=1)
    r = method1_signal(sig, tab)
    assert any("outside the tabulated range" in x.reason for x in r.refused)


# ------------------------------------------------------- Method 1: the oracle


@pytest.mark.parametrize(
    ("iso_class", "speed", "fs", "seed"),
    [
        ("A", 25.0, 100.0, 1),
        ("B", 15.0, 100.0, 2),
        ("C", 20.0, 50.0, 3),
        ("C", 8.0, 100.0, 4),
        ("D", 12.0, 100.0, 5),
        ("E", 10.0, 20.0, 6),
        ("B", 25.0, 10.0, 7),  # thesis 5.1: 10 Hz suffices for the thesis band
    ],
)
def test_open_loop_oracle_recovers_class_and_level(iso_class, speed, fs, seed):
    road, sig = drive_open_loop(iso_class, 1000.0, speed, fs, seed)
    r = method1_signal(sig, THESIS)
    truth = classify(road)  # ground truth: ISO octaves over 2^-6.5..2^1.5
    if iso_class in ("D", "E"):
        # a real tyre would leave the road here (the model predicts > 0.5 % of the time),
        # so the guard refuses; the linear oracle itself stays linear
        assert any("off the ground" in e for e in r.errors)
        r = method1_signal(sig, THESIS, Method1Config(max_lift_off=None))
    assert r.valid, r.errors
    assert r.iso_class == truth.iso_class == iso_class
    # Estimator error proper (same road, same bands): measured |error| <= 0.06 dB over
    # these cases; tolerance 0.5 dB.
    assert abs(r.gd_n0_db - _truth_db(road, r)) < 0.5
    # Against the ISO ground truth the band choice adds the realisation's own spread
    # (measured <= 0.52 dB here, 1 km roads); tolerance 1.5 dB (half a class).
    assert abs(r.gd_n0_db - truth.fit.gd_n0_db) < 1.5
    # free waviness of a w = 2 road over the thesis band: measured 1.77..2.10
    assert 1.5 < r.free_fit.waviness < 2.5
    assert (
        r.rms_class is None
        or abs(CLASS_NAMES.index(r.rms_class) - CLASS_NAMES.index(iso_class)) <= 1
    )


def test_oracle_iso_band_option():
    road, sig = drive_open_loop("C", 2000.0, 20.0, 200.0, seed=11)
    r = method1_signal(sig, THESIS, Method1Config.iso())
    # 2^1.5 cycles/m at 20 m/s needs 56.6 Hz < 0.8 x 100 Hz: all 8 octaves usable
    assert r.fit.used.sum() == 8 and not r.refused
    assert r.iso_class == classify(road).iso_class == "C"
    # octaves, ISO band: estimator error measured 0.05 dB; tolerance 0.5 dB
    assert abs(r.gd_n0_db - classify(road).fit.gd_n0_db) < 0.5


def test_band_limited_rate_refuses_upper_iso_octaves_with_reason():
    _road, sig = drive_open_loop("C", 2000.0, 20.0, 20.0, seed=12)
    r = method1_signal(sig, THESIS, Method1Config.iso())
    assert r.valid and r.iso_class == "C"
    top = [x for x in r.refused if x.centre > 0.3]
    assert top and all("cannot carry" in x.reason and "fs >=" in x.reason for x in top)


def test_resolution_and_rate_of_thesis_chapter_5_suffice():
    # T4: 10 Hz and 0.1 mm (declared) on a class B road at 25 m/s
    road, sig = drive_open_loop("B", 2000.0, 25.0, 10.0, seed=13)
    y = np.round(sig.level / 1e-4) * 1e-4
    r = method1(y, 10.0, 25.0, THESIS, resolution=1e-4)
    assert r.valid and r.iso_class == "B"
    assert abs(r.gd_n0_db - classify(road).fit.gd_n0_db) < 1.5


# ------------------------------------------------------------------ guards


@pytest.fixture(scope="module")
def lowpassed():
    """A class C drive at 20 m/s, low-passed at 0.2 Hz (2nd order) and sampled at 10 Hz."""
    road, sig = drive_open_loop("C", 1000.0, 20.0, 100.0, seed=3)
    sos = scipy.signal.butter(2, 0.2, fs=100.0, output="sos")
    return road, scipy.signal.sosfilt(sos, sig.level)[::10]


def test_declared_ecu_lowpass_refuses_with_reason(lowpassed):
    _, y = lowpassed
    r = method1(y, 10.0, 20.0, THESIS, ecu_cutoff=0.2)
    assert r.iso_class is None and not r.valid
    assert "declared ECU filter cut-off 0.2 Hz" in r.errors[0]
    assert all("ECU" in x.reason for x in r.refused)
    with pytest.raises(EstimationError, match="ECU"):
        method1(y, 10.0, 20.0, THESIS, Method1Config(on_invalid="raise"), ecu_cutoff=0.2)


@pytest.mark.parametrize("order", [1, 2, 4])
def test_undeclared_lowpass_is_flagged_never_silent(order):
    # Issue 5: a 10 Hz signal low-passed at 0.2 Hz yields a warning or refusal.
    _road, sig = drive_open_loop("C", 1000.0, 20.0, 100.0, seed=3)
    sos = scipy.signal.butter(order, 0.2, fs=100.0, output="sos")
    y = scipy.signal.sosfilt(sos, sig.level)[::10]
    r = method1(y, 10.0, 20.0, THESIS)
    assert r.iso_class != "C"  # the class would be wrong ...
    assert not r.valid  # ... so it is flagged: measured w = 3.9 (1st order) .. 10 (4th)
    assert "waviness" in r.errors[0] and "low-pass" in r.errors[0]


def test_tiny_gain_is_refused_at_low_speed():
    # at 3 m/s the thesis band starts at 0.06 Hz where |G| is 60 dB below its peak
    _road, sig = drive_open_loop("C", 600.0, 3.0, 20.0, seed=4)
    r = method1_signal(sig, THESIS)
    assert any("|G|" in x.reason and "below its peak" in x.reason for x in r.refused)


def test_short_record_and_standstill():
    _road, sig = drive_open_loop("C", 300.0, 20.0, 50.0, seed=5)
    r = method1_signal(sig, THESIS)
    assert any("shorter than 500 m" in w for w in r.warnings)
    with pytest.raises(EstimationError, match="standstill"):
        method1(np.zeros(1000), 50.0, 0.2)


def test_too_few_welch_lines_is_refused():
    _road, sig = drive_open_loop("C", 1000.0, 20.0, 50.0, seed=5)
    r = method1_signal(sig, THESIS, Method1Config(segment_length=60.0))
    assert r.iso_class is None or r.refused
    assert any("Welch lines" in x.reason for x in r.refused)


def test_varying_speed_is_flagged():
    _road, sig = drive_open_loop("C", 1000.0, 20.0, 50.0, seed=6)
    v = np.linspace(15.0, 25.0, sig.n)
    # the time domain assumes constant speed: refused, with the reason
    r = method1(sig.level, 50.0, v, THESIS, Method1Config(domain="time"))
    assert not r.valid and any("speed varies by 50%" in e for e in r.errors)
    # the default switches to the distance domain and says so
    r = method1(sig.level, 50.0, v, THESIS)
    assert any("distance-domain Method 1: speed 15-25 m/s" in w for w in r.warnings)


# ---------------------------------------------------------------- Method 2


def test_method2_index_increases_with_class_and_speed():
    idx = []
    for k, c in enumerate("ABCDE"):
        _, sig = drive_open_loop(c, 1000.0, 20.0, 100.0, seed=20 + k)
        idx.append(method2(sig.level, 100.0).rms)
    assert np.all(np.diff(idx) > 0)
    # class steps are x4 in PSD = x2 in RMS; different seeds: ratio 1.5 .. 2.7
    assert np.all((np.diff(np.log2(idx)) > 0.6) & (np.diff(np.log2(idx)) < 1.4))


def test_method2_band_at_nyquist_is_flagged():
    _, sig = drive_open_loop("C", 1000.0, 20.0, 10.0, seed=21)
    r = method2(sig.level, 10.0)
    assert r.band[1] == pytest.approx(4.5) and "Nyquist" in r.warnings[0]


@pytest.mark.parametrize("realisable", [True, False])
def test_method2_compensated_is_speed_and_load_independent(realisable):
    heavy = QuarterCar.from_axle_load(9000.0)
    road = generate(RoadSpec.iso("C", 1500.0), 30)
    truth = classify(road, fit_range=THESIS_BAND, fit_bands="third").fit.gd_n0_db
    out = []
    for v, model in [(10.0, THESIS), (25.0, THESIS), (20.0, heavy)]:
        sig = simulate_level(road, v, 100.0, model)
        plain = method2(sig.level, 100.0).rms
        comp = method2_compensated(sig.level, 100.0, v, model, realisable=realisable)
        out.append((plain, comp.gd_n0_db))
        assert comp.iso_class == "C"
        # equivalent Gd(n0) vs the true road in the same band: measured -0.05..+0.03 dB
        # here (+0.6..+1.0 dB on other 1 km seeds: spectral skirts); tolerance 1.5 dB
        assert abs(comp.gd_n0_db - truth) < 1.5
    plain, comp = np.array(out).T
    assert plain.max() / plain.min() > 1.3  # the thesis index depends on speed and load
    assert comp.max() - comp.min() < 0.5  # the compensated one does not (dB)
    with pytest.raises(EstimationError, match="cannot carry"):
        method2_compensated(sig.level, 5.0, 25.0)


# ------------------------------------------------------ along a drive, RTS


def test_estimate_along_tracks_a_class_change():
    spec = RoadSpec(segments=(Segment(1500.0, iso_class="B"), Segment(1500.0, iso_class="D")))
    road = generate(spec, 40)
    sig = simulate_level(road, 20.0, 50.0)
    along = estimate_along(sig, step=250.0, window=500.0)
    assert len(along) == math.floor(sig.length / 250.0) - 1  # windows of 2 segments
    np.testing.assert_allclose(along.stop - along.start, 500.0)
    first, last = along.iso_class[0], along.iso_class[-1]
    assert (first, last) == ("B", "D")
    assert along.index[-1] > 2 * along.index[0]


def test_rts_matches_time_varying_kalman_and_loses_high_frequencies():
    rng = np.random.default_rng(0)
    y = np.cumsum(rng.normal(size=300)) * 0.3 + 5 * rng.normal(size=300)
    _K, _J, P = steady_state_gains()
    # exact time-varying filter and smoother, started from the steady-state covariance
    Q, R = np.diag([1.0, 0.0]), 150.0 * np.eye(2)
    z = np.column_stack([y, np.r_[y[0], y[:-1]]])
    xp, Pp = np.array([y[0], y[0]]), P.copy()
    xf, Pf, xps, Pps = [], [], [], []
    for t in range(y.size):
        k = Pp @ np.linalg.inv(Pp + R)
        xf.append(xp + k @ (z[t] - xp))
        Pf.append((np.eye(2) - k) @ Pp)
        xp, Pp = F @ xf[-1], F @ Pf[-1] @ F.T + Q
        xps.append(xp)
        Pps.append(Pp)
    xs = [None] * y.size
    xs[-1] = xf[-1]
    for t in range(y.size - 2, -1, -1):
        j = Pf[t] @ F.T @ np.linalg.inv(Pps[t])
        xs[t] = xf[t] + j @ (xs[t + 1] - xps[t])
    np.testing.assert_allclose(rts_smooth(y), np.array(xs)[:, 0], atol=1e-9)
    # T5.4: smoothing a 20 Hz level signal removes content well below 4 Hz
    fs = 20.0
    t = np.arange(4000) / fs
    s = np.sin(2 * np.pi * 2.0 * t)
    assert np.std(rts_smooth(s)) < 0.5 * np.std(s)


# ------------------------------------------------------------------- inputs


def test_level_signal_adapters():
    t = np.arange(2000) / 50.0
    drive = SimpleNamespace(t=t, speed=np.full(t.size, 20.0), level=np.sin(t), meta={})
    sig = LevelSignal.from_drive(drive)
    assert sig.fs == pytest.approx(50.0) and sig.length == pytest.approx(800.0)
    with pytest.raises(ValueError, match="no level signal"):
        LevelSignal.from_drive(SimpleNamespace(t=t, speed=t))
    # a CAN-like log: level at 10 Hz with jitter, speed at 5 Hz, axle weight at 1 Hz
    rng = np.random.default_rng(1)
    t_lvl = np.sort(np.arange(600) / 10.0 + rng.uniform(0, 0.004, 600))
    log = {
        "level": (t_lvl, np.sin(t_lvl)),
        "speed": (np.arange(300) / 5.0, np.full(300, 15.0)),
        "axle": (np.arange(60.0), np.full(60, 5200.0)),
    }
    sig = LevelSignal.from_mapping(log, time=None, fs=10.0, axle_load="axle")
    assert sig.fs == 10.0 and sig.axle_load == 5200.0 and np.allclose(sig.speed, 15.0)
    with pytest.raises(ValueError, match="NaN"):
        LevelSignal(np.r_[np.zeros(10), np.nan], 10.0, 1.0)


def test_estimate_uses_axle_load_and_runs_both_methods():
    heavy = QuarterCar.from_axle_load(9000.0)
    _road, sig = drive_open_loop("C", 1000.0, 20.0, 50.0, seed=8, model=heavy)
    res = estimate(sig)  # sig.axle_load = 9000 kg from the oracle
    assert res.method1.iso_class == "C" and res.method2.rms > 0
    assert "Method 2" in res.summary()
    json.dumps(res.method1.to_dict())


# ----------------------------------------------------------- architecture


def test_estimator_imports_no_engine():
    code = (
        "import sys, json; import truckroad_sim.estimator; "
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    loaded = set(json.loads(out.stdout))
    forbidden = {"mujoco", "gymnasium", "can", "cantools", "matplotlib", "torch"}
    assert not loaded & forbidden, sorted(loaded & forbidden)


def test_cli_estimate_subcommand(tmp_path, capsys):
    import argparse

    from truckroad_sim.cli import estimate as cli_estimate

    _, sig = drive_open_loop("C", 1500.0, 20.0, 50.0, seed=9)
    path = tmp_path / "drive.npz"
    meta = np.array('{"case": "oracle"}')
    np.savez(path, t=sig.time, speed=sig.speed, level=-sig.level, meta=meta)
    parser = argparse.ArgumentParser(prog="truckroad")
    cli_estimate.register(parser.add_subparsers(dest="command", required=True))
    out_json, out_png = tmp_path / "r.json", tmp_path / "psd.png"
    args = parser.parse_args(
        ["estimate", str(path), "--json", str(out_json), "--plot", str(out_png), "--along", "500"]
    )
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "class C" in text and "Method 2" in text
    data = json.loads(out_json.read_text())
    assert data["method1"]["iso_class"] == "C" and out_png.stat().st_size > 1000


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"speed": 72.0}, r"speed up to 72 m/s: is it km/h\? \(80 km/h = 22.2 m/s\)"),
        ({"scale": 1e3}, r"level signal spans .* m, .*: is it in mm\? give metres"),
        ({"axle_load": 11.5}, r"axle_load 11.5 kg: is it tonnes\? \(11.5 t = 11500 kg\)"),
    ],
)
def test_unit_mistakes_are_flagged(kwargs, message):
    """Millimetres, km/h or tonnes where SI units are asked: a level in mm comes out as a
    class H road and km/h as a 3.6 times longer road, so the signal says so (a warning:
    synthetic signals of any size are legitimate input); a negative speed is an error."""
    rng = np.random.default_rng(0)
    level = 5e-3 * rng.standard_normal(2000) * kwargs.pop("scale", 1.0)
    with pytest.warns(UnitsWarning, match=message):
        LevelSignal(level, fs=100.0, **{"speed": 20.0, **kwargs})
    with pytest.raises(ValueError, match=r"speed -1 m/s is negative"):
        LevelSignal(level, fs=100.0, speed=-1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the same signal in SI units: no warning
        LevelSignal(5e-3 * rng.standard_normal(2000), fs=100.0, speed=20.0, axle_load=11500.0)

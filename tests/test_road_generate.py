"""Road generation: levels, spectra, variance, seeds, coherence, distributions, routes, events."""

import math

import numpy as np
import pytest
from scipy import signal, stats

from truckroad_sim.road import (
    CLASS_NAMES,
    Bump,
    Coherence,
    Laplace,
    Pothole,
    RoadSpec,
    Segment,
    ShapingFilterStream,
    Spectrum,
    band_average,
    classify,
    frequency_bands,
    generate,
    line_spectrum,
    road_class,
    welch_psd,
)
from truckroad_sim.road.generate import _fft_length


def db(ratio):
    return 10.0 * np.log10(ratio)


@pytest.mark.parametrize("iso_class", CLASS_NAMES)
def test_every_class_classifies_as_requested_within_1_db(iso_class):
    # Acceptance: 1 km at dx = 0.05 m, 20 seeds, fitted Gd(n0) within +/-1 dB of the
    # class mean. Measured spread of the fit is about 0.27 dB (1 sigma) at 1 km.
    spec = RoadSpec.iso(iso_class, 1000.0, dx=0.05)
    mean = road_class(iso_class).gd_mean
    errors = []
    for seed in range(20):
        res = classify(generate(spec, seed))
        assert res.iso_class == iso_class, f"seed {seed}"
        errors.append(db(res.gd_n0 / mean))
    errors = np.array(errors)
    assert np.all(np.abs(errors) <= 1.0), errors
    assert abs(errors.mean()) < 0.25  # no systematic offset (peers are off by 3-5 dB)


def test_mean_psd_of_10_seeds_within_1_db_in_every_third_octave():
    # Acceptance: mean PSD of 10 seeds x 2 km within +/-1 dB of the target in every
    # third-octave band inside the generated range. The lowest band's own sampling
    # spread is about 0.6 dB (1 sigma: 20 km of road give ~116 degrees of freedom there).
    spec = RoadSpec.iso("C", 2000.0)
    sp = spec.segments[0].spectrum
    psds = []
    for seed in range(10):
        road = generate(spec, seed)
        n, p = welch_psd(road.left, road.dx, 500.0)
        psds.append(p)
    bands = frequency_bands(3, spec.n_min, spec.n_max)
    assert len(bands) == 25  # the 24 ISO third-octaves and one below, 0.0098 cycles/m
    got = band_average(n, np.mean(psds, axis=0), bands).psd
    target = sp.band_power(bands.lower, bands.upper) / bands.width
    err = db(got / target)
    assert np.all(np.abs(err) <= 1.0), np.round(err, 2)
    assert np.all(np.abs(err[7:]) <= 0.5), np.round(err, 2)  # many lines there: tighter


def test_deterministic_variance_equals_the_band_integral_exactly():
    # Parseval: with fixed line amplitudes and no cropping, the sample variance is the
    # sum of the line powers, which is the exact integral of the PSD over the band.
    dx, n_min = 0.05, 2.0**-7
    n = _fft_length(40000, dx, n_min)
    spec = RoadSpec.iso(
        "D", n * dx, dx=dx, method="deterministic", coherence=Coherence("identical")
    )
    assert spec.n_samples == n
    road = generate(spec, 5)
    sp = spec.segments[0].spectrum
    expected = float(sp.band_power(spec.n_min, spec.n_max))
    assert np.var(road.left) == pytest.approx(expected, rel=1e-9)
    _, power = line_spectrum(sp, n, dx, spec.n_min, spec.n_max)
    assert power.sum() == pytest.approx(expected, rel=1e-12)


def test_random_variance_matches_the_integral_on_average():
    # 40 independent 2 km roads: the mean sample variance is within 3 standard errors
    # of the exact integral (the variance itself fluctuates: low frequencies dominate).
    spec = RoadSpec.iso("B", 2000.0)
    expected = float(spec.segments[0].spectrum.band_power(spec.n_min, spec.n_max))
    v = np.array([np.var(generate(spec, s).left) for s in range(40)])
    assert abs(v.mean() - expected) < 3 * v.std(ddof=1) / math.sqrt(v.size)
    assert v.mean() == pytest.approx(expected, rel=0.15)


def test_octave_rms_matches_theory():
    # Octave RMS from the classifier vs sqrt(Gd(n0) n0^2 (1/n_l - 1/n_u)). One 10 km road
    # spreads 0.4 dB (1 sigma) in the lowest octaves, so average 8 seeds: the mean error
    # must stay within 0.5 dB in the two lowest octaves and 0.2 dB above.
    spec = RoadSpec.iso("C", 10000.0)
    errs = []
    for seed in range(8):
        res = classify(generate(spec, seed))
        oc = res.octave.bands
        theory = np.sqrt(0.01 * 256e-6 * (1 / oc.lower - 1 / oc.upper))
        errs.append(20 * np.log10(res.octave.rms / theory))
    err = np.mean(errs, axis=0)
    assert np.all(np.abs(err[:2]) < 0.5), np.round(err, 2)
    assert np.all(np.abs(err[2:]) < 0.2), np.round(err, 2)


def test_same_seed_is_bit_identical_and_generator_input_is_reproducible():
    spec = RoadSpec(
        segments=(Segment(300, iso_class="B"), Segment(400, gd_n0=3e-4, waviness=2.3)),
        laplace=Laplace(0.5),
        events=(Pothole(100, 1.0, 0.05),),
    )
    a, b = generate(spec, 42), generate(spec, 42)
    assert np.array_equal(a.left, b.left)
    assert np.array_equal(a.right, b.right)
    assert a.seed == 42
    g1 = generate(spec, np.random.default_rng(7))
    g2 = generate(spec, np.random.default_rng(7))
    assert np.array_equal(g1.left, g2.left)
    assert g1.seed is None
    assert "seed_entropy" in g1.meta
    fresh = generate(spec, None)
    assert np.array_equal(generate(spec, fresh.seed).left, fresh.left)  # recorded seed replays


def test_different_seeds_are_uncorrelated():
    # Compare slopes (differenced heights), which are nearly white, so the sample
    # correlation of independent roads has standard deviation about 1/sqrt(N).
    spec = RoadSpec.iso("C", 5000.0)
    slopes = [np.diff(generate(spec, s).left) for s in range(4)]
    limit = 5.0 / math.sqrt(slopes[0].size)
    for i in range(4):
        for j in range(i + 1, 4):
            assert abs(np.corrcoef(slopes[i], slopes[j])[0, 1]) < limit


@pytest.mark.parametrize(
    "coherence", [Coherence(), Coherence("exponential", alpha=1.5), Coherence("independent")]
)
def test_track_coherence_matches_the_declared_model(coherence):
    spec = RoadSpec.iso("C", 20000.0, coherence=coherence, track_width=1.82)
    road = generate(spec, 3)
    f, msc = signal.coherence(road.left, road.right, fs=1 / road.dx, nperseg=4096)
    model = coherence.gamma(f, spec.track_width) ** 2
    # Third-octave averages of the estimated magnitude-squared coherence against the model:
    # ~180 effective segments give a per-bin spread <= 0.04 and a bias (1 - gamma^2)^2 / K
    # below 0.01; averaging 5-100 bins per band leaves well under 0.04.
    bands = frequency_bands(3, 0.03, 2.5)
    for lo, hi in zip(bands.lower, bands.upper, strict=True):
        sel = (f >= lo) & (f < hi)
        assert abs(msc[sel].mean() - model[sel].mean()) < 0.04, (lo, hi)


def test_identical_coherence_gives_identical_tracks():
    road = generate(RoadSpec.iso("B", 500.0, coherence=Coherence("identical")), 1)
    np.testing.assert_allclose(road.left, road.right, rtol=0, atol=1e-15)


def _bandpassed(z, dx, lo=0.5, hi=2.0):
    sos = signal.butter(4, [lo, hi], btype="bandpass", fs=1 / dx, output="sos")
    return signal.sosfiltfilt(sos, z)


def test_default_mode_is_gaussian():
    road = generate(RoadSpec.iso("C", 10000.0), 9)
    for z in (road.left, _bandpassed(road.left, road.dx)):
        k = stats.kurtosis(z, fisher=False)
        assert k == pytest.approx(3.0, abs=0.25)


@pytest.mark.parametrize("nu", [0.5, 1.0])
def test_laplace_mode_matches_its_model(nu):
    # Band-passed kurtosis ~ 3 (1 + nu); the PSD (and class) is unchanged since E[R] = 1.
    lap = Laplace(nu=nu, block_length=20.0)
    spec = RoadSpec.iso("C", 40000.0, laplace=lap)
    road = generate(spec, 4)
    k = stats.kurtosis(_bandpassed(road.left, road.dx), fisher=False)
    assert k == pytest.approx(lap.kurtosis, rel=0.15)
    res = classify(road)
    assert res.iso_class == "C"
    assert abs(db(res.gd_n0 / 256e-6)) < 1.0


def test_deterministic_amplitudes_spread_less_than_random():
    # deterministic amplitudes give "too perfect" spectra (docs/iso8608.md).
    def spread(method):
        spec = RoadSpec.iso("C", 1000.0, method=method)
        return np.std([db(classify(generate(spec, s)).gd_n0 / 256e-6) for s in range(12)])

    assert spread("deterministic") < 0.6 * spread("random")


def test_shaping_filter_psd_and_streaming():
    spec = RoadSpec.iso("C", 20000.0, method="shaping")
    road = generate(spec, 2)
    n, p = welch_psd(road.left, road.dx, 1000.0)
    bands = frequency_bands(1, 2.0**-4.5, 2.0**1.5)  # from 4x the corner up
    got = band_average(n, p, bands).psd
    target = Spectrum.from_class("C").psd(bands.centres)
    err = db(got / target)
    # analytic shaping PSD 2q/((2 pi n)^2 + a^2): -0.3 dB at 4x corner; aliasing < +0.5 dB
    assert np.all(np.abs(err) < 1.0), np.round(err, 2)
    # streamed chunks join into the same profile as one long take
    s1 = ShapingFilterStream(Spectrum.from_class("C"), 0.05, np.random.default_rng(5))
    s2 = ShapingFilterStream(Spectrum.from_class("C"), 0.05, np.random.default_rng(5))
    whole = s1.take(3000)
    parts = np.concatenate([s2.take(1000), s2.take(1500), s2.take(500)])
    np.testing.assert_array_equal(whole, parts)
    # stationary variance q/(2a) of a long stream, within 15 % (long correlation length)
    long = ShapingFilterStream(Spectrum.from_class("C"), 0.05, np.random.default_rng(6))
    assert np.var(long.take(2_000_000)) == pytest.approx(long.variance, rel=0.15)


def test_shaping_filter_refuses_other_spectra():
    with pytest.raises(ValueError, match="w = 2"):
        RoadSpec(segments=(Segment(500, iso_class="C", waviness=2.5),), method="shaping")


def test_route_segments_keep_their_class_and_heights_are_continuous():
    classes = ["A", "D", "B", "E"]
    spec = RoadSpec(segments=tuple(Segment(1000.0, iso_class=c) for c in classes))
    road = generate(spec, 8)
    bounds = spec.boundaries
    for i, c in enumerate(classes):
        part = road.slice(bounds[i] + 15, bounds[i + 1] - 15)
        assert classify(part).iso_class == c
    # No steps: around each change the largest sample-to-sample jump is no larger than
    # within the rougher neighbour (a splice would jump by ~20-35 slope sigmas).
    d = np.abs(np.diff(road.left))
    i_dx = (bounds / road.dx).astype(int)
    for k in range(1, len(classes)):
        around = d[i_dx[k] - 400 : i_dx[k] + 400].max()
        inside = max(d[i_dx[k - 1] : i_dx[k] - 400].max(), d[i_dx[k] + 400 : i_dx[k + 1]].max())
        assert around <= 1.2 * inside
        sigma = np.std(np.diff(road.left[i_dx[k] + 400 : i_dx[k + 1]]))
        assert around < 6 * max(sigma, np.std(np.diff(road.left[i_dx[k - 1] : i_dx[k] - 400])))


def test_events_are_a_separate_layer():
    hole = Pothole(position=300.0, length=1.0, depth=0.05, track="left")
    bump = Bump(position=600.0, length=4.0, height=0.08, track="both")
    with_ev = RoadSpec.iso("B", 1000.0, events=(hole, bump))
    road = generate(with_ev, 1)
    plain = generate(RoadSpec.iso("B", 1000.0), 1)
    np.testing.assert_allclose(road.base_left, plain.left, rtol=0, atol=1e-15)  # base untouched
    x = road.x
    inside = (x >= 300.0) & (x < 301.0)
    np.testing.assert_array_equal(road.event_left[inside], -0.05)  # sharp edges: a step
    assert road.event_left[~inside & (x < 500)].max() == 0.0
    assert np.all(road.event_right[x < 500] == 0.0)
    assert road.event_right.max() == pytest.approx(0.08, rel=1e-3)  # cosine bump, both tracks
    assert classify(road, layer="base").iso_class == "B"


def test_periodic_holes_bias_the_iso_fit_upward():
    # a 50 mm x 1 m hole every 100 m on class B raises the fit by about
    # +5.6 dB (one class). Measured here on 2 km; tolerance 1.5 dB.
    holes = tuple(Pothole(50.0 + 100.0 * k, 1.0, 0.05) for k in range(20))
    road = generate(RoadSpec.iso("B", 2000.0, events=holes), 3)
    base = classify(road, layer="base")
    total = classify(road, layer="total")
    assert base.iso_class == "B"
    assert db(total.gd_n0 / base.gd_n0) == pytest.approx(5.6, abs=1.5)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"segments": ()}, "at least one segment"),
        ({"segments": (Segment(100, iso_class="C"),), "dx": 0.5}, "too coarse"),
        ({"segments": (Segment(100, iso_class="C"),), "dx": -0.05}, "dx must be a positive"),
        ({"segments": (Segment(0.5, iso_class="C"),)}, "under 20 samples"),
        ({"segments": (Segment(100, iso_class="C"),), "n_min": 3.0}, "n_min < n_max"),
        ({"segments": (Segment(100, iso_class="C"),), "method": "fractal"}, "method"),
        (
            {
                "segments": (Segment(100, iso_class="C"), Segment(100, iso_class="B")),
                "transition": 0,
            },
            "crossfade",
        ),
        (
            {"segments": (Segment(100, iso_class="C"),), "events": (Pothole(99.5, 1.0, 0.05),)},
            "past the end",
        ),
    ],
)
def test_bad_specs_say_what_to_change(kwargs, match):
    with pytest.raises(ValueError, match=match):
        RoadSpec(**kwargs)


@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: Segment(-5.0, iso_class="C"), "positive number of metres"),
        (lambda: Segment(100.0, iso_class="Q"), "unknown ISO 8608 road class"),
        (lambda: Segment(100.0), "exactly one of iso_class"),
        (lambda: Segment(100.0, iso_class="C", gd_n0=1e-4), "exactly one of iso_class"),
        (lambda: Pothole(10.0, 1.0, -0.05), "depth must be a positive"),
        (lambda: Laplace(nu=0.0), "nu must be positive"),
        (lambda: generate(RoadSpec.iso("C", 100.0), -3), "non-negative integer"),
    ],
)
def test_bad_inputs_raise_clear_errors(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_laplace_stream_is_chunk_invariant_and_heavy_tailed():
    sp, lap = Spectrum.from_class("C"), Laplace(nu=1.0, block_length=20.0)
    whole = ShapingFilterStream(sp, 0.05, np.random.default_rng(1), laplace=lap).take(6000)
    s = ShapingFilterStream(sp, 0.05, np.random.default_rng(1), laplace=lap)
    parts = np.concatenate([s.take(1234), s.take(3000), s.take(1766)])
    np.testing.assert_array_equal(whole, parts)
    long = ShapingFilterStream(sp, 0.05, np.random.default_rng(2), laplace=lap).take(800_000)
    k = stats.kurtosis(_bandpassed(long, 0.05), fisher=False)
    assert k == pytest.approx(lap.kurtosis, rel=0.15)  # 3 (1 + nu) = 6

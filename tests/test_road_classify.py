"""Ground-truth ISO 8608 classification: band averaging, fits, Welch, guards."""

import math

import numpy as np
import pytest

from truckroad_sim.road import (
    RoadSpec,
    Segment,
    band_average,
    classify,
    fit_line,
    frequency_bands,
    generate,
    welch_psd,
)


def test_band_average_of_a_known_psd_is_exact():
    # A piecewise-constant PSD with lines every dn: the band average is the overlap-
    # weighted mean, computed by hand here for a band that splits lines at both edges.
    dn = 0.01
    n = np.arange(0, 101) * dn
    psd = 1.0 + n  # line i represents [n_i - dn/2, n_i + dn/2]
    bands = frequency_bands(1, 0.15, 0.5)  # one octave, centred 0.25: [0.1768, 0.3536]
    res = band_average(n, psd, bands)
    lo, hi = bands.lower[0], bands.upper[0]
    total = 0.0
    for ni, gi in zip(n, psd, strict=True):
        overlap = max(0.0, min(hi, ni + dn / 2) - max(lo, ni - dn / 2))
        total += gi * overlap
    assert res.psd[0] == pytest.approx(total / (hi - lo), rel=1e-12)
    assert res.lines[0] == pytest.approx((hi - lo) / dn)


def test_band_average_of_a_white_psd_and_parseval():
    # White noise: Welch PSD integrates to the variance; band average of a flat PSD is flat.
    rng = np.random.default_rng(0)
    z = rng.standard_normal(2**16) * 0.01
    n, p = welch_psd(z, 0.05, 50.0, detrend="constant")
    dn = n[1] - n[0]
    assert np.sum(p) * dn == pytest.approx(np.var(z), rel=0.02)  # Parseval (Hann, ~4 % scatter)
    bv = band_average(n, p, frequency_bands(3, 0.1, 9.0))
    expected = 2 * 0.01**2 * 0.05  # one-sided white PSD 2 sigma^2 dx
    np.testing.assert_allclose(bv.psd, expected, rtol=0.25)


def test_fit_recovers_an_exact_power_law():
    for w in (1.8, 2.0, 2.6):
        bands = frequency_bands(3)
        g = 300e-6 * (bands.centres / 0.1) ** -w
        from truckroad_sim.road.classify import BandValues

        bv = BandValues(bands, g, np.full(len(bands), 50.0))
        free = fit_line(bv, waviness=None)
        assert free.gd_n0 == pytest.approx(300e-6, rel=1e-10)
        assert free.waviness == pytest.approx(w, rel=1e-10)
        fixed = fit_line(bv)
        if w == 2.0:
            assert fixed.gd_n0 == pytest.approx(300e-6, rel=1e-12)


def test_free_fit_finds_the_generated_waviness():
    for w in (1.7, 2.0, 2.8):
        road = generate(RoadSpec(segments=(Segment(10000.0, gd_n0=256e-6, waviness=w),)), 1)
        res = classify(road, fit_bands="third")
        assert res.free_fit.waviness == pytest.approx(w, abs=0.08)
        assert res.free_fit.gd_n0 == pytest.approx(256e-6, rel=0.15)


def test_classify_arrays_tracks_and_layers():
    road = generate(RoadSpec.iso("D", 1500.0), 2)
    a = classify(road.left, dx=road.dx)
    b = classify(road, track="left")
    assert a.gd_n0 == b.gd_n0
    both = classify(road, track="mean")
    assert both.iso_class == "D"
    assert min(classify(road, track="right").gd_n0, b.gd_n0) <= both.gd_n0 * (1 + 1e-12)
    with pytest.raises(ValueError, match="needs dx"):
        classify(road.left)


def test_short_records_leave_out_unresolved_bands_with_a_reason():
    road = generate(RoadSpec.iso("C", 120.0), 4)
    res = classify(road)
    assert res.fit_range[0] > 0.011  # the lowest octave needs a longer record
    joined = " ".join(res.warnings)
    assert "left out of the fit" in joined
    assert "under 500 m" in joined
    assert res.iso_class in ("B", "C", "D")


def test_too_coarse_sampling_is_reported():
    # dx = 0.25 m: Nyquist 2 cycles/m, so the top octave [1.41, 2.83] is not measurable
    road = generate(RoadSpec.iso("C", 2000.0, dx=0.25, n_max=1.9), 1)
    res = classify(road)
    assert any("Nyquist" in w for w in res.warnings)
    assert res.iso_class == "C"


def test_welch_guards():
    with pytest.raises(ValueError, match="does not fit"):
        welch_psd(np.zeros(100), 0.05, 100.0)
    with pytest.raises(ValueError, match="at least 4"):
        welch_psd(np.zeros(2), 0.05)


def test_summary_and_dict_carry_units():
    res = classify(generate(RoadSpec.iso("B", 1000.0), 1))
    text = res.summary()
    assert "class B" in text
    assert "m^3" in text
    assert "RMS [mm]" in text
    d = res.to_dict()
    assert d["iso_class"] == "B"
    assert len(d["octave_rms_m"]) == 8
    assert d["gd_n0_db_re_1e-6_m3"] == pytest.approx(10 * math.log10(d["gd_n0_m3"] / 1e-6))

"""ISO 8608 class table, lookup, spectra and bands: exact values."""

import itertools
import math

import numpy as np
import pytest
from scipy import integrate

from truckroad_sim.road import (
    CLASS_NAMES,
    ISO_BAND,
    Spectrum,
    band_variance,
    class_from_gd,
    class_table,
    frequency_bands,
    road_class,
)

# ISO 8608 table 1, geometric means of Gd(n0) in 1e-6 m^3 (exact integers).
ISO_MEANS = {"A": 16, "B": 64, "C": 256, "D": 1024, "E": 4096, "F": 16384, "G": 65536, "H": 262144}


def test_class_table_is_exact():
    table = class_table()
    assert [c.name for c in table] == list(CLASS_NAMES) == list(ISO_MEANS)
    for k, c in enumerate(table):
        assert c.index == k
        assert c.gd_mean == ISO_MEANS[c.name] * 1e-6
        assert c.nominal_lower == 0.5 * c.gd_mean
        assert c.nominal_upper == 2.0 * c.gd_mean
    # contiguous limits: upper of one class is the lower of the next, exactly
    for a, b in itertools.pairwise(table):
        assert a.gd_upper == b.gd_lower
    assert table[0].gd_lower == 0.0
    assert table[-1].gd_upper == math.inf
    # +/- 3.01 dB limits
    assert 10 * math.log10(table[2].gd_upper / table[2].gd_mean) == pytest.approx(3.0103, abs=1e-4)


@pytest.mark.parametrize("k", range(1, 8))
def test_class_lookup_at_and_near_boundaries(k):
    boundary = 32.0 * 4.0 ** (k - 1) * 1e-6  # lower limit of class k
    assert class_from_gd(boundary).name == CLASS_NAMES[k]  # lower limit inclusive
    assert class_from_gd(np.nextafter(boundary, 0)).name == CLASS_NAMES[k - 1]
    assert class_from_gd(boundary * (1 + 1e-9)).name == CLASS_NAMES[k]
    assert class_from_gd(boundary * (1 - 1e-9)).name == CLASS_NAMES[k - 1]


def test_class_lookup_extremes_and_means():
    assert class_from_gd(1e-30).name == "A"
    assert class_from_gd(1.0).name == "H"
    for c in class_table():
        assert class_from_gd(c.gd_mean) == c
        assert road_class(c.name.lower()) == c


@pytest.mark.parametrize("bad", [0.0, -1e-6, math.nan, math.inf])
def test_class_lookup_rejects_non_positive(bad):
    with pytest.raises(ValueError, match="positive finite"):
        class_from_gd(bad)


@pytest.mark.parametrize("bad", ["I", "", "AB", 3, None])
def test_unknown_class_names_the_allowed_letters(bad):
    with pytest.raises(ValueError, match="A, B, C, D, E, F, G, H"):
        road_class(bad)


def test_octave_and_third_octave_bands_match_the_standard():
    oc = frequency_bands(1)
    np.testing.assert_allclose(oc.centres, 2.0 ** np.arange(-6, 2), rtol=1e-15)
    assert oc.lower[0] == pytest.approx(ISO_BAND[0], rel=1e-14)
    assert oc.upper[-1] == pytest.approx(ISO_BAND[1], rel=1e-14)
    np.testing.assert_allclose(oc.width, 0.7071 * oc.centres, rtol=1e-4)
    th = frequency_bands(3)
    assert len(th) == 24
    np.testing.assert_allclose(th.centres, 2.0 ** (np.arange(-19, 5) / 3), rtol=1e-14)
    np.testing.assert_allclose(th.width, 0.2316 * th.centres, rtol=1e-3)
    np.testing.assert_allclose(th.upper[:-1], th.lower[1:], rtol=1e-14)  # contiguous
    with pytest.raises(ValueError, match="octave"):
        frequency_bands(2)


@pytest.mark.parametrize(("shape", "w"), [("iso", 2.0), ("iso", 1.7), ("iso", 3.0), ("bent", 2.0)])
def test_band_power_is_the_integral_of_the_psd(shape, w):
    sp = Spectrum(256e-6, w, shape)
    for lo, hi in [(0.011, 2.83), (0.05, 0.1), (0.1, 1.0 / (2 * math.pi)), (0.12, 0.9)]:
        numeric, _ = integrate.quad(sp.psd, lo, hi, limit=200, points=[1 / (2 * math.pi)])
        assert float(sp.band_power(lo, hi)) == pytest.approx(numeric, rel=1e-10)


def test_iso_rms_over_the_classification_band():
    # w = 2: sigma^2 = Gd(n0) n0^2 (1/n_l - 1/n_u) over 0.011-2.83 cycles/m: A 3.8 ... H 486 mm
    expected_mm = [3.8, 7.6, 15.2, 30.4, 60.8, 121.5, 243, 486]
    for c, mm in zip(class_table(), expected_mm, strict=True):
        rms = math.sqrt(band_variance(c.gd_mean, *ISO_BAND))
        assert rms * 1e3 == pytest.approx(mm, rel=0.01)
        # closed form for w = 2: Gd(n0) n0^2 (1/n_l - 1/n_u)
        assert rms**2 == pytest.approx(c.gd_mean * 0.01 * (1 / ISO_BAND[0] - 1 / ISO_BAND[1]))


def test_bent_spectrum_is_continuous_with_the_declared_slopes():
    sp = Spectrum.from_class("C", shape="bent")
    knee = 1 / (2 * math.pi)
    below, above = sp.psd([knee * (1 - 1e-9), knee * (1 + 1e-9)])
    assert below == pytest.approx(above, rel=1e-8)
    slope_lo = math.log(sp.psd(0.05) / sp.psd(0.1)) / math.log(0.05 / 0.1)
    slope_hi = math.log(sp.psd(0.5) / sp.psd(1.0)) / math.log(0.5 / 1.0)
    assert slope_lo == pytest.approx(-2.0)
    assert slope_hi == pytest.approx(-1.5)
    assert "not ISO" in sp.label


def test_spectrum_validation():
    with pytest.raises(ValueError, match="positive number in m"):
        Spectrum(-1e-6)
    with pytest.raises(ValueError, match="waviness"):
        Spectrum(1e-6, waviness=9.0)
    with pytest.raises(ValueError, match="shape"):
        Spectrum(1e-6, shape="wavy")

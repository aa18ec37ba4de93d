"""Classification of roads the project's generator did not make, and of bad arguments.

The independent generator here is the textbook ISO 8608 sine sum (lines every 1/L with
amplitude sqrt(2 Gd(n) dn) and uniform random phases), evaluated directly in x: no FFT
and nothing shared with :mod:`truckroad_sim.road.generate`.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from truckroad_sim.road import ISO_BAND, RoadSpec, classify, generate

GD_C = 256e-6  # class C mean [m^3]


def sine_sum(gd_n0: float, w: float, length: float, dx: float, seed: int) -> np.ndarray:
    """Heights [m] of an ISO 8608 sine-sum road over the ISO band, sampled every dx."""
    rng = np.random.default_rng(seed)
    x = np.arange(round(length / dx)) * dx
    dn = 1.0 / length
    n = np.arange(math.ceil(ISO_BAND[0] / dn), math.floor(ISO_BAND[1] / dn) + 1) * dn
    amp = np.sqrt(2.0 * gd_n0 * (n / 0.1) ** -w * dn)
    phase = rng.uniform(0.0, 2.0 * math.pi, n.size)
    z = np.zeros_like(x)
    for k in range(0, n.size, 256):  # chunks keep the (lines x samples) block small
        arg = 2.0 * math.pi * n[k : k + 256, None] * x[None, :] + phase[k : k + 256, None]
        z += (amp[k : k + 256, None] * np.cos(arg)).sum(axis=0)
    return z


def _db(ratio: float) -> float:
    return 10.0 * math.log10(ratio)


@pytest.mark.parametrize(("w", "dx"), [(2.0, 0.05), (2.0, 0.1), (1.5, 0.05), (2.5, 0.05)])
def test_independent_sine_sum_roads_are_recovered(w, dx):
    # Oracle: the w = 2 level is off by 10 (2 - w) log10(n_g / n0) dB, n_g = 2^-2.5 for
    # the ISO octaves (module docstring); the free fit finds w and Gd(n0). Tolerances:
    # 0.75 dB and 0.15 in w are about 3.5 seed-to-seed standard deviations on 1 km
    # (0.15-0.22 dB, 0.03 measured on 8 seeds at each setting).
    z = sine_sum(GD_C, w, 1000.0, dx, seed=11)
    res = classify(z, dx=dx)
    expected_db = 10.0 * (2.0 - w) * math.log10(2.0**-2.5 / 0.1)
    assert _db(res.gd_n0 / GD_C) == pytest.approx(expected_db, abs=0.75)
    assert res.free_fit.waviness == pytest.approx(w, abs=0.15)
    assert _db(res.free_fit.gd_n0 / GD_C) == pytest.approx(0.0, abs=0.75)
    assert res.iso_class == "C"


def test_a_fit_range_beyond_the_iso_band_uses_the_bands_it_asks_for():
    # It used to be cut silently to the 8 ISO octaves, while the estimator's Method 1
    # extends its bands to its fit range: truth and estimate then fitted other bands.
    road = generate(RoadSpec.iso("C", 3000.0, dx=0.1), 2)
    res = classify(road, fit_range=(2.0**-7.5, ISO_BAND[1]))
    assert res.fit.used.sum() == 9
    assert res.fit_range[0] == pytest.approx(2.0**-7.5, rel=1e-12)
    assert res.octave.centres[0] == pytest.approx(2.0**-7, rel=1e-12)
    assert classify(road).fit.used.sum() == 8  # the default is unchanged


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"layer": "bse"}, r"layer 'bse': use 'total' or 'base'"),
        ({"fit_bands": "tenth"}, r"fit_bands 'tenth': use 'octave' or 'third'"),
        ({"track": "both"}, r"track 'both': use 'left' or 'right' or 'mean'"),
        ({"fit_range": (1.0, 0.1)}, r"fit_range \(1\.0, 0\.1\): need 0 < lo < hi"),
        ({"fit_range": (0.0, math.inf)}, r"need 0 < lo < hi < inf"),
        ({"fit_range": (0.3, 0.4)}, r"0\.3 \.\. 0\.4 cycles/m holds no whole octave band"),
        ({"segment_length": math.nan}, r"segment_length must be a number of metres, got nan"),
    ],
)
def test_bad_arguments_are_named(kwargs, match):
    # Typos used to pass silently (layer -> 'total', fit_bands -> 'third') or fail with
    # unrelated messages (ZeroDivisionError, "cannot convert float NaN to integer").
    road = generate(RoadSpec.iso("C", 200.0), 1)
    with pytest.raises(ValueError, match=match):
        classify(road, **kwargs)


def test_flat_and_undefined_profiles_say_what_is_wrong():
    with pytest.raises(ValueError, match="flat in the fit bands"):
        classify(np.zeros(20000), dx=0.05)
    z = sine_sum(GD_C, 2.0, 200.0, 0.05, 1)
    z[40] = np.nan
    with pytest.raises(ValueError, match=r"1 NaN or inf value\(s\), first at sample 40 \(x = 2 m"):
        classify(z, dx=0.05)


def test_heights_in_mm_are_flagged():
    # A class A road (the smoothest) in mm is 60 dB up: 18 dB above class H's mean.
    road = generate(RoadSpec.iso("A", 500.0), 3)
    assert not any("mm instead of m" in w for w in classify(road).warnings)
    res = classify(road.left * 1000.0, dx=road.dx)
    (flag,) = [w for w in res.warnings if "mm instead of m" in w]
    assert "in m it would be class A" in flag

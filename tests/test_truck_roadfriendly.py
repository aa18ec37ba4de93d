"""Road-friendly suspension (EU Directive 96/53/EC Annex II): drop test of the drive axle."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.vehicle import THESIS_QUARTER_CAR, Damper, preset, thesis
from truckroad_sim.vehicle.roadfriendly import MAX_FREQUENCY, MIN_DAMPING_RATIO, drop_test

LADEN_PRESETS = ("laden_40t",)


def _quarter_car_body_mode(c: float) -> tuple[float, float]:
    """Damped frequency [Hz] and damping ratio of the thesis quarter car's body mode."""
    q = THESIS_QUARTER_CAR
    ms, mus, ks, kt = q["ms"], q["mus"], q["ks"], q["kt"]
    a = np.array(
        [
            [0, 1, 0, 0],
            [-ks / ms, -c / ms, ks / ms, c / ms],
            [0, 0, 0, 1],
            [ks / mus, c / mus, -(ks + kt) / mus, -c / mus],
        ]
    )
    ev = np.linalg.eigvals(a)
    body = ev[(ev.imag > 0) & (ev.imag < 2 * np.pi * 4)][0]
    return float(body.imag / (2 * np.pi)), float(-body.real / abs(body))


@pytest.mark.parametrize("scale", [1 / 3, 1.0])
def test_drop_test_reads_the_linear_quarter_car_exactly(scale: float) -> None:
    """Oracle for the method: the thesis rear corner (linear bellows, symmetric damper) is
    the quarter car; the transient's decrement gives its body-mode damping within 1 %."""
    c = THESIS_QUARTER_CAR["c"] * scale
    r = drop_test(thesis().with_(damper_rear=Damper(c, c), linear_bellows=True))
    fd, zeta = _quarter_car_body_mode(c)
    assert r.frequency == pytest.approx(fd, rel=0.01)
    assert r.damping_ratio == pytest.approx(zeta, rel=0.01)
    assert r.damping_ratio_fit == pytest.approx(zeta, rel=0.01)


@pytest.mark.parametrize("name", LADEN_PRESETS)
def test_laden_drive_axle_is_road_friendly(name: str) -> None:
    """Annex II at the laden load: f <= 2.0 Hz, mean damping ratio >= 20 % (80 mm drop
    at 5 km/h), by the decrement and by the fit."""
    r = drop_test(name)
    assert r.frequency <= MAX_FREQUENCY
    assert r.natural_frequency <= MAX_FREQUENCY
    assert r.damping_ratio >= MIN_DAMPING_RATIO
    assert r.damping_ratio_fit >= MIN_DAMPING_RATIO
    assert r.passes


def test_the_test_fails_the_old_soft_damper() -> None:
    """The previous rear damper (25/8 kNs/m, blow-off at 0.2 m/s) fails at the laden load
    (mean damping ratio about 0.13): the check can fail."""
    p = preset("laden_40t").with_(
        damper_rear=Damper(rebound=25e3, compression=8e3, knee_velocity=0.2)
    )
    r = drop_test(p)
    assert r.damping_ratio < MIN_DAMPING_RATIO
    assert not r.passes


def test_unladen_is_overdamped_by_the_same_fixed_damper() -> None:
    """One fixed damper sized for the laden load leaves the light unladen rear end
    without a free oscillation (damping above critical), as on real tractors."""
    r = drop_test("unladen")
    assert r.damping_ratio > 1.0 or r.peaks.size < 3

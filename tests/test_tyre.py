"""Tyre footprint (effective road profile) against the geometric bounds, and tyre damping."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.vehicle.tyre import (
    HEAVY_TRUCK_TYRE_DAMPING,
    TyreFootprint,
    cam_contour,
    effective_profile,
    rigid_wheel_depth,
    tyre_ctrl,
)

R = 0.506  # rear tyre radius of the presets [m]
DX = 0.001  # fine grid so the discrete cam is within ~1 um of the continuous one


def _hole(length: float, depth: float, n: int = 4001) -> np.ndarray:
    x = (np.arange(n) - n // 2) * DX
    return np.where(np.abs(x) < length / 2, -depth, 0.0)


def test_point_contact_is_the_road():
    h = np.random.default_rng(0).normal(size=500) * 0.01
    out = effective_profile(h, 0.05, R, TyreFootprint())
    assert np.array_equal(out, h) and out is not h


@pytest.mark.parametrize("length", [0.10, 0.20, 0.40])
def test_rigid_cam_sinks_the_geometric_depth(length):
    # A deep hole shorter than the wheel: the rigid wheel rests on both edges and sinks
    # exactly R - sqrt(R^2 - (L/2)^2) (analytic), never to the bottom.
    d = float(rigid_wheel_depth(length, R))
    eff = effective_profile(_hole(length, 0.2), DX, R, TyreFootprint(model="rigid"))
    assert -eff.min() == pytest.approx(d, rel=2e-2, abs=2e-6)
    assert d < 0.2


def test_shallow_hole_is_followed_to_its_bottom():
    # The thesis-style sharp-edged hole, 0.6 m x 50 mm: longer than the footprint, so the
    # wheel reaches the bottom, but the edges become circular-arc ramps instead of steps.
    eff = effective_profile(_hole(0.6, 0.05), DX, R, TyreFootprint(model="rigid"))
    assert eff.min() == pytest.approx(-0.05, abs=1e-9)
    # steepest effective slope at the far edge: the circle's slope where it touches the
    # edge at depth 0.05, dz/ds = s / sqrt(R^2 - s^2) with s = sqrt(R^2 - (R - 0.05)^2)
    s = np.sqrt(R**2 - (R - 0.05) ** 2)
    slope = np.abs(np.diff(eff)).max() / DX
    assert slope == pytest.approx(s / np.sqrt(R**2 - s**2), rel=0.02)
    assert np.abs(np.diff(_hole(0.6, 0.05))).max() / DX > 40  # the road itself: a step


@pytest.mark.parametrize("length", [0.05, 0.10, 0.15])
def test_tandem_halves_holes_shorter_than_the_cam_spacing(length):
    fp = TyreFootprint(model="tandem")
    assert length < fp.tandem_spacing
    d = float(rigid_wheel_depth(length, R))
    eff = effective_profile(_hole(length, 0.2), DX, R, fp)
    # only one cam is over the hole at a time: half the rigid depth, reached exactly
    assert -eff.min() == pytest.approx(d / 2, rel=3e-2, abs=2e-6)


def test_tandem_envelopes_a_short_cleat():
    # 20 mm x 20 mm cleat: the point contact climbs 20 mm. A rigid cam at distance u from
    # the cleat centre rises max(0, h - z(|u| - w/2)) (circle contour z); the tandem is the
    # mean of two cams l_s apart, maximal with the cleat midway: well below h.
    fp = TyreFootprint(model="tandem")
    h, w, ls = 0.02, 0.02, fp.tandem_spacing
    cleat = -_hole(w, h)
    eff = effective_profile(cleat, DX, R, fp)
    half = (np.count_nonzero(cleat) - 1) / 2 * DX  # top of the sampled cleat

    def lift(u):
        s = np.clip(np.abs(u) - half, 0.0, R)
        return np.maximum(h - (R - np.sqrt(R**2 - s**2)), 0.0)

    x = np.linspace(-0.5, 0.5, 20001)
    expected = 0.5 * (lift(x - ls / 2) + lift(x + ls / 2))
    assert eff.max() == pytest.approx(expected.max(), rel=2e-3)
    assert eff.max() < 0.75 * h
    assert eff.min() >= 0.0
    # the response starts before the cleat: the leading cam touches it sqrt(2Rh) ahead
    first = np.flatnonzero(eff > 1e-6)[0]
    reach = ls / 2 + np.sqrt(R**2 - (R - h) ** 2) + half
    assert (cleat.size // 2 - first) * DX == pytest.approx(reach, abs=3 * DX)


def test_long_waves_pass_unchanged():
    # 10 m wavelength, 10 mm amplitude (ISO 8608 range of a truck's body modes): the cams
    # follow within 1 % of the amplitude.
    x = np.arange(20000) * DX * 5
    h = 0.01 * np.sin(2 * np.pi * x / 10.0)
    for model in ("rigid", "tandem"):
        eff = effective_profile(h, DX * 5, R, TyreFootprint(model=model))
        inner = slice(2000, -2000)
        assert np.abs(eff[inner] - h[inner]).max() < 1e-4


def test_stacked_tracks_and_bad_input():
    h = np.random.default_rng(1).normal(size=(2, 300)) * 0.005
    fp = TyreFootprint(model="tandem")
    both = effective_profile(h, 0.01, R, fp)
    assert np.array_equal(both[1], effective_profile(h[1], 0.01, R, fp))
    with pytest.raises(ValueError, match="dx"):
        effective_profile(h, 0.0, R, fp)
    with pytest.raises(ValueError, match="model"):
        TyreFootprint(model="flexible")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="contact_length"):
        TyreFootprint(contact_length=-0.1)


def test_cam_contour_is_the_circle():
    s = np.linspace(-R, R, 11)
    assert np.allclose(cam_contour(s, R, R, 2.0), R - np.sqrt(R**2 - s**2))
    assert np.isinf(cam_contour(1.1 * R, R, R, 2.0))


def test_tyre_ctrl_makes_damping_relative():
    # F = kt (ctrl - x) - ct x_dot with ctrl = r + ct/kt r_dot is kt (r - x) + ct (r_dot - x_dot)
    kt, ct = 1.7e6, HEAVY_TRUCK_TYRE_DAMPING["rear"]
    r, rd, x, xd = 0.01, 0.3, 0.004, -0.1
    u = tyre_ctrl(np.array([r]), np.array([rd]), kt, ct)
    assert kt * (u[0] - x) - ct * xd == pytest.approx(kt * (r - x) + ct * (rd - xd), rel=1e-12)
    # without tyre damping the control is the road height itself
    np.testing.assert_array_equal(tyre_ctrl(np.array([r]), np.array([rd]), kt, 0.0), [r])
    # about 5 % of critical wheel-hop damping (rear: 1.7 MN/m, 600 kg per side)
    assert ct / (2 * np.sqrt(kt * 600.0)) == pytest.approx(0.05, abs=0.005)


def test_switches_round_trip_through_the_parameter_dict():
    from truckroad_sim.vehicle import VehicleParams, preset
    from truckroad_sim.vehicle.air import AirSupply
    from truckroad_sim.vehicle.longitudinal import Longitudinal

    p = preset("laden_40t").with_(
        tyre_footprint=TyreFootprint(model="tandem", contact_length=0.25),
        air=AirSupply(enabled=True, initial_pressure=9e5),
        longitudinal=Longitudinal(enabled=True, anti_dive=0.2),
    )
    assert VehicleParams.from_dict(p.to_dict()) == p
    bad = p.to_dict()
    bad["tyre_footprint"]["radius"] = 0.5
    with pytest.raises(Exception, match="radius"):
        VehicleParams.from_dict(bad)

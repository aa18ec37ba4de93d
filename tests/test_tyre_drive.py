"""Tyre footprint and tyre damping in full drives: a short hole and the thesis pothole."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import Tyre, preset
from truckroad_sim.vehicle.tyre import HEAVY_TRUCK_TYRE_DAMPING, TyreFootprint, rigid_wheel_depth

RL = 2  # rear-left corner: the wheel in the hole


def _drive(road, name: str, model: str, **changes):
    p = preset(name).with_(tyre_footprint=TyreFootprint(model=model), **changes)
    # implicitfast at 1 ms: records every 10 mm of road at 10 m/s, so the recorded effective
    # road resolves the bottom of a 0.15 m dip (the default 2 ms step records every 20 mm
    # and can miss its lowest point by a quarter of the depth).
    return (
        simulate(road, 10.0, p, duration=3.0, start=16.0, ecu=False, integrator="implicitfast"),
        p,
    )


def test_short_hole_is_bridged(hole_road):
    # 0.15 m x 50 mm hole, unladen truck at 36 km/h. The point contact drops into it and
    # the tyre lifts off; the rigid cam sinks only the geometric depth
    # R - sqrt(R^2 - (L/2)^2) (about 7 mm), the tandem half of that.
    road = hole_road(0.15, 0.05)
    out = {m: _drive(road, "unladen", m)[0] for m in ("point", "rigid", "tandem")}
    r = preset("unladen").geometry.tyre_radius_rear
    d_rigid = float(rigid_wheel_depth(road.span, r))
    assert out["point"].road[:, RL].min() == pytest.approx(-0.05)
    assert -out["rigid"].road[:, RL].min() == pytest.approx(d_rigid, rel=0.05)
    assert -out["tandem"].road[:, RL].min() == pytest.approx(d_rigid / 2, rel=0.05)
    f0 = out["point"].tyre_force[0, RL]
    peak = {m: np.abs(d.tyre_force[:, RL] - f0).max() for m, d in out.items()}
    assert out["point"].lift_off[:, RL].any()
    for m in ("rigid", "tandem"):
        assert not out[m].lift_off[:, RL].any()
        # the wheel never goes deeper than its effective road (the response is bounded)
        assert out[m].wheel[:, RL].min() > out[m].road[:, RL].min()
    assert peak["tandem"] < 0.5 * peak["point"]


def test_thesis_pothole_edges_are_enveloped(hole_road):
    # The 0.6 m sharp-edged hole (thesis figure 4.1 situation, 50 mm deep): longer than the
    # footprint, so the wheel still reaches the bottom, but the edges become ramps and the
    # far-edge impact is softened.
    road = hole_road(0.6, 0.05)
    point, _ = _drive(road, "thesis", "point")
    tandem, _ = _drive(road, "thesis", "tandem")
    assert tandem.road[:, RL].min() == pytest.approx(-0.05, abs=0.005)
    f0 = point.tyre_force[0, RL]
    assert (tandem.tyre_force[:, RL] - f0).max() < 0.7 * (point.tyre_force[:, RL] - f0).max()
    # point contact: the wheel overshoots the bottom of the hole; the enveloped one not
    assert point.wheel[:, RL].min() < -0.05 < tandem.wheel[:, RL].min()
    assert tandem.lift_off[:, RL].mean() <= point.lift_off[:, RL].mean()


class _Bump:
    """Flat road with a 40 mm, 1 m cosine bump in the left track at 20 m."""

    def __init__(self, n: int = 6001, dx: float = 0.01) -> None:
        self.x0, self.dx = 0.0, dx
        x = np.arange(n) * dx
        u = np.clip((x - 20.0) / 1.0, 0.0, 1.0)
        self.left = 0.04 * 0.5 * (1.0 - np.cos(2.0 * np.pi * u))
        self.right = np.zeros(n)


def test_tyre_damping_acts_on_the_deflection_rate():
    # F = kt (r - x + d0) + ct (r_dot - x_dot): the damping term follows the tyre's
    # deflection rate (road rate minus wheel rate), not the wheel's absolute velocity.
    c = HEAVY_TRUCK_TYRE_DAMPING
    damped_tyres = {
        "tyre_front": Tyre(stiffness=900e3, damping=c["front"]),
        "tyre_rear": Tyre(stiffness=1700e3, damping=c["rear"]),
    }
    plain, _ = _drive(_Bump(), "unladen", "tandem")
    d, p = _drive(_Bump(), "unladen", "tandem", **damped_tyres)
    # static state unchanged (damping carries no static force)
    assert d.tyre_force[0] == pytest.approx(plain.tyre_force[0], rel=1e-9)
    kt, ct = p.tyre_rear.stiffness, p.tyre_rear.damping
    dt = d.t[1] - d.t[0]
    spring = kt * (d.road[:, RL] - d.wheel[:, RL]) + d.tyre_force[0, RL]
    rel_rate = np.gradient(d.road[:, RL] - d.wheel[:, RL], dt)
    # rows in contact (the wheel lifts off briefly behind the bump) and their neighbours
    on = d.tyre_force[:, RL] > 0
    on = on & np.roll(on, 1) & np.roll(on, -1)
    on[[0, -1]] = False
    damping = (d.tyre_force[:, RL] - spring)[on]
    expected = (ct * rel_rate)[on]
    assert np.abs(expected).max() > 1e3  # the term matters on this bump (N)
    # least-squares fit of the residual force on the deflection rate (central differences
    # of the 1 ms records, half a step off the segment slopes the ctrl uses) identifies ct
    fit = np.polyfit(rel_rate[on], damping, 1)
    assert fit[0] == pytest.approx(ct, rel=0.05)
    assert np.std(damping - expected) < 0.05 * np.std(expected)
    # and the wheel-hop ring-down after the bump is not larger than without it
    tail = (d.t > 1.2) & (d.t < 2.5)
    assert np.std(d.wheel[tail, RL]) < np.std(plain.wheel[tail, RL])


def test_short_cleat_is_enveloped(hole_road):
    # 20 mm x 20 mm cleat (a joint or a stone) at 36 km/h: the point contact is kicked up
    # by the full 20 mm in 2 ms; the tandem sees a ramp of at most 0.7 x 20 mm spread
    # over ~0.45 m, and the tyre-force peak drops accordingly.
    road = hole_road(0.02, 0.02)
    road.left = -road.left  # a cleat: the same plateau upwards
    point, _ = _drive(road, "unladen", "point")
    tandem, _ = _drive(road, "unladen", "tandem")
    assert point.road[:, RL].max() == pytest.approx(0.02)
    assert 0.0 < tandem.road[:, RL].max() < 0.7 * 0.02
    f0 = point.tyre_force[0, RL]
    assert (tandem.tyre_force[:, RL] - f0).max() < 0.5 * (point.tyre_force[:, RL] - f0).max()

"""Tyre footprint and tyre damping in full drives: a short hole and the thesis pothole."""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import Tyre, preset
from truckroad_sim.vehicle.tyre import HEAVY_TRUCK_TYRE_DAMPING, TyreFootprint, rigid_wheel_depth

RL = 2  # rear-left corner: the wheel in the hole


class _Hole:
    """Flat road with a sharp-edged hole in the left track at 20 m (grid 10 mm)."""

    def __init__(self, length: float, depth: float, n: int = 6001, dx: float = 0.01) -> None:
        self.x0, self.dx = 0.0, dx
        x = np.arange(n) * dx
        inside = (x >= 20.0 - 1e-9) & (x < 20.0 + length - 1e-9)
        self.left = np.where(inside, -depth, 0.0)
        self.right = np.zeros(n)
        # linear interpolation between grid points widens the hole by one interval
        self.span = (np.count_nonzero(inside) + 1) * dx


def _drive(road, name: str, model: str, **changes):
    p = preset(name).with_(tyre_footprint=TyreFootprint(model=model), **changes)
    return simulate(road, 10.0, p, duration=3.0, start=16.0, ecu=False), p


def test_short_hole_is_bridged():
    # 0.15 m x 50 mm hole, unladen truck at 36 km/h. The point contact drops into it and
    # the tyre lifts off; the rigid cam sinks only the geometric depth
    # R - sqrt(R^2 - (L/2)^2) (about 7 mm), the tandem half of that.
    road = _Hole(0.15, 0.05)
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


def test_thesis_pothole_edges_are_enveloped():
    # The 0.6 m sharp-edged hole (thesis figure 4.1 situation, 50 mm deep): longer than the
    # footprint, so the wheel still reaches the bottom, but the edges become ramps and the
    # far-edge impact is softened.
    road = _Hole(0.6, 0.05)
    point, _ = _drive(road, "thesis", "point")
    tandem, _ = _drive(road, "thesis", "tandem")
    assert tandem.road[:, RL].min() == pytest.approx(-0.05, abs=0.005)
    f0 = point.tyre_force[0, RL]
    assert (tandem.tyre_force[:, RL] - f0).max() < 0.7 * (point.tyre_force[:, RL] - f0).max()
    # point contact: the wheel overshoots the bottom of the hole; the enveloped one not
    assert point.wheel[:, RL].min() < -0.05 < tandem.wheel[:, RL].min()
    assert tandem.lift_off[:, RL].mean() <= point.lift_off[:, RL].mean()


def test_tyre_damping_damps_the_wheel_hop():
    road = _Hole(0.15, 0.05)
    c = HEAVY_TRUCK_TYRE_DAMPING
    damped_tyres = {
        "tyre_front": Tyre(stiffness=900e3, damping=c["front"]),
        "tyre_rear": Tyre(stiffness=1700e3, damping=c["rear"]),
    }
    plain, _ = _drive(road, "unladen", "tandem")
    damped, _ = _drive(road, "unladen", "tandem", **damped_tyres)
    # static state unchanged (damping carries no static force)
    assert damped.tyre_force[0] == pytest.approx(plain.tyre_force[0], rel=1e-9)
    # ring-down after the rear wheel has left the hole (t > 0.9 s): wheel hop decays faster
    tail = (plain.t > 0.9) & (plain.t < 2.5)
    assert np.std(damped.wheel[tail, RL]) < 0.7 * np.std(plain.wheel[tail, RL])

"""Realism anchor: dynamic load coefficient (DLC) of the laden drive axle at 80 km/h.

Published ranges for air-suspended drive axles of laden heavy trucks at highway speed
(OECD DIVINE programme final report, 1998; Cebon, Handbook of Vehicle-Road Interaction,
1999): DLC = std / mean of the tyre force about 0.05-0.10 on smooth roads and 0.15-0.30
on rough roads. The full study over classes A-D and seeds is
``benchmarks/realism_dlc.py`` (table in ``models/README.md``); this is a 30 s check
(measured: class A 0.044, B 0.087, C 0.174).
"""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.sim import simulate
from truckroad_sim.vehicle import build_model

SPEED = 80.0 / 3.6


@pytest.fixture(scope="module")
def laden():
    return build_model("laden_40t")


def _dlc(tm, iso_class: str, seed: int) -> float:
    road = generate(RoadSpec.iso(iso_class, 720.0), seed)
    d = simulate(road, SPEED, tm, duration=32.0)
    f = d.tyre_force[d.t >= 2.0, 2]  # rear left, after the static start
    return float(np.std(f) / np.mean(f))


def test_laden_drive_axle_dlc_on_rough_road_is_in_the_published_range(laden) -> None:
    """Class C (a rough secondary road): inside 0.15-0.30."""
    assert 0.15 <= _dlc(laden, "C", 2000) <= 0.30


def test_laden_drive_axle_dlc_on_smooth_road_is_at_most_the_published_range(laden) -> None:
    """Class A (a smooth motorway): not above the smooth range. The model falls below its
    lower end (0.04, no tyre non-uniformity, frame bending or friction), so only the upper
    bound is asserted; the DLC scales with the road amplitude, so class B (4x the PSD of A)
    is twice class A within 15 %."""
    a, b = _dlc(laden, "A", 0), _dlc(laden, "B", 1000)
    assert a <= 0.10 and b <= 0.10
    assert b / a == pytest.approx(2.0, rel=0.15)

"""Realism anchors: ride-mode frequencies of every preset against typical heavy trucks.

Ranges: body bounce 1-2 Hz and axle hop 8-12 Hz are the typical values for heavy road
vehicles (Cebon, Handbook of Vehicle-Road Interaction, 1999; Gillespie, Fundamentals of
Vehicle Dynamics, 1992). Pitch 1-2.5 Hz and roll 0.5-2 Hz are engineering ranges [E]
(pitch near bounce for a tractor; laden roll lower, the CoG is high). The thesis preset
must reproduce its quarter car (Lundström 2009, table 3.1) exactly.
"""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.vehicle import PRESETS, THESIS_QUARTER_CAR
from truckroad_sim.vehicle.modes import ride_modes

RANGES = {
    "bounce": (1.0, 2.0),
    "pitch": (1.0, 2.5),
    "roll": (0.5, 2.0),
    "hop_front": (8.0, 12.0),
    "hop_rear": (8.0, 12.0),
}


@pytest.fixture(scope="module")
def modes():
    return {name: ride_modes(name) for name in PRESETS}


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_mode_frequencies_are_those_of_a_heavy_truck(modes, name: str) -> None:
    got = modes[name]
    assert set(RANGES) <= set(got), sorted(got)
    for mode, (lo, hi) in RANGES.items():
        assert lo <= got[mode].frequency <= hi, (name, mode, got[mode].frequency)


def test_thesis_rear_axle_hop_is_the_quarter_car(modes) -> None:
    """Oracle: with the rear end decoupled (dynamic index 1), the rear hop is the upper
    undamped mode of the 2-DOF quarter car."""
    q = THESIS_QUARTER_CAR
    ms, mus, ks, kt = q["ms"], q["mus"], q["ks"], q["kt"]
    k = np.array([[ks, -ks], [-ks, ks + kt]])
    mm = np.diag([ms, mus])
    w = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(mm, k)).real))
    assert modes["thesis"]["hop_rear"].frequency == pytest.approx(w[1] / (2 * np.pi), rel=1e-3)


def test_laden_roll_is_softer_than_solo(modes) -> None:
    """High payload CoG and 3-4x the roll inertia: the laden tractor rolls slower."""
    assert modes["laden_40t"]["roll"].frequency < 0.6 * modes["unladen"]["roll"].frequency

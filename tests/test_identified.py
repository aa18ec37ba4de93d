"""The identified road-to-level gain (issue 12, 14): a test against the analytic model,
calibration conditions disjoint from the test's, and the spread across them.

Measured (1.5 km of class C per calibration drive, 15 and 25 m/s): on the ``thesis``
truck, whose rear corner is the linear quarter-car, the identified gain is -0.3 dB off
the analytic |G| on average over 0.5-8 Hz (largest 2.2 dB: the ratio of two noisy PSDs)
and differs between the two speeds by 0.40 dB; on the pitch-coupled ``unladen`` truck
the two speeds differ by 1.30 dB (the wheelbase delay depends on the speed).
"""

import json

import numpy as np
import pytest

from truckroad_sim.config import to_dict
from truckroad_sim.road import RoadSpec
from truckroad_sim.scenario import Scenario, VehicleScenario
from truckroad_sim.validation.case import (
    calibration_conditions,
    identified_response,
    matched_quarter_car,
    vehicle_params,
)


def _ident(preset, length=1500.0):
    vs = VehicleScenario(preset=preset)
    js = json.dumps(to_dict(vs), sort_keys=True)
    qc = matched_quarter_car(vehicle_params(Scenario("x", RoadSpec.iso("C", 100.0), vehicle=vs)))
    return identified_response(js, (15.0, 25.0), ("C",), "bormann", length), qc


def test_identified_gain_of_the_thesis_truck_is_the_quarter_car():
    ident, qc = _ident("thesis")
    assert [c[1] for c in ident.conditions] == [15.0, 25.0]
    f = ident.f
    sel = (f >= 0.5) & (f <= 8.0)
    err = ident.gain_db[:, sel] - 20 * np.log10(np.abs(qc.response(f[sel])))
    assert np.all(np.abs(np.nanmean(err, axis=1)) < 0.6)
    assert np.nanmax(np.abs(err)) < 3.0
    # the linear decoupled corner does not depend on the speed: a small spread
    assert ident.band_spread_db(0.5, 8.0) < 0.7
    # the table is the mean of the conditions in dB
    g = 20 * np.log10(np.abs(ident.response.response(f[sel])))
    np.testing.assert_allclose(g, np.nanmean(ident.gain_db[:, sel], axis=0), atol=1e-9)


@pytest.mark.slow
def test_pitch_coupling_makes_the_gain_depend_on_the_calibration_speed():
    thesis, _ = _ident("thesis")
    unladen, _ = _ident("unladen")
    assert unladen.band_spread_db(0.5, 8.0) > thesis.band_spread_db(0.5, 8.0) + 0.5


def test_calibration_conditions_never_equal_the_test():
    classes, speeds, coh = calibration_conditions(("C",), 20.0, "bormann")
    assert classes == ("B", "D") and speeds == (15.0, 25.0) and coh == "exponential"
    classes, speeds, coh = calibration_conditions(("B", "D"), 12.0, "identical")
    assert classes == ("C",) and 12.0 not in speeds and coh == "bormann"
    assert calibration_conditions(("A",), 20.0, "exponential")[0] == ("B", "C", "D")
    assert calibration_conditions(("A",), 20.0, "exponential")[2] == "bormann"

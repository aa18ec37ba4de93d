"""One table of thesis parameters (issue 14): estimator default, preset, simulated corner."""

import pytest

from truckroad_sim.constants import GRAVITY
from truckroad_sim.estimator import QuarterCar
from truckroad_sim.thesis import THESIS_QUARTER_CAR, THESIS_TABLE_3_1
from truckroad_sim.vehicle import params as vparams
from truckroad_sim.vehicle.params import preset
from truckroad_sim.vehicle.statics import derive


def test_table_has_units_and_is_the_estimator_default():
    assert [p.name for p in THESIS_TABLE_3_1] == ["ms", "mus", "ks", "kt", "c"]
    assert {p.name: p.unit for p in THESIS_TABLE_3_1} == {
        "ms": "kg", "mus": "kg", "ks": "N/m", "kt": "N/m", "c": "N s/m",
    }  # fmt: skip
    q = QuarterCar()
    for name, value in THESIS_QUARTER_CAR.items():
        assert getattr(q, name) == value
    # the vehicle package re-exports the same object, not a copy
    assert vparams.THESIS_QUARTER_CAR is THESIS_QUARTER_CAR
    with pytest.raises(TypeError):
        THESIS_QUARTER_CAR["ms"] = 1.0  # read-only


def test_thesis_preset_rear_corner_is_table_3_1():
    p = preset("thesis")
    dv = derive(p)
    q = THESIS_QUARTER_CAR
    # static rear spring force per corner carries exactly the sprung mass of the table
    assert dv.spring_force_rear / GRAVITY == pytest.approx(q["ms"], rel=1e-9)
    assert p.masses.unsprung_rear / 2 == q["mus"]
    assert p.tyre_rear.stiffness == q["kt"]
    assert p.damper_rear.rebound == p.damper_rear.compression == q["c"]
    # the bellows volume is calibrated to the table's rate at the wheel (rate linearised
    # at design height; the calibration solves to 1e-6)
    assert dv.wheel_rate_rear == pytest.approx(q["ks"], rel=1e-4)

"""Class-mean metrics (issue 12) on synthetic result tables with known answers."""

import math

import numpy as np
import pytest

from truckroad_sim.validation.metrics import class_metrics, summarise

C_MEAN = 256e-6  # ISO 8608 class C mean Gd(n0) [m^3]


def _row(road_db, est_db, m1_class, point="p", m2_rms=1.0, true_class="C", valid=True):
    """A row whose driven road is road_db off the class-C mean and whose estimate is
    est_db off the driven road (the errors a study would measure)."""
    road = C_MEAN * 10 ** (road_db / 10)
    est = road * 10 ** (est_db / 10)
    return {
        "point": point,
        "requested_class": "C",
        "true_class": true_class,
        "class_gd_n0": C_MEAN,
        "true_gd_n0": road,
        "true_gd_n0_band": road,
        "m1_gd_n0": est,
        "m1_error_db": est_db,
        "m1_error_class_db": 10 * math.log10(est / C_MEAN),
        "m1_class": m1_class,
        "m1_valid": valid,
        "m2_rms": m2_rms,
        "m2c_gd_n0": est,
        "m2c_error_db": est_db,
    }


def test_class_metrics_of_one_row():
    r = _row(road_db=2.0, est_db=-0.5, m1_class="C", true_class="C")
    m = class_metrics(r)
    assert m["road_vs_class_db"] == pytest.approx(2.0)
    assert m["m2c_error_class_db"] == pytest.approx(1.5)
    assert m["m1_right_requested"] and m["m1_right_driven"]
    # an estimate right for the road driven but not for the class requested
    r = _row(road_db=3.5, est_db=0.2, m1_class="D", true_class="D")
    m = class_metrics(r)
    assert not m["m1_right_requested"] and m["m1_right_driven"]
    # no class, or a multi-class road: never "right"
    assert not class_metrics(_row(0, 0, "") | {"m1_class": ""})["m1_right_requested"]
    assert not class_metrics(_row(0, 0, "C") | {"requested_class": "B,C"})["m1_right_requested"]


def test_summary_separates_the_estimator_from_the_roads_own_spread():
    # The estimator is off by exactly -0.3 dB on every road; the roads scatter around
    # the class mean by -1.5 .. +1.5 dB. Against the road: bias -0.3, spread 0. Against
    # the class mean: bias -0.3, spread = the roads' spread.
    road_db = np.array([-1.5, -0.5, 0.5, 1.5])
    rows = [_row(d, -0.3, "C") for d in road_db]
    (s,) = summarise(rows, ["point"])
    assert s["n"] == 4 and s["valid_share"] == 1.0
    assert s["m1_bias_db"] == pytest.approx(-0.3)
    assert s["m1_spread_db"] == pytest.approx(0.0, abs=1e-12)
    assert s["m1_bias_class_db"] == pytest.approx(-0.3)
    assert s["m1_spread_class_db"] == pytest.approx(np.std(road_db, ddof=1))
    assert s["m1_rms_class_db"] == pytest.approx(math.sqrt(np.mean((road_db - 0.3) ** 2)))
    assert s["m1_right_requested"] == 1.0


def test_summary_groups_accuracy_rank_and_valid_share():
    rows = [
        _row(0.0, 0.0, "C", point="a", m2_rms=1.0),
        _row(6.0, 0.0, "D", point="a", m2_rms=2.0, true_class="D"),
        _row(-6.0, 0.0, "B", point="a", m2_rms=0.5, true_class="B"),
        _row(0.0, 4.0, "D", point="b", m2_rms=2.0, valid=False),
        _row(6.0, -4.0, "C", point="b", m2_rms=1.0, true_class="D"),
        _row(-6.0, 0.0, "B", point="b", m2_rms=0.5, true_class="B"),
    ]
    a, b = summarise(rows, ["point"])
    assert (a["point"], b["point"]) == ("a", "b")
    # a: right for the road driven 3/3, for the class asked 1/3; Method 2 ranks perfectly
    assert a["m1_right_driven"] == 1.0 and a["m1_right_requested"] == pytest.approx(1 / 3)
    assert a["m2_rank"] == pytest.approx(1.0)
    # b: one invalid estimate; ranks 2, 1, 0.5 against roads 0, 6, -6 dB
    assert b["valid_share"] == pytest.approx(2 / 3)
    assert b["m2_rank"] == pytest.approx(0.5)
    assert b["m1_bias_db"] == pytest.approx(0.0)
    bv = summarise(rows, ["point"], valid_only=True)[1]
    assert bv["m1_bias_db"] == pytest.approx(-2.0)
    assert bv["m1_right_driven"] == pytest.approx(0.5)
    assert math.isnan(summarise(rows[:1], ["point"])[0]["m1_spread_db"])


def test_error_budget_summary_measures_each_factor_against_the_oracle(tmp_path):
    from truckroad_sim.validation.budget import budget_summary, write_budget

    rows = [_row(d, 0.1, "C") | {"scenario": "oracle"} for d in (-1.0, 0.0, 1.0)]
    rows += [_row(d, e, "C") | {"scenario": "damper"} for d, e in ((-1, 1.0), (0, 1.5), (1, 2.0))]
    rows += [_row(0, 9.0, "C") | {"scenario": "damper", "failed": True}]  # left out
    ora, dmp = budget_summary(rows)
    assert (ora["point"], dmp["point"]) == ("oracle", "damper")
    assert dmp["n"] == 3
    assert ora["d_bias_db"] == 0.0 and dmp["d_bias_db"] == pytest.approx(1.4)
    assert dmp["d_spread_db"] == pytest.approx(0.5)
    path = write_budget(rows, tmp_path, seeds=3)
    text = path.read_text().splitlines()
    assert text[0].startswith("# {") and '"study": "error_budget"' in text[0]
    assert text[2].split(",")[:4] == ["point", "n", "valid_share", "m1_bias_db"]
    assert text[4].startswith("damper,3,1,1.5,")
    assert (tmp_path / "error_budget.png").stat().st_size > 5000

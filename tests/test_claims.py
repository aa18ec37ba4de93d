"""The claim judges T1-T8 on synthetic result tables whose verdict is known by construction.

Each table is built row by row with only the columns a judge reads; the numbers are
chosen on either side of the judge's stated threshold, so every verdict below follows
from the docstring of the judge, not from a run of the simulator.
"""

import json
import math

import numpy as np
import pyarrow as pa
import pytest

from truckroad_sim.road.iso8608 import class_from_gd, road_class
from truckroad_sim.validation.claims import CLAIMS, judge, judge_all, right
from truckroad_sim.validation.results import Table

GD = {c: road_class(c).gd_mean for c in "ABCDEFGH"}


def row(**kw):
    """One case: class C, analog, matched model, estimate equal to the truth."""
    base = {
        "failed": False,
        "seed_index": 0,
        "speed": 20.0,
        "level_chain": "analog",
        "model": "corner",
        "model_errors": "{}",
        "fs": 500.0,
        "resolution": 0.0,
        "ecu_cutoff": 0.0,
        "distance": 1000.0,
        "requested_class": "C",
        "true_class": "C",
        "true_gd_n0": GD["C"],
        "m1_class": "C",
        "m1_gd_n0": GD["C"],
        "m1_error_db": 0.0,
        "m1_error_class_db": 0.0,
        "m1_valid": True,
        "m1_band_error_db": "{}",
        "m2_rms": 1e-3,
        "scenario_json": "",
    }
    out = base | kw
    if "m1_error_db" in kw and "m1_gd_n0" not in kw:  # estimate = truth shifted by the error
        out["m1_gd_n0"] = out["true_gd_n0"] * 10 ** (out["m1_error_db"] / 10)
        out["m1_class"] = class_from_gd(out["m1_gd_n0"]).name
    return out


def table(rows):
    return Table(pa.Table.from_pylist(rows))


def test_every_claim_has_a_judge_and_a_statement():
    verdicts = judge_all(table([row()]))
    assert [v.claim for v in verdicts] == [f"T{i}" for i in range(1, 9)] == list(CLAIMS)
    assert all(v.statement == CLAIMS[v.claim] for v in verdicts)


def test_failed_cases_are_left_out():
    rows = [row(seed_index=k) for k in range(5)] + [
        row(seed_index=k + 5, failed=True, m1_class="A", m1_error_db=-20.0) for k in range(5)
    ]
    v = judge("T1", table(rows))
    assert v.status == "confirmed" and "100 % of 5 cases" in v.text


# -- what counts as right --------------------------------------------------------------


def test_right_refuses_an_estimate_clamped_at_the_class_a_floor():
    a = GD["A"]
    rows = [
        row(true_class="A", true_gd_n0=a, m1_error_db=-1.0),  # honest A
        # the driven road itself is below A's nominal limit and the estimate follows it
        row(true_class="A", true_gd_n0=0.3 * a, m1_error_db=-0.5),
        # 20 dB low: reads "A" only because A has no lower limit
        row(true_class="A", true_gd_n0=a, m1_error_db=-20.0),
        # at the top: 10 dB over an H road
        row(true_class="H", true_gd_n0=GD["H"], m1_error_db=10.0),
        row(true_class="C", m1_error_db=4.0),  # plainly the wrong class
    ]
    assert list(right(table(rows))) == [True, True, False, False, False]


# -- T1 ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("n_right", "status"), [(10, "confirmed"), (8, "confirmed"), (6, "partly"), (2, "refuted")]
)
def test_t1_thresholds(n_right, status):
    rows = [
        row(seed_index=k, m1_error_db=0.2 if k < n_right else 4.5, level_chain="decimated")
        for k in range(10)
    ]
    v = judge("T1", table(rows))
    assert v.status == status
    assert f"{10 * n_right} % of 10 cases" in v.text


def test_t1_counts_a_clamped_class_a_estimate_as_wrong():
    rows = [
        row(seed_index=k, true_class="A", true_gd_n0=GD["A"], m1_error_db=-20) for k in range(4)
    ]
    assert all(r["m1_class"] == "A" for r in rows)  # the class letter alone looks right
    assert judge("T1", table(rows)).status == "refuted"


def test_t1_takes_the_data_sheet_prior_as_matched_and_table_3_1_not():
    rows = [row(seed_index=k, model="prior") for k in range(3)]
    v = judge("T1", table(rows))
    assert v.status == "confirmed" and "model prior)" in v.text
    rows = [row(seed_index=k, model="thesis_table") for k in range(3)]
    assert judge("T1", table(rows)).status == "not tested"


def test_t1_not_tested_without_faithful_matched_cases():
    rows = [
        row(level_chain="spec"),
        row(model="thesis_table"),
        row(model_errors='{"ks_error": 0.1}'),
    ]
    assert judge("T1", table(rows)).status == "not tested"


# -- T2 ---------------------------------------------------------------------------------

CENTRES = 2.0 ** (np.arange(-22, 5) / 3)  # third-octaves 0.006 .. 2.5 cycles/m


def _bands(inside: float, outside: float, lo: float, hi: float) -> str:
    return json.dumps({f"{c:.6g}": (inside if lo <= c <= hi else outside) for c in CENTRES})


@pytest.mark.parametrize(
    ("inside", "outside", "lo", "hi", "status"),
    [
        (0.5, 4.0, 0.02, 1.0, "confirmed"),  # valid about 0.02-1, clearly off outside
        (0.5, 1.7, 0.0124, 1.59, "partly"),  # the band's edges fit, errors hardly grow
        (0.5, 0.5, 0.0, 10.0, "refuted"),  # valid everywhere: no band limit at all
        (2.0, 2.0, 0.0, 10.0, "refuted"),  # valid nowhere
    ],
)
def test_t2_band(inside, outside, lo, hi, status):
    rows = [row(seed_index=k, m1_band_error_db=_bands(inside, -outside, lo, hi)) for k in range(3)]
    assert judge("T2", table(rows)).status == status


def test_t2_not_tested_without_band_errors():
    assert judge("T2", table([row(level_chain="spec")])).status == "not tested"
    assert judge("T2", table([row()])).status == "not tested"  # "{}": nothing recorded


# -- T3 ---------------------------------------------------------------------------------

# eight seeds whose errors have zero mean and a standard deviation (ddof 0) of exactly 1
UNIT = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def _distance_rows(spread_short: float, spread_long: float, road_short=0.1, road_long=0.1):
    rows = []
    for d in (100.0, 250.0, 500.0, 1000.0, 5000.0):
        s, r = (spread_short, road_short) if d < 500 else (spread_long, road_long)
        for k, z in enumerate(UNIT):
            rows.append(row(seed_index=k, distance=d, m1_error_class_db=s * z, m1_error_db=r * z))
    return rows


@pytest.mark.parametrize(
    ("short", "long", "status"),
    [(1.6, 0.6, "confirmed"), (0.78, 0.6, "partly"), (0.6, 0.6, "refuted")],
)
def test_t3_spread_ratio_against_the_class_mean(short, long, status):
    v = judge("T3", table(_distance_rows(short, long)))
    assert v.status == status
    assert f"ratio {short / long:.2f}" in v.text


def test_t3_is_judged_against_the_class_mean_not_the_driven_road():
    # against the driven road short sections look 4x worse, against the class mean not at all
    rows = _distance_rows(0.6, 0.6, road_short=0.4, road_long=0.1)
    v = judge("T3", table(rows))
    assert v.status == "refuted"
    assert "100 m: 0.60 dB (driven road 0.40 dB)" in v.text


def test_t3_not_tested():
    no_class = [
        {k: v for k, v in r.items() if k != "m1_error_class_db"} for r in _distance_rows(1, 1)
    ]
    assert "m1_error_class_db" in judge("T3", table(no_class)).text
    assert judge("T3", table(no_class)).status == "not tested"
    one_distance = [r for r in _distance_rows(1, 1) if r["distance"] == 1000.0]
    assert judge("T3", table(one_distance)).status == "not tested"
    only_short = [r for r in _distance_rows(1, 1) if r["distance"] < 500]
    assert judge("T3", table(only_short)).status == "not tested"


# -- T4 ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("diff", "status"), [(0.1, "confirmed"), (1.0, "partly"), (2.0, "refuted")]
)
def test_t4_decimated_against_analog_on_the_same_roads(diff, status):
    rows = []
    for k in range(4):
        for cls in "BD":
            rows.append(row(seed_index=k, requested_class=cls, m1_error_db=0.1))
            rows.append(
                row(
                    seed_index=k,
                    requested_class=cls,
                    level_chain="decimated",
                    fs=10.0,
                    resolution=1e-4,
                    m1_error_db=0.1 - diff,
                )
            )
    v = judge("T4", table(rows))
    assert v.status == status
    assert f"mean |difference| {diff:.2f} dB over 8 paired cases" in v.text


@pytest.mark.parametrize(("err", "status"), [(0.5, "confirmed"), (2.5, "partly"), (4.5, "refuted")])
def test_t4_unfiltered_ecu_signal(err, status):
    spec = {"level_chain": "spec", "fs": 10.0, "resolution": 1e-4}
    rows = [row(seed_index=k, m1_error_db=-err, **spec) for k in range(4)]
    rows += [row(seed_index=k, m1_error_db=-0.05, **(spec | {"fs": 20.0})) for k in range(4)]
    v = judge("T4", table(rows))
    assert v.status == status
    assert "0.1 mm @ 20 Hz: 0.05 dB" in v.text


def test_t4_not_tested_without_10_hz_cases():
    assert judge("T4", table([row(), row(level_chain="spec", fs=20.0)])).status == "not tested"


# -- T5 ---------------------------------------------------------------------------------


def _ecu(cutoff, err, **kw):
    return row(level_chain="spec", fs=20.0, ecu_cutoff=cutoff, m1_error_db=err, **kw)


def test_t5_confirmed_when_a_slow_ecu_filter_breaks_method_1():
    rows = [_ecu(0.0, -0.1, seed_index=k) for k in range(3)]
    rows += [_ecu(0.2, -15.0, seed_index=k, m1_valid=False) for k in range(3)]
    v = judge("T5", table(rows))
    assert v.status == "confirmed"
    assert "0 % of 3 cases right" in v.text and "100 % flagged invalid" in v.text
    assert "none: 100 % right, 0.1 dB; 0.2 Hz: 0 % right, 15.0 dB" in v.text


def test_t5_refuted_when_the_estimate_survives_the_filter():
    rows = [_ecu(0.2, -0.8, seed_index=k) for k in range(4)]
    assert judge("T5", table(rows)).status == "refuted"


def test_t5_counts_class_a_at_the_floor_as_a_failure():
    # class A roads read 22 dB low: the letter is still "A", the estimate is not right
    rows = [_ecu(0.2, -22.0, seed_index=k, true_class="A", true_gd_n0=GD["A"]) for k in range(4)]
    rows += [_ecu(0.2, -1.0, seed_index=k) for k in range(4)]  # class C survives
    v = judge("T5", table(rows))
    assert v.status == "confirmed"  # 4 of 8 right: accuracy 50 %, but |error| 11.5 dB
    assert (
        "50 % of 8 cases right (4 more named the true class A only at the class-A floor" in v.text
    )


def test_t5_not_tested_without_a_slow_filter():
    assert judge("T5", table([_ecu(1.0, -4.0)])).status == "not tested"


# -- T6 ---------------------------------------------------------------------------------


def _ranked(order, chain="spec"):
    gds = np.geomspace(GD["A"], GD["E"], len(order))
    return [
        row(
            seed_index=k,
            level_chain=chain,
            true_gd_n0=g,
            true_class=class_from_gd(g).name,
            m2_rms=1e-3 * (1 + r),
        )
        for k, (g, r) in enumerate(zip(gds, order, strict=True))
    ]


@pytest.mark.parametrize(
    ("order", "status"),
    [
        ([0, 1, 2, 3, 4, 5, 6, 7], "confirmed"),  # rho = 1
        ([2, 0, 1, 5, 3, 4, 7, 6], "partly"),  # rho = 1 - 6 * 14 / 504 = 0.833
        ([7, 6, 5, 4, 3, 2, 1, 0], "refuted"),  # rho = -1
    ],
)
def test_t6_rank_correlation(order, status):
    v = judge("T6", table(_ranked(order)))
    assert v.status == status


def test_t6_takes_the_worst_chain_and_speed():
    rows = _ranked([0, 1, 2, 3, 4, 5, 6, 7], "spec") + _ranked(
        [2, 0, 1, 5, 3, 4, 7, 6], "thesis_observed"
    )
    v = judge("T6", table(rows))
    assert v.status == "partly"
    assert "spec 20 m/s: 1.00" in v.text and "thesis_observed 20 m/s: 0.83" in v.text


def test_t6_not_tested_without_three_classes():
    rows = [row(level_chain="spec", seed_index=k, m2_rms=1e-3 * k) for k in range(5)]
    assert judge("T6", table(rows)).status == "not tested"
    assert judge("T6", table(_ranked(range(8), "analog"))).status == "not tested"


# -- T7 ---------------------------------------------------------------------------------

LOW = {"0.0124": 0.0, "0.0156": 0.1, "0.0197": -0.1}


def _model_rows(errors: dict, fitted_pct, low_pct):
    """Base rows and rows with ``errors``: per seed the fitted effect and the effect in the
    lowest band, in %, by construction."""
    rows = []
    for k, (fit, low) in enumerate(zip(fitted_pct, low_pct, strict=True)):
        base_err = 0.1 * k
        rows.append(
            row(
                seed_index=k,
                model="thesis_table",
                m1_error_db=base_err,
                m1_band_error_db=json.dumps(LOW),
            )
        )
        shifted = dict(LOW) | {"0.0124": LOW["0.0124"] + 10 * math.log10(1 + low / 100)}
        rows.append(
            row(
                seed_index=k,
                model="thesis_table",
                model_errors=json.dumps(errors),
                m1_error_db=base_err + 10 * math.log10(1 + fit / 100),
                m1_band_error_db=json.dumps(shifted),
            )
        )
    return rows


def test_t7_refuted_when_the_low_frequency_ks_effect_is_20_percent():
    v = judge("T7", table(_model_rows({"ks_error": 0.1}, [8.0, 9.0, 10.0], [20.9, 20.9, 20.9])))
    assert v.status == "refuted"
    # the low-frequency sensitivity, compared with the thesis's 40 %
    assert "lowest band 0.0124 cycles/m = 0.25 Hz at 20 m/s" in v.text
    assert "simulated +20.9 % (sd 0.0, +20.9 to +20.9, n = 3)" in v.text
    assert "thesis about 40 %" in v.text
    # the fitted-Gd(n0) effect apart, with its seed spread, never as one exact number
    assert "ks +10 %: +9.0 % (sd 1.0, +8.0 to +10.0, n = 3)" in v.text


def test_t7_confirmed_when_the_low_frequency_ks_effect_reaches_40_percent():
    v = judge("T7", table(_model_rows({"ks_error": 0.1}, [9.0, 9.0, 9.0], [40.0, 39.0, 41.0])))
    assert v.status == "confirmed"


def test_t7_partly_without_a_ks_case():
    v = judge("T7", table(_model_rows({"speed_error": 0.1}, [-7.0, -7.3, -12.8], [0, 0, 0])))
    assert v.status == "partly"
    assert "speed +10 %: -9.0 % (sd 3.3, -12.8 to -7.0, n = 3)" in v.text


def test_t7_not_tested():
    assert judge("T7", table([row(), row(seed_index=1)])).status == "not tested"
    only_errors = [
        r for r in _model_rows({"ks_error": 0.1}, [9], [20]) if r["model_errors"] != "{}"
    ]
    assert judge("T7", table(only_errors)).status == "not tested"


# -- T8 ---------------------------------------------------------------------------------


def _damper(rebound, compression):
    return json.dumps(
        {"vehicle": {"damper_rear_rebound": rebound, "damper_rear_compression": compression}}
    )


@pytest.mark.parametrize(
    ("asym_err", "status"), [(0.6, "confirmed"), (0.15, "partly"), (2.0, "refuted")]
)
def test_t8(asym_err, status):
    rows = []
    for k in range(3):
        rows.append(row(seed_index=k, m1_error_db=0.1, scenario_json=_damper(31835.0, 31835.0)))
        rows.append(
            row(seed_index=k, m1_error_db=asym_err, scenario_json=_damper(47752.5, 15917.5))
        )
    v = judge("T8", table(rows))
    assert v.status == status
    assert f"(shift {asym_err - 0.1:+.2f} dB) over 3 paired cases" in v.text


def test_t8_reads_the_damper_columns_of_a_summary():
    rows = []
    for k in range(3):
        lin = {"damper_rear_rebound": 31835.0, "damper_rear_compression": 31835.0}
        asym = {"damper_rear_rebound": 47752.5, "damper_rear_compression": 15917.5}
        rows.append(row(seed_index=k, m1_error_db=0.1, **lin))
        rows.append(row(seed_index=k, m1_error_db=0.6, **asym))
    assert judge("T8", table(rows)).status == "confirmed"


def test_t8_not_tested_with_one_damper_only():
    rows = [row(seed_index=k, scenario_json=_damper(31835.0, 31835.0)) for k in range(3)]
    assert judge("T8", table(rows)).status == "not tested"


# -- report headlines -------------------------------------------------------------------


def test_report_headlines_are_per_signal_chain():
    from truckroad_sim.validation.report import headlines

    rows = [row(seed_index=k, m1_error_db=0.1, m1_error_class_db=-0.4) for k in range(4)]
    rows += [
        row(seed_index=k, level_chain="thesis_observed", can_log=True, m1_error_db=-17.0)
        for k in range(4)
    ]
    for r in rows:
        r.setdefault("can_log", False)
    heads = {h["chain"]: h for h in headlines(table(rows))}
    assert set(heads) == {"analog", "thesis_observed via CAN log"}  # never pooled
    assert heads["analog"]["right"] == "100 %" and heads["analog"]["cases"] == "4"
    assert heads["analog"]["error_road"] == "+0.10 dB mean, 0.00 dB spread"
    assert heads["analog"]["error_class"] == "-0.40 dB mean, 0.00 dB spread"
    assert heads["thesis_observed via CAN log"]["right"] == "0 %"
    assert heads["thesis_observed via CAN log"]["error_road"].startswith("-17.00 dB")

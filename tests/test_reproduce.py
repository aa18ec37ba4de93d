"""Committed study summaries (results/), the README findings table made from them, and
``truckroad reproduce``'s comparison with its stated tolerances."""

import json
from pathlib import Path

import pyarrow as pa
import pytest

from truckroad_sim.cli.main import main
from truckroad_sim.resources import scenarios_dir
from truckroad_sim.validation.claims import judge_all
from truckroad_sim.validation.results import ResultStore, Table
from truckroad_sim.validation.summary import (
    COLUMNS,
    TOLERANCES,
    compare,
    current_findings,
    findings_markdown,
    read_provenance,
    read_summary,
    replace_findings,
    study_digest,
    summary_table,
)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
#: Studies too long for `truckroad reproduce` (20-30 min on 2 cores): their own benchmark
#: script runs them and writes a different, per-factor summary into results/.
BENCHMARKED = {
    "error_budget": "benchmarks/error_budget.py",
    "error_budget_footprint": "benchmarks/error_budget.py",
}
STUDIES = sorted(
    p.stem for p in (scenarios_dir() / "studies").glob("*.toml") if p.stem not in BENCHMARKED
)


def _row(k: int, **kw) -> dict:
    base = {
        "case_id": f"case{k:02d}",
        "index": k,
        "seed_index": k % 3,
        "seed": 1000 + k,
        "overrides": json.dumps({"drive.speed": 20.0}),
        "speed": 20.000000000001,
        "preset": "thesis",
        "level_chain": "analog",
        "can_log": False,
        "fs": 500.0,
        "resolution": 0.0,
        "ecu_cutoff": 0.0,
        "distance": 1000.0,
        "procedure": "thesis",
        "model": "corner",
        "model_errors": "{}",
        "requested_class": "C",
        "class_gd_n0": 2.56e-4,
        "true_class": "C",
        "true_gd_n0": 2.4246672775190238e-4,
        "true_gd_n0_band": 1.8e-4,
        "true_class_band": "C",
        "m1_class": "C",
        "m1_gd_n0": 1.7189384003725444e-4,
        "m1_error_db": -0.21271486134731205,
        "m1_error_class_db": None,  # NaN in a sweep row
        "m1_waviness": 1.37,
        "m1_rms": 3.06e-3,
        "m1_rms_class": "C",
        "m1_valid": True,
        "m1_band_error_db": json.dumps({"0.099213": 1.0164, "0.125": -1.4418}),
        "m2_rms": 5.8e-3,
        "m2c_gd_n0": 3.4e-4,
        "m2c_class": "C",
        "lift_off_share": 0.0,
        "failed": False,
        "error": "",
        # columns of a sweep row that the summary leaves out
        "versions": json.dumps({"truckroad_sim": "0.1.0"}),
        "host": "somewhere",
        "t_total": 1.5,
        "scenario_json": json.dumps(
            {"vehicle": {"damper_rear_rebound": 47752.5, "damper_rear_compression": 15917.5}}
        ),
    }
    return base | kw


def _table(rows) -> Table:
    return Table(pa.Table.from_pylist(rows))


def test_summary_round_trip_is_exact(tmp_path):
    from truckroad_sim.validation.summary import write_summary

    full = _table([_row(k) for k in range(4)])
    manifest = {"sweep": "synthetic", "claims": ["T1", "T8"], "seed": 1, "seeds": [0, 1, 2]}
    csv_path, json_path = write_summary(full, manifest, tmp_path / "synthetic", "test")
    back = read_summary(tmp_path / "synthetic")
    assert back.columns == list(COLUMNS)
    assert "host" not in back.columns and "versions" not in back.columns
    # shortest round-trip floats: the CSV gives back the very same numbers and NaNs
    for name in ("speed", "true_gd_n0", "m1_gd_n0", "m1_error_db"):
        assert list(back[name]) == list(full[name])
    assert list(back["m1_error_class_db"]) == [None] * 4
    assert list(back["damper_rear_rebound"]) == [47752.5] * 4  # from the scenario
    assert compare(back, summary_table(full)) == []
    prov = json.loads(json_path.read_text())
    assert prov["cases"] == 4 and prov["claims"] == ["T1", "T8"] and prov["command"] == "test"
    assert prov["versions"] == {"truckroad_sim": "0.1.0"} and "date_utc" in prov
    assert [v["claim"] for v in prov["verdicts"]] == ["T1", "T8"]
    assert csv_path.stat().st_size < 4000  # a small file


@pytest.mark.parametrize(
    ("change", "agrees"),
    [
        ({"m1_error_db": -0.21271486134731205 + 0.04}, True),
        ({"m1_error_db": -0.21271486134731205 + 0.06}, False),
        ({"m1_gd_n0": 1.7189384003725444e-4 * 1.011}, True),
        ({"m1_gd_n0": 1.7189384003725444e-4 * 1.013}, False),
        ({"m1_waviness": 1.385}, True),
        ({"m1_waviness": 1.40}, False),
        ({"speed": 20.0001}, False),  # an input: 1e-6 relative
        ({"m1_class": "D"}, False),  # classes exactly
        ({"m1_valid": False}, False),  # flags exactly
        ({"m1_error_class_db": 0.5}, False),  # NaN against a number
        ({"m1_band_error_db": json.dumps({"0.099213": 1.06, "0.125": -1.4418})}, True),
        ({"m1_band_error_db": json.dumps({"0.099213": 1.0764, "0.125": -1.4418})}, False),
        ({"m1_band_error_db": json.dumps({"0.099213": 1.0164})}, False),  # a band lost
        ({"error": "other text"}, True),  # free text is not compared
    ],
)
def test_compare_tolerances(change, agrees):
    ref = summary_table(_table([_row(k) for k in range(3)]))
    new = summary_table(_table([_row(0) | change, _row(1), _row(2)]))
    problems = compare(ref, new)
    assert (problems == []) is agrees, problems
    if not agrees:
        assert len(problems) == 1 and problems[0].startswith("case #0 (seed index 0): ")


def test_compare_reports_missing_and_extra_cases():
    ref = summary_table(_table([_row(0), _row(1)]))
    new = summary_table(_table([_row(1), _row(2)]))
    assert compare(ref, new) == [
        "case #0 (seed index 0): in the committed summary, not in the new run",
        "case #2 (seed index 2): in the new run, not in the committed summary",
    ]


def test_compare_ignores_the_case_id_which_hashes_the_commit():
    ref = summary_table(_table([_row(0)]))
    assert compare(ref, summary_table(_table([_row(0, case_id="another-commit")]))) == []
    assert compare(ref, summary_table(_table([_row(0, overrides="{}")])))[0].startswith(
        "case #0 (seed index 0): overrides:"
    )


def test_tolerances_stay_inside_what_the_claims_turn_on():
    # T8's smallest judged shift is 0.2 dB, a class is 6 dB wide
    assert TOLERANCES["db"]["atol"] <= 0.05 and TOLERANCES["bands"]["atol"] <= 0.05
    assert TOLERANCES["relative"]["rtol"] <= 10 ** (0.05 / 10) - 1 + 1e-6


def test_bad_summary_files_are_refused_with_the_file_and_column(tmp_path):
    folder = tmp_path / "bad"
    folder.mkdir()
    with pytest.raises(FileNotFoundError, match="reproduce STUDY --write"):
        read_summary(folder)
    (folder / "summary.csv").write_text("case_id,colour\nx,red\n")
    with pytest.raises(ValueError, match=r"summary.csv: unknown column\(s\) colour"):
        read_summary(folder)
    (folder / "summary.csv").write_text("case_id,m1_error_db\nx,minus two\n")
    with pytest.raises(ValueError, match=r"summary.csv:2: column 'm1_error_db': 'minus two'"):
        read_summary(folder)


def test_replace_findings_needs_the_markers():
    with pytest.raises(ValueError, match="no findings markers"):
        replace_findings("# README\n", "table")


# -- the committed summaries ---------------------------------------------------------------


def test_every_bundled_study_has_a_current_committed_summary():
    assert STUDIES, "no bundled studies found"
    for script in BENCHMARKED.values():
        assert (ROOT / script).is_file(), script
    for name in STUDIES:
        folder = RESULTS / name
        table, prov = read_summary(folder), read_provenance(folder)
        assert prov["study"] == name
        # the study file is the one that ran: a changed study needs a new summary
        assert prov["study_sha256"] == study_digest(scenarios_dir() / "studies" / f"{name}.toml"), (
            f"{name}: the study changed; rerun `truckroad reproduce {name} --write`"
        )
        assert prov["cases"] == len(table) and prov["failed"] == 0
        assert prov["commit"] and prov["versions"].get("truckroad_sim")
        # the verdicts recorded with the summary are what the judges say about it now
        now = judge_all(table, prov["claims"])
        assert [(v["claim"], v["status"]) for v in prov["verdicts"]] == [
            (v.claim, v.status) for v in now
        ], f"{name}: the judges changed; rerun `truckroad reproduce {name} --write`"
        assert (folder / "summary.csv").stat().st_size < 100_000


def test_readme_findings_table_is_the_one_the_summaries_give():
    readme = (ROOT / "README.md").read_text()
    assert current_findings(readme) == findings_markdown(RESULTS), (
        "README.md's findings table is stale: run `truckroad findings --readme README.md`"
    )


def test_findings_check_command(tmp_path, capsys):
    assert (
        main(
            ["findings", "--results", str(RESULTS), "--readme", str(ROOT / "README.md"), "--check"]
        )
        == 0
    )
    stale = tmp_path / "README.md"
    text = (ROOT / "README.md").read_text()
    stale.write_text(text.replace("| confirmed |", "| refuted |", 1))
    args = ["findings", "--results", str(RESULTS), "--readme", str(stale)]
    assert main([*args, "--check"]) == 1
    assert "differs" in capsys.readouterr().err
    assert main(args) == 0  # rewrites the block
    assert stale.read_text() == text


def test_reproduce_from_a_run_that_disagrees_exits_1(tmp_path, capsys):
    # a fake run of thesis_quick: right study name, rows that are not the committed ones
    store = ResultStore(tmp_path / "run")
    store.write(_row(0))
    store.write_manifest({"sweep": "thesis_quick", "claims": ["T1", "T5", "T6"]})
    code = main(
        ["reproduce", "thesis_quick", "--results", str(RESULTS), "--from", str(tmp_path / "run")]
    )
    assert code == 1
    err = capsys.readouterr().err
    assert "DISAGREES" in err and "in the committed summary, not in the new run" in err


def test_reproduce_refuses_a_run_of_another_study(tmp_path):
    store = ResultStore(tmp_path / "run")
    store.write(_row(0))
    store.write_manifest({"sweep": "damper", "claims": ["T8"]})
    code = main(
        ["reproduce", "thesis_quick", "--results", str(RESULTS), "--from", str(tmp_path / "run")]
    )
    assert code == 2


@pytest.mark.slow
def test_thesis_quick_reproduces_its_committed_summary(capsys):
    """Rerun the README's main study and diff it against results/thesis_quick."""
    assert main(["reproduce", "thesis_quick", "--results", str(RESULTS)]) == 0
    assert "agrees with" in capsys.readouterr().out


def test_class_mean_error_columns_follow_their_definition():
    """Every committed row: the class mean is the requested class's Gd(n0) and the
    class-mean error is the estimate against it (issue 12's honest metric)."""
    import math

    from truckroad_sim.road.iso8608 import road_class

    n = 0
    for name in STUDIES:
        for r in read_summary(RESULTS / name).rows():
            assert r["class_gd_n0"] == road_class(r["requested_class"]).gd_mean, name
            if r["m1_gd_n0"] is not None and r["m1_gd_n0"] > 0:
                expected = 10 * math.log10(r["m1_gd_n0"] / r["class_gd_n0"])
                assert r["m1_error_class_db"] == pytest.approx(expected, abs=1e-9), name
                n += 1
    assert n > 200

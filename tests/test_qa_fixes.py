"""Regression tests of the issue-13 QA findings F1-F3, F5 and F6.

F1 scenario names that leave the output folder, F2 drive health's static corner loads,
F3 health flags in sweep rows and the sweep's closing line, F5 no Dask dashboard port in
the tests, F6 one-line CAN log warnings and the ``--level`` hint of ``truckroad estimate``.
"""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.config import ConfigError
from truckroad_sim.constants import GRAVITY
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.scenario import Scenario, load_scenario
from truckroad_sim.sim import Drive, simulate
from truckroad_sim.validation.sweep import check_study_name

ROOT = Path(__file__).resolve().parents[1]

# --- F1: a scenario name names OUTPUT/<name>/ ---

BAD_NAMES = [".", "..", "a/b", "../x", "a\\b", ".hidden", "-x", "a..b", ""]


def _scenario_file(folder: Path, name: str) -> Path:
    p = folder / "sc.toml"
    p.write_text(
        f'name = "{name}"\n[road]\n[[road.segments]]\nlength = 100.0\niso_class = "C"\n'.replace(
            "\\", "\\\\"
        )
    )
    return p


@pytest.mark.parametrize("name", BAD_NAMES)
def test_scenario_names_that_leave_the_output_folder_are_refused(tmp_path, name) -> None:
    p = _scenario_file(tmp_path, name)
    with pytest.raises(ConfigError) as err:
        load_scenario(p)
    msg = str(err.value)
    assert str(p) in msg and "key 'name'" in msg
    if name:
        assert repr(name) in msg
    with pytest.raises(ValueError, match="name"):
        Scenario(name, RoadSpec.iso("C", 100.0))


def test_scenario_and_study_names_follow_one_rule(tmp_path) -> None:
    good = ["iso_c_1km", "a.b-c", "_x", "9lives"]
    for name in good:
        assert load_scenario(_scenario_file(tmp_path, name)).name == name
        assert check_study_name(name, "study") == name
    for name in BAD_NAMES:
        with pytest.raises(ConfigError):
            check_study_name(name, "study")


# --- F2: static corner loads from the vehicle, not from record 0 ---


@pytest.fixture(scope="module")
def rough() -> Drive:
    # Class H at 40 m/s: the road under each wheel differs at t = 0 by centimetres.
    return simulate(generate(RoadSpec.iso("H", 200.0), 1), 40.0, "thesis", duration=1.0)


def test_health_uses_the_vehicle_statics(rough) -> None:
    from truckroad_sim.vehicle.params import preset
    from truckroad_sim.vehicle.statics import derive

    dv = derive(preset("thesis"))
    want = (dv.tyre_force_front,) * 2 + (dv.tyre_force_rear,) * 2
    first = rough.tyre_force[0]
    # the first record is lopsided here (more than 20 % between left and right) ...
    assert abs(first[0] - first[1]) > 0.2 * dv.tyre_force_front
    h = rough.health()
    # ... the ratings are not: symmetric, and the axle loads add up to the static weight
    assert h.static_load == pytest.approx(want, rel=1e-12)
    assert h.static_load_source == "vehicle statics"
    assert sum(h.static_load) == pytest.approx(dv.sprung_mass * GRAVITY, rel=0.25)
    np.testing.assert_allclose(h.bumpstop_limit, 4.0 * np.array(want))
    # from meta["vehicle"] alone (no recorded derived state) the same numbers
    only_vehicle = dataclasses.replace(
        rough, meta={k: v for k, v in rough.meta.items() if k != "derived"}
    )
    assert only_vehicle.health().static_load == pytest.approx(want, rel=1e-9)


def test_health_says_when_the_vehicle_is_unknown(rough) -> None:
    bare = dataclasses.replace(
        rough, meta={k: v for k, v in rough.meta.items() if k not in ("derived", "vehicle")}
    )
    h = bare.health()
    assert h.static_load_source.startswith("first record")
    np.testing.assert_allclose(h.static_load, rough.tyre_force[0])
    assert "vehicle unknown" in h.summary()
    assert h.to_dict()["static_load_source"] == h.static_load_source


# --- F3: sweep rows carry the health flags, the closing line counts them ---

STUDY = """
name = "absurd"
scenario = "iso_c_1km"
seeds = 1
seed = 3
[grid]
"road.segments.0.length" = [100.0]
"road.segments.0.iso_class" = ["H"]
"drive.speed" = [50.0]
"estimator.skip" = [5.0]
"""


def test_a_class_h_drive_at_50_m_s_is_flagged_in_its_row(tmp_path) -> None:
    from truckroad_sim.validation.case import run_group
    from truckroad_sim.validation.sweep import load_sweep

    study = tmp_path / "study.toml"
    study.write_text(STUDY)
    (row,) = run_group(load_sweep(study).cases())
    assert row["drive_ok"] is False
    assert "off the ground" in row["drive_flags"]
    assert row["drive_flags"].count(" | ") >= 1


def test_the_sweep_closing_line_counts_implausible_drives(tmp_path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    from truckroad_sim.cli.sweep import _implausible

    assert _implausible(tmp_path) == ""  # nothing written yet
    rows = {"case_id": ["a", "b", "c", "d"], "drive_ok": [True, False, None, False]}
    pq.write_table(pa.table(rows), tmp_path / "results.parquet")
    assert _implausible(tmp_path / "results.parquet") == (
        ", 2 implausible drives (see their 'drive_flags' column)"
    )
    pq.write_table(pa.table({"case_id": ["a"]}), tmp_path / "results.parquet")
    assert _implausible(tmp_path / "results.parquet") == ""  # rows of an older version


# --- F5: no test binds the Dask dashboard's fixed port 8787 ---


def test_local_clusters_never_bind_the_dashboard_port() -> None:
    calls = 0
    for path in [*ROOT.glob("tests/*.py"), *ROOT.glob("src/**/*.py")]:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            if (f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")) != (
                "LocalCluster"
            ):
                continue
            calls += 1
            kw = {k.arg: k.value for k in node.keywords}
            ok = "dashboard_address" in kw and (
                isinstance(kw["dashboard_address"], ast.Constant)
                and kw["dashboard_address"].value in (None, ":0")
            )
            assert ok, f"{path.name}:{node.lineno}: pass dashboard_address=None (or ':0')"
    assert calls >= 2  # the Dask sweep tests exist, so the scan saw them


# --- F6: truckroad estimate prints one line per CAN log warning, hints --level ---


def test_estimate_prints_can_log_warnings_on_one_line(tmp_path, capsys) -> None:
    from truckroad_sim.can import encode, write_log
    from truckroad_sim.cli.main import main
    from truckroad_sim.sensors import bus_signals_from_drive

    rng = np.random.default_rng(5)
    drive = simulate(generate(RoadSpec.iso("C", 400.0), 2), 20.0, "thesis", duration=15.0)
    path = write_log(
        encode(bus_signals_from_drive(drive, rng, "spec", "spec"), rng), tmp_path / "d.blf"
    )
    cut = tmp_path / "cut.blf"
    cut.write_bytes(path.read_bytes()[: int(0.8 * path.stat().st_size)])
    main(["estimate", str(cut)])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "truncated BLF" in ln]
    assert len(lines) == 1 and lines[0].startswith(f"truckroad: warning: {cut}: truncated BLF")
    assert "CanLogWarning" not in err and "warnings.warn" not in err


def test_estimate_hint_names_the_level_option(tmp_path, capsys) -> None:
    from truckroad_sim.cli.main import main

    t = np.arange(0, 20, 0.01)
    p = tmp_path / "series.csv"
    np.savetxt(p, np.column_stack([t, 20 + 0 * t]), delimiter=",", header="time,speed", comments="")
    assert main(["estimate", str(p)]) != 0
    err = capsys.readouterr().err
    assert "--level" in err and "level='attribute name'" not in err

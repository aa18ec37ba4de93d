"""Sweep guards: confined paths, output folders checked first, size limits, the study loader
under random bad input, and the `truckroad studies` listing."""

from __future__ import annotations

import argparse
import json
import math
import os
import tracemalloc
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from truckroad_sim.cli.main import build_parser, main
from truckroad_sim.config import ConfigError
from truckroad_sim.limits import drive_bytes, format_bytes, road_bytes
from truckroad_sim.resources import scenarios_dir
from truckroad_sim.scenario import DEFAULT_TIMESTEP, INTEGRATOR_STEPS, DriveScenario
from truckroad_sim.validation.sweep import SizeLimits, case_memory, load_sweep
from truckroad_sim.vehicle import build_model, mjcf

STUDY = """
name = "{name}"
scenario = "{scenario}"
seeds = 1
seed = 3
[grid]
"road.segments.0.length" = [100.0]
"drive.speed" = [25.0]
"estimator.skip" = [5.0]
"""


def _write(folder: Path, name="guarded", scenario="iso_c_1km", extra="", file="study.toml"):
    p = folder / file
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(STUDY.format(name=name, scenario=scenario) + extra)
    return p


# --- paths ---


@pytest.mark.parametrize("name", ["/tmp/evil", "../escape", "a/../../b", "sub/dir", ".hidden", ""])
def test_study_names_that_could_leave_the_output_folder_are_refused(tmp_path, name):
    with pytest.raises(ConfigError, match=r"key 'name'") as exc:
        load_sweep(_write(tmp_path, name=name))
    assert str(tmp_path / "study.toml") in str(exc.value)


@pytest.mark.parametrize(
    "ref",
    ["../../../../etc/passwd", "/etc/passwd", "../outside.toml", "sub/../../outside.toml"],
)
def test_scenario_references_outside_the_allowed_roots_are_refused(tmp_path, ref):
    (tmp_path / "outside.toml").write_text((scenarios_dir() / "iso_c_1km.toml").read_text())
    study = _write(tmp_path / "studies", scenario=ref)
    with pytest.raises(ConfigError, match=r"key 'scenario'.*(leaves the allowed|may only name)"):
        load_sweep(study)


def test_scenario_references_inside_the_roots_resolve(tmp_path):
    base = (scenarios_dir() / "iso_c_1km.toml").read_text().replace("iso_c_1km", "mine")
    (tmp_path / "bases").mkdir()
    (tmp_path / "bases" / "mine.toml").write_text(base.replace("seed = 1", "seed = 5"))
    assert load_sweep(_write(tmp_path, scenario="bases/mine.toml")).base.name == "mine"
    assert load_sweep(_write(tmp_path, scenario="bases/mine")).base.name == "mine"
    assert load_sweep(_write(tmp_path, scenario="iso_c_1km")).base.name == "iso_c_1km"
    # an explicit base (the command line's --scenario) may be anywhere
    elsewhere = tmp_path / "elsewhere.toml"
    elsewhere.write_text(base)
    study = _write(tmp_path / "studies", scenario="../elsewhere.toml")
    assert load_sweep(study, base_scenario=elsewhere.resolve()).base.name == "mine"


def test_cli_scenario_option_overrides_a_refused_reference(tmp_path, capsys):
    study = _write(tmp_path / "studies", scenario="/etc/passwd")
    out = tmp_path / "out"
    assert main(["sweep", str(study), "-o", str(out), "--limit", "1", "--workers", "1"]) == 2
    assert "--scenario on the command line" in capsys.readouterr().err
    base = scenarios_dir() / "iso_c_1km.toml"
    args = ["sweep", str(study), "-o", str(out), "--scenario", str(base), "--workers", "1"]
    assert main(args) == 0
    assert json.loads((out / "sweep.json").read_text())["base_scenario"]["name"] == "iso_c_1km"


def test_bundled_study_names_do_not_walk_paths(capsys):
    assert main(["sweep", "../studies/thesis_quick", "--limit", "1"]) == 2
    assert "no such sweep file, nor a bundled study" in capsys.readouterr().err


@pytest.mark.parametrize("sub", ["", "sub", "sub/deeper"])
def test_an_output_folder_that_is_or_lies_under_a_file_fails_before_simulating(
    tmp_path, capsys, sub, monkeypatch
):
    import truckroad_sim.validation.runner as runner

    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    study = _write(tmp_path, extra='"road.segments.0.iso_class" = ["A", "B", "C", "D"]\n')
    out = afile / sub if sub else afile
    started = []  # refused up front: the 4 simulations are never started
    monkeypatch.setattr(runner, "run_sweep", lambda *a, **k: started.append(a))
    assert main(["sweep", str(study), "-o", str(out), "--workers", "1"]) == 2
    err = capsys.readouterr().err
    assert f"output folder {out}" in err and "file, not a folder" in err
    assert "Traceback" not in err
    assert afile.read_text() == "not a folder"
    assert not started


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into a read-only folder")
def test_an_unwritable_output_folder_fails_before_simulating(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["sweep", str(_write(tmp_path)), "-o", str(ro / "x"), "--workers", "1"]) == 2
    finally:
        ro.chmod(0o700)
    assert "not writable" in capsys.readouterr().err


# --- size guards ---


def test_a_hundred_million_seeds_are_refused_at_once(tmp_path):
    study = _write(tmp_path)
    study.write_text(study.read_text().replace("seeds = 1", "seeds = 100000000"))
    tracemalloc.start()
    try:
        with pytest.raises(ConfigError, match=r"100000000 seeds .* limit of 100000 .*--max-cases"):
            load_sweep(study)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # refused before building anything: 1e8 seed indices would take over 800 MB
    assert peak < 20e6, peak


def test_too_many_cases_name_the_count_and_the_limit(tmp_path, capsys):
    study = _write(tmp_path, extra='"road.segments.0.iso_class" = ["A", "B", "C", "D"]\n')
    with pytest.raises(ConfigError, match=r"1 seeds x 4 grid points = 4 cases, .* limit of 3"):
        load_sweep(study, limits=SizeLimits(max_cases=3))
    assert main(["sweep", str(study), "--max-cases", "3", "-o", str(tmp_path / "o")]) == 2
    assert "limit of 3" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
    # a limit below one case names the option (it printed the dataclass's repr)
    assert main(["sweep", str(study), "--max-cases", "0", "-o", str(tmp_path / "o")]) == 2
    assert "--max-cases 0: give a whole number of cases >= 1" in capsys.readouterr().err


@pytest.mark.parametrize("length", [5.0, 24.0])
def test_a_road_too_short_for_one_evaluation_is_refused_at_load(tmp_path, capsys, length):
    study = _write(tmp_path)
    study.write_text(study.read_text().replace("[100.0]", f"[{length}]"))
    with pytest.raises(ConfigError) as exc:
        load_sweep(study)
    msg = str(exc.value)
    # file, key, value, the minimum and why (thesis fit: the 0.125 cycles/m third-octave)
    assert str(study) in msg and "key 'road.segments'" in msg
    assert f"the road is {length:g} m long" in msg and "need(s) at least" in msg
    assert "finest band (centre 0.125 cycles/m)" in msg and "wheelbase (3.7 m" in msg
    assert main(["sweep", str(study), "-o", str(tmp_path / "o")]) == 2
    assert "need(s) at least" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_an_analysed_distance_too_short_for_one_evaluation_is_refused_at_load(tmp_path):
    study = _write(tmp_path, extra='"estimator.distance" = [30.0]\n')
    with pytest.raises(ConfigError, match=r"key 'estimator.distance': value 30 m is shorter"):
        load_sweep(study)


def test_the_short_road_minimum_is_enough_and_not_far_too_much(tmp_path, monkeypatch):
    """Just above the minimum a case runs end to end; 6 m below it the evaluation itself
    fails (the guard bypassed), so the minimum is neither arbitrary nor loose."""
    from truckroad_sim.validation import sweep as sweep_module
    from truckroad_sim.validation.case import run_group

    sc = load_sweep(_write(tmp_path)).cases()[0].scenario
    need, _ = sweep_module.analysed_minimum(sc)
    # thesis band: 1 / (0.125 * (2^(1/6) - 2^(-1/6))) = 34.5 m per Welch segment, two of
    # them, 2 dx of rounding, and a 2.5 m level-sample spacing (25 m/s, 10 Hz) at each end
    width = 0.125 * (2 ** (1 / 6) - 2 ** (-1 / 6))
    assert need == pytest.approx(2 / width + 2 * 0.05 + 2 * 2.5, abs=1e-9)
    minimum = 3.7 + 5.0 + need
    study = _write(tmp_path)
    study.write_text(study.read_text().replace("[100.0]", f"[{minimum + 0.5:.3f}]"))
    row = run_group(load_sweep(study).cases())[0]
    assert row["distance"] > 2 / width and math.isfinite(row["true_gd_n0_band"])
    study.write_text(study.read_text().replace(f"[{minimum + 0.5:.3f}]", f"[{minimum - 6:.3f}]"))
    with pytest.raises(ConfigError, match="need"):
        load_sweep(study)
    monkeypatch.setattr(sweep_module.Sweep, "check_road_length", lambda self: None)
    with pytest.raises(ValueError, match="no usable frequency band"):
        run_group(load_sweep(study).cases())


def test_package_versions_are_read_once_per_process(monkeypatch):
    from truckroad_sim import provenance

    calls = []
    real = provenance.version
    monkeypatch.setattr(provenance, "version", lambda d: calls.append(d) or real(d))
    provenance._versions.cache_clear()
    try:
        first = provenance.versions()
        assert calls == list(provenance.STACK)  # one metadata read per distribution
        first["numpy"] = "tampered"  # a caller's copy, not the cache
        for _ in range(5):
            assert provenance.versions()["numpy"] == real("numpy")
            provenance.provenance(seed=1)
        assert len(calls) == len(provenance.STACK)
    finally:
        provenance._versions.cache_clear()


def test_a_study_file_that_is_not_utf8_names_the_file(tmp_path, capsys):
    study = tmp_path / "latin1.toml"
    study.write_bytes(_write(tmp_path).read_bytes().replace(b'"guarded"', b'"caf\xe9"'))
    with pytest.raises(ConfigError, match=r"not UTF-8 text .*offset") as exc:
        load_sweep(study)
    assert str(study) in str(exc.value)
    assert main(["sweep", str(study), "-o", str(tmp_path / "o")]) == 2
    assert str(study) in capsys.readouterr().err


def test_the_memory_estimate_counts_road_and_drive_samples(tmp_path):
    sc = load_sweep(_write(tmp_path)).cases()[0].scenario
    n_road, n_drive, nbytes = case_memory(sc)
    assert n_road == round(100.0 / 0.05) + 1
    # 4 s of driving at the step of the compiled default model (no integrator in the study)
    assert sc.drive.integrator is None and sc.drive.timestep is None
    dt = build_model(sc.vehicle.preset).model.opt.timestep
    assert n_drive == round(100.0 / 25.0 / dt)
    assert nbytes == road_bytes(n_road) + drive_bytes(n_drive)
    slow = load_sweep(_write(tmp_path, extra='"drive.record_every" = [10]\n')).cases()[0]
    assert case_memory(slow.scenario)[1] == n_drive // 10


def test_the_scenario_step_table_matches_the_model():
    """The scenario's step of each integrator is the step the model is compiled with."""
    assert DriveScenario().step == build_model("unladen").model.opt.timestep == DEFAULT_TIMESTEP
    for name, dt in INTEGRATOR_STEPS.items():
        assert DriveScenario(integrator=name).step == dt == mjcf.INTEGRATOR_STEPS[name]
        assert build_model("unladen", integrator=name).model.opt.timestep == dt
    assert DriveScenario(integrator="implicitfast", timestep=5e-4).step == 5e-4


def test_a_twenty_thousand_km_road_is_refused_with_estimate_and_limit(tmp_path, monkeypatch):
    monkeypatch.setenv("TRUCKROAD_MAX_MEMORY_GB", "4")
    study = _write(tmp_path)
    study.write_text(study.read_text().replace("[100.0]", "[2e7]"))
    with pytest.raises(ConfigError) as exc:
        load_sweep(study)
    msg = str(exc.value)
    # 4e8 road samples x 100 B + 8e5 s (25 m/s) / model step drive records x 1100 B (+ 30
    # MB of chunk buffers): at 2 ms (RK4) 4e8 records; at 1 ms it would be 920 GB
    n_drive = round(2e7 / 25.0 / DriveScenario().step)
    nbytes = road_bytes(round(2e7 / 0.05) + 1) + drive_bytes(n_drive)
    assert "4e+08 road samples" in msg and f"{n_drive:.3g} recorded drive samples" in msg
    assert f"about {format_bytes(nbytes)}" in msg and "limit of 4 GB" in msg
    assert "length=20000000.0" in msg
    assert "TRUCKROAD_MAX_MEMORY_GB" in msg


def test_memory_limit_from_the_environment_and_the_cli(tmp_path, monkeypatch, capsys):
    study = _write(tmp_path)
    study.write_text(study.read_text().replace("[100.0]", "[2000.0]"))  # about 120 MB
    assert load_sweep(study, limits=SizeLimits(max_memory=10**9)).n_cases == 1
    monkeypatch.setenv("TRUCKROAD_MAX_MEMORY_GB", "0.05")
    with pytest.raises(ConfigError, match=r"limit of 50 MB"):
        load_sweep(study)
    monkeypatch.setenv("TRUCKROAD_MAX_MEMORY_GB", "lots")
    with pytest.raises(ValueError, match="TRUCKROAD_MAX_MEMORY_GB='lots'"):
        load_sweep(study)
    monkeypatch.delenv("TRUCKROAD_MAX_MEMORY_GB")
    argv = ["sweep", str(study), "--max-memory", "0.02", "-o", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "limit of 20 MB" in capsys.readouterr().err
    # recording every 10th step lowers the estimate below the limit
    study.write_text(study.read_text() + '"drive.record_every" = [10]\n')
    assert load_sweep(study, limits=SizeLimits(max_memory=int(0.05e9))).n_cases == 1


def test_more_workers_than_memory_for_their_cases_is_refused(tmp_path):
    from truckroad_sim.validation import runner

    study = _write(tmp_path, extra='"road.segments.0.iso_class" = ["A", "B", "C", "D"]\n')
    sweep = load_sweep(study)
    per_case = case_memory(sweep.cases()[0].scenario)[2]  # 100 m: about 35 MB
    with pytest.raises(ConfigError, match=r"4 workers x .* run with --workers 2"):
        runner.run_sweep(
            sweep, tmp_path / "out", workers=4, progress=False, max_memory=int(2.5 * per_case)
        )
    assert not (tmp_path / "out" / "sweep.json").exists()  # refused before writing


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").is_file(), reason="reads VmHWM from /proc")
def test_the_memory_estimate_bounds_the_measured_peak(tmp_path):
    """Peak RSS of a 3 km case minus that of a 100 m case (two fresh processes, so the
    imports cancel) against the difference of the estimates: below it (the estimate is
    meant as a bound) and not absurdly so (above a third of it)."""
    import subprocess
    import sys

    def peak(length: float) -> tuple[int, int]:
        study = _write(tmp_path / f"m{length:g}")
        study.write_text(study.read_text().replace("[100.0]", f"[{length}]"))
        code = (
            "from pathlib import Path\n"
            "from truckroad_sim.validation.sweep import load_sweep\n"
            "from truckroad_sim.validation.case import run_group\n"
            f"run_group(load_sweep({str(study)!r}).cases())\n"
            # VmHWM, not ru_maxrss: Linux carries the parent's ru_maxrss over fork + exec
            "hwm = [ln for ln in Path('/proc/self/status').read_text().splitlines()\n"
            "       if ln.startswith('VmHWM:')][0]\n"
            "print(int(hwm.split()[1]) * 1024)\n"
        )
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        return int(out.stdout.split()[-1]), case_memory(load_sweep(study).cases()[0].scenario)[2]

    (small, est_small), (big, est_big) = peak(100.0), peak(3000.0)
    assert (est_big - est_small) / 3 < big - small < est_big - est_small


# --- the study loader under random bad input ---

_KEYS = st.sampled_from(
    [
        "drive.speed",
        "road.segments.0.length",
        "road.segments.0.iso_class",
        "road.segments.1.length",
        "road.dx",
        "sensors.level_chain",
        "estimator.distance",
        "estimator.skip",
        "vehicle.preset",
        "drive.record_every",
        "drive",
        "seed",
        "nope.nothing",
        "",
        "road..dx",
        "drive.speed.x",
    ]
)
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**63), 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
    st.sampled_from(["A", "C", "H", "analog", "thesis", "../x", "/etc/passwd", "iso_c_1km"]),
)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=6,
)


def _toml(value) -> str:
    """Our own tiny TOML writer (inline forms only), for values hypothesis makes."""
    if value is None:
        return '""'  # TOML has no null
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml(v)}" for k, v in value.items()) + "}"


_TOP = st.fixed_dictionaries(
    {},
    optional={
        "name": st.one_of(st.text(max_size=10), _SCALARS, st.just("ok_name")),
        "scenario": st.one_of(_SCALARS, st.just("iso_c_1km")),
        "seeds": st.one_of(_SCALARS, st.lists(st.integers(-3, 10), max_size=4)),
        "seed": _SCALARS,
        "description": _VALUES,
        "claims": _VALUES,
        "grid": st.dictionaries(_KEYS, _VALUES, max_size=3) | _SCALARS,
        "zip": st.dictionaries(_KEYS, _VALUES, max_size=2) | _SCALARS,
        "colour": _SCALARS,
    },
)


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(data=_TOP)
def test_random_study_files_never_raise_anything_but_a_clear_error(tmp_path, data):
    path = tmp_path / "random.toml"
    lines = [f"{json.dumps(k)} = {_toml(v)}" for k, v in data.items()]
    path.write_text("\n".join(lines) + "\n")
    error = _load_error(path)
    if isinstance(error, ConfigError):
        assert str(path) in str(error)  # names the file
    elif isinstance(error, FileNotFoundError):
        assert "no such" in str(error)
    else:
        assert error.n_cases == len(error.cases()) >= 1  # a valid study after all


def _load_error(path: Path):
    """The clear error load_sweep gives (anything else propagates and fails the test),
    or the sweep when the file happens to be valid."""
    try:
        return load_sweep(path)
    except (ConfigError, FileNotFoundError) as exc:
        return exc


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(blob=st.binary(max_size=200), cut=st.integers(0, 400))
def test_corrupted_or_truncated_study_files_give_a_clear_error(tmp_path, blob, cut):
    good = (scenarios_dir() / "studies" / "thesis_quick.toml").read_bytes()
    path = tmp_path / "broken.toml"
    path.write_bytes(good[:cut] + blob)
    error = _load_error(path)
    if isinstance(error, (ConfigError, FileNotFoundError)):
        assert str(path) in str(error)


# --- the studies listing and the help ---


def test_truckroad_studies_lists_every_bundled_study(capsys):
    assert main(["studies"]) == 0
    text = capsys.readouterr().out
    for p in (scenarios_dir() / "studies").glob("*.toml"):
        sweep = load_sweep(p)
        assert f"{sweep.name}  [" in text
        assert sweep.description in text
        assert f"{sweep.n_cases} cases" in text
    assert text.count("expected duration about") == len(
        list((scenarios_dir() / "studies").glob("*.toml"))
    )


def test_every_sweep_option_has_help():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("sweep", "studies", "report"):
        for action in sub.choices[command]._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help and action.help != argparse.SUPPRESS, (command, action.dest)


def test_expected_work_counts_the_identification_drives(repo_root) -> None:
    """load_mismatch: 2 classes x 3 vehicles x 2 seeds drives of 1.5 km at 20 m/s, and per
    vehicle and test class the identified response's calibration drives: 3 km on each of
    the two other classes of B, C, D at 0.75 and 1.25 x 20 m/s."""
    from truckroad_sim.validation.sweep import expected_work

    n, seconds = expected_work(load_sweep(repo_root / "scenarios/studies/load_mismatch.toml"))
    drives = 2 * 3 * 2 * 1500.0 / 20.0
    calibration = 2 * 3 * 2 * (3000.0 / 15.0 + 3000.0 / 25.0)
    assert n == 2 * 3 * 2 + 2 * 3
    assert seconds == pytest.approx(drives + calibration)

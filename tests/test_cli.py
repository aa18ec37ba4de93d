"""The command line: help everywhere, the main job, road subcommands, clear errors."""

import io
import itertools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import truckroad_sim
from truckroad_sim.cli.main import _one_line_warnings, build_parser, main
from truckroad_sim.resources import list_scenarios, models_dir, scenario_path, scenarios_dir
from truckroad_sim.road import load_profile
from truckroad_sim.scenario import load_scenario


def _subcommand_paths(parser, prefix=()):
    import argparse

    yield prefix
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _subcommand_paths(sub, (*prefix, name))


def test_help_everywhere(capsys):
    paths = list(_subcommand_paths(build_parser()))
    assert ("road", "classify") in paths
    assert ("run",) in paths
    for path in paths:
        with pytest.raises(SystemExit) as exc:
            main([*path, "--help"])
        assert exc.value.code == 0
        assert "usage: truckroad" in capsys.readouterr().out


def test_python_dash_m_runs():
    out = subprocess.run(
        [sys.executable, "-m", "truckroad_sim", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.startswith("truckroad_sim ")


def test_bundled_resources_are_found():
    assert (models_dir() / "README.md").is_file()
    assert "country_route" in list_scenarios()
    assert scenario_path("country_route") == scenarios_dir() / "country_route.toml"
    for name in list_scenarios():
        load_scenario(name)  # every bundled scenario is valid


def test_road_stage_on_the_bundled_scenario(tmp_path, capsys):
    assert main(["run", "country_route", "-o", str(tmp_path), "--road-only"]) == 0
    out = tmp_path / "country_route"
    for name in ("road.npz", "road.crg", "road_psd.png", "road_profile.png", "road_summary.json"):
        assert (out / name).stat().st_size > 0
    assert not (out / "drive.npz").exists()
    summary = json.loads((out / "road_summary.json").read_text())
    sc = load_scenario("country_route")
    assert [r["iso_class"] for r in summary["segments"]] == [s.iso_class for s in sc.road.segments]
    assert all(abs(r["error_db"]) < 1.0 for r in summary["segments"])
    assert summary["provenance"]["truckroad_sim"]
    npz, crg = load_profile(out / "road.npz"), load_profile(out / "road.crg")
    assert np.max(np.abs(npz.left - crg.left)) < 1e-7
    assert "[4/4]" in capsys.readouterr().out


def test_run_takes_one_scenario_through_the_whole_chain(tmp_path, repo_root):
    # road -> MuJoCo truck -> ECU -> BLF log -> decoded -> Method 1 along the route
    assert main(["run", "country_route", "-o", str(tmp_path)]) == 0
    out = tmp_path / "country_route"
    for name in (
        "drive.npz",
        "drive_signals.png",
        "drive.blf",
        "drive.blf.truth.npz",
        "estimate_psd.png",
        "estimate_along.png",
        "run_summary.json",
    ):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "run_summary.json").read_text())
    assert summary["drive_health"]["ok"], summary["drive_health"]["flags"]
    # No larger than needed: float64 made 93 MB for the drive and as much again for the
    # sidecar at the former 1 ms step; float32 but t/speed/x gives 23 MB each at the
    # RK4 2 ms default.
    assert (out / "drive.npz").stat().st_size < 50e6
    assert (out / "drive.blf.truth.npz").stat().st_size < 50e6
    every = summary["windows"]
    assert len(every) >= 20  # 500 m windows every 250 m over 6 km
    for w in every:
        assert (w["status"] == "valid") == w["valid"]
        assert bool(w["reason"]) == (not w["valid"]), w  # every refusal says why
    # The class D stretch: the thesis truck's rear tyres leave the ground there, and the
    # estimator's lift-off guard refuses every window on it, saying so.
    d = [w for w in every if w["true_class"] == "D"]
    assert d and all(w["status"] == "refused" and "lift-off" in w["reason"] for w in d), d
    # Windows wholly inside one segment of class A-C: few false alarms. Issue 12's target
    # is at most 5 % of good estimates flagged, over many seeds; one drive's dozen
    # correlated windows cannot resolve 5 %, so at most one may be refused (the roll-off
    # guard at its 1.45 dB limit refuses one class A window that is 0.25 dB off).
    bounds = np.asarray(load_scenario("country_route").road.boundaries)  # segment limits [m]
    inside = [
        w
        for w in every
        if w["true_class"] != "D"
        and np.searchsorted(bounds, w["start_m"], "right") == np.searchsorted(bounds, w["stop_m"])
    ]
    assert len(inside) >= 10
    assert sum(not w["valid"] for w in inside) <= 1, [w for w in inside if not w["valid"]]
    # Valid means trustworthy: within 1.5 dB of the road driven (issue 12's guard target:
    # every estimate more than 1.5 dB off is flagged).
    for w in every:
        if w["valid"]:
            assert abs(w["error_db"]) <= 1.5, w
    # Accuracy on the independent (non-overlapping, 500 m apart) windows only.
    indep = [w for w in every if w["independent"]]
    assert all(b["start_m"] >= a["stop_m"] - 1e-6 for a, b in itertools.pairwise(indep))
    assert len(indep) == (len(every) + 1) // 2  # every second of the half-overlapping windows
    acc = summary["along_road"]
    valid = [w for w in indep if w["valid"]]
    assert acc["independent"] == len(indep) and acc["independent_valid"] == len(valid)
    assert acc["text"] == summary["windows_right"]
    assert acc["text"].startswith(f"{acc['independent_right']} of {len(valid)} valid independent")
    # A valid window within 1.5 dB can be in the wrong class only if its road lies within
    # 1.5 dB of a class limit (A/B 32e-6, B/C 128e-6, C/D 512e-6 m^3).
    limits_db = 10 * np.log10([32e-6, 128e-6, 512e-6, 2048e-6])
    for w in valid:
        if w["m1_class"] != w["true_class"]:
            true_db = 10 * np.log10(w["true_gd_n0_m3"])
            assert np.min(np.abs(true_db - limits_db)) <= 1.5, w
    assert acc["right_share"] >= 0.8
    # Method 2 follows the route's roughness: the class D stretch is the roughest (all
    # windows: Method 1's guards refuse class D, where the rear tyres lift off)
    d = [w["m2_index_m"] for w in every if w["true_class"] == "D"]
    a = [w["m2_index_m"] for w in every if w["true_class"] == "A"]
    assert min(d) > 3 * max(a)
    # The README's rows of `run` and `drive` describe this run.
    readme = " ".join((repo_root / "README.md").read_text().split())
    head = acc["text"].split(" (")[0]  # "8 of 8 valid independent windows right"
    assert f'("{head}"' in readme, acc["text"]
    lift = [w for w in indep if not w["valid"] and "lift-off" in w["reason"]]
    roll = [w for w in indep if not w["valid"] and "rolls off" in w["reason"]]
    assert len(lift) + len(roll) + len(valid) == len(indep)
    assert {w["true_class"] for w in lift} == {"D"} and {w["true_class"] for w in roll} == {"A"}
    text = (
        f"of the {len(indep)}, the {len(lift)} on class D are refused by the lift-off guard "
        f"and {len(roll)} on class A by the roll-off guard, a false alarm "
        f"{abs(roll[0]['error_db']):.2f} dB off"
    )
    assert text in readme, text
    size = (out / "drive.npz").stat().st_size / 1e6
    assert f"{size:.0f} MB for the 6 km route" in readme, size


def test_road_generate_classify_plot(tmp_path, capsys):
    f = tmp_path / "c.npz"
    assert (
        main(
            [
                "road",
                "generate",
                "--class",
                "C",
                "--length",
                "800",
                "--seed",
                "3",
                "-o",
                str(f),
                "-o",
                str(tmp_path / "c.csv"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "road",
                "classify",
                str(f),
                "--json",
                str(tmp_path / "c.json"),
                "--plot",
                str(tmp_path / "c.png"),
            ]
        )
        == 0
    )
    assert "ISO 8608 class C" in capsys.readouterr().out
    assert json.loads((tmp_path / "c.json").read_text())["iso_class"] == "C"
    assert main(["road", "plot", str(f), "--kind", "profile", "-o", str(tmp_path / "p.png")]) == 0
    assert (tmp_path / "p.png").stat().st_size > 0
    assert (tmp_path / "c.png").stat().st_size > 0
    assert main(["road", "classify", str(f), "--start", "100", "--stop", "700"]) == 0


@pytest.mark.parametrize(
    ("toml", "match"),
    [
        ('name = "x"\n[road]\ndx = 0.05\n', "road.segments': missing"),
        ('name = "x"\n[road]\n[[road.segments]]\nlength = 100.0\niso_class = "Q"\n', "unknown ISO"),
        (
            'name = "x"\ncolour = "red"\n[road]\n[[road.segments]]\nlength = 100.0\n'
            'iso_class = "C"\n',
            "key 'colour': unknown key",
        ),
        (
            'name = "x"\n[road]\ndx = 0.5\n[[road.segments]]\nlength = 100.0\niso_class = "C"\n',
            "too coarse",
        ),
        ('name = "x"\n[road\n', "not valid TOML"),
        (
            'name = "x"\n[road]\n[[road.segments]]\nlength = -1.0\niso_class = "C"\n',
            "segments\\[0\\]': segment length must be a positive",
        ),
    ],
)
def test_bad_scenarios_give_clear_errors(tmp_path, capsys, toml, match):
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    assert main(["run", str(f), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(f) in err
    assert __import__("re").search(match, err), err


def test_unknown_scenario_lists_the_bundled_ones(capsys):
    assert main(["run", "no_such_scenario"]) == 2
    assert "country_route" in capsys.readouterr().err


def test_unit_mistake_in_a_series_file_is_one_warning_line(tmp_path, capsys) -> None:
    """A level column in mm: the estimate still runs, and stderr carries one line saying
    so (not Python's two-line warning with the library's path and source line)."""
    rng = np.random.default_rng(1)
    t = np.arange(6000) / 100.0
    level_mm = 5.0 * rng.standard_normal(t.size)
    f = tmp_path / "mm.csv"
    np.savetxt(f, np.c_[t, np.full(t.size, 20.0), level_mm], delimiter=",",
               header="time,speed,level", comments="")  # fmt: skip
    assert main(["estimate", str(f)]) == 0
    err = capsys.readouterr().err
    (line,) = [x for x in err.splitlines() if "is it in mm?" in x]
    assert line.startswith("truckroad: warning: ")
    assert "signals.py" not in err


# a source file of the package, as the warnings machinery names it (main.py resolves it)
_PKG_FILE = str(Path(truckroad_sim.__file__).resolve().parent / "x.py")


def test_the_one_line_warning_goes_to_the_file_it_is_given(capsys) -> None:
    """warnings.showwarning may be called with a file: the package's one-line form is
    written there, not to stderr; other warnings still go to the fallback."""
    seen = []
    show = _one_line_warnings(lambda *a: seen.append(a))
    buf = io.StringIO()
    show(UserWarning("level in mm?\nsecond line"), UserWarning, _PKG_FILE, 1, buf)
    assert buf.getvalue() == "truckroad: warning: level in mm?; second line\n"
    show(UserWarning("to stderr"), UserWarning, _PKG_FILE, 1)
    assert capsys.readouterr().err == "truckroad: warning: to stderr\n"
    show(UserWarning("foreign"), UserWarning, "/elsewhere/x.py", 3, buf)
    assert len(seen) == 1 and "foreign" not in buf.getvalue()


def test_series_tables_with_semicolons_or_tabs_read_like_commas(tmp_path, capsys) -> None:
    """Tables exported by spreadsheet tools use ';' or tabs: the same numbers give the
    same estimate; decimal commas are refused with the reason."""
    rng = np.random.default_rng(2)
    t = np.arange(6000) / 100.0
    rows = np.c_[t, np.full(t.size, 20.0), 5e-3 * rng.standard_normal(t.size)]
    out = {}
    for name, sep in (("c", ","), ("s", ";"), ("t", "\t")):
        f = tmp_path / f"{name}.csv"
        np.savetxt(f, rows, delimiter=sep, header=sep.join(("time", "speed", "level")),
                   comments="")  # fmt: skip
        assert main(["estimate", str(f), "--json", str(tmp_path / f"{name}.json")]) == 0
        out[name] = json.loads((tmp_path / f"{name}.json").read_text())["method1"]["gd_n0_m3"]
    assert out["s"] == out["c"] == out["t"]
    bad = tmp_path / "dec.csv"
    bad.write_text((tmp_path / "s.csv").read_text().replace(".", ","))
    assert main(["estimate", str(bad)]) == 2
    assert "decimal commas are not read" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        # (on a regression these would run: no policies and one route keep that short)
        ["env", "evaluate", "--policies", "", "--count", "1", "--seeds", "abc"],
        ["env", "evaluate", "--policies", "", "--count", "1", "--seeds", "0,-1"],
        ["road", "generate", "--class", "C", "--length", "50", "--seed", "-3"],
        ["drive", "country_route", "--seed", "x"],
        ["run", "country_route", "--seed", "-1"],
    ],
)
def test_bad_seeds_name_the_option(argv, capsys, tmp_path):
    # --seeds abc was an unexpected ValueError (exit 1) and -1 ran the evaluation; the
    # --seed of road/drive/run reached numpy, whose error named no option
    with pytest.raises(SystemExit) as info:
        main([*argv, "-o", str(tmp_path / "out")] if argv[0] != "env" else argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    option = argv[-2]
    assert f"argument {option}: {argv[-1]!r}: give " in err and ">= 0" in err, err

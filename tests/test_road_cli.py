"""``truckroad road classify | plot`` on inputs the generator never writes: clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from truckroad_sim.cli.main import main
from truckroad_sim.road import RoadSpec, classify, generate


@pytest.fixture(scope="module")
def road():
    return generate(RoadSpec.iso("C", 600.0), 5)


def test_start_and_stop_zero_are_positions(road, tmp_path, capsys):
    path = road.save(tmp_path / "road.npz")
    # --stop 0 is an empty part, not "to the end" (it used to classify the whole road)
    assert main(["road", "classify", str(path), "--stop", "0"]) == 2
    err = capsys.readouterr().err
    assert "road.npz: --start/--stop: slice 0..0 m holds fewer than 2 samples" in err
    assert "covers 0 .. 600 m" in err
    out = tmp_path / "part.json"
    assert (
        main(["road", "classify", str(path), "--start", "0", "--stop", "300", "--json", str(out)])
        == 0
    )
    want = classify(road.slice(0.0, 300.0)).gd_n0  # the same part through the API
    assert json.loads(out.read_text())["gd_n0_m3"] == want


@pytest.mark.parametrize("command", ["classify", "plot"])
def test_too_short_a_road_is_an_error_naming_the_file(road, tmp_path, capsys, command):
    path = road.slice(0.0, 0.5).save(tmp_path / "stub.csv")  # 10 samples
    out = (
        ["-o", str(tmp_path / "x.png")]
        if command == "plot"
        else ["--json", str(tmp_path / "x.json")]
    )
    assert main(["road", command, str(path), *out]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"truckroad: error: {path}: ")
    assert err.count("\n") == 1


def test_track_width_reaches_foreign_crg_files(road, tmp_path, capsys):
    import pyopencrg

    v = np.array([-0.5, 0.0, 0.5])  # a 1 m wide scan: the default 1.82 m tracks are outside
    z = np.repeat(road.left[::2, None], v.size, axis=1)  # every long section: track C at 0.1 m
    path = tmp_path / "scan.crg"
    pyopencrg.CrgRoad(z, u_inc=0.1, v=v).save(str(path), fmt="KDBI")
    assert main(["road", "classify", str(path)]) == 2
    assert "(CLI: --track-width)" in capsys.readouterr().err
    out = tmp_path / "scan.json"
    assert main(["road", "classify", str(path), "--track-width", "0.8", "--json", str(out)]) == 0
    want = classify(road.left[::2], dx=0.1).gd_n0  # the surface is the track, at 0.1 m
    assert json.loads(out.read_text())["gd_n0_m3"] == pytest.approx(want, rel=1e-12)
    assert (
        main(["road", "plot", str(path), "--track-width", "0.8", "-o", str(tmp_path / "p.png")])
        == 0
    )
    assert main(["road", "classify", str(path), "--track-width", "-1"]) == 2
    assert "--track-width -1.0: give the wheel-track spacing" in capsys.readouterr().err

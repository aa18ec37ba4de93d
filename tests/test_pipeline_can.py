"""Road -> MuJoCo truck -> ECU signal -> J1939 log -> decode, end to end, and the CLI."""

import numpy as np
import pytest

from truckroad_sim.can import decode, encode, read_log, write_log
from truckroad_sim.can.truth import read_ground_truth
from truckroad_sim.cli.main import main
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.sensors import bus_signals_from_drive
from truckroad_sim.sim import simulate


@pytest.fixture(scope="module")
def drive():
    road = generate(RoadSpec.iso("C", 300.0), seed=4)
    return simulate(road, 20.0, "thesis", case="pipeline")


def test_simulated_drive_survives_the_bus(drive, tmp_path):
    rng = np.random.default_rng(0)
    bus = bus_signals_from_drive(drive, rng, "spec", "spec")
    frames = encode(bus, rng)
    log = decode(read_log(write_log(frames, tmp_path / "d.blf")))
    t, rl = log.series("ASC3.RelativeLevelRearAxleLeft")
    t = t + frames.t[0]
    # each decoded value is the 100 Hz ECU sample held at its frame time, to 0.05 mm
    # (half the 0.1 mm LSB) plus what the level moves within the 4 ms timing slack
    truth = np.interp(t, drive.t, drive.level)
    slack = 0.004 * np.max(np.abs(np.gradient(drive.level, drive.t))) + 0.01
    assert np.max(np.abs(rl - truth)) < 0.05e-3 + slack
    assert np.corrcoef(rl, truth)[0, 1] > 0.99
    _, p = log.series("ASC4.BellowPressureRearAxleLeft")
    assert np.all((p > 1e5) & (p < 1e6))  # Pa, a loaded bellows
    _, v = log.series("CCVS1.WheelBasedVehicleSpeed")
    np.testing.assert_allclose(v, 20.0, atol=1 / 256 / 3.6)
    _, w = log.series("VW.AxleWeight")
    rear = drive.tyre_force[:, 2:].sum(axis=1).mean() / 9.80665
    assert np.abs(w[-1] - rear) / rear < 0.03  # 5 s weighing average vs the mean tyre load


def test_cli_can_export_and_decode(drive, tmp_path, capsys):
    path = drive.save(tmp_path / "drive.npz")
    assert (
        main(
            [
                "can",
                "export",
                str(path),
                "-o",
                str(tmp_path / "d.blf"),
                "-o",
                str(tmp_path / "d.asc"),
                "--level-chain",
                "thesis_observed",
            ]
        )
        == 0
    )
    header, arrays = read_ground_truth(tmp_path / "d.blf")
    assert header["bus_meta"]["level_chain"] == "thesis_observed"
    assert "drive.level" in arrays
    assert main(["can", "decode", str(tmp_path / "d.asc"), "--npz", str(tmp_path / "dec.npz")]) == 0
    out = capsys.readouterr().out
    assert "ASC3.RelativeLevelRearAxleLeft" in out and "not available" in out
    with np.load(tmp_path / "dec.npz") as z:
        assert "ASC3.RelativeLevelRearAxleLeft.value" in z.files
    assert main(["can", "export", str(tmp_path / "missing.npz"), "-o", "x.blf"]) == 2


def test_cli_estimate_reads_a_drive_and_a_can_log(drive, tmp_path, capsys):
    import json

    path = drive.save(tmp_path / "drive.npz")
    assert main(["can", "export", str(path), "-o", str(tmp_path / "d.blf")]) == 0
    capsys.readouterr()
    levels = []
    for f in (path, tmp_path / "d.blf"):
        assert main(["estimate", str(f), "--json", str(tmp_path / "e.json")]) == 0
        out = capsys.readouterr().out
        assert "Method 1" in out and "Method 2" in out
        levels.append(json.loads((tmp_path / "e.json").read_text())["method1"]["gd_n0_m3"])
    assert main(["estimate", str(tmp_path / "d.blf"), "--plot", str(tmp_path / "e.png")]) == 0
    assert "with the true road PSD" in capsys.readouterr().out  # truth from the sidecar
    assert (tmp_path / "e.png").stat().st_size > 10_000
    # the 1 kHz truth and the 10 Hz / 0.1 mm bus signal give the same road level within
    # 1 dB (T4 on one drive; the axle load comes from the tyre forces and from VW)
    assert abs(10 * np.log10(levels[1] / levels[0])) < 1.0

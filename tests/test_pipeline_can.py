"""Road -> MuJoCo truck -> ECU signal -> J1939 log -> decode, end to end, and the CLI."""

import re
import warnings

import numpy as np
import pytest

from truckroad_sim.can import CanLogWarning, decode, encode, read_log, write_log
from truckroad_sim.can.truth import read_ground_truth
from truckroad_sim.cli.main import main
from truckroad_sim.constants import GRAVITY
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
    # Spec chain: the ECU samples the sensor at 100 Hz (the latest 1 kHz record) to 0.1 mm,
    # and a frame carries the sample held at its nominal time, which is within the jitter
    # (1.5 ms) and the bus queueing (< 3 ms) of the frame's stamp. So each decoded value
    # must be exactly one of the quantised sensor samples of the last 14.5 ms before the
    # stamp (or 1.5 ms after it), to float precision.
    fs = 1.0 / (drive.t[1] - drive.t[0])
    t_adc = drive.t[0] + np.arange(0.0, drive.t[-1] - drive.t[0], 0.01)
    y_adc = np.round(drive.level[np.floor((t_adc - drive.t[0]) * fs + 1e-6).astype(int)] / 1e-4)
    y_adc = y_adc * 1e-4
    lo = np.searchsorted(t_adc, t - 0.0145)
    hi = np.searchsorted(t_adc, t + 0.0015, side="right")
    err = np.array(
        [
            np.min(np.abs(y_adc[a:b] - v)) if b > a else np.inf
            for a, b, v in zip(lo, hi, rl, strict=True)
        ]
    )
    assert np.max(err) < 1e-9
    truth = np.interp(t, drive.t, drive.level)
    assert np.corrcoef(rl, truth)[0, 1] > 0.99
    _, p = log.series("ASC4.BellowPressureRearAxleLeft")
    assert np.all((p > 1e5) & (p < 1e6))  # Pa, a loaded bellows
    _, v = log.series("CCVS1.WheelBasedVehicleSpeed")
    np.testing.assert_allclose(v, 20.0, atol=1 / 256 / 3.6)
    _, w = log.series("VW.AxleWeight")
    rear = drive.tyre_force[:, 2:].sum(axis=1).mean() / GRAVITY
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


def test_asc3_rear_left_and_right_are_the_same_point_mirrored(drive):
    from truckroad_sim.sensors.bus import mirrored_sensor_level

    # The formula for the right sensor, mirrored to the left (y -> -y), must give the
    # drive's own rear-left sensor tendon exactly: same point on the other rail.
    g = drive.meta["vehicle"]["geometry"]
    mirrored = type("Mirror", (), {})()
    mirrored.extension = drive.extension[:, [0, 1, 3, 2]]
    mirrored.meta = drive.meta
    np.testing.assert_allclose(mirrored_sensor_level(mirrored), drive.level, rtol=0, atol=1e-12)
    assert g["sensor_y"] < 0.5 * g["bellows_spacing_rear"]  # between the bellows, not at one
    right = mirrored_sensor_level(drive)
    corner = drive.extension[:, 3]
    assert np.max(np.abs(right - corner)) > 1e-5  # not the corner extension (roll moves it)


def test_vw_reads_the_static_axle_load_exactly_at_standstill(tmp_path):
    from truckroad_sim.vehicle.params import preset

    road = generate(RoadSpec.iso("A", 100.0), seed=1)
    drive = simulate(road, 0.0, "thesis", duration=7.0, case="standstill")
    rng = np.random.default_rng(0)
    bus = bus_signals_from_drive(drive, rng)
    log = decode(read_log(write_log(encode(bus, rng), tmp_path / "s.blf")))
    _, w = log.series("VW.AxleWeight")
    m = preset("thesis").masses
    assert m.kingpin_load == 0.0  # solo tractor: the rear axle carries its own load only
    static = m.rear_axle_load
    assert w.size >= 6
    # one gravity constant for the simulated weight and the bus: 0.5 kg LSB
    np.testing.assert_allclose(w, static, rtol=0, atol=0.5)


def test_estimate_reports_a_truncated_log(drive, tmp_path, capsys):
    path = drive.save(tmp_path / "drive.npz")
    assert main(["can", "export", str(path), "-o", str(tmp_path / "d.blf")]) == 0
    blob = (tmp_path / "d.blf").read_bytes()
    (tmp_path / "cut.blf").write_bytes(blob[: int(0.8 * len(blob))])
    capsys.readouterr()
    assert main(["estimate", str(tmp_path / "cut.blf")]) == 0
    out, err = capsys.readouterr()
    # the CLI prints the reader's warning as one line naming the file (no Python warning text)
    assert re.search(r"warning: .*cut\.blf: truncated BLF: \d+ of \d+ bytes, \d+ of the \d+", err)
    assert "CanLogWarning" not in err
    assert "Method 1" in out


def test_can_export_of_a_drive_with_nan_levels_says_what_it_sent_as_not_available(
    drive, tmp_path, capsys
):
    import dataclasses

    # 3 s of NaN in the rear-left level (a diverged or gapped record): the spec chain
    # has no filter, so exactly the 10 Hz frames inside the gap go out as not available
    gap = (drive.t >= 5.0) & (drive.t < 8.0)
    level = np.where(gap, np.nan, drive.level)
    ext = drive.extension.copy()
    ext[gap, 2] = np.nan
    bad = dataclasses.replace(drive, level=level, extension=ext)
    path = bad.save(tmp_path / "nan.npz")
    assert main(["can", "export", str(path), "-o", str(tmp_path / "n.blf")]) == 0
    err = capsys.readouterr().err
    header, _ = read_ground_truth(tmp_path / "n.blf")
    log = decode(read_log(tmp_path / "n.blf"))
    rl = log["ASC3.RelativeLevelRearAxleLeft"]
    n_na = int(np.count_nonzero(np.isnan(rl.value)))
    assert 29 <= n_na <= 31  # 3 s at 10 Hz, give or take the frame at each edge
    msg = f"ASC3.RelativeLevelRearAxleLeft: {n_na} of {rl.value.size} frames"
    assert msg in err and "not available" in err
    assert any(msg in w for w in header["encode_warnings"])  # recorded with the truth
    rng = np.random.default_rng(0)
    with pytest.warns(CanLogWarning) as record:
        frames = encode(bus_signals_from_drive(bad, rng, "spec", "spec"), rng)
    # rear left and its mirror on the right (both read the left extension), nothing else
    assert [str(w.message).split(":")[0] for w in record] == [
        "ASC3.RelativeLevelRearAxleLeft",
        "ASC3.RelativeLevelRearAxleRight",
    ]
    assert frames.warnings == tuple(str(w.message) for w in record)
    # the clean drive sends everything it has
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert encode(bus_signals_from_drive(drive, rng, "spec", "spec"), rng).warnings == ()

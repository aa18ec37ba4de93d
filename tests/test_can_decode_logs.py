"""Decoding and estimating from logs as a real truck writes them: other traffic and source
addresses, priorities, lost frames, dropouts, duplicates, and the formats of other tools.

Oracles: payloads are packed with the shipped DBC (0.1 mm per bit for the ASC3 level), so
a decoded value must equal the packed one exactly; identifiers follow J1939-21 (priority
and the source address are not part of the PGN).
"""

import re

import numpy as np
import pytest

from truckroad_sim.can import Frames, decode, j1939_id, pack, read_log, write_log
from truckroad_sim.cli.estimate import load_signal
from truckroad_sim.cli.main import main
from truckroad_sim.io import FileFormatError

ASC3, CCVS1, EEC1 = 0xFE59, 0xFEF1, 0xF004


def asc3(rl_mm):
    """ASC3 payloads with the rear-left level [mm] (the other corners not available)."""
    return pack("ASC3", {"RelativeLevelRearAxleLeft": np.asarray(rl_mm, float)}, len(rl_mm))[0]


def ccvs1(kmh):
    return pack("CCVS1", {"WheelBasedVehicleSpeed": np.asarray(kmh, float)}, len(kmh))[0]


def level_mm(n, seed=0):
    """A level on the DBC's 0.1 mm grid, so that it decodes back exactly."""
    return np.round(np.random.default_rng(seed).normal(0.0, 8.0, n), 1)


def schedule(n, period, seed=1, jitter=0.002, t0=0.013):
    """Stamps of a fixed-period broadcast with bus and logger jitter (uniform +/- jitter)."""
    rng = np.random.default_rng(seed)
    return t0 + period * np.arange(n) + rng.uniform(-jitter, jitter, n)


def frames_of(*parts):
    """Frames of ``(t, can_id, data)`` parts, merged in time order."""
    t = np.concatenate([p[0] for p in parts])
    ids = np.concatenate([np.full(p[0].size, p[1], np.uint32) for p in parts])
    data = np.concatenate([p[2] for p in parts])
    o = np.argsort(t, kind="stable")
    return Frames(t[o], ids[o], data[o])


def truck_log(n=600, period=0.1, level=None, asc3_sa=0x2F, seed=1):
    """ASC3 at ``period`` from ``asc3_sa``, CCVS1 at 100 ms from the engine, EEC1 at 10 ms."""
    level = level_mm(n) if level is None else level
    t_l = schedule(n, period, seed)
    span = t_l[-1] + 0.2
    t_v = schedule(int(span / 0.1) + 1, 0.1, seed + 1, t0=0.004)
    t_e = np.arange(0.0, span, 0.01) + 0.0007
    return frames_of(
        (t_l, j1939_id(6, ASC3, asc3_sa), asc3(level)),
        (t_v, j1939_id(6, CCVS1, 0x00), ccvs1(np.full(t_v.size, 72.0))),
        (t_e, j1939_id(3, EEC1, 0x00), np.full((t_e.size, 8), 0x7D, np.uint8)),
    ), level


def test_the_ecus_level_samples_reach_the_estimator_unchanged(tmp_path):
    """Jittered stamps at 10 Hz: the estimator gets the sent samples at the sent rate, not a
    linear interpolation at a rate off by the jitter's median (which low-passes them)."""
    frames, level = truck_log()
    sig = load_signal(write_log(frames, tmp_path / "truck.blf"))
    assert sig.fs == pytest.approx(10.0, rel=1e-4)
    np.testing.assert_allclose(sig.level, 1e-3 * level, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sig.speed, 20.0, rtol=0, atol=1e-9)


@pytest.mark.parametrize("period", [0.02, 0.05, 0.1])
def test_a_level_broadcast_at_another_rate_arrives_at_that_rate(tmp_path, period):
    frames, level = truck_log(n=900, period=period)
    sig = load_signal(write_log(frames, tmp_path / "truck.asc"))
    assert sig.fs == pytest.approx(1 / period, rel=1e-4)
    np.testing.assert_allclose(sig.level, 1e-3 * level, rtol=0, atol=1e-12)


def test_lost_frames_are_filled_and_said(tmp_path, capsys):
    frames, level = truck_log()
    is_asc3 = (frames.can_id >> 8) & 0x3FFFF == ASC3
    k = np.cumsum(is_asc3) - 1
    lost = is_asc3 & np.isin(k, [100, 101, 102, 300])
    sig = load_signal(write_log(frames.select(~lost), tmp_path / "truck.blf"))
    assert sig.level.size == level.size
    kept = np.setdiff1d(np.arange(level.size), [100, 101, 102, 300])
    np.testing.assert_allclose(sig.level[kept], 1e-3 * level[kept], rtol=0, atol=1e-12)
    # in index, between the neighbours of the lost run
    np.testing.assert_allclose(
        sig.level[101], 1e-3 * (level[99] + 2 * (level[103] - level[99]) / 4), atol=1e-12
    )
    err = capsys.readouterr().err
    assert "4 of 600 ASC3.RelativeLevelRearAxleLeft samples missing or not available" in err
    assert "up to 3 in a row" in err


def test_a_logger_dropout_cuts_the_log_with_a_warning(tmp_path, capsys):
    frames, _ = truck_log(n=1000)
    drop = (frames.t > 40.0) & (frames.t < 45.0)  # every message: the logger was off
    path = write_log(frames.select(~drop), tmp_path / "truck.blf")
    sig = load_signal(path)
    err = capsys.readouterr().err
    assert re.search(r"gap\(s\) of more than 0\.5 s .*5\.\d s of ASC3 from t = 39\.9 s", err)
    assert "estimated on the longest stretch without one, t = 45.0-" in err
    assert sig.duration == pytest.approx(100.0 - 45.0, abs=0.3)


def test_not_available_levels_are_a_gap_too(tmp_path, capsys):
    level = level_mm(1000)
    level[200:260] = np.nan  # 6 s of 0xFFFF: the sensor is not available
    frames, _ = truck_log(n=1000, level=level)
    load_signal(write_log(frames, tmp_path / "truck.blf"))
    err = capsys.readouterr().err
    assert "60 frames not available or error" in err
    assert "t = 26.0-" in err  # the longer stretch after the gap


def test_asc3_from_another_source_says_which_and_how_to_pick_it(tmp_path, capsys):
    frames, level = truck_log(asc3_sa=0x30)
    path = write_log(frames, tmp_path / "truck.blf")
    with pytest.raises(FileFormatError, match=r"truck\.blf: no ASC3 .* from source 0x2f"):
        load_signal(path)
    assert main(["estimate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "ASC3 came from 0x30 (600 frames): pick one with --source ASC3=0x30" in err
    assert "unexpected error" not in err
    sig = load_signal(path, sources={"ASC3": 0x30})
    np.testing.assert_allclose(sig.level, 1e-3 * level, rtol=0, atol=1e-12)
    assert main(["estimate", str(path), "--source", "ASC3=0x30"]) == 0
    assert main(["can", "decode", str(path), "--source", "ASC3=48"]) == 0
    assert "ASC3.RelativeLevelRearAxleLeft" in capsys.readouterr().out
    assert main(["can", "decode", str(path), "--source", "ASC9=0x30"]) == 2
    assert "no such message in the DBC" in capsys.readouterr().err
    with pytest.raises(SystemExit, match="2"):  # argparse's usage error
        main(["can", "decode", str(path), "--source", "ASC3"])
    assert "'ASC3': give MESSAGE=ADDRESS" in capsys.readouterr().err


def test_a_log_without_speed_names_the_file_and_what_it_holds(tmp_path, capsys):
    frames, _ = truck_log()
    no_speed = frames.select((frames.can_id >> 8) & 0x3FFFF != CCVS1)
    path = write_log(no_speed, tmp_path / "truck.blf")
    assert main(["estimate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "truck.blf: no CCVS1 (PGN 65265) frames; the log holds ASC3" in err
    assert "0x0cf00400 (PGN 61444" in err  # EEC1, the most frequent other identifier


def test_duplicated_frames_decode_once_and_are_counted(tmp_path):
    frames, level = truck_log()
    twice = Frames(
        np.concatenate([frames.t, frames.t]),
        np.concatenate([frames.can_id, frames.can_id]),
        np.concatenate([frames.data, frames.data]),
    )
    path = write_log(twice, tmp_path / "twice.blf")
    log, once = decode(read_log(path)), decode(frames)
    assert log.excluded["duplicate frames"] == len(frames)
    for key, s in once.signals.items():
        np.testing.assert_array_equal(log[key].value, s.value)
    np.testing.assert_allclose(load_signal(path).level, 1e-3 * level, rtol=0, atol=1e-12)


def test_priority_is_not_part_of_the_pgn_but_the_data_page_is():
    t = np.arange(10) * 0.1
    mm = np.arange(10) * 1.5
    frames = frames_of(
        (t, j1939_id(6, ASC3, 0x2F), asc3(mm)),
        (t + 0.05, j1939_id(3, ASC3, 0x2F), asc3(mm + 100)),  # priority 3: still ASC3
        (t + 0.07, j1939_id(6, ASC3, 0x2F) | 1 << 24, asc3(mm)),  # DP = 1: PGN 0x1FE59
    )
    log = decode(frames)
    rl = log["ASC3.RelativeLevelRearAxleLeft"]
    np.testing.assert_array_equal(rl.value, np.ravel(np.column_stack([mm, mm + 100])))
    assert log.unknown_ids == {j1939_id(6, ASC3, 0x2F) | 1 << 24: 10}


def test_irregular_level_stamps_are_interpolated_with_a_warning(tmp_path, capsys):
    rng = np.random.default_rng(3)
    t_l = 0.01 + np.cumsum(rng.uniform(0.05, 0.15, 600))  # event-driven, no fixed period
    t_v = np.arange(0.0, t_l[-1] + 0.2, 0.1)
    frames = frames_of(
        (t_l, j1939_id(6, ASC3, 0x2F), asc3(level_mm(600))),
        (t_v, j1939_id(6, CCVS1, 0x00), ccvs1(np.full(t_v.size, 72.0))),
    )
    sig = load_signal(write_log(frames, tmp_path / "truck.blf"))
    fs = 1 / np.median(np.diff(t_l))
    assert sig.fs == pytest.approx(fs, rel=1e-3)
    assert "frames do not follow a fixed period" in capsys.readouterr().err


PEAK_V21 = """;$FILEVERSION=2.1
;$STARTTIME=39965.0000000
;$COLUMNS=N,O,T,B,I,d,R,L,D
;
;   Generated by PCAN-View v4.2.1.533
;---+-- ------+------ +- +- --+----- +- +- +--- +- -- -- -- -- -- -- --
"""
PEAK_V20 = """;$FILEVERSION=2.0
;$STARTTIME=39965.0000000
;$COLUMNS=N,O,T,I,d,l,D
;
;   Generated by PCAN-View v4.0.29.426
;---+-- ------+------ +- --+----- +- +- +- -- -- -- -- -- -- --
"""
PEAK_V11 = """;$FILEVERSION=1.1
;$STARTTIME=39965.0000000
;
;   Generated by PCAN-View v3.2.0.101
;   Message Number
;   |         Time Offset (ms)
;   |         |        Type
;   |         |        |        ID (hex)
;   |         |        |        |     Data Length
;   |         |        |        |     |   Data Bytes (hex) ...
;---+--   ----+----  --+--  ----+---  +  -+ -- -- -- -- -- -- --
"""


def peak_trc(path, version, frames, bus=1):
    """A TRC file as PEAK's PCAN-View writes it (29-bit ids as 8 hex digits)."""
    rows = []
    for k, (t, i, d) in enumerate(zip(frames.t, frames.can_id, frames.data, strict=True)):
        data = " ".join(f"{b:02X}" for b in d)
        if version == "1.1":
            rows.append(f"{k + 1:6d}){1e3 * t:14.1f}  Rx     {i:08X}  8  {data}")
        elif version == "2.0":
            rows.append(f"{k + 1:7d}{1e3 * t:13.3f} DT {i:08X} Rx 8  {data}")
        else:
            rows.append(f"{k + 1:7d}{1e3 * t:13.3f} DT {bus} {i:08X} Rx - 8  {data}")
    head = {"1.1": PEAK_V11, "2.0": PEAK_V20, "2.1": PEAK_V21}[version]
    path.write_text(head + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("version", ["1.1", "2.0", "2.1"])
def test_peak_trc_files_decode_on_the_bus_they_name(tmp_path, version):
    frames, level = truck_log(n=200)
    path = peak_trc(tmp_path / f"v{version}.trc", version, frames)
    log = decode(read_log(path), channel=1)  # bus 1 in the file (2.1), the only bus (1.x, 2.0)
    assert log.meta["channel"] == 1
    np.testing.assert_array_equal(log["ASC3.RelativeLevelRearAxleLeft"].value, level)
    sig = load_signal(path)
    np.testing.assert_allclose(sig.level, 1e-3 * level, rtol=0, atol=1e-12)


def test_a_trc_written_by_python_can_reads_back_on_its_channel(tmp_path):
    frames, _ = truck_log(n=50)
    path = write_log(frames, tmp_path / "out.trc", channel=0)  # "Bus 1" in the file
    assert set(read_log(path).channel.tolist()) == {0}
    assert decode(read_log(path)).meta["channel"] == 1


VECTOR_HEAD = """date Mon Jun 1 02:00:00.000 pm 2009
base hex  timestamps {stamps}
internal events logged
// version 9.0.0
Begin Triggerblock Mon Jun 1 02:00:00.000 pm 2009
   0.000000 Start of measurement
"""


def vector_asc(path, frames, stamps="absolute", base="hex"):
    """An ASC file as CANalyzer writes it: comments, a status event, 'Rx ... d 8' lines
    with length and bit count; relative stamps count from the event before."""
    lines, prev = [], 0.0
    events = [(0.0002, "CAN 1 Status:chip status error active")]
    events += [
        (float(t), (int(i), bytes(d)))
        for t, i, d in zip(frames.t, frames.can_id, frames.data, strict=True)
    ]
    events.sort(key=lambda e: e[0])
    for t, what in events:
        stamp = t - prev if stamps == "relative" else t
        prev = t
        if isinstance(what, str):
            lines.append(f"{stamp:11.6f} {what}")
            continue
        cid, data = what
        if base == "hex":
            ident, payload = f"{cid:X}x", " ".join(f"{b:02X}" for b in data)
        else:
            ident, payload = f"{cid}x", " ".join(str(b) for b in data)
        lines.append(
            f"{stamp:11.6f} 1  {ident:<15} Rx   d 8 {payload}  Length = 544000 BitCount = 140"
            f" ID = {cid}x"
        )
    head = VECTOR_HEAD.format(stamps=stamps).replace("base hex", f"base {base}")
    path.write_text(head + "\n".join(lines) + "\nEnd TriggerBlock\n")
    return path


@pytest.mark.parametrize(
    ("stamps", "base"), [("absolute", "hex"), ("relative", "hex"), ("relative", "dec")]
)
def test_vector_asc_files_with_relative_stamps_and_decimal_base(tmp_path, stamps, base):
    frames, level = truck_log(n=300)
    frames = frames.select(frames.t > 0)  # stamps after the start event
    path = vector_asc(tmp_path / f"{stamps}_{base}.asc", frames, stamps, base)
    back = read_log(path)
    assert back.warnings == ()
    # the same frames at the same times (1 us in the file) as written
    np.testing.assert_array_equal(back.can_id, frames.can_id)
    np.testing.assert_allclose(back.t, frames.t - frames.t[0], rtol=0, atol=2e-6)
    np.testing.assert_array_equal(decode(back)["ASC3.RelativeLevelRearAxleLeft"].value, level)


def test_an_empty_log_says_so(tmp_path):
    for suffix in (".blf", ".asc", ".trc", ".csv"):
        path = tmp_path / f"empty{suffix}"
        path.write_bytes(b"")
        with pytest.raises(ValueError, match=rf"empty{suffix}: empty file \(0 bytes\)"):
            read_log(path)


def blf_with_other_objects(path, frames):
    """A BLF as a Vector logger writes one: an APP_TEXT metadata object first and a
    CAN_STATISTIC object every 100 frames, among the CAN messages (python-can skips both)."""
    import struct

    import can

    from truckroad_sim.can.frames import DEFAULT_START

    w = can.BLFWriter(str(path))
    text = b"<channels><channel number='1' name='J1939'/></channels>"
    w._add_object(65, struct.pack("<LLL", 0, len(text), 0) + text, DEFAULT_START)
    for k, m in enumerate(frames.to_messages()):
        m.timestamp += DEFAULT_START
        w.on_message_received(m)
        if k % 100 == 0:
            stats = struct.pack("<HHLLLLLLLL", 1, 0, 1000, 100, 0, 0, 0, 0, 0, 0)
            w._add_object(4, stats, m.timestamp)
    w.stop()
    return path


def test_a_blf_with_objects_python_can_skips_reads_without_a_warning(tmp_path):
    frames, level = truck_log(n=300)
    path = blf_with_other_objects(tmp_path / "vector.blf", frames)
    back = read_log(path)
    assert back.warnings == ()  # metadata and statistics are not lost frames
    np.testing.assert_array_equal(back.can_id, frames.can_id)
    np.testing.assert_array_equal(decode(back)["ASC3.RelativeLevelRearAxleLeft"].value, level)
    # a header that counts more objects than the file holds is still reported
    blob = bytearray(path.read_bytes())
    promised = int.from_bytes(blob[32:36], "little")
    blob[32:36] = (promised + 3).to_bytes(4, "little")
    (tmp_path / "more.blf").write_bytes(bytes(blob))
    with pytest.warns(UserWarning, match=rf"header counts {promised + 3} objects, {len(frames)}"):
        read_log(tmp_path / "more.blf")


def test_a_truncated_trc_warns_and_keeps_the_frames_before(tmp_path, capfd):
    frames, _ = truck_log(n=100)
    text = peak_trc(tmp_path / "full.trc", "2.1", frames).read_text()
    cut = tmp_path / "cut.trc"
    cut.write_text(text[: text.rindex(" DT ") + 4])  # the last line cut after its type
    with pytest.warns(UserWarning, match=r"cut\.trc: 1 line\(s\) could not be read as frames"):
        back = read_log(cut)
    assert len(back) == len(frames) - 1
    assert "Failed to parse" not in capfd.readouterr().err  # said once, as a CanLogWarning


def test_auto_channel_is_the_one_with_the_suspension_not_the_busiest_other_senders():
    frames, level = truck_log(n=100)
    t = np.arange(0.0, 10.0, 0.1)
    others = [
        (t + 0.001 * k, j1939_id(6, CCVS1, sa), ccvs1(np.full(t.size, 50.0)))
        for k, sa in enumerate((0x17, 0x27, 0x0B, 0xEE))
    ]
    chassis = frames_of(*others)  # CCVS1 from four other ECUs, on channel 1
    both = Frames(
        np.concatenate([chassis.t, frames.t]),
        np.concatenate([chassis.can_id, frames.can_id]),
        np.concatenate([chassis.data, frames.data]),
        np.concatenate([np.zeros(len(chassis), np.int16), np.ones(len(frames), np.int16)]),
    )
    log = decode(both.select(np.argsort(both.t, kind="stable")))
    assert log.meta["channel"] == 2  # 400 CCVS1 frames of others on 1; 200 of ASC3, CCVS1 on 2
    np.testing.assert_array_equal(log["ASC3.RelativeLevelRearAxleLeft"].value, level)

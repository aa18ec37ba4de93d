"""J1939 CAN: ids, DBC packing, encode/write/read/decode round trips, timing, N/A, replay."""

import re
import subprocess
import sys
import textwrap
import types
import warnings

import numpy as np
import pytest

from truckroad_sim.can import (
    FRAME_TIME,
    Frames,
    dbc_path,
    decode,
    encode,
    j1939_id,
    load_database,
    pack,
    pgn_of,
    read_log,
    replay,
    unpack,
    write_log,
)
from truckroad_sim.can.truth import read_ground_truth, write_ground_truth
from truckroad_sim.sensors import Broadcast, bus_signals_from_drive, chain_preset


def fake_drive(seconds=30.0, fs=1000.0):
    """A Drive stand-in: rear corners moving differently, pressures, a lowering pulse."""
    t = np.arange(0, seconds, 1 / fs)
    n = t.size
    ext = np.zeros((n, 4))
    ext[:, 2] = 0.012 * np.sin(2 * np.pi * 1.5 * t)  # rear left
    ext[:, 3] = -0.030 + 0.005 * np.sin(2 * np.pi * 0.4 * t)  # rear right, well apart
    valve = np.where((t > 10) & (t < 12), -0.05, 0.0)
    bump = np.zeros((n, 4))
    bump[(t > 20) & (t < 20.3), 2] = 4000.0
    return types.SimpleNamespace(
        t=t,
        speed=np.full(n, 22.0),
        level=ext[:, 2],
        extension=ext,
        bellows_pressure=np.column_stack([5.6e5 + 2e4 * np.sin(t), 5.9e5 + 0 * t]),
        level_command=np.where(t > 11, -0.025, 0.0),
        valve=valve,
        bumpstop_force=bump,
        tyre_force=np.full((n, 4), 12500.0),
        # the geometry of the vehicle presets: bellows 1.25 m apart, sensor at y = 0.43 m
        meta={
            "case": "fake",
            "vehicle": {"geometry": {"bellows_spacing_rear": 1.25, "sensor_y": 0.43}},
        },
    )


@pytest.fixture(scope="module")
def encoded():
    rng = np.random.default_rng(42)
    drive = fake_drive()
    bus = bus_signals_from_drive(drive, rng, "spec", "spec")
    return drive, bus, encode(bus, rng)


def test_j1939_identifiers():
    assert j1939_id(6, 0xFE59, 0x2F) == 0x18FE592F  # ASC3 from the suspension controller
    assert j1939_id(3, 0xD200, 0x21, destination=0x2F) == 0x0CD22F21  # ASC2 (PDU1) to it
    assert pgn_of(0x18FE592F) == 65113
    assert pgn_of(0x0CD22F21) == 53760  # destination stripped
    with pytest.raises(ValueError, match="destination"):
        j1939_id(3, 0xD200, 0x21)
    db = load_database()
    for name, pgn in (
        ("ASC1", 65114),
        ("ASC2", 53760),
        ("ASC3", 65113),
        ("ASC4", 65112),
        ("ASC6", 53504),
        ("VW", 65258),
        ("CCVS1", 65265),
    ):
        msg = db.get_message_by_name(name)
        assert msg.is_extended_frame and pgn_of(msg.frame_id) == pgn


def test_rear_left_and_rear_right_byte_order():
    # SPN 1724 (rear left) is bytes 5-6, SPN 1723 (rear right) bytes 7-8, Intel order,
    # 0.1 mm/bit, offset -3200 mm; front corners not available (0xFFFF).
    data, sat = pack(
        "ASC3",
        {
            "RelativeLevelRearAxleLeft": np.array([12.3]),
            "RelativeLevelRearAxleRight": np.array([-45.6]),
        },
        1,
    )
    assert sat == 0
    raw_rl = round((12.3 + 3200) / 0.1)
    raw_rr = round((-45.6 + 3200) / 0.1)
    assert list(data[0]) == [
        0xFF,
        0xFF,
        0xFF,
        0xFF,
        raw_rl & 0xFF,
        raw_rl >> 8,
        raw_rr & 0xFF,
        raw_rr >> 8,
    ]
    back = unpack("ASC3", data)
    assert back["RelativeLevelRearAxleLeft"][0] == 12.3
    assert back["RelativeLevelRearAxleRight"][0] == -45.6
    assert np.isnan(back["RelativeLevelFrontAxleLeft"][0])
    # cantools, decoding the same bytes independently, agrees
    ref = load_database().get_message_by_name("ASC3").decode(bytes(data[0]))
    assert ref["RelativeLevelRearAxleLeft"] == pytest.approx(12.3)
    assert ref["RelativeLevelRearAxleRight"] == pytest.approx(-45.6)


def test_not_available_and_error_values_decode_to_nan():
    data = np.zeros((3, 8), dtype=np.uint8)
    data[0, 4:6] = [0x00, 0xFB]  # 0xFB00: error range
    data[1, 4:6] = [0xFF, 0xFF]  # not available
    data[2, 4:6] = [0xFF, 0xFA]  # 0xFAFF: largest valid value
    v = unpack("ASC3", data)["RelativeLevelRearAxleLeft"]
    assert np.isnan(v[0]) and np.isnan(v[1])
    assert v[2] == pytest.approx(0xFAFF * 0.1 - 3200)
    status = np.zeros((2, 8), dtype=np.uint8)
    status[0, 0] = 0xF0  # NominalLevelRearAxle = 15, not available
    status[1, 0] = 0x20  # = 2, NL2
    lv = unpack("ASC1", status)["NominalLevelRearAxle"]
    assert np.isnan(lv[0]) and lv[1] == 2.0
    # values out of range saturate and are counted; NaN is sent as all ones
    data, sat = pack("ASC4", {"BellowPressureRearAxleLeft": np.array([-5.0, 1e6, np.nan])}, 3)
    assert sat == 2
    assert list(data[2, 4:6]) == [0xFF, 0xFF]
    with pytest.raises(KeyError, match="no signal"):
        pack("ASC4", {"Pressure": np.zeros(1)}, 1)


def test_signals_are_not_available_before_they_are_valid(encoded):
    _, _, frames = encoded
    log = decode(frames)
    # the front axle is leaf-sprung: no level, no pressure, ever
    for key in ("ASC3.RelativeLevelFrontAxleLeft", "ASC4.BellowPressureFrontAxleRight"):
        assert np.all(np.isnan(log[key].value))
    assert np.all(np.isfinite(log["ASC3.RelativeLevelRearAxleLeft"].value))


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".csv"])
def test_round_trip_within_one_lsb(encoded, tmp_path, suffix):
    _, bus, frames = encoded
    path = write_log(frames, tmp_path / f"drive{suffix}")
    back = read_log(path)
    assert len(back) == len(frames)
    np.testing.assert_array_equal(back.can_id, frames.can_id)
    np.testing.assert_array_equal(back.data, frames.data)
    np.testing.assert_allclose(back.t, frames.t - frames.t[0], atol=2e-6)  # ASC: 1 us
    log = decode(back)
    t0 = frames.t[0]
    lsb = {"mm": 0.1, "kPa": 0.1, "km/h": 1 / 256, "kg": 0.5}
    checks = {
        "ASC3.RelativeLevelRearAxleLeft": (bus.level["RL"], 1e3),
        "ASC3.RelativeLevelRearAxleRight": (bus.level["RR"], 1e3),
        "ASC4.BellowPressureRearAxleLeft": (bus.pressure["RL"], 1e-3),
        "ASC4.BellowPressureRearAxleRight": (bus.pressure["RR"], 1e-3),
        "CCVS1.WheelBasedVehicleSpeed": (bus.speed, 3.6),
        "VW.AxleWeight": (bus.axle_weight, 1.0),
    }
    b = bus.broadcast["ASC3"]
    for key, (sig, factor) in checks.items():
        dec = log[key]
        # a frame's value was sampled at its nominal time, within jitter (1.5 ms) and bus
        # queueing (< 2.5 ms) of its stamp: one of the truths held 4 ms either side is it
        stamp = dec.t + t0 - b.latency
        err = np.minimum(
            np.abs(dec.value - factor * sig.held(stamp - 0.004)),
            np.abs(dec.value - factor * sig.held(stamp + 0.004)),
        )
        assert np.nanmax(err) <= lsb[dec.unit] * (1 + 1e-9), key
    # the RL/RR levels are far apart here, so a swapped byte order would fail above
    assert np.nanmean(log["ASC3.RelativeLevelRearAxleRight"].value) < -20


def test_message_timing(encoded):
    _, bus, frames = encoded
    assert np.all(np.diff(frames.t) > 0)  # strictly increasing: no duplicates, no reversal
    db = load_database()
    for name, b in bus.broadcast.items():
        sel = frames.can_id == db.get_message_by_name(name).frame_id
        t = frames.t[sel]
        d = np.diff(t)
        # nominal period within +/- 2 jitter plus bus queueing of a few frames
        slack = 2 * b.jitter + 4 * FRAME_TIME
        assert np.all(np.abs(d - b.period) <= slack), name
        assert abs(np.mean(d) - b.period) < 1e-4, name


def test_plain_python_can_and_cantools_decode_our_log(encoded, tmp_path):
    # A third-party script with only python-can, cantools and the shipped DBC.
    _, _, frames = encoded
    log = write_log(frames, tmp_path / "drive.blf")
    script = textwrap.dedent(f"""
        import can, cantools, json
        db = cantools.database.load_file({str(dbc_path())!r}, frame_id_mask=0x03FFFF00)
        rl = []
        for msg in can.LogReader({str(log)!r}):
            m = db.get_message_by_frame_id(msg.arbitration_id)
            if m.name == "ASC3":
                rl.append(round(m.decode(msg.data)["RelativeLevelRearAxleLeft"], 1))
        print(json.dumps(rl))
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True)
    theirs = np.array(__import__("json").loads(out.stdout))
    ours = decode(read_log(log))["ASC3.RelativeLevelRearAxleLeft"].value
    np.testing.assert_array_equal(theirs, ours)


def test_replay_on_a_virtual_bus_preserves_timestamps(encoded):
    import can  # python-can is a required dependency

    _, _, frames = encoded
    part = frames.select(frames.t < frames.t[0] + 2.0)
    with (
        can.Bus(interface="virtual", channel="trs", preserve_timestamps=True) as rx,
        can.Bus(interface="virtual", channel="trs", preserve_timestamps=True) as tx,
    ):
        sent = replay(part, tx, rate=None)
        got = [rx.recv(timeout=1.0) for _ in range(sent)]
    assert sent == len(part)
    np.testing.assert_array_equal([m.timestamp for m in got], part.t)
    np.testing.assert_array_equal([m.arbitration_id for m in got], part.can_id)


def test_replay_paces_in_real_time_or_faster(encoded):
    _, _, frames = encoded
    part = frames.select(frames.t < frames.t[0] + 3.0)
    now = [0.0]
    sleeps = []

    def fake_sleep(s):
        sleeps.append(s)
        now[0] += s

    class Sink:
        def send(self, msg):
            pass

    replay(part, Sink(), rate=2.0, clock=lambda: now[0], sleep=fake_sleep)
    assert now[0] == pytest.approx((part.t[-1] - part.t[0]) / 2.0, rel=1e-9)
    with pytest.raises(ValueError, match="rate"):
        replay(part, Sink(), rate=0.0)


def test_ground_truth_sidecar(encoded, tmp_path):
    _, bus, frames = encoded
    log = write_log(frames, tmp_path / "drive.blf")
    path = write_ground_truth(log, frames, bus, None, extra={"seed": 42})
    header, arrays = read_ground_truth(log)
    assert path.name == "drive.blf.truth.npz"
    assert header["first_frame_t"] == pytest.approx(frames.t[0])
    assert header["seed"] == 42 and header["versions"]["cantools"]
    assert header["broadcast"]["ASC3"]["period"] == 0.1
    np.testing.assert_array_equal(arrays["ecu.level.RL.value"], bus.level["RL"].value)
    with pytest.raises(FileNotFoundError, match="sidecar"):
        read_ground_truth(tmp_path / "other.blf")


def test_thesis_observed_chain_changes_schedule_and_resolution():
    rng = np.random.default_rng(5)
    bus = bus_signals_from_drive(fake_drive(10.0), rng, "thesis_observed", "thesis_observed")
    assert bus.broadcast["ASC3"].period == 0.05  # polled at 20 Hz
    log = decode(encode(bus, rng))
    rl = log["ASC3.RelativeLevelRearAxleLeft"].value
    np.testing.assert_allclose(rl, np.round(rl), atol=1e-9)  # 1 mm steps


def test_bad_logs(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such CAN log"):
        read_log(tmp_path / "none.blf")
    with pytest.raises(ValueError, match="unknown log type"):
        write_log(
            Frames(np.zeros(1), np.zeros(1, np.uint32), np.zeros((1, 8), np.uint8)),
            tmp_path / "x.txt",
        )
    (tmp_path / "bad.blf").write_bytes(b"not a blf file at all")
    with pytest.raises(ValueError, match=r"bad\.blf"):
        read_log(tmp_path / "bad.blf")


def test_unknown_frames_are_counted_not_fatal():
    frames = Frames(
        np.array([0.0, 0.1]),
        np.array([0x18FEF100, 0x18FFAA01], np.uint32),
        np.full((2, 8), 0xFF, np.uint8),
    )
    log = decode(frames)
    assert log.unknown_ids == {0x18FFAA01: 1}
    assert "not in the DBC" in log.summary()


def test_encoding_is_deterministic():
    a_rng, b_rng = np.random.default_rng(3), np.random.default_rng(3)
    drive = fake_drive(5.0)
    a = encode(bus_signals_from_drive(drive, a_rng), a_rng)
    b = encode(bus_signals_from_drive(drive, b_rng), b_rng)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.data, b.data)
    assert Broadcast(0.1).period == 0.1 and chain_preset("spec").output_rate == 10.0


def test_fast_blf_writer_equals_python_can_per_message_writer(encoded, tmp_path):
    import can

    from truckroad_sim.can.frames import DEFAULT_START

    _, _, frames = encoded
    fast = write_log(frames, tmp_path / "fast.blf")
    with can.BLFWriter(str(tmp_path / "slow.blf")) as w:
        for m in Frames(frames.t + DEFAULT_START, frames.can_id, frames.data).to_messages():
            w.on_message_received(m)
    a = list(can.BLFReader(str(fast)))
    b = list(can.BLFReader(str(tmp_path / "slow.blf")))
    assert len(a) == len(b) == len(frames)
    for x, y in zip(a, b, strict=True):
        assert x.timestamp == y.timestamp and x.arbitration_id == y.arbitration_id
        assert x.data == y.data and x.channel == y.channel and x.is_rx == y.is_rx
        assert x.is_extended_id and y.is_extended_id


def test_asc_writer_writes_what_python_can_writes_with_padded_milliseconds(encoded, tmp_path):
    import can

    from truckroad_sim.can.frames import DEFAULT_START

    _, _, frames = encoded
    fast = write_log(frames, tmp_path / "fast.asc")
    with can.ASCWriter(str(tmp_path / "slow.asc")) as w:
        for m in Frames(frames.t + DEFAULT_START, frames.can_id, frames.data).to_messages():
            w.on_message_received(m)
    a = fast.read_text().splitlines()
    b = (tmp_path / "slow.asc").read_text().splitlines()
    assert len(a) == len(b) == len(frames) + 6  # header (3), trigger block, start, footer
    assert a[1:3] == b[1:3] and a[4] == b[4] and a[-1] == b[-1]
    # the first frame is 13.3 ms after the start: python-can writes ".13", we write ".013"
    t_abs = DEFAULT_START + frames.t[0]
    ms = int(round(t_abs % 1 * 1e3, 6))
    assert 10 <= ms < 100
    assert a[3].endswith(f":00.{ms:03d} 2009") and b[3].endswith(f":00.{ms} 2009")
    assert a[0] == "date " + a[3].removeprefix("Begin Triggerblock ")  # not the wall clock
    # data lines: the same frames in the same layout; times relative to the whole
    # millisecond of the date (ours) or to the first frame (python-can's)
    offset = t_abs - np.floor(t_abs * 1e3) / 1e3
    for x, y in zip(a[5:-1], b[5:-1], strict=True):
        tx, rest_x = x.split(None, 1)
        ty, rest_y = y.split(None, 1)
        assert rest_x == rest_y
        assert abs(float(tx) - float(ty) - offset) <= 1.01e-6


def test_asc_first_frame_absolute_time_reads_back(tmp_path):
    import can

    from truckroad_sim.can.frames import DEFAULT_START, parse_asc_date

    t = np.array([0.027, 0.127, 0.5])  # 27 ms after the start: python-can writes ".27"
    frames = Frames(t, np.full(3, 0x18FE592F, np.uint32), np.full((3, 8), 0x11, np.uint8))
    path = write_log(frames, tmp_path / "d.asc")
    first = next(iter(can.ASCReader(str(path), relative_timestamp=False)))
    assert first.timestamp == pytest.approx(DEFAULT_START + 0.027, abs=1e-6)  # not 0.27 s
    back = read_log(path)
    assert back.start_epoch == pytest.approx(DEFAULT_START + 0.027, abs=1e-6)
    np.testing.assert_allclose(back.t, t - t[0], atol=1e-6)
    # a log from python-can's own writer: its ".27" is read as 27 ms, not 270 ms
    with can.ASCWriter(str(tmp_path / "pc.asc")) as w:
        for m in Frames(frames.t + DEFAULT_START, frames.can_id, frames.data).to_messages():
            w.on_message_received(m)
    assert "00:00:00.27 2009" in (tmp_path / "pc.asc").read_text()
    assert read_log(tmp_path / "pc.asc").start_epoch == pytest.approx(
        DEFAULT_START + 0.027, abs=1e-6
    )
    assert parse_asc_date("Mon Jun 01 12:00:00.270 AM 2009") == pytest.approx(
        parse_asc_date("Mon Jun 01 00:00:00.270 2009")
    )
    with pytest.raises(ValueError, match="not an ASC date"):
        parse_asc_date("yesterday")


# --- reading what is there, and saying what is not (issue 13) -----------------------


def _messages(tmp_path, suffix):
    """A log with suspension frames plus everything decode must leave out."""
    import can

    from truckroad_sim.can.frames import DEFAULT_START

    def asc3(mm):
        return bytes(pack("ASC3", {"RelativeLevelRearAxleLeft": np.array([mm])}, 1)[0][0])

    def m(t, cid, data, ch=0, **kw):
        return can.Message(
            timestamp=DEFAULT_START + t,
            arbitration_id=cid,
            data=data,
            channel=ch,
            **({"is_extended_id": True} | kw),
        )

    msgs = [m(0.1 * k, 0x18FE592F, asc3(10.0)) for k in range(10)]  # the ECU, channel 1
    msgs += [m(0.1 * k + 0.01, 0x18FE5930, asc3(99.0)) for k in range(4)]  # another source
    msgs += [m(0.1 * k + 0.02, 0x18FE592F, asc3(55.0), ch=1) for k in range(3)]  # channel 2
    msgs += [m(0.1 * k + 0.03, 0x18FE592F, asc3(77.0), is_fd=True) for k in range(2)]
    msgs += [m(0.1 * k + 0.04, 0x123, b"\x01" * 8, is_extended_id=False) for k in range(2)]
    msgs.append(m(0.55, 0x18FE592F, b"", is_remote_frame=True, dlc=8))
    msgs.append(m(0.56, 0, b"", is_error_frame=True))
    msgs.sort(key=lambda x: x.timestamp)
    path = tmp_path / f"mixed{suffix}"
    with can.Logger(str(path)) as logger:
        for x in msgs:
            logger.on_message_received(x)
    return path


@pytest.mark.parametrize("suffix", [".blf", ".asc"])
def test_frames_are_filtered_by_type_channel_and_source_with_counts(tmp_path, suffix, capsys):
    from truckroad_sim.cli.main import main

    path = _messages(tmp_path, suffix)
    log = decode(read_log(path))
    rl = log["ASC3.RelativeLevelRearAxleLeft"]
    np.testing.assert_array_equal(rl.value, np.full(10, 10.0))  # the ECU's frames only
    assert log.meta["channel"] == 1
    assert log.excluded == {
        "error frames": 1,
        "remote frames": 1,
        "CAN FD frames": 2,
        "11-bit frames": 2,
        "channel 2": 3,
        "ASC3 from source 0x30": 4,
    }
    everything = decode(read_log(path), channel=None, any_source=True)
    assert everything["ASC3.RelativeLevelRearAxleLeft"].t.size == 17
    only2 = decode(read_log(path), channel=2)
    np.testing.assert_array_equal(only2["ASC3.RelativeLevelRearAxleLeft"].value, [55.0] * 3)
    with pytest.raises(ValueError, match="no frames on channel 3"):
        decode(read_log(path), channel=3)
    assert main(["can", "decode", str(path)]) == 0
    out = capsys.readouterr().out
    assert "left out: 4 ASC3 from source 0x30 frames" in out
    assert "left out: 2 CAN FD frames" in out and "left out: 3 channel 2 frames" in out
    # 23 frames in the file: 6 set aside by the reader, 7 by the decoder
    assert "23 frames read, 17 J1939 data frames, 10 decoded on channel 1" in out


def test_csv_logs_have_no_channels_and_still_count_skipped_kinds(tmp_path):
    log = decode(read_log(_messages(tmp_path, ".csv")))
    # python-can's CSV has no channel or FD column: channel-2 and FD frames are data
    # frames of the ECU's id here; the other source, 11-bit, remote and error are left out
    assert log.meta["channel"] is None
    assert log["ASC3.RelativeLevelRearAxleLeft"].t.size == 15
    with pytest.raises(ValueError, match="records no channels"):
        decode(read_log(tmp_path / "mixed.csv"), channel=1)
    assert log.excluded == {
        "error frames": 1,
        "remote frames": 1,
        "11-bit frames": 2,
        "ASC3 from source 0x30": 4,
    }


def test_truncated_blf_is_counted_and_reported(encoded, tmp_path, capsys):
    from truckroad_sim.can import CanLogWarning
    from truckroad_sim.cli.main import main

    _, _, frames = encoded
    path = write_log(frames, tmp_path / "d.blf")
    blob = path.read_bytes()
    cut = tmp_path / "cut.blf"
    cut.write_bytes(blob[: int(0.6 * len(blob))])
    with pytest.warns(CanLogWarning, match=r"truncated BLF: \d+ of \d+ bytes") as rec:
        back = read_log(cut)
    n = int(re.search(r"bytes, (\d+) of the (\d+) objects", str(rec[0].message)).group(1))
    total = int(re.search(r"of the (\d+) objects", str(rec[0].message)).group(1))
    assert total == len(frames) and 0 < n == len(back) < len(frames)
    np.testing.assert_array_equal(back.data, frames.data[:n])  # what is there is right
    log = decode(back)
    assert any("truncated BLF" in w for w in log.warnings)
    assert "warning: " in log.summary()
    assert main(["can", "decode", str(cut)]) == 0
    err = capsys.readouterr().err
    assert f"{n} of the {total} objects" in err
    assert main(["can", "decode", str(cut), "--strict"]) == 1
    # the whole file reads without a warning
    with warnings.catch_warnings():
        warnings.simplefilter("error", CanLogWarning)
        assert len(read_log(path)) == len(frames)


def test_truncated_asc_and_damaged_csv_keep_the_frames_before(encoded, tmp_path):
    from truckroad_sim.can import CanLogWarning

    _, _, frames = encoded
    for suffix in (".asc", ".csv"):
        text = write_log(frames, tmp_path / f"d{suffix}").read_text()
        cut = tmp_path / f"cut{suffix}"
        lines = text.splitlines(keepends=True)
        damaged = [*lines[:400], "12.5 this is no frame\n" if suffix == ".csv" else ""]
        cut.write_text("".join(damaged))
        with pytest.warns(CanLogWarning, match="truncated ASC|damaged after") as rec:
            back = read_log(cut)
        assert str(cut) in str(rec[0].message)
        n = len(back)
        assert 300 < n < 400
        np.testing.assert_array_equal(back.data, frames.data[:n])


def test_sidecar_records_the_log_hash_and_a_mismatch_is_flagged(encoded, tmp_path):
    import hashlib

    from truckroad_sim.can import CanLogWarning
    from truckroad_sim.can.truth import export_log

    _, bus, frames = encoded
    log, _ = export_log(frames, tmp_path / "d.blf", bus, None, extra={"seed": 42})
    header, _ = read_ground_truth(log)
    assert header["log_sha256"] == hashlib.sha256(log.read_bytes()).hexdigest()
    with warnings.catch_warnings():
        warnings.simplefilter("error", CanLogWarning)
        read_log(log)  # the pair matches: no warning
    # another run written into the same path without its sidecar
    write_log(frames.select(frames.t < 10.0), log)
    with pytest.warns(CanLogWarning, match="written for a different d.blf"):
        back = read_log(log)
    assert any("different" in w for w in decode(back).warnings)


_KILL_AT = """
import os, signal, sys
import numpy as np
sys.path.insert(0, {tests!r})
from test_can import fake_drive
from truckroad_sim.can import encode
from truckroad_sim.can.truth import export_log
from truckroad_sim.sensors import bus_signals_from_drive
rng = np.random.default_rng({seed})
bus = bus_signals_from_drive(fake_drive(5.0), rng)
frames = encode(bus, rng)
calls = [0]
real_replace, real_unlink = os.replace, os.unlink
def step(real):
    def wrapped(*a, **k):
        calls[0] += 1
        if calls[0] == {kill_at}:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*a, **k)
    return wrapped
os.replace = step(real_replace)
import pathlib
real_path_unlink = pathlib.Path.unlink
def path_unlink(self, missing_ok=False):
    calls[0] += 1
    if calls[0] == {kill_at}:
        os.kill(os.getpid(), signal.SIGKILL)
    return real_path_unlink(self, missing_ok=missing_ok)
pathlib.Path.unlink = path_unlink
export_log(frames, {path!r}, bus, None, extra={{"seed": {seed}}})
"""


@pytest.mark.parametrize("kill_at", [1, 2, 3, 99])
def test_a_killed_re_export_never_pairs_a_log_with_another_runs_sidecar(encoded, tmp_path, kill_at):
    """SIGKILL at each step of re-exporting into the same path: removing the old sidecar
    (1), renaming the new log into place (2), renaming the new sidecar (3), never (99)."""
    import os
    import signal

    from truckroad_sim.can import CanLogWarning
    from truckroad_sim.can.frames import file_sha256
    from truckroad_sim.can.truth import export_log, truth_path

    path, side = tmp_path / "d.blf", truth_path(tmp_path / "d.blf")
    tests = os.path.dirname(__file__)
    _, bus, frames = encoded
    export_log(frames, path, bus, extra={"seed": 1})  # the first run, complete
    first = file_sha256(path)
    run = _KILL_AT.format(tests=tests, seed=2, kill_at=kill_at, path=str(path))
    r = subprocess.run([sys.executable, "-c", run], capture_output=True, text=True)
    assert r.returncode == (0 if kill_at == 99 else -signal.SIGKILL), r.stderr
    new_log = file_sha256(path) != first
    assert new_log == (kill_at in (3, 99))
    if kill_at in (1, 99):  # a pair: the old one or the new one, never mixed
        header, _ = read_ground_truth(path)
        assert header["seed"] == (1 if kill_at == 1 else 2)
        assert header["log_sha256"] == file_sha256(path)
    else:
        assert not side.exists()  # killed between the two renames: the log alone
    with warnings.catch_warnings():
        warnings.simplefilter("error", CanLogWarning)
        read_log(path)
    temps = [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert len(temps) == {1: 2, 2: 2, 3: 1, 99: 0}[kill_at]
    # the next export (another process) removes the killed one's temporaries
    export_log(frames, path, bus)
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_stale_temporaries_of_killed_writes_are_removed_live_ones_kept(tmp_path):
    import os

    from truckroad_sim.can import clean_stale_temps

    path = tmp_path / "d.asc"
    code = (
        "import os, signal\n"
        "from truckroad_sim.can.frames import atomic_log_path\n"
        f"with atomic_log_path({str(path)!r}) as tmp:\n"
        "    tmp.write_text('half a log')\n"
        "    os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert r.returncode < 0
    stale = [p for p in tmp_path.iterdir() if p.name.startswith(".d.asc.")]
    assert len(stale) == 1 and not path.exists()
    live = tmp_path / f".d.asc.{os.getpid()}.abc123.tmp.asc"  # a write in progress here
    live.write_text("")
    other = tmp_path / ".d.asc.1.x.tmp.asc.keep"  # not one of ours: no match
    other.write_text("")
    frames = Frames(np.zeros(1), np.array([0x18FE592F], np.uint32), np.zeros((1, 8), np.uint8))
    write_log(frames, path)
    assert not stale[0].exists() and live.exists() and other.exists() and path.is_file()
    assert clean_stale_temps(path) == []


# --- schedules as the DBC declares them ----------------------------------------------


def _answers_follow_requests(frames, name):
    """Times of ``name``'s frames and of the RQST frames asking for it."""
    db = load_database()
    msg = db.get_message_by_name(name)
    rq = frames.can_id == db.get_message_by_name("RQST").frame_id
    asked = unpack("RQST", frames.data[rq])["RequestedPGN"] == pgn_of(msg.frame_id)
    return frames.t[frames.can_id == msg.frame_id], frames.t[rq][asked]


@pytest.mark.parametrize("chain", ["spec", "thesis_observed"])
def test_cycle_times_are_as_the_dbc_declares(chain):
    from truckroad_sim.can import RESPONSE_TIME, declared_schedule

    rng = np.random.default_rng(8)
    bus = bus_signals_from_drive(fake_drive(20.0), rng, chain, chain, jitter=0.0)
    frames = encode(bus, rng)
    db = load_database()
    for name, b in bus.broadcast.items():
        cycle, requestable = declared_schedule(name)
        t, asked = _answers_follow_requests(frames, name)
        if b.on_request:
            assert requestable, name
            # every answer follows its request by the response time (+ bus queueing)
            assert t.size == asked.size > 0
            assert np.all((t - asked >= RESPONSE_TIME - 1e-12) & (t - asked < 0.004)), name
            np.testing.assert_allclose(np.diff(asked), b.period, atol=4 * FRAME_TIME)
        else:
            assert asked.size == 0, name  # broadcast: nobody asks
            np.testing.assert_allclose(np.diff(t), cycle, atol=4 * FRAME_TIME, err_msg=name)
    # VW is on request only; ASC3 every 100 ms, or polled at 20 Hz under thesis_observed
    assert declared_schedule("VW") == (None, True)
    assert declared_schedule("ASC3") == (0.1, True)
    assert bus.broadcast["VW"].on_request
    assert bus.broadcast["ASC3"].on_request == (chain == "thesis_observed")
    assert db.get_message_by_name("RQST").frame_id == j1939_id(6, 0xEA00, 0xFA, 0x2F)


def test_undeclared_rates_are_refused():
    import dataclasses

    rng = np.random.default_rng(1)
    bus = bus_signals_from_drive(fake_drive(3.0), rng)
    fast = dataclasses.replace(bus, broadcast=bus.broadcast | {"ASC3": Broadcast(0.05)})
    with pytest.raises(ValueError, match=r"ASC3 is broadcast every 50 ms but the DBC declares"):
        encode(fast, rng)
    assert len(encode(fast, rng, declared_rates=False)) > 0  # a hypothetical ECU, on purpose
    cyclic_vw = dataclasses.replace(bus, broadcast=bus.broadcast | {"VW": Broadcast(1.0)})
    with pytest.raises(ValueError, match=r"VW .* on request only"):
        encode(cyclic_vw, rng)
    asked = dataclasses.replace(
        bus, broadcast=bus.broadcast | {"CCVS1": Broadcast(0.1, on_request=True)}
    )
    with pytest.raises(ValueError, match=r"CCVS1 is polled .* not declare it requestable"):
        encode(asked, rng)


def test_jitter_is_an_option_on_every_message_and_bit_reproducible():
    drive = fake_drive(30.0)
    db = load_database()

    def stamps(jitter, seed=4):
        rng = np.random.default_rng(seed)
        bus = bus_signals_from_drive(drive, rng, "thesis_observed", "spec", jitter=jitter)
        return bus, encode(bus, rng)

    bus, frames = stamps(0.0015)
    for name, b in bus.broadcast.items():
        assert b.jitter == 0.0015, name
        t = frames.t[frames.can_id == db.get_message_by_name(name).frame_id]
        d = np.diff(t) - b.period
        # uniform +/- 1.5 ms on each stamp: differences spread with std 1.5 ms / sqrt(1.5)
        assert np.max(np.abs(d)) <= 2 * 0.0015 + 4 * FRAME_TIME, name
        if t.size > 100:
            assert 0.6e-3 < np.std(d) < 1.6e-3, name
    _, again = stamps(0.0015)
    np.testing.assert_array_equal(frames.t, again.t)  # same seed: the same bits
    np.testing.assert_array_equal(frames.data, again.data)
    _, other = stamps(0.0015, seed=5)
    assert not np.array_equal(frames.t[:50], other.t[:50])
    bus0, exact = stamps({"ASC3": 0.004})
    assert bus0.broadcast["ASC3"].jitter == 0.004 and bus0.broadcast["ASC4"].jitter == 0.0
    t4 = exact.t[exact.can_id == db.get_message_by_name("ASC4").frame_id]
    np.testing.assert_allclose(np.diff(t4), 0.1, atol=4 * FRAME_TIME)
    with pytest.raises(ValueError, match="unknown message"):
        stamps({"ASC9": 0.001})
    with pytest.raises(ValueError, match="ASC3: jitter"):
        stamps(0.03)  # not below half of the 50 ms poll period


def test_asc3_rear_right_is_the_mirror_of_the_rear_left_sensor():
    from truckroad_sim.sensors.bus import mirrored_sensor_level

    drive = fake_drive(5.0)
    e_l, e_r = drive.extension[:, 2], drive.extension[:, 3]
    # d(y) linear between the bellows at y = +/- 0.625 m; sensors at y = +/- 0.43 m
    expected = e_r + (e_l - e_r) * (0.625 - 0.43) / 1.25
    np.testing.assert_allclose(mirrored_sensor_level(drive), expected, rtol=0, atol=1e-15)
    drive.meta = {"case": "no vehicle"}
    with pytest.raises(ValueError, match=r"meta\['vehicle'\]\['geometry'\]"):
        bus_signals_from_drive(drive, np.random.default_rng(0))


# --- damaged logs never give a traceback ---------------------------------------------


@pytest.fixture(scope="module")
def small_logs(tmp_path_factory):
    rng = np.random.default_rng(11)
    bus = bus_signals_from_drive(fake_drive(3.0), rng, "thesis_observed", "spec")
    frames = encode(bus, rng)
    folder = tmp_path_factory.mktemp("logs")
    return {s: write_log(frames, folder / f"d{s}").read_bytes() for s in (".blf", ".asc", ".csv")}


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".csv"])
def test_truncated_or_corrupted_logs_never_give_a_traceback(small_logs, tmp_path, suffix):
    import contextlib
    import io

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from truckroad_sim.cli.main import main

    blob = small_logs[suffix]
    path = tmp_path / f"damaged{suffix}"

    @settings(
        max_examples=40,
        deadline=None,
        derandomize=True,
        suppress_health_check=[HealthCheck.function_scoped_fixture],
    )
    @given(
        cut=st.integers(0, len(blob)),
        flips=st.lists(st.tuples(st.integers(0, len(blob) - 1), st.integers(0, 255)), max_size=6),
    )
    def check(cut, flips):
        b = bytearray(blob)
        for at, value in flips:
            b[at] = value
        path.write_bytes(bytes(b[:cut]))
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["can", "decode", str(path)])  # any exception fails the test
        if code == 2:  # refused: one line naming the file
            assert str(path) in err.getvalue()
            assert "Traceback" not in err.getvalue()
        else:
            assert code == 0
            assert "frames read" in out.getvalue()
            if cut < len(blob) and suffix != ".csv":  # a cut BLF or ASC says so
                assert "warning:" in err.getvalue() or cut >= len(blob) - 1

    check()


def test_can_cli_checks_output_paths_before_reading_anything(tmp_path, capsys):
    from truckroad_sim.cli.main import main

    afile = tmp_path / "afile"
    afile.write_text("not a folder")
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a drive")  # would fail to load: the path check must come first
    assert main(["can", "export", str(junk), "-o", str(afile / "x.blf")]) == 2
    assert f"{afile} is a file, not a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as info:  # refused by argparse, naming the option
        main(["can", "export", str(junk), "-o", str(tmp_path / "x.blf"), "--seed", "-3"])
    assert info.value.code == 2
    assert "argument --seed: '-3': give a whole number >= 0" in capsys.readouterr().err
    log = tmp_path / "junk.blf"
    log.write_bytes(b"not a log")
    assert main(["can", "decode", str(log), "--npz", str(afile / "x.npz")]) == 2
    assert f"{afile} is a file, not a folder" in capsys.readouterr().err
    assert main(["can", "decode", str(log), "--npz", str(tmp_path)]) == 2
    assert "is a folder; give an .npz file name" in capsys.readouterr().err


def test_one_gravity_constant_across_the_package():
    # VW read 4 LSB high when the bus divided by 9.80665 and the model used 9.81: no
    # module may carry its own value of g (MJCF, statics, bus, estimator all import it)
    import pathlib

    import truckroad_sim
    from truckroad_sim.constants import GRAVITY

    assert GRAVITY == 9.80665  # standard gravity (CGPM 1901)
    import mujoco

    from truckroad_sim.resources import models_dir

    root = pathlib.Path(truckroad_sim.__file__).parent
    # The MJCF is generated from GRAVITY (vehicle.mjcf; tests/test_truck_mjcf.py checks the
    # shipped file is the generated one), so its number is checked by value, not by text.
    xml = models_dir() / "truck_4x2.xml"
    assert mujoco.MjModel.from_xml_path(str(xml)).opt.gravity[2] == -GRAVITY
    own = re.compile(r"(?<![\d.])9\.8\d*(?![\d])")
    offenders = [
        f"{p.relative_to(root)}:{i}: {line.strip()}"
        for p in sorted(root.rglob("*"))
        if p.is_file()
        and p.suffix in (".py", ".xml", ".toml", ".dbc")
        and p.name != "constants.py"
        and p.resolve() != xml.resolve()
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if own.search(line)
    ]
    assert offenders == []


def _blf_bomb(path, inflated):
    """A BLF whose one container holds ``inflated`` zero bytes, deflated (about 1000:1)."""
    import struct
    import zlib

    from can.io import blf

    log = write_log(
        Frames(np.zeros(1), np.full(1, 0x18FE592F, np.uint32), np.zeros((1, 8), np.uint8)),
        path,
    )
    raw = log.read_bytes()
    header = raw[: struct.unpack_from("<4sL", raw)[1]]
    z = zlib.compressobj(9)
    body = b"".join(z.compress(bytes(2**20)) for _ in range(inflated // 2**20)) + z.flush()
    body = blf.LOG_CONTAINER_STRUCT.pack(blf.ZLIB_DEFLATE, 131072) + body
    size = blf.OBJ_HEADER_BASE_STRUCT.size + len(body)
    obj = blf.OBJ_HEADER_BASE_STRUCT.pack(b"LOBJ", 16, 1, size, blf.LOG_CONTAINER) + body
    path.write_bytes(header + obj + bytes(size % 4))
    return path


def test_a_blf_zip_bomb_is_refused_before_python_can_inflates_it(tmp_path):
    import tracemalloc

    from truckroad_sim.can.frames import BLF_CONTAINER_LIMIT

    bomb = _blf_bomb(tmp_path / "bomb.blf", 2 * BLF_CONTAINER_LIMIT)
    assert bomb.stat().st_size < BLF_CONTAINER_LIMIT / 500  # a small file
    tracemalloc.start()
    with pytest.raises(ValueError, match=r"bomb\.blf: a BLF container .* likely zip bomb"):
        read_log(bomb)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < BLF_CONTAINER_LIMIT / 4  # counted in 1 MiB pieces, never held whole


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".csv"])
def test_a_log_too_large_for_memory_is_refused_with_estimate_and_limit(
    encoded, tmp_path, monkeypatch, suffix
):
    from truckroad_sim.can.frames import READ_BYTES_PER_FRAME
    from truckroad_sim.limits import ResourceLimitError

    _, _, frames = encoded
    path = write_log(frames, tmp_path / f"d{suffix}")
    assert len(read_log(path)) == len(frames)
    # a limit below what this log's frames need (at most 1.6 x as many for text lines)
    monkeypatch.setenv(
        "TRUCKROAD_MAX_MEMORY_GB", f"{0.9 * len(frames) * READ_BYTES_PER_FRAME / 1e9}"
    )
    with pytest.raises(ResourceLimitError, match=rf"d\{suffix}: reading a log of up to \d+ frames"):
        read_log(path)

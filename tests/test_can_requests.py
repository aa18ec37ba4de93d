"""ASC2/ASC6 level requests: encode, decode back to a schedule, and the truck follows it."""

import numpy as np
import pytest

from truckroad_sim.can import decode, encode_level_requests, level_schedule, read_log, write_log


def test_requests_round_trip_through_a_log(tmp_path):
    schedule = [(0.0, "normal"), (5.0, "NL2"), (9.0, "-40 mm"), (12.0, "NL3"), (15.0, 0.02)]
    frames = encode_level_requests(schedule, t_end=20.0)
    back = read_log(write_log(frames, tmp_path / "req.asc"))
    got = level_schedule(back)
    t0 = frames.t[0]
    assert [g[1] for g in got] == ["normal", "NL2", -0.04, "NL3", 0.02]
    np.testing.assert_allclose([g[0] + t0 for g in got], [s[0] for s in schedule], atol=1e-5)
    log = decode(back)
    assert np.nanmax(log["ASC2.NominalLevelRequestRearAxle"].value) == 4  # preset code
    assert np.all(np.isnan(log["ASC6.LevelPresetFrontAxleLeft"].value))  # front: N/A
    with pytest.raises(ValueError, match="level"):
        encode_level_requests([(0.0, "very low")], 1.0)


def test_the_truck_follows_a_level_request_from_the_bus():
    from truckroad_sim.road import RoadSpec, generate
    from truckroad_sim.sim import simulate

    frames = encode_level_requests([(0.0, "normal"), (2.0, "-30 mm")], t_end=40.0)
    schedule = level_schedule(frames)
    road = generate(RoadSpec.iso("A", 900.0), 2)
    drive = simulate(road, 20.0, "thesis", level=schedule, duration=40.0)
    late = drive.t > 30.0
    # the ECU lowers the rear by 30 mm within its dead band (+/- 8 mm while driving)
    assert np.mean(drive.level_command[late]) == pytest.approx(-0.030, abs=1e-9)
    assert np.mean(drive.level[late]) == pytest.approx(-0.030, abs=0.010)
    assert np.mean(drive.level[drive.t < 2.0]) == pytest.approx(0.0, abs=0.005)


def test_level_requests_take_seeded_jitter():
    schedule = [(0.0, "normal"), (5.0, "-40 mm"), (9.0, "NL2")]
    a = encode_level_requests(schedule, 12.0, jitter=0.02, rng=np.random.default_rng(3))
    b = encode_level_requests(schedule, 12.0, jitter=0.02, rng=np.random.default_rng(3))
    np.testing.assert_array_equal(a.t, b.t)  # bit-reproducible
    plain = encode_level_requests(schedule, 12.0)
    asc2 = a.can_id == plain.can_id[0]
    d = a.t[asc2] - plain.t[plain.can_id == plain.can_id[0]]
    assert 0.005 < np.std(d) < 0.02 and np.max(np.abs(d)) <= 0.02  # uniform +/- 20 ms
    got = level_schedule(a)
    assert [g[1] for g in got] == ["normal", -0.04, "NL2"]  # each ASC6 with its ASC2
    np.testing.assert_allclose([g[0] for g in got], [0.0, 5.0, 9.0], atol=0.0201)
    with pytest.raises(ValueError, match="random generator"):
        encode_level_requests(schedule, 12.0, jitter=0.01)
    with pytest.raises(ValueError, match="period/2"):
        encode_level_requests(schedule, 12.0, jitter=0.06, rng=np.random.default_rng(0))

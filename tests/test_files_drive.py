"""Drive health, storage precision and time axis; readonly(); GIF timing; temp cleanup."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.arrays import readonly
from truckroad_sim.io import atomic_path, atomic_write_bytes, clean_stale_temporaries
from truckroad_sim.road import RoadSpec, generate
from truckroad_sim.sim import Drive, simulate
from truckroad_sim.sim.render import gif_delays, save_gif


@pytest.fixture(scope="module")
def calm() -> Drive:
    return simulate(generate(RoadSpec.iso("C", 200.0), 1), 22.0, "thesis", duration=2.0)


@pytest.fixture(scope="module")
def absurd() -> Drive:
    # Class H at 40 m/s: the 86-91 % lift-off and MN bump-stop forces.
    return simulate(generate(RoadSpec.iso("H", 200.0), 1), 40.0, "thesis", duration=2.0)


def test_time_axis_is_the_start_of_each_step(calm: Drive) -> None:
    dt = calm.meta["sim"]["timestep"]
    assert calm.t[0] == 0.0
    np.testing.assert_array_equal(calm.t, dt * np.arange(calm.t.size))
    assert calm.t[-1] == pytest.approx(calm.meta["sim"]["duration"] - dt)
    # Record 0 is the static state: the ride has not started, the tyres carry their loads.
    assert calm.damper_velocity[0] == pytest.approx(np.zeros(4), abs=1e-6)


def test_health_of_a_plausible_drive(calm: Drive) -> None:
    h = calm.health()
    assert h.ok and not h.flags
    assert h.lift_off_fraction == (0.0, 0.0, 0.0, 0.0)
    # Static loads: the thesis truck's rear corner carries more than the front one.
    total = sum(h.static_load) / 9.80665
    assert 10_000 < total < 14_000  # kg: the thesis preset's gross mass is about 12 t
    assert "plausible" in h.summary()
    assert h.to_dict()["ok"] is True


def test_health_flags_lift_off_and_bump_stops(absurd: Drive) -> None:
    h = absurd.health()
    assert not h.ok
    assert min(h.lift_off_fraction) > 0.5
    assert max(h.max_bumpstop_force) > 4 * max(h.static_load)
    text = h.summary()
    assert text.count("IMPLAUSIBLE") == len(h.flags) >= 5
    assert "off the ground" in text and "bump stop" in text and "rating 4 x" in text
    # The lift-off fractions are the recorded ones, not an estimate.
    np.testing.assert_allclose(h.lift_off_fraction, absurd.lift_off.mean(axis=0))
    # Looser limits accept it.
    assert absurd.health(lift_off_limit=1.0, bumpstop_rating=1e3).ok


def test_float32_storage_halves_the_file_and_keeps_what_matters(calm, tmp_path) -> None:
    full = calm.save(tmp_path / "full.npz")
    half = calm.save(tmp_path / "half.npz", precision="float32")
    assert half.stat().st_size < 0.6 * full.stat().st_size
    back, exact = Drive.load(half), Drive.load(full)
    assert exact.equals(calm)
    assert back.meta["storage"]["precision"] == "float32"
    for k, a in calm.arrays().items():
        b = getattr(back, k)
        assert b.dtype == a.dtype and b.shape == a.shape, k
        if k in ("t", "speed", "x") or a.dtype == bool:
            np.testing.assert_array_equal(b, a)
        else:
            # float32: relative rounding 2^-24 of the value (float32's smallest normal
            # number below which numbers underflow: accelerations of 1e-39 m/s^2)
            np.testing.assert_allclose(b, a, rtol=2**-24, atol=1.2e-38)
    # The level is kept to far better than the finest ADC step (0.1 mm).
    assert np.max(np.abs(back.level - calm.level)) < 1e-8
    with pytest.raises(ValueError, match="precision"):
        calm.save(tmp_path / "x.npz", precision="float16")


def test_readonly_does_not_freeze_the_callers_array() -> None:
    a = np.arange(5.0)
    r = readonly(a)
    assert r is not a and a.flags.writeable
    assert not r.flags.writeable
    a[0] = 99.0  # the caller's array stays theirs, and the result does not change
    assert r[0] == 0.0
    frozen = np.arange(3.0)
    frozen.setflags(write=False)
    v = readonly(frozen)
    assert np.shares_memory(v, frozen) and not v.flags.writeable  # no copy needed
    assert readonly([1, 2]).dtype == np.float64


@pytest.mark.parametrize("fps", [15.0, 10.0, 12.5, 24.0, 30.0, 7.0])
def test_gif_plays_at_the_asked_rate(fps: float, tmp_path: Path) -> None:
    from PIL import Image

    n = 151
    frames = np.random.default_rng(0).integers(0, 255, (n, 8, 8, 3), dtype=np.uint8)
    path = save_gif(frames, tmp_path / "a.gif", fps=fps)
    with Image.open(path) as im:
        durations = []
        for i in range(im.n_frames):
            im.seek(i)
            durations.append(im.info["duration"])
    assert len(durations) == n
    assert all(d % 10 == 0 for d in durations)  # GIF delays are whole 1/100 s
    # Average rate exact to the rounding of the last tick (5 ms over the whole GIF).
    assert abs(sum(durations) - 1000.0 * n / fps) <= 5.0
    # Every frame starts within 5 ms of its true time.
    starts = np.concatenate([[0], np.cumsum(durations)[:-1]])
    assert np.max(np.abs(starts - 1000.0 * np.arange(n) / fps)) <= 5.0
    # The old single rounded delay (70 ms at 15 fps) played at 14.3 fps, 67 ms at 14.9.
    if fps == 15.0:
        assert set(durations) == {60, 70}


def test_gif_delays_refuse_impossible_rates() -> None:
    with pytest.raises(ValueError, match="faster than a GIF"):
        gif_delays(10, 150.0)
    with pytest.raises(ValueError, match="positive"):
        gif_delays(10, 0.0)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_stale_temporaries_of_killed_writes_are_cleaned(tmp_path: Path) -> None:
    target = tmp_path / "drive.blf"
    dead = _dead_pid()
    stale = tmp_path / f".drive.blf.{dead}.abcd1234.tmp.blf"
    live = tmp_path / f".drive.blf.{os.getppid()}.efgh5678.tmp.blf"  # a live process
    old_style = tmp_path / ".drive.abcd_123.blf"  # the previous naming, old
    other = tmp_path / f".other.blf.{dead}.abcd1234.tmp.blf"  # another target's
    for p in (stale, live, old_style, other):
        p.write_bytes(b"half")
    old = time.time() - 7200
    os.utime(old_style, (old, old))
    with atomic_path(target) as tmp:
        assert tmp.name.startswith(".drive.blf.") and tmp.suffix == ".blf"
        tmp.write_bytes(b"whole")
    assert target.read_bytes() == b"whole"
    assert not stale.exists() and not old_style.exists()
    assert live.exists() and other.exists()
    atomic_write_bytes(tmp_path / "other.blf", b"x")
    assert not other.exists()
    assert clean_stale_temporaries(target) == []


def test_killed_write_leaves_a_recognisable_temp_that_the_next_write_removes(
    tmp_path: Path,
) -> None:
    target = tmp_path / "out.npz"
    code = (
        "import os, sys\n"
        "from truckroad_sim.io import atomic_path\n"
        f"with atomic_path({str(target)!r}) as tmp:\n"
        "    tmp.write_bytes(b'half')\n"
        "    os._exit(9)\n"  # killed mid-write: no cleanup runs
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    subprocess.run([sys.executable, "-c", code], env=env, check=False)
    left = [p.name for p in tmp_path.iterdir()]
    assert len(left) == 1 and left[0].startswith(".out.npz.") and ".tmp" in left[0]
    atomic_write_bytes(target, b"whole")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.npz"]


def test_run_places_the_rear_axle_one_wheelbase_of_the_drives_truck_back(calm) -> None:
    import dataclasses

    from truckroad_sim.cli.run import rear_axle_position
    from truckroad_sim.vehicle.params import VehicleParams

    p = VehicleParams.from_dict(calm.meta["vehicle"])
    assert rear_axle_position(calm, 0.0) == pytest.approx(calm.x[0] - p.geometry.wheelbase)
    # A truck with a 5.2 m wheelbase: the Drive's own parameters decide, not 3.7 m.
    long = p.with_(geometry=dataclasses.replace(p.geometry, wheelbase=5.2))
    other = dataclasses.replace(calm, meta=dict(calm.meta, vehicle=long.to_dict()))
    assert rear_axle_position(other, 1.0) == pytest.approx(calm.x[0] - 5.2 + 22.0)
    with pytest.raises(KeyError):  # no silent fallback when the parameters are missing
        rear_axle_position(dataclasses.replace(calm, meta={}), 0.0)


def test_crg_and_profile_import_one_way() -> None:
    import ast
    import inspect

    import truckroad_sim.road.crg as crg
    import truckroad_sim.road.profile as profile

    def imported(module) -> set[str]:
        names = set()
        for node in ast.walk(ast.parse(inspect.getsource(module))):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names)
        return names

    assert "truckroad_sim.road.profile" not in imported(crg)  # anywhere, also in functions
    assert "truckroad_sim.road.crg" in imported(profile)
    assert not hasattr(profile.RoadProfile, "has_events")  # dead code removed


def test_estimate_reads_a_float32_drive(calm, tmp_path) -> None:
    from truckroad_sim.cli.estimate import load_signal

    sig = load_signal(calm.save(tmp_path / "d.npz", precision="float32"))
    assert sig.fs == pytest.approx(1.0 / calm.meta["sim"]["timestep"])  # full model rate
    assert sig.level.dtype == np.float64
    np.testing.assert_allclose(sig.level, calm.level, rtol=2**-24)

"""Road files: NPZ, CSV and OpenCRG round trips, bad files, scenarios."""

import numpy as np
import pytest

from truckroad_sim.config import ConfigError, from_dict, to_dict
from truckroad_sim.road import Bump, Coherence, Laplace, Pothole, RoadSpec, Segment, generate
from truckroad_sim.road import load_profile as load


@pytest.fixture(scope="module")
def road():
    spec = RoadSpec(
        segments=(Segment(300.0, iso_class="B"), Segment(250.0, gd_n0=5e-4, waviness=2.4)),
        coherence=Coherence("exponential", alpha=1.2),
        laplace=Laplace(0.7, 15.0),
        events=(Pothole(100.0, 1.0, 0.05), Bump(400.0, 3.0, 0.06, profile="trapezoid", edge=1.0)),
    )
    return generate(spec, 123)


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_npz_and_csv_round_trip_bit_exactly(road, tmp_path, suffix):
    path = road.save(tmp_path / f"road{suffix}")
    back = load(path)
    for name in ("left", "right", "event_left", "event_right"):
        np.testing.assert_array_equal(getattr(back, name), getattr(road, name))
    assert back.dx == road.dx
    assert back.seed == road.seed
    assert back.spec == road.spec
    assert back.meta["truckroad_sim"] == road.meta["truckroad_sim"]


@pytest.mark.parametrize(("fmt", "tol"), [("KRBI", 1e-8), ("KDBI", 0.0)])
def test_crg_round_trip(road, tmp_path, fmt, tol):
    from truckroad_sim.road.crg import write_crg

    path = write_crg(road, tmp_path / "road.crg", fmt=fmt)
    back = load(path)
    # KRBI stores float32 (a 3e-9 m round trip at these heights); KDBI float64.
    assert np.max(np.abs(back.left - road.left)) <= tol
    assert np.max(np.abs(back.right - road.right)) <= tol
    np.testing.assert_array_equal(back.event_left, road.event_left)
    assert back.spec == road.spec
    assert back.seed == road.seed


def test_foreign_crg_is_read_along_two_tracks(tmp_path):
    import pyopencrg

    u = np.arange(0, 50.0, 0.1)
    v = np.linspace(-2.0, 2.0, 41)
    z = np.sin(u / 5.0)[:, None] + 0.01 * v[None, :]  # tilted to the left
    pyopencrg.CrgRoad(z, u_inc=0.1, v=v).save(str(tmp_path / "foreign.crg"), fmt="KDBI")
    back = load(tmp_path / "foreign.crg")
    assert back.spec is None
    assert back.dx == pytest.approx(0.1)
    np.testing.assert_allclose(back.left, np.sin(u / 5.0) + 0.01 * 0.91, atol=1e-9)
    np.testing.assert_allclose(back.right, np.sin(u / 5.0) - 0.01 * 0.91, atol=1e-9)


def test_bad_road_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="no such road file"):
        load(tmp_path / "missing.npz")
    (tmp_path / "x.txt").write_text("hello")
    with pytest.raises(ValueError, match="unknown road file type"):
        load(tmp_path / "x.txt")
    (tmp_path / "plain.csv").write_text("x,y\n1,2\n")
    with pytest.raises(ConfigError, match="header line"):
        load(tmp_path / "plain.csv")
    (tmp_path / "junk.crg").write_text("not a crg file\n")
    with pytest.raises(ConfigError, match=r"junk\.crg"):
        load(tmp_path / "junk.crg")


def test_spec_dict_round_trip_and_strict_mapping(road):
    d = to_dict(road.spec)
    assert from_dict(RoadSpec, d) == road.spec
    bad = dict(d, dxx=0.1)
    with pytest.raises(ConfigError, match=r"key 'dxx': unknown key .*allowed keys here: coherence"):
        from_dict(RoadSpec, bad, source="f.toml")
    bad = dict(d, segments=[{"length": 100.0, "iso_class": "Z"}])
    with pytest.raises(ConfigError, match=r"f.toml: key 'segments\[0\]': unknown ISO 8608"):
        from_dict(RoadSpec, bad, source="f.toml")
    bad = dict(d, events=[{"kind": "crater", "position": 1.0}])
    with pytest.raises(ConfigError, match=r"events\[0\].kind': value 'crater' is not allowed"):
        from_dict(RoadSpec, bad, source="f.toml")
    bad = dict(d, dx="fine")
    with pytest.raises(ConfigError, match="key 'dx': value 'fine' should be a number"):
        from_dict(RoadSpec, bad, source="f.toml")

"""OpenCRG files written by other tools: the surface a simulator drives, or a clear error.

The files are built here with PyOpenCRG's plain writer or patched byte by byte, so they
carry what other tools write (modifiers, NaN grid points, narrow or one-sided grids,
binary data in the wrong byte order) and this package's writer never does.
"""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.io import FileFormatError
from truckroad_sim.road import load_profile
from truckroad_sim.road.crg import CrgFillWarning

U_INC = 0.1
U = np.arange(400) * U_INC


def _surface(v: np.ndarray) -> np.ndarray:
    """A surface linear in v (so bilinear interpolation is exact): z = a sin(u/3) + b v [m]."""
    return 0.01 * np.sin(U / 3.0)[:, None] + 0.002 * np.asarray(v)[None, :]


def _track(v: float) -> np.ndarray:
    return 0.01 * np.sin(U / 3.0) + 0.002 * v


def _save(path, z, v, mods=None, fmt="KDBI"):
    import pyopencrg

    road = pyopencrg.CrgRoad(z, u_inc=U_INC, v=v)
    if mods is not None:
        road.mods = mods
    road.save(str(path), fmt=fmt)
    return path


@pytest.mark.parametrize(
    "v",
    [np.linspace(-0.5, 0.5, 5), np.array([-0.5, 0.0, 0.5, 1.0, 2.0, 3.0])],
    ids=["narrow", "one-sided"],
)
def test_tracks_outside_the_surface_are_refused_not_extended(tmp_path, v):
    # OpenCRG's default border mode repeats the edge long section outside the grid; the
    # tracks at +/-0.91 m would silently be the edge values (off by 0.002 * 0.41 m here).
    p = _save(tmp_path / "narrow.crg", _surface(v), v)
    with pytest.raises(FileFormatError, match=r"narrow\.crg: the wheel tracks at v = -/\+0\.91 m"):
        load_profile(p)
    with pytest.raises(FileFormatError, match=r"track_width of at most 1 m \(CLI: --track-width\)"):
        load_profile(p)
    road = load_profile(p, track_width=0.8)  # inside: bilinear on a linear surface, exact
    np.testing.assert_allclose(road.left, _track(0.4), atol=1e-15)
    np.testing.assert_allclose(road.right, _track(-0.4), atol=1e-15)


def test_a_grid_that_misses_the_reference_line_says_so(tmp_path):
    v = np.array([0.5, 1.0, 2.0])
    p = _save(tmp_path / "aside.crg", _surface(v), v)
    with pytest.raises(FileFormatError, match=r"reference line v = 0, .* lies outside it"):
        load_profile(p, track_width=0.5)


def test_the_files_modifiers_are_applied(tmp_path):
    # A grid stored in mm with the modifier that scales it to m: the road is the metre one.
    v = np.linspace(-1.5, 1.5, 5)
    p = _save(tmp_path / "mm.crg", 1000.0 * _surface(v), v, mods={"scale_z_grid": 0.001})
    road = load_profile(p)
    np.testing.assert_allclose(road.left, _track(0.91), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(road.right, _track(-0.91), rtol=1e-12, atol=1e-15)


def test_undefined_grid_points_on_a_track_are_filled_counted_and_warned(tmp_path):
    v = np.linspace(-1.5, 1.5, 7)
    z = _surface(v)
    z[200, 1] = np.nan  # v = -1.0, next to the right track at -0.91
    p = _save(tmp_path / "hole.crg", z, v)
    with pytest.warns(CrgFillWarning, match=r"hole\.crg: 1 cross section\(s\) .* u = 20 m"):
        road = load_profile(p)
    assert road.meta["crg_nan_filled"] == 1
    np.testing.assert_allclose(road.left, _track(0.91), atol=1e-15)
    others = np.arange(U.size) != 200
    np.testing.assert_allclose(road.right[others], _track(-0.91)[others], atol=1e-15)
    # the filled value is a height of that cross section: within its range across v
    assert z[200, 2] - 0.002 <= road.right[200] <= z[200, 2] + 0.002


def test_points_the_modifiers_leave_undefined_are_refused(tmp_path):
    v = np.linspace(-1.5, 1.5, 7)
    z = _surface(v)
    z[200, 1] = np.nan
    p = _save(tmp_path / "keep.crg", z, v, mods={"grid_nan_mode": 0})
    with pytest.raises(FileFormatError, match=r"keep\.crg: 1 cross section\(s\) have no height"):
        load_profile(p)


def test_little_endian_binary_data_is_refused(tmp_path):
    # 400 x 5 float64 values fill whole 80-byte blocks: no NaN padding betrays the byte
    # order, and the parser reads garbage (up to ~1e306 m here) unless heights are checked.
    v = np.linspace(-1.5, 1.5, 5)
    p = _save(tmp_path / "le.crg", _surface(v), v, fmt="KDBI")
    raw = p.read_bytes()
    sep = raw.index(b"$" * 72 + b"\n") + 73
    data = np.frombuffer(raw[sep:], dtype=">f8")
    p.write_bytes(raw[:sep] + data.astype("<f8").tobytes())
    with pytest.raises(FileFormatError, match=r"le\.crg: heights up to .* little-endian"):
        load_profile(p)


def test_parser_errors_are_one_line(tmp_path):
    v = np.linspace(-1.5, 1.5, 5)
    p = _save(tmp_path / "cut.crg", _surface(v), v, fmt="KRBI")
    p.write_bytes(p.read_bytes()[:-37])  # truncated mid-record
    with pytest.raises(FileFormatError, match=r"cut\.crg: not a readable OpenCRG file") as err:
        load_profile(p)
    assert "\n" not in str(err.value)
    assert ":;" not in str(err.value)

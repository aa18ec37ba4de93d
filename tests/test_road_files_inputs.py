"""Road NPZ / CSV files edited by hand or written by other tools: clear one-line errors."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from truckroad_sim.io import FileFormatError
from truckroad_sim.road import RoadSpec, generate, load_profile


@pytest.fixture(scope="module")
def road():
    return generate(RoadSpec.iso("C", 50.0), 7)


def _csv_rows(road):
    return np.column_stack([road.x, road.left, road.right, road.event_left, road.event_right])


def _write_csv(path, header, rows):
    with path.open("w") as fh:
        fh.write("# " + json.dumps(header) + "\nx_m,left_m,right_m,event_left_m,event_right_m\n")
        np.savetxt(fh, rows, fmt="%.17g", delimiter=",")
    return path


def test_nan_heights_are_located(road, tmp_path):
    rows = _csv_rows(road)
    rows[50, 2] = np.nan  # right track, x = 2.5 m
    p = _write_csv(tmp_path / "hole.csv", road.header(), rows)
    with pytest.raises(
        FileFormatError, match=r"hole\.csv: right heights contain 1 NaN .* sample 50 \(x = 2\.5 m\)"
    ):
        load_profile(p)


def test_a_non_finite_x0_is_refused(road, tmp_path):
    # JSON readers accept NaN; the profile's positions x would all be NaN.
    p = road.save(tmp_path / "road.npz")
    with np.load(p) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"])) | {"x0": float("nan")}
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "nanx0.npz", **arrays)
    with pytest.raises(FileFormatError, match=r"nanx0\.npz: x0 must be a finite position"):
        load_profile(tmp_path / "nanx0.npz")


def test_a_plain_csv_is_refused_once_named_with_a_hint(tmp_path):
    p = tmp_path / "plain.csv"
    p.write_text("x,z\n0,0\n0.05,0.001\n")
    with pytest.raises(FileFormatError) as err:
        load_profile(p)
    text = str(err.value)
    assert text.count("plain.csv") == 1  # the message used to name the file twice
    assert "RoadProfile(dx, left, right)" in text


def test_a_csv_without_rows_says_so_without_numpy_warnings(road, tmp_path):
    p = _write_csv(tmp_path / "empty.csv", road.header(), np.zeros((0, 5)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(
            FileFormatError, match=r"empty\.csv: the road CSV has a header but no data"
        ):
            load_profile(p)

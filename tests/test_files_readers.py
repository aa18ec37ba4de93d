"""File readers refuse bad files with the project's clear errors, never a traceback.

Regression tests of issue 13's files (truncated archives, missing arrays, pickles, zip
bombs, invalid UTF-8, inconsistent headers, series of different lengths) and
property-based tests: random bad values in a scenario and random truncation or
corruption of every file type give a :class:`ConfigError` naming the file, or load.
"""

from __future__ import annotations

import io
import json
import math
import os
import tomllib
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from truckroad_sim.cli.estimate import load_signal
from truckroad_sim.config import ConfigError
from truckroad_sim.io import FileFormatError, read_npz
from truckroad_sim.limits import MEMORY_ENV, ResourceLimitError, check_memory
from truckroad_sim.resources import scenario_path
from truckroad_sim.road import RoadSpec, generate, load_profile
from truckroad_sim.scenario import check_road_length, load_scenario
from truckroad_sim.sim import Drive, simulate

SETTINGS = settings(
    max_examples=int(__import__("os").environ.get("FUZZ_N", "40")),
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, bytes]:
    """Bytes of a valid road (.npz, .csv, .crg) and Drive (.npz)."""
    d = tmp_path_factory.mktemp("valid")
    road = generate(RoadSpec.iso("C", 60.0), 4)
    out = {}
    for suffix in (".npz", ".csv", ".crg"):
        out[f"road{suffix}"] = road.save(d / f"road{suffix}").read_bytes()
    drive = simulate(road, 20.0, "thesis", duration=0.5)
    out["drive.npz"] = drive.save(d / "drive.npz", precision="float32").read_bytes()
    return out


def _write(tmp_path: Path, name: str, data: bytes) -> Path:
    p = tmp_path / name
    p.write_bytes(data)
    return p


def _load(path: Path):
    if path.name.startswith("drive"):
        return Drive.load(path)
    return load_profile(path)


# ----------------------------------------------------------------- regressions


@pytest.mark.parametrize("name", ["road.npz", "drive.npz"])
def test_truncated_npz_names_the_file(files, tmp_path, name) -> None:
    p = _write(tmp_path, name, files[name][: len(files[name]) // 2])
    with pytest.raises(FileFormatError, match=rf"{p}: .*truncated"):
        _load(p)


def test_missing_array_is_named(files, tmp_path) -> None:
    buf = io.BytesIO()
    np.savez(buf, left=np.zeros(4), header=np.array("{}"))
    p = _write(tmp_path, "road.npz", buf.getvalue())
    with pytest.raises(FileFormatError, match=r"missing array\(s\) right, event_left"):
        load_profile(p)
    with pytest.raises(FileFormatError, match=r"missing array\(s\) meta, t, speed"):
        Drive.load(p)


def test_pickled_array_is_refused_without_numpys_hint(tmp_path) -> None:
    buf = io.BytesIO()
    obj = np.array([{"a": 1}], dtype=object)
    np.savez(buf, header=obj, left=obj, right=obj, event_left=obj, event_right=obj)
    p = _write(tmp_path, "road.npz", buf.getvalue())
    with pytest.raises(FileFormatError) as exc:
        load_profile(p)
    msg = str(exc.value)
    assert str(p) in msg and "never unpickled" in msg
    assert "allow_pickle" not in msg


def _bomb(path: Path, inflated: int) -> Path:
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (inflated // 8,)}
    )
    zeros = bytes(1 << 20)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name in ("left", "right", "event_left", "event_right"):
            with zf.open(f"{name}.npy", "w", force_zip64=True) as fh:
                fh.write(header.getvalue())
                for _ in range(inflated >> 20 if name == "left" else 0):
                    fh.write(zeros)
        zf.writestr("header.npy", b"")
    return path


def test_zip_bomb_is_refused_before_inflating(tmp_path) -> None:
    p = _bomb(tmp_path / "bomb.npz", 300 << 20)
    assert p.stat().st_size < 1_000_000  # 300 MB of zeros in under 1 MB
    tracemalloc.start()
    with pytest.raises(FileFormatError, match=r"bomb\.npz: .*ratio \d+:1.*zip bomb"):
        load_profile(p)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 20e6  # nothing was inflated


def test_ground_truth_sidecar_goes_through_the_guarded_reader(tmp_path) -> None:
    from truckroad_sim.can.truth import read_ground_truth

    # zip bomb: refused from the directory, before anything inflates
    _bomb(tmp_path / "drive.blf.truth.npz", 300 << 20)
    tracemalloc.start()
    try:
        with pytest.raises(FileFormatError, match=r"truth\.npz: .*ground-truth sidecar.*zip bomb"):
            read_ground_truth(tmp_path / "drive.blf")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20e6  # nothing was inflated
    # pickled arrays are never loaded, the missing header and a non-object header named
    cases = {
        "pickle": (
            {"header": np.array("{}"), "drive.t": np.array([{"a": 1}], dtype=object)},
            r"'drive\.t' holds Python objects; they are never unpickled",
        ),
        "no_header": ({"drive.t": np.zeros(3)}, r"missing array\(s\) header"),
        "list_header": ({"header": np.array("[1, 2]")}, r"'header' should be a JSON object"),
        "bad_json": ({"header": np.array("{oops")}, r"'header' is not valid JSON"),
    }
    for name, (arrays, match) in cases.items():
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        side = _write(tmp_path, f"{name}.blf.truth.npz", buf.getvalue())
        with pytest.raises(FileFormatError, match=match) as exc:
            read_ground_truth(side)
        assert str(side) in str(exc.value)


def test_npz_larger_than_the_memory_limit_is_refused(files, tmp_path, monkeypatch) -> None:
    p = _write(tmp_path, "road.npz", files["road.npz"])
    monkeypatch.setenv(MEMORY_ENV, "1e-5")  # 10 kB
    with pytest.raises(
        FileFormatError, match=r"road\.npz: its arrays would take .* limit of 10 kB"
    ):
        load_profile(p)
    monkeypatch.setenv(MEMORY_ENV, "lots")
    with pytest.raises(ResourceLimitError, match="positive number of GB"):
        check_memory(1, "x")


def test_road_size_guard_refuses_before_allocating(monkeypatch) -> None:
    monkeypatch.setenv(MEMORY_ENV, "8")  # not the machine's default: the test allocates nothing
    spec = RoadSpec.iso("C", 2e7)
    tracemalloc.start()
    with pytest.raises(ResourceLimitError) as exc:
        generate(spec, 1)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    msg = str(exc.value)
    assert "2e+07 m road" in msg and "40 GB" in msg and MEMORY_ENV in msg
    assert peak < 10e6
    monkeypatch.setenv(MEMORY_ENV, "0.01")  # 10 MB: 100 B/sample -> 100,000 samples
    generate(RoadSpec.iso("C", 4000.0), 1)  # 80,000 samples fit
    with pytest.raises(ResourceLimitError, match="limit of 10 MB"):
        generate(RoadSpec.iso("C", 6000.0), 1)


def test_drive_size_guard_refuses_with_the_estimate_before_allocating(monkeypatch) -> None:
    from truckroad_sim.limits import drive_bytes, format_bytes

    monkeypatch.setenv(MEMORY_ENV, "8")  # not the machine's default: the test allocates nothing
    road = generate(RoadSpec.iso("C", 60.0), 4)
    # A truck standing for 1e7 s at the 1 ms step: 1e10 steps, 11 TB of records; without
    # the guard the per-step kinematics alone would ask numpy for 80 GB per array.
    n = 10**10
    expect = format_bytes(drive_bytes(n, 1, 20_000))
    tracemalloc.start()
    try:
        with pytest.raises(ResourceLimitError) as exc:
            simulate(road, 0.0, "thesis", duration=1e7, timestep=1e-3, case="standing")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    msg = str(exc.value)
    assert msg.startswith("standing: a 1e+07 s drive (10000000000 steps of 0.001 s"), msg
    assert f"needs about {expect}" in msg and "limit of 8 GB" in msg and MEMORY_ENV in msg
    assert "record_every" in msg  # the hint says how to make it smaller
    assert peak < 50e6  # refused before any per-step array (road and model only)
    # The same guard lets through what fits: 0.5 s decimated 10x under a 10 MB limit.
    monkeypatch.setenv(MEMORY_ENV, "0.01")
    d = simulate(road, 20.0, "thesis", duration=0.5, timestep=1e-3, record_every=10)
    assert d.t.size == 50
    with pytest.raises(ResourceLimitError, match=r"a 20 s drive .*limit of 10 MB"):
        simulate(road, 0.0, "thesis", duration=20.0, timestep=1e-3)  # 20,000 records: 52 MB


def test_invalid_utf8_toml_names_the_file(tmp_path) -> None:
    p = _write(tmp_path, "bad.toml", b'name = "caf\xe9"\n')
    with pytest.raises(ConfigError, match=rf"{p}: not UTF-8 text .*offset 11"):
        load_scenario(p)


def test_header_dx_against_its_spec(files, tmp_path) -> None:
    with np.load(io.BytesIO(files["road.npz"])) as z:
        arrays = {k: z[k] for k in z.files}
    header = json.loads(str(arrays["header"]))
    assert header["spec"]["dx"] == 0.05
    header["dx"] = 5.0
    arrays["header"] = np.array(json.dumps(header))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    p = _write(tmp_path, "road.npz", buf.getvalue())
    with pytest.raises(FileFormatError, match=r"'dx': 5.0 m, but the spec .* dx = 0.05 m"):
        load_profile(p)


def test_estimate_refuses_series_of_different_lengths(files, tmp_path) -> None:
    with np.load(io.BytesIO(files["drive.npz"])) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["t"] = arrays["t"][:5]
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    p = _write(tmp_path, "drive.npz", buf.getvalue())
    n = arrays["level"].size
    with pytest.raises(FileFormatError, match=rf"'t' has 5 samples but speed has {n}"):
        load_signal(p)
    with pytest.raises(FileFormatError, match="not a consistent Drive: t has 5 records"):
        Drive.load(p)


def test_road_too_short_for_a_run_says_the_minimum_and_why() -> None:
    sc = load_scenario("country_route")
    import dataclasses

    for length in (5.0, 24.0):
        short = dataclasses.replace(sc, road=RoadSpec.iso("C", length))
        with pytest.raises(ConfigError) as exc:
            check_road_length(short, 510.0, "the estimate windows")
        msg = str(exc.value)
        assert f"road is {length:g} m long" in msg and "at least 513.7 m" in msg
        assert "wheelbase (3.7 m" in msg
    check_road_length(sc, 510.0, "the estimate windows")  # 6 km is plenty


# ------------------------------------------------------------- property-based


def _error_of(fn, path: Path) -> str | None:
    """None if ``fn(path)`` works, else the message of the project's ConfigError; any
    other exception propagates and fails the test."""
    try:
        fn(path)
    except ConfigError as exc:
        return str(exc)
    return None


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return (
            "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
        )
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def _toml(doc: dict) -> str:
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in doc.items())


scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=6,
)


def _paths(doc, prefix=()):
    for k, v in doc.items():
        yield (*prefix, k)
        if isinstance(v, dict):
            yield from _paths(v, (*prefix, k))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                if isinstance(x, dict):
                    yield from _paths(x, (*prefix, k, i))


BASE = tomllib.loads(scenario_path("country_route").read_text())
PATHS = list(_paths(BASE))


@SETTINGS
@given(path=st.sampled_from(PATHS), value=st.none() | values, extra=st.booleans())
def test_scenario_loader_never_tracebacks(tmp_path, path, value, extra) -> None:
    doc = json.loads(json.dumps(BASE))
    node = doc
    for k in path[:-1]:
        node = node[k]
    if value is None:
        del node[path[-1]]  # a missing key
    else:
        node[path[-1] if not extra else f"{path[-1]}_x"] = value
    p = tmp_path / "fuzz.toml"
    try:
        p.write_text(_toml(doc), encoding="utf-8", errors="surrogatepass")
    except UnicodeEncodeError:
        return
    msg = _error_of(load_scenario, p)
    assert msg is None or (str(p) in msg and "Traceback" not in msg)


@SETTINGS
@given(data=st.binary(max_size=300))
def test_random_bytes_as_a_scenario(tmp_path, data) -> None:
    p = _write(tmp_path, "junk.toml", data)
    msg = _error_of(load_scenario, p)
    assert msg is None or str(p) in msg


@SETTINGS
@given(
    name=st.sampled_from(["road.npz", "road.csv", "road.crg", "drive.npz"]),
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=4),
)
def test_truncated_or_corrupted_files_never_traceback(files, tmp_path, name, cut, flips) -> None:
    data = bytearray(files[name])
    for where, xor in flips:
        i = min(int(where * len(data)), len(data) - 1)
        data[i] ^= xor
    if cut < 0.9:
        data = data[: int(cut * len(data) / 0.9)]
    p = _write(tmp_path, name, bytes(data))
    msg = _error_of(_load, p)
    assert msg is None or str(p) in msg


@pytest.mark.parametrize("name", ["road.npz", "road.csv", "road.crg", "drive.npz"])
def test_valid_files_load(files, tmp_path, name) -> None:
    # The property tests above must be able to load: the untouched files do.
    _load(_write(tmp_path, name, files[name]))


def test_read_npz_reads_only_what_is_asked(files, tmp_path) -> None:
    p = _write(tmp_path, "drive.npz", files["drive.npz"])
    got = read_npz(p, ("t",), ("level", "nope"))
    assert sorted(got) == ["level", "t"]


def test_csv_x_column_must_match_the_header_grid(files, tmp_path) -> None:
    lines = files["road.csv"].decode().splitlines(keepends=True)
    x, rest = lines[5].split(",", 1)
    lines[5] = f"{float(x) + 0.01!r},{rest}"
    p = _write(tmp_path, "road.csv", "".join(lines).encode())
    with pytest.raises(FileFormatError, match=r"column x_m is not the header's grid.*0\.01"):
        load_profile(p)


def test_crg_u_inc_must_match_its_header(files, tmp_path) -> None:
    import pyopencrg

    p = _write(tmp_path, "road.crg", files["road.crg"])
    crg = pyopencrg.read(str(p))
    pyopencrg.CrgRoad(
        np.asarray(crg.z), u_inc=0.5, v=[-0.91, 0.91], comments=list(crg.comments)
    ).save(str(tmp_path / "edited.crg"), fmt="KRBI")
    with pytest.raises(FileFormatError, match=r"edited\.crg: the file's u_inc 0\.5 m differs"):
        load_profile(tmp_path / "edited.crg")


def test_default_memory_limit_is_half_the_machine(monkeypatch) -> None:
    from truckroad_sim.limits import max_memory_bytes

    monkeypatch.delenv(MEMORY_ENV, raising=False)
    total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    assert max_memory_bytes() == total // 2
    monkeypatch.setenv(MEMORY_ENV, "2.5")
    assert max_memory_bytes() == 2_500_000_000


@SETTINGS
@given(
    cut=st.floats(0.0, 1.0),
    flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=4),
)
def test_estimate_reader_never_tracebacks(files, tmp_path, cut, flips) -> None:
    data = bytearray(files["drive.npz"])
    for where, xor in flips:
        i = min(int(where * len(data)), len(data) - 1)
        data[i] ^= xor
    p = _write(tmp_path, "drive.npz", bytes(data[: max(1, int(cut * len(data)))]))
    msg = _error_of(load_signal, p)
    assert msg is None or str(p) in msg


@SETTINGS
@given(text=st.text(alphabet="time,speed,level0123456789.-e\n nan", max_size=200))
def test_estimate_reader_on_random_csv(tmp_path, text) -> None:
    p = _write(tmp_path, "series.csv", text.encode())
    msg = _error_of(load_signal, p)
    assert msg is None or str(p) in msg


def test_oversized_text_files_are_refused_unread(files, tmp_path, monkeypatch) -> None:
    from truckroad_sim.config import MAX_TOML_BYTES

    big = _write(tmp_path, "big.toml", b"#" * (MAX_TOML_BYTES + 1))
    with pytest.raises(ConfigError, match=r"big\.toml: larger than 10 MB"):
        load_scenario(big)
    p = _write(tmp_path, "road.csv", files["road.csv"])
    monkeypatch.setenv(MEMORY_ENV, "1e-5")
    with pytest.raises(
        FileFormatError, match=r"road\.csv: reading it takes about .* limit of 10 kB"
    ):
        load_profile(p)

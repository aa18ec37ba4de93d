"""Routes of one's own: validation of RouteSpec fields, JSON/TOML route files, the CLI.

A route that the environment cannot drive as meant (km/h given as m/s, a dock in the
middle of the route or beyond the suspension travel, speed pieces that stop short of
the road) used to be accepted and driven; these tests pin the clear errors, and that a
route read from a file drives exactly as the same RouteSpec given in Python.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from truckroad_sim.cli.main import main
from truckroad_sim.env import RideHeightEnv
from truckroad_sim.env.evaluate import evaluate
from truckroad_sim.env.routes import (
    FROZEN_ROUTES,
    RouteSpec,
    load_routes,
    route_set,
    sample_route_v1,
    save_routes,
)

# A short v1 route: 400 m at 54 km/h to a dock 50 mm above normal level.
SHORT_TOML = """
[[routes]]
name = "yard-a"
segments = [[400.0, "B", 0.0]]
payload = "unladen"
road_seed = 11
wobble = 0.0
speeds = [[250.0, 15.0], [150.0, 8.0]]
events = [[200.0, "pothole", 0.03]]
stops = [[120.0, 5.0]]
dock = [398.5, 0.05, 30.0]
"""


def _short() -> RouteSpec:
    return RouteSpec(
        "yard-a",
        ((400.0, "B", 0.0),),
        "unladen",
        road_seed=11,
        wobble=0.0,
        speeds=((250.0, 15.0), (150.0, 8.0)),
        events=((200.0, "pothole", 0.03),),
        stops=((120.0, 5.0),),
        dock=(398.5, 0.05, 30.0),
    )


def test_every_shipped_and_drawn_route_is_valid():
    specs = [s for k in ("train", "validation", "test") for s in route_set(k)]
    specs += list(FROZEN_ROUTES.values())
    rng = np.random.default_rng(3)
    specs += [sample_route_v1(rng, length=float(rng.uniform(300, 5000))) for _ in range(50)]
    for s in specs:
        assert s.validate() is s


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"payload": "heavy"}, r"payload = 'heavy': use one of unladen"),
        ({"segments": ((400.0, "F", 0.0),)}, r"segments\[0\] class = 'F': use one of A, B"),
        ({"segments": ((0.0, "B", 0.0),)}, r"segments\[0\] length = 0.0"),
        ({"speeds": ((400.0, 80.0),)}, r"speeds\[0\] speed = 80.0: .*80 km/h = 22.2 m/s"),
        ({"speeds": ((400.0, 0.0),)}, r"speeds\[0\] speed = 0.0: .*a stop is a 'stops' entry"),
        ({"speeds": ((250.0, 15.0),)}, r"speeds = '250 m in all': .* 400 m"),
        ({"events": ((500.0, "pothole", 0.03),)}, r"events\[0\] position = 500.0"),
        ({"events": ((200.0, "pothole", 30.0),)}, r"events\[0\] size = 30.0: .*at most 0.15 m"),
        ({"events": ((200.0, "cow", 0.03),)}, r"events\[0\] kind = 'cow'"),
        ({"stops": ((120.0, -1.0),)}, r"stops\[0\] dwell = -1.0"),
        ({"dock": (200.0, 0.05, 30.0)}, r"dock position = 200.0: .*398.5 m"),
        ({"dock": (398.5, 50.0, 30.0)}, r"dock height = 50.0: .*\[-0.075, 0.1\]"),
        ({"wobble": "x"}, r"wobble = 'x': not a number"),
    ],
)
def test_bad_route_fields_are_clear_errors(change, message):
    bad = dataclasses.replace(_short(), **change)
    with pytest.raises(ValueError, match=r"route 'yard-a': " + message):
        bad.validate()
    # the env refuses it at reset, with the same message, instead of driving it
    with pytest.raises(ValueError, match=message):
        RideHeightEnv(version="v1").reset(seed=0, options={"route": bad.to_dict()})


def test_route_files_round_trip_json_and_read_toml(tmp_path):
    specs = route_set("validation")[:3]
    f = save_routes(tmp_path / "r.json", specs, {"script": "test"})
    assert load_routes(f) == specs
    assert json.loads(f.read_text())["provenance"] == {"script": "test"}
    # a bare JSON list is accepted too, and TOML tables map onto the same fields
    (tmp_path / "l.json").write_text(json.dumps([s.to_dict() for s in specs]))
    assert load_routes(tmp_path / "l.json") == specs
    (tmp_path / "s.toml").write_text(SHORT_TOML)
    assert load_routes(tmp_path / "s.toml") == (_short(),)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (SHORT_TOML.replace("road_seed", "roadseed"), r"routes\[0\] \('yard-a'\): unknown keys"),
        (SHORT_TOML.replace('"B"', '"Q"'), r"routes\[0\] \('yard-a'\): segments\[0\] class"),
        (SHORT_TOML + SHORT_TOML, r"routes\[1\] \('yard-a'\): name 'yard-a' also used by"),
        (SHORT_TOML.replace('name = "yard-a"\n', ""), r"routes\[0\]: missing keys \['name'\]"),
        ("[[route]]\nname = 'x'\n", r"unknown top-level keys \['route'\]"),
        ("routes = 3\n", r"no routes"),
        ("[[routes]\n", r"not valid TOML"),
    ],
)
def test_bad_route_files_name_the_file_the_route_and_the_key(tmp_path, text, message):
    f = tmp_path / "mine.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=r"mine\.toml: " + message):
        load_routes(f)


def test_env_evaluate_on_a_route_file_drives_the_spec_exactly(tmp_path, capsys):
    f = tmp_path / "mine.toml"
    f.write_text(SHORT_TOML)
    out = tmp_path / "res.json"
    args = ["env", "evaluate", "--version", "v1", "--routes", str(f), "--quiet"]
    assert main([*args, "--policies", "dock_approach", "--threads", "1", "--json", str(out)]) == 0
    (row,) = json.loads(out.read_text())["runs"]
    assert row["route"] == "yard-a"
    (ref,) = evaluate(["dock_approach"], [_short()], (0,), nthread=1, version="v1")
    assert row["reward"] == ref.reward  # bit for bit: the file is the same RouteSpec
    # a bad --routes value is a one-line error (exit 2), not a traceback
    assert main([*args, "--routes", "no-such-route"]) == 2
    assert "unknown route 'no-such-route'" in capsys.readouterr().err
    assert main([*args, "--routes", str(tmp_path / "none.json")]) == 2
    assert "none.json: cannot read the route file" in capsys.readouterr().err


def test_env_routes_save_writes_a_template_that_loads(tmp_path):
    f = tmp_path / "val.json"
    assert main(["env", "routes", "--set", "v1-validation", "--save", str(f)]) == 0
    assert load_routes(f) == route_set("validation")
    assert main(["env", "routes", "--set", "v1-nope"]) == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"segment_length": (0.0, 0.0)}, r"segment_length \(0.0, 0.0\) m: give \(shortest"),
        ({"class_probs": {"A": 0.0}}, r"give at least one class a positive probability"),
        ({"class_probs": {"Z": 1.0}}, r"class_probs: unknown class 'Z'"),
        ({"class_speeds": {"A": (60.0, 80.0)}}, r"class_speeds: no speed range .*'B', 'C'"),
        ({"length": -1.0}, r"route length -1.0 m"),
    ],
)
def test_drawing_a_route_with_bad_arguments_is_a_clear_error(kwargs, message):
    """segment_length (0, 0) used to loop for ever (zero-length segments never reach
    the route length); the others failed inside numpy without naming the argument."""
    from truckroad_sim.env.routes import sample_route

    with pytest.raises(ValueError, match=message):
        sample_route(np.random.default_rng(0), **kwargs)

"""The destination dock of RideHeight-v1: routes, the height window and the dock action.

Oracles: the speed profile (the truck stands at the dock for the dwell), the window rule
(standing at the dock: within the ramp tolerance of its height; driving above
``window_speed``: inside the driving window; nothing else), and the level controller's
own numbers (valve rate, dead time, pulse length, hold-off) for the time a dock change
at standstill takes.
"""

from __future__ import annotations

import numpy as np
import pytest

from truckroad_sim.env import RideHeightEnv
from truckroad_sim.env.baselines import make_baseline
from truckroad_sim.env.routes import DOCK_RANGE, RouteSpec, route_set, sample_route_v1

DWELL = 30.0
SPEED = 15.0  # m/s, 54 km/h: above the 30 km/h window speed


def _route(height: float, stops: tuple = (), length: float = 400.0) -> RouteSpec:
    return RouteSpec(
        "dock-test",
        ((length, "A", 0.0),),
        "unladen",
        road_seed=5,
        wobble=0.0,
        speeds=((length, SPEED),),
        stops=stops,
        dock=(length - 1.5, height, DWELL),
    )


def _drive(spec: RouteSpec, policy, **kwargs) -> dict[str, np.ndarray]:
    """Drive ``spec`` in a v1 env; ``policy(obs_by_name, env)`` gives the action."""
    env = RideHeightEnv(version="v1", **kwargs)
    obs, _ = env.reset(seed=0, options={"route": spec})
    names = env.feature_names
    rows: dict[str, list] = {"window": [], "speed": [], "level": [], "x": [], "obs": []}
    while True:
        o = dict(zip(names, obs, strict=True))
        rows["obs"].append(o)
        obs, _, _, trunc, info = env.step(policy(o, env))
        rows["window"].append(info["window_time"])
        rows["speed"].append(info["speed"])
        rows["level"].append(info["level"])
        rows["x"].append(info["x"])
        if trunc:
            break
    out = {k: np.array(v) for k, v in rows.items() if k != "obs"}
    out["obs"] = rows["obs"]
    out["env"] = env
    return out


def _normal(o, env):
    return int(np.argmin(np.abs(env.level_values)))  # normal level: the one nearest 0


def test_v1_routes_end_at_a_dock_drawn_after_everything_else():
    specs = route_set("train") + route_set("validation") + route_set("test")
    heights = np.array([s.dock[1] for s in specs])
    assert all(s.dock[0] == pytest.approx(s.length - 1.5) for s in specs)
    assert all(30.0 <= s.dock[2] <= 90.0 for s in specs)
    other = heights[heights != 0.0]
    assert ((other >= DOCK_RANGE[0]) & (other <= DOCK_RANGE[1])).all()
    # share at normal height: binomial, 256 routes, 25 % -> 3 sigma is 8 points
    share = float(np.mean(heights == 0.0))
    assert abs(share - 0.25) < 3 * np.sqrt(0.25 * 0.75 / heights.size)
    # the dock is drawn last: the rest of a route is what the same seed gives without it
    rng = np.random.default_rng(200_003)
    a = sample_route_v1(rng, length=2000.0, payloads=("unladen",), name="x")
    assert a.dock and a.stops == route_set("validation")[3].stops
    assert a.events == route_set("validation")[3].events
    # round trip, and a clear error for a malformed dock
    assert RouteSpec.from_dict(a.to_dict()) == a
    with pytest.raises(ValueError, match="dock"):
        RouteSpec.from_dict({**a.to_dict(), "dock": [1.0, 2.0]})


def test_dock_observation_and_action_spaces():
    run = _drive(_route(0.05), _normal)
    env = run["env"]
    dock_x = 398.5
    for o, x in zip(run["obs"][1:], run["x"][:-1], strict=True):
        # observed after the step that ended at x (float32 observation)
        assert o["dock_distance"] == pytest.approx(max(dock_x - x, 0.0), abs=2e-3)
        assert o["dock_height"] == pytest.approx(50.0, abs=1e-4)
    assert env.action_space.n == env.level_values.size + 1
    v0 = RideHeightEnv(version="v0")
    assert "dock_distance" not in v0.feature_names and v0.action_space.n == 4
    cont = RideHeightEnv(version="v1", action_type="continuous")
    lo, hi = cont.level_span
    assert lo <= DOCK_RANGE[0] and hi >= DOCK_RANGE[1]


def test_the_window_counts_at_the_dock_only_and_a_dock_at_normal_costs_nothing():
    # (the whole dwell when never docking, and docking on arrival against the ECU's
    # numbers, are tests/test_env_dock.py's)
    run = _drive(_route(0.05), _normal)
    assert run["window"][run["speed"] > 1.0].sum() == 0.0  # none while driving at normal
    assert run["window"].sum() > DWELL
    assert _drive(_route(0.0), _normal)["window"].sum() == 0.0


def _dock_when(distance: float):
    """The dock-approach baseline with a trigger at ``distance`` [m]."""
    rules = {}

    def policy(o, env):
        first = env not in rules
        if first:
            rules[env] = make_baseline(
                "dock_approach", env, dock_distance=distance, dock_speed=30.0
            )
        obs = np.array([list(o.values())])
        return int(rules[env](obs, {}, np.array([first]))[0])

    return policy


def test_anticipating_the_dock_pays_nothing_and_the_driving_window_counts_fast_only():
    # commanded 150 m ahead (10 s at 15 m/s): +50 mm is inside the driving window
    early = _drive(_route(0.05), _dock_when(150.0))
    assert early["window"].sum() < 0.2
    # +75 mm is outside it: commanded early (600 m, 40 s ahead: the driving ECU gives
    # 3 s pulses with a 10 s hold-off, so it needs three), the time above 60 mm while
    # faster than 30 km/h counts, and none at the dock
    high_early = _drive(_route(0.075, length=1000.0), _dock_when(600.0))
    # (step means of the speed: a margin of 1 m/s either side of the window speed)
    fast = high_early["speed"] > 30.0 / 3.6 + 1.0
    slow = high_early["speed"] < 30.0 / 3.6 - 1.0
    assert high_early["window"][fast].sum() > 3.0
    assert high_early["window"][slow].sum() == 0.0
    # a traffic stop asks no height: lowered (NL2, -25 mm) through a 10 s stop, no window
    lowered = _drive(_route(0.0, stops=((200.0, 10.0),)), lambda o, env: 1)
    assert lowered["env"].level_values[1] == pytest.approx(-0.025)
    assert (lowered["speed"] < 0.5).sum() >= 9 and lowered["window"][:-40].sum() == 0.0


def test_bad_window_speed_is_a_clear_error():
    with pytest.raises(ValueError, match="window_speed"):
        RideHeightEnv(version="v1", window_speed=-1.0)

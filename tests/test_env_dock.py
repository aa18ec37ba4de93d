"""Dock-aware baselines, their tuning and the clairvoyant bound with the dock (issue 10)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from truckroad_sim.env.baselines import DOCK_DISTANCE, DOCK_SPEED, make_baseline
from truckroad_sim.env.evaluate import dock_returns, run_policy
from truckroad_sim.env.routes import RouteSpec
from truckroad_sim.env.vector import RideHeightVectorEnv
from truckroad_sim.vehicle import preset

ROOT = Path(__file__).resolve().parents[1]
DWELL = 30.0
#: 300 m at 50 km/h on a class A road, ending at a dock 40 mm above / 45 mm below normal.
UP = RouteSpec("up", ((300.0, "A", 50 / 3.6),), "unladen", 1, 0.0, dock=(298.5, 0.040, DWELL))
DOWN = RouteSpec(
    "down", ((300.0, "A", 50 / 3.6),), "part_load", 2, 0.0, dock=(298.5, -0.045, DWELL)
)


@pytest.fixture(scope="module")
def probe():
    return RideHeightVectorEnv(1, nthread=1, version="v1")


def test_dock_at_stop_pays_the_ecu_time_not_the_dwell(probe):
    """Never docking pays the whole dwell as window time; docking on arrival pays the
    ECU's time to reach the ramp tolerance: (|h| - 15 mm) / valve rate + the valve's
    dead time, plus at most one decision period (the trigger is read at a step's start)
    and about 1 s for the standstill filter (0.3 s) and the ECU's first sample."""
    normal = run_policy(
        make_baseline("fixed_normal", probe), [UP, DOWN], 0, nthread=1, version="v1"
    )
    dock = run_policy(make_baseline("dock_at_stop", probe), [UP, DOWN], 0, nthread=1, version="v1")
    valve = preset("unladen").valve
    tol = probe.config.ramp_tolerance
    for spec, rn, rd in zip((UP, DOWN), normal, dock, strict=True):
        h = spec.dock[1]
        rate = valve.raise_rate if h > 0 else valve.lower_rate
        t_min = (abs(h) - tol) / rate + valve.dead_time
        w = rd.totals["cost_window"]
        assert t_min <= w <= t_min + probe.config.decision_period + 1.0, (spec.name, w, t_min)
        # standing at the dock at normal level: the whole dwell (and the creep onto it)
        assert DWELL <= rn.totals["cost_window"] <= DWELL + 2.0
        assert rd.level_changes == 1 and rn.level_changes == 0
        assert rd.reward > rn.reward + 0.9 * (DWELL - w)  # 1 ct per second saved


def test_rules_dock_only_with_the_dock_horizon(probe):
    """On v1 each rule baseline ends at the dock action; without the dock horizon it
    never commands an index beyond the presets, and fixed presets never dock."""
    dock = probe.level_values.size
    for name in ("speed_rule", "speed_rule_inhibited", "level_roughness_rule", "dock_approach"):
        pol = make_baseline(name, probe)
        assert pol.dock == dock
        (r,) = run_policy(pol, [UP], 0, nthread=1, trace=True, version="v1")
        assert r.trace["action"][-1] == dock, name
    (r,) = run_policy(
        make_baseline("fixed_highest", probe), [UP], 0, nthread=1, trace=True, version="v1"
    )
    assert (r.trace["action"] == dock - 1).all()
    v1_no_dock = RideHeightVectorEnv(1, nthread=1, version="v1", dock_horizon=False)
    pol = make_baseline("speed_rule", v1_no_dock)
    assert pol.dock == -1
    (r,) = run_policy(pol, [UP], 0, nthread=1, trace=True, version="v1", dock_horizon=False)
    assert r.trace["action"].max() < dock


def test_dock_approach_triggers_at_distance_and_speed(probe):
    """dock_approach commands the dock once within D of it at no more than V, latched."""
    pol = make_baseline("dock_approach", probe, dock_distance=50.0, dock_speed=30.0)
    (r,) = run_policy(pol, [UP], 0, nthread=1, trace=True, version="v1")
    a, x = r.trace["action"], r.trace["x"]
    first = int(np.flatnonzero(a == pol.dock)[0])
    # observed at the step's start: the first step starting within 50 m of the dock
    assert x[first] >= UP.dock[0] - 50.0 > x[first - 1]
    assert (a[first:] == pol.dock).all() and (a[:first] == pol.normal).all()
    slow = make_baseline("dock_approach", probe, dock_distance=50.0, dock_speed=DOCK_SPEED)
    (rs,) = run_policy(slow, [UP], 0, nthread=1, trace=True, version="v1")
    assert int(np.flatnonzero(rs.trace["action"] == pol.dock)[0]) > first + 2


def test_make_baseline_dock_names_and_bad_values(probe):
    for name in ("dock_at_stop", "dock_approach"):
        pol = make_baseline(name, probe)
        assert pol.name == name
    pol = make_baseline("dock_at_stop", probe)
    assert (pol.dock_distance, pol.dock_speed) == (DOCK_DISTANCE, DOCK_SPEED)
    v0 = RideHeightVectorEnv(1, nthread=1)
    with pytest.raises(ValueError, match=r"dock horizon.*v1"):
        make_baseline("dock_at_stop", v0)
    assert make_baseline("speed_rule", v0).dock == -1  # v0 rules drive as before
    with pytest.raises(ValueError, match=r"dock_distance = -5.0.*>= 0"):
        make_baseline("dock_approach", probe, dock_distance=-5.0)
    with pytest.raises(ValueError, match=r"'speed_rule'.*dock_speed = nan"):
        make_baseline("speed_rule", probe, dock_speed=math.nan)
    with pytest.raises(TypeError, match=r"dock_approach.*dock_height"):
        make_baseline("dock_approach", probe, dock_height=0.05)


def test_tuned_parameters_come_from_the_validation_scores():
    """TUNED is the argmax of the committed scores, scored on the 16 validation routes
    only; each docking rule's points carry dock_approach's best trigger."""
    from truckroad_sim.env.evaluate import route_names
    from truckroad_sim.env.tune import DOCKED, GRIDS, TUNED, _key

    data = json.loads((ROOT / "results/ride_height/tune_validation.json").read_text())
    assert data["routes"] == list(route_names("v1-validation"))
    assert not set(data["routes"]) & set(route_names("v1-test"))
    scores = data["scores"]
    dock = {}
    for name in GRIDS:
        grid = GRIDS[name]
        if name in DOCKED:
            grid = [{**p, **dock} for p in grid]
        got = [scores[name][_key(p)] for p in grid]  # every grid point was scored
        best = grid[int(np.argmax(got))]
        assert json.loads(_key(TUNED[name])) == json.loads(_key(best)), name
        if name == "dock_approach":
            dock = dict(best)
    # docking on arrival beats never docking on validation; the tuned trigger no less
    assert (
        max(scores["dock_approach"].values())
        >= scores["dock_approach"][_key(GRIDS["dock_approach"][0])]
    )
    assert scores["dock_approach"][_key(GRIDS["dock_approach"][0])] > scores["fixed_normal"]["{}"]


def test_fan_out_switch_equals_a_full_drive():
    """A switch to the dock fanned out from a copy of the env returns what driving the
    switched schedule from the start returns, to the bit."""
    from truckroad_sim.env.bound import _Schedule, fan_out_switches

    n_up = 60
    cruise = [np.full(n_up, 2), np.full(n_up, 1)]
    switches = [[40, 52], [45]]
    got = fan_out_switches([UP, DOWN], cruise, switches, 4, 0, 1, version="v1")
    acts = []
    for c, s in ((cruise[0], 40), (cruise[0], 52), (cruise[1], 45)):
        a = c.copy()
        a[s:] = 4
        acts.append(a)
    # (the seed only draws a preview's noise: none here, so the sub-env order is free)
    full = run_policy(_Schedule(acts), [UP, UP, DOWN], 0, nthread=1, version="v1")
    assert [got[0][40], got[0][52], got[1][45]] == [r.reward for r in full]
    assert got[0][40] != got[0][52]


def test_bound_with_the_dock_is_above_rules_it_never_saw(probe):
    """The bound, computed without the rules' runs (its own fixed presets, the dock
    among them, DP, splice and dock timing), is >= every dock-aware rule on two short
    dock routes; its schedules replay to its returns (verify), and its dock timing
    beats docking on arrival (it can switch earlier, and the dock at the DP's options)."""
    from truckroad_sim.env.bound import clairvoyant_bound

    kw = {"sections": (100.0,), "leads": (3.0,), "splice": 5, "dock_leads": (0.0, 5.0, 10.0, 20.0)}
    # two threads: the runs are bit-identical on any thread count, and the suite is serial
    bound = clairvoyant_bound([UP, DOWN], nthread=2, verify=True, version="v1", **kw)
    assert "fixed:dock" in bound.candidates and "dock_timing" in bound.candidates
    assert np.isfinite(bound.dock_lead).all()
    res = []
    for name in ("dock_at_stop", "dock_approach", "speed_rule"):
        res += run_policy(
            make_baseline(name, probe), [UP, DOWN], 0, name=name, nthread=2, version="v1"
        )
    assert bound.check(res) == []
    at_stop = np.array([r.reward for r in res if r.policy == "dock_at_stop"])
    assert (bound.dock_return >= at_stop - 1e-9).all()


def test_offset_what_if_at_zero_is_the_dock_approach_rule():
    # examples/ride_height_offsets.py: the continuous-action rule with a 0 mm driving
    # offset commands exactly what the discrete dock_approach baseline commands (normal,
    # then the dock height), so its runs are that baseline's to the bit; a +20 mm offset
    # drives higher (and pays for it at the dock or in air).
    import importlib.util

    path = ROOT / "examples" / "ride_height_offsets.py"
    spec = importlib.util.spec_from_file_location("ride_height_offsets", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    cont = RideHeightVectorEnv(1, nthread=1, version="v1", action_type="continuous")
    disc = RideHeightVectorEnv(1, nthread=1, version="v1")
    routes = [UP, DOWN]
    rule = make_baseline("dock_approach", disc, dock_distance=100.0, dock_speed=30.0)
    ref = run_policy(rule, routes, 0, nthread=1, version="v1")
    # evaluate.dock_returns (the label and payload-trigger scripts' rule) is that baseline
    assert dock_returns(100.0, routes, 0, nthread=1, version="v1") == [r.reward for r in ref]
    zero = mod.OffsetDock(cont, 0.0, 100.0, 30.0)
    got = run_policy(zero, routes, 0, nthread=1, version="v1", action_type="continuous")
    assert [r.reward for r in got] == [r.reward for r in ref]
    assert [r.totals["window_time"] for r in got] == [r.totals["window_time"] for r in ref]
    up = mod.OffsetDock(cont, 0.020, 100.0, 30.0)
    high = run_policy(up, routes, 0, nthread=1, version="v1", action_type="continuous")
    assert all(r.totals["air_used"] > s.totals["air_used"] for r, s in zip(high, ref, strict=True))

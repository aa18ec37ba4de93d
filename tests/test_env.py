"""The Gymnasium ride-height environment (issue 7)."""

import json
import os
import pickle
import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from truckroad_sim.env.baselines import batch_info, make_baseline  # noqa: E402
from truckroad_sim.env.core import truck_model  # noqa: E402
from truckroad_sim.env.evaluate import run_policy  # noqa: E402
from truckroad_sim.env.registration import ENV_ID, register_envs  # noqa: E402
from truckroad_sim.env.ride_height import RideHeightEnv  # noqa: E402
from truckroad_sim.env.vector import RideHeightVectorEnv  # noqa: E402

SHORT = {"route_length": 400.0}


def _rollout(env, actions, seed):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for a in actions:
        obs, r, term, trunc, _info = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    env = RideHeightEnv(**SHORT)
    check_env(env, skip_render_check=True)


@pytest.mark.parametrize(
    ("action_type", "obs_mode"),
    [("relative", "features"), ("continuous", "raw")],
)
def test_variants_check_env(action_type, obs_mode):
    from gymnasium.utils.env_checker import check_env

    env = RideHeightEnv(action_type=action_type, obs_mode=obs_mode, **SHORT)
    check_env(env, skip_render_check=True)
    assert env.observation_space.dtype == np.float32
    assert np.isfinite(env.observation_space.low).all()
    assert np.isfinite(env.observation_space.high).all()


def test_seeded_rollouts_bit_identical():
    acts = np.random.default_rng(1).integers(0, 4, 150)
    o1, r1 = _rollout(RideHeightEnv(**SHORT), acts, 3)
    o2, r2 = _rollout(RideHeightEnv(**SHORT), acts, 3)
    assert o1.tobytes() == o2.tobytes()
    assert r1.tobytes() == r2.tobytes()
    o3, _ = _rollout(RideHeightEnv(**SHORT), acts, 4)
    assert o3.shape != o1.shape or o3.tobytes() != o1.tobytes()


def test_vector_env_equals_sync_vector_env():
    n = 3
    venv = RideHeightVectorEnv(n, nthread=2, **SHORT)
    senv = gym.vector.SyncVectorEnv([lambda: RideHeightEnv(**SHORT) for _ in range(n)])
    o1, _ = venv.reset(seed=5)
    o2, _ = senv.reset(seed=5)
    assert o1.tobytes() == o2.tobytes()
    rng = np.random.default_rng(0)
    resets = 0
    for _ in range(400):
        a = rng.integers(0, 4, n)
        r1, r2 = venv.step(a), senv.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.array_equal(x, y)
        assert r1[4].keys() == r2[4].keys()
        for k in r1[4]:
            assert np.array_equal(r1[4][k], r2[4][k]), k
        resets += int(r1[3].sum())
    assert resets >= 3  # autoreset (NEXT_STEP) was exercised


def test_make_and_make_vec():
    register_envs()
    env = gym.make(ENV_ID, **SHORT)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(venv.unwrapped, RideHeightVectorEnv)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, env.observation_space.shape[0])


def test_pickle_continues_identically():
    env = RideHeightEnv(**SHORT)
    env.reset(seed=2)
    for _ in range(30):
        env.step(0)
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(40):
        a = env.step(3)
        b = clone.step(3)
        assert a[0].tobytes() == b[0].tobytes()
        assert a[1] == b[1]


def test_frozen_route_replay_and_info_terms():
    env = RideHeightEnv()
    obs1, info = env.reset(seed=0, options={"route": "smooth"})
    assert info["route"] == "smooth"
    first = [env.step(0)[1] for _ in range(20)]
    obs2, _ = env.reset(seed=123, options={"route": "smooth"})
    second = [env.step(0)[1] for _ in range(20)]
    assert obs1.tobytes() == obs2.tobytes()
    assert first == second
    from truckroad_sim.env.routes import FROZEN_ROUTES

    spec = json.loads(json.dumps(FROZEN_ROUTES["smooth"].to_dict()))
    obs3, _ = env.reset(options={"route": spec})
    assert obs3.tobytes() == obs1.tobytes()
    assert [env.step(0)[1] for _ in range(20)] == first
    _, _, term, _trunc, info = env.step(0)
    for key in (
        "aero_energy_saved",
        "bump_hits",
        "near_miss",
        "level_change",
        "air_used",
        "reward_aero",
        "reward_bump",
        "reward_near_miss",
        "reward_level_change",
        "reward_air",
        "sim_diverged",
    ):
        assert key in info
    assert term is False
    assert isinstance(info["sim_diverged"], bool)


def test_route_end_is_truncation():
    env = RideHeightEnv(route_length=200.0)
    env.reset(seed=0)
    n = 0
    while True:
        _, _, term, trunc, info = env.step(2)
        n += 1
        assert not term
        if trunc:
            break
    assert n == env.route.n_steps
    assert not info["sim_diverged"]


def test_divergence_is_truncation_with_flag(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    env = RideHeightEnv(**SHORT)
    env.reset(seed=0)
    env.step(2)
    # Blow the state up: a huge chassis velocity makes the physics non-finite/absurd.
    env.core.batch.bind("qvel")[0, :] = 1e6
    _, _, term, trunc, info = env.step(2)
    assert not term
    assert trunc
    assert info["sim_diverged"] is True


def test_baseline_single_env_interface():
    env = RideHeightEnv(**SHORT)
    pol = make_baseline("speed_rule_inhibited", env)
    obs, info = env.reset(seed=0)
    first = np.ones(1, dtype=bool)
    for _ in range(20):
        a = pol(obs[None], batch_info(info), first)
        first[:] = False
        obs, _, _, _, info = env.step(int(a[0]))


def test_baseline_sanity_smooth_and_rough():
    """Smooth: lowering saves energy and never hits. Rough: the lowered truck comes close
    to its bump stops (with the road-friendly laden dampers it no longer reaches them on
    this short route), the roughness-inhibited rule less often."""
    probe = RideHeightVectorEnv(1, nthread=1)
    res = {}
    for name in ("fixed_normal", "speed_rule", "speed_rule_inhibited"):
        pol = make_baseline(name, probe)
        for r in run_policy(pol, ["smooth", "rough"], 0, name=name, nthread=2):
            res[name, r.route] = r
    normal, rule = res["fixed_normal", "smooth"], res["speed_rule", "smooth"]
    assert rule.aero_saved > normal.aero_saved + 20e3  # J over 3 km
    assert rule.bump_hits == 0

    def closeness(r):
        return r.bump_hits + r.near_miss

    assert closeness(res["speed_rule", "rough"]) > 0
    assert closeness(res["fixed_normal", "rough"]) < closeness(res["speed_rule", "rough"])
    assert closeness(res["speed_rule_inhibited", "rough"]) < closeness(res["speed_rule", "rough"])
    assert not any(r.diverged for r in res.values())


def test_rgb_array_render(tmp_path):
    code = (
        "import numpy as np\n"
        "from truckroad_sim.env.ride_height import RideHeightEnv\n"
        "env = RideHeightEnv(render_mode='rgb_array', route_length=300.0, width=160, height=120)\n"
        "env.reset(seed=0); env.step(0)\n"
        "f = env.render()\n"
        "print(f.shape, f.dtype, int(f.std() > 1))\n"
    )
    env = dict(os.environ, MUJOCO_GL="egl")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if out.returncode != 0:
        pytest.skip(f"EGL rendering unavailable: {out.stderr.strip().splitlines()[-1:]}")
    assert out.stdout.split()[-1] == "1"
    assert "(120, 160, 3) uint8" in out.stdout


def test_import_does_not_pull_gymnasium_and_hook_registers():
    hook = (
        "import sys, json\n"
        "from truckroad_sim.env.registration import install_registration_hook, ENV_ID\n"
        "install_registration_hook()\n"
        "heavy = ('gymnasium', 'mujoco', 'can', 'cantools', 'torch', 'matplotlib')\n"
        "before = any(m.split('.')[0] in heavy for m in sys.modules)\n"
        "import gymnasium\n"
        "print(json.dumps([before, ENV_ID in gymnasium.registry]))\n"
    )
    out = subprocess.run([sys.executable, "-c", hook], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) == [False, True]
    late = (
        "import gymnasium, json\n"
        "from truckroad_sim.env.registration import install_registration_hook, ENV_ID\n"
        "install_registration_hook()\n"
        "print(json.dumps(ENV_ID in gymnasium.registry))\n"
    )
    out = subprocess.run([sys.executable, "-c", late], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout) is True


def test_vectorised_ecu_matches_level_controller():
    """sim.truck.VectorLevelController decides the same valve pulses as
    vehicle.ecu.LevelController (the one rule, two schedules)."""
    from truckroad_sim.sim.truck import VectorLevelController
    from truckroad_sim.vehicle.ecu import LevelController

    tm = truck_model("unladen")
    p, dv = tm.params, tm.derived
    dt = float(tm.model.opt.timestep)
    rates = (dv.charge_rate_raise, dv.charge_rate_lower)
    ctl = LevelController(p.ecu, p.valve, rates, dt, level0=0.0)
    vec = VectorLevelController(1, p.ecu, p.valve, dt)
    vec.reset(0, 0.0, 0.0, rates)
    ids = np.zeros(1, dtype=np.int64)
    nsub = 100
    rng = np.random.default_rng(0)
    t = np.arange(0, 600.0, 0.01)
    level = 0.02 * np.sin(2 * np.pi * t / 97.0) + 0.004 * rng.standard_normal(t.size)
    mine = []
    rows = np.arange(0, nsub, vec.period)
    moving = np.ones(1, dtype=bool)
    for c in range(t.size // rows.size):
        k = c * nsub
        tgt = -0.025 if (c // 400) % 2 else 0.0
        vec.target[:] = tgt
        steps = k + rows
        before = (int(vec.p_start[0]), int(vec.p_stop[0]))
        vec.sample(ids, level[c * rows.size : (c + 1) * rows.size][None, :], steps[None, :], moving)
        after = (int(vec.p_start[0]), int(vec.p_stop[0]))
        if after != before:
            mine.append((*after, float(vec.p_rate[0])))
        sel = steps[steps > 0]
        ctl.scan(
            sel,
            level[c * rows.size : (c + 1) * rows.size][steps > 0],
            np.ones(sel.size, dtype=bool),
            np.full(sel.size, tgt),
            k + nsub,
        )
    ref = [(pl.start, pl.stop, pl.rate) for pl in ctl.pulses]
    assert len(ref) > 5
    assert mine == ref


def test_env_at_fixed_level_equals_simulate():
    """The env drives the truck through simulate()'s pieces: at a fixed commanded level an
    episode equals simulate() on the same road and speed. Not bit-identical only because
    the route's front-axle positions come from its speed profile by interpolation (their
    steps agree with v dt to 3e-13 m): the levels agree to 1e-9 m (measured 3e-13 m) and
    the ECU decides the same valve pulses to the step."""
    from truckroad_sim.env.routes import RouteSpec
    from truckroad_sim.sim import simulate

    spec = RouteSpec("cmp", ((300.0, "D", 40 / 3.6),), "laden_40t", road_seed=4, wobble=0.0)
    env = RideHeightEnv(levels=("NL2", "normal"))
    env.reset(seed=0, options={"route": spec})
    route = env.route
    levels, hits = [], 0
    while True:
        _, _, _, trunc, info = env.step(0)  # NL2 from the first step on
        levels.append(info["level"])
        hits += info["bump_hits"]
        if trunc:
            break
    n = len(levels)
    v = float(np.diff(route.x_ctrl).mean() / 0.1)
    assert np.ptp(np.diff(route.x_ctrl)) < 1e-9  # constant speed
    drive = simulate(
        route, v, truck_model("laden_40t"), start=route.x_ctrl[0], duration=n * 0.1, level="NL2"
    )
    np.testing.assert_allclose(drive.level.reshape(n, -1).mean(axis=1), levels, rtol=0, atol=1e-9)
    ctl = env.core.ctl
    pulses = drive.meta["valve_pulses"]
    assert len(pulses) >= 1  # the ECU lowered to NL2
    last = pulses[-1]
    assert round(last[0] / env.core.dt) == ctl.p_start[0]
    assert round(last[1] / env.core.dt) == ctl.p_stop[0]
    assert last[2] == ctl.p_rate[0]


def test_cli_env_routes_and_evaluate(tmp_path, capsys):
    import argparse

    from truckroad_sim.cli import env as cli_env

    parser = argparse.ArgumentParser()
    cli_env.register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["env", "routes"])
    assert args.func(args) == 0
    assert "test-11" in capsys.readouterr().out
    out_json = tmp_path / "eval.json"
    argv = ["env", "evaluate", "--routes", "smooth", "--policies", "fixed_normal", "--seeds", "0"]
    args = parser.parse_args([*argv, "--json", str(out_json)])
    assert args.func(args) == 0
    data = json.loads(out_json.read_text())
    assert data["summary"][0]["policy"] == "fixed_normal"
    assert data["runs"][0]["bump_hits"] == 0


@pytest.mark.slow
def test_held_out_evaluation_orders_baselines():
    """Full study (about 10 min on 2 cores): 12 held-out 5 km routes."""
    from truckroad_sim.env.evaluate import TEST_ROUTES, evaluate, summarise

    rows = {
        r["policy"]: r
        for r in summarise(
            evaluate(("fixed_normal", "speed_rule", "speed_rule_inhibited", "oracle"), TEST_ROUTES)
        )
    }
    assert rows["speed_rule"]["aero_MJ_per_100km"] > rows["fixed_normal"]["aero_MJ_per_100km"]
    assert rows["speed_rule_inhibited"]["hits_per_100km"] < rows["speed_rule"]["hits_per_100km"]
    assert rows["oracle"]["hits_per_100km"] < rows["speed_rule_inhibited"]["hits_per_100km"]

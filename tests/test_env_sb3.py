"""Stable-Baselines3 compatibility (skipped when SB3 is not installed)."""

import numpy as np
import pytest

# stable-baselines3 is the optional ``rl`` extra; gymnasium is a required dependency.
sb3 = pytest.importorskip("stable_baselines3")

from truckroad_sim.env.ride_height import RideHeightEnv  # noqa: E402

VARIANTS = [
    {"route_length": 400.0},
    {"version": "v1", "route_length": 300.0},
    {"version": "v1", "route_length": 300.0, "action_type": "continuous"},
    {"version": "v1", "route_length": 300.0, "preview_range": 30.0, "preview_points": 20},
    {
        "version": "v1",
        "route_length": 300.0,
        "preview_range": 30.0,
        "preview_points": 20,
        "action_type": "continuous",
    },
]


@pytest.mark.parametrize("kw", VARIANTS, ids=["v0", "v1-d", "v1-c", "preview-d", "preview-c"])
def test_sb3_check_env(kw):
    from stable_baselines3.common.env_checker import check_env

    check_env(RideHeightEnv(**kw), warn=True)


def test_sb3_training_example_smoke():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / "train_sb3.py"
    spec = importlib.util.spec_from_file_location("train_sb3", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    train = mod.train
    model, mean_reward = train(total_timesteps=256, n_envs=2, route_length=300.0, eval_episodes=1)
    assert model.num_timesteps >= 256
    assert np.isfinite(mean_reward)


def test_sb3_vec_env_over_the_batch_equals_dummy_vec_env():
    # The mujoco.batch VecEnv must step exactly as SB3's DummyVecEnv over the single env:
    # same seeds (seed + i), same-step resets with terminal_observation, same rewards.
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env

    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    kwargs = {"route_length": 150.0}  # short routes: several episodes end in 250 steps
    fast = RideHeightSB3VecEnv(3, seed=5, **kwargs)
    slow = make_vec_env(RideHeightEnv, n_envs=3, seed=5, env_kwargs=kwargs)
    a, b = fast.reset(), slow.reset()
    np.testing.assert_array_equal(a, b)
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(250):
        act = rng.integers(0, fast.action_space.n, size=3)
        oa, ra, da, ia = fast.step(act)
        ob, rb, db, ib = slow.step(act)
        np.testing.assert_array_equal(oa, ob)
        np.testing.assert_allclose(ra, rb, rtol=0, atol=1e-6)  # float32 rewards in SB3
        np.testing.assert_array_equal(da, db)
        for i in np.flatnonzero(da):
            ended += 1
            np.testing.assert_array_equal(
                ia[i]["terminal_observation"], ib[i]["terminal_observation"]
            )
    assert ended >= 3


def test_sb3_vec_env_set_options_and_episode_info():
    from stable_baselines3.common.env_util import make_vec_env

    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    kwargs = {"route_length": 150.0}
    fast = RideHeightSB3VecEnv(2, seed=3, **kwargs)
    slow = make_vec_env(RideHeightEnv, n_envs=2, seed=3, env_kwargs=kwargs)
    for venv in (fast, slow):
        venv.set_options({"route": "smooth"})
    np.testing.assert_array_equal(fast.reset(), slow.reset())
    assert fast.reset_infos[0]["route"] == "smooth" == slow.reset_infos[1]["route"]
    fast.set_options([{"route": "smooth"}, {"route": "rough"}])
    fast.reset()
    assert [i["route"] for i in fast.reset_infos] == ["smooth", "rough"]
    fast.reset()  # options apply to one reset only
    assert fast.reset_infos[0]["route"] == "random"
    fast = RideHeightSB3VecEnv(2, seed=3, **kwargs)
    fast.reset()
    slow.seed(3)
    slow.reset()
    done = 0
    for _ in range(200):
        a = np.array([2, 2])
        _, _, da, ia = fast.step(a)
        _, _, _db, ib = slow.step(a)
        for i in np.flatnonzero(da):
            done += 1
            assert ia[i]["episode"]["l"] == ib[i]["episode"]["l"]
            assert ia[i]["episode"]["r"] == pytest.approx(ib[i]["episode"]["r"], abs=1e-4)
    assert done >= 2


def test_ppo_runs_on_the_batch_vec_env():
    """Smoke test only: PPO trains on the batch VecEnv (learning is measured by the
    training script's curves, not here)."""
    from stable_baselines3 import PPO

    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    venv = RideHeightSB3VecEnv(4, seed=0, route_length=300.0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256


def test_shipped_agents_load_and_step():
    from truckroad_sim.env.agents import load_agent, shipped_agents
    from truckroad_sim.env.evaluate import run_policy

    names = shipped_agents()
    assert names, "no agent shipped in truckroad_sim/env/policies"
    for name in names:
        agent = load_agent(name)
        env = RideHeightEnv(**{**agent.env_kwargs, "max_episode_steps": 20})
        obs, _ = env.reset(seed=0, options={"route": "v1-validation-000"})
        assert agent.norm is not None and agent.norm["mean"].shape == obs.shape
        for _ in range(20):
            a = agent(obs[None], {}, np.zeros(1, dtype=bool))
            assert env.action_space.contains(a[0])
            obs, r, _, trunc, _ = env.step(a[0])
            assert np.isfinite(r)
        assert trunc
        (res,) = run_policy(
            agent, ["v1-validation-000"], 0, nthread=1, max_episode_steps=30, **agent.env_kwargs
        )
        assert res.policy == agent.name and np.isfinite(res.reward)


def test_saved_agent_acts_as_the_model_on_normalised_observations(tmp_path):
    """save_agent -> load_agent: same normalisation arrays, same deterministic actions."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.agents import load_agent, norm_arrays, save_agent
    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    venv = VecNormalize(RideHeightSB3VecEnv(2, seed=0, version="v1", route_length=300.0))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=32)  # moves the running mean away from 0
    save_agent(tmp_path / "a", model, venv, {"name": "a", "env_kwargs": {"version": "v1"}})
    agent = load_agent(tmp_path / "a")
    for k, v in norm_arrays(venv).items():
        np.testing.assert_array_equal(agent.norm[k], v)
    raw = venv.get_original_obs()
    np.testing.assert_allclose(agent.normalise(raw), venv.normalize_obs(raw), rtol=1e-6)
    want, _ = model.predict(venv.normalize_obs(raw), deterministic=True)
    np.testing.assert_array_equal(agent(raw, {}, np.zeros(2, dtype=bool)), want)


def test_behaviour_cloning_starts_ppo_at_the_dock_teacher():
    # examples/train_ride_height.py --teacher: the PPO policy fitted to the dock-approach
    # rule on training-style routes acts as the rule on routes it has not seen.
    import importlib.util
    from pathlib import Path

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.baselines import make_baseline
    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ride_height.py"
    spec = importlib.util.spec_from_file_location("train_ride_height", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    kw = {"version": "v1", "route_length": 400.0}
    raw = RideHeightSB3VecEnv(4, seed=3, nthread=2, **kw)
    venv = VecNormalize(raw, gamma=0.98)
    model = PPO("MlpPolicy", venv, n_steps=64, seed=0, device="cpu")
    teacher = make_baseline("dock_approach", raw.venv, dock_distance=100.0, dock_speed=30.0)
    fit = mod.behaviour_clone(model, venv, teacher, steps=1600, gamma=0.98, epochs=40)
    assert fit["agreement"] > 0.97
    # fresh routes (other seeds): the clone's deterministic action is the teacher's
    test = RideHeightSB3VecEnv(4, seed=99, nthread=2, **kw)
    obs = test.reset()
    first = np.ones(4, dtype=bool)
    same = total = 0
    for _ in range(120):
        a_teacher = teacher(obs, {}, first)
        a_model, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        same += int((a_model == a_teacher).sum())
        total += a_teacher.size
        obs, _, done, _ = test.step(a_teacher)
        first = np.asarray(done, dtype=bool)
    assert same / total > 0.95


def test_labelled_teacher_data_follows_each_routes_label(tmp_path):
    # examples/train_ride_height.py --teacher-labels: each labelled training route is
    # driven at normal level with the dock commanded from its own label [m]; labels of
    # validation or test routes are refused (they would leak into training).
    import importlib.util
    import json
    from pathlib import Path

    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    path = Path(__file__).resolve().parents[1] / "examples" / "train_ride_height.py"
    spec = importlib.util.spec_from_file_location("train_ride_height", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    kw = {"version": "v1", "decision_period": 1.0}
    venv = VecNormalize(RideHeightSB3VecEnv(1, seed=0, nthread=1, **kw), gamma=0.98)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"routes": {"v1-test-000": {"label_m": 100.0}}}))
    with pytest.raises(ValueError, match="training routes only"):
        mod.labelled_teacher_data(bad, kw, venv, 0.98)
    good = tmp_path / "labels.json"
    good.write_text(json.dumps({"routes": {"v1-train-000": {"label_m": 300.0}}}))
    x, y, ret = mod.labelled_teacher_data(good, kw, venv, 0.98)
    raw = venv.unnormalize_obs(x)
    names = RideHeightEnv(**kw).feature_names
    dist = raw[:, names.index("dock_distance")]
    dock = y == 4
    # the dock action exactly where the dock is within the label (float32 observations)
    assert dock.any() and (dist[dock] <= 300.0 + 1e-2).all() and (dist[~dock] > 300.0 - 1e-2).all()
    assert np.isfinite(ret).all() and ret.shape == y.shape == (x.shape[0],)


def test_sb3_vec_env_renders_through_get_images_and_env_method():
    # SB3's VecEnv.render() and VecVideoRecorder call get_images(); it was not
    # implemented, and env_method("render") raised
    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv
    from truckroad_sim.sim.render import gl_available

    if not gl_available():
        pytest.skip("no OpenGL")
    venv = RideHeightSB3VecEnv(2, seed=0, render_mode="rgb_array", route_length=300.0)
    try:
        venv.reset()
        venv.step(np.array([2, 0]))
        frames = venv.get_images()
        same = venv.venv.render()  # the vector env's own frames of the same state
        assert len(frames) == 2 and all(f.shape == (320, 480, 3) for f in frames)
        assert all(np.array_equal(f, g) for f, g in zip(frames, same, strict=True))
        assert frames[0].max() > 0
        (one,) = venv.env_method("render", indices=[1])
        assert np.array_equal(one, frames[1])
        tiled = venv.render(mode="rgb_array")  # SB3 tiles the frames: 2 -> a 2 x 1 grid
        assert tiled.shape == (640, 480, 3)
        with pytest.raises(NotImplementedError, match=r"env_method\('reset'\).*render"):
            venv.env_method("reset")
    finally:
        venv.close()
    plain = RideHeightSB3VecEnv(2, seed=0, route_length=300.0)
    assert plain.get_images() == [None, None]
    plain.close()

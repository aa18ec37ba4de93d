"""Stable-Baselines3 compatibility (skipped when SB3 is not installed)."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")
sb3 = pytest.importorskip("stable_baselines3")

from truckroad_sim.env.ride_height import RideHeightEnv  # noqa: E402


def test_sb3_check_env():
    from stable_baselines3.common.env_checker import check_env

    check_env(RideHeightEnv(route_length=400.0), warn=True)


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


def test_ppo_learns_on_the_batch_vec_env():
    from stable_baselines3 import PPO

    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    venv = RideHeightSB3VecEnv(4, seed=0, route_length=300.0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256

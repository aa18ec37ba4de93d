"""Stable-Baselines3 compatibility (skipped when SB3 is not installed)."""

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
    assert model is not None
    assert mean_reward == mean_reward  # finite or at least not NaN

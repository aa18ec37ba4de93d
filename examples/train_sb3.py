"""Train PPO on ``TruckRoad/RideHeight-v0`` with Stable-Baselines3 (CPU).

Needs the optional extra: ``pip install "truckroad_sim[rl]"`` (SB3 and the CPU build of
torch). SB3 takes its own ``VecEnv``, not a Gymnasium ``VectorEnv``: this example uses
``make_vec_env`` over the single env (``DummyVecEnv``; ``vec_env_cls=SubprocVecEnv``
for several processes), with ``VecNormalize`` since the observation mixes mm, bar
and m/s. For many trucks stepped together in C, pass
``truckroad_sim.env.sb3.RideHeightSB3VecEnv(n, seed=...)`` instead: the same steps as
``make_vec_env`` (tested), one ``mujoco.batch`` call per step.

Run ``python examples/train_sb3.py --timesteps 200000`` for a real run (about 1 k
env-steps/s on 2 cores); the test suite runs :func:`train` with 256 steps.
"""

from __future__ import annotations

import argparse

import numpy as np


def train(
    total_timesteps: int = 20_000,
    n_envs: int = 4,
    seed: int = 0,
    route_length: float = 3000.0,
    eval_episodes: int = 2,
):
    """Train PPO; return the model and its mean episode reward on the frozen ``rough`` route.

    Parameters
    ----------
    total_timesteps : int
        Environment steps of training (one step = 0.1 s of driving).
    n_envs : int
        Sub-environments of the SB3 ``DummyVecEnv``.
    seed : int
        Seed of the envs and of PPO.
    route_length : float
        Training route length [m].
    eval_episodes : int
        Episodes on the frozen ``rough`` route for the returned score.
    """
    import gymnasium as gym
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.registration import ENV_ID, register_envs

    register_envs()
    venv = make_vec_env(ENV_ID, n_envs=n_envs, seed=seed, env_kwargs={"route_length": route_length})
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True)
    n_steps = max(16, min(512, total_timesteps // n_envs))
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=n_steps,
        batch_size=min(64, n_steps * n_envs),
        learning_rate=3e-4,
        gamma=0.995,  # 0.1 s steps: a 20 s horizon matters (level changes take seconds)
        seed=seed,
        device="cpu",
        verbose=0,
    )
    model.learn(total_timesteps=total_timesteps)
    venv.training = False
    env = gym.make(ENV_ID)
    scores = []
    for _ in range(eval_episodes):
        obs, _ = env.reset(options={"route": "rough"})
        total, done = 0.0, False
        while not done:
            a, _ = model.predict(venv.normalize_obs(obs[None]), deterministic=True)
            obs, r, term, trunc, _ = env.step(int(a[0]))
            total += r
            done = term or trunc
        scores.append(total)
    return model, float(np.mean(scores))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timesteps", type=int, default=20_000)
    ap.add_argument("--envs", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--save", default=None, help="path to save the PPO model (.zip)")
    args = ap.parse_args()
    model, score = train(args.timesteps, args.envs, args.seed)
    print(f"mean episode reward on the frozen 'rough' route: {score:.3f}")
    if args.save:
        model.save(args.save)


if __name__ == "__main__":
    main()

"""Train SB3 agents on ``TruckRoad/RideHeight-v1`` / ``RideHeightPreview-v1`` (CPU).

PPO for the discrete action, SAC for the continuous one, on the ``mujoco.batch`` VecEnv
(:class:`truckroad_sim.env.sb3.RideHeightSB3VecEnv`, its own ``episode`` info so no
``VecMonitor`` is needed) behind ``VecNormalize``. Episodes draw from the frozen v1
training set (``route_set="train"``); validation and test routes are never seen.

Per seed it writes into ``OUT/<variant>-<algo>-s<seed>/``: the agent
(:func:`truckroad_sim.env.agents.save_agent`: ``model.zip``, ``vecnormalize.npz``,
``agent.json``) and ``curve.csv`` (timesteps, wall time [s], mean return of the
episodes finished since the last row, episodes); ``OUT/curves.png`` plots all curves.

Run (about 1 h per 10^5 steps and seed when the 2 cores are shared; ``nice`` it)::

    nice python examples/train_ride_height.py --variant v1 --algo ppo --seeds 0 1 2 \\
        --timesteps 100000 --out runs/

Evaluate a saved agent on the frozen test set: ``truckroad env evaluate --version v1
--policy runs/v1-ppo-s0``.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path
from typing import Any

import numpy as np

VARIANTS: dict[str, dict[str, Any]] = {
    "v1": {"version": "v1", "route_set": "train"},
    "preview": {
        "version": "v1",
        "route_set": "train",
        "preview_range": 30.0,
        "preview_points": 20,
    },
}


def train_one(
    variant: str,
    algo: str,
    seed: int,
    timesteps: int,
    out: Path,
    n_envs: int = 8,
    nthread: int = 1,
) -> Path:
    """Train one agent; return its directory."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.agents import save_agent
    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    torch.set_num_threads(1)
    kw = dict(VARIANTS[variant])
    if algo == "sac":
        kw["action_type"] = "continuous"
    venv = RideHeightSB3VecEnv(n_envs, seed=seed, nthread=nthread, **kw)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, gamma=0.99)
    if algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=256,
            batch_size=256,
            n_epochs=5,
            learning_rate=3e-4,
            gamma=0.99,
            gae_lambda=0.95,
            ent_coef=0.01,
            policy_kwargs={"net_arch": [64, 64]},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    elif algo == "sac":
        model = SAC(
            "MlpPolicy",
            venv,
            learning_starts=2000,
            buffer_size=200_000,
            batch_size=256,
            train_freq=8,
            gradient_steps=2,
            policy_kwargs={"net_arch": [64, 64]},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    else:
        raise ValueError(f"algo {algo!r}: ppo or sac")
    run = out / f"{variant}-{algo}-s{seed}"
    run.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[int, float, float, int]] = []
    t0 = time.perf_counter()

    class Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.returns: list[float] = []
            self.next_row = 5000

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
            if self.num_timesteps >= self.next_row:
                self.next_row += 5000
                mean = float(np.mean(self.returns)) if self.returns else float("nan")
                rows.append((self.num_timesteps, time.perf_counter() - t0, mean, len(self.returns)))
                print(
                    f"{run.name}: {self.num_timesteps} steps, "
                    f"{self.num_timesteps / (time.perf_counter() - t0):.0f} steps/s, "
                    f"mean return {mean:.1f} over {len(self.returns)} episodes",
                    flush=True,
                )
                self.returns = []
                _write_curve(run / "curve.csv", rows)
            return True

    model.learn(total_timesteps=timesteps, callback=Curve())
    _write_curve(run / "curve.csv", rows)
    save_agent(
        run,
        model,
        venv,
        {
            "name": run.name,
            "algo": algo.upper(),
            "seed": seed,
            "timesteps": int(model.num_timesteps),
            "env_kwargs": {k: v for k, v in kw.items() if k != "route_set"},
            "train_env_kwargs": kw,
            "n_envs": n_envs,
            "wall_time_s": time.perf_counter() - t0,
        },
    )
    venv.close()
    return run


def _write_curve(path: Path, rows: list[tuple[int, float, float, int]]) -> None:
    from truckroad_sim.io import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timesteps", "wall_time_s", "mean_return", "episodes"])
        w.writerows(rows)


def plot_curves(out: Path) -> Path:
    """Plot every ``curve.csv`` under ``out`` into ``out/curves.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from truckroad_sim.io import atomic_path

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for f in sorted(out.glob("*/curve.csv")):
        data = np.genfromtxt(f, delimiter=",", names=True)
        if data.size < 2:
            continue
        ax.plot(data["timesteps"], data["mean_return"], label=f.parent.name)
    ax.set_xlabel("training env-steps (0.1 s each)")
    ax.set_ylabel("mean episode return [EUR cents per 2 km route]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "curves.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    return path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=sorted(VARIANTS), default="v1")
    ap.add_argument("--algo", choices=("ppo", "sac"), default="ppo")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--timesteps", type=int, default=100_000)
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument("--threads", type=int, default=1, help="MuJoCo threads")
    ap.add_argument("--out", type=Path, default=Path("runs"))
    args = ap.parse_args()
    for s in args.seeds:
        train_one(args.variant, args.algo, s, args.timesteps, args.out, args.n_envs, args.threads)
    print(plot_curves(args.out))


if __name__ == "__main__":
    main()

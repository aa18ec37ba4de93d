"""Train SB3 agents on ``TruckRoad/RideHeight-v1`` / ``RideHeightPreview-v1`` (CPU).

PPO for the discrete action, SAC for the continuous one, on the ``mujoco.batch`` VecEnv
(:class:`truckroad_sim.env.sb3.RideHeightSB3VecEnv`, its own ``episode`` info so no
``VecMonitor`` is needed) behind ``VecNormalize``. Episodes draw from the frozen v1
training set (``route_set="train"``); validation and test routes are never seen.

One agent step is the env's ``decision_period`` (v1: 1 s). PPO starts near the fleet's
default: the bias of its action layer puts about 88 % of the initial action probability
on normal level (an initialisation, not a constraint), so exploration starts from a
policy that does not strike the bump stops at every step. Every ``--eval-every`` steps
the deterministic policy is scored on the 16 frozen validation routes; the checkpoint
with the best validation return is the agent that is kept (model selection on
validation, never on test).

Per seed it writes into ``OUT/<variant>-<algo>-s<seed>/``: the agent
(:func:`truckroad_sim.env.agents.save_agent`: ``model.zip``, ``vecnormalize.npz``,
``agent.json``, the best validation checkpoint), ``last/`` (the final weights) and
``curve.csv`` (timesteps, wall time [s], mean training return of the episodes finished
since the last row, episodes, validation return per route or empty);
``OUT/curves.png`` plots all curves.

Run (``nice`` it; about 60 agent steps/s per core with 16 trucks at 1 s decisions)::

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

# decision_period explicit: a saved agent is evaluated with the arguments it was trained on
VARIANTS: dict[str, dict[str, Any]] = {
    "v1": {"version": "v1", "route_set": "train", "decision_period": 1.0},
    "preview": {
        "version": "v1",
        "route_set": "train",
        "decision_period": 1.0,
        "preview_range": 30.0,
        "preview_points": 20,
    },
}


def difference_reward(venv: Any, shadow: Any, normal: int) -> Any:
    """``venv`` whose reward is its own minus that of ``shadow`` held at normal level.

    ``shadow`` is a second fleet with the same seed and arguments: it drives the same
    routes (the route draws and the preview noise do not depend on the actions) with the
    action ``normal`` throughout. The difference removes what the level does not change
    (tyre lift-off and ride comfort on a rough stretch, most of the return's variance)
    and leaves what it does: the return of a route changes by a constant that does not
    depend on the policy, so the optimal policy is the same (a control variate with
    common random numbers; Wolpert and Tumer's difference rewards). Episode returns in
    ``info["episode"]`` stay the agent's own.
    """
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class _Difference(VecEnvWrapper):
        def reset(self) -> np.ndarray:
            shadow.reset()
            return self.venv.reset()

        def step_async(self, actions: np.ndarray) -> None:
            self.venv.step_async(actions)
            shadow.step_async(np.full(self.num_envs, normal))

        def step_wait(self) -> Any:
            obs, rew, done, infos = self.venv.step_wait()
            _, rew0, done0, _ = shadow.step_wait()
            if not np.array_equal(done, done0):
                raise RuntimeError("the shadow fleet fell out of step with the agent's routes")
            return obs, rew - rew0, done, infos

        def close(self) -> None:
            shadow.close()
            self.venv.close()

    return _Difference(venv)


def _discounted(r: np.ndarray, done: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted returns of rewards ``r`` (steps, trucks), restarting after ``done``."""
    ret = np.zeros_like(r)
    acc = np.zeros(r.shape[1])
    for t in range(r.shape[0] - 1, -1, -1):
        acc = r[t] + gamma * acc * (~done[t])
        ret[t] = acc
    return ret


def behaviour_clone(
    model: Any, venv: Any, teacher: Any, steps: int, gamma: float, epochs: int = 30
) -> dict[str, float]:
    """Start ``model`` from ``teacher`` (a baseline policy, ``policy(obs, info, first)``):
    roll it in ``venv`` (a ``VecNormalize``, whose observation and return statistics it
    updates as training would), then fit the policy to its actions and the value net to
    its discounted normalised returns (:func:`fit_teacher`). Training routes only.
    Returns the fit's final losses and the agreement with the teacher [-]."""
    n = venv.num_envs
    venv.reset()
    first = np.ones(n, dtype=bool)
    raw_obs, acts, rews, dones = [], [], [], []
    for _ in range(max(1, steps // n)):
        raw = venv.get_original_obs()
        a = teacher(raw, {}, first)
        raw_obs.append(raw)
        acts.append(a)
        _, _, done, _ = venv.step(a)
        first = np.asarray(done, dtype=bool)  # SB3 resets a finished truck at once
        rews.append(venv.get_original_reward())
        dones.append(done)
    scale = np.sqrt(venv.ret_rms.var + venv.epsilon)
    ret = _discounted(np.array(rews) / scale, np.array(dones), gamma)
    x = venv.normalize_obs(np.concatenate(raw_obs)).astype(np.float32)
    return fit_teacher(model, x, np.concatenate(acts), ret.reshape(-1), venv, gamma, epochs)


def labelled_teacher_data(
    labels_path: Path, env_kwargs: dict[str, Any], venv: Any, gamma: float, nthread: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drive every labelled training route once with its own dock trigger (the
    privileged teacher of ``examples/dock_teacher_labels.py``): normal level, the dock
    action from the route's label [m] before the dock. Updates the observation and return
    statistics of ``venv`` (a ``VecNormalize``) as training would and returns the
    normalised observations, the teacher's actions and the discounted normalised
    returns, one row per truck step."""
    import json

    from truckroad_sim.env.baselines import DOCK_DISTANCE, DOCK_SPEED, make_baseline
    from truckroad_sim.env.vector import RideHeightVectorEnv

    labels = json.loads(Path(labels_path).read_text())["routes"]
    names = sorted(labels)
    if any(not n.startswith("v1-train-") for n in names):
        raise ValueError(f"{labels_path}: teacher labels must be of v1 training routes only")
    env = RideHeightVectorEnv(len(names), nthread=nthread, autoreset=False, **env_kwargs)
    obs, _ = env.reset(seed=0, options={"routes": names})
    # each route's own trigger: on arrival (2 m, 0.5 m/s) for a label of 0
    label = np.array([float(labels[nm]["label_m"]) for nm in names])
    teacher = make_baseline(
        "dock_approach",
        env,
        dock_distance=np.maximum(label, DOCK_DISTANCE),
        dock_speed=np.where(label <= DOCK_DISTANCE, DOCK_SPEED, 30.0),
    )
    alive = np.ones(len(names), dtype=bool)
    first = np.ones(len(names), dtype=bool)
    xs, acts, rews, alive_rows = [], [], [], []
    while alive.any():
        a = teacher(obs, {}, first)
        first[:] = False
        xs.append(obs)
        acts.append(a)
        alive_rows.append(alive.copy())
        obs, r, _, trunc, _ = env.step(a)
        rews.append(np.where(alive, r, 0.0))
        alive &= ~trunc
    live = np.array(alive_rows)  # (steps, trucks)
    r = np.array(rews)
    # return statistics as VecNormalize accumulates them, then normalised returns
    acc = np.zeros(len(names))
    for t in range(r.shape[0]):
        acc = acc * gamma + r[t]
        venv.ret_rms.update(acc[live[t]])
        acc = np.where(live[t], acc, 0.0)
    x_raw = np.array(xs)[live]
    venv.obs_rms.update(x_raw)
    scale = np.sqrt(venv.ret_rms.var + venv.epsilon)
    ret = _discounted(r / scale, ~live, gamma)[live]
    return venv.normalize_obs(x_raw).astype(np.float32), np.array(acts)[live], ret


def fit_teacher(
    model: Any,
    x: np.ndarray,
    y: np.ndarray,
    ret: np.ndarray,
    venv: Any,
    gamma: float,
    epochs: int = 30,
) -> dict[str, float]:
    """Fit the PPO policy to actions ``y`` (cross-entropy, classes weighted to balance)
    and its value net to returns ``ret`` (mean squared error) at observations ``x``."""
    import torch

    y = np.asarray(y, dtype=np.int64)
    cap = venv.clip_reward / (1 - gamma)
    v = np.clip(ret, -cap, cap)
    counts = np.bincount(y, minlength=int(model.action_space.n)).astype(float)
    w = np.where(counts > 0, counts.sum() / np.maximum(counts, 1.0) / (counts > 0).sum(), 0.0)
    pol = model.policy
    opt = torch.optim.Adam(pol.parameters(), lr=1e-3)
    xt, yt = torch.as_tensor(x), torch.as_tensor(y)
    vt, wt = torch.as_tensor(v, dtype=torch.float32), torch.as_tensor(w[y], dtype=torch.float32)
    gen = torch.Generator().manual_seed(int(model.seed or 0))
    ce = vl = float("nan")
    for _ in range(epochs):
        perm = torch.randperm(len(yt), generator=gen)
        for b in range(0, len(yt), 256):
            idx = perm[b : b + 256]
            values, logp, _ = pol.evaluate_actions(xt[idx], yt[idx])
            loss_pi = -(wt[idx] * logp).sum() / wt[idx].sum()
            loss_v = torch.mean((values.flatten() - vt[idx]) ** 2)
            opt.zero_grad()
            (loss_pi + 0.5 * loss_v).backward()
            opt.step()
            ce, vl = float(loss_pi.detach()), float(loss_v.detach())
    with torch.no_grad():
        pred = pol.get_distribution(xt).distribution.probs.argmax(dim=1).numpy()
    return {
        "policy_loss": ce,
        "value_loss": vl,
        "agreement": float(np.mean(pred == y)),
        "samples": int(y.size),
    }


def validation_return(agent: Any, env_kwargs: dict[str, Any], nthread: int = 1) -> float:
    """Mean return per route of ``agent`` on the 16 frozen v1 validation routes (seed 0)."""
    from truckroad_sim.env.evaluate import route_names, run_policy

    res = run_policy(
        agent, route_names("v1-validation"), 0, name="agent", nthread=nthread, **env_kwargs
    )
    return float(np.mean([r.reward for r in res]))


def train_one(
    variant: str,
    algo: str,
    seed: int,
    timesteps: int,
    out: Path,
    n_envs: int = 16,
    nthread: int = 1,
    eval_every: int = 10_000,
    difference: bool = True,
    normal_bias: float = 3.0,
    action_type: str = "discrete",
    teacher: tuple[float, float] | None = None,
    teacher_steps: int = 8000,
    teacher_labels: Path | None = None,
    bc_epochs: int = 30,
    learning_rate: float = 3e-4,
) -> Path:
    """Train one agent; keep the checkpoint best on validation; return its directory."""
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from truckroad_sim.env.agents import Agent, norm_arrays, save_agent
    from truckroad_sim.env.sb3 import RideHeightSB3VecEnv

    torch.set_num_threads(1)
    kw = dict(VARIANTS[variant])
    if algo == "sac":
        kw["action_type"] = "continuous"
    elif action_type != "discrete":
        kw["action_type"] = action_type
    env_kwargs = {k: v for k, v in kw.items() if k != "route_set"}
    raw = RideHeightSB3VecEnv(n_envs, seed=seed, nthread=nthread, **kw)
    # The action that keeps normal level: its index, or "hold" (1) for relative actions
    # (the shadow fleet starts at normal level and holds it).
    normal = (
        1 if kw.get("action_type") == "relative" else int(np.argmin(np.abs(raw.venv.level_values)))
    )
    train_env: Any = raw
    if difference:
        shadow = RideHeightSB3VecEnv(n_envs, seed=seed, nthread=nthread, **kw)
        train_env = difference_reward(raw, shadow, normal)
    # gamma 0.98 per 1 s step: a 50 s horizon, longer than the ECU's 5 s filter and a
    # level change (about 10 s) but shorter than a route.
    venv = VecNormalize(train_env, norm_obs=True, norm_reward=True, gamma=0.98)
    if algo == "ppo":
        model = PPO(
            "MlpPolicy",
            venv,
            n_steps=128,
            batch_size=512,
            n_epochs=10,
            learning_rate=learning_rate,
            gamma=0.98,
            gae_lambda=0.95,
            ent_coef=0.003,
            policy_kwargs={"net_arch": [64, 64]},
            seed=seed,
            device="cpu",
            verbose=0,
        )
        with torch.no_grad():
            bias = model.policy.action_net.bias
            bias.zero_()
            # 3 with 4 levels: softmax e^3 / (e^3 + 3) = 0.87 on normal level; with relative
            # actions the same logit on "hold" keeps a level ~10 s between random changes
            bias[normal] = normal_bias
    elif algo == "sac":
        model = SAC(
            "MlpPolicy",
            venv,
            learning_starts=2000,
            buffer_size=200_000,
            batch_size=256,
            gamma=0.98,
            train_freq=8,
            gradient_steps=2,
            policy_kwargs={"net_arch": [64, 64]},
            seed=seed,
            device="cpu",
            verbose=0,
        )
    else:
        raise ValueError(f"algo {algo!r}: ppo or sac")
    tag = "" if action_type == "discrete" or algo == "sac" else f"-{action_type}"
    run = out / f"{variant}-{algo}{tag}-s{seed}"
    run.mkdir(parents=True, exist_ok=True)
    rows: list[tuple[int, float, float, int, float]] = []
    t0 = time.perf_counter()
    meta = {
        "name": run.name,
        "algo": algo.upper(),
        "seed": seed,
        "env_kwargs": env_kwargs,
        "train_env_kwargs": kw,
        "n_envs": n_envs,
        "difference_reward": difference,
        "normal_bias": normal_bias,
        "teacher": None
        if teacher is None
        else {"rule": "dock_approach", "distance_m": teacher[0], "speed_m_s": teacher[1]},
        "learning_rate": learning_rate,
    }
    best = {"value": -np.inf, "timesteps": 0}

    def checkpoint() -> float:
        val = validation_return(Agent(model, norm_arrays(venv), meta), env_kwargs, nthread)
        if val > best["value"]:
            best.update(value=val, timesteps=int(model.num_timesteps))
            save_agent(
                run,
                model,
                venv,
                {
                    **meta,
                    "timesteps": int(model.num_timesteps),
                    "validation_return": val,
                    "wall_time_s": time.perf_counter() - t0,
                },
            )
        return val

    class Curve(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.returns: list[float] = []
            self.next_row = 2000
            self.next_eval = eval_every

        def _on_step(self) -> bool:
            for info in self.locals["infos"]:
                if "episode" in info:
                    self.returns.append(info["episode"]["r"])
            if self.num_timesteps >= self.next_row:
                self.next_row += 2000
                val = float("nan")
                if self.num_timesteps >= self.next_eval:
                    self.next_eval += eval_every
                    val = checkpoint()
                mean = float(np.mean(self.returns)) if self.returns else float("nan")
                rows.append(
                    (self.num_timesteps, time.perf_counter() - t0, mean, len(self.returns), val)
                )
                print(
                    f"{run.name}: {self.num_timesteps} steps, "
                    f"{self.num_timesteps / (time.perf_counter() - t0):.0f} steps/s, "
                    f"mean return {mean:.2f} over {len(self.returns)} episodes"
                    + (f", validation {val:.3f} (best {best['value']:.3f})" if val == val else ""),
                    flush=True,
                )
                self.returns = []
                _write_curve(run / "curve.csv", rows)
            return True

    if (teacher is not None or teacher_labels is not None) and (
        algo != "ppo" or kw.get("action_type", "discrete") != "discrete"
    ):
        raise ValueError("--teacher and --teacher-labels need PPO with the discrete action")
    if teacher_labels is not None:
        x, y, ret = labelled_teacher_data(teacher_labels, env_kwargs, venv, 0.98, nthread)
        fit = fit_teacher(model, x, y, ret, venv, 0.98, bc_epochs)
        meta["teacher_fit"] = fit
        meta["teacher"] = {"labels": str(teacher_labels), "epochs": bc_epochs}
        print(f"{run.name}: behaviour cloning of the labelled teacher {fit}", flush=True)
        rows.append((0, time.perf_counter() - t0, float("nan"), 0, checkpoint()))
    elif teacher is not None:
        from truckroad_sim.env.baselines import make_baseline

        fit = behaviour_clone(
            model,
            venv,
            make_baseline(
                "dock_approach", raw.venv, dock_distance=teacher[0], dock_speed=teacher[1]
            ),
            teacher_steps,
            gamma=0.98,
        )
        meta["teacher_fit"] = fit
        print(f"{run.name}: behaviour cloning of the teacher {fit}", flush=True)
        rows.append((0, time.perf_counter() - t0, float("nan"), 0, checkpoint()))
    model.learn(total_timesteps=timesteps, callback=Curve())
    val = checkpoint()
    rows.append((int(model.num_timesteps), time.perf_counter() - t0, float("nan"), 0, val))
    _write_curve(run / "curve.csv", rows)
    save_agent(
        run / "last",
        model,
        venv,
        {**meta, "timesteps": int(model.num_timesteps), "validation_return": val},
    )
    print(
        f"{run.name}: kept the checkpoint of {best['timesteps']} steps, validation "
        f"{best['value']:.3f} per route",
        flush=True,
    )
    venv.close()
    return run


def _write_curve(path: Path, rows: list[tuple[int, float, float, int, float]]) -> None:
    from truckroad_sim.io import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["timesteps", "wall_time_s", "mean_return", "episodes", "validation_return"])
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
        (line,) = ax.plot(
            data["timesteps"],
            data["mean_return"],
            lw=0.8,
            alpha=0.6,
            label=f"{f.parent.name} train",
        )
        if "validation_return" in data.dtype.names:
            ok = np.isfinite(data["validation_return"])
            ax.plot(
                data["timesteps"][ok],
                data["validation_return"][ok],
                "o-",
                ms=3,
                color=line.get_color(),
                label=f"{f.parent.name} validation",
            )
    ax.set_xlabel("training agent steps (1 s decisions)")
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
    ap.add_argument("--n-envs", type=int, default=16)
    ap.add_argument(
        "--eval-every", type=int, default=10_000, help="steps between validation checkpoints"
    )
    ap.add_argument("--threads", type=int, default=1, help="MuJoCo threads")
    ap.add_argument(
        "--no-difference",
        action="store_true",
        help="train on the plain reward (default: minus a shadow fleet's at normal level)",
    )
    ap.add_argument(
        "--normal-bias", type=float, default=3.0, help="initial logit of normal level/hold (PPO)"
    )
    ap.add_argument(
        "--action-type",
        choices=("discrete", "relative"),
        default="discrete",
        help="PPO's action: a level preset, or one preset lower/hold/higher",
    )
    ap.add_argument(
        "--teacher",
        type=float,
        nargs=2,
        metavar=("DISTANCE_M", "SPEED_M_S"),
        help="start PPO from the dock-approach rule with these thresholds (behaviour cloning "
        "on training routes before the first update)",
    )
    ap.add_argument("--teacher-steps", type=int, default=8000, help="teacher steps to clone")
    ap.add_argument(
        "--teacher-labels",
        type=Path,
        help="start PPO from the privileged teacher of examples/dock_teacher_labels.py: "
        "each labelled training route driven with its own best dock trigger, cloned",
    )
    ap.add_argument("--bc-epochs", type=int, default=30, help="epochs of the cloning fit")
    ap.add_argument("--learning-rate", type=float, default=3e-4, help="PPO learning rate")
    ap.add_argument("--out", type=Path, default=Path("runs"))
    args = ap.parse_args()
    for s in args.seeds:
        train_one(
            args.variant,
            args.algo,
            s,
            args.timesteps,
            args.out,
            args.n_envs,
            args.threads,
            args.eval_every,
            not args.no_difference,
            args.normal_bias,
            args.action_type,
            teacher=None if args.teacher is None else tuple(args.teacher),
            teacher_steps=args.teacher_steps,
            learning_rate=args.learning_rate,
            teacher_labels=args.teacher_labels,
            bc_epochs=args.bc_epochs,
        )
    print(plot_curves(args.out))


if __name__ == "__main__":
    main()

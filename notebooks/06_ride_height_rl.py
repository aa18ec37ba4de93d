# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 06 · Ride height as a decision problem: `TruckRoad/RideHeight-v0`
#
# Lowering an air-suspended truck saves aerodynamic drag, but eats into the 75 mm of
# travel between normal level and the rear bump stops. This notebook shows the
# Gymnasium environment that poses the trade-off from the ECU's point of view, its
# vectorised form, the rule-based baselines, and their evaluation on frozen routes as
# a Pareto plot (aero energy saved vs bump-stop hits per 100 km).
#
# Kept as a jupytext percent file; `TRUCKROAD_QUICK=1` (used by the test suite) runs
# the evaluation on the two short frozen routes `smooth` and `rough` with one seed
# instead of the twelve held-out 5 km test routes with three seeds.

# %%
import os

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np

from truckroad_sim.env.baselines import BASELINES, DOCK_BASELINES, batch_info, make_baseline
from truckroad_sim.env.evaluate import TEST_ROUTES, evaluate, format_table, pareto_plot, summarise
from truckroad_sim.env.registration import ENV_ID, register_envs

QUICK = os.environ.get("TRUCKROAD_QUICK") == "1"
# quick mode (the test suite): episodes cut after 60 s of driving (600 v0 steps)
STEPS = 600 if QUICK else None
register_envs()  # `import truckroad_sim` does this once the package hook is wired

# %% [markdown]
# ## The environment
#
# One step of v0 is 0.1 s (v1: 1 s, the `decision_period` option): the agent commands
# a target level, the truck's own level controller (dead band, filtered level, valve
# flow limits, dead time) carries it out over 50 physics steps of RK4 at 2 ms. The
# observation holds only what the ECU can know.

# %%
env = gym.make(ENV_ID)
print(env.action_space, env.observation_space.shape)
print("levels [mm]:", np.round(env.unwrapped.level_values * 1e3, 1))
print("features:", ", ".join(env.unwrapped.feature_names))

# %% [markdown]
# ## One episode: the speed rule on a rough road driven fast
#
# The frozen `rough` route is class C at 80-88 km/h, unladen. The plain speed rule
# lowers to -40 mm above 75 km/h; the roughness-inhibited rule watches the causal
# Method 2 index (0.5-5 Hz band-pass RMS of the level signal over 10 s) and stays up.

# %%
traces = {}
for name in ("speed_rule", "speed_rule_inhibited"):
    pol = make_baseline(name, env)
    obs, info = env.reset(seed=0, options={"route": "rough"})
    first = np.ones(1, dtype=bool)
    rec = {"x": [], "level": [], "cmd": [], "idx": [], "hits": 0, "saved": 0.0}
    done, k = False, 0
    while not done and (STEPS is None or k < STEPS):
        k += 1
        a = int(pol(obs[None], batch_info(info), first)[0])
        first[:] = False
        obs, r, term, trunc, info = env.step(a)
        rec["x"].append(info["x"])
        rec["level"].append(info["level"] * 1e3)
        rec["cmd"].append(info["level_command"] * 1e3)
        rec["idx"].append(obs[env.unwrapped.feature_names.index("level_bprms_long")])
        rec["hits"] += info["bump_hits"]
        rec["saved"] += info["aero_energy_saved"]
        done = term or trunc
    traces[name] = rec
    print(f"{name:22s} bump hits {rec['hits']:3d}   aero saved {rec['saved'] / 1e3:6.1f} kJ")

fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
for name, rec in traces.items():
    axs[0].plot(rec["x"], rec["level"], lw=0.6, label=f"{name} level")
    axs[0].plot(rec["x"], rec["cmd"], "--", lw=1.0, label=f"{name} command")
    axs[1].plot(rec["x"], rec["idx"], lw=0.8, label=name)
axs[0].axhline(-75, color="k", lw=0.8, ls=":", label="bump stop")
axs[0].set_ylabel("rear level [mm]")
axs[0].legend(fontsize=7, ncol=2)
axs[1].set_ylabel("Method 2 index, 10 s [mm]")
axs[1].set_xlabel("position [m]")
fig.tight_layout()

# %% [markdown]
# ## The vector environment
#
# `gym.make_vec(..., vectorization_mode="vector_entry_point")` steps all trucks in one
# `mujoco.batch` call per step. It equals a `SyncVectorEnv` of the single env on the
# same seeds (tested), only faster.

# %%
venv = gym.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
obs, infos = venv.reset(seed=0)
for _ in range(20):
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
print("payloads:", infos.get("payload", "(reset info only)"), "rewards:", np.round(rew, 3))
venv.close()

# %% [markdown]
# ## Baselines on frozen routes: the Pareto plot
#
# Every baseline behind one interface (`policy(obs, info, first) -> actions`). The
# oracle is a hand-written rule on the true road class ahead, not an upper bound (the
# clairvoyant bound is `truckroad_sim.env.bound`); the others read only the
# observation. The rule baselines are deterministic (one run per route); the random
# one is run per seed. Aero energy uses 0.25 % drag per 10 mm of lowering (a
# configurable assumption: no public figure exists).

# %%
routes = ("smooth", "rough") if QUICK else TEST_ROUTES
seeds = (0,) if QUICK else (0, 1, 2)
# v0 has no dock: the dock baselines need v1's dock horizon
skip = ("fixed_highest", "level_roughness_rule", *DOCK_BASELINES)
v0_baselines = tuple(b for b in BASELINES if b not in skip)
results = evaluate(v0_baselines, routes, seeds, nthread=2, max_episode_steps=STEPS)
rows = summarise(results)
print(format_table(rows))
fig = pareto_plot(rows)

# %% [markdown]
# ## Training an agent
#
# `examples/train_sb3.py` trains PPO through SB3's `make_vec_env` over the single env
# (SB3 does not consume Gymnasium vector envs) with `VecNormalize`;
# `examples/train_ride_height.py` trains on v1 and Preview-v1 over the batch VecEnv and
# saves agents that `truckroad env evaluate --version v1 --policy PATH` scores on the
# frozen v1 test routes next to the tuned baselines and the clairvoyant bound. Both need
# the optional extra `truckroad_sim[rl]` (SB3 and the CPU build of torch).

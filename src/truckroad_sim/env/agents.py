"""Trained ride-height agents: load a saved SB3 policy as a baseline-style policy.

A saved agent is a directory (or the ``.zip`` inside it) with

* ``model.zip``: the Stable-Baselines3 model (``PPO``, ``SAC`` or ``TD3``);
* ``vecnormalize.npz``: the observation normalisation it was trained with (mean,
  variance, clip, epsilon), stored as plain arrays so loading needs no pickle;
* ``agent.json``: the env arguments (``env_kwargs``), the algorithm, seed, steps and
  provenance.

:func:`load_agent` returns a callable ``policy(obs, info, first) -> actions`` that
:func:`truckroad_sim.env.evaluate.run_policy` drives like any baseline. Shipped agents
live in ``truckroad_sim/env/policies/<name>/`` (:func:`shipped_agents`). Needs the
``rl`` extra.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Agent", "load_agent", "norm_arrays", "save_agent", "shipped_agents"]

POLICY_DIR = Path(__file__).parent / "policies"
_ALGOS = ("PPO", "SAC", "TD3")


class Agent:
    """A trained SB3 policy behind the baselines' interface (deterministic actions)."""

    def __init__(self, model: Any, norm: dict[str, np.ndarray] | None, meta: dict[str, Any]):
        self.model, self.norm, self.meta = model, norm, meta
        self.name = str(meta.get("name", "agent"))
        self.env_kwargs: dict[str, Any] = dict(meta.get("env_kwargs", {}))

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """Observations as the policy saw them in training."""
        if self.norm is None:
            return obs
        n = self.norm
        z = (obs - n["mean"]) / np.sqrt(n["var"] + float(n["epsilon"]))
        return np.clip(z, -float(n["clip"]), float(n["clip"])).astype(np.float32)

    def __call__(self, obs: np.ndarray, info: Any, first: np.ndarray) -> np.ndarray:
        act, _ = self.model.predict(self.normalise(np.asarray(obs)), deterministic=True)
        return np.asarray(act)


def norm_arrays(venv_norm: Any) -> dict[str, np.ndarray]:
    """The observation normalisation of an SB3 ``VecNormalize`` as :class:`Agent` takes it."""
    rms = venv_norm.obs_rms
    return {
        "mean": rms.mean,
        "var": rms.var,
        "clip": np.array(venv_norm.clip_obs),
        "epsilon": np.array(venv_norm.epsilon),
    }


def save_agent(path: str | Path, model: Any, venv_norm: Any, meta: dict[str, Any]) -> Path:
    """Write ``model.zip``, ``vecnormalize.npz`` and ``agent.json`` into ``path``."""
    from truckroad_sim.io import atomic_path
    from truckroad_sim.provenance import provenance

    out = Path(path)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "model.zip") as tmp:
        model.save(str(tmp))  # the temporary keeps the .zip suffix: SB3 writes it as is
    if venv_norm is not None:
        with atomic_path(out / "vecnormalize.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, **norm_arrays(venv_norm))
    meta = {**meta, "provenance": provenance()}
    with atomic_path(out / "agent.json") as tmp:
        Path(tmp).write_text(json.dumps(meta, indent=1, default=str))
    return out


def load_agent(path: str | Path) -> Agent:
    """Load a saved agent directory (or its ``model.zip``); see the module docstring."""
    p = Path(path)
    if p.suffix == ".zip":
        p = p.parent
    if not p.is_dir() and (POLICY_DIR / str(path)).is_dir():
        p = POLICY_DIR / str(path)
    meta_file = p / "agent.json"
    if not meta_file.is_file():
        raise FileNotFoundError(
            f"{p}: not a saved agent (no agent.json); shipped agents: "
            f"{', '.join(shipped_agents()) or 'none'}"
        )
    meta = json.loads(meta_file.read_text())
    algo = meta.get("algo", "PPO")
    if algo not in _ALGOS:
        raise ValueError(f"{meta_file}: algo {algo!r} is not one of {', '.join(_ALGOS)}")
    import stable_baselines3

    model = getattr(stable_baselines3, algo).load(str(p / "model.zip"), device="cpu")
    norm = None
    if (p / "vecnormalize.npz").is_file():
        with np.load(p / "vecnormalize.npz") as z:
            norm = {k: z[k] for k in z.files}
    meta.setdefault("name", p.name)
    return Agent(model, norm, meta)


def shipped_agents() -> list[str]:
    """Names of the agents shipped in ``truckroad_sim/env/policies``."""
    if not POLICY_DIR.is_dir():
        return []
    return sorted(d.name for d in POLICY_DIR.iterdir() if (d / "agent.json").is_file())

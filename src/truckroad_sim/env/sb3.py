"""Stable-Baselines3 ``VecEnv`` over the ``mujoco.batch`` vector env (many trucks in C).

SB3 does not take a Gymnasium ``VectorEnv``, and it resets a finished sub-env in the same
step (its ``terminal_observation`` goes into the info), while
:class:`~truckroad_sim.env.vector.RideHeightVectorEnv` autoresets on the next step. This
adapter converts: when a truck finishes, it is reset at once and the step returns its
first observation. With the same seeds it reproduces SB3's ``DummyVecEnv`` over the
single env step for step, while stepping all trucks in one ``mujoco.batch`` call.

Needs the ``rl`` extra (``pip install "truckroad_sim[rl]"``).

Examples
--------
>>> from stable_baselines3 import PPO  # doctest: +SKIP
>>> from truckroad_sim.env.sb3 import RideHeightSB3VecEnv  # doctest: +SKIP
>>> venv = RideHeightSB3VecEnv(16, seed=0)  # doctest: +SKIP
>>> PPO("MlpPolicy", venv).learn(100_000)  # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from truckroad_sim.env.vector import RideHeightVectorEnv

__all__ = ["RideHeightSB3VecEnv"]


class RideHeightSB3VecEnv(VecEnv):
    """``num_envs`` ride-height envs as one SB3 ``VecEnv``.

    Parameters
    ----------
    num_envs : int
        Number of trucks.
    seed : int, optional
        Seed of the first reset; sub-env ``i`` gets ``seed + i`` (as SB3's ``make_vec_env``).
        Later seeds and options: :meth:`seed`, :meth:`set_options` (next reset only).
        Finished episodes carry ``info["episode"]`` (``r``, ``l``, ``t``) as SB3's
        ``Monitor`` gives them, so ``VecMonitor`` is not needed.
    nthread : int
        Threads of the MuJoCo batch (0: all CPUs).
    **kwargs
        :class:`~truckroad_sim.env.RideHeightEnv` arguments.
    """

    def __init__(
        self, num_envs: int, seed: int | None = None, nthread: int = 0, **kwargs: Any
    ) -> None:
        self.venv = RideHeightVectorEnv(num_envs, nthread=nthread, **kwargs)
        super().__init__(
            num_envs, self.venv.single_observation_space, self.venv.single_action_space
        )
        if seed is not None:
            self.seed(seed)
        self._actions: np.ndarray | None = None
        self._ep_return = np.zeros(num_envs)
        self._ep_len = np.zeros(num_envs, dtype=np.int64)
        self._t0 = time.perf_counter()

    def reset(self) -> np.ndarray:
        """Reset every truck with the seeds of :meth:`seed` and options of
        :meth:`set_options` (both apply to this reset only, as in SB3's DummyVecEnv)."""
        seeds = list(self._seeds)
        opts = [dict(o) if o else {} for o in self._options]
        if any(opts):
            if len({repr(sorted(o.items())) for o in opts}) == 1:
                options: dict[str, Any] | None = opts[0]
            elif all(set(o) <= {"route"} for o in opts) and all(opts):
                options = {"routes": [o["route"] for o in opts]}
            else:
                raise ValueError(
                    "set_options: per-env options may differ only in 'route' (and then every "
                    "env needs one)"
                )
        else:
            options = None
        obs, infos = self.venv.reset(seed=seeds, options=options)
        self._reset_seeds()
        self._reset_options()
        self.reset_infos = self._split(infos)
        self._ep_return[:] = 0.0
        self._ep_len[:] = 0
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        obs, rewards, terminated, truncated, infos = self.venv.step(self._actions)
        per_env = self._split(infos)
        dones = terminated | truncated
        self._ep_return += rewards
        self._ep_len += 1
        for i in np.flatnonzero(dones):
            per_env[i]["terminal_observation"] = obs[i].copy()
            per_env[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            # as SB3's Monitor wrapper: return, length, wall time since construction
            per_env[i]["episode"] = {
                "r": float(self._ep_return[i]),
                "l": int(self._ep_len[i]),
                "t": round(time.perf_counter() - self._t0, 6),
            }
            self._ep_return[i], self._ep_len[i] = 0.0, 0
            # SB3 resets in the same step: do the vector env's next-step autoreset now
            self.reset_infos[i] = self.venv._reset_one(int(i), None)
            self.venv._autoreset[i] = False
            obs[i] = self.venv.core.observe(np.array([i]), self.venv.config.obs_mode)[0]
        return obs, rewards.astype(np.float32), dones, per_env

    def _split(self, infos: dict[str, Any]) -> list[dict[str, Any]]:
        """Gymnasium's dict of arrays (with ``_key`` masks) as one dict per sub-env."""
        out: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for key, values in infos.items():
            if key.startswith("_"):
                continue
            mask = infos.get(f"_{key}", np.ones(self.num_envs, dtype=bool))
            for i in np.flatnonzero(mask):
                v = values[i]
                out[i][key] = v.item() if isinstance(v, np.generic) else v
        return out

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.venv, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.venv, attr_name, value)

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One RGB frame (height, width, 3) per truck with ``render_mode="rgb_array"``, so
        ``render()`` and SB3's ``VecVideoRecorder`` tile them; ``None`` per truck without."""
        frames = self.venv.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    #: Methods of the single env that :meth:`env_method` answers per truck: the trucks
    #: share one batch, so there are no sub-env objects to call anything else on.
    ENV_METHODS = ("render",)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        """Per-truck results of ``method_name`` (only :attr:`ENV_METHODS`)."""
        if method_name == "render" and not args and not kw:
            frames = self.get_images()
            return [frames[i] for i in self._indices(indices)]
        raise NotImplementedError(
            f"env_method({method_name!r}): the trucks share one mujoco.batch, so there is no "
            f"sub-env object per truck; supported: {', '.join(self.ENV_METHODS)} (without "
            "arguments). Call the vector env's own methods on .venv"
        )

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices: Any) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else list(indices)

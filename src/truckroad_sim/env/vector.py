"""``RideHeightVectorEnv``: many trucks stepped together in C by ``mujoco.batch``.

Equal to ``SyncVectorEnv([RideHeightEnv(**kw)] * n)`` on the same seeds (seed, seed+1,
...), observation for observation, reward for reward and info for info, with
``autoreset_mode = NEXT_STEP`` (Gymnasium's default): the step after an episode ended
resets that sub-env and returns its first observation with reward 0.

SB3 does not take a Gymnasium ``VectorEnv``: train on
:class:`~truckroad_sim.env.sb3.RideHeightSB3VecEnv` (this class behind SB3's ``VecEnv``
interface, equal to ``make_vec_env`` over the single env) or on ``make_vec_env`` itself
(see ``examples/train_sb3.py``).
"""

from __future__ import annotations

import numbers
from typing import Any, ClassVar

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from truckroad_sim.env.core import TruckCore
from truckroad_sim.env.ride_height import (
    EnvConfig,
    EnvLogic,
    RideHeightEnv,
    reset_info,
    step_info_arrays,
)

__all__ = ["RideHeightVectorEnv"]


class RideHeightVectorEnv(VectorEnv):
    """``num_envs`` ride-height environments in one ``mujoco.batch.Batch``.

    Parameters
    ----------
    num_envs : int
        Number of trucks.
    render_mode : str, optional
        ``"rgb_array"``: :meth:`render` returns one frame per sub-env.
    nthread : int
        Threads of the MuJoCo batch (0: all CPUs).
    autoreset : bool
        True (Gymnasium's ``NEXT_STEP`` autoreset). False, for evaluation: a sub-env
        whose episode ended is neither reset nor stepped again (no physics, reward 0,
        its observation repeated, its info entries masked out, ``terminated`` and
        ``truncated`` False) until the next :meth:`reset`; :attr:`finished` says which.
    **kwargs
        Arguments of :class:`~truckroad_sim.env.RideHeightEnv` (``EnvConfig`` fields).
        ``reset(options={"routes": [...]})`` gives each sub-env its own route (an
        extension used by the evaluation); ``options={"route": name}`` applies to all.
    """

    metadata: ClassVar[dict[str, Any]] = {
        "autoreset_mode": AutoresetMode.NEXT_STEP,
        "render_modes": ["rgb_array"],
        "render_fps": RideHeightEnv.metadata["render_fps"],
    }

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        nthread: int = 0,
        autoreset: bool = True,
        **kwargs: Any,
    ) -> None:
        self.num_envs = int(num_envs)
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs!r}")
        self.autoreset = bool(autoreset)
        self.finished = np.zeros(self.num_envs, dtype=bool)
        self.render_mode = render_mode
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.core = TruckCore(self.num_envs, self.config.core(), nthread=nthread)
        self._logic = EnvLogic(self.config, self.core)
        self.single_observation_space = self._logic.observation_space
        self.single_action_space = self._logic.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.feature_names = self._logic.feature_names
        self.level_values = self._logic.level_values
        self.level_span = self._logic.span  # [m], what the continuous action's -1..1 spans
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._index = np.full(self.num_envs, self._logic.normal_index)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._renderer: Any = None
        self.routes: list[Any] = [None] * self.num_envs

    def _reset_one(self, i: int, options: dict[str, Any] | None) -> dict[str, Any]:
        route = self._logic.route(self._rngs[i], options)
        self.routes[i] = route
        self._index[i] = self._logic.normal_index
        self.core.reset_truck(
            i, route, float(self.level_values[self._logic.normal_index]), self._rngs[i]
        )
        return reset_info(route, self.core.periods)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, numbers.Integral) and not isinstance(seed, (bool, np.bool_)):
            # numpy ints too (a seed drawn with numpy); sub-env i gets seed + i
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [
                int(x) if isinstance(x, numbers.Integral) and not isinstance(x, bool) else x
                for x in seed
            ]
            if len(seeds) != self.num_envs:
                raise ValueError(f"need {self.num_envs} seeds, got {len(seeds)}")
        per_env = None
        if options and "routes" in options:
            per_env = list(options["routes"])
            if len(per_env) != self.num_envs:
                raise ValueError(f"options['routes'] needs {self.num_envs} entries")
        infos: dict[str, Any] = {}
        for i, s in enumerate(seeds):
            # As gymnasium.Env.reset: reseed when given a seed or never seeded.
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
            opt = {"route": per_env[i]} if per_env is not None else options
            infos = self._add_info(infos, self._reset_one(i, opt), i)
        self._autoreset[:] = False
        self.finished[:] = False
        ids = np.arange(self.num_envs)
        return self.core.observe(ids, self.config.obs_mode), infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        n, core = self.num_envs, self.core
        if any(r is None for r in self._rngs):
            raise RuntimeError("call reset() before step()")
        actions = self._logic.actions(actions, n)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        per_env: list[dict[str, Any]] = [{} for _ in range(n)]
        if self.autoreset:
            reset_ids = np.flatnonzero(self._autoreset)
            step_ids = np.flatnonzero(~self._autoreset)
        else:
            reset_ids = np.zeros(0, dtype=np.int64)
            step_ids = np.flatnonzero(~self.finished)
        for i in reset_ids:
            per_env[i] = self._reset_one(int(i), None)
        if step_ids.size:
            tgt, idx = self._logic.targets(actions[step_ids], self._index[step_ids], step_ids)
            changed = np.abs(tgt - core.target[step_ids]) > 5e-4
            self._index[step_ids] = idx
            core.since_change[step_ids] = np.where(changed, 0.0, core.since_change[step_ids])
            out = core.step(tgt, step_ids)
            total, terms = self._logic.reward(out, changed)
            rewards[step_ids] = total
            truncated[step_ids] = self._logic.truncated(out, step_ids)
        infos: dict[str, Any] = {}
        if step_ids.size:
            # What _add_info would build from the per-env dicts, one array per key.
            for key, val in step_info_arrays(out, terms, tgt, changed).items():
                arr = np.zeros(n, dtype=val.dtype)
                arr[step_ids] = val
                mask = np.zeros(n, dtype=bool)
                mask[step_ids] = True
                infos[key], infos[f"_{key}"] = arr, mask
        for i in reset_ids:
            infos = self._add_info(infos, per_env[i], int(i))
        self._autoreset = terminated | truncated
        self.finished |= terminated | truncated
        obs = core.observe(np.arange(n), self.config.obs_mode)
        return obs, rewards, terminated, truncated, infos

    def render(self) -> tuple[np.ndarray, ...] | None:
        if self.render_mode != "rgb_array":
            return None
        from truckroad_sim.env.render import FrameRenderer, render_frame

        if self._renderer is None:
            self._renderer = FrameRenderer(self.config.width, self.config.height)
        return tuple(render_frame(self._renderer, self.core, i) for i in range(self.num_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

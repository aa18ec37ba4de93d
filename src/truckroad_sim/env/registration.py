"""Register the ride-height environments with Gymnasium, without importing them eagerly.

``TruckRoad/RideHeight-v0`` (the original task), ``TruckRoad/RideHeight-v1`` (routes
that hide the answer, costs in units) and ``TruckRoad/RideHeightPreview-v1`` (v1 with a
noisy, range-limited preview of the road ahead).


``import truckroad_sim`` must stay cheap (no Gymnasium, no MuJoCo), yet
``gymnasium.make("TruckRoad/RideHeight-v0")`` must work after it. So the package calls
:func:`register_envs` at once if Gymnasium is already imported, and otherwise
:func:`install_registration_hook` puts a tiny finder on ``sys.meta_path`` that
registers the env right after Gymnasium's own import has finished. This module imports
only the standard library at import time.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import Any

__all__ = [
    "ENV_ID",
    "ENV_IDS",
    "VECTOR_ENTRY_POINT",
    "install_registration_hook",
    "register_envs",
]

ENV_ID = "TruckRoad/RideHeight-v0"
#: Preview defaults of RideHeightPreview-v1: 20 points over 30 m (1.5 m spacing; about
#: 1.3 s at 85 km/h), 3 mm noise, 10 % dropouts.
PREVIEW_KWARGS = {"preview_range": 30.0, "preview_points": 20}
#: Every registered id and its fixed keyword arguments.
ENV_IDS: dict[str, dict[str, Any]] = {
    ENV_ID: {},
    "TruckRoad/RideHeight-v1": {"version": "v1"},
    "TruckRoad/RideHeightPreview-v1": {"version": "v1", **PREVIEW_KWARGS},
}
ENTRY_POINT = "truckroad_sim.env.ride_height:RideHeightEnv"
VECTOR_ENTRY_POINT = "truckroad_sim.env.vector:RideHeightVectorEnv"


def register_envs() -> None:
    """Register the environments with Gymnasium (idempotent)."""
    import gymnasium

    for env_id, kwargs in ENV_IDS.items():
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            # The env truncates itself at the route end; no TimeLimit on top.
            max_episode_steps=None,
            disable_env_checker=False,
            kwargs=dict(kwargs),
        )


class _Loader(importlib.abc.Loader):
    """Wraps Gymnasium's loader: run it, then register."""

    def __init__(self, wrapped: importlib.abc.Loader) -> None:
        self._wrapped = wrapped

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._wrapped.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._wrapped.exec_module(module)
        register_envs()


class _GymnasiumHook(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps the loader of the top-level ``gymnasium`` package."""

    def find_spec(
        self, fullname: str, path: Sequence[str] | None, target: ModuleType | None = None
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        # Let the other finders locate it (this one is skipped while searching).
        for finder in sys.meta_path:
            if finder is self or not hasattr(finder, "find_spec"):
                continue
            spec = finder.find_spec(fullname, path, target)
            if spec is not None:
                if spec.loader is not None:
                    spec.loader = _Loader(spec.loader)
                _remove_hook()
                return spec
        return None


def _remove_hook() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _GymnasiumHook)]


def install_registration_hook() -> None:
    """Register now if Gymnasium is imported, else as soon as it is (one-shot hook)."""
    if "gymnasium" in sys.modules:
        register_envs()
        return
    if not any(isinstance(f, _GymnasiumHook) for f in sys.meta_path):
        sys.meta_path.insert(0, _GymnasiumHook())

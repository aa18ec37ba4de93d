"""Gymnasium ride-height environment ``TruckRoad/RideHeight-v0``, its vector form,
baselines and evaluation.

Importing this subpackage is cheap (no Gymnasium, no MuJoCo): the public names are
loaded on first access, so ``truckroad_sim.env.registration`` can be imported by the
package's ``__init__`` without pulling in any engine.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "RideHeightEnv": "truckroad_sim.env.ride_height",
    "EnvConfig": "truckroad_sim.env.ride_height",
    "DEFAULT_LEVELS": "truckroad_sim.env.ride_height",
    "DEFAULT_WEIGHTS": "truckroad_sim.env.ride_height",
    "RideHeightVectorEnv": "truckroad_sim.env.vector",
    "RideHeightSB3VecEnv": "truckroad_sim.env.sb3",
    "FROZEN_ROUTES": "truckroad_sim.env.routes",
    "RouteSpec": "truckroad_sim.env.routes",
    "sample_route": "truckroad_sim.env.routes",
    "BASELINES": "truckroad_sim.env.baselines",
    "make_baseline": "truckroad_sim.env.baselines",
    "evaluate": "truckroad_sim.env.evaluate",
    "ENV_ID": "truckroad_sim.env.registration",
    "register_envs": "truckroad_sim.env.registration",
    "install_registration_hook": "truckroad_sim.env.registration",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'truckroad_sim.env' has no attribute {name!r}")
    return getattr(importlib.import_module(mod), name)

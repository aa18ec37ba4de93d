"""Scenarios: TOML files that compose the configuration dataclasses of every stage.

A scenario names a study case. For now it holds the road (later stages add the
vehicle, speed, sensor chain and estimator tables). Files map strictly onto
:class:`Scenario`: an unknown key or a bad value is a :class:`~truckroad_sim.config.ConfigError`
naming the file, the key, the value and what is allowed.

Example (``scenarios/country_route.toml``)::

    name = "country_route"
    seed = 2009

    [road]
    dx = 0.05

    [[road.segments]]
    length = 1500.0
    iso_class = "A"
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from truckroad_sim.config import ConfigError, from_dict, load_toml
from truckroad_sim.resources import scenario_path
from truckroad_sim.road.spec import RoadSpec

__all__ = ["DriveScenario", "Scenario", "VehicleScenario", "load_scenario"]


@dataclass(frozen=True)
class VehicleScenario:
    """Which truck drives (the parameters live in :mod:`truckroad_sim.vehicle`).

    Parameters
    ----------
    preset : {"thesis", "unladen", "laden_40t"}
        Vehicle parameter preset.
    charge_scale : float
        Initial bellows charge relative to the static charge for the load (1 = levelled).
    """

    preset: Literal["thesis", "unladen", "laden_40t"] = "thesis"
    charge_scale: float = 1.0

    def __post_init__(self) -> None:
        if not 0.3 <= self.charge_scale <= 2.0:
            raise ValueError(f"charge_scale {self.charge_scale!r} is outside 0.3..2.0")


@dataclass(frozen=True)
class DriveScenario:
    """How the truck is driven over the road.

    Parameters
    ----------
    speed : float
        Constant speed [m/s] (ignored when ``speed_profile`` is given).
    speed_profile : tuple of (float, float)
        Piecewise-linear speed profile as ``(time [s], speed [m/s])`` pairs.
    duration : float, optional
        Simulated time [s]; default: until the rear axle reaches the road's end.
    level : str
        Commanded level: ``"normal"``, ``"NL2"``, ``"NL3"`` or ``"<n> mm"``.
    integrator : {"implicitfast", "RK4"}
        Physics integrator (RK4 with ``timestep = 0.002`` is the reference mode).
    timestep : float, optional
        Physics time step [s]; default the model's 1 ms.
    record_every : int
        Keep every k-th physics step in the Drive.
    """

    speed: float = 22.0
    speed_profile: tuple[tuple[float, float], ...] = ()
    duration: float | None = None
    level: str = "normal"
    integrator: Literal["implicitfast", "RK4"] = "implicitfast"
    timestep: float | None = None
    record_every: int = 1

    def __post_init__(self) -> None:
        if not (self.speed > 0 and math.isfinite(self.speed)) and not self.speed_profile:
            raise ValueError(f"speed must be a positive number of m/s, got {self.speed!r}")
        if self.speed_profile:
            t = [p[0] for p in self.speed_profile]
            v = [p[1] for p in self.speed_profile]
            if any(b <= a for a, b in itertools.pairwise(t)) or min(v) < 0:
                raise ValueError(
                    "speed_profile must be (time [s], speed [m/s]) pairs with increasing times "
                    f"and speeds >= 0, got {self.speed_profile!r}"
                )
            if self.duration is None:
                raise ValueError("a speed_profile needs a duration [s]")
        if self.duration is not None and not self.duration > 0:
            raise ValueError(f"duration must be positive seconds, got {self.duration!r}")
        if self.timestep is not None and not 1e-4 <= self.timestep <= 5e-3:
            raise ValueError(f"timestep {self.timestep!r} s is outside 0.1..5 ms")
        if self.record_every < 1:
            raise ValueError(f"record_every must be >= 1, got {self.record_every!r}")


@dataclass(frozen=True)
class Scenario:
    """One study case.

    Parameters
    ----------
    name : str
        Short identifier (used in output names).
    road : RoadSpec
        The road to generate.
    vehicle : VehicleScenario
        The truck and its load.
    drive : DriveScenario
        Speed, level command and integrator.
    seed : int
        Root seed of the case; every random stage draws from one Generator made from it.
    description : str
        Free text.
    """

    name: str
    road: RoadSpec
    vehicle: VehicleScenario = field(default_factory=VehicleScenario)
    drive: DriveScenario = field(default_factory=DriveScenario)
    seed: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not all(ch.isalnum() or ch in "_-." for ch in self.name):
            raise ValueError(
                f"name {self.name!r} must be non-empty letters, digits, '_', '-' or '.'"
            )
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario file, or a bundled scenario by name.

    Raises
    ------
    FileNotFoundError
        If no such file or bundled scenario exists (the message lists the bundled ones).
    ConfigError
        If the file is not valid TOML or does not map onto :class:`Scenario`.
    """
    path = scenario_path(name_or_path)
    data = load_toml(path)
    if "road" in data and isinstance(data["road"], dict) and "segments" not in data["road"]:
        raise ConfigError(
            f"{path}: key 'road.segments': missing; add at least one [[road.segments]] table "
            "with length and iso_class (or gd_n0)"
        )
    return from_dict(Scenario, data, source=str(path))

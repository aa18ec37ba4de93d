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

from dataclasses import dataclass
from pathlib import Path

from truckroad_sim.config import ConfigError, from_dict, load_toml
from truckroad_sim.resources import scenario_path
from truckroad_sim.road.spec import RoadSpec

__all__ = ["Scenario", "load_scenario"]


@dataclass(frozen=True)
class Scenario:
    """One study case.

    Parameters
    ----------
    name : str
        Short identifier (used in output names).
    road : RoadSpec
        The road to generate.
    seed : int
        Root seed of the case; every random stage draws from one Generator made from it.
    description : str
        Free text.
    """

    name: str
    road: RoadSpec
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

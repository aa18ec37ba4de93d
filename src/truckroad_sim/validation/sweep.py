"""Sweep files: a base scenario, a grid of overrides and seeds, expanded into cases.

A sweep file (TOML)::

    name = "speed_and_class"
    scenario = "iso_c_1km"          # bundled name, or a path relative to this file
    seeds = 3                        # seed indices 0, 1, 2 (or a list of indices)
    seed = 2009                      # root seed of the sweep

    [grid]                           # crossed: every combination
    "road.segments.0.iso_class" = ["A", "B", "C", "D"]
    "drive.speed" = [12.0, 20.0, 28.0]

    [zip]                            # zipped: equal-length lists varied together
    "sensors.level_chain" = ["analog", "thesis_observed"]
    "sensors.ecu_cutoff" = [0.0, 0.2]

Keys are dotted paths into :class:`~truckroad_sim.scenario.Scenario` (list items by
index). Every case is rebuilt through the strict mapper, so a bad key or value is an
error naming the sweep file, the key, the value and what is allowed.

Seeds: case ``k`` of every grid point draws from ``SeedSequence([seed, k])``, so all grid
points of one seed index drive the same road realisation (common random numbers: the
differences between grid points are the parameters', not the roads').
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.config import ConfigError, from_dict, load_toml, to_dict
from truckroad_sim.resources import scenario_path
from truckroad_sim.scenario import Scenario

__all__ = ["Case", "Sweep", "load_sweep"]


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    case_id : str
        Stable identifier (hash of the sweep name, overrides and seed index).
    index : int
        Position in the expanded sweep.
    seed_index : int
        Which seed of the sweep.
    seed : int
        The case's seed (from the sweep's root seed and ``seed_index``).
    overrides : dict
        Dotted-path overrides of this grid point.
    scenario : Scenario
        The full scenario of the case.
    sweep : str
        Sweep name.
    """

    case_id: str
    index: int
    seed_index: int
    seed: int
    overrides: dict[str, Any]
    scenario: Scenario
    sweep: str


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file (see the module docstring)."""

    name: str
    base: Scenario
    grid: dict[str, list[Any]]
    zipped: dict[str, list[Any]]
    seed_indices: tuple[int, ...]
    seed: int
    source: str = ""
    description: str = ""
    claims: tuple[str, ...] = ()

    @property
    def n_cases(self) -> int:
        """Number of cases."""
        n = math.prod(len(v) for v in self.grid.values()) if self.grid else 1
        if self.zipped:
            n *= len(next(iter(self.zipped.values())))
        return n * len(self.seed_indices)

    def points(self) -> list[dict[str, Any]]:
        """The grid points (override dicts), zipped axis crossed with the grid."""
        keys = list(self.grid)
        crossed = [
            dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(self.grid[k] for k in keys))
        ]
        if not self.zipped:
            return crossed
        zkeys = list(self.zipped)
        rows = [
            dict(zip(zkeys, vals, strict=True))
            for vals in zip(*(self.zipped[k] for k in zkeys), strict=True)
        ]
        return [a | b for a in crossed for b in rows]

    def cases(self) -> list[Case]:
        """Expand into cases (validated); deterministic order and ids."""
        out = []
        base = to_dict(self.base)
        for point in self.points():
            scenario = _apply(base, point, self.source)
            for k in self.seed_indices:
                seed = int(np.random.SeedSequence([self.seed, k]).generate_state(1, np.uint32)[0])
                key = json.dumps([self.name, point, k], sort_keys=True, default=str)
                cid = hashlib.sha1(key.encode()).hexdigest()[:12]
                out.append(Case(cid, len(out), k, seed, point, scenario, self.name))
        return out


def _set_path(data: Any, path: str, value: Any, source: str) -> None:
    parts = path.split(".")
    node = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        where = ".".join(parts[: i + 1])
        if isinstance(node, list):
            if not part.isdigit() or int(part) >= len(node):
                raise ConfigError(
                    f"{source}: key '{path}': '{where}' indexes a list of {len(node)} items; "
                    f"use 0..{len(node) - 1}"
                )
            if last:
                node[int(part)] = value
            else:
                node = node[int(part)]
        elif isinstance(node, dict):
            if last:
                node[part] = value
            else:
                if part not in node:
                    node[part] = {}
                node = node[part]
        else:
            raise ConfigError(f"{source}: key '{path}': '{where}' is not a table or a list")


def _apply(base: dict[str, Any], point: dict[str, Any], source: str) -> Scenario:
    data = copy.deepcopy(base)
    for key, value in point.items():
        _set_path(data, key, value, source)
    label = ", ".join(f"{k}={v!r}" for k, v in point.items())
    try:
        return from_dict(Scenario, data, source=f"{source} (grid point {label})")
    except ConfigError:
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source} (grid point {label}): {exc}") from exc


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file (every case is expanded and checked).

    Raises
    ------
    ConfigError
        Naming the file, the key, the value and what is allowed.
    FileNotFoundError
        If the file or its base scenario does not exist.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such sweep file")
    data = load_toml(p)
    allowed = {"name", "scenario", "seeds", "seed", "grid", "zip", "description", "claims"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"{p}: key '{unknown[0]}': unknown key; allowed: {', '.join(sorted(allowed))}"
        )
    for key in ("name", "scenario"):
        if not isinstance(data.get(key), str) or not data[key]:
            raise ConfigError(f"{p}: key '{key}': missing or not a string")
    base_ref = data["scenario"]
    local = p.parent / base_ref
    from truckroad_sim.scenario import load_scenario

    base = load_scenario(local if local.is_file() else scenario_path(base_ref))
    seeds = data.get("seeds", 1)
    if isinstance(seeds, bool) or not (
        (isinstance(seeds, int) and seeds > 0) or isinstance(seeds, list)
    ):
        raise ConfigError(
            f"{p}: key 'seeds': value {seeds!r}: give a count (> 0) or a list of indices"
        )
    indices = tuple(range(seeds)) if isinstance(seeds, int) else tuple(seeds)
    if not all(isinstance(i, int) and i >= 0 for i in indices) or len(set(indices)) != len(indices):
        raise ConfigError(
            f"{p}: key 'seeds': indices must be distinct integers >= 0, got {seeds!r}"
        )
    seed = data.get("seed", base.seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{p}: key 'seed': value {seed!r} must be an integer >= 0")
    grid, zipped = data.get("grid", {}), data.get("zip", {})
    for table, name in ((grid, "grid"), (zipped, "zip")):
        if not isinstance(table, dict):
            raise ConfigError(f"{p}: key '{name}': must be a table of lists")
        for k, v in table.items():
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{p}: key '{name}.{k}': value {v!r} must be a non-empty list")
    if zipped and len({len(v) for v in zipped.values()}) != 1:
        lengths = {k: len(v) for k, v in zipped.items()}
        raise ConfigError(f"{p}: key 'zip': lists must have equal lengths, got {lengths}")
    overlap = set(grid) & set(zipped)
    if overlap:
        raise ConfigError(f"{p}: key '{sorted(overlap)[0]}' is in both [grid] and [zip]")
    claims = data.get("claims", [])
    known = {f"T{i}" for i in range(1, 9)}
    if not isinstance(claims, list) or not set(claims) <= known:
        raise ConfigError(f"{p}: key 'claims': value {claims!r}: use a list of T1..T8")
    sweep = Sweep(
        data["name"],
        base,
        dict(grid),
        dict(zipped),
        indices,
        seed,
        str(p),
        data.get("description", ""),
        tuple(claims),
    )
    sweep.cases()  # validate every grid point now, before anything runs
    return sweep

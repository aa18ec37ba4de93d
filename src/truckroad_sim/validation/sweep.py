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

Case identity: a case's id is a hash of everything that determines its result (the
resolved scenario, the grid point, the seed index and seed, the installed versions of
the stack and, in a git checkout, the code's commit and uncommitted changes; see
:func:`code_version`), so a resumed sweep can tell a finished case of *this* study from
one of an earlier version of it.

Paths: the base scenario of a study resolves only inside the study file's folder or the
bundled scenarios (a reference that is absolute or climbs out with ``..`` is refused;
give such a base explicitly with ``base_scenario=``, ``--scenario`` on the command line).
Study names are plain names (they name the output folder).

Size guards: the number of seeds and cases and each case's memory (road samples and
recorded drive samples) are checked against :class:`SizeLimits` before anything is
expanded or allocated.
"""

from __future__ import annotations

import copy
import functools
import hashlib
import itertools
import json
import math
import os
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.config import ConfigError, from_dict, load_toml, to_dict
from truckroad_sim.limits import MEMORY_ENV, drive_bytes, format_bytes, max_memory_bytes, road_bytes
from truckroad_sim.provenance import versions
from truckroad_sim.resources import scenarios_dir
from truckroad_sim.scenario import Scenario, name_problem

__all__ = [
    "Case",
    "SizeLimits",
    "Sweep",
    "analysed_minimum",
    "case_memory",
    "code_version",
    "expected_work",
    "identity",
    "load_sweep",
]


@dataclass(frozen=True)
class SizeLimits:
    """Size guards of a sweep, checked before anything is expanded or allocated.

    Parameters
    ----------
    max_cases : int
        Most cases (grid points x seeds) a sweep may have; each writes a result file.
        Environment: ``TRUCKROAD_MAX_CASES``.
    max_memory : int, optional
        Memory limit [bytes]: one case must fit in it, and so must the cases the local
        workers run at once. Default: the package's limit,
        :func:`truckroad_sim.limits.max_memory_bytes` (``TRUCKROAD_MAX_MEMORY_GB`` or
        half the machine's memory).
    """

    max_cases: int = 100_000
    max_memory: int | None = None

    @property
    def memory(self) -> int:
        """The memory limit in effect [bytes]."""
        return self.max_memory if self.max_memory is not None else max_memory_bytes()

    @classmethod
    def from_env(cls, max_cases: int | None = None, max_memory: int | None = None) -> SizeLimits:
        """The given limits, else ``TRUCKROAD_MAX_CASES`` and the package's memory limit."""
        if max_cases is None:
            raw = os.environ.get("TRUCKROAD_MAX_CASES", "").strip()
            if raw:
                if not raw.isdigit() or int(raw) < 1:
                    raise ConfigError(
                        f"environment variable TRUCKROAD_MAX_CASES={raw!r}: give a whole "
                        "number of cases >= 1"
                    )
                max_cases = int(raw)
        limits = cls(100_000 if max_cases is None else max_cases, max_memory)
        if limits.max_cases < 1:
            raise ConfigError(f"--max-cases {limits.max_cases}: give a whole number of cases >= 1")
        if limits.memory < 1:
            raise ConfigError(f"--max-memory {limits.memory} bytes: give a positive size in GB")
        return limits


#: Level samples the estimator needs in its window (see ``case.estimator_input``).
MIN_LEVEL_SAMPLES = 8


def analysed_minimum(scenario: Scenario) -> tuple[float, str]:
    """The shortest analysed distance a case of ``scenario`` can evaluate [m], and why.

    Two things bound it from below: the ground truth classifies the driven road with
    Welch segments of half the record, which resolve the finest band of the estimator's
    fit range only when a segment spans at least one PSD line of that band's width; and
    the estimator needs :data:`MIN_LEVEL_SAMPLES` level samples at the chain's output
    rate and the highest speed. The window starts and ends on level samples, so each end
    can lose one sample spacing of road.

    Returns
    -------
    distance : float
        Metres the rear axle must drive after ``estimator.skip`` [m].
    why : str
        The binding reason, for the message.
    """
    from truckroad_sim.estimator import Method1Config
    from truckroad_sim.road.iso8608 import frequency_bands
    from truckroad_sim.validation.case import level_chain

    e, s, d = scenario.estimator, scenario.sensors, scenario.drive
    cfg = Method1Config.iso() if e.procedure == "iso" else Method1Config.thesis()
    bands = frequency_bands(1 if cfg.fit_bands == "octave" else 3, *cfg.fit_range)
    width = float(bands.upper[-1] - bands.lower[-1])
    # two segments of 1 / width (one line in the band) plus a sample of rounding each
    band_need = 2.0 / width + 2.0 * scenario.road.dx
    fs = s.decimate_to if s.level_chain == "decimated" else level_chain(s).output_rate
    v_max = max([d.speed] if not d.speed_profile else [v for _, v in d.speed_profile])
    spacing = v_max / fs  # road between level samples [m]
    reasons = [
        (
            band_need,
            f"the {e.procedure} fit's finest band (centre {bands.centres[-1]:.3g} cycles/m) "
            f"needs {band_need:.3g} m of record for the ground truth's Welch segments",
        ),
        (
            MIN_LEVEL_SAMPLES * spacing,
            f"the estimator needs {MIN_LEVEL_SAMPLES} level samples, "
            f"{MIN_LEVEL_SAMPLES * spacing:.3g} m at {v_max:g} m/s and {fs:g} Hz",
        ),
    ]
    need, why = max(reasons)
    return need + 2.0 * spacing, (
        f"{why}, plus {2.0 * spacing:.3g} m for the window's ends on the level samples"
    )


def case_memory(scenario: Scenario) -> tuple[int, int, int]:
    """Estimated peak memory of one case: (road samples, drive records, bytes).

    The road has ``length / dx`` samples; the drive lasts ``duration`` (default: the
    road's length at the speed, an upper bound) at the physics step and records every
    ``record_every``-th step. Bytes from the package's measured per-sample costs
    (:func:`truckroad_sim.limits.road_bytes`, :func:`truckroad_sim.limits.drive_bytes`).
    """
    road = scenario.road
    length = float(sum(seg.length for seg in road.segments))
    n_road = int(length / road.dx) + 1
    d = scenario.drive
    if d.duration is not None:
        duration = float(d.duration)
    else:
        duration = length / d.speed if d.speed > 0 else float("inf")
    steps = duration / scenario.step
    n_steps = int(steps) if math.isfinite(steps) else 2**62
    n_records = -(-n_steps // d.record_every)
    from truckroad_sim.sim.run import record_columns
    from truckroad_sim.validation.case import vehicle_params

    cols = record_columns(vehicle_params(scenario))  # a semitrailer records more
    return (
        n_road,
        n_records,
        road_bytes(n_road) + drive_bytes(n_steps, d.record_every, record_columns=cols),
    )


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """The package version and, in a git checkout, the commit and uncommitted changes.

    ``"<version>"`` for an installed package; ``"<version> git <describe>"`` in a
    checkout, with a hash of the uncommitted diff of the package folder when it is
    dirty (so editing the code between two runs changes the cases' identity).
    """
    from truckroad_sim import __version__

    pkg = Path(__file__).resolve().parents[1]
    out = __version__

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(pkg), *args], capture_output=True, text=True, check=True, timeout=20
        ).stdout.strip()

    try:
        # Tracked here? (a venv inside some other checkout must not lend its commit.)
        git("ls-files", "--error-unmatch", "__init__.py")
        describe = git("describe", "--always", "--dirty", "--abbrev=12")
        if describe.endswith("-dirty"):
            diff = git("diff", "HEAD", "--", ".")
            describe += "-" + hashlib.sha256(diff.encode()).hexdigest()[:12]
        out += f" git {describe}"
    except (OSError, subprocess.SubprocessError):
        pass  # not a checkout, or no git: the version is all we know
    return out


def identity(
    scenario: dict[str, Any],
    point: dict[str, Any],
    seed_index: int,
    seed: int,
    stack: dict[str, str] | None = None,
) -> dict[str, Any]:
    """Everything that determines a case's result (hashed into its id).

    ``stack`` is :func:`~truckroad_sim.provenance.versions` (looked up when None; pass
    it when building many identities, the lookup reads package metadata).
    """
    return {
        "scenario": scenario,
        "point": point,
        "seed_index": seed_index,
        "seed": seed,
        "versions": stack if stack is not None else versions(),
        "code": code_version(),
    }


@dataclass(frozen=True)
class Case:
    """One case of a sweep.

    Attributes
    ----------
    case_id : str
        Content identifier: hash of :func:`identity` (resolved scenario, grid point,
        seed index and seed, versions and code version).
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

    def columns(self) -> dict[str, Any]:
        """The columns that identify the case in its result row (finished or failed)."""
        return {
            "case_id": self.case_id,
            "sweep": self.sweep,
            "index": self.index,
            "seed_index": self.seed_index,
            "seed": self.seed,
            "overrides": json.dumps(self.overrides, sort_keys=True),
        }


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

    @property
    def n_points(self) -> int:
        """Number of grid points (cases per seed index)."""
        return self.n_cases // len(self.seed_indices)

    def fingerprint(self) -> dict[str, Any]:
        """The study's definition and the code that runs it (recorded beside the results,
        compared on resume to say what changed)."""
        return {
            "sweep": self.name,
            "base_scenario": to_dict(self.base),
            "grid": self.grid,
            "zip": self.zipped,
            "seeds": list(self.seed_indices),
            "seed": self.seed,
            "versions": versions(),
            "code": code_version(),
        }

    def cases(self) -> list[Case]:
        """Expand into cases (validated); deterministic order and ids."""
        out = []
        base = to_dict(self.base)
        stack = versions()
        for point in self.points():
            scenario = _apply(base, point, self.source)
            resolved = to_dict(scenario)
            for k in self.seed_indices:
                seed = int(np.random.SeedSequence([self.seed, k]).generate_state(1, np.uint32)[0])
                ident = identity(resolved, point, k, seed, stack)
                key = json.dumps(ident, sort_keys=True, default=str)
                cid = hashlib.sha256(key.encode()).hexdigest()[:16]
                out.append(Case(cid, len(out), k, seed, point, scenario, self.name))
        return out

    def check_road_length(self) -> None:
        """Refuse a grid point whose road is too short for one evaluation.

        Raises
        ------
        ConfigError
            Naming the study, the grid point, the road's length (or a shorter
            ``estimator.distance``), the minimum and why (see :func:`analysed_minimum`).
            An ``estimator.distance`` longer than the drive stays a failed row of its own
            (it says "lengthen the road"), so one such grid value does not stop the rest.
        """
        from truckroad_sim.scenario import check_road_length

        base = to_dict(self.base)
        for point in self.points():
            scenario = _apply(base, point, self.source)
            need, why = analysed_minimum(scenario)
            distance = scenario.estimator.distance
            try:
                if distance is not None and distance < need:
                    raise ConfigError(
                        f"scenario {scenario.name!r}: key 'estimator.distance': value "
                        f"{distance:g} m is shorter than one evaluation needs, {need:.4g} m "
                        f"({why})"
                    )
                check_road_length(
                    scenario,
                    scenario.estimator.skip + need,
                    f"a case (estimator.skip = {scenario.estimator.skip:g} m, then {why})",
                )
            except ConfigError as exc:
                label = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "base scenario"
                raise ConfigError(f"{self.source} (grid point {label}): {exc}") from None

    def check_size(self, limits: SizeLimits | None = None) -> None:
        """Refuse a sweep whose cases or per-case memory exceed ``limits``.

        Raises
        ------
        ConfigError
            Naming the study, the estimate, the limit and how to raise it.
        """
        limits = limits or SizeLimits.from_env()
        n = self.n_cases
        if n > limits.max_cases:
            raise ConfigError(
                f"{self.source}: {len(self.seed_indices)} seeds x {self.n_points} grid points = "
                f"{n} cases, more than the limit of {limits.max_cases} (each case writes a "
                "result file and takes seconds to minutes); lower 'seeds' or the grid, or "
                "raise the limit (--max-cases, TRUCKROAD_MAX_CASES)"
            )
        base = to_dict(self.base)
        for point in self.points():
            scenario = _apply(base, point, self.source)
            n_road, n_drive, nbytes = case_memory(scenario)
            if nbytes > limits.memory:
                label = ", ".join(f"{k}={v!r}" for k, v in point.items()) or "base scenario"
                raise ConfigError(
                    f"{self.source} (grid point {label}): one case needs about "
                    f"{format_bytes(nbytes)} ({n_road:.3g} road samples, {n_drive:.3g} recorded "
                    f"drive samples), more than the limit of {format_bytes(limits.memory)}; "
                    "shorten the road or the drive, coarsen road.dx, raise drive.record_every, "
                    f"or raise the limit (--max-memory, {MEMORY_ENV})"
                )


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


def expected_work(sweep: Sweep) -> tuple[int, float]:
    """Distinct drives of a sweep and their total simulated time [s] (rough cost).

    Cases that differ only in the signal chain or the estimator share one drive (as the
    runner groups them); an identified response adds its calibration drives
    (``validation.case.identified_response``: 3 km per calibration class and speed, once
    per vehicle and condition set, as its cache).
    """
    from truckroad_sim.validation.case import IDENTIFY_LENGTH, calibration_conditions

    base = to_dict(sweep.base)
    drives: dict[str, float] = {}
    for point in sweep.points():
        sc = _apply(base, point, sweep.source)
        length = float(sum(seg.length for seg in sc.road.segments))
        d = sc.drive
        seconds = float(d.duration) if d.duration is not None else length / d.speed
        key = json.dumps([to_dict(sc.road), to_dict(sc.vehicle), to_dict(d)], sort_keys=True)
        for k in sweep.seed_indices:
            drives[f"{key}/{k}"] = seconds
        if sc.estimator.model == "identified":
            test_classes = tuple(sorted({seg.iso_class or "" for seg in sc.road.segments}))
            cond = calibration_conditions(test_classes, d.speed, sc.road.coherence.model)
            classes, speeds, _coh = cond
            ident = json.dumps([to_dict(sc.vehicle), cond], sort_keys=True)
            drives[f"identify/{ident}"] = sum(IDENTIFY_LENGTH / v for v in speeds) * len(classes)
    return len(drives), sum(drives.values())


def check_study_name(name: Any, source: str) -> str:
    """A study name is a plain folder name: no separators, not absolute, no ``..``."""
    why = name_problem(name, "study")
    if why is not None:
        raise ConfigError(f"{source}: key 'name': {why}; choose the output folder with -o instead")
    return name


def _inside(path: Path, root: Path) -> bool:
    try:
        path.resolve().relative_to(root.resolve())
    except ValueError:
        return False
    return True


def resolve_base(ref: Any, study: Path) -> Path:
    """Where a study's ``scenario = ...`` reference points, confined to the allowed roots.

    A path relative to the study file's folder (staying inside it), a path inside the
    bundled scenarios, or the name of a bundled scenario. Absolute references and ones
    that climb out of both roots are refused: a study file from elsewhere must not read
    arbitrary files. An explicit base on the command line (``--scenario``) bypasses this.

    Raises
    ------
    ConfigError
        For a reference outside the allowed roots.
    FileNotFoundError
        If nothing of that name exists there (the message lists the bundled names).
    """
    if not isinstance(ref, str) or not ref:
        raise ConfigError(f"{study}: key 'scenario': missing or not a string")
    folder, bundled = study.parent, scenarios_dir()
    roots = f"the study's folder {folder} or the bundled scenarios {bundled}"
    if Path(ref).is_absolute() or "\\" in ref or "\x00" in ref:
        raise ConfigError(
            f"{study}: key 'scenario': value {ref!r}: a study may only name a scenario in "
            f"{roots}; give another base explicitly with --scenario on the command line"
        )
    names = [ref] if ref.endswith(".toml") else [ref, f"{ref}.toml"]
    for root in (folder, bundled):
        for name in names:
            candidate = root / name
            if _inside(candidate, root) and candidate.is_file():
                return candidate
    if not any(_inside(root / ref, root) for root in (folder, bundled)):
        raise ConfigError(
            f"{study}: key 'scenario': value {ref!r} leaves the allowed folders ({roots}); "
            "give another base explicitly with --scenario on the command line"
        )
    listed = sorted(q.stem for q in bundled.glob("*.toml"))
    raise FileNotFoundError(
        f"{study}: key 'scenario': {ref!r}: no such file in the study's folder {folder}, and no "
        f"bundled scenario of that name; bundled: {', '.join(listed) or '(none)'}"
    )


def load_sweep(
    path: str | Path,
    *,
    base_scenario: str | Path | None = None,
    limits: SizeLimits | None = None,
) -> Sweep:
    """Read and validate a sweep file (every case is expanded and checked).

    Parameters
    ----------
    path : str or Path
        The study file (TOML).
    base_scenario : str or Path, optional
        Use this scenario file as the base instead of the study's ``scenario`` (any
        path: the caller chose it explicitly).
    limits : SizeLimits, optional
        Size guards (default :meth:`SizeLimits.from_env`).

    Raises
    ------
    ConfigError
        Naming the file, the key, the value and what is allowed (also for a reference
        outside the allowed folders, and for a sweep beyond the size limits).
    FileNotFoundError
        If the file or its base scenario does not exist.
    """
    from truckroad_sim.scenario import load_scenario

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such sweep file")
    limits = limits or SizeLimits.from_env()
    data = load_toml(p)  # names the file on bad TOML, bad UTF-8 or a read error
    allowed = {"name", "scenario", "seeds", "seed", "grid", "zip", "description", "claims"}
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigError(
            f"{p}: key '{unknown[0]}': unknown key; allowed: {', '.join(sorted(allowed))}"
        )
    name = check_study_name(data.get("name"), str(p))
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigError(f"{p}: key 'description': value {description!r} must be a string")
    seeds = data.get("seeds", 1)
    if isinstance(seeds, bool) or not (
        (isinstance(seeds, int) and seeds > 0) or isinstance(seeds, list)
    ):
        raise ConfigError(
            f"{p}: key 'seeds': value {seeds!r}: give a count (> 0) or a list of indices"
        )
    n_seeds = seeds if isinstance(seeds, int) else len(seeds)
    if n_seeds > limits.max_cases:  # before building the index tuple
        raise ConfigError(
            f"{p}: key 'seeds': {n_seeds} seeds is more than the limit of {limits.max_cases} "
            "cases; lower it or raise the limit (--max-cases, TRUCKROAD_MAX_CASES)"
        )
    indices = tuple(range(seeds)) if isinstance(seeds, int) else tuple(seeds)
    if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in indices) or len(
        set(indices)
    ) != len(indices):
        raise ConfigError(
            f"{p}: key 'seeds': indices must be distinct integers >= 0, got {seeds!r}"
        )
    if base_scenario is not None:
        base = load_scenario(base_scenario)
    else:
        base = load_scenario(resolve_base(data.get("scenario"), p))
    seed = data.get("seed", base.seed)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{p}: key 'seed': value {seed!r} must be an integer >= 0")
    if any(i >= 2**63 for i in indices) or seed >= 2**63:
        raise ConfigError(f"{p}: seeds and seed indices must be below 2**63")
    grid, zipped = data.get("grid", {}), data.get("zip", {})
    for table, tname in ((grid, "grid"), (zipped, "zip")):
        if not isinstance(table, dict):
            raise ConfigError(f"{p}: key '{tname}': must be a table of lists")
        for k, v in table.items():
            if not isinstance(v, list) or not v:
                raise ConfigError(f"{p}: key '{tname}.{k}': value {v!r} must be a non-empty list")
    if zipped and len({len(v) for v in zipped.values()}) != 1:
        lengths = {k: len(v) for k, v in zipped.items()}
        raise ConfigError(f"{p}: key 'zip': lists must have equal lengths, got {lengths}")
    overlap = set(grid) & set(zipped)
    if overlap:
        raise ConfigError(f"{p}: key '{sorted(overlap)[0]}' is in both [grid] and [zip]")
    claims = data.get("claims", [])
    known = {f"T{i}" for i in range(1, 9)}
    if (
        not isinstance(claims, list)
        or not all(isinstance(c, str) for c in claims)
        or not set(claims) <= known
    ):
        raise ConfigError(f"{p}: key 'claims': value {claims!r}: use a list of T1..T8")
    sweep = Sweep(
        name,
        base,
        dict(grid),
        dict(zipped),
        indices,
        seed,
        str(p),
        description,
        tuple(claims),
    )
    sweep.check_size(limits)  # before expanding anything
    sweep.check_road_length()
    sweep.cases()  # validate every grid point now, before anything runs
    return sweep

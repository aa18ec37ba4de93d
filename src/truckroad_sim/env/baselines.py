"""Rule-based baselines of the ride-height problem behind one interface.

Every policy is vectorised over sub-envs: ``policy(obs, info, first)`` takes the
observations (n, d), the info of the last step as a dict of (n,) arrays (the vector
env's format; :func:`batch_info` converts a single env's dict) and a mask of the
sub-envs that start a new episode (their internal state is reset), and returns one
discrete action (index into the env's ``level_values``) per sub-env. They need the
default ``action_type="discrete"`` and, except the fixed and random ones,
``obs_mode="features"``. The rules read only the observation; the oracle also reads
``info["class_ahead"]`` (ground truth) and is an upper bound, not a deployable rule.

Dock handling (v1, an env with the dock horizon: feature ``dock_distance``): the rule
baselines (speed rule, roughness-inhibited speed rule, level-roughness rule) and the
dock baselines command the env's dock action (the last discrete index, the route's dock
height) once the front axle is within ``dock_distance`` [m] of the dock and the speed
at most ``dock_speed`` [m/s]; the command then holds to the episode end (a driver's
press of the memory-level button). The defaults, 2 m and 0.5 m/s, are "at standstill on
arrival", what a driver does today. ``dock_at_stop`` is the normal level with that
default; ``dock_approach`` the normal level with the distance and speed tuned on the
validation routes (``env.tune``). The fixed presets never dock: they are references
and the inputs of the clairvoyant bound's DP. An env without the dock horizon (v0) is
driven as before.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "BASELINES",
    "DOCK_BASELINES",
    "DOCK_DISTANCE",
    "DOCK_SPEED",
    "DockLevel",
    "FixedLevel",
    "LevelRoughnessRule",
    "Oracle",
    "Policy",
    "RandomLevel",
    "RoughnessInhibitedSpeedRule",
    "SpeedRule",
    "batch_info",
    "make_baseline",
]


def batch_info(info: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """A single env's info as the (1,)-array dict the policies take."""
    return {k: np.asarray([v]) for k, v in info.items() if not k.startswith("_")}


#: Default dock trigger: within this distance of the dock [m] ...
DOCK_DISTANCE = 2.0
#: ... and at most this speed [m/s]: at standstill on arrival.
DOCK_SPEED = 0.5


class Policy:
    """Base class: ``level_values`` [m] of the env and its ``feature_names``.

    ``dock`` is the env's dock action (``len(level_values)``) when the observation has
    the dock horizon (feature ``dock_distance``), else -1.
    """

    name = "policy"

    def __init__(self, level_values: Sequence[float], feature_names: Sequence[str]) -> None:
        self.levels = np.asarray(level_values, dtype=float)
        self.names = list(feature_names)
        self.normal = int(np.argmin(np.abs(self.levels)))
        self.lowest = 0
        self.highest = self.levels.size - 1
        self.dock = self.levels.size if "dock_distance" in self.names else -1
        self.dock_distance, self.dock_speed = DOCK_DISTANCE, DOCK_SPEED
        self.docked = np.zeros(0, dtype=bool)

    def set_dock(self, dock_distance: ArrayLike, dock_speed: ArrayLike) -> None:
        """Dock trigger: within ``dock_distance`` [m] of the dock at <= ``dock_speed`` [m/s],
        each a number or one per sub-env (a teacher with a trigger per route)."""
        vals = []
        for key, val, hint in (
            ("dock_distance", dock_distance, "distance of the front axle to the dock [m]"),
            ("dock_speed", dock_speed, "speed [m/s], e.g. 0.5 for standstill, 8.3 for 30 km/h"),
        ):
            try:
                arr = np.asarray(val, dtype=float)
            except (TypeError, ValueError):
                arr = np.array(np.nan)
            if isinstance(val, bool) or arr.ndim > 1 or not (np.isfinite(arr) & (arr >= 0)).all():
                raise ValueError(
                    f"baseline {self.name!r}: {key} = {val!r}: give a finite number >= 0, or "
                    f"one per sub-env ({hint})"
                )
            vals.append(float(arr) if arr.ndim == 0 else arr)
        self.dock_distance, self.dock_speed = vals

    def with_dock(self, act: np.ndarray, obs: np.ndarray, first: np.ndarray) -> np.ndarray:
        """``act`` with the dock action where the trigger has fired in the episode."""
        if self.dock < 0:
            return act
        n = obs.shape[0]
        if self.docked.size != n:
            self.docked = np.zeros(n, dtype=bool)
        self.docked[first] = False
        near = self.feature(obs, "dock_distance") <= self.dock_distance
        slow = self.feature(obs, "speed") <= self.dock_speed
        self.docked |= near & slow
        return np.where(self.docked, self.dock, act).astype(np.int64)

    def feature(self, obs: np.ndarray, name: str) -> np.ndarray:
        """Column ``name`` of the observations."""
        return obs[:, self.names.index(name)]

    def index_of(self, level: float) -> int:
        """Preset index nearest to ``level`` [m]."""
        return int(np.argmin(np.abs(self.levels - level)))

    def __call__(
        self, obs: np.ndarray, info: Mapping[str, np.ndarray], first: np.ndarray
    ) -> np.ndarray:
        raise NotImplementedError


class FixedLevel(Policy):
    """Always the same target level (``normal`` or ``lowest``)."""

    def __init__(self, level_values, feature_names, which: str = "normal") -> None:
        super().__init__(level_values, feature_names)
        self.name = f"fixed_{which}"
        self.index = {"normal": self.normal, "lowest": self.lowest, "highest": self.highest}[which]

    def __call__(self, obs, info, first):
        return np.full(obs.shape[0], self.index, dtype=np.int64)


class DockLevel(Policy):
    """Normal level, and the dock action once within ``dock_distance`` [m] of the dock
    at no more than ``dock_speed`` [m/s] (``dock_at_stop``: the defaults, on arrival;
    ``dock_approach``: tuned). Needs an env with the dock horizon (v1)."""

    name = "dock_level"

    def __init__(
        self,
        level_values,
        feature_names,
        dock_distance: float = DOCK_DISTANCE,
        dock_speed: float = DOCK_SPEED,
    ) -> None:
        super().__init__(level_values, feature_names)
        if self.dock < 0:
            raise ValueError(
                "dock baselines need an env with the dock horizon (feature dock_distance): "
                "use version='v1' (dock_horizon=True)"
            )
        self.set_dock(dock_distance, dock_speed)

    def __call__(self, obs, info, first):
        return self.with_dock(np.full(obs.shape[0], self.normal, dtype=np.int64), obs, first)


class SpeedRule(Policy):
    """Production speed-dependent lowering: lower above ``lower_above``, back to normal
    below ``raise_below`` [km/h] (hysteresis), at most one change per ``dwell`` [s].

    Parameters
    ----------
    lower_to : str
        ``"lowest"`` preset (default) or ``"NL2"``-like nearest preset given in metres
        through ``lower_level``.
    """

    name = "speed_rule"

    def __init__(
        self,
        level_values,
        feature_names,
        lower_above: float = 75.0,
        raise_below: float = 60.0,
        dwell: float = 10.0,
        lower_level: float | None = None,
        dock_distance: float = DOCK_DISTANCE,
        dock_speed: float = DOCK_SPEED,
    ) -> None:
        super().__init__(level_values, feature_names)
        self.set_dock(dock_distance, dock_speed)
        self.lower_above, self.raise_below = lower_above / 3.6, raise_below / 3.6
        self.dwell = dwell
        self.low = self.lowest if lower_level is None else self.index_of(lower_level)
        self.lowered = np.zeros(0, dtype=bool)

    def _want_low(self, obs: np.ndarray, lowered: np.ndarray) -> np.ndarray:
        v = self.feature(obs, "speed")
        return np.where(v > self.lower_above, True, np.where(v < self.raise_below, False, lowered))

    def _levels(self, obs, info, first):
        n = obs.shape[0]
        if self.lowered.size != n:
            self.lowered = np.zeros(n, dtype=bool)
        self.lowered[first] = False
        want = self._want_low(obs, self.lowered)
        # Dwell: a change only once the last one is `dwell` seconds old.
        since = self.feature(obs, "time_since_change")
        may = (since >= self.dwell) | first
        self.lowered = np.where(may, want, self.lowered)
        return np.where(self.lowered, self.low, self.normal).astype(np.int64)

    def __call__(self, obs, info, first):
        return self.with_dock(self._levels(obs, info, first), obs, first)


#: The inhibited speed rule's default roughness anchors: (mean bellows pressure [bar],
#: band-passed level RMS index [mm]) pairs, interpolated in the pressure.
INHIBIT_ANCHORS: tuple[tuple[float, float], ...] = ((1.25, 2.8), (4.3, 5.3), (7.7, 7.4))


class RoughnessInhibitedSpeedRule(SpeedRule):
    """The speed rule, inhibited (and back to normal) while the road is rough.

    Roughness is the causal Method 2 index of the level signal in the observation
    (``level_bprms_long``: RMS of the 0.5-5 Hz band-passed level over 10 s [mm]). That
    index grows with the load (thesis; ``estimator.method2`` is not load-compensated),
    so the threshold follows the bellows pressure the ECU also sees: linear between
    ``anchors`` of (pressure [bar], threshold [mm]): the geometric mean of the median
    index on a class B and a class C drive (1.5 km at 80 km/h, normal level, road seed
    11, RK4 2 ms model) for each of the three payloads (medians B/C: unladen 1.9/3.9 mm
    at 1.2-1.3 bar, part load 3.8/7.6 mm at 4.2-4.4 bar, 40 t 5.2/10.4 mm at 7.6-7.7 bar).
    Rough is latched above the threshold and released below ``release`` times it.
    """

    name = "speed_rule_inhibited"

    def __init__(
        self,
        level_values,
        feature_names,
        anchors: Sequence[tuple[float, float]] = INHIBIT_ANCHORS,
        release: float = 0.8,
        **kwargs: Any,
    ) -> None:
        super().__init__(level_values, feature_names, **kwargs)
        self.p_anchor = np.array([a[0] for a in anchors])
        self.t_anchor = np.array([a[1] for a in anchors])
        self.release = release
        self.rough = np.zeros(0, dtype=bool)

    def __call__(self, obs, info, first):
        n = obs.shape[0]
        if self.rough.size != n:
            self.rough = np.zeros(n, dtype=bool)
        self.rough[first] = False
        p = 0.5 * (
            self.feature(obs, "pressure_left_mean_long")
            + self.feature(obs, "pressure_right_mean_long")
        )
        thr = np.interp(p, self.p_anchor, self.t_anchor)
        idx = self.feature(obs, "level_bprms_long")
        self.rough = np.where(
            idx > thr, True, np.where(idx < self.release * thr, False, self.rough)
        )
        act = super()._levels(obs, info, first)
        # Inhibit at once (no dwell): safety first, as the patent's rule.
        self.lowered &= ~self.rough
        return self.with_dock(np.where(self.rough, self.normal, act), obs, first)


class LevelRoughnessRule(Policy):
    """Level from the roughness of the level signal, with hysteresis and a dwell.

    The roughness index is ``level_bprms_long`` (RMS of the 0.5-5 Hz band-passed level
    over the long window [mm]), divided by a load factor ``p / p_ref`` of the mean
    bellows pressure (the index grows with the load). Bands: below ``smooth`` [mm] and
    faster than ``min_speed`` [km/h]: ``low_level`` [m] (None: the lowest preset);
    above ``rough``: ``high_level`` (None: the highest); between: normal. ``smooth = 0``
    never lowers, ``rough = inf`` never raises (both: fixed normal level). A band is
    left only once the index has moved ``hysteresis`` (a fraction of the threshold)
    past its edge, and a lowering waits ``dwell`` [s] after the last change; raising is
    immediate.
    """

    name = "level_roughness_rule"

    def __init__(
        self,
        level_values,
        feature_names,
        smooth: float = 2.0,
        rough: float = 6.0,
        hysteresis: float = 0.2,
        min_speed: float = 60.0,
        dwell: float = 5.0,
        p_ref: float = 4.0,
        low_level: float | None = None,
        high_level: float | None = None,
        dock_distance: float = DOCK_DISTANCE,
        dock_speed: float = DOCK_SPEED,
    ) -> None:
        super().__init__(level_values, feature_names)
        self.set_dock(dock_distance, dock_speed)
        if not 0 <= smooth < rough:
            raise ValueError(f"need 0 <= smooth < rough, got {smooth!r}, {rough!r}")
        self.smooth, self.rough, self.hyst = smooth, rough, hysteresis
        self.low = self.lowest if low_level is None else self.index_of(low_level)
        self.high = self.highest if high_level is None else self.index_of(high_level)
        self.min_speed, self.dwell, self.p_ref = min_speed / 3.6, dwell, p_ref
        self.band = np.zeros(0, dtype=np.int64)  # -1 low, 0 normal, +1 high

    def __call__(self, obs, info, first):
        n = obs.shape[0]
        if self.band.size != n:
            self.band = np.zeros(n, dtype=np.int64)
        self.band[first] = 0
        p = 0.5 * (
            self.feature(obs, "pressure_left_mean_long")
            + self.feature(obs, "pressure_right_mean_long")
        )
        idx = self.feature(obs, "level_bprms_long") / np.maximum(p / self.p_ref, 0.25)
        v = self.feature(obs, "speed")
        b, h = self.band, self.hyst
        up = idx > self.rough * np.where(b == 1, 1.0 - h, 1.0)
        low_ok = (idx < self.smooth * np.where(b == -1, 1.0 + h, 1.0)) & (v > self.min_speed)
        want = np.where(up, 1, np.where(low_ok, -1, 0))
        since = self.feature(obs, "time_since_change")
        # lowering waits for the dwell; raising (safety) never does
        may = (want > b) | (since >= self.dwell) | first
        self.band = np.where(may, want, b)
        act = np.where(self.band == 1, self.high, np.where(self.band == -1, self.low, self.normal))
        return self.with_dock(act, obs, first)


class Oracle(Policy):
    """Upper bound: knows the roughest true class from the rear axle to the lookahead.

    Lowest level when the class ahead is at most ``low_max`` and the speed above
    ``min_speed`` [km/h]; highest level when it is ``high_min`` or rougher; normal
    otherwise. Class numbers index ``A..E``.
    """

    name = "oracle"

    def __init__(
        self,
        level_values,
        feature_names,
        low_max: int = 1,
        high_min: int = 4,
        min_speed: float = 60.0,
    ) -> None:
        super().__init__(level_values, feature_names)
        self.low_max, self.high_min, self.min_speed = low_max, high_min, min_speed / 3.6

    def __call__(self, obs, info, first):
        n = obs.shape[0]
        ahead = np.asarray(info.get("class_ahead", np.zeros(n, dtype=np.int64)))
        if ahead.shape != (n,):
            ahead = np.zeros(n, dtype=np.int64)
        v = self.feature(obs, "speed")
        out = np.full(n, self.normal, dtype=np.int64)
        out[(ahead <= self.low_max) & (v > self.min_speed)] = self.lowest
        out[ahead >= self.high_min] = self.highest
        return out


class RandomLevel(Policy):
    """A random preset held for a random 5-30 s (exploration reference).

    Each episode draws from its own generator, seeded at its first step from ``seed``
    and the route's name when the info carries it (``env.routes.episode_seed``), so a
    route's random run does not depend on the routes driven beside it."""

    name = "random"

    def __init__(
        self, level_values, feature_names, seed: int | None = 0, period: float = 0.1
    ) -> None:
        super().__init__(level_values, feature_names)
        self.period = period  # [s] per call: the env's decision period
        self.seed = seed
        self.rng = np.random.default_rng(seed)  # episodes whose info has no route name
        self.rngs: list[np.random.Generator] = []
        self.current = np.zeros(0, dtype=np.int64)
        self.left = np.zeros(0)

    def __call__(self, obs, info, first):
        from truckroad_sim.env.routes import episode_seed

        n = obs.shape[0]
        if self.current.size != n:
            self.current = np.full(n, self.normal, dtype=np.int64)
            self.left = np.zeros(n)
            self.rngs = [self.rng] * n
        first = np.asarray(first, dtype=bool)
        self.left[first] = 0.0
        names = info.get("route") if isinstance(info, Mapping) else None
        if names is not None and self.seed is not None:
            names = np.broadcast_to(np.asarray(names, dtype=object), (n,))
            for i in np.flatnonzero(first):
                self.rngs[i] = np.random.default_rng(episode_seed(self.seed, names[i]))
        for i in np.flatnonzero(self.left <= 0.0):
            g = self.rngs[i]
            self.current[i] = g.integers(0, self.levels.size)
            self.left[i] = g.uniform(5.0, 30.0)
        self.left -= self.period
        return self.current.copy()


#: ``dock_approach``'s defaults (before tuning; ``env.tune.TUNED`` has the tuned ones):
#: 100 m, 30 km/h (the speed below which any level is allowed while driving).
DOCK_APPROACH: dict[str, float] = {"dock_distance": 100.0, "dock_speed": 30.0 / 3.6}

#: Baseline name -> factory(level_values, feature_names, seed).
BASELINES: dict[str, Callable[..., Policy]] = {
    "fixed_normal": lambda lv, fn, seed=0: FixedLevel(lv, fn, "normal"),
    "fixed_lowest": lambda lv, fn, seed=0: FixedLevel(lv, fn, "lowest"),
    "fixed_highest": lambda lv, fn, seed=0: FixedLevel(lv, fn, "highest"),
    "dock_at_stop": lambda lv, fn, seed=0: DockLevel(lv, fn),
    "dock_approach": lambda lv, fn, seed=0, **kw: DockLevel(lv, fn, **{**DOCK_APPROACH, **kw}),
    "speed_rule": lambda lv, fn, seed=0, **kw: SpeedRule(lv, fn, **kw),
    "speed_rule_inhibited": lambda lv, fn, seed=0, **kw: RoughnessInhibitedSpeedRule(lv, fn, **kw),
    "level_roughness_rule": lambda lv, fn, seed=0, **kw: LevelRoughnessRule(lv, fn, **kw),
    "oracle": lambda lv, fn, seed=0, **kw: Oracle(lv, fn, **kw),
    "random": lambda lv, fn, seed=0, **kw: RandomLevel(lv, fn, seed, **kw),
}


#: Baselines that need an env with the dock horizon (v1).
DOCK_BASELINES = ("dock_at_stop", "dock_approach")


def make_baseline(name: str, env: Any, seed: int | None = 0, **params: Any) -> Policy:
    """Baseline ``name`` for ``env`` (single or vector; reads its level presets and features).

    ``params`` are the baseline's thresholds (e.g. tuned ones, see ``env.tune``).
    """
    if name not in BASELINES:
        raise KeyError(f"unknown baseline {name!r}; known: {', '.join(BASELINES)}")
    u = getattr(env, "unwrapped", env)
    if name == "random" and "period" not in params and hasattr(u, "config"):
        params = {**params, "period": u.config.decision_period}
    try:
        pol = BASELINES[name](u.level_values, u.feature_names, seed, **params)
    except TypeError as exc:
        raise TypeError(f"baseline {name!r}: bad parameters {sorted(params)}: {exc}") from None
    pol.name = name
    return pol

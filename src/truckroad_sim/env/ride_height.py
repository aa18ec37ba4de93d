"""``TruckRoad/RideHeight-v0``: choose the chassis ride height from what the ECU sees."""

from __future__ import annotations

import numbers
import os
import sys

# Headless machines (no display): MuJoCo picks its GL backend when it is first
# imported, so choose EGL before that happens unless the user chose one.
if (
    "mujoco" not in sys.modules
    and "MUJOCO_GL" not in os.environ
    and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
):
    os.environ["MUJOCO_GL"] = "egl"

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import lru_cache
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from truckroad_sim.env.core import (
    PAYLOADS,
    CoreConfig,
    TruckCore,
    decision_periods,
    observation_doc,
    truck_model,
)
from truckroad_sim.env.routes import (
    DEFAULT_CLASS_PROBS,
    DEFAULT_CLASS_SPEEDS,
    DOCK_RANGE,
    Route,
    RouteSpec,
    check_draw_options,
    frozen_route,
    realise,
    route_set,
    sample_route,
    sample_route_v1,
)
from truckroad_sim.vehicle.ecu import resolve_level

__all__ = [
    "COST_UNITS",
    "DEFAULT_LEVELS",
    "DEFAULT_WEIGHTS",
    "DEFAULT_WEIGHTS_V1",
    "EnvConfig",
    "RideHeightEnv",
]

#: Target levels of the discrete action, lowest first.
DEFAULT_LEVELS = ("-40 mm", "NL2", "normal", "NL3")
#: Reward weights: per kJ of aero energy saved, per bump-stop hit, per near-miss step,
#: per level change, per normal litre of air.
DEFAULT_WEIGHTS: dict[str, float] = {
    "aero": 1.0,
    "bump": 5.0,
    "near_miss": 0.05,
    "level_change": 0.2,
    "air": 0.02,
}


#: v1 cost terms: (info key of the per-step cost, unit, core output, scale to the unit).
#: Every term is a cost in physical units before weighting; ``reward = -reward_scale *
#: sum(weight * cost)``.
COST_UNITS: dict[str, tuple[str, str, str, float]] = {
    "aero": ("cost_aero", "MJ", "aero_energy_saved", -1e-6),
    "compressor": ("cost_compressor", "MJ", "compressor_energy", 1e-6),
    "bump": ("cost_bump", "kN s", "bump_impulse", 1e-3),
    "rebound": ("cost_rebound", "kN s", "rebound_impulse", 1e-3),
    "lift_off": ("cost_lift_off", "s", "lift_off_time", 1.0),
    "comfort": ("cost_comfort", "m^2/s^3", "seat_wk_energy", 1.0),
    "window": ("cost_window", "s", "window_time", 1.0),
    "level_change": ("cost_level_change", "1", "", 1.0),
}
#: v1 default weights: euros per unit of each cost (the justification is in the class
#: docstring, "Rewards (v1)"). With ``reward_scale = 100`` the reward is in euro cents.
DEFAULT_WEIGHTS_V1: dict[str, float] = {
    "aero": 0.108,
    "compressor": 0.100,
    "bump": 0.01,
    "rebound": 0.01,
    "lift_off": 0.01,
    "comfort": 1e-4,
    "window": 0.01,
    "level_change": 0.001,
}
VERSIONS = ("v0", "v1")


@dataclass(frozen=True)
class EnvConfig:
    """All constructor arguments of the environment but ``render_mode`` (JSON-able).

    The core's numbers take their defaults from :class:`CoreConfig`, the one place they
    are defined; :meth:`core` hands every field the two share to it.
    """

    version: str = "v0"
    route_length: float | None = None
    route_set: str = "random"
    max_episode_steps: int | None = None
    decision_period: float | None = None
    payloads: tuple[str, ...] = PAYLOADS
    class_probs: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_CLASS_PROBS))
    class_speeds: dict[str, tuple[float, float]] = field(
        default_factory=lambda: dict(DEFAULT_CLASS_SPEEDS)
    )
    segment_length: tuple[float, float] = (300.0, 1200.0)
    speed_wobble: float = 0.04
    action_type: str = "discrete"
    levels: tuple[str | float, ...] = DEFAULT_LEVELS
    obs_mode: str = "features"
    signal_chain: str = CoreConfig.signal_chain
    short_window: float = CoreConfig.short_window
    long_window: float = CoreConfig.long_window
    raw_window: float = CoreConfig.raw_window
    drag_area: float = CoreConfig.drag_area
    air_density: float = CoreConfig.air_density
    drag_per_10mm: float = CoreConfig.drag_per_10mm
    near_miss_margin: float = CoreConfig.near_miss_margin
    lookahead: float = CoreConfig.lookahead
    weights: dict[str, float] | None = None
    reward_scale: float | None = None
    reservoir_pressure: float = CoreConfig.reservoir_pressure
    compressor_efficiency: float = CoreConfig.compressor_efficiency
    window_low: float = CoreConfig.window_low
    window_high: float = CoreConfig.window_high
    window_speed: float = CoreConfig.window_speed
    ramp_tolerance: float = CoreConfig.ramp_tolerance
    dock_horizon: bool | None = None
    preview_range: float = CoreConfig.preview_range
    preview_points: int = CoreConfig.preview_points
    preview_noise: float = CoreConfig.preview_noise
    preview_dropout: float = CoreConfig.preview_dropout
    ecu_hold_by_mode: bool = CoreConfig.ecu_hold_by_mode
    width: int = 480
    height: int = 320

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """Build from keyword arguments, checking names and values."""
        known = set(cls.__dataclass_fields__)
        unknown = set(kwargs) - known
        if unknown:
            raise TypeError(
                f"unknown RideHeight arguments {sorted(unknown)}; known: {sorted(known)}"
            )
        kw = dict(kwargs)
        version = kw.get("version", "v0")
        if version not in VERSIONS:
            raise ValueError(f"RideHeight version {version!r}: use one of {', '.join(VERSIONS)}")
        for key in ("payloads", "levels", "segment_length"):
            if key in kw:
                # a bare string would become its characters (levels="normal": 'n', 'o', ...)
                if isinstance(kw[key], (str, bytes)) or not _iterable(kw[key]):
                    raise ValueError(
                        f"RideHeight {key} {kw[key]!r}: give a list, e.g. "
                        f"{key}={list(getattr(cls, key))!r}"
                    )
                kw[key] = tuple(kw[key])
        for key in ("class_probs", "class_speeds"):
            if key in kw and not isinstance(kw[key], Mapping):
                raise ValueError(
                    f"RideHeight {key} {kw[key]!r}: give a dict per ISO class, e.g. "
                    f"{dict(getattr(cls(), key))!r}"
                )
        if "class_speeds" in kw:
            speeds = {}
            for k, v in kw["class_speeds"].items():
                if isinstance(v, (str, bytes)) or not _iterable(v):
                    raise ValueError(
                        f"RideHeight class_speeds[{k!r}] = {v!r}: give (low, high) in km/h"
                    )
                speeds[k] = tuple(v)
            kw["class_speeds"] = speeds
        defaults = DEFAULT_WEIGHTS if version == "v0" else DEFAULT_WEIGHTS_V1
        if kw.get("weights") is not None and not isinstance(kw["weights"], Mapping):
            raise ValueError(
                f"RideHeight-{version} weights {kw['weights']!r}: give a dict of term to "
                f"weight, e.g. {{'aero': 1.0}}; terms: {sorted(defaults)}"
            )
        given = dict(kw.get("weights") or {})
        unknown_w = set(given) - set(defaults)
        if unknown_w:
            raise ValueError(
                f"RideHeight-{version} weights: unknown terms {sorted(unknown_w)}; "
                f"known: {sorted(defaults)}"
            )
        for k, w in given.items():
            if not (_real(w) and np.isfinite(w) and w >= 0):
                raise ValueError(
                    f"RideHeight-{version} weights[{k!r}] = {w!r}: give a finite number >= 0"
                )
        kw["weights"] = {**defaults, **{k: float(v) for k, v in given.items()}}
        if kw.get("route_length") is not None and kw.get("route_set") == "train":
            raise ValueError(
                f"route_length {kw['route_length']!r} with route_set='train': the frozen "
                "training routes are 2 km each; route_length sets drawn routes only "
                "(route_set='random')"
            )
        if kw.get("route_length") is None:
            kw["route_length"] = 5000.0 if version == "v0" else 3000.0
        if kw.get("decision_period") is None:
            kw["decision_period"] = 0.1 if version == "v0" else 1.0
        dp = kw["decision_period"]
        decision_periods(dp, CoreConfig.control_period, f"RideHeight-{version} ")
        kw["decision_period"] = float(dp)
        if kw.get("reward_scale") is None:
            kw["reward_scale"] = 1.0 if version == "v0" else 100.0
        if kw.get("dock_horizon") is None:
            kw["dock_horizon"] = version == "v1"
        cfg = cls(**kw)
        if cfg.action_type not in ("discrete", "relative", "continuous"):
            raise ValueError(f"action_type {cfg.action_type!r}: discrete, relative or continuous")
        if cfg.obs_mode not in ("features", "raw"):
            raise ValueError(f"obs_mode {cfg.obs_mode!r}: features or raw")
        for p in cfg.payloads:
            if p not in PAYLOADS:
                raise ValueError(f"payload {p!r}: use one of {', '.join(PAYLOADS)}")
        if not (
            _real(cfg.route_length) and np.isfinite(cfg.route_length) and cfg.route_length >= 100.0
        ):
            raise ValueError(f"route_length {cfg.route_length!r} m: give at least 100 m")
        if cfg.route_set not in ("random", "train"):
            raise ValueError(
                f"route_set {cfg.route_set!r}: 'random' (drawn per episode) or 'train' "
                "(the frozen v1 training set; validation and test are for evaluation only)"
            )
        if cfg.route_set == "train" and version != "v1":
            raise ValueError("route_set='train' is a v1 route set: pass version='v1'")
        if cfg.max_episode_steps is not None and not (
            _integer(cfg.max_episode_steps) and cfg.max_episode_steps >= 1
        ):
            raise ValueError(f"max_episode_steps {cfg.max_episode_steps!r}: give an int >= 1")
        if not _integer(cfg.preview_points):
            raise ValueError(f"preview_points {cfg.preview_points!r}: give an int (0: no preview)")
        if not (_real(cfg.preview_range) and np.isfinite(cfg.preview_range)):
            raise ValueError(f"preview_range {cfg.preview_range!r} m: give a finite distance")
        if cfg.preview_points < 0 or (cfg.preview_points > 0) != (cfg.preview_range > 0):
            raise ValueError(
                f"preview_points {cfg.preview_points!r} and preview_range "
                f"{cfg.preview_range!r} m: both positive for a preview, both 0 without"
            )
        if not (0.0 <= cfg.preview_dropout < 1.0) or not (0.0 <= cfg.preview_noise < np.inf):
            raise ValueError(
                f"preview_dropout {cfg.preview_dropout!r} must be in [0, 1) and preview_noise "
                f"{cfg.preview_noise!r} m >= 0"
            )
        if not (np.isfinite(cfg.window_speed) and cfg.window_speed >= 0.0):
            raise ValueError(
                f"window_speed {cfg.window_speed!r} m/s: give a finite speed >= 0 (the "
                "driving window applies above it)"
            )
        if not cfg.window_low < 0.0 < cfg.window_high or not 0.0 < cfg.ramp_tolerance < np.inf:
            raise ValueError(
                f"height window ({cfg.window_low!r}, {cfg.window_high!r}) m must contain 0 "
                f"and ramp_tolerance {cfg.ramp_tolerance!r} m be > 0"
            )
        if not isinstance(cfg.ecu_hold_by_mode, (bool, np.bool_)):
            raise ValueError(
                f"ecu_hold_by_mode {cfg.ecu_hold_by_mode!r}: give True (the ECU's standstill "
                "hold at standstill) or False (the hold of the mode that decided the pulse)"
            )
        if not 0.0 < cfg.compressor_efficiency <= 1.0 or not (
            101325.0 < cfg.reservoir_pressure < np.inf
        ):
            raise ValueError(
                f"compressor_efficiency {cfg.compressor_efficiency!r} must be in (0, 1] and "
                f"reservoir_pressure {cfg.reservoir_pressure!r} Pa above atmospheric"
            )
        _check_rest(cfg)
        return cfg

    def core(self) -> CoreConfig:
        """The simulation core's part of the configuration (every field shared by name)."""
        return CoreConfig(
            **{f.name: getattr(self, f.name) for f in fields(CoreConfig) if f.name in _ENV_FIELDS}
        )


#: Names of EnvConfig's fields (those of CoreConfig among them go to the core).
_ENV_FIELDS = frozenset(EnvConfig.__dataclass_fields__)
#: Options that shape v0's random routes only: v1 draws class and speed segments
#: independently (``routes.sample_route_v1``) and would silently ignore them.
_V0_ROUTE_OPTIONS = ("class_probs", "class_speeds", "segment_length", "speed_wobble")


def _iterable(value: Any) -> bool:
    try:
        iter(value)
    except TypeError:
        return False
    return True


def _real(value: Any) -> bool:
    """A real number (numpy scalars too), not a bool (True is no weight or period)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _integer(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))


def _finite(name: str, value: Any, low: float, unit: str, strict: bool = False) -> None:
    """A clear error unless ``value`` is a finite number >= ``low`` (> with ``strict``)."""
    ok = _real(value) and bool(np.isfinite(value)) and (value > low if strict else value >= low)
    if not ok:
        rel = ">" if strict else ">="
        raise ValueError(f"RideHeight {name} {value!r}{unit}: give a finite number {rel} {low:g}")


def _check_rest(cfg: EnvConfig) -> None:
    """The checks of :meth:`EnvConfig.from_kwargs` on the options that reach the core or
    the route draw only later (a bad value there failed mid-episode, hung the route draw
    or gave NaN rewards and observations outside the space)."""
    if not cfg.payloads:
        raise ValueError(f"RideHeight payloads (): give at least one of {', '.join(PAYLOADS)}")
    ecu = truck_model("unladen").params.ecu
    if not cfg.levels:
        raise ValueError(f"RideHeight levels (): give at least one, e.g. {list(DEFAULT_LEVELS)}")
    seen: dict[float, str | float] = {}
    for lv in cfg.levels:
        if not (isinstance(lv, str) or _real(lv)):
            raise ValueError(f"RideHeight levels: {lv!r} is neither a preset name nor metres")
        try:
            value = resolve_level(lv, ecu)
        except ValueError:
            raise ValueError(
                f"RideHeight levels: unknown level {lv!r}: use normal, NL2, NL3, '<n> mm' or metres"
            ) from None
        raw = lv if _real(lv) else value
        if isinstance(lv, str) and lv.strip().lower().endswith("mm"):
            raw = float(lv.strip()[:-2]) * 1e-3  # parsed above; unclipped
        # resolve_level clips to the ECU limits: a number outside them is a unit slip
        # (levels=(-40, 0, 40) meant mm), not a request for the limit
        if not (np.isfinite(raw) and ecu.lower_limit <= float(raw) <= ecu.upper_limit):
            raise ValueError(
                f"RideHeight levels: {lv!r} is outside the ECU's limits "
                f"[{ecu.lower_limit:g}, {ecu.upper_limit:g}] m (numbers are metres; "
                "'-40 mm' for millimetres)"
            )
        if value in seen:
            raise ValueError(
                f"RideHeight levels: {lv!r} and {seen[value]!r} are the same level "
                f"({value * 1e3:g} mm): give each level once"
            )
        seen[value] = lv
    if cfg.version == "v1":
        base = EnvConfig()
        for key in _V0_ROUTE_OPTIONS:
            if getattr(cfg, key) != getattr(base, key):
                raise ValueError(
                    f"RideHeight-v1 {key} {getattr(cfg, key)!r}: shapes v0's random routes "
                    "only (v1 draws class and speed segments independently); drop it, or "
                    "give v1 routes with reset(options={'route': RouteSpec})"
                )
    check_draw_options(
        cfg.class_probs or DEFAULT_CLASS_PROBS,
        cfg.class_speeds or DEFAULT_CLASS_SPEEDS,  # empty: the defaults (sample_route)
        cfg.segment_length,
        cfg.speed_wobble,
        who="RideHeight",
    )
    for name, unit in (
        ("drag_area", " m^2"),
        ("air_density", " kg/m^3"),
        ("drag_per_10mm", ""),
        ("near_miss_margin", " m"),
        ("lookahead", " m"),
    ):
        _finite(name, getattr(cfg, name), 0.0, unit)
    for name in ("short_window", "long_window", "raw_window"):
        _finite(name, getattr(cfg, name), 0.0, " s", strict=True)
    _finite("reward_scale", cfg.reward_scale, 0.0, "", strict=True)
    if not isinstance(cfg.dock_horizon, (bool, np.bool_)):
        raise ValueError(
            f"RideHeight dock_horizon {cfg.dock_horizon!r}: give True or False (default: on in v1)"
        )
    for name in ("width", "height"):
        v = getattr(cfg, name)
        if not (_integer(v) and 1 <= v <= 8192):
            raise ValueError(f"RideHeight {name} {v!r} px: give an int in 1..8192")


class EnvLogic:
    """What the single and the vector env share: spaces, actions, rewards, routes."""

    def __init__(self, cfg: EnvConfig, core: TruckCore) -> None:
        self.cfg, self.core = cfg, core
        ecu = truck_model("unladen").params.ecu
        self.level_values = np.array(sorted(resolve_level(v, ecu) for v in cfg.levels))
        self.normal_index = int(np.argmin(np.abs(self.level_values)))
        lo, hi = core.bounds(cfg.obs_mode)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.feature_names = core.feature_names(cfg.obs_mode)
        # With the dock horizon the discrete action has one more entry, the last: the
        # dock height of the route (a memory level, as the ramp button of a remote).
        self.dock_index = self.level_values.size if cfg.dock_horizon else -1
        if cfg.dock_horizon:
            self.span = (
                min(self.level_values[0], DOCK_RANGE[0]),
                max(self.level_values[-1], DOCK_RANGE[1]),
            )
        else:
            self.span = (float(self.level_values[0]), float(self.level_values[-1]))
        if cfg.action_type == "discrete":
            self.action_space: spaces.Space = spaces.Discrete(
                self.level_values.size + bool(cfg.dock_horizon)
            )
        elif cfg.action_type == "relative":
            self.action_space = spaces.Discrete(3)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def actions(self, actions: Any, n: int) -> np.ndarray:
        """``actions`` of ``n`` trucks as a flat array (n,); a clear error for a wrong
        size, a non-number, an index outside the action space or a NaN command (numpy
        indexing would wrap -1 to the highest level and a NaN target would reach the
        ECU)."""
        a = np.asarray(actions)
        space = self.action_space
        if a.size != n or a.dtype.kind not in "biuf":
            want = "an int index" if isinstance(space, spaces.Discrete) else "a float in [-1, 1]"
            raise ValueError(
                f"RideHeight action {actions!r}: give "
                + (f"one, {want}" if n == 1 else f"{n}, {want} each")
                + f" (action space {space})"
            )
        a = a.reshape(n)
        if isinstance(space, spaces.Discrete):
            if not (np.isfinite(a).all() and (a == np.round(a)).all()) or not (
                (a >= 0).all() and (a < space.n).all()
            ):
                raise ValueError(
                    f"RideHeight action {actions!r}: give an int index 0..{space.n - 1} "
                    f"(action space {space})"
                )
            return a.astype(np.int64)
        if not np.isfinite(a).all():
            raise ValueError(
                f"RideHeight action {actions!r}: give a finite float in [-1, 1] "
                "(values outside are clipped)"
            )
        return a

    def targets(self, actions: np.ndarray, index: np.ndarray, ids: np.ndarray) -> tuple:
        """(target [m], new preset index) of trucks ``ids`` for their ``actions``."""
        lv = self.level_values
        if self.cfg.action_type == "discrete":
            idx = np.asarray(actions, dtype=np.int64).reshape(-1)
            if self.dock_index < 0:
                return lv[idx], idx
            dock = idx == self.dock_index
            return np.where(dock, self.core.dock_h[ids], lv[np.where(dock, 0, idx)]), idx
        if self.cfg.action_type == "relative":
            idx = np.clip(
                index + np.asarray(actions, dtype=np.int64).reshape(-1) - 1, 0, lv.size - 1
            )
            return lv[idx], idx
        a = np.clip(np.asarray(actions, dtype=float).reshape(-1), -1.0, 1.0)
        # Continuous command between the lowest and highest preset (with the dock
        # horizon: and dock height), 1 mm steps.
        lo, hi = self.span
        tgt = np.round((lo + 0.5 * (a + 1.0) * (hi - lo)) * 1e3) * 1e-3
        return tgt, np.argmin(np.abs(lv[None, :] - tgt[:, None]), axis=1)

    def reward(self, out: dict[str, np.ndarray], changed: np.ndarray) -> tuple[np.ndarray, dict]:
        """Total reward and its weighted terms (scaled) per truck; v1 also the costs."""
        w, s = self.cfg.weights, self.cfg.reward_scale
        if self.cfg.version == "v1":
            terms: dict[str, np.ndarray] = {}
            rewards = []
            for key, (cost_key, _unit, src, scale) in COST_UNITS.items():
                cost = changed.astype(float) if key == "level_change" else out[src] * scale
                terms[cost_key] = cost
                r = -s * w[key] * cost
                terms[f"reward_{key}"] = r
                rewards.append(r)
            total = np.zeros_like(rewards[0])
            for r in rewards:  # in COST_UNITS order: sum(info reward terms) reproduces it
                total = total + r
            return total, terms
        terms = {
            "reward_aero": s * w["aero"] * out["aero_energy_saved"] * 1e-3,
            "reward_bump": -s * w["bump"] * out["bump_hits"],
            "reward_near_miss": -s * w["near_miss"] * out["near_miss"],
            "reward_level_change": -s * w["level_change"] * changed,
            "reward_air": -s * w["air"] * out["air_used"],
        }
        total = sum(terms.values())
        return total, terms

    def truncated(self, out: dict[str, np.ndarray], ids: np.ndarray) -> np.ndarray:
        """Route end, ``max_episode_steps`` or a diverged simulation, per truck ``ids``."""
        core = self.core
        ended = core.step_i[ids] >= core.n_steps[ids]
        if self.cfg.max_episode_steps is not None:
            ended |= core.decisions[ids] >= int(self.cfg.max_episode_steps)
        return ended | out["sim_diverged"]

    def route(self, rng: np.random.Generator, options: Mapping[str, Any] | None) -> Route:
        """The route of a new episode: ``options["route"]`` or one drawn from ``rng``."""
        opt = dict(options or {})
        unknown = set(opt) - {"route"}
        if unknown:
            raise ValueError(
                f"reset options: unknown keys {sorted(unknown)}; known: 'route' (a frozen "
                "route name, a RouteSpec or its dict)"
            )
        spec = opt.get("route")
        if spec is None and self.cfg.version == "v1":
            if self.cfg.route_set == "train":
                specs = route_set("train")
                spec = specs[int(rng.integers(len(specs)))]
            else:
                spec = sample_route_v1(
                    rng, length=self.cfg.route_length, payloads=self.cfg.payloads
                )
            return realise(spec, self.core.wb, self.core.cfg.control_period)
        if spec is None:
            c = self.cfg
            spec = sample_route(
                rng,
                length=c.route_length,
                payloads=c.payloads,
                class_probs=c.class_probs,
                class_speeds=c.class_speeds,
                segment_length=c.segment_length,
                wobble=c.speed_wobble,
            )
            return realise(spec, self.core.wb, self.core.cfg.control_period)
        if isinstance(spec, str):
            return _realised_frozen(spec, self.core.wb, self.core.cfg.control_period)
        if isinstance(spec, Mapping):
            spec = RouteSpec.from_dict(spec)
        if not isinstance(spec, RouteSpec):
            raise TypeError("options['route'] must be a frozen route name, a RouteSpec or its dict")
        return realise(spec, self.core.wb, self.core.cfg.control_period)


@lru_cache(maxsize=32)
def _realised_frozen(name: str, wheelbase: float, period: float) -> Route:
    return realise(frozen_route(name), wheelbase, period)


_STEP_INFO = (
    "x",
    "speed",
    "level",
    "drag_energy",
    "aero_energy_saved",
    "bump_hits",
    "bump_contact_time",
    "bump_impulse",
    "rebound_impulse",
    "lift_off_time",
    "seat_wk_energy",
    "window_time",
    "compressor_energy",
    "front_bump_contact",
    "min_clearance",
    "near_miss",
    "air_used",
    "road_class",
    "class_ahead",
)


def step_info_arrays(
    out: dict[str, np.ndarray],
    terms: dict[str, np.ndarray],
    target: np.ndarray,
    changed: np.ndarray,
) -> dict[str, np.ndarray]:
    """The info of all trucks of a core step: one array per key, of the dtype Gymnasium's
    vector info gives the Python scalars (bool, int64, float64)."""
    info: dict[str, np.ndarray] = {}
    for key in _STEP_INFO:
        val = out[key]
        kind = bool if val.dtype == bool else (np.int64 if val.dtype.kind == "i" else float)
        info[key] = val.astype(kind)
    info["level_command"] = np.asarray(target, dtype=float)
    info["level_change"] = np.asarray(changed, dtype=bool)
    for key, val in terms.items():
        info[key] = np.asarray(val, dtype=float)
    info["sim_diverged"] = out["sim_diverged"].astype(bool)
    return info


def step_infos(
    out: dict[str, np.ndarray],
    terms: dict[str, np.ndarray],
    target: np.ndarray,
    changed: np.ndarray,
    j: int,
) -> dict[str, Any]:
    """The info dict of truck ``j`` of a core step (Python scalars of
    :func:`step_info_arrays`)."""
    return {k: v[j].item() for k, v in step_info_arrays(out, terms, target, changed).items()}


def reset_info(route: Route, periods: int = 1) -> dict[str, Any]:
    """Info of ``reset``; ``periods`` control periods per agent step."""
    return {
        "route": route.spec.name,
        "payload": route.spec.payload,
        "route_length": float(route.spec.length),
        # agent steps of the episode (the last one may be shorter)
        "n_steps": -(-int(route.n_steps) // periods),
        "road_class": int(route.class_index[0]),
    }


class RideHeightEnv(gym.Env):
    """Ride-height selection for an air-suspended 4x2 truck tractor.

    ## Description

    A tractor drives a route whose ISO 8608 road class changes along the way (A-E at
    road speeds; the rough classes D and E only slowly, class C also fast). Every
    ``decision_period`` (v0: 0.1 s; v1 and Preview-v1: 1 s) the agent commands the
    target level of the rear air suspension; the truck's own
    level controller (ECU: 5 s filtered level, 8 mm dead band, valve flow 10 mm/s up,
    15 mm/s down, 0.15 s dead time, hold-off after each pulse) carries it out. Lower
    is less aerodynamic drag; but the rear axle has only 75 mm of travel from normal
    level to its bump stops, so lowering on a rough road makes the axle hit them.
    The physics is the project's 7-DOF MuJoCo truck (``truckroad_sim.vehicle``) with
    the model's own integrator (RK4 at 2 ms, as ``simulate()``), road fed per substep
    from C (``mujoco.batch``), the ECU (every 10 ms) and the costs (every physics step)
    in numpy between rollouts. One agent step is ``decision_period / 0.1 s`` control
    periods; its reward and every ``cost_*``/``reward_*`` info term are sums over them
    (the level controller filters over 5 s, so 1 s decisions lose little and shorten
    the horizon tenfold).

    ## Action Space

    ``action_type="discrete"`` (default): ``Discrete(len(levels))``, the index of the
    target among ``levels`` sorted from lowest to highest; default
    ``("-40 mm", "NL2" = -25 mm, "normal" = 0, "NL3" = +40 mm)`` relative to normal
    level 1. ``"relative"``: ``Discrete(3)``, 0 one preset lower, 1 hold, 2 one higher.
    ``"continuous"``: ``Box(-1, 1, (1,))`` mapped linearly onto the lowest..highest
    preset, rounded to 1 mm (a value outside -1..1 is clipped; NaN is an error). A
    discrete index outside the space, a fractional one or an action of the wrong size
    raises ``ValueError``. With the dock horizon (v1, ``dock_horizon=True``) the
    discrete action has one more entry, the last: the route's dock height (a memory
    level, as the ramp button of an air-suspension remote), and the continuous range
    also covers the dock heights (-60..+80 mm); ``"relative"`` steps through the
    presets only.

    ## Observation Space

    Only what the suspension ECU can know. ``obs_mode="features"`` (default): a
    ``Box`` of 29 float32 with finite bounds. For each ECU sensor (rear-left level
    [mm] and left and right rear bellows gauge pressure [bar], each sampled at the ADC
    rate of ``signal_chain`` and quantised to its resolution: 100 Hz, 0.1 mm and
    0.1 kPa for ``"spec"``): last value, mean over the short (1 s) and long (10 s)
    window, standard deviation over both, and the RMS of the 0.5-5 Hz band-passed
    signal over both (the causal form of the estimator's Method 2 index). Then: vehicle
    speed [m/s] (CCVS1, 1/256 km/h), its change over the last 1 s [m/s], the
    commanded level [mm], the ECU's filtered level [mm], the valve (-1 lowering,
    0 closed, +1 raising), a pulse decided but not yet started (0/1), the ECU in its
    hold-off (0/1), time since the last level change [s] (capped at 60).
    ``obs_mode="raw"``: the last ``raw_window`` seconds of the three quantised ADC
    signals (200 samples each by default) followed by the same 8 scalars.
    ``env.unwrapped.feature_names`` names every entry; the table below (from
    ``env.core.OBSERVATION``, the one table that also gives the space's bounds) lists
    the features-mode entries.

    ## Rewards

    ``reward = reward_scale * (w_aero * E_saved / 1 kJ - w_bump * hits
    - w_near * near_miss - w_change * level_change - w_air * air)``, every weighted term
    also in ``info`` (``reward_aero``, ``reward_bump``, ``reward_near_miss``,
    ``reward_level_change``, ``reward_air``), with

    * ``aero_energy_saved`` [J]: drag energy saved relative to normal level in the step,
      ``drag_per_10mm * (-h / 10 mm) * 0.5 rho CdA v^3 dt`` with ``h`` the true mean
      rear level [m] over the step (negative when raised: raising costs). No public
      drag-vs-ride-height figure exists; the frontal area alone gives about 0.25 % of
      drag per 10 mm (default ``drag_per_10mm=0.0025``; 0.001-0.005 is plausible).
      CdA 6 m^2, rho 1.188 kg/m^3 (VECTO reference) by default;
    * ``bump_hits``: new rear-axle bump-stop contacts in the step (rising edges of
      "any rear corner in contact"; the front axle does not level and is reported
      only as ``front_bump_contact``);
    * ``near_miss``: control periods (0.1 s) of the step in which the rear clearance
      to the bump stop fell below ``near_miss_margin`` (10 mm) without contact;
    * ``level_change``: the commanded level changed;
    * ``air_used`` [normal litres]: free air the valve fed in while raising.

    Default weights ``DEFAULT_WEIGHTS``: aero 1 per kJ, bump 5 per hit, near miss 0.05,
    level change 0.2, air 0.02 per NL. At 85 km/h, 40 mm lower saves about 39 J per
    step with a 6 m^2 CdA.

    ## Starting State

    The truck stands in its static equilibrium at normal level on a level lead-in at
    the route's start speed; the road roughness fades in over the first 40 m. The
    route (segments of 300-1200 m with class, speed target, slow speed wobble,
    acceleration 0.5 and braking 1 m/s^2 limits), the road realisation and the
    payload (``unladen``, ``part_load`` = 5 t kingpin, ``laden_40t``) are drawn from
    ``self.np_random``. ``reset(options={"route": name})`` replays a named frozen route
    (``truckroad_sim.env.FROZEN_ROUTES``: ``smooth``, ``rough``, held-out ``test-00``..
    ``test-11``), or a ``RouteSpec`` (or its dict) given directly.

    ## Episode End

    No termination: bump hits never end an episode. Truncation when the front axle
    reaches the route end (v0: ``route_length`` default 5 km, 2370-5609 steps of 0.1 s
    measured on the 12 v0 test routes; v1: drawn routes ``route_length`` default 3 km,
    the frozen v1 sets 2 km, 816-3303 control periods on those sets, i.e. 82-331 steps
    at the 1 s default: train 82-331, validation 83-142, test 82-293; the last step of a
    route may be shorter), after
    ``max_episode_steps`` if given, and when the simulation diverges (MuJoCo warning,
    non-finite values or a suspension extension beyond 1 m), then with
    ``info["sim_diverged"] = True``. A ``step()`` after truncation raises
    ``RuntimeError`` (call ``reset()``); the vector env autoresets on the next step
    (Gymnasium's ``NEXT_STEP``).

    ## RideHeight-v1 and RideHeightPreview-v1

    ``version="v1"`` (``gymnasium.make("TruckRoad/RideHeight-v1")``) changes the routes
    and the reward; spaces, ECU and physics are those of v0.

    *Routes* (:func:`~truckroad_sim.env.routes.sample_route_v1`): class segments
    (A-D, 150-900 m) and road-type speed segments (motorway 78-88 km/h, trunk 60-80,
    country 45-70, urban 25-50, roadworks 30-60) are drawn independently, so speed does
    not give the roughness away; potholes, expansion joints, speed bumps and railway
    crossings fall on the road types where they occur (the driver slows for the last
    two), urban roads and roadworks have stops of 5-40 s, and speed changes follow
    0.5 m/s^2 acceleration and 1 m/s^2 braking limits. Every route ends at a
    destination dock (a loading dock or a trailer to couple; ``RouteSpec.dock``):
    a quarter at normal height, the others -60..+80 mm from it, a dwell of 30-90 s.
    The truck must stand within 15 mm of the dock height there; until it does, the
    time is lost (the ``window`` cost). The dock is known ahead, as a dispatch system
    or navigation gives the destination: the observation carries ``dock_distance``
    [m] and ``dock_height`` [mm] after the 8 scalars (``dock_horizon``, default on
    in v1). A driver who presses the dock button on arrival waits for the ECU (3-9 s);
    the driving ECU is slow (5 s filter, 3 s pulses, 10 s hold-off), so an early
    change pays, but a raise beyond +60 mm is allowed only below 30 km/h and a
    lowered truck meets its bump stops sooner. Episodes draw a fresh route from
    ``np_random`` (``route_set="random"``) or one of the 200 frozen training routes
    (``route_set="train"``); the frozen ``validation`` (16) and ``test`` (40) sets,
    ``reset(options={"route": "v1-test-007"})``, are for tuning and evaluation only.

    *Costs* (``COST_UNITS``), each in ``info`` in its unit before weighting
    (``cost_<term>``) and weighted (``reward_<term>``); the reward is the sum of the
    ``reward_<term>`` entries, ``-reward_scale * sum(weight * cost)``:

    * ``aero`` [MJ]: aero energy relative to normal level (negative when lowered);
    * ``compressor`` [MJ]: compressor work for the air fed in while raising, priced
      by the truck's air-system model (``vehicle.air.compressor_work``: isentropic
      compression of free air to ``reservoir_pressure``, the governor's 13.5 bar
      absolute cut-out, overall ``compressor_efficiency`` 0.6): 648 J per normal
      litre (until the dock revision the env used its own isothermal price, 509 J);
    * ``bump`` and ``rebound`` [kN s]: impulse of the rear bump stops and rebound stops;
    * ``lift_off`` [s]: tyre lift-off time, summed over the four wheels;
    * ``comfort`` [m^2/s^3]: integral of the squared ISO 2631-1 Wk-weighted vertical
      acceleration at the driver's seat mount (its RMS over a run is
      ``sqrt(sum / duration)``);
    * ``window`` [s]: time the true rear level is outside the height window: standing
      at the route's dock, farther than ``ramp_tolerance`` (15 mm) from the dock
      height; driving faster than ``window_speed`` (30 km/h), outside
      ``window_low..window_high`` (-60..+60 mm); slower (manoeuvring) or standing in
      traffic, never;
    * ``level_change`` [1]: changes of the commanded level.

    *Default weights* (``DEFAULT_WEIGHTS_V1``, euros per unit; ``reward_scale=100``
    makes the reward euro cents; override any with ``weights={...}``):
    aero 0.108 EUR/MJ (diesel 1.50 EUR/l, 35.9 MJ/l, engine 42 % and driveline 92 %
    efficient: 1 MJ at the wheels costs 0.108 EUR); compressor 0.100 EUR/MJ (the
    compressor is driven off the crankshaft: no driveline loss); bump and rebound
    0.01 EUR per kN s (a judgement: a hard stop strike of about 1 kN s is priced like
    0.1 MJ of aero energy, which lowering by 40 mm saves in about 3.5 min at 85 km/h;
    it stands for wear and fatigue of stops, axle and frame); lift-off 0.01 EUR per
    wheel-second (grip lost; mostly set by the road, not the level); comfort 1e-4 EUR
    per m^2/s^3 (an hour at a_w = 1 m/s^2, "uncomfortable" in ISO 2631-1's annex,
    costs 0.36 EUR); window 0.01 EUR/s (time lost at a dock or coupling); level change
    0.001 EUR (valve wear). They are value judgements; a fleet sets its own.

    ``TruckRoad/RideHeightPreview-v1`` adds ``preview_points`` (20) road heights [mm],
    the mean of both tracks at 1.5..30 m ahead of the front axle (``preview_range``)
    with Gaussian noise (``preview_noise`` 3 mm) and dropouts (``preview_dropout``
    10 %, reading 0 with a 0 flag), as a camera or lidar would give, followed by the
    20 valid flags; points beyond the road end are invalid. The noise comes from the
    episode's ``np_random``.

    ## Arguments

    ``gymnasium.make("TruckRoad/RideHeight-v0", **kwargs)`` with the fields of
    :class:`EnvConfig`: ``version`` (``"v0"``, ``"v1"``), ``route_length`` [m],
    ``route_set`` (v1: ``"random"`` or ``"train"``), ``max_episode_steps`` (agent
    steps), ``decision_period`` [s] (a whole number of 0.1 s control periods; default
    v0 0.1, v1 1.0),
    ``payloads``, ``class_probs``,
    ``class_speeds`` [km/h], ``segment_length`` [m], ``speed_wobble``, ``action_type``,
    ``levels`` (preset names, ``"<n> mm"`` or metres), ``obs_mode``, ``signal_chain``
    (``"spec"`` or ``"thesis_observed"``), ``short_window``/``long_window``/
    ``raw_window`` [s], ``drag_area`` [m^2], ``air_density`` [kg/m^3],
    ``drag_per_10mm`` [-], ``near_miss_margin`` [m], ``lookahead`` [m] (of
    ``info["class_ahead"]``, the oracle's knowledge), ``weights``, ``reward_scale``,
    ``reservoir_pressure`` [Pa], ``compressor_efficiency``, ``window_low``/
    ``window_high``/``ramp_tolerance`` [m], ``window_speed`` [m/s], ``dock_horizon``
    (default: on in v1), ``preview_range`` [m], ``preview_points``,
    ``preview_noise`` [m], ``preview_dropout``, ``ecu_hold_by_mode`` (default off, as
    every published result: True lets the ECU at standstill wait only its standstill
    hold after a pulse decided while driving, ``vehicle.params.Ecu.hold_by_mode``),
    ``width``/``height`` of ``rgb_array`` frames [px]; and ``render_mode`` (``None`` or
    ``"rgb_array"``). Unknown or invalid arguments raise an error naming them.

    ## Info

    Every step: ``x`` front-axle position [m], ``speed`` [m/s], ``level`` true rear
    level [m], ``level_command`` [m], ``drag_energy`` [J], ``aero_energy_saved`` [J],
    ``bump_hits``, ``bump_contact_time`` [s], ``bump_impulse`` [N s],
    ``front_bump_contact``, ``min_clearance`` [m], ``near_miss``, ``level_change``,
    ``air_used`` [NL], ``road_class`` (index into ``A..E`` at the front axle),
    ``class_ahead`` (roughest class from the rear axle to ``lookahead`` ahead; ground
    truth, not an observation), the reward terms and ``sim_diverged``.

    ## Version History

    * v0: initial version (semantics unchanged since: class-coupled speeds, rewards per
      kJ saved and per bump hit). Since the one truck core, episodes start from
      ``sim.static_state_on_road`` (the same state on v0's level lead-in) and the
      info also carries the v1 cost quantities (``rebound_impulse``, ``lift_off_time``,
      ``seat_wk_energy``, ``window_time``, ``compressor_energy``); ``bump_impulse``
      counts only the bump stop (the tendon sensor also carried the rebound stop).
    * v1: routes that hide the answer, costs in units, frozen train/validation/test
      sets, optional road preview (``RideHeightPreview-v1``).
    * v1, dock (before any v1 result was published as won): every v1 route ends at a
      destination dock with a height, observed ahead (``dock_distance``,
      ``dock_height``) and commanded by a fifth discrete action; the ramp window
      applies at the dock only (a traffic stop asks no height; before, every
      standstill asked for normal level +-15 mm) and the driving window only above
      ``window_speed``. The routes' roads, speeds, events and stops are unchanged (the
      dock is drawn last).
    * ``decision_period`` (both versions; default v0 0.1 s, v1 1 s): one agent step is
      that many control periods, rewards and info terms summed; ``info["near_miss"]``
      counts control periods, ``reset`` info ``n_steps`` counts agent steps.
    * Integrator: the env runs the model's own RK4 at 2 ms (as ``simulate()``), no
      longer a pinned implicitfast at 1 ms; the road is fed at mid-step and lift-off
      judged from the tyre force at the record instant, as ``simulate()`` does.
      Measured against the former implicitfast 1 ms on the first 6 validation routes
      (v1, 1 s steps, fixed levels): return per route at normal level -12.97 vs
      -12.91 ct (-0.5 %, at most 0.37 ct on one route), at -40 mm -39.13 vs -39.39 ct
      (+0.7 %); comfort -1.7 %, lift-off +1.3 to +1.8 %, bump impulse at -40 mm
      -1.6 %, aero and compressor energy within 0.1 % at -40 mm.
      The roughness-inhibited rule's thresholds were re-derived on the RK4 model.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: None or 'rgb_array'")
        self.render_mode = render_mode
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.core = TruckCore(1, self.config.core(), nthread=1)
        self._logic = EnvLogic(self.config, self.core)
        self.observation_space = self._logic.observation_space
        self.action_space = self._logic.action_space
        self.feature_names = self._logic.feature_names
        self.level_values = self._logic.level_values
        # lowest and highest level [m] the continuous action's -1..1 maps onto
        self.level_span = self._logic.span
        self._ids = np.zeros(1, dtype=np.int64)
        self._index = np.array([self._logic.normal_index])
        self._route: Route | None = None
        self._ended = False
        self._renderer: Any = None

    @property
    def route(self) -> Route | None:
        """The current route."""
        return self._route

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        route = self._logic.route(self.np_random, options)
        self._route = route
        self._index[0] = self._logic.normal_index
        self.core.reset_truck(
            0, route, float(self.level_values[self._logic.normal_index]), self.np_random
        )
        self._ended = False
        return self.core.observe(self._ids, self.config.obs_mode)[0], reset_info(
            route, self.core.periods
        )

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._route is None:
            raise RuntimeError("call reset() before step()")
        if self._ended:
            raise RuntimeError(
                "the episode has ended (truncated at the route end, max_episode_steps or a "
                "diverged simulation): call reset() before step()"
            )
        core = self.core
        tgt, idx = self._logic.targets(self._logic.actions(action, 1), self._index, self._ids)
        changed = np.abs(tgt - core.target[self._ids]) > 5e-4
        self._index[:] = idx
        core.since_change[self._ids] = np.where(changed, 0.0, core.since_change[self._ids])
        out = core.step(tgt, self._ids)
        total, terms = self._logic.reward(out, changed)
        info = step_infos(out, terms, tgt, changed, 0)
        obs = core.observe(self._ids, self.config.obs_mode)[0]
        truncated = bool(self._logic.truncated(out, self._ids)[0])
        self._ended = truncated
        return obs, float(total[0]), False, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from truckroad_sim.env.render import render_frame

        if self._renderer is None:
            from truckroad_sim.env.render import FrameRenderer

            self._renderer = FrameRenderer(self.config.width, self.config.height)
        return render_frame(self._renderer, self.core, 0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        st = self.__dict__.copy()
        st["_renderer"] = None  # GL contexts do not pickle; made again on demand
        return st


RideHeightEnv.__doc__ = (RideHeightEnv.__doc__ or "") + (
    "\n    ## Observation table (features mode)\n\n"
    + "\n".join("    " + line for line in observation_doc().splitlines())
    + "\n"
)

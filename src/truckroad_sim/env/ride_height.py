"""``TruckRoad/RideHeight-v0``: choose the chassis ride height from what the ECU sees."""

from __future__ import annotations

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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from truckroad_sim.env.core import PAYLOADS, CoreConfig, TruckCore, truck_model
from truckroad_sim.env.routes import (
    CLASSES,
    DEFAULT_CLASS_PROBS,
    DEFAULT_CLASS_SPEEDS,
    Route,
    RouteSpec,
    frozen_route,
    realise,
    sample_route,
)
from truckroad_sim.vehicle.ecu import resolve_level

__all__ = ["DEFAULT_LEVELS", "DEFAULT_WEIGHTS", "EnvConfig", "RideHeightEnv"]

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


@dataclass(frozen=True)
class EnvConfig:
    """All constructor arguments of the environment but ``render_mode`` (JSON-able)."""

    route_length: float = 5000.0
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
    signal_chain: str = "spec"
    short_window: float = 1.0
    long_window: float = 10.0
    raw_window: float = 2.0
    drag_area: float = 6.0
    air_density: float = 1.188
    drag_per_10mm: float = 0.0025
    near_miss_margin: float = 0.010
    lookahead: float = 300.0
    weights: dict[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    reward_scale: float = 1.0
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
        for key in ("payloads", "levels", "segment_length"):
            if key in kw:
                kw[key] = tuple(kw[key])
        if "class_speeds" in kw:
            kw["class_speeds"] = {k: tuple(v) for k, v in dict(kw["class_speeds"]).items()}
        if "weights" in kw:
            kw["weights"] = {**DEFAULT_WEIGHTS, **dict(kw["weights"])}
        cfg = cls(**kw)
        if cfg.action_type not in ("discrete", "relative", "continuous"):
            raise ValueError(f"action_type {cfg.action_type!r}: discrete, relative or continuous")
        if cfg.obs_mode not in ("features", "raw"):
            raise ValueError(f"obs_mode {cfg.obs_mode!r}: features or raw")
        for p in cfg.payloads:
            if p not in PAYLOADS:
                raise ValueError(f"payload {p!r}: use one of {', '.join(PAYLOADS)}")
        if set(cfg.weights) - set(DEFAULT_WEIGHTS):
            raise ValueError(f"weights: known terms are {sorted(DEFAULT_WEIGHTS)}")
        return cfg

    def core(self) -> CoreConfig:
        """The simulation core's part of the configuration."""
        return CoreConfig(
            signal_chain=self.signal_chain,
            short_window=self.short_window,
            long_window=self.long_window,
            raw_window=self.raw_window,
            drag_area=self.drag_area,
            air_density=self.air_density,
            drag_per_10mm=self.drag_per_10mm,
            near_miss_margin=self.near_miss_margin,
            lookahead=self.lookahead,
        )


class _Logic:
    """What the single and the vector env share: spaces, actions, rewards, routes."""

    def __init__(self, cfg: EnvConfig, core: TruckCore) -> None:
        self.cfg, self.core = cfg, core
        ecu = truck_model("unladen").params.ecu
        self.level_values = np.array(sorted(resolve_level(v, ecu) for v in cfg.levels))
        self.normal_index = int(np.argmin(np.abs(self.level_values)))
        lo, hi = core.bounds(cfg.obs_mode)
        self.observation_space = spaces.Box(lo, hi, dtype=np.float32)
        self.feature_names = core.feature_names(cfg.obs_mode)
        if cfg.action_type == "discrete":
            self.action_space: spaces.Space = spaces.Discrete(self.level_values.size)
        elif cfg.action_type == "relative":
            self.action_space = spaces.Discrete(3)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def targets(self, actions: np.ndarray, index: np.ndarray, current: np.ndarray) -> tuple:
        """(target [m], new preset index) per truck for ``actions``."""
        lv = self.level_values
        if self.cfg.action_type == "discrete":
            idx = np.asarray(actions, dtype=np.int64).reshape(-1)
            return lv[idx], idx
        if self.cfg.action_type == "relative":
            idx = np.clip(
                index + np.asarray(actions, dtype=np.int64).reshape(-1) - 1, 0, lv.size - 1
            )
            return lv[idx], idx
        a = np.clip(np.asarray(actions, dtype=float).reshape(-1), -1.0, 1.0)
        # Continuous command between the lowest and highest preset, 1 mm steps.
        tgt = np.round((lv[0] + 0.5 * (a + 1.0) * (lv[-1] - lv[0])) * 1e3) * 1e-3
        return tgt, np.argmin(np.abs(lv[None, :] - tgt[:, None]), axis=1)

    def reward(self, out: dict[str, np.ndarray], changed: np.ndarray) -> tuple[np.ndarray, dict]:
        """Total reward and its weighted terms (scaled) per truck."""
        w, s = self.cfg.weights, self.cfg.reward_scale
        terms = {
            "reward_aero": s * w["aero"] * out["aero_energy_saved"] * 1e-3,
            "reward_bump": -s * w["bump"] * out["bump_hits"],
            "reward_near_miss": -s * w["near_miss"] * out["near_miss"],
            "reward_level_change": -s * w["level_change"] * changed,
            "reward_air": -s * w["air"] * out["air_used"],
        }
        total = sum(terms.values())
        return total, terms

    def route(self, rng: np.random.Generator, options: Mapping[str, Any] | None) -> Route:
        """The route of a new episode: ``options["route"]`` or one drawn from ``rng``."""
        opt = dict(options or {})
        spec = opt.get("route")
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
            d = dict(spec)
            d["segments"] = tuple(tuple(s) for s in d["segments"])
            spec = RouteSpec(**d)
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
    "front_bump_contact",
    "min_clearance",
    "near_miss",
    "air_used",
    "road_class",
    "class_ahead",
)


def step_infos(
    out: dict[str, np.ndarray],
    terms: dict[str, np.ndarray],
    target: np.ndarray,
    changed: np.ndarray,
    j: int,
) -> dict[str, Any]:
    """The info dict of truck ``j`` of a core step (Python scalars)."""
    info: dict[str, Any] = {}
    for key in _STEP_INFO:
        val = out[key][j]
        info[key] = (
            bool(val) if val.dtype == bool else (int(val) if val.dtype.kind == "i" else float(val))
        )
    info["level_command"] = float(target[j])
    info["level_change"] = bool(changed[j])
    for key, val in terms.items():
        info[key] = float(val[j])
    info["sim_diverged"] = bool(out["sim_diverged"][j])
    return info


def reset_info(route: Route) -> dict[str, Any]:
    """Info of ``reset``."""
    return {
        "route": route.spec.name,
        "payload": route.spec.payload,
        "route_length": float(route.spec.length),
        "n_steps": int(route.n_steps),
        "road_class": int(route.class_index[0]),
    }


class RideHeightEnv(gym.Env):
    """Ride-height selection for an air-suspended 4x2 truck tractor.

    ## Description

    A tractor drives a route whose ISO 8608 road class changes along the way (A-E at
    road speeds; the rough classes D and E only slowly, class C also fast). Every 0.1 s
    the agent commands the target level of the rear air suspension; the truck's own
    level controller (ECU: 5 s filtered level, 8 mm dead band, valve flow 10 mm/s up,
    15 mm/s down, 0.15 s dead time, hold-off after each pulse) carries it out. Lower
    is less aerodynamic drag; but the rear axle has only 75 mm of travel from normal
    level to its bump stops, so lowering on a rough road makes the axle hit them.
    The physics is the project's 7-DOF MuJoCo truck (``truckroad_sim.vehicle``) at 1 ms,
    road fed per substep from C (``mujoco.batch``), the ECU in numpy between steps.

    ## Action Space

    ``action_type="discrete"`` (default): ``Discrete(len(levels))``, the index of the
    target among ``levels`` sorted from lowest to highest; default
    ``("-40 mm", "NL2" = -25 mm, "normal" = 0, "NL3" = +40 mm)`` relative to normal
    level 1. ``"relative"``: ``Discrete(3)``, 0 one preset lower, 1 hold, 2 one higher.
    ``"continuous"``: ``Box(-1, 1, (1,))`` mapped linearly onto the lowest..highest
    preset, rounded to 1 mm.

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
    ``env.unwrapped.feature_names`` names every entry.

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
    * ``near_miss``: the rear clearance to the bump stop fell below
      ``near_miss_margin`` (10 mm) in the step without contact;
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
    reaches the route end (``route_length``, default 5 km: 2000-3500 steps), and when
    the simulation diverges (MuJoCo warning, non-finite values or a suspension
    extension beyond 1 m), then with ``info["sim_diverged"] = True``.

    ## Arguments

    ``gymnasium.make("TruckRoad/RideHeight-v0", **kwargs)`` with the fields of
    :class:`EnvConfig`: ``route_length`` [m], ``payloads``, ``class_probs``,
    ``class_speeds`` [km/h], ``segment_length`` [m], ``speed_wobble``, ``action_type``,
    ``levels`` (preset names, ``"<n> mm"`` or metres), ``obs_mode``, ``signal_chain``
    (``"spec"`` or ``"thesis_observed"``), ``short_window``/``long_window``/
    ``raw_window`` [s], ``drag_area`` [m^2], ``air_density`` [kg/m^3],
    ``drag_per_10mm`` [-], ``near_miss_margin`` [m], ``lookahead`` [m] (of
    ``info["class_ahead"]``, the oracle's knowledge), ``weights``, ``reward_scale``,
    ``width``/``height`` of ``rgb_array`` frames [px]; and ``render_mode``
    (``None`` or ``"rgb_array"``).

    ## Info

    Every step: ``x`` front-axle position [m], ``speed`` [m/s], ``level`` true rear
    level [m], ``level_command`` [m], ``drag_energy`` [J], ``aero_energy_saved`` [J],
    ``bump_hits``, ``bump_contact_time`` [s], ``bump_impulse`` [N s],
    ``front_bump_contact``, ``min_clearance`` [m], ``near_miss``, ``level_change``,
    ``air_used`` [NL], ``road_class`` (index into ``A..E`` at the front axle),
    ``class_ahead`` (roughest class from the rear axle to ``lookahead`` ahead; ground
    truth, not an observation), the reward terms and ``sim_diverged``.

    ## Version History

    * v0: initial version.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}: None or 'rgb_array'")
        self.render_mode = render_mode
        self.config = EnvConfig.from_kwargs(**kwargs)
        self.core = TruckCore(1, self.config.core(), nthread=1)
        self._logic = _Logic(self.config, self.core)
        self.observation_space = self._logic.observation_space
        self.action_space = self._logic.action_space
        self.feature_names = self._logic.feature_names
        self.level_values = self._logic.level_values
        self._ids = np.zeros(1, dtype=np.int64)
        self._index = np.array([self._logic.normal_index])
        self._route: Route | None = None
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
        self.core.reset_truck(0, route, float(self.level_values[self._logic.normal_index]))
        return self.core.observe(self._ids, self.config.obs_mode)[0], reset_info(route)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self._route is None:
            raise RuntimeError("call reset() before step()")
        core = self.core
        tgt, idx = self._logic.targets(np.asarray(action)[None], self._index, core.target)
        changed = np.abs(tgt - core.target[self._ids]) > 5e-4
        self._index[:] = idx
        core.since_change[self._ids] = np.where(changed, 0.0, core.since_change[self._ids])
        out = core.step(tgt, self._ids)
        total, terms = self._logic.reward(out, changed)
        info = step_infos(out, terms, tgt, changed, 0)
        obs = core.observe(self._ids, self.config.obs_mode)[0]
        truncated = bool(core.step_i[0] >= core.n_steps[0] or out["sim_diverged"][0])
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

    # Kept for introspection by the baselines and the evaluation.
    @property
    def class_names(self) -> Sequence[str]:
        """ISO class letters indexed by ``info["road_class"]``."""
        return CLASSES

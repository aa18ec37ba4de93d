"""Step-wise simulation core of the ride-height environment: N trucks in one batch.

The single environment is this core with ``n = 1``; the vector environment is the same
core with ``n = num_envs``. Both therefore run identical arithmetic per truck, which is
what makes the vector env bit-identical to a ``SyncVectorEnv`` of single envs.

One agent step (``decision_period``, a whole number of 0.1 s control periods) is in
general one ``mujoco.batch.Batch.rollout`` call for all trucks (500 physics steps of the
model's own RK4 at 2 ms for 1 s, the integrator ``simulate()`` uses), the road fed at
mid-step as ``simulate()`` feeds it to RK4. The ECU still samples every 10 ms and the
costs are taken per physics step; the rollout is speculative: it runs with the valve
plan known at the start of the agent step, and if the ECU then decides a pulse that
starts inside it, the trucks concerned continue from the state recorded at the pulse
start (bit-identical to having known the pulse: the costs of a schedule are the same at
0.1 s and at 1 s per agent step, ``tests/test_env.py``). The truck is driven through the same
pieces as :func:`truckroad_sim.sim.simulate` (:mod:`truckroad_sim.sim.truck`): the road
lookup under each tyre contact, the bellows pressure, the divergence rule, and the level
controller vectorised over trucks (:class:`ChunkLevelController`, the rule of
``vehicle.ecu.LevelController`` as ``sim.truck.VectorLevelController`` has it, over a
whole agent step); every episode starts from
:func:`~truckroad_sim.sim.static_state_on_road`. At a fixed commanded level an episode
reproduces ``simulate()`` on the same road and speed (``tests/test_env.py``). Between
calls, numpy (vectorised over the trucks) computes

* the ECU's view of its sensors: the rear-left level sensor and both rear bellows
  pressures sampled at the ADC rate and quantised as the signal-chain preset says,
  the vehicle speed quantised as CCVS1 (1/256 km/h);
* the features of the observation (:data:`OBSERVATION` is their one table: names,
  units, bounds), and the cost terms from the ground truth.
"""

from __future__ import annotations

import numbers
import os
import sys

# Headless machines (no display): MuJoCo picks its GL backend when it is first
# imported, so choose EGL before that happens unless the user chose one. Here, not only
# in ride_height: importing env.vector or env.sb3 first imports this module first.
if (
    "mujoco" not in sys.modules
    and "MUJOCO_GL" not in os.environ
    and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
):
    os.environ["MUJOCO_GL"] = "egl"
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any

import mujoco
import mujoco.batch
import numpy as np
import scipy.signal

from truckroad_sim.env.routes import PAYLOADS, Route
from truckroad_sim.sensors import chain_preset
from truckroad_sim.sim.equilibrium import static_state_on_road
from truckroad_sim.sim.truck import (
    DIVERGED_EXTENSION,
    VectorLevelController,
    bellows_pressure,
    road_heights,
)
from truckroad_sim.vehicle import Masses, TruckModel, VehicleParams, build_model, preset
from truckroad_sim.vehicle.air import GAS_CONSTANT_AIR, AirSupply, compressor_work
from truckroad_sim.vehicle.ecu import hold_end

__all__ = [
    "DOCK_FAR",
    "DOCK_REACH",
    "OBSERVATION",
    "PAYLOADS",
    "CoreConfig",
    "ObsEntry",
    "TruckCore",
    "decision_periods",
    "observation_table",
    "truck_model",
    "wk_sos",
]

#: Sensors the ECU reads: rear-left level [mm] and rear bellows gauge pressures [bar].
SENSORS = ("level", "pressure_left", "pressure_right")
_CORNERS = ("front_left", "front_right", "rear_left", "rear_right")
_SINCE_CAP = 60.0
_SUPPLY = AirSupply()
#: A truck standing within this distance of its dock [m] is at the dock.
DOCK_REACH = 0.5
#: Cap of the dock distance observation [m].
DOCK_FAR = 5000.0


@dataclass(frozen=True)
class ObsEntry:
    """One observation entry: ``name``, ``unit``, finite bounds and what it is."""

    name: str
    unit: str
    low: float
    high: float
    doc: str


def _sensor_entries() -> tuple[ObsEntry, ...]:
    per = {
        "level": ("mm", -200.0, 200.0, "rear-left level sensor"),
        "pressure_left": ("bar", -2.0, 30.0, "left rear bellows gauge pressure"),
        "pressure_right": ("bar", -2.0, 30.0, "right rear bellows gauge pressure"),
    }
    out = []
    for s in SENSORS:
        unit, a, b, what = per[s]
        span = b - a
        out += [
            ObsEntry(f"{s}_last", unit, a, b, f"{what}, last ADC sample"),
            ObsEntry(f"{s}_mean_short", unit, a, b, f"{what}, mean over the short window"),
            ObsEntry(f"{s}_mean_long", unit, a, b, f"{what}, mean over the long window"),
            ObsEntry(f"{s}_std_short", unit, 0.0, span, f"{what}, std over the short window"),
            ObsEntry(f"{s}_std_long", unit, 0.0, span, f"{what}, std over the long window"),
            ObsEntry(
                f"{s}_bprms_short", unit, 0.0, span, f"{what}, RMS of the band-passed signal, short"
            ),
            ObsEntry(
                f"{s}_bprms_long", unit, 0.0, span, f"{what}, RMS of the band-passed signal, long"
            ),
        ]
    return tuple(out)


#: Scalars at the end of every observation.
SCALAR_ENTRIES: tuple[ObsEntry, ...] = (
    ObsEntry("speed", "m/s", 0.0, 60.0, "vehicle speed as CCVS1 carries it (1/256 km/h)"),
    ObsEntry("speed_change", "m/s", -20.0, 20.0, "speed change over the last 1 s"),
    ObsEntry("level_command", "mm", -200.0, 200.0, "commanded level"),
    ObsEntry("level_filtered", "mm", -200.0, 200.0, "the ECU's filtered level"),
    ObsEntry("valve", "-", -1.0, 1.0, "valve: -1 lowering, 0 closed, +1 raising"),
    ObsEntry("valve_pending", "-", 0.0, 1.0, "a pulse decided but not yet started (0/1)"),
    ObsEntry("ecu_busy", "-", 0.0, 1.0, "the ECU in its hold-off (0/1)"),
    ObsEntry("time_since_change", "s", 0.0, _SINCE_CAP, "time since the last level change"),
)

#: The features-mode observation (``obs_mode="features"``, no preview): one table
#: that gives the space's bounds, :meth:`TruckCore.observe`'s order and the docs.
OBSERVATION: tuple[ObsEntry, ...] = _sensor_entries() + SCALAR_ENTRIES


#: Dock entries (``dock_horizon``): the route's destination as navigation knows it.
DOCK_ENTRIES: tuple[ObsEntry, ...] = (
    ObsEntry(
        "dock_distance",
        "m",
        0.0,
        DOCK_FAR,
        "distance of the front axle to the dock "
        f"(capped at {DOCK_FAR:.0f}; the cap when the route has none)",
    ),
    ObsEntry("dock_height", "mm", -200.0, 200.0, "dock height relative to normal level"),
)


def observation_table(
    mode: str, raw_samples: int = 200, preview_points: int = 0, dock: bool = False
) -> tuple[ObsEntry, ...]:
    """The observation entries of ``mode`` (``features`` or ``raw``), the dock entries
    (``dock``) and a preview."""
    if mode == "features":
        head = _sensor_entries()
    elif mode == "raw":
        per = {"level": ("mm", -200.0, 200.0), "pressure_left": ("bar", -2.0, 30.0)}
        per["pressure_right"] = per["pressure_left"]
        head = tuple(
            ObsEntry(f"{s}_{j}", per[s][0], per[s][1], per[s][2], f"{s} ADC sample {j}")
            for s in SENSORS
            for j in range(raw_samples)
        )
    else:
        raise ValueError(f"obs_mode {mode!r}: features or raw")
    prev = tuple(
        ObsEntry(
            f"preview_{j}",
            "mm",
            -200.0,
            200.0,
            f"previewed road height ahead, point {j} (0 where dropped out or beyond range)",
        )
        for j in range(preview_points)
    ) + tuple(
        ObsEntry(f"preview_valid_{j}", "-", 0.0, 1.0, f"preview point {j} valid (0/1)")
        for j in range(preview_points)
    )
    return head + SCALAR_ENTRIES + (DOCK_ENTRIES if dock else ()) + prev


def observation_doc(entries: tuple[ObsEntry, ...] = OBSERVATION) -> str:
    """The observation table as reStructuredText-ish lines (for docstrings and docs)."""
    lines = [f"{'index':>5s}  {'name':24s} {'unit':5s} {'low':>7s} {'high':>7s}  meaning"]
    for i, e in enumerate(entries):
        lines.append(f"{i:5d}  {e.name:24s} {e.unit:5s} {e.low:7.1f} {e.high:7.1f}  {e.doc}")
    return "\n".join(lines)


def wk_sos(fs: float) -> np.ndarray:
    """ISO 2631-1 frequency weighting Wk (vertical, seated) as digital SOS at ``fs`` [Hz].

    Band limiting (0.4 Hz high-pass, 100 Hz low-pass, both Butterworth Q = 1/sqrt 2),
    acceleration-velocity transition (f3 = f4 = 12.5 Hz, Q4 = 0.63) and upward step
    (f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91), as the standard gives them
    (gain about 0.5 below 2 Hz, 1 at 4-10 Hz); bilinear transform (the 100 Hz band edge
    is prewarped).
    """
    w = lambda f: 2 * np.pi * f  # noqa: E731
    w1, w2, w3, w4, w5, w6 = (w(f) for f in (0.4, 100.0, 12.5, 12.5, 2.37, 3.35))
    q1 = q2 = 1 / np.sqrt(2)
    q4, q5, q6 = 0.63, 0.91, 0.91
    # prewarp the low-pass corner so the digital filter keeps the 100 Hz edge
    w2 = 2 * fs * np.tan(w2 / (2 * fs))
    num = np.polymul([1, 0, 0], [w2**2])  # high-pass s^2 ; low-pass w2^2
    den = np.polymul([1, w1 / q1, w1**2], [1, w2 / q2, w2**2])
    num = np.polymul(num, np.array([1, w3]) * (w4**2 / w3))
    den = np.polymul(den, [1, w4 / q4, w4**2])
    num = np.polymul(num, [1, w5 / q5, w5**2])
    den = np.polymul(den, [1, w6 / q6, w6**2])
    b, a = scipy.signal.bilinear(num, den, fs)
    return scipy.signal.tf2sos(b, a)


def _params(payload: str) -> VehicleParams:
    if payload == "part_load":
        return VehicleParams(name="part_load", masses=Masses(kingpin_load=5000.0))
    return preset(payload)


@lru_cache(maxsize=8)
def truck_model(payload: str) -> TruckModel:
    """Compiled truck of a payload preset (cached per process; models are read-only)."""
    if payload not in PAYLOADS:
        raise ValueError(f"unknown payload {payload!r}; use one of {', '.join(PAYLOADS)}")
    # The model's own integrator (the MJCF's RK4 at 2 ms), the one simulate() uses.
    return build_model(_params(payload))


@lru_cache(maxsize=64)
def _start_state(payload: str, heights: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Static state on the road heights at a route start and its sensordata (cached)."""
    tm = truck_model(payload)
    st = static_state_on_road(tm, np.array(heights))
    d = mujoco.MjData(tm.model)
    mujoco.mj_setState(tm.model, d, st, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    d.ctrl[tm.tyre_ctrl] = heights
    mujoco.mj_forward(tm.model, d)
    integ = mujoco.mjtState.mjSTATE_INTEGRATION
    row = np.empty(mujoco.mj_stateSize(tm.model, integ))
    mujoco.mj_getState(tm.model, d, row, integ)
    return row, np.array(d.sensordata)


def decision_periods(decision_period: Any, control_period: float, who: str = "") -> int:
    """Control periods in one agent step of ``decision_period`` [s]; a clear error unless
    it is a whole number (>= 1) of ``control_period`` [s]."""
    dp = decision_period
    # numpy scalars are numbers too; a bool is not a period (True would be 1 s)
    ok = (
        isinstance(dp, numbers.Real)
        and not isinstance(dp, (bool, np.bool_))
        and bool(np.isfinite(dp))
    )
    periods = round(dp / control_period) if ok else 0
    if not (ok and periods >= 1 and abs(periods * control_period - dp) <= 1e-9 * dp):
        raise ValueError(
            f"{who}decision_period {dp!r} s: give a whole number (>= 1) of control periods "
            f"of {control_period} s, e.g. 0.1, 0.5 or 1.0"
        )
    return periods


class ChunkLevelController(VectorLevelController):
    """:class:`~truckroad_sim.sim.truck.VectorLevelController` over a whole agent step.

    The same rule and state; :meth:`scan` consumes any number of samples at once (the
    filter as one ``lfilter`` per row, the decisions one vectorised pass per pulse) and
    returns the pulses it decided, so the core can simulate a whole agent step in one
    rollout and continue from the start of a pulse decided inside it. ``sample`` stays
    the reference: ``tests/test_env.py`` checks that both decide the same pulses.
    """

    _STATE = ("y", "busy", "p_start", "p_stop", "p_rate")

    def save(self, ids: np.ndarray) -> tuple[np.ndarray, ...]:
        """Copy of the controller state of trucks ``ids``."""
        return tuple(getattr(self, a)[ids].copy() for a in self._STATE)

    def restore(self, ids: np.ndarray, saved: tuple[np.ndarray, ...]) -> None:
        """Put back a state from :meth:`save`."""
        for a, v in zip(self._STATE, saved, strict=True):
            getattr(self, a)[ids] = v

    def scan(
        self, ids: np.ndarray, level: np.ndarray, steps: np.ndarray, moving: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
        """Consume raw level samples ``level`` [m] (len(ids), m) at ``steps``, as ``sample``.

        ``moving`` (len(ids), m) per sample. Returns the new pulses in order: entry ``t``
        is ``(mask, start, stop, rate)``, the ``t``-th pulse of the trucks in ``mask``.
        """
        ecu, valve = self.ecu, self.valve
        n = ids.size
        tau = np.where(moving, ecu.tau_drive, ecu.tau_standstill)
        # No sample at step 0 (the filter starts there): alpha 0 keeps y exactly.
        alpha = np.where(steps > 0, self.alpha[np.asarray(moving, dtype=np.intp)], 0.0)
        y0 = self.y[ids]
        y = np.empty_like(level)
        const = (alpha == alpha[:, :1]).all(axis=1)
        a0 = alpha[:, 0]
        groups = (
            [(a0[0], np.arange(n))]
            if const.all() and (a0 == a0[0]).all()
            else [(a, np.flatnonzero(const & (a0 == a))) for a in np.unique(a0[const])]
        )
        for a, g in groups:
            # y_j = a x_j + (1 - a) y_{j-1}: the same additions as ``sample``'s loop
            y[g], _ = scipy.signal.lfilter(
                [a], [1.0, -(1.0 - a)], level[g], axis=-1, zi=((1.0 - a) * y0[g])[:, None]
            )
        mixed = np.flatnonzero(~const)
        if mixed.size:
            prev = y0[mixed]
            for j in range(level.shape[1]):
                al = alpha[mixed, j]
                prev = al * level[mixed, j] + (1.0 - al) * prev
                y[mixed, j] = prev
        e = y - self.target[ids][:, None]
        db = np.where(moving, ecu.deadband_drive, ecu.deadband_standstill)
        hold = np.round(ecu.hold_factor * tau / self.dt).astype(np.int64)
        cand = (np.abs(e) > db) & (steps > 0)
        busy = self.busy[ids].copy()
        p_start, p_stop, p_rate = self.p_start[ids], self.p_stop[ids], self.p_rate[ids]
        rows = np.arange(n)
        out = []
        while True:
            until = hold_end(ecu, self.dt, busy[:, None], p_stop[:, None], moving)
            free = cand & (steps >= until)
            has = free.any(axis=1)
            if not has.any():
                break
            j = np.argmax(free, axis=1)
            ej = e[rows, j]
            raising = ej < 0
            speed = np.where(raising, valve.raise_rate, valve.lower_rate)
            dur = np.minimum(np.abs(ej) / speed, ecu.max_pulse)
            n_on = np.maximum(1, np.round(dur / self.dt).astype(np.int64))
            start = steps[rows, j] + self.dead
            stop = start + n_on
            rate = np.where(raising, self.rate_raise[ids], self.rate_lower[ids])
            p_start = np.where(has, start, p_start)
            p_stop = np.where(has, stop, p_stop)
            p_rate = np.where(has, rate, p_rate)
            busy = np.where(has, stop + hold[rows, j], busy)
            out.append((has, start, stop, rate))
        if level.shape[1]:
            self.y[ids] = y[:, -1]
        self.busy[ids] = busy
        self.p_start[ids], self.p_stop[ids], self.p_rate[ids] = p_start, p_stop, p_rate
        return out


@dataclass(frozen=True)
class CoreConfig:
    """Numbers of the core (see :class:`~truckroad_sim.env.RideHeightEnv` for meanings)."""

    control_period: float = 0.1
    #: One agent step [s]: a whole number of control periods.
    decision_period: float = 0.1
    signal_chain: str = "spec"
    short_window: float = 1.0
    long_window: float = 10.0
    raw_window: float = 2.0
    bandpass: tuple[float, float] = (0.5, 5.0)
    drag_area: float = 6.0
    air_density: float = 1.188
    drag_per_10mm: float = 0.0025
    near_miss_margin: float = 0.010
    lookahead: float = 300.0
    #: Pressure the compressor delivers to [Pa absolute] and its overall efficiency
    #: [-]: the truck's air system's (``vehicle.air.AirSupply``: governor cut-out
    #: 12.5 bar gauge, isentropic x mechanical efficiency 0.6).
    reservoir_pressure: float = _SUPPLY.cut_out + 101325.0
    compressor_efficiency: float = _SUPPLY.compressor_efficiency
    #: Height window: lowest and highest true rear level while driving faster than
    #: ``window_speed`` [m/s] (slower, as when manoeuvring, any level is allowed) [m],
    #: and the tolerance around the dock height while standing at a route's dock [m].
    window_low: float = -0.060
    window_high: float = 0.060
    window_speed: float = 30.0 / 3.6
    ramp_tolerance: float = 0.015
    #: Observe the route's dock (distance and height, as navigation gives them).
    dock_horizon: bool = False
    #: Road preview: range [m], number of points, noise std [m], dropout probability.
    preview_range: float = 0.0
    preview_points: int = 0
    preview_noise: float = 0.003
    preview_dropout: float = 0.1
    #: ``vehicle.params.Ecu.hold_by_mode`` for every truck: at standstill the ECU holds
    #: only its standstill filter's hold after a pulse (False: v0/v1 as published).
    ecu_hold_by_mode: bool = False


class TruckCore:
    """N trucks stepped together; per-truck state in arrays of leading size ``n``.

    Parameters
    ----------
    n : int
        Number of trucks.
    config : CoreConfig
    nthread : int
        Threads of the MuJoCo batch (0: all CPUs).
    """

    def __init__(self, n: int, config: CoreConfig, nthread: int = 1) -> None:
        self.n, self.cfg, self.nthread = n, config, nthread
        tm = truck_model("unladen")
        m = tm.model
        self.dt = dt = float(m.opt.timestep)
        self.nsub = nsub = round(config.control_period / dt)
        if abs(nsub * dt - config.control_period) > 1e-12 * nsub:
            raise ValueError("control_period must be a whole number of physics steps")
        self.periods = periods = decision_periods(config.decision_period, config.control_period)
        self.horizon = periods * nsub  # physics steps per agent step
        p = tm.params
        ecu = replace(p.ecu, hold_by_mode=config.ecu_hold_by_mode)
        self.ctl = ChunkLevelController(n, ecu, p.valve, dt)
        self.ecu_period = self.ctl.period
        if nsub % self.ecu_period:
            raise ValueError("control_period must be a whole number of ECU periods")
        self.nu = m.nu
        self.tyre_ctrl, self.valve_ctrl = tm.tyre_ctrl, tm.valve_ctrl
        sens = tm.sensor
        self.c_level = sens["level_rear_left"].start
        self.c_ext = np.array([sens[f"extension_{c}"].start for c in _CORNERS])
        self.c_bump = np.array([sens[f"bumpstop_force_{c}"].start for c in _CORNERS])
        self.c_tyre = np.array([sens[f"tyre_force_{c}"].start for c in _CORNERS])
        self.c_seat = sens["acc_seat_driver"].start + 2
        self.c_wheel = np.array([sens[f"wheel_{c}"].start for c in _CORNERS])
        # RK4 holds ctrl over a step: the road is fed at mid-step, as simulate() does,
        # and the tyre forces are re-evaluated at the record instant (see _advance).
        self.midpoint = m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        self.c_bf = np.array([sens[f"bellows_force_rear_{s}"].start for s in ("left", "right")])
        self.c_be = np.array([sens[f"bellows_extension_rear_{s}"].start for s in ("left", "right")])
        self.wb = p.geometry.wheelbase
        self.gap = p.bumpstop_rear.gap
        self.rebound_limit = p.bumpstop_rear.rebound_limit
        self.rebound_rate = p.bumpstop_rear.rebound_rate
        self.bellows = p.bellows
        self.gravity = float(-m.opt.gravity[2])
        lvl, prs = (
            chain_preset(config.signal_chain, "level"),
            chain_preset(config.signal_chain, "pressure"),
        )
        # The ECU samples at the ADC rate of the chain; it sees ADC-resolution values
        # (its own low-pass and the bus re-quantisation come after what it knows).
        self.adc_every = max(1, round(1.0 / (lvl.adc_rate * dt)))
        if nsub % self.adc_every:
            raise ValueError("control_period must be a whole number of ADC periods")
        self.res = np.array([lvl.resolution * 1e3, prs.resolution * 1e-5])  # mm, bar
        self._res3 = np.array([self.res[0], self.res[1], self.res[1]])[None, :, None]
        self.fs = 1.0 / (self.adc_every * dt)
        self.n_adc = nsub // self.adc_every
        for name in ("short_window", "long_window", "raw_window"):
            w = getattr(config, name)
            if not (isinstance(w, numbers.Real) and np.isfinite(w) and w * self.fs >= 0.5):
                raise ValueError(
                    f"{name} {w!r} s: give a finite window of at least one ADC sample "
                    f"({1.0 / self.fs:g} s at the {config.signal_chain!r} chain's rate)"
                )
        self.w_short = round(config.short_window * self.fs)
        self.w_long = round(config.long_window * self.fs)
        self.w_raw = round(config.raw_window * self.fs)
        # every window must fit: a short window longer than the long one would read a
        # shorter buffer and divide by its own length (a wrong mean, no error)
        self.w_buf = max(self.w_short, self.w_long, self.w_raw)
        self.sos = scipy.signal.butter(
            4, config.bandpass, btype="bandpass", fs=self.fs, output="sos"
        )
        self.zi_unit = scipy.signal.sosfilt_zi(self.sos)  # (nsec, 2)
        self.wk = wk_sos(1.0 / dt)
        self.wk_zi_unit = scipy.signal.sosfilt_zi(self.wk)
        # Compressor work per normal litre of free air raised into the bellows [J/NL]:
        # the truck's air-system model (isentropic compression from the atmosphere).
        p_atm = p.bellows.p_atm
        kg_per_nl = p_atm * 1e-3 / (GAS_CONSTANT_AIR * _SUPPLY.temperature)
        self.air_work = kg_per_nl * float(
            compressor_work(
                config.reservoir_pressure,
                p_atm,
                _SUPPLY.temperature,
                config.compressor_efficiency,
            )
        )
        self.preview_x = (
            np.linspace(
                config.preview_range / config.preview_points,
                config.preview_range,
                config.preview_points,
            )
            if config.preview_points
            else np.zeros(0)
        )

        self.batch = mujoco.batch.Batch(m, n, nthread=nthread)
        self.models: list[TruckModel] = [tm] * n
        self.batch.set_models([t.model for t in self.models])
        self.frac_ctrl = self._fractions(periods)
        self.ecu_rows = np.arange(0, self.horizon, self.ecu_period)
        self._sens_i = np.arange(len(SENSORS))
        self._all = np.arange(n)
        self.valve_dirty = True  # the valve columns of self.ctrl may be non-zero
        self.nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION)
        self.ctrl = np.zeros((n, self.horizon, m.nu))
        self.sd = np.empty((n, self.horizon, m.nsensordata))
        self.st = np.empty((n, self.horizon, self.nstate))
        self.routes: list[Route | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._alloc()

    # -- state ---------------------------------------------------------------------------

    def _alloc(self) -> None:
        n = self.n
        self.step_i = np.zeros(n, dtype=np.int64)  # control periods done
        self.decisions = np.zeros(n, dtype=np.int64)  # agent steps done
        self.k = np.zeros(n, dtype=np.int64)  # physics steps done
        self.n_steps = np.ones(n, dtype=np.int64)
        self.buf = np.zeros((n, len(SENSORS), self.w_buf))  # ADC samples (mm, bar)
        self.bp = np.zeros((n, len(SENSORS), self.w_buf))  # band-passed samples
        # filter states in the (rows, sections, 2) layout of _sosfilt_rows
        self.zi = np.zeros((n * len(SENSORS), self.sos.shape[0], 2))
        self.wk_zi = np.zeros((n, self.wk.shape[0], 2))
        self.v_hist = np.zeros((n, round(1.0 / self.cfg.control_period) + 1))
        self.since_change = np.zeros(n)
        self.in_contact = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self.v0 = np.zeros(n)  # free-air factor: 2 V0 [m^3] per unit of charge
        self.kt = np.zeros((n, 4))  # tyre stiffness [N/m] and static deflection [m]
        self.d0 = np.zeros((n, 4))
        self.tyre_damped = np.zeros(n, dtype=bool)
        self.has_dock = np.zeros(n, dtype=bool)  # the route ends at a dock
        self.dock_x = np.zeros(n)  # its front-axle position [m]
        self.dock_h = np.zeros(n)  # its height relative to normal level [m]
        self.x_front = np.zeros(n)  # front-axle position at the end of the last step [m]

    @property
    def target(self) -> np.ndarray:
        """Commanded level per truck [m] (the level controller's target)."""
        return self.ctl.target

    def reset_truck(
        self, i: int, route: Route, target: float, rng: np.random.Generator | None = None
    ) -> None:
        """Put truck ``i`` in its static state at the start of ``route``, ECU at ``target``.

        ``rng`` draws the preview noise and dropouts of this truck's episode.
        """
        tm = truck_model(route.spec.payload)
        if self.models[i] is not tm:
            self.models[i] = tm
            self.batch.set_models([t.model for t in self.models])
        self.routes[i] = route
        self.rngs[i] = rng
        dock = route.spec.dock
        self.has_dock[i] = bool(dock)
        self.dock_x[i], self.dock_h[i] = (dock[0], dock[1]) if dock else (0.0, 0.0)
        self.x_front[i] = route.x_ctrl[0]
        heights = road_heights(route, np.array([route.x_ctrl[0]]), self.wb)[0]
        row, sd0 = _start_state(route.spec.payload, tuple(float(h) for h in heights))
        self.batch.state[i] = row
        self.batch.warning[i] = 0
        dv = tm.derived
        self.step_i[i], self.k[i], self.n_steps[i] = 0, 0, route.n_steps
        self.decisions[i] = 0
        self.ctl.reset(
            i, float(sd0[self.c_level]), target, (dv.charge_rate_raise, dv.charge_rate_lower)
        )
        self.v0[i] = 2.0 * tm.params.bellows.volume
        tp = tm.params
        self.kt[i] = [tp.tyre_front.stiffness] * 2 + [tp.tyre_rear.stiffness] * 2
        self.d0[i] = [dv.tyre_deflection_front] * 2 + [dv.tyre_deflection_rear] * 2
        self.tyre_damped[i] = tp.tyre_front.damping != 0.0 or tp.tyre_rear.damping != 0.0
        x0 = self._adc(sd0[None, None, :])[0, :, 0]
        self.buf[i] = x0[:, None]
        self.bp[i] = 0.0
        nsens = len(SENSORS)
        # Band-pass in steady state for the constant initial signal (zero output).
        self.zi[i * nsens : (i + 1) * nsens] = self.zi_unit[None, :, :] * x0[:, None, None]
        self.wk_zi[i] = self.wk_zi_unit * float(sd0[self.c_seat])
        v = (route.x_ctrl[1] - route.x_ctrl[0]) / self.cfg.control_period
        self.v_hist[i] = _quantise_speed(v)
        self.since_change[i] = 0.0
        self.in_contact[i] = False
        self.diverged[i] = False

    def _adc(self, sd: np.ndarray) -> np.ndarray:
        """Quantised ECU samples (n, 3, m) [mm, bar] from sensordata rows (n, m, nsd)."""
        out = np.empty((sd.shape[0], len(SENSORS), sd.shape[1]))
        out[:, 0] = sd[:, :, self.c_level] * 1e3
        p = bellows_pressure(sd[:, :, self.c_bf], sd[:, :, self.c_be], self.bellows) * 1e-5
        out[:, 1:] = p.transpose(0, 2, 1)
        res = self._res3
        return np.round(out / res) * res

    # -- stepping ------------------------------------------------------------------------

    @property
    def n_decisions(self) -> np.ndarray:
        """Agent steps of each truck's episode (the last one may be shorter) [1]."""
        return -(-self.n_steps // self.periods)

    def step(self, target: np.ndarray, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Advance trucks ``ids`` by one agent step with commanded levels ``target`` [m].

        One agent step is ``decision_period`` (``periods`` control periods, fewer at the
        route end); the costs are summed over it.

        Returns
        -------
        dict of str to numpy.ndarray
            Per-step ground-truth quantities of the trucks ``ids`` (see the env's info).
        """
        left = self.n_steps[ids] - self.step_i[ids]
        per = np.clip(left, 1, self.periods)
        if (per == self.periods).all():
            return self._advance(target, ids, self.periods)
        # The last step of a route is shorter: one group per length (rare).
        outs, order = [], []
        for q in np.unique(per):
            sel = np.flatnonzero(per == q)
            outs.append(self._advance(target[sel], ids[sel], int(q)))
            order.append(sel)
        pos = np.argsort(np.concatenate(order), kind="stable")
        return {k: np.concatenate([o[k] for o in outs])[pos] for k in outs[0]}

    @staticmethod
    def _valve(
        known: tuple[np.ndarray, ...], k0: np.ndarray, h: int, plan: list[tuple[np.ndarray, ...]]
    ) -> np.ndarray | None:
        """Charge rate [1/s] on steps ``k0 .. k0 + h``: the pulse ``known`` at the start
        (start, stop, rate) and the new pulses of ``plan`` (mask, start, stop, rate); they
        never overlap (a pulse is decided only after the hold-off of the one before).
        None if the valve stays closed."""
        p_start, p_stop, p_rate = known
        if not plan and not ((p_stop > k0) & (p_start < k0 + h)).any():
            return None  # the valve stays closed
        steps = k0[:, None] + np.arange(h)[None, :]
        rate = np.where(
            (steps >= p_start[:, None]) & (steps < p_stop[:, None]), p_rate[:, None], 0.0
        )
        for use, start, stop, r in plan:
            on = use[:, None] & (steps >= start[:, None]) & (steps < stop[:, None])
            rate = np.where(on, r[:, None], rate)
        return rate

    def _advance(self, target: np.ndarray, ids: np.ndarray, periods: int) -> dict[str, np.ndarray]:
        """``periods`` control periods of trucks ``ids`` in (usually) one rollout."""
        cfg, nsub, dt = self.cfg, self.nsub, self.dt
        n, h = ids.size, periods * nsub
        ctl = self.ctl
        ctl.target[ids] = target
        k0 = self.k[ids]
        xs = np.empty((n, periods + 1))
        for j, i in enumerate(ids):
            s = self.step_i[i]
            xs[j] = self.routes[i].x_ctrl[s : s + periods + 1]
        dx = np.diff(xs, axis=1)
        # Front-axle positions per physics step (linear in time within each control
        # period): the road fed as ctrl (at mid-step for RK4, which holds ctrl over a
        # step, as simulate() does) and, for RK4, the record instants (end of a step).
        frac = self.frac_ctrl if periods == self.periods else None
        if frac is None:
            frac = self._fractions(periods)
        xq = (xs[:, :-1, None] + dx[:, :, None] * frac[None, :, :]).reshape(n, -1)
        road = np.empty((n, xq.shape[1], 4))
        for j, i in enumerate(ids):
            road_heights(self.routes[i], xq[j], self.wb, out=road[j])
        road = road.reshape(n, periods, -1, 4)
        everyone = n == self.n and h == self.horizon
        ctrl = self.ctrl if everyone else np.zeros((n, h, self.nu))
        sd = self.sd if everyone else np.empty((n, h, self.sd.shape[2]))
        st = self.st if everyone else np.empty((n, h, self.nstate))
        ctrl[:, :, self.tyre_ctrl] = road[:, :, :nsub].reshape(n, h, 4)
        # Speed per control period [m/s] as CCVS1 carries it; the ECU's driving/standstill
        # mode in a period follows the speed of the period before (the last one it knows).
        v = dx / cfg.control_period
        vq = _quantise_speed(v)
        v_known = np.concatenate([self.v_hist[ids, -1:], vq[:, :-1]], axis=1)
        rows = self.ecu_rows[: h // self.ecu_period]
        moving = np.repeat(v_known > ctl.ecu.standstill_speed, nsub // self.ecu_period, axis=1)
        warn0 = self.batch.warning[ids, :, 1].sum(axis=1)
        ecu0 = ctl.save(ids)

        # Speculative rollout: the whole step with the valve plan known at its start.
        # If the ECU then decides a pulse that starts inside the step, the trucks
        # concerned continue from the recorded state at the pulse start with the new
        # plan (bit-identical to having known it: the physics before is unchanged).
        vrate = self._valve(ecu0[2:], k0, h, [])
        if vrate is not None or self.valve_dirty or not everyone:
            ctrl[:, :, self.valve_ctrl] = 0.0 if vrate is None else vrate[..., None]
            if everyone:
                self.valve_dirty = vrate is not None
        spec = int(mujoco.mjtState.mjSTATE_CTRL)
        istate = mujoco.mjtState.mjSTATE_INTEGRATION
        record = ("sensordata", istate)
        sim_ids = None if n == self.n else ids

        def roll(a: int, b: int) -> None:
            """Physics steps ``a .. b`` of the agent step (records into sd and st)."""
            if a == 0 and b == h:
                self.batch.rollout(
                    h, ctrl, control_spec=spec, record=record, ids=sim_ids,
                    out={"sensordata": sd, istate: st},
                )  # fmt: skip
                return
            part = self.batch.rollout(
                b - a, np.ascontiguousarray(ctrl[:, a:b]), control_spec=spec, record=record,
                ids=sim_ids,
            )  # fmt: skip
            sd[:, a:b] = part["sensordata"]
            st[:, a:b] = part[istate]

        used = np.zeros(n, dtype=np.int64)  # new pulses in each truck's simulated plan
        split = self._split(ids, k0, h, moving[:, 0])
        if split:
            # The ECU is free and out of its dead band at the start (as after a target
            # change): it will decide a pulse at once, which would void most of a
            # speculative rollout. Roll up to the earliest start such a pulse can have,
            # decide there, then roll the rest with the pulses known.
            roll(0, split)
            r1 = rows[rows < split]
            x1 = sd[:, r1, self.c_level]
            new = ctl.scan(ids, x1, k0[:, None] + r1[None, :], moving[:, : r1.size])
            # Another truck's pulse may start before the split (decided early, with the
            # old plan simulated past its start): it stays unsimulated (used 0) and the
            # loop below re-runs that truck from its start.
            early = np.zeros(n, dtype=bool)
            for t, (mask, start, _stop, _rate) in enumerate(new):
                if t == 0:
                    early = mask & (start < k0 + split)
                used += mask & ~early & (start < k0 + h)
            plan = [(m & (t < used), *r) for t, (m, *r) in enumerate(new)]
            vrate = self._valve(ecu0[2:], k0, h, plan)
            if vrate is not None:
                ctrl[:, :, self.valve_ctrl] = vrate[..., None]
                self.valve_dirty = self.valve_dirty or everyone
            roll(split, h)
        else:
            roll(0, h)
        while True:
            warned = self.batch.warning[ids, :, 1].sum(axis=1) > warn0
            bad = warned | self._diverged(sd)
            ctl.restore(ids, ecu0)
            ecu_x = sd[:, rows, self.c_level]
            if bad.any():
                ecu_x = np.where(bad[:, None], 0.0, ecu_x)
            new = ctl.scan(ids, ecu_x, k0[:, None] + rows[None, :], moving)
            if not new:
                break
            # the first new pulse not yet simulated, if it starts inside the step
            redo = np.full(n, -1, dtype=np.int64)
            for t, (mask, start, _stop, _rate) in enumerate(new):
                hit = mask & (used == t) & (start < k0 + h) & ~bad
                redo = np.where(hit, start - k0, redo)
            if (redo < 0).all():
                break
            used += redo >= 0
            plan = [(m & (t < used), *r) for t, (m, *r) in enumerate(new)]
            vrate_all = self._valve(ecu0[2:], k0, h, plan)
            assert vrate_all is not None
            if everyone:
                self.valve_dirty = True
            # One call for all of them, from the earliest pulse start: a truck whose
            # pulse starts later re-runs a few steps with unchanged inputs, to the bit
            # the same, and the threads share the work.
            sel = np.flatnonzero(redo >= 0)
            r0 = int(redo[sel].min())
            blk = ctrl[sel]
            blk[:, :, self.valve_ctrl] = vrate_all[sel, :, None]
            ctrl[sel] = blk
            sub = ids[sel]
            # Row r0 - 1 is the state at the start of step r0. A pulse starts at least
            # one step after the sample that decides it (the controller's dead time is at
            # least 1 step, as the vehicle ECU's), so r0 >= 1 and the row is this step's.
            assert r0 >= 1, r0
            self.batch.state[sub] = st[sel, r0 - 1]
            part = self.batch.rollout(
                h - r0,
                np.ascontiguousarray(blk[:, r0:]),
                control_spec=spec,
                record=record,
                ids=sub,
            )
            sd[sel, r0:] = part["sensordata"]
            st[sel, r0:] = part[istate]
        self.diverged[ids] |= bad
        ok = ~bad

        # ECU sensors at the ADC rate: shift buffers, band-pass, features.
        x_new = self._adc(sd[:, :: self.adc_every])
        if bad.any():
            x_new = np.where(bad[:, None, None], 0.0, x_new)
        nsens = len(SENSORS)
        m = x_new.shape[2]
        rsel = (ids[:, None] * nsens + self._sens_i[None, :]).ravel()
        y_bp, self.zi[rsel] = _sosfilt_rows(self.sos, x_new.reshape(n * nsens, m), self.zi[rsel])
        whole = n == self.n
        for arr, new_s in ((self.buf, x_new), (self.bp, y_bp.reshape(n, nsens, m))):
            # Shift (not a ring): every truck keeps its samples in time order, so window
            # reductions sum in the same order in a single and in a vector env.
            sub = arr if whole else arr[ids]
            sub[:, :, :-m] = sub[:, :, m:]  # numpy copies overlapping slices correctly
            sub[:, :, -m:] = new_s
            if not whole:
                arr[ids] = sub

        # Ground truth for the costs, summed over the agent step.
        nv = self.v_hist.shape[1]
        self.v_hist[ids] = np.concatenate([self.v_hist[ids], vq], axis=1)[:, -nv:]
        lv = sd[:, :, self.c_level]
        lv_per = lv.reshape(n, periods, nsub).sum(axis=2) / nsub
        drag_per = (0.5 * cfg.air_density * cfg.drag_area * cfg.control_period) * v**3
        saved = ((-cfg.drag_per_10mm / 0.010) * lv_per * drag_per).sum(axis=1)
        ext_r = sd[:, :, self.c_ext[2:]]
        bump = sd[:, :, self.c_bump[2:]]  # rear (levelled) axle only
        contact = (bump > 0.0).any(axis=2)  # (n, h)
        hits = (contact[:, 0] & ~self.in_contact[ids]) + (contact[:, 1:] & ~contact[:, :-1]).sum(
            axis=1
        )
        self.in_contact[ids] = contact[:, -1]
        clear = (self.gap + ext_r.min(axis=2)).reshape(n, periods, nsub).min(axis=2)
        near = (clear < cfg.near_miss_margin) & ~contact.reshape(n, periods, nsub).any(axis=2)
        vpos = ctrl[:, :, self.valve_ctrl[0]]
        air = self.v0[ids] * np.maximum(vpos, 0.0).sum(axis=1) * (dt * 1e3)  # NL
        rebound = np.maximum(ext_r - self.rebound_limit, 0.0)
        tyre = sd[:, :, self.c_tyre]
        if self.midpoint:
            # The tyre sensor reads the mid-step road with the state at the record
            # instant; the force at that instant (exact for undamped tyres, as
            # simulate()'s Drive) decides lift-off.
            gap = road[:, :, nsub:].reshape(n, h, 4) - sd[:, :, self.c_wheel]
            f_row = self.kt[ids, None, :] * (gap + self.d0[ids, None, :])
            if self.tyre_damped[ids].any():
                f_row = np.where(self.tyre_damped[ids, None, None], tyre, f_row)
            tyre = f_row
        lift = (tyre <= 0.0).reshape(n, -1).sum(axis=1) * dt
        # ISO 2631-1 Wk-weighted seat vertical acceleration (gravity is a constant the
        # weighting's high-pass removes; the filter starts in steady state at rest).
        aw, self.wk_zi[ids] = _sosfilt_rows(self.wk, sd[:, :, self.c_seat], self.wk_zi[ids])
        # Standing at the dock: within the ramp tolerance of its height. Driving faster
        # than window_speed: inside the driving window. Otherwise (slow, or a stop in
        # traffic) any level is allowed.
        at_dock = (
            self.has_dock[ids, None]
            & (v <= ctl.ecu.standstill_speed)
            & (np.abs(xs[:, :-1] - self.dock_x[ids, None]) < DOCK_REACH)
        )
        fast = np.repeat(v > cfg.window_speed, nsub, axis=1)
        outside = np.where(
            np.repeat(at_dock, nsub, axis=1),
            np.abs(lv - self.dock_h[ids, None]) > cfg.ramp_tolerance,
            fast & ((lv < cfg.window_low) | (lv > cfg.window_high)),
        )
        self.k[ids] += h
        self.step_i[ids] += periods
        self.decisions[ids] += 1
        self.since_change[ids] += periods * cfg.control_period
        x_front = xs[:, -1]
        self.x_front[ids] = x_front
        cls_now = np.empty(n, dtype=np.int64)
        ahead = np.empty(n, dtype=np.int64)
        for j, i in enumerate(ids):
            r = self.routes[i]
            cls_now[j] = r.class_at(x_front[j])
            ahead[j] = r.worst_class(x_front[j] - self.wb, x_front[j] + cfg.lookahead)

        # One contiguous row per truck: numpy's pairwise sum then adds in the same order
        # whatever the number of trucks, so vector and single envs agree to the bit.
        def rowsum(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a).reshape(n, -1).sum(axis=1)

        zero = 0.0
        return {
            "x": x_front,
            "speed": (xs[:, -1] - xs[:, 0]) / (periods * cfg.control_period),
            "level": lv.sum(axis=1) / h,
            "drag_energy": drag_per.sum(axis=1),
            "aero_energy_saved": np.where(ok, saved, zero),
            "bump_hits": np.where(ok, hits, 0),
            "bump_contact_time": contact.sum(axis=1) * dt,
            # the bump-stop tendon's force sensor also carries the rebound stop (< 0)
            "bump_impulse": np.where(ok, rowsum(np.maximum(bump, 0.0)) * dt, zero),
            "rebound_impulse": np.where(ok, rowsum(rebound) * (self.rebound_rate * dt), zero),
            "lift_off_time": np.where(ok, lift, zero),
            "seat_wk_energy": np.where(ok, rowsum(aw * aw) * dt, zero),
            "window_time": np.where(ok, outside.sum(axis=1) * dt, zero),
            "front_bump_contact": (sd[:, :, self.c_bump[:2]] > 0.0).reshape(n, -1).any(axis=1),
            "min_clearance": clear.min(axis=1),
            # control periods with a near miss (0/1 at a 0.1 s decision period)
            "near_miss": np.where(ok, near.sum(axis=1), 0),
            "air_used": air,
            "compressor_energy": air * self.air_work,
            "road_class": cls_now,
            "class_ahead": ahead,
            "sim_diverged": bad,
        }

    def _split(self, ids: np.ndarray, k0: np.ndarray, h: int, moving: np.ndarray) -> int:
        """Physics steps to roll before deciding, 0 for one rollout of the whole step.

        Nonzero when some truck's ECU is free at a sample early in the step with its
        filtered level out of the dead band (``moving``: the mode of the first samples):
        it then decides a pulse there, starting a dead time later, and the rollout
        stops at the earliest such start.
        """
        ctl, per = self.ctl, self.ecu_period
        busy = ctl.hold_until(ids, moving)
        first = np.maximum(k0 + (-(-(busy - k0) // per)) * per * (busy > k0), per)
        db = np.where(moving, ctl.ecu.deadband_drive, ctl.ecu.deadband_standstill)
        due = np.abs(ctl.y[ids] - ctl.target[ids]) > db
        stop = first - k0 + ctl.dead
        stop = stop[due & (stop < h)]
        return int(stop.min()) if stop.size else 0

    def _fractions(self, periods: int) -> np.ndarray:
        """Positions within a control period (fractions) of the road lookups of a step."""
        j = np.arange(self.nsub)
        at_ctrl = (j + 0.5) / self.nsub if self.midpoint else j / self.nsub
        parts = [at_ctrl] + ([(j + 1.0) / self.nsub] if self.midpoint else [])
        return np.broadcast_to(np.concatenate(parts), (periods, len(parts) * self.nsub))

    def _diverged(self, sd: np.ndarray) -> np.ndarray:
        """Trucks whose step has a diverged row (``sim.truck.diverged_rows``, per truck):
        a non-finite value (then the row sum is not finite) or an extension beyond
        :data:`~truckroad_sim.sim.truck.DIVERGED_EXTENSION`."""
        n = sd.shape[0]
        ext = np.abs(sd[:, :, self.c_ext]).reshape(n, -1).max(axis=1)
        return ~np.isfinite(sd.reshape(n, -1).sum(axis=1)) | ~(ext <= DIVERGED_EXTENSION)

    # -- observations --------------------------------------------------------------------

    def table(self, mode: str) -> tuple[ObsEntry, ...]:
        """The observation entries of ``mode`` (``features`` or ``raw``)."""
        return observation_table(mode, self.w_raw, self.preview_x.size, self.cfg.dock_horizon)

    def feature_names(self, mode: str) -> list[str]:
        """Names of the observation entries in ``mode`` (``features`` or ``raw``)."""
        return [e.name for e in self.table(mode)]

    def bounds(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """Finite (low, high) of the observation (float32)."""
        t = self.table(mode)
        return (
            np.array([e.low for e in t], np.float32),
            np.array([e.high for e in t], np.float32),
        )

    def observe(self, ids: np.ndarray, mode: str) -> np.ndarray:
        """Observation rows (len(ids), d) float32 in :meth:`table` order, clipped to bounds."""
        whole = ids.size == self.n and (ids == self._all).all()
        buf, bp = (self.buf, self.bp) if whole else (self.buf[ids], self.bp[ids])
        if mode == "raw":
            parts = [buf[:, :, -self.w_raw :].reshape(ids.size, -1)]
        else:
            # per sensor, in the order of _sensor_entries(); the reductions as np.mean
            # and np.std compute them (sum / n; sqrt of the mean squared deviation)
            feats = np.empty((ids.size, len(SENSORS), 7))
            feats[:, :, 0] = buf[:, :, -1]
            for c, w in ((1, self.w_short), (2, self.w_long)):
                win = buf[:, :, -w:]
                mean = np.add.reduce(win, axis=-1) / w
                dev = win - mean[:, :, None]
                feats[:, :, c] = mean
                feats[:, :, c + 2] = np.sqrt(np.add.reduce(dev * dev, axis=-1) / w)
                b = bp[:, :, -w:]
                feats[:, :, c + 4] = np.sqrt(np.add.reduce(b * b, axis=-1) / w)
            parts = [feats.reshape(ids.size, -1)]
        ctl = self.ctl
        k = self.k[ids]
        valve_on = (k >= ctl.p_start[ids]) & (k < ctl.p_stop[ids])
        vh = self.v_hist[ids]
        # in the order of SCALAR_ENTRIES
        scal = np.stack(
            [
                vh[:, -1],
                vh[:, -1] - vh[:, 0],
                ctl.target[ids] * 1e3,
                ctl.y[ids] * 1e3,
                np.where(valve_on, np.sign(ctl.p_rate[ids]), 0.0),
                (k < ctl.p_start[ids]).astype(float),
                (k < ctl.hold_until(ids, vh[:, -1] > ctl.ecu.standstill_speed)).astype(float),
                np.minimum(self.since_change[ids], _SINCE_CAP),
            ],
            axis=-1,
        )
        parts.append(scal)
        if self.cfg.dock_horizon:
            dist = np.where(self.has_dock[ids], self.dock_x[ids] - self.x_front[ids], DOCK_FAR)
            parts.append(np.stack([dist, self.dock_h[ids] * 1e3], axis=-1))
        if self.preview_x.size:
            parts.append(self._preview(ids))
        obs = np.concatenate(parts, axis=1)
        if mode not in self._bounds:
            self._bounds[mode] = self.bounds(mode)
        lo, hi = self._bounds[mode]
        return np.clip(obs, lo, hi).astype(np.float32)

    def _preview(self, ids: np.ndarray) -> np.ndarray:
        """Noisy road preview ahead of the front axle [mm] and its valid flags."""
        cfg, npt = self.cfg, self.preview_x.size
        out = np.zeros((ids.size, 2 * npt))
        for j, i in enumerate(ids):
            r = self.routes[i]
            x = self.x_front[i] + self.preview_x
            h = road_heights(r, x, 0.0)[:, :2].mean(axis=1)
            rng = self.rngs[i]
            if rng is None:
                raise RuntimeError("a road preview needs the episode's rng (reset_truck rng=)")
            noise = rng.normal(0.0, cfg.preview_noise, npt)
            valid = (rng.random(npt) >= cfg.preview_dropout) & (x <= r.x_end)
            out[j, :npt] = np.where(valid, (h + noise) * 1e3, 0.0)
            out[j, npt:] = valid
        return out

    # -- pickling --------------------------------------------------------------------------

    def __getstate__(self) -> dict[str, Any]:
        st = self.__dict__.copy()
        st["_batch_state"] = np.array(self.batch.state, copy=True)
        st["_batch_warning"] = np.array(self.batch.warning, copy=True)
        st["_payloads"] = [t.params.name for t in self.models]
        for key in ("batch", "models"):
            st.pop(key)
        return st

    def __setstate__(self, st: dict[str, Any]) -> None:
        bstate, bwarn, payloads = (
            st.pop("_batch_state"),
            st.pop("_batch_warning"),
            st.pop("_payloads"),
        )
        self.__dict__.update(st)
        self.models = [truck_model(p) for p in payloads]
        self.batch = mujoco.batch.Batch(self.models[0].model, self.n, nthread=self.nthread)
        self.batch.set_models([t.model for t in self.models])
        self.batch.state[...] = bstate
        self.batch.warning[...] = bwarn


def _quantise_speed(v: np.ndarray | float) -> np.ndarray:
    """Speed [m/s] as CCVS1 carries it (1/256 km/h per bit)."""
    return np.round(np.asarray(v, dtype=float) * 3.6 * 256.0) / (256.0 * 3.6)


try:  # scipy's own kernel of sosfilt, without its per-call validation and copies
    from scipy.signal._sosfilt import _sosfilt as _sosfilt_kernel
except ImportError:  # pragma: no cover - a scipy without it: the public function
    _sosfilt_kernel = None


def _sosfilt_rows(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.sosfilt`` along the last axis of ``x`` (rows, m) with states ``zi``
    (rows, sections, 2); returns (y, final states). The same kernel as the public
    function (``tests/test_env.py`` checks equality to the bit); this skips its
    validation and the axis moves, which cost more than the filtering at these sizes."""
    y = np.array(x, dtype=float, order="C")
    z = np.array(zi, dtype=float, order="C")
    if _sosfilt_kernel is None:
        y, zo = scipy.signal.sosfilt(sos, y, axis=-1, zi=z.transpose(1, 0, 2))
        return y, zo.transpose(1, 0, 2)
    _sosfilt_kernel(sos, y, z)
    return y, z

"""Bookkeeping of one drive between rollout chunks: :class:`DriveRun`.

A driver (:func:`~truckroad_sim.sim.simulate` and, on a thread pool,
:func:`~truckroad_sim.sim.simulate_batch`, both on ``mujoco.rollout``) owns the physics calls;
the run owns everything else: the kinematics of the drive, the per-step inputs (road
height per tyre contact, valve charge rate) written into its control block, the checks,
the ECU decisions and the Drive's record buffers.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from typing import Any

import mujoco
import numpy as np

from truckroad_sim.arrays import small_pages
from truckroad_sim.constants import MAX_SPEED
from truckroad_sim.limits import DRIVE_COLUMNS, check_memory, drive_bytes
from truckroad_sim.provenance import provenance
from truckroad_sim.sim.drive import Drive
from truckroad_sim.sim.equilibrium import level_of_state, static_state_on_road
from truckroad_sim.sim.truck import (
    DIVERGED_EXTENSION,
    RoadLike,
    SimulationDivergedError,
    bellows_pressure,
    contact_heights,
    diverged_rows,
    road_heights,
)
from truckroad_sim.vehicle.air import AirSystem
from truckroad_sim.vehicle.ecu import LevelCommand, LevelController, hold_end, level_targets
from truckroad_sim.vehicle.longitudinal import (
    ACTUATORS,
    TRAILER_ACTUATOR,
    braking_mask,
    longitudinal_ctrl,
    profile_acceleration,
    trailer_couple,
)
from truckroad_sim.vehicle.mjcf import SIDES, trailer_axles
from truckroad_sim.vehicle.model import BIG_FORCE, CORNERS, TruckModel
from truckroad_sim.vehicle.params import VehicleParams
from truckroad_sim.vehicle.tyre import WheelRoad

__all__ = ["DriveRun", "Speed", "record_columns", "step_columns"]


@dataclass(frozen=True)
class _Kinematics:
    """Front-axle position and speed on the physics-step grid."""

    x_ctrl: np.ndarray  # at the road-sampling instant of each step [m]
    x_row: np.ndarray  # at the start of each step, the instant its sensors describe [m]
    v_row: np.ndarray  # speed at the start of each step [m/s]


def _kinematics(
    speed: float | tuple[np.ndarray, np.ndarray] | Callable[[np.ndarray], np.ndarray],
    start: float,
    n: int,
    dt: float,
    midpoint: bool,
) -> _Kinematics:
    k = np.arange(n, dtype=float)
    if isinstance(speed, (int, float)):
        v = _check_speeds(np.array([float(speed)]), "speed")[0]
        x_row = start + v * k * dt
        x_ctrl = start + v * (k + 0.5) * dt if midpoint else x_row
        return _Kinematics(x_ctrl, x_row, np.full(n, v))
    # Speed profile: integrate on the half-step grid with the trapezoid rule.
    th = np.arange(2 * n + 1) * (dt / 2)
    if callable(speed):
        vh = _check_speeds(np.asarray(speed(th), dtype=float), "speed(t)")
        if vh.shape != th.shape:
            raise ValueError(
                f"speed(t) returned shape {vh.shape} for {th.size} times; return one speed "
                "[m/s] per time"
            )
    else:
        try:
            ts, vs = (np.asarray(a, dtype=float) for a in speed)
        except (TypeError, ValueError):
            raise ValueError(
                "speed: give a constant [m/s], (times [s], speeds [m/s]) or a function of time"
            ) from None
        if ts.ndim != 1 or ts.shape != vs.shape or ts.size < 1:
            raise ValueError(
                f"speed profile: times {ts.shape} and speeds {vs.shape} must be 1-D and the "
                "same length"
            )
        if not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0):
            raise ValueError("speed profile: times [s] must be finite and strictly increasing")
        vh = np.interp(th, ts, _check_speeds(vs, "speed profile"))
    xh = start + np.concatenate([[0.0], np.cumsum(0.5 * (vh[1:] + vh[:-1]) * (dt / 2))])
    x_row = xh[0:-1:2]
    return _Kinematics(xh[1::2] if midpoint else x_row, x_row, vh[0:-1:2])


def _check_speeds(v: np.ndarray, what: str) -> np.ndarray:
    """``v`` [m/s] if every value is finite and in [0, MAX_SPEED], else a clear error."""
    bad = ~np.isfinite(v) | (v < 0) | (v > MAX_SPEED)
    if np.any(bad):
        first = float(np.ravel(v)[np.flatnonzero(np.ravel(bad))[0]])
        raise ValueError(
            f"{what} = {first:g} m/s: speeds must be finite, >= 0 and at most "
            f"{MAX_SPEED:g} m/s (80 km/h = 22.2 m/s)"
        )
    return v


@dataclass(frozen=True)
class _Inputs:
    """ECU-independent inputs of the chunk of steps ``[k, stop)``, written in ``ctrl``."""

    k: int
    stop: int
    road: np.ndarray  # road heights under the four wheels [m], (stop - k, 4)
    ctrl: np.ndarray  # the control block they are written in


@dataclass(frozen=True)
class _Speculation:
    """A chunk's inputs with the valve columns of the plan before a scan
    (:meth:`DriveRun.speculate`)."""

    inp: _Inputs
    vrate: np.ndarray
    tvrate: np.ndarray | None
    n_pulses: tuple[int, int]  # pulses of the tractor's and the trailer's controller then


@dataclass(frozen=True)
class _Chunk:
    """A scanned chunk waiting to be recorded (:meth:`DriveRun.record`)."""

    sd: np.ndarray  # its sensordata rows
    k: int  # first step
    valid: int  # end of its valid steps
    n_used: int  # ECU samples it used
    yv: np.ndarray  # the ECU's filtered level at those samples
    s_ptr: int  # index of its first ECU sample
    vrate: np.ndarray  # valve charge rate per step
    road: np.ndarray  # road heights (Drive's road channel)
    ctrl: np.ndarray  # the control block it was rolled with
    tvrate: np.ndarray | None = None  # the trailer valve's charge rate per step


def _meta_json(obj: Any) -> Any:
    return json.loads(
        json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    )


Speed = float | tuple[np.ndarray, np.ndarray] | Callable[[np.ndarray], np.ndarray]

#: With ``ramp`` and the ECU on, the first chunk after the start and after each new valve
#: pulse is _FIRST_SPAN [s] long (or the full chunk if shorter), doubling with each chunk
#: that runs to its end: a pulse found inside a chunk discards the rest of it. Up to ~10 %
#: of a drive's steps were re-run with fixed 20 s chunks. A chunk's bookkeeping costs
#: 0.5-1.4 ms (profiled, 8 drives of 20 s), as much as 25-50 physics steps.
_FIRST_SPAN = 1.25

#: The chunk plan's pulse forecast (:meth:`DriveRun.next_span`): the ECU's filtered level
#: is extrapolated towards the mean raw level of the last chunk (a first-order filter's
#: step response), and a chunk that would contain the forecast decision ends
#: _FORECAST_PAD [s] after that pulse's start, but not before _MIN_SPAN [s]. A decision is
#: forecast where the error exceeds (1 - _FORECAST_MARGIN) of the dead band, so a level
#: that drifts slowly towards the band's edge is caught a little early rather than late.
#: The level it extrapolates is the one measured while driving (or standing): where the
#: truck stops or starts, the damper jacking goes or comes, so a chunk ends _FORECAST_PAD
#: after each stop or start and the doubling restarts after it (on the 60 mixed drives of
#: ``benchmarks/bench_chunk_plan.py`` 26 k steps re-run instead of 42 k).
#: The forecast only shapes the chunks: results do not depend on it.
_FORECAST_PAD = 0.1
_FORECAST_MARGIN = 0.2
_MIN_SPAN = 0.25

#: The watch of a rolling chunk (:meth:`DriveRun.watch`) assumes the raw level stays
#: within this [m] beyond the largest deviation from the target it has seen in the chunk.
_WATCH_MARGIN = 0.004

#: Drive fields copied straight from sensordata: (field, sensor names).
_SENSOR_FIELDS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("extension", tuple(f"extension_{c}" for c in CORNERS)),
    ("wheel", tuple(f"wheel_{c}" for c in CORNERS)),
    ("damper_velocity", tuple(f"damper_velocity_{c}" for c in CORNERS)),
    ("tyre_force", tuple(f"tyre_force_{c}" for c in CORNERS)),
    ("damper_force", tuple(f"damper_force_{c}" for c in CORNERS)),
    ("bumpstop_force", tuple(f"bumpstop_force_{c}" for c in CORNERS)),
    ("bellows_force", ("bellows_force_rear_left", "bellows_force_rear_right")),
    ("bellows_extension", ("bellows_extension_rear_left", "bellows_extension_rear_right")),
    ("acc_chassis", ("acc_chassis",)),
    ("angacc_chassis", ("angacc_chassis",)),
    ("acc_seat", ("acc_seat_driver",)),
)


class DriveRun:
    """One drive between rollout chunks; :func:`simulate` and ``simulate_batch`` step it.

    The caller loop is::

        while not run.done:
            ns = run.prepare()          # fills run.ctrl[:ns]
            <roll ns steps from the current state with run.ctrl[:ns], record sensordata
             and the state after every step>
            valid = run.accept(sd, warned)   # checks, ECU, records rows [k, k + valid)
            <the state after `valid` steps is the next chunk's start state>
        drive = run.finish()

    The chunk is rolled speculatively with the current valve plan; if the ECU decides a
    new pulse starting inside it, the rows up to the pulse start are still exact (same
    state, same ctrl) and the rest is discarded. ``simulate`` overlaps more: it splits
    the step into :meth:`inputs` (road and drive forces, any time), :meth:`commit` or
    :meth:`speculate` (valve columns), :meth:`scan` (checks, ECU) and :meth:`record`, and
    rolls the next chunk with :meth:`speculate`'s plan while it scans the current one,
    keeping it if :meth:`confirm` says the scan left the plan unchanged. While a chunk
    rolls, it runs :meth:`watch` on the rows written so far and stops the rollout where
    a pulse is coming; :meth:`truncate` then tells the run how many steps were rolled.
    """

    def __init__(
        self,
        road: RoadLike,
        speed: Speed,
        tm: TruckModel,
        *,
        duration: float | None,
        start: float | None,
        level: LevelCommand,
        ecu: bool,
        charge_scale: float,
        chunk_duration: float,
        record_every: int,
        case: str,
        seed: int | None,
        scenario: Any,
        direct: bool = False,
        ramp: bool = False,
        short_tail: bool = False,
    ) -> None:
        m, p, dv = tm.model, tm.params, tm.derived
        self.tm, self.road, self.case, self.level = tm, road, case, level
        self.ecu, self.charge_scale, self.record_every = ecu, charge_scale, record_every
        self.seed, self.scenario = seed, scenario
        if record_every < 1:
            raise ValueError(f"{case}: record_every must be >= 1")
        if not (math.isfinite(chunk_duration) and chunk_duration > 0):
            raise ValueError(f"{case}: chunk_duration = {chunk_duration!r}: give seconds > 0")
        if not (math.isfinite(charge_scale) and 0 < charge_scale <= 3):
            raise ValueError(
                f"{case}: charge_scale = {charge_scale!r}: give the initial bellows charge "
                "relative to the static one, in (0, 3]"
            )
        self.dt = dt = float(m.opt.timestep)
        self.midpoint = m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
        self.wb = wb = p.geometry.wheelbase
        n_road = len(road.left)
        if len(road.right) != n_road or n_road < 2:
            raise ValueError(f"{case}: road tracks must have equal length >= 2")
        x_end = road.x0 + road.dx * (n_road - 1)
        # rearmost contact behind the front axle: the rear axle, or the trailer's last axle
        back = max(wb, float(tm.trailer_offsets.max(initial=wb)))
        self.x_start = x_start = road.x0 + back if start is None else float(start)
        if duration is None:
            if not isinstance(speed, (int, float)):
                raise ValueError(f"{case}: give a duration [s] for a speed profile")
            _check_speeds(np.array([float(speed)]), f"{case}: speed")
            if speed == 0:
                raise ValueError(f"{case}: give a duration [s]: at zero speed the drive has no end")
            duration = (x_end - x_start) / float(speed)
        elif not (isinstance(duration, (int, float)) and math.isfinite(duration)):
            raise ValueError(f"{case}: duration = {duration!r}: give seconds (a finite number)")
        self.n = n = round(duration / dt)
        if n < 1:
            raise ValueError(f"{case}: duration {duration} s is shorter than one step")
        # Refuse before the first per-step array (kinematics, controls, records) exists:
        # callers other than the CLI (scripts, simulate_batch) get the same guard.
        check_memory(
            drive_bytes(
                n,
                record_every,
                max(1, round(chunk_duration / dt)),
                record_columns(p),
                step_columns(tm),
            ),
            f"{case}: a {duration:g} s drive ({n} steps of {dt:g} s, every "
            f"{record_every}. recorded)",
            "shorten the drive (duration or road) or record fewer rows (record_every)",
        )
        try:
            self.kin = kin = _kinematics(speed, x_start, n, dt, self.midpoint)
        except ValueError as e:
            raise ValueError(f"{case}: {e}") from None
        if kin.x_row[0] - back < road.x0 - 1e-9 or kin.x_ctrl[-1] > x_end + 1e-9:
            raise ValueError(
                f"{case}: the drive leaves the road profile [{road.x0}, {x_end}] m "
                f"(front axle {kin.x_row[0]:.2f}..{kin.x_ctrl[-1]:.2f} m, rearmost axle "
                f"{back:g} m behind it)"
            )

        # Realism switches of issue 11: tyre footprint/damping (road input), air supply
        # (valve flow), longitudinal load transfer and ECU hold (see vehicle/*).
        self.wheel_road = _wheel_road(road, p)
        self.trailer_road = _trailer_road(road, p)
        # One reservoir for the tractor's valve (index 0) and the trailer's (added below).
        self.air: AirSystem | None = None
        if p.air.enabled:
            self.air = AirSystem(p.air, p.bellows.p_atm, p.bellows.volume, 2, p.ecu.period, dt)
        lon = p.longitudinal
        self.lon_cols: np.ndarray | None = None
        self.hold: np.ndarray | None = None
        if lon.enabled:
            accel = profile_acceleration(kin.v_row, dt)
            self.lon_cols = np.array(
                [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a, _ in ACTUATORS]
            )
            self.lon_force = longitudinal_ctrl(
                accel,
                lon,
                dv.sprung_mass,
                lon.height(dv.cog_height),
                (p.masses.unsprung_front, p.masses.unsprung_rear),
                (p.geometry.tyre_radius_front, p.geometry.tyre_radius_rear),
                wb,
            )
            if dv.trailer is not None:
                # the trailer's pitch couple (each unit brakes its own mass)
                t = p.trailer
                self.lon_cols = np.append(
                    self.lon_cols,
                    mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, TRAILER_ACTUATOR[0]),
                )
                couple = trailer_couple(
                    accel,
                    dv.trailer.sprung_mass,
                    dv.trailer.cog_height,
                    len(t.axle_offsets) * t.unsprung_per_axle,
                    t.tyre_radius,
                )
                self.lon_force = np.column_stack([self.lon_force, couple])
            self.hold = braking_mask(accel, lon, dt)

        # ECU samples and their targets are known in advance (time and speed only). With
        # the ECU off its timing does not matter: no warning about a period off the grid.
        with warnings.catch_warnings():
            if not ecu:
                warnings.simplefilter("ignore", UserWarning)
            self.ctl = ctl = LevelController(
                p.ecu, p.valve, (dv.charge_rate_raise, dv.charge_rate_lower), dt
            )
        self.samples = ctl.samples_in(0, n)
        v_s = kin.v_row[self.samples]
        self.tgt_s = level_targets(level, p.ecu, self.samples * dt, v_s)
        self.moving_s = v_s > p.ecu.standstill_speed
        self.hold_s = None if self.hold is None else self.hold[self.samples]
        # Steps where the truck starts or stops: the raw level the forecast extrapolates
        # changes there (no damper jacking at standstill), so the chunk plan restarts.
        flips = self.moving_s[1:] != self.moving_s[:-1]
        self.mode_steps = self.samples[1:][flips]

        # The semitrailer's own level valve: a second controller with the same ECU logic on
        # the trailer's level sensor (same samples, commands and braking hold).
        self.tctl: LevelController | None = None
        td = dv.trailer
        x0 = np.array([kin.x_row[0]])
        heights0 = self._heights(x0)[0]
        if td is not None:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # the tractor's controller warned
                self.tctl = LevelController(
                    p.ecu, p.trailer.valve, (td.charge_rate_raise, td.charge_rate_lower), dt
                )
            self.c_tlevel = tm.sensor["level_semitrailer"].start
            self.t_level = [float("nan"), float("nan")]  # raw trailer level, first/last step
            if self.air is not None:
                tb = p.trailer.bellows
                self.air_trailer = self.air.add_valve(
                    "trailer",
                    tb.volume,
                    tm.trailer_offsets.size,  # one bellows per trailer tyre contact
                    p.air.trailer_supply_area,
                    p.air.trailer_exhaust_area,
                    tb.p_atm,
                )
            heights0 = np.concatenate([heights0, self._trailer_heights(x0)[0]])
        self.state0 = static_state_on_road(tm, heights0, charge_scale)
        # The filter starts at the initial level (as after the ECU's start-up).
        ctl.y = level_of_state(tm, self.state0)
        if self.tctl is not None:
            self.tctl.y = level_of_state(tm, self.state0, "level_semitrailer")

        # Output buffers (decimated). Row i of the rollout's sensordata describes the
        # state at the start of step i (t = i dt).
        self.rec = np.arange(0, n, record_every)
        nr = self.rec.size
        sens = tm.sensor

        def cols(names: tuple[str, ...]) -> np.ndarray:
            return np.concatenate([np.arange(sens[s].start, sens[s].stop) for s in names])

        self.cols = {name: cols(names) for name, names in _SENSOR_FIELDS}
        if td is not None:
            # recorded like the tractor's channels; the wheel heights only for the RK4
            # record-instant force in finish() (not a Drive field)
            t_names = [f"{a}_{s}" for a in trailer_axles(p) for s in SIDES]
            self.cols["trailer_tyre_force"] = cols(tuple(f"tyre_force_{c}" for c in t_names))
            self.cols["_trailer_wheel"] = cols(tuple(f"wheel_{c}" for c in t_names))
            # the trailer bellows' force and extension give its valve's bellows pressure
            self.c_tbellows = (
                cols(tuple(f"bellows_force_{c}" for c in t_names)),
                cols(tuple(f"bellows_extension_{c}" for c in t_names)),
            )
            # its charge (the same in all six bellows), integrated as for the tractor's
            self.t_charge = [float(td.charge) * charge_scale] * 2  # at the start, now
            self.t_act = m.actuator_actrange[tm.trailer_valve_ctrl[0]]
        self.c_ext = self.cols["extension"]
        self.c_leaf = cols(("spring_force_front_left", "spring_force_front_right"))
        self.c_level = sens["level_rear_left"].start
        self.c_axle = np.array([sens["acc_axle_front"].start + 2, sens["acc_axle_rear"].start + 2])
        # Direct mode (full-rate records, single rollout): the rollout writes each chunk's
        # sensordata straight into one (n, nsensordata) array and the Drive's sensor
        # fields are column views of it, so nothing is copied per step. Every sensor group
        # is a contiguous column range (checked); otherwise the fields are copies.
        c = self.c_ext
        # A view where the extension columns are a range (they are), else a gather.
        self.ext_cols = (
            slice(int(c[0]), int(c[-1]) + 1) if np.array_equal(c, np.arange(c[0], c[-1] + 1)) else c
        )
        contiguous = all(
            np.array_equal(c, np.arange(c[0], c[0] + c.size)) for c in self.cols.values()
        )
        self.direct = direct and record_every == 1 and contiguous
        self.out: dict[str, np.ndarray] = {}
        if self.direct:
            self.sens_all = small_pages(np.empty((n, m.nsensordata)))
            for name, c in self.cols.items():
                self.out[name] = self.sens_all[:, c[0] : c[0] + c.size]
        else:
            for name, c in self.cols.items():
                self.out[name] = np.empty((nr, c.size))
        for name, width in (
            ("road", 4),
            ("spring_force", 4),
            ("charge", 2),
            ("bellows_pressure", 2),
            ("acc_axle", 2),
        ):
            self.out[name] = np.empty((nr, width))
        for name in ("level_command", "level_filtered", "valve", "t", "speed", "x"):
            self.out[name] = np.empty(nr)
        self.out["lift_off"] = np.empty((nr, 4), dtype=bool)
        self.out["level"] = self.sens_all[:, self.c_level] if self.direct else np.empty(nr)
        self.act_lo, self.act_hi = m.actuator_actrange[tm.valve_ctrl[0]]

        self.chunk = max(1, round(chunk_duration / dt))
        self.first_span = (
            min(self.chunk, max(1, round(_FIRST_SPAN / dt))) if ecu and ramp else self.chunk
        )
        self.span = self.first_span  # steps of the next chunk (<= chunk)
        self.forecast = ecu and ramp  # plan chunks around forecast pulses (next_span)
        self.min_span = min(self.first_span, max(1, round(_MIN_SPAN / dt)))
        self.pad = round(_FORECAST_PAD / dt)
        # mean raw level of the last chunk's samples, per controller (None: no chunk yet)
        self.x_mean: list[float | None] = [None, None]
        self.span_after = self.first_span  # next_span(), planned when a chunk is adopted
        # The last chunk's scan and record cannot overlap any physics: with short_tail
        # (simulate()) the plan keeps it to _FIRST_SPAN (0.3 ms of bookkeeping, where a
        # 20 s chunk's cost about 4 ms, from their per-row costs, after the physics ended).
        self.tail = min(self.chunk, round(_FIRST_SPAN / dt)) if short_tail else 0
        # watch(): the controllers' marks at the rolling chunk's start, and the next sample
        # the watch scans (None: not watching)
        self.watch_marks: list[tuple[float, int, int]] | None = None
        self.watch_ptr = 0
        self.watch_dev = 0.0  # largest |raw level - target| [m] the watch saw in the chunk
        self.watch_row = 0  # watch() again once this row of the chunk is written
        # samples where the target, the mode or the hold changes (the watch's bound holds
        # between them)
        same = (np.diff(self.tgt_s) == 0) & (np.diff(self.moving_s.astype(np.int8)) == 0)
        if self.hold_s is not None:
            same &= np.diff(self.hold_s.astype(np.int8)) == 0
        self.watch_breaks = np.flatnonzero(~same) + 1
        self.truncated = False  # the current chunk's rollout stopped early (truncate)
        self.mean_samples = max(1, round(p.ecu.tau_drive / (ctl.period * dt)))
        # Only the tyre and valve columns ever change; the rest stay 0 from allocation.
        self.ctrl = small_pages(np.zeros((self.chunk, m.nu)))
        self.k = 0  # first step of the next chunk
        self.stop = 0
        self.vrate = np.zeros(0)
        self.tvrate: np.ndarray | None = None
        self.road_chunk = np.zeros((0, 4))
        self.charge = float(dv.charge) * charge_scale
        self.y_hold = ctl.y  # filtered level held between samples
        self.s_ptr = 0  # next ECU sample index
        self.valve_rows: dict[int, int] = {}  # per control buffer (id): rows maybe non-zero

    def sensordata_target(self, ns: int, k: int | None = None) -> np.ndarray | None:
        """In direct mode, the (1, ns, nsensordata) rows the rollout of the chunk starting
        at step ``k`` writes (default: the next chunk's start)."""
        if not self.direct:
            return None
        k = self.k if k is None else k
        return self.sens_all[k : k + ns][None]

    @property
    def done(self) -> bool:
        return self.k >= self.n

    def _heights(self, x_front: np.ndarray) -> np.ndarray:
        """Road (or effective road, with a tyre footprint) under the four wheels [m]."""
        if self.wheel_road is None:
            return road_heights(self.road, x_front, self.wb)
        return self.wheel_road.heights(x_front, self.wb)

    def _trailer_heights(self, x_front: np.ndarray) -> np.ndarray:
        """Road (or effective road, with a tyre footprint) under the trailer's tyres,
        left/right per axle [m]."""
        if self.trailer_road is None:
            return contact_heights(self.road, x_front, self.tm.trailer_offsets[::2])
        return self.trailer_road.heights_at(x_front, self.tm.trailer_offsets[::2])

    def _trailer_ctrl(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Trailer tyre ctrl at front-axle positions ``x`` [m] and speeds ``v`` [m/s]: the
        road, plus the tyre damping's road-rate term (``vehicle.tyre.tyre_ctrl``)."""
        h = self._trailer_heights(x)
        if self.trailer_road is None:
            return h
        return self.trailer_road.ctrl_at(h, x, v, self.tm.trailer_offsets[::2])

    def prepare(self) -> int:
        """Fill ``self.ctrl`` for the next chunk; return its number of steps."""
        self.commit(self.inputs(self.k, self.span, self.ctrl))
        return self.stop - self.k

    def inputs(self, k: int, span: int, ctrl: np.ndarray) -> _Inputs:
        """Write the chunk's inputs that do not depend on the ECU into ``ctrl``.

        Road heights per tyre contact, drive/brake forces and the trailer's road for steps
        ``[k, min(n, k + span))``. They depend on time and position only, so a driver may
        compute them for the next chunk while the current one is still rolling (the ECU's
        valve columns are written by :meth:`commit`, after the current chunk's scan).
        """
        stop = min(self.n, k + span)
        ns = stop - k
        tm = self.tm
        # Kept: the Drive's `road` is these heights (not RK4), copied without a gather.
        road_chunk = self._heights(self.kin.x_ctrl[k:stop])
        if self.wheel_road is None:
            ctrl[:ns, tm.tyre_ctrl] = road_chunk
        else:
            ctrl[:ns, tm.tyre_ctrl] = self.wheel_road.ctrl(
                road_chunk, self.kin.x_ctrl[k:stop], self.kin.v_row[k:stop], self.wb
            )
        if self.lon_cols is not None:
            ctrl[:ns, self.lon_cols] = self.lon_force[k:stop]
        if self.tctl is not None:
            ctrl[:ns, tm.trailer_tyre_ctrl] = self._trailer_ctrl(
                self.kin.x_ctrl[k:stop], self.kin.v_row[k:stop]
            )
        return _Inputs(k, stop, road_chunk, ctrl)

    def touch(self, inp: _Inputs) -> None:
        """Fault in the Drive memory the chunk of ``inp`` will write (direct mode).

        The Drive's sensordata block is allocated untouched; the first write of each page
        costs a page fault and zeroing. Done here, overlapped with the rolling chunk, the
        physics thread does not pay it (measured: the rollout's per-step cost within 1-3 %
        of bare ``mj_step`` instead of 7-9 % over a 400 s drive).
        """
        if self.direct:
            self.sens_all[inp.k : inp.stop].fill(0.0)

    def follows(self, inp: _Inputs | None) -> bool:
        """Whether ``inp`` are the inputs of the next chunk (its start and span)."""
        return inp is not None and inp.k == self.k and inp.stop == min(self.n, self.k + self.span)

    def commit(self, inp: _Inputs) -> int:
        """Make ``inp`` the next chunk: add the valve columns; return its number of steps."""
        if not self.follows(inp):
            raise ValueError(f"{self.case}: inputs for steps {inp.k}..{inp.stop} do not follow")
        self._adopt(inp, *self._write_valves(inp))
        return inp.stop - inp.k

    def speculate(self, inp: _Inputs) -> _Speculation:
        """Add the valve columns to ``inp`` as the valve plan stands now, before the scan
        of the chunk just rolled, so that a driver can roll ``inp`` while it scans.

        :meth:`confirm` after that scan tells whether the rolled chunk is the one
        :meth:`commit` would have made: the valve columns depend only on the pulse plan, and
        a scan changes the plan only by opening pulses (new ones, and the air system's
        re-plan of the open ones, ``vehicle.air``), so if it opened none and did not cut
        its chunk, the speculation is exact.
        """
        vrate, tvrate = self._write_valves(inp)
        return _Speculation(inp, vrate, tvrate, self._n_pulses())

    def confirm(self, spec: _Speculation) -> bool:
        """After the scan: make the speculated chunk the next one if it is exact (see
        :meth:`speculate`); False if it is not (discard its rollout and :meth:`commit`)."""
        if not self.follows(spec.inp) or self._n_pulses() != spec.n_pulses:
            return False
        self._adopt(spec.inp, spec.vrate, spec.tvrate)
        return True

    def _n_pulses(self) -> tuple[int, int]:
        return len(self.ctl.pulses), 0 if self.tctl is None else len(self.tctl.pulses)

    def _write_valves(self, inp: _Inputs) -> tuple[np.ndarray, np.ndarray | None]:
        """Write the valve columns of ``inp``'s steps from the current pulse plan into its
        ctrl; return the tractor's and the trailer's (or None) charge rate per step."""
        k, stop, tm, ctrl = inp.k, inp.stop, self.tm, inp.ctrl
        ns = stop - k
        tvrate = None
        if self.tctl is not None:
            # always written: the trailer valve's columns change only with its pulses
            tvrate = self.tctl.valve_rate(k, stop)
            ctrl[:ns, tm.trailer_valve_ctrl] = tvrate[:, None]
        vrate = self.ctl.valve_rate(k, stop)
        # The valve's columns (one per bellows charge actuator) are written only where a
        # buffer gets a pulse or still holds one (a gather-write of a 20 s chunk costs
        # ~2 ms): each buffer keeps the number of leading rows that may be non-zero.
        key, cols = id(ctrl), tm.valve_ctrl
        held = self.valve_rows.get(key, 0)
        if vrate.any():
            ctrl[:ns, cols] = vrate[:, None]
            if held > ns:
                ctrl[ns:held, cols] = 0.0
            self.valve_rows[key] = ns
        elif held:
            ctrl[:held, cols] = 0.0
            self.valve_rows[key] = 0
        return vrate, tvrate

    def _adopt(self, inp: _Inputs, vrate: np.ndarray, tvrate: np.ndarray | None) -> None:
        self.ctrl, self.stop, self.road_chunk = inp.ctrl, inp.stop, inp.road
        self.vrate, self.tvrate = vrate, tvrate
        # Planned now, from what the scans up to this chunk's start know, so that the span
        # a driver asks for while this chunk rolls is the one its scan sets afterwards.
        self.span_after = self._plan_span(min(self.chunk, 2 * self.span))
        rest = self.n - self.stop
        if self.tail and self.span_after >= rest > 2 * self.tail:
            self.span_after = rest - self.tail  # the last chunk after it: short_tail

    def next_span(self) -> int:
        """Length of the chunk after the current one if this one runs to its end.

        The doubling span, shortened to end shortly after the start of the next valve
        pulse the forecast expects (:data:`_FORECAST_PAD`), planned when the current chunk
        was adopted.
        """
        return self.span_after

    def _plan_span(self, span: int) -> int:
        """``span``, or shorter where a pulse is forecast inside the chunk after the current
        one (:data:`_FORECAST_MARGIN`) or the truck stops or starts in it (then the ramp
        restarts after that chunk); chunk plan only, never a result."""
        if not self.forecast or self.stop >= self.n or self.s_ptr >= self.samples.size:
            return span
        end = self.stop + span
        ms = self.mode_steps
        i = int(np.searchsorted(ms, self.k, side="right"))
        if i < ms.size and ms[i] < self.stop:
            # the current chunk starts or stops the truck: what its level does after that
            # is not known before its scan, so the ramp restarts
            return min(span, self.first_span)
        if i < ms.size and ms[i] < end:
            end = int(ms[i]) + self.pad
            span = max(end - self.stop, self.min_span)
            end = self.stop + span
        starts = [self._forecast(self.ctl, 0, end)]
        if self.tctl is not None:
            starts.append(self._forecast(self.tctl, 1, end))
        start = min(starts)
        if start >= end:
            return span
        if start + self.pad <= self.stop:
            # due inside the current chunk: if it comes there, that chunk is cut anyway;
            # if not, the forecast was early and the next chunk stays short
            return min(span, self.first_span)
        return max(min(span, start + self.pad - self.stop), self.min_span)

    def _forecast(self, c: LevelController, who: int, end: int) -> int:
        """Start step of the first pulse ``c`` is forecast to decide at a sample before
        ``end`` (``end`` if none): its filter, from its state now, relaxing towards the
        last chunk's mean raw level, against the dead band, the hold and the targets."""
        a = self.s_ptr
        b = int(np.searchsorted(self.samples, end, side="left"))
        if b <= a:
            return end
        ecu = c.ecu
        moving = self.moving_s[a:b]
        tau = np.where(moving, ecu.tau_drive, ecu.tau_standstill)
        decay = np.cumprod(np.exp(-c.period * c.dt / tau))
        x = c.y if self.x_mean[who] is None else self.x_mean[who]
        err = x + (c.y - x) * decay - self.tgt_s[a:b]
        db = np.where(moving, ecu.deadband_drive, ecu.deadband_standstill)
        steps = self.samples[a:b]
        last_stop = c.pulses[-1].stop if c.pulses else 0
        free = (np.abs(err) > (1.0 - _FORECAST_MARGIN) * db) & (
            steps >= hold_end(ecu, c.dt, c.busy_until, last_stop, moving)
        )
        if self.hold_s is not None:
            free &= ~self.hold_s[a:b]
        hit = np.flatnonzero(free)
        if hit.size == 0:
            return end
        return int(steps[hit[0]]) + c.dead

    def watch(self, sd: np.ndarray, rows: int) -> bool:
        """Whether the ECU decides, at a sample in the first ``rows`` rows of the rolling
        chunk's sensordata ``sd``, a valve pulse that starts inside the chunk.

        For a driver that can stop a rollout early (``simulate()``): the steps after the
        pulse's start would be re-run. The ECU's own scan, advanced over the rows not yet
        watched (the controllers' filters are causal, so the scan in pieces is the scan of
        the whole); :meth:`scan` puts the controllers back to the chunk's start first. A
        chunk plan only: :meth:`scan` decides, and the results do not depend on it.
        """
        if not self.ecu or self.s_ptr >= self.samples.size:
            self.watch_row = self.stop - self.k  # nothing to watch in this chunk
            return False
        ctls = self._level_controllers()
        if self.watch_marks is None:
            self.watch_marks = [c.mark() for c, _ in ctls]
            self.watch_ptr, self.watch_dev = self.s_ptr, 0.0
        a, k, stop = self.watch_ptr, self.k, self.stop
        # a sample at step s reads row s - k
        b = int(np.searchsorted(self.samples, k + rows, side="left"))
        if b <= a:
            # no new sample yet: again once the next one is written
            self.watch_row = int(self.samples[a]) - k if a < self.samples.size else stop - k
            return False
        steps = self.samples[a:b]
        hold = None if self.hold_s is None else self.hold_s[a:b]
        tgt = self.tgt_s[a:b]
        due = False
        nxt = stop
        for c, col in ctls:
            x = sd[steps - k, col]
            valid, _, _ = c.scan(steps, x, self.moving_s[a:b], tgt, stop, hold=hold)
            due |= valid < stop
            self.watch_dev = max(self.watch_dev, float(np.abs(x - tgt).max()))
            nxt = min(nxt, self._watch_next(c, b - 1))
        self.watch_ptr = b
        self.watch_row = nxt - k
        return due

    def _watch_next(self, c: LevelController, j: int) -> int:
        """Earliest sample step after sample ``j`` at which ``c`` could decide a pulse,
        if the raw level stays within :data:`_WATCH_MARGIN` of the largest deviation from
        the target the watch has seen in this chunk: the filter needs that long to leave
        the dead band. A heuristic that spaces the watch's scans (a pulse it misses is
        found by the chunk's scan as before), bounded by the next change of the target,
        the mode or the hold, and no earlier than the controller's hold-off."""
        ecu = c.ecu
        moving = bool(self.moving_s[j])
        tau = ecu.tau_drive if moving else ecu.tau_standstill
        db = ecu.deadband_drive if moving else ecu.deadband_standstill
        e0 = abs(c.y - float(self.tgt_s[j]))
        n = 1
        if e0 < db:
            x_max = max(self.watch_dev, db) + _WATCH_MARGIN
            n = max(1, int(math.log((x_max - e0) / (x_max - db)) * tau / (c.period * c.dt)))
        step = int(self.samples[j]) + n * c.period
        i = int(np.searchsorted(self.watch_breaks, j, side="right"))
        if i < self.watch_breaks.size:
            step = min(step, int(self.samples[self.watch_breaks[i]]))
        return max(step, c.busy_until)

    def _level_controllers(self) -> list[tuple[LevelController, int]]:
        """The tractor's (and the semitrailer's) level controller with its sensordata
        column of the raw level."""
        out = [(self.ctl, self.c_level)]
        if self.tctl is not None:
            out.append((self.tctl, self.c_tlevel))
        return out

    def _unwatch(self) -> None:
        """Put the controllers back to the chunk's start, as before any :meth:`watch`."""
        if self.watch_marks is not None:
            for (c, _), mk in zip(self._level_controllers(), self.watch_marks, strict=True):
                c.restore(mk)
            self.watch_marks = None

    def truncate(self, steps: int) -> None:
        """The current chunk's rollout stopped after ``steps`` of its steps (a driver
        stopped it where :meth:`watch` saw a pulse coming): :meth:`scan` takes only those."""
        if not 0 < steps <= self.stop - self.k:
            raise RuntimeError(
                f"{self.case}: a rollout of steps {self.k}..{self.stop} stopped after {steps}"
            )
        if steps < self.stop - self.k:
            self.stop = self.k + steps
            self.truncated = True

    def diverged(self, what: str, t0: float, t1: float | None = None) -> SimulationDivergedError:
        """The error naming this case, its vehicle and integrator."""
        m = self.tm.model
        when = f"at t = {t0:.4f} s" if t1 is None else f"between t = {t0:.4f} and {t1:.4f} s"
        return SimulationDivergedError(
            f"case {self.case!r} ({self.tm.params.name}): {what} {when}; integrator "
            f"{mujoco.mjtIntegrator(m.opt.integrator).name}, dt = {self.dt} s"
        )

    def accept(self, sd: np.ndarray, warned: str | None = None) -> int:
        """Check, scan and record the chunk just rolled (:meth:`scan` then :meth:`record`)."""
        pending = self.scan(sd, warned)
        self.record(pending)
        return pending.valid - pending.k

    def scan(self, sd: np.ndarray, warned: str | None = None) -> _Chunk:
        """Consume the chunk's sensordata ``sd`` (ns, nsensordata).

        Parameters
        ----------
        sd : numpy.ndarray
            Sensordata rows of the chunk just rolled.
        warned : str, optional
            Name of a MuJoCo warning raised during the chunk (MuJoCo resets the state
            after a bad qacc and carries on: never accept it).

        Returns
        -------
        _Chunk
            The chunk's rows to record (:meth:`record`, which may run later, as long as
            chunks are recorded in order and ``sd`` and the chunk's ctrl stay untouched);
            ``valid - k`` steps of it are valid (the chunk length, or the start of a new
            valve pulse), and the next chunk starts from the state after them.

        Raises
        ------
        SimulationDivergedError
        """
        self._unwatch()
        k, stop, dt = self.k, self.stop, self.dt
        if sd.shape[0] != stop - k:
            raise RuntimeError(f"{self.case}: {sd.shape[0]} sensordata rows for {stop - k} steps")
        if warned is not None:
            raise self.diverged(
                f"MuJoCo reported an unstable simulation ({warned})", k * dt, stop * dt
            )
        e = sd[:, self.ext_cols]
        # One pass each: a sum is non-finite if any value is (or the values are absurd,
        # ~1e300, which is divergence too); the extension bound on a column view.
        if not np.isfinite(sd.sum()) or max(e.max(), -e.min()) > DIVERGED_EXTENSION:
            bad = np.flatnonzero(diverged_rows(sd, self.c_ext))
            raise self.diverged(
                f"simulation diverged (front axle at x = {self.kin.x_row[k + bad[0]]:.2f} m)",
                (k + bad[0]) * dt,
            )
        valid = stop
        ctl, samples = self.ctl, self.samples
        if self.ecu and self.s_ptr < samples.size:
            s_ptr = self.s_ptr
            tctl = self.tctl
            saved = ctl.mark()
            n_new = (len(ctl.pulses), 0 if tctl is None else len(tctl.pulses))

            def scan(c: LevelController, col: int, horizon: int) -> tuple[int, np.ndarray]:
                e = int(np.searchsorted(samples, horizon, side="left"))
                steps = samples[s_ptr:e]
                v, _pulse, y = c.scan(
                    steps,
                    sd[steps - k, col],
                    self.moving_s[s_ptr:e],
                    self.tgt_s[s_ptr:e],
                    horizon,
                    hold=None if self.hold_s is None else self.hold_s[s_ptr:e],
                )
                return v, y

            valid, yv = scan(ctl, self.c_level, stop)
            if tctl is not None:
                # The trailer sees the samples the tractor kept; if it cuts earlier, the
                # tractor's controller is rewound and rescanned up to that cut.
                t_valid, _ = scan(tctl, self.c_tlevel, valid)
                if t_valid < valid:
                    ctl.restore(saved)
                    valid, yv = scan(ctl, self.c_level, t_valid)
            n_used = yv.size
            if self.forecast and n_used:
                # the raw level the filters relax towards: the chunk's last tau_drive
                seg = samples[s_ptr : s_ptr + n_used][-self.mean_samples :] - k
                self.x_mean[0] = float(sd[seg, self.c_level].mean())
                if tctl is not None:
                    self.x_mean[1] = float(sd[seg, self.c_tlevel].mean())
            if self.air is not None:
                self._plan_air(sd, k, valid, n_new)
        else:
            n_used, yv = 0, np.zeros(0)
        pending = _Chunk(
            sd,
            k,
            valid,
            n_used,
            yv,
            self.s_ptr,
            self.vrate,
            self.road_chunk,
            self.ctrl,
            self.tvrate,
        )
        self.s_ptr += n_used
        self.k = valid
        # a stopped rollout is a cut: its pulse starts at or just after the stop
        self.span = self.first_span if valid < stop or self.truncated else self.next_span()
        self.truncated = False
        return pending

    def _plan_air(self, sd: np.ndarray, k: int, valid: int, n_new: tuple[int, int]) -> None:
        """Give the pulses this chunk's scan decided their air-system rates, in start order.

        Every new pulse starts at or after the chunk's valid end (its cut, or the
        horizon), where the physics stops being simulated: the air system re-plans the
        pulses still open there with the new one drawing too (``vehicle.air``), and the
        rates already rolled stay as they were.
        """
        air = self.air
        air.forget(k)  # no pulse starts before this chunk
        todo = [(pl.start, 0, i) for i, pl in enumerate(self.ctl.pulses[n_new[0] :], n_new[0])]
        if self.tctl is not None:
            todo += [
                (pl.start, 1, i) for i, pl in enumerate(self.tctl.pulses[n_new[1] :], n_new[1])
            ]
        for start, who, i in sorted(todo):
            if start < valid:  # the time order's premise (LevelController.scan cuts there)
                raise RuntimeError(f"{self.case}: a valve pulse at step {start} < {valid}")
            ctl = self.ctl if who == 0 else self.tctl
            pl = ctl.pulses[i]
            row = sd[pl.decided_at - k : pl.decided_at - k + 1]
            if who == 0:
                f, e = row[:, self.cols["bellows_force"]], row[:, self.cols["bellows_extension"]]
                b, valve = self.tm.params.bellows, 0
            else:
                f, e = row[:, self.c_tbellows[0]], row[:, self.c_tbellows[1]]
                b, valve = self.tm.params.trailer.bellows, self.air_trailer
            p_b = float(bellows_pressure(f, e, b).mean())
            rates = air.open(valve, pl.start, pl.stop - pl.start, pl.rate > 0, p_b)
            ctl.pulses[i] = replace(pl, rates=rates)

    def _air_report(self) -> dict[str, float]:
        """Air consumed by the drive (``vehicle.air.AirSystem.report``) at its end (the
        part of a pulse planned past the end is not consumed)."""
        self.air.seek(self.n)
        return self.air.report()

    def record(self, chunk: _Chunk) -> None:
        """Record rows [chunk.k, chunk.valid) of a scanned chunk (chunks in order)."""
        sd, k, valid, vrate = chunk.sd, chunk.k, chunk.valid, chunk.vrate
        n_used, yv = chunk.n_used, chunk.yv
        rec, out = self.rec, self.out
        e = self.record_every
        # Records are every e-th step from 0: those in [k, valid) as a slice of `rec`.
        r0 = -(-k // e)
        r1 = -(-valid // e)
        r = slice(r0, r1)
        rows = slice(r0 * e - k, r1 * e - k, e) if r1 > r0 else slice(0, 0)
        has = r1 > r0
        if self.tctl is not None and valid > k:
            if k == 0:
                self.t_level[0] = float(sd[0, self.c_tlevel])
            self.t_level[1] = float(sd[valid - k - 1, self.c_tlevel])
            tv = chunk.tvrate[: valid - k]
            if tv.any():
                # MuJoCo's act += dt * ctrl in order, clamped (as the tractor's charge)
                ch = np.cumsum(np.concatenate([[self.t_charge[1]], tv * self.dt]))
                self.t_charge[1] = float(np.clip(ch, *self.t_act)[-1])
        if has:
            sdr = sd[rows]
            if self.midpoint:
                out["road"][r] = self._heights(self.kin.x_row[rec[r]])
            else:
                out["road"][r] = chunk.road[rows]
            if not self.direct:
                for name, c in self.cols.items():
                    # take(out=) writes straight into the Drive buffer, no temporary.
                    np.take(sdr, c, axis=1, out=out[name][r])
                out["level"][r] = sdr[:, self.c_level]
            np.take(sdr, self.c_axle, axis=1, out=out["acc_axle"][r])
            if self.midpoint:
                self._tyre_force_at_row(out, r, chunk.ctrl[rows])
            # framelinacc reports proper acceleration (+g at rest): the Drive holds the
            # kinematic acceleration, gravity excluded.
            g = self.tm.model.opt.gravity
            for name in ("acc_chassis", "acc_seat"):
                for i in np.flatnonzero(g):  # only z in practice: one column each
                    out[name][r, i] += g[i]
            out["acc_axle"][r] += g[2]
            b = self.tm.params.bellows
            fb, eb = out["bellows_force"][r], out["bellows_extension"][r]
            out["bellows_pressure"][r] = bellows_pressure(fb, eb, b)
            out["spring_force"][r, :2] = sdr[:, self.c_leaf]
            out["spring_force"][r, 2:] = b.lever_ratio * fb
            out["valve"][r] = vrate[rows]
            # The Drive's time, speed, position and lift-off rows, here (overlapped with
            # the physics in simulate()) rather than all at once in finish().
            rr = rec[r]
            np.multiply(rr, self.dt, out=out["t"][r])
            np.take(self.kin.v_row, rr, out=out["speed"][r])
            np.take(self.kin.x_row, rr, out=out["x"][r])
            np.equal(out["tyre_force"][r], 0.0, out=out["lift_off"][r])
            if self.samples.size:
                # command per record: the target of the latest sample at or before it (the
                # first sample's before it); samples are every `period` steps from
                # samples[0] (LevelController.samples_in), so the index is a division
                idx = np.maximum((rr - self.samples[0]) // self.ctl.period, 0)
                np.take(self.tgt_s, idx, out=out["level_command"][r])
        # Charge at the start of each step: the integrator's update act += dt * ctrl,
        # clamped to actrange. Sequential cumsum from the carried value repeats MuJoCo's
        # additions in order, so the result does not depend on the chunking.
        ch = np.clip(
            np.cumsum(np.concatenate([[self.charge], vrate[: valid - k] * self.dt])),
            self.act_lo,
            self.act_hi,
        )
        if has:
            out["charge"][r] = ch[rows][:, None]
        self.charge = float(ch[-1])
        # ECU filtered level, held between samples.
        if self.ecu and n_used:
            seg = self.samples[chunk.s_ptr : chunk.s_ptr + n_used]
            if has:
                idx = np.searchsorted(seg, rec[r], side="right") - 1
                out["level_filtered"][r] = np.where(
                    idx >= 0, yv[np.clip(idx, 0, None)], self.y_hold
                )
            self.y_hold = float(yv[-1])
        elif has:
            out["level_filtered"][r] = self.y_hold

    def _trailer_report(self) -> dict[str, Any]:
        """The semitrailer's level valve pulses and its level at the start and the end."""
        return {
            "valve_pulses": _pulse_list(self.tctl.pulses, self.dt),
            "level_start": self.t_level[0],
            "level_end": self.t_level[1],
            "level_filtered_end": self.tctl.y,
            "charge_start": self.t_charge[0],
            "charge_end": self.t_charge[1],
        }

    def _tyre_force_at_row(self, out: dict[str, np.ndarray], r: slice, ctrl: np.ndarray) -> None:
        """Tyre force at the record instant for RK4, whose ctrl is the mid-step road.

        The sensor evaluates ``kt (road - x + d0) - ct v`` with the ctrl (road at
        t + dt / 2) but the state at t; re-evaluate it with the road at t so that the force
        and the lift-off flags describe one instant. Exact for undamped tyres (all
        presets); with tyre damping (whose ctrl carries the road-rate term, ``vehicle.tyre``),
        exact while the tyre is loaded and without the damping term where the sensor
        reported lift-off.
        """
        p, dv = self.tm.params, self.tm.derived
        kt = np.array([p.tyre_front.stiffness] * 2 + [p.tyre_rear.stiffness] * 2)
        ct = np.array([p.tyre_front.damping] * 2 + [p.tyre_rear.damping] * 2)
        d0 = np.array([dv.tyre_deflection_front] * 2 + [dv.tyre_deflection_rear] * 2)
        f_row = kt * (out["road"][r] - out["wheel"][r] + d0)
        if np.any(ct != 0.0):
            f_s = out["tyre_force"][r]
            road_ctrl = ctrl[:, self.tm.tyre_ctrl]
            row_ctrl = out["road"][r]
            if self.wheel_road is not None:
                # the ctrl at the record instant carries the relative-damping term too
                x, v = self.kin.x_row[self.rec[r]], self.kin.v_row[self.rec[r]]
                row_ctrl = self.wheel_road.ctrl(row_ctrl, x, v, self.wb)
            f_row = np.where(f_s > 0.0, f_s + kt * (row_ctrl - road_ctrl), f_row)
        out["tyre_force"][r] = np.clip(f_row, 0.0, BIG_FORCE)

    def _trailer_tyre_force(self, wheel: np.ndarray) -> np.ndarray:
        """The recorded trailer tyre forces, at the record instant for RK4.

        As :meth:`_tyre_force_at_row` for the tractor: the RK4 ctrl is the road at the
        mid-step, the sensor's state the step's start; re-evaluated with the road (ctrl)
        at the record instant, exact for undamped trailer tyres, and exact while loaded
        for damped ones (where the sensor reported lift-off, without the damping term).
        """
        f_s = self.out["trailer_tyre_force"]
        if not self.midpoint:
            return f_s
        t, td = self.tm.params.trailer, self.tm.derived.trailer
        kt, d0 = t.tyre.stiffness, td.tyre_deflection
        x_row = self.kin.x_row[self.rec]
        h_row = self._trailer_heights(x_row)
        f_row = kt * (h_row - wheel + d0)
        if t.tyre.damping != 0.0:
            v = self.kin.v_row[self.rec]
            ctrl_mid = self._trailer_ctrl(self.kin.x_ctrl[self.rec], v)
            ctrl_row = self._trailer_ctrl(x_row, v)
            f_row = np.where(f_s > 0.0, f_s + kt * (ctrl_row - ctrl_mid), f_row)
        return np.clip(f_row, 0.0, BIG_FORCE)

    def finish(self) -> Drive:
        """The Drive, once :attr:`done`."""
        if not self.done:
            raise RuntimeError(f"{self.case}: drive not finished")
        tm, out, dt = self.tm, self.out, self.dt
        m, p, dv = tm.model, tm.params, tm.derived
        # t, speed, x, lift_off and (with ECU samples) level_command: filled by record()
        if not self.samples.size:
            out["level_command"][:] = level_targets(
                self.level, p.ecu, np.zeros(1), self.kin.v_row[:1]
            )[0]
        if dv.trailer is not None:
            out["trailer_tyre_force"] = self._trailer_tyre_force(out.pop("_trailer_wheel"))
        road = self.road
        meta = _meta_json(
            {
                "case": self.case,
                "seed": self.seed,
                "scenario": self.scenario,
                "vehicle": p.to_dict(),
                "derived": {
                    **dv.__dict__,
                    "trailer": None if dv.trailer is None else asdict(dv.trailer),
                },
                "sim": {
                    "integrator": mujoco.mjtIntegrator(m.opt.integrator).name,
                    "timestep": dt,
                    "record_every": self.record_every,
                    "ecu": self.ecu,
                    "charge_scale": self.charge_scale,
                    "level": self.level,
                    "start": self.x_start,
                    "duration": self.n * dt,
                    "road": {"x0": road.x0, "dx": road.dx, "n": len(road.left)},
                },
                "valve_pulses": _pulse_list(self.ctl.pulses, dt),
                **({"air": self._air_report()} if self.air is not None else {}),
                **({"trailer": self._trailer_report()} if self.tctl is not None else {}),
                "provenance": provenance(),
            }
        )
        return Drive(meta=meta, **out)


def record_columns(p: VehicleParams) -> int:
    """Columns of a recorded row of a drive of ``p`` while it runs (``limits.drive_bytes``).

    The solo tractor's Drive row (:data:`~truckroad_sim.limits.DRIVE_COLUMNS`); a
    semitrailer adds a tyre force (a Drive channel) and a wheel height (for the record
    instant's force, dropped at the end) per tyre.
    """
    if not p.trailer.enabled:
        return DRIVE_COLUMNS
    return DRIVE_COLUMNS + 2 * 2 * len(p.trailer.axle_offsets)


def step_columns(tm: TruckModel) -> int:
    """float64 numbers per physics step of a chunk's buffers (``limits.drive_bytes``): the
    full-physics states, the sensor data and the control blocks (states and controls
    double-buffered: ``simulate`` rolls one chunk while it prepares the next)."""
    m = tm.model
    nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return 2 * nstate + m.nsensordata + 2 * m.nu


def _pulse_list(pulses: list[Any], dt: float) -> list[list[float]]:
    """[start [s], stop [s], mean charge rate [1/s]] of each valve pulse."""
    return [
        [pl.start * dt, pl.stop * dt, pl.rate if pl.rates is None else float(pl.rates.mean())]
        for pl in pulses
    ]


def _trailer_road(road: RoadLike, p: VehicleParams) -> WheelRoad | None:
    """Effective road of the semitrailer's tyres (the tractor's footprint switch and the
    trailer's tyre radius and damping), or None for point contact without tyre damping."""
    t = p.trailer
    if not t.enabled or (not p.tyre_footprint.enabled and t.tyre.damping == 0):
        return None
    a = len(t.axle_offsets)
    return WheelRoad(
        road.x0,
        road.dx,
        road.left,
        road.right,
        (t.tyre_radius,) * a,
        p.tyre_footprint,
        (t.tyre.stiffness,) * a,
        (t.tyre.damping,) * a,
    )


def _wheel_road(road: RoadLike, p: VehicleParams) -> WheelRoad | None:
    """Effective road of the four wheels, or None for point contact without tyre damping."""
    if not p.tyre_footprint.enabled and p.tyre_front.damping == 0 and p.tyre_rear.damping == 0:
        return None
    g = p.geometry
    return WheelRoad(
        road.x0,
        road.dx,
        road.left,
        road.right,
        (g.tyre_radius_front, g.tyre_radius_rear),
        p.tyre_footprint,
        (p.tyre_front.stiffness, p.tyre_rear.stiffness),
        (p.tyre_front.damping, p.tyre_rear.damping),
    )

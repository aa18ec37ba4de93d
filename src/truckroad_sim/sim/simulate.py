"""Drive the truck over a road profile: all physics in MuJoCo via ``mujoco.rollout``.

The truck stands still in x ("shaker rig"): per physics step, the road height under each
wheel is the ctrl of its tyre actuator, the rear wheels seeing the profile at
``x - wheelbase``. A drive is cut into chunks (``chunk_duration``) so memory stays
bounded; each chunk is one ``rollout`` call with per-step ctrl arrays, continued from the
final full-physics state of the previous chunk (bit-identical to one long call). The ECU
(``vehicle.ecu``) runs on each chunk's output and may shorten it to the start of a valve
pulse it decides (speculative execution, exact).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import mujoco.rollout
import numpy as np

from truckroad_sim.sim.drive import Drive, provenance
from truckroad_sim.vehicle.ecu import LevelCommand, LevelController, level_targets
from truckroad_sim.vehicle.model import CORNERS, TruckModel, build_model
from truckroad_sim.vehicle.params import VehicleParams

__all__ = [
    "RoadLike",
    "SimulationDivergedError",
    "road_heights",
    "simulate",
    "static_state_on_road",
]


class RoadLike(Protocol):
    """Anything with a road profile: heights [m] of two wheel tracks on a uniform grid."""

    x0: float
    dx: float
    left: np.ndarray
    right: np.ndarray


class SimulationDivergedError(RuntimeError):
    """The physics produced non-finite or absurd values; the message names the case."""


#: Suspension extension beyond which a run is called diverged [m] (travel is ~0.1 m).
_DIVERGED_EXTENSION = 1.0


def road_heights(road: RoadLike, x_front: np.ndarray, wheelbase: float) -> np.ndarray:
    """Road height [m] under FL, FR, RL, RR for front-axle positions ``x_front`` [m].

    Linear interpolation of the profile; rear wheels at ``x_front - wheelbase``. Both axles
    follow the profile's left and right tracks.
    """
    n = len(road.left)
    xs = road.x0 + road.dx * np.arange(n)
    left, right = np.asarray(road.left, float), np.asarray(road.right, float)
    xr = x_front - wheelbase
    return np.stack(
        [
            np.interp(x_front, xs, left),
            np.interp(x_front, xs, right),
            np.interp(xr, xs, left),
            np.interp(xr, xs, right),
        ],
        axis=-1,
    )


def static_state_on_road(
    tm: TruckModel, heights: np.ndarray, charge_scale: float = 1.0, iterations: int = 30
) -> np.ndarray:
    """Full-physics state of the static equilibrium on road heights ``heights`` (4,) [m].

    Newton iteration on ``qacc(qpos) = 0`` with finite-difference Jacobian, starting
    from the ``static`` keyframe, with the bellows charge scaled by ``charge_scale``.
    """
    m = tm.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, tm.key_static)
    d.ctrl[tm.tyre_ctrl] = heights
    d.act[:] *= charge_scale
    if np.any(heights != 0.0) or charge_scale != 1.0:
        # Settle first (dynamic relaxation with the truck's own dampers, road held): robust
        # across the kinks of the piecewise-linear force laws, where Newton from the
        # keyframe can diverge; Newton then polishes the settled state.
        d.qvel[:] = 0.0
        mujoco.mj_step(m, d, nstep=max(1, round(4.0 / m.opt.timestep)))
        d.qvel[:] = 0.0
        d.time = 0.0
        eps = 1e-6
        for _ in range(iterations):
            mujoco.mj_forward(m, d)
            r0 = d.qacc.copy()
            if np.abs(r0).max() < 1e-10:
                break
            jac = np.empty((m.nv, m.nv))
            q0 = d.qpos.copy()
            for i in range(m.nv):
                d.qpos[:] = q0
                d.qpos[i] += eps
                mujoco.mj_forward(m, d)
                jac[:, i] = (d.qacc - r0) / eps
            # Damped Newton: the force laws are piecewise linear (tyre lift-off, bellows
            # pieces, stops), so a full step can jump to a far kink; halve until the
            # residual drops (a full step from the keyframe diverged to 1e9 m on class C).
            step = np.linalg.lstsq(jac, r0, rcond=None)[0]
            norm0 = float(np.abs(r0).max())
            for _ in range(30):
                d.qpos[:] = q0 - step
                mujoco.mj_forward(m, d)
                if np.all(np.isfinite(d.qacc)) and float(np.abs(d.qacc).max()) < norm0:
                    break
                step *= 0.5
            else:
                d.qpos[:] = q0
    mujoco.mj_forward(m, d)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out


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
        v = float(speed)
        x_row = start + v * k * dt
        x_ctrl = start + v * (k + 0.5) * dt if midpoint else x_row
        return _Kinematics(x_ctrl, x_row, np.full(n, v))
    # Speed profile: integrate on the half-step grid with the trapezoid rule.
    th = np.arange(2 * n + 1) * (dt / 2)
    if callable(speed):
        vh = np.asarray(speed(th), dtype=float)
    else:
        ts, vs = (np.asarray(a, dtype=float) for a in speed)
        vh = np.interp(th, ts, vs)
    if np.any(vh < 0):
        raise ValueError("speed must be >= 0")
    xh = start + np.concatenate([[0.0], np.cumsum(0.5 * (vh[1:] + vh[:-1]) * (dt / 2))])
    x_row = xh[0:-1:2]
    return _Kinematics(xh[1::2] if midpoint else x_row, x_row, vh[0:-1:2])


def _meta_json(obj: Any) -> Any:
    return json.loads(
        json.dumps(obj, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    )


def simulate(
    road: RoadLike,
    speed: float | tuple[np.ndarray, np.ndarray] | Callable[[np.ndarray], np.ndarray],
    vehicle: VehicleParams | str | TruckModel = "unladen",
    *,
    duration: float | None = None,
    start: float | None = None,
    level: LevelCommand = "normal",
    ecu: bool = True,
    charge_scale: float = 1.0,
    integrator: str = "implicitfast",
    timestep: float | None = None,
    chunk_duration: float = 20.0,
    record_every: int = 1,
    case: str = "drive",
    seed: int | None = None,
    scenario: Any = None,
) -> Drive:
    """Simulate a drive over ``road`` and return its full-rate ground truth.

    Parameters
    ----------
    road : RoadLike
        Profile with ``x0``, ``dx`` [m] and ``left``, ``right`` heights [m].
    speed : float, (times, speeds) or callable
        Constant speed [m/s], a piecewise-linear profile (times [s], speeds [m/s]) or a
        function of time arrays.
    vehicle : VehicleParams, str or TruckModel
        Parameters, preset name, or an already compiled model (reused, not modified).
    duration : float, optional
        Simulated time [s]; default: until the rear axle reaches the profile's end
        (constant speed only).
    start : float, optional
        Initial front-axle position [m]; default ``x0 + wheelbase`` (rear axle at the
        profile start).
    level : LevelCommand
        Commanded level: ``"normal"``, ``"NL2"``, ``"NL3"``, metres, ``"<n> mm"`` or a
        schedule ``[(t, level), ...]``.
    ecu : bool
        Run the level controller; False keeps the valve closed.
    charge_scale : float
        Initial bellows charge relative to the static charge of this load (e.g. 0.8: the
        truck starts low, as after loading, and the ECU has to raise it).
    integrator : str
        ``implicitfast`` (default, 1 ms) or ``RK4`` (reference: use ``timestep=0.002``;
        the road is then sampled at mid-step, since MuJoCo holds ctrl over the RK4 stages).
    timestep : float, optional
        Physics timestep [s]; default the model's (1 ms).
    chunk_duration : float
        Longest rollout call [s]; results do not depend on it.
    record_every : int
        Keep every k-th physics step in the Drive.
    case : str
        Name used in error messages and metadata.
    seed : int, optional
        Recorded in the provenance (the simulation itself uses no random numbers).
    scenario : Any
        JSON-serialisable description recorded in the metadata.

    Returns
    -------
    Drive

    Raises
    ------
    SimulationDivergedError
        If the physics becomes non-finite or a suspension extension exceeds 1 m.
    ValueError
        If the drive would leave the road profile.
    """
    if isinstance(vehicle, TruckModel):
        tm = vehicle
        if timestep is not None or integrator != "implicitfast":
            raise ValueError("pass integrator/timestep when building the TruckModel, not here")
    else:
        tm = build_model(vehicle, timestep=timestep, integrator=integrator)
    m, p, dv = tm.model, tm.params, tm.derived
    dt = float(m.opt.timestep)
    midpoint = m.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    wb = p.geometry.wheelbase
    n_road = len(road.left)
    if len(road.right) != n_road or n_road < 2:
        raise ValueError(f"{case}: road tracks must have equal length >= 2")
    x_end = road.x0 + road.dx * (n_road - 1)
    x_start = road.x0 + wb if start is None else float(start)
    if duration is None:
        if not isinstance(speed, (int, float)) or speed <= 0:
            raise ValueError(f"{case}: give a duration for a speed profile or zero speed")
        duration = (x_end - x_start) / float(speed)
    n = round(duration / dt)
    if n < 1:
        raise ValueError(f"{case}: duration {duration} s is shorter than one step")
    kin = _kinematics(speed, x_start, n, dt, midpoint)
    if kin.x_row[0] - wb < road.x0 - 1e-9 or kin.x_ctrl[-1] > x_end + 1e-9:
        raise ValueError(
            f"{case}: the drive leaves the road profile [{road.x0}, {x_end}] m "
            f"(front axle {kin.x_row[0]:.2f}..{kin.x_ctrl[-1]:.2f} m, wheelbase {wb} m)"
        )

    # ECU samples and their targets are known in advance (time and speed only).
    ctl = LevelController(p.ecu, p.valve, (dv.charge_rate_raise, dv.charge_rate_lower), dt)
    # The filter starts at the initial level (as after the ECU's start-up), set below.
    all_samples = ctl.samples_in(0, n)
    v_s = kin.v_row[all_samples]
    t_s = all_samples * dt
    tgt_s = level_targets(level, p.ecu, t_s, v_s)
    moving_s = v_s > p.ecu.standstill_speed

    state0 = static_state_on_road(
        tm, road_heights(road, np.array([kin.x_row[0]]), wb)[0], charge_scale
    )
    sens = tm.sensor
    ctl.y = _level_of_state(tm, state0)

    # Output buffers (decimated).
    # Row i of rollout's sensordata describes the state at the start of step i (t = i dt).
    rec = np.arange(0, n, record_every)
    nr = rec.size
    out: dict[str, np.ndarray] = {}

    def buf(name: str, *shape: int, dtype: type = float) -> np.ndarray:
        out[name] = np.empty((nr, *shape), dtype=dtype)
        return out[name]

    for name, cols in (
        ("extension", 4),
        ("road", 4),
        ("damper_force", 4),
        ("damper_velocity", 4),
        ("tyre_force", 4),
        ("bumpstop_force", 4),
        ("spring_force", 4),
        ("wheel", 4),
        ("bellows_force", 2),
        ("bellows_extension", 2),
        ("charge", 2),
        ("bellows_pressure", 2),
        ("acc_chassis", 3),
        ("angacc_chassis", 3),
        ("acc_seat", 3),
        ("acc_axle", 2),
    ):
        buf(name, cols)
    for name in ("level", "level_command", "level_filtered", "valve"):
        buf(name)

    def cols(prefix: str, names: tuple[str, ...]) -> np.ndarray:
        return np.concatenate(
            [np.arange(sens[f"{prefix}{c}"].start, sens[f"{prefix}{c}"].stop) for c in names]
        )

    c_ext = cols("extension_", CORNERS)
    c_wheel = cols("wheel_", CORNERS)
    c_dv = cols("damper_velocity_", CORNERS)
    c_tyre = cols("tyre_force_", CORNERS)
    c_damp = cols("damper_force_", CORNERS)
    c_stop = cols("bumpstop_force_", CORNERS)
    c_leaf = cols("spring_force_front_", ("left", "right"))
    c_bel = cols("bellows_force_rear_", ("left", "right"))
    c_bext = cols("bellows_extension_rear_", ("left", "right"))
    c_level = sens["level_rear_left"].start
    c_acc = np.arange(sens["acc_chassis"].start, sens["acc_chassis"].stop)
    c_ang = np.arange(sens["angacc_chassis"].start, sens["angacc_chassis"].stop)
    c_seat = np.arange(sens["acc_seat_driver"].start, sens["acc_seat_driver"].stop)
    c_axle = np.array([sens["acc_axle_front"].start + 2, sens["acc_axle_rear"].start + 2])
    b = p.bellows
    act_lo, act_hi = m.actuator_actrange[tm.valve_ctrl[0]]

    chunk = max(1, round(chunk_duration / dt))
    nu, ns = m.nu, m.nsensordata
    ctrl = np.zeros((1, chunk, nu))
    sdata = np.empty((1, chunk, ns))
    data = mujoco.MjData(m)
    roller = mujoco.rollout.Rollout(nthread=0)
    fp = mujoco.mjtState.mjSTATE_FULLPHYSICS
    badqacc = int(mujoco.mjtWarning.mjWARN_BADQACC)
    state = state0[None, :].copy()
    charge = float(dv.charge) * charge_scale
    y_hold = ctl.y  # filtered level held between samples
    s_ptr = 0  # next ECU sample index

    def run(nstep: int) -> None:
        # skip_checks with state=None: no per-step state output; the final state is read
        # back from `data`, which the single-threaded rollout steps in place.
        roller.rollout(
            [m],
            [data],
            state,
            ctrl[:, :nstep],
            nstep=nstep,
            sensordata=sdata[:, :nstep],
            skip_checks=True,
            state=None,
        )

    valve_dirty = False
    try:
        k = 0
        while k < n:
            stop = min(n, k + chunk)
            ns_ = stop - k
            # Only the tyre and valve columns ever change; the rest stay 0 from allocation.
            ctrl[0, :ns_][:, tm.tyre_ctrl] = road_heights(road, kin.x_ctrl[k:stop], wb)
            vrate = ctl.valve_rate(k, stop)
            if valve_dirty or vrate.any():
                ctrl[0, :ns_][:, tm.valve_ctrl] = vrate[:, None]
                valve_dirty = bool(vrate.any())
            data.warning[badqacc].number = 0
            run(ns_)
            sd = sdata[0, :ns_]
            if data.warning[badqacc].number:
                # MuJoCo resets the state after a bad qacc and carries on: never accept that.
                raise SimulationDivergedError(
                    f"case {case!r} ({p.name}): MuJoCo reported an unstable simulation (bad qacc) "
                    f"between t = {k * dt:.4f} and {stop * dt:.4f} s; integrator "
                    f"{mujoco.mjtIntegrator(m.opt.integrator).name}, dt = {dt} s"
                )
            if not np.isfinite(sd).all() or np.abs(sd[:, c_ext]).max() > _DIVERGED_EXTENSION:
                bad = np.flatnonzero(
                    ~np.isfinite(sd).all(axis=1)
                    | (np.abs(sd[:, c_ext]).max(axis=1) > _DIVERGED_EXTENSION)
                )
                raise SimulationDivergedError(
                    f"case {case!r} ({p.name}): simulation diverged at "
                    f"t = {(k + bad[0]) * dt:.4f} s "
                    f"(front axle at x = {kin.x_row[k + bad[0]]:.2f} m); integrator "
                    f"{mujoco.mjtIntegrator(m.opt.integrator).name}, dt = {dt} s"
                )
            valid = stop
            if ecu and s_ptr < all_samples.size:
                s_end = int(np.searchsorted(all_samples, stop, side="left"))
                steps = all_samples[s_ptr:s_end]
                valid, pulse, yv = ctl.scan(
                    steps, sd[steps - k, c_level], moving_s[s_ptr:s_end], tgt_s[s_ptr:s_end], stop
                )
                if pulse is not None:
                    # Re-run to the pulse start to get the exact state there.
                    run(valid - k)
                    sd = sdata[0, : valid - k]
                n_used = yv.size
            else:
                n_used, yv = 0, np.zeros(0)
            mujoco.mj_getState(m, data, state[0], fp)

            # Record rows [k, valid).
            sel = rec[(rec >= k) & (rec < valid)]
            if sel.size:
                r = slice(
                    int(np.searchsorted(rec, sel[0])), int(np.searchsorted(rec, sel[0])) + sel.size
                )
                rows = sel - k
                sdr = sd[rows[0] : rows[-1] + 1 : record_every]
                out["road"][r] = (
                    road_heights(road, kin.x_row[sel], wb)
                    if midpoint
                    else ctrl[0, rows][:, tm.tyre_ctrl]
                )
                for name, c in (
                    ("extension", c_ext),
                    ("wheel", c_wheel),
                    ("damper_velocity", c_dv),
                    ("tyre_force", c_tyre),
                    ("damper_force", c_damp),
                    ("bumpstop_force", c_stop),
                    ("bellows_force", c_bel),
                    ("bellows_extension", c_bext),
                    ("acc_chassis", c_acc),
                    ("angacc_chassis", c_ang),
                    ("acc_seat", c_seat),
                    ("acc_axle", c_axle),
                ):
                    out[name][r] = sdr[:, c]
                fb, eb = out["bellows_force"][r], out["bellows_extension"][r]
                out["bellows_pressure"][r] = fb / (b.area + b.area_slope * eb)
                out["spring_force"][r, :2] = sdr[:, c_leaf]
                out["spring_force"][r, 2:] = b.lever_ratio * fb
                out["level"][r] = sdr[:, c_level]
                out["valve"][r] = vrate[rows]
            # Charge at the start of each step: the integrator's update act += dt * ctrl,
            # clamped to actrange.
            # Sequential cumsum from the carried value repeats MuJoCo's additions in order, so
            # the result does not depend on the chunking.
            ch = np.clip(
                np.cumsum(np.concatenate([[charge], vrate[: valid - k] * dt])), act_lo, act_hi
            )
            if sel.size:
                out["charge"][r] = ch[rows][:, None]
            charge = float(ch[-1])
            # ECU filtered level and command, held between samples.
            if ecu and n_used:
                seg = all_samples[s_ptr : s_ptr + n_used]
                if sel.size:
                    idx = np.searchsorted(seg, sel, side="right") - 1
                    prev = np.where(idx >= 0, yv[np.clip(idx, 0, None)], y_hold)
                    out["level_filtered"][r] = prev
                y_hold = float(yv[-1])
                s_ptr += n_used
            elif sel.size:
                out["level_filtered"][r] = y_hold
            k = valid
    finally:
        roller.close()

    # Command per record: the target of the latest sample at or before it.
    if all_samples.size:
        idx = np.searchsorted(all_samples, rec, side="right") - 1
        out["level_command"][:] = np.where(idx >= 0, tgt_s[np.clip(idx, 0, None)], tgt_s[0])
    else:
        out["level_command"][:] = level_targets(level, p.ecu, np.zeros(1), kin.v_row[:1])[0]

    meta = _meta_json(
        {
            "case": case,
            "seed": seed,
            "scenario": scenario,
            "vehicle": p.to_dict(),
            "derived": {k: v for k, v in dv.__dict__.items()},
            "sim": {
                "integrator": mujoco.mjtIntegrator(m.opt.integrator).name,
                "timestep": dt,
                "record_every": record_every,
                "ecu": ecu,
                "charge_scale": charge_scale,
                "level": level,
                "start": x_start,
                "duration": n * dt,
                "road": {"x0": road.x0, "dx": road.dx, "n": n_road},
            },
            "valve_pulses": [[pl.start * dt, pl.stop * dt, pl.rate] for pl in ctl.pulses],
            "provenance": provenance(),
        }
    )
    return Drive(
        t=rec * dt,
        speed=kin.v_row[rec].copy(),
        x=kin.x_row[rec].copy(),
        lift_off=out["tyre_force"] == 0.0,
        meta=meta,
        **out,
    )


def _level_of_state(tm: TruckModel, state: np.ndarray) -> float:
    d = mujoco.MjData(tm.model)
    mujoco.mj_setState(tm.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(tm.model, d)
    return float(d.sensordata[tm.sensor["level_rear_left"]][0])

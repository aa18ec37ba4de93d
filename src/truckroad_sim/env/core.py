"""Step-wise simulation core of the ride-height environment: N trucks in one batch.

The single environment is this core with ``n = 1``; the vector environment is the same
core with ``n = num_envs``. Both therefore run identical arithmetic per truck, which is
what makes the vector env bit-identical to a ``SyncVectorEnv`` of single envs.

One environment step (``control_period``, 0.1 s) is one ``mujoco.batch.Batch.rollout``
call of 100 physics substeps for all trucks, with the road height under each wheel and
the valve flow per substep in the control block, so the physics runs in C. Between
calls, numpy (vectorised over the trucks) does what the ECU does:

* the level controller of :mod:`truckroad_sim.vehicle.ecu` (first-order filtered level,
  dead band, one valve pulse at a time, hold-off), re-implemented vectorised. Its valve
  dead time (0.15 s) exceeds the control period, so every pulse decided during a step
  starts in a later step and no chunk ever needs re-running (the speculative scheme of
  ``sim.simulate`` is not needed here);
* the ECU's view of its sensors: the rear-left level sensor and both rear bellows
  pressures sampled at the ADC rate and quantised as the signal-chain preset says,
  the vehicle speed quantised as CCVS1 (1/256 km/h);
* the features of the observation, and the reward terms from the ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import mujoco
import mujoco.batch
import numpy as np
import scipy.signal

from truckroad_sim.env.routes import CLASSES, Route
from truckroad_sim.sensors import chain_preset
from truckroad_sim.vehicle import Masses, TruckModel, VehicleParams, build_model, preset

__all__ = ["PAYLOADS", "CoreConfig", "TruckCore", "truck_model"]

#: Payload presets of the environment: the two vehicle presets and a part load.
PAYLOADS = ("unladen", "part_load", "laden_40t")
#: Suspension extension beyond which a truck is called diverged [m] (travel is ~0.1 m).
_DIVERGED_EXTENSION = 1.0
#: Sensors the ECU reads: rear-left level [mm] and rear bellows gauge pressures [bar].
SENSORS = ("level", "pressure_left", "pressure_right")
_FEATURES_PER_SENSOR = ("last", "mean_short", "mean_long", "std_short", "std_long")
_BP_FEATURES = ("bprms_short", "bprms_long")
SCALARS = (
    "speed",
    "speed_change",
    "level_command",
    "level_filtered",
    "valve",
    "valve_pending",
    "ecu_busy",
    "time_since_change",
)


def _params(payload: str) -> VehicleParams:
    if payload == "part_load":
        return VehicleParams(name="part_load", masses=Masses(kingpin_load=5000.0))
    return preset(payload)


@lru_cache(maxsize=8)
def truck_model(payload: str) -> TruckModel:
    """Compiled truck of a payload preset (cached per process; models are read-only)."""
    if payload not in PAYLOADS:
        raise ValueError(f"unknown payload {payload!r}; use one of {', '.join(PAYLOADS)}")
    return build_model(_params(payload))


@dataclass(frozen=True)
class CoreConfig:
    """Numbers of the core (see :class:`~truckroad_sim.env.RideHeightEnv` for meanings)."""

    control_period: float = 0.1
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
        p = tm.params
        self.ecu_period = max(1, round(p.ecu.period / dt))
        if nsub % self.ecu_period:
            raise ValueError("control_period must be a whole number of ECU periods")
        self.dead = max(1, round(p.valve.dead_time / dt))
        if self.dead < nsub:
            # Decisions inside a step would act inside the same step: the exact chunked
            # scheme of this core needs the dead time to cover one control period.
            raise ValueError(
                f"valve dead time {p.valve.dead_time} s is shorter than the control period "
                f"{config.control_period} s"
            )
        self.nu = m.nu
        self.tyre_ctrl, self.valve_ctrl = tm.tyre_ctrl, tm.valve_ctrl
        sens = tm.sensor
        self.c_level = sens["level_rear_left"].start
        self.c_ext = np.array([sens[f"extension_{c}"].start for c in _CORNERS])
        self.c_bump = np.array([sens[f"bumpstop_force_{c}"].start for c in _CORNERS])
        self.c_bf = np.array([sens[f"bellows_force_rear_{s}"].start for s in ("left", "right")])
        self.c_be = np.array([sens[f"bellows_extension_rear_{s}"].start for s in ("left", "right")])
        self.wb = p.geometry.wheelbase
        self.gap = p.bumpstop_rear.gap
        self.bel_area, self.bel_slope = p.bellows.area, p.bellows.area_slope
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
        self.fs = 1.0 / (self.adc_every * dt)
        self.n_adc = nsub // self.adc_every
        self.w_short = round(config.short_window * self.fs)
        self.w_long = round(config.long_window * self.fs)
        self.w_raw = round(config.raw_window * self.fs)
        self.w_buf = max(self.w_long, self.w_raw)
        self.sos = scipy.signal.butter(
            4, config.bandpass, btype="bandpass", fs=self.fs, output="sos"
        )
        self.zi_unit = scipy.signal.sosfilt_zi(self.sos)  # (nsec, 2)

        self.batch = mujoco.batch.Batch(m, n, nthread=nthread)
        self.models: list[TruckModel] = [tm] * n
        self.batch.set_models([t.model for t in self.models])
        self.ctrl = np.zeros((n, nsub, m.nu))
        self.sd = np.empty((n, nsub, m.nsensordata))
        self.routes: list[Route | None] = [None] * n
        self._bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._alloc()

    # -- state ---------------------------------------------------------------------------

    def _alloc(self) -> None:
        n = self.n
        self.step_i = np.zeros(n, dtype=np.int64)  # control steps done
        self.k = np.zeros(n, dtype=np.int64)  # physics steps done
        self.n_steps = np.ones(n, dtype=np.int64)
        self.target = np.zeros(n)
        self.y = np.zeros(n)  # ECU filtered level [m]
        self.busy = np.zeros(n, dtype=np.int64)
        self.p_start = np.zeros(n, dtype=np.int64)
        self.p_stop = np.zeros(n, dtype=np.int64)
        self.p_rate = np.zeros(n)
        self.rate_raise = np.zeros(n)
        self.rate_lower = np.zeros(n)
        self.buf = np.zeros((n, len(SENSORS), self.w_buf))  # ADC samples (mm, bar)
        self.bp = np.zeros((n, len(SENSORS), self.w_buf))  # band-passed samples
        self.zi = np.zeros((self.sos.shape[0], n * len(SENSORS), 2))
        self.v_hist = np.zeros((n, round(1.0 / self.cfg.control_period) + 1))
        self.since_change = np.zeros(n)
        self.in_contact = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self.v0 = np.zeros(n)  # free-air factor: 2 V0 [m^3] per unit of charge

    def reset_truck(self, i: int, route: Route, target: float) -> None:
        """Put truck ``i`` at the start of ``route`` in its static state, ECU at ``target``."""
        tm = truck_model(route.spec.payload)
        if self.models[i] is not tm:
            self.models[i] = tm
            self.batch.set_models([t.model for t in self.models])
        self.routes[i] = route
        self.batch.reset(ids=[i], keyframe=[tm.key_static])
        self.batch.warning[i] = 0
        # The bound sensordata is not made current by a reset of some ids: compute the
        # initial sensor values on a copy of the state.
        d0 = self.batch.get_data(i)
        mujoco.mj_forward(tm.model, d0)
        sd0 = np.array(d0.sensordata)
        dv = tm.derived
        self.step_i[i], self.k[i], self.n_steps[i] = 0, 0, route.n_steps
        self.target[i] = target
        level0 = float(sd0[self.c_level])
        self.y[i] = level0
        self.busy[i] = self.p_start[i] = self.p_stop[i] = 0
        self.p_rate[i] = 0.0
        self.rate_raise[i], self.rate_lower[i] = dv.charge_rate_raise, dv.charge_rate_lower
        self.v0[i] = 2.0 * tm.params.bellows.volume
        x0 = self._adc(sd0[None, None, :])[0, :, 0]
        self.buf[i] = x0[:, None]
        self.bp[i] = 0.0
        nsens = len(SENSORS)
        # Band-pass in steady state for the constant initial signal (zero output).
        self.zi[:, i * nsens : (i + 1) * nsens, :] = self.zi_unit[:, None, :] * x0[None, :, None]
        v = (route.x_ctrl[1] - route.x_ctrl[0]) / self.cfg.control_period
        self.v_hist[i] = _quantise_speed(v)
        self.since_change[i] = 0.0
        self.in_contact[i] = False
        self.diverged[i] = False

    def _adc(self, sd: np.ndarray) -> np.ndarray:
        """Quantised ECU samples (n, 3, m) [mm, bar] from sensordata rows (n, m, nsd)."""
        level = sd[:, :, self.c_level] * 1e3
        fb = sd[:, :, self.c_bf]
        eb = sd[:, :, self.c_be]
        p = fb / (self.bel_area + self.bel_slope * eb) * 1e-5
        out = np.concatenate([level[:, None, :], np.moveaxis(p, 2, 1)], axis=1)
        res = np.array([self.res[0], self.res[1], self.res[1]])[None, :, None]
        return np.round(out / res) * res

    # -- stepping ------------------------------------------------------------------------

    def step(self, target: np.ndarray, ids: np.ndarray) -> dict[str, np.ndarray]:
        """Advance trucks ``ids`` by one control step with commanded levels ``target`` [m].

        Returns
        -------
        dict of str to numpy.ndarray
            Per-step ground-truth quantities of the trucks ``ids`` (see the env's info).
        """
        cfg, nsub, dt = self.cfg, self.nsub, self.dt
        n = ids.size
        self.target[ids] = target
        # Front-axle position at the start of each substep (linear within the step).
        x_a = np.empty(n)
        x_b = np.empty(n)
        for j, i in enumerate(ids):
            r = self.routes[i]
            s = self.step_i[i]
            x_a[j], x_b[j] = r.x_ctrl[s], r.x_ctrl[s + 1]
        frac = np.arange(nsub) / nsub
        xf = x_a[:, None] + (x_b - x_a)[:, None] * frac[None, :]
        ctrl = self.ctrl[:n] if n < self.n else self.ctrl
        for j, i in enumerate(ids):
            r = self.routes[i]
            heights = ctrl[j][:, self.tyre_ctrl]
            _road(r, xf[j], heights[:, 0:1], heights[:, 1:2], 0.0)
            _road(r, xf[j], heights[:, 2:3], heights[:, 3:4], self.wb)
            ctrl[j][:, self.tyre_ctrl] = heights
        # Valve flow per substep from the pending/active pulse of each truck.
        steps = self.k[ids][:, None] + np.arange(nsub)[None, :]
        on = (steps >= self.p_start[ids][:, None]) & (steps < self.p_stop[ids][:, None])
        vrate = np.where(on, self.p_rate[ids][:, None], 0.0)
        ctrl[:, :, self.valve_ctrl] = vrate[:, :, None]
        warn0 = self.batch.warning[ids, :, 1].sum(axis=1)  # [lastinfo, number]
        sd = self.sd[:n] if n < self.n else self.sd
        self.batch.rollout(
            nsub,
            ctrl,
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            record=("sensordata",),
            ids=None if n == self.n else ids,
            out={"sensordata": sd},
        )
        warned = self.batch.warning[ids, :, 1].sum(axis=1) > warn0
        ext = sd[:, :, self.c_ext]
        bad = warned | ~np.isfinite(sd).all(axis=(1, 2)) | (np.abs(ext).max(axis=(1, 2)) > 1.0)
        self.diverged[ids] |= bad

        # ECU: samples every ecu_period substeps at the state the row describes.
        rows = np.arange(0, nsub, self.ecu_period)
        ecu_x = np.where(bad[:, None], 0.0, sd[:, rows, self.c_level])
        self._ecu(ids, ecu_x, self.k[ids][:, None] + rows[None, :])

        # ECU sensors at the ADC rate: shift buffers, band-pass, features.
        adc_rows = np.arange(0, nsub, self.adc_every)
        x_new = self._adc(np.where(bad[:, None, None], 0.0, sd[:, adc_rows, :]))
        nsens = len(SENSORS)
        zsel = (ids[:, None] * nsens + np.arange(nsens)[None, :]).ravel()
        y_bp, zo = scipy.signal.sosfilt(
            self.sos, x_new.reshape(n * nsens, -1), axis=-1, zi=self.zi[:, zsel, :]
        )
        self.zi[:, zsel, :] = zo
        m = self.n_adc
        everyone = n == self.n
        for arr, new in ((self.buf, x_new), (self.bp, y_bp.reshape(n, nsens, m))):
            # Shift (not a ring): every truck keeps its samples in time order, so window
            # reductions sum in the same order in a single and in a vector env.
            sub = arr if everyone else arr[ids]
            sub[:, :, :-m] = sub[:, :, m:].copy()
            sub[:, :, -m:] = new
            if not everyone:
                arr[ids] = sub

        # Ground truth for the reward.
        dist = x_b - x_a
        v = dist / cfg.control_period
        self.v_hist[ids] = np.concatenate(
            [self.v_hist[ids][:, 1:], _quantise_speed(v)[:, None]], axis=1
        )
        level_true = sd[:, :, self.c_level].mean(axis=1)
        p_drag = 0.5 * cfg.air_density * cfg.drag_area * v**3
        drag_energy = p_drag * cfg.control_period
        saved = cfg.drag_per_10mm * (-level_true / 0.010) * drag_energy
        bump = sd[:, :, self.c_bump[2:]]  # rear (levelled) axle only
        contact = (bump > 0.0).any(axis=2)  # (n, nsub)
        prev = np.concatenate([self.in_contact[ids][:, None], contact[:, :-1]], axis=1)
        hits = (contact & ~prev).sum(axis=1)
        self.in_contact[ids] = contact[:, -1]
        front_contact = (sd[:, :, self.c_bump[:2]] > 0.0).any(axis=(1, 2))
        clearance = (self.gap + ext[:, :, 2:]).min(axis=(1, 2))
        near = (clearance < cfg.near_miss_margin) & ~contact.any(axis=1)
        air = self.v0[ids] * np.where(vrate > 0, vrate, 0.0).sum(axis=1) * dt * 1e3  # NL
        self.k[ids] += nsub
        self.step_i[ids] += 1
        self.since_change[ids] += cfg.control_period
        x_front = x_b
        cls_now = np.array([self.routes[i].class_at(x) for i, x in zip(ids, x_front, strict=True)])
        ahead = np.array(
            [
                self.routes[i].worst_class(x - self.wb, x + cfg.lookahead)
                for i, x in zip(ids, x_front, strict=True)
            ]
        )
        return {
            "x": x_front,
            "speed": v,
            "level": level_true,
            "drag_energy": drag_energy,
            "aero_energy_saved": np.where(bad, 0.0, saved),
            "bump_hits": np.where(bad, 0, hits),
            "bump_contact_time": contact.sum(axis=1) * dt,
            # One contiguous row per truck: numpy's pairwise sum then adds in the same order
            # whatever the number of trucks, so vector and single envs agree to the bit.
            "bump_impulse": np.ascontiguousarray(bump).reshape(len(ids), -1).sum(axis=1) * dt,
            "front_bump_contact": front_contact,
            "min_clearance": clearance,
            "near_miss": near & ~bad,
            "air_used": air,
            "road_class": cls_now,
            "class_ahead": ahead,
            "sim_diverged": bad,
        }

    def _ecu(self, ids: np.ndarray, level: np.ndarray, steps: np.ndarray) -> None:
        """The level controller of ``vehicle.ecu.LevelController``, vectorised over trucks."""
        ecu = self.models[0].params.ecu
        valve = self.models[0].params.valve
        v = self.v_hist[ids, -1]
        moving = v > ecu.standstill_speed
        tau = np.where(moving, ecu.tau_drive, ecu.tau_standstill)
        alpha = 1.0 - np.exp(-self.ecu_period * self.dt / tau)
        db = np.where(moving, ecu.deadband_drive, ecu.deadband_standstill)
        hold = np.round(ecu.hold_factor * tau / self.dt).astype(np.int64)
        y = self.y[ids]
        busy = self.busy[ids]
        tgt = self.target[ids]
        p_start, p_stop, p_rate = self.p_start[ids], self.p_stop[ids], self.p_rate[ids]
        for j in range(level.shape[1]):
            s = steps[:, j]
            # No sample at step 0 (as LevelController.samples_in): the filter starts there.
            y = np.where(s > 0, alpha * level[:, j] + (1.0 - alpha) * y, y)
            e = y - tgt
            free = (s >= busy) & (np.abs(e) > db) & (s > 0)
            if free.any():
                raising = e < 0
                speed = np.where(raising, valve.raise_rate, valve.lower_rate)
                dur = np.minimum(np.abs(e) / speed, ecu.max_pulse)
                n_on = np.maximum(1, np.round(dur / self.dt).astype(np.int64))
                start = s + self.dead
                rate = np.where(raising, self.rate_raise[ids], self.rate_lower[ids])
                p_start = np.where(free, start, p_start)
                p_stop = np.where(free, start + n_on, p_stop)
                p_rate = np.where(free, rate, p_rate)
                busy = np.where(free, start + n_on + hold, busy)
        self.y[ids], self.busy[ids] = y, busy
        self.p_start[ids], self.p_stop[ids], self.p_rate[ids] = p_start, p_stop, p_rate

    # -- observations --------------------------------------------------------------------

    def feature_names(self, mode: str) -> list[str]:
        """Names of the observation entries in ``mode`` (``features`` or ``raw``)."""
        if mode == "raw":
            names = [f"{s}_{j}" for s in SENSORS for j in range(self.w_raw)]
        else:
            names = [f"{s}_{f}" for s in SENSORS for f in _FEATURES_PER_SENSOR + _BP_FEATURES]
        return names + list(SCALARS)

    def bounds(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """Finite (low, high) of the observation (float32)."""
        lo, hi = [], []
        per = {"level": (-200.0, 200.0), "pressure_left": (-2.0, 30.0)}
        per["pressure_right"] = per["pressure_left"]
        for s in SENSORS:
            a, b = per[s]
            span = b - a
            if mode == "raw":
                lo += [a] * self.w_raw
                hi += [b] * self.w_raw
            else:
                lo += [a, a, a, 0.0, 0.0, 0.0, 0.0]
                hi += [b, b, b, span, span, span, span]
        lo += [0.0, -20.0, -200.0, -200.0, -1.0, 0.0, 0.0, 0.0]
        hi += [60.0, 20.0, 200.0, 200.0, 1.0, 1.0, 1.0, _SINCE_CAP]
        return np.array(lo, np.float32), np.array(hi, np.float32)

    def observe(self, ids: np.ndarray, mode: str) -> np.ndarray:
        """Observation rows (len(ids), d) float32, clipped to :meth:`bounds`."""
        buf, bp = self.buf[ids], self.bp[ids]
        if mode == "raw":
            parts = [buf[:, :, -self.w_raw :].reshape(ids.size, -1)]
        else:
            ws, wl = self.w_short, self.w_long
            short, long_ = buf[:, :, -ws:], buf[:, :, -wl:]
            feats = np.stack(
                [
                    buf[:, :, -1],
                    short.mean(axis=-1),
                    long_.mean(axis=-1),
                    short.std(axis=-1),
                    long_.std(axis=-1),
                    np.sqrt((bp[:, :, -ws:] ** 2).mean(axis=-1)),
                    np.sqrt((bp[:, :, -wl:] ** 2).mean(axis=-1)),
                ],
                axis=-1,
            )
            parts = [feats.reshape(ids.size, -1)]
        k = self.k[ids]
        valve_on = (k >= self.p_start[ids]) & (k < self.p_stop[ids])
        valve = np.where(valve_on, np.sign(self.p_rate[ids]), 0.0)
        pending = (k < self.p_start[ids]).astype(float)
        busy = (k < self.busy[ids]).astype(float)
        vh = self.v_hist[ids]
        scal = np.stack(
            [
                vh[:, -1],
                vh[:, -1] - vh[:, 0],
                self.target[ids] * 1e3,
                self.y[ids] * 1e3,
                valve,
                pending,
                busy,
                np.minimum(self.since_change[ids], _SINCE_CAP),
            ],
            axis=-1,
        )
        obs = np.concatenate([*parts, scal], axis=1)
        if mode not in self._bounds:
            self._bounds[mode] = self.bounds(mode)
        lo, hi = self._bounds[mode]
        return np.clip(obs, lo, hi).astype(np.float32)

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


_CORNERS = ("front_left", "front_right", "rear_left", "rear_right")
_SINCE_CAP = 60.0


def _quantise_speed(v: np.ndarray | float) -> np.ndarray:
    """Speed [m/s] as CCVS1 carries it (1/256 km/h per bit)."""
    return np.round(np.asarray(v, dtype=float) * 3.6 * 256.0) / (256.0 * 3.6)


def _road(route: Route, x: np.ndarray, out_l: np.ndarray, out_r: np.ndarray, back: float) -> None:
    """Road heights [m] of both tracks at ``x - back`` (linear interpolation) into out."""
    u = (x - back) / route.dx
    i = np.clip(np.floor(u).astype(np.int64), 0, route.left.size - 2)
    f = u - i
    out_l[:, 0] = route.left[i] * (1.0 - f) + route.left[i + 1] * f
    out_r[:, 0] = route.right[i] * (1.0 - f) + route.right[i + 1] * f


def class_name(index: int) -> str:
    """ISO class letter of a class number."""
    return CLASSES[int(index)]

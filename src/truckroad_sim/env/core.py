"""Step-wise simulation core of the ride-height environment: N trucks in one batch.

The single environment is this core with ``n = 1``; the vector environment is the same
core with ``n = num_envs``. Both therefore run identical arithmetic per truck, which is
what makes the vector env bit-identical to a ``SyncVectorEnv`` of single envs.

One environment step (``control_period``, 0.1 s) is one ``mujoco.batch.Batch.rollout``
call of 100 physics substeps for all trucks. The truck is driven through the same
pieces as :func:`truckroad_sim.sim.simulate` (:mod:`truckroad_sim.sim.truck`): the road
lookup under each tyre contact, the bellows pressure, the divergence rule, and the level
controller vectorised over trucks (:class:`~truckroad_sim.sim.truck.VectorLevelController`,
the rule of ``vehicle.ecu.LevelController``); every episode starts from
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

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import mujoco
import mujoco.batch
import numpy as np
import scipy.signal

from truckroad_sim.env.routes import Route
from truckroad_sim.sensors import chain_preset
from truckroad_sim.sim.equilibrium import static_state_on_road
from truckroad_sim.sim.truck import (
    VectorLevelController,
    bellows_pressure,
    diverged_rows,
    road_heights,
)
from truckroad_sim.vehicle import Masses, TruckModel, VehicleParams, build_model, preset

__all__ = [
    "OBSERVATION",
    "PAYLOADS",
    "CoreConfig",
    "ObsEntry",
    "TruckCore",
    "observation_table",
    "truck_model",
    "wk_sos",
]

#: Payload presets of the environment: the two vehicle presets and a part load.
PAYLOADS = ("unladen", "part_load", "laden_40t")
#: Sensors the ECU reads: rear-left level [mm] and rear bellows gauge pressures [bar].
SENSORS = ("level", "pressure_left", "pressure_right")
_CORNERS = ("front_left", "front_right", "rear_left", "rear_right")
_SINCE_CAP = 60.0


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


def observation_table(
    mode: str, raw_samples: int = 200, preview_points: int = 0
) -> tuple[ObsEntry, ...]:
    """The observation entries of ``mode`` (``features`` or ``raw``) and a preview."""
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
    return head + SCALAR_ENTRIES + prev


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
    # Pinned to the environment's historical mode (implicitfast 1 ms): its observation
    # features and baselines were tuned at 1 kHz; the MJCF default is RK4 2 ms.
    return build_model(_params(payload), integrator="implicitfast", timestep=0.001)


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
    #: Reservoir pressure the compressor works against [Pa absolute].
    reservoir_pressure: float = 12.5e5
    #: Isothermal efficiency of the compressor [-].
    compressor_efficiency: float = 0.5
    #: Height window: lowest and highest true rear level while moving [m], and the
    #: tolerance around normal level at standstill (ramp, dock, coupling) [m].
    window_low: float = -0.060
    window_high: float = 0.060
    ramp_tolerance: float = 0.015
    #: Road preview: range [m], number of points, noise std [m], dropout probability.
    preview_range: float = 0.0
    preview_points: int = 0
    preview_noise: float = 0.003
    preview_dropout: float = 0.1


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
        self.ctl = VectorLevelController(n, p.ecu, p.valve, dt)
        self.ecu_period = self.ctl.period
        if nsub % self.ecu_period:
            raise ValueError("control_period must be a whole number of ECU periods")
        if self.ctl.dead < nsub:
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
        self.c_tyre = np.array([sens[f"tyre_force_{c}"].start for c in _CORNERS])
        self.c_seat = sens["acc_seat_driver"].start + 2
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
        self.wk = wk_sos(1.0 / dt)
        self.wk_zi_unit = scipy.signal.sosfilt_zi(self.wk)
        # Compressor work per normal litre of free air raised into the bellows [J/NL].
        self.air_work = (
            p.bellows.p_atm
            * 1e-3
            * np.log(config.reservoir_pressure / p.bellows.p_atm)
            / config.compressor_efficiency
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
        self.ctrl = np.zeros((n, nsub, m.nu))
        self.sd = np.empty((n, nsub, m.nsensordata))
        self.routes: list[Route | None] = [None] * n
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._bounds: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._alloc()

    # -- state ---------------------------------------------------------------------------

    def _alloc(self) -> None:
        n = self.n
        self.step_i = np.zeros(n, dtype=np.int64)  # control steps done
        self.k = np.zeros(n, dtype=np.int64)  # physics steps done
        self.n_steps = np.ones(n, dtype=np.int64)
        self.buf = np.zeros((n, len(SENSORS), self.w_buf))  # ADC samples (mm, bar)
        self.bp = np.zeros((n, len(SENSORS), self.w_buf))  # band-passed samples
        self.zi = np.zeros((self.sos.shape[0], n * len(SENSORS), 2))
        self.wk_zi = np.zeros((self.wk.shape[0], n, 2))
        self.v_hist = np.zeros((n, round(1.0 / self.cfg.control_period) + 1))
        self.since_change = np.zeros(n)
        self.in_contact = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self.v0 = np.zeros(n)  # free-air factor: 2 V0 [m^3] per unit of charge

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
        heights = road_heights(route, np.array([route.x_ctrl[0]]), self.wb)[0]
        row, sd0 = _start_state(route.spec.payload, tuple(float(h) for h in heights))
        self.batch.state[i] = row
        self.batch.warning[i] = 0
        dv = tm.derived
        self.step_i[i], self.k[i], self.n_steps[i] = 0, 0, route.n_steps
        self.ctl.reset(
            i, float(sd0[self.c_level]), target, (dv.charge_rate_raise, dv.charge_rate_lower)
        )
        self.v0[i] = 2.0 * tm.params.bellows.volume
        x0 = self._adc(sd0[None, None, :])[0, :, 0]
        self.buf[i] = x0[:, None]
        self.bp[i] = 0.0
        nsens = len(SENSORS)
        # Band-pass in steady state for the constant initial signal (zero output).
        self.zi[:, i * nsens : (i + 1) * nsens, :] = self.zi_unit[:, None, :] * x0[None, :, None]
        self.wk_zi[:, i, :] = self.wk_zi_unit * float(sd0[self.c_seat])
        v = (route.x_ctrl[1] - route.x_ctrl[0]) / self.cfg.control_period
        self.v_hist[i] = _quantise_speed(v)
        self.since_change[i] = 0.0
        self.in_contact[i] = False
        self.diverged[i] = False

    def _adc(self, sd: np.ndarray) -> np.ndarray:
        """Quantised ECU samples (n, 3, m) [mm, bar] from sensordata rows (n, m, nsd)."""
        level = sd[:, :, self.c_level] * 1e3
        p = bellows_pressure(sd[:, :, self.c_bf], sd[:, :, self.c_be], self.bellows) * 1e-5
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
        self.ctl.target[ids] = target
        # Per-step inputs, in the model's named ctrl columns: road height under each
        # tyre contact (front axle linear in time within the step) and valve charge rate.
        x_a = np.empty(n)
        x_b = np.empty(n)
        for j, i in enumerate(ids):
            r = self.routes[i]
            s = self.step_i[i]
            x_a[j], x_b[j] = r.x_ctrl[s], r.x_ctrl[s + 1]
        frac = np.arange(nsub) / nsub
        xf = x_a[:, None] + (x_b - x_a)[:, None] * frac[None, :]
        ctrl = self.ctrl[:n] if n < self.n else self.ctrl
        road = np.empty((n, nsub, 4))
        for j, i in enumerate(ids):
            road_heights(self.routes[i], xf[j], self.wb, out=road[j])
        ctrl[:, :, self.tyre_ctrl] = road
        vrate = self.ctl.valve_rate(ids, self.k[ids], nsub)
        ctrl[:, :, self.valve_ctrl] = vrate[:, :, None]
        warn0 = self.batch.warning[ids, :, 1].sum(axis=1)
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
        bad = warned | diverged_rows(sd, self.c_ext).any(axis=1)
        self.diverged[ids] |= bad

        # ECU: samples every ecu_period substeps at the state the row describes.
        rows = np.arange(0, nsub, self.ecu_period)
        ecu_x = np.where(bad[:, None], 0.0, sd[:, rows, self.c_level])
        moving = self.v_hist[ids, -1] > self.ctl.ecu.standstill_speed
        self.ctl.sample(ids, ecu_x, self.k[ids][:, None] + rows[None, :], moving)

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

        # Ground truth for the costs.
        dist = x_b - x_a
        v = dist / cfg.control_period
        self.v_hist[ids] = np.concatenate(
            [self.v_hist[ids][:, 1:], _quantise_speed(v)[:, None]], axis=1
        )
        lv = sd[:, :, self.c_level]
        level_true = lv.mean(axis=1)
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
        rebound = self.rebound_rate * np.maximum(ext[:, :, 2:] - self.rebound_limit, 0.0)
        lift = (sd[:, :, self.c_tyre] <= 0.0).sum(axis=(1, 2)) * dt
        # ISO 2631-1 Wk-weighted seat vertical acceleration (gravity is a constant the
        # weighting's high-pass removes; the filter starts in steady state at rest).
        seat = np.ascontiguousarray(sd[:, :, self.c_seat])
        aw, self.wk_zi[:, ids, :] = scipy.signal.sosfilt(
            self.wk, seat, axis=-1, zi=self.wk_zi[:, ids, :]
        )
        moving_now = v > self.ctl.ecu.standstill_speed
        outside = np.where(
            moving_now[:, None],
            (lv < cfg.window_low) | (lv > cfg.window_high),
            np.abs(lv) > cfg.ramp_tolerance,
        )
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

        # One contiguous row per truck: numpy's pairwise sum then adds in the same order
        # whatever the number of trucks, so vector and single envs agree to the bit.
        def rowsum(a: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(a).reshape(n, -1).sum(axis=1)

        ok = ~bad
        return {
            "x": x_front,
            "speed": v,
            "level": level_true,
            "drag_energy": drag_energy,
            "aero_energy_saved": np.where(ok, saved, 0.0),
            "bump_hits": np.where(ok, hits, 0),
            "bump_contact_time": contact.sum(axis=1) * dt,
            # the bump-stop tendon's force sensor also carries the rebound stop (< 0)
            "bump_impulse": np.where(ok, rowsum(np.maximum(bump, 0.0)) * dt, 0.0),
            "rebound_impulse": np.where(ok, rowsum(rebound) * dt, 0.0),
            "lift_off_time": np.where(ok, lift, 0.0),
            "seat_wk_energy": np.where(ok, rowsum(aw**2) * dt, 0.0),
            "window_time": np.where(ok, outside.sum(axis=1) * dt, 0.0),
            "front_bump_contact": front_contact,
            "min_clearance": clearance,
            "near_miss": near & ok,
            "air_used": air,
            "compressor_energy": air * self.air_work,
            "road_class": cls_now,
            "class_ahead": ahead,
            "sim_diverged": bad,
        }

    # -- observations --------------------------------------------------------------------

    def table(self, mode: str) -> tuple[ObsEntry, ...]:
        """The observation entries of ``mode`` (``features`` or ``raw``)."""
        return observation_table(mode, self.w_raw, self.preview_x.size)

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
        buf, bp = self.buf[ids], self.bp[ids]
        if mode == "raw":
            parts = [buf[:, :, -self.w_raw :].reshape(ids.size, -1)]
        else:
            ws, wl = self.w_short, self.w_long
            short, long_ = buf[:, :, -ws:], buf[:, :, -wl:]
            # per sensor, in the order of _sensor_entries()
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
                (k < ctl.busy[ids]).astype(float),
                np.minimum(self.since_change[ids], _SINCE_CAP),
            ],
            axis=-1,
        )
        parts.append(scal)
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
            x = r.x_ctrl[min(self.step_i[i], r.n_steps)] + self.preview_x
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

"""One closed-loop case: road -> MuJoCo truck -> level signal (and CAN) -> estimator -> truth.

:func:`run_case` returns one flat row (a dict of scalars and strings) with the inputs,
the ground truth of the road the rear-left wheel actually drove over, both methods'
estimates, their errors, warnings, timings and provenance. It is a plain function of a
:class:`~truckroad_sim.validation.sweep.Case`, so it runs the same in a local process
pool and on a Dask cluster.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import socket
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.config import from_dict, to_dict
from truckroad_sim.constants import GRAVITY as G
from truckroad_sim.estimator import (
    THESIS_PRIOR,
    LevelSignal,
    Method1Config,
    QuarterCar,
    estimate,
    method2_compensated,
    method2_compensated_varying,
)
from truckroad_sim.provenance import versions
from truckroad_sim.road import classify, generate
from truckroad_sim.road.iso8608 import class_from_gd
from truckroad_sim.scenario import Scenario, SensorScenario
from truckroad_sim.sensors import Broadcast, LowPass, SignalChain, chain_preset, decimate, quantise
from truckroad_sim.validation.metrics import class_metrics
from truckroad_sim.validation.sweep import Case

__all__ = [
    "EstimatorInput",
    "Identification",
    "Observation",
    "calibration_conditions",
    "estimator_input",
    "identified_response",
    "level_chain",
    "matched_quarter_car",
    "observe",
    "run_case",
    "run_group",
    "simulate_case",
    "simulation_key",
    "vehicle_params",
]


def vehicle_params(scenario: Scenario):
    """The :class:`~truckroad_sim.vehicle.params.VehicleParams` of a scenario
    (:meth:`~truckroad_sim.scenario.VehicleScenario.params`)."""
    return scenario.vehicle.params()


def matched_quarter_car(params) -> QuarterCar:
    """The quarter-car of a truck's rear corner: what a perfectly informed estimator uses.

    Static corner load / g, half the rear unsprung mass, the rear wheel rate of the
    bellows at design height, the tyre rate, and the mean of rebound and compression
    damping (the linear damper of the same energy per symmetric cycle).
    """
    from truckroad_sim.vehicle.statics import derive

    dv = derive(params)
    d = params.damper_rear
    return QuarterCar(
        ms=dv.spring_force_rear / G,
        mus=params.masses.unsprung_rear / 2.0,
        ks=dv.wheel_rate_rear,
        kt=params.tyre_rear.stiffness,
        c=0.5 * (d.rebound + d.compression),
    )


#: Calibration classes of the identified response, and its speed factors (never the test's).
IDENTIFY_CLASSES: tuple[str, ...] = ("B", "C", "D")
IDENTIFY_SPEED_FACTORS: tuple[float, ...] = (0.75, 1.25)
#: The calibration coherence for each test coherence: always a different one.
IDENTIFY_COHERENCE = {"bormann": "exponential", "exponential": "bormann", "identical": "bormann"}


@dataclass(frozen=True, eq=False)
class Identification:
    """A road-to-level gain identified from calibration drives, with its spread.

    Attributes
    ----------
    response : TabulatedResponse
        The gain averaged (in dB) over the calibration conditions.
    conditions : tuple of (str, float, str)
        The calibration drives: (class, speed [m/s], coherence model).
    f : ndarray
        Frequencies [Hz] of the table.
    gain_db : ndarray, shape (conditions, f)
        Each condition's gain [dB] (NaN where its road had no content).
    spread_db : ndarray
        Standard deviation of the gain across conditions [dB] per frequency (NaN where
        fewer than two conditions have content).
    """

    response: Any
    conditions: tuple[tuple[str, float, str], ...]
    f: np.ndarray
    gain_db: np.ndarray
    spread_db: np.ndarray

    def band_spread_db(self, f_lo: float, f_hi: float) -> float:
        """Mean spread across calibration conditions over ``f_lo .. f_hi`` [Hz] [dB]."""
        sel = (self.f >= f_lo) & (self.f <= f_hi) & np.isfinite(self.spread_db)
        return float(np.mean(self.spread_db[sel])) if np.any(sel) else math.nan


#: Length of each calibration drive of :func:`identified_response` [m].
IDENTIFY_LENGTH = 3000.0


def calibration_conditions(
    test_classes: tuple[str, ...], test_speed: float, test_coherence: str
) -> tuple[tuple[str, ...], tuple[float, ...], str]:
    """Calibration conditions disjoint from the test's: other classes (of B, C, D; all
    three when the test uses none of them), other speeds (0.75 and 1.25 times the
    test's) and another left/right coherence model."""
    classes = tuple(c for c in IDENTIFY_CLASSES if c not in test_classes) or IDENTIFY_CLASSES
    speeds = tuple(round(k * test_speed, 3) for k in IDENTIFY_SPEED_FACTORS)
    return classes, speeds, IDENTIFY_COHERENCE.get(test_coherence, "bormann")


@functools.lru_cache(maxsize=16)
def identified_response(
    vehicle_json: str,
    speeds: tuple[float, ...],
    classes: tuple[str, ...] = ("C",),
    coherence: str = "bormann",
    length: float = IDENTIFY_LENGTH,
    seed: int = 8608,
) -> Identification:
    """Road-to-level gain of a truck identified from independent calibration drives (cached).

    The truck drives ``length`` metres of each class in ``classes`` at each speed in
    ``speeds``, on roads of their own seeds (``seed`` + condition index) with the given
    left/right ``coherence`` model. Per drive ``|G(f)| = sqrt(S_yy / S_uu)`` from Welch
    PSDs of the rear-left level and the road under the rear-left wheel, smoothed over
    1/12 octave, where the road has content (its band at that speed). The table is the
    mean in dB over the drives that cover each frequency; the spread across them says
    how much the gain depends on the calibration condition (pitch through the
    wheelbase delay depends on the speed, roll on the coherence).
    """
    from scipy import signal

    from truckroad_sim.estimator import TabulatedResponse
    from truckroad_sim.road import Coherence, RoadSpec
    from truckroad_sim.scenario import VehicleScenario
    from truckroad_sim.sim import simulate

    vs = from_dict(VehicleScenario, json.loads(vehicle_json))
    params = vehicle_params(Scenario("identify", RoadSpec.iso("C", 100.0), vehicle=vs))
    grid = np.geomspace(0.1, 50.0, 240)
    gains, conditions = [], []
    for i, (cls, v) in enumerate((c, v) for c in classes for v in speeds):
        spec = RoadSpec.iso(cls, length, coherence=Coherence(model=coherence))
        road = generate(spec, seed + i)
        drive = simulate(road, v, params, case="identification")
        fs = 1.0 / drive.dt
        nper = round(20.0 * fs)
        f, suu = signal.welch(drive.road[:, 2], fs=fs, nperseg=nper)
        _, syy = signal.welch(drive.level, fs=fs, nperseg=nper)
        keep = (f > 2 * spec.n_min * v) & (f < 0.5 * spec.n_max * v) & (f < 0.4 * fs)
        f, ratio = f[keep], syy[keep] / suu[keep]
        # 1/12-octave smoothing in log frequency: the ratio of two noisy PSDs
        # (logf is sorted: each +/- 1/24 octave window is a slice, summed by cumsum)
        logf = np.log2(f)
        lo = np.searchsorted(logf, logf - 1 / 24, side="left")
        hi = np.searchsorted(logf, logf + 1 / 24, side="right")
        c = np.concatenate([[0.0], np.cumsum(ratio)])
        smooth = (c[hi] - c[lo]) / (hi - lo)
        g_db = 10 * np.log10(smooth)
        inside = (grid >= f[0]) & (grid <= f[-1])
        gains.append(np.where(inside, np.interp(np.log(grid), np.log(f), g_db), np.nan))
        conditions.append((cls, float(v), coherence))
    gain_db = np.array(gains)
    have = np.isfinite(gain_db)
    covered = have.any(axis=0)
    with np.errstate(invalid="ignore"):
        mean_db = np.nanmean(np.where(have[:, covered], gain_db[:, covered], np.nan), axis=0)
    spread = np.full(grid.size, np.nan)
    two = have.sum(axis=0) >= 2
    spread[two] = np.nanstd(gain_db[:, two], axis=0, ddof=1)
    table = TabulatedResponse(
        grid[covered],
        10 ** (mean_db / 20),
        np.zeros(int(covered.sum())),
        source=(
            f"identified: {vs.preset}, {len(conditions)} calibration drives of {length:g} m "
            f"(classes {','.join(classes)}, {', '.join(f'{v:g}' for v in speeds)} m/s, "
            f"{coherence} coherence)"
        ),
    )
    return Identification(table, tuple(conditions), grid, gain_db, spread)


def level_chain(sensors: SensorScenario) -> SignalChain:
    """The ECU chain of a sensor scenario (preset plus overrides)."""
    name = "analog" if sensors.level_chain == "decimated" else sensors.level_chain
    chain = chain_preset(name)
    changes: dict[str, Any] = {}
    if sensors.resolution is not None and sensors.level_chain != "decimated":
        changes["resolution"] = sensors.resolution
    if sensors.noise_std is not None:
        changes["noise_std"] = sensors.noise_std
    if sensors.broadcast_period is not None:
        # only the period changes: a polled preset stays polled (on_request), as do its
        # latency, jitter and drops
        changes["broadcast"] = (
            Broadcast(sensors.broadcast_period)
            if chain.broadcast is None
            else dataclasses.replace(chain.broadcast, period=sensors.broadcast_period)
        )
    if sensors.ecu_cutoff is not None:
        changes["ecu_filter"] = (
            None if sensors.ecu_cutoff == 0 else LowPass(sensors.ecu_order, sensors.ecu_cutoff)
        )
    return chain.with_(**changes) if changes else chain


#: CCVS1 wheel-based vehicle speed: broadcast period [s] and resolution [m/s] (1/256 km/h).
CCVS1_PERIOD = 0.1
CCVS1_SPEED_STEP = 1.0 / 256.0 / 3.6
#: VW axle weight: broadcast period [s], resolution [kg], on-board weighing window [s].
VW_PERIOD = 1.0
VW_LOAD_STEP = 0.5
VW_WINDOW = 5.0


@dataclass(frozen=True, eq=False)
class Observation:
    """What leaves the truck: the level signal and what the bus says about speed and load.

    Attributes
    ----------
    t, level : ndarray
        Level sample times [s] (uniform at ``fs``) and level [m].
    fs : float
        Level sample rate [Hz].
    speed_t, speed : ndarray
        CCVS1 wheel-based speed samples: times [s], speed [m/s] (quantised, with the
        rolling-radius error).
    load_t, load : ndarray
        VW rear axle weight samples: times [s], load [kg] (whole axle, quantised, with
        the weighing error).
    resolution : float or None
        Amplitude step of the level chain [m].
    cutoff : float or None
        The chain's ECU low-pass cut-off [Hz] (declared to the estimator only when the
        scenario says so).
    chain : str
        Name of the level chain.
    """

    t: np.ndarray
    level: np.ndarray
    fs: float
    speed_t: np.ndarray
    speed: np.ndarray
    load_t: np.ndarray
    load: np.ndarray
    resolution: float | None
    cutoff: float | None
    chain: str


def _quantise_to(x: np.ndarray, step: float) -> np.ndarray:
    return np.round(np.asarray(x, dtype=float) / step) * step


def _bus_samples(t: np.ndarray, x: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    ts = t[0] + period * np.arange(math.floor((t[-1] - t[0]) / period) + 1)
    return ts, np.interp(ts, t, x)


def observe(scenario: Scenario, drive, rng: np.random.Generator, tmp: Path) -> Observation:
    """The sensor and bus stage: everything the estimator may read, from a drive.

    The sensors read the simulation (that is what sensors do): the level chain the
    rear-left level, CCVS1 the true speed through a rolling-radius error, VW a trailing
    mean of the rear tyre forces (on-board weighing) through a weighing error. With
    ``sensors.can_log`` the three go through a J1939 BLF log and are decoded from it.
    """
    s = scenario.sensors
    chain = level_chain(s)
    resolution = (
        s.resolution
        if s.resolution
        else (1e-4 if s.level_chain == "decimated" else chain.resolution)
    )
    cutoff = chain.ecu_filter.cutoff if chain.ecu_filter else None
    kv, kl = 1.0 + s.speed_radius_error, 1.0 + s.load_error

    def observation(t, y, fs, vt, v, lt, load) -> Observation:
        # the speed and weighing errors sit in the ECU before the bus: quantise after them
        return Observation(
            t,
            y,
            fs,
            vt,
            _quantise_to(v * kv, CCVS1_SPEED_STEP),
            lt,
            _quantise_to(load * kl, VW_LOAD_STEP),
            resolution or None,
            cutoff,
            s.level_chain,
        )

    if s.can_log:
        from truckroad_sim.can import decode, encode, read_log, write_log
        from truckroad_sim.sensors import bus_signals_from_drive

        bus = bus_signals_from_drive(drive, rng, chain, "spec")
        frames = encode(bus, rng)
        log = decode(read_log(write_log(frames, tmp / "case.blf")))
        sig = LevelSignal.from_mapping(
            {
                "level": log.series("ASC3.RelativeLevelRearAxleLeft"),
                "speed": log.series("CCVS1.WheelBasedVehicleSpeed"),
            },
            time=None,
            fs=chain.output_rate,
        )
        t = frames.t[0] + np.arange(sig.n) / sig.fs
        vt, v = log.series("CCVS1.WheelBasedVehicleSpeed")
        lt, load = log.series("VW.AxleWeight")
        return observation(t, np.asarray(sig.level), sig.fs, vt, v, lt, load)
    out = chain.apply(drive.t, drive.level, rng, drive.speed)
    t, y = out.uniform()
    fs = out.fs
    if s.level_chain == "decimated":
        y = quantise(decimate(y, fs, s.decimate_to), s.resolution if s.resolution else 1e-4)
        t = t[0] + np.arange(y.size) / s.decimate_to
        fs = s.decimate_to
    dt = float(drive.t[1] - drive.t[0])
    vt, v = _bus_samples(drive.t, drive.speed, CCVS1_PERIOD)
    rear = np.asarray(drive.tyre_force, dtype=float)[:, 2:].sum(axis=1) / G
    n = max(1, round(VW_WINDOW / dt))
    c = np.concatenate([[0.0], np.cumsum(rear)])
    k = np.arange(rear.size)
    lo = np.maximum(0, k - n + 1)
    lt, load = _bus_samples(drive.t, (c[k + 1] - c[lo]) / (k + 1 - lo), VW_PERIOD)
    return observation(t, y, fs, vt, v, lt, load)


@dataclass(frozen=True, eq=False)
class EstimatorInput:
    """What the estimator was given for one case, and which level samples it analysed.

    Attributes
    ----------
    signal : LevelSignal
        The analysed record (speed on the level grid, declarations, axle load).
    model : FrequencyResponse
        The suspension model the estimator uses.
    selected : ndarray of bool
        Which samples of the observation's level grid were analysed.
    information : str
        ``"bus"`` or ``"oracle"``.
    description : str
        Where the speed, load and model came from (recorded in the row).
    """

    signal: LevelSignal
    model: Any
    selected: np.ndarray
    information: str
    description: str
    model_spread_db: float = math.nan


def estimator_input(
    scenario: Scenario, obs: Observation, seed: int, truth: tuple[Any, Any] | None = None
) -> EstimatorInput:
    """The estimator stage's input: from the observation only (bus mode) or with the truth.

    Parameters
    ----------
    scenario : Scenario
        The case's scenario (its ``estimator`` table decides).
    obs : Observation
        The sensor and bus stage's output.
    seed : int
        The case seed (the prior draw uses its own stream).
    truth : (Drive, VehicleParams), optional
        The simulator's truth; read only when ``estimator.information == "oracle"``.

    Raises
    ------
    ValueError
        When the analysed distance exceeds the record, or the oracle is asked for
        without the truth.
    """
    e = scenario.estimator
    t = obs.t
    if e.information == "oracle":
        if truth is None:
            raise ValueError("estimator.information = 'oracle' needs the simulator's truth")
        drive, params = truth
        v = np.interp(t, drive.t, drive.speed)
        x_rear = np.interp(t, drive.t, drive.x) - params.geometry.wheelbase
        dist = x_rear - x_rear[0]
        how = "oracle: true speed at full rate, true positions"
    else:
        v = np.interp(t, obs.speed_t, obs.speed)
        # distance integrated from the bus speed (trapezoid on the level grid)
        dist = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
        how = (
            f"bus: CCVS1 speed ({CCVS1_PERIOD:g} s, 1/256 km/h), VW load ({VW_PERIOD:g} s, "
            f"{VW_LOAD_STEP:g} kg), distance from CCVS1"
        )
    stop = e.skip + e.distance if e.distance is not None else dist[-1]
    if e.distance is not None and dist[-1] < stop - 1.0:
        raise ValueError(
            f"estimator distance {e.distance:g} m exceeds the drive ({dist[-1] - e.skip:.0f} m "
            f"after skipping {e.skip:g} m); lengthen the road"
        )
    sel = (dist >= e.skip) & (dist <= stop)
    if np.count_nonzero(sel) < 8:
        raise ValueError(
            f"the analysed window ({e.skip:g} m skipped, record {dist[-1]:.4g} m) holds "
            f"{np.count_nonzero(sel)} level samples; the estimator needs at least 8"
        )
    t0, t1 = float(t[sel][0]), float(t[sel][-1])
    inside = (obs.load_t >= t0 - VW_PERIOD) & (obs.load_t <= t1 + VW_PERIOD)
    load = float(np.mean(obs.load[inside])) if np.any(inside) else None
    model: Any
    spread = math.nan
    if e.model == "identified":
        # calibrated on other classes, speeds and coherence than this case's (no leakage)
        classes, speeds, coh = calibration_conditions(
            tuple(sorted({seg.iso_class or "" for seg in scenario.road.segments})),
            round(float(np.mean(v[sel])), 1),
            scenario.road.coherence.model,
        )
        ident = identified_response(
            json.dumps(to_dict(scenario.vehicle), sort_keys=True), speeds, classes, coh
        )
        model = ident.response
        vm = float(np.mean(v[sel]))
        spread = ident.band_spread_db(0.02 * vm, 0.16 * vm)
        how += f"; model: {ident.response.source}, spread {spread:.2f} dB over the fit band"
    elif e.model == "corner":
        if truth is None:
            raise ValueError("estimator.model = 'corner' needs the simulator's truth")
        model = matched_quarter_car(truth[1])
        how += "; model: the simulator's true rear corner (reads the truth)"
    elif e.model == "prior":
        prior = THESIS_PRIOR.draw(np.random.default_rng([seed, 2]), e.prior_error)
        model = prior.model(load)
        how += f"; model: {prior.source} with Ms from the VW load {load:.1f} kg"
    else:
        model = QuarterCar()
    errors = {
        k: getattr(e, k) for k in ("ms_error", "mus_error", "ks_error", "kt_error", "c_error")
    }
    if isinstance(model, QuarterCar):
        model = model.with_(
            **{
                k.removesuffix("_error"): getattr(model, k.removesuffix("_error")) * (1 + x)
                for k, x in errors.items()
            }
        )
    elif any(errors.values()):
        raise ValueError(
            "parameter errors need a parametric model (prior, corner or thesis_table), not an "
            "identified response"
        )
    signal = LevelSignal(
        obs.level[sel],
        obs.fs,
        v[sel] * (1 + e.speed_error),
        axle_load=load,
        ecu_cutoff=obs.cutoff if e.declare_chain else None,
        resolution=obs.resolution if e.declare_chain else None,
        source=f"{obs.chain} chain",
    )
    return EstimatorInput(signal, model, sel, e.information, how, spread)


def _num(x: Any) -> float:
    return float(x) if x is not None and np.isfinite(x) else math.nan


def simulation_key(case: Case) -> str:
    """What determines a case's drive: road, vehicle, driving and seed (not the sensor
    chain or the estimator), as canonical JSON. Cases with equal keys share one drive."""
    sc = case.scenario
    return json.dumps(
        [to_dict(sc.road), to_dict(sc.vehicle), to_dict(sc.drive), case.seed], sort_keys=True
    )


def simulate_case(case: Case) -> tuple[Any, Any, Any, float, float]:
    """Generate the case's road and drive the truck over it.

    Returns
    -------
    road, params, drive, t_road, t_sim
        The RoadProfile, VehicleParams, Drive and the two timings [s].
    """
    from truckroad_sim.sim import simulate

    sc = case.scenario
    t0 = time.perf_counter()
    road = generate(sc.road, case.seed)
    t_road = time.perf_counter() - t0
    params = vehicle_params(sc)
    d = sc.drive
    speed: Any = (
        d.speed
        if not d.speed_profile
        else (np.array([p[0] for p in d.speed_profile]), np.array([p[1] for p in d.speed_profile]))
    )
    t1 = time.perf_counter()
    drive = simulate(
        road,
        speed,
        params,
        duration=d.duration,
        level=d.level,
        charge_scale=sc.vehicle.charge_scale,
        integrator=d.integrator,
        timestep=sc.timestep,
        record_every=d.record_every,
        case=f"{case.sweep}/{case.case_id}",
        seed=case.seed,
    )
    return road, params, drive, t_road, time.perf_counter() - t1


def run_case(case: Case, simulated: tuple | None = None) -> dict[str, Any]:
    """Run one case end to end and return its result row.

    Parameters
    ----------
    case : Case
        The case.
    simulated : tuple, optional
        The output of :func:`simulate_case` for a case with the same
        :func:`simulation_key` (reused instead of simulating again).

    Returns
    -------
    dict
        The row's keys: ``case_id``, ``sweep``, ``index``, ``seed_index``, ``seed``,
        ``overrides`` (JSON), input columns (``speed``, ``preset``, ``level_chain``,
        ``fs``, ``resolution``, ``ecu_cutoff``, ``distance``, ...), truth
        (``true_class``, ``true_gd_n0``: ISO procedure on the driven part of the left
        track; ``true_gd_n0_band``: the estimator's own bands on the same road), Method 1
        (``m1_class``, ``m1_gd_n0``, ``m1_error_db``, ``m1_waviness``, ``m1_rms``,
        ``m1_rms_class``, ``m1_valid``, ``m1_errors``, ``m1_warnings``,
        ``m1_band_error_db``), Method 2 (``m2_rms``, ``m2c_gd_n0``, ``m2c_class``),
        timings [s] (``t_sim`` is 0 for a reused drive) and provenance.
    """
    sc = case.scenario
    t0 = time.perf_counter()
    if simulated is None:
        road, params, drive, t_road, t_sim = simulate_case(case)
    else:
        road, params, drive = simulated[:3]
        t_road = t_sim = 0.0

    t2 = time.perf_counter()
    rng = np.random.default_rng([case.seed, 1])
    with tempfile.TemporaryDirectory() as tmp:
        obs = observe(sc, drive, rng, Path(tmp))
    e = sc.estimator
    try:
        inp = estimator_input(sc, obs, case.seed, (drive, params))
    except ValueError as exc:
        raise ValueError(f"case {case.case_id}: {exc}") from None
    signal, model = inp.signal, inp.model
    fs = obs.fs
    resolution = obs.resolution
    declared_cutoff = obs.cutoff
    # the analysed window on the road: truth, for the truth columns only
    x_rear = np.interp(obs.t[inp.selected], drive.t, drive.x) - params.geometry.wheelbase
    start, stop = float(x_rear[0]), float(x_rear[-1])
    # the data sheet's travel to the stops feeds the non-linearity guard
    travel = THESIS_PRIOR.travel
    cfg = (Method1Config.iso if e.procedure == "iso" else Method1Config.thesis)(travel=travel)
    est = estimate(signal, model, cfg, smooth=e.smooth, band=e.method2_band)
    try:
        vs = np.asarray(signal.speed)
        if (np.max(vs) - np.min(vs)) / signal.mean_speed > cfg.max_speed_variation:
            comp = method2_compensated_varying(signal.level, fs, vs, model, cfg.fit_range)
        else:
            comp = method2_compensated(signal.level, fs, vs, model, cfg.fit_range)
        m2c_gd, m2c_class = comp.gd_n0, comp.iso_class
    except ValueError:
        m2c_gd, m2c_class = math.nan, ""
    t_est = time.perf_counter() - t2

    # Ground truth: the left track the rear-left wheel drove over in the analysed window.
    part = road.slice(start, stop)
    truth_iso = classify(part, track="left")
    truth_band = classify(
        part,
        track="left",
        fit_range=cfg.fit_range,
        fit_bands="third" if cfg.fit_bands == "third" else "octave",
    )
    r1 = est.method1
    m1_gd = r1.gd_n0 if r1 is not None else math.nan
    band_err = {}
    if r1 is not None:
        truth_third = dict(
            zip(
                np.round(truth_iso.third_octave.centres, 6), truth_iso.third_octave.psd, strict=True
            )
        )
        for c, g in zip(np.round(r1.third_octave.centres, 6), r1.third_octave.psd, strict=True):
            ref = truth_third.get(c)
            if ref is not None and np.isfinite(g) and g > 0 and np.isfinite(ref) and ref > 0:
                band_err[f"{c:.6g}"] = round(10 * math.log10(g / ref), 4)
    err_db = (
        10 * math.log10(m1_gd / truth_band.gd_n0) if np.isfinite(m1_gd) and m1_gd > 0 else math.nan
    )
    health = drive.health()
    row: dict[str, Any] = {
        **case.columns(),
        "scenario": sc.name,
        "speed": float(np.mean(drive.speed)),
        "preset": sc.vehicle.preset,
        "level_chain": sc.sensors.level_chain,
        "fs": float(fs),
        "resolution": float(resolution or 0.0),
        "ecu_cutoff": float(declared_cutoff or 0.0),
        "can_log": sc.sensors.can_log,
        "distance": float(stop - start),
        "procedure": e.procedure,
        "model": e.model,
        "information": inp.information,
        "reads_truth": inp.information == "oracle" or e.model == "corner",
        "model_spread_db": inp.model_spread_db,
        "information_detail": inp.description,
        "bus_axle_load": _num(signal.axle_load),
        "model_errors": json.dumps(
            {
                k: getattr(e, k)
                for k in (
                    "ms_error",
                    "mus_error",
                    "ks_error",
                    "kt_error",
                    "c_error",
                    "speed_error",
                    "prior_error",
                )
                if getattr(e, k)
            }
        ),
        "requested_class": ",".join(
            sorted({s.iso_class or class_from_gd(s.spectrum.gd_n0).name for s in sc.road.segments})
        ),
        "true_class": truth_iso.iso_class,
        "true_gd_n0": truth_iso.gd_n0,
        "true_gd_n0_band": truth_band.gd_n0,
        "true_class_band": truth_band.iso_class,
        "m1_class": (r1.iso_class or "") if r1 is not None else "",
        "m1_gd_n0": _num(m1_gd),
        "m1_error_db": err_db,
        "m1_waviness": _num(r1.free_fit.waviness) if r1 is not None and r1.free_fit else math.nan,
        "m1_rms": _num(r1.rms) if r1 is not None else math.nan,
        "m1_rms_class": (r1.rms_class or "") if r1 is not None else "",
        "m1_valid": bool(r1 is not None and r1.valid),
        "m1_errors": " | ".join(r1.errors) if r1 is not None else est.method1_error,
        "m1_warnings": " | ".join(r1.warnings) if r1 is not None else "",
        "m1_band_error_db": json.dumps(band_err),
        "m2_rms": float(est.method2.rms),
        "m2c_gd_n0": _num(m2c_gd),
        "m2c_class": m2c_class,
        "m2c_error_db": (
            10 * math.log10(m2c_gd / truth_band.gd_n0)
            if np.isfinite(m2c_gd) and m2c_gd > 0
            else math.nan
        ),
        "max_bumpstop_force": float(np.max(drive.bumpstop_force[:, 2:])),
        "lift_off_share": float(np.mean(drive.lift_off[:, 2:])),
        # Absurd drives (mostly airborne, bump stops crushed) are flagged, not "OK".
        "drive_ok": health.ok,
        "drive_flags": " | ".join(health.flags),
        "sim_seconds": float(drive.t[-1] - drive.t[0]),
        "sim_km": float((drive.x[-1] - drive.x[0]) / 1000.0),
        "drive_reused": simulated is not None,
        "t_road": t_road,
        "t_sim": t_sim,
        "t_estimate": t_est,
        "t_total": time.perf_counter() - t0,
        "host": socket.gethostname(),
        "versions": json.dumps(versions(), sort_keys=True),
        "scenario_json": json.dumps(to_dict(sc), sort_keys=True),
    }
    # The error against the requested class's mean Gd(n0) (the target spectrum) includes
    # the driven road's own deviation from its class, which the distance claim T3 is about.
    targets = {s.spectrum.gd_n0 for s in sc.road.segments}
    row["class_gd_n0"] = targets.pop() if len(targets) == 1 else math.nan
    row["m1_error_class_db"] = (
        10 * math.log10(m1_gd / row["class_gd_n0"])
        if np.isfinite(m1_gd) and m1_gd > 0 and np.isfinite(row["class_gd_n0"])
        else math.nan
    )
    row.update(class_metrics(row))
    return row


def run_group(cases: list[Case]) -> list[dict[str, Any]]:
    """Run cases that share one :func:`simulation_key`: one drive, several evaluations."""
    simulated = simulate_case(cases[0])
    rows = []
    for i, case in enumerate(cases):
        row = run_case(case, simulated)
        if i == 0:  # the drive is this case's own; later cases reuse it
            row["t_road"], row["t_sim"] = simulated[3], simulated[4]
            row["drive_reused"] = False
            row["t_total"] += simulated[3] + simulated[4]
        rows.append(row)
    return rows

"""One closed-loop case: road -> MuJoCo truck -> level signal (and CAN) -> estimator -> truth.

:func:`run_case` returns one flat row (a dict of scalars and strings) with the inputs,
the ground truth of the road the rear-left wheel actually drove over, both methods'
estimates, their errors, warnings, timings and provenance. It is a plain function of a
:class:`~truckroad_sim.validation.sweep.Case`, so it runs the same in a local process
pool and on a Dask cluster.
"""

from __future__ import annotations

import functools
import json
import math
import socket
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.config import from_dict, to_dict
from truckroad_sim.constants import GRAVITY as G
from truckroad_sim.estimator import (
    LevelSignal,
    Method1Config,
    QuarterCar,
    estimate,
    method2_compensated,
)
from truckroad_sim.provenance import versions
from truckroad_sim.road import classify, generate
from truckroad_sim.road.iso8608 import class_from_gd
from truckroad_sim.scenario import Scenario, SensorScenario
from truckroad_sim.sensors import Broadcast, LowPass, SignalChain, chain_preset, decimate, quantise
from truckroad_sim.validation.sweep import Case

__all__ = [
    "identified_response",
    "level_chain",
    "matched_quarter_car",
    "run_case",
    "run_group",
    "simulate_case",
    "simulation_key",
    "vehicle_params",
]


def vehicle_params(scenario: Scenario):
    """The :class:`~truckroad_sim.vehicle.params.VehicleParams` of a scenario."""
    from truckroad_sim.vehicle.params import Damper, preset

    v = scenario.vehicle
    p = preset(v.preset)
    if v.damper_rear_rebound is not None or v.damper_rear_compression is not None:
        d = p.damper_rear
        p = p.with_(
            damper_rear=Damper(
                rebound=v.damper_rear_rebound or d.rebound,
                compression=v.damper_rear_compression or d.compression,
                knee_velocity=d.knee_velocity,
                knee_slope_ratio=d.knee_slope_ratio,
            )
        )
    return p


def matched_quarter_car(params) -> QuarterCar:
    """The quarter-car of a truck's rear corner: what a perfectly informed estimator uses.

    Static corner load / g, half the rear unsprung mass, the rear wheel rate of the
    bellows at design height, the tyre rate, and the mean of rebound and compression
    damping (the linear damper of the same energy per symmetric cycle).
    """
    from truckroad_sim.vehicle.model import derive

    dv = derive(params)
    d = params.damper_rear
    return QuarterCar(
        ms=dv.spring_force_rear / G,
        mus=params.masses.unsprung_rear / 2.0,
        ks=dv.wheel_rate_rear,
        kt=params.tyre_rear.stiffness,
        c=0.5 * (d.rebound + d.compression),
    )


@functools.lru_cache(maxsize=16)
def identified_response(vehicle_json: str, speed: float, length: float = 5000.0):
    """Road-to-level gain of a truck identified from an independent drive (cached).

    The truck drives a 5 km class C road of its own seed (8608) at ``speed``;
    ``|G(f)| = sqrt(S_yy / S_uu)`` from Welch PSDs of the rear-left level and the road
    under the rear-left wheel, smoothed over 1/12 octave. That is the gain Method 1
    needs, with whatever pitch and roll coupling, damper asymmetry and track coherence
    the truck and the road have, and no road of the case itself.
    """
    from scipy import signal

    from truckroad_sim.road import RoadSpec
    from truckroad_sim.scenario import VehicleScenario
    from truckroad_sim.sim import simulate

    vs = from_dict(VehicleScenario, json.loads(vehicle_json))
    params = vehicle_params(Scenario("identify", RoadSpec.iso("C", 100.0), vehicle=vs))
    road = generate(RoadSpec.iso("C", length), 8608)
    drive = simulate(road, speed, params, case="identification")
    fs = 1.0 / drive.dt
    nper = round(20.0 * fs)
    f, suu = signal.welch(drive.road[:, 2], fs=fs, nperseg=nper)
    _, syy = signal.welch(drive.level, fs=fs, nperseg=nper)
    spec = road.spec
    # only where the identification road has content (its band, at this speed)
    keep = (f > 2 * spec.n_min * speed) & (f < 0.5 * spec.n_max * speed) & (f < 0.4 * fs)
    f, ratio = f[keep], syy[keep] / suu[keep]
    # 1/12-octave smoothing in log frequency: the ratio of two noisy PSDs
    logf = np.log2(f)
    smooth = np.array([np.mean(ratio[np.abs(logf - lf) <= 1 / 24]) for lf in logf])
    from truckroad_sim.estimator import TabulatedResponse

    return TabulatedResponse(
        f,
        np.sqrt(smooth),
        np.zeros(f.size),
        source=f"identified: {vs.preset} at {speed:g} m/s, 5 km class C",
    )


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
        changes["broadcast"] = Broadcast(sensors.broadcast_period)
    if sensors.ecu_cutoff is not None:
        changes["ecu_filter"] = (
            None if sensors.ecu_cutoff == 0 else LowPass(sensors.ecu_order, sensors.ecu_cutoff)
        )
    return chain.with_(**changes) if changes else chain


def _signal(scenario: Scenario, drive, rng: np.random.Generator, tmp: Path):
    """The level signal as the estimator receives it: (t [s], level [m], speed [m/s], fs [Hz])."""
    s = scenario.sensors
    chain = level_chain(s)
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
        return t, np.asarray(sig.level), np.asarray(sig.speed), sig.fs
    out = chain.apply(drive.t, drive.level, rng, drive.speed)
    t, y = out.uniform()
    fs = out.fs
    if s.level_chain == "decimated":
        y = quantise(decimate(y, fs, s.decimate_to), s.resolution if s.resolution else 1e-4)
        t = t[0] + np.arange(y.size) / s.decimate_to
        fs = s.decimate_to
    speed = np.interp(t, drive.t, drive.speed)
    return t, y, speed, fs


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
        timestep=d.timestep,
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
        t_sig, y, v, fs = _signal(sc, drive, rng, Path(tmp))

    e = sc.estimator
    wb = params.geometry.wheelbase
    x_front = np.interp(t_sig, drive.t, drive.x)
    x_rear = x_front - wb
    start = x_rear[0] + e.skip
    stop = start + e.distance if e.distance is not None else x_rear[-1]
    sel = (x_rear >= start) & (x_rear <= stop)
    if e.distance is not None and x_rear[-1] < stop - 1.0:
        raise ValueError(
            f"case {case.case_id}: estimator distance {e.distance:g} m exceeds the drive "
            f"({x_rear[-1] - x_rear[0] - e.skip:.0f} m after skipping {e.skip:g} m); lengthen "
            "the road"
        )
    chain = level_chain(sc.sensors)
    if e.model == "identified":
        model = identified_response(
            json.dumps(to_dict(sc.vehicle), sort_keys=True), round(float(np.mean(drive.speed)), 3)
        )
    else:
        model = matched_quarter_car(params) if e.model == "corner" else QuarterCar()
    errors = {
        k: getattr(e, k) for k in ("ms_error", "mus_error", "ks_error", "kt_error", "c_error")
    }
    if isinstance(model, QuarterCar):
        model = model.with_(
            **{
                k.removesuffix("_error"): getattr(model, k.removesuffix("_error")) * (1 + v)
                for k, v in errors.items()
            }
        )
    elif any(errors.values()):
        raise ValueError(
            f"case {case.case_id}: parameter errors need a parametric model (corner or "
            "thesis_table), not an identified response"
        )
    resolution = (
        sc.sensors.resolution
        if sc.sensors.resolution
        else (1e-4 if sc.sensors.level_chain == "decimated" else chain.resolution)
    )
    declared_cutoff = chain.ecu_filter.cutoff if chain.ecu_filter else None
    signal = LevelSignal(
        y[sel],
        fs,
        v[sel] * (1 + e.speed_error),
        ecu_cutoff=declared_cutoff if e.declare_chain else None,
        resolution=(resolution or None) if e.declare_chain else None,
        source=f"{sc.sensors.level_chain} chain",
    )
    cfg = Method1Config.iso() if e.procedure == "iso" else Method1Config.thesis()
    est = estimate(signal, model, cfg, smooth=e.smooth, band=e.method2_band)
    try:
        comp = method2_compensated(signal.level, fs, signal.speed, model, cfg.fit_range)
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
    row: dict[str, Any] = {
        "case_id": case.case_id,
        "sweep": case.sweep,
        "index": case.index,
        "seed_index": case.seed_index,
        "seed": case.seed,
        "overrides": json.dumps(case.overrides, sort_keys=True),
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
        "model_errors": json.dumps(
            {
                k: getattr(e, k)
                for k in ("ms_error", "mus_error", "ks_error", "kt_error", "c_error", "speed_error")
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
        "max_bumpstop_force": float(np.max(drive.bumpstop_force[:, 2:])),
        "lift_off_share": float(np.mean(drive.lift_off[:, 2:])),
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

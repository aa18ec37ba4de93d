"""``truckroad run SCENARIO``: one scenario through the whole chain.

1. road: generate the route, classify it as a whole and segment by segment, write the
   profile (NPZ, OpenCRG), its PSD and profile plots;
2. truck: drive it in MuJoCo, write the Drive and its signal plots;
3. ECU and bus: the scenario's level chain, J1939 frames in a BLF log, ground truth in
   the sidecar;
4. estimate: decode the log as from a real truck and run Method 1 and Method 2 on it,
   along the road (500 m windows every 250 m) and over the whole drive, against the
   true class of every segment; plots and ``run_summary.json``.

Each window is reported as valid or refused, with the estimator's reason (for example the
lift-off guard on a rough stretch). The windows overlap by half, so neighbours share
data and are not independent trials: the along-road accuracy is counted only over the
valid windows of one non-overlapping set (every second window, starting at the first).

``--road-only`` stops after step 1.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from truckroad_sim.cli import seed_arg
from truckroad_sim.io import atomic_write_json

__all__ = [
    "along_road_accuracy",
    "rear_axle_position",
    "register",
    "run_closed_loop",
    "run_road_stage",
]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``run`` command."""
    p = sub.add_parser(
        "run",
        help="run the main job on a scenario (bundled name or file)",
        description="Run a scenario end to end and write its outputs.",
    )
    p.add_argument("scenario", help="scenario file or bundled name (see 'truckroad scenarios')")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("out"),
        help="output folder (default ./out); results go to OUTPUT/<scenario name>/",
    )
    p.add_argument("--seed", type=seed_arg, help="override the scenario's seed")
    p.add_argument("--road-only", action="store_true", help="only generate and classify the road")
    p.set_defaults(func=_run)
    ls = sub.add_parser(
        "scenarios",
        help="list the bundled scenarios",
        description="List the bundled scenarios with their descriptions.",
    )
    ls.set_defaults(func=_list)


def _list(args: argparse.Namespace) -> int:
    from truckroad_sim.resources import list_scenarios
    from truckroad_sim.scenario import load_scenario

    for name in list_scenarios():
        print(f"{name:24s} {load_scenario(name).description}")
    return 0


#: Method 1 windows of the estimate stage along the road [m]: every STEP, WINDOW long.
ALONG_STEP, ALONG_WINDOW = 250.0, 500.0
#: Distance driven beyond one window, for the bus's start-up (first frames) [m].
RUN_MARGIN = 10.0


def _run(args: argparse.Namespace) -> int:
    from truckroad_sim.io import ensure_output_dir
    from truckroad_sim.scenario import check_road_length, load_scenario

    sc = load_scenario(args.scenario)
    out = args.output / sc.name
    seed = sc.seed if args.seed is None else args.seed
    if not args.road_only:
        check_road_length(
            sc,
            ALONG_WINDOW + RUN_MARGIN,
            f"truckroad run's estimate stage ({ALONG_WINDOW:g} m windows along the road; "
            "--road-only needs no minimum)",
        )
    ensure_output_dir(out)
    run_road_stage(sc, out, seed)
    if not args.road_only:
        summary = run_closed_loop(sc, out, seed)
        if not summary["drive_health"]["ok"]:
            return 1
    return 0


def run_closed_loop(scenario, out: Path, seed: int) -> dict:
    """Steps 2-4 of the module docstring; returns the summary written to ``run_summary.json``.

    The drive regenerates the same road (same spec and seed) as the road stage.
    """
    import numpy as np

    from truckroad_sim.can import decode, encode, read_log
    from truckroad_sim.can.truth import export_log
    from truckroad_sim.cli.drive import run_drive_stage
    from truckroad_sim.estimator import LevelSignal, Method1Config, estimate, estimate_along
    from truckroad_sim.estimator.plot import plot_along, plot_estimate
    from truckroad_sim.figures import save_figure
    from truckroad_sim.provenance import provenance
    from truckroad_sim.road import classify
    from truckroad_sim.sensors import bus_signals_from_drive
    from truckroad_sim.validation.case import level_chain

    print("== truck ==")
    drive_summary, road, drive = run_drive_stage(scenario, out, seed)
    print("== ECU and J1939 bus ==")
    rng = np.random.default_rng([seed, 1])
    chain = level_chain(scenario.sensors)
    if chain.broadcast is None:  # analog chains have no bus: put the spec chain on it
        from truckroad_sim.sensors import chain_preset

        chain = chain_preset("spec")
    bus = bus_signals_from_drive(drive, rng, chain, "spec")
    frames = encode(bus, rng)
    # The sidecar embeds the drive as drive.npz stores it (float32 but t, speed, x):
    # half the size, and nothing the truth is compared at is lost (Drive.save).
    # export_log: a killed rerun never leaves this run's log beside another run's truth.
    log_path, _ = export_log(
        frames,
        out / "drive.blf",
        bus,
        drive.stored("float32"),
        extra={"seed": seed, "scenario": scenario.name},
    )
    mb = lambda name: (out / name).stat().st_size / 1e6  # noqa: E731
    print(
        f"      {len(frames)} frames, level chain {chain.name!r} -> drive.blf "
        f"({mb('drive.blf'):.1f} MB) + drive.blf.truth.npz ({mb('drive.blf.truth.npz'):.1f} MB)"
    )
    print("== estimate from the decoded log ==")
    log = decode(read_log(log_path))
    t_l, y = log.series("ASC3.RelativeLevelRearAxleLeft")
    # VW goes out about once a second: a drive shorter than that has none.
    w = log.series("VW.AxleWeight")[1] if "VW.AxleWeight" in log.signals else np.zeros(0)
    signal = LevelSignal.from_mapping(
        {"level": (t_l, y), "speed": log.series("CCVS1.WheelBasedVehicleSpeed")},
        time=None,
        fs=chain.output_rate,
        axle_load=float(np.mean(w)) if w.size else None,
    )
    cfg = Method1Config.thesis()
    whole = estimate(signal, config=cfg)
    along = estimate_along(signal, step=ALONG_STEP, window=ALONG_WINDOW, config=cfg)
    # Truth: the left track the rear-left wheel drove over, segment by segment.
    x0 = rear_axle_position(drive, t_l[0] + frames.t[0])
    bounds = scenario.road.boundaries
    # windows per window length: every stride-th window starts where the last one ended
    stride = max(1, math.ceil(ALONG_WINDOW / ALONG_STEP - 1e-9))
    print(
        f"      {ALONG_WINDOW:g} m windows every {ALONG_STEP:g} m "
        f"(* = the non-overlapping set the accuracy is counted on)"
    )
    rows = []
    for k in range(len(along)):
        a, b = x0 + along.start[k], x0 + along.stop[k]
        seg = int(np.clip(np.searchsorted(bounds, 0.5 * (a + b)) - 1, 0, len(bounds) - 2))
        truth = classify(
            road.slice(a, b), track="left", fit_range=cfg.fit_range, fit_bands=cfg.fit_bands
        )
        gd = float(along.gd_n0[k])
        valid = bool(along.valid[k])
        r1 = along.results[k]
        # why refused: every guard that fired, or the outright refusal, or the missing class
        reason = "" if valid else ("; ".join(r1.errors) if r1 is not None else "")
        reason = reason or ("" if valid else along.messages[k] or "Method 1 gave no class")
        rows.append(
            {
                "start_m": round(a, 1),
                "stop_m": round(b, 1),
                "segment": seg,
                "true_class": truth.iso_class,
                "true_gd_n0_m3": truth.gd_n0,
                "m1_class": along.iso_class[k],
                "m1_gd_n0_m3": gd if gd == gd else None,
                "error_db": 10 * np.log10(gd / truth.gd_n0) if gd == gd else None,
                "m2_index_m": float(along.index[k]),
                "valid": valid,
                "status": "valid" if valid else "refused",
                "reason": reason,
                "independent": k % stride == 0,
            }
        )
        err_db = rows[-1]["error_db"]
        print(
            f"      {a:6.0f}-{b:6.0f} m {'*' if k % stride == 0 else ' '} true {truth.iso_class}  "
            f"Method 1 {along.iso_class[k] or '-'} "
            f"({'n/a' if err_db is None else f'{err_db:+.2f} dB'}, "
            f"{'valid' if valid else 'REFUSED'})  Method 2 {1e3 * along.index[k]:.2f} mm"
            + ("" if valid else f"\n               refused: {reason}")
        )
    truth_all = classify(road.slice(x0, x0 + signal.length), track="left")
    if whole.method1 is not None:
        save_figure(
            lambda ax: plot_estimate(
                whole.method1, truth_all, ax=ax, title=f"{scenario.name}: estimate from drive.blf"
            ),
            out / "estimate_psd.png",
        )

    def along_plot(ax) -> None:
        plot_along(along, ax, title=f"{scenario.name}: estimated from drive.blf along the road")
        mid = 0.5 * (along.start + along.stop)
        true_db = [10 * np.log10(r["true_gd_n0_m3"] / 1e-6) for r in rows]
        ax.plot(mid, true_db, "k--", lw=1.0, label="true (road driven, same bands)")
        ax.legend(fontsize=7)

    save_figure(along_plot, out / "estimate_along.png", size=(10.0, 3.5))
    acc = along_road_accuracy(rows)
    summary = {
        "scenario": scenario.name,
        "seed": seed,
        "level_chain": chain.name,
        "drive_health": drive_summary["health"],
        "window_m": ALONG_WINDOW,
        "step_m": ALONG_STEP,
        "windows": rows,
        "along_road": acc,
        "windows_right": acc["text"],
        "whole_drive": {
            "method1_class": whole.method1.iso_class if whole.method1 else None,
            "true_class": truth_all.iso_class,
            "method2_index_m": float(whole.method2.rms),
        },
        "provenance": provenance(),
        "files": ["drive.blf", "drive.blf.truth.npz", "estimate_psd.png", "estimate_along.png"],
    }
    atomic_write_json(out / "run_summary.json", summary)
    print(
        f"== done: {acc['text']}; wrote {out}/run_summary.json, "
        "estimate_psd.png, estimate_along.png =="
    )
    return summary


def along_road_accuracy(rows: list[dict]) -> dict:
    """Method 1's class accuracy along the road, on independent windows only.

    Parameters
    ----------
    rows : list of dict
        The window rows of ``run_summary.json``: ``status`` ("valid" or "refused"),
        ``independent`` (member of the non-overlapping set), ``m1_class``, ``true_class``.

    Returns
    -------
    dict
        Counts over all windows (``windows``, ``valid``, ``refused``) and over the
        independent ones (``independent``, ``independent_valid``, ``independent_refused``,
        ``independent_right``), ``right_share`` (right / valid independent windows; None
        when none is valid) and ``text``, the line the command prints.
    """
    indep = [r for r in rows if r["independent"]]
    valid = [r for r in indep if r["status"] == "valid"]
    right = sum(r["m1_class"] == r["true_class"] for r in valid)
    n_ref = sum(r["status"] != "valid" for r in rows)
    text = (
        f"{right} of {len(valid)} valid independent windows right "
        f"({len(indep) - len(valid)} of {len(indep)} independent windows refused; "
        f"{n_ref} of {len(rows)} overlapping windows refused)"
    )
    return {
        "windows": len(rows),
        "valid": len(rows) - n_ref,
        "refused": n_ref,
        "independent": len(indep),
        "independent_valid": len(valid),
        "independent_refused": len(indep) - len(valid),
        "independent_right": int(right),
        "right_share": right / len(valid) if valid else None,
        "text": text,
    }


def rear_axle_position(drive, t: float) -> float:
    """Road coordinate [m] of the rear axle at time ``t`` [s] of a constant-speed Drive.

    The rear axle is one wheelbase behind ``drive.x`` (the front axle); the wheelbase is
    that of the truck that drove, from the Drive's ``meta["vehicle"]``.
    """
    from truckroad_sim.vehicle.params import VehicleParams

    wb = VehicleParams.from_dict(drive.meta["vehicle"]).geometry.wheelbase
    return float(drive.x[0]) - wb + (t - float(drive.t[0])) * float(drive.speed[0])


def run_road_stage(scenario, out: Path, seed: int) -> dict:
    """Generate, classify, plot and export the scenario's road into ``out``.

    Returns
    -------
    dict
        The JSON summary that was written to ``out/road_summary.json``.
    """
    from truckroad_sim.cli.road import psd_axes
    from truckroad_sim.figures import save_figure
    from truckroad_sim.provenance import provenance
    from truckroad_sim.road import classify, generate
    from truckroad_sim.road.plot import plot_profile

    t0 = time.perf_counter()
    spec = scenario.road
    print(f"[1/4] generating {spec.length:.0f} m, {len(spec.segments)} segments, seed {seed}")
    road = generate(spec, seed)
    road.save(out / "road.npz")
    road.save(out / "road.crg")
    print(f"[2/4] classifying the route and each segment ({time.perf_counter() - t0:.2f} s)")
    whole = classify(road, layer="base")
    bounds = spec.boundaries
    rows = []
    for i, seg in enumerate(spec.segments):
        # classify away from the crossfades, on the base road (events are a separate layer)
        margin = spec.transition / 2 if len(spec.segments) > 1 else 0.0
        part = road.slice(
            bounds[i] + (margin if i else 0.0),
            bounds[i + 1] - (margin if i < len(spec.segments) - 1 else 0.0),
        )
        res = classify(part, layer="base")
        rows.append(
            {
                "segment": i,
                "start_m": float(bounds[i]),
                "end_m": float(bounds[i + 1]),
                "requested": seg.spectrum.label,
                "requested_gd_n0_m3": seg.spectrum.gd_n0,
                "iso_class": res.iso_class,
                "gd_n0_m3": res.gd_n0,
                "error_db": 10.0 * __import__("math").log10(res.gd_n0 / seg.spectrum.gd_n0),
                "warnings": list(res.warnings),
            }
        )
        print(
            f"      segment {i}: {bounds[i]:6.0f}-{bounds[i + 1]:6.0f} m  requested "
            f"{seg.spectrum.label:10s} -> class {res.iso_class}, Gd(n0) {res.gd_n0 * 1e6:8.1f}e-6 "
            f"m^3 ({rows[-1]['error_db']:+.2f} dB)"
        )
    with_events = classify(road, layer="total")
    print(f"[3/4] plots ({time.perf_counter() - t0:.2f} s)")
    save_figure(
        lambda ax: psd_axes(ax, whole, f"{scenario.name} (whole route, base road)"),
        out / "road_psd.png",
    )
    save_figure(lambda ax: plot_profile(road, ax), out / "road_profile.png", size=(10.0, 3.5))
    summary = {
        "scenario": scenario.name,
        "description": scenario.description,
        "seed": seed,
        "length_m": spec.length,
        "whole_route_base": whole.to_dict(),
        "whole_route_with_events": {
            "iso_class": with_events.iso_class,
            "gd_n0_m3": with_events.gd_n0,
        },
        "segments": rows,
        "provenance": provenance(),
        "files": ["road.npz", "road.crg", "road_psd.png", "road_profile.png"],
    }
    atomic_write_json(out / "road_summary.json", summary)
    print(
        f"[4/4] wrote {out}/road.npz, road.crg, road_psd.png, road_profile.png, "
        f"road_summary.json ({time.perf_counter() - t0:.2f} s)"
    )
    return summary

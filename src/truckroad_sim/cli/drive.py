"""``truckroad drive SCENARIO``: drive the scenario's truck over its road.

Generates the road, simulates the drive in MuJoCo and writes, into
``OUTPUT/<scenario name>/``: ``drive.npz`` (the full-rate Drive with provenance),
``drive_signals.png`` (level, deflection per corner, tyre forces with lift-off, bellows
pressure, chassis acceleration), ``drive_summary.json`` and, with ``--video``,
``drive.gif``. Every file is written atomically.

Before anything is simulated the output folder is checked and the memory the road and
the drive need is estimated (:mod:`truckroad_sim.limits`). After the drive, its
plausibility (:meth:`~truckroad_sim.sim.Drive.health`: lift-off, bump-stop forces) is
printed and recorded in the summary; an implausible drive makes the command exit 1.

``drive.npz`` is stored in float32 but for ``t``, ``speed`` and ``x`` (about half the
size; see :meth:`~truckroad_sim.sim.Drive.save`); ``--full-precision`` keeps float64.
With ``--video`` and no ``--duration`` only the rendered time is simulated.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from truckroad_sim.cli import seed_arg, warn

__all__ = ["MAX_GIF_FPS", "register", "run_drive_stage"]

#: Shortest distance a drive must cover [m] (beyond the wheelbase it starts on).
MIN_DRIVE_DISTANCE = 1.0
#: Highest GIF frame rate: browsers show delays under 2/100 s as 1/10 s.
MAX_GIF_FPS = 50.0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``drive`` command."""
    p = sub.add_parser(
        "drive",
        help="simulate the scenario's truck over its road (Drive NPZ, plots, optional GIF)",
        description="Generate the scenario's road, drive its truck over it in MuJoCo and "
        "write the Drive (NPZ), plots of the main signals, a JSON summary and optionally "
        "a GIF.",
    )
    p.add_argument("scenario", help="scenario file or bundled name (see 'truckroad scenarios')")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        default=Path("out"),
        help="output folder (default ./out); results go to OUTPUT/<scenario name>/",
    )
    p.add_argument(
        "--duration",
        type=float,
        help="simulated time [s] (default: the scenario's, else the whole road; with --video "
        "the video's duration)",
    )
    p.add_argument("--seed", type=seed_arg, help="override the scenario's seed")
    p.add_argument(
        "--record-every",
        type=int,
        metavar="K",
        help="keep every K-th physics step in drive.npz (default: the scenario's, 1)",
    )
    p.add_argument(
        "--full-precision",
        action="store_true",
        help="store drive.npz in float64 (bit-exact, about twice the size of the default, "
        "which keeps t, speed and x in float64 and the rest in float32)",
    )
    p.add_argument("--video", action="store_true", help="also write drive.gif (offscreen EGL)")
    p.add_argument(
        "--video-duration",
        type=float,
        default=10.0,
        help="seconds of the drive in the GIF, from the start (default 10)",
    )
    p.add_argument(
        "--fps",
        type=float,
        default=15.0,
        help=f"GIF frames per second, at most {MAX_GIF_FPS:g} (default 15); the GIF's frame "
        "delays (whole 1/100 s) alternate so the rate is exact on average",
    )
    p.add_argument(
        "--road-scale",
        type=float,
        default=1.0,
        help="vertical exaggeration of road and motion in the GIF (default 1 = true scale)",
    )
    p.set_defaults(func=_drive)


def _drive(args: argparse.Namespace) -> int:
    import dataclasses

    from truckroad_sim.scenario import load_scenario

    sc = load_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be positive seconds, got {args.duration}")
    if args.record_every is not None:
        try:
            drive = dataclasses.replace(sc.drive, record_every=args.record_every)
        except ValueError as exc:
            raise ValueError(f"--record-every: {exc}") from None
        sc = dataclasses.replace(sc, drive=drive)
    summary, _, _ = run_drive_stage(
        sc,
        args.output / sc.name,
        sc.seed if args.seed is None else args.seed,
        duration=args.duration,
        video=args.video,
        video_duration=args.video_duration,
        fps=args.fps,
        road_scale=args.road_scale,
        precision="float64" if args.full_precision else "float32",
    )
    return 0 if summary["health"]["ok"] else 1


class _Progress:
    """Prints ``label: NN %`` at every tenth of the work (one line per update, log-friendly)."""

    def __init__(self, label: str) -> None:
        self.label, self.t0, self.next = label, time.perf_counter(), 0.1

    def __call__(self, done: int, total: int) -> None:
        frac = done / total if total else 1.0
        if frac + 1e-12 >= self.next or done >= total:
            print(
                f"      {self.label}: {100 * frac:5.1f} % ({time.perf_counter() - self.t0:.1f} s)",
                flush=True,
            )
            self.next = (int(frac * 10 + 1e-9) + 1) / 10


def run_drive_stage(
    scenario: Any,
    out: Path,
    seed: int,
    *,
    duration: float | None = None,
    video: bool = False,
    video_duration: float = 10.0,
    fps: float = 15.0,
    road_scale: float = 1.0,
    precision: str = "float32",
) -> tuple[dict[str, Any], Any, Any]:
    """Generate the road, simulate the drive and write its outputs into ``out``.

    Parameters
    ----------
    scenario : Scenario
        The study case (road, vehicle and drive tables).
    out : Path
        Output folder (created).
    seed : int
        Road seed.
    duration : float, optional
        Simulated time [s]; default the scenario's, else the whole road; with ``video``
        the shorter of that and ``video_duration`` (only what is rendered).
    video : bool
        Also render ``drive.gif``.
    video_duration, fps, road_scale : float
        GIF length [s] from the start, frame rate [1/s] and vertical exaggeration.
    precision : {"float32", "float64"}
        Storage of ``drive.npz`` (:meth:`~truckroad_sim.sim.Drive.save`).

    Raises
    ------
    OutputPathError, ResourceLimitError, ConfigError, ValueError
        Before anything is simulated: ``out`` unusable, the road or the drive too large
        for the memory limit, the road too short, bad video options.

    Returns
    -------
    summary : dict
        The summary written to ``out/drive_summary.json``.
    road : RoadProfile
        The generated road.
    drive : Drive
        The simulated drive.
    """
    import numpy as np

    from truckroad_sim.config import to_dict
    from truckroad_sim.figures import save_figure
    from truckroad_sim.io import atomic_write_json, ensure_output_dir
    from truckroad_sim.limits import check_memory, drive_bytes, road_bytes
    from truckroad_sim.provenance import provenance
    from truckroad_sim.road import generate
    from truckroad_sim.scenario import check_road_length
    from truckroad_sim.sim import simulate
    from truckroad_sim.sim.plot import plot_drive
    from truckroad_sim.validation.case import vehicle_params

    t0 = time.perf_counter()
    n_steps = 5 if video else 4
    dr = scenario.drive
    spec = scenario.road
    if video and not (0 < fps <= MAX_GIF_FPS):
        raise ValueError(
            f"--fps {fps:g}: give 0 < fps <= {MAX_GIF_FPS:g} (GIF viewers slow frames shorter "
            "than 2/100 s down to 1/10 s)"
        )
    if video and not video_duration > 0:
        raise ValueError(f"--video-duration must be positive seconds, got {video_duration:g}")
    if video:
        from truckroad_sim.sim.render import gl_available

        ok, why = gl_available()
        if not ok:
            raise ValueError(
                f"--video needs offscreen OpenGL, which fails here ({why}); try "
                "MUJOCO_GL=osmesa, or drop --video"
            )
    # Everything that can be refused is refused before the road and the drive exist.
    ensure_output_dir(out)
    params = vehicle_params(scenario)
    wb = params.geometry.wheelbase
    check_road_length(scenario, MIN_DRIVE_DISTANCE, "a drive")
    dur = duration if duration is not None else dr.duration
    if video and duration is None:
        # Simulate only what the GIF shows (plus one record past its last frame).
        whole = dur if dr.speed_profile else (spec.length - wb) / float(dr.speed)
        dur = min(whole if dur is None else dur, video_duration + 0.01)
    if dr.speed_profile:
        ts, vs = zip(*dr.speed_profile, strict=True)
        speed: Any = (np.array(ts, float), np.array(vs, float))
        speed_text = "speed profile"
    else:
        speed, speed_text = float(dr.speed), f"{dr.speed:g} m/s"
    sim_dur = dur if dur is not None else (spec.length - wb) / float(dr.speed)
    step = dr.step
    from truckroad_sim.sim.run import record_columns

    need = road_bytes(spec.n_samples) + drive_bytes(
        round(sim_dur / step), dr.record_every, record_columns=record_columns(params)
    )
    check_memory(
        need,
        f"{scenario.name}: a {spec.length:g} m road and a {sim_dur:g} s drive at "
        f"{step * 1e3:g} ms steps (record_every {dr.record_every})",
        "shorten the road or --duration, or raise record_every",
    )
    print(f"[1/{n_steps}] generating the road: {spec.length:.0f} m, seed {seed}")
    road = generate(spec, seed)
    print(
        f"[2/{n_steps}] simulating {scenario.vehicle.preset} at {speed_text} "
        f"({'whole road' if dur is None else f'{dur:g} s'}"
        f"{', only what the GIF shows' if video and duration is None else ''}, "
        f"{dr.integrator or 'RK4'} at {step * 1e3:g} ms)"
    )
    t1 = time.perf_counter()
    drive = simulate(
        road,
        speed,
        params,
        duration=dur,
        level=dr.level,
        charge_scale=scenario.vehicle.charge_scale,
        integrator=dr.integrator,
        timestep=dr.timestep,
        record_every=dr.record_every,
        case=scenario.name,
        seed=seed,
        scenario=to_dict(scenario),
        progress=_Progress("physics"),
    )
    sim_s = time.perf_counter() - t1
    sim_t = float(drive.meta["sim"]["duration"])
    print(
        f"      {sim_t:g} s simulated in {sim_s:.2f} s "
        f"(model build included; real-time factor {sim_t / sim_s:.0f}); "
        f"lift-off {drive.lift_off.any(axis=1).mean():.2%} of the time"
    )
    health = drive.health()
    for line in health.summary().splitlines():
        print(f"      {line}")
    print(f"[3/{n_steps}] writing drive.npz and drive_signals.png")
    npz = drive.save(out / "drive.npz", precision=precision)
    print(
        f"      drive.npz: {npz.stat().st_size / 1e6:.1f} MB ({drive.t.size} records, "
        f"{precision}{' but t, speed, x' if precision == 'float32' else ''})"
    )
    save_figure(
        lambda fig: plot_drive(
            drive, fig, title=f"{scenario.name}: {scenario.vehicle.preset}, {speed_text}"
        ),
        out / "drive_signals.png",
        (10.0, 12.0),
        dpi=100,
        axes=False,
    )
    files = ["drive.npz", "drive_signals.png"]
    if video:
        from truckroad_sim.sim.render import render_drive, save_gif

        print(f"[4/{n_steps}] rendering drive.gif ({video_duration:g} s at {fps:g} fps)")
        frames = render_drive(
            drive,
            road,
            fps=fps,
            t_stop=video_duration,
            road_scale=road_scale,
            progress=_Progress("frames"),
        )
        save_gif(frames, out / "drive.gif", fps=fps)
        files.append("drive.gif")
    ext = drive.extension
    summary = {
        "scenario": scenario.name,
        "seed": seed,
        "vehicle": scenario.vehicle.preset,
        "simulated_s": sim_t,
        "wall_s": sim_s,
        "distance_m": float(drive.x[-1] - drive.x[0]),
        "rms_deflection_mm": dict(
            zip(("FL", "FR", "RL", "RR"), (1e3 * ext.std(axis=0)).round(3).tolist(), strict=True)
        ),
        "max_tyre_force_kN": float(1e-3 * drive.tyre_force.max()),
        "lift_off_fraction": float(drive.lift_off.any(axis=1).mean()),
        "level_mm": {
            "mean": float(1e3 * drive.level.mean()),
            "min": float(1e3 * drive.level.min()),
            "max": float(1e3 * drive.level.max()),
        },
        "valve_pulses": drive.meta["valve_pulses"],
        "health": health.to_dict(),
        "drive_npz_bytes": npz.stat().st_size,
        "drive_npz_precision": precision,
        "provenance": provenance(),
        "files": [*files, "drive_summary.json"],
    }
    atomic_write_json(out / "drive_summary.json", summary)
    print(
        f"[{n_steps}/{n_steps}] wrote {out}/{', '.join(summary['files'])} "
        f"({time.perf_counter() - t0:.2f} s)"
    )
    if not health.ok:
        warn(
            f"{scenario.name}: the drive is physically implausible (see IMPLAUSIBLE above); "
            "its outputs are written but should not be trusted"
        )
    return summary, road, drive

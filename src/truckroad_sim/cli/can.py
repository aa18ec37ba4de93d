"""``truckroad can export | decode | replay``."""

from __future__ import annotations

import argparse
from pathlib import Path

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``can`` command and its subcommands."""
    p = sub.add_parser(
        "can",
        help="J1939 CAN logs of the air-suspension ECU",
        description="Encode drives into J1939 logs, decode logs, replay them.",
    )
    cs = p.add_subparsers(dest="can_command", metavar="SUBCOMMAND", required=True)

    e = cs.add_parser(
        "export",
        help="encode a simulated drive into CAN log(s)",
        description="Run a Drive through the ECU signal chains and write its J1939 frames "
        "(.blf, .asc, .csv, .log, .trc, .mf4 by suffix). The full-rate ground truth goes "
        "beside each log as <log>.truth.npz, never onto the bus.",
    )
    e.add_argument("drive", type=Path, help="Drive file (.npz from 'truckroad drive')")
    e.add_argument(
        "-o",
        "--output",
        type=Path,
        action="append",
        required=True,
        help="log file; repeat for several formats",
    )
    e.add_argument(
        "--level-chain",
        default="spec",
        help="level signal-chain preset: analog, spec, thesis_observed (spec)",
    )
    e.add_argument("--pressure-chain", default="spec", help="pressure signal-chain preset (spec)")
    e.add_argument("--seed", type=int, default=0, help="seed of noise, phases, jitter (0)")
    e.set_defaults(func=_export)

    d = cs.add_parser(
        "decode",
        help="decode a CAN log with the shipped DBC",
        description="Decode a log to time series with units; N/A becomes NaN.",
    )
    d.add_argument("log", type=Path, help="CAN log (.blf, .asc, .csv, .log, .trc, .mf4)")
    d.add_argument("--npz", type=Path, help="write every decoded signal (t [s], value) to NPZ")
    d.set_defaults(func=_decode)

    r = cs.add_parser(
        "replay",
        help="replay a CAN log onto a python-can bus",
        description="Send a log's frames with their time stamps, in real time "
        "or faster (e.g. --interface socketcan --channel can0).",
    )
    r.add_argument("log", type=Path)
    r.add_argument("--interface", default="virtual", help="python-can interface (virtual)")
    r.add_argument("--channel", default="truckroad", help="bus channel (truckroad)")
    r.add_argument("--rate", type=float, default=1.0, help="1 = real time; 0 = as fast as possible")
    r.set_defaults(func=_replay)


def _export(args: argparse.Namespace) -> int:
    import numpy as np

    from truckroad_sim.can import encode, write_log
    from truckroad_sim.can.frames import DEFAULT_START
    from truckroad_sim.can.truth import write_ground_truth
    from truckroad_sim.sensors import bus_signals_from_drive
    from truckroad_sim.sim.drive import Drive

    if not args.drive.is_file():
        raise FileNotFoundError(f"{args.drive}: no such Drive file")
    drive = Drive.load(args.drive)
    rng = np.random.default_rng(args.seed)
    bus = bus_signals_from_drive(drive, rng, args.level_chain, args.pressure_chain)
    frames = encode(bus, rng)
    for out in args.output:
        write_log(frames, out, start_time=DEFAULT_START)
        truth = write_ground_truth(
            out,
            frames,
            bus,
            drive,
            start_time=DEFAULT_START,
            extra={"seed": args.seed, "drive_file": str(args.drive)},
        )
        span = frames.t[-1] - frames.t[0] if len(frames) else 0.0
        print(f"wrote {out} ({len(frames)} frames, {span:.1f} s) and {truth.name}")
    return 0


def _decode(args: argparse.Namespace) -> int:
    import io

    import numpy as np

    from truckroad_sim.can import decode, read_log
    from truckroad_sim.io import atomic_write_bytes

    frames = read_log(args.log)
    log = decode(frames)
    print(f"{args.log}: {len(frames)} frames decoded (times relative to the first frame)")
    print(log.summary())
    if args.npz:
        buf = io.BytesIO()
        arrays = {}
        for key, s in log.signals.items():
            arrays[f"{key}.t"] = s.t
            arrays[f"{key}.value"] = s.value
        units = {key: s.unit for key, s in log.signals.items()}
        np.savez_compressed(buf, units=np.array(str(units)), **arrays)
        atomic_write_bytes(args.npz, buf.getvalue())
        print(f"wrote {args.npz}")
    return 0


def _replay(args: argparse.Namespace) -> int:
    import can

    from truckroad_sim.can import read_log, replay

    frames = read_log(args.log)
    with can.Bus(
        interface=args.interface,
        channel=args.channel,
        **({"preserve_timestamps": True} if args.interface == "virtual" else {}),
    ) as bus:
        n = replay(frames, bus, rate=args.rate or None)
    print(f"replayed {n} frames from {args.log} onto {args.interface}:{args.channel}")
    return 0

"""``truckroad can export | decode | replay``."""

from __future__ import annotations

import argparse
from pathlib import Path

from truckroad_sim.cli import seed_arg, warn

__all__ = ["register", "source_address"]


def source_address(text: str) -> tuple[str, int]:
    """``MESSAGE=ADDRESS`` of a ``--source`` option: a DBC message name and a J1939 source
    address (0x30, 48)."""
    name, sep, addr = text.partition("=")
    try:
        if not sep or not name.strip():
            raise ValueError
        value = int(addr.strip(), 0)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r}: give MESSAGE=ADDRESS, e.g. ASC3=0x30"
        ) from None
    return name.strip(), value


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
    e.add_argument(
        "--pressure-chain",
        default="spec",
        help="pressure signal-chain preset: analog, spec, thesis_observed (spec)",
    )
    e.add_argument("--seed", type=seed_arg, default=0, help="seed of noise, phases, jitter (0)")
    e.add_argument(
        "--jitter",
        type=float,
        default=0.0015,
        metavar="SECONDS",
        help="timing jitter of every message, uniform in +/- this [s] (0.0015; 0 = none)",
    )
    e.set_defaults(func=_export)

    d = cs.add_parser(
        "decode",
        help="decode a CAN log with the shipped DBC",
        description="Decode a log to time series with units; N/A becomes NaN. Frames that "
        "are not the suspension's (error, remote, 11-bit, CAN FD frames, other channels, "
        "other source addresses) are left out and counted. A truncated or damaged log "
        "decodes what is there with a warning (exit 0; --strict makes it exit 1).",
    )
    d.add_argument("log", type=Path, help="CAN log (.blf, .asc, .csv, .log, .trc, .mf4)")
    d.add_argument("--npz", type=Path, help="write every decoded signal (t [s], value) to NPZ")
    d.add_argument(
        "--channel",
        type=int,
        default=None,
        help="bus channel to decode, numbered as in the log from 1 (default: the channel "
        "with the most frames of DBC messages)",
    )
    d.add_argument(
        "--any-source",
        action="store_true",
        help="decode DBC messages from any source address, merged (default: only from the "
        "DBC sender's address, e.g. ASC3 from 0x2F)",
    )
    d.add_argument(
        "--source",
        action="append",
        type=source_address,
        metavar="MESSAGE=ADDRESS",
        help="decode MESSAGE from this source address instead of its DBC sender's, e.g. "
        "ASC3=0x30 for a suspension controller at 0x30 (repeat for several messages)",
    )
    d.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 if the log has warnings (truncated, damaged, sidecar of another log)",
    )
    d.set_defaults(func=_decode)

    r = cs.add_parser(
        "replay",
        help="replay a CAN log onto a python-can bus",
        description="Send a log's frames with their time stamps, in real time "
        "or faster (e.g. --interface socketcan --channel can0).",
    )
    r.add_argument("log", type=Path, help="CAN log to replay (.blf, .asc, .csv, .log, .trc, .mf4)")
    r.add_argument("--interface", default="virtual", help="python-can interface (virtual)")
    r.add_argument("--channel", default="truckroad", help="bus channel (truckroad)")
    r.add_argument("--rate", type=float, default=1.0, help="1 = real time; 0 = as fast as possible")
    r.set_defaults(func=_replay)


def _export(args: argparse.Namespace) -> int:
    import warnings

    import numpy as np

    from truckroad_sim.can import CanLogWarning, encode
    from truckroad_sim.can.frames import DEFAULT_START, LOG_SUFFIXES
    from truckroad_sim.can.truth import export_log
    from truckroad_sim.io import ensure_output_dir
    from truckroad_sim.sensors import bus_signals_from_drive
    from truckroad_sim.sim.drive import Drive

    if not args.drive.is_file():
        raise FileNotFoundError(f"{args.drive}: no such Drive file")
    for out in args.output:  # before any work
        if out.suffix.lower() not in LOG_SUFFIXES:
            raise ValueError(
                f"{out}: unknown log type {out.suffix!r}; use one of {', '.join(LOG_SUFFIXES)}"
            )
        if out.is_dir():
            raise ValueError(f"{out}: is a folder; give a log file name")
        ensure_output_dir(out.parent, "log folder")
    drive = Drive.load(args.drive)
    rng = np.random.default_rng(args.seed)
    bus = bus_signals_from_drive(
        drive, rng, args.level_chain, args.pressure_chain, jitter=args.jitter
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CanLogWarning)  # printed below, once
        frames = encode(bus, rng)
    for w in frames.warnings:
        warn(str(w))
    for out in args.output:
        _, truth = export_log(
            frames,
            out,
            bus,
            drive,
            start_time=DEFAULT_START,
            extra={"seed": args.seed, "drive_file": str(args.drive), "jitter_s": args.jitter},
        )
        span = frames.t[-1] - frames.t[0] if len(frames) else 0.0
        print(f"wrote {out} ({len(frames)} frames, {span:.1f} s) and {truth.name}")
    return 0


def _decode(args: argparse.Namespace) -> int:
    import io
    import sys
    import warnings

    import numpy as np

    from truckroad_sim.can import CanLogWarning, decode, read_log
    from truckroad_sim.io import atomic_write_bytes, ensure_output_dir

    if args.npz:  # before reading the log
        if args.npz.is_dir():
            raise ValueError(f"{args.npz}: is a folder; give an .npz file name")
        ensure_output_dir(args.npz.parent, "--npz folder")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CanLogWarning)  # printed below, once
        frames = read_log(args.log)
    try:
        log = decode(
            frames,
            channel="auto" if args.channel is None else args.channel,
            any_source=args.any_source,
            sources=dict(args.source or ()),
        )
    except ValueError as exc:  # name the log: the decoder only sees its frames
        raise ValueError(f"{args.log}: {exc}") from None
    kept = log.meta["frames_decoded"]
    channel = "" if log.meta.get("channel") is None else f" on channel {log.meta['channel']}"
    # the reader already set aside error, remote, 11-bit and FD frames: count them in
    total = len(frames) + sum(frames.skipped.values())
    print(
        f"{args.log}: {total} frames read, {len(frames)} J1939 data frames, {kept} decoded"
        f"{channel} (times relative to the first frame)"
    )
    print(log.summary(warnings=False))
    for w in log.warnings:
        warn(str(w))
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
    if args.strict and log.warnings:
        print(f"{args.log}: {len(log.warnings)} warning(s) with --strict", file=sys.stderr)
        return 1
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

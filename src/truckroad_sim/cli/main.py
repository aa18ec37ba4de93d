"""Entry point of ``truckroad`` and ``python -m truckroad_sim``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from truckroad_sim import __version__
from truckroad_sim.config import ConfigError

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser (subcommands registered by each stage's CLI module)."""
    from truckroad_sim.cli import can, drive, env, estimate, findings, road, run, sweep

    parser = argparse.ArgumentParser(
        prog="truckroad",
        description="truckroad_sim: ISO 8608 roads, a MuJoCo truck, its ECU level signal, "
        "and road-roughness estimation.",
    )
    parser.add_argument("--version", action="version", version=f"truckroad_sim {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    run.register(sub)
    road.register(sub)
    drive.register(sub)
    can.register(sub)
    estimate.register(sub)
    sweep.register(sub)
    env.register(sub)
    findings.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (0 ok, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ConfigError, ValueError, FileNotFoundError) as exc:
        print(f"truckroad: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            "truckroad: interrupted; finished outputs are complete (written atomically)",
            file=sys.stderr,
        )
        return 130


if __name__ == "__main__":
    raise SystemExit(main())

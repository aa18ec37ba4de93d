"""Entry point of ``truckroad`` and ``python -m truckroad_sim``."""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TextIO

from truckroad_sim import __version__
from truckroad_sim.cli import warn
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
    parser.add_argument(
        "--version",
        action="version",
        version=f"truckroad_sim {__version__}",
        help="print the version and exit",
    )
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the full Python traceback of an unexpected error (for bug reports)",
    )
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
    """Run the command line; returns the exit status.

    0 ok; 1 the run finished but its result is flagged (e.g. a physically implausible
    drive) or an unexpected error (one line, ``--debug`` shows the traceback); 2 bad
    input (the message names the file, key or option and what is wrong); 130
    interrupted (SIGINT, Ctrl-C); 143 terminated (SIGTERM, as ``kill``, ``timeout`` or a
    batch system's time limit send it).
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    shown = warnings.showwarning
    if not args.debug:
        warnings.showwarning = _one_line_warnings(shown)
    # SIGTERM takes the Ctrl-C path: the clean-up that removes temporaries and stops
    # workers runs, and the message says what is kept (Python's default dies silently).
    term = None
    if threading.current_thread() is threading.main_thread():
        term = signal.signal(signal.SIGTERM, _terminate)
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt as exc:
        how, code = ("terminated", 143) if isinstance(exc, Terminated) else ("interrupted", 130)
        # A command may add a note saying what it keeps and how to continue.
        kept = "; ".join(getattr(exc, "__notes__", ()))
        print(
            f"truckroad: {how}; {kept or 'finished outputs are complete (written atomically)'}",
            file=sys.stderr,
        )
        return code
    except Exception as exc:
        if args.debug:
            raise
        code, text = _describe(exc)
        print(text, file=sys.stderr)
        return code
    finally:
        warnings.showwarning = shown
        if term is not None:
            signal.signal(signal.SIGTERM, term)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread so that it unwinds as Ctrl-C does."""


def _terminate(signum: int, frame: object) -> None:
    raise Terminated(f"signal {signum}")


def _one_line_warnings(fallback: Callable[..., None]) -> Callable[..., None]:
    """A ``warnings.showwarning`` that prints the package's warnings as one line each
    (no library path and source line; to ``file`` when one is given, as
    ``warnings.showwarning`` allows, else stderr) and passes others to ``fallback``."""

    def show(
        message: Warning | str,
        category: type[Warning],
        filename: str,
        lineno: int,
        file: TextIO | None = None,
        line: str | None = None,
    ) -> None:
        if category.__module__.startswith("truckroad_sim") or filename.startswith(_PACKAGE_DIR):
            warn(str(message), file)
        else:
            fallback(message, category, filename, lineno, file, line)

    return show


_PACKAGE_DIR = str(Path(__file__).resolve().parents[1])


def _describe(exc: BaseException) -> tuple[int, str]:
    """Exit status and one-line message of an exception that reached the command line."""
    if isinstance(exc, ConfigError | ValueError):
        return 2, f"truckroad: error: {exc}"
    if isinstance(exc, FileNotFoundError | IsADirectoryError | NotADirectoryError):
        if exc.strerror and exc.filename:  # raised by the OS: "[Errno 2] ...: 'x'"
            return 2, f"truckroad: error: {exc.filename}: {exc.strerror}"
        return 2, f"truckroad: error: {exc}"  # the package's own, naming the file
    if isinstance(exc, PermissionError):
        return 2, f"truckroad: error: {exc.filename}: permission denied"
    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        return 1, f"truckroad: error: {where}{exc.strerror or exc}"
    # Only if the simulator was imported (main itself must not import mujoco).
    diverged = getattr(sys.modules.get("truckroad_sim.sim"), "SimulationDivergedError", None)
    if diverged is not None and isinstance(exc, diverged):
        return 1, f"truckroad: error: the simulation diverged: {exc}"
    if isinstance(exc, MemoryError):
        return 1, (
            "truckroad: error: out of memory; make the input smaller or lower "
            "TRUCKROAD_MAX_MEMORY_GB so it is refused up front"
        )
    first = str(exc).splitlines()[0] if str(exc) else ""
    return 1, (
        f"truckroad: unexpected error: {type(exc).__name__}: {first} "
        "(run 'truckroad --debug ...' for the traceback and report it)"
    )


if __name__ == "__main__":
    raise SystemExit(main())

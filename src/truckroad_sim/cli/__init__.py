"""The ``truckroad`` command line (argparse; each stage adds its subcommands)."""

from __future__ import annotations

import argparse
import sys
from typing import TextIO


def seed_arg(text: str) -> int:
    """argparse type of a ``--seed``: a whole number >= 0, as numpy takes seeds, so a bad
    one is refused naming its option (numpy's own error names neither)."""
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number >= 0")
    return value


def warn(text: str, file: TextIO | None = None) -> None:
    """Print a warning as the command line prints all of them: one line on stderr (or
    ``file``), ``truckroad: warning: <text>`` (the package's Python warnings go the same
    way, see ``main._one_line_warnings``), so scripts can grep one prefix."""
    line = "; ".join(x.strip() for x in str(text).splitlines() if x.strip())
    print(f"truckroad: warning: {line}", file=sys.stderr if file is None else file)

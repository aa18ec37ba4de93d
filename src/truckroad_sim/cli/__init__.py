"""The ``truckroad`` command line (argparse; each stage adds its subcommands)."""

from __future__ import annotations

import sys


def warn(text: str) -> None:
    """Print a warning as the command line prints all of them: one line on stderr,
    ``truckroad: warning: <text>`` (the package's Python warnings go the same way, see
    ``main._one_line_warnings``), so scripts can grep one prefix."""
    line = "; ".join(x.strip() for x in str(text).splitlines() if x.strip())
    print(f"truckroad: warning: {line}", file=sys.stderr)

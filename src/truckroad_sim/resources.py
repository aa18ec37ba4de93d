"""Locate the bundled ``models/`` and ``scenarios/`` folders.

In a wheel they sit inside the package (``truckroad_sim/models``); in a source
checkout or an editable install they are the top-level folders of the
repository. Both are found here, so no caller builds paths by hand.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

__all__ = ["list_scenarios", "models_dir", "scenario_path", "scenarios_dir"]


def _bundled(name: str) -> Path:
    inside = Path(str(files("truckroad_sim") / name))
    if inside.is_dir():
        return inside
    # Source tree: src/truckroad_sim/resources.py -> repository root.
    checkout = Path(__file__).resolve().parents[2] / name
    if checkout.is_dir():
        return checkout
    raise FileNotFoundError(
        f"the bundled folder {name!r} was found neither inside the installed package ({inside}) "
        f"nor in a source checkout ({checkout}); reinstall truckroad_sim"
    )


def models_dir() -> Path:
    """Folder holding the MJCF models and their README."""
    return _bundled("models")


def scenarios_dir() -> Path:
    """Folder holding the bundled TOML scenarios."""
    return _bundled("scenarios")


def list_scenarios() -> list[str]:
    """Names (file stems) of the bundled scenarios, sorted."""
    return sorted(p.stem for p in scenarios_dir().glob("*.toml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """Resolve a scenario given as a path or as the name of a bundled scenario.

    Raises
    ------
    FileNotFoundError
        If neither a file of that path nor a bundled scenario of that name exists;
        the message lists the bundled names.
    """
    p = Path(name_or_path)
    if p.is_file():
        return p
    bundled = scenarios_dir() / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if bundled.is_file():
        return bundled
    raise FileNotFoundError(
        f"scenario {str(name_or_path)!r}: no such file, and no bundled scenario of that name; "
        f"bundled: {', '.join(list_scenarios()) or '(none)'}"
    )

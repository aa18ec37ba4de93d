"""OpenCRG ``.crg`` export and import through PyOpenCRG (Apache-2.0).

A profile is written as a straight, flat reference line with two long sections,
the right wheel track at ``v = -track_width/2`` and the left one at
``+track_width/2`` (OpenCRG's v is positive to the left). The ``$CT`` comment block
carries the truckroad_sim header (spec, seed, provenance) as base64 chunks, so a
file written here reads back as the same profile with its spec; any other CRG
file is read by sampling its surface along two tracks.

This module is a codec on plain arrays: it does not import
:mod:`truckroad_sim.road.profile` (which imports it), so the dependency runs one way.

KRBI (float32) is the default format, read by every CRG tool: heights round-trip
to about 3e-9 m for road-sized values; KDBI (float64) round-trips exactly.
"""

from __future__ import annotations

import base64
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.io import FileFormatError, atomic_path

__all__ = ["CrgFillWarning", "CrgTracks", "read_crg_tracks", "write_crg"]

_TAG = "truckroad:"  # prefix + index + ":" + chunk stays under the 72-character CT line
_CHUNK = 48


def _pyopencrg():
    try:
        import pyopencrg
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("OpenCRG files need PyOpenCRG: pip install pyopencrg") from exc
    return pyopencrg


def write_crg(profile: Any, path: str | Path, fmt: str = "KRBI") -> Path:
    """Write a :class:`~truckroad_sim.road.RoadProfile` as an OpenCRG file, atomically.

    Parameters
    ----------
    profile : RoadProfile
        The road; heights [m].
    path : str or Path
        Output ``.crg`` file.
    fmt : {"KRBI", "KDBI", "LRFI", "LDFI"}
        OpenCRG data format (binary/text, single/double precision).
    """
    crg = _pyopencrg()
    p = Path(path)
    half = 0.5 * (profile.spec.track_width if profile.spec is not None else 1.82)
    z = np.column_stack([profile.right, profile.left])
    header = base64.b64encode(json.dumps(profile.header()).encode()).decode()
    comments = [
        "truckroad_sim road profile: long sections = right and left wheel tracks",
        f"track width {2 * half:g} m, dx {profile.dx:g} m, seed {profile.seed}",
    ] + [f"{_TAG}{i}:{header[k : k + _CHUNK]}" for i, k in enumerate(range(0, len(header), _CHUNK))]
    road = crg.CrgRoad(z, u_inc=profile.dx, v=[-half, half], u_start=profile.x0, comments=comments)
    with atomic_path(p) as tmp:
        road.save(str(tmp), fmt=fmt)
    return p


@dataclass(frozen=True)
class CrgTracks:
    """The two wheel tracks read from an OpenCRG file (plain data, no RoadProfile).

    Attributes
    ----------
    left, right : ndarray
        Heights [m] along the tracks.
    dx : float
        Sampling interval along the reference line [m] (the file's ``u_inc``).
    x0 : float
        Position of the first sample [m] (the file's ``u_start``).
    header : dict or None
        The truckroad_sim header of a file written by :func:`write_crg`, else None.
    filled : int
        Track samples that were undefined (NaN) in the file's grid and were filled by
        the OpenCRG NaN rule of its modifiers (0 for a complete grid).
    """

    left: np.ndarray
    right: np.ndarray
    dx: float
    x0: float
    header: dict | None
    filled: int = 0


#: No road surface lies 100 km above or below its datum: larger heights are garbage
#: (typically binary data written little-endian; OpenCRG binary is big-endian).
_MAX_HEIGHT = 1e5


def _one_line(exc: BaseException) -> str:
    # PyOpenCRG lists its findings on several lines; the CLI prints one-line errors.
    parts = [part.strip(" -") for part in str(exc).splitlines() if part.strip()]
    return "; ".join(parts).replace(":; ", ": ")


def read_crg_tracks(path: str | Path, track_width: float | None = None) -> CrgTracks:
    """Read the two wheel tracks of an OpenCRG file.

    The surface is the one a simulator drives: the file's modifiers
    (``$ROAD_CRG_MODS``: elevation scaling, NaN filling, re-positioning) are applied,
    and without that block OpenCRG's default rule fills undefined (NaN) grid points.
    Files written by :func:`write_crg` give their two long sections and the header
    (spec, seed, provenance). Other files are sampled along ``v = -/+ track_width/2``
    (default 1.82 m) at the file's ``u_inc``; both tracks must lie inside the
    surface's ``v`` range (OpenCRG would silently extend the edge values outside it).
    :func:`truckroad_sim.road.load_profile` turns the result into a RoadProfile.

    Raises
    ------
    FileFormatError
        If PyOpenCRG cannot read the file, its header is damaged, the tracks lie
        outside the surface or on points its modifiers leave undefined, or the
        heights are implausible (over 1e5 m: binary data in the wrong byte order).
    """
    crg = _pyopencrg()
    p = Path(path)
    try:
        raw = crg.read(str(p))
        road = raw.apply_mods()
        comments = list(raw.comments)
        dx, x0 = float(road.u_inc), float(road.u_start)
    except Exception as exc:  # the parser raises anything on a damaged file
        raise FileFormatError(f"{p}: not a readable OpenCRG file: {_one_line(exc)}") from None
    _check_heights(p, np.asarray(road.z))  # before anything is computed from garbage
    chunks = {}
    for line in comments:
        if line.startswith(_TAG):
            idx, _, data = line[len(_TAG) :].partition(":")
            if idx.isdigit():
                chunks[int(idx)] = data
    if chunks:
        try:
            header = json.loads(base64.b64decode("".join(chunks[i] for i in sorted(chunks))))
        except (ValueError, RecursionError) as exc:
            raise FileFormatError(
                f"{p}: the truckroad_sim header in its $CT block is damaged: {exc}"
            ) from None
        if not isinstance(header, dict):
            raise FileFormatError(f"{p}: the truckroad_sim header in its $CT block is not a table")
        z = np.asarray(road.z, dtype=float)
        if z.ndim != 2 or z.shape[1] != 2:
            raise FileFormatError(
                f"{p}: a truckroad_sim CRG holds two long sections, found shape {z.shape}"
            )
        return CrgTracks(z[:, 1], z[:, 0], dx, x0, header)
    half = 0.5 * (track_width or 1.82)
    v_min, v_max = float(road.v_min), float(road.v_max)
    tol = 1e-9 * max(1.0, abs(v_min), abs(v_max))
    if -half < v_min - tol or half > v_max + tol:
        widest = 2.0 * min(-v_min, v_max)
        hint = (
            f"pass a track_width of at most {widest:.4g} m (CLI: --track-width)"
            if widest > 0
            else "the reference line v = 0, on which the tracks are centred, lies outside it"
        )
        raise FileFormatError(
            f"{p}: the wheel tracks at v = -/+{half:g} m (track_width {2 * half:g} m) lie "
            f"outside the surface, v = {v_min:g} .. {v_max:g} m; {hint}"
        )
    try:
        u = np.asarray(road.u, dtype=float)
        left = np.asarray(road.uv_to_z(u, half), dtype=float)
        right = np.asarray(road.uv_to_z(u, -half), dtype=float)
        u_raw = np.asarray(raw.u, dtype=float)
        holes = np.isnan(raw.uv_to_z(u_raw, half)) | np.isnan(raw.uv_to_z(u_raw, -half))
    except Exception as exc:  # the evaluator raises anything on a damaged file
        raise FileFormatError(
            f"{p}: cannot evaluate the OpenCRG surface: {_one_line(exc)}"
        ) from None
    undefined = np.isnan(left) | np.isnan(right)
    if undefined.any():
        first = u[np.argmax(undefined)]
        raise FileFormatError(
            f"{p}: {int(undefined.sum())} cross section(s) have no height on a wheel track "
            f"(v = -/+{half:g} m), first at u = {first:g} m, and the file's $ROAD_CRG_MODS "
            f"(grid_nan_mode = {_nan_mode(raw)}) leave them undefined; fill the grid's NaN "
            "values (e.g. PyOpenCRG's fill_holes) or choose a track_width where it is defined"
        )
    filled = int(holes.sum())
    if filled:
        warnings.warn(
            f"{p}: {filled} cross section(s) had undefined (NaN) heights on a wheel track, "
            f"first at u = {u_raw[np.argmax(holes)]:g} m; filled by the OpenCRG NaN rule "
            f"(grid_nan_mode = {_nan_mode(raw)})",
            CrgFillWarning,
            stacklevel=2,
        )
    _check_heights(p, np.stack([left, right]))  # with the reference line's elevation
    return CrgTracks(left, right, dx, x0, None, filled)


class CrgFillWarning(UserWarning):
    """Undefined (NaN) points of an OpenCRG grid on the wheel tracks were filled."""


def _nan_mode(road: Any) -> Any:
    """The ``grid_nan_mode`` modifier PyOpenCRG applies to ``road`` (OpenCRG default 2)."""
    return road.effective_mods().get("grid_nan_mode", "none")


def _check_heights(p: Path, z: np.ndarray) -> None:
    peak = float(np.nanmax(np.abs(z))) if z.size else 0.0
    if not peak <= _MAX_HEIGHT:
        raise FileFormatError(
            f"{p}: heights up to {peak:.3g} m are not a road surface (limit {_MAX_HEIGHT:g} m); "
            "OpenCRG binary data (KRBI, KDBI) is big-endian: was the file written in "
            "little-endian byte order, or is it damaged?"
        )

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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.io import FileFormatError, atomic_path

__all__ = ["CrgTracks", "read_crg_tracks", "write_crg"]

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
    """

    left: np.ndarray
    right: np.ndarray
    dx: float
    x0: float
    header: dict | None


def read_crg_tracks(path: str | Path, track_width: float | None = None) -> CrgTracks:
    """Read the two wheel tracks of an OpenCRG file.

    Files written by :func:`write_crg` give their two long sections and the header
    (spec, seed, provenance). Other files are sampled along ``v = -/+ track_width/2``
    (default 1.82 m) at the file's ``u_inc``.
    :func:`truckroad_sim.road.load_profile` turns the result into a RoadProfile.

    Raises
    ------
    FileFormatError
        If PyOpenCRG cannot read the file, its header is damaged, or the tracks lie
        outside the surface.
    """
    crg = _pyopencrg()
    p = Path(path)
    try:
        road = crg.read(str(p))
        comments = list(road.comments)
        z = np.asarray(road.z, dtype=float)
        dx, x0 = float(road.u_inc), float(road.u_start)
    except Exception as exc:  # the parser raises anything on a damaged file
        raise FileFormatError(f"{p}: not a readable OpenCRG file: {exc}") from None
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
        if z.ndim != 2 or z.shape[1] != 2:
            raise FileFormatError(
                f"{p}: a truckroad_sim CRG holds two long sections, found shape {z.shape}"
            )
        return CrgTracks(z[:, 1], z[:, 0], dx, x0, header)
    half = 0.5 * (track_width or 1.82)
    try:
        u = np.asarray(road.u, dtype=float)
        left = np.asarray(road.uv_to_z(u, half), dtype=float)
        right = np.asarray(road.uv_to_z(u, -half), dtype=float)
        v_min, v_max = road.v_min, road.v_max
    except Exception as exc:  # the evaluator raises anything on a damaged file
        raise FileFormatError(f"{p}: cannot evaluate the OpenCRG surface: {exc}") from None
    if np.isnan(left).any() or np.isnan(right).any():
        raise FileFormatError(
            f"{p}: the surface has no data along v = +/-{half:g} m; pass track_width so both "
            f"tracks lie inside v = {v_min:g} .. {v_max:g} m"
        )
    return CrgTracks(left, right, dx, x0, None)

"""OpenCRG ``.crg`` export and import through PyOpenCRG (Apache-2.0).

A profile is written as a straight, flat reference line with two long sections,
the right wheel track at ``v = -track_width/2`` and the left one at
``+track_width/2`` (OpenCRG's v is positive to the left). The ``$CT`` comment block
carries the truckroad_sim header (spec, seed, provenance) as base64 chunks, so a
file written here reads back as the same profile with its spec; any other CRG
file is read by sampling its surface along two tracks.

KRBI (float32) is the default format, read by every CRG tool: heights round-trip
to about 3e-9 m for road-sized values; KDBI (float64) round-trips exactly.
"""

from __future__ import annotations

import base64
import json
from pathlib import Path

import numpy as np

from truckroad_sim.io import atomic_path

__all__ = ["read_crg", "write_crg"]

_TAG = "truckroad:"  # prefix + index + ":" + chunk stays under the 72-character CT line
_CHUNK = 48


def _pyopencrg():
    try:
        import pyopencrg
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ImportError("OpenCRG files need PyOpenCRG: pip install pyopencrg") from exc
    return pyopencrg


def write_crg(profile, path: str | Path, fmt: str = "KRBI") -> Path:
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
    header = base64.b64encode(json.dumps(profile._header()).encode()).decode()
    comments = [
        "truckroad_sim road profile: long sections = right and left wheel tracks",
        f"track width {2 * half:g} m, dx {profile.dx:g} m, seed {profile.seed}",
    ] + [f"{_TAG}{i}:{header[k : k + _CHUNK]}" for i, k in enumerate(range(0, len(header), _CHUNK))]
    road = crg.CrgRoad(z, u_inc=profile.dx, v=[-half, half], u_start=profile.x0, comments=comments)
    with atomic_path(p) as tmp:
        road.save(str(tmp), fmt=fmt)
    return p


def read_crg(path: str | Path, track_width: float | None = None):
    """Read an OpenCRG file as a :class:`~truckroad_sim.road.RoadProfile`.

    Files written by :func:`write_crg` come back with their spec, seed and event
    layer. For other files the surface is sampled along ``v = -/+ track_width/2``
    (default 1.82 m) at the file's ``u_inc``; their spec and seed are None and
    their event layer zero.
    """
    from truckroad_sim.config import ConfigError
    from truckroad_sim.road.profile import RoadProfile, _from_header

    crg = _pyopencrg()
    p = Path(path)
    try:
        road = crg.read(str(p))
    except Exception as exc:
        raise ConfigError(f"{p}: not a readable OpenCRG file: {exc}") from exc
    chunks = {}
    for line in road.comments:
        if line.startswith(_TAG):
            idx, _, data = line[len(_TAG) :].partition(":")
            chunks[int(idx)] = data
    if chunks:
        header = json.loads(base64.b64decode("".join(chunks[i] for i in sorted(chunks))))
        z = np.asarray(road.z, dtype=float)
        # The CRG surface holds base + events; the event layer itself is not in the
        # file, so it is rebuilt from the spec when there is one.
        events = _event_layer(header, z.shape[0], float(road.u_inc))
        arrays = {
            "left": z[:, 1],
            "right": z[:, 0],
            "event_left": events[0],
            "event_right": events[1],
        }
        prof = _from_header(header, str(p), arrays)
        return prof
    half = 0.5 * (track_width or 1.82)
    u = np.asarray(road.u, dtype=float)
    left = np.asarray(road.uv_to_z(u, half), dtype=float)
    right = np.asarray(road.uv_to_z(u, -half), dtype=float)
    if np.isnan(left).any() or np.isnan(right).any():
        raise ConfigError(
            f"{p}: the surface has no data along v = +/-{half:g} m; pass track_width so both "
            f"tracks lie inside v = {road.v_min:g} .. {road.v_max:g} m"
        )
    return RoadProfile(
        float(road.u_inc),
        left,
        right,
        x0=float(road.u_start),
        meta={"source_file": str(p), "format": "OpenCRG"},
    )


def _event_layer(header: dict, n: int, dx: float) -> np.ndarray:
    from truckroad_sim.config import from_dict
    from truckroad_sim.road.spec import RoadSpec, event_layer

    if header.get("spec") is None:
        return np.zeros((2, n))
    spec = from_dict(RoadSpec, header["spec"])
    return event_layer(spec.events, n, dx, float(header.get("x0", 0.0)))

"""Ground truth beside a log: kept off the vehicle bus, with full provenance.

A simulated log ``drive.blf`` gets ``drive.blf.truth.npz``: the full-rate drive (every
array of the Drive), the ECU-internal signals before the bus, and a JSON header with the
scenario, seed, signal chains, message schedules, the simulation time of the log's first
frame (logs are read back relative to it), the DBC's SHA-256 and package versions.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.can.dbc import dbc_path
from truckroad_sim.can.frames import DEFAULT_START, Frames
from truckroad_sim.config import to_dict
from truckroad_sim.io import atomic_write_bytes
from truckroad_sim.provenance import versions
from truckroad_sim.sensors.bus import BusSignals

__all__ = ["read_ground_truth", "truth_path", "write_ground_truth"]


def truth_path(log_path: str | Path) -> Path:
    """The sidecar file of a log: ``<log>.truth.npz``."""
    p = Path(log_path)
    return p.with_name(p.name + ".truth.npz")


def write_ground_truth(
    log_path: str | Path,
    frames: Frames,
    bus: BusSignals,
    drive: Any = None,
    *,
    start_time: float = DEFAULT_START,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write the sidecar of ``log_path`` atomically and return its path."""
    arrays: dict[str, np.ndarray] = {}
    if drive is not None:
        for f in dataclasses.fields(drive):
            v = getattr(drive, f.name)
            if isinstance(v, np.ndarray):
                arrays[f"drive.{f.name}"] = v
    for group, table in (("level", bus.level), ("pressure", bus.pressure)):
        for corner, sig in table.items():
            arrays[f"ecu.{group}.{corner}.t"] = sig.t
            arrays[f"ecu.{group}.{corner}.value"] = sig.value
    header = {
        "format": "truckroad_sim.GroundTruth/1",
        "log": Path(log_path).name,
        "first_frame_t": float(frames.t[0]) if len(frames) else None,
        "start_time_epoch_s": start_time,
        "frames": len(frames),
        "dbc": dbc_path().name,
        "dbc_sha256": hashlib.sha256(dbc_path().read_bytes()).hexdigest(),
        "broadcast": {k: to_dict(v) for k, v in bus.broadcast.items()},
        "bus_meta": bus.meta,
        "drive_meta": getattr(drive, "meta", None),
        "versions": versions(),
    } | (extra or {})
    buf = io.BytesIO()
    np.savez_compressed(buf, header=np.array(json.dumps(header, default=_plain)), **arrays)
    return atomic_write_bytes(truth_path(log_path), buf.getvalue())


def read_ground_truth(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of a sidecar (give the log or the sidecar path)."""
    p = Path(path)
    if not p.name.endswith(".truth.npz"):
        p = truth_path(p)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no ground-truth sidecar (it is written beside the log)")
    with np.load(p, allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        arrays = {k: z[k] for k in z.files if k != "header"}
    return header, arrays


def _plain(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if dataclasses.is_dataclass(o):
        return to_dict(o)
    return str(o)

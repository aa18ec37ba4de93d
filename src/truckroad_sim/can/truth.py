"""Ground truth beside a log: kept off the vehicle bus, with full provenance.

A simulated log ``drive.blf`` gets ``drive.blf.truth.npz``: the full-rate drive (every
array of the Drive), the ECU-internal signals before the bus, and a JSON header with the
scenario, seed, signal chains, message schedules, the simulation time of the log's first
frame (logs are read back relative to it), the SHA-256 of the log file it belongs to,
the DBC's SHA-256 and package versions. :func:`~truckroad_sim.can.read_log` warns when
the log beside it has other content. :func:`export_log` writes both so that no crash
leaves a log with the sidecar of another run.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from truckroad_sim.can.dbc import dbc_path
from truckroad_sim.can.frames import (
    DEFAULT_START,
    Frames,
    atomic_write_file,
    file_sha256,
    temp_beside,
    write_log,
)
from truckroad_sim.config import to_dict
from truckroad_sim.io import FileFormatError, npz_json, npz_names, read_npz
from truckroad_sim.provenance import versions
from truckroad_sim.sensors.bus import BusSignals

__all__ = ["export_log", "read_ground_truth", "truth_path", "write_ground_truth"]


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
    """Write the sidecar of the log at ``log_path`` (which must exist: its SHA-256 goes
    into the header) atomically and return its path.

    A crash between writing a log and its sidecar leaves the old sidecar beside the new
    log, which :func:`~truckroad_sim.can.read_log` then flags; :func:`export_log` avoids
    that window altogether.
    """
    log = Path(log_path)
    if not log.is_file():
        raise FileNotFoundError(f"{log}: no such log; write it before its sidecar")
    data = _sidecar_bytes(log.name, file_sha256(log), frames, bus, drive, start_time, extra)
    return atomic_write_file(truth_path(log), data)


def export_log(
    frames: Frames,
    path: str | Path,
    bus: BusSignals,
    drive: Any = None,
    *,
    channel: int = 0,
    start_time: float = DEFAULT_START,
    extra: dict[str, Any] | None = None,
) -> tuple[Path, Path]:
    """Write a log and its ground-truth sidecar so that they always belong together.

    Both are written to temporary files first; then the old sidecar is removed, the log
    renamed into place, and the sidecar renamed after it. Killed at any point, the folder
    holds the old pair, the old log alone, the new log alone, or the new pair: never a
    log with the sidecar of another run. Temporary files of killed earlier exports are
    removed.

    Returns
    -------
    log, sidecar : Path
    """
    p = Path(path)
    side = truth_path(p)
    if p.is_dir():
        raise ValueError(f"{p}: is a folder, not a log file name")
    tmp_log = temp_beside(p)
    tmp_side = temp_beside(side)
    try:
        write_log(frames, tmp_log, channel, start_time, atomic=False)
        with open(tmp_log, "rb+") as fh:
            os.fsync(fh.fileno())
        data = _sidecar_bytes(p.name, file_sha256(tmp_log), frames, bus, drive, start_time, extra)
        with open(tmp_side, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        side.unlink(missing_ok=True)  # an old sidecar must not outlive its log
        os.replace(tmp_log, p)
        os.replace(tmp_side, side)
    except BaseException:
        tmp_log.unlink(missing_ok=True)
        tmp_side.unlink(missing_ok=True)
        raise
    return p, side


def _sidecar_bytes(
    log_name: str,
    log_sha256: str,
    frames: Frames,
    bus: BusSignals,
    drive: Any,
    start_time: float,
    extra: dict[str, Any] | None,
) -> bytes:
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
        "format": "truckroad_sim.GroundTruth/2",
        "log": log_name,
        "log_sha256": log_sha256,
        "first_frame_t": float(frames.t[0]) if len(frames) else None,
        "start_time_epoch_s": start_time,
        "frames": len(frames),
        "encode_warnings": list(frames.warnings),
        "dbc": dbc_path().name,
        "dbc_sha256": hashlib.sha256(dbc_path().read_bytes()).hexdigest(),
        "broadcast": {k: to_dict(v) for k, v in bus.broadcast.items()},
        "bus_meta": bus.meta,
        "drive_meta": getattr(drive, "meta", None),
        "versions": versions(),
    } | (extra or {})
    buf = io.BytesIO()
    np.savez_compressed(buf, header=np.array(json.dumps(header, default=_plain)), **arrays)
    return buf.getvalue()


def read_ground_truth(path: str | Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Header and arrays of a sidecar (give the log or the sidecar path)."""
    p = Path(path)
    if not p.name.endswith(".truth.npz"):
        p = truth_path(p)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no ground-truth sidecar (it is written beside the log)")
    # The guarded reader: sizes checked before inflating (zip bombs), no pickles, the
    # header required; the other arrays are named at write time, so list them first.
    what = "ground-truth sidecar"
    names = [k for k in npz_names(p, what=what) if k != "header"]
    arrays = read_npz(p, ("header",), names, what=what)
    header = npz_json(arrays, "header", p)
    if not isinstance(header, dict):
        raise FileFormatError(
            f"{p}: array 'header' should be a JSON object, got {type(header).__name__}; "
            "not a sidecar written by write_ground_truth"
        )
    del arrays["header"]
    return header, arrays


def _plain(o: Any) -> Any:
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if dataclasses.is_dataclass(o):
        return to_dict(o)
    return str(o)

"""Frames: a column store of CAN frames, J1939 identifiers, and log files through python-can."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = ["Frames", "j1939_id", "pgn_of", "read_log", "write_log"]

#: Log types python-can writes and reads by suffix (``.mf4`` needs asammdf).
LOG_SUFFIXES = (".blf", ".asc", ".csv", ".log", ".trc", ".mf4")


def j1939_id(priority: int, pgn: int, source: int, destination: int | None = None) -> int:
    """29-bit J1939 identifier ``priority << 26 | PGN << 8 | SA``.

    For PDU1 groups (PF < 240) the PS byte is the ``destination`` address.
    """
    if not 0 <= priority <= 7 or not 0 <= source <= 0xFF or not 0 <= pgn <= 0x3FFFF:
        raise ValueError(f"bad J1939 id parts: priority {priority}, PGN {pgn:#x}, SA {source:#x}")
    pf = (pgn >> 8) & 0xFF
    if pf < 240:
        if destination is None:
            raise ValueError(f"PGN {pgn:#x} is PDU1 (PF {pf} < 240): give the destination address")
        pgn = (pgn & 0x3FF00) | destination
    return (priority << 26) | (pgn << 8) | source


def pgn_of(can_id: int) -> int:
    """Parameter group number of a 29-bit identifier (destination removed for PDU1)."""
    pgn = (can_id >> 8) & 0x3FFFF
    return pgn & 0x3FF00 if ((pgn >> 8) & 0xFF) < 240 else pgn


@dataclass(frozen=True, eq=False)
class Frames:
    """CAN frames as arrays, in time order.

    Attributes
    ----------
    t : ndarray of float64
        Time stamps [s].
    can_id : ndarray of uint32
        29-bit extended identifiers.
    data : ndarray of uint8, shape (n, 8)
        Payloads (J1939: always 8 bytes).
    """

    t: NDArray[np.float64]
    can_id: NDArray[np.uint32]
    data: NDArray[np.uint8]

    def __post_init__(self) -> None:
        if not (self.t.shape[0] == self.can_id.shape[0] == self.data.shape[0]):
            raise ValueError("t, can_id and data must have the same length")

    def __len__(self) -> int:
        return int(self.t.size)

    def select(self, mask: NDArray[np.bool_]) -> Frames:
        """The frames where ``mask`` is true."""
        return Frames(self.t[mask], self.can_id[mask], self.data[mask])

    def to_messages(self, channel: int | str = 0) -> list:
        """python-can ``Message`` objects (extended ids, simulated time stamps)."""
        import can

        ts, ids, rows = self.t.tolist(), self.can_id.tolist(), [bytes(r) for r in self.data]
        return [
            can.Message(timestamp=t, arbitration_id=i, is_extended_id=True, data=d, channel=channel)
            for t, i, d in zip(ts, ids, rows, strict=True)
        ]

    @classmethod
    def from_messages(cls, messages) -> Frames:
        """Collect python-can messages (extended, data frames only; shorter payloads padded
        with 0xFF as J1939 requires)."""
        t, ids, rows = [], [], []
        for m in messages:
            if m.is_error_frame or m.is_remote_frame or not m.is_extended_id:
                continue
            t.append(m.timestamp)
            ids.append(m.arbitration_id)
            rows.append(bytes(m.data).ljust(8, b"\xff")[:8])
        data = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(-1, 8).copy()
        return cls(np.asarray(t, dtype=float), np.asarray(ids, dtype=np.uint32), data)


#: Wall-clock start of simulated logs [s since the epoch]: 2009-06-01 00:00:00 UTC, the
#: thesis's measurement summer. Loggers and tools expect absolute time stamps.
DEFAULT_START = 1243814400.0


def write_log(
    frames: Frames, path: str | Path, channel: int = 0, start_time: float = DEFAULT_START
) -> Path:
    """Write frames to a log file through python-can, by suffix (.blf, .asc, .csv, .log,
    .trc, .mf4), atomically (temporary file in the same folder, then a rename).

    Frame time ``t`` is logged as ``start_time + t`` [s since the epoch].
    """
    import can

    from truckroad_sim.io import atomic_path

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise ValueError(f"{p}: unknown log type {suffix!r}; use one of {', '.join(LOG_SUFFIXES)}")
    if suffix == ".mf4":
        try:
            import asammdf  # noqa: F401
        except ImportError:
            raise ValueError(f"{p}: MF4 logs need asammdf (pip install asammdf)") from None
    with atomic_path(p) as tmp:
        shifted = Frames(frames.t + start_time, frames.can_id, frames.data)
        fast = {".blf": _blf_fast, ".asc": _asc_fast}.get(suffix)
        if not (fast and fast(shifted, str(tmp), channel)):
            with can.Logger(str(tmp)) as logger:
                for msg in shifted.to_messages(channel):
                    logger.on_message_received(msg)
    return p


# One BLF CAN_MESSAGE object: base header, header v1 (nanosecond time) and CAN_MSG, the
# layout python-can's BLFWriter packs with struct (48 bytes, no padding).
_BLF_CAN_MESSAGE = np.dtype(
    [
        ("signature", "S4"),
        ("header_size", "<u2"),
        ("header_version", "<u2"),
        ("object_size", "<u4"),
        ("object_type", "<u4"),
        ("flags", "<u4"),
        ("client_index", "<u2"),
        ("object_version", "<u2"),
        ("timestamp", "<u8"),
        ("channel", "<u2"),
        ("msg_flags", "u1"),
        ("dlc", "u1"),
        ("can_id", "<u4"),
        ("data", "u1", (8,)),
    ]
)


def _blf_fast(frames: Frames, path: str, channel: int) -> bool:
    """Write BLF through python-can's BLFWriter, packing the message objects with numpy.

    python-can builds one ``Message`` and several ``struct.pack`` calls per frame (about
    4 us); here the same bytes are packed for all frames at once and handed to the
    writer's container buffer, which compresses and writes them as usual. Returns False
    (caller falls back to the per-message path) if the writer lacks the expected internals.
    """
    import can

    writer = can.BLFWriter(path)
    needed = ("_buffer", "_buffer_size", "_flush", "max_container_size", "object_count")
    if not all(hasattr(writer, a) for a in needed) or _BLF_CAN_MESSAGE.itemsize != 48:
        writer.stop()
        return False
    try:
        n = len(frames)
        if n:
            start = int(frames.t[0] * 1000) / 1000  # python-can truncates to milliseconds
            rec = np.zeros(n, dtype=_BLF_CAN_MESSAGE)
            rec["signature"] = b"LOBJ"
            rec["header_size"] = 32
            rec["header_version"] = 1
            rec["object_size"] = 48
            rec["object_type"] = 1  # CAN_MESSAGE
            rec["flags"] = 2  # TIME_ONE_NANS
            rec["timestamp"] = np.maximum(((frames.t - start) * 1e9).astype(np.int64), 0)
            rec["channel"] = channel + 1  # BLF channels count from 1, as python-can writes
            rec["dlc"] = 8
            rec["can_id"] = frames.can_id.astype(np.uint32) | np.uint32(0x80000000)  # extended
            rec["data"] = frames.data
            blob = rec.tobytes()
            writer.start_timestamp = start
            writer.stop_timestamp = float(frames.t[-1])
            size = writer.max_container_size
            for k in range(0, len(blob), size):
                chunk = blob[k : k + size]
                writer._buffer.append(chunk)
                writer._buffer_size += len(chunk)
                if writer._buffer_size >= size:
                    writer._flush()
            writer.object_count += n
    finally:
        writer.stop()
    return True


def _asc_fast(frames: Frames, path: str, channel: int) -> bool:
    """Write ASC through python-can's ASCWriter with the data lines formatted in bulk.

    The writer writes its header, trigger block and footer as usual (the first frame goes
    through its ``log_event``); the other lines are formatted exactly as its
    ``on_message_received`` formats an extended data frame received on ``channel + 1``,
    without building a ``Message`` per frame. Returns False if the writer lacks the
    expected internals (the caller then writes message by message).
    """
    import can

    writer = can.ASCWriter(path)
    if not all(hasattr(writer, a) for a in ("header_written", "started", "file", "log_event")):
        writer.stop()
        return False
    try:
        n = len(frames)
        if n:
            ch = channel + 1  # ASC channels count from 1, as python-can writes
            ids = [f"{i:X}x" for i in frames.can_id.tolist()]
            blob = frames.data.tobytes()
            hexes = [blob[8 * k : 8 * k + 8].hex(" ").upper() for k in range(n)]
            writer.log_event(f"{ch}  {ids[0]:<15} {'Rx':<4} d 8 {hexes[0]}", float(frames.t[0]))
            rel = (frames.t - writer.started).tolist()
            writer.file.write(
                "".join(
                    f"{t: 9.6f} {ch}  {i:<15} Rx   d 8 {h}\n"
                    for t, i, h in zip(rel[1:], ids[1:], hexes[1:], strict=True)
                )
            )
            writer.last_timestamp = float(frames.t[-1])
    finally:
        writer.stop()
    return True


def read_log(path: str | Path) -> Frames:
    """Read any log python-can reads (by suffix) into :class:`Frames`, in time order.

    Time stamps are returned relative to the first frame of the log [s], whatever the
    format stores (BLF absolute, ASC relative to its trigger block, CSV as written): the
    one convention every format supports exactly. The ground-truth sidecar of a
    simulated log records the simulation time of that first frame.
    """
    import can

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such CAN log")
    try:
        frames = Frames.from_messages(can.LogReader(str(p)))
    except Exception as exc:
        raise ValueError(f"{p}: cannot read as a CAN log: {exc}") from exc
    if len(frames) == 0:
        raise ValueError(f"{p}: the log holds no extended data frames")
    order = np.argsort(frames.t, kind="stable")
    t = frames.t[order]
    return Frames(t - t[0], frames.can_id[order], frames.data[order])

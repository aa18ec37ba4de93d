"""Frames: a column store of CAN frames, J1939 identifiers, and log files through python-can.

Reading is forgiving and says what it did: frames that are not J1939 data frames (error,
remote, 11-bit, CAN FD) are counted, a damaged record ends the read with a warning and
the frames before it, a BLF whose header promises more objects than it holds is reported
as truncated, and a ground-truth sidecar written for another log is flagged. Each such
finding is a :class:`CanLogWarning` (also kept in :attr:`Frames.warnings`), not an error:
the frames that are there are valid, and a logger that lost power mid-drive leaves just
such a file.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import io
import math
import re
import warnings as _warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

# One naming and one cleanup of temporaries for every writer of the project: a log's
# temporary is io's (``.<name>.<pid>.<random>.tmp<suffix>``).
from truckroad_sim.io import atomic_path as atomic_log_path
from truckroad_sim.io import atomic_write_bytes as atomic_write_file
from truckroad_sim.io import clean_stale_temporaries as clean_stale_temps
from truckroad_sim.io import file_sha256, temp_beside

__all__ = [
    "CanLogWarning",
    "Frames",
    "atomic_log_path",
    "atomic_write_file",
    "clean_stale_temps",
    "file_sha256",
    "j1939_id",
    "parse_asc_date",
    "pgn_of",
    "read_log",
    "temp_beside",
    "write_log",
]


class CanLogWarning(UserWarning):
    """A CAN log was read, but not all of it, or it does not match its sidecar; or frames
    were encoded with values they cannot carry (sent as not available, or saturated)."""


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


def pgn_of(can_id: ArrayLike) -> Any:
    """Parameter group number of a 29-bit identifier (destination removed for PDU1): an
    int for an int, an int64 array for an array of identifiers."""
    ids = np.asarray(can_id, dtype=np.int64)
    pgn = (ids >> 8) & 0x3FFFF
    out = np.where(((pgn >> 8) & 0xFF) < 240, pgn & 0x3FF00, pgn)
    return int(out) if out.ndim == 0 else out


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
    channel : ndarray of int16, optional
        Bus channel per frame, counted from 0 as python-can does (-1 where the log does
        not say); None when the format has no channels (CSV).
    skipped : dict of str to int
        Frames the reader left out, by kind (``"error frames"``, ``"remote frames"``,
        ``"11-bit frames"``, ``"CAN FD frames"``, and from damaged records ``"frames with
        an invalid identifier"``, ``"frames without a valid time"``).
    warnings : tuple of str
        What the reader found wrong with the log (truncation, damage, sidecar mismatch),
        or, for encoded frames, what the encoder could not send as it was.
    start_epoch : float, optional
        Absolute time of ``t = 0`` [s since the epoch], where the log stores it.
    """

    t: NDArray[np.float64]
    can_id: NDArray[np.uint32]
    data: NDArray[np.uint8]
    channel: NDArray[np.int16] | None = None
    skipped: dict[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    start_epoch: float | None = None

    def __post_init__(self) -> None:
        n = self.t.shape[0]
        if not (n == self.can_id.shape[0] == self.data.shape[0]):
            raise ValueError("t, can_id and data must have the same length")
        if self.channel is not None and self.channel.shape[0] != n:
            raise ValueError("channel must have one entry per frame")

    def __len__(self) -> int:
        return int(self.t.size)

    def select(self, mask: NDArray[np.bool_]) -> Frames:
        """The frames where ``mask`` is true (read counts and warnings kept)."""
        ch = None if self.channel is None else self.channel[mask]
        return Frames(
            self.t[mask],
            self.can_id[mask],
            self.data[mask],
            ch,
            dict(self.skipped),
            self.warnings,
            self.start_epoch,
        )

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
        """Collect python-can messages: classic CAN data frames with 29-bit identifiers
        (J1939), shorter payloads padded with 0xFF as J1939 requires. Error, remote, 11-bit
        and CAN FD frames are left out and counted in :attr:`skipped`."""
        t, ids, rows, chans = [], [], [], []
        skipped = dict.fromkeys(_SKIP_KINDS, 0)
        for m in messages:
            kind = _skip_kind(m)
            if kind:
                skipped[kind] += 1
                continue
            t.append(float(m.timestamp))
            ids.append(m.arbitration_id)
            rows.append(bytes(m.data).ljust(8, b"\xff")[:8])
            ch = m.channel
            chans.append(ch if isinstance(ch, int) and 0 <= ch < 0x7FFF else -1)
        data = np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(-1, 8).copy()
        channel = np.asarray(chans, dtype=np.int16)
        return cls(
            np.asarray(t, dtype=float),
            np.asarray(ids, dtype=np.uint32),
            data,
            None if channel.size and np.all(channel < 0) else channel,
            {k: v for k, v in skipped.items() if v},
        )


_SKIP_KINDS = (
    "error frames",
    "remote frames",
    "CAN FD frames",
    "11-bit frames",
    "frames with an invalid identifier",
    "frames without a valid time",
)


def _skip_kind(m) -> str | None:
    if m.is_error_frame:
        return "error frames"
    if m.is_remote_frame:
        return "remote frames"
    if m.is_fd:
        return "CAN FD frames"  # J1939 here is classic CAN (J1939-21)
    if not m.is_extended_id:
        return "11-bit frames"
    if not 0 <= m.arbitration_id <= 0x1FFFFFFF:  # a damaged record
        return "frames with an invalid identifier"
    if not math.isfinite(m.timestamp):
        return "frames without a valid time"
    return None


#: Wall-clock start of simulated logs [s since the epoch]: 2009-06-01 00:00:00 UTC, the
#: thesis's measurement summer. Loggers and tools expect absolute time stamps.
DEFAULT_START = 1243814400.0


def write_log(
    frames: Frames,
    path: str | Path,
    channel: int = 0,
    start_time: float = DEFAULT_START,
    *,
    atomic: bool = True,
) -> Path:
    """Write frames to a log file through python-can, by suffix (.blf, .asc, .csv, .log,
    .trc, .mf4), atomically (temporary file in the same folder, then a rename).

    Frame time ``t`` is logged as ``start_time + t`` [s since the epoch]. Temporary files
    that earlier writes of the same log left behind when they were killed are removed
    first (:func:`truckroad_sim.io.clean_stale_temporaries`). ``atomic=False`` writes
    ``path`` directly (for a caller that manages its own temporary file, such as
    :func:`~truckroad_sim.can.truth.export_log`).
    """
    import can

    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in LOG_SUFFIXES:
        raise ValueError(f"{p}: unknown log type {suffix!r}; use one of {', '.join(LOG_SUFFIXES)}")
    if suffix == ".mf4":
        try:
            import asammdf  # noqa: F401
        except ImportError:
            raise ValueError(f"{p}: MF4 logs need asammdf (pip install asammdf)") from None
    if p.is_dir():
        raise ValueError(f"{p}: is a folder, not a log file name")
    shifted = Frames(frames.t + start_time, frames.can_id, frames.data)
    with atomic_log_path(p) if atomic else contextlib.nullcontext(p) as tmp:
        if suffix == ".asc":
            _write_asc(shifted, tmp, channel)
        elif not (suffix == ".blf" and _blf_fast(shifted, str(tmp), channel)):
            with can.Logger(str(tmp)) as logger:
                for msg in shifted.to_messages(channel):
                    logger.on_message_received(msg)
    return p


# Temporary files of this module carry the writer's process id, so a later write can tell
# the leftovers of a killed writer (process gone) from a write in progress.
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


_DAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")
_MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def _asc_date(epoch_ms: int) -> str:
    """ASC header date of an absolute time in whole milliseconds, local time as Vector
    tools and python-can write it, with the milliseconds zero-padded to three digits
    (python-can 4.x writes 27 ms as ".27", which every reader takes as 270 ms)."""
    d = _dt.datetime.fromtimestamp(epoch_ms // 1000)
    return (
        f"{_DAYS[d.weekday()]} {_MONTHS[d.month - 1]} {d.day:02d} "
        f"{d:%H:%M:%S}.{epoch_ms % 1000:03d} {d.year}"
    )


def _write_asc(frames: Frames, path: Path, channel: int) -> None:
    """Write an ASC log in python-can's layout, formatted in bulk.

    The lines are what python-can's ``ASCWriter`` writes for extended data frames
    received on ``channel + 1`` (ASC channels count from 1), with two differences that
    make the file exact and reproducible: the header and trigger-block dates carry
    zero-padded milliseconds, and both are the log's start (the first frame's absolute
    time, truncated to the millisecond the date can hold), not the wall clock of writing;
    frame times are relative to that date, so the first frame's absolute time reads back
    to the microsecond.
    """
    n = len(frames)
    start_ms = math.floor(float(frames.t[0]) * 1000) if n else 0
    date = _asc_date(start_ms)
    ch = channel + 1
    ids = [f"{i:X}x" for i in frames.can_id.tolist()]
    blob = frames.data.tobytes()
    rel = (frames.t - start_ms / 1000).tolist()
    lines = [
        f"date {date}\n",
        "base hex  timestamps absolute\n",
        "internal events logged\n",
        f"Begin Triggerblock {date}\n",
        f"{0.0: 9.6f} Start of measurement\n",
    ]
    lines += [
        f"{t: 9.6f} {ch}  {i:<15} Rx   d 8 {blob[8 * k : 8 * k + 8].hex(' ').upper()}\n"
        for k, (t, i) in enumerate(zip(rel, ids, strict=True))
    ]
    lines.append("End TriggerBlock\n")
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write("".join(lines))


_TRIGGER_RE = re.compile(r"^\s*Begin\s+Triggerblock\s+(?P<date>.+?)\s*$", re.IGNORECASE)
_ASC_DATE_RE = re.compile(
    r"^\w+\s+(?P<mon>\w+)\s+(?P<day>\d{1,2})\s+(?P<h>\d{1,2}):(?P<m>\d{2}):(?P<s>\d{2})"
    r"(?:\.(?P<ms>\d{1,3}))?\s*(?P<ampm>[AP]M)?\s+(?P<year>\d{4})$",
    re.IGNORECASE,
)
_MONTH_NO = {m.lower(): k + 1 for k, m in enumerate(_MONTHS)} | {
    "mär": 3,
    "mai": 5,
    "okt": 10,
    "dez": 12,
}


def parse_asc_date(text: str) -> float:
    """Absolute time [s since the epoch, local time] of an ASC header date.

    The millisecond field is read as a count of milliseconds, not a decimal fraction:
    Vector tools always write three digits (where both readings agree), and python-can
    4.x writes fewer for values under 100 ms (27 ms as ".27"), which only this reading
    gets right.

    Raises
    ------
    ValueError
        If ``text`` is not an ASC date.
    """
    m = _ASC_DATE_RE.match(text.strip())
    if not m or (m["mon"].lower()[:3] not in _MONTH_NO and m["mon"].lower() not in _MONTH_NO):
        raise ValueError(f"not an ASC date: {text!r}")
    month = _MONTH_NO.get(m["mon"].lower()[:3], _MONTH_NO.get(m["mon"].lower()))
    hour = int(m["h"])
    if m["ampm"]:
        hour = hour % 12 + (12 if m["ampm"].upper() == "PM" else 0)
    d = _dt.datetime(int(m["year"]), month, int(m["day"]), hour, int(m["m"]), int(m["s"]))
    return d.timestamp() + int(m["ms"] or 0) / 1000


def _asc_trigger_time(path: Path) -> float | None:
    """Absolute time of the first trigger block of an ASC file (None if it has none)."""
    with (
        contextlib.suppress(OSError, UnicodeDecodeError, ValueError, OverflowError),
        open(path, encoding="latin-1") as fh,
    ):
        for _, line in zip(range(200), fh, strict=False):
            m = _TRIGGER_RE.match(line)
            if m:
                return parse_asc_date(m["date"])
    return None


_ASC_BASE_RE = re.compile(r"^\s*base\s+(hex|dec)\s+timestamps\s+(absolute|relative)", re.I)
_ASC_STAMP_RE = re.compile(r"^(\s*)(\d+(?:\.\d*)?)(?=\s|$)")


def _asc_relative(path: Path) -> bool:
    """Whether the ASC header says ``timestamps relative`` (each event's time counts from
    the event before it, as Vector tools write it when so configured)."""
    with (
        contextlib.suppress(OSError, UnicodeDecodeError),
        open(path, encoding="latin-1") as fh,
    ):
        for _, line in zip(range(50), fh, strict=False):
            m = _ASC_BASE_RE.match(line)
            if m:
                return m[2].lower() == "relative"
    return False


def _asc_absolute_text(path: Path) -> str:
    """The ASC file with relative time stamps summed up to absolute ones.

    python-can's reader takes every time stamp as absolute whatever the header says. Each
    event line of the file counts, also those python-can does not return (start of
    measurement, bus statistics, status): its time is part of the sum. Summed in whole
    nanoseconds, so a long log does not accumulate rounding.
    """
    out, total, body = [], 0, False
    with open(path, encoding="latin-1") as fh:
        for line in fh:
            if not body:
                m = _ASC_BASE_RE.match(line)
                if m:
                    line = line[: m.start(2)] + "absolute" + line[m.end(2) :]
                body = _TRIGGER_RE.match(line) is not None
                out.append(line)
                continue
            m = _ASC_STAMP_RE.match(line)
            if m:
                whole, _, frac = m[2].partition(".")
                total += int(whole) * 10**9 + int((frac + "000000000")[:9])
                line = f"{m[1]}{total // 10**9}.{total % 10**9:09d}{line[m.end(2) :]}"
            out.append(line)
    return "".join(out)


def _asc_complete(path: Path) -> bool:
    """Whether the ASC file ends with its ``End TriggerBlock`` line."""
    with contextlib.suppress(OSError), open(path, "rb") as fh:
        fh.seek(max(0, path.stat().st_size - 256))
        return b"end triggerblock" in fh.read().lower()
    return False


_BLF_HEADER_SIZE = 144


def _blf_header_counts(path: Path) -> tuple[int, int] | None:
    """``(file size, object count)`` the BLF header promises, or None."""
    import struct

    with contextlib.suppress(OSError, struct.error):
        with open(path, "rb") as fh:
            head = fh.read(_BLF_HEADER_SIZE)
        if head[:4] != b"LOGG":
            return None
        from can.io.blf import FILE_HEADER_STRUCT  # signature, sizes, counts, start, stop

        fields = FILE_HEADER_STRUCT.unpack_from(head)
        return int(fields[10]), int(fields[12])
    return None


#: Peak memory of :func:`read_log` per frame [bytes] (python-can ``Message`` objects,
#: then the arrays; measured 423-430 B for BLF, ASC and CSV).
READ_BYTES_PER_FRAME = 500
#: Bytes of the smallest frame object in an inflated BLF container (CAN_MESSAGE: 16 + 16
#: header bytes, 16 of message).
_BLF_FRAME_BYTES = 48
#: Bytes of the shortest text line of one frame (ASC about 63, CSV 47, TRC and candump
#: similar).
_TEXT_FRAME_BYTES = 40
#: Largest inflated BLF container [bytes]: loggers write containers of about 128 kB
#: (python-can 128 KiB); one that inflates beyond this is a zip bomb, not a log.
BLF_CONTAINER_LIMIT = 64 * 2**20


def _check_log_size(p: Path, suffix: str) -> _BlfObjectCounter | None:
    """Refuse a log whose frames would not fit in memory, before python-can reads it.
    For a BLF, returns its objects counted by type."""
    from truckroad_sim.limits import check_memory

    counter = None
    if suffix == ".blf":
        counter = _BlfObjectCounter()
        n = _blf_inflated_bytes(p, counter) // _BLF_FRAME_BYTES
    elif suffix == ".mf4":  # asammdf reads its own way
        return None
    else:
        n = p.stat().st_size // _TEXT_FRAME_BYTES
    check_memory(
        n * READ_BYTES_PER_FRAME,
        f"{p}: reading a log of up to {n} frames",
        "read a shorter log (split it with python-can's can.logconvert, or by time)",
    )
    return counter


#: BLF object types python-can's reader returns (CAN_MESSAGE, CAN_ERROR_EXT,
#: CAN_MESSAGE2, CAN_FD_MESSAGE, CAN_FD_MESSAGE_64); loggers also write others (APP_TEXT
#: metadata, CAN_STATISTIC, driver errors, markers), which it passes over.
_BLF_READ_TYPES = frozenset({1, 73, 86, 100, 101})


class _BlfObjectCounter:
    """Counts the objects in the inflated stream of a BLF's containers, by type.

    An object may continue in the next container; between objects there may be up to
    4 bytes of padding (python-can looks for the next ``LOBJ`` within 8 bytes). A stream
    that does not parse stops the count (``broken``).
    """

    def __init__(self) -> None:
        self.types: dict[int, int] = {}
        self.broken = False
        self._buf = bytearray()

    def feed(self, chunk: bytes) -> None:
        import struct

        if self.broken:
            return
        buf = self._buf
        buf += chunk
        pos = 0
        while True:
            i = buf.find(b"LOBJ", pos, pos + 8)
            if i < 0:
                self.broken = len(buf) - pos >= 8
                break
            if len(buf) < i + 16:
                break
            size, kind = struct.unpack_from("<LL", buf, i + 8)
            if not 16 <= size <= 2**20:  # no frame object is larger than 1 MiB
                self.broken = True
                break
            if len(buf) < i + size:
                break
            self.types[kind] = self.types.get(kind, 0) + 1
            pos = i + size
        del buf[:pos]

    @property
    def count(self) -> int:
        """Objects counted."""
        return sum(self.types.values())


def _blf_inflated_bytes(path: Path, counter: _BlfObjectCounter | None = None) -> int:
    """Total size of a BLF's objects with every container inflated [bytes], counted in
    1 MiB pieces without keeping them: python-can inflates a container whole, so a
    container that claims 128 kB and inflates to gigabytes must be refused first.
    ``counter`` is fed the inflated stream, to count the objects by type.

    Raises
    ------
    ValueError
        For a container that inflates beyond :data:`BLF_CONTAINER_LIMIT`.
    """
    import struct
    import zlib

    from can.io.blf import LOG_CONTAINER, OBJ_HEADER_BASE_STRUCT, ZLIB_DEFLATE

    total = 0
    with open(path, "rb") as fh:
        head = fh.read(8)
        if head[:4] != b"LOGG":
            return 0
        fh.seek(struct.unpack_from("<L", head, 4)[0])
        while True:
            base = fh.read(OBJ_HEADER_BASE_STRUCT.size)
            if len(base) < OBJ_HEADER_BASE_STRUCT.size:
                break
            signature, _, _, obj_size, obj_type = OBJ_HEADER_BASE_STRUCT.unpack(base)
            if signature != b"LOBJ" or obj_size < OBJ_HEADER_BASE_STRUCT.size:
                break  # damaged: the reader reports it
            body = fh.read(obj_size - OBJ_HEADER_BASE_STRUCT.size)
            fh.read(obj_size % 4)
            if obj_type != LOG_CONTAINER or len(body) < 16:
                total += obj_size
                continue
            if struct.unpack_from("<H", body)[0] != ZLIB_DEFLATE:
                total += len(body) - 16
                if counter is not None:
                    counter.feed(body[16:])
                continue
            inflater, rest, size = zlib.decompressobj(), body[16:], 0
            try:
                while rest:
                    piece = inflater.decompress(rest, 2**20)
                    size += len(piece)
                    if counter is not None:
                        counter.feed(piece)
                    rest = inflater.unconsumed_tail
                    if size > BLF_CONTAINER_LIMIT:
                        raise ValueError(
                            f"{path}: a BLF container of {len(body)} bytes inflates beyond "
                            f"{BLF_CONTAINER_LIMIT // 2**20} MiB (loggers write about 128 kB); "
                            "refused as a likely zip bomb"
                        )
            except zlib.error:
                if counter is not None:
                    counter.broken = True
                # damaged: the reader reports it
            total += size
    return total


@contextlib.contextmanager
def _text_reader_complaints():
    """The warnings python-can's TRC reader logs for lines it skips (its own message, the
    line quoted), collected instead of printed."""
    import logging

    found: list[str] = []

    class _Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            if record.levelno >= logging.WARNING:
                found.append(" ".join(record.getMessage().split())[:120])

    log = logging.getLogger("can.io.trc")
    handler, propagate = _Keep(), log.propagate
    log.addHandler(handler)
    log.propagate = False
    try:
        yield found
    finally:
        log.removeHandler(handler)
        log.propagate = propagate


def _collect(reader) -> tuple[Frames, int, str | None]:
    """Frames of a python-can reader, the number of objects it yielded, and the error that
    ended the read early (None if it read to the end)."""
    messages = []
    error = None
    it = iter(reader)
    while True:
        try:
            messages.append(next(it))
        except StopIteration:
            break
        except Exception as exc:  # a damaged record: keep what came before it
            error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
            break
    with contextlib.suppress(Exception):
        reader.stop()
    return Frames.from_messages(messages), len(messages), error


def read_log(path: str | Path) -> Frames:
    """Read any log python-can reads (by suffix) into :class:`Frames`, in time order.

    Time stamps are returned relative to the first frame of the log [s], whatever the
    format stores (BLF absolute, ASC relative to its trigger block, CSV as written): the
    one convention every format supports exactly; :attr:`Frames.start_epoch` keeps the
    absolute time of that first frame where the format stores it. The ground-truth
    sidecar of a simulated log records the simulation time of that first frame.

    A log that is truncated or damaged part-way gives the frames before the damage and a
    :class:`CanLogWarning` with the counts (also in :attr:`Frames.warnings`); so does a
    sidecar beside the log that was written for different log content.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file cannot be read as a CAN log at all, or holds no J1939 data frames;
        the message names the file. Also for a BLF container that inflates beyond
        :data:`BLF_CONTAINER_LIMIT` (a zip bomb).
    ResourceLimitError
        If the log's frames would need more memory than
        :func:`truckroad_sim.limits.max_memory_bytes` (:data:`READ_BYTES_PER_FRAME` each).
    """
    import can

    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such CAN log")
    suffix = p.suffix.lower()
    objects = _check_log_size(p, suffix)
    if p.stat().st_size == 0:
        raise ValueError(f"{p}: empty file (0 bytes); a CAN log holds at least a header")
    try:
        if suffix == ".asc" and _asc_relative(p):
            reader = can.ASCReader(io.StringIO(_asc_absolute_text(p)))
        else:
            reader = can.LogReader(str(p))
    except Exception as exc:
        raise ValueError(f"{p}: cannot read as a CAN log: {_why(exc)}") from None
    with _text_reader_complaints() as complaints:
        frames, n_objects, error = _collect(reader)
    if suffix == ".trc" and frames.channel is not None:
        # PEAK numbers buses from 1 and python-can's TRC reader passes that number on
        # (its writer adds 1 to a 0-based channel); BLF and ASC readers count from 0
        frames = dataclasses.replace(
            frames, channel=np.where(frames.channel > 0, frames.channel - 1, -1).astype(np.int16)
        )
    notes: list[str] = []
    if error is not None:
        if n_objects == 0:
            raise ValueError(f"{p}: cannot read as a CAN log: {error}")
        notes.append(
            f"{p}: damaged after {n_objects} records ({error}); the {len(frames)} frames "
            "before the damage are kept"
        )
    if suffix == ".blf":
        counts = _blf_header_counts(p)
        if counts is not None:
            size, promised = counts
            actual = p.stat().st_size
            if actual < size:
                notes.append(
                    f"{p}: truncated BLF: {actual} of {size} bytes, {n_objects} of the "
                    f"{promised} objects its header counts were read"
                )
            elif n_objects < promised and not _blf_all_accounted(objects, promised, n_objects):
                notes.append(
                    f"{p}: its BLF header counts {promised} objects, {n_objects} were read "
                    "(the rest are damaged or of types python-can skips)"
                )
    elif complaints:
        # python-can's text readers log a line they cannot parse and go on: the last line
        # of a cut file, or a damaged one
        notes.append(
            f"{p}: {len(complaints)} line(s) could not be read as frames ({complaints[0]}); "
            f"truncated or damaged; {len(frames)} frames read"
        )
    if suffix == ".asc" and not _asc_complete(p):
        notes.append(f"{p}: truncated ASC (no 'End TriggerBlock' line); {len(frames)} frames read")
    if len(frames) == 0:
        skipped = ", ".join(f"{v} {k}" for k, v in frames.skipped.items()) or "nothing"
        raise ValueError(
            f"{p}: the log holds no J1939 frames (29-bit classic CAN data frames); "
            f"read {skipped}" + (f"; {notes[0]}" if notes else "")
        )
    order = np.argsort(frames.t, kind="stable")
    t = frames.t[order]
    t0 = float(t[0])
    if suffix == ".asc":
        trigger = _asc_trigger_time(p)
        start_epoch = None if trigger is None else trigger + t0
    elif suffix in (".blf", ".csv", ".log") and t0 > 1e8:  # absolute time stamps
        start_epoch = t0
    else:
        start_epoch = None
    notes += _sidecar_mismatch(p)
    for note in notes:
        _warnings.warn(note, CanLogWarning, stacklevel=2)
    return Frames(
        t - t0,
        frames.can_id[order],
        frames.data[order],
        None if frames.channel is None else frames.channel[order],
        frames.skipped,
        tuple(notes),
        start_epoch,
    )


def _blf_all_accounted(objects: _BlfObjectCounter | None, promised: int, read: int) -> bool:
    """Whether a BLF holds all the objects its header counts, and python-can returned every
    one of the types it reads: the others (metadata, statistics) are no loss."""
    if objects is None or objects.broken or objects.count != promised:
        return False
    return read == sum(n for k, n in objects.types.items() if k in _BLF_READ_TYPES)


def _why(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__


def _sidecar_mismatch(log: Path) -> list[str]:
    """A warning if the log's ground-truth sidecar was written for other log content."""
    from truckroad_sim.io import npz_json, read_npz

    side = log.with_name(log.name + ".truth.npz")  # can.truth.truth_path (truth imports us)
    if not side.is_file():
        return []
    try:
        # the guarded reader: only the header is inflated, after the zip-bomb check
        header = npz_json(read_npz(side, ("header",), what="ground-truth sidecar"), "header", side)
        recorded = header.get("log_sha256")
    except Exception as exc:
        return [f"{side}: the ground-truth sidecar cannot be read ({_why(exc)})"]
    if recorded is None:
        return [f"{side}: the sidecar records no log hash; cannot check it belongs to {log.name}"]
    actual = file_sha256(log)
    if actual != recorded:
        return [
            f"{side}: written for a different {log.name} (sha256 {recorded[:12]}..., the log "
            f"is {actual[:12]}...); its ground truth does not belong to these frames"
        ]
    return []

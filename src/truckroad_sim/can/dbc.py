"""The shipped J1939 DBC and vectorised packing and unpacking of its messages.

cantools reads the DBC (the single source of layouts and scaling); packing and
unpacking here work on whole arrays of frames at once with the same definitions, so an
hour of bus traffic encodes in milliseconds. J1939 conventions (Digital Annex):

* Intel byte order, ``raw = round((phys - offset) / scale)``;
* parameters of 8 bits or more: raw above ``0xFA``, ``0xFAFF``, ... is error
  (``0xFB00-0xFEFF`` for 16 bits) or not available (``0xFF00-0xFFFF``);
* 2-bit status: 2 = error, 3 = not available; 4-bit: 14 = error, 15 = not available;
* unused bits are sent as 1; a value that is not available (NaN here) is sent as all 1s;
* simple multiplexing (VW: AxleLocation selects whose AxleWeight a frame carries): a
  multiplexed signal is packed only into the frames of its multiplexer value (its bits are
  all 1s in the others) and decodes to NaN in them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "PGN_MASK",
    "SignalLayout",
    "dbc_path",
    "declared_schedule",
    "layouts",
    "load_database",
    "pack",
    "unpack",
]

#: cantools frame-id mask that matches J1939 parameter groups regardless of source address.
PGN_MASK = 0x03FFFF00


def dbc_path() -> Path:
    """Path of the shipped DBC file."""
    return Path(str(files("truckroad_sim.can") / "truckroad_j1939.dbc"))


@cache
def load_database():
    """The shipped DBC as a cantools database (frame ids matched with :data:`PGN_MASK`)."""
    import cantools

    return cantools.database.load_file(str(dbc_path()), frame_id_mask=PGN_MASK)


def declared_schedule(message: str) -> tuple[float | None, bool]:
    """How the DBC says ``message`` goes on the bus.

    Returns
    -------
    cycle_time : float or None
        Broadcast period [s] (``GenMsgCycleTime``); None for a message that is not
        broadcast on its own.
    requestable : bool
        Whether the sender answers a J1939 Request for it (``GenMsgRequestable``).
    """
    msg = load_database().get_message_by_name(message)
    attr = msg.dbc.attributes.get("GenMsgRequestable") if msg.dbc else None
    cycle = msg.cycle_time
    return (cycle / 1000.0 if cycle else None), bool(attr is not None and attr.value)


@dataclass(frozen=True)
class SignalLayout:
    """Where one signal sits in an 8-byte J1939 frame and how it scales.

    Attributes
    ----------
    name : str
        Signal name in the DBC.
    start, length : int
        Start bit (Intel, LSB first) and length [bits].
    scale, offset : float
        ``phys = raw * scale + offset``.
    unit : str
        Physical unit of the DBC.
    decimals : int
        Decimal places that represent ``scale`` exactly (decoded values are rounded to them).
    multiplexer : bool
        The message's multiplexer switch (its value selects the multiplexed signals).
    mux_id : int or None
        For a multiplexed signal, the multiplexer value of the frames that carry it.
    """

    name: str
    start: int
    length: int
    scale: float
    offset: float
    unit: str
    decimals: int
    multiplexer: bool = False
    mux_id: int | None = None

    @property
    def mask(self) -> int:
        """All ones of the signal's length."""
        return (1 << self.length) - 1

    @property
    def max_valid(self) -> int:
        """Largest raw value that is a valid measurement (J1939 ranges)."""
        if self.length == 2:
            return 1
        if self.length == 4:
            return 13
        if self.length >= 8:
            return self.mask - 5 * (1 << (self.length - 8))  # 0xFA, 0xFAFF, 0xFAFFFF...
        return self.mask


def _decimals(scale: float) -> int:
    for d in range(13):
        if math.isclose(round(scale, d), scale, rel_tol=0, abs_tol=1e-15):
            return d
    return 12


@cache
def layouts(message: str) -> tuple[SignalLayout, ...]:
    """Signal layouts of a DBC message, by message name."""
    msg = load_database().get_message_by_name(message)
    out = []
    for s in msg.signals:
        if s.byte_order != "little_endian" or s.is_signed:
            raise ValueError(f"{message}.{s.name}: only unsigned Intel signals are supported")
        scale = float(s.scale)
        ids = s.multiplexer_ids or []
        if len(ids) > 1:
            raise ValueError(f"{message}.{s.name}: one multiplexer value per signal is supported")
        out.append(
            SignalLayout(
                s.name,
                s.start,
                s.length,
                scale,
                float(s.offset),
                s.unit or "",
                _decimals(scale),
                bool(s.is_multiplexer),
                int(ids[0]) if ids else None,
            )
        )
    return tuple(out)


def _mux(lays: tuple[SignalLayout, ...]) -> SignalLayout | None:
    return next((s for s in lays if s.multiplexer), None)


def _raw(s: SignalLayout, v: NDArray[np.float64]) -> tuple[NDArray[np.uint64], NDArray]:
    """Raw values of ``s`` (all 1s where not finite) and where they saturated."""
    v = np.asarray(v, dtype=float)
    finite = np.isfinite(v)
    r = np.round((np.where(finite, v, 0.0) - s.offset) / s.scale)
    bad = finite & ((r < 0) | (r > s.max_valid))
    r = np.clip(r, 0, s.max_valid)
    return np.where(finite, r, s.mask).astype(np.uint64), bad


def pack(message: str, values: dict[str, NDArray[np.float64]], n: int) -> tuple[NDArray, int]:
    """Pack physical values of ``n`` frames of ``message`` into data bytes.

    Parameters
    ----------
    message : str
        Message name in the DBC.
    values : dict of str to ndarray
        Physical values (DBC units) per signal, length ``n``. Missing signals and NaN
        values are sent as not available; values outside the valid range saturate.
    n : int
        Number of frames.

    Returns
    -------
    data : ndarray of uint8, shape (n, 8)
    saturated : int
        How many values were outside the valid range.
    """
    lays = layouts(message)
    unknown = set(values) - {s.name for s in lays}
    if unknown:
        raise KeyError(f"{message} has no signal(s) {sorted(unknown)}; see the DBC {dbc_path()}")
    mux = _mux(lays)
    mux_raw = None
    if mux is not None:
        if any(s.mux_id is not None and s.name in values for s in lays) and mux.name not in values:
            raise KeyError(
                f"{message}: multiplexed signal(s) given without the multiplexer {mux.name}"
            )
        mux_raw = _raw(mux, values[mux.name])[0] if mux.name in values else None
    used = 0
    for s in lays:
        if s.mux_id is None:  # multiplexed bits stay 1 in frames that carry none of them
            used |= s.mask << s.start
    word = np.full(n, (~used) & 0xFFFFFFFFFFFFFFFF, dtype=np.uint64)  # unused bits = 1
    saturated = 0
    for s in lays:
        v = values.get(s.name)
        if s.mux_id is not None:
            if v is None or mux_raw is None:
                continue
            raw, bad = _raw(s, v)
            on = mux_raw == s.mux_id
            saturated += int((bad & on).sum())
            field = np.uint64(s.mask << s.start)
            word[on] = (word[on] & ~field) | (raw[on] << np.uint64(s.start))
            continue
        if v is None:
            raw = np.full(n, s.mask, dtype=np.uint64)
        else:
            raw, bad = _raw(s, v)
            saturated += int(bad.sum())
        word |= raw << np.uint64(s.start)
    return word.astype("<u8").view(np.uint8).reshape(n, 8), saturated


def unpack(message: str, data: NDArray[np.uint8]) -> dict[str, NDArray[np.float64]]:
    """Decode the data bytes of frames of ``message`` to physical values (DBC units).

    Error and not-available raw values become NaN, and so do multiplexed signals in frames
    of another multiplexer value; values are rounded to the decimals of their scale, so an
    encoded value decodes to exactly the same decimal.
    """
    data = np.ascontiguousarray(data, dtype=np.uint8)
    if data.ndim != 2 or data.shape[1] != 8:
        raise ValueError(f"{message}: expected data of shape (n, 8), got {data.shape}")
    word = data.view("<u8").reshape(-1)
    lays = layouts(message)
    mux = _mux(lays)
    mux_raw = None if mux is None else (word >> np.uint64(mux.start)) & np.uint64(mux.mask)
    out = {}
    for s in lays:
        raw = (word >> np.uint64(s.start)) & np.uint64(s.mask)
        phys = np.round(raw.astype(float) * s.scale + s.offset, s.decimals)
        bad = raw > s.max_valid
        if s.mux_id is not None:
            bad |= mux_raw != s.mux_id  # a frame of another multiplexer value
        out[s.name] = np.where(bad, np.nan, phys)
    return out

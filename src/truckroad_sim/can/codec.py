"""Encode the ECU's signals into J1939 frames, and decode frames back to time series.

Encoding samples every signal of a message on that message's one schedule (period,
fixed random phase, latency, jitter, drops from :class:`~truckroad_sim.sensors.Broadcast`),
sends "not available" where a signal is not measured (the leaf-sprung front axle) or not
yet valid (before its first sample), and serialises the frames on a 250 kbit/s bus, so
time stamps are strictly increasing. Decoding inverts it with the same DBC.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.can.dbc import load_database, pack, unpack
from truckroad_sim.can.frames import Frames
from truckroad_sim.sensors.bus import BusSignals

__all__ = ["FRAME_TIME", "DecodedLog", "DecodedSignal", "decode", "encode"]

#: Duration of one 8-byte extended frame at 250 kbit/s (about 128 bits with stuffing) [s].
FRAME_TIME = 128 / 250_000

_SI = {"mm": (1e-3, "m"), "kPa": (1e3, "Pa"), "km/h": (1 / 3.6, "m/s"), "kg": (1.0, "kg")}
_CORNER = {
    "FL": "FrontAxleLeft",
    "FR": "FrontAxleRight",
    "RL": "RearAxleLeft",
    "RR": "RearAxleRight",
}


def _message_values(name: str, bus: BusSignals, ts: NDArray[np.float64]) -> dict[str, NDArray]:
    """Physical values (DBC units) of the signals of ``name`` at sample times ``ts``."""
    if name == "ASC3":
        return {f"RelativeLevel{_CORNER[c]}": 1e3 * s.held(ts) for c, s in bus.level.items()}
    if name == "ASC4":
        return {f"BellowPressure{_CORNER[c]}": 1e-3 * s.held(ts) for c, s in bus.pressure.items()}
    if name == "CCVS1":
        return {"WheelBasedVehicleSpeed": 3.6 * bus.speed.held(ts)}
    if name == "VW":
        w = bus.axle_weight.held(ts) if bus.axle_weight else np.full(ts.size, np.nan)
        return {"AxleLocation": np.full(ts.size, 0x20), "AxleWeight": w}  # axle 2, whole axle
    if name == "ASC1":
        out = {}
        if bus.nominal_level is not None:
            out["NominalLevelRearAxle"] = bus.nominal_level.held(ts)
        if bus.level_change is not None:
            change = bus.level_change.held(ts)
            out["LiftingControlModeRearAxle"] = np.where(np.isnan(change), np.nan, change > 0)
            out["LoweringControlModeRearAxle"] = np.where(np.isnan(change), np.nan, change < 0)
        if bus.bumper_range is not None:
            out["RearAxleInBumperRange"] = bus.bumper_range.held(ts)
        return out
    raise KeyError(f"no encoder for message {name!r}")


def encode(
    bus: BusSignals, rng: np.random.Generator, messages: tuple[str, ...] | None = None
) -> Frames:
    """J1939 frames of the ECU signals, time-ordered.

    Parameters
    ----------
    bus : BusSignals
        The signals and each message's broadcast schedule.
    rng : numpy.random.Generator
        Phases, jitter and drops.
    messages : tuple of str, optional
        Which messages to send (default: every message with a schedule in ``bus``).

    Returns
    -------
    Frames
        Strictly increasing time stamps: frames that would overlap on the bus are
        delayed behind each other by :data:`FRAME_TIME`.
    """
    db = load_database()
    names = tuple(bus.broadcast) if messages is None else messages
    t_parts, id_parts, data_parts = [], [], []
    for name in names:
        b = bus.broadcast[name]
        nominal, stamps, sent = b.schedule(bus.t_start, bus.t_end, rng)
        ts = (nominal - b.latency)[sent]
        data, _ = pack(name, _message_values(name, bus, ts), int(sent.sum()))
        t_parts.append(stamps[sent])
        id_parts.append(np.full(data.shape[0], db.get_message_by_name(name).frame_id, np.uint32))
        data_parts.append(data)
    t = np.concatenate(t_parts) if t_parts else np.zeros(0)
    ids = np.concatenate(id_parts) if id_parts else np.zeros(0, np.uint32)
    data = np.concatenate(data_parts) if data_parts else np.zeros((0, 8), np.uint8)
    order = np.lexsort((ids, t))
    t, ids, data = t[order], ids[order], data[order]
    # Bus serialisation: t'_i = max(t_i, t'_{i-1} + T) = i T + cummax(t_j - j T).
    if t.size:
        k = np.arange(t.size) * FRAME_TIME
        t = k + np.maximum.accumulate(t - k)
    return Frames(t, ids, data)


@dataclass(frozen=True, eq=False)
class DecodedSignal:
    """One decoded signal.

    Attributes
    ----------
    message, name : str
        DBC message and signal names.
    t : ndarray
        Frame time stamps [s].
    value : ndarray
        Values in ``unit`` (NaN where error or not available).
    unit : str
        DBC unit.
    """

    message: str
    name: str
    t: NDArray[np.float64]
    value: NDArray[np.float64]
    unit: str

    def si(self) -> tuple[NDArray[np.float64], str]:
        """Values and unit in SI (mm -> m, kPa -> Pa, km/h -> m/s)."""
        factor, unit = _SI.get(self.unit, (1.0, self.unit))
        return self.value * factor, unit


@dataclass(frozen=True, eq=False)
class DecodedLog:
    """All decoded signals of a log, by ``"MESSAGE.Signal"``, plus unknown frame counts."""

    signals: dict[str, DecodedSignal]
    unknown_ids: dict[int, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, key: str) -> DecodedSignal:
        if key not in self.signals:
            raise KeyError(
                f"no signal {key!r} in the log; present: {', '.join(sorted(self.signals))}"
            )
        return self.signals[key]

    def series(self, key: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(t [s], value [SI])`` of a signal, NaN samples removed."""
        sig = self[key]
        value, _ = sig.si()
        ok = np.isfinite(value)
        return sig.t[ok], value[ok]

    def summary(self) -> str:
        """One line per signal: frames, valid share, range, unit."""
        lines = []
        for key in sorted(self.signals):
            s = self.signals[key]
            ok = np.isfinite(s.value)
            rng = (
                f"{np.nanmin(s.value):.4g} .. {np.nanmax(s.value):.4g}"
                if ok.any()
                else "not available"
            )
            lines.append(
                f"{key:48s} {s.t.size:7d} frames  {100 * ok.mean():5.1f} % valid  {rng} {s.unit}"
            )
        for cid, count in sorted(self.unknown_ids.items()):
            lines.append(f"unknown id {cid:#010x}: {count} frames (not in the DBC)")
        return "\n".join(lines)


def decode(frames: Frames) -> DecodedLog:
    """Decode frames with the shipped DBC (PGN match, any source address)."""
    db = load_database()
    signals: dict[str, DecodedSignal] = {}
    unknown: dict[int, int] = {}
    for cid in np.unique(frames.can_id):
        sel = frames.can_id == cid
        try:
            msg = db.get_message_by_frame_id(int(cid))
        except KeyError:
            unknown[int(cid)] = int(sel.sum())
            continue
        values = unpack(msg.name, frames.data[sel])
        t = frames.t[sel]
        for s in msg.signals:
            key = f"{msg.name}.{s.name}"
            if key in signals:  # the same PGN from several sources: merge in time order
                old = signals[key]
                tt = np.concatenate([old.t, t])
                vv = np.concatenate([old.value, values[s.name]])
                o = np.argsort(tt, kind="stable")
                signals[key] = DecodedSignal(msg.name, s.name, tt[o], vv[o], s.unit or "")
            else:
                signals[key] = DecodedSignal(msg.name, s.name, t, values[s.name], s.unit or "")
    return DecodedLog(signals, unknown)

"""Encode the ECU's signals into J1939 frames, and decode frames back to time series.

Encoding samples every signal of a message on that message's one schedule (period,
fixed random phase, latency, jitter, drops from :class:`~truckroad_sim.sensors.Broadcast`),
sends "not available" where a signal is not measured (the leaf-sprung front axle) or not
yet valid (before its first sample), and serialises the frames on a 250 kbit/s bus, so
time stamps are strictly increasing. A message marked ``on_request`` goes out as the
answer to a J1939 Request (RQST, PGN 59904) that the logging tool puts on the bus
:data:`RESPONSE_TIME` before it. Broadcast periods must be the DBC's declared cycle times.

Decoding inverts it with the same DBC, keeping only what belongs to the suspension's
messages: one bus channel, each message from the source address its DBC sender has; the
rest is counted in :attr:`DecodedLog.excluded`.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.can.dbc import declared_schedule, layouts, load_database, pack, unpack
from truckroad_sim.can.frames import CanLogWarning, Frames, pgn_of
from truckroad_sim.sensors.bus import BusSignals

__all__ = ["FRAME_TIME", "RESPONSE_TIME", "DecodedLog", "DecodedSignal", "decode", "encode"]

#: Duration of one 8-byte extended frame at 250 kbit/s (about 128 bits with stuffing) [s].
FRAME_TIME = 128 / 250_000

#: Time from a request to the ECU's answer [s] (J1939-21 allows up to 200 ms; a
#: suspension ECU answers within a few milliseconds).
RESPONSE_TIME = 0.002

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
        # One frame per weighed axle and request (the frames of a sample in a row):
        # the drive axle (axle 2, whole axle), then each trailer axle (3, 4, ...).
        reps = _frames_per_sample(name, bus)
        w = bus.axle_weight.held(ts) if bus.axle_weight else np.full(ts.size, np.nan)
        out = {
            "AxleLocation": np.tile(0x20 + 0x10 * np.arange(reps), ts.size),
            "AxleWeight": np.repeat(w, reps),
        }
        for i, sig in enumerate(bus.trailer_axle_weight):
            out[f"AxleWeightTrailer{i + 1}"] = np.repeat(sig.held(ts), reps)
        if bus.trailer_weight is not None:
            out["TrailerWeight"] = np.repeat(bus.trailer_weight.held(ts), reps)
        return out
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


#: Trailer axles the DBC's VW message has a multiplexed AxleWeight signal for.
VW_TRAILER_AXLES = 3


def _frames_per_sample(name: str, bus: BusSignals) -> int:
    """Frames of message ``name`` per schedule sample (VW: one per weighed axle)."""
    if name != "VW":
        return 1
    n = len(bus.trailer_axle_weight)
    if n > VW_TRAILER_AXLES:
        raise ValueError(
            f"VW: a semitrailer of {n} axles; the DBC defines axle weights for "
            f"{VW_TRAILER_AXLES} (AxleWeightTrailer1..{VW_TRAILER_AXLES}, AxleLocation "
            "0x30-0x50); add signals for the others to the DBC"
        )
    return 1 + n


def encode(
    bus: BusSignals,
    rng: np.random.Generator,
    messages: tuple[str, ...] | None = None,
    *,
    declared_rates: bool = True,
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
    declared_rates : bool
        Refuse schedules the DBC does not declare: a broadcast period other than the
        message's ``GenMsgCycleTime``, or a request for a message that is not requestable.
        False allows a hypothetical ECU (the log then disagrees with its DBC).

    Returns
    -------
    Frames
        Strictly increasing time stamps: frames that would overlap on the bus are
        delayed behind each other by :data:`FRAME_TIME`. An on-request message's frames
        are each preceded by the logger's RQST frame, :data:`RESPONSE_TIME` earlier.
        Its ``warnings`` say which signals went out as "not available" after their
        first valid value (the ECU value was not finite: NaN in the drive) and how many
        values were outside the DBC's range (sent saturated).

    Raises
    ------
    ValueError
        For a schedule the DBC does not declare (with ``declared_rates``).

    Warns
    -----
    CanLogWarning
        Once per entry of the result's ``warnings``.
    """
    db = load_database()
    names = tuple(bus.broadcast) if messages is None else messages
    rqst = db.get_message_by_name("RQST").frame_id
    t_parts, id_parts, data_parts = [], [], []
    notes: list[str] = []
    for name in names:
        b = bus.broadcast[name]
        if declared_rates:
            _check_declared(name, b)
        nominal, stamps, sent = b.schedule(bus.t_start, bus.t_end, rng)
        ts = (nominal - b.latency)[sent]
        frame_id = db.get_message_by_name(name).frame_id
        values = _message_values(name, bus, ts)
        notes += _gaps(name, values)
        reps = _frames_per_sample(name, bus)
        data, saturated = pack(name, values, int(sent.sum()) * reps)
        if saturated:
            notes.append(
                f"{name}: {saturated} values outside the DBC's range were sent saturated "
                "(at the range's end)"
            )
        # a sample's frames share its stamp; the stable sort keeps their order and the
        # bus serialisation below puts them one frame time apart
        t_parts.append(np.repeat(stamps[sent], reps))
        id_parts.append(np.full(data.shape[0], frame_id, np.uint32))
        data_parts.append(data)
        if b.on_request:  # every request is on the bus, also those whose answer is lost
            req, _ = pack(
                "RQST", {"RequestedPGN": np.full(stamps.size, pgn_of(frame_id))}, stamps.size
            )
            t_parts.append(stamps - RESPONSE_TIME)
            id_parts.append(np.full(stamps.size, rqst, np.uint32))
            data_parts.append(req)
    t = np.concatenate(t_parts) if t_parts else np.zeros(0)
    ids = np.concatenate(id_parts) if id_parts else np.zeros(0, np.uint32)
    data = np.concatenate(data_parts) if data_parts else np.zeros((0, 8), np.uint8)
    order = np.lexsort((ids, t))
    t, ids, data = t[order], ids[order], data[order]
    # Bus serialisation: t'_i = max(t_i, t'_{i-1} + T) = i T + cummax(t_j - j T).
    if t.size:
        k = np.arange(t.size) * FRAME_TIME
        t = k + np.maximum.accumulate(t - k)
    for note in notes:
        warnings.warn(note, CanLogWarning, stacklevel=2)
    return Frames(t, ids, data, warnings=tuple(notes))


def _gaps(name: str, values: dict[str, NDArray]) -> list[str]:
    """Signals of message ``name`` that are not finite after their first valid value.

    Before its first sample a signal is legitimately not available (the ECU has no value
    yet); a gap later means the ECU's value was NaN or infinite, which the frame can only
    carry as "not available"."""
    notes = []
    for sig, v in values.items():
        finite = np.isfinite(np.asarray(v, dtype=float))
        if finite.size == 0:
            continue
        if not finite.any():
            notes.append(f"{name}.{sig}: all {finite.size} frames sent as not available")
            continue
        gaps = int(np.count_nonzero(~finite[int(np.argmax(finite)) :]))
        if gaps:
            notes.append(
                f"{name}.{sig}: {gaps} of {finite.size} frames ({100 * gaps / finite.size:.1f} %)"
                " sent as not available after its first valid value: the ECU value is not "
                "finite there (NaN in the drive? an ECU filter carries a NaN on)"
            )
    return notes


def _check_declared(name: str, b) -> None:
    cycle, requestable = declared_schedule(name)
    if b.on_request:
        if not requestable:
            raise ValueError(
                f"{name} is polled (on_request) but the DBC does not declare it requestable "
                "(GenMsgRequestable); broadcast it at its cycle time instead"
            )
    elif cycle is None:
        raise ValueError(
            f"{name} is broadcast every {b.period:g} s but the DBC declares it on request "
            "only; use Broadcast(..., on_request=True)"
        )
    elif not math.isclose(b.period, cycle, rel_tol=1e-9):
        raise ValueError(
            f"{name} is broadcast every {1e3 * b.period:g} ms but the DBC declares "
            f"{1e3 * cycle:g} ms (GenMsgCycleTime); use that period, poll the message "
            "(Broadcast(..., on_request=True)), or pass declared_rates=False"
        )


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
    """All decoded signals of a log, by ``"MESSAGE.Signal"``, and what was left out.

    Attributes
    ----------
    signals : dict of str to DecodedSignal
    unknown_ids : dict of int to int
        Frames of identifiers the DBC does not define, per identifier.
    excluded : dict of str to int
        Frames left out, by reason: kinds the reader skipped (``"error frames"``,
        ``"remote frames"``, ``"11-bit frames"``, ``"CAN FD frames"``), other bus
        channels (``"channel 2"``, numbered as in the log) and DBC messages from another
        source address (``"ASC3 from source 0x30"``).
    warnings : tuple of str
        What is wrong with the log (truncated, damaged, a sidecar of another log).
    meta : dict
        ``channel`` decoded (numbered as in the log; None if the log has no channels or
        all were decoded) and ``frames_decoded``.
    """

    signals: dict[str, DecodedSignal]
    unknown_ids: dict[int, int] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    excluded: dict[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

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

    def summary(self, warnings: bool = True) -> str:
        """One line per signal (frames, valid share, range, unit), then the frames left
        out and (with ``warnings``) the warnings."""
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
        for reason, count in self.excluded.items():
            lines.append(
                f"left out: {count} {reason if 'frames' in reason else reason + ' frames'}"
            )
        if warnings:
            lines += [f"warning: {w}" for w in self.warnings]
        return "\n".join(lines)


def decode(
    frames: Frames,
    *,
    channel: int | Literal["auto"] | None = "auto",
    any_source: bool = False,
    sources: Mapping[str, int] | None = None,
) -> DecodedLog:
    """Decode frames with the shipped DBC.

    Parameters
    ----------
    frames : Frames
        Frames as :func:`~truckroad_sim.can.read_log` returns them.
    channel : int, "auto" or None
        Bus channel to decode, numbered as the log numbers it (from 1). ``"auto"``: the
        channel that carries the most frames of DBC messages from their senders (as
        ``any_source`` and ``sources`` choose them; the lowest of equals);
        None: every channel. Frames of other channels are counted, not decoded.
    any_source : bool
        Decode a DBC message from any source address (merged in time order). By default
        only the source address of the message's DBC sender is decoded (ASC3, ASC4, ASC1
        and VW from the suspension controller 0x2F): a second controller sending the same
        parameter group would otherwise be mixed into the same series.
    sources : mapping of str to int, optional
        Source address to decode per DBC message instead of its DBC sender's, e.g.
        ``{"ASC3": 0x30}`` for a suspension controller at another address; the other
        sources are left out and counted as by default.

    Returns
    -------
    DecodedLog
        Signals, unknown identifiers, frames left out (by reason) and the reader's warnings.
        Exact repeats of a frame (same time stamp, channel, identifier and data: a log
        merged with itself, or a logger that wrote a frame twice) are left out and counted
        as ``"duplicate frames"``; one bus cannot carry two frames at the same instant.

    Raises
    ------
    ValueError
        For a channel the log does not have, or ``sources`` naming a message the DBC does
        not define or an address outside 0-253.
    """
    db = load_database()
    wanted = _check_sources(sources)
    excluded: dict[str, int] = dict(frames.skipped)
    ids = frames.can_id
    known = np.zeros(len(frames), dtype=bool)
    msgs = {}
    for cid in np.unique(ids):
        try:
            msgs[int(cid)] = db.get_message_by_frame_id(int(cid))
        except KeyError:
            continue
        # the channel "auto" picks is the one with the frames that will be decoded: the
        # same PGN from other sources (CCVS1 from every ECU that sends it) does not count
        msg = msgs[int(cid)]
        if any_source or int(cid) & 0xFF == wanted.get(msg.name, msg.frame_id & 0xFF):
            known |= ids == cid
    keep = ~_repeats(frames)
    if not keep.all():
        excluded["duplicate frames"] = int(np.count_nonzero(~keep))
    chosen: int | None = None
    if frames.channel is None and isinstance(channel, int):
        raise ValueError(
            f"channel {channel} asked for, but the log records no channels (CSV has none); "
            "decode it without a channel"
        )
    if frames.channel is not None and channel is not None:
        ch = frames.channel.astype(np.int64) + 1  # as the log numbers it
        if channel == "auto":
            present, counts = np.unique(ch[known], return_counts=True)
            chosen = int(present[np.argmax(counts)]) if present.size else int(np.min(ch))
        else:
            chosen = int(channel)
            if not np.any(ch == chosen):
                raise ValueError(
                    f"no frames on channel {chosen}; the log has channel(s) "
                    f"{', '.join(str(c) for c in np.unique(ch))}"
                )
        for c in np.unique(ch[ch != chosen]):
            excluded[f"channel {c}" if c > 0 else "channel unknown"] = int(np.sum(ch == c))
        keep &= ch == chosen
    signals: dict[str, DecodedSignal] = {}
    unknown: dict[int, int] = {}
    decoded = 0
    for cid in np.unique(ids[keep]):
        sel = keep & (ids == cid)
        msg = msgs.get(int(cid))
        if msg is None:
            unknown[int(cid)] = int(sel.sum())
            continue
        sa, expected = int(cid) & 0xFF, wanted.get(msg.name, msg.frame_id & 0xFF)
        if sa != expected and not any_source:
            key = f"{msg.name} from source {sa:#04x}"
            excluded[key] = excluded.get(key, 0) + int(sel.sum())
            continue
        values = unpack(msg.name, frames.data[sel])
        t_all = frames.t[sel]
        decoded += int(sel.sum())
        lays = {lay.name: lay for lay in layouts(msg.name)}
        mux = next((lay.name for lay in lays.values() if lay.multiplexer), None)
        for s in msg.signals:
            key = f"{msg.name}.{s.name}"
            t, v = t_all, values[s.name]
            mux_id = lays[s.name].mux_id
            if mux_id is not None:  # only the frames of its multiplexer value carry it
                on = values[mux] == mux_id
                if not on.any():  # e.g. no trailer axle weights from a solo tractor
                    continue
                t, v = t[on], v[on]
            if key in signals:  # the same PGN from several sources: merge in time order
                old = signals[key]
                tt = np.concatenate([old.t, t])
                vv = np.concatenate([old.value, v])
                o = np.argsort(tt, kind="stable")
                signals[key] = DecodedSignal(msg.name, s.name, tt[o], vv[o], s.unit or "")
            else:
                signals[key] = DecodedSignal(msg.name, s.name, t, v, s.unit or "")
    return DecodedLog(
        signals,
        unknown,
        {"channel": chosen, "frames_decoded": decoded},
        {k: v for k, v in excluded.items() if v},
        tuple(frames.warnings),
    )


def _check_sources(sources: Mapping[str, int] | None) -> dict[str, int]:
    """``sources`` checked against the DBC (message names, J1939 source addresses)."""
    if not sources:
        return {}
    names = {m.name for m in load_database().messages}
    out = {}
    for name, sa in sources.items():
        if name not in names:
            raise ValueError(
                f"source for {name!r}: no such message in the DBC; it has "
                f"{', '.join(sorted(names))}"
            )
        # 254 is the null address (an ECU that could not claim one), 255 the global one:
        # neither sends parameter groups
        if isinstance(sa, bool) or not isinstance(sa, int | np.integer) or not 0 <= sa <= 253:
            raise ValueError(
                f"source for {name}: {sa!r} is not a J1939 source address (0-253, e.g. 0x30)"
            )
        out[name] = int(sa)
    return out


def _repeats(frames: Frames) -> NDArray[np.bool_]:
    """Frames that repeat an earlier one exactly (time stamp, channel, identifier, data)."""
    n = len(frames)
    if n < 2:
        return np.zeros(n, dtype=bool)
    rec = np.empty(n, dtype=[("t", "<f8"), ("ch", "<i2"), ("id", "<u4"), ("d", "u1", (8,))])
    rec["t"], rec["id"], rec["d"] = frames.t, frames.can_id, frames.data
    rec["ch"] = 0 if frames.channel is None else frames.channel
    # same time stamps first: only there can a repeat be (the log is in time order)
    same_t = np.zeros(n, dtype=bool)
    same_t[1:] = frames.t[1:] == frames.t[:-1]
    same_t[:-1] |= same_t[1:]
    out = np.zeros(n, dtype=bool)
    if not same_t.any():
        return out
    idx = np.flatnonzero(same_t)
    keys = rec[idx].view(np.dtype((np.void, rec.dtype.itemsize)))
    _, first = np.unique(keys, return_index=True)
    rep = np.ones(idx.size, dtype=bool)
    rep[first] = False
    out[idx[rep]] = True
    return out

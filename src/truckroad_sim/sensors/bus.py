"""What the suspension ECU knows and broadcasts, as time series, from a drive.

:class:`BusSignals` is the boundary between the simulation and the vehicle bus: the
ECU-internal level and pressure signals (after the sensor and ECU stages of a
:class:`~truckroad_sim.sensors.chain.SignalChain`), vehicle speed, rear axle weight and
the level-control status, plus the broadcast schedule of each message. The CAN layer
samples every signal of a message on that message's one schedule.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from truckroad_sim.constants import GRAVITY as G
from truckroad_sim.sensors.chain import Broadcast, SampledSignal, SignalChain, chain_preset

__all__ = ["BusSignals", "bus_signals_from_drive", "mirrored_sensor_level"]


@dataclass(frozen=True, eq=False)
class BusSignals:
    """Signals of the suspension and vehicle before they are put on the bus, SI units.

    Attributes
    ----------
    level : dict of str to SampledSignal
        ECU-internal relative level per corner (``"FL", "FR", "RL", "RR"``) [m] above
        normal level 1, at the level sensors (rear left on the left frame rail, rear
        right at the mirrored point); corners the truck does not measure are absent (sent
        as N/A).
    pressure : dict of str to SampledSignal
        ECU-internal bellows gauge pressure per corner [Pa].
    speed : SampledSignal
        Wheel-based vehicle speed [m/s].
    axle_weight : SampledSignal, optional
        Rear axle weight [kg] (on-board weighing: trailing mean of the tyre forces over 5 s).
    trailer_axle_weight : tuple of SampledSignal
        Weight of each semitrailer axle [kg], front axle first (weighed as the rear axle
        is); empty without a trailer.
    trailer_weight : SampledSignal, optional
        Total mass of the semitrailer [kg]: its weighed axle loads plus its static kingpin
        load (the share of the trailer the fifth wheel carries, fixed by the load layout;
        ``meta["derived"]["trailer"]["kingpin_force"]`` of the drive, over g).
    nominal_level : SampledSignal, optional
        Rear-axle nominal level code (J1939 ASC1: 1 NL1, 2 NL2, 3 NL3, 4 preset).
    level_change : SampledSignal, optional
        +1 while the level control is lifting, -1 while lowering, 0 otherwise.
    bumper_range : SampledSignal, optional
        1 while the rear axle is in its bump-stop range, else 0.
    broadcast : dict of str to Broadcast
        Schedule (period, latency, jitter, drops, broadcast or on request) per message
        name.
    meta : dict
        Chain names and the drive's provenance.
    """

    level: dict[str, SampledSignal]
    pressure: dict[str, SampledSignal]
    speed: SampledSignal
    axle_weight: SampledSignal | None = None
    nominal_level: SampledSignal | None = None
    level_change: SampledSignal | None = None
    bumper_range: SampledSignal | None = None
    broadcast: dict[str, Broadcast] = field(default_factory=dict)
    meta: dict[str, Any] = field(default_factory=dict)
    trailer_axle_weight: tuple[SampledSignal, ...] = ()
    trailer_weight: SampledSignal | None = None

    @property
    def t_start(self) -> float:
        """Start of the record [s]."""
        return float(self.speed.t[0])

    @property
    def t_end(self) -> float:
        """End of the record [s]."""
        return float(self.speed.t[-1])


def _truth(t: NDArray, value: NDArray, name: str, unit: str) -> SampledSignal:
    return SampledSignal(t, np.asarray(value, dtype=float), t, name, unit, float(t[1] - t[0]))


def bus_signals_from_drive(
    drive: Any,
    rng: np.random.Generator,
    level_chain: SignalChain | str = "spec",
    pressure_chain: SignalChain | str = "spec",
    *,
    jitter: float | Mapping[str, float] = 0.0015,
    nl2_threshold: float = -0.015,
    vw_request_period: float = 1.0,
) -> BusSignals:
    """Run a simulated drive through the ECU's measurement chains.

    Parameters
    ----------
    drive : Drive
        A simulated drive: ``t`` [s], ``speed`` [m/s], ``level`` (rear-left sensor) [m],
        ``extension`` (n, 4) [m] positive in rebound, ``bellows_pressure`` (n, 2) [Pa],
        ``level_command`` [m], ``valve`` [1/s], ``bumpstop_force`` (n, 4) [N],
        ``tyre_force`` (n, 4) [N], and ``meta["vehicle"]["geometry"]`` (the vehicle
        parameters the drive was simulated with: where the level sensor and the bellows sit);
        with a semitrailer ``trailer_tyre_force`` (n, 2 a) [N] (its axle weights) and
        ``meta["derived"]["trailer"]["kingpin_force"]`` [N] (its total weight).
    rng : numpy.random.Generator
        Noise, phases, jitter and drops.
    level_chain, pressure_chain : SignalChain or str
        Chains (or preset names) of the rear level sensors and bellows pressures; their
        broadcast stages set the schedules of ASC3 and ASC4.
    jitter : float or mapping of str to float
        Timing jitter [s] of every message (about +/- 1.5 ms on real buses), or per
        message name (messages left out get none). A chain whose broadcast stage sets its
        own jitter keeps it. Jitter is drawn from ``rng``: the same seed gives the same
        time stamps to the bit.
    nl2_threshold : float
        A commanded level below this [m] is reported as NL2 ("lower for high speed").
    vw_request_period : float
        VW (axle weight) is an on-request message in J1939: the simulated logger asks for
        it every this many seconds.

    Returns
    -------
    BusSignals

    Raises
    ------
    ValueError
        If the drive's metadata lacks the vehicle geometry, or a jitter is not below half
        its message's period.
    """
    lc = chain_preset(level_chain) if isinstance(level_chain, str) else level_chain
    pc = (
        chain_preset(pressure_chain, "pressure")
        if isinstance(pressure_chain, str)
        else pressure_chain
    )
    t = np.asarray(drive.t, dtype=float)
    speed = np.asarray(drive.speed, dtype=float)
    # ASC3 carries the frame-to-axle distance above NL1 at the two level sensors: the
    # rear-left one is the thesis's analog sensor itself; the rear-right one sits at the
    # mirrored point on the right frame rail. The rigid axle and frame make the distance
    # linear across the track, so it follows from the two bellows-position extensions.
    level = {
        "RL": lc.internal(t, np.asarray(drive.level, dtype=float), rng, speed),
        "RR": lc.internal(t, mirrored_sensor_level(drive), rng, speed),
    }
    bp = np.asarray(drive.bellows_pressure, dtype=float)
    pressure = {
        c: pc.internal(t, bp[:, i], rng, speed, unit="Pa") for c, i in (("RL", 0), ("RR", 1))
    }
    rear_load = np.asarray(drive.tyre_force)[:, 2:].sum(axis=1) / G
    window = max(1, round(5.0 / (t[1] - t[0])))
    trailer_axles, trailer_weight = _trailer_weights(drive, t, window)
    cmd = np.asarray(drive.level_command, dtype=float)
    valve = np.asarray(drive.valve, dtype=float)
    schedules = {
        "ASC1": Broadcast(0.1),
        "ASC3": lc.broadcast or Broadcast(0.1),
        "ASC4": pc.broadcast or Broadcast(0.1),
        "CCVS1": Broadcast(0.1),
        "VW": Broadcast(vw_request_period, on_request=True),
    }
    return BusSignals(
        level=level,
        pressure=pressure,
        speed=_truth(t, speed, "speed", "m/s"),
        axle_weight=_truth(t, _running_mean(rear_load, window), "axle_weight", "kg"),
        nominal_level=_truth(t, np.where(cmd < nl2_threshold, 2.0, 1.0), "nominal_level", "-"),
        level_change=_truth(t, np.sign(valve), "level_change", "-"),
        bumper_range=_truth(
            t, (np.asarray(drive.bumpstop_force)[:, 2:] > 0).any(axis=1), "bumper_range", "-"
        ),
        broadcast=_with_jitter(schedules, jitter),
        trailer_axle_weight=trailer_axles,
        trailer_weight=trailer_weight,
        meta={
            "level_chain": lc.name,
            "pressure_chain": pc.name,
            # The vehicle parameters are in the drive's own metadata (the sidecar keeps it
            # whole); the bus keeps the drive's identity only.
            "drive": {k: v for k, v in getattr(drive, "meta", {}).items() if k != "vehicle"},
        },
    )


def _trailer_weights(
    drive: Any, t: NDArray, window: int
) -> tuple[tuple[SampledSignal, ...], SampledSignal | None]:
    """Weighed semitrailer axles [kg] (trailing mean over ``window`` records, as the rear
    axle) and the trailer's total weight [kg] (None if the drive lacks its kingpin load)."""
    force = getattr(drive, "trailer_tyre_force", None)
    if force is None:
        return (), None
    force = np.asarray(force, dtype=float)
    if force.ndim != 2 or force.shape[0] != t.size or force.shape[1] % 2:
        raise ValueError(
            f"the drive's trailer_tyre_force has shape {force.shape}; expected "
            f"({t.size}, 2 x trailer axles)"
        )
    loads = [
        _running_mean(force[:, 2 * i : 2 * i + 2].sum(axis=1) / G, window)
        for i in range(force.shape[1] // 2)
    ]
    axles = tuple(_truth(t, w, f"trailer_axle_weight_{i + 1}", "kg") for i, w in enumerate(loads))
    derived = (getattr(drive, "meta", None) or {}).get("derived") or {}
    kingpin = (derived.get("trailer") or {}).get("kingpin_force")
    if kingpin is None:
        return axles, None
    total = np.sum(loads, axis=0) + float(kingpin) / G
    return axles, _truth(t, total, "trailer_weight", "kg")


def mirrored_sensor_level(drive: Any) -> NDArray[np.float64]:
    """Frame-to-axle distance [m] at the rear-right sensor, mirror of the rear-left one.

    Rigid rear axle and rigid frame: the distance is linear in the lateral position ``y``,
    ``d(y) = (e_L + e_R) / 2 + (e_L - e_R) / 2 * y / s`` with the rear extensions ``e_L``,
    ``e_R`` at the bellows (``y = +/- s``, ``s`` half the bellows spacing); the sensors sit
    at ``y = +/- sensor_y``. The same formula at ``+sensor_y`` gives the drive's own
    rear-left ``level`` (a test checks it on a simulated drive).
    """
    geometry = _geometry(drive)
    s = 0.5 * float(geometry["bellows_spacing_rear"])
    y = float(geometry["sensor_y"])
    ext = np.asarray(drive.extension, dtype=float)
    e_l, e_r = ext[:, 2], ext[:, 3]
    return 0.5 * (e_l + e_r) - 0.5 * (e_l - e_r) * (y / s)


def _geometry(drive: Any) -> Mapping[str, Any]:
    meta = getattr(drive, "meta", None) or {}
    try:
        geometry = meta["vehicle"]["geometry"]
        for key in ("bellows_spacing_rear", "sensor_y"):
            if not float(geometry[key]) > 0:
                raise ValueError(f"{key} = {geometry[key]!r} must be positive metres")
    except (KeyError, TypeError) as exc:
        raise ValueError(
            f"the drive's meta has no vehicle geometry (meta['vehicle']['geometry'], missing "
            f"{exc}); give a Drive from truckroad_sim.sim.simulate or Drive.load"
        ) from None
    return geometry


def _with_jitter(
    schedules: dict[str, Broadcast], jitter: float | Mapping[str, float]
) -> dict[str, Broadcast]:
    if isinstance(jitter, Mapping):
        unknown = set(jitter) - set(schedules)
        if unknown:
            raise ValueError(
                f"jitter for unknown message(s) {sorted(unknown)}; messages: {sorted(schedules)}"
            )
        per = dict(jitter)
    else:
        per = dict.fromkeys(schedules, float(jitter))
    out = {}
    for name, b in schedules.items():
        j = per.get(name, 0.0)
        if b.jitter == 0 and j:
            try:
                b = replace(b, jitter=float(j))
            except ValueError as exc:
                raise ValueError(f"{name}: {exc}") from None
        out[name] = b
    return out


def _running_mean(x: NDArray, n: int) -> NDArray:
    # Trailing mean over n samples: on-board weighing averages out the ride motion.
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(x.size)
    lo = np.maximum(0, k - n + 1)
    return (c[k + 1] - c[lo]) / (k + 1 - lo)

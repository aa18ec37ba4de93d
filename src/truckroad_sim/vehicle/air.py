"""Air supply of the air suspension: orifice flow, reservoir, compressor and governor.

Flow through a level valve follows the compressible-orifice (isentropic nozzle) law from
the upstream and downstream pressures: choked (sonic) below the critical pressure ratio
``(2 / (gamma + 1))^(gamma / (gamma - 1))`` = 0.528 for air, subsonic above it (e.g.
Beater, Pneumatic Drives, 2007, ch. 3; the same law underlies ISO 6358, whose
sonic-conductance form :func:`iso6358_mass_flow` is also given). Raising feeds the bellows
from the reservoir, lowering exhausts them to the atmosphere, so a laden truck (bellows
pressure close to the supply pressure) raises more slowly than an unladen one.

One reservoir feeds every valve: the tractor's rear level valve and, with a semitrailer,
the trailer's level valve through the trailer supply line (a real trailer has its own
tank behind the supply coupling, filled from the tractor's; lumping both into one
reservoir and the line's throttling into the trailer valve's orifice is the stated
simplification). The reservoir is isothermal at ambient temperature (its walls keep it
near ambient between the short valve pulses); the compressor delivers a constant mass
flow while the governor has it on: on below ``cut_in``, off at ``cut_out`` (hysteresis).
The compressor energy is the polytropic compression work from the atmosphere to the
reservoir pressure divided by an overall efficiency.

Bellows air mass and the MuJoCo charge: the charge ``act`` is the absolute pressure (in
atmospheres) the bellows air would have at design height (``vehicle.bellows``). Taking
that reference state at ambient temperature, the bellows holds
``m = act p_atm V0 / (R T0)`` [kg], so a mass flow ``mdot`` [kg/s] into one bellows is the
charge rate ``mdot R T0 / (p_atm V0)`` [1/s] of its integrator actuators.

Time order. :class:`AirSystem` evaluates the flows on segments that end at every ECU
period and at every pulse start and stop, with the reservoir pressure at the segment's
start for all valves open in it at once (and the compressor on the same segments). A
pulse's rates are planned when the pulse is decided, through its end; when another
valve's pulse starts at ``t_s`` while one is still open, the state at ``t_s`` is restored
from the per-segment checkpoints and every open pulse is re-planned from ``t_s`` with both
valves drawing. The chunked driver (``sim.run``) cuts a chunk at the start of every newly
decided pulse and registers the pulses in start order, so at ``t_s`` everything before it
is simulated with rates that the re-plan leaves untouched and nothing after it is: the
result is the one of a time-ordered simulation, exact, not an approximation.

Bookkeeping is exact: every kilogram taken from the reservoir is put into the bellows by
the same numbers (a per-step charge rate), so reservoir + bellows + exhausted - compressed
is constant to round-off (``tests/test_air*.py``). Each pulse's flows use the bellows
pressure of the sample that decided it (quasi-static: at a fixed load the bellows
pressure barely changes while the level moves).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GAS_CONSTANT_AIR",
    "AirLedger",
    "AirSupply",
    "AirSystem",
    "AirValve",
    "compressor_work",
    "critical_pressure_ratio",
    "iso6358_mass_flow",
    "orifice_mass_flow",
]

#: Specific gas constant of dry air [J/(kg K)].
GAS_CONSTANT_AIR = 287.05
_GAMMA = 1.4


def critical_pressure_ratio(gamma: float = _GAMMA) -> float:
    """Downstream/upstream pressure ratio at which an ideal nozzle chokes [-] (0.528 for air)."""
    return (2.0 / (gamma + 1.0)) ** (gamma / (gamma - 1.0))


def orifice_mass_flow(
    p_up: ArrayLike,
    p_down: ArrayLike,
    area: float,
    temperature: float = 293.15,
    gamma: float = _GAMMA,
    gas_constant: float = GAS_CONSTANT_AIR,
) -> NDArray[np.float64]:
    """Mass flow [kg/s] through an orifice of effective area ``area`` = Cd A [m^2].

    Isentropic compressible nozzle: with ``r = p_low / p_high``,
    ``mdot = A p_high sqrt(2 gamma / ((gamma - 1) R T)) sqrt(r^(2 / gamma) -
    r^((gamma + 1) / gamma))`` for ``r`` above the critical ratio, and the value at the
    critical ratio (choked, independent of the downstream pressure) below it.

    Parameters
    ----------
    p_up, p_down : array_like
        Absolute pressures [Pa] on the two sides; the flow is positive from ``p_up`` to
        ``p_down`` and negative when ``p_down > p_up`` (the orifice is symmetric).
    area : float
        Effective flow area Cd A [m^2].
    temperature : float
        Stagnation temperature of the upstream gas [K].
    gamma, gas_constant : float
        Ratio of specific heats [-] and specific gas constant [J/(kg K)] (air defaults).
    """
    p1 = np.asarray(p_up, dtype=float)
    p2 = np.asarray(p_down, dtype=float)
    hi, lo = np.maximum(p1, p2), np.minimum(p1, p2)
    if np.any(lo < 0):
        raise ValueError("orifice_mass_flow: absolute pressures must be >= 0 Pa")
    r = np.divide(lo, hi, out=np.ones_like(hi), where=hi > 0)
    r = np.maximum(r, critical_pressure_ratio(gamma))
    psi = np.sqrt(
        np.maximum(
            2.0 * gamma / (gamma - 1.0) * (r ** (2.0 / gamma) - r ** ((gamma + 1.0) / gamma)),
            0.0,
        )
    )
    mdot = area * hi * psi / np.sqrt(gas_constant * temperature)
    return np.where(p1 >= p2, mdot, -mdot)


def iso6358_mass_flow(
    p_up: ArrayLike,
    p_down: ArrayLike,
    conductance: float,
    critical_ratio: float = 0.528,
    temperature: float = 293.15,
    rho0: float = 1.185,
    t0: float = 293.15,
) -> NDArray[np.float64]:
    """Mass flow [kg/s] of a pneumatic component by the ISO 6358 sonic-conductance law.

    ``mdot = C p1 rho0 sqrt(T0 / T1)`` for ``p2 / p1 <= b`` (choked) and that times
    ``sqrt(1 - ((p2 / p1 - b) / (1 - b))^2)`` above (ISO 6358-1). Positive from ``p_up``
    to ``p_down``.

    Parameters
    ----------
    p_up, p_down : array_like
        Absolute pressures [Pa].
    conductance : float
        Sonic conductance C [m^3 / (s Pa)].
    critical_ratio : float
        Critical back-pressure ratio b [-].
    temperature : float
        Upstream temperature T1 [K].
    rho0, t0 : float
        Reference density [kg/m^3] and temperature [K] of ISO 8778 (standard reference
        atmosphere).
    """
    p1 = np.asarray(p_up, dtype=float)
    p2 = np.asarray(p_down, dtype=float)
    hi, lo = np.maximum(p1, p2), np.minimum(p1, p2)
    r = np.divide(lo, hi, out=np.ones_like(hi), where=hi > 0)
    x = np.clip((r - critical_ratio) / (1.0 - critical_ratio), 0.0, 1.0)
    mdot = conductance * hi * rho0 * math.sqrt(t0 / temperature) * np.sqrt(1.0 - x**2)
    return np.where(p1 >= p2, mdot, -mdot)


def compressor_work(
    p_out: ArrayLike,
    p_in: float = 101325.0,
    temperature: float = 293.15,
    efficiency: float = 0.6,
    gamma: float = _GAMMA,
    gas_constant: float = GAS_CONSTANT_AIR,
) -> NDArray[np.float64]:
    """Shaft work per kilogram of air compressed from ``p_in`` to ``p_out`` [J/kg].

    Isentropic work ``gamma / (gamma - 1) R T ((p_out / p_in)^((gamma - 1) / gamma) - 1)``
    divided by the overall (isentropic x mechanical) ``efficiency``.
    """
    ratio = np.maximum(np.asarray(p_out, dtype=float) / p_in, 1.0)
    k = (gamma - 1.0) / gamma
    return gas_constant * temperature * (ratio**k - 1.0) / k / efficiency


def _work_scalar(p_out: float, p_in: float, temperature: float, efficiency: float) -> float:
    # compressor_work for one float without numpy (called per ECU period while compressing)
    k = (_GAMMA - 1.0) / _GAMMA
    ratio = max(p_out / p_in, 1.0)
    return GAS_CONSTANT_AIR * temperature * (ratio**k - 1.0) / k / efficiency


@dataclass(frozen=True)
class AirSupply:
    """Switch and parameters of the air supply. Pressures are gauge [Pa] unless stated.

    With ``enabled = False`` (default) the valve gives the nominal charge rates of
    ``Valve`` whatever the pressures (today's behaviour, the thesis oracle).

    Parameters
    ----------
    enabled : bool
        Use orifice flow from the reservoir and to the atmosphere.
    reservoir_volume : float
        Air-suspension reservoir [m^3] [E] (20-40 L on tractors).
    cut_in, cut_out : float
        Governor pressures [Pa gauge] [E]: the compressor starts below ``cut_in`` and
        stops at ``cut_out`` (European trucks: about 10.5 / 12.5 bar).
    initial_pressure : float, optional
        Reservoir pressure at the start of a drive [Pa gauge]; default ``cut_out``.
    compressor_flow : float
        Compressor delivery [kg/s] [E] while on (about 280 L/min free air).
    compressor_efficiency : float
        Overall efficiency of the compression work [-] [E].
    supply_area, exhaust_area : float
        Effective areas Cd A [m^2] of the tractor valve's supply and exhaust paths [D]:
        about the nominal ``Valve`` rates of the unladen tractor at cut-out pressure
        (10 / 15 mm/s).
    trailer_supply_area, trailer_exhaust_area : float
        The same for the semitrailer's level valve (six bellows) [D], by the same rule:
        the nominal trailer ``Valve`` rates of the empty trailer at cut-out pressure
        (8 / 12 mm/s at 0.63 bar bellows pressure). Laden (4.2 bar) the same orifice
        gives about 0.3 of the nominal raising rate.
    temperature : float
        Ambient temperature [K]; the reservoir and the bellows reference state are at it.
    """

    enabled: bool = False
    reservoir_volume: float = 0.030
    cut_in: float = 10.5e5
    cut_out: float = 12.5e5
    initial_pressure: float | None = None
    compressor_flow: float = 5.5e-3
    compressor_efficiency: float = 0.6
    supply_area: float = 1.47e-6
    exhaust_area: float = 1.48e-5
    trailer_supply_area: float = 3.27e-6
    trailer_exhaust_area: float = 4.12e-5
    temperature: float = 293.15

    def __post_init__(self) -> None:
        for name in (
            "reservoir_volume",
            "cut_out",
            "compressor_efficiency",
            "supply_area",
            "exhaust_area",
            "trailer_supply_area",
            "trailer_exhaust_area",
            "temperature",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"AirSupply.{name} = {v!r} must be a positive number")
        if not 0 <= self.cut_in < self.cut_out:
            raise ValueError(
                f"AirSupply: cut_in {self.cut_in!r} Pa must be in [0, cut_out = {self.cut_out!r})"
            )
        # written as "not >= 0" so that NaN is refused too
        if not (math.isfinite(self.compressor_flow) and self.compressor_flow >= 0):
            raise ValueError(
                f"AirSupply.compressor_flow = {self.compressor_flow!r} kg/s must be a finite "
                "number >= 0 (0: no compressor)"
            )
        ip = self.initial_pressure
        if ip is not None and not (math.isfinite(ip) and ip >= 0):
            raise ValueError(
                f"AirSupply.initial_pressure = {ip!r} Pa must be a finite gauge pressure >= 0 "
                "(None: start at cut_out)"
            )


@dataclass
class AirLedger:
    """Air masses [kg] and compressor energy [J] of one drive (running totals, all valves)."""

    reservoir: float
    to_bellows: float = 0.0
    supplied: float = 0.0
    exhausted: float = 0.0
    compressed: float = 0.0
    compressor_energy: float = 0.0
    compressor_on: bool = False


@dataclass
class AirValve:
    """One level valve and the bellows it feeds, with its own air totals [kg].

    Parameters
    ----------
    name : str
        Label in the report (``"tractor"``, ``"trailer"``).
    kg_per_charge : float
        Air mass per unit charge of one bellows, ``p_atm V0 / (R T0)`` [kg].
    n_bellows : int
        Bellows fed by the valve (all get the same charge rate).
    supply_area, exhaust_area : float
        Effective areas Cd A [m^2] of its supply (from the reservoir) and exhaust paths.
    """

    name: str
    kg_per_charge: float
    n_bellows: int
    supply_area: float
    exhaust_area: float
    supplied: float = 0.0
    exhausted: float = 0.0
    to_bellows: float = 0.0


#: What a checkpoint keeps: the ledger's running totals and switch, each valve's totals.
_LEDGER_FIELDS = (
    "reservoir",
    "to_bellows",
    "supplied",
    "exhausted",
    "compressed",
    "compressor_energy",
    "compressor_on",
)
_VALVE_FIELDS = ("supplied", "exhausted", "to_bellows")


@dataclass
class _Planned:
    """A valve pulse on steps [start, stop) and its charge rates (rewritten by re-plans)."""

    valve: int
    start: int
    stop: int
    raising: bool
    p_bellows: float  # absolute [Pa]
    rates: NDArray[np.float64]


def _choked_or_subsonic(p_hi: float, p_lo: float, area: float, temperature: float) -> float:
    # orifice_mass_flow for two floats, flow from p_hi to p_lo (>= 0), without numpy: it
    # runs once per valve and ECU period while a valve is open.
    if p_hi <= p_lo or p_hi <= 0.0:
        return 0.0
    r = max(p_lo / p_hi, _CRIT)
    psi2 = 2.0 * _GAMMA / (_GAMMA - 1.0) * (r ** (2.0 / _GAMMA) - r ** ((_GAMMA + 1.0) / _GAMMA))
    return area * p_hi * math.sqrt(max(psi2, 0.0)) / math.sqrt(GAS_CONSTANT_AIR * temperature)


_CRIT = critical_pressure_ratio()


class AirSystem:
    """Reservoir, compressor and the flows of one or more level valves of one drive.

    Time is counted in physics steps of ``dt``. The flows are piecewise constant on
    segments that end at every ECU period (multiples of ``period`` from t = 0) and at
    every pulse start and stop; each segment's flows come from the reservoir pressure at
    its start, for all valves open in it at once, and the compressor runs on the same
    segments. The state after every segment is kept (a checkpoint), so a pulse that
    starts at a step the system has already planned past re-plans from there: the
    checkpoint at or before its start is restored, the plan is replayed up to the start
    (the same numbers as before), and from the start on every open pulse's rates are
    evaluated anew with the new pulse drawing too. The driver only ever opens a pulse
    at a step up to which the physics is simulated and beyond which it is not, so the
    rates already rolled never change and the result is the time-ordered one.

    Parameters
    ----------
    supply : AirSupply
    p_atm : float
        Atmospheric pressure [Pa].
    bellows_volume : float
        Bellows design volume V0 [m^3] of the first valve (the tractor's, per bellows).
    n_bellows : int
        Bellows fed by the first valve.
    period : float
        Flow update interval [s] (the ECU period).
    dt : float
        Physics step [s]: pulses are given in steps of it.
    """

    def __init__(
        self,
        supply: AirSupply,
        p_atm: float,
        bellows_volume: float,
        n_bellows: int = 2,
        period: float = 0.01,
        dt: float = 1e-3,
    ) -> None:
        self.s, self.p_atm, self.period, self.dt = supply, p_atm, period, dt
        self.per = max(1, round(period / dt))
        self.rt = GAS_CONSTANT_AIR * supply.temperature
        self.valves: list[AirValve] = []
        self._cp_states: list[tuple[float, ...]] = []
        self.add_valve(
            "tractor", bellows_volume, n_bellows, supply.supply_area, supply.exhaust_area
        )
        p0 = supply.cut_out if supply.initial_pressure is None else supply.initial_pressure
        self.ledger = AirLedger(reservoir=self.mass_of(p0))
        self.k = 0  # the step the ledger describes
        self._open: list[_Planned] = []
        self._cp_steps: list[int] = []
        self._min_forgotten = math.inf  # lowest reservoir mass of dropped checkpoints
        self._checkpoint()

    def add_valve(
        self,
        name: str,
        bellows_volume: float,
        n_bellows: int,
        supply_area: float,
        exhaust_area: float,
        p_ref: float | None = None,
    ) -> int:
        """Add a level valve drawing on the reservoir; return its index for :meth:`open`.

        ``p_ref`` [Pa] is the reference pressure of its bellows' charge (default
        ``p_atm``): one unit of charge is ``p_ref V0 / (R T0)`` kg of air per bellows.
        """
        for what, v in (("bellows_volume", bellows_volume), ("supply_area", supply_area)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"AirSystem.add_valve({name!r}): {what} = {v!r} must be > 0")
        if not (math.isfinite(exhaust_area) and exhaust_area > 0) or n_bellows < 1:
            raise ValueError(
                f"AirSystem.add_valve({name!r}): exhaust_area = {exhaust_area!r} must be > 0 "
                f"and n_bellows = {n_bellows!r} >= 1"
            )
        p = self.p_atm if p_ref is None else p_ref
        self.valves.append(
            AirValve(name, p * bellows_volume / self.rt, n_bellows, supply_area, exhaust_area)
        )
        # the kept states gain the new valve's (zero) totals
        self._cp_states = [(*st, 0.0, 0.0, 0.0) for st in self._cp_states]
        return len(self.valves) - 1

    # -- conversions ------------------------------------------------------------------
    def mass_of(self, p_gauge: float) -> float:
        """Reservoir air mass [kg] at gauge pressure ``p_gauge`` [Pa]."""
        return (p_gauge + self.p_atm) * self.s.reservoir_volume / self.rt

    def _pressure_of(self, mass: float) -> float:
        return mass * self.rt / self.s.reservoir_volume - self.p_atm

    @property
    def pressure(self) -> float:
        """Reservoir gauge pressure [Pa] now."""
        return self._pressure_of(self.ledger.reservoir)

    @property
    def kg_per_charge(self) -> float:
        """Bellows air mass per unit charge [kg] of the first valve's bellows."""
        return self.valves[0].kg_per_charge

    @property
    def t(self) -> float:
        """Time [s] up to which the reservoir is advanced."""
        return self.k * self.dt

    # -- checkpoints ------------------------------------------------------------------
    def _state(self) -> tuple[float, ...]:
        led = self.ledger
        out = [float(getattr(led, f)) for f in _LEDGER_FIELDS]
        for v in self.valves:
            out += (getattr(v, f) for f in _VALVE_FIELDS)
        return tuple(out)

    def _restore(self, state: tuple[float, ...]) -> None:
        led, n = self.ledger, len(_LEDGER_FIELDS)
        for f, x in zip(_LEDGER_FIELDS, state[:n], strict=True):
            setattr(led, f, x)
        led.compressor_on = bool(led.compressor_on)
        m = len(_VALVE_FIELDS)
        for i, v in enumerate(self.valves):
            for f, x in zip(_VALVE_FIELDS, state[n + m * i : n + m * (i + 1)], strict=True):
                setattr(v, f, x)

    def _checkpoint(self) -> None:
        if self._cp_steps and self._cp_steps[-1] == self.k:
            self._cp_states[-1] = self._state()
        else:
            self._cp_steps.append(self.k)
            self._cp_states.append(self._state())

    def forget(self, step: int) -> None:
        """Declare everything before ``step`` final: no pulse will start before it.

        Drops the checkpoints and pulses a re-plan from ``step`` on cannot need (the
        driver calls it with each chunk's first step, so the memory stays bounded).
        """
        i = bisect.bisect_right(self._cp_steps, step) - 1
        if i <= 0:
            return
        self._min_forgotten = min(
            self._min_forgotten, min(s[0] for s in self._cp_states[:i]), self._cp_states[i][0]
        )
        del self._cp_steps[:i], self._cp_states[:i]
        keep = self._cp_steps[0]
        self._open = [p for p in self._open if p.stop > keep]

    # -- time stepping ----------------------------------------------------------------
    def _compress(self, dt: float) -> None:
        """Governor and compressor over ``dt`` [s] (the valve flows are booked apart)."""
        led, s = self.ledger, self.s
        p = self.pressure
        if p < s.cut_in:
            led.compressor_on = True
        elif p >= s.cut_out:
            led.compressor_on = False
        if led.compressor_on and s.compressor_flow > 0:
            # Stop exactly at cut-out: the governor switches within the interval.
            room = self.mass_of(s.cut_out) - led.reservoir
            dm = min(s.compressor_flow * dt, max(room, 0.0))
            w = _work_scalar(p + self.p_atm, self.p_atm, s.temperature, s.compressor_efficiency)
            led.reservoir += dm
            led.compressed += dm
            led.compressor_energy += dm * w
            if dm < s.compressor_flow * dt:
                led.compressor_on = False

    def _segment(self, active: list[_Planned], k0: int, k1: int) -> None:
        """Flows of the ``active`` pulses and the compressor on steps [k0, k1)."""
        led, s, n = self.ledger, self.s, k1 - k0
        span = n * self.dt
        if active:
            pr = self.pressure + self.p_atm
            mdots = []
            draw, p_top = 0.0, 0.0
            for p in active:
                v = self.valves[p.valve]
                if p.raising:
                    m = _choked_or_subsonic(pr, p.p_bellows, v.supply_area, s.temperature)
                    draw += m
                    p_top = max(p_top, p.p_bellows)
                else:
                    m = _choked_or_subsonic(p.p_bellows, self.p_atm, v.exhaust_area, s.temperature)
                mdots.append(m)
            # Never take more than the reservoir holds above the highest bellows pressure
            # it feeds (the flow would reverse): all drawing valves scale back alike. The
            # cap is per ECU period, not per segment: a segment that a later pulse's start
            # splits on a replay then keeps the rates it had (those steps may be rolled).
            avail = max(led.reservoir - self.mass_of(p_top - self.p_atm), 0.0)
            period = self.per * self.dt
            scale = avail / (draw * period) if draw * period > avail else 1.0
            for p, m in zip(active, mdots, strict=True):
                v = self.valves[p.valve]
                to_charge = 1.0 / (v.kg_per_charge * v.n_bellows)
                rate = m * scale * to_charge if p.raising else -m * to_charge
                p.rates[k0 - p.start : k1 - p.start] = rate
                # The mass moved is what the charge integrates: rate * steps * dt per bellows.
                dm = rate * n * self.dt * v.kg_per_charge * v.n_bellows
                if p.raising:
                    led.reservoir -= dm
                    led.supplied += dm
                    v.supplied += dm
                else:
                    led.exhausted -= dm
                    v.exhausted -= dm
                led.to_bellows += dm
                v.to_bellows += dm
        self._compress(span)

    def _run(self, k_to: int) -> None:
        """Advance the reservoir with the planned pulses up to step ``k_to``."""
        while self.k < k_to:
            k = self.k
            nxt, active = k_to, []
            for p in self._open:
                if p.start > k:
                    nxt = min(nxt, p.start)
                elif p.stop > k:
                    nxt = min(nxt, p.stop)
                    active.append(p)
            led = self.ledger
            if active or led.compressor_on or self.pressure < self.s.cut_in:
                nxt = min(nxt, (k // self.per + 1) * self.per)
                self._segment(active, k, nxt)
            # else: governor off and no draw, nothing changes up to the next event
            self.k = nxt
            self._checkpoint()

    def _rewind(self, step: int) -> None:
        """Restore the state at ``step`` (<= self.k), replaying the plan from a checkpoint."""
        i = bisect.bisect_right(self._cp_steps, step) - 1
        if i < 0:
            raise ValueError(
                f"AirSystem: step {step} is before the first kept checkpoint "
                f"{self._cp_steps[0]} (forget() was told it is final)"
            )
        self._restore(self._cp_states[i])
        self.k = self._cp_steps[i]
        del self._cp_steps[i + 1 :], self._cp_states[i + 1 :]
        self._run(step)

    def open(
        self, valve: int, start: int, n_steps: int, raising: bool, p_bellows: float
    ) -> NDArray[np.float64]:
        """Open ``valve`` on steps [start, start + n_steps); return its charge rates [1/s].

        The rates of this pulse and of every other pulse still open after ``start`` are
        (re-)planned from ``start`` on, all drawing on the reservoir at once; the returned
        array is live: a later :meth:`open` that overlaps it rewrites its tail in place.

        Parameters
        ----------
        valve : int
            Index from :meth:`add_valve` (0: the first valve).
        start, n_steps : int
            First physics step and length of the pulse.
        raising : bool
            Supply from the reservoir (True) or exhaust to the atmosphere.
        p_bellows : float
            Bellows gauge pressure [Pa] of the sample that decided the pulse, held
            through the pulse (quasi-static: at a fixed load it barely changes).
        """
        if n_steps < 1 or start < 0:
            raise ValueError(f"AirSystem.open: start {start} >= 0 and n_steps {n_steps} >= 1")
        if start < self.k:
            self._rewind(start)
        else:
            self._run(start)
        plan = _Planned(
            valve, start, start + n_steps, raising, p_bellows + self.p_atm, np.zeros(n_steps)
        )
        self._open.append(plan)
        self._run(max(p.stop for p in self._open))
        return plan.rates

    def seek(self, step: int) -> None:
        """Put the reservoir at physics step ``step``: advance, or go back through the
        plan (a drive's end: pulses planned past it do not count)."""
        if step < self.k:
            self._rewind(step)
        else:
            self._run(step)

    def report(self) -> dict[str, float]:
        """Per-drive totals: masses [kg], energy [MJ], final and lowest reservoir pressure
        [Pa gauge]; ``<valve>_air_supplied_kg`` etc. per valve (``tractor``, ``trailer``)."""
        led = self.ledger
        low = min(self._min_forgotten, min(s[0] for s in self._cp_states))
        out = {
            "air_supplied_kg": led.supplied,
            "air_to_bellows_kg": led.to_bellows,
            "air_exhausted_kg": led.exhausted,
            "air_compressed_kg": led.compressed,
            "compressor_energy_MJ": led.compressor_energy * 1e-6,
            "reservoir_mass_kg": led.reservoir,
            "reservoir_pressure_end_Pa": self.pressure,
            "reservoir_pressure_min_Pa": self._pressure_of(low),
        }
        for v in self.valves:
            out[f"{v.name}_air_supplied_kg"] = v.supplied
            out[f"{v.name}_air_exhausted_kg"] = v.exhausted
            out[f"{v.name}_air_to_bellows_kg"] = v.to_bellows
        return out

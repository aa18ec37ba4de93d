"""Air supply of the rear air suspension: orifice flow, reservoir, compressor and governor.

Flow through the level valve follows the compressible-orifice (isentropic nozzle) law from
the upstream and downstream pressures: choked (sonic) below the critical pressure ratio
``(2 / (gamma + 1))^(gamma / (gamma - 1))`` = 0.528 for air, subsonic above it (e.g.
Beater, Pneumatic Drives, 2007, ch. 3; the same law underlies ISO 6358, whose
sonic-conductance form :func:`iso6358_mass_flow` is also given). Raising feeds the bellows
from the reservoir, lowering exhausts them to the atmosphere, so a laden truck (bellows
pressure close to the supply pressure) raises more slowly than an unladen one.

The reservoir is isothermal at ambient temperature (its walls keep it near ambient
between the short valve pulses); the compressor delivers a constant mass flow while the
governor has it on: on below ``cut_in``, off at ``cut_out`` (hysteresis). The compressor
energy is the polytropic compression work from the atmosphere to the reservoir pressure
divided by an overall efficiency.

Bellows air mass and the MuJoCo charge: the charge ``act`` is the absolute pressure (in
atmospheres) the bellows air would have at design height (``vehicle.bellows``). Taking
that reference state at ambient temperature, the bellows holds
``m = act p_atm V0 / (R T0)`` [kg], so a mass flow ``mdot`` [kg/s] into one bellows is the
charge rate ``mdot R T0 / (p_atm V0)`` [1/s] of its integrator actuators.

Bookkeeping is exact: every kilogram taken from the reservoir is put into the bellows by
the same numbers (a per-step charge rate), so reservoir + bellows + exhausted - compressed
is constant to round-off (``tests/test_air.py``). Flows are evaluated at the ECU rate with
the bellows pressure of the sample that decided the pulse (quasi-static: at a fixed load
the bellows pressure barely changes while the level moves).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GAS_CONSTANT_AIR",
    "AirLedger",
    "AirSupply",
    "AirSystem",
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
        Effective areas Cd A [m^2] of the valve's supply and exhaust paths [D]: about the
        nominal ``Valve`` rates of the unladen tractor at cut-out pressure (10 / 15 mm/s).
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
    temperature: float = 293.15

    def __post_init__(self) -> None:
        for name in (
            "reservoir_volume",
            "cut_out",
            "compressor_efficiency",
            "supply_area",
            "exhaust_area",
            "temperature",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"AirSupply.{name} = {v!r} must be a positive number")
        if not 0 <= self.cut_in < self.cut_out:
            raise ValueError(
                f"AirSupply: cut_in {self.cut_in!r} Pa must be in [0, cut_out = {self.cut_out!r})"
            )
        if self.compressor_flow < 0:
            raise ValueError(f"AirSupply.compressor_flow = {self.compressor_flow!r} must be >= 0")


@dataclass
class AirLedger:
    """Air masses [kg] and compressor energy [J] of one drive (mutable running totals)."""

    reservoir: float
    to_bellows: float = 0.0
    supplied: float = 0.0
    exhausted: float = 0.0
    compressed: float = 0.0
    compressor_energy: float = 0.0
    compressor_on: bool = False
    #: (time [s], reservoir gauge pressure [Pa]) at every update, for the record.
    history: list[tuple[float, float]] = field(default_factory=list)


class AirSystem:
    """Reservoir, compressor and valve flow of one drive, advanced at the ECU rate.

    Parameters
    ----------
    supply : AirSupply
    p_atm : float
        Atmospheric pressure [Pa].
    bellows_volume : float
        Bellows design volume V0 [m^3] (per bellows).
    n_bellows : int
        Bellows fed by the one level valve.
    period : float
        Update interval [s] (the ECU period).
    """

    def __init__(
        self,
        supply: AirSupply,
        p_atm: float,
        bellows_volume: float,
        n_bellows: int = 2,
        period: float = 0.01,
    ) -> None:
        self.s, self.p_atm, self.v0, self.nb, self.period = (
            supply,
            p_atm,
            bellows_volume,
            n_bellows,
            period,
        )
        self.rt = GAS_CONSTANT_AIR * supply.temperature
        p0 = supply.cut_out if supply.initial_pressure is None else supply.initial_pressure
        self.ledger = AirLedger(reservoir=self.mass_of(p0))
        self.t = 0.0
        self.ledger.history.append((0.0, p0))

    # -- conversions ------------------------------------------------------------------
    def mass_of(self, p_gauge: float) -> float:
        """Reservoir air mass [kg] at gauge pressure ``p_gauge`` [Pa]."""
        return (p_gauge + self.p_atm) * self.s.reservoir_volume / self.rt

    @property
    def pressure(self) -> float:
        """Reservoir gauge pressure [Pa] now."""
        return self.ledger.reservoir * self.rt / self.s.reservoir_volume - self.p_atm

    @property
    def kg_per_charge(self) -> float:
        """Bellows air mass per unit charge [kg]."""
        return self.p_atm * self.v0 / self.rt

    # -- time stepping ----------------------------------------------------------------
    def _compress(self, dt: float) -> None:
        """Governor and compressor over ``dt`` [s] (no valve flow)."""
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

    def advance(self, t: float) -> None:
        """Run the compressor alone up to time ``t`` [s] (between valve pulses)."""
        if not self.ledger.compressor_on and self.pressure >= self.s.cut_in:
            # governor off and no draw: nothing changes (skips long quiet stretches)
            self.t = max(self.t, t)
            self.ledger.history.append((self.t, self.pressure))
            return
        n = math.floor((t - self.t) / self.period + 1e-9)
        for _ in range(max(n, 0)):
            self._compress(self.period)
            self.t += self.period
        rest = t - self.t
        if rest > 1e-12:
            self._compress(rest)
            self.t = t
        self.ledger.history.append((self.t, self.pressure))

    def pulse(
        self, t_start: float, n_steps: int, dt: float, raising: bool, p_bellows: float
    ) -> NDArray[np.float64]:
        """Charge rate [1/s] per physics step of a valve pulse starting at ``t_start`` [s].

        The flow is evaluated every ``period`` with the reservoir pressure of that moment
        and the bellows gauge pressure ``p_bellows`` [Pa] measured when the pulse was
        decided; the reservoir loses (or the atmosphere gains) exactly the mass the
        charge rates put into (take out of) the ``n_bellows`` bellows.
        """
        self.advance(t_start)
        led = self.ledger
        rates = np.empty(n_steps)
        per = max(1, round(self.period / dt))
        pb = p_bellows + self.p_atm
        to_charge = 1.0 / (self.kg_per_charge * self.nb)
        for i0 in range(0, n_steps, per):
            i1 = min(n_steps, i0 + per)
            span = (i1 - i0) * dt
            if raising:
                pr = self.pressure + self.p_atm
                mdot = max(
                    float(orifice_mass_flow(pr, pb, self.s.supply_area, self.s.temperature)), 0.0
                )
                # Never take more than the reservoir holds above the bellows pressure.
                mdot = min(mdot, max(led.reservoir - self.mass_of(p_bellows), 0.0) / span)
            else:
                mdot = max(
                    float(
                        orifice_mass_flow(pb, self.p_atm, self.s.exhaust_area, self.s.temperature)
                    ),
                    0.0,
                )
            rate = mdot * to_charge if raising else -mdot * to_charge
            rates[i0:i1] = rate
            # The mass moved is what the charge integrates: rate * steps * dt per bellows.
            dm = rate * (i1 - i0) * dt * self.kg_per_charge * self.nb
            if raising:
                led.reservoir -= dm
                led.supplied += dm
                led.to_bellows += dm
            else:
                led.exhausted -= dm
                led.to_bellows += dm
            self._compress(span)
            self.t += span
        led.history.append((self.t, self.pressure))
        return rates

    def report(self) -> dict[str, float]:
        """Per-drive totals: masses [kg], energy [MJ], final reservoir pressure [Pa gauge]."""
        led = self.ledger
        pressures = [p for _, p in led.history]
        return {
            "air_supplied_kg": led.supplied,
            "air_to_bellows_kg": led.to_bellows,
            "air_exhausted_kg": led.exhausted,
            "air_compressed_kg": led.compressed,
            "compressor_energy_MJ": led.compressor_energy * 1e-6,
            "reservoir_mass_kg": led.reservoir,
            "reservoir_pressure_end_Pa": self.pressure,
            "reservoir_pressure_min_Pa": float(min(pressures)),
        }

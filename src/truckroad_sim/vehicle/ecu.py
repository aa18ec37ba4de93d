"""ECU level controller (inner loop): filtered level, dead band, valve pulses.

The controller is not a MuJoCo element: MuJoCo actuators cannot read sensors without a C
callback. It runs at the ECU sampling rate on the level sensor's output of each rollout
chunk, vectorised in numpy, and never per physics step. Its only effect on the physics is
the valve's charge rate (ctrl of the bellows integrator actuators), a sequence of pulses.
Because each pulse starts ``dead_time`` after the sample that decided it, the simulator
runs chunks speculatively with the current pulse plan and, if the controller decides a new
pulse inside the chunk, re-runs the chunk only up to the pulse start (``sim.simulate``).
The result equals a closed loop sampled every ``Ecu.period`` exactly.

Decision rule at sample j (not while a previous pulse and its hold-off are running):
``e = level_filtered - target``; if ``|e| > deadband``, open the valve (raise if
``e < 0``) for ``min(|e| / level_rate, max_pulse)`` seconds after the dead time, then
hold off for ``hold_factor * tau`` so the slow filter catches up. Samples flagged ``hold``
(braking or accelerating hard, ``vehicle.longitudinal``) make no decision, as real ECUs hold
the level while braking.

The controller decides pulses at the nominal charge rate. With the air supply on, the
driver (``sim.run``) replaces each new pulse's rate by the per-step rates of the
:class:`~truckroad_sim.vehicle.air.AirSystem` (orifice flow from the reservoir or to the
atmosphere at the bellows pressure of the deciding sample, the valves of tractor and
trailer in one time order); the pulse length is still the ECU's nominal-rate estimate (the
controller does not know the pressures), so a laden truck needs more pulses to reach its
level.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.signal import lfilter

from truckroad_sim.vehicle.params import Ecu, Valve

__all__ = [
    "LevelCommand",
    "LevelController",
    "Pulse",
    "hold_end",
    "level_targets",
    "resolve_level",
    "steps_of",
]

#: A commanded level: preset name, offset from normal level [m], or a schedule of
#: ``(time [s], level)`` pairs (level as name or metres) held from each time on.
LevelCommand = str | float | Sequence[tuple[float, str | float]]


def steps_of(duration: float, dt: float, what: str, minimum: int = 1) -> int:
    """Physics steps [1] of ``duration`` [s] at step ``dt`` [s] (at least ``minimum``).

    The controller acts on whole steps: a period that is not a multiple of the step
    runs at the nearest multiple, which a ``UserWarning`` naming ``what`` reports (e.g.
    a 10 ms ECU period at a 4 ms step samples every 8 ms).
    """
    k = max(minimum, round(duration / dt))
    if abs(k * dt - duration) > 1e-9 * max(duration, dt):
        warnings.warn(
            f"{what} {duration:g} s is not a multiple of the physics step {dt:g} s: it "
            f"runs at {k * dt:g} s ({k} step{'' if k == 1 else 's'}); choose a step that "
            "divides it",
            UserWarning,
            stacklevel=3,
        )
    return k


def dead_steps(valve: Valve, dt: float) -> int:
    """The valve dead time in physics steps [1]: at least one step, since a pulse cannot
    act on the step whose state decided it. 0 s ("at once") is one step without a
    warning; another duration off the step grid warns as :func:`steps_of` does."""
    if valve.dead_time == 0.0:
        return 1
    return steps_of(valve.dead_time, dt, "valve dead time")


def filter_alpha(ecu: Ecu, period: int, dt: float) -> np.ndarray:
    """The level filter's coefficient per sample, ``[standing, moving]`` [1]:
    ``1 - exp(-T / tau)`` with the sample period ``T = period * dt`` and the standstill or
    driving time constant. Index it with the moving flag (``alpha[moving]``). One array
    expression, shared by every controller (:class:`LevelController`, the env's vector
    controllers), so each gets the same bits as a per-sample evaluation gives."""
    return 1.0 - np.exp(-period * dt / np.array([ecu.tau_standstill, ecu.tau_drive]))


def hold_end(
    ecu: Ecu, dt: float, busy: ArrayLike, last_stop: ArrayLike, moving: ArrayLike
) -> np.ndarray:
    """First step [steps] at which a sample may decide a pulse, after the hold of the last.

    ``busy`` is the end of the hold of the mode that decided the last pulse (its stop plus
    ``hold_factor * tau``). With ``Ecu.hold_by_mode``, a sample at standstill (``moving``
    false) waits only ``hold_factor * tau_standstill`` after the last pulse's ``last_stop``
    if that ends earlier. The one rule of every level controller; arrays broadcast.
    """
    busy = np.asarray(busy)
    if not ecu.hold_by_mode:
        return busy
    quick = round(ecu.hold_factor * ecu.tau_standstill / dt)
    return np.where(moving, busy, np.minimum(busy, np.asarray(last_stop) + quick))


def resolve_level(level: str | float, ecu: Ecu) -> float:
    """Commanded level [m] relative to normal level 1, clipped to the ECU limits.

    ``level`` is ``"normal"`` (or ``"NL1"``), ``"NL2"``, ``"NL3"``, a number in metres, or
    a string ``"<n> mm"``.
    """
    if isinstance(level, str):
        key = level.strip().lower()
        table = {"normal": 0.0, "nl1": 0.0, "nl2": ecu.nl2, "nl3": ecu.nl3}
        if key in table:
            value = table[key]
        elif key.endswith("mm"):
            value = float(key[:-2]) * 1e-3
        else:
            raise ValueError(f"unknown level {level!r}: use normal, NL2, NL3, '<n> mm' or metres")
    else:
        value = float(level)
    return float(np.clip(value, ecu.lower_limit, ecu.upper_limit))


def level_targets(
    command: LevelCommand, ecu: Ecu, times: np.ndarray, speeds: np.ndarray
) -> np.ndarray:
    """Target level [m] at each ECU sample.

    Parameters
    ----------
    command : LevelCommand
        Driver/environment command.
    ecu : Ecu
        Controller parameters (presets, limits, speed-dependent lowering).
    times, speeds : numpy.ndarray
        Sample times [s] and vehicle speeds [m/s].

    Returns
    -------
    numpy.ndarray
        Target per sample [m]. With ``ecu.speed_dependent``, the target is lowered to NL2
        above ``lower_above`` and restored below ``raise_below`` (hysteresis) whenever the
        command is normal level.
    """
    times = np.asarray(times, dtype=float)
    if isinstance(command, (str, int, float)):
        target = np.full(times.shape, resolve_level(command, ecu))
    else:
        sched = sorted(
            ((float(t), resolve_level(v, ecu)) for t, v in command), key=lambda tv: tv[0]
        )
        if not sched:
            raise ValueError("empty level schedule")
        t_s = np.array([t for t, _ in sched])
        v_s = np.array([v for _, v in sched])
        idx = np.searchsorted(t_s, times, side="right") - 1
        target = np.where(idx >= 0, v_s[np.clip(idx, 0, None)], 0.0)
    if ecu.speed_dependent:
        lowered = np.zeros(times.shape, dtype=bool)
        state = False
        for i, v in enumerate(np.asarray(speeds, dtype=float)):
            if v > ecu.lower_above:
                state = True
            elif v < ecu.raise_below:
                state = False
            lowered[i] = state
        target = np.where(lowered & (target == 0.0), resolve_level("NL2", ecu), target)
    return target


@dataclass(frozen=True)
class Pulse:
    """One valve opening: charge rate ``rate`` [1/s] on physics steps [start, stop).

    ``rate`` is the nominal rate the controller decided; ``rates`` (air supply on, set by
    the driver): the charge rate per step of the pulse, which replaces it.
    """

    start: int
    stop: int
    rate: float
    decided_at: int
    rates: np.ndarray | None = field(default=None, compare=False, repr=False)


class LevelController:
    """Stateful ECU: first-order filtered level and pulse decisions.

    Parameters
    ----------
    ecu : Ecu
        Controller parameters.
    valve : Valve
        Valve level rates and dead time.
    charge_rates : tuple of float
        (raise, lower) valve charge rates d(act)/dt [1/s] of this load.
    dt : float
        Physics timestep [s].
    level0 : float
        Initial filter state [m].
    """

    def __init__(
        self,
        ecu: Ecu,
        valve: Valve,
        charge_rates: tuple[float, float],
        dt: float,
        level0: float = 0.0,
    ) -> None:
        self.ecu, self.valve, self.dt = ecu, valve, dt
        self.period = steps_of(ecu.period, dt, "ECU period")
        self.dead = dead_steps(valve, dt)
        self._alpha = filter_alpha(ecu, self.period, dt)  # [standing, moving]
        self.rate_raise, self.rate_lower = charge_rates
        self.y = float(level0)
        self.busy_until = 0  # no decision at samples with step < busy_until
        self.pulses: list[Pulse] = []

    def mark(self) -> tuple[float, int, int]:
        """The state a :meth:`scan` changes (filter, hold-off, pulses), for :meth:`restore`."""
        return self.y, self.busy_until, len(self.pulses)

    def restore(self, mark: tuple[float, int, int]) -> None:
        """Undo the scans since :meth:`mark` returned ``mark``."""
        self.y, self.busy_until, n = mark
        del self.pulses[n:]

    def samples_in(self, start: int, stop: int) -> np.ndarray:
        """Sample steps s with ``start <= s < stop``, s > 0 (a sample reads the state at step s)."""
        first = max(self.period, -(-start // self.period) * self.period)
        return np.arange(first, stop, self.period)

    def _filter(self, x: np.ndarray, moving: np.ndarray) -> np.ndarray:
        y = np.empty_like(x)
        prev = self.y
        # lfilter per run of constant mode (the mode changes rarely). The run ends are
        # found with one comparison and the coefficients are precomputed: this runs on
        # every watched piece of a rolling chunk (sim.run.DriveRun.watch), about 170 times
        # per 160 s drive (85 samples each: 21 us a call before, 13 us now, warm caches).
        # Splitting a run of equal coefficients is exact: the carried state is the one
        # lfilter's own recursion holds.
        ends = np.flatnonzero(moving[1:] != moving[:-1]) + 1
        a = 0
        for b in (*ends.tolist(), x.size):
            al = self._alpha[1 if moving[a] else 0]
            seg, _ = lfilter([al], [1.0, -(1.0 - al)], x[a:b], zi=[(1.0 - al) * prev])
            y[a:b] = seg
            prev = seg[-1]
            a = b
        return y

    def scan(
        self,
        steps: np.ndarray,
        level: np.ndarray,
        moving: np.ndarray,
        target: np.ndarray,
        horizon: int,
        hold: np.ndarray | None = None,
    ) -> tuple[int, Pulse | None, np.ndarray]:
        """Advance over the samples ``steps`` up to the first pulse that starts before ``horizon``.

        Parameters
        ----------
        steps : numpy.ndarray
            Sample steps (ascending).
        level : numpy.ndarray
            Raw level [m] at those samples.
        moving : numpy.ndarray of bool
            Vehicle faster than the standstill speed at those samples.
        target : numpy.ndarray
            Target level [m] at those samples.
        horizon : int
            End step of the physics already simulated with the current plan.
        hold : numpy.ndarray of bool, optional
            Samples at which the controller holds (no decision), e.g. while braking.

        Returns
        -------
        valid_until : int
            Step up to which the simulated physics stays valid (``horizon`` if no new pulse
            starts before it, else the start of that pulse).
        pulse : Pulse or None
            The new pulse starting before ``horizon``, if any. Pulses starting later are
            appended to ``self.pulses`` without cutting.
        filtered : numpy.ndarray
            Filtered level [m] at the samples consumed (those with step < valid_until).
        """
        if steps.size == 0:
            return horizon, None, np.zeros(0)
        y = self._filter(level, moving)
        db = np.where(moving, self.ecu.deadband_drive, self.ecu.deadband_standstill)
        err = y - target
        j0 = 0
        while True:
            last_stop = self.pulses[-1].stop if self.pulses else 0
            until = hold_end(self.ecu, self.dt, self.busy_until, last_stop, moving[j0:])
            free = (steps[j0:] >= until) & (np.abs(err[j0:]) > db[j0:])
            if hold is not None:
                free &= ~hold[j0:]
            hits = np.flatnonzero(free)
            if hits.size == 0:
                self.y = float(y[-1])
                return horizon, None, y
            j = j0 + int(hits[0])
            e = float(err[j])
            raising = e < 0
            speed = self.valve.raise_rate if raising else self.valve.lower_rate
            duration = min(abs(e) / speed, self.ecu.max_pulse)
            n_on = max(1, round(duration / self.dt))
            start = int(steps[j]) + self.dead
            rate = self.rate_raise if raising else self.rate_lower
            pulse = Pulse(start, start + n_on, rate, int(steps[j]))
            tau = self.ecu.tau_drive if moving[j] else self.ecu.tau_standstill
            self.busy_until = pulse.stop + round(self.ecu.hold_factor * tau / self.dt)
            self.pulses.append(pulse)
            if start < horizon:
                # Physics from `start` on is invalid: keep the samples before it.
                used = int(np.searchsorted(steps, start, side="left"))
                self.y = float(y[used - 1])
                return start, pulse, y[:used]
            j0 = j + 1
            if j0 >= steps.size:
                self.y = float(y[-1])
                return horizon, None, y

    def valve_rate(self, start: int, stop: int) -> np.ndarray:
        """Valve charge rate [1/s] per physics step on [start, stop) from the pulse plan."""
        out = np.zeros(stop - start)
        for p in self.pulses:
            a, b = max(p.start, start), min(p.stop, stop)
            if a < b:
                if p.rates is None:
                    out[a - start : b - start] = p.rate
                else:
                    out[a - start : b - start] = p.rates[a - p.start : b - p.start]
        return out

"""Longitudinal load transfer: drive and brake forces of a speed profile pitch the truck.

The ride model has no longitudinal degree of freedom (the road moves under the wheels),
so the longitudinal tyre forces enter through what they do to the vertical dynamics. In
the accelerating frame every body carries the inertial force ``-m a`` at its centre of
mass; the tyre forces at the road balance it. Taking moments about the road, the whole
vehicle gets the pitch moment ``-a (m_s h_s + m_uf r_f + m_ur r_r)`` (positive nose-down),
which the tyres react by the load transfer ``dF_front = -dF_rear = -m a h / L``
(e.g. Gillespie, Fundamentals of Vehicle Dynamics, 1992, ch. 2).

The sprung mass's part ``-m_s a h_s`` reaches the axles partly through the springs (which
deflect: the chassis pitches) and partly through the suspension links, whose geometry
gives the anti-dive (braking) and anti-squat (driving) fractions ``e``: the links carry
``e`` of the sprung load transfer without deflecting the springs (Gillespie, ch. 7). So:

- the chassis pitch hinge (through the sprung centre of mass) gets the moment
  ``M_s = -(1 - e) m_s a h_s`` [N m];
- the front axle gets ``-F`` and the rear axle ``+F`` (vertical, up positive) with
  ``F = -a (e m_s h_s + m_uf r_f + m_ur r_r) / L`` [N] (the link share and the unsprung
  masses' own transfer).

The chassis, springs and tyres then carry the quasi-static transfer exactly
(``tests/test_longitudinal.py`` checks pitch angle and axle loads against the hand
calculation). The forces enter MuJoCo as three motor actuators (chassis pitch, front and
rear axle heave) added to the compiled model only when the switch is on, so the default
model and its actuator list are unchanged.

With a semitrailer (``VehicleParams.trailer``) each unit is taken to brake (and be driven
for) its own mass, so the coupling carries no longitudinal force: the aim of the
tractor/trailer compatibility bands of UN ECE Regulation 13. The trailer's inertial
forces (sprung body at its CoG height, axles at the tyre radius) against its brake forces
at the road are then a pure pitch couple on the trailer, ``C = -a (m_t h_t + sum m_u r)``
(positive nose-down; the axles' share reaches the body through their links), applied as
an external torque on the trailer body (:data:`TRAILER_ACTUATOR`). The body, hinged at
the kingpin, reacts it by moving load from its axle group to the fifth wheel, about
``C / d`` with ``d`` the kingpin-to-group distance, which the tractor then carries on its
axles as any kingpin load (:func:`quasi_static_combination`). The tractor's own transfer
is unchanged (its sprung mass no longer includes a kingpin point mass).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "ACTUATORS",
    "Longitudinal",
    "add_actuators",
    "braking_mask",
    "longitudinal_ctrl",
    "profile_acceleration",
    "quasi_static_combination",
    "quasi_static_pitch",
    "trailer_couple",
]

#: Names of the added motor actuators and their joints, in ctrl order.
ACTUATORS = (
    ("longitudinal_pitch_chassis", "pitch_chassis"),
    ("longitudinal_heave_front", "heave_front"),
    ("longitudinal_heave_rear", "heave_rear"),
)

#: The semitrailer's pitch-couple motor and the site (its sprung CoG) it acts at: a torque
#: about the site's y axis (positive nose-down), external to the trailer body.
TRAILER_ACTUATOR = ("longitudinal_pitch_semitrailer", "cm_semitrailer")


@dataclass(frozen=True)
class Longitudinal:
    """Switch and parameters of the longitudinal load transfer and the ECU hold.

    Parameters
    ----------
    enabled : bool
        Apply the load transfer of the speed profile's acceleration (default off: today's
        behaviour, constant-speed oracle unchanged).
    cog_height : float, optional
        Height of the tractor's sprung centre of mass above the road [m]; None (default):
        the model's own, ``Derived.cog_height`` (tractor and kingpin payload, see
        ``Masses``), so there is one source of truth for it. A semitrailer's is always
        its own, ``Derived.trailer.cog_height`` (from the payload layout).
    anti_dive : float
        Fraction of the sprung load transfer under braking carried by the links [-] [E].
    anti_squat : float
        Same while accelerating (rear drive axle) [-] [E].
    hold_while_braking : bool
        The level controller makes no valve decision while ``|a|`` exceeds
        ``hold_acceleration`` (as ECAS/ELC controllers hold during braking, so the
        pitching does not trigger levelling), nor for ``hold_after`` after it.
    hold_acceleration : float
        Threshold on ``|a|`` [m/s^2] [E].
    hold_after : float
        Extra hold time after the manoeuvre [s] [E].
    """

    enabled: bool = False
    cog_height: float | None = None
    anti_dive: float = 0.0
    anti_squat: float = 0.0
    hold_while_braking: bool = True
    hold_acceleration: float = 1.0
    hold_after: float = 1.0

    def __post_init__(self) -> None:
        for name in ("anti_dive", "anti_squat"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"Longitudinal.{name} = {v!r} must be in [0, 1]")
        for name in ("cog_height", "hold_acceleration"):
            v = getattr(self, name)
            if v is None and name == "cog_height":
                continue
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"Longitudinal.{name} = {v!r} must be a positive number")
        if not (math.isfinite(self.hold_after) and self.hold_after >= 0):  # NaN refused too
            raise ValueError(
                f"Longitudinal.hold_after = {self.hold_after!r} s must be a finite number >= 0"
            )

    def height(self, model_cog_height: float) -> float:
        """Sprung CoG height used [m]: ``cog_height`` or else the model's."""
        return model_cog_height if self.cog_height is None else self.cog_height


def add_actuators(spec: Any, trailer: bool = False) -> None:
    """Add the three load-transfer motors (ctrl = joint force [N] or moment [N m]), and with
    ``trailer`` the semitrailer's pitch-couple motor (ctrl = torque [N m])."""
    import mujoco  # only the model builder needs it; the parameters stay importable without

    targets = [(name, joint, mujoco.mjtTrn.mjTRN_JOINT) for name, joint in ACTUATORS]
    if trailer:
        targets.append((*TRAILER_ACTUATOR, mujoco.mjtTrn.mjTRN_SITE))
    for name, target, trn in targets:
        a = spec.add_actuator(name=name, target=target)
        a.trntype = trn
        if trn == mujoco.mjtTrn.mjTRN_SITE:
            # a torque about the site's y axis: the rotational Jacobian maps it onto both
            # pitch hinges (chassis and trailer), an external couple on the trailer body
            a.gear = [0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        a.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        a.biastype = mujoco.mjtBias.mjBIAS_NONE
        g = np.zeros(10)
        g[0] = 1.0
        a.gainprm = g
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE


def trailer_couple(
    accel: ArrayLike, sprung_mass: float, cog_height: float, unsprung: float, radius: float
) -> NDArray[np.float64]:
    """Pitch couple on the semitrailer [N m] (positive nose-down), shape (n,).

    Parameters
    ----------
    accel : array_like, shape (n,)
        Longitudinal acceleration [m/s^2] (negative braking).
    sprung_mass, cog_height : float
        Trailer sprung mass [kg] and its CoG height above the road [m].
    unsprung, radius : float
        Total unsprung mass of the trailer's axles [kg] and their tyre radius [m].
    """
    return -np.asarray(accel, dtype=float) * (sprung_mass * cog_height + unsprung * radius)


def profile_acceleration(v_row: ArrayLike, dt: float) -> NDArray[np.float64]:
    """Longitudinal acceleration [m/s^2] on the step grid from the speeds ``v_row`` [m/s]."""
    v = np.asarray(v_row, dtype=float)
    if v.size < 2:
        return np.zeros_like(v)
    return np.gradient(v, dt)


def longitudinal_ctrl(
    accel: ArrayLike,
    lon: Longitudinal,
    sprung_mass: float,
    cog_height: float,
    unsprung: tuple[float, float],
    radii: tuple[float, float],
    wheelbase: float,
) -> NDArray[np.float64]:
    """ctrl of the three motors (pitch moment [N m], front and rear axle force [N]).

    Parameters
    ----------
    accel : array_like, shape (n,)
        Longitudinal acceleration [m/s^2] (negative braking).
    lon : Longitudinal
    sprung_mass : float
        Sprung mass including any kingpin load [kg].
    cog_height : float
        Sprung CoG height above the road [m] (``lon.height(derived.cog_height)``).
    unsprung : (float, float)
        Front and rear unsprung masses [kg].
    radii : (float, float)
        Front and rear tyre radii (unsprung CoM heights) [m].
    wheelbase : float
        [m].

    Returns
    -------
    numpy.ndarray, shape (n, 3)
    """
    a = np.asarray(accel, dtype=float)
    e = np.where(a < 0.0, lon.anti_dive, lon.anti_squat)
    ms_h = sprung_mass * cog_height
    mu_r = unsprung[0] * radii[0] + unsprung[1] * radii[1]
    out = np.empty((a.size, 3))
    out[:, 0] = -(1.0 - e) * ms_h * a
    f = -a * (e * ms_h + mu_r) / wheelbase
    out[:, 1] = -f
    out[:, 2] = f
    return out


def braking_mask(accel: ArrayLike, lon: Longitudinal, dt: float) -> NDArray[np.bool_]:
    """True where the ECU holds: ``|a| > hold_acceleration``, extended by ``hold_after``."""
    a = np.abs(np.asarray(accel, dtype=float))
    hot = a > lon.hold_acceleration
    if not lon.hold_while_braking or not hot.any():
        return np.zeros(a.shape, dtype=bool)
    ext = round(lon.hold_after / dt)
    if ext == 0:
        return hot
    # Extend each hold by `ext` samples: the last hot index at or before i is within ext.
    idx = np.where(hot, np.arange(a.size), -1)
    last = np.maximum.accumulate(idx)
    return (last >= 0) & (np.arange(a.size) - last <= ext)


@dataclass(frozen=True)
class PitchEstimate:
    """Quasi-static braking/driving response (hand calculation)."""

    load_transfer: float  # [N] added to the front axle (both tyres)
    spring_transfer: float  # [N] of it through the front springs
    pitch: float  # [rad] chassis pitch, positive nose-down


def quasi_static_pitch(
    accel: float,
    lon: Longitudinal,
    sprung_mass: float,
    cog_height: float,
    unsprung: tuple[float, float],
    radii: tuple[float, float],
    wheelbase: float,
    wheel_rates: tuple[float, float],
    tyre_rates: tuple[float, float],
    rear_rise: Callable[[float], float] | None = None,
) -> PitchEstimate:
    """Hand calculation: ``dF = -m a h / L``, pitch from the spring and tyre deflections.

    ``wheel_rates`` and ``tyre_rates`` are per side [N/m] (front, rear). The front end
    drops by ``dS / (2 k_f) + dF / (2 kt_f)``, the rear rises by
    ``dS / (2 k_r) + dF / (2 kt_r)``; the pitch is their sum over the wheelbase.
    ``rear_rise``, if given, maps the rear spring unloading per side [N] to the rear
    suspension extension [m] (e.g. the exact polytropic bellows law, which is markedly
    softer in rebound than its design-height rate).
    """
    e = lon.anti_dive if accel < 0 else lon.anti_squat
    m_h = sprung_mass * cog_height + unsprung[0] * radii[0] + unsprung[1] * radii[1]
    df = -accel * m_h / wheelbase
    ds = -(1.0 - e) * accel * sprung_mass * cog_height / wheelbase
    drop_f = ds / (2 * wheel_rates[0]) + df / (2 * tyre_rates[0])
    spring_r = ds / (2 * wheel_rates[1]) if rear_rise is None else rear_rise(ds / 2)
    rise_r = spring_r + df / (2 * tyre_rates[1])
    return PitchEstimate(df, ds, (drop_f + rise_r) / wheelbase)


@dataclass(frozen=True)
class CombinationEstimate:
    """Quasi-static axle-load changes of a tractor-semitrailer [N] (hand calculation)."""

    front: float  # tractor front axle (both tyres)
    rear: float  # tractor drive axle
    trailer: float  # the trailer's axle group (all tyres)
    kingpin: float  # extra load on the fifth wheel


def quasi_static_combination(
    accel: float,
    tractor_mh: float,
    trailer_mh: float,
    wheelbase: float,
    kingpin_ahead_of_rear: float,
    group_distance: float,
) -> CombinationEstimate:
    """Hand calculation of the braking (driving) load transfer of a combination.

    Each unit brakes its own mass (no coupling force). The trailer's couple
    ``C = -a (m h)_trailer`` moves ``C / group_distance`` from its axle group to the fifth
    wheel (the group's load change acting at its centre); the tractor carries its own
    ``-a (m h)_tractor / L`` from rear to front and the extra kingpin load split by the
    fifth wheel's position.

    Parameters
    ----------
    accel : float
        [m/s^2], negative braking.
    tractor_mh, trailer_mh : float
        ``sum m h`` of each unit [kg m]: sprung mass x CoG height plus the unsprung masses
        x their tyre radii.
    wheelbase, kingpin_ahead_of_rear, group_distance : float
        Tractor wheelbase, fifth wheel ahead of the drive axle, kingpin to the centre of
        the trailer's axle group [m].
    """
    df_tractor = -accel * tractor_mh / wheelbase
    dk = -accel * trailer_mh / group_distance
    share = kingpin_ahead_of_rear / wheelbase
    return CombinationEstimate(
        front=df_tractor + dk * share,
        rear=-df_tractor + dk * (1.0 - share),
        trailer=-dk,
        kingpin=dk,
    )

"""Static loads, bellows charge and joint positions derived from :class:`VehicleParams`.

Shared by the MJCF generator (``vehicle.mjcf``) and the model builder (``vehicle.model``),
so both write the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from truckroad_sim.vehicle.bellows import BellowsFit, fit_bellows
from truckroad_sim.vehicle.params import GRAVITY, Bellows, VehicleParams

__all__ = ["BIG_FORCE", "Derived", "bellows_fit", "derive"]

#: Stands in for an unbounded side of a one-sided force range [N].
BIG_FORCE = 1e9


@lru_cache(maxsize=8)
def _fit_cached(
    area: float,
    slope: float,
    volume: float,
    n: float,
    p_atm: float,
    n_pieces: int,
    lo: float,
    hi: float,
) -> BellowsFit:
    return fit_bellows(area, slope, volume, n, p_atm, n_pieces=n_pieces, fit_range=(lo, hi))


def bellows_fit(b: Bellows) -> BellowsFit:
    """ReLU-piece fit of the bellows hardware ``b`` (cached per hardware)."""
    return _fit_cached(
        b.area, b.area_slope, b.volume, b.polytropic_exponent, b.p_atm, b.n_pieces, *b.fit_range
    )


@dataclass(frozen=True)
class Derived:
    """Quantities derived from the parameters (all SI, per side where it says so).

    Attributes
    ----------
    sprung_mass : float
        Chassis mass including any kingpin load [kg].
    x_cm : float
        Sprung CoM ahead of the rear axle [m].
    pitch_inertia, roll_inertia, yaw_inertia : float
        Sprung mass inertias about its CoM [kg m^2] (yaw: no DOF, kept physically valid).
    cog_height : float
        Sprung CoG above the road at design height [m].
    roll_axis_height : float
        Height of the chassis roll hinge above the road [m] (= ``cog_height`` without
        ``Roll.roll_axis``).
    spring_force_front, spring_force_rear : float
        Static suspension force per side at the wheel [N].
    tyre_force_front, tyre_force_rear : float
        Static tyre force per side [N].
    tyre_deflection_front, tyre_deflection_rear : float
        Static tyre deflection [m].
    front_sag : float
        Static front suspension extension [m] (negative: below design height).
    bellows_force : float
        Static bellows force (gauge pressure x area) [N].
    bellows_pressure : float
        Static gauge pressure [Pa].
    charge : float
        Static bellows charge, act = C / (p_atm V0^n) [-].
    bellows_rate : float
        Bellows rate at design height [N/m] (bellows coordinates).
    wheel_rate_rear : float
        Rear suspension rate at the wheel, r^2 x bellows rate [N/m].
    charge_rate_raise, charge_rate_lower : float
        Valve flow limits as d(act)/dt [1/s] (lower is negative).
    qpos_static : numpy.ndarray
        Static joint positions [m, rad].
    """

    sprung_mass: float
    x_cm: float
    pitch_inertia: float
    roll_inertia: float
    yaw_inertia: float
    cog_height: float
    roll_axis_height: float
    spring_force_front: float
    spring_force_rear: float
    tyre_force_front: float
    tyre_force_rear: float
    tyre_deflection_front: float
    tyre_deflection_rear: float
    front_sag: float
    bellows_force: float
    bellows_pressure: float
    charge: float
    bellows_rate: float
    wheel_rate_rear: float
    charge_rate_raise: float
    charge_rate_lower: float
    qpos_static: np.ndarray

    @property
    def axle_loads(self) -> tuple[float, float]:
        """Static front and rear axle loads [kg] (sum of both tyres / g)."""
        return 2 * self.tyre_force_front / GRAVITY, 2 * self.tyre_force_rear / GRAVITY


def derive(p: VehicleParams) -> Derived:
    """Static loads, bellows charge and rates, and static joint positions of ``p``."""
    m, g, b = p.masses, p.geometry, p.bellows
    wb = g.wheelbase
    sf = m.front_axle_load - m.unsprung_front
    sr = m.rear_axle_load - m.unsprung_rear
    if sf <= 0 or sr <= 0:
        raise ValueError(f"{p.name}: axle loads must exceed the unsprung masses")
    m_tr = sf + sr
    x_tr = wb * sf / m_tr  # moment balance about the rear axle
    ms = m_tr + m.kingpin_load
    x_cm = (m_tr * x_tr + m.kingpin_load * m.fifth_wheel_ahead_of_rear) / ms
    x_kp = m.fifth_wheel_ahead_of_rear
    if m.payload_inertia:
        z_tr, z_kp = m.cog_height, m.kingpin_cog_height
        z_cm = (m_tr * z_tr + m.kingpin_load * z_kp) / ms
        bw, bh = m.kingpin_box
        # Parallel-axis shifts of the tractor and the kingpin block to the common CoG.
        ixx = (
            m.roll_inertia
            + m_tr * (z_tr - z_cm) ** 2
            + m.kingpin_load * ((bw**2 + bh**2) / 12 + (z_kp - z_cm) ** 2)
        )
        iyy = (
            m.pitch_inertia
            + m_tr * ((x_tr - x_cm) ** 2 + (z_tr - z_cm) ** 2)
            + m.kingpin_load * ((x_kp - x_cm) ** 2 + (z_kp - z_cm) ** 2)
        )
        izz = (
            m.yaw_inertia
            + m_tr * (x_tr - x_cm) ** 2
            + m.kingpin_load * ((x_kp - x_cm) ** 2 + bw**2 / 12)
        )
    else:
        z_cm = p.geometry.frame_height
        ixx = m.roll_inertia
        # Parallel-axis shift in x of the tractor and the kingpin point mass.
        iyy = m.pitch_inertia + m_tr * (x_tr - x_cm) ** 2 + m.kingpin_load * (x_kp - x_cm) ** 2
        izz = m.yaw_inertia
    if m.dynamic_index is not None:
        iyy = m.dynamic_index * ms * x_cm * (wb - x_cm)
    # Yaw is no DOF; it is only kept inside the triangle inequality (A + B >= C etc.).
    izz = min(max(izz, abs(iyy - ixx)), iyy + ixx)
    ro = p.roll
    if ro.roll_axis:
        h_ra = ro.roll_centre_rear + (ro.roll_centre_front - ro.roll_centre_rear) * x_cm / wb
    else:
        h_ra = z_cm
    f_front = ms * GRAVITY * x_cm / wb / 2
    f_rear = ms * GRAVITY * (wb - x_cm) / wb / 2
    t_front = f_front + m.unsprung_front * GRAVITY / 2
    t_rear = f_rear + m.unsprung_rear * GRAVITY / 2
    sag = -(f_front - p.leaf_front.design_force) / p.leaf_front.rate
    if sag <= -p.bumpstop_front.gap:
        raise ValueError(f"{p.name}: front static sag {sag * 1e3:.0f} mm reaches the bump stop")
    r = b.lever_ratio
    fb = f_rear / r
    fit = bellows_fit(b)
    per_act = float(fit.force_per_act(0.0))
    charge = (fb + b.p_atm * b.area) / per_act
    d = 1e-6
    kb = (
        -float(charge * (fit.force_per_act(d) - fit.force_per_act(-d)) / (2 * d))
        + b.p_atm * b.area_slope
    )
    # At fixed load, dF = per_act d(act) - kb de = 0 and de = r dz at the wheel.
    dact_dz = kb * r / per_act
    # Chassis heave/pitch that put the rear at design height and the front at its sag.
    theta = -sag / wb
    heave = -(x_cm - 0.0) * theta  # rear axle at x = 0: heave - (0 - x_cm) theta = 0
    qpos = np.zeros(7)
    qpos[0], qpos[1] = heave, theta
    return Derived(
        sprung_mass=ms,
        x_cm=x_cm,
        pitch_inertia=iyy,
        roll_inertia=ixx,
        yaw_inertia=izz,
        cog_height=z_cm,
        roll_axis_height=h_ra,
        spring_force_front=f_front,
        spring_force_rear=f_rear,
        tyre_force_front=t_front,
        tyre_force_rear=t_rear,
        tyre_deflection_front=t_front / p.tyre_front.stiffness,
        tyre_deflection_rear=t_rear / p.tyre_rear.stiffness,
        front_sag=sag,
        bellows_force=fb,
        bellows_pressure=fb / b.area,
        charge=charge,
        bellows_rate=kb,
        wheel_rate_rear=kb * r**2,
        charge_rate_raise=dact_dz * p.valve.raise_rate,
        charge_rate_lower=-dact_dz * p.valve.lower_rate,
        qpos_static=qpos,
    )

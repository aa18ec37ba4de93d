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

__all__ = ["BIG_FORCE", "CHARGE_RANGE", "Derived", "TrailerDerived", "bellows_fit", "derive"]

#: Stands in for an unbounded side of a one-sided force range [N].
BIG_FORCE = 1e9
#: Range of the bellows charge act (absolute pressure at design height [atm]) that the
#: MJCF's integrator actuators allow (``actrange``). MuJoCo clamps act to it on the first
#: step, so a static charge outside it is no equilibrium: the truck would sink silently.
CHARGE_RANGE = (0.05, 20.0)


def _check_charge(p: VehicleParams, charge: float, pressure: float, where: str, load: str) -> None:
    """Refuse a static bellows charge outside :data:`CHARGE_RANGE` (MuJoCo would clamp it)."""
    lo, hi = CHARGE_RANGE
    if not lo <= charge <= hi:
        raise ValueError(
            f"{p.name}: {where}: static charge {charge:.3g} (gauge pressure "
            f"{pressure / 1e5:.3g} bar) is outside the model's range {lo:g}..{hi:g} atm for "
            f"{load}; the bellows cannot carry this load: give a larger {where}.area or "
            f"{where}.lever_ratio (real bellows work below about 8 bar)"
        )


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
class TrailerDerived:
    """Static quantities of the semitrailer (``Trailer.enabled``), SI, per side where stated.

    Attributes
    ----------
    sprung_mass : float
        Tare sprung mass plus payload [kg].
    x_cg : float
        Sprung CoG behind the kingpin [m].
    cog_height : float
        Sprung CoG above the road [m].
    roll_inertia, pitch_inertia, yaw_inertia : float
        About the sprung CoG [kg m^2] (tare and payload block, parallel-axis theorem).
    kingpin_force : float
        Vertical load the trailer puts on the fifth wheel [N].
    axle_spring_force : float
        Static suspension force per axle side at the wheel [N] (all six equal: one
        valve, equal charge, equal height).
    tyre_force : float
        Static tyre force per axle side [N].
    tyre_deflection : float
        Static tyre deflection [m].
    extension : float
        Static suspension extension [m]: the kingpin height change the tractor's static
        pitch gives (the trailer body stays level).
    bellows_force, bellows_pressure, charge, bellows_rate, wheel_rate : float
        As in :class:`Derived`, for one trailer bellows at the static extension.
    charge_rate_raise, charge_rate_lower : float
        The trailer valve's flow limits as d(act)/dt [1/s].
    x_axles : numpy.ndarray
        Axle positions ahead of the tractor's rear axle [m] (negative: behind it).
    """

    sprung_mass: float
    x_cg: float
    cog_height: float
    roll_inertia: float
    pitch_inertia: float
    yaw_inertia: float
    kingpin_force: float
    axle_spring_force: float
    tyre_force: float
    tyre_deflection: float
    extension: float
    bellows_force: float
    bellows_pressure: float
    charge: float
    bellows_rate: float
    wheel_rate: float
    charge_rate_raise: float
    charge_rate_lower: float
    x_axles: np.ndarray

    @property
    def axle_loads(self) -> np.ndarray:
        """Static load of each trailer axle [kg] (both tyres / g)."""
        return np.full(self.x_axles.size, 2 * self.tyre_force / GRAVITY)

    @property
    def kingpin_load(self) -> float:
        """Kingpin load [kg]."""
        return self.kingpin_force / GRAVITY


def _trailer_mass(p: VehicleParams) -> tuple[float, float, float, float, float, float]:
    """(mass, x behind the kingpin, z, Ixx, Iyy, Izz about the CoG) of the trailer body."""
    t = p.trailer
    mt, mp = t.tare_sprung, t.payload
    ms = mt + mp
    x = (mt * t.tare_cog_behind_kingpin + mp * t.payload_cog_behind_kingpin) / ms
    z = (mt * t.tare_cog_height + mp * t.payload_cog_height) / ms
    bl, bw, bh = t.payload_box
    dxt, dzt = t.tare_cog_behind_kingpin - x, t.tare_cog_height - z
    dxp, dzp = t.payload_cog_behind_kingpin - x, t.payload_cog_height - z
    # tare about its own CoG plus the payload block, both shifted to the common CoG
    ixx = t.tare_roll_inertia + mt * dzt**2 + mp * ((bw**2 + bh**2) / 12 + dzp**2)
    iyy = (
        t.tare_pitch_inertia
        + mt * (dxt**2 + dzt**2)
        + mp * ((bl**2 + bh**2) / 12 + dxp**2 + dzp**2)
    )
    izz = t.tare_yaw_inertia + mt * dxt**2 + mp * ((bl**2 + bw**2) / 12 + dxp**2)
    return ms, x, z, ixx, iyy, izz


def _bellows_statics(b: Bellows, fb: float, e: float) -> tuple[float, float, float]:
    """(charge, bellows rate [N/m], d(act)/d(bellows extension)) of force ``fb`` at ``e``."""
    fit = bellows_fit(b)
    per_act = float(fit.force_per_act(e))
    charge = (fb + b.p_atm * (b.area + b.area_slope * e)) / per_act
    d = 1e-6
    kb = (
        -float(charge * (fit.force_per_act(e + d) - fit.force_per_act(e - d)) / (2 * d))
        + b.p_atm * b.area_slope
    )
    return charge, kb, kb / per_act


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
    #: The semitrailer's statics (None without a trailer).
    trailer: TrailerDerived | None = None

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
    for axle, load, unsprung in (
        ("front", m.front_axle_load, m.unsprung_front),
        ("rear", m.rear_axle_load, m.unsprung_rear),
    ):
        if load <= unsprung:
            raise ValueError(
                f"{p.name}: masses.{axle}_axle_load = {load!r} kg must exceed "
                f"masses.unsprung_{axle} = {unsprung!r} kg; axle loads must exceed the "
                "unsprung masses (the axle load includes the axle, its wheels and brakes)"
            )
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
    tr = p.trailer
    f_kp, t_mass = 0.0, None
    if tr.enabled:
        if m.kingpin_load:
            raise ValueError(
                f"{p.name}: Masses.kingpin_load = {m.kingpin_load:g} kg with the trailer on; "
                "the trailer body replaces the kingpin point mass (set it to 0)"
            )
        t_mass = _trailer_mass(p)
        lg = float(np.mean(tr.axle_offsets))
        if not 0.0 < t_mass[1] < lg:
            raise ValueError(
                f"{p.name}: trailer CoG {t_mass[1]:.2f} m behind the kingpin must lie between "
                f"the kingpin and the axle-group centre ({lg:.2f} m); check "
                f"trailer.payload_cog_behind_kingpin = {tr.payload_cog_behind_kingpin!r} m, "
                f"trailer.tare_cog_behind_kingpin = {tr.tare_cog_behind_kingpin!r} m and "
                f"trailer.axle_offsets = {tr.axle_offsets!r} m"
            )
        # Equal axle loads (one valve: equal charge at equal height): the group acts at
        # its centre; moments about the kingpin give the group and kingpin loads.
        f_kp = t_mass[0] * GRAVITY * (1.0 - t_mass[1] / lg)
    f_front = (ms * GRAVITY * x_cm + f_kp * x_kp) / wb / 2
    f_rear = (ms * GRAVITY * (wb - x_cm) + f_kp * (wb - x_kp)) / wb / 2
    if f_front <= 0 or f_rear <= 0:
        # the sprung CoM (with any kingpin load) outside the axles: a tyre would pull
        raise ValueError(
            f"{p.name}: static spring force per side front {f_front:.4g} N, rear {f_rear:.4g} N: "
            f"the sprung CoM ({x_cm:.3g} m ahead of the rear axle) must lie between the axles "
            f"(geometry.wheelbase = {wb!r} m); check masses.fifth_wheel_ahead_of_rear = "
            f"{x_kp!r} m and the loads"
        )
    t_front = f_front + m.unsprung_front * GRAVITY / 2
    t_rear = f_rear + m.unsprung_rear * GRAVITY / 2
    sag = -(f_front - p.leaf_front.design_force) / p.leaf_front.rate
    bs = p.bumpstop_front
    if sag <= -bs.gap or sag >= bs.rebound_limit:
        stop, travel = (
            ("bump", f"bumpstop_front.gap = {bs.gap!r} m")
            if sag < 0
            else (
                "rebound",
                f"bumpstop_front.rebound_limit = {bs.rebound_limit!r} m",
            )
        )
        raise ValueError(
            f"{p.name}: front static sag {sag * 1e3:.0f} mm reaches the {stop} stop "
            f"({travel}): the front corner load {f_front:.4g} N differs too much from "
            f"leaf_front.design_force = {p.leaf_front.design_force:.4g} N at "
            f"leaf_front.rate = {p.leaf_front.rate:.4g} N/m; set design_force to the corner "
            "load (the steel spring's design height)"
        )
    r = b.lever_ratio
    fb = f_rear / r
    charge, kb, dact_de = _bellows_statics(b, fb, 0.0)
    _check_charge(p, charge, fb / b.area, "bellows", f"a rear corner load of {f_rear:.4g} N")
    # At fixed load, dF = per_act d(act) - kb de = 0 and de = r dz at the wheel.
    dact_dz = dact_de * r
    # Chassis heave/pitch that put the rear at design height and the front at its sag.
    theta = -sag / wb
    heave = -(x_cm - 0.0) * theta  # rear axle at x = 0: heave - (0 - x_cm) theta = 0
    qpos = np.zeros(7)
    qpos[0], qpos[1] = heave, theta
    td = None
    if t_mass is not None:
        td = _trailer_derived(p, t_mass, f_kp, x_kp * sag / wb)
        # Tree order: chassis (3), semitrailer pitch and roll (a level body: its pitch
        # cancels the chassis's), front and rear axle (4), trailer axles (2 each).
        qpos = np.concatenate([qpos[:3], [-theta, 0.0], qpos[3:], np.zeros(2 * td.x_axles.size)])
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
        trailer=td,
    )


def _trailer_derived(
    p: VehicleParams, t_mass: tuple[float, ...], f_kp: float, extension: float
) -> TrailerDerived:
    """Statics of the trailer: loads, tyre deflection, bellows charge at ``extension``."""
    tr = p.trailer
    ms, x, z, ixx, iyy, izz = t_mass
    n_ax = len(tr.axle_offsets)
    f_ax = (ms * GRAVITY - f_kp) / (2 * n_ax)
    t_ax = f_ax + tr.unsprung_per_axle * GRAVITY / 2
    b = tr.bellows
    r = b.lever_ratio
    fb = f_ax / r
    eb = r * extension
    stop = tr.bumpstop
    if extension <= -stop.gap or extension >= stop.rebound_limit:
        raise ValueError(
            f"{p.name}: trailer static extension {extension * 1e3:.0f} mm (the kingpin height "
            "change of the tractor's static pitch) reaches a stop of trailer.bumpstop (gap "
            f"{stop.gap!r} m, rebound_limit {stop.rebound_limit!r} m); level the tractor's "
            "front (leaf_front.design_force) or give the trailer more travel"
        )
    charge, kb, dact_de = _bellows_statics(b, fb, eb)
    _check_charge(
        p,
        charge,
        fb / (b.area + b.area_slope * eb),
        "trailer.bellows",
        f"a trailer axle side load of {f_ax:.4g} N",
    )
    dact_dz = dact_de * r
    return TrailerDerived(
        sprung_mass=ms,
        x_cg=x,
        cog_height=z,
        roll_inertia=ixx,
        pitch_inertia=iyy,
        yaw_inertia=min(max(izz, abs(iyy - ixx)), iyy + ixx),
        kingpin_force=f_kp,
        axle_spring_force=f_ax,
        tyre_force=t_ax,
        tyre_deflection=t_ax / tr.tyre.stiffness,
        extension=extension,
        bellows_force=fb,
        bellows_pressure=fb / (b.area + b.area_slope * eb),
        charge=charge,
        bellows_rate=kb,
        wheel_rate=kb * r**2,
        charge_rate_raise=dact_dz * tr.valve.raise_rate,
        charge_rate_lower=-dact_dz * tr.valve.lower_rate,
        x_axles=p.masses.fifth_wheel_ahead_of_rear - np.asarray(tr.axle_offsets, float),
    )

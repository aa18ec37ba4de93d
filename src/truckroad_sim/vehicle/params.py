"""Truck parameters as frozen dataclasses, and the presets (``PRESETS``).

Presets: ``thesis`` (the oracle), ``unladen`` (solo tractor), ``laden_40t`` (tractor with
the kingpin load as a point mass), ``empty_trailer`` and ``combination_40t`` (tractor and
semitrailer body, :class:`Trailer`).

All quantities are SI (m, kg, s, N, Pa) unless a name says otherwise. Tags in comments:
[S] public source, [D] derived, [E] engineering estimate, [T] thesis (Lundstrom 2009).
Every default is traced in ``models/README.md``.

Sign conventions: suspension extension is positive in rebound (frame moves away from
axle); the thesis's deflection ``y = x_us - x_s`` is its negative. Corners are ordered
front-left, front-right, rear-left, rear-right (FL, FR, RL, RR).
"""

from __future__ import annotations

import itertools
import math
import numbers
import warnings
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from truckroad_sim.constants import GRAVITY
from truckroad_sim.thesis import THESIS_QUARTER_CAR
from truckroad_sim.vehicle.air import AirSupply
from truckroad_sim.vehicle.bellows import volume_for_rate
from truckroad_sim.vehicle.longitudinal import Longitudinal
from truckroad_sim.vehicle.tyre import TyreFootprint

__all__ = [
    "GRAVITY",
    "PRESETS",
    "THESIS_QUARTER_CAR",
    "Bellows",
    "BumpStop",
    "Damper",
    "Ecu",
    "Geometry",
    "LeafSpring",
    "Masses",
    "Roll",
    "Trailer",
    "Tyre",
    "Valve",
    "VehicleParams",
    "combination_40t",
    "empty_trailer",
    "laden_40t",
    "preset",
    "thesis",
    "unladen",
]


# --- validation --------------------------------------------------------------------------
# Every class checks its own fields at construction (the earliest point, so a bad value
# never reaches MuJoCo or a NaN in a simulation); checks that need more than one class
# (loads against bump-stop travel, bellows pressure against the model's charge range, the
# trailer's CoG against its axles) run in ``vehicle.statics.derive``, i.e. at build_model,
# where the full field path is known. Messages: ``Class.field = value unit: rule; hint``.


def _is_real(v: Any) -> bool:
    """A finite real number (not a bool: ``True`` would pass as 1 otherwise)."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and math.isfinite(v)


def _fail(obj: Any, name: str, value: Any, unit: str, rule: str, hint: str = "") -> None:
    u = f" {unit}" if unit else ""
    tail = f"; {hint}" if hint else ""
    raise ValueError(f"{type(obj).__name__}.{name} = {value!r}{u}: {rule}{tail}")


def _positive(obj: Any, unit: str, hint: str, *names: str) -> None:
    """Each named field must be a finite number > 0."""
    for name in names:
        v = getattr(obj, name)
        if not (_is_real(v) and v > 0):
            _fail(obj, name, v, unit, "must be a positive finite number", hint)


def _non_negative(obj: Any, unit: str, hint: str, *names: str) -> None:
    """Each named field must be a finite number >= 0."""
    for name in names:
        v = getattr(obj, name)
        if not (_is_real(v) and v >= 0):
            _fail(obj, name, v, unit, "must be a finite number >= 0", hint)


def _finite(obj: Any, unit: str, hint: str, *names: str) -> None:
    """Each named field must be a finite number (any sign)."""
    for name in names:
        v = getattr(obj, name)
        if not _is_real(v):
            _fail(obj, name, v, unit, "must be a finite number", hint)


def _in_range(obj: Any, name: str, lo: float, hi: float, unit: str, hint: str) -> None:
    """Field ``name`` must be a finite number in [lo, hi]."""
    v = getattr(obj, name)
    if not (_is_real(v) and lo <= v <= hi):
        _fail(obj, name, v, unit, f"must be in [{lo:g}, {hi:g}]", hint)


def _positive_tuple(obj: Any, name: str, n: int, unit: str, hint: str) -> None:
    """Field ``name`` must be a tuple of ``n`` positive finite numbers."""
    v = getattr(obj, name)
    if not (isinstance(v, tuple | list) and len(v) == n and all(_is_real(x) and x > 0 for x in v)):
        _fail(obj, name, v, unit, f"must be {n} positive finite numbers", hint)


@dataclass(frozen=True)
class Geometry:
    """Layout [m]. x is forward from the rear axle, y to the left, z up from the road."""

    wheelbase: float = 3.70  # [E]
    track_front: float = 2.05  # [E]
    track_rear: float = 1.82  # [E] centre of the dual pair
    spring_spacing_front: float = 0.90  # [E] leaf springs under the frame rails
    bellows_spacing_rear: float = 1.25  # [E] sets roll stiffness
    sensor_y: float = 0.43  # [E] level sensor on the left frame rail
    tyre_radius_front: float = 0.538  # [D] 315/80R22.5
    tyre_radius_rear: float = 0.506  # [D] 315/70R22.5
    frame_height: float = 1.0  # [E] visual only: top of frame above road

    def __post_init__(self) -> None:
        _positive(
            self,
            "m",
            "lengths are in metres",
            "wheelbase",
            "track_front",
            "track_rear",
            "spring_spacing_front",
            "bellows_spacing_rear",
            "tyre_radius_front",
            "tyre_radius_rear",
            "frame_height",
        )
        _finite(self, "m", "lateral offset of the level sensor from the centre line", "sensor_y")


@dataclass(frozen=True)
class Masses:
    """Static axle loads [kg] and inertias; sprung mass and CoM follow from them.

    ``front_axle_load``/``rear_axle_load`` are the tractor's own axle loads (including its
    unsprung masses); ``kingpin_load`` is a semitrailer's load on the fifth wheel as a mass
    rigidly attached to the chassis (``laden_40t``: no trailer dynamics). For the trailer
    as its own articulated body use :class:`Trailer` instead (then ``kingpin_load`` must
    be 0; the trailer presets).

    With ``payload_inertia`` the sprung inertias follow the mass layout: the tractor's own
    inertias about its CoG (at ``cog_height``) plus the kingpin load as a block of the
    payload's cross-section ``kingpin_box`` (width, height) with its CoG at
    ``kingpin_cog_height``, all shifted to the common CoG by the parallel-axis theorem. The
    kingpin load has no pitch or yaw inertia of its own (the fifth wheel is free in pitch;
    the trailer's own pitch inertia is the trailer's). Without it (the old model) roll
    inertia is ``roll_inertia`` at every load and heights are ignored.
    """

    front_axle_load: float = 5000.0  # [E] unladen
    rear_axle_load: float = 2600.0  # [E] unladen
    unsprung_front: float = 650.0  # [E]
    unsprung_rear: float = 1200.0  # [E] axle, hubs, dual wheels, brakes
    pitch_inertia: float = 13000.0  # [E] tractor sprung mass about its CoM [kg m^2]
    roll_inertia: float = 4000.0  # [E] [kg m^2]
    yaw_inertia: float = 14000.0  # [E] [kg m^2]; no yaw DOF, kept for the visual body
    axle_roll_inertia_front: float = 400.0  # [E] ~ 650 kg x (0.78 m)^2
    axle_roll_inertia_rear: float = 700.0  # [E] ~ 1200 kg x (0.76 m)^2
    kingpin_load: float = 0.0  # [kg]
    fifth_wheel_ahead_of_rear: float = 0.55  # [E] [m]
    #: If set, pitch inertia of the whole sprung mass is ``dynamic_index * M a b`` (a, b:
    #: CoM to axles); 1.0 decouples front and rear ends (used by ``thesis``).
    dynamic_index: float | None = None
    #: Switch: inertias and CoG height follow the payload layout (see the class docstring).
    payload_inertia: bool = True
    cog_height: float = 1.10  # [E] tractor sprung CoG above the road [m]
    kingpin_cog_height: float = 2.0  # [E] CoG of the payload share at the kingpin [m]
    kingpin_box: tuple[float, float] = (2.48, 2.6)  # [E] payload block width, height [m]

    def __post_init__(self) -> None:
        _positive(
            self,
            "kg",
            "axle loads include the unsprung masses; every moving body needs a mass",
            "front_axle_load",
            "rear_axle_load",
            "unsprung_front",
            "unsprung_rear",
        )
        _non_negative(self, "kg", "0 for a solo tractor", "kingpin_load")
        _positive(
            self,
            "kg m^2",
            "inertias about the body's own CoG",
            "pitch_inertia",
            "roll_inertia",
            "yaw_inertia",
            "axle_roll_inertia_front",
            "axle_roll_inertia_rear",
        )
        _finite(self, "m", "fifth wheel ahead of the rear axle", "fifth_wheel_ahead_of_rear")
        _positive(self, "m", "heights above the road", "cog_height", "kingpin_cog_height")
        _positive_tuple(self, "kingpin_box", 2, "m", "payload block (width, height)")
        if self.dynamic_index is not None:
            _positive(self, "", "None to use the inertias; 1 decouples the axles", "dynamic_index")


@dataclass(frozen=True)
class Tyre:
    """Tyre (or dual pair) per side: a one-sided linear spring (lift-off) with damping."""

    stiffness: float  # [N/m]
    damping: float = 0.0  # [Ns/m] [E] 0: the thesis quarter car has none

    def __post_init__(self) -> None:
        _positive(self, "N/m", "vertical rate per side (dual pair: both tyres)", "stiffness")
        _non_negative(self, "Ns/m", "0: undamped, as the thesis quarter car", "damping")


@dataclass(frozen=True)
class LeafSpring:
    """Front leaf spring per side, rate at the wheel.

    ``design_force`` is the spring force [N] at design height; a different load moves
    the front by ``(F - design_force) / rate`` (steel springs do not level).
    """

    rate: float = 300e3  # [E] N/m
    design_force: float = (5000.0 - 650.0) / 2 * GRAVITY  # [D] unladen front corner load

    def __post_init__(self) -> None:
        _positive(self, "N/m", "leaf rate at the wheel", "rate")
        _finite(self, "N", "spring force at design height", "design_force")


@dataclass(frozen=True)
class Damper:
    """Asymmetric damper at the wheel, optional blow-off (digressive) knee.

    Below ``knee_velocity`` [m/s] the force is ``-c v`` with ``c`` = ``rebound`` for
    ``v > 0`` and ``compression`` for ``v < 0``; above it the slope is
    ``knee_slope_ratio * c``.
    """

    rebound: float  # [Ns/m]
    compression: float  # [Ns/m]
    knee_velocity: float | None = None  # [m/s]
    knee_slope_ratio: float = 0.4  # [-] [E] 0.25-0.5

    def __post_init__(self) -> None:
        _non_negative(self, "Ns/m", "0 removes the damping", "rebound", "compression")
        if self.knee_velocity is not None:
            _positive(self, "m/s", "None for a linear damper", "knee_velocity")
        _in_range(
            self, "knee_slope_ratio", 0.0, 1.0, "",
            "the slope above the blow-off knee as a fraction of the slope below (0.25-0.5)",
        )  # fmt: skip
        if self.compression > self.rebound:
            # Unusual but not impossible (a reversed asymmetry study): warn, do not refuse.
            warnings.warn(
                f"Damper: compression {self.compression!r} Ns/m > rebound {self.rebound!r} Ns/m; "
                "truck dampers are usually 2-4 times stiffer in rebound (swapped arguments?)",
                UserWarning,
                stacklevel=3,
            )


@dataclass(frozen=True)
class BumpStop:
    """Progressive rubber bump stop and a rebound limit, at the wheel.

    The bump-stop force is ``sum_i rate_i max(0, -x - gap - onset_i)`` for extension x:
    rates add up to 1, 4 and 12 kN/mm after 0, 10 and 20 mm [E].
    """

    gap: float = 0.075  # [E] compression travel from design height to contact [m]
    onsets: tuple[float, ...] = (0.0, 0.010, 0.020)  # [m]
    rates: tuple[float, ...] = (1e6, 3e6, 8e6)  # [N/m], added at each onset
    rebound_limit: float = 0.100  # [E] extension travel to the rebound stop [m]
    rebound_rate: float = 10e6  # [E] [N/m]

    def __post_init__(self) -> None:
        _positive(
            self,
            "m",
            "travel from design height to the stop; <= 0 puts the truck on it at rest",
            "gap",
            "rebound_limit",
        )
        _non_negative(self, "N/m", "stiffness of the rebound stop", "rebound_rate")
        on, rates = self.onsets, self.rates
        if not isinstance(on, tuple | list) or not all(_is_real(x) and x >= 0 for x in on):
            _fail(
                self,
                "onsets",
                on,
                "m",
                "must be finite numbers >= 0",
                "contact travel of each piece",
            )
        if list(on) != sorted(on):
            _fail(self, "onsets", on, "m", "must be in increasing order", "progressive rubber stop")
        if not isinstance(rates, tuple | list) or not all(_is_real(x) and x >= 0 for x in rates):
            _fail(
                self,
                "rates",
                rates,
                "N/m",
                "must be finite numbers >= 0",
                "rate added at each onset",
            )
        if len(on) != len(rates):
            _fail(
                self,
                "rates",
                rates,
                "N/m",
                f"must have one rate per onset ({len(on)} onsets, {len(rates)} rates)",
                "rates[i] is the rate added at onsets[i]",
            )


def _thesis_bellows_volume() -> float:
    # Calibrate V0 so that the thesis corner load gives ks = 297.49 N/mm at the wheel:
    # bellows rate = ks / r^2, bellows force = Ms g / r.
    r = 1.5
    return volume_for_rate(
        THESIS_QUARTER_CAR["ks"] / r**2,
        THESIS_QUARTER_CAR["ms"] * GRAVITY / r,
        0.0455,
        -0.02,
        1.38,
        101325.0,
    )


@dataclass(frozen=True)
class Bellows:
    """Rear air bellows hardware (identical left and right).

    ``lever_ratio`` r: bellows travel = r x wheel travel, wheel force = r x bellows force.
    """

    area: float = 0.0455  # [E] effective area at design height [m^2]
    area_slope: float = -0.02  # [E] dA/de [m^2/m]: area grows 2 cm^2 per 10 mm compression
    volume: float = field(default_factory=_thesis_bellows_volume)  # [D] ~10.8 L
    polytropic_exponent: float = 1.38  # [S] 1.3-1.4 dynamic
    p_atm: float = 101325.0  # [Pa]
    lever_ratio: float = 1.5  # [E] 1.0-1.6
    n_pieces: int = 12  # ReLU pieces of the fit (one actuator each)
    fit_range: tuple[float, float] = (-0.15, 0.16)  # bellows extension range [m]

    def __post_init__(self) -> None:
        _positive(self, "m^2", "effective area at design height", "area")
        _finite(self, "m^2/m", "dA/de, negative: area grows in compression", "area_slope")
        _positive(self, "m^3", "air volume at design height (bellows and piston)", "volume")
        _positive(self, "Pa", "atmospheric pressure, 101325 Pa at sea level", "p_atm")
        _positive(self, "", "bellows travel per wheel travel (1.0-1.7)", "lever_ratio")
        _in_range(
            self, "polytropic_exponent", 1.0, 1.67, "",
            "1.0 isothermal to 1.4 adiabatic for air (1.3-1.4 dynamic)",
        )  # fmt: skip
        k = self.n_pieces
        if not (isinstance(k, numbers.Integral) and not isinstance(k, bool) and k >= 1):
            _fail(self, "n_pieces", k, "", "must be an integer >= 1", "12 fits to < 0.1 %")
        fr = self.fit_range
        if not (
            isinstance(fr, tuple | list)
            and len(fr) == 2
            and all(_is_real(x) for x in fr)
            and fr[0] < 0.0 < fr[1]
        ):
            _fail(
                self,
                "fit_range",
                fr,
                "m",
                "must be (lower < 0, upper > 0)",
                "bellows extension range around the design height 0",
            )
        # The law A / V^n needs a positive area and volume over the whole fit range: a
        # small volume is emptied by a long compression (V0 + A0 e + a1 e^2 / 2 <= 0).
        # A is linear and V' = A, so with A > 0 at both ends V is monotonic: the ends suffice.
        hint = (
            "it must stay positive: give a larger volume or area, or a shorter fit_range "
            "(at least the travel to the stops times lever_ratio)"
        )
        for e in fr:
            a = self.area + self.area_slope * e
            if a <= 0:
                rule = f"the bellows area is {a:.3g} m^2 at e = {e:g} m (fit_range {tuple(fr)})"
                _fail(self, "area_slope", self.area_slope, "m^2/m", rule, hint)
        vol = self.volume + self.area * fr[0] + 0.5 * self.area_slope * fr[0] ** 2
        if vol <= 0:
            rule = f"the bellows volume is {vol:.3g} m^3 at e = {fr[0]:g} m (fit_range {tuple(fr)})"
            _fail(self, "volume", self.volume, "m^3", rule, hint)


@dataclass(frozen=True)
class Valve:
    """Level valve feeding both rear bellows (one valve, as with one level sensor).

    Flow limits are stated as the level rates [m/s] they give at design height; the
    charge rate is derived per load at design height (see ``vehicle.model``).
    """

    raise_rate: float = 0.010  # [E] m/s
    lower_rate: float = 0.015  # [E] m/s
    dead_time: float = 0.15  # [E] s, solenoid plus pneumatic delay

    def __post_init__(self) -> None:
        _positive(
            self,
            "m/s",
            "level rate at design height at full valve opening",
            "raise_rate",
            "lower_rate",
        )
        _non_negative(self, "s", "solenoid plus pneumatic delay", "dead_time")


@dataclass(frozen=True)
class Ecu:
    """Level controller (ELC/ECAS) holding the commanded level at the rear-left sensor.

    Runs every ``period`` seconds between rollout chunks (see ``sim``). The level is
    first-order low-pass filtered with ``tau_drive`` while driving and ``tau_standstill``
    below ``standstill_speed``. Outside the dead band the valve gets one pulse of the
    length that removes the filtered error at the valve's nominal rate, then the ECU
    waits ``hold_factor * tau`` for the filter to catch up (with ``hold_by_mode``, at
    standstill only ``hold_factor * tau_standstill``, whatever mode decided the pulse).
    """

    period: float = 0.01  # [E] s, ECU sampling
    tau_drive: float = 5.0  # [E] s, "long-term average"
    tau_standstill: float = 0.3  # [E] s
    deadband_drive: float = 0.008  # [E] m
    deadband_standstill: float = 0.004  # [E] m
    standstill_speed: float = 0.5  # [E] m/s
    hold_factor: float = 2.0  # [E]
    # [D] True: at standstill the hold after the last pulse is hold_factor * tau_standstill
    # even if the pulse was decided while driving (the ECU switches to its standstill
    # logic on stopping); False (default, all results so far): the hold of the mode the
    # pulse was decided in, so a correction just before a stop blocks it for
    # hold_factor * tau_drive (10 s). Published descriptions of production air
    # suspensions switch by mode as True does: the Range Rover (L322) EAS monitors its
    # height sensors through a "fast" filter when stationary or during a height change
    # and a "slow" one when moving. The change-in-progress part is not modelled: while
    # driving, a commanded change of more than max_pulse at the valve rate waits the
    # driving hold between its pulses.
    hold_by_mode: bool = False
    max_pulse: float = 3.0  # [E] s
    nl2: float = -0.025  # [E] m, "lower for high speed"
    nl3: float = 0.040  # [E] m
    lower_limit: float = -0.070  # [E] m, presets are clipped to the limits
    upper_limit: float = 0.090  # [E] m
    speed_dependent: bool = False
    lower_above: float = 75.0 / 3.6  # [E] m/s
    raise_below: float = 60.0 / 3.6  # [E] m/s

    def __post_init__(self) -> None:
        _positive(
            self,
            "s",
            "ECU sampling period and filter time constants",
            "period",
            "tau_drive",
            "tau_standstill",
            "max_pulse",
        )
        _non_negative(
            self,
            "m",
            "half-width of the band the level may leave without a correction",
            "deadband_drive",
            "deadband_standstill",
        )
        _non_negative(
            self, "m/s", "speed below which the truck counts as standing", "standstill_speed"
        )
        _non_negative(self, "", "hold after a pulse, in filter time constants", "hold_factor")
        _finite(self, "m", "level commands relative to design height", "nl2", "nl3")
        _finite(self, "m", "level limits relative to design height", "lower_limit", "upper_limit")
        if not self.lower_limit < self.upper_limit:
            _fail(
                self,
                "lower_limit",
                self.lower_limit,
                "m",
                f"must be below upper_limit = {self.upper_limit!r} m",
                "the limits bound the commanded level (lower is usually negative)",
            )
        for name in ("nl2", "nl3"):
            # the ECU would clip the preset to the limits: a level asked for and never
            # reached, without a word
            _in_range(
                self,
                name,
                self.lower_limit,
                self.upper_limit,
                "m",
                "a level preset must lie within lower_limit..upper_limit (the ECU clips "
                "to them); move the preset or widen the limits",
            )
        _non_negative(
            self,
            "m/s",
            "speed thresholds of the speed-dependent level",
            "lower_above",
            "raise_below",
        )
        if self.raise_below > self.lower_above:
            _fail(
                self,
                "raise_below",
                self.raise_below,
                "m/s",
                f"must not exceed lower_above = {self.lower_above!r} m/s",
                "the two thresholds form a hysteresis band",
            )


@dataclass(frozen=True)
class Roll:
    """Roll axis and anti-roll bars of the tractor.

    With ``roll_axis`` the chassis roll hinge lies on the roll axis, the line through the
    front and rear roll centres (heights above the road), evaluated at the sprung CoG; the
    sprung CoG above it makes gravity a destabilising roll moment ``M g h phi`` (h: CoG
    above the roll axis) and the roll inertia about the axis ``I_xx + M h^2``. Without it
    the hinge passes through the CoG (the classical ride model: no gravity roll moment).

    With ``anti_roll_bars`` a torsion bar per axle resists the roll of the chassis relative
    to the axle, ``M = -k (phi_chassis - phi_axle)``.
    """

    roll_centre_front: float = 0.60  # [E] leaf-sprung beam axle: near spring-seat height [m]
    roll_centre_rear: float = 0.85  # [E] air-suspended drive axle, V-rod or A-frame [m]
    anti_roll_front: float = 150e3  # [E] [N m/rad]
    anti_roll_rear: float = 300e3  # [E] [N m/rad]
    roll_axis: bool = True  # switch
    anti_roll_bars: bool = True  # switch

    def __post_init__(self) -> None:
        _finite(
            self, "m", "roll-centre heights above the road", "roll_centre_front", "roll_centre_rear"
        )
        _non_negative(self, "N m/rad", "0 removes the bar", "anti_roll_front", "anti_roll_rear")


def _trailer_bellows() -> Bellows:
    # Trailing-arm air suspension: bellows behind the axle, 1.7 x wheel travel [E]; 20 L
    # (bellows and piston volume) gives about 1.3 Hz laden per axle side [E].
    return Bellows(volume=0.020, lever_ratio=1.7, n_pieces=6)


@dataclass(frozen=True)
class Trailer:
    """Tri-axle semitrailer coupled at the tractor's fifth wheel (``enabled``: off by default).

    The trailer is a rigid sprung body hinged to the tractor chassis at the kingpin: pitch
    free, roll through the fifth wheel's roll stiffness. It carries its tare and a payload
    block (mass, box size, CoG position; the inertias follow from the layout by the
    parallel-axis theorem). Each of its three solid axles (heave and roll) has an air
    bellows, a damper and a bump stop per side and a tyre per side; all six bellows are
    fed by one level valve, controlled by a second level controller with the tractor ECU's
    logic (``VehicleParams.ecu``) on the trailer's own level sensor. With the air supply on
    (``VehicleParams.air``) that valve draws on the tractor's reservoir, in one time order
    with the tractor's valve (``vehicle.air``). With the trailer on, it replaces the
    kingpin point mass (``Masses.kingpin_load`` must be 0).

    Lengths are rearward from the kingpin (x) and above the road (z) [m]; masses [kg].
    """

    enabled: bool = False  # switch
    kingpin_height: float = 1.15  # [E] fifth-wheel coupling height above the road
    axle_offsets: tuple[float, ...] = (6.39, 7.70, 9.01)  # [E] kingpin to each axle, 1.31 m
    track: float = 2.04  # [E] single wide-base tyres
    bellows_spacing: float = 1.30  # [E] sets the trailer's suspension roll stiffness
    sensor_y: float = 0.55  # [E] level sensor on the left, at the middle axle
    tare_sprung: float = 4750.0  # [E] frame, floor, body, landing gear (7 t tare in all)
    tare_cog_behind_kingpin: float = 4.8  # [E]
    tare_cog_height: float = 1.30  # [E]
    tare_roll_inertia: float = 6000.0  # [E] about the tare CoG [kg m^2]
    tare_pitch_inertia: float = 60000.0  # [E] ~ 0.8 x m l^2 / 12 of a 13.6 m frame
    tare_yaw_inertia: float = 62000.0  # [E]
    unsprung_per_axle: float = 750.0  # [E] axle beam, hubs, drums, two 385/65R22.5 wheels
    axle_roll_inertia: float = 520.0  # [E] ~ 750 kg x (0.83 m)^2
    tyre_radius: float = 0.536  # [D] 385/65R22.5
    tyre: Tyre = field(default_factory=lambda: Tyre(stiffness=1.05e6))  # [E] per side
    #: Road-friendly at the laden load (``vehicle.roadfriendly``, 96/53/EC Annex II) [E].
    damper: Damper = field(default_factory=lambda: Damper(rebound=25e3, compression=8.5e3))
    bumpstop: BumpStop = field(default_factory=BumpStop)
    bellows: Bellows = field(default_factory=_trailer_bellows)
    valve: Valve = field(default_factory=lambda: Valve(raise_rate=0.008, lower_rate=0.012))
    fifth_wheel_roll_stiffness: float = 8e6  # [E] [N m/rad] coupling and kingpin lash taken up
    #: Roll stiffness of each axle's trailing-arm assembly, which twists like an anti-roll
    #: bar (body roll minus axle roll) [N m/rad] [E].
    anti_roll_per_axle: float = 450e3
    payload: float = 0.0  # [kg]
    payload_cog_behind_kingpin: float = 5.2  # [E] centre of a 13.6 m deck, kingpin 1.6 m aft
    #: Payload block length, width, height [m] (its CoG sits at half height on the deck).
    payload_box: tuple[float, float, float] = (13.2, 2.45, 2.0)  # [E] palletised load
    deck_height: float = 1.25  # [E] top of the floor above the road [m]

    @property
    def payload_cog_height(self) -> float:
        """Payload CoG above the road [m]: half the block height above the deck."""
        return self.deck_height + self.payload_box[2] / 2

    def __post_init__(self) -> None:
        _positive(
            self,
            "m",
            "trailer lengths and heights",
            "kingpin_height",
            "track",
            "bellows_spacing",
            "tyre_radius",
            "deck_height",
        )
        _finite(
            self,
            "m",
            "rearward from the kingpin",
            "tare_cog_behind_kingpin",
            "payload_cog_behind_kingpin",
            "sensor_y",
        )
        _positive(self, "m", "CoG above the road", "tare_cog_height")
        _positive(self, "kg", "every moving body needs a mass", "tare_sprung", "unsprung_per_axle")
        _non_negative(self, "kg", "0 for an empty trailer", "payload")
        _positive(
            self,
            "kg m^2",
            "inertias about the body's own CoG",
            "tare_roll_inertia",
            "tare_pitch_inertia",
            "tare_yaw_inertia",
            "axle_roll_inertia",
        )
        _non_negative(
            self,
            "N m/rad",
            "roll stiffness",
            "fifth_wheel_roll_stiffness",
            "anti_roll_per_axle",
        )
        ax = self.axle_offsets
        if not (
            isinstance(ax, tuple | list)
            and len(ax) >= 1
            and all(_is_real(x) and x > 0 for x in ax)
            and all(b > a for a, b in itertools.pairwise(ax))
        ):
            _fail(
                self,
                "axle_offsets",
                ax,
                "m",
                "must be one or more positive distances in increasing order",
                "kingpin to each axle, front to rear",
            )
        _positive_tuple(self, "payload_box", 3, "m", "payload block length, width, height")


@dataclass(frozen=True)
class VehicleParams:
    """Complete parameter set of the 4x2 tractor model."""

    name: str = "unladen"
    geometry: Geometry = field(default_factory=Geometry)
    masses: Masses = field(default_factory=Masses)
    tyre_front: Tyre = field(default_factory=lambda: Tyre(stiffness=900e3))
    tyre_rear: Tyre = field(default_factory=lambda: Tyre(stiffness=1700e3))
    leaf_front: LeafSpring = field(default_factory=LeafSpring)
    damper_front: Damper = field(default_factory=lambda: Damper(rebound=18e3, compression=6e3))
    #: Sized to pass the road-friendly test of 96/53/EC Annex II at the laden load (mean
    #: damping ratio 0.25 at 1.55 Hz, ``vehicle.roadfriendly``); one fixed damper, so the
    #: unladen tractor is overdamped, as real ones are [E].
    damper_rear: Damper = field(
        default_factory=lambda: Damper(rebound=45e3, compression=15e3, knee_velocity=0.4)
    )
    bumpstop_front: BumpStop = field(default_factory=BumpStop)
    bumpstop_rear: BumpStop = field(default_factory=BumpStop)
    bellows: Bellows = field(default_factory=Bellows)
    valve: Valve = field(default_factory=Valve)
    ecu: Ecu = field(default_factory=Ecu)
    #: Replace the bellows by a linear spring of the design-height rate (linear oracle).
    linear_bellows: bool = False
    roll: Roll = field(default_factory=Roll)
    #: Realism switches of issue 11 (all off by default: today's model, the thesis oracle).
    tyre_footprint: TyreFootprint = field(default_factory=TyreFootprint)
    air: AirSupply = field(default_factory=AirSupply)
    longitudinal: Longitudinal = field(default_factory=Longitudinal)
    trailer: Trailer = field(default_factory=Trailer)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-dict form (JSON-serialisable), for provenance."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> VehicleParams:
        """Inverse of :meth:`to_dict` (e.g. the ``vehicle`` entry of a Drive's metadata)."""
        from truckroad_sim.config import from_dict

        return from_dict(cls, data, source="vehicle parameters")

    def with_(self, **changes: Any) -> VehicleParams:
        """Copy with top-level fields replaced (``dataclasses.replace``)."""
        return replace(self, **changes)


def unladen() -> VehicleParams:
    """Solo tractor, no trailer: axle loads 5000 / 2600 kg [E]."""
    return VehicleParams(name="unladen")


def laden_40t() -> VehicleParams:
    """Tractor of a 40 t combination: kingpin load 10500 kg at the fifth wheel [E].

    With the fifth wheel 0.55 m ahead of the rear axle, 14.9 % of the kingpin load goes to
    the front: axle loads 6561 / 11539 kg (the rear is 0.3 % above the 11.5 t limit of
    96/53/EC; kept to stay on the stated defaults).
    """
    return VehicleParams(name="laden_40t", masses=Masses(kingpin_load=10500.0))


def thesis() -> VehicleParams:
    """Thesis test truck: rear corner = the quarter car of table 3.1 [T].

    Rear sprung load 2 x 2591 kg, rear unsprung 2 x 600 kg, tyre 1700 N/mm per side,
    linear symmetric damper 31835 Ns/m, bellows rate 297.49 N/mm at the wheel at design
    height (by the bellows volume calibration). Dynamic index 1 decouples the rear end
    from the front, so for in-phase left/right input the rear corner is exactly the
    quarter car. Front as ``unladen``. Roll axis, anti-roll bars and payload-following
    inertias are off (the 7-DOF ride model of the thesis era).
    """
    q = THESIS_QUARTER_CAR
    return VehicleParams(
        name="thesis",
        masses=Masses(
            rear_axle_load=2 * (q["ms"] + q["mus"]),
            unsprung_rear=2 * q["mus"],
            dynamic_index=1.0,
            payload_inertia=False,
        ),
        roll=Roll(roll_axis=False, anti_roll_bars=False),
        tyre_rear=Tyre(stiffness=q["kt"]),
        damper_rear=Damper(rebound=q["c"], compression=q["c"]),
    )


#: Tare of the default trailer [kg]: sprung tare plus three axles.
_TRAILER_TARE = Trailer().tare_sprung + 3 * Trailer().unsprung_per_axle


def empty_trailer() -> VehicleParams:
    """Tractor with an empty tri-axle semitrailer (7 t tare) [E]."""
    return VehicleParams(name="empty_trailer", trailer=Trailer(enabled=True))


def combination_40t() -> VehicleParams:
    """Laden 40 t combination (96/53/EC limit): tractor + trailer + 25.4 t payload [E].

    The trailer body replaces the kingpin point mass of ``laden_40t``; the payload is a
    13.2 x 2.45 x 2.0 m block centred on the deck.
    """
    m = Masses()
    payload = 40000.0 - (m.front_axle_load + m.rear_axle_load) - _TRAILER_TARE
    return VehicleParams(name="combination_40t", trailer=Trailer(enabled=True, payload=payload))


PRESETS = {
    "thesis": thesis,
    "unladen": unladen,
    "laden_40t": laden_40t,
    "empty_trailer": empty_trailer,
    "combination_40t": combination_40t,
}


def preset(name: str) -> VehicleParams:
    """Return the preset ``name`` (one of ``PRESETS``).

    Raises
    ------
    KeyError
        With the list of known presets.
    """
    try:
        return PRESETS[name]()
    except KeyError:
        raise KeyError(f"unknown vehicle preset {name!r}; known: {', '.join(PRESETS)}") from None

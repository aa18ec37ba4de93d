"""Scenarios: TOML files that compose the configuration dataclasses of every stage.

A scenario names a study case. For now it holds the road (later stages add the
vehicle, speed, sensor chain and estimator tables). Files map strictly onto
:class:`Scenario`: an unknown key or a bad value is a :class:`~truckroad_sim.config.ConfigError`
naming the file, the key, the value and what is allowed.

Example (``scenarios/country_route.toml``)::

    name = "country_route"
    seed = 2009

    [road]
    dx = 0.05

    [[road.segments]]
    length = 1500.0
    iso_class = "A"
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from truckroad_sim.config import ConfigError, from_dict, load_toml
from truckroad_sim.constants import MAX_SPEED
from truckroad_sim.resources import scenario_path
from truckroad_sim.road.spec import RoadSpec

__all__ = [
    "DriveScenario",
    "EstimatorScenario",
    "MassesScenario",
    "RealismScenario",
    "Scenario",
    "SensorScenario",
    "VehicleScenario",
    "load_scenario",
]


@dataclass(frozen=True)
class RealismScenario:
    """The ``[vehicle.realism]`` table: the issue-11 realism switches (unset = the preset's).

    Parameters
    ----------
    tyre_footprint : {"point", "rigid", "tandem"}, optional
        Tyre enveloping model (``vehicle.tyre.TyreFootprint.model``; "point" = road itself).
    tyre_damping : bool, optional
        Tyre damping on (typical heavy-truck rates, ``vehicle.tyre.HEAVY_TRUCK_TYRE_DAMPING``)
        or off (0, the thesis quarter car).
    air_supply : bool, optional
        Valve flow from the pressure difference, reservoir and compressor (``AirSupply``).
    longitudinal : bool, optional
        Drive/brake forces of the speed profile pitch the chassis (``Longitudinal``).
    roll_axis, anti_roll_bars, payload_inertia : bool, optional
        Roll centre heights, anti-roll bars, inertias and CoG following the payload.
    trailer : bool, optional
        The articulated semitrailer (``Trailer.enabled``): true adds the preset's trailer
        (empty unless the preset loads it) to a solo tractor; false drops it and its
        payload (the tractor alone). Not with a kingpin point mass (``laden_40t``: use
        ``combination_40t``).
    ecu_hold_by_mode : bool, optional
        At standstill the ECU holds only its standstill hold after a pulse decided while
        driving (``Ecu.hold_by_mode``).
    """

    tyre_footprint: Literal["point", "rigid", "tandem"] | None = None
    tyre_damping: bool | None = None
    air_supply: bool | None = None
    longitudinal: bool | None = None
    roll_axis: bool | None = None
    anti_roll_bars: bool | None = None
    payload_inertia: bool | None = None
    trailer: bool | None = None
    ecu_hold_by_mode: bool | None = None

    def apply(self, params):
        """``params`` (a ``VehicleParams``) with the set switches applied."""
        from dataclasses import replace

        from truckroad_sim.vehicle.tyre import HEAVY_TRUCK_TYRE_DAMPING

        p = params
        if self.tyre_footprint is not None:
            p = replace(p, tyre_footprint=replace(p.tyre_footprint, model=self.tyre_footprint))
        if self.tyre_damping is not None:
            c = HEAVY_TRUCK_TYRE_DAMPING if self.tyre_damping else {"front": 0.0, "rear": 0.0}
            p = replace(
                p,
                tyre_front=replace(p.tyre_front, damping=c["front"]),
                tyre_rear=replace(p.tyre_rear, damping=c["rear"]),
            )
        if self.air_supply is not None:
            p = replace(p, air=replace(p.air, enabled=self.air_supply))
        if self.longitudinal is not None:
            p = replace(p, longitudinal=replace(p.longitudinal, enabled=self.longitudinal))
        roll = {
            k: v
            for k, v in (("roll_axis", self.roll_axis), ("anti_roll_bars", self.anti_roll_bars))
            if v is not None
        }
        if roll:
            p = replace(p, roll=replace(p.roll, **roll))
        if self.payload_inertia is not None:
            p = replace(p, masses=replace(p.masses, payload_inertia=self.payload_inertia))
        if self.trailer is not None:
            p = replace(p, trailer=replace(p.trailer, enabled=self.trailer))
        if self.ecu_hold_by_mode is not None:
            p = replace(p, ecu=replace(p.ecu, hold_by_mode=self.ecu_hold_by_mode))
        return p


@dataclass(frozen=True)
class MassesScenario:
    """The ``[vehicle.masses]`` table: loads replacing the preset's (unset = the preset's).

    The static loads are what the axles carry at rest, sprung plus unsprung; the level
    controller's static charge follows them (``vehicle.params.Masses``, whose checks
    apply: e.g. a rear axle needing more than the bellows' charge range is refused).

    Parameters
    ----------
    front_axle_load, rear_axle_load : float, optional
        Static axle loads of the tractor without payload [kg].
    kingpin_load : float, optional
        Payload share carried at the fifth wheel [kg] (a semitrailer's kingpin load as a
        point mass; 0 for the solo tractor).
    unsprung_front, unsprung_rear : float, optional
        Unsprung masses per axle [kg].
    cog_height : float, optional
        Tractor sprung CoG height above the road [m].
    kingpin_cog_height : float, optional
        CoG height of the kingpin payload share [m].
    """

    front_axle_load: float | None = None
    rear_axle_load: float | None = None
    kingpin_load: float | None = None
    unsprung_front: float | None = None
    unsprung_rear: float | None = None
    cog_height: float | None = None
    kingpin_cog_height: float | None = None

    def apply(self, params):
        """``params`` (a ``VehicleParams``) with the set loads."""
        from dataclasses import asdict, replace

        changes = {k: float(v) for k, v in asdict(self).items() if v is not None}
        return replace(params, masses=replace(params.masses, **changes)) if changes else params


@dataclass(frozen=True)
class VehicleScenario:
    """Which truck drives (the parameters live in :mod:`truckroad_sim.vehicle`).

    Parameters
    ----------
    preset : {"thesis", "unladen", "laden_40t", "empty_trailer", "combination_40t"}
        Vehicle parameter preset (the last two with the semitrailer body).
    charge_scale : float
        Initial bellows charge relative to the static charge for the load (1 = levelled).
    damper_rear_rebound, damper_rear_compression : float, optional
        Rear damping rates [N s/m] replacing the preset's.
    dynamic_index : float, optional
        Pitch dynamic index replacing the preset's (1 decouples the axles; the
        ``thesis`` preset has 1).
    roll : bool, optional
        Switch the roll axis and the anti-roll bars on or off (the ``thesis`` preset has
        them off).
    tyre_footprint : {"point", "rigid", "tandem"}, optional
        Tyre enveloping model replacing the preset's (``point``: point contact).
    masses : MassesScenario, optional
        The ``[vehicle.masses]`` loads (axle loads, kingpin payload, unsprung masses, CoG
        heights) replacing the preset's, e.g. a load sweep ``"vehicle.masses.kingpin_load"``.
    realism : RealismScenario, optional
        The ``[vehicle.realism]`` switches (tyre footprint and damping, air supply,
        longitudinal, roll axis, anti-roll bars, payload inertia), applied after the above.

    The resulting parameters (:meth:`params`) are checked when the scenario is made, so
    an impossible truck is refused with the file and key, before any case runs.
    """

    preset: Literal["thesis", "unladen", "laden_40t", "empty_trailer", "combination_40t"] = "thesis"
    charge_scale: float = 1.0
    damper_rear_rebound: float | None = None
    damper_rear_compression: float | None = None
    dynamic_index: float | None = None
    roll: bool | None = None
    tyre_footprint: Literal["point", "rigid", "tandem"] | None = None
    masses: MassesScenario | None = None
    realism: RealismScenario | None = None

    def __post_init__(self) -> None:
        if (
            self.tyre_footprint is not None
            and self.realism is not None
            and self.realism.tyre_footprint is not None
        ):
            raise ValueError(
                "tyre_footprint is given twice (vehicle.tyre_footprint and "
                "vehicle.realism.tyre_footprint); keep one"
            )
        if self.realism is not None and self.realism.trailer:
            from truckroad_sim.vehicle.params import preset

            if preset(self.preset).masses.kingpin_load:
                raise ValueError(
                    f"realism.trailer = true with preset {self.preset!r}, whose payload is a "
                    "kingpin point mass; use preset 'combination_40t' (or 'empty_trailer')"
                )
        if self.dynamic_index is not None and not 0.3 <= self.dynamic_index <= 1.5:
            raise ValueError(
                f"dynamic_index {self.dynamic_index!r} is outside 0.3..1.5 (pitch inertia / "
                "(sprung mass x a x b); 1 decouples the axles, trucks are about 0.8-1.2)"
            )
        if not 0.3 <= self.charge_scale <= 2.0:
            raise ValueError(
                f"charge_scale {self.charge_scale!r} is outside 0.3..2.0 (the initial bellows "
                "charge relative to the static one: 1 = levelled, 0.8 = starts low)"
            )
        for name in ("damper_rear_rebound", "damper_rear_compression"):
            v = getattr(self, name)
            if v is not None and not 0 < v < 1e6:
                raise ValueError(
                    f"{name} must be a damping rate in N s/m between 0 and 1e6, got {v!r} "
                    "(the default rear damper: rebound 45000, compression 15000 N s/m)"
                )
        if self.masses is not None:
            from truckroad_sim.vehicle.statics import derive

            derive(self.params())  # the statics' checks: loads, charge range, stops

    def params(self):
        """The :class:`~truckroad_sim.vehicle.params.VehicleParams` of this table."""
        import dataclasses

        from truckroad_sim.vehicle.params import Damper, preset

        p = preset(self.preset)
        if self.damper_rear_rebound is not None or self.damper_rear_compression is not None:
            d = p.damper_rear
            p = p.with_(
                damper_rear=Damper(
                    rebound=self.damper_rear_rebound or d.rebound,
                    compression=self.damper_rear_compression or d.compression,
                    knee_velocity=d.knee_velocity,
                    knee_slope_ratio=d.knee_slope_ratio,
                )
            )
        if self.dynamic_index is not None:
            p = p.with_(masses=dataclasses.replace(p.masses, dynamic_index=self.dynamic_index))
        if self.roll is not None:
            p = p.with_(
                roll=dataclasses.replace(p.roll, roll_axis=self.roll, anti_roll_bars=self.roll)
            )
        if self.tyre_footprint is not None:
            p = p.with_(
                tyre_footprint=dataclasses.replace(p.tyre_footprint, model=self.tyre_footprint)
            )
        if self.masses is not None:
            p = self.masses.apply(p)
        return p if self.realism is None else self.realism.apply(p)


@dataclass(frozen=True)
class SensorScenario:
    """The level-signal chain the estimator is fed with.

    Parameters
    ----------
    level_chain : {"analog", "spec", "thesis_observed", "decimated"}
        A :mod:`truckroad_sim.sensors` preset; ``"decimated"`` is the thesis's offline
        path: the 500 Hz analog signal decimated (Matlab ``decimate``) to ``decimate_to``
        and quantised to ``resolution``.
    decimate_to : float
        Output rate of the ``"decimated"`` chain [Hz].
    resolution : float, optional
        Quantisation step [m] (overrides the preset's ADC resolution).
    broadcast_period : float, optional
        Broadcast period [s] (overrides the preset's; the sample rate is its inverse).
    ecu_cutoff : float, optional
        ECU low-pass cut-off while driving [Hz]; 0 removes the ECU filter.
    ecu_order : {1, 2}
        ECU filter order when ``ecu_cutoff`` adds or changes a filter.
    noise_std : float, optional
        White sensor noise per ADC sample [m].
    can_log : bool
        Route the signal through a J1939 BLF log and decode it (as from a real truck).
    speed_radius_error : float
        Relative error of the rolling radius behind the wheel-based speed (CCVS1): 0.02
        makes the bus speed read 2 % high (worn or under-inflated tyres).
    load_error : float
        Relative error of the on-board weighing behind the VW axle weight.
    """

    level_chain: Literal["analog", "spec", "thesis_observed", "decimated"] = "spec"
    decimate_to: float = 10.0
    resolution: float | None = None
    broadcast_period: float | None = None
    ecu_cutoff: float | None = None
    ecu_order: Literal[1, 2] = 1
    noise_std: float | None = None
    can_log: bool = False
    speed_radius_error: float = 0.0
    load_error: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed_radius_error", "load_error"):
            if not -0.5 < getattr(self, name) < 0.5:
                raise ValueError(f"{name} = {getattr(self, name)!r} is not plausible (-0.5..0.5)")
        if not self.decimate_to > 0:
            raise ValueError(f"decimate_to must be a positive rate in Hz, got {self.decimate_to!r}")
        for name in ("resolution", "broadcast_period", "noise_std", "ecu_cutoff"):
            v = getattr(self, name)
            if v is not None and not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be >= 0 (SI units), got {v!r}")
        if self.broadcast_period == 0:
            raise ValueError("broadcast_period must be positive seconds")
        if self.can_log and self.level_chain in ("analog", "decimated"):
            raise ValueError(
                f"can_log needs an ECU chain (spec or thesis_observed), not {self.level_chain!r}"
            )


@dataclass(frozen=True)
class EstimatorScenario:
    """How the estimator is set up (and how wrong its model is).

    Parameters
    ----------
    procedure : {"thesis", "iso"}
        ``"thesis"``: third-octaves over 0.02 .. 1/(2 pi) cycles/m (eq. 4.1);
        ``"iso"``: octaves over the ISO band.
    information : {"bus", "oracle"}
        ``"bus"`` (default): the estimator knows only what a real truck's bus tells --
        speed from CCVS1 (10 Hz, 1/256 km/h, rolling-radius error), axle load from VW
        (1 s, 0.5 kg, weighing error), distance integrated from that speed, and model
        parameters from the declared prior; ``"oracle"``: the simulator's true speed at
        full rate and true positions.
    model : {"prior", "corner", "identified", "thesis_table"}
        ``"prior"`` (default): the data sheet (table 3.1 nominal values with tolerances)
        with the sprung mass from the VW axle load and an air-spring rate scaled with it;
        ``"corner"`` (reads the simulator's truth; rows say so in ``reads_truth``): the
        quarter-car of the simulated truck's rear-corner parameters
        (static corner load, unsprung mass, wheel rate, tyre rate, mean damping) -- the
        exact model of the ``thesis`` preset, whose rear end is decoupled and linear;
        ``"identified"``: the road-to-level gain identified from an independent drive of
        the same truck at the same speed (a 5 km class C road), which includes pitch and
        roll coupling and damper asymmetry; ``"thesis_table"``: table 3.1 whatever the
        truck.
    ms_error, mus_error, ks_error, kt_error, c_error, speed_error : float
        Relative errors applied to the model's parameters and to the speed the
        estimator is told (0.1 = 10 % too high).
    prior_error : float
        Scale of a seeded draw of the data-sheet values within their tolerances (0: the
        nominal values; 1: a truck anywhere within the data sheet's tolerances).
    distance : float, optional
        Analyse only the first ``distance`` metres of the drive [m].
    skip : float
        Metres at the start of the drive left out (settling) [m].
    smooth : bool
        Apply the thesis's Kalman + RTS smoother first.
    method2_band : tuple of float
        Method 2 band [Hz].
    declare_chain : bool
        Tell the estimator the chain's ECU cut-off and resolution (it then refuses the
        bands they spoil). False, as in the thesis: the ECU filter was unknown.
    """

    procedure: Literal["thesis", "iso"] = "thesis"
    information: Literal["bus", "oracle"] = "bus"
    model: Literal["prior", "corner", "identified", "thesis_table"] = "prior"
    ms_error: float = 0.0
    mus_error: float = 0.0
    ks_error: float = 0.0
    kt_error: float = 0.0
    c_error: float = 0.0
    speed_error: float = 0.0
    distance: float | None = None
    skip: float = 20.0
    smooth: bool = False
    method2_band: tuple[float, float] = (0.5, 5.0)
    declare_chain: bool = False
    prior_error: float = 0.0

    def __post_init__(self) -> None:
        if not 0 <= self.prior_error <= 3:
            raise ValueError(f"prior_error = {self.prior_error!r}: a tolerance scale in 0..3")
        for name in ("ms_error", "mus_error", "ks_error", "kt_error", "c_error", "speed_error"):
            v = getattr(self, name)
            if not -0.9 < v < 10:
                raise ValueError(f"{name} = {v!r} is not a plausible relative error (-0.9..10)")
        if self.distance is not None and not self.distance > 0:
            raise ValueError(f"distance must be positive metres, got {self.distance!r}")
        if self.skip < 0:
            raise ValueError(f"skip must be >= 0 m, got {self.skip!r}")
        lo, hi = self.method2_band
        if not 0 < lo < hi:
            raise ValueError(f"method2_band must satisfy 0 < lo < hi Hz, got {self.method2_band!r}")


#: The model's physics step when a scenario gives neither integrator nor step [s] (the
#: MJCF's RK4 step, ``truckroad_sim.vehicle.mjcf.DEFAULT_TIMESTEP``; a test checks it).
DEFAULT_TIMESTEP = 2e-3
#: Step of the analog level chains when the drive names no integrator or step [s].
ANALOG_TIMESTEP = 1e-3
#: Step of an integrator named without a step [s] (``vehicle.mjcf.INTEGRATOR_STEPS``).
INTEGRATOR_STEPS = {"implicitfast": 1e-3, "RK4": 2e-3}
#: Longest record interval of a Drive [s]: 20 Hz, twice the wheel-hop frequency.
MAX_RECORD_INTERVAL = 0.05


@dataclass(frozen=True)
class DriveScenario:
    """How the truck is driven over the road.

    Parameters
    ----------
    speed : float
        Constant speed [m/s] (ignored when ``speed_profile`` is given).
    speed_profile : tuple of (float, float)
        Piecewise-linear speed profile as ``(time [s], speed [m/s])`` pairs.
    duration : float, optional
        Simulated time [s]; default: until the rear axle reaches the road's end.
    level : str
        Commanded level: ``"normal"``, ``"NL2"``, ``"NL3"`` or ``"<n> mm"``.
    integrator : {"implicitfast", "RK4"}, optional
        Physics integrator; default the model's own (RK4 at 2 ms, the cheapest mode within
        1 % of the converged level PSD). ``implicitfast`` runs at 1 ms unless ``timestep``.
    timestep : float, optional
        Physics time step [s]; default the integrator's (see :attr:`step`).
    record_every : int
        Keep every k-th physics step in the Drive; the record interval
        ``record_every * timestep`` may be at most :data:`MAX_RECORD_INTERVAL`.
    """

    speed: float = 22.0
    speed_profile: tuple[tuple[float, float], ...] = ()
    duration: float | None = None
    level: str = "normal"
    integrator: Literal["implicitfast", "RK4"] | None = None
    timestep: float | None = None
    record_every: int = 1

    def __post_init__(self) -> None:
        if not (self.speed > 0 and math.isfinite(self.speed)) and not self.speed_profile:
            raise ValueError(f"speed must be a positive number of m/s, got {self.speed!r}")
        speeds = [p[1] for p in self.speed_profile] if self.speed_profile else [self.speed]
        if max(speeds) > MAX_SPEED:
            raise ValueError(
                f"speed {max(speeds)!r} m/s is above {MAX_SPEED:g} m/s: give m/s (80 km/h = "
                "22.2 m/s)"
            )
        from truckroad_sim.vehicle.ecu import resolve_level
        from truckroad_sim.vehicle.params import Ecu

        resolve_level(self.level, Ecu())  # the ECU's own parser: a level it cannot read
        if self.speed_profile:
            t = [p[0] for p in self.speed_profile]
            v = [p[1] for p in self.speed_profile]
            if any(b <= a for a, b in itertools.pairwise(t)) or min(v) < 0:
                raise ValueError(
                    "speed_profile must be (time [s], speed [m/s]) pairs with increasing times "
                    f"and speeds >= 0, got {self.speed_profile!r}"
                )
            if self.duration is None:
                raise ValueError("a speed_profile needs a duration [s]")
        if self.duration is not None and not self.duration > 0:
            raise ValueError(f"duration must be positive seconds, got {self.duration!r}")
        if self.timestep is not None and not 1e-4 <= self.timestep <= 5e-3:
            raise ValueError(f"timestep {self.timestep!r} s is outside 0.1..5 ms")
        if self.record_every < 1:
            raise ValueError(f"record_every must be >= 1, got {self.record_every!r}")
        interval = self.record_every * self.step
        if interval > MAX_RECORD_INTERVAL:
            raise ValueError(
                f"record_every {self.record_every!r} records every {interval:g} s; at most "
                f"{MAX_RECORD_INTERVAL:g} s (record_every <= "
                f"{int(MAX_RECORD_INTERVAL / self.step + 1e-9)} here) "
                "resolves the wheel hop (about 10 Hz) the level signal and the estimator see"
            )

    @property
    def step(self) -> float:
        """The physics step this drive runs at [s]: ``timestep``, else the integrator's."""
        if self.timestep is not None:
            return float(self.timestep)
        if self.integrator is None:
            return DEFAULT_TIMESTEP
        return INTEGRATOR_STEPS[self.integrator]


@dataclass(frozen=True)
class Scenario:
    """One study case.

    Parameters
    ----------
    name : str
        Short identifier (used in output names).
    road : RoadSpec
        The road to generate.
    vehicle : VehicleScenario
        The truck and its load.
    drive : DriveScenario
        Speed, level command and integrator.
    sensors : SensorScenario
        The level-signal chain.
    estimator : EstimatorScenario
        Estimator procedure and model.
    seed : int
        Root seed of the case; every random stage draws from one Generator made from it.
    description : str
        Free text.
    """

    name: str
    road: RoadSpec
    vehicle: VehicleScenario = field(default_factory=VehicleScenario)
    drive: DriveScenario = field(default_factory=DriveScenario)
    sensors: SensorScenario = field(default_factory=SensorScenario)
    estimator: EstimatorScenario = field(default_factory=EstimatorScenario)
    seed: int = 0
    description: str = ""

    def __post_init__(self) -> None:
        if (problem := name_problem(self.name)) is not None:
            raise ValueError(f"name: {problem}")
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")

    @property
    def timestep(self) -> float | None:
        """The physics step to simulate with [s], or None for the model's own.

        ``drive.timestep`` if given. Level chains behind the thesis's 300 Hz analog
        anti-alias filter (``analog``, ``decimated``) need an input rate above 600 Hz,
        which the model's 2 ms step does not give: without an integrator or step they run
        at :data:`ANALOG_TIMESTEP` (RK4 at 1 ms, more accurate than the default).
        """
        d = self.drive
        if (
            d.timestep is None
            and d.integrator is None
            and self.sensors.level_chain
            in (
                "analog",
                "decimated",
            )
        ):
            return ANALOG_TIMESTEP
        return d.timestep

    @property
    def step(self) -> float:
        """The physics step this scenario's drive runs at [s]."""
        ts = self.timestep
        return self.drive.step if ts is None else ts


#: A scenario or study name names its output folder (``OUTPUT/<name>/``), so "." and ".."
#: cannot escape ``-o`` (``validation.sweep.check_study_name`` uses the same rule).
_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")


def name_problem(name: object, what: str = "scenario") -> str | None:
    """Why ``name`` cannot name an output folder, or None if it can.

    The one rule for the names of scenarios and of studies (``what``), which name their
    output folders.
    """
    if not isinstance(name, str) or not name:
        return "missing or not a string"
    if ".." in name or not _NAME.fullmatch(name):
        return (
            f"value {name!r}: a {what} name names its output folder, so it must be a plain "
            "name (first character a letter, digit or '_', then letters, digits, '_', '-', "
            "'.'; no '..', no '/' or '\\')"
        )
    return None


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario file, or a bundled scenario by name.

    Raises
    ------
    FileNotFoundError
        If no such file or bundled scenario exists (the message lists the bundled ones).
    ConfigError
        If the file is not valid TOML or does not map onto :class:`Scenario`.
    """
    path = scenario_path(name_or_path)
    data = load_toml(path)
    if "road" in data and isinstance(data["road"], dict) and "segments" not in data["road"]:
        raise ConfigError(
            f"{path}: key 'road.segments': missing; add at least one [[road.segments]] table "
            "with length and iso_class (or gd_n0)"
        )
    if "name" in data and (problem := name_problem(data["name"])) is not None:
        raise ConfigError(f"{path}: key 'name': {problem}")
    return from_dict(Scenario, data, source=str(path))


def check_road_length(scenario: Scenario, distance: float, purpose: str) -> None:
    """Refuse a scenario whose road cannot hold a drive of ``distance`` metres.

    A drive starts with the rear axle at the road's start and ends when the front
    axle reaches its end, so the road must be at least the wheelbase plus the distance
    the stage analyses.

    Parameters
    ----------
    scenario : Scenario
        The case.
    distance : float
        Distance the stage needs driven [m].
    purpose : str
        What needs it, for the message (``"truckroad run's 500 m estimate windows"``).

    Raises
    ------
    ConfigError
        Naming the scenario, the road's length, the minimum and why.
    """
    from truckroad_sim.vehicle.params import preset

    wb = preset(scenario.vehicle.preset).geometry.wheelbase
    need = wb + distance
    if scenario.road.length < need:
        raise ConfigError(
            f"scenario {scenario.name!r}: key 'road.segments': the road is "
            f"{scenario.road.length:g} m long; {purpose} need(s) at least {need:g} m: the "
            f"wheelbase ({wb:g} m, the drive starts with the rear axle at the road's start) "
            f"plus {distance:g} m driven"
        )

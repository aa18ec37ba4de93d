"""Apply :class:`VehicleParams` to ``models/truck_4x2.xml`` through ``mujoco.MjSpec``.

The MJCF fixes the structure (bodies, joints, fixed tendons, actuators, sensors, all
named ``<part>_<axle>_<side>``); this module writes every number that depends on the
parameters: masses and inertias, tendon coefficients, force-law gains and biases, the
static keyframe. The shipped XML holds the values of the ``unladen`` preset
(``tests/test_vehicle.py`` checks that they agree).

Model coordinates (see ``models/README.md``): the truck does not move in x. The seven
joints are chassis heave, pitch, roll (hinges through the sprung CoM) and heave and roll of
each axle. ``qpos = 0`` is the geometry with the rear at design height and the tyres at
their static deflection; for loads that sag the front leaf springs, the ``static``
keyframe also holds the chassis heave and pitch.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from truckroad_sim.resources import models_dir
from truckroad_sim.vehicle.bellows import BellowsFit, fit_bellows
from truckroad_sim.vehicle.params import GRAVITY, Bellows, Damper, VehicleParams, preset

__all__ = [
    "BIG_FORCE",
    "CORNERS",
    "SIDES",
    "Derived",
    "TruckModel",
    "bellows_fit",
    "build_model",
    "derive",
]

CORNERS = ("front_left", "front_right", "rear_left", "rear_right")
SIDES = ("left", "right")
#: Stands in for an unbounded side of a one-sided force range [N].
BIG_FORCE = 1e9
#: Reference point of the chassis body in x from the rear axle, as a fraction of the
#: wheelbase (visual geoms are placed relative to it; physics uses the CoM joints).
_CHASSIS_REF_X = 0.5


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
    pitch_inertia, roll_inertia : float
        Sprung mass inertias about its CoM [kg m^2].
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
    x_kp = m.fifth_wheel_ahead_of_rear
    ms = m_tr + m.kingpin_load
    x_cm = (m_tr * x_tr + m.kingpin_load * x_kp) / ms
    if m.dynamic_index is not None:
        iyy = m.dynamic_index * ms * x_cm * (wb - x_cm)
    else:
        # Parallel-axis shift of the tractor and the kingpin point mass to the common CoM.
        iyy = m.pitch_inertia + m_tr * (x_tr - x_cm) ** 2 + m.kingpin_load * (x_kp - x_cm) ** 2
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
        roll_inertia=m.roll_inertia,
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


def _lateral(side: str, half: float) -> float:
    return half if side == "left" else -half


def _set_fixed_tendon(spec: mujoco.MjSpec, name: str, coefs: dict[str, float]) -> None:
    t = spec.tendon(name)
    if t is None:
        raise KeyError(f"tendon {name!r} missing from the MJCF")
    joints = [w.target.name for w in t.path]
    missing = set(coefs) - set(joints)
    if missing:
        raise KeyError(f"tendon {name!r} lacks joints {sorted(missing)} in the MJCF")
    # MjsWrap.coef is read-only in MuJoCo 4: replace the tendon. Actuators and sensors
    # refer to it by name, so they re-bind at compile time.
    spec.delete(t)
    t = spec.add_tendon(name=name)
    for jn in joints:
        t.wrap_joint(jn, float(coefs.get(jn, 0.0)))


def _act(spec: mujoco.MjSpec, name: str) -> mujoco.MjsActuator:
    a = spec.actuator(name)
    if a is None:
        raise KeyError(f"actuator {name!r} missing from the MJCF")
    return a


def _vec(values: list[float], size: int = 10) -> np.ndarray:
    out = np.zeros(size)
    out[: len(values)] = values
    return out


def _damper_pieces(d: Damper) -> list[tuple[str, float, tuple[float, float]]]:
    """(piece name, damping coefficient, force range) of one asymmetric damper."""
    pieces = []
    for direction, c, sign in (("rebound", d.rebound, -1.0), ("compression", d.compression, 1.0)):
        if d.knee_velocity is None:
            c_lo, c_knee, cap = c, 0.0, 1.0
        else:
            c_lo = d.knee_slope_ratio * c
            c_knee = c - c_lo
            cap = c_knee * d.knee_velocity
        rng = (-BIG_FORCE, 0.0) if sign < 0 else (0.0, BIG_FORCE)
        knee_rng = (-cap, 0.0) if sign < 0 else (0.0, cap)
        pieces.append((f"damper_{direction}", c_lo, rng))
        pieces.append((f"damper_{direction}_knee", c_knee, knee_rng))
    return pieces


def apply_params(spec: mujoco.MjSpec, p: VehicleParams) -> Derived:
    """Write every parameter-dependent number of ``p`` into ``spec`` (in place).

    Returns
    -------
    Derived
        The derived static quantities used.
    """
    dv = derive(p)
    g, m = p.geometry, p.masses
    wb = g.wheelbase
    x_ref = _CHASSIS_REF_X * wb
    cm_local = np.array([dv.x_cm - x_ref, 0.0, 0.0])

    chassis = spec.body("chassis")
    chassis.pos = [x_ref, 0.0, g.frame_height]
    chassis.mass = dv.sprung_mass
    chassis.ipos = cm_local
    chassis.iquat = [1.0, 0.0, 0.0, 0.0]
    # Yaw is no DOF; it is only raised to keep the inertia physically valid (A + B >= C).
    izz = min(
        max(m.yaw_inertia, abs(dv.pitch_inertia - dv.roll_inertia)),
        dv.pitch_inertia + dv.roll_inertia,
    )
    chassis.inertia = [dv.roll_inertia, dv.pitch_inertia, izz]
    for jn in ("pitch_chassis", "roll_chassis"):
        spec.joint(jn).pos = cm_local
    spec.site("cm_chassis").pos = cm_local

    for axle, x_a, mass, iroll, r0, d0 in (
        (
            "front",
            wb,
            m.unsprung_front,
            m.axle_roll_inertia_front,
            g.tyre_radius_front,
            dv.tyre_deflection_front,
        ),
        (
            "rear",
            0.0,
            m.unsprung_rear,
            m.axle_roll_inertia_rear,
            g.tyre_radius_rear,
            dv.tyre_deflection_rear,
        ),
    ):
        body = spec.body(f"axle_{axle}")
        body.pos = [x_a, 0.0, r0 - d0]
        body.mass = mass
        # Only roll is a DOF; the other two are placeholders that keep the inertia valid.
        body.inertia = [iroll, iroll, 0.1 * iroll]

    def susp(axle: str, y: float, scale: float = 1.0) -> dict[str, float]:
        x_a = wb if axle == "front" else 0.0
        return {
            "heave_chassis": scale,
            "pitch_chassis": -scale * (x_a - dv.x_cm),
            "roll_chassis": scale * y,
            f"heave_{axle}": -scale,
            f"roll_{axle}": -scale * y,
        }

    big = BIG_FORCE
    for side in SIDES:
        yf = _lateral(side, g.spring_spacing_front / 2)
        yr = _lateral(side, g.bellows_spacing_rear / 2)
        for axle, y, track in (("front", yf, g.track_front), ("rear", yr, g.track_rear)):
            for part in ("damper", "bumpstop"):
                _set_fixed_tendon(spec, f"{part}_{axle}_{side}", susp(axle, y))
            yt = _lateral(side, track / 2)
            _set_fixed_tendon(
                spec, f"tyre_{axle}_{side}", {f"heave_{axle}": 1.0, f"roll_{axle}": yt}
            )
        _set_fixed_tendon(spec, f"spring_front_{side}", susp("front", yf))
        _set_fixed_tendon(spec, f"bellows_rear_{side}", susp("rear", yr, p.bellows.lever_ratio))
    _set_fixed_tendon(spec, "level_rear_left", susp("rear", g.sensor_y))

    for axle, tyre, d0, damper, stop in (
        ("front", p.tyre_front, dv.tyre_deflection_front, p.damper_front, p.bumpstop_front),
        ("rear", p.tyre_rear, dv.tyre_deflection_rear, p.damper_rear, p.bumpstop_rear),
    ):
        if len(stop.onsets) != 3 or len(stop.rates) != 3:
            raise ValueError("the MJCF has three bump-stop pieces per corner")
        for side in SIDES:
            a = _act(spec, f"tyre_{axle}_{side}")
            a.gainprm = _vec([tyre.stiffness])
            a.biasprm = _vec([tyre.stiffness * d0, -tyre.stiffness, -tyre.damping])
            a.forcerange = [0.0, big]
            for piece, c, rng in _damper_pieces(damper):
                a = _act(spec, f"{piece}_{axle}_{side}")
                a.biasprm = _vec([0.0, 0.0, -c])
                a.forcerange = list(rng)
            for i, (onset, rate) in enumerate(zip(stop.onsets, stop.rates, strict=True), start=1):
                a = _act(spec, f"bumpstop_{i}_{axle}_{side}")
                a.biasprm = _vec([-rate * (stop.gap + onset), -rate, 0.0])
                a.forcerange = [0.0, big]
            a = _act(spec, f"rebound_{axle}_{side}")
            a.biasprm = _vec([stop.rebound_rate * stop.rebound_limit, -stop.rebound_rate, 0.0])
            a.forcerange = [-big, 0.0]

    for side in SIDES:
        a = _act(spec, f"leaf_front_{side}")
        a.biasprm = _vec([p.leaf_front.design_force, -p.leaf_front.rate, 0.0])

    b = p.bellows
    fit = bellows_fit(b)
    if b.n_pieces != len(fit.knots):
        raise ValueError("bellows fit size mismatch")
    for side in SIDES:
        for i, (k, gain) in enumerate(zip(fit.knots, fit.piece_gain, strict=True)):
            a = _act(spec, f"bellows_{i:02d}_rear_{side}")
            a.gainprm = _vec([0.0, 0.0]) if p.linear_bellows else _vec([gain * k, -gain, 0.0])
            a.forcerange = [0.0, big]
        a = _act(spec, f"bellows_affine_rear_{side}")
        atm = _act(spec, f"bellows_atm_rear_{side}")
        if p.linear_bellows:
            # Linear oracle: F = F_static - K e at the static charge, no atmospheric term.
            a.gainprm = _vec([dv.bellows_force / dv.charge, -dv.bellows_rate / dv.charge, 0.0])
            atm.biasprm = _vec([0.0, 0.0, 0.0])
        else:
            a.gainprm = _vec([fit.affine_gain[0], fit.affine_gain[1], 0.0])
            atm.biasprm = _vec([-b.p_atm * b.area, -b.p_atm * b.area_slope, 0.0])

    key = spec.key("static")
    key.qpos = dv.qpos_static
    key.qvel = np.zeros(7)
    na = 2 * (b.n_pieces + 1)
    key.act = np.full(na, dv.charge)
    return dv


@dataclass(frozen=True)
class TruckModel:
    """A compiled truck model with the index maps the simulator needs.

    Attributes
    ----------
    params : VehicleParams
    derived : Derived
    model : mujoco.MjModel
    tyre_ctrl : numpy.ndarray
        ctrl columns of the four tyre actuators (road height input), FL, FR, RL, RR.
    valve_ctrl : numpy.ndarray
        ctrl columns of all rear bellows integrator actuators (valve flow d(act)/dt).
    sensor : dict of str to slice
        sensordata slice per sensor name.
    key_static : int
        Keyframe id of ``static``.
    """

    params: VehicleParams
    derived: Derived
    model: mujoco.MjModel
    tyre_ctrl: np.ndarray
    valve_ctrl: np.ndarray
    sensor: dict[str, slice]
    key_static: int

    def static_state(self) -> np.ndarray:
        """Full-physics state (``mjSTATE_FULLPHYSICS``) at the ``static`` keyframe."""
        d = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, d, self.key_static)
        mujoco.mj_forward(self.model, d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, d, out, spec)
        return out


def _index(model: mujoco.MjModel, p: VehicleParams, dv: Derived) -> TruckModel:
    tyre = np.array(
        [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"tyre_{c}") for c in CORNERS]
    )
    valve = []
    for side in SIDES:
        for i in range(p.bellows.n_pieces):
            valve.append(
                mujoco.mj_name2id(
                    model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"bellows_{i:02d}_rear_{side}"
                )
            )
        valve.append(
            mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"bellows_affine_rear_{side}")
        )
    valve_a = np.array(valve)
    if (tyre < 0).any() or (valve_a < 0).any():
        raise KeyError("tyre or bellows actuators missing from the MJCF")
    if not np.all(model.actuator_dyntype[valve_a] == mujoco.mjtDyn.mjDYN_INTEGRATOR):
        raise ValueError("every bellows gain piece must be an integrator actuator")
    sensors = {}
    for i in range(model.nsensor):
        adr, dim = int(model.sensor_adr[i]), int(model.sensor_dim[i])
        sensors[model.sensor(i).name] = slice(adr, adr + dim)
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "static")
    return TruckModel(p, dv, model, tyre, valve_a, sensors, key)


def load_spec(path: str | None = None) -> mujoco.MjSpec:
    """``MjSpec`` of the shipped truck (``models/truck_4x2.xml``) or of ``path``."""
    return mujoco.MjSpec.from_file(str(path or models_dir() / "truck_4x2.xml"))


def build_model(
    vehicle: VehicleParams | str = "unladen",
    *,
    timestep: float | None = None,
    integrator: str | None = None,
    path: str | None = None,
) -> TruckModel:
    """Compile the truck for ``vehicle`` (params or preset name).

    Parameters
    ----------
    vehicle : VehicleParams or str
        Parameters or a preset name (``thesis``, ``unladen``, ``laden_40t``).
    timestep : float, optional
        Physics timestep [s] (default: the MJCF's, 1 ms).
    integrator : str, optional
        ``implicitfast`` (default of the MJCF), ``RK4``, ``Euler`` or ``implicit``.
    path : str, optional
        Alternative MJCF with the same element names (e.g. ``scene_road.xml``).

    Returns
    -------
    TruckModel
    """
    p = preset(vehicle) if isinstance(vehicle, str) else vehicle
    spec = load_spec(path)
    dv = apply_params(spec, p)
    if p.longitudinal.enabled:
        # load-transfer motors appended after the MJCF's actuators (vehicle.longitudinal)
        from truckroad_sim.vehicle.longitudinal import add_actuators

        add_actuators(spec)
    if timestep is not None:
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    model = spec.compile()
    return _index(model, p, dv)

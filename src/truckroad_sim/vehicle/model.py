"""Compile the truck for any :class:`VehicleParams` from the generated MJCF.

The MJCF text comes from one generator (:func:`truckroad_sim.vehicle.mjcf.truck_xml`),
which writes the structure (bodies, joints, fixed tendons, actuators, sensors, all named
``<part>_<axle>_<side>``) and every parameter-dependent number: masses and inertias,
tendon coefficients, force-law gains and biases, the static keyframe. The shipped
``models/truck_4x2.xml`` is its output for the ``unladen`` preset (a test checks it byte
for byte).

Model coordinates (see ``models/README.md``): the truck does not move in x. The seven
joints are chassis heave, pitch, roll and heave and roll of each axle. ``qpos = 0`` is
the geometry with the rear at design height and the tyres at their static deflection;
for loads that sag the front leaf springs, the ``static`` keyframe also holds the chassis
heave and pitch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from truckroad_sim.vehicle.mjcf import CORNERS, INTEGRATOR_STEPS, SIDES, trailer_axles, truck_xml
from truckroad_sim.vehicle.params import VehicleParams, preset
from truckroad_sim.vehicle.statics import BIG_FORCE, Derived, bellows_fit, derive

__all__ = [
    "BIG_FORCE",
    "CORNERS",
    "SIDES",
    "Derived",
    "TruckModel",
    "bellows_fit",
    "build_model",
    "derive",
    "index_truck_model",
    "load_spec",
]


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
    trailer_tyre_ctrl : numpy.ndarray
        ctrl columns of the semitrailer's tyre actuators (road height input), per axle
        left, right; empty without a trailer.
    trailer_valve_ctrl : numpy.ndarray
        ctrl columns of all trailer bellows integrator actuators (its one level valve).
    trailer_offsets : numpy.ndarray
        Distance of each trailer tyre contact behind the front axle [m].
    trailer_tracks : numpy.ndarray
        Road track of each trailer tyre contact (0 left, 1 right).
    """

    params: VehicleParams
    derived: Derived
    model: mujoco.MjModel
    tyre_ctrl: np.ndarray
    valve_ctrl: np.ndarray
    sensor: dict[str, slice]
    key_static: int
    trailer_tyre_ctrl: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    trailer_valve_ctrl: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    trailer_offsets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    trailer_tracks: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))

    @property
    def road_ctrl(self) -> np.ndarray:
        """All tyre ctrl columns: the tractor's four, then the trailer's."""
        return np.concatenate([self.tyre_ctrl, self.trailer_tyre_ctrl])

    def static_state(self) -> np.ndarray:
        """Full-physics state (``mjSTATE_FULLPHYSICS``) at the ``static`` keyframe."""
        d = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, d, self.key_static)
        mujoco.mj_forward(self.model, d)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        out = np.empty(mujoco.mj_stateSize(self.model, spec))
        mujoco.mj_getState(self.model, d, out, spec)
        return out


def index_truck_model(model: mujoco.MjModel, p: VehicleParams, dv: Derived) -> TruckModel:
    """Wrap a compiled truck ``model`` as a :class:`TruckModel` (ids of its actuators,
    sensors and keyframe); also used by the renderer, which compiles a scene around it."""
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
    axles = trailer_axles(p)
    if not axles:
        return TruckModel(p, dv, model, tyre, valve_a, sensors, key)

    def ids(names: list[str]) -> np.ndarray:
        out = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names])
        if (out < 0).any():
            raise KeyError("trailer actuators missing from the MJCF")
        return out

    t_tyre = ids([f"tyre_{a}_{s}" for a in axles for s in SIDES])
    n = p.trailer.bellows.n_pieces
    t_valve = ids(
        [
            f"bellows_{i:02d}_{a}_{s}" if i < n else f"bellows_affine_{a}_{s}"
            for a in axles
            for s in SIDES
            for i in range(n + 1)
        ]
    )
    # behind the front axle: the wheelbase plus the axle's distance behind the rear axle
    offsets = np.repeat(p.geometry.wheelbase - dv.trailer.x_axles, 2)
    tracks = np.tile([0, 1], len(axles))
    return TruckModel(p, dv, model, tyre, valve_a, sensors, key, t_tyre, t_valve, offsets, tracks)


def load_spec(vehicle: VehicleParams | str = "unladen", path: str | None = None) -> mujoco.MjSpec:
    """``MjSpec`` of the generated truck for ``vehicle``.

    Parameters
    ----------
    vehicle : VehicleParams or str
        Parameters or a preset name.
    path : str, optional
        A scene MJCF that includes ``truck_4x2.xml`` (e.g. ``models/scene_road.xml``): the
        include is resolved to the generated truck of ``vehicle``, not the shipped file.
    """
    p = preset(vehicle) if isinstance(vehicle, str) else vehicle
    xml = truck_xml(p)
    if path is None:
        return mujoco.MjSpec.from_string(xml)
    scene = Path(path)
    return mujoco.MjSpec.from_string(
        scene.read_text(encoding="utf-8"), include={"truck_4x2.xml": xml.encode("utf-8")}
    )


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
        Parameters or a preset name (see ``truckroad_sim.vehicle.PRESETS``).
    timestep : float, optional
        Physics timestep [s]. Default: the MJCF's (2 ms) without ``integrator``; with
        one, its step in ``vehicle.mjcf.INTEGRATOR_STEPS`` (1 ms for the first-order
        integrators, 2 ms for RK4).
    integrator : str, optional
        ``RK4`` (the MJCF's default), ``implicitfast``, ``Euler`` or ``implicit``.
    path : str, optional
        A scene MJCF including ``truck_4x2.xml`` (e.g. ``scene_road.xml``), see
        :func:`load_spec`.

    Returns
    -------
    TruckModel
    """
    p = preset(vehicle) if isinstance(vehicle, str) else vehicle
    spec = load_spec(p, path)
    dv = derive(p)
    if integrator is not None:
        steps = {k.lower(): v for k, v in INTEGRATOR_STEPS.items()}
        if integrator.lower() not in steps:
            raise ValueError(
                f"unknown integrator {integrator!r}; use one of {', '.join(INTEGRATOR_STEPS)}"
            )
        if timestep is None:
            timestep = steps[integrator.lower()]
    if p.longitudinal.enabled:
        # load-transfer motors appended after the MJCF's actuators (vehicle.longitudinal)
        from truckroad_sim.vehicle.longitudinal import add_actuators

        add_actuators(spec, trailer=p.trailer.enabled)
    if timestep is not None:
        # No upper limit: a too coarse step is the divergence check's to report.
        if not (math.isfinite(timestep) and timestep > 0):
            raise ValueError(
                f"timestep = {timestep!r} s: give a positive physics step in seconds (the "
                "model's default is RK4 at 0.002 s)"
            )
        spec.option.timestep = float(timestep)
    if integrator is not None:
        spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    model = spec.compile()
    return index_truck_model(model, p, dv)

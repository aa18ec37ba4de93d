"""Truck model: statics, linear oracle (thesis quarter car), force laws, shipped MJCF."""

from __future__ import annotations

import mujoco
import mujoco.rollout
import numpy as np
import pytest

from truckroad_sim.resources import models_dir
from truckroad_sim.sim import static_state_on_road
from truckroad_sim.vehicle import (
    CORNERS,
    THESIS_QUARTER_CAR,
    build_model,
    derive,
    preset,
    thesis,
)
from truckroad_sim.vehicle.bellows import exact_force
from truckroad_sim.vehicle.params import GRAVITY

PRESETS = ("thesis", "unladen", "laden_40t")


def _quarter_car() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    q = THESIS_QUARTER_CAR
    ms, mus, ks, kt, c = q["ms"], q["mus"], q["ks"], q["kt"], q["c"]
    a = np.array(
        [
            [0, 1, 0, 0],
            [-ks / ms, -c / ms, ks / ms, c / ms],
            [0, 0, 0, 1],
            [ks / mus, c / mus, -(ks + kt) / mus, -c / mus],
        ]
    )
    return a, np.array([0, 0, 0, kt / mus]), np.array([-1.0, 0, 1, 0])


def _damped_hz(eig: np.ndarray) -> np.ndarray:
    return np.sort(eig.imag[eig.imag > 1e-6]) / (2 * np.pi)


def _forward_at_key(tm):
    d = mujoco.MjData(tm.model)
    mujoco.mj_resetDataKeyframe(tm.model, d, tm.key_static)
    mujoco.mj_forward(tm.model, d)
    return d


def _s(tm, d, name: str) -> np.ndarray:
    return d.sensordata[tm.sensor[name]]


@pytest.fixture(scope="module")
def models():
    return {name: build_model(name) for name in PRESETS}


def test_quarter_car_reference_is_the_thesis() -> None:
    """The analytic oracle itself: damped modes 1.52 and 7.12 Hz (thesis 3.1.1)."""
    a, _, _ = _quarter_car()
    np.testing.assert_allclose(_damped_hz(np.linalg.eigvals(a)), [1.52, 7.12], rtol=2e-3)


@pytest.mark.parametrize("name", PRESETS)
def test_static_equilibrium(models, name: str) -> None:
    """At keyframe ``static`` forces balance, the rear is at design height, the axle split
    follows the mass layout, and the front sags only by the leaf-spring law."""
    tm = models[name]
    p, dv = tm.params, tm.derived
    d = _forward_at_key(tm)
    assert np.abs(d.qacc).max() < 1e-8
    tyre = np.array([_s(tm, d, f"tyre_force_{c}")[0] for c in CORNERS])
    m = p.masses
    total = m.front_axle_load + m.rear_axle_load + m.kingpin_load
    assert tyre.sum() == pytest.approx(total * GRAVITY, rel=5e-3)
    assert tyre.sum() == pytest.approx(total * GRAVITY, rel=1e-9)  # exact in fact
    share = m.kingpin_load * m.fifth_wheel_ahead_of_rear / p.geometry.wheelbase
    front = m.front_axle_load + share
    assert (tyre[0] + tyre[1]) / GRAVITY == pytest.approx(front, rel=1e-9)
    assert (tyre[2] + tyre[3]) / GRAVITY == pytest.approx(total - front, rel=1e-9)
    assert abs(_s(tm, d, "level_rear_left")[0]) < 1e-12
    for c in ("rear_left", "rear_right"):
        assert abs(_s(tm, d, f"extension_{c}")[0]) < 1e-12
    sag = -(dv.spring_force_front - p.leaf_front.design_force) / p.leaf_front.rate
    for c in ("front_left", "front_right"):
        assert _s(tm, d, f"extension_{c}")[0] == pytest.approx(sag, abs=1e-12)
    # Bellows force = gauge pressure x area holds the rear corner load.
    fb = _s(tm, d, "bellows_force_rear_left")[0]
    assert fb * p.bellows.lever_ratio == pytest.approx(dv.spring_force_rear, rel=1e-9)


def test_laden_front_sag_is_leaf_law(models) -> None:
    dv = models["laden_40t"].derived
    assert dv.front_sag == pytest.approx(-(6560.81 - 5000) * GRAVITY / 2 / 300e3, rel=1e-4)


def test_load_changes_charge_and_stiffness(models) -> None:
    """More load -> more charge (pressure) -> stiffer bellows, as the polytropic law says."""
    out = {}
    for name in PRESETS:
        tm = models[name]
        b, dv = tm.params.bellows, tm.derived
        p_abs = dv.bellows_pressure + b.p_atm
        k_exact = (
            b.polytropic_exponent * p_abs * b.area**2 / b.volume
            - dv.bellows_pressure * b.area_slope
        )
        # MuJoCo rate from a finite difference of the bellows force sensor.
        d = _forward_at_key(tm)
        eps = 1e-5
        f = []
        for sgn in (1, -1):
            d.qpos[:] = tm.derived.qpos_static
            d.qpos[5] = -sgn * eps / b.lever_ratio  # heave_rear: bellows extension = -r heave
            mujoco.mj_forward(tm.model, d)
            f.append(_s(tm, d, "bellows_force_rear_left")[0])
        k_mj = -(f[0] - f[1]) / (2 * eps)
        assert k_mj == pytest.approx(k_exact, rel=1e-3)
        out[name] = (dv.charge, k_mj * b.lever_ratio**2)
    assert out["unladen"][0] < out["thesis"][0] < out["laden_40t"][0]
    assert out["unladen"][1] < out["thesis"][1] < out["laden_40t"][1]
    assert out["thesis"][1] == pytest.approx(THESIS_QUARTER_CAR["ks"], rel=1e-3)


def _continuous_linearisation(tm) -> np.ndarray:
    """A of d[q, v]/dt at the static state, by central differences of qacc (integrator-free)."""
    m = tm.model
    d = _forward_at_key(tm)
    q0, nv = d.qpos.copy(), m.nv
    a = np.zeros((2 * nv, 2 * nv))
    a[:nv, nv:] = np.eye(nv)
    eps = 1e-7
    for i in range(2 * nv):
        acc = []
        for sgn in (1, -1):
            d.qpos[:], d.qvel[:] = q0, 0.0
            (d.qpos if i < nv else d.qvel)[i % nv] += sgn * eps
            mujoco.mj_forward(m, d)
            acc.append(d.qacc.copy())
        a[nv:, i] = (acc[0] - acc[1]) / (2 * eps)
    return a


@pytest.mark.parametrize("linear", [True, False])
def test_thesis_modes(linear: bool) -> None:
    """Linearised thesis truck has the quarter car's damped modes (1.52, 7.12 Hz) within 0.5 %."""
    tm = build_model(thesis().with_(linear_bellows=linear))
    hz = _damped_hz(np.linalg.eigvals(_continuous_linearisation(tm)))
    ref = _damped_hz(np.linalg.eigvals(_quarter_car()[0]))
    for f in ref:
        assert np.min(np.abs(hz / f - 1)) < 5e-3, (f, hz)


@pytest.mark.parametrize(
    ("integrator", "dt", "gain_tol", "phase_tol_deg"),
    [("RK4", 0.002, 0.005, 0.2), ("implicitfast", 0.001, 0.03, 2.0)],
)
def test_rear_corner_frequency_response(
    integrator: str, dt: float, gain_tol: float, phase_tol_deg: float
) -> None:
    """Linear oracle: road -> rear suspension deflection from MuJoCo runs vs the analytic
    quarter car G(s) = C (sI - A)^-1 B, 0.3-15 Hz, in-phase input on both rear wheels."""
    tm = build_model(thesis().with_(linear_bellows=True), integrator=integrator, timestep=dt)
    m = tm.model
    freqs = np.array([0.3, 0.7, 1.5, 3.0, 7.0, 15.0])
    settle, amp = 4.0, 1e-3
    nper = np.maximum(2, np.ceil(2.0 * freqs)).astype(int)
    nstep = int(np.ceil((settle + nper / freqs).max() / dt))
    # Sensors of row i describe t = i dt; RK4 holds ctrl over the step, so sample at mid-step.
    t_ctrl = (np.arange(nstep) + (0.5 if integrator == "RK4" else 0.0)) * dt
    u = amp * np.sin(2 * np.pi * freqs[:, None] * t_ctrl[None, :])
    ctrl = np.zeros((freqs.size, nstep, m.nu))
    ctrl[:, :, tm.tyre_ctrl[2]] = u
    ctrl[:, :, tm.tyre_ctrl[3]] = u
    _, sd = mujoco.rollout.rollout(m, mujoco.MjData(m), tm.static_state()[None], ctrl)
    y = -sd[:, :, tm.sensor["extension_rear_left"].start]  # thesis y = x_us - x_s
    t = np.arange(nstep) * dt
    a, b, c = _quarter_car()
    for i, f in enumerate(freqs):
        sel = (t >= settle) & (t < settle + nper[i] / f)
        x = np.column_stack([np.sin(2 * np.pi * f * t[sel]), np.cos(2 * np.pi * f * t[sel])])
        s_, c_ = np.linalg.lstsq(x, y[i, sel], rcond=None)[0]
        h = (s_ + 1j * c_) / amp
        g = c @ np.linalg.solve(2j * np.pi * f * np.eye(4) - a, b)
        assert abs(h) / abs(g) == pytest.approx(1.0, abs=gain_tol), f
        assert abs(np.degrees(np.angle(h / g))) < phase_tol_deg, f


def _set_velocity_and_read(tm, v: np.ndarray, corner: str) -> np.ndarray:
    """Damper force at extension rates ``v`` (only the axle moves, at the static position)."""
    d = _forward_at_key(tm)
    jid = 3 if corner.startswith("front") else 5  # heave_front / heave_rear
    out = []
    for vi in v:
        d.qvel[:] = 0.0
        d.qvel[jid] = -vi  # extension rate = -axle heave rate
        mujoco.mj_forward(tm.model, d)
        out.append(_s(tm, d, f"damper_force_{corner}")[0])
    return np.array(out)


def test_asymmetric_damper_curve(models) -> None:
    """Force-velocity curves equal the spec, with and without the blow-off knee."""
    v = np.linspace(-1.0, 1.0, 81)
    for corner, dmp in (
        ("rear_left", models["unladen"].params.damper_rear),
        ("front_left", models["unladen"].params.damper_front),
    ):
        f = _set_velocity_and_read(models["unladen"], v, corner)
        c = np.where(v > 0, dmp.rebound, dmp.compression)
        if dmp.knee_velocity is None:
            expect = -c * v
        else:
            vk, r = dmp.knee_velocity, dmp.knee_slope_ratio
            expect = -np.sign(v) * np.where(
                np.abs(v) <= vk, c * np.abs(v), c * vk + r * c * (np.abs(v) - vk)
            )
        np.testing.assert_allclose(f, expect, rtol=1e-12, atol=1e-9)
    rear = models["unladen"].params.damper_rear
    assert rear.knee_velocity is not None
    # Rebound harder than compression (ratio 25/8).
    f = _set_velocity_and_read(models["unladen"], np.array([-0.1, 0.1]), "rear_left")
    assert -f[1] / f[0] == pytest.approx(rear.rebound / rear.compression)


def test_bellows_force_height_and_charge(models) -> None:
    """Bellows force vs height at three charges matches the polytropic law (fit <= 2 % of
    the static force over +/-80 mm at the wheel; exact at design height)."""
    tm = models["thesis"]
    b, dv = tm.params.bellows, tm.derived
    e = np.linspace(-0.12, 0.12, 49)
    d = _forward_at_key(tm)
    for scale in (0.8, 1.0, 1.25):
        charge = scale * dv.charge
        f_mj = []
        for ei in e:
            d.qpos[:] = dv.qpos_static
            d.qpos[5] = -ei / b.lever_ratio
            d.act[:] = charge
            mujoco.mj_forward(tm.model, d)
            assert _s(tm, d, "bellows_extension_rear_left")[0] == pytest.approx(ei, abs=1e-12)
            f_mj.append(_s(tm, d, "bellows_force_rear_left")[0])
        f_ex = exact_force(
            e, charge, b.area, b.area_slope, b.volume, b.polytropic_exponent, b.p_atm
        )
        assert np.abs(np.array(f_mj) - f_ex).max() < 0.02 * dv.bellows_force * scale
        mid = e.size // 2
        assert f_mj[mid] == pytest.approx(f_ex[mid], rel=1e-6)


def test_tyre_lift_off_is_exact_zero(models) -> None:
    tm = models["unladen"]
    d = _forward_at_key(tm)
    kt, d0 = tm.params.tyre_front.stiffness, tm.derived.tyre_deflection_front
    for road, expect in ((0.0, kt * d0), (-d0 + 1e-4, kt * 1e-4), (-d0, 0.0), (-0.2, 0.0)):
        d.ctrl[tm.tyre_ctrl[0]] = road
        mujoco.mj_forward(tm.model, d)
        f = _s(tm, d, "tyre_force_front_left")[0]
        if expect == 0.0:
            assert f == 0.0
        else:
            assert f == pytest.approx(expect, rel=1e-9)


def test_bump_stop_progressive(models) -> None:
    tm = models["unladen"]
    st = tm.params.bumpstop_rear
    d = _forward_at_key(tm)
    x = -st.gap - np.linspace(0.0, 0.03, 61)  # extension, beyond contact
    f = []
    for xi in x:
        d.qpos[:] = tm.derived.qpos_static
        d.qpos[5] = -xi  # rear axle up: extension = -heave_rear
        mujoco.mj_forward(tm.model, d)
        f.append(_s(tm, d, "bumpstop_force_rear_left")[0])
    f = np.array(f)
    delta = -x - st.gap
    expect = sum(r * np.maximum(0.0, delta - o) for o, r in zip(st.onsets, st.rates, strict=True))
    np.testing.assert_allclose(f, expect, rtol=1e-9, atol=1e-6)
    k = np.diff(f) / np.diff(delta)
    assert np.all(np.diff(k) >= -1e-3)  # rate never decreases
    assert k[0] == pytest.approx(1e6, rel=1e-6)
    assert k[-1] > 10e6
    # Not engaged before the gap; rebound stop beyond the rebound limit.
    d.qpos[:] = tm.derived.qpos_static
    d.qpos[5] = st.gap - 1e-4
    mujoco.mj_forward(tm.model, d)
    assert _s(tm, d, "bumpstop_force_rear_left")[0] == 0.0
    d.qpos[5] = -(st.rebound_limit + 0.002)
    mujoco.mj_forward(tm.model, d)
    assert _s(tm, d, "bumpstop_force_rear_left")[0] == pytest.approx(
        -st.rebound_rate * 0.002, rel=1e-6
    )


def test_charge_moves_ride_height_as_predicted(models) -> None:
    """+20 % charge raises the rear by the height where the exact bellows law carries the
    same load again (within 3 %)."""
    from scipy.optimize import brentq

    tm = models["thesis"]
    b, dv = tm.params.bellows, tm.derived
    state = static_state_on_road(tm, np.zeros(4), charge_scale=1.2)
    d = mujoco.MjData(tm.model)
    mujoco.mj_setState(tm.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(tm.model, d)
    assert np.abs(d.qacc).max() < 1e-6
    rise = _s(tm, d, "extension_rear_left")[0]
    e = brentq(
        lambda x: (
            exact_force(
                x, 1.2 * dv.charge, b.area, b.area_slope, b.volume, b.polytropic_exponent, b.p_atm
            )
            - dv.bellows_force
        ),
        -0.1,
        0.3,
    )
    assert rise == pytest.approx(e / b.lever_ratio, rel=0.03)
    assert rise > 0.015


def test_shipped_xml_is_the_unladen_preset() -> None:
    """models/truck_4x2.xml as shipped equals build_model('unladen') number by number."""
    raw = mujoco.MjModel.from_xml_path(str(models_dir() / "truck_4x2.xml"))
    built = build_model("unladen").model
    assert (raw.nq, raw.nv, raw.nu, raw.na, raw.ntendon, raw.nsensordata) == (
        built.nq,
        built.nv,
        built.nu,
        built.na,
        built.ntendon,
        built.nsensordata,
    )
    for attr in ("body_mass", "body_inertia", "body_ipos", "body_pos", "jnt_pos"):
        np.testing.assert_allclose(
            getattr(raw, attr), getattr(built, attr), rtol=1e-6, atol=1e-9, err_msg=attr
        )
    for i in range(raw.nu):
        name = raw.actuator(i).name
        j = built.actuator(name).id
        for attr in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange"):
            np.testing.assert_allclose(
                getattr(raw, attr)[i],
                getattr(built, attr)[j],
                rtol=1e-6,
                atol=1e-6,
                err_msg=f"{name} {attr}",
            )
    for i in range(raw.ntendon):
        name = raw.tendon(i).name
        j = built.tendon(name).id
        a, b = raw.tendon_adr[i], built.tendon_adr[j]
        n = raw.tendon_num[i]
        np.testing.assert_array_equal(raw.wrap_objid[a : a + n], built.wrap_objid[b : b + n])
        np.testing.assert_allclose(
            raw.wrap_prm[a : a + n], built.wrap_prm[b : b + n], rtol=1e-7, atol=1e-12, err_msg=name
        )
    np.testing.assert_allclose(raw.key_qpos, built.key_qpos, atol=1e-9)
    np.testing.assert_allclose(raw.key_act, built.key_act, rtol=1e-8)


def test_scene_compiles_with_truck() -> None:
    scene = mujoco.MjModel.from_xml_path(str(models_dir() / "scene_road.xml"))
    assert scene.nu == build_model("unladen").model.nu
    assert mujoco.mj_name2id(scene, mujoco.mjtObj.mjOBJ_GEOM, "road_surface") >= 0


def test_derived_axle_loads_match_presets() -> None:
    assert derive(preset("unladen")).axle_loads == pytest.approx((5000.0, 2600.0))
    front, rear = derive(preset("laden_40t")).axle_loads
    assert front + rear == pytest.approx(5000 + 2600 + 10500)
    assert front == pytest.approx(5000 + 10500 * 0.55 / 3.70)
    assert derive(preset("thesis")).axle_loads[1] == pytest.approx(2 * (2591 + 600))

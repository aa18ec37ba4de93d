"""The MJCF generator: shipped file = generated, naming, default classes, clean stepping."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from truckroad_sim.constants import GRAVITY
from truckroad_sim.resources import models_dir
from truckroad_sim.vehicle import PRESETS, build_model
from truckroad_sim.vehicle.mjcf import SHIPPED_PRESET, main, same_xml, truck_xml

SHIPPED = models_dir() / "truck_4x2.xml"
#: Last name parts an element may carry: <part>_<axle>_<side> or <part>_<body>.
_SUFFIX = re.compile(r"(^|_)(chassis|driver|front|rear|semitrailer|trailer\d)(_(left|right))?$")


def test_shipped_xml_is_the_generated_one() -> None:
    """Byte for byte but for the numbers' last digits (``mjcf.XML_RTOL``: the bellows fit
    runs on OpenBLAS, whose CPU-specific kernels change its coefficients by ~1e-10)."""
    assert same_xml(SHIPPED.read_text(encoding="utf-8"), truck_xml(SHIPPED_PRESET)), (
        "models/truck_4x2.xml is stale: run `python -m truckroad_sim.vehicle`"
    )
    assert main(["--check"]) == 0


def test_same_xml_allows_last_digits_only() -> None:
    a = '<general name="b_00_rear_left" gainprm="-10727.995514137323 -76189.39018808622 0"/>'
    assert same_xml(a, a.replace("-10727.995514137323", "-10727.99551499141"))  # 8e-11
    assert not same_xml(a, a.replace("-10727.995514137323", "-10727.9957"))  # 1.7e-8
    assert not same_xml(a, a.replace("rear_left", "rear_right"))
    assert not same_xml(a, a.replace(' 0"', '"'))  # a number fewer


def test_check_flags_a_stale_file(tmp_path) -> None:
    out = tmp_path / "truck.xml"
    out.write_text(SHIPPED.read_text().replace('mass="5750"', 'mass="5751"'))
    assert main(["--check", "-o", str(out)]) == 1
    assert main(["-o", str(out)]) == 0
    assert main(["--check", "-o", str(out)]) == 0


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_element_is_named_by_part_axle_side(name: str) -> None:
    m = build_model(name).model
    for objtype, count in (
        (mujoco.mjtObj.mjOBJ_BODY, m.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
        (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, m.nsensor),
    ):
        start = 1 if objtype == mujoco.mjtObj.mjOBJ_BODY else 0  # world body
        for i in range(start, count):
            n = mujoco.mj_id2name(m, objtype, i)
            assert n and _SUFFIX.search(n), (objtype, i, n)


def test_shared_attributes_live_in_default_classes() -> None:
    text = SHIPPED.read_text()
    # one-sided force ranges are stated once per class, not per actuator
    assert text.count('forcerange="0 1e9"') <= 4
    assert text.count('forcerange="-1e9 0"') <= 2
    assert "1e+09" not in text
    m = mujoco.MjModel.from_xml_path(str(SHIPPED))
    big = m.actuator_forcerange[:, 1] == 1e9
    assert big.sum() >= 20  # ... yet every tyre, bump stop and bellows piece has it


def test_comments_state_the_numbers_they_describe() -> None:
    text = SHIPPED.read_text()
    # formula comments are rendered from the values: the sprung-mass comment agrees
    m = mujoco.MjModel.from_xml_path(str(SHIPPED))
    chassis = m.body("chassis")
    assert f"= {float(chassis.mass[0]):.6g} kg" in text
    assert "0.8 % RMS" not in text and "without gravity" not in text.lower()


def test_shipped_xml_steps_without_warnings_under_random_control() -> None:
    """10 s of random road heights and valve flows: no MuJoCo warning, finite state,
    and the accelerometers report proper acceleration (+g at rest)."""
    m = mujoco.MjModel.from_xml_path(str(SHIPPED))
    d = mujoco.MjData(m)
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "static")
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    acc = m.sensor("acc_chassis")
    assert d.sensordata[acc.adr[0] + 2] == pytest.approx(GRAVITY, rel=1e-9)
    tyres = [
        m.actuator(f"tyre_{c}").id for c in ("front_left", "front_right", "rear_left", "rear_right")
    ]
    valves = {
        side: [
            i
            for i in range(m.nu)
            if m.actuator(i).name.startswith("bellows_")
            and m.actuator(i).name.endswith(f"rear_{side}")
            and m.actuator_dyntype[i] == mujoco.mjtDyn.mjDYN_INTEGRATOR
        ]
        for side in ("left", "right")
    }
    rng = np.random.default_rng(11)
    hold = 0.02  # new random ctrl every 20 ms [s]
    n_hold = round(hold / m.opt.timestep)
    for _ in range(round(10.0 / hold)):
        d.ctrl[tyres] = rng.normal(0.0, 0.02, 4)  # road heights [m], ~class D
        for ids in valves.values():
            d.ctrl[ids] = rng.uniform(-0.5, 0.5)  # charge rate [1/s]
        mujoco.mj_step(m, d, nstep=n_hold)
        assert all(w.number == 0 for w in d.warning), [
            (mujoco.mjtWarning(i).name, w.number) for i, w in enumerate(d.warning) if w.number
        ]
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    assert np.all(np.isfinite(d.act)) and np.all(np.isfinite(d.sensordata))
    assert abs(d.qpos[0]) < 0.5  # the chassis stays on its suspension

"""Independent hand oracles and measurement helpers shared by tests (no truckroad_sim code
inside)."""

from __future__ import annotations

import numpy as np


def rigid_sum(
    parts: list[tuple[float, np.ndarray, np.ndarray]],
) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], CoG [m] and 3x3 inertia about the CoG [kg m^2] of rigid parts, each
    (mass, CoG, inertia about its own CoG): the general parallel-axis theorem
    ``I = sum I_i + m_i (|r|^2 E - r r^T)`` with r from the common CoG."""
    mass = sum(mi for mi, _, _ in parts)
    com = sum(mi * ri for mi, ri, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for mi, ri, ii in parts:
        r = ri - com
        inertia += ii + mi * (r @ r * np.eye(3) - np.outer(r, r))
    return mass, com, inertia


def dof_stiffness(model, key: int, dof: int, eps: float = 1e-6):
    """-d(generalised force on ``dof``)/d(``dof``) at keyframe ``key``, every other
    coordinate held, by central differences (actuator + passive - bias forces)
    [N/m or N m/rad]; returns it and an MjData left at the keyframe, forward-computed."""
    import mujoco

    d = mujoco.MjData(model)
    out = []
    for sgn in (1.0, -1.0):
        mujoco.mj_resetDataKeyframe(model, d, key)
        d.qpos[dof] += sgn * eps
        mujoco.mj_forward(model, d)
        out.append(d.qfrc_actuator[dof] + d.qfrc_passive[dof] - d.qfrc_bias[dof])
    mujoco.mj_resetDataKeyframe(model, d, key)
    mujoco.mj_forward(model, d)
    return -(out[0] - out[1]) / (2 * eps), d


def vm_flags(address: int) -> list[str]:
    """VmFlags of the mapping of this process that contains ``address`` (Linux)."""
    flags: list[str] = []
    inside = False
    with open("/proc/self/smaps") as f:
        for line in f:
            head = line.split()[0]
            if "-" in head and not head.endswith(":"):
                lo, hi = (int(v, 16) for v in head.split("-"))
                inside = lo <= address < hi
            elif inside and head == "VmFlags:":
                flags = line.split()[1:]
                break
    return flags

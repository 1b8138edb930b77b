"""Virtual springy legs (hip -> leg end) with polar Jacobians from MuJoCo's own Jacobians.

A :class:`VirtualLeg` is the vector ``d = p_hip - p_end`` in the sagittal (x, z) plane, from the
leg end (the 5-link's foot, the 7-link's ankle) to the hip. Its polar coordinates are the length
``L = |d|`` and the angle ``alpha = atan2(d_z, d_x)`` from the +x axis (counter-clockwise
positive: pi/2 is vertical, > pi/2 puts the foot ahead of the hip). The Cartesian Jacobian
``J = d(p_hip - p_end)/dq`` comes from two ``mj_jacSite`` calls into preallocated buffers; the
polar Jacobian rows are

    J_L     = (d_x J_x + d_z J_z) / L
    J_alpha = (d_x J_z - d_z J_x) / L^2,

so a polar force ``(F_r, tau_alpha)`` (axial force on the hip, generalised force on ``alpha``)
maps to generalised forces ``J_L^T F_r + J_alpha^T tau_alpha`` = ``J^T F_hip`` with ``F_hip`` the
same force in world coordinates. Per-step work is scalar Python (SPEC §5: numpy on 2-vectors
costs ~10x a MuJoCo step); only the Jacobian columns of the dofs on the leg's kinematic chain
are read.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from .laws import polar_jt_torque, polar_state

__all__ = [
    "ModelNames", "VirtualLeg", "actuator_of", "chain_dofs", "hold_point_still", "hold_still_rates",
    "leg_ik", "model_names", "set_root_swing_rates",
]

# Rows of a MuJoCo 3xnv translational Jacobian in the sagittal plane.
_X, _Z = 0, 2
_XZ = np.array([_X, _Z])


@dataclass(frozen=True)
class ModelNames:
    """Name -> address tables of a model (joints' qpos and dof addresses, site, geom and body
    ids): what a reset looks up a dozen times, read once per model."""

    qpos: dict[str, int]
    dof: dict[str, int]
    site: dict[str, int]
    geom: dict[str, int]
    body: dict[str, int]


# Per model object, dropped with it. The tables depend only on the model's structure, which
# nothing changes in place (domain randomisation changes values, not names or sizes).
_NAMES: weakref.WeakKeyDictionary[mujoco.MjModel, ModelNames] = weakref.WeakKeyDictionary()


def model_names(model: mujoco.MjModel) -> ModelNames:
    """The name tables of ``model`` (built on first use, then cached for that model object)."""
    names = _NAMES.get(model)
    if names is None:
        def table(kind: mujoco.mjtObj, count: int) -> dict[str, int]:
            return {name: i for i in range(count) if (name := mujoco.mj_id2name(model, kind, i))}

        joints = table(mujoco.mjtObj.mjOBJ_JOINT, model.njnt)
        names = _NAMES[model] = ModelNames(
            qpos={n: int(model.jnt_qposadr[j]) for n, j in joints.items()},
            dof={n: int(model.jnt_dofadr[j]) for n, j in joints.items()},
            site=table(mujoco.mjtObj.mjOBJ_SITE, model.nsite),
            geom=table(mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
            body=table(mujoco.mjtObj.mjOBJ_BODY, model.nbody))
    return names


def chain_dofs(model: mujoco.MjModel, body_id: int) -> list[int]:
    """Dof addresses of every joint from the world down to ``body_id`` (root first)."""
    dofs: list[int] = []
    b = body_id
    while b > 0:
        start = int(model.body_dofadr[b])
        dofs[:0] = range(start, start + int(model.body_dofnum[b]))
        b = int(model.body_parentid[b])
    return dofs


def leg_ik(psi: float, length: float, link: float, pitch: float) -> tuple[float, float]:
    """Hip and knee angles placing the leg end (the 5-link's foot, the 7-link's ankle) at
    ``length`` from the hip, ``psi`` from the downward vertical (+: forward), for two equal
    links of ``link`` and trunk ``pitch`` (both robots' start states)."""
    ratio = min(1.0, length / (2.0 * link))
    half_bend = math.acos(ratio)
    knee = -2.0 * half_bend
    femur_abs = psi + half_bend
    return femur_abs - pitch, knee


def set_root_swing_rates(model: mujoco.MjModel, data: mujoco.MjData, swing: str, speed: float,
                         vz: float, pitch_rate: float, swing_hip_rate: float,
                         swing_knee_rate: float) -> None:
    """Write the root (x, z, pitch) and swing hip/knee velocities of a planar biped."""
    qvel, dof = data.qvel, model_names(model).dof
    qvel[dof["rootx"]] = speed
    qvel[dof["rootz"]] = vz
    qvel[dof["rooty"]] = pitch_rate
    qvel[dof[f"{swing}_hip"]] = swing_hip_rate
    qvel[dof[f"{swing}_knee"]] = swing_knee_rate


def hold_point_still(model: mujoco.MjModel, data: mujoco.MjData, site_name: str,
                     leg_dofs: Sequence[int]) -> None:
    """Set the ``leg_dofs`` rates so site ``site_name`` has zero sagittal (x, z) velocity.

    Solves J_leg qdot_leg = -J_rest qdot_rest; needs the Jacobians of the current state
    (call after ``mj_forward``).
    """
    jac = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac, None, model_names(model).site[site_name])
    hold_still_rates(jac, data.qvel, np.asarray(leg_dofs, dtype=np.intp))


def hold_still_rates(jac: np.ndarray, qvel: np.ndarray, leg_dofs: np.ndarray) -> None:
    """:func:`hold_point_still` given the point's translational Jacobian ``jac`` (3 x nv):
    ``qvel[leg_dofs]`` such that ``jac``'s x and z rows times ``qvel`` are zero."""
    planar = jac[_XZ]
    rest = planar @ qvel - planar[:, leg_dofs] @ qvel[leg_dofs]
    qvel[leg_dofs] = np.linalg.solve(planar[:, leg_dofs], -rest)


class VirtualLeg:
    """The virtual leg from site ``end_site`` to site ``hip_site``.

    ``joints`` are the leg's actuated joints (proximal first) whose torques
    :meth:`joint_torques` returns. Call :meth:`update` once per control step (after
    ``mj_step1``/``mj_forward``: it needs ``site_xpos`` and the kinematic Jacobians); it fills
    the scalar attributes ``length``, ``angle``, ``length_rate``, ``angle_rate``, ``dx``, ``dz``.
    """

    def __init__(self, model: mujoco.MjModel, hip_site: str, end_site: str,
                 joints: Sequence[str]) -> None:
        self.hip_site = model.site(hip_site).id
        self.end_site = model.site(end_site).id
        self.end_name = end_site
        self.nv = model.nv
        hip_dofs = set(chain_dofs(model, int(model.site_bodyid[self.hip_site])))
        end_dofs = chain_dofs(model, int(model.site_bodyid[self.end_site]))
        # d(p_hip - p_end)/dq is non-zero only on the dofs of either chain.
        self.dofs: list[int] = sorted(hip_dofs | set(end_dofs))
        self.joint_dofs: list[int] = [int(model.joint(j).dofadr[0]) for j in joints]
        missing = [j for j, d in zip(joints, self.joint_dofs, strict=True) if d not in end_dofs]
        if missing:
            raise ValueError(f"joints {missing} are not on the chain of site {end_site!r}")
        self.joint_names = tuple(joints)
        self.jac_hip = np.zeros((3, model.nv))
        self.jac_end = np.zeros((3, model.nv))
        self.jac = np.zeros((3, model.nv))  # J of p_hip - p_end, refreshed by update()
        # Joint-column entries of J (x, z rows), refreshed by update(): the JT mapping's input.
        self.jx: list[float] = [0.0] * len(self.joint_dofs)
        self.jz: list[float] = [0.0] * len(self.joint_dofs)
        self.dx = 0.0
        self.dz = 0.0
        self.length = 0.0
        self.angle = 0.5 * math.pi
        self.length_rate = 0.0
        self.angle_rate = 0.0
        self.end_x = 0.0
        self.end_z = 0.0

    def update(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Refresh position, polar coordinates, their rates and the Jacobian entries."""
        mujoco.mj_jacSite(model, data, self.jac_hip, None, self.hip_site)
        mujoco.mj_jacSite(model, data, self.jac_end, None, self.end_site)
        np.subtract(self.jac_hip, self.jac_end, out=self.jac)
        rows = self.jac.tolist()
        jx_row = rows[_X]
        jz_row = rows[_Z]
        hip = data.site_xpos[self.hip_site].tolist()
        end = data.site_xpos[self.end_site].tolist()
        qvel = data.qvel
        vx = 0.0
        vz = 0.0
        for d in self.dofs:
            v = float(qvel[d])
            vx += jx_row[d] * v
            vz += jz_row[d] * v
        dx = hip[0] - end[0]
        dz = hip[2] - end[2]
        self.end_x = end[0]
        self.end_z = end[2]
        self.dx = dx
        self.dz = dz
        self.length, self.angle, self.length_rate, self.angle_rate = polar_state(dx, dz, vx, vz)
        self.jx = [jx_row[d] for d in self.joint_dofs]
        self.jz = [jz_row[d] for d in self.joint_dofs]

    def joint_torques(self, radial: float, tau_alpha: float) -> list[float]:
        """Polar Jacobian transpose: torques on the leg's joints for ``(F_r, tau_alpha)``.

        ``tau_j = J_L[j] F_r + J_alpha[j] tau_alpha``; valid after :meth:`update`.
        """
        dx = self.dx
        dz = self.dz
        length = self.length
        return [polar_jt_torque(dx, dz, length, jx, jz, radial, tau_alpha)
                for jx, jz in zip(self.jx, self.jz, strict=True)]

    def polar_jacobian(self) -> np.ndarray:
        """Full polar Jacobian rows ``[J_L; J_alpha]``, shape (2, nv) (a new array; after
        :meth:`update`). For tests, logging and the OSC mapping, not the per-step JT path."""
        jx = self.jac[_X]
        jz = self.jac[_Z]
        inv_l = 1.0 / self.length
        out = np.empty((2, self.nv))
        out[0] = (self.dx * jx + self.dz * jz) * inv_l
        out[1] = (self.dx * jz - self.dz * jx) * inv_l * inv_l
        return out

    def cartesian_jacobian(self) -> np.ndarray:
        """``d(p_hip - p_end)/dq`` in the sagittal plane, shape (2, nv) (a new array; after
        :meth:`update`)."""
        return self.jac[[_X, _Z]]


def actuator_of(model: mujoco.MjModel, joint: str) -> int:
    """Id of the actuator driving ``joint`` (resolved once, by the joint it transmits to)."""
    jid = model.joint(joint).id
    for a in range(model.nu):
        if (int(model.actuator_trntype[a]) == mujoco.mjtTrn.mjTRN_JOINT
                and int(model.actuator_trnid[a, 0]) == jid):
            return a
    raise ValueError(f"no actuator drives joint {joint!r}")

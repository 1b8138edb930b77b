"""Mapping desired leg forces to joint torques: polar Jacobian transpose and constrained OSC.

Two mappings, selectable by name (:data:`MAPPINGS`):

``"jt"`` (thesis §3.3.3.2, Pratt's virtual model control): each leg's polar force
``(F_r, tau_alpha)`` becomes ``tau = J_polar^T [F_r, tau_alpha]`` on that leg's joints
(:meth:`controllers.legs.VirtualLeg.joint_torques`). Cheap, scalar, ignores the dynamics.

``"osc"`` (thesis §3.3.3.1, Mistry & Righetti 2012, "Operational space control of constrained
and underactuated systems", with Aghili's 2005 orthogonal projection). With the constraint
Jacobian ``J_c`` (the feet held on the ground), ``P = I - J_c^+ J_c`` projects the dynamics
``M qdd + h = tau + J_c^T lambda`` onto the constraint-consistent motions and
``M_c = P M + I - P`` is invertible. For the task Jacobian ``J`` (the stacked
``d(p_hip - p_end)/dq`` of the legs) and task force ``F``:

    Lambda_c = (J M_c^-1 P J^T)^+                     (constrained task-space inertia)
    J^{T#}   = Lambda_c J M_c^-1 P                    (dynamically consistent inverse of J^T)
    N        = I - J^T J^{T#}                         (null space of the task)
    tau      = J^T F + N tau_0,   tau_0 = -[(I - B) N]^+ (I - B) J^T F
             = (I - N [(I - B) N]^+) J^T F,

``B`` selecting the actuated dofs. The null-space term leaves the task accelerations of
``J^T F`` unchanged (``J M_c^-1 P N = 0``) and cancels the generalised force on the unactuated
root dofs. The thesis prints ``J^{T#} = (J M_c P J^T)^-1 M_c^-1 P``: it drops the inverse on the
first ``M_c`` and the ``J`` in front of ``M_c^-1 P`` (the dimensions do not match as printed);
the form above is the paper's. The pseudo-inverse in ``Lambda_c`` covers double support, where
both legs' tasks and both feet's constraints make ``J M_c^-1 P J^T`` singular.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

__all__ = ["MAPPINGS", "OperationalSpaceMapping", "check_mapping"]

MAPPINGS: tuple[str, ...] = ("jt", "osc")

# Relative singular-value cut-off of the pseudo-inverses: well above round-off, well below the
# conditioning of a walking posture.
_RCOND = 1e-9


def check_mapping(mapping: str) -> str:
    """Return ``mapping`` if it is a known mapping name, else raise ValueError."""
    if mapping not in MAPPINGS:
        raise ValueError(f"unknown mapping {mapping!r}; valid choices: {list(MAPPINGS)}")
    return mapping


class OperationalSpaceMapping:
    """Constrained, underactuated operational-space control (Mistry & Righetti 2012).

    ``actuated_dofs`` are the dof addresses that motors drive (gear 1); every other dof (the
    floating root) is unactuated. Buffers are allocated once; the per-step cost is a few small
    dense solves (tens of microseconds: use ``"jt"`` where speed matters).
    """

    def __init__(self, model: mujoco.MjModel, actuated_dofs: Sequence[int]) -> None:
        nv = model.nv
        dofs = [int(d) for d in actuated_dofs]
        bad = [d for d in dofs if not 0 <= d < nv]
        if bad:
            raise ValueError(f"actuated dofs {bad} out of range [0, {nv})")
        self.nv = nv
        self.actuated_dofs = np.array(dofs, dtype=int)
        self.unactuated = np.diag([0.0 if d in dofs else 1.0 for d in range(nv)])  # I - B
        self.mass = np.zeros((nv, nv))
        self.eye = np.eye(nv)

    def generalized_forces(self, model: mujoco.MjModel, data: mujoco.MjData,
                           task_jacobian: np.ndarray, task_force: np.ndarray,
                           constraint_jacobian: np.ndarray | None = None) -> np.ndarray:
        """Generalised forces ``tau`` (nv,) realising ``task_force`` on ``task_jacobian``.

        Needs the inertia matrix (after ``mj_step1`` / ``mj_forward``). ``constraint_jacobian``
        (k, nv) are the ground-held foot points; None or 0 rows: unconstrained (flight). The
        entries on unactuated dofs are zero up to round-off whenever ``(I - B) N`` spans the
        unactuated dofs; callers apply only the actuated entries.
        """
        jac = np.atleast_2d(np.asarray(task_jacobian, dtype=float))
        force = np.asarray(task_force, dtype=float).reshape(-1)
        if jac.shape[1] != self.nv or jac.shape[0] != force.size:
            raise ValueError(
                f"task_jacobian {jac.shape} and task_force {force.shape} do not match nv={self.nv}"
            )
        mujoco.mj_fullM(model, data, self.mass)
        eye = self.eye
        if constraint_jacobian is None or np.size(constraint_jacobian) == 0:
            proj = eye
        else:
            jc = np.atleast_2d(np.asarray(constraint_jacobian, dtype=float))
            proj = eye - np.linalg.pinv(jc, rcond=_RCOND) @ jc
        mc = proj @ self.mass + eye - proj
        mc_inv_p = np.linalg.solve(mc, proj)
        lam = np.linalg.pinv(jac @ mc_inv_p @ jac.T, rcond=_RCOND)
        jt_sharp = lam @ jac @ mc_inv_p
        null = eye - jac.T @ jt_sharp
        jt_f = jac.T @ force
        u_null = self.unactuated @ null
        return jt_f - null @ (np.linalg.pinv(u_null, rcond=_RCOND) @ (self.unactuated @ jt_f))

    def actuator_torques(self, model: mujoco.MjModel, data: mujoco.MjData,
                         task_jacobian: np.ndarray, task_force: np.ndarray,
                         constraint_jacobian: np.ndarray | None = None) -> np.ndarray:
        """The actuated entries of :meth:`generalized_forces`, in ``actuated_dofs`` order."""
        tau = self.generalized_forces(model, data, task_jacobian, task_force, constraint_jacobian)
        return tau[self.actuated_dofs]

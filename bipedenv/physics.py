"""Named observables of a simulated biped: what controllers, envs and tests read off MuJoCo.

Every id is resolved by name once, at construction; the per-step reads are plain indexing.
Forces are in the world frame, as (x, z) pairs: the robots are planar.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import mujoco
import numpy as np

from bipedenv.models import TERRAIN_NAME, BipedModel

__all__ = ["BipedPhysics", "ContactScan"]


@dataclass(frozen=True)
class ContactScan:
    """Terrain contacts of one physics step, per foot contact geom (order of
    ``RobotInfo.foot_geoms``)."""

    foot_contacts: np.ndarray  # bool, (n_foot_geoms,)
    foot_forces: np.ndarray  # (n_foot_geoms, 2): GRF (x, z) in N
    non_foot_geom: str | None  # a non-foot robot geom touching the terrain, if any


class BipedPhysics:
    """Read-only views of a :class:`~bipedenv.models.BipedModel` simulation."""

    def __init__(self, biped: BipedModel, data: mujoco.MjData) -> None:
        model = biped.model
        info = biped.info
        self.biped = biped
        self.model = model
        self.data = data
        self.info = info
        self.trunk_id = model.body(info.trunk).id
        self.qpos_x = int(model.joint(info.root_joints[0]).qposadr[0])
        self.qpos_z = int(model.joint(info.root_joints[1]).qposadr[0])
        self.qpos_pitch = int(model.joint(info.root_joints[2]).qposadr[0])
        self.dof_x = int(model.joint(info.root_joints[0]).dofadr[0])
        self.dof_z = int(model.joint(info.root_joints[1]).dofadr[0])
        self.dof_pitch = int(model.joint(info.root_joints[2]).dofadr[0])
        joints = info.actuated_joints
        self.joint_names = joints
        self.joint_qpos = np.array([model.joint(j).qposadr[0] for j in joints], dtype=int)
        self.joint_dof = np.array([model.joint(j).dofadr[0] for j in joints], dtype=int)
        self.terrain_geom = model.geom(TERRAIN_NAME).id
        self.foot_geom_names = info.foot_geoms
        self.foot_geom_ids = np.array([model.geom(g).id for g in info.foot_geoms], dtype=int)
        # geom id -> slot in foot_geom_ids, or -1 for a non-foot robot geom
        self._foot_slot = np.full(model.ngeom, -1, dtype=int)
        self._foot_slot[self.foot_geom_ids] = np.arange(self.foot_geom_ids.size)
        self._foot_slot_list: list[int] = self._foot_slot.tolist()
        self._force6 = np.zeros(6)
        self._pyramidal = model.opt.cone == mujoco.mjtCone.mjCONE_PYRAMIDAL
        # One foot body per side (the body of its first contact geom).
        n_points = len(info.contact_points)
        self._foot_bodies = np.array(
            [model.geom_bodyid[self.foot_geom_ids[k * n_points]] for k in range(len(info.sides))])
        self.total_mass = float(model.body_subtreemass[self.trunk_id])
        self._hip_rest = model.body(info.trunk).pos.copy()

    # --- trunk -------------------------------------------------------------------------------
    @property
    def hip_x(self) -> float:
        """Hip x (m) from qpos alone: the slide joints measure from the trunk body's rest pose."""
        return float(self.data.qpos[self.qpos_x]) + self._hip_rest[0]

    @property
    def hip_z(self) -> float:
        """Hip z (m, world) from qpos alone."""
        return float(self.data.qpos[self.qpos_z]) + self._hip_rest[2]

    @property
    def pitch(self) -> float:
        """Absolute trunk angle from the vertical, counter-clockwise positive (+: leaning back)."""
        return float(self.data.qpos[self.qpos_pitch])

    @property
    def pitch_rate(self) -> float:
        return float(self.data.qvel[self.dof_pitch])

    # --- whole body --------------------------------------------------------------------------
    def com(self) -> np.ndarray:
        """Whole-robot centre of mass (x, z), valid after mj_forward / mj_step."""
        c = self.data.subtree_com[self.trunk_id]
        return np.array([c[0], c[2]])

    def com_velocity(self) -> np.ndarray:
        """Whole-robot CoM velocity (x, z); computes mj_subtreeVel."""
        mujoco.mj_subtreeVel(self.model, self.data)
        v = self.data.subtree_linvel[self.trunk_id]
        return np.array([v[0], v[2]])

    def joint_angles(self) -> np.ndarray:
        return self.data.qpos[self.joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self.joint_dof].copy()

    # --- contacts ----------------------------------------------------------------------------
    def foot_forces(self) -> np.ndarray:
        """Ground reaction force (x, z) on each foot contact geom, shape (n_foot_geoms, 2)."""
        return self.scan_contacts().foot_forces

    def _foot_forces(self) -> np.ndarray:
        """The GRF (x, z) on each foot contact geom from the last constraint solve, shape
        (n_foot_geoms, 2). A scalar loop over the handful of contacts a walk has: numpy's
        per-call overhead on such tiny arrays cost ten times the arithmetic (the benchmark's
        recorder reads this every 1 ms step)."""
        out = [[0.0, 0.0] for _ in range(self.foot_geom_ids.size)]
        contact = self.data.contact
        geoms = contact.geom.tolist()
        t, slot_of = self.terrain_geom, self._foot_slot_list
        adrs = contact.efc_address.tolist()
        feet = []  # (contact index, foot slot, sign: +1 when the terrain is geom1, efc address)
        for i, (g1, g2) in enumerate(geoms):
            if g1 == t:
                g, sign = g2, 1.0
            elif g2 == t:
                g, sign = g1, -1.0
            else:
                continue
            # a contact outside the constraint set (efc_address -1) carries no force
            if slot_of[g] >= 0 and adrs[i] >= 0:
                feet.append((i, slot_of[g], sign, adrs[i]))
        if not feet:
            return np.array(out)
        dims = contact.dim.tolist()
        pyramid = self._pyramidal and all(dims[i] == 3 for i, _, _, _ in feet)
        efc = self.data.efc_force
        for i, k, sign, adr in feet:
            if pyramid:
                # mj_contactForce's pyramid decoding: the normal force is the sum of the four
                # edge forces, each tangential one the difference of a pair times its friction
                e0, e1, e2, e3 = efc[adr: adr + 4].tolist()
                mu0, mu1 = contact.friction[i, :2].tolist()
                n_, t1, t2 = ((e0 + e1) + e2) + e3, (e0 - e1) * mu0, (e2 - e3) * mu1
            else:
                mujoco.mj_contactForce(self.model, self.data, i, self._force6)
                n_, t1, t2 = self._force6[:3].tolist()
            # Contact frame rows: normal (geom1 -> geom2), tangent1, tangent2; the force acts
            # on geom2 along +normal, so it is the GRF on the robot geom when the terrain is
            # geom1. World x and z: the frame's columns 0 and 2.
            f = contact.frame[i].tolist()
            row = out[k]
            row[0] += sign * ((f[0] * n_ + f[3] * t1) + f[6] * t2)
            row[1] += sign * ((f[2] * n_ + f[5] * t1) + f[8] * t2)
        return np.array(out)

    def scan_contacts(self, forces: bool = True) -> ContactScan:
        """Flags, forces and the first non-foot geom touching the terrain, from the contacts of
        the last physics step (what an env step reads several times). ``forces=False`` skips
        the per-geom forces (zeros)."""
        flags = self._scan_flags()
        if not forces:
            return flags
        return replace(flags, foot_forces=self._foot_forces())

    def _scan_flags(self) -> ContactScan:
        """``scan_contacts(forces=False)`` as a scalar loop: with the handful of contacts a
        walk has, numpy's per-call overhead on tiny arrays costs more than the loop (the env
        runs this every policy step)."""
        t = self.terrain_geom
        slot = self._foot_slot_list
        flags = [False] * len(self.foot_geom_ids)
        other = -1
        for g1, g2 in self.data.contact.geom.tolist():
            if g1 == t:
                g = g2
            elif g2 == t:
                g = g1
            else:
                continue
            k = slot[g]
            if k >= 0:
                flags[k] = True
            elif other < 0:
                other = g
        return ContactScan(
            foot_contacts=np.array(flags),
            foot_forces=np.zeros((len(flags), 2)),
            non_foot_geom=self.model.geom(other).name if other >= 0 else None,
        )

    def body_grf(self) -> np.ndarray:
        """External (contact) force (x, z) on each leg's foot body, shape (n_sides, 2), from
        ``mj_rnePostConstraint``: one C call instead of decoding every contact. It sums all
        contacts of that body (the 5-link's foot sphere shares the shin body with the shin)."""
        mujoco.mj_rnePostConstraint(self.model, self.data)
        ext = self.data.cfrc_ext[self._foot_bodies]
        return ext[:, [3, 5]].copy()

    def foot_contacts(self) -> np.ndarray:
        """Whether each foot contact geom touches the terrain (bool, shape (n_foot_geoms,))."""
        return self._scan_flags().foot_contacts

    def non_foot_ground_contact(self) -> str | None:
        """Name of a non-foot robot geom touching the terrain, or None."""
        return self._scan_flags().non_foot_geom

    def max_penetration(self) -> float:
        """Deepest terrain penetration among current contacts (m, >= 0)."""
        data = self.data
        depth = 0.0
        for i in range(data.ncon):
            con = data.contact[i]
            if self.terrain_geom in (con.geom1, con.geom2):
                depth = max(depth, -float(con.dist))
        return depth

    def hip_position(self) -> np.ndarray:
        """World position (x, z) of the hip (the root frame), valid after mj_forward / mj_step1."""
        p = self.data.site_xpos[self._hip_site]
        return np.array([p[0], p[2]])

    def hip_velocity(self) -> np.ndarray:
        """World velocity (x, z) of the hip: the root slide joints are aligned with the world."""
        return np.array([self.data.qvel[self.dof_x], self.data.qvel[self.dof_z]])

    def trunk_height(self) -> float:
        """Hip height above the terrain directly under it (m), from qpos alone."""
        return self.hip_z - float(self.biped.height_at(self.hip_x))

    def terrain_ahead(self, offsets: np.ndarray) -> np.ndarray:
        """Terrain height at ``hip_x + offsets`` relative to the terrain under the hip (m)."""
        x = self.hip_x
        ground = np.asarray(self.biped.height_at(x + offsets), dtype=float)
        return ground - float(self.biped.height_at(x))

    @cached_property
    def _hip_site(self) -> int:
        return int(self.model.site(self.info.hip_site).id)

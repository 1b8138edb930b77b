"""The reference controllers' ``"fast"`` implementation: one numba kernel call per step.

:class:`FastFiveLinkController` and :class:`FastSevenLinkController` are the Python controllers
(:mod:`controllers.five_link`, :mod:`controllers.seven_link`) with the per-step work moved into
:mod:`controllers.kernels`. Construction reuses the Python classes' id resolution and parameter
checks, then packs ids, parameters and the gait state into flat int64 / float64 arrays, once.
A call is ``mj_subtreeVel`` plus one kernel call on flat views of ``MjData`` (bound once per
``MjData``): no name look-ups, no allocations. The laws and FSM rules are the Python ones, the
same functions compiled (:mod:`controllers.kernels`); tests/test_fast_controller.py holds the
torques to 1e-9 of the Python implementation (its geometry comes from ``mj_jacSite``, the
kernels' from ``xanchor``/``xaxis``: the last bits differ).

Only the ``"jt"`` mapping is compiled; :class:`~controllers.reference.ReferenceController` uses
the Python implementation for ``"osc"`` (its dense solves cost far more than the dispatch).
The logged :attr:`state` is filled from the kernel's buffers when it is read, not every step.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import mujoco
import numpy as np

from . import kernels as K
from .five_link import SIDES, FiveLinkController, FiveLinkParams
from .fsm import (
    FIVE_LINK_MODES,
    FOOT_ORDER,
    PH_SWING,
    PHASE_ORDER,
    Phase,
    pair_thesis_state,
    stance_leg,
)
from .laws import ControllerState
from .layout import pack
from .legs import VirtualLeg, chain_dofs
from .seven_link import SevenLinkController, SevenLinkParams

__all__ = ["COMMANDS", "COMMAND_FIELDS", "FastFiveLinkController", "FastSevenLinkController"]

# The reference's commands (the planner-level settings a "command"-mode action offsets), one
# name per setting shared by both robots: the VBLA touchdown gain mu (foot placement), the
# trunk-pitch target of force-direction control, the stance leg's stiffness and rest length,
# the minimum swing time (step timing). COMMAND_FIELDS names the parameter each offsets.
COMMANDS: tuple[str, ...] = ("touchdown_mu", "pitch_target", "stiffness", "rest_length",
                             "min_swing_time")
# The parameter field (both robots' dataclasses share the names) each command offsets.
COMMAND_FIELDS: dict[str, str] = {"touchdown_mu": "mu", "pitch_target": "pitch_ref",
                                  "stiffness": "k", "rest_length": "rest_length",
                                  "min_swing_time": "min_swing_time"}

_VIEWS = ("_data", "_args")


def _chain_table(model: mujoco.MjModel, legs: list[VirtualLeg]) -> tuple[np.ndarray, list[int],
                                                                         list[tuple[int, int]]]:
    """Per leg, the rows (dof, joint, is_hinge, on hip chain, on end chain) of the dofs on
    either chain (sorted, as VirtualLeg.dofs), their count, and the rows of the leg's two
    joints."""
    n = max(len(vl.dofs) for vl in legs)
    table = np.zeros((len(legs), n, 5), dtype=np.int64)
    counts: list[int] = []
    rows: list[tuple[int, int]] = []
    for i, vl in enumerate(legs):
        hip = set(chain_dofs(model, int(model.site_bodyid[vl.hip_site])))
        end = set(chain_dofs(model, int(model.site_bodyid[vl.end_site])))
        for r, d in enumerate(vl.dofs):
            jnt = int(model.dof_jntid[d])
            jtype = int(model.jnt_type[jnt])
            if jtype not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
                raise ValueError(f"the fast controller handles hinge and slide joints only; "
                                 f"joint {model.joint(jnt).name!r} has type {jtype}")
            table[i, r] = (d, jnt, jtype == mujoco.mjtJoint.mjJNT_HINGE, d in hip, d in end)
        counts.append(len(vl.dofs))
        if len(vl.joint_dofs) != 2:
            raise ValueError("the fast controller expects two driven joints per leg")
        rows.append((vl.dofs.index(vl.joint_dofs[0]), vl.dofs.index(vl.joint_dofs[1])))
    return table, counts, rows


def _fill_state(st: ControllerState, fv: np.ndarray, stance: str | None, double_support: bool,
                steps: int) -> None:
    """The :class:`ControllerState` fields both kernels keep at the same places."""
    st.time = float(fv[K.F5_TIME])
    st.stance = stance
    st.double_support = double_support
    st.steps = steps
    st.touchdown_angle = float(fv[K.F5_ALPHA_D])
    st.pitch = float(fv[K.F5_PITCH])
    st.pitch_rate = float(fv[K.F5_PITCH_RATE])
    st.com_vx = float(fv[K.F5_VX])
    st.com_vz = float(fv[K.F5_VZ])

# The shared buffer fields (_new_iv, _fill_state) sit at the same indices for both robots.
assert (K.I5_TRUNK, K.I5_PITCH_QPOS, K.I5_PITCH_DOF, K.I5_HIP_SITE) == (
    K.I7_TRUNK, K.I7_PITCH_QPOS, K.I7_PITCH_DOF, K.I7_HIP_SITE)
assert (K.F5_TIME, K.F5_ALPHA_D, K.F5_PITCH, K.F5_PITCH_RATE, K.F5_VX, K.F5_VZ) == (
    K.F7_TIME, K.F7_ALPHA_D, K.F7_PITCH, K.F7_PITCH_RATE, K.F7_VX, K.F7_VZ)


class _FastMixin(ABC):
    """Binding to ``MjData``, lazy logging and pickling shared by both fast controllers."""

    implementation = "fast"
    _data: mujoco.MjData | None
    _args: tuple[np.ndarray, ...]
    _dirty: bool
    _state: ControllerState
    _iv: np.ndarray
    _fv: np.ndarray
    _step: Any  # the robot's numba kernel (a staticmethod)

    @property
    def state(self) -> ControllerState:
        """Logged internals (as the Python controller's), refreshed from the kernel's buffers
        on first read after a call."""
        if self._dirty:
            self._sync()
            self._dirty = False
        return self._state

    @state.setter
    def state(self, value: ControllerState) -> None:
        self._state = value

    @abstractmethod
    def _sync(self) -> None:
        """Copy the kernel's buffers into :attr:`state` (each robot's class defines it)."""

    def _pre_init(self, mapping: str) -> None:
        """Before the base ``__init__``: check ``mapping``; an empty ``_iv`` tells ``reset()``
        (called by the base) that the kernel buffers are not built yet."""
        if mapping != "jt":
            raise ValueError(f"the fast implementation has the 'jt' mapping only, got "
                             f"{mapping!r} (use implementation='python')")
        self._iv = np.zeros(0, dtype=np.int64)
        self._dirty = False

    def _new_iv(self, n: int, hip_site: int) -> np.ndarray:
        """The kernel's integer buffer of ``n`` entries, with the fields both robots share."""
        iv = np.zeros(n, dtype=np.int64)
        iv[K.I5_TRUNK] = self.trunk  # type: ignore[attr-defined]
        iv[K.I5_PITCH_QPOS] = self.pitch_qpos  # type: ignore[attr-defined]
        iv[K.I5_PITCH_DOF] = self.pitch_dof  # type: ignore[attr-defined]
        iv[K.I5_HIP_SITE] = hip_site
        return iv

    _layout: Any  # the kernel's parameter layout (controllers.layout.kernel_layout)

    @property
    def command_slots(self) -> np.ndarray:
        """Index into :attr:`kernel_params` of each of :data:`COMMANDS`."""
        return np.array([getattr(self._layout, COMMAND_FIELDS[c]) for c in COMMANDS],
                        dtype=np.int64)

    @property
    def kernel_params(self) -> np.ndarray:
        """The kernel's float parameter array (read at every step: writing an entry changes
        the law from the next step on)."""
        return self._p  # type: ignore[attr-defined]

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        if data is not self._data:
            self._bind(data)
        mujoco.mj_subtreeVel(model, data)
        self._step(data.time, *self._args)
        self._dirty = True
        return self.ctrl  # type: ignore[attr-defined]

    def _bind(self, data: mujoco.MjData) -> None:
        """Flat views of ``data``'s arrays (its buffers never move for the life of ``data``;
        an MjData attribute read builds a new array object each time)."""
        self._data = data
        self._args = (data.qpos, data.qvel, data.sensordata, data.site_xpos.reshape(-1),
                      data.xanchor.reshape(-1), data.xaxis.reshape(-1),
                      data.subtree_com.reshape(-1), data.subtree_linvel.reshape(-1),
                      self._chain, self._ctrlrange, self._p, self._iv, self._fv, self._geo,
                      self._log, self.ctrl)  # type: ignore[attr-defined]

    def __getstate__(self) -> dict[str, Any]:
        # Copies must not carry (copies of) the MjData the views point into: a copy rebinds to
        # whatever data it is called with.
        state = dict(super().__getstate__())  # type: ignore[misc]
        for name in _VIEWS:
            state.pop(name, None)
        state["_data"] = None
        return state

    def _pack(self, model: mujoco.MjModel, legs: list[VirtualLeg]) -> list[tuple[int, int]]:
        self._chain, counts, rows = _chain_table(model, legs)
        self._ncount = counts
        # (lo, hi) pairs, flat
        self._ctrlrange = np.array(model.actuator_ctrlrange, dtype=np.float64).reshape(-1)
        self._geo = np.zeros(2 * K.GEO_N)
        self._log = np.zeros(2 * K.LOG_N)
        self._data = None
        self._dirty = False
        return rows


class FastFiveLinkController(_FastMixin, FiveLinkController):
    """:class:`~controllers.five_link.FiveLinkController` ("jt" mapping) as one numba kernel."""

    _step = staticmethod(K.five_link_step)
    _layout = K.P5

    def __init__(self, model: mujoco.MjModel, params: FiveLinkParams | None = None,
                 mapping: str = "jt") -> None:
        self._pre_init(mapping)
        super().__init__(model, params, mapping)
        p = self.params
        rows = self._pack(model, [leg.leg for leg in self.legs])
        iv = self._new_iv(K.I5_N, self.legs[0].leg.hip_site)
        iv[K.I5_DEBOUNCE] = p.debounce_steps
        for i, leg in enumerate(self.legs):
            if leg.leg.hip_site != self.legs[0].leg.hip_site:
                raise ValueError("both legs must share the hip site")
            b = K.I5_LEG0 + i * K.I5_LEG_N
            iv[b + K.L5_END] = leg.leg.end_site
            iv[b + K.L5_TOUCH] = leg.touch_adr
            iv[b + K.L5_ACT0], iv[b + K.L5_ACT1] = leg.act_ids
            iv[b + K.L5_NCHAIN] = self._ncount[i]
            iv[b + K.L5_JPOS0], iv[b + K.L5_JPOS1] = rows[i]
        self._iv = iv
        self._fv = np.zeros(K.F5_N)
        self._p = pack(K.P5, p, gravity=self.gravity)
        self.reset()

    def reset(self) -> None:
        """Forget the gait state; the next call picks the stance leg from the feet's heights."""
        super().reset()
        iv = self._iv
        if iv.size == 0:
            return
        iv[K.I5_STARTED] = 0
        iv[K.I5_STANCE] = 0
        iv[K.I5_STEPS] = 0
        iv[K.I5_DOUBLE] = 0
        for i in range(2):
            b = K.I5_LEG0 + i * K.I5_LEG_N
            for f in (K.L5_MODE, K.L5_CONTACT, K.L5_COUNT, K.L5_EXT, K.L5_SCUFF):
                iv[b + f] = 0  # swing, no contact
            fl = K.F5_LEG0 + i * K.F5_LEG_N
            self._fv[fl + K.S5_SINCE] = 0.0
            self._fv[fl + K.S5_TD] = 0.0
            self._fv[fl + K.S5_REST] = self.params.rest_length
        self._fv[K.F5_TIME] = 0.0
        self._dirty = False  # the base reset wrote the reset values into the state

    def leg_modes(self) -> tuple[str, str]:
        """Each leg's mode after the latest call (left, right), from the kernel's log without
        refreshing :attr:`state`."""
        lg = self._log
        return (FIVE_LINK_MODES[int(lg[K.LG_MODE])],
                FIVE_LINK_MODES[int(lg[K.LOG_N + K.LG_MODE])])

    def _sync(self) -> None:
        iv, fv, lg = self._iv, self._fv, self._log
        st = self._state
        _fill_state(st, fv, SIDES[int(iv[K.I5_STANCE])] if iv[K.I5_STARTED] else None,
                    bool(iv[K.I5_DOUBLE]), int(iv[K.I5_STEPS]))
        for i, side in enumerate(SIDES):
            _fill_log(st.legs[side], lg, i)
            st.legs[side].mode = FIVE_LINK_MODES[int(lg[i * K.LOG_N + K.LG_MODE])]


class FastSevenLinkController(_FastMixin, SevenLinkController):
    """:class:`~controllers.seven_link.SevenLinkController` ("jt" mapping) with its gait FSM
    as one numba kernel."""

    _step = staticmethod(K.seven_link_step)
    _layout = K.P7

    def __init__(self, model: mujoco.MjModel, params: SevenLinkParams | None = None,
                 mapping: str = "jt") -> None:
        self._pre_init(mapping)
        super().__init__(model, params, mapping)
        p = self.params
        debounce = self.fsm.legs[0].heel  # the FSM's own step counts (same for heel and toe)
        rows = self._pack(model, [leg.leg for leg in self.legs])
        iv = self._new_iv(K.I7_N, self.hip_site)
        iv[K.I7_ON_STEPS] = debounce.on_steps
        iv[K.I7_OFF_STEPS] = debounce.off_steps
        for i, leg in enumerate(self.legs):
            if leg.leg.hip_site != self.hip_site:
                raise ValueError("both legs must use the hip site")
            b = K.I7_LEG0 + i * K.I7_LEG_N
            iv[b + K.L7_END] = leg.leg.end_site
            iv[b + K.L7_HEEL_ADR] = leg.heel_adr
            iv[b + K.L7_TOE_ADR] = leg.toe_adr
            iv[b + K.L7_TOE_SITE] = leg.toe_site
            iv[b + K.L7_ANKLE_QPOS] = leg.ankle_qpos
            iv[b + K.L7_ANKLE_DOF] = leg.ankle_dof
            iv[b + K.L7_ACT0], iv[b + K.L7_ACT1] = leg.act_ids
            iv[b + K.L7_ANKLE_ACT] = leg.ankle_act
            iv[b + K.L7_NCHAIN] = self._ncount[i]
            iv[b + K.L7_JPOS0], iv[b + K.L7_JPOS1] = rows[i]
        self._iv = iv
        self._fv = np.zeros(K.F7_N)
        self._p = pack(K.P7, p, gravity=self.gravity, dt=self.fsm.legs[0].dt)
        # The FSM runs in the kernel; the Python one would only go stale.
        del self.fsm
        for i in range(2):
            K.seven_link_fsm_reset(self._iv, self._fv, self._p, i, PH_SWING)
        self.reset()

    def reset(self) -> None:
        """Forget the gait state; the next call takes the lower foot as the stance foot."""
        super().reset()
        if self._iv.size == 0:
            return
        self._iv[K.I7_STARTED] = 0
        for i in range(2):
            self._fv[K.F7_LEG0 + i * K.F7_LEG_N + K.S7_REST] = self.params.rest_length
        self._dirty = False  # the base reset wrote the reset values into the state

    def _phases(self) -> tuple[Phase, Phase]:
        iv = self._iv
        return (PHASE_ORDER[int(iv[K.I7_LEG0 + K.L7_PHASE])],
                PHASE_ORDER[int(iv[K.I7_LEG0 + K.I7_LEG_N + K.L7_PHASE])])

    def leg_modes(self) -> tuple[str, str]:
        """Each leg's FSM phase after the latest call (left, right), from the kernel's buffer
        without refreshing :attr:`state`."""
        a, b = self._phases()
        return str(a), str(b)

    def _sync(self) -> None:
        iv, fv, lg = self._iv, self._fv, self._log
        st = self._state
        pa, pb = self._phases()
        stance = stance_leg(pa, pb, fv[K.F7_LEG0 + K.S7_PHASE_TIME],
                            fv[K.F7_LEG0 + K.F7_LEG_N + K.S7_PHASE_TIME])
        st.thesis_state = pair_thesis_state(pa, pb)  # type: ignore[attr-defined]
        _fill_state(st, fv, None if stance is None else SIDES[stance],
                    Phase.TRAILING in (pa, pb), int(iv[K.I7_TOUCHDOWNS]))
        for i, (side, phase) in enumerate(zip(SIDES, (pa, pb), strict=True)):
            log = st.legs[side]
            o = i * K.LOG_N
            _fill_log(log, lg, i)
            log.mode = phase
            log.foot = FOOT_ORDER[int(lg[o + K.LG_FOOT])]  # type: ignore[attr-defined]
            log.heel = bool(lg[o + K.LG_HEEL])  # type: ignore[attr-defined]
            log.toe = bool(lg[o + K.LG_TOE])  # type: ignore[attr-defined]
            log.ankle_torque = float(lg[o + K.LG_ANKLE])  # type: ignore[attr-defined]


def _fill_log(log: Any, lg: np.ndarray, leg: int) -> None:
    """The LegLog fields both robots share, from the kernel's log buffer."""
    o = leg * K.LOG_N
    log.contact = bool(lg[o + K.LG_CONTACT])
    log.length = float(lg[o + K.LG_LEN])
    log.angle = float(lg[o + K.LG_ANG])
    log.length_rate = float(lg[o + K.LG_LR])
    log.angle_rate = float(lg[o + K.LG_AR])
    log.length_target = float(lg[o + K.LG_TARGET])
    log.force_radial = float(lg[o + K.LG_FR])
    log.force_tangential = float(lg[o + K.LG_FT])
    log.force_x = float(lg[o + K.LG_FX])
    log.force_z = float(lg[o + K.LG_FZ])
    log.beta = float(lg[o + K.LG_BETA])

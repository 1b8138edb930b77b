"""Reference controller of the 7-link flat-foot biped (thesis chapter 4), as it walks in MuJoCo.

Two virtual springy legs hip -> ankle (:class:`~controllers.legs.VirtualLeg`) and a per-leg
finite state machine (:mod:`controllers.fsm`) fed by the heel and toe touch sensors. By phase:

``loading`` / ``stance`` / ``push_off``
    spring-damper axial force ``F_r = k (L0 - L) - k_d Ldot >= 0`` and force-direction control
    of the GRF (``beta = eta + beta_tilde``, ``beta_tilde = -c (phi - phi_d) - d phidot``,
    clipped to the feasible set). Ankle: damped (heel strike, foot flat) or push-off.
``trailing``
    double support (BTSLIP, SPEC §6): the old stance leg keeps its spring (axial force only)
    and its push-off after the other heel strikes, until its force reaches zero, its foot lifts
    or 0.25 s pass.
``lift_off`` / ``swing``
    VBLA touchdown angle (mu = 0.6), PD on the virtual leg angle, spring-damper on the leg
    length towards the thesis's cosine retraction profile ``L_d(psi_tilde)``; ankle held at
    ``q_a^sw``.

Ankle laws (interpretation of the printed ones, docs/thesis-notes-seven-link.md):
heel strike and foot flat ``u = -d_a qdot``; push-off ``u = k_a (q_p - q) - d_a qdot``; swing
``u = -k_a (q - q_sw) - d_a qdot``, with ``d_a = k_a / 10``.

Hip and knee torques come from the polar Jacobian transpose (``"jt"``) or constrained
operational-space control (``"osc"``, hip and knee only; the ankles keep their own laws); all
torques are clipped to the actuator ranges.

Loop order: ``mj_step1``, controller, ``mj_step2`` (the controller calls ``mj_subtreeVel``
itself). Contacts come from the touch sensors, i.e. from the last ``mj_step2``/``mj_forward``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, fields

import mujoco
import numpy as np

from .fsm import (
    PH_LOADING,
    PH_PUSH_OFF,
    PH_STANCE,
    PH_TRAILING,
    STANCE_PHASES,
    FSMParams,
    GaitFSM,
    Phase,
    ankle_ahead,
)
from .laws import (
    HALF_PI,
    ControllerState,
    LegLog,
    ankle_damped,
    ankle_push_off,
    ankle_swing,
    apply_polar_jt,
    clip,
    force_direction,
    optional,
    polar_to_world,
    preloaded_rest_length,
    seven_link_swing_length,
    spring_damper,
    spring_damper_tracking,
    stance_law,
    swing_angle_pd,
    vbla_touchdown_angle,
)
from .layout import kernel_layout, pack
from .legs import (
    VirtualLeg,
    actuator_of,
    hold_point_still,
    leg_ik,
    model_names,
    set_root_swing_rates,
)
from .mapping import OperationalSpaceMapping, check_mapping

__all__ = [
    "KERNEL_RULES",
    "P7",
    "InitialStateDistribution",
    "NOMINAL_START",
    "SevenLinkController",
    "SevenLinkLegLog",
    "SevenLinkParams",
    "SevenLinkState",
    "draw_initial_state",
    "set_initial_state",
]

ROBOT = "seven_link"
SIDES = ("left", "right")
_LEG_JOINTS = ("hip", "knee")  # driven by the virtual-leg forces; the ankle has its own laws


@dataclass(frozen=True)
class SevenLinkParams:
    """Controller parameters of the 7-link; defaults are the thesis's chapter-4 control table where
    it walks.

    Thesis values that were changed (why: ``docs/thesis-notes-seven-link.md``):

    * ``c_sw`` 100 Nm/rad, ``d_sw`` 20 Nm s/rad: the thesis uses ``c = 10`` and ``+psidot``
      (gain 1) for the swing leg, ~10 Nm/rad on a 9 kg leg: it cannot swing it in 0.4 s.
    * damping signs: the thesis's ``+k_d Ldot`` (stance) and ``+psidot`` (swing) are made to
      damp; the printed ankle laws are read as PDs towards ``q_a^p`` and ``q_a^sw``.

    Additions the thesis does not have: double support and the touchdown rules (``fsm``),
    ``stance_preload``, the contact threshold and the feasible-set margin.
    """

    k: float = 15000.0  # virtual leg stiffness, N/m (thesis)
    k_d: float = 150.0  # virtual leg damping, N s/m (thesis)
    rest_length: float = 0.55  # L0, hip -> ankle, m (thesis)
    c: float = 10.0  # FDC pitch gain (thesis)
    d: float = 1.0  # FDC pitch-rate gain, s (thesis)
    mu: float = 0.6  # VBLA (thesis)
    k_a: float = 15.0  # ankle gain, Nm/rad (thesis; printed unit N/m)
    ankle_damping: float = 1.5  # d_a = k_a / 10, Nm s/rad (thesis)
    max_retraction: float = 0.2  # Delta L_d as a fraction of L0 (thesis 0.2 L0)
    retraction_window: float = math.pi / 3  # Delta psi, rad (thesis)
    pitch_ref: float = -math.pi / 40  # psi_tilde_d = phi_d, desired trunk pitch, rad (thesis)
    swing_ankle: float = math.pi / 6  # q_a^sw, rad (thesis)
    push_off_ankle: float = -math.pi / 9  # q_a^p, rad (thesis)
    c_sw: float = 100.0  # swing angle gain, Nm/rad (thesis 10, the FDC's c)
    d_sw: float = 20.0  # swing angle damping, Nm s/rad (thesis 1)
    swing_length_damping: float = 150.0  # k / 100, N s/m (thesis)
    stance_preload: float | None = None  # None: rest length L0; else >= touchdown length + this, m
    friction: float | None = None  # estimated friction for the GRF cone (None: unilateral)
    beta_margin: float = 0.05  # keep beta this far inside the feasible set, rad
    touch_threshold: float = 1.0  # heel/toe touch force that counts as contact, N
    fsm: FSMParams = field(default_factory=FSMParams)

    def __post_init__(self) -> None:
        positive = ("k", "rest_length", "c_sw", "retraction_window")
        non_negative = ("k_d", "c", "d", "k_a", "ankle_damping", "d_sw", "swing_length_damping",
                        "beta_margin", "touch_threshold")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in non_negative:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        for name in ("pitch_ref", "swing_ankle", "push_off_ankle"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and abs(value) < HALF_PI):
                raise ValueError(f"{name} must be a number in (-pi/2, pi/2) rad, got {value!r}")
        if not 0.0 <= self.mu <= 1.0:
            raise ValueError(f"mu must be in [0, 1], got {self.mu!r}")
        if not 0.0 <= self.max_retraction < 0.8:
            raise ValueError(f"max_retraction must be in [0, 0.8), got {self.max_retraction!r}")
        if self.friction is not None and not self.friction > 0:
            raise ValueError(f"friction must be > 0 or None, got {self.friction!r}")
        if self.stance_preload is not None and not (
                isinstance(self.stance_preload, int | float)
                and math.isfinite(self.stance_preload)):
            raise ValueError(f"stance_preload must be a finite number or None, "
                             f"got {self.stance_preload!r}")
        if not isinstance(self.fsm, FSMParams):
            raise ValueError(f"fsm must be an FSMParams, got {type(self.fsm).__name__}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


# The parameters as one flat float array (controllers.layout), a slot per field then gravity
# and the FSM's control step: the compiled kernel reads p[P7.k], and the Python controller packs
# the same slots, so the rules below are one code for both implementations.
P7 = kernel_layout("P7", SevenLinkParams, extras=("gravity", "dt"), module=__name__)


def stance_rest(p: Sequence[float], touchdown_length: float) -> float:
    """Stance rest length of a new support phase: L0, or (``stance_preload``) at least the
    touchdown length plus the preload, so a foot landing on a crest keeps a springy leg."""
    if p[P7.has_stance_preload] != 0.0:
        return preloaded_rest_length(p[P7.rest_length], touchdown_length, p[P7.stance_preload])
    return p[P7.rest_length]


def step_commands(vx: float, vz: float, pitch: float, pitch_rate: float,
                  p: Sequence[float]) -> tuple[float, float]:
    """The once-per-step commands both legs use: the VBLA touchdown angle ``alpha_d`` (rad)
    from the CoM velocity, and the force-direction term ``beta_tilde`` (rad) from the trunk
    pitch and its rate; ``p``: the :data:`P7` parameter array."""
    alpha_d = vbla_touchdown_angle(vx, vz, p[P7.mu], p[P7.rest_length], p[P7.gravity])
    beta_tilde = force_direction(pitch - p[P7.pitch_ref], pitch_rate, p[P7.c], p[P7.d])
    return alpha_d, beta_tilde


def leg_command(phase: int, rest: float, length: float, length_rate: float, angle: float,
                angle_rate: float, end_x: float, end_z: float, com_x: float, com_z: float,
                alpha_d: float, beta_tilde: float, q_a: float, qd_a: float,
                p: Sequence[float]) -> tuple[float, float, float, float, float]:
    """One leg's laws in its FSM phase (code ``phase``, :data:`controllers.fsm.PH_SWING` ...;
    the table in this module's docstring): ``(length target m, radial force N, tangential force
    N, beta rad, ankle torque Nm)``. ``rest``: the stance rest length; ``alpha_d``: the VBLA
    touchdown angle; ``beta_tilde``: the force-direction term; ``q_a``, ``qd_a``: the ankle
    angle and rate; ``p``: the :data:`P7` parameter array. Which law runs in which phase is
    decided here only: the Python controller and the compiled kernel both call this."""
    k = p[P7.k]
    kd = p[P7.k_d]
    k_a = p[P7.k_a]
    d_a = p[P7.ankle_damping]
    beta = 0.0
    if phase == PH_LOADING or phase == PH_STANCE or phase == PH_PUSH_OFF:
        target = rest
        radial, tangential, beta = stance_law(
            k, kd, target, length, length_rate, angle, end_x, end_z, com_x, com_z, beta_tilde,
            optional(p[P7.has_friction], p[P7.friction]), p[P7.beta_margin])
        if phase == PH_PUSH_OFF:
            ankle = ankle_push_off(k_a, d_a, p[P7.push_off_ankle], q_a, qd_a)
        else:  # heel-strike and foot-flat damping
            ankle = ankle_damped(d_a, qd_a)
    elif phase == PH_TRAILING:
        target = rest
        radial = spring_damper(k, kd, target, length, length_rate, True)
        tangential = 0.0
        ankle = ankle_push_off(k_a, d_a, p[P7.push_off_ankle], q_a, qd_a)
    else:  # SWING, LIFT_OFF
        target, target_rate = seven_link_swing_length(
            angle, angle_rate, p[P7.pitch_ref], p[P7.rest_length], p[P7.max_retraction],
            p[P7.retraction_window])
        radial = spring_damper_tracking(k, p[P7.swing_length_damping], target, target_rate,
                                        length, length_rate)
        tau_alpha = swing_angle_pd(alpha_d, angle, angle_rate, p[P7.c_sw], p[P7.d_sw])
        tangential = tau_alpha / length
        ankle = ankle_swing(k_a, d_a, p[P7.swing_ankle], q_a, qd_a)
    return target, radial, tangential, beta, ankle


# The functions above that controllers.kernels compiles into its 7-link kernel.
KERNEL_RULES = (stance_rest, step_commands, leg_command)


@dataclass
class SevenLinkLegLog(LegLog):
    """:class:`~controllers.laws.LegLog` plus the 7-link's foot and ankle."""

    foot: str = "toe_off"  # debounced foot condition (controllers.fsm.FootCondition)
    heel: bool = False  # debounced heel contact
    toe: bool = False  # debounced toe contact
    ankle_torque: float = 0.0  # commanded ankle torque before clipping, Nm


@dataclass
class SevenLinkState(ControllerState):
    """:class:`~controllers.laws.ControllerState` plus the thesis's gait state S1-S4."""

    thesis_state: int = 0  # 1-4 (0: outside the thesis cycle)


class _Leg:
    """Per-leg wiring (ids resolved once) and per-support-phase memory."""

    __slots__ = ("side", "leg", "heel_adr", "toe_adr", "toe_site", "ankle_qpos", "ankle_dof",
                 "act_ids", "lo", "hi", "ankle_act", "ankle_lo", "ankle_hi", "rest", "log")

    def __init__(self, model: mujoco.MjModel, side: str) -> None:
        joints = [f"{side}_{j}" for j in _LEG_JOINTS]
        self.side = side
        self.leg = VirtualLeg(model, "hip", f"{side}_ankle", joints)
        self.heel_adr = int(model.sensor(f"{side}_heel_touch").adr[0])
        self.toe_adr = int(model.sensor(f"{side}_toe_touch").adr[0])
        self.toe_site = model.site(f"{side}_toe").id
        ankle = model.joint(f"{side}_ankle")
        self.ankle_qpos = int(ankle.qposadr[0])
        self.ankle_dof = int(ankle.dofadr[0])
        self.act_ids = [actuator_of(model, j) for j in joints]
        self.lo = [float(model.actuator_ctrlrange[a, 0]) for a in self.act_ids]
        self.hi = [float(model.actuator_ctrlrange[a, 1]) for a in self.act_ids]
        self.ankle_act = actuator_of(model, f"{side}_ankle")
        self.ankle_lo = float(model.actuator_ctrlrange[self.ankle_act, 0])
        self.ankle_hi = float(model.actuator_ctrlrange[self.ankle_act, 1])
        self.rest = 0.0  # stance rest length of this support phase
        self.log = SevenLinkLegLog()


class SevenLinkController:
    """The thesis's 7-link controller: ``ctrl = controller(model, data)``.

    ``mapping``: ``"jt"`` (polar Jacobian transpose) or ``"osc"`` (constrained OSC). The returned
    array (actuator order, clipped to ``ctrlrange``) is reused by the next call: copy it to keep
    it. Internals for logging are in :attr:`state` (:class:`SevenLinkState`); the FSM is
    :attr:`fsm`.
    """

    robot = ROBOT

    def __init__(self, model: mujoco.MjModel, params: SevenLinkParams | None = None,
                 mapping: str = "jt") -> None:
        if params is not None and not isinstance(params, SevenLinkParams):
            raise ValueError(
                f"params must be a SevenLinkParams or None, got {type(params).__name__}")
        if not isinstance(model, mujoco.MjModel):
            raise ValueError(f"model must be a mujoco.MjModel, got {type(model).__name__}")
        self.params = params if params is not None else SevenLinkParams()
        self.mapping = check_mapping(mapping)
        self.nu = model.nu
        self.trunk = model.body("trunk").id
        self.hip_site = model.site("hip").id
        self.pitch_qpos = int(model.joint("rooty").qposadr[0])
        self.pitch_dof = int(model.joint("rooty").dofadr[0])
        self.gravity = float(-model.opt.gravity[2])
        self.dt = float(model.opt.timestep)
        self.legs: tuple[_Leg, _Leg] = (_Leg(model, SIDES[0]), _Leg(model, SIDES[1]))
        self.fsm = GaitFSM(self.dt, self.params.fsm)
        # leg_command's parameters, as the kernel's P7 slots (a list: Python floats, fast items)
        self._p_slots = pack(P7, self.params, gravity=self.gravity,
                             dt=self.fsm.legs[0].dt).tolist()
        act_dofs = [d for leg in self.legs for d in leg.leg.joint_dofs]
        self.osc = OperationalSpaceMapping(model, act_dofs) if mapping == "osc" else None
        self._jac_c = np.zeros((3, model.nv))
        self.ctrl = np.zeros(model.nu)
        self._data: mujoco.MjData | None = None
        self.state = SevenLinkState(legs={leg.side: leg.log for leg in self.legs})
        self.reset()

    def reset(self) -> None:
        """Forget the gait state; the next call takes the lower foot as the stance foot."""
        self._started = False
        for leg in self.legs:
            leg.rest = self.params.rest_length
        st = self.state
        st.time = 0.0
        st.stance = None
        st.double_support = False
        st.steps = 0
        st.thesis_state = 0
        self.ctrl[:] = 0.0

    def _start(self) -> None:
        """First call: the lower ankle (larger hip-to-ankle height) is on the ground."""
        left, right = self.legs
        stance = 0 if left.leg.dz >= right.leg.dz else 1
        self.fsm.reset(stance)
        self._set_rest(self.legs[stance])
        self._started = True

    def _set_rest(self, leg: _Leg) -> None:
        leg.rest = stance_rest(self._p_slots, leg.leg.length)

    # --- per step ------------------------------------------------------------------------------
    _VIEWS = ("_data", "_qpos", "_qvel", "_sensors", "_site_xpos", "_subtree_com",
              "_subtree_linvel")

    def __getstate__(self) -> dict[str, object]:
        # Copies and pickles must not carry (copies of) the MjData the views point into: the
        # copy rebinds to whatever data it is called with.
        state = self.__dict__.copy()
        for name in self._VIEWS:
            state.pop(name, None)
        state["_data"] = None
        return state

    def _bind(self, data: mujoco.MjData) -> None:
        """Keep flat views of ``data``'s arrays: MjData attribute access builds a new array
        object each time (~0.5 us), and the buffers never move for the life of ``data``."""
        self._data = data
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._sensors = data.sensordata
        self._site_xpos = data.site_xpos.reshape(-1)
        self._subtree_com = data.subtree_com.reshape(-1)
        self._subtree_linvel = data.subtree_linvel.reshape(-1)

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        p = self.params
        if data is not self._data:
            self._bind(data)
        left, right = self.legs
        vl0 = left.leg
        vl1 = right.leg
        vl0.update(model, data)
        vl1.update(model, data)
        if not self._started:
            self._start()
        mujoco.mj_subtreeVel(model, data)
        trunk3 = 3 * self.trunk
        linvel = self._subtree_linvel
        vx = linvel.item(trunk3)
        vz = linvel.item(trunk3 + 2)
        com = self._subtree_com
        com_x = com.item(trunk3)
        com_z = com.item(trunk3 + 2)
        site_xpos = self._site_xpos
        hip_x = site_xpos.item(3 * self.hip_site)
        qpos = self._qpos
        qvel = self._qvel
        pitch = qpos.item(self.pitch_qpos)
        pitch_rate = qvel.item(self.pitch_dof)
        sensors = self._sensors
        thr = p.touch_threshold
        back = p.fsm.backward_steps
        # Double support ends when the trailing spring (its own rest length) is unloaded.
        f0 = spring_damper(p.k, p.k_d, left.rest, vl0.length, vl0.length_rate, False)
        f1 = spring_damper(p.k, p.k_d, right.rest, vl1.length, vl1.length_rate, False)
        fsm = self.fsm
        fsm.update(
            (sensors.item(left.heel_adr) > thr, sensors.item(right.heel_adr) > thr),
            (sensors.item(left.toe_adr) > thr, sensors.item(right.toe_adr) > thr),
            (ankle_ahead(vl0.end_x, hip_x, vx, back), ankle_ahead(vl1.end_x, hip_x, vx, back)),
            (com_x > site_xpos.item(3 * left.toe_site),
             com_x > site_xpos.item(3 * right.toe_site)),
            (f0, f1),
        )
        slots = self._p_slots
        alpha_d, beta_tilde = step_commands(vx, vz, pitch, pitch_rate, slots)
        for leg, lfsm in zip(self.legs, fsm.legs, strict=True):
            vl = leg.leg
            log = leg.log
            phase = lfsm.phase
            if lfsm.struck:
                self._set_rest(leg)
            target, radial, tangential, beta, ankle = leg_command(
                lfsm.phase_code, leg.rest, vl.length, vl.length_rate, vl.angle, vl.angle_rate,
                vl.end_x, vl.end_z, com_x, com_z, alpha_d, beta_tilde,
                qpos.item(leg.ankle_qpos), qvel.item(leg.ankle_dof), slots)
            fx, fz = polar_to_world(vl.angle, radial, tangential)
            log.mode = phase  # a StrEnum: equal to its name string, no .value lookup
            log.foot = lfsm.foot
            log.heel = lfsm.heel.value
            log.toe = lfsm.toe.value
            log.contact = log.heel or log.toe
            log.record(vl, target, radial, tangential, fx, fz, beta)
            log.ankle_torque = ankle

        ctrl = self.ctrl
        if self.osc is None:
            apply_polar_jt(self.legs, ctrl)
        else:
            self._osc(model, data)
        for leg in self.legs:
            ctrl[leg.ankle_act] = clip(leg.log.ankle_torque, leg.ankle_lo, leg.ankle_hi)

        st = self.state
        stance = fsm.stance_leg
        st.time = data.time
        st.stance = None if stance is None else SIDES[stance]
        st.double_support = Phase.TRAILING in fsm.phases
        st.steps = fsm.touchdowns
        st.thesis_state = fsm.thesis_state
        st.touchdown_angle = alpha_d
        st.pitch = pitch
        st.pitch_rate = pitch_rate
        st.com_vx = vx
        st.com_vz = vz
        return ctrl

    def _osc(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Hip and knee torques by constrained OSC; supporting ankles are the constraints."""
        assert self.osc is not None
        jac = np.vstack([leg.leg.cartesian_jacobian() for leg in self.legs])
        force = np.array([f for leg in self.legs for f in (leg.log.force_x, leg.log.force_z)])
        rows = []
        for leg, lfsm in zip(self.legs, self.fsm.legs, strict=True):
            if lfsm.phase in STANCE_PHASES or lfsm.phase is Phase.TRAILING:
                mujoco.mj_jacSite(model, data, self._jac_c, None, leg.leg.end_site)
                rows.append(self._jac_c[[0, 2]].copy())
        constraint = np.vstack(rows) if rows else None
        taus = self.osc.actuator_torques(model, data, jac, force, constraint).tolist()
        i = 0
        for leg in self.legs:
            for a, lo, hi in zip(leg.act_ids, leg.lo, leg.hi, strict=True):
                self.ctrl[a] = min(max(taus[i], lo), hi)
                i += 1


# --- initial state -------------------------------------------------------------------------------
@dataclass(frozen=True)
class InitialStateDistribution:
    """Where :func:`set_initial_state` draws a start, mid-stride on a nominal gait.

    Single support, stance foot flat on the ground: stance virtual leg (hip -> ankle) at
    ``psi_stance`` from the vertical (+: ankle ahead of the hip) with length ``length_stance``;
    swing leg behind (``psi_swing``, retracted to ``length_swing``), its ankle at ``q_a^sw``;
    trunk pitch about the thesis's -pi/40; forward speed about the thesis's 0.75 m/s. All
    uniform in the given ranges, plus Gaussian noise of the given std on the vertical speed,
    the pitch rate and the swing joints' rates. The stance joints' rates follow from holding
    the stance foot still (flat). ``rng=None`` takes each range's midpoint and no noise.
    """

    speed: tuple[float, float] = (0.55, 0.95)  # m/s
    psi_stance: tuple[float, float] = (-0.08, 0.08)  # rad
    length_stance: tuple[float, float] = (0.52, 0.535)  # m
    psi_swing: tuple[float, float] = (-0.35, -0.2)  # rad
    length_swing: tuple[float, float] = (0.46, 0.5)  # m
    pitch: tuple[float, float] = (-math.pi / 40 - 0.05, -math.pi / 40 + 0.05)  # rad
    vz_std: float = 0.03  # m/s
    pitch_rate_std: float = 0.2  # rad/s
    swing_rate_mean: float = 2.0  # swing hip rate, rad/s (swinging forward)
    swing_rate_std: float = 0.3  # rad/s, on the swing hip and knee

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, tuple):
                if len(value) != 2 or not value[0] <= value[1]:
                    raise ValueError(f"{f.name} must be a (low, high) pair, got {value!r}")
            elif not (math.isfinite(value) and (value >= 0 or f.name == "swing_rate_mean")):
                raise ValueError(f"{f.name} must be a finite number >= 0, got {value!r}")


NOMINAL_START = InitialStateDistribution()


def draw_initial_state(rng: np.random.Generator | None, *, stance: str | None = None,
                       distribution: InitialStateDistribution = NOMINAL_START
                       ) -> tuple[str, tuple[float, ...]]:
    """The random part of :func:`set_initial_state`: the stance side (drawn with ``rng`` when
    ``stance`` is None, left when ``rng`` is None too) and (speed, psi_st, L_st, psi_sw, L_sw,
    pitch, vz, pitch rate, swing hip rate, swing knee rate), drawn from ``distribution`` in that
    order (``rng=None``: each range's midpoint and no noise)."""
    if rng is not None and not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy Generator or None, got {type(rng).__name__}")
    if stance is None:
        stance = SIDES[int(rng.integers(2))] if rng is not None else SIDES[0]
    if stance not in SIDES:
        raise ValueError(f"unknown stance side {stance!r}; valid choices: {list(SIDES)}")
    dist = distribution

    def uniform(bounds: tuple[float, float]) -> float:
        if rng is None:
            return 0.5 * (bounds[0] + bounds[1])
        return float(rng.uniform(bounds[0], bounds[1]))

    def normal(mean: float, std: float) -> float:
        return mean if rng is None else float(rng.normal(mean, std))

    return stance, (
        uniform(dist.speed), uniform(dist.psi_stance), uniform(dist.length_stance),
        uniform(dist.psi_swing), uniform(dist.length_swing), uniform(dist.pitch),
        normal(0.0, dist.vz_std), normal(0.0, dist.pitch_rate_std),
        normal(dist.swing_rate_mean, dist.swing_rate_std), normal(0.0, dist.swing_rate_std))


def set_initial_state(model: mujoco.MjModel, data: mujoco.MjData,
                      rng: np.random.Generator | None, *, ground_height: float = 0.0,
                      stance: str | None = None,
                      distribution: InitialStateDistribution = NOMINAL_START,
                      swing_ankle: float = math.pi / 6) -> str:
    """Put the 7-link mid-stride on a nominal gait drawn from ``distribution`` with ``rng``.

    The hip is at x = 0; the stance foot's heel and toe rest on ground at ``ground_height``
    (the flat start of every terrain). ``stance`` picks the stance side (None: drawn with
    ``rng``, left when ``rng`` is None). Runs ``mj_forward`` and returns the stance side.
    """
    stance, (speed, psi_st, l_st, psi_sw, l_sw, pitch, vz, pitch_rate, swing_hip_rate,
             swing_knee_rate) = draw_initial_state(rng, stance=stance,
                                                   distribution=distribution)
    swing = SIDES[1 - SIDES.index(stance)]

    mujoco.mj_resetData(model, data)
    names = model_names(model)
    qadr = names.qpos
    link = float(np.linalg.norm(model.body_pos[names.body[f"{stance}_shin"]]))  # femur = shin
    qpos = data.qpos
    qpos[qadr["rootx"]] = 0.0
    qpos[qadr["rooty"]] = pitch
    for side, psi, length in ((stance, psi_st, l_st), (swing, psi_sw, l_sw)):
        hip, knee = leg_ik(psi, length, link, pitch)
        qpos[qadr[f"{side}_hip"]] = hip
        qpos[qadr[f"{side}_knee"]] = knee
    # Stance foot flat (foot angle pitch + hip + knee + ankle = 0); swing ankle at q_a^sw.
    qpos[qadr[f"{stance}_ankle"]] = -(pitch + qpos[qadr[f"{stance}_hip"]]
                                      + qpos[qadr[f"{stance}_knee"]])
    qpos[qadr[f"{swing}_ankle"]] = swing_ankle
    mujoco.mj_kinematics(model, data)
    # Lower the robot until the stance heel and toe spheres touch the ground.
    heel, toe = names.geom[f"{stance}_heel"], names.geom[f"{stance}_toe"]
    radius = float(model.geom_size[heel, 0])
    lowest = min(float(data.geom_xpos[heel, 2]), float(data.geom_xpos[toe, 2]))
    qpos[qadr["rootz"]] += ground_height + radius - lowest
    set_root_swing_rates(model, data, swing, speed, vz, pitch_rate, swing_hip_rate,
                         swing_knee_rate)
    mujoco.mj_forward(model, data)
    # Stance joint rates that keep the stance ankle still: J_leg qdot_leg = -J_rest qdot_rest,
    # and an ankle rate that keeps the foot flat.
    leg_dofs = [names.dof[f"{stance}_{j}"] for j in _LEG_JOINTS]
    hold_point_still(model, data, f"{stance}_ankle", leg_dofs)
    qvel = data.qvel
    qvel[names.dof[f"{stance}_ankle"]] = -(pitch_rate + qvel[leg_dofs[0]] + qvel[leg_dofs[1]])
    mujoco.mj_forward(model, data)
    return stance

"""Reference controller of the 5-link point-foot biped (thesis chapter 3), as it walks in MuJoCo.

Two virtual springy legs hip -> foot (:class:`~controllers.legs.VirtualLeg`). Each leg is in
one of three modes:

``stance``   the leading support leg: spring-damper axial force ``F_r >= 0`` and force-direction
             control of the GRF (``beta = eta + beta_tilde``, clipped to the feasible set);
``trailing`` double support (BTSLIP): the old stance leg keeps its spring (axial force only)
             after the other foot lands, until its force reaches zero, its foot lifts or
             ``max_trailing_time`` passes (SPEC §5: an instant switch throws away the ~3 J still
             stored in the leg and stalls the gait);
``swing``    VBLA touchdown angle, PD on the virtual leg angle, spring-damper on the leg length
             towards the retraction profile ``L_d``.

A touchdown is a swing foot that has been in (debounced) contact while ahead of the hip after
``min_swing_time``. Forces become joint torques by the polar Jacobian transpose (``"jt"``) or by
constrained operational-space control (``"osc"``), clipped to the actuator ranges.

Loop order: ``mj_step1``, controller, ``mj_step2`` (the controller sees the current state; it
calls ``mj_subtreeVel`` itself). Foot contact is read from the foot touch sensors, i.e. from the
last completed ``mj_step2`` (or ``mj_forward``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import mujoco
import numpy as np

from .fsm import (
    FIVE_LINK_MODES,
    MODE_STANCE,
    MODE_TRAILING,
    debounce,
    five_link_touchdown,
    five_link_trailing_ends,
)
from .laws import (
    HALF_PI,
    ControllerState,
    LegLog,
    apply_polar_jt,
    five_link_stance_rest,
    five_link_swing_length,
    force_direction,
    optional,
    polar_to_world,
    ramped_rest_length,
    spring_damper,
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

__all__ = ["KERNEL_RULES", "P5", "FiveLinkController", "FiveLinkParams", "draw_initial_state",
           "set_initial_state"]

ROBOT = "five_link"
SIDES = ("left", "right")
_LEG_JOINTS = ("hip", "knee")


@dataclass(frozen=True)
class FiveLinkParams:
    """Controller parameters of the 5-link; defaults are the thesis's Table 3.2 where it walks.

    Thesis values that were changed (why: ``docs/thesis-notes.md``):

    * ``c_sw`` 60 Nm/rad and ``d_sw`` 6 Nm s/rad: thesis ``c_sw = 10`` with damping 1
      (underdamped, 5-12 degrees of touchdown overshoot).
    * ``pitch_ref`` -0.09 rad: the thesis states no pitch reference for the 5-link, but its
      trunk band [-0.095, -0.085] rad is what this lean reproduces; with 0 it does not walk.
    * ``mu`` 0.6 (thesis 0.5): with 0.5 the gait speeds up over bumps (to 1.3 m/s on the
      3 cm patch) and trips; 0.6 walks slower (0.55 m/s on flat) with a double-peaked GRF.
    * ``friction`` 0.5: the thesis's optional friction-cone region B is on (the unilateral
      set alone lets a short stance leg ask for |F_t/F_r| = 1 and slip).
    * damping signs: the thesis's ``+k_d Ldot`` and ``+thetadot`` are made to damp.

    Additions the thesis does not have: double support (``max_trailing_time``), the swing-rule
    gap fix (``extend_lead``), the stance rest length engaged relative to the touchdown length
    (``preload_max``, ``preload_min``, ``rest_ramp_time``), the scuff reflex and touchdowns of
    an extended leg only (``scuff_fraction``, ``touchdown_extended_only``), swing clearance
    above the stance foot (``swing_clearance``), contact debouncing and the feasible-set margin.
    """

    k: float = 7500.0  # virtual leg stiffness, N/m (thesis)
    k_d: float = 100.0  # virtual leg damping, N s/m (thesis)
    rest_length: float = 0.37  # L0, m (thesis)
    c: float = 10.0  # FDC pitch gain (thesis)
    d: float = 1.0  # FDC pitch-rate gain, s (thesis)
    c_sw: float = 60.0  # swing angle gain, Nm/rad (thesis 10)
    d_sw: float = 6.0  # swing angle damping, Nm s/rad (thesis 1, sign as a damper)
    mu: float = 0.6  # VBLA (thesis 0.5)
    pitch_ref: float = -0.09  # trunk pitch target, rad (not in the thesis for the 5-link)
    retracted_fraction: float = 0.8  # L_d = 0.8 L0 while retracted (thesis)
    scuff_fraction: float = 0.6  # L_d while the swing foot touches the ground retracted
    touchdown_extended_only: bool = True  # a retracted swing foot's contact is a scuff
    swing_clearance: float = 0.07  # retracted foot >= this above the stance foot, m (0: off)
    extend_angle: float = math.pi / 18  # extend once psi_sw > pi/18 (thesis) ...
    extend_lead: float = 0.1  # ... or once within this of the VBLA target, rad (gap fix)
    preload_max: float = 0.03  # stance rest length <= touchdown length + this, m
    preload_min: float = 0.005  # stance rest length >= touchdown length + this, m
    rest_ramp_time: float = 0.8  # a shortened rest length returns to L0 over this, s
    friction: float | None = 0.5  # estimated friction for the GRF cone (None: unilateral only)
    beta_margin: float = 0.05  # keep beta this far inside the feasible set, rad
    touch_threshold: float = 2.0  # foot touch force that counts as contact, N
    debounce_steps: int = 3  # a contact change must persist this many control steps
    min_swing_time: float = 0.1  # no touchdown in the first part of a swing, s
    max_trailing_time: float = 0.25  # longest double support, s

    def __post_init__(self) -> None:
        positive = ("k", "rest_length", "c_sw", "min_swing_time", "max_trailing_time")
        if not (math.isfinite(self.swing_clearance) and self.swing_clearance >= 0):
            raise ValueError(f"swing_clearance must be >= 0, got {self.swing_clearance!r}")
        non_negative = ("k_d", "c", "d", "d_sw", "extend_lead", "preload_max", "preload_min",
                        "rest_ramp_time", "beta_margin", "touch_threshold")
        for name in positive:
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        for name in non_negative:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not 0.0 <= self.mu <= 1.0:
            raise ValueError(f"mu must be in [0, 1], got {self.mu!r}")
        if not 0.0 < self.scuff_fraction <= 1.0:
            raise ValueError(f"scuff_fraction must be in (0, 1], got {self.scuff_fraction!r}")
        if not 0.0 < self.retracted_fraction <= 1.0:
            raise ValueError(
                f"retracted_fraction must be in (0, 1], got {self.retracted_fraction!r}")
        if self.friction is not None and not self.friction > 0:
            raise ValueError(f"friction must be > 0 or None, got {self.friction!r}")
        if self.debounce_steps < 1:
            raise ValueError(f"debounce_steps must be >= 1, got {self.debounce_steps!r}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


# The parameters as one flat float array (controllers.layout), a slot per field then gravity:
# the compiled kernel reads p[P5.k], and the Python controller packs the same slots, so the
# rules below are one code for both implementations.
P5 = kernel_layout("P5", FiveLinkParams, extras=("gravity",), module=__name__)
_MODE_CODE = {mode: code for code, mode in enumerate(FIVE_LINK_MODES)}


def stance_rest(p: Sequence[float], touchdown_length: float) -> float:
    """Rest length of a new support phase (:func:`~controllers.laws.five_link_stance_rest`)."""
    return five_link_stance_rest(p[P5.rest_length], touchdown_length, p[P5.preload_max],
                                 p[P5.preload_min])


def rest_now(p: Sequence[float], rest: float, since_touchdown: float) -> float:
    """The support leg's rest length ``since_touchdown`` s into its support phase
    (:func:`~controllers.laws.ramped_rest_length`)."""
    return ramped_rest_length(rest, p[P5.rest_length], p[P5.rest_ramp_time], since_touchdown)


def step_commands(vx: float, vz: float, pitch: float, pitch_rate: float,
                  p: Sequence[float]) -> tuple[float, float]:
    """The once-per-step commands both legs use: the VBLA touchdown angle ``alpha_d`` (rad)
    from the CoM velocity, and the force-direction term ``beta_tilde`` (rad) from the trunk
    pitch and its rate; ``p``: the :data:`P5` parameter array."""
    alpha_d = vbla_touchdown_angle(vx, vz, p[P5.mu], p[P5.rest_length], p[P5.gravity])
    beta_tilde = force_direction(pitch - p[P5.pitch_ref], pitch_rate, p[P5.c], p[P5.d])
    return alpha_d, beta_tilde


def leg_command(mode: int, rest: float, since_touchdown: float, length: float,
                length_rate: float, angle: float, angle_rate: float, end_x: float, end_z: float,
                com_x: float, com_z: float, alpha_d: float, beta_tilde: float, contact: bool,
                extended: bool, scuffed: bool, support_dz: float,
                p: Sequence[float]) -> tuple[float, float, float, float, bool, bool]:
    """One leg's laws in its mode (code ``mode``: :data:`controllers.fsm.MODE_STANCE` ...; the
    table in this module's docstring): ``(length target m, radial force N, tangential force N,
    beta rad, extended, scuffed)``, the last two the swing leg's retraction state (unchanged
    outside swing). ``rest``, ``since_touchdown``: the support phase's rest length and age;
    ``alpha_d``, ``beta_tilde``: :func:`step_commands`; ``support_dz``: the hip's height above
    the support foot; ``p``: the :data:`P5` parameter array. Which law runs in which mode is
    decided here only: the Python controller and the compiled kernel both call this."""
    k = p[P5.k]
    kd = p[P5.k_d]
    beta = 0.0
    if mode == MODE_STANCE:
        target = rest_now(p, rest, since_touchdown)
        radial, tangential, beta = stance_law(
            k, kd, target, length, length_rate, angle, end_x, end_z, com_x, com_z, beta_tilde,
            optional(p[P5.has_friction], p[P5.friction]), p[P5.beta_margin])
    elif mode == MODE_TRAILING:
        target = rest_now(p, rest, since_touchdown)
        radial = spring_damper(k, kd, target, length, length_rate, True)
        tangential = 0.0
    else:
        target, extended, scuffed = five_link_swing_length(
            angle - HALF_PI, alpha_d, contact, extended, scuffed, support_dz, p[P5.rest_length],
            p[P5.retracted_fraction], p[P5.scuff_fraction], p[P5.extend_angle],
            p[P5.extend_lead], p[P5.touchdown_extended_only] != 0.0, p[P5.swing_clearance])
        radial = spring_damper(k, kd, target, length, length_rate, False)
        tau_alpha = swing_angle_pd(alpha_d, angle, angle_rate, p[P5.c_sw], p[P5.d_sw])
        tangential = tau_alpha / length
    return target, radial, tangential, beta, extended, scuffed


# The functions above that controllers.kernels compiles into its 5-link kernel.
KERNEL_RULES = (stance_rest, rest_now, step_commands, leg_command)


class _Leg:
    """Per-leg controller state (FSM mode, debounce counters, timers)."""

    __slots__ = ("side", "leg", "touch_adr", "mode", "contact", "count", "since",
                 "extended", "scuffed", "rest", "td_time", "log", "act_ids", "lo", "hi")

    def __init__(self, side: str, leg: VirtualLeg, touch_adr: int, act_ids: list[int],
                 lo: list[float], hi: list[float]) -> None:
        self.side = side
        self.leg = leg
        self.touch_adr = touch_adr
        self.act_ids = act_ids
        self.lo = lo
        self.hi = hi
        self.mode = "swing"
        self.contact = False
        self.count = 0
        self.since = 0.0  # time the current mode began
        self.extended = False  # swing: past the retraction window
        self.scuffed = False  # swing: the foot caught the ground before it was placed
        self.rest = 0.0  # stance rest length at the start of this support phase
        self.td_time = 0.0  # time this support phase began
        self.log = LegLog()


class FiveLinkController:
    """The thesis's 5-link controller: ``ctrl = controller(model, data)``.

    ``mapping``: ``"jt"`` (polar Jacobian transpose) or ``"osc"`` (constrained OSC).
    Internals for logging are in :attr:`state` (:class:`~controllers.laws.ControllerState`).
    """

    robot = ROBOT

    def __init__(self, model: mujoco.MjModel, params: FiveLinkParams | None = None,
                 mapping: str = "jt") -> None:
        if params is not None and not isinstance(params, FiveLinkParams):
            raise ValueError(
                f"params must be a FiveLinkParams or None, got {type(params).__name__}")
        self.params = params if params is not None else FiveLinkParams()
        self.mapping = check_mapping(mapping)
        self.nu = model.nu
        self.trunk = model.body("trunk").id
        self.pitch_qpos = int(model.joint("rooty").qposadr[0])
        self.pitch_dof = int(model.joint("rooty").dofadr[0])
        self.gravity = float(-model.opt.gravity[2])
        self.dt = float(model.opt.timestep)
        legs = []
        for side in SIDES:
            joints = [f"{side}_{j}" for j in _LEG_JOINTS]
            leg = VirtualLeg(model, "hip", f"{side}_foot", joints)
            act_ids = [actuator_of(model, j) for j in joints]
            lo = [float(model.actuator_ctrlrange[a, 0]) for a in act_ids]
            hi = [float(model.actuator_ctrlrange[a, 1]) for a in act_ids]
            touch = model.sensor(f"{side}_foot_touch")
            legs.append(_Leg(side, leg, int(touch.adr[0]), act_ids, lo, hi))
        self.legs: tuple[_Leg, _Leg] = (legs[0], legs[1])
        act_dofs = [d for leg in self.legs for d in leg.leg.joint_dofs]
        self.osc = OperationalSpaceMapping(model, act_dofs) if mapping == "osc" else None
        self._act_order = [a for leg in self.legs for a in leg.act_ids]
        self._jac_c = np.zeros((3, model.nv))
        self.ctrl = np.zeros(model.nu)
        self.state = ControllerState(legs={leg.side: leg.log for leg in self.legs})
        # leg_command's parameters, as the kernel's P5 slots (a list: Python floats, fast items)
        self._p_slots = pack(P5, self.params, gravity=self.gravity).tolist()
        self.reset()

    def reset(self) -> None:
        """Forget the gait state; the next call picks the stance leg from the feet's heights."""
        self._started = False
        for leg in self.legs:
            leg.mode = "swing"
            leg.contact = False
            leg.count = 0
            leg.since = 0.0
            leg.extended = False
            leg.scuffed = False
            leg.td_time = 0.0
            leg.rest = self.params.rest_length
        st = self.state
        st.time = 0.0
        st.stance = None
        st.double_support = False
        st.steps = 0
        self.ctrl[:] = 0.0

    # --- per step ------------------------------------------------------------------------------
    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        p = self.params
        t = float(data.time)
        for leg in self.legs:
            leg.leg.update(model, data)
            self._debounce(leg, float(data.sensordata[leg.touch_adr]) > p.touch_threshold)
        if not self._started:
            self._start(t)
        mujoco.mj_subtreeVel(model, data)
        vel = data.subtree_linvel[self.trunk].tolist()
        com = data.subtree_com[self.trunk].tolist()
        vx, vz = vel[0], vel[2]
        pitch = float(data.qpos[self.pitch_qpos])
        pitch_rate = float(data.qvel[self.pitch_dof])
        alpha_d, beta_tilde = step_commands(vx, vz, pitch, pitch_rate, self._p_slots)
        self._transitions(t)
        # hip height above the support foot: the swing foot's clearance reference
        support_dz = max((leg.leg.dz for leg in self.legs if leg.mode != "swing"), default=0.0)

        slots = self._p_slots
        for leg in self.legs:
            vl = leg.leg
            log = leg.log
            target, radial, tangential, beta, leg.extended, leg.scuffed = leg_command(
                _MODE_CODE[leg.mode], leg.rest, t - leg.td_time, vl.length, vl.length_rate,
                vl.angle, vl.angle_rate, vl.end_x, vl.end_z, com[0], com[2], alpha_d, beta_tilde,
                leg.contact, leg.extended, leg.scuffed, support_dz, slots)
            fx, fz = polar_to_world(vl.angle, radial, tangential)
            log.mode = leg.mode
            log.contact = leg.contact
            log.record(vl, target, radial, tangential, fx, fz, beta)

        ctrl = self.ctrl
        if self.osc is None:
            apply_polar_jt(self.legs, ctrl)
        else:
            self._osc(model, data)

        st = self.state
        st.time = t
        st.touchdown_angle = alpha_d
        st.pitch = pitch
        st.pitch_rate = pitch_rate
        st.com_vx = vx
        st.com_vz = vz
        return ctrl

    def _osc(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        assert self.osc is not None
        jac = np.vstack([leg.leg.cartesian_jacobian() for leg in self.legs])
        force = np.array([f for leg in self.legs for f in (leg.log.force_x, leg.log.force_z)])
        rows = []
        for leg in self.legs:
            if leg.mode != "swing":
                mujoco.mj_jacSite(model, data, self._jac_c, None, leg.leg.end_site)
                rows.append(self._jac_c[[0, 2]].copy())
        constraint = np.vstack(rows) if rows else None
        taus = self.osc.actuator_torques(model, data, jac, force, constraint)
        lo = [v for leg in self.legs for v in leg.lo]
        hi = [v for leg in self.legs for v in leg.hi]
        for a, tau, lo_a, hi_a in zip(self._act_order, taus.tolist(), lo, hi, strict=True):
            self.ctrl[a] = min(max(tau, lo_a), hi_a)

    def _debounce(self, leg: _Leg, raw: bool) -> None:
        steps = self.params.debounce_steps
        leg.contact, leg.count = debounce(leg.contact, leg.count, raw, steps, steps)

    def _start(self, t: float) -> None:
        """First call: the lower foot (larger hip-to-foot height) is the stance foot."""
        left, right = self.legs
        stance, swing = (left, right) if left.leg.dz >= right.leg.dz else (right, left)
        stance.mode = "stance"
        stance.contact = True
        stance.rest = self._stance_rest(stance.leg.length)
        stance.td_time = t
        stance.since = t
        swing.mode = "swing"
        swing.since = t
        swing.extended = False
        swing.scuffed = False
        self.state.stance = stance.side
        self._started = True

    def _transitions(self, t: float) -> None:
        p = self.params
        st = self.state
        for leg in self.legs:
            if leg.mode == "trailing":
                force = spring_damper(p.k, p.k_d, self._rest_now(leg, t), leg.leg.length,
                                      leg.leg.length_rate, False)
                if five_link_trailing_ends(force, leg.contact, t - leg.since,
                                           p.max_trailing_time):
                    self._begin_swing(leg, t)
        for leg in self.legs:
            if five_link_touchdown(leg.mode == "swing", leg.contact, t - leg.since,
                                   p.min_swing_time, leg.leg.angle > HALF_PI, leg.extended,
                                   p.touchdown_extended_only):
                other = self.legs[1] if leg is self.legs[0] else self.legs[0]
                if other.mode == "stance":
                    if other.contact:
                        other.mode = "trailing"
                        other.since = t
                    else:
                        self._begin_swing(other, t)
                leg.mode = "stance"
                leg.since = t
                leg.rest = self._stance_rest(leg.leg.length)
                leg.td_time = t
                st.stance = leg.side
                st.steps += 1
        st.double_support = any(leg.mode == "trailing" for leg in self.legs)

    def _stance_rest(self, touchdown_length: float) -> float:
        return stance_rest(self._p_slots, touchdown_length)

    def _rest_now(self, leg: _Leg, t: float) -> float:
        return rest_now(self._p_slots, leg.rest, t - leg.td_time)

    def _begin_swing(self, leg: _Leg, t: float) -> None:
        leg.mode = "swing"
        leg.since = t
        leg.extended = False
        leg.scuffed = False


# --- initial state -------------------------------------------------------------------------------
@dataclass(frozen=True)
class InitialStateDistribution:
    """Where :func:`set_initial_state` draws a start, mid-stride on a nominal gait.

    Single support with the stance foot on the ground: stance leg angle from the vertical
    ``psi_st`` (+: foot ahead) and length ``L_st``; swing leg retracted (``L_sw``) at
    ``psi_sw``; trunk pitch about the controller's lean; forward speed; all uniform in the
    given ranges, plus Gaussian noise of the given std on vertical speed, pitch rate and the
    swing joints' rates. The stance joints' rates follow from holding the stance foot still.
    """

    speed: tuple[float, float] = (0.5, 0.9)  # m/s
    psi_stance: tuple[float, float] = (-0.08, 0.08)  # rad
    length_stance: tuple[float, float] = (0.345, 0.365)  # m
    psi_swing: tuple[float, float] = (-0.3, 0.0)  # rad
    length_swing: tuple[float, float] = (0.28, 0.31)  # m
    pitch: tuple[float, float] = (-0.14, -0.04)  # rad
    vz_std: float = 0.05  # m/s
    pitch_rate_std: float = 0.2  # rad/s
    swing_rate_mean: float = 2.0  # swing hip rate, rad/s (swinging forward)
    swing_rate_std: float = 0.5  # rad/s, on the swing hip and knee


NOMINAL_START = InitialStateDistribution()


def draw_initial_state(rng: np.random.Generator, *, stance: str | None = None,
                       distribution: InitialStateDistribution = NOMINAL_START
                       ) -> tuple[str, tuple[float, ...]]:
    """The random part of :func:`set_initial_state`: the stance side (drawn when ``stance`` is
    None) and (speed, psi_st, L_st, psi_sw, L_sw, pitch, vz, pitch rate, swing hip rate, swing
    knee rate), drawn from ``distribution`` with ``rng`` in that order."""
    if stance is None:
        stance = SIDES[int(rng.integers(2))]
    if stance not in SIDES:
        raise ValueError(f"unknown stance side {stance!r}; valid choices: {list(SIDES)}")
    dist = distribution

    def uniform(bounds: tuple[float, float]) -> float:
        return float(rng.uniform(bounds[0], bounds[1]))

    return stance, (
        uniform(dist.speed), uniform(dist.psi_stance), uniform(dist.length_stance),
        uniform(dist.psi_swing), uniform(dist.length_swing), uniform(dist.pitch),
        float(rng.normal(0.0, dist.vz_std)), float(rng.normal(0.0, dist.pitch_rate_std)),
        float(rng.normal(dist.swing_rate_mean, dist.swing_rate_std)),
        float(rng.normal(0.0, dist.swing_rate_std)))


def set_initial_state(model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator,
                      *, ground_height: float = 0.0, stance: str | None = None,
                      distribution: InitialStateDistribution = NOMINAL_START) -> str:
    """Put the 5-link mid-stride on a nominal gait, drawn from ``distribution`` with ``rng``.

    The hip is at x = 0; the stance foot rests on ground at ``ground_height`` (the flat start
    of every terrain). ``stance`` picks the stance side (None: drawn). Runs ``mj_forward`` and
    returns the stance side. (The batched env's compiled reset, ``bipedenv.batchstep``, places
    the same start from :func:`draw_initial_state`'s values; tests hold the two equal.)
    """
    stance, (speed, psi_st, l_st, psi_sw, l_sw, pitch, vz, pitch_rate, swing_hip_rate,
             swing_knee_rate) = draw_initial_state(rng, stance=stance,
                                                   distribution=distribution)
    swing = SIDES[1 - SIDES.index(stance)]

    mujoco.mj_resetData(model, data)
    names = model_names(model)
    adr = names.qpos
    femur = float(np.linalg.norm(model.body_pos[names.body[f"{stance}_shin"]]))
    radius = float(model.geom_size[names.geom[f"{stance}_foot"], 0])
    qpos = data.qpos
    # The root slide joints are offsets from the trunk body's position in the MJCF.
    body = model.body_pos[names.body["trunk"]]
    qpos[adr["rootx"]] = -float(body[0])
    hip_z = ground_height + radius + l_st * math.cos(psi_st)
    qpos[adr["rootz"]] = hip_z - float(body[2])
    qpos[adr["rooty"]] = pitch
    for side, psi, length in ((stance, psi_st, l_st), (swing, psi_sw, l_sw)):
        hip, knee = leg_ik(psi, length, femur, pitch)
        qpos[adr[f"{side}_hip"]] = hip
        qpos[adr[f"{side}_knee"]] = knee
    set_root_swing_rates(model, data, swing, speed, vz, pitch_rate, swing_hip_rate,
                         swing_knee_rate)
    mujoco.mj_forward(model, data)
    # Stance joint rates that keep the stance foot still: J_leg qdot_leg = -J_rest qdot_rest.
    leg_dofs = [names.dof[f"{stance}_{j}"] for j in _LEG_JOINTS]
    hold_point_still(model, data, f"{stance}_foot", leg_dofs)
    mujoco.mj_forward(model, data)
    return stance

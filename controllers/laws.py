"""Pure scalar control laws shared by the 5-link and 7-link reference controllers.

Everything here works on plain Python floats and :mod:`math` (no numpy, no MuJoCo): the laws run
once per physics step and numpy on 2-vectors costs ~10x a MuJoCo step (SPEC §5).

Each law is written once, here. The Python controllers (:mod:`controllers.five_link`,
:mod:`controllers.seven_link`) call these functions; :mod:`controllers.kernels` compiles the
same functions with numba (``register_jitable``) into its step kernels, so both implementations
run the same expressions in the same order. That is why the laws use only what numba compiles
(scalars, tuples, :mod:`math`) and check nothing: their inputs are checked where the parameters
enter (``FiveLinkParams``, ``SevenLinkParams``), so a law costs the kernel no branch the Python
reference does not have.

Conventions (thesis, chapter 3): planar, x forward, z up, angles counter-clockwise positive.
A virtual leg is the vector from its end (foot or ankle) to the hip; ``alpha`` is that vector's
angle from the +x axis (pi/2: vertical, > pi/2: the foot is ahead of the hip) and ``psi =
alpha - pi/2`` its angle from the vertical. ``beta`` is measured *clockwise* from the leg, so the
ground reaction force points at ``alpha - beta`` (the thesis's ``theta_p = alpha - beta``).
Forces are in leg (polar) coordinates: ``F_r`` along the leg, pushing the hip away from the foot,
and ``tau_alpha``, the generalised force conjugate to ``alpha`` (a torque about the foot;
``F_t = tau_alpha / L`` is the tangential force on the hip, counter-clockwise positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # annotations only: the laws themselves use no numpy
    import numpy as np

__all__ = [
    "HALF_PI",
    "ControllerState",
    "LegLog",
    "ankle_damped",
    "ankle_push_off",
    "ankle_swing",
    "clip",
    "clip_beta",
    "feasible_beta_interval",
    "five_link_stance_rest",
    "five_link_swing_length",
    "force_direction",
    "grf_polar",
    "optional",
    "polar_jt_torque",
    "polar_state",
    "polar_to_world",
    "preloaded_rest_length",
    "ramped_rest_length",
    "retraction_five_link",
    "retraction_seven_link",
    "seven_link_swing_length",
    "spring_damper",
    "spring_damper_tracking",
    "stance_law",
    "swing_angle_pd",
    "vbla_touchdown_angle",
]

HALF_PI = 0.5 * math.pi


def spring_damper(k: float, k_d: float, rest_length: float, length: float,
                  length_rate: float, unilateral: bool = True) -> float:
    """Axial virtual-leg force ``F_r = k (L0 - L) - k_d Ldot`` (N, + pushes the hip away).

    The thesis prints ``+ k_d Ldot``, which is negative damping (SPEC §5: falls within 2 s); the
    damping here opposes the leg-length velocity. ``unilateral`` clips ``F_r >= 0`` (a stance
    leg cannot pull on the ground).
    """
    force = k * (rest_length - length) - k_d * length_rate
    if unilateral and force < 0.0:
        return 0.0
    return force


def force_direction(pitch_error: float, pitch_error_rate: float, c: float, d: float) -> float:
    """Force-direction control ``beta_tilde = -c phi_tilde - d phi_tilde_dot`` (rad).

    With ``c, d > 0`` it is restoring: the GRF is turned by ``-beta_tilde`` counter-clockwise
    from the foot->CoM line, so a trunk leaning back (``phi_tilde > 0``) gets a clockwise moment
    about the CoM (``phi_tilde * beta_tilde < 0``).
    """
    return -c * pitch_error - d * pitch_error_rate


def feasible_beta_interval(alpha: float, friction: float | None = None) -> tuple[float, float]:
    """Open interval of ``beta`` in the feasible set ``A ∩ B`` (thesis §2.5).

    ``A``: ``|beta| < pi/2`` (the hip torque redirects the spring force only within it).
    ``B``: the GRF is unilateral, ``0 < alpha - beta < pi``; with an estimated friction
    coefficient ``friction`` (> 0) it is the friction cone
    ``pi/2 - atan(mu) < alpha - beta < pi/2 + atan(mu)`` (about the vertical: flat ground).
    """
    if friction is None:
        lo_b = alpha - math.pi
        hi_b = alpha
    else:
        half = math.atan(friction)
        lo_b = alpha - HALF_PI - half
        hi_b = alpha - HALF_PI + half
    return max(-HALF_PI, lo_b), min(HALF_PI, hi_b)


def clip_beta(beta: float, alpha: float, friction: float | None = None,
              margin: float = 0.05, axial_when_empty: bool = False) -> float:
    """``beta`` clipped into the feasible set, ``margin`` (rad) inside its open bounds.

    When the set is narrower than ``2 margin`` (or empty: a leg lying almost flat with a tight
    friction cone) there is no feasible direction: the reference controllers take the
    interval's midpoint (the direction closest to both bounds); the template
    (:class:`controllers.btslip.FDCController`, ``axial_when_empty=True``) falls back to the
    axial force, ``beta = 0``, as it always has.
    """
    lo, hi = feasible_beta_interval(alpha, friction)
    lo += margin
    hi -= margin
    if lo > hi:
        return 0.0 if axial_when_empty else 0.5 * (lo + hi)
    if beta < lo:
        return lo
    if beta > hi:
        return hi
    return beta


def grf_polar(axial: float, beta: float) -> float:
    """Tangential force that turns the axial force ``axial`` by ``beta`` clockwise: the GRF then
    points at ``alpha - beta``. Returns ``F_t`` (counter-clockwise positive, N)."""
    return -axial * math.tan(beta)


def polar_to_world(alpha: float, radial: float, tangential: float) -> tuple[float, float]:
    """World (x, z) components of the force ``radial e_r + tangential e_t`` on the hip, with
    ``e_r = (cos alpha, sin alpha)`` (foot->hip) and ``e_t = (-sin alpha, cos alpha)``."""
    ca = math.cos(alpha)
    sa = math.sin(alpha)
    return radial * ca - tangential * sa, radial * sa + tangential * ca


def vbla_touchdown_angle(vx: float, vz: float, mu: float, leg_length: float,
                         g: float = 9.81) -> float:
    """Touchdown angle ``alpha_d`` from velocity-based leg adjustment (Sharbafi & Seyfarth).

    ``O = mu V + (1 - mu) G`` with ``V = v / sqrt(g L)`` and ``G = (0, -1)`` points from the hip
    to the desired foot position; the virtual leg (foot->hip) is ``-O``, so
    ``alpha_d = atan2(-O_z, -O_x)``. Standing still gives pi/2 (vertical leg); walking forward
    places the foot ahead of the hip (``alpha_d > pi/2``). ``mu`` in [0, 1], ``leg_length > 0``.
    """
    scale = mu / math.sqrt(g * leg_length)
    ox = scale * vx
    oz = scale * vz - (1.0 - mu)
    return math.atan2(-oz, -ox)


def swing_angle_pd(alpha_d: float, alpha: float, alpha_rate: float, gain: float,
                   damping: float) -> float:
    """Swing PD on the virtual leg angle: ``tau_alpha = c_sw (alpha_d - alpha) - d_sw alphadot``.

    The thesis prints ``+ thetadot`` (gain 1); the sign here damps (SPEC §5).
    """
    return gain * (alpha_d - alpha) - damping * alpha_rate


def retraction_five_link(psi: float, rest_length: float, retracted_fraction: float,
                         extend_angle: float) -> float:
    """Desired swing length ``L_d`` of the 5-link (thesis eq. 3.x), ``psi = alpha_sw - pi/2``.

    Thesis: ``L_d = 0.8 L0`` for ``-pi/9 <= psi <= pi/18`` and ``L_d = L0`` for ``psi > pi/18``.
    It leaves ``psi < -pi/9`` (just after lift-off, foot far behind) undefined; the leg is kept
    retracted there too, since it must clear the ground it just left. ``extend_angle`` is the
    thesis's pi/18; the 5-link controller lowers it towards the touchdown target so a slow gait
    whose VBLA target is under pi/18 still lands (SPEC §5, "swing rule gap").
    """
    if psi > extend_angle:
        return rest_length
    return retracted_fraction * rest_length


def retraction_seven_link(psi_tilde: float, rest_length: float, max_retraction: float,
                          window: float) -> float:
    """Desired swing length of the 7-link (thesis ch. 4), a raised-cosine dip in ``psi_tilde``.

    ``L_d = 0.8 L0 + dL/2 - (dL/2) cos(2 pi psi_tilde / window)`` inside
    ``|psi_tilde| < window / 2``, else ``L0``, with ``dL = max_retraction`` (thesis 0.2 L0) and
    ``window`` the thesis's Delta psi = pi/3. As printed, at ``psi_tilde = 0`` this gives
    ``0.8 L0`` (deepest retraction) and ``0.8 L0 + dL`` at the window's edges, i.e. L0 for
    ``dL = 0.2 L0``: continuous with the outside value.
    """
    if abs(psi_tilde) >= 0.5 * window:
        return rest_length
    half = 0.5 * max_retraction
    return 0.8 * rest_length + half - half * math.cos(2.0 * math.pi * psi_tilde / window)


def spring_damper_tracking(k: float, k_d: float, target: float, target_rate: float,
                           length: float, length_rate: float) -> float:
    """Axial force of a swing leg tracking a moving length target (7-link, thesis ch. 4):
    ``F_r = k (L_d - L) + k_d (Ldot_d - Ldot)``; not clipped (a swing leg may pull)."""
    return k * (target - length) + k_d * (target_rate - length_rate)


def stance_law(k: float, k_d: float, rest_length: float, length: float, length_rate: float,
               alpha: float, end_x: float, end_z: float, com_x: float, com_z: float,
               beta_tilde: float, friction: float | None,
               margin: float) -> tuple[float, float, float]:
    """The stance leg of both robots: spring-damper axial force and force-direction control.

    ``F_r`` = :func:`spring_damper` (unilateral); ``eta = alpha - gamma_com`` the angle from
    the leg to the leg-end->CoM line (``gamma_com`` its angle from +x); ``beta = eta +
    beta_tilde`` (thesis eq. 2.13, ``beta_tilde`` from :func:`force_direction`) clipped into the
    feasible set (:func:`clip_beta`); ``F_t`` = :func:`grf_polar`. Returns ``(F_r, F_t, beta)``.
    """
    radial = spring_damper(k, k_d, rest_length, length, length_rate, True)
    gamma_com = math.atan2(com_z - end_z, com_x - end_x)
    eta = alpha - gamma_com
    beta = clip_beta(eta + beta_tilde, alpha, friction, margin)
    return radial, grf_polar(radial, beta), beta


def five_link_stance_rest(rest_length: float, touchdown_length: float, preload_max: float,
                          preload_min: float) -> float:
    """Rest length of a new 5-link support phase, engaged relative to the touchdown length.

    Thesis: always L0. A leg landing short (a crest, or the hip low) would then start with
    ``k (L0 - L_td)`` of stored energy (20 J for a 7 cm short landing: the robot hops off the
    bump); a leg landing longer than L0 (a trough) would have no force and with it no
    tangential force, i.e. no trunk control (SPEC §5). So the spring starts at most
    ``preload_max`` and at least ``preload_min`` compressed; :func:`ramped_rest_length` brings a
    shortened rest length back to L0 during the stance.
    """
    return max(min(rest_length, touchdown_length + preload_max), touchdown_length + preload_min)


def ramped_rest_length(rest: float, rest_length: float, ramp_time: float,
                       elapsed: float) -> float:
    """A support phase's rest length ``rest`` (below L0) back to ``rest_length`` linearly over
    ``ramp_time`` after touchdown (``elapsed`` s ago); a rest length at or above L0, or
    ``ramp_time <= 0``, stays."""
    if rest >= rest_length or ramp_time <= 0.0:
        return rest
    share = min(1.0, elapsed / ramp_time)
    return rest + share * (rest_length - rest)


def preloaded_rest_length(rest_length: float, touchdown_length: float, preload: float) -> float:
    """7-link ``stance_preload``: the rest length is at least the touchdown length plus the
    preload, so a foot landing on a crest keeps a springy leg (not in the thesis)."""
    return max(rest_length, touchdown_length + preload)


def five_link_swing_length(psi: float, alpha_d: float, contact: bool, extended: bool,
                           scuffed: bool, support_dz: float, rest_length: float,
                           retracted_fraction: float, scuff_fraction: float,
                           extend_angle: float, extend_lead: float, extended_only: bool,
                           clearance: float) -> tuple[float, bool, bool]:
    """Swing length target ``L_d`` of the 5-link, with its two latches; returns
    ``(L_d, extended, scuffed)``.

    :func:`retraction_five_link` (thesis) with: *extension* once ``psi`` passes
    ``extend_angle`` or comes within ``extend_lead`` of the VBLA target ``alpha_d`` (the
    swing-rule gap fix), held until touchdown; a *scuff* (foot contact with the leg not yet
    ahead, or not extended when ``extended_only``) shortens the leg to ``scuff_fraction L0``
    until it extends; ``clearance`` keeps a retracted foot that far above the support foot's
    ground level (``support_dz``: hip height above the support foot, 0: none).
    """
    if not extended and psi > min(extend_angle, alpha_d - HALF_PI - extend_lead):
        extended = True  # hysteresis: stay extended until touchdown
    if contact and (psi <= 0.0 or (extended_only and not extended)):
        # the foot caught the ground before it was placed; lift it and keep it lifted until
        # the leg extends for landing
        scuffed = True
    if extended:
        target = rest_length
    elif scuffed:
        target = scuff_fraction * rest_length
    else:
        target = retraction_five_link(psi, rest_length, retracted_fraction, extend_angle)
        if clearance > 0.0 and support_dz > 0.0:
            # keep the retracted foot clear of the ground level of the stance foot
            clear = (support_dz - clearance) / max(math.cos(psi), 0.5)
            target = max(scuff_fraction * rest_length, min(target, clear))
    return target, extended, scuffed


def seven_link_swing_length(alpha: float, alpha_rate: float, pitch_ref: float,
                            rest_length: float, max_retraction: float,
                            window: float) -> tuple[float, float]:
    """Swing length target ``L_d`` of the 7-link and its rate (thesis cosine profile).

    ``psi`` is the leg angle from the vertical read positive with the foot *behind* the hip
    (SPEC §6: the other reading does not walk), ``psi_tilde = psi + psi_tilde_d`` with
    ``psi_tilde_d = pitch_ref``; ``max_retraction`` is the fraction of L0
    (:func:`retraction_seven_link`'s ``dL = max_retraction L0``).
    """
    psi_tilde = (HALF_PI - alpha) + pitch_ref
    dl = max_retraction * rest_length
    target = retraction_seven_link(psi_tilde, rest_length, dl, window)
    half_window = 0.5 * window
    if -half_window < psi_tilde < half_window:
        w = 2.0 * math.pi / window
        rate = 0.5 * dl * w * math.sin(w * psi_tilde) * -alpha_rate
    else:
        rate = 0.0
    return target, rate


def ankle_push_off(k_a: float, d_a: float, q_push: float, q: float, q_rate: float) -> float:
    """7-link ankle push-off (CoM past the toe, and trailing): ``u = k_a (q_a^p - q) - d_a
    qdot`` (thesis ch. 4, read as a PD towards ``q_a^p``)."""
    return k_a * (q_push - q) - d_a * q_rate


def ankle_damped(d_a: float, q_rate: float) -> float:
    """7-link ankle at heel strike and foot flat: ``u = -d_a qdot`` (thesis ch. 4)."""
    return -d_a * q_rate


def ankle_swing(k_a: float, d_a: float, q_swing: float, q: float, q_rate: float) -> float:
    """7-link swing ankle held at ``q_a^sw``: ``u = -k_a (q - q_a^sw) - d_a qdot`` (thesis
    ch. 4)."""
    return -k_a * (q - q_swing) - d_a * q_rate


def polar_state(dx: float, dz: float, vx: float, vz: float) -> tuple[float, float, float, float]:
    """Polar coordinates of the virtual leg ``d = (dx, dz)`` (leg end -> hip) and their rates
    from ``ddot = (vx, vz)``: ``(L, alpha, Ldot, alphadot)`` (:mod:`controllers.legs`)."""
    length_sq = dx * dx + dz * dz
    length = math.sqrt(length_sq)
    return (length, math.atan2(dz, dx), (dx * vx + dz * vz) / length,
            (dx * vz - dz * vx) / length_sq)


def polar_jt_torque(dx: float, dz: float, length: float, jx: float, jz: float, radial: float,
                    tau_alpha: float) -> float:
    """Polar Jacobian transpose for one joint (thesis §3.3.3.2):
    ``tau = J_L F_r + J_alpha tau_alpha``, ``J_L = (d_x J_x + d_z J_z) / L``,
    ``J_alpha = (d_x J_z - d_z J_x) / L^2`` (``J_x, J_z``: the joint's column of
    ``d(p_hip - p_end)/dq``)."""
    inv_l = 1.0 / length
    inv_l2 = inv_l * inv_l
    return (dx * jx + dz * jz) * inv_l * radial + (dx * jz - dz * jx) * inv_l2 * tau_alpha


def clip(value: float, lo: float, hi: float) -> float:
    """``value`` clipped to ``[lo, hi]`` (actuator limits)."""
    return lo if value < lo else hi if value > hi else value


def optional(has_value: float, value: float) -> float | None:
    """A ``float | None`` parameter from its two packed slots (``has_<name>``, ``<name>``:
    :mod:`controllers.layout`): the value, or None where the flag is 0."""
    return value if has_value != 0.0 else None


@dataclass
class LegLog:
    """Logged internals of one leg, refreshed every control step (plain floats)."""

    mode: str = "swing"  # 5-link: "stance", "trailing", "swing"; 7-link: its FSM state name
    contact: bool = False  # debounced foot contact
    length: float = 0.0  # virtual leg length L (m)
    angle: float = HALF_PI  # virtual leg angle alpha from +x (rad)
    length_rate: float = 0.0
    angle_rate: float = 0.0
    length_target: float = 0.0  # rest length in stance, L_d in swing (m)
    force_radial: float = 0.0  # commanded F_r (N)
    force_tangential: float = 0.0  # commanded F_t = tau_alpha / L (N)
    force_x: float = 0.0  # commanded force on the hip, world x (N): the desired GRF in stance
    force_z: float = 0.0
    beta: float = 0.0  # commanded GRF angle from the leg, clockwise (rad); 0 outside stance

    def record(self, leg: Any, target: float, radial: float, tangential: float, fx: float,
               fz: float, beta: float) -> None:
        """One control step's values: the virtual ``leg``'s state (length, angle and their
        rates) and the commanded forces."""
        self.length = leg.length
        self.angle = leg.angle
        self.length_rate = leg.length_rate
        self.angle_rate = leg.angle_rate
        self.length_target = target
        self.force_radial = radial
        self.force_tangential = tangential
        self.force_x = fx
        self.force_z = fz
        self.beta = beta


def apply_polar_jt(legs: Any, ctrl: np.ndarray) -> None:
    """Polar Jacobian transpose of each leg's logged ``(F_r, F_t)`` into ``ctrl``, clipped to
    the leg's actuator limits (``leg.leg``: the VirtualLeg; ``leg.act_ids``, ``leg.lo``,
    ``leg.hi``: its hip/knee actuators and limits)."""
    for leg in legs:
        log = leg.log
        taus = leg.leg.joint_torques(log.force_radial, log.force_tangential * log.length)
        for a, tau, lo, hi in zip(leg.act_ids, taus, leg.lo, leg.hi, strict=True):
            ctrl[a] = clip(tau, lo, hi)


@dataclass
class ControllerState:
    """Internals a reference controller exposes for logging, common to both robots."""

    time: float = 0.0
    stance: str | None = None  # side of the leading stance leg (None before the first call)
    double_support: bool = False
    touchdown_angle: float = HALF_PI  # current VBLA target alpha_d for the swing leg (rad)
    pitch: float = 0.0
    pitch_rate: float = 0.0
    com_vx: float = 0.0
    com_vz: float = 0.0
    steps: int = 0  # touchdowns since reset
    legs: dict[str, LegLog] = field(default_factory=dict)

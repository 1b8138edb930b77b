"""Pure scalar control laws shared by the 5-link and 7-link reference controllers.

Everything here works on plain Python floats and :mod:`math` (no numpy, no MuJoCo): the laws run
once per physics step and numpy on 2-vectors costs ~10x a MuJoCo step (SPEC §5).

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
    "clip_beta",
    "feasible_beta_interval",
    "force_direction",
    "grf_polar",
    "polar_to_world",
    "retraction_five_link",
    "retraction_seven_link",
    "spring_damper",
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
    coefficient ``friction`` it is the friction cone
    ``pi/2 - atan(mu) < alpha - beta < pi/2 + atan(mu)`` (about the vertical: flat ground).
    """
    if friction is None:
        lo_b, hi_b = alpha - math.pi, alpha
    else:
        if not friction > 0.0:
            raise ValueError(f"friction must be > 0 or None, got {friction!r}")
        half = math.atan(friction)
        lo_b, hi_b = alpha - HALF_PI - half, alpha - HALF_PI + half
    return max(-HALF_PI, lo_b), min(HALF_PI, hi_b)


def clip_beta(beta: float, alpha: float, friction: float | None = None,
              margin: float = 0.05) -> float:
    """``beta`` clipped into the feasible set, ``margin`` (rad) inside its open bounds.

    When the set is narrower than ``2 margin`` (or empty: a leg lying almost flat with a tight
    friction cone), its midpoint is returned.
    """
    lo, hi = feasible_beta_interval(alpha, friction)
    lo += margin
    hi -= margin
    if lo > hi:
        return 0.5 * (lo + hi)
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
    places the foot ahead of the hip (``alpha_d > pi/2``).
    """
    if not leg_length > 0.0:
        raise ValueError(f"leg_length must be > 0, got {leg_length!r}")
    if not 0.0 <= mu <= 1.0:
        raise ValueError(f"mu must be in [0, 1], got {mu!r}")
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
            ctrl[a] = lo if tau < lo else hi if tau > hi else tau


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

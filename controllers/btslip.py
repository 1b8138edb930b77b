"""Planar BTSLIP template (thesis chapter 2): rigid trunk on two massless springy legs.

State ``X = [x, y, phi, xdot, ydot, phidot]`` of the trunk CoM and pitch; ``phi`` is measured
counter-clockwise from the +x axis, so ``phi = pi/2`` is upright (thesis convention). The hip sits
``r_h`` below the CoM along the trunk axis: ``x_h = x - r_h cos(phi)``, ``y_h = y - r_h sin(phi)``.

Conventions fixed here (the thesis figures are missing; see docs/template.md):

* The leg angle ``alpha`` is the counter-clockwise angle of the foot->hip vector, so a leg that
  lands ahead of the hip has ``alpha > 90 deg``. The thesis's ``alpha0 = 70.6 deg`` is the angle of
  attack measured from the ground *ahead* of the hip (``alpha = 180 - 70.6 = 109.4 deg`` here; the
  FDC table's 110 deg is the same angle from the other side).
* Leg force on the trunk, eq. (2.6): ``F = F_s e + (tau / L) t`` with ``e = (cos a, sin a)`` and
  ``t = (sin a, -cos a)`` (``e`` turned clockwise). ``tau`` is the hip torque acting on the trunk;
  the massless leg then carries ``-tau`` and its moment balance about the foot holds exactly, so
  the trunk moment ``tau + r_h (F_x sin phi - F_y cos phi)`` (eq. 2.7) equals the moment of the GRF
  acting at the foot (checked in the tests).
* ``beta`` is the *clockwise* angle from the leg to the GRF, so ``tau = F_s L tan(beta)`` as
  printed (eq. 2.8), and the thesis's ``tan(beta)`` formula holds with ``psi = alpha - phi`` and the
  VPP at ``CoM + r_VPP (cos(phi + gamma), sin(phi + gamma))``.

The hybrid simulation uses ``scipy.integrate.solve_ivp`` with terminal events for touchdown
(downward crossing only), takeoff (leg back at rest length), VLO (hip passing over the stance
foot), the mid double-support symmetry section and the failure conditions.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import root

from .laws import clip_beta
from .pushes import Push

__all__ = [
    "BTSLIPParams",
    "VPPParams",
    "FDCParams",
    "Ground",
    "FlatGround",
    "RoughGround",
    "Push",
    "Controller",
    "PassiveController",
    "VPPController",
    "FDCController",
    "SimResult",
    "EventRecord",
    "simulate",
    "simulate_from_vlo",
    "periodic_step",
    "vlo_to_state",
    "state_to_vlo",
    "energy",
    "poincare_map",
    "PeriodicGait",
    "find_periodic_gait",
    "return_map_jacobian",
    "parameter_jacobian",
    "nontrivial_eigenvalues",
    "tan_beta_vpp",
    "leg_geometry",
    "grf_trunk_moment",
]

HALF_PI = 0.5 * math.pi


def _check_positive(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class BTSLIPParams:
    """Mechanical parameters (thesis Table 2.1) plus the leg stiffness the thesis omits."""

    m: float = 80.0
    """Trunk mass [kg] (thesis: 80 kg)."""
    J: float = 4.58
    """Trunk moment of inertia about the CoM [kg m^2] (thesis: 4.58)."""
    r_h: float = 0.1
    """CoM-to-hip distance [m] (thesis: 0.1 m)."""
    L0: float = 1.0
    """Leg rest length [m] (thesis: 1 m)."""
    g: float = 9.81
    """Gravity [m/s^2] (thesis: 9.81)."""
    k: float = 18000.0
    """Leg stiffness [N/m]. Not given in the thesis; 18 kN/m reproduces its eigenvalues."""

    def __post_init__(self) -> None:
        for name in ("m", "J", "L0", "g", "k"):
            _check_positive(name, getattr(self, name))
        if not (math.isfinite(self.r_h) and 0.0 <= self.r_h < self.L0):
            raise ValueError(f"r_h must lie in [0, L0={self.L0}), got {self.r_h!r}")


@dataclass(frozen=True)
class VPPParams:
    """Virtual-pivot-point posture control and fixed-angle foot placement (section 2.3)."""

    r_vpp: float = 0.1
    """CoM-to-VPP distance [m] (thesis: 0.1 m)."""
    gamma: float = 0.0
    """Angle of the CoM->VPP line from the trunk axis, CCW [rad] (thesis: not given, 0 used)."""
    alpha0_deg: float = 70.6
    """Angle of attack from the ground ahead of the hip [deg] (thesis: 70.6 deg)."""

    def __post_init__(self) -> None:
        if not (0.0 < self.alpha0_deg < 90.0):
            raise ValueError(f"alpha0_deg must lie in (0, 90) deg, got {self.alpha0_deg!r}")
        if not (math.isfinite(self.r_vpp) and math.isfinite(self.gamma)):
            raise ValueError(f"r_vpp and gamma must be finite, got {self.r_vpp!r}, {self.gamma!r}")

    @property
    def alpha0(self) -> float:
        return math.radians(self.alpha0_deg)


@dataclass(frozen=True)
class FDCParams:
    """Force-direction control with VBLA foot placement (section 2.5, Table 2.2)."""

    c: float = 10.0
    """Position gain on the pitch error (thesis: 10)."""
    d: float = 1.0
    """Rate gain on the pitch error [s] (thesis: 1 s)."""
    mu_vbla: float = 0.5
    """VBLA blend between velocity and gravity directions (thesis: 0.5)."""
    phi_ref: float = HALF_PI
    """Pitch reference [rad]: upright (thesis: upright, phi_tilde = phi - 90 deg)."""
    friction: float | None = None
    """Estimated friction coefficient for region B (thesis: optional); None = unilateral only."""
    margin: float = 1e-3
    """Distance [rad] kept from the open bounds of the feasible set A and B."""

    def __post_init__(self) -> None:
        if not (self.c >= 0 and self.d >= 0):
            raise ValueError(f"c and d must be >= 0, got c={self.c!r}, d={self.d!r}")
        if not (0.0 <= self.mu_vbla <= 1.0):
            raise ValueError(f"mu_vbla must lie in [0, 1], got {self.mu_vbla!r}")
        if self.friction is not None:
            _check_positive("friction", self.friction)


# --------------------------------------------------------------------------------------------
# Ground and disturbances
# --------------------------------------------------------------------------------------------


class Ground(Protocol):
    def __call__(self, x: float) -> float: ...


@dataclass(frozen=True)
class FlatGround:
    """Ground at height ``height`` everywhere."""

    height: float = 0.0

    def __call__(self, x: float) -> float:
        return self.height


@dataclass(frozen=True)
class RoughGround:
    """Seeded smooth rough patch with heights in ``[0, h_max]`` between ``x_start`` and ``x_end``.

    A sum of sines with random phases, rescaled to [0, 1], times a raised-cosine window
    ``ramp`` long at both ends so the patch joins the flat ground continuously.
    """

    h_max: float = 0.02
    x_start: float = 1.0
    x_end: float = 12.0
    seed: int = 0
    ramp: float = 0.3
    wavelengths: tuple[float, ...] = (0.37, 0.61, 0.97, 1.53)
    _phases: tuple[float, ...] = field(init=False, repr=False)
    _scale: tuple[float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not (0.0 <= self.h_max < 0.5):
            raise ValueError(f"h_max must lie in [0, 0.5) m, got {self.h_max!r}")
        if not self.x_end > self.x_start + 2 * self.ramp:
            raise ValueError(
                f"x_end={self.x_end!r} must exceed x_start + 2 ramp "
                f"= {self.x_start + 2 * self.ramp}"
            )
        rng = np.random.default_rng(self.seed)
        phases = tuple(float(p) for p in rng.uniform(0, 2 * math.pi, len(self.wavelengths)))
        object.__setattr__(self, "_phases", phases)
        xs = np.linspace(self.x_start, self.x_end, 4001)
        raw = np.array([self._raw(float(x)) for x in xs])
        object.__setattr__(self, "_scale", (float(raw.min()), float(raw.max() - raw.min())))

    def _raw(self, x: float) -> float:
        return sum(
            math.sin(2 * math.pi * x / lam + ph)
            for lam, ph in zip(self.wavelengths, self._phases, strict=True)
        )

    def __call__(self, x: float) -> float:
        if x <= self.x_start or x >= self.x_end:
            return 0.0
        lo, span = self._scale
        unit = min(1.0, max(0.0, (self._raw(x) - lo) / span))
        w = 1.0
        if x < self.x_start + self.ramp:
            w = 0.5 - 0.5 * math.cos(math.pi * (x - self.x_start) / self.ramp)
        elif x > self.x_end - self.ramp:
            w = 0.5 - 0.5 * math.cos(math.pi * (self.x_end - x) / self.ramp)
        return self.h_max * w * unit


# --------------------------------------------------------------------------------------------
# Geometry and control laws
# --------------------------------------------------------------------------------------------

LegGeom = tuple[float, float, float, float, float]
"""(L, cos alpha, sin alpha, x_foot, y_foot) of one stance leg."""


def leg_geometry(X: Sequence[float], xf: float, yf: float, r_h: float) -> LegGeom:
    """Length and direction cosines of the foot->hip vector of a stance leg."""
    xh = X[0] - r_h * math.cos(X[2])
    yh = X[1] - r_h * math.sin(X[2])
    dx, dy = xh - xf, yh - yf
    L = math.hypot(dx, dy)
    return (L, dx / L, dy / L, xf, yf)


def tan_beta_vpp(L: float, psi: float, r_h: float, r_vpp: float, gamma: float) -> float:
    """Thesis eq. (2.8): ``tan(beta)`` that points the GRF at the VPP; ``psi = alpha - phi``."""
    num = r_h * math.sin(psi) + r_vpp * math.sin(psi - gamma)
    den = L + r_h * math.cos(psi) + r_vpp * math.cos(psi - gamma)
    return num / den


def _tan_beta_to_point(X: Sequence[float], geom: LegGeom, px: float, py: float) -> float:
    """tan of the clockwise angle from the leg to the line foot->(px, py)."""
    _, ca, sa, xf, yf = geom
    wx, wy = px - xf, py - yf
    along = wx * ca + wy * sa
    across = wx * sa - wy * ca  # component along t = e turned clockwise
    return across / along


def grf_trunk_moment(X: Sequence[float], geom: LegGeom, f_s: float, tau: float) -> float:
    """Moment about the CoM of the leg's GRF acting at the foot (equals eq. 2.7's term)."""
    L, ca, sa, xf, yf = geom
    fx = f_s * ca + tau / L * sa
    fy = f_s * sa - tau / L * ca
    return (xf - X[0]) * fy - (yf - X[1]) * fx


class Controller(Protocol):
    """What the hybrid simulation asks a template controller."""

    def leg_forces(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[tuple[float, float]]:
        """Axial spring force ``F_s`` and hip torque ``tau`` for each stance leg."""
        ...

    def attack_angle(self, X: Sequence[float]) -> float:
        """Angle of attack [rad] from the ground ahead of the hip for the next touchdown."""
        ...

    def on_vlo(self, X: Sequence[float]) -> None:
        """Called at every VLO (event-based updates such as the DLQR)."""
        ...


class PassiveController:
    """Springs only, no hip torque: the conservative spring-mass system (energy tests)."""

    def __init__(self, params: BTSLIPParams, alpha0_deg: float = 70.6) -> None:
        self.p = params
        self.vpp = VPPParams(alpha0_deg=alpha0_deg)

    def leg_forces(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[tuple[float, float]]:
        k, L0 = self.p.k, self.p.L0
        return [(k * (L0 - g[0]), 0.0) for g in geoms]

    def attack_angle(self, X: Sequence[float]) -> float:
        return self.vpp.alpha0

    def on_vlo(self, X: Sequence[float]) -> None:
        return None


class VPPController:
    """VPP hip torques, ``tau = F_s L tan(beta)`` with beta pointing the GRF at the VPP.

    ``r_vpp`` and ``gamma`` are attributes so the DLQR (or a Jacobian) can change them.
    """

    def __init__(self, params: BTSLIPParams, vpp: VPPParams | None = None) -> None:
        self.p = params
        self.vpp = vpp if vpp is not None else VPPParams()
        self.r_vpp = self.vpp.r_vpp
        self.gamma = self.vpp.gamma

    def vpp_point(self, X: Sequence[float]) -> tuple[float, float]:
        a = X[2] + self.gamma
        return X[0] + self.r_vpp * math.cos(a), X[1] + self.r_vpp * math.sin(a)

    def tan_betas(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[float]:
        px, py = self.vpp_point(X)
        return [_tan_beta_to_point(X, g, px, py) for g in geoms]

    def stiffness(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[float]:
        return [self.p.k] * len(geoms)

    def leg_forces(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[tuple[float, float]]:
        L0 = self.p.L0
        out = []
        for g, tb, k in zip(geoms, self.tan_betas(X, geoms), self.stiffness(X, geoms), strict=True):
            f_s = k * (L0 - g[0])
            out.append((f_s, f_s * g[0] * tb))
        return out

    def attack_angle(self, X: Sequence[float]) -> float:
        return self.vpp.alpha0

    def on_vlo(self, X: Sequence[float]) -> None:
        return None


class FDCController:
    """Force-direction control (eq. 2.13) in the feasible set ``A ∩ B`` with VBLA placement.

    ``beta = eta + beta_tilde``, ``beta_tilde = -c phi_tilde - d phi_tilde_dot``; ``eta`` is the
    clockwise angle from the leg to the foot->CoM line, so ``beta_tilde`` is the clockwise angle
    of the GRF from that line and ``phi_tilde * beta_tilde < 0`` gives a restoring moment.
    """

    def __init__(self, params: BTSLIPParams, fdc: FDCParams | None = None) -> None:
        self.p = params
        self.fdc = fdc if fdc is not None else FDCParams()

    def beta(self, X: Sequence[float], geom: LegGeom) -> float:
        f = self.fdc
        _, ca, sa, xf, yf = geom
        alpha = math.atan2(sa, ca)
        eta = alpha - math.atan2(X[1] - yf, X[0] - xf)
        phi_t = max(-HALF_PI, min(HALF_PI, X[2] - f.phi_ref))
        beta = eta - f.c * phi_t - f.d * X[5]
        # The feasible set A and B (thesis 2.5) of the reference controllers' law; where it is
        # empty the template falls back to the axial force. Without a friction cone (every
        # number in docs/template.md) this is the template's former own clip bit for bit
        # (tests/test_btslip.py); with one, its bounds round in the law's order.
        return clip_beta(beta, alpha, f.friction, f.margin, axial_when_empty=True)

    def leg_forces(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[tuple[float, float]]:
        k, L0 = self.p.k, self.p.L0
        out = []
        for g in geoms:
            f_s = k * (L0 - g[0])
            out.append((f_s, f_s * g[0] * math.tan(self.beta(X, g))))
        return out

    def attack_angle(self, X: Sequence[float]) -> float:
        """VBLA: the leg points along ``O = mu V + (1 - mu) G`` (hip -> foot)."""
        mu = self.fdc.mu_vbla
        s = 1.0 / math.sqrt(self.p.g * self.p.L0)
        ox = mu * X[3] * s
        oy = mu * X[4] * s - (1.0 - mu)
        return math.atan2(-oy, ox)

    def on_vlo(self, X: Sequence[float]) -> None:
        return None


# --------------------------------------------------------------------------------------------
# Hybrid simulation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class EventRecord:
    t: float
    kind: str
    """'touchdown', 'takeoff', 'vlo', 'ds_mid' or 'fall'."""
    leg: int
    X: tuple[float, ...]
    detail: str = ""


@dataclass
class SimResult:
    t: np.ndarray
    X: np.ndarray
    """(N, 6) states at the solver steps (or ``max_step`` spacing)."""
    n_stance: np.ndarray
    """(N,) number of legs on the ground."""
    seg: np.ndarray
    """(N,) index into ``stance_sets`` of the feet on the ground at each sample."""
    stance_sets: list[list[tuple[int, float, float]]]
    events: list[EventRecord]
    feet: list[tuple[int, float, float, float]]
    """(leg, x_foot, y_foot, t_touchdown) for every foothold, in order."""
    fell: bool
    reason: str
    t_end: float
    X_end: np.ndarray

    @property
    def vlo(self) -> list[EventRecord]:
        return [e for e in self.events if e.kind == "vlo"]

    def n_flights(self, after: float = -math.inf) -> int:
        """Number of flight phases (both feet off the ground) starting after ``after``."""
        return sum(
            1 for e in self.events if e.kind == "takeoff" and e.detail == "flight" and e.t > after
        )


def vlo_to_state(S: Sequence[float], params: BTSLIPParams, x_foot: float = 0.0) -> np.ndarray:
    """Full state at VLO (hip above the stance foot at ``x_foot``) from ``S``."""
    y, phi, xd, yd, phid = (float(v) for v in S)
    return np.array([x_foot + params.r_h * math.cos(phi), y, phi, xd, yd, phid])


def state_to_vlo(X: Sequence[float]) -> np.ndarray:
    return np.asarray([X[1], X[2], X[3], X[4], X[5]], dtype=float)


def energy(X: Sequence[float], feet: Sequence[tuple[float, float]], params: BTSLIPParams) -> float:
    """Kinetic + gravitational + spring energy (constant for the passive controller)."""
    p = params
    e = 0.5 * p.m * (X[3] ** 2 + X[4] ** 2) + 0.5 * p.J * X[5] ** 2 + p.m * p.g * X[1]
    for xf, yf in feet:
        L = leg_geometry(X, xf, yf, p.r_h)[0]
        e += 0.5 * p.k * (p.L0 - L) ** 2
    return e


def _shifted(fn: Callable[..., float], t_start: float) -> Callable[..., float]:
    direction = fn.direction  # type: ignore[attr-defined]

    def wrapped(t: float, Z: np.ndarray) -> float:
        val = fn(t, Z)
        if t == t_start:
            return max(val, 1e-300) if direction > 0 else min(val, -1e-300)
        return val

    wrapped.terminal = True  # type: ignore[attr-defined]
    wrapped.direction = direction  # type: ignore[attr-defined]
    return wrapped


_STOPS = ("none", "vlo", "ds_mid", "touchdown")


def simulate(
    params: BTSLIPParams,
    controller: Controller,
    X0: Sequence[float],
    stance: Sequence[tuple[int, float, float]],
    *,
    t_end: float = 20.0,
    ground: Ground | None = None,
    pushes: Sequence[Push] = (),
    stop: str = "none",
    n_stop: int = 1,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_step: float = math.inf,
    record: bool = True,
    max_phases: int = 100000,
    t0: float = 0.0,
    allow_flight: bool = True,
    method: str = "DOP853",
) -> SimResult:
    """Integrate the hybrid BTSLIP from ``X0`` with the feet ``stance = [(leg, x_f, y_f), ...]``.

    Phases end exactly at events located by ``solve_ivp``. ``stop`` ends the run at the
    ``n_stop``-th VLO / mid double-support section / touchdown instead of at ``t_end``.
    Failure ("fall") is CoM height <= ground, forward speed <= 0, trunk tilted 90 deg from
    upright, or a leg collapsed to 5 % of L0. A flight phase (both feet off the ground, e.g. under
    an upward push) is ballistic and ends when the swing leg lands; ``allow_flight=False`` counts
    it as a failure instead.
    """
    if stop not in _STOPS:
        raise ValueError(f"stop must be one of {_STOPS}, got {stop!r}")
    if not 1 <= len(stance) <= 2:
        raise ValueError(f"stance must hold 1 or 2 feet, got {len(stance)}")
    if n_stop < 1:
        raise ValueError(f"n_stop must be >= 1, got {n_stop!r}")
    p = params
    gr: Ground = ground if ground is not None else FlatGround()
    m, J, r_h, L0, grav = p.m, p.J, p.r_h, p.L0, p.g

    feet: list[tuple[int, float, float]] = [(int(a), float(b), float(c)) for a, b, c in stance]
    foot_log: list[tuple[int, float, float, float]] = [(a, b, c, t0) for a, b, c in feet]
    events: list[EventRecord] = []
    ts: list[np.ndarray] = [np.array([t0])]
    Xs: list[np.ndarray] = [np.asarray(X0, dtype=float)[None, :]]
    ns: list[np.ndarray] = [np.array([len(feet)])]
    segs: list[np.ndarray] = [np.array([0])]
    stance_sets: list[list[tuple[int, float, float]]] = [list(feet)]
    X = np.asarray(X0, dtype=float).copy()
    t = float(t0)
    vlo_done = False  # one VLO per single-support phase
    last_off = 1 - feet[0][0]
    landed_from_flight = False  # the other leg is then still behind: no immediate touchdown
    counts = {"vlo": 0, "ds_mid": 0, "touchdown": 0}
    # Pushes (controllers.pushes.Push): force (fx, fy) with the template's y up, at offset
    # along the trunk axis; the body is the trunk whatever it says.
    breaks = sorted({b for ps in pushes for b in (ps.time, ps.time + ps.duration)})

    def active_pushes(tm: float) -> list[tuple[float, float, float]]:
        return [(ps.force[0], ps.force[1], ps.offset) for ps in pushes if ps.active(tm)]

    def finish(fell: bool, reason: str) -> SimResult:
        return SimResult(
            t=np.concatenate(ts),
            X=np.concatenate(Xs),
            n_stance=np.concatenate(ns),
            seg=np.concatenate(segs),
            stance_sets=stance_sets,
            events=events,
            feet=foot_log,
            fell=fell,
            reason=reason,
            t_end=t,
            X_end=X.copy(),
        )

    for _ in range(max_phases):
        if t >= t_end - 1e-12:
            return finish(False, "t_end")
        ext = active_pushes(t)  # constant over the segment: pushes start and end at its bounds
        seg_end = min([t_end] + [b for b in breaks if b > t + 1e-12])
        cur_feet = list(feet)

        def rhs(_t: float, Z: np.ndarray, cur_feet=cur_feet, ext=ext):
            geoms = [leg_geometry(Z, xf, yf, r_h) for _, xf, yf in cur_feet]
            fx, fy, mz = 0.0, -m * grav, 0.0
            s, c = math.sin(Z[2]), math.cos(Z[2])
            for pfx, pfy, off in ext:
                fx += pfx
                fy += pfy
                mz += off * (c * pfy - s * pfx)
            for g, (f_s, tau) in zip(geoms, controller.leg_forces(Z, geoms), strict=True):
                L, ca, sa = g[0], g[1], g[2]
                fxi = f_s * ca + tau / L * sa
                fyi = f_s * sa - tau / L * ca
                fx += fxi
                fy += fyi
                mz += tau + r_h * (fxi * s - fyi * c)
            return [Z[3], Z[4], Z[5], fx / m, fy / m, mz / J]

        evs: list[Callable[..., float]] = []
        kinds: list[tuple[str, int]] = []

        def add(
            fn: Callable[..., float],
            direction: float,
            kind: str,
            leg: int = -1,
            evs=evs,
            kinds=kinds,
        ) -> None:
            fn.terminal = True  # type: ignore[attr-defined]
            fn.direction = direction  # type: ignore[attr-defined]
            evs.append(fn)
            kinds.append((kind, leg))

        add(lambda _t, Z: Z[1] - gr(Z[0]), -1, "fall:height")
        add(lambda _t, Z: Z[3], -1, "fall:backward")
        add(lambda _t, Z: HALF_PI - abs(Z[2] - HALF_PI), -1, "fall:tilt")
        for leg, xf, yf in cur_feet:

            def takeoff(_t: float, Z: np.ndarray, xf=xf, yf=yf) -> float:
                return leg_geometry(Z, xf, yf, r_h)[0] - L0

            def collapse(_t: float, Z: np.ndarray, xf=xf, yf=yf) -> float:
                return leg_geometry(Z, xf, yf, r_h)[0] - 0.05 * L0

            add(takeoff, 1, "takeoff", leg)
            add(collapse, -1, "fall:leg_collapsed", leg)

        if len(cur_feet) <= 1:
            # single support, or a flight phase in which the leg that did not lift off last lands
            sw_leg = 1 - cur_feet[0][0] if cur_feet else 1 - last_off

            def touchdown(_t: float, Z: np.ndarray) -> float:
                a = controller.attack_angle(Z)
                xh = Z[0] - r_h * math.cos(Z[2])
                yh = Z[1] - r_h * math.sin(Z[2])
                return yh - L0 * math.sin(a) - gr(xh + L0 * math.cos(a))

            g0 = touchdown(t, X)
            dZ = np.asarray(rhs(t, X))
            g1 = touchdown(t, X + 1e-7 * dZ)
            if g0 < 1e-10 and g1 < g0 and not landed_from_flight:
                # the swing foot is at or under the ground and the hip still sinks: it lands at once
                a = controller.attack_angle(X)
                xh = X[0] - r_h * math.cos(X[2])
                yh = X[1] - r_h * math.sin(X[2])
                feet = cur_feet + [(sw_leg, xh + L0 * math.cos(a), yh - L0 * math.sin(a))]
                foot_log.append((*feet[-1], t))
                events.append(EventRecord(t, "touchdown", sw_leg, tuple(X), "immediate"))
                counts["touchdown"] += 1
                if stop == "touchdown" and counts["touchdown"] >= n_stop:
                    return finish(False, "stop")
                continue
            add(touchdown, -1, "touchdown", sw_leg)
            if cur_feet and not vlo_done:
                st_leg, st_xf = cur_feet[0][0], cur_feet[0][1]
                add(lambda _t, Z, xf=st_xf: (Z[0] - r_h * math.cos(Z[2])) - xf, 1, "vlo", st_leg)
        else:
            xm = 0.5 * (cur_feet[0][1] + cur_feet[1][1])
            add(lambda _t, Z, xm=xm: Z[0] - xm, 1, "ds_mid")

        # An event already at zero where the segment starts (the one that just ended the last
        # segment) would fire again at once: report it on its non-firing side at t0 only.
        t_start = t
        for j, fn in enumerate(evs):
            if abs(fn(t, X)) < 1e-10:
                evs[j] = _shifted(fn, t_start)
        sol = solve_ivp(
            rhs,
            (t, seg_end),
            X,
            method=method,
            rtol=rtol,
            atol=atol,
            events=evs,
            max_step=max_step,
        )
        if sol.status == -1:
            return finish(True, f"integration failed: {sol.message}")
        if record:
            ts.append(sol.t[1:])
            Xs.append(sol.y[:, 1:].T)
            ns.append(np.full(sol.t.size - 1, len(cur_feet)))
            if stance_sets[-1] != cur_feet:
                stance_sets.append(list(cur_feet))
            segs.append(np.full(sol.t.size - 1, len(stance_sets) - 1))
        # pick the earliest terminal event
        hit = None
        for i, te in enumerate(sol.t_events):
            if te.size and (hit is None or te[0] < hit[1]):
                hit = (i, float(te[0]))
        if hit is None:
            t = float(sol.t[-1])
            X = sol.y[:, -1].copy()
            continue
        i, t = hit
        X = sol.y_events[i][0].copy()
        if record:
            ts.append(np.array([t]))
            Xs.append(X[None, :])
            ns.append(np.array([len(cur_feet)]))
            segs.append(np.array([len(stance_sets) - 1]))
        kind, leg = kinds[i]
        if kind.startswith("fall"):
            events.append(EventRecord(t, "fall", leg, tuple(X), kind[5:]))
            return finish(True, kind[5:])
        if kind == "takeoff":
            feet = [f for f in cur_feet if f[0] != leg]
            events.append(EventRecord(t, "takeoff", leg, tuple(X), "" if feet else "flight"))
            last_off = leg
            landed_from_flight = False
            if not feet and not allow_flight:
                events.append(EventRecord(t, "fall", leg, tuple(X), "flight"))
                return finish(True, "flight")
            vlo_done = False
        elif kind == "touchdown":
            a = controller.attack_angle(X)
            xh = X[0] - r_h * math.cos(X[2])
            yh = X[1] - r_h * math.sin(X[2])
            feet = cur_feet + [(leg, xh + L0 * math.cos(a), yh - L0 * math.sin(a))]
            foot_log.append((*feet[-1], t))
            landed_from_flight = not cur_feet
            events.append(EventRecord(t, "touchdown", leg, tuple(X)))
            counts["touchdown"] += 1
            if stop == "touchdown" and counts["touchdown"] >= n_stop:
                return finish(False, "stop")
        elif kind == "vlo":
            vlo_done = True
            events.append(EventRecord(t, "vlo", leg, tuple(X)))
            counts["vlo"] += 1
            if stop == "vlo" and counts["vlo"] >= n_stop:
                return finish(False, "stop")
            controller.on_vlo(X)
        elif kind == "ds_mid":
            events.append(EventRecord(t, "ds_mid", -1, tuple(X)))
            counts["ds_mid"] += 1
            if stop == "ds_mid" and counts["ds_mid"] >= n_stop:
                return finish(False, "stop")
    return finish(True, "too many phases")


# --------------------------------------------------------------------------------------------
# Poincaré map, periodic gait, Jacobians
# --------------------------------------------------------------------------------------------

MAP_RTOL = 1e-12
MAP_ATOL = 1e-13


def simulate_from_vlo(
    S: Sequence[float], params: BTSLIPParams, controller: Controller, **kw: Any
) -> SimResult:
    """``simulate`` from the VLO state ``S`` on stance leg 0 with its foot at the origin."""
    return simulate(params, controller, vlo_to_state(S, params), [(0, 0.0, 0.0)], **kw)


def periodic_step(
    gait: PeriodicGait, *, rtol: float, atol: float = 1e-12, max_step: float = 0.002
) -> SimResult:
    """One recorded VLO -> VLO step of the periodic VPP gait ``gait`` (its own VPP parameters)."""
    p = gait.params
    return simulate_from_vlo(
        gait.S,
        p,
        VPPController(p, gait.vpp),
        t_end=5.0,
        stop="vlo",
        rtol=rtol,
        atol=atol,
        max_step=max_step,
    )


class MapFailure(RuntimeError):
    """The step from one VLO did not reach the next one (fall or no VLO)."""


def poincare_map(
    S: Sequence[float],
    params: BTSLIPParams,
    controller: Controller,
    *,
    rtol: float = MAP_RTOL,
    atol: float = MAP_ATOL,
) -> np.ndarray:
    """VLO-to-VLO return map ``P(S)`` on flat ground (stance leg 0, foot at the origin)."""
    X0 = vlo_to_state(S, params)
    res = simulate(
        params,
        controller,
        X0,
        [(0, 0.0, 0.0)],
        t_end=5.0,
        stop="vlo",
        rtol=rtol,
        atol=atol,
        record=False,
    )
    if res.fell or res.reason != "stop":
        raise MapFailure(f"no next VLO from S={list(S)}: {res.reason}")
    return state_to_vlo(res.X_end)


@dataclass(frozen=True)
class PeriodicGait:
    params: BTSLIPParams
    vpp: VPPParams
    S: np.ndarray
    """Fixed point (y, phi, xdot, ydot, phidot) at VLO."""
    residual: float
    """|P(S*) - S*| (max norm) of the full return map."""
    step_time: float
    ds_time: float
    step_length: float
    mean_speed: float
    t_touchdown: float
    t_takeoff: float


def _half_step_residual(
    z: np.ndarray, speed: float, params: BTSLIPParams, ctrl: Controller, rtol: float, atol: float
) -> np.ndarray:
    S = (z[0], HALF_PI, speed, 0.0, z[1])
    res = simulate(
        params,
        ctrl,
        vlo_to_state(S, params),
        [(0, 0.0, 0.0)],
        t_end=5.0,
        stop="ds_mid",
        rtol=rtol,
        atol=atol,
        record=False,
    )
    if res.reason != "stop":
        return np.array([1.0, 1.0]) * (1 + abs(z[0]))
    return np.array([res.X_end[2] - HALF_PI, res.X_end[4]])


def find_periodic_gait(
    params: BTSLIPParams,
    speed: float,
    vpp: VPPParams | None = None,
    guess: tuple[float, float] = (1.0783, 0.085),
    *,
    rtol: float = MAP_RTOL,
    atol: float = MAP_ATOL,
) -> PeriodicGait:
    """Symmetric periodic VPP gait with VLO speed ``speed`` fixed.

    The model is reversible, so a gait with ``phi = 90 deg, ydot = 0`` at VLO *and* at mid double
    support is periodic; the VLO speed then labels the one-parameter family, and only
    ``(y, phidot)`` at VLO are unknowns. The full return map residual is checked afterwards.
    """
    _check_positive("speed", speed)
    vpp = vpp if vpp is not None else VPPParams()
    if vpp.gamma != 0.0:
        raise ValueError(
            f"the symmetric search needs gamma = 0 (reversible model), got {vpp.gamma}"
        )
    ctrl = VPPController(params, vpp)
    sol = root(
        _half_step_residual,
        np.asarray(guess, float),
        args=(speed, params, ctrl, rtol, atol),
        method="hybr",
        options={"xtol": 1e-13},
    )
    z = sol.x
    if np.max(np.abs(_half_step_residual(z, speed, params, ctrl, rtol, atol))) > 1e-9:
        raise RuntimeError(
            f"no symmetric gait at k={params.k}, speed={speed}: {sol.message} (z={z})"
        )
    S = np.array([z[0], HALF_PI, speed, 0.0, z[1]])
    res = simulate(
        params,
        ctrl,
        vlo_to_state(S, params),
        [(0, 0.0, 0.0)],
        t_end=5.0,
        stop="vlo",
        rtol=rtol,
        atol=atol,
        record=False,
    )
    if res.reason != "stop":
        raise RuntimeError(f"periodic candidate does not reach the next VLO: {res.reason}")
    S1 = state_to_vlo(res.X_end)
    td = next(e.t for e in res.events if e.kind == "touchdown")
    to = next(e.t for e in res.events if e.kind == "takeoff")
    step_length = res.feet[-1][1] - res.feet[0][1]
    return PeriodicGait(
        params=params,
        vpp=vpp,
        S=S,
        residual=float(np.max(np.abs(S1 - S))),
        step_time=res.t_end,
        ds_time=to - td,
        step_length=step_length,
        mean_speed=step_length / res.t_end,
        t_touchdown=td,
        t_takeoff=to,
    )


def return_map_jacobian(
    S: Sequence[float],
    params: BTSLIPParams,
    controller: Controller,
    h: float | Sequence[float] = 1e-5,
    *,
    rtol: float = MAP_RTOL,
    atol: float = MAP_ATOL,
) -> np.ndarray:
    """``dP/dS`` by central differences (step ``h`` per coordinate)."""
    S = np.asarray(S, float)
    hs = np.broadcast_to(np.asarray(h, float), S.shape)
    Jm = np.empty((5, 5))
    for j in range(5):
        dS = np.zeros(5)
        dS[j] = hs[j]
        Jm[:, j] = (
            poincare_map(S + dS, params, controller, rtol=rtol, atol=atol)
            - poincare_map(S - dS, params, controller, rtol=rtol, atol=atol)
        ) / (2 * hs[j])
    return Jm


def parameter_jacobian(
    S: Sequence[float],
    params: BTSLIPParams,
    vpp: VPPParams,
    h: float = 1e-5,
    *,
    rtol: float = MAP_RTOL,
    atol: float = MAP_ATOL,
) -> np.ndarray:
    """``dP/d delta`` for ``delta = [r_VPP, gamma]`` by central differences."""
    Jd = np.empty((5, 2))
    base = (vpp.r_vpp, vpp.gamma)
    for j in range(2):
        out = []
        for sgn in (1.0, -1.0):
            ctrl = VPPController(params, vpp)
            d = list(base)
            d[j] += sgn * h
            ctrl.r_vpp, ctrl.gamma = d
            out.append(poincare_map(S, params, ctrl, rtol=rtol, atol=atol))
        Jd[:, j] = (out[0] - out[1]) / (2 * h)
    return Jd


def nontrivial_eigenvalues(Jm: np.ndarray) -> tuple[np.ndarray, complex]:
    """Split the eigenvalues into the four non-trivial ones and the one closest to 1."""
    lam = np.linalg.eigvals(Jm)
    i = int(np.argmin(np.abs(lam - 1.0)))
    rest = np.delete(lam, i)
    rest = rest[np.argsort(-np.abs(rest))]
    return rest, complex(lam[i])

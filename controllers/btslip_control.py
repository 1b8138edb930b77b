"""Combined BTSLIP controller (thesis section 2.3): DLQR on the VPP at VLO + stiffness by FL.

* DLQR: ``delta = [r_VPP, gamma]`` is reset at every VLO to ``delta* - K (S - S*)`` with ``K``
  from the linearised return map ``S+ = J_S dS + J_delta d_delta`` and the DARE
  (``scipy.linalg.solve_discrete_are``). The thesis prints ``K = (J_S^T P J_delta + R)^-1 ...``;
  the dimensionally consistent LQR gain is ``(R + J_delta^T P J_delta)^-1 J_delta^T P J_S``.
* Feedback linearisation of the leg stiffness ``k_i = k0 + u_i``: single support tracks
  ``h1 = y - ybar(s)`` (relative degree 2), double support also ``h2 = xdot - xdotbar(s)``
  (relative degree 1) through the 2x2 decoupling matrix ``A``; where ``A`` is singular (the
  leading leg at rest length right after touchdown) only ``h1`` is tracked with the
  pseudo-inverse of its row, as in the thesis. ``s = x - x_VLO`` is the CoM advance since the
  last VLO, so the reference is re-phased at every VLO; ``ybar, xdotbar`` are periodic cubic
  splines of the periodic VPP gait.
* The stiffness is kept in ``[k_min, k_max]`` (springs cannot pull and real legs are bounded);
  the FL uses the model without the unknown external push.
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.linalg import solve_discrete_are

from .btslip import (
    LegGeom,
    PeriodicGait,
    VPPController,
    parameter_jacobian,
    periodic_step,
    return_map_jacobian,
    simulate,
    state_to_vlo,
    vlo_to_state,
)

__all__ = [
    "FLGains",
    "DLQRWeights",
    "GaitReference",
    "design_dlqr",
    "linearise_gait",
    "closed_loop_map",
    "linearise_closed_loop",
    "CombinedController",
]


@dataclass(frozen=True)
class FLGains:
    """Error dynamics ``h1'' + k1 h1' + k2 h1 = 0`` and ``h2' + k3 h2 = 0`` (thesis: no values)."""

    k1: float = 20.0
    """Damping gain [1/s] (critical damping at 10 rad/s)."""
    k2: float = 100.0
    """Stiffness gain [1/s^2] (natural frequency 10 rad/s)."""
    k3: float = 10.0
    """Speed-error rate [1/s]."""
    k_min_ratio: float = 0.0
    """Lower bound of ``k_i / k0``."""
    k_max_ratio: float = 3.0
    """Upper bound of ``k_i / k0``."""
    singular_tol: float = 1e-3
    """``A`` counts as singular when ``|det A| / max|A_ij|^2`` is below this."""

    def __post_init__(self) -> None:
        if min(self.k1, self.k2, self.k3) <= 0:
            raise ValueError(f"k1, k2, k3 must be > 0, got {self.k1}, {self.k2}, {self.k3}")
        if not 0 <= self.k_min_ratio < self.k_max_ratio:
            raise ValueError(
                f"need 0 <= k_min_ratio < k_max_ratio, got {self.k_min_ratio}, {self.k_max_ratio}"
            )


@dataclass(frozen=True)
class DLQRWeights:
    """Diagonal Bryson weights (not given in the thesis): 1 / (acceptable deviation)^2."""

    state_scale: tuple[float, float, float, float, float] = (0.01, 0.05, 0.05, 0.05, 0.2)
    """Acceptable |dS| for (y [m], phi [rad], xdot [m/s], ydot [m/s], phidot [rad/s])."""
    input_scale: tuple[float, float] = (0.05, 0.1)
    """Acceptable |d delta| for (r_VPP [m], gamma [rad])."""
    r_vpp_bounds: tuple[float, float] = (-0.2, 0.4)
    """Clip of the commanded r_VPP [m]."""
    gamma_bounds: tuple[float, float] = (-0.35, 0.35)
    """Clip of the commanded gamma [rad]."""

    @property
    def Q(self) -> np.ndarray:
        return np.diag(1.0 / np.square(self.state_scale))

    @property
    def R(self) -> np.ndarray:
        return np.diag(1.0 / np.square(self.input_scale))


def design_dlqr(
    J_S: np.ndarray, J_delta: np.ndarray, Q: np.ndarray, R: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Infinite-horizon DLQR gain ``K`` (and DARE solution ``P``) for ``dS+ = J_S dS + J_d dd``."""
    J_S = np.asarray(J_S, float)
    J_delta = np.asarray(J_delta, float)
    if J_S.shape != (5, 5) or J_delta.shape != (5, 2):
        raise ValueError(f"need J_S (5, 5) and J_delta (5, 2), got {J_S.shape}, {J_delta.shape}")
    P = solve_discrete_are(J_S, J_delta, Q, R)
    K = np.linalg.solve(R + J_delta.T @ P @ J_delta, J_delta.T @ P @ J_S)
    return K, P


def linearise_gait(
    gait: PeriodicGait, h: float = 1e-5, rtol: float = 1e-12
) -> tuple[np.ndarray, np.ndarray]:
    """``(J_S, J_delta)`` of the plain VPP return map at the periodic gait."""
    ctrl = VPPController(gait.params, gait.vpp)
    J_S = return_map_jacobian(gait.S, gait.params, ctrl, h=h, rtol=rtol, atol=0.1 * rtol)
    J_d = parameter_jacobian(gait.S, gait.params, gait.vpp, h=h, rtol=rtol, atol=0.1 * rtol)
    return J_S, J_d


def closed_loop_map(
    gait: PeriodicGait,
    reference: GaitReference,
    fl: FLGains,
    S: Sequence[float],
    delta: Sequence[float],
    *,
    rtol: float = 1e-10,
    atol: float = 1e-12,
) -> np.ndarray:
    """VLO return map with the feedback-linearised stiffness active and ``delta`` held fixed."""
    ctrl = CombinedController(gait, np.zeros((2, 5)), reference, fl=fl, use_dlqr=False)
    ctrl.r_vpp, ctrl.gamma = float(delta[0]), float(delta[1])
    X0 = vlo_to_state(S, gait.params)
    ctrl.on_vlo(X0)  # phase the reference at this VLO
    res = simulate(
        gait.params,
        ctrl,
        X0,
        [(0, 0.0, 0.0)],
        t_end=5.0,
        stop="vlo",
        rtol=rtol,
        atol=atol,
        record=False,
    )
    if res.reason != "stop":
        raise RuntimeError(f"closed-loop step from S={list(S)} did not reach a VLO: {res.reason}")
    return state_to_vlo(res.X_end)


def linearise_closed_loop(
    gait: PeriodicGait, reference: GaitReference, fl: FLGains, h: float = 1e-5
) -> tuple[np.ndarray, np.ndarray]:
    """``(J_S, J_delta)`` of the return map *with* the FL stiffness control (central differences).

    The thesis designs the DLQR on the plain VPP map; but the FL changes the map the DLQR acts
    on, so this is the consistent linearisation for the combined controller (docs/template.md).
    """
    S0 = np.asarray(gait.S, float)
    d0 = np.array([gait.vpp.r_vpp, gait.vpp.gamma])
    J_S = np.empty((5, 5))
    J_d = np.empty((5, 2))
    for j in range(5):
        e = np.zeros(5)
        e[j] = h
        J_S[:, j] = (
            closed_loop_map(gait, reference, fl, S0 + e, d0)
            - closed_loop_map(gait, reference, fl, S0 - e, d0)
        ) / (2 * h)
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        J_d[:, j] = (
            closed_loop_map(gait, reference, fl, S0, d0 + e)
            - closed_loop_map(gait, reference, fl, S0, d0 - e)
        ) / (2 * h)
    return J_S, J_d


class GaitReference:
    """``ybar(s)``, ``xdotbar(s)`` and their s-derivatives, periodic over one step."""

    def __init__(self, gait: PeriodicGait, dt: float = 0.002) -> None:
        res = periodic_step(gait, rtol=1e-11, atol=1e-12, max_step=dt)
        if res.reason != "stop":
            raise RuntimeError(f"the periodic gait does not complete a step: {res.reason}")
        s = res.X[:, 0] - res.X[0, 0]
        s, idx = np.unique(s, return_index=True)
        y = res.X[idx, 1].copy()
        xd = res.X[idx, 3].copy()
        self.period = float(s[-1])
        y[-1], xd[-1] = y[0], xd[0]  # equal to ~1e-12 already; exact for the periodic spline
        # plain-Python piecewise cubics: this is evaluated in every right-hand-side call
        self._brk = [float(v) for v in s]
        self._cy = CubicSpline(s, y, bc_type="periodic").c.T.tolist()
        self._cxd = CubicSpline(s, xd, bc_type="periodic").c.T.tolist()

    def _piece(self, s: float) -> tuple[int, float]:
        s = s % self.period
        i = min(max(bisect_right(self._brk, s) - 1, 0), len(self._cy) - 1)
        return i, s - self._brk[i]

    def y(self, s: float) -> tuple[float, float, float]:
        """``ybar``, ``d ybar / ds``, ``d^2 ybar / ds^2`` at ``s``."""
        i, u = self._piece(s)
        c3, c2, c1, c0 = self._cy[i]
        return (
            ((c3 * u + c2) * u + c1) * u + c0,
            (3 * c3 * u + 2 * c2) * u + c1,
            6 * c3 * u + 2 * c2,
        )

    def xd(self, s: float) -> tuple[float, float]:
        """``xdotbar``, ``d xdotbar / ds`` at ``s``."""
        i, u = self._piece(s)
        c3, c2, c1, c0 = self._cxd[i]
        return ((c3 * u + c2) * u + c1) * u + c0, (3 * c3 * u + 2 * c2) * u + c1


class CombinedController(VPPController):
    """VPP hip torques with DLQR-updated ``delta`` and feedback-linearised stiffness.

    ``use_dlqr`` / ``use_fl`` switch either part off (ablations in the basin study).
    """

    def __init__(
        self,
        gait: PeriodicGait,
        K: np.ndarray,
        reference: GaitReference,
        fl: FLGains | None = None,
        weights: DLQRWeights | None = None,
        *,
        use_dlqr: bool = True,
        use_fl: bool = True,
        x_ref: float = 0.0,
    ) -> None:
        super().__init__(gait.params, gait.vpp)
        K = np.asarray(K, float)
        if K.shape != (2, 5):
            raise ValueError(f"K must have shape (2, 5), got {K.shape}")
        self.gait = gait
        self.K = K
        self.ref = reference
        self.fl = fl if fl is not None else FLGains()
        self.w = weights if weights is not None else DLQRWeights()
        self.use_dlqr = use_dlqr
        self.use_fl = use_fl
        self.x_ref = x_ref
        self.delta_log: list[tuple[float, float]] = []

    def on_vlo(self, X: Sequence[float]) -> None:
        self.x_ref = float(X[0])
        if not self.use_dlqr:
            return
        dS = state_to_vlo(X) - self.gait.S
        d = np.array([self.vpp.r_vpp, self.vpp.gamma]) - self.K @ dS
        self.r_vpp = float(np.clip(d[0], *self.w.r_vpp_bounds))
        self.gamma = float(np.clip(d[1], *self.w.gamma_bounds))
        self.delta_log.append((self.r_vpp, self.gamma))

    def _fl_stiffness(
        self, X: Sequence[float], geoms: Sequence[LegGeom], tbs: Sequence[float]
    ) -> list[float]:
        p, f = self.p, self.fl
        k0 = p.k
        if not geoms:  # flight: nothing to actuate
            return []
        s = X[0] - self.x_ref
        yb, dyb, ddyb = self.ref.y(s)
        xdb, dxdb = self.ref.xd(s)
        # per leg: acceleration per unit stiffness, a_i (L0 - L_i) / m with a_i = e_i + tan(b) t_i
        bx, by = [], []
        for g, tb in zip(geoms, tbs, strict=True):
            L, ca, sa = g[0], g[1], g[2]
            c = (p.L0 - L) / p.m
            bx.append(c * (ca + tb * sa))
            by.append(c * (sa - tb * ca))
        xdd0 = k0 * sum(bx)
        ydd0 = k0 * sum(by) - p.g
        xd, yd = X[3], X[4]
        h1 = X[1] - yb
        lf_h1 = yd - dyb * xd
        lf2_h1 = ydd0 - ddyb * xd * xd - dyb * xdd0
        v1 = -lf2_h1 - f.k1 * lf_h1 - f.k2 * h1
        r = [byi - dyb * bxi for bxi, byi in zip(bx, by, strict=True)]
        if len(geoms) == 1:
            u = [v1 / r[0]] if abs(r[0]) > 1e-12 else [0.0]
        else:
            h2 = xd - xdb
            lf_h2 = xdd0 - dxdb * xd
            v2 = -lf_h2 - f.k3 * h2
            # A = [[r0, r1], [bx0, bx1]]; singular when a leg is at rest length (touchdown)
            det = r[0] * bx[1] - r[1] * bx[0]
            scale = max(abs(r[0]), abs(r[1]), abs(bx[0]), abs(bx[1]))
            if scale > 0 and abs(det) > f.singular_tol * scale * scale:
                u = [(bx[1] * v1 - r[1] * v2) / det, (r[0] * v2 - bx[0] * v1) / det]
            else:  # track h1 only: minimum-norm solution of the first row (pseudo-inverse)
                n2 = r[0] * r[0] + r[1] * r[1]
                u = [r[0] * v1 / n2, r[1] * v1 / n2] if n2 > 0 else [0.0, 0.0]
        lo, hi = f.k_min_ratio * k0, f.k_max_ratio * k0
        return [min(hi, max(lo, k0 + ui)) for ui in u]

    def leg_forces(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[tuple[float, float]]:
        tbs = self.tan_betas(X, geoms)
        if self.use_fl:
            ks = self._fl_stiffness(X, geoms, tbs)
        else:
            ks = [self.p.k] * len(geoms)
        out = []
        for g, tb, k in zip(geoms, tbs, ks, strict=True):
            f_s = k * (self.p.L0 - g[0])
            out.append((f_s, f_s * g[0] * tb))
        return out

    def stiffness(self, X: Sequence[float], geoms: Sequence[LegGeom]) -> list[float]:
        tbs = self.tan_betas(X, geoms)
        return self._fl_stiffness(X, geoms, tbs) if self.use_fl else [self.p.k] * len(geoms)

"""numba kernels of the reference controllers' per-step arithmetic (the ``"fast"`` implementation).

One compiled call per control step does everything the Python controllers
(:mod:`controllers.five_link`, :mod:`controllers.seven_link` with :mod:`controllers.fsm`) do
between ``mj_subtreeVel`` and the returned controls: the virtual legs' geometry and polar
Jacobians, contact debouncing, the gait state machine, the stance / swing / trailing laws, the
ankle laws, the Jacobian-transpose mapping and the clipping. The laws are the same expressions in
the same order as the Python reference (the equivalence test holds them to 1e-9 in torque).

Why a kernel (docs/performance.md, "Controller cost"): the Python controllers' time is the
interpreter itself (attribute access, small calls, ``float`` boxing), not the MuJoCo calls; one
kernel call costs about one dispatch (~1-2 us for its dozen array arguments).

Jacobians are computed here from MuJoCo's own ``xanchor``/``xaxis`` (``mj_kinematics`` output):
for a hinge dof the column of a point ``p`` is ``axis x (p - anchor)``, for a slide dof ``axis``,
which is what ``mj_jacSite`` returns; only the leg chains' dofs are visited, and the hip
column is shared by both legs' chains. Arrays are flat float64 / int64; the layouts are the
``*_`` index constants below, filled by :mod:`controllers.fast_controllers`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["five_link_step", "seven_link_step"]

HALF_PI = 0.5 * math.pi

# --- chain table: rows of (dof, joint id, is_hinge, in_hip_chain, in_end_chain) per leg ----
CH_DOF, CH_JNT, CH_HINGE, CH_HIP, CH_END = 0, 1, 2, 3, 4

# --- per-leg geometry buffer (float64, GEO_N per leg) ---------------------------------------
G_DX, G_DZ, G_L, G_A, G_LR, G_AR, G_EX, G_EZ, G_JX0, G_JZ0, G_JX1, G_JZ1 = range(12)
GEO_N = 12

# --- per-leg log (float64, LOG_N per leg) ---------------------------------------------------
(LG_MODE, LG_CONTACT, LG_LEN, LG_ANG, LG_LR, LG_AR, LG_TARGET, LG_FR, LG_FT, LG_FX, LG_FZ,
 LG_BETA, LG_ANKLE, LG_HEEL, LG_TOE, LG_FOOT) = range(16)
LOG_N = 16


@njit(cache=True, inline="always")
def _leg_geometry(leg: int, hip_site: int, end_site: int, chain: np.ndarray, nchain: int,
                  jpos0: int, jpos1: int, site_xpos: np.ndarray, xanchor: np.ndarray,
                  xaxis: np.ndarray, qvel: np.ndarray, geo: np.ndarray) -> None:
    """Virtual leg ``d = p_hip - p_end``: length, angle, rates and the joint columns of
    ``d(d)/dq`` (x, z rows), as :meth:`controllers.legs.VirtualLeg.update`."""
    h = 3 * hip_site
    e = 3 * end_site
    hx = site_xpos[h]
    hy = site_xpos[h + 1]
    hz = site_xpos[h + 2]
    ex = site_xpos[e]
    ey = site_xpos[e + 1]
    ez = site_xpos[e + 2]
    vx = 0.0
    vz = 0.0
    g = leg * GEO_N
    for r in range(nchain):
        d = chain[r, CH_DOF]
        j3 = 3 * chain[r, CH_JNT]
        ax = xaxis[j3]
        ay = xaxis[j3 + 1]
        az = xaxis[j3 + 2]
        if chain[r, CH_HINGE] != 0:
            px = xanchor[j3]
            py = xanchor[j3 + 1]
            pz = xanchor[j3 + 2]
            # (axis x (p - anchor)) x and z components, for the hip and the end point
            hcx = ay * (hz - pz) - az * (hy - py)
            hcz = ax * (hy - py) - ay * (hx - px)
            ecx = ay * (ez - pz) - az * (ey - py)
            ecz = ax * (ey - py) - ay * (ex - px)
        else:
            hcx = ax
            hcz = az
            ecx = ax
            ecz = az
        jx = (hcx if chain[r, CH_HIP] != 0 else 0.0) - (ecx if chain[r, CH_END] != 0 else 0.0)
        jz = (hcz if chain[r, CH_HIP] != 0 else 0.0) - (ecz if chain[r, CH_END] != 0 else 0.0)
        v = qvel[d]
        vx += jx * v
        vz += jz * v
        if r == jpos0:
            geo[g + G_JX0] = jx
            geo[g + G_JZ0] = jz
        elif r == jpos1:
            geo[g + G_JX1] = jx
            geo[g + G_JZ1] = jz
    dx = hx - ex
    dz = hz - ez
    length_sq = dx * dx + dz * dz
    length = math.sqrt(length_sq)
    geo[g + G_DX] = dx
    geo[g + G_DZ] = dz
    geo[g + G_L] = length
    geo[g + G_A] = math.atan2(dz, dx)
    geo[g + G_LR] = (dx * vx + dz * vz) / length
    geo[g + G_AR] = (dx * vz - dz * vx) / length_sq
    geo[g + G_EX] = ex
    geo[g + G_EZ] = ez


@njit(cache=True, inline="always")
def _clip_beta(beta: float, alpha: float, has_friction: bool, friction: float,
               margin: float) -> float:
    """:func:`controllers.laws.clip_beta`."""
    if not has_friction:
        lo_b = alpha - math.pi
        hi_b = alpha
    else:
        half = math.atan(friction)
        lo_b = alpha - HALF_PI - half
        hi_b = alpha - HALF_PI + half
    lo = max(-HALF_PI, lo_b) + margin
    hi = min(HALF_PI, hi_b) - margin
    if lo > hi:
        return 0.5 * (lo + hi)
    if beta < lo:
        return lo
    if beta > hi:
        return hi
    return beta


@njit(cache=True, inline="always")
def _vbla(vx: float, vz: float, mu: float, leg_length: float, g: float) -> float:
    """:func:`controllers.laws.vbla_touchdown_angle`."""
    scale = mu / math.sqrt(g * leg_length)
    ox = scale * vx
    oz = scale * vz - (1.0 - mu)
    return math.atan2(-oz, -ox)


@njit(cache=True, inline="always")
def _jt_clip(leg: int, radial: float, tau_alpha: float, geo: np.ndarray, act0: int, act1: int,
             ctrlrange: np.ndarray, ctrl: np.ndarray) -> None:
    """:meth:`controllers.legs.VirtualLeg.joint_torques` of the hip and knee, clipped."""
    g = leg * GEO_N
    dx = geo[g + G_DX]
    dz = geo[g + G_DZ]
    inv_l = 1.0 / geo[g + G_L]
    inv_l2 = inv_l * inv_l
    for k in range(2):
        jx = geo[g + (G_JX0 if k == 0 else G_JX1)]
        jz = geo[g + (G_JZ0 if k == 0 else G_JZ1)]
        tau = (dx * jx + dz * jz) * inv_l * radial + (dx * jz - dz * jx) * inv_l2 * tau_alpha
        a = act0 if k == 0 else act1
        lo = ctrlrange[2 * a]
        hi = ctrlrange[2 * a + 1]
        ctrl[a] = lo if tau < lo else hi if tau > hi else tau


@njit(cache=True, inline="always")
def _log_leg(log: np.ndarray, o: int, length: float, angle: float, length_rate: float,
             angle_rate: float, target: float, radial: float, tangential: float,
             beta: float) -> None:
    """The per-leg log fields both robots share, at offset ``o``."""
    ca = math.cos(angle)
    sa = math.sin(angle)
    log[o + LG_LEN] = length
    log[o + LG_ANG] = angle
    log[o + LG_LR] = length_rate
    log[o + LG_AR] = angle_rate
    log[o + LG_TARGET] = target
    log[o + LG_FR] = radial
    log[o + LG_FT] = tangential
    log[o + LG_FX] = radial * ca - tangential * sa
    log[o + LG_FZ] = radial * sa + tangential * ca
    log[o + LG_BETA] = beta


@njit(cache=True, inline="always")
def _store_globals(fv: np.ndarray, t: float, alpha_d: float, pitch: float, pitch_rate: float,
                   vx: float, vz: float) -> None:
    """The float-state globals, at the same indices for both robots (F5_* == F7_*)."""
    fv[F5_TIME] = t
    fv[F5_ALPHA_D] = alpha_d
    fv[F5_PITCH] = pitch
    fv[F5_PITCH_RATE] = pitch_rate
    fv[F5_VX] = vx
    fv[F5_VZ] = vz


# ================================ 5-link ========================================================
# int config / state (int64)
(I5_TRUNK, I5_PITCH_QPOS, I5_PITCH_DOF, I5_HIP_SITE, I5_STARTED, I5_STANCE, I5_STEPS,
 I5_DOUBLE, I5_DEBOUNCE) = range(9)
I5_LEG0 = 9  # per leg: end site, touch adr, act0, act1, chain length, joint rows, mode, contact,
I5_LEG_N = 12  # count, extended, scuffed
(L5_END, L5_TOUCH, L5_ACT0, L5_ACT1, L5_NCHAIN, L5_JPOS0, L5_JPOS1, L5_MODE, L5_CONTACT,
 L5_COUNT, L5_EXT, L5_SCUFF) = range(12)
I5_N = I5_LEG0 + 2 * I5_LEG_N
MODE_SWING, MODE_STANCE, MODE_TRAILING = 0, 1, 2

# float params (float64)
(P5_K, P5_KD, P5_L0, P5_C, P5_D, P5_CSW, P5_DSW, P5_MU, P5_PITCH_REF, P5_RETRACTED, P5_SCUFF,
 P5_TD_EXT_ONLY, P5_CLEARANCE, P5_EXTEND_ANGLE, P5_EXTEND_LEAD, P5_PRELOAD_MAX, P5_PRELOAD_MIN,
 P5_RAMP, P5_HAS_FRICTION, P5_FRICTION, P5_MARGIN, P5_TOUCH, P5_MIN_SWING, P5_TRAIL_TIMEOUT,
 P5_G) = range(25)
P5_N = 25

# float state (float64): globals then per leg (since, rest, td_time)
F5_TIME, F5_ALPHA_D, F5_PITCH, F5_PITCH_RATE, F5_VX, F5_VZ = range(6)
F5_LEG0 = 6
F5_LEG_N = 3
S5_SINCE, S5_REST, S5_TD = range(3)
F5_N = F5_LEG0 + 2 * F5_LEG_N


@njit(cache=True, inline="always")
def _rest_now5(fv: np.ndarray, fl: int, p: np.ndarray, t: float) -> float:
    rest = fv[fl + S5_REST]
    if rest >= p[P5_L0] or p[P5_RAMP] <= 0.0:
        return rest
    share = min(1.0, (t - fv[fl + S5_TD]) / p[P5_RAMP])
    return rest + share * (p[P5_L0] - rest)


@njit(cache=True, inline="always")
def _stance_rest5(p: np.ndarray, touchdown_length: float) -> float:
    return max(min(p[P5_L0], touchdown_length + p[P5_PRELOAD_MAX]),
               touchdown_length + p[P5_PRELOAD_MIN])


@njit(cache=True)
def five_link_step(t: float, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                   site_xpos: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
                   subtree_com: np.ndarray, subtree_linvel: np.ndarray, chain: np.ndarray,
                   ctrlrange: np.ndarray, p: np.ndarray, iv: np.ndarray, fv: np.ndarray,
                   geo: np.ndarray, log: np.ndarray, ctrl: np.ndarray) -> None:
    """One step of :class:`controllers.five_link.FiveLinkController` (JT mapping), after
    ``mj_subtreeVel``; controls into ``ctrl``, internals into ``iv``/``fv``/``log``."""
    hip_site = iv[I5_HIP_SITE]
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        _leg_geometry(i, hip_site, iv[b + L5_END], chain[i], iv[b + L5_NCHAIN],
                      iv[b + L5_JPOS0], iv[b + L5_JPOS1], site_xpos, xanchor, xaxis, qvel, geo)
        # debounce
        raw = 1 if sensordata[iv[b + L5_TOUCH]] > p[P5_TOUCH] else 0
        if raw == iv[b + L5_CONTACT]:
            iv[b + L5_COUNT] = 0
        else:
            iv[b + L5_COUNT] += 1
            if iv[b + L5_COUNT] >= iv[I5_DEBOUNCE]:
                iv[b + L5_CONTACT] = raw
                iv[b + L5_COUNT] = 0
    if iv[I5_STARTED] == 0:
        # the lower foot (larger hip-to-foot height) is the stance foot
        s = 0 if geo[G_DZ] >= geo[GEO_N + G_DZ] else 1
        bs = I5_LEG0 + s * I5_LEG_N
        bw = I5_LEG0 + (1 - s) * I5_LEG_N
        fs = F5_LEG0 + s * F5_LEG_N
        fw = F5_LEG0 + (1 - s) * F5_LEG_N
        iv[bs + L5_MODE] = MODE_STANCE
        iv[bs + L5_CONTACT] = 1
        fv[fs + S5_REST] = _stance_rest5(p, geo[s * GEO_N + G_L])
        fv[fs + S5_TD] = t
        fv[fs + S5_SINCE] = t
        iv[bw + L5_MODE] = MODE_SWING
        fv[fw + S5_SINCE] = t
        iv[bw + L5_EXT] = 0
        iv[bw + L5_SCUFF] = 0
        iv[I5_STANCE] = s
        iv[I5_STARTED] = 1
    trunk3 = 3 * iv[I5_TRUNK]
    vx = subtree_linvel[trunk3]
    vz = subtree_linvel[trunk3 + 2]
    com_x = subtree_com[trunk3]
    com_z = subtree_com[trunk3 + 2]
    pitch = qpos[iv[I5_PITCH_QPOS]]
    pitch_rate = qvel[iv[I5_PITCH_DOF]]
    alpha_d = _vbla(vx, vz, p[P5_MU], p[P5_L0], p[P5_G])

    # --- transitions (FiveLinkController._transitions) ---
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        if iv[b + L5_MODE] == MODE_TRAILING:
            rest = _rest_now5(fv, fl, p, t)
            g = i * GEO_N
            force = p[P5_K] * (rest - geo[g + G_L]) - p[P5_KD] * geo[g + G_LR]
            if (force <= 0.0 or iv[b + L5_CONTACT] == 0
                    or t - fv[fl + S5_SINCE] > p[P5_TRAIL_TIMEOUT]):
                iv[b + L5_MODE] = MODE_SWING
                fv[fl + S5_SINCE] = t
                iv[b + L5_EXT] = 0
                iv[b + L5_SCUFF] = 0
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        g = i * GEO_N
        if (iv[b + L5_MODE] == MODE_SWING and iv[b + L5_CONTACT] != 0
                and t - fv[fl + S5_SINCE] >= p[P5_MIN_SWING] and geo[g + G_A] > HALF_PI
                and (iv[b + L5_EXT] != 0 or p[P5_TD_EXT_ONLY] == 0.0)):
            bo = I5_LEG0 + (1 - i) * I5_LEG_N
            fo = F5_LEG0 + (1 - i) * F5_LEG_N
            if iv[bo + L5_MODE] == MODE_STANCE:
                if iv[bo + L5_CONTACT] != 0:
                    iv[bo + L5_MODE] = MODE_TRAILING
                    fv[fo + S5_SINCE] = t
                else:
                    iv[bo + L5_MODE] = MODE_SWING
                    fv[fo + S5_SINCE] = t
                    iv[bo + L5_EXT] = 0
                    iv[bo + L5_SCUFF] = 0
            iv[b + L5_MODE] = MODE_STANCE
            fv[fl + S5_SINCE] = t
            fv[fl + S5_REST] = _stance_rest5(p, geo[g + G_L])
            fv[fl + S5_TD] = t
            iv[I5_STANCE] = i
            iv[I5_STEPS] += 1
    iv[I5_DOUBLE] = 1 if (iv[I5_LEG0 + L5_MODE] == MODE_TRAILING
                          or iv[I5_LEG0 + I5_LEG_N + L5_MODE] == MODE_TRAILING) else 0

    # hip height above the support foot: the swing foot's clearance reference
    support_dz = 0.0
    have_support = False
    for i in range(2):
        if iv[I5_LEG0 + i * I5_LEG_N + L5_MODE] != MODE_SWING:
            dz = geo[i * GEO_N + G_DZ]
            if not have_support or dz > support_dz:
                support_dz = dz
            have_support = True

    k = p[P5_K]
    kd = p[P5_KD]
    l0 = p[P5_L0]
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        g = i * GEO_N
        length = geo[g + G_L]
        angle = geo[g + G_A]
        length_rate = geo[g + G_LR]
        angle_rate = geo[g + G_AR]
        mode = iv[b + L5_MODE]
        beta = 0.0
        if mode == MODE_STANCE:
            target = _rest_now5(fv, fl, p, t)
            radial = k * (target - length) - kd * length_rate
            if radial < 0.0:
                radial = 0.0
            gamma_com = math.atan2(com_z - geo[g + G_EZ], com_x - geo[g + G_EX])
            eta = angle - gamma_com
            beta_tilde = -p[P5_C] * (pitch - p[P5_PITCH_REF]) - p[P5_D] * pitch_rate
            beta = _clip_beta(eta + beta_tilde, angle, p[P5_HAS_FRICTION] != 0.0,
                              p[P5_FRICTION], p[P5_MARGIN])
            tangential = -radial * math.tan(beta)
        elif mode == MODE_TRAILING:
            target = _rest_now5(fv, fl, p, t)
            radial = k * (target - length) - kd * length_rate
            if radial < 0.0:
                radial = 0.0
            tangential = 0.0
        else:
            psi = angle - HALF_PI
            if iv[b + L5_EXT] == 0 and psi > min(p[P5_EXTEND_ANGLE],
                                                alpha_d - HALF_PI - p[P5_EXTEND_LEAD]):
                iv[b + L5_EXT] = 1  # hysteresis: stay extended until touchdown
            if iv[b + L5_CONTACT] != 0 and (psi <= 0.0 or (p[P5_TD_EXT_ONLY] != 0.0
                                                           and iv[b + L5_EXT] == 0)):
                iv[b + L5_SCUFF] = 1  # a scuff: keep the foot lifted until it extends
            if iv[b + L5_EXT] != 0:
                target = l0
            elif iv[b + L5_SCUFF] != 0:
                target = p[P5_SCUFF] * l0
            else:
                target = l0 if psi > p[P5_EXTEND_ANGLE] else p[P5_RETRACTED] * l0
                if p[P5_CLEARANCE] > 0.0 and support_dz > 0.0:
                    clear = (support_dz - p[P5_CLEARANCE]) / max(math.cos(psi), 0.5)
                    target = max(p[P5_SCUFF] * l0, min(target, clear))
            radial = k * (target - length) - kd * length_rate
            tau_alpha = p[P5_CSW] * (alpha_d - angle) - p[P5_DSW] * angle_rate
            tangential = tau_alpha / length
        o = i * LOG_N
        log[o + LG_MODE] = mode
        log[o + LG_CONTACT] = iv[b + L5_CONTACT]
        _log_leg(log, o, length, angle, length_rate, angle_rate, target, radial, tangential,
                 beta)
        _jt_clip(i, radial, tangential * length, geo, iv[b + L5_ACT0], iv[b + L5_ACT1],
                 ctrlrange, ctrl)
    _store_globals(fv, t, alpha_d, pitch, pitch_rate, vx, vz)


# ================================ 7-link ========================================================
# phases and foot conditions as small ints (order of controllers.fsm.Phase / FootCondition)
PH_SWING, PH_LIFT_OFF, PH_LOADING, PH_STANCE, PH_PUSH_OFF, PH_TRAILING = range(6)
FC_HEEL_STRIKE, FC_FOOT_FLAT, FC_HEEL_OFF, FC_TOE_OFF = range(4)

# int config / state (int64)
(I7_TRUNK, I7_PITCH_QPOS, I7_PITCH_DOF, I7_HIP_SITE, I7_STARTED, I7_TOUCHDOWNS, I7_ON_STEPS,
 I7_OFF_STEPS, I7_HAS_PRELOAD) = range(9)
I7_LEG0 = 9
I7_LEG_N = 20
(L7_END, L7_HEEL_ADR, L7_TOE_ADR, L7_TOE_SITE, L7_ANKLE_QPOS, L7_ANKLE_DOF, L7_ACT0, L7_ACT1,
 L7_ANKLE_ACT, L7_NCHAIN, L7_JPOS0, L7_JPOS1, L7_PHASE, L7_HEEL, L7_HEEL_COUNT, L7_TOE,
 L7_TOE_COUNT, L7_FOOT, L7_STRUCK) = range(19)
I7_N = I7_LEG0 + 2 * I7_LEG_N

# float params (float64)
(P7_K, P7_KD, P7_L0, P7_C, P7_D, P7_MU, P7_KA, P7_DA, P7_MAX_RETRACTION, P7_WINDOW,
 P7_TRUNK_ANGLE, P7_SWING_ANKLE, P7_PUSH_OFF_ANKLE, P7_CSW, P7_DSW, P7_SWING_LD, P7_PRELOAD,
 P7_HAS_FRICTION, P7_FRICTION, P7_MARGIN, P7_TOUCH, P7_G, P7_DT, P7_MIN_SWING, P7_LOADING_TIMEOUT,
 P7_MAX_TRAILING, P7_MAX_LIFT_OFF) = range(27)
P7_N = 27

# float state (float64): globals then per leg (rest, phase_time, swing_time)
F7_TIME, F7_ALPHA_D, F7_PITCH, F7_PITCH_RATE, F7_VX, F7_VZ = range(6)
F7_LEG0 = 6
assert (F7_TIME, F7_ALPHA_D, F7_PITCH, F7_PITCH_RATE, F7_VX, F7_VZ) == (
    F5_TIME, F5_ALPHA_D, F5_PITCH, F5_PITCH_RATE, F5_VX, F5_VZ)  # _store_globals
F7_LEG_N = 3
S7_REST, S7_PHASE_TIME, S7_SWING_TIME = range(3)
F7_N = F7_LEG0 + 2 * F7_LEG_N


@njit(cache=True, inline="always")
def _foot_condition(heel: int, toe: int) -> int:
    if heel != 0:
        return FC_FOOT_FLAT if toe != 0 else FC_HEEL_STRIKE
    return FC_HEEL_OFF if toe != 0 else FC_TOE_OFF


@njit(cache=True, inline="always")
def _debounce7(iv: np.ndarray, vi: int, ci: int, raw: int) -> int:
    """:meth:`controllers.fsm.Debounce.update` on ``iv[vi]`` (value) and ``iv[ci]`` (count)."""
    value = iv[vi]
    if raw == value:
        iv[ci] = 0
        return value
    iv[ci] += 1
    if iv[ci] >= (iv[I7_OFF_STEPS] if value != 0 else iv[I7_ON_STEPS]):
        iv[vi] = raw
        iv[ci] = 0
    return iv[vi]


@njit(cache=True)
def seven_link_fsm_reset(iv: np.ndarray, fv: np.ndarray, p: np.ndarray, leg: int,
                         phase: int) -> None:
    """:meth:`controllers.fsm.LegFSM.reset` with the contacts the phase implies."""
    b = I7_LEG0 + leg * I7_LEG_N
    fl = F7_LEG0 + leg * F7_LEG_N
    down = 0 if (phase == PH_SWING or phase == PH_LIFT_OFF) else 1
    iv[b + L7_HEEL] = down
    iv[b + L7_HEEL_COUNT] = 0
    iv[b + L7_TOE] = down
    iv[b + L7_TOE_COUNT] = 0
    iv[b + L7_FOOT] = _foot_condition(down, down)
    iv[b + L7_PHASE] = phase
    fv[fl + S7_PHASE_TIME] = 0.0
    fv[fl + S7_SWING_TIME] = p[P7_MIN_SWING] if down == 0 else 0.0
    iv[b + L7_STRUCK] = 0


@njit(cache=True, inline="always")
def _advance7(iv: np.ndarray, fv: np.ndarray, p: np.ndarray, leg: int, struck: int,
              other_struck: int, com_past_toe: bool, spring_force: float) -> None:
    """:meth:`controllers.fsm.LegFSM.advance`."""
    b = I7_LEG0 + leg * I7_LEG_N
    fl = F7_LEG0 + leg * F7_LEG_N
    dt = p[P7_DT]
    fv[fl + S7_PHASE_TIME] += dt
    fv[fl + S7_SWING_TIME] += dt
    iv[b + L7_STRUCK] = struck
    phase = iv[b + L7_PHASE]
    foot = iv[b + L7_FOOT]
    new = -1
    if phase == PH_SWING:
        if struck != 0:
            new = PH_LOADING
    elif phase == PH_LIFT_OFF:
        if foot == FC_TOE_OFF or fv[fl + S7_PHASE_TIME] >= p[P7_MAX_LIFT_OFF]:
            new = PH_SWING
    elif phase == PH_TRAILING:
        if foot == FC_TOE_OFF:
            new = PH_SWING
            fv[fl + S7_SWING_TIME] = 0.0
        elif spring_force <= 0.0 or fv[fl + S7_PHASE_TIME] >= p[P7_MAX_TRAILING]:
            new = PH_LIFT_OFF
            fv[fl + S7_SWING_TIME] = 0.0
    elif other_struck != 0:  # LOADING, STANCE or PUSH_OFF: the other leg takes over
        new = PH_TRAILING
    elif phase == PH_LOADING:
        if foot == FC_FOOT_FLAT or fv[fl + S7_PHASE_TIME] >= p[P7_LOADING_TIMEOUT]:
            new = PH_PUSH_OFF if com_past_toe else PH_STANCE
    elif phase == PH_STANCE:
        if com_past_toe:
            new = PH_PUSH_OFF
    if new >= 0:
        iv[b + L7_PHASE] = new
        fv[fl + S7_PHASE_TIME] = 0.0


@njit(cache=True, inline="always")
def _set_rest7(fv: np.ndarray, iv: np.ndarray, p: np.ndarray, leg: int, length: float) -> None:
    if iv[I7_HAS_PRELOAD] != 0:
        fv[F7_LEG0 + leg * F7_LEG_N + S7_REST] = max(p[P7_L0], length + p[P7_PRELOAD])
    else:
        fv[F7_LEG0 + leg * F7_LEG_N + S7_REST] = p[P7_L0]


@njit(cache=True)
def seven_link_step(t: float, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray,
                    site_xpos: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
                    subtree_com: np.ndarray, subtree_linvel: np.ndarray, chain: np.ndarray,
                    ctrlrange: np.ndarray, p: np.ndarray, iv: np.ndarray, fv: np.ndarray,
                    geo: np.ndarray, log: np.ndarray, ctrl: np.ndarray) -> None:
    """One step of :class:`controllers.seven_link.SevenLinkController` (JT mapping) with its
    :class:`controllers.fsm.GaitFSM`, after ``mj_subtreeVel``."""
    hip_site = iv[I7_HIP_SITE]
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        _leg_geometry(i, hip_site, iv[b + L7_END], chain[i], iv[b + L7_NCHAIN],
                      iv[b + L7_JPOS0], iv[b + L7_JPOS1], site_xpos, xanchor, xaxis, qvel, geo)
    if iv[I7_STARTED] == 0:
        # the lower ankle (larger hip-to-ankle height) is on the ground
        s = 0 if geo[G_DZ] >= geo[GEO_N + G_DZ] else 1
        seven_link_fsm_reset(iv, fv, p, s, PH_STANCE)
        seven_link_fsm_reset(iv, fv, p, 1 - s, PH_SWING)
        iv[I7_TOUCHDOWNS] = 0
        _set_rest7(fv, iv, p, s, geo[s * GEO_N + G_L])
        iv[I7_STARTED] = 1
    trunk3 = 3 * iv[I7_TRUNK]
    vx = subtree_linvel[trunk3]
    vz = subtree_linvel[trunk3 + 2]
    com_x = subtree_com[trunk3]
    com_z = subtree_com[trunk3 + 2]
    hip_x = site_xpos[3 * hip_site]
    pitch = qpos[iv[I7_PITCH_QPOS]]
    pitch_rate = qvel[iv[I7_PITCH_DOF]]
    thr = p[P7_TOUCH]
    k = p[P7_K]
    kd = p[P7_KD]
    l0 = p[P7_L0]

    # --- GaitFSM.update ---
    ready0 = 0
    ready1 = 0
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        fl = F7_LEG0 + i * F7_LEG_N
        heel = _debounce7(iv, b + L7_HEEL, b + L7_HEEL_COUNT,
                          1 if sensordata[iv[b + L7_HEEL_ADR]] > thr else 0)
        toe = _debounce7(iv, b + L7_TOE, b + L7_TOE_COUNT,
                         1 if sensordata[iv[b + L7_TOE_ADR]] > thr else 0)
        iv[b + L7_FOOT] = _foot_condition(heel, toe)
        ready = (iv[b + L7_PHASE] == PH_SWING and iv[b + L7_FOOT] != FC_TOE_OFF
                 and geo[i * GEO_N + G_EX] > hip_x
                 and fv[fl + S7_SWING_TIME] >= p[P7_MIN_SWING])
        if i == 0:
            ready0 = 1 if ready else 0
        else:
            ready1 = 1 if ready else 0
    iv[I7_TOUCHDOWNS] += ready0 + ready1
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        g = i * GEO_N
        spring = (k * (fv[F7_LEG0 + i * F7_LEG_N + S7_REST] - geo[g + G_L])
                  - kd * geo[g + G_LR])
        com_past = com_x > site_xpos[3 * iv[b + L7_TOE_SITE]]
        if i == 0:
            _advance7(iv, fv, p, 0, ready0, ready1, com_past, spring)
        else:
            _advance7(iv, fv, p, 1, ready1, ready0, com_past, spring)

    alpha_d = _vbla(vx, vz, p[P7_MU], l0, p[P7_G])
    beta_tilde = -p[P7_C] * (pitch - p[P7_TRUNK_ANGLE]) - p[P7_D] * pitch_rate
    k_a = p[P7_KA]
    d_a = p[P7_DA]
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        g = i * GEO_N
        length = geo[g + G_L]
        angle = geo[g + G_A]
        length_rate = geo[g + G_LR]
        angle_rate = geo[g + G_AR]
        phase = iv[b + L7_PHASE]
        beta = 0.0
        q_a = qpos[iv[b + L7_ANKLE_QPOS]]
        qd_a = qvel[iv[b + L7_ANKLE_DOF]]
        if iv[b + L7_STRUCK] != 0:
            _set_rest7(fv, iv, p, i, length)
        rest = fv[F7_LEG0 + i * F7_LEG_N + S7_REST]
        if phase == PH_LOADING or phase == PH_STANCE or phase == PH_PUSH_OFF:
            target = rest
            radial = k * (target - length) - kd * length_rate
            if radial < 0.0:
                radial = 0.0
            gamma_com = math.atan2(com_z - geo[g + G_EZ], com_x - geo[g + G_EX])
            beta = _clip_beta(angle - gamma_com + beta_tilde, angle,
                              p[P7_HAS_FRICTION] != 0.0, p[P7_FRICTION], p[P7_MARGIN])
            tangential = -radial * math.tan(beta)
            if phase == PH_PUSH_OFF:
                ankle = k_a * (p[P7_PUSH_OFF_ANKLE] - q_a) - d_a * qd_a
            else:  # heel-strike and foot-flat damping
                ankle = -d_a * qd_a
        elif phase == PH_TRAILING:
            target = rest
            radial = k * (target - length) - kd * length_rate
            if radial < 0.0:
                radial = 0.0
            tangential = 0.0
            ankle = k_a * (p[P7_PUSH_OFF_ANKLE] - q_a) - d_a * qd_a
        else:  # SWING, LIFT_OFF: SevenLinkController._retraction
            window = p[P7_WINDOW]
            psi_tilde = (HALF_PI - angle) + p[P7_TRUNK_ANGLE]
            dl = p[P7_MAX_RETRACTION] * l0
            if abs(psi_tilde) >= 0.5 * window:
                target = l0
            else:
                half = 0.5 * dl
                target = 0.8 * l0 + half - half * math.cos(2.0 * math.pi * psi_tilde / window)
            half_window = 0.5 * window
            if -half_window < psi_tilde < half_window:
                w = 2.0 * math.pi / window
                target_rate = 0.5 * dl * w * math.sin(w * psi_tilde) * -angle_rate
            else:
                target_rate = 0.0
            radial = k * (target - length) + p[P7_SWING_LD] * (target_rate - length_rate)
            tau_alpha = p[P7_CSW] * (alpha_d - angle) - p[P7_DSW] * angle_rate
            tangential = tau_alpha / length
            ankle = -k_a * (q_a - p[P7_SWING_ANKLE]) - d_a * qd_a
        o = i * LOG_N
        log[o + LG_MODE] = phase
        log[o + LG_HEEL] = iv[b + L7_HEEL]
        log[o + LG_TOE] = iv[b + L7_TOE]
        log[o + LG_FOOT] = iv[b + L7_FOOT]
        log[o + LG_CONTACT] = 1.0 if (iv[b + L7_HEEL] != 0 or iv[b + L7_TOE] != 0) else 0.0
        _log_leg(log, o, length, angle, length_rate, angle_rate, target, radial, tangential,
                 beta)
        log[o + LG_ANKLE] = ankle
        _jt_clip(i, radial, tangential * length, geo, iv[b + L7_ACT0], iv[b + L7_ACT1],
                 ctrlrange, ctrl)
        a = iv[b + L7_ANKLE_ACT]
        lo = ctrlrange[2 * a]
        hi = ctrlrange[2 * a + 1]
        ctrl[a] = lo if ankle < lo else hi if ankle > hi else ankle
    _store_globals(fv, t, alpha_d, pitch, pitch_rate, vx, vz)


@njit(cache=True)
def add_clip(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray,
             out2: np.ndarray) -> None:
    """``out = out2 = clip(a + b, lo, hi)`` in one dispatch: the residual env's torques at every
    physics step (three numpy ufunc calls and a copy cost ~3x this on a 6-vector)."""
    for j in range(a.size):
        v = a[j] + b[j]
        v = lo[j] if v < lo[j] else hi[j] if v > hi[j] else v
        out[j] = v
        out2[j] = v

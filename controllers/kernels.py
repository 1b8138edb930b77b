"""numba kernels of the reference controllers' per-step arithmetic (the ``"fast"`` implementation).

One compiled call per control step does everything the Python controllers
(:mod:`controllers.five_link`, :mod:`controllers.seven_link` with :mod:`controllers.fsm`) do
between ``mj_subtreeVel`` and the returned controls: the virtual legs' geometry and polar
Jacobians, contact debouncing, the gait state machine, the stance / swing / trailing laws, the
ankle laws, the Jacobian-transpose mapping and the clipping.

The laws, the FSM's rules and which law runs in which gait phase are not written here: this
module compiles the functions of :mod:`controllers.laws` and :mod:`controllers.fsm` (every
top-level function there) and each robot module's ``KERNEL_RULES`` (``step_commands``,
``leg_command``, the rest-length rules), with ``register_jitable``, and calls them, so the
Python controllers and these kernels run the same code. What is here is the state in flat
arrays and the order of the calls.
:mod:`controllers.numba_cache` keys the kernels' on-disk cache on those files as well.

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

import inspect
import warnings

import numpy as np
from numba import njit
from numba.core.errors import NumbaIRAssumptionWarning
from numba.extending import register_jitable

from . import five_link, fsm, laws, layout, numba_cache, seven_link
from .fsm import (
    MODE_STANCE,
    MODE_SWING,
    MODE_TRAILING,
    PH_STANCE,
    PH_SWING,
    advance,
    ankle_ahead,
    debounce,
    five_link_touchdown,
    five_link_trailing_ends,
    foot_code,
    reset_state,
    touchdown_ready,
)
from .laws import (
    HALF_PI,
    clip,
    polar_jt_torque,
    polar_state,
    polar_to_world,
    spring_damper,
)

__all__ = ["KERNEL_CODES", "SOURCES", "five_link_step", "robot_step", "seven_link_step"]

# The files whose code these kernels compile (a compiled caller of the kernels depends on all):
# the laws, the FSM rules, and the parameter dataclasses their parameter layouts come from.
SOURCES: tuple[str, ...] = (__file__, laws.__file__, fsm.__file__, layout.__file__,
                            five_link.__file__, seven_link.__file__)
numba_cache.depends_on(__file__, *SOURCES[1:])


def _compile_rules() -> None:
    """Make every function of laws.py and fsm.py callable from the kernels: numba compiles and
    inlines the very function the Python controllers call (Python calls are unaffected)."""
    for module in (laws, fsm):
        for fn in list(vars(module).values()):
            if inspect.isfunction(fn) and fn.__module__ == module.__name__:
                register_jitable(inline="always")(fn)
    for fn in five_link.KERNEL_RULES + seven_link.KERNEL_RULES:
        register_jitable(inline="always")(fn)


_compile_rules()
# numba's SSA pass flags variables of the laws it inlines (an internal "pedantic check", no
# effect on the code). numba re-issues it at the caller's source line (a kernel, the step loop),
# so match that one message, not a module: numba's other warnings stay.
warnings.filterwarnings("ignore", message=r"variable '.*' is not in scope",
                        category=NumbaIRAssumptionWarning)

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
    length, angle, length_rate, angle_rate = polar_state(dx, dz, vx, vz)
    geo[g + G_DX] = dx
    geo[g + G_DZ] = dz
    geo[g + G_L] = length
    geo[g + G_A] = angle
    geo[g + G_LR] = length_rate
    geo[g + G_AR] = angle_rate
    geo[g + G_EX] = ex
    geo[g + G_EZ] = ez


@njit(cache=True, inline="always")
def _jt_clip(leg: int, radial: float, tau_alpha: float, geo: np.ndarray, act0: int, act1: int,
             ctrlrange: np.ndarray, ctrl: np.ndarray) -> None:
    """:meth:`controllers.legs.VirtualLeg.joint_torques` of the hip and knee, clipped."""
    g = leg * GEO_N
    dx = geo[g + G_DX]
    dz = geo[g + G_DZ]
    length = geo[g + G_L]
    for k in range(2):
        jx = geo[g + (G_JX0 if k == 0 else G_JX1)]
        jz = geo[g + (G_JZ0 if k == 0 else G_JZ1)]
        tau = polar_jt_torque(dx, dz, length, jx, jz, radial, tau_alpha)
        a = act0 if k == 0 else act1
        ctrl[a] = clip(tau, ctrlrange[2 * a], ctrlrange[2 * a + 1])


@njit(cache=True, inline="always")
def _debounce(iv: np.ndarray, vi: int, ci: int, raw: bool, on_steps: int,
              off_steps: int) -> bool:
    """:func:`controllers.fsm.debounce` on ``iv[vi]`` (value) and ``iv[ci]`` (count)."""
    value, count = debounce(iv[vi] != 0, iv[ci], raw, on_steps, off_steps)
    iv[vi] = 1 if value else 0
    iv[ci] = count
    return value


@njit(cache=True, inline="always")
def _log_leg(log: np.ndarray, o: int, length: float, angle: float, length_rate: float,
             angle_rate: float, target: float, radial: float, tangential: float,
             beta: float) -> None:
    """The per-leg log fields both robots share, at offset ``o``."""
    fx, fz = polar_to_world(angle, radial, tangential)
    log[o + LG_LEN] = length
    log[o + LG_ANG] = angle
    log[o + LG_LR] = length_rate
    log[o + LG_AR] = angle_rate
    log[o + LG_TARGET] = target
    log[o + LG_FR] = radial
    log[o + LG_FT] = tangential
    log[o + LG_FX] = fx
    log[o + LG_FZ] = fz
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
# leg modes: the codes of controllers.fsm (MODE_*)

# float params (float64): a slot per FiveLinkParams field (controllers.layout), then gravity
P5 = five_link.P5

# float state (float64): globals then per leg (since, rest, td_time)
F5_TIME, F5_ALPHA_D, F5_PITCH, F5_PITCH_RATE, F5_VX, F5_VZ = range(6)
F5_LEG0 = 6
F5_LEG_N = 3
S5_SINCE, S5_REST, S5_TD = range(3)
F5_N = F5_LEG0 + 2 * F5_LEG_N


@njit(cache=True, inline="always")
def _rest_now5(fv: np.ndarray, fl: int, p: np.ndarray, t: float) -> float:
    return five_link.rest_now(p, fv[fl + S5_REST], t - fv[fl + S5_TD])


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
        _debounce(iv, b + L5_CONTACT, b + L5_COUNT,
                  sensordata[iv[b + L5_TOUCH]] > p[P5.touch_threshold], iv[I5_DEBOUNCE],
                  iv[I5_DEBOUNCE])
    if iv[I5_STARTED] == 0:
        # the lower foot (larger hip-to-foot height) is the stance foot
        s = 0 if geo[G_DZ] >= geo[GEO_N + G_DZ] else 1
        bs = I5_LEG0 + s * I5_LEG_N
        bw = I5_LEG0 + (1 - s) * I5_LEG_N
        fs = F5_LEG0 + s * F5_LEG_N
        fw = F5_LEG0 + (1 - s) * F5_LEG_N
        iv[bs + L5_MODE] = MODE_STANCE
        iv[bs + L5_CONTACT] = 1
        fv[fs + S5_REST] = five_link.stance_rest(p, geo[s * GEO_N + G_L])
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
    alpha_d, beta_tilde = five_link.step_commands(vx, vz, pitch, pitch_rate, p)

    # --- transitions (FiveLinkController._transitions) ---
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        if iv[b + L5_MODE] == MODE_TRAILING:
            g = i * GEO_N
            force = spring_damper(p[P5.k], p[P5.k_d], _rest_now5(fv, fl, p, t), geo[g + G_L],
                                  geo[g + G_LR], False)
            if five_link_trailing_ends(force, iv[b + L5_CONTACT] != 0, t - fv[fl + S5_SINCE],
                                       p[P5.max_trailing_time]):
                iv[b + L5_MODE] = MODE_SWING
                fv[fl + S5_SINCE] = t
                iv[b + L5_EXT] = 0
                iv[b + L5_SCUFF] = 0
    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        g = i * GEO_N
        if five_link_touchdown(iv[b + L5_MODE] == MODE_SWING, iv[b + L5_CONTACT] != 0,
                               t - fv[fl + S5_SINCE], p[P5.min_swing_time], geo[g + G_A] > HALF_PI,
                               iv[b + L5_EXT] != 0, p[P5.touchdown_extended_only] != 0.0):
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
            fv[fl + S5_REST] = five_link.stance_rest(p, geo[g + G_L])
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

    for i in range(2):
        b = I5_LEG0 + i * I5_LEG_N
        fl = F5_LEG0 + i * F5_LEG_N
        g = i * GEO_N
        length = geo[g + G_L]
        angle = geo[g + G_A]
        length_rate = geo[g + G_LR]
        angle_rate = geo[g + G_AR]
        mode = iv[b + L5_MODE]
        target, radial, tangential, beta, extended, scuffed = five_link.leg_command(
            mode, fv[fl + S5_REST], t - fv[fl + S5_TD], length, length_rate, angle, angle_rate,
            geo[g + G_EX], geo[g + G_EZ], com_x, com_z, alpha_d, beta_tilde,
            iv[b + L5_CONTACT] != 0, iv[b + L5_EXT] != 0, iv[b + L5_SCUFF] != 0, support_dz, p)
        iv[b + L5_EXT] = 1 if extended else 0
        iv[b + L5_SCUFF] = 1 if scuffed else 0
        o = i * LOG_N
        log[o + LG_MODE] = mode
        log[o + LG_CONTACT] = iv[b + L5_CONTACT]
        _log_leg(log, o, length, angle, length_rate, angle_rate, target, radial, tangential,
                 beta)
        _jt_clip(i, radial, tangential * length, geo, iv[b + L5_ACT0], iv[b + L5_ACT1],
                 ctrlrange, ctrl)
    _store_globals(fv, t, alpha_d, pitch, pitch_rate, vx, vz)


# ================================ 7-link ========================================================
# phases and foot conditions: the codes of controllers.fsm (PH_*, FC_*)

# int config / state (int64)
(I7_TRUNK, I7_PITCH_QPOS, I7_PITCH_DOF, I7_HIP_SITE, I7_STARTED, I7_TOUCHDOWNS, I7_ON_STEPS,
 I7_OFF_STEPS) = range(8)
I7_LEG0 = 8
I7_LEG_N = 20
(L7_END, L7_HEEL_ADR, L7_TOE_ADR, L7_TOE_SITE, L7_ANKLE_QPOS, L7_ANKLE_DOF, L7_ACT0, L7_ACT1,
 L7_ANKLE_ACT, L7_NCHAIN, L7_JPOS0, L7_JPOS1, L7_PHASE, L7_HEEL, L7_HEEL_COUNT, L7_TOE,
 L7_TOE_COUNT, L7_FOOT, L7_STRUCK) = range(19)
I7_N = I7_LEG0 + 2 * I7_LEG_N

# float params (float64): a slot per SevenLinkParams field (its FSMParams' flattened), then
# gravity and the FSM's control step
P7 = seven_link.P7

# float state (float64): globals then per leg (rest, phase_time, swing_time)
F7_TIME, F7_ALPHA_D, F7_PITCH, F7_PITCH_RATE, F7_VX, F7_VZ = range(6)
F7_LEG0 = 6
assert (F7_TIME, F7_ALPHA_D, F7_PITCH, F7_PITCH_RATE, F7_VX, F7_VZ) == (
    F5_TIME, F5_ALPHA_D, F5_PITCH, F5_PITCH_RATE, F5_VX, F5_VZ)  # _store_globals
F7_LEG_N = 3
S7_REST, S7_PHASE_TIME, S7_SWING_TIME = range(3)
F7_N = F7_LEG0 + 2 * F7_LEG_N


@njit(cache=True)
def seven_link_fsm_reset(iv: np.ndarray, fv: np.ndarray, p: np.ndarray, leg: int,
                         phase: int) -> None:
    """:meth:`controllers.fsm.LegFSM.reset` with the contacts the phase implies."""
    b = I7_LEG0 + leg * I7_LEG_N
    fl = F7_LEG0 + leg * F7_LEG_N
    down, swing_time = reset_state(phase, p[P7.min_swing_time])
    iv[b + L7_HEEL] = 1 if down else 0
    iv[b + L7_HEEL_COUNT] = 0
    iv[b + L7_TOE] = 1 if down else 0
    iv[b + L7_TOE_COUNT] = 0
    iv[b + L7_FOOT] = foot_code(down, down)
    iv[b + L7_PHASE] = phase
    fv[fl + S7_PHASE_TIME] = 0.0
    fv[fl + S7_SWING_TIME] = swing_time
    iv[b + L7_STRUCK] = 0


@njit(cache=True, inline="always")
def _advance7(iv: np.ndarray, fv: np.ndarray, p: np.ndarray, leg: int, struck: bool,
              other_struck: bool, com_past_toe: bool, spring_force: float) -> None:
    """:func:`controllers.fsm.advance` on the leg's buffers."""
    b = I7_LEG0 + leg * I7_LEG_N
    fl = F7_LEG0 + leg * F7_LEG_N
    iv[b + L7_STRUCK] = 1 if struck else 0
    phase, phase_time, swing_time = advance(
        iv[b + L7_PHASE], iv[b + L7_FOOT], fv[fl + S7_PHASE_TIME], fv[fl + S7_SWING_TIME],
        struck, other_struck, com_past_toe, spring_force, p[P7.dt], p[P7.loading_timeout],
        p[P7.max_trailing_time], p[P7.max_lift_off_time])
    iv[b + L7_PHASE] = phase
    fv[fl + S7_PHASE_TIME] = phase_time
    fv[fl + S7_SWING_TIME] = swing_time


@njit(cache=True, inline="always")
def _set_rest7(fv: np.ndarray, p: np.ndarray, leg: int, length: float) -> None:
    fv[F7_LEG0 + leg * F7_LEG_N + S7_REST] = seven_link.stance_rest(p, length)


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
        _set_rest7(fv, p, s, geo[s * GEO_N + G_L])
        iv[I7_STARTED] = 1
    trunk3 = 3 * iv[I7_TRUNK]
    vx = subtree_linvel[trunk3]
    vz = subtree_linvel[trunk3 + 2]
    com_x = subtree_com[trunk3]
    com_z = subtree_com[trunk3 + 2]
    hip_x = site_xpos[3 * hip_site]
    pitch = qpos[iv[I7_PITCH_QPOS]]
    pitch_rate = qvel[iv[I7_PITCH_DOF]]
    thr = p[P7.touch_threshold]
    k = p[P7.k]
    kd = p[P7.k_d]

    # --- GaitFSM.update ---
    on_steps = iv[I7_ON_STEPS]
    off_steps = iv[I7_OFF_STEPS]
    ready0 = False
    ready1 = False
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        fl = F7_LEG0 + i * F7_LEG_N
        heel = _debounce(iv, b + L7_HEEL, b + L7_HEEL_COUNT,
                         sensordata[iv[b + L7_HEEL_ADR]] > thr, on_steps, off_steps)
        toe = _debounce(iv, b + L7_TOE, b + L7_TOE_COUNT,
                        sensordata[iv[b + L7_TOE_ADR]] > thr, on_steps, off_steps)
        iv[b + L7_FOOT] = foot_code(heel, toe)
        ready = touchdown_ready(iv[b + L7_PHASE], iv[b + L7_FOOT],
                                ankle_ahead(geo[i * GEO_N + G_EX], hip_x, vx,
                                            p[P7.backward_steps] != 0.0),
                                fv[fl + S7_SWING_TIME], p[P7.min_swing_time])
        if i == 0:
            ready0 = ready
        else:
            ready1 = ready
    iv[I7_TOUCHDOWNS] += (1 if ready0 else 0) + (1 if ready1 else 0)
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        g = i * GEO_N
        spring = spring_damper(k, kd, fv[F7_LEG0 + i * F7_LEG_N + S7_REST], geo[g + G_L],
                               geo[g + G_LR], False)
        com_past = com_x > site_xpos[3 * iv[b + L7_TOE_SITE]]
        if i == 0:
            _advance7(iv, fv, p, 0, ready0, ready1, com_past, spring)
        else:
            _advance7(iv, fv, p, 1, ready1, ready0, com_past, spring)

    alpha_d, beta_tilde = seven_link.step_commands(vx, vz, pitch, pitch_rate, p)
    for i in range(2):
        b = I7_LEG0 + i * I7_LEG_N
        g = i * GEO_N
        length = geo[g + G_L]
        angle = geo[g + G_A]
        length_rate = geo[g + G_LR]
        angle_rate = geo[g + G_AR]
        phase = iv[b + L7_PHASE]
        if iv[b + L7_STRUCK] != 0:
            _set_rest7(fv, p, i, length)
        target, radial, tangential, beta, ankle = seven_link.leg_command(
            phase, fv[F7_LEG0 + i * F7_LEG_N + S7_REST], length, length_rate, angle, angle_rate,
            geo[g + G_EX], geo[g + G_EZ], com_x, com_z, alpha_d, beta_tilde,
            qpos[iv[b + L7_ANKLE_QPOS]], qvel[iv[b + L7_ANKLE_DOF]], p)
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
        ctrl[a] = clip(ankle, ctrlrange[2 * a], ctrlrange[2 * a + 1])
    _store_globals(fv, t, alpha_d, pitch, pitch_rate, vx, vz)


@njit(cache=True)
def add_clip(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray, out: np.ndarray,
             out2: np.ndarray) -> None:
    """``out = out2 = clip(a + b, lo, hi)`` in one dispatch: the residual env's torques at every
    physics step (three numpy ufunc calls and a copy cost ~3x this on a 6-vector)."""
    for j in range(a.size):
        v = clip(a[j] + b[j], lo[j], hi[j])
        out[j] = v
        out2[j] = v


# ================================ dispatch ======================================================
# Each robot's kernel by code (0: none). bipedenv.steploop's compiled loop calls robot_step, so a
# new robot's kernel is added here (kernel, code, branch) and nowhere else.
KERNEL_CODES: dict[str, int] = {"five_link": 5, "seven_link": 7}


@njit(cache=True, inline="always")
def robot_step(code: int, t: float, qpos: np.ndarray, qvel: np.ndarray,
               sensordata: np.ndarray, site_xpos: np.ndarray, xanchor: np.ndarray,
               xaxis: np.ndarray, subtree_com: np.ndarray, subtree_linvel: np.ndarray,
               chain: np.ndarray, ctrlrange: np.ndarray, p: np.ndarray, iv: np.ndarray,
               fv: np.ndarray, geo: np.ndarray, log: np.ndarray, ctrl: np.ndarray) -> None:
    """The kernel of robot ``code`` (:data:`KERNEL_CODES`) on the same arguments."""
    if code == 5:
        five_link_step(t, qpos, qvel, sensordata, site_xpos, xanchor, xaxis, subtree_com,
                       subtree_linvel, chain, ctrlrange, p, iv, fv, geo, log, ctrl)
    elif code == 7:
        seven_link_step(t, qpos, qvel, sensordata, site_xpos, xanchor, xaxis, subtree_com,
                        subtree_linvel, chain, ctrlrange, p, iv, fv, geo, log, ctrl)

"""A sub-env's whole policy step as one compiled call without the GIL (the batched env's path).

:mod:`bipedenv.steploop` runs the physics and the reference controller of a policy step
without the GIL; the rest of :meth:`bipedenv.envs.base.BipedEnv.step` (action clip and torque
cost, contact scan, terrain lookup, fall check, reward terms, observation, the numeric info) is
Python holding the GIL, 0.4-0.5 of a batched step: threads stepping other envs wait for it.
:func:`_step_env` does all of it in one numba call that calls steploop's loop and MuJoCo's C API
by address (``mj_step``, ``mj_subtreeVel``, ``mj_rnePostConstraint``; libm's ``exp`` and
``pow`` for the speed-tracking reward, the functions Python's ``math.exp`` and ``**`` call) and
writes the observation row, reward, flags and a numeric record of the info into the batch's
arrays. It is entered through :func:`_step_packed`, which takes the ~60 arrays as one table of
addresses (numba unboxes each argument of a call holding the GIL). :class:`BatchStepper` binds
one env to it; the batched env builds the info from the records (:meth:`BatchStepper.info`,
:func:`batched_info`).

Bit for bit the single env's step: the same operations in the same order on the same values,
reductions included (:func:`pairwise_sum` is numpy's ``add.reduce`` order, :func:`interp`
numpy's ``interp``). What stays in Python per step is the push schedule (it draws from the
env's numpy generator; only with pushes on) and MuJoCo's warning count (a thread-local Python
counter). Envs this cannot step (the Python controller loop, ``render_mode="human"``, a
subclass with its own step) are stepped by their own ``step``: :func:`supports`.
tests/test_batchstep.py holds every step's observation, reward, flags and info to the single
env's.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import carray, njit, types
from numba.core.extending import intrinsic

from bipedenv import steploop
from bipedenv.controllers import kernels as K
from bipedenv.controllers import numba_cache
from bipedenv.controllers.fsm import FIVE_LINK_MODES, PHASE_ORDER
from bipedenv.envs import base
from bipedenv.steploop import call_d_d, call_dd_d, call_md, load_i32

__all__ = ["AVAILABLE", "BatchStepper", "Layout", "batched_info", "interp", "pairwise_sum",
           "supports"]

_EXP = steploop.c_function("exp") if steploop.AVAILABLE else 0
_POW = steploop.c_function("pow") if steploop.AVAILABLE else 0
AVAILABLE = steploop.CONTACTS_AVAILABLE and bool(_EXP and _POW)

# fall codes (record column FALL); a contact with geom g is CONTACT + g
FALL_NONE, FALL_UNSTABLE, FALL_HEIGHT, FALL_PITCH, FALL_CONTACT = 0, 1, 2, 3, 4
# integer settings (ip)
(I_ROBOT, I_RESIDUAL, I_MODE, I_IN_LOOP, I_FRAME_SKIP, I_EXCLUDE_X, I_QPOS_X, I_QPOS_Z,
 I_QPOS_PITCH, I_DOF_X, I_DOF_Z, I_DOF_PITCH, I_TERRAIN, I_TRUNK, I_TARGET, I_ACTION_RATE,
 I_PUSHES, I_STRIDE, I_GEOM, I_NPHASE, I_M, I_D, I_WARN_ADDR, I_WARN_STRIDE, I_WARNINGS0,
 I_LIMIT, I_N) = range(27)
MODE_TORQUE, MODE_RESIDUAL, MODE_COMMAND = 0, 1, 2
# float settings (fp)
(F_HIP_X, F_HIP_Z, F_DT, F_HEIGHT_LO, F_HEIGHT_HI, F_PITCH_LO, F_PITCH_HI, F_X_LO, F_X_HI,
 F_FORWARD_W, F_TARGET, F_TOLERANCE, F_HEALTHY, F_CTRL_W, F_RESIDUAL_W, F_FALL,
 F_ACTION_RATE_W, F_GRID_X_MIN, F_GRID_SPACING, F_RESIDUAL_SCALE, F_N) = range(21)
# reward terms, in info's order
TERMS: tuple[str, ...] = ("reward_forward", "reward_alive", "reward_ctrl", "reward_residual",
                          "reward_fall", "reward_action_rate")

# record layout: the start column of each field (Layout.starts)
(L_TIME, L_X, L_XVEL, L_COM, L_COMVEL, L_GRF, L_FEET, L_PHASES, L_REF, L_PUSH, L_PUSH_ACTIVE,
 L_FALL, L_UNSTABLE, L_TERRAIN_END, L_TRUNK_HEIGHT, L_TERMS, L_N) = range(17)


numba_cache.depends_on(__file__, steploop.__file__, *K.SOURCES)


@njit(cache=True, nogil=True)
def _block_sum(a: np.ndarray, lo: int, n: int) -> float:
    """numpy's ``pairwise_sum`` of ``a[lo:lo + n]`` for ``n <= 128``: eight accumulators."""
    if n < 8:
        res = -0.0  # numpy starts at -0.0 (keeps the sign of an all -0.0 sum)
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        b = lo + i
        r0 += a[b]
        r1 += a[b + 1]
        r2 += a[b + 2]
        r3 += a[b + 3]
        r4 += a[b + 4]
        r5 += a[b + 5]
        r6 += a[b + 6]
        r7 += a[b + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


# Above 128 numpy halves (the first half a multiple of 8) and adds the halves' sums. numba's
# cache mishandles a recursive function (the cached copy crashes), so the halving walks the
# same tree with an explicit stack: left half, right half, then their sum, in numpy's order.
_STACK = 64  # tree depth: enough for 128 * 2**62 values


@njit(cache=True, nogil=True)
def pairwise_sum(a: np.ndarray, lo: int, n: int) -> float:
    """``a[lo:lo + n].sum()`` in numpy's order (its ``add`` loop's ``pairwise_sum``), so a mean
    is numpy's bit for bit."""
    if n <= 128:
        return _block_sum(a, lo, n)
    los = np.empty(_STACK, np.int64)
    ns = np.empty(_STACK, np.int64)
    state = np.empty(_STACK, np.int64)  # 0: left half next, 1: right half next, 2: add them
    vals = np.empty(_STACK + 1, np.float64)
    los[0], ns[0], state[0] = lo, n, 0
    top, nv = 1, 0
    while top > 0:
        i = top - 1
        if ns[i] <= 128:
            vals[nv] = _block_sum(a, los[i], ns[i])
            nv += 1
            top -= 1
            continue
        n2 = ns[i] // 2
        n2 -= n2 % 8
        if state[i] == 0:
            state[i] = 1
            los[top], ns[top], state[top] = los[i], n2, 0
            top += 1
        elif state[i] == 1:
            state[i] = 2
            los[top], ns[top], state[top] = los[i] + n2, ns[i] - n2, 0
            top += 1
        else:
            nv -= 1
            vals[nv - 1] = vals[nv - 1] + vals[nv]
            top -= 1
    return vals[0]


@njit(cache=True, nogil=True)
def interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """``np.interp(x, xp, fp)`` for one point, numpy's arithmetic and special cases
    (``xp`` increasing, at least two points)."""
    n = xp.size
    if x != x:
        return x
    if x > xp[n - 1]:
        return fp[n - 1]
    if x < xp[0]:
        return fp[0]
    lo, hi = 0, n - 1  # the last j with xp[j] <= x
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    j = hi if xp[hi] <= x else lo
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    res = slope * (x - xp[j]) + fp[j]
    if res != res:  # nan one way: numpy tries the other
        res = slope * (x - xp[j + 1]) + fp[j + 1]
        if res != res and fp[j] == fp[j + 1]:
            res = fp[j]
    return res


@njit(cache=True, nogil=True)
def _height_at(x: float, surface: np.ndarray, x_min: float, spacing: float) -> float:
    """``HeightProfile._height_scalar``: the ground height under ``x``."""
    last = surface.size - 1
    u = (x - x_min) / spacing
    if u >= last:
        return surface[last]
    if not u > 0.0:
        return surface[0] if u == u else math.nan
    i = int(u)
    frac = u - i
    return surface[i] + frac * (surface[i + 1] - surface[i])


@njit(cache=True, nogil=True)
def _step_env(fns: np.ndarray, m: int, d: int, ip: np.ndarray, fp: np.ndarray, row: int,
              actions: np.ndarray, act: np.ndarray, last_action: np.ndarray,
              offset: np.ndarray, center: np.ndarray, scale: np.ndarray, lo: np.ndarray,
              hi: np.ndarray, square: np.ndarray, torque: np.ndarray,
              command_slots: np.ndarray, command_nominal: np.ndarray,
              command_bounds: np.ndarray,
              time: np.ndarray, kqpos: np.ndarray, kqvel: np.ndarray, sensordata: np.ndarray,
              site_xpos: np.ndarray, xanchor: np.ndarray, xaxis: np.ndarray,
              ksubtree_com: np.ndarray, ksubtree_linvel: np.ndarray, chain: np.ndarray,
              ctrlrange: np.ndarray, p: np.ndarray, iv: np.ndarray, fv: np.ndarray,
              geo: np.ndarray, log: np.ndarray, ref: np.ndarray, applied: np.ndarray,
              ctrl: np.ndarray, xfrc: np.ndarray, push_bodies: np.ndarray,
              push_xfrc: np.ndarray,
              qpos: np.ndarray, qvel: np.ndarray, subtree_com: np.ndarray,
              subtree_linvel: np.ndarray, cfrc_ext: np.ndarray, warn_addr: int,
              warn_stride: int, warn_idx: np.ndarray, warnings0: int, ncon: np.ndarray,
              contacts: np.ndarray,
              foot_slot: np.ndarray, foot_flags: np.ndarray, foot_bodies: np.ndarray,
              joint_qpos: np.ndarray, joint_dof: np.ndarray, phase_src: np.ndarray,
              phase_index: np.ndarray, reference_ctrl: np.ndarray, push_force: np.ndarray,
              surface: np.ndarray, xs: np.ndarray, scan_offsets: np.ndarray,
              obs_buf: np.ndarray, obs_low: np.ndarray, obs_high: np.ndarray,
              layout: np.ndarray, obs: np.ndarray, rewards: np.ndarray,
              terminated: np.ndarray, truncated: np.ndarray, rec: np.ndarray,
              elapsed: np.ndarray, done: np.ndarray) -> None:
    """One policy step of env ``row``: ``BipedEnv.step`` on ``actions[row]`` (checked by the
    caller), its observation into ``obs[row]``, reward, terminated, truncated (terrain end or
    the batch's time limit ``ip[I_LIMIT]``, 0: none) into theirs, the info's numbers into
    ``rec[row]`` (columns: :class:`Layout`); the episode's step count ``elapsed[row]`` and
    whether it ended, ``done[row]``."""
    fs = ip[I_FRAME_SKIP]
    mode = ip[I_MODE]
    in_loop = ip[I_IN_LOOP] != 0
    pushes = ip[I_PUSHES] != 0
    nu = center.size
    a_in = actions[row]
    for j in range(act.size):  # np.minimum(np.maximum(act, -1.0), 1.0)
        v = a_in[j]
        v = v if v >= -1.0 else -1.0
        act[j] = v if v <= 1.0 else 1.0
    qx, qz = ip[I_QPOS_X], ip[I_QPOS_Z]
    x_before = qpos[qx] + fp[F_HIP_X]
    t0 = time[0]
    cost = 0.0
    # --- _simulate
    if mode == MODE_TORQUE:
        for j in range(nu):
            v = act[j] * scale[j] + center[j]
            v = v if v >= lo[j] else lo[j]
            v = v if v <= hi[j] else hi[j]
            torque[j] = v
            w = (v - center[j]) / scale[j]
            square[j] = w * w
        cost = pairwise_sum(square, 0, nu) / nu
        for j in range(nu):
            ctrl[j] = torque[j]
            offset[j] = 0.0
    elif mode == MODE_COMMAND:
        for j in range(command_slots.size):
            p[command_slots[j]] = command_nominal[j] + command_bounds[j] * act[j]
        for j in range(nu):
            offset[j] = 0.0
    else:
        rs = fp[F_RESIDUAL_SCALE]
        for j in range(nu):
            offset[j] = rs * act[j] * scale[j]
    if mode == MODE_TORQUE and not in_loop and not pushes:
        for _ in range(fs):  # mujoco.mj_step(model, data, nstep=fs)
            call_md(fns[3], m, d)
    else:
        steploop._loop(fns, m, d, fs, ip[I_ROBOT], ip[I_RESIDUAL] != 0, time, kqpos, kqvel,
                       sensordata, site_xpos, xanchor, xaxis, ksubtree_com, ksubtree_linvel,
                       chain, ctrlrange, p, iv, fv, geo, log, ref, offset, lo, hi, applied,
                       ctrl, xfrc, push_bodies, push_xfrc)
        if in_loop:
            for j in range(nu):
                reference_ctrl[j] = ref[j]
    if mode != MODE_TORQUE:
        k = 0
        for s in range(fs):
            for j in range(nu):
                w = (applied[s, j] - center[j]) / scale[j]
                square[k] = w * w
                k += 1
        cost = pairwise_sum(square, 0, fs * nu) / (fs * nu)
    count = 0
    for w in range(warn_idx.size):
        count += load_i32(warn_addr + warn_idx[w] * warn_stride)
    total = 0.0
    for j in range(qpos.size):
        total += qpos[j] * qpos[j]
    total2 = 0.0
    for j in range(qvel.size):
        total2 += qvel[j] * qvel[j]
    unstable = count > warnings0 or time[0] < t0 or not math.isfinite(total + total2)
    # --- contacts (physics._scan_flags), trunk height, fall
    terrain = ip[I_TERRAIN]
    stride, goff = ip[I_STRIDE], ip[I_GEOM]
    for k in range(foot_flags.size):
        foot_flags[k] = 0.0
    other = -1
    base_addr = contacts[0]
    for c in range(ncon[0]):
        addr = base_addr + c * stride + goff
        g1 = load_i32(addr)
        g2 = load_i32(addr + 4)
        if g1 == terrain:
            g = g2
        elif g2 == terrain:
            g = g1
        else:
            continue
        k = foot_slot[g]
        if k >= 0:
            foot_flags[k] = 1.0
        elif other < 0:
            other = g
    hip_x = qpos[qx] + fp[F_HIP_X]
    x_min, spacing = fp[F_GRID_X_MIN], fp[F_GRID_SPACING]
    ground = _height_at(hip_x, surface, x_min, spacing)
    trunk_height = (qpos[qz] + fp[F_HIP_Z]) - ground
    pitch = qpos[ip[I_QPOS_PITCH]]
    if unstable:
        fall = FALL_UNSTABLE
    elif other >= 0:
        fall = FALL_CONTACT + other
    elif not (fp[F_HEIGHT_LO] <= trunk_height and trunk_height <= fp[F_HEIGHT_HI]):
        fall = FALL_HEIGHT
    elif not (fp[F_PITCH_LO] <= pitch and pitch <= fp[F_PITCH_HI]):
        fall = FALL_PITCH
    else:
        fall = FALL_NONE
    term = fall != FALL_NONE
    terrain_end = not term and not (fp[F_X_LO] <= hip_x and hip_x <= fp[F_X_HI])
    x_velocity = 0.0 if unstable else (hip_x - x_before) / fp[F_DT]
    # --- reward, in BipedEnv.step's order
    if ip[I_TARGET] == 0 or unstable:
        forward = x_velocity
    else:
        z = (x_velocity - fp[F_TARGET]) / fp[F_TOLERANCE]
        forward = call_d_d(fns[5], -call_dd_d(fns[6], z, 2.0))
    residual = 0.0
    if mode != MODE_TORQUE:
        for j in range(act.size):
            square[j] = act[j] * act[j]
        residual = pairwise_sum(square, 0, act.size) / act.size
    r_forward = fp[F_FORWARD_W] * forward
    r_alive = fp[F_HEALTHY] * (0.0 if term else 1.0)
    r_ctrl = -fp[F_CTRL_W] * cost
    r_residual = -fp[F_RESIDUAL_W] * residual
    reward = r_forward + r_alive + r_ctrl
    reward += r_residual
    r_fall = -fp[F_FALL] if term else 0.0
    if ip[I_ACTION_RATE] != 0:
        for j in range(act.size):
            w = act[j] - last_action[j]
            square[j] = w * w
        r_rate = -fp[F_ACTION_RATE_W] * (pairwise_sum(square, 0, act.size) / act.size)
        for j in range(act.size):
            last_action[j] = act[j]
    else:
        r_rate = -0.0
    reward += r_fall + r_rate
    # --- observation (BipedEnv._get_obs)
    i = 0
    if ip[I_EXCLUDE_X] == 0:
        obs_buf[0] = hip_x
        i = 1
    obs_buf[i] = trunk_height
    obs_buf[i + 1] = pitch
    obs_buf[i + 2] = qvel[ip[I_DOF_X]]
    obs_buf[i + 3] = qvel[ip[I_DOF_Z]]
    obs_buf[i + 4] = qvel[ip[I_DOF_PITCH]]
    i += 5
    nj = joint_qpos.size
    for j in range(nj):
        obs_buf[i + j] = qpos[joint_qpos[j]]
        obs_buf[i + nj + j] = qvel[joint_dof[j]]
    i += 2 * nj
    for k in range(foot_flags.size):
        obs_buf[i + k] = foot_flags[k]
    i += foot_flags.size
    nsides = phase_src.shape[0]
    nphase = ip[I_NPHASE]
    if in_loop:
        for k in range(nsides * nphase):
            obs_buf[i + k] = 0.0
        for s in range(nsides):
            if phase_src[s, 0] == 0:
                code = iv[phase_src[s, 1]]
            else:
                code = int(log[phase_src[s, 1]])
            obs_buf[i + s * nphase + phase_index[code]] = 1.0
        i += nsides * nphase
    if mode != MODE_TORQUE:
        for j in range(nu):
            obs_buf[i + j] = (reference_ctrl[j] - center[j]) / scale[j]
        i += nu
    if scan_offsets.size:
        for k in range(scan_offsets.size):
            obs_buf[i + k] = interp(hip_x + scan_offsets[k], xs, surface) - ground
    out = obs[row]
    for k in range(obs_buf.size):
        v = obs_buf[k]
        if v != v:  # np.nan_to_num(nan=0.0), infinities kept
            v = 0.0
            obs_buf[k] = v
        v = v if v >= obs_low[k] else np.float64(obs_low[k])
        f = np.float32(v)
        out[k] = f if f <= obs_high[k] else obs_high[k]
    # --- info (BipedEnv._info), the same MuJoCo calls in the same order
    r = rec[row]
    trunk = ip[I_TRUNK]
    r[layout[L_TIME]] = time[0]
    r[layout[L_X]] = hip_x
    r[layout[L_XVEL]] = x_velocity
    c = layout[L_COM]
    r[c] = subtree_com[3 * trunk]
    r[c + 1] = subtree_com[3 * trunk + 2]
    call_md(fns[2], m, d)  # com_velocity: mj_subtreeVel
    c = layout[L_COMVEL]
    r[c] = subtree_linvel[3 * trunk]
    r[c + 1] = subtree_linvel[3 * trunk + 2]
    call_md(fns[4], m, d)  # body_grf: mj_rnePostConstraint
    c = layout[L_GRF]
    for s in range(foot_bodies.size):
        r[c + 2 * s] = cfrc_ext[6 * foot_bodies[s] + 3]
        r[c + 2 * s + 1] = cfrc_ext[6 * foot_bodies[s] + 5]
    c = layout[L_FEET]
    for k in range(foot_flags.size):
        r[c + k] = foot_flags[k]
    c = layout[L_PHASES]
    if in_loop:
        for s in range(nsides):
            if phase_src[s, 0] == 0:
                code = iv[phase_src[s, 1]]
            else:
                code = int(log[phase_src[s, 1]])
            r[c + s] = phase_index[code]
    c = layout[L_REF]
    active = False
    for j in range(nu):
        r[c + j] = reference_ctrl[j]
    c = layout[L_PUSH]
    for j in range(2):
        r[c + j] = push_force[j]
        active = active or push_force[j] != 0.0
    r[layout[L_PUSH_ACTIVE]] = 1.0 if active else 0.0
    r[layout[L_FALL]] = fall
    r[layout[L_UNSTABLE]] = 1.0 if unstable else 0.0
    r[layout[L_TERRAIN_END]] = 1.0 if terrain_end else 0.0
    r[layout[L_TRUNK_HEIGHT]] = trunk_height
    c = layout[L_TERMS]
    r[c] = r_forward
    r[c + 1] = r_alive
    r[c + 2] = r_ctrl
    r[c + 3] = r_residual
    r[c + 4] = r_fall
    r[c + 5] = r_rate
    rewards[row] = reward
    terminated[row] = term
    elapsed[row] += 1
    limit = ip[I_LIMIT]
    trunc = terrain_end or (limit > 0 and elapsed[row] >= limit)
    truncated[row] = trunc
    done[row] = term or trunc


# --- one call per step: the arrays passed by address --------------------------------------
# numba's dispatcher unboxes every argument of a call holding the GIL (~0.2 us each): the ~70
# arrays of _step_env cost more than the rest of the Python per step. _step_packed takes a
# table of their addresses and shapes instead (bound once per env) and rebuilds the views.
_SLOTS: tuple[tuple[str, str, int], ...] = (  # (name, dtype, ndim), in _step_env's order
    ("fns", "i8", 1), ("act", "f8", 1), ("last_action", "f8", 1), ("offset", "f8", 1),
    ("center", "f8", 1), ("scale", "f8", 1), ("lo", "f8", 1), ("hi", "f8", 1),
    ("square", "f8", 1), ("torque", "f8", 1), ("command_slots", "i8", 1),
    ("command_nominal", "f8", 1), ("command_bounds", "f8", 1), ("time", "f8", 1),
    ("kqpos", "f8", 1), ("kqvel", "f8", 1), ("sensordata", "f8", 1), ("site_xpos", "f8", 1),
    ("xanchor", "f8", 1), ("xaxis", "f8", 1), ("ksubtree_com", "f8", 1),
    ("ksubtree_linvel", "f8", 1), ("chain", "i8", 3), ("ctrlrange", "f8", 1), ("p", "f8", 1),
    ("iv", "i8", 1), ("fv", "f8", 1), ("geo", "f8", 1), ("log", "f8", 1), ("ref", "f8", 1),
    ("applied", "f8", 2), ("ctrl", "f8", 1), ("xfrc", "f8", 2), ("push_bodies", "i8", 1),
    ("push_xfrc", "f8", 3), ("qpos", "f8", 1), ("qvel", "f8", 1), ("subtree_com", "f8", 1),
    ("subtree_linvel", "f8", 1), ("cfrc_ext", "f8", 1), ("warn_idx", "i8", 1),
    ("ncon", "i4", 1), ("contacts", "i8", 1), ("foot_slot", "i8", 1),
    ("foot_flags", "f8", 1), ("foot_bodies", "i8", 1), ("joint_qpos", "i8", 1),
    ("joint_dof", "i8", 1), ("phase_src", "i8", 2), ("phase_index", "i8", 1),
    ("reference_ctrl", "f8", 1), ("push_force", "f8", 1), ("surface", "f8", 1),
    ("xs", "f8", 1), ("scan_offsets", "f8", 1), ("obs_buf", "f8", 1), ("obs_low", "f4", 1),
    ("obs_high", "f4", 1), ("layout", "i8", 1),
)
_SLOT = {name: k for k, (name, _, _) in enumerate(_SLOTS)}
S_PUSH_BODIES, S_PUSH_XFRC = _SLOT["push_bodies"], _SLOT["push_xfrc"]


def _pointer(nbtype: Any) -> Any:
    """An intrinsic: integer address -> ``nbtype*`` (what ``numba.carray`` views)."""
    @intrinsic
    def as_pointer(typingctx, addr):  # type: ignore[no-untyped-def]
        sig = types.CPointer(nbtype)(types.int64)

        def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
            return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

        return sig, codegen
    return as_pointer


_f8_ptr = _pointer(types.float64)
_f4_ptr = _pointer(types.float32)
_i8_ptr = _pointer(types.int64)
_i4_ptr = _pointer(types.int32)


@njit(cache=True, nogil=True, inline="always")
def _f1(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_f8_ptr(tab[k, 0]), (tab[k, 1],))


@njit(cache=True, nogil=True, inline="always")
def _f2(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_f8_ptr(tab[k, 0]), (tab[k, 1], tab[k, 2]))


@njit(cache=True, nogil=True, inline="always")
def _f3(tab: np.ndarray, k: int, n0: int) -> np.ndarray:
    return carray(_f8_ptr(tab[k, 0]), (n0, tab[k, 2], tab[k, 3]))


@njit(cache=True, nogil=True, inline="always")
def _i1(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_i8_ptr(tab[k, 0]), (tab[k, 1],))


@njit(cache=True, nogil=True, inline="always")
def _i2(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_i8_ptr(tab[k, 0]), (tab[k, 1], tab[k, 2]))


@njit(cache=True, nogil=True, inline="always")
def _i3(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_i8_ptr(tab[k, 0]), (tab[k, 1], tab[k, 2], tab[k, 3]))


@njit(cache=True, nogil=True, inline="always")
def _s1(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_f4_ptr(tab[k, 0]), (tab[k, 1],))


@njit(cache=True, nogil=True, inline="always")
def _n1(tab: np.ndarray, k: int) -> np.ndarray:
    return carray(_i4_ptr(tab[k, 0]), (tab[k, 1],))


@njit(cache=True, nogil=True)
def _step_packed(tab: np.ndarray, ip: np.ndarray, fp: np.ndarray, row: int,
                 actions: np.ndarray, obs: np.ndarray, rewards: np.ndarray,
                 terminated: np.ndarray, truncated: np.ndarray, rec: np.ndarray,
                 elapsed: np.ndarray, done: np.ndarray) -> None:
    """:func:`_step_env` on the arrays of ``tab`` (rows: :data:`_SLOTS`; address, shape)
    and the scalars of ``ip`` (addresses of model and data, warning counters)."""
    pushes = ip[I_PUSHES] != 0
    # no push rows without pushes (the loop's test), as the env passes its empty defaults
    npush = tab[S_PUSH_XFRC, 1] if pushes else 0
    _step_env(_i1(tab, 0), ip[I_M], ip[I_D], ip, fp, row, actions,
              _f1(tab, 1), _f1(tab, 2), _f1(tab, 3), _f1(tab, 4), _f1(tab, 5), _f1(tab, 6),
              _f1(tab, 7), _f1(tab, 8), _f1(tab, 9), _i1(tab, 10), _f1(tab, 11),
              _f1(tab, 12), _f1(tab, 13), _f1(tab, 14), _f1(tab, 15), _f1(tab, 16),
              _f1(tab, 17), _f1(tab, 18), _f1(tab, 19), _f1(tab, 20), _f1(tab, 21),
              _i3(tab, 22), _f1(tab, 23), _f1(tab, 24), _i1(tab, 25), _f1(tab, 26),
              _f1(tab, 27), _f1(tab, 28), _f1(tab, 29), _f2(tab, 30), _f1(tab, 31),
              _f2(tab, 32), _i1(tab, 33), _f3(tab, 34, npush), _f1(tab, 35), _f1(tab, 36),
              _f1(tab, 37), _f1(tab, 38), _f1(tab, 39), ip[I_WARN_ADDR], ip[I_WARN_STRIDE],
              _i1(tab, 40), ip[I_WARNINGS0], _n1(tab, 41), _i1(tab, 42), _i1(tab, 43),
              _f1(tab, 44), _i1(tab, 45), _i1(tab, 46), _i1(tab, 47), _i2(tab, 48),
              _i1(tab, 49), _f1(tab, 50), _f1(tab, 51), _f1(tab, 52), _f1(tab, 53),
              _f1(tab, 54), _f1(tab, 55), _s1(tab, 56), _s1(tab, 57), _i1(tab, 58), obs,
              rewards, terminated, truncated, rec, elapsed, done)


def _table(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """The address and shape of each array of :data:`_SLOTS` (each checked: dtype, number of
    dimensions, C order: the views _step_packed rebuilds alias them)."""
    tab = np.zeros((len(_SLOTS), 4), dtype=np.int64)
    for k, (name, dtype, ndim) in enumerate(_SLOTS):
        a = arrays[name]
        if a.dtype != np.dtype(dtype) or a.ndim != ndim or not a.flags.c_contiguous:
            raise TypeError(f"{name}: expected a C-ordered {ndim}-d {dtype} array, got "
                            f"{a.dtype} {a.shape} {a.strides}")
        tab[k, 0] = a.ctypes.data
        tab[k, 1: 1 + ndim] = a.shape
    return tab


class Layout:
    """Columns of the per-env info record (one float64 row per env)."""

    def __init__(self, n_sides: int, n_feet: int, nu: int) -> None:
        widths = [1, 1, 1, 2, 2, 2 * n_sides, n_feet, n_sides, nu, 2, 1, 1, 1, 1, 1, len(TERMS)]
        self.starts = np.cumsum([0, *widths[:-1]]).astype(np.int64)
        self.py_starts: tuple[int, ...] = tuple(int(k) for k in self.starts)
        self.width = int(sum(widths))
        self.n_sides, self.n_feet, self.nu = n_sides, n_feet, nu


def supports(env: Any) -> bool:
    """Whether :func:`_step_env` steps ``env`` exactly as its own ``step``: the compiled loop
    is in use, nothing is drawn in step (``render_mode="human"`` renders there) and the class
    does not replace any part of the step."""
    if not AVAILABLE or not isinstance(env, base.BipedEnv):
        return False
    cls = type(env)
    for name in ("step", "_simulate", "_get_obs", "_info", "_fall_cause", "_check_action",
                 "_unstable", "_push_schedule", "_phase_one_hot", "normalized_reference"):
        if getattr(cls, name) is not getattr(base.BipedEnv, name):
            return False
    return env._step_loop is not None and env.render_mode != "human"


def _phase_tables(env: Any) -> tuple[np.ndarray, np.ndarray]:
    """Where each side's FSM phase code sits in the kernel's buffers ((0: iv, 1: log), index),
    and the observation slot (index into the robot's phase names) of each code: what the fast
    controller's ``leg_modes`` reads."""
    sides = env.biped.info.sides
    names = env._phase_names
    legs = [("left", "right").index(s) for s in sides]
    if env.robot == "seven_link":
        src = [(0, K.I7_LEG0 + k * K.I7_LEG_N + K.L7_PHASE) for k in legs]
        index = [names.index(str(p)) for p in PHASE_ORDER]
    else:
        src = [(1, k * K.LOG_N + K.LG_MODE) for k in legs]
        index = [names.index(m) for m in FIVE_LINK_MODES]
    return np.array(src, dtype=np.int64), np.array(index, dtype=np.int64)


class BatchStepper:
    """Steps one env of a batch through :func:`_step_packed` (:func:`_step_env` on a table
    of the env's arrays, bound once) into the batch's arrays.

    The bound views (MjData arrays, the controller's buffers, the terrain's surface) are
    re-bound when the env's data, controller or terrain profile object changes (a random
    terrain is a new profile at each reset); the settings (weights, ranges) are read at
    binding: :meth:`unbind` after changing an env's attributes."""

    def __init__(self, env: Any, layout: Layout) -> None:
        if not supports(env):
            raise ValueError("this env is stepped by its own step (see batchstep.supports)")
        self.env = env
        self.layout = layout
        self._bound: tuple[Any, ...] | None = None
        self._fns = np.array([steploop._MJ_STEP1, steploop._MJ_STEP2, steploop._MJ_SUBTREEVEL,
                              steploop._MJ_STEP, steploop._MJ_RNE_POST, _EXP, _POW],
                             dtype=np.int64)
        self._mode = {"torque": MODE_TORQUE, "residual": MODE_RESIDUAL,
                      "command": MODE_COMMAND}[env.action_mode]
        phys = env.physics
        self._fall_names = ("", "sim_unstable", "trunk_height", "trunk_pitch") + tuple(
            f"contact:{env.model.geom(g).name}" for g in range(env.model.ngeom))
        self._phase_cache: dict[tuple[float, ...], tuple[str, ...]] = {}
        self._foot_flags = np.zeros(phys.foot_geom_ids.size)  # 1.0: touching
        nu = env.model.nu
        self._torque = np.zeros(nu)
        self._square = np.zeros(max(env.frame_skip * nu, env.action_space.shape[0], nu))
        self._act = np.zeros(env.action_space.shape[0])
        self._offset = np.zeros(nu)
        self._in_loop = env._reference_in_loop
        self._timestep = float(env.model.opt.timestep)
        self._limit = 0
        self._residual_scale = env._residual_scale
        self._pushes = False
        self._warnings0 = 0
        self._warn_idx = np.array([int(w) for w in base._UNSTABLE_WARNINGS], dtype=np.int64)

    def _key(self) -> tuple[Any, ...]:
        env = self.env
        impl = env._reference.controller.impl if env._reference_in_loop else None
        return env.data, impl, env.biped.profile

    def unbind(self) -> None:
        self._bound = None

    def _pushes_idle(self, t0: float) -> bool:
        """Whether ``env._push_schedule(t0)`` would find no push acting at any physics step of
        this policy step and draw nothing (its 30 µs of Python per step skipped): every push
        ends before the first step's time or starts after the last's (``Push.active`` is
        ``time <= t < time + duration``), and the random push in flight ends after the last
        (``PushGenerator.active`` draws the next one once it has ended). The step times are
        the schedule's own sums."""
        env = self.env
        gen = env._pushes
        ts = self._timestep
        last = t0
        for _ in range(env.frame_skip - 1):
            last += ts
        current = gen._random
        if current is not None and last >= current.time + current.duration:
            return False
        for push in gen.schedule:
            if push.time <= last and t0 < push.time + push.duration:
                return False
        return current is None or not (current.time <= last
                                       and t0 < current.time + current.duration)

    def set_limit(self, max_episode_steps: int | None) -> None:
        """The batch's time limit (truncation after that many steps; None: none)."""
        self._limit = 0 if max_episode_steps is None else int(max_episode_steps)
        if self._bound is not None:
            self._ip[I_LIMIT] = self._limit

    def _bind(self) -> None:
        env = self.env
        data, impl, profile = key = self._key()
        phys = env.physics
        loop = env._step_loop
        loop._bind(data, impl)
        # (time, 15 kernel views, ref, ctrl, xfrc) as steploop binds them (empty kernel
        # views without the controller)
        a = loop._args
        ip = np.zeros(I_N, dtype=np.int64)
        ncon, contacts, stride, geom = steploop.contact_views(data)
        ip[I_ROBOT] = loop._robot
        ip[I_RESIDUAL] = loop._residual
        ip[I_MODE] = self._mode
        ip[I_IN_LOOP] = env._reference_in_loop
        ip[I_FRAME_SKIP] = env.frame_skip
        ip[I_EXCLUDE_X] = env._exclude_x_position
        ip[I_QPOS_X], ip[I_QPOS_Z], ip[I_QPOS_PITCH] = phys.qpos_x, phys.qpos_z, phys.qpos_pitch
        ip[I_DOF_X], ip[I_DOF_Z], ip[I_DOF_PITCH] = phys.dof_x, phys.dof_z, phys.dof_pitch
        ip[I_TERRAIN] = phys.terrain_geom
        ip[I_TRUNK] = phys.trunk_id
        ip[I_TARGET] = env._target_speed is not None
        ip[I_ACTION_RATE] = bool(env._action_rate_cost_weight)
        ip[I_STRIDE], ip[I_GEOM] = stride, geom
        ip[I_NPHASE] = len(env._phase_names)
        fp = np.zeros(F_N)
        fp[F_HIP_X], fp[F_HIP_Z] = phys._hip_rest[0], phys._hip_rest[2]
        fp[F_DT] = env.dt
        fp[F_HEIGHT_LO], fp[F_HEIGHT_HI] = env._healthy_height_range
        fp[F_PITCH_LO], fp[F_PITCH_HI] = env._healthy_pitch_range
        fp[F_X_LO], fp[F_X_HI] = env._x_inside
        fp[F_FORWARD_W] = env._forward_reward_weight
        fp[F_TARGET] = env._target_speed if env._target_speed is not None else 0.0
        fp[F_TOLERANCE] = env._speed_tolerance
        fp[F_HEALTHY] = env._healthy_reward
        fp[F_CTRL_W] = env._ctrl_cost_weight
        fp[F_RESIDUAL_W] = env._residual_cost_weight
        fp[F_FALL] = env._fall_penalty
        fp[F_ACTION_RATE_W] = env._action_rate_cost_weight
        grid = profile.grid
        fp[F_GRID_X_MIN], fp[F_GRID_SPACING] = grid.x_min, grid.spacing
        ip[I_LIMIT] = self._limit
        ip[I_WARNINGS0] = self._warnings0 = env._warnings0
        ip[I_PUSHES] = self._pushes = env._pushes.enabled
        fp[F_RESIDUAL_SCALE] = self._residual_scale = env._residual_scale
        self._ip, self._fp = ip, fp
        command = env._action_mode == "command"
        phase_src, phase_index = _phase_tables(env)
        warn = data.warning.number  # a strided view: (lastinfo, number) pairs
        ip[I_M], ip[I_D] = env.model._address, data._address
        ip[I_WARN_ADDR], ip[I_WARN_STRIDE] = warn.ctypes.data, warn.strides[0]
        kernel = dict(zip(("time", "kqpos", "kqvel", "sensordata", "site_xpos", "xanchor",
                           "xaxis", "ksubtree_com", "ksubtree_linvel", "chain", "ctrlrange",
                           "p", "iv", "fv", "geo", "log", "ref"), a[:17], strict=True))
        arrays = {
            "fns": self._fns, "act": self._act, "last_action": env._last_action,
            "offset": self._offset, "center": env._ctrl_center, "scale": env._ctrl_scale,
            "lo": env._ctrl_low, "hi": env._ctrl_high, "square": self._square,
            "torque": self._torque,
            "command_slots": env._command_slots if command else steploop._EMPTY_INT,
            "command_nominal": env._command_nominal if command else steploop._EMPTY,
            "command_bounds": env._command_bounds if command else steploop._EMPTY,
            **kernel, "applied": env._applied, "ctrl": a[17], "xfrc": a[18],
            "push_bodies": env._push_body_array, "push_xfrc": env._push_steps,
            "qpos": data.qpos, "qvel": data.qvel, "subtree_com": data.subtree_com.reshape(-1),
            "subtree_linvel": data.subtree_linvel.reshape(-1),
            "cfrc_ext": data.cfrc_ext.reshape(-1), "warn_idx": self._warn_idx,
            "ncon": ncon, "contacts": contacts,
            "foot_slot": phys._foot_slot.astype(np.int64), "foot_flags": self._foot_flags,
            "foot_bodies": phys._foot_bodies.astype(np.int64),
            "joint_qpos": phys.joint_qpos.astype(np.int64),
            "joint_dof": phys.joint_dof.astype(np.int64), "phase_src": phase_src,
            "phase_index": phase_index, "reference_ctrl": env._reference_ctrl,
            "push_force": env._push_force, "surface": profile.surface, "xs": profile.xs,
            "scan_offsets": env._scan_offsets, "obs_buf": env._obs_buf,
            "obs_low": env._obs_low, "obs_high": env._obs_high, "layout": self.layout.starts,
        }
        self._tab = _table(arrays)
        self._arrays = arrays  # the table's addresses point into these: keep them alive
        self._bound = key

    def step(self, row: int, actions: np.ndarray, obs: np.ndarray, rewards: np.ndarray,
             terminated: np.ndarray, truncated: np.ndarray, rec: np.ndarray,
             elapsed: np.ndarray, done: np.ndarray) -> int:
        """Step the env on ``actions[row]`` (float64, checked) into row ``row`` of the arrays
        (``_step_env``'s); returns the number of MuJoCo warnings issued
        (``info["mujoco_warnings"]``)."""
        env = self.env
        if env._closed:
            env._check_open("step")
        bound = self._bound
        impl = env._reference.controller.impl if self._in_loop else None
        if (bound is None or bound[0] is not env.data or bound[1] is not impl
                or bound[2] is not env.biped.profile):
            self._bind()
        ip = self._ip
        scale = env._residual_scale
        if scale != self._residual_scale:  # a ramp changes it
            self._fp[F_RESIDUAL_SCALE] = self._residual_scale = scale
        pushes = env._pushes.enabled
        if pushes:
            t0 = float(env.data.time)
            if self._pushes_idle(t0):
                # what _push_schedule leaves when no push acts and none is drawn
                env._push_steps[...] = 0.0
                env._push_force[...] = 0.0
            else:  # into the env's own push buffers (the table's push rows)
                env._push_schedule(t0)
        if pushes != self._pushes:
            ip[I_PUSHES] = self._pushes = pushes
        if env._warnings0 != self._warnings0:
            ip[I_WARNINGS0] = self._warnings0 = env._warnings0
        warnings = base._MUJOCO_WARNINGS
        before = warnings.n
        # looked up at call time, so a profile can time the GIL-free call in place
        _step_packed(self._tab, ip, self._fp, row, actions, obs, rewards, terminated,
                     truncated, rec, elapsed, done)
        if impl is not None:
            env._reference._phases = ()  # what Reference.stepped does
            impl._dirty = True
        return warnings.n - before

    # --- the info, from the record -------------------------------------------------------
    def phases(self, codes: tuple[float, ...]) -> tuple[str, ...]:
        """``info["phases"]`` from the record's phase codes (one tuple object per code pair)."""
        if not self._in_loop:
            return ()
        names = self._phase_cache.get(codes)
        if names is None:
            names = self._phase_cache[codes] = tuple(self.env._phase_names[int(k)]
                                                     for k in codes)
        return names

    def info(self, r: np.ndarray, warnings: int) -> dict[str, Any]:
        """The env's step info from its record row ``r`` (what ``BipedEnv.step`` returns):
        one copy of the row, the arrays views of it, the scalars from one ``tolist``."""
        lay = self.layout
        (t_time, t_x, t_xvel, t_com, t_comvel, t_grf, t_feet, t_phases, t_ref, t_push,
         t_active, t_fall, t_unstable, t_end, _, t_terms) = lay.py_starts
        ns, nf, nu = lay.n_sides, lay.n_feet, lay.nu
        row = r.copy()
        v = row.tolist()
        unstable = bool(v[t_unstable])
        info: dict[str, Any] = {
            "time": v[t_time],
            "x_position": row[t_x],  # np.float64, as BipedPhysics.hip_x
            # np.float64 where the single env's is (a difference of hip_x values)
            "x_velocity": v[t_xvel] if unstable else row[t_xvel],
            "com": row[t_com: t_com + 2],
            "com_velocity": row[t_comvel: t_comvel + 2],
            "grf": row[t_grf: t_grf + 2 * ns].reshape(ns, 2),
            "foot_contacts": row[t_feet: t_feet + nf].astype(np.bool_),  # 0.0 / 1.0
            "phases": self.phases(tuple(v[t_phases: t_phases + ns])),
            "reference_torques": row[t_ref: t_ref + nu],
            "push_active": bool(v[t_active]),
            "push_force": row[t_push: t_push + 2],
            "fall": self._fall_names[int(v[t_fall])],
            "sim_unstable": unstable,
            "terrain_end": bool(v[t_end]),
            "mujoco_warnings": warnings,
        }
        for k, name in enumerate(TERMS):
            info[name] = v[t_terms + k]
        if not unstable and self.env._target_speed is None:
            info["reward_forward"] = row[t_terms]  # weight x np.float64 velocity
        return info

    def sync(self) -> None:
        """Give the env the contact scan and trunk height its own step would have left (its
        Python state, what ``_get_obs``, ``_info`` and copies read): both are functions of the
        MjData the step left, which the kernel's read-outs do not change."""
        env = self.env
        env._contacts = env.physics.scan_contacts(forces=False)
        env._trunk_height = env.physics.trunk_height()


def batched_info(steppers: list[BatchStepper], rec: np.ndarray,
                 warnings: list[int]) -> dict[str, Any]:
    """Gymnasium's batched info of a step in which every env was stepped by its stepper
    (what ``VectorEnv._add_info`` builds from the single infos: an array per key, the same
    dtypes, a mask ``"_" + key`` of all True)."""
    lay = steppers[0].layout
    (t_time, t_x, t_xvel, t_com, t_comvel, t_grf, t_feet, t_phases, t_ref, t_push,
     t_active, t_fall, t_unstable, t_end, _, t_terms) = lay.py_starts
    n = rec.shape[0]
    ns, nf, nu = lay.n_sides, lay.n_feet, lay.nu
    fall = np.empty(n, dtype=object)
    phases = np.empty(n, dtype=object)
    codes = rec[:, t_phases: t_phases + ns].tolist()
    falls = rec[:, t_fall].tolist()
    for i, st in enumerate(steppers):
        fall[i] = st._fall_names[int(falls[i])]
        phases[i] = st.phases(tuple(codes[i]))
    # one copy of the records in column order: each scalar key's array one row of it
    cols = np.ascontiguousarray(rec.T)
    flags = cols != 0.0
    info: dict[str, Any] = {
        "time": cols[t_time],
        "x_position": cols[t_x],
        "x_velocity": cols[t_xvel],
        "com": rec[:, t_com: t_com + 2].copy(),
        "com_velocity": rec[:, t_comvel: t_comvel + 2].copy(),
        "grf": rec[:, t_grf: t_grf + 2 * ns].reshape(n, ns, 2).copy(),
        "foot_contacts": rec[:, t_feet: t_feet + nf].astype(np.bool_),  # 0.0 / 1.0
        "phases": phases,
        "reference_torques": rec[:, t_ref: t_ref + nu].copy(),
        "push_active": flags[t_active],
        "push_force": rec[:, t_push: t_push + 2].copy(),
        "fall": fall,
        "sim_unstable": flags[t_unstable],
        "terrain_end": flags[t_end],
        "mujoco_warnings": np.array(warnings, dtype=int),
    }
    for k, name in enumerate(TERMS):
        info[name] = cols[t_terms + k]
    masks = np.ones((len(info), n), dtype=np.bool_)
    out: dict[str, Any] = {}
    for k, (key, value) in enumerate(info.items()):
        out[key] = value
        out["_" + key] = masks[k]
    return out

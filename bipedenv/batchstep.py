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
:class:`InfoDraft`).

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
from llvmlite import ir
from numba import carray, njit, types
from numba.core.extending import intrinsic

from bipedenv import steploop
from bipedenv.controllers import five_link, numba_cache, seven_link
from bipedenv.controllers import kernels as K
from bipedenv.controllers.fsm import FIVE_LINK_MODES, PHASE_ORDER
from bipedenv.controllers.legs import hold_still_rates, model_names
from bipedenv.envs import base
from bipedenv.envs.reference import Reference
from bipedenv.steploop import call_d_d, call_dd_d, call_md, load_i32

__all__ = ["AVAILABLE", "BatchStepper", "InfoDraft", "Layout", "interp", "pairwise_sum",
           "supports", "supports_reset"]

_EXP = steploop.c_function("exp") if steploop.AVAILABLE else 0
_POW = steploop.c_function("pow") if steploop.AVAILABLE else 0
AVAILABLE = steploop.CONTACTS_AVAILABLE and bool(_EXP and _POW)
# the autoreset's C functions: MuJoCo's, and libm's acos and cos (math.acos's and math.cos's)
_RESET_FNS = ({name: steploop._address(steploop._LIB, name)
               for name in ("mj_resetData", "mj_forward", "mj_kinematics", "mj_jacSite")}
              if AVAILABLE else {})
if AVAILABLE:
    _RESET_FNS.update(acos=steploop.c_function("acos"), cos=steploop.c_function("cos"))
_RESET_AVAILABLE = AVAILABLE and all(_RESET_FNS.values())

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
def _scan_contacts(ip: np.ndarray, ncon: np.ndarray, contacts: np.ndarray,
                   foot_slot: np.ndarray, foot_flags: np.ndarray) -> int:
    """``physics._scan_flags`` on mjData's contact list: ``foot_flags`` (1.0: that foot geom
    touches the terrain) and the first other geom touching it (-1: none)."""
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
    return other


@njit(cache=True, nogil=True)
def _observe(ip: np.ndarray, fp: np.ndarray, in_loop: bool, mode: int, hip_x: float,
             trunk_height: float, pitch: float, ground: float, qpos: np.ndarray,
             qvel: np.ndarray, joint_qpos: np.ndarray, joint_dof: np.ndarray,
             foot_flags: np.ndarray, phase_src: np.ndarray, phase_index: np.ndarray,
             iv: np.ndarray, log: np.ndarray, reference_ctrl: np.ndarray, center: np.ndarray,
             scale: np.ndarray, surface: np.ndarray, xs: np.ndarray, scan_offsets: np.ndarray,
             obs_buf: np.ndarray, obs_low: np.ndarray, obs_high: np.ndarray,
             out: np.ndarray) -> None:
    """``BipedEnv._get_obs`` into ``out`` (float32), through ``obs_buf`` (float64)."""
    nu = center.size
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
    for k in range(obs_buf.size):
        v = obs_buf[k]
        if v != v:  # np.nan_to_num(nan=0.0), infinities kept
            v = 0.0
            obs_buf[k] = v
        v = v if v >= obs_low[k] else np.float64(obs_low[k])
        f = np.float32(v)
        out[k] = f if f <= obs_high[k] else obs_high[k]


@njit(cache=True, nogil=True)
def _read_info(fns: np.ndarray, m: int, d: int, ip: np.ndarray, in_loop: bool, hip_x: float,
               x_velocity: float, time: np.ndarray, subtree_com: np.ndarray,
               subtree_linvel: np.ndarray, cfrc_ext: np.ndarray, foot_bodies: np.ndarray,
               foot_flags: np.ndarray, phase_src: np.ndarray, phase_index: np.ndarray,
               iv: np.ndarray, log: np.ndarray, reference_ctrl: np.ndarray,
               push_force: np.ndarray, layout: np.ndarray, r: np.ndarray) -> None:
    """The state read-outs of ``BipedEnv._info`` into record row ``r`` (time to push_active),
    with its MuJoCo calls (``mj_subtreeVel``, ``mj_rnePostConstraint``) in its order."""
    nsides = phase_src.shape[0]
    nu = reference_ctrl.size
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
    other = _scan_contacts(ip, ncon, contacts, foot_slot, foot_flags)
    hip_x = qpos[qx] + fp[F_HIP_X]
    ground = _height_at(hip_x, surface, fp[F_GRID_X_MIN], fp[F_GRID_SPACING])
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
    _observe(ip, fp, in_loop, mode, hip_x, trunk_height, pitch, ground, qpos, qvel, joint_qpos,
             joint_dof, foot_flags, phase_src, phase_index, iv, log, reference_ctrl, center,
             scale, surface, xs, scan_offsets, obs_buf, obs_low, obs_high, obs[row])
    # --- info (BipedEnv._info), the same MuJoCo calls in the same order
    r = rec[row]
    _read_info(fns, m, d, ip, in_loop, hip_x, x_velocity, time, subtree_com, subtree_linvel,
               cfrc_ext, foot_bodies, foot_flags, phase_src, phase_index, iv, log,
               reference_ctrl, push_force, layout, r)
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
(S_FNS, S_CENTER, S_SCALE, S_TIME, S_IV, S_LOG, S_QPOS, S_QVEL, S_SUBTREE_COM,
 S_SUBTREE_LINVEL, S_CFRC_EXT, S_NCON, S_CONTACTS, S_FOOT_SLOT, S_FOOT_FLAGS, S_FOOT_BODIES,
 S_JOINT_QPOS, S_JOINT_DOF, S_PHASE_SRC, S_PHASE_INDEX, S_REFERENCE_CTRL, S_PUSH_FORCE,
 S_SURFACE, S_XS, S_SCAN_OFFSETS, S_OBS_BUF, S_OBS_LOW, S_OBS_HIGH, S_LAYOUT) = (
    _SLOT[n] for n in ("fns", "center", "scale", "time", "iv", "log", "qpos", "qvel",
                       "subtree_com", "subtree_linvel", "cfrc_ext", "ncon", "contacts",
                       "foot_slot", "foot_flags", "foot_bodies", "joint_qpos", "joint_dof",
                       "phase_src", "phase_index", "reference_ctrl", "push_force", "surface",
                       "xs", "scan_offsets", "obs_buf", "obs_low", "obs_high", "layout"))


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



@njit(cache=True)
def finite_into(src: np.ndarray, out: np.ndarray) -> bool:
    """``out[...] = src`` (a batch's actions into the float64 rows the steps read); whether
    every value is finite (what ``np.isfinite(src).all()`` and a float64 copy take three
    numpy calls for)."""
    ok = True
    for i in range(src.shape[0]):
        for j in range(src.shape[1]):
            v = np.float64(src[i, j])
            out[i, j] = v
            if not math.isfinite(v):
                ok = False
    return ok


# --- the autoreset: BipedEnv.reset (no seed) as two compiled calls -----------------------
# What MujocoEnv.reset -> BipedEnv.reset_model -> Reference.set_initial_state do for a gait
# start on fixed terrain without randomisation or the reference in the loop, in their order:
# the draws stay Python (the env's generator; draw_initial_state, the noise), so does the
# stance hold's linear algebra (numpy's BLAS and LAPACK: hold_still_rates), between the two
# calls. Rows of the start settings (one per stance side):
(R_Q_ROOTX, R_Q_ROOTZ, R_Q_ROOTY, R_Q_ST_HIP, R_Q_ST_KNEE, R_Q_ST_ANKLE, R_Q_SW_HIP,
 R_Q_SW_KNEE, R_Q_SW_ANKLE, R_D_ROOTX, R_D_ROOTZ, R_D_ROOTY, R_D_SW_HIP, R_D_SW_KNEE,
 R_D_ST_HIP, R_D_ST_KNEE, R_D_ST_ANKLE, R_SITE, R_HEEL, R_TOE, R_SEVEN, R_JAC, R_N) = range(23)
(RF_LINK, RF_RADIUS, RF_BODY_X, RF_BODY_Z, RF_SWING_ANKLE, RF_N) = range(6)
# values of draw_initial_state
(V_SPEED, V_PSI_ST, V_L_ST, V_PSI_SW, V_L_SW, V_PITCH, V_VZ, V_PITCH_RATE, V_SW_HIP,
 V_SW_KNEE) = range(10)
# the reset's C functions (rf)
RF_RESET, RF_FORWARD, RF_KINEMATICS, RF_JAC_SITE, RF_ACOS, RF_COS = range(6)


@intrinsic
def _call_jac_site(typingctx, fn, m, d, jacp, site):  # type: ignore[no-untyped-def]
    """``mj_jacSite(m, d, jacp, NULL, site)`` from integer addresses."""
    sig = types.void(types.int64, types.int64, types.int64, types.int64, types.int64)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        fn_addr, m_addr, d_addr, jac_addr, site_id = args
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr, ptr, ir.IntType(32)])
        builder.call(builder.inttoptr(fn_addr, fnty.as_pointer()),
                     [builder.inttoptr(m_addr, ptr), builder.inttoptr(d_addr, ptr),
                      builder.inttoptr(jac_addr, ptr), ir.Constant(ptr, None),
                      builder.trunc(site_id, ir.IntType(32))])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True, nogil=True)
def _leg_ik(psi: float, length: float, link: float, pitch: float,
            acos: int) -> tuple[float, float]:
    """``legs.leg_ik`` (libm's ``acos``, the one ``math.acos`` calls)."""
    x = length / (2.0 * link)
    ratio = x if x < 1.0 else 1.0  # min(1.0, x)
    half_bend = call_d_d(acos, ratio)
    knee = -2.0 * half_bend
    femur_abs = psi + half_bend
    return femur_abs - pitch, knee


@njit(cache=True, nogil=True)
def _start_place(rf: np.ndarray, m: int, d: int, sip: np.ndarray, sfp: np.ndarray,
                 ground: float, v: np.ndarray, qpos: np.ndarray, qvel: np.ndarray,
                 geom_xpos: np.ndarray, jac: np.ndarray) -> None:
    """MujocoEnv.reset's ``mj_resetData`` and ``set_initial_state`` (either robot's) up to
    the stance hold: the pose, the root and swing rates, ``mj_forward``, and the hold point's
    Jacobian into ``jac`` (3 x nv, as ``hold_point_still`` fills it)."""
    call_md(rf[RF_RESET], m, d)  # MujocoEnv.reset
    call_md(rf[RF_RESET], m, d)  # set_initial_state's own
    pitch = v[V_PITCH]
    if sip[R_SEVEN] == 0:
        qpos[sip[R_Q_ROOTX]] = -sfp[RF_BODY_X]
        hip_z = ground + sfp[RF_RADIUS] + v[V_L_ST] * call_d_d(rf[RF_COS], v[V_PSI_ST])
        qpos[sip[R_Q_ROOTZ]] = hip_z - sfp[RF_BODY_Z]
        qpos[sip[R_Q_ROOTY]] = pitch
    else:
        qpos[sip[R_Q_ROOTX]] = 0.0
        qpos[sip[R_Q_ROOTY]] = pitch
    hip, knee = _leg_ik(v[V_PSI_ST], v[V_L_ST], sfp[RF_LINK], pitch, rf[RF_ACOS])
    qpos[sip[R_Q_ST_HIP]] = hip
    qpos[sip[R_Q_ST_KNEE]] = knee
    hip, knee = _leg_ik(v[V_PSI_SW], v[V_L_SW], sfp[RF_LINK], pitch, rf[RF_ACOS])
    qpos[sip[R_Q_SW_HIP]] = hip
    qpos[sip[R_Q_SW_KNEE]] = knee
    if sip[R_SEVEN] != 0:
        # stance foot flat, swing ankle at q_a^sw; lowered until heel or toe touches
        qpos[sip[R_Q_ST_ANKLE]] = -(pitch + qpos[sip[R_Q_ST_HIP]] + qpos[sip[R_Q_ST_KNEE]])
        qpos[sip[R_Q_SW_ANKLE]] = sfp[RF_SWING_ANKLE]
        call_md(rf[RF_KINEMATICS], m, d)
        heel = geom_xpos[3 * sip[R_HEEL] + 2]
        toe = geom_xpos[3 * sip[R_TOE] + 2]
        lowest = toe if toe < heel else heel  # min(heel, toe)
        z = sip[R_Q_ROOTZ]
        qpos[z] = qpos[z] + (ground + sfp[RF_RADIUS] - lowest)
    qvel[sip[R_D_ROOTX]] = v[V_SPEED]  # legs.set_root_swing_rates
    qvel[sip[R_D_ROOTZ]] = v[V_VZ]
    qvel[sip[R_D_ROOTY]] = v[V_PITCH_RATE]
    qvel[sip[R_D_SW_HIP]] = v[V_SW_HIP]
    qvel[sip[R_D_SW_KNEE]] = v[V_SW_KNEE]
    call_md(rf[RF_FORWARD], m, d)
    for k in range(jac.size):
        jac[k] = 0.0
    _call_jac_site(rf[RF_JAC_SITE], m, d, sip[R_JAC], sip[R_SITE])



@njit(cache=True, nogil=True)
def _reset_packed(tab: np.ndarray, ip: np.ndarray, fp: np.ndarray, row: int, rf: np.ndarray,
                  sip: np.ndarray, v: np.ndarray, noise_q: np.ndarray, noise_v: np.ndarray,
                  obs: np.ndarray, rec: np.ndarray) -> None:
    """The rest of the reset after the stance hold (``set_initial_state``'s last lines, the
    reset noise, ``mj_forward``), then ``BipedEnv``'s contact scan, trunk height, observation
    into ``obs[row]`` and the reset info's numbers into ``rec[row]``."""
    m, d = ip[I_M], ip[I_D]
    qpos, qvel = _f1(tab, S_QPOS), _f1(tab, S_QVEL)
    if sip[R_SEVEN] != 0:  # the stance ankle's rate keeps the foot flat
        qvel[sip[R_D_ST_ANKLE]] = -(v[V_PITCH_RATE] + qvel[sip[R_D_ST_HIP]]
                                    + qvel[sip[R_D_ST_KNEE]])
    call_md(rf[RF_FORWARD], m, d)  # set_initial_state's last
    joint_qpos = _i1(tab, S_JOINT_QPOS)
    for k in range(noise_q.size):  # reset_model's noise
        qpos[joint_qpos[k]] = qpos[joint_qpos[k]] + noise_q[k]
    for k in range(noise_v.size):
        qvel[k] = qvel[k] + noise_v[k]
    call_md(rf[RF_FORWARD], m, d)
    foot_flags = _f1(tab, S_FOOT_FLAGS)
    _scan_contacts(ip, _n1(tab, S_NCON), _i1(tab, S_CONTACTS), _i1(tab, S_FOOT_SLOT),
                   foot_flags)
    surface = _f1(tab, S_SURFACE)
    hip_x = qpos[ip[I_QPOS_X]] + fp[F_HIP_X]
    ground = _height_at(hip_x, surface, fp[F_GRID_X_MIN], fp[F_GRID_SPACING])
    trunk_height = (qpos[ip[I_QPOS_Z]] + fp[F_HIP_Z]) - ground
    pitch = qpos[ip[I_QPOS_PITCH]]
    phase_src, phase_index = _i2(tab, S_PHASE_SRC), _i1(tab, S_PHASE_INDEX)
    iv, log = _i1(tab, S_IV), _f1(tab, S_LOG)
    reference_ctrl = _f1(tab, S_REFERENCE_CTRL)
    _observe(ip, fp, False, MODE_TORQUE, hip_x, trunk_height, pitch, ground, qpos, qvel,
             joint_qpos, _i1(tab, S_JOINT_DOF), foot_flags, phase_src, phase_index, iv, log,
             reference_ctrl, _f1(tab, S_CENTER), _f1(tab, S_SCALE), surface, _f1(tab, S_XS),
             _f1(tab, S_SCAN_OFFSETS), _f1(tab, S_OBS_BUF), _s1(tab, S_OBS_LOW),
             _s1(tab, S_OBS_HIGH), obs[row])
    layout = _i1(tab, S_LAYOUT)
    r = rec[row]
    _read_info(_i1(tab, S_FNS), m, d, ip, False, hip_x, 0.0, _f1(tab, S_TIME),
               _f1(tab, S_SUBTREE_COM), _f1(tab, S_SUBTREE_LINVEL), _f1(tab, S_CFRC_EXT),
               _i1(tab, S_FOOT_BODIES), foot_flags, phase_src, phase_index, iv, log,
               reference_ctrl, _f1(tab, S_PUSH_FORCE), layout, r)
    r[layout[L_FALL]] = FALL_NONE
    r[layout[L_UNSTABLE]] = 0.0
    r[layout[L_TERRAIN_END]] = 0.0
    r[layout[L_TRUNK_HEIGHT]] = trunk_height
    c = layout[L_TERMS]
    for k in range(len(TERMS)):
        r[c + k] = 0.0


def supports_reset(env: Any) -> bool:
    """Whether :meth:`BatchStepper.reset` reproduces ``env.reset()`` (no seed, no options):
    a gait start on fixed terrain, no domain randomisation, the reference not in the loop
    (torque mode), no renderer, none of the reset's methods overridden."""
    cls = type(env)
    for name in ("reset", "reset_model", "_get_reset_info", "_info", "_get_obs",
                 "_warning_count"):
        if getattr(cls, name) is not getattr(base.BipedEnv, name):
            return False
    return (type(env._reference).set_initial_state is Reference.set_initial_state
            and env._initial_state == "gait" and not env._terrain.is_random
            and not env._randomization.enabled and not env._reference_in_loop
            and env.render_mode is None and env.robot in _START_MODULES)


_START_MODULES = {"five_link": five_link, "seven_link": seven_link}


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


_FALL_TABLES: dict[tuple[str, ...], np.ndarray] = {}


def _fall_table(names: tuple[str, ...]) -> np.ndarray:
    """``names`` as an object array, one per distinct tuple (envs of one model share it)."""
    table = _FALL_TABLES.get(names)
    if table is None:
        table = _FALL_TABLES[names] = np.array(names, dtype=object)
    return table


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
        self._fall_table = _fall_table(self._fall_names)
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
        self.resets = _RESET_AVAILABLE and supports_reset(env)
        if self.resets:
            self._init_reset()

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

    def _ensure_bound(self, impl: Any) -> None:
        """Re-bind when the env's data, controller (``impl``) or terrain profile changed."""
        bound, env = self._bound, self.env
        if (bound is None or bound[0] is not env.data or bound[1] is not impl
                or bound[2] is not env.biped.profile):
            self._bind()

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
        impl = env._reference.controller.impl if self._in_loop else None
        self._ensure_bound(impl)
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

    # --- the autoreset ---------------------------------------------------------------------
    def _init_reset(self) -> None:
        """The start settings of each stance side (``_start_place``'s rows: addresses, the
        model's link lengths and radii as ``set_initial_state`` reads them)."""
        env = self.env
        model, robot = env.model, env.robot
        names = model_names(model)
        q, dof = names.qpos, names.dof
        seven = robot == "seven_link"
        self._draw = _START_MODULES[robot].draw_initial_state
        self._jac = np.zeros((3, model.nv))
        self._rf = np.array([_RESET_FNS[n] for n in ("mj_resetData", "mj_forward",
                                                     "mj_kinematics", "mj_jacSite", "acos",
                                                     "cos")], dtype=np.int64)
        self._sip, self._sfp, self._leg = [], [], []
        for stance in ("left", "right"):  # both robots' SIDES
            swing = "right" if stance == "left" else "left"
            ip = np.zeros(R_N, dtype=np.int64)
            fp = np.zeros(RF_N)
            ip[R_Q_ROOTX], ip[R_Q_ROOTZ], ip[R_Q_ROOTY] = q["rootx"], q["rootz"], q["rooty"]
            ip[R_D_ROOTX], ip[R_D_ROOTZ], ip[R_D_ROOTY] = dof["rootx"], dof["rootz"], dof["rooty"]
            ip[R_Q_ST_HIP], ip[R_Q_ST_KNEE] = q[f"{stance}_hip"], q[f"{stance}_knee"]
            ip[R_Q_SW_HIP], ip[R_Q_SW_KNEE] = q[f"{swing}_hip"], q[f"{swing}_knee"]
            ip[R_D_SW_HIP], ip[R_D_SW_KNEE] = dof[f"{swing}_hip"], dof[f"{swing}_knee"]
            ip[R_D_ST_HIP], ip[R_D_ST_KNEE] = dof[f"{stance}_hip"], dof[f"{stance}_knee"]
            ip[R_SEVEN] = seven
            ip[R_JAC] = self._jac.ctypes.data
            fp[RF_LINK] = float(np.linalg.norm(model.body_pos[names.body[f"{stance}_shin"]]))
            if seven:
                ip[R_Q_ST_ANKLE], ip[R_Q_SW_ANKLE] = q[f"{stance}_ankle"], q[f"{swing}_ankle"]
                ip[R_D_ST_ANKLE] = dof[f"{stance}_ankle"]
                ip[R_SITE] = names.site[f"{stance}_ankle"]
                ip[R_HEEL], ip[R_TOE] = names.geom[f"{stance}_heel"], names.geom[f"{stance}_toe"]
                fp[RF_RADIUS] = float(model.geom_size[ip[R_HEEL], 0])
                fp[RF_SWING_ANKLE] = math.pi / 6  # set_initial_state's default swing_ankle
            else:
                ip[R_SITE] = names.site[f"{stance}_foot"]
                fp[RF_RADIUS] = float(model.geom_size[names.geom[f"{stance}_foot"], 0])
                trunk = model.body_pos[names.body["trunk"]]
                fp[RF_BODY_X], fp[RF_BODY_Z] = float(trunk[0]), float(trunk[2])
            self._sip.append(ip)
            self._sfp.append(fp)
            self._leg.append(np.array([ip[R_D_ST_HIP], ip[R_D_ST_KNEE]], dtype=np.intp))
        self._nj = env.physics.joint_qpos.size

    def reset(self, row: int, obs: np.ndarray, rec: np.ndarray) -> None:
        """``env.reset()`` (no seed, no options; only where :attr:`resets`): the same draws
        from the env's generator and the same MjData, the observation into ``obs[row]`` and
        the reset info's numbers into ``rec[row]`` (:meth:`reset_info` builds the info). The
        env's contact scan and trunk height are left behind its MjData (:meth:`sync`)."""
        env = self.env
        env._check_open("reset")
        self._ensure_bound(None)  # resets only without the reference in the loop
        model, data, rng = env.model, env.data, env.np_random
        stance, values = self._draw(rng)
        side = 0 if stance == "left" else 1
        noise = env._reset_noise_scale
        if noise > 0:
            noise_q = rng.uniform(-noise, noise, self._nj)
            noise_v = rng.uniform(-noise, noise, model.nv)
        else:
            noise_q = noise_v = steploop._EMPTY
        v = np.array(values)
        sip = self._sip[side]
        m, d = model._address, data._address
        _start_place(self._rf, m, d, sip, self._sfp[side], float(env.biped.height_at(0.0)), v,
                     data.qpos, data.qvel, data.geom_xpos.reshape(-1), self._jac.reshape(-1))
        hold_still_rates(self._jac, data.qvel, self._leg[side])
        env._push_force[:] = 0.0  # as reset_model leaves it (the info reads it)
        _reset_packed(self._tab, self._ip, self._fp, row, self._rf, sip, v, noise_q, noise_v,
                      obs, rec)
        env._pushes.reset(rng)
        env._last_action[:] = 0.0
        env._warnings0 = env._warning_count()

    def reset_info(self, r: np.ndarray) -> dict[str, Any]:
        """``BipedEnv._get_reset_info()`` from a reset's record row ``r``."""
        lay = self.layout
        (t_time, t_x, _, t_com, t_comvel, t_grf, t_feet, _, t_ref, t_push, *_) = lay.py_starts
        ns, nf, nu = lay.n_sides, lay.n_feet, lay.nu
        row = r.copy()
        v = row.tolist()
        return {
            "time": v[t_time],
            "x_position": v[t_x],
            "x_velocity": 0.0,
            "com": row[t_com: t_com + 2],
            "com_velocity": row[t_comvel: t_comvel + 2],
            "grf": row[t_grf: t_grf + 2 * ns].reshape(ns, 2),
            "foot_contacts": row[t_feet: t_feet + nf].astype(np.bool_),
            "phases": (),
            "reference_torques": row[t_ref: t_ref + nu],
            "push_active": False,
            "push_force": row[t_push: t_push + 2],
            "fall": "",
            "sim_unstable": False,
            "terrain_end": False,
            "mujoco_warnings": 0,
        }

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


class InfoDraft:
    """Gymnasium's batched info of a batch step of compiled steps, before its values: every
    array allocated (views of one record buffer, and of its ``!= 0`` flags) and the dict
    built, so that :meth:`fill` is a handful of numpy calls. The batched env drafts it in
    the tail of a batch step, on the thread that runs out of envs first while another is
    still in its GIL-free step (``BipedVectorEnv._step_all``)."""

    def __init__(self, steppers: list[BatchStepper], n: int) -> None:
        first = steppers[0]
        lay = first.layout
        (t_time, t_x, t_xvel, t_com, t_comvel, t_grf, t_feet, t_phases, t_ref, t_push,
         t_active, t_fall, t_unstable, t_end, _, t_terms) = lay.py_starts
        ns, nf, nu = lay.n_sides, lay.n_feet, lay.nu
        self._steppers = steppers
        self._t_fall, self._t_phases, self._ns = t_fall, t_phases, ns
        self._table = (first._fall_table if all(st._fall_table is first._fall_table
                                                for st in steppers) else None)
        self._in_loop = any(st._in_loop for st in steppers)
        self.rows = rows = np.empty((n, lay.width))
        cols = rows.T
        self.flags = flags = np.empty((lay.width, n), dtype=np.bool_)
        self.fall = np.empty(n, dtype=object)
        self.phases = np.empty(n, dtype=object)
        if not self._in_loop:
            self.phases[:] = _no_phases(n)  # () for each env, element by element
        self.warnings = np.empty(n, dtype=int)
        values = [
            cols[t_time], cols[t_x], cols[t_xvel], rows[:, t_com: t_com + 2],
            rows[:, t_comvel: t_comvel + 2], rows[:, t_grf: t_grf + 2 * ns].reshape(n, ns, 2),
            flags[t_feet: t_feet + nf].T, self.phases, rows[:, t_ref: t_ref + nu],
            flags[t_active], rows[:, t_push: t_push + 2], self.fall, flags[t_unstable],
            flags[t_end], self.warnings, *cols[t_terms: t_terms + len(TERMS)]]
        self.masks = masks = np.ones((len(values), n), dtype=np.bool_)
        self._terms = len(values) - len(TERMS)
        self.info: dict[str, Any] = {}
        for key, mask_key, value, mask in zip(_INFO_KEYS, _MASK_KEYS, values, masks,
                                              strict=True):
            self.info[key] = value
            self.info[mask_key] = mask

    def fill(self, rec: np.ndarray, warnings: list[int],
             resets: np.ndarray | None = None) -> dict[str, Any]:
        """The info of records ``rec`` and warning counts ``warnings`` (``resets``: the rows of
        compiled resets, whose reward terms are zero and masked off, as ``_add_info`` leaves
        the keys a reset info lacks). A draft is filled once."""
        rows = self.rows
        np.copyto(rows, rec)
        np.not_equal(rows.T, 0.0, out=self.flags)
        codes = rows[:, self._t_fall].astype(np.intp)
        if self._table is not None:
            np.take(self._table, codes, out=self.fall)
        else:
            for i, st in enumerate(self._steppers):
                self.fall[i] = st._fall_names[codes[i]]
        if self._in_loop:
            ns, t = self._ns, self._t_phases
            phase_codes = rows[:, t: t + ns].tolist()
            for i, st in enumerate(self._steppers):
                self.phases[i] = st.phases(tuple(phase_codes[i]))
        self.warnings[:] = warnings
        if resets is not None:
            self.masks[self._terms:, resets] = False
        return self.info


_INFO_KEYS: tuple[str, ...] = (
    "time", "x_position", "x_velocity", "com", "com_velocity", "grf", "foot_contacts",
    "phases", "reference_torques", "push_active", "push_force", "fall", "sim_unstable",
    "terrain_end", "mujoco_warnings", *TERMS)
_MASK_KEYS = tuple("_" + key for key in _INFO_KEYS)
_NO_PHASES: dict[int, np.ndarray] = {}


def _no_phases(n: int) -> np.ndarray:
    """An object array of n empty tuples (cached per n; copied into each info)."""
    table = _NO_PHASES.get(n)
    if table is None:
        table = np.empty(n, dtype=object)
        for i in range(n):
            table[i] = ()
        _NO_PHASES[n] = table
    return table

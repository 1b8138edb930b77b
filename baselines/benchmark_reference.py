"""Benchmark the reference controllers: seeded random starts, gait metrics, pushes, figures.

Usage::

    python baselines/benchmark_reference.py --robot five_link --terrain flat --mapping jt \
        --seeds 20 --seconds 30 [--steps 100] [--push thesis] [--push-sweep] [--json] \
        [--figures] [--video PATH] [--amplitude 0.03] [--param c_sw=25 ...]

Every episode runs through the one episode runner of ``bipedenv eval`` and ``bipedenv bench``
(:func:`bipedenv.evaluation.run_episode`) in the env ``BTSLIPWalker-v0`` with the reference in
the loop (a zero residual), one env step per 1 ms physics step and no reset noise
(:data:`BENCHMARK_ENV_KWARGS`): the env's fall rule and time limit end it, and the gait
metrics below are computed from the runner's recordings (:class:`bipedenv.evaluation.
EpisodeRecorder`). It starts from ``set_initial_state`` of the robot's controller module, drawn
from the reset seed (``numpy.random.default_rng(seed)``'s stream): mid-stride single support
on a nominal gait, forward speed, leg angles and lengths, trunk pitch uniform in ranges around
the nominal gait and Gaussian noise on the rates (the ranges are the module's
``InitialStateDistribution``; 5-link: speed 0.5-0.9 m/s, stance leg within +-0.08 rad of
vertical, swing leg 0-0.3 rad behind, pitch -0.14 to -0.04 rad). A random terrain ("rough") is
drawn by the env from the same seed, as in ``eval`` and ``bench``.

Metrics (per episode; "steady" = after the settling time, or the second half if it never
settles):

* success: the runner's (no fall until the time limit ``--seconds``, mean speed >= 0.2 m/s),
  and at least ``--steps`` touchdowns when given (the episode then ends at that touchdown). A
  fall is the env's (``info["fall"]``): a non-foot geom on the ground (``contact:<geom>``), the
  hip height above the ground outside 0.5-1.5 x the leg length (``trunk_height``), |trunk
  pitch| > 1 rad (``trunk_pitch``), or unstable physics (``sim_unstable``).
* distance: the runner's hip travel (m); mean speed: steady hip travel / time.
* settling time: the first touchdown from which every touchdown-to-touchdown difference of the
  touchdown state (pitch, pitch rate, CoM velocity, hip height, both legs' angles) stays within
  its tolerance (0.01 rad, 0.1 rad/s, 0.05 m/s, 0.005 m, 0.03 rad); reported with its step count.
* step period: mean steady touchdown interval.
* torque ranges: p1-p99 of the steady actuator forces per joint kind (both legs pooled).
* max |F_x/F_z| (and its p99): steady, at the stance foot, over samples with F_z > 20 % of
  body weight.
* double-peak share: steady stance phases whose vertical GRF (15 ms moving average) has two
  peaks of prominence >= 5 % of body weight at least 30 % of the stance apart.
* cost of transport: steady sum of |tau qdot| dt over joints / (m g distance).

Push modes: ``--push thesis``: the thesis's 5-link test, ``[5, 10] N`` on the stance foot for
0.3 s (the thesis gives no duration; 0.3 s is its chapter-2 FDC push) at t = 5 s and 10 s.
``--push-sweep``: for each of four gait phases (0, 1/4, 1/2, 3/4 of a step after a touchdown
past t = 3 s) bisect the largest forward and backward horizontal trunk push (0.1 s at the
trunk's CoM) survived for 3 s after it.

The pushes act through the runner's ``before_step`` hook (the env's own schedule pushes a fixed
body from a fixed time): at the trunk's CoM, or at the stance leg's end.

``run_episode`` is importable: ``run_episode(robot, terrain, seed, seconds, mapping=...,
push=..., steps=...) -> EpisodeResult``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from bipedenv.controllers.pushes import Push  # noqa: E402
from bipedenv.controllers.reference import MAPPINGS, ROBOTS, default_params  # noqa: E402
from scipy.signal import find_peaks  # noqa: E402

from bipedenv.envs.base import BipedEnv  # noqa: E402
from bipedenv.evaluation import (  # noqa: E402
    GRAVITY,
    EpisodeMetrics,
    EpisodeRecorder,
    make_env,
)
from bipedenv.evaluation import run_episode as run_episode_in  # noqa: E402
from bipedenv.models import robot_info  # noqa: E402
from bipedenv.policies import ReferencePolicy  # noqa: E402
from bipedenv.terrain import TERRAINS, Terrain, ThesisSine, make_terrain, thesis_terrain  # noqa: E402

__all__ = ["BENCHMARK_ENV_KWARGS", "EpisodeResult", "Push", "make_benchmark_env",
           "make_episode_terrain", "push_sweep", "run_episode"]

# Touchdown-state tolerances for settling: pitch, pitch rate, CoM vx, vz, hip height, leg angles.
_SETTLE_TOL = np.array([0.01, 0.1, 0.05, 0.05, 0.005, 0.03, 0.03])
_MIN_STANCE_LOAD = 0.2  # share of body weight for the friction-ratio samples
_PEAK_PROMINENCE = 0.05  # share of body weight
_PEAK_SEPARATION = 0.3  # share of the stance duration
_SMOOTH_S = 0.015
# The env the benchmark runs in: the reference at every physics step (a zero residual is the
# reference exactly), one env step per physics step so the recordings are at 1 kHz (the GRF
# peaks, the settling touchdowns), the start state of set_initial_state alone (no reset noise).
ENV_ID = "BTSLIPWalker-v0"
_TIMESTEP = 1e-3  # s: the models' physics step (assets/mjcf/common.xml)
BENCHMARK_ENV_KWARGS: dict[str, Any] = {"action_mode": "residual", "frame_skip": 1,
                                        "reset_noise_scale": 0.0}


# The reference benchmark's pushes (bipedenv.controllers.pushes.Push, the env's and the
# template's class): body "trunk" (at the trunk's CoM) or "stance_foot" (at the stance leg end);
# with phase set, a push starts at that phase of a step period after the first touchdown at or
# after its time. The env's own schedule pushes a fixed body from a fixed time, so these are
# applied through the runner's before_step hook (xfrc_applied, which the env leaves alone when
# it has no pushes of its own).
PUSH_TARGETS: tuple[str, ...] = ("trunk", "stance_foot")


THESIS_PUSHES: tuple[Push, ...] = (
    Push(5.0, (5.0, 10.0), 0.3, body="stance_foot"),
    Push(10.0, (5.0, 10.0), 0.3, body="stance_foot"),
)


@dataclass
class EpisodeResult:
    """Metrics of one episode (``None``: not measurable, e.g. never settled).

    ``success``, ``time``, ``fall_reason`` and ``distance`` are the episode runner's
    (:class:`bipedenv.evaluation.EpisodeMetrics`: success, duration, fall, distance); the rest
    are computed from its recordings (:class:`bipedenv.evaluation.EpisodeRecorder`)."""

    robot: str
    seed: int
    success: bool
    time: float
    fall_reason: str | None
    steps: int
    distance: float
    mean_speed: float | None
    settling_time: float | None
    settling_steps: int | None
    step_period: float | None
    torque_ranges: dict[str, tuple[float, float]]
    trunk_pitch_range: tuple[float, float] | None
    max_friction_ratio: float | None
    p99_friction_ratio: float | None
    double_peak_share: float | None
    cost_of_transport: float | None
    push_times: list[float] = field(default_factory=list)
    trace: dict[str, np.ndarray] | None = None

    def summary(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("trace")
        return out


def make_episode_terrain(robot: str, name: str, seed: int, amplitude: float | None = None
                         ) -> Terrain:
    """The benchmark terrain ``name`` for ``robot``: "thesis" is the thesis's sine patch (its
    amplitude overridable). A random kind ("rough") is returned as it is: the env draws the
    episode's terrain from the reset seed, as in ``bipedenv eval`` and ``bench`` (``seed`` is
    kept for the callers' signature)."""
    if name not in TERRAINS:
        raise ValueError(f"unknown terrain {name!r}; valid choices: {sorted(TERRAINS)}")
    if name == "thesis":
        base = thesis_terrain(robot)
        if amplitude is None:
            return base
        return ThesisSine(amplitude=amplitude, offset=base.offset, frequency=base.frequency,
                          start=base.start, length=base.length)
    if amplitude is not None:
        raise ValueError(f"--amplitude applies to the thesis terrain only, not {name!r}")
    return make_terrain(name)


def make_benchmark_env(robot: str, terrain: Terrain, seconds: float, *, mapping: str = "jt",
                       params: Any = None, env_kwargs: dict[str, Any] | None = None,
                       ) -> gym.Env:
    """The env of a benchmark episode of ``seconds`` (:data:`BENCHMARK_ENV_KWARGS`, then
    ``env_kwargs``)."""
    if not seconds > 0:
        raise ValueError(f"seconds must be > 0, got {seconds!r}")
    kwargs: dict[str, Any] = {**BENCHMARK_ENV_KWARGS, "robot": robot, "terrain": terrain,
                              "mapping": mapping, "reference_params": params, "pushes": []}
    kwargs.update(env_kwargs or {})
    dt = _TIMESTEP * int(kwargs["frame_skip"])
    env = make_env(ENV_ID, max_episode_steps=max(1, int(round(seconds / dt))), **kwargs)
    if env.unwrapped.dt != dt:
        env.close()
        raise ValueError(f"the env steps {env.unwrapped.dt} s, expected {dt} s")
    return env


class _PushHook:
    """The benchmark's pushes, written into ``xfrc_applied`` before each env step.

    A phase push's start is fixed once three touchdowns at or after its time are known: the
    first of them plus ``phase`` x the mean of the last three touchdown intervals (a later
    period when that point has passed). The runner acts before a step on what the recordings
    hold up to the previous one, so a push at a touchdown starts on the step after it."""

    def __init__(self, pushes: Sequence[Push], biped: BipedEnv, recorder: EpisodeRecorder
                 ) -> None:
        for p in pushes:
            if p.body not in PUSH_TARGETS:
                raise ValueError(f"unknown push target {p.body!r}; valid: {list(PUSH_TARGETS)}")
            if p.offset != 0.0:
                raise ValueError(f"a push here acts at its target's point: offset must be 0, "
                                 f"got {p!r}")
        model = biped.model
        info = biped.biped.info
        self.recorder = recorder
        self.trunk = model.body(info.trunk).id
        self.end_sites = [model.site(info.leg_end(s)).id for s in info.sides]
        self.end_bodies = [int(model.site_bodyid[i]) for i in self.end_sites]
        self.bodies = sorted({self.trunk, *self.end_bodies})
        self.windows: list[tuple[Push, float | None]] = [
            (p, None if p.phase is not None else p.time) for p in pushes]
        self.push_times: list[float] = []

    def __call__(self, biped: BipedEnv) -> None:
        data = biped.data
        xfrc = data.xfrc_applied
        xfrc[self.bodies] = 0.0
        t = float(data.time)
        rec = self.recorder
        touchdowns = rec.touchdown_times
        for j, (p, start) in enumerate(self.windows):
            if start is None and p.phase is not None and touchdowns:
                after = [td for td in touchdowns if td >= p.time]
                if len(after) >= 3:
                    period = float(np.mean(np.diff(touchdowns[-4:])))
                    start = after[0] + p.phase * period
                    # a later period when the point has passed by the latest touchdown
                    while start < touchdowns[-1]:
                        start += period
                    start = max(start, t)
                    self.windows[j] = (p, start)
            if start is None or not start <= t < start + p.duration:
                continue
            if not self.push_times or self.push_times[-1] != start:
                self.push_times.append(start)
            force = np.array([p.force[0], 0.0, p.force[1]])
            if p.body == "trunk":
                body = self.trunk
                arm = np.zeros(3)  # xfrc_applied acts at the body's CoM, the trunk's point
            else:
                side = rec.stance if rec.stance >= 0 else 0
                body = self.end_bodies[side]
                # at the leg end: the force plus its moment about the body's CoM
                arm = data.site_xpos[self.end_sites[side]] - data.xipos[body]
            xfrc[body, :3] += force
            xfrc[body, 3:] += np.cross(arm, force)


def run_episode(robot: str, terrain: Terrain, seed: int, seconds: float, *,
                mapping: str = "jt", params: Any = None, push: Sequence[Push] = (),
                steps: int | None = None, record: bool = False,
                env_kwargs: dict[str, Any] | None = None,
                on_frame: Callable[[np.ndarray], None] | None = None,
                frame_every: int = 33) -> EpisodeResult:
    """Run one seeded benchmark episode of ``robot`` on ``terrain`` through the episode runner
    of ``bipedenv eval`` / ``bench`` (:func:`bipedenv.evaluation.run_episode`: the env's fall
    rule and episode end) and compute the gait metrics from its recordings.

    ``steps``: also stop at that many touchdowns (success needs them). ``record`` keeps the
    recordings in ``result.trace``. ``env_kwargs`` override :data:`BENCHMARK_ENV_KWARGS`.
    ``on_frame(rgb)`` gets a rendered frame every ``frame_every`` steps (video; the env is
    then made with ``render_mode="rgb_array"``).
    """
    kwargs = dict(env_kwargs or {})
    if on_frame is not None:
        kwargs.update(render_mode="rgb_array", width=640, height=480)
    env = make_benchmark_env(robot, terrain, seconds, mapping=mapping, params=params,
                             env_kwargs=kwargs)
    try:
        biped: BipedEnv = env.unwrapped
        recorder = EpisodeRecorder(env)
        pushes = _PushHook(push, biped, recorder)
        count = [0]

        def frame(info: dict[str, Any]) -> None:
            if on_frame is not None and count[0] % frame_every == 0:
                on_frame(env.render())
            count[0] += 1

        def reached(info: dict[str, Any]) -> bool:
            return steps is not None and len(recorder.touchdown_times) >= steps

        metrics = run_episode_in(env, ReferencePolicy(env), seed, recorder=recorder,
                                 before_step=pushes if push else None,
                                 stop=reached if steps is not None else None,
                                 on_step=frame if on_frame is not None else None)
        tr = recorder.arrays()
        touchdowns = _touchdown_states(tr, recorder, biped.biped.height_at)
        weight = biped.physics.total_mass * GRAVITY
    finally:
        env.close()
    n_td = len(touchdowns)
    success = metrics.success and (steps is None or n_td >= steps)
    fall = None if metrics.fall == "none" else metrics.fall
    result = _metrics(robot, seed, success, fall, tr, touchdowns, metrics, biped.biped.info,
                      weight, n_td, biped.dt)
    result.push_times = pushes.push_times
    if record:
        result.trace = tr
        result.trace["touchdown_t"] = np.array([td for td, _ in touchdowns])
    return result


def _touchdown_states(tr: dict[str, np.ndarray], recorder: EpisodeRecorder,
                      height_at: Callable[[Any], Any]) -> list[tuple[float, np.ndarray]]:
    """(time, state) of each touchdown, from the recordings of the step that counted it: the
    controller's pitch, pitch rate and CoM velocity, the hip height above the ground, the
    stance (leading) and the other leg's angle."""
    counts = tr["touchdowns"]
    rows = np.flatnonzero(np.diff(counts, prepend=0) != 0)
    out = []
    for t, k in zip(recorder.touchdown_times, rows, strict=True):
        stance = int(tr["stance"][k])
        angles = tr["leg_angle"][k]
        lead = angles[stance] if stance >= 0 else math.nan
        others = [a for i, a in enumerate(angles) if i != stance]
        trail = others[0] if others else math.nan
        hip_x, hip_z = tr["hip"][k]
        height = float(hip_z - height_at(float(hip_x)))
        pitch, rate = tr["ref_pitch"][k]
        vx, vz = tr["ref_com_vel"][k]
        out.append((t, np.array([pitch, rate, vx, vz, height, lead, trail])))
    return out


def _settling(touchdowns: list[tuple[float, np.ndarray]]) -> tuple[int | None, float | None]:
    """Index and time of the first touchdown after which every step-to-step change is small."""
    if len(touchdowns) < 4:
        return None, None
    states = np.array([s for _, s in touchdowns])
    ok = np.all(np.abs(np.diff(states, axis=0)) <= _SETTLE_TOL, axis=1)
    if not ok[-1] or ok.size < 2 or not ok[-2]:
        return None, None
    k = ok.size
    while k > 0 and ok[k - 1]:
        k -= 1
    return k, touchdowns[k][0]


def _metrics(robot: str, seed: int, success: bool, fall: str | None, tr: dict[str, np.ndarray],
             touchdowns: list[tuple[float, np.ndarray]], metrics: EpisodeMetrics, info: Any,
             weight: float, steps: int, dt: float) -> EpisodeResult:
    t = tr["t"]
    duration = metrics.duration
    distance = metrics.distance
    settle_idx, settle_t = _settling(touchdowns)
    t_from = settle_t if settle_t is not None else 0.5 * duration
    steady = t >= t_from
    td_times = np.array([td for td, _ in touchdowns])
    empty = EpisodeResult(robot, seed, success, duration, fall, steps, distance, None,
                          settle_t, settle_idx, None, {}, None, None, None, None, None)
    if steady.sum() < 10:
        return empty
    hip_x = tr["hip"][steady, 0]
    span = float(t[steady][-1] - t[steady][0])
    mean_speed = float((hip_x[-1] - hip_x[0]) / span) if span > 0 else None
    steady_td = td_times[td_times >= t_from]
    step_period = float(np.mean(np.diff(steady_td))) if steady_td.size >= 2 else None
    kinds = info.leg_joints
    ranges: dict[str, tuple[float, float]] = {}
    tau = tr["tau"][steady]
    for kind in kinds:
        cols = [i for i, j in enumerate(info.actuated_joints) if j.endswith(f"_{kind}")]
        vals = tau[:, cols].ravel()
        ranges[kind] = (float(np.percentile(vals, 1)), float(np.percentile(vals, 99)))
    pitch = tr["pitch"][steady, 0]
    pitch_range = (float(np.percentile(pitch, 1)), float(np.percentile(pitch, 99)))
    grf = tr["grf"][steady]
    stance = tr["stance"][steady]
    ratios = []
    for s in range(len(info.sides)):
        rows = (stance == s) & (grf[:, s, 1] > _MIN_STANCE_LOAD * weight)
        ratios.append(np.abs(grf[rows, s, 0] / grf[rows, s, 1]))
    ratio_all = np.concatenate(ratios)
    max_ratio = float(ratio_all.max()) if ratio_all.size else None
    p99_ratio = float(np.percentile(ratio_all, 99)) if ratio_all.size else None
    share = _double_peak_share(grf, dt, weight)
    power = np.abs(tr["tau"][steady] * tr["qd"][steady]).sum(axis=1)
    travelled = float(hip_x[-1] - hip_x[0])
    cot = float(power.sum() * dt / (weight * travelled)) if travelled > 0.05 else None
    return EpisodeResult(robot, seed, success, duration, fall, steps, distance, mean_speed,
                         settle_t, settle_idx, step_period, ranges, pitch_range, max_ratio,
                         p99_ratio, share, cot)


def _double_peak_share(grf: np.ndarray, dt: float, weight: float) -> float | None:
    """Share of complete contact phases (per side) whose smoothed vertical GRF has two peaks."""
    width = max(1, int(round(_SMOOTH_S / dt)))
    kernel = np.ones(width) / width
    doubles = 0
    total = 0
    for s in range(grf.shape[1]):
        fz = grf[:, s, 1]
        loaded = fz > 1.0
        edges = np.flatnonzero(np.diff(loaded.astype(int)))
        starts = edges[::1][loaded[edges + 1]] + 1 if edges.size else np.array([], dtype=int)
        for a in starts:
            ends = edges[edges > a]
            if ends.size == 0:
                break
            b = int(ends[0]) + 1
            if (b - a) * dt < 0.1:  # a bounce or scuff, not a stance phase
                continue
            total += 1
            smooth = np.convolve(fz[a:b], kernel, mode="same")
            peaks, _ = find_peaks(smooth, prominence=_PEAK_PROMINENCE * weight)
            if peaks.size >= 2 and (peaks[-1] - peaks[0]) >= _PEAK_SEPARATION * (b - a):
                doubles += 1
    return doubles / total if total else None


def push_sweep(robot: str, terrain: Terrain, seed: int, *, mapping: str = "jt",
               params: Any = None, phases: Sequence[float] = (0.0, 0.25, 0.5, 0.75),
               duration: float = 0.1, after: float = 3.0, survive: float = 3.0,
               max_force: float = 400.0, iterations: int = 7) -> dict[str, dict[float, float]]:
    """Largest forward/backward horizontal trunk push (N, ``duration`` s) survived per phase."""
    out: dict[str, dict[float, float]] = {"forward": {}, "backward": {}}
    for direction, sign in (("forward", 1.0), ("backward", -1.0)):
        for phase in phases:
            lo, hi = 0.0, max_force
            for _ in range(iterations):
                mid = 0.5 * (lo + hi)
                push = Push(after, (sign * mid, 0.0), duration, phase=phase)
                res = run_episode(robot, terrain, seed, after + 1.0 + survive, mapping=mapping,
                                  params=params, push=(push,))
                if res.success and res.push_times:
                    lo = mid
                else:
                    hi = mid
            out[direction][phase] = lo
    return out


# --- figures and video --------------------------------------------------------------------------
def write_figures(result: EpisodeResult, robot: str, out_dir: Path) -> list[Path]:
    """Thesis-style figures from a recorded episode: phase portraits, GRF over a stride,
    torques, CoM height and speed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if result.trace is None:
        raise ValueError("write_figures needs an episode run with record=True")
    tr = result.trace
    info = robot_info(robot)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    t = tr["t"]
    settle = result.settling_time if result.settling_time is not None else 0.5 * t[-1]

    joints = info.actuated_joints
    ncol = len(joints) // 2 + 1
    fig, axes = plt.subplots(2, ncol, figsize=(4 * ncol, 7))
    for k, j in enumerate(joints):
        ax = axes.flat[k]
        ax.plot(tr["q"][:, k], tr["qd"][:, k], lw=0.4, color="0.6", label="transient")
        sel = t >= settle
        ax.plot(tr["q"][sel, k], tr["qd"][sel, k], lw=0.6, color="C3", label="steady")
        ax.set_xlabel(f"{j} (rad)")
        ax.set_ylabel("rate (rad/s)")
    ax = axes.flat[len(joints)]
    ax.plot(tr["pitch"][:, 0], tr["pitch"][:, 1], lw=0.4, color="0.6")
    ax.plot(tr["pitch"][t >= settle, 0], tr["pitch"][t >= settle, 1], lw=0.6, color="C3")
    ax.set_xlabel("trunk pitch (rad)")
    ax.set_ylabel("rate (rad/s)")
    for ax in axes.flat[len(joints) + 1:]:
        ax.axis("off")
    axes.flat[0].legend(loc="best", fontsize=8)
    fig.suptitle(f"{robot}: joint phase portraits (grey: transient, red: after settling)")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "phase_portraits.png"))
    plt.close(fig)

    # GRF of the first side's foot over steady strides, from the controller's touchdowns of
    # that foot to its next one (contact chatter would fake stride boundaries).
    fig, ax = plt.subplots(figsize=(6, 4))
    fz = tr["grf"][:, 0, 1]
    fx = tr["grf"][:, 0, 0]
    became = np.flatnonzero((tr["stance"][1:] == 0) & (tr["stance"][:-1] != 0)) + 1
    became = became[t[became] >= settle]
    for k, (a, b) in enumerate(zip(became[-4:-1], became[-3:], strict=False)):
        tt = t[a:b] - t[a]
        ax.plot(tt, fz[a:b], color="C0", lw=0.8, label="vertical" if k == 0 else None)
        ax.plot(tt, fx[a:b], color="C1", lw=0.8, label="horizontal" if k == 0 else None)
    ax.axhline(0.0, color="0.6", lw=0.5)
    ax.set_xlabel("time from touchdown (s)")
    ax.set_ylabel(f"{info.sides[0]} foot GRF (N)")
    ax.legend()
    ax.set_title(f"{robot}: ground reaction force over a steady stride")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "grf_stride.png"))
    plt.close(fig)

    fig, axes = plt.subplots(len(info.leg_joints), 1, figsize=(8, 2.6 * len(info.leg_joints)),
                             sharex=True)
    window = t <= min(t[-1], 2.5 + max(0.0, settle))
    for ax, kind in zip(np.atleast_1d(axes), info.leg_joints, strict=True):
        for k, j in enumerate(joints):
            if j.endswith(f"_{kind}"):
                ax.plot(t[window], tr["tau"][window, k], lw=0.7, label=j)
        ax.set_ylabel(f"{kind} torque (Nm)")
        ax.legend(loc="upper right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("time (s)")
    fig.suptitle(f"{robot}: joint torques")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "torques.png"))
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    axes[0].plot(t, tr["com"][:, 1])
    axes[0].set_ylabel("CoM height (m)")
    axes[1].plot(t, tr["ref_com_vel"][:, 0])
    axes[1].set_ylabel("CoM speed (m/s)")
    axes[2].plot(t, tr["pitch"][:, 0])
    axes[2].set_ylabel("trunk pitch (rad)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.axvline(settle, color="0.5", ls="--", lw=0.7)
        for tp in result.push_times:
            ax.axvline(tp, color="C3", lw=0.7)
    fig.suptitle(f"{robot}: CoM height, speed, trunk pitch (dashed: settled; red: pushes)")
    fig.tight_layout()
    written.append(_save(fig, out_dir / "com_trajectory.png"))
    plt.close(fig)
    return written


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=110)
    return path


def record_video(robot: str, terrain: Terrain, seed: int, seconds: float, path: Path, *,
                 mapping: str = "jt", params: Any = None, push: Sequence[Push] = ()
                 ) -> EpisodeResult:
    """Run one episode and write it as an mp4 (30 fps) from the env's tracking camera."""
    import imageio

    fps = 30
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = imageio.get_writer(str(path), fps=fps)
    try:
        return run_episode(robot, terrain, seed, seconds, mapping=mapping, params=params,
                           push=push, on_frame=writer.append_data,
                           frame_every=int(round(1.0 / (fps * _TIMESTEP))))
    finally:
        writer.close()


# --- CLI ----------------------------------------------------------------------------------------
def _parse_params(robot: str, items: Sequence[str]) -> Any:
    from dataclasses import fields, replace

    base = default_params(robot)
    valid = {f.name: f for f in fields(base)}
    changes: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or key not in valid:
            raise ValueError(f"bad --param {item!r}; valid keys: {sorted(valid)}")
        current = getattr(base, key)
        if value.lower() == "none":
            changes[key] = None
        elif isinstance(current, bool):
            changes[key] = value.lower() in ("1", "true", "yes")
        elif isinstance(current, int):
            changes[key] = int(value)
        else:
            changes[key] = float(value)
    return replace(base, **changes)


def _fmt(v: Any, nd: int = 2) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def summarize(results: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Aggregate of a batch: success count and medians of the metrics."""
    def median(name: str) -> float | None:
        vals = [getattr(r, name) for r in results if getattr(r, name) is not None]
        return float(np.median(vals)) if vals else None

    kinds = sorted({k for r in results for k in r.torque_ranges})
    ranges = {}
    for kind in kinds:
        lows = [r.torque_ranges[kind][0] for r in results if kind in r.torque_ranges]
        highs = [r.torque_ranges[kind][1] for r in results if kind in r.torque_ranges]
        ranges[kind] = (float(np.median(lows)), float(np.median(highs)))
    pitches = [r.trunk_pitch_range for r in results if r.trunk_pitch_range is not None]
    return {
        "episodes": len(results),
        "successes": sum(r.success for r in results),
        "median_distance": median("distance"),
        "median_speed": median("mean_speed"),
        "median_settling_time": median("settling_time"),
        "median_settling_steps": median("settling_steps"),
        "settled": sum(r.settling_time is not None for r in results),
        "median_step_period": median("step_period"),
        "median_torque_ranges": ranges,
        "median_pitch_range": (tuple(float(np.median([p[i] for p in pitches])) for i in (0, 1))
                               if pitches else None),
        "max_friction_ratio": max((r.max_friction_ratio for r in results
                                   if r.max_friction_ratio is not None), default=None),
        "median_p99_friction_ratio": median("p99_friction_ratio"),
        "median_double_peak_share": median("double_peak_share"),
        "median_cost_of_transport": median("cost_of_transport"),
    }


def print_table(results: Sequence[EpisodeResult], summary: dict[str, Any]) -> None:
    kinds = sorted({k for r in results for k in r.torque_ranges})
    head = ["seed", "ok", "t", "steps", "dist", "speed", "settle_s", "settle_n", "period"]
    head += [f"{k}_p1..p99" for k in kinds]
    head += ["pitch_p1..p99", "max|Fx/Fz|", "p99|Fx/Fz|", "2peak", "CoT"]
    print(" | ".join(head))
    for r in results:
        row = [str(r.seed), "yes" if r.success else "NO", _fmt(r.time, 1), str(r.steps),
               _fmt(r.distance), _fmt(r.mean_speed), _fmt(r.settling_time),
               _fmt(r.settling_steps), _fmt(r.step_period, 3)]
        for k in kinds:
            lo_hi = r.torque_ranges.get(k)
            row.append(f"[{lo_hi[0]:.1f}, {lo_hi[1]:.1f}]" if lo_hi else "-")
        pr = r.trunk_pitch_range
        row.append(f"[{pr[0]:.3f}, {pr[1]:.3f}]" if pr else "-")
        row += [_fmt(r.max_friction_ratio), _fmt(r.p99_friction_ratio),
                _fmt(r.double_peak_share), _fmt(r.cost_of_transport)]
        if r.fall_reason:
            row.append(f"({r.fall_reason})")
        print(" | ".join(row))
    print(f"success {summary['successes']}/{summary['episodes']}; settled {summary['settled']}; "
          f"median speed {_fmt(summary['median_speed'])} m/s; median settling "
          f"{_fmt(summary['median_settling_time'])} s "
          f"({_fmt(summary['median_settling_steps'], 0)} steps); period "
          f"{_fmt(summary['median_step_period'], 3)} s; max |Fx/Fz| "
          f"{_fmt(summary['max_friction_ratio'])} (median p99 "
          f"{_fmt(summary['median_p99_friction_ratio'])}); double-peak share "
          f"{_fmt(summary['median_double_peak_share'])}; CoT "
          f"{_fmt(summary['median_cost_of_transport'])}")
    for k, (lo, hi) in summary["median_torque_ranges"].items():
        print(f"  median steady {k} torque p1..p99: [{lo:.1f}, {hi:.1f}] Nm")
    if summary["median_pitch_range"]:
        lo, hi = summary["median_pitch_range"]
        print(f"  median steady trunk pitch p1..p99: [{lo:.3f}, {hi:.3f}] rad")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--robot", choices=ROBOTS, default="five_link")
    parser.add_argument("--terrain", choices=sorted(TERRAINS), default="flat")
    parser.add_argument("--mapping", choices=MAPPINGS, default="jt")
    parser.add_argument("--seeds", type=int, default=5, help="episodes, seeds 0..N-1")
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--steps", type=int, default=None, help="stop at N touchdowns")
    parser.add_argument("--push", choices=("none", "thesis"), default="none")
    parser.add_argument("--push-sweep", action="store_true")
    parser.add_argument("--amplitude", type=float, default=None,
                        help="thesis sine amplitude override (m)")
    parser.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                        help="override a controller parameter (repeatable)")
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--figures", action="store_true",
                        help="write PNGs of seed 0 under docs/figures/<robot>/")
    parser.add_argument("--figure-dir", type=Path, default=None)
    parser.add_argument("--video", type=Path, default=None, help="mp4 of seed 0")
    args = parser.parse_args(argv)
    if args.seeds < 1:
        parser.error(f"--seeds must be >= 1, got {args.seeds}")
    try:
        params = _parse_params(args.robot, args.param) if args.param else None
    except ValueError as err:
        parser.error(str(err))
    ref = {"mapping": args.mapping, "params": params}
    pushes = THESIS_PUSHES if args.push == "thesis" else ()

    results = []
    for seed in range(args.seeds):
        terrain = make_episode_terrain(args.robot, args.terrain, seed, args.amplitude)
        record = args.figures and seed == 0
        res = run_episode(args.robot, terrain, seed, args.seconds, **ref, push=pushes,
                          steps=args.steps, record=record)
        results.append(res)
        if record:
            out_dir = args.figure_dir or (Path(__file__).resolve().parents[1] / "docs" /
                                          "figures" / args.robot)
            for p in write_figures(res, args.robot, out_dir):
                print(f"wrote {p}", file=sys.stderr)
    summary = summarize(results)
    output: dict[str, Any] = {"args": {k: (str(v) if isinstance(v, Path) else v)
                                       for k, v in vars(args).items()},
                              "summary": summary, "episodes": [r.summary() for r in results]}
    if args.push_sweep:
        terrain = make_episode_terrain(args.robot, args.terrain, 0, args.amplitude)
        output["push_sweep"] = push_sweep(args.robot, terrain, 0, **ref)
    if args.video is not None:
        terrain = make_episode_terrain(args.robot, args.terrain, 0, args.amplitude)
        record_video(args.robot, terrain, 0, args.seconds, args.video, **ref, push=pushes)
        print(f"wrote {args.video}", file=sys.stderr)
    if args.json:
        print(json.dumps(output, indent=1, default=float))
    else:
        print_table(results, summary)
        if "push_sweep" in output:
            print("push sweep: largest horizontal trunk push survived (N, 0.1 s) by phase:")
            for direction, by_phase in output["push_sweep"].items():
                cells = ", ".join(f"{ph:.2f}: {f:.0f}" for ph, f in by_phase.items())
                print(f"  {direction}: {cells}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Throughput of the native batched vector env (:mod:`bipedenv.vector`), in one run.

    bipedenv bench-speed --batched [--seconds 5] [--rounds 5] [--json] [--robot NAME]

Rows (each probe timed once per round, rounds interleaved, ratios the medians of per-round
ratios, as in :mod:`bipedenv.throughput`):

- residual mode: the single env (``gymnasium.make``), the batched env with N = 8 on 1 and 2
  threads, SB3's ``SubprocVecEnv`` with 2 workers (one env each); env steps/s. The batched rows
  use the compiled whole step (:mod:`bipedenv.batchstep`); the rows marked "per-env step" the
  same env with ``compiled_step=False`` (each sub-env through its own ``step``, only the
  physics loop without the GIL), and the "compiled / per-env step" ratios compare the two in
  the same run.
- torque mode: the batched env (N = 8, 2 threads) against raw ``mj_step`` replaying the same
  workload (the states before each policy step and its torques, recorded from the batched
  env's own sub-envs) on 2 threads, and ``mujoco.rollout`` on 2 threads over that workload
  (one C call: the limit row); physics steps/s. The batched torque rows take small random
  torques drawn before timing (:func:`_torque_cycle`); the row "actions drawn per step"
  draws each batch in the loop, as these rows did until 2026-12-18.
- the serial fraction s: the share of a 1-thread batched step spent holding the GIL, timed in
  place in the thread's CPU time (other load on the machine drops out): outside the GIL-free
  physics loop (per-env step), or outside the compiled whole-step call less numba's dispatch
  of it (the dispatch unboxes the arguments holding the GIL; timed on a no-op function of the
  same arguments), and two projections of the thread scaling to 16
  and 64 cores from it: Amdahl's 1 / (s + (1 - s) / n) (the serial part overlaps nothing) and
  the GIL bound min(n, 1 / s) (a thread's Python runs while the other threads' physics
  does, so at most one GIL's worth of Python per unit time limits the batch);
- PPO (SB3, 8 envs, one torch thread, the same settings) through :class:`SB3VecEnv` and through
  ``DummyVecEnv``: training env steps/s.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import bipedenv  # noqa: F401  (registers the envs)
from bipedenv.models import ROBOTS

__all__ = ["BATCHED_TARGETS", "measure_batched", "table_batched"]

ENV_ID = "BTSLIPWalker-v0"
N_ENVS = 8
THREADS = 2
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION
# (row, minimum, what the issue asks)
BATCHED_TARGETS: tuple[tuple[str, float, str], ...] = (
    ("batched residual / single env", 1.7, "residual N=8, 2 threads >= 1.7 x the single env"),
    ("batched residual / SubprocVecEnv x2", 2.5, "residual N=8, 2 threads >= 2.5 x "
                                                 "SubprocVecEnv with 2 workers"),
    ("batched torque / raw 2 threads", 0.85, "torque N=8, 2 threads: physics >= 0.85 x raw "
                                             "mj_step on 2 threads, same workload"),
    ("PPO batched / DummyVecEnv", 1.5, "PPO through the adapter >= 1.5 x PPO on DummyVecEnv, "
                                       "8 envs"),
)


# The serial-fraction timings: this thread's CPU time, so that other work on the machine
# (which preempts this process) does not count as either part; with one thread the batch runs
# entirely in this thread.
_clock = time.thread_time


def _rate(fn: Callable[[], int], seconds: float) -> float:
    """Units per second of ``fn`` (it returns how many units one call did); at least one call."""
    done, start = 0, time.perf_counter()
    while True:
        done += fn()
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return done / elapsed


def _torque_actions(shape: tuple[int, ...], seed: int = 0) -> Callable[[], np.ndarray]:
    """Small random torques (falls reset the env), as bipedenv.throughput's torque probe."""
    rng = np.random.default_rng(seed)
    return lambda: (0.05 * rng.uniform(-1, 1, shape)).astype(np.float32)


TORQUE_CYCLE = 256  # batches of the torque rows' drawn-before actions


def _torque_cycle(shape: tuple[int, ...], seed: int = 0) -> Callable[[], np.ndarray]:
    """The first :data:`TORQUE_CYCLE` batches of :func:`_torque_actions`, drawn before timing
    and handed out in turn: the torque rows time the env, not the probe's generator (drawing
    a batch in the loop, three numpy calls on cold caches, cost the row a few points here;
    the raw replay rows replay recorded torques)."""
    draw = _torque_actions(shape, seed)
    cycle = [draw() for _ in range(TORQUE_CYCLE)]
    turn = iter(range(1 << 62))
    return lambda: cycle[next(turn) % TORQUE_CYCLE]


def _zeros(shape: tuple[int, ...]) -> Callable[[], np.ndarray]:
    """Zero actions (residual mode: the reference controller walking)."""
    zeros = np.zeros(shape, dtype=np.float32)
    return lambda: zeros


def _single_probe(robot: str) -> tuple[gym.Env, Callable[[], int]]:
    env = gym.make(ENV_ID, robot=robot)
    env.reset(seed=0)
    zeros = np.zeros(env.action_space.shape, dtype=np.float32)

    def step() -> int:
        for _ in range(20):
            _, _, terminated, truncated, _ = env.step(zeros)
            if terminated or truncated:
                env.reset()
        return 20
    return env, step


# Batch steps per call of the vector probes (few, so a timed round ends close to its time).
PROBE_BATCH_STEPS = 5


def _vector_probe(venv: Any, action: Callable[[], np.ndarray], n: int) -> Callable[[], int]:
    def step() -> int:
        for _ in range(PROBE_BATCH_STEPS):
            venv.step(action())
        return PROBE_BATCH_STEPS * n
    return step


def _physics_probe(venv: Any, action: Callable[[], np.ndarray]) -> Callable[[], int]:
    """Physics steps of a batched torque env: ``frame_skip`` per sub-env that stepped. A
    sub-env that ended on the previous step only resets on this one (NEXT_STEP autoreset),
    with no physics, so it does not count (the raw replay rows replay no resets either)."""
    fs = venv.envs[0].frame_skip

    def step() -> int:
        done = 0
        for _ in range(PROBE_BATCH_STEPS):
            done += int(venv.num_envs - np.count_nonzero(venv._done))
            venv.step(action())
        return done * fs
    return step


def _record(venv: Any, steps: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """The batched torque env's physics: each sub-env's state before each policy step and its
    held torque, over ``steps`` batch steps (sub-envs that end reset as they would)."""
    envs = venv.envs
    model = envs[0].model
    size = mujoco.mj_stateSize(model, _STATE)
    states = np.empty((len(envs) * steps, size))
    ctrls = np.empty((len(envs) * steps, envs[0].frame_skip, model.nu))
    act = _torque_actions(venv.action_space.shape, seed=1)
    k = 0
    for _ in range(steps):
        before = []
        for env in envs:
            state = np.empty(size)
            mujoco.mj_getState(env.model, env.data, state, _STATE)
            before.append(state)
        resetting = venv._done.copy()
        venv.step(act())
        for i, env in enumerate(envs):
            if resetting[i]:
                continue
            states[k] = before[i]
            ctrls[k] = env.data.ctrl
            k += 1
    return states[:k], ctrls[:k]


def _raw_threads(model: mujoco.MjModel, states: np.ndarray, ctrls: np.ndarray,
                 threads: int) -> Callable[[], int]:
    """Raw mj_step replaying the recorded policy steps, split over Python threads (mj_step
    releases the GIL): one mj_setState + one mj_step(nstep) per policy step."""
    parts = np.array_split(np.arange(len(states)), threads)
    datas = [mujoco.MjData(model) for _ in range(threads)]
    fs = ctrls.shape[1]

    def work(data: mujoco.MjData, rows: np.ndarray) -> None:
        for i in rows:
            mujoco.mj_setState(model, data, states[i], _STATE)
            data.ctrl[:] = ctrls[i, 0]
            mujoco.mj_step(model, data, nstep=fs)

    def run() -> int:
        pool = [threading.Thread(target=work, args=(d, p)) for d, p in zip(datas, parts,
                                                                          strict=True)]
        for t in pool:
            t.start()
        for t in pool:
            t.join()
        return len(states) * fs
    return run


def _rollout(model: mujoco.MjModel, states: np.ndarray, ctrls: np.ndarray,
             threads: int) -> tuple[Callable[[], int], Any]:
    from mujoco import rollout

    datas = [mujoco.MjData(model) for _ in range(threads)]
    runner = rollout.Rollout(nthread=threads)
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    # rollout takes full-physics initial states: rebuild them from the integration states
    data = mujoco.MjData(model)
    initial = np.empty((len(states), size))
    for i, s in enumerate(states):
        mujoco.mj_setState(model, data, s, _STATE)
        mujoco.mj_getState(model, data, initial[i], mujoco.mjtState.mjSTATE_FULLPHYSICS)

    def run() -> int:
        runner.rollout(model, datas, initial, ctrls)
        return ctrls.shape[0] * ctrls.shape[1]
    return run, runner


def serial_fraction(robot: str, mode: str, steps: int = 200,
                    compiled: bool = True) -> dict[str, float]:
    """Share of a 1-thread batched step holding the GIL, timed in place: outside the compiled
    whole-step call less its dispatch (``compiled``), or outside the GIL-free loop and the
    single ``mj_step(nstep)`` call of torque mode (``compiled=False``, each env's own step)."""
    from bipedenv import batchstep, steploop
    from bipedenv.envs import base
    from bipedenv.vector import BipedVectorEnv

    venv = BipedVectorEnv(num_envs=N_ENVS, num_threads=1, robot=robot, action_mode=mode,
                          max_episode_steps=1000, compiled_step=compiled)
    venv.reset(seed=0)
    act = (_torque_actions(venv.action_space.shape) if mode == "torque"
           else _zeros(venv.action_space.shape))
    inside = [0.0]
    calls = [0]
    timed = [0]
    loop, mj, whole = steploop._loop, base.mujoco, batchstep._step_packed

    def timed_loop(*args: Any) -> None:
        t = _clock()
        loop(*args)
        inside[0] += _clock() - t
        timed[0] += 1

    def timed_whole(*args: Any) -> None:
        t = _clock()
        whole(*args)
        inside[0] += _clock() - t
        calls[0] += 1
        timed[0] += 1

    class _TimedMujoco:
        def __getattr__(self, name: str) -> Any:
            return getattr(mj, name)

        @staticmethod
        def mj_step(*args: Any, **kwargs: Any) -> None:
            t = _clock()
            mj.mj_step(*args, **kwargs)
            inside[0] += _clock() - t
            timed[0] += 1

    for _ in range(20):
        venv.step(act())
    steploop._loop, base.mujoco = timed_loop, _TimedMujoco()
    batchstep._step_packed = timed_whole
    try:
        start = _clock()
        for _ in range(steps):
            venv.step(act())
        total = _clock() - start
    finally:
        steploop._loop, base.mujoco = loop, mj
        batchstep._step_packed = whole
    dispatch = _dispatch_seconds(venv) if calls[0] else 0.0
    venv.close()
    # a timed call's clock reads fall outside it (one read's worth: not the env's time)
    clock = _clock_seconds()
    serial = total - inside[0] + calls[0] * dispatch - timed[0] * clock
    s = serial / total
    per_env = 1e6 / (steps * N_ENVS)
    return {"serial_fraction": s, "us_per_env_step": total * per_env,
            "us_serial_per_env_step": serial * per_env, "us_dispatch": dispatch * 1e6,
            "us_clock_read": clock * 1e6,
            # Amdahl: the serial part overlaps nothing. The GIL bound: a thread's serial part
            # overlaps the other threads' GIL-free physics, so n threads reach min(n, 1 / s).
            **{f"amdahl_{n}": 1.0 / (s + (1.0 - s) / n) for n in (2, 16, 64)},
            **{f"gil_bound_{n}": min(float(n), 1.0 / s) for n in (2, 16, 64)}}


def _clock_seconds(reads: int = 2000) -> float:
    """Seconds one read of the serial-fraction clock takes (a system call on some VMs)."""
    best = float("inf")
    for _ in range(5):
        start = _clock()
        for _ in range(reads):
            _clock()
        best = min(best, (_clock() - start) / (reads + 1))
    return best


def _dispatch_seconds(venv: Any, calls: int = 2000) -> float:
    """Seconds numba's dispatcher takes to unbox one compiled step's arguments (with the GIL):
    a no-op compiled function called on the arguments of env 0's step."""
    from numba import njit

    from bipedenv import batchstep

    captured: list[tuple] = []
    whole = batchstep._step_packed

    def capture(*args: Any) -> None:
        captured.append(args)
        whole(*args)

    batchstep._step_packed = capture
    try:
        venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))
    finally:
        batchstep._step_packed = whole
    args = captured[0]

    @njit(nogil=True)
    def noop(*a: Any) -> None:
        pass

    noop(*args)  # compile
    start = _clock()
    for _ in range(calls):
        noop(*args)
    return (_clock() - start) / calls


def _ppo_probe(backend: str, robot: str, steps: int) -> Callable[[], int]:
    import torch
    from stable_baselines3 import PPO

    from bipedenv.training import make_vec_env

    torch.set_num_threads(1)
    venv = make_vec_env(ENV_ID, N_ENVS, 0, {"robot": robot}, 1000, backend=backend)
    model = PPO("MlpPolicy", venv, n_steps=steps // N_ENVS, batch_size=256, n_epochs=5,
                seed=0, policy_kwargs={"net_arch": [64, 64], "log_std_init": -2.0},
                device="cpu")

    def run() -> int:
        model.learn(steps, reset_num_timesteps=False)
        return steps
    return run


def _robot_rows(robot: str, seconds: float, rounds: int, ppo: bool) -> dict[str, Any]:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from bipedenv.vector import BipedVectorEnv

    closers: list[Any] = []
    probes: dict[str, Callable[[], int]] = {}
    single, probes["single env residual"] = _single_probe(robot)
    closers.append(single)
    for compiled, tag in ((True, ""), (False, ", per-env step")):
        for threads in (1, THREADS):
            venv = BipedVectorEnv(num_envs=N_ENVS, num_threads=threads, robot=robot,
                                  max_episode_steps=1000, compiled_step=compiled)
            venv.reset(seed=0)
            closers.append(venv)
            probes[f"batched residual x{threads} threads{tag}"] = _vector_probe(
                venv, _zeros(venv.action_space.shape), N_ENVS)
    sub = make_vec_env(f"bipedenv:{ENV_ID}", n_envs=2, vec_env_cls=SubprocVecEnv,
                       env_kwargs={"robot": robot})
    sub.reset()
    closers.append(sub)
    probes["SubprocVecEnv residual x2 workers"] = _vector_probe(
        sub, _zeros((2, *sub.action_space.shape)), 2)
    torque = BipedVectorEnv(num_envs=N_ENVS, num_threads=THREADS, robot=robot,
                            action_mode="torque", max_episode_steps=1000)
    torque.reset(seed=0)
    closers.append(torque)
    states, ctrls = _record(torque)
    torque.reset(seed=0)
    probes["batched torque x2 threads"] = _physics_probe(
        torque, _torque_cycle(torque.action_space.shape))
    drawn = BipedVectorEnv(num_envs=N_ENVS, num_threads=THREADS, robot=robot,
                           action_mode="torque", max_episode_steps=1000)
    drawn.reset(seed=0)
    closers.append(drawn)
    probes["batched torque x2 threads, actions drawn per step"] = _physics_probe(
        drawn, _torque_actions(torque.action_space.shape))
    torque_old = BipedVectorEnv(num_envs=N_ENVS, num_threads=THREADS, robot=robot,
                                action_mode="torque", max_episode_steps=1000,
                                compiled_step=False)
    torque_old.reset(seed=0)
    closers.append(torque_old)
    probes["batched torque x2 threads, per-env step"] = _physics_probe(
        torque_old, _torque_cycle(torque.action_space.shape))
    model = torque.envs[0].model
    probes["raw mj_step replay x2 threads"] = _raw_threads(model, states, ctrls, THREADS)
    probes["raw mj_step replay x1 thread"] = _raw_threads(model, states, ctrls, 1)
    probes["mujoco.rollout replay x2 threads"], runner = _rollout(model, states, ctrls,
                                                                   THREADS)
    if ppo:
        for backend in ("batched", "dummy"):
            probes[f"PPO {backend}"] = _ppo_probe(backend, robot, 2048)
    rates: dict[str, list[float]] = {name: [] for name in probes}
    window = seconds / rounds
    for probe in probes.values():
        probe()  # warm: compiles, first resets, PPO's first rollout
    for _ in range(rounds):
        for name, probe in probes.items():
            rates[name].append(_rate(probe, window if not name.startswith("PPO") else 0.0))
    for c in closers:
        c.close()
    runner.close()
    r = {name: np.asarray(v) for name, v in rates.items()}
    row: dict[str, Any] = {name: {"per_s": float(np.median(v)),
                                  "unit": "physics steps" if ("torque" in name or "raw" in name
                                                              or "rollout" in name)
                                  else "env steps"} for name, v in r.items()}

    ratios = [  # (row, numerator probe, denominator probe)
        ("batched residual / single env", "batched residual x2 threads", "single env residual"),
        ("batched residual x2 / x1 threads", "batched residual x2 threads",
         "batched residual x1 threads"),
        ("batched residual / SubprocVecEnv x2", "batched residual x2 threads",
         "SubprocVecEnv residual x2 workers"),
        ("batched torque / raw 2 threads", "batched torque x2 threads",
         "raw mj_step replay x2 threads"),
        ("batched torque / rollout 2 threads", "batched torque x2 threads",
         "mujoco.rollout replay x2 threads"),
        ("batched torque / raw 2 threads, actions drawn per step",
         "batched torque x2 threads, actions drawn per step", "raw mj_step replay x2 threads"),
        ("raw 2 threads / 1 thread", "raw mj_step replay x2 threads",
         "raw mj_step replay x1 thread"),
        ("batched residual x2 / x1 threads, per-env step",
         "batched residual x2 threads, per-env step", "batched residual x1 threads, per-env step"),
        ("batched residual x1: compiled / per-env step", "batched residual x1 threads",
         "batched residual x1 threads, per-env step"),
        ("batched residual x2: compiled / per-env step", "batched residual x2 threads",
         "batched residual x2 threads, per-env step"),
        ("batched torque x2: compiled / per-env step", "batched torque x2 threads",
         "batched torque x2 threads, per-env step"),
        ("batched residual / single env, per-env step",
         "batched residual x2 threads, per-env step", "single env residual"),
    ] + ([("PPO batched / DummyVecEnv", "PPO batched", "PPO dummy")] if ppo else [])
    for name, a, b in ratios:
        row[name] = {"ratio": float(np.median(r[a] / r[b])),
                     "per_round": (r[a] / r[b]).round(3).tolist()}
    for mode in ("residual", "torque"):
        row[f"serial fraction {mode}"] = serial_fraction(robot, mode)
        row[f"serial fraction {mode}, per-env step"] = serial_fraction(robot, mode,
                                                                      compiled=False)
    return row


def measure_batched(seconds: float, rounds: int = 5, robots: Sequence[str] = ROBOTS,
                    ppo: bool = True) -> dict[str, Any]:
    for robot in robots:
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r}; valid choices: {list(ROBOTS)}")
    import os

    load = os.getloadavg()  # other work on the machine depresses the thread ratios
    results: dict[str, Any] = {"n_envs": N_ENVS, "threads": THREADS, "rounds": rounds,
                               "seconds_per_probe": seconds, "cpu_count": os.cpu_count(),
                               "load_average_1min_before": load[0],
                               "robots": {r: _robot_rows(r, seconds, rounds, ppo)
                                          for r in robots}}
    results["targets"] = [
        {"robot": robot, "row": name, "target": text, "minimum": minimum,
         "measured": row[name]["ratio"], "met": bool(row[name]["ratio"] >= minimum)}
        for robot, row in results["robots"].items()
        for name, minimum, text in BATCHED_TARGETS if name in row]
    return results


def table_batched(results: dict[str, Any]) -> str:
    lines = [f"N = {results['n_envs']} envs, {results['threads']} threads; medians of "
             f"{results['rounds']} interleaved rounds; {results['cpu_count']} CPUs, 1-min load "
             f"average {results.get('load_average_1min_before', float('nan')):.2f} before the "
             "run", "",
             "| robot | row | per second | ratio |", "|---|---|---:|---:|"]
    for robot, row in results["robots"].items():
        for name, e in row.items():
            if name.startswith("serial fraction"):
                continue
            if "per_s" in e:
                lines.append(f"| {robot} | {name} | {e['per_s']:,.0f} {e['unit']} | |")
            else:
                lines.append(f"| {robot} | {name} | | {e['ratio']:.2f} |")
    lines += ["", "| robot | mode | step | serial fraction | µs per env step (serial) | "
              "Amdahl 2 / 16 / 64 cores | GIL bound 2 / 16 / 64 |",
              "|---|---|---|---:|---:|---|---|"]
    for robot, row in results["robots"].items():
        for mode, tag in (("residual", ""), ("torque", ""), ("residual", ", per-env step"),
                          ("torque", ", per-env step")):
            s = row.get(f"serial fraction {mode}{tag}")
            if s is None:
                continue
            path = "per-env" if tag else "compiled"
            lines.append(f"| {robot} | {mode} | {path} | {s['serial_fraction']:.2f} | "
                         f"{s['us_per_env_step']:.0f} ({s['us_serial_per_env_step']:.0f}) | "
                         f"{s['amdahl_2']:.2f} / {s['amdahl_16']:.2f} / "
                         f"{s['amdahl_64']:.2f} | {s['gil_bound_2']:.2f} / "
                         f"{s['gil_bound_16']:.2f} / {s['gil_bound_64']:.2f} |")
    lines += ["", "| robot | target | measured | met |", "|---|---|---:|---|"]
    for t in results["targets"]:
        lines.append(f"| {t['robot']} | {t['target']} | {t['measured']:.2f} | "
                     f"{'yes' if t['met'] else 'no'} |")
    return "\n".join(lines)

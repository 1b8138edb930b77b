"""Where the batched torque step's time goes (issue 11's torque row), printed as a table.

    python benchmarks/torque_parts.py [--steps 2000] [--robots seven_link five_link]

Per robot, with ``bench-speed --batched``'s torque probe (N = 8 envs, small random torques drawn
before timing, so the robots fall every few dozen policy steps):

- the reset share: the fraction of sub-env steps that are a NEXT_STEP reset (no physics), and
  the mean episode length in policy steps;
- the 1-thread batch step by part, in this thread's CPU time (other load on the machine drops
  out): the compiled kernel call, the resets, the batched info, the rest;
- the compiled torque step against ``mj_step(nstep=frame_skip)`` from the same start states,
  1 thread: the cost of what the kernel adds per policy step (info read-outs, contact scan,
  observation, reward, fall check);
- with ``--ceiling SECONDS``, on 2 threads: the batched torque env and raw ``mj_step``
  replaying its recorded workload with a barrier after every batch step (8 recorded policy
  steps, each on its own MjData, the two threads taking the next; the batched env's thread
  team), each as a fraction of the plain replay (no barrier: ``bench-speed --batched``'s raw
  row), medians and quartiles of interleaved rounds of SECONDS per probe. The barrier row is
  what any vector env that returns every step gets at best.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import mujoco
import numpy as np

from bipedenv.batched_throughput import (
    N_ENVS,
    PROBE_BATCH_STEPS,
    _physics_probe,
    _rate,
    _raw_threads,
    _record,
    _torque_cycle,
)
from bipedenv.models import ROBOTS
from bipedenv.team import Team
from bipedenv.vector import BipedVectorEnv

_clock = time.thread_time
_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


def _timed(acc: dict[str, float], key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        start = _clock()
        out = fn(*args, **kwargs)
        acc[key] += _clock() - start
        return out
    return wrapped


@contextmanager
def _torque_env(robot: str, num_envs: int = N_ENVS, max_episode_steps: int = 1000
                ) -> Iterator[BipedVectorEnv]:
    """A 1-thread batched torque env, reset with seed 0, closed afterwards."""
    venv = BipedVectorEnv(num_envs=num_envs, num_threads=1, robot=robot,
                          action_mode="torque", max_episode_steps=max_episode_steps)
    try:
        venv.reset(seed=0)
        yield venv
    finally:
        venv.close()


def reset_share(robot: str, steps: int) -> tuple[float, float]:
    """(share of sub-env steps that only reset, mean episode length in policy steps), counted
    as ``bench-speed --batched``'s torque probe counts physics steps."""
    with _torque_env(robot) as venv:
        probe = _physics_probe(venv, _torque_cycle(venv.action_space.shape))
        calls = max(steps // PROBE_BATCH_STEPS, 1)
        stepped = sum(probe() for _ in range(calls)) // venv.envs[0].frame_skip
        total = PROBE_BATCH_STEPS * calls * N_ENVS
        return 1.0 - stepped / total, stepped / max(total - stepped, 1)


def step_parts(robot: str, steps: int) -> dict[str, float]:
    """Shares of a 1-thread batch step's CPU time: kernel call, resets, info, the rest."""
    with _torque_env(robot) as venv:
        act = _torque_cycle(venv.action_space.shape)
        acc = {"kernel call": 0.0, "resets": 0.0, "batched info": 0.0}
        for env in venv.envs:  # an autoreset is the stepper's compiled reset where it has one
            env.reset = _timed(acc, "resets", env.reset)  # type: ignore[method-assign]
        for stepper in venv._steppers:
            assert stepper is not None
            stepper.reset = _timed(acc, "resets", stepper.reset)  # type: ignore[method-assign]
        venv._batch_infos = _timed(acc, "batched info",  # type: ignore[method-assign]
                                   venv._batch_infos)
        for stepper in venv._steppers:
            assert stepper is not None
            stepper.step = _timed(acc, "kernel call", stepper.step)  # type: ignore[method-assign]
        for _ in range(200):  # warm up (compilation, caches)
            venv.step(act())
        for key in acc:
            acc[key] = 0.0
        start = _clock()
        for _ in range(steps):
            venv.step(act())
        total = _clock() - start
    shares = {key: value / total for key, value in acc.items()}
    shares["the rest"] = 1.0 - sum(shares.values())
    return shares


def kernel_over_raw(robot: str, repeats: int = 300) -> tuple[float, float, float]:
    """(kernel time / raw time, µs per policy step of each): 5 policy steps from the start
    state, ``repeats`` times, interleaved."""
    with _torque_env(robot, num_envs=1, max_episode_steps=100_000) as venv:
        env, stepper = venv.envs[0], venv._steppers[0]
        assert stepper is not None
        model, data = env.model, env.data
        start_state = np.empty(mujoco.mj_stateSize(model, _STATE))
        mujoco.mj_getState(model, data, start_state, _STATE)
        act = np.zeros((1, model.nu))
        kernel = raw = 0.0
        for _ in range(repeats):
            mujoco.mj_setState(model, data, start_state, _STATE)
            venv._done[:] = False
            venv._elapsed[:] = 0
            t = _clock()
            for _ in range(5):
                stepper.step(0, act, venv._obs, venv._rewards, venv._terminated,
                             venv._truncated, venv._rec, venv._elapsed, venv._done)
            kernel += _clock() - t
            mujoco.mj_setState(model, data, start_state, _STATE)
            t = _clock()
            for _ in range(5):
                mujoco.mj_step(model, data, nstep=env.frame_skip)
            raw += _clock() - t
    n = 5 * repeats
    return kernel / raw, kernel / n * 1e6, raw / n * 1e6


def barrier_ceiling(robot: str, seconds: float, rounds: int = 15
                    ) -> dict[str, tuple[float, float, float]]:
    """(median, 25th, 75th percentile) over ``rounds`` of each probe's rate over the plain raw
    replay's in the same round: the batched torque env and the raw replay with a barrier per
    batch step, both on 2 threads."""
    venv = BipedVectorEnv(num_envs=N_ENVS, num_threads=2, robot=robot, action_mode="torque",
                          max_episode_steps=1000)
    team = Team(2)
    try:
        venv.reset(seed=0)
        states, ctrls = _record(venv)
        venv.reset(seed=0)
        model = venv.envs[0].model
        fs = ctrls.shape[1]
        datas = [mujoco.MjData(model) for _ in range(N_ENVS)]
        batches = len(states) // N_ENVS

        def barrier() -> int:
            for b in range(batches):
                todo = iter(range(N_ENVS))  # next() on it is atomic under the GIL

                def job(b: int = b, todo: Iterator[int] = todo) -> None:
                    for j in todo:
                        i, data = b * N_ENVS + j, datas[j]
                        mujoco.mj_setState(model, data, states[i], _STATE)
                        data.ctrl[:] = ctrls[i, 0]
                        mujoco.mj_step(model, data, nstep=fs)

                team.run(job)
            return batches * N_ENVS * fs

        probes = {"raw": _raw_threads(model, states, ctrls, 2), "barrier": barrier,
                  "batched": _physics_probe(venv, _torque_cycle(venv.action_space.shape))}
        ratios: dict[str, list[float]] = {"barrier": [], "batched": []}
        for _ in range(rounds):
            rates = {name: _rate(probe, seconds) for name, probe in probes.items()}
            for name in ratios:
                ratios[name].append(rates[name] / rates["raw"])
        return {name: (float(np.median(r)), float(np.percentile(r, 25)),
                       float(np.percentile(r, 75))) for name, r in ratios.items()}
    finally:
        team.close()
        venv.close()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="batch steps per probe")
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    parser.add_argument("--ceiling", type=float, default=0.0, metavar="SECONDS",
                        help="also the 2-thread barrier ceiling, SECONDS per probe and round")
    parser.add_argument("--rounds", type=int, default=15, help="rounds of --ceiling")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if args.ceiling < 0 or args.rounds < 1:
        parser.error(f"--ceiling must be >= 0 and --rounds >= 1, got {args.ceiling}, "
                     f"{args.rounds}")
    print(f"torque mode, N = {N_ENVS} envs, 1 thread, {args.steps} batch steps; "
          "shares of this thread's CPU time\n")
    print("| robot | reset steps | episode (policy steps) | kernel call | resets | batched info "
          "| the rest | kernel / raw mj_step | kernel µs | raw µs |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for robot in args.robots:
        share, length = reset_share(robot, args.steps)
        parts = step_parts(robot, args.steps)
        ratio, k_us, r_us = kernel_over_raw(robot)
        print(f"| {robot} | {share:.1%} | {length:.1f} | {parts['kernel call']:.1%} | "
              f"{parts['resets']:.1%} | {parts['batched info']:.1%} | {parts['the rest']:.1%} "
              f"| {ratio:.2f} | {k_us:.0f} | {r_us:.0f} |")
    if args.ceiling > 0:
        print(f"\n2 threads, over raw mj_step replaying the same workload without a barrier; "
              f"medians [quartiles] of {args.rounds} interleaved rounds of {args.ceiling:g} s\n")
        print("| robot | raw mj_step, barrier per batch step | batched torque env |")
        print("|---|---:|---:|")
        for robot in args.robots:
            c = barrier_ceiling(robot, args.ceiling, args.rounds)
            cells = [f"{m:.3f} [{lo:.3f}-{hi:.3f}]" for m, lo, hi in (c["barrier"], c["batched"])]
            print(f"| {robot} | {cells[0]} | {cells[1]} |")


if __name__ == "__main__":
    main()

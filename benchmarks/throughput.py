"""Throughput of the bipedenv envs against raw MuJoCo and Gymnasium's Walker2d-v5.

Everything is measured in one process and one run so the ratios compare like with like on a
shared, noisy machine. Prints a table (or ``--json``).

    python benchmarks/throughput.py [--seconds 5] [--rounds 5] [--json] [--skip-vector]

--seconds is the timing budget of each probe, split over the rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from bipedenv.controllers.fast_bench import controller_costs, seconds_per_call
from bipedenv.controllers.reference import set_initial_state

import bipedenv  # noqa: F401  (registers the envs)
from bipedenv.models import ROBOTS


def _rate(fn: Callable[[], None], seconds: float, batch: int = 100) -> float:
    """Calls of ``fn`` per second."""
    return 1.0 / seconds_per_call(fn, seconds, batch)


def _env_rate(env: gym.Env, seconds: float, action: Callable[[], np.ndarray]) -> float:
    env.reset(seed=0)

    def step() -> None:
        _, _, terminated, truncated, _ = env.step(action())
        if terminated or truncated:
            env.reset()

    return _rate(step, seconds, batch=20)


def _actions(shape: tuple[int, ...], rng: np.random.Generator,
             random: bool) -> Callable[[], np.ndarray]:
    """Small random torques (the action path is exercised; falls reset the env) or zeros (a
    zero residual: the reference controller walking)."""
    zeros = np.zeros(shape, dtype=np.float32)
    if not random:
        return lambda: zeros
    return lambda: (0.05 * rng.uniform(-1, 1, shape)).astype(np.float32)


def _raw_rate(model: mujoco.MjModel, robot: str, seconds: float) -> float:
    """mj_step on the env's own compiled model, zero torque, from the walking start."""
    data = mujoco.MjData(model)
    set_initial_state(model, data, robot, np.random.default_rng(0))
    start = data.qpos.copy(), data.qvel.copy()
    count = [0]

    def step() -> None:
        mujoco.mj_step(model, data)
        count[0] += 1
        if count[0] % 500 == 0:  # stay near the walking state, where contacts are realistic
            data.qpos[:], data.qvel[:] = start
    return _rate(step, seconds, batch=500)


def _vector_rates(env_id: str, kwargs: dict[str, Any], seconds: float) -> dict[str, float]:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    out: dict[str, float] = {}
    for n in (1, 2):
        for name, make in (
            ("SyncVectorEnv", lambda n=n: gym.make_vec(env_id, n, vectorization_mode="sync",
                                                       **kwargs)),
            ("AsyncVectorEnv", lambda n=n: gym.make_vec(env_id, n, vectorization_mode="async",
                                                        **kwargs)),
        ):
            venv = make()
            venv.reset(seed=0)
            zeros = np.zeros(venv.action_space.shape, dtype=np.float32)
            rate = _rate(lambda venv=venv, zeros=zeros: venv.step(zeros), seconds, batch=10)
            out[f"{name} x{n}"] = rate * n
            venv.close()
        sb3 = make_vec_env(env_id, n_envs=n, vec_env_cls=SubprocVecEnv, env_kwargs=kwargs)
        sb3.reset()
        zeros = np.zeros((n, *sb3.action_space.shape), dtype=np.float32)
        out[f"SubprocVecEnv x{n}"] = _rate(lambda sb3=sb3, zeros=zeros: sb3.step(zeros),
                                            seconds, batch=10) * n
        sb3.close()
    return out


def _rollout_rates(model: mujoco.MjModel, robot: str, seconds: float) -> dict[str, float]:
    """mujoco.rollout: batched open-loop torque rollouts, physics steps per second."""
    from mujoco import rollout

    data = mujoco.MjData(model)
    set_initial_state(model, data, robot, np.random.default_rng(0))
    size = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    state = np.empty(size)
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    n_batch, horizon = 8, 500
    initial = np.tile(state, (n_batch, 1))
    rng = np.random.default_rng(0)
    control = rng.uniform(-0.2, 0.2, (n_batch, horizon, model.nu)) * model.actuator_ctrlrange[:, 1]
    out = {}
    for threads in (1, 2):
        datas = [mujoco.MjData(model) for _ in range(threads)]
        with rollout.Rollout(nthread=threads) as r:
            rate = _rate(lambda r=r, datas=datas: r.rollout(model, datas, initial, control),
                         seconds, batch=1)
        out[f"rollout {threads} thread{'s' if threads > 1 else ''}"] = rate * n_batch * horizon
    return out


def _median_ratios(rates: dict[str, list[float]], raw: list[float]) -> dict[str, float]:
    return {k: float(np.median(np.asarray(v) / np.asarray(raw))) for k, v in rates.items()}


def _robot_rows(robot: str, seconds: float, rounds: int, vector: bool) -> dict[str, Any]:
    """All rows of one robot. Every probe is timed once per round, rounds interleaved, so slow
    drifts of the machine's load hit every probe alike; ratios are medians of per-round ratios."""
    envs = {
        "env torque": gym.make("BTSLIPWalker-v0", robot=robot, action_mode="torque"),
        "env torque, reference_in_loop=False": gym.make(
            "BTSLIPWalker-v0", robot=robot, action_mode="torque", reference_in_loop=False),
        "env residual": gym.make("BTSLIPWalker-v0", robot=robot, action_mode="residual"),
    }
    first = envs["env torque"].unwrapped
    frame_skip = first.frame_skip
    model = first.model
    rng = np.random.default_rng(0)
    acts = {name: _actions(env.action_space.shape, rng, random=name.startswith("env torque"))
            for name, env in envs.items()}
    raw: list[float] = []
    physics: dict[str, list[float]] = {name: [] for name in envs}
    window = seconds / rounds
    for _ in range(rounds):
        raw.append(_raw_rate(model, robot, window))
        for name, env in envs.items():
            physics[name].append(_env_rate(env, window, acts[name]) * frame_skip)
    for env in envs.values():
        env.close()
    raw_median = float(np.median(raw))
    ratios = _median_ratios(physics, raw)
    row: dict[str, Any] = {"raw mj_step": {"physics_steps_per_s": raw_median, "ratio_to_raw": 1.0}}
    for name, rates in physics.items():
        rate = float(np.median(rates))
        row[name] = {"env_steps_per_s": rate / frame_skip, "physics_steps_per_s": rate,
                     "ratio_to_raw": ratios[name]}
    # The controller alone, both implementations against mj_step, in its own interleaved rounds.
    costs = controller_costs(robot, seconds / rounds, rounds)
    for impl in ("fast", "python"):
        row[f"controller alone ({impl})"] = {
            "us_per_call": costs[impl], "ratio_to_mj_step_cost": costs[impl] / costs["mj_step"]}
    for name, rate in _rollout_rates(model, robot, seconds / 2).items():
        row[name] = {"physics_steps_per_s": rate, "ratio_to_raw": rate / raw_median}
    if vector:
        for name, rate in _vector_rates("BTSLIPWalker-v0", {"robot": robot,
                                                            "action_mode": "residual"},
                                        seconds / 2).items():
            row[name] = {"env_steps_per_s": rate, "physics_steps_per_s": rate * frame_skip,
                         "ratio_to_raw": rate * frame_skip / raw_median}
        for kind in ("SyncVectorEnv", "AsyncVectorEnv", "SubprocVecEnv"):
            row[f"{kind} x2 / x1"] = {
                "ratio": row[f"{kind} x2"]["env_steps_per_s"]
                / row[f"{kind} x1"]["env_steps_per_s"]}
    row["_frame_skip"] = frame_skip
    return row


def measure(seconds: float, vector: bool, rounds: int = 5) -> dict[str, Any]:
    results: dict[str, Any] = {"robots": {}, "rounds": rounds, "seconds_per_probe": seconds}
    for robot in ROBOTS:
        row = _robot_rows(robot, seconds, rounds, vector)
        results["frame_skip"] = row.pop("_frame_skip")
        results["robots"][robot] = row
    walker = gym.make("Walker2d-v5")
    walker_fs = walker.unwrapped.frame_skip
    wmodel = walker.unwrapped.model
    wdata = mujoco.MjData(wmodel)
    env_rates, raw_rates = [], []
    for _ in range(rounds):
        env_rates.append(_env_rate(walker, seconds / rounds, walker.action_space.sample))
        raw_rates.append(_rate(lambda: mujoco.mj_step(wmodel, wdata), seconds / rounds,
                               batch=500))
    results["walker2d_v5"] = {
        "env_steps_per_s": float(np.median(env_rates)),
        "physics_steps_per_s": float(np.median(env_rates)) * walker_fs,
        "raw_physics_steps_per_s": float(np.median(raw_rates)),
        "ratio_to_raw": float(np.median(np.asarray(env_rates) * walker_fs / raw_rates)),
        "frame_skip": walker_fs,
    }
    results["cpu_count"] = os.cpu_count()
    return results


def _fmt(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def _table(results: dict[str, Any]) -> str:
    lines = [f"frame_skip = {results['frame_skip']} (one env step = frame_skip physics steps); "
             f"medians of {results['rounds']} interleaved rounds", "",
             "| robot | what | env steps/s | physics steps/s | ratio to raw | µs/call |",
             "|---|---|---:|---:|---:|---:|"]
    for robot, row in results["robots"].items():
        for name, e in row.items():
            ratio = e.get("ratio_to_raw", e.get("ratio", e.get("ratio_to_mj_step_cost")))
            lines.append(f"| {robot} | {name} | {_fmt(e.get('env_steps_per_s'), ',.0f')} | "
                         f"{_fmt(e.get('physics_steps_per_s'), ',.0f')} | {_fmt(ratio, '.2f')} | "
                         f"{_fmt(e.get('us_per_call'), '.1f')} |")
    w = results["walker2d_v5"]
    lines.append(f"| Walker2d-v5 (frame_skip {w['frame_skip']}) | env, random actions | "
                 f"{w['env_steps_per_s']:,.0f} | {w['physics_steps_per_s']:,.0f} | "
                 f"{w['ratio_to_raw']:.2f} | – |")
    lines += ["", "ratio to raw: physics steps/s over raw mj_step on the same model (controller "
              "alone: its cost in mj_steps; 'x2 / x1': env steps/s of 2 workers over 1)."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=5.0, help="timing budget per probe")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--skip-vector", action="store_true", help="skip the vector-env rows")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved timing rounds")
    args = parser.parse_args(argv)
    if args.seconds <= 0:
        parser.error(f"--seconds must be > 0, got {args.seconds}")
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    results = measure(args.seconds, vector=not args.skip_vector, rounds=args.rounds)
    print(json.dumps(results, indent=2) if args.json else _table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

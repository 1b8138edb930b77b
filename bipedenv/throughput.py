"""Throughput of the bipedenv envs against raw MuJoCo and Gymnasium's Walker2d-v5, in one run.

    bipedenv bench-speed [--seconds 5] [--rounds 5] [--json] [--skip-vector] [--robot NAME]
    python benchmarks/throughput.py ...          # the same

Everything is measured in one process and one run so the ratios compare like with like on a
shared, noisy machine: every probe is timed once per round, the rounds interleaved, and each
ratio is the median of its per-round ratios. ``--seconds`` is the timing budget of each probe,
split over the rounds. The table ends with the issue's targets, met or not, in this run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import bipedenv  # noqa: F401  (registers the envs)
from bipedenv.argtypes import float_in, int_in
from bipedenv.controllers.reference import set_initial_state
from bipedenv.fast_bench import controller_costs, seconds_per_call
from bipedenv.models import ROBOTS

__all__ = ["TARGETS", "add_arguments", "main", "measure", "run", "table", "targets"]

ENV_ID = "BTSLIPWalker-v0"
# The module prefix makes worker processes started by spawn/forkserver (SB3's default) import
# bipedenv, which registers the id, whatever the parent's main module is.
_WORKER_ENV_ID = f"bipedenv:{ENV_ID}"
VECTOR_KINDS: tuple[str, ...] = ("SyncVectorEnv", "AsyncVectorEnv", "SubprocVecEnv")
# (row, minimum ratio, what the issue asks): the torque and residual rows are physics steps/s
# over raw mj_step on the same model; the vector rows 2 workers' env steps/s over 1 worker's.
# SyncVectorEnv steps its envs one after the other in one process, so it is reported, not held
# to the scaling target.
TARGETS: tuple[tuple[str, float, str], ...] = (
    ("env torque", 0.9, "torque mode >= 0.9 x raw mj_step"),
    ("env residual", 0.5, "residual mode >= 0.5 x raw mj_step"),
    ("AsyncVectorEnv x2 / x1", 1.6, "2 workers >= 1.6 x 1 worker"),
    ("SubprocVecEnv x2 / x1", 1.6, "2 workers >= 1.6 x 1 worker"),
)


def _rate(fn: Callable[[], None], seconds: float, batch: int = 100) -> float:
    """Calls of ``fn`` per second."""
    return 1.0 / seconds_per_call(fn, seconds, batch)


def _env_step(env: gym.Env, action: Callable[[], np.ndarray]) -> None:
    _, _, terminated, truncated, _ = env.step(action())
    if terminated or truncated:
        env.reset()


def _actions(shape: tuple[int, ...], rng: np.random.Generator,
             random: bool) -> Callable[[], np.ndarray]:
    """Small random torques (the action path is exercised; falls reset the env) or zeros (a
    zero residual: the reference controller walking)."""
    zeros = np.zeros(shape, dtype=np.float32)
    if not random:
        return lambda: zeros
    return lambda: (0.05 * rng.uniform(-1, 1, shape)).astype(np.float32)


def _raw_stepper(model: mujoco.MjModel, robot: str) -> Callable[[], None]:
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
    return step


_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # everything mj_step reads, warm start included


def _recorded_physics(env: gym.Env, action: Callable[[], np.ndarray],
                      steps: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """What the env's physics does over ``steps`` policy steps of its probe (falls reset): the
    MuJoCo state before each step and the torques of each of its physics steps."""
    base = env.unwrapped
    model, data, fs = base.model, base.data, base.frame_skip
    size = mujoco.mj_stateSize(model, _STATE)
    states, ctrls = np.empty((steps, size)), np.empty((steps, fs, model.nu))
    residual = getattr(base, "action_mode", "torque") == "residual"  # Walker2d: held torques
    for i in range(steps):
        mujoco.mj_getState(model, data, states[i], _STATE)
        _, _, terminated, truncated, _ = env.step(action())
        # Residual torques change at every physics step (the env keeps them for its cost);
        # torque-mode torques are held over the policy step.
        ctrls[i] = base._applied if residual else data.ctrl
        if terminated or truncated:
            env.reset()
    return states, ctrls


def _replay_stepper(model: mujoco.MjModel, states: np.ndarray,
                    ctrls: np.ndarray) -> Callable[[], None]:
    """Raw mj_step on the recorded physics: one call per policy step restores its state (about
    1 % of the 10 physics steps) and steps it with the recorded torques, a held torque as one
    ``mj_step(nstep)`` call, per-step torques one ``mj_step`` each."""
    data = mujoco.MjData(model)
    held = bool(np.all(ctrls == ctrls[:, :1]))
    fs, n = ctrls.shape[1], len(states)
    count = [0]

    def step() -> None:
        i = count[0] % n
        count[0] += 1
        mujoco.mj_setState(model, data, states[i], _STATE)
        if held:
            data.ctrl[:] = ctrls[i, 0]
            mujoco.mj_step(model, data, nstep=fs)
        else:
            for row in ctrls[i]:
                data.ctrl[:] = row
                mujoco.mj_step(model, data)
    return step


def _make_vectors(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Every vector env of the table, built up front so their rounds can interleave."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venvs: dict[str, Any] = {}
    for n in (1, 2):
        for kind, mode in (("SyncVectorEnv", "sync"), ("AsyncVectorEnv", "async")):
            venv = gym.make_vec(_WORKER_ENV_ID, n, vectorization_mode=mode, **kwargs)
            venv.reset(seed=0)
            venvs[f"{kind} x{n}"] = venv
        sb3 = make_vec_env(_WORKER_ENV_ID, n_envs=n, vec_env_cls=SubprocVecEnv,
                           env_kwargs=kwargs)
        sb3.reset()
        venvs[f"SubprocVecEnv x{n}"] = sb3
    return venvs


def _vector_step(name: str, venv: Any) -> Callable[[], None]:
    n = int(name.rsplit("x", 1)[1])
    if name.startswith("SubprocVecEnv"):
        zeros = np.zeros((n, *venv.action_space.shape), dtype=np.float32)
    else:
        zeros = np.zeros(venv.action_space.shape, dtype=np.float32)
    return lambda: venv.step(zeros)  # autoreset: both APIs reset finished envs themselves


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


def _robot_rows(robot: str, seconds: float, rounds: int, vector: bool) -> dict[str, Any]:
    """All rows of one robot. Every probe is timed once per round, rounds interleaved, so slow
    drifts of the machine's load hit every probe alike; ratios are medians of per-round ratios.

    Each env probe has its own raw baseline: mj_step replaying the physics that probe runs
    (its states and torques, recorded first), because the cost of a physics step depends on
    the state (a robot lying on the heightfield costs 1.4-1.9x one on its feet)."""
    envs = {
        "env torque": gym.make(ENV_ID, robot=robot, action_mode="torque"),
        "env torque, reference_in_loop=True": gym.make(
            ENV_ID, robot=robot, action_mode="torque", reference_in_loop=True),
        "env residual": gym.make(ENV_ID, robot=robot, action_mode="residual"),
    }
    first = envs["env torque"].unwrapped
    frame_skip = first.frame_skip
    model = first.model
    probes: dict[str, Callable[[], None]] = {}
    raw_of: dict[str, str] = {}
    for name, env in envs.items():
        env.reset(seed=0)
        torque = name.startswith("env torque")
        act = _actions(env.action_space.shape, np.random.default_rng(0), random=torque)
        raw_name = f"raw mj_step, replay of '{name}'"
        probes[raw_name] = _replay_stepper(model, *_recorded_physics(env, act))
        raw_of[name] = raw_name
        env.reset(seed=0)
        act = _actions(env.action_space.shape, np.random.default_rng(0), random=torque)
        probes[name] = lambda env=env, act=act: _env_step(env, act)
    probes["raw mj_step, zero torque from the walking start"] = _raw_stepper(model, robot)
    venvs = _make_vectors({"robot": robot, "action_mode": "residual"}) if vector else {}
    probes.update({name: _vector_step(name, v) for name, v in venvs.items()})
    for name in venvs:
        raw_of[name] = raw_of["env residual"]  # the vector envs run residual mode
    window = seconds / rounds
    rates: dict[str, list[float]] = {name: [] for name in probes}
    for _ in range(rounds):
        for name, probe in probes.items():
            batch = 500 if name.endswith("walking start") else 20 if name in envs else 10
            rates[name].append(_rate(probe, window, batch=batch))
    for env in envs.values():
        env.close()
    for venv in venvs.values():
        venv.close()

    row: dict[str, Any] = {}
    physics: dict[str, np.ndarray] = {}
    for name, per_round in rates.items():
        if name.startswith("raw"):
            steps = np.asarray(per_round) * (1 if name.endswith("walking start") else frame_skip)
            physics[name] = steps
            row[name] = {"physics_steps_per_s": float(np.median(steps)), "ratio_to_raw": 1.0}
            continue
        workers = int(name.rsplit("x", 1)[1]) if name in venvs else 1
        env_steps = np.asarray(per_round) * workers  # a vector step steps every worker's env
        raw = physics[raw_of[name]]
        row[name] = {"env_steps_per_s": float(np.median(env_steps)),
                     "physics_steps_per_s": float(np.median(env_steps)) * frame_skip,
                     "ratio_to_raw": float(np.median(env_steps * frame_skip / raw)),
                     "raw": raw_of[name]}
        if name.endswith("x2"):
            one = np.asarray(rates[name[:-1] + "1"])
            row[f"{name[:-3]} x2 / x1"] = {"ratio": float(np.median(env_steps / one)),
                                           "per_round": (env_steps / one).round(3).tolist()}
    # The controller alone, both implementations against mj_step, in its own interleaved rounds.
    costs = controller_costs(robot, window, rounds)
    for impl in ("fast", "python"):
        row[f"controller alone ({impl})"] = {
            "us_per_call": costs[impl], "ratio_to_mj_step_cost": costs[impl] / costs["mj_step"]}
    walking = row["raw mj_step, zero torque from the walking start"]["physics_steps_per_s"]
    for name, rate in _rollout_rates(model, robot, seconds / 2).items():
        # the same open-loop falls as that raw row: a C loop instead of one Python call a step
        row[name] = {"physics_steps_per_s": rate, "ratio_to_raw": rate / walking}
    row["_frame_skip"] = frame_skip
    return row


def measure(seconds: float, vector: bool, rounds: int = 5,
            robots: Sequence[str] = ROBOTS) -> dict[str, Any]:
    """The whole table as one JSON-able dict."""
    for robot in robots:
        if robot not in ROBOTS:
            raise ValueError(f"unknown robot {robot!r}; valid choices: {list(ROBOTS)}")
    results: dict[str, Any] = {"robots": {}, "rounds": rounds, "seconds_per_probe": seconds,
                               "env_id": ENV_ID}
    for robot in robots:
        row = _robot_rows(robot, seconds, rounds, vector)
        results["frame_skip"] = row.pop("_frame_skip")
        results["robots"][robot] = row
    walker = gym.make("Walker2d-v5")
    walker.reset(seed=0)
    walker.action_space.seed(0)
    walker_fs = walker.unwrapped.frame_skip
    wmodel = walker.unwrapped.model
    wdata = mujoco.MjData(wmodel)
    replay = _replay_stepper(wmodel, *_recorded_physics(walker, walker.action_space.sample))
    walker.reset(seed=0)
    env_rates, raw_rates, replay_rates = [], [], []
    for _ in range(rounds):
        env_rates.append(_rate(lambda: _env_step(walker, walker.action_space.sample),
                               seconds / rounds, batch=20) * walker_fs)
        raw_rates.append(_rate(lambda: mujoco.mj_step(wmodel, wdata), seconds / rounds,
                               batch=500))
        replay_rates.append(_rate(replay, seconds / rounds, batch=20) * walker_fs)
    walker.close()
    env_arr = np.asarray(env_rates)
    results["walker2d_v5"] = {
        "env_steps_per_s": float(np.median(env_arr)) / walker_fs,
        "physics_steps_per_s": float(np.median(env_arr)),
        "raw_physics_steps_per_s": float(np.median(raw_rates)),
        "replay_physics_steps_per_s": float(np.median(replay_rates)),
        # as the bipedenv rows: over mj_step replaying its own physics (random actions, falls)
        "ratio_to_raw": float(np.median(env_arr / replay_rates)),
        # over mj_step from its initial state with zero torque (it falls and lies)
        "ratio_to_zero_torque_raw": float(np.median(env_arr / raw_rates)),
        "frame_skip": walker_fs,
    }
    results["cpu_count"] = os.cpu_count()
    results["targets"] = targets(results)
    return results


def profile_step(robot: str, mode: str, steps: int = 3000) -> dict[str, float]:
    """Microseconds per env step spent in each part of ``env.step``, timed in place (each part
    wrapped by a timer, ~0.3 us per call) while the env runs its benchmark workload, and the raw
    physics of the same steps (their replay). Timed in place rather than in isolation because
    the Python parts run with caches cold from the physics, about 2x their timeit cost."""
    import time

    env = gym.make(ENV_ID, robot=robot, action_mode=mode)
    base = env.unwrapped
    act = _actions(env.action_space.shape, np.random.default_rng(0), random=mode == "torque")
    env.reset(seed=0)
    states, ctrls = _recorded_physics(env, act, steps=steps)
    replay = _replay_stepper(base.model, states, ctrls)
    spent: dict[str, float] = {}
    depth = [0]

    def timed(owner: Any, name: str, label: str) -> None:
        inner = getattr(owner, name)
        sub = label.startswith(" ")  # a part of the physics loop, listed under it

        def call(*args: Any, **kwargs: Any) -> Any:
            # A part called from inside another (the observation a reset builds) counts to the
            # outer one only, so the top-level parts add up to the step.
            counts = depth[0] == 0 or sub
            depth[0] += 1
            t = time.perf_counter()
            try:
                return inner(*args, **kwargs)
            finally:
                depth[0] -= 1
                if counts:
                    spent[label] = spent.get(label, 0.0) + time.perf_counter() - t
        setattr(owner, name, call)

    parts = [(base, "_check_action", "action check"),
             (base, "_simulate", "physics loop (_simulate)"),
             (base._reference, "compute", "  reference controller calls"),
             (base.physics, "scan_contacts", "contact scan"),
             (base.physics, "trunk_height", "trunk height (hfield lookup)"),
             (base, "_fall_cause", "fall check"), (base, "_get_obs", "observation"),
             (base, "_info", "info dict"), (env, "reset", "resets (amortised)")]
    for owner, name, label in parts:
        timed(owner, name, label)
    env.reset(seed=0)
    spent.clear()  # only the resets of the timed loop
    act = _actions(env.action_space.shape, np.random.default_rng(0), random=mode == "torque")
    start = time.perf_counter()
    for _ in range(steps):
        _env_step(env, act)
    total = time.perf_counter() - start
    env.close()
    start = time.perf_counter()
    for _ in range(steps):
        replay()
    physics = time.perf_counter() - start
    out = {"env step, total": total, "raw physics of the same steps (replay)": physics}
    out.update(spent)
    out["rest of step() (rewards, wrappers, dict merge)"] = total - sum(
        v for k, v in spent.items() if not k.startswith(" "))
    return {k: v / steps * 1e6 for k, v in out.items()}


def targets(results: dict[str, Any]) -> list[dict[str, Any]]:
    """Each target of :data:`TARGETS` against the measured rows (rows not measured: skipped)."""
    out = []
    for robot, row in results["robots"].items():
        for name, minimum, text in TARGETS:
            if name not in row:
                continue
            value = row[name].get("ratio_to_raw", row[name].get("ratio"))
            out.append({"robot": robot, "row": name, "target": text, "minimum": minimum,
                        "measured": value, "met": bool(value >= minimum)})
    return out


def _fmt(value: float | None, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def table(results: dict[str, Any]) -> str:
    """Markdown tables: the rates, then the targets."""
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
    lines.append(f"| Walker2d-v5 (frame_skip {w['frame_skip']}) | raw mj_step, replay of 'env' | "
                 f"– | {w['replay_physics_steps_per_s']:,.0f} | 1.00 | – |")
    lines.append(f"| Walker2d-v5 | raw mj_step, zero torque from its initial state | – | "
                 f"{w['raw_physics_steps_per_s']:,.0f} | "
                 f"{w['raw_physics_steps_per_s'] / w['replay_physics_steps_per_s']:.2f} | – |")
    lines.append(f"| Walker2d-v5 | env, random actions | "
                 f"{w['env_steps_per_s']:,.0f} | {w['physics_steps_per_s']:,.0f} | "
                 f"{w['ratio_to_raw']:.2f} (zero-torque raw: "
                 f"{w['ratio_to_zero_torque_raw']:.2f}) | – |")
    lines += ["", "ratio to raw: physics steps/s over raw mj_step on the same model replaying "
              "the physics of that env row (vector envs: of 'env residual', the mode they run; "
              "rollout rows: over the zero-torque row, the same falls); controller alone: its "
              "cost in mj_steps; 'x2 / x1': env steps/s of 2 workers over 1.", "",
              "| robot | target | measured | met |", "|---|---|---:|---|"]
    for t in results["targets"]:
        lines.append(f"| {t['robot']} | {t['target']} ({t['row']}) | {t['measured']:.2f} | "
                     f"{'yes' if t['met'] else 'no'} |")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seconds", type=float_in(0.01, 3600.0), default=5.0,
                        help="timing budget per probe (s, at most an hour)")
    parser.add_argument("--rounds", type=int_in(1, 1000), default=5,
                        help="interleaved timing rounds")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--skip-vector", action="store_true", help="skip the vector-env rows")
    parser.add_argument("--robot", action="append", choices=ROBOTS,
                        help="measure only this robot (repeatable; default: both)")
    parser.add_argument("--profile", choices=("torque", "residual"), default=None,
                        help="instead: where an env step's time goes in this action mode")
    parser.add_argument("--batched", action="store_true",
                        help="instead: the native batched vector env's table "
                             "(bipedenv.batched_throughput)")
    parser.add_argument("--no-ppo", action="store_true",
                        help="with --batched: leave out the PPO training rows")


def run(args: argparse.Namespace) -> int:
    """Measure and print; a bad argument raises ``ValueError`` naming it."""
    if not args.seconds > 0:
        raise ValueError(f"--seconds must be > 0, got {args.seconds}")
    if args.rounds < 1:
        raise ValueError(f"--rounds must be >= 1, got {args.rounds}")
    if args.profile:
        robots = args.robot or ROBOTS
        rows = {r: profile_step(r, args.profile) for r in robots}
        if args.json:
            print(json.dumps(rows, indent=2))
            return 0
        print(f"µs per env step, {args.profile} mode (timed in place)\n")
        print("| part | " + " | ".join(robots) + " |\n|---|" + "---:|" * len(robots))
        for part in rows[robots[0]]:
            print(f"| {part} | " + " | ".join(f"{rows[r].get(part, 0.0):.1f}" for r in robots)
                  + " |")
        return 0
    if args.batched:
        from bipedenv.batched_throughput import measure_batched, table_batched

        found = measure_batched(args.seconds, args.rounds, args.robot or ROBOTS,
                                ppo=not args.no_ppo)
        print(json.dumps(found, indent=2) if args.json else table_batched(found))
        return 0
    results = measure(args.seconds, vector=not args.skip_vector, rounds=args.rounds,
                      robots=args.robot or ROBOTS)
    print(json.dumps(results, indent=2) if args.json else table(results))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except ValueError as err:
        parser.error(str(err))
    return 2


if __name__ == "__main__":
    sys.exit(main())

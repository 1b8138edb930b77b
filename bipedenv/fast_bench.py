"""Cost of a reference-controller call, "python" vs "fast", against ``mj_step``, in one run.

    python -m bipedenv.fast_bench [--seconds 1] [--rounds 5] [--json]
    python -m bipedenv.fast_bench --profile python   # pyinstrument, both robots

Per robot: states are recorded along the Python controller's own walk; each timing loop writes
one of them into ``MjData`` and calls the controller (the write alone is timed and subtracted);
``mj_step`` runs on the same model from the walking start (reset every 500 steps so contacts
stay realistic). The three are timed in turn for ``--rounds`` rounds and the medians reported,
so a shared, noisy machine loads them alike. (A script of the package, not of
``controllers/``: it builds the robots' models, which the controllers library does not import.)
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import mujoco
import numpy as np

from bipedenv.controllers.reference import ROBOTS, ReferenceController, set_initial_state
from bipedenv.models import build_model

__all__ = ["controller_costs", "main", "seconds_per_call"]


def seconds_per_call(fn: Callable[[], None], seconds: float, batch: int = 200) -> float:
    """Mean seconds per call of ``fn``, timed over at least ``seconds`` after a warm-up batch."""
    for _ in range(batch):  # warm-up
        fn()
    n = 0
    start = time.perf_counter()
    while True:
        for _ in range(batch):
            fn()
        n += batch
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return elapsed / n


def _recorded_states(model: mujoco.MjModel, data: mujoco.MjData, robot: str,
                     controllers: list[ReferenceController],
                     steps: int = 2000) -> list[tuple[np.ndarray, np.ndarray]]:
    """Walk ``steps`` from the nominal start driven by ``controllers[0]`` (the others are
    called on the same states); every 10th state."""
    set_initial_state(model, data, robot, np.random.default_rng(0))
    states = []
    for i in range(steps):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controllers[0](model, data)
        for other in controllers[1:]:
            other(model, data)  # compiles (or loads the cache) outside any timing
        mujoco.mj_step2(model, data)
        if i % 10 == 0:
            states.append((data.qpos.copy(), data.qvel.copy()))
    return states


def profile(robot: str, implementation: str, calls: int = 100_000) -> str:
    """pyinstrument text profile of ``calls`` controller calls on recorded walking states."""
    from pyinstrument import Profiler

    model = build_model(robot).model
    data = mujoco.MjData(model)
    controller = ReferenceController(model, robot, implementation=implementation)
    states = _recorded_states(model, data, robot, [controller])
    profiler = Profiler(interval=1e-4)
    profiler.start()
    for i in range(calls):
        qpos, qvel = states[i % len(states)]
        data.qpos[:] = qpos
        data.qvel[:] = qvel
        controller(model, data)
    profiler.stop()
    return str(profiler.output_text(unicode=False, color=False))


def controller_costs(robot: str, seconds: float = 1.0, rounds: int = 5) -> dict[str, float]:
    """Median microseconds per call of ``mj_step`` and of both implementations (jt mapping)."""
    model = build_model(robot).model
    data = mujoco.MjData(model)
    impls = {name: ReferenceController(model, robot, implementation=name)
             for name in ("python", "fast")}
    set_initial_state(model, data, robot, np.random.default_rng(0))
    start = data.qpos.copy(), data.qvel.copy()
    states = _recorded_states(model, data, robot, [impls["python"], impls["fast"]])
    mujoco.mj_forward(model, data)
    k = [0]

    def write() -> None:
        qpos, qvel = states[k[0] % len(states)]
        k[0] += 1
        data.qpos[:] = qpos
        data.qvel[:] = qvel

    def caller(controller: ReferenceController) -> Callable[[], None]:
        def call() -> None:
            write()
            controller(model, data)
        return call

    step_data = mujoco.MjData(model)
    step_data.qpos[:], step_data.qvel[:] = start
    count = [0]

    def step() -> None:
        mujoco.mj_step(model, step_data)
        count[0] += 1
        if count[0] % 500 == 0:
            step_data.qpos[:], step_data.qvel[:] = start

    samples: dict[str, list[float]] = {"mj_step": [], "python": [], "fast": []}
    for _ in range(rounds):
        samples["mj_step"].append(seconds_per_call(step, seconds, batch=500))
        t_write = seconds_per_call(write, seconds / 4)
        for name, controller in impls.items():
            samples[name].append(seconds_per_call(caller(controller), seconds) - t_write)
    return {name: 1e6 * statistics.median(v) for name, v in samples.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=1.0, help="per timing loop")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--profile", choices=("python", "fast"),
                        help="print a pyinstrument profile of this implementation instead")
    args = parser.parse_args(argv)
    if args.profile:
        for robot in ROBOTS:
            print(f"--- {robot}, {args.profile} ---")
            print(profile(robot, args.profile))
        return
    out = {robot: controller_costs(robot, args.seconds, args.rounds)
           for robot in ROBOTS}
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'robot':<11} {'mj_step us':>10} {'python us':>10} {'fast us':>8} "
          f"{'python/step':>11} {'fast/step':>9}")
    for robot, r in out.items():
        print(f"{robot:<11} {r['mj_step']:10.2f} {r['python']:10.2f} {r['fast']:8.2f} "
              f"{r['python'] / r['mj_step']:11.2f} {r['fast'] / r['mj_step']:9.2f}")


if __name__ == "__main__":
    main()

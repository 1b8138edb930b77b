"""PPO training speed in env steps/s: the old recipe, the new default and the env alone, in one
run (issue 14's benchmark row; docs/performance.md).

    python benchmarks/train_speed.py [--steps 16384] [--rounds 2] [--env-id BTSLIPWalker-v0]

Rows, each timed over ``--steps`` env steps of ``model.learn`` (PPO updates included, no
evaluations or checkpoints), rounds interleaved so that load drifts hit every row alike:

- env alone: one env stepped with a zero residual (resets included), nothing else;
- old recipe: 1 env (DummyVecEnv), torch's default thread count, the previous ppo.yml (n_steps
  1024, batch 256, 5 epochs);
- new default: the packaged ppo.yml (8 envs x n_steps 256, batch 64 x 10 epochs) on
  ``bipedenv train``'s default vec env, one torch thread; the same on DummyVecEnv; and with
  the previous batch 256 x 5 epochs (the PPO update's share of the loop).

The ratio column is training steps/s over the env alone's; the target is >= 0.7.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np
import torch

# torch's own default, read before anything sets it
DEFAULT_THREADS = torch.get_num_threads()
OLD_RECIPE = ["n_steps=1024", "batch_size=256", "n_epochs=5", "learning_rate=3.0e-4",
              "policy_kwargs.log_std_init=-1.0"]


def env_alone(env_id: str, steps: int) -> float:
    from bipedenv.evaluation import make_env
    from bipedenv.training import episode_steps, load_hyperparams

    params = load_hyperparams("ppo", env_id)
    env = make_env(env_id, max_episode_steps=episode_steps(params)[0], **params["env_kwargs"])
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zero)
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def training(env_id: str, steps: int, n_envs: int, threads: int, backend: str,
             overrides: list[str]) -> float:
    from stable_baselines3.common.vec_env import VecNormalize

    from bipedenv.training import (
        apply_overrides,
        build_model,
        episode_steps,
        load_hyperparams,
        make_vec_env,
    )

    torch.set_num_threads(threads)
    params = apply_overrides(load_hyperparams("ppo", env_id), overrides)
    venv = make_vec_env(env_id, n_envs, 0, params["env_kwargs"], episode_steps(params)[0],
                        backend)
    venv = VecNormalize(venv, **params["normalize"], gamma=params["gamma"])
    model = build_model("ppo", venv, params, seed=0)
    start = time.perf_counter()
    model.learn(steps)
    rate = model.num_timesteps / (time.perf_counter() - start)
    venv.close()
    return rate


def main(argv: list[str] | None = None) -> int:
    from bipedenv.training import DEFAULT_VEC_ENV

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=16_384, help="env steps per measurement")
    parser.add_argument("--rounds", type=int, default=2, help="interleaved rounds")
    parser.add_argument("--env-id", default="BTSLIPWalker-v0")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows: dict[str, tuple[Any, ...]] = {
        "env alone (1 env, zero residual)": ("env",),
        f"old recipe: 1 env, dummy, {DEFAULT_THREADS} torch threads (default)":
            ("train", 1, DEFAULT_THREADS, "dummy", OLD_RECIPE),
        f"new default: 8 envs, {DEFAULT_VEC_ENV}, 1 torch thread":
            ("train", 8, 1, DEFAULT_VEC_ENV, []),
        "new recipe on dummy: 8 envs, dummy, 1 torch thread": ("train", 8, 1, "dummy", []),
        # the update's share: the yml's batch 64 x 10 epochs vs the previous 256 x 5
        f"new default, batch 256 x 5 epochs: 8 envs, {DEFAULT_VEC_ENV}, 1 torch thread":
            ("train", 8, 1, DEFAULT_VEC_ENV, ["batch_size=256", "n_epochs=5"]),
    }
    if DEFAULT_VEC_ENV == "dummy":
        rows.pop("new recipe on dummy: 8 envs, dummy, 1 torch thread")
    rates: dict[str, list[float]] = {name: [] for name in rows}
    # one warm-up of each path (numba compilation, first env build) outside the timing
    env_alone(args.env_id, 200)
    training(args.env_id, 2048, 8, 1, DEFAULT_VEC_ENV, [])
    for _ in range(args.rounds):
        for name, spec in rows.items():
            if spec[0] == "env":
                rates[name].append(env_alone(args.env_id, args.steps))
            else:
                rates[name].append(training(args.env_id, args.steps, *spec[1:]))
    alone = float(np.median(rates[next(iter(rows))]))
    table = [{"row": name, "steps_per_s": float(np.median(r)), "runs": r,
              "ratio_to_env_alone": float(np.median(r)) / alone} for name, r in rates.items()]
    if args.json:
        print(json.dumps(table, indent=2))
        return 0
    print(f"PPO training speed on {args.env_id}, {args.steps} steps x {args.rounds} rounds "
          "(median)")
    print("| row | env steps/s | x env alone |")
    print("|---|---:|---:|")
    for row in table:
        print(f"| {row['row']} | {row['steps_per_s']:.0f} | {row['ratio_to_env_alone']:.2f} |")
    new = next(r for r in table if r["row"].startswith("new default"))
    print(f"target: new default >= 0.7 x env alone: "
          f"{'met' if new['ratio_to_env_alone'] >= 0.7 else 'NOT met'} "
          f"({new['ratio_to_env_alone']:.2f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

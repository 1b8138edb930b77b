"""What a policy does after one push: a table of a single pushed episode of a push task.

    python baselines/push_trace.py --env-id BTSLIPWalkerPush-v0 --policy reference \\
        --phase 0.5 --impulse 54 [--seed 4000000] [--direction backward]

The push is placed as ``baselines/push_robustness.py`` places it (the same terrain seeds, the
step after ``--start-after`` s of the policy's own unpushed rollout, ``--phase`` of that step,
one trunk push of ``--impulse`` N s over ``--duration`` s), so a cell of its grid can be
looked at step by step: every ``--every``-th policy step from just before the push until the
episode ends or ``--horizon`` s after the push, the legs' FSM phases, the forward velocity, the
trunk pitch, each foot's x against the hip and whether it touches the ground, and the
largest |action| component (1: the action bound; in residual mode the
residual at ``residual_scale`` x the torque limit). The summary line: survived or the fall
and its time, the longest time either leg spent in one FSM phase after the push, and the
largest |action| of the episode after the push.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from bipedenv.argtypes import json_kwargs
from bipedenv.evaluation import REFERENCE, load_policy, policy_env_kwargs


def _robustness() -> Any:
    # The sibling script, loaded by path: baselines/ is not a package.
    name = "push_robustness"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(
            f"{name}.py"))
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


def trace(env_id: str, spec: str, seed: int, phase: float, impulse: float,
          direction: str = "backward", duration: float = 0.2, start_after: float = 3.0,
          horizon: float | None = None, every: int = 5,
          env_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The pushed episode's rows and summary (see the module docstring); ``env_kwargs`` over
    the policy's own, as ``push_robustness --env-kwargs``."""
    pr = _robustness()
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every!r}")
    if direction not in pr.DIRECTIONS:
        raise ValueError(f"unknown direction {direction!r}; valid choices: "
                         f"{list(pr.DIRECTIONS)}")
    if impulse <= 0:
        raise ValueError(f"impulse must be > 0 N s, got {impulse!r}")
    runner = pr.PolicyRunner(env_id, spec, batch=1, env_kwargs=env_kwargs)
    base = runner.run([pr.Job(seed, (), start_after + pr.BASELINE_MARGIN)])[0]
    window = pr.step_window(base.touchdowns, start_after)
    if window is None:
        why = f"fell: {base.fall}" if base.fell else "stopped stepping"
        raise RuntimeError(f"seed {seed}: the unpushed rollout has no full step after "
                           f"{start_after} s ({why})")
    t_push = pr.push_time(window, phase)
    push = pr.make_push(t_push, impulse, direction, duration)
    env = runner.make_env(pr.Job(seed, (push,)))
    policy = load_policy(spec, env)
    obs = env.reset(seed=int(seed))[0]
    stop = None if horizon is None else t_push + duration + horizon
    rows: list[dict[str, Any]] = []
    prev: tuple[str, ...] | None = None
    longest, largest, k = 0.0, 0.0, 0
    physics = env.unwrapped.physics
    sides = len(env.unwrapped.biped.info.sides)
    feet = physics.foot_geom_ids.reshape(sides, -1)  # each side's contact geoms
    while True:
        action = np.asarray(policy.predict(obs, deterministic=True)[0], dtype=float)
        obs, _, terminated, truncated, info = env.step(action)
        t = float(info["time"])
        phases = tuple(info.get("phases") or ())
        # each leg's clock restarts when its FSM phase changes
        if prev is None:
            since = [t] * len(phases)
        else:
            since = [t if p != q else s0 for p, q, s0 in zip(phases, prev, since, strict=True)]
        prev = phases
        if t >= t_push:
            largest = max(largest, float(np.abs(action).max()))
            longest = max([longest, *(t - s0 for s0 in since)])
        if t >= t_push - 0.1:
            if k % every == 0:
                hip_x = physics.hip_position()[0]
                rows.append({"time": t, "phases": list(phases),
                             "x_velocity": float(info["x_velocity"]),
                             "pitch": float(physics.pitch),
                             # where each foot is against the hip, and whether it touches
                             "foot_minus_hip_x": [
                                 float(physics.data.geom_xpos[g, 0].mean() - hip_x)
                                 for g in feet],
                             "foot_contact": [bool(c) for c in np.asarray(
                                 info["foot_contacts"], dtype=bool).reshape(sides, -1).any(axis=1)],
                             "max_abs_action": float(np.abs(action).max()),
                             "push_active": bool(info["push_active"])})
            k += 1
        if terminated or truncated or (stop is not None and t >= stop - 1e-9):
            break
    env.close()
    return {"env_id": env_id, "policy": spec, "seed": seed, "phase": phase,
            "impulse": impulse, "direction": direction, "push_time": t_push,
            "window": list(window), "survived": not terminated,
            "fall": str(info.get("fall") or "none"), "end_time": t,
            "longest_phase_s": longest, "max_abs_action": largest, "rows": rows}


def format_trace(result: dict[str, Any]) -> str:
    lines = [f"{'t (s)':>7} {'phases':>22} {'feet - hip x (m)':>17} {'contact':>8} "
             f"{'vx (m/s)':>9} {'pitch':>7} {'max|a|':>7} push"]
    for r in result["rows"]:
        feet = " ".join(f"{d:+.2f}" for d in r["foot_minus_hip_x"])
        touch = "".join("x" if c else "-" for c in r["foot_contact"])
        lines.append(f"{r['time']:7.2f} {'/'.join(r['phases']):>22} {feet:>17} {touch:>8} "
                     f"{r['x_velocity']:9.2f} {r['pitch']:7.3f} {r['max_abs_action']:7.2f} "
                     f"{'*' if r['push_active'] else ''}")
    end = ("survived" if result["survived"]
           else f"fell ({result['fall']}) at {result['end_time']:.2f} s")
    lines.append(f"{result['policy']}: {result['direction']} {result['impulse']:g} N s at "
                 f"phase {result['phase']:g} ({result['push_time']:.2f} s), seed "
                 f"{result['seed']}: {end}; longest time in one FSM phase after the push "
                 f"{result['longest_phase_s']:.2f} s; largest |action| after it "
                 f"{result['max_abs_action']:.2f}")
    return "\n".join(lines)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    pr = _robustness()
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", required=True, choices=pr.PUSH_TASKS)
    p.add_argument("--policy", default=REFERENCE,
                   help="'reference', a model .zip or pretrained:NAME (default: reference)")
    p.add_argument("--seed", type=int, default=pr.SEED0,
                   help=f"terrain seed (default {pr.SEED0}, push_robustness's first)")
    p.add_argument("--phase", type=float, required=True, help="gait phase in [0, 1)")
    p.add_argument("--impulse", type=float, required=True, help="push impulse, N s")
    p.add_argument("--direction", choices=list(pr.DIRECTIONS), default="backward")
    p.add_argument("--duration", type=float, default=0.2, help="push duration, s")
    p.add_argument("--start-after", type=float, default=3.0)
    p.add_argument("--horizon", type=float, help="stop this many s after the push ends")
    p.add_argument("--every", type=int, default=5, help="print every k-th policy step")
    p.add_argument("--json", type=Path, help="also write the trace here")
    p.add_argument("--env-kwargs", metavar="JSON",
                   help="env kwargs over the policy's own, a JSON object (push_robustness's "
                        "--env-kwargs)")
    args = p.parse_args(argv)
    if not 0.0 <= args.phase < 1.0:
        p.error(f"--phase must be in [0, 1), got {args.phase}")
    if args.impulse <= 0:
        p.error(f"--impulse must be > 0 N s, got {args.impulse}")
    if args.every < 1:
        p.error(f"--every must be >= 1, got {args.every}")
    try:
        policy_env_kwargs(args.policy)
    except ValueError as err:
        p.error(f"policy {args.policy!r}: {err}")
    try:
        args.extra = pr.extra_env_kwargs(json_kwargs(args.env_kwargs))
    except ValueError as err:
        p.error(str(err))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    import torch

    torch.set_num_threads(1)
    result = trace(args.env_id, args.policy, args.seed, args.phase, args.impulse,
                   args.direction, args.duration, args.start_after, args.horizon, args.every,
                   args.extra)
    print(format_trace(result))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())

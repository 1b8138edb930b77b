"""Soak test (not a unit test): many env steps with random actions and resets, watching memory.

Runs ``--steps`` env steps (default 1e6) of ``--env-id`` with uniformly random actions,
resetting at every episode end (and every ``--reset-every`` steps, so resets are exercised
even when episodes run long). Reports the resident set size (RSS, from /proc/self/status;
``resource.getrusage`` peak elsewhere) after a warm-up and at the end, and the growth between
them; exits 1 when the growth exceeds ``--max-growth`` percent (default 5).

    python benchmarks/soak.py --steps 20000 --env-id BTSLIPWalkerRough-v0
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import gymnasium as gym

import bipedenv  # noqa: F401  (registers the ids)


def rss_mib() -> float:
    """Current resident set size in MiB (peak RSS where /proc is not available)."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--env-id", default="BTSLIPWalker-v0")
    parser.add_argument("--action-mode", choices=("torque", "residual"), default="residual")
    parser.add_argument("--reset-every", type=int, default=500)
    parser.add_argument("--warmup", type=int, default=None,
                        help="steps before the baseline RSS (default: 5%% of --steps)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--max-growth", type=float, default=5.0, help="percent")
    args = parser.parse_args(argv)
    if args.steps < 2:
        parser.error("--steps must be >= 2")
    warmup = args.warmup if args.warmup is not None else max(1, args.steps // 20)

    env = gym.make(args.env_id, action_mode=args.action_mode)
    env.action_space.seed(args.seed)
    env.reset(seed=args.seed)
    baseline = rss_mib()
    resets = unstable = 0
    since_reset = 0
    start = time.perf_counter()
    for step in range(1, args.steps + 1):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        since_reset += 1
        unstable += bool(info["sim_unstable"])
        if terminated or truncated or since_reset >= args.reset_every:
            env.reset()
            resets += 1
            since_reset = 0
        if step == warmup:
            baseline = rss_mib()
    elapsed = time.perf_counter() - start
    final = rss_mib()
    env.close()
    growth = 100.0 * (final - baseline) / baseline
    print(f"env {args.env_id} ({args.action_mode}): {args.steps} steps, {resets} resets, "
          f"{unstable} unstable, {elapsed:.1f} s ({1e6 * elapsed / args.steps:.0f} us/step)")
    print(f"RSS after {warmup} warm-up steps {baseline:.1f} MiB, at the end {final:.1f} MiB: "
          f"growth {growth:+.2f} % (limit {args.max_growth} %)")
    return 0 if growth <= args.max_growth else 1


if __name__ == "__main__":
    sys.exit(main())

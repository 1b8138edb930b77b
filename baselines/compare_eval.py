"""Paired comparison of two ``bipedenv eval --json`` outputs (the same seeds, e.g. 2,000,000+).

    python baselines/compare_eval.py residual.json reference.json [--json]

Prints each policy's success with its Wilson 95 % interval, the wins / losses on the episodes
where exactly one succeeded, and McNemar's exact p-value (bipedenv.stats).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from bipedenv.stats import paired


def _load(path: Path) -> tuple[str, dict[int, bool]]:
    try:
        data = json.loads(path.read_text())
        return str(data.get("policy", path.stem)), {
            int(e["seed"]): bool(e["success"]) for e in data["episodes"]}
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise SystemExit(f"compare_eval: error: {path}: not a 'bipedenv eval --json' output "
                         f"({err})") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="eval JSON of the policy under test")
    parser.add_argument("b", type=Path, help="eval JSON of the baseline (e.g. the reference)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    (name_a, a), (name_b, b) = _load(args.a), _load(args.b)
    c = paired(a, b)
    if args.json:
        print(json.dumps({"a": name_a, "b": name_b, **asdict(c)}, indent=2))
        return 0
    print(f"{c.episodes} paired episodes")
    print(f"{name_a}: {c.success_a:.1%} [{c.interval_a[0]:.1%}, {c.interval_a[1]:.1%}]")
    print(f"{name_b}: {c.success_b:.1%} [{c.interval_b[0]:.1%}, {c.interval_b[1]:.1%}]")
    print(f"wins / losses of {name_a}: {c.wins} / {c.losses}; McNemar exact p = {c.p_value:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

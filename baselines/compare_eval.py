"""Paired comparison of ``bipedenv eval --json`` outputs (the same seeds, e.g. 2,000,000+).

    python baselines/compare_eval.py residual.json reference.json [--json]
    python baselines/compare_eval.py seed0.json seed1.json seed2.json reference.json [--json]

The last file is the baseline. Prints each policy's success with its Wilson 95 % interval, the
wins / losses on the episodes where exactly one succeeded, and McNemar's exact p-value
(bipedenv.stats); with several policies (e.g. the seeds of one arm), also their IQM, pooled
success, the pooled gain over the baseline and whether every one beats it at p < 0.05.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict
from pathlib import Path

from bipedenv.stats import iqm, paired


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
    parser.add_argument("files", type=Path, nargs="+", metavar="JSON",
                        help="eval JSON of each policy under test, then the baseline's "
                             "(e.g. the reference)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    if len(args.files) < 2:
        parser.error(f"give at least two eval JSONs (policies, then the baseline), got "
                     f"{len(args.files)}")
    runs = [_load(p) for p in args.files[:-1]]
    name_b, b = _load(args.files[-1])
    comparisons = [(name, paired(a, b)) for name, a in runs]
    if len(runs) == 1:
        (name_a, c), = comparisons
        if args.json:
            print(json.dumps({"a": name_a, "b": name_b, **asdict(c)}, indent=2))
            return 0
        print(f"{c.episodes} paired episodes")
        print(f"{name_a}: {c.success_a:.1%} [{c.interval_a[0]:.1%}, {c.interval_a[1]:.1%}]")
        print(f"{name_b}: {c.success_b:.1%} [{c.interval_b[0]:.1%}, {c.interval_b[1]:.1%}]")
        print(f"wins / losses of {name_a}: {c.wins} / {c.losses}; McNemar exact p = "
              f"{c.p_value:.3g}")
        return 0
    rates = [c.success_a for _, c in comparisons]
    pooled = (sum(c.success_a * c.episodes for _, c in comparisons)
              / sum(c.episodes for _, c in comparisons))
    baseline = comparisons[0][1].success_b
    if any(c.success_b != baseline for _, c in comparisons):
        raise SystemExit("compare_eval: error: the policies' episodes pair with different "
                         "baseline episodes (evaluate every policy on the same seeds)")
    summary = {"runs": len(runs), "iqm": iqm(rates), "pooled": pooled, "baseline": name_b,
               "baseline_success": baseline, "pooled_gain": pooled - baseline,
               "all_better_p05": all(c.success_a > c.success_b and c.p_value < 0.05
                                     for _, c in comparisons)}
    if args.json:
        print(json.dumps({"b": name_b, "comparisons": [{"a": name, **asdict(c)}
                                                        for name, c in comparisons],
                          "summary": summary}, indent=2))
        return 0
    print(f"{comparisons[0][1].episodes} paired episodes per policy; baseline {name_b}: "
          f"{baseline:.1%}")
    print("| policy | success [Wilson 95 %] | wins / losses | McNemar exact p |")
    print("|---|---:|---:|---:|")
    for name, c in comparisons:
        print(f"| {name} | {c.success_a:.1%} [{c.interval_a[0]:.1%}, {c.interval_a[1]:.1%}] | "
              f"{c.wins} / {c.losses} | {c.p_value:.2g} |")
    print(f"IQM {summary['iqm']:.1%}, pooled {pooled:.1%}, pooled - baseline "
          f"{100 * summary['pooled_gain']:+.1f} points; every policy better at p < 0.05: "
          f"{'yes' if summary['all_better_p05'] else 'no'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Learning curves of training runs, with the reference controller's held-out success as a line.

    python baselines/learning_curves.py RUN_DIR [RUN_DIR ...] \
        --reference runs/eval/ref-push7.json --reference runs/eval/ref-push5.json \
        --out docs/figures/push_learning_curves.png

One panel per env id (from each run's ``run.json``). Per run: the survival of its training
episodes (stochastic policy, an episode survives when it ends by the time limit, not a fall)
as a moving average against env steps, from the run's ``monitor/*.monitor.csv`` (SB3's
VecMonitor, one file per ``--resume`` segment), and its validation successes
(``evaluations.csv``, deterministic policy, validation seeds) as markers. The reference's
success on the held-out set (``bipedenv eval --json``) is the dashed line of its env id.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

WINDOW = 200  # training episodes per moving-average point


@dataclass
class Curve:
    """One run: training-episode survival against steps, and its validation points."""

    label: str
    env_id: str
    steps: np.ndarray
    survival: np.ndarray
    validation: list[tuple[int, float]] = field(default_factory=list)


def _segment_start(path: Path) -> int:
    # "train_from_301056.monitor.csv": the segment's first timestep (0 for the first)
    stem = path.name.split(".")[0]
    return int(stem.rsplit("_", 1)[1]) if stem.startswith("train_from_") else 0


def read_monitor(run: Path, max_episode_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps at each episode's end, 1.0 where it survived), all segments in order.

    Steps are the segment's start plus the summed lengths of its finished episodes: a lower
    bound of the env steps taken (episodes still running are not counted)."""
    files = sorted((run / "monitor").glob("*.monitor.csv"), key=_segment_start)
    if not files:
        raise SystemExit(f"learning_curves: error: {run}: no monitor/*.monitor.csv")
    steps: list[np.ndarray] = []
    alive: list[np.ndarray] = []
    for path in files:
        with path.open() as f:
            next(f)  # VecMonitor's JSON header line
            rows = list(csv.DictReader(f))
        lengths = np.array([int(r["l"]) for r in rows], dtype=np.int64)
        steps.append(_segment_start(path) + np.cumsum(lengths))
        alive.append((lengths >= max_episode_steps).astype(float))
    return np.concatenate(steps), np.concatenate(alive)


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start)."""
    c = np.cumsum(np.insert(x, 0, 0.0))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(idx - window, 0)
    return (c[idx] - c[lo]) / (idx - lo)


def read_run(run: Path, window: int = WINDOW) -> Curve:
    try:
        info = json.loads((run / "run.json").read_text())
    except (OSError, ValueError) as err:
        raise SystemExit(f"learning_curves: error: {run}: no readable run.json ({err})") from None
    steps, alive = read_monitor(run, int(info["max_episode_steps"]))
    mode = info.get("env_kwargs", {}).get("action_mode", "?")
    curve = Curve(f"{info['algo']} {mode} s{info['seed']}", str(info["env_id"]),
                  steps, moving_average(alive, window))
    evals = run / "evaluations.csv"
    if evals.is_file():
        with evals.open() as f:
            curve.validation = [(int(r["timesteps"]), float(r["success_rate"]))
                                for r in csv.DictReader(f)]
    return curve


def read_reference(path: Path) -> tuple[str, float]:
    data = json.loads(path.read_text())
    return str(data["env_id"]), float(data["summary"]["success_rate"])


def plot(curves: Sequence[Curve], references: dict[str, float], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    env_ids = sorted({c.env_id for c in curves})
    fig, axes = plt.subplots(1, len(env_ids), figsize=(6 * len(env_ids), 4), squeeze=False)
    for ax, env_id in zip(axes[0], env_ids, strict=True):
        for i, c in enumerate(x for x in curves if x.env_id == env_id):
            color = f"C{i}"
            ax.plot(c.steps, c.survival, color=color, label=f"{c.label} (training)")
            if c.validation:
                t, s = zip(*c.validation, strict=True)
                ax.plot(t, s, "o", color=color, ms=4, label=f"{c.label} (validation)")
        if env_id in references:
            ax.axhline(references[env_id], color="k", ls="--",
                       label=f"reference, held-out ({references[env_id]:.0%})")
        ax.set(title=env_id, xlabel="env steps", ylabel="episodes survived", ylim=(0, 1))
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", type=Path, nargs="+", help="run folders of `bipedenv train`")
    parser.add_argument("--reference", type=Path, action="append", default=[],
                        help="the reference's `bipedenv eval --json` output (repeatable)")
    parser.add_argument("--window", type=int, default=WINDOW,
                        help=f"training episodes per average (default {WINDOW})")
    parser.add_argument("--out", type=Path, required=True, help="figure path (.png)")
    parser.add_argument("--labels", nargs="+", default=None,
                        help="one legend label per run (default: algo, mode and seed from "
                             "run.json, which repeat when runs differ in another setting)")
    args = parser.parse_args(argv)
    if args.window < 1:
        parser.error(f"--window must be >= 1, got {args.window}")
    if args.labels is not None and len(args.labels) != len(args.runs):
        parser.error(f"--labels gives {len(args.labels)} labels for {len(args.runs)} runs")
    curves = [read_run(r, args.window) for r in args.runs]
    for curve, label in zip(curves, args.labels or [], strict=False):
        curve.label = label
    references = dict(read_reference(p) for p in args.reference)
    plot(curves, references, args.out)
    for c in curves:
        last = c.validation[-1][1] if c.validation else float("nan")
        print(f"{c.env_id} {c.label}: {c.steps[-1]} steps, training survival "
              f"{c.survival[-1]:.2f} (last {args.window}), last validation {last:.2f}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

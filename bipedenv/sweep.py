"""A sweep of training runs (env ids x arms x seeds) on the benchmark grid's backends, with
its results gathered into one table.

Each run trains in its own folder ``<root>/<env_id>_<arm>_s<seed>`` through
:func:`bipedenv.training.train_or_resume`, so re-running the same sweep skips finished runs and
resumes unfinished ones from their newest checkpoint. Runs execute through
:func:`bipedenv.bench.map_tasks`: serially, in local worker processes, or as Ray tasks.
:func:`write_table` writes ``sweep.csv`` and ``sweep.md`` (one row per run: status, steps,
wall time, steps/s, the last and the best validation success) into the root.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import bipedenv
from bipedenv import robots
from bipedenv.evaluation import RUN_FILE
from bipedenv.training import read_run, train_or_resume

__all__ = ["ARMS", "ROBOTS", "SweepRun", "env_id_for", "plan", "run_one", "run_sweep",
           "write_table"]

# arm -> (algorithm, action mode)
ARMS: dict[str, tuple[str, str]] = {
    "residual": ("ppo", "residual"),
    "torque": ("ppo", "torque"),
    "command": ("ppo", "command"),
    "sac": ("sac", "residual"),
}
# robot -> env ids to train on, the first registered one wins (the push-recovery tasks once
# they are registered, the flat envs until then)
_ROBOT_ENV_IDS: dict[str, tuple[str, ...]] = {
    "seven_link": ("BTSLIPWalkerPush-v0", "BTSLIPWalker7Link-v0"),
    "five_link": ("BTSLIPWalker5LinkPush-v0", "BTSLIPWalker5Link-v0"),
}
# The robots a sweep trains by default: the registered robots that have a training env id, in
# the registry's order (a robot without registered env ids cannot be trained by id).
ROBOTS: tuple[str, ...] = tuple(r for r in robots.ROBOTS if r in _ROBOT_ENV_IDS)
_COLUMNS = ("env_id", "arm", "seed", "status", "timesteps", "wall_time_s", "steps_per_s",
            "final_success", "best_success", "out")


def env_id_for(robot: str) -> str:
    if robot not in _ROBOT_ENV_IDS:
        raise ValueError(f"unknown robot {robot!r}; valid choices: {sorted(_ROBOT_ENV_IDS)}")
    return next(i for i in _ROBOT_ENV_IDS[robot] if i in bipedenv.ENV_IDS)


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One run of a sweep; ``train`` holds :func:`bipedenv.training.train`'s keyword
    arguments other than the run's own (algo, env id, mode, seed, out)."""

    env_id: str
    arm: str
    seed: int
    out: str
    train: tuple[tuple[str, Any], ...] = ()


def plan(env_ids: Sequence[str], arms: Sequence[str], seeds: Sequence[int], root: str | Path,
         **train_kwargs: Any) -> list[SweepRun]:
    """Every env id x arm x seed, each in its own folder under ``root``."""
    for arm in arms:
        if arm not in ARMS:
            raise ValueError(f"unknown arm {arm!r}; valid choices: {list(ARMS)}")
    for env_id in env_ids:
        if env_id not in bipedenv.ENV_IDS:
            raise ValueError(f"unknown env id {env_id!r}; valid choices: "
                             f"{sorted(bipedenv.ENV_IDS)}")
    if not (env_ids and arms and seeds):
        raise ValueError("a sweep needs at least one env id, arm and seed")
    frozen = tuple(sorted((k, tuple(v) if isinstance(v, list) else v)
                          for k, v in train_kwargs.items()))
    return [SweepRun(env_id, arm, int(seed), str(Path(root) / f"{env_id}_{arm}_s{seed}"),
                     frozen)
            for env_id in dict.fromkeys(env_ids) for arm in dict.fromkeys(arms)
            for seed in dict.fromkeys(seeds)]


def run_one(run: SweepRun) -> dict[str, Any]:
    """Train, resume or skip one run (a worker's task); a failing run is reported in its row,
    it does not stop the sweep."""
    algo, mode = ARMS[run.arm]
    kwargs = dict(run.train)
    if "overrides" in kwargs:
        kwargs["overrides"] = list(kwargs["overrides"])
    try:
        train_or_resume(run.out, progress=False, algo=algo, env_id=run.env_id, mode=mode,
                        seed=run.seed, **kwargs)
    except (ValueError, RuntimeError, OSError) as err:
        return {**_row(run), "status": f"failed: {err}"}
    return _row(run)


def _row(run: SweepRun) -> dict[str, Any]:
    from bipedenv.training import learning_curve

    row: dict[str, Any] = {"env_id": run.env_id, "arm": run.arm, "seed": run.seed,
                           "out": run.out, "status": "not started"}
    if (Path(run.out) / RUN_FILE).is_file():
        record = read_run(run.out)
        row.update({k: record.get(k) for k in ("status", "timesteps", "wall_time_s",
                                               "steps_per_s")})
        try:
            success = learning_curve(run.out)["success_rate"]
        except ValueError:
            success = []
        if len(success):
            row["final_success"] = float(success[-1])
            row["best_success"] = float(max(success))
    return row


def run_sweep(runs: Sequence[SweepRun], workers: int = 1, ray_address: str | None = None,
              progress: bool = True) -> list[dict[str, Any]]:
    """Run every run (:func:`run_one`) on the bench backends and return their rows."""
    from bipedenv.bench import map_tasks

    return map_tasks(run_one, runs, workers, ray_address, progress, desc="sweep runs")


def _fmt(value: Any) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.2f}" if abs(value) < 10 else f"{value:.0f}"
    return str(value)


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    """One line per run, then the mean final and best validation success per env id and arm."""
    lines = ["| env id | arm | seed | status | steps | wall (s) | steps/s | final success "
             "| best success |", "|---|---|---:|---|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['env_id']} | {r['arm']} | {r['seed']} | {r['status']} "
                     f"| {_fmt(r.get('timesteps'))} | {_fmt(r.get('wall_time_s'))} "
                     f"| {_fmt(r.get('steps_per_s'))} | {_fmt(r.get('final_success'))} "
                     f"| {_fmt(r.get('best_success'))} |")
    lines += ["", "| env id | arm | runs | mean final success | mean best success |",
              "|---|---|---:|---:|---:|"]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["env_id"], r["arm"]), []).append(r)
    for (env_id, arm), group in groups.items():
        means = []
        for key in ("final_success", "best_success"):
            values = [r[key] for r in group if r.get(key) is not None]
            means.append(sum(values) / len(values) if values else None)
        lines.append(f"| {env_id} | {arm} | {len(group)} | {_fmt(means[0])} "
                     f"| {_fmt(means[1])} |")
    return "\n".join(lines) + "\n"


def write_table(rows: Sequence[dict[str, Any]], root: str | Path) -> list[Path]:
    """``sweep.csv`` and ``sweep.md`` in ``root``; returns their paths."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    csv_path = root / "sweep.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(_COLUMNS)
        for r in rows:
            writer.writerow([r.get(c) for c in _COLUMNS])
    md_path = root / "sweep.md"
    md_path.write_text(markdown_table(rows))
    return [csv_path, md_path]

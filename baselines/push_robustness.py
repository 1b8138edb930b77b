"""Survival against push impulse x gait phase on a push task, reference vs trained policies.

    python baselines/push_robustness.py --env-id BTSLIPWalker5LinkPush-v0 \\
        --policies reference runs/push5-command-s0/model.zip [--quick]

For each policy and terrain seed (4,000,000+ by default: apart from the validation set
1,000,000+ and the held-out test set 2,000,000+) an *unpushed* rollout on the push task's env
(same rough ground, its random pushes off: ``push_rate=0``) gives the policy's touchdowns; the
step used is the first one starting at or after ``--start-after`` s (touchdown ``t0`` to the
next touchdown ``t1``, of either leg). Each grid point then replays the same seed with one
explicit horizontal push on the trunk, ``--duration`` s long, starting at
``t0 + phase * (t1 - t0)``, with force ``impulse / duration`` (backward: -x, forward: +x, the
task's own sign convention). The env is deterministic in its seed, so the pushed run is the
unpushed one up to the push. *Survival*: no fall until the episode's end (the task's 10 s,
>= 5 s after the push) or, with ``--horizon H``, until ``H`` s after the push ends.

The largest impulse survived at a phase is the largest grid impulse ``J`` such that the
survival fraction over the seeds is >= ``--threshold`` (50 %) at ``J`` *and at every smaller
grid impulse* (so one lucky survival above a failing impulse does not count); 0 when the
smallest impulse already fails. The ratio is each policy's over the first policy's (the
reference); ">=" marks a policy that survives the largest grid impulse (a lower bound).

Outputs: a heatmap figure (rows: directions; columns: policies; x: phase, y: impulse,
colour: survival fraction), a JSON with every episode, and the table on stdout.
Cost: the pushed episodes of a seed start from copies (``copy.deepcopy``, which continues an
episode exactly) of one unpushed rollout taken just before each push, so the common prefix
is simulated once; they run in batches of ``--batch`` envs stepped in turn with one policy
call per batch step (one core: the policy's per-call overhead is shared).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

import bipedenv
from bipedenv.argtypes import json_kwargs
from bipedenv.envs.pushes import Push
from bipedenv.envs.reference import PHASES
from bipedenv.evaluation import REFERENCE, Policy, load_policy, make_env, policy_env_kwargs

PUSH_TASKS = ("BTSLIPWalkerPush-v0", "BTSLIPWalker5LinkPush-v0")
DIRECTIONS = {"backward": -1.0, "forward": 1.0}
# Default grids: phases 0, 1/8, ..., 7/8; impulses up to about 2x the task's largest random
# push (7-link 8-30 N s, 5-link 3-10 N s), so a 1.5x gain over the reference stays on the grid.
DEFAULT_IMPULSES = {
    "seven_link": tuple(float(j) for j in range(6, 61, 6)),
    "five_link": tuple(float(j) for j in range(2, 21, 2)),
}
QUICK_IMPULSES = {"seven_link": (10.0, 25.0, 40.0, 55.0), "five_link": (4.0, 8.0, 12.0, 16.0)}
DEFAULT_PHASES = 8
QUICK_PHASES = 3
SEED0 = 4_000_000
# A touchdown from the foot contacts (envs without the reference in the loop) counts only
# after the foot has been off the ground this long: rough ground makes contacts chatter.
MIN_FLIGHT = 0.05  # s
# Steps of both robots last < 1 s: the unpushed rollout's two touchdowns after start_after lie
# within this (used only to cut it short with --horizon).
BASELINE_MARGIN = 2.0  # s
# Survival means something only with this long left after the push (issue 14: >= 3 s).
MIN_RECOVERY = 3.0  # s


def robot_of(env_id: str) -> str:
    if env_id not in PUSH_TASKS:
        raise ValueError(f"unknown push task {env_id!r}; valid choices: {list(PUSH_TASKS)}")
    return str(bipedenv.ENV_IDS[env_id]["robot"])


# --- gait phase -> push time ---------------------------------------------------------------
class TouchdownTracker:
    """Touchdown times of either leg, from the FSM phases (a leg leaving ``swing``) or, where
    the env has no reference in the loop, from the foot contacts (a foot landing after
    ``MIN_FLIGHT`` s in the air)."""

    def __init__(self, robot: str, sides: int) -> None:
        self.swing = PHASES[robot][0]
        self.sides = sides
        self.times: list[float] = []
        self._phases: tuple[str, ...] | None = None
        self._airborne_since: list[float | None] = [None] * sides

    def update(self, info: dict[str, Any]) -> None:
        t = float(info["time"])
        phases = tuple(info.get("phases") or ())
        if phases:
            prev = self._phases
            landed = prev is not None and any(
                p == self.swing and q != self.swing for p, q in zip(prev, phases, strict=True))
            if landed:
                self.times.append(t)
            self._phases = phases
            return
        contacts = np.asarray(info["foot_contacts"], dtype=bool).reshape(self.sides, -1)
        for leg, touching in enumerate(contacts.any(axis=1)):
            since = self._airborne_since[leg]
            if not touching:
                if since is None:
                    self._airborne_since[leg] = t
            else:
                if since is not None and t - since >= MIN_FLIGHT:
                    self.times.append(t)
                self._airborne_since[leg] = None


def step_window(touchdowns: Sequence[float], after: float) -> tuple[float, float] | None:
    """The first step (touchdown, next touchdown) starting at or after ``after`` s; None when
    the rollout has no such full step (it fell or stopped stepping)."""
    td = sorted(t for t in touchdowns if t >= after)
    return (td[0], td[1]) if len(td) >= 2 else None


def push_time(window: tuple[float, float], phase: float) -> float:
    """Start of the push at gait phase ``phase`` in [0, 1) of the step ``window``."""
    if not 0.0 <= phase < 1.0:
        raise ValueError(f"gait phase must be in [0, 1), got {phase!r}")
    t0, t1 = window
    return t0 + phase * (t1 - t0)


def make_push(time_s: float, impulse: float, direction: str, duration: float) -> Push:
    """One horizontal trunk push of ``impulse`` N s over ``duration`` s."""
    return Push(time=float(time_s), force=(DIRECTIONS[direction] * impulse / duration, 0.0),
                duration=duration, body="trunk")


# --- rollouts --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Job:
    """One episode: a seed, its explicit pushes, and optionally a time (s) at which it stops
    (counted as survived); without it the task's step limit ends it."""

    seed: int
    pushes: tuple[Push, ...] = ()
    until: float | None = None


@dataclass(frozen=True)
class Outcome:
    fell: bool
    fall: str
    end_time: float
    steps: int
    touchdowns: tuple[float, ...]


class PolicyRunner:
    """Plays episodes of one policy on one push task, ``batch`` envs at a time (one policy
    call per batch step)."""

    def __init__(self, env_id: str, spec: str, batch: int = 16,
                 env_kwargs: Mapping[str, Any] | None = None) -> None:
        trained_id, trained = policy_env_kwargs(spec)
        if trained_id is not None and trained_id != env_id:
            raise ValueError(f"policy {spec} was trained on {trained_id}, not {env_id}: pass "
                             f"--env-id {trained_id} or a model of {env_id}")
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.env_id, self.spec, self.batch = env_id, spec, batch
        self.robot = robot_of(env_id)
        extra = extra_env_kwargs(env_kwargs or {})
        # The run's own kwargs (action mode, terrain scan, ...), then the caller's, the task's
        # random pushes off.
        self.kwargs = {**trained, **extra, "push_rate": 0.0}
        self._model: Policy | None = None

    def make_env(self, job: Job) -> Any:
        """The env of ``job``: the policy's run kwargs, the task's random pushes off."""
        return make_env(self.env_id, **{**self.kwargs, "pushes": list(job.pushes)})

    def _policy(self, env: Any) -> Policy:
        if self.spec == REFERENCE:
            return load_policy(REFERENCE, env)  # bound to its env: one per env
        if self._model is None:
            self._model = load_policy(self.spec, env)
        return self._model

    def _act(self, envs: Sequence[Any], policies: Sequence[Policy],
             obs: Sequence[np.ndarray]) -> list[np.ndarray]:
        if self.spec == REFERENCE:
            return [p.predict(o, deterministic=True)[0] for p, o in zip(policies, obs,
                                                                         strict=True)]
        return list(policies[0].predict(np.stack(obs), deterministic=True)[0])  # one call

    def run(self, jobs: Sequence[Job], progress: str | None = None) -> list[Outcome]:
        """Each job from its own reset."""
        def start(job: Job) -> tuple[Any, np.ndarray]:
            env = self.make_env(job)
            return env, env.reset(seed=int(job.seed))[0]

        return self._play([(lambda j=j: start(j)) for j in jobs], [j.until for j in jobs],
                          progress)

    def run_pushes(self, seed: int, pushes: Sequence[Push], until: Sequence[float | None],
                   progress: str | None = None) -> list[Outcome]:
        """One episode per push on ``seed``, each from a copy of one unpushed rollout taken
        just before the policy step in which its push starts: the same episode as a fresh
        reset with that push (deterministic env; tested), without replaying the prefix."""
        env = self.make_env(Job(seed))
        obs = env.reset(seed=int(seed))[0]
        policy = self._policy(env)
        dt = float(env.unwrapped.dt)  # the policy step (the run's frame_skip)
        snapshots: dict[float, tuple[Any, np.ndarray]] = {}
        t = 0.0
        for tp in sorted({p.time for p in pushes}):
            # A step started at t covers [t, t + dt): stop before the one the push falls in
            # (the margin makes a push on a step boundary snapshot one step early: still exact).
            while t + dt < tp - 1e-6:
                obs, _, terminated, truncated, info = env.step(
                    self._act([env], [policy], [obs])[0])
                t = float(info["time"])
                if terminated or truncated:
                    raise RuntimeError(f"seed {seed}: the unpushed rollout ended at {t:.2f} s "
                                       f"before a push at {tp:.2f} s: is the env deterministic?")
            snapshots[tp] = (copy.deepcopy(env), obs.copy())
        env.close()

        def start(push: Push) -> tuple[Any, np.ndarray]:
            snap, snap_obs = snapshots[push.time]
            child = copy.deepcopy(snap)
            child.unwrapped.set_pushes((push,))
            return child, snap_obs.copy()

        try:
            return self._play([(lambda p=p: start(p)) for p in pushes], until, progress)
        finally:
            for snap, _ in snapshots.values():
                snap.close()

    def _play(self, starts: Sequence[Callable[[], tuple[Any, np.ndarray]]],
              until: Sequence[float | None], progress: str | None) -> list[Outcome]:
        outcomes: list[Outcome | None] = [None] * len(starts)
        pending = list(range(len(starts)))[::-1]
        live: list[dict[str, Any]] = []
        done = 0
        t_start = time.perf_counter()
        while pending or live:
            while pending and len(live) < self.batch:
                i = pending.pop()
                env, obs = starts[i]()
                tracker = TouchdownTracker(self.robot, len(env.unwrapped.biped.info.sides))
                live.append({"i": i, "env": env, "obs": obs, "policy": self._policy(env),
                             "tracker": tracker, "steps": 0})
            actions = self._act([s["env"] for s in live], [s["policy"] for s in live],
                                [s["obs"] for s in live])
            still = []
            for slot, action in zip(live, actions, strict=True):
                env = slot["env"]
                obs, _, terminated, truncated, info = env.step(action)
                slot["obs"] = obs
                slot["tracker"].update(info)
                slot["steps"] += 1
                t = float(info["time"])
                stop = until[slot["i"]]
                if terminated or truncated or (stop is not None and t >= stop - 1e-9):
                    outcomes[slot["i"]] = Outcome(
                        fell=bool(terminated), fall=str(info.get("fall") or "none"),
                        end_time=t, steps=slot["steps"],
                        touchdowns=tuple(slot["tracker"].times))
                    env.close()
                    done += 1
                    if progress and (done % 40 == 0 or done == len(starts)):
                        print(f"  {progress}: {done}/{len(starts)} episodes "
                              f"({time.perf_counter() - t_start:.0f} s)", flush=True)
                else:
                    still.append(slot)
            live = still
        return [o for o in outcomes if o is not None]


# --- the grid --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Grid:
    phases: tuple[float, ...]
    impulses: tuple[float, ...]
    seeds: tuple[int, ...]
    directions: tuple[str, ...]
    duration: float = 0.2
    start_after: float = 3.0
    horizon: float | None = None


def measure(env_id: str, spec: str, grid: Grid, batch: int = 16,
            label: str | None = None, env_kwargs: Mapping[str, Any] | None = None
            ) -> dict[str, Any]:
    """Unpushed rollouts (touchdowns) then every grid episode of one policy (its envs with
    ``env_kwargs`` over the policy's own)."""
    runner = PolicyRunner(env_id, spec, batch, env_kwargs)
    name = label or spec
    t0, cpu0 = time.perf_counter(), time.process_time()
    # With a horizon the unpushed rollout too stops early, after room for the step to push.
    base_until = (None if grid.horizon is None
                  else grid.start_after + BASELINE_MARGIN + grid.horizon)
    base = runner.run([Job(s, (), base_until) for s in grid.seeds])
    baseline = []
    by_key: dict[tuple[int, str, float, float], tuple[float, Outcome]] = {}
    for seed, out in zip(grid.seeds, base, strict=True):
        window = step_window(out.touchdowns, grid.start_after)
        baseline.append({"seed": seed, "fell": out.fell, "fall": out.fall,
                         "end_time": out.end_time, "window": window,
                         "touchdowns": list(out.touchdowns)})
        if window is None:
            continue  # no full step after start_after: every cell of this seed is a fall
        latest = push_time(window, max(grid.phases)) + grid.duration
        if grid.horizon is None and not out.fell and out.end_time - latest < MIN_RECOVERY:
            print(f"  warning: seed {seed}: a push ends at {latest:.2f} s, less than "
                  f"{MIN_RECOVERY} s before the episode's end ({out.end_time:.2f} s): use a "
                  "smaller --start-after", flush=True)
        keys, pushes, until = [], [], []
        for direction in grid.directions:
            for phase in grid.phases:
                t = push_time(window, phase)
                for impulse in grid.impulses:
                    keys.append((seed, direction, phase, impulse))
                    pushes.append(make_push(t, impulse, direction, grid.duration))
                    until.append(None if grid.horizon is None
                                 else t + grid.duration + grid.horizon)
        outcomes = runner.run_pushes(seed, pushes, until, progress=f"{name}, seed {seed}")
        for key, push, o in zip(keys, pushes, outcomes, strict=True):
            by_key[key] = (push.time, o)
    episodes = []
    for seed in grid.seeds:
        for direction in grid.directions:
            for phase in grid.phases:
                for impulse in grid.impulses:
                    hit = by_key.get((seed, direction, phase, impulse))
                    rec: dict[str, Any] = {"seed": seed, "direction": direction,
                                           "phase": phase, "impulse": impulse}
                    if hit is None:
                        rec.update(push_time=None, survived=False, fall="no_step_unpushed",
                                   end_time=None)
                    else:
                        t, out = hit
                        rec.update(push_time=t, survived=not out.fell, fall=out.fall,
                                   end_time=out.end_time)
                    episodes.append(rec)
    # CPU time too: on a shared machine it is the one-core cost, the wall time is not.
    return {"label": name, "spec": spec, "env_kwargs": dict(env_kwargs or {}),
            "wall_s": time.perf_counter() - t0,
            "cpu_s": time.process_time() - cpu0,
            "baseline": baseline, "episodes": episodes}


def survival_table(episodes: Sequence[dict[str, Any]], direction: str,
                   phases: Sequence[float], impulses: Sequence[float]) -> np.ndarray:
    """Survival fraction over seeds, shape (len(impulses), len(phases)); NaN: no episode."""
    hits = np.zeros((len(impulses), len(phases)))
    counts = np.zeros_like(hits)
    pi = {p: k for k, p in enumerate(phases)}
    ji = {j: k for k, j in enumerate(impulses)}
    for e in episodes:
        if e["direction"] != direction or e["phase"] not in pi or e["impulse"] not in ji:
            continue
        cell = (ji[e["impulse"]], pi[e["phase"]])
        counts[cell] += 1
        hits[cell] += bool(e["survived"])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(counts > 0, hits / np.maximum(counts, 1), np.nan)


def largest_survived(survival: np.ndarray, impulses: Sequence[float],
                     threshold: float = 0.5) -> list[float]:
    """Per phase (column): the largest impulse with survival >= threshold there and at every
    smaller impulse; 0.0 when the smallest already fails."""
    order = np.argsort(impulses)
    out = []
    for col in survival.T:
        best = 0.0
        for k in order:
            if not col[k] >= threshold:  # NaN fails too
                break
            best = float(impulses[k])
        out.append(best)
    return out


def ratio(value: float, base: float) -> float:
    if base > 0:
        return value / base
    return math.inf if value > 0 else math.nan


def summarize(result: dict[str, Any], threshold: float = 0.5) -> dict[str, Any]:
    """Largest survived impulse per phase, per policy and direction; ratios to the first."""
    grid = result["grid"]
    phases, impulses = grid["phases"], grid["impulses"]
    top = max(impulses)
    out: dict[str, Any] = {}
    for direction in grid["directions"]:
        rows = []
        for pol in result["policies"]:
            surv = survival_table(pol["episodes"], direction, phases, impulses)
            rows.append({"label": pol["label"], "largest": largest_survived(surv, impulses,
                                                                            threshold)})
        base = rows[0]["largest"]
        for row in rows[1:]:
            r = [ratio(v, b) for v, b in zip(row["largest"], base, strict=True)]
            row["ratio"] = r
            finite = [x for x in r if not math.isnan(x)]
            row["min_ratio"] = min(finite) if finite else math.nan
            row["saturated"] = [v >= top for v in row["largest"]]
        out[direction] = rows
    return out


def format_table(summary: dict[str, Any], phases: Sequence[float], threshold: float,
                 n_seeds: int, target: float = 1.5) -> str:
    lines = []
    for direction, rows in summary.items():
        lines.append(f"{direction} pushes: largest impulse survived (N s) = the largest grid "
                     f"impulse with survival >= {threshold:.0%} over {n_seeds} seed(s) at it "
                     "and at every smaller grid impulse")
        head = f"{'phase':>6} " + " ".join(f"{r['label']:>14}" for r in rows)
        head += "".join(f" {'ratio ' + r['label']:>18}" for r in rows[1:])
        lines.append(head)
        for k, phase in enumerate(phases):
            line = f"{phase:6.3f} " + " ".join(f"{r['largest'][k]:14.1f}" for r in rows)
            for r in rows[1:]:
                mark = ">=" if r["saturated"][k] else ""
                line += f" {mark + format(r['ratio'][k], '.2f'):>18}"
            lines.append(line)
        for r in rows[1:]:
            met = "met" if r["min_ratio"] >= target else "not met"
            lines.append(f"min ratio {r['label']} / {rows[0]['label']} over phases: "
                         f"{r['min_ratio']:.2f} (target >= {target}: {met})")
        lines.append("")
    return "\n".join(lines)


def plot(result: dict[str, Any], summary: dict[str, Any], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = result["grid"]
    phases, impulses = grid["phases"], grid["impulses"]
    pols, dirs = result["policies"], grid["directions"]
    fig, axes = plt.subplots(len(dirs), len(pols), squeeze=False, sharex=True, sharey=True,
                             figsize=(3.6 * len(pols) + 1.2, 3.0 * len(dirs) + 1.2),
                             layout="constrained")
    order = np.argsort(impulses)
    image = None
    for r, direction in enumerate(dirs):
        for c, pol in enumerate(pols):
            ax = axes[r][c]
            # Cells on index coordinates (the grids need not be evenly spaced).
            surv = survival_table(pol["episodes"], direction, phases, impulses)[order]
            image = ax.imshow(surv, origin="lower", aspect="auto", cmap="RdYlGn", vmin=0,
                              vmax=1, interpolation="nearest")
            # The largest impulse survived: a bar on the top edge of its cell (bottom edge of
            # the grid when even the smallest impulse fails).
            rank = {float(impulses[k]): i for i, k in enumerate(order)}
            tops = [rank[v] + 0.5 if v > 0 else -0.5
                    for v in summary[direction][c]["largest"]]
            ax.hlines(tops, np.arange(len(phases)) - 0.5, np.arange(len(phases)) + 0.5,
                      colors="k", linewidth=2.5)
            ax.set_title(f"{pol['label']}, {direction} pushes", fontsize=10)
            ax.set_xticks(range(len(phases)), [f"{ph:.2f}" for ph in phases],
                          fontsize=7)
            ax.set_yticks(range(len(order)), [f"{impulses[k]:g}" for k in order], fontsize=8)
    fig.suptitle(f"{result['env_id']}: survival over {len(grid['seeds'])} terrain seed(s), "
                 f"one {grid['duration']} s trunk push\nblack bars: largest impulse survived "
                 f"(>= {result['threshold']:.0%} there and at every smaller impulse)",
                 fontsize=9)
    fig.supxlabel("gait phase at push start (fraction of the step from touchdown)", fontsize=9)
    fig.supylabel("push impulse (N s)", fontsize=9)
    fig.colorbar(image, ax=axes, label="survival fraction", shrink=0.8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def extra_env_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Env kwargs to lay over a policy's own: any but the grid's own push settings."""
    fixed = sorted({"pushes", "push_rate"} & set(kwargs))
    if fixed:
        raise ValueError(f"env kwargs {fixed} are the grid's own (one push per episode, the "
                         f"task's random pushes off); drop them")
    return dict(kwargs)


def env_kwargs_list(specs: Sequence[str], texts: Sequence[str] | None) -> list[dict[str, Any]]:
    """Each policy's extra env kwargs from ``--env-kwargs`` (none, one for all, one each)."""
    if not texts:
        return [{} for _ in specs]
    if len(texts) not in (1, len(specs)):
        raise ValueError(f"--env-kwargs needs one JSON object for every policy or one per "
                         f"policy ({len(specs)}), got {len(texts)}")
    parsed = [extra_env_kwargs(json_kwargs(text)) for text in texts]
    return parsed * len(specs) if len(parsed) == 1 else parsed


def _labels(specs: Sequence[str], labels: Sequence[str] | None) -> list[str]:
    if labels:
        if len(labels) != len(specs):
            raise ValueError(f"--labels needs one label per policy ({len(specs)}), got "
                             f"{len(labels)}")
        return list(labels)
    models = [s for s in specs if s != REFERENCE]
    if len(models) == 1:
        return ["reference" if s == REFERENCE else "residual" for s in specs]
    return ["reference" if s == REFERENCE else Path(s).parent.name or Path(s).stem
            for s in specs]


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else str(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env-id", required=True, choices=PUSH_TASKS)
    p.add_argument("--policies", nargs="+", default=[REFERENCE],
                   help="'reference', model .zip paths and/or pretrained:NAME; the first is "
                        "the baseline of the ratios (default: reference only)")
    p.add_argument("--labels", nargs="+", help="one label per policy (default: reference / "
                   "residual, or the run folder names)")
    p.add_argument("--phases", type=int, help=f"number of gait phases k/N (default "
                   f"{DEFAULT_PHASES}, quick {QUICK_PHASES})")
    p.add_argument("--impulses", type=float, nargs="+", help="impulses in N s (default per "
                   "robot: 7-link 6..60 step 6, 5-link 2..20 step 2)")
    p.add_argument("--seeds", type=int, help="number of terrain seeds (default 3, quick 1)")
    p.add_argument("--seed", type=int, default=SEED0, help=f"first seed (default {SEED0})")
    p.add_argument("--directions", nargs="+", choices=list(DIRECTIONS), default=["backward"])
    p.add_argument("--duration", type=float, default=0.2, help="push duration, s")
    p.add_argument("--start-after", type=float, default=3.0,
                   help="the pushed step is the first starting at or after this time, s")
    p.add_argument("--horizon", type=float, help="stop (survived) this many s after the push "
                   "ends (default: the task's full 10 s episode)")
    p.add_argument("--threshold", type=float, default=0.5,
                   help="survival fraction that counts as surviving an impulse")
    p.add_argument("--batch", type=int, default=16, help="envs stepped per policy call")
    p.add_argument("--quick", action="store_true",
                   help="small grid (3 phases x 4 impulses x 1 seed) unless overridden")
    p.add_argument("--out", type=Path, help="figure path (default docs/figures/"
                   "push_robustness_<robot>.png; the JSON beside it, same name)")
    p.add_argument("--no-figure", action="store_true")
    p.add_argument("--env-kwargs", nargs="+", metavar="JSON",
                   help="env kwargs over each policy's own, as a JSON object: one for every "
                        "policy or one per policy, e.g. '{}' '{\"reference_params\": "
                        "{\"fsm\": {\"backward_steps\": true}}}'")
    args = p.parse_args(argv)
    if args.phases is not None and args.phases < 1:
        p.error(f"--phases must be >= 1, got {args.phases}")
    if args.seeds is not None and args.seeds < 1:
        p.error(f"--seeds must be >= 1, got {args.seeds}")
    if args.impulses is not None and (len(set(args.impulses)) != len(args.impulses)
                                      or min(args.impulses) <= 0):
        p.error(f"--impulses must be distinct and > 0, got {args.impulses}")
    if not 0 < args.duration <= 1.0:
        p.error(f"--duration must be in (0, 1] s, got {args.duration}")
    if not 0 < args.threshold <= 1:
        p.error(f"--threshold must be in (0, 1], got {args.threshold}")
    if args.horizon is not None and args.horizon <= 0:
        p.error(f"--horizon must be > 0 s, got {args.horizon}")
    if args.batch < 1:
        p.error(f"--batch must be >= 1, got {args.batch}")
    for spec in args.policies:
        try:
            policy_env_kwargs(spec)  # 'reference', a model .zip or a shipped pretrained:NAME
        except ValueError as err:
            p.error(f"policy {spec!r}: {err}")
    try:
        args.label_list = _labels(args.policies, args.labels)
        args.kwargs_list = env_kwargs_list(args.policies, args.env_kwargs)
    except ValueError as err:
        p.error(str(err))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    import torch

    torch.set_num_threads(1)  # a tiny MLP: more threads only fight the physics for the core
    robot = robot_of(args.env_id)
    n_phases = args.phases or (QUICK_PHASES if args.quick else DEFAULT_PHASES)
    grid = Grid(
        phases=tuple(k / n_phases for k in range(n_phases)),
        impulses=tuple(sorted(args.impulses or (QUICK_IMPULSES if args.quick
                                                else DEFAULT_IMPULSES)[robot])),
        seeds=tuple(args.seed + i for i in range(args.seeds or (1 if args.quick else 3))),
        directions=tuple(args.directions), duration=args.duration,
        start_after=args.start_after, horizon=args.horizon)
    max_force = max(grid.impulses) / grid.duration
    if max_force > 10_000:
        raise SystemExit(f"push_robustness: error: impulse {max(grid.impulses)} N s over "
                         f"{grid.duration} s is {max_force:.0f} N, above the env's 10 kN")
    result: dict[str, Any] = {"env_id": args.env_id, "robot": robot, "grid": asdict(grid),
                              "threshold": args.threshold, "policies": []}
    for spec, label, extra in zip(args.policies, args.label_list, args.kwargs_list,
                                  strict=True):
        print(f"{label} ({spec}): {len(grid.seeds)} seeds x {len(grid.directions)} "
              f"direction(s) x {len(grid.phases)} phases x {len(grid.impulses)} impulses",
              flush=True)
        rec = measure(args.env_id, spec, grid, args.batch, label, extra)
        print(f"  {label}: {rec['wall_s']:.0f} s wall, {rec['cpu_s']:.0f} s CPU", flush=True)
        for b in rec["baseline"]:
            if b["window"] is None:
                print(f"  warning: {label} seed {b['seed']}: no full step after "
                      f"{grid.start_after} s unpushed (fall {b['fall']}); its cells count "
                      "as falls")
        result["policies"].append(rec)
    summary = summarize(result, args.threshold)
    result["summary"] = summary
    print()
    print(format_table(summary, grid.phases, args.threshold, len(grid.seeds)))
    out = args.out or Path("docs/figures") / f"push_robustness_{robot}.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    json_path = out.with_suffix(".json")
    json_path.write_text(json.dumps(_json_safe(result), indent=1))
    print(f"wrote {json_path}")
    if not args.no_figure:
        plot(result, summary, out)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

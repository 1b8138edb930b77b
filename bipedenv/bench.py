"""The controller benchmark: robots x terrains x pushes x policies, every cell through the one
evaluation loop (:mod:`bipedenv.evaluation`).

Terrains: flat; the thesis sine patch; seeded random rough ground of amplitude 2, 4, 6, 8 cm;
steps of 2, 4, 6 cm; slopes of +-5 degrees. Pushes: none, or one horizontal backward push on the
trunk of a given impulse (N s) over 0.2 s. Each cell plays the same episode seeds (the env
draws a random terrain from the reset seed), so a cell's result depends on the cell alone:
serial, worker processes and a Ray cluster give identical results.

:func:`write_outputs` writes ``results.csv``, ``results.json``, ``results.md`` and heat maps of
the success rate over terrain level x push impulse into an output folder.
"""

from __future__ import annotations

import csv
import json
import multiprocessing
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import bipedenv
from bipedenv.evaluation import REFERENCE, evaluate, policy_env_kwargs, summarize
from bipedenv.models import ROBOTS
from bipedenv.terrain import TERRAINS

__all__ = [
    "FAMILIES",
    "Cell",
    "cell_env",
    "full_grid",
    "map_tasks",
    "quick_grid",
    "run_cell",
    "run_cells",
    "write_outputs",
]

# Terrain families: the terrain registry's kinds, each with its levels (Terrain.grid_levels:
# rough 2-8 cm, steps 2-6 cm, slopes -5 and 5 degrees, the robot's thesis patch, flat ground).
FAMILIES: tuple[str, ...] = tuple(TERRAINS)
# Backward trunk impulses (N s): 10 N s is ~0.2 m/s of the 7-link's 45 kg; the reference
# survives 20 N s on flat ground and fails beyond 30 N s.
PUSHES_NS: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0, 40.0)
PUSH_DURATION = 0.2  # s
PUSH_TIME = 3.0  # s: on the feature (the terrains start at x = 1.5 m, ~0.8 m/s walking)
SEEDS = 10
MAX_STEPS = 1000  # 10 s at 100 Hz


@dataclass(frozen=True)
class Cell:
    """One benchmark cell. ``level``: the terrain's size in its own unit (cm of amplitude or
    step height, degrees of slope, 0 for flat); ``push``: impulse in N s."""

    robot: str
    family: str
    level: float
    push: float
    policy: str
    seeds: tuple[int, ...]
    max_episode_steps: int = MAX_STEPS
    push_time: float = PUSH_TIME

    def terrain(self) -> tuple[str, dict[str, Any]]:
        """The env's ``terrain`` and ``terrain_kwargs`` (the kind's :meth:`Terrain.sized`)."""
        if self.family not in TERRAINS:
            raise ValueError(f"unknown terrain family {self.family!r}; valid choices: {FAMILIES}")
        return self.family, TERRAINS[self.family].sized(self.level, self.robot)

    def env_kwargs(self) -> dict[str, Any]:
        terrain, terrain_kwargs = self.terrain()
        kwargs: dict[str, Any] = {"robot": self.robot, "terrain": terrain,
                                  "terrain_kwargs": terrain_kwargs}
        # explicit even without a push: it replaces any pushes a model was trained with
        kwargs["pushes"] = []
        if self.push > 0:
            force = (-self.push / PUSH_DURATION, 0.0)
            kwargs["pushes"] = [{"time": self.push_time, "force": force,
                                 "duration": PUSH_DURATION}]
        if self.policy == REFERENCE:
            # zero residual: the reference at every physics step, exactly
            kwargs["action_mode"] = "residual"
        return kwargs

    def key(self) -> dict[str, Any]:
        return {"robot": self.robot, "terrain": self.family, "level": self.level,
                "push": self.push, "policy": self.policy}


def _check(name: str, values: Iterable[str], valid: Sequence[str]) -> list[str]:
    out = list(values)
    for v in out:
        if v not in valid:
            raise ValueError(f"unknown {name} {v!r}; valid choices: {list(valid)}")
    return out


def _levels(family: str, robot: str) -> tuple[float, ...]:
    return TERRAINS[family].grid_levels(robot)


def _policy_robot(policy: str) -> str | None:
    """The robot a trained model drives (None: any, the reference)."""
    env_id, kwargs = policy_env_kwargs(policy)
    if env_id is None and not kwargs:
        return None
    preset = bipedenv.ENV_IDS.get(env_id or "", {})
    return str(kwargs.get("robot", preset.get("robot", "seven_link")))


def full_grid(robots: Sequence[str] = ROBOTS, families: Sequence[str] = FAMILIES,
              pushes: Sequence[float] = PUSHES_NS, policies: Sequence[str] = (REFERENCE,),
              seeds: int = SEEDS, max_episode_steps: int = MAX_STEPS,
              push_time: float = PUSH_TIME) -> list[Cell]:
    """Every robot x terrain level x push x policy; a trained model only on its own robot."""
    robots = _check("robot", robots, ROBOTS)
    families = _check("terrain family", families, FAMILIES)
    if seeds < 1 or max_episode_steps < 1:
        raise ValueError("seeds and max_episode_steps must be >= 1")
    if any(p < 0 for p in pushes):
        raise ValueError(f"push impulses must be >= 0, got {list(pushes)}")
    owners = {p: _policy_robot(p) for p in policies}
    cells = []
    for robot in robots:
        for family in families:
            for level in _levels(family, robot):
                for push in pushes:
                    for policy in policies:
                        if owners[policy] not in (None, robot):
                            continue
                        cells.append(Cell(robot, family, level, float(push), policy,
                                          tuple(range(seeds)), max_episode_steps, push_time))
    return cells


def quick_grid(policies: Sequence[str] = (REFERENCE,)) -> list[Cell]:
    """A few seconds' smoke grid: the 7-link, flat and 4 cm rough, no push and 20 N s."""
    cells = []
    for family, level in (("flat", 0.0), ("rough", 4.0)):
        for push in (0.0, 20.0):
            for policy in policies:
                if _policy_robot(policy) in (None, "seven_link"):
                    cells.append(Cell("seven_link", family, level, push, policy, (0, 1),
                                      max_episode_steps=300, push_time=1.5))
    return cells


def cell_env(cell: Cell) -> tuple[str, dict[str, Any]]:
    """The env id and kwargs a cell runs in: a model's training env under the cell's terrain
    and pushes."""
    kwargs = cell.env_kwargs()
    env_id = "BTSLIPWalker-v0"
    if cell.policy != REFERENCE:
        trained_id, trained = policy_env_kwargs(cell.policy)
        env_id = trained_id or env_id
        kwargs = {**trained, **kwargs}
    return env_id, kwargs


def run_cell(cell: Cell) -> dict[str, Any]:
    """Evaluate one cell: its key, the summary and the per-episode metrics."""
    env_id, kwargs = cell_env(cell)
    results = evaluate(cell.policy, env_id=env_id, seeds=cell.seeds, env_kwargs=kwargs,
                       max_episode_steps=cell.max_episode_steps)
    return {**cell.key(), "seeds": list(cell.seeds), **summarize(results).as_dict(),
            "episodes_detail": [r.as_dict() for r in results]}


def _ray_map(fn: Callable[[Any], Any], items: Sequence[Any], address: str,
             advance: Callable[[], None]) -> list[Any]:
    try:
        import ray
    except ImportError as err:
        raise ValueError("--ray-address needs ray: pip install 'bipedenv[cluster]'") from err
    if not ray.is_initialized():
        try:
            ray.init(address=address, log_to_driver=False)
        except (ConnectionError, RuntimeError) as err:
            # no cluster at that address: a usage error, before any task runs
            raise ValueError(f"--ray-address {address!r}: {err}") from None
    remote = ray.remote(num_cpus=1)(fn)
    refs = [remote.remote(item) for item in items]
    index = {ref: i for i, ref in enumerate(refs)}
    out: list[Any] = [None] * len(items)
    pending = list(refs)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            out[index[ref]] = ray.get(ref)
            advance()
    return out


def map_tasks(fn: Callable[[Any], Any], items: Sequence[Any], workers: int = 1,
              ray_address: str | None = None, progress: bool = True,
              desc: str = "tasks") -> list[Any]:
    """``[fn(item) for item in items]`` in order: serially (``workers=1``), in ``workers``
    local processes, or as Ray tasks (one CPU each) on the cluster at ``ray_address`` (an
    already initialised Ray is used as it is). ``fn`` must be importable by the workers (a
    module-level function). The benchmark grid and ``bipedenv sweep`` run through it."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers!r}")
    from tqdm import tqdm

    bar = tqdm(total=len(items), desc=desc, unit="task", disable=not progress)
    try:
        if ray_address is not None:
            return _ray_map(fn, items, ray_address, lambda: bar.update(1))
        if workers == 1:
            results = []
            for item in items:
                results.append(fn(item))
                bar.update(1)
            return results
        # spawn: workers start clean (no forked MuJoCo/torch state), as on macOS and Windows
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = [pool.submit(fn, item) for item in items]
            results = []
            for future in futures:
                results.append(future.result())
                bar.update(1)
            return results
    finally:
        bar.close()


def run_cells(cells: Sequence[Cell], workers: int = 1, ray_address: str | None = None,
              progress: bool = True) -> list[dict[str, Any]]:
    """Run the cells in order of the list (:func:`map_tasks`: serially, in ``workers`` local
    processes, or as Ray tasks on the cluster at ``ray_address``)."""
    return map_tasks(run_cell, cells, workers, ray_address, progress, desc="bench cells")


_COLUMNS = ("robot", "terrain", "level", "push", "policy", "episodes", "success_rate",
            "distance_mean", "distance_std", "speed_mean", "cost_of_transport_mean",
            "return_mean", "falls")


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(results: Sequence[dict[str, Any]]) -> str:
    """One row per cell: success, distance, speed, cost of transport, falls by cause."""
    lines = [
        "| robot | terrain | push (N s) | policy | success | distance (m) | speed (m/s) "
        "| CoT | falls |",
        "|---|---|---:|---|---:|---:|---:|---:|---|",
    ]
    for r in results:
        unit = TERRAINS[r["terrain"]].size_unit
        terrain = r["terrain"] if not unit else f"{r['terrain']} {r['level']:g} {unit}"
        falls = ", ".join(f"{k} {v}" for k, v in r["falls"].items()) or "-"
        policy = r["policy"] if r["policy"] == REFERENCE else Path(r["policy"]).parent.name
        lines.append(
            f"| {r['robot']} | {terrain} | {r['push']:g} | {policy} "
            f"| {r['success_rate']:.0%} | {r['distance_mean']:.2f} ± {r['distance_std']:.2f} "
            f"| {r['speed_mean']:.2f} | {_fmt(r['cost_of_transport_mean'])} | {falls} |"
        )
    return "\n".join(lines) + "\n"


def _heat_mapped() -> tuple[str, ...]:
    """The families with sizes above flat ground, so that flat ground is their level 0 (rough,
    steps; not a slope's up and down, not the thesis patch's one size)."""
    return tuple(kind for kind, cls in TERRAINS.items() if cls.size_param is not None
                 and len(cls.levels) > 1 and min(cls.levels) > 0)


def _heatmaps(results: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """Success over terrain level x push, per robot, policy and terrain family that has levels
    (:func:`_heat_mapped`: rough, steps); flat ground is level 0 of each."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    paths = []
    groups = {(r["robot"], r["policy"]) for r in results}
    for robot, policy in sorted(groups):
        mine = [r for r in results if r["robot"] == robot and r["policy"] == policy]
        for family in _heat_mapped():
            rows = [r for r in mine if r["terrain"] in ("flat", family)]
            if not any(r["terrain"] == family for r in rows):
                continue
            levels = sorted({r["level"] if r["terrain"] == family else 0.0 for r in rows})
            pushes = sorted({r["push"] for r in rows})
            grid = np.full((len(levels), len(pushes)), np.nan)
            for r in rows:
                level = r["level"] if r["terrain"] == family else 0.0
                grid[levels.index(level), pushes.index(r["push"])] = r["success_rate"]
            fig, ax = plt.subplots(figsize=(1.2 * len(pushes) + 2, 0.8 * len(levels) + 1.5))
            image = ax.imshow(grid, origin="lower", vmin=0, vmax=1, cmap="RdYlGn",
                              aspect="auto")
            for (i, j), v in np.ndenumerate(grid):
                if np.isfinite(v):
                    ax.text(j, i, f"{v:.0%}", ha="center", va="center", fontsize=9)
            ax.set_xticks(range(len(pushes)), [f"{p:g}" for p in pushes])
            ax.set_yticks(range(len(levels)), [f"{v:g}" for v in levels])
            ax.set_xlabel("backward push impulse (N s)")
            kind = TERRAINS[family]
            ax.set_ylabel(f"{family} {kind.size_param} ({kind.size_unit})")
            name = policy if policy == REFERENCE else Path(policy).parent.name
            ax.set_title(f"success: {robot}, {name}")
            fig.colorbar(image, ax=ax, label="success rate")
            fig.tight_layout()
            path = out / f"heatmap_{robot}_{name}_{family}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            paths.append(path)
    return paths


def write_outputs(results: Sequence[dict[str, Any]], out: str | Path) -> list[Path]:
    """``results.csv`` (one row per cell), ``results.json`` (with every episode),
    ``results.md`` and the heat maps; returns the paths written."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "results.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(_COLUMNS)
        for r in results:
            writer.writerow([json.dumps(r[c]) if c == "falls" else r[c] for c in _COLUMNS])
    json_path = out / "results.json"
    json_path.write_text(json.dumps(list(results), indent=1))
    md_path = out / "results.md"
    md_path.write_text(markdown_table(results))
    return [csv_path, json_path, md_path, *_heatmaps(results, out)]

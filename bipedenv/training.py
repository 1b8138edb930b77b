"""Residual (and from-scratch torque) RL with Stable-Baselines3 on the bipedenv envs.

Hyperparameters come from ``bipedenv/hyperparams/{algo}.yml`` (keyed by env id, in the RL Zoo
layout: the same file loads unchanged in ``python -m rl_zoo3.train``; see the comments in
ppo.yml) or a ``--hyperparams`` file, overridden by ``overrides`` (dotted keys,
``env_kwargs.residual_scale=0.3``). :func:`train` writes into ``out``:

- ``model.zip`` and ``vecnormalize.pkl`` (the final model and its normalisation statistics);
- ``best_model.zip`` and ``best_model_vecnormalize.pkl`` (best validation evaluation so far);
- ``checkpoints/rl_model_<steps>_steps.zip`` with ``rl_model_vecnormalize_<steps>_steps.pkl``
  (and SAC's latest ``rl_model_replay_buffer_<steps>_steps.pkl``), the last one at the final
  step: :func:`resume` continues from the newest;
- ``evaluations.csv``: the learning curve, one row per evaluation (timesteps, success rate,
  distance, speed, return) on the validation seeds (:data:`EVAL_SEED` on), disjoint from the
  training envs' seeds and from the held-out test seeds (2 000 000 on) of ``docs/results.md``;
- ``monitor/``: VecMonitor files of the training episodes (one per training segment);
  ``tb/`` TensorBoard logs when tensorboard is installed;
- ``run.json``: algorithm, env id and kwargs, merged hyperparameters, seed, the settings
  :func:`resume` needs, status, wall time and steps/s; written when training starts and updated
  when it ends, so that ``bipedenv eval --policy out/model.zip`` rebuilds the same env.

In residual mode the actor's output layer starts at zero (:func:`zero_residual_output`): a new
policy's deterministic action is exactly 0, i.e. exactly the reference controller. Torch runs
one thread by default (:func:`configure_threads`): a 64-unit MLP gains nothing from more, and on a
shared machine extra threads collapse PPO to tens of steps/s.
"""

from __future__ import annotations

import ast
import copy
import csv
import importlib
import importlib.util
import json
import os
import pickle
import re
import time
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from bipedenv.envs.reference import ACTION_MODES
from bipedenv.evaluation import (
    DEFAULT_ENV_ID,
    RUN_FILE,
    NormalizedPolicy,
    evaluate,
    make_env,
    summarize,
)

__all__ = [
    "ALGOS",
    "EVAL_SEED",
    "MODES",
    "VEC_ENVS",
    "apply_overrides",
    "build_model",
    "configure_threads",
    "latest_checkpoint",
    "load_hyperparams",
    "make_vec_env",
    "resume",
    "train",
    "train_or_resume",
    "zero_residual_output",
]

ALGOS: tuple[str, ...] = ("ppo", "sac")
# The action modes: the env's registry (torque, residual, command; bipedenv.envs.reference).
MODES: tuple[str, ...] = ACTION_MODES
# Vector-env backends: "batched" (bipedenv.vector's native batched env), "dummy" (SB3
# DummyVecEnv, in-process: faster than subprocesses for this env on a 2-core machine),
# "subproc" (SB3 SubprocVecEnv).
VEC_ENVS: tuple[str, ...] = ("batched", "dummy", "subproc")
DEFAULT_VEC_ENV = "batched"
# Validation episodes reset with seeds from here on. Training envs use seed .. seed + n_envs - 1
# (plus n_envs per resume; their own generators afterwards), always below this; the held-out
# test episodes of docs/results.md start at 2 000 000.
EVAL_SEED = 1_000_000
TEST_SEED = 2_000_000
# One validation evaluation (10 episodes x <= 1000 steps, one env, a predict per step) runs at
# ~0.75 x the env's own step rate (measured: 10 000 steps in 38-55 s on the loaded 2-core
# machine, env alone 346 steps/s); every 100k training steps that is ~10 % of a run's wall
# time (--eval-freq 200000 halves it).
EVAL_FREQ = 100_000
EVAL_EPISODES = 10
EVAL_MAX_STEPS = 1000
CHECKPOINT_FREQ = 50_000
# RL Zoo's keys that are not keyword arguments of the algorithm, plus max_episode_steps (a
# bipedenv --set shortcut for the TimeLimit wrapper; never in the packaged files).
_ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "env_wrapper",
             "callback", "frame_stack", "vec_env_wrapper", "monitor_kwargs")
_META_KEYS = (*_ZOO_KEYS, "max_episode_steps")
_UNSUPPORTED = ("frame_stack", "vec_env_wrapper")
_TIME_LIMIT = ("gymnasium.wrappers.TimeLimit", "gymnasium.wrappers.time_limit.TimeLimit")
# Older bipedenv files named activations; the Zoo writes nn.<Class>.
_ACTIVATIONS = {"tanh": "Tanh", "relu": "ReLU", "elu": "ELU", "leaky_relu": "LeakyReLU"}
_NN_PREFIXES = ("nn.", "th.nn.", "torch.nn.")
_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip$")


def _choice(name: str, value: str, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; valid choices: {list(choices)}")
    return value


def configure_threads(n: int | None = 1) -> None:
    """``n`` torch threads and OMP/MKL_NUM_THREADS=n (inherited by SubprocVecEnv and sweep
    workers); ``None`` or 0 leaves both as they are."""
    if not n:
        return
    if n < 0:
        raise ValueError(f"torch_threads must be >= 0, got {n!r}")
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(n)
    import torch

    torch.set_num_threads(n)


# --- hyperparameter files ---------------------------------------------------------------------
def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else f"{head}.{node.attr}"
    return None


def parse_expression(text: str) -> Any:
    """A Zoo-style Python expression string (``"dict(log_std_init=-2, net_arch=dict(pi=[64],
    vf=[64]), activation_fn=nn.Tanh)"``) read without ``eval``: literals, lists, tuples,
    dicts, ``dict(...)`` calls; ``nn.<Name>`` is kept as that text (see :func:`_policy_kwargs`)."""

    def convert(node: ast.AST) -> Any:
        if isinstance(node, ast.Constant):
            return node.value
        if (isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd)
                and isinstance(node.operand, ast.Constant)
                and isinstance(node.operand.value, int | float)):
            value = node.operand.value
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.List | ast.Tuple):
            return [convert(e) for e in node.elts]
        if isinstance(node, ast.Dict) and all(k is not None for k in node.keys):
            return {convert(k): convert(v) for k, v in zip(node.keys, node.values, strict=True)}
        if (isinstance(node, ast.Call) and _dotted(node.func) == "dict" and not node.args
                and all(kw.arg is not None for kw in node.keywords)):
            return {kw.arg: convert(kw.value) for kw in node.keywords}
        dotted = _dotted(node)
        if dotted is not None and dotted.startswith(_NN_PREFIXES):
            return dotted
        if dotted in ("True", "False", "None"):
            return {"True": True, "False": False, "None": None}[dotted]
        raise ValueError(f"unsupported expression {ast.unparse(node)!r} in {text!r} (literals, "
                         "lists, dict(...) and nn.<Class> only)")

    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"cannot parse {text!r}: {err.msg}") from err
    return convert(tree.body)


def _entries(value: Any, key: str) -> list[tuple[str, dict[str, Any]]]:
    """A Zoo ``env_wrapper`` / ``callback`` value: a name, a {name: kwargs} or a list of them."""
    if value is None:
        return []
    out = []
    for item in value if isinstance(value, list) else [value]:
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            if not isinstance(name, str) or not isinstance(kwargs, Mapping | None):
                raise ValueError(f"bad {key} entry {item!r}: use NAME or {{NAME: {{kwargs}}}}")
            out.append((name, dict(kwargs or {})))
        else:
            raise ValueError(f"bad {key} entry {item!r}: use NAME or {{NAME: {{kwargs}}}}")
    return out


def _import(path: str, key: str) -> Any:
    module, _, name = path.rpartition(".")
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError, ValueError) as err:
        raise ValueError(f"{key} {path!r} cannot be imported: {err}") from err


def canonical(params: Mapping[str, Any]) -> dict[str, Any]:
    """An entry with Zoo strings read into data (``policy_kwargs`` and ``normalize`` strings to
    dicts), JSON-able, so overrides, run.json and :func:`resume` see one form."""
    out = copy.deepcopy(dict(params))
    for key in ("policy_kwargs", "normalize"):
        if isinstance(out.get(key), str):
            out[key] = parse_expression(out[key])
    if not isinstance(out.get("policy_kwargs") or {}, Mapping):
        raise ValueError(f"policy_kwargs must be a mapping, got {out['policy_kwargs']!r}")
    for key in _UNSUPPORTED:
        if out.get(key) is not None:
            raise ValueError(f"{key} is not supported by bipedenv train (RL Zoo only)")
    return out


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameter entry of ``env_id`` from the packaged ``{algo}.yml`` or from
    ``path`` (its ``default`` entry for a bipedenv id it does not list, as in RL Zoo), in
    :func:`canonical` form."""
    _choice("algo", algo, ALGOS)
    if path is None:
        text = resources.files("bipedenv").joinpath("hyperparams", f"{algo}.yml").read_text()
    else:
        text = Path(path).read_text()
    table = yaml.safe_load(text) or {}
    if env_id not in table and env_id in _registered() and "default" in table:
        env_id = "default"  # as RL Zoo does: a bipedenv id without its own entry
    if env_id not in table:
        keys = sorted(k for k in table if k != "default")
        raise ValueError(f"no {algo} hyperparameters for env id {env_id!r}; valid choices: {keys}")
    return canonical(table[env_id])


def _registered() -> tuple[str, ...]:
    import bipedenv

    return tuple(bipedenv.ENV_IDS)


def apply_overrides(params: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """``key=value`` items with dotted keys into nested dicts; values are parsed as YAML."""
    out = copy.deepcopy(params)
    for item in overrides:
        key, sep, raw = item.partition("=")
        if not sep or not key:
            raise ValueError(f"override must be key=value (dotted keys for nesting), got {item!r}")
        node = out
        parts = key.split(".")
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ValueError(f"cannot set {key!r}: {part!r} is not a mapping")
            node = child
        node[parts[-1]] = yaml.safe_load(raw)
    return out


def episode_steps(params: Mapping[str, Any]) -> tuple[int | None, list[tuple[str, dict]]]:
    """The training episode length (a ``max_episode_steps`` override, else the TimeLimit
    wrapper's) and the other env wrappers of an entry."""
    steps = params.get("max_episode_steps")
    others = []
    for name, kwargs in _entries(params.get("env_wrapper"), "env_wrapper"):
        if name in _TIME_LIMIT:
            if steps is None:
                steps = kwargs.get("max_episode_steps")
        else:
            others.append((name, kwargs))
    return (None if steps is None else int(steps)), others


def _schedule(value: Any) -> Any:
    """The Zoo's ``lin_<x>``: linear decay from x to 0 over training."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress: progress * start
    return value


def _policy_kwargs(raw: Mapping[str, Any] | None) -> dict[str, Any]:
    import torch.nn as nn

    kwargs = dict(raw or {})
    name = kwargs.get("activation_fn")
    if isinstance(name, str):
        cls_name = _ACTIVATIONS.get(name)
        if cls_name is None and name.startswith(_NN_PREFIXES):
            cls_name = name.rpartition(".")[2]
        cls = getattr(nn, cls_name or "", None)
        if not (isinstance(cls, type) and issubclass(cls, nn.Module)):
            raise ValueError(f"unknown activation_fn {name!r}; valid choices: "
                             f"{[f'nn.{v}' for v in _ACTIVATIONS.values()]}")
        kwargs["activation_fn"] = cls
    return kwargs


def zero_residual_output(model: Any) -> None:
    """Zero the actor's output layer (see :func:`bipedenv.callbacks.zero_residual_output`)."""
    from bipedenv.callbacks import zero_residual_output as zero

    zero(model)


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[_choice("algo", algo, ALGOS)]


def _env_kwargs(params: Mapping[str, Any], mode: str | None) -> dict[str, Any]:
    kwargs = dict(params.get("env_kwargs") or {})
    if mode is not None:
        kwargs["action_mode"] = _choice("mode", mode, MODES)
    kwargs.setdefault("action_mode", "residual")
    return kwargs


def algo_kwargs(params: Mapping[str, Any]) -> dict[str, Any]:
    """The keyword arguments of the algorithm's constructor: the entry without the Zoo's keys."""
    kwargs = {k: v for k, v in params.items() if k not in _META_KEYS}
    kwargs["policy_kwargs"] = _policy_kwargs(kwargs.get("policy_kwargs"))
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    return kwargs


def build_model(algo: str, env: Any, params: Mapping[str, Any], seed: int,
                tensorboard_log: str | None = None) -> Any:
    """An SB3 model of ``algo`` on ``env`` from a hyperparameter entry; residual mode (read from
    the entry's env_kwargs) zeroes the actor output."""
    from bipedenv.callbacks import ZERO_IS_REFERENCE

    cls = _algo_class(algo)
    try:
        model = cls(params.get("policy", "MlpPolicy"), env, seed=seed, device="cpu",
                    tensorboard_log=tensorboard_log, verbose=0, **algo_kwargs(params))
    except TypeError as err:
        raise ValueError(f"bad {algo} hyperparameter: {err}") from err
    if _env_kwargs(params, None)["action_mode"] in ZERO_IS_REFERENCE:
        zero_residual_output(model)
    return model


def callbacks_of(params: Mapping[str, Any]) -> list[Any]:
    """The entry's ``callback:`` list as callback objects (import paths, as RL Zoo does)."""
    out = []
    for name, kwargs in _entries(params.get("callback"), "callback"):
        cls = _import(name, "callback")
        try:
            out.append(cls(**kwargs))
        except TypeError as err:
            raise ValueError(f"bad callback {name}: {err}") from err
    return out


# --- vector envs ------------------------------------------------------------------------------
def _make_one(env_id: str, max_episode_steps: int | None, env_kwargs: dict[str, Any],
              wrappers: Sequence[tuple[str, dict[str, Any]]]) -> Any:
    env = make_env(env_id, max_episode_steps=max_episode_steps, **env_kwargs)
    for name, kwargs in wrappers:
        env = _import(name, "env_wrapper")(env, **kwargs)
    return env


def make_vec_env(env_id: str = DEFAULT_ENV_ID, n_envs: int = 1, seed: int = 0,
                 env_kwargs: Mapping[str, Any] | None = None,
                 max_episode_steps: int | None = None, backend: str = DEFAULT_VEC_ENV,
                 monitor_file: str | None = None,
                 wrappers: Sequence[tuple[str, dict[str, Any]]] = ()) -> Any:
    """``n_envs`` envs as one SB3 VecEnv on ``backend`` (:data:`VEC_ENVS`), reset with seeds
    ``seed .. seed + n_envs - 1``, behind a VecMonitor (episode returns and lengths for the
    logger; ``monitor_file`` a CSV of them, with the final ``x_position``)."""
    from functools import partial

    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    _choice("vec_env", backend, VEC_ENVS)
    if not isinstance(n_envs, int) or n_envs < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n_envs!r}")
    kwargs = dict(env_kwargs or {})
    if backend == "batched":
        # bipedenv.vector's native batched env through its SB3 adapter: one process, a thread
        # per core over the GIL-free step loop; sub-env i is the single env seeded seed + i.
        import gymnasium as gym

        from bipedenv.vector import SB3VecEnv

        if wrappers:
            raise ValueError(f"vec_env 'batched' takes no env wrappers (got "
                             f"{[w[0] for w in wrappers]}); use vec_env 'dummy' for them")
        import bipedenv

        _choice("env id", env_id, sorted(bipedenv.ENV_IDS))
        extra = {} if max_episode_steps is None else {"max_episode_steps": max_episode_steps}
        venv = SB3VecEnv(gym.make_vec(env_id, num_envs=n_envs,
                                      vectorization_mode="vector_entry_point", **extra,
                                      **kwargs))
        venv.seed(seed)
        venv.action_space.seed(seed)
        return VecMonitor(venv, filename=monitor_file, info_keywords=("x_position",))
    fns = [partial(_make_one, env_id, max_episode_steps, kwargs, list(wrappers))
           for _ in range(n_envs)]
    venv = DummyVecEnv(fns) if backend == "dummy" else SubprocVecEnv(fns)
    venv.seed(seed)
    venv.action_space.seed(seed)
    return VecMonitor(venv, filename=monitor_file, info_keywords=("x_position",))


# --- checkpoints and callbacks ----------------------------------------------------------------
def latest_checkpoint(out: str | Path) -> tuple[int, Path] | None:
    """The newest ``checkpoints/rl_model_<steps>_steps.zip`` of a run: (steps, path)."""
    found = []
    for path in (Path(out) / "checkpoints").glob("rl_model_*_steps.zip"):
        match = _CHECKPOINT.search(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return max(found) if found else None


def _checkpoint_files(out: Path, steps: int) -> dict[str, Path]:
    folder = out / "checkpoints"
    return {"model": folder / f"rl_model_{steps}_steps.zip",
            "vecnormalize": folder / f"rl_model_vecnormalize_{steps}_steps.pkl",
            "replay_buffer": folder / f"rl_model_replay_buffer_{steps}_steps.pkl"}


def _save_checkpoint(model: Any, out: Path) -> None:
    """A checkpoint at the model's current step count, as CheckpointCallback names them."""
    files = _checkpoint_files(out, int(model.num_timesteps))
    files["model"].parent.mkdir(parents=True, exist_ok=True)
    model.save(files["model"])
    venv = model.get_vec_normalize_env()
    if venv is not None:
        venv.save(str(files["vecnormalize"]))
    if getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(files["replay_buffer"])
    _prune_replay_buffers(out, keep=files["replay_buffer"])


def _prune_replay_buffers(out: Path, keep: Path) -> None:
    # A SAC replay buffer is ~100 MB; only the newest is needed to resume.
    for path in (out / "checkpoints").glob("rl_model_replay_buffer_*_steps.pkl"):
        if path != keep:
            path.unlink()


def _read_rows(path: Path) -> list[dict[str, str]]:
    if not path.is_file():
        return []
    with path.open() as fh:
        return list(csv.DictReader(fh))


_EVAL_COLUMNS = ["timesteps", "success_rate", "distance_mean", "speed_mean", "return_mean",
                 "falls"]


def _callbacks(out: Path, eval_kwargs: dict[str, Any], eval_freq: int, eval_episodes: int,
               checkpoint_freq: int, n_envs: int, total: int, progress: bool,
               timing: dict[str, float], on_checkpoint: Callable[[int], None]) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class Checkpoint(CheckpointCallback):
        def _on_step(self) -> bool:
            result = super()._on_step()
            if self.n_calls % self.save_freq == 0:
                keep = _checkpoint_files(out, int(self.num_timesteps))["replay_buffer"]
                _prune_replay_buffers(out, keep)
                on_checkpoint(int(self.num_timesteps))
            return result

    class MetricsEval(BaseCallback):
        """Every ``eval_freq`` steps (and before training): the evaluation loop on the
        validation seeds, a row of ``evaluations.csv`` (appended: a resumed run continues its
        curve), the best model kept with its statistics."""

        def __init__(self) -> None:
            super().__init__()
            self.path = out / "evaluations.csv"
            rows = _read_rows(self.path)
            self.best = max(((float(r["success_rate"]), float(r["distance_mean"]))
                             for r in rows), default=None)
            self.last = int(rows[-1]["timesteps"]) if rows else None

        def _on_training_start(self) -> None:
            if not self.path.is_file():
                with self.path.open("w", newline="") as fh:
                    csv.writer(fh).writerow(_EVAL_COLUMNS)
            if self.last != self.num_timesteps:
                self._evaluate()

        def _on_step(self) -> bool:
            if self.num_timesteps // eval_freq > (self.last or 0) // eval_freq:
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if self.last != self.num_timesteps:
                self._evaluate()

        def _evaluate(self) -> None:
            start = time.perf_counter()
            self.last = self.num_timesteps
            venv = self.model.get_vec_normalize_env()
            # A copy of the running statistics without the vec env (VecNormalize drops it
            # when pickled), frozen for the evaluation.
            blob = pickle.dumps(venv) if venv is not None else None
            normalizer = pickle.loads(blob) if blob is not None else None
            if normalizer is not None:
                normalizer.training = False
            seeds = range(EVAL_SEED, EVAL_SEED + eval_episodes)
            results = evaluate(NormalizedPolicy(self.model, normalizer), seeds=seeds,
                               **eval_kwargs)
            s = summarize(results)
            with self.path.open("a", newline="") as fh:
                csv.writer(fh).writerow([self.num_timesteps, s.success_rate, s.distance_mean,
                                         s.speed_mean, s.return_mean, json.dumps(s.falls)])
            self.logger.record("eval/success_rate", s.success_rate)
            self.logger.record("eval/distance", s.distance_mean)
            score = (s.success_rate, s.distance_mean)
            if self.best is None or score > self.best:
                self.best = score
                self.model.save(out / "best_model.zip")
                if blob is not None:
                    # an unpickled VecNormalize cannot be pickled again: keep the bytes
                    (out / "best_model_vecnormalize.pkl").write_bytes(blob)
            timing["eval_time_s"] += time.perf_counter() - start

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=min(self.num_timesteps, total),
                            desc="training", unit="step", mininterval=1.0)

        def _on_step(self) -> bool:
            self.bar.update(min(self.num_timesteps, total) - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    callbacks: list[Any] = [
        Checkpoint(save_freq=max(checkpoint_freq // n_envs, 1),
                   save_path=str(out / "checkpoints"), name_prefix="rl_model",
                   save_vecnormalize=True, save_replay_buffer=True),
    ]
    if eval_freq > 0:
        callbacks.append(MetricsEval())
    if progress:
        callbacks.append(Progress())
    return callbacks


# --- runs -------------------------------------------------------------------------------------
def _write_run(out: Path, run: Mapping[str, Any]) -> None:
    tmp = out / f"{RUN_FILE}.tmp"
    tmp.write_text(json.dumps(run, indent=2, default=str))
    tmp.replace(out / RUN_FILE)  # never a half-written run.json for resume or a sweep


def read_run(out: str | Path) -> dict[str, Any]:
    path = Path(out) / RUN_FILE
    if not path.is_file():
        raise ValueError(f"no {RUN_FILE} in {out}: not a bipedenv train run folder")
    return dict(json.loads(path.read_text()))


def train(
    algo: str = "ppo",
    env_id: str = DEFAULT_ENV_ID,
    mode: str | None = None,
    timesteps: int | None = None,
    seed: int = 0,
    out: str | Path = "runs/ppo",
    n_envs: int | None = None,
    hyperparams: str | Path | None = None,
    overrides: Sequence[str] = (),
    eval_freq: int = EVAL_FREQ,
    eval_episodes: int = EVAL_EPISODES,
    eval_max_steps: int | None = EVAL_MAX_STEPS,
    checkpoint_freq: int = CHECKPOINT_FREQ,
    progress: bool = True,
    vec_env: str = DEFAULT_VEC_ENV,
    torch_threads: int | None = 1,
) -> dict[str, Any]:
    """Train ``algo`` on ``env_id`` from step 0 and write the files listed in the module
    docstring; returns the run record (also ``out/run.json``). ``eval_freq=0``: no
    evaluations (and no best model)."""
    _choice("algo", algo, ALGOS)
    _choice("vec_env", vec_env, VEC_ENVS)
    params = apply_overrides(load_hyperparams(algo, env_id, hyperparams), overrides)
    params = canonical(params)
    env_kwargs = _env_kwargs(params, mode)
    params["env_kwargs"] = env_kwargs
    total = int(timesteps if timesteps is not None else params.get("n_timesteps", 0))
    n = n_envs if n_envs is not None else params.get("n_envs", 1)
    if total < 1:
        raise ValueError(f"timesteps must be >= 1, got {total!r}")
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n_envs must be an int >= 1, got {n!r}")
    if eval_freq < 0 or eval_episodes < 1 or checkpoint_freq < 1:
        raise ValueError("eval_freq must be >= 0, eval_episodes and checkpoint_freq >= 1")
    if seed < 0 or seed + n > EVAL_SEED:
        raise ValueError(f"seed must be in [0, {EVAL_SEED - n}] (validation episodes start at "
                         f"{EVAL_SEED}), got {seed!r}")
    params["n_timesteps"], params["n_envs"] = total, n
    max_steps, _ = episode_steps(params)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    run: dict[str, Any] = {
        "algo": algo, "env_id": env_id, "env_kwargs": env_kwargs,
        "max_episode_steps": max_steps, "seed": seed, "n_envs": n, "hyperparams": params,
        "target_timesteps": total, "eval_freq": eval_freq, "eval_episodes": eval_episodes,
        "eval_max_steps": eval_max_steps, "eval_seed": EVAL_SEED,
        "checkpoint_freq": checkpoint_freq, "vec_env": vec_env, "torch_threads": torch_threads,
        "status": "running", "timesteps": 0, "wall_time_s": 0.0, "eval_time_s": 0.0,
        "segments": [],
    }
    # A fresh run starts a fresh curve, and an older run's checkpoints must not be resumed.
    for stale in ("evaluations.csv", "best_model.zip", "best_model_vecnormalize.pkl"):
        (out / stale).unlink(missing_ok=True)
    for stale_path in (out / "checkpoints").glob("rl_model_*_steps.*"):
        stale_path.unlink()
    return _run(run, out, progress, checkpoint=None)


def resume(out: str | Path, timesteps: int | None = None, progress: bool = True,
           torch_threads: int | None = None) -> dict[str, Any]:
    """Continue the run in ``out`` from its newest checkpoint to ``timesteps`` (default: its
    budget): model and step count, VecNormalize statistics, SAC's replay buffer; the learning
    curve is appended to. A run with no checkpoint yet starts again from step 0."""
    out = Path(out)
    run = read_run(out)
    if timesteps is not None:
        if timesteps < 1:
            raise ValueError(f"timesteps must be >= 1, got {timesteps!r}")
        run["target_timesteps"] = int(timesteps)
        run["hyperparams"]["n_timesteps"] = int(timesteps)
    if torch_threads is not None:
        run["torch_threads"] = torch_threads
    found = latest_checkpoint(out)
    if found is None:
        run.update(status="running", timesteps=0, wall_time_s=0.0, eval_time_s=0.0, segments=[])
        (out / "evaluations.csv").unlink(missing_ok=True)
    return _run(run, out, progress, checkpoint=None if found is None else found[1])


def train_or_resume(out: str | Path, progress: bool = True, **train_kwargs: Any
                    ) -> dict[str, Any]:
    """What a sweep does per run: nothing when ``out`` holds a finished run of at least the
    budget, :func:`resume` when it holds an unfinished one, else :func:`train`."""
    out = Path(out)
    if (out / RUN_FILE).is_file():
        run = read_run(out)
        target = train_kwargs.get("timesteps") or run["target_timesteps"]
        if run.get("status") == "finished" and run.get("timesteps", 0) >= target:
            return run
        return resume(out, timesteps=target, progress=progress,
                      torch_threads=train_kwargs.get("torch_threads"))
    return train(out=out, progress=progress, **train_kwargs)


def _run(run: dict[str, Any], out: Path, progress: bool, checkpoint: Path | None
         ) -> dict[str, Any]:
    from stable_baselines3.common.vec_env import VecNormalize

    configure_threads(run["torch_threads"])
    algo, params, n = run["algo"], run["hyperparams"], run["n_envs"]
    total = int(run["target_timesteps"])
    max_steps, wrappers = episode_steps(params)
    segment = len(run["segments"])
    # new reset seeds for every resumed segment, still below the validation seeds
    train_seed = run["seed"] + n * segment
    if train_seed + n > EVAL_SEED:
        raise ValueError(f"too many resumes for seed {run['seed']}: training seeds would reach "
                         f"the validation seeds ({EVAL_SEED})")
    start_steps = 0
    if checkpoint is not None:
        match = _CHECKPOINT.search(checkpoint.name)
        start_steps = int(match.group(1)) if match else 0
    # A process killed mid-segment (a session's end, SIGKILL) never reached _finish: its
    # segment up to the checkpoint resumed from is in run.json, written at each checkpoint;
    # the steps after that checkpoint are trained again, so their time is not counted.
    killed = run.pop("open_segment", None)
    if killed is not None and checkpoint is not None and killed["to"] == start_steps:
        run["segments"].append({**killed, "interrupted": True})
    (out / "monitor").mkdir(exist_ok=True)
    venv = make_vec_env(run["env_id"], n, train_seed, run["env_kwargs"], max_steps,
                        run["vec_env"], str(out / "monitor" / f"train_from_{start_steps}"),
                        wrappers)
    tb = str(out / "tb") if importlib.util.find_spec("tensorboard") else None
    try:
        normalize = params.get("normalize", False)
        if checkpoint is None:
            if normalize:
                kwargs = dict(normalize) if isinstance(normalize, Mapping) else {}
                # as RL Zoo does: the reward is normalised with the algorithm's discount
                if "gamma" in params:
                    kwargs.setdefault("gamma", params["gamma"])
                venv = VecNormalize(venv, **kwargs)
            model = build_model(algo, venv, params, run["seed"], tensorboard_log=tb)
        else:
            files = _checkpoint_files(out, start_steps)
            if files["vecnormalize"].is_file():
                venv = VecNormalize.load(str(files["vecnormalize"]), venv)
                venv.training = True
            elif normalize:
                raise ValueError(f"checkpoint {checkpoint} has no VecNormalize statistics")
            model = _algo_class(algo).load(checkpoint, env=venv, device="cpu",
                                           tensorboard_log=tb)
            model.set_random_seed(train_seed)
            if files["replay_buffer"].is_file() and hasattr(model, "load_replay_buffer"):
                model.load_replay_buffer(files["replay_buffer"])
        eval_kwargs = {"env_id": run["env_id"], "env_kwargs": run["env_kwargs"],
                       "max_episode_steps": run["eval_max_steps"]}
        timing = {"eval_time_s": 0.0}

        def on_checkpoint(steps: int) -> None:
            run["open_segment"] = {"from": done, "to": steps,
                                   "wall_time_s": time.perf_counter() - start,
                                   "eval_time_s": timing["eval_time_s"]}
            _write_run(out, run)

        callbacks = [*callbacks_of(params),
                     *_callbacks(out, eval_kwargs, run["eval_freq"], run["eval_episodes"],
                                 run["checkpoint_freq"], n, total, progress, timing,
                                 on_checkpoint)]
        done = int(model.num_timesteps)
        run["status"] = "running"
        _write_run(out, run)
        start = time.perf_counter()
        status = "failed"
        try:
            if total > done:
                model.learn(total_timesteps=total - done, callback=callbacks,
                            reset_num_timesteps=checkpoint is None)
            status = "finished"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        finally:
            wall = time.perf_counter() - start
            # finished or stopped by the user: --resume starts from here (a failed run resumes
            # from its last periodic checkpoint, not from a state that may have raised)
            if status != "failed" and (model.num_timesteps > done or checkpoint is None):
                _save_checkpoint(model, out)
            if status == "finished":
                model.save(out / "model.zip")
                if isinstance(venv, VecNormalize):
                    venv.save(str(out / "vecnormalize.pkl"))
            _finish(run, out, model, status, done, wall, timing["eval_time_s"], tb)
    finally:
        venv.close()
    return run


def _finish(run: dict[str, Any], out: Path, model: Any, status: str, start_steps: int,
            wall: float, eval_time: float, tb: str | None) -> None:
    import stable_baselines3

    steps = int(model.num_timesteps)
    run.pop("open_segment", None)
    run["segments"].append({"from": start_steps, "to": steps, "wall_time_s": wall,
                            "eval_time_s": eval_time})
    run["wall_time_s"] = sum(s["wall_time_s"] for s in run["segments"])
    run["eval_time_s"] = sum(s["eval_time_s"] for s in run["segments"])
    trained = sum(s["to"] - s["from"] for s in run["segments"])
    train_wall = run["wall_time_s"] - run["eval_time_s"]
    run.update(
        status=status, timesteps=steps,
        # env steps per second of the training loop, evaluations excluded
        steps_per_s=trained / train_wall if train_wall > 0 else None,
        stable_baselines3=stable_baselines3.__version__,
        model=str(out / "model.zip"), tensorboard=tb,
    )
    _write_run(out, run)


def learning_curve(out: str | Path) -> dict[str, np.ndarray]:
    """The columns of a run's ``evaluations.csv`` as arrays (falls left out)."""
    path = Path(out) / "evaluations.csv"
    if not path.is_file():
        raise ValueError(f"no evaluations.csv in {out}")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    keys = ("timesteps", "success_rate", "distance_mean", "speed_mean", "return_mean")
    return {k: np.array([float(r[k]) for r in rows]) for k in keys}


def plot_learning_curves(groups: Mapping[str, Sequence[str | Path]], path: str | Path,
                         reference: float | None = None) -> Path:
    """Success rate and distance against training steps, mean and min-max band over the runs
    of each group (label -> run folders); ``reference``: the reference's success, a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not groups:
        raise ValueError("no runs to plot")
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    for label, runs in groups.items():
        curves = [learning_curve(r) for r in runs]
        n = min(len(c["timesteps"]) for c in curves)
        steps = curves[0]["timesteps"][:n]
        for ax, key in ((ax1, "success_rate"), (ax2, "distance_mean")):
            values = np.array([c[key][:n] for c in curves])
            line, = ax.plot(steps, values.mean(axis=0), label=f"{label} ({len(runs)} seeds)")
            ax.fill_between(steps, values.min(axis=0), values.max(axis=0), alpha=0.2,
                            color=line.get_color())
    if reference is not None:
        ax1.axhline(reference, color="k", ls="--", lw=1, label="reference controller")
    ax1.set_ylabel("evaluation success rate")
    ax1.set_ylim(-0.05, 1.05)
    ax2.set_ylabel("evaluation distance (m)")
    for ax in (ax1, ax2):
        ax.set_xlabel("training steps")
    ax1.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

"""Residual (and from-scratch torque) RL with Stable-Baselines3 on the bipedenv envs.

Hyperparameters come from ``bipedenv/hyperparams/{algo}.yml`` (the RL Zoo layout, keyed by env
id; see the comments in ppo.yml) or a ``--hyperparams`` file, overridden by ``overrides``
(dotted keys, ``env_kwargs.residual_scale=0.3``). :func:`train` writes into ``out``:

- ``model.zip`` and ``vecnormalize.pkl`` (the final model and its normalisation statistics);
- ``best_model.zip`` and ``best_model_vecnormalize.pkl`` (best evaluation so far);
- ``checkpoints/rl_model_<steps>_steps.zip`` with ``rl_model_vecnormalize_<steps>_steps.pkl``;
- ``evaluations.csv``: the learning curve, one row per evaluation (timesteps, success rate,
  distance, speed, return) on evaluation seeds disjoint from the training envs' seeds;
- ``monitor/``: SB3 Monitor files of the training episodes; ``tb/`` TensorBoard logs when
  tensorboard is installed;
- ``run.json``: algorithm, env id and kwargs, merged hyperparameters, seed, wall time, so that
  ``bipedenv eval --policy out/model.zip`` rebuilds the same env.

In residual mode the actor's output layer starts at zero (:func:`zero_residual_output`): a new
policy's deterministic action is exactly 0, i.e. exactly the reference controller.
"""

from __future__ import annotations

import copy
import csv
import importlib.util
import json
import pickle
import time
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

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
    "MODES",
    "EVAL_SEED",
    "apply_overrides",
    "build_model",
    "load_hyperparams",
    "train",
    "zero_residual_output",
]

ALGOS: tuple[str, ...] = ("ppo", "sac")
MODES: tuple[str, ...] = ("residual", "torque")
# Evaluation episodes reset with seeds from here on; training envs use seed .. seed + n_envs - 1
# (and their generators afterwards), so evaluation terrains are never training terrains.
EVAL_SEED = 1_000_000
# Keys of a hyperparameter entry that are not keyword arguments of the algorithm.
_META_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "max_episode_steps")
_ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu")


def _choice(name: str, value: str, choices: Sequence[str]) -> str:
    if value not in choices:
        raise ValueError(f"unknown {name} {value!r}; valid choices: {list(choices)}")
    return value


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """The hyperparameter entry of ``env_id`` (a deep copy) from the packaged ``{algo}.yml`` or
    from ``path``."""
    _choice("algo", algo, ALGOS)
    if path is None:
        text = resources.files("bipedenv").joinpath("hyperparams", f"{algo}.yml").read_text()
    else:
        text = Path(path).read_text()
    table = yaml.safe_load(text) or {}
    if env_id not in table:
        keys = sorted(k for k in table if k != "default")
        raise ValueError(f"no {algo} hyperparameters for env id {env_id!r}; valid choices: {keys}")
    return copy.deepcopy(dict(table[env_id]))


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


def _schedule(value: Any) -> Any:
    """The Zoo's ``lin_<x>``: linear decay from x to 0 over training."""
    if isinstance(value, str) and value.startswith("lin_"):
        start = float(value[4:])
        return lambda progress: progress * start
    return value


def _policy_kwargs(raw: Mapping[str, Any] | None) -> dict[str, Any]:
    import torch.nn as nn

    kwargs = dict(raw or {})
    if not isinstance(raw, Mapping | None):
        raise ValueError(f"policy_kwargs must be a mapping, got {raw!r}")
    name = kwargs.get("activation_fn")
    if isinstance(name, str):
        _choice("activation_fn", name, _ACTIVATIONS)
        kwargs["activation_fn"] = {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU,
                                   "leaky_relu": nn.LeakyReLU}[name]
    return kwargs


def zero_residual_output(model: Any) -> None:
    """Zero the actor's output layer (weights and bias): the deterministic action becomes 0.

    PPO: the Gaussian mean ``action_net`` (the mode of the distribution is the mean, so
    ``log_std`` does not enter the deterministic action). SAC: the mean layer ``actor.mu``,
    squashed by tanh(0) = 0.
    """
    import torch

    policy = model.policy
    layer = getattr(policy, "action_net", None)
    if layer is None and hasattr(policy, "actor"):
        layer = policy.actor.mu
    if not isinstance(layer, torch.nn.Linear):
        raise ValueError(f"no linear actor output layer to zero in {type(policy).__name__}")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def _algo_class(algo: str) -> Any:
    from stable_baselines3 import PPO, SAC

    return {"ppo": PPO, "sac": SAC}[_choice("algo", algo, ALGOS)]


def _env_kwargs(params: Mapping[str, Any], mode: str | None) -> dict[str, Any]:
    kwargs = dict(params.get("env_kwargs") or {})
    if mode is not None:
        kwargs["action_mode"] = _choice("mode", mode, MODES)
    kwargs.setdefault("action_mode", "residual")
    return kwargs


def build_model(algo: str, env: Any, params: Mapping[str, Any], seed: int,
                tensorboard_log: str | None = None) -> Any:
    """An SB3 model of ``algo`` on ``env`` from a hyperparameter entry; residual mode (read from
    the entry's env_kwargs) zeroes the actor output."""
    kwargs = {k: v for k, v in params.items() if k not in _META_KEYS}
    kwargs["policy_kwargs"] = _policy_kwargs(kwargs.get("policy_kwargs"))
    for key in ("learning_rate", "clip_range"):
        if key in kwargs:
            kwargs[key] = _schedule(kwargs[key])
    cls = _algo_class(algo)
    try:
        model = cls(params.get("policy", "MlpPolicy"), env, seed=seed, device="cpu",
                    tensorboard_log=tensorboard_log, verbose=0, **kwargs)
    except TypeError as err:
        raise ValueError(f"bad {algo} hyperparameter: {err}") from err
    if _env_kwargs(params, None)["action_mode"] == "residual":
        zero_residual_output(model)
    return model


def _make_vec_env(env_id: str, n_envs: int, seed: int, env_kwargs: dict[str, Any],
                  max_episode_steps: int | None, monitor_dir: str | None) -> Any:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs!r}")
    return make_vec_env(
        make_env, n_envs=n_envs, seed=seed, monitor_dir=monitor_dir,
        env_kwargs={"env_id": env_id, "max_episode_steps": max_episode_steps, **env_kwargs},
        vec_env_cls=SubprocVecEnv if n_envs > 1 else DummyVecEnv,
        monitor_kwargs={"info_keywords": ("x_position",)},
    )


def _callbacks(out: Path, eval_kwargs: dict[str, Any], eval_freq: int, eval_episodes: int,
               checkpoint_freq: int, n_envs: int, total: int, progress: bool) -> list[Any]:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    class MetricsEval(BaseCallback):
        """Every ``eval_freq`` steps (and before training): the evaluation loop on held-out
        seeds, a row of ``evaluations.csv``, the best model kept with its statistics."""

        def __init__(self) -> None:
            super().__init__()
            self.path = out / "evaluations.csv"
            self.best: tuple[float, float] | None = None
            self.last = -1

        def _on_training_start(self) -> None:
            with self.path.open("w", newline="") as fh:
                csv.writer(fh).writerow(["timesteps", "success_rate", "distance_mean",
                                         "speed_mean", "return_mean", "falls"])
            self._evaluate()

        def _on_step(self) -> bool:
            if self.num_timesteps // eval_freq > self.last // eval_freq:
                self._evaluate()
            return True

        def _on_training_end(self) -> None:
            if self.last != self.num_timesteps:
                self._evaluate()

        def _evaluate(self) -> None:
            self.last = self.num_timesteps
            venv = self.model.get_env()
            # A copy of the running statistics without the vec env (VecNormalize drops it
            # when pickled), frozen for the evaluation.
            blob = pickle.dumps(venv) if hasattr(venv, "obs_rms") else None
            normalizer = pickle.loads(blob) if blob is not None else None
            if normalizer is not None:
                normalizer.training = False
            results = evaluate(NormalizedPolicy(self.model, normalizer),
                               seeds=range(EVAL_SEED, EVAL_SEED + eval_episodes), **eval_kwargs)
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

    class Progress(BaseCallback):
        def _on_training_start(self) -> None:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc="training", unit="step", mininterval=1.0)

        def _on_step(self) -> bool:
            self.bar.update(min(self.num_timesteps, total) - self.bar.n)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    callbacks: list[Any] = [
        CheckpointCallback(save_freq=max(checkpoint_freq // n_envs, 1),
                           save_path=str(out / "checkpoints"), name_prefix="rl_model",
                           save_vecnormalize=True),
        MetricsEval(),
    ]
    if progress:
        callbacks.append(Progress())
    return callbacks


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
    eval_freq: int = 10_000,
    eval_episodes: int = 5,
    eval_max_steps: int | None = 1000,
    checkpoint_freq: int = 50_000,
    progress: bool = True,
) -> dict[str, Any]:
    """Train ``algo`` on ``env_id`` and write the files listed in the module docstring; returns
    the run record (also written to ``out/run.json``)."""
    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    _choice("algo", algo, ALGOS)
    params = apply_overrides(load_hyperparams(algo, env_id, hyperparams), overrides)
    env_kwargs = _env_kwargs(params, mode)
    params["env_kwargs"] = env_kwargs
    total = int(timesteps if timesteps is not None else params.get("n_timesteps", 0))
    n = int(n_envs if n_envs is not None else params.get("n_envs", 1))
    if total < 1:
        raise ValueError(f"timesteps must be >= 1, got {total!r}")
    if eval_freq < 1 or eval_episodes < 1 or checkpoint_freq < 1:
        raise ValueError("eval_freq, eval_episodes and checkpoint_freq must be >= 1")
    params["n_timesteps"], params["n_envs"] = total, n
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # The machine is shared: one torch thread per process is plenty for 64-unit MLPs.
    torch.set_num_threads(1)
    max_steps = params.get("max_episode_steps")
    venv = _make_vec_env(env_id, n, seed, env_kwargs, max_steps, str(out / "monitor"))
    normalize = params.get("normalize", False)
    if normalize:
        venv = VecNormalize(venv, **(normalize if isinstance(normalize, dict) else {}))
    tb = str(out / "tb") if importlib.util.find_spec("tensorboard") else None
    model = build_model(algo, venv, params, seed, tensorboard_log=tb)
    eval_kwargs = {"env_id": env_id, "env_kwargs": env_kwargs,
                   "max_episode_steps": eval_max_steps}
    callbacks = _callbacks(out, eval_kwargs, eval_freq, eval_episodes, checkpoint_freq, n, total,
                           progress)
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=total, callback=callbacks)
        model.save(out / "model.zip")
        if isinstance(venv, VecNormalize):
            venv.save(str(out / "vecnormalize.pkl"))
    finally:
        venv.close()
    wall = time.perf_counter() - start
    import stable_baselines3

    run = {
        "algo": algo,
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "max_episode_steps": max_steps,
        "seed": seed,
        "timesteps": int(model.num_timesteps),
        "n_envs": n,
        "hyperparams": params,
        "wall_time_s": wall,
        "stable_baselines3": stable_baselines3.__version__,
        "model": str(out / "model.zip"),
        "tensorboard": tb,
    }
    (out / RUN_FILE).write_text(json.dumps(run, indent=2, default=str))
    return run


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

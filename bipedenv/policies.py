"""Policies with Stable-Baselines3's ``predict`` signature, so one evaluation loop serves the
analytical reference controller and any trained SB3 model; the pretrained-model registry
(``bipedenv/pretrained/registry.yml``) and :func:`load_pretrained`."""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bipedenv.envs.base import BipedEnv
from bipedenv.envs.reference import REFERENCE_MODES

__all__ = ["PretrainedModel", "PretrainedPolicy", "ReferencePolicy", "load_pretrained",
           "pretrained_model", "pretrained_models"]


class ReferencePolicy:
    """The reference controller as a policy of a :class:`~bipedenv.envs.base.BipedEnv`.

    It holds the env (to read the MuJoCo state the controller runs on, at every physics step
    inside the env). In residual mode its action is zero, which reproduces the reference
    exactly. In torque mode its action is the reference torques divided by the torque limits,
    as the controller computed them at the latest physics step, held for ``frame_skip`` steps:
    exact up to that zero-order hold (so ``frame_skip=1`` follows the controller closely).
    """

    def __init__(self, env: gym.Env) -> None:
        unwrapped = env.unwrapped
        if not isinstance(unwrapped, BipedEnv):
            raise ValueError(f"ReferencePolicy needs a bipedenv env, got {type(unwrapped)!r}")
        if not unwrapped.reference_in_loop:
            raise ValueError("ReferencePolicy needs the reference controller in the env's loop; "
                             "make the env with reference_in_loop=True (the default in residual "
                             "mode only)")
        self.env: BipedEnv = unwrapped

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3's signature; a batched observation (leading dim 1) gets a batched action."""
        obs = np.asarray(observation)
        single = self.env.observation_space.shape
        batched = obs.ndim == len(single) + 1
        if obs.shape[batched:] != single or (batched and obs.shape[0] != 1):
            raise ValueError(
                f"observation has shape {obs.shape}, expected {single} or (1, *{single}): "
                "the reference policy drives its one env"
            )
        if self.env.action_mode in REFERENCE_MODES:  # a zero residual / command: the reference
            action = np.zeros(self.env.action_space.shape, dtype=np.float32)
        else:
            action = np.clip(self.env.normalized_reference(), -1.0, 1.0).astype(np.float32)
        return (action[None] if batched else action), state


# --- pretrained models ------------------------------------------------------------------------
# An alternative registry file (tests, a user's own models); its paths are relative to it.
REGISTRY_ENV = "BIPEDENV_PRETRAINED"
_ENTRY_KEYS = ("env_id", "env_kwargs", "algo", "mode", "path")


@dataclass(frozen=True)
class PretrainedModel:
    """One registry entry; ``model`` is the resolved path of its model.zip."""

    name: str
    env_id: str
    env_kwargs: dict[str, Any]
    algo: str
    mode: str
    model: Path
    description: str = ""

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "env_id": self.env_id, "env_kwargs": self.env_kwargs,
                "algo": self.algo, "mode": self.mode, "model": str(self.model),
                "description": self.description}


def _registry_text(registry: str | Path | None) -> tuple[str, Path]:
    path = registry or os.environ.get(REGISTRY_ENV)
    if path:
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"no pretrained registry file at {path}")
        return path.read_text(), path.parent
    ref = resources.files("bipedenv").joinpath("pretrained", "registry.yml")
    return ref.read_text(), Path(str(ref)).parent


def pretrained_models(registry: str | Path | None = None) -> dict[str, PretrainedModel]:
    """The registry (the packaged ``pretrained/registry.yml``, or ``registry`` / the file in
    ``$BIPEDENV_PRETRAINED``) by name."""
    import yaml

    text, root = _registry_text(registry)
    table = (yaml.safe_load(text) or {}).get("models") or {}
    if not isinstance(table, dict):
        raise ValueError("the pretrained registry's 'models' must be a mapping by name")
    out = {}
    for name, entry in table.items():
        missing = [k for k in _ENTRY_KEYS if k not in (entry or {})]
        if missing:
            raise ValueError(f"pretrained model {name!r} lacks {missing} in its registry")
        out[str(name)] = PretrainedModel(
            name=str(name), env_id=str(entry["env_id"]),
            env_kwargs=dict(entry["env_kwargs"] or {}), algo=str(entry["algo"]),
            mode=str(entry["mode"]), model=root / str(entry["path"]) / "model.zip",
            description=str(entry.get("description", "")))
    return out


def pretrained_model(name: str, registry: str | Path | None = None) -> PretrainedModel:
    models = pretrained_models(registry)
    if name not in models:
        raise ValueError(f"unknown pretrained model {name!r}; valid choices: {sorted(models)}")
    if not models[name].model.is_file():
        raise ValueError(f"pretrained model {name!r}: no file at {models[name].model}")
    return models[name]


class PretrainedPolicy:
    """A registry model behind its observation normalisation, with SB3's ``predict``;
    ``info`` is its registry entry and :meth:`make_env` builds the env it was trained on."""

    def __init__(self, info: PretrainedModel, policy: Any) -> None:
        self.info = info
        self._policy = policy

    def predict(self, observation: np.ndarray, state: Any = None,
                episode_start: np.ndarray | None = None,
                deterministic: bool = True) -> tuple[np.ndarray, Any]:
        return self._policy.predict(observation, state=state, episode_start=episode_start,
                                    deterministic=deterministic)

    def make_env(self, max_episode_steps: int | None = None, **env_kwargs: Any) -> gym.Env:
        """Its env (``env_kwargs`` over the trained ones)."""
        from bipedenv.evaluation import make_env

        return make_env(self.info.env_id, max_episode_steps=max_episode_steps,
                        **{**self.info.env_kwargs, **env_kwargs})


def load_pretrained(name: str, registry: str | Path | None = None) -> PretrainedPolicy:
    """A pretrained model by name, e.g. ``policy = load_pretrained(NAME); env =
    policy.make_env(); action, _ = policy.predict(obs)``."""
    from bipedenv.evaluation import load_policy

    info = pretrained_model(name, registry)
    # its env, once: the model must fit the env's spaces
    env = PretrainedPolicy(info, None).make_env()
    try:
        return PretrainedPolicy(info, load_policy(str(info.model), env))
    finally:
        env.close()

"""Stable-Baselines3 callbacks of the residual-RL recipe, named by import path in the packaged
``hyperparams/{ppo,sac}.yml`` (``callback:`` entries), so RL Zoo and ``bipedenv train`` run the
same recipe from the same file.

- :class:`ZeroResidualInit`: the actor's output layer starts at zero, so a new residual policy's
  deterministic action is 0, i.e. exactly the reference controller (Silver et al. 2018).
- :class:`CriticWarmup`: the actor (policy network and its log-std) is frozen for the first
  ``warmup_steps`` env steps while the critic learns the reference's values; otherwise the first
  policy updates follow an untrained critic's advantages away from the controller.
- :class:`ResidualScaleRamp`: the env's residual scale grows from ``start`` x its configured
  value to the full value over ``steps`` env steps (gradual authority for the residual).
"""

from __future__ import annotations

from typing import Any

import torch
from stable_baselines3.common.callbacks import BaseCallback

from bipedenv.envs.reference import REFERENCE_MODES

__all__ = ["CriticWarmup", "ResidualScaleRamp", "ZeroResidualInit", "actor_parameters",
           "zero_residual_output"]

# Action modes whose zero action is the reference controller: the env's modes with the
# reference in the loop (residual, command; bipedenv.envs.reference.REFERENCE_MODES).
ZERO_IS_REFERENCE = REFERENCE_MODES


def zero_residual_output(model: Any) -> None:
    """Zero the actor's output layer (weights and bias): the deterministic action becomes 0.

    PPO: the Gaussian mean ``action_net`` (the mode of the distribution is the mean, so
    ``log_std`` does not enter the deterministic action). SAC: the mean layer ``actor.mu``,
    squashed by tanh(0) = 0 (with gSDE its first, linear, part).
    """
    policy = model.policy
    layer = getattr(policy, "action_net", None)
    if layer is None and hasattr(policy, "actor"):
        layer = policy.actor.mu
        if isinstance(layer, torch.nn.Sequential):
            # gSDE: Linear then Hardtanh(-clip_mean, clip_mean), which keeps 0 at 0
            layer = layer[0]
    if not isinstance(layer, torch.nn.Linear):
        raise ValueError(f"no linear actor output layer to zero in {type(policy).__name__}")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def actor_parameters(model: Any) -> list[torch.nn.Parameter]:
    """The parameters that produce actions, not values: SAC's whole ``actor`` (its features,
    latent net, mean and log-std layers); PPO's policy latent net, ``action_net`` and
    ``log_std`` (and its own features extractor when it does not share it with the critic)."""
    policy = model.policy
    if hasattr(policy, "actor") and isinstance(policy.actor, torch.nn.Module):
        return list(policy.actor.parameters())
    if not hasattr(policy, "action_net"):
        raise ValueError(f"cannot tell the actor's parameters of {type(policy).__name__}")
    params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
    if isinstance(getattr(policy, "log_std", None), torch.nn.Parameter):
        params.append(policy.log_std)
    if not getattr(policy, "share_features_extractor", True):
        params.extend(policy.pi_features_extractor.parameters())
    return params


def _action_mode(callback: BaseCallback) -> str | None:
    try:
        return str(callback.training_env.get_attr("action_mode", indices=[0])[0])
    except (AttributeError, NotImplementedError):
        return None


class ZeroResidualInit(BaseCallback):
    """Zero the actor's output layer when training starts from step 0 in an action mode whose
    zero action is the reference (a resumed run keeps its weights)."""

    def _on_training_start(self) -> None:
        if self.model.num_timesteps == 0 and _action_mode(self) in ZERO_IS_REFERENCE:
            zero_residual_output(self.model)

    def _on_step(self) -> bool:
        return True


class CriticWarmup(BaseCallback):
    """Freeze the actor (``requires_grad=False`` on :func:`actor_parameters`, so the optimiser
    leaves them bit-unchanged) until ``warmup_steps`` env steps have been collected; the critic
    (value net or Q-nets) trains from the first update. The check runs at the end of every
    rollout, i.e. before the update that uses it; a resumed run past the warm-up is not frozen.
    """

    def __init__(self, warmup_steps: int = 20_480, verbose: int = 0) -> None:
        super().__init__(verbose)
        if int(warmup_steps) < 0:
            raise ValueError(f"warmup_steps must be >= 0, got {warmup_steps!r}")
        self.warmup_steps = int(warmup_steps)
        self.frozen = False

    def _set_frozen(self, frozen: bool) -> None:
        for param in actor_parameters(self.model):
            param.requires_grad_(not frozen)
        self.frozen = frozen
        self.logger.record("train/actor_frozen", int(frozen))

    def _on_training_start(self) -> None:
        if self.model.num_timesteps < self.warmup_steps:
            self._set_frozen(True)

    def _on_rollout_end(self) -> None:
        if self.frozen and self.model.num_timesteps >= self.warmup_steps:
            self._set_frozen(False)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        # a frozen actor must not leak into a later learn() call on the same model
        if self.frozen:
            self._set_frozen(False)


class ResidualScaleRamp(BaseCallback):
    """Residual scale = full x (start + (1 - start) x min(1, steps done / ``steps``)), set on
    every training env at the start of each rollout through ``BipedEnv.set_residual_scale``;
    ``full`` is the envs' configured scale read when training starts. Evaluation envs keep the
    full scale: the policy is judged as it will be deployed."""

    def __init__(self, start: float = 0.25, steps: int = 200_000, verbose: int = 0) -> None:
        super().__init__(verbose)
        if not 0.0 < float(start) <= 1.0:
            raise ValueError(f"start must be in (0, 1], got {start!r}")
        if int(steps) < 1:
            raise ValueError(f"steps must be >= 1, got {steps!r}")
        self.start, self.steps = float(start), int(steps)
        self.full: float | None = None

    def scale(self, timesteps: int) -> float:
        assert self.full is not None
        return self.full * (self.start + (1.0 - self.start) * min(1.0, timesteps / self.steps))

    def _on_training_start(self) -> None:
        self.full = float(self.training_env.get_attr("residual_scale", indices=[0])[0])
        self._on_rollout_start()

    def _on_rollout_start(self) -> None:
        value = self.scale(self.model.num_timesteps)
        self.training_env.env_method("set_residual_scale", value)
        self.logger.record("train/residual_scale", value)

    def _on_step(self) -> bool:
        return True

"""Policies with Stable-Baselines3's ``predict`` signature, so one evaluation loop serves the
analytical reference controller and any trained SB3 model."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from bipedenv.envs.base import BipedEnv

__all__ = ["ReferencePolicy"]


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
        if self.env.action_mode == "residual":
            action = np.zeros(self.env.action_space.shape, dtype=np.float32)
        else:
            action = np.clip(self.env.normalized_reference(), -1.0, 1.0).astype(np.float32)
        return (action[None] if batched else action), state

"""Stable-Baselines3 trains on the envs (a smoke run of the shapes and dtypes PPO needs)."""

from __future__ import annotations

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env

import bipedenv  # noqa: F401  (registers the ids)


def test_ppo_learns_1000_steps_in_residual_mode() -> None:
    torch.set_num_threads(1)  # the test machines are small and shared
    env = make_vec_env("BTSLIPWalker-v0", n_envs=1, seed=0,
                       env_kwargs={"action_mode": "residual"})
    model = PPO("MlpPolicy", env, n_steps=250, batch_size=50, n_epochs=2, seed=0,
                device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(1000)
    assert model.num_timesteps >= 1000
    after = list(model.policy.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))
    obs = env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (1, 6) and np.all(np.isfinite(action))
    env.close()

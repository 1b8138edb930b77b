"""Training: hyperparameter files, overrides, a new residual policy is exactly the reference,
a short run writes its files and loads back for evaluation."""

from __future__ import annotations

import json

import numpy as np
import pytest

import bipedenv
from bipedenv.evaluation import NormalizedPolicy, evaluate, make_env
from bipedenv.training import (
    ALGOS,
    apply_overrides,
    build_model,
    learning_curve,
    load_hyperparams,
    train,
)

FLAT = "BTSLIPWalker7Link-v0"


@pytest.mark.parametrize("algo", ALGOS)
def test_packaged_hyperparams_cover_every_env_id(algo: str) -> None:
    for env_id in bipedenv.ENV_IDS:
        params = load_hyperparams(algo, env_id)
        assert params["policy"] == "MlpPolicy" and params["n_timesteps"] >= 1
        env_kwargs = params["env_kwargs"]
        # the residual knobs the issue asks to keep in the yml
        assert {"residual_scale", "residual_cost_weight"} <= set(env_kwargs)
        assert "normalize" in params


def test_hyperparams_bad_input() -> None:
    with pytest.raises(ValueError, match="valid choices"):
        load_hyperparams("ddpg", FLAT)
    with pytest.raises(ValueError, match="valid choices: .*BTSLIPWalker7Link-v0"):
        load_hyperparams("ppo", "Hopper-v5")
    with pytest.raises(ValueError, match="key=value"):
        apply_overrides({}, ["n_steps"])


def test_overrides_nest_and_parse_yaml() -> None:
    params = apply_overrides({"env_kwargs": {"residual_scale": 0.2}, "n_steps": 8},
                             ["env_kwargs.residual_scale=0.3", "n_steps=16",
                              "policy_kwargs.net_arch=[32, 32]"])
    assert params == {"env_kwargs": {"residual_scale": 0.3}, "n_steps": 16,
                      "policy_kwargs": {"net_arch": [32, 32]}}


def _model(algo: str, mode: str, tmp_path) -> tuple[object, object]:
    from stable_baselines3.common.env_util import make_vec_env

    params = load_hyperparams(algo, FLAT)
    params["env_kwargs"]["action_mode"] = mode
    small = ["learning_starts=0"] if algo == "sac" else ["n_steps=64", "batch_size=64"]
    params = apply_overrides(params, small)
    venv = make_vec_env(make_env, n_envs=1, seed=0,
                        env_kwargs={"env_id": FLAT, "max_episode_steps": 300,
                                    **params["env_kwargs"]})
    return build_model(algo, venv, params, seed=0), venv


@pytest.mark.parametrize("algo", ALGOS)
def test_new_residual_policy_acts_zero(algo: str, tmp_path) -> None:
    model, venv = _model(algo, "residual", tmp_path)
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(16, *venv.observation_space.shape)).astype(np.float32) * 3
    action, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros_like(action))
    venv.close()


def test_new_torque_policy_is_not_zeroed(tmp_path) -> None:
    model, venv = _model("ppo", "torque", tmp_path)
    obs = np.ones((1, *venv.observation_space.shape), dtype=np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert np.any(action != 0)
    venv.close()


def test_new_residual_policy_is_exactly_the_reference(tmp_path) -> None:
    model, venv = _model("ppo", "residual", tmp_path)
    kwargs = {"action_mode": "residual"}
    learned = evaluate(NormalizedPolicy(model), env_id=FLAT, seeds=[0], env_kwargs=kwargs,
                       max_episode_steps=200)
    reference = evaluate("reference", env_id=FLAT, seeds=[0], env_kwargs=kwargs,
                         max_episode_steps=200)
    assert learned == reference
    venv.close()


def test_short_ppo_run_writes_a_loadable_model(tmp_path) -> None:
    out = tmp_path / "run"
    run = train("ppo", FLAT, mode="residual", timesteps=512, seed=1, out=out, n_envs=1,
                overrides=["n_steps=256", "batch_size=64", "n_epochs=1",
                           "max_episode_steps=200"],
                eval_freq=256, eval_episodes=1, eval_max_steps=100, checkpoint_freq=256,
                progress=False)
    for name in ("model.zip", "vecnormalize.pkl", "best_model.zip", "run.json",
                 "evaluations.csv", "checkpoints/rl_model_256_steps.zip",
                 "checkpoints/rl_model_vecnormalize_256_steps.pkl"):
        assert (out / name).is_file(), name
    assert run["timesteps"] == 512
    assert json.loads((out / "run.json").read_text())["env_kwargs"]["action_mode"] == "residual"
    curve = learning_curve(out)
    assert curve["timesteps"][0] == 0 and curve["timesteps"][-1] == 512
    # before any update the residual policy is the reference: it walks
    assert curve["success_rate"][0] == 1.0
    for path in (out / "model.zip", out / "checkpoints" / "rl_model_256_steps.zip"):
        results = evaluate(str(path), env_id=FLAT, seeds=[0], max_episode_steps=100)
        assert results[0].steps >= 1

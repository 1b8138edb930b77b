"""Training: hyperparameter files, overrides, a new residual policy is exactly the reference,
a short run writes its files and loads back for evaluation."""

from __future__ import annotations

import importlib.util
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


# --- the residual recipe, resume and RL Zoo compatibility (issue 14) -------------------------
TINY = ["n_steps=64", "batch_size=64", "n_epochs=1", "max_episode_steps=200",
        "policy_kwargs.net_arch=[8, 8]"]


def _tiny_model(algo: str, overrides: list[str]) -> tuple[object, object]:
    from bipedenv.training import make_vec_env

    params = apply_overrides(load_hyperparams(algo, FLAT), overrides)
    venv = make_vec_env(FLAT, n_envs=1, seed=0, env_kwargs=params["env_kwargs"],
                        max_episode_steps=200)
    return build_model(algo, venv, params, seed=0), venv


def _critic_parameters(model) -> list:
    policy = model.policy
    if hasattr(policy, "critic"):
        return list(policy.critic.parameters())
    return [*policy.mlp_extractor.value_net.parameters(), *policy.value_net.parameters()]


@pytest.mark.parametrize("algo", ALGOS)
def test_critic_warmup_leaves_the_actor_bit_unchanged(algo: str) -> None:
    import torch

    from bipedenv.callbacks import CriticWarmup, actor_parameters

    torch.set_num_threads(1)
    small = (TINY if algo == "ppo" else
             ["learning_starts=0", "batch_size=32", "policy_kwargs.net_arch=[8, 8]"])
    model, venv = _tiny_model(algo, small)
    actor = [p.detach().clone() for p in actor_parameters(model)]
    critic = [p.detach().clone() for p in _critic_parameters(model)]
    model.learn(128, callback=CriticWarmup(warmup_steps=10_000))
    assert all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model), strict=True))
    assert any(not torch.equal(c, p)
               for c, p in zip(critic, _critic_parameters(model), strict=True))
    # the actor is trainable again after learn() (and past the warm-up it trains)
    assert all(p.requires_grad for p in actor_parameters(model))
    venv.close()


def test_critic_warmup_ends_and_the_actor_trains() -> None:
    import torch

    from bipedenv.callbacks import CriticWarmup, actor_parameters

    model, venv = _tiny_model("ppo", TINY)
    actor = [p.detach().clone() for p in actor_parameters(model)]
    model.learn(192, callback=CriticWarmup(warmup_steps=128))
    assert any(not torch.equal(a, p)
               for a, p in zip(actor, actor_parameters(model), strict=True))
    venv.close()


def test_residual_scale_ramp_sets_the_envs_scale() -> None:
    from bipedenv.callbacks import ResidualScaleRamp

    model, venv = _tiny_model("ppo", TINY)
    ramp = ResidualScaleRamp(start=0.25, steps=256)
    model.learn(128, callback=ramp)
    assert ramp.full == pytest.approx(0.2)
    # the last rollout started at step 64: 0.2 x (0.25 + 0.75 x 64 / 256)
    assert venv.get_attr("residual_scale") == [pytest.approx(0.2 * (0.25 + 0.75 * 0.25))]
    venv.close()


def test_resume_continues_steps_and_normalisation(tmp_path) -> None:
    import pickle

    from stable_baselines3 import PPO

    from bipedenv.training import latest_checkpoint, resume

    out = tmp_path / "run"
    kwargs = {"overrides": TINY, "eval_freq": 256, "eval_episodes": 1, "eval_max_steps": 30,
              "checkpoint_freq": 256, "progress": False}
    train("ppo", FLAT, timesteps=512, seed=3, out=out, n_envs=2, **kwargs)
    steps, path = latest_checkpoint(out)
    assert steps == 512 and path.is_file()
    with (out / "checkpoints/rl_model_vecnormalize_512_steps.pkl").open("rb") as fh:
        saved = pickle.load(fh)
    run = resume(out, timesteps=1024, progress=False)
    assert run["timesteps"] == 1024 and run["status"] == "finished"
    assert [s["from"] for s in run["segments"]] == [0, 512]
    assert PPO.load(out / "model.zip").num_timesteps == 1024
    with (out / "vecnormalize.pkl").open("rb") as fh:
        final = pickle.load(fh)
    # the statistics continue: 512 more observations (256 steps x 2 envs) plus the reset's 2
    assert final.obs_rms.count == pytest.approx(saved.obs_rms.count + 514)
    fresh_count = 1e-4 + 514
    assert final.obs_rms.count > fresh_count + 500
    assert not np.allclose(final.obs_rms.mean, saved.obs_rms.mean)
    curve = learning_curve(out)
    assert list(curve["timesteps"]) == [0, 256, 512, 768, 1024]  # appended, no repeats
    assert latest_checkpoint(out)[0] == 1024
    # a finished run at its budget: resume has nothing to do
    assert resume(out, progress=False)["timesteps"] == 1024


def test_packaged_yml_has_only_rl_zoo_keys() -> None:
    """Parse each entry as RL Zoo does (its meta keys removed, policy_kwargs evaluated with
    ``nn`` in scope, wrappers and callbacks imported by path): what is left must construct
    the algorithm."""
    import importlib
    from importlib import resources

    import torch
    import yaml
    from stable_baselines3 import PPO, SAC

    from bipedenv.training import make_vec_env

    zoo_keys = {"n_timesteps", "policy", "n_envs", "normalize", "env_kwargs", "env_wrapper",
                "callback", "frame_stack", "vec_env_wrapper", "monitor_kwargs"}

    def by_path(name: str):
        module, _, attr = name.rpartition(".")
        return getattr(importlib.import_module(module), attr)

    for algo, cls in (("ppo", PPO), ("sac", SAC)):
        text = resources.files("bipedenv").joinpath("hyperparams", f"{algo}.yml").read_text()
        table = yaml.load(text, Loader=yaml.UnsafeLoader)  # noqa: S506 (as the Zoo loads it)
        for env_id in bipedenv.ENV_IDS:
            entry = dict(table[env_id])
            assert isinstance(entry["policy_kwargs"], str)
            policy_kwargs = eval(entry["policy_kwargs"], {"nn": torch.nn})  # noqa: S307
            assert isinstance(entry["normalize"], bool | dict | str)
            for item in entry["env_wrapper"] + entry["callback"]:
                name = next(iter(item)) if isinstance(item, dict) else item
                assert callable(by_path(name)), name
            rest = {k: v for k, v in entry.items() if k not in zoo_keys}
            assert set(rest) <= set(inspect_params(cls)), set(rest) - set(inspect_params(cls))
            venv = make_vec_env(FLAT, n_envs=1, env_kwargs=entry["env_kwargs"])
            if "buffer_size" in rest:
                rest["buffer_size"] = 1000  # the test need not allocate SAC's full buffer
            rest.pop("policy_kwargs")
            for key in ("learning_rate", "clip_range"):  # the Zoo's "lin_<x>" schedules
                if isinstance(rest.get(key), str):
                    kind, start = rest[key].split("_")
                    assert kind == "lin", rest[key]
                    rest[key] = lambda progress, start=float(start): progress * start
            model = cls(entry["policy"], venv, policy_kwargs=policy_kwargs, **rest)
            assert model.policy is not None
            venv.close()


def inspect_params(cls) -> list[str]:
    import inspect

    return list(inspect.signature(cls.__init__).parameters)


def test_seven_link_push_entry_decays_its_learning_rate_to_zero() -> None:
    """The 7-link push recipe's lr falls linearly from 1e-4 to 0 over the budget (the constant
    rate drifted, docs/results.md); the other entries keep the constant 1e-4."""
    from bipedenv.training import algo_kwargs

    rate = algo_kwargs(load_hyperparams("ppo", "BTSLIPWalkerPush-v0"))["learning_rate"]
    assert [rate(p) for p in (1.0, 0.5, 0.0)] == pytest.approx([1e-4, 5e-5, 0.0])
    assert algo_kwargs(load_hyperparams("ppo", "BTSLIPWalker5LinkPush-v0"))[
        "learning_rate"] == 1e-4


def test_bipedenv_reads_the_zoo_strings() -> None:
    from bipedenv.training import algo_kwargs, episode_steps, parse_expression

    params = load_hyperparams("ppo", FLAT)
    assert params["policy_kwargs"] == {"log_std_init": -2.0, "activation_fn": "nn.Tanh",
                                       "net_arch": {"pi": [64, 64], "vf": [64, 64]}}
    assert episode_steps(params) == (1000, [])
    kwargs = algo_kwargs(params)
    import torch

    assert kwargs["policy_kwargs"]["activation_fn"] is torch.nn.Tanh
    assert "env_wrapper" not in kwargs and "callback" not in kwargs
    assert parse_expression("dict(norm_obs=False, clip_obs=-1.5)") == {"norm_obs": False,
                                                                        "clip_obs": -1.5}
    with pytest.raises(ValueError, match="unsupported expression"):
        parse_expression("__import__('os').system('true')")


@pytest.mark.skipif(importlib.util.find_spec("rl_zoo3") is None, reason="rl_zoo3 not installed")
@pytest.mark.slow
def test_rl_zoo_trains_from_the_packaged_yml(tmp_path) -> None:
    import subprocess
    import sys
    from importlib import resources

    conf = resources.files("bipedenv").joinpath("hyperparams", "ppo.yml")
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "BTSLIPWalker-v0",
           "--gym-packages", "bipedenv", "-conf", str(conf), "-n", "2048",
           "--log-folder", str(tmp_path), "--seed", "0"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr[-2000:]
    assert list(tmp_path.glob("ppo/BTSLIPWalker-v0_*/BTSLIPWalker-v0.zip"))


def test_a_killed_segment_keeps_its_time_up_to_its_last_checkpoint(tmp_path, monkeypatch
                                                                   ) -> None:
    """A training process killed without cleaning up (a session's end: no finally runs) left
    no segment in run.json, so its wall time vanished from the run's steps/s. Its time up to
    each checkpoint is written there now, and a resume from that checkpoint keeps it."""
    from bipedenv import training

    out = tmp_path / "run"
    kwargs = {"overrides": TINY, "eval_freq": 0, "checkpoint_freq": 128, "progress": False}

    class Killed(BaseException):
        pass

    def die(*args, **kwargs) -> None:  # the process ends before _finish writes anything
        raise Killed

    monkeypatch.setattr(training, "_finish", die)
    monkeypatch.setattr(training, "_save_checkpoint", lambda *a, **k: None)
    with pytest.raises(Killed):
        train("ppo", FLAT, timesteps=384, seed=3, out=out, n_envs=1, **kwargs)
    monkeypatch.undo()
    left = json.loads((out / "run.json").read_text())
    assert left["segments"] == []
    killed = left["open_segment"]
    assert (killed["from"], killed["to"]) == (0, 384) and killed["wall_time_s"] > 0
    # the newest checkpoint is the one the killed process saved last: resume from it
    run = training.resume(out, timesteps=512, progress=False)
    assert "open_segment" not in run
    first, second = run["segments"]
    assert first == {**killed, "interrupted": True}
    assert (second["from"], second["to"]) == (384, 512)
    assert run["wall_time_s"] == pytest.approx(first["wall_time_s"] + second["wall_time_s"])

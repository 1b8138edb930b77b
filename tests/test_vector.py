"""The native batched vector env (bipedenv.vector) and its Stable-Baselines3 adapter."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import bipedenv
from bipedenv.vector import BipedVectorEnv, SB3VecEnv

CASES = {
    "7link-residual-rough-pushes": {"terrain": "rough", "push_rate": 1.0, "push_start": 0.3},
    "7link-torque": {"action_mode": "torque"},
    "5link-residual-pushes": {"robot": "five_link", "push_rate": 1.0, "push_start": 0.3,
                              "terrain": "rough", "terrain_kwargs": {"amplitude": 0.01}},
    "5link-torque-rough": {"robot": "five_link", "action_mode": "torque", "terrain": "rough"},
}
LIMIT = 250  # short episodes: the 2,000 steps cross many time-limit resets as well as falls


def _actions(kwargs: dict, n_envs: int, steps: int) -> np.ndarray:
    nu = 4 if kwargs.get("robot") == "five_link" else 6
    scale = 0.3 if kwargs.get("action_mode") == "torque" else 0.6
    return np.random.default_rng(7).uniform(-scale, scale, (n_envs, steps, nu)).astype(
        np.float32)


def _single(kwargs: dict, seed: int, actions: np.ndarray) -> list[tuple]:
    """The single env under gym.make, reset the step after an episode ends (NEXT_STEP)."""
    env = gym.make("BTSLIPWalker-v0", max_episode_steps=LIMIT, **kwargs)
    obs, _ = env.reset(seed=seed)
    out: list[tuple] = [(obs,)]
    done = False
    for action in actions:
        if done:
            obs, _ = env.reset()
            out.append((obs,))
            done = False
            continue
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info["fall"]))
        done = terminated or truncated
    env.close()
    return out


def _batched(kwargs: dict, seed: int, actions: np.ndarray, threads: int) -> list[list[tuple]]:
    venv = gym.make_vec("BTSLIPWalker-v0", num_envs=actions.shape[0], num_threads=threads,
                        max_episode_steps=LIMIT, **kwargs)
    assert isinstance(venv, BipedVectorEnv)
    obs, _ = venv.reset(seed=seed)
    out = [[(obs[i],)] for i in range(venv.num_envs)]
    for t in range(actions.shape[1]):
        resetting = venv._done.copy()
        obs, reward, terminated, truncated, info = venv.step(actions[:, t])
        for i in range(venv.num_envs):
            if resetting[i]:
                assert reward[i] == 0 and not terminated[i] and not truncated[i]
                out[i].append((obs[i],))
            else:
                out[i].append((obs[i], reward[i], terminated[i], truncated[i],
                               info["fall"][i]))
    venv.close()
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_env_i_of_a_batch_is_the_single_env(case: str) -> None:
    """2,000 steps with falls and time-limit resets: observations, rewards, flags and
    info["fall"] equal bit for bit to the single env seeded seed + i, for 1 and 2 threads."""
    kwargs = CASES[case]
    actions = _actions(kwargs, 2, 2000)
    singles = [_single(kwargs, 40 + i, actions[i]) for i in range(2)]
    ends = sum(1 for rows in singles for r in rows if len(r) > 1 and (r[2] or r[3]))
    assert ends >= 8  # the run really crosses resets
    for threads in (1, 2):
        batch = _batched(kwargs, 40, actions, threads)
        for i in range(2):
            assert len(batch[i]) == len(singles[i])
            for a, b in zip(batch[i], singles[i], strict=True):
                assert len(a) == len(b)
                np.testing.assert_array_equal(a[0], b[0])
                assert a[1:] == b[1:]


def test_thread_count_does_not_change_results() -> None:
    kwargs = {"terrain": "rough", "push_rate": 2.0, "push_start": 0.1}
    actions = _actions(kwargs, 5, 200)
    runs = [_batched(kwargs, 3, actions, threads) for threads in (1, 2, 3)]
    for other in runs[1:]:
        for a_env, b_env in zip(runs[0], other, strict=True):
            for a, b in zip(a_env, b_env, strict=True):
                np.testing.assert_array_equal(a[0], b[0])
                assert a[1:] == b[1:]


def test_make_vec_defaults_to_the_native_env_for_every_id() -> None:
    for env_id in bipedenv.ENV_IDS:
        venv = gym.make_vec(env_id, num_envs=2)
        assert isinstance(venv, BipedVectorEnv)
        assert venv.max_episode_steps == bipedenv.EPISODE_STEPS[env_id]
        assert venv.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        assert venv.observation_space.shape == (2, *venv.single_observation_space.shape)
        venv.close()
    sync = gym.make_vec("BTSLIPWalker-v0", num_envs=2, vectorization_mode="sync")
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    sync.close()


def test_random_terrain_is_per_env_and_redrawn_at_each_reset() -> None:
    venv = BipedVectorEnv(num_envs=2, terrain="rough")
    venv.reset(seed=0)
    first = [env.biped.profile.surface.copy() for env in venv.envs]
    assert not np.array_equal(first[0], first[1])
    venv.reset()
    assert not np.array_equal(venv.envs[0].biped.profile.surface, first[0])
    venv.close()


def test_bad_actions_raise_like_the_single_env_and_leave_the_batch_untouched() -> None:
    venv = BipedVectorEnv(num_envs=3, num_threads=2)
    venv.reset(seed=1)
    qpos = [env.data.qpos.copy() for env in venv.envs]
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((2, 6)))
    bad = np.zeros((3, 6))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[2\].*NaN"):
        venv.step(bad)
    for env, q in zip(venv.envs, qpos, strict=True):
        np.testing.assert_array_equal(env.data.qpos, q)
    with pytest.raises(ValueError, match="num_envs"):
        BipedVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="autoreset_mode"):
        BipedVectorEnv(num_envs=1, autoreset_mode="sometimes")
    venv.close()
    with pytest.raises(RuntimeError, match="closed"):
        venv.step(np.zeros((3, 6)))


def test_same_step_autoreset_reports_the_final_observation() -> None:
    venv = BipedVectorEnv(num_envs=2, autoreset_mode="same_step", max_episode_steps=5)
    venv.reset(seed=0)
    for _ in range(4):
        _, _, _, truncated, info = venv.step(np.zeros((2, 6)))
        assert not truncated.any() and "final_obs" not in info
    obs, _, _, truncated, info = venv.step(np.zeros((2, 6)))
    assert truncated.all() and info["_final_obs"].all()
    assert not np.array_equal(info["final_obs"][0], obs[0])  # obs is already the new episode
    assert info["final_info"]["time"][0] == pytest.approx(0.05)
    venv.close()


def test_reset_mask_resets_only_the_masked_envs() -> None:
    venv = BipedVectorEnv(num_envs=2, autoreset_mode="disabled")
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(np.zeros((2, 6)))
    times = [env.data.time for env in venv.envs]
    venv.reset(options={"reset_mask": np.array([True, False])})
    assert venv.envs[0].data.time == 0.0 and venv.envs[1].data.time == times[1]
    venv.close()


def test_render_gives_env_0() -> None:
    venv = BipedVectorEnv(num_envs=2, render_mode="rgb_array", width=64, height=48)
    venv.reset(seed=0)
    frames = venv.render()
    assert len(frames) == 1 and frames[0].shape == (48, 64, 3)
    venv.close()


def test_sb3_adapter_matches_dummy_vec_env() -> None:
    """SB3VecEnv gives what DummyVecEnv over the single envs gives, terminal observations
    and TimeLimit flags included."""
    from stable_baselines3.common.env_util import make_vec_env

    kwargs = {"action_mode": "residual", "terrain": "rough"}
    ours = SB3VecEnv(BipedVectorEnv(num_envs=2, num_threads=2, max_episode_steps=30, **kwargs))
    dummy = make_vec_env("BTSLIPWalker-v0", n_envs=2, env_kwargs={**kwargs,
                                                                   "max_episode_steps": 30})
    for venv in (ours, dummy):
        venv.seed(11)
    obs_a, obs_b = ours.reset(), dummy.reset()
    np.testing.assert_array_equal(obs_a, obs_b)
    actions = np.random.default_rng(0).uniform(-1, 1, (80, 2, 6)).astype(np.float32)
    ends = 0
    for act in actions:
        a, b = ours.step(act), dummy.step(act)
        for x, y in zip(a[:3], b[:3], strict=True):
            np.testing.assert_array_equal(x, y)
        for ia, ib in zip(a[3], b[3], strict=True):
            assert ia["TimeLimit.truncated"] == ib["TimeLimit.truncated"]
            assert ia["fall"] == ib["fall"]
            if "terminal_observation" in ib:
                ends += 1
                np.testing.assert_array_equal(ia["terminal_observation"],
                                              ib["terminal_observation"])
    assert ends >= 2
    assert ours.get_attr("robot") == ["seven_link", "seven_link"]
    assert ours.env_method("normalized_reference", indices=[1])[0].shape == (6,)
    ours.close()
    dummy.close()


def test_sb3_tools_work_on_the_adapter() -> None:
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = VecNormalize(VecMonitor(SB3VecEnv(BipedVectorEnv(num_envs=2,
                                                            max_episode_steps=40))))
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0,
                policy_kwargs={"net_arch": [16]})
    model.learn(128)
    assert model.num_timesteps == 128
    venv.training = False
    mean, _ = evaluate_policy(model, venv, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean)
    venv.close()


@pytest.mark.parametrize("dtype", [np.float32, np.float64, np.float16, np.int64])
def test_actions_of_any_numeric_dtype_step_as_float64(dtype: type) -> None:
    """The batch's actions reach the compiled steps as float64 whatever their dtype (the single
    env's conversion): the same results as float64 actions of the same values, and an inf
    in one row raises before any env steps."""
    values = np.tile(np.array([0.0, 1.0, -1.0, 0.0, 1.0, 0.0]), (2, 1))
    runs = []
    for d in (np.float64, dtype):
        venv = BipedVectorEnv(num_envs=2, num_threads=2, action_mode="torque")
        venv.reset(seed=4)
        out = [venv.step(values.astype(d))[:2] for _ in range(5)]
        runs.append(out)
        if np.issubdtype(d, np.floating):
            bad = values.astype(d)
            bad[1, 0] = np.inf
            qpos = venv.envs[0].data.qpos.copy()
            with pytest.raises(ValueError, match=r"actions\[1\]"):
                venv.step(bad)
            np.testing.assert_array_equal(venv.envs[0].data.qpos, qpos)
        venv.close()
    for (obs_a, rew_a), (obs_b, rew_b) in zip(*runs, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        np.testing.assert_array_equal(rew_a, rew_b)

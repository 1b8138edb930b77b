"""Behaviour of the walking envs over time: determinism, pickling, vector envs, the residual's
exactness, instability handling, pushes, randomisation and terrain redraws."""

from __future__ import annotations

import pickle
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from bipedenv.controllers.reference import ReferenceController

import bipedenv  # noqa: F401  (registers the ids)
from bipedenv.envs import Push
from bipedenv.models import build_model
from bipedenv.policies import ReferencePolicy


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, tuple | list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _rollout(env: gym.Env, seed: int, steps: int) -> list[tuple]:
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out: list[tuple] = [(obs, info)]
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            out.append(env.reset())
    return out


def test_same_seed_gives_identical_rollouts_for_500_steps() -> None:
    kwargs = dict(terrain="rough", push_rate=2.0, friction_range=(0.6, 1.2),
                  mass_scale_range=(0.9, 1.1), motor_strength_range=(0.8, 1.0))
    a = _rollout(gym.make("BTSLIPWalker-v0", **kwargs), seed=11, steps=500)
    b = _rollout(gym.make("BTSLIPWalker-v0", **kwargs), seed=11, steps=500)
    assert len(a) == len(b) > 500
    for x, y in zip(a, b, strict=True):
        assert _same(x, y)
    c = _rollout(gym.make("BTSLIPWalker-v0", **kwargs), seed=12, steps=5)
    assert not np.array_equal(a[0][0], c[0][0])


def test_observations_do_not_alias_env_memory() -> None:
    env = gym.make("BTSLIPWalker-v0")
    obs, info = env.reset(seed=0)
    kept = (obs.copy(), info["com"].copy(), info["reference_torques"].copy())
    env.step(np.zeros(6))
    assert np.array_equal(obs, kept[0]) and np.array_equal(info["com"], kept[1])
    assert np.array_equal(info["reference_torques"], kept[2])


def test_pickle_round_trip_gives_an_equal_env() -> None:
    env = gym.make("BTSLIPWalker5Link-v0", terrain="rough", push_rate=1.0)
    env.reset(seed=2)
    # The clone is rebuilt from the constructor arguments with the episode's state (continuing
    # the episode: tests/test_reliability.py); reset alike, both give the same rollouts.
    clone = pickle.loads(pickle.dumps(env))
    assert type(clone.unwrapped) is type(env.unwrapped)
    a = _rollout(env, seed=5, steps=50)
    b = _rollout(clone, seed=5, steps=50)
    for x, y in zip(a, b, strict=True):
        assert _same(x, y)


def test_async_vector_env_steps() -> None:
    envs = gym.vector.AsyncVectorEnv(
        [lambda: gym.make("BTSLIPWalker5Link-v0") for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=[0, 1])
        assert obs.shape == (2, *envs.single_observation_space.shape)
        for _ in range(5):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert obs.shape[0] == 2 and reward.shape == (2,) and "x_position" in info
        assert not np.array_equal(obs[0], obs[1])
    finally:
        envs.close()


@pytest.mark.parametrize("robot", ["five_link", "seven_link"])
def test_zero_residual_is_the_reference_controller_bit_for_bit(robot: str) -> None:
    steps = 150  # env steps: 1.5 s, a few strides
    env = gym.make("BTSLIPWalker-v0", robot=robot, terrain="thesis")
    env.reset(seed=7)
    base = env.unwrapped
    qpos0, qvel0 = base.data.qpos.copy(), base.data.qvel.copy()
    for _ in range(steps):
        _, _, terminated, _, _ = env.step(np.zeros(base.model.nu))
        assert not terminated
    # The same start, run by the controller alone in the prescribed loop.
    biped = build_model(robot, base.terrain)
    model, data = biped.model, mujoco.MjData(biped.model)
    data.qpos[:], data.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(model, data)
    controller = ReferenceController(model, robot)
    for _ in range(steps * base.frame_skip):
        mujoco.mj_step1(model, data)
        data.ctrl[:] = controller(model, data)
        mujoco.mj_step2(model, data)
    assert np.array_equal(base.data.qpos, data.qpos)
    assert np.array_equal(base.data.qvel, data.qvel)
    assert data.qpos[0] > 0.5  # it walked
    assert controller.state.steps >= 2


@pytest.mark.parametrize("robot", ["five_link", "seven_link"])
def test_a_residual_adds_scale_times_action_times_limit_to_the_reference(robot: str) -> None:
    """Documented: torque = clip(reference + residual_scale * action * limit, limits), with the
    reference recomputed at every physics step. The same start is run by the controller alone
    with that formula applied by hand; every physics step's torque must match the env's, and
    the residual must move the torques (a sign flip, a wrong scale or an ignored residual
    fail)."""
    scale, steps = 0.3, 40
    env = gym.make("BTSLIPWalker-v0", robot=robot, residual_scale=scale)
    env.reset(seed=5)
    base = env.unwrapped
    biped = build_model(robot, base.terrain)
    model, data = biped.model, mujoco.MjData(biped.model)
    data.qpos[:], data.qvel[:] = base.data.qpos, base.data.qvel
    mujoco.mj_forward(model, data)
    controller = ReferenceController(model, robot)
    lo, hi = model.actuator_ctrlrange.T
    limit = hi  # symmetric ranges: the torque limit of each motor
    assert np.array_equal(lo, -hi)
    rng = np.random.default_rng(0)
    moved = 0.0
    for _ in range(steps):
        action = rng.uniform(-1.0, 1.0, model.nu)
        _, _, terminated, _, _ = env.step(action)
        assert not terminated
        for k in range(base.frame_skip):
            mujoco.mj_step1(model, data)
            reference = np.array(controller(model, data))
            expected = np.clip(reference + scale * action * limit, lo, hi)
            np.testing.assert_allclose(base._applied[k], expected, rtol=0, atol=1e-9)
            moved = max(moved, float(np.max(np.abs(expected - np.clip(reference, lo, hi))
                                            / limit)))
            data.ctrl[:] = expected
            mujoco.mj_step2(model, data)
    # the torques applied are the torques the physics ran with
    np.testing.assert_allclose(base.data.qpos, data.qpos, rtol=0, atol=1e-9)
    assert moved > 0.5 * scale  # the residual shifted some torque by most of its full size
    env.close()


@pytest.mark.parametrize("robot", ["five_link", "seven_link"])
def test_reference_policy_walks_in_torque_mode_at_1khz(robot: str) -> None:
    env = gym.make("BTSLIPWalker-v0", robot=robot, action_mode="torque", frame_skip=1,
                   reference_in_loop=True)
    policy = ReferencePolicy(env)
    obs, _ = env.reset(seed=3)
    for _ in range(2000):
        action, _ = policy.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        assert not terminated, info["fall"]
    assert info["x_position"] > 0.8


@pytest.mark.parametrize("robot", ["five_link", "seven_link"])
@pytest.mark.parametrize("pushes", [(), ({"time": 0.05, "force": (60.0, 0.0), "duration": 0.1},)])
def test_default_torque_mode_runs_the_same_physics_without_the_reference(
    robot: str, pushes: tuple
) -> None:
    """Torque mode leaves the reference out by default (one mj_step call per policy step
    without pushes); with reference_in_loop=True its torques are computed but not applied, so
    the physics is the same bit for bit and only the phase rows and info differ."""
    fast = gym.make("BTSLIPWalker-v0", robot=robot, action_mode="torque", pushes=pushes)
    full = gym.make("BTSLIPWalker-v0", robot=robot, action_mode="torque", pushes=pushes,
                    reference_in_loop=True)
    assert not fast.unwrapped.reference_in_loop and full.unwrapped.reference_in_loop
    names = fast.unwrapped.observation_names
    assert not any("_phase_" in n for n in names)
    keep = [full.unwrapped.observation_names.index(n) for n in names]
    rng = np.random.default_rng(1)
    (obs_a, _), (obs_b, _) = fast.reset(seed=2), full.reset(seed=2)
    pushed = []
    for _ in range(30):
        action = 0.1 * rng.uniform(-1, 1, fast.action_space.shape)
        obs_a, r_a, term_a, _, info_a = fast.step(action)
        obs_b, r_b, term_b, _, info_b = full.step(action)
        assert np.array_equal(fast.unwrapped.data.qpos, full.unwrapped.data.qpos)
        assert np.array_equal(fast.unwrapped.data.qvel, full.unwrapped.data.qvel)
        assert np.array_equal(obs_a, obs_b[keep]) and r_a == r_b and term_a == term_b
        assert np.array_equal(info_a["push_force"], info_b["push_force"])
        assert info_a["phases"] == () and len(info_b["phases"]) == 2
        assert not info_a["reference_torques"].any() and info_b["reference_torques"].any()
        pushed.append(info_a["push_active"])
        if term_a:
            break
    assert any(pushed) == bool(pushes) and not pushed[-1]  # a push came and went
    with pytest.raises(ValueError, match="reference_in_loop=True"):
        ReferencePolicy(fast)
    fast.close()
    full.close()


def test_reference_policy_predict_follows_sb3_conventions() -> None:
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make("BTSLIPWalker5Link-v0", max_episode_steps=50))
    policy = ReferencePolicy(env)
    obs, _ = env.reset(seed=0)
    action, state = policy.predict(obs, state=None, episode_start=np.array([True]))
    assert state is None and np.array_equal(action, np.zeros(4, np.float32))
    batched, _ = policy.predict(obs[None])
    assert batched.shape == (1, 4)
    with pytest.raises(ValueError, match="shape"):
        policy.predict(np.zeros(3))
    mean, _ = evaluate_policy(policy, env, n_eval_episodes=1)  # type: ignore[arg-type]
    assert mean > 40.0  # 50 alive steps and forward progress, no fall


@pytest.mark.parametrize("breakage", ["gear", "timestep"])
def test_blow_up_ends_the_episode_without_raising(breakage: str) -> None:
    env = gym.make("BTSLIPWalker5Link-v0", action_mode="torque", target_speed=0.0)
    obs, _ = env.reset(seed=0)
    model = env.unwrapped.model
    nominal = (model.actuator_gear.copy(), model.opt.timestep)
    if breakage == "gear":
        model.actuator_gear[:, 0] = 1e30  # absurd torques
    else:
        model.opt.timestep = 1e4
    for _ in range(10):
        obs, reward, terminated, _, info = env.step(np.ones(4))
        if terminated:
            break
    assert terminated and info["sim_unstable"] and info["fall"] == "sim_unstable"
    assert np.isfinite(reward) and env.observation_space.contains(obs)
    assert info["reward_forward"] == info["reward_alive"] == 0.0
    model.actuator_gear[:], model.opt.timestep = nominal
    obs, info = env.reset(seed=1)
    _, _, terminated, _, info = env.step(np.zeros(4))
    assert not terminated and not info["sim_unstable"]


def test_a_scheduled_push_acts_on_the_trunk_for_its_duration() -> None:
    push = Push(time=0.1, force=(0.0, 400.0), duration=0.05)
    runs = {}
    for name, pushes in (("pushed", [push]), ("free", [])):
        env = gym.make("BTSLIPWalker5Link-v0", pushes=pushes)
        env.reset(seed=0)
        runs[name] = [env.step(np.zeros(4))[4] for _ in range(20)]
    active = [i for i, info in enumerate(runs["pushed"]) if info["push_active"]]
    assert active == [10, 11, 12, 13, 14]  # steps ending in [0.1, 0.15) s
    assert np.array_equal(runs["pushed"][12]["push_force"], [0.0, 400.0])
    assert not any(info["push_active"] for info in runs["free"])
    assert runs["pushed"][15]["com_velocity"][1] > runs["free"][15]["com_velocity"][1] + 0.1


def test_random_pushes_arrive_and_are_seeded() -> None:
    def forces(seed: int) -> np.ndarray:
        env = gym.make("BTSLIPWalker5Link-v0", action_mode="residual", push_rate=20.0,
                       push_start=0.0, push_magnitude_range=(5.0, 10.0), push_duration=0.02)
        env.reset(seed=seed)
        return np.array([env.step(np.zeros(4))[4]["push_force"] for _ in range(30)])

    a, b, c = forces(0), forces(0), forces(1)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    magnitudes = np.linalg.norm(a, axis=1)
    pushed = magnitudes[magnitudes > 0]
    assert pushed.size > 3 and np.all((pushed >= 5.0 - 1e-9) & (pushed <= 10.0 + 1e-9))


def test_randomisation_draws_within_ranges_without_compounding() -> None:
    env = gym.make("BTSLIPWalker-v0", friction_range=(0.5, 0.7), mass_scale_range=(0.8, 0.9),
                   motor_strength_range=(0.5, 0.6))
    base = env.unwrapped
    nominal_mass = base.model.body_mass.copy()
    draws = []
    for seed in range(3):
        env.reset(seed=seed)
        ratio = base.model.body_mass[1:] / nominal_mass[1:]
        assert np.all((ratio >= 0.8) & (ratio <= 0.9))  # from nominal, never compounded
        assert 0.5 <= base.model.geom("terrain").friction[0] <= 0.7
        assert np.all((base.model.actuator_gear[:, 0] >= 0.5)
                      & (base.model.actuator_gear[:, 0] <= 0.6))
        subtree = base.model.body_subtreemass[base.model.body("trunk").id]
        assert subtree == pytest.approx(base.model.body_mass[1:].sum())
        draws.append(base.model.body_mass.copy())
    assert not np.array_equal(draws[0], draws[1])
    plain = gym.make("BTSLIPWalker-v0").unwrapped
    plain.reset(seed=0)
    assert np.array_equal(plain.model.body_mass, nominal_mass)


def test_a_random_terrain_is_redrawn_per_reset_from_the_seed() -> None:
    env = gym.make("BTSLIPWalkerRough-v0")
    base = env.unwrapped
    env.reset(seed=0)
    first, data0 = base.terrain, base.biped.profile.data.copy()
    env.reset(seed=1)
    assert base.terrain != first and not np.array_equal(base.biped.profile.data, data0)
    hfield = base.model.hfield("terrain")
    stored = base.model.hfield_data[hfield.adr[0]: hfield.adr[0] + hfield.ncol[0]]
    assert np.array_equal(stored, base.biped.profile.data)  # what MuJoCo collides with
    env.reset(seed=0)
    assert base.terrain == first
    fixed = gym.make("BTSLIPWalker-v0", terrain="thesis").unwrapped
    fixed.reset(seed=0)
    kept = fixed.terrain
    fixed.reset(seed=1)
    assert fixed.terrain is kept


def test_terrain_objects_and_scan_observations() -> None:
    from bipedenv.terrain import Steps

    env = gym.make("BTSLIPWalker5Link-v0", terrain=Steps(height=0.03, length=0.2, start=0.15),
                   terrain_scan_points=5, terrain_scan_spacing=0.1)
    obs, _ = env.reset(seed=0)
    names = env.unwrapped.observation_names
    scan = obs[[names.index(f"terrain_ahead_{i}") for i in range(5)]]
    assert np.allclose(scan, [0.0, 0.03, 0.03, 0.06, 0.06], atol=2e-3)
    with pytest.raises(ValueError, match="terrain_kwargs"):
        gym.make("BTSLIPWalker-v0", terrain=Steps(), terrain_kwargs={"height": 0.1})

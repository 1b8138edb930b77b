"""Issue 12, env side: no bad input or physics fault ends in a traceback, a silent NaN or a lost
episode. One block per defect; each test fails on the behaviour the issue reported."""

from __future__ import annotations

import copy
import logging
import math
import pickle
import subprocess
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from bipedenv.controllers.fsm import FSMParams
from bipedenv.controllers.seven_link import SevenLinkParams

import bipedenv  # noqa: F401  (registers the ids)
from bipedenv.envs import BTSLIPWalkerEnv
from bipedenv.envs.base import DEFAULT_TERRAIN_X_MAX
from bipedenv.models import MAX_FRICTION
from bipedenv.terrain import (
    MAX_HFIELD_COLUMNS,
    MIN_CORRELATION_LENGTH,
    HeightfieldGrid,
    Rough,
    Steps,
    make_terrain,
    sample,
)
from bipedenv.validation import ArgumentTypeError


def _assert_finite_step(env: gym.Env, obs: np.ndarray, reward: float) -> None:
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert math.isfinite(reward)


# --- 1. a blown-up state ends the episode as sim_unstable, never with an exception ------------
def test_terrain_lookup_tolerates_non_finite_positions() -> None:
    profile = sample(make_terrain("thesis"))
    first, last = profile.surface[0], profile.surface[-1]
    assert math.isnan(profile.height_at(math.nan))
    assert profile.height_at(math.inf) == last
    assert profile.height_at(-math.inf) == first
    assert profile.height_at(1e300) == last
    out = profile.height_at(np.array([np.nan, np.inf, -np.inf]))
    assert math.isnan(out[0]) and out[1] == last and out[2] == first


@pytest.mark.parametrize("kwargs", [{"friction": 1e200}, {"friction_range": (1e299, 1e300)},
                                    {"friction": math.inf}, {"friction": 0.0}])
def test_friction_outside_its_range_is_rejected_naming_the_bound(kwargs: dict) -> None:
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=rf"{name}.*\(0, {MAX_FRICTION:g}\]"):
        BTSLIPWalkerEnv(**kwargs)


@pytest.mark.parametrize("blow_up", ["friction", "qvel"])
@pytest.mark.parametrize("env_id", ["BTSLIPWalker-v0", "BTSLIPWalker5LinkThesis-v0"])
def test_a_blown_up_step_ends_as_sim_unstable_with_a_finite_observation(
        env_id: str, blow_up: str) -> None:
    env = gym.make(env_id)
    env.reset(seed=0)
    base = env.unwrapped
    if blow_up == "friction":
        # What friction=1e200 used to do, written past the constructor's check: the state goes
        # NaN within the step and the terrain lookup under the hip used to raise.
        base.model.geom_friction[base.model.geom("terrain").id, 0] = 1e200
    else:
        base.data.qvel[:] = 1e12  # MuJoCo resets the state itself and warns
    obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
    assert terminated and not truncated
    assert info["sim_unstable"] is True and info["fall"] == "sim_unstable"
    _assert_finite_step(env, obs, reward)
    env.close()


# --- 2. copies continue the episode exactly ---------------------------------------------------
def _copy(env: gym.Env, how: str) -> gym.Env:
    return copy.deepcopy(env) if how == "deepcopy" else pickle.loads(pickle.dumps(env))


def _future(env: gym.Env, actions: np.ndarray, torque: bool) -> list[tuple[Any, ...]]:
    out: list[tuple[Any, ...]] = []
    for a in actions:
        if torque:  # the reference's torques (it walks at 1 kHz) plus the noise
            a = np.clip(env.unwrapped.normalized_reference() + a, -1.0, 1.0)
        obs, reward, terminated, truncated, info = env.step(a)
        out.append((obs.tobytes(), reward, terminated, truncated, info["fall"],
                    info["push_force"].tobytes(), info["time"]))
        if terminated or truncated:
            break
    return out


@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
@pytest.mark.parametrize(("robot", "mode"), [("seven_link", "residual"), ("five_link", "residual"),
                                             ("seven_link", "torque"), ("five_link", "torque")])
def test_a_copy_mid_episode_has_the_same_future(robot: str, mode: str, how: str) -> None:
    torque = mode == "torque"
    # Rough terrain redrawn at reset, random pushes, randomised dynamics: all state a fresh
    # env rebuilt from the arguments would not have. The 250-step limit falls inside the
    # compared future, so the TimeLimit counter must be copied too.
    kwargs: dict[str, Any] = dict(robot=robot, action_mode=mode, terrain="rough", push_rate=3.0,
                                  push_start=0.05, push_magnitude_range=(20.0, 40.0),
                                  friction_range=(0.7, 1.2), mass_scale_range=(0.9, 1.1),
                                  max_episode_steps=250)
    if torque:  # the reference in the loop (its FSM state is copied) and 1 kHz actions
        kwargs.update(reference_in_loop=True, frame_skip=1, max_episode_steps=250)
    env = gym.make("BTSLIPWalker-v0", **kwargs)
    env.reset(seed=3)
    rng = np.random.default_rng(7)
    scale = 0.02 if torque else 0.3
    shape = (100, *env.action_space.shape)
    for a in rng.uniform(-scale, scale, shape):
        if torque:
            a = np.clip(env.unwrapped.normalized_reference() + a, -1.0, 1.0)
        _, _, terminated, truncated, _ = env.step(a)
        assert not (terminated or truncated)
    clone = _copy(env, how)
    assert clone.unwrapped.data is not env.unwrapped.data
    actions = rng.uniform(-scale, scale, (200, *env.action_space.shape))
    original = _future(env, actions, torque)
    copied = _future(clone, actions, torque)
    assert len(original) == 150 and original[-1][3]  # truncated by the copied step counter
    assert any(np.frombuffer(step[5]).any() for step in original)  # a push acted
    assert copied == original
    # The copy also draws the same next episode (RNG and terrain generator state).
    obs_a, _ = env.reset()
    obs_b, _ = clone.reset()
    assert np.array_equal(obs_a, obs_b)
    assert env.unwrapped.terrain == clone.unwrapped.terrain
    env.close()
    clone.close()


def test_a_copy_of_a_closed_env_stays_closed_and_a_fresh_copy_works() -> None:
    env = gym.make("BTSLIPWalker5Link-v0")
    fresh = copy.deepcopy(env)  # never reset: no episode to continue, but a working env
    fresh.reset(seed=0)
    fresh.step(np.zeros(4))
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        copy.deepcopy(env).unwrapped.step(np.zeros(4))


# --- 3. NaN/inf reward weights are rejected ---------------------------------------------------
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("name", ["forward_reward_weight", "healthy_reward", "ctrl_cost_weight",
                                  "residual_cost_weight", "speed_tolerance", "target_speed",
                                  "residual_scale", "reset_noise_scale", "push_rate",
                                  "push_duration", "terrain_scan_spacing", "terrain_x_max"])
def test_non_finite_numbers_are_rejected_naming_the_argument(name: str, value: float) -> None:
    with pytest.raises(ValueError, match=rf"{name} must be a finite number"):
        BTSLIPWalkerEnv(action_mode="torque", **{name: value})


def test_costs_cannot_be_negative_and_weights_are_bounded() -> None:
    with pytest.raises(ValueError, match=r"ctrl_cost_weight .*\[0, 1e\+06\]"):
        BTSLIPWalkerEnv(ctrl_cost_weight=-1.0)
    with pytest.raises(ValueError, match=r"forward_reward_weight .*\[-1e\+06, 1e\+06\]"):
        BTSLIPWalkerEnv(forward_reward_weight=1e300)


# --- 4. the episode is truncated, not terminated, where the ground ends -----------------------
def test_walking_to_the_end_of_the_ground_truncates_the_episode() -> None:
    env = gym.make("BTSLIPWalker-v0", terrain_x_max=3.0)
    env.reset(seed=0)
    base = env.unwrapped
    leg = float(base.model.body("trunk").pos[2])
    for _ in range(1000):  # the reference walks ~1 m/s: about 240 steps
        _, _, terminated, truncated, info = env.step(np.zeros(6))
        assert not terminated, info["fall"]
        if truncated:
            break
    assert truncated and info["terrain_end"] is True and info["fall"] == ""
    assert 3.0 - leg <= info["x_position"] < 3.0 - leg + 0.05
    env.close()


def test_the_back_end_of_the_ground_truncates_too_and_mid_ground_does_not() -> None:
    env = gym.make("BTSLIPWalker5Link-v0", initial_state="standing")
    env.reset(seed=0)
    *_, truncated, info = env.step(np.zeros(4))
    assert not truncated and info["terrain_end"] is False
    base = env.unwrapped
    base.data.qpos[base.physics.qpos_x] = -1.7  # the ground starts at x = -2
    *_, truncated, info = env.step(np.zeros(4))
    assert truncated and info["terrain_end"] is True
    env.close()


def test_default_ground_is_unchanged_and_its_end_is_bounded() -> None:
    base = gym.make("BTSLIPWalker-v0").unwrapped
    assert DEFAULT_TERRAIN_X_MAX == 38.0
    assert base.biped.profile.grid == HeightfieldGrid()  # same hfield for default episodes
    assert int(base.model.hfield_ncol[0]) == 8001
    for bad in (1.0, 1e9):
        with pytest.raises(ValueError, match=r"terrain_x_max .*\[2, 2000\]"):
            BTSLIPWalkerEnv(terrain_x_max=bad)


# --- 5. terrain arguments cannot take unbounded time or memory --------------------------------
@pytest.mark.parametrize(("params", "match"), [
    ({"correlation_length": 1e-6}, rf"correlation_length .*\[{MIN_CORRELATION_LENGTH:g}, 100\]"),
    ({"correlation_length": 1e-9}, "correlation_length"),
    ({"length": 1e9}, r"length .*\(0, 2000\]"),
    ({"ramp": 1e12}, "ramp"),
    ({"amplitude": 1e6}, r"amplitude .*\[0, 1\]"),
])
def test_pathological_rough_terrains_are_rejected_at_once(params: dict, match: str) -> None:
    start = time.perf_counter()
    with pytest.raises(ValueError, match=match):
        BTSLIPWalkerEnv(terrain="rough", terrain_kwargs=params)
    assert time.perf_counter() - start < 1.0  # was 37 s and 5.7 GB, or MemoryError


def test_the_largest_rough_patch_and_grid_stay_cheap() -> None:
    start = time.perf_counter()
    Rough(correlation_length=MIN_CORRELATION_LENGTH, length=2000.0)  # the bounds' corner
    assert time.perf_counter() - start < 2.0
    with pytest.raises(ValueError, match="MAX_HFIELD_COLUMNS"):
        HeightfieldGrid(x_min=-2000.0, x_max=2000.0, resolution=0.001)
    assert HeightfieldGrid(x_max=2000.0).ncol <= MAX_HFIELD_COLUMNS
    with pytest.raises(ValueError, match=r"length .*\[0.01, 2000\]"):
        Steps(length=1e-9)


# --- 6. every argument is checked at construction ---------------------------------------------
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"push_rate": 1.0, "push_start": -1.0}, r"push_start .*\[0, 86400\]"),
    ({"push_rate": 1.0, "push_start": math.nan}, "push_start must be a finite number"),
    ({"terrain": "thesis", "terrain_kwargs": {"start": math.nan}}, r"terrain 'thesis': start"),
    ({"terrain": "rough", "terrain_kwargs": {"start": math.inf}}, r"terrain 'rough': start"),
    ({"terrain": "steps", "terrain_kwargs": {"start": math.nan}}, r"terrain 'steps': start"),
    ({"terrain": "slope", "terrain_kwargs": {"start": math.nan}}, r"terrain 'slope': start"),
    ({"terrain": "steps", "terrain_kwargs": {"n_steps": 2.5}}, "n_steps must be an integer"),
    ({"terrain": "steps", "terrain_kwargs": {"n_steps": True}}, "n_steps must be an integer"),
    ({"push_magnitude_range": (60.0, 50.0)}, r"push_magnitude_range .*low <= high"),
    ({"frame_skip": 10**9}, r"frame_skip .*\[1, 1000\]"),
    ({"terrain_scan_points": 10**9}, r"terrain_scan_points .*\[0, 1000\]"),
    ({"width": 0}, "width"),
    ({"mass_scale_range": (0.0, 1.0)}, r"mass_scale_range\[0\]"),
])
def test_bad_arguments_fail_at_construction(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BTSLIPWalkerEnv(**kwargs)


def test_a_fixed_push_size_is_accepted() -> None:
    env = gym.make("BTSLIPWalker5Link-v0", push_rate=20.0, push_start=0.0,
                   push_magnitude_range=(50, 50))
    env.reset(seed=1)
    forces = []
    for _ in range(50):
        *_, info = env.step(np.zeros(4))
        if info["push_active"]:
            forces.append(np.hypot(*info["push_force"]))
    assert forces and np.allclose(forces, 50.0)
    env.close()


def test_a_tiny_push_rate_resets_and_never_pushes() -> None:
    # Found by the fuzz test: the first random push was drawn at t ~ 1e40 s and rejected.
    env = gym.make("BTSLIPWalker5Link-v0", push_rate=1e-41)
    for seed in range(3):
        env.reset(seed=seed)
        *_, info = env.step(np.zeros(4))
        assert not info["push_active"]
    env.close()


# --- 7. one type rule: numbers are real numbers, flags are bools ------------------------------
@pytest.mark.parametrize(("kwargs", "match"), [
    ({"ctrl_cost_weight": "0.1"}, "ctrl_cost_weight must be a real number"),
    ({"friction": "1"}, "friction must be a real number"),
    ({"residual_scale": "0.2"}, "residual_scale must be a real number"),
    ({"friction": True}, "friction must be a real number"),
    ({"healthy_reward": 1 + 2j}, "healthy_reward must be a real number"),
    ({"frame_skip": 10.0}, "frame_skip must be an integer"),
    ({"exclude_x_position": "False"}, "exclude_x_position must be True or False"),
    ({"exclude_x_position": 0}, "exclude_x_position must be True or False"),
    ({"action_mode": "torque", "reference_in_loop": 1}, "reference_in_loop must be None, True"),
    ({"healthy_pitch_range": (1, 2, 3)}, r"healthy_pitch_range must be \(low, high\)"),
    ({"healthy_pitch_range": "ab"}, r"healthy_pitch_range must be \(low, high\)"),
    ({"push_magnitude_range": ("1", 2)}, r"push_magnitude_range\[0\] \(low\) must be a real"),
    ({"pushes": [{"time": 1.0}]}, r"push dict needs the field\(s\) \['force'\]"),
    ({"pushes": [{"force": (1.0, 0.0)}]}, r"push dict needs the field\(s\) \['time'\]"),
    ({"pushes": [{"time": 1.0, "force": "ab"}]}, r"push force must be \(fx, fz\)"),
    ({"pushes": 3}, "pushes must be a list"),
    ({"terrain_kwargs": [("amplitude", 1.0)], "terrain": "rough"}, "terrain_kwargs must be"),
    ({"terrain": "rough", "terrain_kwargs": {"amplitude": "0.1"}}, "amplitude must be a real"),
    ({"robot": ["seven_link"]}, "unknown robot"),
    ({"mapping": np.array(["jt", "osc"])}, "unknown mapping"),
    ({"camera_name": 0}, "camera_name must be"),
    ({"reference_params": "x"}, "reference_params must be None, a SevenLinkParams"),
    ({"robot": "five_link", "reference_params": SevenLinkParams()},
     "reference_params must be None, a FiveLinkParams"),
    ({"reference_params": {"nope": 1.0}},
     r"reference_params: unknown field 'nope' of SevenLinkParams; valid: \['k', "),
    ({"reference_params": {"fsm": 3}}, "reference_params.fsm must be a mapping"),
    ({"reference_params": {"fsm": {"backward_steps": 1}}},
     "backward_steps must be True or False, got 1"),
    ({"reference_params": {"mu": 2.0}}, r"mu must be in \[0, 1\], got 2.0"),
])
def test_wrong_types_raise_naming_the_argument(kwargs: dict, match: str) -> None:
    with pytest.raises((TypeError, ValueError), match=match):
        BTSLIPWalkerEnv(**kwargs)


def test_type_errors_are_both_type_and_value_errors() -> None:
    with pytest.raises(TypeError):
        BTSLIPWalkerEnv(friction="1")
    with pytest.raises(ValueError):
        BTSLIPWalkerEnv(friction="1")
    assert issubclass(ArgumentTypeError, TypeError) and issubclass(ArgumentTypeError, ValueError)


def test_numpy_scalars_are_numbers_and_numpy_bools_are_flags() -> None:
    env = BTSLIPWalkerEnv(robot="five_link", friction=np.float32(0.8), frame_skip=np.int64(5),
                          exclude_x_position=np.bool_(False), push_rate=np.float64(1.0))
    env.reset(seed=0)
    assert env.frame_skip == 5 and env.observation_names[0] == "x_position"
    env.close()


@pytest.mark.parametrize("action", [
    np.zeros(6, dtype=complex), np.array([1j, 0, 0, 0, 0, 0]), np.zeros(6, dtype=bool),
    [True] * 6, np.array(["0"] * 6), np.array([None] * 6),
])
def test_non_real_actions_raise(action: Any) -> None:
    env = gym.make("BTSLIPWalker-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        env.step(action)
    env.close()


def test_integer_and_float32_actions_are_accepted() -> None:
    env = gym.make("BTSLIPWalker-v0", action_mode="torque")
    env.reset(seed=0)
    a = env.step(np.zeros(6, dtype=np.int64))[0]
    env.reset(seed=0)
    b = env.step(np.zeros(6, dtype=np.float32))[0]
    assert np.array_equal(a, b)
    env.close()


# --- 9. MuJoCo's warnings go to logging and info; a closed env refuses to step ----------------
def test_mujoco_warnings_are_counted_and_logged(caplog: pytest.LogCaptureFixture) -> None:
    env = gym.make("BTSLIPWalker5Link-v0")
    env.reset(seed=0)
    *_, info = env.step(np.zeros(4))
    assert info["mujoco_warnings"] == 0
    env.unwrapped.data.qvel[:] = 1e12
    with caplog.at_level(logging.WARNING, logger="bipedenv"):
        *_, info = env.step(np.zeros(4))
    assert info["mujoco_warnings"] >= 1 and info["sim_unstable"]
    assert any("QVEL" in r.getMessage() and r.name == "bipedenv" for r in caplog.records)
    env.close()


def test_no_warning_reaches_stdout_or_a_log_file(tmp_path: Any) -> None:
    code = (
        "import gymnasium as gym, numpy as np, bipedenv\n"
        "env = gym.make('BTSLIPWalker5Link-v0')\n"
        "for seed in range(3):\n"
        "    env.reset(seed=seed)\n"
        "    env.unwrapped.data.qvel[:] = 1e12\n"
        "    info = env.step(np.zeros(4))[4]\n"
        "    assert info['sim_unstable'] and info['mujoco_warnings'] >= 1, info\n"
        "print('done')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout == "done\n" and "WARNING" not in out.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_step_and_reset_after_close_raise() -> None:
    env = gym.make("BTSLIPWalker-v0")
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match=r"step\(\) on a closed env"):
        env.step(np.zeros(6))
    with pytest.raises(RuntimeError, match=r"reset\(\) on a closed env"):
        env.reset(seed=0)
    env.close()  # closing twice is fine


@pytest.mark.parametrize("render_mode", [5, 1.5, ["rgb_array"], b"rgb_array"])
def test_a_non_string_render_mode_gets_the_envs_error_through_gymnasium_make(
        render_mode: object) -> None:
    """gymnasium.make itself calls render_mode.endswith on an unknown mode: the declared
    modes let a non-string through to the env's own check."""
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("BTSLIPWalker-v0", render_mode=render_mode)


def test_reference_params_as_a_dict_override_the_defaults() -> None:
    """JSON-friendly ``reference_params``: field overrides, a nested dataclass by a dict of its
    own, equal to the dataclass given whole; copies keep them."""
    env = BTSLIPWalkerEnv(reference_params={"mu": 0.5, "fsm": {"backward_steps": True}})
    want = SevenLinkParams(mu=0.5, fsm=FSMParams(backward_steps=True))
    assert env._reference.controller.params == want
    assert copy.deepcopy(env)._reference.controller.params == want
    env.close()

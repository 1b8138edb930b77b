"""The push-recovery pieces: impulse-sized random pushes, the command action mode, the push
task ids."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from bipedenv.controllers.fast_controllers import COMMANDS

import bipedenv
from bipedenv.envs.base import command_bounds
from bipedenv.envs.pushes import Push, PushGenerator


def _generator(**kwargs: object) -> PushGenerator:
    args = {"schedule": (), "rate": 2.0, "magnitude": (50.0, 150.0), "duration": 0.2,
            "body": "trunk", "random_start": 1.0, **kwargs}
    return PushGenerator(**args)  # type: ignore[arg-type]


def _draws(gen: PushGenerator, seed: int, until: float = 60.0) -> list:
    rng = np.random.default_rng(seed)
    gen.reset(rng)
    out, t = [], 0.0
    while t < until:
        for p in gen.active(t, rng):
            if not out or out[-1] is not p:
                out.append(p)
        t += 0.01
    return out


def test_sagittal_pushes_are_drawn_as_before() -> None:
    """The default direction keeps the original draws: exponential gap, angle, magnitude."""
    pushes = _draws(_generator(), seed=5, until=20.0)
    rng = np.random.default_rng(5)
    after = 1.0
    for p in pushes:
        t = after + rng.exponential(0.5)
        angle = rng.uniform(-math.pi, math.pi)
        size = rng.uniform(50.0, 150.0)
        assert p.time == t
        assert p.force == (size * math.cos(angle), size * math.sin(angle))
        after = t + 0.2
    assert len(pushes) > 20


@pytest.mark.parametrize("direction", ["horizontal", "forward", "backward"])
def test_impulse_sized_horizontal_pushes(direction: str) -> None:
    pushes = _draws(_generator(impulse=(10.0, 40.0), direction=direction, duration=0.1,
                               random_end=30.0), seed=2)
    assert len(pushes) > 20
    for p in pushes:
        assert p.force[1] == 0.0 and p.duration == 0.1
        assert 10.0 - 1e-9 <= abs(p.force[0]) * p.duration <= 40.0 + 1e-9  # impulse in N s
        assert 1.0 <= p.time <= 30.0  # none starts after push_end
    signs = {math.copysign(1.0, p.force[0]) for p in pushes}
    assert signs == {"horizontal": {1.0, -1.0}, "forward": {1.0}, "backward": {-1.0}}[direction]


def test_push_arguments_are_checked() -> None:
    with pytest.raises(ValueError, match="push_direction"):
        gym.make("BTSLIPWalker-v0", push_direction="sideways")
    with pytest.raises(ValueError, match="push_end"):
        gym.make("BTSLIPWalker-v0", push_rate=1.0, push_start=2.0, push_end=1.0)
    with pytest.raises(ValueError, match="push_impulse_range"):
        gym.make("BTSLIPWalker-v0", push_impulse_range=(5.0, 1.0))
    with pytest.raises(ValueError, match="fall_penalty"):
        gym.make("BTSLIPWalker-v0", fall_penalty=-1.0)


def test_env_pushes_deliver_the_drawn_impulse() -> None:
    env = gym.make("BTSLIPWalker-v0", push_rate=1.0, push_start=0.5, push_duration=0.1,
                   push_direction="backward", push_impulse_range=(20.0, 20.0))
    env.reset(seed=0)
    impulse = 0.0
    for _ in range(400):
        _, _, terminated, _, info = env.step(np.zeros(6))
        impulse += info["push_force"][0] * 0.01  # the policy step's last force x dt
        if terminated:
            break
    # every push (0.1 s = 10 policy steps of 10 ms) delivers -20 N s
    count = round(abs(impulse) / 20.0)
    assert impulse < 0 and count >= 1 and abs(impulse) == pytest.approx(20.0 * count, abs=1e-6)


@pytest.mark.parametrize("robot", ["seven_link", "five_link"])
def test_zero_command_is_the_reference_bit_for_bit(robot: str) -> None:
    kwargs = {"robot": robot, "terrain": "rough", "push_rate": 1.0, "push_start": 0.5,
              "max_episode_steps": 150}
    a = gym.make("BTSLIPWalker-v0", action_mode="command", **kwargs)
    b = gym.make("BTSLIPWalker-v0", action_mode="residual", **kwargs)
    oa, _ = a.reset(seed=8)
    ob, _ = b.reset(seed=8)
    np.testing.assert_array_equal(oa, ob)
    resets = 0
    for _ in range(400):
        ra = a.step(np.zeros(a.action_space.shape))
        rb = b.step(np.zeros(b.action_space.shape))
        np.testing.assert_array_equal(ra[0], rb[0])
        assert ra[1:4] == rb[1:4]
        if ra[2] or ra[3]:
            resets += 1
            np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
    assert resets >= 2


def test_command_action_offsets_the_documented_settings() -> None:
    env = gym.make("BTSLIPWalker-v0", action_mode="command")
    base = env.unwrapped
    assert env.action_space.shape == (len(COMMANDS),)
    env.reset(seed=0)
    params = base._reference.controller.impl.kernel_params
    slots = base._reference.controller.impl.command_slots
    nominal = params[slots].copy()
    p = base._reference.controller.impl.params
    np.testing.assert_array_equal(nominal, [p.mu, p.pitch_ref, p.k, p.rest_length,
                                            p.fsm.min_swing_time])
    action = np.array([1.0, -1.0, 0.5, -0.25, 3.0])  # the last is clipped to 1
    obs_zero = gym.make("BTSLIPWalker-v0", action_mode="command")
    obs_zero.reset(seed=0)
    o1, *_ = env.step(action)
    o0, *_ = obs_zero.step(np.zeros(5))
    bounds = command_bounds(nominal)
    np.testing.assert_array_equal(params[slots],
                                  nominal + bounds * np.array([1.0, -1.0, 0.5, -0.25, 1.0]))
    assert bounds[2] == 0.25 * p.k and bounds[3] == 0.05 * p.rest_length
    assert not np.array_equal(o1, o0)  # the commands changed the torques
    env.reset(seed=1)  # a new episode starts on the nominal commands
    np.testing.assert_array_equal(params[slots], nominal)


def test_command_mode_needs_the_compiled_reference() -> None:
    with pytest.raises(ValueError, match="mapping='jt'"):
        gym.make("BTSLIPWalker-v0", action_mode="command", mapping="osc")
    with pytest.raises(ValueError, match="reference_in_loop=False"):
        gym.make("BTSLIPWalker-v0", action_mode="command", reference_in_loop=False)


def test_push_task_ids() -> None:
    for env_id, robot in (("BTSLIPWalkerPush-v0", "seven_link"),
                          ("BTSLIPWalker5LinkPush-v0", "five_link")):
        spec = gym.spec(env_id)
        kwargs = bipedenv.ENV_IDS[env_id]
        assert spec.max_episode_steps == bipedenv.EPISODE_STEPS[env_id]
        seconds = spec.max_episode_steps * 0.01
        # recovery time after the last push can start and end
        assert seconds - (kwargs["push_end"] + kwargs["push_duration"]) >= 3.0
        env = gym.make(env_id)
        assert env.unwrapped.robot == robot and env.unwrapped.terrain.is_random
        env.close()


def test_set_pushes_mid_episode_is_the_env_built_with_them() -> None:
    push = Push(time=0.6, force=(-80.0, 0.0), duration=0.2)
    a = gym.make("BTSLIPWalker5Link-v0", pushes=[push])
    b = gym.make("BTSLIPWalker5Link-v0")
    np.testing.assert_array_equal(a.reset(seed=3)[0], b.reset(seed=3)[0])
    for _ in range(30):  # 0.3 s unpushed, then the schedule changes
        np.testing.assert_array_equal(a.step(np.zeros(4))[0], b.step(np.zeros(4))[0])
    assert b.unwrapped.pushes == ()
    b.unwrapped.set_pushes([{"time": 0.6, "force": [-80.0, 0.0], "duration": 0.2}])
    assert b.unwrapped.pushes == (push,)
    pushed = 0
    for _ in range(60):
        ra = a.step(np.zeros(4))
        rb = b.step(np.zeros(4))
        np.testing.assert_array_equal(ra[0], rb[0])
        np.testing.assert_array_equal(ra[4]["push_force"], rb[4]["push_force"])
        pushed += bool(rb[4]["push_force"][0] != 0.0)
    assert pushed == 20  # 0.2 s of 10 ms policy steps
    b.unwrapped.set_pushes([])
    assert b.unwrapped.pushes == ()


def test_set_pushes_checks_its_argument() -> None:
    env = gym.make("BTSLIPWalker5Link-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"push body.*'left_shin'.*trunk"):
        env.unwrapped.set_pushes([Push(time=1.0, force=(10.0, 0.0), body="left_shin")])
    with pytest.raises(TypeError, match="pushes must be a list"):
        env.unwrapped.set_pushes(Push(time=1.0, force=(10.0, 0.0)))  # type: ignore[arg-type]

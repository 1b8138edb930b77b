"""The compiled policy-step loop (bipedenv.steploop) against the Python loop it replaces."""

from __future__ import annotations

import copy
import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bipedenv  # noqa: F401  (registers the ids)
from bipedenv import steploop

pytestmark = pytest.mark.skipif(not steploop.AVAILABLE, reason="compiled step loop unavailable")

CASES = [
    {},
    {"robot": "five_link"},
    {"action_mode": "torque", "reference_in_loop": True},
    {"terrain": "rough", "push_rate": 1.5, "push_start": 0.2},
    {"action_mode": "torque", "push_rate": 2.0, "push_start": 0.1},
    {"robot": "five_link", "terrain": "rough", "push_rate": 1.5, "push_start": 0.2,
     "action_mode": "torque", "reference_in_loop": True},
]


def _rollout(kwargs: dict, compiled: bool, steps: int = 300) -> list[np.ndarray]:
    env = gym.make("BTSLIPWalker-v0", **kwargs)
    if not compiled:
        env.unwrapped._step_loop = None
    assert (env.unwrapped._step_loop is not None) == compiled
    obs, _ = env.reset(seed=5)
    rng = np.random.default_rng(1)
    out = [obs]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-0.4, 0.4, env.action_space.shape))
        out.append(np.concatenate([obs, [reward, terminated, truncated],
                                   info["reference_torques"], info["push_force"]]))
        if terminated or truncated:
            out.append(env.reset()[0])
    env.close()
    return out


@pytest.mark.parametrize("kwargs", CASES, ids=lambda k: ",".join(f"{a}={b}" for a, b in
                                                                  k.items()) or "default")
def test_compiled_loop_is_bit_identical_to_the_python_loop(kwargs: dict) -> None:
    fast, slow = _rollout(kwargs, True), _rollout(kwargs, False)
    assert len(fast) == len(slow)
    for a, b in zip(fast, slow, strict=True):
        np.testing.assert_array_equal(a, b)


def test_time_view_is_data_time() -> None:
    model = mujoco.MjModel.from_xml_string("<mujoco><worldbody/></mujoco>")
    data = mujoco.MjData(model)
    view = steploop.time_view(data)
    data.time = 1.25
    assert view[0] == 1.25
    view[0] = 2.5
    assert data.time == 2.5


def test_osc_mapping_keeps_the_python_loop() -> None:
    env = gym.make("BTSLIPWalker-v0", mapping="osc")
    assert env.unwrapped._step_loop is None
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape))


def test_copies_rebind_the_loop_to_their_own_data() -> None:
    """A deep copy or unpickled env steps its own MjData, never the original's."""
    env = gym.make("BTSLIPWalker-v0").unwrapped
    env.reset(seed=2)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    qpos = env.data.qpos.copy()
    for twin in (copy.deepcopy(env), pickle.loads(pickle.dumps(env))):
        twin.reset(seed=7)
        twin.step(np.zeros(twin.action_space.shape))
        np.testing.assert_array_equal(env.data.qpos, qpos)  # the original did not move


def test_contact_views_are_the_contact_list() -> None:
    """The mjData offsets found at import: ncon, and each contact's geoms read by address."""
    if not steploop.CONTACTS_AVAILABLE:
        pytest.skip("contact layout not found")
    from numba import njit

    @njit
    def geoms(ptr: int, n: int, stride: int, off: int) -> np.ndarray:
        out = np.empty((n, 2), dtype=np.int64)
        for c in range(n):
            out[c, 0] = steploop.load_i32(ptr + c * stride + off)
            out[c, 1] = steploop.load_i32(ptr + c * stride + off + 4)
        return out

    env = gym.make("BTSLIPWalker-v0", terrain="rough").unwrapped
    env.reset(seed=0)
    seen = set()
    for _ in range(60):
        env.step(np.zeros(env.action_space.shape))
        data = env.data
        ncon, ptr, stride, off = steploop.contact_views(data)
        assert ncon[0] == data.ncon
        seen.add(data.ncon)
        np.testing.assert_array_equal(geoms(int(ptr[0]), int(ncon[0]), stride, off),
                                      data.contact.geom)
    assert len(seen) > 1  # the count changed over the walk


def test_c_function_is_libms() -> None:
    from numba import njit

    @njit
    def call(fn_exp: int, fn_pow: int, x: float) -> tuple[float, float]:
        return steploop.call_d_d(fn_exp, x), steploop.call_dd_d(fn_pow, x, 2.0)

    rng = np.random.default_rng(0)
    for x in rng.normal(size=200) * 3:
        e, p = call(steploop.c_function("exp"), steploop.c_function("pow"), float(x))
        assert e == math.exp(float(x)) and p == float(x) ** 2

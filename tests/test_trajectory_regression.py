"""Trajectory regression: every env id and controller path hashed bit for bit (issue 13).

Refactors of the controllers (one law instead of a Python and a numba copy, one FSM) must not
change a single bit of what the envs produce: PPO models trained on the old code must evaluate
identically on the new one. Each case runs seeded random actions (with resets on episode end)
and hashes, with sha256 over the raw float64 / float32 bytes, the observation, reward,
terminated, truncated, ``info["fall"]``, the applied reference torques and ``qpos``/``qvel``.
The controller cases drive :class:`ReferenceController` ("python" and "fast", the parameter
variants that take the laws' other branches) directly, with random torques on top, and hash
the controls and every logged internal.

The hashes in ``tests/data/trajectory_hashes.json`` are kept per platform: float arithmetic
is only reproducible on the same platform (CPU features, libm, MuJoCo build), so each set is
filed under its platform's canary (``platform_canary.py``: passive MuJoCo steps, no
controller). The first set was recorded at the commit before the refactor; a later platform's
set was recorded on code whose hashes matched that first set on the first platform. On a
platform with no set the test skips instead of failing. Record this platform's set (for a new
platform, or for an intended change of behaviour, saying so in the commit) with ``python
tests/test_trajectory_regression.py --record``; an intended change must re-record every
platform's set or drop the ones it cannot.
"""

from __future__ import annotations

import json
import sys
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from bipedenv.controllers.five_link import FiveLinkParams
from bipedenv.controllers.reference import ReferenceController, set_initial_state
from bipedenv.controllers.seven_link import SevenLinkParams
from platform_canary import Hash, platform_canary

import bipedenv  # noqa: F401  (registers the env ids)
from bipedenv import ENV_IDS
from bipedenv.models import build_model
from bipedenv.terrain import thesis_terrain

DATA = Path(__file__).parent / "data" / "trajectory_hashes.json"
ENV_STEPS = 200  # policy steps per env case (2 s at 100 Hz; random actions fall and reset)
OSC_STEPS = 60  # the OSC mapping's dense solves cost ~10x the compiled step
CONTROLLER_STEPS = 2000  # physics steps per controller case (2 s: touchdowns, the patch)

# (name, env id, extra kwargs): every registered id in its default (residual) mode, and on
# one id per robot the other action modes, the reference kept in the loop in torque mode and
# the OSC mapping (the env's Python physics loop with the Python controller).
ENV_CASES: list[tuple[str, str, dict[str, Any]]] = [(i, i, {}) for i in ENV_IDS]
for _robot, _id in (("five_link", "BTSLIPWalker5Link-v0"), ("seven_link", "BTSLIPWalker7Link-v0")):
    ENV_CASES += [
        (f"{_id}:torque", _id, {"action_mode": "torque"}),
        (f"{_id}:torque-ref", _id, {"action_mode": "torque", "reference_in_loop": True}),
        (f"{_id}:command", _id, {"action_mode": "command"}),
        (f"{_id}:osc", _id, {"mapping": "osc"}),  # dense solves: shorter (OSC_STEPS)
    ]
ENV_CASES += [
    ("BTSLIPWalkerPush-v0:command", "BTSLIPWalkerPush-v0", {"action_mode": "command"}),
    ("BTSLIPWalker5LinkPush-v0:command", "BTSLIPWalker5LinkPush-v0", {"action_mode": "command"}),
]

# Parameter sets that take the laws' other branches (friction cone off/on, no clearance or
# ramp, a binding friction cone and stance preload); each was checked to change the hash.
PARAMS: dict[str, list[tuple[str, Any]]] = {
    "five_link": [("default", None), ("no-friction", FiveLinkParams(friction=None)),
                  ("no-clearance-ramp", FiveLinkParams(swing_clearance=0.0,
                                                       rest_ramp_time=0.0))],
    "seven_link": [("default", None),
                   ("friction-preload", SevenLinkParams(friction=0.3, stance_preload=0.03))],
}
CONTROLLER_CASES: list[tuple[str, str, Any, bool, str]] = []
for _robot, _variants in PARAMS.items():
    for _impl in ("python", "fast"):
        for _vname, _params in _variants:
            CONTROLLER_CASES.append((f"{_robot}:{_impl}:{_vname}", _robot, _params, False, _impl))
        CONTROLLER_CASES.append((f"{_robot}:{_impl}:thesis-terrain", _robot, None, True, _impl))


def run_env_case(env_id: str, kwargs: dict[str, Any], steps: int = ENV_STEPS) -> str:
    env = gym.make(env_id, **kwargs)
    try:
        rng = np.random.default_rng(1234)
        h = Hash()
        obs, _ = env.reset(seed=7)
        h.add(obs)
        shape = env.action_space.shape
        base = env.unwrapped
        episode = 0
        for _ in range(steps):
            # small random actions: the reference (modes with it) walks some of the time
            action = (0.3 * rng.uniform(-1.0, 1.0, shape)).astype(np.float32)
            obs, reward, terminated, truncated, info = env.step(action)
            for value in (obs, float(reward), terminated, truncated, info["fall"],
                          info["reference_torques"], base.data.qpos, base.data.qvel):
                h.add(value)
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset(seed=7 + episode)
                h.add(obs)
        return h.hexdigest()
    finally:
        env.close()


def _add_state(h: Hash, state: Any) -> None:
    for f in fields(state):
        value = getattr(state, f.name)
        if f.name == "legs":
            for side in sorted(value):
                leg = value[side]
                for g in fields(leg):
                    h.add(str(getattr(leg, g.name)) if g.name in ("mode", "foot")
                          else getattr(leg, g.name))
        else:
            h.add(value)


def run_controller_case(robot: str, params: Any, rough: bool, implementation: str,
                        steps: int = CONTROLLER_STEPS) -> str:
    """Closed loop of ``ReferenceController`` alone, random torques on top of its controls."""
    # the thesis patch from 0.3 m ahead of the start: reached within the run
    terrain = replace(thesis_terrain(robot), start=0.3) if rough else None
    model = build_model(robot, terrain).model
    data = mujoco.MjData(model)
    set_initial_state(model, data, robot, np.random.default_rng(3))
    controller = ReferenceController(model, robot, params, implementation=implementation)
    assert controller.implementation == implementation
    rng = np.random.default_rng(5)
    h = Hash()
    for i in range(steps):
        mujoco.mj_step1(model, data)
        ctrl = controller(model, data)
        h.add(ctrl)
        if i % 10 == 0:
            _add_state(h, controller.state)
        data.ctrl[:] = ctrl + 3.0 * rng.standard_normal(model.nu)
        mujoco.mj_step2(model, data)
    h.add(data.qpos)
    h.add(data.qvel)
    return h.hexdigest()


def record() -> dict[str, Any]:
    return {
        "env": {name: run_env_case(env_id, kw, OSC_STEPS if kw.get("mapping") == "osc"
                                   else ENV_STEPS) for name, env_id, kw in ENV_CASES},
        "controller": {name: run_controller_case(robot, params, rough, impl)
                       for name, robot, params, rough, impl in CONTROLLER_CASES},
    }


def stored_platforms() -> dict[str, dict[str, Any]]:
    return json.loads(DATA.read_text())["platforms"]


@pytest.fixture(scope="module")
def recorded() -> dict[str, Any]:
    stored = stored_platforms().get(platform_canary())
    if stored is None:
        pytest.skip("no trajectory hashes recorded for this platform's float arithmetic "
                    "(canary hash): record them with --record on unchanged code")
    return stored


@pytest.mark.parametrize(("name", "env_id", "kwargs"), ENV_CASES, ids=[c[0] for c in ENV_CASES])
def test_env_trajectories_are_bit_identical(recorded: dict[str, Any], name: str, env_id: str,
                                            kwargs: dict[str, Any]) -> None:
    steps = OSC_STEPS if kwargs.get("mapping") == "osc" else ENV_STEPS
    assert run_env_case(env_id, kwargs, steps) == recorded["env"][name]


@pytest.mark.parametrize(("name", "robot", "params", "rough", "implementation"),
                         CONTROLLER_CASES, ids=[c[0] for c in CONTROLLER_CASES])
def test_controller_outputs_are_bit_identical(recorded: dict[str, Any], name: str, robot: str,
                                              params: Any, rough: bool,
                                              implementation: str) -> None:
    assert run_controller_case(robot, params, rough, implementation) == recorded["controller"][name]


def test_every_registered_id_is_covered() -> None:
    assert set(ENV_IDS) <= {env_id for _, env_id, _ in ENV_CASES}
    assert stored_platforms(), "no platform's hashes are recorded"
    for stored in stored_platforms().values():
        assert set(stored["env"]) == {c[0] for c in ENV_CASES}
        assert set(stored["controller"]) == {c[0] for c in CONTROLLER_CASES}


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_trajectory_regression.py --record")
    platforms = stored_platforms() if DATA.exists() else {}
    platforms[platform_canary()] = record()
    DATA.parent.mkdir(exist_ok=True)
    DATA.write_text(json.dumps({"platforms": platforms}, indent=1, sort_keys=True) + "\n")
    print(f"wrote this platform's hashes to {DATA} ({len(platforms)} platform(s))")

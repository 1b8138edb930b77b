"""bipedenv: MuJoCo Gymnasium environments for planar bipedal walking.

Importing the package registers the environments (see docs/envs.md), so
``gymnasium.make("BTSLIPWalker-v0")`` works after ``import bipedenv`` and
``gymnasium.make("bipedenv:BTSLIPWalker-v0")`` works without it.
"""

from __future__ import annotations

import ctypes.util
import os

__version__ = "0.1.0"

# Headless by default: without a display, render offscreen through EGL, or OSMesa where no EGL
# library is installed. Must happen before mujoco is first imported; a user's choice wins.
if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl" if ctypes.util.find_library("EGL") else "osmesa")

from gymnasium.envs.registration import register, registry  # noqa: E402

# 20 s episodes at the default 100 Hz policy rate (frame_skip 10). The step limit is counted in
# env steps: with another frame_skip pass max_episode_steps to gymnasium.make as well.
MAX_EPISODE_STEPS = 2000
_ENTRY_POINT = "bipedenv.envs.btslip_walker:BTSLIPWalkerEnv"
# gymnasium.make_vec builds the native batched env (bipedenv.vector) by default.
_VECTOR_ENTRY_POINT = "bipedenv.vector:make_vector_env"
# Push recovery (docs/envs.md): rough 2 cm ground redrawn at every reset, horizontal pushes at
# random times (0.5 per second from 1 s, none starting after 6.8 s, so >= 3 s to recover in the
# 10 s episode), impulses per robot sized so the reference survives 20-60 % of the episodes
# (measured there); a fall penalty and a small action-rate cost.
_PUSH_TASK: dict[str, object] = {
    "terrain": "rough", "terrain_kwargs": {"amplitude": 0.02}, "push_rate": 0.5,
    "push_start": 1.0, "push_end": 6.8, "push_duration": 0.2, "push_direction": "horizontal",
    "fall_penalty": 50.0, "action_rate_cost_weight": 0.05,
}
# id -> preset keyword arguments
ENV_IDS: dict[str, dict[str, object]] = {
    "BTSLIPWalker-v0": {},
    "BTSLIPWalker7Link-v0": {"robot": "seven_link"},
    "BTSLIPWalker5Link-v0": {"robot": "five_link"},
    "BTSLIPWalkerRough-v0": {"robot": "seven_link", "terrain": "rough"},
    "BTSLIPWalkerThesis-v0": {"robot": "seven_link", "terrain": "thesis"},
    "BTSLIPWalker5LinkThesis-v0": {"robot": "five_link", "terrain": "thesis",
                                   "terrain_kwargs": {"amplitude": 0.05}},
    "BTSLIPWalkerPush-v0": {**_PUSH_TASK, "robot": "seven_link",
                            "push_impulse_range": (8.0, 30.0)},
    "BTSLIPWalker5LinkPush-v0": {**_PUSH_TASK, "robot": "five_link",
                                 "push_impulse_range": (3.0, 10.0)},
}
# Episode length of each id in env steps (gymnasium's max_episode_steps): 20 s, the push
# tasks 10 s.
EPISODE_STEPS: dict[str, int] = {
    env_id: 1000 if env_id.endswith("Push-v0") else MAX_EPISODE_STEPS for env_id in ENV_IDS}


def _register() -> None:
    for env_id, kwargs in ENV_IDS.items():
        if env_id not in registry:  # the "bipedenv:" prefix re-imports this module
            register(id=env_id, entry_point=_ENTRY_POINT,
                     max_episode_steps=EPISODE_STEPS[env_id], kwargs=kwargs,
                     vector_entry_point=_VECTOR_ENTRY_POINT)


_register()

"""The platform's float arithmetic, as one hash (shared by the bit-for-bit regression tests).

Float results are only reproducible on the same platform (CPU features, libm, MuJoCo build):
numpy and torch pick their vector kernels by CPU, so the same code gives observations and
policy outputs that differ in about the 9th digit on another CPU, and a walking robot's chaos
grows that to centimetres within seconds. Records that hold bit-exact floats are therefore
keyed by :func:`platform_canary` (passive MuJoCo steps and numpy's vectorised libm).
"""

from __future__ import annotations

import functools
import hashlib
from typing import Any

import mujoco
import numpy as np
from bipedenv.controllers.reference import set_initial_state

from bipedenv.models import build_model
from bipedenv.terrain import thesis_terrain


class Hash:
    """sha256 over values' raw bytes (arrays, floats, strings, bools, None), type-tagged."""

    def __init__(self) -> None:
        self._h = hashlib.sha256()

    def add(self, value: Any) -> None:
        if isinstance(value, str):
            self._h.update(b"s" + value.encode())
        elif isinstance(value, np.ndarray):
            self._h.update(np.ascontiguousarray(value).tobytes())
        elif isinstance(value, bool | np.bool_):
            self._h.update(b"T" if value else b"F")
        elif value is None:
            self._h.update(b"N")
        else:
            self._h.update(np.float64(value).tobytes())

    def hexdigest(self) -> str:
        return self._h.hexdigest()


@functools.cache  # one per process: several test modules key their records by it
def platform_canary() -> str:
    """Passive MuJoCo steps of both robots (random controls, no controller) and a few libm
    calls: the platform's arithmetic, which bit-exact records depend on."""
    h = Hash()
    rng = np.random.default_rng(0)
    for robot in ("five_link", "seven_link"):
        model = build_model(robot, thesis_terrain(robot)).model
        data = mujoco.MjData(model)
        set_initial_state(model, data, robot, np.random.default_rng(1))
        for _ in range(300):
            data.ctrl[:] = 5.0 * rng.standard_normal(model.nu)
            mujoco.mj_step(model, data)
        h.add(data.qpos)
        h.add(data.qvel)
        h.add(float(np.sin(data.qpos).sum() + np.arctan2(data.qvel, 1.0 + data.qpos[:1]).sum()))
    return h.hexdigest()

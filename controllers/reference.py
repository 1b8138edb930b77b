"""``ReferenceController``: one front for the 5-link and 7-link reference controllers.

Both robots' controllers share a call shape: ``Controller(model, params=None, mapping="jt")``,
``reset()`` and ``controller(model, data) -> ctrl`` (actuator controls, clipped to the ctrl
ranges), with their logged internals in ``controller.state``
(:class:`~controllers.laws.ControllerState`: FSM mode per leg, desired GRF, virtual leg length and
angle, touchdown angle, stance side). Each robot's module also has
``set_initial_state(model, data, rng, ...)`` placing the robot mid-stride on a nominal gait.
The 7-link module is imported on first use, so the 5-link works without it.

``implementation``: ``"fast"`` (default) runs the per-step laws as one numba kernel
(:mod:`controllers.fast_controllers`, about a third of a ``mj_step``; docs/performance.md);
``"python"`` is the straightforward scalar-Python reference of the same laws. The OSC mapping
exists in Python only, so ``mapping="osc"`` always uses it.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from types import ModuleType
from typing import Any

import mujoco
import numpy as np

from bipedenv.robots import ROBOTS as REGISTERED_ROBOTS
from bipedenv.robots import robot_info

from .laws import ControllerState
from .mapping import MAPPINGS, check_mapping

__all__ = ["IMPLEMENTATIONS", "MAPPINGS", "ROBOTS", "ReferenceController", "default_params",
           "params_with", "set_initial_state"]

# Alphabetical, not the registry's order: the order fast_bench and the reference benchmark's
# --robot choices have always listed them in.
ROBOTS: tuple[str, ...] = tuple(sorted(REGISTERED_ROBOTS))
IMPLEMENTATIONS: tuple[str, ...] = ("fast", "python")


def _module(robot: str) -> ModuleType:
    # the registry names the module; imported on first use (the 7-link's is not needed for the
    # 5-link)
    return importlib.import_module(f"{__package__}.{robot_info(robot).controller_module}")


def default_params(robot: str) -> Any:
    """The robot's default (thesis-based) parameter dataclass instance."""
    return getattr(_module(robot), robot_info(robot).params_class)()


def params_with(robot: str, overrides: Mapping[str, Any]) -> Any:
    """The robot's default parameters with the fields in ``overrides`` replaced (a nested
    dataclass field, e.g. the 7-link's ``fsm``, by a mapping of its own fields), so that
    parameters can be given as JSON: ``{"mu": 0.5, "fsm": {"backward_steps": true}}``. Each
    dataclass checks its values; an unknown name raises ``ValueError`` listing the valid ones."""
    return _replaced(default_params(robot), overrides, "reference_params")


def _replaced(params: Any, overrides: Mapping[str, Any], where: str) -> Any:
    if not isinstance(overrides, Mapping):
        raise TypeError(f"{where} must be a mapping of field names to values, got "
                        f"{overrides!r}")
    names = [f.name for f in dataclasses.fields(params)]
    changes: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in names:
            raise ValueError(f"{where}: unknown field {key!r} of {type(params).__name__}; "
                             f"valid: {names}")
        current = getattr(params, key)
        if dataclasses.is_dataclass(current) and not isinstance(value, type(current)):
            value = _replaced(current, value, f"{where}.{key}")
        changes[key] = value
    return dataclasses.replace(params, **changes)


def set_initial_state(model: mujoco.MjModel, data: mujoco.MjData, robot: str,
                      rng: np.random.Generator, **kwargs: Any) -> str:
    """Dispatch to ``<robot module>.set_initial_state``; returns the stance side."""
    return str(_module(robot).set_initial_state(model, data, rng, **kwargs))


class ReferenceController:
    """The thesis's hierarchical controller for ``robot`` ("five_link" or "seven_link").

    ``params``: the robot's parameter dataclass (None: defaults); ``mapping``: "jt" or "osc";
    ``implementation``: "fast" (numba kernel; "osc" falls back to "python") or "python". The
    one in use is :attr:`implementation`.
    """

    def __init__(self, model: mujoco.MjModel, robot: str, params: Any = None,
                 mapping: str = "jt", implementation: str = "fast") -> None:
        module = _module(robot)
        check_mapping(mapping)
        if implementation not in IMPLEMENTATIONS:
            raise ValueError(f"unknown implementation {implementation!r}; "
                             f"valid choices: {list(IMPLEMENTATIONS)}")
        if implementation == "fast" and mapping == "osc":
            implementation = "python"  # OSC's dense solves are numpy; only JT is compiled
        if implementation == "fast":
            # imported on first use: numba costs ~0.5 s to import
            fast = importlib.import_module(f"{__package__}.fast_controllers")
            cls = getattr(fast, robot_info(robot).fast_class)
        else:
            cls = getattr(module, robot_info(robot).controller_class)
        self.robot = robot
        self.mapping = mapping
        self.implementation = implementation
        self.impl = cls(model, params, mapping)

    @property
    def params(self) -> Any:
        return self.impl.params

    @property
    def state(self) -> ControllerState:
        return self.impl.state

    def reset(self) -> None:
        self.impl.reset()

    def leg_modes(self) -> tuple[str, ...]:
        """Each leg's mode after the latest call, left then right, as strings (``str`` of the
        logged ``state.legs[side].mode``). The fast implementation reads it from the kernel's
        buffers without refreshing the whole :attr:`state` (an env reads it every step)."""
        cheap = getattr(self.impl, "leg_modes", None)
        if cheap is not None:
            return tuple(cheap())
        legs = self.impl.state.legs
        return tuple(str(legs[side].mode) for side in ("left", "right"))

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        return self.impl(model, data)

"""The reference controller as the envs use it: torques at every physics step, FSM phases, the
nominal-gait starting state.

A thin adapter over :class:`bipedenv.controllers.reference.ReferenceController` so the env
never reaches into a controller's internals beyond its logged ``state``.
"""

from __future__ import annotations

import copy
from typing import Any

import mujoco
import numpy as np

from bipedenv.controllers.reference import ReferenceController, set_initial_state
from bipedenv.models import BipedModel
from bipedenv.robots import ROBOTS, robot_info

__all__ = ["ACTION_MODES", "PHASES", "REFERENCE_MODES", "Reference", "phase_names"]

# torque: raw torques; residual: an offset on the reference's torques; command: offsets on the
# reference's commands (bipedenv.controllers.fast_controllers.COMMANDS), its torques applied.
ACTION_MODES: tuple[str, ...] = ("torque", "residual", "command")
# The modes whose applied torques are the reference's (plus the residual): it runs in the loop.
REFERENCE_MODES: tuple[str, ...] = ("residual", "command")
# Leg modes of each robot's controller, in gait-cycle order (the one-hot order in observations):
# the registry's (bipedenv.robots).
PHASES: dict[str, tuple[str, ...]] = {r: robot_info(r).leg_modes for r in ROBOTS}


def phase_names(robot: str) -> tuple[str, ...]:
    """The leg modes of ``robot``'s controller, in gait-cycle order."""
    return robot_info(robot).leg_modes


class Reference:
    """The reference controller of ``biped``: ``compute`` at every physics step, ``phases``."""

    def __init__(self, biped: BipedModel, params: Any = None, mapping: str = "jt") -> None:
        self.biped = biped
        self.sides = biped.info.sides
        self.controller = ReferenceController(biped.model, biped.robot, params, mapping)
        # The implementation's own call: compute runs at every physics step, one layer less.
        self._call = self.controller.impl
        self._phases: tuple[str, ...] = ()

    def set_initial_state(self, model: mujoco.MjModel, data: mujoco.MjData,
                          rng: np.random.Generator) -> str:
        """Mid-stride start on the nominal gait, on the ground under the hip."""
        ground = float(self.biped.height_at(0.0))
        return set_initial_state(model, data, self.biped.robot, rng, ground_height=ground)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """Forget the gait; returns the controls (and sets the phases) the controller would give
        at the current state, from a throwaway copy so the first real call is its first call."""
        self.controller.reset()
        probe = copy.deepcopy(self.controller)
        ctrl = np.array(probe(model, data), dtype=np.float64)
        self._phases = self._read_phases(probe)
        return ctrl

    def compute(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """One controller step; its controls, in the controller's own buffer (valid until the
        next call: no allocation or copy on the per-physics-step path)."""
        self._phases = ()
        return self._call(model, data)

    def restore(self, controller: ReferenceController, phases: tuple[str, ...]) -> None:
        """Go on from ``controller`` (a copy of this reference's, with its gait state) and its
        cached ``phases``: an env copy continues the episode."""
        self.controller = controller
        self._call = controller.impl
        self._phases = phases

    def stepped(self) -> None:
        """The controller was stepped outside :meth:`compute` (the compiled policy-step loop):
        forget the cached phases."""
        self._phases = ()

    def phases(self) -> tuple[str, ...]:
        """Each leg's mode after the latest call (names from :data:`PHASES`)."""
        if not self._phases:
            self._phases = self._read_phases(self.controller)
        return self._phases

    def _read_phases(self, controller: ReferenceController) -> tuple[str, ...]:
        modes = dict(zip(("left", "right"), controller.leg_modes(), strict=True))
        return tuple(modes[s] for s in self.sides)

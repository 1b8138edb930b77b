"""Opt-in domain randomisation: ground friction, link masses, motor strength.

:func:`sample` is a pure function of the nominal parameters, the settings and a generator;
:func:`randomize` applies a draw to a compiled model. Each draw starts from the nominal values
kept by the caller, so repeated resets never compound.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bipedenv.models import MAX_FRICTION, BipedModel
from bipedenv.validation import pair

__all__ = ["DynamicsParams", "Randomization", "nominal_params", "randomize", "sample"]

Range = tuple[float, float]


# Bounds of the scale factors: a body 100x lighter or heavier, a motor 100x weaker or stronger,
# is far outside any randomisation that keeps a walker's controller meaningful.
SCALE_BOUNDS: Range = (0.01, 100.0)


@dataclass(frozen=True)
class Randomization:
    """Ranges to draw from; ``None`` keeps the nominal value.

    ``friction``: ground friction coefficient (absolute). ``mass_scale``: a factor per robot body
    on its mass and inertia. ``motor_strength``: a factor per actuator on its gear, so the same
    command gives a weaker or stronger torque (the action space is unchanged).
    """

    friction: Range | None = None
    mass_scale: Range | None = None
    motor_strength: Range | None = None

    def __post_init__(self) -> None:
        # Checked and stored as float pairs (low <= high: equal bounds fix the value).
        checks = (("friction", "friction_range", (0.0, MAX_FRICTION), True),
                  ("mass_scale", "mass_scale_range", SCALE_BOUNDS, False),
                  ("motor_strength", "motor_strength_range", SCALE_BOUNDS, False))
        for attr, name, (lo, hi), low_open in checks:
            value = pair(name, getattr(self, attr), low=lo, high=hi, low_open=low_open,
                         equal=True, none=True)
            object.__setattr__(self, attr, value)

    @property
    def enabled(self) -> bool:
        return any(r is not None for r in (self.friction, self.mass_scale, self.motor_strength))


@dataclass(frozen=True)
class DynamicsParams:
    """The model parameters randomisation touches."""

    friction: float
    body_mass: np.ndarray
    body_inertia: np.ndarray
    actuator_gear: np.ndarray


def nominal_params(biped: BipedModel) -> DynamicsParams:
    model = biped.model
    return DynamicsParams(
        friction=float(biped.friction),
        body_mass=model.body_mass.copy(),
        body_inertia=model.body_inertia.copy(),
        actuator_gear=model.actuator_gear[:, 0].copy(),
    )


def sample(nominal: DynamicsParams, settings: Randomization,
           rng: np.random.Generator) -> DynamicsParams:
    """Draw dynamics parameters around ``nominal``; the world body (id 0) keeps its mass."""
    friction = nominal.friction
    mass = nominal.body_mass.copy()
    inertia = nominal.body_inertia.copy()
    gear = nominal.actuator_gear.copy()
    if settings.friction is not None:
        friction = float(rng.uniform(*settings.friction))
    if settings.mass_scale is not None:
        scale = rng.uniform(*settings.mass_scale, size=mass.size - 1)
        mass[1:] *= scale
        inertia[1:] *= scale[:, None]  # same density change: inertia scales with mass
    if settings.motor_strength is not None:
        gear *= rng.uniform(*settings.motor_strength, size=gear.size)
    return DynamicsParams(friction=friction, body_mass=mass, body_inertia=inertia,
                          actuator_gear=gear)


def randomize(biped: BipedModel, data: mujoco.MjData, params: DynamicsParams) -> None:
    """Write ``params`` into the compiled model (in place) and refresh derived constants."""
    model = biped.model
    biped.set_friction(params.friction)
    model.body_mass[:] = params.body_mass
    model.body_inertia[:] = params.body_inertia
    model.actuator_gear[:, 0] = params.actuator_gear
    # Subtree masses (used for the CoM) and other constants are derived at compile time.
    mujoco.mj_setConst(model, data)

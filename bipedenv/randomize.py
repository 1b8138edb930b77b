"""Opt-in domain randomisation: ground friction, link masses, motor strength.

:func:`sample` is a pure function of the nominal parameters, the settings and a generator;
:func:`randomize` applies a draw to a compiled model. Each draw starts from the nominal values
kept by the caller, so repeated resets never compound.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bipedenv.models import BipedModel

__all__ = ["DynamicsParams", "Randomization", "nominal_params", "randomize", "sample"]

Range = tuple[float, float]


def _check_range(name: str, bounds: Range | None, positive: bool = True) -> None:
    if bounds is None:
        return
    lo, hi = (float(b) for b in bounds)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi and (lo > 0 or not positive)):
        raise ValueError(f"{name} must be None or (low, high) with 0 < low <= high, got {bounds!r}")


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
        _check_range("friction_range", self.friction)
        _check_range("mass_scale_range", self.mass_scale)
        _check_range("motor_strength_range", self.motor_strength)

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

"""Reward terms of the walking envs: small pure functions of plain numbers.

The env multiplies each term by its weight, logs every weighted term in ``info`` under
``reward_<name>`` and returns their sum, so the terms always add up to the reward.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["alive", "forward_progress", "quadratic_cost", "speed_tracking"]


def forward_progress(x_before: float, x_after: float, dt: float) -> float:
    """Mean forward speed over the step (m/s): Walker2d's forward reward."""
    return (x_after - x_before) / dt


def speed_tracking(speed: float, target: float, tolerance: float) -> float:
    """Gaussian speed-tracking reward in (0, 1]: 1 at ``target``, ``exp(-1)`` at ``±tolerance``.

    Bounded like dm_control's ``tolerance`` so a fast fall is never worth more than walking.
    """
    return math.exp(-(((speed - target) / tolerance) ** 2))


def alive(healthy: bool) -> float:
    """1 while the robot has not fallen."""
    return 1.0 if healthy else 0.0


def quadratic_cost(normalized: np.ndarray) -> float:
    """Mean square of a vector normalised to [-1, 1] (torques / limits, residual actions)."""
    # np.mean's own arithmetic (np.add.reduce over all axes, then / size) without its Python
    # wrapper: bit-identical, a third of the time on this per-policy-step path.
    square = np.square(normalized)
    return float(np.add.reduce(square, axis=None)) / square.size

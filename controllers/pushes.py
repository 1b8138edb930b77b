"""The one external push of the project: a constant sagittal-plane force on a body for a while.

Three users share this class (one field order, one set of checks):

* the envs (:mod:`bipedenv.envs.pushes`, which adds random pushes) apply it through
  ``xfrc_applied`` at the body's centre of mass from ``time`` on;
* the BTSLIP template (:func:`controllers.btslip.simulate`) adds it to the trunk's equations,
  at ``offset`` along the trunk axis;
* the reference benchmark (``baselines/benchmark_reference.py``) applies it per physics step on
  the trunk or the stance foot, from ``time`` or at a gait ``phase``.

It lives here, in the bottom layer, because the template is in this package and nothing in
``controllers/`` imports the envs or gymnasium; its checks are :mod:`bipedenv.validation`'s
(numpy only). A user that has no meaning for ``offset`` or ``phase`` rejects a push that sets
them (the env does).

A push is ``(fx, fz)`` newtons in the world frame (the template's ``(fx, fy)``: its y is up),
e.g. the thesis's trunk push ``(-100, 300) N`` for 0.2 s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bipedenv.validation import ArgumentTypeError, real

__all__ = ["MAX_PUSH_FORCE", "MAX_PUSH_TIME", "Push"]

# Bounds: a 10 kN push is far beyond any perturbation test of a 30-odd kg walker; times are
# episode seconds (a day is far past any episode).
MAX_PUSH_FORCE = 1e4  # N, per component (and for the env's random magnitude)
MAX_PUSH_TIME = 86400.0  # s: push times and durations (and the env's push_start)
MAX_PUSH_OFFSET = 10.0  # m: along the trunk axis, far past any trunk


@dataclass(frozen=True)
class Push:
    """Force ``(fx, fz)`` N on ``body`` during ``[time, time + duration)`` (seconds).

    ``body``: an MJCF body name for the env; ``"trunk"`` or ``"stance_foot"`` for the reference
    benchmark; the template pushes its trunk. ``offset`` (template only): signed distance in m
    along the trunk axis from the CoM to the point of application (0: the CoM, no moment;
    ``-r_h``: the hip). ``phase`` (reference benchmark only): start instead at this fraction of
    a step period after the first touchdown at or after ``time``.
    """

    time: float
    force: tuple[float, float]
    duration: float = 0.2
    body: str = "trunk"
    offset: float = 0.0
    phase: float | None = None

    def __post_init__(self) -> None:
        real("push time", self.time, low=0.0, high=MAX_PUSH_TIME)
        real("push duration", self.duration, low=0.0, high=MAX_PUSH_TIME, low_open=True)
        force = self.force
        if isinstance(force, str | bytes) or not isinstance(force, Sequence | np.ndarray):
            raise ArgumentTypeError(f"push force must be (fx, fz) in N, got {force!r}")
        if len(force) != 2:
            raise ValueError(f"push force must be (fx, fz) in N: two numbers, got {force!r}")
        fx = real("push force fx", force[0], low=-MAX_PUSH_FORCE, high=MAX_PUSH_FORCE)
        fz = real("push force fz", force[1], low=-MAX_PUSH_FORCE, high=MAX_PUSH_FORCE)
        if not isinstance(self.body, str):
            raise ArgumentTypeError(f"push body must be a body name, got {self.body!r}")
        offset = real("push offset", self.offset, low=-MAX_PUSH_OFFSET, high=MAX_PUSH_OFFSET)
        real("push phase", self.phase, low=0.0, high=1.0, none=True)
        object.__setattr__(self, "force", (fx, fz))
        object.__setattr__(self, "offset", offset)

    def active(self, t: float) -> bool:
        return self.time <= t < self.time + self.duration

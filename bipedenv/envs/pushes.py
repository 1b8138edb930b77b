"""External pushes on a body through ``xfrc_applied``: a fixed schedule and random pushes.

A push is a constant world-frame force in the sagittal plane, ``(fx, fz)`` in newtons, on a
named body for a duration. The thesis tests push the trunk, e.g. ``(-100, 300) N`` for 0.2 s.
:class:`Push` is :class:`bipedenv.controllers.pushes.Push` (the template and the reference
benchmark use the same class); the env applies it at the body's centre of mass from its
``time``, so it rejects a push that sets ``offset`` or ``phase``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from bipedenv.controllers.pushes import MAX_PUSH_FORCE, MAX_PUSH_TIME, Push
from bipedenv.validation import ArgumentTypeError, choice, pair, real

__all__ = ["MAX_PUSH_FORCE", "MAX_PUSH_RATE", "MAX_PUSH_TIME", "PUSH_DIRECTIONS", "Push",
           "PushGenerator", "as_push", "as_schedule"]

# 100 pushes per second is far beyond any perturbation test of a 30-odd kg walker (the force
# and time bounds, MAX_PUSH_FORCE and MAX_PUSH_TIME, are bipedenv.controllers.pushes').
MAX_PUSH_RATE = 100.0  # pushes per second
# Directions of random pushes: any in the sagittal plane (uniform angle), or along the walking
# direction only (forward or backward with equal odds), or one of those two.
PUSH_DIRECTIONS: tuple[str, ...] = ("sagittal", "horizontal", "forward", "backward")


def as_push(item: Push | dict) -> Push:
    """A :class:`Push` from itself or from a dict of its fields (as YAML configs give them)."""
    if isinstance(item, Push):
        if item.offset != 0.0 or item.phase is not None:
            raise ValueError(
                f"the env pushes a body's centre of mass from the push's time: offset and phase "
                f"are for the template and the reference benchmark, got {item!r}")
        return item
    if isinstance(item, dict):
        unknown = sorted(set(item) - {"time", "force", "duration", "body"}, key=str)
        if unknown:
            raise ValueError(f"unknown push field(s) {unknown}; valid: time, force, duration, body")
        missing = [k for k in ("time", "force") if k not in item]
        if missing:
            raise ValueError(f"a push dict needs the field(s) {missing} (time, force; optional "
                             f"duration, body), got {item!r}")
        return Push(**item)
    raise ArgumentTypeError(f"a push must be a Push or a dict, got {item!r}")


def as_schedule(pushes: Sequence[Push | dict]) -> tuple[Push, ...]:
    """An env's explicit push schedule from a list of :class:`Push` or dicts (the constructor's
    ``pushes`` and ``BipedEnv.set_pushes``)."""
    if isinstance(pushes, str | bytes | dict) or not isinstance(pushes, Sequence):
        raise ArgumentTypeError(
            f"pushes must be a list of Push or dicts {{time, force, duration, body}}, got "
            f"{pushes!r}")
    return tuple(as_push(p) for p in pushes)


class PushGenerator:
    """The pushes of one episode: the fixed schedule plus Poisson-timed random pushes.

    Random pushes arrive at ``rate`` per second (after ``random_start`` seconds, one at a time,
    none starting after ``random_end`` when it is set), with magnitude uniform in ``magnitude``
    newtons (or, with ``impulse`` set, an impulse uniform in ``impulse`` N s delivered over the
    duration: force = impulse / duration), a direction from ``direction`` (:data:`
    PUSH_DIRECTIONS`) and the given duration, on ``body``.
    """

    def __init__(
        self,
        schedule: Sequence[Push],
        rate: float,
        magnitude: tuple[float, float],
        duration: float,
        body: str,
        random_start: float,
        impulse: tuple[float, float] | None = None,
        random_end: float | None = None,
        direction: str = "sagittal",
    ) -> None:
        # All checked here, at construction: a bad value must not surface at a later reset.
        rate = real("push_rate", rate, low=0.0, high=MAX_PUSH_RATE)
        lo, hi = pair("push_magnitude_range", magnitude, low=0.0, high=MAX_PUSH_FORCE,
                      equal=True)  # equal bounds: a fixed push size
        duration = real("push_duration", duration, low=0.0, high=MAX_PUSH_TIME, low_open=True)
        random_start = real("push_start", random_start, low=0.0, high=MAX_PUSH_TIME)
        random_end = real("push_end", random_end, low=random_start, high=MAX_PUSH_TIME,
                          none=True)
        if impulse is not None:
            impulse = pair("push_impulse_range", impulse, low=0.0,
                           high=MAX_PUSH_FORCE * duration, equal=True)
        choice("push_direction", direction, PUSH_DIRECTIONS)
        if not isinstance(body, str):
            raise ArgumentTypeError(f"push_body must be a body name, got {body!r}")
        if isinstance(schedule, str | bytes | dict) or not isinstance(schedule, Sequence):
            raise ArgumentTypeError(
                f"pushes must be a list of Push or dicts, got {schedule!r}")
        self.schedule = tuple(schedule)
        self.rate = rate
        self.magnitude = (lo, hi)
        self.duration = duration
        self.body = body
        self.random_start = random_start
        self.random_end = random_end
        self.impulse = impulse
        self.direction = direction
        self._random: Push | None = None

    @property
    def enabled(self) -> bool:
        """Whether any push can happen (the env skips the per-step push update otherwise)."""
        return bool(self.schedule) or self.rate > 0

    @property
    def bodies(self) -> tuple[str, ...]:
        return tuple(sorted({p.body for p in self.schedule} | {self.body}))

    def reset(self, rng: np.random.Generator) -> None:
        self._random = self._draw(self.random_start, rng)

    def _draw(self, after: float, rng: np.random.Generator) -> Push | None:
        if self.rate == 0:
            return None
        t = after + float(rng.exponential(1.0 / self.rate))
        if t > MAX_PUSH_TIME:  # a tiny rate: the next push would come after any episode
            return None
        if self.random_end is not None and t > self.random_end:
            return None  # no more random pushes this episode
        # Draw order: direction, then size (the sagittal draws are the original ones).
        sign = 1.0 if self.direction == "forward" else -1.0
        if self.direction == "sagittal":
            angle = float(rng.uniform(-math.pi, math.pi))
        elif self.direction == "horizontal":
            sign = 1.0 if rng.uniform() < 0.5 else -1.0
        if self.impulse is not None:
            size = float(rng.uniform(*self.impulse)) / self.duration
        else:
            size = float(rng.uniform(*self.magnitude))
        if self.direction == "sagittal":
            force = (size * math.cos(angle), size * math.sin(angle))
        else:
            force = (sign * size, 0.0)
        return Push(time=t, force=force, duration=self.duration, body=self.body)

    def active(self, t: float, rng: np.random.Generator) -> list[Push]:
        """The pushes acting at time ``t``; draws the next random push once one has ended."""
        if self._random is not None and t >= self._random.time + self._random.duration:
            self._random = self._draw(self._random.time + self._random.duration, rng)
        pushes = [p for p in self.schedule if p.active(t)]
        if self._random is not None and self._random.active(t):
            pushes.append(self._random)
        return pushes
